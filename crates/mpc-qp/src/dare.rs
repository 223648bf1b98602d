//! The discrete algebraic Riccati equation (DARE) of the infinite-horizon LQ problem.
//!
//! For the cost Σ xᵀQx + 2xᵀSu + uᵀRu subject to x⁺ = Ax + Bu, the value function is xᵀPx with
//!
//! ```text
//! P = Q + AᵀPA − (AᵀPB + S)(R + BᵀPB)⁻¹(BᵀPA + Sᵀ),
//! ```
//!
//! and the stabilizing solution P (the one for which A + BH is stable) gives the optimal gain
//! H = −(R + BᵀPB)⁻¹(BᵀPA + Sᵀ) (convention u = Hx).
//!
//! # Existence
//!
//! With R ≻ 0 and Q̄ = Q − SR⁻¹Sᵀ ⪰ 0, a stabilizing solution exists (and is unique, symmetric
//! and PSD) iff (A, B) is stabilizable and (Q̄^{1/2}, Ā), Ā = A − BR⁻¹Sᵀ, has no unobservable
//! mode on the unit circle. [`solve_dare`] checks both by the PBH test in complex arithmetic:
//! rank [A − λI, B] = n for every eigenvalue |λ| ≥ 1 of A, and rank [Ā − λI; Q̄^{1/2}] = n for
//! every eigenvalue of Ā with |λ| = 1. Both tests use a relative tolerance of √ε on the
//! smallest singular value and on the distance to the unit circle: a mode that is
//! unreachable or unobservable to within that tolerance is reported as such.
//!
//! # Algorithm
//!
//! The cross term is removed (u = v − R⁻¹Sᵀx turns the problem into (Ā, B, Q̄, R)), then the
//! structure-preserving doubling algorithm (SDA) of Chu, Fan and Lin runs on
//! A₀ = Ā, G₀ = BR⁻¹Bᵀ, H₀ = Q̄:
//!
//! ```text
//! W = I + G_k H_k   (eigenvalues ≥ 1: always invertible)
//! A_{k+1} = A_k W⁻¹ A_k
//! G_{k+1} = G_k + A_k W⁻¹ G_k A_kᵀ
//! H_{k+1} = H_k + A_kᵀ H_k W⁻¹ A_k   → P, quadratically
//! ```
//!
//! followed by at most two Newton (Kleinman/Hewer) steps in correction form, each kept only if
//! it lowers the residual: with the current gain and A_cl = A + BH, solve the Stein equation
//! Δ − A_clᵀΔA_cl = Res(P) and set P ← P + Δ. Before returning, the result is checked: every
//! number finite, R + BᵀPB ≻ 0, the relative residual below [`RESIDUAL_LIMIT`] and the
//! closed-loop spectral radius below 1. A failed check is an error, never a silent NaN.

use nalgebra::{Cholesky, Complex, DMatrix, SymmetricEigen};
use thiserror::Error;

use crate::stability::{eigenvalues, solve_discrete_lyapunov, spectral_radius, symmetric_part};

/// Largest relative residual ‖Res(P)‖_F / max(1, ‖P‖_F) accepted as a solution.
pub const RESIDUAL_LIMIT: f64 = 1e-8;

/// Maximal number of SDA steps (the iteration converges quadratically; 100 is far beyond need).
const SDA_MAX_ITER: usize = 100;

/// The stabilizing solution of a DARE and what certifies it.
#[derive(Debug, Clone, PartialEq)]
pub struct DareSolution {
    /// The stabilizing solution P (n×n, symmetric PSD).
    pub p: DMatrix<f64>,
    /// The optimal gain H (m×n), u = H x.
    pub gain: DMatrix<f64>,
    /// Relative residual ‖Q + AᵀPA − … − P‖_F / max(1, ‖P‖_F).
    pub residual: f64,
    /// Spectral radius of A + BH (< 1 for a stabilizing solution).
    pub closed_loop_spectral_radius: f64,
    /// Iterations of the solver.
    pub iterations: usize,
}

