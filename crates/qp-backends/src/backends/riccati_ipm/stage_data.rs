//! The stage data extracted from a staged QP at setup: per stage its
//! dimensions, the transition matrix T of the dynamics (augmented with the
//! carried inputs), the stage block of P, and the entries of its bound rows
//! in stage-local coordinates; per row of A its role.
//!
//! # Stage-local coordinates
//! Stage k works on `[v_k; x_k; c_k]` (dimension `d = n_v + n_x + n_c`):
//! its inputs, its states, and the **carried inputs** `c_k`: the inputs of
//! stage k−1 that a row of stage k touches (the u_{k−1} of a rate row),
//! carried as copies in the augmented state `ξ_k = [x_k; c_k]`. The
//! transition `ξ_{k+1} = T_k [v_k; x_k] + c̃_k` stacks the dynamics rows
//! (`x_{k+1} = −(row's terms) + b`) over the selection of the carried
//! inputs of stage k+1 (rows of the identity).
//!
//! # Padded storage
//! The kernels work on **padded** stage blocks: the coordinates
//! `[v; x; c]` followed by zeros up to `d̂ = ⌈d⌉₄` (the next multiple of
//! 4), every stage matrix stored column-major with leading dimension d̂ (T_k
//! with `p_ξ(k+1) = ⌈n_ξ(k+1)⌉₄`) and zeros in the padding, so that each
//! column starts on a 4-lane boundary and spans whole lanes: the kernels'
//! loops run four lanes wide with no remainder and no per-size branch,
//! which on the stages of MPC problems (`d` of 5 to 20) costs less than
//! the arithmetic it adds. The per-stage ξ vectors and cost-to-go factors
//! are stored with length p_ξ.
//!
//! Values are re-read from the QP on matrix updates (P, A); the pattern,
//! the carried sets and the row roles are frozen.

use crate::error::{QpError, SolverError};
use crate::qp::Qp;
use crate::stages::{RowSlot, StageStructure, VarSlot};

use crate::rows::INFINITE_BOUND as BIG;

use super::kernels::{gemv_cols, has_avx2, zero_short, Init};

/// Sentinel for "no position".
const NONE: usize = usize::MAX;

/// How a row of A enters the method; frozen at setup.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum RowRole {
    /// An equality linking `stage` to the next, defining state `pos` of the next stage.
    Dynamics { stage: usize, pos: usize },
    /// A stage row with at least one finite side.
    Bound,
    /// A stage row with both sides infinite: dropped.
    Free,
}

/// One stage's dimensions, variables and offsets into the flat buffers.
#[derive(Debug, Clone)]
pub(crate) struct StageDims {
    /// Inputs n_v, states n_x, carried inputs n_c.
    pub nv: usize,
    pub nx: usize,
    pub nc: usize,
    /// z indices of the inputs and of the states.
    pub inputs: Vec<usize>,
    pub states: Vec<usize>,
    /// The dynamics rows (global), in the order of the next stage's states.
    pub dynamics: Vec<usize>,
    /// Range of this stage's bound rows in [`StageData::rows`].
    pub rows: std::ops::Range<usize>,
    /// Offset of the `d̂ × d̂` P block (leading dimension d̂).
    pub m_off: usize,
    /// Offset of the `p_ξ × p_ξ` blocks (the factor of the cost-to-go P_k).
    pub p_off: usize,
    /// Offset of T_k (`p_ξ(k+1) × d̂`, leading dimension `p_ξ(k+1)`) and of
    /// T_kᵀ (`d̂ × p_ξ(k+1)`, leading dimension d̂), both padded.
    pub t_off: usize,
    /// Where the kernels read T_k and T_kᵀ: `t_off`, or the offset of an
    /// earlier stage whose blocks hold the same values (time-invariant
    /// dynamics: every stage reads one copy, which stays in cache).
    pub t_read: usize,
    /// Where the kernels read the P block: `m_off`, or an earlier equal
    /// block's offset.
    pub h_read: usize,
    /// Offsets of the per-stage vectors of length n_v and of length p_ξ.
    pub v_off: usize,
    pub xi_off: usize,
    /// d̂ and p_ξ (see [`StageDims::dp`], [`StageDims::pxi`]).
    dpad: usize,
    xipad: usize,
}

