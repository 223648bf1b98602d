//! Parse, both builders and one capped Clarabel solve, through the
//! command's own path (`solve_text`): an error is one line, and a document
//! never says `solved` (or carries a point) with a non-finite cost or state.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mpc_bench::commands::settings::MemoryArgs;
use mpc_bench::commands::solve::{solve_text, SolveOptions};
use qp_backends::{Backend, CommonSettings};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    for formulation in mpc_qp::Formulation::ALL {
        let opts = SolveOptions {
            backend: Backend::Clarabel,
            formulation,
            settings: CommonSettings {
                max_iter: Some(50),
                ..CommonSettings::default()
            },
            // a small budget keeps each run short; the refusal path is what matters
            memory: MemoryArgs {
                max_memory: 64 << 20,
            },
        };
        match solve_text(text, &opts) {
            Err(e) => {
                let msg = e.to_string();
                assert!(!msg.contains('\n'), "multi-line message: {msg:?}");
                return;
            }
            Ok(doc) => {
                let status = doc["status"].as_str().unwrap_or("");
                // `cost` in mpc-solution/1, `objective` in qp-solution/1
                let value = if doc["format"] == "qp-solution/1" { "objective" } else { "cost" };
                if matches!(status, "solved" | "solved_inaccurate") {
                    assert!(doc[value].is_number(), "{status} without a finite {value}: {doc}");
                }
                for key in ["u", "x"] {
                    if let Some(rows) = doc[key].as_array() {
                        for v in rows.iter().flat_map(|r| r.as_array().into_iter().flatten()) {
                            assert!(v.is_f64() || v.is_i64() || v.is_u64(), "{key}: {v}");
                        }
                    }
                }
            }
        }
    }
});
