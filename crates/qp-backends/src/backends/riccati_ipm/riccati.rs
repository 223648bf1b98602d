//! The Riccati factorization and solve of the stage-structured Newton
//! system (the math is in the [module docs](super)).
//!
//! * [`Riccati::factor`] runs the backward matrix recursion once per
//!   iteration: `M_k = H_k + T_kᵀ P_{k+1} T_k` (as `Y_kᵀ Y_k`,
//!   `Y_k = L_{k+1}ᵀ T_k`), then one Cholesky sweep of M_k: the factor
//!   `L_k L_kᵀ = M_vv`, the gain `K_k = L_k⁻¹ M_vξ` under it, and the
//!   factor of the cost-to-go `P_k = M_ξξ − K_kᵀ K_k` in the ξ block.
//! * [`Riccati::solve`] runs the backward vector recursion and the forward
//!   substitution for a right-hand side, as often as needed per factorization
//!   (predictor and corrector).
//!
//! Every buffer is sized at construction.

use crate::error::SolverError;

use super::kernels::{
    axpy, copy_short, dot, gemv_cols, has_avx2, product, stage_cholesky, trsv_lower,
    trsv_lower_transpose, zero_short, Init, LARGE,
};
use super::stage_data::{pad4, StageData};

/// Relative size of the diagonal shift added to a stage's input block when
/// its Cholesky factorization breaks down.
const BREAKDOWN_SHIFT: f64 = 1e-12;
/// A pivot of the cost-to-go's factorization at most this fraction of its
/// largest diagonal entry is zero (a state the cost-to-go does not weigh).
const ZERO_PIVOT: f64 = 1e-14;

/// `out = p + L (Lᵀ x)` over L's first `ncol` columns (the others
/// contributing nothing where the caller reads: x zero past them, or rows
/// above them): the cost-to-go `P = L Lᵀ` (`pn × pn`, leading dimension
/// pn) applied to x, plus p. `w` is scratch of at least `ncol`.
#[inline(always)]
fn cost_to_go_times(
    l: &[f64],
    pn: usize,
    ncol: usize,
    x: &[f64],
    p: &[f64],
    w: &mut [f64],
    out: &mut [f64],
) {
    let w = &mut w[..ncol];
    for j in 0..ncol {
        w[j] = dot(&l[j * pn..(j + 1) * pn], x);
    }
    gemv_cols(out, Init::From(p), l, 0, pn, 0..ncol, w);
}

