//! The `active-set` backend in a `Controller` allocates nothing per step:
//! 10 000 closed-loop steps counted from the first step after construction
//! (no warm-up), stepped on another thread than the one that built the
//! controller, in both formulations, on a stable and on an unstable
//! (pre-stabilized) plant.
//!
//! One `#[test]` only: the counter is per thread.

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::count_allocations;
use mpc_qp::{Controller, Formulation, MpcProblem, StepOutcome};
use qp_backends::{Backend, CommonSettings};
use serde_json::json;

/// The quadrotor tracking a square wave, with input, rate and output bounds.
fn quadrotor() -> MpcProblem {
    let doc = json!({
        "format": "mpc-problem/1",
        "name": "alloc-quadrotor",
        "model": {
            "time": "continuous", "sample_time": 0.05,
            "A": [[-3.3978, 0.0227, 0.0972], [0, 0, 1], [-1.0041, 0, -2.2879]],
            "B": [[0.7683], [0], [-5.9902]],
            "C": [[3, -2, 1]]
        },
        "horizon": 20,
        "cost": { "track": "output", "Q": [[10]], "R": [[0.1]] },
        "constraints": { "u_min": [-1.5], "u_max": [1.5], "du_min": [-0.4], "du_max": [0.4], "y_max": [1.1] },
        "x0": [0, 0, 0],
        "reference": [[1.0]]
    });
    MpcProblem::from_json(&doc).expect("valid problem")
}

/// An open-loop-unstable plant (ρ(A) ≈ 1.1) with input bounds and soft
/// state bounds: the condensed form is pre-stabilized.
fn unstable() -> MpcProblem {
    let doc = json!({
        "format": "mpc-problem/1",
        "name": "alloc-unstable",
        "model": { "A": [[1.1, 0.2], [0.0, 0.95]], "B": [[0.0], [0.1]] },
        "horizon": 15,
        "cost": { "Q": {"diag": [1, 1]}, "R": [[0.1]] },
        "constraints": { "u_min": [-1], "u_max": [1], "x_min": [-2, -3], "x_max": [2, 3],
                         "soft": {"x": {"l1": 10, "l2": 100}} },
        "x0": [1.0, 0.0]
    });
    MpcProblem::from_json(&doc).expect("valid problem")
}

/// `steps` closed-loop steps on the nominal plant, a square-wave reference
/// (or state setpoint) set in place every 50 steps: (allocations, fallbacks).
fn closed_loop(ctrl: &mut Controller, pb: &MpcProblem, steps: usize) -> (usize, usize) {
    let (n, m) = (pb.n(), pb.m());
    let (a, b) = (&pb.model.a, &pb.model.b);
    let mut x = vec![0.0; n];
    x.copy_from_slice(pb.x0.as_slice());
    let mut next = vec![0.0; n];
    let mut u = vec![0.0; m];
    let mut fallbacks = 0;
    let (_, count) = count_allocations(|| {
        for k in 0..steps {
            let level = if (k / 50) % 2 == 0 { 1.0 } else { -0.5 };
            ctrl.set_references_with(&mut |_, r| r[0] = level)
                .expect("window");
            let report = ctrl.step_into(&x, &mut u).expect("step");
            if report.outcome == StepOutcome::Fallback {
                fallbacks += 1;
            }
            for i in 0..n {
                let mut v = 0.0;
                for j in 0..n {
                    v += a[(i, j)] * x[j];
                }
                for j in 0..m {
                    v += b[(i, j)] * u[j];
                }
                next[i] = v;
            }
            std::mem::swap(&mut x, &mut next);
        }
    });
    (count, fallbacks)
}

#[test]
fn active_set_controller_allocates_nothing_from_the_first_step_on_another_thread() {
    const STEPS: usize = 10_000;
    let mut failures = Vec::new();
    for pb in [quadrotor(), unstable()] {
        for formulation in Formulation::ALL {
            let ctrl = Controller::new(
                &pb,
                formulation,
                Backend::ActiveSet,
                &CommonSettings::default(),
            )
            .expect("controller");
            let pb2 = pb.clone();
            let (count, fallbacks) = std::thread::spawn(move || {
                let mut ctrl = ctrl;
                closed_loop(&mut ctrl, &pb2, STEPS)
            })
            .join()
            .expect("the stepping thread");
            eprintln!(
                "{} {formulation}: {count} allocations over {STEPS} steps, {fallbacks} fallbacks",
                pb.name
            );
            if count != 0 || fallbacks != 0 {
                failures.push(format!(
                    "{} {formulation}: {count} allocations, {fallbacks} fallbacks",
                    pb.name
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
