//! Recorded input–output data: read and written as CSV, or simulated from a
//! model (`Dataset::simulate`, behind the cargo feature `simulate-data`,
//! which brings in the seeded random generator).
//!
//! # CSV
//! The first non-blank line is a header of comma-separated column names; each
//! following non-blank line holds one sample, one number per column. With
//! [`ColumnSelection::ByPrefix`] (the default) the columns whose name starts
//! with `u` are the inputs and those starting with `y` the outputs, each in
//! the order they appear; any other column (a time stamp `t`, say) is
//! ignored. [`ColumnSelection::Explicit`] names the input and output columns.
//! Fields are trimmed; a line may end in `\r\n`. Every error names the line
//! (1-based) and, for a bad value, the column (1-based, with its name).

use nalgebra::{DMatrix, DVector};
#[cfg(feature = "simulate-data")]
use rand::{Rng, SeedableRng};
#[cfg(feature = "simulate-data")]
use rand_chacha::ChaCha8Rng;

use crate::error::MpcError;
#[cfg(feature = "simulate-data")]
use crate::model::Model;

/// Samples (u_k, y_k), k = 0..T−1, stored column-wise: column k of `u` is u_k.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    u: DMatrix<f64>,
    y: DMatrix<f64>,
    input_names: Vec<String>,
    output_names: Vec<String>,
}

/// Which CSV columns are inputs and which are outputs.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum ColumnSelection {
    /// Names starting with `u` are inputs, with `y` outputs; others are ignored.
    #[default]
    ByPrefix,
    /// The named columns, in this order.
    Explicit {
        /// Input column names.
        inputs: Vec<String>,
        /// Output column names.
        outputs: Vec<String>,
    },
}

/// The excitation applied when simulating a model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InputSignal {
    /// A random binary signal: each input channel takes ±`amplitude`, a new
    /// random level (fair coin, independent per channel) every `hold` samples.
    Prbs {
        /// Level magnitude (> 0).
        amplitude: f64,
        /// Samples each level is held (≥ 1).
        hold: usize,
    },
    /// White Gaussian input with standard deviation `std` (> 0) per channel.
    Gaussian {
        /// Standard deviation.
        std: f64,
    },
    /// The constant input `value` on every channel (not exciting: for tests of the refusal).
    Constant {
        /// The value.
        value: f64,
    },
}

/// How `Dataset::simulate` (feature `simulate-data`) generates data.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationOptions {
    /// Number of samples T.
    pub samples: usize,
    /// The excitation.
    pub input: InputSignal,
    /// Output noise standard deviation, relative to each output's own
    /// standard deviation over the noise-free run: y_k = C x_k + D u_k + σ·std(y)·e_k,
    /// e_k standard Gaussian. 0 for noise-free data.
    pub noise_relative: f64,
    /// Seed of the random streams (stream 0 drives the input, stream 1 the
    /// noise, so the same seed gives the same input with or without noise).
    pub seed: u64,
    /// Initial state x_0 (zeros when `None`).
    pub x0: Option<DVector<f64>>,
}

impl Default for SimulationOptions {
    fn default() -> Self {
        Self {
            samples: 1000,
            input: InputSignal::Prbs {
                amplitude: 1.0,
                hold: 1,
            },
            noise_relative: 0.0,
            seed: 0,
            x0: None,
        }
    }
}

fn names(prefix: &str, k: usize) -> Vec<String> {
    (0..k).map(|i| format!("{prefix}{i}")).collect()
}

impl Dataset {
    /// A data set from inputs (m × T) and outputs (p × T), column k being sample k;
    /// the columns are named `u0, u1, …` and `y0, y1, …`.
    ///
    /// Errors: different sample counts, no samples, a non-finite value.
    pub fn new(u: DMatrix<f64>, y: DMatrix<f64>) -> Result<Self, MpcError> {
        let (m, p) = (u.nrows(), y.nrows());
        Self::with_names(u, y, names("u", m), names("y", p))
    }

    /// Like [`Dataset::new`] with the given column names (one per row of `u` and of `y`).
    pub fn with_names(
        u: DMatrix<f64>,
        y: DMatrix<f64>,
        input_names: Vec<String>,
        output_names: Vec<String>,
    ) -> Result<Self, MpcError> {
        if u.ncols() != y.ncols() {
            return Err(MpcError::Shape {
                key: "dataset.y".into(),
                expected: format!("{} samples (as many as the inputs)", u.ncols()),
                got: format!("{} samples", y.ncols()),
            });
        }
        if u.ncols() == 0 {
            return Err(MpcError::Invalid {
                key: "dataset".into(),
                reason: "no samples".into(),
            });
        }
        if input_names.len() != u.nrows() || output_names.len() != y.nrows() {
            return Err(MpcError::Shape {
                key: "dataset.names".into(),
                expected: format!("{} input and {} output names", u.nrows(), y.nrows()),
                got: format!("{} and {}", input_names.len(), output_names.len()),
            });
        }
        if let Some(index) = u.iter().position(|v| !v.is_finite()) {
            return Err(MpcError::NonFinite {
                what: "dataset.u",
                index,
            });
        }
        if let Some(index) = y.iter().position(|v| !v.is_finite()) {
            return Err(MpcError::NonFinite {
                what: "dataset.y",
                index,
            });
        }
        Ok(Self {
            u,
            y,
            input_names,
            output_names,
        })
    }

