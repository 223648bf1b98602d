//! `mpc-bench solve FILE`: one problem document in, one solution document
//! out (stdout, or `--output FILE`).
//!
//! The document's `format` key chooses the path: `qp/1` is handed to the
//! backend as it is ([`qp`]); `mpc-problem/1` is formulated (sparse or
//! condensed), solved, and mapped back to trajectories and the cost J of
//! formats.md ([`mpc`]). Every solver outcome, infeasible included, is a
//! document and exit 0; unreadable or invalid input exits 2.

pub mod mpc;
pub mod qp;

use std::path::PathBuf;
use std::process::ExitCode;

use qp_backends::{Backend, CommonSettings, QpSolver, SolveSummary};
use serde_json::Value;

use super::settings::{MemoryArgs, SettingsArgs};
use crate::error::BenchError;
use crate::files;

/// Arguments of `mpc-bench solve`.
#[derive(Debug, Clone, clap::Args)]
pub struct SolveArgs {
    /// The problem file (its `format` key chooses mpc-problem/1 or qp/1).
    pub file: PathBuf,
    /// The backend (default: active-set, the engine's default).
    #[arg(long, value_enum, default_value_t = Backend::default())]
    pub backend: Backend,
    /// The formulation of an MPC problem (default: the backend's preferred
    /// one: condensed for active-set and the subgradient methods, sparse
    /// for the others; sparse for a move-blocked problem on a plant
    /// unstable over the horizon, whose held inputs the condensed form
    /// cannot pre-stabilize).
    #[arg(long, value_enum)]
    pub formulation: Option<mpc_qp::Formulation>,
    /// Backend settings.
    #[command(flatten)]
    pub settings: SettingsArgs,
    /// The memory budget.
    #[command(flatten)]
    pub memory: MemoryArgs,
    /// Write the document here instead of stdout.
    #[arg(long)]
    pub output: Option<PathBuf>,
}

/// Runs `mpc-bench solve`: checks the settings and the backend, solves the
/// file and writes its solution document.
pub fn run(args: &SolveArgs) -> Result<ExitCode, BenchError> {
    let settings = args.settings.settings()?;
    if !args.backend.is_built() {
        // Setup says why (and how to enable it).
        args.backend
            .setup(&trivial_qp()?, &settings)
            .map(|_| ())
            .map_err(BenchError::Solver)?;
    }
    let opts = SolveOptions {
        backend: args.backend,
        formulation: args.formulation,
        settings,
        memory: args.memory,
    };
    let text = files::read_text(&args.file)?;
    let doc = solve_text(&text, &opts)?;
    files::write_out(args.output.as_deref(), &files::pretty_json(&doc)?)?;
    Ok(ExitCode::SUCCESS)
}

/// A 1-variable QP used only to ask a backend that is not built for its error.
fn trivial_qp() -> Result<qp_backends::Qp, BenchError> {
    qp_backends::Qp::new(
        qp_backends::CscMatrix::identity(1),
        vec![0.0],
        0.0,
        qp_backends::CscMatrix::zeros(0, 1),
        vec![],
        vec![],
    )
    .map_err(|e| BenchError::Input(e.to_string()))
}

/// What `solve` takes from the command line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveOptions {
    /// The backend.
    pub backend: Backend,
    /// The formulation (MPC problems only); `None`: the backend's choice
    /// for the problem ([`mpc_qp::Formulation::preferred_for_problem`]).
    pub formulation: Option<mpc_qp::Formulation>,
    /// The common settings (tolerance, iteration limit, ...).
    pub settings: CommonSettings,
    /// The memory budget (default 2 GiB).
    pub memory: MemoryArgs,
}

impl Default for SolveOptions {
    /// The default backend on its preferred formulation for each problem, default settings.
    fn default() -> Self {
        let backend = Backend::default();
        Self {
            backend,
            formulation: None,
            settings: CommonSettings::default(),
            memory: MemoryArgs::default(),
        }
    }
}

/// Solves the problem in `text` (JSON) and returns the solution document.
///
/// The text is read by [`qp_backends::json::parse_document`], the reader of
/// both formats: duplicate keys are refused and invalid JSON (`NaN`,
/// `Infinity`, `1e999`) is reported with the key where it stands. Errors
/// are for unreadable or invalid input and for a backend that cannot be set
/// up; every solver outcome, infeasible included, is a document.
pub fn solve_text(text: &str, opts: &SolveOptions) -> Result<Value, BenchError> {
    let doc =
        qp_backends::json::parse_document(text).map_err(|e| BenchError::Input(e.to_string()))?;
    solve_value(&doc, opts)
}

/// Solves a parsed problem document.
pub fn solve_value(doc: &Value, opts: &SolveOptions) -> Result<Value, BenchError> {
    let format = doc
        .get("format")
        .ok_or_else(|| BenchError::Input("format: missing required key".into()))?
        .as_str()
        .ok_or_else(|| BenchError::Input("format: expected a string".into()))?;
    match format {
        qp_backends::io::QP_FORMAT => qp::solve_qp(doc, opts),
        mpc_qp::parse::FORMAT => mpc::solve_mpc(doc, opts),
        other => Err(BenchError::Input(format!(
            "format: unknown format {}, expected \"qp/1\" or \"mpc-problem/1\"",
            qp_backends::json::quote(other)
        ))),
    }
}

/// Solves once; a numerical breakdown is the status `numerical_error` in
/// the summary (a document is still written); an error stops the command.
pub fn solve_once(solver: &mut dyn QpSolver) -> Result<SolveSummary, BenchError> {
    solver.solve().map_err(BenchError::Solver)
}

/// The `gap_bound` key: present (possibly `null`) for the backends whose
/// gap bound is a certificate ([`qp_backends::Capabilities::gap_certificate`]);
/// absent for the others.
pub fn gap_bound_key(backend: Backend, bound: Option<f64>) -> Option<Option<f64>> {
    backend.capabilities().gap_certificate.then_some(bound)
}
