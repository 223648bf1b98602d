//! `mpc-bench simulate`: the closed loop of the receding-horizon controller
//! ([`mpc_qp::Controller`]) on a plant, with trajectories, a summary and plots.
//!
//! # The closed loop
//! For k = 0..T−1: `u_k = controller.step(x_k)` (the reference window
//! starting at r_k, the problem file's `u_prev` as the input before u_0),
//! then `x_{k+1} = A_d x_k + B_d u_k + w_k`. The plant (A_d, B_d) is the
//! problem's own discrete model, or the model of another `mpc-problem/1`
//! file given with `--plant` (model mismatch; same n and m). `w_k` is zero,
//! or with `--disturbance σ` i.i.d. Gaussian N(0, σ²) per state entry,
//! drawn from ChaCha8 seeded with `--seed` (Box–Muller, entries in order).
//! Outputs are `y_k = C x_k + D u_k` (k < T) and `y_T = C x_T`, with the
//! plant's C, D when the plant file has a C, the problem's otherwise.
//!
//! # What is written (`--out DIR`, default `sim-out`)
//! * `trajectory.csv`: header `k,x0..x{n−1},u0..u{m−1},y0..y{p−1},r0..r{q−1},status,solve_time_s`
//!   (no `y` columns without C; q = n for state tracking, p for output
//!   tracking). Rows k = 0..T−1 hold x_k, the input u_k applied at k, y_k,
//!   r_k, the status of the solve at k and the seconds of controller step k.
//!   One **last row, k = T**, holds the final state x_T, y_T = C x_T and
//!   r_T; its `u`, `status` and `solve_time_s` fields are empty.
//! * `summary.json` (`mpc-simulation/1`): `format`, `steps` (T), `backend`,
//!   `formulation`, `x` (T + 1 rows, x_0 first), `u` (T rows),
//!   `tracking_rms`, `max_violation`, `solve_time_s` {`median`, `p95`,
//!   `max`}, `iterations` {`median`, `max`}, `statuses` (steps per status
//!   name, only the names that occurred).
//! * `outputs.svg` (the tracked outputs, or states, against the reference)
//!   and `inputs.svg` (the inputs against their bounds).
//!
//! # Definitions
//! * `tracking_rms` = sqrt((1/T) Σ_{k=1}^{T} ‖e_k‖²), e_k = x_k − r_k for
//!   state tracking, y_k − r_k for output tracking (r_k the problem's list
//!   at absolute time k, last entry held).
//! * `max_violation`: the largest violation max(lo − v, v − hi, 0) of the
//!   hard bounds along the closed loop: u_k and u_k − u_{k−1} (u_{−1} = the
//!   file's `u_prev`) for k = 0..T−1, x_k and y_k for k = 1..T. Soft state
//!   or output bounds (`constraints.soft`) are not hard and not counted.
//! * Times are the wall-clock seconds of each whole controller step (QP
//!   update, warm start, solve, failure policy); `median` is the middle
//!   value (the mean of the two middle ones for an even count), `p95` the
//!   nearest-rank 95th percentile (the ⌈0.95·T⌉-th smallest). `iterations`
//!   likewise (median and max of the backend's count per step).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use mpc_qp::{
    Controller, ControllerOptions, Formulation, Model, MpcProblem, StepOutcome, Tracking,
};
use nalgebra::{DMatrix, DVector};
use qp_backends::{Backend, CommonSettings, Status};
use serde::{Serialize, Serializer};

use crate::error::BenchError;
use crate::files::{create_dir, read_problem, write_json, write_text};
use crate::harness::metrics::{median, TimeStats};
use crate::noise::Sampler;
use crate::violation::hard_bound_violation;

/// The `format` string of a simulation summary.
pub const SIMULATION_FORMAT: &str = "mpc-simulation/1";

