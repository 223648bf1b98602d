//! Offset-free tracking in closed loop: with a 15 % gain mismatch between
//! model and plant and constant input and output disturbances, the
//! offset-free controller (output or input disturbance model) drives the
//! measured output to the reference (error below 1e-6, scaled), while the
//! plain controller, fed the true plant state, keeps an offset above 1e-3.
//! Also: the open-loop problem is the controller's QP at a zero estimate,
//! the estimator's fixed point, and every refusal with the key it names.

use mpc_qp::offset_free::{Disturbance, OffsetFreeDesign};
use mpc_qp::{build, Controller, Formulation, MpcError, MpcFormulation, MpcProblem};
use nalgebra::{DMatrix, DVector};
use qp_backends::{Backend, CommonSettings, Status};
use serde_json::{json, Value};

/// A stable 3-state, 2-input, 2-output model; `d` adds a feedthrough.
fn doc(disturbance: Option<&str>, with_d: bool) -> Value {
    let mut v = json!({
        "format": "mpc-problem/1",
        "name": "offset-free",
        "model": {
            "A": [[0.9, 0.1, 0.0], [0.0, 0.8, 0.1], [0.05, 0.0, 0.7]],
            "B": [[0.5, 0.0], [0.1, 0.3], [0.0, 0.4]],
            "C": [[1, 0, 0], [0, 0, 1]]
        },
        "horizon": 15,
        "cost": {"track": "output", "Q": {"diag": [1, 1]}, "R": {"diag": [0.1, 0.1]}, "P": "dare"},
        "constraints": {"u_min": [-5, -5], "u_max": [5, 5], "y_min": [-3, -3], "y_max": [3, 3]},
        "x0": [0, 0, 0],
        "reference": [[1.0, -0.5]]
    });
    if with_d {
        v["model"]["D"] = json!([[0.1, 0.0], [0.0, 0.05]]);
    }
    if let Some(kind) = disturbance {
        v["offset_free"] = json!({"disturbance": kind});
    }
    v
}

/// The plant: the model with its gain 15 % higher, a constant input
/// disturbance and a constant output disturbance.
struct Plant {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
    d_in: DVector<f64>,
    d_out: DVector<f64>,
}

impl Plant {
    fn of(pb: &MpcProblem) -> Self {
        Self {
            a: pb.model.a.clone(),
            b: &pb.model.b * 1.15,
            c: pb.model.c.clone().unwrap(),
            d: pb.model.d_or_zero(),
            d_in: DVector::from_row_slice(&[0.1, -0.05]),
            d_out: DVector::from_row_slice(&[0.2, -0.1]),
        }
    }
    fn next(&self, x: &DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
        &self.a * x + &self.b * (u + &self.d_in)
    }
    /// y = Cx + Du + d_out.
    fn output(&self, x: &DVector<f64>, u: &DVector<f64>) -> DVector<f64> {
        &self.c * x + &self.d * u + &self.d_out
    }
}

fn settings() -> CommonSettings {
    CommonSettings {
        tol: 1e-10,
        ..CommonSettings::default()
    }
}

/// The offset-free loop: the controller measures y_k = C x_k + D u_{k−1} +
/// d_out; returns the scaled error of the true output y_T = C x_T + D u_T + d_out.
fn offset_free_error(
    pb: &MpcProblem,
    formulation: Formulation,
    backend: Backend,
    steps: usize,
) -> f64 {
    let plant = Plant::of(pb);
    let mut ctrl = Controller::offset_free(pb, formulation, backend, &settings()).unwrap();
    let mut x = pb.x0.clone();
    let mut u_prev = pb.u_prev.clone();
    let mut y_true = DVector::zeros(2);
    for k in 0..steps {
        let y = plant.output(&x, &u_prev);
        let u = DVector::from_column_slice(ctrl.step(y.as_slice()).unwrap());
        assert!(
            ctrl.last_status().unwrap().has_solution(),
            "step {k}: {:?}",
            ctrl.last_status()
        );
        y_true = plant.output(&x, &u);
        x = plant.next(&x, &u);
        u_prev = u;
    }
    let r = pb.reference_at(steps);
    (&y_true - &r).amax() / r.amax().max(1.0)
}

