//! # qp-backends
//!
//! The standard convex quadratic program and the solvers that take it.
//!
//! ```text
//! minimize   ½ zᵀ P z + qᵀ z + c
//! subject to l ≤ A z ≤ u            (z ∈ ℝⁿ, A ∈ ℝ^{m×n})
//! ```
//!
//! * [`Qp`] holds the data, validated on construction: `P` is the upper
//!   triangle of a symmetric positive semidefinite matrix in CSC form, `A` is
//!   CSC, bounds may be infinite, `l_i = u_i` marks an equality row.
//! * [`QpSolver`] is the backend trait: set up once (conversion,
//!   factorization, workspace), then update `q`, `l`, `u` or matrix values
//!   with the pattern frozen, warm start, solve. Outcomes are [`Status`]
//!   values; errors are misuse or breakdown.
//! * [`Backend`] names the backends; [`Backend::setup`] builds one.
//! * Residuals are computed here ([`Qp::residuals_with`]) from the returned
//!   `(z, y)`, never copied from a solver, so backends are compared on one
//!   measure.
//! * [`polish`] refines an interior-point answer by an exact solve on its
//!   active set, kept only when it passes the optimality checks; the
//!   interior-point backends call it by default ([`CommonSettings::polish`],
//!   reported as [`SolveSummary::polished`]).
//!
//! The backends ([`backends`], one module each):
//!
//! | backend | method | warm start | certifies infeasibility | budget iterate usable, gap certificate | preferred form |
//! | --- | --- | --- | --- | --- | --- |
//! | `active-set` (the default) | dual active set on the least-distance form, hot-started across solves | yes | yes | no | dense |
//! | `clarabel` | interior point on the zero and nonnegative cones | no | yes | no | sparse |
//! | `osqp` (feature `osqp`) | ADMM (operator splitting), the C library | yes | yes | no | sparse |
//! | `newton` | classical log-barrier Newton, infeasible start, phase I on failure | no | yes | no | sparse |
//! | `newton-pd` | primal–dual interior point, Mehrotra predictor–corrector | no | yes | no | sparse |
//! | `riccati-ipm` | the same interior point, Newton system by a Riccati recursion over the stages (staged QPs only: [`stages`]) | yes | yes | no | sparse |
//! | `subgradient` | projected subgradient on an exact penalty (accelerated when smooth), certificate (54) | yes | no | yes | dense |
//! | `subgradient-pd` | primal–dual (Arrow–Hurwicz) subgradient | yes | no | yes | dense |
//!
//! These facts are [`Capabilities`] ([`Backend::capabilities`], known
//! before any setup): code outside this crate asks them, never a backend's
//! identity. Every backend reads infinity by one rule, owned by [`Qp`]: a
//! bound with `|b| ≥ 10²⁰` is absent ([`rows`]). The cargo feature `clap`
//! derives `clap::ValueEnum` on [`Backend`].
//!
//! This crate knows nothing about MPC.
//!
//! ```
//! use qp_backends::{Backend, CommonSettings, CscMatrix, Qp, Status};
//!
//! // minimize ½(4z₀² + 2z₀z₁ + 2z₁²) + z₀ + z₁  s.t.  z₀ + z₁ = 1, 0 ≤ z ≤ 0.7
//! let p = CscMatrix::from_triplets("P", 2, 2, &[0, 0, 1], &[0, 1, 1], &[4.0, 1.0, 2.0])?;
//! let a = CscMatrix::from_triplets("A", 3, 2, &[0, 0, 1, 2], &[0, 1, 0, 1], &[1.0; 4])?;
//! let qp = Qp::new(p, vec![1.0, 1.0], 0.0, a, vec![1.0, 0.0, 0.0], vec![1.0, 0.7, 0.7])?;
//! let mut solver = Backend::Clarabel.setup(&qp, &CommonSettings::default())?;
//! let summary = solver.solve()?;
//! assert_eq!(summary.status, Status::Solved);
//! assert!((summary.objective - 1.88).abs() < 1e-7);
//! assert!((solver.solution().z[0] - 0.3).abs() < 1e-6);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod backend;
pub mod backends;
pub mod convexity;
pub mod csc;
pub mod error;
pub mod io;
pub mod json;
pub mod polish;
pub mod qp;
pub mod rows;
pub mod settings;
pub mod solution;
pub mod stages;

pub use backend::{Backend, Capabilities, ProblemForm, QpSolver};
pub use csc::CscMatrix;
pub use error::{QpError, SolverError};
pub use qp::{Qp, Residuals};
pub use rows::{is_finite_bound, RowClassification, RowKind, INFINITE_BOUND};
pub use settings::CommonSettings;
pub use solution::{SolutionView, SolveSummary, Status};
pub use stages::{Stage, StageStructure};
