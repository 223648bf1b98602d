//! Compressed sparse column matrices: the storage every backend receives.
//!
//! Columns are stored one after another: the entries of column `j` are
//! `rowval[colptr[j]..colptr[j + 1]]` / `nzval[..]`, with row indices strictly
//! increasing inside a column. The pattern (colptr, rowval) is what a backend
//! freezes at setup; later updates change `nzval` only.

use crate::error::QpError;

/// A sparse matrix in compressed sparse column form, f64 values.
#[derive(Debug, Clone, PartialEq)]
pub struct CscMatrix {
    /// Number of rows.
    pub nrows: usize,
    /// Number of columns.
    pub ncols: usize,
    /// Column pointers, length `ncols + 1`, nondecreasing, `colptr[0] = 0`.
    pub colptr: Vec<usize>,
    /// Row index of each stored entry, strictly increasing within a column.
    pub rowval: Vec<usize>,
    /// Value of each stored entry.
    pub nzval: Vec<f64>,
}

impl CscMatrix {
    /// An `nrows × ncols` matrix with no stored entries.
    pub fn zeros(nrows: usize, ncols: usize) -> Self {
        Self {
            nrows,
            ncols,
            colptr: vec![0; ncols + 1],
            rowval: Vec::new(),
            nzval: Vec::new(),
        }
    }

    /// The `n × n` identity.
    pub fn identity(n: usize) -> Self {
        Self {
            nrows: n,
            ncols: n,
            colptr: (0..=n).collect(),
            rowval: (0..n).collect(),
            nzval: vec![1.0; n],
        }
    }

    /// Builds a matrix from (row, col, value) triplets; duplicates are summed.
    ///
    /// Explicit zeros are kept (they belong to the pattern, so later value
    /// updates may make them nonzero). `what` names the matrix in errors.
    pub fn from_triplets(
        what: &'static str,
        nrows: usize,
        ncols: usize,
        rows: &[usize],
        cols: &[usize],
        vals: &[f64],
    ) -> Result<Self, QpError> {
        if rows.len() != cols.len() || rows.len() != vals.len() {
            return Err(QpError::InvalidMatrix {
                what,
                reason: format!(
                    "triplet arrays have different lengths (rows {}, cols {}, vals {})",
                    rows.len(),
                    cols.len(),
                    vals.len()
                ),
            });
        }
        let mut order: Vec<usize> = (0..rows.len()).collect();
        for (k, (&i, &j)) in rows.iter().zip(cols).enumerate() {
            if i >= nrows || j >= ncols {
                return Err(QpError::InvalidMatrix {
                    what,
                    reason: format!("entry {k} at ({i}, {j}) is outside the {nrows}×{ncols} shape"),
                });
            }
            if !vals[k].is_finite() {
                return Err(QpError::NonFinite { what, index: k });
            }
        }
        order.sort_by_key(|&k| (cols[k], rows[k]));
        let mut colptr = vec![0usize; ncols + 1];
        let mut rowval: Vec<usize> = Vec::with_capacity(rows.len());
        let mut nzval: Vec<f64> = Vec::with_capacity(rows.len());
        let mut last: Option<(usize, usize)> = None;
        for &k in &order {
            let key = (cols[k], rows[k]);
            if last == Some(key) {
                *nzval.last_mut().expect("an entry was pushed") += vals[k];
            } else {
                rowval.push(rows[k]);
                nzval.push(vals[k]);
                colptr[cols[k] + 1] += 1;
                last = Some(key);
            }
        }
        for j in 0..ncols {
            colptr[j + 1] += colptr[j];
        }
        Ok(Self {
            nrows,
            ncols,
            colptr,
            rowval,
            nzval,
        })
    }

    /// Builds a matrix from a dense row-major slice, storing the entries whose
    /// magnitude is nonzero (or every entry when `keep_zeros`).
    pub fn from_dense_row_major(
        nrows: usize,
        ncols: usize,
        data: &[f64],
        keep_zeros: bool,
    ) -> Self {
        assert_eq!(data.len(), nrows * ncols, "dense data has the wrong length");
        let mut colptr = Vec::with_capacity(ncols + 1);
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        colptr.push(0);
        for j in 0..ncols {
            for i in 0..nrows {
                let v = data[i * ncols + j];
                if keep_zeros || v != 0.0 {
                    rowval.push(i);
                    nzval.push(v);
                }
            }
            colptr.push(rowval.len());
        }
        Self {
            nrows,
            ncols,
            colptr,
            rowval,
            nzval,
        }
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.nzval.len()
    }

