//! The two QP formulations of an MPC problem and the interface they share.
//!
//! Both [`crate::sparse::SparseQp`] and [`crate::condensed::CondensedQp`]
//! produce a [`qp_backends::Qp`] (`½zᵀPz + qᵀz + c` s.t. `l ≤ Az ≤ u`) whose
//! objective is the cost J of formats.md exactly: no factor ½ is lost (P and
//! q carry a factor 2), and c holds the constant part, so that
//! `qp.objective(z) == problem.cost(inputs(z))` at every z whose states
//! follow the dynamics and whose slacks sit at their optimal values
//! (`s = max(0, lo − v, v − hi)`), which is what [`MpcFormulation::lift`]
//! builds.
//!
//! Both start z with the inputs u_0..u_{N−1} (so `u_0 = z[0..m]`); the
//! sparse one continues with x_1..x_N, both end with the slacks of the soft
//! constraints, ordered by step k = 1..N, and inside a step the slacks of the
//! state rows (in row order, rows with a finite bound only) before those of
//! the output rows.
//!
//! # The cost in LQ form
//!
//! Every stage is written as
//! `xᵀQₓx + 2xᵀSu + uᵀRᵤu + 2qₓᵀx + 2qᵤᵀu + const`:
//!
//! | tracking | Qₓ | S | Rᵤ | qₓ | qᵤ |
//! | --- | --- | --- | --- | --- | --- |
//! | state | Q | 0 | R | −Q r_k | −R ū_k |
//! | output | CᵀQC | CᵀQD | R + DᵀQD | −CᵀQ r_k | −DᵀQ r_k − R ū_k |
//!
//! and the terminal term as `xᵀPₓx + 2pₓᵀx + const`: `Pₓ = P, pₓ = −P r_N`
//! ([`Terminal::State`]); `Pₓ = CᵀPC, pₓ = −CᵀP r_N` ([`Terminal::Output`]);
//! `Pₓ = P, pₓ = −P x̄` with `x̄ = M r_N` ([`Terminal::OutputDare`]), where the
//! n×p matrix M (the state rows of the pseudo-inverse of
//! `[[A − I, B], [C, D]]` applied to `[0; I]`, same cut-off as
//! [`MpcProblem::steady_state`]) is computed once at build so that changing
//! r_N allocates nothing.
//!
//! The constants are never expanded: c is evaluated as the stage costs at
//! the point the formulation treats as the origin (see each module), which
//! avoids cancellation.
//!
//! # Per-step updates
//!
//! The matrices P and A never change after the build. The parameters x₀,
//! u_prev, r_0..r_N and ū_0..ū_{N−1} are stored in buffers made at build;
//! every setter validates its argument (length, finiteness, index), stores
//! it and recomputes, in place, the vectors that depend on it. The build
//! itself fills q, c, l, u with the same routines, so an updated QP equals a
//! freshly built one bitwise. Nothing on the update path allocates.

use nalgebra::{DMatrix, DVector};
use qp_backends::Qp;
use serde::{Deserialize, Serialize};

use crate::condensed::CondensedQp;
use crate::error::MpcError;
use crate::problem::{MpcProblem, SoftWeights, Terminal, Tracking};
use crate::sparse::SparseQp;

/// Which QP formulation of the MPC problem to build.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    PartialOrd,
    Ord,
    Serialize,
    Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum Formulation {
    /// States kept as variables, dynamics as equality rows: block-banded P and A.
    Sparse,
    /// States eliminated through the prediction matrices: dense P over the inputs.
    Condensed,
}

impl Formulation {
    /// Both formulations.
    pub const ALL: [Formulation; 2] = [Formulation::Sparse, Formulation::Condensed];

    /// The name used on the command line and in documents.
    pub fn name(self) -> &'static str {
        match self {
            Formulation::Sparse => "sparse",
            Formulation::Condensed => "condensed",
        }
    }
}

impl std::fmt::Display for Formulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What both formulations offer: the QP, the per-step updates and the map
/// from a QP solution back to inputs and states.
///
/// Object safe, so a caller may hold a `Box<dyn MpcFormulation>`; the
/// [`MpcQp`] enum is the usual run-time choice.
pub trait MpcFormulation {
    /// Which formulation this is.
    fn formulation(&self) -> Formulation;

    /// The QP, with the vectors of the current parameters.
    fn qp(&self) -> &Qp;

    /// Horizon N.
    fn horizon(&self) -> usize;

    /// Number of states n.
    fn n_states(&self) -> usize;

    /// Number of inputs m.
    fn n_inputs(&self) -> usize;

    /// The current x₀.
    fn x0(&self) -> &[f64];

    /// The current u_prev.
    fn u_prev(&self) -> &[f64];

    /// The current r_k (k = 0..=N), `None` past N.
    fn reference(&self, k: usize) -> Option<&[f64]>;

    /// The current ū_k (k = 0..N−1), `None` past N−1.
    fn u_reference(&self, k: usize) -> Option<&[f64]>;

    /// Sets the measured state x₀ (length n) and recomputes what depends on it.
    fn update_x0(&mut self, x0: &[f64]) -> Result<(), MpcError>;

    /// Sets the previous input u_prev (length m) and recomputes the rate bounds of step 0.
    fn update_u_prev(&mut self, u_prev: &[f64]) -> Result<(), MpcError>;

    /// Sets r_k (k = 0..=N; length n for state tracking, p for output tracking).
    fn set_reference(&mut self, k: usize, r: &[f64]) -> Result<(), MpcError>;

