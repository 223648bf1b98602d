//! The dense stage kernels: matrix product, Cholesky factorization,
//! triangular solves and matrix–vector products on column-major blocks of
//! the backend's own buffers. Nothing here allocates.
//!
//! The products and Cholesky factorizations are faer's. Two adjustments:
//!
//! * **Tiny blocks** (a product with `m·n·k ≤ 512`, a Cholesky
//!   factorization of order ≤ 4) run a direct loop instead: faer's
//!   per-call cost (dispatch and planning, ~50–100 ns) exceeds their
//!   arithmetic, and the quadrotor's and aircraft's stages are that small.
//! * **No thread-local allocation**: faer hands products with
//!   `m·n·k > 16³` to a packed kernel that keeps its packing buffer in a
//!   thread-local allocated at the first use on each thread; [`gemm`]
//!   therefore tiles larger products into pieces within faer's
//!   small-product (nano-gemm) range, which works on the operands in place.
//!   The Cholesky factorization runs faer's unblocked kernel (recursion
//!   threshold raised past any stage size, so it never calls the product).
//!
//! The triangular solves (with the input block's factor, of order n_v, and
//! a few right-hand sides) and the matrix–vector products are direct loops.
//! The direct loops are inlined into the recursion, which is compiled twice:
//! for the baseline target and with AVX2 enabled, chosen at run time
//! ([`has_avx2`]), so that they run four lanes wide where the CPU allows.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::{LltParams, LltRegularization};
use faer::linalg::matmul::matmul;
use faer::reborrow::ReborrowMut;
use faer::{Accum, Auto, MatMut, MatRef, Par, Spec};

/// Largest `m·n·k` handed to faer's product in one call.
const NANO: usize = 16 * 16 * 16;
/// Products up to this `m·n·k` run the direct loop.
const SMALL_PRODUCT: usize = 128;
/// Cholesky factorizations up to this order run the direct loop.
const SMALL_ORDER: usize = 4;

/// A column-major block in a slice: entry (i, j) at `off + j·ld + i`.
#[derive(Clone, Copy)]
pub(crate) struct Block<'a> {
    pub data: &'a [f64],
    pub off: usize,
    pub ld: usize,
    pub rows: usize,
    pub cols: usize,
}

/// A mutable column-major block in a slice.
pub(crate) struct BlockMut<'a> {
    pub data: &'a mut [f64],
    pub off: usize,
    pub ld: usize,
    pub rows: usize,
    pub cols: usize,
}

impl<'a> Block<'a> {
    /// The `rows × cols` block at `off` of a buffer with leading dimension `ld`.
    pub fn new(data: &'a [f64], off: usize, ld: usize, rows: usize, cols: usize) -> Self {
        Self {
            data,
            off,
            ld,
            rows,
            cols,
        }
    }

    #[inline]
    fn col(&self, j: usize) -> &'a [f64] {
        let start = self.off + j * self.ld;
        &self.data[start..start + self.rows]
    }

    fn faer(&self) -> MatRef<'a, f64> {
        let len = if self.cols == 0 {
            0
        } else {
            (self.cols - 1) * self.ld + self.rows
        };
        MatRef::from_column_major_slice_with_stride(
            &self.data[self.off..self.off + len],
            self.rows,
            self.cols,
            self.ld,
        )
    }
}

impl<'a> BlockMut<'a> {
    /// The `rows × cols` block at `off` of a buffer with leading dimension `ld`.
    pub fn new(data: &'a mut [f64], off: usize, ld: usize, rows: usize, cols: usize) -> Self {
        Self {
            data,
            off,
            ld,
            rows,
            cols,
        }
    }

    #[inline]
    fn col_mut(&mut self, j: usize) -> &mut [f64] {
        let start = self.off + j * self.ld;
        &mut self.data[start..start + self.rows]
    }

    #[inline]
    fn at(&self, i: usize, j: usize) -> f64 {
        self.data[self.off + j * self.ld + i]
    }

    #[inline]
    fn set(&mut self, i: usize, j: usize, v: f64) {
        self.data[self.off + j * self.ld + i] = v;
    }