/// Why a DARE has no stabilizing solution, or its data are wrong.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum DareError {
    /// Shapes or values of the data are wrong.
    #[error("invalid DARE data: {0}")]
    Invalid(String),
    /// (A, B) has an unstable mode that no input reaches.
    #[error("(A, B) is not stabilizable: {0}")]
    NotStabilizable(String),
    /// An unobservable mode of (Q, A) on the unit circle (or another reason) leaves no stabilizing solution.
    #[error("no stabilizing solution: {0}")]
    NoStabilizingSolution(String),
}

/// Solves the DARE for (A, B, Q, R) with optional cross weight S (n×m).
///
/// Q (n×n) and R (m×m) must be symmetric (to a relative 1e-9; the symmetric parts are used),
/// R positive definite and Q − SR⁻¹Sᵀ positive semidefinite (to a relative 1e-9). Errors:
/// [`DareError::Invalid`] for wrong shapes, non-finite entries or weights that violate this;
/// [`DareError::NotStabilizable`] for an unstable mode of A no input reaches;
/// [`DareError::NoStabilizingSolution`] for an unobservable mode on the unit circle, or when the
/// iteration diverges, does not converge, or ends at a non-stabilizing P.
///
/// ```
/// use mpc_qp::dare::solve_dare;
/// use nalgebra::dmatrix;
/// let a = dmatrix![1.0, 0.2; 0.0, 1.0];
/// let b = dmatrix![0.02; 0.2];
/// let q = dmatrix![1.0, 0.0; 0.0, 1.0];
/// let r = dmatrix![0.1];
/// let sol = solve_dare(&a, &b, &q, &r, None).unwrap();
/// assert!(sol.residual < 1e-12 && sol.closed_loop_spectral_radius < 1.0);
/// ```
pub fn solve_dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
) -> Result<DareSolution, DareError> {
    let data = Data::validate(a, b, q, r, s)?;
    let n = data.a.nrows();
    check_stabilizable(&data.a, &data.b)?;
    check_unit_circle_observable(&data.abar, &data.qbar_sqrt)?;

    let (p0, mut iterations) = if fully_detectable(&data.abar, &data.qbar_sqrt)? {
        sda(&data.abar, &data.g, &data.qbar)?
    } else {
        // An unobservable mode outside the unit circle: the doubling iteration started from Q̄
        // would converge to a non-stabilizing solution (for Q̄ = 0 it stays at P = 0). Take a
        // stabilizing gain from the problem with Q̄ + δI instead, then run Hewer's Newton
        // iteration, which converges from any stabilizing gain to the stabilizing solution.
        let delta = data.qbar.norm().max(1.0);
        let shifted = &data.qbar + DMatrix::identity(n, n) * delta;
        let (p_shift, it_sda) = sda(&data.abar, &data.g, &shifted)?;
        let gain0 = riccati_gain(&data.a, &data.b, &data.r, data.s.as_ref(), &p_shift).ok_or_else(
            || {
                DareError::NoStabilizingSolution(
                    "no stabilizing initial gain could be computed".into(),
                )
            },
        )?;
        let (p, it_newton) = hewer(&data, gain0)?;
        (p, it_sda + it_newton)
    };
    let mut best = Candidate::evaluate(&data, p0).ok_or_else(|| {
        DareError::NoStabilizingSolution(
            "the iteration ended at a P for which R + BᵀPB is not positive definite".into(),
        )
    })?;

    // Newton (Kleinman/Hewer) refinement in correction form; kept only when it helps.
    for _ in 0..2 {
        if best.residual <= 4.0 * f64::EPSILON * (n as f64) || best.rho >= 1.0 {
            break;
        }
        let acl = &data.a + &data.b * &best.gain;
        let Some(delta) = solve_discrete_lyapunov(&acl, &best.res) else {
            break;
        };
        let Some(next) = Candidate::evaluate(&data, symmetric_part(&(&best.p + delta))) else {
            break;
        };
        iterations += 1;
        if next.residual < best.residual && next.rho < 1.0 {
            best = next;
        } else {
            break;
        }
    }

    if best.residual.is_nan() || best.residual > RESIDUAL_LIMIT {
        return Err(DareError::NoStabilizingSolution(format!(
            "the iteration did not converge (relative residual {:.3e} after {iterations} iterations)",
            best.residual
        )));
    }
    if best.rho.is_nan() || best.rho >= 1.0 {
        return Err(DareError::NoStabilizingSolution(format!(
            "the computed solution is not stabilizing (closed-loop spectral radius {:.12})",
            best.rho
        )));
    }
    Ok(DareSolution {
        p: best.p,
        gain: best.gain,
        residual: best.residual,
        closed_loop_spectral_radius: best.rho,
        iterations,
    })
}

