//! The terminal invariant set: the maximal positively invariant set of the
//! LQR closed loop inside the constraints (Gilbert & Tan 1991), as a
//! polyhedron {x : H x ≤ h}.
//!
//! # The set
//! For a stable closed loop x⁺ = A_cl x and constraints {x : F x ≤ g}, the
//! maximal positively invariant set is
//!
//! ```text
//! O∞ = {x : F A_clᵗ x ≤ g for every t ≥ 0},
//! ```
//!
//! the set of states whose closed-loop trajectory never leaves the
//! constraints. For an MPC problem ([`lqr_invariant_set`]), A_cl = A + BK with
//! K the LQR gain of [`crate::stability`] (u = Kx), and F x ≤ g collects, one
//! row per finite side, in this order ([`constraint_rows`]):
//!
//! 1. the state bounds x_min ≤ x ≤ x_max,
//! 2. the input bounds on u = Kx,
//! 3. the output bounds on y = (C + DK)x.
//!
//! Soft state or output bounds count as hard here (the terminal rows are hard
//! in both formulations). Rate bounds are not part of the set: Δu at the
//! first step after the horizon involves u_{N−1}, a decision, not the
//! terminal state alone.
//!
//! # The iteration (Gilbert & Tan 1991)
//! O_t = {x : F A_clʲ x ≤ g, j = 0..t} decreases with t; once O_t = O_{t+1},
//! O_t = O∞, and the smallest such t is the **determinedness index**. Every
//! row is scaled to unit Euclidean norm. At iteration t ≥ 1 each row c of
//! F A_clᵗ (bound g_i) is tested by the LP max cᵀx over the current set: it
//! is redundant when the maximum is at most g_i + `tol`·max(1, |g_i|), and
//! joins the set otherwise (also when the LP is unbounded, and when Clarabel
//! leaves it undecided at its iteration limit or in a breakdown, as on the
//! nearly parallel rows of a gain from weights over many decades: a row kept
//! is at worst redundant, and no iteration ends on an undecided test). An iteration that
//! adds no row ends the loop at index t − 1. A last pass then removes every
//! row implied by the others (the LP max H_iᵀx over the other rows, row i
//! relaxed to h_i + 1 to keep it bounded, is at most h_i + tol). The LPs are
//! solved by Clarabel (through [`qp_backends`], P = 0).
//!
//! The set is finitely determined when A_cl is stable, the origin lies in the
//! interior of {F x ≤ g} and that set is bounded (or (A_cl, F) observable).
//! Otherwise the iteration stops at [`InvariantSetOptions::max_iterations`] or
//! [`InvariantSetOptions::max_rows`] with an error saying so; the origin
//! outside the constraints (the set is then empty), an unstable closed loop
//! and a problem without bounds (the set is the whole space) are errors too.
//!
//! ```
//! use mpc_qp::terminal_set::{maximal_invariant_set, InvariantSetOptions};
//! use nalgebra::{dmatrix, dvector};
//! // x⁺ = 0.5 x with |x| ≤ 1: the constraint itself is invariant (index 0).
//! let set = maximal_invariant_set(
//!     &dmatrix![0.5], &dmatrix![1.0; -1.0], &dvector![1.0, 1.0], &InvariantSetOptions::default(),
//! )?;
//! assert_eq!((set.rows(), set.determinedness_index), (2, 0));
//! assert!(set.contains(&[0.9], 0.0) && !set.contains(&[1.1], 0.0));
//! # Ok::<(), mpc_qp::terminal_set::TerminalSetError>(())
//! ```

use nalgebra::{DMatrix, DVector};
use qp_backends::{Backend, CommonSettings, CscMatrix, Qp, QpSolver, Status};
use serde::ser::{Serialize, SerializeStruct, Serializer};
use thiserror::Error;

use crate::problem::MpcProblem;

/// The polyhedron {x : H x ≤ h} of a maximal positively invariant set.
#[derive(Debug, Clone, PartialEq)]
pub struct InvariantSet {
    /// H (rows × n); every row has unit Euclidean norm. Serialized as `H`.
    pub matrix: DMatrix<f64>,
    /// h (one entry per row). Serialized as `h`.
    pub bound: DVector<f64>,
    /// The smallest t with O_t = O_{t+1} (see the [module docs](self)).
    pub determinedness_index: usize,
}