/// Arguments of `mpc-bench simulate`.
#[derive(Debug, Clone, clap::Args)]
pub struct SimulateArgs {
    /// The `mpc-problem/1` file the controller is built from (its x0 is the
    /// initial state, its u_prev the input before the first step).
    pub file: PathBuf,
    /// The backend.
    #[arg(long, value_enum, default_value_t = Backend::Clarabel)]
    pub backend: Backend,
    /// The QP formulation.
    #[arg(long, value_enum, default_value_t = Formulation::Sparse)]
    pub formulation: Formulation,
    /// Number of closed-loop steps T.
    #[arg(long, default_value_t = 100)]
    pub steps: usize,
    /// An `mpc-problem/1` file whose model is the plant (default: the problem's own).
    #[arg(long)]
    pub plant: Option<PathBuf>,
    /// Standard deviation σ of the additive Gaussian state disturbance.
    #[arg(long, default_value_t = 0.0)]
    pub disturbance: f64,
    /// Seed of the disturbance.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output folder.
    #[arg(long, default_value = "sim-out")]
    pub out: PathBuf,
    /// Accuracy: each backend maps it onto its own tolerances.
    #[arg(long)]
    pub tol: Option<f64>,
    /// Iteration budget per step (default: the backend's own).
    #[arg(long)]
    pub max_iter: Option<usize>,
    /// Time limit per step in seconds.
    #[arg(long)]
    pub time_limit: Option<f64>,
    /// Accept the iterate of a solve that ran out of its budget (default:
    /// yes for the subgradient backends, no for the others).
    #[arg(long)]
    pub accept_budget_exhausted: Option<bool>,
    /// Do not write the SVG plots.
    #[arg(long)]
    pub no_plots: bool,
}

/// Everything a closed-loop simulation needs besides the problem.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationConfig {
    /// The backend.
    pub backend: Backend,
    /// The formulation.
    pub formulation: Formulation,
    /// Backend settings.
    pub settings: CommonSettings,
    /// The controller's failure policy.
    pub options: ControllerOptions,
    /// Number of steps T.
    pub steps: usize,
    /// The plant; `None` for the problem's own model.
    pub plant: Option<Model>,
    /// σ of the Gaussian state disturbance (0 for none).
    pub disturbance: f64,
    /// Seed of the disturbance.
    pub seed: u64,
}

impl SimulationConfig {
    /// A nominal simulation (no mismatch, no disturbance) with the backend's default policy.
    pub fn new(backend: Backend, formulation: Formulation, steps: usize) -> Self {
        Self {
            backend,
            formulation,
            settings: CommonSettings::default(),
            options: ControllerOptions::for_backend(backend),
            steps,
            plant: None,
            disturbance: 0.0,
            seed: 0,
        }
    }
}

/// A closed-loop run: trajectories and per-step records.
#[derive(Debug, Clone)]
pub struct Simulation {
    /// The backend.
    pub backend: Backend,
    /// The formulation.
    pub formulation: Formulation,
    /// State or output tracking.
    pub track: Tracking,
    /// Sample time of the problem's model, when known.
    pub sample_time: Option<f64>,
    /// x_0..x_T.
    pub x: Vec<Vec<f64>>,
    /// u_0..u_{T−1}.
    pub u: Vec<Vec<f64>>,
    /// y_0..y_T (empty vectors without C).
    pub y: Vec<Vec<f64>>,
    /// r_0..r_T.
    pub r: Vec<Vec<f64>>,
    /// Status of the solve at each step.
    pub statuses: Vec<Status>,
    /// Failure-policy case at each step.
    pub outcomes: Vec<StepOutcome>,
    /// Iterations at each step.
    pub iterations: Vec<usize>,
    /// Seconds of each controller step.
    pub step_time_s: Vec<f64>,
    /// Input bounds (±∞ where unbounded).
    pub u_bounds: (Vec<f64>, Vec<f64>),
    /// See the module docs.
    pub tracking_rms: f64,
    /// See the module docs.
    pub max_violation: f64,
}

/// Median and maximum of the iteration counts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct IterationStats {
    /// Middle value (mean of the two middle ones for an even count).
    pub median: f64,
    /// Largest.
    pub max: usize,
}

/// The `summary.json` document (`mpc-simulation/1`).
#[derive(Debug, Clone, Serialize)]
pub struct SimulationSummary {
    /// Always `"mpc-simulation/1"`.
    pub format: &'static str,
    /// T.
    pub steps: usize,
    /// Backend name.
    pub backend: String,
    /// Formulation name.
    pub formulation: String,
    /// x_0..x_T.
    pub x: Vec<Vec<f64>>,
    /// u_0..u_{T−1}.
    pub u: Vec<Vec<f64>>,
    /// sqrt((1/T) Σ_{k=1}^{T} ‖e_k‖²).
    pub tracking_rms: f64,
    /// Largest violation of the hard bounds.
    pub max_violation: f64,
    /// Step times, written as {`median`, `p95`, `max`}.
    #[serde(serialize_with = "step_times")]
    pub solve_time_s: TimeStats,
    /// Iterations.
    pub iterations: IterationStats,
    /// Steps per status name.
    pub statuses: BTreeMap<String, usize>,
}

