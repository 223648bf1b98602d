//! The embeddable receding-horizon controller: one QP built once, updated in
//! place and re-solved at every sample.
//!
//! ```text
//! loop { x = measure(); u = controller.step(&x)?; apply(u) }
//! ```
//!
//! # What a step does
//! At sample k (the step counter, starting at 0), [`Controller::step`] with
//! the measured state x (for the data-driven controller, the measured output
//! instead: see [below](#data-driven-control)):
//!
//! 1. checks x (length n, every entry finite; otherwise an `Err`, and
//!    nothing changes);
//! 2. updates the QP in place: x₀ = x, u_prev = the input applied at the
//!    previous step (the problem's `u_prev` at k = 0), the reference window
//!    r_k..r_{k+N} and the input-reference window ū_k..ū_{k+N−1} taken from
//!    the problem's lists by **absolute time** (the last entry held, zeros
//!    for an empty list) — unless a window was set by hand
//!    ([`Controller::set_reference_window`], [`Controller::set_references_with`],
//!    and the `u_` variants), which then stays until replaced or until
//!    [`Controller::follow_reference_schedule`];
//! 3. pushes q, l, u into the backend (`update_q`, `update_bounds`; P and A
//!    never change);
//! 4. warm-starts, when the backend takes a warm start
//!    ([`qp_backends::Capabilities::warm_start`]) and a previous plan
//!    exists, from the previous plan shifted one step
//!    ([`MpcFormulation::shift`]) and its multipliers shifted likewise (each
//!    block of constraint rows — dynamics, input and rate rows, state and
//!    output rows, slack rows, terminal-set rows, as the formulation records them in
//!    [`MpcFormulation::row_blocks`] — moved one step earlier, the last repeated);
//! 5. solves, and returns u_0 of the accepted plan (see below); the applied
//!    input becomes u_prev of the next step and the counter advances.
//!
//! # Failure policy
//! A solve is **accepted** when its status is `solved` or
//! `solved_inaccurate`, or — with [`ControllerOptions::accept_budget_exhausted`]
//! — `max_iterations` or `time_limit`, and in every case only when the
//! returned z is entirely finite. The accepted z becomes the plan.
//!
//! Otherwise (infeasible, dual infeasible, numerical error, an exhausted
//! budget not accepted, a non-finite z, or an `Err` from the backend, which
//! is reported as `numerical_error` and kept in [`Controller::last_error`])
//! the step **falls back**: the previous plan is shifted one step and its
//! first input is used (after repeated failures the plan keeps shifting, its
//! last input held); before any plan exists, the previous input u_prev is
//! held.
//!
//! Whatever the outcome, the returned input is **clipped** to the input
//! bounds and to u_prev + [du_min, du_max] (when the two boxes do not
//! intersect — only possible when u_prev itself violates the input bounds —
//! to the input bounds alone). It is therefore always finite and satisfies
//! the hard input bounds; for an accepted exact solve the clip changes it by
//! at most the solver's tolerance. [`StepReport`] says which case applied.
//! Nothing panics, and a NaN state is an `Err`, not a panic.
//!
//! Subgradient backends run a fixed budget per sample by design (the
//! paper's "online" method, §5) and return `max_iterations` with a usable
//! best iterate: [`ControllerOptions::for_backend`] accepts an exhausted
//! budget for a backend whose capabilities say so
//! ([`qp_backends::Capabilities::budget_iterate_usable`]: `subgradient`
//! and `subgradient-pd`) and refuses it for the others (an interior-point
//! iterate cut short is not a plan).
//!
//! # Data-driven control
//! The same controller drives the data-driven QP ([`DataDrivenMpc`], the
//! predictor of [`crate::data_driven`] in place of the model): build it with
//! [`Controller::data_driven`] (the type is [`DataDrivenController`]). Its
//! per-step measurement is not a state but the latest measured **output**:
//! at sample k, `step(y)` takes y = y_{k−1}, the output of the last sample,
//! i.e. the response to u_{k−1} = u_prev (the input the previous step
//! returned, or the problem's `u_prev` at k = 0), in the data's own
//! convention y_j = C x_j + D u_j. The step then
//!
//! 1. checks y (length p, finite; otherwise an `Err`, and nothing changes);
//! 2. appends the completed sample (u_prev, y) to the past window
//!    (u_p, y_p) of the last L samples, which the controller keeps itself
//!    (a shift buffer made at construction), dropping the oldest, and
//!    recomputes the QP vectors in place (the free response
//!    f = Φ_up u_p + Φ_yp y_p, q, the rate rows of step 0, the output rows);
//!    the reference windows are set by absolute time exactly as above;
//! 3. to 5. as above: push q, l, u; warm start from the shifted plan
//!    ([`DataDrivenMpc::shift`]) and its multipliers (input, rate and output
//!    rows each shifted a step); solve; the same failure policy and clip.
//!
//! The window starts at zeros (a plant at rest at the origin) or is set by
//! [`Controller::set_past`]: the L samples *before* the pending one, i.e.
//! u_{k−L−1..k−2}, y_{k−L−1..k−2} for the next step k, whose `step(y_{k−1})`
//! completes the pending sample with u_prev = u_{k−1}
//! ([`Controller::set_u_prev`], or the problem's `u_prev`). Handing over
//! from a log that ends with the complete sample (u_{t−1}, y_{t−1}):
//! `set_past` with the L samples ending at t−2, `set_u_prev(u_{t−1})`, then
//! `step(y_{t−1})` returns u_t. For noise-free data of a linear system (see
//! [`crate::data_driven::mpc`] for the conditions) the inputs equal those of
//! the model-based controller started at the state x_t the data reached.
//!
//! # Allocation
//! [`Controller::step`] and [`Controller::step_into`] allocate nothing on
//! the normal path (every buffer is made by the constructor), given a
//! backend whose updates and solve allocate nothing (the native backends);
//! only a backend `Err` (stored for [`Controller::last_error`]) may allocate.

