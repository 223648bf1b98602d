//! # mpc-bench
//!
//! The comparison harness and the `mpc-bench` command line:
//!
//! * `solve FILE` — one `mpc-problem/1` or `qp/1` document with any backend
//!   and formulation; prints the solution document ([`solve`], [`mpc_solve`]);
//! * `bench` — the benchmark suites (paper, classic, random, samples,
//!   scaling; Maros–Meszaros and qp-mpc data sets by path) with every built
//!   backend: status, gap against a reference, residuals, iterations, median
//!   times; `report.md`, CSV, JSON and SVG plots ([`bench`], [`harness`]);
//! * `regress --baseline FILE` — re-runs a saved baseline and exits 1 when a
//!   status got worse or a gap grew ([`harness::regress`]);
//! * `simulate FILE` — closed loop with the [`mpc_qp::Controller`]
//!   ([`simulate`]); `scenario NAME` — the paper's §6 comparisons ([`scenario`]);
//! * `stability FILE` — the §4 analysis ([`stability`]); `predict FILE` — the
//!   §6.1 data-driven predictor ([`predict`]).
//!
//! Exit status: 0 when the command did its job (a solution document is
//! written whatever its status), 1 when `regress` finds a regression, 2 for
//! unreadable or invalid input and usage errors, with a one-line message on
//! stderr. Nothing panics on bad input.

pub mod bench;
pub mod error;
pub mod files;
pub mod harness;
pub mod mpc_solve;
pub mod noise;
pub mod predict;
pub mod scenario;
pub mod simulate;
pub mod solve;
pub mod stability;
pub mod violation;

pub use error::BenchError;
pub use solve::{solve_text, solve_value, SolveOptions};