/// The `solve_time_s` object of the summary: {`median`, `p95`, `max`}.
fn step_times<S: Serializer>(t: &TimeStats, s: S) -> Result<S::Ok, S::Error> {
    #[derive(Serialize)]
    struct StepTimes {
        median: f64,
        p95: f64,
        max: f64,
    }
    StepTimes {
        median: t.median,
        p95: t.p95.unwrap_or(t.max),
        max: t.max,
    }
    .serialize(s)
}

fn mat_vec(a: &DMatrix<f64>, x: &[f64]) -> DVector<f64> {
    a * DVector::from_column_slice(x)
}

/// Runs the closed loop (see the module docs).
///
/// Errors: the controller cannot be built (problem, backend, settings), the
/// plant does not match the problem's dimensions, σ is negative or not
/// finite, or the state becomes non-finite (the loop diverged).
pub fn simulate(problem: &MpcProblem, cfg: &SimulationConfig) -> Result<Simulation, BenchError> {
    simulate_with(problem, cfg, None)
}

/// The reference window a controller sees at each step, when it is not the
/// problem's schedule: `window(k, j, r)` writes the prediction of r_{k+j}
/// made at step k into `r` (j = 0..=N).
pub type WindowFn<'a> = &'a mut dyn FnMut(usize, usize, &mut [f64]);

/// As [`simulate`], with the reference window of each step set by `window`
/// (e.g. a constant-velocity extrapolation of a moving target) instead of
/// the problem's schedule; the tracking error is still measured against
/// the problem's reference list (the true r_k).
pub fn simulate_with(
    problem: &MpcProblem,
    cfg: &SimulationConfig,
    mut window: Option<WindowFn<'_>>,
) -> Result<Simulation, BenchError> {
    if !(cfg.disturbance.is_finite() && cfg.disturbance >= 0.0) {
        return Err(BenchError::Input(format!(
            "--disturbance: must be a finite σ ≥ 0, got {}",
            cfg.disturbance
        )));
    }
    cfg.settings
        .validate()
        .map_err(|e| BenchError::Input(e.to_string()))?;
    let (n, m) = (problem.n(), problem.m());
    let plant = cfg.plant.as_ref().unwrap_or(&problem.model);
    if plant.n() != n || plant.m() != m {
        return Err(BenchError::Input(format!(
            "--plant: the plant has n = {}, m = {}, the problem n = {n}, m = {m}",
            plant.n(),
            plant.m()
        )));
    }
    let (c, d) = match (&plant.c, &problem.model.c) {
        (Some(c), _) => (Some(c.clone()), plant.d_or_zero()),
        (None, Some(c)) => (Some(c.clone()), problem.model.d_or_zero()),
        (None, None) => (None, DMatrix::zeros(0, m)),
    };
    if let Some(c) = &c {
        if problem.p() > 0 && c.nrows() != problem.p() {
            return Err(BenchError::Input(format!(
                "--plant: the plant has p = {} outputs, the problem p = {}",
                c.nrows(),
                problem.p()
            )));
        }
    }
    let output = |x: &[f64], u: Option<&[f64]>| -> Vec<f64> {
        match &c {
            None => Vec::new(),
            Some(c) => {
                let mut y = mat_vec(c, x);
                if let Some(u) = u {
                    y += mat_vec(&d, u);
                }
                y.as_slice().to_vec()
            }
        }
    };

    let mut ctrl = Controller::with_options(
        problem,
        cfg.formulation,
        cfg.backend,
        &cfg.settings,
        cfg.options,
    )
    .map_err(|e| match e {
        mpc_qp::MpcError::Solver(s) => BenchError::from_setup(s),
        other => BenchError::Mpc(other),
    })?;
    let mut noise = Sampler::seeded(cfg.seed);
    let steps = cfg.steps;
    let mut x = Vec::with_capacity(steps + 1);
    let mut u = Vec::with_capacity(steps);
    let mut y = Vec::with_capacity(steps + 1);
    let mut statuses = Vec::with_capacity(steps);
    let mut outcomes = Vec::with_capacity(steps);
    let mut iterations = Vec::with_capacity(steps);
    let mut times = Vec::with_capacity(steps);
    let mut xk = problem.x0.as_slice().to_vec();
    let mut uk = vec![0.0; m];
    for k in 0..steps {
        if let Some(w) = window.as_mut() {
            ctrl.set_references_with(&mut |j, r| w(k, j, r))?;
        }
        let report = ctrl.step_into(&xk, &mut uk).map_err(|e| {
            BenchError::Input(format!(
                "step {k}: the closed loop diverged (the state is not finite): {e}"
            ))
        })?;
        statuses.push(report.status);
        outcomes.push(report.outcome);
        iterations.push(report.iterations);
        times.push(report.step_time_s);
        y.push(output(&xk, Some(&uk)));
        let mut next = mat_vec(&plant.a, &xk) + mat_vec(&plant.b, &uk);
        if cfg.disturbance > 0.0 {
            for v in next.iter_mut() {
                *v += cfg.disturbance * noise.standard_normal();
            }
        }
        x.push(std::mem::replace(&mut xk, next.as_slice().to_vec()));
        u.push(uk.clone());
    }
    if let Some(i) = xk.iter().position(|v| !v.is_finite()) {
        return Err(BenchError::Input(format!(
            "step {steps}: the closed loop diverged (x[{i}] is not finite)"
        )));
    }
    y.push(output(&xk, None));
    x.push(xk);
    let r: Vec<Vec<f64>> = (0..=steps)
        .map(|k| problem.reference_at(k).as_slice().to_vec())
        .collect();
    let (u_lo, u_hi) = ctrl.input_bounds();
    let u_bounds = (u_lo.to_vec(), u_hi.to_vec());

    let track = problem.track;
    let mut sum = 0.0;
    for k in 1..=steps {
        let v = match track {
            Tracking::State => &x[k],
            Tracking::Output => &y[k],
        };
        sum += v
            .iter()
            .zip(&r[k])
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>();
    }
    let tracking_rms = if steps == 0 {
        0.0
    } else {
        (sum / steps as f64).sqrt()
    };
    let max_violation = hard_bound_violation(problem, &x, &u, &y);
    Ok(Simulation {
        backend: cfg.backend,
        formulation: cfg.formulation,
        track,
        sample_time: problem.model.sample_time,
        x,
        u,
        y,
        r,
        statuses,
        outcomes,
        iterations,
        step_time_s: times,
        u_bounds,
        tracking_rms,
        max_violation,
    })
}

