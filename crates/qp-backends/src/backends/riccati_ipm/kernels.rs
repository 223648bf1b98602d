//! The dense stage kernels, on faer: matrix product, Cholesky factorization
//! and triangular solve, on column-major blocks held in the backend's own
//! buffers. Nothing here allocates.
//!
//! faer's matrix product hands products with `m·n·k > 16³` to a packed
//! kernel that keeps its packing buffer in a thread-local allocated at the
//! first use on each thread; [`gemm`] therefore tiles larger products into
//! pieces within faer's small-product (nano-gemm) range, which works on the
//! operands in place. The Cholesky factorization runs faer's unblocked
//! kernel (recursion threshold raised past any stage size, so it never
//! calls the product), and [`trsm_lower`] solves in row blocks of four
//! (faer's register kernel) with [`gemm`] updates in between.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::{LltParams, LltRegularization};
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::{Accum, Auto, MatMut, MatRef, Par, Spec};

/// Largest `m·n·k` handed to faer's product in one call.
const NANO: usize = 16 * 16 * 16;

/// `dst ← beta·dst + alpha·lhs·rhs` (`beta` = replace or add), tiled so
/// that every faer call stays allocation-free.
pub(crate) fn gemm(
    mut dst: MatMut<'_, f64>,
    beta: Accum,
    lhs: MatRef<'_, f64>,
    rhs: MatRef<'_, f64>,
    alpha: f64,
) {
    let (m, n, k) = (dst.nrows(), dst.ncols(), lhs.ncols());
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if beta == Accum::Replace {
            dst.fill(0.0);
        }
        return;
    }
    if m * n * k <= NANO {
        matmul(dst, beta, lhs, rhs, alpha, Par::Seq);
        return;
    }
    let mt = m.min(16);
    let nt = n.min(16);
    let kt = (NANO / (mt * nt)).clamp(1, k);
    let mut j0 = 0;
    while j0 < n {
        let jb = nt.min(n - j0);
        let mut i0 = 0;
        while i0 < m {
            let ib = mt.min(m - i0);
            let mut p0 = 0;
            while p0 < k {
                let pb = kt.min(k - p0);
                let acc = if p0 == 0 { beta } else { Accum::Add };
                matmul(
                    dst.rb_mut().submatrix_mut(i0, j0, ib, jb),
                    acc,
                    lhs.submatrix(i0, p0, ib, pb),
                    rhs.submatrix(p0, j0, pb, jb),
                    alpha,
                    Par::Seq,
                );
                p0 += pb;
            }
            i0 += ib;
        }
        j0 += jb;
    }
}

/// Scratch and parameters of the in-place Cholesky factorizations.
pub(crate) struct Cholesky {
    mem: MemBuffer,
    params: Spec<LltParams, f64>,
}

/// A Cholesky factorization met a pivot that is not positive.
#[derive(Debug, Clone, Copy)]
pub(crate) struct NotPositiveDefinite;

impl Cholesky {
    /// Scratch for matrices up to `max_dim`.
    pub fn new(max_dim: usize) -> Self {
        let mut params: LltParams = Auto::<f64>::auto();
        // The unblocked kernel at every size: no call into the product.
        params.recursion_threshold = usize::MAX;
        let req = faer::linalg::cholesky::llt::factor::cholesky_in_place_scratch::<f64>(
            max_dim,
            Par::Seq,
            Spec::new(params),
        )
        .or(StackReq::empty());
        Self {
            mem: MemBuffer::new(req),
            params: Spec::new(params),
        }
    }

    /// Factors the symmetric positive definite `a` (lower triangle read)
    /// in place into its lower Cholesky factor L (`a = LLᵀ`).
    pub fn factor(&mut self, a: MatMut<'_, f64>) -> Result<(), NotPositiveDefinite> {
        if a.nrows() == 0 {
            return Ok(());
        }
        let stack = MemStack::new(&mut self.mem);
        faer::linalg::cholesky::llt::factor::cholesky_in_place(
            a,
            LltRegularization::default(),
            Par::Seq,
            stack,
            self.params,
        )
        .map(|_| ())
        .map_err(|_| NotPositiveDefinite)
    }
}

/// `b ← L⁻¹ b` for the lower triangle L of `l` (rows in blocks of four:
/// faer's register kernel on the diagonal blocks, [`gemm`] below them).
pub(crate) fn trsm_lower(l: MatRef<'_, f64>, mut b: MatMut<'_, f64>) {
    let n = l.nrows();
    let k = b.ncols();
    if n == 0 || k == 0 {
        return;
    }
    let mut i0 = 0;
    while i0 < n {
        let ib = 4.min(n - i0);
        solve_lower_triangular_in_place(
            l.submatrix(i0, i0, ib, ib),
            b.rb_mut().subrows_mut(i0, ib),
            Par::Seq,
        );
        let rest = n - i0 - ib;
        if rest > 0 {
            let (top, bottom) = b.rb_mut().split_at_row_mut(i0 + ib);
            gemm(
                bottom,
                Accum::Add,
                l.submatrix(i0 + ib, i0, rest, ib),
                top.rb().subrows(i0, ib),
                -1.0,
            );
        }
        i0 += ib;
    }
}

