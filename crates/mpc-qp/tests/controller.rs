//! The receding-horizon controller: closed loop equals open-loop solves from
//! scratch, hand-set windows equal the schedule, and the failure policy
//! (infeasible, exhausted budget, bad measurements) gives finite clipped
//! inputs and the right status.

use mpc_qp::{
    build, Controller, ControllerOptions, Formulation, MpcError, MpcFormulation, MpcProblem,
    StepOutcome,
};
use nalgebra::DVector;
use qp_backends::{Backend, CommonSettings, SolverError, Status};
use serde_json::json;

const INFEASIBLE: &str =
    include_str!("../../../tests/data/problems/infeasible_double_integrator.json");

fn exact() -> CommonSettings {
    CommonSettings {
        tol: 1e-10,
        ..CommonSettings::default()
    }
}

/// Output tracking of the quadrotor with DARE terminal weight, input and
/// rate bounds, an output bound, a reference with two steps and a varying
/// input reference.
fn quadrotor_problem() -> MpcProblem {
    let reference: Vec<_> = (0..40)
        .map(|k| match k {
            0..=4 => json!([0.0]),
            5..=19 => json!([1.0]),
            _ => json!([-0.5]),
        })
        .collect();
    let u_reference: Vec<_> = (0..25)
        .map(|k| json!([0.02 * (k as f64 / 5.0).sin()]))
        .collect();
    let doc = json!({
        "format": "mpc-problem/1",
        "name": "quadrotor-steps",
        "model": {
            "time": "continuous", "sample_time": 0.05,
            "A": [[-3.3978, 0.0227, 0.0972], [0, 0, 1], [-1.0041, 0, -2.2879]],
            "B": [[0.7683], [0], [-5.9902]],
            "C": [[3, -2, 1]]
        },
        "horizon": 12,
        "cost": { "track": "output", "Q": [[10]], "R": [[0.1]], "P": "dare" },
        "constraints": {
            "u_min": [-1.5], "u_max": [1.5], "du_min": [-0.4], "du_max": [0.4],
            "y_min": [-2], "y_max": [1.2]
        },
        "x0": [0.1, 0, 0],
        "u_prev": [0.2],
        "reference": reference,
        "u_reference": u_reference
    });
    MpcProblem::from_json(&doc).expect("valid problem")
}

/// State tracking of a double integrator with soft state bounds, rate
/// bounds and changing references.
fn double_integrator_problem() -> MpcProblem {
    let reference: Vec<_> = (0..30)
        .map(|k| {
            if k < 8 {
                json!([0.0, 0.0])
            } else {
                json!([1.0, 0.0])
            }
        })
        .collect();
    let doc = json!({
        "format": "mpc-problem/1",
        "name": "double-integrator-steps",
        "model": { "A": [[1, 0.1], [0, 1]], "B": [[0.005], [0.1]] },
        "horizon": 10,
        "cost": { "Q": {"diag": [10, 1]}, "R": [[0.1]], "P": {"diag": [20, 2]} },
        "constraints": {
            "u_min": [-1], "u_max": [1], "du_min": [-0.3], "du_max": [0.3],
            "x_min": [null, -0.6], "x_max": [null, 0.6],
            "soft": { "x": { "l1": 10, "l2": 100 } }
        },
        "x0": [-0.5, 0],
        "u_prev": [0.0],
        "reference": reference,
        "u_reference": [[0.0], [0.05], [0.0]]
    });
    MpcProblem::from_json(&doc).expect("valid problem")
}

/// u_0 of the open-loop problem at sample k from scratch: x₀ = x, the
/// shifted windows, u_prev = the last applied input, a fresh build and setup.
fn open_loop_u0(
    pb: &MpcProblem,
    formulation: Formulation,
    k: usize,
    x: &[f64],
    u_prev: &[f64],
) -> Vec<f64> {
    let mut fresh = pb.clone();
    fresh.x0 = DVector::from_column_slice(x);
    fresh.u_prev = DVector::from_column_slice(u_prev);
    fresh.reference = (0..=pb.horizon).map(|j| pb.reference_at(k + j)).collect();
    fresh.u_reference = (0..pb.horizon).map(|j| pb.u_reference_at(k + j)).collect();
    let qp = build(&fresh, formulation).expect("build");
    let mut solver = Backend::Clarabel.setup(qp.qp(), &exact()).expect("setup");
    let summary = solver.solve().expect("solve");
    assert_eq!(summary.status, Status::Solved, "open-loop solve at k = {k}");
    let mut u0 = vec![0.0; pb.m()];
    qp.first_input_into(solver.solution().z, &mut u0)
        .expect("u0");
    u0
}

