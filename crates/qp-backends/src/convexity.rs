//! The definiteness test of a symmetric matrix: is P positive semidefinite
//! (a convex QP), is a weight positive definite? One test for the whole
//! engine: [`Qp::check_solvable`](crate::Qp::check_solvable) runs it on P
//! at every backend's setup, and `mpc-qp` runs it on the MPC weights Q, R, P.
//!
//! # The test
//! For the symmetric matrix W (given by its upper triangle), scaled to
//! `W' = W / max|W_ij|`, with ρ = max_i Σ_j |W'_ij| (the Gershgorin bound,
//! ≥ λ_max(W')) and a relative tolerance τ:
//!
//! * semidefinite: the sparse Cholesky factorization (faer, AMD ordering)
//!   of `W' + τρ·I` exists, i.e. λ_min(W) ≥ −τ·ρ·max|W_ij| (up to rounding);
//! * definite: the factorization of `W' − τρ·I` exists, i.e.
//!   λ_min(W) > τ·ρ·max|W_ij|.
//!
//! The decision is the factorization alone. When it fails, the evidence is
//! the clearest of: a diagonal entry below the tolerance, a negative 2×2
//! principal minor on a zero diagonal entry, the variable of the first
//! non-positive pivot; for matrices of at most [`EIGEN_EVIDENCE_MAX`] rows
//! the smallest eigenvalue is computed (dense) as well.
//!
//! Two tolerances: [`WEIGHT_TOL`] (10⁻¹²) for weights written by hand or
//! computed (the MPC Q, R, P), and [`QP_CONVEXITY_TOL`] (10⁻⁵) for the P of
//! a QP read from a file: such data are often written with 6 significant
//! digits (`%g`), whose rounding alone moves eigenvalues by about 10⁻⁶·ρ —
//! the Maros–Meszaros `VALUES` problem, convex before rounding, has
//! λ_min = −1.2·10⁻⁶·λ_max as written. A nonconvex QP (the issue this test
//! exists for) has eigenvalues of the size of the data below zero.
//!
//! Cost: one sparse LLᵀ of the pattern of W (what a backend's setup spends
//! on its KKT system anyway): O(n) for a diagonal W, about n³/3 flops for a
//! dense one, with faer's blocked kernels; the scratch is freed on return.
//!
//! ```
//! use qp_backends::convexity::{check_definiteness, Definiteness, WEIGHT_TOL};
//! use qp_backends::CscMatrix;
//! // [[1, 2], [2, 1]] has the eigenvalue −1
//! let w = CscMatrix::from_triplets("W", 2, 2, &[0, 0, 1], &[0, 1, 1], &[1.0, 2.0, 1.0])?;
//! let err = check_definiteness(&w, Definiteness::Semidefinite, WEIGHT_TOL).unwrap_err();
//! assert!(err.to_string().contains("smallest eigenvalue is -1.000000e0"), "{err}");
//! let psd = CscMatrix::from_triplets("W", 2, 2, &[0, 0, 1], &[0, 1, 1], &[1.0, 1.0, 1.0])?;
//! assert!(check_definiteness(&psd, Definiteness::Semidefinite, WEIGHT_TOL).is_ok());
//! assert!(check_definiteness(&psd, Definiteness::Definite, WEIGHT_TOL).is_err());
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::fmt;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltError;
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Mat, Par, Side};

use crate::csc::CscMatrix;

/// The relative tolerance τ for weights (see the module docs): large
/// enough to cover the rounding of the factorization of a singular PSD
/// matrix of any size the engine takes.
pub const WEIGHT_TOL: f64 = 1e-12;

/// The relative tolerance τ for the P of a QP (see the module docs).
pub const QP_CONVEXITY_TOL: f64 = 1e-5;

/// Matrices of at most this many rows get their smallest eigenvalue
/// computed (dense) as evidence when the test fails.
pub const EIGEN_EVIDENCE_MAX: usize = 64;

/// Which definiteness is required.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Definiteness {
    /// Positive semidefinite (a convex QP's P, the weights Q and P).
    Semidefinite,
    /// Positive definite (the input weight R).
    Definite,
}

