//! Bounded work before allocation: the sizes of the QP a formulation will
//! build, estimated from the problem's dimensions alone, and the memory
//! budget every builder checks before it allocates anything.
//!
//! # The estimate
//! From n, m, p, N, the rows with a finite bound and the soft families
//! ([`MpcProblem::estimated_memory`]):
//!
//! | formulation | variables | nonzeros of P (upper) | nonzeros of A |
//! | --- | --- | --- | --- |
//! | sparse | N(m + n) + slacks | N(m(m+1)/2 + n(n+1)/2 + nm) | N n(n + m + 1) + bound rows |
//! | condensed | N m + slacks | Nm(Nm+1)/2 | every bound row dense in the inputs: N(N+1)/2·m per row |
//!
//! The condensed input and rate rows are counted as the pre-stabilized form
//! builds them (dense in v for u = Hx + v, see
//! [`CondensedQp`](super::CondensedQp)), which bounds the stable case too.
//!
//! The bytes add, per nonzero, the triplets and the CSC of the build and the
//! copies and KKT matrix of a backend's setup (160 bytes); the fill of the
//! factorization (16 bytes an entry; the KKT system is banded per step in
//! the sparse form, dense in the condensed one); the dense blocks the
//! condensed build multiplies (AᵏB, LₖB, CAᵏB: 3N·n·m entries); and the
//! vectors of the backend's workspace (400 bytes per variable and per row:
//! an interior-point method keeps a few dozen vectors of that length), plus
//! 1 MB for the fixed part of a backend's setup. It is an
//! estimate of the peak of the build and a backend's setup within a small
//! factor, computed in floating point so that no size can overflow; the
//! tests compare it with the allocations of real builds.
//!
//! # The budget
//! [`BuildOptions::max_memory`] (default [`DEFAULT_MAX_MEMORY`], 2 GiB)
//! bounds the estimate; [`SparseQp::build`](super::SparseQp::build) and
//! [`CondensedQp::build`](super::CondensedQp::build) refuse a problem over
//! it with [`MpcError::TooLarge`] naming `horizon` (or `model.A` when even
//! N = 1 is too large) before any allocation, so a short document can never
//! ask for gigabytes or abort on a failed allocation.
//!
//! ```
//! use mpc_qp::{Formulation, MpcProblem, MpcError};
//! let text = r#"{"format": "mpc-problem/1",
//!   "model": {"A": [[1, 0.1], [0, 1]], "B": [[0], [0.1]]},
//!   "horizon": 1000000000, "cost": {"Q": {"diag": [1, 1]}, "R": [[1]]}, "x0": [1, 0]}"#;
//! let problem = MpcProblem::from_json_str(text)?;
//! let est = problem.estimated_memory(Formulation::Sparse);
//! assert_eq!(est.variables, 3e9);
//! let err = mpc_qp::build(&problem, Formulation::Sparse).unwrap_err();
//! assert!(matches!(err, MpcError::TooLarge { .. }));
//! assert!(err.to_string().starts_with("horizon: 1000000000 gives a QP with 3.0e9 variables"), "{err}");
//! # Ok::<(), MpcError>(())
//! ```

use super::Formulation;
use crate::error::MpcError;
use crate::problem::MpcProblem;

/// The default memory budget of a build: 2 GiB.
pub const DEFAULT_MAX_MEMORY: u64 = 2 << 30;

/// The fixed part of the estimate: a backend's setup holds about this much
/// whatever the size (its settings, symbolic analysis, small buffers).
const SETUP_OVERHEAD: f64 = 1e6;

/// Options of a build.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BuildOptions {
    /// The largest estimated memory, in bytes, a build (with a backend's
    /// setup on its QP) may take; default [`DEFAULT_MAX_MEMORY`].
    pub max_memory: u64,
}

impl Default for BuildOptions {
    fn default() -> Self {
        Self {
            max_memory: DEFAULT_MAX_MEMORY,
        }
    }
}

