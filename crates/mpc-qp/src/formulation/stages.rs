//! The stage descriptor of the sparse QP ([`qp_backends::StageStructure`]),
//! computed from the builder's variable layout and the pattern of A (see
//! [`super::sparse`]).
//!
//! Stage k = 0..N of the sparse QP:
//!
//! | stage | state | inputs | dynamics rows |
//! | --- | --- | --- | --- |
//! | 0 | — (x₀ is data) | u_0 | x_1 = A x₀ + B u_0 + e |
//! | 1..N−1 | x_k | u_k, slacks of step k | x_{k+1} = A x_k + B u_k + e |
//! | N | x_N | slacks of step N | — |
//!
//! Every other row (input, rate, state, output, `s ≥ 0`, terminal-set rows)
//! belongs to the latest stage among the variables it touches: the rate
//! rows of step k ≥ 1 touch u_{k−1} too, an input of the previous stage,
//! which the descriptor allows; the terminal set `H x_N ≤ h` is a row of
//! stage N. Reading the rows off A keeps the descriptor right for every row
//! family the builder emits, and [`qp_backends::Qp::with_stages`] checks it.
//!
//! With `move_blocking` joining steps, one block input enters the dynamics
//! of several stages: the QP is no chain of stages and carries no
//! descriptor (a backend that needs one refuses it by name).

use qp_backends::{Qp, Stage, StageStructure};

use super::rows::SoftLayout;
use crate::error::MpcError;

/// Attaches the stages of the sparse QP `qp` (n states, m inputs, horizon
/// `horizon`, one input column per step, the slack layout `soft`).
pub(crate) fn with_sparse_stages(
    qp: Qp,
    n: usize,
    m: usize,
    horizon: usize,
    soft: &SoftLayout,
) -> Result<Qp, MpcError> {
    let nu = horizon * m;
    let ns = soft.per_step();
    let mut stages: Vec<Stage> = (0..=horizon).map(|_| Stage::default()).collect();
    let mut var_stage = vec![0usize; qp.n()];
    for (k, stage) in stages.iter_mut().enumerate() {
        if k < horizon {
            stage.inputs.extend(k * m..(k + 1) * m);
            stage.dynamics.extend(k * n..(k + 1) * n);
        }
        if k >= 1 {
            stage.state.extend(nu + (k - 1) * n..nu + k * n);
            stage
                .inputs
                .extend(soft.first_col(k)..soft.first_col(k) + ns);
        }
        for &j in stage.state.iter().chain(&stage.inputs) {
            var_stage[j] = k;
        }
    }
    // The other rows: the latest stage of the variables each touches.
    let a = qp.a();
    let dyn_rows = horizon * n;
    let mut row_stage: Vec<Option<usize>> = vec![None; qp.m()];
    for (j, &st) in var_stage.iter().enumerate() {
        for idx in a.colptr[j]..a.colptr[j + 1] {
            let r = a.rowval[idx];
            if r >= dyn_rows {
                row_stage[r] = Some(row_stage[r].map_or(st, |s: usize| s.max(st)));
            }
        }
    }
    for (r, st) in row_stage.iter().enumerate().skip(dyn_rows) {
        // A row without entries constrains nothing: it goes to the last stage.
        stages[st.unwrap_or(horizon)].rows.push(r);
    }
    Ok(qp.with_stages(StageStructure::new(stages)?)?)
}
