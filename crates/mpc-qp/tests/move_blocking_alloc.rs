//! `Controller::step` allocates nothing with move blocking: the blocked QP
//! update, the blocked warm start and the expansion of the plan, over 1 000
//! closed-loop steps in both formulations for the native interior-point
//! backends. One `#[test]`; the counter is per thread.

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::count_allocations;
use mpc_qp::{Controller, Formulation, MpcProblem};
use qp_backends::{Backend, CommonSettings};
use serde_json::json;

#[test]
fn blocked_step_allocates_nothing() {
    let pb = MpcProblem::from_json(&json!({
        "format": "mpc-problem/1",
        "model": {
            "time": "continuous", "sample_time": 0.05,
            "A": [[-3.3978, 0.0227, 0.0972], [0, 0, 1], [-1.0041, 0, -2.2879]],
            "B": [[0.7683], [0], [-5.9902]],
            "C": [[3, -2, 1]]
        },
        "horizon": 12,
        "cost": { "track": "output", "Q": [[10]], "R": [[0.1]] },
        "constraints": { "u_min": [-1.5], "u_max": [1.5], "du_min": [-0.4], "du_max": [0.4], "y_max": [1.1] },
        "x0": [0, 0, 0],
        "reference": [[1.0]],
        "move_blocking": [1, 1, 2, 3, 5]
    }))
    .expect("valid problem");
    let mut failures = Vec::new();
    for backend in [Backend::NewtonPd, Backend::Newton] {
        let settings = CommonSettings {
            max_iter: (backend == Backend::Newton).then_some(40),
            ..CommonSettings::default()
        };
        for formulation in Formulation::ALL {
            let mut ctrl =
                Controller::new(&pb, formulation, backend, &settings).expect("controller");
            let (a, b) = (&pb.model.a, &pb.model.b);
            let mut x = [0.0; 3];
            let mut next = [0.0; 3];
            let mut u = [0.0; 1];
            let mut run = |steps: usize| {
                count_allocations(|| {
                    for k in 0..steps {
                        let level = if (k / 50) % 2 == 0 { 1.0 } else { -0.5 };
                        ctrl.set_references_with(&mut |_, r| r[0] = level)
                            .expect("window");
                        ctrl.step_into(&x, &mut u).expect("step");
                        for i in 0..3 {
                            next[i] =
                                (0..3).map(|j| a[(i, j)] * x[j]).sum::<f64>() + b[(i, 0)] * u[0];
                        }
                        x = next;
                    }
                })
                .1
            };
            run(5);
            let count = run(1000);
            eprintln!("{backend} {formulation}: {count} allocations over 1000 steps");
            if count != 0 {
                failures.push(format!("{backend} {formulation}: {count}"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
