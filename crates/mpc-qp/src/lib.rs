//! # mpc-qp
//!
//! Linear MPC problems, their QP formulations, and the controllers built on them.
//!
//! ## The problem (formats.md, `mpc-problem/1`)
//! A discrete model x_{k+1} = A x_k + B u_k, y_k = C x_k + D u_k ([`Model`];
//! a continuous one is discretized by exact zero-order hold), horizon N,
//! x_0 measured, u_0..u_{N−1} decided, and the cost
//!
//! ```text
//! J = Σ_{k=0}^{N−1} [ e_kᵀ Q e_k + (u_k − ū_k)ᵀ R (u_k − ū_k) ] + terminal + soft penalties,
//! e_k = x_k − r_k (state tracking) or y_k − r_k (output tracking),
//! ```
//!
//! with bounds on u, Δu, x, y, soft state/output bounds (one slack per step
//! and row, l1·s + l2·s²), and a terminal weight given, equal to Q, or the
//! DARE solution ([`dare`]). [`MpcProblem::from_json_str`] validates
//! everything and names the key of any error; [`MpcProblem::cost`] evaluates J.
//!
//! ## Two QP formulations, both ½zᵀPz + qᵀz + c with c making the objective equal J
//! * [`sparse`] (in [`formulation`]): z = [u_0..u_{N−1}, x_1..x_N, s]; dynamics as equality rows;
//!   P and A block banded; size grows linearly with N.
//! * [`condensed`] (in [`formulation`]): z = [u_0..u_{N−1}, s]; x = Φx_0 + Γu eliminated; dense P
//!   over the inputs; state/output bounds become rows in u.
//!
//! Both share the interface [`MpcFormulation`]: per-step updates of x₀,
//! u_prev and the references recompute q, c, l, u in place with no
//! allocation (each module documents which entries change); P and A never
//! change, so a backend set up once only receives vector updates.
//!
//! ## Controllers and analysis
//! * [`riccati`]: the unconstrained optimum by the §3 Riccati recursion
//!   (corrected: the m×m form, cross terms for output tracking).
//! * [`stability`]: DARE, LQR gain, closed-loop eigenvalues, Lyapunov and
//!   LMI (31) certificates, the MPC-vs-LQR gain check.
//! * [`terminal_set`]: the maximal positively invariant set of the LQR closed
//!   loop inside the bounds (Gilbert & Tan), imposed on x_N by
//!   `"terminal": {"set": "lqr-invariant"}`.
//! * [`offset_free`]: offset-free tracking: the disturbance model, its
//!   steady-state Kalman filter and the target ([`OffsetFreeController`]
//!   steps on measured outputs).
//! * [`controller`]: the receding-horizon [`Controller`] (update, warm start
//!   from the shifted plan, solve, failure policy; allocation-free per step),
//!   also driving the data-driven predictor of [`data_driven`].
//!
//! ```
//! use mpc_qp::{build, Formulation, MpcFormulation, MpcProblem};
//! use qp_backends::{Backend, CommonSettings, Status};
//!
//! let problem = MpcProblem::from_json_str(r#"{
//!   "format": "mpc-problem/1",
//!   "model": {"A": [[1, 0.2], [0, 1]], "B": [[0.02], [0.2]]},
//!   "horizon": 10,
//!   "cost": {"Q": {"diag": [1, 1]}, "R": [[0.1]]},
//!   "constraints": {"u_min": [-1], "u_max": [1]},
//!   "x0": [1, 0]
//! }"#)?;
//! let mut sparse = build(&problem, Formulation::Sparse)?;
//! let condensed = build(&problem, Formulation::Condensed)?;
//! let mut solver = Backend::Clarabel.setup(sparse.qp(), &CommonSettings::default())?;
//! assert_eq!(solver.solve()?.status, Status::Solved);
//! let u = sparse.inputs(solver.solution().z)?;
//! // The QP objective is the cost J, in either formulation.
//! let j = problem.cost(&u);
//! assert!((condensed.qp().objective(&condensed.lift(&u)?) - j).abs() < 1e-9 * j.max(1.0));
//! // A new measurement: only vectors change, in place.
//! sparse.update_x0(&[0.5, 0.1])?;
//! solver.update_q(sparse.qp().q())?;
//! solver.update_bounds(sparse.qp().l(), sparse.qp().u())?;
//! assert_eq!(solver.solve()?.status, Status::Solved);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
pub mod controller;
pub mod dare;
pub mod data_driven;
pub mod error;
pub mod formulation;
pub mod model;
pub mod offset_free;
pub mod parse;
pub mod problem;
pub mod riccati;
pub mod stability;
pub mod terminal_set;

pub use condensed::CondensedQp;
pub use controller::{
    ControlledQp, Controller, ControllerOptions, DataDrivenController, OffsetFreeController,
    StepOutcome, StepReport,
};
pub use error::MpcError;
pub use formulation::{
    build, condensed, sparse, BuildOptions, Formulation, MemoryEstimate, MpcFormulation, MpcQp,
    DEFAULT_MAX_MEMORY,
};
pub use model::Model;
pub use problem::{Constraints, MpcProblem, SoftWeights, Terminal, Tracking};
pub use riccati::{solve_riccati, RiccatiSolution};
pub use sparse::SparseQp;