    /// Number of samples T.
    pub fn len(&self) -> usize {
        self.u.ncols()
    }
    /// Always false: a data set holds at least one sample.
    pub fn is_empty(&self) -> bool {
        self.u.ncols() == 0
    }
    /// Number of inputs m.
    pub fn m(&self) -> usize {
        self.u.nrows()
    }
    /// Number of outputs p.
    pub fn p(&self) -> usize {
        self.y.nrows()
    }
    /// The inputs, m × T (column k is u_k).
    pub fn u(&self) -> &DMatrix<f64> {
        &self.u
    }
    /// The outputs, p × T (column k is y_k).
    pub fn y(&self) -> &DMatrix<f64> {
        &self.y
    }
    /// Input column names.
    pub fn input_names(&self) -> &[String] {
        &self.input_names
    }
    /// Output column names.
    pub fn output_names(&self) -> &[String] {
        &self.output_names
    }

    /// The samples `start..start+len` as a new data set.
    pub fn slice(&self, start: usize, len: usize) -> Result<Self, MpcError> {
        if len == 0 || start + len > self.len() {
            return Err(MpcError::Invalid {
                key: "dataset.slice".into(),
                reason: format!(
                    "samples {start}..{} are not inside 0..{}",
                    start + len,
                    self.len()
                ),
            });
        }
        Self::with_names(
            self.u.columns(start, len).into_owned(),
            self.y.columns(start, len).into_owned(),
            self.input_names.clone(),
            self.output_names.clone(),
        )
    }