    /// Checks the structural invariants (shapes, sorted unique rows, finite values).
    pub fn check(&self, what: &'static str) -> Result<(), QpError> {
        let bad = |reason: String| Err(QpError::InvalidMatrix { what, reason });
        if self.colptr.len() != self.ncols + 1 || self.colptr[0] != 0 {
            return bad(format!(
                "colptr must have length ncols + 1 = {} and start at 0",
                self.ncols + 1
            ));
        }
        if *self.colptr.last().unwrap_or(&0) != self.rowval.len()
            || self.rowval.len() != self.nzval.len()
        {
            return bad("colptr, rowval and nzval lengths disagree".into());
        }
        for j in 0..self.ncols {
            let (s, e) = (self.colptr[j], self.colptr[j + 1]);
            if s > e {
                return bad(format!("colptr decreases at column {j}"));
            }
            for k in s..e {
                if self.rowval[k] >= self.nrows {
                    return bad(format!(
                        "row index {} out of range in column {j}",
                        self.rowval[k]
                    ));
                }
                if k > s && self.rowval[k] <= self.rowval[k - 1] {
                    return bad(format!("row indices not strictly increasing in column {j}"));
                }
            }
        }
        if let Some(index) = self.nzval.iter().position(|v| !v.is_finite()) {
            return Err(QpError::NonFinite { what, index });
        }
        Ok(())
    }

    /// True when every stored entry is on or above the diagonal.
    pub fn is_upper_triangular(&self) -> bool {
        (0..self.ncols).all(|j| {
            self.rowval[self.colptr[j]..self.colptr[j + 1]]
                .iter()
                .all(|&i| i <= j)
        })
    }

    /// Same pattern (shape, colptr, rowval) as `other`.
    pub fn same_pattern(&self, other: &CscMatrix) -> bool {
        self.nrows == other.nrows
            && self.ncols == other.ncols
            && self.colptr == other.colptr
            && self.rowval == other.rowval
    }

    /// `y += A x`.
    pub fn mul_add(&self, x: &[f64], y: &mut [f64]) {
        debug_assert_eq!(x.len(), self.ncols);
        debug_assert_eq!(y.len(), self.nrows);
        for (j, &xj) in x.iter().enumerate().take(self.ncols) {
            if xj == 0.0 {
                continue;
            }
            let (a, b) = (self.colptr[j], self.colptr[j + 1]);
            for (&i, &v) in self.rowval[a..b].iter().zip(&self.nzval[a..b]) {
                y[i] += v * xj;
            }
        }
    }

    /// `y += Aᵀ x`.
    pub fn tr_mul_add(&self, x: &[f64], y: &mut [f64]) {
        debug_assert_eq!(x.len(), self.nrows);
        debug_assert_eq!(y.len(), self.ncols);
        for (j, yj) in y.iter_mut().enumerate().take(self.ncols) {
            let (a, b) = (self.colptr[j], self.colptr[j + 1]);
            let mut acc = 0.0;
            for (&i, &v) in self.rowval[a..b].iter().zip(&self.nzval[a..b]) {
                acc += v * x[i];
            }
            *yj += acc;
        }
    }

    /// [`CscMatrix::tr_mul_add`], returning `‖Aᵀx‖∞` (of the product
    /// alone, before it is added to y).
    pub(crate) fn tr_mul_add_max(&self, x: &[f64], y: &mut [f64]) -> f64 {
        debug_assert_eq!(x.len(), self.nrows);
        debug_assert_eq!(y.len(), self.ncols);
        let mut max = 0.0f64;
        for (j, yj) in y.iter_mut().enumerate().take(self.ncols) {
            let (a, b) = (self.colptr[j], self.colptr[j + 1]);
            let mut acc = 0.0;
            for (&i, &v) in self.rowval[a..b].iter().zip(&self.nzval[a..b]) {
                acc += v * x[i];
            }
            max = max.max(acc.abs());
            *yj += acc;
        }
        max
    }

