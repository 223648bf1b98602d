//! `active-set`: a dual active-set method on the least-distance form of the
//! QP, hot-started across solves.
//!
//! # Method
//! For `min ½zᵀPz + qᵀz + c  s.t.  l ≤ Az ≤ u` with P positive definite, the
//! setup factors `P = RᵀR` and writes each constrained row as a unit row
//! `m̂ᵢ = aᵢR⁻¹/‖aᵢR⁻¹‖` of the least-distance problem
//! `min ½‖w‖²  s.t.  d̂l ≤ M̂w ≤ d̂u`, `w = Rz + R⁻ᵀq` (see `ldp.rs`). Rows
//! with a single entry (simple bounds such as input bounds and slack
//! signs) keep no row of their own: they are rows of `R⁻¹`. A two-sided
//! row is one row with a side flag; a row with `l = u` is an equality,
//! which enters the working set first and never leaves; a row with both
//! sides infinite is dropped.
//!
//! The dual iteration (Goldfarb & Idnani 1983; Arnström, Bemporad &
//! Axehill 2022: see `dual.rs`) adds the most violated row to the working
//! set W or removes the member whose multiplier would turn negative,
//! updating the LDLᵀ factor of the Gram matrix `M̂_W M̂_Wᵀ` by one row or a
//! rank-one downdate (`working_set.rs`), never refactoring it during a
//! solve. A linearly dependent row (duplicated outputs, a bound that
//! coincides with a rate bound) is handled by stepping along the null
//! direction of the Gram matrix; when nothing blocks that step, the step is
//! a Farkas certificate of primal infeasibility.
//!
//! # The answer
//! The returned point is the solution of the equality-constrained problem
//! on the final working set, improved by one step of iterative refinement
//! of its KKT system in the original variables (`refine`); so every member
//! holds with equality to rounding and the others hold to `primal_tol`.
//! Multipliers are mapped back to OSQP's convention (`y > 0` where the
//! upper bound binds). The status is `solved` when the residuals, relative
//! to the data, are below `tol`; `solved_inaccurate` when they are below
//! `1e-4` (Clarabel's reduced accuracy); `numerical_error` beyond (a point
//! that far from the rows is no answer: a controller falls back);
//! `primal_infeasible` only with a certificate checked in the original data
//! (`Aᵀy ≈ 0`, `Σ uᵢyᵢ⁺ + lᵢyᵢ⁻ < 0`), also when the iteration ended
//! "optimal" at a point outside the rows and its dual iterate, grown along
//! nearly dependent rows, is one; `max_iterations` / `time_limit` with the
//! last iterate (not a solution). It is never `solved` at a point that was
//! not checked.
//!
//! # Singular P: proximal-point iterations
//! When the Cholesky factorization of P finds a pivot below `pivot_tol`
//! (an L1-only slack, a zero input weight, an LP), the setup factors
//! `P + εI` instead, and each solve runs outer proximal-point iterations
//! `z_{k+1} = argmin ½zᵀPz + qᵀz + ε/2‖z − z_k‖²` s.t. the constraints,
//! each a least-distance problem with only q changed (so hot-started from
//! the previous working set), until `ε‖z_{k+1} − z_k‖∞` (the stationarity
//! error of the original problem) is below `prox_tol`. They run only in
//! that case; on a positive definite P one solve is one iteration loop.
//! Their last iterate is accurate only to that test (the outer iterations
//! converge linearly, slowly on an ill-conditioned P), so with
//! [`CommonSettings::polish`](crate::CommonSettings::polish) (the default)
//! it is polished ([`crate::polish`]: the exact KKT solve of its active
//! set, kept only when it passes the optimality checks at `tol`), which
//! makes the answer exact where the active set is found: on a soft-output
//! problem with weights over eight decades the inputs move from 1.4e-6 to
//! 5e-12 of an independent exact solution. The polisher is made when P is
//! first found singular (at setup or on an update) and reports `polished`.
//!
//! # Hot and warm start
//! The working set, its factor and the dual iterate survive a solve. After
//! `update_q` / `update_bounds` (P and A unchanged) the next solve starts
//! from them, which is a valid dual feasible start for any q, l, u: the
//! usual MPC step changes 0–2 members. [`QpSolver::warm_start`] instead
//! seeds the working set from the nonzero multipliers `y` (the shifted plan
//! of a receding-horizon controller): equalities first, then the rows of
//! nonzero `yᵢ` with their sides, skipping linearly dependent ones. When the
//! iteration limit is hit from a hot or warm start, the solve restarts once
//! from the equalities alone (a cold start); [`ActiveSetBackend::cold_restarts`]
//! counts these.
//!
//! `update_p_values` / `update_a_values` rebuild the least-distance data
//! (this allocates) and reset the working set.
//!
//! # Cost per solve
//! `O(n²)` for the new linear term (`R⁻ᵀq`, `R⁻¹` products), `O(nnz(A))`
//! for the scaled bounds, then per iteration one scan of the rows outside
//! W (`O(m·n)` for dense rows) and `O(|W|·n + |W|²)` for the factor. Nothing
//! allocates after setup, the first solve included; every buffer is owned
//! by the backend (no thread-local scratch), so a backend set up on one
//! thread solves allocation-free on another.
//!
//! # Limits
//! Measured on 350 random MPC problems (1–6 states, N up to 80, plants with
//! spectral radius up to 1.5, every bound family, soft bounds) against
//! Clarabel at 1e-10: on the condensed form every problem Clarabel solves is
//! solved to ≤ 1e-8 relative cost (inputs within 1e-5), and of the 32 it
//! calls infeasible 29 are certified `primal_infeasible`. The misses end
//! `max_iterations` or `solved_inaccurate`, never `solved`: plants whose
//! open-loop growth (costs of 1e13–1e29) leaves no digit to decide
//! feasibility, where Clarabel itself is wrong or inaccurate. On the sparse
//! form with a singular P (output tracking: the proximal iterations of an
//! `εI`-regularized P) infeasibility is often only found at the iteration
//! limit; the condensed form, the preferred one, certifies it. A second
//! campaign, 500 random problems (2–8 states, 1–4 inputs, N from 3 to 80,
//! spectral radius 0.6 to 1.4, outputs with and without D, every bound
//! family, soft bounds, DARE terminal weights, references) against
//! Clarabel at 1e-10 (the bench harness on a folder suite): every problem
//! Clarabel solves is solved, cold and warm, in both forms, worst relative
//! cost gap 1.2e-10; of the 35 it calls infeasible 33 are certified on the
//! condensed form, the two others end `max_iterations` (spectral radius
//! 1.4, N = 30) and `numerical_error` (a point 1e15 outside the rows whose
//! dual iterate misses the certificate test by a factor 8).

