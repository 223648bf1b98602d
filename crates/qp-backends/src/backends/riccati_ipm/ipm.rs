//! The interior-point state and loop of `riccati-ipm`: the iterate, the
//! residuals, the Newton direction through the Riccati recursion, the cold
//! and warm starting points, the stopping measures and the Mehrotra loop.
//!
//! Each finite side of a bound row is one inequality with a slack `s > 0`
//! and a multiplier `λ > 0` (`A_i z + s_u = u_i`, `−A_i z + s_l = −l_i`);
//! the dynamics rows are equalities with a free multiplier π. The reported
//! multiplier of a bound row is `y_i = λ_u − λ_l`, of a dynamics row `π_i`.

use std::time::Instant;

use crate::backends::certificates;
use crate::backends::newton::ipm::Measures;
use crate::error::SolverError;
use crate::qp::Qp;
use crate::solution::{SolveSummary, Status};

use super::riccati::Riccati;
use super::settings::RiccatiIpmSettings;
use super::stage_data::{RowRole, StageData};

/// Largest `α ≤ cap` with `x + α dx ≥ 0` over the present sides.
fn max_step(x: &[f64], dx: &[f64], present: &[bool], cap: f64) -> f64 {
    let mut alpha = cap;
    for i in 0..x.len() {
        if present[i] && dx[i] < 0.0 {
            alpha = alpha.min(-x[i] / dx[i]);
        }
    }
    alpha
}

/// The interior-point state.
pub(crate) struct Ipm {
    /// The QP as held (after updates).
    pub qp: Qp,
    pub data: StageData,
    ric: Riccati,
    n: usize,
    m: usize,
    /// Number of inequality sides.
    ns: usize,
    // Iterate.
    z: Vec<f64>,
    y: Vec<f64>,
    su: Vec<f64>,
    sl: Vec<f64>,
    lu: Vec<f64>,
    ll: Vec<f64>,
    // Direction.
    dz: Vec<f64>,
    dy: Vec<f64>,
    dsu: Vec<f64>,
    dsl: Vec<f64>,
    dlu: Vec<f64>,
    dll: Vec<f64>,
    // Affine directions kept for the corrector.
    aff_su: Vec<f64>,
    aff_sl: Vec<f64>,
    aff_lu: Vec<f64>,
    aff_ll: Vec<f64>,
    // Side weights λ/s, biases, row weights W = w_u + w_l, row biases β.
    wu: Vec<f64>,
    wl: Vec<f64>,
    bu: Vec<f64>,
    bl: Vec<f64>,
    wrow: Vec<f64>,
    beta: Vec<f64>,
    // Residuals: r_d (n); r_p per side (rpu holds r_eq on dynamics rows).
    rd: Vec<f64>,
    rpu: Vec<f64>,
    rpl: Vec<f64>,
    // Products.
    az: Vec<f64>,
    pz: Vec<f64>,
    aty: Vec<f64>,
    adz: Vec<f64>,
    // Right-hand sides of the stage LQ problem: gradient (n), dynamics (m).
    h: Vec<f64>,
    c: Vec<f64>,
    // Outputs and scratch.
    pub z_out: Vec<f64>,
    pub y_out: Vec<f64>,
    work_n: Vec<f64>,
    work_m: Vec<f64>,
    // The warm start of the next solve.
    ws_z: Vec<f64>,
    ws_y: Vec<f64>,
    ws_pending: bool,
}

impl Ipm {
    /// Extracts the stage data and allocates every buffer.
    pub fn setup(qp: &Qp, data: StageData) -> Self {
        let (n, m) = (qp.n(), qp.m());
        let ns = (0..m)
            .filter(|&i| data.role[i] == RowRole::Bound)
            .map(|i| data.has_u[i] as usize + data.has_l[i] as usize)
            .sum();
        let ric = Riccati::new(&data);
        let zn = || vec![0.0; n];
        let zm = || vec![0.0; m];
        Self {
            qp: qp.clone(),
            data,
            ric,
            n,
            m,
            ns,
            z: zn(),
            y: zm(),
            su: zm(),
            sl: zm(),
            lu: zm(),
            ll: zm(),
            dz: zn(),
            dy: zm(),
            dsu: zm(),
            dsl: zm(),
            dlu: zm(),
            dll: zm(),
            aff_su: zm(),
            aff_sl: zm(),
            aff_lu: zm(),
            aff_ll: zm(),
            wu: zm(),
            wl: zm(),
            bu: zm(),
            bl: zm(),
            wrow: zm(),
            beta: zm(),
            rd: zn(),
            rpu: zm(),
            rpl: zm(),
            az: zm(),
            pz: zn(),
            aty: zn(),
            adz: zm(),
            h: zn(),
            c: zm(),
            z_out: zn(),
            y_out: zm(),
            work_n: zn(),
            work_m: zm(),
            ws_z: zn(),
            ws_y: zm(),
            ws_pending: false,
        }
    }

