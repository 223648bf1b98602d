//! The classical Newton backend (`newton`): a log-barrier method with damped
//! infeasible-start Newton steps.
//!
//! # Iteration
//! Each finite side of a non-equality row gets a slack variable:
//! `g_k z + s_k = h_k`, `s_k > 0`. For a barrier parameter μ > 0 the
//! centering problem is
//!
//! ```text
//! minimize ψ_μ(z, s) = ½zᵀPz + qᵀz − μ Σ_k log s_k   s.t.  Gz + s = h,  A_eq z = b
//! ```
//!
//! — a smooth problem with linear equality constraints only, which the
//! slacks make trivially satisfiable by an interior point. It is solved by
//! the **infeasible-start Newton method** (Boyd & Vandenberghe, §10.3 and
//! §11.3): no phase I and no strictly feasible start are needed to solve a
//! feasible problem (a phase I certifies an infeasible one, see below). With
//! multipliers ν of `Gz + s = h` and y of the equality rows, the residual is
//! `r = (Pz + q + Gᵀν + A_eqᵀy, ν − μ/s, Gz + s − h, A_eq z − b)`; the Newton
//! step solves its linearization. The barrier Hessian `μ/s²` is the only
//! iterate-dependent term (the reduced KKT matrix has weights `w = μ/s²`),
//! and the primal step `(Δz, Δs)` does not depend on ν: ν is only the
//! multiplier estimate `ν + Δν` of the Newton system. This is what keeps the
//! method classical: the weights come from the primal barrier alone, never
//! from the multipliers (`newton-pd` uses `λ/s` and a predictor–corrector).
//!
//! # Line search
//! The step starts from the largest `α ≤ 1` that keeps `s` strictly
//! positive, `step_fraction` (0.9) of the way to the boundary, and
//! backtracks by `backtrack` (0.5) until the Armijo condition
//! `φ(α) ≤ φ(0) + 0.01 α φ'(0)` holds for the merit
//! `φ = ψ_μ + ρ‖r_p‖₁` (an exact ℓ₁ penalty on the linear residuals,
//! `ρ ≥ 2 max|ν + Δν|`, never decreasing, so that the Newton step is a
//! descent direction). Once the point is primal feasible to `tol` the merit
//! is the barrier objective ψ_μ alone, as in the feasible barrier method.
//! Should the direction not be a descent direction of φ (an inaccurate KKT
//! solve), or φ fail to decrease, the search falls back on the residual
//! norm `‖r‖₂` of the infeasible-start method (sufficient decrease
//! `1 − 0.01α`). A full step makes the linear constraints hold exactly (up to
//! round-off) and they stay so.
//!
//! Why these choices: backtracking on `‖r‖₂` alone stalls on the hyperbolic
//! term `ν − μ/s` when slacks approach the boundary (hundreds of steps of
//! `α ≈ 0.01` on the condensed oscillating masses); the barrier merit does
//! not. Going 0.99 of the way to the boundary right after a μ reduction
//! leaves the active slacks at 1% of their value, far inside the wrong side
//! of the new centre `s ≈ μ/ν` (10% for `mu_factor = 0.1`), and costs
//! several recentering steps; 0.9 (at most down to the next centre) saves
//! about a third of the steps on the MPC samples.
//!
//! # Centering and μ
//! The Newton decrement `λ² = Δxᵀ∇²ψ_μΔx / μ = (ΔzᵀPΔz + μ Σ (Δs/s)²) / μ`
//! (the decrement of `ψ_μ/μ`, dimensionless) measures centrality. A centering
//! problem is solved when `λ²/2 ≤ centering_tol` (0.25) and the point is
//! feasible to `tol` or the step just taken was a full one; that step is
//! still taken and μ is then multiplied by `mu_factor` (0.1, i.e. Boyd &
//! Vandenberghe's t-multiplier 10). Requiring feasibility only up to a full
//! step (not to `tol`) matters on LP-like problems, where the KKT solve
//! cannot reduce the linear residuals below ~1e-6 at a large μ.
//!
//! # Start
//! z₀ and the equality multipliers are the regularized least-squares point
//! shared with `newton-pd` (see `ipm.rs`). The slacks are the residuals of
//! the bounds at z₀ where they are at least 1 (scaled units) and 1
//! elsewhere, so the rows z₀ satisfies start feasible. μ₀ is the value that
//! best centres this point (B&V §11.3.1): `argmin_μ ‖Pz₀ + q + A_eqᵀy₀ +
//! μGᵀ(1/s₀)‖₂`, at least 1e-2 (1 if that fit is not positive), and
//! `ν₀ = μ₀/s₀` so that the centering residual `ν − μ/s` starts at zero.
//!
//! # Stopping test
//! The same as `newton-pd` (see [`super::pdip`]), with ν in the role of λ:
//! relative primal and dual residuals, complementarity `sᵀν` (≈ `n_s μ` on
//! the central path, the classical barrier gap) and the primal–dual
//! objective gap below `tol`, and `ν ≥ 0`. `iterations` counts Newton steps
//! (KKT solves). At the step or time limit, or when the line search
//! stalls, the same test with `√tol` gives `solved_inaccurate`.
//!
//! # Infeasibility: phase I on failure
//! The infeasible-start method needs no phase I to solve a feasible
//! problem, and cannot tell an infeasible one from a hard one: its linear
//! residuals stop decreasing and the line search stalls. So when a solve
//! ends without a solution (a stall or a breakdown, with Newton steps and
//! time left), the backend solves the **phase-I problem** of the classical
//! method, the sum of infeasibilities
//! `min 1ᵀe s.t. l_i ≤ A_i z − e_i⁺ + e_i⁻ ≤ u_i, e ≥ 0` (Boyd &
//! Vandenberghe §11.4.1; one elastic per finite side, both for an equality
//! row), by the same barrier method, polished, on the rest of the budget.
//! Its optimal multipliers y of the rows satisfy `Aᵀy = 0` and
//! `σ(y) = Σ u_i y_i⁺ + Σ l_i y_i⁻ = −1ᵀe* < 0` exactly when the rows are
//! inconsistent: the Farkas certificate is then checked on the QP by the
//! test of `newton-pd` (right signs, `σ(y) < 0`,
//! `‖Aᵀy‖∞ ≤ ε·(−σ(y))` with ε = `infeasibility_tol`, 1e-8) and only then
//! reported as `primal_infeasible`, with the normalized certificate in `y`.
//! A feasible phase-I optimum (or a certificate that does not check) keeps
//! the original status. `iterations` counts the steps of both phases; the
//! phase-I LP is set up with the QP (and follows its updates), so the solve
//! allocates nothing.
//!
//! # Warm start
//! Not supported (the method starts from its own interior point):
//! `warm_start` returns [`SolverError::Unsupported`].

