//! Validation of a predictor on fresh data.

use nalgebra::DMatrix;

use super::dataset::Dataset;
use super::predictor::{regressors, Predictor};
use crate::error::MpcError;

/// Per-output quality of the multi-step prediction on a validation data set.
///
/// Aggregation: every window j = 0..J−1 of the validation data
/// (J = T − L − N + 1, windows overlapping, step one sample) is predicted
/// from its own measured past (u_p, y_p) and its measured future inputs u_f;
/// for output i the J·N pairs (y, ŷ) — every window, every step 0..N−1 of
/// its future — form one vector y_i, ŷ_i, and ȳ_i is the mean of y_i. Then
///
/// ```text
/// fit_i   = 100·(1 − ‖y_i − ŷ_i‖₂ / ‖y_i − ȳ_i‖₂)      (percent; 100 is a perfect prediction)
/// rmse_i  = ‖y_i − ŷ_i‖₂ / √(J·N)
/// nrmse_i = rmse_i / (max y_i − min y_i)               (range-normalized)
/// ```
///
/// An output that is constant over the validation data has fit and NRMSE `NaN`.
#[derive(Debug, Clone, PartialEq)]
pub struct Validation {
    /// fit_i in percent, one per output.
    pub fit_percent: Vec<f64>,
    /// Range-normalized RMSE, one per output.
    pub nrmse: Vec<f64>,
    /// RMSE in the output's units, one per output.
    pub rmse: Vec<f64>,
    /// Number of windows J aggregated.
    pub windows: usize,
}

fn check_dims(pred: &Predictor, data: &Dataset) -> Result<(), MpcError> {
    if data.m() != pred.m() {
        return Err(MpcError::DimensionMismatch {
            what: "validation data inputs",
            expected: pred.m(),
            got: data.m(),
        });
    }
    if data.p() != pred.p() {
        return Err(MpcError::DimensionMismatch {
            what: "validation data outputs",
            expected: pred.p(),
            got: data.p(),
        });
    }
    Ok(())
}

/// Predicts every window of `data` and aggregates the errors (see [`Validation`]).
pub fn validate(pred: &Predictor, data: &Dataset) -> Result<Validation, MpcError> {
    check_dims(pred, data)?;
    let (z, yf) = regressors(data, pred.past(), pred.future())?;
    let yhat = pred.phi() * z;
    let (p, n, j) = (pred.p(), pred.future(), yf.ncols());
    let count = (j * n) as f64;
    let mut out = Validation {
        fit_percent: Vec::with_capacity(p),
        nrmse: Vec::with_capacity(p),
        rmse: Vec::with_capacity(p),
        windows: j,
    };
    for i in 0..p {
        let rows = (0..n).map(|k| k * p + i);
        let (mut sum, mut lo, mut hi) = (0.0, f64::INFINITY, f64::NEG_INFINITY);
        for r in rows.clone() {
            for &v in yf.row(r).iter() {
                sum += v;
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
        let mean = sum / count;
        let (mut err2, mut dev2) = (0.0, 0.0);
        for r in rows {
            for c in 0..j {
                err2 += (yf[(r, c)] - yhat[(r, c)]).powi(2);
                dev2 += (yf[(r, c)] - mean).powi(2);
            }
        }
        let rmse = (err2 / count).sqrt();
        let (fit, nrmse) = if dev2 > 0.0 {
            (100.0 * (1.0 - (err2 / dev2).sqrt()), rmse / (hi - lo))
        } else {
            (f64::NAN, f64::NAN)
        };
        out.fit_percent.push(fit);
        out.nrmse.push(nrmse);
        out.rmse.push(rmse);
    }
    Ok(out)
}

/// The prediction of a stretch of `blocks·N` samples starting at sample
/// `start` (≥ L) of `data`, made of consecutive non-overlapping future
/// windows: block b predicts samples start + b·N .. start + (b+1)·N − 1 from
/// the measured past before it and the measured inputs. Returns the p × blocks·N
/// predicted outputs; the true ones are `data.y().columns(start, blocks·N)`.
/// This is the paper's Figure 1.
pub fn predict_stretch(
    pred: &Predictor,
    data: &Dataset,
    start: usize,
    blocks: usize,
) -> Result<DMatrix<f64>, MpcError> {
    check_dims(pred, data)?;
    let (l, n, m, p) = (pred.past(), pred.future(), pred.m(), pred.p());
    if start < l || blocks == 0 || start + blocks * n > data.len() {
        return Err(MpcError::Invalid {
            key: "stretch".into(),
            reason: format!(
                "samples {start}..{} with past {l} are not inside the {} samples",
                start + blocks * n,
                data.len()
            ),
        });
    }
    let mut out = DMatrix::zeros(p, blocks * n);
    let mut yf = vec![0.0; p * n];
    for b in 0..blocks {
        let t = start + b * n;
        let up: Vec<f64> = data.u().columns(t - l, l).iter().cloned().collect();
        let yp: Vec<f64> = data.y().columns(t - l, l).iter().cloned().collect();
        let uf: Vec<f64> = data.u().columns(t, n).iter().cloned().collect();
        debug_assert_eq!(up.len(), m * l);
        pred.predict_into(&up, &yp, &uf, &mut yf)?;
        for k in 0..n {
            for i in 0..p {
                out[(i, b * n + k)] = yf[k * p + i];
            }
        }
    }
    Ok(out)
}
