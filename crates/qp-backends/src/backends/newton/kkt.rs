//! The reduced KKT system of both Newton backends and its LDLᵀ solvers.
//!
//! Every Newton step of both methods solves one quasi-definite system
//!
//! ```text
//! [ P + ρI      Aₖᵀ          ] [dz]   [r₁]
//! [ Aₖ       −(Eₖ + δI)      ] [dy] = [r₂]
//! ```
//!
//! where `Aₖ` holds the rows of A that are not free (an equality row has
//! `E_i = 0`, an inequality row `E_i = 1/W_i` with `W_i` the sum of the
//! barrier or primal–dual weights of its finite sides), `ρ` and `δ` are small
//! static regularizations (so the matrix is quasi-definite and factors with
//! any symmetric ordering) and the factorization also carries faer's dynamic
//! regularization (a pivot of the wrong sign or smaller than `ε` is replaced
//! by `±Δ`). A few steps of iterative refinement against the unregularized
//! matrix recover the accuracy lost to both.
//!
//! # Dense or sparse
//! The matrix is assembled once as an upper-triangular CSC pattern; only the
//! diagonal of the `Eₖ` block changes per iteration (and P or A values on
//! updates). The factorization is chosen at setup:
//! * **dense** (faer's dense LDLᵀ on an `N × N` buffer, `N = n + mₖ`) when
//!   `N ≤ 64`, or when `N ≤ 600` and the symbolic sparse factor would hold at
//!   least 30 % of the entries of a dense triangle;
//! * **sparse** otherwise: faer's sparse LDLᵀ (AMD ordering, simplicial or
//!   supernodal as faer decides), symbolic factorization once at setup,
//!   numeric factorization per iteration.
//!
//! All scratch memory (faer's `MemBuffer`, the dense matrix, the refinement
//! vectors) is sized at setup; [`Kkt::factor`] and [`Kkt::solve`] allocate
//! nothing.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LdltRef, SymbolicCholesky,
    SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, Mat, MatMut, Par, Side};

use crate::csc::CscMatrix;
use crate::error::SolverError;

/// Marks "no entry".
pub(crate) const NONE: usize = usize::MAX;

/// Static regularization of the primal block.
const RHO: f64 = 1e-8;
/// Static regularization of the constraint block.
const DELTA: f64 = 1e-8;
/// Dynamic regularization threshold and replacement.
const DYN_EPS: f64 = 1e-13;
const DYN_DELTA: f64 = 1e-7;
/// Iterative refinement: at most this many steps, stop below this relative residual.
const REFINE_STEPS: usize = 6;
const REFINE_TOL: f64 = 1e-13;

/// Which factorization the solver uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KktMethod {
    /// Dense LDLᵀ on an `N × N` buffer.
    Dense,
    /// Sparse LDLᵀ with a fill-reducing ordering.
    Sparse,
}

enum Factor {
    Sparse {
        symbolic: Box<SymbolicCholesky<usize>>,
        l_values: Vec<f64>,
    },
    Dense {
        mat: Mat<f64>,
    },
}

/// The assembled KKT matrix with its factorization and scratch.
pub(crate) struct Kkt {
    n: usize,
    dim: usize,
    pattern: SymbolicSparseColMat<usize>,
    /// Stored values of the upper triangle (regularized).
    vals: Vec<f64>,
    /// For each stored entry of P: its position in `vals`.
    p_map: Vec<usize>,
    /// For each stored entry of A: its position in `vals` (NONE for a free row).
    a_map: Vec<usize>,
    /// Position of each diagonal entry in `vals`.
    diag: Vec<usize>,
    /// P's diagonal (scaled), zero where P has none.
    p_diag: Vec<f64>,
    /// Signed static regularization on the diagonal.
    reg: Vec<f64>,
    signs: Vec<i8>,
    factor: Factor,
    mem: MemBuffer,
    rhs: Vec<f64>,
    res: Vec<f64>,
    corr: Vec<f64>,
    /// Dynamic regularizations in the last factorization.
    pub dyn_count: usize,
}

