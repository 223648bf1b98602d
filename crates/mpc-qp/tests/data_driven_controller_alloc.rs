//! The data-driven controller's step allocates nothing: a counting global
//! allocator over a few hundred closed-loop steps (push of the measured
//! output into the past window, in-place refresh of the QP vectors, a
//! reference window set in place, warm start, solve, policy) for the native
//! backends newton-pd and subgradient. Clarabel is measured and reported,
//! not asserted.
//!
//! One `#[test]` only, and the counter is per thread.

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::count_allocations;
use mpc_qp::data_driven::{Dataset, FitOptions, InputSignal, Predictor, SimulationOptions};
use mpc_qp::{Controller, DataDrivenController, MpcProblem, StepOutcome};
use qp_backends::{Backend, CommonSettings};
use serde_json::json;

/// A stable second-order system with input, rate and output bounds (the
/// output bound is active on the upper level of the square wave).
fn problem() -> MpcProblem {
    let doc = json!({
        "format": "mpc-problem/1",
        "name": "alloc-data-driven",
        "model": { "A": [[0.9, 0.2], [-0.1, 0.7]], "B": [[0.0], [1.0]], "C": [[1.0, 0.0]] },
        "horizon": 10,
        "cost": { "track": "output", "Q": [[10]], "R": [[0.1]], "P": [[10]] },
        "constraints": { "u_min": [-1.0], "u_max": [1.0], "du_min": [-0.3], "du_max": [0.3], "y_max": [0.9] },
        "x0": [0, 0],
        "reference": [[1.0]]
    });
    MpcProblem::from_json(&doc).expect("valid problem")
}

/// `steps` closed-loop steps on the nominal plant, the output reference a
/// square wave set in place every 40 steps; returns allocations and fallbacks.
fn closed_loop(
    ctrl: &mut DataDrivenController,
    pb: &MpcProblem,
    x: &mut [f64; 2],
    y: &mut [f64; 1],
    steps: usize,
) -> (usize, usize) {
    let (a, b) = (&pb.model.a, &pb.model.b);
    let c = pb.model.c.as_ref().expect("the problem has C");
    let mut u = [0.0; 1];
    let mut fallbacks = 0;
    let (_, count) = count_allocations(|| {
        for k in 0..steps {
            let level = if (k / 40) % 2 == 0 { 1.0 } else { -0.5 };
            ctrl.set_references_with(&mut |_, r| r[0] = level)
                .expect("window");
            let report = ctrl.step_into(&y[..], &mut u).expect("step");
            if report.outcome == StepOutcome::Fallback {
                fallbacks += 1;
            }
            // y_k = C x_k (D = 0), then x_{k+1} = A x_k + B u_k.
            y[0] = c[(0, 0)] * x[0] + c[(0, 1)] * x[1];
            let next = [
                a[(0, 0)] * x[0] + a[(0, 1)] * x[1] + b[(0, 0)] * u[0],
                a[(1, 0)] * x[0] + a[(1, 1)] * x[1] + b[(1, 0)] * u[0],
            ];
            *x = next;
        }
    });
    (count, fallbacks)
}

#[test]
fn data_driven_step_allocates_nothing_for_the_native_backends() {
    let pb = problem();
    let sim = SimulationOptions {
        samples: 300,
        input: InputSignal::Prbs {
            amplitude: 1.0,
            hold: 1,
        },
        seed: 7,
        ..SimulationOptions::default()
    };
    let data = Dataset::simulate(&pb.model, &sim).unwrap();
    let opts = FitOptions {
        past: 4,
        future: pb.horizon + 1,
        lambda: 0.0,
    };
    let pred = Predictor::fit(&data, &opts).unwrap();
    const STEPS: usize = 400;
    let mut failures = Vec::new();
    for backend in [Backend::NewtonPd, Backend::Subgradient, Backend::Clarabel] {
        if !backend.is_built() {
            eprintln!("{backend}: not built, skipped");
            continue;
        }
        let settings = CommonSettings {
            max_iter: matches!(backend, Backend::Subgradient).then_some(50),
            ..CommonSettings::default()
        };
        let ctrl = Controller::data_driven(&pred, &pb, backend, &settings).expect("controller");
        // Counted from the first step, on another thread than the one that
        // built the controller. The plant starts at rest at the origin, as
        // the zero past window says.
        let pb2 = pb.clone();
        let start = std::time::Instant::now();
        let (ctrl, y, count, fallbacks) = std::thread::spawn(move || {
            let mut ctrl = ctrl;
            let (mut x, mut y) = ([0.0; 2], [0.0; 1]);
            let (count, fallbacks) = closed_loop(&mut ctrl, &pb2, &mut x, &mut y, STEPS);
            (ctrl, y, count, fallbacks)
        })
        .join()
        .expect("the stepping thread");
        eprintln!(
            "{backend}: {count} allocations over {STEPS} steps ({fallbacks} fallbacks, {:.2} s), final y {:.4}",
            start.elapsed().as_secs_f64(),
            y[0]
        );
        assert!(y[0].is_finite() && ctrl.u_prev()[0].abs() <= 1.0);
        if backend != Backend::Clarabel {
            assert_eq!(
                ctrl.solver().capabilities().warm_start,
                backend == Backend::Subgradient,
                "{backend}: the warm start path is exercised where it exists"
            );
        }
        // Clarabel: one allocation per solve (every step runs one, a
        // fallback on a status included) and one more in its first. Its
        // fallbacks here are its own: on 4 of the 400 QPs it reaches a
        // relative gap of 2.7e-8 against the tolerance 1e-8, then diverges
        // and ends `numerical_error`; the controller applies its shifted plan.
        let allowed = if backend == Backend::Clarabel {
            STEPS + 1
        } else {
            0
        };
        if count != allowed {
            failures.push(format!(
                "{backend}: {count} allocations over {STEPS} steps, expected {allowed}"
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