    fn faer(&mut self) -> MatMut<'_, f64> {
        let len = if self.cols == 0 {
            0
        } else {
            (self.cols - 1) * self.ld + self.rows
        };
        MatMut::from_column_major_slice_with_stride_mut(
            &mut self.data[self.off..self.off + len],
            self.rows,
            self.cols,
            self.ld,
        )
    }
}

/// What [`gemm_tn`] may assume about its operands (used by the direct loop).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Shape {
    /// No structure.
    General,
    /// `rhs` is lower triangular: `Tᵀ L` in [`gemm_nn`].
    LowerRhs,
    /// The result is symmetric (`Yᵀ Y`): the lower triangle is formed and mirrored.
    Symmetric,
}

/// `dst ← [dst +] alpha·lhsᵀ·rhs` (`add`: accumulate, otherwise replace):
/// the product of the recursion (`Lᵀ T`, `Yᵀ Y`, `Kᵀ K`).
#[inline(always)]
pub(crate) fn gemm_tn(
    mut dst: BlockMut<'_>,
    add: bool,
    lhs: Block<'_>,
    rhs: Block<'_>,
    alpha: f64,
    shape: Shape,
) {
    let (m, n) = (dst.rows, dst.cols);
    let k = rhs.rows;
    if m == 0 || n == 0 {
        return;
    }
    if m * n * k <= SMALL_PRODUCT {
        for j in 0..n {
            let b = rhs.col(j);
            let d = dst.col_mut(j);
            let first = if shape == Shape::Symmetric { j } else { 0 };
            for (i, di) in d.iter_mut().enumerate().skip(first) {
                let v = alpha * dot(lhs.col(i), b);
                *di = if add { *di + v } else { v };
            }
        }
        if shape == Shape::Symmetric {
            for j in 0..n {
                for i in 0..j {
                    let v = dst.at(j, i);
                    dst.set(i, j, v);
                }
            }
        }
        return;
    }
    tiled(
        dst.faer(),
        if add { Accum::Add } else { Accum::Replace },
        lhs.faer().transpose(),
        rhs.faer(),
        alpha,
    );
}

/// `dst ← [dst +] alpha·lhs·rhs` (`add`: accumulate, otherwise replace),
/// both operands as stored: the products `Tᵀ L`, `Yᵀ Y` of the recursion.
#[inline(always)]
pub(crate) fn gemm_nn(
    mut dst: BlockMut<'_>,
    add: bool,
    lhs: Block<'_>,
    rhs: Block<'_>,
    alpha: f64,
    shape: Shape,
) {
    let (m, n) = (dst.rows, dst.cols);
    let k = rhs.rows;
    if m == 0 || n == 0 {
        return;
    }
    if m * n * k <= SMALL_PRODUCT {
        small_product(&mut dst, add, lhs, rhs, alpha, shape);
        return;
    }
    tiled(
        dst.faer(),
        if add { Accum::Add } else { Accum::Replace },
        lhs.faer(),
        rhs.faer(),
        alpha,
    );
}

/// `dst ← [dst +] alpha·lhs·rhs` by columns of dst, in row blocks of
/// 8, 4, 2, 1 held in registers. With [`Shape::LowerRhs`] column j of rhs
/// starts at row j; with [`Shape::Symmetric`] only the lower triangle of
/// dst is formed and then mirrored.
#[inline(always)]
fn small_product(
    dst: &mut BlockMut<'_>,
    add: bool,
    lhs: Block<'_>,
    rhs: Block<'_>,
    alpha: f64,
    shape: Shape,
) {
    let (m, n) = (dst.rows, dst.cols);
    for j in 0..n {
        let p0 = if shape == Shape::LowerRhs {
            j.min(rhs.rows)
        } else {
            0
        };
        let b = &rhs.col(j)[p0..];
        let d = dst.col_mut(j);
        let mut i0 = if shape == Shape::Symmetric {
            j.min(m)
        } else {
            0
        };
        if !add {
            d[i0..].iter_mut().for_each(|v| *v = 0.0);
        }
        while i0 + 8 <= m {
            row_block::<8>(d, lhs, b, i0, p0, alpha);
            i0 += 8;
        }
        if i0 + 4 <= m {
            row_block::<4>(d, lhs, b, i0, p0, alpha);
            i0 += 4;
        }
        if i0 + 2 <= m {
            row_block::<2>(d, lhs, b, i0, p0, alpha);
            i0 += 2;
        }
        if i0 < m {
            row_block::<1>(d, lhs, b, i0, p0, alpha);
        }
    }
    if shape == Shape::Symmetric {
        for j in 0..n {
            for i in 0..j.min(m) {
                let v = dst.at(j, i);
                dst.set(i, j, v);
            }
        }
    }
}