/// Why a matrix is not (semi)definite: the evidence, in words.
#[derive(Debug, Clone, PartialEq)]
pub struct DefinitenessFailure {
    /// What was required.
    pub required: Definiteness,
    /// The variable (row) where the evidence sits.
    pub index: usize,
    /// The evidence (a negative diagonal entry, a negative 2×2 minor, a
    /// non-positive pivot, with the smallest eigenvalue for small matrices).
    pub evidence: String,
}

impl fmt::Display for DefinitenessFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = match self.required {
            Definiteness::Semidefinite => "positive semidefinite",
            Definiteness::Definite => "positive definite",
        };
        write!(f, "expected a {what} matrix, but {}", self.evidence)
    }
}

impl std::error::Error for DefinitenessFailure {}

/// Tests the symmetric matrix whose upper triangle is `upper` (entries
/// below the diagonal are ignored, duplicates summed) for `required` with
/// the relative tolerance `tol` ([`WEIGHT_TOL`], [`QP_CONVEXITY_TOL`]); see
/// the module docs. A non-square or non-finite matrix fails.
pub fn check_definiteness(
    upper: &CscMatrix,
    required: Definiteness,
    tol: f64,
) -> Result<(), DefinitenessFailure> {
    let n = upper.ncols;
    let fail = |index: usize, evidence: String| DefinitenessFailure {
        required,
        index,
        evidence,
    };
    if upper.nrows != n {
        return Err(fail(
            0,
            format!("it is {}×{}, not square", upper.nrows, upper.ncols),
        ));
    }
    // Clean upper-triangular columns: sorted rows, duplicates summed, the
    // diagonal always stored (the shift lands there).
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    let mut diag = vec![0.0; n];
    let mut column: Vec<(usize, f64)> = Vec::new();
    colptr.push(0);
    for j in 0..n {
        column.clear();
        for k in upper.colptr[j]..upper.colptr[j + 1] {
            let (i, v) = (upper.rowval[k], upper.nzval[k]);
            if !v.is_finite() {
                return Err(fail(i, format!("entry ({i}, {j}) is {v}")));
            }
            if i <= j {
                column.push((i, v));
            }
        }
        column.sort_unstable_by_key(|&(i, _)| i);
        let start = rowval.len();
        for &(i, v) in &column {
            if rowval.len() > start && rowval[rowval.len() - 1] == i {
                let last = nzval.len() - 1;
                nzval[last] += v;
            } else {
                rowval.push(i);
                nzval.push(v);
            }
        }
        if rowval.len() == start || rowval[rowval.len() - 1] != j {
            rowval.push(j);
            nzval.push(0.0);
        }
        diag[j] = nzval[nzval.len() - 1];
        colptr.push(rowval.len());
    }

    // Scale, Gershgorin bound, shift.
    let scale = nzval.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    if scale == 0.0 {
        return match required {
            Definiteness::Semidefinite => Ok(()),
            Definiteness::Definite if n == 0 => Ok(()),
            Definiteness::Definite => Err(fail(0, "it is the zero matrix".into())),
        };
    }
    let mut row_sum = vec![0.0_f64; n];
    for j in 0..n {
        for k in colptr[j]..colptr[j + 1] {
            let (i, a) = (rowval[k], (nzval[k] / scale).abs());
            row_sum[i] += a;
            if i != j {
                row_sum[j] += a;
            }
        }
    }
    let rho = row_sum.iter().fold(1.0_f64, |a, &b| a.max(b));
    let delta = tol * rho;
    let shift = match required {
        Definiteness::Semidefinite => delta,
        Definiteness::Definite => -delta,
    };
    let mut vals: Vec<f64> = nzval.iter().map(|v| v / scale).collect();
    for j in 0..n {
        let k = colptr[j + 1] - 1; // the diagonal, last in its column
        vals[k] += shift;
    }
    let pivot = match sparse_llt(n, colptr.clone(), rowval.clone(), &vals) {
        Ok(()) => return Ok(()),
        Err(pivot) => pivot,
    };

    // The evidence.
    let limit = delta * scale;
    let bad_diag = diag.iter().enumerate().find(|&(_, &d)| match required {
        Definiteness::Semidefinite => d < -limit,
        Definiteness::Definite => d <= limit,
    });
    let (index, mut evidence) = if let Some((j, &d)) = bad_diag {
        (j, format!("its diagonal entry ({j}, {j}) is {d:e}"))
    } else if let Some((i, j, v)) = zero_diag_minor(&colptr, &rowval, &nzval, &diag, limit) {
        let z = if diag[i].abs() <= limit { i } else { j };
        (
            z,
            format!(
                "its diagonal entry ({z}, {z}) is {:e} while entry ({i}, {j}) is {v:e}: the 2×2 \
                 principal minor on rows {i}, {j} is {:e}",
                diag[z],
                diag[i] * diag[j] - v * v
            ),
        )
    } else {
        let sign = match required {
            Definiteness::Semidefinite => "+",
            Definiteness::Definite => "−",
        };
        let what = format!("the Cholesky factorization of W/max|W| {sign} {delta:.1e}·I");
        match pivot {
            Some(var) => (
                var,
                format!("{what} meets a non-positive pivot at row {var}"),
            ),
            None => (0, format!("{what} could not be computed")),
        }
    };
    if n <= EIGEN_EVIDENCE_MAX {
        if let Some(lmin) = smallest_eigenvalue(upper) {
            evidence = format!("its smallest eigenvalue is {lmin:.6e} ({evidence})");
        }
    }
    Err(fail(index, evidence))
}

