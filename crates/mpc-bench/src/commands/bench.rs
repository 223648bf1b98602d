//! `mpc-bench bench`: the command-line side of the comparison harness
//! ([`crate::harness`]).
//!
//! `bench` with no arguments runs the quick cross-section (suites `paper`,
//! `classic`, `random` with n ∈ {4, 8}, `samples`, `scaling` with
//! N ∈ {10, 20, 40}; every built backend, both formulations, cold and
//! warm) in about a minute and writes `bench-report/` (`report.md`,
//! `results.csv`, `results.json`, the SVG plots). `--full` adds sizes
//! {16, 32, 64}, N ∈ {80, 160}, the data sets when `--data` is given, and a 10 s
//! time limit per solve.
//!
//! `--save-baseline FILE` writes the statuses and gaps for
//! [`super::regress`].
//!
//! Times are medians of repeated solves on a shared machine: compare ratios
//! measured in one run, not absolute figures across runs.

use std::path::PathBuf;
use std::process::ExitCode;

use mpc_qp::Formulation;
use qp_backends::Backend;

use crate::error::BenchError;
use crate::files::{create_dir, pretty_json};
use crate::harness::plots;
use crate::harness::regress::Baseline;
use crate::harness::report::{self, Machine, RunInfo, Versions};
use crate::harness::run::{self, RunConfig};
use crate::harness::suites::{BuiltinSuite, SuiteSpec};

/// Arguments of `mpc-bench bench`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// A suite: paper, classic, random, samples, scaling, maros-meszaros,
    /// qp-mpc, or a folder of mpc-problem/1 and qp/1 files (repeatable;
    /// default: paper, classic, random, samples, scaling).
    #[arg(long = "suite", value_name = "NAME|PATH")]
    pub suites: Vec<String>,
    /// The quick cross-section (the default).
    #[arg(long, conflicts_with = "full")]
    pub quick: bool,
    /// Everything: more sizes and horizons, the data sets when --data is given.
    #[arg(long)]
    pub full: bool,
    /// State dimensions of the random suite (default 4,8; full 4,8,16,32,64).
    #[arg(long, value_delimiter = ',')]
    pub sizes: Option<Vec<usize>>,
    /// Horizons of the scaling suite (default 10,20,40; full
    /// 10,20,50,100,200,500,1000; above N = 200 only the sparse formulation,
    /// with the backends that prefer it).
    #[arg(long, value_delimiter = ',')]
    pub horizons: Option<Vec<usize>>,
    /// The folder holding qp/ and qp-mpc/ (suites maros-meszaros, qp-mpc).
    #[arg(long)]
    pub data: Option<PathBuf>,
    /// A backend to run (repeatable; default: every built one).
    #[arg(long = "backend", value_enum)]
    pub backends: Vec<Backend>,
    /// A formulation of the MPC problems (repeatable; default both).
    #[arg(long = "formulation", value_enum)]
    pub formulations: Vec<Formulation>,
    /// Output folder for report.md, results.csv, results.json and the plots.
    #[arg(long, default_value = "bench-report")]
    pub out: PathBuf,
    /// Repeats per measurement (at most; the median is reported).
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
    /// Time limit per solve in seconds (default: none; 10 with --full).
    #[arg(long)]
    pub time_limit: Option<f64>,
    /// Skip the warm-start cases.
    #[arg(long)]
    pub no_warm: bool,
    /// Seed of the random suite.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Write a baseline of the statuses and gaps here (for `regress`).
    #[arg(long)]
    pub save_baseline: Option<PathBuf>,
    /// Do not draw the SVG plots.
    #[arg(long)]
    pub no_plots: bool,
    /// The memory budget of each case (a case over it is recorded as a
    /// formulation error and the run goes on).
    #[command(flatten)]
    pub memory: crate::commands::settings::MemoryArgs,
}