    /// Sets ū_k (k = 0..N−1, length m).
    fn set_u_reference(&mut self, k: usize, u: &[f64]) -> Result<(), MpcError>;

    /// Sets the whole reference window at once: `fill(k, r_k)` is called for
    /// k = 0..=N with the current r_k, to be overwritten in place; the QP is
    /// recomputed once. When an entry comes back non-finite nothing changes
    /// and an error is returned.
    fn set_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError>;

    /// Sets the whole input-reference window at once (k = 0..N−1), like
    /// [`MpcFormulation::set_references_with`].
    fn set_u_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError>;

    /// The inputs u_0..u_{N−1} held by z.
    fn inputs(&self, z: &[f64]) -> Result<Vec<DVector<f64>>, MpcError> {
        check_len("z", z.len(), self.qp().n())?;
        let m = self.n_inputs();
        Ok((0..self.horizon())
            .map(|k| DVector::from_column_slice(&z[k * m..(k + 1) * m]))
            .collect())
    }

    /// The states x_0..x_N of z (the condensed formulation rolls them out from x₀).
    fn states(&self, z: &[f64]) -> Result<Vec<DVector<f64>>, MpcError>;

    /// u_0 = z[0..m], borrowed: allocation-free.
    fn first_input<'z>(&self, z: &'z [f64]) -> Result<&'z [f64], MpcError> {
        check_len("z", z.len(), self.qp().n())?;
        Ok(&z[..self.n_inputs()])
    }

    /// The z of inputs u_0..u_{N−1}: states rolled out from x₀ (sparse) and
    /// slacks at their optimal values, so that `qp().objective(&lift(u))`
    /// equals `problem.cost(u)`.
    fn lift(&self, u: &[DVector<f64>]) -> Result<Vec<f64>, MpcError>;

    /// A warm start for the next sample: every block of z (inputs, states,
    /// slacks) moved one step earlier, the last one repeated. `out` has the
    /// length of z; allocation-free.
    fn shift(&self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError>;
}

/// The part of [`MpcFormulation`] both builders implement alike: the QP, the
/// sizes and the parameter setters over their `params: Params` and `qp: Qp`
/// fields, each setter followed by the refreshes (`refresh_free`,
/// `refresh_bounds`, `refresh_cost`) of what depends on it.
macro_rules! parameter_methods {
    () => {
        fn qp(&self) -> &Qp {
            &self.qp
        }
        fn horizon(&self) -> usize {
            self.params.horizon
        }
        fn n_states(&self) -> usize {
            self.params.n
        }
        fn n_inputs(&self) -> usize {
            self.params.m
        }
        fn x0(&self) -> &[f64] {
            &self.params.x0
        }
        fn u_prev(&self) -> &[f64] {
            &self.params.u_prev
        }
        fn reference(&self, k: usize) -> Option<&[f64]> {
            self.params.reference(k)
        }
        fn u_reference(&self, k: usize) -> Option<&[f64]> {
            self.params.u_reference(k)
        }
        fn update_x0(&mut self, x0: &[f64]) -> Result<(), MpcError> {
            self.params.set_x0(x0)?;
            self.refresh_free();
            self.refresh_bounds();
            self.refresh_cost();
            Ok(())
        }
        fn update_u_prev(&mut self, u_prev: &[f64]) -> Result<(), MpcError> {
            self.params.set_u_prev(u_prev)?;
            self.refresh_bounds();
            Ok(())
        }
        fn set_reference(&mut self, k: usize, r: &[f64]) -> Result<(), MpcError> {
            self.params.set_reference(k, r)?;
            self.refresh_cost();
            Ok(())
        }
        fn set_u_reference(&mut self, k: usize, u: &[f64]) -> Result<(), MpcError> {
            self.params.set_u_reference(k, u)?;
            self.refresh_cost();
            Ok(())
        }
        fn set_references_with(
            &mut self,
            fill: &mut dyn FnMut(usize, &mut [f64]),
        ) -> Result<(), MpcError> {
            self.params.set_references_with(fill)?;
            self.refresh_cost();
            Ok(())
        }
        fn set_u_references_with(
            &mut self,
            fill: &mut dyn FnMut(usize, &mut [f64]),
        ) -> Result<(), MpcError> {
            self.params.set_u_references_with(fill)?;
            self.refresh_cost();
            Ok(())
        }
    };
}
pub(crate) use parameter_methods;

/// A formulation chosen at run time.
#[derive(Debug, Clone)]
pub enum MpcQp {
    /// The sparse formulation.
    Sparse(SparseQp),
    /// The condensed formulation.
    Condensed(CondensedQp),
}

/// Builds the QP of `problem` in the chosen formulation.
pub fn build(problem: &MpcProblem, formulation: Formulation) -> Result<MpcQp, MpcError> {
    MpcQp::build(problem, formulation)
}

impl MpcQp {
    /// Builds the QP of `problem` in the chosen formulation.
    pub fn build(problem: &MpcProblem, formulation: Formulation) -> Result<Self, MpcError> {
        Ok(match formulation {
            Formulation::Sparse => MpcQp::Sparse(SparseQp::build(problem)?),
            Formulation::Condensed => MpcQp::Condensed(CondensedQp::build(problem)?),
        })
    }

    fn inner(&self) -> &dyn MpcFormulation {
        match self {
            MpcQp::Sparse(s) => s,
            MpcQp::Condensed(c) => c,
        }
    }

