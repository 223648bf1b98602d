//! `mpc-bench bench`: every built backend on the built-in samples, with the
//! optimality gap against each sample's trusted reference.
//!
//! Times are medians of repeated solves on a shared machine: compare ratios
//! measured in one run, not absolute figures across runs.

use std::path::PathBuf;
use std::process::ExitCode;

use qp_backends::{Backend, CommonSettings};
use serde::Serialize;
use serde_json::Value;

use crate::error::BenchError;
use crate::solve::{solve_value, SolveOptions};

/// The built-in samples: each problem with its reference, embedded in the binary.
pub const SAMPLES: &[(&str, &str, &str)] = &[
    ("aircraft_ts005_input_bounds", include_str!("../data/samples/aircraft_ts005_input_bounds.json"), include_str!("../data/samples/aircraft_ts005_input_bounds.ref.json")),
    ("formats_example", include_str!("../data/samples/formats_example.json"), include_str!("../data/samples/formats_example.ref.json")),
    ("infeasible_double_integrator", include_str!("../data/samples/infeasible_double_integrator.json"), include_str!("../data/samples/infeasible_double_integrator.ref.json")),
    ("oscillating_masses_N15", include_str!("../data/samples/oscillating_masses_N15.json"), include_str!("../data/samples/oscillating_masses_N15.ref.json")),
    ("qp_small_mixed_n8", include_str!("../data/samples/qp_small_mixed_n8.json"), include_str!("../data/samples/qp_small_mixed_n8.ref.json")),
    ("qp_tiny", include_str!("../data/samples/qp_tiny.json"), include_str!("../data/samples/qp_tiny.ref.json")),
    ("soft_double_integrator", include_str!("../data/samples/soft_double_integrator.json"), include_str!("../data/samples/soft_double_integrator.ref.json")),
    ("uav_state_tracking", include_str!("../data/samples/uav_state_tracking.json"), include_str!("../data/samples/uav_state_tracking.ref.json")),
];

/// Arguments of `mpc-bench bench`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// Output folder for report.md and results.json.
    #[arg(long, default_value = "bench-report")]
    pub out: PathBuf,
    /// Repeats per measurement (the median is reported).
    #[arg(long, default_value_t = 5)]
    pub repeats: usize,
}

/// One measurement.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// Problem name.
    pub problem: String,
    /// Backend name.
    pub backend: String,
    /// Formulation (`-` for a QP file).
    pub formulation: String,
    /// Status of the last repeat.
    pub status: String,
    /// Reference status.
    pub ref_status: String,
    /// Cost (MPC) or objective (QP).
    pub value: Option<f64>,
    /// |value − reference| / max(1, |reference|).
    pub gap: Option<f64>,
    /// Iterations.
    pub iterations: usize,
    /// Median solve seconds.
    pub solve_time_s: f64,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

/// Runs the samples and writes the report.
pub fn run(args: &BenchArgs) -> Result<ExitCode, BenchError> {
    let mut rows = Vec::new();
    for &(name, text, ref_text) in SAMPLES {
        let doc: Value = serde_json::from_str(text).map_err(|e| BenchError::Input(format!("{name}: {e}")))?;
        let reference: Value = serde_json::from_str(ref_text).map_err(|e| BenchError::Input(format!("{name}: {e}")))?;
        let is_qp = doc["format"] == "qp/1";
        let ref_value = reference
            .get(if is_qp { "objective" } else { "cost" })
            .and_then(Value::as_f64);
        let ref_status = reference["status"].as_str().unwrap_or("?").to_string();
        let forms: &[mpc_qp::Formulation] = if is_qp {
            &[mpc_qp::Formulation::Sparse]
        } else {
            &[mpc_qp::Formulation::Sparse, mpc_qp::Formulation::Condensed]
        };
        for backend in Backend::built() {
            for &formulation in forms {
                let opts = SolveOptions {
                    backend,
                    formulation,
                    settings: CommonSettings::default(),
                };
                let mut times = Vec::new();
                let mut last = Value::Null;
                for _ in 0..args.repeats.max(1) {
                    last = solve_value(&doc, &opts)?;
                    times.push(last["solve_time_s"].as_f64().unwrap_or(f64::NAN));
                }
                let value = last.get(if is_qp { "objective" } else { "cost" }).and_then(Value::as_f64);
                let gap = match (value, ref_value) {
                    (Some(v), Some(r)) => Some((v - r).abs() / r.abs().max(1.0)),
                    _ => None,
                };
                rows.push(Row {
                    problem: name.to_string(),
                    backend: backend.name().to_string(),
                    formulation: if is_qp { "-".into() } else { format!("{formulation:?}").to_lowercase() },
                    status: last["status"].as_str().unwrap_or("?").to_string(),
                    ref_status: ref_status.clone(),
                    value,
                    gap,
                    iterations: last["iterations"].as_u64().unwrap_or(0) as usize,
                    solve_time_s: median(times),
                });
            }
        }
    }
    std::fs::create_dir_all(&args.out).map_err(|source| BenchError::Io {
        path: args.out.display().to_string(),
        source,
    })?;
    let mut md = String::from("# mpc-bench report\n\nTimes are medians of repeated solves on a shared machine.\n\n");
    md.push_str("| problem | backend | formulation | status | reference | gap | iterations | solve time (s) |\n");
    md.push_str("| --- | --- | --- | --- | --- | ---: | ---: | ---: |\n");
    for r in &rows {
        md.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {:.3e} |\n",
            r.problem,
            r.backend,
            r.formulation,
            r.status,
            r.ref_status,
            r.gap.map_or("-".into(), |g| format!("{g:.1e}")),
            r.iterations,
            r.solve_time_s
        ));
    }
    let write = |file: &str, text: String| {
        let path = args.out.join(file);
        std::fs::write(&path, text).map_err(|source| BenchError::Io {
            path: path.display().to_string(),
            source,
        })
    };
    write("report.md", md.clone())?;
    write(
        "results.json",
        serde_json::to_string_pretty(&rows).map_err(|e| BenchError::Input(e.to_string()))?,
    )?;
    print!("{md}");
    Ok(ExitCode::SUCCESS)
}
