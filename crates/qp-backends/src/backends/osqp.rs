//! The OSQP backend: the operator-splitting (ADMM) QP solver, through the
//! `osqp` crate (the C library OSQP 0.6, built with CMake; cargo feature `osqp`).
//!
//! # Method
//! OSQP solves exactly our standard form, `min ½zᵀPz + qᵀz` s.t. `l ≤ Az ≤ u`
//! (the constant `c` is added back by this crate), by ADMM on the splitting
//! `Az = w`, `w ∈ [l, u]`. Each iteration solves one quasi-definite linear
//! system with the matrix `[P + σI, Aᵀ; A, −diag(ρ)⁻¹]`, factored once by
//! QDLDL at setup (and again when ρ is adapted or matrix values change),
//! then projects onto the box and updates the multipliers `y`.
//!
//! # Stopping test
//! Every `check_termination` iterations OSQP stops when, unscaled,
//! `‖Az − w‖∞ ≤ ε_abs + ε_rel·max(‖Az‖∞, ‖w‖∞)` and
//! `‖Pz + q + Aᵀy‖∞ ≤ ε_abs + ε_rel·max(‖Pz‖∞, ‖Aᵀy‖∞, ‖q‖∞)`, with
//! `ε_abs = ε_rel = tol` here. With `polish` on, a solved ADMM point is then
//! refined by one equality-constrained solve on the guessed active set
//! (regularized by `δ`, a few iterative-refinement steps); OSQP keeps the
//! polished point only when its residuals are smaller. Primal (dual)
//! infeasibility is declared from the iterate differences `δy` (`δz`) with
//! the tolerances `eps_prim_inf` (`eps_dual_inf`).
//!
//! # Mapping
//! * Bounds: an infinite side by the rule of [`crate::rows`] (`|b| ≥ 10²⁰`,
//!   `±∞` included) becomes `±OSQP_INFTY = ±10³⁰`, OSQP's own infinity (its
//!   infeasibility test would multiply a true `∞` by zero); a finite side is
//!   passed unchanged. OSQP treats any bound beyond `±10²⁶` (`OSQP_INFTY ×
//!   MIN_SCALING`) as infinite when it classifies rows, so with every finite
//!   side below 10²⁰ it classifies them as the rest of the engine does.
//! * Settings: `tol` → `eps_abs = eps_rel = tol`; `max_iter` → OSQP's
//!   `max_iter` (default 4000, OSQP's own, and 100 000 at `tol ≤ 1e-6`,
//!   where ADMM needs tens of thousands of iterations on ill-conditioned
//!   MPC problems: see [`TIGHT_MAX_ITER`]); `time_limit` → OSQP's
//!   `time_limit` (on the first solve OSQP counts its setup time against
//!   it); `verbose`, `polish` (on by default) → the same OSQP switches. See
//!   [`OsqpSettings`] for the rest.
//!
//! # Tight tolerances
//! With polishing on (the default) and the iteration limit above, `tol =
//! 1e-9` reaches every shared sample to 1e-6 relative cost (the reference
//! test). ρ adaptation stays as it is (every 25 iterations, a new ρ taken
//! when it differs by a factor 5, [`OsqpSettings::adaptive_rho_tolerance`]):
//! measured on the built-in problems at 1e-7 and 1e-9, an interval of 50 or
//! 100 saves only 7–9 % of the iterations, and a factor 2 makes the
//! condensed AFTI-16 stall at the limit.
//! * Statuses: solved, solved inaccurate, iteration and time limit map to
//!   the same [`Status`]; primal / dual infeasible (accurate or inaccurate)
//!   to [`Status::PrimalInfeasible`] / [`Status::DualInfeasible`]; OSQP's
//!   "non convex" to [`SolverError::NonConvex`] (from `setup` when the KKT
//!   factorization shows it, from `solve` when the iterates diverge); a
//!   failure inside OSQP during a solve (a refactorization after a ρ
//!   update, or a solve after an update that failed there) to
//!   [`Status::NumericalError`]. The raw OSQP status is kept in
//!   [`OsqpInfo`].
//! * Duals: `y` as OSQP gives it, which is the trait's convention
//!   (`Pz + q + Aᵀy = 0`, positive where the upper bound binds).
//! * Solution after an infeasible status: OSQP returns no point; `z` and `y`
//!   are NaN except for the certificate: `y = δy` after primal
//!   infeasibility, `z = δz` after dual infeasibility.
//! * Times and iterations are OSQP's own (`info.iter`, `info.solve_time +
//!   info.polish_time`); residuals are this crate's ([`Qp::residuals_with`]).
//!
//! # Updates and warm start
//! `update_q`, `update_bounds`, `update_p_values`, `update_a_values` go
//! through OSQP's update calls: no new setup. OSQP keeps the scaling
//! computed at setup, so an updated problem is not bit-for-bit the same as a
//! fresh setup (the solutions agree to the tolerance). With
//! [`OsqpSettings::warm_start`] on (OSQP's default), each solve starts from
//! the previous iterate; [`QpSolver::warm_start`] replaces that point
//! (OSQP sets `w = Az`).
//!
//! # Safety net
//! Everything is validated before it reaches C: the [`Qp`] invariants, the
//! settings, vector lengths and finiteness, and the frozen pattern (matrix
//! updates pass the setup pattern). The `osqp` crate still `panic!`s when
//! the C library reports an internal failure (e.g. a zero pivot when
//! refactoring after a ρ or matrix update); those calls run under
//! [`std::panic::catch_unwind`] (sound here: the panic is raised in Rust
//! after the C call returned, and the workspace stays a valid allocation)
//! and come back as an error or a `numerical_error` status. The panic
//! message still reaches the panic hook (stderr by default).
//!
//! # Threads
//! `osqp::Problem` is `Send` (the crate asserts it: the workspace is owned
//! C memory with no thread affinity), so no `unsafe` is needed here.