    fn inner_mut(&mut self) -> &mut dyn MpcFormulation {
        match self {
            MpcQp::Sparse(s) => s,
            MpcQp::Condensed(c) => c,
        }
    }
}

impl MpcFormulation for MpcQp {
    fn formulation(&self) -> Formulation {
        self.inner().formulation()
    }
    fn qp(&self) -> &Qp {
        self.inner().qp()
    }
    fn horizon(&self) -> usize {
        self.inner().horizon()
    }
    fn n_states(&self) -> usize {
        self.inner().n_states()
    }
    fn n_inputs(&self) -> usize {
        self.inner().n_inputs()
    }
    fn x0(&self) -> &[f64] {
        self.inner().x0()
    }
    fn u_prev(&self) -> &[f64] {
        self.inner().u_prev()
    }
    fn reference(&self, k: usize) -> Option<&[f64]> {
        self.inner().reference(k)
    }
    fn u_reference(&self, k: usize) -> Option<&[f64]> {
        self.inner().u_reference(k)
    }
    fn update_x0(&mut self, x0: &[f64]) -> Result<(), MpcError> {
        self.inner_mut().update_x0(x0)
    }
    fn update_u_prev(&mut self, u_prev: &[f64]) -> Result<(), MpcError> {
        self.inner_mut().update_u_prev(u_prev)
    }
    fn set_reference(&mut self, k: usize, r: &[f64]) -> Result<(), MpcError> {
        self.inner_mut().set_reference(k, r)
    }
    fn set_u_reference(&mut self, k: usize, u: &[f64]) -> Result<(), MpcError> {
        self.inner_mut().set_u_reference(k, u)
    }
    fn set_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError> {
        self.inner_mut().set_references_with(fill)
    }
    fn set_u_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError> {
        self.inner_mut().set_u_references_with(fill)
    }
    fn inputs(&self, z: &[f64]) -> Result<Vec<DVector<f64>>, MpcError> {
        self.inner().inputs(z)
    }
    fn states(&self, z: &[f64]) -> Result<Vec<DVector<f64>>, MpcError> {
        self.inner().states(z)
    }
    fn first_input<'z>(&self, z: &'z [f64]) -> Result<&'z [f64], MpcError> {
        self.inner().first_input(z)
    }
    fn lift(&self, u: &[DVector<f64>]) -> Result<Vec<f64>, MpcError> {
        self.inner().lift(u)
    }
    fn shift(&self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        self.inner().shift(z, out)
    }
}

// ---------------------------------------------------------------------------
// Shared machinery of the builders (crate-private).
// ---------------------------------------------------------------------------

pub(crate) fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), MpcError> {
    if got != expected {
        return Err(MpcError::DimensionMismatch {
            what,
            expected,
            got,
        });
    }
    Ok(())
}

pub(crate) fn check_vec(what: &'static str, v: &[f64], len: usize) -> Result<(), MpcError> {
    check_len(what, v.len(), len)?;
    match v.iter().position(|x| !x.is_finite()) {
        Some(index) => Err(MpcError::NonFinite { what, index }),
        None => Ok(()),
    }
}

fn shape_err(key: &str, expected: String, m: &DMatrix<f64>) -> MpcError {
    MpcError::Shape {
        key: key.to_string(),
        expected,
        got: format!("{}×{} matrix", m.nrows(), m.ncols()),
    }
}

fn check_mat(
    key: &str,
    m: &DMatrix<f64>,
    rows: usize,
    cols: usize,
    what: &str,
) -> Result<(), MpcError> {
    if m.nrows() != rows || m.ncols() != cols {
        return Err(shape_err(key, format!("{rows}×{cols} matrix ({what})"), m));
    }
    if m.iter().any(|v| !v.is_finite()) {
        return Err(MpcError::Invalid {
            key: key.to_string(),
            reason: "holds a non-finite number".into(),
        });
    }
    Ok(())
}

fn check_dvec(key: &str, v: &DVector<f64>, len: usize, allow_inf: bool) -> Result<(), MpcError> {
    if v.len() != len {
        return Err(MpcError::Shape {
            key: key.to_string(),
            expected: format!("vector of length {len}"),
            got: format!("length {}", v.len()),
        });
    }
    if v.iter()
        .any(|x| x.is_nan() || (!allow_inf && x.is_infinite()))
    {
        return Err(MpcError::Invalid {
            key: key.to_string(),
            reason: "holds a non-finite number".into(),
        });
    }
    Ok(())
}

