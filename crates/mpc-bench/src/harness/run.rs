//! Running the cases: every (problem, backend, formulation, cold/warm) of
//! the selected suites, measured by the harness itself.
//!
//! * **Cold**: `repeats` times, a fresh backend setup (timed) then a solve
//!   (timed); the statistics are over the repeats, the solution is the
//!   last one's (every backend is deterministic given its settings).
//!   Repeats stop early once a case has spent [`RunConfig::case_budget_s`]
//!   in solves (at least one solve is always made).
//! * **Warm** (MPC problems, backends whose capabilities include
//!   `warm_start`): x₀ is perturbed by δᵢ = 0.01·(|x₀ᵢ| + 0.1)·(−1)ⁱ, the
//!   QP updated in place (q, l, u pushed to the backend set up by the cold
//!   case), and the solve warm-started from the cold solution (z, y), the
//!   same start before each repeat; the outcome reported is the first
//!   re-solve's (later repeats only add timings). The scaling suite runs
//!   cold only, and in rounds: each round one repeat of every horizon (per
//!   formulation and backend), so that the machine's speed, which drifts
//!   on a shared host, bears on every N alike and the fitted exponent
//!   measures the method. Before each timed repeat an untimed setup and
//!   solve of the same horizon brings the caches and branch predictors
//!   back to it, as consecutive repeats would.
//! * **Value**: the MPC cost J of formats.md by the rule of
//!   [`crate::value`]: a solution on the formulation's own trajectory (the
//!   solver's states on the sparse form, the (pre-stabilized) prediction on
//!   the condensed one), a budget-limited iterate (`max_iterations`,
//!   `time_limit`) as the cost of its inputs rolled out through the model;
//!   or the QP objective ½zᵀPz + qᵀz + c.
//! * **Residuals**: recomputed from the returned (z, y) on the QP
//!   ([`qp_backends::Qp::residuals`]); **violation**: for MPC the largest
//!   violation of the problem's hard bounds (input, rate, state, output) by
//!   u and its rolled-out states ([`crate::violation::plan_violation`]), for
//!   a QP the primal residual.
//! * **Reference**: the problem's own (`.ref.json`, manifest) for cold
//!   solves, else (and always for the perturbed warm problem) a Clarabel
//!   solve at tolerance 1e-10 of the sparse formulation, labeled
//!   `clarabel-1e-10`.

use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use mpc_qp::{Formulation, MpcFormulation, MpcProblem, MpcQp};
use nalgebra::DVector;
use qp_backends::{Backend, CommonSettings, ProblemForm, Qp, QpSolver, SolveSummary, Status};
use serde::Serialize;

use super::metrics::{self, TimeStats};
use super::suites::{
    self, BenchProblem, ProblemData, RefSource, Reference, SuiteOptions, SuiteSpec,
};
use crate::error::BenchError;
use crate::value::plan_value;
use crate::violation::plan_violation;

/// Tolerance of the reference solves.
pub const REFERENCE_TOL: f64 = 1e-10;

/// What to run.
#[derive(Debug, Clone)]
pub struct RunConfig {
    /// The suites.
    pub suites: Vec<SuiteSpec>,
    /// Sizes, horizons, data folder, quick or full.
    pub suite_options: SuiteOptions,
    /// The backends (default: every built one).
    pub backends: Vec<Backend>,
    /// The formulations of MPC problems.
    pub formulations: Vec<Formulation>,
    /// Repeats per measurement (at most).
    pub repeats: usize,
    /// Solve seconds after which a case stops repeating.
    pub case_budget_s: f64,
    /// Per-solve time limit (`None`: none; cases run with one are left out of baselines).
    pub time_limit: Option<f64>,
    /// Run the warm-start cases.
    pub warm: bool,
    /// Show a progress bar on stderr (hidden anyway when stderr is not a terminal).
    pub progress: bool,
    /// The memory budget of each case's build and setup (a case over it is
    /// recorded as a formulation error, the run goes on).
    pub max_memory: u64,
}

impl RunConfig {
    /// The default quick run over `suites`: every built backend, both formulations, 5 repeats.
    pub fn quick(suites: Vec<SuiteSpec>) -> Self {
        Self {
            suites,
            suite_options: SuiteOptions {
                sizes: vec![4, 8],
                horizons: vec![10, 20, 40],
                data: None,
                full: false,
                seed: 1,
            },
            backends: Backend::built(),
            formulations: Formulation::ALL.to_vec(),
            repeats: 5,
            case_budget_s: 0.3,
            time_limit: None,
            warm: true,
            progress: false,
            max_memory: mpc_qp::DEFAULT_MAX_MEMORY,
        }
    }
}

