//! Data-driven prediction (§6.1): the predictor fitted to data from the
//! aircraft model, its degradation with noise, the refusal of data that do
//! not excite, and data-driven MPC against the model-based MPC.

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::allocations;
use mpc_qp::data_driven::{
    predict_stretch, validate, ColumnSelection, DataDrivenMpc, Dataset, FitOptions, InputSignal,
    Predictor, SimulationOptions,
};
use mpc_qp::{Constraints, Formulation, Model, MpcFormulation, MpcProblem, Terminal, Tracking};
use nalgebra::{DMatrix, DVector};
use qp_backends::{Backend, CommonSettings, Status};

// ---- the §6.1 aircraft ----

/// The paper's aircraft (§6.1), discretized by ZOH with Ts = 0.05; C keeps
/// its two equal rows (1 and 3).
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

/// PRBS of amplitude 0.1 rad (small, see `aircraft_data_stay_bounded`).
fn sim(samples: usize, noise: f64, seed: u64) -> SimulationOptions {
    SimulationOptions {
        samples,
        input: InputSignal::Prbs {
            amplitude: 0.1,
            hold: 1,
        },
        noise_relative: noise,
        seed,
        x0: None,
    }
}

fn fit_opts(past: usize, future: usize) -> FitOptions {
    FitOptions {
        past,
        future,
        lambda: 0.0,
    }
}

#[test]
fn aircraft_data_stay_bounded() {
    // The integrator (state 7) is neither seen by C nor fed back into the
    // other states, and every other mode is stable, so the outputs of a
    // bounded input stay bounded.
    let model = aircraft();
    let eig = model.a.clone().complex_eigenvalues();
    let mut moduli: Vec<f64> = eig.iter().map(|z| z.norm()).collect();
    moduli.sort_by(f64::total_cmp);
    println!("|eig(A_d)| = {moduli:?}");
    assert!(
        (moduli[6] - 1.0).abs() < 1e-12,
        "one pole on the unit circle (the integrator)"
    );
    assert!(moduli[5] < 1.0, "every other pole strictly stable");
    let data = Dataset::simulate(&model, &sim(1000, 0.0, 1)).unwrap();
    let peak = data.y().amax();
    println!("max |y| over 1000 samples: {peak:.3}");
    assert!(peak < 100.0, "bounded outputs, got {peak}");
}

#[test]
fn noise_free_aircraft_fit_above_99_percent() {
    let model = aircraft();
    let id = Dataset::simulate(&model, &sim(1000, 0.0, 1)).unwrap();
    let val = Dataset::simulate(&model, &sim(1000, 0.0, 2)).unwrap();
    for (past, future) in [(7, 20), (10, 20)] {
        let pred = Predictor::fit(&id, &fit_opts(past, future)).unwrap();
        let v = validate(&pred, &val).unwrap();
        println!(
            "L = {past}, N = {future}: fit % = {:?}, nrmse = {:?}, rank Z = {} of {}",
            v.fit_percent,
            v.nrmse,
            pred.regressor_rank().rank,
            pred.phi().ncols()
        );
        assert_eq!(v.windows, 1000 - past - future + 1);
        for (i, f) in v.fit_percent.iter().enumerate() {
            assert!(*f > 99.0, "output {i}: fit {f}% (L = {past})");
        }
        // the duplicated output (rows 1 and 3 of C) is predicted identically well
        assert!((v.fit_percent[1] - v.fit_percent[3]).abs() < 1e-6);
    }
    // the Figure-1 stretch: non-overlapping windows predicted from their past
    let pred = Predictor::fit(&id, &fit_opts(10, 20)).unwrap();
    let yhat = predict_stretch(&pred, &val, 100, 10).unwrap();
    let ytrue = val.y().columns(100, 200);
    let err = (&yhat - ytrue).amax() / ytrue.amax();
    println!("stretch: max relative error {err:.2e}");
    assert!(err < 1e-2, "{err}");
}

#[test]
fn gaussian_excitation_and_csv_round_trip_fit_too() {
    let model = aircraft();
    let opts = SimulationOptions {
        input: InputSignal::Gaussian { std: 0.05 },
        ..sim(800, 0.0, 5)
    };
    let id = Dataset::simulate(&model, &opts).unwrap();
    let read = Dataset::from_csv_str(&id.to_csv_string(), &ColumnSelection::ByPrefix).unwrap();
    assert_eq!(read, id, "CSV round trip is exact");
    let val = Dataset::simulate(&model, &sim(600, 0.0, 6)).unwrap();
    let v = validate(&Predictor::fit(&read, &fit_opts(8, 10)).unwrap(), &val).unwrap();
    assert!(
        v.fit_percent.iter().all(|f| *f > 99.0),
        "{:?}",
        v.fit_percent
    );
}