use std::borrow::Cow;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::{Duration, Instant};

use crate::backend::{Backend, Capabilities, QpSolver};
use crate::error::{QpError, SolverError};
use crate::qp::Qp;
use crate::rows::is_finite_bound;
use crate::settings::CommonSettings;
use crate::solution::{SolutionView, SolveSummary, Status};

/// The `osqp` crate this backend wraps, re-exported so that benchmarks and
/// cross-checks can call it directly with the same version.
pub use ::osqp as osqp_crate;

/// OSQP's infinity (`OSQP_INFTY` in its `constants.h`): an infinite side
/// (the rule of [`crate::rows`]) reaches the library as `±OSQP_INFTY`.
pub const OSQP_INFTY: f64 = 1e30;

/// OSQP's default iteration limit (`MAX_ITER` in its `constants.h`), the
/// default here for `tol` above [`TIGHT_TOL`].
pub const OSQP_DEFAULT_MAX_ITER: usize = 4000;

/// From this `tol` down, a tight tolerance for a first-order method: the
/// default iteration limit is [`TIGHT_MAX_ITER`].
pub const TIGHT_TOL: f64 = 1e-6;

/// The default iteration limit at `tol ≤` [`TIGHT_TOL`]. At `tol = 1e-9`
/// the built-in MPC problems of the bench suites take up to ~8 000 ADMM
/// iterations on the sparse form and ~40 000 on the condensed AFTI-16 at
/// N = 40; OSQP's 4 000 stopped every AFTI-16 solve at `max_iterations`.
pub const TIGHT_MAX_ITER: usize = 100_000;

/// The largest integer setting passed to OSQP (its `c_int` may be 32 bits).
const MAX_INT_SETTING: usize = i32::MAX as usize;

