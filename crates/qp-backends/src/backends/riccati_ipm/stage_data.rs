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
//! Values are re-read from the QP on matrix updates (P, A); the pattern,
//! the carried sets and the row roles are frozen.

use crate::error::{QpError, SolverError};
use crate::qp::Qp;
use crate::stages::{RowSlot, StageStructure, VarSlot};

use crate::backends::newton::ipm::BIG;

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
    /// Offset of the `d × d` blocks (M, the P block).
    pub m_off: usize,
    /// Offset of the `n_ξ × n_ξ` blocks (cost-to-go P_k).
    pub p_off: usize,
    /// Offset of T_k (`n_ξ(k+1) × (n_v + n_x)`, column-major).
    pub t_off: usize,
    /// Offsets of the per-stage vectors of length n_v and of length n_ξ.
    pub v_off: usize,
    pub xi_off: usize,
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
    /// Entries of `rows[r]`: `entry_ptr[r]..entry_ptr[r + 1]` into `entry_local` / `entry_val`.
    pub entry_ptr: Vec<usize>,
    pub entry_local: Vec<usize>,
    pub entry_val: Vec<f64>,
    entry_src: Vec<usize>,
    /// The T blocks.
    pub t: Vec<f64>,
    t_src: Vec<(usize, usize)>,
    /// The P blocks, `d × d` each, full symmetric, at `m_off`.
    pub h0: Vec<f64>,
    h0_src: Vec<(usize, usize, usize)>,
    /// Positions in A's values of the unit next-state coefficients.
    unit_src: Vec<usize>,
    /// Lengths of the flat buffers and the largest block sizes.
    pub m_len: usize,
    pub p_len: usize,
    pub v_len: usize,
    pub xi_len: usize,
    pub max_d: usize,
    pub max_nxi: usize,
    pub max_y: usize,
}

fn stage_err(reason: String) -> SolverError {
    SolverError::Qp(QpError::Stages { reason })
}

impl StageData {
    /// Extracts the stage data of `qp` described by `structure` (checked
    /// here against the QP); refuses dynamics rows that are not equalities.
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
        let (mut max_d, mut max_nxi, mut max_y) = (0, 0, 0);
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
                v_off: v_len,
                xi_off: xi_len,
            };
            let (d, nxi) = (dims.d(), dims.nxi());
            m_len += d * d;
            p_len += nxi * nxi;
            v_len += dims.nv;
            xi_len += nxi;
            max_d = max_d.max(d);
            max_nxi = max_nxi.max(nxi);
            if k + 1 < kk {
                let next_nxi = specs[k + 1].state.len() + carried[k + 1].len();
                t_len += next_nxi * dims.nvx();
                max_y = max_y.max(next_nxi * dims.nvx());
            }
            stages.push(dims);
        }

        // Local index of variable j in stage k's coordinates.
        let local = |k: usize, j: usize| -> usize {
            let s = &stages[k];
            match own.var[j] {
                VarSlot::Input(sk, p) if sk == k => p,
                VarSlot::State(sk, p) if sk == k => s.nv + p,
                VarSlot::Input(sk, p) if sk + 1 == k => s.nvx() + carried_index[k][p],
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
                        entry_src[e] = idx;
                    }
                    RowRole::Dynamics { stage: k, pos } => {
                        if own.var[j].stage() == k {
                            let s = &stages[k];
                            let next_nxi = stages[k + 1].nxi();
                            let col = local(k, j);
                            t_src.push((s.t_off + col * next_nxi + pos, idx));
                        } else {
                            unit_src.push(idx);
                        }
                    }
                    RowRole::Free => {}
                }
            }
        }
        // Carried selections in T.
        for k in 0..kk.saturating_sub(1) {
            let next = &stages[k + 1];
            let next_nxi = next.nxi();
            for (ci, &p) in carried[k + 1].iter().enumerate() {
                t[stages[k].t_off + p * next_nxi + next.nx + ci] = 1.0;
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
                let d = s.d();
                let a_pos = s.m_off + lj * d + li;
                let b_pos = if li == lj {
                    NONE
                } else {
                    s.m_off + li * d + lj
                };
                h0_src.push((a_pos, b_pos, idx));
            }
        }

        let mut data = Self {
            stages,
            role,
            has_u,
            has_l,
            rows,
            entry_ptr,
            entry_local,
            entry_val: vec![0.0; nnz_rows],
            entry_src,
            t,
            t_src,
            h0: vec![0.0; m_len],
            h0_src,
            unit_src,
            m_len,
            p_len,
            v_len,
            xi_len,
            max_d,
            max_nxi,
            max_y,
        };
        data.reload_a(a.nzval.as_slice());
        data.reload_p(pm.nzval.as_slice());
        Ok(data)
    }

    /// Re-reads the values of A (pattern unchanged).
    pub fn reload_a(&mut self, values: &[f64]) {
        for (e, &idx) in self.entry_src.iter().enumerate() {
            self.entry_val[e] = values[idx];
        }
        for &(pos, idx) in &self.t_src {
            self.t[pos] = -values[idx];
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