/// `n` rounded up to a multiple of 4 (the lanes of the kernels).
pub(crate) fn pad4(n: usize) -> usize {
    n.div_ceil(4) * 4
}

impl StageDims {
    /// `d = n_v + n_x + n_c`.
    pub fn d(&self) -> usize {
        self.nv + self.nx + self.nc
    }
    /// `n_ξ = n_x + n_c`.
    pub fn nxi(&self) -> usize {
        self.nx + self.nc
    }
    /// `n_v + n_x`: the columns of T.
    pub fn nvx(&self) -> usize {
        self.nv + self.nx
    }
    /// Where ξ starts in the stage coordinates (`n_v`).
    #[inline(always)]
    pub fn pv(&self) -> usize {
        self.nv
    }
    /// `p_ξ = ⌈n_ξ⌉₄`: the stored length of the stage's ξ vectors.
    #[inline(always)]
    pub fn pxi(&self) -> usize {
        self.xipad
    }
    /// `d̂ = ⌈d⌉₄`: the padded stage dimension.
    #[inline(always)]
    pub fn dp(&self) -> usize {
        self.dpad
    }
    /// The stage's entries of `x` (a vector over z) into `out`: inputs at
    /// `0..n_v`, states at `n_v..n_v + n_x` (the other entries untouched).
    #[inline(always)]
    pub fn gather(&self, x: &[f64], out: &mut [f64]) {
        for (p, &j) in self.inputs.iter().enumerate() {
            out[p] = x[j];
        }
        for (p, &j) in self.states.iter().enumerate() {
            out[self.nv + p] = x[j];
        }
    }
    /// [`StageDims::gather`] added to the entries of `out`.
    #[inline(always)]
    pub fn gather_add(&self, x: &[f64], out: &mut [f64]) {
        for (p, &j) in self.inputs.iter().enumerate() {
            out[p] += x[j];
        }
        for (p, &j) in self.states.iter().enumerate() {
            out[self.nv + p] += x[j];
        }
    }
    /// The inverse of [`StageDims::gather`]: the stage's entries of `x` from `v`.
    #[inline(always)]
    pub fn scatter(&self, v: &[f64], x: &mut [f64]) {
        for (p, &j) in self.inputs.iter().enumerate() {
            x[j] = v[p];
        }
        for (p, &j) in self.states.iter().enumerate() {
            x[j] = v[self.nv + p];
        }
    }
}

/// Everything the Riccati recursion reads from the QP.
#[derive(Debug, Clone)]
pub(crate) struct StageData {
    pub stages: Vec<StageDims>,
    /// Role of each row of A.
    pub role: Vec<RowRole>,
    /// Finite upper / lower side of each bound row.
    pub has_u: Vec<bool>,
    pub has_l: Vec<bool>,
    /// The bound rows, stage by stage.
    pub rows: Vec<usize>,
    /// The dynamics rows, stage by stage.
    pub dyn_rows: Vec<usize>,
    /// Entries of `rows[r]`: `entry_ptr[r]..entry_ptr[r + 1]` into `entry_local` / `entry_val`.
    pub entry_ptr: Vec<usize>,
    pub entry_local: Vec<usize>,
    /// The z index of each entry.
    pub entry_col: Vec<usize>,
    /// The row of A (global index) of each entry.
    pub entry_row: Vec<usize>,
    pub entry_val: Vec<f64>,
    entry_src: Vec<usize>,
    /// `‖aᵢ‖²` of each bound row (by position in `rows`).
    pub row_norm2: Vec<f64>,
    /// The T blocks (`p_ξ(k+1) × d̂`) and their transposes
    /// (`d̂ × p_ξ(k+1)`), both at `t_off`, padded.
    pub t: Vec<f64>,
    pub tt: Vec<f64>,
    /// (index into t, index into tt, position in A's values) of each dynamics entry.
    t_src: Vec<(usize, usize, usize)>,
    /// The P blocks, `d̂ × d̂` each (padded), full symmetric, at `m_off`.
    pub h0: Vec<f64>,
    h0_src: Vec<(usize, usize, usize)>,
    /// Positions in A's values of the unit next-state coefficients.
    unit_src: Vec<usize>,
    /// Lengths of the flat buffers and the largest padded block sizes
    /// (`max_d` the largest d̂, `max_nxi` the largest p_ξ).
    pub p_len: usize,
    pub v_len: usize,
    pub xi_len: usize,
    pub max_d: usize,
    pub max_nxi: usize,
    /// Whether some row of A is [`RowRole::Free`] (its Az is not among
    /// the stage products).
    pub has_free_rows: bool,
}

