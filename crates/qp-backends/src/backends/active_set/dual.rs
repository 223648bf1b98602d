//! The dual active-set iteration on the least-distance problem
//! `min ½‖w‖²  s.t.  d̂l ≤ M̂ w ≤ d̂u` (Goldfarb & Idnani 1983; in the form
//! of Arnström, Bemporad & Axehill 2022).
//!
//! The iterate is a dual point λ ≥ 0 supported on the working set W, with
//! `w = −Σ λₖ nₖ` (nₖ the signed unit rows). Each iteration:
//!
//! 1. λ* = −G⁻¹ d̃_W, the multipliers of the equality-constrained problem on
//!    W (d̃ₖ the bound of member k's side, signed);
//! 2. if λ* ≥ 0 on the inequality members: λ = λ*; the most violated row j
//!    outside W (largest scaled violation) joins W; none violated beyond
//!    `primal_tol`: optimal;
//! 3. otherwise λ moves toward λ* until the first inequality member's
//!    multiplier reaches zero (ratio test), and that member leaves W.
//!
//! When the joining row j is linearly dependent on W (`σ m̂ⱼ = Σ cₖ nₖ`), its
//! Gram matrix would be singular. The dual objective then increases along
//! the null direction p = (−c, 1) of N_{W∪j}ᵀ: λ moves along p until an
//! inequality member's multiplier reaches zero; that member leaves and j
//! joins. When no member blocks (no inequality member has cₖ > 0), the
//! dual is unbounded and p is a Farkas certificate of primal infeasibility:
//! `N_{W∪j}ᵀ p = 0`, `p ≥ 0` on inequalities, `d̃ᵀp < 0`.
//!
//! On an infeasible problem the joining rows need not become dependent on
//! W: the dual objective then grows without bound and the iterate runs off
//! along nearly dependent rows. Whenever ‖w‖∞ passes `1e4·(1 + max|d̂|)`
//! (and again at each doubling), and at the iteration limit, the dual
//! iterate λ itself is tested as the certificate: with g the dual
//! objective, ‖N_Wᵀλ‖ / (−d̃ᵀλ) ≤ √(2/g), so it becomes one as g grows.
//!
//! Every multiplier of an equality row is free: equalities never block and
//! never leave.

use std::time::Instant;

use super::kernels::norm_inf;
use super::ldp::{Ldp, RowRef};
use super::working_set::WorkingSet;
use crate::rows::is_finite_bound;

/// The rounding level of w relative to the multipliers' mass Σ|λ| (≈ 5 ε).
const W_ROUNDING: f64 = 1e-15;

/// The largest step along a null direction, relative to the multipliers.
const MAX_NULL_STEP: f64 = 1e8;

/// ‖w‖∞ beyond this multiple of `1 + max |d̂|` makes the iteration test its
/// dual iterate as an infeasibility certificate (then again at every
/// doubling of ‖w‖∞).
const GROWTH_CHECK: f64 = 1e4;

/// How the iteration on one least-distance problem ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum LdpEnd {
    /// No row outside W is violated beyond the tolerance.
    Optimal,
    /// The dual is unbounded: the certificate is in [`Engine::cert`].
    Infeasible,
    /// The iteration budget ran out.
    IterationLimit,
    /// The deadline passed.
    TimeLimit,
}

/// Tolerances of the iteration (the primal one is per row: [`Engine::ptol`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Tolerances {
    pub dual: f64,
    pub singular: f64,
}

/// The least-distance data, the working set and every buffer of the iteration.
#[derive(Debug, Clone)]
pub(crate) struct Engine {
    pub ldp: Ldp,
    pub ws: WorkingSet,
    /// Scaled bounds d̂l, d̂u of every row (±∞ for an infinite side).
    pub dl: Vec<f64>,
    pub du: Vec<f64>,
    /// Whether each row is an equality (l = u).
    pub is_eq: Vec<bool>,
    /// The violation (in the scaled space) beyond which each row counts as
    /// violated: `primal_tol·max(1, |l|, |u|)/s`, a relative tolerance in
    /// the original units.
    pub ptol: Vec<f64>,
    /// The current w = −Σ λₖ nₖ.
    pub w: Vec<f64>,
    /// m̂ᵢ · w for every row.
    mw: Vec<f64>,
    /// The rounding level of w (see [`Engine::primal_from_dual`]).
    w_noise: f64,
    rw: Vec<f64>,
    /// λ* of the working set.
    pub lam_star: Vec<f64>,
    g: Vec<f64>,
    y: Vec<f64>,
    c: Vec<f64>,
    /// The infeasibility certificate: (constraint row, side-signed weight on
    /// the normalized row) pairs over W ∪ {j}, `cert_len` of them.
    pub cert: Vec<(usize, f64)>,
    pub cert_len: usize,
    /// Rows found linearly dependent on W with a rounding-level violation,
    /// left out of the search until a member leaves.
    skip: Vec<bool>,
    skipped: Vec<usize>,
    n_skipped: usize,
    /// ‖w‖∞ at which the dual iterate is next tested as a certificate.
    w_check: f64,
}