use std::time::Instant;

use nalgebra::DVector;
use qp_backends::{Backend, CommonSettings, Qp, QpSolver, SolveSummary, SolverError, Status};

use crate::data_driven::{DataDrivenMpc, Predictor};
use crate::error::MpcError;
use crate::formulation::params::{check_len, check_vec};
use crate::formulation::rows::{shift_blocks, FamilyBounds};
use crate::formulation::{Formulation, MpcFormulation, MpcQp};
use crate::offset_free::OffsetFreeQp;
use crate::problem::MpcProblem;

mod sealed {
    /// Only this crate's QPs drive a [`super::Controller`].
    pub trait Sealed {}
    impl Sealed for crate::formulation::MpcQp {}
    impl Sealed for crate::data_driven::DataDrivenMpc {}
    impl Sealed for crate::offset_free::OffsetFreeQp {}
}

/// The QP a [`Controller`] drives: built once, then at every sample
/// updated in place from a measurement, warm-started and re-solved.
///
/// Implemented by the model-based formulations ([`MpcQp`]: the measurement
/// is the state x) and by the data-driven QP ([`DataDrivenMpc`]: the
/// measurement is the output of the last sample). The controller's step,
/// failure policy and clip are written once against this trait. Sealed:
/// the policy relies on the in-place semantics of exactly these QPs.
pub trait ControlledQp: sealed::Sealed {
    /// What the QP is: `sparse`, `condensed` or `data-driven`.
    fn kind(&self) -> &'static str;

    /// The QP with the vectors of the last update.
    fn current_qp(&self) -> &Qp;

    /// Loads one sample in place: the checked measurement (finite, of the
    /// right length), u_prev (the input applied over the last sample) and
    /// the reference windows (flat: r_k..r_{k+N}, ū_k..ū_{k+N−1}), with one
    /// recomputation of the QP.
    fn load_step(
        &mut self,
        measurement: &[f64],
        u_prev: &[f64],
        refs: &[f64],
        urefs: &[f64],
    ) -> Result<(), MpcError>;

    /// The current window r_k..r_{k+N} (j = 0..=N).
    fn reference_at(&self, j: usize) -> Option<&[f64]>;

    /// The current window ū_k..ū_{k+N−1} (j = 0..N−1).
    fn u_reference_at(&self, j: usize) -> Option<&[f64]>;

    /// The solution z moved one step earlier (the warm start and the
    /// fallback plan), into `out` of the same length; allocation-free.
    fn shift_solution(&self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError>;

    /// The inputs u_0..u_{N−1} of a solution z into `out` (N·m), with the
    /// current measurement; allocation-free.
    fn plan_inputs(&mut self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        out.copy_from_slice(&z[..out.len()]);
        Ok(())
    }

    /// Whether the input-reference window is the caller's (false when the
    /// QP sets ū itself: the offset-free target); the controller then
    /// refuses to have it set by hand.
    fn takes_u_reference(&self) -> bool {
        true
    }

    /// Back to the state before the first step (an estimator's initial
    /// estimate); called by [`Controller::reset`].
    fn restart(&mut self) {}
}

impl ControlledQp for MpcQp {
    fn kind(&self) -> &'static str {
        self.formulation().name()
    }
    fn current_qp(&self) -> &Qp {
        self.qp()
    }
    fn load_step(
        &mut self,
        x: &[f64],
        u_prev: &[f64],
        refs: &[f64],
        urefs: &[f64],
    ) -> Result<(), MpcError> {
        self.update_step(x, u_prev, refs, urefs)
    }
    fn reference_at(&self, j: usize) -> Option<&[f64]> {
        self.reference(j)
    }
    fn u_reference_at(&self, j: usize) -> Option<&[f64]> {
        self.u_reference(j)
    }
    fn shift_solution(&self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        self.shift(z, out)
    }
    fn plan_inputs(&mut self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        self.inputs_into(z, out)
    }
}

