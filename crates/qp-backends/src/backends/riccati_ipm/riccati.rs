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

use crate::error::SolverError;

use super::kernels::{
    gemm_nn, gemm_tn, gemv, gemv_transpose, has_avx2, psd_cholesky, trmv_lower,
    trmv_lower_transpose, trsm_lower, trsv_lower, trsv_lower_transpose, Block, BlockMut, Cholesky,
    Shape,
};
use super::stage_data::StageData;

/// Relative size of the diagonal shift added to a stage's input block when
/// its Cholesky factorization breaks down.
const BREAKDOWN_SHIFT: f64 = 1e-12;
/// A pivot of the cost-to-go's factorization at most this fraction of its
/// largest diagonal entry is zero (a state the cost-to-go does not weigh).
const ZERO_PIVOT: f64 = 1e-14;

fn block(data: &[f64], off: usize, ld: usize, rows: usize, cols: usize) -> Block<'_> {
    Block::new(data, off, ld, rows, cols)
}

/// The factorization and its workspace.
pub(crate) struct Riccati {
    /// Scratch, `d × d`: M_k of the stage being factored, then in place
    /// L_k (lower `n_v × n_v`) and K_k (rows 0..n_v, columns n_v..d).
    m: Vec<f64>,
    /// Per stage, `n_v × d` (leading dimension n_v) at `lk_off[k]`: L_k in
    /// the first n_v columns (lower triangle), K_k in the others: all the
    /// solves read of M_k, stored compactly so that they stream little.
    lk: Vec<f64>,
    lk_off: Vec<usize>,
    /// Per stage, `n_ξ × n_ξ`: the factor L_k of the cost-to-go P_k = L_k L_kᵀ.
    pk: Vec<f64>,
    /// Per stage: k̃_k (n_v) and p_k (n_ξ) of the last solve.
    kv: Vec<f64>,
    pv: Vec<f64>,
    /// Scratch: Y_k = L_{k+1}ᵀ T_k of the stage being factored.
    y: Vec<f64>,
    /// Scratch: Y_kᵀ.
    yt: Vec<f64>,
    /// Scratch: w_k = L_{k+1}ᵀ c̃_k.
    e: Vec<f64>,
    work3: Vec<f64>,
    /// Scratch: a stage vector, the next-stage vector, ξ and ξ⁺.
    work: Vec<f64>,
    work2: Vec<f64>,
    xi: Vec<f64>,
    xi_next: Vec<f64>,
    diag: Vec<f64>,
    chol: Cholesky,
    /// Diagonal shifts the last factorization needed (breakdowns).
    pub shifts: usize,
}

impl Riccati {
    /// The workspace for `data`.
    pub fn new(data: &StageData) -> Self {
        let mut lk_off = Vec::with_capacity(data.stages.len());
        let mut lk_len = 0;
        for s in &data.stages {
            lk_off.push(lk_len);
            lk_len += s.nv * s.d();
        }
        Self {
            m: vec![0.0; data.max_d * data.max_d],
            lk: vec![0.0; lk_len],
            lk_off,
            pk: vec![0.0; data.p_len],
            kv: vec![0.0; data.v_len],
            pv: vec![0.0; data.xi_len],
            y: vec![0.0; data.max_d * data.max_nxi],
            yt: vec![0.0; data.max_d * data.max_nxi],
            e: vec![0.0; data.max_nxi],
            work3: vec![0.0; data.max_nxi],
            work: vec![0.0; data.max_d],
            work2: vec![0.0; data.max_d.max(data.max_nxi)],
            xi: vec![0.0; data.max_nxi],
            xi_next: vec![0.0; data.max_nxi],
            diag: vec![0.0; data.max_d],
            chol: Cholesky::new(data.max_d),
            shifts: 0,
        }
    }

    /// The backward matrix recursion with the row weights `w` (one per row
    /// of A; only bound rows are read).
    pub fn factor(&mut self, data: &StageData, w: &[f64]) -> Result<(), SolverError> {
        self.factor_head(data, w, data.stages.len())
    }

