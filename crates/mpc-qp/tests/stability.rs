//! §4 stability analysis: the Lyapunov certificate and the (29)/(31) checks for the LQR gain and
//! for user gains, the MPC-vs-LQR gain check (against an independent condensed least-squares
//! MPC solve), the serialized `mpc-stability/1` document and the error cases.

use mpc_qp::dare::solve_dare;
use mpc_qp::stability::{
    analyze, finite_horizon_first_gain, solve_discrete_lyapunov, stability_report, StabilityReport,
};
use mpc_qp::{Constraints, Model, MpcError, MpcProblem, Terminal, Tracking};
use nalgebra::{dmatrix, DMatrix, DVector};

// ---------------------------------------------------------------- models (copied data)

/// Zero-order hold: exp([[A, B], [0, 0]]·Ts) = [[A_d, B_d], [0, I]].
fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, ts: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (a.nrows(), b.ncols());
    let mut blk = DMatrix::zeros(n + m, n + m);
    blk.view_mut((0, 0), (n, n)).copy_from(a);
    blk.view_mut((0, n), (n, m)).copy_from(b);
    let e = (blk * ts).exp();
    (
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    )
}

fn double_integrator() -> (DMatrix<f64>, DMatrix<f64>) {
    (dmatrix![1.0, 0.2; 0.0, 1.0], dmatrix![0.02; 0.2])
}

fn quadrotor() -> (DMatrix<f64>, DMatrix<f64>) {
    let a = dmatrix![-3.3978, 0.0227, 0.0972; 0.0, 0.0, 1.0; -1.0041, 0.0, -2.2879];
    let b = dmatrix![0.7683; 0.0; -5.9902];
    zoh(&a, &b, 0.05)
}

/// shared/problems/aircraft_ts005_input_bounds.json (continuous, Ts = 0.05).
fn aircraft() -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let a = DMatrix::from_row_slice(
        7,
        7,
        &[
            -0.322, 0.064, 0.0364, -0.9917, 0.0003, 0.0008, 0.0, //
            0.0, 0.0, 1.0, 0.0037, 0.0, 0.0, 0.0, //
            -30.64, 0.0, -3.678, 0.0046, -0.7333, 0.1315, 0.0, //
            8.5396, 0.0, -0.025, -0.476, -0.0319, -0.062, 0.0, //
            0.0, 0.0, 0.0, 0.0, -20.2, 0.0, 0.0, //
            0.0, 0.0, 0.0, 0.0, 0.0, -20.2, 0.0, //
            0.0, 0.0, 0.0, 57.29, 0.0, 0.0, 0.0,
        ],
    );
    let mut b = DMatrix::zeros(7, 2);
    b[(4, 0)] = 20.2;
    b[(5, 1)] = 20.2;
    let (ad, bd) = zoh(&a, &b, 0.05);
    let q = DMatrix::from_diagonal(&nalgebra::dvector![20.0, 10.0, 1.0, 20.0, 0.0, 0.0, 0.01]);
    let r = DMatrix::from_diagonal(&nalgebra::dvector![0.01, 0.01]);
    (ad, bd, q, r)
}

/// shared/problems/oscillating_masses_N15.json (continuous, Ts = 0.5).
fn oscillating_masses() -> (DMatrix<f64>, DMatrix<f64>) {
    let mut a = DMatrix::zeros(12, 12);
    for i in 0..6 {
        a[(i, 6 + i)] = 1.0;
        a[(6 + i, i)] = -2.0;
        if i > 0 {
            a[(6 + i, i - 1)] = 1.0;
        }
        if i < 5 {
            a[(6 + i, i + 1)] = 1.0;
        }
    }
    let mut b = DMatrix::zeros(12, 3);
    b[(6, 0)] = 1.0;
    b[(7, 0)] = -1.0;
    b[(8, 1)] = 1.0;
    b[(9, 2)] = 1.0;
    b[(10, 1)] = -1.0;
    b[(11, 2)] = -1.0;
    zoh(&a, &b, 0.5)
}

