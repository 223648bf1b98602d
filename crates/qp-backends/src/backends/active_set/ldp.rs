//! The least-distance form of the QP, built once at setup.
//!
//! With `H = P (+ εI)` factored as `H = RᵀR` (R upper triangular) and
//! `v = R⁻ᵀ q`, the change of variables `w = R z + v` turns
//! `min ½zᵀHz + qᵀz` into `min ½‖w‖²` (up to a constant), and each row
//! `l_i ≤ a_i z ≤ u_i` into `d̂l_i ≤ m̂_i w ≤ d̂u_i` with
//!
//! ```text
//! s_i = ‖a_i R⁻¹‖,   m̂_i = a_i R⁻¹ / s_i,   d̂_i = (b_i − a_i z_u) / s_i,   z_u = −H⁻¹q,
//! ```
//!
//! so every row has unit norm. Rows with one entry `a z_j` (simple bounds)
//! store no row of their own: `m̂_i = sign(a)·(row j of R⁻¹)/‖row j of R⁻¹‖`,
//! read from the row-normalized `R̂⁻¹`. Rows with several entries keep a
//! dense row of `M̂ = S⁻¹ A R⁻¹`. Rows whose both sides are infinite are
//! free and ignored; rows whose entries are all zero are checked directly
//! (`l ≤ 0 ≤ u`).
//!
//! Only `q`, `l`, `u` change per solve: the per-solve work is `v = R⁻ᵀq`,
//! `z_u = −R⁻¹v` (two triangular products, `O(n²)`) and `d̂` from the sparse
//! rows of `A` (`O(nnz(A))`).

use faer::{Mat, Par, Side};

use super::kernels::Kernels;
use crate::error::SolverError;
use crate::qp::Qp;
use crate::rows::is_finite_bound;

/// How a constraint row enters the least-distance problem.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum RowRef {
    /// Both sides infinite: no constraint.
    Free,
    /// Every stored entry is zero: `l ≤ 0 ≤ u` is checked directly.
    Zero,
    /// One nonzero entry `a` on column `col`: `m̂ = sign(a)·R̂⁻¹[col, col..]`.
    Simple { col: usize, sign: f64 },
    /// Several entries: row `index` of the dense `M̂`.
    General { index: usize },
}

/// The least-distance data of one QP (see the module docs).
#[derive(Debug, Clone)]
pub(crate) struct Ldp {
    pub n: usize,
    pub m: usize,
    /// The proximal weight ε added to P (0 when P is positive definite).
    pub eps: f64,
    /// `R̂⁻¹`: row j of `R⁻¹` divided by its norm `rho[j]`, row-major n×n
    /// (the upper triangle `k ≥ j` is used).
    rinv: Vec<f64>,
    rho: Vec<f64>,
    /// Dense normalized rows `m̂_i` of the general rows, row-major.
    mhat: Vec<f64>,
    pub rows: Vec<RowRef>,
    /// The dense kernels.
    pub kern: Kernels,
    /// `s_i = ‖a_i R⁻¹‖` (1 for free and zero rows).
    pub scale: Vec<f64>,
    /// Rows of A in compressed sparse row form.
    a_ptr: Vec<usize>,
    a_col: Vec<usize>,
    a_val: Vec<f64>,
}

/// What the Cholesky factorization of P found.
pub(crate) enum Curvature {
    /// P is positive definite: `H = P`.
    Definite,
    /// P is singular (a pivot below the tolerance): `H = P + εI`.
    Singular,
}

