//! The split of the rows of `l ≤ Az ≤ u` into the box V and the penalized
//! rows, the projection onto V, and the multipliers of the box rows.
//!
//! A row with exactly one stored entry `a·z_j` is a simple bound on z_j
//! (`l/a ≤ z_j ≤ u/a`, sides swapped when a < 0); the tightest of them on
//! each side makes the box `lo ≤ z ≤ hi`. A row with no stored entry is
//! `l ≤ 0 ≤ u`, true or infeasible. A free row (both sides infinite) is
//! dropped. Every other row is *penalized*. The classification follows the
//! pattern of A, frozen at setup; the box follows the values of A, l, u and
//! is recomputed after every update.

use crate::qp::Qp;
use crate::rows::is_finite_bound;

/// "No row".
pub(crate) const NONE: usize = usize::MAX;

/// The row split and the box it makes.
#[derive(Debug, Clone)]
pub(crate) struct RowSplit {
    /// Per row: the storage index in A of its single entry, or [`NONE`].
    single_k: Vec<usize>,
    /// Per row: the column of its single entry, or [`NONE`].
    single_col: Vec<usize>,
    /// Per row: the row has no stored entry.
    empty: Vec<bool>,
    /// Per row: two or more stored entries, so the row enters through the
    /// penalty (or the multiplier ascent); frozen with the pattern.
    pub(crate) penalized: Vec<bool>,
    /// Number of penalized rows with a finite side (recomputed with the
    /// bounds): zero means the method is smooth.
    pub(crate) n_penalized: usize,
    /// The box.
    pub(crate) lo: Vec<f64>,
    /// The box.
    pub(crate) hi: Vec<f64>,
    /// The row defining `lo_j` and `hi_j` ([`NONE`] when infinite).
    lo_row: Vec<usize>,
    hi_row: Vec<usize>,
    /// The box or an empty row is infeasible (a sound certificate).
    pub(crate) infeasible: bool,
}

impl RowSplit {
    /// Classifies the rows of `qp` and builds the box.
    pub(crate) fn new(qp: &Qp) -> Self {
        let (n, m) = (qp.n(), qp.m());
        let a = qp.a();
        let mut count = vec![0usize; m];
        let mut single_k = vec![NONE; m];
        let mut single_col = vec![NONE; m];
        for j in 0..n {
            for k in a.colptr[j]..a.colptr[j + 1] {
                let i = a.rowval[k];
                count[i] += 1;
                single_k[i] = k;
                single_col[i] = j;
            }
        }
        let mut penalized = vec![false; m];
        let mut empty = vec![false; m];
        for i in 0..m {
            if count[i] != 1 {
                single_k[i] = NONE;
                single_col[i] = NONE;
            }
            empty[i] = count[i] == 0;
            penalized[i] = count[i] >= 2;
        }
        let mut split = Self {
            single_k,
            single_col,
            empty,
            penalized,
            n_penalized: 0,
            lo: vec![f64::NEG_INFINITY; n],
            hi: vec![f64::INFINITY; n],
            lo_row: vec![NONE; n],
            hi_row: vec![NONE; n],
            infeasible: false,
        };
        split.rebuild_box(qp);
        split
    }

