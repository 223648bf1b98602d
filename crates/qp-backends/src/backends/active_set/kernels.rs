//! The dense vector kernels of the iteration: dot products and axpy on
//! slices, dispatched at run time to the widest SIMD instructions the CPU
//! has (AVX2/FMA or AVX-512 on x86-64, NEON on aarch64, scalar otherwise)
//! through `pulp`; no `target-cpu` flag, no thread-local scratch, no
//! allocation. [`Kernels`] holds the detected instruction set, found once
//! at setup.

use pulp::{Arch, Simd, WithSimd};

/// The dense kernels on the instruction set detected at setup.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Kernels {
    arch: Arch,
}

impl Kernels {
    /// Detects the CPU's instruction set.
    pub fn new() -> Self {
        Self { arch: Arch::new() }
    }

    /// `Σ aᵢ bᵢ` over the common length.
    #[inline]
    pub fn dot(&self, a: &[f64], b: &[f64]) -> f64 {
        let n = a.len().min(b.len());
        if n < 8 {
            return a.iter().zip(b).map(|(x, y)| x * y).sum();
        }
        self.arch.dispatch(Dot {
            a: &a[..n],
            b: &b[..n],
        })
    }

    /// `y ← y + α x` over the common length.
    #[inline]
    pub fn axpy(&self, alpha: f64, x: &[f64], y: &mut [f64]) {
        let n = x.len().min(y.len());
        if n < 8 {
            for (yi, xi) in y.iter_mut().zip(x) {
                *yi += alpha * xi;
            }
            return;
        }
        self.arch.dispatch(Axpy {
            alpha,
            x: &x[..n],
            y: &mut y[..n],
        });
    }
}

struct Dot<'a> {
    a: &'a [f64],
    b: &'a [f64],
}

impl WithSimd for Dot<'_> {
    type Output = f64;

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) -> f64 {
        let (ah, at) = S::as_simd_f64s(self.a);
        let (bh, bt) = S::as_simd_f64s(self.b);
        let zero = simd.splat_f64s(0.0);
        let (mut s0, mut s1, mut s2, mut s3) = (zero, zero, zero, zero);
        let mut ca = ah.chunks_exact(4);
        let mut cb = bh.chunks_exact(4);
        for (x, y) in (&mut ca).zip(&mut cb) {
            s0 = simd.mul_add_f64s(x[0], y[0], s0);
            s1 = simd.mul_add_f64s(x[1], y[1], s1);
            s2 = simd.mul_add_f64s(x[2], y[2], s2);
            s3 = simd.mul_add_f64s(x[3], y[3], s3);
        }
        for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
            s0 = simd.mul_add_f64s(*x, *y, s0);
        }
        let s = simd.add_f64s(simd.add_f64s(s0, s1), simd.add_f64s(s2, s3));
        let mut total = simd.reduce_sum_f64s(s);
        for (x, y) in at.iter().zip(bt) {
            total += x * y;
        }
        total
    }
}

struct Axpy<'a> {
    alpha: f64,
    x: &'a [f64],
    y: &'a mut [f64],
}

impl WithSimd for Axpy<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: Simd>(self, simd: S) {
        let (xh, xt) = S::as_simd_f64s(self.x);
        let (yh, yt) = S::as_mut_simd_f64s(self.y);
        let a = simd.splat_f64s(self.alpha);
        for (yi, xi) in yh.iter_mut().zip(xh) {
            *yi = simd.mul_add_f64s(a, *xi, *yi);
        }
        for (yi, xi) in yt.iter_mut().zip(xt) {
            *yi += self.alpha * xi;
        }
    }
}

/// `max |xᵢ|` (0 for an empty slice).
#[inline]
pub(crate) fn norm_inf(x: &[f64]) -> f64 {
    x.iter().fold(0.0f64, |m, v| m.max(v.abs()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dot_and_axpy_match_the_naive_loops() {
        let k = Kernels::new();
        for n in [0usize, 1, 7, 8, 9, 31, 64, 101] {
            let a: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
            let b: Vec<f64> = (0..n).map(|i| (i as f64 * 1.3).cos()).collect();
            let naive: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert!((k.dot(&a, &b) - naive).abs() <= 1e-14 * (1.0 + naive.abs()));
            let mut y = b.clone();
            k.axpy(-2.0, &a, &mut y);
            for i in 0..n {
                assert!((y[i] - (b[i] - 2.0 * a[i])).abs() <= 1e-15);
            }
        }
        assert_eq!(norm_inf(&[1.0, -3.0, 2.0]), 3.0);
    }
}
