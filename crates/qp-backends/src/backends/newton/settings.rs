//! Settings of the two Newton backends.

use crate::error::SolverError;
use crate::settings::CommonSettings;

use super::kkt::KktMethod;

/// Settings of the classical Newton (log-barrier) backend (see
/// [`super::barrier`] for the method and the reasons behind the defaults).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonSettings {
    /// The shared block: `tol` is the relative tolerance of the primal and
    /// dual residuals, of the complementarity `sᵀν` and of the primal–dual
    /// objective gap (and of polishing's checks); `max_iter` counts Newton
    /// steps, the phase I's included (default 500; the MPC samples take
    /// 20–65 at `tol = 1e-9`, the small Maros–Meszaros problems up to ~150);
    /// `polish` polishes the returned point (see [`super`]).
    pub common: CommonSettings,
    /// Ruiz equilibration of the data (default on).
    pub equilibrate: bool,
    /// Factor by which the barrier parameter μ shrinks after each centering,
    /// in (0, 1) (default 0.1: Boyd & Vandenberghe's t-multiplier 10; smaller
    /// factors take fewer centerings but more Newton steps each).
    pub mu_factor: f64,
    /// A centering problem is solved when the Newton decrement of `ψ_μ/μ`
    /// has `λ²/2 ≤ centering_tol` and the point is feasible (to `tol`, or by
    /// the full step just taken); positive (default 0.25, i.e. λ ≤ 1/√2).
    pub centering_tol: f64,
    /// Backtracking factor of the line search, in (0, 1) (default 0.5).
    pub backtrack: f64,
    /// Fraction-to-boundary factor: a step goes at most this fraction of the
    /// way to the boundary of `s ≥ 0`, in (0, 1) (default 0.9, so an active
    /// slack shrinks at most to the next centre; 0.99 leaves the active
    /// slacks far below it and costs ~50% more steps).
    pub step_fraction: f64,
    /// Tolerance ε of the infeasibility certificate taken from the phase-I
    /// problem (the test of `newton-pd`, see [`super::barrier`]), positive
    /// (default 1e-8).
    pub infeasibility_tol: f64,
    /// Force the dense or sparse KKT factorization (`None`: automatic).
    pub kkt: Option<KktMethod>,
}

impl Default for NewtonSettings {
    fn default() -> Self {
        Self {
            common: CommonSettings::default(),
            equilibrate: true,
            mu_factor: 0.1,
            centering_tol: 0.25,
            backtrack: 0.5,
            step_fraction: 0.9,
            infeasibility_tol: 1e-8,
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

fn positive(what: &'static str, x: f64) -> Result<(), SolverError> {
    if x > 0.0 && x.is_finite() {
        Ok(())
    } else {
        Err(SolverError::InvalidSettings {
            what,
            reason: format!("must be a positive finite number, got {x}"),
        })
    }
}

impl NewtonSettings {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), SolverError> {
        self.common.validate()?;
        open_unit("mu_factor", self.mu_factor)?;
        if !(self.centering_tol > 0.0 && self.centering_tol.is_finite()) {
            return Err(SolverError::InvalidSettings {
                what: "centering_tol",
                reason: format!(
                    "must be a positive finite number, got {}",
                    self.centering_tol
                ),
            });
        }
        open_unit("backtrack", self.backtrack)?;
        open_unit("step_fraction", self.step_fraction)?;
        positive("infeasibility_tol", self.infeasibility_tol)
    }
}

/// Settings of the improved Newton (primal–dual, Mehrotra) backend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NewtonPdSettings {
    /// The shared block: `tol` is the relative tolerance of the primal and
    /// dual residuals, of the complementarity `sᵀλ` and of the primal–dual
    /// objective gap (and of polishing's checks); `max_iter` counts
    /// iterations (default 100); `polish` polishes the returned point (see
    /// [`super`]).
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
        positive("infeasibility_tol", self.infeasibility_tol)?;
        open_unit("step_fraction", self.step_fraction)
    }
}