    /// `y += S x` where `self` holds the upper triangle of a symmetric `S`.
    pub fn sym_upper_mul_add(&self, x: &[f64], y: &mut [f64]) {
        debug_assert_eq!(self.nrows, self.ncols);
        for j in 0..self.ncols {
            let (a, b) = (self.colptr[j], self.colptr[j + 1]);
            let xj = x[j];
            // Column j of the upper triangle is also row j: its products
            // with x accumulate in a register.
            let mut acc = 0.0;
            for (&i, &v) in self.rowval[a..b].iter().zip(&self.nzval[a..b]) {
                if i == j {
                    acc += v * xj;
                } else {
                    y[i] += v * xj;
                    acc += v * x[i];
                }
            }
            y[j] += acc;
        }
    }

    /// The entries as (row, col, value) triplets in storage order.
    pub fn triplets(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        (0..self.ncols).flat_map(move |j| {
            (self.colptr[j]..self.colptr[j + 1]).map(move |k| (self.rowval[k], j, self.nzval[k]))
        })
    }

    /// The matrix as a dense row-major vector (for small problems and tests).
    pub fn to_dense_row_major(&self) -> Vec<f64> {
        let mut d = vec![0.0; self.nrows * self.ncols];
        for (i, j, v) in self.triplets() {
            d[i * self.ncols + j] += v;
        }
        d
    }

    /// The transpose, as a new CSC matrix.
    pub fn transpose(&self) -> CscMatrix {
        let mut colptr = vec![0usize; self.nrows + 1];
        for &i in &self.rowval {
            colptr[i + 1] += 1;
        }
        for i in 0..self.nrows {
            colptr[i + 1] += colptr[i];
        }
        let mut next = colptr.clone();
        let mut rowval = vec![0usize; self.nnz()];
        let mut nzval = vec![0.0; self.nnz()];
        for j in 0..self.ncols {
            for k in self.colptr[j]..self.colptr[j + 1] {
                let i = self.rowval[k];
                let dst = next[i];
                rowval[dst] = j;
                nzval[dst] = self.nzval[k];
                next[i] += 1;
            }
        }
        CscMatrix {
            nrows: self.ncols,
            ncols: self.nrows,
            colptr,
            rowval,
            nzval,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triplets_sum_duplicates_and_sort() {
        let a = CscMatrix::from_triplets(
            "A",
            2,
            2,
            &[1, 0, 1, 0],
            &[0, 1, 0, 0],
            &[1.0, 2.0, 3.0, 4.0],
        )
        .unwrap();
        assert_eq!(a.colptr, vec![0, 2, 3]);
        assert_eq!(a.rowval, vec![0, 1, 0]);
        assert_eq!(a.nzval, vec![4.0, 4.0, 2.0]);
        a.check("A").unwrap();
    }

    #[test]
    fn out_of_range_and_nan_are_errors() {
        assert!(CscMatrix::from_triplets("A", 2, 2, &[2], &[0], &[1.0]).is_err());
        assert!(CscMatrix::from_triplets("A", 2, 2, &[0], &[0], &[f64::NAN]).is_err());
        assert!(CscMatrix::from_triplets("A", 2, 2, &[0, 1], &[0], &[1.0]).is_err());
    }

    #[test]
    fn products_match_dense() {
        let a = CscMatrix::from_triplets(
            "A",
            2,
            3,
            &[0, 1, 1, 0],
            &[0, 0, 2, 1],
            &[1.0, 2.0, 3.0, 4.0],
        )
        .unwrap();
        let x = [1.0, -1.0, 2.0];
        let mut y = [0.0; 2];
        a.mul_add(&x, &mut y);
        assert_eq!(y, [1.0 - 4.0, 2.0 + 6.0]);
        let mut w = [0.0; 3];
        a.tr_mul_add(&[1.0, 1.0], &mut w);
        assert_eq!(w, [3.0, 4.0, 3.0]);
        let at = a.transpose();
        assert_eq!(at.transpose(), a);
        let s =
            CscMatrix::from_triplets("P", 2, 2, &[0, 0, 1], &[0, 1, 1], &[4.0, 1.0, 2.0]).unwrap();
        let mut sy = [0.0; 2];
        s.sym_upper_mul_add(&[1.0, 2.0], &mut sy);
        assert_eq!(sy, [6.0, 5.0]);
    }
}
