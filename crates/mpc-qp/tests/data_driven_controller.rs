//! The data-driven receding-horizon controller (`Controller::data_driven`):
//! on noise-free data of the §6.1 aircraft it reproduces the model-based
//! `Controller` step by step; its failure policy (an infeasible output
//! bound) gives finite clipped inputs and the status; bad measurements are
//! errors that change nothing.
//!
//! # Initialization of the comparison
//! A warm-up run u_0..u_{w−1} from x = 0 gives the samples (u_j, y_j) and
//! the state x_w. The model-based controller starts at x_w with
//! u_prev = u_{w−1}. The data-driven controller gets the past window
//! (u_j, y_j), j = w−L−1..w−2 ([`Controller::set_past`]), u_prev = u_{w−1},
//! and its first measurement is y_{w−1}: the step completes the sample
//! (u_{w−1}, y_{w−1}), so its window holds j = w−L..w−1, which determines
//! x_w. From then on each controller drives its own copy of the plant; the
//! data-driven one is fed y_k = C x_k + D u_k of the sample it just drove.

use mpc_qp::data_driven::{Dataset, FitOptions, InputSignal, Predictor, SimulationOptions};
use mpc_qp::{
    Constraints, Controller, DataDrivenController, Formulation, Model, MpcError, MpcProblem,
    StepOutcome, Terminal, Tracking,
};
use nalgebra::{DMatrix, DVector};
use qp_backends::{Backend, CommonSettings, Status};

/// The paper's aircraft (§6.1), discretized by ZOH with Ts = 0.05.
fn aircraft() -> Model {
    #[rustfmt::skip]
    let a = DMatrix::from_row_slice(7, 7, &[
        -0.322, 0.064, 0.0364, -0.9917, 0.0003, 0.0008, 0.0,
        0.0, 0.0, 1.0, 0.0037, 0.0, 0.0, 0.0,
        -30.64, 0.0, -3.678, 0.0046, -0.7333, 0.1315, 0.0,
        8.5396, 0.0, -0.025, -0.476, -0.0319, -0.062, 0.0,
        0.0, 0.0, 0.0, 0.0, -20.2, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.0, 0.0, -20.2, 0.0,
        0.0, 0.0, 0.0, 57.29, 0.0, 0.0, 0.0,
    ]);
    let mut b = DMatrix::zeros(7, 2);
    b[(4, 0)] = 20.2;
    b[(5, 1)] = 20.2;
    let mut c = DMatrix::zeros(4, 7);
    for (i, j) in [(0, 3), (1, 2), (2, 0), (3, 2)] {
        c[(i, j)] = 57.2958;
    }
    Model::continuous_zoh(a, b, Some(c), None, 0.05).expect("the aircraft discretizes")
}

fn prbs(samples: usize, seed: u64) -> SimulationOptions {
    SimulationOptions {
        samples,
        input: InputSignal::Prbs {
            amplitude: 0.1,
            hold: 1,
        },
        noise_relative: 0.0,
        seed,
        x0: None,
    }
}

fn exact() -> CommonSettings {
    CommonSettings {
        tol: 1e-10,
        ..CommonSettings::default()
    }
}

const HORIZON: usize = 12;
const PAST: usize = 10;
const WARMUP: usize = 40;
/// The bound on output 0 (active in the closed loop).
const Y0_MAX: f64 = 0.2;

/// The predictor, fitted to 1000 noise-free PRBS samples (future window N + 1).
fn predictor(model: &Model) -> Predictor {
    let id = Dataset::simulate(model, &prbs(1000, 11)).unwrap();
    let opts = FitOptions {
        past: PAST,
        future: HORIZON + 1,
        lambda: 0.0,
    };
    Predictor::fit(&id, &opts).unwrap()
}

struct Start {
    problem: MpcProblem,
    warmup: Dataset,
}