/// `x ← L⁻¹ x` for a vector, L the lower triangle of `l`.
pub(crate) fn trsv_lower(l: MatRef<'_, f64>, x: &mut [f64]) {
    let n = l.nrows();
    for j in 0..n {
        let xj = x[j] / l[(j, j)];
        x[j] = xj;
        let col = l.col(j);
        for i in j + 1..n {
            x[i] -= col[i] * xj;
        }
    }
}

/// `x ← L⁻ᵀ x` for a vector, L the lower triangle of `l`.
pub(crate) fn trsv_lower_transpose(l: MatRef<'_, f64>, x: &mut [f64]) {
    let n = l.nrows();
    for j in (0..n).rev() {
        let col = l.col(j);
        let mut acc = x[j];
        for i in j + 1..n {
            acc -= col[i] * x[i];
        }
        x[j] = acc / l[(j, j)];
    }
}

/// `y ← y + alpha·A x` for a column-major `a`.
pub(crate) fn gemv(a: MatRef<'_, f64>, x: &[f64], y: &mut [f64], alpha: f64) {
    for j in 0..a.ncols() {
        let s = alpha * x[j];
        if s != 0.0 {
            let col = a.col(j);
            for i in 0..a.nrows() {
                y[i] += col[i] * s;
            }
        }
    }
}

/// `y ← y + alpha·Aᵀ x` for a column-major `a`.
pub(crate) fn gemv_transpose(a: MatRef<'_, f64>, x: &[f64], y: &mut [f64], alpha: f64) {
    for j in 0..a.ncols() {
        let col = a.col(j);
        let mut acc = 0.0;
        for i in 0..a.nrows() {
            acc += col[i] * x[i];
        }
        y[j] += alpha * acc;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;

    fn rand_mat(r: usize, c: usize, seed: u64) -> Mat<f64> {
        let mut s = seed;
        Mat::from_fn(r, c, |_, _| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        })
    }

    #[test]
    fn tiled_product_matches_the_plain_one() {
        for (m, n, k) in [(3, 4, 5), (17, 33, 20), (40, 7, 64), (1, 50, 50)] {
            let a = rand_mat(m, k, 1);
            let b = rand_mat(k, n, 2);
            let mut c = rand_mat(m, n, 3);
            let mut want = c.clone();
            matmul(
                want.as_mut(),
                Accum::Add,
                a.as_ref(),
                b.as_ref(),
                -0.5,
                Par::Seq,
            );
            gemm(c.as_mut(), Accum::Add, a.as_ref(), b.as_ref(), -0.5);
            assert!((&c - &want).norm_max() < 1e-12, "{m}×{n}×{k}");
            gemm(c.as_mut(), Accum::Replace, a.as_ref(), b.as_ref(), 1.0);
            let want = &a * &b;
            assert!((&c - &want).norm_max() < 1e-12, "{m}×{n}×{k}");
        }
    }

    #[test]
    fn cholesky_and_triangular_solves_invert_a_spd_matrix() {
        for n in [1, 3, 6, 13] {
            let g = rand_mat(n, n, 7);
            let mut a = &g * g.transpose();
            for i in 0..n {
                a[(i, i)] += 1.0;
            }
            let a0 = a.clone();
            let mut ch = Cholesky::new(n);
            ch.factor(a.as_mut()).unwrap();
            let l = Mat::from_fn(n, n, |i, j| if i >= j { a[(i, j)] } else { 0.0 });
            assert!((&l * l.transpose() - &a0).norm_max() < 1e-12);
            let rhs = rand_mat(n, 5, 9);
            let mut x = rhs.clone();
            trsm_lower(a.as_ref(), x.as_mut());
            assert!((&l * &x - &rhs).norm_max() < 1e-12);
            let mut v: Vec<f64> = (0..n).map(|i| i as f64 - 1.0).collect();
            let v0 = v.clone();
            trsv_lower(a.as_ref(), &mut v);
            trsv_lower_transpose(a.as_ref(), &mut v);
            // v = (LLᵀ)⁻¹ v0
            let mut back = vec![0.0; n];
            gemv(a0.as_ref(), &v, &mut back, 1.0);
            for i in 0..n {
                assert!((back[i] - v0[i]).abs() < 1e-10);
            }
        }
        let mut ch = Cholesky::new(2);
        let mut bad = Mat::from_fn(2, 2, |i, j| if i == j { -1.0 } else { 0.0 });
        assert!(ch.factor(bad.as_mut()).is_err());
    }
}