    /// The backward matrix recursion over the stages `0..top` only, the
    /// factors of the stages from `top` on being already in place (from an
    /// earlier factorization with the same weights there, or copied by
    /// [`Riccati::copy_stages`]).
    pub fn factor_head(
        &mut self,
        data: &StageData,
        w: &[f64],
        top: usize,
    ) -> Result<(), SolverError> {
        #[cfg(target_arch = "x86_64")]
        if has_avx2() {
            // SAFETY: the CPU supports AVX2 (checked just above).
            return unsafe { self.factor_avx2(data, w, top, None) };
        }
        self.factor_impl(data, w, top, None)
    }

    /// [`Riccati::factor`] and [`Riccati::solve`] in one backward sweep:
    /// each stage's vector recursion runs right after its factorization,
    /// while its factors are in cache, then the forward substitution.
    pub fn factor_solve(
        &mut self,
        data: &StageData,
        w: &[f64],
        rhs: (&[f64], &[f64]),
        z: &mut [f64],
        pi: &mut [f64],
    ) -> Result<(), SolverError> {
        #[cfg(target_arch = "x86_64")]
        if has_avx2() {
            // SAFETY: the CPU supports AVX2 (checked just above).
            return unsafe { self.factor_solve_avx2(data, w, rhs, z, pi) };
        }
        self.factor_solve_impl(data, w, rhs, z, pi)
    }

