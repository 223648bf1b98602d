//! The interior-point state shared by both Newton backends: the row
//! classification, the scaled data, the iterate, the residuals, the Newton
//! direction from the reduced KKT system, the starting point, the stopping
//! measures and the infeasibility certificates.
//!
//! # Inequality sides
//! Each finite side of a non-equality row is one inequality `g_k z ≤ h_k`
//! with a slack `s_k > 0` and a multiplier `λ_k` (`g = +A_i`, `h = u_i` for
//! an upper side, `g = −A_i`, `h = −l_i` for a lower side). Equality rows
//! (`l_i = u_i`) are linear constraints with a free multiplier. A side is
//! infinite by the rule of [`crate::rows`] (`|b| ≥ 10²⁰`), the row kinds
//! are [`RowKind`]s frozen at setup. The multiplier reported for
//! row `i` is `y_i = λ_up − λ_lo` (OSQP's convention), and `y_i` of an
//! equality row is its own multiplier.
//!
//! # The Newton direction
//! With per-side weights `w_k > 0` and biases `β_k` such that the multiplier
//! step is `Δλ_k = β_k + w_k g_k Δz` and the slack step is
//! `Δs_k = −r_{p,k} − g_k Δz`, eliminating the sides gives the reduced
//! system of [`super::kkt`] with `E_i = 1/(w_up + w_lo)` and right-hand side
//! `[−r_d; −(β_up − β_lo)/W_i]` (`−r_eq,i` for an equality row).

use crate::backend::Backend;
use crate::backends::certificates;
use crate::csc::CscMatrix;
use crate::error::SolverError;
use crate::polish::{PolishOutcome, Polisher};
use crate::qp::Qp;
use crate::rows::RowClassification;
pub(crate) use crate::rows::RowKind;
use crate::solution::{SolveSummary, Status};

use super::kkt::{Kkt, KktMethod, NONE};
use super::scaling::Scaling;

/// Stopping measures, in the units of the original (unscaled) problem.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Measures {
    /// ‖r_p‖∞ (slack form, equality rows included).
    pub pres: f64,
    /// 1 + ‖Az‖∞.
    pub pnorm: f64,
    /// ‖Pz + q + Aᵀy‖∞.
    pub dres: f64,
    /// 1 + max(‖Pz‖∞, ‖q‖∞, ‖Aᵀy‖∞).
    pub dnorm: f64,
    /// sᵀλ.
    pub comp: f64,
    /// Primal objective (with c).
    pub fp: f64,
    /// Dual objective (with c).
    pub fd: f64,
    /// Smallest multiplier of an inequality side.
    pub min_lambda: f64,
}

impl Measures {
    /// The solved test at tolerance `tol`: primal and dual residuals
    /// relative to their norms, complementarity and primal–dual objective gap
    /// relative to `max(1, |f|)`, and nonnegative multipliers.
    pub fn converged(&self, tol: f64) -> bool {
        let fscale = 1f64.max(self.fp.abs().min(self.fd.abs()));
        self.pres <= tol * self.pnorm
            && self.dres <= tol * self.dnorm
            && self.comp <= tol * 1f64.max(self.fp.abs())
            && (self.fp - self.fd).abs() <= tol * fscale
            && self.min_lambda >= 0.0
    }
}

