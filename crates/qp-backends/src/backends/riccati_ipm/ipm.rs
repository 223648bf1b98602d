//! The interior-point state and loop of `riccati-ipm`: the iterate, the
//! residuals, the Newton direction through the Riccati recursion, the
//! centrality correctors, the cold and warm starting points, the stopping
//! measures and the Mehrotra loop.
//!
//! Each finite side of a bound row is one inequality with a slack `s > 0`
//! and a multiplier `λ > 0` (`A_i z + s_u = u_i`, `−A_i z + s_l = −l_i`);
//! the dynamics rows are equalities with a free multiplier π. The reported
//! multiplier of a bound row is `y_i = λ_u − λ_l`, of a dynamics row `π_i`.

use std::time::Instant;

use crate::backends::certificates;
use crate::backends::newton::ipm::Measures;
use crate::error::SolverError;
use crate::polish::PolishOutcome;
use crate::qp::Qp;
use crate::solution::{SolveSummary, Status};

use super::riccati::Riccati;
use super::settings::RiccatiIpmSettings;
use super::stage_data::StageData;

/// Guesses (the first and its corrections) per polish.
const POLISH_ROUNDS: usize = 4;
/// Early polishes per solve.
const EARLY_ATTEMPTS: usize = 2;
/// An early polish must pass the optimality test at this fraction of tol.
const EARLY_TOL: f64 = 1e-2;
/// An early polish is tried once the iterate passes the optimality test at
/// this tolerance (relative residuals, complementarity and gap within
/// 100 %), or at once when every bound row is a box (see `run_ipm`).
const EARLY_NEAR: f64 = 1.0;
/// With general bound rows, an early polish from an iterate that passes
/// the optimality test only above this tolerance solves its first guess
/// alone (no corrections): see `run_ipm`.
const EARLY_CORRECTED: f64 = 1e-2;
/// An early polish is tried from an iterate that passes the optimality
/// test at this tolerance even when its guess is not stable (see
/// `run_ipm`): measured, the rate-limited aircraft N = 30 and the
/// quadrotor altitude model N = 40 and 100 end an iteration or two
/// sooner (−11 to −12 % instructions), 350 random and ill-conditioned
/// problems save 0.5 % (first inputs within 1.4e-15, statuses unchanged).
const EARLY_UNSTABLE: f64 = 1e-3;
/// Centrality correctors are tried while the step is shorter than this.
const CORRECTOR_BELOW: f64 = 0.9;
/// A centrality corrector aims at a step this much longer (at most 1)...
const CORRECTOR_REACH: f64 = 0.2;
/// ...and is kept when the step gains at least this fraction of the aim.
const CORRECTOR_GAIN: f64 = 0.1;
/// The products `s_j λ_j` at the aimed step are moved into
/// `[BETA_MIN, BETA_MAX]·σμ` (Gondzio's box).
const BETA_MIN: f64 = 0.1;
const BETA_MAX: f64 = 10.0;
/// By default a centrality corrector is used when the factorization costs
/// at least this many solves (see [`corrector_cost_ratio`]).
const CORRECTOR_RATIO: f64 = 4.0;

/// The cost of the factorization over that of a solve, counted in
/// multiply–adds per stage of the kernels (the stage products, Cholesky
/// factorizations and triangular solves of the recursion; for a solve
/// also the passes over the bound rows and their sides): about
/// `(n_v + n_ξ)/2.5`, the factorization being cubic in the stage size
/// and a solve quadratic. A corrector costs about a solve; it pays when
/// the factorization it reuses is dear.
fn corrector_cost_ratio(data: &StageData, row_side: &[usize]) -> f64 {
    let (mut fact, mut solve) = (0.0, 0.0);
    for (k, s) in data.stages.iter().enumerate() {
        let nn = data.stages.get(k + 1).map_or(0, |t| t.nxi()) as f64;
        let (nv, nvx, nxi) = (s.nv as f64, s.nvx() as f64, s.nxi() as f64);
        let rows = s.rows.clone();
        let entries = (data.entry_ptr[rows.end] - data.entry_ptr[rows.start]) as f64;
        let sides = (row_side[rows.end] - row_side[rows.start]) as f64;
        let rank1: f64 = rows
            .map(|r| ((data.entry_ptr[r + 1] - data.entry_ptr[r]) as f64).powi(2))
            .sum();
        fact += nvx * nn * nn
            + nvx * nvx * nn
            + nv * nv * nv / 3.0
            + nv * nv * nxi
            + nv * nxi * nxi
            + nxi * nxi * nxi / 3.0
            + rank1;
        solve += 2.0 * (nn * nn + nvx * nn + nv * nv + nv * nxi) + 6.0 * sides + 4.0 * entries;
    }
    if solve > 0.0 {
        fact / solve
    } else {
        0.0
    }
}

#[path = "polish.rs"]
mod polish;

use polish::From;

/// The largest step `α` keeping `v + α dv ≥ 0` for `v > 0` (+∞ when `dv`
/// does not decrease it, NaN included).
#[inline(always)]
fn max_step(v: f64, dv: f64) -> f64 {
    // Both arms computed: a select, not a branch (its sign is data).
    let t = -v / dv;
    if dv < 0.0 {
        t
    } else {
        f64::INFINITY
    }
}

/// How [`Ipm::add_side_biases`] sets the side biases b before summing them.
#[derive(Debug, Clone, Copy)]
enum Biases {
    /// As they are (the predictor's, the cold start's).
    Set,
    /// Mehrotra's corrector with target σμ: `b = (−r_c + λ r_p)/s`,
    /// `r_c = sλ + Δs_aff Δλ_aff − σμ`.
    Corrector(f64),
    /// A centrality corrector aiming at step `aim` with target σμ: the
    /// product `v = (s + aim Δs)(λ + aim Δλ)` moved into the box
    /// `[BETA_MIN, BETA_MAX]·σμ` (the decrease capped at `BETA_MAX·σμ`),
    /// `b = (t − v)/s`.
    Centrality { aim: f64, smu: f64 },
}

