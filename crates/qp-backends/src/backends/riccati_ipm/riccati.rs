//! The Riccati factorization and solve of the stage-structured Newton
//! system (the math is in the [module docs](super)).
//!
//! * [`Riccati::factor`] runs the backward matrix recursion once per
//!   iteration: `M_k = H_k + T_kᵀ P_{k+1} T_k`, the Cholesky factor
//!   `L_k L_kᵀ = M_vv`, the gain `K_k = L_k⁻¹ M_vξ` and the cost-to-go
//!   `P_k = M_ξξ − K_kᵀ K_k`.
//! * [`Riccati::solve`] runs the backward vector recursion and the forward
//!   substitution for a right-hand side, as often as needed per factorization
//!   (predictor and corrector).
//!
//! Every buffer is sized at construction.

use faer::reborrow::Reborrow;
use faer::{Accum, MatMut, MatRef};

use crate::error::SolverError;

use super::kernels::{self, gemm, gemv, gemv_transpose, trsm_lower, Cholesky};
use super::stage_data::StageData;

/// Relative size of the diagonal shift added to a stage's input block when
/// its Cholesky factorization breaks down.
const BREAKDOWN_SHIFT: f64 = 1e-12;

fn mat(buf: &[f64], rows: usize, cols: usize) -> MatRef<'_, f64> {
    MatRef::from_column_major_slice(&buf[..rows * cols], rows, cols)
}

fn mat_mut(buf: &mut [f64], rows: usize, cols: usize) -> MatMut<'_, f64> {
    MatMut::from_column_major_slice_mut(&mut buf[..rows * cols], rows, cols)
}

/// The factorization and its workspace.
pub(crate) struct Riccati {
    /// Per stage, `d × d`: M, then in place L_k (lower `n_v × n_v`) and K_k (rows 0..n_v, columns n_v..d).
    m: Vec<f64>,
    /// Per stage, `n_ξ × n_ξ`: P_k.
    pk: Vec<f64>,
    /// Per stage: k̃_k (n_v) and p_k (n_ξ) of the last solve.
    kv: Vec<f64>,
    pv: Vec<f64>,
    /// Scratch: P_{k+1} T_k, a stage vector, the next-stage vector, ξ and ξ⁺.
    y: Vec<f64>,
    work: Vec<f64>,
    work2: Vec<f64>,
    xi: Vec<f64>,
    xi_next: Vec<f64>,
    diag: Vec<f64>,
    /// Cholesky factor of P_0 when the first stage has a state to optimize.
    l0: Vec<f64>,
    chol: Cholesky,
    /// Diagonal shifts the last factorization needed (breakdowns).
    pub shifts: usize,
}

impl Riccati {
    /// The workspace for `data`.
    pub fn new(data: &StageData) -> Self {
        let first_nxi = data.stages.first().map_or(0, |s| s.nxi());
        Self {
            m: vec![0.0; data.m_len],
            pk: vec![0.0; data.p_len],
            kv: vec![0.0; data.v_len],
            pv: vec![0.0; data.xi_len],
            y: vec![0.0; data.max_y],
            work: vec![0.0; data.max_d],
            work2: vec![0.0; data.max_d.max(data.max_nxi)],
            xi: vec![0.0; data.max_nxi],
            xi_next: vec![0.0; data.max_nxi],
            diag: vec![0.0; data.max_d],
            l0: vec![0.0; first_nxi * first_nxi],
            chol: Cholesky::new(data.max_d.max(first_nxi)),
            shifts: 0,
        }
    }