/// The gain H = −(R + BᵀPB)⁻¹(BᵀPA + Sᵀ) for a given P, `None` when R + BᵀPB is not positive
/// definite or a result is not finite. Shapes must agree (A n×n, B n×m, R m×m, S n×m, P n×n);
/// `None` otherwise.
pub fn riccati_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    p: &DMatrix<f64>,
) -> Option<DMatrix<f64>> {
    let (n, m) = (a.nrows(), b.ncols());
    if a.ncols() != n || b.nrows() != n || r.shape() != (m, m) || p.shape() != (n, n) {
        return None;
    }
    let bt_p = b.transpose() * p;
    let sk = symmetric_part(&(r + &bt_p * b));
    let mut rhs = &bt_p * a;
    if let Some(s) = s {
        if s.shape() != (n, m) {
            return None;
        }
        rhs += s.transpose();
    }
    let chol = Cholesky::new(sk)?;
    let h = -chol.solve(&rhs);
    h.iter().all(|v| v.is_finite()).then_some(h)
}

/// The DARE residual Q + AᵀPA − (AᵀPB + S)(R + BᵀPB)⁻¹(BᵀPA + Sᵀ) − P, written with the gain H
/// of P as Q + AᵀPA + (AᵀPB + S)H − P. Shapes as in [`riccati_gain`]; `None` on a mismatch or
/// when R + BᵀPB is not positive definite.
pub fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    p: &DMatrix<f64>,
) -> Option<DMatrix<f64>> {
    let h = riccati_gain(a, b, r, s, p)?;
    if q.shape() != p.shape() {
        return None;
    }
    let at_p = a.transpose() * p;
    let mut cross = &at_p * b;
    if let Some(s) = s {
        cross += s;
    }
    Some(symmetric_part(&(q + &at_p * a + cross * h - p)))
}

/// Validated, symmetrized data and the derived quantities of the cross-term-free problem.
pub(crate) struct Data {
    pub(crate) a: DMatrix<f64>,
    pub(crate) b: DMatrix<f64>,
    pub(crate) q: DMatrix<f64>,
    pub(crate) r: DMatrix<f64>,
    pub(crate) s: Option<DMatrix<f64>>,
    /// Ā = A − BR⁻¹Sᵀ.
    pub(crate) abar: DMatrix<f64>,
    /// Q̄ = Q − SR⁻¹Sᵀ, projected on the PSD cone (tiny negative eigenvalues from rounding cut).
    pub(crate) qbar: DMatrix<f64>,
    /// Q̄^{1/2} (symmetric square root).
    pub(crate) qbar_sqrt: DMatrix<f64>,
    /// G = BR⁻¹Bᵀ.
    pub(crate) g: DMatrix<f64>,
    /// R⁻¹Sᵀ (m×n; zero without a cross term).
    pub(crate) rinv_st: DMatrix<f64>,
}

/// Relative tolerance for symmetry and semidefiniteness of the weights.
const WEIGHT_TOL: f64 = 1e-9;

