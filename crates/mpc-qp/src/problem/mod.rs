//! The MPC problem (3) with its extensions (formats.md, `mpc-problem/1`):
//! its types, the facts derived from it (rollout, outputs, the cost J, the
//! steady state, the output-tracking weights), each computed here only, and
//! in [`validate`] the one validator every reader and builder calls.
//!
//! Index convention: x_0 is measured, u_0..u_{N−1} are decided, x_1..x_N follow
//! from the model. Outputs y_k = C x_k + D u_k for k < N, y_N = C x_N.

use nalgebra::{DMatrix, DVector};

use crate::model::Model;
use crate::offset_free::OffsetFree;
use crate::terminal_set::InvariantSet;

pub mod range;
pub mod validate;

/// What the stage cost tracks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tracking {
    /// (x_k − r_k)ᵀQ(x_k − r_k); references have length n.
    State,
    /// (y_k − r_k)ᵀQ(y_k − r_k); references have length p.
    Output,
}

/// The terminal term of the cost.
#[derive(Debug, Clone, PartialEq)]
pub enum Terminal {
    /// (x_N − r_N)ᵀP(x_N − r_N): state tracking (P given, the default Q, or the DARE solution).
    State {
        /// n×n, symmetric PSD.
        p: DMatrix<f64>,
    },
    /// (y_N − r_N)ᵀP(y_N − r_N) with y_N = C x_N: output tracking with P given or the default Q.
    Output {
        /// p×p, symmetric PSD.
        p: DMatrix<f64>,
    },
    /// (x_N − x̄)ᵀP(x_N − x̄): output tracking with `"dare"`; P is the DARE solution of the
    /// cross-term LQ problem and x̄ the steady state for r_N (see [`MpcProblem::steady_state`]).
    OutputDare {
        /// n×n, the stabilizing DARE solution.
        p: DMatrix<f64>,
    },
}

/// Weights of a soft constraint family: l1·s + l2·s² per slack.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftWeights {
    /// Linear weight (≥ 0).
    pub l1: f64,
    /// Quadratic weight (≥ 0).
    pub l2: f64,
}

/// Bounds of the problem; every vector holds ±∞ for an unbounded side.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Constraints {
    /// Bounds on u_k, k = 0..N−1 (length m each).
    pub u_min: Option<DVector<f64>>,
    /// Upper input bound.
    pub u_max: Option<DVector<f64>>,
    /// Bounds on u_k − u_{k−1}, k = 0..N−1, u_{−1} = `u_prev`.
    pub du_min: Option<DVector<f64>>,
    /// Upper rate bound.
    pub du_max: Option<DVector<f64>>,
    /// Bounds on x_k, k = 1..N (length n).
    pub x_min: Option<DVector<f64>>,
    /// Upper state bound.
    pub x_max: Option<DVector<f64>>,
    /// Bounds on y_k, k = 1..N (length p).
    pub y_min: Option<DVector<f64>>,
    /// Upper output bound.
    pub y_max: Option<DVector<f64>>,
    /// Soft state bounds: one slack per step k = 1..N and per row with a finite bound.
    pub soft_x: Option<SoftWeights>,
    /// Soft output bounds.
    pub soft_y: Option<SoftWeights>,
}

/// A validated MPC problem: every shape checked, the model in discrete time.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcProblem {
    /// Name carried into solution documents.
    pub name: String,
    /// The discrete-time model (already discretized when given in continuous time).
    pub model: Model,
    /// Horizon N ≥ 1.
    pub horizon: usize,
    /// State or output tracking.
    pub track: Tracking,
    /// Stage weight Q (n×n or p×p), symmetric PSD.
    pub q: DMatrix<f64>,
    /// Input weight R (m×m), symmetric positive definite.
    pub r: DMatrix<f64>,
    /// Terminal term.
    pub terminal: Terminal,
    /// Bounds and soft constraints.
    pub constraints: Constraints,
    /// Measured state x_0.
    pub x0: DVector<f64>,
    /// Input applied at the previous sample (for rate bounds).
    pub u_prev: DVector<f64>,
    /// References r_0, r_1, ... (last entry held); empty means zeros.
    pub reference: Vec<DVector<f64>>,
    /// Input references ū_0, ū_1, ... (last entry held); empty means zeros.
    pub u_reference: Vec<DVector<f64>>,
    /// The terminal set x_N ∈ {x : H x ≤ h} imposed as hard rows (`"terminal":
    /// {"set": "lqr-invariant"}`: the set of [`crate::terminal_set::lqr_invariant_set`]);
    /// `None` for no terminal constraint.
    pub terminal_set: Option<InvariantSet>,
    /// Offset-free tracking (`offset_free`): the disturbance model and the
    /// noise of its Kalman filter ([`crate::offset_free`]); `None` for none.
    pub offset_free: Option<OffsetFree>,
    /// Move blocking (`move_blocking`): block lengths b₁, …, b_k ≥ 1 with
    /// Σ b_i = N, the input held constant within each block; `None` for one
    /// input per step.
    pub move_blocking: Option<Vec<usize>>,
}

