//! The state both subgradient backends share: the data, the row split, the
//! estimated constants, every buffer (allocated at setup), the evaluation
//! of a candidate point and the plumbing of updates and warm starts.

use std::time::Instant;

use super::certificate::Certificate;
use super::estimate::{self, Estimator};
use super::settings::{StepRule, SubgradientSettings};
use super::split::RowSplit;
use super::steps::Steps;
use crate::backend::Backend;
use crate::error::SolverError;
use crate::qp::{Qp, Residuals};
use crate::rows::{is_finite_bound, RowKind};
use crate::solution::{SolveSummary, Status};

/// Which of the two methods an [`Engine`] runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Method {
    Projected,
    PrimalDual,
}

impl Method {
    /// The backend that runs this method.
    pub(crate) fn backend(self) -> Backend {
        match self {
            Method::Projected => Backend::Subgradient,
            Method::PrimalDual => Backend::SubgradientPd,
        }
    }
}

/// Values at a candidate point.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Eval {
    pub(crate) f_qp: f64,
    pub(crate) f_rho: f64,
    pub(crate) lower: Option<f64>,
    pub(crate) res: Residuals,
}

/// Everything a subgradient solve needs, allocated at setup.
pub(crate) struct Engine {
    pub(crate) qp: Qp,
    pub(crate) settings: SubgradientSettings,
    pub(crate) method: Method,
    pub(crate) split: RowSplit,
    est: Estimator,
    /// The resolved rule (never `Auto`).
    pub(crate) rule: StepRule,
    /// L = λ_max(P) (or the override).
    pub(crate) lip: f64,
    /// ‖A_pen‖₂².
    pub(crate) a2: f64,
    /// The penalty weight.
    pub(crate) rho: f64,
    /// The multiplier estimate ‖ŷ‖∞ behind ρ.
    pub(crate) ymax_estimate: f64,
    // Iteration buffers (n or m long).
    pub(crate) z: Vec<f64>,
    pub(crate) z_prev: Vec<f64>,
    pub(crate) ze: Vec<f64>,
    pub(crate) pz: Vec<f64>,
    pub(crate) pz_prev: Vec<f64>,
    pub(crate) az: Vec<f64>,
    pub(crate) g: Vec<f64>,
    pub(crate) s: Vec<f64>,
    pub(crate) z_best: Vec<f64>,
    pub(crate) z_avg: Vec<f64>,
    /// Primal–dual: the multipliers y⁺, y⁻ ≥ 0 of the penalized rows (an
    /// equality keeps its free multiplier in `yp`).
    pub(crate) yp: Vec<f64>,
    pub(crate) ym: Vec<f64>,
    pub(crate) y_best: Vec<f64>,
    pub(crate) y_acc: Vec<f64>,
    // Warm start.
    z_start: Vec<f64>,
    y_start: Vec<f64>,
    warm: bool,
    // The returned solution and scratch.
    pub(crate) z_out: Vec<f64>,
    pub(crate) y_out: Vec<f64>,
    work_n: Vec<f64>,
    work_n2: Vec<f64>,
    work_m: Vec<f64>,
    pub(crate) cert: Certificate,
    setup_time_s: f64,
}

