//! # mpc-engine
//!
//! Constrained linear MPC on convex QP. This facade re-exports the three
//! crates of the workspace:
//!
//! * [`qp_backends`]: the standard QP and the solver backends;
//! * [`mpc_qp`]: MPC problems, their QP formulations, Riccati, stability;
//! * [`mpc_bench`]: the solve command and the benchmark harness.

pub use mpc_bench;
pub use mpc_qp;
pub use qp_backends;