/// Settings of the OSQP backend. Defaults are OSQP's, except the ρ
/// adaptation interval (fixed, for reproducible iteration counts) and the
/// infeasibility tolerances (tied to `tol`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OsqpSettings {
    /// The shared block: `tol` sets `eps_abs = eps_rel = tol`; `max_iter`
    /// defaults to [`OsqpSettings::default_max_iter`] ([`OSQP_DEFAULT_MAX_ITER`],
    /// [`TIGHT_MAX_ITER`] at `tol ≤ 1e-6`); `time_limit`, `verbose`, `polish`
    /// (on by default) map to OSQP's switches of the same names.
    pub common: CommonSettings,
    /// Initial ADMM step ρ (OSQP default 0.1); positive, finite.
    pub rho: f64,
    /// Primal regularization σ (OSQP default 1e-6); positive, finite.
    pub sigma: f64,
    /// Over-relaxation α (OSQP default 1.6); in (0, 2).
    pub alpha: f64,
    /// Adapt ρ from the residual ratio during the solve (OSQP default: on).
    pub adaptive_rho: bool,
    /// Iterations between ρ adaptations. `None` is OSQP's automatic rule (a
    /// fraction of the measured setup time, so iteration counts vary from
    /// run to run); the default `Some(25)` (one termination check) is
    /// reproducible. Must be at least 1 when set.
    pub adaptive_rho_interval: Option<usize>,
    /// ρ is changed only when the new estimate is at least this factor
    /// larger or smaller than the current one (OSQP's default 5); above 1.
    pub adaptive_rho_tolerance: f64,
    /// Ruiz scaling iterations (OSQP default 10); 0 turns scaling off.
    pub scaling: usize,
    /// Primal infeasibility tolerance; `None` takes
    /// [`OsqpSettings::default_eps_inf`]: `tol` clamped to `[1e-10, 1e-4]`
    /// (OSQP's own default is 1e-4), so the one `tol` knob sets every test;
    /// infeasibility is still detected at `tol` 1e-6 to 1e-9 (see the tests).
    pub eps_prim_inf: Option<f64>,
    /// Dual infeasibility tolerance; `None` takes the same default as
    /// `eps_prim_inf`.
    pub eps_dual_inf: Option<f64>,
    /// Polishing regularization δ (OSQP default 1e-6); positive, finite.
    pub delta: f64,
    /// Iterative-refinement steps of polishing (OSQP default 3).
    pub polish_refine_iter: usize,
    /// Iterations between termination checks (OSQP default 25); at least 1.
    pub check_termination: usize,
    /// Start each solve from the previous iterate (OSQP default: on). When
    /// off, each solve starts from zero unless [`QpSolver::warm_start`] was
    /// called since the last solve.
    pub warm_start: bool,
}

impl Default for OsqpSettings {
    fn default() -> Self {
        Self {
            common: CommonSettings::default(),
            rho: 0.1,
            sigma: 1e-6,
            alpha: 1.6,
            adaptive_rho: true,
            adaptive_rho_interval: Some(25),
            adaptive_rho_tolerance: 5.0,
            scaling: 10,
            eps_prim_inf: None,
            eps_dual_inf: None,
            delta: 1e-6,
            polish_refine_iter: 3,
            check_termination: 25,
            warm_start: true,
        }
    }
}

fn invalid(what: &'static str, reason: impl Into<String>) -> SolverError {
    SolverError::InvalidSettings {
        what,
        reason: reason.into(),
    }
}

fn positive_finite(what: &'static str, x: f64) -> Result<f64, SolverError> {
    if x.is_finite() && x > 0.0 {
        Ok(x)
    } else {
        Err(invalid(
            what,
            format!("must be a positive finite number, got {x}"),
        ))
    }
}

fn int_setting(what: &'static str, x: usize, min: usize) -> Result<u32, SolverError> {
    if x < min || x > MAX_INT_SETTING {
        return Err(invalid(
            what,
            format!("must be between {min} and {MAX_INT_SETTING}, got {x}"),
        ));
    }
    u32::try_from(x).map_err(|_| invalid(what, format!("too large: {x}")))
}

