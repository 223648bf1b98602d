//! The improved Newton backend (`newton-pd`): a primal–dual interior-point
//! method with Mehrotra's predictor–corrector.
//!
//! # Iteration
//! On the equilibrated problem, with slacks `s > 0` and multipliers `λ > 0`
//! for every finite side (`g_k z + s_k = h_k`) and free multipliers for the
//! equality rows, each iteration
//! 1. forms the residuals `r_d = Pz + q + Aᵀy`, `r_p = Gz + s − h`,
//!    `r_eq = A_eq z − b` and `μ = sᵀλ / n_s`;
//! 2. factors the reduced KKT matrix once with the weights `w = λ/s`;
//! 3. **predictor**: solves for the affine direction (complementarity target
//!    0), takes the largest steps `α_p`, `α_d` to the boundary and
//!    `μ_aff = (s + α_p Δs)ᵀ(λ + α_d Δλ)/n_s`; centering `σ = (μ_aff/μ)³`;
//! 4. **corrector**: solves again with the same factorization for the target
//!    `s∘λ + Δs_aff∘Δλ_aff − σμ` (Mehrotra's second-order term);
//! 5. steps `α = min(1, τ·α_max)` (fraction to the boundary, τ = 0.99 by
//!    default; one α for primal and dual, as the QP couples them).
//!
//! Equality rows enter the KKT system directly (no slack).
//!
//! # Stopping test
//! In the units of the original problem: `‖r_p‖∞ ≤ tol·(1 + ‖Az‖∞)`,
//! `‖r_d‖∞ ≤ tol·(1 + max(‖Pz‖∞, ‖q‖∞, ‖Aᵀy‖∞))`, `sᵀλ ≤ tol·max(1, |f|)`
//! and `|f_primal − f_dual| ≤ tol·max(1, min(|f_p|, |f_d|))`. At the
//! iteration or time limit, or when the step stalls, the same test with
//! `√tol` gives `solved_inaccurate`.
//!
//! # Infeasibility
//! Diverging multipliers (or primal iterates) with a checked certificate,
//! tested every iteration on the iterate and on the last direction:
//! * **primal infeasible** when a vector `y` (the multipliers or their step)
//!   has the right signs (`y_i > 0` only on a finite upper side, `y_i < 0`
//!   only on a finite lower side), support function
//!   `σ(y) = Σ u_i y_i⁺ − Σ l_i y_i⁻ < 0` and `‖Aᵀy‖∞ ≤ ε·(−σ(y))`. For any
//!   z with `l ≤ Az ≤ u`, `yᵀAz ≤ σ(y)`, so such a z would need
//!   `‖z‖₁ ≥ 1/ε`. The normalized certificate is returned in `y`.
//! * **dual infeasible** (unbounded below) when a vector `x` (the iterate or
//!   its step) has `qᵀx < 0`, `‖Px‖∞ ≤ ε·(−qᵀx)` and `Ax` in the recession
//!   cone of the bounds to within `ε·(−qᵀx)`. The normalized ray is
//!   returned in `z`.
//!
//! ε is `infeasibility_tol` (default 1e-8). The test is the certificate
//! itself, so a reported infeasibility is never a guess; a problem whose
//! certificate is not reached in `max_iter` ends with `max_iterations`.
//!
//! # Warm start
//! Not supported (an interior-point method starts from its own interior
//! point): `warm_start` returns [`SolverError::Unsupported`].

use std::time::Instant;

use crate::backend::{Backend, Capabilities, QpSolver};
use crate::error::SolverError;
use crate::polish::Polisher;
use crate::qp::Qp;
use crate::solution::{SolutionView, SolveSummary, Status};

use super::ipm::{Core, Which};
use super::kkt::KktMethod;
use super::settings::NewtonPdSettings;

const NAME: Backend = Backend::NewtonPd;