/// What adding a violated row did.
enum Add {
    Joined,
    Infeasible,
    Degenerate,
}

impl Engine {
    /// The engine over `ldp`, with an empty working set.
    pub fn new(ldp: Ldp) -> Self {
        let (n, m) = (ldp.n, ldp.m);
        Self {
            ws: WorkingSet::new(n, m),
            dl: vec![0.0; m],
            du: vec![0.0; m],
            is_eq: vec![false; m],
            ptol: vec![0.0; m],
            w: vec![0.0; n],
            mw: vec![0.0; m],
            w_noise: 0.0,
            rw: vec![0.0; n],
            lam_star: vec![0.0; n],
            g: vec![0.0; n],
            y: vec![0.0; n],
            c: vec![0.0; n],
            cert: vec![(0, 0.0); n + 1],
            cert_len: 0,
            skip: vec![false; m],
            skipped: vec![0; m],
            n_skipped: 0,
            w_check: f64::INFINITY,
            ldp,
        }
    }

    /// Whether row i constrains anything.
    #[inline]
    pub fn is_active_row(&self, i: usize) -> bool {
        matches!(
            self.ldp.rows[i],
            RowRef::Simple { .. } | RowRef::General { .. }
        )
    }

    /// The signed bound d̃ of row i on side σ.
    #[inline]
    fn signed_bound(&self, i: usize, sigma: f64) -> f64 {
        if sigma > 0.0 {
            self.du[i]
        } else {
            -self.dl[i]
        }
    }

    /// Tries to add row i with side σ and multiplier `lam` to W (no
    /// dependence handling); `true` when it joined.
    pub fn try_add(&mut self, i: usize, sigma: f64, lam: f64, tol: f64) -> bool {
        let len = self.ws.len();
        for k in 0..len {
            self.g[k] = self.ws.sigma[k] * sigma * self.ldp.row_dot(self.ws.row[k], i);
        }
        let gii = self.ldp.row_dot(i, i);
        let eq = self.is_eq[i];
        self.ws
            .try_append(i, sigma, eq, lam, &self.g, gii, tol, &mut self.y)
    }

    /// λ* = −G⁻¹ d̃_W into `lam_star`.
    fn eqp_multipliers(&mut self) {
        let len = self.ws.len();
        for k in 0..len {
            self.lam_star[k] = -self.signed_bound(self.ws.row[k], self.ws.sigma[k]);
        }
        self.ws.solve(&mut self.lam_star[..len]);
    }

    /// w = −Σ λₖ nₖ from the current λ, and the rounding level of its
    /// entries (`Σ|λₖ|` times a small multiple of ε: the unit rows cancel
    /// in w, so its absolute error grows with the multipliers, not with
    /// ‖w‖), below which a row dependent on W is not stepped on.
    pub fn primal_from_dual(&mut self) {
        self.w.iter_mut().for_each(|v| *v = 0.0);
        let mut mass = 0.0;
        for k in 0..self.ws.len() {
            let coef = -self.ws.lam[k] * self.ws.sigma[k];
            if coef != 0.0 {
                self.ldp.row_axpy(self.ws.row[k], coef, &mut self.w);
                mass += coef.abs();
            }
        }
        self.w_noise = W_ROUNDING * mass;
    }

