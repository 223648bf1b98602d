//! Regression checks on statuses and optimality gaps against a baseline.
//!
//! A baseline (`mpc-bench bench --save-baseline FILE`, JSON
//! `mpc-bench-baseline/1`) holds what the run was (suites, sizes, horizons,
//! backends, formulations) and, per case key
//! `suite/problem/backend/formulation/cold|warm`, the status, the gap and
//! the median solve time. Cases run with a time limit are left out: their
//! status depends on the machine.
//!
//! `mpc-bench regress --baseline FILE` re-runs the baseline's cases and
//! reports a regression when
//!
//! * a **status got worse** in the order
//!   `solved` < `solved_inaccurate` < `max_iterations` = `time_limit` <
//!   `numerical_error`, or an infeasibility status (`primal_infeasible`,
//!   `dual_infeasible`) appeared, disappeared or changed;
//! * a **gap grew**: new gap > max(`gap_factor` × baseline gap, `gap_abs`)
//!   (defaults 10 and 1e-9), or the case lost its gap (no value any more);
//! * with `--time-factor F`, the median solve time exceeds F × the baseline's;
//! * a case of the baseline is missing from the run (its backend built).
//!
//! Cases whose backend is not built in this binary are skipped with a note;
//! new cases are listed but do not fail.

use std::collections::BTreeMap;
use std::path::Path;

use mpc_qp::Formulation;
use qp_backends::{Backend, Status};
use serde::{Deserialize, Serialize};

use super::run::{RunConfig, RunResults};
use super::suites::SuiteSpec;
use crate::error::BenchError;
use crate::files::{read_text, write_json};

/// The `format` of a baseline file.
pub const BASELINE_FORMAT: &str = "mpc-bench-baseline/1";

/// What a baseline records of one case.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BaselineCase {
    /// The status.
    pub status: Status,
    /// The gap against the reference, when there was one.
    pub gap: Option<f64>,
    /// The median solve time (seconds), compared only with `--time-factor`.
    pub solve_time_s: Option<f64>,
}

/// How the baseline's run was configured, so that `regress` repeats it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BaselineRun {
    /// The suites, as written on the command line.
    pub suites: Vec<String>,
    /// Random-suite sizes.
    pub sizes: Vec<usize>,
    /// Scaling-suite horizons.
    pub horizons: Vec<usize>,
    /// `--full`.
    pub full: bool,
    /// Random-suite seed.
    pub seed: u64,
    /// The backends.
    pub backends: Vec<Backend>,
    /// The formulations.
    pub formulations: Vec<Formulation>,
    /// Whether warm cases were run.
    pub warm: bool,
    /// Repeats per measurement.
    pub repeats: usize,
}

/// A baseline document.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Baseline {
    /// Always [`BASELINE_FORMAT`].
    pub format: String,
    /// The engine version that wrote it.
    pub engine_version: String,
    /// The run to repeat.
    pub run: BaselineRun,
    /// Per case key.
    pub cases: BTreeMap<String, BaselineCase>,
}

impl Baseline {
    /// The baseline of a run (cases with a time limit left out).
    pub fn from_results(config: &RunConfig, results: &RunResults) -> Self {
        let cases = results
            .measurements
            .iter()
            .filter(|m| !m.time_limited)
            .map(|m| {
                (
                    m.key.clone(),
                    BaselineCase {
                        status: m.status,
                        gap: m.gap,
                        solve_time_s: m.solve_time.map(|t| t.median),
                    },
                )
            })
            .collect();
        Self {
            format: BASELINE_FORMAT.into(),
            engine_version: env!("CARGO_PKG_VERSION").into(),
            run: BaselineRun {
                suites: config.suites.iter().map(SuiteSpec::arg).collect(),
                sizes: config.suite_options.sizes.clone(),
                horizons: config.suite_options.horizons.clone(),
                full: config.suite_options.full,
                seed: config.suite_options.seed,
                backends: config.backends.clone(),
                formulations: config.formulations.clone(),
                warm: config.warm,
                repeats: config.repeats,
            },
            cases,
        }
    }

