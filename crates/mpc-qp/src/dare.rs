//! The discrete algebraic Riccati equation (being written: the signature is fixed).
//!
//! P = Q + AᵀPA − (AᵀPB + S)(R + BᵀPB)⁻¹(BᵀPA + Sᵀ), for the LQ cost
//! Σ xᵀQx + 2xᵀSu + uᵀRu; the stabilizing solution makes A + BH stable with
//! H = −(R + BᵀPB)⁻¹(BᵀPA + Sᵀ) (convention u = Hx).

use nalgebra::DMatrix;
use thiserror::Error;

/// The stabilizing solution of a DARE and what certifies it.
#[derive(Debug, Clone, PartialEq)]
pub struct DareSolution {
    /// The stabilizing solution P (n×n, symmetric PSD).
    pub p: DMatrix<f64>,
    /// The optimal gain H (m×n), u = H x.
    pub gain: DMatrix<f64>,
    /// Relative residual ‖Q + AᵀPA − … − P‖_F / max(1, ‖P‖_F).
    pub residual: f64,
    /// Spectral radius of A + BH (< 1 for a stabilizing solution).
    pub closed_loop_spectral_radius: f64,
    /// Iterations of the solver.
    pub iterations: usize,
}

/// Why a DARE has no stabilizing solution, or its data are wrong.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum DareError {
    /// Shapes or values of the data are wrong.
    #[error("invalid DARE data: {0}")]
    Invalid(String),
    /// (A, B) has an unstable mode that no input reaches.
    #[error("(A, B) is not stabilizable: {0}")]
    NotStabilizable(String),
    /// An unobservable mode of (Q, A) on the unit circle (or another reason) leaves no stabilizing solution.
    #[error("no stabilizing solution: {0}")]
    NoStabilizingSolution(String),
}

/// Solves the DARE for (A, B, Q, R) with optional cross weight S (n×m).
pub fn solve_dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
) -> Result<DareSolution, DareError> {
    let _ = (a, b, q, r, s);
    Err(DareError::NoStabilizingSolution("the DARE solver is not built yet".into()))
}
