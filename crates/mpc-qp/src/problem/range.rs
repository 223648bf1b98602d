//! The numerical range of a problem: would its N-step predictions overflow
//! or keep no correct digit, would the QP's data overflow? Checked by both
//! builders after [`MpcProblem::validate`], so that such a problem is
//! refused with the document key that causes it (`model.A`,
//! `model.sample_time`, `horizon`, `cost.Q`, `x0`, `reference`) instead of
//! a QP with infinite entries or a solve whose trajectories overflow.
//!
//! # What is propagated
//! Each formulation is checked on what it actually forms. The sparse form
//! applies A once per dynamics row and never forms a power of it: only one
//! step is checked, so an unstable plant over a long horizon (x⁺ = 100x + u,
//! N = 200) is a well-posed sparse QP. The condensed form forms Â^k up to
//! k = N, with Â = A + BH when it pre-stabilizes an unstable plant
//! ([`CondensedQp`](crate::formulation::condensed::CondensedQp)): its growth is that of Â, large
//! only when an unstable mode cannot be stabilized (then `horizon` is named).
//!
//! # The rules
//! * **Growth.** g = max over k ≤ N of ‖A^k v‖/‖v‖ for v = x₀, the columns
//!   of B and one fixed generic vector (power iterations, renormalized at
//!   every step so that nothing overflows; `N·n²·(m + 2)` flops). When
//!   g ≥ 1/ε = 2⁵² ≈ 4.5·10¹⁵, a relative rounding error in u (or x₀) is
//!   amplified past the value itself: x_N keeps no correct digit, and the
//!   condensed Hessian, of size g², loses R entirely. The error names
//!   `horizon` (the growth builds up over the steps), or `model.A` /
//!   `model.sample_time` when a single step already grows that much.
//! * **Overflow.** With W the largest weight (Q, R, P, through C and D for
//!   output tracking), X the largest free response ‖A^k x₀‖, ρ the largest
//!   reference, input reference or finite bound, and G_B = max ‖A^k B‖: the
//!   QP's entries are at most about W·G_B²·N (P), W·(X + ρ)·G_B·N (q),
//!   W·(X + ρ)²·N (c) and X + ρ (bounds). Each must stay below 10³⁰⁰
//!   (room for the solvers' own products); the error names the factor that
//!   contributes most.

use super::MpcProblem;
use crate::error::MpcError;
use crate::formulation::Formulation;

/// The growth beyond which a prediction keeps no correct digit: 1/ε = 2⁵².
pub const MAX_PREDICTION_GROWTH: f64 = 4_503_599_627_370_496.0;

/// The largest magnitude (log₁₀) the QP's data may reach: 10³⁰⁰.
pub const MAX_DATA_LOG10: f64 = 300.0;

/// The growth of `v` under A over k = 1..=N: the largest ‖A^k v‖/‖v‖ (log₁₀)
/// and the step where it first passes `stop` (log₁₀), if it does.
fn growth(a: &nalgebra::DMatrix<f64>, v0: &[f64], horizon: usize, stop: f64) -> (f64, usize) {
    let n = v0.len();
    let norm = |v: &[f64]| v.iter().fold(0.0_f64, |acc, x| acc.max(x.abs()));
    let n0 = norm(v0);
    if n0 == 0.0 || !n0.is_finite() {
        return (f64::NEG_INFINITY, 0);
    }
    let mut v: Vec<f64> = v0.iter().map(|x| x / n0).collect();
    let mut w = vec![0.0; n];
    let (mut log, mut best, mut at) = (0.0_f64, f64::NEG_INFINITY, 0);
    for k in 1..=horizon {
        for i in 0..n {
            let mut s = 0.0;
            for j in 0..n {
                s += a[(i, j)] * v[j];
            }
            w[i] = s;
        }
        let nk = norm(&w);
        if nk == 0.0 {
            break; // nilpotent on v: no further growth
        }
        if !nk.is_finite() {
            return (f64::INFINITY, k);
        }
        log += nk.log10();
        if log > best {
            best = log;
            at = k;
        }
        if best >= stop {
            break;
        }
        for i in 0..n {
            v[i] = w[i] / nk;
        }
    }
    (best, at)
}