/// The estimated sizes of a formulation's QP (see the module docs); every
/// count is a float, so that no size overflows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemoryEstimate {
    /// The formulation.
    pub formulation: Formulation,
    /// Variables of the QP.
    pub variables: f64,
    /// Constraint rows.
    pub rows: f64,
    /// Stored nonzeros of P (upper triangle) and A.
    pub nonzeros: f64,
    /// Estimated peak bytes of the build and a backend's setup.
    pub bytes: f64,
}

/// Rows with a finite side, and finite sides, of one bound family.
fn finite_rows(
    lo: &Option<nalgebra::DVector<f64>>,
    hi: &Option<nalgebra::DVector<f64>>,
    len: usize,
) -> (f64, f64) {
    let fin = |b: &Option<nalgebra::DVector<f64>>, i: usize| {
        b.as_ref()
            .is_some_and(|v| v.get(i).is_some_and(|x| x.is_finite()))
    };
    let (mut rows, mut sides) = (0.0, 0.0);
    for i in 0..len {
        let (l, h) = (fin(lo, i), fin(hi, i));
        if l || h {
            rows += 1.0;
        }
        sides += f64::from(u8::from(l)) + f64::from(u8::from(h));
    }
    (rows, sides)
}

impl MpcProblem {
    /// The sizes of the QP `formulation` builds for this problem and the
    /// bytes a build and a backend's setup take, estimated from the
    /// dimensions alone (see [`crate::formulation::budget`]). Cheap: no
    /// matrix is formed.
    pub fn estimated_memory(&self, formulation: Formulation) -> MemoryEstimate {
        let (n, m, p) = (self.n() as f64, self.m() as f64, self.p() as f64);
        let nh = self.horizon as f64;
        let c = &self.constraints;
        let (u_rows, _) = finite_rows(&c.u_min, &c.u_max, self.m());
        let (du_rows, _) = finite_rows(&c.du_min, &c.du_max, self.m());
        let (x_rows, x_sides) = finite_rows(&c.x_min, &c.x_max, self.n());
        let (y_rows, y_sides) = finite_rows(&c.y_min, &c.y_max, self.p());
        // rows per step of the state and output families, and slacks per step
        let (x_per, sx) = match c.soft_x {
            Some(_) => (x_sides, x_rows),
            None => (x_rows, 0.0),
        };
        let (y_per, sy) = match c.soft_y {
            Some(_) => (y_sides, y_rows),
            None => (y_rows, 0.0),
        };
        let slacks = nh * (sx + sy);
        let input_rows = nh * (u_rows + du_rows);
        let input_nnz = nh * (u_rows + 2.0 * du_rows);
        let soft_nnz = nh * (x_per - x_rows + y_per - y_rows) + slacks;
        let (variables, rows, p_nnz, a_nnz, fill, dense) = match formulation {
            Formulation::Sparse => {
                let variables = nh * (m + n) + slacks;
                let rows = nh * n + input_rows + nh * (x_per + y_per) + slacks;
                let p_nnz = nh * (m * (m + 1.0) / 2.0 + n * (n + 1.0) / 2.0 + n * m) + slacks;
                let a_nnz = nh * n * (n + m + 1.0)
                    + input_nnz
                    + nh * (x_per + y_per * (n + m))
                    + soft_nnz
                    + slacks;
                // the KKT system is banded: one step couples x_k, u_k and its rows
                let band = 2.0 * n + m + (u_rows + du_rows + x_per + y_per) + (sx + sy);
                let fill = (variables + rows) * band;
                (variables, rows, p_nnz, a_nnz, fill, 0.0)
            }
            Formulation::Condensed => {
                let nu = nh * m;
                let variables = nu + slacks;
                let rows = input_rows + nh * (x_per + y_per) + slacks;
                let p_nnz = nu * (nu + 1.0) / 2.0 + slacks;
                // The input rows are counted dense in v (lower block
                // triangular), as the pre-stabilized form builds them
                // (u = Hx + v): an upper bound when the plant is stable.
                let a_nnz = nh * (nh + 1.0) / 2.0 * m * (u_rows + 2.0 * du_rows)
                    + nh * (nh + 1.0) / 2.0 * m * (x_per + y_per)
                    + nh * m * y_per
                    + soft_nnz
                    + slacks;
                // dense: the KKT factor of the inputs and the dense rows
                let fill = (variables + rows) * (variables + rows) / 2.0;
                let dense = 3.0 * nh * n.max(p) * m + nh * m * m + 4.0 * n * n;
                (variables, rows, p_nnz, a_nnz, fill, dense)
            }
        };
        let nonzeros = p_nnz + a_nnz;
        let bytes = SETUP_OVERHEAD
            + 160.0 * nonzeros
            + 16.0 * fill
            + 8.0 * dense
            + 400.0 * (variables + rows)
            // the problem's own copies in the QP builder (model, weights, references)
            + 8.0 * (4.0 * n * n + 4.0 * n * m + 2.0 * (nh + 1.0) * (n + m + p));
        MemoryEstimate {
            formulation,
            variables,
            rows,
            nonzeros,
            bytes,
        }
    }

