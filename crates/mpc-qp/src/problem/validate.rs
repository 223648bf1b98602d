//! [`MpcProblem::validate`]: the one validator of a problem, called by the
//! reader ([`MpcProblem::from_json`]) and by every builder (the formulations,
//! the Riccati recursion, the data-driven QP), so that a problem built in
//! code meets the same rules, with the same messages, as a parsed one.
//!
//! Errors use the keys of the file format (`cost.P` for the terminal
//! weight, `constraints.u_min[1]` for a bound entry).

use nalgebra::{DMatrix, DVector};
use qp_backends::convexity::{check_definiteness, Definiteness as Required};
use qp_backends::CscMatrix;

use super::{MpcProblem, SoftWeights, Terminal, Tracking};
use crate::error::MpcError;
use crate::model::{check_finite, shape};
use crate::offset_free::OffsetFreeDesign;
use crate::terminal_set::InvariantSet;

/// Relative tolerance of the symmetry test of Q, R and P:
/// |W_ij − W_ji| ≤ `SYMMETRY_REL_TOL`·max|W|.
pub const SYMMETRY_REL_TOL: f64 = 1e-12;

/// Relative tolerance τ of the definiteness tests (the sparse Cholesky
/// test of [`qp_backends::convexity`]): PSD is λ_min ≥ −τρ·max|W|, positive
/// definite is λ_min > τρ·max|W|, ρ ≥ λ_max(W/max|W|) the Gershgorin bound.
pub const EIGEN_REL_TOL: f64 = qp_backends::convexity::WEIGHT_TOL;

impl MpcProblem {
    /// Checks every invariant a parsed problem has, for problems built in
    /// code: the model ([`Model::validate`](crate::Model::validate)), N ≥ 1, Q/R/P sizes (Q n×n or
    /// p×p by tracking, R m×m, the terminal variant matching the tracking),
    /// finite, symmetric, Q and P PSD and R positive definite (tolerances
    /// [`SYMMETRY_REL_TOL`], [`EIGEN_REL_TOL`]), bound lengths, no NaN bound,
    /// no lower bound of +∞ or upper bound of −∞, lower ≤ upper, C present
    /// for output tracking and y bounds, soft weights finite and ≥ 0 (the
    /// reader also refuses a void soft family: both weights zero, or no
    /// finite bound to soften), x0, u_prev and every
    /// reference of the right length and finite, a terminal set of n
    /// columns, one bound per row, finite, and for `offset_free` no
    /// `u_reference` and a design that exists
    /// ([`crate::offset_free::OffsetFreeDesign::new`]: output tracking, noise
    /// diagonals, detectability, the filter's DARE), and move-blocking
    /// lengths ≥ 1 summing to N (with rate bounds that allow zero change
    /// when a block is longer than one step). Errors use the keys of the
    /// file format (`cost.P` for the terminal weight).
    pub fn validate(&self) -> Result<(), MpcError> {
        self.model.validate()?;
        let (n, m, p) = (self.n(), self.m(), self.p());
        if self.horizon == 0 {
            return Err(MpcError::Invalid {
                key: "horizon".into(),
                reason: "expected an integer ≥ 1, got 0".into(),
            });
        }
        let (q_dim, q_sym) = match self.track {
            Tracking::State => (n, "n×n"),
            Tracking::Output => {
                self.model.c_or_err("cost.track = \"output\"")?;
                (p, "p×p")
            }
        };
        expect_dims(&self.q, "cost.Q", q_dim, q_dim, q_sym)?;
        check_weight("cost.Q", &self.q, Definiteness::Semidefinite)?;
        expect_dims(&self.r, "cost.R", m, m, "m×m")?;
        check_weight("cost.R", &self.r, Definiteness::Definite)?;
        let terminal = match (&self.terminal, self.track) {
            (Terminal::State { p: pm }, Tracking::State) => Some((pm, n, "n×n")),
            (Terminal::Output { p: pm }, Tracking::Output) => Some((pm, p, "p×p")),
            (Terminal::OutputDare { p: pm }, Tracking::Output) => Some((pm, n, "n×n")),
            _ => None,
        };
        let Some((pm, dim, sym)) = terminal else {
            return Err(MpcError::Invalid {
                key: "cost.P".into(),
                reason: format!(
                    "the terminal term {} does not belong to {:?} tracking \
                     (State goes with state tracking, Output and OutputDare with output tracking)",
                    terminal_name(&self.terminal),
                    self.track
                ),
            });
        };
        expect_dims(pm, "cost.P", dim, dim, sym)?;
        check_weight("cost.P", pm, Definiteness::Semidefinite)?;

        let c = &self.constraints;
        check_bound_pair(&c.u_min, &c.u_max, "u", m, "m")?;
        check_bound_pair(&c.du_min, &c.du_max, "du", m, "m")?;
        check_bound_pair(&c.x_min, &c.x_max, "x", n, "n")?;
        if (c.y_min.is_some() || c.y_max.is_some()) && self.model.c.is_none() {
            let key = if c.y_min.is_some() {
                "constraints.y_min"
            } else {
                "constraints.y_max"
            };
            self.model.c_or_err(key)?;
        }
        check_bound_pair(&c.y_min, &c.y_max, "y", p, "p")?;
        check_soft(&c.soft_x, "x")?;
        check_soft(&c.soft_y, "y")?;

        check_vector(&self.x0, "x0", n, "n")?;
        check_vector(&self.u_prev, "u_prev", m, "m")?;
        let (r_len, r_sym) = match self.track {
            Tracking::State => (n, "n"),
            Tracking::Output => (p, "p"),
        };
        for (k, r) in self.reference.iter().enumerate() {
            check_vector(r, &format!("reference[{k}]"), r_len, r_sym)?;
        }
        for (k, u) in self.u_reference.iter().enumerate() {
            check_vector(u, &format!("u_reference[{k}]"), m, "m")?;
        }
        check_terminal_set(self.terminal_set.as_ref(), n)?;
        check_move_blocking(self)?;
        if let Some(spec) = &self.offset_free {
            if !self.u_reference.is_empty() {
                return Err(MpcError::Invalid {
                    key: "u_reference".into(),
                    reason: "not with offset_free: the input reference is the steady-state \
                             target u_s of the reference and the disturbance estimate"
                        .into(),
                });
            }
            OffsetFreeDesign::new(self, spec)?;
        }
        Ok(())
    }
}