    /// Recomputes the box from the current values of A, l and u
    /// (allocation-free).
    pub(crate) fn rebuild_box(&mut self, qp: &Qp) {
        let (l, u, av) = (qp.l(), qp.u(), &qp.a().nzval);
        self.lo.iter_mut().for_each(|v| *v = f64::NEG_INFINITY);
        self.hi.iter_mut().for_each(|v| *v = f64::INFINITY);
        self.lo_row.iter_mut().for_each(|v| *v = NONE);
        self.hi_row.iter_mut().for_each(|v| *v = NONE);
        self.infeasible = false;
        self.n_penalized = 0;
        for i in 0..l.len() {
            // Absent sides (the infinity rule of `crate::rows`) bound nothing.
            let li = if is_finite_bound(l[i]) {
                l[i]
            } else {
                f64::NEG_INFINITY
            };
            let ui = if is_finite_bound(u[i]) {
                u[i]
            } else {
                f64::INFINITY
            };
            if self.penalized[i] && (li.is_finite() || ui.is_finite()) {
                self.n_penalized += 1;
            }
            if self.empty[i] || (self.single_k[i] != NONE && av[self.single_k[i]] == 0.0) {
                if l[i] > 0.0 || u[i] < 0.0 {
                    self.infeasible = true;
                }
                continue;
            }
            if self.single_k[i] == NONE {
                continue;
            }
            let (a, j) = (av[self.single_k[i]], self.single_col[i]);
            let (lo_i, hi_i) = if a > 0.0 {
                (li / a, ui / a)
            } else {
                (ui / a, li / a)
            };
            if lo_i > self.lo[j] {
                self.lo[j] = lo_i;
                self.lo_row[j] = i;
            }
            if hi_i < self.hi[j] {
                self.hi[j] = hi_i;
                self.hi_row[j] = i;
            }
        }
        for j in 0..self.lo.len() {
            if self.lo[j] > self.hi[j] {
                // Two equality rows that agree up to rounding meet in the middle.
                let scale = 1.0f64.max(self.lo[j].abs()).max(self.hi[j].abs());
                if self.lo[j] - self.hi[j] <= 1e-12 * scale {
                    let mid = 0.5 * (self.lo[j] + self.hi[j]);
                    self.lo[j] = mid;
                    self.hi[j] = mid;
                } else {
                    self.infeasible = true;
                }
            }
        }
    }

    /// The projection onto V: clamps `z` into the box.
    pub(crate) fn project(&self, z: &mut [f64]) {
        for j in 0..z.len() {
            z[j] = clamp(z[j], self.lo[j], self.hi[j]);
        }
    }

    /// The Euclidean diameter of V, `None` when a side is infinite.
    pub(crate) fn diameter(&self) -> Option<f64> {
        let mut d2 = 0.0;
        for j in 0..self.lo.len() {
            let w = self.hi[j] - self.lo[j];
            if !w.is_finite() {
                return None;
            }
            d2 += w * w;
        }
        Some(d2.sqrt())
    }

    /// `min_{w ∈ V} gᵀ(w − z)` (≤ 0 for z ∈ V); `None` when it is −∞.
    pub(crate) fn linear_min(&self, g: &[f64], z: &[f64]) -> Option<f64> {
        let mut s = 0.0;
        for j in 0..g.len() {
            if g[j] > 0.0 {
                s += g[j] * (self.lo[j] - z[j]);
            } else if g[j] < 0.0 {
                s += g[j] * (self.hi[j] - z[j]);
            }
        }
        s.is_finite().then_some(s)
    }

    /// Fills the multipliers of the box rows in `y` from `r`, the gradient of
    /// the Lagrangian without them (`Pz + q + A_penᵀ y_pen`): for each z_j
    /// the row defining the bound that `−r_j` pushes against gets
    /// `y = −r_j / a`, every other box row gets 0. The sign is the one of
    /// OSQP's convention by construction; whether the bound is active shows
    /// in the complementarity residual.
    pub(crate) fn box_multipliers(&self, qp: &Qp, r: &[f64], y: &mut [f64]) {
        let av = &qp.a().nzval;
        for i in 0..y.len() {
            if !self.penalized[i] {
                y[i] = 0.0;
            }
        }
        for j in 0..r.len() {
            let row = if r[j] < 0.0 {
                self.hi_row[j]
            } else if r[j] > 0.0 {
                self.lo_row[j]
            } else {
                NONE
            };
            if row != NONE {
                y[row] = -r[j] / av[self.single_k[row]];
            }
        }
    }
}