fn plant_step(pb: &MpcProblem, x: &[f64], u: &[f64]) -> Vec<f64> {
    let next =
        &pb.model.a * DVector::from_column_slice(x) + &pb.model.b * DVector::from_column_slice(u);
    next.as_slice().to_vec()
}

/// The closed-loop inputs of every native backend that solves to
/// tolerance (not the budget-limited subgradient methods), against an
/// independent solve: a fresh build and a fresh Clarabel setup at every
/// sample (Clarabel at tol 1e-10). Each backend runs at the tolerance it
/// reaches with the status `solved` on every step; the bound on
/// |u − u_ref| is its accuracy there.
///
/// Every exact native backend runs in both formulations at solver
/// tolerance 1e-10 (polishing on, the default): the Newton methods, which
/// used to end `solved_inaccurate` or at their iteration limit on the
/// quadrotor once its output bound is active, now solve every step.
/// `riccati-ipm` needs the stage structure of the sparse form; it does not
/// polish, and at 1e-10 its inputs are 2.5e-8 from the polished reference
/// on the double integrator, so it runs at 1e-12 (solved on every step).
const CLOSED_LOOP_BACKENDS: [(Backend, f64, f64, &[Formulation]); 5] = [
    (Backend::Newton, 1e-10, 1e-8, &Formulation::ALL),
    (Backend::Clarabel, 1e-10, 1e-8, &Formulation::ALL),
    (Backend::NewtonPd, 1e-10, 1e-8, &Formulation::ALL),
    (Backend::ActiveSet, 1e-10, 1e-8, &Formulation::ALL),
    (Backend::RiccatiIpm, 1e-12, 1e-8, &[Formulation::Sparse]),
];

#[test]
fn closed_loop_equals_open_loop_solves_from_scratch() {
    let mut runs = 0;
    for (backend, solver_tol, tol, forms) in CLOSED_LOOP_BACKENDS {
        runs += closed_loop_against_fresh_clarabel(backend, solver_tol, tol, forms);
    }
    assert_eq!(runs, (4 * 2 + 1) * 2, "backend × formulation × problem");
}

fn closed_loop_against_fresh_clarabel(
    backend: Backend,
    solver_tol: f64,
    tol: f64,
    forms: &[Formulation],
) -> usize {
    let settings = CommonSettings {
        tol: solver_tol,
        ..CommonSettings::default()
    };
    let mut runs = 0;
    for (pb, steps, rate) in [
        (quadrotor_problem(), 35, 0.4),
        (double_integrator_problem(), 25, 0.3),
    ] {
        for &formulation in forms {
            let mut ctrl =
                Controller::new(&pb, formulation, backend, &settings).expect("controller");
            let mut x = pb.x0.as_slice().to_vec();
            let mut u_prev = pb.u_prev.as_slice().to_vec();
            let mut worst: f64 = 0.0;
            let mut rate_active = false;
            for k in 0..steps {
                let expected = open_loop_u0(&pb, formulation, k, &x, &u_prev);
                let u = ctrl.step(&x).expect("step").to_vec();
                match ctrl.last_status() {
                    Some(Status::Solved) => {}
                    other => panic!("{backend} {} {formulation} k = {k}: {other:?}", pb.name),
                }
                assert_eq!(ctrl.step_count(), k + 1);
                for i in 0..u.len() {
                    worst = worst.max((u[i] - expected[i]).abs());
                    if (u[i] - u_prev[i]).abs() > rate - 1e-6 {
                        rate_active = true;
                    }
                }
                x = plant_step(&pb, &x, &u);
                u_prev = u;
            }
            assert!(
                worst <= tol,
                "{backend} {} {formulation}: closed loop differs from open loop by {worst:e}",
                pb.name
            );
            // The scenario exercises the rate bounds (otherwise it would not test u_prev).
            assert!(
                rate_active,
                "{} {formulation}: no rate bound became active",
                pb.name
            );
            runs += 1;
        }
    }
    runs
}

