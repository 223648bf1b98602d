//! The classification of the rows of `l ≤ Az ≤ u` every backend shares, and
//! the one rule of infinity it rests on.
//!
//! # The infinity rule
//! A bound side is **absent** (infinite) iff its magnitude is at least
//! [`INFINITE_BOUND`] = 10²⁰; `±∞` is the usual way to write one. Every
//! backend, the residuals of [`Qp::residuals_with`] and the row
//! classification below follow this rule, and [`Qp::validate`] refuses a
//! side that the rule would put on the wrong side of the row (a lower bound
//! ≥ 10²⁰, an upper bound ≤ −10²⁰). The threshold lies below OSQP's own
//! (its C library clips at ±10³⁰ and, after scaling, treats anything beyond
//! ±10²⁶ as infinite), so the OSQP backend hands an absent side over as
//! `±10³⁰` and every finite side unchanged, and OSQP classifies the rows as
//! the rest of the engine does.
//!
//! # Row kinds
//! [`RowKind`] says which sides of a row are present; a
//! [`RowClassification`] holds the kinds of a QP's rows as frozen at a
//! backend's setup, and [`RowClassification::check_update`] refuses new
//! bounds that would change any of them (which a factorization or a cone
//! layout built at setup cannot follow).

use crate::backend::Backend;
use crate::error::SolverError;
use crate::qp::Qp;

/// Bounds of at least this magnitude are infinite (an absent side).
pub const INFINITE_BOUND: f64 = 1e20;

/// Whether a bound side is present under the infinity rule: `|b| < 10²⁰`
/// (false for NaN).
#[inline]
pub fn is_finite_bound(b: f64) -> bool {
    b.abs() < INFINITE_BOUND
}

/// Which sides of a row `l_i ≤ A_i z ≤ u_i` are present.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RowKind {
    /// Both sides absent: the row constrains nothing.
    Free,
    /// `l_i = u_i` (finite).
    Equality,
    /// Only the lower side is present.
    Lower,
    /// Only the upper side is present.
    Upper,
    /// Both sides present, `l_i < u_i`.
    Range,
}

impl RowKind {
    /// The kind of a row with bounds `l ≤ u` (validated: no NaN, no side at
    /// the wrong infinity).
    pub fn of(l: f64, u: f64) -> RowKind {
        let (lo, hi) = (is_finite_bound(l), is_finite_bound(u));
        if lo && hi && l == u {
            RowKind::Equality
        } else {
            match (lo, hi) {
                (false, false) => RowKind::Free,
                (true, false) => RowKind::Lower,
                (false, true) => RowKind::Upper,
                (true, true) => RowKind::Range,
            }
        }
    }

    /// A lower side that is an inequality (`Lower` or `Range`).
    pub fn has_lower(self) -> bool {
        matches!(self, RowKind::Lower | RowKind::Range)
    }

    /// An upper side that is an inequality (`Upper` or `Range`).
    pub fn has_upper(self) -> bool {
        matches!(self, RowKind::Upper | RowKind::Range)
    }

    /// At least one inequality side (`Lower`, `Upper` or `Range`).
    pub fn is_inequality(self) -> bool {
        self.has_lower() || self.has_upper()
    }
}

/// The kinds of a QP's rows, frozen when a backend is set up.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RowClassification {
    kinds: Vec<RowKind>,
}

impl RowClassification {
    /// Classifies the rows of bounds `l`, `u` (of equal length).
    pub fn new(l: &[f64], u: &[f64]) -> Self {
        Self {
            kinds: l.iter().zip(u).map(|(&l, &u)| RowKind::of(l, u)).collect(),
        }
    }

    /// The kind of each row.
    pub fn kinds(&self) -> &[RowKind] {
        &self.kinds
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.kinds.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.kinds.is_empty()
    }

    /// Checks that bounds `l`, `u` keep every row's kind: an
    /// [`SolverError::DimensionMismatch`] for a wrong length, an
    /// [`SolverError::Unsupported`] naming `backend` for a row whose kind
    /// would change. Rows with inverted or NaN bounds are left for
    /// [`Qp::set_bounds`] to report. Allocation-free.
    pub fn check_update(&self, l: &[f64], u: &[f64], backend: Backend) -> Result<(), SolverError> {
        let m = self.kinds.len();
        if l.len() != m || u.len() != m {
            return Err(SolverError::DimensionMismatch {
                what: "bounds",
                expected: m,
                got: if l.len() != m { l.len() } else { u.len() },
            });
        }
        for (i, &kind) in self.kinds.iter().enumerate() {
            if l[i] <= u[i] && RowKind::of(l[i], u[i]) != kind {
                return Err(SolverError::Unsupported {
                    backend,
                    operation: "an update that changes which bounds are finite or which rows are equalities",
                });
            }
        }
        Ok(())
    }
}

impl Qp {
    /// The kinds of the rows under the infinity rule (see [`crate::rows`]).
    pub fn row_kinds(&self) -> RowClassification {
        RowClassification::new(self.l(), self.u())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const INF: f64 = f64::INFINITY;

    #[test]
    fn kinds_follow_the_one_infinity_rule() {
        assert_eq!(RowKind::of(-INF, INF), RowKind::Free);
        assert_eq!(RowKind::of(-1e20, 1e25), RowKind::Free);
        assert_eq!(RowKind::of(1.0, 1.0), RowKind::Equality);
        assert_eq!(RowKind::of(0.0, INF), RowKind::Lower);
        assert_eq!(RowKind::of(0.0, 1e300), RowKind::Lower);
        assert_eq!(RowKind::of(-INF, 2.0), RowKind::Upper);
        assert_eq!(RowKind::of(-1e20, 2.0), RowKind::Upper);
        assert_eq!(RowKind::of(-9.9e19, 2.0), RowKind::Range);
        assert!(!is_finite_bound(f64::NAN));
        assert!(is_finite_bound(-9.99e19) && !is_finite_bound(1e20));
    }

    #[test]
    fn update_check_refuses_a_change_of_kind_only() {
        let rc = RowClassification::new(&[-INF, 1.0, 0.0], &[INF, 1.0, 2.0]);
        let b = Backend::NewtonPd;
        // Same kinds, other values; ∞ and 1e25 are the same absent side.
        assert!(rc
            .check_update(&[-1e25, 3.0, -1.0], &[INF, 3.0, 5.0], b)
            .is_ok());
        // A free row gets a side; an equality opens; a range loses a side.
        for (l, u) in [
            ([0.0, 1.0, 0.0], [INF, 1.0, 2.0]),
            ([-INF, 1.0, 0.0], [INF, 2.0, 2.0]),
            ([-INF, 1.0, -INF], [INF, 1.0, 2.0]),
        ] {
            let err = rc.check_update(&l, &u, b).unwrap_err();
            assert!(
                matches!(
                    err,
                    SolverError::Unsupported {
                        backend: Backend::NewtonPd,
                        ..
                    }
                ),
                "{err}"
            );
        }
        assert!(matches!(
            rc.check_update(&[0.0; 2], &[1.0; 2], b),
            Err(SolverError::DimensionMismatch {
                expected: 3,
                got: 2,
                ..
            })
        ));
        // Inverted bounds are not this check's business.
        assert!(rc
            .check_update(&[-INF, 1.0, 3.0], &[INF, 1.0, 2.0], b)
            .is_ok());
    }
}