/// Whether the zero-weight factorization `ric_free` is made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum FreeFactors {
    /// Not made since setup or the last matrix update.
    Unknown,
    Ready,
    /// Its recursion broke down: the polish factorizes every stage.
    Unusable,
}

/// The number of rows of A from which a [`Side`] cannot hold its row (the
/// backend refuses such a QP at setup).
pub(crate) const MAX_ROWS: usize = 1 << 31;

/// One inequality side: its row of A and its sign in one 32-bit word (the
/// row in the low 31 bits, the sign bit set for −1), read by every per-side
/// pass: a quarter of the bytes of a row index and a sign held apart, on
/// the passes whose arrays stream from memory at long horizons.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Side(u32);

impl Side {
    fn new(row: usize, upper: bool) -> Self {
        debug_assert!(row < MAX_ROWS);
        Self(row as u32 | if upper { 0 } else { 1 << 31 })
    }

    /// The row of A.
    #[inline(always)]
    fn row(self) -> usize {
        (self.0 & 0x7fff_ffff) as usize
    }

    /// The sign σ: +1.0 (the side `A_i z ≤ u_i`) or −1.0 (`−A_i z ≤ −l_i`),
    /// without a branch: the sign bit of 1.0 set from the word's.
    #[inline(always)]
    fn sign(self) -> f64 {
        f64::from_bits(1f64.to_bits() | (u64::from(self.0 & 0x8000_0000) << 32))
    }
}

/// The interior-point state. Inequality *sides* are stored compactly: side
/// j belongs to row `sides[j].row()` with sign `σ_j = sides[j].sign()` (+1
/// for `A_i z ≤ u_i`, −1 for `−A_i z ≤ −l_i`) and bound `h_j` (u_i or
/// −l_i).
pub(crate) struct Ipm {
    /// The QP as held (after updates).
    pub qp: Qp,
    pub data: StageData,
    ric: Riccati,
    /// The factorization with unit side weights of the cold start (it
    /// depends on P and A only): made at the first cold solve, kept until a
    /// matrix update.
    ric_cold: Riccati,
    cold_factored: bool,
    /// The factorization with every bound row's weight zero (P and the
    /// dynamics alone; see `polish.rs`), made at the first polish and kept
    /// until a matrix update.
    ric_free: Riccati,
    free: FreeFactors,
    /// The first stage from which `ric` holds the factors of `ric_free`
    /// (the number of stages when it holds none).
    ric_free_from: usize,
    n: usize,
    /// Each side's row and sign, packed (see [`Side`]).
    sides: Vec<Side>,
    /// The sides of bound row number r (position in the stage data's
    /// rows): `row_side[r]..row_side[r + 1]`. Sides are stored row by row
    /// and rows stage by stage. The per-side passes are flat sweeps over
    /// the sides (a row's sums gathered into an array by row of A, in the
    /// sides' order), without a loop per row: rows have one or two sides,
    /// and the short inner loops cost more than the arithmetic.
    row_side: Vec<usize>,
    // Iterate.
    z: Vec<f64>,
    y: Vec<f64>,
    s: Vec<f64>,
    lam: Vec<f64>,
    // Direction.
    dz: Vec<f64>,
    dy: Vec<f64>,
    ds: Vec<f64>,
    dlam: Vec<f64>,
    // Affine directions kept for the corrector.
    aff_s: Vec<f64>,
    aff_lam: Vec<f64>,
    // A centrality corrector: its Δz and Δπ (Δy of the combined direction
    // on the bound rows), the combined Δs and Δλ.
    cz: Vec<f64>,
    cy: Vec<f64>,
    cand_ds: Vec<f64>,
    cand_dlam: Vec<f64>,
    /// Zeros (length m), never written: the corrector's dynamics offsets,
    /// the weights of the zero-weight factorization.
    zero_m: Vec<f64>,
    // Side weights λ/s and biases b (`Δλ = b + w σ A_iΔz`); side bounds h.
    w: Vec<f64>,
    b: Vec<f64>,
    h_side: Vec<f64>,
    // Row weights W = Σ w (per row of A).
    wrow: Vec<f64>,
    // Residuals: r_d (n), r_p per side, r_eq per row (dynamics rows).
    rd: Vec<f64>,
    rp: Vec<f64>,
    req: Vec<f64>,
    // Products.
    az: Vec<f64>,
    pz: Vec<f64>,
    aty: Vec<f64>,
    adz: Vec<f64>,
    /// Per bound row (by row of A): `A_i Δz` of a direction, or the row's
    /// sum of side biases.
    arow: Vec<f64>,
    // Right-hand sides of the stage LQ problem: gradient (n), dynamics (m).
    h: Vec<f64>,
    c: Vec<f64>,
    // Outputs and scratch.
    pub z_out: Vec<f64>,
    pub y_out: Vec<f64>,
    work_n: Vec<f64>,
    work_m: Vec<f64>,
    work_stage: Vec<f64>,
    // The warm start of the next solve.
    ws_z: Vec<f64>,
    ws_y: Vec<f64>,
    ws_pending: bool,
    // Polishing (see `polish.rs`): the active side of each bound row (+1
    // upper, −1 lower, 0 none), its bound, and the polished point.
    // The guess at the iterate (kept to see whether it is stable), the
    // guess being solved, the start point of the solve.
    pol_guess: Vec<i8>,
    pol_prev: Vec<i8>,
    pol_act: Vec<i8>,
    pol_b: Vec<f64>,
    pol_z: Vec<f64>,
    pol_y: Vec<f64>,
    pol_z0: Vec<f64>,
    pol_y0: Vec<f64>,
    pol_best_z: Vec<f64>,
    pol_best_y: Vec<f64>,
    /// Whether the last solve's point was polished.
    pub polished: bool,
    /// The objective and residuals of the last accepted polished point, from
    /// its acceptance test (the summary's evaluation, not recomputed).
    pol_eval: (f64, crate::qp::Residuals),
    /// Guesses solved by the last polish.
    pol_rounds: usize,
    /// Refinement solves of the last polish (verbose output).
    pol_solves: usize,
    /// Whether every bound row has a single entry (a box on one variable).
    boxes_only: bool,
    /// Whether a centrality corrector pays by default (see
    /// [`corrector_cost_ratio`]).
    corrector_pays: bool,
}