fn problem(
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    horizon: usize,
) -> MpcProblem {
    let (n, m) = (a.nrows(), b.ncols());
    let p = solve_dare(&a, &b, &q, &r, None).expect("solvable").p;
    MpcProblem {
        name: "stability-test".into(),
        model: Model {
            a,
            b,
            c: None,
            d: None,
            sample_time: None,
        },
        horizon,
        track: Tracking::State,
        q,
        r,
        terminal: Terminal::State { p },
        constraints: Constraints::default(),
        x0: DVector::zeros(n),
        u_prev: DVector::zeros(m),
        reference: Vec::new(),
        u_reference: Vec::new(),
        terminal_set: None,
        offset_free: None,
        move_blocking: None,
    }
}

fn min_eig(m: &DMatrix<f64>) -> f64 {
    let s = (m + m.transpose()) * 0.5;
    s.symmetric_eigenvalues()
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
}

/// Checks the report of the LQR gain: stable, the Lyapunov equation solved, K = P (for the
/// optimal gain the cost-to-go is the DARE solution), K ≻ 0, (29) = −Q̄ and (31) ≼ 0.
fn check_lqr_report(
    name: &str,
    rep: &StabilityReport,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) {
    let p = rep.dare_p.as_ref().expect("DARE solution");
    let h = rep.lqr_gain.as_ref().expect("LQR gain");
    let k = rep.lyapunov_k.as_ref().expect("Lyapunov solution");
    let acl = a + b * h;
    let eq_res = (acl.transpose() * k * &acl - k + q + h.transpose() * r * h).norm() / k.norm();
    let k_vs_p = (k - p).amax() / p.amax();
    let lmin = rep.lyapunov_min_eigenvalue.unwrap();
    let res29 = rep.lyapunov_residual.unwrap();
    let lmi = rep.lmi_max_eigenvalue.unwrap();
    eprintln!(
        "{name}: ρ = {:.6}, Lyapunov equation residual {eq_res:.2e}, |K − P|/|P| = {k_vs_p:.2e}, \
         λmin(K) = {lmin:.3e}, λmax(29) = {res29:.3e}, λmax(31) = {lmi:.3e}, mpc-vs-lqr {:.2e}",
        rep.spectral_radius,
        rep.mpc_gain_matches_lqr.unwrap()
    );
    assert!(rep.stable && rep.spectral_radius < 1.0);
    assert_eq!(rep.closed_loop_eigenvalues.len(), a.nrows());
    assert!(
        eq_res <= 1e-12,
        "{name}: Lyapunov equation residual {eq_res:e}"
    );
    assert!(k_vs_p <= 1e-9, "{name}: K differs from P by {k_vs_p:e}");
    assert!(lmin > 0.0, "{name}: K is not positive definite");
    // (29) is −Q for the Lyapunov K: its largest eigenvalue is −λmin(Q).
    let expect29 = -min_eig(q);
    assert!(
        (res29 - expect29).abs() <= 1e-10 * k.amax(),
        "{name}: λmax(29) = {res29:e}, expected {expect29:e}"
    );
    assert!(res29 <= 1e-10 * k.amax());
    assert!(
        lmi <= 1e-10 * k.amax(),
        "{name}: the LMI (31) fails: {lmi:e}"
    );
    assert!(rep.mpc_gain_matches_lqr.unwrap() <= 1e-9);
}

