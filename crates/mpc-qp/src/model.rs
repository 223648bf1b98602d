//! The plant model: x_{k+1} = A x_k + B u_k, y_k = C x_k + D u_k (discrete time).
//!
//! A continuous-time model ẋ = A x + B u is discretized by exact zero-order
//! hold with sample time Ts: `exp([[A, B], [0, 0]]·Ts) = [[A_d, B_d], [0, I]]`,
//! so A_d = e^{A Ts} and B_d = ∫₀^Ts e^{Aτ} dτ B, with C and D unchanged.
//! The exponential is nalgebra's Padé approximant with scaling and squaring;
//! its accuracy is checked against closed forms in the tests below.
//!
//! Both constructors validate: A is n×n, B n×m, C p×n, D p×m (D only with
//! C), n, m, p ≥ 1 and at most [`MAX_DIMENSION`], every entry finite, a
//! sample time finite and > 0. Errors name the key (`model.A`, ...) and the
//! expected shape.

use nalgebra::{DMatrix, DVector};

use crate::error::MpcError;

/// The largest number of states, inputs or outputs a model (and any matrix
/// or vector of a problem) may have.
///
/// The engine works with dense matrices; the limit keeps a short document
/// (a `{"diag": [...]}` shorthand) from asking for gigabytes.
pub const MAX_DIMENSION: usize = 4096;

/// The largest 1-norm of the block matrix `[[A, B], [0, 0]]·Ts` that
/// [`Model::continuous_zoh`] exponentiates. Beyond it the scaling and
/// squaring would need more than ~25 squarings and the result would in
/// practice overflow or lose all accuracy.
pub const MAX_ZOH_NORM: f64 = 1e8;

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
    /// The sample time, when known: set by [`Model::continuous_zoh`], or
    /// given with a discrete-time model (`model.sample_time` in a file).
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

    /// The states x_0..x_N produced by inputs u_0..u_{N−1} from `x0`
    /// (x_{k+1} = A x_k + B u_k).
    pub fn rollout(&self, x0: &[f64], u: &[DVector<f64>]) -> Vec<DVector<f64>> {
        let mut x = Vec::with_capacity(u.len() + 1);
        let mut cur = DVector::from_column_slice(x0);
        for uk in u {
            let next = &self.a * &cur + &self.b * uk;
            x.push(std::mem::replace(&mut cur, next));
        }
        x.push(cur);
        x
    }
}

impl Model {
    /// A discrete-time model x_{k+1} = A x_k + B u_k, y_k = C x_k + D u_k,
    /// validated (see the module docs). `sample_time` is left `None`.
    ///
    /// ```
    /// use mpc_qp::Model;
    /// use nalgebra::dmatrix;
    /// let m = Model::discrete(dmatrix![1.0, 0.1; 0.0, 1.0], dmatrix![0.0; 0.1], None, None)?;
    /// assert_eq!((m.n(), m.m(), m.p()), (2, 1, 0));
    /// assert!(Model::discrete(dmatrix![1.0, 0.1], dmatrix![0.0], None, None).is_err());
    /// # Ok::<(), mpc_qp::MpcError>(())
    /// ```
    pub fn discrete(
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        c: Option<DMatrix<f64>>,
        d: Option<DMatrix<f64>>,
    ) -> Result<Self, MpcError> {
        let model = Model {
            a,
            b,
            c,
            d,
            sample_time: None,
        };
        model.validate()?;
        Ok(model)
    }

    /// The exact zero-order-hold discretization of ẋ = A x + B u,
    /// y = C x + D u with sample time `ts` > 0 (seconds):
    /// `exp([[A, B], [0, 0]]·ts) = [[A_d, B_d], [0, I]]`.
    ///
    /// The continuous data are validated first (shapes, finite entries,
    /// `ts` finite and > 0); the block matrix must have 1-norm at most
    /// [`MAX_ZOH_NORM`], and a discretization that overflows is an error
    /// naming `model.sample_time` rather than a model with infinite entries.
    ///
    /// ```
    /// use mpc_qp::Model;
    /// use nalgebra::dmatrix;
    /// // double integrator: A_d = [[1, T], [0, 1]], B_d = [T²/2, T]
    /// let m = Model::continuous_zoh(dmatrix![0.0, 1.0; 0.0, 0.0], dmatrix![0.0; 1.0], None, None, 0.5)?;
    /// assert!((m.a[(0, 1)] - 0.5).abs() < 1e-15 && (m.b[(0, 0)] - 0.125).abs() < 1e-15);
    /// assert_eq!(m.sample_time, Some(0.5));
    /// # Ok::<(), mpc_qp::MpcError>(())
    /// ```
    pub fn continuous_zoh(
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        c: Option<DMatrix<f64>>,
        d: Option<DMatrix<f64>>,
        ts: f64,
    ) -> Result<Self, MpcError> {
        let continuous = Model {
            a,
            b,
            c,
            d,
            sample_time: None,
        };
        continuous.validate()?;
        check_sample_time(ts)?;
        let (n, m) = (continuous.n(), continuous.m());
        let mut block = DMatrix::zeros(n + m, n + m);
        block
            .view_mut((0, 0), (n, n))
            .copy_from(&(&continuous.a * ts));
        block
            .view_mut((0, n), (n, m))
            .copy_from(&(&continuous.b * ts));
        let norm = one_norm(&block);
        if !(norm.is_finite() && norm <= MAX_ZOH_NORM) {
            return Err(MpcError::Invalid {
                key: "model.sample_time".into(),
                reason: format!(
                    "zero-order hold: the 1-norm of [[A, B], [0, 0]]·sample_time (model.A, \
                     model.B) is {norm:e}, above the limit {MAX_ZOH_NORM:e} for an accurate \
                     matrix exponential"
                ),
            });
        }
        let e = block.exp();
        if e.iter().any(|v| !v.is_finite()) {
            return Err(MpcError::Invalid {
                key: "model.sample_time".into(),
                reason: "zero-order hold: exp([[A, B], [0, 0]]·sample_time) overflows \
                         (model.A grows beyond the range of f64 within one sample)"
                    .into(),
            });
        }
        Ok(Model {
            a: e.view((0, 0), (n, n)).into_owned(),
            b: e.view((0, n), (n, m)).into_owned(),
            c: continuous.c,
            d: continuous.d,
            sample_time: Some(ts),
        })
    }