    /// Reads a data set from CSV text (see the module docs for the layout).
    pub fn from_csv_str(text: &str, columns: &ColumnSelection) -> Result<Self, MpcError> {
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim_end_matches('\r')))
            .filter(|(_, l)| !l.trim().is_empty());
        let (header_line, header) = lines.next().ok_or_else(|| MpcError::Invalid {
            key: "csv".into(),
            reason: "empty file: expected a header line naming the columns".into(),
        })?;
        let head: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        for (j, name) in head.iter().enumerate() {
            if name.is_empty() {
                return Err(csv_err(header_line, j, name, "empty column name"));
            }
            if head[..j].contains(name) {
                return Err(csv_err(header_line, j, name, "duplicate column name"));
            }
        }
        let find = |want: &[String]| -> Result<Vec<usize>, MpcError> {
            want.iter()
                .map(|w| {
                    head.iter()
                        .position(|h| h == w)
                        .ok_or_else(|| MpcError::Invalid {
                            key: format!("csv line {header_line}"),
                            reason: format!("no column named \"{w}\" in the header"),
                        })
                })
                .collect()
        };
        let (ui, yi): (Vec<usize>, Vec<usize>) = match columns {
            ColumnSelection::ByPrefix => (
                (0..head.len())
                    .filter(|&j| head[j].starts_with('u'))
                    .collect(),
                (0..head.len())
                    .filter(|&j| head[j].starts_with('y'))
                    .collect(),
            ),
            ColumnSelection::Explicit { inputs, outputs } => (find(inputs)?, find(outputs)?),
        };
        if ui.is_empty() || yi.is_empty() {
            return Err(MpcError::Invalid {
                key: format!("csv line {header_line}"),
                reason: format!(
                    "need at least one input and one output column (names starting with `u` and `y`), got {} inputs and {} outputs",
                    ui.len(),
                    yi.len()
                ),
            });
        }
        let mut udata: Vec<f64> = Vec::new();
        let mut ydata: Vec<f64> = Vec::new();
        let mut row = vec![0.0; head.len()];
        let mut t = 0usize;
        for (line, text) in lines {
            let fields: Vec<&str> = text.split(',').collect();
            if fields.len() != head.len() {
                return Err(MpcError::Invalid {
                    key: format!("csv line {line}"),
                    reason: format!(
                        "expected {} fields (as in the header), got {}",
                        head.len(),
                        fields.len()
                    ),
                });
            }
            for (j, f) in fields.iter().enumerate() {
                let used = ui.contains(&j) || yi.contains(&j);
                if !used {
                    continue;
                }
                let v: f64 = f.trim().parse().map_err(|_| {
                    csv_err(
                        line,
                        j,
                        &head[j],
                        &format!("\"{}\" is not a number", f.trim()),
                    )
                })?;
                if !v.is_finite() {
                    return Err(csv_err(line, j, &head[j], "value is not finite"));
                }
                row[j] = v;
            }
            udata.extend(ui.iter().map(|&j| row[j]));
            ydata.extend(yi.iter().map(|&j| row[j]));
            t += 1;
        }
        if t == 0 {
            return Err(MpcError::Invalid {
                key: "csv".into(),
                reason: "no data lines after the header".into(),
            });
        }
        let u = DMatrix::from_column_slice(ui.len(), t, &udata);
        let y = DMatrix::from_column_slice(yi.len(), t, &ydata);
        let un = ui.iter().map(|&j| head[j].clone()).collect();
        let yn = yi.iter().map(|&j| head[j].clone()).collect();
        Self::with_names(u, y, un, yn)
    }

    /// Writes the data set as CSV: a header (input names, then output names)
    /// and one line per sample. Numbers use Rust's shortest round-trip form,
    /// so [`Dataset::from_csv_str`] reads back the same values.
    pub fn to_csv_string(&self) -> String {
        let mut s = String::new();
        let head: Vec<&str> = self
            .input_names
            .iter()
            .chain(self.output_names.iter())
            .map(String::as_str)
            .collect();
        s.push_str(&head.join(","));
        s.push('\n');
        for k in 0..self.len() {
            let vals: Vec<String> = self
                .u
                .column(k)
                .iter()
                .chain(self.y.column(k).iter())
                .map(|v| format!("{v}"))
                .collect();
            s.push_str(&vals.join(","));
            s.push('\n');
        }
        s
    }

    /// Simulates x_{k+1} = A x_k + B u_k, y_k = C x_k + D u_k + noise for
    /// k = 0..T−1 with the excitation and noise of `opts` (the model must have C).
    ///
    /// The noise standard deviation of output i is `noise_relative · std_i`,
    /// std_i the standard deviation of output i over the noise-free run.
    /// Errors: no C, zero samples, an invalid excitation or noise level, an x_0
    /// of the wrong length, a run that leaves the finite numbers.
    #[cfg(feature = "simulate-data")]
    pub fn simulate(model: &Model, opts: &SimulationOptions) -> Result<Self, MpcError> {
        let c = model.c_or_err("simulate")?;
        let d = model.d_or_zero();
        let (n, m, p, t) = (model.n(), model.m(), model.p(), opts.samples);
        if t == 0 {
            return Err(MpcError::Invalid {
                key: "samples".into(),
                reason: "must be at least 1".into(),
            });
        }
        if !(opts.noise_relative >= 0.0 && opts.noise_relative.is_finite()) {
            return Err(MpcError::Invalid {
                key: "noise".into(),
                reason: format!("must be a finite number ≥ 0, got {}", opts.noise_relative),
            });
        }
        let u = input_signal(&opts.input, m, t, opts.seed)?;
        let mut x = match &opts.x0 {
            None => DVector::zeros(n),
            Some(x0) if x0.len() == n => x0.clone(),
            Some(x0) => {
                return Err(MpcError::DimensionMismatch {
                    what: "x0",
                    expected: n,
                    got: x0.len(),
                })
            }
        };
        let mut y = DMatrix::zeros(p, t);
        for k in 0..t {
            let uk = u.column(k);
            let yk = c * &x + &d * uk;
            y.set_column(k, &yk);
            x = &model.a * &x + &model.b * uk;
        }
        if let Some(index) = y.iter().position(|v| !v.is_finite()) {
            return Err(MpcError::NonFinite {
                what: "simulated outputs (the run diverged)",
                index,
            });
        }
        if opts.noise_relative > 0.0 {
            let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
            rng.set_stream(1);
            let std: Vec<f64> = (0..p).map(|i| row_std(&y, i)).collect();
            for k in 0..t {
                for i in 0..p {
                    y[(i, k)] += opts.noise_relative * std[i] * gaussian(&mut rng);
                }
            }
        }
        Self::new(u, y)
    }
}

/// Standard deviation (population, 1/T) of row `i`.
#[cfg(feature = "simulate-data")]
pub(crate) fn row_std(y: &DMatrix<f64>, i: usize) -> f64 {
    let t = y.ncols() as f64;
    let mean = y.row(i).sum() / t;
    (y.row(i).iter().map(|v| (v - mean).powi(2)).sum::<f64>() / t).sqrt()
}

