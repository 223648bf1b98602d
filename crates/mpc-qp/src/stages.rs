//! The stage descriptor of the sparse QP ([`qp_backends::StageStructure`]),
//! computed from the builder's layout (see [`crate::sparse`]).
//!
//! Stage k = 0..N of the sparse QP:
//!
//! | stage | state | inputs | dynamics rows | constraint rows |
//! | --- | --- | --- | --- | --- |
//! | 0 | — (x₀ is data) | u_0 | x_1 = A x₀ + B u_0 | input and rate rows of step 0 |
//! | 1..N−1 | x_k | u_k, slacks of step k | x_{k+1} = A x_k + B u_k | input and rate rows of step k, state and output rows of step k, `s ≥ 0` of step k |
//! | N | x_N | slacks of step N | — | state and output rows of step N, `s ≥ 0` of step N |
//!
//! The rate rows of step k ≥ 1 touch u_{k−1}, an input of the previous
//! stage, which the descriptor allows.

use qp_backends::{Stage, StageStructure};

use crate::error::MpcError;
use crate::formulation::{FamilyBounds, SoftLayout};

/// The stages of the sparse QP with `n` states, `m` inputs, horizon
/// `horizon`, the input and rate bounds `ub`, `dub`, the state and output
/// bounds `xb`, `yb` and the slack layout `soft`, in the row order of
/// [`crate::sparse`].
pub(crate) fn sparse_stages(
    n: usize,
    m: usize,
    horizon: usize,
    ub: &FamilyBounds,
    dub: &FamilyBounds,
    xb: &FamilyBounds,
    yb: &FamilyBounds,
    soft: &SoftLayout,
) -> Result<StageStructure, MpcError> {
    let nu = horizon * m;
    let input_rows = ub.rows.len() + dub.rows.len();
    // A soft row has one QP row per finite side; a hard row has one.
    let family_rows = |fb: &FamilyBounds, is_soft: bool| -> usize {
        if is_soft {
            fb.rows
                .iter()
                .map(|&i| usize::from(fb.lo[i].is_finite()) + usize::from(fb.hi[i].is_finite()))
                .sum()
        } else {
            fb.rows.len()
        }
    };
    let so_rows = family_rows(xb, soft.x.is_some()) + family_rows(yb, soft.y.is_some());
    let ns = soft.per_step();
    let input_base = horizon * n;
    let so_base = input_base + horizon * input_rows;
    let slack_row_base = so_base + horizon * so_rows;
    let range = |start: usize, len: usize| (start..start + len).collect::<Vec<_>>();

    let mut stages = Vec::with_capacity(horizon + 1);
    for k in 0..=horizon {
        let mut stage = Stage::default();
        if k >= 1 {
            stage.state = range(nu + (k - 1) * n, n);
        }
        if k < horizon {
            stage.inputs = range(k * m, m);
            stage.dynamics = range(k * n, n);
            stage.rows = range(input_base + k * input_rows, input_rows);
        }
        if k >= 1 {
            stage
                .inputs
                .extend(soft.first_col(k)..soft.first_col(k) + ns);
            stage
                .rows
                .extend(so_base + (k - 1) * so_rows..so_base + k * so_rows);
            stage
                .rows
                .extend(slack_row_base + (k - 1) * ns..slack_row_base + k * ns);
        }
        stages.push(stage);
    }
    Ok(StageStructure::new(stages)?)
}