/// One measurement: one (problem, backend, formulation, cold/warm).
#[derive(Debug, Clone, Serialize)]
pub struct Measurement {
    /// `suite/problem/backend/formulation/cold|warm`.
    pub key: String,
    /// Suite name.
    pub suite: String,
    /// Problem name.
    pub problem: String,
    /// Backend name.
    pub backend: Backend,
    /// `sparse`, `condensed`, or `qp` for a QP file.
    pub formulation: String,
    /// Warm-started re-solve after a perturbation of x₀.
    pub warm: bool,
    /// QP variables.
    pub n_variables: usize,
    /// QP constraint rows.
    pub n_constraints: usize,
    /// Horizon (MPC problems).
    pub horizon: Option<usize>,
    /// The family of the scaling suite.
    pub family: Option<String>,
    /// Status of the (last) solve.
    pub status: Status,
    /// Cost J (MPC) or objective (QP) at the returned point.
    pub value: Option<f64>,
    /// Reference status.
    pub ref_status: Option<Status>,
    /// Reference value.
    pub ref_value: Option<f64>,
    /// Where the reference comes from.
    pub ref_source: &'static str,
    /// |value − ref| / max(1, |ref|).
    pub gap: Option<f64>,
    /// The backend's own certificate on the gap, when it gives one.
    pub gap_bound: Option<f64>,
    /// Our primal residual ‖violation of l ≤ Az ≤ u‖∞.
    pub primal_residual: Option<f64>,
    /// Our dual residual ‖Pz + q + Aᵀy‖∞ (plus sign violations).
    pub dual_residual: Option<f64>,
    /// Violation of the problem's hard constraints (see the module docs).
    pub violation: Option<f64>,
    /// Iterations of the (last) solve.
    pub iterations: usize,
    /// Setup seconds over the repeats (`None` for warm re-solves, which do no setup).
    pub setup_time: Option<TimeStats>,
    /// Solve seconds over the repeats.
    pub solve_time: Option<TimeStats>,
    /// Whether a per-solve time limit was set.
    pub time_limited: bool,
    /// The summary's success rule ([`metrics::success`]), with a measured
    /// solve time: what the summary table and the performance profile count
    /// as solved.
    pub success: bool,
    /// A setup or solve error, reported as `numerical_error`.
    pub error: Option<String>,
}

/// Everything a run produced.
#[derive(Debug, Clone, Serialize)]
pub struct RunResults {
    /// The suites run, as written on the command line.
    pub suites: Vec<String>,
    /// The measurements, in run order.
    pub measurements: Vec<Measurement>,
    /// Cases not run, each `key: reason` (a backend that needs a staged QP
    /// on a QP without stages: a `qp/1` problem, the condensed form, move
    /// blocking; the dense cases of the scaling suite's long horizons, see
    /// [`SCALING_DENSE_LIMIT`]).
    pub skipped: Vec<String>,
    /// Wall-clock seconds of the run.
    pub wall_time_s: f64,
}

/// Above this horizon a scaling-suite problem runs the sparse formulation
/// only, and only with the backends whose preferred form is sparse: the
/// condensed form's dense blocks grow as N² (its solves as N³), and the
/// dense-form backends (`active-set`, the subgradient methods) factor or
/// scan the sparse form's Hessian as a dense n×n matrix. The long horizons
/// measure how the sparse methods scale.
pub const SCALING_DENSE_LIMIT: usize = 200;

/// Why a scaling case is not run (see [`SCALING_DENSE_LIMIT`]), if it is not.
fn scaling_exclusion(horizon: usize, backend: Backend, form: Formulation) -> Option<String> {
    if horizon <= SCALING_DENSE_LIMIT {
        return None;
    }
    if form == Formulation::Condensed {
        return Some(format!(
            "the scaling suite runs the condensed form up to N = {SCALING_DENSE_LIMIT} (its dense blocks grow as N²)"
        ));
    }
    if backend.capabilities().preferred_form != ProblemForm::Sparse {
        return Some(format!(
            "above N = {SCALING_DENSE_LIMIT} the scaling suite runs the backends that prefer the sparse form ({backend} works on dense n×n matrices)"
        ));
    }
    None
}