impl MpcProblem {
    /// Number of states n.
    pub fn n(&self) -> usize {
        self.model.n()
    }
    /// Number of inputs m.
    pub fn m(&self) -> usize {
        self.model.m()
    }
    /// Number of outputs p (0 without C).
    pub fn p(&self) -> usize {
        self.model.p()
    }
    /// Length of a reference vector: n for state tracking, p for output tracking.
    pub fn reference_len(&self) -> usize {
        match self.track {
            Tracking::State => self.n(),
            Tracking::Output => self.p(),
        }
    }

    /// r_k: entry k of the reference list, the last entry held past its end,
    /// zeros when the list is empty.
    pub fn reference_at(&self, k: usize) -> DVector<f64> {
        held(&self.reference, k, self.reference_len())
    }

    /// ū_k: entry k of the input reference list, held like the reference;
    /// with `offset_free`, the input u_s of the steady-state target of r_k at
    /// a zero disturbance estimate (the offset-free controller replaces it
    /// at every step with the target of its estimate).
    pub fn u_reference_at(&self, k: usize) -> DVector<f64> {
        match self.offset_free {
            None => held(&self.u_reference, k, self.m()),
            Some(_) => {
                let (n, m, p) = (self.n(), self.m(), self.p());
                let r = self.reference_at(k);
                if r.len() != p {
                    return DVector::zeros(m);
                }
                let pinv = self.steady_state_pinv();
                pinv.view((n, n), (m, p)) * r
            }
        }
    }

    /// The state trajectory x_0..x_N produced by inputs u_0..u_{N−1} from x_0.
    pub fn rollout(&self, u: &[DVector<f64>]) -> Vec<DVector<f64>> {
        self.model.rollout(self.x0.as_slice(), u)
    }

    /// y_k = C x_k + D u_k (k < N), or C x_N when `u` is `None`.
    pub fn output(&self, x: &DVector<f64>, u: Option<&DVector<f64>>) -> DVector<f64> {
        let c = self
            .model
            .c
            .as_ref()
            .expect("output() needs C; validated problems with outputs have it");
        let mut y = c * x;
        if let (Some(d), Some(u)) = (self.model.d.as_ref(), u) {
            y += d * u;
        }
        y
    }

    /// The steady state x̄ for an output reference r: the state part of the
    /// minimum-norm least-squares solution (x̄, u_s) of
    /// `(A − I) x̄ + B u_s = 0`, `C x̄ + D u_s = r`, singular values below
    /// `max(n+m, n+p)·ε·σ_max` dropped (formats.md, output tracking with `"dare"`);
    /// `x̄ = M r` with M of [`MpcProblem::steady_state_map`].
    pub fn steady_state(&self, r: &DVector<f64>) -> DVector<f64> {
        self.steady_state_map() * r
    }

    /// The n×p map M of the steady state, `x̄ = M r`: the state rows of the
    /// pseudo-inverse of `[[A − I, B], [C, D]]` applied to `[0; I]` (the
    /// cut-off of [`MpcProblem::steady_state`]; zero when the SVD fails).
    pub fn steady_state_map(&self) -> DMatrix<f64> {
        let (n, p) = (self.n(), self.p());
        self.steady_state_pinv().view((0, n), (n, p)).into_owned()
    }

    /// The (n+m)×(n+p) pseudo-inverse of `[[A − I, B], [C, D]]` (singular
    /// values below `max(n+m, n+p)·ε·σ_max` dropped; zero when the SVD
    /// fails): `(x̄, u_s) = pinv · (−e, r − f)` is the minimum-norm
    /// least-squares steady state of x = Ax + Bu + e, y = Cx + Du + f = r.
    /// The one home of the steady-state solve ([`MpcProblem::steady_state`],
    /// the offset-free target).
    pub fn steady_state_pinv(&self) -> DMatrix<f64> {
        let (n, m, p) = (self.n(), self.m(), self.p());
        let c = self.model.c.clone().unwrap_or_else(|| DMatrix::zeros(0, n));
        let d = self.model.d_or_zero();
        let mut mat = DMatrix::zeros(n + p, n + m);
        mat.view_mut((0, 0), (n, n))
            .copy_from(&(&self.model.a - DMatrix::identity(n, n)));
        mat.view_mut((0, n), (n, m)).copy_from(&self.model.b);
        mat.view_mut((n, 0), (p, n)).copy_from(&c);
        mat.view_mut((n, n), (p, m)).copy_from(&d);
        let svd = mat.svd(true, true);
        let smax = svd.singular_values.iter().cloned().fold(0.0, f64::max);
        let eps = (n + m).max(n + p) as f64 * f64::EPSILON * smax;
        let identity = DMatrix::identity(n + p, n + p);
        match svd.solve(&identity, eps) {
            Ok(sol) => sol,
            Err(_) => DMatrix::zeros(n + m, n + p),
        }
    }