impl Kkt {
    /// Assembles the pattern from P (upper triangle) and the kept rows of A
    /// (`krow[i]` is the KKT row of A's row `i`, or NONE), then chooses and
    /// prepares the factorization. `force` overrides the automatic choice.
    pub fn new(
        p: &CscMatrix,
        a: &CscMatrix,
        krow: &[usize],
        nk: usize,
        force: Option<KktMethod>,
    ) -> Result<Self, SolverError> {
        let n = p.ncols;
        let dim = n + nk;
        // Rows of A, as (column, entry index) lists, sorted by column.
        let mut row_start = vec![0usize; nk + 1];
        for &i in &a.rowval {
            if krow[i] != NONE {
                row_start[krow[i] + 1] += 1;
            }
        }
        for r in 0..nk {
            row_start[r + 1] += row_start[r];
        }
        let mut next = row_start.clone();
        let mut row_entries = vec![(0usize, 0usize); row_start[nk]];
        for j in 0..n {
            for k in a.colptr[j]..a.colptr[j + 1] {
                let r = krow[a.rowval[k]];
                if r != NONE {
                    row_entries[next[r]] = (j, k);
                    next[r] += 1;
                }
            }
        }
        let mut colptr = Vec::with_capacity(dim + 1);
        let mut rowval = Vec::with_capacity(p.nnz() + n + row_entries.len() + nk);
        let mut p_map = vec![NONE; p.nnz()];
        let mut a_map = vec![NONE; a.nnz()];
        let mut diag = vec![NONE; dim];
        colptr.push(0);
        for j in 0..n {
            for k in p.colptr[j]..p.colptr[j + 1] {
                let i = p.rowval[k];
                p_map[k] = rowval.len();
                if i == j {
                    diag[j] = rowval.len();
                }
                rowval.push(i);
            }
            if diag[j] == NONE {
                diag[j] = rowval.len();
                rowval.push(j);
            }
            colptr.push(rowval.len());
        }
        for r in 0..nk {
            for &(j, k) in &row_entries[row_start[r]..row_start[r + 1]] {
                a_map[k] = rowval.len();
                rowval.push(j);
            }
            diag[n + r] = rowval.len();
            rowval.push(n + r);
            colptr.push(rowval.len());
        }
        let nnz = rowval.len();
        let pattern = SymbolicSparseColMat::new_checked(dim, dim, colptr, None, rowval);
        let mut reg = vec![RHO; dim];
        let mut signs = vec![1i8; dim];
        for r in 0..nk {
            reg[n + r] = -DELTA;
            signs[n + r] = -1;
        }
        let symbolic = factorize_symbolic_cholesky(
            pattern.as_ref(),
            Side::Upper,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| SolverError::Numerical(format!("symbolic factorization failed: {e:?}")))?;
        let dense_entries = dim * (dim + 1) / 2;
        let method = force.unwrap_or(
            if dim <= 64 || (dim <= 600 && symbolic.len_val() * 10 >= dense_entries * 3) {
                KktMethod::Dense
            } else {
                KktMethod::Sparse
            },
        );
        let par = Par::Seq;
        let (factor, req) = match method {
            KktMethod::Sparse => {
                let req = StackReq::any_of(&[
                    symbolic.factorize_numeric_ldlt_scratch::<f64>(par, Default::default()),
                    symbolic.solve_in_place_scratch::<f64>(1, par),
                ]);
                let l_values = vec![0.0; symbolic.len_val()];
                (
                    Factor::Sparse {
                        symbolic: Box::new(symbolic),
                        l_values,
                    },
                    req,
                )
            }
            KktMethod::Dense => {
                let req = StackReq::any_of(&[
                    faer::linalg::cholesky::ldlt::factor::cholesky_in_place_scratch::<f64>(
                        dim,
                        par,
                        Default::default(),
                    ),
                    faer::linalg::cholesky::ldlt::solve::solve_in_place_scratch::<f64>(dim, 1, par),
                ]);
                (
                    Factor::Dense {
                        mat: Mat::zeros(dim, dim),
                    },
                    req,
                )
            }
        };
        let mem = MemBuffer::try_new(req)
            .map_err(|_| SolverError::Numerical("out of memory for the KKT scratch".into()))?;
        Ok(Self {
            n,
            dim,
            pattern,
            vals: vec![0.0; nnz],
            p_map,
            a_map,
            diag,
            p_diag: vec![0.0; n],
            reg,
            signs,
            factor,
            mem,
            rhs: vec![0.0; dim],
            res: vec![0.0; dim],
            corr: vec![0.0; dim],
            dyn_count: 0,
        })
    }

