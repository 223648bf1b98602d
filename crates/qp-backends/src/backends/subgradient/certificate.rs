//! The certificates reported in [`crate::SolveSummary::gap_bound`].
//!
//! * **(54)**, with the erratum (γ_t² on the last term): for the projected
//!   subgradient iteration z_{t+1} = Π_V(z_t − γ_t g_t), g_t ∈ ∂f(z_t), any
//!   γ_t > 0 and any w ∈ V,
//!   `Σγ_t (f(z_t) − f(w)) ≤ ½‖z_1 − w‖² + ½Σγ_t²‖g_t‖²`, so with D the
//!   diameter of V (D²/2 ≥ ½‖z_1 − w‖²)
//!   `min_t f(z_t) − f⋆ ≤ (D²/2 + ½Σγ_t²‖g_t‖²) / Σγ_t`.
//!   Here f = f_ρ is the penalized objective and f⋆ its minimum over V; by
//!   Jensen the same bound holds for the ergodic average Σγ_t z_t/Σγ_t.
//! * **Accelerated**: FISTA started at x_0 ∈ V with step 1/L satisfies
//!   f(x_k) − f⋆ ≤ 2L‖x_0 − x⋆‖²/(k+1)² ≤ 2L·D²/(k+1)²; with restarts the
//!   bound of each segment (k counted from its start) holds for its own
//!   iterates, and the smallest is kept.
//! * **Duality**: for multipliers y of the penalized rows with the right
//!   signs (y_i ≥ 0 on a finite upper side only, ≤ 0 on a finite lower side
//!   only, free on an equality), weak duality and convexity give, for any
//!   z̄ ∈ V, `p⋆ ≥ min_{w∈V} L(w, y) ≥ L(z̄, y) + min_{w∈V} ∇L(z̄, y)ᵀ(w − z̄)`,
//!   a lower bound on the QP optimum p⋆ computed in O(n) on a box (for a
//!   problem with no penalized row it is the Frank–Wolfe gap). With
//!   f_ρ(z_best) ≥ f⋆ this bounds f_ρ(z_best) − p⋆; it goes to 0 with the
//!   iterates, unlike (54).
//!
//! Since f⋆ ≤ p⋆ always (the penalty vanishes on feasible points), each of
//! them bounds `f_ρ(z) − p⋆`, and the backends report the smallest one that
//! is available. All need V bounded (`None` otherwise).

/// The parts of the certificate of the last solve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Certificate {
    /// The bound (54) (projected subgradient rules only; `None` for the
    /// accelerated and primal–dual methods or an unbounded V).
    pub bound_54: Option<f64>,
    /// The accelerated bound min over segments of 2L·D²/(k+1)² (accelerated rule only).
    pub bound_accelerated: Option<f64>,
    /// f_ρ(z_returned) minus the best duality lower bound found.
    pub bound_duality: Option<f64>,
    /// The best lower bound on p⋆ found (−∞ when none).
    pub lower_bound: f64,
    /// The penalty weight ρ used.
    pub rho: f64,
}

impl Certificate {
    /// The smallest available bound.
    pub fn best(&self) -> Option<f64> {
        [self.bound_54, self.bound_accelerated, self.bound_duality]
            .into_iter()
            .flatten()
            .filter(|b| !b.is_nan())
            .map(|b| b.max(0.0))
            .reduce(f64::min)
    }
}

/// The running sums of (54).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Sums54 {
    sum_gamma: f64,
    sum_gamma2_g2: f64,
}

impl Sums54 {
    /// Adds iteration t: step γ_t and ‖g_t‖².
    pub(crate) fn add(&mut self, gamma: f64, g2: f64) {
        self.sum_gamma += gamma;
        self.sum_gamma2_g2 += gamma * gamma * g2;
    }

    /// Σγ_t.
    pub(crate) fn sum_gamma(&self) -> f64 {
        self.sum_gamma
    }

    /// `(D²/2 + ½Σγ_t²‖g_t‖²)/Σγ_t`, `None` without a diameter or a step.
    pub(crate) fn bound(&self, diameter: Option<f64>) -> Option<f64> {
        let d = diameter?;
        (self.sum_gamma > 0.0).then(|| (0.5 * d * d + 0.5 * self.sum_gamma2_g2) / self.sum_gamma)
    }
}

/// The accelerated bound 2L·D²/(k+1)² after k steps of a segment.
pub(crate) fn accelerated_bound(lip: f64, diameter: Option<f64>, k: usize) -> Option<f64> {
    let d = diameter?;
    let k1 = (k + 1) as f64;
    Some(2.0 * lip * d * d / (k1 * k1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bound_54_formula() {
        let mut s = Sums54::default();
        assert_eq!(s.bound(Some(2.0)), None);
        s.add(0.5, 4.0);
        s.add(0.25, 16.0);
        // (4/2 + ½(0.25·4 + 0.0625·16)) / 0.75 = (2 + 1) / 0.75 = 4
        assert!((s.bound(Some(2.0)).unwrap() - 4.0).abs() < 1e-15);
        assert_eq!(s.bound(None), None);
        assert_eq!(accelerated_bound(3.0, Some(1.0), 1), Some(1.5));
    }

    #[test]
    fn best_takes_the_smallest_available() {
        let c = Certificate {
            bound_54: Some(3.0),
            bound_accelerated: None,
            bound_duality: Some(1.0),
            lower_bound: 0.0,
            rho: 1.0,
        };
        assert_eq!(c.best(), Some(1.0));
        assert_eq!(Certificate::default().best(), None);
    }
}
