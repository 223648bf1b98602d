//! `mpc-bench scenario`: the paper's §6 closed-loop comparisons, run with
//! every backend that is built, written as a table and one overlay plot.
//!
//! # `uav-tracking` (§6.2)
//! The quadrotor's 3-state model (continuous A, B of the paper, C =
//! [3, −2, 1]), zero-order hold at Ts = 0.05 s, tracks with its output y a
//! target whose position is
//! p(t) = 0.2·t up to step 52 (t = 2.6 s), then accelerates at 2.5 m/s² up
//! to 5 m/s (reached 1.92 s later) and keeps that speed. The controller
//! does **not** know the future: at step k it sees the target's position
//! p_k and its finite-difference velocity v_k = (p_k − p_{k−1})/Ts and
//! predicts r_{k+j} = p_k + j·Ts·v_k (constant velocity) over its window, so
//! the acceleration at step 52 is a surprise. Output tracking, Q = 10,
//! R = 0.1, P = DARE, N = 20, |u| ≤ 2, |Δu| ≤ 0.25 per step; x₀ = 0,
//! u_prev = 0; T = 150 steps (7.5 s). The tracking error is measured
//! against the true p_k.
//!
//! # `aircraft` (§6.1)
//! The 7-state, 2-input aircraft (A, B of
//! `aircraft_ts005_input_bounds.json`, Ts = 0.05 s) with the paper's 4×7 C
//! (57.2958 at (0,3), (1,2), (2,0), (3,2): rows 1 and 3 are equal, so C is
//! rank deficient). A pitch-angle step: θ = x₂ (x₂' = x₃ + 0.0037x₄, x₃ the
//! pitch rate) goes from 0 to 2° at step 10; the state reference is the
//! consistent steady state for θ = 2° (the minimum-norm solution of
//! (A − I)x̄ + B ū = 0, θ̄ = 2°; x₇, which integrates x₄, is free and
//! comes out 0). State tracking, Q = diag(1, 200, 1, 1, 0, 0, 0.01),
//! R = 0.01·I, P = DARE, N = 20, |u| ≤ 4, and the pitch rate bounded
//! through both equal rows of C: |y₁| = |y₃| = |57.2958·x₃| ≤ 12 °/s
//! (duplicate constraint rows, a degenerate case for interior-point
//! methods). x₀ = 0; T = 120 steps (6 s).
//!
//! # The runs
//! `newton`, `newton-pd`, `subgradient` and `subgradient-pd` at iteration
//! budgets 10, 100 and 1000 per step; `active-set`, `riccati-ipm`,
//! `clarabel` and `osqp` (when built) at their defaults; each backend on its
//! preferred formulation ([`mpc_qp::Formulation::preferred_for`]: condensed
//! for the active set and the subgradient methods, sparse for the others). The
//! failure policy is each backend's default
//! ([`mpc_qp::ControllerOptions::for_backend`]): a subgradient iterate at
//! the end of its budget is applied (clipped); an interior-point solve cut
//! short falls back to the shifted previous plan. Backends not built are
//! left out, so the table grows as they land.
//!
//! # Output (`--out DIR`, default `scenario-out/NAME`)
//! `scenario.md` (the table), `scenario.json` (the same rows), and
//! `outputs.svg` (every run's tracked signal and the reference).
//!
//! The two problems and the UAV's target are built in [`problems`]; the
//! runs go through [`super::simulate`].

use std::path::{Path, PathBuf};
use std::process::ExitCode;

pub mod problems;

use mpc_qp::{ControllerOptions, Formulation};
use qp_backends::{Backend, CommonSettings};
use serde::Serialize;

pub use problems::{
    aircraft_problem, uav_prediction, uav_problem, uav_target, AIRCRAFT_PITCH_DEG,
    AIRCRAFT_STEP_AT, UAV_ACCEL_STEP, UAV_TS,
};

use super::simulate::{plot_tracking, simulate_with, Simulation, SimulationConfig};
use crate::error::BenchError;
use crate::files::{create_dir, write_json, write_text};

/// The scenarios of the paper's §6.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ScenarioName {
    /// §6.2: the quadrotor tracking a target that suddenly accelerates.
    UavTracking,
    /// §6.1: the 7-state aircraft, a pitch-angle step.
    Aircraft,
}

impl ScenarioName {
    /// The name on the command line (`uav-tracking`, `aircraft`).
    pub fn name(self) -> &'static str {
        match self {
            ScenarioName::UavTracking => "uav-tracking",
            ScenarioName::Aircraft => "aircraft",
        }
    }
}