fn target_dir() -> std::path::PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(d) => std::path::PathBuf::from(d),
        None => std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target"),
    }
}

#[test]
fn fit_degrades_gracefully_with_noise() {
    let model = aircraft();
    let (past, future) = (10, 20);
    let levels = [0.0, 0.01, 0.1, 1.0];
    let clean_val = Dataset::simulate(&model, &sim(1000, 0.0, 2)).unwrap();
    let mut table = String::from(
        "| σ (relative to each output's std) | fit % vs measured y0 / y1 / y2 / y3 | mean | fit % vs noise-free y (mean) |\n| --- | --- | --- | --- |\n",
    );
    let mut measured = Vec::new();
    let mut truth = Vec::new();
    for &s in &levels {
        let id = Dataset::simulate(&model, &sim(1000, s, 1)).unwrap();
        let val = Dataset::simulate(&model, &sim(1000, s, 2)).unwrap();
        let pred = Predictor::fit(&id, &fit_opts(past, future)).unwrap();
        let v = validate(&pred, &val).unwrap();
        // the same prediction (from the noisy validation data) scored against the noise-free outputs
        let noisy_inputs_clean_outputs =
            Dataset::new(val.u().clone(), clean_val.y().clone()).unwrap();
        let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len() as f64;
        let vt = score_against(&pred, &val, &noisy_inputs_clean_outputs);
        let cells: Vec<String> = v.fit_percent.iter().map(|f| format!("{f:.2}")).collect();
        table.push_str(&format!(
            "| {s} | {} | {:.2} | {:.2} |\n",
            cells.join(" / "),
            mean(&v.fit_percent),
            vt
        ));
        measured.push(mean(&v.fit_percent));
        truth.push(vt);
    }
    table.push_str(&format!(
        "\n1000 identification samples (PRBS ±0.1, seed 1), validation on 1000 fresh samples (seed 2) with the same noise level; L = {past}, N = {future}, λ = 0; fit vs measured y: aggregated over all {} overlapping windows and all N steps of each (as `validate`); fit vs noise-free y: the same predictor and noisy validation data, scored on {} consecutive non-overlapping windows against the noise-free outputs.\n",
        1000 - past - future + 1,
        (1000 - past) / future
    ));
    println!("{table}");
    let path = target_dir().join("data_driven_noise_table.md");
    std::fs::write(&path, &table).unwrap();
    println!("written to {}", path.display());
    assert!(measured[0] > 99.0, "noise-free fit {}", measured[0]);
    for k in 1..levels.len() {
        assert!(
            measured[k] <= measured[k - 1] + 0.5,
            "fit should not improve with more noise: {measured:?}"
        );
    }
    assert!(
        measured[3] < measured[1] - 10.0,
        "σ = 1 must cost clearly more than σ = 0.01: {measured:?}"
    );
    assert!(
        truth[1] > 95.0,
        "small noise keeps the prediction of the true output: {truth:?}"
    );
}

/// Mean fit (%) over outputs of the predictions made from `inputs_from`'s
/// past and inputs, scored against `scored`'s outputs (same inputs).
fn score_against(pred: &Predictor, inputs_from: &Dataset, scored: &Dataset) -> f64 {
    let (l, n) = (pred.past(), pred.future());
    let blocks = (inputs_from.len() - l) / n;
    let yhat = predict_stretch(pred, inputs_from, l, blocks).unwrap();
    let y = scored.y().columns(l, blocks * n);
    let mut total = 0.0;
    for i in 0..pred.p() {
        let yi = y.row(i);
        let mean = yi.sum() / yi.len() as f64;
        let err = (yi - yhat.row(i)).norm();
        let dev = yi.map(|v| v - mean).norm();
        total += 100.0 * (1.0 - err / dev);
    }
    total / pred.p() as f64
}