/// The plain loop on the true plant state: the plant with its disturbances
/// and gain mismatch, with its gain mismatch only, or the model itself.
fn plain_error(pb: &MpcProblem, formulation: Formulation, steps: usize, plant_kind: usize) -> f64 {
    let mut plant = Plant::of(pb);
    if plant_kind > 0 {
        plant.d_in.fill(0.0);
        plant.d_out.fill(0.0);
    }
    if plant_kind > 1 {
        plant.b = pb.model.b.clone();
    }
    let mut ctrl = Controller::new(pb, formulation, Backend::Clarabel, &settings()).unwrap();
    let mut x = pb.x0.clone();
    let mut y_true = DVector::zeros(2);
    for _ in 0..steps {
        let u = DVector::from_column_slice(ctrl.step(x.as_slice()).unwrap());
        y_true = plant.output(&x, &u);
        x = plant.next(&x, &u);
    }
    let r = pb.reference_at(steps);
    (&y_true - &r).amax() / r.amax().max(1.0)
}

#[test]
fn offset_free_removes_the_offset_for_both_disturbance_kinds() {
    // The plain controller with the model's own steady-state input as its
    // input reference: no offset on the model itself, so what remains on the
    // plant is the mismatch's and the disturbances'.
    let mut plain = MpcProblem::from_json(&doc(None, false)).unwrap();
    let (n, m, p) = (3, 2, 2);
    let u_s = plain.steady_state_pinv().view((n, n), (m, p)) * plain.reference_at(0);
    plain.u_reference = vec![u_s];
    for formulation in Formulation::ALL {
        let nominal = plain_error(&plain, formulation, 300, 2);
        assert!(
            nominal < 1e-6,
            "plain {formulation} on the model: error {nominal:e}"
        );
        for (plant_kind, what) in [(0, "mismatch and disturbances"), (1, "mismatch only")] {
            let e = plain_error(&plain, formulation, 300, plant_kind);
            eprintln!("plain {formulation} ({what}): steady-state error {e:.3e}");
            assert!(e > 1e-3, "plain {formulation} ({what}): offset {e:e}");
        }
    }
    for kind in ["output", "input"] {
        for with_d in [false, true] {
            let pb = MpcProblem::from_json(&doc(Some(kind), with_d)).unwrap();
            for formulation in Formulation::ALL {
                let e = offset_free_error(&pb, formulation, Backend::Clarabel, 300);
                eprintln!("offset-free ({kind}, D = {with_d}) {formulation}: error {e:.3e}");
                assert!(e < 1e-6, "{kind} {formulation} (D = {with_d}): error {e:e}");
            }
        }
    }
    // Another backend on the dense form.
    let pb = MpcProblem::from_json(&doc(Some("input"), false)).unwrap();
    let e = offset_free_error(&pb, Formulation::Condensed, Backend::NewtonPd, 300);
    assert!(e < 1e-6, "newton-pd: error {e:e}");
}

#[test]
fn the_estimate_converges_to_the_plants_disturbance_without_mismatch() {
    // No gain mismatch, an input disturbance only: the input model's d̂ is
    // the plant's input disturbance, and x̂ its state.
    let pb = MpcProblem::from_json(&doc(Some("input"), false)).unwrap();
    let mut plant = Plant::of(&pb);
    plant.b = pb.model.b.clone();
    plant.d_out = DVector::zeros(2);
    let mut ctrl =
        Controller::offset_free(&pb, Formulation::Sparse, Backend::Clarabel, &settings()).unwrap();
    let (mut x, mut u_prev) = (pb.x0.clone(), pb.u_prev.clone());
    for _ in 0..200 {
        let y = plant.output(&x, &u_prev);
        let u = DVector::from_column_slice(ctrl.step(y.as_slice()).unwrap());
        x = plant.next(&x, &u);
        u_prev = u;
    }
    // the last step estimated x_199 (before the update above)
    let (_, d_hat) = ctrl.estimate();
    for i in 0..2 {
        assert!((d_hat[i] - plant.d_in[i]).abs() < 1e-8, "d̂ = {d_hat:?}");
    }
    // the target input plus the disturbance holds the reference
    let (x_s, u_s) = ctrl.target();
    let us = DVector::from_column_slice(u_s);
    let xs = DVector::from_column_slice(x_s);
    let y_s = &plant.c * &xs;
    assert!((y_s - pb.reference_at(0)).amax() < 1e-9);
    assert!((&plant.a * &xs + &plant.b * (&us + &plant.d_in) - &xs).amax() < 1e-9);
}