/// The shared interior-point state.
pub(crate) struct Core {
    /// The QP as held (unscaled, after updates).
    pub qp: Qp,
    pub n: usize,
    pub m: usize,
    /// The row kinds, frozen at setup (a free row is dropped).
    classes: RowClassification,
    pub kind: Vec<RowKind>,
    pub has_u: Vec<bool>,
    pub has_l: Vec<bool>,
    /// KKT row of each row of A (NONE for a free row), and the inverse map.
    krow: Vec<usize>,
    kept: Vec<usize>,
    /// Number of inequality sides.
    pub ns: usize,
    pub sc: Scaling,
    /// Scaled data.
    pub p: CscMatrix,
    pub a: CscMatrix,
    pub q: Vec<f64>,
    pub l: Vec<f64>,
    pub u: Vec<f64>,
    pub kkt: Kkt,
    // Iterate (scaled).
    pub z: Vec<f64>,
    pub y: Vec<f64>,
    pub su: Vec<f64>,
    pub sl: Vec<f64>,
    pub lu: Vec<f64>,
    pub ll: Vec<f64>,
    // Direction.
    pub dz: Vec<f64>,
    pub dy: Vec<f64>,
    /// A multiplier vector to test as a certificate (scaled).
    cand: Vec<f64>,
    pub dsu: Vec<f64>,
    pub dsl: Vec<f64>,
    pub dlu: Vec<f64>,
    pub dll: Vec<f64>,
    // Weights and biases of the sides.
    pub wu: Vec<f64>,
    pub wl: Vec<f64>,
    pub bu: Vec<f64>,
    pub bl: Vec<f64>,
    // Residuals: rd (n), rpu / rpl per side (rpu holds r_eq on equality rows).
    pub rd: Vec<f64>,
    pub rpu: Vec<f64>,
    pub rpl: Vec<f64>,
    // Products.
    pub az: Vec<f64>,
    pub pz: Vec<f64>,
    pub aty: Vec<f64>,
    pub adz: Vec<f64>,
    pub pdz: Vec<f64>,
    pub atdy: Vec<f64>,
    e_diag: Vec<f64>,
    sol: Vec<f64>,
    // Unscaled outputs and scratch.
    pub z_out: Vec<f64>,
    pub y_out: Vec<f64>,
    pub work_n: Vec<f64>,
    pub work_m: Vec<f64>,
    /// Relative residual of the last KKT solve after refinement.
    pub last_kkt_residual: f64,
}

/// Largest `α ∈ (0, 1]`… capped at `cap`, with `x + α dx ≥ 0` over the present sides.
fn max_step(x: &[f64], dx: &[f64], present: &[bool], cap: f64) -> f64 {
    let mut alpha = cap;
    for i in 0..x.len() {
        if present[i] && dx[i] < 0.0 {
            alpha = alpha.min(-x[i] / dx[i]);
        }
    }
    alpha
}

impl Core {
    /// Classifies the rows, scales the data, assembles the KKT matrix.
    pub fn setup(
        qp: &Qp,
        equilibrate: bool,
        kkt_method: Option<KktMethod>,
    ) -> Result<Self, SolverError> {
        qp.check_solvable()?;
        let (n, m) = (qp.n(), qp.m());
        let classes = qp.row_kinds();
        let kind = classes.kinds().to_vec();
        let has_u: Vec<bool> = kind.iter().map(|k| k.has_upper()).collect();
        let has_l: Vec<bool> = kind.iter().map(|k| k.has_lower()).collect();
        let ns = has_u.iter().chain(&has_l).filter(|&&b| b).count();
        let mut krow = vec![NONE; m];
        let mut kept = Vec::new();
        for (i, k) in kind.iter().enumerate() {
            if *k != RowKind::Free {
                krow[i] = kept.len();
                kept.push(i);
            }
        }
        let nk = kept.len();
        let sc = if equilibrate {
            Scaling::ruiz(qp.p(), qp.q(), qp.a())
        } else {
            Scaling::identity(n, m)
        };
        let kkt = Kkt::new(qp.p(), qp.a(), &krow, nk, kkt_method)?;
        let dim = kkt.dim();
        let mut core = Self {
            qp: qp.clone(),
            n,
            m,
            classes,
            kind,
            has_u,
            has_l,
            krow,
            kept,
            ns,
            sc,
            p: qp.p().clone(),
            a: qp.a().clone(),
            q: vec![0.0; n],
            l: vec![0.0; m],
            u: vec![0.0; m],
            kkt,
            z: vec![0.0; n],
            y: vec![0.0; m],
            su: vec![0.0; m],
            sl: vec![0.0; m],
            lu: vec![0.0; m],
            ll: vec![0.0; m],
            dz: vec![0.0; n],
            dy: vec![0.0; m],
            cand: vec![0.0; m],
            dsu: vec![0.0; m],
            dsl: vec![0.0; m],
            dlu: vec![0.0; m],
            dll: vec![0.0; m],
            wu: vec![0.0; m],
            wl: vec![0.0; m],
            bu: vec![0.0; m],
            bl: vec![0.0; m],
            rd: vec![0.0; n],
            rpu: vec![0.0; m],
            rpl: vec![0.0; m],
            az: vec![0.0; m],
            pz: vec![0.0; n],
            aty: vec![0.0; n],
            adz: vec![0.0; m],
            pdz: vec![0.0; n],
            atdy: vec![0.0; n],
            e_diag: vec![0.0; nk],
            sol: vec![0.0; dim],
            z_out: vec![0.0; n],
            y_out: vec![0.0; m],
            work_n: vec![0.0; n],
            work_m: vec![0.0; m],
            last_kkt_residual: 0.0,
        };
        core.rescale_p();
        core.rescale_a();
        core.rescale_q();
        core.rescale_bounds();
        // One factorization and solve at setup, so that lazily created
        // scratch of the dense kernels (faer's matrix-multiply packing
        // buffers, per thread) exists before the first solve.
        core.e_diag.iter_mut().for_each(|e| *e = 1.0);
        core.kkt.set_e(&core.e_diag);
        if core.kkt.factor().is_ok() {
            core.kkt.solve(&mut core.sol);
        }
        Ok(core)
    }

