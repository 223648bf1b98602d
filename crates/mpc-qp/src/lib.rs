//! # mpc-qp
//!
//! Linear MPC problems and their QP formulations.
pub mod dare;
pub mod error;
pub mod model;
pub mod problem;

pub use error::MpcError;
pub use model::Model;
pub use problem::{Constraints, MpcProblem, SoftWeights, Terminal, Tracking};