/// The perturbed x₀ of the warm cases.
pub fn perturbed_x0(x0: &DVector<f64>) -> DVector<f64> {
    DVector::from_iterator(
        x0.len(),
        x0.iter().enumerate().map(|(i, v)| {
            let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
            v + sign * 0.01 * (v.abs() + 0.1)
        }),
    )
}

/// A Clarabel solve at [`REFERENCE_TOL`] of a problem (MPC: the sparse formulation).
pub fn clarabel_reference(data: &ProblemData) -> Reference {
    let settings = CommonSettings {
        tol: REFERENCE_TOL,
        max_iter: Some(500),
        ..CommonSettings::default()
    };
    let none = Reference {
        status: Status::NumericalError,
        value: None,
        source: RefSource::None,
    };
    let (qp, formulated) = match data {
        ProblemData::Qp(qp) => ((**qp).clone(), None),
        ProblemData::Mpc(pb) => match MpcQp::build(pb, Formulation::Sparse) {
            Ok(f) => (f.qp().clone(), Some(f)),
            Err(_) => return none,
        },
    };
    let Ok(mut solver) = Backend::Clarabel.setup(&qp, &settings) else {
        return none;
    };
    let Ok(summary) = solver.solve() else {
        return none;
    };
    let status = summary.status;
    if matches!(status, Status::PrimalInfeasible | Status::DualInfeasible) {
        return Reference {
            status,
            value: None,
            source: RefSource::Clarabel,
        };
    }
    if !status.has_solution() {
        return Reference { status, ..none };
    }
    let z = solver.solution().z;
    let value = match (data, formulated) {
        (ProblemData::Mpc(pb), Some(f)) => plan_value(pb, &f, z, status).map(|(_, _, j)| j),
        _ => Some(qp.objective(z)),
    };
    Reference {
        status,
        value: value.filter(|v| v.is_finite()),
        source: RefSource::Clarabel,
    }
}

/// What the harness holds for one problem during its cases.
struct Prepared {
    problem: BenchProblem,
    cold_ref: Reference,
    /// The perturbed problem and its reference (MPC only).
    warm: Option<(MpcProblem, Reference)>,
}

fn prepare(problem: BenchProblem, warm: bool) -> Prepared {
    let cold_ref = problem
        .reference
        .unwrap_or_else(|| clarabel_reference(&problem.data));
    let warm = match (&problem.data, warm) {
        (ProblemData::Mpc(pb), true) => {
            let mut p2 = (**pb).clone();
            p2.x0 = perturbed_x0(&pb.x0);
            let r = clarabel_reference(&ProblemData::Mpc(Box::new(p2.clone())));
            Some((p2, r))
        }
        _ => None,
    };
    Prepared {
        problem,
        cold_ref,
        warm,
    }
}

/// Loads every suite of the configuration.
pub fn load_problems(config: &RunConfig) -> Result<Vec<BenchProblem>, BenchError> {
    let mut all = Vec::new();
    for spec in &config.suites {
        all.extend(suites::load(spec, &config.suite_options)?);
    }
    Ok(all)
}

/// Runs every case of the configuration.
pub fn run(config: &RunConfig) -> Result<RunResults, BenchError> {
    let start = Instant::now();
    if config.repeats == 0 {
        return Err(BenchError::Input("--repeats: must be at least 1".into()));
    }
    let settings = CommonSettings {
        time_limit: config.time_limit,
        ..CommonSettings::default()
    };
    settings
        .validate()
        .map_err(|e| BenchError::Input(e.to_string()))?;
    let problems = load_problems(config)?;
    let total: u64 = problems
        .iter()
        .map(|p| match p.data {
            ProblemData::Mpc(_) => config.formulations.len() as u64,
            ProblemData::Qp(_) => 1,
        })
        .sum::<u64>()
        * config.backends.len() as u64;
    let bar = if config.progress {
        ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr())
    } else {
        ProgressBar::hidden()
    };
    if let Ok(style) =
        ProgressStyle::with_template("{elapsed_precise} [{bar:30}] {pos}/{len} {msg}")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    let mut out = Vec::new();
    let mut skipped = Vec::new();
    let is_scaling =
        |p: &BenchProblem| p.scaling.is_some() && matches!(p.data, ProblemData::Mpc(_));
    let mut problems = problems.into_iter().peekable();
    while let Some(problem) = problems.next() {
        if is_scaling(&problem) {
            // The scaling suite measures cold solves only (time against N),
            // its horizons in interleaved rounds.
            let mut block = vec![prepare(problem, false)];
            while let Some(p) = problems.next_if(is_scaling) {
                block.push(prepare(p, false));
            }
            run_scaling(config, &settings, &block, &bar, &mut out, &mut skipped);
            continue;
        }
        let prepared = prepare(problem, config.warm);
        let forms: Vec<Option<Formulation>> = match prepared.problem.data {
            ProblemData::Mpc(_) => config.formulations.iter().copied().map(Some).collect(),
            ProblemData::Qp(_) => vec![None],
        };
        for form in forms {
            for &backend in &config.backends {
                bar.set_message(format!(
                    "{}/{}/{}/{}",
                    prepared.problem.suite,
                    prepared.problem.name,
                    backend,
                    form.map_or("qp", |f| f.name())
                ));
                run_case(
                    config,
                    &settings,
                    &prepared,
                    backend,
                    form,
                    &mut out,
                    &mut skipped,
                );
                bar.inc(1);
            }
        }
    }
    bar.finish_and_clear();
    Ok(RunResults {
        suites: config.suites.iter().map(SuiteSpec::arg).collect(),
        measurements: out,
        skipped,
        wall_time_s: start.elapsed().as_secs_f64(),
    })
}