    /// Rescales P from the held QP into the scaled copy and the KKT matrix.
    pub fn rescale_p(&mut self) {
        self.sc
            .scale_p(self.qp.p(), &self.qp.p().nzval, &mut self.p.nzval);
        self.kkt.set_p(&self.p, &self.p.nzval);
    }

    /// Rescales A.
    pub fn rescale_a(&mut self) {
        self.sc
            .scale_a(self.qp.a(), &self.qp.a().nzval, &mut self.a.nzval);
        self.kkt.set_a(&self.a.nzval);
    }

    /// Rescales q.
    pub fn rescale_q(&mut self) {
        self.sc.scale_q(self.qp.q(), &mut self.q);
    }

    /// Rescales the bounds.
    pub fn rescale_bounds(&mut self) {
        self.sc
            .scale_bounds(self.qp.l(), self.qp.u(), &mut self.l, &mut self.u);
    }

    /// Upper-side data of row i: (g sign, h).
    #[inline]
    fn sides(&self, i: usize) -> (bool, bool) {
        (self.has_u[i], self.has_l[i])
    }

    /// Computes Az, Pz, Aᵀy and the residuals r_d, r_p (slack form), r_eq.
    pub fn residuals(&mut self) {
        self.az.iter_mut().for_each(|x| *x = 0.0);
        self.a.mul_add(&self.z, &mut self.az);
        self.pz.iter_mut().for_each(|x| *x = 0.0);
        self.p.sym_upper_mul_add(&self.z, &mut self.pz);
        self.aty.iter_mut().for_each(|x| *x = 0.0);
        self.a.tr_mul_add(&self.y, &mut self.aty);
        for j in 0..self.n {
            self.rd[j] = self.pz[j] + self.q[j] + self.aty[j];
        }
        for i in 0..self.m {
            match self.kind[i] {
                RowKind::Free => {
                    self.rpu[i] = 0.0;
                    self.rpl[i] = 0.0;
                }
                RowKind::Equality => {
                    self.rpu[i] = self.az[i] - self.u[i];
                    self.rpl[i] = 0.0;
                }
                RowKind::Lower | RowKind::Upper | RowKind::Range => {
                    let (hu, hl) = self.sides(i);
                    self.rpu[i] = if hu {
                        self.az[i] + self.su[i] - self.u[i]
                    } else {
                        0.0
                    };
                    self.rpl[i] = if hl {
                        -self.az[i] + self.sl[i] + self.l[i]
                    } else {
                        0.0
                    };
                }
            }
        }
    }

    /// sᵀλ / (number of sides), 0 without sides (scaled).
    pub fn mu(&self) -> f64 {
        if self.ns == 0 {
            return 0.0;
        }
        let mut acc = 0.0;
        for i in 0..self.m {
            if self.has_u[i] {
                acc += self.su[i] * self.lu[i];
            }
            if self.has_l[i] {
                acc += self.sl[i] * self.ll[i];
            }
        }
        acc / self.ns as f64
    }

    /// Sets the KKT block diagonal from the weights `wu`, `wl` and factors.
    pub fn factor(&mut self) -> Result<(), SolverError> {
        for (r, &i) in self.kept.iter().enumerate() {
            self.e_diag[r] = match self.kind[i] {
                RowKind::Equality => 0.0,
                _ => {
                    let mut w = 0.0;
                    if self.has_u[i] {
                        w += self.wu[i];
                    }
                    if self.has_l[i] {
                        w += self.wl[i];
                    }
                    1.0 / w
                }
            };
        }
        if self.e_diag.iter().any(|e| !e.is_finite()) {
            return Err(SolverError::Numerical("a barrier weight vanished".into()));
        }
        self.kkt.set_e(&self.e_diag);
        self.kkt.factor()
    }