/// Arguments of `mpc-bench scenario`.
#[derive(Debug, Clone, clap::Args)]
pub struct ScenarioArgs {
    /// Which scenario.
    #[arg(value_enum)]
    pub name: ScenarioName,
    /// Output folder (default `scenario-out/NAME`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Number of closed-loop steps (default: the scenario's own).
    #[arg(long)]
    pub steps: Option<usize>,
    /// Iteration budgets per step of the newton and subgradient backends.
    #[arg(long, value_delimiter = ',', default_values_t = [10usize, 100, 1000])]
    pub budgets: Vec<usize>,
    /// Only these backends (default: every one that is built).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub backends: Vec<Backend>,
    /// The memory budget (the scenario's problem and the records of its steps).
    #[command(flatten)]
    pub memory: crate::commands::settings::MemoryArgs,
}

/// One run of a scenario.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioRow {
    /// Backend name.
    pub backend: String,
    /// Formulation name.
    pub formulation: String,
    /// Iteration budget per step (`None`: the backend's default).
    pub budget: Option<usize>,
    /// RMS tracking error of the whole tracked vector (see [`super::simulate`]).
    pub tracking_rms: f64,
    /// RMS error of the scenario's focus signal over k = 1..T (the UAV's
    /// output in m; the aircraft's pitch angle in degrees).
    pub focus_rms: f64,
    /// Largest violation of the hard bounds.
    pub max_violation: f64,
    /// Median seconds per controller step.
    pub step_time_median_s: f64,
    /// 95th-percentile seconds per step.
    pub step_time_p95_s: f64,
    /// Largest seconds per step.
    pub step_time_max_s: f64,
    /// Median iterations per step.
    pub iterations_median: f64,
    /// Steps per status.
    pub statuses: std::collections::BTreeMap<String, usize>,
    /// Steps per failure-policy outcome.
    pub outcomes: std::collections::BTreeMap<String, usize>,
}

/// The scenario's results.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioReport {
    /// `mpc-scenario/1`.
    pub format: &'static str,
    /// The scenario's name.
    pub scenario: String,
    /// Steps T.
    pub steps: usize,
    /// What `focus_rms` measures.
    pub focus: String,
    /// One row per run.
    pub rows: Vec<ScenarioRow>,
}

/// The runs of a scenario: (backend, formulation, budget) for every built
/// backend among `only` (all when empty).
pub fn runs(budgets: &[usize], only: &[Backend]) -> Vec<(Backend, Formulation, Option<usize>)> {
    let mut out = Vec::new();
    let wanted = |b: Backend| b.is_built() && (only.is_empty() || only.contains(&b));
    for backend in [
        Backend::Newton,
        Backend::NewtonPd,
        Backend::Subgradient,
        Backend::SubgradientPd,
    ] {
        if !wanted(backend) {
            continue;
        }
        let formulation = Formulation::preferred_for(backend);
        for &b in budgets {
            out.push((backend, formulation, Some(b)));
        }
    }
    // The exact backends at their defaults, each on its preferred formulation.
    for backend in [
        Backend::ActiveSet,
        Backend::RiccatiIpm,
        Backend::Clarabel,
        Backend::Osqp,
    ] {
        if wanted(backend) {
            out.push((backend, Formulation::preferred_for(backend), None));
        }
    }
    out
}

/// The focus signal of a scenario: (component of the tracked vector, scale, description).
fn focus(name: ScenarioName) -> (usize, f64, &'static str) {
    match name {
        ScenarioName::UavTracking => (0, 1.0, "output y − target position [m]"),
        ScenarioName::Aircraft => (1, 57.2958, "pitch angle x₂ − reference [deg]"),
    }
}

fn row(sim: &Simulation, budget: Option<usize>, name: ScenarioName) -> ScenarioRow {
    let t = sim.time_stats();
    let (i, scale, _) = focus(name);
    let steps = sim.steps();
    let sum: f64 = (1..=steps)
        .map(|k| {
            let v = match sim.track {
                mpc_qp::Tracking::State => sim.x[k][i],
                mpc_qp::Tracking::Output => sim.y[k][i],
            };
            (scale * (v - sim.r[k][i])).powi(2)
        })
        .sum();
    let focus_rms = if steps == 0 {
        0.0
    } else {
        (sum / steps as f64).sqrt()
    };
    ScenarioRow {
        backend: sim.backend.name().to_string(),
        formulation: sim.formulation.name().to_string(),
        budget,
        tracking_rms: sim.tracking_rms,
        focus_rms,
        max_violation: sim.max_violation,
        step_time_median_s: t.median,
        step_time_p95_s: t.p95.unwrap_or(t.max),
        step_time_max_s: t.max,
        iterations_median: sim.iteration_stats().median,
        statuses: sim.status_counts(),
        outcomes: sim.outcome_counts(),
    }
}