/// An off-diagonal entry (i, j, v) with v ≠ 0 whose row or column has a
/// diagonal entry within `limit` of zero.
fn zero_diag_minor(
    colptr: &[usize],
    rowval: &[usize],
    nzval: &[f64],
    diag: &[f64],
    limit: f64,
) -> Option<(usize, usize, f64)> {
    for j in 0..diag.len() {
        for k in colptr[j]..colptr[j + 1] {
            let (i, v) = (rowval[k], nzval[k]);
            if i != j && v.abs() > limit && (diag[i].abs() <= limit || diag[j].abs() <= limit) {
                return Some((i, j, v));
            }
        }
    }
    None
}

/// Factors the upper-triangular pattern `(colptr, rowval)` with values
/// `vals`: `Ok` when LLᵀ exists, otherwise the original variable of the
/// first non-positive pivot (`None` when faer could not run).
fn sparse_llt(
    n: usize,
    colptr: Vec<usize>,
    rowval: Vec<usize>,
    vals: &[f64],
) -> Result<(), Option<usize>> {
    if n == 0 {
        return Ok(());
    }
    let pattern = SymbolicSparseColMat::new_checked(n, n, colptr, None, rowval);
    let symbolic = factorize_symbolic_cholesky(
        pattern.as_ref(),
        Side::Upper,
        SymmetricOrdering::Amd,
        CholeskySymbolicParams::default(),
    )
    .map_err(|_| None)?;
    let par = Par::Seq;
    let req = symbolic.factorize_numeric_llt_scratch::<f64>(par, Default::default());
    let mut mem = MemBuffer::try_new(req).map_err(|_| None)?;
    let mut l_values = Vec::new();
    l_values
        .try_reserve_exact(symbolic.len_val())
        .map_err(|_| None)?;
    l_values.resize(symbolic.len_val(), 0.0);
    let mat = SparseColMatRef::new(pattern.as_ref(), vals);
    let result = symbolic.factorize_numeric_llt(
        &mut l_values,
        mat,
        Side::Upper,
        LltRegularization::default(),
        par,
        MemStack::new(&mut mem),
        Default::default(),
    );
    match result {
        Ok(_) => Ok(()),
        Err(LltError::NonPositivePivot { index }) => {
            let var = symbolic
                .perm()
                .map_or(index, |p| p.arrays().0.get(index).copied().unwrap_or(index));
            Err(Some(var))
        }
    }
}

