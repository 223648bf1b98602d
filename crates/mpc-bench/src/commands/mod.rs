//! The subcommands of `mpc-bench`, one module each: its clap arguments
//! (`XArgs`), its `run(&XArgs) -> Result<ExitCode, BenchError>` and the
//! library functions behind it, so tests drive every command in-process.
//!
//! | command | module | does |
//! | --- | --- | --- |
//! | `solve FILE` | [`solve`] (`qp.rs`, `mpc.rs`) | one `qp/1` or `mpc-problem/1` document → its solution document |
//! | `bench` | [`bench`](mod@bench) | the benchmark suites → `report.md`, CSV, JSON, plots, a baseline |
//! | `regress --baseline FILE` | [`regress`] | re-runs a baseline; exit 1 on a worse status or gap |
//! | `simulate FILE` | [`simulate`] (`closed_loop.rs`, `record.rs`, `plots.rs`) | the receding-horizon closed loop |
//! | `scenario NAME` | [`scenario`] (`problems.rs`) | the paper's §6 closed-loop comparisons |
//! | `stability FILE` | [`stability`] | the §4 analysis, `mpc-stability/1` |
//! | `predict FILE` | [`predict`] | the §6.1 data-driven predictor, `mpc-prediction/1` |
//!
//! [`settings`] holds the backend-settings arguments that `solve` and
//! `simulate` flatten in.

pub mod bench;
pub mod predict;
pub mod regress;
pub mod scenario;
pub mod settings;
pub mod simulate;
pub mod solve;
pub mod stability;