    /// The most violated row outside W and its side, when one exceeds the tolerance.
    fn most_violated(&mut self) -> Option<(usize, f64, f64)> {
        self.ldp.all_row_values(&self.w, &mut self.rw, &mut self.mw);
        let mut best: Option<(usize, f64, f64)> = None;
        let mut worst = 0.0;
        for i in 0..self.ldp.m {
            if !self.is_active_row(i) || self.ws.contains(i) || self.skip[i] {
                continue;
            }
            let v = self.mw[i];
            let up = v - self.du[i];
            let lo = self.dl[i] - v;
            let tol = self.ptol[i];
            if up > worst && up > tol {
                worst = up;
                best = Some((i, 1.0, up));
            }
            if lo > worst && lo > tol {
                worst = lo;
                best = Some((i, -1.0, lo));
            }
        }
        best
    }

    /// Adds the violated row j (side σ) at the current full-step point,
    /// moving along the null direction while it is linearly dependent on
    /// W (see the module docs).
    fn add_violated(
        &mut self,
        j: usize,
        sigma: f64,
        violation: f64,
        tol: &Tolerances,
        bounds: (&[f64], &[f64]),
        iters: &mut usize,
    ) -> Add {
        let mut lam_j = 0.0;
        loop {
            if self.try_add(j, sigma, lam_j, tol.singular) {
                return Add::Joined;
            }
            if lam_j == 0.0 && violation <= self.w_noise {
                // A combination of the members violated at the rounding
                // level of w: it holds as well as they do (stepping along
                // the null direction on noise can cycle).
                return Add::Degenerate;
            }
            let len = self.ws.len();
            self.ws.dependent_coefficients(&self.y, &mut self.c);
            let cmax = norm_inf(&self.c[..len]).max(1.0);
            // Coefficients at rounding level (of either sign) are zeros of
            // the exact combination.
            let zero = 1e-14 * cmax;
            let mut t = f64::INFINITY;
            let mut block = usize::MAX;
            for k in 0..len {
                if !self.ws.is_eq[k] && self.c[k] > zero {
                    let tk = self.ws.lam[k] / self.c[k];
                    if tk < t {
                        t = tk;
                        block = k;
                    }
                }
            }
            // A step far beyond the scale of the multipliers comes from a
            // coefficient at the noise level of an ill-conditioned Gram
            // matrix, not from the geometry: no member really blocks.
            let lam_scale = norm_inf(&self.ws.lam[..len]).max(lam_j).max(1.0);
            if block != usize::MAX && t > MAX_NULL_STEP * lam_scale {
                block = usize::MAX;
            }
            if block == usize::MAX {
                for k in 0..len {
                    let ck = if self.c[k].abs() <= zero {
                        0.0
                    } else {
                        self.c[k]
                    };
                    self.cert[k] = (self.ws.row[k], -ck * self.ws.sigma[k]);
                }
                self.cert[len] = (j, sigma);
                self.cert_len = len + 1;
                return if self.certificate_holds(bounds) {
                    Add::Infeasible
                } else {
                    // j is a combination of active rows whose violation is
                    // at rounding level: it holds as well as they do.
                    Add::Degenerate
                };
            }
            for k in 0..len {
                self.ws.lam[k] -= t * self.c[k];
                if !self.ws.is_eq[k] && self.ws.lam[k] < 0.0 {
                    self.ws.lam[k] = 0.0;
                }
            }
            self.ws.lam[block] = 0.0;
            lam_j += t;
            self.remove(block);
            *iters += 1;
        }
    }

    /// Whether the weights in `cert` (signed, on normalized rows) give a
    /// Farkas certificate in the original data: `y = p/s` pushes only on
    /// finite sides, `σ = Σ uᵢyᵢ⁺ + lᵢyᵢ⁻ < 0` beyond rounding, and
    /// `‖Aᵀy‖∞ ≤ 1e-8·(−σ)`.
    fn certificate_holds(&mut self, (l, u): (&[f64], &[f64])) -> bool {
        let mut support = 0.0;
        let mut magnitude = 0.0;
        self.rw.iter_mut().for_each(|v| *v = 0.0);
        for &(i, p) in &self.cert[..self.cert_len] {
            let yi = p / self.ldp.scale[i];
            let b = if yi > 0.0 {
                u[i]
            } else if yi < 0.0 {
                l[i]
            } else {
                continue;
            };
            if !is_finite_bound(b) {
                return false;
            }
            support += b * yi;
            magnitude += (b * yi).abs();
            self.ldp.a_row_axpy(i, yi, &mut self.rw);
        }
        support < -1e-9 * magnitude.max(f64::MIN_POSITIVE)
            && norm_inf(&self.rw) <= 1e-8 * (-support)
    }