mod dual;
mod kernels;
mod ldp;
mod settings;
mod working_set;

use std::time::{Duration, Instant};

pub use settings::ActiveSetSettings;

use crate::backend::{Backend, Capabilities, QpSolver};
use crate::error::SolverError;
use crate::polish::{PolishOutcome, Polisher};
use crate::qp::Qp;
use crate::rows::{is_finite_bound, RowKind};
use crate::solution::{SolutionView, SolveSummary, Status};

use dual::{Engine, LdpEnd, Tolerances};
use kernels::norm_inf;
use ldp::{Curvature, Ldp, RowRef};

/// A relative rounding level of the least-distance transform (≈ 5 ε):
/// the violations of rows that the transform cannot resolve.
const ROUNDING: f64 = 1e-15;

/// Proximal iterations whose step has not halved in this many outer
/// iterations have stalled at the subproblems' rounding level.
const PROX_STALL: usize = 10;

/// Further refinement steps when the first leaves the KKT residuals above
/// [`REFINE_TARGET`] (an ill-conditioned P: cond(P)·ε is not small).
const EXTRA_REFINE: usize = 3;

/// The relative KKT residuals up to which an answer short of `tol` is
/// `solved_inaccurate` (Clarabel's reduced feasibility accuracy); beyond
/// them it is `numerical_error`, no answer.
const INACCURATE_LIMIT: f64 = 1e-4;

/// The relative KKT residual below which no further refinement runs.
const REFINE_TARGET: f64 = 1e-13;

/// The dual active-set backend set up on one QP.
pub struct ActiveSetBackend {
    qp: Qp,
    settings: ActiveSetSettings,
    engine: Engine,
    prox: bool,
    /// The polisher of the proximal answers (made when P is singular and
    /// polishing is on; dropped when an update changes a row's kind).
    polisher: Option<Polisher>,
    polished: bool,
    /// Linear term handed to the least-distance problem (q, or q − εz_k).
    f: Vec<f64>,
    /// v = R⁻ᵀf and the unconstrained minimizer z_u = −R⁻¹v.
    v: Vec<f64>,
    zu: Vec<f64>,
    z: Vec<f64>,
    z_center: Vec<f64>,
    y: Vec<f64>,
    /// The point and multipliers before a further refinement step (kept
    /// when the step does not reduce the residuals).
    z_save: Vec<f64>,
    y_save: Vec<f64>,
    lam_save: Vec<f64>,
    /// The working set's multipliers as the iteration left them, before
    /// the refinement (see [`ActiveSetBackend::infeasibility_behind_optimal`]).
    lam_ldp: Vec<f64>,
    work_n: Vec<f64>,
    work_n2: Vec<f64>,
    work_m: Vec<f64>,
    delta: Vec<f64>,
    /// Whether the classification of rows (equality, free) changed since
    /// the working set was built, so that it must be rebuilt.
    stale: bool,
    have_point: bool,
    /// ‖Pz‖∞ at the last point (the scale of the dual residual test).
    pz_norm: f64,
    cold_restarts: usize,
    setup_time_s: f64,
}