impl ControlledQp for DataDrivenMpc {
    fn kind(&self) -> &'static str {
        "data-driven"
    }
    fn current_qp(&self) -> &Qp {
        self.qp()
    }
    /// Sets the windows, then appends the sample (u_prev, y) to the past
    /// window (see [`DataDrivenMpc::push_sample`]).
    fn load_step(
        &mut self,
        y: &[f64],
        u_prev: &[f64],
        refs: &[f64],
        urefs: &[f64],
    ) -> Result<(), MpcError> {
        let (p, m) = (self.n_outputs(), self.n_inputs());
        self.set_references_with(&mut |j, r| r.copy_from_slice(&refs[j * p..(j + 1) * p]))?;
        self.set_u_references_with(&mut |j, u| u.copy_from_slice(&urefs[j * m..(j + 1) * m]))?;
        self.push_sample(u_prev, y)
    }
    fn reference_at(&self, j: usize) -> Option<&[f64]> {
        let p = self.n_outputs();
        self.reference().get(j * p..(j + 1) * p)
    }
    fn u_reference_at(&self, j: usize) -> Option<&[f64]> {
        let m = self.n_inputs();
        self.u_reference().get(j * m..(j + 1) * m)
    }
    fn shift_solution(&self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        self.shift(z, out)
    }
}

/// How the controller treats a solve that ran out of its budget, and
/// whether it warm-starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ControllerOptions {
    /// Accept the returned iterate of a `max_iterations` or `time_limit`
    /// solve as the plan (clipped to the input bounds like every input).
    /// Meant for the subgradient backends, whose fixed per-sample budget is
    /// the design; default `false`.
    pub accept_budget_exhausted: bool,
    /// Warm-start the backend from the shifted previous plan when it takes
    /// a warm start; default `true`.
    pub warm_start: bool,
    /// The memory budget of the QP build and the backend's setup, in bytes
    /// ([`crate::formulation::budget`]); default
    /// [`crate::DEFAULT_MAX_MEMORY`].
    pub max_memory: u64,
}

impl Default for ControllerOptions {
    fn default() -> Self {
        Self {
            accept_budget_exhausted: false,
            warm_start: true,
            max_memory: crate::DEFAULT_MAX_MEMORY,
        }
    }
}

impl ControllerOptions {
    /// The default policy for a backend: an exhausted budget is accepted
    /// when the backend's budget-limited iterate is usable
    /// ([`qp_backends::Capabilities::budget_iterate_usable`]); warm start on.
    pub fn for_backend(backend: Backend) -> Self {
        Self {
            accept_budget_exhausted: backend.capabilities().budget_iterate_usable,
            ..Self::default()
        }
    }
}

/// Which case of the failure policy produced a step's input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StepOutcome {
    /// The solve succeeded (`solved` or `solved_inaccurate`); u_0 of its plan.
    Solved,
    /// The budget ran out and the iterate was accepted
    /// ([`ControllerOptions::accept_budget_exhausted`]); u_0 of that iterate.
    BudgetAccepted,
    /// The solve failed: the first input of the shifted previous plan (or
    /// the held u_prev before any plan exists).
    Fallback,
}

impl StepOutcome {
    /// `solved`, `budget_accepted` or `fallback`.
    pub fn as_str(self) -> &'static str {
        match self {
            StepOutcome::Solved => "solved",
            StepOutcome::BudgetAccepted => "budget_accepted",
            StepOutcome::Fallback => "fallback",
        }
    }
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// The sample index k of this step (0 for the first).
    pub k: usize,
    /// The backend's status (`numerical_error` when the backend returned an `Err`).
    pub status: Status,
    /// Which case of the failure policy applied.
    pub outcome: StepOutcome,
    /// The backend's iteration count (0 after an `Err`).
    pub iterations: usize,
    /// The backend's solve seconds (0 after an `Err`).
    pub solve_time_s: f64,
    /// Wall-clock seconds of the whole step: QP update, warm start, solve, policy.
    pub step_time_s: f64,
    /// Whether clipping to the input and rate bounds changed the input by
    /// more than 1e-9 in some entry.
    pub clipped: bool,
}

/// The receding-horizon controller (see the [module docs](self) for the
/// step, the failure policy and the allocation guarantee).
///
/// `Controller` (= `Controller<MpcQp>`) drives a model-based formulation and
/// steps on the measured state; [`DataDrivenController`]
/// (= `Controller<DataDrivenMpc>`) drives the data-driven QP and steps on
/// the measured output. Both share the step and the failure policy.
pub struct Controller<F: ControlledQp = MpcQp> {
    qp: F,
    solver: Box<dyn QpSolver>,
    options: ControllerOptions,
    measurement: &'static str,
    n: usize,
    m: usize,
    rl: usize,
    horizon: usize,
    reference: Vec<DVector<f64>>,
    u_reference: Vec<DVector<f64>>,
    manual_reference: bool,
    manual_u_reference: bool,
    /// The windows loaded at the next step (r_k..r_{k+N}, ū_k..ū_{k+N−1},
    /// flat), and their scratch for the hand setters.
    refs: Vec<f64>,
    urefs: Vec<f64>,
    window_scratch: Vec<f64>,
    u_lo: Vec<f64>,
    u_hi: Vec<f64>,
    du_lo: Vec<f64>,
    du_hi: Vec<f64>,
    u_prev_initial: Vec<f64>,
    u_prev: Vec<f64>,
    plan: Vec<f64>,
    /// The plan's inputs u_0..u_{N−1} (z may hold other coordinates: the
    /// pre-stabilized condensed form's v).
    plan_u: Vec<f64>,
    plan_y: Vec<f64>,
    have_plan: bool,
    z_ws: Vec<f64>,
    y_ws: Vec<f64>,
    /// The constraint-row blocks of the QP (the shift of the multipliers).
    y_blocks: Vec<(usize, usize, usize)>,
    u_out: Vec<f64>,
    k: usize,
    last: Option<StepReport>,
    last_summary: Option<SolveSummary>,
    last_error: Option<SolverError>,
}