/// Runs a scenario and returns its report and the simulations (labelled).
pub fn run_scenario(
    name: ScenarioName,
    steps: Option<usize>,
    budgets: &[usize],
    only: &[Backend],
) -> Result<(ScenarioReport, Vec<(String, Simulation)>), BenchError> {
    let (problem, steps) = match name {
        ScenarioName::UavTracking => {
            let t = steps.unwrap_or(150);
            (uav_problem(t)?, t)
        }
        ScenarioName::Aircraft => (aircraft_problem()?, steps.unwrap_or(120)),
    };
    let mut rows = Vec::new();
    let mut sims = Vec::new();
    for (backend, formulation, budget) in runs(budgets, only) {
        let cfg = SimulationConfig {
            backend,
            formulation,
            settings: CommonSettings {
                max_iter: budget,
                ..CommonSettings::default()
            },
            options: ControllerOptions::for_backend(backend),
            steps,
            plant: None,
            disturbance: 0.0,
            seed: 0,
            constant_disturbance: Default::default(),
        };
        let sim = match name {
            ScenarioName::UavTracking => {
                let mut window = |k: usize, j: usize, r: &mut [f64]| r[0] = uav_prediction(k, j);
                simulate_with(&problem, &cfg, Some(&mut window))?
            }
            ScenarioName::Aircraft => simulate_with(&problem, &cfg, None)?,
        };
        rows.push(row(&sim, budget, name));
        let label = match budget {
            Some(b) => format!("{backend} ({b} it)"),
            None => backend.name().to_string(),
        };
        sims.push((label, sim));
    }
    let report = ScenarioReport {
        format: "mpc-scenario/1",
        scenario: name.name().to_string(),
        steps,
        focus: focus(name).2.to_string(),
        rows,
    };
    Ok((report, sims))
}

fn counts(map: &std::collections::BTreeMap<String, usize>) -> String {
    map.iter()
        .map(|(k, v)| format!("{k} {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The Markdown table of a report.
pub fn markdown(report: &ScenarioReport) -> String {
    let mut s = format!(
        "# Scenario `{}` ({} closed-loop steps)\n\n\
         Generated by `mpc-bench scenario {}`. Tracking RMS = sqrt((1/T) Σ_{{k=1}}^{{T}} ‖e_k‖²); \
         violation = largest violation of the hard u, Δu, x, y bounds; times are whole controller \
         steps (update, warm start, solve) on the machine that ran it — compare ratios, not absolute figures. \
         Focus RMS: {}.\n\n\
         | backend | formulation | budget | focus RMS | tracking RMS | max violation | step median [µs] | step p95 [µs] | median it. | statuses | outcomes |\n\
         | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- | --- |\n",
        report.scenario, report.steps, report.scenario, report.focus
    );
    for r in &report.rows {
        s.push_str(&format!(
            "| {} | {} | {} | {:.4} | {:.4e} | {:.2e} | {:.1} | {:.1} | {} | {} | {} |\n",
            r.backend,
            r.formulation,
            r.budget.map_or("default".to_string(), |b| b.to_string()),
            r.focus_rms,
            r.tracking_rms,
            r.max_violation,
            r.step_time_median_s * 1e6,
            r.step_time_p95_s * 1e6,
            r.iterations_median,
            counts(&r.statuses),
            counts(&r.outcomes),
        ));
    }
    s
}

/// Runs `mpc-bench scenario NAME` and writes its files.
pub fn run(args: &ScenarioArgs) -> Result<ExitCode, BenchError> {
    if args.budgets.contains(&0) {
        return Err(BenchError::Input(
            "--budgets: every budget must be at least 1".into(),
        ));
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("scenario-out").join(args.name.name()));
    if let Some(steps) = args.steps {
        // a scenario's problem holds a reference per step, each of its runs
        // a record per step: a few kilobytes a step for these small models
        let runs = runs(&args.budgets, &args.backends).len().max(1) as f64;
        args.memory.check(
            (steps as f64 + 1.0) * 4096.0 * (runs + 1.0),
            "--steps",
            &format!("{steps} steps of {runs} closed-loop runs"),
        )?;
    }
    let (report, sims) = run_scenario(args.name, args.steps, &args.budgets, &args.backends)?;
    write_report(&report, &sims, &out, args.name)?;
    crate::files::note(&markdown(&report));
    crate::files::note(&format!("wrote {}", out.display()));
    Ok(ExitCode::SUCCESS)
}

/// Writes `scenario.md`, `scenario.json` and `outputs.svg` into `dir`.
pub fn write_report(
    report: &ScenarioReport,
    sims: &[(String, Simulation)],
    dir: &Path,
    name: ScenarioName,
) -> Result<(), BenchError> {
    create_dir(dir)?;
    write_text(&dir.join("scenario.md"), &markdown(report))?;
    write_json(&dir.join("scenario.json"), report)?;
    let runs: Vec<(String, &Simulation)> = sims.iter().map(|(l, s)| (l.clone(), s)).collect();
    let (title, comps): (&str, Option<&[usize]>) = match name {
        ScenarioName::UavTracking => ("uav-tracking: output y vs the target", None),
        ScenarioName::Aircraft => (
            "aircraft: pitch angle x1 (rad) vs its reference",
            Some(&[1]),
        ),
    };
    plot_tracking(&runs, &dir.join("outputs.svg"), title, comps)
}