    /// Stores `(z, y)` as the start of the next solve (lengths and
    /// finiteness checked by the caller).
    pub fn set_warm_start(&mut self, z: &[f64], y: &[f64]) {
        self.ws_z.copy_from_slice(z);
        self.ws_y.copy_from_slice(y);
        self.ws_pending = true;
    }

    /// Computes Az, Pz, Aᵀy and the residuals r_d, r_p (slack form), r_eq.
    fn residuals(&mut self) {
        let (l, u) = (self.qp.l(), self.qp.u());
        self.az.iter_mut().for_each(|x| *x = 0.0);
        self.qp.a().mul_add(&self.z, &mut self.az);
        self.pz.iter_mut().for_each(|x| *x = 0.0);
        self.qp.p().sym_upper_mul_add(&self.z, &mut self.pz);
        self.aty.iter_mut().for_each(|x| *x = 0.0);
        self.qp.a().tr_mul_add(&self.y, &mut self.aty);
        let q = self.qp.q();
        for j in 0..self.n {
            self.rd[j] = self.pz[j] + q[j] + self.aty[j];
        }
        for i in 0..self.m {
            match self.data.role[i] {
                RowRole::Free => {
                    self.rpu[i] = 0.0;
                    self.rpl[i] = 0.0;
                }
                RowRole::Dynamics { .. } => {
                    self.rpu[i] = self.az[i] - u[i];
                    self.rpl[i] = 0.0;
                }
                RowRole::Bound => {
                    self.rpu[i] = if self.data.has_u[i] {
                        self.az[i] + self.su[i] - u[i]
                    } else {
                        0.0
                    };
                    self.rpl[i] = if self.data.has_l[i] {
                        -self.az[i] + self.sl[i] + l[i]
                    } else {
                        0.0
                    };
                }
            }
        }
    }

    /// sᵀλ / (number of sides), 0 without sides.
    fn mu(&self) -> f64 {
        if self.ns == 0 {
            return 0.0;
        }
        let mut acc = 0.0;
        for i in 0..self.m {
            if self.data.has_u[i] {
                acc += self.su[i] * self.lu[i];
            }
            if self.data.has_l[i] {
                acc += self.sl[i] * self.ll[i];
            }
        }
        acc / self.ns as f64
    }

    /// Row weights from the side weights, and the factorization.
    fn factor(&mut self) -> Result<(), SolverError> {
        for i in 0..self.m {
            let mut w = 0.0;
            if self.data.has_u[i] {
                w += self.wu[i];
            }
            if self.data.has_l[i] {
                w += self.wl[i];
            }
            self.wrow[i] = w;
        }
        if self.wrow.iter().any(|w| !w.is_finite()) {
            return Err(SolverError::Numerical(
                "a barrier weight is not finite".into(),
            ));
        }
        self.ric.factor(&self.data, &self.wrow)
    }

    /// Solves the stage LQ problem with gradient `h` and dynamics offsets
    /// `c` into `dz` (and π into `dy` on the dynamics rows).
    fn solve_lq(&mut self) -> Result<(), SolverError> {
        self.ric
            .solve(&self.data, &self.h, &self.c, &mut self.dz, &mut self.dy);
        if self.dz.iter().any(|x| !x.is_finite()) {
            return Err(SolverError::Numerical(
                "the Newton direction is not finite".into(),
            ));
        }
        Ok(())
    }