impl Data {
    pub(crate) fn validate(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        q: &DMatrix<f64>,
        r: &DMatrix<f64>,
        s: Option<&DMatrix<f64>>,
    ) -> Result<Self, DareError> {
        let n = a.nrows();
        let m = b.ncols();
        let shape = |what: &str, got: (usize, usize), want: (usize, usize)| {
            if got == want {
                Ok(())
            } else {
                Err(DareError::Invalid(format!(
                    "{what}: expected {}×{}, got {}×{}",
                    want.0, want.1, got.0, got.1
                )))
            }
        };
        if n == 0 {
            return Err(DareError::Invalid(
                "A: expected at least one state, got 0×0".into(),
            ));
        }
        if m == 0 {
            return Err(DareError::Invalid(
                "B: expected at least one input column".into(),
            ));
        }
        shape("A", a.shape(), (n, n))?;
        shape("B", b.shape(), (n, m))?;
        shape("Q", q.shape(), (n, n))?;
        shape("R", r.shape(), (m, m))?;
        if let Some(s) = s {
            shape("S", s.shape(), (n, m))?;
        }
        let mats: [(&str, Option<&DMatrix<f64>>); 5] = [
            ("A", Some(a)),
            ("B", Some(b)),
            ("Q", Some(q)),
            ("R", Some(r)),
            ("S", s),
        ];
        for (what, mat) in mats {
            if let Some(mat) = mat {
                if let Some(idx) = mat.iter().position(|v| !v.is_finite()) {
                    return Err(DareError::Invalid(format!(
                        "{what}: entry ({}, {}) is not a finite number",
                        idx % mat.nrows(),
                        idx / mat.nrows()
                    )));
                }
            }
        }
        for (what, mat) in [("Q", q), ("R", r)] {
            let asym = (mat - mat.transpose()).amax();
            if asym > WEIGHT_TOL * mat.amax().max(f64::MIN_POSITIVE) {
                return Err(DareError::Invalid(format!(
                    "{what}: expected a symmetric matrix, the largest |{what} − {what}ᵀ| entry is {asym:.3e}"
                )));
            }
        }
        let q = symmetric_part(q);
        let r = symmetric_part(r);
        let r_eig = sym_eig(&r)
            .ok_or_else(|| DareError::Invalid("R: eigenvalue iteration failed".into()))?;
        let (r_min, r_max) = min_max(&r_eig.eigenvalues);
        if r_min.is_nan() || r_min <= (m as f64) * f64::EPSILON * r_max {
            return Err(DareError::Invalid(format!(
                "R: expected a positive definite matrix, smallest eigenvalue {r_min:.3e} (largest {r_max:.3e})"
            )));
        }
        let r_chol = Cholesky::new(r.clone()).ok_or_else(|| {
            DareError::Invalid("R: expected a positive definite matrix (Cholesky failed)".into())
        })?;
        let s_owned = s.cloned();
        let (abar, qbar_raw, rinv_st) = match &s_owned {
            Some(s) => {
                let rinv_st = r_chol.solve(&s.transpose());
                (
                    a - b * &rinv_st,
                    symmetric_part(&(&q - s * &rinv_st)),
                    rinv_st,
                )
            }
            None => (a.clone(), q.clone(), DMatrix::zeros(m, n)),
        };
        let q_eig = sym_eig(&qbar_raw)
            .ok_or_else(|| DareError::Invalid("Q − SR⁻¹Sᵀ: eigenvalue iteration failed".into()))?;
        let (q_min, q_max) = min_max(&q_eig.eigenvalues);
        let scale = q.norm().max(q_max.abs());
        if q_min < -WEIGHT_TOL * scale {
            let what = if s_owned.is_some() {
                "Q − SR⁻¹Sᵀ"
            } else {
                "Q"
            };
            return Err(DareError::Invalid(format!(
                "{what}: expected a positive semidefinite matrix, smallest eigenvalue {q_min:.3e}"
            )));
        }
        let clipped = q_eig.eigenvalues.map(|v| v.max(0.0));
        let vecs = &q_eig.eigenvectors;
        let qbar = symmetric_part(&(vecs * DMatrix::from_diagonal(&clipped) * vecs.transpose()));
        let qbar_sqrt = symmetric_part(
            &(vecs * DMatrix::from_diagonal(&clipped.map(f64::sqrt)) * vecs.transpose()),
        );
        let g = symmetric_part(&(b * r_chol.solve(&b.transpose())));
        Ok(Data {
            a: a.clone(),
            b: b.clone(),
            q,
            r,
            s: s_owned,
            abar,
            qbar,
            qbar_sqrt,
            g,
            rinv_st,
        })
    }
}

fn sym_eig(m: &DMatrix<f64>) -> Option<SymmetricEigen<f64, nalgebra::Dyn>> {
    SymmetricEigen::try_new(m.clone(), f64::EPSILON, 10_000 * m.nrows().max(1))
}