    /// Checks the invariants of a model built in code: A n×n, B n×m, C p×n
    /// and D p×m (D only together with C), 1 ≤ n, m, p ≤ [`MAX_DIMENSION`],
    /// every entry finite, the sample time (when set) finite and > 0.
    pub fn validate(&self) -> Result<(), MpcError> {
        let (n, m) = (self.a.nrows(), self.b.ncols());
        if n == 0 || n > MAX_DIMENSION || self.a.ncols() != n {
            return Err(shape(
                "model.A",
                format!("square n×n matrix with 1 ≤ n ≤ {MAX_DIMENSION}"),
                &self.a,
            ));
        }
        check_finite("model.A", &self.a)?;
        if self.b.nrows() != n || m == 0 || m > MAX_DIMENSION {
            return Err(shape(
                "model.B",
                format!("{n}×m matrix (n×m) with 1 ≤ m ≤ {MAX_DIMENSION}"),
                &self.b,
            ));
        }
        check_finite("model.B", &self.b)?;
        if let Some(c) = &self.c {
            let p = c.nrows();
            if p == 0 || p > MAX_DIMENSION || c.ncols() != n {
                return Err(shape(
                    "model.C",
                    format!("p×{n} matrix (p×n) with 1 ≤ p ≤ {MAX_DIMENSION}"),
                    c,
                ));
            }
            check_finite("model.C", c)?;
        }
        if let Some(d) = &self.d {
            let Some(c) = &self.c else {
                return Err(MpcError::Invalid {
                    key: "model.D".into(),
                    reason: "given without model.C (D is the p×m feedthrough of y = Cx + Du)"
                        .into(),
                });
            };
            let p = c.nrows();
            if d.nrows() != p || d.ncols() != m {
                return Err(shape("model.D", format!("{p}×{m} matrix (p×m)"), d));
            }
            check_finite("model.D", d)?;
        }
        if let Some(ts) = self.sample_time {
            check_sample_time(ts)?;
        }
        Ok(())
    }
}

fn check_sample_time(ts: f64) -> Result<(), MpcError> {
    if ts.is_finite() && ts > 0.0 {
        Ok(())
    } else {
        Err(MpcError::Invalid {
            key: "model.sample_time".into(),
            reason: format!("expected a finite number of seconds > 0, got {ts}"),
        })
    }
}

/// A shape error for a matrix: `got` is its size.
pub(crate) fn shape(key: &str, expected: String, got: &DMatrix<f64>) -> MpcError {
    MpcError::Shape {
        key: key.into(),
        expected,
        got: format!("{}×{} matrix", got.nrows(), got.ncols()),
    }
}

/// An error naming the first non-finite entry as `key[i][j]`.
pub(crate) fn check_finite(key: &str, mat: &DMatrix<f64>) -> Result<(), MpcError> {
    // the storage in order (column-major), the first bad entry in row order
    if mat.iter().all(|v| v.is_finite()) {
        return Ok(());
    }
    for i in 0..mat.nrows() {
        for j in 0..mat.ncols() {
            let v = mat[(i, j)];
            if !v.is_finite() {
                return Err(MpcError::Invalid {
                    key: format!("{key}[{i}][{j}]"),
                    reason: format!("expected a finite number, got {v}"),
                });
            }
        }
    }
    Ok(())
}

