//! `mpc-bench stability FILE [--gain FILE]`: the §4 analysis of a problem's
//! discretized model, as an `mpc-stability/1` document.
//!
//! The gain file holds the m×n matrix H of u = Hx as a row-major nested array,
//! or an object with the key `gain` holding one.

use std::path::PathBuf;
use std::process::ExitCode;

use nalgebra::DMatrix;
use serde_json::Value;

use crate::error::BenchError;
use crate::files::{pretty_json, read_problem, read_text, write_out};

/// Arguments of `mpc-bench stability`.
#[derive(Debug, Clone, clap::Args)]
pub struct StabilityArgs {
    /// The `mpc-problem/1` file.
    pub file: PathBuf,
    /// A JSON file with a gain H (m×n, u = Hx) to analyze instead of the LQR gain.
    #[arg(long)]
    pub gain: Option<PathBuf>,
    /// Write the document here instead of stdout.
    #[arg(long)]
    pub output: Option<PathBuf>,
    /// The memory budget (the dense n×n and 2n×2n matrices of the analysis).
    #[command(flatten)]
    pub memory: crate::commands::settings::MemoryArgs,
}

/// Reads a gain matrix document (see the module docs).
pub fn parse_gain(text: &str) -> Result<DMatrix<f64>, BenchError> {
    let v: Value = qp_backends::json::parse_document(text)
        .map_err(|e| BenchError::Input(format!("gain: {e}")))?;
    let m = match &v {
        Value::Object(o) => o.get("gain").ok_or_else(|| {
            BenchError::Input("gain: missing key `gain` (an m×n row-major matrix)".into())
        })?,
        other => other,
    };
    let rows = m
        .as_array()
        .ok_or_else(|| BenchError::Input("gain: expected an m×n row-major nested array".into()))?;
    let ncols = rows.first().and_then(Value::as_array).map_or(0, Vec::len);
    if rows.is_empty() || ncols == 0 {
        return Err(BenchError::Input(
            "gain: expected a nonempty m×n row-major nested array".into(),
        ));
    }
    let mut data = Vec::with_capacity(rows.len() * ncols);
    for (i, row) in rows.iter().enumerate() {
        let row = row.as_array().filter(|r| r.len() == ncols).ok_or_else(|| {
            BenchError::Input(format!("gain[{i}]: expected a row of {ncols} numbers"))
        })?;
        for (j, x) in row.iter().enumerate() {
            let x = x.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
                BenchError::Input(format!("gain[{i}][{j}]: expected a finite number"))
            })?;
            data.push(x);
        }
    }
    Ok(DMatrix::from_row_slice(rows.len(), ncols, &data))
}

/// Runs `mpc-bench stability`: the document on stdout, or in `--output`.
pub fn run(args: &StabilityArgs) -> Result<ExitCode, BenchError> {
    let doc = document(args)?;
    write_out(args.output.as_deref(), &pretty_json(&doc)?)?;
    Ok(ExitCode::SUCCESS)
}

/// Runs the analysis and returns the `mpc-stability/1` document.
pub fn document(args: &StabilityArgs) -> Result<Value, BenchError> {
    let problem = read_problem(&args.file)?;
    // the DARE, Lyapunov and LMI computations hold a few dozen dense n×n
    // matrices and the (2n + m)-sized blocks of (31)
    let (n, m) = (problem.n() as f64, problem.m() as f64);
    args.memory.check(
        8.0 * (64.0 * n * n + 16.0 * (2.0 * n + m) * (2.0 * n + m)) + 1e6,
        "model.A",
        &format!(
            "n = {} states make the dense matrices of the stability analysis",
            problem.n()
        ),
    )?;
    let gain = match &args.gain {
        Some(p) => Some(parse_gain(&read_text(p)?)?),
        None => None,
    };
    let report = mpc_qp::stability::stability_report(&problem, gain.as_ref())
        .map_err(|e| BenchError::Input(e.to_string()))?;
    serde_json::to_value(&report).map_err(|e| BenchError::Input(e.to_string()))
}