#[test]
fn constant_input_is_refused() {
    let model = aircraft();
    let opts = SimulationOptions {
        input: InputSignal::Constant { value: 0.05 },
        ..sim(1000, 0.0, 1)
    };
    let data = Dataset::simulate(&model, &opts).unwrap();
    let err = Predictor::fit(&data, &fit_opts(10, 20))
        .unwrap_err()
        .to_string();
    println!("{err}");
    assert!(
        err.contains("not persistently exciting of order L+N = 30"),
        "{err}"
    );
    // both channels hold the same constant: every row of the Hankel matrix is the same
    assert!(err.contains("numerical rank 1 "), "{err}");
    assert!(err.contains("need m·(L+N) = 60"), "{err}");
    // too few samples
    let short = Dataset::simulate(&model, &sim(80, 0.0, 1)).unwrap();
    let err = Predictor::fit(&short, &fit_opts(10, 20))
        .unwrap_err()
        .to_string();
    assert!(err.contains("not enough samples"), "{err}");
    // wrong validation dimensions
    let pred = Predictor::fit(
        &Dataset::simulate(&model, &sim(400, 0.0, 1)).unwrap(),
        &fit_opts(7, 5),
    )
    .unwrap();
    let other = Dataset::new(DMatrix::zeros(1, 100), DMatrix::zeros(4, 100)).unwrap();
    assert!(validate(&pred, &other).is_err());
}

// ---- data-driven MPC vs model-based MPC ----

struct Case {
    problem: MpcProblem,
    u_p: Vec<f64>,
    y_p: Vec<f64>,
}

/// The output-tracking problem on the aircraft at the state reached after
/// `warmup` samples of a random input; returns it with the last L samples.
fn case(model: &Model, horizon: usize, past: usize, warmup: usize, seed: u64) -> Case {
    let run = Dataset::simulate(model, &sim(warmup, 0.0, seed)).unwrap();
    // the state after the run: replay it
    let mut x = DVector::zeros(model.n());
    for k in 0..warmup {
        x = &model.a * &x + &model.b * run.u().column(k);
    }
    let start = warmup - past;
    let u_p: Vec<f64> = run.u().columns(start, past).iter().cloned().collect();
    let y_p: Vec<f64> = run.y().columns(start, past).iter().cloned().collect();
    let u_prev = run.u().column(warmup - 1).into_owned();
    let q = DMatrix::from_diagonal(&DVector::from_vec(vec![1.0, 0.5, 2.0, 0.5]));
    let problem = MpcProblem {
        name: "aircraft-data-driven".into(),
        model: model.clone(),
        horizon,
        track: Tracking::Output,
        q: q.clone(),
        r: DMatrix::identity(2, 2) * 0.05,
        terminal: Terminal::Output { p: q * 3.0 },
        constraints: Constraints {
            u_min: Some(DVector::from_vec(vec![-0.25, -0.25])),
            u_max: Some(DVector::from_vec(vec![0.25, 0.25])),
            du_min: Some(DVector::from_vec(vec![-0.2, -0.2])),
            du_max: Some(DVector::from_vec(vec![0.2, 0.2])),
            y_min: Some(DVector::from_vec(vec![f64::NEG_INFINITY; 4])),
            y_max: Some(DVector::from_vec(vec![
                f64::INFINITY,
                f64::INFINITY,
                12.0,
                f64::INFINITY,
            ])),
            ..Constraints::default()
        },
        x0: x,
        u_prev,
        reference: vec![DVector::from_vec(vec![2.0, 0.0, 10.0, 0.0])],
        u_reference: vec![],
        terminal_set: None,
        offset_free: None,
        move_blocking: None,
    };
    problem.validate().expect("a valid problem");
    Case { problem, u_p, y_p }
}

fn settings() -> CommonSettings {
    CommonSettings {
        tol: 1e-10,
        ..Default::default()
    }
}

fn solve(qp: &qp_backends::Qp) -> Vec<f64> {
    let mut s = Backend::Clarabel.setup(qp, &settings()).unwrap();
    let sum = s.solve().unwrap();
    assert_eq!(sum.status, Status::Solved);
    s.solution().z.to_vec()
}

