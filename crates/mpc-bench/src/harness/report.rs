//! The report: the machine and versions, the per-backend summary, the
//! scaling fits, per-suite tables (`report.md`, padded so that it reads in
//! a terminal), and every measurement as `results.csv` and `results.json`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use qp_backends::Backend;
use serde::Serialize;

use super::metrics::{self, PowerFit, SUCCESS_GAP, SUCCESS_VIOLATION, TIME_SHIFT_S};
use super::run::{Measurement, RunResults};
use crate::error::BenchError;

/// The workspace's lock file, read at compile time for the versions of the solver crates.
const CARGO_LOCK: &str = include_str!("../../../../Cargo.lock");

/// Where the run happened.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    /// CPU model (`model name` of /proc/cpuinfo), "unknown" elsewhere.
    pub cpu: String,
    /// Logical cores available to the process.
    pub cores: usize,
    /// Operating system and architecture.
    pub os: String,
}

impl Machine {
    /// Reads the machine description.
    pub fn detect() -> Self {
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|t| {
                t.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split_once(':'))
                    .map(|(_, v)| v.trim().to_string())
            })
            .unwrap_or_else(|| "unknown".into());
        Self {
            cpu,
            cores: std::thread::available_parallelism().map_or(1, |n| n.get()),
            os: format!("{} {}", std::env::consts::OS, std::env::consts::ARCH),
        }
    }
}

/// The versions of what was measured.
#[derive(Debug, Clone, Serialize)]
pub struct Versions {
    /// This engine (the workspace version).
    pub engine: String,
    /// The clarabel crate.
    pub clarabel: String,
    /// The osqp crate, when built in.
    pub osqp: Option<String>,
    /// The backends built into this binary.
    pub backends: Vec<Backend>,
}

fn locked_version(name: &str) -> Option<String> {
    let needle = format!("name = \"{name}\"");
    let mut lines = CARGO_LOCK.lines();
    while let Some(l) = lines.next() {
        if l.trim() == needle {
            return lines
                .next()
                .and_then(|v| v.trim().strip_prefix("version = "))
                .map(|v| v.trim_matches('"').to_string());
        }
    }
    None
}

impl Versions {
    /// The versions of this build.
    pub fn detect() -> Self {
        Self {
            engine: env!("CARGO_PKG_VERSION").to_string(),
            clarabel: locked_version("clarabel").unwrap_or_else(|| "unknown".into()),
            osqp: Backend::Osqp
                .is_built()
                .then(|| locked_version("osqp"))
                .flatten(),
            backends: Backend::built(),
        }
    }
}

/// The summary of one backend over every case of a run.
#[derive(Debug, Clone, Serialize)]
pub struct BackendSummary {
    /// The backend.
    pub backend: Backend,
    /// Cases run.
    pub cases: usize,
    /// Cases that count as a success ([`metrics::success`]).
    pub successes: usize,
    /// successes / cases.
    pub success_rate: f64,
    /// Shifted geometric mean (shift [`TIME_SHIFT_S`]) of the median solve
    /// time over the backend's successful cases.
    pub sgm_time_success_s: Option<f64>,
    /// The same over the instances every backend of the run solved (a fair comparison).
    pub sgm_time_common_s: Option<f64>,
    /// Number of those common instances.
    pub common_instances: usize,
    /// The largest gap over the cases with a reference value.
    pub worst_gap: Option<f64>,
    /// The case of the largest gap.
    pub worst_gap_case: Option<String>,
    /// Median iteration count.
    pub median_iterations: Option<f64>,
    /// Median iteration count of the warm cases (the re-solve after a
    /// change of x₀: a hot start for the active set, which keeps its working
    /// set, a warm start for the others); `None` without warm cases.
    pub median_warm_iterations: Option<f64>,
}

/// The instance of a measurement: its key without the backend.
pub fn instance_key(m: &Measurement) -> String {
    format!(
        "{}/{}/{}/{}",
        m.suite,
        m.problem,
        m.formulation,
        if m.warm { "warm" } else { "cold" }
    )
}

fn median_time(m: &Measurement) -> Option<f64> {
    m.solve_time.map(|t| t.median)
}

