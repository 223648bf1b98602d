//! The dense kernels of the per-step updates: y = Ax, y = Aᵀx and eᵀWe on
//! column-major nalgebra matrices and plain slices, allocation-free.

use nalgebra::DMatrix;

/// y = A x (overwrite) or y += A x, with A column-major.
pub(crate) fn mat_vec(a: &DMatrix<f64>, x: &[f64], y: &mut [f64], accumulate: bool) {
    let nr = a.nrows();
    let y = &mut y[..nr];
    if !accumulate {
        y.iter_mut().for_each(|v| *v = 0.0);
    }
    if nr == 0 {
        return;
    }
    for (col, &xj) in a.as_slice().chunks_exact(nr).zip(&x[..a.ncols()]) {
        for (yi, &c) in y.iter_mut().zip(col) {
            *yi += c * xj;
        }
    }
}

/// y = Aᵀ x (overwrite) or y += Aᵀ x.
pub(crate) fn mat_tr_vec(a: &DMatrix<f64>, x: &[f64], y: &mut [f64], accumulate: bool) {
    let nr = a.nrows();
    let (nc, x) = (a.ncols(), &x[..nr]);
    if nr == 0 {
        if !accumulate {
            y[..nc].iter_mut().for_each(|v| *v = 0.0);
        }
        return;
    }
    for (yj, col) in y[..nc].iter_mut().zip(a.as_slice().chunks_exact(nr)) {
        let acc: f64 = col.iter().zip(x).map(|(c, xi)| c * xi).sum();
        if accumulate {
            *yj += acc;
        } else {
            *yj = acc;
        }
    }
}

/// eᵀ W e.
pub(crate) fn quad(w: &DMatrix<f64>, e: &[f64]) -> f64 {
    let nr = w.nrows();
    if nr == 0 {
        return 0.0;
    }
    let e = &e[..nr];
    w.as_slice()
        .chunks_exact(nr)
        .zip(e)
        .map(|(col, ej)| col.iter().zip(e).map(|(c, ei)| c * ei).sum::<f64>() * ej)
        .sum()
}