#[test]
fn data_driven_mpc_reproduces_model_based_mpc() {
    let model = aircraft();
    let (horizon, past) = (12, 10);
    let id = Dataset::simulate(&model, &sim(1000, 0.0, 11)).unwrap();
    let pred = Predictor::fit(&id, &fit_opts(past, horizon + 1)).unwrap();
    for (warmup, seed) in [(40, 21), (60, 22)] {
        let c = case(&model, horizon, past, warmup, seed);
        let mut dd = DataDrivenMpc::new(&pred, &c.problem).unwrap();
        dd.set_past(&c.u_p, &c.y_p).unwrap();
        let z_dd = solve(dd.qp());

        let mb = mpc_qp::build(&c.problem, Formulation::Condensed).unwrap();
        let z_mb = solve(mb.qp());
        let u_mb: Vec<f64> = mb
            .inputs(&z_mb)
            .unwrap()
            .iter()
            .flat_map(|u| u.iter().cloned().collect::<Vec<_>>())
            .collect();

        let diff = z_dd
            .iter()
            .zip(&u_mb)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let active = u_mb
            .iter()
            .filter(|u| (u.abs() - 0.25).abs() < 1e-7)
            .count();
        let u_dd: Vec<DVector<f64>> = z_dd.chunks(2).map(DVector::from_column_slice).collect();
        let j_dd = dd.qp().objective(&z_dd);
        let j_true = c.problem.cost(&u_dd);
        println!(
            "warmup {warmup}: max |u_dd − u_mb| = {diff:.2e}, {active} of {} inputs at their bound, J_dd = {j_dd:.9}, J(u_dd) = {j_true:.9}, J_mb = {:.9}",
            u_mb.len(),
            mb.qp().objective(&z_mb)
        );
        assert!(
            active > 0 && active < u_mb.len(),
            "the input bounds must be active in part of the horizon"
        );
        assert!(
            diff < 1e-6,
            "data-driven and model-based inputs differ by {diff}"
        );
        assert!(
            (j_dd - j_true).abs() < 1e-6 * j_true.max(1.0),
            "{j_dd} vs {j_true}"
        );
        // the predicted outputs are the model's outputs for the same inputs
        let x = c.problem.rollout(&u_dd);
        let mut yhat = vec![0.0; 4 * (horizon + 1)];
        dd.predict_outputs_into(&z_dd, &mut yhat).unwrap();
        for k in 0..=horizon {
            let y = c.problem.output(&x[k], (k < horizon).then(|| &u_dd[k]));
            for i in 0..4 {
                assert!(
                    (yhat[4 * k + i] - y[i]).abs() < 1e-6 * (1.0 + y[i].abs()),
                    "k {k}, output {i}"
                );
            }
        }
    }
}

#[test]
fn in_place_updates_match_a_fresh_build_and_do_not_allocate() {
    let model = aircraft();
    let (horizon, past) = (8, 8);
    let id = Dataset::simulate(&model, &sim(600, 0.0, 3)).unwrap();
    let pred = Predictor::fit(&id, &fit_opts(past, horizon + 1)).unwrap();
    let c1 = case(&model, horizon, past, 30, 31);
    let c2 = case(&model, horizon, past, 50, 32);
    let mut dd = DataDrivenMpc::new(&pred, &c1.problem).unwrap();
    dd.set_past(&c1.u_p, &c1.y_p).unwrap();
    let mut solver = Backend::Clarabel.setup(dd.qp(), &settings()).unwrap();
    solver.solve().unwrap();

    let r: Vec<f64> = (0..4 * (horizon + 1))
        .map(|i| (i % 4) as f64 * 0.5)
        .collect();
    let before = allocations();
    dd.set_past(&c2.u_p, &c2.y_p).unwrap();
    dd.set_reference(&r).unwrap();
    dd.push_sample(&[0.1, -0.1], &[0.5, 0.2, 0.1, 0.2]).unwrap();
    dd.set_past(&c2.u_p, &c2.y_p).unwrap();
    dd.set_u_prev(c2.problem.u_prev.as_slice()).unwrap();
    assert_eq!(allocations() - before, 0, "the update path allocates");

    let mut fresh_problem = c2.problem.clone();
    fresh_problem.reference = r.chunks(4).map(DVector::from_column_slice).collect();
    let mut fresh = DataDrivenMpc::new(&pred, &fresh_problem).unwrap();
    fresh.set_past(&c2.u_p, &c2.y_p).unwrap();
    assert_eq!(dd.qp(), fresh.qp(), "updated QP equals a fresh one");

    dd.update_solver(solver.as_mut()).unwrap();
    let sum = solver.solve().unwrap();
    assert_eq!(sum.status, Status::Solved);
    let z_fresh = solve(fresh.qp());
    let diff = solver
        .solution()
        .z
        .iter()
        .zip(&z_fresh)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(diff < 1e-7, "{diff}");

    // misuse is an error, not a panic
    assert!(dd.set_past(&[0.0; 3], &c2.y_p).is_err());
    assert!(dd.set_reference(&[f64::NAN; 36]).is_err());
    let mut state = c2.problem.clone();
    state.track = Tracking::State;
    assert!(DataDrivenMpc::new(&pred, &state).is_err());
    let mut long = c2.problem.clone();
    long.horizon = horizon + 3;
    let err = DataDrivenMpc::new(&pred, &long).unwrap_err().to_string();
    assert!(err.contains("horizon + 1"), "{err}");
}