impl Ipm {
    /// Allocates every buffer for `qp` and its stage data.
    pub fn setup(qp: &Qp, data: StageData) -> Self {
        let (n, m) = (qp.n(), qp.m());
        let mut sides = Vec::new();
        let mut row_side = vec![0];
        for &i in &data.rows {
            if data.has_u[i] {
                sides.push(Side::new(i, true));
            }
            if data.has_l[i] {
                sides.push(Side::new(i, false));
            }
            row_side.push(sides.len());
        }
        let ns = sides.len();
        let ric = Riccati::new(&data);
        let ric_cold = Riccati::new(&data);
        let ric_free = Riccati::new(&data);
        let kk = data.stages.len();
        let zn = || vec![0.0; n];
        let zm = || vec![0.0; m];
        let zs = || vec![0.0; ns];
        let mut ipm = Self {
            qp: qp.clone(),
            data,
            ric,
            ric_cold,
            cold_factored: false,
            ric_free,
            free: FreeFactors::Unknown,
            ric_free_from: kk,
            n,
            sides,
            row_side,
            z: zn(),
            y: zm(),
            s: zs(),
            lam: zs(),
            dz: zn(),
            dy: zm(),
            ds: zs(),
            dlam: zs(),
            aff_s: zs(),
            aff_lam: zs(),
            cz: zn(),
            cy: zm(),
            cand_ds: zs(),
            cand_dlam: zs(),
            zero_m: zm(),
            w: zs(),
            b: zs(),
            h_side: zs(),
            wrow: zm(),
            rd: zn(),
            rp: zs(),
            req: zm(),
            az: zm(),
            pz: zn(),
            aty: zn(),
            adz: zm(),
            arow: zm(),
            h: zn(),
            c: zm(),
            z_out: zn(),
            y_out: zm(),
            work_n: zn(),
            work_m: zm(),
            work_stage: Vec::new(),
            ws_z: zn(),
            ws_y: zm(),
            ws_pending: false,
            pol_guess: vec![0; m],
            pol_prev: vec![0; m],
            pol_act: vec![0; m],
            pol_b: zm(),
            pol_z: zn(),
            pol_y: zm(),
            pol_z0: zn(),
            pol_y0: zm(),
            pol_best_z: zn(),
            pol_best_y: zm(),
            polished: false,
            pol_eval: (f64::NAN, crate::qp::Residuals::NAN),
            pol_rounds: 0,
            pol_solves: 0,
            corrector_pays: false,
            boxes_only: false,
        };
        ipm.boxes_only = ipm.data.entry_ptr.windows(2).all(|w| w[1] - w[0] == 1);
        ipm.corrector_pays = corrector_cost_ratio(&ipm.data, &ipm.row_side) >= CORRECTOR_RATIO;
        ipm.work_stage = vec![0.0; 2 * ipm.data.max_d + ipm.data.max_nxi];
        ipm.refresh_bounds();
        ipm
    }

    /// Re-reads the side bounds `h` from the QP's bounds (after an update).
    pub fn refresh_bounds(&mut self) {
        let (l, u) = (self.qp.l(), self.qp.u());
        for (j, side) in self.sides.iter().enumerate() {
            let i = side.row();
            self.h_side[j] = if side.sign() > 0.0 { u[i] } else { -l[i] };
        }
    }

    /// Forgets the factorizations that depend on P and A alone (after a
    /// change of either).
    pub fn matrices_changed(&mut self) {
        self.cold_factored = false;
        self.free = FreeFactors::Unknown;
        self.ric_free_from = self.data.stages.len();
    }

    /// Stores `(z, y)` as the start of the next solve (lengths and
    /// finiteness checked by the caller).
    pub fn set_warm_start(&mut self, z: &[f64], y: &[f64]) {
        self.ws_z.copy_from_slice(z);
        self.ws_y.copy_from_slice(y);
        self.ws_pending = true;
    }

    fn ns(&self) -> usize {
        self.sides.len()
    }

    /// Computes Az, Pz, Aᵀy, the residuals r_d, r_p (slack form), r_eq, and
    /// with them the stopping measures and `max s_j λ_j`.
    fn residuals(&mut self) -> (Measures, f64) {
        self.data.products(
            &self.z,
            &self.y,
            &mut self.az,
            &mut self.pz,
            &mut self.aty,
            &mut self.work_stage,
        );
        let q = self.qp.q();
        let u = self.qp.u();
        let (mut dres, mut pzn, mut qn, mut atyn) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let (mut zpz, mut qz) = (0.0, 0.0);
        for j in 0..self.n {
            let r = self.pz[j] + q[j] + self.aty[j];
            self.rd[j] = r;
            dres = dres.max(r.abs());
            pzn = pzn.max(self.pz[j].abs());
            qn = qn.max(q[j].abs());
            atyn = atyn.max(self.aty[j].abs());
            zpz += self.z[j] * self.pz[j];
            qz += q[j] * self.z[j];
        }
        // Dual objective: −½zᵀPz − Σ h λ − bᵀπ.
        let (mut pres, mut azn, mut hl) = (0.0f64, 0.0f64, 0.0);
        for &i in &self.data.dyn_rows {
            let r = self.az[i] - u[i];
            self.req[i] = r;
            pres = pres.max(r.abs());
            azn = azn.max(self.az[i].abs());
            hl += u[i] * self.y[i];
        }
        for &i in &self.data.rows {
            azn = azn.max(self.az[i].abs());
        }
        let (mut comp, mut comp_max, mut min_lambda) = (0.0, 0.0f64, f64::INFINITY);
        let ns = self.ns();
        let (sides, hs) = (&self.sides[..ns], &self.h_side[..ns]);
        let (s, lam, rp) = (&self.s[..ns], &self.lam[..ns], &mut self.rp[..ns]);
        for j in 0..ns {
            let res = sides[j].sign() * self.az[sides[j].row()] + s[j] - hs[j];
            rp[j] = res;
            pres = pres.max(res.abs());
            let (sj, lj) = (s[j], lam[j]);
            comp += sj * lj;
            comp_max = comp_max.max(sj * lj);
            hl += hs[j] * lj;
            min_lambda = min_lambda.min(lj);
        }
        let meas = Measures {
            pres,
            pnorm: 1.0 + azn,
            dres,
            dnorm: 1.0 + pzn.max(qn).max(atyn),
            comp,
            fp: 0.5 * zpz + qz + self.qp.c(),
            fd: -0.5 * zpz - hl + self.qp.c(),
            min_lambda,
        };
        (meas, comp_max)
    }