/// The receding-horizon controller on the data-driven QP (see the
/// [module docs](self#data-driven-control)).
pub type DataDrivenController = Controller<DataDrivenMpc>;

/// The offset-free controller: steps on measured outputs, estimates a
/// constant disturbance and tracks without offset (see
/// [`crate::offset_free`] and [`Controller::offset_free`]).
pub type OffsetFreeController = Controller<OffsetFreeQp>;

impl<F: ControlledQp> std::fmt::Debug for Controller<F> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Controller")
            .field("backend", &self.solver.backend())
            .field("formulation", &self.qp.kind())
            .field("options", &self.options)
            .field("k", &self.k)
            .field("u_prev", &self.u_prev)
            .field("last", &self.last)
            .finish_non_exhaustive()
    }
}

impl Controller<MpcQp> {
    /// Builds the QP of `problem` in `formulation` and sets `backend` up on
    /// it with `settings`; the policy is [`ControllerOptions::for_backend`].
    ///
    /// Errors: the problem cannot be formulated, or the backend cannot be
    /// set up (not built, invalid settings, ...).
    pub fn new(
        problem: &MpcProblem,
        formulation: Formulation,
        backend: Backend,
        settings: &CommonSettings,
    ) -> Result<Self, MpcError> {
        Self::with_options(
            problem,
            formulation,
            backend,
            settings,
            ControllerOptions::for_backend(backend),
        )
    }

    /// As [`Controller::new`] with an explicit policy.
    pub fn with_options(
        problem: &MpcProblem,
        formulation: Formulation,
        backend: Backend,
        settings: &CommonSettings,
        options: ControllerOptions,
    ) -> Result<Self, MpcError> {
        Self::with_solver(
            problem,
            formulation,
            |qp| backend.setup(qp, settings),
            options,
        )
    }

    /// Builds the QP and hands it to `factory`, which sets up any
    /// [`QpSolver`] on it (a backend with its own settings, a custom solver).
    pub fn with_solver<F>(
        problem: &MpcProblem,
        formulation: Formulation,
        factory: F,
        options: ControllerOptions,
    ) -> Result<Self, MpcError>
    where
        F: FnOnce(&Qp) -> Result<Box<dyn QpSolver>, SolverError>,
    {
        if problem.offset_free.is_some() {
            return Err(MpcError::Invalid {
                key: "offset_free".into(),
                reason: "the problem asks for offset-free tracking: build the controller with \
                         Controller::offset_free, which steps on measured outputs"
                    .into(),
            });
        }
        let build = crate::BuildOptions {
            max_memory: options.max_memory,
        };
        let qp = MpcQp::build_with(problem, formulation, &build)?;
        let y_blocks = qp.row_blocks().to_vec();
        Self::from_parts(qp, factory, options, problem, "x", problem.n(), y_blocks)
    }

    /// Number of states n (the length of the measurement).
    pub fn n_states(&self) -> usize {
        self.n
    }
}

impl Controller<OffsetFreeQp> {
    /// The offset-free controller of a problem with `offset_free` (see
    /// [`crate::offset_free`]): builds the formulation and the estimator,
    /// sets `backend` up with `settings`; the policy is
    /// [`ControllerOptions::for_backend`]. Its step takes the measured
    /// output y_k = C x_k + D u_{k−1} (+ the disturbance) of the sample, not
    /// the state.
    ///
    /// Errors: the problem has no `offset_free` key or cannot be formulated,
    /// or the backend cannot be set up.
    pub fn offset_free(
        problem: &MpcProblem,
        formulation: Formulation,
        backend: Backend,
        settings: &CommonSettings,
    ) -> Result<Self, MpcError> {
        Self::offset_free_with_options(
            problem,
            formulation,
            backend,
            settings,
            ControllerOptions::for_backend(backend),
        )
    }

    /// As [`Controller::offset_free`] with an explicit policy.
    pub fn offset_free_with_options(
        problem: &MpcProblem,
        formulation: Formulation,
        backend: Backend,
        settings: &CommonSettings,
        options: ControllerOptions,
    ) -> Result<Self, MpcError> {
        Self::offset_free_with_solver(
            problem,
            formulation,
            |qp| backend.setup(qp, settings),
            options,
        )
    }

    /// Builds the offset-free QP and hands it to `factory`, which sets up any
    /// [`QpSolver`] on it.
    pub fn offset_free_with_solver<G>(
        problem: &MpcProblem,
        formulation: Formulation,
        factory: G,
        options: ControllerOptions,
    ) -> Result<Self, MpcError>
    where
        G: FnOnce(&Qp) -> Result<Box<dyn QpSolver>, SolverError>,
    {
        let qp = OffsetFreeQp::new(problem, formulation)?;
        let y_blocks = qp.formulation().row_blocks().to_vec();
        Self::from_parts(qp, factory, options, problem, "y", problem.p(), y_blocks)
    }

    /// The estimate (x̂, d̂) of the last step (x0 and zero before the first).
    pub fn estimate(&self) -> (&[f64], &[f64]) {
        (self.qp.state_estimate(), self.qp.disturbance_estimate())
    }

