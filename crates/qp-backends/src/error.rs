//! Errors: misuse of the API, invalid data, numerical breakdown at setup.
//!
//! Solver *outcomes* (infeasible, iteration limit, a breakdown during the
//! solve, ...) are not errors: they are [`crate::Status`] values inside `Ok`.

use thiserror::Error;

use crate::backend::Backend;

/// Everything that can go wrong when building a QP or reading a `qp/1` file.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum QpError {
    /// A vector or matrix has the wrong size.
    #[error("{what}: expected {expected}, got {got}")]
    DimensionMismatch {
        /// Which key or argument.
        what: &'static str,
        /// The expected shape, in words.
        expected: String,
        /// What was given.
        got: String,
    },
    /// A value that must be finite is NaN or infinite.
    #[error("{what}: entry {index} is not a finite number")]
    NonFinite {
        /// Which key or argument.
        what: &'static str,
        /// The offending position.
        index: usize,
    },
    /// A sparse matrix is malformed.
    #[error("{what}: {reason}")]
    InvalidMatrix {
        /// Which matrix.
        what: &'static str,
        /// What is wrong.
        reason: String,
    },
    /// `P` has an entry below the diagonal.
    #[error("P: entry ({row}, {col}) is below the diagonal; list the upper triangle only")]
    NotUpperTriangular {
        /// Row of the entry.
        row: usize,
        /// Column of the entry.
        col: usize,
    },
    /// A finite bound that the infinity rule ([`crate::rows`]) puts at the
    /// wrong infinity: a lower bound ≥ 10²⁰ or an upper bound ≤ −10²⁰.
    #[error(
        "{what}: row {row} is {value}; a bound with |b| ≥ 1e20 is infinite, and a lower bound \
         cannot be +∞ nor an upper bound −∞"
    )]
    BoundAtInfinity {
        /// `l` or `u`.
        what: &'static str,
        /// The row.
        row: usize,
        /// The bound.
        value: f64,
    },
    /// `l_i > u_i`, or a bound is NaN.
    #[error("bounds: row {row} has l = {lower} > u = {upper}")]
    InvertedBounds {
        /// The row.
        row: usize,
        /// Its lower bound.
        lower: f64,
        /// Its upper bound.
        upper: f64,
    },
    /// P is not positive semidefinite: the QP is not convex, and no backend
    /// may report a point of it as solved ([`crate::convexity`]).
    #[error("{what}: the QP is not convex: {failure}")]
    NotConvex {
        /// The matrix (`P`).
        what: &'static str,
        /// The evidence of the definiteness test.
        failure: crate::convexity::DefinitenessFailure,
    },
    /// The QP has no variables (n = 0): there is nothing to solve.
    #[error("n: the QP has no variables (n = 0); there is nothing to solve")]
    NoVariables,
    /// A JSON document is malformed or does not follow its format.
    #[error("{key}: {reason}")]
    Format {
        /// The key (path) that is wrong.
        key: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A stage descriptor does not match the QP (see [`crate::stages`]).
    #[error("stages: {reason}")]
    Stages {
        /// What does not match, naming the variable, row or entry.
        reason: String,
    },
}

/// Errors a backend reports: misuse, unsupported operations, breakdown.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum SolverError {
    /// The QP itself is invalid.
    #[error(transparent)]
    Qp(#[from] QpError),
    /// A setting is out of its range.
    #[error("settings: {what}: {reason}")]
    InvalidSettings {
        /// The setting.
        what: &'static str,
        /// Why it is rejected.
        reason: String,
    },
    /// An argument has the wrong length.
    #[error("{what}: expected length {expected}, got {got}")]
    DimensionMismatch {
        /// Which argument.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Given length.
        got: usize,
    },
    /// An update would change the sparsity pattern frozen at setup.
    #[error("{what}: the sparsity pattern differs from the one given at setup")]
    PatternChanged {
        /// Which matrix.
        what: &'static str,
    },
    /// The backend cannot do this operation.
    #[error("backend {backend}: {operation} is not supported")]
    Unsupported {
        /// The backend.
        backend: Backend,
        /// The operation.
        operation: &'static str,
    },
    /// The backend is known but was not compiled in.
    #[error("backend {backend} is not built in: {hint}")]
    NotBuilt {
        /// The backend.
        backend: Backend,
        /// How to enable it.
        hint: &'static str,
    },
    /// The problem is not convex (P is not positive semidefinite).
    #[error("the problem is not convex: P is not positive semidefinite")]
    NonConvex,
    /// Numerical breakdown during setup (a breakdown during a solve is the
    /// status [`crate::Status::NumericalError`], never this error).
    #[error("numerical breakdown: {0}")]
    Numerical(String),
    /// An error reported by an underlying solver library.
    #[error("{backend}: {message}")]
    Backend {
        /// The backend.
        backend: Backend,
        /// The library's message.
        message: String,
    },
}