    /// Reads a baseline file; errors name the file and the key.
    pub fn read(path: &Path) -> Result<Self, BenchError> {
        let text = read_text(path)?;
        let b: Baseline = serde_json::from_str(&text).map_err(|e| {
            BenchError::Input(format!("{}: not a baseline document: {e}", path.display()))
        })?;
        if b.format != BASELINE_FORMAT {
            return Err(BenchError::Input(format!(
                "{}: format: unknown format \"{}\", expected \"{BASELINE_FORMAT}\"",
                path.display(),
                b.format
            )));
        }
        Ok(b)
    }

    /// Writes the baseline as pretty JSON.
    pub fn write(&self, path: &Path) -> Result<(), BenchError> {
        write_json(path, self)
    }

    /// The run configuration that repeats this baseline: its backends that
    /// are built here, restricted to `suites` when given.
    pub fn config(
        &self,
        suites: Option<&[SuiteSpec]>,
        data: Option<std::path::PathBuf>,
    ) -> RunConfig {
        let mut c = RunConfig::quick(match suites {
            Some(s) => s.to_vec(),
            None => self
                .run
                .suites
                .iter()
                .map(|s| SuiteSpec::parse(s))
                .collect(),
        });
        c.suite_options.sizes = self.run.sizes.clone();
        c.suite_options.horizons = self.run.horizons.clone();
        c.suite_options.full = self.run.full;
        c.suite_options.seed = self.run.seed;
        c.suite_options.data = data;
        c.backends = self
            .run
            .backends
            .iter()
            .copied()
            .filter(|b| b.is_built())
            .collect();
        c.formulations = self.run.formulations.clone();
        c.warm = self.run.warm;
        c
    }
}

/// The thresholds of a regression.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    /// A gap regresses past `gap_factor` × its baseline value ...
    pub gap_factor: f64,
    /// ... and past this absolute floor.
    pub gap_abs: f64,
    /// A median solve time regresses past this factor × its baseline (`None`: times never fail).
    pub time_factor: Option<f64>,
}

impl Default for Tolerances {
    fn default() -> Self {
        Self {
            gap_factor: 10.0,
            gap_abs: 1e-9,
            time_factor: None,
        }
    }
}

/// The rank of a status in the regression order; `None` for an infeasibility status.
pub fn status_rank(s: Status) -> Option<u8> {
    match s {
        Status::Solved => Some(0),
        Status::SolvedInaccurate => Some(1),
        Status::MaxIterations | Status::TimeLimit => Some(2),
        Status::NumericalError => Some(3),
        Status::PrimalInfeasible | Status::DualInfeasible => None,
    }
}

/// Whether going from `old` to `new` is a status regression.
pub fn status_regressed(old: Status, new: Status) -> bool {
    match (status_rank(old), status_rank(new)) {
        (Some(a), Some(b)) => b > a,
        // An infeasibility status appeared, disappeared or changed.
        _ => old != new,
    }
}

/// One regression, naming its case.
#[derive(Debug, Clone, PartialEq)]
pub struct Regression {
    /// The case key.
    pub key: String,
    /// What got worse.
    pub reason: String,
}

impl std::fmt::Display for Regression {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "REGRESSION {}: {}", self.key, self.reason)
    }
}

/// The outcome of a comparison.
#[derive(Debug, Clone, Default)]
pub struct RegressReport {
    /// Baseline cases compared.
    pub checked: usize,
    /// The regressions.
    pub regressions: Vec<Regression>,
    /// Baseline cases skipped (backend not built, suite not selected).
    pub skipped: Vec<String>,
    /// Cases of the run the baseline does not hold.
    pub new_cases: Vec<String>,
}