    /// The steady-state target (x_s, u_s) of the last step for r_k.
    pub fn target(&self) -> (&[f64], &[f64]) {
        self.qp.target()
    }

    /// Number of outputs p (the length of the measurement).
    pub fn n_outputs(&self) -> usize {
        self.n
    }
}

impl Controller<DataDrivenMpc> {
    /// The data-driven controller: builds [`DataDrivenMpc::new`]`(predictor,
    /// problem)` and sets `backend` up on it with `settings`; the policy is
    /// [`ControllerOptions::for_backend`]. The past window starts at zeros
    /// (see [`Controller::set_past`]).
    ///
    /// `problem` supplies the horizon, the weights, the bounds on u, Δu and
    /// y, u_prev and the reference schedules; its model and x0 are not used.
    /// Errors: the problem does not fit the predictor (see
    /// [`DataDrivenMpc::new`]), or the backend cannot be set up.
    pub fn data_driven(
        predictor: &Predictor,
        problem: &MpcProblem,
        backend: Backend,
        settings: &CommonSettings,
    ) -> Result<Self, MpcError> {
        Self::data_driven_with_options(
            predictor,
            problem,
            backend,
            settings,
            ControllerOptions::for_backend(backend),
        )
    }

    /// As [`Controller::data_driven`] with an explicit policy.
    pub fn data_driven_with_options(
        predictor: &Predictor,
        problem: &MpcProblem,
        backend: Backend,
        settings: &CommonSettings,
        options: ControllerOptions,
    ) -> Result<Self, MpcError> {
        Self::data_driven_with_solver(
            predictor,
            problem,
            |qp| backend.setup(qp, settings),
            options,
        )
    }

    /// Builds the data-driven QP and hands it to `factory`, which sets up
    /// any [`QpSolver`] on it.
    pub fn data_driven_with_solver<G>(
        predictor: &Predictor,
        problem: &MpcProblem,
        factory: G,
        options: ControllerOptions,
    ) -> Result<Self, MpcError>
    where
        G: FnOnce(&Qp) -> Result<Box<dyn QpSolver>, SolverError>,
    {
        let qp = DataDrivenMpc::new(predictor, problem)?;
        let blocks = qp.row_blocks();
        let p = predictor.p();
        Self::from_parts(qp, factory, options, problem, "y", p, blocks)
    }

    /// Sets the past window: u_p = (u_{k−L−1}, …, u_{k−2}) (m·L) and
    /// y_p = (y_{k−L−1}, …, y_{k−2}) (p·L), oldest first, the L samples before
    /// the pending one (u_prev, y_{k−1}) that the next `step(y_{k−1})`
    /// completes (see the [module docs](self#data-driven-control)). Errors
    /// on a wrong length or a non-finite entry; then nothing changes.
    pub fn set_past(&mut self, u_p: &[f64], y_p: &[f64]) -> Result<(), MpcError> {
        let (m, p, l) = (self.m, self.n, self.qp.past());
        check_vec("u_p", u_p, m * l)?;
        check_vec("y_p", y_p, p * l)?;
        self.qp.set_past(u_p, y_p)
    }

    /// The past window as the QP holds it after the last step or
    /// [`Controller::set_past`]: (u_p, y_p), oldest first.
    pub fn past(&self) -> (&[f64], &[f64]) {
        (self.qp.past_inputs(), self.qp.past_outputs())
    }

    /// Number of outputs p (the length of the measurement).
    pub fn n_outputs(&self) -> usize {
        self.n
    }
}

impl<F: ControlledQp> Controller<F> {
    /// Sets `factory`'s solver up on the QP of `qp` and makes every buffer.
    fn from_parts<G>(
        qp: F,
        factory: G,
        options: ControllerOptions,
        problem: &MpcProblem,
        measurement: &'static str,
        n: usize,
        y_blocks: Vec<(usize, usize, usize)>,
    ) -> Result<Self, MpcError>
    where
        G: FnOnce(&Qp) -> Result<Box<dyn QpSolver>, SolverError>,
    {
        let solver = factory(qp.current_qp())?;
        let (nz, nc) = (qp.current_qp().n(), qp.current_qp().m());
        if solver.qp().n() != nz || solver.qp().m() != nc {
            return Err(MpcError::DimensionMismatch {
                what: "solver QP (variables + constraints)",
                expected: nz + nc,
                got: solver.qp().n() + solver.qp().m(),
            });
        }
        let (m, rl, horizon) = (problem.m(), problem.reference_len(), problem.horizon);
        let c = &problem.constraints;
        let ub = FamilyBounds::new(&c.u_min, &c.u_max, m);
        let dub = FamilyBounds::new(&c.du_min, &c.du_max, m);
        let u_prev = problem.u_prev.as_slice().to_vec();
        let mut refs = Vec::with_capacity((horizon + 1) * rl);
        for j in 0..=horizon {
            refs.extend_from_slice(qp.reference_at(j).unwrap_or(&vec![0.0; rl]));
        }
        let mut urefs = Vec::with_capacity(horizon * m);
        for j in 0..horizon {
            urefs.extend_from_slice(qp.u_reference_at(j).unwrap_or(&vec![0.0; m]));
        }
        Ok(Self {
            qp,
            solver,
            options,
            measurement,
            n,
            m,
            rl,
            horizon,
            reference: problem.reference.clone(),
            u_reference: problem.u_reference.clone(),
            manual_reference: false,
            manual_u_reference: false,
            refs,
            urefs,
            window_scratch: vec![0.0; (horizon + 1) * rl.max(m)],
            u_lo: ub.lo,
            u_hi: ub.hi,
            du_lo: dub.lo,
            du_hi: dub.hi,
            u_prev_initial: u_prev.clone(),
            u_prev,
            plan: vec![0.0; nz],
            plan_u: vec![0.0; horizon * m],
            plan_y: vec![0.0; nc],
            have_plan: false,
            z_ws: vec![0.0; nz],
            y_ws: vec![0.0; nc],
            y_blocks,
            u_out: vec![0.0; m],
            k: 0,
            last: None,
            last_summary: None,
            last_error: None,
        })
    }

