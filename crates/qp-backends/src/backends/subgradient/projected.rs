//! The projected subgradient backend (`subgradient`): iteration (41) of the
//! paper on the exact-penalty function
//!
//! ```text
//! f_ρ(z) = ½zᵀPz + qᵀz + c + ρ Σ_{penalized i} [max(0, a_iz − u_i) + max(0, l_i − a_iz)],
//! z_{t+1} = Π_V(z_t − γ_t g_t),   g_t = Pz_t + q + ρ Σ_i s_i a_iᵀ ∈ ∂f_ρ(z_t),
//! ```
//!
//! s_i = +1 above u_i, −1 below l_i, 0 inside (an equality row is ρ|a_iz − b_i|).
//! Without penalized rows the accelerated rule runs instead (see
//! [`super::accelerated`]).

use std::time::Instant;

use super::certificate::{Certificate, Sums54};
use super::engine::{Engine, Method};
use super::settings::{StepRule, SubgradientSettings};
use crate::backend::{Backend, Capabilities, QpSolver};
use crate::error::SolverError;
use crate::qp::Qp;
use crate::solution::{SolutionView, SolveSummary, Status};

/// The projected subgradient backend set up on one QP.
pub struct SubgradientBackend {
    engine: Engine,
}

impl SubgradientBackend {
    /// Validates, splits the rows into the box and the penalized rows,
    /// estimates L and ρ, and allocates every buffer.
    pub fn setup(qp: &Qp, settings: SubgradientSettings) -> Result<Self, SolverError> {
        Ok(Self {
            engine: Engine::setup(qp, settings, Method::Projected)?,
        })
    }

    /// The penalty weight ρ in use.
    pub fn rho(&self) -> f64 {
        self.engine.rho
    }

    /// The Lipschitz constant L of the smooth part in use.
    pub fn lipschitz(&self) -> f64 {
        self.engine.lip
    }

    /// The multiplier estimate ‖ŷ‖∞ of the penalized rows found at setup.
    pub fn multiplier_estimate(&self) -> f64 {
        self.engine.ymax_estimate
    }

    /// The step rule in use (`Auto` resolved).
    pub fn step_rule(&self) -> StepRule {
        self.engine.rule
    }

    /// Re-runs the estimate of ρ on the current data (after updates of q or
    /// the bounds, which keep ρ); allocation-free. No effect when ρ is set.
    pub fn reestimate_rho(&mut self) {
        self.engine.reestimate_rho();
    }

    /// The parts of the certificate of the last solve.
    pub fn certificate(&self) -> Certificate {
        self.engine.cert
    }
}

impl Engine {
    /// Runs the projected subgradient iteration with the constant, √ or
    /// Polyak rule.
    fn solve_projected(&mut self, start: &Instant) -> SolveSummary {
        self.load_start();
        self.reset_certificate();
        let steps = self.steps();
        let diam = self.split.diameter();
        let max_iter = self.settings.max_iter();
        let check_every = self.settings.check_every;
        let averaging = self.settings.averaging;
        let rho = self.rho;
        let mut sums = Sums54::default();
        self.z_avg.iter_mut().for_each(|v| *v = 0.0);
        self.y_acc.iter_mut().for_each(|v| *v = 0.0);
        let mut f_best = f64::INFINITY;
        let mut status = Status::MaxIterations;
        let mut iterations = 0;
        let mut stopped = None;
        for t in 0..max_iter {
            iterations = t + 1;
            let (f_qp, viol) = self.values_at_z();
            let f = f_qp + rho * viol;
            if !f.is_finite() {
                status = Status::NumericalError;
                break;
            }
            if f < f_best {
                f_best = f;
                self.z_best.copy_from_slice(&self.z);
            }
            let q = self.qp.q();
            for j in 0..self.g.len() {
                self.g[j] = self.pz[j] + q[j];
            }
            for v in self.s.iter_mut() {
                *v *= rho;
            }
            self.qp.a().tr_mul_add(&self.s, &mut self.g);
            let g2: f64 = self.g.iter().map(|v| v * v).sum();
            let gamma = steps.gamma(t, f, g2);
            sums.add(gamma, g2);
            self.cert.bound_54 = sums.bound(diam);
            for i in 0..self.s.len() {
                self.y_acc[i] += gamma * self.s[i];
            }
            if averaging {
                for j in 0..self.z.len() {
                    self.z_avg[j] += gamma * self.z[j];
                }
            }
            let fixed = g2 == 0.0 || gamma == 0.0;
            for j in 0..self.z.len() {
                self.z[j] -= gamma * self.g[j];
            }
            self.split.project(&mut self.z);
            if fixed || (t + 1) % check_every == 0 {
                self.load_output(averaging, &sums);
                let eval = self.evaluate_out();
                if self.record(&eval) {
                    status = Status::Solved;
                    stopped = Some(eval);
                    break;
                }
                if fixed {
                    break;
                }
            }
            if self.out_of_time(start) {
                status = Status::TimeLimit;
                break;
            }
        }
        let eval = match stopped {
            Some(e) => e,
            None => {
                self.load_output(averaging, &sums);
                let e = self.evaluate_out();
                if self.record(&e) && status != Status::NumericalError {
                    status = Status::Solved;
                }
                e
            }
        };
        self.summary(status, iterations, &eval, start)
    }

    /// Writes the returned point into `z_out` (the best iterate, or the
    /// ergodic average) and the dual estimate Σγ_t ρ s_t / Σγ_t into `y_out`.
    fn load_output(&mut self, averaging: bool, sums: &Sums54) {
        let sg = sums.sum_gamma();
        if averaging && sg > 0.0 {
            for j in 0..self.z_out.len() {
                self.z_out[j] = self.z_avg[j] / sg;
            }
            self.split.project(&mut self.z_out);
        } else {
            self.z_out.copy_from_slice(&self.z_best);
        }
        for i in 0..self.y_out.len() {
            self.y_out[i] = if sg > 0.0 { self.y_acc[i] / sg } else { 0.0 };
        }
    }
}

impl QpSolver for SubgradientBackend {
    fn backend(&self) -> Backend {
        Backend::Subgradient
    }

    fn capabilities(&self) -> Capabilities {
        Backend::Subgradient.capabilities()
    }

    fn update_q(&mut self, q: &[f64]) -> Result<(), SolverError> {
        self.engine.update_q(q)
    }

    fn update_bounds(&mut self, l: &[f64], u: &[f64]) -> Result<(), SolverError> {
        self.engine.update_bounds(l, u)
    }

    fn update_p_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.engine.update_p_values(values)
    }

    fn update_a_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.engine.update_a_values(values)
    }

    fn warm_start(&mut self, z: &[f64], y: &[f64]) -> Result<(), SolverError> {
        self.engine.warm_start(z, y)
    }

    fn solve(&mut self) -> Result<SolveSummary, SolverError> {
        let start = Instant::now();
        if self.engine.split.infeasible {
            return Ok(self.engine.infeasible_summary(&start));
        }
        Ok(match self.engine.rule {
            StepRule::Accelerated => self.engine.solve_accelerated(&start),
            _ => self.engine.solve_projected(&start),
        })
    }

    fn solution(&self) -> SolutionView<'_> {
        SolutionView {
            z: &self.engine.z_out,
            y: &self.engine.y_out,
        }
    }

    fn qp(&self) -> &Qp {
        &self.engine.qp
    }
}