    /// Which factorization was chosen.
    pub fn method(&self) -> KktMethod {
        match self.factor {
            Factor::Dense { .. } => KktMethod::Dense,
            Factor::Sparse { .. } => KktMethod::Sparse,
        }
    }

    /// Size `N = n + mₖ` of the system.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Writes the (scaled) values of P into the matrix.
    pub fn set_p(&mut self, p: &CscMatrix, pv: &[f64]) {
        self.p_diag.iter_mut().for_each(|x| *x = 0.0);
        for j in 0..p.ncols {
            self.vals[self.diag[j]] = 0.0;
        }
        for j in 0..p.ncols {
            for k in p.colptr[j]..p.colptr[j + 1] {
                self.vals[self.p_map[k]] = pv[k];
                if p.rowval[k] == j {
                    self.p_diag[j] = pv[k];
                }
            }
        }
        for j in 0..self.n {
            self.vals[self.diag[j]] = self.p_diag[j] + self.reg[j];
        }
    }

    /// Writes the (scaled) values of A into the matrix.
    pub fn set_a(&mut self, av: &[f64]) {
        for (k, &pos) in self.a_map.iter().enumerate() {
            if pos != NONE {
                self.vals[pos] = av[k];
            }
        }
    }

    /// Sets the constraint block's diagonal to `−(E_r + δ)` (E_r ≥ 0).
    pub fn set_e(&mut self, e: &[f64]) {
        for (r, &er) in e.iter().enumerate() {
            let j = self.n + r;
            self.vals[self.diag[j]] = -er + self.reg[j];
        }
    }

    /// Numeric factorization of the current values.
    pub fn factor(&mut self) -> Result<(), SolverError> {
        let stack = MemStack::new(&mut self.mem);
        let regularization = LdltRegularization {
            dynamic_regularization_signs: Some(&self.signs),
            dynamic_regularization_delta: DYN_DELTA,
            dynamic_regularization_epsilon: DYN_EPS,
        };
        if self.vals.iter().any(|v| !v.is_finite()) {
            return Err(SolverError::Numerical(
                "non-finite entry in the KKT matrix".into(),
            ));
        }
        match &mut self.factor {
            Factor::Sparse { symbolic, l_values } => {
                let mat = SparseColMatRef::new(self.pattern.as_ref(), &self.vals);
                symbolic
                    .factorize_numeric_ldlt(
                        l_values,
                        mat,
                        Side::Upper,
                        regularization,
                        Par::Seq,
                        stack,
                        Default::default(),
                    )
                    .map_err(|e| SolverError::Numerical(format!("sparse LDLᵀ failed: {e:?}")))?;
                self.dyn_count = 0;
            }
            Factor::Dense { mat } => {
                mat.fill(0.0);
                let cp = self.pattern.col_ptr();
                let ri = self.pattern.row_idx();
                for j in 0..self.dim {
                    for k in cp[j]..cp[j + 1] {
                        // Lower triangle: (j, i) for the stored upper entry (i, j).
                        mat[(j, ri[k])] = self.vals[k];
                    }
                }
                let info = faer::linalg::cholesky::ldlt::factor::cholesky_in_place(
                    mat.as_mut(),
                    regularization,
                    Par::Seq,
                    stack,
                    Default::default(),
                )
                .map_err(|e| SolverError::Numerical(format!("dense LDLᵀ failed: {e:?}")))?;
                self.dyn_count = info.dynamic_regularization_count;
            }
        }
        Ok(())
    }

    fn solve_factored(&mut self, x: &mut [f64]) {
        let stack = MemStack::new(&mut self.mem);
        let rhs = MatMut::from_column_major_slice_mut(x, self.dim, 1);
        match &self.factor {
            Factor::Sparse { symbolic, l_values } => {
                LdltRef::new(symbolic, l_values).solve_in_place_with_conj(
                    Conj::No,
                    rhs,
                    Par::Seq,
                    stack,
                );
            }
            Factor::Dense { mat } => {
                faer::linalg::cholesky::ldlt::solve::solve_in_place_with_conj(
                    mat.as_ref(),
                    mat.as_ref().diagonal(),
                    Conj::No,
                    rhs,
                    Par::Seq,
                    stack,
                );
            }
        }
    }