/// The per-backend summary of a run.
pub fn summarize(results: &RunResults) -> Vec<BackendSummary> {
    let backends: BTreeSet<Backend> = results.measurements.iter().map(|m| m.backend).collect();
    // Instances solved by every backend that ran them (a backend that
    // cannot run an instance — riccati-ipm on a QP without stages — does
    // not empty the set), run by two backends at least.
    let mut by_instance: BTreeMap<String, Vec<&Measurement>> = BTreeMap::new();
    for m in &results.measurements {
        by_instance.entry(instance_key(m)).or_default().push(m);
    }
    let common: BTreeSet<String> = by_instance
        .iter()
        .filter(|(_, ms)| {
            ms.len() >= 2.min(backends.len())
                && ms.iter().all(|m| m.success && m.solve_time.is_some())
        })
        .map(|(k, _)| k.clone())
        .collect();
    backends
        .into_iter()
        .map(|b| {
            let ms: Vec<&Measurement> = results
                .measurements
                .iter()
                .filter(|m| m.backend == b)
                .collect();
            let successes = ms.iter().filter(|m| m.success).count();
            let ok_times: Vec<f64> = ms
                .iter()
                .filter(|m| m.success)
                .filter_map(|m| median_time(m))
                .collect();
            let common_times: Vec<f64> = ms
                .iter()
                .filter(|m| common.contains(&instance_key(m)))
                .filter_map(|m| median_time(m))
                .collect();
            let worst = ms
                .iter()
                .filter_map(|m| m.gap.map(|g| (g, m.key.clone())))
                .max_by(|a, b| a.0.total_cmp(&b.0));
            let iters: Vec<f64> = ms.iter().map(|m| m.iterations as f64).collect();
            let warm_iters: Vec<f64> = ms
                .iter()
                .filter(|m| m.warm)
                .map(|m| m.iterations as f64)
                .collect();
            BackendSummary {
                backend: b,
                cases: ms.len(),
                successes,
                success_rate: if ms.is_empty() {
                    0.0
                } else {
                    successes as f64 / ms.len() as f64
                },
                sgm_time_success_s: metrics::shifted_geometric_mean(&ok_times, TIME_SHIFT_S),
                sgm_time_common_s: metrics::shifted_geometric_mean(&common_times, TIME_SHIFT_S),
                common_instances: common_times.len(),
                worst_gap: worst.as_ref().map(|w| w.0),
                worst_gap_case: worst.map(|w| w.1),
                median_iterations: metrics::TimeStats::of(&iters).map(|s| s.median),
                median_warm_iterations: metrics::TimeStats::of(&warm_iters).map(|s| s.median),
            }
        })
        .collect()
}

/// The growth of solve time with the horizon for one backend and formulation.
#[derive(Debug, Clone, Serialize)]
pub struct ScalingFit {
    /// The problem family.
    pub family: String,
    /// The backend.
    pub backend: Backend,
    /// The formulation.
    pub formulation: String,
    /// (N, median solve seconds) of the cold solves.
    pub points: Vec<(usize, f64)>,
    /// t ≈ c·N^p fitted on all points.
    pub fit: Option<PowerFit>,
}

/// The scaling fits of a run (cold solves of the measurements with a family).
pub fn scaling_fits(results: &RunResults) -> Vec<ScalingFit> {
    let mut groups: BTreeMap<(String, Backend, String), Vec<(usize, f64)>> = BTreeMap::new();
    for m in &results.measurements {
        if let (Some(f), Some(n), Some(t), false) = (&m.family, m.horizon, median_time(m), m.warm) {
            groups
                .entry((f.clone(), m.backend, m.formulation.clone()))
                .or_default()
                .push((n, t));
        }
    }
    groups
        .into_iter()
        .map(|((family, backend, formulation), mut points)| {
            points.sort_by_key(|p| p.0);
            let xy: Vec<(f64, f64)> = points.iter().map(|&(n, t)| (n as f64, t)).collect();
            ScalingFit {
                family,
                backend,
                formulation,
                fit: metrics::fit_power_law(&xy),
                points,
            }
        })
        .collect()
}