/// Checks every shape the builders and the Riccati recursion rely on, so that
/// a hand-made (not parsed) problem cannot make them panic.
pub(crate) fn check_problem(pb: &MpcProblem) -> Result<(), MpcError> {
    let (n, m) = (pb.model.a.nrows(), pb.model.b.ncols());
    if pb.horizon == 0 {
        return Err(MpcError::Invalid {
            key: "horizon".into(),
            reason: "must be at least 1".into(),
        });
    }
    check_mat("model.A", &pb.model.a, n, n, "n×n")?;
    check_mat("model.B", &pb.model.b, n, m, "n×m")?;
    let p = pb.model.p();
    if let Some(c) = &pb.model.c {
        check_mat("model.C", c, p, n, "p×n")?;
    }
    if let Some(d) = &pb.model.d {
        check_mat("model.D", d, p, m, "p×m")?;
    }
    let needs_c = pb.track == Tracking::Output
        || matches!(
            pb.terminal,
            Terminal::Output { .. } | Terminal::OutputDare { .. }
        )
        || pb.constraints.y_min.is_some()
        || pb.constraints.y_max.is_some();
    if needs_c {
        pb.model.c_or_err("output tracking or output bounds")?;
    }
    let rl = pb.reference_len();
    check_mat("cost.Q", &pb.q, rl, rl, "n×n or p×p")?;
    check_mat("cost.R", &pb.r, m, m, "m×m")?;
    match &pb.terminal {
        Terminal::State { p: pt } | Terminal::OutputDare { p: pt } => {
            check_mat("cost.P", pt, n, n, "n×n")?
        }
        Terminal::Output { p: pt } => check_mat("cost.P", pt, p, p, "p×p")?,
    }
    if matches!(pb.terminal, Terminal::State { .. }) && rl != n {
        return Err(MpcError::Invalid {
            key: "cost.P".into(),
            reason: "a state terminal term needs state references (length n)".into(),
        });
    }
    if matches!(
        pb.terminal,
        Terminal::Output { .. } | Terminal::OutputDare { .. }
    ) && rl != p
    {
        return Err(MpcError::Invalid {
            key: "cost.P".into(),
            reason: "an output terminal term needs output references (length p)".into(),
        });
    }
    check_dvec("x0", &pb.x0, n, false)?;
    check_dvec("u_prev", &pb.u_prev, m, false)?;
    for r in &pb.reference {
        check_dvec("reference", r, rl, false)?;
    }
    for u in &pb.u_reference {
        check_dvec("u_reference", u, m, false)?;
    }
    let c = &pb.constraints;
    for (key, v, len) in [
        ("constraints.u_min", &c.u_min, m),
        ("constraints.u_max", &c.u_max, m),
        ("constraints.du_min", &c.du_min, m),
        ("constraints.du_max", &c.du_max, m),
        ("constraints.x_min", &c.x_min, n),
        ("constraints.x_max", &c.x_max, n),
        ("constraints.y_min", &c.y_min, p),
        ("constraints.y_max", &c.y_max, p),
    ] {
        if let Some(v) = v {
            check_dvec(key, v, len, true)?;
        }
    }
    for (key, w) in [
        ("constraints.soft.x", &c.soft_x),
        ("constraints.soft.y", &c.soft_y),
    ] {
        if let Some(w) = w {
            if !(w.l1.is_finite() && w.l2.is_finite() && w.l1 >= 0.0 && w.l2 >= 0.0) {
                return Err(MpcError::Invalid {
                    key: key.into(),
                    reason: "weights must be finite and nonnegative".into(),
                });
            }
        }
    }
    Ok(())
}

/// y = A x (overwrite) or y += A x, with A column-major.
pub(crate) fn mat_vec(a: &DMatrix<f64>, x: &[f64], y: &mut [f64], accumulate: bool) {
    if !accumulate {
        y.iter_mut().for_each(|v| *v = 0.0);
    }
    let nr = a.nrows();
    for (j, col) in a
        .as_slice()
        .chunks_exact(nr.max(1))
        .enumerate()
        .take(a.ncols())
    {
        let xj = x[j];
        for i in 0..nr {
            y[i] += col[i] * xj;
        }
    }
}

/// y = Aᵀ x (overwrite) or y += Aᵀ x.
pub(crate) fn mat_tr_vec(a: &DMatrix<f64>, x: &[f64], y: &mut [f64], accumulate: bool) {
    let nr = a.nrows();
    for j in 0..a.ncols() {
        let col = &a.as_slice()[j * nr..(j + 1) * nr];
        let mut acc = 0.0;
        for i in 0..nr {
            acc += col[i] * x[i];
        }
        if accumulate {
            y[j] += acc;
        } else {
            y[j] = acc;
        }
    }
}

/// eᵀ W e.
pub(crate) fn quad(w: &DMatrix<f64>, e: &[f64]) -> f64 {
    let nr = w.nrows();
    let mut acc = 0.0;
    for j in 0..w.ncols() {
        let col = &w.as_slice()[j * nr..(j + 1) * nr];
        let mut cj = 0.0;
        for i in 0..nr {
            cj += col[i] * e[i];
        }
        acc += cj * e[j];
    }
    acc
}

/// Which terminal term, with the data the linear term needs.
#[derive(Debug, Clone)]
pub(crate) enum TermKind {
    /// (x_N − r_N)ᵀP(x_N − r_N).
    State,
    /// (C x_N − r_N)ᵀP(C x_N − r_N).
    Output,
    /// (x_N − M r_N)ᵀP(x_N − M r_N); M is n×p.
    Dare(DMatrix<f64>),
}

/// The cost of the problem in LQ form (see the module docs), with scratch
/// buffers so that its linear terms and values are computed without allocating.
#[derive(Debug, Clone)]
pub(crate) struct LqCost {
    pub n: usize,
    pub rl: usize,
    track: Tracking,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
    /// Terminal weight as given (n×n or p×p).
    p_term: DMatrix<f64>,
    term: TermKind,
    /// Stage state weight Qₓ.
    pub qx: DMatrix<f64>,
    /// Cross weight S (n×m).
    pub s: DMatrix<f64>,
    /// Input weight Rᵤ.
    pub ru: DMatrix<f64>,
    /// Terminal state weight Pₓ.
    pub px: DMatrix<f64>,
    /// Scratch of length max(n, p).
    e: Vec<f64>,
    /// Scratch of length max(n, p).
    w: Vec<f64>,
}