/// A copied primal–dual pair (z, y).
type PrimalDual = (Vec<f64>, Vec<f64>);

/// The outcome of the timed solves of one case.
struct Solved {
    summary: SolveSummary,
    setup: Vec<f64>,
    solve: Vec<f64>,
    error: Option<String>,
}

/// The cold repeats of one case, one at a time (the scaling suite
/// interleaves the repeats of its horizons).
struct ColdRuns {
    setup: Vec<f64>,
    solve: Vec<f64>,
    last: Option<Box<dyn QpSolver>>,
    summary: SolveSummary,
    error: Option<String>,
    done: bool,
}

impl ColdRuns {
    fn new() -> Self {
        Self {
            setup: Vec::new(),
            solve: Vec::new(),
            last: None,
            summary: SolveSummary::breakdown(),
            error: None,
            done: false,
        }
    }

    /// One fresh setup then a solve, both timed; `done` once the case
    /// fails or has spent `budget` seconds in solves.
    fn repeat(&mut self, qp: &Qp, backend: Backend, settings: &CommonSettings, budget: f64) {
        if self.done {
            return;
        }
        let t = Instant::now();
        let s = backend.setup(qp, settings);
        let ts = t.elapsed().as_secs_f64();
        let mut solver = match s {
            Ok(s) => s,
            Err(e) => {
                self.error = Some(format!("setup: {e}"));
                self.last = None;
                self.done = true;
                return;
            }
        };
        self.setup.push(ts);
        let t = Instant::now();
        let r = solver.solve();
        let tv = t.elapsed().as_secs_f64();
        match r {
            Ok(s) => {
                self.summary = s;
                self.solve.push(tv);
                self.last = Some(solver);
            }
            Err(e) => {
                self.error = Some(format!("solve: {e}"));
                self.summary = SolveSummary::breakdown();
                self.last = None;
                self.done = true;
                return;
            }
        }
        if self.solve.iter().sum::<f64>() > budget {
            self.done = true;
        }
    }

    fn finish(self) -> (Solved, Option<Box<dyn QpSolver>>) {
        (
            Solved {
                summary: self.summary,
                setup: self.setup,
                solve: self.solve,
                error: self.error,
            },
            self.last,
        )
    }
}

fn cold_solves(
    qp: &Qp,
    backend: Backend,
    settings: &CommonSettings,
    repeats: usize,
    budget: f64,
) -> (Solved, Option<Box<dyn QpSolver>>) {
    let mut runs = ColdRuns::new();
    for _ in 0..repeats {
        runs.repeat(qp, backend, settings, budget);
        if runs.done {
            break;
        }
    }
    runs.finish()
}

