//! `mpc-bench solve`: one problem document in, one solution document out.
//!
//! The document's `format` key chooses the path: `qp/1` is handed to the
//! backend as it is; `mpc-problem/1` is formulated (sparse or condensed),
//! solved, and mapped back to trajectories and the cost J of formats.md.

use qp_backends::io::{qp_from_json, QpSolutionDoc};
use qp_backends::{Backend, CommonSettings, QpSolver, SolveSummary};
use serde_json::Value;

use crate::error::BenchError;

/// What `solve` takes from the command line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveOptions {
    /// The backend.
    pub backend: Backend,
    /// The formulation (MPC problems only).
    pub formulation: mpc_qp::Formulation,
    /// The common settings (tolerance, iteration limit, ...).
    pub settings: CommonSettings,
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self {
            backend: Backend::Clarabel,
            formulation: mpc_qp::Formulation::Sparse,
            settings: CommonSettings::default(),
        }
    }
}

/// Solves the problem in `text` (JSON) and returns the solution document.
///
/// Errors are for unreadable or invalid input and for a backend that cannot
/// be set up; every solver outcome, infeasible included, is a document.
pub fn solve_text(text: &str, opts: &SolveOptions) -> Result<Value, BenchError> {
    let doc: Value = serde_json::from_str(text)
        .map_err(|e| BenchError::Input(format!("not valid JSON: {e}")))?;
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
        qp_backends::io::QP_FORMAT => solve_qp(doc, opts),
        mpc_qp::parse::FORMAT => crate::mpc_solve::solve_mpc(doc, opts),
        other => Err(BenchError::Input(format!(
            "format: unknown format \"{other}\", expected \"qp/1\" or \"mpc-problem/1\""
        ))),
    }
}

fn solve_qp(doc: &Value, opts: &SolveOptions) -> Result<Value, BenchError> {
    let qp = qp_from_json(doc).map_err(|e| BenchError::Input(e.to_string()))?;
    let mut solver = opts
        .backend
        .setup(&qp, &opts.settings)
        .map_err(BenchError::from_setup)?;
    let summary = solve_once(solver.as_mut())?;
    let sol = solver.solution();
    let gap = gap_bound_key(opts.backend, summary.gap_bound);
    let out = QpSolutionDoc::new(&qp, opts.backend.name(), &summary, sol.z, sol.y, gap);
    serde_json::to_value(out).map_err(|e| BenchError::Input(e.to_string()))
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