impl OsqpSettings {
    /// The iteration limit used when `common.max_iter` is `None`:
    /// [`OSQP_DEFAULT_MAX_ITER`], or [`TIGHT_MAX_ITER`] at `tol ≤` [`TIGHT_TOL`].
    pub fn default_max_iter(&self) -> usize {
        if self.common.tol <= TIGHT_TOL {
            TIGHT_MAX_ITER
        } else {
            OSQP_DEFAULT_MAX_ITER
        }
    }

    /// The infeasibility tolerance used when `eps_prim_inf` / `eps_dual_inf`
    /// are `None`.
    pub fn default_eps_inf(&self) -> f64 {
        self.common.tol.clamp(1e-10, 1e-4)
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), SolverError> {
        self.osqp_settings().map(|_| ())
    }

    /// The `osqp` crate's settings, after checking every field.
    fn osqp_settings(&self) -> Result<osqp::Settings, SolverError> {
        let c = &self.common;
        c.validate()?;
        let max_iter = int_setting("max_iter", c.max_iter_or(self.default_max_iter()), 1)?;
        let rho = positive_finite("rho", self.rho)?;
        let sigma = positive_finite("sigma", self.sigma)?;
        let delta = positive_finite("delta", self.delta)?;
        if !(self.alpha > 0.0 && self.alpha < 2.0) {
            return Err(invalid(
                "alpha",
                format!("must be in (0, 2), got {}", self.alpha),
            ));
        }
        let scaling = int_setting("scaling", self.scaling, 0)?;
        if !(self.adaptive_rho_tolerance > 1.0 && self.adaptive_rho_tolerance.is_finite()) {
            return Err(invalid(
                "adaptive_rho_tolerance",
                format!(
                    "must be a finite number above 1, got {}",
                    self.adaptive_rho_tolerance
                ),
            ));
        }
        let rho_tolerance = self.adaptive_rho_tolerance;
        let interval = match self.adaptive_rho_interval {
            None => None,
            Some(k) => Some(int_setting("adaptive_rho_interval", k, 1)?),
        };
        let eps_prim_inf = positive_finite(
            "eps_prim_inf",
            self.eps_prim_inf.unwrap_or(self.default_eps_inf()),
        )?;
        let eps_dual_inf = positive_finite(
            "eps_dual_inf",
            self.eps_dual_inf.unwrap_or(self.default_eps_inf()),
        )?;
        let refine = int_setting("polish_refine_iter", self.polish_refine_iter, 0)?;
        let check = int_setting("check_termination", self.check_termination, 1)?;
        // An infinite or huge limit is no limit.
        let time_limit = c
            .time_limit
            .and_then(|t| Duration::try_from_secs_f64(t).ok());
        Ok(osqp::Settings::default()
            .verbose(c.verbose)
            .polish(c.polish)
            .max_iter(max_iter)
            .eps_abs(c.tol)
            .eps_rel(c.tol)
            .eps_prim_inf(eps_prim_inf)
            .eps_dual_inf(eps_dual_inf)
            .time_limit(time_limit)
            .rho(rho)
            .sigma(sigma)
            .alpha(self.alpha)
            .delta(delta)
            .adaptive_rho(self.adaptive_rho)
            .adaptive_rho_tolerance(rho_tolerance)
            .adaptive_rho_interval(interval)
            .scaling(if scaling == 0 { None } else { Some(scaling) })
            .polish_refine_iter(refine)
            .check_termination(Some(check))
            .warm_start(self.warm_start))
    }
}

/// OSQP's own status of the last solve, before mapping onto [`Status`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum OsqpStatus {
    /// No solve yet (or the last data update reset it).
    Unsolved,
    /// `solved`.
    Solved,
    /// `solved inaccurate`.
    SolvedInaccurate,
    /// `maximum iterations reached`.
    MaxIterationsReached,
    /// `run time limit reached`.
    TimeLimitReached,
    /// `primal infeasible`.
    PrimalInfeasible,
    /// `primal infeasible inaccurate`.
    PrimalInfeasibleInaccurate,
    /// `dual infeasible`.
    DualInfeasible,
    /// `dual infeasible inaccurate`.
    DualInfeasibleInaccurate,
    /// `problem non convex`.
    NonConvex,
    /// The library reported an internal failure (caught; see the module docs).
    Failed,
}