/// Output tracking on the aircraft from the state x_w of a warm-up run,
/// u_prev = u_{w−1}; input, rate and output bounds (y_0 ≤ `y0_max`); a
/// reference that steps at k = 15.
fn start(model: &Model, y0_max: f64) -> Start {
    let warmup = Dataset::simulate(model, &prbs(WARMUP, 21)).unwrap();
    let mut x = DVector::zeros(model.n());
    for k in 0..WARMUP {
        x = &model.a * &x + &model.b * warmup.u().column(k);
    }
    let q = DMatrix::from_diagonal(&DVector::from_vec(vec![1.0, 0.5, 2.0, 0.5]));
    let reference = (0..15)
        .map(|_| DVector::from_vec(vec![1.0, 0.0, 2.0, 0.0]))
        .chain(std::iter::once(DVector::from_vec(vec![
            0.0, 0.0, -1.0, 0.0,
        ])))
        .collect();
    let problem = MpcProblem {
        name: "aircraft-data-driven-loop".into(),
        model: model.clone(),
        horizon: HORIZON,
        track: Tracking::Output,
        q: q.clone(),
        r: DMatrix::identity(2, 2) * 0.05,
        terminal: Terminal::Output { p: q * 3.0 },
        constraints: Constraints {
            u_min: Some(DVector::from_element(2, -0.25)),
            u_max: Some(DVector::from_element(2, 0.25)),
            du_min: Some(DVector::from_element(2, -0.2)),
            du_max: Some(DVector::from_element(2, 0.2)),
            y_min: Some(DVector::from_element(4, f64::NEG_INFINITY)),
            y_max: Some(DVector::from_vec(vec![
                y0_max,
                f64::INFINITY,
                f64::INFINITY,
                f64::INFINITY,
            ])),
            ..Constraints::default()
        },
        x0: x,
        u_prev: warmup.u().column(WARMUP - 1).into_owned(),
        reference,
        u_reference: vec![],
        terminal_set: None,
        offset_free: None,
        move_blocking: None,
    };
    problem.validate().expect("a valid problem");
    Start { problem, warmup }
}

/// The data-driven controller with the window j = w−L−1..w−2 of the warm-up.
fn data_driven(pred: &Predictor, s: &Start, backend: Backend) -> DataDrivenController {
    let mut ctrl = Controller::data_driven(pred, &s.problem, backend, &exact()).unwrap();
    let from = WARMUP - PAST - 1;
    let u_p: Vec<f64> = s.warmup.u().columns(from, PAST).iter().copied().collect();
    let y_p: Vec<f64> = s.warmup.y().columns(from, PAST).iter().copied().collect();
    ctrl.set_past(&u_p, &y_p).unwrap();
    ctrl
}

/// The plant: (y_k, x_{k+1}) for the input u_k at the state x_k.
fn plant(pb: &MpcProblem, x: &DVector<f64>, u: &[f64]) -> (Vec<f64>, DVector<f64>) {
    let u = DVector::from_column_slice(u);
    let y = pb.output(x, Some(&u)).as_slice().to_vec();
    (y, &pb.model.a * x + &pb.model.b * &u)
}