impl LqCost {
    /// The LQ form of `pb` (assumed checked by [`check_problem`]).
    pub fn new(pb: &MpcProblem) -> Self {
        let (n, m, p) = (pb.n(), pb.m(), pb.p());
        let c = pb.model.c.clone().unwrap_or_else(|| DMatrix::zeros(0, n));
        let d = pb
            .model
            .d
            .clone()
            .unwrap_or_else(|| DMatrix::zeros(c.nrows(), m));
        let (qx, s, ru) = match pb.track {
            Tracking::State => (pb.q.clone(), DMatrix::zeros(n, m), pb.r.clone()),
            Tracking::Output => {
                let qc = &pb.q * &c;
                let qd = &pb.q * &d;
                let qx = c.transpose() * &qc;
                let s = c.transpose() * &qd;
                let ru = &pb.r + d.transpose() * &qd;
                (symmetrized(qx), s, symmetrized(ru))
            }
        };
        let (p_term, px, term) = match &pb.terminal {
            Terminal::State { p: pt } => (pt.clone(), pt.clone(), TermKind::State),
            Terminal::Output { p: pt } => {
                let px = symmetrized(c.transpose() * pt * &c);
                (pt.clone(), px, TermKind::Output)
            }
            Terminal::OutputDare { p: pt } => {
                (pt.clone(), pt.clone(), TermKind::Dare(steady_state_map(pb)))
            }
        };
        let len = n.max(p).max(1);
        Self {
            n,
            rl: pb.reference_len(),
            track: pb.track,
            q: pb.q.clone(),
            r: pb.r.clone(),
            c,
            d,
            p_term,
            term,
            qx,
            s,
            ru,
            px,
            e: vec![0.0; len],
            w: vec![0.0; len],
        }
    }

    /// qx ← qₓ(r), qu ← qᵤ(r, ū) of one stage.
    pub fn stage_linear(&mut self, r: &[f64], ub: &[f64], qx: &mut [f64], qu: &mut [f64]) {
        match self.track {
            Tracking::State => {
                mat_vec(&self.q, r, qx, false);
                qx.iter_mut().for_each(|v| *v = -*v);
                mat_vec(&self.r, ub, qu, false);
                qu.iter_mut().for_each(|v| *v = -*v);
            }
            Tracking::Output => {
                let p = self.rl;
                let w = &mut self.w[..p];
                mat_vec(&self.q, r, w, false);
                mat_tr_vec(&self.c, w, qx, false);
                qx.iter_mut().for_each(|v| *v = -*v);
                mat_tr_vec(&self.d, w, qu, false);
                mat_vec(&self.r, ub, qu, true);
                qu.iter_mut().for_each(|v| *v = -*v);
            }
        }
    }

    /// px ← pₓ(r_N) of the terminal term.
    pub fn terminal_linear(&mut self, r: &[f64], px: &mut [f64]) {
        match &self.term {
            TermKind::State => mat_vec(&self.p_term, r, px, false),
            TermKind::Output => {
                let w = &mut self.w[..self.rl];
                mat_vec(&self.p_term, r, w, false);
                mat_tr_vec(&self.c, w, px, false);
            }
            TermKind::Dare(map) => {
                let w = &mut self.w[..self.n];
                mat_vec(map, r, w, false);
                mat_vec(&self.p_term, w, px, false);
            }
        }
        px.iter_mut().for_each(|v| *v = -*v);
    }

    /// The stage cost at state x and input 0: (e)ᵀQ(e) + ūᵀRū, e = x − r or C x − r.
    pub fn stage_value_at_zero_input(&mut self, x: &[f64], r: &[f64], ub: &[f64]) -> f64 {
        let rl = self.rl;
        let e = &mut self.e[..rl];
        match self.track {
            Tracking::State => e.copy_from_slice(x),
            Tracking::Output => mat_vec(&self.c, x, e, false),
        }
        for i in 0..rl {
            e[i] -= r[i];
        }
        quad(&self.q, e) + quad(&self.r, ub)
    }

    /// The terminal term at x_N = x.
    pub fn terminal_value(&mut self, x: &[f64], r: &[f64]) -> f64 {
        match &self.term {
            TermKind::State => {
                let e = &mut self.e[..self.n];
                for i in 0..self.n {
                    e[i] = x[i] - r[i];
                }
                quad(&self.p_term, e)
            }
            TermKind::Output => {
                let e = &mut self.e[..self.rl];
                mat_vec(&self.c, x, e, false);
                for i in 0..self.rl {
                    e[i] -= r[i];
                }
                quad(&self.p_term, e)
            }
            TermKind::Dare(map) => {
                let e = &mut self.e[..self.n];
                mat_vec(map, r, e, false);
                for i in 0..self.n {
                    e[i] = x[i] - e[i];
                }
                quad(&self.p_term, e)
            }
        }
    }
}

fn symmetrized(m: DMatrix<f64>) -> DMatrix<f64> {
    (&m + m.transpose()) * 0.5
}

