//! # mpc-bench
//!
//! The comparison harness and the `mpc-bench` command line. Each command
//! lives in its own module of [`commands`] (its clap arguments, its `run`,
//! and the library functions behind it); `main.rs` is the clap definition
//! and the dispatch only.
//!
//! | command | module | what it does |
//! | --- | --- | --- |
//! | `solve FILE` | [`commands::solve`] | one `mpc-problem/1` or `qp/1` document with any backend and formulation; prints the solution document |
//! | `bench` | [`commands::bench`] | the benchmark suites (paper, classic, random, samples, scaling; Maros–Meszaros and qp-mpc data sets by path) with every built backend: status, gap against a reference, residuals, iterations, median times; `report.md`, CSV, JSON and SVG plots |
//! | `regress --baseline FILE` | [`commands::regress`] | re-runs a saved baseline and exits 1 when a status got worse or a gap grew |
//! | `simulate FILE` | [`commands::simulate`] | the closed loop with the [`mpc_qp::Controller`] |
//! | `scenario NAME` | [`commands::scenario`] | the paper's §6 closed-loop comparisons |
//! | `stability FILE` | [`commands::stability`] | the §4 analysis |
//! | `predict FILE` | [`commands::predict`] | the §6.1 data-driven predictor |
//!
//! Shared by the commands: [`commands::settings`] (the backend-settings
//! arguments), [`files`] (reading and writing with errors naming the path),
//! [`noise`] (the seeded sampler), [`violation`] (the hard-bound violation
//! measure) and [`harness`] (suites, runs, metrics, reports, plots,
//! baselines).
//!
//! Exit status: 0 when the command did its job (a solution document is
//! written whatever its status), 1 when `regress` finds a regression, 2 for
//! unreadable or invalid input and usage errors, with a one-line message on
//! stderr. Nothing panics on bad input.

pub mod commands;
pub mod error;
pub mod files;
pub mod harness;
pub mod noise;
pub mod violation;

pub use commands::solve::{solve_text, solve_value, SolveOptions};
pub use error::BenchError;