#[test]
fn the_open_loop_problem_is_the_controllers_qp_at_a_zero_estimate() {
    for kind in ["output", "input"] {
        let mut v = doc(Some(kind), true);
        v["x0"] = json!([0.3, -0.2, 0.1]);
        v["u_prev"] = json!([0.1, 0.2]);
        let pb = MpcProblem::from_json(&v).unwrap();
        for formulation in Formulation::ALL {
            let open = build(&pb, formulation).unwrap();
            let mut ctrl =
                Controller::offset_free(&pb, formulation, Backend::Clarabel, &settings()).unwrap();
            // y_0 = C x0 + D u_prev: no innovation, so x̂ = x0 and d̂ = 0
            let c = pb.model.c.clone().unwrap();
            let y0 = &c * &pb.x0 + pb.model.d_or_zero() * &pb.u_prev;
            ctrl.step(y0.as_slice()).unwrap();
            let (x_hat, d_hat) = ctrl.estimate();
            assert!((DVector::from_column_slice(x_hat) - &pb.x0).amax() < 1e-14);
            assert!(d_hat.iter().all(|v| v.abs() < 1e-14));
            let qp = ctrl.formulation().formulation().qp();
            let close = |a: &[f64], b: &[f64]| {
                a.iter()
                    .zip(b)
                    .all(|(x, y)| (x - y).abs() <= 1e-12 * y.abs().max(1.0))
            };
            assert!(close(qp.q(), open.qp().q()), "{kind} {formulation}: q");
            assert!(close(qp.l(), open.qp().l()) && close(qp.u(), open.qp().u()));
            assert!((qp.c() - open.qp().c()).abs() <= 1e-12 * open.qp().c().abs().max(1.0));
            // ū_k of the problem is the target input of r_k at d̂ = 0
            let (_, u_s) = ctrl.target();
            assert!((DVector::from_column_slice(u_s) - pb.u_reference_at(0)).amax() < 1e-12);
        }
    }
}

#[test]
fn reset_returns_the_estimate_to_x0_and_no_disturbance() {
    let pb = MpcProblem::from_json(&doc(Some("output"), false)).unwrap();
    let mut ctrl =
        Controller::offset_free(&pb, Formulation::Condensed, Backend::Clarabel, &settings())
            .unwrap();
    let first = ctrl.step(&[0.3, 0.1]).unwrap().to_vec();
    ctrl.step(&[0.5, 0.2]).unwrap();
    assert!(ctrl.estimate().1.iter().any(|v| v.abs() > 1e-6));
    ctrl.reset();
    assert_eq!(ctrl.estimate().1, &[0.0, 0.0]);
    assert_eq!(ctrl.step(&[0.3, 0.1]).unwrap(), &first[..]);
    // measurements are outputs
    assert_eq!(ctrl.measurement_len(), 2);
    assert!(ctrl.step(&[0.0, 0.0, 0.0]).is_err());
    assert!(ctrl.step(&[f64::NAN, 0.0]).is_err());
    // the input reference is the target's
    let e = ctrl
        .set_u_reference_window(&[DVector::from_row_slice(&[0.0, 0.0])])
        .unwrap_err();
    assert!(
        matches!(e, MpcError::Invalid { ref key, .. } if key == "u_reference"),
        "{e}"
    );
}

fn error_of(v: Value) -> MpcError {
    MpcProblem::from_json(&v).unwrap_err()
}

