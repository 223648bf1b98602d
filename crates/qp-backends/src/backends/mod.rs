//! The backends, one file each, and the dispatch from [`Backend`] to a set-up solver.

use crate::backend::{Backend, QpSolver};
use crate::error::SolverError;
use crate::qp::Qp;
use crate::settings::CommonSettings;

pub mod clarabel;

/// Whether a backend's implementation exists in this build.
pub(crate) fn is_implemented(backend: Backend) -> bool {
    match backend {
        Backend::Clarabel => true,
        Backend::Osqp => cfg!(feature = "osqp"),
        Backend::Subgradient | Backend::SubgradientPd => false,
        Backend::Newton | Backend::NewtonPd => false,
    }
}

/// Sets `backend` up on `qp` with default backend-specific settings.
pub(crate) fn setup(
    backend: Backend,
    qp: &Qp,
    settings: &CommonSettings,
) -> Result<Box<dyn QpSolver>, SolverError> {
    match backend {
        Backend::Clarabel => Ok(Box::new(clarabel::ClarabelBackend::setup(
            qp,
            clarabel::ClarabelSettings {
                common: *settings,
                ..Default::default()
            },
        )?)),
        Backend::Osqp => Err(SolverError::NotBuilt {
            backend: "osqp",
            hint: "build with `--features osqp` (needs a CMake binary on PATH)",
        }),
        other => Err(SolverError::NotBuilt {
            backend: other.name(),
            hint: "this backend is not implemented in this version",
        }),
    }
}
