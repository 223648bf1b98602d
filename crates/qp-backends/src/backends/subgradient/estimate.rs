//! Constants estimated from the data at setup: the Lipschitz constant L of
//! the smooth part, ‖A_pen‖₂², and the multiplier size that sets ρ.
//!
//! * L = λ_max(P): 100 steps of power iteration from a fixed start vector
//!   give a Rayleigh quotient λ̂ ≤ λ_max; L = min(1.02·λ̂, ‖P‖_∞) (the
//!   max absolute row sum is a rigorous upper bound). The accelerated rule
//!   also checks the descent inequality at every step and doubles L if it
//!   fails, so an underestimate cannot break it.
//! * ‖A_pen‖₂² = λ_max(A_penᵀA_pen), the same way (capped by ‖A_pen‖₁‖A_pen‖_∞).
//! * ρ: a short augmented-Lagrangian run (20 multiplier updates, each after
//!   100 accelerated projected-gradient steps with restart on the box, with
//!   penalty β = 100·L/‖A_pen‖₂²) gives multiplier estimates ŷ of the penalized rows;
//!   ρ = 2‖ŷ‖∞ + 0.01·s, s = max(‖q‖∞, 1)/max_i ‖a_i‖∞ a data scale that
//!   keeps ρ positive when no penalized row is active. This is an estimate,
//!   not a bound: exactness needs ρ > ‖y⋆‖∞, and the factor 2 is the margin.

use super::split::{clamp, RowSplit};
use crate::qp::Qp;

const POWER_ITERS: usize = 100;
const ALM_OUTER: usize = 20;
const ALM_INNER: usize = 100;
const ALM_BETA_FACTOR: f64 = 100.0;

/// Scratch for the estimates, allocated at setup.
#[derive(Debug, Clone)]
pub(crate) struct Estimator {
    v: Vec<f64>,
    w: Vec<f64>,
    wm: Vec<f64>,
    x: Vec<f64>,
    x_prev: Vec<f64>,
    xe: Vec<f64>,
    ax: Vec<f64>,
    ax_prev: Vec<f64>,
    px: Vec<f64>,
    px_prev: Vec<f64>,
    g: Vec<f64>,
    y: Vec<f64>,
    r: Vec<f64>,
}

impl Estimator {
    pub(crate) fn new(n: usize, m: usize) -> Self {
        Self {
            v: vec![0.0; n],
            w: vec![0.0; n],
            wm: vec![0.0; m],
            x: vec![0.0; n],
            x_prev: vec![0.0; n],
            xe: vec![0.0; n],
            ax: vec![0.0; m],
            ax_prev: vec![0.0; m],
            px: vec![0.0; n],
            px_prev: vec![0.0; n],
            g: vec![0.0; n],
            y: vec![0.0; m],
            r: vec![0.0; m],
        }
    }

    fn start_vector(&mut self) {
        let n = self.v.len();
        for j in 0..n {
            self.v[j] = 1.0 + 0.1 * ((j * 7919) % 13) as f64 / 13.0;
        }
        normalize(&mut self.v);
    }

    /// L = λ_max(P), estimated (see the module docs); 0 for P = 0.
    pub(crate) fn lipschitz(&mut self, qp: &Qp) -> f64 {
        let p = qp.p();
        // ‖P‖_∞ of the full symmetric matrix from its upper triangle.
        self.w.iter_mut().for_each(|x| *x = 0.0);
        for (i, j, v) in p.triplets() {
            self.w[i] += v.abs();
            if i != j {
                self.w[j] += v.abs();
            }
        }
        let bound = self.w.iter().fold(0.0f64, |a, &b| a.max(b));
        if bound == 0.0 {
            return 0.0;
        }
        self.start_vector();
        let mut lam = 0.0;
        for _ in 0..POWER_ITERS {
            self.w.iter_mut().for_each(|x| *x = 0.0);
            p.sym_upper_mul_add(&self.v, &mut self.w);
            lam = dot(&self.v, &self.w);
            self.v.copy_from_slice(&self.w);
            if normalize(&mut self.v) == 0.0 {
                break;
            }
        }
        (1.02 * lam).min(bound).max(0.0)
    }

