//! Data-driven prediction (paper §6.1): a multi-step output predictor fitted
//! to recorded input–output data, and MPC with that predictor in place of the model.
//!
//! # Data
//! A [`Dataset`] holds samples (u_k, y_k), k = 0..T−1 (m inputs, p outputs).
//! It is read from CSV (a header names the columns; by default columns whose
//! name starts with `u` are inputs and `y` outputs, in the order they appear),
//! written to CSV, or simulated from a discrete [`Model`](crate::Model) with a
//! seeded persistently exciting input (PRBS or Gaussian) and optional Gaussian
//! output noise ([`SimulationOptions`]).
//!
//! # Windows and block-Hankel matrices
//! With past window L and future window N, window j (j = 0..J−1,
//! J = T − L − N + 1) covers samples j..j+L+N−1: its past is j..j+L−1 and its
//! future j+L..j+L+N−1. Column j of the block-Hankel matrices is
//!
//! ```text
//! U_p[:, j] = (u_j, …, u_{j+L−1})        (m·L)
//! Y_p[:, j] = (y_j, …, y_{j+L−1})        (p·L)
//! U_f[:, j] = (u_{j+L}, …, u_{j+L+N−1})  (m·N)
//! Y_f[:, j] = (y_{j+L}, …, y_{j+L+N−1})  (p·N)
//! ```
//!
//! # The predictor (subspace predictive control)
//! With Z = [U_p; Y_p; U_f] (d × J, d = (m+p)·L + m·N), the predictor is the
//! Tikhonov-regularized least-squares solution of Y_f ≈ Φ Z:
//!
//! ```text
//! Φ = argmin ‖Y_f − Φ Z‖²_F + λ‖Φ‖²_F = Y_f Zᵀ (Z Zᵀ + λ I)⁺,   Φ = [Φ_up, Φ_yp, Φ_uf]
//! ```
//!
//! computed through the SVD Z = W Σ Vᵀ as Φ = Y_f V diag(σ_i / (σ_i² + λ)) Wᵀ, the
//! singular values below the rank tolerance max(d, J)·ε·σ_max dropped. For
//! λ = 0 this is the minimum-norm least-squares solution, which matters for
//! noise-free data: there Z is rank deficient (Y_p is a function of the
//! state and U_p; the aircraft's C has two equal rows), so the normal
//! equations are singular and a Cholesky factorization would fail.
//!
//! The predictor is refused ([`Predictor::fit`]) when the input is not
//! persistently exciting of order L+N — the input block-Hankel matrix of
//! depth L+N (m·(L+N) × J) must have numerical rank m·(L+N), with the same
//! tolerance rule — or when there are fewer windows J than regressor rows d.
//! (Exact reproduction of a noise-free n-state system needs excitation of
//! order L+N+n and L at least the observability index; a random PRBS or
//! Gaussian input of 1000 samples has both for the windows used here.)
//!
//! # Validation
//! [`validate`] predicts every future window of a second data set from its
//! own measured past and inputs, and reports per output the fit
//! 100·(1 − ‖y − ŷ‖/‖y − ȳ‖) and the NRMSE, over all windows and all N
//! steps of each window (see [`Validation`]).
//!
//! ## Fit against output noise (the §6.1 aircraft, 4 outputs)
//! Computed by `fit_degrades_gracefully_with_noise` in `crates/mpc-qp/tests/data_driven.rs`
//! (it writes `target/data_driven_noise_table.md`):
//!
//! | σ (relative to each output's std) | fit % vs measured y0 / y1 / y2 / y3 | mean | fit % vs noise-free y (mean) |
//! | --- | --- | --- | --- |
//! | 0 | 100.00 / 100.00 / 100.00 / 100.00 | 100.00 | 100.00 |
//! | 0.01 | 98.61 / 98.92 / 98.77 / 98.86 | 98.79 | 99.36 |
//! | 0.1 | 86.35 / 89.21 / 87.77 / 88.72 | 88.01 | 93.74 |
//! | 1 | 18.34 / 23.55 / 19.68 / 24.54 | 21.53 | 54.41 |
//!
//! 1000 identification samples (PRBS ±0.1, seed 1), validation on 1000 fresh samples (seed 2) with the same noise level; L = 10, N = 20, λ = 0; fit vs measured y: aggregated over all 971 overlapping windows and all N steps of each (as `validate`); fit vs noise-free y: the same predictor and noisy validation data, scored on 49 consecutive non-overlapping windows against the noise-free outputs.
//!
//! # Data-driven MPC
//! [`DataDrivenMpc`] replaces the model by the predictor:
//! y_f = Φ_up u_p + Φ_yp y_p + Φ_uf u_f, with the decision variables
//! u_f = (u_0, …, u_{N−1}) and the future window starting at the current
//! sample, so `y_f[0]` = y_0 is the current output. See its docs for the exact
//! alignment with the model-based output-tracking problem.
//! [`Controller::data_driven`](crate::Controller::data_driven) runs it in
//! closed loop: it steps on the measured output, keeps the past window
//! itself and applies the controller's failure policy (see
//! [`crate::controller`]).
//!
//! ```
//! use mpc_qp::data_driven::{validate, Dataset, FitOptions, Predictor, SimulationOptions};
//! use mpc_qp::Model;
//! use nalgebra::dmatrix;
//!
//! // a stable second-order system, PRBS input, no noise
//! let model = Model::discrete(
//!     dmatrix![0.9, 0.2; -0.1, 0.7], dmatrix![0.0; 1.0], Some(dmatrix![1.0, 0.0]), None,
//! )?;
//! let id = Dataset::simulate(&model, &SimulationOptions { samples: 300, seed: 1, ..Default::default() })?;
//! let val = Dataset::simulate(&model, &SimulationOptions { samples: 300, seed: 2, ..Default::default() })?;
//! let pred = Predictor::fit(&id, &FitOptions { past: 4, future: 10, lambda: 0.0 })?;
//! let fit = validate(&pred, &val)?;
//! assert!(fit.fit_percent[0] > 99.9);
//! # Ok::<(), mpc_qp::MpcError>(())
//! ```

pub mod dataset;
pub mod hankel;
pub mod mpc;
pub mod predictor;
pub mod validation;

pub use dataset::{ColumnSelection, Dataset, InputSignal, SimulationOptions};
pub use hankel::{block_hankel, numerical_rank, RankInfo};
pub use mpc::DataDrivenMpc;
pub use predictor::{FitOptions, Predictor};
pub use validation::{predict_stretch, validate, Validation};
