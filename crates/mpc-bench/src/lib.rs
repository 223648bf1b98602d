//! # mpc-bench
//!
//! The comparison harness and the `mpc-bench` command line:
//!
//! * `mpc-bench solve FILE` — solve one `mpc-problem/1` or `qp/1` document
//!   with any backend and formulation, print the solution document;
//! * `mpc-bench bench` — run the benchmark suites and write a report;
//! * `mpc-bench regress --baseline FILE` — re-run a baseline, exit 1 on a
//!   worse status or gap.
//!
//! Exit status: 0 when the command did its job (a solution document is
//! written whatever its status), 2 for unreadable or invalid input and usage
//! errors, with a one-line message on stderr.

pub mod bench;
pub mod error;
pub mod harness;
pub mod mpc_solve;
pub mod predict;
pub mod scenario;
pub mod simulate;
pub mod solve;
pub mod stability;

pub use error::BenchError;
pub use solve::{solve_text, solve_value, SolveOptions};