impl ActiveSetBackend {
    /// Factors P (or P + εI), builds the least-distance rows and every
    /// buffer of the iteration.
    ///
    /// Errors: invalid settings or QP; [`SolverError::NonConvex`] when P has
    /// a negative curvature beyond the proximal weight.
    pub fn setup(qp: &Qp, settings: ActiveSetSettings) -> Result<Self, SolverError> {
        let start = Instant::now();
        settings.validate()?;
        qp.check_solvable()?;
        let (ldp, curvature) = Ldp::build(qp, settings.pivot_tol, settings.prox_weight)?;
        let (n, m) = (qp.n(), qp.m());
        let mut engine = Engine::new(ldp);
        for i in 0..m {
            engine.is_eq[i] = qp.l()[i] == qp.u()[i] && is_finite_bound(qp.l()[i]);
        }
        let mut out = Self {
            qp: qp.clone(),
            settings,
            engine,
            prox: matches!(curvature, Curvature::Singular),
            polisher: None,
            polished: false,
            f: vec![0.0; n],
            v: vec![0.0; n],
            zu: vec![0.0; n],
            z: vec![0.0; n],
            z_center: vec![0.0; n],
            y: vec![0.0; m],
            z_save: vec![0.0; n],
            y_save: vec![0.0; m],
            lam_save: vec![0.0; n],
            lam_ldp: vec![0.0; n],
            work_n: vec![0.0; n],
            work_n2: vec![0.0; n],
            work_m: vec![0.0; m],
            delta: vec![0.0; n],
            stale: true,
            have_point: false,
            pz_norm: 0.0,
            cold_restarts: 0,
            setup_time_s: 0.0,
        };
        out.ensure_polisher();
        out.setup_time_s = start.elapsed().as_secs_f64();
        Ok(out)
    }

    /// Makes the polisher when the proximal iterations will run and
    /// polishing is on (this allocates: at setup or on an update). A QP the
    /// polisher cannot be set up for is solved unpolished.
    fn ensure_polisher(&mut self) {
        if self.prox && self.settings.common.polish && self.polisher.is_none() {
            self.polisher = Polisher::setup(&self.qp).ok();
        }
    }

    /// How many solves restarted cold after a hot or warm start hit the
    /// iteration limit, since setup.
    pub fn cold_restarts(&self) -> usize {
        self.cold_restarts
    }

    /// Whether P was found singular, so that solves run proximal-point
    /// outer iterations.
    pub fn uses_proximal_iterations(&self) -> bool {
        self.prox
    }

    /// The number of rows in the working set after the last solve.
    pub fn working_set_size(&self) -> usize {
        self.engine.ws.len()
    }

    fn tolerances(&self) -> Tolerances {
        Tolerances {
            dual: self.settings.dual_tol,
            singular: self.settings.singular_tol,
        }
    }

    /// Empties the working set and adds the equality rows (linearly
    /// independent ones; a dependent equality is checked like any row).
    fn cold_start(&mut self) {
        let e = &mut self.engine;
        e.ws.clear();
        for i in 0..e.ldp.m {
            if e.is_eq[i] && e.is_active_row(i) {
                e.try_add(i, 1.0, 0.0, self.settings.singular_tol);
            }
        }
        self.stale = false;
    }

    /// f → v = R⁻ᵀf, z_u = −R⁻¹v, and the scaled bounds of every row.
    fn transform(&mut self) {
        let e = &mut self.engine;
        e.ldp.rinv_t_mul(&self.f, &mut self.v);
        e.ldp.rinv_mul(&self.v, &mut self.zu);
        self.zu.iter_mut().for_each(|x| *x = -*x);
        let (l, u) = (self.qp.l(), self.qp.u());
        for i in 0..e.ldp.m {
            if e.is_active_row(i) {
                let az = e.ldp.a_row_dot(i, &self.zu);
                let s = e.ldp.scale[i];
                let mut size = 1.0f64;
                e.dl[i] = if is_finite_bound(l[i]) {
                    size = size.max(l[i].abs());
                    (l[i] - az) / s
                } else {
                    f64::NEG_INFINITY
                };
                e.du[i] = if is_finite_bound(u[i]) {
                    size = size.max(u[i].abs());
                    (u[i] - az) / s
                } else {
                    f64::INFINITY
                };
                // Never below the rounding level of the transform itself,
                // which computes aᵢz as the difference of aᵢz_u and a term
                // of that size.
                e.ptol[i] = (self.settings.primal_tol * size).max(ROUNDING * az.abs()) / s;
            }
        }
    }