/// The primal–dual interior-point backend set up on one QP.
pub struct NewtonPdBackend {
    core: Core,
    settings: NewtonPdSettings,
    /// Affine-step slack and multiplier directions (kept for the corrector).
    aff_su: Vec<f64>,
    aff_sl: Vec<f64>,
    aff_lu: Vec<f64>,
    aff_ll: Vec<f64>,
    /// The polishing workspace (`None` with polishing off).
    polisher: Option<Polisher>,
    setup_time_s: f64,
}

impl NewtonPdBackend {
    /// Validates, equilibrates, assembles the KKT pattern, runs the symbolic
    /// factorization and allocates the whole workspace.
    pub fn setup(qp: &Qp, settings: NewtonPdSettings) -> Result<Self, SolverError> {
        let start = Instant::now();
        settings.validate()?;
        let core = Core::setup(qp, settings.equilibrate, settings.kkt)?;
        let polisher = if settings.common.polish {
            Some(Polisher::setup(qp)?)
        } else {
            None
        };
        let m = core.m;
        Ok(Self {
            core,
            settings,
            aff_su: vec![0.0; m],
            aff_sl: vec![0.0; m],
            aff_lu: vec![0.0; m],
            aff_ll: vec![0.0; m],
            polisher,
            setup_time_s: start.elapsed().as_secs_f64(),
        })
    }

    /// Which KKT factorization the setup chose.
    pub fn kkt_method(&self) -> KktMethod {
        self.core.kkt.method()
    }