/// Move blocking: entries ≥ 1 summing to N; a block longer than one step
/// holds u, so zero change must lie within the rate bounds.
fn check_move_blocking(pb: &MpcProblem) -> Result<(), MpcError> {
    let Some(blocks) = &pb.move_blocking else {
        return Ok(());
    };
    let key = "move_blocking";
    if blocks.is_empty() {
        return Err(MpcError::Invalid {
            key: key.into(),
            reason: format!(
                "expected block lengths summing to the horizon N = {}, got none",
                pb.horizon
            ),
        });
    }
    if let Some(i) = blocks.iter().position(|&b| b == 0) {
        return Err(MpcError::Invalid {
            key: format!("{key}[{i}]"),
            reason: "expected a positive integer block length, got 0".into(),
        });
    }
    let sum = blocks.iter().fold(0usize, |acc, &b| acc.saturating_add(b));
    if sum != pb.horizon {
        return Err(MpcError::Invalid {
            key: key.into(),
            reason: format!(
                "the block lengths sum to {sum}, expected the horizon N = {}",
                pb.horizon
            ),
        });
    }
    if blocks.iter().any(|&b| b > 1) {
        let c = &pb.constraints;
        for i in 0..pb.m() {
            let lo = c.du_min.as_ref().map_or(f64::NEG_INFINITY, |v| v[i]);
            let hi = c.du_max.as_ref().map_or(f64::INFINITY, |v| v[i]);
            if lo > 0.0 || hi < 0.0 {
                return Err(MpcError::Invalid {
                    key: key.into(),
                    reason: format!(
                        "a block holds u, a zero change, but the rate bounds of input {i} are \
                         [{lo}, {hi}]"
                    ),
                });
            }
        }
    }
    Ok(())
}