impl Engine {
    pub(crate) fn setup(
        qp: &Qp,
        settings: SubgradientSettings,
        method: Method,
    ) -> Result<Self, SolverError> {
        let start = Instant::now();
        settings.validate()?;
        qp.check_solvable()?;
        let (n, m) = (qp.n(), qp.m());
        let split = RowSplit::new(qp);
        let rule = match settings.step_rule {
            StepRule::Auto if split.n_penalized == 0 => StepRule::Accelerated,
            StepRule::Auto if method == Method::PrimalDual => StepRule::Constant,
            StepRule::Auto => StepRule::DiminishingSqrt,
            StepRule::Accelerated if split.n_penalized > 0 => {
                return Err(SolverError::InvalidSettings {
                    what: "step_rule",
                    reason: format!(
                        "the accelerated rule needs a smooth problem, but {} rows are penalized \
                         (only rows with one stored entry make the box)",
                        split.n_penalized
                    ),
                })
            }
            r => r,
        };
        let mut engine = Self {
            qp: qp.clone(),
            settings,
            method,
            split,
            est: Estimator::new(n, m),
            rule,
            lip: 0.0,
            a2: 0.0,
            rho: 0.0,
            ymax_estimate: 0.0,
            z: vec![0.0; n],
            z_prev: vec![0.0; n],
            ze: vec![0.0; n],
            pz: vec![0.0; n],
            pz_prev: vec![0.0; n],
            az: vec![0.0; m],
            g: vec![0.0; n],
            s: vec![0.0; m],
            z_best: vec![0.0; n],
            z_avg: vec![0.0; n],
            yp: vec![0.0; m],
            ym: vec![0.0; m],
            y_best: vec![0.0; m],
            y_acc: vec![0.0; m],
            z_start: vec![0.0; n],
            y_start: vec![0.0; m],
            warm: false,
            z_out: vec![0.0; n],
            y_out: vec![0.0; m],
            work_n: vec![0.0; n],
            work_n2: vec![0.0; n],
            work_m: vec![0.0; m],
            cert: Certificate::default(),
            setup_time_s: 0.0,
        };
        engine.refresh_constants();
        engine.split.project(&mut engine.z_out);
        engine.setup_time_s = start.elapsed().as_secs_f64();
        Ok(engine)
    }

    /// Re-estimates L (unless overridden), ‖A_pen‖₂² and ρ (unless overridden).
    pub(crate) fn refresh_constants(&mut self) {
        self.lip = match self.settings.lipschitz {
            Some(l) => l,
            None => self.est.lipschitz(&self.qp),
        };
        self.a2 = self.est.a_pen_norm2(&self.qp, &self.split);
        self.reestimate_rho();
    }

    /// Re-runs the multiplier estimate behind ρ on the current data.
    pub(crate) fn reestimate_rho(&mut self) {
        self.ymax_estimate = self
            .est
            .multiplier_size(&self.qp, &self.split, self.lip, self.a2);
        self.rho = match self.settings.rho {
            Some(r) => r,
            None => estimate::rho_from(&self.qp, &self.split, self.ymax_estimate),
        };
    }

    /// The step rule with its constants resolved from the data.
    pub(crate) fn steps(&self) -> Steps {
        let scale = match self.method {
            Method::Projected => self.lip,
            Method::PrimalDual => self.lip + self.a2.sqrt(),
        };
        let sqrt_c = if scale > 0.0 { 1.0 / scale } else { 1.0 };
        let c = match (self.rule, self.settings.step_constant) {
            (_, Some(c)) => c,
            (StepRule::Polyak, None) => 1.0,
            (StepRule::Constant, None) if self.method == Method::Projected => {
                sqrt_c / (self.settings.max_iter() as f64).sqrt()
            }
            _ => sqrt_c,
        };
        Steps {
            rule: self.rule,
            c,
            sqrt_c,
            target: self.settings.polyak_target.unwrap_or(f64::NEG_INFINITY),
        }
    }

    /// The starting point of a solve, written into `z` (projected onto V)
    /// and, for the primal–dual method, `yp`/`ym`.
    pub(crate) fn load_start(&mut self) {
        let m = self.qp.m();
        if self.warm {
            self.z.copy_from_slice(&self.z_start);
            self.y_out.copy_from_slice(&self.y_start);
            self.warm = false;
        } else {
            self.z.copy_from_slice(&self.z_out);
        }
        self.split.project(&mut self.z);
        for i in 0..m {
            let y = self.y_out[i];
            let eq = self.qp.l()[i] == self.qp.u()[i];
            if self.split.penalized[i] && eq {
                self.yp[i] = y;
                self.ym[i] = 0.0;
            } else if self.split.penalized[i] {
                self.yp[i] = if is_finite_bound(self.qp.u()[i]) {
                    y.max(0.0)
                } else {
                    0.0
                };
                self.ym[i] = if is_finite_bound(self.qp.l()[i]) {
                    (-y).max(0.0)
                } else {
                    0.0
                };
            } else {
                self.yp[i] = 0.0;
                self.ym[i] = 0.0;
            }
        }
    }