#[test]
fn hand_set_windows_equal_the_schedule() {
    let pb = quadrotor_problem();
    let mut by_schedule =
        Controller::new(&pb, Formulation::Condensed, Backend::Clarabel, &exact()).unwrap();
    let mut bare = pb.clone();
    bare.reference.clear();
    bare.u_reference.clear();
    let mut by_hand =
        Controller::new(&bare, Formulation::Condensed, Backend::Clarabel, &exact()).unwrap();
    let mut x = pb.x0.as_slice().to_vec();
    for k in 0..20 {
        let window: Vec<_> = (0..=pb.horizon).map(|j| pb.reference_at(k + j)).collect();
        by_hand.set_reference_window(&window).unwrap();
        // The in-place variant for the input reference.
        by_hand
            .set_u_references_with(&mut |j, u| {
                u.copy_from_slice(pb.u_reference_at(k + j).as_slice())
            })
            .unwrap();
        let a = by_schedule.step(&x).unwrap().to_vec();
        let b = by_hand.step(&x).unwrap().to_vec();
        // The cost data of the two are bitwise equal (the bounds hold u_prev,
        // which differs by the solver tolerance).
        let (qa, qb) = (by_schedule.formulation().qp(), by_hand.formulation().qp());
        assert_eq!(qa.q(), qb.q(), "k = {k}: q");
        assert_eq!(qa.c(), qb.c(), "k = {k}: c");
        // Same QP data; the backends were set up on different initial vectors
        // (Clarabel's cost scaling depends on q), so equal to the tolerance.
        assert!((a[0] - b[0]).abs() <= 1e-8, "k = {k}: {a:?} vs {b:?}");
        x = plant_step(&pb, &x, &a);
    }
    // Bad windows are refused without a change.
    assert!(by_hand.set_reference_window(&[]).is_err());
    assert!(by_hand
        .set_reference_window(&[DVector::from_element(2, 0.0)])
        .is_err());
    assert!(by_hand
        .set_reference_window(&[DVector::from_element(1, f64::NAN)])
        .is_err());
}

#[test]
fn infeasible_sample_gives_a_finite_clipped_fallback_and_reports_it() {
    let pb = MpcProblem::from_json_str(INFEASIBLE).unwrap();
    for formulation in Formulation::ALL {
        let mut ctrl = Controller::new(&pb, formulation, Backend::Clarabel, &exact()).unwrap();
        let mut x = pb.x0.as_slice().to_vec();
        for _ in 0..5 {
            let u = ctrl.step(&x).unwrap().to_vec();
            assert_eq!(
                ctrl.last_status(),
                Some(Status::PrimalInfeasible),
                "{formulation}"
            );
            let report = *ctrl.last_report().unwrap();
            assert_eq!(report.outcome, StepOutcome::Fallback);
            assert!(u.iter().all(|v| v.is_finite()));
            // No plan ever existed: the previous input (zero) is held.
            assert_eq!(u, vec![0.0]);
            x = plant_step(&pb, &x, &u);
        }
        assert!(ctrl.plan().is_none());
    }
}

#[test]
fn fallback_uses_the_shifted_previous_plan_clipped() {
    let pb = MpcProblem::from_json_str(INFEASIBLE).unwrap();
    let mut ctrl = Controller::new(&pb, Formulation::Sparse, Backend::Clarabel, &exact()).unwrap();
    // A feasible state first: a plan exists.
    let u0 = ctrl.step(&[-1.5, 0.3]).unwrap().to_vec();
    assert_eq!(ctrl.last_status(), Some(Status::Solved));
    let plan: Vec<f64> = ctrl.plan().unwrap().to_vec();
    assert_eq!(u0[0], plan[0].clamp(-0.5, 0.5));
    // Then a measurement from which no input keeps x within bounds.
    for j in 1..4 {
        let u = ctrl.step(&[-4.0, -1.0]).unwrap().to_vec();
        assert_eq!(ctrl.last_status(), Some(Status::PrimalInfeasible));
        assert_eq!(ctrl.last_report().unwrap().outcome, StepOutcome::Fallback);
        assert_eq!(u[0], plan[j].clamp(-0.5, 0.5), "fallback {j}");
        assert_eq!(ctrl.plan_input(0).unwrap()[0], plan[j]);
    }
}

#[test]
fn fallback_is_clipped_to_rate_and_input_bounds() {
    let mut pb = MpcProblem::from_json_str(INFEASIBLE).unwrap();
    pb.constraints.du_min = Some(DVector::from_element(1, -0.1));
    pb.constraints.du_max = Some(DVector::from_element(1, 0.1));
    let mut ctrl =
        Controller::new(&pb, Formulation::Condensed, Backend::Clarabel, &exact()).unwrap();
    ctrl.set_u_prev(&[0.45]).unwrap();
    let u = ctrl.step(&[-4.0, 0.0]).unwrap().to_vec();
    assert_eq!(ctrl.last_status(), Some(Status::PrimalInfeasible));
    assert_eq!(u, vec![0.45]);
    // u_prev outside the input box: the rate box misses it, the input box wins.
    ctrl.set_u_prev(&[0.9]).unwrap();
    let u = ctrl.step(&[-4.0, 0.0]).unwrap().to_vec();
    assert_eq!(u, vec![0.5]);
    assert!(ctrl.last_report().unwrap().clipped);
    assert!(ctrl.set_u_prev(&[f64::NAN]).is_err());
}