    /// The cost J of formats.md for inputs u_0..u_{N−1} (the states are
    /// rolled out from x_0): stage terms, terminal term, soft-constraint
    /// penalties with the optimal slack for each row
    /// (`s = max(0, lo − v, v − hi)`), constants included, no factor ½.
    pub fn cost(&self, u: &[DVector<f64>]) -> f64 {
        self.cost_of_trajectory(&self.rollout(u), u)
    }

    /// The cost J of formats.md for the inputs u_0..u_{N−1} and the states
    /// x_0..x_N given with them (no rollout: a solver's own state
    /// trajectory, or a formulation's prediction, which for an unstable
    /// model is far more accurate than rolling the inputs out again, where a
    /// rounding error in u grows like |A|^k).
    pub fn cost_of_trajectory(&self, x: &[DVector<f64>], u: &[DVector<f64>]) -> f64 {
        let nh = u.len();
        let mut j = 0.0;
        let quad = |w: &DMatrix<f64>, e: &DVector<f64>| (e.transpose() * w * e)[(0, 0)];
        for k in 0..nh {
            let r = self.reference_at(k);
            let e = match self.track {
                Tracking::State => &x[k] - &r,
                Tracking::Output => self.output(&x[k], Some(&u[k])) - &r,
            };
            j += quad(&self.q, &e);
            let du = &u[k] - self.u_reference_at(k);
            j += quad(&self.r, &du);
        }
        let r_n = self.reference_at(nh);
        j += match &self.terminal {
            Terminal::State { p } => quad(p, &(&x[nh] - &r_n)),
            Terminal::Output { p } => quad(p, &(self.output(&x[nh], None) - &r_n)),
            Terminal::OutputDare { p } => quad(p, &(&x[nh] - self.steady_state(&r_n))),
        };
        let c = &self.constraints;
        let soft = |w: &SoftWeights,
                    v: &DVector<f64>,
                    lo: &Option<DVector<f64>>,
                    hi: &Option<DVector<f64>>| {
            let mut pen = 0.0;
            for i in 0..v.len() {
                let lo_i = lo.as_ref().map_or(f64::NEG_INFINITY, |b| b[i]);
                let hi_i = hi.as_ref().map_or(f64::INFINITY, |b| b[i]);
                if lo_i.is_finite() || hi_i.is_finite() {
                    let s = (lo_i - v[i]).max(v[i] - hi_i).max(0.0);
                    pen += w.l1 * s + w.l2 * s * s;
                }
            }
            pen
        };
        for k in 1..=nh {
            if let Some(w) = &c.soft_x {
                j += soft(w, &x[k], &c.x_min, &c.x_max);
            }
            if let Some(w) = &c.soft_y {
                let y = if k < nh {
                    self.output(&x[k], Some(&u[k]))
                } else {
                    self.output(&x[k], None)
                };
                j += soft(w, &y, &c.y_min, &c.y_max);
            }
        }
        j
    }
}

fn held(list: &[DVector<f64>], k: usize, len: usize) -> DVector<f64> {
    match list.len() {
        0 => DVector::zeros(len),
        l => list[k.min(l - 1)].clone(),
    }
}

/// (W + Wᵀ)/2 without overflow, leaving exactly symmetric pairs untouched.
pub(crate) fn symmetrized(w: &DMatrix<f64>) -> DMatrix<f64> {
    let mut out = w.clone();
    if w.nrows() != w.ncols() {
        return out;
    }
    for_each_pair(w.nrows(), |i, j| {
        let (a, b) = (w[(i, j)], w[(j, i)]);
        if a != b {
            let v = 0.5 * a + 0.5 * b;
            out[(i, j)] = v;
            out[(j, i)] = v;
        }
    });
    out
}

/// Calls `f(i, j)` for every pair i < j of an n×n matrix, tile by tile, so
/// that reading (i, j) and (j, i) of a column-major matrix stays in cache
/// (a plain double loop walks one of them with a stride of n).
pub(crate) fn for_each_pair(n: usize, mut f: impl FnMut(usize, usize)) {
    const TILE: usize = 32;
    for jb in (0..n).step_by(TILE) {
        for ib in (0..=jb).step_by(TILE) {
            for j in jb..(jb + TILE).min(n) {
                for i in ib..(ib + TILE).min(j) {
                    f(i, j);
                }
            }
        }
    }
}

/// The stage weights of output tracking in LQ form, `(Qₓ, S, Rᵤ) =
/// (CᵀQC, CᵀQD, R + DᵀQD)` (Qₓ and Rᵤ symmetrized), for weights Q (p×p)
/// and R (m×m) of `model` (C zero-row when absent, D zero when absent).
pub(crate) fn output_tracking_weights(
    model: &Model,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let c = model
        .c
        .clone()
        .unwrap_or_else(|| DMatrix::zeros(0, model.n()));
    let d = model.d_or_zero();
    let ct_q = c.transpose() * q;
    let qx = symmetrized(&(&ct_q * &c));
    let s = &ct_q * &d;
    let ru = symmetrized(&(r + d.transpose() * q * &d));
    (qx, s, ru)
}
