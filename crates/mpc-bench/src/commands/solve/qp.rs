//! The `qp/1` path of `solve`: the QP goes to the backend as it is; the
//! answer is a `qp-solution/1` document (z, y in OSQP's sign convention).

use qp_backends::io::{qp_from_json, QpSolutionDoc};
use serde_json::Value;

use super::{gap_bound_key, solve_once, SolveOptions};
use crate::error::BenchError;

/// Solves a `qp/1` document and returns its `qp-solution/1` document.
pub fn solve_qp(doc: &Value, opts: &SolveOptions) -> Result<Value, BenchError> {
    let qp = qp_from_json(doc).map_err(|e| BenchError::Input(e.to_string()))?;
    let (bytes, what) = setup_memory(&qp, opts.backend);
    opts.memory.check(bytes, "n", &what)?;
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

/// The estimated bytes of `backend`'s setup on `qp` and what sets them: the
/// matrices and the workspace vectors of every backend, and the dense n×n
/// Hessian (with its factor) and dense rows of a backend that prefers the
/// dense form.
pub fn setup_memory(qp: &qp_backends::Qp, backend: qp_backends::Backend) -> (f64, String) {
    let (n, m) = (qp.n() as f64, qp.m() as f64);
    let nnz = (qp.p().nnz() + qp.a().nnz()) as f64;
    let sparse = 1e6 + 160.0 * nnz + 400.0 * (n + m);
    match backend.capabilities().preferred_form {
        qp_backends::ProblemForm::Dense => (
            sparse + 8.0 * (3.0 * n * n + 2.0 * m * n),
            format!(
                "{} variables and {} rows make the dense n×n and m×n matrices of backend {}",
                qp.n(),
                qp.m(),
                backend.name()
            ),
        ),
        qp_backends::ProblemForm::Sparse => (
            sparse,
            format!(
                "{} variables, {} rows and {} nonzeros",
                qp.n(),
                qp.m(),
                qp.p().nnz() + qp.a().nnz()
            ),
        ),
    }
}