/// Warm-started re-solves: the reported outcome is the first solve's (so
/// that it does not depend on how many repeats the time budget allows);
/// the later repeats only add timings.
fn warm_solves(
    solver: &mut dyn QpSolver,
    z0: &[f64],
    y0: &[f64],
    repeats: usize,
    budget: f64,
) -> (Solved, Option<PrimalDual>) {
    let mut solve = Vec::new();
    let mut first: Option<(SolveSummary, Vec<f64>, Vec<f64>)> = None;
    let mut error = None;
    for _ in 0..repeats {
        if let Err(e) = solver.warm_start(z0, y0) {
            error = Some(format!("warm_start: {e}"));
            break;
        }
        let t = Instant::now();
        let r = solver.solve();
        let tv = t.elapsed().as_secs_f64();
        match r {
            Ok(s) => {
                solve.push(tv);
                if first.is_none() {
                    let v = solver.solution();
                    first = Some((s, v.z.to_vec(), v.y.to_vec()));
                }
            }
            Err(e) => {
                error = Some(format!("solve: {e}"));
                break;
            }
        }
        if solve.iter().sum::<f64>() > budget {
            break;
        }
    }
    match first {
        Some((summary, z, y)) => (
            Solved {
                summary,
                setup: Vec::new(),
                solve,
                error,
            },
            Some((z, y)),
        ),
        None => (
            Solved {
                summary: SolveSummary::breakdown(),
                setup: Vec::new(),
                solve,
                error,
            },
            None,
        ),
    }
}

/// Evaluates a solve into a measurement.
#[allow(clippy::too_many_arguments)]
fn measure(
    prepared: &Prepared,
    problem: Option<&MpcProblem>,
    formulated: Option<&MpcQp>,
    qp: &Qp,
    backend: Backend,
    form: Option<Formulation>,
    warm: bool,
    solved: &Solved,
    zy: Option<(&[f64], &[f64])>,
    reference: &Reference,
    time_limited: bool,
) -> Measurement {
    let p = &prepared.problem;
    let status = solved.summary.status;
    let mut value = None;
    let mut violation = None;
    let mut primal = None;
    let mut dual = None;
    if let Some((z, y)) = zy {
        if status.has_usable_point(z) {
            let r = qp.residuals(z, y);
            primal = r.primal.is_finite().then_some(r.primal);
            dual = r.dual.is_finite().then_some(r.dual);
            match (problem, formulated) {
                (Some(pb), Some(f)) => {
                    if let Some((u, _, j)) = plan_value(pb, f, z, status) {
                        value = Some(j).filter(|v| v.is_finite());
                        violation = Some(plan_violation(pb, &u)).filter(|v| v.is_finite());
                    }
                }
                _ => {
                    value = Some(qp.objective(z)).filter(|v| v.is_finite());
                    violation = primal;
                }
            }
        }
    }
    let ref_has = reference.status.has_solution() || reference.source == RefSource::None;
    let ref_value = if reference.status.has_solution() {
        reference.value
    } else {
        None
    };
    let gap = metrics::gap(value, ref_value);
    let solve_time = TimeStats::of(&solved.solve);
    // A success has a solve time: the summary and the performance profile
    // count the same cases.
    let success = metrics::success(status, status == reference.status, ref_has, gap, violation)
        && solve_time.is_some();
    let form_name = form.map_or("qp", |f| f.name()).to_string();
    let key = format!(
        "{}/{}/{}/{}/{}",
        p.suite,
        p.name,
        backend,
        form_name,
        if warm { "warm" } else { "cold" }
    );
    Measurement {
        key,
        suite: p.suite.clone(),
        problem: p.name.clone(),
        backend,
        formulation: form_name,
        warm,
        n_variables: qp.n(),
        n_constraints: qp.m(),
        horizon: problem.map(|pb| pb.horizon),
        family: p.scaling.as_ref().map(|s| s.0.clone()),
        status,
        value,
        ref_status: (reference.source != RefSource::None).then_some(reference.status),
        ref_value,
        ref_source: reference.source.as_str(),
        gap,
        gap_bound: solved.summary.gap_bound,
        primal_residual: primal,
        dual_residual: dual,
        violation,
        iterations: solved.summary.iterations,
        setup_time: TimeStats::of(&solved.setup),
        solve_time,
        time_limited,
        success,
        error: solved.error.clone(),
    }
}