impl Ldp {
    /// Factors `P (+ εI)` and builds the least-distance rows.
    ///
    /// Errors: [`SolverError::NonConvex`] when even `P + εI` has no Cholesky
    /// factor (a negative curvature beyond ε).
    pub fn build(
        qp: &Qp,
        pivot_tol: f64,
        prox_weight: f64,
    ) -> Result<(Self, Curvature), SolverError> {
        let (n, m) = (qp.n(), qp.m());
        let kern = Kernels::new();
        let mut h = Mat::<f64>::zeros(n, n);
        let p = qp.p();
        for j in 0..n {
            for k in p.colptr[j]..p.colptr[j + 1] {
                let i = p.rowval[k];
                h[(i, j)] += p.nzval[k];
                if i != j {
                    h[(j, i)] += p.nzval[k];
                }
            }
        }
        let dmax = (0..n).fold(0.0f64, |acc, j| acc.max(h[(j, j)].abs()));
        let definite = if dmax > 0.0 {
            cholesky_checked(&h, pivot_tol * dmax)
        } else {
            None
        };
        let (l, curvature, eps) = match definite {
            Some(l) => (l, Curvature::Definite, 0.0),
            None => {
                let eps = prox_weight * if dmax > 0.0 { dmax } else { 1.0 };
                for j in 0..n {
                    h[(j, j)] += eps;
                }
                match cholesky_checked(&h, 0.0) {
                    Some(l) => (l, Curvature::Singular, eps),
                    None => return Err(SolverError::NonConvex),
                }
            }
        };
        // X = L⁻¹: column j of X is row j of R⁻¹ = L⁻ᵀ.
        let mut x = Mat::<f64>::identity(n, n);
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            l.as_ref(),
            x.as_mut(),
            Par::Seq,
        );
        let mut rinv = vec![0.0; n * n];
        let mut rho = vec![0.0; n];
        for j in 0..n {
            let row = &mut rinv[j * n..(j + 1) * n];
            for k in j..n {
                row[k] = x[(k, j)];
            }
            let nrm = kern.dot(row, row).sqrt();
            rho[j] = nrm;
            row.iter_mut().for_each(|v| *v /= nrm);
        }