    /// `az = A z`, `pz = P z`, the penalty signs `s` (penalized rows) and
    /// `(f_qp, violation)` at `z`.
    pub(crate) fn values_at_z(&mut self) -> (f64, f64) {
        estimate::mul_a(&self.qp, &self.z, &mut self.az);
        estimate::mul_p(&self.qp, &self.z, &mut self.pz);
        let (q, l, u) = (self.qp.q(), self.qp.l(), self.qp.u());
        let mut f = self.qp.c();
        for j in 0..self.z.len() {
            f += self.z[j] * (0.5 * self.pz[j] + q[j]);
        }
        let mut viol = 0.0;
        for i in 0..self.az.len() {
            self.s[i] = 0.0;
            if !self.split.penalized[i] {
                continue;
            }
            let a = self.az[i];
            if a > u[i] {
                viol += a - u[i];
                self.s[i] = 1.0;
            } else if a < l[i] {
                viol += l[i] - a;
                self.s[i] = -1.0;
            }
        }
        (f, viol)
    }

    /// Evaluates `(z_out, y_out)`: the objective, the penalized objective,
    /// the duality lower bound, and the residuals after filling the box
    /// multipliers. `y_out` must hold the multipliers of the penalized rows
    /// on entry; their signs are projected first.
    pub(crate) fn evaluate_out(&mut self) -> Eval {
        let (q, l, u) = (self.qp.q(), self.qp.l(), self.qp.u());
        estimate::mul_a(&self.qp, &self.z_out, &mut self.work_m);
        estimate::mul_p(&self.qp, &self.z_out, &mut self.work_n);
        let mut f_qp = self.qp.c();
        for j in 0..self.z_out.len() {
            f_qp += self.z_out[j] * (0.5 * self.work_n[j] + q[j]);
        }
        let mut viol = 0.0;
        let mut lagr = f_qp;
        for i in 0..self.work_m.len() {
            if !self.split.penalized[i] {
                self.y_out[i] = 0.0;
                continue;
            }
            let a = self.work_m[i];
            viol += (a - u[i]).max(0.0) + (l[i] - a).max(0.0);
            let y = &mut self.y_out[i];
            if (*y > 0.0 && !is_finite_bound(u[i]))
                || (*y < 0.0 && !is_finite_bound(l[i]))
                || !y.is_finite()
            {
                *y = 0.0;
            }
            if *y > 0.0 {
                lagr += *y * (a - u[i]);
            } else if *y < 0.0 {
                lagr += *y * (a - l[i]);
            }
        }
        // r = Pz + q + A_penᵀ y_pen
        for j in 0..self.work_n2.len() {
            self.work_n2[j] = self.work_n[j] + q[j];
        }
        self.qp.a().tr_mul_add(&self.y_out, &mut self.work_n2);
        let lower = self
            .split
            .linear_min(&self.work_n2, &self.z_out)
            .map(|s| lagr + s)
            .filter(|v| v.is_finite());
        self.split
            .box_multipliers(&self.qp, &self.work_n2, &mut self.y_out);
        let res =
            self.qp
                .residuals_with(&self.z_out, &self.y_out, &mut self.work_n, &mut self.work_m);
        Eval {
            f_qp,
            f_rho: f_qp + self.rho * viol,
            lower,
            res,
        }
    }

    /// Records `eval` in the certificate; returns whether the stopping test
    /// passes (residuals under tol and, when a bound exists, the bound under
    /// tol·max(1, |f|)).
    pub(crate) fn record(&mut self, eval: &Eval) -> bool {
        if let Some(lb) = eval.lower {
            self.cert.lower_bound = self.cert.lower_bound.max(lb);
        }
        self.cert.bound_duality = self
            .cert
            .lower_bound
            .is_finite()
            .then_some(eval.f_rho - self.cert.lower_bound);
        let tol = self.settings.common.tol;
        let res_ok =
            eval.res.primal <= tol && eval.res.dual <= tol && eval.res.complementarity <= tol;
        let bound_ok = match self.cert.best() {
            Some(b) => b <= tol * eval.f_qp.abs().max(1.0),
            None => true,
        };
        res_ok && bound_ok
    }