fn one_norm(mat: &DMatrix<f64>) -> f64 {
    mat.column_iter()
        .map(|col| col.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::dmatrix;

    fn max_abs_diff(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
        assert_eq!(a.shape(), b.shape());
        (a - b).amax()
    }

    #[test]
    fn zoh_double_integrator_matches_closed_form() {
        for &ts in &[1e-3, 0.05, 0.2, 1.0, 10.0] {
            let m = Model::continuous_zoh(
                dmatrix![0.0, 1.0; 0.0, 0.0],
                dmatrix![0.0; 1.0],
                None,
                None,
                ts,
            )
            .unwrap();
            let a = dmatrix![1.0, ts; 0.0, 1.0];
            let b = dmatrix![ts * ts / 2.0; ts];
            let scale = 1.0 + ts * ts;
            assert!(
                max_abs_diff(&m.a, &a) <= 4.0 * f64::EPSILON * scale,
                "A_d at Ts = {ts}"
            );
            assert!(
                max_abs_diff(&m.b, &b) <= 4.0 * f64::EPSILON * scale,
                "B_d at Ts = {ts}"
            );
        }
    }

    #[test]
    fn zoh_diagonal_system_matches_closed_form() {
        let poles = [-20.2, -3.0, -0.5, 0.0, 0.7, 2.0];
        let n = poles.len();
        let a = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&poles));
        let b = DMatrix::from_fn(n, 2, |i, j| (i + 2 * j + 1) as f64 * 0.5);
        for &ts in &[0.01, 0.05, 0.5, 2.0] {
            let m = Model::continuous_zoh(a.clone(), b.clone(), None, None, ts).unwrap();
            for i in 0..n {
                let l = poles[i];
                let ad = (l * ts).exp();
                // ∫₀^T e^{lτ} dτ = (e^{lT} − 1)/l, = T at l = 0 (expm1 for accuracy)
                let integral = if l == 0.0 { ts } else { (l * ts).exp_m1() / l };
                let rel = |got: f64, want: f64| (got - want).abs() / want.abs().max(1e-300);
                assert!(rel(m.a[(i, i)], ad) < 1e-13, "A_d[{i}] at Ts = {ts}");
                for j in 0..2 {
                    assert!(
                        rel(m.b[(i, j)], integral * b[(i, j)]) < 1e-13,
                        "B_d[{i},{j}]"
                    );
                }
                for k in 0..n {
                    if k != i {
                        assert!(m.a[(i, k)].abs() < 1e-15, "off-diagonal A_d[{i},{k}]");
                    }
                }
            }
        }
    }

    #[test]
    fn zoh_harmonic_oscillator_matches_closed_form() {
        let w = 3.0;
        let ts = 0.37;
        let m = Model::continuous_zoh(
            dmatrix![0.0, w; -w, 0.0],
            dmatrix![0.0; 1.0],
            Some(dmatrix![1.0, 0.0]),
            None,
            ts,
        )
        .unwrap();
        let (s, c) = (w * ts).sin_cos();
        let a = dmatrix![c, s; -s, c];
        let b = dmatrix![(1.0 - c) / w; s / w];
        assert!(max_abs_diff(&m.a, &a) < 1e-14);
        assert!(max_abs_diff(&m.b, &b) < 1e-14);
        assert_eq!(
            m.c,
            Some(dmatrix![1.0, 0.0]),
            "C is unchanged by the discretization"
        );
    }

    #[test]
    fn constructors_reject_bad_shapes_and_values() {
        let err = Model::discrete(dmatrix![1.0, 0.0], dmatrix![1.0], None, None).unwrap_err();
        assert!(
            matches!(&err, MpcError::Shape { key, .. } if key == "model.A"),
            "{err}"
        );
        let err = Model::discrete(dmatrix![1.0], dmatrix![1.0; 2.0], None, None).unwrap_err();
        assert!(
            matches!(&err, MpcError::Shape { key, expected, .. }
            if key == "model.B" && expected.contains("1×m")),
            "{err}"
        );
        let err = Model::discrete(dmatrix![1.0], dmatrix![1.0], Some(dmatrix![1.0, 2.0]), None)
            .unwrap_err();
        assert!(
            matches!(&err, MpcError::Shape { key, .. } if key == "model.C"),
            "{err}"
        );
        let err =
            Model::discrete(dmatrix![1.0], dmatrix![1.0], None, Some(dmatrix![0.0])).unwrap_err();
        assert!(
            matches!(&err, MpcError::Invalid { key, .. } if key == "model.D"),
            "{err}"
        );
        let err = Model::discrete(dmatrix![f64::NAN], dmatrix![1.0], None, None).unwrap_err();
        assert!(
            matches!(&err, MpcError::Invalid { key, .. } if key == "model.A[0][0]"),
            "{err}"
        );
        for ts in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let err =
                Model::continuous_zoh(dmatrix![1.0], dmatrix![1.0], None, None, ts).unwrap_err();
            assert!(matches!(&err, MpcError::Invalid { key, .. } if key == "model.sample_time"));
        }
        let err =
            Model::continuous_zoh(dmatrix![1e300], dmatrix![1.0], None, None, 1.0).unwrap_err();
        assert!(
            matches!(&err, MpcError::Invalid { key, .. } if key == "model.sample_time"),
            "{err}"
        );
        // an unstable mode that overflows within one sample
        let err = Model::continuous_zoh(dmatrix![1e4], dmatrix![1.0], None, None, 1.0).unwrap_err();
        assert!(
            matches!(&err, MpcError::Invalid { key, .. } if key == "model.sample_time"),
            "{err}"
        );
    }
}