/// A terminal set: H with n columns and at least one row, h of one entry
/// per row, everything finite.
fn check_terminal_set(set: Option<&InvariantSet>, n: usize) -> Result<(), MpcError> {
    let Some(set) = set else { return Ok(()) };
    let key = "terminal.set";
    if set.matrix.ncols() != n || set.matrix.nrows() == 0 || set.bound.len() != set.matrix.nrows() {
        return Err(MpcError::Shape {
            key: key.into(),
            expected: format!("H of r×{n} (r ≥ 1, r×n) and h of length r"),
            got: format!(
                "H of {}×{}, h of length {}",
                set.matrix.nrows(),
                set.matrix.ncols(),
                set.bound.len()
            ),
        });
    }
    if set
        .matrix
        .iter()
        .chain(set.bound.iter())
        .any(|v| !v.is_finite())
    {
        return Err(MpcError::Invalid {
            key: key.into(),
            reason: "H and h must be finite".into(),
        });
    }
    Ok(())
}

/// Which definiteness a weight must have.
#[derive(Clone, Copy, PartialEq)]
pub(crate) enum Definiteness {
    /// Positive semidefinite (Q, P).
    Semidefinite,
    /// Positive definite (R).
    Definite,
}

/// Square, finite and symmetric within `SYMMETRY_REL_TOL`·max|W|: the
/// checks of a weight as it is read, before it is stored symmetrized.
pub(crate) fn check_symmetric(key: &str, w: &DMatrix<f64>) -> Result<(), MpcError> {
    let dim = w.nrows();
    if w.ncols() != dim {
        return Err(shape(key, "a square matrix".into(), w));
    }
    check_finite(key, w)?;
    let scale = w.amax();
    let mut bad = None;
    super::for_each_pair(dim, |i, j| {
        if bad.is_none() && (w[(i, j)] - w[(j, i)]).abs() > SYMMETRY_REL_TOL * scale {
            bad = Some((i, j));
        }
    });
    if let Some((i, j)) = bad {
        let (a, b) = (w[(i, j)], w[(j, i)]);
        return Err(MpcError::Invalid {
            key: key.into(),
            reason: format!(
                "expected a symmetric matrix (|W_ij − W_ji| ≤ {SYMMETRY_REL_TOL:e}·max|W|), \
                 but entry [{i}][{j}] = {a} and entry [{j}][{i}] = {b}"
            ),
        });
    }
    Ok(())
}