    /// [`MpcProblem::estimated_memory`] checked against `max_memory` bytes:
    /// [`MpcError::TooLarge`] naming `horizon` (or `model.A` when N = 1)
    /// when over it, or when a size cannot be addressed on this machine.
    pub fn check_memory(
        &self,
        formulation: Formulation,
        max_memory: u64,
    ) -> Result<MemoryEstimate, MpcError> {
        let est = self.estimated_memory(formulation);
        let addressable = isize::MAX as f64;
        let fits = est.bytes <= max_memory as f64
            && est.bytes < addressable
            && est.variables.max(est.rows).max(est.nonzeros) < addressable / 16.0;
        if fits {
            return Ok(est);
        }
        let (key, what) = if self.horizon > 1 {
            (
                "horizon",
                format!(
                    "{} gives a QP with {:.1e} variables, {:.1e} rows and {:.1e} nonzeros in \
                     the {formulation} form (n = {}, m = {})",
                    self.horizon,
                    est.variables,
                    est.rows,
                    est.nonzeros,
                    self.n(),
                    self.m()
                ),
            )
        } else {
            (
                "model.A",
                format!(
                    "n = {} states and m = {} inputs give a QP with {:.1e} variables and \
                     {:.1e} nonzeros in the {formulation} form",
                    self.n(),
                    self.m(),
                    est.variables,
                    est.nonzeros
                ),
            )
        };
        Err(MpcError::TooLarge {
            key: key.into(),
            what,
            bytes: est.bytes,
            limit: max_memory,
        })
    }
}

/// `bytes` in words: "96 GB", "1.5 MB" (powers of 1000), "2.0 GiB" for
/// the usual binary limits.
pub fn human_bytes(bytes: f64) -> String {
    if !bytes.is_finite() {
        return "more than can be counted".into();
    }
    let gib = (1u64 << 30) as f64;
    if bytes >= gib && bytes < 1024.0 * gib && (bytes / gib).fract() == 0.0 {
        return format!("{:.1} GiB", bytes / gib);
    }
    let units = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    let mut v = bytes;
    let mut u = 0;
    while v >= 1000.0 && u + 1 < units.len() {
        v /= 1000.0;
        u += 1;
    }
    if u + 1 == units.len() && v >= 1000.0 {
        return format!("{bytes:.1e} B");
    }
    if v >= 10.0 || u == 0 {
        format!("{v:.0} {}", units[u])
    } else {
        format!("{v:.1} {}", units[u])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn human_bytes_reads_well() {
        assert_eq!(human_bytes(96e9), "96 GB");
        assert_eq!(human_bytes(1.5e6), "1.5 MB");
        assert_eq!(human_bytes(512.0), "512 B");
        assert_eq!(human_bytes(DEFAULT_MAX_MEMORY as f64), "2.0 GiB");
        assert_eq!(human_bytes(1e30), "1.0e30 B");
        assert_eq!(human_bytes(f64::INFINITY), "more than can be counted");
    }
}