fn log10_abs_max<'a>(values: impl Iterator<Item = &'a f64>) -> f64 {
    values
        .filter(|v| v.is_finite())
        .fold(0.0_f64, |acc, v| acc.max(v.abs()))
        .log10()
}

impl MpcProblem {
    /// Checks the numerical range of the QP `formulation` builds for this
    /// problem (see [`crate::problem::range`]): the growth of what that
    /// formulation propagates, and the magnitude of the QP's data. The
    /// builders run the same check on their own matrices; this entry point
    /// lets a caller ask before building. O(N·n²·(m + 2)), plus a Riccati
    /// solve for the condensed form of a plant unstable over the horizon.
    ///
    /// ```
    /// use mpc_qp::{Formulation, MpcProblem};
    /// // x⁺ = 10x + u over 20 steps: A^20 = 1e20, yet neither QP forms it.
    /// let text = r#"{"format": "mpc-problem/1", "model": {"A": [[10]], "B": [[1]]},
    ///   "horizon": 20, "cost": {"Q": [[1]], "R": [[1]]}, "x0": [1]}"#;
    /// let problem = MpcProblem::from_json_str(text)?;
    /// for formulation in Formulation::ALL {
    ///     problem.check_numerical_range(formulation)?;
    /// }
    /// # Ok::<(), mpc_qp::MpcError>(())
    /// ```
    pub fn check_numerical_range(&self, formulation: Formulation) -> Result<(), MpcError> {
        match formulation {
            Formulation::Sparse => self.check_range_of(&self.model.a, 1),
            Formulation::Condensed => {
                self.check_range_of(&self.model.a, 1)?;
                let a_hat = crate::formulation::condensed::propagated_matrix(self);
                self.check_range_of(&a_hat, self.horizon)
            }
        }
    }

