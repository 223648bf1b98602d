//! Settings of the `riccati-ipm` backend.

use crate::error::SolverError;
use crate::settings::CommonSettings;

/// Settings of the Riccati-structured interior-point backend (see
/// [`super`] for the method and the stopping test).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RiccatiIpmSettings {
    /// The shared block: `tol` is the relative tolerance of the primal and
    /// dual residuals, of the complementarity `sᵀλ` and of the primal–dual
    /// objective gap; `max_iter` counts iterations (default 100).
    pub common: CommonSettings,
    /// Tolerance ε of the infeasibility certificates, positive (default 1e-8).
    pub infeasibility_tol: f64,
    /// Fraction-to-boundary factor τ: each step goes at most τ of the way to
    /// the boundary of s ≥ 0, λ ≥ 0, in (0, 1) (default 0.99).
    pub step_fraction: f64,
    /// A warm-started solve clips every slack and multiplier of the given
    /// point to at least this value, so that it starts inside s, λ > 0
    /// (positive, default 1e-3; see the module docs for the measurements).
    pub warm_start_margin: f64,
    /// Gondzio centrality correctors per iteration at most, each one more
    /// solve with the iteration's factorization, tried while the step is
    /// short and kept only when it lengthens it. `None` (the default):
    /// one when the stage blocks make the factorization at least four
    /// times a solve's cost, none otherwise; `Some(0)` is plain Mehrotra.
    /// See the module docs.
    pub centrality_correctors: Option<usize>,
}

impl Default for RiccatiIpmSettings {
    fn default() -> Self {
        Self {
            common: CommonSettings::default(),
            infeasibility_tol: 1e-8,
            step_fraction: 0.99,
            warm_start_margin: 1e-3,
            centrality_correctors: None,
        }
    }
}

impl RiccatiIpmSettings {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), SolverError> {
        self.common.validate()?;
        for (what, v) in [
            ("infeasibility_tol", self.infeasibility_tol),
            ("warm_start_margin", self.warm_start_margin),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(SolverError::InvalidSettings {
                    what,
                    reason: format!("must be a positive finite number, got {v}"),
                });
            }
        }
        if !(self.step_fraction > 0.0 && self.step_fraction < 1.0) {
            return Err(SolverError::InvalidSettings {
                what: "step_fraction",
                reason: format!("must lie in (0, 1), got {}", self.step_fraction),
            });
        }
        Ok(())
    }
}