    /// z = R⁻¹w + z_u from the engine's w.
    fn recover(&mut self) {
        self.engine.ldp.rinv_mul(&self.engine.w, &mut self.z);
        for j in 0..self.z.len() {
            self.z[j] += self.zu[j];
        }
    }

    /// One step of iterative refinement of the KKT system of the working
    /// set, in the original variables (with P + εI and f in proximal mode).
    fn refine(&mut self) {
        let e = &mut self.engine;
        let n = e.ldp.n;
        let len = e.ws.len();
        let (l, u) = (self.qp.l(), self.qp.u());
        // r1 = −(Hz + f + Σ (λₖ/sₖ) σₖ aₖᵀ).
        let r1 = &mut self.work_n;
        r1.iter_mut().for_each(|x| *x = 0.0);
        self.qp.p().sym_upper_mul_add(&self.z, r1);
        self.pz_norm = norm_inf(r1);
        for j in 0..n {
            r1[j] += e.ldp.eps * self.z[j] + self.f[j];
        }
        for k in 0..len {
            let i = e.ws.row[k];
            let coef = e.ws.lam[k] * e.ws.sigma[k] / e.ldp.scale[i];
            e.ldp.a_row_axpy(i, coef, r1);
        }
        r1.iter_mut().for_each(|x| *x = -*x);
        // t = R⁻ᵀ r1; gₖ = nₖ·t − σₖ(bₖ − aₖz)/sₖ.
        let t = &mut self.work_n2;
        e.ldp.rinv_t_mul(r1, t);
        let g = &mut self.delta;
        for k in 0..len {
            let i = e.ws.row[k];
            let sigma = e.ws.sigma[k];
            let b = if sigma > 0.0 { u[i] } else { l[i] };
            let r2 = b - e.ldp.a_row_dot(i, &self.z);
            g[k] = sigma * e.ldp.row_dot_vec(i, t) - sigma * r2 / e.ldp.scale[i];
        }
        e.ws.solve(&mut g[..len]);
        // z += R⁻¹(t − Σ δₖ nₖ); λ += δ (inequality multipliers kept ≥ 0,
        // the invariant of the dual iterate the next solve starts from).
        for k in 0..len {
            let i = e.ws.row[k];
            e.ldp.row_axpy(i, -g[k] * e.ws.sigma[k], t);
            let lam = e.ws.lam[k] + g[k];
            e.ws.lam[k] = if e.ws.is_eq[k] { lam } else { lam.max(0.0) };
        }
        let dz = &mut self.work_n;
        e.ldp.rinv_mul(t, dz);
        for j in 0..n {
            self.z[j] += dz[j];
        }
    }

    /// y in OSQP's convention from the working set's multipliers.
    fn fill_y(&mut self) {
        let e = &self.engine;
        self.y.iter_mut().for_each(|v| *v = 0.0);
        for k in 0..e.ws.len() {
            let i = e.ws.row[k];
            self.y[i] = e.ws.sigma[k] * e.ws.lam[k] / e.ldp.scale[i];
        }
    }

    /// Writes the engine's certificate into y (original units) and checks
    /// it against the original data.
    fn certificate_holds(&mut self) -> bool {
        let e = &self.engine;
        self.y.iter_mut().for_each(|v| *v = 0.0);
        for &(i, p) in &e.cert[..e.cert_len] {
            self.y[i] += p / e.ldp.scale[i];
        }
        let holds = primal_certificate_holds(&self.qp, &self.y, &mut self.work_n, 1e-8);
        if self.settings.common.verbose {
            let (support, aty) = certificate_measures(&self.qp, &self.y, &mut self.work_n);
            eprintln!(
                "active-set: infeasibility certificate over {} rows: support {support:.3e}, ‖Aᵀy‖∞ {aty:.3e}: {}",
                e.cert_len,
                if holds { "holds" } else { "fails" }
            );
        }
        holds
    }

