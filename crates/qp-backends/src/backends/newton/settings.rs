//! Settings of the two Newton backends.

use crate::error::SolverError;
use crate::settings::CommonSettings;

use super::kkt::KktMethod;

/// Settings of the classical Newton (log-barrier) backend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonSettings {
    /// The shared block: `tol` is the relative tolerance of the primal and
    /// dual residuals, of the complementarity `sᵀν` and of the primal–dual
    /// objective gap; `max_iter` counts Newton steps (default 1000: the barrier method takes several hundred on ill-conditioned condensed MPC QPs, e.g. 627 on the oscillating masses).
    pub common: CommonSettings,
    /// Ruiz equilibration of the data (default on).
    pub equilibrate: bool,
    /// Factor by which the barrier parameter μ shrinks after each centering,
    /// in (0, 1) (default 0.1).
    pub mu_factor: f64,
    /// A centering problem is solved when every side has
    /// `|s_k ν_k / μ − 1| ≤ centering_tol` and the point is feasible to
    /// `tol`, in (0, 1) (default 0.05).
    pub centering_tol: f64,
    /// Backtracking factor of the line search, in (0, 1) (default 0.5).
    pub backtrack: f64,
    /// Force the dense or sparse KKT factorization (`None`: automatic).
    pub kkt: Option<KktMethod>,
}

impl Default for NewtonSettings {
    fn default() -> Self {
        Self {
            common: CommonSettings::default(),
            equilibrate: true,
            mu_factor: 0.1,
            centering_tol: 0.05,
            backtrack: 0.5,
            kkt: None,
        }
    }
}

fn open_unit(what: &'static str, x: f64) -> Result<(), SolverError> {
    if x > 0.0 && x < 1.0 {
        Ok(())
    } else {
        Err(SolverError::InvalidSettings {
            what,
            reason: format!("must lie in (0, 1), got {x}"),
        })
    }
}

impl NewtonSettings {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), SolverError> {
        self.common.validate()?;
        open_unit("mu_factor", self.mu_factor)?;
        open_unit("centering_tol", self.centering_tol)?;
        open_unit("backtrack", self.backtrack)
    }
}

/// Settings of the improved Newton (primal–dual, Mehrotra) backend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonPdSettings {
    /// The shared block: `tol` is the relative tolerance of the primal and
    /// dual residuals, of the complementarity `sᵀλ` and of the primal–dual
    /// objective gap; `max_iter` counts iterations (default 100).
    pub common: CommonSettings,
    /// Ruiz equilibration of the data (default on).
    pub equilibrate: bool,
    /// Tolerance ε of the infeasibility certificates (see the module docs),
    /// positive (default 1e-8).
    pub infeasibility_tol: f64,
    /// Fraction-to-boundary factor τ: each step goes at most τ of the way to
    /// the boundary of s ≥ 0, λ ≥ 0, in (0, 1) (default 0.99).
    pub step_fraction: f64,
    /// Force the dense or sparse KKT factorization (`None`: automatic).
    pub kkt: Option<KktMethod>,
}

impl Default for NewtonPdSettings {
    fn default() -> Self {
        Self {
            common: CommonSettings::default(),
            equilibrate: true,
            infeasibility_tol: 1e-8,
            step_fraction: 0.99,
            kkt: None,
        }
    }
}

impl NewtonPdSettings {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), SolverError> {
        self.common.validate()?;
        if !(self.infeasibility_tol > 0.0 && self.infeasibility_tol.is_finite()) {
            return Err(SolverError::InvalidSettings {
                what: "infeasibility_tol",
                reason: format!(
                    "must be a positive finite number, got {}",
                    self.infeasibility_tol
                ),
            });
        }
        open_unit("step_fraction", self.step_fraction)
    }
}