/// Pads a markdown table so that its columns line up in a terminal.
pub fn table(header: &[&str], right: &[bool], rows: &[Vec<String>]) -> String {
    let ncol = header.len();
    let mut w: Vec<usize> = header.iter().map(|h| h.chars().count()).collect();
    for r in rows {
        for (j, c) in r.iter().enumerate().take(ncol) {
            w[j] = w[j].max(c.chars().count());
        }
    }
    let pad = |s: &str, j: usize| {
        let n = s.chars().count();
        let fill = " ".repeat(w[j].saturating_sub(n));
        if right.get(j).copied().unwrap_or(false) {
            format!("{fill}{s}")
        } else {
            format!("{s}{fill}")
        }
    };
    let mut out = String::new();
    out.push_str("| ");
    out.push_str(
        &header
            .iter()
            .enumerate()
            .map(|(j, h)| pad(h, j))
            .collect::<Vec<_>>()
            .join(" | "),
    );
    out.push_str(" |\n|");
    for j in 0..ncol {
        let dashes = "-".repeat(w[j]);
        if right.get(j).copied().unwrap_or(false) {
            out.push_str(&format!(
                " {}: |",
                &dashes[..dashes.len().saturating_sub(1)]
            ));
        } else {
            out.push_str(&format!(" {dashes} |"));
        }
    }
    out.push('\n');
    for r in rows {
        out.push_str("| ");
        let cells: Vec<String> = (0..ncol)
            .map(|j| pad(r.get(j).map_or("", |s| s.as_str()), j))
            .collect();
        out.push_str(&cells.join(" | "));
        out.push_str(" |\n");
    }
    out
}

fn sci(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{x:.1e}"))
}

fn ms(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| {
        let m = x * 1e3;
        if m >= 100.0 {
            format!("{m:.0}")
        } else if m >= 1.0 {
            format!("{m:.2}")
        } else {
            format!("{m:.4}")
        }
    })
}

/// What the report says about the run besides the measurements.
#[derive(Debug, Clone, Serialize)]
pub struct RunInfo {
    /// `quick` or `full`.
    pub mode: String,
    /// Repeats per measurement (at most).
    pub repeats: usize,
    /// Per-solve time limit, if any.
    pub time_limit_s: Option<f64>,
}

/// The summary table (markdown).
pub fn summary_table(summary: &[BackendSummary]) -> String {
    let rows: Vec<Vec<String>> = summary
        .iter()
        .map(|s| {
            vec![
                s.backend.to_string(),
                s.cases.to_string(),
                s.successes.to_string(),
                format!("{:.0} %", 100.0 * s.success_rate),
                ms(s.sgm_time_success_s),
                format!("{} ({})", ms(s.sgm_time_common_s), s.common_instances),
                sci(s.worst_gap),
                s.median_iterations
                    .map_or("-".into(), |m| format!("{m:.0}")),
                s.median_warm_iterations
                    .map_or("-".into(), |m| format!("{m:.0}")),
            ]
        })
        .collect();
    table(
        &[
            "backend",
            "cases",
            "success",
            "rate",
            "sgm solve ms (successes)",
            "sgm solve ms (solved by all: n)",
            "worst gap",
            "median iters",
            "median iters (warm/hot)",
        ],
        &[false, true, true, true, true, true, true, true],
        &rows,
    )
}