    /// Whether a working set the iteration found optimal, whose point still
    /// violates the rows, hides an infeasible problem: there the dual
    /// objective grows along nearly dependent rows until the computed w
    /// satisfies the scaled rows only to rounding (their recovered point
    /// violates them in the original units), with the dual iterate a
    /// certificate that no growth test had met yet. The iterate is tested
    /// as one in the original data; when it holds the certificate is in y
    /// and the next solve starts cold.
    fn infeasibility_behind_optimal(&mut self) -> bool {
        let len = self.engine.ws.len();
        // The refined multipliers and y are kept for the answer when the
        // test fails; the iteration's own multipliers are the ones tested.
        self.lam_save[..len].copy_from_slice(&self.engine.ws.lam[..len]);
        self.y_save.copy_from_slice(&self.y);
        self.engine.ws.lam[..len].copy_from_slice(&self.lam_ldp[..len]);
        let bounds = (self.qp.l(), self.qp.u());
        if self.engine.dual_certificate(bounds) && self.certificate_holds() {
            self.stale = true;
            self.have_point = false;
            return true;
        }
        self.engine.ws.lam[..len].copy_from_slice(&self.lam_save[..len]);
        self.y.copy_from_slice(&self.y_save);
        false
    }

    /// A row whose entries are all zero, with `l ≤ 0 ≤ u` violated: the
    /// certificate y = ±eᵢ.
    fn zero_row_infeasibility(&mut self) -> bool {
        let (l, u) = (self.qp.l(), self.qp.u());
        let tol = self.settings.primal_tol;
        for i in 0..self.qp.m() {
            if self.engine.ldp.rows[i] == RowRef::Zero {
                let sign = if l[i] > tol * l[i].abs().max(1.0) {
                    -1.0
                } else if u[i] < -tol * u[i].abs().max(1.0) {
                    1.0
                } else {
                    continue;
                };
                self.y.iter_mut().for_each(|v| *v = 0.0);
                self.y[i] = sign;
                return true;
            }
        }
        false
    }

    /// The summary of a solve that ended with `status` at (z, y): objective
    /// and residuals evaluated once. A `solved` whose residuals, relative to
    /// the data, exceed `tol` becomes `solved_inaccurate`.
    fn summary(&mut self, status: Status, iterations: usize, start: Instant) -> SolveSummary {
        let has_point =
            status.has_solution() || matches!(status, Status::MaxIterations | Status::TimeLimit);
        let (mut objective, mut res) = self.qp.evaluate_if(
            has_point,
            &self.z,
            &self.y,
            &mut self.work_n,
            &mut self.work_m,
        );
        if status == Status::Solved && self.settings.refine && !self.prox {
            (objective, res) = self.refine_further(objective, res);
        }
        let mut status = status;
        self.polished = false;
        let polishable = matches!(
            status,
            Status::Solved | Status::SolvedInaccurate | Status::MaxIterations
        );
        if let Some(polisher) = self.polisher.as_mut().filter(|_| self.prox && polishable) {
            let tol = self.settings.common.tol;
            let outcome = polisher.polish(&self.qp, tol, &mut self.z, &mut self.y);
            if self.settings.common.verbose {
                eprintln!("active-set: polishing the proximal answer: {outcome:?}");
            }
            if outcome == PolishOutcome::Accepted {
                self.polished = true;
                status = Status::Solved;
                (objective, res) =
                    self.qp
                        .evaluate_with(&self.z, &self.y, &mut self.work_n, &mut self.work_m);
            }
        }
        if status == Status::Solved {
            // work_m holds Az; at a KKT point ‖Aᵀy‖ = ‖Pz + q‖ ≤ ‖Pz‖ + ‖q‖.
            let tol = self.settings.common.tol;
            let az = norm_inf(&self.work_m);
            let dual_scale = self.pz_norm.max(norm_inf(self.qp.q())).max(1.0);
            let accurate = res.primal <= tol * az.max(1.0)
                && res.dual <= tol * dual_scale
                && objective.is_finite();
            if !accurate {
                status = Status::SolvedInaccurate;
            }
            if res.primal > tol * az.max(1.0) && self.infeasibility_behind_optimal() {
                return self.summary(Status::PrimalInfeasible, iterations, start);
            }
            let far = res.primal > INACCURATE_LIMIT * az.max(1.0)
                || res.dual > INACCURATE_LIMIT * dual_scale
                || !objective.is_finite();
            if far {
                // No answer: the working set's equations are too
                // ill-conditioned to give a point near the rows.
                status = Status::NumericalError;
            }
        }
        SolveSummary::evaluated(
            status,
            iterations,
            self.setup_time_s,
            start.elapsed().as_secs_f64(),
            (objective, res),
            self.polished,
        )
    }