    /// Starts the certificate of a new solve.
    pub(crate) fn reset_certificate(&mut self) {
        self.cert = Certificate {
            bound_54: None,
            bound_accelerated: None,
            bound_duality: None,
            lower_bound: f64::NEG_INFINITY,
            rho: self.rho,
        };
    }

    /// Whether the time limit has passed.
    pub(crate) fn out_of_time(&self, start: &Instant) -> bool {
        match self.settings.common.time_limit {
            Some(t) => start.elapsed().as_secs_f64() > t,
            None => false,
        }
    }

    /// The summary of a solve that ended with `status` after `iterations`,
    /// with `(z_out, y_out)` evaluated as `eval`.
    pub(crate) fn summary(
        &self,
        status: Status,
        iterations: usize,
        eval: &Eval,
        start: &Instant,
    ) -> SolveSummary {
        SolveSummary {
            status,
            objective: eval.f_qp,
            iterations,
            setup_time_s: self.setup_time_s,
            solve_time_s: start.elapsed().as_secs_f64(),
            primal_residual: eval.res.primal,
            dual_residual: eval.res.dual,
            gap_bound: self.cert.best(),
            polished: false,
        }
    }

    /// The outcome of a problem whose box (or an empty row) is infeasible.
    pub(crate) fn infeasible_summary(&mut self, start: &Instant) -> SolveSummary {
        self.reset_certificate();
        self.z_out.iter_mut().for_each(|v| *v = 0.0);
        self.y_out.iter_mut().for_each(|v| *v = 0.0);
        SolveSummary {
            status: Status::PrimalInfeasible,
            objective: f64::NAN,
            iterations: 0,
            setup_time_s: self.setup_time_s,
            solve_time_s: start.elapsed().as_secs_f64(),
            primal_residual: f64::NAN,
            dual_residual: f64::NAN,
            gap_bound: None,
            polished: false,
        }
    }

    // ---- updates and warm start -------------------------------------

    pub(crate) fn update_q(&mut self, q: &[f64]) -> Result<(), SolverError> {
        self.qp.set_q(q)?;
        Ok(())
    }

    pub(crate) fn update_bounds(&mut self, l: &[f64], u: &[f64]) -> Result<(), SolverError> {
        if self.rule == StepRule::Accelerated && l.len() == u.len() && l.len() == self.qp.m() {
            let nonsmooth = (0..l.len())
                .any(|i| self.split.penalized[i] && RowKind::of(l[i], u[i]) != RowKind::Free);
            if nonsmooth {
                return Err(SolverError::Unsupported {
                    backend: self.method.backend(),
                    operation: "giving a penalized row a finite side under the accelerated rule \
                                (the problem would no longer be smooth); set the backend up again",
                });
            }
        }
        self.qp.set_bounds(l, u)?;
        self.split.rebuild_box(&self.qp);
        Ok(())
    }

    pub(crate) fn update_p_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.qp.set_p_values(values)?;
        self.refresh_constants();
        Ok(())
    }

    pub(crate) fn update_a_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.qp.set_a_values(values)?;
        self.split.rebuild_box(&self.qp);
        self.refresh_constants();
        Ok(())
    }

    pub(crate) fn warm_start(&mut self, z: &[f64], y: &[f64]) -> Result<(), SolverError> {
        let (n, m) = (self.qp.n(), self.qp.m());
        if z.len() != n {
            return Err(SolverError::DimensionMismatch {
                what: "warm start z",
                expected: n,
                got: z.len(),
            });
        }
        if y.len() != m {
            return Err(SolverError::DimensionMismatch {
                what: "warm start y",
                expected: m,
                got: y.len(),
            });
        }
        if z.iter().chain(y).any(|v| !v.is_finite()) {
            return Err(SolverError::Qp(crate::error::QpError::NonFinite {
                what: "warm start",
                index: z.iter().chain(y).position(|v| !v.is_finite()).unwrap_or(0),
            }));
        }
        self.z_start.copy_from_slice(z);
        self.y_start.copy_from_slice(y);
        self.warm = true;
        Ok(())
    }
}