/// `x` clamped into `[lo, hi]` (infinite sides allowed).
pub(crate) fn clamp(x: f64, lo: f64, hi: f64) -> f64 {
    if x < lo {
        lo
    } else if x > hi {
        hi
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::csc::CscMatrix;

    /// Rows: 0: 2·z0 ≤ 4; 1: −z0 ≤ 1 (z0 ≥ −1); 2: z0 + z1 = 1; 3: z1 ∈ [0, 3]; 4: 0 ∈ [−1, 1].
    fn qp() -> Qp {
        let p = CscMatrix::identity(2);
        let a = CscMatrix::from_triplets(
            "A",
            5,
            2,
            &[0, 1, 2, 2, 3],
            &[0, 0, 0, 1, 1],
            &[2.0, -1.0, 1.0, 1.0, 1.0],
        )
        .unwrap();
        let inf = f64::INFINITY;
        Qp::new(
            p,
            vec![0.0; 2],
            0.0,
            a,
            vec![-inf, -inf, 1.0, 0.0, -1.0],
            vec![4.0, 1.0, 1.0, 3.0, 1.0],
        )
        .unwrap()
    }

    #[test]
    fn box_and_penalized_rows() {
        let qp = qp();
        let s = RowSplit::new(&qp);
        assert_eq!(s.penalized, vec![false, false, true, false, false]);
        assert_eq!(s.n_penalized, 1);
        assert_eq!(
            (s.lo.clone(), s.hi.clone()),
            (vec![-1.0, 0.0], vec![2.0, 3.0])
        );
        assert!(!s.infeasible);
        assert!((s.diameter().unwrap() - (9.0f64 + 9.0).sqrt()).abs() < 1e-15);
        let mut z = [5.0, -2.0];
        s.project(&mut z);
        assert_eq!(z, [2.0, 0.0]);
        // Projection is idempotent.
        let z2 = z;
        s.project(&mut z);
        assert_eq!(z, z2);
        // min over the box of (1, −1)ᵀ(w − z) at z = (0, 0): w = (−1, 3).
        assert_eq!(s.linear_min(&[1.0, -1.0], &[0.0, 0.0]), Some(-4.0));
    }

    #[test]
    fn box_multipliers_follow_the_sign_convention() {
        let qp = qp();
        let s = RowSplit::new(&qp);
        let mut y = [9.0; 5];
        // r0 < 0 pushes z0 up against 2·z0 ≤ 4: y0 = −r0 / 2 > 0.
        // r1 > 0 pushes z1 down against z1 ≥ 0 (row 3, a = 1): y3 = −r1 < 0.
        s.box_multipliers(&qp, &[-2.0, 3.0], &mut y);
        assert_eq!(y, [1.0, 0.0, 9.0, -3.0, 0.0]);
        // r0 > 0 pushes against z0 ≥ −1, i.e. −z0 ≤ 1 (upper side, a = −1): y1 = r0 > 0.
        s.box_multipliers(&qp, &[0.5, 0.0], &mut y);
        assert_eq!(y, [0.0, 0.5, 9.0, 0.0, 0.0]);
    }

    #[test]
    fn infeasible_box_is_detected() {
        let mut qp = qp();
        let (l, u) = qp.bounds_mut();
        l[3] = 4.0;
        u[3] = 5.0; // z1 ∈ [4, 5]
        u[0] = 0.5; // z0 ≤ 0.25
        let mut s = RowSplit::new(&qp);
        assert!(!s.infeasible, "z1 in [4, 5] alone is feasible");
        qp.bounds_mut().1[1] = -3.0; // z0 ≥ 3 but z0 ≤ 0.25
        s.rebuild_box(&qp);
        assert!(s.infeasible);
        let mut qp = self::tests::qp();
        qp.bounds_mut().0[4] = 0.5; // the empty row: 0 ∈ [0.5, 1] is false
        let s = RowSplit::new(&qp);
        assert!(s.infeasible);
    }
}
