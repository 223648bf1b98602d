//! Settings of the two subgradient backends and the step rules.

use crate::error::SolverError;
use crate::settings::CommonSettings;

/// How the step γ_t of iteration t (counted from 0 in each solve) is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepRule {
    /// [`StepRule::Accelerated`] when the problem has no penalized rows (the
    /// method is then smooth); otherwise [`StepRule::DiminishingSqrt`] for
    /// the projected method and [`StepRule::Constant`] for the primal–dual one.
    Auto,
    /// γ_t = c.
    Constant,
    /// γ_t = c / √(t + 1).
    DiminishingSqrt,
    /// Polyak's step γ_t = c · (f(z_t) − f⋆) / ‖g_t‖² with the target f⋆ of
    /// [`SubgradientSettings::polyak_target`] (c defaults to 1; once
    /// f(z_t) ≤ f⋆ the step falls back to the √ rule).
    Polyak,
    /// Accelerated projected gradient (FISTA, step 1/L, gradient-based
    /// momentum restart). Only for problems without penalized rows, where the
    /// objective is smooth; setup refuses it otherwise.
    Accelerated,
}

impl StepRule {
    /// The name used in tables and logs.
    pub fn name(self) -> &'static str {
        match self {
            StepRule::Auto => "auto",
            StepRule::Constant => "constant",
            StepRule::DiminishingSqrt => "c/sqrt(t+1)",
            StepRule::Polyak => "polyak",
            StepRule::Accelerated => "accelerated",
        }
    }
}

/// Settings of [`super::SubgradientBackend`] and [`super::SubgradientPdBackend`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubgradientSettings {
    /// The shared block: `tol` is the tolerance of the stopping test (our
    /// residuals and, when there is one, the gap bound relative to
    /// max(1, |f|)); `max_iter` defaults to [`DEFAULT_MAX_ITER`];
    /// `time_limit` is checked every iteration; `polish` is ignored.
    pub common: CommonSettings,
    /// The step rule.
    pub step_rule: StepRule,
    /// The constant c of the step rules; `None` chooses it from the data
    /// (L = λ_max(P), T = the iteration budget): projected method c = 1/L for
    /// the √ rule and 1/(L√T) for the constant rule (the constant step that
    /// balances (54) over T steps, up to the unknown ratio D/G); primal–dual
    /// c = 1/(L + ‖A_pen‖₂) for both; c = 1 for Polyak.
    pub step_constant: Option<f64>,
    /// The exact-penalty weight ρ; `None` estimates it at setup (see the
    /// module docs). Must exceed ‖y⋆‖∞ over the penalized rows for the
    /// penalized problem to have the QP's minimizer.
    pub rho: Option<f64>,
    /// The Lipschitz constant L of z ↦ Pz (λ_max(P)); `None` estimates it
    /// by power iteration at setup.
    pub lipschitz: Option<f64>,
    /// Return the ergodic average Σγ_t z_t / Σγ_t (and for the primal–dual
    /// method the average multipliers) instead of the best iterate.
    /// Ignored by the accelerated rule.
    pub averaging: bool,
    /// The target value f⋆ of the Polyak rule (required by it).
    pub polyak_target: Option<f64>,
    /// Primal–dual only: the ratio σ_t/γ_t of the dual to the primal step;
    /// `None` takes 1.
    pub dual_step_ratio: Option<f64>,
    /// The stopping test (residuals and bound) is evaluated every this many
    /// iterations (and at the last one).
    pub check_every: usize,
}

/// The default iteration budget per solve: 20 000 iterations, what the
/// nonsmooth (penalized) condensed MPC samples need to come within 1e-3 of
/// their optimum (the rate of a subgradient method is O(1/√T)). The
/// controller sets its own per-step budget for online use.
pub const DEFAULT_MAX_ITER: usize = 20_000;

impl Default for SubgradientSettings {
    fn default() -> Self {
        Self {
            common: CommonSettings::default(),
            step_rule: StepRule::Auto,
            step_constant: None,
            rho: None,
            lipschitz: None,
            averaging: false,
            polyak_target: None,
            dual_step_ratio: None,
            check_every: 10,
        }
    }
}

fn positive(what: &'static str, v: Option<f64>) -> Result<(), SolverError> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => Err(SolverError::InvalidSettings {
            what,
            reason: format!("must be a positive finite number, got {x}"),
        }),
        _ => Ok(()),
    }
}

impl SubgradientSettings {
    /// Checks every field (setup calls it).
    pub fn validate(&self) -> Result<(), SolverError> {
        self.common.validate()?;
        positive("step_constant", self.step_constant)?;
        positive("rho", self.rho)?;
        positive("lipschitz", self.lipschitz)?;
        positive("dual_step_ratio", self.dual_step_ratio)?;
        if let Some(t) = self.polyak_target {
            if !t.is_finite() {
                return Err(SolverError::InvalidSettings {
                    what: "polyak_target",
                    reason: format!("must be finite, got {t}"),
                });
            }
        }
        if self.step_rule == StepRule::Polyak && self.polyak_target.is_none() {
            return Err(SolverError::InvalidSettings {
                what: "polyak_target",
                reason: "the Polyak step rule needs a target value f*".into(),
            });
        }
        if self.check_every == 0 {
            return Err(SolverError::InvalidSettings {
                what: "check_every",
                reason: "must be at least 1".into(),
            });
        }
        Ok(())
    }

    /// The iteration budget of one solve.
    pub fn max_iter(&self) -> usize {
        self.common.max_iter_or(DEFAULT_MAX_ITER)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_and_bad_values_are_refused() {
        assert!(SubgradientSettings::default().validate().is_ok());
        assert_eq!(SubgradientSettings::default().max_iter(), DEFAULT_MAX_ITER);
        let bad = [
            SubgradientSettings {
                rho: Some(-1.0),
                ..Default::default()
            },
            SubgradientSettings {
                step_constant: Some(f64::NAN),
                ..Default::default()
            },
            SubgradientSettings {
                lipschitz: Some(0.0),
                ..Default::default()
            },
            SubgradientSettings {
                step_rule: StepRule::Polyak,
                ..Default::default()
            },
            SubgradientSettings {
                polyak_target: Some(f64::INFINITY),
                ..Default::default()
            },
            SubgradientSettings {
                check_every: 0,
                ..Default::default()
            },
        ];
        for s in bad {
            assert!(
                matches!(s.validate(), Err(SolverError::InvalidSettings { .. })),
                "{s:?}"
            );
        }
        let ok = SubgradientSettings {
            step_rule: StepRule::Polyak,
            polyak_target: Some(-1.0),
            ..Default::default()
        };
        assert!(ok.validate().is_ok());
    }
}