    /// The iterations; a breakdown (a failed factorization, a non-finite
    /// direction) ends them with the status `numerical_error`.
    fn run(&mut self, start: &Instant) -> (Status, usize) {
        let tol = self.settings.common.tol;
        let inacc_tol = tol.sqrt().max(tol);
        let eps_inf = self.settings.infeasibility_tol;
        let tau = self.settings.step_fraction;
        let max_iter = self.settings.common.max_iter_or(100);
        let time_limit = self.settings.common.time_limit;
        let verbose = self.settings.common.verbose;
        let c = &mut self.core;
        if let Err(e) = c.initial_point() {
            return (c.breakdown(&e, NAME, verbose), 0);
        }
        let mut iter = 0;
        let mut stalls = 0;
        let mut last_alpha = 1.0;
        loop {
            c.residuals();
            let meas = c.measures();
            if meas.converged(tol) {
                c.unscale();
                return (Status::Solved, iter);
            }
            if iter > 0 {
                if c.primal_certificate(Which::Iterate, eps_inf)
                    || c.primal_certificate(Which::Direction, eps_inf)
                {
                    c.unscale_z();
                    return (Status::PrimalInfeasible, iter);
                }
                if c.dual_certificate(Which::Iterate, eps_inf)
                    || c.dual_certificate(Which::Direction, eps_inf)
                {
                    return (Status::DualInfeasible, iter);
                }
            }
            let limit = if iter >= max_iter {
                Some(Status::MaxIterations)
            } else if time_limit.is_some_and(|t| start.elapsed().as_secs_f64() >= t) {
                Some(Status::TimeLimit)
            } else if stalls >= 5 {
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
                return (status, iter);
            }
            iter += 1;
            let mu = c.mu();
            // Weights and factorization.
            for i in 0..c.m {
                if c.has_u[i] {
                    c.wu[i] = c.lu[i] / c.su[i];
                }
                if c.has_l[i] {
                    c.wl[i] = c.ll[i] / c.sl[i];
                }
            }
            if let Err(e) = c.factor() {
                if verbose {
                    eprintln!("{NAME} {iter:3} factorization failed: {e}");
                }
                if stalls > 0 || iter > 1 {
                    c.unscale();
                    let st = if meas.converged(inacc_tol) {
                        Status::SolvedInaccurate
                    } else {
                        Status::NumericalError
                    };
                    return (st, iter);
                }
                return (c.breakdown(&e, NAME, verbose), iter);
            }
            // Predictor: β = (−sλ + λ r_p)/s = λ (r_p/s − 1).
            for i in 0..c.m {
                if c.has_u[i] {
                    c.bu[i] = c.lu[i] * (c.rpu[i] / c.su[i] - 1.0);
                }
                if c.has_l[i] {
                    c.bl[i] = c.ll[i] * (c.rpl[i] / c.sl[i] - 1.0);
                }
            }
            if let Err(e) = c.direction() {
                return (c.breakdown(&e, NAME, verbose), iter);
            }
            if c.ns > 0 {
                let ap = c.max_step_primal(1.0);
                let ad = c.max_step_dual(1.0);
                let mut mu_aff = 0.0;
                for i in 0..c.m {
                    if c.has_u[i] {
                        mu_aff += (c.su[i] + ap * c.dsu[i]) * (c.lu[i] + ad * c.dlu[i]);
                    }
                    if c.has_l[i] {
                        mu_aff += (c.sl[i] + ap * c.dsl[i]) * (c.ll[i] + ad * c.dll[i]);
                    }
                }
                mu_aff /= c.ns as f64;
                let mut sigma = if mu > 0.0 {
                    (mu_aff / mu).clamp(0.0, 1.0).powi(3)
                } else {
                    0.0
                };
                // Safeguard: after a short step, re-center more strongly.
                if last_alpha < 0.1 {
                    sigma = sigma.max(0.5);
                }
                self.aff_su.copy_from_slice(&c.dsu);
                self.aff_sl.copy_from_slice(&c.dsl);
                self.aff_lu.copy_from_slice(&c.dlu);
                self.aff_ll.copy_from_slice(&c.dll);
                // Corrector: r_c = sλ + Δs_aff Δλ_aff − σμ, β = (−r_c + λ r_p)/s.
                let smu = sigma * mu;
                for i in 0..c.m {
                    if c.has_u[i] {
                        let rc = c.su[i] * c.lu[i] + self.aff_su[i] * self.aff_lu[i] - smu;
                        c.bu[i] = (-rc + c.lu[i] * c.rpu[i]) / c.su[i];
                    }
                    if c.has_l[i] {
                        let rc = c.sl[i] * c.ll[i] + self.aff_sl[i] * self.aff_ll[i] - smu;
                        c.bl[i] = (-rc + c.ll[i] * c.rpl[i]) / c.sl[i];
                    }
                }
                if let Err(e) = c.direction() {
                    return (c.breakdown(&e, NAME, verbose), iter);
                }
            }
            let amax = c
                .max_step_primal(f64::INFINITY)
                .min(c.max_step_dual(f64::INFINITY));
            let alpha = (tau * amax).min(1.0);
            if verbose {
                eprintln!(
                    "{NAME} {iter:3} pres {:9.2e}/{:9.2e} dres {:9.2e}/{:9.2e} comp {:9.2e} fp {:14.7e} fd {:14.7e} mu {:9.2e} alpha {:9.2e} kkt {:9.2e}",
                    meas.pres, meas.pnorm, meas.dres, meas.dnorm, meas.comp, meas.fp, meas.fd, mu, alpha, c.last_kkt_residual
                );
            }
            if alpha.is_nan() || alpha <= 1e-10 {
                stalls += 1;
            } else {
                stalls = 0;
            }
            c.take_step(alpha);
            last_alpha = alpha;
        }
    }
}

impl QpSolver for NewtonPdBackend {
    fn backend(&self) -> Backend {
        Backend::NewtonPd
    }

    fn capabilities(&self) -> Capabilities {
        NAME.capabilities()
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
            operation: "warm start (the primal-dual interior-point method starts from its own interior point)",
        })
    }

    fn solve(&mut self) -> Result<SolveSummary, SolverError> {
        let start = Instant::now();
        let (status, iterations) = self.run(&start);
        let common = self.settings.common;
        let (status, polished) = self.core.polish(
            self.polisher.as_mut(),
            status,
            common.tol,
            common.verbose,
            NAME,
        );
        let solve_time_s = start.elapsed().as_secs_f64();
        let mut summary = self
            .core
            .summary(status, iterations, self.setup_time_s, solve_time_s);
        summary.polished = polished;
        Ok(summary)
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