    /// Solves for the direction with the current factorization, biases `bu`,
    /// `bl` and residuals; fills dz, dy, ds, dλ and the products A dz,
    /// P dz, Aᵀ dy.
    pub fn direction(&mut self) -> Result<(), SolverError> {
        let n = self.n;
        for j in 0..n {
            self.sol[j] = -self.rd[j];
        }
        for (r, &i) in self.kept.iter().enumerate() {
            self.sol[n + r] = match self.kind[i] {
                RowKind::Equality => -self.rpu[i],
                _ => {
                    let mut c = 0.0;
                    if self.has_u[i] {
                        c += self.bu[i];
                    }
                    if self.has_l[i] {
                        c -= self.bl[i];
                    }
                    -c * self.e_diag[r]
                }
            };
        }
        self.last_kkt_residual = self.kkt.solve(&mut self.sol);
        if self.sol.iter().any(|x| !x.is_finite()) {
            return Err(SolverError::Numerical(
                "the Newton direction is not finite".into(),
            ));
        }
        self.dz.copy_from_slice(&self.sol[..n]);
        self.adz.iter_mut().for_each(|x| *x = 0.0);
        self.a.mul_add(&self.dz, &mut self.adz);
        for i in 0..self.m {
            let r = self.krow[i];
            match self.kind[i] {
                RowKind::Free => {
                    self.dy[i] = 0.0;
                }
                RowKind::Equality => {
                    self.dy[i] = self.sol[n + r];
                }
                RowKind::Lower | RowKind::Upper | RowKind::Range => {
                    // The multiplier step of the row is the solved dy (the
                    // formula β + w·g amplifies the error of g = A_i dz by the
                    // weight, huge on an active side); only the side with the
                    // smaller weight of a two-sided row uses the formula.
                    let g = self.adz[i];
                    let dyi = self.sol[n + r];
                    self.dy[i] = dyi;
                    if self.has_u[i] {
                        self.dsu[i] = -self.rpu[i] - g;
                    }
                    if self.has_l[i] {
                        self.dsl[i] = -self.rpl[i] + g;
                    }
                    match (self.has_u[i], self.has_l[i]) {
                        (true, false) => self.dlu[i] = dyi,
                        (false, true) => self.dll[i] = -dyi,
                        _ => {
                            if self.wu[i] >= self.wl[i] {
                                self.dll[i] = self.bl[i] - self.wl[i] * g;
                                self.dlu[i] = dyi + self.dll[i];
                            } else {
                                self.dlu[i] = self.bu[i] + self.wu[i] * g;
                                self.dll[i] = self.dlu[i] - dyi;
                            }
                        }
                    }
                    // On a side with a large weight (an active side, tiny
                    // slack) the slack step from the primal equation loses
                    // the accuracy of g; take it from the multiplier step,
                    // `Δs = −r_p − (Δλ − β)/w`, the same relation eliminated.
                    if self.has_u[i] && self.wu[i] > 1.0 {
                        self.dsu[i] = -self.rpu[i] - (self.dlu[i] - self.bu[i]) / self.wu[i];
                    }
                    if self.has_l[i] && self.wl[i] > 1.0 {
                        self.dsl[i] = -self.rpl[i] - (self.dll[i] - self.bl[i]) / self.wl[i];
                    }
                }
            }
        }
        self.pdz.iter_mut().for_each(|x| *x = 0.0);
        self.p.sym_upper_mul_add(&self.dz, &mut self.pdz);
        self.atdy.iter_mut().for_each(|x| *x = 0.0);
        self.a.tr_mul_add(&self.dy, &mut self.atdy);
        Ok(())
    }

    /// Largest step (capped at `cap`) keeping the slacks nonnegative.
    pub fn max_step_primal(&self, cap: f64) -> f64 {
        max_step(&self.su, &self.dsu, &self.has_u, cap).min(max_step(
            &self.sl,
            &self.dsl,
            &self.has_l,
            cap,
        ))
    }

    /// Largest step (capped at `cap`) keeping the multipliers nonnegative.
    pub fn max_step_dual(&self, cap: f64) -> f64 {
        max_step(&self.lu, &self.dlu, &self.has_u, cap).min(max_step(
            &self.ll,
            &self.dll,
            &self.has_l,
            cap,
        ))
    }

