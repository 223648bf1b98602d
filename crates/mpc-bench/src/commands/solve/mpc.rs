//! The `mpc-problem/1` path of `solve`: formulate, solve, map back to the
//! inputs and the formulation's states, and write `mpc-solution/1`.

use mpc_qp::{MpcFormulation, MpcProblem};
use nalgebra::DVector;
use qp_backends::Status;
use serde::Serialize;
use serde_json::Value;

use super::{gap_bound_key, solve_once, SolveOptions};
use crate::error::BenchError;
use crate::value::plan_value;

/// The `format` string of an MPC solution document.
pub const MPC_SOLUTION_FORMAT: &str = "mpc-solution/1";

/// An `mpc-solution/1` document.
#[derive(Debug, Clone, Serialize)]
pub struct MpcSolutionDoc {
    /// Always `"mpc-solution/1"`.
    pub format: &'static str,
    /// The problem's name.
    pub problem: String,
    /// The backend's name.
    pub backend: String,
    /// `sparse` or `condensed`.
    pub formulation: mpc_qp::Formulation,
    /// How the solve ended.
    pub status: Status,
    /// The cost J of formats.md at the returned inputs and states.
    pub cost: Option<f64>,
    /// u_0..u_{N−1}.
    pub u: Option<Vec<Vec<f64>>>,
    /// x_0..x_N: the solver's own states (sparse formulation), or the
    /// formulation's prediction from x_0 with the returned inputs (condensed;
    /// through the pre-stabilized closed loop when the model is unstable).
    pub x: Option<Vec<Vec<f64>>>,
    /// Iterations of the backend.
    pub iterations: usize,
    /// Setup seconds (formulation excluded: the backend's setup).
    pub setup_time_s: f64,
    /// Solve seconds.
    pub solve_time_s: f64,
    /// Primal residual of the QP the backend solved (∞-norm).
    pub primal_residual: Option<f64>,
    /// Dual residual of the QP the backend solved (∞-norm).
    pub dual_residual: Option<f64>,
    /// Whether the backend's point is a polished one (an exact solve on the
    /// guessed active set; [`qp_backends::SolveSummary::polished`]).
    pub polished: bool,
    /// The subgradient certificate on the QP's optimality gap (subgradient backends only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gap_bound: Option<Option<f64>>,
    /// Why the status was downgraded to `numerical_error` (a returned point
    /// whose cost or states are not finite); absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
}

fn rows(v: &[DVector<f64>]) -> Vec<Vec<f64>> {
    v.iter().map(|x| x.iter().copied().collect()).collect()
}

/// Solves an `mpc-problem/1` document.
pub fn solve_mpc(doc: &Value, opts: &SolveOptions) -> Result<Value, BenchError> {
    let problem = MpcProblem::from_json(doc).map_err(|e| BenchError::Input(e.to_string()))?;
    let out = solve_problem(&problem, opts)?;
    serde_json::to_value(out).map_err(|e| BenchError::Input(e.to_string()))
}

/// Solves a validated problem and builds its solution document.
pub fn solve_problem(
    problem: &MpcProblem,
    opts: &SolveOptions,
) -> Result<MpcSolutionDoc, BenchError> {
    let formulation = opts
        .formulation
        .unwrap_or_else(|| mpc_qp::Formulation::preferred_for_problem(opts.backend, problem));
    let formulated = mpc_qp::MpcQp::build_with(problem, formulation, &opts.memory.build_options())?;
    let mut solver = opts
        .backend
        .setup(formulated.qp(), &opts.settings)
        .map_err(BenchError::from_setup)?;
    let summary = solve_once(solver.as_mut())?;
    // A budget-limited solve still returns its best iterate (the subgradient
    // methods run a fixed budget by design): report it, with its status.
    let has = summary.status.has_usable_point(solver.solution().z);
    let plan = if has {
        // J by the one rule of crate::value (see docs/formats.md).
        plan_value(problem, &formulated, solver.solution().z, summary.status)
    } else {
        None
    };
    let (cost, u, x) = match plan {
        Some((u, x, cost)) => (
            cost.is_finite().then_some(cost),
            Some(rows(&u)),
            Some(rows(&x)),
        ),
        None => (None, None, None),
    };
    // A point whose cost J or rolled-out states overflow is no answer,
    // whatever the backend's status: never `solved` with a non-finite cost.
    let states_finite = x
        .as_ref()
        .is_none_or(|x| x.iter().flatten().all(|v| v.is_finite()));
    let (status, message, cost, u, x) = if has && (cost.is_none() || !states_finite) {
        (
            Status::NumericalError,
            Some(format!(
                "the backend returned {} but the cost J or the states x_k of its inputs are not \
                 finite numbers (the model's predictions overflow; see model.A, \
                 model.sample_time, horizon)",
                summary.status.as_str()
            )),
            None,
            None,
            None,
        )
    } else {
        (summary.status, None, cost, u, x)
    };
    let finite = |v: f64| v.is_finite().then_some(v);
    Ok(MpcSolutionDoc {
        format: MPC_SOLUTION_FORMAT,
        problem: problem.name.clone(),
        backend: opts.backend.name().to_string(),
        formulation,
        status,
        cost,
        u,
        x,
        iterations: summary.iterations,
        setup_time_s: summary.setup_time_s,
        solve_time_s: summary.solve_time_s,
        primal_residual: finite(summary.primal_residual),
        dual_residual: finite(summary.dual_residual),
        polished: summary.polished,
        gap_bound: gap_bound_key(opts.backend, summary.gap_bound),
        message,
    })
}
