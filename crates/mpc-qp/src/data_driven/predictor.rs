//! The least-squares multi-step predictor Y_f ≈ Φ [U_p; Y_p; U_f] (subspace
//! predictive control); see the [module docs](super) for the windows and the solve.

use nalgebra::{DMatrix, DMatrixView, DVector};

use super::dataset::Dataset;
use super::hankel::{block_hankel, numerical_rank, RankInfo};
use crate::error::MpcError;

/// Window lengths and regularization of a fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Past window L ≥ 1 (at least the system order for an exact noise-free predictor).
    pub past: usize,
    /// Future window N ≥ 1.
    pub future: usize,
    /// Tikhonov weight λ ≥ 0 on ‖Φ‖²_F, absolute (in the units of Z Zᵀ, a sum
    /// over the J windows); 0 gives the minimum-norm least-squares predictor.
    pub lambda: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            past: 10,
            future: 20,
            lambda: 0.0,
        }
    }
}

/// A fitted multi-step predictor y_f = Φ_up u_p + Φ_yp y_p + Φ_uf u_f.
///
/// u_p = (u_{t−L}, …, u_{t−1}), y_p = (y_{t−L}, …, y_{t−1}),
/// u_f = (u_t, …, u_{t+N−1}) and y_f = (y_t, …, y_{t+N−1}), each stacked
/// oldest first.
#[derive(Debug, Clone, PartialEq)]
pub struct Predictor {
    past: usize,
    future: usize,
    m: usize,
    p: usize,
    lambda: f64,
    phi: DMatrix<f64>,
    windows: usize,
    input_rank: RankInfo,
    regressor_rank: RankInfo,
}

/// The regressors Z = [U_p; Y_p; U_f] and targets Y_f of every window of `data`.
pub(crate) fn regressors(
    data: &Dataset,
    past: usize,
    future: usize,
) -> Result<(DMatrix<f64>, DMatrix<f64>), MpcError> {
    let (m, p) = (data.m(), data.p());
    let depth = past + future;
    if data.len() < depth {
        return Err(MpcError::Invalid {
            key: "dataset".into(),
            reason: format!(
                "{} samples cannot hold one window of past {past} + future {future} samples",
                data.len()
            ),
        });
    }
    let j = data.len() - depth + 1;
    let up = block_hankel(data.u(), 0, past, j)?;
    let yp = block_hankel(data.y(), 0, past, j)?;
    let uf = block_hankel(data.u(), past, future, j)?;
    let yf = block_hankel(data.y(), past, future, j)?;
    let d = (m + p) * past + m * future;
    let mut z = DMatrix::zeros(d, j);
    z.rows_mut(0, m * past).copy_from(&up);
    z.rows_mut(m * past, p * past).copy_from(&yp);
    z.rows_mut((m + p) * past, m * future).copy_from(&uf);
    Ok((z, yf))
}

impl Predictor {
    /// Fits Φ to `data` (see the [module docs](super) for the solve).
    ///
    /// Errors (checked in this order): L or N zero, λ negative or not finite;
    /// fewer windows J = T − L − N + 1 than regressor rows (m+p)·L + m·N
    /// ("not enough samples", with the numbers); an input that is not
    /// persistently exciting of order L+N (the rank found is in the message).
    pub fn fit(data: &Dataset, opts: &FitOptions) -> Result<Self, MpcError> {
        let (m, p) = (data.m(), data.p());
        let (past, future) = (opts.past, opts.future);
        if past == 0 || future == 0 {
            return Err(MpcError::Invalid {
                key: "past/future".into(),
                reason: format!(
                    "both windows must be at least 1, got past {past}, future {future}"
                ),
            });
        }
        if !(opts.lambda >= 0.0 && opts.lambda.is_finite()) {
            return Err(MpcError::Invalid {
                key: "lambda".into(),
                reason: format!("must be a finite number ≥ 0, got {}", opts.lambda),
            });
        }
        let depth = past + future;
        let d = (m + p) * past + m * future;
        let windows = (data.len() + 1).saturating_sub(depth);
        if windows < d {
            return Err(MpcError::Invalid {
                key: "samples".into(),
                reason: format!(
                    "not enough samples: {} samples give {windows} windows of {depth} samples, \
                     the least squares needs at least (m+p)·L + m·N = {d}, i.e. {} samples",
                    data.len(),
                    d + depth - 1
                ),
            });
        }
        let hu = block_hankel(data.u(), 0, depth, windows)?;
        let input_rank = numerical_rank(&hu);
        if input_rank.rank < m * depth {
            return Err(MpcError::Invalid {
                key: "dataset.u".into(),
                reason: format!(
                    "the input is not persistently exciting of order L+N = {depth}: its block-Hankel \
                     matrix of depth {depth} has numerical rank {} (tolerance {:.3e}), need m·(L+N) = {}",
                    input_rank.rank,
                    input_rank.tolerance,
                    m * depth
                ),
            });
        }
        let (z, yf) = regressors(data, past, future)?;
        let svd = z.svd(true, true);
        let (w, vt) = match (svd.u, svd.v_t) {
            (Some(w), Some(vt)) => (w, vt),
            _ => {
                return Err(MpcError::Invalid {
                    key: "dataset".into(),
                    reason: "the SVD of the regressor matrix did not converge".into(),
                })
            }
        };
        let sv = &svd.singular_values;
        let sigma_max = sv.iter().cloned().fold(0.0, f64::max);
        let tol = d.max(windows) as f64 * f64::EPSILON * sigma_max;
        let mut kept = 0;
        let mut sigma_min_kept = sigma_max;
        let gains: Vec<f64> = sv
            .iter()
            .map(|&s| {
                if s > tol {
                    kept += 1;
                    sigma_min_kept = sigma_min_kept.min(s);
                    s / (s * s + opts.lambda)
                } else {
                    0.0
                }
            })
            .collect();
        // Φ = Y_f V diag(g) Wᵀ
        let mut yv = &yf * vt.transpose();
        for (i, g) in gains.iter().enumerate() {
            yv.column_mut(i).scale_mut(*g);
        }
        let phi = yv * w.transpose();
        if phi.iter().any(|v| !v.is_finite()) {
            return Err(MpcError::Invalid {
                key: "dataset".into(),
                reason: "the fitted predictor is not finite (data too badly scaled)".into(),
            });
        }
        Ok(Self {
            past,
            future,
            m,
            p,
            lambda: opts.lambda,
            phi,
            windows,
            input_rank,
            regressor_rank: RankInfo {
                rank: kept,
                tolerance: tol,
                sigma_max,
                sigma_min_kept: if kept == 0 { 0.0 } else { sigma_min_kept },
            },
        })
    }