impl InvariantSet {
    /// Number of rows of H.
    pub fn rows(&self) -> usize {
        self.matrix.nrows()
    }

    /// Number of states n (columns of H).
    pub fn n(&self) -> usize {
        self.matrix.ncols()
    }

    /// max_i (H_i x − h_i): ≤ 0 inside the set (−∞ for a set without rows).
    /// `x` must have length n.
    pub fn max_violation(&self, x: &[f64]) -> f64 {
        let mut worst = f64::NEG_INFINITY;
        for i in 0..self.rows() {
            let mut v = -self.bound[i];
            for j in 0..self.n() {
                v += self.matrix[(i, j)] * x[j];
            }
            worst = worst.max(v);
        }
        worst
    }

    /// Whether H x ≤ h + tol holds in every row.
    pub fn contains(&self, x: &[f64], tol: f64) -> bool {
        x.len() == self.n() && self.max_violation(x) <= tol
    }
}

/// A matrix serialized as row-major nested arrays.
struct RowMajor<'a>(&'a DMatrix<f64>);

impl Serialize for RowMajor<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let rows: Vec<Vec<f64>> = self
            .0
            .row_iter()
            .map(|r| r.iter().copied().collect())
            .collect();
        rows.serialize(serializer)
    }
}

impl Serialize for InvariantSet {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut st = serializer.serialize_struct("InvariantSet", 3)?;
        st.serialize_field("H", &RowMajor(&self.matrix))?;
        st.serialize_field("h", self.bound.as_slice())?;
        st.serialize_field("determinedness_index", &self.determinedness_index)?;
        st.end()
    }
}

/// The caps and the tolerance of the iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InvariantSetOptions {
    /// Largest t tried (default 500).
    pub max_iterations: usize,
    /// Largest number of rows the set may reach during the iteration (default 5000).
    pub max_rows: usize,
    /// A row is redundant when its LP maximum is at most its bound plus
    /// `tol`·max(1, |bound|) (default 1e-8; rows have unit norm).
    pub tol: f64,
}

impl Default for InvariantSetOptions {
    fn default() -> Self {
        Self {
            max_iterations: 500,
            max_rows: 5000,
            tol: 1e-8,
        }
    }
}

/// Why no invariant set could be computed.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum TerminalSetError {
    /// No bound constrains the states: the invariant set is the whole space.
    #[error(
        "no state, input or output bounds: the invariant set is the whole state space, \
         not a polyhedron that could be imposed"
    )]
    NoConstraints,
    /// The origin violates a constraint, so the set is empty.
    #[error("the origin violates {what}: the invariant set of the closed loop is empty")]
    OriginOutside {
        /// The violated constraint.
        what: String,
    },
    /// The closed loop is not stable.
    #[error(
        "the closed loop x⁺ = (A + BK)x is not stable (spectral radius {spectral_radius}): \
         its invariant set is not finitely determined"
    )]
    NotStable {
        /// ρ(A + BK).
        spectral_radius: f64,
    },
    /// The LQR gain does not exist.
    #[error("no LQR gain: {0}")]
    NoGain(String),
    /// The iteration cap was reached.
    #[error(
        "not finitely determined within {iterations} iterations (the iteration cap; {rows} rows \
         so far): the constraint set may be unbounded in a direction the closed loop does not \
         leave"
    )]
    IterationCap {
        /// The cap.
        iterations: usize,
        /// Rows of the set at the cap.
        rows: usize,
    },
    /// The row cap was reached.
    #[error("more than {max_rows} rows after {iterations} iterations (the row cap)")]
    RowCap {
        /// The cap.
        max_rows: usize,
        /// Iterations done.
        iterations: usize,
    },
    /// An LP could not be solved.
    #[error("an LP of the iteration failed: {0}")]
    Lp(String),
    /// Wrong shapes or non-finite data.
    #[error("invalid data: {0}")]
    Invalid(String),
}

