//! `mpc-bench predict FILE`: the data-driven predictor of §6.1 on the model of
//! an `mpc-problem/1` file.
//!
//! 1. The problem's (discretized) model is simulated for `--samples` samples
//!    with a PRBS input of amplitude `--amplitude` (seed `--seed`) and output
//!    noise `--noise` (standard deviation relative to each output's own, see
//!    [`SimulationOptions::noise_relative`]). A model without C is observed
//!    through its states (C = I).
//! 2. The multi-step predictor with past window `--past` and future window
//!    `--future` is fitted ([`Predictor::fit`]).
//! 3. A second data set of the same length and noise level, with seed
//!    `seed + 1`, validates it ([`validate`]: every window, every step).
//! 4. `DIR/prediction.json` (`mpc-prediction/1`) holds the figures and
//!    `DIR/prediction.svg` the true and predicted outputs over a stretch of
//!    the validation data (consecutive future windows, each predicted from
//!    the measured past before it; one panel per output: the paper's Figure 1).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use mpc_qp::data_driven::{
    predict_stretch, validate, Dataset, FitOptions, InputSignal, Predictor, SimulationOptions,
    Validation,
};
use mpc_qp::{Model, MpcProblem};
use nalgebra::{DMatrix, DMatrixView};
use plotters::prelude::*;
use serde::Serialize;
use serde_json::json;

use crate::error::BenchError;
use crate::files::{create_dir, read_problem, write_json};

/// The `format` of the document `predict` writes.
pub const PREDICTION_FORMAT: &str = "mpc-prediction/1";

/// Arguments of `mpc-bench predict`.
#[derive(Debug, Clone, clap::Args)]
pub struct PredictArgs {
    /// The mpc-problem/1 file whose model generates the data.
    pub file: PathBuf,
    /// Samples in the identification data set (and in the validation one).
    #[arg(long, default_value_t = 1000)]
    pub samples: usize,
    /// Past window L (at least the system order for an exact predictor).
    #[arg(long, default_value_t = 10)]
    pub past: usize,
    /// Future window N (prediction horizon).
    #[arg(long, default_value_t = 20)]
    pub future: usize,
    /// Output noise standard deviation, relative to each output's standard deviation.
    #[arg(long, default_value_t = 0.0)]
    pub noise: f64,
    /// Seed of the identification data; the validation data use seed + 1.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// PRBS amplitude (the input takes ±amplitude).
    #[arg(long, default_value_t = 0.1)]
    pub amplitude: f64,
    /// Tikhonov regularization λ ≥ 0 of the least squares.
    #[arg(long, default_value_t = 0.0)]
    pub lambda: f64,
    /// Output folder for prediction.json and prediction.svg.
    #[arg(long, default_value = "prediction")]
    pub out: PathBuf,
    /// The memory budget (the data sets, the Hankel matrices and their factorizations).
    #[command(flatten)]
    pub memory: crate::commands::settings::MemoryArgs,
}

/// What `predict` computed and where it wrote it.
#[derive(Debug, Clone, Serialize)]
pub struct PredictReport {
    /// Per-output fit in percent on the validation data.
    pub fit_percent: Vec<f64>,
    /// Per-output range-normalized RMSE on the validation data.
    pub nrmse: Vec<f64>,
    /// The JSON document written.
    pub json_path: PathBuf,
    /// The SVG plot written.
    pub svg_path: PathBuf,
}

fn input_err(e: impl std::fmt::Display) -> BenchError {
    BenchError::Input(e.to_string())
}

/// The model of the problem, with C = I when the file gives no C.
fn observed_model(problem: &MpcProblem) -> Model {
    let mut model = problem.model.clone();
    if model.c.is_none() {
        let n = model.n();
        model.c = Some(DMatrix::identity(n, n));
        model.d = None;
    }
    model
}

/// Runs `mpc-bench predict` (see [`run_predict`]).
pub fn run(args: &PredictArgs) -> Result<ExitCode, BenchError> {
    run_predict(args).map(|_| ExitCode::SUCCESS)
}