    /// Past window L.
    pub fn past(&self) -> usize {
        self.past
    }
    /// Future window N.
    pub fn future(&self) -> usize {
        self.future
    }
    /// Number of inputs m.
    pub fn m(&self) -> usize {
        self.m
    }
    /// Number of outputs p.
    pub fn p(&self) -> usize {
        self.p
    }
    /// The Tikhonov weight λ used.
    pub fn lambda(&self) -> f64 {
        self.lambda
    }
    /// Number of windows J the fit used.
    pub fn windows(&self) -> usize {
        self.windows
    }
    /// Rank of the input block-Hankel matrix of depth L+N (the excitation check).
    pub fn input_rank(&self) -> RankInfo {
        self.input_rank
    }
    /// Rank of the regressor matrix Z = [U_p; Y_p; U_f] (singular values kept by the solve).
    pub fn regressor_rank(&self) -> RankInfo {
        self.regressor_rank
    }
    /// Φ = [Φ_up, Φ_yp, Φ_uf], p·N × ((m+p)·L + m·N).
    pub fn phi(&self) -> &DMatrix<f64> {
        &self.phi
    }
    /// Φ_up (p·N × m·L).
    pub fn phi_up(&self) -> DMatrixView<'_, f64> {
        self.phi.columns(0, self.m * self.past)
    }
    /// Φ_yp (p·N × p·L).
    pub fn phi_yp(&self) -> DMatrixView<'_, f64> {
        self.phi.columns(self.m * self.past, self.p * self.past)
    }
    /// Φ_uf (p·N × m·N).
    pub fn phi_uf(&self) -> DMatrixView<'_, f64> {
        self.phi
            .columns((self.m + self.p) * self.past, self.m * self.future)
    }

    /// y_f = Φ [u_p; y_p; u_f] written into `y_f` (length p·N), without allocating.
    pub fn predict_into(
        &self,
        u_p: &[f64],
        y_p: &[f64],
        u_f: &[f64],
        y_f: &mut [f64],
    ) -> Result<(), MpcError> {
        let (l, n, m, p) = (self.past, self.future, self.m, self.p);
        for (what, v, len) in [
            ("u_p", u_p, m * l),
            ("y_p", y_p, p * l),
            ("u_f", u_f, m * n),
            ("y_f", &*y_f, p * n),
        ] {
            if v.len() != len {
                return Err(MpcError::DimensionMismatch {
                    what,
                    expected: len,
                    got: v.len(),
                });
            }
        }
        for (i, out) in y_f.iter_mut().enumerate() {
            let row = self.phi.row(i);
            let mut s = 0.0;
            for (k, v) in u_p.iter().chain(y_p).chain(u_f).enumerate() {
                s += row[k] * v;
            }
            *out = s;
        }
        Ok(())
    }

    /// y_f = Φ [u_p; y_p; u_f] as a new vector.
    pub fn predict(&self, u_p: &[f64], y_p: &[f64], u_f: &[f64]) -> Result<DVector<f64>, MpcError> {
        let mut y = DVector::zeros(self.p * self.future);
        self.predict_into(u_p, y_p, u_f, y.as_mut_slice())?;
        Ok(y)
    }
}