    /// Takes the step `α` along the direction.
    pub fn take_step(&mut self, alpha: f64) {
        for j in 0..self.n {
            self.z[j] += alpha * self.dz[j];
        }
        for i in 0..self.m {
            self.y[i] += alpha * self.dy[i];
            if self.has_u[i] {
                self.su[i] += alpha * self.dsu[i];
                self.lu[i] += alpha * self.dlu[i];
            }
            if self.has_l[i] {
                self.sl[i] += alpha * self.dsl[i];
                self.ll[i] += alpha * self.dll[i];
            }
        }
    }

    /// The starting point: the regularized least-squares point of the
    /// barrier-free problem with unit weights (`[P, Aᵀ; A, −E][z; y] = [−q; h̃]`),
    /// slacks `s = h − g z` and multipliers `λ = −s`, both shifted into the
    /// interior with Mehrotra's two shifts.
    pub fn initial_point(&mut self) -> Result<(), SolverError> {
        for i in 0..self.m {
            self.wu[i] = 1.0;
            self.wl[i] = 1.0;
        }
        self.factor()?;
        let n = self.n;
        for j in 0..n {
            self.sol[j] = -self.q[j];
        }
        for (r, &i) in self.kept.iter().enumerate() {
            self.sol[n + r] = match self.kind[i] {
                RowKind::Equality => self.u[i],
                _ => {
                    let mut h = 0.0;
                    if self.has_u[i] {
                        h += self.u[i];
                    }
                    if self.has_l[i] {
                        h += self.l[i];
                    }
                    h * self.e_diag[r]
                }
            };
        }
        self.kkt.solve(&mut self.sol);
        if self.sol.iter().any(|x| !x.is_finite()) {
            return Err(SolverError::Numerical(
                "the starting point is not finite".into(),
            ));
        }
        self.z.copy_from_slice(&self.sol[..n]);
        self.az.iter_mut().for_each(|x| *x = 0.0);
        self.a.mul_add(&self.z, &mut self.az);
        let (mut min_s, mut min_l) = (f64::INFINITY, f64::INFINITY);
        for i in 0..self.m {
            self.y[i] = match self.kind[i] {
                RowKind::Equality => self.sol[n + self.krow[i]],
                _ => 0.0,
            };
            if self.has_u[i] {
                self.su[i] = self.u[i] - self.az[i];
                self.lu[i] = -self.su[i];
                min_s = min_s.min(self.su[i]);
                min_l = min_l.min(self.lu[i]);
            }
            if self.has_l[i] {
                self.sl[i] = self.az[i] - self.l[i];
                self.ll[i] = -self.sl[i];
                min_s = min_s.min(self.sl[i]);
                min_l = min_l.min(self.ll[i]);
            }
        }
        if self.ns > 0 {
            let ds = (-1.5 * min_s).max(0.0);
            let dl = (-1.5 * min_l).max(0.0);
            let (mut sl_dot, mut sum_s, mut sum_l) = (0.0, 0.0, 0.0);
            self.for_each_side(|s, l| {
                *s += ds;
                *l += dl;
            });
            for i in 0..self.m {
                if self.has_u[i] {
                    sl_dot += self.su[i] * self.lu[i];
                    sum_s += self.su[i];
                    sum_l += self.lu[i];
                }
                if self.has_l[i] {
                    sl_dot += self.sl[i] * self.ll[i];
                    sum_s += self.sl[i];
                    sum_l += self.ll[i];
                }
            }
            let (ds2, dl2) = if sl_dot > 0.0 && sum_s > 0.0 && sum_l > 0.0 {
                (0.5 * sl_dot / sum_l, 0.5 * sl_dot / sum_s)
            } else {
                (1.0, 1.0)
            };
            self.for_each_side(|s, l| {
                *s = (*s + ds2).max(1e-8);
                *l = (*l + dl2).max(1e-8);
            });
            self.sync_y();
        }
        Ok(())
    }

    fn for_each_side(&mut self, mut f: impl FnMut(&mut f64, &mut f64)) {
        for i in 0..self.m {
            if self.has_u[i] {
                f(&mut self.su[i], &mut self.lu[i]);
            }
            if self.has_l[i] {
                f(&mut self.sl[i], &mut self.ll[i]);
            }
        }
    }