    /// One sample: update the QP with the measurement `x` (the measured
    /// state, or for a [`DataDrivenController`] the output y of the last
    /// sample), solve, and return the input to apply (length m; see the
    /// module docs).
    ///
    /// Errors only for a bad measurement (wrong length, a non-finite entry;
    /// for a data-driven controller also an output so large that the QP
    /// vectors overflow), in which case nothing changes; every solver
    /// outcome is an `Ok` input.
    pub fn step(&mut self, x: &[f64]) -> Result<&[f64], MpcError> {
        self.run_step(x)?;
        Ok(&self.u_out)
    }

    /// As [`Controller::step`], writing the input into `out` (length m) and
    /// returning the report of the step.
    pub fn step_into(&mut self, x: &[f64], out: &mut [f64]) -> Result<StepReport, MpcError> {
        check_len("out", out.len(), self.m)?;
        let report = self.run_step(x)?;
        out.copy_from_slice(&self.u_out);
        Ok(report)
    }

    fn run_step(&mut self, x: &[f64]) -> Result<StepReport, MpcError> {
        let start = Instant::now();
        check_vec(self.measurement, x, self.n)?;
        let k = self.k;
        if !self.manual_reference {
            let rl = self.rl;
            for (j, r) in self.refs.chunks_exact_mut(rl.max(1)).enumerate() {
                held_into(&self.reference, k + j, rl, r);
            }
        }
        if !self.manual_u_reference {
            let m = self.m;
            for (j, u) in self.urefs.chunks_exact_mut(m.max(1)).enumerate() {
                held_into(&self.u_reference, k + j, m, u);
            }
        }
        self.qp
            .load_step(x, &self.u_prev, &self.refs, &self.urefs)?;

        let (status, iterations, solve_time_s, accepted) = match self.push_and_solve() {
            Ok(summary) => {
                self.last_summary = Some(summary);
                let sol = self.solver.solution();
                let finite = sol.z.len() == self.plan.len() && sol.z.iter().all(|v| v.is_finite());
                let budget = matches!(summary.status, Status::MaxIterations | Status::TimeLimit);
                let outcome = if !finite {
                    None
                } else if summary.status.has_solution() {
                    Some(StepOutcome::Solved)
                } else if budget && self.options.accept_budget_exhausted {
                    Some(StepOutcome::BudgetAccepted)
                } else {
                    None
                };
                if outcome.is_some() {
                    self.plan.copy_from_slice(sol.z);
                    if sol.y.len() == self.plan_y.len() && sol.y.iter().all(|v| v.is_finite()) {
                        self.plan_y.copy_from_slice(sol.y);
                    } else {
                        self.plan_y.fill(0.0);
                    }
                    self.have_plan = true;
                }
                (
                    summary.status,
                    summary.iterations,
                    summary.solve_time_s,
                    outcome,
                )
            }
            Err(e) => {
                self.last_summary = None;
                self.last_error = Some(e);
                (Status::NumericalError, 0, 0.0, None)
            }
        };
        let outcome = match accepted {
            Some(o) => o,
            None => {
                if self.have_plan {
                    self.shift_plan()?;
                    self.plan.copy_from_slice(&self.z_ws);
                    self.plan_y.copy_from_slice(&self.y_ws);
                }
                StepOutcome::Fallback
            }
        };
        if self.have_plan {
            self.qp.plan_inputs(&self.plan, &mut self.plan_u)?;
            self.u_out.copy_from_slice(&self.plan_u[..self.m]);
        } else {
            self.u_out.copy_from_slice(&self.u_prev);
        }
        let clipped = self.clip_output();
        self.u_prev.copy_from_slice(&self.u_out);
        self.k += 1;
        let report = StepReport {
            k,
            status,
            outcome,
            iterations,
            solve_time_s,
            step_time_s: start.elapsed().as_secs_f64(),
            clipped,
        };
        self.last = Some(report);
        Ok(report)
    }

    fn push_and_solve(&mut self) -> Result<SolveSummary, SolverError> {
        let qp = self.qp.current_qp();
        self.solver.update_q(qp.q())?;
        self.solver.update_bounds(qp.l(), qp.u())?;
        if self.options.warm_start
            && self.have_plan
            && self.solver.capabilities().warm_start
            && self.shift_plan().is_ok()
        {
            // A refused warm start leaves the backend's own start: not a failure.
            let _ = self.solver.warm_start(&self.z_ws, &self.y_ws);
        }
        self.solver.solve()
    }