    /// The iteration's weights, factorization and predictor solve: side
    /// weights `w = λ/s`, predictor biases `b = λ (r_p/s − 1)` (`r_c = sλ`),
    /// row weights `W_i = Σ w` over the row's sides (one sweep), then the
    /// Riccati factorization fused with the predictor's solve into Δz, Δπ
    /// ([`Riccati::factor_solve`]; [`Ipm::finish_direction`] completes the
    /// direction). Returns μ, the mean of `s λ`.
    fn factor_predict(&mut self) -> Result<f64, SolverError> {
        let mut mu = 0.0;
        for &i in &self.data.rows {
            self.wrow[i] = 0.0;
        }
        let ns = self.ns();
        let (sides, s, lam, rp) = (
            &self.sides[..ns],
            &self.s[..ns],
            &self.lam[..ns],
            &self.rp[..ns],
        );
        let (w, b) = (&mut self.w[..ns], &mut self.b[..ns]);
        for j in 0..ns {
            let (sj, lj) = (s[j], lam[j]);
            let inv = 1.0 / sj;
            let wj = lj * inv;
            w[j] = wj;
            b[j] = lj * (rp[j] * inv - 1.0);
            mu += sj * lj;
            self.wrow[sides[j].row()] += wj;
        }
        // The weights are positive: a non-finite one makes the row's sum so.
        if !self.data.rows.iter().all(|&i| self.wrow[i].is_finite()) {
            return Err(SolverError::Numerical(
                "a barrier weight is not finite".into(),
            ));
        }
        if self.ns() > 0 {
            mu /= self.ns() as f64;
        }
        self.prepare_rhs(None);
        self.ric_free_from = self.data.stages.len();
        self.ric.factor_solve(
            &self.data,
            &self.wrow,
            (&self.h, &self.c),
            &mut self.dz,
            &mut self.dy,
        )?;
        Ok(mu)
    }

    /// Adds `Σ_i β_i A_iᵀ` over the bound rows to `h`, `β_i = Σ σ b` over
    /// the row's sides, the side biases b being first set in the same
    /// sweep as `biases` says.
    fn add_side_biases(&mut self, biases: Biases) {
        let ns = self.ns();
        let (s, lam, b) = (&self.s[..ns], &self.lam[..ns], &mut self.b[..ns]);
        match biases {
            Biases::Set => {}
            Biases::Corrector(smu) => {
                let (rp, aff_s, aff_lam) = (&self.rp[..ns], &self.aff_s[..ns], &self.aff_lam[..ns]);
                for j in 0..ns {
                    let rc = s[j] * lam[j] + aff_s[j] * aff_lam[j] - smu;
                    b[j] = (-rc + lam[j] * rp[j]) / s[j];
                }
            }
            Biases::Centrality { aim, smu } => {
                let (ds, dlam) = (&self.ds[..ns], &self.dlam[..ns]);
                for j in 0..ns {
                    let v = (s[j] + aim * ds[j]) * (lam[j] + aim * dlam[j]);
                    let t = v.clamp(BETA_MIN * smu, BETA_MAX * smu);
                    b[j] = (t - v).max(-BETA_MAX * smu) / s[j];
                }
            }
        }
        // β_i = Σ σ b per row (in `arow`), then h += Σ β_i A_iᵀ entry by entry.
        let d = &self.data;
        for &i in &d.rows {
            self.arow[i] = 0.0;
        }
        let (sides, b) = (&self.sides[..ns], &self.b[..ns]);
        for j in 0..ns {
            self.arow[sides[j].row()] += sides[j].sign() * b[j];
        }
        for ((&i, &col), &v) in d.entry_row.iter().zip(&d.entry_col).zip(&d.entry_val) {
            self.h[col] += self.arow[i] * v;
        }
    }

    /// Solves the stage LQ problem with gradient `h` and dynamics offsets
    /// `c` into `dz` (and π into `dy` on the dynamics rows), with the
    /// iteration's factorization or (`cold`) the cold start's.
    fn solve_lq(&mut self, cold: bool) -> Result<(), SolverError> {
        let ric = if cold {
            &mut self.ric_cold
        } else {
            &mut self.ric
        };
        ric.solve(&self.data, &self.h, &self.c, &mut self.dz, &mut self.dy);
        self.check_direction()
    }

    /// Whether a direction's Δz and its Δπ on the dynamics rows are finite.
    fn finite(&self, dz: &[f64], dy: &[f64]) -> bool {
        self.data.dyn_rows.iter().all(|&i| dy[i].is_finite()) && dz.iter().all(|x| x.is_finite())
    }

