//! The step rules of the subgradient iterations (the accelerated rule has
//! its own loop, see [`super::accelerated`]).

use super::settings::StepRule;

/// A resolved step rule with its constants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Steps {
    /// Constant, DiminishingSqrt or Polyak.
    pub(crate) rule: StepRule,
    /// The constant c of the rule.
    pub(crate) c: f64,
    /// The constant of the √ rule used by Polyak's fallback.
    pub(crate) sqrt_c: f64,
    /// Polyak's target f⋆.
    pub(crate) target: f64,
}

impl Steps {
    /// γ_t at iteration t (from 0) with objective value `f` and squared
    /// subgradient norm `g2`. Always finite and ≥ 0.
    pub(crate) fn gamma(&self, t: usize, f: f64, g2: f64) -> f64 {
        let sqrt_rule = |c: f64| c / ((t + 1) as f64).sqrt();
        let gamma = match self.rule {
            StepRule::Constant => self.c,
            StepRule::Polyak if f > self.target && g2 > 0.0 => self.c * (f - self.target) / g2,
            StepRule::Polyak => sqrt_rule(self.sqrt_c),
            _ => sqrt_rule(self.c),
        };
        if gamma.is_finite() && gamma >= 0.0 {
            gamma
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_rules() {
        let mk = |rule| Steps {
            rule,
            c: 2.0,
            sqrt_c: 0.5,
            target: 1.0,
        };
        assert_eq!(mk(StepRule::Constant).gamma(7, 3.0, 4.0), 2.0);
        assert_eq!(mk(StepRule::DiminishingSqrt).gamma(3, 3.0, 4.0), 1.0);
        // Polyak: 2 · (3 − 1) / 4 = 1.
        assert_eq!(mk(StepRule::Polyak).gamma(3, 3.0, 4.0), 1.0);
        // Below the target: the √ rule with sqrt_c.
        assert_eq!(mk(StepRule::Polyak).gamma(3, 0.5, 4.0), 0.25);
        assert_eq!(mk(StepRule::Polyak).gamma(0, 3.0, 0.0), 0.5);
        let bad = Steps {
            c: f64::NAN,
            ..mk(StepRule::Constant)
        };
        assert_eq!(bad.gamma(0, 0.0, 1.0), 0.0);
    }
}