/// The refusal of a stage row with `l = u`: as two inequality sides both
/// slacks go to zero together, their weights λ/s grow without bound (past
/// 1e15 at μ = 1e-7 on a test chain) and the recursion loses every digit;
/// an exact treatment would need stage-wise equality constraints in the
/// recursion.
pub(crate) fn equality_row() -> SolverError {
    SolverError::Unsupported {
        backend: crate::backend::Backend::RiccatiIpm,
        operation: "a stage row with l = u (only the dynamics rows may be equalities)",
    }
}

fn stage_err(reason: String) -> SolverError {
    SolverError::Qp(QpError::Stages { reason })
}

impl StageData {
    /// Extracts the stage data of `qp` described by `structure` (checked
    /// here against the QP); refuses dynamics rows that are not equalities
    /// and stage rows that are.
    pub fn new(qp: &Qp, structure: &StageStructure) -> Result<Self, SolverError> {
        let own = structure.ownership(qp)?;
        let (n, m) = (qp.n(), qp.m());
        let (l, u) = (qp.l(), qp.u());
        let a = qp.a();
        let specs = structure.stages();
        let kk = specs.len();

        // Row roles and sides.
        let mut role = vec![RowRole::Free; m];
        let mut has_u = vec![false; m];
        let mut has_l = vec![false; m];
        for i in 0..m {
            match own.row[i] {
                RowSlot::Dynamics(stage, pos) => {
                    if l[i] != u[i] {
                        return Err(stage_err(format!(
                            "row {i} (dynamics {pos} of stage {stage}) must be an equality, has l = {} < u = {}",
                            l[i], u[i]
                        )));
                    }
                    role[i] = RowRole::Dynamics { stage, pos };
                }
                RowSlot::Constraint(_) => {
                    if l[i] == u[i] {
                        return Err(equality_row());
                    }
                    has_u[i] = u[i] < BIG;
                    has_l[i] = l[i] > -BIG;
                    if has_u[i] || has_l[i] {
                        role[i] = RowRole::Bound;
                    }
                }
            }
        }

        // Carried inputs of each stage: inputs of the previous stage touched
        // by one of its rows.
        let mut carried_flag: Vec<Vec<bool>> = (0..kk)
            .map(|k| vec![false; if k > 0 { specs[k - 1].inputs.len() } else { 0 }])
            .collect();
        for j in 0..n {
            if let VarSlot::Input(s, p) = own.var[j] {
                for idx in a.colptr[j]..a.colptr[j + 1] {
                    if let RowSlot::Constraint(k) = own.row[a.rowval[idx]] {
                        if k == s + 1 && role[a.rowval[idx]] == RowRole::Bound {
                            carried_flag[k][p] = true;
                        }
                    }
                }
            }
        }
        let carried: Vec<Vec<usize>> = carried_flag
            .iter()
            .map(|f| (0..f.len()).filter(|&p| f[p]).collect())
            .collect();
        // Position of a previous-stage input among the carried ones.
        let carried_index: Vec<Vec<usize>> = carried_flag
            .iter()
            .zip(&carried)
            .map(|(f, c)| {
                let mut idx = vec![NONE; f.len()];
                for (ci, &p) in c.iter().enumerate() {
                    idx[p] = ci;
                }
                idx
            })
            .collect();

        // Dimensions and offsets; bound rows in stage order.
        let mut stages = Vec::with_capacity(kk);
        let mut rows = Vec::new();
        let (mut m_len, mut p_len, mut t_len, mut v_len, mut xi_len) = (0, 0, 0, 0, 0);
        let (mut max_d, mut max_nxi) = (0, 0);
        for (k, spec) in specs.iter().enumerate() {
            let start = rows.len();
            rows.extend(
                spec.rows
                    .iter()
                    .copied()
                    .filter(|&i| role[i] == RowRole::Bound),
            );
            let dims = StageDims {
                nv: spec.inputs.len(),
                nx: spec.state.len(),
                nc: carried[k].len(),
                inputs: spec.inputs.clone(),
                states: spec.state.clone(),
                dynamics: spec.dynamics.clone(),
                rows: start..rows.len(),
                m_off: m_len,
                p_off: p_len,
                t_off: t_len,
                t_read: t_len,
                h_read: m_len,
                v_off: v_len,
                xi_off: xi_len,
                dpad: pad4(spec.inputs.len() + spec.state.len() + carried[k].len()),
                xipad: pad4(spec.state.len() + carried[k].len()),
            };
            let (dp, pxi) = (dims.dp(), dims.pxi());
            m_len += dp * dp;
            p_len += pxi * pxi;
            v_len += dims.nv;
            xi_len += pxi;
            max_d = max_d.max(dp);
            max_nxi = max_nxi.max(pxi);
            if k + 1 < kk {
                let next_pxi = pad4(specs[k + 1].state.len() + carried[k + 1].len());
                t_len += next_pxi * dp;
            }
            stages.push(dims);
        }

        // Local index of variable j in stage k's coordinates.
        let local = |k: usize, j: usize| -> usize {
            let s = &stages[k];
            match own.var[j] {
                VarSlot::Input(sk, p) if sk == k => p,
                VarSlot::State(sk, p) if sk == k => s.pv() + p,
                VarSlot::Input(sk, p) if sk + 1 == k => s.pv() + s.nx + carried_index[k][p],
                _ => NONE,
            }
        };

        // Bound-row entries (CSR over the rows list), T blocks, unit coefficients.
        let mut row_pos = vec![NONE; m];
        for (r, &i) in rows.iter().enumerate() {
            row_pos[i] = r;
        }
        let mut count = vec![0usize; rows.len() + 1];
        for idx in 0..a.nnz() {
            let r = row_pos[a.rowval[idx]];
            if r != NONE {
                count[r + 1] += 1;
            }
        }
        for r in 0..rows.len() {
            count[r + 1] += count[r];
        }
        let entry_ptr = count.clone();
        let nnz_rows = entry_ptr[rows.len()];
        let mut fill = count;
        let mut entry_local = vec![0; nnz_rows];
        let mut entry_col = vec![0; nnz_rows];
        let mut entry_src = vec![0; nnz_rows];
        let mut t = vec![0.0; t_len];
        let mut t_src = Vec::new();
        let mut unit_src = Vec::new();
        let stage_of_row = |i: usize| match own.row[i] {
            RowSlot::Dynamics(k, _) | RowSlot::Constraint(k) => k,
        };
        for j in 0..n {
            for idx in a.colptr[j]..a.colptr[j + 1] {
                let i = a.rowval[idx];
                match role[i] {
                    RowRole::Bound => {
                        let k = stage_of_row(i);
                        let r = row_pos[i];
                        let e = fill[r];
                        fill[r] += 1;
                        entry_local[e] = local(k, j);
                        entry_col[e] = j;
                        entry_src[e] = idx;
                    }
                    RowRole::Dynamics { stage: k, pos } => {
                        if own.var[j].stage() == k {
                            let s = &stages[k];
                            let next_pxi = stages[k + 1].pxi();
                            let col = local(k, j);
                            t_src.push((
                                s.t_off + col * next_pxi + pos,
                                s.t_off + pos * s.dp() + col,
                                idx,
                            ));
                        } else {
                            unit_src.push(idx);
                        }
                    }
                    RowRole::Free => {}
                }
            }
        }
        // Carried selections in T and Tᵀ.
        let mut tt = vec![0.0; t_len];
        for k in 0..kk.saturating_sub(1) {
            let next = &stages[k + 1];
            let next_pxi = next.pxi();
            for (ci, &p) in carried[k + 1].iter().enumerate() {
                t[stages[k].t_off + p * next_pxi + next.nx + ci] = 1.0;
                tt[stages[k].t_off + (next.nx + ci) * stages[k].dp() + p] = 1.0;
            }
        }

        // P blocks.
        let pm = qp.p();
        let mut h0_src = Vec::new();
        for j in 0..n {
            for idx in pm.colptr[j]..pm.colptr[j + 1] {
                let i = pm.rowval[idx];
                let k = own.var[j].stage();
                let s = &stages[k];
                let (li, lj) = (local(k, i), local(k, j));
                let d = s.dp();
                let a_pos = s.m_off + lj * d + li;
                let b_pos = if li == lj {
                    NONE
                } else {
                    s.m_off + li * d + lj
                };
                h0_src.push((a_pos, b_pos, idx));
            }
        }

        let dyn_rows = stages
            .iter()
            .flat_map(|s| s.dynamics.iter().copied())
            .collect();
        let n_bound = rows.len();
        let mut entry_row = vec![0; nnz_rows];
        for (r, &i) in rows.iter().enumerate() {
            entry_row[entry_ptr[r]..entry_ptr[r + 1]].fill(i);
        }
        let has_free_rows = role.contains(&RowRole::Free);
        let mut data = Self {
            stages,
            dyn_rows,
            role,
            has_u,
            has_l,
            rows,
            entry_ptr,
            entry_local,
            entry_col,
            entry_row,
            entry_val: vec![0.0; nnz_rows],
            entry_src,
            row_norm2: vec![0.0; n_bound],
            t,
            tt,
            t_src,
            h0: vec![0.0; m_len],
            h0_src,
            unit_src,
            p_len,
            v_len,
            xi_len,
            max_d,
            max_nxi,
            has_free_rows,
        };
        data.reload_a(a.nzval.as_slice());
        data.reload_p(pm.nzval.as_slice());
        Ok(data)
    }