fn min_max(v: &nalgebra::DVector<f64>) -> (f64, f64) {
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        })
}

/// Relative tolerance of the PBH rank tests and of "on the unit circle": √ε.
fn pbh_tol() -> f64 {
    f64::EPSILON.sqrt()
}

/// Smallest singular value of a complex matrix (`None` if the SVD does not converge).
fn sigma_min(m: DMatrix<Complex<f64>>) -> Option<f64> {
    let iters = 10_000 * m.nrows().max(m.ncols()).max(1);
    let svd = nalgebra::SVD::try_new(m, false, false, f64::EPSILON, iters)?;
    Some(
        svd.singular_values
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min),
    )
}

fn to_complex(m: &DMatrix<f64>) -> DMatrix<Complex<f64>> {
    m.map(|v| Complex::new(v, 0.0))
}

/// A complex number for messages: `0.9`, `0.9+0.1i`.
pub(crate) fn fmt_complex(z: Complex<f64>) -> String {
    if z.im == 0.0 {
        format!("{:.6}", z.re)
    } else {
        format!("{:.6}{:+.6}i", z.re, z.im)
    }
}

/// PBH: rank [A − λI, B] = n for every eigenvalue with |λ| ≥ 1 (to the tolerance).
fn check_stabilizable(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<(), DareError> {
    match unreachable_mode(a, b)? {
        None => Ok(()),
        Some(mode) => Err(DareError::NotStabilizable(format!(
            "the mode λ = {} (|λ| = {:.6}) of A is not reachable from the input: \
             the smallest singular value of [A − λI, B] is {:.3e} (tolerance {:.3e})",
            fmt_complex(mode.lambda),
            mode.lambda.norm(),
            mode.sigma_min,
            mode.tolerance
        ))),
    }
}

/// A mode of A with |λ| ≥ 1 that the PBH test finds unreachable from B.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct UnreachableMode {
    /// The eigenvalue (the one with im ≥ 0 of a conjugate pair).
    pub lambda: Complex<f64>,
    /// The smallest singular value of [A − λI, B].
    pub sigma_min: f64,
    /// The tolerance it fell below (√ε relative to ‖[A, B]‖).
    pub tolerance: f64,
}

/// The first eigenvalue |λ| ≥ 1 of A (to the tolerance) with rank
/// [A − λI, B] < n, if any; on (Aᵀ, Cᵀ) the first undetectable mode of (C, A).
pub(crate) fn unreachable_mode(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
) -> Result<Option<UnreachableMode>, DareError> {
    let n = a.nrows();
    let m = b.ncols();
    let tol = pbh_tol();
    let ev = eigenvalues(a).ok_or_else(|| {
        DareError::NoStabilizingSolution("the eigenvalues of A could not be computed".into())
    })?;
    let scale = a.norm().hypot(b.norm()).max(f64::MIN_POSITIVE);
    let bc = to_complex(b);
    let ac = to_complex(a);
    for lam in ev
        .iter()
        .copied()
        .filter(|z| z.im >= 0.0 && z.norm() >= 1.0 - tol)
    {
        let mut mat = DMatrix::<Complex<f64>>::zeros(n, n + m);
        mat.view_mut((0, 0), (n, n)).copy_from(&ac);
        for i in 0..n {
            mat[(i, i)] -= lam;
        }
        mat.view_mut((0, n), (n, m)).copy_from(&bc);
        let smin = sigma_min(mat).ok_or_else(|| {
            DareError::NoStabilizingSolution("the SVD of the PBH matrix did not converge".into())
        })?;
        if smin <= tol * scale {
            return Ok(Some(UnreachableMode {
                lambda: lam,
                sigma_min: smin,
                tolerance: tol * scale,
            }));
        }
    }
    Ok(None)
}

