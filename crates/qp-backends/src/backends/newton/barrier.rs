//! The classical Newton backend (`newton`): a log-barrier method with damped
//! infeasible-start Newton steps.
//!
//! # Iteration
//! Each finite side of a non-equality row gets a slack variable:
//! `g_k z + s_k = h_k`, `s_k > 0`. For a barrier parameter μ > 0 the
//! centering problem is
//!
//! ```text
//! minimize ½zᵀPz + qᵀz − μ Σ_k log s_k   s.t.  Gz + s = h,  A_eq z = b
//! ```
//!
//! — a smooth problem with linear equality constraints only, which the
//! slacks make trivially satisfiable by an interior point. It is solved by
//! the **infeasible-start Newton method** (Boyd & Vandenberghe, §10.3): no
//! phase I and no strictly feasible start are needed. With multipliers ν of
//! `Gz + s = h` and y of the equality rows, the residual is
//! `r = (Pz + q + Gᵀν + A_eqᵀy, ν − μ/s, Gz + s − h, A_eq z − b)`; the Newton
//! step solves its linearization (the barrier Hessian `μ/s²` is the only
//! iterate-dependent term, so the reduced KKT matrix has weights
//! `w = μ/s²`), and a backtracking line search starts from the largest step
//! `≤ 1` that keeps `s` strictly positive (0.99 of the way to the boundary)
//! and halves it until `‖r‖₂` decreases by the factor `1 − 0.01α`. Once a
//! full step is taken the linear constraints hold exactly.
//!
//! A centering problem is solved when the point is feasible to `tol` and
//! every side has `|s_k ν_k/μ − 1| ≤ centering_tol`; then μ shrinks
//! geometrically by `mu_factor` (default 0.1). The starting point and the
//! first μ (its mean complementarity `sᵀν/n_s`) are those of the
//! primal–dual method, so the two methods are compared from one start.
//!
//! # Stopping test
//! The same as `newton-pd` (see [`super::pdip`]), with ν in the role of λ:
//! relative primal and dual residuals, complementarity `sᵀν` (≈ `n_s μ` on
//! the central path, the classical barrier gap) and the primal–dual
//! objective gap below `tol`, and `ν ≥ 0`. `iterations` counts Newton steps
//! (KKT solves). At the step or time limit, or when the line search
//! stalls, the same test with `√tol` gives `solved_inaccurate`.
//!
//! # Infeasibility
//! The barrier method does not detect it: an infeasible problem ends with
//! `max_iterations` or `numerical_error` (`detects_infeasibility` is false).
//!
//! # Warm start
//! Not supported (the method starts from its own interior point):
//! `warm_start` returns [`SolverError::Unsupported`].

use std::time::Instant;

use crate::backend::{Backend, Capabilities, QpSolver};
use crate::error::SolverError;
use crate::qp::Qp;
use crate::solution::{SolutionView, SolveSummary, Status};

use super::ipm::{Core, RowKind};
use super::kkt::KktMethod;
use super::settings::NewtonSettings;

const NAME: &str = "newton";

/// The log-barrier backend set up on one QP.
pub struct NewtonBackend {
    core: Core,
    settings: NewtonSettings,
    setup_time_s: f64,
}

impl NewtonBackend {
    /// Validates, equilibrates, assembles the KKT pattern, runs the symbolic
    /// factorization and allocates the whole workspace.
    pub fn setup(qp: &Qp, settings: NewtonSettings) -> Result<Self, SolverError> {
        let start = Instant::now();
        settings.validate()?;
        let core = Core::setup(qp, settings.equilibrate, settings.kkt)?;
        Ok(Self {
            core,
            settings,
            setup_time_s: start.elapsed().as_secs_f64(),
        })
    }

    /// Which KKT factorization the setup chose.
    pub fn kkt_method(&self) -> KktMethod {
        self.core.kkt.method()
    }

    /// ‖r(α)‖₂² along the current direction for barrier parameter μ.
    fn merit(c: &Core, mu: f64, alpha: f64) -> f64 {
        let mut acc = 0.0;
        for j in 0..c.n {
            let r = c.rd[j] + alpha * (c.pdz[j] + c.atdy[j]);
            acc += r * r;
        }
        for i in 0..c.m {
            match c.kind[i] {
                RowKind::Free => {}
                RowKind::Equality => {
                    let r = c.rpu[i] + alpha * c.adz[i];
                    acc += r * r;
                }
                RowKind::Inequality => {
                    if c.has_u[i] {
                        let rp = c.rpu[i] + alpha * (c.adz[i] + c.dsu[i]);
                        let rs = c.lu[i] + alpha * c.dlu[i] - mu / (c.su[i] + alpha * c.dsu[i]);
                        acc += rp * rp + rs * rs;
                    }
                    if c.has_l[i] {
                        let rp = c.rpl[i] + alpha * (-c.adz[i] + c.dsl[i]);
                        let rs = c.ll[i] + alpha * c.dll[i] - mu / (c.sl[i] + alpha * c.dsl[i]);
                        acc += rp * rp + rs * rs;
                    }
                }
            }
        }
        acc
    }