/// M (n×p): x̄ = M r, the state part of the minimum-norm least-squares
/// solution of `(A − I)x̄ + B u_s = 0, C x̄ + D u_s = r` (the cut-off of
/// [`MpcProblem::steady_state`]).
fn steady_state_map(pb: &MpcProblem) -> DMatrix<f64> {
    let (n, m, p) = (pb.n(), pb.m(), pb.p());
    let c = pb.model.c.clone().unwrap_or_else(|| DMatrix::zeros(0, n));
    let d = pb.model.d_or_zero();
    let mut mat = DMatrix::zeros(n + p, n + m);
    mat.view_mut((0, 0), (n, n))
        .copy_from(&(&pb.model.a - DMatrix::identity(n, n)));
    mat.view_mut((0, n), (n, m)).copy_from(&pb.model.b);
    mat.view_mut((n, 0), (p, n)).copy_from(&c);
    mat.view_mut((n, n), (p, m)).copy_from(&d);
    let mut rhs = DMatrix::zeros(n + p, p);
    rhs.view_mut((n, 0), (p, p)).fill_with_identity();
    let svd = mat.svd(true, true);
    let smax = svd.singular_values.iter().cloned().fold(0.0, f64::max);
    let eps = (n + m).max(n + p) as f64 * f64::EPSILON * smax;
    match svd.solve(&rhs, eps) {
        Ok(sol) => sol.rows(0, n).into_owned(),
        Err(_) => DMatrix::zeros(n, p),
    }
}

/// The per-step parameters, stored flat in buffers made at build.
#[derive(Debug, Clone)]
pub(crate) struct Params {
    pub n: usize,
    pub m: usize,
    pub rl: usize,
    pub horizon: usize,
    pub x0: Vec<f64>,
    pub u_prev: Vec<f64>,
    /// r_0..r_N, each of length rl.
    pub refs: Vec<f64>,
    /// ū_0..ū_{N−1}, each of length m.
    pub urefs: Vec<f64>,
    /// Scratch of the window setters (length of `refs`, of `urefs`).
    refs_scratch: Vec<f64>,
    urefs_scratch: Vec<f64>,
}

impl Params {
    pub fn new(pb: &MpcProblem) -> Self {
        let (n, m, rl, nh) = (pb.n(), pb.m(), pb.reference_len(), pb.horizon);
        let mut refs = Vec::with_capacity((nh + 1) * rl);
        for k in 0..=nh {
            refs.extend(pb.reference_at(k).iter());
        }
        let mut urefs = Vec::with_capacity(nh * m);
        for k in 0..nh {
            urefs.extend(pb.u_reference_at(k).iter());
        }
        Self {
            n,
            m,
            rl,
            horizon: nh,
            x0: pb.x0.as_slice().to_vec(),
            u_prev: pb.u_prev.as_slice().to_vec(),
            refs_scratch: refs.clone(),
            urefs_scratch: urefs.clone(),
            refs,
            urefs,
        }
    }

    pub fn r(&self, k: usize) -> &[f64] {
        &self.refs[k * self.rl..(k + 1) * self.rl]
    }

    pub fn ub(&self, k: usize) -> &[f64] {
        &self.urefs[k * self.m..(k + 1) * self.m]
    }

    pub fn reference(&self, k: usize) -> Option<&[f64]> {
        (k <= self.horizon).then(|| self.r(k))
    }

    pub fn u_reference(&self, k: usize) -> Option<&[f64]> {
        (k < self.horizon).then(|| self.ub(k))
    }

    pub fn set_x0(&mut self, x0: &[f64]) -> Result<(), MpcError> {
        check_vec("x0", x0, self.n)?;
        self.x0.copy_from_slice(x0);
        Ok(())
    }

    pub fn set_u_prev(&mut self, u: &[f64]) -> Result<(), MpcError> {
        check_vec("u_prev", u, self.m)?;
        self.u_prev.copy_from_slice(u);
        Ok(())
    }

    pub fn set_reference(&mut self, k: usize, r: &[f64]) -> Result<(), MpcError> {
        if k > self.horizon {
            return Err(MpcError::Invalid {
                key: "reference".into(),
                reason: format!("step {k} is past the horizon N = {}", self.horizon),
            });
        }
        check_vec("reference", r, self.rl)?;
        let rl = self.rl;
        self.refs[k * rl..(k + 1) * rl].copy_from_slice(r);
        Ok(())
    }

    pub fn set_u_reference(&mut self, k: usize, u: &[f64]) -> Result<(), MpcError> {
        if k >= self.horizon {
            return Err(MpcError::Invalid {
                key: "u_reference".into(),
                reason: format!(
                    "step {k} is past the last input step N − 1 = {}",
                    self.horizon - 1
                ),
            });
        }
        check_vec("u_reference", u, self.m)?;
        let m = self.m;
        self.urefs[k * m..(k + 1) * m].copy_from_slice(u);
        Ok(())
    }

    pub fn set_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError> {
        window(
            &mut self.refs,
            &mut self.refs_scratch,
            self.rl,
            "reference",
            fill,
        )
    }

    pub fn set_u_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError> {
        window(
            &mut self.urefs,
            &mut self.urefs_scratch,
            self.m,
            "u_reference",
            fill,
        )
    }
}

fn window(
    live: &mut Vec<f64>,
    scratch: &mut Vec<f64>,
    len: usize,
    what: &'static str,
    fill: &mut dyn FnMut(usize, &mut [f64]),
) -> Result<(), MpcError> {
    scratch.copy_from_slice(live);
    if len > 0 {
        for (k, chunk) in scratch.chunks_exact_mut(len).enumerate() {
            fill(k, chunk);
        }
    }
    if let Some(index) = scratch.iter().position(|v| !v.is_finite()) {
        return Err(MpcError::NonFinite { what, index });
    }
    std::mem::swap(live, scratch);
    Ok(())
}

/// Lower and upper bounds of a family, ±∞ for an absent side.
#[derive(Debug, Clone)]
pub(crate) struct FamilyBounds {
    pub lo: Vec<f64>,
    pub hi: Vec<f64>,
    /// Rows with at least one finite side.
    pub rows: Vec<usize>,
}

