//! The primal–dual (Arrow–Hurwicz) backend (`subgradient-pd`): descent in z
//! on V, ascent in the multipliers of the penalized rows, on the Lagrangian
//!
//! ```text
//! L(z, y⁺, y⁻) = ½zᵀPz + qᵀz + c + Σ_i y⁺_i (a_iz − u_i) + y⁻_i (l_i − a_iz),
//! z_{t+1}  = Π_V(z_t − γ_t (Pz_t + q + A_penᵀ(y⁺_t − y⁻_t))),
//! y⁺_{t+1} = max(0, y⁺_t + σ_t (A z_t − u)),   y⁻_{t+1} = max(0, y⁻_t + σ_t (l − A z_t)),
//! ```
//!
//! with y⁺ ≡ 0 on an infinite upper side, y⁻ ≡ 0 on an infinite lower side,
//! and one free multiplier on an equality row (y ← y + σ(a_iz − b_i)). Both
//! blocks use the state at t (simultaneous updates). σ_t = ω·γ_t, ω the
//! dual step ratio (default 1). The default rule is the constant one,
//! γ = σ = 1/(L + ‖A_pen‖₂): on a strongly convex problem the iteration is
//! then a contraction and converges linearly. The Polyak rule uses
//! γ_t = c·(f_ρ(z_t) − f⋆)/‖∇_z L‖², a heuristic here (the guarantee of (54)
//! is for the projected iteration). The reported multipliers are
//! y = y⁺ − y⁻ (OSQP's convention), completed by the box multipliers.
//! The best iterate is the one with the smallest f_ρ (ρ as for the
//! projected backend), returned with the multipliers it had.
//! The gap bound is the duality bound (see [`super::certificate`]); (54)
//! does not apply to this iteration. Without penalized rows the method is
//! projected gradient and the accelerated rule runs instead.

use std::time::Instant;

use super::certificate::Certificate;
use super::engine::{Engine, Method};
use super::settings::{StepRule, SubgradientSettings};
use crate::backend::{Backend, Capabilities, QpSolver};
use crate::error::SolverError;
use crate::qp::Qp;
use crate::rows::is_finite_bound;
use crate::solution::{SolutionView, SolveSummary, Status};

/// The primal–dual subgradient backend set up on one QP.
pub struct SubgradientPdBackend {
    engine: Engine,
}

impl SubgradientPdBackend {
    /// Validates, splits the rows, estimates L, ‖A_pen‖ and ρ (for the merit
    /// and the certificate), and allocates every buffer.
    pub fn setup(qp: &Qp, settings: SubgradientSettings) -> Result<Self, SolverError> {
        Ok(Self {
            engine: Engine::setup(qp, settings, Method::PrimalDual)?,
        })
    }

    /// The penalty weight ρ used for the merit f_ρ and the certificate.
    pub fn rho(&self) -> f64 {
        self.engine.rho
    }

    /// The step rule in use (`Auto` resolved).
    pub fn step_rule(&self) -> StepRule {
        self.engine.rule
    }

    /// The parts of the certificate of the last solve.
    pub fn certificate(&self) -> Certificate {
        self.engine.cert
    }
}

impl Engine {
    /// Runs the Arrow–Hurwicz iteration.
    fn solve_primal_dual(&mut self, start: &Instant) -> SolveSummary {
        self.load_start();
        self.reset_certificate();
        let steps = self.steps();
        let omega = self.settings.dual_step_ratio.unwrap_or(1.0);
        let max_iter = self.settings.max_iter();
        let check_every = self.settings.check_every;
        let averaging = self.settings.averaging;
        let rho = self.rho;
        let mut sum_gamma = 0.0;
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
            for i in 0..self.s.len() {
                self.s[i] = self.yp[i] - self.ym[i];
            }
            if f < f_best {
                f_best = f;
                self.z_best.copy_from_slice(&self.z);
                self.y_best.copy_from_slice(&self.s);
            }
            let q = self.qp.q();
            for j in 0..self.g.len() {
                self.g[j] = self.pz[j] + q[j];
            }
            self.qp.a().tr_mul_add(&self.s, &mut self.g);
            let g2: f64 = self.g.iter().map(|v| v * v).sum();
            let gamma = steps.gamma(t, f, g2);
            let sigma = omega * gamma;
            sum_gamma += gamma;
            if averaging {
                for j in 0..self.z.len() {
                    self.z_avg[j] += gamma * self.z[j];
                }
                for i in 0..self.s.len() {
                    self.y_acc[i] += gamma * self.s[i];
                }
            }
            for j in 0..self.z.len() {
                self.z[j] -= gamma * self.g[j];
            }
            self.split.project(&mut self.z);
            let (l, u) = (self.qp.l(), self.qp.u());
            for i in 0..self.az.len() {
                if !self.split.penalized[i] {
                    continue;
                }
                let a = self.az[i];
                if l[i] == u[i] {
                    self.yp[i] += sigma * (a - u[i]);
                } else {
                    if is_finite_bound(u[i]) {
                        self.yp[i] = (self.yp[i] + sigma * (a - u[i])).max(0.0);
                    }
                    if is_finite_bound(l[i]) {
                        self.ym[i] = (self.ym[i] + sigma * (l[i] - a)).max(0.0);
                    }
                }
            }
            if (t + 1) % check_every == 0 {
                self.load_pd_output(averaging, sum_gamma);
                let eval = self.evaluate_out();
                if self.record(&eval) {
                    status = Status::Solved;
                    stopped = Some(eval);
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
                self.load_pd_output(averaging, sum_gamma);
                let e = self.evaluate_out();
                if self.record(&e) && status != Status::NumericalError {
                    status = Status::Solved;
                }
                e
            }
        };
        self.summary(status, iterations, &eval, start)
    }

    /// The best iterate with its multipliers, or the ergodic averages.
    fn load_pd_output(&mut self, averaging: bool, sum_gamma: f64) {
        if averaging && sum_gamma > 0.0 {
            for j in 0..self.z_out.len() {
                self.z_out[j] = self.z_avg[j] / sum_gamma;
            }
            self.split.project(&mut self.z_out);
            for i in 0..self.y_out.len() {
                self.y_out[i] = self.y_acc[i] / sum_gamma;
            }
        } else {
            self.z_out.copy_from_slice(&self.z_best);
            self.y_out.copy_from_slice(&self.y_best);
        }
    }
}

impl QpSolver for SubgradientPdBackend {
    fn backend(&self) -> Backend {
        Backend::SubgradientPd
    }

    fn capabilities(&self) -> Capabilities {
        Backend::SubgradientPd.capabilities()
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
            _ => self.engine.solve_primal_dual(&start),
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