/// PBH: rank [Ā − λI; Q̄^{1/2}] = n for every eigenvalue of Ā on the unit circle.
fn check_unit_circle_observable(
    abar: &DMatrix<f64>,
    qbar_sqrt: &DMatrix<f64>,
) -> Result<(), DareError> {
    let n = abar.nrows();
    let tol = pbh_tol();
    let ev = eigenvalues(abar).ok_or_else(|| {
        DareError::NoStabilizingSolution(
            "the eigenvalues of A − BR⁻¹Sᵀ could not be computed".into(),
        )
    })?;
    let scale = abar.norm().hypot(qbar_sqrt.norm()).max(f64::MIN_POSITIVE);
    let ac = to_complex(abar);
    let qc = to_complex(qbar_sqrt);
    for lam in ev
        .iter()
        .copied()
        .filter(|z| z.im >= 0.0 && (z.norm() - 1.0).abs() <= tol)
    {
        let mut mat = DMatrix::<Complex<f64>>::zeros(2 * n, n);
        mat.view_mut((0, 0), (n, n)).copy_from(&ac);
        for i in 0..n {
            mat[(i, i)] -= lam;
        }
        mat.view_mut((n, 0), (n, n)).copy_from(&qc);
        let smin = sigma_min(mat).ok_or_else(|| {
            DareError::NoStabilizingSolution("the SVD of the PBH matrix did not converge".into())
        })?;
        if smin <= tol * scale {
            return Err(DareError::NoStabilizingSolution(format!(
                "the mode λ = {} of A − BR⁻¹Sᵀ lies on the unit circle (|λ| = {:.9}) and is not \
                 observable through the state weight Q − SR⁻¹Sᵀ (smallest singular value of \
                 [A − λI; Q^(1/2)] is {smin:.3e}, tolerance {:.3e})",
                fmt_complex(lam),
                lam.norm(),
                tol * scale
            )));
        }
    }
    Ok(())
}

/// Whether (Q̄^{1/2}, Ā) is detectable: PBH rank [Ā − λI; Q̄^{1/2}] = n for every eigenvalue
/// |λ| ≥ 1 (the ones on the circle have already passed [`check_unit_circle_observable`]).
fn fully_detectable(abar: &DMatrix<f64>, qbar_sqrt: &DMatrix<f64>) -> Result<bool, DareError> {
    let n = abar.nrows();
    let tol = pbh_tol();
    let ev = eigenvalues(abar).ok_or_else(|| {
        DareError::NoStabilizingSolution(
            "the eigenvalues of A − BR⁻¹Sᵀ could not be computed".into(),
        )
    })?;
    let scale = abar.norm().hypot(qbar_sqrt.norm()).max(f64::MIN_POSITIVE);
    let ac = to_complex(abar);
    let qc = to_complex(qbar_sqrt);
    for lam in ev
        .iter()
        .copied()
        .filter(|z| z.im >= 0.0 && z.norm() >= 1.0 - tol)
    {
        let mut mat = DMatrix::<Complex<f64>>::zeros(2 * n, n);
        mat.view_mut((0, 0), (n, n)).copy_from(&ac);
        for i in 0..n {
            mat[(i, i)] -= lam;
        }
        mat.view_mut((n, 0), (n, n)).copy_from(&qc);
        match sigma_min(mat) {
            Some(smin) if smin > tol * scale => {}
            _ => return Ok(false),
        }
    }
    Ok(true)
}

/// Hewer's Newton iteration from a stabilizing gain H₀: P_j solves the Lyapunov equation
/// A_jᵀP_jA_j − P_j = −(Q + SH_j + H_jᵀSᵀ + H_jᵀRH_j), A_j = A + BH_j, and H_{j+1} is the
/// gain of P_j. Every iterate stays stabilizing; the convergence is quadratic near P.
fn hewer(data: &Data, gain0: DMatrix<f64>) -> Result<(DMatrix<f64>, usize), DareError> {
    let s = data.s.as_ref();
    let mut gain = gain0;
    let mut prev: Option<DMatrix<f64>> = None;
    let mut prev_change = f64::INFINITY;
    for it in 1..=SDA_MAX_ITER {
        let acl = &data.a + &data.b * &gain;
        let mut w = &data.q + gain.transpose() * &data.r * &gain;
        if let Some(s) = s {
            w += s * &gain + gain.transpose() * s.transpose();
        }
        let p = solve_discrete_lyapunov(&acl, &symmetric_part(&w)).ok_or_else(|| {
            DareError::NoStabilizingSolution(format!(
                "the Newton iteration broke down at step {it}"
            ))
        })?;
        gain = riccati_gain(&data.a, &data.b, &data.r, s, &p).ok_or_else(|| {
            DareError::NoStabilizingSolution(format!(
                "the Newton iteration broke down at step {it}"
            ))
        })?;
        if let Some(prev) = prev.as_ref() {
            let change = (&p - prev).norm() / p.norm().max(f64::MIN_POSITIVE);
            if change <= 8.0 * f64::EPSILON * (data.a.nrows() as f64)
                || (change < 1e-10 && change >= prev_change)
            {
                return Ok((p, it));
            }
            prev_change = change;
        }
        prev = Some(p);
    }
    Err(DareError::NoStabilizingSolution(format!(
        "the Newton iteration did not converge in {SDA_MAX_ITER} steps"
    )))
}