impl FamilyBounds {
    pub fn new(lo: &Option<DVector<f64>>, hi: &Option<DVector<f64>>, len: usize) -> Self {
        let lo: Vec<f64> = lo
            .as_ref()
            .map_or_else(|| vec![f64::NEG_INFINITY; len], |v| v.as_slice().to_vec());
        let hi: Vec<f64> = hi
            .as_ref()
            .map_or_else(|| vec![f64::INFINITY; len], |v| v.as_slice().to_vec());
        let rows = (0..len)
            .filter(|&i| lo[i].is_finite() || hi[i].is_finite())
            .collect();
        Self { lo, hi, rows }
    }
}

/// The state or the output family of bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Family {
    State,
    Output,
}

/// What is added to a row's constant bounds at each refresh.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Shift {
    /// Constant bounds.
    None,
    /// `+ u_prev[i]` (rate bound of step 0).
    UPrev(usize),
    /// `+ x̃_k[i]`, x̃ the free response A^k x₀ (sparse dynamics of step 0: `+ (A x₀)_i`).
    PlusFree(usize, usize),
    /// `− x̃_k[i]` (condensed state rows).
    MinusFree(usize, usize),
    /// `− (C x̃_k)[i]` (condensed output rows).
    MinusFreeOutput(usize, usize),
}

/// One constraint row's constant bounds and how they move with the parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BoundRow {
    pub lo: f64,
    pub hi: f64,
    pub shift: Shift,
}

/// Triplets of A and the bound rows, gathered at build.
#[derive(Debug, Default)]
pub(crate) struct Rows {
    pub rows: Vec<usize>,
    pub cols: Vec<usize>,
    pub vals: Vec<f64>,
    pub bounds: Vec<BoundRow>,
}

impl Rows {
    /// The builder's QP: P, these rows as A over `nz` variables, and the
    /// vectors (q, c, l, u) left at placeholders for the builder's refreshes.
    pub fn assemble(
        &self,
        p_mat: qp_backends::CscMatrix,
        nz: usize,
        name: &str,
    ) -> Result<Qp, MpcError> {
        let nrows = self.bounds.len();
        let a_mat = qp_backends::CscMatrix::from_triplets(
            "A", nrows, nz, &self.rows, &self.cols, &self.vals,
        )?;
        Ok(Qp::new(
            p_mat,
            vec![0.0; nz],
            0.0,
            a_mat,
            vec![f64::NEG_INFINITY; nrows],
            vec![f64::INFINITY; nrows],
        )?
        .with_name(name))
    }

    /// Appends a row with the given entries (exact zeros dropped).
    pub fn push(&mut self, entries: &[(usize, f64)], lo: f64, hi: f64, shift: Shift) {
        let row = self.bounds.len();
        for &(col, val) in entries {
            if val != 0.0 {
                self.rows.push(row);
                self.cols.push(col);
                self.vals.push(val);
            }
        }
        self.bounds.push(BoundRow { lo, hi, shift });
    }

    /// Rows of the input and rate bounds, k = 0..N−1 (inputs are z[k m + i]).
    pub fn push_input_rows(
        &mut self,
        horizon: usize,
        m: usize,
        ub: &FamilyBounds,
        dub: &FamilyBounds,
    ) {
        for k in 0..horizon {
            for &i in &ub.rows {
                self.push(&[(k * m + i, 1.0)], ub.lo[i], ub.hi[i], Shift::None);
            }
            for &i in &dub.rows {
                if k == 0 {
                    self.push(&[(i, 1.0)], dub.lo[i], dub.hi[i], Shift::UPrev(i));
                } else {
                    self.push(
                        &[((k - 1) * m + i, -1.0), (k * m + i, 1.0)],
                        dub.lo[i],
                        dub.hi[i],
                        Shift::None,
                    );
                }
            }
        }
    }

    /// Rows of the state and output bounds, k = 1..N, hard or soft, then the
    /// rows s ≥ 0. `expr(family, k, i, out)` writes the entries of row i of
    /// x_k or y_k into `out`; `shift(family, k, i)` says how its bounds move.
    pub fn push_state_output_rows(
        &mut self,
        soft: &SoftLayout,
        xb: &FamilyBounds,
        yb: &FamilyBounds,
        horizon: usize,
        mut expr: impl FnMut(Family, usize, usize, &mut Vec<(usize, f64)>),
        shift: impl Fn(Family, usize, usize) -> Shift,
    ) {
        let mut entries = Vec::new();
        for k in 1..=horizon {
            let mut slack = soft.first_col(k);
            for (family, fb, is_soft) in [
                (Family::State, xb, soft.x.is_some()),
                (Family::Output, yb, soft.y.is_some()),
            ] {
                for &i in &fb.rows {
                    entries.clear();
                    expr(family, k, i, &mut entries);
                    let sh = shift(family, k, i);
                    if is_soft {
                        let n0 = entries.len();
                        if fb.lo[i].is_finite() {
                            entries.push((slack, 1.0));
                            self.push(&entries, fb.lo[i], f64::INFINITY, sh);
                            entries.truncate(n0);
                        }
                        if fb.hi[i].is_finite() {
                            entries.push((slack, -1.0));
                            self.push(&entries, f64::NEG_INFINITY, fb.hi[i], sh);
                        }
                        slack += 1;
                    } else {
                        self.push(&entries, fb.lo[i], fb.hi[i], sh);
                    }
                }
            }
        }
        for j in 0..soft.total() {
            self.push(&[(soft.offset + j, 1.0)], 0.0, f64::INFINITY, Shift::None);
        }
    }
}