fn run_case(
    config: &RunConfig,
    settings: &CommonSettings,
    prepared: &Prepared,
    backend: Backend,
    form: Option<Formulation>,
    out: &mut Vec<Measurement>,
    skipped: &mut Vec<String>,
) {
    let limited = config.time_limit.is_some();
    let mut needs_stages = |qp: &Qp| {
        let skip = backend.capabilities().needs_stages && qp.stages().is_none();
        if skip {
            skipped.push(stages_missing(prepared, backend, form));
        }
        skip
    };
    match (&prepared.problem.data, form) {
        (ProblemData::Qp(qp), _) => {
            if needs_stages(qp) {
                return;
            }
            let (solved, solver) =
                cold_solves(qp, backend, settings, config.repeats, config.case_budget_s);
            let zy = solver.as_ref().map(|s| {
                let v = s.solution();
                (v.z.to_vec(), v.y.to_vec())
            });
            out.push(measure(
                prepared,
                None,
                None,
                qp,
                backend,
                None,
                false,
                &solved,
                zy.as_ref().map(|(z, y)| (z.as_slice(), y.as_slice())),
                &prepared.cold_ref,
                limited,
            ));
        }
        (ProblemData::Mpc(pb), Some(f)) => {
            let build = mpc_qp::BuildOptions {
                max_memory: config.max_memory,
            };
            let mut formulated = match MpcQp::build_with(pb, f, &build) {
                Ok(x) => x,
                Err(e) => {
                    out.extend(formulation_failed(prepared, pb, backend, f, &e, limited));
                    return;
                }
            };
            if needs_stages(formulated.qp()) {
                return;
            }
            let (solved, solver) = cold_solves(
                formulated.qp(),
                backend,
                settings,
                config.repeats,
                config.case_budget_s,
            );
            let (m, zy) = measure_cold(
                prepared,
                pb,
                &formulated,
                backend,
                f,
                &solved,
                &solver,
                limited,
            );
            out.push(m);
            let (Some((pb2, warm_ref)), Some(mut solver), Some((z0, y0))) =
                (&prepared.warm, solver, zy)
            else {
                return;
            };
            if !solver.capabilities().warm_start || !z0.iter().chain(&y0).all(|v| v.is_finite()) {
                return;
            }
            let pushed = formulated
                .update_x0(pb2.x0.as_slice())
                .map_err(|e| e.to_string())
                .and_then(|_| {
                    let qp = formulated.qp();
                    solver.update_q(qp.q()).map_err(|e| e.to_string())?;
                    solver
                        .update_bounds(qp.l(), qp.u())
                        .map_err(|e| e.to_string())
                });
            let (warm_solved, warm_zy) = match pushed {
                Ok(()) => warm_solves(
                    solver.as_mut(),
                    &z0,
                    &y0,
                    config.repeats,
                    config.case_budget_s,
                ),
                Err(e) => (
                    Solved {
                        summary: SolveSummary::breakdown(),
                        setup: Vec::new(),
                        solve: Vec::new(),
                        error: Some(format!("update: {e}")),
                    },
                    None,
                ),
            };
            out.push(measure(
                prepared,
                Some(pb2),
                Some(&formulated),
                formulated.qp(),
                backend,
                Some(f),
                true,
                &warm_solved,
                warm_zy.as_ref().map(|(z, y)| (z.as_slice(), y.as_slice())),
                warm_ref,
                limited,
            ));
        }
        (ProblemData::Mpc(_), None) => {}
    }
}

/// The measurement of a cold MPC case, and the point (z, y) its last solve
/// returned (the start of the warm case).
#[allow(clippy::too_many_arguments)]
fn measure_cold(
    prepared: &Prepared,
    pb: &MpcProblem,
    formulated: &MpcQp,
    backend: Backend,
    form: Formulation,
    solved: &Solved,
    solver: &Option<Box<dyn QpSolver>>,
    limited: bool,
) -> (Measurement, Option<PrimalDual>) {
    let zy = solver.as_ref().map(|s| {
        let v = s.solution();
        (v.z.to_vec(), v.y.to_vec())
    });
    let m = measure(
        prepared,
        Some(pb),
        Some(formulated),
        formulated.qp(),
        backend,
        Some(form),
        false,
        solved,
        zy.as_ref().map(|(z, y)| (z.as_slice(), y.as_slice())),
        &prepared.cold_ref,
        limited,
    );
    (m, zy)
}

/// Why a case of a backend that needs stages is left out.
fn stages_missing(prepared: &Prepared, backend: Backend, form: Option<Formulation>) -> String {
    format!(
        "{}/{}/{backend}/{}: {backend} needs a staged QP (the sparse formulation without move blocking); this one has no stages",
        prepared.problem.suite,
        prepared.problem.name,
        form.map_or("qp", |f| f.name())
    )
}