#[test]
fn closed_loop_equals_the_model_based_controller() {
    let model = aircraft();
    let pred = predictor(&model);
    let s = start(&model, Y0_MAX);
    let pb = &s.problem;
    let mut mb = Controller::new(pb, Formulation::Condensed, Backend::Clarabel, &exact()).unwrap();
    let mut dd = data_driven(&pred, &s, Backend::Clarabel);
    assert_eq!(dd.measurement_len(), 4);
    assert_eq!(dd.n_outputs(), 4);
    assert_eq!(dd.formulation().predicted_outputs(), HORIZON + 1);

    let (mut x_mb, mut x_dd) = (pb.x0.clone(), pb.x0.clone());
    // The first measurement: y_{w−1}, the output of the last warm-up sample.
    let mut y: Vec<f64> = s.warmup.y().column(WARMUP - 1).iter().copied().collect();
    let mut history: Vec<(Vec<f64>, Vec<f64>)> = (WARMUP - PAST..WARMUP)
        .map(|j| {
            (
                s.warmup.u().column(j).iter().copied().collect(),
                s.warmup.y().column(j).iter().copied().collect(),
            )
        })
        .collect();
    let (mut worst, mut at_u_bound, mut at_rate, mut at_y_bound) = (0.0f64, 0, 0, 0);
    let mut u_prev = pb.u_prev.as_slice().to_vec();
    let mut worst_y = 0.0f64;
    for k in 0..30 {
        let u_mb = mb.step(x_mb.as_slice()).unwrap().to_vec();
        let u_dd = dd.step(&y).unwrap().to_vec();
        assert_eq!(
            mb.last_status(),
            Some(Status::Solved),
            "model-based, k = {k}"
        );
        assert_eq!(
            dd.last_status(),
            Some(Status::Solved),
            "data-driven, k = {k}"
        );
        assert_eq!(dd.last_report().unwrap().outcome, StepOutcome::Solved);
        // The window the controller keeps is the last L samples.
        let (u_p, y_p) = dd.past();
        let u_w: Vec<f64> = history[history.len() - PAST..]
            .iter()
            .flat_map(|h| h.0.clone())
            .collect();
        let y_w: Vec<f64> = history[history.len() - PAST..]
            .iter()
            .flat_map(|h| h.1.clone())
            .collect();
        assert_eq!((u_p, y_p), (&u_w[..], &y_w[..]), "k = {k}: past window");
        for i in 0..2 {
            worst = worst.max((u_mb[i] - u_dd[i]).abs());
            at_u_bound += usize::from((u_dd[i].abs() - 0.25).abs() < 1e-7);
            at_rate += usize::from(((u_dd[i] - u_prev[i]).abs() - 0.2).abs() < 1e-7);
        }
        let (y_mb, next_mb) = plant(pb, &x_mb, &u_mb);
        let (y_dd, next_dd) = plant(pb, &x_dd, &u_dd);
        at_y_bound += usize::from((y_dd[0] - Y0_MAX).abs() < 1e-6);
        worst_y = worst_y.max(
            (0..4)
                .map(|i| (y_mb[i] - y_dd[i]).abs())
                .fold(0.0, f64::max),
        );
        history.push((u_dd.clone(), y_dd.clone()));
        (x_mb, x_dd, y, u_prev) = (next_mb, next_dd, y_dd, u_dd);
    }
    println!(
        "30 steps: max |u_dd − u_mb| = {worst:.2e}, max |y_dd − y_mb| = {worst_y:.2e}; \
         {at_u_bound} of 60 inputs at the input bound, {at_rate} at the rate bound, \
         {at_y_bound} of 30 samples with y_0 at y_max"
    );
    assert!(worst < 1e-6, "inputs differ by {worst:e}");
    assert!(worst_y < 1e-6, "outputs differ by {worst_y:e}");
    assert!(
        at_u_bound > 0 && at_u_bound < 60 && at_rate > 0 && at_y_bound > 0,
        "the input bound must be active in part, the rate and output bounds at least once \
         ({at_u_bound}, {at_rate}, {at_y_bound})"
    );
    assert!(y.iter().all(|v| v.is_finite()));
}