    /// `out = b − K x` with K the unregularized matrix.
    pub fn residual(&self, x: &[f64], b: &[f64], out: &mut [f64]) {
        out.copy_from_slice(b);
        let cp = self.pattern.col_ptr();
        let ri = self.pattern.row_idx();
        for j in 0..self.dim {
            for k in cp[j]..cp[j + 1] {
                let i = ri[k];
                let v = self.vals[k];
                out[i] -= v * x[j];
                if i != j {
                    out[j] -= v * x[i];
                }
            }
            out[j] += self.reg[j] * x[j];
        }
    }

    /// Solves `K x = b` in place (b in, x out) with iterative refinement
    /// against the unregularized matrix. Returns the final relative residual.
    pub fn solve(&mut self, x: &mut [f64]) -> f64 {
        self.solve_to(x, REFINE_TOL)
    }

    /// [`Kkt::solve`], refining until the relative residual is at most
    /// `refine_tol` (0: until a step stops helping), at most
    /// `REFINE_STEPS` steps.
    pub fn solve_to(&mut self, x: &mut [f64], refine_tol: f64) -> f64 {
        let mut rhs = std::mem::take(&mut self.rhs);
        let mut res = std::mem::take(&mut self.res);
        rhs.copy_from_slice(x);
        let bnorm = rhs.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        self.solve_factored(x);
        let mut rel = f64::INFINITY;
        for step in 0..=REFINE_STEPS {
            self.residual(x, &rhs, &mut res);
            let rnorm = res.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            let new_rel = rnorm / (1.0 + bnorm);
            if step > 0 && (new_rel.is_nan() || new_rel >= rel) {
                // The correction did not help (a nearly singular system):
                // undo it and keep the previous solution.
                for (xi, ci) in x.iter_mut().zip(&self.corr) {
                    *xi -= ci;
                }
                break;
            }
            rel = new_rel;
            if rel <= refine_tol || step == REFINE_STEPS {
                break;
            }
            self.solve_factored(&mut res);
            self.corr.copy_from_slice(&res);
            for (xi, ri) in x.iter_mut().zip(&res) {
                *xi += ri;
            }
        }
        self.rhs = rhs;
        self.res = res;
        rel
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(method: KktMethod) {
        // P = [[4, 1], [1, 2]], A = [[1, 1], [1, 0]], E = (0, 0.5).
        let p =
            CscMatrix::from_triplets("P", 2, 2, &[0, 0, 1], &[0, 1, 1], &[4.0, 1.0, 2.0]).unwrap();
        let a =
            CscMatrix::from_triplets("A", 2, 2, &[0, 0, 1], &[0, 1, 0], &[1.0, 1.0, 1.0]).unwrap();
        let mut kkt = Kkt::new(&p, &a, &[0, 1], 2, Some(method)).unwrap();
        assert_eq!(kkt.method(), method);
        kkt.set_p(&p, &p.nzval);
        kkt.set_a(&a.nzval);
        kkt.set_e(&[0.0, 0.5]);
        kkt.factor().unwrap();
        let x_true = [1.0, -2.0, 0.5, 3.0];
        // K x_true
        let k = [
            [4.0, 1.0, 1.0, 1.0],
            [1.0, 2.0, 1.0, 0.0],
            [1.0, 1.0, 0.0, 0.0],
            [1.0, 0.0, 0.0, -0.5],
        ];
        let mut b: Vec<f64> = k
            .iter()
            .map(|row| row.iter().zip(&x_true).map(|(a, b)| a * b).sum())
            .collect();
        let rel = kkt.solve(&mut b);
        assert!(rel < 1e-12, "{rel}");
        for (x, t) in b.iter().zip(&x_true) {
            assert!((x - t).abs() < 1e-10, "{b:?}");
        }
    }

    #[test]
    fn dense_and_sparse_solve_a_quasi_definite_system() {
        check(KktMethod::Dense);
        check(KktMethod::Sparse);
    }
}