use std::time::Instant;

use crate::backend::{Backend, Capabilities, QpSolver};
use crate::error::SolverError;
use crate::polish::Polisher;
use crate::qp::Qp;
use crate::solution::{SolutionView, SolveSummary, Status};

use super::ipm::{Core, RowKind};
use super::kkt::KktMethod;
use super::phase_one::PhaseOne;
use super::settings::NewtonSettings;

const NAME: Backend = Backend::Newton;

/// Default limit on Newton steps (phase I included).
const MAX_ITER: usize = 500;
/// Armijo constant of the line search.
const ARMIJO: f64 = 0.01;
/// The penalty weight ρ is at least this multiple of the largest multiplier.
const RHO_MARGIN: f64 = 2.0;
/// Smallest step the line search tries.
const ALPHA_MIN: f64 = 1e-12;
/// Floor of the starting slacks (scaled units).
const SLACK_FLOOR: f64 = 1.0;
/// Floor of μ₀, and μ₀ when the centering fit is not positive.
const MU0_MIN: f64 = 1e-2;
const MU0_FALLBACK: f64 = 1.0;

/// `a < b`, false when either is NaN.
fn below(a: f64, b: f64) -> bool {
    a.partial_cmp(&b) == Some(std::cmp::Ordering::Less)
}

/// `a ≤ b`, false when either is NaN.
fn at_most(a: f64, b: f64) -> bool {
    matches!(
        a.partial_cmp(&b),
        Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
    )
}

/// The log-barrier backend set up on one QP.
pub struct NewtonBackend {
    core: Core,
    settings: NewtonSettings,
    /// The polishing workspace (`None` with polishing off).
    polisher: Option<Polisher>,
    /// The phase-I problem that certifies infeasibility (`None` without
    /// constraint rows, and in the phase-I solver itself).
    phase_one: Option<PhaseOne>,
    setup_time_s: f64,
}

impl NewtonBackend {
    /// Validates, equilibrates, assembles the KKT pattern, runs the symbolic
    /// factorization and allocates the whole workspace.
    pub fn setup(qp: &Qp, settings: NewtonSettings) -> Result<Self, SolverError> {
        Self::setup_inner(qp, settings, true)
    }