    /// The KKT residuals of (z, y) relative to the data (work_m holds Az).
    fn relative_residual(&self, res: &crate::qp::Residuals) -> f64 {
        let az = norm_inf(&self.work_m).max(1.0);
        let dual_scale = self.pz_norm.max(norm_inf(self.qp.q())).max(1.0);
        (res.primal / az).max(res.dual / dual_scale)
    }

    /// Up to [`EXTRA_REFINE`] more refinement steps on the final working
    /// set while the relative KKT residual is above [`REFINE_TARGET`] and
    /// each step at least halves it; a step that does not is undone. On a
    /// well-conditioned P the first step already reaches rounding level and
    /// this costs one comparison.
    fn refine_further(
        &mut self,
        objective: f64,
        res: crate::qp::Residuals,
    ) -> (f64, crate::qp::Residuals) {
        let (mut objective, mut res) = (objective, res);
        let mut rel = self.relative_residual(&res);
        if self.settings.common.verbose {
            eprintln!("active-set: relative KKT residual {rel:.3e} (primal {:.3e}, dual {:.3e}, ‖Pz‖ {:.3e}, ‖q‖ {:.3e})", res.primal, res.dual, self.pz_norm, norm_inf(self.qp.q()));
        }
        for _ in 0..EXTRA_REFINE {
            if rel <= REFINE_TARGET || rel.is_nan() {
                break;
            }
            let len = self.engine.ws.len();
            self.z_save.copy_from_slice(&self.z);
            self.y_save.copy_from_slice(&self.y);
            self.lam_save[..len].copy_from_slice(&self.engine.ws.lam[..len]);
            let pz_save = self.pz_norm;
            self.refine();
            self.fill_y();
            let (o2, r2) =
                self.qp
                    .evaluate_with(&self.z, &self.y, &mut self.work_n, &mut self.work_m);
            let rel2 = self.relative_residual(&r2);
            if self.settings.common.verbose {
                eprintln!(
                    "active-set: further refinement: relative KKT residual {rel:.3e} -> {rel2:.3e}"
                );
            }
            if rel2 < 0.5 * rel {
                (objective, res, rel) = (o2, r2, rel2);
            } else {
                self.z.copy_from_slice(&self.z_save);
                self.y.copy_from_slice(&self.y_save);
                self.engine.ws.lam[..len].copy_from_slice(&self.lam_save[..len]);
                self.pz_norm = pz_save;
                (objective, res) =
                    self.qp
                        .evaluate_with(&self.z, &self.y, &mut self.work_n, &mut self.work_m);
                break;
            }
        }
        (objective, res)
    }

    fn max_iter(&self) -> usize {
        self.settings
            .common
            .max_iter_or(10 * (self.qp.n() + self.qp.m()) + 100)
    }
}

/// The support value `Σ uᵢyᵢ⁺ + lᵢyᵢ⁻` (NaN when y pushes on an infinite
/// side) and `‖Aᵀy‖∞` of a candidate certificate y.
fn certificate_measures(qp: &Qp, y: &[f64], work: &mut [f64]) -> (f64, f64) {
    let (l, u) = (qp.l(), qp.u());
    let mut support = 0.0;
    for i in 0..qp.m() {
        let yi = y[i];
        if yi > 0.0 {
            support += if is_finite_bound(u[i]) {
                u[i] * yi
            } else {
                f64::NAN
            };
        } else if yi < 0.0 {
            support += if is_finite_bound(l[i]) {
                l[i] * yi
            } else {
                f64::NAN
            };
        }
    }
    work.iter_mut().for_each(|x| *x = 0.0);
    qp.a().tr_mul_add(y, work);
    (support, norm_inf(work))
}

/// Whether y certifies primal infeasibility of `l ≤ Az ≤ u`: every nonzero
/// yᵢ pushes on a finite side, `σ = Σ uᵢyᵢ⁺ + lᵢyᵢ⁻ < 0`, and
/// `‖Aᵀy‖∞ ≤ eps·(−σ)`. `work` has length n.
fn primal_certificate_holds(qp: &Qp, y: &[f64], work: &mut [f64], eps: f64) -> bool {
    let (support, aty) = certificate_measures(qp, y, work);
    support < 0.0 && aty <= eps * (-support)
}

impl QpSolver for ActiveSetBackend {
    fn backend(&self) -> Backend {
        Backend::ActiveSet
    }

    fn capabilities(&self) -> Capabilities {
        Backend::ActiveSet.capabilities()
    }

    fn update_q(&mut self, q: &[f64]) -> Result<(), SolverError> {
        self.qp.set_q(q)?;
        Ok(())
    }

