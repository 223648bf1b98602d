//! The offset-free controller's step allocates nothing: estimator update,
//! target, offsets, QP update, warm start and solve, over 1 000 closed-loop
//! steps of a mismatched plant in both formulations and for both
//! disturbance kinds, for the native backends. Clarabel is measured and
//! reported, not asserted (it makes one allocation per solve).
//!
//! One `#[test]` only, and the counter is per thread.

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::count_allocations;
use mpc_qp::{Controller, Formulation, MpcProblem, OffsetFreeController};
use qp_backends::{Backend, CommonSettings};
use serde_json::json;

fn problem(kind: &str) -> MpcProblem {
    MpcProblem::from_json(&json!({
        "format": "mpc-problem/1",
        "model": {
            "A": [[0.9, 0.1, 0.0], [0.0, 0.8, 0.1], [0.05, 0.0, 0.7]],
            "B": [[0.5, 0.0], [0.1, 0.3], [0.0, 0.4]],
            "C": [[1, 0, 0], [0, 0, 1]]
        },
        "horizon": 10,
        "cost": {"track": "output", "Q": {"diag": [1, 1]}, "R": {"diag": [0.1, 0.1]}, "P": "dare"},
        "constraints": {"u_min": [-1, -1], "u_max": [1, 1], "du_min": [-0.3, -0.3], "du_max": [0.3, 0.3], "y_max": [1.2, 1.2]},
        "x0": [0, 0, 0],
        "reference": [[1.0, -0.5]],
        "offset_free": {"disturbance": kind}
    }))
    .expect("valid problem")
}

/// `steps` steps against the plant (gain 15 % higher, input disturbance),
/// a square-wave reference set in place; the allocation count.
fn closed_loop(ctrl: &mut OffsetFreeController, pb: &MpcProblem, steps: usize) -> usize {
    let (a, b) = (&pb.model.a, &pb.model.b);
    let mut x = [0.0; 3];
    let mut next = [0.0; 3];
    let mut u = [0.0; 2];
    let mut u_prev = [0.0; 2];
    let mut y = [0.0; 2];
    let (_, count) = count_allocations(|| {
        for k in 0..steps {
            let level = if (k / 40) % 2 == 0 { 1.0 } else { -0.5 };
            ctrl.set_references_with(&mut |_, r| {
                r[0] = level;
                r[1] = -0.5 * level;
            })
            .expect("window");
            y[0] = x[0];
            y[1] = x[2];
            ctrl.step_into(&y, &mut u).expect("step");
            for i in 0..3 {
                let mut v = 0.0;
                for j in 0..3 {
                    v += a[(i, j)] * x[j];
                }
                for j in 0..2 {
                    v += 1.15 * b[(i, j)] * (u[j] + 0.05);
                }
                next[i] = v;
            }
            x = next;
            u_prev = u;
        }
    });
    assert!(u_prev.iter().all(|v| v.is_finite()));
    count
}

#[test]
fn offset_free_step_allocates_nothing_for_the_native_backends() {
    let mut failures = Vec::new();
    for kind in ["output", "input"] {
        let pb = problem(kind);
        for backend in [
            Backend::NewtonPd,
            Backend::Newton,
            Backend::Subgradient,
            Backend::Clarabel,
        ] {
            if !backend.is_built() {
                continue;
            }
            let settings = CommonSettings {
                max_iter: match backend {
                    Backend::Subgradient => Some(30),
                    Backend::Newton => Some(40),
                    _ => None,
                },
                ..CommonSettings::default()
            };
            for formulation in Formulation::ALL {
                let mut ctrl = Controller::offset_free(&pb, formulation, backend, &settings)
                    .expect("controller");
                closed_loop(&mut ctrl, &pb, 5);
                let steps = if backend == Backend::Clarabel {
                    100
                } else {
                    1000
                };
                let count = closed_loop(&mut ctrl, &pb, steps);
                eprintln!("{kind} {backend} {formulation}: {count} allocations over {steps} steps");
                if backend != Backend::Clarabel && count != 0 {
                    failures.push(format!(
                        "{kind} {backend} {formulation}: {count} allocations"
                    ));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
