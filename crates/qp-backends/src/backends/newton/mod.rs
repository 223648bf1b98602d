//! The Newton baselines: a classical log-barrier method ([`NewtonBackend`],
//! `newton`) and a primal–dual interior-point method with Mehrotra's
//! predictor–corrector ([`NewtonPdBackend`], `newton-pd`).
//!
//! Both take the standard QP `min ½zᵀPz + qᵀz + c s.t. l ≤ Az ≤ u`, keep the
//! equality rows (`l_i = u_i`) as linear equality constraints, and give each
//! finite side of the other rows a slack `s_k > 0`; rows with both sides
//! infinite are dropped. The data are Ruiz-equilibrated once at setup
//! (`equilibrate`, frozen factors; see `scaling.rs`) and every stopping test
//! is evaluated in the original units.
//!
//! * [`barrier`]: the classical method — μ-centering problems solved by the
//!   infeasible-start Newton method, backtracking line search strictly
//!   inside `s > 0`, μ decreased geometrically; a phase-I problem (sum of
//!   infeasibilities) certifies an infeasible QP.
//! * [`pdip`]: the improved method — Mehrotra predictor–corrector on the
//!   primal–dual system, fraction-to-boundary rule, infeasibility detection
//!   by checked Farkas / recession certificates.
//!
//! Both solve, at each Newton step, one reduced quasi-definite KKT system
//! `[[P + ρI, Aᵀ], [A, −(E + δI)]]` (see [`KktMethod`] and `kkt.rs`): faer's
//! sparse LDLᵀ (symbolic factorization at setup, numeric per iteration) or a
//! dense LDLᵀ for small or dense problems, with static and dynamic
//! regularization and iterative refinement. `solve` allocates nothing: every
//! buffer and faer's scratch are sized at setup.
//!
//! Updates of q, l, u and of P and A values are applied in place (rescaled
//! with the factors frozen at setup); an update that changes which bounds
//! are finite or which rows are equalities is refused. Neither method takes
//! a warm start.
//!
//! With [`crate::CommonSettings::polish`] (the default) a returned point is
//! polished ([`crate::polish`]): an exact solve on its active set, kept only
//! when it passes the optimality checks at `tol`; a kept point is reported
//! `solved` with [`crate::SolveSummary::polished`] set.
//!
//! ```
//! use qp_backends::backends::newton::{NewtonPdBackend, NewtonPdSettings};
//! use qp_backends::{CscMatrix, Qp, QpSolver, Status};
//!
//! let p = CscMatrix::from_triplets("P", 2, 2, &[0, 0, 1], &[0, 1, 1], &[4.0, 1.0, 2.0])?;
//! let a = CscMatrix::from_triplets("A", 3, 2, &[0, 0, 1, 2], &[0, 1, 0, 1], &[1.0; 4])?;
//! let qp = Qp::new(p, vec![1.0, 1.0], 0.0, a, vec![1.0, 0.0, 0.0], vec![1.0, 0.7, 0.7])?;
//! let mut solver = NewtonPdBackend::setup(&qp, NewtonPdSettings::default())?;
//! let summary = solver.solve()?;
//! assert_eq!(summary.status, Status::Solved);
//! assert!((summary.objective - 1.88).abs() < 1e-7);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod barrier;
pub(crate) mod ipm;
pub(crate) mod kkt;
pub mod pdip;
mod phase_one;
pub(crate) mod scaling;
mod settings;

pub use barrier::NewtonBackend;
pub use kkt::KktMethod;
pub use pdip::NewtonPdBackend;
pub use settings::{NewtonPdSettings, NewtonSettings};