    /// [`Riccati::factor_solve`] compiled with AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn factor_solve_avx2(
        &mut self,
        data: &StageData,
        w: &[f64],
        rhs: (&[f64], &[f64]),
        z: &mut [f64],
        pi: &mut [f64],
    ) -> Result<(), SolverError> {
        self.factor_solve_impl(data, w, rhs, z, pi)
    }

    #[inline(always)]
    fn factor_solve_impl(
        &mut self,
        data: &StageData,
        w: &[f64],
        rhs: (&[f64], &[f64]),
        z: &mut [f64],
        pi: &mut [f64],
    ) -> Result<(), SolverError> {
        self.factor_impl(data, w, data.stages.len(), Some(rhs))?;
        self.forward(data, rhs.1, z, pi);
        Ok(())
    }

    /// Copies the factors of the stages `from..to` from `other`, a
    /// factorization of the same stage data.
    pub fn copy_stages(&mut self, other: &Riccati, data: &StageData, from: usize, to: usize) {
        if from >= to {
            return;
        }
        let kk = data.stages.len();
        let p_at = |k: usize| {
            if k < kk {
                data.stages[k].p_off
            } else {
                data.p_len
            }
        };
        let l_at = |k: usize| {
            if k < kk {
                self.lk_off[k]
            } else {
                self.lk.len()
            }
        };
        let (p0, p1) = (p_at(from), p_at(to));
        let (l0, l1) = (l_at(from), l_at(to));
        self.pk[p0..p1].copy_from_slice(&other.pk[p0..p1]);
        self.lk[l0..l1].copy_from_slice(&other.lk[l0..l1]);
    }

    /// [`Riccati::factor_head`] compiled with AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn factor_avx2(
        &mut self,
        data: &StageData,
        w: &[f64],
        top: usize,
        rhs: Option<(&[f64], &[f64])>,
    ) -> Result<(), SolverError> {
        self.factor_impl(data, w, top, rhs)
    }

    /// The backward matrix recursion over the stages `0..top`; with `rhs =
    /// Some((h, c))` each stage's backward vector step of a solve follows
    /// its factorization.
    #[inline(always)]
    fn factor_impl(
        &mut self,
        data: &StageData,
        w: &[f64],
        top: usize,
        rhs: Option<(&[f64], &[f64])>,
    ) -> Result<(), SolverError> {
        self.shifts = 0;
        let kk = data.stages.len();
        for k in (0..top.min(kk)).rev() {
            let s = &data.stages[k];
            let (d, nv, nvx, nxi) = (s.d(), s.nv, s.nvx(), s.nxi());
            let (head, tail) = self.pk.split_at_mut(s.p_off + nxi * nxi);
            let mblock = &mut self.m[..d * d];
            let h0 = &data.h0[s.h_read..s.h_read + d * d];
            if k + 1 < kk {
                // With Y_k = L_{k+1}ᵀ T_k: M = Y_kᵀ Y_k on the [v; x] block,
                // zero elsewhere, + H0. Formed as Y_kᵀ = T_kᵀ L_{k+1} (T_kᵀ is
                // stored), then Y_k by transposition, so that both products
                // take their operands as stored.
                let next = &data.stages[k + 1];
                let nn = next.nxi();
                let ln = Block::new(tail, 0, nn, nn, nn);
                let yt = &mut self.yt[..nvx * nn];
                gemm_nn(
                    BlockMut::new(yt, 0, nvx, nvx, nn),
                    false,
                    Block::new(&data.tt, s.t_read, nvx, nvx, nn),
                    ln,
                    1.0,
                    Shape::LowerRhs,
                );
                let yk = &mut self.y[..nn * nvx];
                for j in 0..nvx {
                    for i in 0..nn {
                        yk[j * nn + i] = yt[i * nvx + j];
                    }
                }
                gemm_nn(
                    BlockMut::new(mblock, 0, d, nvx, nvx),
                    false,
                    Block::new(yt, 0, nvx, nvx, nn),
                    Block::new(&self.y, 0, nn, nn, nvx),
                    1.0,
                    Shape::Symmetric,
                );
                for j in 0..d {
                    let from = if j < nvx { nvx } else { 0 };
                    for v in &mut mblock[j * d + from..(j + 1) * d] {
                        *v = 0.0;
                    }
                }
                for (a, b) in mblock.iter_mut().zip(h0) {
                    *a += b;
                }
            } else {
                mblock.copy_from_slice(h0);
            }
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
            // L_k, K_k.
            if nv > 0 {
                for i in 0..nv {
                    self.diag[i] = mblock[i * d + i];
                }
                if self
                    .chol
                    .factor(BlockMut::new(mblock, 0, d, nv, nv))
                    .is_err()
                {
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
                        .factor(BlockMut::new(mblock, 0, d, nv, nv))
                        .is_err()
                    {
                        return Err(SolverError::Numerical(format!(
                            "stage {k}: the input block of the Riccati recursion is not positive definite"
                        )));
                    }
                }
                let (lu, kblk) = mblock.split_at_mut(nv * d);
                trsm_lower(
                    Block::new(lu, 0, d, nv, nv),
                    BlockMut::new(kblk, 0, d, nv, nxi),
                );
            }
            // L_k and K_k, compactly, for the solves.
            let lk = &mut self.lk[self.lk_off[k]..self.lk_off[k] + nv * d];
            for j in 0..d {
                lk[j * nv..(j + 1) * nv].copy_from_slice(&mblock[j * d..j * d + nv]);
            }
            // P_k = M_ξξ − KᵀK, kept as its factor L_k (L_k L_kᵀ = P_k).
            if nxi > 0 && nv <= 4 {
                // Small input block: one pass, K's columns read in place.
                let pblock = &mut head[s.p_off..s.p_off + nxi * nxi];
                for j in 0..nxi {
                    let kj = &mblock[(nv + j) * d..(nv + j) * d + nv];
                    for i in j..nxi {
                        let ki = &mblock[(nv + i) * d..(nv + i) * d + nv];
                        let mut acc = mblock[(nv + j) * d + nv + i];
                        for p in 0..nv {
                            acc -= ki[p] * kj[p];
                        }
                        pblock[j * nxi + i] = acc;
                    }
                }
            } else if nxi > 0 {
                let pblock = &mut head[s.p_off..];
                for j in 0..nxi {
                    let src = (nv + j) * d + nv;
                    pblock[j * nxi..(j + 1) * nxi].copy_from_slice(&mblock[src..src + nxi]);
                }
                let kmat = Block::new(mblock, nv * d, d, nv, nxi);
                gemm_tn(
                    BlockMut::new(pblock, 0, nxi, nxi, nxi),
                    true,
                    kmat,
                    kmat,
                    -1.0,
                    Shape::Symmetric,
                );
            }
            if nxi > 0 {
                let zeros = psd_cholesky(
                    BlockMut::new(&mut head[s.p_off..], 0, nxi, nxi, nxi),
                    ZERO_PIVOT,
                );
                if k == 0 && zeros > 0 {
                    return Err(SolverError::Numerical(
                        "the cost-to-go of the first stage's state is singular: that state is not determined".into(),
                    ));
                }
            }
            if let Some((h, c)) = rhs {
                self.backward_step(data, k, h, c);
            }
        }
        Ok(())
    }

    /// Solves the stage LQ problem `min ½ zᵀHz + hᵀz` subject to the
    /// dynamics `x_{k+1} = T_k [v_k; x_k] + c` (`c[i]` for dynamics row i),
    /// with the last factorization: the minimizer into `z`, the multipliers
    /// of the dynamics rows into `pi` (other entries untouched).
    pub fn solve(&mut self, data: &StageData, h: &[f64], c: &[f64], z: &mut [f64], pi: &mut [f64]) {
        #[cfg(target_arch = "x86_64")]
        if has_avx2() {
            // SAFETY: the CPU supports AVX2 (checked just above).
            unsafe { self.solve_avx2(data, h, c, z, pi) };
            return;
        }
        self.solve_impl(data, h, c, z, pi)
    }

    /// [`Riccati::solve`] compiled with AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn solve_avx2(
        &mut self,
        data: &StageData,
        h: &[f64],
        c: &[f64],
        z: &mut [f64],
        pi: &mut [f64],
    ) {
        self.solve_impl(data, h, c, z, pi)
    }

    #[inline(always)]
    fn solve_impl(
        &mut self,
        data: &StageData,
        h: &[f64],
        c: &[f64],
        z: &mut [f64],
        pi: &mut [f64],
    ) {
        for k in (0..data.stages.len()).rev() {
            self.backward_step(data, k, h, c);
        }
        self.forward(data, c, z, pi);
    }

    /// The backward vector recursion at stage k (the stages after it done):
    /// k̃_k and p_k.
    #[inline(always)]
    fn backward_step(&mut self, data: &StageData, k: usize, h: &[f64], c: &[f64]) {
        let kk = data.stages.len();
        let s = &data.stages[k];
        let (d, nv, nvx, nxi) = (s.d(), s.nv, s.nvx(), s.nxi());
        let mv = &mut self.work[..d];
        s.gather(h, mv);
        mv[nvx..].iter_mut().for_each(|v| *v = 0.0);
        if k + 1 < kk {
            let next = &data.stages[k + 1];
            let nn = next.nxi();
            // w_k = L_{k+1}ᵀ c̃ (kept for the forward pass), e = L_{k+1} w_k + p_{k+1}.
            let ln = block(&self.pk, next.p_off, nn, nn, nn);
            let wk = &mut self.e[..nn];
            wk.iter_mut().for_each(|v| *v = 0.0);
            let cs = &mut self.xi_next[..nn];
            cs.iter_mut().for_each(|v| *v = 0.0);
            for (p, &i) in s.dynamics.iter().enumerate() {
                cs[p] = c[i];
            }
            trmv_lower_transpose(ln, cs, wk, 1.0);
            let e = &mut self.work2[..nn];
            e.copy_from_slice(&self.pv[next.xi_off..next.xi_off + nn]);
            trmv_lower(ln, wk, e, 1.0);
            gemv(
                block(&data.tt, s.t_read, nvx, nvx, nn),
                e,
                &mut mv[..nvx],
                1.0,
            );
        }
        let kvec = &mut self.kv[s.v_off..s.v_off + nv];
        kvec.copy_from_slice(&mv[..nv]);
        let lko = self.lk_off[k];
        trsv_lower(block(&self.lk, lko, nv, nv, nv), kvec);
        let pvec = &mut self.pv[s.xi_off..s.xi_off + nxi];
        pvec.copy_from_slice(&mv[nv..d]);
        gemv_transpose(
            block(&self.lk, lko + nv * nv, nv, nv, nxi),
            kvec,
            pvec,
            -1.0,
        );
    }

    /// The forward substitution after the backward recursion: ξ_0, then
    /// v_k, ξ_{k+1}, π_k stage by stage.
    #[inline(always)]
    fn forward(&mut self, data: &StageData, c: &[f64], z: &mut [f64], pi: &mut [f64]) {
        let kk = data.stages.len();
        // ξ_0 = −P_0⁻¹ p_0 (a first stage with a state; P_0 = L_0 L_0ᵀ nonsingular).
        let first = &data.stages[0];
        let n0 = first.nxi();
        for r in 0..n0 {
            self.xi[r] = -self.pv[first.xi_off + r];
        }
        if n0 > 0 {
            let l0 = block(&self.pk, first.p_off, n0, n0, n0);
            trsv_lower(l0, &mut self.xi[..n0]);
            trsv_lower_transpose(l0, &mut self.xi[..n0]);
        }
        // Forward: v_k, ξ_{k+1}, π_k.
        for k in 0..kk {
            let s = &data.stages[k];
            let (nv, nvx, nxi) = (s.nv, s.nvx(), s.nxi());
            let v = &mut self.work[..nvx];
            v[..nv].copy_from_slice(&self.kv[s.v_off..s.v_off + nv]);
            let lko = self.lk_off[k];
            gemv(
                block(&self.lk, lko + nv * nv, nv, nv, nxi),
                &self.xi[..nxi],
                &mut v[..nv],
                1.0,
            );
            v[..nv].iter_mut().for_each(|x| *x = -*x);
            trsv_lower_transpose(block(&self.lk, lko, nv, nv, nv), &mut v[..nv]);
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
                let nx1 = next.nx;
                let xn = &mut self.xi_next[..nn];
                xn.iter_mut().for_each(|x| *x = 0.0);
                for (p, &i) in s.dynamics.iter().enumerate() {
                    xn[p] = c[i];
                }
                gemv(block(&data.t, s.t_read, nn, nn, nvx), v, xn, 1.0);
                // π_k = −(P_{k+1} ξ_{k+1} + p_{k+1}) on the state rows,
                // P_{k+1} = L_{k+1} L_{k+1}ᵀ.
                let g = &mut self.work2[..nn];
                g.iter_mut().for_each(|x| *x = 0.0);
                let ln = block(&self.pk, next.p_off, nn, nn, nn);
                trmv_lower_transpose(ln, xn, g, 1.0);
                let q = &mut self.work3[..nx1];
                q.copy_from_slice(&self.pv[next.xi_off..next.xi_off + nx1]);
                trmv_lower(block(&self.pk, next.p_off, nn, nx1, nx1), g, q, 1.0);
                for (p, &i) in s.dynamics.iter().enumerate() {
                    pi[i] = -q[p];
                }
                std::mem::swap(&mut self.xi, &mut self.xi_next);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backends::riccati_ipm::stage_data::tests::staged_qp;

    /// The factors and the solution of one right-hand side.
    fn factors_and_solution(ric: &mut Riccati, data: &StageData) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let n = data.stages.iter().map(|s| s.nvx()).sum::<usize>();
        let m = data.role.len();
        let h: Vec<f64> = (0..n).map(|j| 0.4 * j as f64 - 1.0).collect();
        let c: Vec<f64> = (0..m).map(|i| 0.1 * i as f64 - 0.3).collect();
        let (mut z, mut pi) = (vec![0.0; n], vec![0.0; m]);
        ric.solve(data, &h, &c, &mut z, &mut pi);
        (ric.pk.clone(), ric.lk.clone(), z)
    }

    #[test]
    fn a_head_factorization_on_copied_zero_weight_stages_equals_a_full_one() {
        let qp = staged_qp();
        let data = StageData::new(&qp, qp.stages().unwrap()).unwrap();
        let m = qp.m();
        let mut free = Riccati::new(&data);
        free.factor(&data, &vec![0.0; m]).unwrap();
        // Weights on the rows of stages 0 and 1 (rows 4 and 5..=8), none on stage 2's.
        let mut w = vec![0.0; m];
        w[4] = 3.0;
        w[6] = 0.5;
        let mut full = Riccati::new(&data);
        full.factor(&data, &w).unwrap();
        let want = factors_and_solution(&mut full, &data);

        let mut head = Riccati::new(&data);
        head.copy_stages(&free, &data, 2, 3);
        head.factor_head(&data, &w, 2).unwrap();
        assert_eq!(factors_and_solution(&mut head, &data), want);

        // Held factors of other weights below the copied stages: only the
        // stages from the new top on are copied, the others refactored.
        let mut again = Riccati::new(&data);
        again.copy_stages(&free, &data, 1, 3);
        let mut w0 = vec![0.0; m];
        w0[4] = 3.0;
        again.factor_head(&data, &w0, 1).unwrap();
        again.factor_head(&data, &w, 2).unwrap();
        assert_eq!(factors_and_solution(&mut again, &data), want);
    }
}