/// Outcome of OSQP's polishing step in the last solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PolishOutcome {
    /// Polishing was off, or the status was not `solved`.
    NotPerformed,
    /// The polished point was kept.
    Successful,
    /// Polishing ran but its point was not better; the ADMM point is returned.
    Unsuccessful,
}

/// What OSQP reported about the last solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OsqpInfo {
    /// OSQP's status.
    pub status: OsqpStatus,
    /// ADMM iterations.
    pub iterations: usize,
    /// Polishing outcome.
    pub polish: PolishOutcome,
    /// OSQP's setup time (seconds), as it measured it (NaN before the first solve).
    pub setup_time_s: f64,
    /// OSQP's ADMM time (seconds), polishing excluded.
    pub solve_time_s: f64,
    /// OSQP's polishing time (seconds).
    pub polish_time_s: f64,
    /// OSQP's run time (seconds): setup (first solve) or updates, plus solve and polish.
    pub run_time_s: f64,
    /// Number of ρ updates in the solve.
    pub rho_updates: usize,
    /// OSQP's estimate of the best ρ at the end of the solve.
    pub rho_estimate: f64,
}

impl OsqpInfo {
    fn unsolved(setup_time_s: f64) -> Self {
        Self {
            status: OsqpStatus::Unsolved,
            iterations: 0,
            polish: PolishOutcome::NotPerformed,
            setup_time_s,
            solve_time_s: 0.0,
            polish_time_s: 0.0,
            run_time_s: 0.0,
            rho_updates: 0,
            rho_estimate: f64::NAN,
        }
    }
}

/// The OSQP backend set up on one QP.
pub struct OsqpBackend {
    qp: Qp,
    settings: OsqpSettings,
    problem: osqp::Problem,
    /// Bounds with the infinite sides at `±OSQP_INFTY`, handed to OSQP.
    l_buf: Vec<f64>,
    u_buf: Vec<f64>,
    z: Vec<f64>,
    y: Vec<f64>,
    work_n: Vec<f64>,
    work_m: Vec<f64>,
    /// `warm_start` was called since the last solve.
    warm_pending: bool,
    /// An update failed inside OSQP while refactoring: the factorization is not usable.
    broken: Option<String>,
    setup_time_s: f64,
    info: OsqpInfo,
}

/// A bound as OSQP takes it: finite sides unchanged, infinite ones at
/// `±OSQP_INFTY`.
fn to_osqp(x: f64) -> f64 {
    if is_finite_bound(x) {
        x
    } else if x > 0.0 {
        OSQP_INFTY
    } else {
        -OSQP_INFTY
    }
}

fn clip_bounds(l: &[f64], u: &[f64], l_buf: &mut [f64], u_buf: &mut [f64]) {
    for (dst, &x) in l_buf.iter_mut().zip(l) {
        *dst = to_osqp(x);
    }
    for (dst, &x) in u_buf.iter_mut().zip(u) {
        *dst = to_osqp(x);
    }
}

/// Borrows one of our CSC matrices as the `osqp` crate's (no copy).
fn as_osqp(a: &crate::csc::CscMatrix) -> osqp::CscMatrix<'_> {
    osqp::CscMatrix {
        nrows: a.nrows,
        ncols: a.ncols,
        indptr: Cow::Borrowed(&a.colptr),
        indices: Cow::Borrowed(&a.rowval),
        data: Cow::Borrowed(&a.nzval),
    }
}

fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown failure".to_string()
    }
}