    /// The backward matrix recursion with the row weights `w` (one per row
    /// of A; only bound rows are read).
    pub fn factor(&mut self, data: &StageData, w: &[f64]) -> Result<(), SolverError> {
        self.shifts = 0;
        let kk = data.stages.len();
        for k in (0..kk).rev() {
            let s = &data.stages[k];
            let (d, nv, nvx, nxi) = (s.d(), s.nv, s.nvx(), s.nxi());
            let (head, tail) = self.pk.split_at_mut(s.p_off + nxi * nxi);
            let mblock = &mut self.m[s.m_off..s.m_off + d * d];
            mblock.copy_from_slice(&data.h0[s.m_off..s.m_off + d * d]);
            // Bound rows: W aᵢᵀaᵢ (a diagonal entry for a single-entry row).
            for r in s.rows.clone() {
                let wi = w[data.rows[r]];
                let (e0, e1) = (data.entry_ptr[r], data.entry_ptr[r + 1]);
                for ea in e0..e1 {
                    let (la, va) = (data.entry_local[ea], wi * data.entry_val[ea]);
                    for eb in e0..e1 {
                        mblock[la * d + data.entry_local[eb]] += va * data.entry_val[eb];
                    }
                }
            }
            // T_kᵀ P_{k+1} T_k on the [v; x] block.
            if k + 1 < kk {
                let next = &data.stages[k + 1];
                let nn = next.nxi();
                let t = mat(&data.t[s.t_off..], nn, nvx);
                let pn = mat(tail, nn, nn);
                gemm(mat_mut(&mut self.y, nn, nvx), Accum::Replace, pn, t, 1.0);
                let mm = mat_mut(mblock, d, d).submatrix_mut(0, 0, nvx, nvx);
                gemm(mm, Accum::Add, t.transpose(), mat(&self.y, nn, nvx), 1.0);
            }
            // L_k, K_k.
            if nv > 0 {
                for i in 0..nv {
                    self.diag[i] = mblock[i * d + i];
                }
                let ok = self
                    .chol
                    .factor(mat_mut(mblock, d, d).submatrix_mut(0, 0, nv, nv))
                    .is_ok();
                if !ok {
                    // Restore the lower triangle from the upper one and shift.
                    let scale = self.diag[..nv].iter().fold(1.0f64, |a, v| a.max(v.abs()));
                    for j in 0..nv {
                        for i in j + 1..nv {
                            mblock[j * d + i] = mblock[i * d + j];
                        }
                        mblock[j * d + j] = self.diag[j] + BREAKDOWN_SHIFT * scale;
                    }
                    self.shifts += 1;
                    if self
                        .chol
                        .factor(mat_mut(mblock, d, d).submatrix_mut(0, 0, nv, nv))
                        .is_err()
                    {
                        return Err(SolverError::Numerical(format!(
                            "stage {k}: the input block of the Riccati recursion is not positive definite"
                        )));
                    }
                }
                let (lu, kblk) = mat_mut(mblock, d, d).split_at_col_mut(nv);
                trsm_lower(lu.rb().submatrix(0, 0, nv, nv), kblk.subrows_mut(0, nv));
            }
            // P_k = M_ξξ − KᵀK.
            if nxi > 0 {
                let pblock = &mut head[s.p_off..];
                let mref = mat(mblock, d, d);
                let mut pm = mat_mut(pblock, nxi, nxi);
                pm.copy_from(mref.submatrix(nv, nv, nxi, nxi));
                if nv > 0 {
                    let kmat = mref.submatrix(0, nv, nv, nxi);
                    gemm(pm, Accum::Add, kmat.transpose(), kmat, -1.0);
                }
            }
        }
        // A first stage with a state: factor P_0 for the free ξ_0.
        if let Some(s) = data.stages.first() {
            let nxi = s.nxi();
            if nxi > 0 {
                self.l0
                    .copy_from_slice(&self.pk[s.p_off..s.p_off + nxi * nxi]);
                if self.chol.factor(mat_mut(&mut self.l0, nxi, nxi)).is_err() {
                    return Err(SolverError::Numerical(
                        "the cost-to-go of the first stage's state is not positive definite".into(),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Solves the stage LQ problem `min ½ zᵀHz + hᵀz` subject to the
    /// dynamics `x_{k+1} = T_k [v_k; x_k] + c` (`c[i]` for dynamics row i),
    /// with the last factorization: the minimizer into `z`, the multipliers
    /// of the dynamics rows into `pi` (other entries untouched).
    pub fn solve(&mut self, data: &StageData, h: &[f64], c: &[f64], z: &mut [f64], pi: &mut [f64]) {
        let kk = data.stages.len();
        // Backward: k̃_k and p_k.
        for k in (0..kk).rev() {
            let s = &data.stages[k];
            let (d, nv, nvx, nxi) = (s.d(), s.nv, s.nvx(), s.nxi());
            let mv = &mut self.work[..d];
            for (p, &j) in s.inputs.iter().enumerate() {
                mv[p] = h[j];
            }
            for (p, &j) in s.states.iter().enumerate() {
                mv[nv + p] = h[j];
            }
            mv[nvx..].iter_mut().for_each(|v| *v = 0.0);
            if k + 1 < kk {
                let next = &data.stages[k + 1];
                let nn = next.nxi();
                // e = P_{k+1} c̃ + p_{k+1}
                let e = &mut self.work2[..nn];
                e.copy_from_slice(&self.pv[next.xi_off..next.xi_off + nn]);
                for (p, &i) in s.dynamics.iter().enumerate() {
                    let ci = c[i];
                    if ci != 0.0 {
                        let col = &self.pk[next.p_off + p * nn..next.p_off + (p + 1) * nn];
                        for r in 0..nn {
                            e[r] += col[r] * ci;
                        }
                    }
                }
                gemv_transpose(mat(&data.t[s.t_off..], nn, nvx), e, &mut mv[..nvx], 1.0);
            }
            let mref = mat(&self.m[s.m_off..], d, d);
            let kvec = &mut self.kv[s.v_off..s.v_off + nv];
            kvec.copy_from_slice(&mv[..nv]);
            kernels::trsv_lower(mref.submatrix(0, 0, nv, nv), kvec);
            let pvec = &mut self.pv[s.xi_off..s.xi_off + nxi];
            pvec.copy_from_slice(&mv[nv..d]);
            gemv_transpose(mref.submatrix(0, nv, nv, nxi), kvec, pvec, -1.0);
        }
        // ξ_0.
        let first = &data.stages[0];
        let n0 = first.nxi();
        for r in 0..n0 {
            self.xi[r] = -self.pv[first.xi_off + r];
        }
        if n0 > 0 {
            let l0 = mat(&self.l0, n0, n0);
            kernels::trsv_lower(l0, &mut self.xi[..n0]);
            kernels::trsv_lower_transpose(l0, &mut self.xi[..n0]);
        }
        // Forward: v_k, ξ_{k+1}, π_k.
        for k in 0..kk {
            let s = &data.stages[k];
            let (d, nv, nvx, nxi) = (s.d(), s.nv, s.nvx(), s.nxi());
            let mref = mat(&self.m[s.m_off..], d, d);
            let v = &mut self.work[..nvx];
            v[..nv].copy_from_slice(&self.kv[s.v_off..s.v_off + nv]);
            gemv(
                mref.submatrix(0, nv, nv, nxi),
                &self.xi[..nxi],
                &mut v[..nv],
                1.0,
            );
            v[..nv].iter_mut().for_each(|x| *x = -*x);
            kernels::trsv_lower_transpose(mref.submatrix(0, 0, nv, nv), &mut v[..nv]);
            v[nv..nvx].copy_from_slice(&self.xi[..s.nx]);
            for (p, &j) in s.inputs.iter().enumerate() {
                z[j] = v[p];
            }
            for (p, &j) in s.states.iter().enumerate() {
                z[j] = v[nv + p];
            }
            if k + 1 < kk {
                let next = &data.stages[k + 1];
                let nn = next.nxi();
                let xn = &mut self.xi_next[..nn];
                xn.iter_mut().for_each(|x| *x = 0.0);
                for (p, &i) in s.dynamics.iter().enumerate() {
                    xn[p] = c[i];
                }
                gemv(mat(&data.t[s.t_off..], nn, nvx), v, xn, 1.0);
                // π_k = −(P_{k+1} ξ_{k+1} + p_{k+1}) on the state rows.
                let e = &mut self.work2[..nn];
                e.copy_from_slice(&self.pv[next.xi_off..next.xi_off + nn]);
                gemv(mat(&self.pk[next.p_off..], nn, nn), xn, e, 1.0);
                for (p, &i) in s.dynamics.iter().enumerate() {
                    pi[i] = -e[p];
                }
                std::mem::swap(&mut self.xi, &mut self.xi_next);
            }
        }
    }
}