    /// The direction for the side biases `bu`, `bl` (`Δλ_u = b_u + w_u A_iΔz`,
    /// `Δλ_l = b_l − w_l A_iΔz`): fills Δz, Δy, Δs, Δλ.
    fn direction(&mut self) -> Result<(), SolverError> {
        for i in 0..self.m {
            self.beta[i] = 0.0;
            self.c[i] = 0.0;
            match self.data.role[i] {
                RowRole::Bound => {
                    if self.data.has_u[i] {
                        self.beta[i] += self.bu[i];
                    }
                    if self.data.has_l[i] {
                        self.beta[i] -= self.bl[i];
                    }
                }
                RowRole::Dynamics { .. } => self.c[i] = -self.rpu[i],
                RowRole::Free => {}
            }
        }
        self.h.copy_from_slice(&self.rd);
        self.qp.a().tr_mul_add(&self.beta, &mut self.h);
        self.solve_lq()?;
        self.adz.iter_mut().for_each(|x| *x = 0.0);
        self.qp.a().mul_add(&self.dz, &mut self.adz);
        for i in 0..self.m {
            match self.data.role[i] {
                RowRole::Free => self.dy[i] = 0.0,
                RowRole::Dynamics { .. } => {}
                RowRole::Bound => {
                    let g = self.adz[i];
                    let mut dyi = 0.0;
                    if self.data.has_u[i] {
                        self.dlu[i] = self.bu[i] + self.wu[i] * g;
                        self.dsu[i] = -self.rpu[i] - g;
                        dyi += self.dlu[i];
                    }
                    if self.data.has_l[i] {
                        self.dll[i] = self.bl[i] - self.wl[i] * g;
                        self.dsl[i] = -self.rpl[i] + g;
                        dyi -= self.dll[i];
                    }
                    self.dy[i] = dyi;
                }
            }
        }
        Ok(())
    }

    fn max_step_primal(&self, cap: f64) -> f64 {
        let (hu, hl) = (&self.data.has_u, &self.data.has_l);
        max_step(&self.su, &self.dsu, hu, cap).min(max_step(&self.sl, &self.dsl, hl, cap))
    }

    fn max_step_dual(&self, cap: f64) -> f64 {
        let (hu, hl) = (&self.data.has_u, &self.data.has_l);
        max_step(&self.lu, &self.dlu, hu, cap).min(max_step(&self.ll, &self.dll, hl, cap))
    }

    fn take_step(&mut self, alpha: f64) {
        for j in 0..self.n {
            self.z[j] += alpha * self.dz[j];
        }
        for i in 0..self.m {
            self.y[i] += alpha * self.dy[i];
            if self.data.has_u[i] {
                self.su[i] += alpha * self.dsu[i];
                self.lu[i] += alpha * self.dlu[i];
            }
            if self.data.has_l[i] {
                self.sl[i] += alpha * self.dsl[i];
                self.ll[i] += alpha * self.dll[i];
            }
        }
    }

    /// Sets `y_i = λ_u − λ_l` on the bound rows.
    fn sync_y(&mut self) {
        for i in 0..self.m {
            if self.data.role[i] == RowRole::Bound {
                let mut v = 0.0;
                if self.data.has_u[i] {
                    v += self.lu[i];
                }
                if self.data.has_l[i] {
                    v -= self.ll[i];
                }
                self.y[i] = v;
            }
        }
    }

