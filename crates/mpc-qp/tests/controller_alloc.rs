//! `Controller::step` allocates nothing: a counting global allocator over
//! 10 000 closed-loop steps in both formulations for every native backend,
//! counted from the first step after construction, the steps taken on
//! another thread than the one that built the controller (so no buffer
//! made lazily on first use, nor a thread-local cache, can hide).
//! Clarabel (a library the engine does not control) makes exactly one
//! allocation per solve, and one more in its first solve: that count is
//! asserted too.
//!
//! One `#[test]` only, and the counter is per thread, so the harness's own
//! threads do not disturb the count.

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::count_allocations;
use mpc_qp::{Controller, Formulation, MpcProblem};
use qp_backends::{Backend, CommonSettings};
use serde_json::json;

/// The quadrotor tracking a square wave, with input, rate and output bounds
/// (the output bound is active on the upper level).
fn problem() -> MpcProblem {
    let doc = json!({
        "format": "mpc-problem/1",
        "name": "alloc-quadrotor",
        "model": {
            "time": "continuous", "sample_time": 0.05,
            "A": [[-3.3978, 0.0227, 0.0972], [0, 0, 1], [-1.0041, 0, -2.2879]],
            "B": [[0.7683], [0], [-5.9902]],
            "C": [[3, -2, 1]]
        },
        "horizon": 10,
        "cost": { "track": "output", "Q": [[10]], "R": [[0.1]] },
        "constraints": { "u_min": [-1.5], "u_max": [1.5], "du_min": [-0.4], "du_max": [0.4], "y_max": [1.1] },
        "x0": [0, 0, 0],
        "reference": [[1.0]]
    });
    MpcProblem::from_json(&doc).expect("valid problem")
}

/// Runs `steps` closed-loop steps (plant: the nominal model, a square-wave
/// reference set in place every 50 steps) and returns the allocation count,
/// the fallback count and the number of polished solves.
fn closed_loop(ctrl: &mut Controller, pb: &MpcProblem, steps: usize) -> (usize, usize, usize) {
    let (n, m) = (pb.n(), pb.m());
    let (a, b) = (&pb.model.a, &pb.model.b);
    let mut x = [0.0; 3];
    let mut next = [0.0; 3];
    let mut u = [0.0; 1];
    let mut fallbacks = 0;
    let mut polished = 0;
    let (_, count) = count_allocations(|| {
        for k in 0..steps {
            let level = if (k / 50) % 2 == 0 { 1.0 } else { -0.5 };
            ctrl.set_references_with(&mut |_, r| r[0] = level)
                .expect("window");
            let report = ctrl.step_into(&x, &mut u).expect("step");
            if report.outcome == mpc_qp::StepOutcome::Fallback {
                fallbacks += 1;
            }
            polished += ctrl.last_summary().is_some_and(|s| s.polished) as usize;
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
            x = next;
        }
    });
    (count, fallbacks, polished)
}

#[test]
fn step_allocates_nothing_for_the_native_backends() {
    let pb = problem();
    const STEPS: usize = 10_000;
    let mut failures = Vec::new();
    let mut measured = 0;
    for backend in [
        Backend::Newton,
        Backend::NewtonPd,
        Backend::Subgradient,
        Backend::SubgradientPd,
        Backend::ActiveSet,
        Backend::RiccatiIpm,
        Backend::Clarabel,
    ] {
        if !backend.is_built() {
            eprintln!("{backend}: not built, skipped");
            continue;
        }
        // Small budgets keep the test fast; the fallback path is counted too.
        let settings = CommonSettings {
            max_iter: match backend {
                Backend::Subgradient | Backend::SubgradientPd => Some(30),
                Backend::Newton => Some(40),
                _ => None,
            },
            ..CommonSettings::default()
        };
        for formulation in Formulation::ALL {
            // A backend that needs stages runs on the sparse form only.
            if backend.capabilities().needs_stages && formulation != Formulation::Sparse {
                continue;
            }
            // Built here, stepped on another thread from its first step on.
            let ctrl = Controller::new(&pb, formulation, backend, &settings).expect("controller");
            // 10 000 steps for the native backends; 1 000 for Clarabel.
            let steps = if backend == Backend::Clarabel {
                STEPS / 10
            } else {
                STEPS
            };
            let pb2 = pb.clone();
            let start = std::time::Instant::now();
            let (count, fallbacks, polished, solves) = std::thread::spawn(move || {
                let mut ctrl = ctrl;
                let (count, fallbacks, polished) = closed_loop(&mut ctrl, &pb2, steps);
                (count, fallbacks, polished, steps - fallbacks)
            })
            .join()
            .expect("the stepping thread");
            eprintln!(
                "{backend} {formulation}: {count} allocations over {steps} steps ({fallbacks} fallbacks, {polished} polished, {:.2} s)",
                start.elapsed().as_secs_f64()
            );
            // Polishing (on by default) is on the counted path.
            if matches!(backend, Backend::Newton | Backend::NewtonPd) && polished == 0 {
                failures.push(format!("{backend} {formulation}: no step was polished"));
            }
            // Clarabel allocates once per solve it runs, plus once in its
            // first solve; a fallback after an `Err` may allocate (the
            // stored error), so Clarabel must have none.
            let allowed = if backend == Backend::Clarabel {
                solves + 1
            } else {
                0
            };
            if backend == Backend::Clarabel && fallbacks > 0 {
                failures.push(format!("{backend} {formulation}: {fallbacks} fallbacks"));
            }
            if count != allowed {
                failures.push(format!(
                    "{backend} {formulation}: {count} allocations over {steps} steps, expected {allowed}"
                ));
            }
            measured += 1;
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert_eq!(
        measured,
        6 * 2 + 1,
        "every native backend in both formulations, riccati-ipm in the sparse one"
    );
}