/// Runs one call into the `osqp` crate, turning its `panic!` on an internal
/// C failure into [`SolverError::Numerical`].
fn guard<T>(
    problem: &mut osqp::Problem,
    what: &str,
    f: impl FnOnce(&mut osqp::Problem) -> T,
) -> Result<T, SolverError> {
    catch_unwind(AssertUnwindSafe(|| f(problem))).map_err(|p| {
        SolverError::Numerical(format!("OSQP {what} failed: {}", panic_message(p.as_ref())))
    })
}

fn check_finite(what: &'static str, v: &[f64]) -> Result<(), SolverError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(QpError::NonFinite { what, index }.into()),
        None => Ok(()),
    }
}

fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), SolverError> {
    if got == expected {
        Ok(())
    } else {
        Err(SolverError::DimensionMismatch {
            what,
            expected,
            got,
        })
    }
}

impl OsqpBackend {
    /// Validates the QP and the settings, clips infinite bounds and sets
    /// OSQP up (scaling, KKT assembly, QDLDL factorization).
    pub fn setup(qp: &Qp, settings: OsqpSettings) -> Result<Self, SolverError> {
        let start = Instant::now();
        let os = settings.osqp_settings()?;
        qp.check_solvable()?;
        let (n, m) = (qp.n(), qp.m());
        if n == 0 {
            return Err(SolverError::Backend {
                backend: Backend::Osqp,
                message: "OSQP needs at least one variable (n = 0)".into(),
            });
        }
        let mut l_buf = vec![0.0; m];
        let mut u_buf = vec![0.0; m];
        clip_bounds(qp.l(), qp.u(), &mut l_buf, &mut u_buf);
        let built = catch_unwind(AssertUnwindSafe(|| {
            osqp::Problem::new(
                as_osqp(qp.p()),
                qp.q(),
                as_osqp(qp.a()),
                &l_buf,
                &u_buf,
                &os,
            )
        }));
        let problem = match built {
            Ok(Ok(p)) => p,
            Ok(Err(osqp::SetupError::NonConvex)) => return Err(SolverError::NonConvex),
            Ok(Err(e)) => {
                return Err(SolverError::Backend {
                    backend: Backend::Osqp,
                    message: format!("setup failed: {e}"),
                })
            }
            Err(p) => {
                return Err(SolverError::Backend {
                    backend: Backend::Osqp,
                    message: format!("setup failed: {}", panic_message(p.as_ref())),
                })
            }
        };
        let setup_time_s = start.elapsed().as_secs_f64();
        Ok(Self {
            qp: qp.clone(),
            settings,
            problem,
            l_buf,
            u_buf,
            z: vec![f64::NAN; n],
            y: vec![f64::NAN; m],
            work_n: vec![0.0; n],
            work_m: vec![0.0; m],
            warm_pending: false,
            broken: None,
            setup_time_s,
            info: OsqpInfo::unsolved(f64::NAN),
        })
    }

    /// The settings this backend was set up with.
    pub fn settings(&self) -> &OsqpSettings {
        &self.settings
    }

    /// What OSQP reported about the last solve (raw status, polishing,
    /// its own timings).
    pub fn info(&self) -> &OsqpInfo {
        &self.info
    }

    /// After an update that may refactor the KKT matrix: a failure leaves a
    /// factorization that must not be used until a later update succeeds.
    fn refactor_result(&mut self, r: Result<(), SolverError>) -> Result<(), SolverError> {
        match r {
            Ok(()) => {
                self.broken = None;
                Ok(())
            }
            Err(e) => {
                self.broken = Some(e.to_string());
                Err(e)
            }
        }
    }
}

impl QpSolver for OsqpBackend {
    fn backend(&self) -> Backend {
        Backend::Osqp
    }

    fn capabilities(&self) -> Capabilities {
        Backend::Osqp.capabilities()
    }

    fn update_q(&mut self, q: &[f64]) -> Result<(), SolverError> {
        self.qp.set_q(q)?;
        guard(&mut self.problem, "update_lin_cost", |p| {
            p.update_lin_cost(self.qp.q())
        })
    }