impl Simulation {
    /// Number of steps T.
    pub fn steps(&self) -> usize {
        self.u.len()
    }

    /// Statistics of the step times (the 95th percentile of any count;
    /// all zero for T = 0).
    pub fn time_stats(&self) -> TimeStats {
        TimeStats::with_p95_from(&self.step_time_s, 1).unwrap_or(TimeStats {
            median: 0.0,
            min: 0.0,
            max: 0.0,
            p95: Some(0.0),
            samples: 0,
        })
    }

    /// Statistics of the iteration counts.
    pub fn iteration_stats(&self) -> IterationStats {
        let it: Vec<f64> = self.iterations.iter().map(|&i| i as f64).collect();
        IterationStats {
            median: if it.is_empty() { 0.0 } else { median(&it) },
            max: self.iterations.iter().copied().max().unwrap_or(0),
        }
    }

    /// Steps per status name (only the names that occurred).
    pub fn status_counts(&self) -> BTreeMap<String, usize> {
        let mut counts = BTreeMap::new();
        for s in &self.statuses {
            *counts.entry(s.as_str().to_string()).or_insert(0) += 1;
        }
        counts
    }

    /// Steps per failure-policy outcome (`solved`, `budget_accepted`, `fallback`).
    pub fn outcome_counts(&self) -> BTreeMap<String, usize> {
        let mut counts = BTreeMap::new();
        for o in &self.outcomes {
            *counts.entry(o.as_str().to_string()).or_insert(0) += 1;
        }
        counts
    }

    /// The `summary.json` document.
    pub fn summary(&self) -> SimulationSummary {
        SimulationSummary {
            format: SIMULATION_FORMAT,
            steps: self.steps(),
            backend: self.backend.name().to_string(),
            formulation: self.formulation.name().to_string(),
            x: self.x.clone(),
            u: self.u.clone(),
            tracking_rms: self.tracking_rms,
            max_violation: self.max_violation,
            solve_time_s: self.time_stats(),
            iterations: self.iteration_stats(),
            statuses: self.status_counts(),
        }
    }