    /// Whether Δz and Δπ are finite (an error otherwise).
    fn check_direction(&self) -> Result<(), SolverError> {
        if !self.finite(&self.dz, &self.dy) {
            return Err(SolverError::Numerical(
                "the Newton direction is not finite".into(),
            ));
        }
        Ok(())
    }

    /// The right-hand side of a direction: dynamics offsets `−r_eq` and
    /// the gradient `r_d + Σ β_i A_iᵀ` of the side biases (the corrector's,
    /// set on the way, with `corrector = Some(σμ)`).
    fn prepare_rhs(&mut self, corrector: Option<f64>) {
        for &i in &self.data.dyn_rows {
            self.c[i] = -self.req[i];
        }
        self.h.copy_from_slice(&self.rd);
        self.add_side_biases(corrector.map_or(Biases::Set, Biases::Corrector));
    }

    /// The corrector's direction with target `σμ`: see
    /// [`Ipm::finish_direction`].
    fn correct(&mut self, smu: f64) -> Result<(f64, f64), SolverError> {
        self.prepare_rhs(Some(smu));
        self.solve_lq(false)?;
        self.finish_direction()
    }

    /// With Δz and Δπ solved for the side biases `b`: fills Δy, Δs, Δλ, and
    /// returns the largest steps keeping s ≥ 0 and λ ≥ 0 (+∞ when nothing
    /// limits them, NaN when a step is NaN).
    fn finish_direction(&mut self) -> Result<(f64, f64), SolverError> {
        // A_iΔz of every bound row, then Δs, Δλ side by side, Δy the sum
        // over the row's sides.
        let (mut ap, mut ad) = (f64::INFINITY, f64::INFINITY);
        let mut nan = false;
        self.data.rows_times(&self.dz, &mut self.arow);
        for &i in &self.data.rows {
            self.dy[i] = 0.0;
        }
        let ns = self.ns();
        let sides = &self.sides[..ns];
        let (b, w, rp) = (&self.b[..ns], &self.w[..ns], &self.rp[..ns]);
        let (s, lam) = (&self.s[..ns], &self.lam[..ns]);
        let (dlam, dsv) = (&mut self.dlam[..ns], &mut self.ds[..ns]);
        let (arow, dy) = (&self.arow, &mut self.dy);
        for j in 0..ns {
            let (i, sign) = (sides[j].row(), sides[j].sign());
            let sg = sign * arow[i];
            let dl = b[j] + w[j] * sg;
            let ds = -rp[j] - sg;
            dlam[j] = dl;
            dsv[j] = ds;
            dy[i] += sign * dl;
            nan |= dl.is_nan() | ds.is_nan();
            ap = ap.min(max_step(s[j], ds));
            ad = ad.min(max_step(lam[j], dl));
        }
        if nan {
            return Ok((f64::NAN, f64::NAN));
        }
        Ok((ap, ad))
    }

    /// Gondzio's centrality corrector of the current direction, whose step
    /// bound is `cur`: the complementarity products at the longer step
    /// `α̃ = min(1, cur + CORRECTOR_REACH)` are moved into the box
    /// `[BETA_MIN, BETA_MAX]·σμ`, and the direction solving the Newton
    /// system for that change alone (zero residuals; the same
    /// factorization) is added when the combined step bound gains at least
    /// `CORRECTOR_GAIN` of the aim. Returns the new step bounds when the
    /// corrector is kept; otherwise the direction is unchanged.
    fn centrality_corrector(&mut self, smu: f64, cur: f64) -> Option<(f64, f64)> {
        let aim = (cur + CORRECTOR_REACH).min(1.0);
        self.h.iter_mut().for_each(|v| *v = 0.0);
        self.add_side_biases(Biases::Centrality { aim, smu });
        // Zero dynamics offsets: the corrector changes no residual.
        self.ric.solve(
            &self.data,
            &self.h,
            &self.zero_m,
            &mut self.cz,
            &mut self.cy,
        );
        if !self.finite(&self.cz, &self.cy) {
            return None;
        }
        // The combined Δs, Δλ (Δs_c = −σ A_iΔz_c, Δλ_c = b + w σ A_iΔz_c)
        // and their step bounds.
        let (mut ap, mut ad) = (f64::INFINITY, f64::INFINITY);
        let mut nan = false;
        self.data.rows_times(&self.cz, &mut self.arow);
        for &i in &self.data.rows {
            self.cy[i] = 0.0;
        }
        let ns = self.ns();
        let sides = &self.sides[..ns];
        let (b, w) = (&self.b[..ns], &self.w[..ns]);
        let (s, lam) = (&self.s[..ns], &self.lam[..ns]);
        let (dlam0, ds0) = (&self.dlam[..ns], &self.ds[..ns]);
        let (cdl, cds) = (&mut self.cand_dlam[..ns], &mut self.cand_ds[..ns]);
        let (arow, cy) = (&self.arow, &mut self.cy);
        for j in 0..ns {
            let (i, sign) = (sides[j].row(), sides[j].sign());
            let sg = sign * arow[i];
            let dl = dlam0[j] + b[j] + w[j] * sg;
            let ds = ds0[j] - sg;
            cdl[j] = dl;
            cds[j] = ds;
            cy[i] += sign * dl;
            nan |= dl.is_nan() | ds.is_nan();
            ap = ap.min(max_step(s[j], ds));
            ad = ad.min(max_step(lam[j], dl));
        }
        let new = ap.min(ad);
        if nan || new.is_nan() || new < cur + CORRECTOR_GAIN * (aim - cur) {
            return None;
        }
        std::mem::swap(&mut self.ds, &mut self.cand_ds);
        std::mem::swap(&mut self.dlam, &mut self.cand_dlam);
        for (a, b) in self.dz.iter_mut().zip(&self.cz) {
            *a += b;
        }
        for &i in &self.data.dyn_rows {
            self.dy[i] += self.cy[i];
        }
        for &i in &self.data.rows {
            self.dy[i] = self.cy[i];
        }
        Some((ap, ad))
    }

