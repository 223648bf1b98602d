//! The `mpc-problem/1` reader on any text: an answer or an error naming a
//! key, on one short line; never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Err(e) = mpc_qp::MpcProblem::from_json_str(text) {
        let msg = e.to_string();
        assert!(!msg.contains('\n'), "multi-line message: {msg:?}");
        assert!(msg.chars().count() < 2000, "long message: {} chars", msg.len());
    }
});