    /// `trajectory.csv` as text (see the module docs).
    pub fn trajectory_csv(&self) -> String {
        let (n, m) = (
            self.x[0].len(),
            self.u.first().map_or(self.u_bounds.0.len(), Vec::len),
        );
        let (p, q) = (self.y[0].len(), self.r[0].len());
        let mut s = String::from("k");
        let mut head = |name: &str, count: usize| {
            for i in 0..count {
                let _ = write!(s, ",{name}{i}");
            }
        };
        head("x", n);
        head("u", m);
        head("y", p);
        head("r", q);
        s.push_str(",status,solve_time_s\n");
        let join = |s: &mut String, v: &[f64]| {
            for x in v {
                let _ = write!(s, ",{x}");
            }
        };
        for k in 0..=self.steps() {
            let _ = write!(s, "{k}");
            join(&mut s, &self.x[k]);
            if k < self.steps() {
                join(&mut s, &self.u[k]);
            } else {
                s.push_str(&",".repeat(m));
            }
            join(&mut s, &self.y[k]);
            join(&mut s, &self.r[k]);
            if k < self.steps() {
                let _ = writeln!(s, ",{},{}", self.statuses[k], self.step_time_s[k]);
            } else {
                s.push_str(",,\n");
            }
        }
        s
    }

    /// Writes `trajectory.csv`, `summary.json` and (with `plots`) the two SVGs into `dir`.
    pub fn write(&self, dir: &Path, plots: bool) -> Result<(), BenchError> {
        create_dir(dir)?;
        write_text(&dir.join("trajectory.csv"), &self.trajectory_csv())?;
        write_json(&dir.join("summary.json"), &self.summary())?;
        if plots {
            plot_tracking(
                &[(self.backend.name().to_string(), self)],
                &dir.join("outputs.svg"),
                "closed loop",
                None,
            )?;
            plot_inputs(self, &dir.join("inputs.svg"))?;
        }
        Ok(())
    }

    /// The time axis: k·Ts when the sample time is known, k otherwise.
    fn time(&self, k: usize) -> f64 {
        self.sample_time.map_or(k as f64, |ts| k as f64 * ts)
    }

    /// The tracked signal at k (y_k or x_k).
    fn tracked(&self, k: usize) -> &[f64] {
        match self.track {
            Tracking::State => &self.x[k],
            Tracking::Output => &self.y[k],
        }
    }
}

fn plot_error(path: &Path, e: impl std::fmt::Display) -> BenchError {
    BenchError::Io {
        path: path.display().to_string(),
        source: std::io::Error::other(e.to_string()),
    }
}

fn finite_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = 0.05 * (hi - lo).max(1e-9);
    (lo - pad, hi + pad)
}