#[test]
fn lqr_gain_is_certified_on_the_sample_models() {
    let (a, b) = double_integrator();
    let (q, r) = (DMatrix::identity(2, 2), dmatrix![0.1]);
    let rep = analyze(&a, &b, &q, &r, None, None, 20).unwrap();
    check_lqr_report("double integrator", &rep, &a, &b, &q, &r);
    // Q ≻ 0: the LMI holds strictly.
    assert!(rep.lmi_max_eigenvalue.unwrap() < 0.0);

    let (a, b) = quadrotor();
    let (q, r) = (DMatrix::identity(3, 3), dmatrix![0.1]);
    let rep = analyze(&a, &b, &q, &r, None, None, 30).unwrap();
    check_lqr_report("quadrotor", &rep, &a, &b, &q, &r);

    let (a, b, q, r) = aircraft();
    let rep = analyze(&a, &b, &q, &r, None, None, 20).unwrap();
    check_lqr_report("aircraft", &rep, &a, &b, &q, &r);

    let (a, b) = oscillating_masses();
    let (q, r) = (DMatrix::identity(12, 12), DMatrix::identity(3, 3));
    let rep = analyze(&a, &b, &q, &r, None, None, 15).unwrap();
    check_lqr_report("oscillating masses", &rep, &a, &b, &q, &r);
}

/// The unconstrained MPC first-step gain from the condensed least-squares problem: with
/// X = Φx₀ + ΓU, J = XᵀQ̃X + UᵀR̃U (Q̃ = diag(Q, …, Q, P)), U* = −(ΓᵀQ̃Γ + R̃)⁻¹ΓᵀQ̃Φ x₀;
/// the first m rows of that matrix are the MPC gain. Independent of the Riccati recursion.
fn condensed_mpc_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
    nh: usize,
) -> DMatrix<f64> {
    let (n, m) = (a.nrows(), b.ncols());
    let mut phi = DMatrix::zeros(n * nh, n);
    let mut gamma = DMatrix::zeros(n * nh, m * nh);
    let mut apow = DMatrix::identity(n, n);
    let mut powers = vec![DMatrix::identity(n, n)];
    for k in 0..nh {
        apow = a * &apow;
        phi.view_mut((n * k, 0), (n, n)).copy_from(&apow);
        powers.push(apow.clone());
    }
    for k in 0..nh {
        // x_{k+1} = Σ_{j ≤ k} A^{k−j} B u_j
        for j in 0..=k {
            gamma
                .view_mut((n * k, m * j), (n, m))
                .copy_from(&(&powers[k - j] * b));
        }
    }
    let mut qt = DMatrix::zeros(n * nh, n * nh);
    let mut rt = DMatrix::zeros(m * nh, m * nh);
    for k in 0..nh {
        let w = if k + 1 == nh { p } else { q };
        qt.view_mut((n * k, n * k), (n, n)).copy_from(w);
        rt.view_mut((m * k, m * k), (m, m)).copy_from(r);
    }
    let hess = gamma.transpose() * &qt * &gamma + rt;
    let lin = gamma.transpose() * &qt * &phi;
    let full = -hess.cholesky().expect("Hessian PD").solve(&lin);
    full.rows(0, m).into_owned()
}

#[test]
fn mpc_with_dare_terminal_weight_reproduces_the_lqr_gain() {
    for (name, (a, b), q, r, nh) in [
        (
            "double integrator",
            double_integrator(),
            DMatrix::identity(2, 2),
            dmatrix![0.1],
            20,
        ),
        (
            "quadrotor",
            quadrotor(),
            DMatrix::identity(3, 3),
            dmatrix![0.1],
            30,
        ),
    ] {
        let prob = problem(a.clone(), b.clone(), q.clone(), r.clone(), nh);
        let rep = stability_report(&prob, None).unwrap();
        let diff = rep.mpc_gain_matches_lqr.unwrap();
        let lqr = rep.lqr_gain.clone().unwrap();
        // Independent: the condensed unconstrained MPC with the same terminal weight.
        let p = rep.dare_p.clone().unwrap();
        let h_qp = condensed_mpc_gain(&a, &b, &q, &r, &p, nh);
        let diff_qp = (&h_qp - &lqr).amax() / lqr.amax();
        eprintln!(
            "{name}: recursion vs LQR {diff:.2e}, condensed MPC vs LQR {diff_qp:.2e} (relative)"
        );
        assert!(diff <= 1e-9, "{name}: {diff:e}");
        assert!(diff_qp <= 1e-9, "{name}: {diff_qp:e}");
        // The check has teeth: with terminal weight Q instead, a short horizon gives another gain.
        let h_q = finite_horizon_first_gain(&a, &b, &q, &r, None, &q, 2).unwrap();
        let h_q_qp = condensed_mpc_gain(&a, &b, &q, &r, &q, 2);
        assert!((&h_q - &h_q_qp).amax() <= 1e-10 * h_q.amax());
        assert!((&h_q - &lqr).amax() > 1e-3 * lqr.amax());
    }
}