/// The constraints F x ≤ g of the closed loop u = Kx (`gain` K, m×n) of
/// `problem`: state, input (on Kx) and output (on (C + DK)x) bounds, one row
/// per finite side (upper side first), with a label per row naming the bound
/// (`constraints.x_max[1]`).
pub fn constraint_rows(
    problem: &MpcProblem,
    gain: &DMatrix<f64>,
) -> (DMatrix<f64>, DVector<f64>, Vec<String>) {
    let n = problem.n();
    let c = &problem.constraints;
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut bounds = Vec::new();
    let mut labels = Vec::new();
    let mut family =
        |map: &DMatrix<f64>, lo: &Option<DVector<f64>>, hi: &Option<DVector<f64>>, name: &str| {
            for i in 0..map.nrows() {
                let row: Vec<f64> = map.row(i).iter().copied().collect();
                if let Some(v) = hi.as_ref().map(|b| b[i]).filter(|v| v.is_finite()) {
                    rows.push(row.clone());
                    bounds.push(v);
                    labels.push(format!("constraints.{name}_max[{i}]"));
                }
                if let Some(v) = lo.as_ref().map(|b| b[i]).filter(|v| v.is_finite()) {
                    rows.push(row.iter().map(|x| -x).collect());
                    bounds.push(-v);
                    labels.push(format!("constraints.{name}_min[{i}]"));
                }
            }
        };
    family(&DMatrix::identity(n, n), &c.x_min, &c.x_max, "x");
    family(gain, &c.u_min, &c.u_max, "u");
    if let Some(cm) = problem.model.c.as_ref() {
        let cy = cm + problem.model.d_or_zero() * gain;
        family(&cy, &c.y_min, &c.y_max, "y");
    }
    let f = DMatrix::from_fn(rows.len(), n, |i, j| rows[i][j]);
    (f, DVector::from_vec(bounds), labels)
}

/// O∞ of `problem` for the LQR closed loop (the gain of
/// [`crate::stability::lqr_gain`]), with the default options: the set that
/// `"terminal": {"set": "lqr-invariant"}` imposes on x_N and `stability`
/// reports.
pub fn lqr_invariant_set(problem: &MpcProblem) -> Result<InvariantSet, TerminalSetError> {
    let gain =
        crate::stability::lqr_gain(problem).map_err(|e| TerminalSetError::NoGain(e.to_string()))?;
    invariant_set_for_gain(problem, &gain, &InvariantSetOptions::default())
}

/// O∞ of `problem` for the closed loop u = Kx with the given `gain` K (m×n).
pub fn invariant_set_for_gain(
    problem: &MpcProblem,
    gain: &DMatrix<f64>,
    options: &InvariantSetOptions,
) -> Result<InvariantSet, TerminalSetError> {
    let (n, m) = (problem.n(), problem.m());
    if gain.shape() != (m, n) {
        return Err(TerminalSetError::Invalid(format!(
            "the gain is {}×{}, expected {m}×{n} (m×n)",
            gain.nrows(),
            gain.ncols()
        )));
    }
    let (f, g, labels) = constraint_rows(problem, gain);
    if let Some(i) = (0..g.len()).find(|&i| g[i] < 0.0) {
        return Err(TerminalSetError::OriginOutside {
            what: format!("{} (the row reads {} ≤ {})", labels[i], 0.0, g[i]),
        });
    }
    let a_cl = &problem.model.a + &problem.model.b * gain;
    maximal_invariant_set(&a_cl, &f, &g, options)
}