    /// ‖A_pen‖₂², estimated the same way; 0 without penalized rows.
    pub(crate) fn a_pen_norm2(&mut self, qp: &Qp, split: &RowSplit) -> f64 {
        if split.n_penalized == 0 {
            return 0.0;
        }
        let a = qp.a();
        // ‖A_pen‖₁ ‖A_pen‖_∞ ≥ ‖A_pen‖₂².
        let mut norm1: f64 = 0.0;
        for j in 0..a.ncols {
            let mut c = 0.0;
            for k in a.colptr[j]..a.colptr[j + 1] {
                if split.penalized[a.rowval[k]] {
                    c += a.nzval[k].abs();
                }
            }
            norm1 = norm1.max(c);
        }
        self.wm.iter_mut().for_each(|x| *x = 0.0);
        for (i, _, v) in a.triplets() {
            if split.penalized[i] {
                self.wm[i] += v.abs();
            }
        }
        let norm_inf = self.wm.iter().fold(0.0f64, |a, &b| a.max(b));
        let bound = norm1 * norm_inf;
        if bound == 0.0 {
            return 0.0;
        }
        self.start_vector();
        let mut lam = 0.0;
        for _ in 0..POWER_ITERS {
            self.wm.iter_mut().for_each(|x| *x = 0.0);
            a.mul_add(&self.v, &mut self.wm);
            for i in 0..self.wm.len() {
                if !split.penalized[i] {
                    self.wm[i] = 0.0;
                }
            }
            lam = dot(&self.wm, &self.wm);
            self.w.iter_mut().for_each(|x| *x = 0.0);
            a.tr_mul_add(&self.wm, &mut self.w);
            self.v.copy_from_slice(&self.w);
            if normalize(&mut self.v) == 0.0 {
                break;
            }
        }
        (1.02 * lam).min(bound).max(0.0)
    }

    /// The multiplier estimate ŷ of the penalized rows by a short
    /// augmented-Lagrangian run; returns ‖ŷ‖∞ (allocation-free).
    pub(crate) fn multiplier_size(&mut self, qp: &Qp, split: &RowSplit, l_p: f64, a2: f64) -> f64 {
        if split.n_penalized == 0 || a2 == 0.0 || split.infeasible {
            return 0.0;
        }
        let (a, q, l, u) = (qp.a(), qp.q(), qp.l(), qp.u());
        let beta = ALM_BETA_FACTOR * l_p.max(1e-6) / a2;
        let lip = l_p + beta * a2;
        self.y.iter_mut().for_each(|x| *x = 0.0);
        self.x.iter_mut().for_each(|x| *x = 0.0);
        split.project(&mut self.x);
        for _ in 0..ALM_OUTER {
            // Accelerated projected gradient on
            // ½zᵀPz + qᵀz + (β/2)·Σ dist²(a_i z + y_i/β, [l_i, u_i]).
            self.x_prev.copy_from_slice(&self.x);
            mul_p(qp, &self.x, &mut self.px);
            self.px_prev.copy_from_slice(&self.px);
            mul_a(qp, &self.x, &mut self.ax);
            self.ax_prev.copy_from_slice(&self.ax);
            let mut t: f64 = 1.0;
            for _ in 0..ALM_INNER {
                let t_next = 0.5 * (1.0 + (1.0 + 4.0 * t * t).sqrt());
                let mom = (t - 1.0) / t_next;
                t = t_next;
                for i in 0..self.r.len() {
                    self.r[i] = 0.0;
                    if split.penalized[i] {
                        let w =
                            self.ax[i] + mom * (self.ax[i] - self.ax_prev[i]) + self.y[i] / beta;
                        self.r[i] = beta * (w - clamp(w, l[i], u[i]));
                    }
                }
                for j in 0..self.g.len() {
                    self.xe[j] = self.x[j] + mom * (self.x[j] - self.x_prev[j]);
                    self.g[j] = self.px[j] + mom * (self.px[j] - self.px_prev[j]) + q[j];
                }
                a.tr_mul_add(&self.r, &mut self.g);
                self.x_prev.copy_from_slice(&self.x);
                for j in 0..self.x.len() {
                    self.x[j] = self.xe[j] - self.g[j] / lip;
                }
                split.project(&mut self.x);
                // Gradient restart: (xe − x)ᵀ(x − x_prev) > 0.
                let mut ip = 0.0;
                for j in 0..self.x.len() {
                    ip += (self.xe[j] - self.x[j]) * (self.x[j] - self.x_prev[j]);
                }
                if ip > 0.0 {
                    t = 1.0;
                }
                self.px_prev.copy_from_slice(&self.px);
                self.ax_prev.copy_from_slice(&self.ax);
                mul_p(qp, &self.x, &mut self.px);
                mul_a(qp, &self.x, &mut self.ax);
            }
            // Multiplier update y ← β(w − Π(w)), w = Az + y/β.
            for i in 0..self.y.len() {
                if split.penalized[i] {
                    let w = self.ax[i] + self.y[i] / beta;
                    self.y[i] = beta * (w - clamp(w, l[i], u[i]));
                }
            }
        }
        let ymax = self.y.iter().fold(0.0f64, |acc, &v| acc.max(v.abs()));
        if ymax.is_finite() {
            ymax
        } else {
            0.0
        }
    }
}