/// Writes `report.md` and returns its text.
pub fn markdown(
    results: &RunResults,
    info: &RunInfo,
    machine: &Machine,
    versions: &Versions,
) -> String {
    let summary = summarize(results);
    let mut md = String::from("# mpc-bench report\n\n");
    md.push_str(&format!(
        "Machine: {} ({} cores), {}. Engine {}, clarabel {}{}. Backends: {}.\n",
        machine.cpu,
        machine.cores,
        machine.os,
        versions.engine,
        versions.clarabel,
        versions
            .osqp
            .as_ref()
            .map_or(String::new(), |v| format!(", osqp {v}")),
        versions
            .backends
            .iter()
            .map(|b| b.name())
            .collect::<Vec<_>>()
            .join(", ")
    ));
    md.push_str(&format!(
        "Run: {}, suites {}, {} measurements in {:.1} s{}.\n\n",
        info.mode,
        results.suites.join(", "),
        results.measurements.len(),
        results.wall_time_s,
        info.time_limit_s
            .map_or(String::new(), |t| format!(", time limit {t} s per solve"))
    ));
    if !results.skipped.is_empty() {
        md.push_str(&format!(
            "Skipped ({}): {}.\n\n",
            results.skipped.len(),
            results.skipped.join("; ")
        ));
    }
    md.push_str(&format!(
        "Times are medians of up to {} repeats (fewer once a case has spent 0.3 s solving) \
         on a shared machine: compare ratios within one run, not absolute figures across runs.\n\n",
        info.repeats
    ));
    md.push_str("## Summary\n\n");
    md.push_str(&summary_table(&summary));
    md.push_str(&format!(
        "\n* gap = |value − reference| / max(1, |reference|), value = the MPC cost J of formats.md \
         of a solution on the formulation's own trajectory (the solver's states on the sparse form, \
         the prediction on the condensed one), of a budget-limited iterate on its inputs rolled out \
         through the model; or the QP objective.\n\
         * success: `solved`/`solved_inaccurate` with gap ≤ {SUCCESS_GAP:.0e}; `max_iterations`/`time_limit` \
         (the fixed-budget subgradient methods end there by design) with gap ≤ {SUCCESS_GAP:.0e} of the \
         returned iterate and constraint violation ≤ {SUCCESS_VIOLATION:.0e}; for an infeasible reference, \
         the same infeasibility status.\n\
         * sgm = shifted geometric mean exp(mean ln(t + s)) − s of the median solve times, s = {} ms \
         (qpbenchmark's shift); \"solved by all\" is over the n instances solved by every backend that ran them (backends that need a staged QP run the sparse ones only).\n\
         * Reference (`ref`): `ref.json` (shared samples), `manifest` (data sets), or `clarabel-1e-10` \
         (a Clarabel solve at tolerance 1e-10 by the harness; always for warm cases).\n\
         * warm: re-solve after x₀ += 0.01·(|x₀| + 0.1)·(±1), warm-started from the cold solution \
         (backends that take a warm start).\n\n",
        TIME_SHIFT_S * 1e3
    ));
    let fits = scaling_fits(results);
    if !fits.is_empty() {
        let ns: BTreeSet<usize> = fits
            .iter()
            .flat_map(|f| f.points.iter().map(|p| p.0))
            .collect();
        let mut header: Vec<String> = vec!["backend".into(), "formulation".into()];
        header.extend(ns.iter().map(|n| format!("N={n} ms")));
        header.push("exponent p".into());
        header.push("R²".into());
        let rows: Vec<Vec<String>> = fits
            .iter()
            .map(|f| {
                let mut r = vec![f.backend.to_string(), f.formulation.clone()];
                for n in &ns {
                    r.push(ms(f.points.iter().find(|p| p.0 == *n).map(|p| p.1)));
                }
                r.push(f.fit.map_or("-".into(), |x| format!("{:.2}", x.exponent)));
                r.push(f.fit.map_or("-".into(), |x| format!("{:.3}", x.r_squared)));
                r
            })
            .collect();
        let hdr: Vec<&str> = header.iter().map(String::as_str).collect();
        let mut right = vec![false, false];
        right.extend(std::iter::repeat_n(true, hdr.len() - 2));
        md.push_str(&format!(
            "## Scaling: solve time against the horizon ({})\n\n",
            fits[0].family
        ));
        md.push_str(&table(&hdr, &right, &rows));
        md.push_str(
            "\nExponent p of t ≈ c·N^p, least squares on (ln N, ln t) over the cold solves.\n\n",
        );
    }
    let suites: Vec<String> = {
        let mut seen = Vec::new();
        for m in &results.measurements {
            if !seen.contains(&m.suite) {
                seen.push(m.suite.clone());
            }
        }
        seen
    };
    for s in suites {
        md.push_str(&format!("## Suite `{s}`\n\n"));
        let rows: Vec<Vec<String>> = results
            .measurements
            .iter()
            .filter(|m| m.suite == s)
            .map(|m| {
                vec![
                    m.problem.clone(),
                    m.backend.to_string(),
                    m.formulation.clone(),
                    if m.warm { "warm".into() } else { "cold".into() },
                    m.status.to_string(),
                    if m.success { "yes".into() } else { "no".into() },
                    m.value.map_or("-".into(), |v| format!("{v:.6e}")),
                    sci(m.gap),
                    m.ref_source.to_string(),
                    sci(m.violation),
                    sci(m.primal_residual),
                    sci(m.dual_residual),
                    m.iterations.to_string(),
                    ms(m.setup_time.map(|t| t.median)),
                    m.solve_time.map_or("-".into(), |t| {
                        format!(
                            "{} [{}–{}]",
                            ms(Some(t.median)),
                            ms(Some(t.min)),
                            ms(Some(t.max))
                        )
                    }),
                ]
            })
            .collect();
        md.push_str(&table(
            &[
                "problem",
                "backend",
                "form",
                "start",
                "status",
                "ok",
                "value",
                "gap",
                "ref",
                "violation",
                "prim res",
                "dual res",
                "iters",
                "setup ms",
                "solve ms med [min–max]",
            ],
            &[
                false, false, false, false, false, false, true, true, false, true, true, true,
                true, true, true,
            ],
            &rows,
        ));
        md.push('\n');
    }
    md.push_str(
        "## Plots\n\n* `performance_profile.svg`: for each backend, the fraction of the instances it ran that it solved (the summary's success rule) within τ × the best time; its plateau is its success rate.\n\
         * `time_vs_n.svg`: solve time against N (scaling suite), log–log.\n\
         * `gap_per_backend.svg`: every case's gap, per backend.\n",
    );
    md
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// `results.csv`: one row per measurement, with the machine and versions.
pub fn csv(results: &RunResults, machine: &Machine, versions: &Versions) -> String {
    let header = [
        "key",
        "suite",
        "problem",
        "backend",
        "formulation",
        "warm",
        "n_variables",
        "n_constraints",
        "horizon",
        "status",
        "value",
        "ref_status",
        "ref_value",
        "ref_source",
        "gap",
        "gap_bound",
        "primal_residual",
        "dual_residual",
        "violation",
        "iterations",
        "setup_median_s",
        "setup_min_s",
        "setup_max_s",
        "solve_median_s",
        "solve_min_s",
        "solve_max_s",
        "solve_p95_s",
        "repeats",
        "success",
        "time_limited",
        "error",
        "cpu",
        "cores",
        "engine_version",
        "clarabel_version",
    ];
    let mut out = header.join(",");
    out.push('\n');
    let f = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:e}"));
    for m in &results.measurements {
        let row = [
            m.key.clone(),
            m.suite.clone(),
            m.problem.clone(),
            m.backend.to_string(),
            m.formulation.clone(),
            m.warm.to_string(),
            m.n_variables.to_string(),
            m.n_constraints.to_string(),
            m.horizon.map_or(String::new(), |n| n.to_string()),
            m.status.to_string(),
            f(m.value),
            m.ref_status.map_or(String::new(), |s| s.to_string()),
            f(m.ref_value),
            m.ref_source.to_string(),
            f(m.gap),
            f(m.gap_bound),
            f(m.primal_residual),
            f(m.dual_residual),
            f(m.violation),
            m.iterations.to_string(),
            f(m.setup_time.map(|t| t.median)),
            f(m.setup_time.map(|t| t.min)),
            f(m.setup_time.map(|t| t.max)),
            f(m.solve_time.map(|t| t.median)),
            f(m.solve_time.map(|t| t.min)),
            f(m.solve_time.map(|t| t.max)),
            f(m.solve_time.and_then(|t| t.p95)),
            m.solve_time.map_or(0, |t| t.samples).to_string(),
            m.success.to_string(),
            m.time_limited.to_string(),
            m.error.clone().unwrap_or_default(),
            machine.cpu.clone(),
            machine.cores.to_string(),
            versions.engine.clone(),
            versions.clarabel.clone(),
        ];
        out.push_str(
            &row.iter()
                .map(|s| csv_field(s))
                .collect::<Vec<_>>()
                .join(","),
        );
        out.push('\n');
    }
    out
}

/// `results.json`: the machine, versions, run, summary, scaling fits and every measurement.
pub fn json(
    results: &RunResults,
    info: &RunInfo,
    machine: &Machine,
    versions: &Versions,
) -> serde_json::Value {
    serde_json::json!({
        "format": "mpc-bench-results/1",
        "machine": machine,
        "versions": versions,
        "run": info,
        "suites": results.suites,
        "wall_time_s": results.wall_time_s,
        "summary": summarize(results),
        "scaling": scaling_fits(results),
        "measurements": results.measurements,
    })
}

/// Writes `text` to `dir/file`.
pub fn write(dir: &Path, file: &str, text: &str) -> Result<(), BenchError> {
    crate::files::write_text(&dir.join(file), text)
}
