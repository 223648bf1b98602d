//! Bounded work before allocation, in the library: the memory estimate of
//! each formulation against the bytes a real build and a backend's setup
//! hold (a counting allocator that tracks live bytes per thread), the
//! refusal of a problem over the budget before anything is allocated, and
//! the refusal of problems whose predictions or data leave the range of f64.

mod common;

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use common::*;
use counting_alloc::peak_bytes;
use mpc_qp::{
    build, BuildOptions, Controller, ControllerOptions, Formulation, MpcError, MpcFormulation,
    MpcProblem, MpcQp, Terminal, Tracking,
};
use nalgebra::{DMatrix, DVector};
use qp_backends::{Backend, CommonSettings};

fn key(err: &MpcError) -> &str {
    match err {
        MpcError::Invalid { key, .. } | MpcError::TooLarge { key, .. } => key,
        other => panic!("unexpected error {other:?}"),
    }
}

/// The estimate bounds the peak of build + Clarabel setup from above, and
/// not by more than a factor that makes it useless.
#[test]
fn the_estimate_bounds_the_peak_of_build_and_setup() {
    let mut checked = 0;
    for horizon in [5, 40, 160] {
        for pb in [
            constrained(horizon, false),
            constrained(horizon, true),
            problem(
                mimo_model(true),
                horizon,
                Tracking::Output,
                Terminal::Output { p: psd(2, 2, 0.3) },
            ),
        ] {
            for formulation in Formulation::ALL {
                let est = pb.estimated_memory(formulation);
                let (qp, peak) = peak_bytes(|| {
                    let qp = build(&pb, formulation).unwrap();
                    let solver = Backend::Clarabel
                        .setup(qp.qp(), &CommonSettings::default())
                        .unwrap();
                    (qp.qp().n(), qp.qp().m(), solver.qp().n())
                });
                assert_eq!(qp.0 as f64, est.variables, "{formulation} N = {horizon}");
                assert!(qp.1 as f64 <= est.rows, "{formulation} N = {horizon}: rows");
                assert!(
                    peak as f64 <= est.bytes,
                    "{formulation} N = {horizon}: peak {peak} above the estimate {}",
                    est.bytes
                );
                assert!(
                    est.bytes <= 100.0 * peak as f64,
                    "{formulation} N = {horizon}: estimate {} vs peak {peak}",
                    est.bytes
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 18);
}

/// A billion-step horizon is refused by both builders, naming the horizon,
/// having held a few kilobytes at most (validation and the message).
#[test]
fn a_huge_horizon_is_refused_before_allocating() {
    let mut pb = constrained(10, true);
    pb.horizon = 1_000_000_000;
    for formulation in Formulation::ALL {
        let (res, peak) = peak_bytes(|| MpcQp::build(&pb, formulation));
        let err = res.unwrap_err();
        assert!(matches!(err, MpcError::TooLarge { .. }), "{err}");
        assert_eq!(key(&err), "horizon");
        let text = err.to_string();
        assert!(
            text.starts_with("horizon: 1000000000 gives a QP with")
                && text.contains("the limit is 2.0 GiB"),
            "{text}"
        );
        assert!(peak < 64 * 1024, "{peak} bytes held before the refusal");
    }
    // usize::MAX: no overflow anywhere, the same refusal
    pb.horizon = usize::MAX;
    for formulation in Formulation::ALL {
        assert_eq!(key(&build(&pb, formulation).unwrap_err()), "horizon");
    }
}

#[test]
fn the_budget_is_an_option_of_the_builders_and_the_controller() {
    let pb = constrained(30, false);
    let est = pb.estimated_memory(Formulation::Condensed);
    let tight = BuildOptions {
        max_memory: (est.bytes / 2.0) as u64,
    };
    let err = MpcQp::build_with(&pb, Formulation::Condensed, &tight).unwrap_err();
    assert!(matches!(err, MpcError::TooLarge { .. }), "{err}");
    let roomy = BuildOptions {
        max_memory: (est.bytes * 2.0) as u64,
    };
    assert!(MpcQp::build_with(&pb, Formulation::Condensed, &roomy).is_ok());
    let options = ControllerOptions {
        max_memory: tight.max_memory,
        ..ControllerOptions::default()
    };
    let res = Controller::with_options(
        &pb,
        Formulation::Condensed,
        Backend::Clarabel,
        &CommonSettings::default(),
        options,
    );
    assert!(matches!(res, Err(MpcError::TooLarge { .. })));
    // one step (N = 1) too large names the model instead
    let mut one = pb.clone();
    one.horizon = 1;
    let err = one.check_memory(Formulation::Sparse, 1000).unwrap_err();
    assert_eq!(key(&err), "model.A");
}

fn double_integrator(horizon: usize) -> MpcProblem {
    let text = format!(
        r#"{{"format": "mpc-problem/1",
        "model": {{"A": [[1, 0.1], [0, 1]], "B": [[0.005], [0.1]]}},
        "horizon": {horizon}, "cost": {{"Q": {{"diag": [1, 1]}}, "R": [[0.1]]}},
        "constraints": {{"u_min": [-1], "u_max": [1]}}, "x0": [1, 0]}}"#
    );
    MpcProblem::from_json_str(&text).unwrap()
}

#[test]
fn predictions_that_lose_every_digit_are_refused_naming_the_cause() {
    // an unstable continuous model with a long sample time: one step grows by e^40
    let text = r#"{"format": "mpc-problem/1",
        "model": {"time": "continuous", "sample_time": 5, "A": [[8, 0], [0, -1]], "B": [[1], [1]]},
        "horizon": 10, "cost": {"Q": {"diag": [1, 1]}, "R": [[1]]}, "x0": [1, 0]}"#;
    let pb = MpcProblem::from_json_str(text).unwrap();
    for formulation in Formulation::ALL {
        let err = build(&pb, formulation).unwrap_err();
        assert_eq!(key(&err), "model.sample_time", "{err}");
        assert!(err.to_string().contains("no correct digit"), "{err}");
    }
    // A mild instability (×1.5 per step) over a long horizon, controllable:
    // the sparse form never forms A^k and the condensed form pre-stabilizes,
    // so both build (their optima are compared in tests/unstable.rs).
    let mut pb = double_integrator(200);
    pb.model.a = DMatrix::from_row_slice(2, 2, &[1.5, 0.1, 0.0, 0.9]);
    for formulation in Formulation::ALL {
        build(&pb, formulation).unwrap();
        pb.check_numerical_range(formulation).unwrap();
    }
    // The unstable mode out of reach of the input (B = [0; 1] and A upper
    // triangular: x₁ is not controllable): nothing stabilizes the condensed
    // predictions, which grow by 1.5^k and pass 1/ε = 4.5e15 near k = 89;
    // the sparse form stays well-posed (its states are large, not lost).
    pb.model.a = DMatrix::from_row_slice(2, 2, &[1.5, 0.0, 0.0, 0.9]);
    pb.model.b = DMatrix::from_row_slice(2, 1, &[0.0, 0.1]);
    let err = build(&pb, Formulation::Condensed).unwrap_err();
    assert_eq!(key(&err), "horizon", "{err}");
    assert_eq!(
        pb.check_numerical_range(Formulation::Condensed)
            .unwrap_err()
            .to_string(),
        err.to_string()
    );
    let text = err.to_string();
    let k: usize = text
        .split("by step k = ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!((85..=95).contains(&k) && text.contains("N = 200"), "{text}");
    build(&pb, Formulation::Sparse).unwrap();
    // the same model over 50 steps (growth 6e8) is fine in both forms
    pb.horizon = 50;
    build(&pb, Formulation::Sparse).unwrap();
    build(&pb, Formulation::Condensed).unwrap();
}

#[test]
fn data_that_would_overflow_the_qp_name_their_key() {
    let base = double_integrator(20);
    let mut pb = base.clone();
    pb.q = DMatrix::from_diagonal(&DVector::from_row_slice(&[1e299, 1e299]));
    pb.terminal = Terminal::State { p: pb.q.clone() };
    assert_eq!(
        key(&build(&pb, Formulation::Condensed).unwrap_err()),
        "cost.Q"
    );
    let mut pb = base.clone();
    pb.x0 = DVector::from_row_slice(&[1e200, 0.0]);
    assert_eq!(key(&build(&pb, Formulation::Sparse).unwrap_err()), "x0");
    let mut pb = base.clone();
    pb.reference = vec![DVector::from_row_slice(&[1e250, 0.0])];
    assert_eq!(
        key(&build(&pb, Formulation::Condensed).unwrap_err()),
        "reference"
    );
    // large but representable data pass
    let mut pb = base.clone();
    pb.x0 = DVector::from_row_slice(&[1e50, 0.0]);
    build(&pb, Formulation::Condensed).unwrap();
    let mut pb = base;
    pb.q = DMatrix::from_diagonal(&DVector::from_row_slice(&[1e290, 1e290]));
    pb.terminal = Terminal::State { p: pb.q.clone() };
    build(&pb, Formulation::Condensed).unwrap();
}
