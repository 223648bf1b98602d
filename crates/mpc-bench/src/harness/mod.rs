//! The comparison harness behind `mpc-bench bench` and `mpc-bench regress`,
//! as a library so that tests drive it in-process.
//!
//! * [`suites`]: the problems (built-in families, the shared samples, data
//!   sets, folders of files) and their references;
//! * [`run`]: the cases and how each is measured (cold, warm, value,
//!   residuals, violation, gap, times);
//! * [`metrics`]: the statistics (medians, gap, success rule, shifted
//!   geometric mean, power-law fit, performance profile);
//! * [`report`]: `report.md`, `results.csv`, `results.json`;
//! * [`plots`]: the SVG plots;
//! * [`regress`]: baselines and the regression rules.
//!
//! ```no_run
//! use mpc_bench::harness::{run::{run, RunConfig}, suites::{BuiltinSuite, SuiteSpec}};
//! let results = run(&RunConfig::quick(vec![SuiteSpec::Builtin(BuiltinSuite::Samples)]))?;
//! assert!(!results.measurements.is_empty());
//! # Ok::<(), mpc_bench::BenchError>(())
//! ```

pub mod metrics;
pub mod plots;
pub mod regress;
pub mod report;
pub mod run;
pub mod suites;