        // Rows of A (CSR), classified.
        let a = qp.a();
        let mut count = vec![0usize; m + 1];
        for &i in &a.rowval {
            count[i + 1] += 1;
        }
        for i in 0..m {
            count[i + 1] += count[i];
        }
        let a_ptr = count.clone();
        let mut next = count;
        let mut a_col = vec![0usize; a.nnz()];
        let mut a_val = vec![0.0; a.nnz()];
        for j in 0..n {
            for k in a.colptr[j]..a.colptr[j + 1] {
                let i = a.rowval[k];
                a_col[next[i]] = j;
                a_val[next[i]] = a.nzval[k];
                next[i] += 1;
            }
        }
        let (lo, hi) = (qp.l(), qp.u());
        let mut rows = Vec::with_capacity(m);
        let mut scale = vec![1.0; m];
        let mut general: Vec<usize> = Vec::new();
        for i in 0..m {
            let entries = a_ptr[i]..a_ptr[i + 1];
            let nonzero: Vec<usize> = entries.filter(|&k| a_val[k] != 0.0).collect();
            let kind = if !is_finite_bound(lo[i]) && !is_finite_bound(hi[i]) {
                RowRef::Free
            } else if nonzero.is_empty() {
                RowRef::Zero
            } else if nonzero.len() == 1 {
                let (col, val) = (a_col[nonzero[0]], a_val[nonzero[0]]);
                scale[i] = val.abs() * rho[col];
                RowRef::Simple {
                    col,
                    sign: val.signum(),
                }
            } else {
                general.push(i);
                RowRef::General {
                    index: general.len() - 1,
                }
            };
            rows.push(kind);
        }
        // M̂ᵀ = L⁻¹ Aᵀ for the general rows, then normalized.
        let mg = general.len();
        let mut mt = Mat::<f64>::zeros(n, mg);
        for (g, &i) in general.iter().enumerate() {
            for k in a_ptr[i]..a_ptr[i + 1] {
                mt[(a_col[k], g)] += a_val[k];
            }
        }
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            l.as_ref(),
            mt.as_mut(),
            Par::Seq,
        );
        let mut mhat = vec![0.0; mg * n];
        for (g, &i) in general.iter().enumerate() {
            let row = &mut mhat[g * n..(g + 1) * n];
            for k in 0..n {
                row[k] = mt[(k, g)];
            }
            let nrm = kern.dot(row, row).sqrt();
            if nrm > 0.0 && nrm.is_finite() {
                row.iter_mut().for_each(|v| *v /= nrm);
                scale[i] = nrm;
            } else {
                // Entries that cancel exactly in A R⁻¹ cannot happen for a
                // nonzero row of a nonsingular transform; guard anyway.
                rows[i] = RowRef::Zero;
            }
        }
        if scale.iter().chain(&rho).any(|v| !v.is_finite()) {
            return Err(SolverError::Numerical(
                "active-set: the least-distance transform of P is not finite".into(),
            ));
        }
        Ok((
            Self {
                n,
                m,
                eps,
                rinv,
                rho,
                mhat,
                rows,
                kern,
                scale,
                a_ptr,
                a_col,
                a_val,
            },
            curvature,
        ))
    }

    /// The normalized vector of a constrained row: the slice it lives in,
    /// the column its first stored entry stands for, and its sign.
    #[inline]
    fn vector(&self, i: usize) -> (&[f64], usize, f64) {
        let n = self.n;
        match self.rows[i] {
            RowRef::Simple { col, sign } => (&self.rinv[col * n + col..(col + 1) * n], col, sign),
            RowRef::General { index } => (&self.mhat[index * n..(index + 1) * n], 0, 1.0),
            RowRef::Free | RowRef::Zero => (&[], n, 0.0),
        }
    }

    /// `m̂_i · m̂_k`.
    #[inline]
    pub fn row_dot(&self, i: usize, k: usize) -> f64 {
        let (a, oa, sa) = self.vector(i);
        let (b, ob, sb) = self.vector(k);
        let start = oa.max(ob);
        if start >= self.n {
            return 0.0;
        }
        sa * sb * self.kern.dot(&a[start - oa..], &b[start - ob..])
    }

    /// `m̂_i · x` (x of length n).
    #[inline]
    pub fn row_dot_vec(&self, i: usize, x: &[f64]) -> f64 {
        let (a, oa, sa) = self.vector(i);
        if oa >= self.n {
            return 0.0;
        }
        sa * self.kern.dot(a, &x[oa..])
    }

    /// `x ← x + α m̂_i`.
    #[inline]
    pub fn row_axpy(&self, i: usize, alpha: f64, x: &mut [f64]) {
        let (a, oa, sa) = self.vector(i);
        if oa >= self.n {
            return;
        }
        self.kern.axpy(alpha * sa, a, &mut x[oa..]);
    }

    /// `m̂_i · w` for every row into `out` (0 for free and zero rows):
    /// the general rows by dense dot products, the simple ones through
    /// `R̂⁻¹ w` (computed only for the columns that carry a simple bound,
    /// once each).
    pub fn all_row_values(&self, w: &[f64], rw: &mut [f64], out: &mut [f64]) {
        let n = self.n;
        rw.iter_mut().for_each(|v| *v = f64::NAN);
        for i in 0..self.m {
            out[i] = match self.rows[i] {
                RowRef::Simple { col, sign } => {
                    if rw[col].is_nan() {
                        rw[col] = self
                            .kern
                            .dot(&self.rinv[col * n + col..(col + 1) * n], &w[col..]);
                    }
                    sign * rw[col]
                }
                RowRef::General { index } => {
                    self.kern.dot(&self.mhat[index * n..(index + 1) * n], w)
                }
                RowRef::Free | RowRef::Zero => 0.0,
            };
        }
    }

    /// `out = R⁻ᵀ x` (x, out of length n).
    pub fn rinv_t_mul(&self, x: &[f64], out: &mut [f64]) {
        let n = self.n;
        out.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..n {
            let c = x[j] * self.rho[j];
            if c != 0.0 {
                self.kern
                    .axpy(c, &self.rinv[j * n + j..(j + 1) * n], &mut out[j..]);
            }
        }
    }

    /// `out = R⁻¹ x`.
    pub fn rinv_mul(&self, x: &[f64], out: &mut [f64]) {
        let n = self.n;
        for j in 0..n {
            out[j] = self.rho[j] * self.kern.dot(&self.rinv[j * n + j..(j + 1) * n], &x[j..]);
        }
    }

    /// `a_i · z` with the original row of A.
    #[inline]
    pub fn a_row_dot(&self, i: usize, z: &[f64]) -> f64 {
        let mut acc = 0.0;
        for k in self.a_ptr[i]..self.a_ptr[i + 1] {
            acc += self.a_val[k] * z[self.a_col[k]];
        }
        acc
    }

    /// `x ← x + α a_iᵀ`.
    #[inline]
    pub fn a_row_axpy(&self, i: usize, alpha: f64, x: &mut [f64]) {
        for k in self.a_ptr[i]..self.a_ptr[i + 1] {
            x[self.a_col[k]] += alpha * self.a_val[k];
        }
    }
}

/// The lower Cholesky factor of `h`, or `None` when a pivot is not above
/// `min_pivot` (or the factorization fails).
fn cholesky_checked(h: &Mat<f64>, min_pivot: f64) -> Option<Mat<f64>> {
    let n = h.nrows();
    let llt = h.as_ref().llt(Side::Lower).ok()?;
    let l = llt.L().to_owned();
    for j in 0..n {
        let piv = l[(j, j)] * l[(j, j)];
        if piv.is_nan() || piv <= min_pivot || !piv.is_finite() {
            return None;
        }
    }
    Some(l)
}
