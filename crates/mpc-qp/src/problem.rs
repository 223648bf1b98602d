//! The validated MPC problem (3) with its extensions (formats.md, `mpc-problem/1`).
//!
//! Index convention: x_0 is measured, u_0..u_{N−1} are decided, x_1..x_N follow
//! from the model. Outputs y_k = C x_k + D u_k for k < N, y_N = C x_N.

use nalgebra::{DMatrix, DVector};

use crate::model::Model;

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
}
