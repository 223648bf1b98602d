//! Every input the fuzz targets (`fuzz/`, cargo-fuzz) found to break an
//! invariant, kept as a file in `tests/data/fuzz/` and replayed here through
//! the same path as the target, so that CI checks them without nightly.
//!
//! | file | target | what broke |
//! | --- | --- | --- |
//! | `mpc_problem_parse-long-nested-path.json` | `mpc_problem_parse` | a 1.7 kB document of deeply nested objects with long escaped keys: the error named the path of the value where the reader stopped, 2058 characters long (every key cut at 80 characters, but not the path) |

use std::path::Path;

use mpc_engine::mpc_bench::{solve_text, SolveOptions};
use mpc_engine::mpc_qp::{Formulation, MpcProblem};

fn input(name: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/fuzz")
        .join(name);
    String::from_utf8_lossy(&std::fs::read(&path).unwrap()).into_owned()
}

/// The invariant of every target: a refusal is one short line.
#[track_caller]
fn one_short_line(message: &str) {
    assert!(!message.contains('\n'), "multi-line: {message:?}");
    assert!(
        message.chars().count() < 400,
        "{} characters: {message}",
        message.chars().count()
    );
}

#[test]
fn a_deeply_nested_document_gets_a_short_key_path() {
    let text = input("mpc_problem_parse-long-nested-path.json");
    let err = MpcProblem::from_json_str(&text).unwrap_err().to_string();
    one_short_line(&err);
    assert!(
        err.contains("levels)"),
        "the cut path says how deep it was: {err}"
    );
    for formulation in Formulation::ALL {
        let opts = SolveOptions {
            formulation: Some(formulation),
            ..SolveOptions::default()
        };
        one_short_line(&solve_text(&text, &opts).unwrap_err().to_string());
    }
}