/// O∞ of x⁺ = `a_cl` x inside {x : `f` x ≤ `g`} (see the [module docs](self)).
///
/// Errors: wrong shapes or non-finite data, no rows, a negative g_i (the
/// origin outside), ρ(A_cl) ≥ 1, a cap reached, or an LP that fails.
pub fn maximal_invariant_set(
    a_cl: &DMatrix<f64>,
    f: &DMatrix<f64>,
    g: &DVector<f64>,
    options: &InvariantSetOptions,
) -> Result<InvariantSet, TerminalSetError> {
    let n = a_cl.nrows();
    if a_cl.ncols() != n || f.ncols() != n || f.nrows() != g.len() {
        return Err(TerminalSetError::Invalid(format!(
            "A_cl is {}×{}, F {}×{}, g of length {} (expected n×n, r×n, r)",
            a_cl.nrows(),
            a_cl.ncols(),
            f.nrows(),
            f.ncols(),
            g.len()
        )));
    }
    if !a_cl
        .iter()
        .chain(f.iter())
        .chain(g.iter())
        .all(|v| v.is_finite())
    {
        return Err(TerminalSetError::Invalid(
            "A_cl, F and g must be finite".into(),
        ));
    }
    if !(options.tol.is_finite() && options.tol > 0.0) || options.max_iterations == 0 {
        return Err(TerminalSetError::Invalid(format!(
            "options: tol must be finite and > 0 and max_iterations ≥ 1, got {options:?}"
        )));
    }
    if f.nrows() == 0 {
        return Err(TerminalSetError::NoConstraints);
    }
    if let Some(i) = (0..g.len()).find(|&i| g[i] < 0.0) {
        return Err(TerminalSetError::OriginOutside {
            what: format!("row {i} of F x ≤ g (g_{i} = {})", g[i]),
        });
    }
    let rho = crate::stability::spectral_radius(a_cl).unwrap_or(f64::INFINITY);
    if rho.is_nan() || rho >= 1.0 {
        return Err(TerminalSetError::NotStable {
            spectral_radius: rho,
        });
    }

    let mut set = RowSet::new(n);
    for i in 0..f.nrows() {
        set.push_normalized(f.row(i).iter().copied(), g[i]);
    }
    if set.len() == 0 {
        return Err(TerminalSetError::NoConstraints);
    }
    let mut power = f.clone();
    let mut index = None;
    for t in 1..=options.max_iterations {
        power = &power * a_cl;
        let mut lp = Lp::over(&set, None)?;
        let mut candidates = RowSet::new(n);
        for i in 0..power.nrows() {
            let Some((row, bound)) = normalized(power.row(i).iter().copied(), g[i]) else {
                continue; // a zero row with g_i ≥ 0 holds everywhere
            };
            if !lp.at_most(&row, bound, options.tol)? {
                candidates.push(&row, bound);
            }
        }
        if candidates.len() == 0 {
            index = Some(t - 1);
            break;
        }
        set.extend(&candidates);
        if set.len() > options.max_rows {
            return Err(TerminalSetError::RowCap {
                max_rows: options.max_rows,
                iterations: t,
            });
        }
    }
    let Some(determinedness_index) = index else {
        return Err(TerminalSetError::IterationCap {
            iterations: options.max_iterations,
            rows: set.len(),
        });
    };
    let set = remove_redundant(set, options.tol)?;
    let r = set.len();
    Ok(InvariantSet {
        matrix: DMatrix::from_row_slice(r, n, &set.rows),
        bound: DVector::from_vec(set.bounds),
        determinedness_index,
    })
}

/// Rows of unit norm, flat and row-major, with their bounds.
#[derive(Debug, Clone)]
struct RowSet {
    n: usize,
    rows: Vec<f64>,
    bounds: Vec<f64>,
}

impl RowSet {
    fn new(n: usize) -> Self {
        Self {
            n,
            rows: Vec::new(),
            bounds: Vec::new(),
        }
    }
    fn len(&self) -> usize {
        self.bounds.len()
    }
    fn row(&self, i: usize) -> &[f64] {
        &self.rows[i * self.n..(i + 1) * self.n]
    }
    fn push(&mut self, row: &[f64], bound: f64) {
        self.rows.extend_from_slice(row);
        self.bounds.push(bound);
    }
    fn push_normalized(&mut self, row: impl Iterator<Item = f64>, bound: f64) {
        if let Some((r, b)) = normalized(row, bound) {
            self.push(&r, b);
        }
    }
    fn extend(&mut self, other: &RowSet) {
        self.rows.extend_from_slice(&other.rows);
        self.bounds.extend_from_slice(&other.bounds);
    }
}

/// The row scaled to unit Euclidean norm with its bound; `None` for a zero
/// row (which holds everywhere when its bound is ≥ 0, checked up front).
fn normalized(row: impl Iterator<Item = f64>, bound: f64) -> Option<(Vec<f64>, f64)> {
    let row: Vec<f64> = row.collect();
    let norm = row.iter().map(|v| v * v).sum::<f64>().sqrt();
    (norm > 0.0 && norm.is_finite()).then(|| (row.iter().map(|v| v / norm).collect(), bound / norm))
}