    /// Shifted plan into `z_ws`, shifted multipliers into `y_ws`.
    fn shift_plan(&mut self) -> Result<(), MpcError> {
        self.qp.shift_solution(&self.plan, &mut self.z_ws)?;
        shift_blocks(&self.plan_y, &mut self.y_ws, &self.y_blocks)?;
        Ok(())
    }

    fn clip_output(&mut self) -> bool {
        let mut clipped = false;
        for i in 0..self.m {
            let lo_rate = self.u_prev[i] + self.du_lo[i];
            let hi_rate = self.u_prev[i] + self.du_hi[i];
            let mut lo = self.u_lo[i].max(lo_rate);
            let mut hi = self.u_hi[i].min(hi_rate);
            // Bounds are ±∞ or finite and u_prev is finite: no NaN here.
            if lo > hi {
                lo = self.u_lo[i];
                hi = self.u_hi[i];
            }
            let v = self.u_out[i];
            let c = if v < lo {
                lo
            } else if v > hi {
                hi
            } else {
                v
            };
            // Finite in any case: v is finite, and a clamp to an infinite side never applies.
            if (c - v).abs() > 1e-9 {
                clipped = true;
            }
            self.u_out[i] = c;
        }
        clipped
    }

    /// Sets the reference window r_k..r_{k+N} of the coming steps by hand:
    /// `window[j]` is r_{k+j} (length n for state tracking, p for output
    /// tracking), the last entry held when fewer than N + 1 are given. It is
    /// loaded by the next step (with the measurement, one recomputation of
    /// the QP) and stays until replaced or until
    /// [`Controller::follow_reference_schedule`].
    pub fn set_reference_window(&mut self, window: &[DVector<f64>]) -> Result<(), MpcError> {
        check_window("reference window", window, self.rl)?;
        let rl = self.rl;
        self.set_references_with(&mut |j, r| held_into(window, j, rl, r))
    }

    /// Sets the reference window in place: `fill(j, r)` overwrites r_{k+j}
    /// (j = 0..=N, holding the current value); allocation-free. The window
    /// is loaded and stays like [`Controller::set_reference_window`]'s; on a
    /// non-finite entry nothing changes and an error is returned.
    pub fn set_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError> {
        fill_window(
            &mut self.refs,
            &mut self.window_scratch,
            self.rl,
            "reference",
            fill,
        )?;
        self.manual_reference = true;
        Ok(())
    }

    /// Sets the input-reference window ū_k..ū_{k+N−1} by hand (length m
    /// each, last entry held), like [`Controller::set_reference_window`].
    pub fn set_u_reference_window(&mut self, window: &[DVector<f64>]) -> Result<(), MpcError> {
        check_window("u_reference window", window, self.m)?;
        let m = self.m;
        self.set_u_references_with(&mut |j, u| held_into(window, j, m, u))
    }

    /// Sets the input-reference window in place (j = 0..N−1), like
    /// [`Controller::set_references_with`].
    pub fn set_u_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError> {
        if !self.qp.takes_u_reference() {
            return Err(MpcError::Invalid {
                key: "u_reference".into(),
                reason: "offset-free tracking sets the input reference to the steady-state \
                         target u_s at every step; it cannot be set"
                    .into(),
            });
        }
        fill_window(
            &mut self.urefs,
            &mut self.window_scratch,
            self.m,
            "u_reference",
            fill,
        )?;
        self.manual_u_reference = true;
        Ok(())
    }

    /// Replaces the reference list indexed by absolute time (entry k is
    /// r_k, last entry held, empty for zeros) and follows it again.
    pub fn set_reference_schedule(&mut self, reference: Vec<DVector<f64>>) -> Result<(), MpcError> {
        if !reference.is_empty() {
            check_window("reference", &reference, self.rl)?;
        }
        self.reference = reference;
        self.manual_reference = false;
        Ok(())
    }

    /// Replaces the input-reference list indexed by absolute time and follows it again.
    pub fn set_u_reference_schedule(
        &mut self,
        u_reference: Vec<DVector<f64>>,
    ) -> Result<(), MpcError> {
        if !u_reference.is_empty() {
            check_window("u_reference", &u_reference, self.m)?;
        }
        self.u_reference = u_reference;
        self.manual_u_reference = false;
        Ok(())
    }

    /// Returns both windows to the schedules indexed by absolute time.
    pub fn follow_reference_schedule(&mut self) {
        self.manual_reference = false;
        self.manual_u_reference = false;
    }

    /// Back to sample 0: the problem's u_prev, no plan, no last step, an
    /// offset-free controller's estimate back at (x0, 0); the schedules and
    /// the hand-set windows are kept, and so is a data-driven controller's
    /// past window (the plant's history; replace it with
    /// [`Controller::set_past`]).
    pub fn reset(&mut self) {
        self.qp.restart();
        self.u_prev.copy_from_slice(&self.u_prev_initial);
        self.have_plan = false;
        self.plan.fill(0.0);
        self.plan_u.fill(0.0);
        self.plan_y.fill(0.0);
        self.k = 0;
        self.last = None;
        self.last_summary = None;
        self.last_error = None;
    }

