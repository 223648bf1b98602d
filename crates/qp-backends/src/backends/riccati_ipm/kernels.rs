//! The dense stage kernels on the padded stage blocks (see
//! [`stage_data`](super::stage_data)): column updates and dot products four
//! lanes wide, the stage Cholesky factorization, triangular solves with the
//! input block's factor, and faer's product for large blocks. Nothing here
//! allocates.
//!
//! Every column of a padded block starts on a 4-lane boundary and spans
//! whole lanes, with zeros in the padding, so [`axpy`] and [`dot`] run
//! their loops in chunks of four with no remainder; compiled inside the
//! AVX2 builds of the recursion ([`has_avx2`]), each chunk is one vector
//! operation. On the stages of MPC problems (d of 5 to 20) this costs a
//! fraction of general kernels: faer's products and Cholesky factorization
//! spend more in dispatch and remainder handling (50–100 ns a call) than in
//! arithmetic at those sizes. Blocks past [`LARGE`] multiply–adds use
//! faer's product ([`product`]), tiled so that it never reaches faer's
//! packed kernel (which keeps its packing buffer in a thread-local
//! allocated at the first use on each thread).

use faer::{Accum, MatMut, MatRef, Par};

/// Stage products with more multiply–adds than this run faer's product.
pub(crate) const LARGE: usize = 16 * 16 * 16;
/// Largest `m·n·k` handed to faer's product in one call (its small-product
/// kernel works on the operands in place).
const NANO: usize = 16 * 16 * 16;

/// Lengths up to which [`copy_short`] and [`zero_short`] move fixed-size
/// arrays instead of calling memcpy or memset.
const SHORT: usize = 16;

/// `dst.copy_from_slice(src)` for the short stage vectors: lengths up to
/// [`SHORT`] as fixed-size moves inlined at the call (a call to memcpy,
/// which a plain copy loop becomes, costs more than the copy at these
/// sizes), longer ones through `copy_from_slice`.
#[inline(always)]
pub(crate) fn copy_short(dst: &mut [f64], src: &[f64]) {
    assert!(dst.len() == src.len(), "copy: equal lengths");
    let n = dst.len();
    if n <= 8 {
        copy_upto8(dst, src);
    } else if n <= SHORT {
        copy_fixed::<8>(&mut dst[..8], &src[..8]);
        copy_upto8(&mut dst[8..], &src[8..]);
    } else {
        dst.copy_from_slice(src);
    }
}

/// `x.fill(0.0)` for the short stage vectors, as [`copy_short`].
#[inline(always)]
pub(crate) fn zero_short(x: &mut [f64]) {
    let n = x.len();
    if n <= 8 {
        zero_upto8(x);
    } else if n <= SHORT {
        zero_fixed::<8>(&mut x[..8]);
        zero_upto8(&mut x[8..]);
    } else {
        x.fill(0.0);
    }
}

#[inline(always)]
fn copy_fixed<const N: usize>(dst: &mut [f64], src: &[f64]) {
    let d: &mut [f64; N] = dst.try_into().expect("copy: length");
    let s: &[f64; N] = src.try_into().expect("copy: length");
    *d = *s;
}

#[inline(always)]
fn zero_fixed<const N: usize>(x: &mut [f64]) {
    let d: &mut [f64; N] = x.try_into().expect("zero: length");
    *d = [0.0; N];
}

/// [`copy_short`] for lengths 0 to 8 (equal lengths checked by the caller).
#[inline(always)]
fn copy_upto8(dst: &mut [f64], src: &[f64]) {
    match dst.len() {
        1 => copy_fixed::<1>(dst, src),
        2 => copy_fixed::<2>(dst, src),
        3 => copy_fixed::<3>(dst, src),
        4 => copy_fixed::<4>(dst, src),
        5 => copy_fixed::<5>(dst, src),
        6 => copy_fixed::<6>(dst, src),
        7 => copy_fixed::<7>(dst, src),
        8 => copy_fixed::<8>(dst, src),
        _ => {}
    }
}

/// [`zero_short`] for lengths 0 to 8.
#[inline(always)]
fn zero_upto8(x: &mut [f64]) {
    match x.len() {
        1 => zero_fixed::<1>(x),
        2 => zero_fixed::<2>(x),
        3 => zero_fixed::<3>(x),
        4 => zero_fixed::<4>(x),
        5 => zero_fixed::<5>(x),
        6 => zero_fixed::<6>(x),
        7 => zero_fixed::<7>(x),
        8 => zero_fixed::<8>(x),
        _ => {}
    }
}