    /// The range check with `a` the matrix a formulation propagates and
    /// `steps` how many times it applies it: the sparse form applies A once
    /// per dynamics row, the condensed form forms Â^k up to k = N, with
    /// Â = A + BH when it pre-stabilizes.
    pub(crate) fn check_range_of(
        &self,
        a: &nalgebra::DMatrix<f64>,
        steps: usize,
    ) -> Result<(), MpcError> {
        let (n, nh, horizon) = (self.n(), steps, self.horizon);
        let stop = MAX_PREDICTION_GROWTH.log10();
        // growth of x0, of the columns of B and of a generic vector
        let generic: Vec<f64> = (0..n)
            .map(|i| {
                (1.0 + (i as f64 * 0.618_033_988_75).fract()) * if i % 2 == 0 { 1.0 } else { -1.0 }
            })
            .collect();
        let mut worst = growth(a, &generic, nh, stop);
        let x0 = self.x0.as_slice();
        let (g_x0, at_x0) = growth(a, x0, nh, stop);
        if g_x0 > worst.0 {
            worst = (g_x0, at_x0);
        }
        let mut g_b = 0.0_f64; // log10 max ‖A^k B‖ (k = 0..N−1), with ‖B‖
        let b_norm = log10_abs_max(self.model.b.iter());
        for j in 0..self.m() {
            let col: Vec<f64> = self.model.b.column(j).iter().copied().collect();
            let (g, at) = growth(a, &col, nh.saturating_sub(1), stop);
            if g > worst.0 {
                worst = (g, at);
            }
            g_b = g_b.max(g.max(0.0));
        }
        if worst.0 >= stop {
            let (g, k) = worst;
            let size = if g.is_finite() {
                format!("10^{g:.1}")
            } else {
                "beyond the range of f64".into()
            };
            let what = if steps <= 1 {
                "one step of the dynamics x_1 = A x_0 + B u_0"
            } else {
                "the condensed predictions x_k = Â^k x_0 + Σ Â^(k−1−j) B v_j (Â = A, or A + BH \
                 when the form pre-stabilizes)"
            };
            let why = format!(
                "{what} grow by {size} by step k = {k} \
                 (beyond 1/ε = {MAX_PREDICTION_GROWTH:.1e}: x_k keeps no correct digit and the \
                 QP none of its meaning)"
            );
            return Err(if k <= 1 {
                let key = if self.model.sample_time.is_some() {
                    "model.sample_time"
                } else {
                    "model.A"
                };
                MpcError::Invalid {
                    key: key.into(),
                    reason: format!(
                        "{why}: one step of model.A already grows a state that much; \
                         shorten model.sample_time or check model.A"
                    ),
                }
            } else {
                MpcError::Invalid {
                    key: "horizon".into(),
                    reason: format!(
                        "{why}, within the horizon N = {horizon}; shorten the horizon (or \
                         model.sample_time), or check model.A for an unstable mode"
                    ),
                }
            });
        }

        // magnitudes (log10)
        let c_scale = self
            .model
            .c
            .iter()
            .chain(self.model.d.iter())
            .flat_map(|m| m.iter())
            .fold(1.0_f64, |acc, v| acc.max(v.abs()))
            .log10();
        let out = match self.track {
            super::Tracking::State => 0.0,
            super::Tracking::Output => 2.0 * c_scale + 2.0 * (self.p().max(1) as f64).log10(),
        };
        let weights = [
            ("cost.Q", log10_abs_max(self.q.iter()) + out),
            ("cost.R", log10_abs_max(self.r.iter())),
            ("cost.P", log10_abs_max(self.terminal_weight().iter()) + out),
        ];
        let (w_key, w) = weights
            .into_iter()
            .fold(("cost.Q", f64::NEG_INFINITY), |acc, x| {
                if x.1 > acc.1 {
                    x
                } else {
                    acc
                }
            });
        let w = w.max(0.0);
        let x0_log = log10_abs_max(x0.iter()).max(0.0);
        let x_free = x0_log + g_x0.max(0.0);
        let c = &self.constraints;
        let refs = [
            (
                "reference",
                log10_abs_max(self.reference.iter().flat_map(|r| r.iter())),
            ),
            (
                "u_reference",
                log10_abs_max(self.u_reference.iter().flat_map(|r| r.iter())),
            ),
            (
                "constraints",
                log10_abs_max(
                    [
                        &c.u_min, &c.u_max, &c.du_min, &c.du_max, &c.x_min, &c.x_max, &c.y_min,
                        &c.y_max,
                    ]
                    .into_iter()
                    .flatten()
                    .flat_map(|v| v.iter()),
                ) + c_scale,
            ),
            ("u_prev", log10_abs_max(self.u_prev.iter())),
        ];
        let (rho_key, rho) = refs
            .into_iter()
            .fold(("reference", f64::NEG_INFINITY), |acc, x| {
                if x.1 > acc.1 {
                    x
                } else {
                    acc
                }
            });
        let rho = rho.max(0.0);
        let n_log = (horizon as f64 * self.m() as f64).max(1.0).log10();
        let gb = g_b + b_norm.max(0.0);
        let data = x_free.max(rho) + c_scale;
        let terms = [
            ("the Hessian P", w + 2.0 * gb + n_log),
            ("the linear term q", w + data + gb + n_log),
            (
                "the constant term c (the cost at u = 0)",
                w + 2.0 * data + n_log,
            ),
            ("the bounds l, u", data),
        ];
        for (what, size) in terms {
            if size.is_finite() && size < MAX_DATA_LOG10 {
                continue;
            }
            // blame the largest factor
            let factors = [
                (w_key, w),
                ("horizon", 2.0 * g_b.max(g_x0).max(0.0) + n_log),
                ("x0", x0_log),
                (rho_key, rho),
            ];
            let (key, _) = factors
                .into_iter()
                .fold(("horizon", f64::NEG_INFINITY), |acc, x| {
                    if x.1 > acc.1 {
                        x
                    } else {
                        acc
                    }
                });
            return Err(MpcError::Invalid {
                key: key.into(),
                reason: format!(
                    "{what} of the QP would reach 10^{size:.0}, beyond the range the engine \
                     computes in (10^{MAX_DATA_LOG10:.0}): weights up to 10^{w:.0}, x0 up to \
                     10^{x0_log:.0}, predictions growing by 10^{:.0} over N = {horizon}, references \
                     and bounds up to 10^{rho:.0}",
                    g_b.max(g_x0).max(0.0)
                ),
            });
        }
        Ok(())
    }

    /// The terminal weight as given (n×n or p×p).
    fn terminal_weight(&self) -> &nalgebra::DMatrix<f64> {
        match &self.terminal {
            super::Terminal::State { p }
            | super::Terminal::Output { p }
            | super::Terminal::OutputDare { p } => p,
        }
    }
}
