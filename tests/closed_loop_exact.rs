//! The exact backends at their default settings apply the exact MPC law in
//! closed loop: at every step the input the [`Controller`] returns is
//! within 1e-6 of an independent solve of the same problem (a fresh build
//! at the measured state, the applied previous input and the step's
//! reference window, solved by Clarabel at tolerance 1e-12 without
//! polishing).
//!
//! Two loops of 150 steps on the nominal plant: the paper's quadrotor
//! tracking scenario (§6.2, `mpc-bench scenario uav-tracking`: output
//! tracking of a target that suddenly accelerates, input and rate bounds
//! active) and a double integrator with input and rate bounds driven to a
//! far set point (the rate bound active for most of the transient), each in
//! both formulations, for Clarabel and `newton-pd`.

use mpc_engine::mpc_bench::commands::scenario::{uav_prediction, uav_problem};
use mpc_engine::mpc_qp::{Controller, Formulation, MpcFormulation, MpcProblem};
use mpc_engine::qp_backends::{Backend, CommonSettings, Status};
use nalgebra::DVector;
use serde_json::json;

const STEPS: usize = 150;
/// How far the applied input may be from the exact law.
const INPUT_TOL: f64 = 1e-6;

/// The reference of one loop at step k: `window(k, j)` is r_{k+j}.
type Window = fn(usize, usize) -> Vec<f64>;

/// u₀ of the problem at (x, u_prev, window k), built afresh and solved by
/// Clarabel at 1e-12 without polishing.
fn exact_input(
    problem: &MpcProblem,
    formulation: Formulation,
    x: &[f64],
    u_prev: &[f64],
    k: usize,
    window: Window,
) -> Vec<f64> {
    let mut p = problem.clone();
    p.x0 = DVector::from_column_slice(x);
    p.u_prev = DVector::from_column_slice(u_prev);
    p.reference = (0..=p.horizon)
        .map(|j| DVector::from_vec(window(k, j)))
        .collect();
    let qp = mpc_engine::mpc_qp::build(&p, formulation).expect("build");
    let settings = CommonSettings {
        tol: 1e-12,
        polish: false,
        ..CommonSettings::default()
    };
    let mut solver = Backend::Clarabel.setup(qp.qp(), &settings).expect("setup");
    let summary = solver.solve().expect("solve");
    assert_eq!(
        summary.status,
        Status::Solved,
        "reference solve at step {k}"
    );
    qp.inputs(solver.solution().z).expect("inputs")[0]
        .as_slice()
        .to_vec()
}

/// Runs the loop with `backend` at its defaults and returns the largest
/// distance of an applied input to the exact law, and the number of steps
/// whose point was polished.
fn worst_input_error(
    problem: &MpcProblem,
    formulation: Formulation,
    backend: Backend,
    window: Window,
) -> (f64, usize) {
    let mut ctrl = Controller::new(problem, formulation, backend, &CommonSettings::default())
        .expect("controller");
    let (a, b) = (&problem.model.a, &problem.model.b);
    let mut x = problem.x0.clone();
    let mut u_prev = problem.u_prev.as_slice().to_vec();
    let (mut worst, mut polished) = (0.0f64, 0);
    for k in 0..STEPS {
        ctrl.set_references_with(&mut |j, r| r.copy_from_slice(&window(k, j)))
            .expect("window");
        let u = ctrl.step(x.as_slice()).expect("step").to_vec();
        let report = ctrl.last_report().expect("report");
        assert_eq!(
            report.status,
            Status::Solved,
            "{backend} {formulation:?} step {k}"
        );
        polished += ctrl.last_summary().is_some_and(|s| s.polished) as usize;
        let exact = exact_input(problem, formulation, x.as_slice(), &u_prev, k, window);
        for (got, want) in u.iter().zip(&exact) {
            worst = worst.max((got - want).abs());
        }
        x = a * &x + b * DVector::from_column_slice(&u);
        u_prev = u;
    }
    (worst, polished)
}

fn check(problem: &MpcProblem, window: Window) {
    for backend in [Backend::Clarabel, Backend::NewtonPd, Backend::RiccatiIpm] {
        for formulation in Formulation::ALL {
            // riccati-ipm needs the stages of the sparse form.
            if backend.capabilities().needs_stages && formulation != Formulation::Sparse {
                continue;
            }
            let (worst, polished) = worst_input_error(problem, formulation, backend, window);
            println!(
                "{}: {backend} {formulation:?}: worst |u − u*| = {worst:.2e}, {polished} of {STEPS} steps polished",
                problem.name
            );
            assert!(
                worst <= INPUT_TOL,
                "{}: {backend} {formulation:?}: an applied input is {worst:.2e} from the exact law",
                problem.name
            );
        }
    }
}

fn uav_window(k: usize, j: usize) -> Vec<f64> {
    vec![uav_prediction(k, j)]
}

#[test]
fn quadrotor_tracking_applies_the_exact_law() {
    check(&uav_problem(STEPS).expect("scenario"), uav_window);
}

/// Position 0 → 10 with |u| ≤ 1 and |Δu| ≤ 0.05 per step (Ts = 0.1).
fn double_integrator() -> MpcProblem {
    let ts = 0.1;
    let doc = json!({
        "format": "mpc-problem/1",
        "name": "double-integrator-rate-bounds",
        "model": { "A": [[1, ts], [0, 1]], "B": [[0.5 * ts * ts], [ts]] },
        "horizon": 20,
        "cost": { "Q": {"diag": [1, 0.1]}, "R": [[0.01]], "P": "dare" },
        "constraints": { "u_min": [-1], "u_max": [1], "du_min": [-0.05], "du_max": [0.05] },
        "x0": [0, 0],
        "reference": [[10, 0]]
    });
    MpcProblem::from_json(&doc).expect("valid problem")
}

fn set_point(_: usize, _: usize) -> Vec<f64> {
    vec![10.0, 0.0]
}

#[test]
fn double_integrator_with_rate_bounds_applies_the_exact_law() {
    check(&double_integrator(), set_point);
}