fn csv_err(line: usize, col: usize, name: &str, reason: &str) -> MpcError {
    MpcError::Invalid {
        key: format!("csv line {line}, column {} ({name})", col + 1),
        reason: reason.into(),
    }
}

/// A standard Gaussian sample (Box–Muller on two uniforms in (0, 1]).
#[cfg(feature = "simulate-data")]
fn gaussian(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The m × T input sequence of an excitation, from stream 0 of `seed`.
#[cfg(feature = "simulate-data")]
fn input_signal(
    sig: &InputSignal,
    m: usize,
    t: usize,
    seed: u64,
) -> Result<DMatrix<f64>, MpcError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(0);
    let bad = |reason: String| MpcError::Invalid {
        key: "input".into(),
        reason,
    };
    let mut u = DMatrix::zeros(m, t);
    match *sig {
        InputSignal::Prbs { amplitude, hold } => {
            if !(amplitude > 0.0 && amplitude.is_finite()) {
                return Err(bad(format!(
                    "PRBS amplitude must be > 0 and finite, got {amplitude}"
                )));
            }
            if hold == 0 {
                return Err(bad("PRBS hold must be at least 1 sample".into()));
            }
            for k in 0..t {
                for i in 0..m {
                    u[(i, k)] = if k % hold == 0 {
                        if rng.random_bool(0.5) {
                            amplitude
                        } else {
                            -amplitude
                        }
                    } else {
                        u[(i, k - 1)]
                    };
                }
            }
        }
        InputSignal::Gaussian { std } => {
            if !(std > 0.0 && std.is_finite()) {
                return Err(bad(format!(
                    "Gaussian input std must be > 0 and finite, got {std}"
                )));
            }
            for k in 0..t {
                for i in 0..m {
                    u[(i, k)] = std * gaussian(&mut rng);
                }
            }
        }
        InputSignal::Constant { value } => {
            if !value.is_finite() {
                return Err(bad("constant input must be finite".into()));
            }
            u.fill(value);
        }
    }
    Ok(u)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_round_trip_and_prefix_selection() {
        let text = "t,u0,y0,y1\n0,1.5,2,3\n1,-0.25,1e-3,4\n\n";
        let d = Dataset::from_csv_str(text, &ColumnSelection::ByPrefix).unwrap();
        assert_eq!((d.m(), d.p(), d.len()), (1, 2, 2));
        assert_eq!(d.u()[(0, 1)], -0.25);
        assert_eq!(d.y()[(0, 1)], 1e-3);
        let back = Dataset::from_csv_str(&d.to_csv_string(), &ColumnSelection::ByPrefix).unwrap();
        assert_eq!(back, d);
    }

    #[test]
    fn csv_errors_name_line_and_column() {
        let e = Dataset::from_csv_str("u0,y0\n1,2\n3,x\n", &ColumnSelection::ByPrefix).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("line 3") && msg.contains("column 2 (y0)"),
            "{msg}"
        );
        let e = Dataset::from_csv_str("u0,y0\n1,2,3\n", &ColumnSelection::ByPrefix).unwrap_err();
        assert!(e.to_string().contains("line 2"), "{e}");
        let e = Dataset::from_csv_str("a,b\n1,2\n", &ColumnSelection::ByPrefix).unwrap_err();
        assert!(e.to_string().contains("at least one input"), "{e}");
        let e = Dataset::from_csv_str("", &ColumnSelection::ByPrefix).unwrap_err();
        assert!(e.to_string().contains("empty"), "{e}");
        let e = Dataset::from_csv_str("u0,y0\n1,inf\n", &ColumnSelection::ByPrefix).unwrap_err();
        assert!(e.to_string().contains("not finite"), "{e}");
        let sel = ColumnSelection::Explicit {
            inputs: vec!["a".into()],
            outputs: vec!["zz".into()],
        };
        let e = Dataset::from_csv_str("a,b\n1,2\n", &sel).unwrap_err();
        assert!(e.to_string().contains("\"zz\""), "{e}");
    }

    #[test]
    fn same_seed_same_input_with_and_without_noise() {
        let model = Model {
            a: DMatrix::from_element(1, 1, 0.5),
            b: DMatrix::from_element(1, 1, 1.0),
            c: Some(DMatrix::from_element(1, 1, 1.0)),
            d: None,
            sample_time: None,
        };
        let mut opts = SimulationOptions {
            samples: 50,
            seed: 7,
            ..Default::default()
        };
        let clean = Dataset::simulate(&model, &opts).unwrap();
        opts.noise_relative = 0.1;
        let noisy = Dataset::simulate(&model, &opts).unwrap();
        assert_eq!(clean.u(), noisy.u());
        assert!(clean.y() != noisy.y());
        assert!(clean.u().iter().all(|v| v.abs() == 1.0));
    }
}
