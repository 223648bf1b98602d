//! The settings block every backend shares.

use crate::error::SolverError;

/// Settings every backend understands; each backend embeds this block in its
/// own settings struct and maps it onto its own knobs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommonSettings {
    /// One accuracy knob: each backend maps it onto its own tolerances
    /// (e.g. Clarabel's gap and feasibility tolerances, OSQP's eps_abs and eps_rel).
    pub tol: f64,
    /// Maximum number of iterations per solve; `None` takes the backend's own
    /// default (an interior-point method needs tens, a first-order one thousands).
    pub max_iter: Option<usize>,
    /// Wall-clock limit per solve in seconds; `None` for no limit.
    pub time_limit: Option<f64>,
    /// Print the solver's own log.
    pub verbose: bool,
    /// Polish the solution where the backend can (default on): the
    /// interior-point backends (`clarabel`, `newton`, `newton-pd`) refine a
    /// solved point by an exact solve on its active set ([`crate::polish`]),
    /// kept only when it passes the optimality checks at `tol`;
    /// `riccati-ipm` does the same through its Riccati recursion, and also
    /// ends a solve early when a polished iterate passes those checks at
    /// `tol/100`; `active-set` polishes the answers of its proximal
    /// iterations (a singular P); OSQP runs its own polishing. The
    /// subgradient methods ignore it.
    /// Whether a returned point is polished is
    /// [`crate::SolveSummary::polished`].
    pub polish: bool,
}

impl Default for CommonSettings {
    fn default() -> Self {
        Self {
            tol: 1e-8,
            max_iter: None,
            time_limit: None,
            verbose: false,
            polish: true,
        }
    }
}

impl CommonSettings {
    /// Checks every field; called by each backend's setup.
    pub fn validate(&self) -> Result<(), SolverError> {
        if !(self.tol.is_finite() && self.tol > 0.0) {
            return Err(SolverError::InvalidSettings {
                what: "tol",
                reason: format!("must be a positive finite number, got {}", self.tol),
            });
        }
        if self.max_iter == Some(0) {
            return Err(SolverError::InvalidSettings {
                what: "max_iter",
                reason: "must be at least 1".into(),
            });
        }
        if let Some(t) = self.time_limit {
            if t.is_nan() || t <= 0.0 {
                return Err(SolverError::InvalidSettings {
                    what: "time_limit",
                    reason: format!("must be positive seconds, got {t}"),
                });
            }
        }
        Ok(())
    }

    /// The iteration limit, or `default` when none is set.
    pub fn max_iter_or(&self, default: usize) -> usize {
        self.max_iter.unwrap_or(default)
    }
}