    /// Whether the current dual iterate, normalized, is a Farkas certificate
    /// (checked as in [`Engine::certificate_holds`]). On an infeasible
    /// problem the dual objective grows without bound, and with it the
    /// quality of λ/‖λ‖ as a certificate: with g the dual objective,
    /// ‖N_Wᵀλ‖ / (−d̃ᵀλ) ≤ √(2/g). This catches infeasibility that no
    /// linearly dependent joining row reveals (the iterate then runs off
    /// along nearly dependent rows instead).
    pub(crate) fn dual_certificate(&mut self, bounds: (&[f64], &[f64])) -> bool {
        let len = self.ws.len();
        if len == 0 {
            return false;
        }
        for k in 0..len {
            self.cert[k] = (self.ws.row[k], self.ws.lam[k] * self.ws.sigma[k]);
        }
        self.cert_len = len;
        self.certificate_holds(bounds)
    }

    /// Removes the member at position k; rows skipped as degenerate become
    /// candidates again (their dependence on W may be gone).
    fn remove(&mut self, k: usize) {
        self.ws.remove(k);
        self.clear_skipped();
    }

    fn clear_skipped(&mut self) {
        for &i in &self.skipped[..self.n_skipped] {
            self.skip[i] = false;
        }
        self.n_skipped = 0;
    }

    /// Runs the iteration from the current working set and dual iterate
    /// until optimality, infeasibility, `max_iter` working-set changes in
    /// total (`iters` counts them) or the deadline.
    pub fn iterate(
        &mut self,
        tol: &Tolerances,
        bounds: (&[f64], &[f64]),
        max_iter: usize,
        iters: &mut usize,
        deadline: Option<Instant>,
    ) -> LdpEnd {
        self.clear_skipped();
        let mut dmax = 0.0f64;
        for i in 0..self.ldp.m {
            for d in [self.dl[i], self.du[i]] {
                if d.is_finite() {
                    dmax = dmax.max(d.abs());
                }
            }
        }
        self.w_check = GROWTH_CHECK * (1.0 + dmax);
        loop {
            if *iters >= max_iter {
                self.primal_from_dual();
                if self.dual_certificate(bounds) {
                    return LdpEnd::Infeasible;
                }
                return LdpEnd::IterationLimit;
            }
            if let Some(t) = deadline {
                if Instant::now() >= t {
                    return LdpEnd::TimeLimit;
                }
            }
            self.eqp_multipliers();
            let len = self.ws.len();
            let scale = norm_inf(&self.lam_star[..len]).max(1.0);
            let thr = -tol.dual * scale;
            let negative = (0..len).any(|k| !self.ws.is_eq[k] && self.lam_star[k] < thr);
            if !negative {
                for k in 0..len {
                    let v = self.lam_star[k];
                    self.ws.lam[k] = if self.ws.is_eq[k] { v } else { v.max(0.0) };
                }
                self.primal_from_dual();
                let wn = norm_inf(&self.w);
                if wn > self.w_check {
                    self.w_check = 2.0 * wn;
                    if self.dual_certificate(bounds) {
                        return LdpEnd::Infeasible;
                    }
                }
                match self.most_violated() {
                    None => return LdpEnd::Optimal,
                    Some((j, sigma, violation)) => {
                        *iters += 1;
                        match self.add_violated(j, sigma, violation, tol, bounds, iters) {
                            Add::Joined => {}
                            Add::Infeasible => return LdpEnd::Infeasible,
                            Add::Degenerate => {
                                self.skip[j] = true;
                                self.skipped[self.n_skipped] = j;
                                self.n_skipped += 1;
                            }
                        }
                    }
                }
            } else {
                let mut alpha = 1.0;
                let mut block = usize::MAX;
                for k in 0..len {
                    if !self.ws.is_eq[k] && self.lam_star[k] < thr {
                        let lk = self.ws.lam[k];
                        let a = lk / (lk - self.lam_star[k]);
                        if a < alpha {
                            alpha = a;
                            block = k;
                        }
                    }
                }
                for k in 0..len {
                    let v = self.ws.lam[k] + alpha * (self.lam_star[k] - self.ws.lam[k]);
                    self.ws.lam[k] = if self.ws.is_eq[k] { v } else { v.max(0.0) };
                }
                if block != usize::MAX {
                    self.ws.lam[block] = 0.0;
                    self.remove(block);
                }
                *iters += 1;
            }
        }
    }
}