#[test]
fn output_tracking_uses_the_cross_term_form() {
    let (a, b) = quadrotor();
    let c = dmatrix![3.0, -2.0, 1.0];
    let d = dmatrix![0.5];
    let qy = dmatrix![10.0];
    let r = dmatrix![0.1];
    let q_state = c.transpose() * &qy * &c;
    let r_input = &r + d.transpose() * &qy * &d;
    let s = c.transpose() * &qy * &d;
    let dare = solve_dare(&a, &b, &q_state, &r_input, Some(&s)).unwrap();
    let mut prob = problem(
        a.clone(),
        b.clone(),
        DMatrix::identity(3, 3),
        dmatrix![0.1],
        25,
    );
    prob.model.c = Some(c);
    prob.model.d = Some(d);
    prob.track = Tracking::Output;
    prob.q = qy;
    prob.r = r;
    prob.terminal = Terminal::OutputDare { p: dare.p.clone() };
    let rep = stability_report(&prob, None).unwrap();
    let p = rep.dare_p.as_ref().unwrap();
    assert!((p - &dare.p).amax() <= 1e-12 * dare.p.amax());
    let k = rep.lyapunov_k.as_ref().unwrap();
    let h = rep.lqr_gain.as_ref().unwrap();
    // Lyapunov with the cross term: A_clᵀKA_cl − K = −(Q + SH + HᵀSᵀ + HᵀRH), and K = P.
    let acl = &a + &b * h;
    let w = &q_state + &s * h + h.transpose() * s.transpose() + h.transpose() * &r_input * h;
    let eq_res = (acl.transpose() * k * &acl - k + w).norm() / k.norm();
    assert!(eq_res <= 1e-12, "{eq_res:e}");
    assert!((k - p).amax() <= 1e-9 * p.amax());
    // (29) in the completed-square form is −Q̄, Q̄ = Q − SR⁻¹Sᵀ (rank one here: λmax(29) ≈ 0).
    let qbar = &q_state - &s * r_input.clone().try_inverse().unwrap() * s.transpose();
    let res29 = rep.lyapunov_residual.unwrap();
    assert!(
        (res29 + min_eig(&qbar)).abs() <= 1e-10 * k.amax(),
        "{res29:e}"
    );
    assert!(rep.lmi_max_eigenvalue.unwrap() <= 1e-10 * k.amax());
    assert!(rep.mpc_gain_matches_lqr.unwrap() <= 1e-9);
    assert!(rep.lyapunov_min_eigenvalue.unwrap() > 0.0);
}

