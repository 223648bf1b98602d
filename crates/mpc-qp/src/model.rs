//! The plant model: x_{k+1} = A x_k + B u_k, y_k = C x_k + D u_k (discrete time).
//!
//! A continuous-time model ẋ = A x + B u is discretized by exact zero-order
//! hold with sample time Ts: `exp([[A, B], [0, 0]]·Ts) = [[A_d, B_d], [0, I]]`.

use nalgebra::DMatrix;

use crate::error::MpcError;

/// A validated discrete-time linear model.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    /// State matrix A (n×n).
    pub a: DMatrix<f64>,
    /// Input matrix B (n×m).
    pub b: DMatrix<f64>,
    /// Output matrix C (p×n), when the model has outputs.
    pub c: Option<DMatrix<f64>>,
    /// Feedthrough D (p×m); zero when not given.
    pub d: Option<DMatrix<f64>>,
    /// The sample time of a model discretized from continuous time.
    pub sample_time: Option<f64>,
}

impl Model {
    /// Number of states n.
    pub fn n(&self) -> usize {
        self.a.nrows()
    }
    /// Number of inputs m.
    pub fn m(&self) -> usize {
        self.b.ncols()
    }
    /// Number of outputs p (0 without C).
    pub fn p(&self) -> usize {
        self.c.as_ref().map_or(0, |c| c.nrows())
    }
    /// C, or an error naming `key` when the model has no outputs.
    pub fn c_or_err(&self, key: &str) -> Result<&DMatrix<f64>, MpcError> {
        self.c.as_ref().ok_or_else(|| MpcError::Missing {
            key: format!("model.C (required by {key})"),
        })
    }
    /// D, or the p×m zero matrix.
    pub fn d_or_zero(&self) -> DMatrix<f64> {
        self.d
            .clone()
            .unwrap_or_else(|| DMatrix::zeros(self.p(), self.m()))
    }
}