    fn update_bounds(&mut self, l: &[f64], u: &[f64]) -> Result<(), SolverError> {
        if self.polisher.is_some() {
            let (l0, u0) = (self.qp.l(), self.qp.u());
            let changed = (0..l.len().min(l0.len()))
                .any(|i| RowKind::of(l[i], u[i]) != RowKind::of(l0[i], u0[i]));
            if changed {
                // The polisher is set up for the row kinds: made anew below.
                self.polisher = None;
            }
        }
        self.qp.set_bounds(l, u)?;
        let e = &mut self.engine;
        let mut rebuild = false;
        for i in 0..e.ldp.m {
            let eq = l[i] == u[i] && is_finite_bound(l[i]);
            if eq != e.is_eq[i] {
                // Equalities enter the working set first: start cold.
                self.stale = true;
            }
            e.is_eq[i] = eq;
            let free = !is_finite_bound(l[i]) && !is_finite_bound(u[i]);
            rebuild |= !free && e.ldp.rows[i] == RowRef::Free;
        }
        if rebuild {
            // A row dropped at setup (both sides infinite) got a finite
            // side: the least-distance rows are rebuilt (this allocates;
            // a bounded row that becomes free needs nothing).
            let (ldp, curvature) =
                Ldp::build(&self.qp, self.settings.pivot_tol, self.settings.prox_weight)?;
            self.engine.ldp = ldp;
            self.prox = matches!(curvature, Curvature::Singular);
            self.stale = true;
        }
        self.ensure_polisher();
        Ok(())
    }