#[test]
fn every_built_backend_stays_finite_on_the_infeasible_sample() {
    let pb = MpcProblem::from_json_str(INFEASIBLE).unwrap();
    let settings = CommonSettings {
        max_iter: Some(200),
        ..CommonSettings::default()
    };
    for backend in Backend::built() {
        for formulation in Formulation::ALL {
            let mut ctrl = match Controller::new(&pb, formulation, backend, &settings) {
                Ok(c) => c,
                // A backend that needs another formulation (riccati-ipm
                // needs the stage structure of the sparse one) says so.
                Err(MpcError::Solver(SolverError::Unsupported { .. })) => continue,
                Err(e) => panic!("{backend} {formulation}: setup failed: {e}"),
            };
            let mut x = pb.x0.as_slice().to_vec();
            for _ in 0..4 {
                let u = ctrl.step(&x).unwrap().to_vec();
                assert!(
                    u.iter().all(|v| v.is_finite() && v.abs() <= 0.5),
                    "{backend} {formulation}: {u:?}"
                );
                let status = ctrl.last_status().unwrap();
                assert!(!status.has_solution(), "{backend} {formulation}: {status}");
                if ctrl.solver().capabilities().detects_infeasibility
                    && backend != Backend::Subgradient
                    && backend != Backend::SubgradientPd
                {
                    assert_eq!(status, Status::PrimalInfeasible, "{backend} {formulation}");
                }
                x = plant_step(&pb, &x, &u);
            }
        }
    }
}

#[test]
fn bad_measurements_are_errors_and_change_nothing() {
    let pb = quadrotor_problem();
    let mut ctrl = Controller::new(&pb, Formulation::Sparse, Backend::Clarabel, &exact()).unwrap();
    ctrl.step(pb.x0.as_slice()).unwrap();
    let before = ctrl.u_prev().to_vec();
    assert!(matches!(
        ctrl.step(&[0.0, f64::NAN, 0.0]),
        Err(MpcError::NonFinite {
            what: "x",
            index: 1
        })
    ));
    assert!(matches!(
        ctrl.step(&[0.0, f64::INFINITY, 0.0]),
        Err(MpcError::NonFinite { .. })
    ));
    assert!(matches!(
        ctrl.step(&[0.0, 0.0]),
        Err(MpcError::DimensionMismatch {
            what: "x",
            expected: 3,
            got: 2
        })
    ));
    let mut out = [0.0; 2];
    assert!(ctrl.step_into(pb.x0.as_slice(), &mut out).is_err());
    assert_eq!(ctrl.step_count(), 1);
    assert_eq!(ctrl.u_prev(), &before[..]);
    // step_into agrees with step.
    let mut twin = Controller::new(&pb, Formulation::Sparse, Backend::Clarabel, &exact()).unwrap();
    twin.step(pb.x0.as_slice()).unwrap();
    let mut out = [0.0; 1];
    let report = ctrl.step_into(&[0.2, 0.1, 0.0], &mut out).unwrap();
    assert_eq!(report.k, 1);
    assert_eq!(report.outcome, StepOutcome::Solved);
    assert!(report.step_time_s >= report.solve_time_s);
    assert_eq!(twin.step(&[0.2, 0.1, 0.0]).unwrap(), &out[..]);
}

#[test]
fn an_exhausted_budget_is_accepted_only_when_the_policy_says_so() {
    if !Backend::Subgradient.is_built() {
        eprintln!("subgradient not built: skipped");
        return;
    }
    let pb = quadrotor_problem();
    let settings = CommonSettings {
        max_iter: Some(10),
        ..CommonSettings::default()
    };
    assert!(ControllerOptions::for_backend(Backend::Subgradient).accept_budget_exhausted);
    assert!(!ControllerOptions::for_backend(Backend::NewtonPd).accept_budget_exhausted);
    for accept in [true, false] {
        let options = ControllerOptions {
            accept_budget_exhausted: accept,
            ..ControllerOptions::default()
        };
        let mut ctrl = Controller::with_options(
            &pb,
            Formulation::Condensed,
            Backend::Subgradient,
            &settings,
            options,
        )
        .unwrap();
        let mut x = pb.x0.as_slice().to_vec();
        let mut u_prev = pb.u_prev[0];
        for k in 0..10 {
            let u = ctrl.step(&x).unwrap().to_vec();
            let report = *ctrl.last_report().unwrap();
            assert_eq!(report.status, Status::MaxIterations, "k = {k}");
            assert_eq!(report.iterations, 10);
            let expected = if accept {
                StepOutcome::BudgetAccepted
            } else {
                StepOutcome::Fallback
            };
            assert_eq!(report.outcome, expected);
            assert!(u[0].is_finite() && u[0].abs() <= 1.5 && (u[0] - u_prev).abs() <= 0.4 + 1e-12);
            if !accept {
                // No plan is ever accepted: u_prev is held.
                assert_eq!(u[0], pb.u_prev[0]);
            }
            u_prev = u[0];
            x = plant_step(&pb, &x, &u);
        }
    }
}
