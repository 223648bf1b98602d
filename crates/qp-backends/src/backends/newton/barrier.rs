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
    x: Exp,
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
            x: Exp::read(),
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
        let (mu_factor, beta) = (self.settings.mu_factor, self.settings.backtrack);
        let x = self.x;
        let mu_factor = if x.muf > 0.0 { x.muf } else { mu_factor };
        let trace = self.settings.common.verbose || x.trace;
        let c = &mut self.core;
        c.initial_point()?;
        let mut mu = Self::start(c, &x);
        let mut rho: f64 = 0.0;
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
            let feasible = meas.pres <= tol * meas.pnorm && meas.dres <= tol * meas.dnorm;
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
            // Newton decrement λ² = Δxᵀ∇²ψΔx / μ, slope of the merit, and
            // the penalty weight.
            let mut dpd = 0.0;
            let mut gz = 0.0;
            for j in 0..c.n {
                dpd += c.dz[j] * c.pdz[j];
                gz += (c.pz[j] + c.q[j]) * c.dz[j];
            }
            // hs = Σ (Δs/s)², gs = Σ Δs/s, dpen = d/dα ‖r_p(α)‖₁ at 0⁺
            // along the computed direction.
            let (mut hs, mut gs, mut dpen, mut mult): (f64, f64, f64, f64) = (0.0, 0.0, 0.0, 0.0);
            let dabs = |r: f64, d: f64| if r == 0.0 { d.abs() } else { d * r.signum() };
            for i in 0..c.m {
                match c.kind[i] {
                    RowKind::Free => {}
                    RowKind::Equality => {
                        dpen += dabs(c.rpu[i], c.adz[i]);
                        mult = mult.max((c.y[i] + c.dy[i]).abs());
                    }
                    RowKind::Inequality => {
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
            let dec = (dpd + mu * hs) / mu.max(f64::MIN_POSITIVE);
            rho = rho.max(x.rho_margin * mult + 1e-12);
            // Once feasible, the linear constraints hold up to round-off and
            // the merit is the barrier objective alone.
            let pen = if meas.pres <= tol * meas.pnorm { 0.0 } else { rho };
            let slope = gz - mu * gs + pen * dpen;
            let amax = c.max_step_primal(f64::INFINITY);
            let mut alpha = (x.frac * amax).min(1.0);
            let mut used_r = false;
            let a0 = alpha;
            if x.ls == 1 && slope < 0.0 {
                while alpha > 1e-12 && Self::merit_psi(c, mu, pen, alpha) > x.armijo * alpha * slope {
                    alpha *= beta;
                }
            }
            if x.ls != 1 || slope >= 0.0 || alpha <= 1e-12 {
                alpha = a0;
                used_r = true;
                let phi0 = Self::merit(c, mu, 0.0);
                while alpha > 1e-12 && Self::merit(c, mu, alpha) > (1.0 - 0.01 * alpha).powi(2) * phi0 {
                    alpha *= beta;
                }
            }
            // Centred: small decrement, and the point is feasible or this
            // (full) step makes it so up to round-off.
            let centered = 0.5 * dec <= x.eps_inner && (feasible || alpha == 1.0);
            if trace {
                eprintln!(
                    "{NAME} {steps:4} mu {mu:9.2e} pres {:9.2e}/{:9.2e} dres {:9.2e}/{:9.2e} comp {:9.2e} fp {:14.7e} dec {dec:9.2e} amax {amax:9.2e} alpha {alpha:9.2e} rho {rho:9.2e} slope {slope:9.2e} kkt {:8.1e} {}{}",
                    meas.pres, meas.pnorm, meas.dres, meas.dnorm, meas.comp, meas.fp, c.last_kkt_residual,
                    if centered { "C" } else { "" }, if used_r { "R" } else { "" }
                );
            }
            if alpha > 1e-12 {
                c.take_step(alpha);
                idle = 0;
            } else {
                idle += 20;
            }
            if centered && c.ns > 0 {
                mu *= mu_factor;
            }
        }
    }

    /// φ(α) − φ(0) for φ = ½zᵀPz + qᵀz − μ Σ log s + ρ‖r_p‖₁ along the direction.
    fn merit_psi(c: &Core, mu: f64, rho: f64, alpha: f64) -> f64 {
        let mut dpd = 0.0;
        let mut gz = 0.0;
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
                RowKind::Inequality => {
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
        acc + rho * pen
    }

    /// The starting slacks, multipliers and barrier parameter.
    fn start(c: &mut Core, x: &Exp) -> f64 {
        if c.ns == 0 {
            return 0.0;
        }
        if x.start == 1 {
            for i in 0..c.m {
                if c.has_u[i] {
                    c.su[i] = (c.u[i] - c.az[i]).max(x.delta);
                }
                if c.has_l[i] {
                    c.sl[i] = (c.az[i] - c.l[i]).max(x.delta);
                }
            }
        }
        let mu0 = match x.mu0 {
            0 => c.mu(),
            1 => {
                // B&V §11.3.1: the μ that best centres z₀, min ‖Pz+q+A_eqᵀy + μGᵀ(1/s)‖.
                for i in 0..c.m {
                    if c.kind[i] == RowKind::Inequality {
                        c.y[i] = 0.0;
                    }
                }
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
                let m = if den > 0.0 { num / den } else { 0.0 };
                if x.trace {
                    eprintln!("mu fit {m:e} dm {:e}", c.mu());
                }
                if m.is_finite() && m > 0.0 { m.max(x.mu_min) } else { x.mu_min.max(1.0) }
            }
            _ => x.mu_fixed,
        };
        if x.nu0 == 1 {
            for i in 0..c.m {
                if c.has_u[i] {
                    c.lu[i] = mu0 / c.su[i];
                }
                if c.has_l[i] {
                    c.ll[i] = mu0 / c.sl[i];
                }
            }
        }
        c.sync_y();
        mu0
    }
}

#[derive(Clone, Copy)]
struct Exp {
    trace: bool,
    start: u32,
    delta: f64,
    mu0: u32,
    mu_min: f64,
    mu_fixed: f64,
    nu0: u32,
    ls: u32,
    frac: f64,
    armijo: f64,
    eps_inner: f64,
    rho_margin: f64,
    muf: f64,
}

fn envf(k: &str, d: f64) -> f64 {
    std::env::var(k).ok().and_then(|v| v.parse().ok()).unwrap_or(d)
}

impl Exp {
    fn read() -> Self {
        Self {
            trace: std::env::var_os("NEWTON_TRACE").is_some(),
            start: envf("NB_START", 1.0) as u32,
            delta: envf("NB_DELTA", 1.0),
            mu0: envf("NB_MU0", 1.0) as u32,
            mu_min: envf("NB_MUMIN", 1e-2),
            mu_fixed: envf("NB_MUFIX", 1.0),
            nu0: envf("NB_NU0", 1.0) as u32,
            ls: envf("NB_LS", 1.0) as u32,
            frac: envf("NB_FRAC", 0.99),
            armijo: envf("NB_ARMIJO", 0.01),
            eps_inner: envf("NB_EPS", 0.25),
            rho_margin: envf("NB_RHO", 2.0),
            muf: envf("NB_MUF", 0.0),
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
