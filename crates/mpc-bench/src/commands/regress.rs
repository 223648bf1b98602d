//! `mpc-bench regress --baseline FILE`: re-runs the cases of a baseline
//! written by `bench --save-baseline FILE` and exits 1 when a status or a gap
//! got worse (the rules in [`crate::harness::regress`]), 0 otherwise; each
//! regression is printed with its case.

use std::path::PathBuf;
use std::process::ExitCode;

use crate::error::BenchError;
use crate::harness::regress::{self, Baseline, Tolerances};
use crate::harness::suites::SuiteSpec;

/// Arguments of `mpc-bench regress`.
#[derive(Debug, Clone, clap::Args)]
pub struct RegressArgs {
    /// The baseline written by `bench --save-baseline`.
    #[arg(long)]
    pub baseline: PathBuf,
    /// Compare only these suites of the baseline (repeatable).
    #[arg(long = "suite", value_name = "NAME|PATH")]
    pub suites: Vec<String>,
    /// The folder holding qp/ and qp-mpc/, when the baseline has those suites.
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// A gap regresses past this factor × the baseline gap ...
    #[arg(long, default_value_t = 10.0)]
    pub gap_factor: f64,
    /// ... and past this absolute floor.
    #[arg(long, default_value_t = 1e-9)]
    pub gap_abs: f64,
    /// Also fail when a median solve time exceeds this factor × the baseline's.
    #[arg(long)]
    pub time_factor: Option<f64>,
    /// The memory budget of each case.
    #[command(flatten)]
    pub memory: crate::commands::settings::MemoryArgs,
}

/// Runs `regress`: exit 1 when anything regressed, each regression printed with its case.
pub fn run(args: &RegressArgs) -> Result<ExitCode, BenchError> {
    for (what, v) in [
        ("--gap-factor", args.gap_factor),
        ("--gap-abs", args.gap_abs),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(BenchError::Input(format!(
                "{what}: must be a nonnegative number, got {v}"
            )));
        }
    }
    if let Some(f) = args.time_factor {
        if !(f.is_finite() && f > 0.0) {
            return Err(BenchError::Input(format!(
                "--time-factor: must be positive, got {f}"
            )));
        }
    }
    let baseline = Baseline::read(&args.baseline)?;
    let suites: Vec<SuiteSpec> = args.suites.iter().map(|s| SuiteSpec::parse(s)).collect();
    let tol = Tolerances {
        gap_factor: args.gap_factor,
        gap_abs: args.gap_abs,
        time_factor: args.time_factor,
    };
    let (results, rep) = regress::regress(
        &baseline,
        (!suites.is_empty()).then_some(suites.as_slice()),
        args.data.clone(),
        &tol,
        true,
        args.memory.max_memory,
    )?;
    for r in &rep.regressions {
        crate::files::say(&format!("{r}\n"));
    }
    for s in &rep.skipped {
        crate::files::say(&format!("skipped {s}\n"));
    }
    for n in &rep.new_cases {
        crate::files::say(&format!("new case (not in the baseline) {n}\n"));
    }
    crate::files::say(&format!(
        "regress: {} cases checked against {} in {:.1} s, {} regression(s)\n",
        rep.checked,
        args.baseline.display(),
        results.wall_time_s,
        rep.regressions.len()
    ));
    Ok(if rep.regressions.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
