//! The `qp/1` reader and one capped solve by every native backend, through
//! the command's path: an error is one line, and no document says `solved`
//! with a non-finite objective; a nonconvex P or n = 0 is refused.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mpc_bench::commands::settings::MemoryArgs;
use mpc_bench::commands::solve::{solve_text, SolveOptions};
use qp_backends::{Backend, CommonSettings};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if qp_backends::io::qp_from_json_str(text).is_err() {
        return;
    }
    for backend in Backend::built() {
        let opts = SolveOptions {
            backend,
            settings: CommonSettings {
                max_iter: Some(50),
                ..CommonSettings::default()
            },
            memory: MemoryArgs {
                max_memory: 64 << 20,
            },
            ..SolveOptions::default()
        };
        match solve_text(text, &opts) {
            Err(e) => assert!(!e.to_string().contains('\n'), "{e}"),
            Ok(doc) => {
                if doc["status"] == "solved" {
                    assert!(doc["objective"].is_number(), "solved without an objective: {doc}");
                }
            }
        }
    }
});