fn key_of(e: &MpcError) -> String {
    match e {
        MpcError::Invalid { key, .. } | MpcError::Shape { key, .. } | MpcError::Missing { key } => {
            key.clone()
        }
        other => format!("{other:?}"),
    }
}

#[test]
fn an_undetectable_disturbance_is_refused_naming_offset_free_disturbance() {
    // an output disturbance on an integrating plant
    let v = json!({
        "format": "mpc-problem/1",
        "model": {"A": [[1, 0.1], [0, 1]], "B": [[0.005], [0.1]], "C": [[1, 0]]},
        "horizon": 10,
        "cost": {"track": "output", "Q": [[1]], "R": [[0.1]]},
        "x0": [0, 0],
        "offset_free": {"disturbance": "output"}
    });
    let e = error_of(v.clone());
    assert_eq!(key_of(&e), "offset_free.disturbance", "{e}");
    assert!(e.to_string().contains("not detectable"), "{e}");
    // the input disturbance of the same plant is detectable
    let mut ok = v.clone();
    ok["offset_free"]["disturbance"] = json!("input");
    MpcProblem::from_json(&ok).unwrap();
    // more inputs than outputs: an input disturbance is not detectable
    let mut wide = doc(Some("input"), false);
    wide["model"]["C"] = json!([[1, 0, 0]]);
    wide["cost"]["Q"] = json!([[1]]);
    wide["reference"] = json!([[1]]);
    wide["constraints"] = json!({});
    let e = error_of(wide);
    assert_eq!(key_of(&e), "offset_free.disturbance", "{e}");
    // (C, A) itself not detectable
    let v = json!({
        "format": "mpc-problem/1",
        "model": {"A": [[1.2, 0], [0, 0.5]], "B": [[1], [1]], "C": [[0, 1]]},
        "horizon": 5,
        "cost": {"track": "output", "Q": [[1]], "R": [[1]]},
        "x0": [0, 0],
        "offset_free": {"disturbance": "input"}
    });
    let e = error_of(v);
    assert_eq!(key_of(&e), "offset_free.disturbance");
    assert!(e.to_string().contains("(C, A) is not detectable"), "{e}");
}

#[test]
fn the_offset_free_key_is_checked() {
    let with = |of: Value| {
        let mut v = doc(None, false);
        v["offset_free"] = of;
        v
    };
    let cases = [
        (
            with(json!({"disturbance": "state"})),
            "offset_free.disturbance",
        ),
        (with(json!({})), "offset_free.disturbance"),
        (
            with(json!({"disturbance": "output", "noise": 1})),
            "offset_free.noise",
        ),
        (
            with(json!({"disturbance": "output", "process_noise": -1})),
            "offset_free.process_noise",
        ),
        (
            with(json!({"disturbance": "output", "measurement_noise": 0})),
            "offset_free.measurement_noise",
        ),
        (
            with(json!({"disturbance": "output", "process_noise": {"diag": [1, 1]}})),
            "offset_free.process_noise.diag",
        ),
        (
            with(json!({"disturbance": "output", "process_noise": [[1]]})),
            "offset_free.process_noise",
        ),
        (
            with(json!({"disturbance": "output", "measurement_noise": {"diag": [1, -1]}})),
            "offset_free.measurement_noise[1]",
        ),
        // no noise on the disturbance: no steady-state filter
        (
            with(json!({"disturbance": "output", "process_noise": {"diag": [1, 1, 1, 0, 1]}})),
            "offset_free.process_noise",
        ),
        (with(json!("output")), "offset_free"),
    ];
    for (v, key) in cases {
        let e = error_of(v);
        assert_eq!(key_of(&e), key, "{e}");
    }
    // state tracking, a u_reference, no C
    let mut v = doc(Some("output"), false);
    v["cost"] = json!({"Q": {"diag": [1, 1, 1]}, "R": {"diag": [1, 1]}});
    v["reference"] = json!([[0, 0, 0]]);
    v["constraints"] = json!({});
    assert_eq!(key_of(&error_of(v)), "offset_free");
    let mut v = doc(Some("output"), false);
    v["u_reference"] = json!([[0, 0]]);
    assert_eq!(key_of(&error_of(v)), "u_reference");
    let mut v = doc(Some("output"), false);
    v["model"].as_object_mut().unwrap().remove("C");
    v["cost"] = json!({"Q": {"diag": [1, 1, 1]}, "R": {"diag": [1, 1]}});
    v["reference"] = json!([[0, 0, 0]]);
    v["constraints"] = json!({});
    assert!(key_of(&error_of(v)).starts_with("model.C"));
    // the defaults, and a diag
    let pb = MpcProblem::from_json(&doc(Some("input"), false)).unwrap();
    let spec = pb.offset_free.as_ref().unwrap();
    assert_eq!(spec.disturbance, Disturbance::Input);
    assert_eq!(spec.process_noise.as_slice(), &[1.0; 5]);
    assert_eq!(spec.measurement_noise.as_slice(), &[1e-2; 2]);
    let mut v = doc(Some("output"), false);
    v["offset_free"]["process_noise"] = json!({"diag": [0.1, 0.1, 0.1, 2, 3]});
    v["offset_free"]["measurement_noise"] = 0.5.into();
    let pb = MpcProblem::from_json(&v).unwrap();
    let spec = pb.offset_free.as_ref().unwrap();
    assert_eq!(spec.process_noise.as_slice(), &[0.1, 0.1, 0.1, 2.0, 3.0]);
    assert_eq!(spec.measurement_noise.as_slice(), &[0.5, 0.5]);
    // the plain controller refuses an offset-free problem
    let e = Controller::new(&pb, Formulation::Sparse, Backend::Clarabel, &settings()).unwrap_err();
    assert_eq!(key_of(&e), "offset_free");
}