#[test]
fn a_stabilizing_user_gain_costs_more_than_lqr() {
    let (a, b) = double_integrator();
    let (q, r) = (DMatrix::identity(2, 2), dmatrix![0.1]);
    // A stabilizing but suboptimal gain: the LQR gain of other weights.
    let other = solve_dare(&a, &b, &dmatrix![10.0, 0.0; 0.0, 0.1], &dmatrix![1.0], None)
        .unwrap()
        .gain;
    let rep = analyze(&a, &b, &q, &r, None, Some(&other), 10).unwrap();
    assert!(rep.stable);
    let k = rep.lyapunov_k.as_ref().unwrap();
    let p = rep.dare_p.as_ref().unwrap();
    // The cost-to-go of any stabilizing gain dominates the optimal one: K − P ⪰ 0, ≠ 0.
    assert!(min_eig(&(k - p)) >= -1e-10 * p.amax());
    assert!((k - p).amax() > 1e-3 * p.amax());
    assert!(rep.lyapunov_min_eigenvalue.unwrap() > 0.0);
    assert!(rep.lyapunov_residual.unwrap() <= 0.0);
    assert!(rep.lmi_max_eigenvalue.unwrap() < 0.0);
    // The eigenvalues reported are those of A + BH for the user's gain.
    let acl = &a + &b * &other;
    let (tr, det) = (acl.trace(), acl.determinant());
    let (l0, l1) = (
        rep.closed_loop_eigenvalues[0],
        rep.closed_loop_eigenvalues[1],
    );
    assert!((l0[0] + l1[0] - tr).abs() < 1e-12 && (l0[1] + l1[1]).abs() < 1e-12);
    let prod_re = l0[0] * l1[0] - l0[1] * l1[1];
    assert!((prod_re - det).abs() < 1e-12);
}

#[test]
fn destabilizing_gain_gives_an_indefinite_k_for_small_n() {
    // For n ≤ 15 the Kronecker solve returns the unique K of the unstable loop: it is not PD,
    // and (31) fails.
    let (a, b) = double_integrator();
    let (q, r) = (DMatrix::identity(2, 2), dmatrix![0.1]);
    let bad = dmatrix![5.0, 5.0];
    let rep = analyze(&a, &b, &q, &r, None, Some(&bad), 10).unwrap();
    assert!(!rep.stable && rep.spectral_radius > 1.0);
    let k = rep
        .lyapunov_k
        .as_ref()
        .expect("the Kronecker system is regular here");
    assert!(
        rep.lyapunov_min_eigenvalue.unwrap() < 0.0,
        "K must not be PD for an unstable loop"
    );
    let acl = &a + &b * &bad;
    let w = &q + bad.transpose() * &r * &bad;
    assert!((acl.transpose() * k * &acl - k + w).norm() <= 1e-12 * k.norm());
    assert!(rep.lmi_max_eigenvalue.unwrap() > 0.0);
    // The DARE part is still reported.
    assert!(rep.dare_p.is_some() && rep.mpc_gain_matches_lqr.unwrap() <= 1e-9);
}

#[test]
fn destabilizing_gain_reports_no_pd_solution_for_large_n() {
    // n = 16 > 15: the doubling iteration only converges for a stable loop, so an unstable one
    // reports no (positive definite) solution: lyapunov_K = null.
    let n = 16;
    let mut a = DMatrix::zeros(n, n);
    for i in 0..n {
        a[(i, i)] = 0.5 + 0.04 * i as f64; // 0.5 … 1.1: one unstable mode
        if i + 1 < n {
            a[(i, i + 1)] = 0.1;
        }
    }
    let b = DMatrix::from_fn(n, 1, |i, _| 1.0 / (1.0 + i as f64));
    let q = DMatrix::identity(n, n);
    let r = dmatrix![1.0];
    let zero = DMatrix::zeros(1, n);
    let rep = analyze(&a, &b, &q, &r, None, Some(&zero), 5).unwrap();
    assert!(!rep.stable && (rep.spectral_radius - 1.1).abs() < 1e-9);
    assert!(rep.lyapunov_k.is_none() && rep.lyapunov_min_eigenvalue.is_none());
    assert!(rep.lyapunov_residual.is_none() && rep.lmi_max_eigenvalue.is_none());
    // The LQR gain of the same system is certified by the doubling solve.
    let rep = analyze(&a, &b, &q, &r, None, None, 5).unwrap();
    check_lqr_report("16-state chain", &rep, &a, &b, &q, &r);
}

