//! mpc-engine
pub use mpc_bench;
pub use mpc_qp;
pub use qp_backends;