    fn update_p_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.qp.set_p_values(values)?;
        let (ldp, curvature) =
            Ldp::build(&self.qp, self.settings.pivot_tol, self.settings.prox_weight)?;
        self.engine.ldp = ldp;
        self.prox = matches!(curvature, Curvature::Singular);
        self.stale = true;
        self.ensure_polisher();
        Ok(())
    }

    fn update_a_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.qp.set_a_values(values)?;
        let (ldp, curvature) =
            Ldp::build(&self.qp, self.settings.pivot_tol, self.settings.prox_weight)?;
        self.engine.ldp = ldp;
        self.prox = matches!(curvature, Curvature::Singular);
        self.stale = true;
        self.ensure_polisher();
        Ok(())
    }

    fn warm_start(&mut self, z: &[f64], y: &[f64]) -> Result<(), SolverError> {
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
            return Err(SolverError::Numerical(
                "active-set: warm start holds a non-finite value".into(),
            ));
        }
        self.cold_start();
        let tol = self.settings.singular_tol;
        let ymax = norm_inf(y);
        let (l, u) = (self.qp.l(), self.qp.u());
        for i in 0..m {
            let yi = y[i];
            if !self.engine.is_active_row(i)
                || self.engine.is_eq[i]
                || yi.abs() <= 1e-12 * ymax.max(1e-300)
            {
                continue;
            }
            let sigma = if yi > 0.0 { 1.0 } else { -1.0 };
            let side_finite = is_finite_bound(if sigma > 0.0 { u[i] } else { l[i] });
            if side_finite {
                let lam = yi.abs() * self.engine.ldp.scale[i];
                self.engine.try_add(i, sigma, lam, tol);
            }
        }
        // Equality multipliers from y as well.
        for k in 0..self.engine.ws.len() {
            let i = self.engine.ws.row[k];
            if self.engine.is_eq[i] {
                self.engine.ws.lam[k] = y[i] * self.engine.ldp.scale[i];
            }
        }
        self.z_center.copy_from_slice(z);
        self.have_point = true;
        Ok(())
    }

    fn solve(&mut self) -> Result<SolveSummary, SolverError> {
        let start = Instant::now();
        let deadline = self
            .settings
            .common
            .time_limit
            .map(|t| start + Duration::from_secs_f64(t));
        if self.stale {
            self.cold_start();
        }
        if self.zero_row_infeasibility() {
            return Ok(self.summary(Status::PrimalInfeasible, 0, start));
        }
        let tol = self.tolerances();
        let max_iter = self.max_iter();
        let mut iters = 0usize;
        let mut restarted = false;
        if !self.have_point {
            self.z_center.iter_mut().for_each(|v| *v = 0.0);
        }
        let outer_limit = if self.prox {
            self.settings.max_prox_iter
        } else {
            1
        };
        let qmax = norm_inf(self.qp.q()).max(1.0);
        let mut status = Status::MaxIterations;
        // The smallest relative proximal step so far and when it was reached.
        let (mut best_step, mut best_at) = (f64::INFINITY, 0usize);
        // The previous relative step and how many steps in a row decreased.
        let (mut prev_step, mut decreasing) = (f64::INFINITY, 0usize);
        for outer in 0..outer_limit {
            self.f.copy_from_slice(self.qp.q());
            if self.prox {
                let eps = self.engine.ldp.eps;
                for j in 0..self.f.len() {
                    self.f[j] -= eps * self.z_center[j];
                }
            }
            self.transform();
            let bounds = (self.qp.l(), self.qp.u());
            let mut end = self
                .engine
                .iterate(&tol, bounds, max_iter, &mut iters, deadline);
            if end == LdpEnd::IterationLimit && !restarted {
                // A hot or warm start that cycles or stalls: restart cold once.
                restarted = true;
                self.cold_restarts += 1;
                self.cold_start();
                iters = 0;
                let bounds = (self.qp.l(), self.qp.u());
                end = self
                    .engine
                    .iterate(&tol, bounds, max_iter, &mut iters, deadline);
            }
            if self.settings.common.verbose {
                eprintln!(
                    "active-set: {end:?} after {iters} working-set changes, |W| = {}",
                    self.engine.ws.len()
                );
            }
            match end {
                LdpEnd::Optimal => {}
                LdpEnd::Infeasible => {
                    let holds = self.certificate_holds();
                    // The working set left behind is no start for a
                    // feasible problem: start the next solve cold.
                    self.stale = true;
                    self.have_point = false;
                    return Ok(if holds {
                        self.summary(Status::PrimalInfeasible, iters, start)
                    } else {
                        self.summary(Status::NumericalError, iters, start)
                    });
                }
                LdpEnd::IterationLimit | LdpEnd::TimeLimit => {
                    self.engine.primal_from_dual();
                    self.recover();
                    self.fill_y();
                    let st = if end == LdpEnd::TimeLimit {
                        Status::TimeLimit
                    } else {
                        Status::MaxIterations
                    };
                    self.stale = true;
                    return Ok(self.summary(st, iters, start));
                }
            }
            let len = self.engine.ws.len();
            self.lam_ldp[..len].copy_from_slice(&self.engine.ws.lam[..len]);
            self.recover();
            if self.settings.refine {
                self.refine();
            }
            if !self.prox {
                status = Status::Solved;
                break;
            }
            // Proximal stopping test: ε‖z − z_center‖∞.
            let eps = self.engine.ldp.eps;
            let mut step = 0.0f64;
            for j in 0..self.z.len() {
                step = step.max((self.z[j] - self.z_center[j]).abs());
            }
            self.z_center.copy_from_slice(&self.z);
            if self.settings.common.verbose {
                eprintln!(
                    "active-set: proximal step ε‖Δz‖∞ = {:.3e} (scale {:.3e})",
                    eps * step,
                    qmax.max(self.pz_norm)
                );
            }
            // The stationarity error the step leaves, relative to the size
            // of the gradient terms (‖Aᵀy‖ = ‖Pz + q‖ ≤ ‖Pz‖ + ‖q‖ there).
            let rel_step = eps * step / qmax.max(self.pz_norm);
            // prox_tol, or tighter when the solve's tolerance asks for it
            // (the final residual test holds the point to `tol`).
            if rel_step <= self.settings.prox_tol.min(0.5 * self.settings.common.tol) {
                status = Status::Solved;
                break;
            }
            // Steps that stopped shrinking are the rounding level of the
            // subproblems: within `tol` the point is as good as it gets
            // (the final residual test decides `solved`).
            // A steady slow decrease (ε far above the smallest curvature of
            // P: the steps contract by ε/(ε + λ) ≈ 1) is no stall: its
            // remaining distance is about step/(1 − rate), far above the
            // step, so it must go on (and ends at the iteration limit, not
            // at a `solved` that is not one).
            let steady = rel_step < 0.999 * prev_step;
            decreasing = if steady { decreasing + 1 } else { 0 };
            prev_step = rel_step;
            if rel_step < 0.5 * best_step {
                (best_step, best_at) = (rel_step, outer);
            } else if outer - best_at >= PROX_STALL
                && decreasing < PROX_STALL
                && rel_step <= self.settings.common.tol
            {
                status = Status::Solved;
                break;
            }
            if let Some(t) = deadline {
                if Instant::now() >= t {
                    status = Status::TimeLimit;
                    break;
                }
            }
        }
        self.fill_y();
        self.have_point = true;
        if !self.settings.refine {
            self.work_n.iter_mut().for_each(|x| *x = 0.0);
            self.qp.p().sym_upper_mul_add(&self.z, &mut self.work_n);
            self.pz_norm = norm_inf(&self.work_n);
        }
        Ok(self.summary(status, iters, start))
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