    fn take_step(&mut self, alpha: f64) {
        for (z, dz) in self.z.iter_mut().zip(&self.dz) {
            *z += alpha * dz;
        }
        for &i in &self.data.dyn_rows {
            self.y[i] += alpha * self.dy[i];
        }
        let ns = self.ns();
        let (ds, dlam) = (&self.ds[..ns], &self.dlam[..ns]);
        let (s, lam) = (&mut self.s[..ns], &mut self.lam[..ns]);
        for j in 0..ns {
            s[j] += alpha * ds[j];
            lam[j] += alpha * dlam[j];
        }
        self.sync_y();
    }

    /// Sets `y_i = Σ σ λ` on the bound rows.
    fn sync_y(&mut self) {
        for &i in &self.data.rows {
            self.y[i] = 0.0;
        }
        let ns = self.ns();
        let (sides, lam) = (&self.sides[..ns], &self.lam[..ns]);
        for j in 0..ns {
            self.y[sides[j].row()] += sides[j].sign() * lam[j];
        }
    }

    /// The cold start: the minimizer of `½zᵀPz + qᵀz + ½Σ(σ A_i z − h)²`
    /// over the sides, subject to the dynamics (one Riccati solve with unit
    /// side weights), slacks `s = h − σ A_i z` and multipliers `λ = −s`,
    /// both shifted into the interior with Mehrotra's two shifts.
    fn cold_point(&mut self) -> Result<(), SolverError> {
        for j in 0..self.sides.len() {
            self.b[j] = -self.h_side[j];
        }
        if !self.cold_factored {
            for (r, &i) in self.data.rows.iter().enumerate() {
                self.wrow[i] = (self.row_side[r + 1] - self.row_side[r]) as f64;
            }
            self.ric_cold.factor(&self.data, &self.wrow)?;
            self.cold_factored = true;
        }
        let u = self.qp.u();
        for &i in &self.data.dyn_rows {
            self.c[i] = u[i];
        }
        self.h.copy_from_slice(self.qp.q());
        self.add_side_biases(Biases::Set);
        self.solve_lq(true)?;
        self.z.copy_from_slice(&self.dz);
        for &i in &self.data.dyn_rows {
            self.y[i] = self.dy[i];
        }
        self.az.iter_mut().for_each(|x| *x = 0.0);
        self.qp.a().mul_add(&self.z, &mut self.az);
        let (mut min_s, mut min_l) = (f64::INFINITY, f64::INFINITY);
        for j in 0..self.sides.len() {
            let (i, sg) = (self.sides[j].row(), self.sides[j].sign());
            self.s[j] = self.h_side[j] - sg * self.az[i];
            self.lam[j] = -self.s[j];
            min_s = min_s.min(self.s[j]);
            min_l = min_l.min(self.lam[j]);
        }
        if self.ns() > 0 {
            let ds = (-1.5 * min_s).max(0.0);
            let dl = (-1.5 * min_l).max(0.0);
            self.s.iter_mut().for_each(|v| *v += ds);
            self.lam.iter_mut().for_each(|v| *v += dl);
            let sl_dot: f64 = self.s.iter().zip(&self.lam).map(|(a, b)| a * b).sum();
            let sum_s: f64 = self.s.iter().sum();
            let sum_l: f64 = self.lam.iter().sum();
            let (ds2, dl2) = if sl_dot > 0.0 && sum_s > 0.0 && sum_l > 0.0 {
                (0.5 * sl_dot / sum_l, 0.5 * sl_dot / sum_s)
            } else {
                (1.0, 1.0)
            };
            self.s.iter_mut().for_each(|v| *v = (*v + ds2).max(1e-8));
            self.lam.iter_mut().for_each(|v| *v = (*v + dl2).max(1e-8));
        }
        self.sync_y();
        Ok(())
    }

    /// The warm start: z and the dynamics multipliers as given, slacks
    /// `s = h − σ A_i z` and multipliers from y (`λ_u = y⁺`, `λ_l = y⁻`),
    /// each clipped to at least `margin` (away from the boundary of s, λ ≥ 0).
    fn warm_point(&mut self, margin: f64) {
        self.z.copy_from_slice(&self.ws_z);
        self.az.iter_mut().for_each(|x| *x = 0.0);
        self.qp.a().mul_add(&self.z, &mut self.az);
        self.y.iter_mut().for_each(|v| *v = 0.0);
        for &i in &self.data.dyn_rows {
            self.y[i] = self.ws_y[i];
        }
        for j in 0..self.sides.len() {
            let (i, sg) = (self.sides[j].row(), self.sides[j].sign());
            self.s[j] = (self.h_side[j] - sg * self.az[i]).max(margin);
            self.lam[j] = (sg * self.ws_y[i]).max(margin);
        }
        self.sync_y();
    }

    /// The stopping test at tolerance `tol` (see the module docs): the
    /// shared relative test of `newton-pd`, and `max s_j λ_j ≤ tol`.
    fn converged(meas: &Measures, comp_max: f64, tol: f64) -> bool {
        meas.converged(tol) && comp_max <= tol
    }

    /// The smallest tolerance the stopping test would accept at this point
    /// (+∞ with a negative multiplier or a NaN): the measure by which the
    /// best iterate is kept.
    fn achieved(m: &Measures, comp_max: f64) -> f64 {
        if m.min_lambda.is_nan() || m.min_lambda < 0.0 {
            return f64::INFINITY;
        }
        let fscale = 1f64.max(m.fp.abs().min(m.fd.abs()));
        let parts = [
            m.pres / m.pnorm,
            m.dres / m.dnorm,
            m.comp / 1f64.max(m.fp.abs()),
            (m.fp - m.fd).abs() / fscale,
            comp_max,
        ];
        if parts.iter().any(|v| v.is_nan()) {
            return f64::INFINITY;
        }
        parts.iter().fold(0.0, |a, &v| if v > a { v } else { a })
    }