/// Drops, one after the other, every row implied by the rows kept so far
/// and those not yet tested.
fn remove_redundant(set: RowSet, tol: f64) -> Result<RowSet, TerminalSetError> {
    let r = set.len();
    let mut keep = vec![true; r];
    for i in 0..r {
        let mut others = RowSet::new(set.n);
        for j in (0..r).filter(|&j| j != i && keep[j]) {
            others.push(set.row(j), set.bounds[j]);
        }
        let relaxed = (set.row(i), set.bounds[i] + 1.0);
        let mut lp = Lp::over(&others, Some(relaxed))?;
        if lp.at_most(set.row(i), set.bounds[i], tol)? {
            keep[i] = false;
        }
    }
    let mut out = RowSet::new(set.n);
    for i in (0..r).filter(|&i| keep[i]) {
        out.push(set.row(i), set.bounds[i]);
    }
    Ok(out)
}

/// max cᵀx over {x : rows·x ≤ bounds}, by Clarabel, set up once per set and
/// re-solved with a new objective for each row tested.
struct Lp {
    solver: Box<dyn QpSolver>,
    neg_c: Vec<f64>,
}

impl Lp {
    fn over(set: &RowSet, extra: Option<(&[f64], f64)>) -> Result<Self, TerminalSetError> {
        let n = set.n;
        let r = set.len() + usize::from(extra.is_some());
        let (mut ri, mut ci, mut vi) = (Vec::new(), Vec::new(), Vec::new());
        let mut bounds = set.bounds.clone();
        let mut put = |row: usize, entries: &[f64]| {
            for (j, &v) in entries.iter().enumerate() {
                if v != 0.0 {
                    ri.push(row);
                    ci.push(j);
                    vi.push(v);
                }
            }
        };
        for i in 0..set.len() {
            put(i, set.row(i));
        }
        if let Some((row, b)) = extra {
            put(set.len(), row);
            bounds.push(b);
        }
        let lp_error = |e: &dyn std::fmt::Display| TerminalSetError::Lp(e.to_string());
        let a = CscMatrix::from_triplets("A", r, n, &ri, &ci, &vi).map_err(|e| lp_error(&e))?;
        let qp = Qp::new(
            CscMatrix::zeros(n, n),
            vec![0.0; n],
            0.0,
            a,
            vec![f64::NEG_INFINITY; r],
            bounds,
        )
        .map_err(|e| lp_error(&e))?;
        let settings = CommonSettings {
            tol: 1e-10,
            max_iter: Some(500),
            ..CommonSettings::default()
        };
        let solver = Backend::Clarabel
            .setup(&qp, &settings)
            .map_err(|e| lp_error(&e))?;
        Ok(Self {
            solver,
            neg_c: vec![0.0; n],
        })
    }

    /// Whether max cᵀx ≤ `bound` + tol·max(1, |bound|) (false when unbounded).
    fn at_most(&mut self, c: &[f64], bound: f64, tol: f64) -> Result<bool, TerminalSetError> {
        for (d, s) in self.neg_c.iter_mut().zip(c) {
            *d = -s;
        }
        let lp_error = |e: &dyn std::fmt::Display| TerminalSetError::Lp(e.to_string());
        self.solver
            .update_q(&self.neg_c)
            .map_err(|e| lp_error(&e))?;
        let summary = self.solver.solve().map_err(|e| lp_error(&e))?;
        match summary.status {
            Status::Solved | Status::SolvedInaccurate => {
                let z = self.solver.solution().z;
                let value: f64 = c.iter().zip(z).map(|(a, b)| a * b).sum();
                Ok(value <= bound + tol * bound.abs().max(1.0))
            }
            Status::DualInfeasible => Ok(false),
            // An LP Clarabel leaves undecided (its iteration limit or a
            // breakdown, on rows made nearly parallel by an ill-conditioned
            // gain): the row counts as not implied. That is always safe: a
            // row kept is at worst redundant (the set is the same), and no
            // iteration ends on an undecided test.
            Status::MaxIterations | Status::NumericalError => Ok(false),
            other => Err(TerminalSetError::Lp(format!(
                "Clarabel returned {} on an LP of {} rows",
                other.as_str(),
                self.solver.qp().m()
            ))),
        }
    }
}