#[test]
fn lyapunov_solvers_agree_on_the_boundary_sizes() {
    // n = 15 (Kronecker) and a direct check of the equation; n = 16 (doubling), the same.
    for n in [15usize, 16] {
        let f = DMatrix::from_fn(n, n, |i, j| ((i * 7 + j * 3) % 11) as f64 / 11.0 - 0.45);
        let rho = mpc_qp::stability::spectral_radius(&f).unwrap();
        let f = f * (0.9 / rho);
        let w = DMatrix::from_fn(n, n, |i, j| {
            if i == j {
                2.0
            } else {
                0.1 / (1.0 + (i + j) as f64)
            }
        });
        let x = solve_discrete_lyapunov(&f, &w).unwrap();
        let res = (f.transpose() * &x * &f - &x + &w).norm() / x.norm();
        assert!(res <= 1e-13, "n = {n}: residual {res:e}");
        assert!(min_eig(&x) > 0.0);
    }
    // Mismatched shapes and non-finite data give None, not a panic.
    assert!(solve_discrete_lyapunov(&DMatrix::identity(2, 2), &DMatrix::identity(3, 3)).is_none());
    assert!(solve_discrete_lyapunov(&dmatrix![f64::NAN], &dmatrix![1.0]).is_none());
    // λᵢλⱼ = 1 (F = I): the Kronecker system is singular.
    assert!(solve_discrete_lyapunov(&DMatrix::identity(2, 2), &DMatrix::identity(2, 2)).is_none());
}

#[test]
fn closed_loop_eigenvalues_of_a_damped_rotation() {
    let t = std::f64::consts::PI / 6.0;
    let a = dmatrix![t.cos(), -t.sin(); t.sin(), t.cos()] * 0.9;
    let b = dmatrix![0.0; 1.0];
    let rep = analyze(
        &a,
        &b,
        &DMatrix::identity(2, 2),
        &dmatrix![1.0],
        None,
        Some(&DMatrix::zeros(1, 2)),
        3,
    )
    .unwrap();
    let ev = &rep.closed_loop_eigenvalues;
    assert!((ev[0][0] - 0.9 * t.cos()).abs() < 1e-14 && (ev[0][1] - 0.9 * t.sin()).abs() < 1e-14);
    assert!((ev[1][0] - 0.9 * t.cos()).abs() < 1e-14 && (ev[1][1] + 0.9 * t.sin()).abs() < 1e-14);
    assert!((rep.spectral_radius - 0.9).abs() < 1e-14 && rep.stable);
    // K = Σ (Aᵏ)ᵀAᵏ = I/(1 − 0.81) for a scaled rotation.
    let k = rep.lyapunov_k.unwrap();
    assert!((k - DMatrix::identity(2, 2) / 0.19).amax() < 1e-12);
}