/// λ_min of the symmetric matrix of `upper` (dense; small matrices only).
fn smallest_eigenvalue(upper: &CscMatrix) -> Option<f64> {
    let n = upper.ncols;
    let mut dense = Mat::<f64>::zeros(n, n);
    for (i, j, v) in upper.triplets() {
        if i <= j {
            dense[(i, j)] += v;
            if i != j {
                dense[(j, i)] += v;
            }
        }
    }
    let eig = dense.self_adjoint_eigenvalues(Side::Lower).ok()?;
    eig.into_iter().reduce(f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn upper(n: usize, entries: &[(usize, usize, f64)]) -> CscMatrix {
        let (r, c, v): (Vec<_>, Vec<_>, Vec<_>) = entries
            .iter()
            .map(|&(i, j, v)| (i.min(j), i.max(j), v))
            .fold((vec![], vec![], vec![]), |mut acc, (i, j, v)| {
                acc.0.push(i);
                acc.1.push(j);
                acc.2.push(v);
                acc
            });
        CscMatrix::from_triplets("W", n, n, &r, &c, &v).unwrap()
    }

    #[test]
    fn diagonal_and_minor_evidence() {
        let w = upper(3, &[(0, 0, 1.0), (1, 1, -1e-3), (2, 2, 1.0)]);
        let e = check_definiteness(&w, Definiteness::Semidefinite, WEIGHT_TOL).unwrap_err();
        assert_eq!(e.index, 1);
        assert!(e.evidence.contains("diagonal entry (1, 1) is -1e-3"), "{e}");
        let w = upper(2, &[(0, 0, 1.0), (0, 1, 1e-3)]);
        let e = check_definiteness(&w, Definiteness::Semidefinite, WEIGHT_TOL).unwrap_err();
        assert!(e.evidence.contains("2×2 principal minor"), "{e}");
        assert!(check_definiteness(&upper(2, &[]), Definiteness::Semidefinite, WEIGHT_TOL).is_ok());
        assert!(check_definiteness(&upper(2, &[]), Definiteness::Definite, WEIGHT_TOL).is_err());
    }

    #[test]
    fn badly_scaled_psd_matrices_pass_and_a_negative_pivot_is_found() {
        // diag(1e8, 1e-8) coupled at the edge of semidefiniteness: [[a, √(ab)], [√(ab), b]]
        let (a, b) = (1e8_f64, 1e-8_f64);
        let w = upper(2, &[(0, 0, a), (0, 1, (a * b).sqrt()), (1, 1, b)]);
        assert!(check_definiteness(&w, Definiteness::Semidefinite, WEIGHT_TOL).is_ok());
        assert!(check_definiteness(&w, Definiteness::Definite, WEIGHT_TOL).is_err());
        // a large indefinite matrix: a path Laplacian minus 1e-3·I on one variable
        let n = 500;
        let mut e = Vec::new();
        for i in 0..n {
            e.push((i, i, if i == 0 || i == n - 1 { 1.0 } else { 2.0 }));
            if i + 1 < n {
                e.push((i, i + 1, -1.0));
            }
        }
        let lap = upper(n, &e);
        assert!(check_definiteness(&lap, Definiteness::Semidefinite, WEIGHT_TOL).is_ok());
        e[0].2 -= 1e-3;
        let bad = upper(n, &e);
        let err = check_definiteness(&bad, Definiteness::Semidefinite, WEIGHT_TOL).unwrap_err();
        assert!(err.evidence.contains("non-positive pivot"), "{err}");
    }

    #[test]
    fn the_two_tolerances() {
        // [[1, 1], [1, 1]] − 1e-6·I: λ_min = −1e-6, within the QP tolerance
        // (rounded data), not within the weight tolerance
        let w = upper(2, &[(0, 0, 1.0 - 1e-6), (0, 1, 1.0), (1, 1, 1.0 - 1e-6)]);
        assert!(check_definiteness(&w, Definiteness::Semidefinite, QP_CONVEXITY_TOL).is_ok());
        let e = check_definiteness(&w, Definiteness::Semidefinite, WEIGHT_TOL).unwrap_err();
        assert!(e.evidence.contains("smallest eigenvalue is -1.0000"), "{e}");
        // an indefinite P by a margin of the data's size fails both
        let w = upper(2, &[(0, 0, 1.0), (0, 1, 1.1), (1, 1, 1.0)]);
        assert!(check_definiteness(&w, Definiteness::Semidefinite, QP_CONVEXITY_TOL).is_err());
    }

    #[test]
    fn a_large_diagonal_matrix_is_tested_without_dense_work() {
        let n = 1 << 20;
        let idx: Vec<usize> = (0..n).collect();
        let w = CscMatrix::from_triplets("W", n, n, &idx, &idx, &vec![2.0; n]).unwrap();
        assert!(check_definiteness(&w, Definiteness::Definite, WEIGHT_TOL).is_ok());
        let mut vals = vec![2.0; n];
        vals[n / 2] = -2.0;
        let w = CscMatrix::from_triplets("W", n, n, &idx, &idx, &vals).unwrap();
        let e = check_definiteness(&w, Definiteness::Semidefinite, WEIGHT_TOL).unwrap_err();
        assert_eq!(e.index, n / 2);
    }
}