    /// The cold start: the minimizer of `½zᵀPz + qᵀz + ½Σ‖A_i z − bound‖²`
    /// over the finite sides, subject to the dynamics (one Riccati solve with
    /// unit side weights), slacks `s = h − g z` and multipliers `λ = −s`,
    /// both shifted into the interior with Mehrotra's two shifts.
    fn cold_point(&mut self) -> Result<(), SolverError> {
        for i in 0..self.m {
            let (l, u) = (self.qp.l(), self.qp.u());
            self.wu[i] = 1.0;
            self.wl[i] = 1.0;
            self.beta[i] = 0.0;
            self.c[i] = 0.0;
            match self.data.role[i] {
                RowRole::Bound => {
                    if self.data.has_u[i] {
                        self.beta[i] -= u[i];
                    }
                    if self.data.has_l[i] {
                        self.beta[i] -= l[i];
                    }
                }
                RowRole::Dynamics { .. } => self.c[i] = u[i],
                RowRole::Free => {}
            }
        }
        self.factor()?;
        self.h.copy_from_slice(self.qp.q());
        self.qp.a().tr_mul_add(&self.beta, &mut self.h);
        self.solve_lq()?;
        self.z.copy_from_slice(&self.dz);
        let (l, u) = (self.qp.l(), self.qp.u());
        for i in 0..self.m {
            self.y[i] = match self.data.role[i] {
                RowRole::Dynamics { .. } => self.dy[i],
                _ => 0.0,
            };
        }
        self.az.iter_mut().for_each(|x| *x = 0.0);
        self.qp.a().mul_add(&self.z, &mut self.az);
        let (mut min_s, mut min_l) = (f64::INFINITY, f64::INFINITY);
        for i in 0..self.m {
            if self.data.has_u[i] {
                self.su[i] = u[i] - self.az[i];
                self.lu[i] = -self.su[i];
                min_s = min_s.min(self.su[i]);
                min_l = min_l.min(self.lu[i]);
            }
            if self.data.has_l[i] {
                self.sl[i] = self.az[i] - l[i];
                self.ll[i] = -self.sl[i];
                min_s = min_s.min(self.sl[i]);
                min_l = min_l.min(self.ll[i]);
            }
        }
        if self.ns > 0 {
            let ds = (-1.5 * min_s).max(0.0);
            let dl = (-1.5 * min_l).max(0.0);
            self.for_each_side(|s, l| {
                *s += ds;
                *l += dl;
            });
            let (mut sl_dot, mut sum_s, mut sum_l) = (0.0, 0.0, 0.0);
            self.for_each_side(|s, l| {
                sl_dot += *s * *l;
                sum_s += *s;
                sum_l += *l;
            });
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

    /// The warm start: z and the dynamics multipliers as given, slacks
    /// `s = h − g z` and multipliers from y (`λ_u = y⁺`, `λ_l = y⁻`), each
    /// clipped to at least `margin` (away from the boundary of s, λ ≥ 0).
    fn warm_point(&mut self, margin: f64) {
        let (l, u) = (self.qp.l(), self.qp.u());
        self.z.copy_from_slice(&self.ws_z);
        self.az.iter_mut().for_each(|x| *x = 0.0);
        self.qp.a().mul_add(&self.z, &mut self.az);
        for i in 0..self.m {
            let yi = self.ws_y[i];
            match self.data.role[i] {
                RowRole::Dynamics { .. } => self.y[i] = yi,
                RowRole::Free => self.y[i] = 0.0,
                RowRole::Bound => {
                    if self.data.has_u[i] {
                        self.su[i] = (u[i] - self.az[i]).max(margin);
                        self.lu[i] = yi.max(0.0).max(margin);
                    }
                    if self.data.has_l[i] {
                        self.sl[i] = (self.az[i] - l[i]).max(margin);
                        self.ll[i] = (-yi).max(0.0).max(margin);
                    }
                }
            }
        }
        self.sync_y();
    }

    fn for_each_side(&mut self, mut f: impl FnMut(&mut f64, &mut f64)) {
        for i in 0..self.m {
            if self.data.has_u[i] {
                f(&mut self.su[i], &mut self.lu[i]);
            }
            if self.data.has_l[i] {
                f(&mut self.sl[i], &mut self.ll[i]);
            }
        }
    }

    /// The stopping measures at the current iterate (after `residuals`).
    fn measures(&self) -> Measures {
        let (l, u) = (self.qp.l(), self.qp.u());
        let q = self.qp.q();
        let mut m = Measures {
            pnorm: 1.0,
            dnorm: 1.0,
            min_lambda: f64::INFINITY,
            ..Default::default()
        };
        let (mut zpz, mut qz) = (0.0, 0.0);
        for j in 0..self.n {
            m.dres = m.dres.max(self.rd[j].abs());
            m.dnorm = m
                .dnorm
                .max(1.0 + self.pz[j].abs())
                .max(1.0 + q[j].abs())
                .max(1.0 + self.aty[j].abs());
            zpz += self.z[j] * self.pz[j];
            qz += q[j] * self.z[j];
        }
        // Dual objective: −½zᵀPz − Σ h λ − bᵀπ.
        let mut hl = 0.0;
        for i in 0..self.m {
            match self.data.role[i] {
                RowRole::Free => {}
                RowRole::Dynamics { .. } => {
                    m.pres = m.pres.max(self.rpu[i].abs());
                    m.pnorm = m.pnorm.max(1.0 + self.az[i].abs());
                    hl += u[i] * self.y[i];
                }
                RowRole::Bound => {
                    m.pnorm = m.pnorm.max(1.0 + self.az[i].abs());
                    if self.data.has_u[i] {
                        m.pres = m.pres.max(self.rpu[i].abs());
                        m.comp += self.su[i] * self.lu[i];
                        hl += u[i] * self.lu[i];
                        m.min_lambda = m.min_lambda.min(self.lu[i]);
                    }
                    if self.data.has_l[i] {
                        m.pres = m.pres.max(self.rpl[i].abs());
                        m.comp += self.sl[i] * self.ll[i];
                        hl -= l[i] * self.ll[i];
                        m.min_lambda = m.min_lambda.min(self.ll[i]);
                    }
                }
            }
        }
        m.fp = 0.5 * zpz + qz + self.qp.c();
        m.fd = -0.5 * zpz - hl + self.qp.c();
        m
    }

    fn publish(&mut self) {
        self.z_out.copy_from_slice(&self.z);
        self.y_out.copy_from_slice(&self.y);
    }

    /// Whether the multipliers (`Iterate`) or their step (`Direction`)
    /// certify primal infeasibility; the certificate is left in `y_out`.
    fn primal_certificate(&mut self, direction: bool, eps: f64) -> bool {
        self.y_out
            .copy_from_slice(if direction { &self.dy } else { &self.y });
        certificates::primal_infeasible(&self.qp, &mut self.y_out, eps, &mut self.work_n)
    }

    /// Whether the iterate or its step certifies dual infeasibility; the ray
    /// is left in `z_out`.
    fn dual_certificate(&mut self, direction: bool, eps: f64) -> bool {
        self.z_out
            .copy_from_slice(if direction { &self.dz } else { &self.z });
        certificates::dual_infeasible(
            &self.qp,
            &mut self.z_out,
            eps,
            &mut self.work_n,
            &mut self.work_m,
        )
    }

    /// The Mehrotra predictor–corrector loop (see the module docs of the
    /// backend): returns the status and the iteration count; the point is in
    /// `z_out`, `y_out`.
    pub fn run(
        &mut self,
        settings: &RiccatiIpmSettings,
        start: &Instant,
    ) -> Result<(Status, usize), SolverError> {
        let tol = settings.common.tol;
        let inacc_tol = tol.sqrt().max(tol);
        let eps_inf = settings.infeasibility_tol;
        let tau = settings.step_fraction;
        let max_iter = settings.common.max_iter_or(100);
        let time_limit = settings.common.time_limit;
        let verbose = settings.common.verbose;
        if std::mem::take(&mut self.ws_pending) {
            self.warm_point(settings.warm_start_margin);
        } else {
            self.cold_point()?;
        }
        let mut iter = 0;
        let mut stalls = 0;
        let mut last_alpha = 1.0;
        loop {
            self.residuals();
            let meas = self.measures();
            if meas.converged(tol) {
                self.publish();
                return Ok((Status::Solved, iter));
            }
            if iter > 0 {
                if self.primal_certificate(false, eps_inf) || self.primal_certificate(true, eps_inf)
                {
                    self.z_out.copy_from_slice(&self.z);
                    return Ok((Status::PrimalInfeasible, iter));
                }
                if self.dual_certificate(false, eps_inf) || self.dual_certificate(true, eps_inf) {
                    return Ok((Status::DualInfeasible, iter));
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
                self.publish();
                let status = if meas.converged(inacc_tol) {
                    Status::SolvedInaccurate
                } else {
                    status
                };
                return Ok((status, iter));
            }
            iter += 1;
            let mu = self.mu();
            for i in 0..self.m {
                if self.data.has_u[i] {
                    self.wu[i] = self.lu[i] / self.su[i];
                }
                if self.data.has_l[i] {
                    self.wl[i] = self.ll[i] / self.sl[i];
                }
            }
            if let Err(e) = self.factor() {
                if verbose {
                    eprintln!("riccati-ipm {iter:3} factorization failed: {e}");
                }
                if iter > 1 {
                    self.publish();
                    let st = if meas.converged(inacc_tol) {
                        Status::SolvedInaccurate
                    } else {
                        Status::NumericalError
                    };
                    return Ok((st, iter));
                }
                return Err(e);
            }
            // Predictor: r_c = sλ, Δλ = w (±g + r_p) − λ.
            for i in 0..self.m {
                if self.data.has_u[i] {
                    self.bu[i] = self.lu[i] * (self.rpu[i] / self.su[i] - 1.0);
                }
                if self.data.has_l[i] {
                    self.bl[i] = self.ll[i] * (self.rpl[i] / self.sl[i] - 1.0);
                }
            }
            self.direction()?;
            if self.ns > 0 {
                let ap = self.max_step_primal(1.0);
                let ad = self.max_step_dual(1.0);
                let mut mu_aff = 0.0;
                for i in 0..self.m {
                    if self.data.has_u[i] {
                        mu_aff += (self.su[i] + ap * self.dsu[i]) * (self.lu[i] + ad * self.dlu[i]);
                    }
                    if self.data.has_l[i] {
                        mu_aff += (self.sl[i] + ap * self.dsl[i]) * (self.ll[i] + ad * self.dll[i]);
                    }
                }
                mu_aff /= self.ns as f64;
                let mut sigma = if mu > 0.0 {
                    (mu_aff / mu).clamp(0.0, 1.0).powi(3)
                } else {
                    0.0
                };
                if last_alpha < 0.1 {
                    sigma = sigma.max(0.5);
                }
                self.aff_su.copy_from_slice(&self.dsu);
                self.aff_sl.copy_from_slice(&self.dsl);
                self.aff_lu.copy_from_slice(&self.dlu);
                self.aff_ll.copy_from_slice(&self.dll);
                // Corrector: r_c = sλ + Δs_aff Δλ_aff − σμ, b = (−r_c + λ r_p)/s.
                let smu = sigma * mu;
                for i in 0..self.m {
                    if self.data.has_u[i] {
                        let rc = self.su[i] * self.lu[i] + self.aff_su[i] * self.aff_lu[i] - smu;
                        self.bu[i] = (-rc + self.lu[i] * self.rpu[i]) / self.su[i];
                    }
                    if self.data.has_l[i] {
                        let rc = self.sl[i] * self.ll[i] + self.aff_sl[i] * self.aff_ll[i] - smu;
                        self.bl[i] = (-rc + self.ll[i] * self.rpl[i]) / self.sl[i];
                    }
                }
                self.direction()?;
            }
            let amax = self
                .max_step_primal(f64::INFINITY)
                .min(self.max_step_dual(f64::INFINITY));
            let alpha = (tau * amax).min(1.0);
            if verbose {
                eprintln!(
                    "riccati-ipm {iter:3} pres {:9.2e}/{:9.2e} dres {:9.2e}/{:9.2e} comp {:9.2e} fp {:14.7e} fd {:14.7e} mu {:9.2e} alpha {:9.2e} shifts {}",
                    meas.pres, meas.pnorm, meas.dres, meas.dnorm, meas.comp, meas.fp, meas.fd, mu, alpha, self.ric.shifts
                );
            }
            if alpha.is_nan() || alpha <= 1e-10 {
                stalls += 1;
            } else {
                stalls = 0;
            }
            self.take_step(alpha);
            last_alpha = alpha;
        }
    }

    /// The summary of a solve that ended with `status`: objective and
    /// residuals from [`Qp::evaluate_with`] at `(z_out, y_out)` when the
    /// status has a solution, NaN otherwise.
    pub fn summary(
        &mut self,
        status: Status,
        iterations: usize,
        setup_time_s: f64,
        solve_time_s: f64,
    ) -> SolveSummary {
        let (objective, res) = if status.has_solution() {
            self.qp
                .evaluate_with(&self.z_out, &self.y_out, &mut self.work_n, &mut self.work_m)
        } else {
            (f64::NAN, crate::qp::Residuals::NAN)
        };
        SolveSummary {
            status,
            objective,
            iterations,
            setup_time_s,
            solve_time_s,
            primal_residual: res.primal,
            dual_residual: res.dual,
            gap_bound: None,
        }
    }
}