    fn run(&mut self, start: &Instant) -> Result<(Status, usize), SolverError> {
        let tol = self.settings.common.tol;
        let inacc_tol = tol.sqrt().max(tol);
        let max_iter = self.settings.common.max_iter_or(1000);
        let time_limit = self.settings.common.time_limit;
        let (mu_factor, cent_tol, beta) = (
            self.settings.mu_factor,
            self.settings.centering_tol,
            self.settings.backtrack,
        );
        let c = &mut self.core;
        c.initial_point()?;
        let mut mu = c.mu();
        let mut steps = 0;
        let mut idle = 0;
        loop {
            c.residuals();
            let meas = c.measures();
            if meas.converged(tol) {
                c.unscale();
                return Ok((Status::Solved, steps));
            }
            let limit = if steps >= max_iter {
                Some(Status::MaxIterations)
            } else if time_limit.is_some_and(|t| start.elapsed().as_secs_f64() >= t) {
                Some(Status::TimeLimit)
            } else if idle > 60 {
                Some(Status::NumericalError)
            } else {
                None
            };
            if let Some(status) = limit {
                c.unscale();
                let status = if meas.converged(inacc_tol) {
                    Status::SolvedInaccurate
                } else {
                    status
                };
                return Ok((status, steps));
            }
            if c.ns > 0 {
                let feasible = meas.pres <= tol * meas.pnorm && meas.dres <= tol * meas.dnorm;
                let mut prox: f64 = 0.0;
                for i in 0..c.m {
                    if c.has_u[i] {
                        prox = prox.max((c.su[i] * c.lu[i] / mu - 1.0).abs());
                    }
                    if c.has_l[i] {
                        prox = prox.max((c.sl[i] * c.ll[i] / mu - 1.0).abs());
                    }
                }
                if self.settings.common.verbose || std::env::var_os("NEWTON_TRACE").is_some() {
                    eprintln!(
                        "{NAME} {steps:4} mu {mu:9.2e} pres {:9.2e}/{:9.2e} dres {:9.2e}/{:9.2e} comp {:9.2e} prox {prox:9.2e} fp {:14.7e}",
                        meas.pres, meas.pnorm, meas.dres, meas.dnorm, meas.comp, meas.fp
                    );
                }
                if feasible && prox <= cent_tol {
                    // Centered: shrink μ (no Newton step taken).
                    mu *= mu_factor;
                    idle += 1;
                    continue;
                }
            }
            // One damped Newton step on the centering problem for μ.
            for i in 0..c.m {
                if c.has_u[i] {
                    let w = mu / (c.su[i] * c.su[i]);
                    c.wu[i] = w;
                    c.bu[i] = -(c.lu[i] - mu / c.su[i]) + w * c.rpu[i];
                }
                if c.has_l[i] {
                    let w = mu / (c.sl[i] * c.sl[i]);
                    c.wl[i] = w;
                    c.bl[i] = -(c.ll[i] - mu / c.sl[i]) + w * c.rpl[i];
                }
            }
            steps += 1;
            if let Err(e) = c.factor().and_then(|_| c.direction()) {
                if steps > 1 {
                    c.unscale();
                    let st = if meas.converged(inacc_tol) {
                        Status::SolvedInaccurate
                    } else {
                        Status::NumericalError
                    };
                    return Ok((st, steps));
                }
                return Err(e);
            }
            let phi0 = Self::merit(c, mu, 0.0);
            let mut alpha = (0.99 * c.max_step_primal(f64::INFINITY)).min(1.0);
            while alpha > 1e-12 && Self::merit(c, mu, alpha) > (1.0 - 0.01 * alpha).powi(2) * phi0 {
                alpha *= beta;
            }
            if std::env::var_os("NEWTON_TRACE").is_some() {
                eprintln!("   alpha {alpha:9.2e} phi0 {:9.2e} amax {:9.2e}", phi0.sqrt(), c.max_step_primal(f64::INFINITY));
            }
            if alpha > 1e-12 {
                c.take_step(alpha);
                idle = 0;
            } else {
                idle += 20;
            }
        }
    }
}

impl QpSolver for NewtonBackend {
    fn backend(&self) -> Backend {
        Backend::Newton
    }

    fn capabilities(&self) -> Capabilities {
        Capabilities {
            matrix_updates: true,
            warm_start: false,
            detects_infeasibility: false,
        }
    }

    fn update_q(&mut self, q: &[f64]) -> Result<(), SolverError> {
        self.core.update_q(q)
    }

    fn update_bounds(&mut self, l: &[f64], u: &[f64]) -> Result<(), SolverError> {
        self.core.update_bounds(l, u, NAME)
    }

    fn update_p_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.core.update_p_values(values)
    }

    fn update_a_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.core.update_a_values(values)
    }

    fn warm_start(&mut self, _z: &[f64], _y: &[f64]) -> Result<(), SolverError> {
        Err(SolverError::Unsupported {
            backend: NAME,
            operation: "warm start (the barrier method starts from its own interior point)",
        })
    }

    fn solve(&mut self) -> Result<SolveSummary, SolverError> {
        let start = Instant::now();
        let (status, iterations) = self.run(&start)?;
        let solve_time_s = start.elapsed().as_secs_f64();
        Ok(self
            .core
            .summary(status, iterations, self.setup_time_s, solve_time_s))
    }

    fn solution(&self) -> SolutionView<'_> {
        SolutionView {
            z: &self.core.z_out,
            y: &self.core.y_out,
        }
    }

    fn qp(&self) -> &Qp {
        &self.core.qp
    }
}