    /// Sets `y_i = λ_up − λ_lo` on the inequality rows.
    pub fn sync_y(&mut self) {
        for i in 0..self.m {
            if self.kind[i].is_inequality() {
                let mut v = 0.0;
                if self.has_u[i] {
                    v += self.lu[i];
                }
                if self.has_l[i] {
                    v -= self.ll[i];
                }
                self.y[i] = v;
            }
        }
    }

    /// The stopping measures at the current iterate (after [`Core::residuals`]).
    pub fn measures(&self) -> Measures {
        let (c, d, e) = (self.sc.c, &self.sc.d, &self.sc.e);
        let mut m = Measures {
            pnorm: 1.0,
            dnorm: 1.0,
            min_lambda: f64::INFINITY,
            ..Default::default()
        };
        let mut zpz = 0.0;
        let mut qz = 0.0;
        for j in 0..self.n {
            let s = 1.0 / (c * d[j]);
            m.dres = m.dres.max((self.rd[j] * s).abs());
            m.dnorm = m
                .dnorm
                .max(1.0 + (self.pz[j] * s).abs())
                .max(1.0 + (self.q[j] * s).abs())
                .max(1.0 + (self.aty[j] * s).abs());
            zpz += self.z[j] * self.pz[j];
            qz += self.q[j] * self.z[j];
        }
        // Dual objective: −½zᵀPz − Σ h λ − bᵀy_eq.
        let mut hl = 0.0;
        for i in 0..self.m {
            let inv = 1.0 / e[i];
            match self.kind[i] {
                RowKind::Free => {}
                RowKind::Equality => {
                    m.pres = m.pres.max((self.rpu[i] * inv).abs());
                    m.pnorm = m.pnorm.max(1.0 + (self.az[i] * inv).abs());
                    hl += self.u[i] * self.y[i];
                }
                RowKind::Lower | RowKind::Upper | RowKind::Range => {
                    m.pnorm = m.pnorm.max(1.0 + (self.az[i] * inv).abs());
                    if self.has_u[i] {
                        m.pres = m.pres.max((self.rpu[i] * inv).abs());
                        m.comp += self.su[i] * self.lu[i];
                        hl += self.u[i] * self.lu[i];
                        m.min_lambda = m.min_lambda.min(self.lu[i]);
                    }
                    if self.has_l[i] {
                        m.pres = m.pres.max((self.rpl[i] * inv).abs());
                        m.comp += self.sl[i] * self.ll[i];
                        hl -= self.l[i] * self.ll[i];
                        m.min_lambda = m.min_lambda.min(self.ll[i]);
                    }
                }
            }
        }
        m.comp /= c;
        m.fp = (0.5 * zpz + qz) / c + self.qp.c();
        m.fd = (-0.5 * zpz - hl) / c + self.qp.c();
        m
    }

    /// Writes the unscaled `z = D z̄`, `y = E ȳ / c` into the outputs.
    pub fn unscale(&mut self) {
        for j in 0..self.n {
            self.z_out[j] = self.sc.d[j] * self.z[j];
        }
        for i in 0..self.m {
            self.y_out[i] = self.sc.e[i] * self.y[i] / self.sc.c;
        }
    }

    /// Writes the unscaled `z = D z̄` only (y holds a certificate).
    pub fn unscale_z(&mut self) {
        for j in 0..self.n {
            self.z_out[j] = self.sc.d[j] * self.z[j];
        }
    }

    /// Whether `v` (scaled multipliers, one per row) certifies primal
    /// infeasibility ([`crate::backends::certificates`], checked in unscaled
    /// units on `y = E v`). On success the unscaled certificate, normalized
    /// to `‖y‖∞ = 1`, is left in `y_out`.
    pub fn primal_certificate(&mut self, which: Which, eps: f64) -> bool {
        let v = match which {
            Which::Iterate => &self.y,
            Which::Direction => &self.dy,
            Which::Candidate => &self.cand,
        };
        for i in 0..self.m {
            self.y_out[i] = self.sc.e[i] * v[i];
        }
        let found = certificates::primal_infeasible(&self.qp, &self.y_out, eps);
        if found {
            certificates::normalize(&mut self.y_out);
        }
        found
    }

    /// [`Core::primal_certificate`] of multipliers `y` in the units of the
    /// problem (OSQP's sign convention), found outside the iteration (the
    /// phase-I problem of the barrier method).
    pub fn primal_certificate_of(&mut self, y: &[f64], eps: f64) -> bool {
        for i in 0..self.m {
            self.cand[i] = self.sc.c * y[i] / self.sc.e[i];
        }
        self.primal_certificate(Which::Candidate, eps)
    }