/// The measurement of a case whose formulation could not be built.
fn formulation_failed(
    prepared: &Prepared,
    pb: &MpcProblem,
    backend: Backend,
    f: Formulation,
    e: &dyn std::fmt::Display,
    limited: bool,
) -> Option<Measurement> {
    let solved = Solved {
        summary: SolveSummary::breakdown(),
        setup: Vec::new(),
        solve: Vec::new(),
        error: Some(format!("formulation: {e}")),
    };
    let empty = Qp::new(
        qp_backends::CscMatrix::zeros(0, 0),
        vec![],
        0.0,
        qp_backends::CscMatrix::zeros(0, 0),
        vec![],
        vec![],
    )
    .ok()?;
    Some(measure(
        prepared,
        Some(pb),
        None,
        &empty,
        backend,
        Some(f),
        false,
        &solved,
        None,
        &prepared.cold_ref,
        limited,
    ))
}

/// The cold cases of a block of scaling problems (one family, its
/// horizons). For each formulation and backend the repeats go in rounds,
/// each round one setup and solve of every horizon (after an untimed one
/// of the same horizon), so that a change in the machine's speed during
/// the run bears on every N alike and the fitted exponent measures the
/// method, not the moment. Measurements and
/// skips are reported in the order of the other suites (problem,
/// formulation, backend).
fn run_scaling(
    config: &RunConfig,
    settings: &CommonSettings,
    block: &[Prepared],
    bar: &ProgressBar,
    out: &mut Vec<Measurement>,
    skipped: &mut Vec<String>,
) {
    let limited = config.time_limit.is_some();
    let build = mpc_qp::BuildOptions {
        max_memory: config.max_memory,
    };
    let mut measured: Vec<((usize, usize, usize), Measurement)> = Vec::new();
    let mut skips: Vec<((usize, usize, usize), String)> = Vec::new();
    for (fi, &form) in config.formulations.iter().enumerate() {
        for (bi, &backend) in config.backends.iter().enumerate() {
            bar.set_message(format!("scaling/{backend}/{}", form.name()));
            let mut cases = Vec::new();
            for (pi, prepared) in block.iter().enumerate() {
                let key = (pi, fi, bi);
                let ProblemData::Mpc(pb) = &prepared.problem.data else {
                    continue;
                };
                let excluded = prepared
                    .problem
                    .scaling
                    .as_ref()
                    .and_then(|&(_, n)| scaling_exclusion(n, backend, form));
                if let Some(reason) = excluded {
                    skips.push((
                        key,
                        format!(
                            "{}/{}/{backend}/{}: {reason}",
                            prepared.problem.suite,
                            prepared.problem.name,
                            form.name()
                        ),
                    ));
                    bar.inc(1);
                    continue;
                }
                let formulated = match MpcQp::build_with(pb, form, &build) {
                    Ok(x) => x,
                    Err(e) => {
                        if let Some(m) =
                            formulation_failed(prepared, pb, backend, form, &e, limited)
                        {
                            measured.push((key, m));
                        }
                        bar.inc(1);
                        continue;
                    }
                };
                if backend.capabilities().needs_stages && formulated.qp().stages().is_none() {
                    skips.push((key, stages_missing(prepared, backend, Some(form))));
                    bar.inc(1);
                    continue;
                }
                cases.push((key, prepared, pb, formulated, ColdRuns::new()));
            }
            for _ in 0..config.repeats {
                for (_, _, _, formulated, runs) in cases.iter_mut() {
                    if !runs.done {
                        // Untimed: the caches and branch predictors back
                        // on this horizon after the others' solves.
                        if let Ok(mut s) = backend.setup(formulated.qp(), settings) {
                            let _ = s.solve();
                        }
                    }
                    runs.repeat(formulated.qp(), backend, settings, config.case_budget_s);
                }
                if cases.iter().all(|c| c.4.done) {
                    break;
                }
            }
            for (key, prepared, pb, formulated, runs) in cases {
                let (solved, solver) = runs.finish();
                let (m, _) = measure_cold(
                    prepared,
                    pb,
                    &formulated,
                    backend,
                    form,
                    &solved,
                    &solver,
                    limited,
                );
                measured.push((key, m));
                bar.inc(1);
            }
        }
    }
    measured.sort_by_key(|(k, _)| *k);
    skips.sort_by_key(|(k, _)| *k);
    out.extend(measured.into_iter().map(|(_, m)| m));
    skipped.extend(skips.into_iter().map(|(_, s)| s));
}