/// Simulates, fits, validates, writes the JSON document and the plot; returns the figures.
pub fn run_predict(args: &PredictArgs) -> Result<PredictReport, BenchError> {
    let problem = read_problem(&args.file)?;
    // two data sets of `samples` samples; Hankel matrices of (L + N)(m + p)
    // rows and about `samples` columns, with their least-squares factors
    let (n, m, p) = (
        problem.n() as f64,
        problem.m() as f64,
        problem.p().max(1) as f64,
    );
    let rows = (args.past as f64 + args.future as f64) * (m + p);
    let cols = args.samples as f64;
    args.memory.check(
        8.0 * (6.0 * cols * (n + m + p) + 6.0 * rows * cols + 4.0 * rows * rows) + 1e6,
        "--samples",
        &format!(
            "{} samples with windows L = {}, N = {} give Hankel matrices of {rows:.1e} × {cols:.1e}",
            args.samples, args.past, args.future
        ),
    )?;
    let model = observed_model(&problem);
    let sim = |seed: u64| SimulationOptions {
        samples: args.samples,
        input: InputSignal::Prbs {
            amplitude: args.amplitude,
            hold: 1,
        },
        noise_relative: args.noise,
        seed,
        x0: None,
    };
    let validation_seed = args.seed.wrapping_add(1);
    let id = Dataset::simulate(&model, &sim(args.seed)).map_err(input_err)?;
    let val = Dataset::simulate(&model, &sim(validation_seed)).map_err(input_err)?;
    let opts = FitOptions {
        past: args.past,
        future: args.future,
        lambda: args.lambda,
    };
    let pred = Predictor::fit(&id, &opts).map_err(input_err)?;
    let v = validate(&pred, &val).map_err(input_err)?;

    create_dir(&args.out)?;
    let json_path = args.out.join("prediction.json");
    let doc = document(&problem.name, args, validation_seed, &pred, &v);
    write_json(&json_path, &doc)?;

    // The plot: up to 10 future windows (at most 200 samples) after the first past window.
    let blocks = ((val.len() - args.past) / args.future).clamp(1, (200 / args.future).max(1));
    let yhat = predict_stretch(&pred, &val, args.past, blocks).map_err(input_err)?;
    let ytrue = val.y().columns(args.past, blocks * args.future);
    let svg_path = args.out.join("prediction.svg");
    plot(
        &svg_path,
        args.past,
        ytrue,
        &yhat,
        val.output_names(),
        &v,
        problem.model.sample_time,
    )?;
    Ok(PredictReport {
        fit_percent: v.fit_percent,
        nrmse: v.nrmse,
        json_path,
        svg_path,
    })
}

/// The `mpc-prediction/1` document.
fn document(
    name: &str,
    args: &PredictArgs,
    validation_seed: u64,
    pred: &Predictor,
    v: &Validation,
) -> serde_json::Value {
    json!({
        "format": PREDICTION_FORMAT,
        "problem": name,
        "samples": args.samples,
        "past": args.past,
        "future": args.future,
        "noise": args.noise,
        "noise_kind": "relative to each output's standard deviation",
        "seed": args.seed,
        "validation_seed": validation_seed,
        "amplitude": args.amplitude,
        "lambda": args.lambda,
        "windows": v.windows,
        "fit_percent": v.fit_percent,
        "nrmse": v.nrmse,
        "rmse": v.rmse,
        "input_hankel_rank": pred.input_rank().rank,
        "regressor_rank": pred.regressor_rank().rank,
        "regressor_rows": pred.phi().ncols(),
    })
}