/// ρ from the multiplier estimate: 2‖ŷ‖∞ + 0.01·s (see the module docs).
pub(crate) fn rho_from(qp: &Qp, split: &RowSplit, ymax: f64) -> f64 {
    if split.n_penalized == 0 {
        return 0.0;
    }
    let a = qp.a();
    let mut amax: f64 = 0.0;
    for k in 0..a.nnz() {
        if split.penalized[a.rowval[k]] {
            amax = amax.max(a.nzval[k].abs());
        }
    }
    let qmax = qp.q().iter().fold(1.0f64, |acc, &v| acc.max(v.abs()));
    let scale = if amax > 0.0 { qmax / amax } else { qmax };
    2.0 * ymax + 0.01 * scale
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Normalizes `v` in place; returns its former norm.
fn normalize(v: &mut [f64]) -> f64 {
    let nrm = dot(v, v).sqrt();
    if nrm > 0.0 && nrm.is_finite() {
        v.iter_mut().for_each(|x| *x /= nrm);
        nrm
    } else {
        0.0
    }
}

/// `out = P z`.
pub(crate) fn mul_p(qp: &Qp, z: &[f64], out: &mut [f64]) {
    out.iter_mut().for_each(|x| *x = 0.0);
    qp.p().sym_upper_mul_add(z, out);
}

/// `out = A z`.
pub(crate) fn mul_a(qp: &Qp, z: &[f64], out: &mut [f64]) {
    out.iter_mut().for_each(|x| *x = 0.0);
    qp.a().mul_add(z, out);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::csc::CscMatrix;

    #[test]
    fn lipschitz_of_a_diagonal_matrix() {
        let p =
            CscMatrix::from_triplets("P", 3, 3, &[0, 1, 2], &[0, 1, 2], &[1.0, 5.0, 2.0]).unwrap();
        let qp = Qp::new(p, vec![0.0; 3], 0.0, CscMatrix::zeros(0, 3), vec![], vec![]).unwrap();
        let mut e = Estimator::new(3, 0);
        let l = e.lipschitz(&qp);
        assert!((5.0..=5.0 * 1.02 + 1e-12).contains(&l), "{l}");
    }

    #[test]
    fn multiplier_estimate_of_one_active_equality() {
        // min ½‖z‖² s.t. z0 + z1 = 2: z⋆ = (1, 1), y⋆ = −1.
        let p = CscMatrix::identity(2);
        let a = CscMatrix::from_triplets("A", 1, 2, &[0, 0], &[0, 1], &[1.0, 1.0]).unwrap();
        let qp = Qp::new(p, vec![0.0; 2], 0.0, a, vec![2.0], vec![2.0]).unwrap();
        let split = RowSplit::new(&qp);
        let mut e = Estimator::new(2, 1);
        let l_p = e.lipschitz(&qp);
        let a2 = e.a_pen_norm2(&qp, &split);
        assert!((a2 - 2.0).abs() < 0.05, "{a2}");
        let ymax = e.multiplier_size(&qp, &split, l_p, a2);
        assert!((ymax - 1.0).abs() < 1e-3, "{ymax}");
        assert!(rho_from(&qp, &split, ymax) > 2.0 * ymax);
    }
}