/// [`check_symmetric`], then PSD or PD by the sparse Cholesky test of
/// [`qp_backends::convexity`] with [`EIGEN_REL_TOL`] on the upper triangle
/// (nonzeros only: O(n²) to gather, then the factorization of the pattern —
/// O(n) for a diagonal weight).
pub(crate) fn check_weight(
    key: &str,
    w: &DMatrix<f64>,
    kind: Definiteness,
) -> Result<(), MpcError> {
    check_symmetric(key, w)?;
    let dim = w.nrows();
    let (mut colptr, mut rowval, mut nzval) = (Vec::with_capacity(dim + 1), vec![], vec![]);
    colptr.push(0);
    for j in 0..dim {
        for i in 0..=j {
            // the upper triangle (symmetric within SYMMETRY_REL_TOL, checked above)
            let v = w[(i, j)];
            if v != 0.0 {
                rowval.push(i);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    let upper = CscMatrix {
        nrows: dim,
        ncols: dim,
        colptr,
        rowval,
        nzval,
    };
    let required = match kind {
        Definiteness::Semidefinite => Required::Semidefinite,
        Definiteness::Definite => Required::Definite,
    };
    check_definiteness(&upper, required, EIGEN_REL_TOL).map_err(|f| MpcError::Invalid {
        key: key.into(),
        reason: f.to_string(),
    })
}

pub(crate) fn check_bound_pair(
    lo: &Option<DVector<f64>>,
    hi: &Option<DVector<f64>>,
    family: &str,
    len: usize,
    sym: &str,
) -> Result<(), MpcError> {
    let lo_key = format!("constraints.{family}_min");
    let hi_key = format!("constraints.{family}_max");
    for (v, key, lower) in [(lo, &lo_key, true), (hi, &hi_key, false)] {
        let Some(v) = v else { continue };
        if v.len() != len {
            return Err(MpcError::Shape {
                key: key.clone(),
                expected: format!("bound vector of length {len} ({sym})"),
                got: format!("vector of length {}", v.len()),
            });
        }
        for (i, &x) in v.iter().enumerate() {
            let wrong_infinity = if lower {
                x == f64::INFINITY
            } else {
                x == f64::NEG_INFINITY
            };
            if x.is_nan() || wrong_infinity {
                return Err(MpcError::Invalid {
                    key: format!("{key}[{i}]"),
                    reason: format!(
                        "expected a number or {} (unbounded), got {x}",
                        if lower { "−∞" } else { "+∞" }
                    ),
                });
            }
        }
    }
    if let (Some(lo), Some(hi)) = (lo, hi) {
        for i in 0..len.min(lo.len()).min(hi.len()) {
            if lo[i] > hi[i] {
                return Err(MpcError::Invalid {
                    key: format!("{lo_key}[{i}]"),
                    reason: format!(
                        "lower bound {} is above the upper bound {hi_key}[{i}] = {}",
                        lo[i], hi[i]
                    ),
                });
            }
        }
    }
    Ok(())
}

/// Soft weights finite and ≥ 0, the error naming the weight.
pub(crate) fn check_soft(weights: &Option<SoftWeights>, family: &str) -> Result<(), MpcError> {
    let Some(w) = weights else { return Ok(()) };
    let key = format!("constraints.soft.{family}");
    for (name, value) in [("l1", w.l1), ("l2", w.l2)] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(MpcError::Invalid {
                key: format!("{key}.{name}"),
                reason: format!("expected a finite weight ≥ 0, got {value}"),
            });
        }
    }
    Ok(())
}

fn check_vector(v: &DVector<f64>, key: &str, len: usize, sym: &str) -> Result<(), MpcError> {
    if v.len() != len {
        return Err(MpcError::Shape {
            key: key.into(),
            expected: format!("vector of length {len} ({sym})"),
            got: format!("vector of length {}", v.len()),
        });
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(MpcError::Invalid {
            key: format!("{key}[{i}]"),
            reason: format!("expected a finite number, got {}", v[i]),
        });
    }
    Ok(())
}

fn expect_dims(
    w: &DMatrix<f64>,
    key: &str,
    rows: usize,
    cols: usize,
    sym: &str,
) -> Result<(), MpcError> {
    if w.nrows() == rows && w.ncols() == cols {
        Ok(())
    } else {
        Err(shape(key, format!("{rows}×{cols} matrix ({sym})"), w))
    }
}

fn terminal_name(t: &Terminal) -> &'static str {
    match t {
        Terminal::State { .. } => "Terminal::State",
        Terminal::Output { .. } => "Terminal::Output",
        Terminal::OutputDare { .. } => "Terminal::OutputDare",
    }
}

/// The reader's extra rule on a soft family, beyond [`check_soft`]: it must
/// cost something (l1 or l2 positive) and soften at least one finite bound,
/// or the document's soft key is void (a mistake worth naming). A problem
/// built in code may carry such a family; the builders then give it no slack.
pub(crate) fn check_soft_used(
    weights: &Option<SoftWeights>,
    lo: &Option<DVector<f64>>,
    hi: &Option<DVector<f64>>,
    family: &str,
) -> Result<(), MpcError> {
    let Some(w) = weights else { return Ok(()) };
    let key = format!("constraints.soft.{family}");
    if w.l1 == 0.0 && w.l2 == 0.0 {
        return Err(MpcError::Invalid {
            key,
            reason: "l1 and l2 are both 0: the soft bounds would cost nothing \
                     (give a positive l1 or l2, or drop the family)"
                .into(),
        });
    }
    let finite =
        |b: &Option<DVector<f64>>| b.as_ref().is_some_and(|b| b.iter().any(|v| v.is_finite()));
    if !finite(lo) && !finite(hi) {
        return Err(MpcError::Invalid {
            key,
            reason: format!(
                "soft weights for the {family} bounds, but constraints.{family}_min and \
                 constraints.{family}_max have no finite entry"
            ),
        });
    }
    Ok(())
}
