//! # mpc-qp
//!
//! Linear MPC problems and their QP formulations.
pub mod condensed;
pub mod controller;
pub mod dare;
pub mod data_driven;
pub mod error;
pub mod formulation;
pub mod model;
pub mod parse;
pub mod problem;
pub mod riccati;
pub mod sparse;
pub mod stability;

pub use condensed::CondensedQp;
pub use controller::{
    ControlledQp, Controller, ControllerOptions, DataDrivenController, StepOutcome, StepReport,
};
pub use error::MpcError;
pub use formulation::{build, Formulation, MpcFormulation, MpcQp};
pub use model::Model;
pub use problem::{Constraints, MpcProblem, SoftWeights, Terminal, Tracking};
pub use riccati::{solve_riccati, RiccatiSolution};
pub use sparse::SparseQp;
