//! The `qp/1` path of `solve`: the QP goes to the backend as it is; the
//! answer is a `qp-solution/1` document (z, y in OSQP's sign convention).

use qp_backends::io::{qp_from_json, QpSolutionDoc};
use serde_json::Value;

use super::{gap_bound_key, solve_once, SolveOptions};
use crate::error::BenchError;

/// Solves a `qp/1` document and returns its `qp-solution/1` document.
pub fn solve_qp(doc: &Value, opts: &SolveOptions) -> Result<Value, BenchError> {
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