/// Plots the tracked signal of each run (outputs for output tracking,
/// states otherwise) against the reference of the first run: one SVG, one
/// line per run and component, the reference dashed. `components` selects
/// which components to draw (all when `None`).
pub fn plot_tracking(
    runs: &[(String, &Simulation)],
    path: &Path,
    title: &str,
    components: Option<&[usize]>,
) -> Result<(), BenchError> {
    use plotters::prelude::*;
    let Some((_, first)) = runs.first() else {
        return Ok(());
    };
    let steps = first.steps();
    let (t0, t1) = (0.0, first.time(steps.max(1)));
    let all: Vec<usize> = (0..first.r[0].len()).collect();
    let comps: Vec<usize> = components
        .unwrap_or(&all)
        .iter()
        .copied()
        .filter(|&i| i < first.r[0].len() && i < first.tracked(0).len())
        .collect();
    let comps = &comps;
    let values = runs
        .iter()
        .flat_map(|(_, s)| {
            (0..=s.steps()).flat_map(move |k| comps.iter().map(move |&i| s.tracked(k)[i]))
        })
        .chain(
            first
                .r
                .iter()
                .flat_map(|r| comps.iter().map(move |&i| r[i])),
        );
    let (y0, y1) = finite_range(values);
    let what = match first.track {
        Tracking::State => "x",
        Tracking::Output => "y",
    };
    let root = SVGBackend::new(path, (960, 540)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1, y0..y1)
        .map_err(|e| plot_error(path, e))?;
    chart
        .configure_mesh()
        .x_desc(if first.sample_time.is_some() {
            "t [s]"
        } else {
            "k"
        })
        .y_desc(what)
        .draw()
        .map_err(|e| plot_error(path, e))?;
    for &i in comps {
        let pts: Vec<(f64, f64)> = (0..=steps)
            .map(|k| (first.time(k), first.r[k][i]))
            .collect();
        chart
            .draw_series(DashedLineSeries::new(pts, 6, 4, BLACK.stroke_width(2)))
            .map_err(|e| plot_error(path, e))?
            .label(format!("r{i}"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    }
    let mut color = 0;
    for (name, sim) in runs {
        for &i in comps {
            let c = Palette99::pick(color).to_rgba();
            color += 1;
            let pts: Vec<(f64, f64)> = (0..=sim.steps())
                .map(|k| (sim.time(k), sim.tracked(k)[i]))
                .collect();
            let label = if comps.len() == 1 {
                name.clone()
            } else {
                format!("{name} {what}{i}")
            };
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                .map_err(|e| plot_error(path, e))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(|e| plot_error(path, e))?;
    root.present().map_err(|e| plot_error(path, e))?;
    Ok(())
}

/// Plots the inputs of a run against their (finite) bounds.
pub fn plot_inputs(sim: &Simulation, path: &Path) -> Result<(), BenchError> {
    use plotters::prelude::*;
    let steps = sim.steps();
    let (lo, hi) = &sim.u_bounds;
    let (t0, t1) = (0.0, sim.time(steps.max(1)));
    let values = sim
        .u
        .iter()
        .flatten()
        .copied()
        .chain(lo.iter().copied())
        .chain(hi.iter().copied());
    let (y0, y1) = finite_range(values);
    let root = SVGBackend::new(path, (960, 400)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("inputs ({})", sim.backend), ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1, y0..y1)
        .map_err(|e| plot_error(path, e))?;
    chart
        .configure_mesh()
        .x_desc(if sim.sample_time.is_some() {
            "t [s]"
        } else {
            "k"
        })
        .y_desc("u")
        .draw()
        .map_err(|e| plot_error(path, e))?;
    for i in 0..lo.len() {
        let c = Palette99::pick(i).to_rgba();
        // Zero-order hold: u_k holds on [t_k, t_{k+1}).
        let mut pts = Vec::with_capacity(2 * steps);
        for k in 0..steps {
            pts.push((sim.time(k), sim.u[k][i]));
            pts.push((sim.time(k + 1), sim.u[k][i]));
        }
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(2)))
            .map_err(|e| plot_error(path, e))?
            .label(format!("u{i}"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        for b in [lo[i], hi[i]] {
            if b.is_finite() {
                chart
                    .draw_series(DashedLineSeries::new(
                        vec![(t0, b), (t1, b)],
                        6,
                        4,
                        c.stroke_width(1),
                    ))
                    .map_err(|e| plot_error(path, e))?;
            }
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| plot_error(path, e))?;
    root.present().map_err(|e| plot_error(path, e))?;
    Ok(())
}

/// The settings and policy of the command-line arguments.
pub fn config_from_args(args: &SimulateArgs) -> Result<SimulationConfig, BenchError> {
    let mut settings = CommonSettings {
        max_iter: args.max_iter,
        time_limit: args.time_limit,
        ..CommonSettings::default()
    };
    if let Some(t) = args.tol {
        settings.tol = t;
    }
    settings
        .validate()
        .map_err(|e| BenchError::Input(e.to_string()))?;
    let mut options = ControllerOptions::for_backend(args.backend);
    if let Some(a) = args.accept_budget_exhausted {
        options.accept_budget_exhausted = a;
    }
    let plant = match &args.plant {
        Some(p) => Some(read_problem(p)?.model),
        None => None,
    };
    Ok(SimulationConfig {
        backend: args.backend,
        formulation: args.formulation,
        settings,
        options,
        steps: args.steps,
        plant,
        disturbance: args.disturbance,
        seed: args.seed,
    })
}

/// Runs `mpc-bench simulate` and prints a one-line summary on stderr.
pub fn run(args: &SimulateArgs) -> Result<ExitCode, BenchError> {
    let problem = read_problem(&args.file)?;
    let cfg = config_from_args(args)?;
    let sim = simulate(&problem, &cfg)?;
    sim.write(&args.out, !args.no_plots)?;
    let t = sim.time_stats();
    eprintln!(
        "{} {} T = {}: tracking RMS {:.4e}, max violation {:.2e}, step time median {:.1} µs, p95 {:.1} µs, max {:.1} µs; statuses {:?}; wrote {}",
        sim.backend,
        sim.formulation,
        sim.steps(),
        sim.tracking_rms,
        sim.max_violation,
        t.median * 1e6,
        t.p95.unwrap_or(t.max) * 1e6,
        t.max * 1e6,
        sim.status_counts(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