/// True (blue) vs predicted (red) outputs, one panel per output.
fn plot(
    path: &Path,
    start: usize,
    ytrue: DMatrixView<'_, f64>,
    yhat: &DMatrix<f64>,
    names: &[String],
    v: &Validation,
    ts: Option<f64>,
) -> Result<(), BenchError> {
    let p = ytrue.nrows();
    let len = ytrue.ncols();
    let plot_err =
        |e: String| BenchError::Input(format!("{}: cannot draw the plot: {e}", path.display()));
    let root = SVGBackend::new(path, (900, 60 + 200 * p as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(e.to_string()))?;
    let title = match ts {
        Some(t) => format!("True and predicted outputs (validation data, Ts = {t} s)"),
        None => "True and predicted outputs (validation data)".to_string(),
    };
    let root = root
        .titled(&title, ("sans-serif", 20))
        .map_err(|e| plot_err(e.to_string()))?;
    let panels = root.split_evenly((p, 1));
    for (i, area) in panels.iter().enumerate() {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in ytrue.row(i).iter().chain(yhat.row(i).iter()) {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
        let pad = ((hi - lo) * 0.05).max(1e-9);
        let x0 = start as f64;
        let x1 = (start + len) as f64;
        let name = names.get(i).cloned().unwrap_or_else(|| format!("y{i}"));
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!("{name}: fit {:.2} %", v.fit_percent[i]),
                ("sans-serif", 15),
            )
            .margin(8)
            .x_label_area_size(28)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, (lo - pad)..(hi + pad))
            .map_err(|e| plot_err(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("sample")
            .draw()
            .map_err(|e| plot_err(e.to_string()))?;
        let series = |m: &dyn Fn(usize) -> f64| {
            (0..len)
                .map(|k| ((start + k) as f64, m(k)))
                .collect::<Vec<_>>()
        };
        chart
            .draw_series(LineSeries::new(
                series(&|k| ytrue[(i, k)]),
                BLUE.stroke_width(2),
            ))
            .map_err(|e| plot_err(e.to_string()))?
            .label("true")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
        chart
            .draw_series(LineSeries::new(
                series(&|k| yhat[(i, k)]),
                RED.stroke_width(1),
            ))
            .map_err(|e| plot_err(e.to_string()))?
            .label("predicted")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| plot_err(e.to_string()))?;
    }
    root.present().map_err(|e| plot_err(e.to_string()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn aircraft_file() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../tests/data/problems/aircraft_ts005_input_bounds.json")
    }

    fn out_dir(name: &str) -> PathBuf {
        let target = std::env::var_os("CARGO_TARGET_DIR")
            .map(PathBuf::from)
            .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target"));
        target.join("predict-test").join(name)
    }

    #[test]
    fn predict_writes_the_document_and_the_plot() {
        let args = PredictArgs {
            file: aircraft_file(),
            samples: 600,
            past: 8,
            future: 10,
            noise: 0.0,
            seed: 3,
            amplitude: 0.1,
            lambda: 0.0,
            out: out_dir("noise-free"),
            memory: Default::default(),
        };
        let report = run_predict(&args).unwrap();
        // the sample file has no C: the 7 states are the outputs
        assert_eq!(report.fit_percent.len(), 7);
        let doc: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&report.json_path).unwrap()).unwrap();
        assert_eq!(doc["format"], PREDICTION_FORMAT);
        assert_eq!(doc["samples"], 600);
        assert_eq!(doc["past"], 8);
        assert_eq!(doc["future"], 10);
        assert_eq!(doc["fit_percent"].as_array().unwrap().len(), 7);
        assert_eq!(doc["nrmse"].as_array().unwrap().len(), 7);
        let svg = std::fs::read_to_string(&report.svg_path).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("polyline"));
        // the states the inputs reach are predicted exactly; state 7 (the
        // integrator of state 4) too, since it is observed here
        for (i, f) in report.fit_percent.iter().enumerate() {
            assert!(*f > 99.0, "state {i}: fit {f}");
        }
    }

    #[test]
    fn predict_rejects_bad_input() {
        let mut args = PredictArgs {
            file: aircraft_file(),
            samples: 50,
            past: 8,
            future: 10,
            noise: 0.0,
            seed: 3,
            amplitude: 0.1,
            lambda: 0.0,
            out: out_dir("rejected"),
            memory: Default::default(),
        };
        let e = run_predict(&args).unwrap_err().to_string();
        assert!(e.contains("not enough samples"), "{e}");
        args.samples = 600;
        args.noise = -1.0;
        assert!(run_predict(&args).is_err());
        args.noise = 0.0;
        args.file = out_dir("missing.json");
        assert!(matches!(run_predict(&args), Err(BenchError::Io { .. })));
    }
}