    fn publish(&mut self) {
        self.z_out.copy_from_slice(&self.z);
        self.y_out.copy_from_slice(&self.y);
    }

    /// Whether the multipliers (`direction = false`) or their step certify
    /// primal infeasibility; the normalized certificate is left in `y_out`.
    fn primal_certificate(&mut self, direction: bool, eps: f64) -> bool {
        let v = if direction { &self.dy } else { &self.y };
        if !certificates::primal_infeasible(&self.qp, v, eps) {
            return false;
        }
        self.y_out.copy_from_slice(v);
        certificates::normalize(&mut self.y_out);
        true
    }

    /// Whether the iterate (with its products Pz, Az from the residuals) or
    /// its step certifies dual infeasibility; the normalized ray is left in
    /// `z_out`.
    fn dual_certificate(&mut self, direction: bool, eps: f64) -> bool {
        let found = if direction {
            // Two necessary conditions first, cheap where the full test
            // forms PΔz and AΔz: qᵀΔz < 0, and no entry of PΔz beyond
            // twice the bound (slack for the rounding of the other order
            // of summation), stage by stage (a descent direction of a
            // bounded problem is usually refuted at the first stage).
            let qx: f64 = self.qp.q().iter().zip(&self.dz).map(|(a, b)| a * b).sum();
            qx < 0.0
                && !self
                    .data
                    .p_exceeds(&self.dz, 2.0 * eps * -qx, &mut self.work_stage)
                && certificates::dual_infeasible(
                    &self.qp,
                    &self.dz,
                    eps,
                    &mut self.work_n,
                    &mut self.work_m,
                )
        } else {
            certificates::dual_infeasible_with(&self.qp, &self.z, &self.pz, &self.az, eps)
        };
        if found {
            self.z_out
                .copy_from_slice(if direction { &self.dz } else { &self.z });
            certificates::normalize(&mut self.z_out);
        }
        found
    }

    /// A solve: the interior-point loop, then (with `polish` set) the
    /// polishing of its point; an accepted polished point makes the status
    /// `solved`. Returns the status and the iteration count; the point is in
    /// `z_out`, `y_out`.
    pub fn run(
        &mut self,
        settings: &RiccatiIpmSettings,
        start: &Instant,
    ) -> Result<(Status, usize), SolverError> {
        self.polished = false;
        let warm = self.ws_pending;
        let (mut status, mut iterations) = self.run_ipm(settings, start)?;
        if warm && status == Status::NumericalError {
            // A warm start whose steps were cut to nothing (a start far
            // from the new problem's central path: the certificate of an
            // infeasible previous solve, a plan the update made far off):
            // once more from the cold point.
            if settings.common.verbose {
                eprintln!("riccati-ipm: the warm start stalled; restarting cold");
            }
            let (s, it) = self.run_ipm(settings, start)?;
            status = s;
            iterations += it;
        }
        if settings.common.polish
            && !self.polished
            && matches!(
                status,
                Status::Solved | Status::SolvedInaccurate | Status::MaxIterations
            )
        {
            let outcome = self.polish(settings.common.tol, POLISH_ROUNDS, From::Published);
            if settings.common.verbose {
                eprintln!(
                    "riccati-ipm: polishing: {outcome:?} ({} guesses)",
                    self.pol_rounds
                );
            }
            if outcome == PolishOutcome::Accepted {
                self.polished = true;
                return Ok((Status::Solved, iterations));
            }
        }
        Ok((status, iterations))
    }