    /// The setup of the phase-I solver: the same, without a phase I of its own.
    pub(crate) fn setup_without_phase_one(
        qp: &Qp,
        settings: NewtonSettings,
    ) -> Result<Self, SolverError> {
        Self::setup_inner(qp, settings, false)
    }

    fn setup_inner(
        qp: &Qp,
        settings: NewtonSettings,
        phase_one: bool,
    ) -> Result<Self, SolverError> {
        let start = Instant::now();
        settings.validate()?;
        let core = Core::setup(qp, settings.equilibrate, settings.kkt)?;
        let polisher = if settings.common.polish {
            Some(Polisher::setup(qp)?)
        } else {
            None
        };
        let phase_one = if phase_one {
            PhaseOne::setup(qp, settings)?
        } else {
            None
        };
        Ok(Self {
            core,
            settings,
            polisher,
            phase_one,
            setup_time_s: start.elapsed().as_secs_f64(),
        })
    }

    /// Sets the iteration and time limits of the next solves (the phase-I
    /// solver runs on what is left of the budget of the QP's solve).
    pub(crate) fn set_budget(&mut self, max_iter: usize, time_limit: Option<f64>) {
        self.settings.common.max_iter = Some(max_iter.max(1));
        self.settings.common.time_limit = time_limit;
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
                RowKind::Lower | RowKind::Upper | RowKind::Range => {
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

    /// `φ(α) − φ(0)` for `φ = ½zᵀPz + qᵀz − μ Σ log s + ρ‖r_p‖₁` along the
    /// direction, evaluated as differences (no cancellation of large terms).
    fn merit_barrier(c: &Core, mu: f64, rho: f64, alpha: f64) -> f64 {
        let (mut dpd, mut gz) = (0.0, 0.0);
        for j in 0..c.n {
            dpd += c.dz[j] * c.pdz[j];
            gz += (c.pz[j] + c.q[j]) * c.dz[j];
        }
        let mut acc = alpha * gz + 0.5 * alpha * alpha * dpd;
        let mut pen = 0.0;
        for i in 0..c.m {
            match c.kind[i] {
                RowKind::Free => {}
                RowKind::Equality => {
                    pen += (c.rpu[i] + alpha * c.adz[i]).abs() - c.rpu[i].abs();
                }
                RowKind::Lower | RowKind::Upper | RowKind::Range => {
                    if c.has_u[i] {
                        acc -= mu * (alpha * c.dsu[i] / c.su[i]).ln_1p();
                        pen += (c.rpu[i] + alpha * (c.adz[i] + c.dsu[i])).abs() - c.rpu[i].abs();
                    }
                    if c.has_l[i] {
                        acc -= mu * (alpha * c.dsl[i] / c.sl[i]).ln_1p();
                        pen += (c.rpl[i] + alpha * (-c.adz[i] + c.dsl[i])).abs() - c.rpl[i].abs();
                    }
                }
            }
        }
        if rho > 0.0 {
            acc += rho * pen;
        }
        acc
    }

    /// The starting slacks and multipliers at the least-squares point z₀
    /// (already in `c.z`, `c.az`) and μ₀; see the module docs.
    fn start(c: &mut Core) -> f64 {
        if c.ns == 0 {
            return 0.0;
        }
        for i in 0..c.m {
            if c.has_u[i] {
                c.su[i] = (c.u[i] - c.az[i]).max(SLACK_FLOOR);
            }
            if c.has_l[i] {
                c.sl[i] = (c.az[i] - c.l[i]).max(SLACK_FLOOR);
            }
            if c.kind[i].is_inequality() {
                c.y[i] = 0.0;
            }
        }
        // μ₀ = argmin ‖g₀ + μ d‖₂ with g₀ = Pz₀ + q + A_eqᵀy₀ (r_d with the
        // inequality multipliers at zero) and d = Gᵀ(1/s₀).
        c.residuals();
        for i in 0..c.m {
            let mut v = 0.0;
            if c.has_u[i] {
                v += 1.0 / c.su[i];
            }
            if c.has_l[i] {
                v -= 1.0 / c.sl[i];
            }
            c.work_m[i] = v;
        }
        c.work_n.iter_mut().for_each(|v| *v = 0.0);
        c.a.tr_mul_add(&c.work_m, &mut c.work_n);
        let (mut num, mut den) = (0.0, 0.0);
        for j in 0..c.n {
            num -= c.rd[j] * c.work_n[j];
            den += c.work_n[j] * c.work_n[j];
        }
        let fit = if den > 0.0 { num / den } else { 0.0 };
        let mu0 = if fit.is_finite() && fit > 0.0 {
            fit.max(MU0_MIN)
        } else {
            MU0_FALLBACK
        };
        for i in 0..c.m {
            if c.has_u[i] {
                c.lu[i] = mu0 / c.su[i];
            }
            if c.has_l[i] {
                c.ll[i] = mu0 / c.sl[i];
            }
        }
        c.sync_y();
        mu0
    }

    /// The iterations; a breakdown (a failed factorization, a non-finite
    /// direction) ends them with the status `numerical_error`.
    fn run(&mut self, start: &Instant) -> (Status, usize) {
        let tol = self.settings.common.tol;
        let inacc_tol = tol.sqrt().max(tol);
        let max_iter = self.settings.common.max_iter_or(MAX_ITER);
        let time_limit = self.settings.common.time_limit;
        let verbose = self.settings.common.verbose;
        let (mu_factor, cent_tol, beta, tau) = (
            self.settings.mu_factor,
            self.settings.centering_tol,
            self.settings.backtrack,
            self.settings.step_fraction,
        );
        let c = &mut self.core;
        if let Err(e) = c.initial_point() {
            return (c.breakdown(&e, NAME, verbose), 0);
        }
        let mut mu = Self::start(c);
        let mut rho: f64 = 0.0;
        // Whether a full step (or primal feasibility to tol) has been reached.
        let mut reached = false;
        let mut steps = 0;
        let mut idle = 0;
        loop {
            c.residuals();
            let meas = c.measures();
            if meas.converged(tol) {
                c.unscale();
                return (Status::Solved, steps);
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
                return (status, steps);
            }
            let primal_feasible = meas.pres <= tol * meas.pnorm;
            let feasible = primal_feasible && meas.dres <= tol * meas.dnorm;
            // One damped Newton step on the centering problem for μ:
            // Δν = −(ν − μ/s) − w Δs with w = μ/s², Δs = −r_p − gΔz.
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
                    return (st, steps);
                }
                return (c.breakdown(&e, NAME, verbose), steps);
            }
            // Newton decrement, slope of the merit and penalty weight.
            let (mut dpd, mut gz) = (0.0, 0.0);
            for j in 0..c.n {
                dpd += c.dz[j] * c.pdz[j];
                gz += (c.pz[j] + c.q[j]) * c.dz[j];
            }
            // hs = Σ (Δs/s)², gs = Σ Δs/s, dpen = d/dα ‖r_p(α)‖₁ at 0⁺ along
            // the computed direction, mult = largest |multiplier + step|.
            let (mut hs, mut gs, mut dpen, mut mult) = (0.0, 0.0, 0.0, 0.0f64);
            let dabs = |r: f64, d: f64| if r == 0.0 { d.abs() } else { d * r.signum() };
            for i in 0..c.m {
                match c.kind[i] {
                    RowKind::Free => {}
                    RowKind::Equality => {
                        dpen += dabs(c.rpu[i], c.adz[i]);
                        mult = mult.max((c.y[i] + c.dy[i]).abs());
                    }
                    RowKind::Lower | RowKind::Upper | RowKind::Range => {
                        if c.has_u[i] {
                            let r = c.dsu[i] / c.su[i];
                            hs += r * r;
                            gs += r;
                            dpen += dabs(c.rpu[i], c.adz[i] + c.dsu[i]);
                            mult = mult.max((c.lu[i] + c.dlu[i]).abs());
                        }
                        if c.has_l[i] {
                            let r = c.dsl[i] / c.sl[i];
                            hs += r * r;
                            gs += r;
                            dpen += dabs(c.rpl[i], -c.adz[i] + c.dsl[i]);
                            mult = mult.max((c.ll[i] + c.dll[i]).abs());
                        }
                    }
                }
            }
            let dec = if c.ns > 0 && mu > 0.0 {
                (dpd + mu * hs) / mu
            } else {
                0.0
            };
            if mult.is_finite() {
                rho = rho.max(RHO_MARGIN * mult);
            }
            // After the first full step (or once primal feasible) the linear
            // constraints hold up to round-off and the error of the KKT
            // solve, which every later step corrects: the merit is the
            // barrier objective alone, as in the feasible method.
            reached |= primal_feasible;
            // Armijo on φ with the penalty weight `pen`; None when the
            // direction is not a descent direction of φ or φ does not decrease.
            let a0 = (tau * c.max_step_primal(f64::INFINITY)).min(1.0);
            let search = |c: &Core, pen: f64| -> Option<f64> {
                let slope = gz - mu * gs + pen * dpen;
                if !below(slope, 0.0) {
                    return None;
                }
                let mut alpha = a0;
                while alpha > ALPHA_MIN
                    && !at_most(
                        Self::merit_barrier(c, mu, pen, alpha),
                        ARMIJO * alpha * slope,
                    )
                {
                    alpha *= beta;
                }
                (alpha > ALPHA_MIN).then_some(alpha)
            };
            // The barrier objective alone once feasible; the penalty merit
            // when that fails (the residual of an inaccurate KKT solve).
            let mut found = if reached { search(c, 0.0) } else { None };
            if found.is_none() && rho > 0.0 {
                found = search(c, rho);
            }
            let fallback = found.is_none();
            let mut alpha = found.unwrap_or(a0);
            if fallback {
                // The infeasible-start residual-norm search.
                alpha = a0;
                let phi0 = Self::merit(c, mu, 0.0);
                while alpha > ALPHA_MIN
                    && !at_most(
                        Self::merit(c, mu, alpha),
                        (1.0 - ARMIJO * alpha).powi(2) * phi0,
                    )
                {
                    alpha *= beta;
                }
            }
            // Centred: small decrement, and the point is feasible or this
            // full step makes it so (up to round-off).
            let centered = c.ns > 0 && 0.5 * dec <= cent_tol && (feasible || alpha == 1.0);
            if verbose {
                eprintln!(
                    "{NAME} {steps:4} mu {mu:9.2e} pres {:9.2e}/{:9.2e} dres {:9.2e}/{:9.2e} comp {:9.2e} fp {:14.7e} dec {dec:9.2e} alpha {alpha:9.2e} kkt {:8.1e}{}{}",
                    meas.pres, meas.pnorm, meas.dres, meas.dnorm, meas.comp, meas.fp, c.last_kkt_residual,
                    if fallback { " r" } else { "" },
                    if centered { " centred" } else { "" }
                );
            }
            reached |= alpha == 1.0;
            if alpha > ALPHA_MIN {
                c.take_step(alpha);
                idle = 0;
            } else {
                idle += 20;
            }
            if centered {
                mu *= mu_factor;
            }
        }
    }
}