    /// Sets the input taken as applied at the previous sample (for the rate
    /// bounds and the fallback before any plan exists; for a data-driven
    /// controller also the input the next measured output is paired with).
    pub fn set_u_prev(&mut self, u_prev: &[f64]) -> Result<(), MpcError> {
        check_vec("u_prev", u_prev, self.m)?;
        self.u_prev.copy_from_slice(u_prev);
        Ok(())
    }

    /// The number of steps taken (the sample index of the next step).
    pub fn step_count(&self) -> usize {
        self.k
    }

    /// The status of the last step's solve (`None` before the first step).
    pub fn last_status(&self) -> Option<Status> {
        self.last.map(|r| r.status)
    }

    /// The report of the last step.
    pub fn last_report(&self) -> Option<&StepReport> {
        self.last.as_ref()
    }

    /// The backend's summary of the last solve (iterations, times,
    /// residuals); `None` before the first step or after a backend `Err`.
    pub fn last_summary(&self) -> Option<&SolveSummary> {
        self.last_summary.as_ref()
    }

    /// The error of the last step's backend call, when it returned one.
    pub fn last_error(&self) -> Option<&SolverError> {
        if matches!(self.last, Some(r) if r.status == Status::NumericalError) {
            self.last_error.as_ref()
        } else {
            None
        }
    }

    /// The input applied at the last step (the problem's `u_prev` before the first).
    pub fn u_prev(&self) -> &[f64] {
        &self.u_prev
    }

    /// The current plan u_0..u_{N−1} (flat, N·m entries, u_0 first), as
    /// accepted or shifted by the last step; `None` before any plan exists.
    /// u_0 is shown before clipping.
    pub fn plan(&self) -> Option<&[f64]> {
        self.have_plan.then_some(&self.plan_u[..])
    }

    /// Input j (0..N−1) of the current plan.
    pub fn plan_input(&self, j: usize) -> Option<&[f64]> {
        if j >= self.horizon {
            return None;
        }
        self.plan().map(|p| &p[j * self.m..(j + 1) * self.m])
    }

    /// The whole z of the current plan in the formulation's own variables
    /// (inputs, then states for the sparse formulation, then slacks; the
    /// pre-stabilized condensed form holds v, see [`crate::condensed`]).
    pub fn plan_z(&self) -> Option<&[f64]> {
        self.have_plan.then_some(&self.plan[..])
    }

    /// The formulated QP (with the parameters of the last step).
    pub fn formulation(&self) -> &F {
        &self.qp
    }

    /// The backend.
    pub fn solver(&self) -> &dyn QpSolver {
        self.solver.as_ref()
    }

    /// The failure policy in use.
    pub fn options(&self) -> ControllerOptions {
        self.options
    }

    /// Length of the per-step measurement: n states, or p outputs for a
    /// [`DataDrivenController`].
    pub fn measurement_len(&self) -> usize {
        self.n
    }

    /// Number of inputs m.
    pub fn n_inputs(&self) -> usize {
        self.m
    }

    /// Horizon N.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// Lower and upper input bounds as the clip uses them (±∞ where unbounded).
    pub fn input_bounds(&self) -> (&[f64], &[f64]) {
        (&self.u_lo, &self.u_hi)
    }

    /// Lower and upper rate bounds (±∞ where unbounded).
    pub fn rate_bounds(&self) -> (&[f64], &[f64]) {
        (&self.du_lo, &self.du_hi)
    }
}

/// Applies `fill(j, chunk)` to a copy of the flat window `live` (chunks of
/// `len`), and keeps the copy only when every entry is finite.
fn fill_window(
    live: &mut [f64],
    scratch: &mut [f64],
    len: usize,
    what: &'static str,
    fill: &mut dyn FnMut(usize, &mut [f64]),
) -> Result<(), MpcError> {
    let work = &mut scratch[..live.len()];
    work.copy_from_slice(live);
    if len > 0 {
        for (j, chunk) in work.chunks_exact_mut(len).enumerate() {
            fill(j, chunk);
        }
    }
    if let Some(index) = work.iter().position(|v| !v.is_finite()) {
        return Err(MpcError::NonFinite { what, index });
    }
    live.copy_from_slice(work);
    Ok(())
}

/// Writes entry `k` of `list` (last held, zeros when empty) into `out`.
fn held_into(list: &[DVector<f64>], k: usize, len: usize, out: &mut [f64]) {
    match list.len() {
        0 => out.fill(0.0),
        l => {
            let v = &list[k.min(l - 1)];
            if v.len() == len && out.len() == len {
                out.copy_from_slice(v.as_slice());
            } else {
                // Lengths are checked when the list is set; NaN makes the setter refuse.
                out.fill(f64::NAN);
            }
        }
    }
}

fn check_window(what: &'static str, window: &[DVector<f64>], len: usize) -> Result<(), MpcError> {
    if window.is_empty() {
        return Err(MpcError::DimensionMismatch {
            what,
            expected: 1,
            got: 0,
        });
    }
    for v in window {
        check_vec(what, v.as_slice(), len)?;
    }
    Ok(())
}