/// `d[i0..i0 + R] += alpha·lhs[i0..i0 + R, p0..]·b`.
#[inline(always)]
fn row_block<const R: usize>(
    d: &mut [f64],
    lhs: Block<'_>,
    b: &[f64],
    i0: usize,
    p0: usize,
    alpha: f64,
) {
    let acc_in: &mut [f64; R] = (&mut d[i0..i0 + R]).try_into().expect("R rows");
    let mut acc = *acc_in;
    let first = lhs.off + p0 * lhs.ld + i0;
    if let Some(last) = b.len().checked_sub(1) {
        // Every column read below lies inside the data: checked once here.
        assert!(first + last * lhs.ld + R <= lhs.data.len());
        let ptr = lhs.data.as_ptr();
        for (p, &bp) in b.iter().enumerate() {
            let s = alpha * bp;
            let base = first + p * lhs.ld;
            for l in 0..R {
                // SAFETY: base + l < first + last·ld + R ≤ len (asserted above).
                acc[l] += unsafe { *ptr.add(base + l) } * s;
            }
        }
    }
    *acc_in = acc;
}

/// faer's product, tiled into pieces of at most `16³` multiply–adds.
fn tiled(
    mut dst: MatMut<'_, f64>,
    beta: Accum,
    lhs: MatRef<'_, f64>,
    rhs: MatRef<'_, f64>,
    alpha: f64,
) {
    let (m, n, k) = (dst.nrows(), dst.ncols(), lhs.ncols());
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

/// `aᵀb` with four partial sums.
#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let chunks = n / 4;
    for c in 0..chunks {
        for l in 0..4 {
            acc[l] += a[4 * c + l] * b[4 * c + l];
        }
    }
    let mut tail = 0.0;
    for i in 4 * chunks..n {
        tail += a[i] * b[i];
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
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

    /// Factors the symmetric positive definite square block `a` (lower
    /// triangle read) in place into its lower Cholesky factor L (`a = LLᵀ`;
    /// the strict upper triangle is left as it was).
    #[inline(always)]
    pub fn factor(&mut self, mut a: BlockMut<'_>) -> Result<(), NotPositiveDefinite> {
        let n = a.rows;
        if n == 0 {
            return Ok(());
        }
        if n > SMALL_ORDER {
            return self.factor_faer(a);
        }
        for j in 0..n {
            let mut djj = a.at(j, j);
            for p in 0..j {
                djj -= a.at(j, p) * a.at(j, p);
            }
            if !(djj > 0.0 && djj.is_finite()) {
                return Err(NotPositiveDefinite);
            }
            let ljj = djj.sqrt();
            a.set(j, j, ljj);
            for i in j + 1..n {
                let mut v = a.at(i, j);
                for p in 0..j {
                    v -= a.at(i, p) * a.at(j, p);
                }
                a.set(i, j, v / ljj);
            }
        }
        Ok(())
    }

    /// faer's unblocked Cholesky factorization.
    fn factor_faer(&mut self, mut a: BlockMut<'_>) -> Result<(), NotPositiveDefinite> {
        let stack = MemStack::new(&mut self.mem);
        faer::linalg::cholesky::llt::factor::cholesky_in_place(
            a.faer(),
            LltRegularization::default(),
            Par::Seq,
            stack,
            self.params,
        )
        .map(|_| ())
        .map_err(|_| NotPositiveDefinite)
    }
}

/// Factors the symmetric positive *semi*definite square block `a` (lower
/// triangle read) in place into a lower factor L with `LLᵀ = a`, zeroing the
/// strict upper triangle. A pivot at most `rel·max diag(a)` — zero in exact
/// arithmetic for a singular `a` — gives a zero column. Returns the number
/// of such columns.
#[inline(always)]
pub(crate) fn psd_cholesky(mut a: BlockMut<'_>, rel: f64) -> usize {
    let n = a.rows;
    let mut scale = 0.0f64;
    for j in 0..n {
        scale = scale.max(a.at(j, j));
    }
    let floor = rel * scale;
    let mut zeros = 0;
    for j in 0..n {
        let BlockMut { data, off, ld, .. } = &mut a;
        let (left, right) = data.split_at_mut(*off + (j + 1) * *ld);
        let col = &mut left[*off + j * *ld..*off + j * *ld + n];
        col[..j].iter_mut().for_each(|v| *v = 0.0);
        let djj = col[j];
        if djj.is_nan() || djj <= floor {
            // A numerically zero (or, by rounding, negative) pivot: no
            // contribution to LLᵀ from this column.
            col[j..].iter_mut().for_each(|v| *v = 0.0);
            zeros += 1;
            continue;
        }
        let ljj = djj.sqrt();
        let inv = 1.0 / ljj;
        col[j] = ljj;
        col[j + 1..].iter_mut().for_each(|v| *v *= inv);
        // Right-looking update of the trailing columns' lower parts.
        for c in j + 1..n {
            let lcj = col[c];
            if lcj != 0.0 {
                let start = (c - j - 1) * *ld;
                let target = &mut right[start + c..start + n];
                for (t, l) in target.iter_mut().zip(&col[c..]) {
                    *t -= l * lcj;
                }
            }
        }
    }
    zeros
}

/// Whether this CPU runs the AVX2 build of the recursion (checked once by
/// the standard library, then a load).
#[inline(always)]
pub(crate) fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// `b ← L⁻¹ b` for the lower triangle L of the square block `l`, column by
/// column (forward substitution; `l` is an input block, of order n_v).
#[inline(always)]
pub(crate) fn trsm_lower(l: Block<'_>, mut b: BlockMut<'_>) {
    for j in 0..b.cols {
        trsv_lower(l, b.col_mut(j));
    }
}

/// `x ← L⁻¹ x` for a vector, L the lower triangle of the square block `l`.
#[inline(always)]
pub(crate) fn trsv_lower(l: Block<'_>, x: &mut [f64]) {
    let n = l.rows;
    for j in 0..n {
        let col = l.col(j);
        let xj = x[j] / col[j];
        x[j] = xj;
        for (xi, lij) in x[j + 1..n].iter_mut().zip(&col[j + 1..]) {
            *xi -= lij * xj;
        }
    }
}

/// `x ← L⁻ᵀ x` for a vector, L the lower triangle of the square block `l`.
#[inline(always)]
pub(crate) fn trsv_lower_transpose(l: Block<'_>, x: &mut [f64]) {
    let n = l.rows;
    for j in (0..n).rev() {
        let col = l.col(j);
        let acc = x[j] - dot(&col[j + 1..], &x[j + 1..n]);
        x[j] = acc / col[j];
    }
}

/// `y ← y + alpha·A x` for the block `a`.
#[inline(always)]
pub(crate) fn gemv(a: Block<'_>, x: &[f64], y: &mut [f64], alpha: f64) {
    let mut yb = BlockMut::new(y, 0, a.rows, a.rows, 1);
    let xb = Block::new(x, 0, a.cols, a.cols, 1);
    small_product(&mut yb, true, a, xb, alpha, Shape::General);
}

/// `y ← y + alpha·L x` for the lower triangle L of the square block `l`.
#[inline(always)]
pub(crate) fn trmv_lower(l: Block<'_>, x: &[f64], y: &mut [f64], alpha: f64) {
    let n = l.rows;
    for j in 0..n {
        let s = alpha * x[j];
        if s != 0.0 {
            for (yi, lij) in y[j..n].iter_mut().zip(&l.col(j)[j..]) {
                *yi += lij * s;
            }
        }
    }
}

/// `y ← y + alpha·Lᵀ x` for the lower triangle L of the square block `l`.
#[inline(always)]
pub(crate) fn trmv_lower_transpose(l: Block<'_>, x: &[f64], y: &mut [f64], alpha: f64) {
    let n = l.rows;
    for j in 0..n {
        y[j] += alpha * dot(&l.col(j)[j..], &x[j..n]);
    }
}

/// `y ← y + alpha·Aᵀ x` for the block `a`.
#[inline(always)]
pub(crate) fn gemv_transpose(a: Block<'_>, x: &[f64], y: &mut [f64], alpha: f64) {
    let x = &x[..a.rows];
    for j in 0..a.cols {
        y[j] += alpha * dot(a.col(j), x);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rand_vec(len: usize, seed: u64) -> Vec<f64> {
        let mut s = seed;
        (0..len)
            .map(|_| {
                s = s
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
            })
            .collect()
    }

    /// Reference product with explicit indices.
    fn reference(
        a: &[f64],
        lda: usize,
        tr: bool,
        b: &[f64],
        m: usize,
        n: usize,
        k: usize,
    ) -> Vec<f64> {
        let mut c = vec![0.0; m * n];
        for j in 0..n {
            for i in 0..m {
                for p in 0..k {
                    let aip = if tr { a[i * lda + p] } else { a[p * lda + i] };
                    c[j * m + i] += aip * b[j * k + p];
                }
            }
        }
        c
    }

    #[test]
    fn products_match_the_definition_on_both_paths() {
        for (m, n, k) in [
            (3, 4, 5),
            (4, 4, 4),
            (5, 7, 5),
            (17, 33, 20),
            (20, 33, 20),
            (40, 7, 64),
            (1, 50, 50),
        ] {
            // lhs is k × m (used transposed), rhs k × n.
            let a = rand_vec(m * k, 1);
            let b = rand_vec(k * n, 2);
            let c0 = rand_vec(m * n, 3);
            let want = reference(&a, k, true, &b, m, n, k);
            let mut c = c0.clone();
            gemm_tn(
                BlockMut::new(&mut c, 0, m, m, n),
                true,
                Block::new(&a, 0, k, k, m),
                Block::new(&b, 0, k, k, n),
                -0.5,
                Shape::General,
            );
            for q in 0..m * n {
                assert!(
                    (c[q] - (c0[q] - 0.5 * want[q])).abs() < 1e-12,
                    "{m}×{n}×{k}"
                );
            }
            gemm_tn(
                BlockMut::new(&mut c, 0, m, m, n),
                false,
                Block::new(&a, 0, k, k, m),
                Block::new(&b, 0, k, k, n),
                1.0,
                Shape::General,
            );
            for q in 0..m * n {
                assert!((c[q] - want[q]).abs() < 1e-12, "{m}×{n}×{k} replace");
            }
            // A symmetric result, and triangular products with a lower L.
            if k == m {
                let mut low = a.clone();
                for j in 0..m {
                    for i in 0..j {
                        low[j * k + i] = 0.0;
                    }
                }
                let mut g = vec![0.0; m * m];
                gemm_tn(
                    BlockMut::new(&mut g, 0, m, m, m),
                    false,
                    Block::new(&b, 0, k, k, m.min(n)),
                    Block::new(&b, 0, k, k, m.min(n)),
                    1.0,
                    if m <= n {
                        Shape::Symmetric
                    } else {
                        Shape::General
                    },
                );
                let mm = m.min(n);
                let want = reference(&b, k, true, &b, mm, mm, k);
                for j in 0..mm {
                    for i in 0..mm {
                        assert!((g[j * m + i] - want[j * mm + i]).abs() < 1e-12, "Yᵀ Y");
                    }
                }
                // Triangular matrix–vector products.
                let x = rand_vec(m, 7);
                let (mut y1, mut y2) = (vec![0.5; m], vec![0.5; m]);
                trmv_lower(Block::new(&low, 0, k, m, m), &x, &mut y1, 2.0);
                gemv(Block::new(&low, 0, k, m, m), &x, &mut y2, 2.0);
                let (mut y3, mut y4) = (vec![0.5; m], vec![0.5; m]);
                trmv_lower_transpose(Block::new(&low, 0, k, m, m), &x, &mut y3, 2.0);
                gemv_transpose(Block::new(&low, 0, k, m, m), &x, &mut y4, 2.0);
                for i in 0..m {
                    assert!((y1[i] - y2[i]).abs() < 1e-12 && (y3[i] - y4[i]).abs() < 1e-12);
                }
            }
            // The column product (gemv) against the same definition.
            let ap = rand_vec(m * k, 4);
            let x = rand_vec(k, 5);
            let mut y = rand_vec(m, 6);
            let y0 = y.clone();
            gemv(Block::new(&ap, 0, m, m, k), &x, &mut y, 2.0);
            let want = reference(&ap, m, false, &x, m, 1, k);
            for i in 0..m {
                assert!((y[i] - (y0[i] + 2.0 * want[i])).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn cholesky_and_triangular_solves_invert_a_spd_matrix() {
        for n in [1, 3, 4, 6, 13] {
            let g = rand_vec(n * n, 7);
            // a = g gᵀ + I, column-major.
            let mut a0 = vec![0.0; n * n];
            for j in 0..n {
                for i in 0..n {
                    let mut v = if i == j { 1.0 } else { 0.0 };
                    for p in 0..n {
                        v += g[p * n + i] * g[p * n + j];
                    }
                    a0[j * n + i] = v;
                }
            }
            let mut a = a0.clone();
            let mut ch = Cholesky::new(n);
            ch.factor(BlockMut::new(&mut a, 0, n, n, n)).unwrap();
            let lower = |i: usize, j: usize| if i >= j { a[j * n + i] } else { 0.0 };
            for j in 0..n {
                for i in 0..n {
                    let llt: f64 = (0..n).map(|p| lower(i, p) * lower(j, p)).sum();
                    assert!((llt - a0[j * n + i]).abs() < 1e-12, "LLᵀ at n = {n}");
                }
            }
            let l = Block::new(&a, 0, n, n, n);
            let rhs = rand_vec(n * 5, 9);
            let mut x = rhs.clone();
            trsm_lower(l, BlockMut::new(&mut x, 0, n, n, 5));
            for j in 0..5 {
                for i in 0..n {
                    let lx: f64 = (0..n).map(|p| lower(i, p) * x[j * n + p]).sum();
                    assert!((lx - rhs[j * n + i]).abs() < 1e-12, "trsm at n = {n}");
                }
            }
            let v0: Vec<f64> = (0..n).map(|i| i as f64 - 1.0).collect();
            let mut v = v0.clone();
            trsv_lower(l, &mut v);
            trsv_lower_transpose(l, &mut v);
            // v = (LLᵀ)⁻¹ v0: a0 v = v0, by both matrix–vector products.
            let a0b = Block::new(&a0, 0, n, n, n);
            let (mut back, mut back_t) = (vec![0.0; n], vec![0.0; n]);
            gemv(a0b, &v, &mut back, 1.0);
            gemv_transpose(a0b, &v, &mut back_t, 1.0);
            for i in 0..n {
                assert!((back[i] - v0[i]).abs() < 1e-10);
                assert!((back_t[i] - v0[i]).abs() < 1e-10);
            }
        }
        // A singular positive semidefinite matrix: g gᵀ with g 5 × 2.
        let n = 5;
        let g = rand_vec(n * 2, 11);
        let mut a = vec![0.0; n * n];
        for j in 0..n {
            for i in 0..n {
                a[j * n + i] = g[i] * g[j] + g[n + i] * g[n + j];
            }
        }
        let a0 = a.clone();
        let zeros = psd_cholesky(BlockMut::new(&mut a, 0, n, n, n), 1e-14);
        assert_eq!(zeros, 3, "rank 2");
        for j in 0..n {
            for i in 0..n {
                let llt: f64 = (0..n).map(|p| a[p * n + i] * a[p * n + j]).sum();
                assert!((llt - a0[j * n + i]).abs() < 1e-12, "LLᵀ = a");
                if i < j {
                    assert_eq!(a[j * n + i], 0.0, "upper triangle zeroed");
                }
            }
        }
        for n in [2, 6] {
            let mut ch = Cholesky::new(n);
            let mut bad = vec![0.0; n * n];
            for i in 0..n {
                bad[i * n + i] = -1.0;
            }
            assert!(ch.factor(BlockMut::new(&mut bad, 0, n, n, n)).is_err());
        }
    }
}