impl QpSolver for NewtonBackend {
    fn backend(&self) -> Backend {
        Backend::Newton
    }

    fn capabilities(&self) -> Capabilities {
        NAME.capabilities()
    }

    fn update_q(&mut self, q: &[f64]) -> Result<(), SolverError> {
        self.core.update_q(q)
    }

    fn update_bounds(&mut self, l: &[f64], u: &[f64]) -> Result<(), SolverError> {
        self.core.update_bounds(l, u, NAME)?;
        match self.phase_one.as_mut() {
            Some(p1) => p1.update_bounds(l, u),
            None => Ok(()),
        }
    }

    fn update_p_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.core.update_p_values(values)
    }

    fn update_a_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.core.update_a_values(values)?;
        match self.phase_one.as_mut() {
            Some(p1) => p1.update_a_values(values),
            None => Ok(()),
        }
    }

    fn warm_start(&mut self, _z: &[f64], _y: &[f64]) -> Result<(), SolverError> {
        Err(SolverError::Unsupported {
            backend: NAME,
            operation: "warm start (the barrier method starts from its own interior point)",
        })
    }

    fn solve(&mut self) -> Result<SolveSummary, SolverError> {
        let start = Instant::now();
        let (mut status, mut iterations) = self.run(&start);
        let budget = self
            .settings
            .common
            .max_iter_or(MAX_ITER)
            .saturating_sub(iterations);
        let time_left = self
            .settings
            .common
            .time_limit
            .map(|t| t - start.elapsed().as_secs_f64());
        let has_time = time_left.is_none_or(|t| t > 0.0);
        if !status.has_solution() && budget > 0 && has_time {
            // Phase I: is the QP infeasible? Only its checked certificate says so.
            if let Some(p1) = self.phase_one.as_mut() {
                let (candidate, steps) = p1.solve(budget, time_left);
                iterations += steps;
                if self.settings.common.verbose {
                    eprintln!(
                        "{NAME}: phase I after {status}: {steps} steps, {}",
                        if candidate.is_some() {
                            "solved"
                        } else {
                            "not solved"
                        }
                    );
                }
                if let Some(y) = candidate {
                    if self
                        .core
                        .primal_certificate_of(y, self.settings.infeasibility_tol)
                    {
                        status = Status::PrimalInfeasible;
                    }
                }
            }
        }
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
