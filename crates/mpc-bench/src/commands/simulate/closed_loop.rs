//! The closed loop itself: the configuration, the loop (controller step,
//! plant update, disturbance), and the recorded trajectories (see the
//! [module docs of `simulate`](super) for the definitions).

use mpc_qp::{
    Controller, ControllerOptions, Formulation, Model, MpcError, MpcProblem, OffsetFreeController,
    StepOutcome, StepReport, Tracking,
};
use nalgebra::{DMatrix, DVector};
use qp_backends::{Backend, CommonSettings, Status};

use crate::error::BenchError;
use crate::noise::Sampler;
use crate::violation::hard_bound_violation;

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
    /// Constant disturbances on the plant's input and output.
    pub constant_disturbance: ConstantDisturbance,
}

/// Constant disturbances of the plant from step `from_step` on: `input` is
/// added to the applied input (x⁺ = A x + B(u + d_in)), `output` to the
/// output (y = C x + D u + d_out). Empty vectors for none.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ConstantDisturbance {
    /// d_in (m entries, or empty).
    pub input: Vec<f64>,
    /// d_out (p entries, or empty).
    pub output: Vec<f64>,
    /// The first step k at which they act.
    pub from_step: usize,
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
            constant_disturbance: ConstantDisturbance::default(),
        }
    }
}

/// The controller of a run: on the plant's state, or (offset-free
/// problems) on its measured outputs.
enum LoopController {
    State(Box<Controller>),
    Output(Box<OffsetFreeController>),
}

impl LoopController {
    fn new(problem: &MpcProblem, cfg: &SimulationConfig) -> Result<Self, MpcError> {
        Ok(if problem.offset_free.is_some() {
            LoopController::Output(Box::new(Controller::offset_free_with_options(
                problem,
                cfg.formulation,
                cfg.backend,
                &cfg.settings,
                cfg.options,
            )?))
        } else {
            LoopController::State(Box::new(Controller::with_options(
                problem,
                cfg.formulation,
                cfg.backend,
                &cfg.settings,
                cfg.options,
            )?))
        })
    }
    fn set_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError> {
        match self {
            LoopController::State(c) => c.set_references_with(fill),
            LoopController::Output(c) => c.set_references_with(fill),
        }
    }
    fn step_into(&mut self, measurement: &[f64], out: &mut [f64]) -> Result<StepReport, MpcError> {
        match self {
            LoopController::State(c) => c.step_into(measurement, out),
            LoopController::Output(c) => c.step_into(measurement, out),
        }
    }
    fn input_bounds(&self) -> (&[f64], &[f64]) {
        match self {
            LoopController::State(c) => c.input_bounds(),
            LoopController::Output(c) => c.input_bounds(),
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
    let cd = &cfg.constant_disturbance;
    let p = c.as_ref().map_or(0, |c| c.nrows());
    if !cd.input.is_empty() && cd.input.len() != m {
        return Err(BenchError::Input(format!(
            "--input-disturbance: expected m = {m} values, got {}",
            cd.input.len()
        )));
    }
    if !cd.output.is_empty() && cd.output.len() != p {
        return Err(BenchError::Input(if p == 0 {
            "--output-disturbance: the plant has no outputs (no model.C)".into()
        } else {
            format!(
                "--output-disturbance: expected p = {p} values, got {}",
                cd.output.len()
            )
        }));
    }
    if let Some(v) = cd.input.iter().chain(&cd.output).find(|v| !v.is_finite()) {
        return Err(BenchError::Input(format!(
            "constant disturbance: {v} is not a finite number"
        )));
    }
    let d_in = |k: usize, i: usize| {
        if k >= cd.from_step && !cd.input.is_empty() {
            cd.input[i]
        } else {
            0.0
        }
    };
    let d_out = |k: usize, i: usize| {
        if k >= cd.from_step && !cd.output.is_empty() {
            cd.output[i]
        } else {
            0.0
        }
    };
    // y_k = C x_k + D u + d_out (u = u_k for the record, u_{k−1} for the
    // measurement of an offset-free controller; no D term at k = T).
    let output = |k: usize, x: &[f64], u: Option<&[f64]>| -> Vec<f64> {
        match &c {
            None => Vec::new(),
            Some(c) => {
                let mut y = mat_vec(c, x);
                if let Some(u) = u {
                    y += mat_vec(&d, u);
                }
                for (i, v) in y.iter_mut().enumerate() {
                    *v += d_out(k, i);
                }
                y.as_slice().to_vec()
            }
        }
    };

    let mut ctrl = LoopController::new(problem, cfg).map_err(|e| match e {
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
    let mut u_before = problem.u_prev.as_slice().to_vec();
    let by_output = matches!(ctrl, LoopController::Output(_));
    for k in 0..steps {
        if let Some(w) = window.as_mut() {
            ctrl.set_references_with(&mut |j, r| w(k, j, r))?;
        }
        let measured = if by_output {
            output(k, &xk, Some(&u_before))
        } else {
            xk.clone()
        };
        let report = ctrl.step_into(&measured, &mut uk).map_err(|e| {
            BenchError::Input(format!(
                "step {k}: the closed loop diverged (the state is not finite): {e}"
            ))
        })?;
        statuses.push(report.status);
        outcomes.push(report.outcome);
        iterations.push(report.iterations);
        times.push(report.step_time_s);
        y.push(output(k, &xk, Some(&uk)));
        let applied: Vec<f64> = (0..m).map(|i| uk[i] + d_in(k, i)).collect();
        let mut next = mat_vec(&plant.a, &xk) + mat_vec(&plant.b, &applied);
        u_before.copy_from_slice(&uk);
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
    y.push(output(steps, &xk, None));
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

    /// The time axis: k·Ts when the sample time is known, k otherwise.
    pub(super) fn time(&self, k: usize) -> f64 {
        self.sample_time.map_or(k as f64, |ts| k as f64 * ts)
    }

    /// The tracked signal at k (y_k or x_k).
    pub(super) fn tracked(&self, k: usize) -> &[f64] {
        match self.track {
            Tracking::State => &self.x[k],
            Tracking::Output => &self.y[k],
        }
    }
}