/// `y ← y + a·x` over whole 4-lane chunks: `y.len()` is a multiple of 4
/// and `x` at least as long.
#[inline(always)]
pub(crate) fn axpy(y: &mut [f64], x: &[f64], a: f64) {
    let n = y.len();
    assert!(n % 4 == 0 && x.len() >= n, "axpy: whole lanes");
    let (yp, xp) = (y.as_mut_ptr(), x.as_ptr());
    let mut i = 0;
    while i < n {
        // SAFETY: i + 4 ≤ n ≤ x.len() (asserted above), so both 4-lane
        // chunks lie inside their slices; y is borrowed mutably, so the
        // two do not overlap.
        unsafe {
            let yc = &mut *(yp.add(i) as *mut [f64; 4]);
            let xc = &*(xp.add(i) as *const [f64; 4]);
            *yc = [
                yc[0] + a * xc[0],
                yc[1] + a * xc[1],
                yc[2] + a * xc[2],
                yc[3] + a * xc[3],
            ];
        }
        i += 4;
    }
}

/// `xᵀy` over whole 4-lane chunks: `x.len()` is a multiple of 4 and `y`
/// at least as long.
#[inline(always)]
pub(crate) fn dot(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len();
    assert!(n % 4 == 0 && y.len() >= n, "dot: whole lanes");
    let (xp, yp) = (x.as_ptr(), y.as_ptr());
    let mut acc = [0.0f64; 4];
    let mut i = 0;
    while i < n {
        // SAFETY: i + 4 ≤ n ≤ y.len() (asserted above).
        unsafe {
            let xc = &*(xp.add(i) as *const [f64; 4]);
            let yc = &*(yp.add(i) as *const [f64; 4]);
            acc = [
                acc[0] + xc[0] * yc[0],
                acc[1] + xc[1] * yc[1],
                acc[2] + xc[2] * yc[2],
                acc[3] + xc[3] * yc[3],
            ];
        }
        i += 4;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

/// Where the sums of [`gemv_cols`] start.
#[derive(Clone, Copy)]
pub(crate) enum Init<'a> {
    /// At zero (`out` only written).
    Zero,
    /// At `out` (accumulate).
    Out,
    /// At the given slice (at least as long as `out`).
    From(&'a [f64]),
}

/// `out ← init + Σ_{p ∈ cols} a[off + p·ld ..][..n]·x[p]` (`n = out.len()`,
/// a multiple of 4): a product of whole columns of a padded block with a
/// vector, the sums held in registers for n ≤ 24 (one load of each
/// column chunk, one store of the result).
#[inline(always)]
pub(crate) fn gemv_cols(
    out: &mut [f64],
    init: Init<'_>,
    a: &[f64],
    off: usize,
    ld: usize,
    cols: std::ops::Range<usize>,
    x: &[f64],
) {
    match out.len() / 4 {
        0 => {}
        1 => gemv_lanes::<1>(out, init, a, off, ld, cols, x),
        2 => gemv_lanes::<2>(out, init, a, off, ld, cols, x),
        3 => gemv_lanes::<3>(out, init, a, off, ld, cols, x),
        4 => gemv_lanes::<4>(out, init, a, off, ld, cols, x),
        5 => gemv_lanes::<5>(out, init, a, off, ld, cols, x),
        6 => gemv_lanes::<6>(out, init, a, off, ld, cols, x),
        _ => {
            match init {
                Init::Zero => zero_short(out),
                Init::Out => {}
                Init::From(src) => copy_short(out, &src[..out.len()]),
            }
            for p in cols {
                axpy(out, &a[off + p * ld..], x[p]);
            }
        }
    }
}

/// [`gemv_cols`] for `out.len() = 4·C`.
#[inline(always)]
fn gemv_lanes<const C: usize>(
    out: &mut [f64],
    init: Init<'_>,
    a: &[f64],
    off: usize,
    ld: usize,
    cols: std::ops::Range<usize>,
    x: &[f64],
) {
    assert!(out.len() == 4 * C, "gemv: whole lanes");
    let mut acc = [[0.0f64; 4]; C];
    match init {
        Init::Zero => {}
        Init::Out => {
            for (c, ac) in acc.iter_mut().enumerate() {
                ac.copy_from_slice(&out[4 * c..4 * c + 4]);
            }
        }
        Init::From(src) => {
            for (c, ac) in acc.iter_mut().enumerate() {
                ac.copy_from_slice(&src[4 * c..4 * c + 4]);
            }
        }
    }
    if !cols.is_empty() {
        assert!(
            cols.end <= x.len() && off + (cols.end - 1) * ld + 4 * C <= a.len(),
            "gemv: columns inside the block"
        );
        let ap = a.as_ptr();
        for p in cols {
            // SAFETY: p < cols.end ≤ x.len(), and off + p·ld + 4C ≤ a.len()
            // (asserted above), so every chunk read lies inside its slice.
            let xp = unsafe { *x.get_unchecked(p) };
            for (c, ac) in acc.iter_mut().enumerate() {
                let col = unsafe { &*(ap.add(off + p * ld + 4 * c) as *const [f64; 4]) };
                *ac = [
                    ac[0] + col[0] * xp,
                    ac[1] + col[1] * xp,
                    ac[2] + col[2] * xp,
                    ac[3] + col[3] * xp,
                ];
            }
        }
    }
    for (c, ac) in acc.iter().enumerate() {
        out[4 * c..4 * c + 4].copy_from_slice(ac);
    }
}

/// `x ← L⁻¹ x` for the lower triangle of the `n × n` block at `l`
/// (leading dimension `ld`): the input block's factor, of order n_v.
#[inline(always)]
pub(crate) fn trsv_lower(l: &[f64], ld: usize, n: usize, x: &mut [f64]) {
    for j in 0..n {
        let xj = x[j] / l[j * ld + j];
        x[j] = xj;
        for i in j + 1..n {
            x[i] -= l[j * ld + i] * xj;
        }
    }
}

/// `x ← L⁻ᵀ x` for the lower triangle of the `n × n` block at `l`
/// (leading dimension `ld`).
#[inline(always)]
pub(crate) fn trsv_lower_transpose(l: &[f64], ld: usize, n: usize, x: &mut [f64]) {
    for j in (0..n).rev() {
        let mut acc = x[j];
        for i in j + 1..n {
            acc -= l[j * ld + i] * x[i];
        }
        x[j] = acc / l[j * ld + j];
    }
}

/// A Cholesky factorization met an input-block pivot that is not positive.
#[derive(Debug, Clone, Copy)]
pub(crate) struct NotPositiveDefinite;

/// Factors the padded stage matrix `m` (`d̂ × d̂`, leading dimension `d̂`
/// a multiple of 4, lower triangle read; inputs at `0..nv`, the augmented
/// state at `pv..pv + nxi`, `pv ≥ nv`, zeros elsewhere) in place, left-looking, column by column of the real
/// coordinates: the input block `M_vv = L_v L_vᵀ` (positive definite, else
/// [`NotPositiveDefinite`]), under it `Kᵀ = M_ξv L_v⁻ᵀ`, and the factor of
/// the Schur complement `P = M_ξξ − KᵀK = L_P L_Pᵀ`, which is only positive
/// *semi*definite: a pivot at most `rel·max diag(P)` (zero in exact
/// arithmetic for a singular P) gives a zero column. Returns the number of
/// such columns. Column j is formed from the 4-lane chunk holding its
/// diagonal down; the entries above the diagonal in that chunk are left
/// with values that no lower entry reads.
#[inline(always)]
pub(crate) fn stage_cholesky(
    m: &mut [f64],
    row: &mut [f64],
    dp: usize,
    nv: usize,
    pv: usize,
    nxi: usize,
    rel: f64,
) -> Result<usize, NotPositiveDefinite> {
    for j in 0..nv {
        let djj = update_column(m, row, dp, j);
        if !(djj > 0.0 && djj.is_finite()) {
            return Err(NotPositiveDefinite);
        }
        scale_column(m, dp, j, djj);
    }
    // The largest diagonal entry of P, for the zero-pivot rule.
    let mut scale = 0.0f64;
    for t in 0..nxi {
        let j = pv + t;
        let mut pjj = m[j * dp + j];
        for p in 0..nv {
            pjj -= m[p * dp + j] * m[p * dp + j];
        }
        scale = scale.max(pjj);
    }
    let floor = rel * scale;
    let mut zeros = 0;
    for t in 0..nxi {
        // Columns nv..pv are padding (zero): the row's entries there are 0.
        let j = pv + t;
        let djj = update_column(m, row, dp, j);
        if djj.is_nan() || djj <= floor {
            // A numerically zero (or, by rounding, negative) pivot: no
            // contribution to L_P L_Pᵀ from this column.
            m[j * dp + (j & !3)..(j + 1) * dp]
                .iter_mut()
                .for_each(|v| *v = 0.0);
            zeros += 1;
            continue;
        }
        scale_column(m, dp, j, djj);
    }
    Ok(zeros)
}

/// Column j of the left-looking sweep of [`stage_cholesky`], from the
/// 4-lane chunk holding its diagonal down: `M[r.., j] −= Σ_{p<j} M[r.., p]
/// M[j, p]` (row j of the factor gathered, negated, into `row`). Returns
/// the pivot `M[j, j]`.
#[inline(always)]
fn update_column(m: &mut [f64], row: &mut [f64], dp: usize, j: usize) -> f64 {
    let r0 = j & !3;
    for p in 0..j {
        row[p] = -m[p * dp + j];
    }
    let (left, right) = m.split_at_mut(j * dp);
    let cj = &mut right[r0..dp];
    gemv_cols(cj, Init::Out, left, r0, dp, 0..j, row);
    cj[j - r0]
}

/// Ends column j of the sweep with the positive pivot `djj`: the column
/// (from its diagonal's chunk down) over √djj, the diagonal √djj.
#[inline(always)]
fn scale_column(m: &mut [f64], dp: usize, j: usize, djj: f64) {
    let r0 = j & !3;
    let cj = &mut m[j * dp + r0..(j + 1) * dp];
    let ljj = djj.sqrt();
    let inv = 1.0 / ljj;
    cj.iter_mut().for_each(|v| *v *= inv);
    cj[j - r0] = ljj;
}

/// A column-major `rows × cols` view at `off` with leading dimension `ld`.
fn view(data: &[f64], off: usize, ld: usize, rows: usize, cols: usize) -> MatRef<'_, f64> {
    let len = if cols == 0 { 0 } else { (cols - 1) * ld + rows };
    MatRef::from_column_major_slice_with_stride(&data[off..off + len], rows, cols, ld)
}

/// `dst ← lhs·rhs` (or its transpose-product, `rhs_transposed`: `lhs·rhsᵀ`)
/// for column-major blocks given as (slice, leading dimension, rows,
/// cols): faer's product, for stage blocks past [`LARGE`].
pub(crate) fn product(
    dst: (&mut [f64], usize, usize, usize),
    lhs: (&[f64], usize, usize, usize),
    rhs: (&[f64], usize, usize, usize),
    rhs_transposed: bool,
) {
    let (dd, dld, dr, dc) = dst;
    let len = if dc == 0 { 0 } else { (dc - 1) * dld + dr };
    let dst = MatMut::from_column_major_slice_with_stride_mut(&mut dd[..len], dr, dc, dld);
    let a = view(lhs.0, 0, lhs.1, lhs.2, lhs.3);
    let b = view(rhs.0, 0, rhs.1, rhs.2, rhs.3);
    let b = if rhs_transposed { b.transpose() } else { b };
    tiled(dst, Accum::Replace, a, b, 1.0);
}

/// faer's product, tiled into pieces of at most `16³` multiply–adds.
fn tiled(
    mut dst: MatMut<'_, f64>,
    beta: Accum,
    lhs: MatRef<'_, f64>,
    rhs: MatRef<'_, f64>,
    alpha: f64,
) {
    use faer::linalg::matmul::matmul;
    use faer::reborrow::ReborrowMut;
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

    #[test]
    fn short_copies_and_fills_touch_exactly_their_slice() {
        // Every length of the fixed-size arms, the split ones and the
        // fallback, inside a larger buffer whose other entries must stay.
        for n in 0..=SHORT + 4 {
            let src: Vec<f64> = (0..n).map(|i| i as f64 + 0.5).collect();
            let mut buf = vec![-1.0; n + 6];
            copy_short(&mut buf[3..3 + n], &src);
            assert_eq!(&buf[3..3 + n], &src[..], "copy, n = {n}");
            assert!(buf[..3].iter().chain(&buf[3 + n..]).all(|&v| v == -1.0));
            zero_short(&mut buf[3..3 + n]);
            assert!(buf[3..3 + n].iter().all(|&v| v == 0.0), "zero, n = {n}");
            assert!(buf[..3].iter().chain(&buf[3 + n..]).all(|&v| v == -1.0));
        }
    }

    #[test]
    fn lane_kernels_match_the_definitions() {
        for n in [4, 8, 12, 20] {
            let x = rand_vec(n, 1);
            let y0 = rand_vec(n, 2);
            let mut y = y0.clone();
            axpy(&mut y, &x, -0.7);
            for i in 0..n {
                assert!((y[i] - (y0[i] - 0.7 * x[i])).abs() < 1e-15);
            }
            let want: f64 = x.iter().zip(&y0).map(|(a, b)| a * b).sum();
            assert!((dot(&x, &y0) - want).abs() < 1e-14);
        }
        // The triangular solves with a strided lower block.
        let (n, ld) = (3, 8);
        let mut l = rand_vec(ld * n, 3);
        for j in 0..n {
            l[j * ld + j] = 1.0 + j as f64;
        }
        let b = rand_vec(n, 4);
        let lower = |i: usize, j: usize| if i >= j { l[j * ld + i] } else { 0.0 };
        let mut x = b.clone();
        trsv_lower(&l, ld, n, &mut x);
        for i in 0..n {
            let lx: f64 = (0..n).map(|p| lower(i, p) * x[p]).sum();
            assert!((lx - b[i]).abs() < 1e-14);
        }
        let mut x = b.clone();
        trsv_lower_transpose(&l, ld, n, &mut x);
        for i in 0..n {
            let ltx: f64 = (0..n).map(|p| lower(p, i) * x[p]).sum();
            assert!((ltx - b[i]).abs() < 1e-14);
        }
    }

    /// A padded stage matrix: inputs `0..nv`, ξ at `pv..pv + nxi`, `M = G Gᵀ`
    /// on the real coordinates with G of `nv + rank` random columns: a
    /// positive definite input block and a Schur complement of rank `rank`.
    fn padded(
        nv: usize,
        nxi: usize,
        rank: usize,
        pad_inputs: bool,
    ) -> (Vec<f64>, usize, usize, Vec<usize>) {
        let pv = if pad_inputs { nv.div_ceil(4) * 4 } else { nv };
        let dp = (pv + nxi).div_ceil(4) * 4;
        let real: Vec<usize> = (0..nv).chain(pv..pv + nxi).collect();
        let cols = nv + rank;
        let g = rand_vec(real.len() * cols, 5);
        let mut m = vec![0.0; dp * dp];
        for (a, &i) in real.iter().enumerate() {
            for (b, &j) in real.iter().enumerate() {
                m[j * dp + i] = (0..cols)
                    .map(|c| g[c * real.len() + a] * g[c * real.len() + b])
                    .sum();
            }
        }
        (m, pv, dp, real)
    }

    #[test]
    fn the_stage_cholesky_factors_the_input_block_and_the_schur_complement() {
        for (nv, nxi, rank, pad_inputs) in [
            (1, 3, 3, false),
            (2, 9, 9, false),
            (3, 12, 12, false),
            (2, 7, 3, false),
            (5, 6, 2, false),
            (2, 9, 9, true),
            (5, 6, 2, true),
        ] {
            let (m0, pv, dp, real) = padded(nv, nxi, rank, pad_inputs);
            let mut m = m0.clone();
            let zeros = stage_cholesky(&mut m, &mut vec![0.0; dp], dp, nv, pv, nxi, 1e-14).unwrap();
            assert_eq!(zeros, nxi - rank, "nv {nv} nxi {nxi} rank {rank}");
            // L Lᵀ = M on the real coordinates, L read from the lower triangle.
            let lower = |i: usize, j: usize| if i >= j { m[j * dp + i] } else { 0.0 };
            for &i in &real {
                for &j in &real {
                    let llt: f64 = real.iter().map(|&p| lower(i, p) * lower(j, p)).sum();
                    assert!(
                        (llt - m0[j * dp + i]).abs() < 1e-12,
                        "LLᵀ at ({i}, {j}), nv {nv} nxi {nxi}"
                    );
                }
            }
            // The padding stays zero.
            for &j in &real {
                for i in (nv..pv).chain(pv + nxi..dp) {
                    assert_eq!(m[j * dp + i], 0.0);
                }
            }
        }
        let (mut bad, pv, dp, _) = padded(2, 3, 3, false);
        bad[dp + 1] = -10.0;
        assert!(stage_cholesky(&mut bad, &mut vec![0.0; dp], dp, 2, pv, 3, 1e-14).is_err());
    }

    #[test]
    fn the_large_block_product_matches_the_definition() {
        for (m, n, k, tr) in [(20, 17, 33, false), (24, 24, 20, true), (5, 3, 4, false)] {
            let (lda, ldb, ldc) = (m + 3, if tr { n + 1 } else { k + 2 }, m + 1);
            let a = rand_vec(lda * k, 1);
            let b = rand_vec(ldb * if tr { k } else { n }, 2);
            let mut c = vec![0.0; ldc * n];
            product(
                (&mut c, ldc, m, n),
                (&a, lda, m, k),
                (&b, ldb, if tr { n } else { k }, if tr { k } else { n }),
                tr,
            );
            for j in 0..n {
                for i in 0..m {
                    let want: f64 = (0..k)
                        .map(|p| a[p * lda + i] * if tr { b[p * ldb + j] } else { b[j * ldb + p] })
                        .sum();
                    assert!((c[j * ldc + i] - want).abs() < 1e-12, "{m}×{n}×{k}");
                }
            }
        }
    }
}