#[test]
fn report_serializes_as_mpc_stability_1() {
    let (a, b) = double_integrator();
    let rep = analyze(
        &a,
        &b,
        &DMatrix::identity(2, 2),
        &dmatrix![0.1],
        None,
        None,
        20,
    )
    .unwrap();
    let json = serde_json::to_value(&rep).unwrap();
    let obj = json.as_object().unwrap();
    let mut keys: Vec<&str> = obj.keys().map(String::as_str).collect();
    keys.sort_unstable();
    assert_eq!(
        keys,
        [
            "closed_loop_eigenvalues",
            "dare_P",
            "format",
            "lmi_max_eigenvalue",
            "lqr_gain",
            "lyapunov_K",
            "lyapunov_min_eigenvalue",
            "lyapunov_residual",
            "mpc_gain_matches_lqr",
            "spectral_radius",
            "stable",
            "terminal_set",
            "terminal_set_reason",
        ]
    );
    assert_eq!(json["format"], "mpc-stability/1");
    // analyze has no bounds: no terminal set, and the reason says so
    assert!(json["terminal_set"].is_null());
    assert!(json["terminal_set_reason"]
        .as_str()
        .unwrap()
        .contains("no state, input or output bounds"));
    let p = rep.dare_p.as_ref().unwrap();
    // Row-major nested arrays: dare_P[i][j] = P(i, j); lqr_gain is 1×2.
    assert_eq!(json["dare_P"][0][1].as_f64().unwrap(), p[(0, 1)]);
    assert_eq!(json["dare_P"][1][0].as_f64().unwrap(), p[(1, 0)]);
    assert_eq!(json["lqr_gain"].as_array().unwrap().len(), 1);
    assert_eq!(json["lqr_gain"][0].as_array().unwrap().len(), 2);
    assert_eq!(
        json["lqr_gain"][0][1].as_f64().unwrap(),
        rep.lqr_gain.as_ref().unwrap()[(0, 1)]
    );
    assert_eq!(json["closed_loop_eigenvalues"].as_array().unwrap().len(), 2);
    assert_eq!(
        json["closed_loop_eigenvalues"][0].as_array().unwrap().len(),
        2
    );
    assert_eq!(json["stable"], true);
    // A user gain on an unstabilizable system: no DARE, nulls in the document.
    let rep = analyze(
        &dmatrix![2.0, 0.0; 0.0, 0.5],
        &dmatrix![0.0; 1.0],
        &DMatrix::identity(2, 2),
        &dmatrix![1.0],
        None,
        Some(&dmatrix![0.0, 0.3]),
        5,
    )
    .unwrap();
    let json = serde_json::to_value(&rep).unwrap();
    assert!(
        json["dare_P"].is_null()
            && json["lqr_gain"].is_null()
            && json["mpc_gain_matches_lqr"].is_null()
    );
    assert_eq!(json["stable"], false);
    assert!((rep.spectral_radius - 2.0).abs() < 1e-14);
}

#[test]
fn bad_input_gives_errors() {
    let (a, b) = double_integrator();
    let (q, r) = (DMatrix::identity(2, 2), dmatrix![0.1]);
    match analyze(&a, &b, &q, &r, None, Some(&dmatrix![1.0, 2.0, 3.0]), 5) {
        Err(MpcError::Shape { key, .. }) => assert_eq!(key, "gain"),
        other => panic!("expected a shape error for the gain, got {other:?}"),
    }
    match analyze(&a, &b, &q, &r, None, Some(&dmatrix![f64::NAN, 0.0]), 5) {
        Err(MpcError::Invalid { key, .. }) => assert_eq!(key, "gain"),
        other => panic!("expected an invalid gain, got {other:?}"),
    }
    match analyze(&a, &b, &q, &dmatrix![-1.0], None, None, 5) {
        Err(MpcError::Invalid { reason, .. }) => assert!(reason.contains("R"), "{reason}"),
        other => panic!("expected an invalid R, got {other:?}"),
    }
    assert!(matches!(
        analyze(&a, &b, &q, &r, None, None, 0),
        Err(MpcError::Invalid { .. })
    ));
    // No gain and no stabilizing DARE solution: an error that says why.
    match analyze(
        &dmatrix![2.0, 0.0; 0.0, 0.5],
        &dmatrix![0.0; 1.0],
        &q,
        &dmatrix![1.0],
        None,
        None,
        5,
    ) {
        Err(MpcError::NoStabilizingSolution { reason, .. }) => {
            assert!(reason.contains("not stabilizable"), "{reason}")
        }
        other => panic!("expected NoStabilizingSolution, got {other:?}"),
    }
    let t = std::f64::consts::PI / 6.0;
    let rot = dmatrix![t.cos(), -t.sin(); t.sin(), t.cos()];
    match analyze(
        &rot,
        &dmatrix![0.0; 1.0],
        &DMatrix::zeros(2, 2),
        &dmatrix![1.0],
        None,
        None,
        5,
    ) {
        Err(MpcError::NoStabilizingSolution { reason, .. }) => {
            assert!(reason.contains("unit circle"), "{reason}")
        }
        other => panic!("expected NoStabilizingSolution, got {other:?}"),
    }
}