    /// The Mehrotra predictor–corrector loop (see the module docs of the
    /// backend): returns the status and the iteration count; the point is in
    /// `z_out`, `y_out`.
    fn run_ipm(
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
        let correctors = settings
            .centrality_correctors
            .unwrap_or(usize::from(self.corrector_pays));
        if std::mem::take(&mut self.ws_pending) {
            self.warm_point(settings.warm_start_margin);
        } else {
            self.cold_point()?;
        }
        let mut iter = 0;
        let mut stalls = 0;
        let mut last_alpha = 1.0;
        // The best iterate so far (by `achieved`) is kept in z_out, y_out:
        // a solve that cannot reach `tol` (the accuracy of the unrefined
        // solves with extreme barrier weights, a limit) returns it.
        let mut best = f64::INFINITY;
        let mut since_best = 0;
        let mut early_attempts = EARLY_ATTEMPTS;
        let mut tried_at = f64::INFINITY;
        let early_tol = EARLY_TOL * tol;
        loop {
            let (meas, comp_max) = self.residuals();
            if Self::converged(&meas, comp_max, tol) {
                self.publish();
                return Ok((Status::Solved, iter));
            }
            let achieved = Self::achieved(&meas, comp_max);
            if achieved < best {
                best = achieved;
                since_best = 0;
                self.publish();
            } else if best <= inacc_tol {
                // The end game: count iterations that do not improve on a
                // point already accurate to √tol.
                since_best += 1;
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
            // An early end: once the guessed active set about stops
            // changing, polish the iterate; an exact solution of that guess
            // (after its corrections) passing the optimality test at a
            // hundredth of tol ends the solve.
            // A second try waits until the iterate is 100 times more
            // accurate than at the first. Far from the solution (the
            // optimality test failing even at 100 %) a try is made only
            // when every bound row is a box: there the corrections are a
            // primal–dual active-set method on bounds, which finds the
            // active set from afar (the aircraft with input bounds ends
            // after one iteration); with general rows (rates, outputs,
            // soft rows) such tries failed on the measured problems and
            // cost their guesses.
            // Close to the solution (the test passing at EARLY_UNSTABLE)
            // a try needs no stable guess: its corrections find the rest.
            let stable =
                settings.common.polish && (self.guess_is_stable() || achieved <= EARLY_UNSTABLE);
            let near = achieved <= EARLY_NEAR || self.boxes_only;
            // With general rows and the iterate still far (the test
            // passing only above EARLY_CORRECTED), the first guess is solved
            // alone: there a guess that is right needs no correction (the
            // quadrotor tracking sample, ended after 3 iterations), and the
            // corrections of a wrong one did not settle on the measured
            // problems (the rate-limited aircraft and quadrotor altitude
            // models, the formats example), costing a guess each.
            if stable && near && iter > 0 && early_attempts > 0 && achieved <= 0.01 * tried_at {
                early_attempts -= 1;
                tried_at = achieved;
                let rounds = if self.boxes_only || achieved <= EARLY_CORRECTED {
                    POLISH_ROUNDS
                } else {
                    1
                };
                let o = self.polish(early_tol, rounds, From::Iterate);
                if verbose {
                    eprintln!(
                        "riccati-ipm {iter:3} early polish at {achieved:.2e}: {o:?} ({} guesses, {} solves)",
                        self.pol_rounds, self.pol_solves
                    );
                }
                if o == PolishOutcome::Accepted {
                    self.polished = true;
                    return Ok((Status::Solved, iter));
                }
            }
            let limit = if iter >= max_iter {
                Some(Status::MaxIterations)
            } else if time_limit.is_some_and(|t| start.elapsed().as_secs_f64() >= t) {
                Some(Status::TimeLimit)
            } else if stalls >= 5 || since_best >= 3 {
                // Steps cut to nothing, or no progress for three iterations
                // of the end game.
                Some(Status::NumericalError)
            } else {
                None
            };
            if let Some(status) = limit {
                let status = if best <= inacc_tol {
                    Status::SolvedInaccurate
                } else {
                    status
                };
                return Ok((status, iter));
            }
            iter += 1;
            let mu = match self.factor_predict() {
                Ok(mu) => mu,
                Err(e) => {
                    if verbose {
                        eprintln!("riccati-ipm {iter:3} factorization failed: {e}");
                    }
                    if iter > 1 {
                        let st = if best <= inacc_tol {
                            Status::SolvedInaccurate
                        } else {
                            Status::NumericalError
                        };
                        return Ok((st, iter));
                    }
                    return Err(e);
                }
            };
            let mut kept = 0;
            // Predictor (affine target), solved with the factorization.
            self.check_direction()?;
            let (mut ap_max, mut ad_max) = self.finish_direction()?;
            let ns = self.ns();
            if ns > 0 {
                let ap = ap_max.min(1.0);
                let ad = ad_max.min(1.0);
                let mut mu_aff = 0.0;
                for j in 0..ns {
                    mu_aff += (self.s[j] + ap * self.ds[j]) * (self.lam[j] + ad * self.dlam[j]);
                }
                mu_aff /= ns as f64;
                let mut sigma = if mu > 0.0 {
                    (mu_aff / mu).clamp(0.0, 1.0).powi(3)
                } else {
                    0.0
                };
                if last_alpha < 0.1 {
                    sigma = sigma.max(0.5);
                }
                // The corrector overwrites Δs, Δλ: keep the affine ones by swapping.
                std::mem::swap(&mut self.aff_s, &mut self.ds);
                std::mem::swap(&mut self.aff_lam, &mut self.dlam);
                // Corrector: r_c = sλ + Δs_aff Δλ_aff − σμ, b = (−r_c + λ r_p)/s.
                // The target σμ is kept above a tenth of what the stopping
                // test asks (per side and in sum): aiming far below it only
                // inflates the barrier weights and the error of the solves.
                let floor = 0.1 * tol * (1f64.max(meas.fp.abs()) / ns as f64).min(1.0);
                let smu = (sigma * mu).max(floor);
                (ap_max, ad_max) = self.correct(smu)?;
                for _ in 0..correctors {
                    let cur = ap_max.min(ad_max);
                    if cur.is_nan() || cur >= CORRECTOR_BELOW {
                        break;
                    }
                    match self.centrality_corrector(smu, cur) {
                        Some((ap, ad)) => {
                            (ap_max, ad_max) = (ap, ad);
                            kept += 1;
                        }
                        None => break,
                    }
                }
            }
            let amax = ap_max.min(ad_max);
            // Fraction to the boundary τ, raised towards 1 as μ → 0.
            let tau_k = tau.max(1.0 - mu);
            let alpha = (tau_k * amax).min(1.0);
            if verbose {
                eprintln!(
                    "riccati-ipm {iter:3} pres {:9.2e}/{:9.2e} dres {:9.2e}/{:9.2e} comp {:9.2e} fp {:14.7e} fd {:14.7e} mu {:9.2e} alpha {:9.2e} correctors {kept} shifts {}",
                    meas.pres, meas.pnorm, meas.dres, meas.dnorm, meas.comp, meas.fp, meas.fd, mu, alpha, self.ric.shifts
                );
            }
            if alpha.is_nan() {
                // A NaN step (Δs or Δλ) is never taken: the iterate stays finite.
                stalls += 1;
                continue;
            }
            if alpha <= 1e-10 {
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
        // A polished point's evaluation is its acceptance test's (the same
        // products and sums at the same point).
        let evaluation = if self.polished && status.has_solution() {
            self.pol_eval
        } else {
            self.qp.evaluate_if(
                status.has_solution(),
                &self.z_out,
                &self.y_out,
                &mut self.work_n,
                &mut self.work_m,
            )
        };
        SolveSummary::evaluated(
            status,
            iterations,
            setup_time_s,
            solve_time_s,
            evaluation,
            self.polished && status.has_solution(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_side_holds_its_row_and_sign() {
        for row in [0, 1, 2, 12_345, MAX_ROWS - 1] {
            for upper in [true, false] {
                let side = Side::new(row, upper);
                assert_eq!(side.row(), row);
                let sign = if upper { 1.0 } else { -1.0 };
                assert_eq!(side.sign().to_bits(), f64::to_bits(sign), "{row} {upper}");
            }
        }
    }
}