/// Where the slacks of the soft constraints live in z, and what they cost.
#[derive(Debug, Clone)]
pub(crate) struct SoftLayout {
    /// Index of the first slack in z.
    pub offset: usize,
    /// Horizon N.
    pub horizon: usize,
    /// Soft state weights and the state rows that get a slack.
    pub x: Option<(SoftWeights, Vec<usize>)>,
    /// Soft output weights and the output rows that get a slack.
    pub y: Option<(SoftWeights, Vec<usize>)>,
}

impl SoftLayout {
    pub fn new(pb: &MpcProblem, offset: usize, xb: &FamilyBounds, yb: &FamilyBounds) -> Self {
        let c = &pb.constraints;
        Self {
            offset,
            horizon: pb.horizon,
            x: c.soft_x.map(|w| (w, xb.rows.clone())),
            y: c.soft_y.map(|w| (w, yb.rows.clone())),
        }
    }

    /// Slacks per step.
    pub fn per_step(&self) -> usize {
        self.x.as_ref().map_or(0, |x| x.1.len()) + self.y.as_ref().map_or(0, |y| y.1.len())
    }

    /// All slacks.
    pub fn total(&self) -> usize {
        self.per_step() * self.horizon
    }

    /// z index of the first slack of step k (1..=N).
    pub fn first_col(&self, k: usize) -> usize {
        self.offset + (k - 1) * self.per_step()
    }

    /// Diagonal P entries (2·l2) and q entries (l1) of the slacks, in z order of one step.
    pub fn weights_per_step(&self) -> Vec<SoftWeights> {
        let mut w = Vec::new();
        if let Some((wx, rows)) = &self.x {
            w.extend(rows.iter().map(|_| *wx));
        }
        if let Some((wy, rows)) = &self.y {
            w.extend(rows.iter().map(|_| *wy));
        }
        w
    }

    /// Fills the slacks of z at their optimal values for states x_0..x_N and inputs u.
    pub fn fill_optimal(
        &self,
        pb_c: &DMatrix<f64>,
        pb_d: &DMatrix<f64>,
        xb: &FamilyBounds,
        yb: &FamilyBounds,
        x: &[DVector<f64>],
        u: &[DVector<f64>],
        z: &mut [f64],
    ) {
        let opt = |v: f64, lo: f64, hi: f64| (lo - v).max(v - hi).max(0.0);
        for k in 1..=self.horizon {
            let mut col = self.first_col(k);
            if let Some((_, rows)) = &self.x {
                for &i in rows {
                    z[col] = opt(x[k][i], xb.lo[i], xb.hi[i]);
                    col += 1;
                }
            }
            if let Some((_, rows)) = &self.y {
                let mut y = pb_c * &x[k];
                if k < self.horizon && pb_d.nrows() == y.len() {
                    y += pb_d * &u[k];
                }
                for &i in rows {
                    z[col] = opt(y[i], yb.lo[i], yb.hi[i]);
                    col += 1;
                }
            }
        }
    }
}

/// Recomputes l and u from the constant bounds of each row and the current
/// parameters; `free` holds x̃_k = A^k x₀ at `free[k n..]`, `free_y` holds
/// C x̃_k at `free_y[k p..]`.
pub(crate) fn refresh_bounds(
    rows: &[BoundRow],
    u_prev: &[f64],
    free: &[f64],
    n: usize,
    free_y: &[f64],
    p: usize,
    l: &mut [f64],
    u: &mut [f64],
) {
    for (row, b) in rows.iter().enumerate() {
        let v = match b.shift {
            Shift::None => 0.0,
            Shift::UPrev(i) => u_prev[i],
            Shift::PlusFree(k, i) => free[k * n + i],
            Shift::MinusFree(k, i) => -free[k * n + i],
            Shift::MinusFreeOutput(k, i) => -free_y[k * p + i],
        };
        l[row] = b.lo + v;
        u[row] = b.hi + v;
    }
}

/// Moves each block of z one step earlier, the last block repeated:
/// `blocks` lists (offset, size, count).
pub(crate) fn shift_blocks(
    z: &[f64],
    out: &mut [f64],
    blocks: &[(usize, usize, usize)],
) -> Result<(), MpcError> {
    check_len("shift output", out.len(), z.len())?;
    for &(off, size, count) in blocks {
        for k in 0..count {
            let src = off + (k + 1).min(count - 1) * size;
            let dst = off + k * size;
            out[dst..dst + size].copy_from_slice(&z[src..src + size]);
        }
    }
    Ok(())
}

/// Checks a list of N inputs of length m.
pub(crate) fn check_inputs(u: &[DVector<f64>], horizon: usize, m: usize) -> Result<(), MpcError> {
    check_len("inputs", u.len(), horizon)?;
    for uk in u {
        check_vec("inputs", uk.as_slice(), m)?;
    }
    Ok(())
}

/// x_0..x_N rolled out from x₀.
pub(crate) fn rollout(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    x0: &[f64],
    u: &[DVector<f64>],
) -> Vec<DVector<f64>> {
    let mut x = Vec::with_capacity(u.len() + 1);
    let mut cur = DVector::from_column_slice(x0);
    for uk in u {
        let next = a * &cur + b * uk;
        x.push(std::mem::replace(&mut cur, next));
    }
    x.push(cur);
    x
}
