//! The backends, one file each, and the dispatch from [`Backend`] to a set-up solver.

use crate::backend::{Backend, QpSolver};
use crate::error::SolverError;
use crate::qp::Qp;
use crate::settings::CommonSettings;

mod certificates;
pub mod clarabel;
pub mod newton;
#[cfg(feature = "osqp")]
pub mod osqp;
pub mod riccati_ipm;
pub mod subgradient;

/// Whether a backend's implementation exists in this build.
pub(crate) fn is_implemented(backend: Backend) -> bool {
    match backend {
        Backend::Clarabel => true,
        Backend::Osqp => cfg!(feature = "osqp"),
        Backend::Subgradient | Backend::SubgradientPd => true,
        Backend::Newton | Backend::NewtonPd => true,
        Backend::RiccatiIpm => true,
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
        #[cfg(feature = "osqp")]
        Backend::Osqp => Ok(Box::new(osqp::OsqpBackend::setup(
            qp,
            osqp::OsqpSettings {
                common: *settings,
                ..Default::default()
            },
        )?)),
        #[cfg(not(feature = "osqp"))]
        Backend::Osqp => Err(SolverError::NotBuilt {
            backend: "osqp",
            hint: "build with `--features osqp` (needs a CMake binary on PATH)",
        }),
        Backend::Newton => Ok(Box::new(newton::NewtonBackend::setup(
            qp,
            newton::NewtonSettings {
                common: *settings,
                ..Default::default()
            },
        )?)),
        Backend::NewtonPd => Ok(Box::new(newton::NewtonPdBackend::setup(
            qp,
            newton::NewtonPdSettings {
                common: *settings,
                ..Default::default()
            },
        )?)),
        Backend::RiccatiIpm => Ok(Box::new(riccati_ipm::RiccatiIpmBackend::setup(
            qp,
            riccati_ipm::RiccatiIpmSettings {
                common: *settings,
                ..Default::default()
            },
        )?)),
        Backend::Subgradient => Ok(Box::new(subgradient::SubgradientBackend::setup(
            qp,
            subgradient::SubgradientSettings {
                common: *settings,
                ..Default::default()
            },
        )?)),
        Backend::SubgradientPd => Ok(Box::new(subgradient::SubgradientPdBackend::setup(
            qp,
            subgradient::SubgradientSettings {
                common: *settings,
                ..Default::default()
            },
        )?)),
    }
}