    /// `Az`, `Pz` and `Aᵀy` through the stage blocks (T, the P blocks, the
    /// bound-row entries): equal to the products with the QP's A and P,
    /// whose entries these blocks hold. `work` has length at least
    /// `2·max_d + max_nxi`.
    pub fn products(
        &self,
        z: &[f64],
        y: &[f64],
        az: &mut [f64],
        pz: &mut [f64],
        aty: &mut [f64],
        work: &mut [f64],
    ) {
        #[cfg(target_arch = "x86_64")]
        if has_avx2() {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { self.products_avx2(z, y, az, pz, aty, work) };
            return;
        }
        self.products_impl(z, y, az, pz, aty, work)
    }

    /// [`StageData::products`] compiled with AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn products_avx2(
        &self,
        z: &[f64],
        y: &[f64],
        az: &mut [f64],
        pz: &mut [f64],
        aty: &mut [f64],
        work: &mut [f64],
    ) {
        self.products_impl(z, y, az, pz, aty, work)
    }

    #[inline(always)]
    fn products_impl(
        &self,
        z: &[f64],
        y: &[f64],
        az: &mut [f64],
        pz: &mut [f64],
        aty: &mut [f64],
        work: &mut [f64],
    ) {
        aty.iter_mut().for_each(|v| *v = 0.0);
        let kk = self.stages.len();
        for k in 0..kk {
            let s = &self.stages[k];
            let dp = s.dp();
            let (zl, rest) = work.split_at_mut(dp);
            let (out, rest) = rest.split_at_mut(dp);
            zero_short(zl);
            s.gather(z, zl);
            // P z on the stage block.
            self.stage_p_times(s, zl, out);
            s.scatter(out, pz);
            if k + 1 < kk {
                let next = &self.stages[k + 1];
                let (pn, nx1) = (next.pxi(), next.nx);
                // Dynamics rows: x_{k+1} − T z_k; their multipliers: +y on
                // x_{k+1}, −Tᵀy on stage k's variables.
                let tz = &mut rest[..pn];
                self.t_times(s, pn, zl, tz);
                for (p, &i) in s.dynamics.iter().enumerate() {
                    let j = next.states[p];
                    az[i] = z[j] - tz[p];
                    aty[j] += y[i];
                    tz[p] = y[i];
                }
                tz[..nx1].iter_mut().for_each(|v| *v = -*v);
                let tt = &self.tt[s.t_read..s.t_read + dp * pn];
                gemv_cols(out, Init::Zero, tt, 0, dp, 0..nx1, tz);
                let pv = s.pv();
                for (p, &j) in s.inputs.iter().enumerate() {
                    aty[j] += out[p];
                }
                for (p, &j) in s.states.iter().enumerate() {
                    aty[j] += out[pv + p];
                }
            }
        }
        // Bound rows: one sweep over their entries (a row's sum in the
        // order of its entries, as `row_dot`).
        for &i in &self.rows {
            az[i] = 0.0;
        }
        for ((&i, &col), &v) in self
            .entry_row
            .iter()
            .zip(&self.entry_col)
            .zip(&self.entry_val)
        {
            az[i] += v * z[col];
            aty[col] += v * y[i];
        }
    }

    /// `T_k x` into `out[..p_ξ(k+1)]` for the padded stage vector `x`
    /// (stage `s`, the next stage's padded size `pn`): the columns of the
    /// inputs and states only (the others are zero).
    #[inline(always)]
    pub fn t_times(&self, s: &StageDims, pn: usize, x: &[f64], out: &mut [f64]) {
        let t = &self.t[s.t_read..s.t_read + pn * s.dp()];
        gemv_cols(&mut out[..pn], Init::Zero, t, 0, pn, 0..s.nvx(), x);
    }

    /// Whether some entry of `Px` exceeds `bound` in magnitude (or is NaN),
    /// found stage by stage through the P blocks (P couples no two
    /// stages), stopping at the first stage with one. `work` has length at
    /// least `2·max_d`.
    pub fn p_exceeds(&self, x: &[f64], bound: f64, work: &mut [f64]) -> bool {
        for s in &self.stages {
            let dp = s.dp();
            let (xl, rest) = work.split_at_mut(dp);
            let out = &mut rest[..dp];
            zero_short(xl);
            s.gather(x, xl);
            self.stage_p_times(s, xl, out);
            if out.iter().any(|v| v.is_nan() || v.abs() > bound) {
                return true;
            }
        }
        false
    }

    /// Stage `s`'s part of `Px` (P is block diagonal by stage) into
    /// `out[..d̂]`, from the padded stage vector `xl` of x's entries
    /// (zeros in the padding; the padding of `out` comes out zero).
    #[inline(always)]
    fn stage_p_times(&self, s: &StageDims, xl: &[f64], out: &mut [f64]) {
        let dp = s.dp();
        let h0 = &self.h0[s.h_read..s.h_read + dp * dp];
        gemv_cols(&mut out[..dp], Init::Zero, h0, 0, dp, 0..s.nvx(), xl);
    }

    /// `a_i·x` into `out[i]` for every bound row i (other entries
    /// untouched): one sweep over the entries, each row's sum in the order
    /// of [`StageData::row_dot`].
    #[inline(always)]
    pub fn rows_times(&self, x: &[f64], out: &mut [f64]) {
        for &i in &self.rows {
            out[i] = 0.0;
        }
        for ((&i, &j), &v) in self
            .entry_row
            .iter()
            .zip(&self.entry_col)
            .zip(&self.entry_val)
        {
            out[i] += v * x[j];
        }
    }

    /// `a_r·x` for bound row number r (position in `rows`).
    #[inline(always)]
    pub fn row_dot(&self, r: usize, x: &[f64]) -> f64 {
        let mut g = 0.0;
        for e in self.entry_ptr[r]..self.entry_ptr[r + 1] {
            g += self.entry_val[e] * x[self.entry_col[e]];
        }
        g
    }

    /// Re-reads the values of A (pattern unchanged).
    pub fn reload_a(&mut self, values: &[f64]) {
        for (e, &idx) in self.entry_src.iter().enumerate() {
            self.entry_val[e] = values[idx];
        }
        for r in 0..self.rows.len() {
            let vals = &self.entry_val[self.entry_ptr[r]..self.entry_ptr[r + 1]];
            self.row_norm2[r] = vals.iter().map(|v| v * v).sum();
        }
        for &(pos, pos_t, idx) in &self.t_src {
            self.t[pos] = -values[idx];
            self.tt[pos_t] = -values[idx];
        }
        let kk = self.stages.len();
        let same = |a: &StageDims, b: &StageDims| a.nv == b.nv && a.nx == b.nx && a.nc == b.nc;
        for k in 0..kk.saturating_sub(1) {
            let len = self.stages[k + 1].pxi() * self.stages[k].dp();
            let own = self.stages[k].t_off;
            // The previous stage's read offset, when its blocks have the
            // same shape (and so the same length) and the same values.
            let shared = (k > 0
                && same(&self.stages[k - 1], &self.stages[k])
                && same(&self.stages[k], &self.stages[k + 1]))
            .then(|| self.stages[k - 1].t_read)
            .filter(|&r| self.t[r..r + len] == self.t[own..own + len]);
            self.stages[k].t_read = shared.unwrap_or(own);
        }
    }

    /// Re-reads the values of P's upper triangle (pattern unchanged).
    pub fn reload_p(&mut self, values: &[f64]) {
        self.h0.iter_mut().for_each(|v| *v = 0.0);
        for &(a_pos, b_pos, idx) in &self.h0_src {
            self.h0[a_pos] += values[idx];
            if b_pos != NONE {
                self.h0[b_pos] += values[idx];
            }
        }
        for k in 0..self.stages.len() {
            let (d, own) = (self.stages[k].dp(), self.stages[k].m_off);
            let (a, b) = (&self.stages[k], self.stages.get(k.wrapping_sub(1)));
            let shared = b
                .is_some_and(|b| b.nv == a.nv && b.nx == a.nx && b.nc == a.nc)
                .then(|| self.stages[k - 1].h_read)
                .filter(|&r| self.h0[r..r + d * d] == self.h0[own..own + d * d]);
            self.stages[k].h_read = shared.unwrap_or(own);
        }
    }

    /// The largest diagonal entry of the P blocks (0 for P = 0).
    pub fn p_diag_max(&self) -> f64 {
        let mut max = 0.0f64;
        for s in &self.stages {
            let dp = s.dp();
            for j in 0..s.d() {
                max = max.max(self.h0[s.m_off + j * dp + j]);
            }
        }
        max
    }

    /// Whether new values of A keep every next-state coefficient equal to 1;
    /// the offending position otherwise.
    pub fn check_unit_coefficients(&self, values: &[f64]) -> Result<(), usize> {
        match self.unit_src.iter().find(|&&idx| values[idx] != 1.0) {
            Some(&idx) => Err(idx),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::csc::CscMatrix;
    use crate::stages::Stage;

    /// A three-stage QP with every kind of row: z = [u0, x1a, x1b, u1, s1, x2a, x2b].
    /// Stage 0: u0; stage 1: x1 (2), u1, slack s1; stage 2: x2 (2).
    /// Rows: 0–1 dynamics 0 → 1, 2–3 dynamics 1 → 2, 4 box on u0, 5 rate
    /// u1 − u0, 6 soft x1a + s1 ≥ −1, 7 general x1a + 2 x1b + u1, 8 s1 ≥ 0,
    /// 9 box on x2b, 10 free row on x2a.
    pub(crate) fn staged_qp() -> Qp {
        let p_rows = [0, 1, 1, 2, 3, 4, 5, 5, 6, 1];
        let p_cols = [0, 1, 2, 2, 3, 4, 5, 6, 6, 3];
        let p_vals = [2.0, 3.0, 0.5, 2.0, 1.0, 4.0, 1.5, 0.2, 1.0, 0.3];
        let p = CscMatrix::from_triplets("P", 7, 7, &p_rows, &p_cols, &p_vals).unwrap();
        let trip: Vec<(usize, usize, f64)> = vec![
            (0, 1, 1.0),
            (0, 0, -0.5),
            (1, 2, 1.0),
            (1, 0, -1.0),
            (2, 5, 1.0),
            (2, 1, -1.1),
            (2, 2, -0.2),
            (2, 3, -0.4),
            (3, 6, 1.0),
            (3, 2, -0.9),
            (3, 1, 0.3),
            (3, 3, -1.0),
            (4, 0, 1.0),
            (5, 3, 1.0),
            (5, 0, -1.0),
            (6, 1, 1.0),
            (6, 4, 1.0),
            (7, 1, 1.0),
            (7, 2, 2.0),
            (7, 3, 1.0),
            (8, 4, 1.0),
            (9, 6, 1.0),
            (10, 5, 1.0),
        ];
        let r: Vec<usize> = trip.iter().map(|t| t.0).collect();
        let c: Vec<usize> = trip.iter().map(|t| t.1).collect();
        let v: Vec<f64> = trip.iter().map(|t| t.2).collect();
        let a = CscMatrix::from_triplets("A", 11, 7, &r, &c, &v).unwrap();
        let inf = f64::INFINITY;
        let l = vec![0.3, -0.2, 0.0, 0.1, -1.0, -0.5, -1.0, -2.0, 0.0, -0.8, -inf];
        let u = vec![0.3, -0.2, 0.0, 0.1, 1.0, 0.5, inf, 2.0, inf, 0.8, inf];
        let q = vec![0.5, -1.0, 0.2, 0.1, 1.0, -0.3, 0.4];
        let stages = StageStructure::new(vec![
            Stage {
                state: vec![],
                inputs: vec![0],
                dynamics: vec![0, 1],
                rows: vec![4],
            },
            Stage {
                state: vec![1, 2],
                inputs: vec![3, 4],
                dynamics: vec![2, 3],
                rows: vec![5, 6, 7, 8],
            },
            Stage {
                state: vec![5, 6],
                inputs: vec![],
                dynamics: vec![],
                rows: vec![9, 10],
            },
        ])
        .unwrap();
        Qp::new(p, q, 0.0, a, l, u)
            .unwrap()
            .with_stages(stages)
            .unwrap()
    }

    #[test]
    fn layout_carries_the_rate_row_input_and_drops_the_free_row() {
        let qp = staged_qp();
        let d = StageData::new(&qp, qp.stages().unwrap()).unwrap();
        assert_eq!(d.stages[1].nc, 1, "u0 is carried into stage 1");
        assert_eq!(d.stages[2].nc, 0);
        assert_eq!(d.role[10], RowRole::Free);
        assert!(matches!(d.role[2], RowRole::Dynamics { stage: 1, pos: 0 }));
        assert_eq!(d.rows, vec![4, 5, 6, 7, 8, 9]);
    }

    #[test]
    fn stage_products_equal_the_sparse_ones() {
        let qp = staged_qp();
        let d = StageData::new(&qp, qp.stages().unwrap()).unwrap();
        let z: Vec<f64> = (0..7).map(|j| 0.3 * j as f64 - 0.7).collect();
        let mut y: Vec<f64> = (0..11).map(|i| 0.2 * i as f64 - 1.1).collect();
        // The method keeps the multiplier of a free row at 0.
        y[10] = 0.0;
        let (mut az, mut pz, mut aty) = (vec![0.0; 11], vec![0.0; 7], vec![0.0; 7]);
        let mut work = vec![0.0; 2 * d.max_d + d.max_nxi];
        d.products(&z, &y, &mut az, &mut pz, &mut aty, &mut work);
        let (mut az0, mut pz0, mut aty0) = (vec![0.0; 11], vec![0.0; 7], vec![0.0; 7]);
        qp.a().mul_add(&z, &mut az0);
        qp.p().sym_upper_mul_add(&z, &mut pz0);
        qp.a().tr_mul_add(&y, &mut aty0);
        // The free row is not part of the method: its Az is not formed.
        az0[10] = az[10];
        for (a, b) in az
            .iter()
            .zip(&az0)
            .chain(pz.iter().zip(&pz0))
            .chain(aty.iter().zip(&aty0))
        {
            assert!((a - b).abs() < 1e-14, "{a} vs {b}");
        }
    }

    #[test]
    fn the_stage_test_of_px_agrees_with_the_product() {
        let qp = staged_qp();
        let d = StageData::new(&qp, qp.stages().unwrap()).unwrap();
        let x: Vec<f64> = (0..7).map(|j| 0.5 * j as f64 - 1.2).collect();
        let mut px = vec![0.0; 7];
        qp.p().sym_upper_mul_add(&x, &mut px);
        let max = px.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let mut work = vec![0.0; 2 * d.max_d + d.max_nxi];
        assert!(d.p_exceeds(&x, 0.99 * max, &mut work));
        assert!(!d.p_exceeds(&x, 1.01 * max, &mut work));
        let mut nan = x.clone();
        nan[6] = f64::NAN;
        assert!(d.p_exceeds(&nan, 1e300, &mut work));
    }

    #[test]
    fn a_dynamics_row_that_is_an_inequality_is_refused() {
        let mut qp = staged_qp();
        let (l, _) = qp.bounds_mut();
        l[2] = -1.0;
        let err = StageData::new(&qp, qp.stages().unwrap()).unwrap_err();
        assert!(err.to_string().contains("must be an equality"), "{err}");
    }
}