#[test]
fn infeasible_output_bound_gives_a_finite_clipped_fallback() {
    let model = aircraft();
    let pred = predictor(&model);

    // (a) No input keeps y_0 below −50 from near 0: infeasible from the
    // start, no plan ever exists, u_prev is held, clipped to the bounds.
    let s = start(&model, -50.0);
    let mut dd = data_driven(&pred, &s, Backend::Clarabel);
    dd.set_u_prev(&[0.4, -0.1]).unwrap();
    let mut y: Vec<f64> = s.warmup.y().column(WARMUP - 1).iter().copied().collect();
    let mut x = s.problem.x0.clone();
    for k in 0..4 {
        let u = dd.step(&y).unwrap().to_vec();
        let report = *dd.last_report().unwrap();
        assert_eq!(report.status, Status::PrimalInfeasible, "k = {k}");
        assert_eq!(report.outcome, StepOutcome::Fallback);
        // 0.4 is outside [−0.25, 0.25]: clipped to 0.25 (also within the
        // rate box [0.2, 0.6] around it); −0.1 is inside both.
        assert_eq!(u, vec![0.25, -0.1], "k = {k}");
        assert_eq!(report.clipped, k == 0);
        (y, x) = plant(&s.problem, &x, &u);
    }
    assert!(dd.plan().is_none());

    // (b) A plan exists, then a measured y_0 far above y_max (a disturbance)
    // makes the predicted y_0 violate it: the shifted plan is used.
    let s = start(&model, Y0_MAX);
    let mut dd = data_driven(&pred, &s, Backend::Clarabel);
    let mut y: Vec<f64> = s.warmup.y().column(WARMUP - 1).iter().copied().collect();
    let mut x = s.problem.x0.clone();
    for _ in 0..3 {
        let u = dd.step(&y).unwrap().to_vec();
        assert_eq!(dd.last_status(), Some(Status::Solved));
        (y, x) = plant(&s.problem, &x, &u);
    }
    let plan = dd.plan().unwrap().to_vec();
    let mut u_prev = dd.u_prev().to_vec();
    y[0] = 400.0;
    for j in 1..5 {
        let u = dd.step(&y).unwrap().to_vec();
        let report = *dd.last_report().unwrap();
        assert_eq!(report.status, Status::PrimalInfeasible, "fallback {j}");
        assert_eq!(report.outcome, StepOutcome::Fallback);
        for i in 0..2 {
            let lo = (-0.25f64).max(u_prev[i] - 0.2);
            let hi = 0.25f64.min(u_prev[i] + 0.2);
            let expected = plan[j * 2 + i].clamp(lo, hi);
            assert!(u[i].is_finite());
            assert_eq!(u[i], expected, "fallback {j}, input {i}");
        }
        assert_eq!(dd.plan_input(0).unwrap(), &plan[j * 2..j * 2 + 2]);
        u_prev = u.clone();
        (y, x) = plant(&s.problem, &x, &u);
        y[0] = 400.0;
    }
}

#[test]
fn bad_measurements_are_errors_and_change_nothing() {
    let model = aircraft();
    let pred = predictor(&model);
    let s = start(&model, Y0_MAX);
    let mut dd = data_driven(&pred, &s, Backend::Clarabel);
    let y: Vec<f64> = s.warmup.y().column(WARMUP - 1).iter().copied().collect();
    dd.step(&y).unwrap();
    let (u_p, y_p) = (dd.past().0.to_vec(), dd.past().1.to_vec());
    let q = dd.formulation().qp().q().to_vec();
    let u_prev = dd.u_prev().to_vec();
    assert!(matches!(
        dd.step(&[0.0, f64::NAN, 0.0, 0.0]),
        Err(MpcError::NonFinite {
            what: "y",
            index: 1
        })
    ));
    assert!(matches!(
        dd.step(&[0.0; 7]),
        Err(MpcError::DimensionMismatch {
            what: "y",
            expected: 4,
            got: 7
        })
    ));
    // A finite output so large that the cost overflows: refused, window restored.
    assert!(dd.step(&[1e300, 0.0, 0.0, 0.0]).is_err());
    let mut out = [0.0; 3];
    assert!(dd.step_into(&y, &mut out).is_err());
    assert!(dd.set_past(&[0.0; 3], &y_p).is_err());
    assert!(dd.set_past(&u_p, &vec![f64::NAN; y_p.len()]).is_err());
    assert_eq!(dd.step_count(), 1);
    assert_eq!(dd.past(), (&u_p[..], &y_p[..]));
    assert_eq!(dd.formulation().qp().q(), &q[..]);
    assert_eq!(dd.u_prev(), &u_prev[..]);
    // A problem the predictor cannot serve is an error, not a panic.
    let mut state = s.problem.clone();
    state.track = Tracking::State;
    assert!(Controller::data_driven(&pred, &state, Backend::Clarabel, &exact()).is_err());
    let mut long = s.problem.clone();
    long.horizon = HORIZON + 2;
    assert!(Controller::data_driven(&pred, &long, Backend::Clarabel, &exact()).is_err());
}
