//! The value J of a point a backend returned for an MPC problem: one rule
//! for `solve` and for the harness.
//!
//! * A **solution** (`solved`, `solved_inaccurate`) is evaluated on the
//!   formulation's own trajectory: the solver's states on the sparse form
//!   (they satisfy the dynamics to the solver's tolerance), the
//!   (pre-stabilized) prediction on the condensed one. Neither rolls the
//!   inputs out again through an unstable A, which would amplify a rounding
//!   error of 1e-16 in u by |A|^k.
//! * A **budget-limited iterate** (`max_iterations`, `time_limit`) is no
//!   solution: on the sparse form its states need not satisfy the dynamics
//!   (a subgradient iterate may miss them by 0.1), and J of such states is
//!   no cost of anything. It is evaluated as the cost of its inputs: J of
//!   u with the states rolled out from x₀ through the model.
//!
//! ```
//! use mpc_bench::value::plan_value;
//! use mpc_qp::{Formulation, MpcFormulation, MpcProblem};
//! use qp_backends::{Backend, CommonSettings};
//! let text = r#"{"format": "mpc-problem/1", "model": {"A": [[1.2]], "B": [[1]]},
//!   "horizon": 10, "cost": {"Q": [[1]], "R": [[1]]},
//!   "constraints": {"u_min": [-1], "u_max": [1]}, "x0": [2]}"#;
//! let problem = MpcProblem::from_json_str(text)?;
//! let qp = mpc_qp::build(&problem, Formulation::Sparse)?;
//! let mut solver = Backend::ActiveSet.setup(qp.qp(), &CommonSettings::default())?;
//! let summary = solver.solve()?;
//! let (u, x, j) = plan_value(&problem, &qp, solver.solution().z, summary.status).unwrap();
//! assert_eq!((u.len(), x.len()), (10, 11));
//! assert!((j - summary.objective).abs() <= 1e-9 * j);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use mpc_qp::{MpcFormulation, MpcProblem};
use nalgebra::DVector;
use qp_backends::Status;

/// A plan's inputs u_0..u_{N−1}, states x_0..x_N and cost J.
pub type PlanValue = (Vec<DVector<f64>>, Vec<DVector<f64>>, f64);

/// The inputs u_0..u_{N−1}, states x_0..x_N and cost J of the point `z`
/// that ended with `status` (see the module docs); `None` when `z` does
/// not map to a plan (a wrong length).
pub fn plan_value(
    problem: &MpcProblem,
    formulated: &dyn MpcFormulation,
    z: &[f64],
    status: Status,
) -> Option<PlanValue> {
    let u = formulated.inputs(z).ok()?;
    let x = if status.has_solution() {
        formulated.states(z).ok()?
    } else {
        problem.rollout(&u)
    };
    let cost = problem.cost_of_trajectory(&x, &u);
    Some((u, x, cost))
}
