//! The accelerated projected gradient (FISTA) for problems without
//! penalized rows: f(z) = ½zᵀPz + qᵀz + c is smooth and V is the box.
//!
//! ```text
//! t₊ = (1 + √(1 + 4t²))/2,  ẑ = x + ((t − 1)/t₊)(x − x₋),  x₊ = Π_V(ẑ − ∇f(ẑ)/L)
//! ```
//!
//! One product with P per step (P ẑ is a combination of P x and P x₋).
//! The momentum restarts (t = 1) when (ẑ − x₊)ᵀ(x₊ − x) > 0 (O'Donoghue and
//! Candès' gradient scheme), which gives linear convergence when P ≻ 0 on
//! the box without knowing μ. Every step checks the descent inequality
//! f(x₊) ≤ f(ẑ) + ∇f(ẑ)ᵀ(x₊ − ẑ) + (L/2)‖x₊ − ẑ‖² and doubles L (keeping it
//! for later solves) and restarts when it fails, so the accelerated bound
//! 2L·D²/(k+1)² of each restart segment is sound.

use std::time::Instant;

use super::certificate::accelerated_bound;
use super::engine::Engine;
use super::estimate::mul_p;
use crate::solution::{SolveSummary, Status};

impl Engine {
    /// Runs FISTA from the start point; the best iterate is returned.
    pub(crate) fn solve_accelerated(&mut self, start: &Instant) -> SolveSummary {
        self.load_start();
        self.reset_certificate();
        let diam = self.split.diameter();
        let max_iter = self.settings.max_iter();
        let check_every = self.settings.check_every;
        let mut lip = if self.lip > 0.0 { self.lip } else { 1e-12 };
        let c = self.qp.c();
        mul_p(&self.qp, &self.z, &mut self.pz);
        self.z_prev.copy_from_slice(&self.z);
        self.pz_prev.copy_from_slice(&self.pz);
        let mut f_best = objective(c, self.qp.q(), &self.z, &self.pz);
        self.z_best.copy_from_slice(&self.z);
        let mut t: f64 = 1.0;
        let mut seg_k = 0usize;
        let mut status = Status::MaxIterations;
        let mut iterations = 0;
        let mut last_eval = None;
        for k in 0..max_iter {
            iterations = k + 1;
            let t_next = 0.5 * (1.0 + (1.0 + 4.0 * t * t).sqrt());
            let mom = (t - 1.0) / t_next;
            t = t_next;
            let q = self.qp.q();
            let mut f_e = c;
            for j in 0..self.z.len() {
                let pe = self.pz[j] + mom * (self.pz[j] - self.pz_prev[j]);
                self.ze[j] = self.z[j] + mom * (self.z[j] - self.z_prev[j]);
                self.g[j] = pe + q[j];
                f_e += self.ze[j] * (0.5 * pe + q[j]);
            }
            self.z_prev.copy_from_slice(&self.z);
            self.pz_prev.copy_from_slice(&self.pz);
            for j in 0..self.z.len() {
                self.z[j] = self.ze[j] - self.g[j] / lip;
            }
            self.split.project(&mut self.z);
            mul_p(&self.qp, &self.z, &mut self.pz);
            let f_x = objective(c, q, &self.z, &self.pz);
            if !f_x.is_finite() {
                status = Status::NumericalError;
                break;
            }
            // Descent check and restart test.
            let (mut lin, mut d2, mut ip) = (0.0, 0.0, 0.0);
            for j in 0..self.z.len() {
                let d = self.z[j] - self.ze[j];
                lin += self.g[j] * d;
                d2 += d * d;
                ip += (self.ze[j] - self.z[j]) * (self.z[j] - self.z_prev[j]);
            }
            let model = f_e + lin + 0.5 * lip * d2;
            if f_x > model + 1e-13 * (1.0 + f_e.abs() + model.abs()) {
                lip *= 2.0;
                t = 1.0;
                seg_k = 0;
            } else {
                seg_k += 1;
                if let Some(b) = accelerated_bound(lip, diam, seg_k) {
                    self.cert.bound_accelerated =
                        Some(self.cert.bound_accelerated.map_or(b, |o: f64| o.min(b)));
                }
                if ip > 0.0 {
                    t = 1.0;
                    seg_k = 0;
                }
            }
            if f_x < f_best {
                f_best = f_x;
                self.z_best.copy_from_slice(&self.z);
            }
            if (k + 1) % check_every == 0 || k + 1 == max_iter {
                self.z_out.copy_from_slice(&self.z_best);
                self.y_out.iter_mut().for_each(|v| *v = 0.0);
                let eval = self.evaluate_out();
                let stop = self.record(&eval);
                last_eval = Some(eval);
                if stop {
                    status = Status::Solved;
                    break;
                }
            }
            if self.out_of_time(start) {
                status = Status::TimeLimit;
                break;
            }
        }
        self.lip = self.lip.max(lip);
        self.z_out.copy_from_slice(&self.z_best);
        let eval = match (status, last_eval) {
            (Status::Solved, Some(e)) => e,
            _ => {
                self.y_out.iter_mut().for_each(|v| *v = 0.0);
                let e = self.evaluate_out();
                if self.record(&e) && status != Status::NumericalError {
                    status = Status::Solved;
                }
                e
            }
        };
        self.summary(status, iterations, &eval, start)
    }
}

/// ½zᵀ(Pz) + qᵀz + c from a computed Pz.
pub(crate) fn objective(c: f64, q: &[f64], z: &[f64], pz: &[f64]) -> f64 {
    let mut f = c;
    for j in 0..z.len() {
        f += z[j] * (0.5 * pz[j] + q[j]);
    }
    f
}
