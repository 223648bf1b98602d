//! Paper §3: without constraints the Riccati sequence equals the optimum of
//! both QP formulations (solved through their KKT systems, so the comparison
//! is at machine precision), for state and output tracking, with references,
//! input references and every terminal term.

mod common;

use common::*;
use mpc_qp::{build, solve_riccati, Formulation, MpcFormulation, MpcProblem, Terminal, Tracking};
use nalgebra::{DMatrix, DVector};

/// Riccati vs condensed KKT vs sparse KKT, plus the costs.
fn three_way(pb: &MpcProblem) {
    let ric = solve_riccati(pb).unwrap();
    assert_eq!(ric.inputs.len(), pb.horizon);
    let j_ric = pb.cost(&ric.inputs);
    assert!(
        rel(ric.cost, j_ric) < 1e-10,
        "V_0(x_0) = {} but J(u*) = {}",
        ric.cost,
        j_ric
    );
    // The closed-loop law reproduces the sequence.
    for k in 0..pb.horizon {
        let u = ric.input(k, &ric.states[k]).unwrap();
        assert!((u - &ric.inputs[k]).amax() < 1e-12);
    }
    for f in Formulation::ALL {
        let mq = build(pb, f).unwrap();
        let z = kkt_solve(mq.qp());
        let u = mq.inputs(&z).unwrap();
        let d = rel_diff(&u, &ric.inputs);
        assert!(d < 1e-9, "{f}: Riccati and QP inputs differ by {d:e}");
        let obj = mq.qp().objective(&z);
        assert!(
            rel(obj, ric.cost) < 1e-9,
            "{f}: QP objective {obj} vs Riccati cost {}",
            ric.cost
        );
        assert!(
            rel(obj, pb.cost(&u)) < 1e-9,
            "{f}: objective {obj} vs J {}",
            pb.cost(&u)
        );
        let x = mq.states(&z).unwrap();
        assert!(rel_diff(&x, &ric.states) < 1e-9, "{f}: states differ");
    }
    // The optimum is a minimum of J: perturbing any input increases the cost.
    for k in [0, pb.horizon - 1] {
        let mut u = ric.inputs.clone();
        u[k][0] += 1e-3;
        assert!(pb.cost(&u) > j_ric);
    }
}

#[test]
fn state_tracking_with_references_and_u_reference() {
    let model = mimo_model(false);
    let mut pb = problem(
        model,
        8,
        Tracking::State,
        Terminal::State { p: psd(3, 3, 2.0) },
    );
    pb.reference = references(5, 3, 1.0);
    pb.u_reference = vec![
        DVector::from_row_slice(&[0.3, -0.1]),
        DVector::from_row_slice(&[0.1, 0.2]),
    ];
    three_way(&pb);
}

#[test]
fn state_tracking_quadrotor_zero_reference() {
    let model = quadrotor_model();
    let pb = problem(
        model,
        20,
        Tracking::State,
        Terminal::State {
            p: DMatrix::identity(3, 3),
        },
    );
    three_way(&pb);
}

#[test]
fn output_tracking_with_feedthrough_and_output_terminal() {
    let mut pb = problem(
        mimo_model(true),
        10,
        Tracking::Output,
        Terminal::Output { p: psd(2, 2, 0.7) },
    );
    pb.reference = references(12, 2, 2.0);
    pb.u_reference = references(3, 2, 0.2);
    three_way(&pb);
}

#[test]
fn output_tracking_quadrotor_state_terminal_in_output_dare_form() {
    // OutputDare: (x_N − x̄)ᵀP(x_N − x̄), x̄ the steady state of r_N; any PSD P.
    let mut pb = problem(
        quadrotor_model(),
        15,
        Tracking::Output,
        Terminal::OutputDare { p: psd(3, 2, 0.1) },
    );
    pb.reference = vec![
        DVector::from_row_slice(&[0.5]),
        DVector::from_row_slice(&[1.0]),
    ];
    three_way(&pb);
    // x̄ is really the steady state for r_N = 1: the terminal term vanishes there.
    let xbar = pb.steady_state(&DVector::from_row_slice(&[1.0]));
    assert!((pb.output(&xbar, None)[0] - 1.0).abs() < 1e-9);
}

#[test]
fn output_dare_with_feedthrough_and_u_reference() {
    let mut pb = problem(
        mimo_model(true),
        6,
        Tracking::Output,
        Terminal::OutputDare { p: psd(3, 3, 0.4) },
    );
    pb.reference = references(7, 2, 1.0);
    pb.u_reference = vec![DVector::from_row_slice(&[-0.2, 0.4])];
    three_way(&pb);
}

#[test]
fn horizon_one() {
    let mut pb = problem(
        mimo_model(true),
        1,
        Tracking::Output,
        Terminal::Output { p: psd(2, 1, 0.2) },
    );
    pb.reference = references(2, 2, 1.0);
    three_way(&pb);
}

#[test]
fn long_horizon_gain_converges_to_a_stabilizing_gain() {
    // With a long horizon the gains converge backwards in time to the
    // stationary LQR gain: consecutive gains differ less and less, K_0
    // nearly solves the DARE, and H_0 stabilizes the plant.
    let pb = problem(
        quadrotor_model(),
        200,
        Tracking::State,
        Terminal::State {
            p: DMatrix::identity(3, 3),
        },
    );
    let ric = solve_riccati(&pb).unwrap();
    let step = |k: usize| (&ric.gains[k] - &ric.gains[k + 1]).amax();
    assert!(
        step(0) < 1e-6 * ric.gains[0].amax(),
        "H_0 − H_1 = {:e}",
        step(0)
    );
    assert!(
        step(0) < 1e-2 * step(100),
        "{:e} vs {:e}",
        step(0),
        step(100)
    );
    let (a, b) = (&pb.model.a, &pb.model.b);
    let k = &ric.cost_to_go[0];
    let s = &pb.r + b.transpose() * k * b;
    let bka = b.transpose() * k * a;
    let dare =
        &pb.q + a.transpose() * k * a - bka.transpose() * s.cholesky().unwrap().solve(&bka) - k;
    assert!(
        dare.amax() < 1e-6 * k.amax(),
        "DARE residual {:e}",
        dare.amax()
    );
    let cl = a + b * &ric.gains[0];
    let rho = cl
        .complex_eigenvalues()
        .iter()
        .map(|e| e.norm())
        .fold(0.0, f64::max);
    assert!(rho < 1.0, "closed-loop spectral radius {rho}");
}

#[test]
fn bad_problems_are_errors_not_panics() {
    let mut pb = problem(
        mimo_model(false),
        4,
        Tracking::State,
        Terminal::State { p: psd(3, 3, 0.0) },
    );
    pb.x0 = DVector::zeros(2);
    assert!(solve_riccati(&pb).is_err());
    let mut pb = problem(
        mimo_model(false),
        4,
        Tracking::State,
        Terminal::State { p: psd(3, 3, 0.0) },
    );
    pb.r = -DMatrix::identity(2, 2);
    assert!(solve_riccati(&pb).is_err());
    let mut pb = problem(
        mimo_model(false),
        0,
        Tracking::State,
        Terminal::State { p: psd(3, 3, 0.0) },
    );
    assert!(solve_riccati(&pb).is_err());
    pb.horizon = 3;
    pb.model.c = None;
    pb.track = Tracking::Output;
    assert!(solve_riccati(&pb).is_err());
}