/// Compares a run with a baseline. `suite_names` restricts the comparison
/// to those suites (`None`: all of the baseline's).
pub fn compare(
    baseline: &Baseline,
    results: &RunResults,
    tol: &Tolerances,
    suite_names: Option<&[String]>,
) -> RegressReport {
    let mut rep = RegressReport::default();
    let got: BTreeMap<&str, &super::run::Measurement> = results
        .measurements
        .iter()
        .map(|m| (m.key.as_str(), m))
        .collect();
    for (key, base) in &baseline.cases {
        let mut parts = key.split('/');
        let suite = parts.next().unwrap_or("");
        let backend = parts.nth(1).and_then(Backend::parse);
        if suite_names.is_some_and(|s| !s.iter().any(|x| x == suite)) {
            rep.skipped.push(format!("{key} (suite not selected)"));
            continue;
        }
        if backend.is_some_and(|b| !b.is_built()) {
            rep.skipped.push(format!("{key} (backend not built)"));
            continue;
        }
        rep.checked += 1;
        let Some(m) = got.get(key.as_str()) else {
            rep.regressions.push(Regression {
                key: key.clone(),
                reason: "missing from this run".into(),
            });
            continue;
        };
        if status_regressed(base.status, m.status) {
            rep.regressions.push(Regression {
                key: key.clone(),
                reason: format!("status {} → {}", base.status, m.status),
            });
            continue;
        }
        match (base.gap, m.gap) {
            (Some(g0), Some(g)) => {
                let limit = (tol.gap_factor * g0).max(tol.gap_abs);
                if g > limit {
                    rep.regressions.push(Regression {
                        key: key.clone(),
                        reason: format!(
                            "gap {g:.3e} > max({} × baseline {g0:.3e}, {:.0e}) = {limit:.3e}",
                            tol.gap_factor, tol.gap_abs
                        ),
                    });
                    continue;
                }
            }
            (Some(g0), None) => {
                rep.regressions.push(Regression {
                    key: key.clone(),
                    reason: format!("gap lost (baseline {g0:.3e}, now no value)"),
                });
                continue;
            }
            _ => {}
        }
        if let (Some(f), Some(t0), Some(t)) = (
            tol.time_factor,
            base.solve_time_s,
            m.solve_time.map(|t| t.median),
        ) {
            if t > f * t0 {
                rep.regressions.push(Regression {
                    key: key.clone(),
                    reason: format!("median solve time {t:.3e} s > {f} × baseline {t0:.3e} s"),
                });
            }
        }
    }
    for m in &results.measurements {
        if !baseline.cases.contains_key(&m.key) && !m.time_limited {
            rep.new_cases.push(m.key.clone());
        }
    }
    rep
}

/// Re-runs the baseline's cases (restricted to `suites` when given) and
/// compares; each case's build is bounded by `max_memory` bytes.
pub fn regress(
    baseline: &Baseline,
    suites: Option<&[SuiteSpec]>,
    data: Option<std::path::PathBuf>,
    tol: &Tolerances,
    progress: bool,
    max_memory: u64,
) -> Result<(RunResults, RegressReport), BenchError> {
    let mut config = baseline.config(suites, data);
    if let Some(&big) = config
        .suite_options
        .sizes
        .iter()
        .find(|&&k| k == 0 || k > mpc_qp::parse::MAX_DIMENSION)
    {
        return Err(BenchError::Input(format!(
            "run.sizes: the baseline asks for size {big}, outside 1..={}",
            mpc_qp::parse::MAX_DIMENSION
        )));
    }
    config.max_memory = max_memory;
    // Times only matter with a time factor: one repeat otherwise.
    config.repeats = if tol.time_factor.is_some() {
        baseline.run.repeats.max(1)
    } else {
        1
    };
    config.progress = progress;
    let results = super::run::run(&config)?;
    let names: Option<Vec<String>> = suites.map(|s| s.iter().map(SuiteSpec::name).collect());
    let report = compare(baseline, &results, tol, names.as_deref());
    Ok((results, report))
}