/// The factorization and its workspace, on the padded stage coordinates
/// (see [`stage_data`](super::stage_data)).
pub(crate) struct Riccati {
    /// Scratch, `d̂ × d̂`: M_k of the stage being factored, then in place
    /// its factor: L_v (rows 0..n_v) over Kᵀ (rows p_v..) in the input
    /// columns, the cost-to-go factor in the ξ block.
    m: Vec<f64>,
    /// Per stage, `d̂ × n_v` at `lk_off[k]`: the input columns of the factor
    /// (L_k over K_kᵀ), all the solves read of M_k.
    lk: Vec<f64>,
    lk_off: Vec<usize>,
    /// Per stage, `p_ξ × p_ξ`: the factor L of the cost-to-go P_k = L Lᵀ
    /// (zero above the diagonal and in the padding).
    pk: Vec<f64>,
    /// Per stage: k̃_k (n_v) and p_k (p_ξ) of the last solve.
    kv: Vec<f64>,
    pv: Vec<f64>,
    /// Scratch: Y_kᵀ = T_kᵀ L_{k+1} (`d̂ × p_ξ(k+1)`).
    yt: Vec<f64>,
    /// Scratch vectors: a stage vector (d̂), the next stage's (p_ξ), ξ and ξ⁺.
    work: Vec<f64>,
    work2: Vec<f64>,
    work3: Vec<f64>,
    xi: Vec<f64>,
    xi_next: Vec<f64>,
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
            lk_len += s.nv * s.dp();
        }
        Self {
            m: vec![0.0; data.max_d * data.max_d],
            lk: vec![0.0; lk_len],
            lk_off,
            pk: vec![0.0; data.p_len],
            kv: vec![0.0; data.v_len],
            pv: vec![0.0; data.xi_len],
            yt: vec![0.0; data.max_d * data.max_nxi],
            work: vec![0.0; data.max_d],
            work2: vec![0.0; data.max_d],
            work3: vec![0.0; data.max_d],
            xi: vec![0.0; data.max_nxi],
            xi_next: vec![0.0; data.max_nxi],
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
            let (nv, pv, nxi, pxi, dp) = (s.nv, s.pv(), s.nxi(), s.pxi(), s.dp());
            let mut shift = 0.0;
            let zeros = loop {
                let scale = self.assemble(data, w, k, shift);
                let m = &mut self.m[..dp * dp];
                match stage_cholesky(m, &mut self.work2, dp, nv, pv, nxi, ZERO_PIVOT) {
                    Ok(zeros) => break zeros,
                    Err(_) if shift == 0.0 => {
                        // Refactor with the input block's diagonal shifted.
                        shift = BREAKDOWN_SHIFT * scale;
                        self.shifts += 1;
                    }
                    Err(_) => {
                        return Err(SolverError::Numerical(format!(
                            "stage {k}: the input block of the Riccati recursion is not positive definite"
                        )))
                    }
                }
            };
            if k == 0 && zeros > 0 {
                return Err(SolverError::Numerical(
                    "the cost-to-go of the first stage's state is singular: that state is not determined".into(),
                ));
            }
            // The input columns (L_k over K_kᵀ) for the solves and the
            // cost-to-go factor: their lower triangles only, the entries
            // above the diagonal and in the padding being zero from
            // construction on (nothing else writes them; the solves take
            // whole columns), column by column in short copies.
            let lko = self.lk_off[k];
            let lk = &mut self.lk[lko..lko + dp * nv];
            let m = &self.m[..dp * dp];
            for i in 0..nv {
                copy_short(
                    &mut lk[i * dp + i..(i + 1) * dp],
                    &m[i * dp + i..(i + 1) * dp],
                );
            }
            let pblock = &mut self.pk[s.p_off..s.p_off + pxi * pxi];
            for t in 0..nxi {
                let src = (pv + t) * dp + pv;
                copy_short(
                    &mut pblock[t * pxi + t..t * pxi + nxi],
                    &m[src + t..src + nxi],
                );
            }
            if let Some((h, c)) = rhs {
                self.backward_step(data, k, h, c);
            }
        }
        Ok(())
    }

    /// Forms M_k = H_k + T_kᵀ P_{k+1} T_k (+ the row terms W aᵢᵀaᵢ, + `shift`
    /// on the input block's diagonal) in the scratch `m`, its lower triangle
    /// from each column's 4-lane chunk down; returns the largest diagonal
    /// entry of the input block (before the shift).
    #[inline(always)]
    fn assemble(&mut self, data: &StageData, w: &[f64], k: usize, shift: f64) -> f64 {
        let kk = data.stages.len();
        let s = &data.stages[k];
        let (nv, pv, nx, dp) = (s.nv, s.pv(), s.nx, s.dp());
        let m = &mut self.m[..dp * dp];
        let h0 = &data.h0[s.h_read..s.h_read + dp * dp];
        // The real columns: inputs, then ξ = [x; c].
        let real = (0..nv).chain(pv..pv + s.nxi());
        if k + 1 < kk {
            let next = &data.stages[k + 1];
            let (nn, pn) = (next.nxi(), next.pxi());
            let l = &self.pk[next.p_off..next.p_off + pn * pn];
            let tt = &data.tt[s.t_read..s.t_read + dp * pn];
            let yt = &mut self.yt[..dp * pn];
            if dp * nn * nn > LARGE {
                // Y_kᵀ = T_kᵀ L and M = Y_kᵀ Y_k + H by faer's product (L's
                // zero upper triangle multiplied out), whole columns.
                product(
                    (&mut *yt, dp, dp, nn),
                    (tt, dp, dp, nn),
                    (l, pn, nn, nn),
                    false,
                );
                let yt = &*yt;
                product(
                    (&mut *m, dp, dp, dp),
                    (yt, dp, dp, nn),
                    (yt, dp, dp, nn),
                    true,
                );
                for j in real {
                    let r0 = j & !3;
                    let mc = &mut m[j * dp + r0..(j + 1) * dp];
                    for (a, b) in mc.iter_mut().zip(&h0[j * dp + r0..(j + 1) * dp]) {
                        *a += b;
                    }
                }
            } else {
                // Y_kᵀ column j: Σ_{p ≥ j} T_kᵀ[:, p] L[p, j].
                for j in 0..nn {
                    let col = &mut yt[j * dp..(j + 1) * dp];
                    gemv_cols(col, Init::Zero, tt, 0, dp, j..nn, &l[j * pn..(j + 1) * pn]);
                }
                let yt = &self.yt[..dp * pn];
                let row = &mut self.work2[..nn];
                for j in real {
                    let r0 = j & !3;
                    let mc = &mut m[j * dp + r0..(j + 1) * dp];
                    let hc = &h0[j * dp + r0..(j + 1) * dp];
                    if j < pv + nx {
                        // Y_kᵀ Y_k on the inputs and states (zero on the carried inputs).
                        for p in 0..nn {
                            row[p] = yt[p * dp + j];
                        }
                        gemv_cols(mc, Init::From(hc), yt, r0, dp, 0..nn, row);
                    } else {
                        copy_short(mc, hc);
                    }
                }
            }
        } else {
            for j in real {
                let r0 = j & !3;
                copy_short(
                    &mut m[j * dp + r0..(j + 1) * dp],
                    &h0[j * dp + r0..(j + 1) * dp],
                );
            }
        }
        // Bound rows: W aᵢᵀaᵢ (a diagonal entry for a single-entry row).
        for r in s.rows.clone() {
            let wi = w[data.rows[r]];
            let (e0, e1) = (data.entry_ptr[r], data.entry_ptr[r + 1]);
            for ea in e0..e1 {
                let (la, va) = (data.entry_local[ea], wi * data.entry_val[ea]);
                for eb in e0..e1 {
                    m[la * dp + data.entry_local[eb]] += va * data.entry_val[eb];
                }
            }
        }
        let mut scale = 1.0f64;
        for j in 0..nv {
            scale = scale.max(m[j * dp + j].abs());
            m[j * dp + j] += shift;
        }
        scale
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
        let (nv, pv, pxi, dp) = (s.nv, s.pv(), s.pxi(), s.dp());
        let mv = &mut self.work[..dp];
        if k + 1 < kk {
            let next = &data.stages[k + 1];
            let (nn, pn) = (next.nxi(), next.pxi());
            // e = P_{k+1} c̃ + p_{k+1} = L (Lᵀ c̃) + p_{k+1}; m += T_kᵀ e.
            let l = &self.pk[next.p_off..next.p_off + pn * pn];
            let cs = &mut self.xi_next[..pn];
            zero_short(cs);
            for (p, &i) in s.dynamics.iter().enumerate() {
                cs[p] = c[i];
            }
            // c̃ is zero past the states (rows 0..n_x(k+1)), and so is Lᵀc̃
            // past them (L is lower triangular).
            let e = &mut self.work2[..pn];
            let p_next = &self.pv[next.xi_off..next.xi_off + pn];
            cost_to_go_times(l, pn, next.nx.min(nn), cs, p_next, &mut self.work3, e);
            // m = [h_v; h_x; 0] + T_kᵀ e (T_kᵀ is zero on the carried inputs).
            let tt = &data.tt[s.t_read..s.t_read + dp * pn];
            gemv_cols(mv, Init::Zero, tt, 0, dp, 0..nn, e);
            s.gather_add(h, mv);
        } else {
            zero_short(mv);
            s.gather(h, mv);
        }
        let lko = self.lk_off[k];
        let lk = &self.lk[lko..lko + dp * nv];
        let kvec = &mut self.kv[s.v_off..s.v_off + nv];
        copy_short(kvec, &mv[..nv]);
        trsv_lower(lk, dp, nv, kvec);
        // p_k = m_ξ − K_kᵀ k̃_k, on whole columns (their input rows unused).
        for i in 0..nv {
            axpy(mv, &lk[i * dp..(i + 1) * dp], -kvec[i]);
        }
        let nxi = s.nxi();
        let pvec = &mut self.pv[s.xi_off..s.xi_off + pxi];
        copy_short(&mut pvec[..nxi], &mv[pv..pv + nxi]);
        zero_short(&mut pvec[nxi..]);
    }

    /// The forward substitution after the backward recursion: ξ_0, then
    /// v_k, ξ_{k+1}, π_k stage by stage.
    #[inline(always)]
    fn forward(&mut self, data: &StageData, c: &[f64], z: &mut [f64], pi: &mut [f64]) {
        let kk = data.stages.len();
        // ξ_0 = −P_0⁻¹ p_0 (a first stage with a state; P_0 = L_0 L_0ᵀ nonsingular).
        let first = &data.stages[0];
        let (n0, p0) = (first.nxi(), first.pxi());
        for r in 0..p0 {
            self.xi[r] = -self.pv[first.xi_off + r];
        }
        if n0 > 0 {
            let l0 = &self.pk[first.p_off..first.p_off + p0 * p0];
            trsv_lower(l0, p0, n0, &mut self.xi[..n0]);
            trsv_lower_transpose(l0, p0, n0, &mut self.xi[..n0]);
        }
        // Forward: v_k, ξ_{k+1}, π_k.
        for k in 0..kk {
            let s = &data.stages[k];
            let (nv, pv, dp) = (s.nv, s.pv(), s.dp());
            let lko = self.lk_off[k];
            let lk = &self.lk[lko..lko + dp * nv];
            // The padded stage vector [v; ξ]: first [0; ξ], then
            // v = −L⁻ᵀ(K ξ + k̃) with K ξ from whole columns.
            let nxi = s.nxi();
            let vx = &mut self.work[..dp];
            zero_short(vx);
            copy_short(&mut vx[pv..pv + nxi], &self.xi[..nxi]);
            let v = &mut self.work3[..nv];
            for i in 0..nv {
                v[i] = -(self.kv[s.v_off + i] + dot(&lk[i * dp..(i + 1) * dp], vx));
            }
            trsv_lower_transpose(lk, dp, nv, v);
            copy_short(&mut vx[..nv], v);
            s.scatter(vx, z);
            if k + 1 < kk {
                let next = &data.stages[k + 1];
                let (nn, pn, nx1) = (next.nxi(), next.pxi(), next.nx);
                let xn = &mut self.xi_next[..pn];
                data.t_times(s, pn, vx, xn);
                for (p, &i) in s.dynamics.iter().enumerate() {
                    xn[p] += c[i];
                }
                // π_k = −(P_{k+1} ξ_{k+1} + p_{k+1}) on the state rows,
                // P_{k+1} = L L ᵀ: q = L (Lᵀ ξ⁺) + p over the rows 0..n_x(k+1).
                let l = &self.pk[next.p_off..next.p_off + pn * pn];
                let rows = pad4(nx1);
                // Rows below n_x(k+1) only: the columns past it are zero there.
                let q = &mut self.work3[..rows];
                let p_next = &self.pv[next.xi_off..next.xi_off + rows];
                cost_to_go_times(l, pn, nx1.min(nn), xn, p_next, &mut self.work2, q);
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