#[test]
fn the_kalman_gain_satisfies_the_filter_riccati_equation() {
    for kind in ["output", "input"] {
        let pb = MpcProblem::from_json(&doc(Some(kind), true)).unwrap();
        let d = OffsetFreeDesign::new(&pb, pb.offset_free.as_ref().unwrap()).unwrap();
        let (a, c) = (&d.model.a, &d.model.c);
        let w = DMatrix::from_diagonal(&pb.offset_free.as_ref().unwrap().process_noise);
        let v = DMatrix::from_diagonal(&pb.offset_free.as_ref().unwrap().measurement_noise);
        let p = &d.covariance;
        // P = A P Aᵀ + W − A P Cᵀ (C P Cᵀ + V)⁻¹ C P Aᵀ, L = P Cᵀ (C P Cᵀ + V)⁻¹
        let s = c * p * c.transpose() + &v;
        let s_inv = s.clone().try_inverse().unwrap();
        let rhs =
            a * p * a.transpose() + &w - a * p * c.transpose() * &s_inv * c * p * a.transpose();
        assert!((&rhs - p).amax() < 1e-8 * p.amax(), "{kind}: DARE residual");
        assert!((&d.gain - p * c.transpose() * &s_inv).amax() < 1e-10);
        // the error dynamics (I − LC) A are stable
        let n = a.nrows();
        let err = (DMatrix::identity(n, n) - &d.gain * c) * a;
        let rho = mpc_qp::stability::spectral_radius(&err).unwrap();
        assert!(rho < 1.0, "{kind}: ρ = {rho}");
    }
    let _ = Status::Solved;
}

#[test]
fn an_unstable_plant_is_tracked_without_offset_in_both_formulations() {
    // ρ(A) > 1: the condensed form is pre-stabilized; the plan's inputs are
    // mapped back through it.
    for kind in ["output", "input"] {
        let mut v = doc(Some(kind), false);
        v["model"]["A"][0][0] = 1.2.into();
        let pb = MpcProblem::from_json(&v).unwrap();
        let mpc_qp::MpcQp::Condensed(c) = build(&pb, Formulation::Condensed).unwrap() else {
            unreachable!()
        };
        assert!(c.prestabilizing_gain().is_some());
        for formulation in Formulation::ALL {
            let e = offset_free_error(&pb, formulation, Backend::Clarabel, 300);
            assert!(e < 1e-6, "{kind} {formulation}: error {e:e}");
        }
    }
}