    /// Whether `x` (the scaled primal iterate or direction) certifies dual
    /// infeasibility ([`crate::backends::certificates`], checked in unscaled
    /// units on `D x`). On success the unscaled direction, normalized to
    /// `‖z‖∞ = 1`, is left in `z_out`.
    pub fn dual_certificate(&mut self, which: Which, eps: f64) -> bool {
        let x = match which {
            Which::Iterate => &self.z,
            Which::Direction => &self.dz,
            // Only multipliers are handed in from outside.
            Which::Candidate => return false,
        };
        for j in 0..self.n {
            self.z_out[j] = self.sc.d[j] * x[j];
        }
        let found = certificates::dual_infeasible(
            &self.qp,
            &self.z_out,
            eps,
            &mut self.work_n,
            &mut self.work_m,
        );
        if found {
            certificates::normalize(&mut self.z_out);
        }
        found
    }

    /// Replaces q (checked) and its scaled copy.
    pub fn update_q(&mut self, q: &[f64]) -> Result<(), SolverError> {
        self.qp.set_q(q)?;
        self.rescale_q();
        Ok(())
    }

    /// Replaces the bounds (checked, classification frozen at setup).
    pub fn update_bounds(
        &mut self,
        l: &[f64],
        u: &[f64],
        backend: Backend,
    ) -> Result<(), SolverError> {
        self.classes.check_update(l, u, backend)?;
        self.qp.set_bounds(l, u)?;
        self.rescale_bounds();
        Ok(())
    }

    /// Replaces P's values (checked, pattern frozen).
    pub fn update_p_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.qp.set_p_values(values)?;
        self.rescale_p();
        Ok(())
    }

    /// Replaces A's values (checked, pattern frozen).
    pub fn update_a_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.qp.set_a_values(values)?;
        self.rescale_a();
        Ok(())
    }

    /// Ends a solve on a numerical breakdown `e` (printed when `verbose`):
    /// no point (z and y NaN); returns the status `numerical_error`.
    pub fn breakdown(&mut self, e: &SolverError, backend: Backend, verbose: bool) -> Status {
        if verbose {
            eprintln!("{backend}: numerical breakdown: {e}");
        }
        self.z_out.iter_mut().for_each(|v| *v = f64::NAN);
        self.y_out.iter_mut().for_each(|v| *v = f64::NAN);
        Status::NumericalError
    }

    /// Polishes the returned point ([`crate::polish`]) when there is a
    /// polisher and the status has a point worth polishing (`solved`,
    /// `solved_inaccurate`, `max_iterations`); an accepted point makes the
    /// status `solved`. Returns the status and whether the point was polished.
    pub fn polish(
        &mut self,
        polisher: Option<&mut Polisher>,
        status: Status,
        tol: f64,
        verbose: bool,
        backend: Backend,
    ) -> (Status, bool) {
        let Some(polisher) = polisher else {
            return (status, false);
        };
        if !matches!(
            status,
            Status::Solved | Status::SolvedInaccurate | Status::MaxIterations
        ) {
            return (status, false);
        }
        let outcome = polisher.polish(&self.qp, tol, &mut self.z_out, &mut self.y_out);
        if verbose {
            eprintln!("{backend}: polishing: {outcome:?}");
        }
        if outcome == PolishOutcome::Accepted {
            (Status::Solved, true)
        } else {
            (status, false)
        }
    }

    /// The summary of a solve that ended with `status`: objective and
    /// residuals from our own code at the unscaled `(z, y)` when the status
    /// has a solution, NaN otherwise.
    pub fn summary(
        &mut self,
        status: Status,
        iterations: usize,
        setup_time_s: f64,
        solve_time_s: f64,
    ) -> SolveSummary {
        let evaluation = self.qp.evaluate_if(
            status.has_solution(),
            &self.z_out,
            &self.y_out,
            &mut self.work_n,
            &mut self.work_m,
        );
        SolveSummary::evaluated(
            status,
            iterations,
            setup_time_s,
            solve_time_s,
            evaluation,
            false,
        )
    }
}

/// Which vector an infeasibility test looks at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Which {
    /// The current iterate (y or z).
    Iterate,
    /// The last Newton direction (Δy or Δz).
    Direction,
    /// Multipliers handed in by [`Core::primal_certificate_of`] (primal test only).
    Candidate,
}