/// The SDA iteration from A₀ = Ā, G₀ = BR⁻¹Bᵀ, H₀; returns H_∞ and the number of steps.
fn sda(
    abar: &DMatrix<f64>,
    g: &DMatrix<f64>,
    h0: &DMatrix<f64>,
) -> Result<(DMatrix<f64>, usize), DareError> {
    let n = abar.nrows();
    let eye = DMatrix::<f64>::identity(n, n);
    let mut ak = abar.clone();
    let mut gk = g.clone();
    let mut hk = h0.clone();
    let mut prev_change = f64::INFINITY;
    for it in 1..=SDA_MAX_ITER {
        let w = &eye + &gk * &hk;
        let lu = w.lu();
        let (Some(wa), Some(wg)) = (lu.solve(&ak), lu.solve(&gk)) else {
            return Err(DareError::NoStabilizingSolution(format!(
                "the doubling iteration broke down at step {it} (singular I + GH)"
            )));
        };
        let a_next = &ak * &wa;
        let g_next = symmetric_part(&(&gk + &ak * &wg * ak.transpose()));
        let h_next = symmetric_part(&(&hk + ak.transpose() * &hk * &wa));
        let finite = |m: &DMatrix<f64>| m.iter().all(|v| v.is_finite() && v.abs() < 1e150);
        if !(finite(&a_next) && finite(&g_next) && finite(&h_next)) {
            return Err(DareError::NoStabilizingSolution(format!(
                "the doubling iteration diverged at step {it}"
            )));
        }
        let change = (&h_next - &hk).norm() / h_next.norm().max(f64::MIN_POSITIVE);
        ak = a_next;
        gk = g_next;
        hk = h_next;
        // Converged: the change is at rounding level, or it stopped decreasing once tiny
        // (rounding noise), or A_k has vanished (later steps change nothing).
        let ak_small = ak.norm() <= f64::EPSILON;
        if change <= 8.0 * f64::EPSILON * (n as f64)
            || ak_small
            || (change < 1e-10 && change >= prev_change)
        {
            return Ok((hk, it));
        }
        prev_change = change;
    }
    Err(DareError::NoStabilizingSolution(format!(
        "the doubling iteration did not converge in {SDA_MAX_ITER} steps \
         (a mode of the Hamiltonian pencil on or near the unit circle)"
    )))
}

/// A candidate P with its gain, residual and closed-loop spectral radius.
struct Candidate {
    p: DMatrix<f64>,
    gain: DMatrix<f64>,
    res: DMatrix<f64>,
    residual: f64,
    rho: f64,
}

impl Candidate {
    fn evaluate(data: &Data, p: DMatrix<f64>) -> Option<Self> {
        if !p.iter().all(|v| v.is_finite()) {
            return None;
        }
        let s = data.s.as_ref();
        let gain = riccati_gain(&data.a, &data.b, &data.r, s, &p)?;
        let res = dare_residual(&data.a, &data.b, &data.q, &data.r, s, &p)?;
        let residual = res.norm() / p.norm().max(1.0);
        let rho = spectral_radius(&(&data.a + &data.b * &gain))?;
        residual.is_finite().then_some(Candidate {
            p,
            gain,
            res,
            residual,
            rho,
        })
    }
}
