//! The infeasibility certificates of the interior-point backends, checked on
//! the QP in its own (unscaled) units, so that a reported infeasibility is
//! never a guess.
//!
//! * **Primal infeasibility**: a vector y with the right signs (`y_i > 0`
//!   only on a finite upper side, `y_i < 0` only on a finite lower side; an
//!   equality row takes either), support function
//!   `σ(y) = Σ u_i y_i⁺ − Σ l_i y_i⁻ < 0` and `‖Aᵀy‖∞ ≤ ε·(−σ(y))`. For any z
//!   with `l ≤ Az ≤ u`, `yᵀAz ≤ σ(y)`, so such a z would need `‖z‖₁ ≥ 1/ε`.
//! * **Dual infeasibility** (unbounded below): a direction x with `qᵀx < 0`,
//!   `‖Px‖∞ ≤ ε·(−qᵀx)` and Ax in the recession cone of the bounds to within
//!   `ε·(−qᵀx)` (`(Ax)_i ≤` it on a finite upper side, `≥ −` it on a finite
//!   lower side).
//!
//! A bound of magnitude at least [`INFINITE_BOUND`](crate::rows::INFINITE_BOUND) counts as infinite, as in the backends.

use crate::qp::Qp;

use crate::rows::INFINITE_BOUND as BIG;

/// Whether `y` (one entry per row of A) certifies that `qp` is primal
/// infeasible at tolerance `eps` (see the [module docs](self)). `Aᵀy` is
/// formed column by column and the test stops at the first column that
/// exceeds the bound.
pub(crate) fn primal_infeasible(qp: &Qp, y: &[f64], eps: f64) -> bool {
    let (l, u) = (qp.l(), qp.u());
    let mut sigma = 0.0;
    for i in 0..qp.m() {
        let yi = y[i];
        if yi > 0.0 {
            if u[i] >= BIG {
                return false;
            }
            sigma += u[i] * yi;
        } else if yi < 0.0 {
            if l[i] <= -BIG {
                return false;
            }
            sigma += l[i] * yi;
        }
    }
    if sigma.is_nan() || sigma >= 0.0 {
        return false;
    }
    let bound = eps * (-sigma);
    let a = qp.a();
    for j in 0..a.ncols {
        let mut acc = 0.0;
        for k in a.colptr[j]..a.colptr[j + 1] {
            acc += a.nzval[k] * y[a.rowval[k]];
        }
        if acc.is_nan() || acc.abs() > bound {
            return false;
        }
    }
    true
}

/// Whether `x` (length n) certifies that `qp` is dual infeasible (unbounded
/// below) at tolerance `eps` (see the [module docs](self)). `work_n`
/// (length n) and `work_m` (length m) are scratch for Px and Ax.
pub(crate) fn dual_infeasible(
    qp: &Qp,
    x: &[f64],
    eps: f64,
    work_n: &mut [f64],
    work_m: &mut [f64],
) -> bool {
    let qx: f64 = qp.q().iter().zip(x.iter()).map(|(a, b)| a * b).sum();
    if qx.is_nan() || qx >= 0.0 {
        return false;
    }
    work_n.iter_mut().for_each(|w| *w = 0.0);
    qp.p().sym_upper_mul_add(x, work_n);
    work_m.iter_mut().for_each(|w| *w = 0.0);
    qp.a().mul_add(x, work_m);
    dual_infeasible_with(qp, x, work_n, work_m, eps)
}

/// [`dual_infeasible`] with `px = Px` and `ax = Ax` already at hand.
pub(crate) fn dual_infeasible_with(qp: &Qp, x: &[f64], px: &[f64], ax: &[f64], eps: f64) -> bool {
    let qx: f64 = qp.q().iter().zip(x.iter()).map(|(a, b)| a * b).sum();
    if qx.is_nan() || qx >= 0.0 {
        return false;
    }
    let bound = eps * (-qx);
    if px.iter().any(|v| v.is_nan() || v.abs() > bound) {
        return false;
    }
    let (l, u) = (qp.l(), qp.u());
    for i in 0..qp.m() {
        let a = ax[i];
        if a.is_nan() || (u[i] < BIG && a > bound) || (l[i] > -BIG && a < -bound) {
            return false;
        }
    }
    true
}

/// Scales `v` to `‖v‖∞ = 1` (a certificate as reported).
pub(crate) fn normalize(v: &mut [f64]) {
    let norm = v.iter().fold(0.0f64, |acc, x| acc.max(x.abs()));
    if norm > 0.0 {
        v.iter_mut().for_each(|x| *x /= norm);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::csc::CscMatrix;

    #[test]
    fn certificates_of_small_infeasible_problems() {
        // z ≥ 1 and z ≤ 0: y = (−1, 1) has σ = −1·1 + 1·0 = −1, Aᵀy = 0.
        let a = CscMatrix::from_triplets("A", 2, 1, &[0, 1], &[0, 0], &[1.0, 1.0]).unwrap();
        let qp = Qp::new(
            CscMatrix::identity(1),
            vec![0.0],
            0.0,
            a,
            vec![1.0, f64::NEG_INFINITY],
            vec![f64::INFINITY, 0.0],
        )
        .unwrap();
        let mut y = [-2.0, 2.0];
        assert!(primal_infeasible(&qp, &y, 1e-8));
        normalize(&mut y);
        assert_eq!(y, [-1.0, 1.0]);
        // Wrong signs (pushing on infinite sides) certify nothing.
        assert!(!primal_infeasible(&qp, &[2.0, -2.0], 1e-8));
        // Aᵀy too large for the support function.
        assert!(!primal_infeasible(&qp, &[-2.0, 1.0], 1e-8));

        // min −z with z ≥ 0 and P = 0: x = 1 is a ray.
        let a = CscMatrix::identity(1);
        let qp = Qp::new(
            CscMatrix::zeros(1, 1),
            vec![-1.0],
            0.0,
            a,
            vec![0.0],
            vec![f64::INFINITY],
        )
        .unwrap();
        let (mut wn, mut wm) = ([0.0], [0.0]);
        assert!(dual_infeasible(&qp, &[3.0], 1e-8, &mut wn, &mut wm));
        assert!(!dual_infeasible(&qp, &[-3.0], 1e-8, &mut wn, &mut wm));
    }
}
