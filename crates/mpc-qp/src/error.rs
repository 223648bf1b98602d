//! Errors of the MPC layer: invalid problems, and failures passed up from backends.

use thiserror::Error;

/// Everything that can go wrong when reading, validating or formulating an MPC problem.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum MpcError {
    /// A key holds a value of the wrong shape (`key` is a dotted path such as `model.B`).
    #[error("{key}: expected {expected}, got {got}")]
    Shape {
        /// The key, as a dotted path.
        key: String,
        /// The expected shape, in words (e.g. "3×1 matrix (n×m)").
        expected: String,
        /// What was found.
        got: String,
    },
    /// A key holds an invalid value (non-finite, negative weight, unknown string, ...).
    #[error("{key}: {reason}")]
    Invalid {
        /// The key, as a dotted path.
        key: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A required key is absent.
    #[error("{key}: missing required key")]
    Missing {
        /// The key, as a dotted path.
        key: String,
    },
    /// The DARE has no stabilizing solution for these data.
    #[error("{key}: no stabilizing solution of the discrete algebraic Riccati equation: {reason}")]
    NoStabilizingSolution {
        /// The key that asked for it (`cost.P`).
        key: String,
        /// Why (unstabilizable mode, unobservable mode on the unit circle, no convergence).
        reason: String,
    },
    /// The QP a formulation would build is over the memory budget
    /// ([`crate::formulation::budget`]); nothing was allocated.
    #[error(
        "{key}: {what} (about {}); the limit is {}",
        crate::formulation::budget::human_bytes(*bytes),
        crate::formulation::budget::human_bytes(*limit as f64)
    )]
    TooLarge {
        /// The key that sets the size (`horizon`, or `model.A`).
        key: String,
        /// What it gives, in words (variables, rows, nonzeros).
        what: String,
        /// The estimated bytes.
        bytes: f64,
        /// The budget in bytes.
        limit: u64,
    },
    /// A runtime argument has the wrong length.
    #[error("{what}: expected length {expected}, got {got}")]
    DimensionMismatch {
        /// Which argument.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// A runtime argument is not finite.
    #[error("{what}: entry {index} is not a finite number")]
    NonFinite {
        /// Which argument.
        what: &'static str,
        /// The position.
        index: usize,
    },
    /// The QP could not be built.
    #[error(transparent)]
    Qp(#[from] qp_backends::QpError),
    /// A backend failed (misuse or breakdown, not an ordinary status).
    #[error(transparent)]
    Solver(#[from] qp_backends::SolverError),
}
