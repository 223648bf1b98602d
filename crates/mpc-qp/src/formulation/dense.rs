//! The dense kernels of the per-step updates: y = Ax, y = Aᵀx and eᵀWe on
//! column-major nalgebra matrices and plain slices, allocation-free.

use nalgebra::DMatrix;

/// y = A x (overwrite) or y += A x, with A column-major.
pub(crate) fn mat_vec(a: &DMatrix<f64>, x: &[f64], y: &mut [f64], accumulate: bool) {
    if !accumulate {
        y.iter_mut().for_each(|v| *v = 0.0);
    }
    let nr = a.nrows();
    for (j, col) in a
        .as_slice()
        .chunks_exact(nr.max(1))
        .enumerate()
        .take(a.ncols())
    {
        let xj = x[j];
        for i in 0..nr {
            y[i] += col[i] * xj;
        }
    }
}

/// y = Aᵀ x (overwrite) or y += Aᵀ x.
pub(crate) fn mat_tr_vec(a: &DMatrix<f64>, x: &[f64], y: &mut [f64], accumulate: bool) {
    let nr = a.nrows();
    for j in 0..a.ncols() {
        let col = &a.as_slice()[j * nr..(j + 1) * nr];
        let mut acc = 0.0;
        for i in 0..nr {
            acc += col[i] * x[i];
        }
        if accumulate {
            y[j] += acc;
        } else {
            y[j] = acc;
        }
    }
}

/// eᵀ W e.
pub(crate) fn quad(w: &DMatrix<f64>, e: &[f64]) -> f64 {
    let nr = w.nrows();
    let mut acc = 0.0;
    for j in 0..w.ncols() {
        let col = &w.as_slice()[j * nr..(j + 1) * nr];
        let mut cj = 0.0;
        for i in 0..nr {
            cj += col[i] * e[i];
        }
        acc += cj * e[j];
    }
    acc
}