/// The run configuration of `bench` arguments.
pub fn config(args: &BenchArgs) -> Result<RunConfig, BenchError> {
    let suites: Vec<SuiteSpec> = if args.suites.is_empty() {
        let mut s: Vec<SuiteSpec> = BuiltinSuite::DEFAULT
            .into_iter()
            .map(SuiteSpec::Builtin)
            .collect();
        if args.full && args.data.is_some() {
            s.push(SuiteSpec::Builtin(BuiltinSuite::MarosMeszaros));
            s.push(SuiteSpec::Builtin(BuiltinSuite::QpMpc));
        }
        s
    } else {
        args.suites.iter().map(|s| SuiteSpec::parse(s)).collect()
    };
    let mut c = RunConfig::quick(suites);
    c.suite_options.full = args.full;
    c.suite_options.data = args.data.clone();
    c.suite_options.seed = args.seed;
    if args.full {
        c.suite_options.sizes = vec![4, 8, 16, 32, 64];
        c.suite_options.horizons = vec![10, 20, 50, 100, 200, 500, 1000];
        c.time_limit = Some(10.0);
    }
    if let Some(s) = &args.sizes {
        if let Some(&big) = s
            .iter()
            .find(|&&k| k == 0 || k > mpc_qp::parse::MAX_DIMENSION)
        {
            return Err(BenchError::Input(format!(
                "--sizes: {big} is outside 1..={} (the largest dimension of a model)",
                mpc_qp::parse::MAX_DIMENSION
            )));
        }
        c.suite_options.sizes = s.clone();
    }
    if let Some(h) = &args.horizons {
        if h.contains(&0) {
            return Err(BenchError::Input(
                "--horizons: every horizon must be at least 1".into(),
            ));
        }
        c.suite_options.horizons = h.clone();
    }
    if args.time_limit.is_some() {
        c.time_limit = args.time_limit;
    }
    if !args.backends.is_empty() {
        for b in &args.backends {
            if !b.is_built() {
                return Err(BenchError::Input(format!(
                    "--backend {b}: not built into this binary (built: {})",
                    Backend::built()
                        .iter()
                        .map(|b| b.name())
                        .collect::<Vec<_>>()
                        .join(", ")
                )));
            }
        }
        c.backends = args.backends.clone();
        c.backends.sort();
        c.backends.dedup();
    }
    if !args.formulations.is_empty() {
        c.formulations = args.formulations.clone();
        c.formulations.sort();
        c.formulations.dedup();
    }
    c.repeats = args.repeats;
    c.warm = !args.no_warm;
    c.max_memory = args.memory.max_memory;
    Ok(c)
}

/// Runs `bench`: the suites, the report, the plots, the baseline.
pub fn run(args: &BenchArgs) -> Result<ExitCode, BenchError> {
    let mut config = config(args)?;
    config.progress = true;
    let results = run::run(&config)?;
    let machine = Machine::detect();
    let versions = Versions::detect();
    let info = RunInfo {
        mode: if args.full {
            "full".into()
        } else {
            "quick".into()
        },
        repeats: config.repeats,
        time_limit_s: config.time_limit,
    };
    create_dir(&args.out)?;
    let md = report::markdown(&results, &info, &machine, &versions);
    report::write(&args.out, "report.md", &md)?;
    report::write(
        &args.out,
        "results.csv",
        &report::csv(&results, &machine, &versions),
    )?;
    let json = report::json(&results, &info, &machine, &versions);
    report::write(&args.out, "results.json", &pretty_json(&json)?)?;
    let plots = if args.no_plots {
        Vec::new()
    } else {
        plots::write_all(&results, &args.out)?
    };
    if let Some(path) = &args.save_baseline {
        Baseline::from_results(&config, &results).write(path)?;
    }
    crate::files::say(&format!(
        "mpc-bench: {} measurements in {:.1} s on {} ({} cores)\n\n",
        results.measurements.len(),
        results.wall_time_s,
        machine.cpu,
        machine.cores
    ));
    crate::files::say(&report::summary_table(&report::summarize(&results)));
    if !results.skipped.is_empty() {
        crate::files::say(&format!(
            "\n{} cases skipped:\n{}\n",
            results.skipped.len(),
            results
                .skipped
                .iter()
                .map(|s| format!("  {s}\n"))
                .collect::<String>()
        ));
    }
    crate::files::say(&format!(
        "\nwrote {}/report.md, results.csv, results.json{}\n",
        args.out.display(),
        plots.iter().map(|p| format!(", {p}")).collect::<String>()
    ));
    if let Some(path) = &args.save_baseline {
        crate::files::say(&format!("wrote the baseline {}\n", path.display()));
    }
    Ok(ExitCode::SUCCESS)
}
