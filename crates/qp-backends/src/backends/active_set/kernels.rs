//! The dense vector kernels of the iteration: dot products and axpy on
//! slices, written with independent accumulators so that the compiler
//! vectorizes them on any x86-64 or aarch64 target (no `target-cpu` flag,
//! no thread-local scratch, no allocation).

/// `Σ aᵢ bᵢ` over the common length.
#[inline]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 8];
    let mut ca = a.chunks_exact(8);
    let mut cb = b.chunks_exact(8);
    for (x, y) in (&mut ca).zip(&mut cb) {
        for k in 0..8 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0;
    for (x, y) in ca.remainder().iter().zip(cb.remainder()) {
        tail += x * y;
    }
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7])) + tail
}

/// `y ← y + α x` over the common length.
#[inline]
pub(crate) fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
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
        for n in [0usize, 1, 7, 8, 9, 31, 64] {
            let a: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
            let b: Vec<f64> = (0..n).map(|i| (i as f64 * 1.3).cos()).collect();
            let naive: f64 = a.iter().zip(&b).map(|(x, y)| x * y).sum();
            assert!((dot(&a, &b) - naive).abs() <= 1e-14 * (1.0 + naive.abs()));
            let mut y = b.clone();
            axpy(-2.0, &a, &mut y);
            for i in 0..n {
                assert_eq!(y[i], b[i] - 2.0 * a[i]);
            }
        }
        assert_eq!(norm_inf(&[1.0, -3.0, 2.0]), 3.0);
    }
}
