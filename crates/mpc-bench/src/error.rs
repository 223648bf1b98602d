//! Errors of the harness and the command line.

use thiserror::Error;

/// What stops a command: bad input, a backend that cannot run, I/O.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum BenchError {
    /// Unreadable or invalid input (the message names the key).
    #[error("{0}")]
    Input(String),
    /// A backend could not be set up or failed.
    #[error(transparent)]
    Solver(#[from] qp_backends::SolverError),
    /// An MPC problem could not be formulated (over the memory budget: the
    /// message says how to raise it).
    #[error("{}", mpc_message(.0))]
    Mpc(#[from] mpc_qp::MpcError),
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
}

impl BenchError {
    /// A setup error: invalid QP data count as bad input.
    pub fn from_setup(e: qp_backends::SolverError) -> Self {
        match e {
            qp_backends::SolverError::Qp(q) => BenchError::Input(q.to_string()),
            other => BenchError::Solver(other),
        }
    }
}

fn mpc_message(e: &mpc_qp::MpcError) -> String {
    match e {
        mpc_qp::MpcError::TooLarge { .. } => {
            format!("{e}{}", crate::commands::settings::MEMORY_HINT)
        }
        other => other.to_string(),
    }
}
