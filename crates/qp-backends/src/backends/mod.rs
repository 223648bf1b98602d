//! The backends, one module each, and the dispatch from [`Backend`] to its
//! static facts (`capabilities`) and to a set-up solver (`setup`).

use crate::backend::{Backend, Capabilities, ProblemForm, QpSolver};
use crate::error::SolverError;
use crate::qp::Qp;
use crate::settings::CommonSettings;

pub mod active_set;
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
        Backend::Clarabel | Backend::ActiveSet => true,
        Backend::Osqp => cfg!(feature = "osqp"),
        Backend::Subgradient | Backend::SubgradientPd => true,
        Backend::Newton | Backend::NewtonPd => true,
        Backend::RiccatiIpm => true,
    }
}

/// The static facts of each backend (what [`Backend::capabilities`] and
/// every set-up solver's [`QpSolver::capabilities`] report).
pub(crate) fn capabilities(backend: Backend) -> Capabilities {
    match backend {
        Backend::Clarabel => Capabilities {
            matrix_updates: true,
            warm_start: false,
            detects_infeasibility: true,
            budget_iterate_usable: false,
            gap_certificate: false,
            preferred_form: ProblemForm::Sparse,
            needs_stages: false,
        },
        Backend::Osqp => Capabilities {
            matrix_updates: true,
            warm_start: true,
            detects_infeasibility: true,
            budget_iterate_usable: false,
            gap_certificate: false,
            preferred_form: ProblemForm::Sparse,
            needs_stages: false,
        },
        Backend::Newton => Capabilities {
            matrix_updates: true,
            warm_start: false,
            detects_infeasibility: true,
            budget_iterate_usable: false,
            gap_certificate: false,
            preferred_form: ProblemForm::Sparse,
            needs_stages: false,
        },
        Backend::NewtonPd => Capabilities {
            matrix_updates: true,
            warm_start: false,
            detects_infeasibility: true,
            budget_iterate_usable: false,
            gap_certificate: false,
            preferred_form: ProblemForm::Sparse,
            needs_stages: false,
        },
        // The Riccati recursion needs the stage structure of the sparse form.
        Backend::RiccatiIpm => Capabilities {
            matrix_updates: true,
            warm_start: true,
            detects_infeasibility: true,
            budget_iterate_usable: false,
            gap_certificate: false,
            preferred_form: ProblemForm::Sparse,
            needs_stages: true,
        },
        // The dual active-set method factors a dense Hessian: it wants the
        // few variables of the dense (condensed) form.
        Backend::ActiveSet => Capabilities {
            matrix_updates: true,
            warm_start: true,
            detects_infeasibility: true,
            budget_iterate_usable: false,
            gap_certificate: false,
            preferred_form: ProblemForm::Dense,
            needs_stages: false,
        },
        // Both subgradient methods are fixed-budget online methods whose best
        // iterate is the answer, with the certificate (54); on the dense
        // (condensed) form with input bounds only the box is the whole
        // feasible set and the method is smooth (see `subgradient`).
        Backend::Subgradient | Backend::SubgradientPd => Capabilities {
            matrix_updates: true,
            warm_start: true,
            detects_infeasibility: false,
            budget_iterate_usable: true,
            gap_certificate: true,
            preferred_form: ProblemForm::Dense,
            needs_stages: false,
        },
    }
}

/// Sets `backend` up on `qp` with default backend-specific settings.
pub(crate) fn setup(
    backend: Backend,
    qp: &Qp,
    settings: &CommonSettings,
) -> Result<Box<dyn QpSolver>, SolverError> {
    match backend {
        Backend::ActiveSet => Ok(Box::new(active_set::ActiveSetBackend::setup(
            qp,
            active_set::ActiveSetSettings {
                common: *settings,
                ..Default::default()
            },
        )?)),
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
            backend: Backend::Osqp,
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