    fn update_bounds(&mut self, l: &[f64], u: &[f64]) -> Result<(), SolverError> {
        self.qp.set_bounds(l, u)?;
        clip_bounds(l, u, &mut self.l_buf, &mut self.u_buf);
        // OSQP refactors when a row changes kind (equality / inequality / free).
        let r = guard(&mut self.problem, "update_bounds", |p| {
            p.update_bounds(&self.l_buf, &self.u_buf)
        });
        self.refactor_result(r)
    }

    fn update_p_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.qp.set_p_values(values)?;
        let r = guard(&mut self.problem, "update_P", |p| {
            p.update_P(as_osqp(self.qp.p()))
        });
        self.refactor_result(r)
    }

    fn update_a_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.qp.set_a_values(values)?;
        let r = guard(&mut self.problem, "update_A", |p| {
            p.update_A(as_osqp(self.qp.a()))
        });
        self.refactor_result(r)
    }

    fn warm_start(&mut self, z: &[f64], y: &[f64]) -> Result<(), SolverError> {
        check_len("warm start z", z.len(), self.qp.n())?;
        check_len("warm start y", y.len(), self.qp.m())?;
        check_finite("warm start z", z)?;
        check_finite("warm start y", y)?;
        guard(&mut self.problem, "warm_start", |p| p.warm_start(z, y))?;
        self.warm_pending = true;
        Ok(())
    }

    fn solve(&mut self) -> Result<SolveSummary, SolverError> {
        if let Some(why) = &self.broken {
            // The factorization is not usable: a breakdown, reported as a status.
            if self.settings.common.verbose {
                eprintln!(
                    "osqp: cannot solve after a failed update ({why}); update again or set up anew"
                );
            }
            self.z.iter_mut().for_each(|v| *v = f64::NAN);
            self.y.iter_mut().for_each(|v| *v = f64::NAN);
            self.info = OsqpInfo {
                status: OsqpStatus::Failed,
                ..OsqpInfo::unsolved(self.info.setup_time_s)
            };
            return Ok(SolveSummary {
                status: Status::NumericalError,
                objective: f64::NAN,
                iterations: 0,
                setup_time_s: self.setup_time_s,
                solve_time_s: 0.0,
                primal_residual: f64::NAN,
                dual_residual: f64::NAN,
                gap_bound: None,
                polished: false,
            });
        }
        // With warm start off OSQP cold-starts by itself, but its
        // `osqp_warm_start` switches the setting on: put it back afterwards.
        let restore_cold = !self.settings.warm_start && self.warm_pending;
        self.warm_pending = false;

        let (z, y) = (&mut self.z, &mut self.y);
        let problem = &mut self.problem;
        let outcome = catch_unwind(AssertUnwindSafe(|| {
            let st = problem.solve();
            let (raw, polish) = match &st {
                osqp::Status::Solved(s)
                | osqp::Status::SolvedInaccurate(s)
                | osqp::Status::MaxIterationsReached(s)
                | osqp::Status::TimeLimitReached(s) => {
                    z.copy_from_slice(s.x());
                    y.copy_from_slice(s.y());
                    let polish = match s.polish_status() {
                        osqp::PolishStatus::Successful => PolishOutcome::Successful,
                        osqp::PolishStatus::Unsuccessful => PolishOutcome::Unsuccessful,
                        _ => PolishOutcome::NotPerformed,
                    };
                    let raw = match &st {
                        osqp::Status::Solved(_) => OsqpStatus::Solved,
                        osqp::Status::SolvedInaccurate(_) => OsqpStatus::SolvedInaccurate,
                        osqp::Status::MaxIterationsReached(_) => OsqpStatus::MaxIterationsReached,
                        _ => OsqpStatus::TimeLimitReached,
                    };
                    (raw, polish)
                }
                osqp::Status::PrimalInfeasible(c) | osqp::Status::PrimalInfeasibleInaccurate(c) => {
                    z.iter_mut().for_each(|v| *v = f64::NAN);
                    y.copy_from_slice(c.delta_y());
                    let raw = if matches!(st, osqp::Status::PrimalInfeasible(_)) {
                        OsqpStatus::PrimalInfeasible
                    } else {
                        OsqpStatus::PrimalInfeasibleInaccurate
                    };
                    (raw, PolishOutcome::NotPerformed)
                }
                osqp::Status::DualInfeasible(c) | osqp::Status::DualInfeasibleInaccurate(c) => {
                    z.copy_from_slice(c.delta_x());
                    y.iter_mut().for_each(|v| *v = f64::NAN);
                    let raw = if matches!(st, osqp::Status::DualInfeasible(_)) {
                        OsqpStatus::DualInfeasible
                    } else {
                        OsqpStatus::DualInfeasibleInaccurate
                    };
                    (raw, PolishOutcome::NotPerformed)
                }
                osqp::Status::NonConvex(_) => (OsqpStatus::NonConvex, PolishOutcome::NotPerformed),
                _ => (OsqpStatus::Failed, PolishOutcome::NotPerformed),
            };
            OsqpInfo {
                status: raw,
                iterations: st.iter() as usize,
                polish,
                setup_time_s: st.setup_time().as_secs_f64(),
                solve_time_s: st.solve_time().as_secs_f64(),
                polish_time_s: st.polish_time().as_secs_f64(),
                run_time_s: st.run_time().as_secs_f64(),
                rho_updates: st.rho_updates() as usize,
                rho_estimate: st.rho_estimate(),
            }
        }));
        if restore_cold {
            // A failure here only affects where the next solve starts.
            let _ = guard(&mut self.problem, "update_warm_start", |p| {
                p.update_warm_start(false)
            });
        }

        self.info = match outcome {
            Ok(info) => info,
            Err(_) => {
                self.z.iter_mut().for_each(|v| *v = f64::NAN);
                self.y.iter_mut().for_each(|v| *v = f64::NAN);
                OsqpInfo {
                    status: OsqpStatus::Failed,
                    ..OsqpInfo::unsolved(self.info.setup_time_s)
                }
            }
        };
        let info = self.info;
        let mut status = match info.status {
            OsqpStatus::Solved => Status::Solved,
            OsqpStatus::SolvedInaccurate => Status::SolvedInaccurate,
            OsqpStatus::MaxIterationsReached => Status::MaxIterations,
            OsqpStatus::TimeLimitReached => Status::TimeLimit,
            OsqpStatus::PrimalInfeasible | OsqpStatus::PrimalInfeasibleInaccurate => {
                Status::PrimalInfeasible
            }
            OsqpStatus::DualInfeasible | OsqpStatus::DualInfeasibleInaccurate => {
                Status::DualInfeasible
            }
            OsqpStatus::NonConvex => return Err(SolverError::NonConvex),
            OsqpStatus::Unsolved | OsqpStatus::Failed => Status::NumericalError,
        };
        // A point exists for solved and limit statuses (the last iterate).
        let mut has_point = matches!(
            status,
            Status::Solved | Status::SolvedInaccurate | Status::MaxIterations | Status::TimeLimit
        );
        let finite = self.z.iter().chain(&self.y).all(|v| v.is_finite());
        if has_point && !finite {
            // Never reported by OSQP in practice; a NaN point is a breakdown.
            has_point = false;
            status = Status::NumericalError;
        }
        let evaluation = self.qp.evaluate_if(
            has_point,
            &self.z,
            &self.y,
            &mut self.work_n,
            &mut self.work_m,
        );
        Ok(SolveSummary::evaluated(
            status,
            info.iterations,
            self.setup_time_s,
            info.solve_time_s + info.polish_time_s,
            evaluation,
            has_point && info.polish == PolishOutcome::Successful,
        ))
    }

    fn solution(&self) -> SolutionView<'_> {
        SolutionView {
            z: &self.z,
            y: &self.y,
        }
    }

    fn qp(&self) -> &Qp {
        &self.qp
    }
}
