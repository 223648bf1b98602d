//! The terminal invariant set (Gilbert & Tan) on the double integrator and
//! the oscillating masses: invariance (for every row i, max H_i(A + BK)x
//! over the set ≤ h_i, by LPs solved by Clarabel called directly),
//! admissibility (every bound holds on the set, by LP), maximality (a point
//! just outside a face leaves the bounds within the determinedness index),
//! and the cases without a set.

use clarabel::algebra::CscMatrix as ClCsc;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use mpc_qp::dare::solve_dare;
use mpc_qp::terminal_set::{
    invariant_set_for_gain, lqr_invariant_set, maximal_invariant_set, InvariantSet,
    InvariantSetOptions, TerminalSetError,
};
use mpc_qp::{build, Controller, Formulation, MpcError, MpcFormulation, MpcProblem, StepOutcome};
use nalgebra::{dmatrix, dvector, DMatrix, DVector};
use qp_backends::{Backend, CommonSettings, Status};

const MASSES: &str = include_str!("../../../tests/data/problems/oscillating_masses_N15.json");

fn double_integrator() -> MpcProblem {
    MpcProblem::from_json_str(DOUBLE_INTEGRATOR).expect("valid problem")
}

fn masses() -> MpcProblem {
    MpcProblem::from_json_str(MASSES).expect("valid problem")
}

/// The problem with `"terminal": {"set": "lqr-invariant"}` added to its document.
fn with_terminal_set(doc: &str) -> MpcProblem {
    let mut v: serde_json::Value = serde_json::from_str(doc).expect("JSON");
    v["terminal"] = serde_json::json!({"set": "lqr-invariant"});
    MpcProblem::from_json(&v).expect("valid problem with a terminal set")
}

const DOUBLE_INTEGRATOR: &str = r#"{
    "format": "mpc-problem/1",
    "model": {"A": [[1, 0.1], [0, 1]], "B": [[0.005], [0.1]]},
    "horizon": 20,
    "cost": {"Q": {"diag": [1, 0.1]}, "R": [[0.1]], "P": "dare"},
    "constraints": {"u_min": [-0.5], "u_max": [0.5], "x_min": [-2, -0.5], "x_max": [2, 0.5]},
    "x0": [1, 0]
}"#;

/// The LQR gain u = Kx from the DARE of (A, B, Q, R) (state tracking).
fn lqr(pb: &MpcProblem) -> DMatrix<f64> {
    solve_dare(&pb.model.a, &pb.model.b, &pb.q, &pb.r, None)
        .expect("stabilizing solution")
        .gain
}

/// max cᵀx s.t. H x ≤ h, by Clarabel called directly (nonnegative cone).
fn lp_max(c: &[f64], h: &DMatrix<f64>, b: &DVector<f64>) -> f64 {
    let (r, n) = h.shape();
    let (mut ri, mut ci, mut vi) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..r {
        for j in 0..n {
            if h[(i, j)] != 0.0 {
                ri.push(i);
                ci.push(j);
                vi.push(h[(i, j)]);
            }
        }
    }
    let a = ClCsc::new_from_triplets(r, n, ri, ci, vi);
    let p = ClCsc::zeros((n, n));
    let q: Vec<f64> = c.iter().map(|v| -v).collect();
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-10)
        .tol_gap_rel(1e-10)
        .tol_feas(1e-10)
        .build()
        .expect("settings");
    let cones = [SupportedConeT::NonnegativeConeT(r)];
    let mut solver = DefaultSolver::new(&p, &q, &a, b.as_slice(), &cones, settings).expect("setup");
    solver.solve();
    assert!(
        matches!(
            solver.solution.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        ),
        "LP status {:?}",
        solver.solution.status
    );
    c.iter().zip(&solver.solution.x).map(|(a, b)| a * b).sum()
}

/// The bounds F x ≤ g of the closed loop u = Kx, written out independently:
/// state rows, then input rows on Kx.
fn bounds(pb: &MpcProblem, k: &DMatrix<f64>) -> (Vec<Vec<f64>>, Vec<f64>) {
    let n = pb.n();
    let c = &pb.constraints;
    let (mut f, mut g) = (Vec::new(), Vec::new());
    for i in 0..n {
        let e: Vec<f64> = (0..n).map(|j| if i == j { 1.0 } else { 0.0 }).collect();
        if let Some(hi) = c.x_max.as_ref().map(|v| v[i]).filter(|v| v.is_finite()) {
            f.push(e.clone());
            g.push(hi);
        }
        if let Some(lo) = c.x_min.as_ref().map(|v| v[i]).filter(|v| v.is_finite()) {
            f.push(e.iter().map(|v| -v).collect());
            g.push(-lo);
        }
    }
    for i in 0..pb.m() {
        let row: Vec<f64> = k.row(i).iter().copied().collect();
        if let Some(hi) = c.u_max.as_ref().map(|v| v[i]).filter(|v| v.is_finite()) {
            f.push(row.clone());
            g.push(hi);
        }
        if let Some(lo) = c.u_min.as_ref().map(|v| v[i]).filter(|v| v.is_finite()) {
            f.push(row.iter().map(|v| -v).collect());
            g.push(-lo);
        }
    }
    (f, g)
}

/// Invariance, admissibility and maximality of `set` for the loop A + BK.
fn check_set(pb: &MpcProblem, set: &InvariantSet, k: &DMatrix<f64>) {
    let a_cl = &pb.model.a + &pb.model.b * k;
    let (h, b) = (&set.matrix, &set.bound);
    assert!(set.rows() > 0);
    assert!(b.iter().all(|v| *v > 0.0), "the origin is interior");
    // invariance: max H_i A_cl x over the set ≤ h_i
    let hac = h * &a_cl;
    let mut worst_inv = f64::NEG_INFINITY;
    for i in 0..set.rows() {
        let row: Vec<f64> = hac.row(i).iter().copied().collect();
        let v = lp_max(&row, h, b) - b[i];
        worst_inv = worst_inv.max(v / b[i].abs().max(1.0));
    }
    assert!(worst_inv <= 1e-7, "invariance violated by {worst_inv:e}");
    // admissibility: every bound holds on the set
    let (f, g) = bounds(pb, k);
    let mut worst_adm = f64::NEG_INFINITY;
    for (row, gi) in f.iter().zip(&g) {
        worst_adm = worst_adm.max((lp_max(row, h, b) - gi) / gi.abs().max(1.0));
    }
    assert!(worst_adm <= 1e-7, "admissibility violated by {worst_adm:e}");
    // maximality: just outside face i, the closed loop leaves the bounds
    // within the determinedness index
    let n = pb.n();
    let t_max = set.determinedness_index;
    for i in 0..set.rows() {
        let x_star = argmax(&h.row(i).iter().copied().collect::<Vec<_>>(), h, b);
        let mut x = DVector::from_fn(n, |j, _| x_star[j] + 1e-5 * h[(i, j)]);
        let mut left = false;
        for _ in 0..=t_max {
            if f.iter().zip(&g).any(|(row, gi)| {
                row.iter().zip(x.iter()).map(|(a, b)| a * b).sum::<f64>() > gi + 1e-9
            }) {
                left = true;
                break;
            }
            x = &a_cl * x;
        }
        assert!(left, "row {i}: a point outside the set stays in the bounds");
    }
}

/// The maximizer of cᵀx over the set.
fn argmax(c: &[f64], h: &DMatrix<f64>, b: &DVector<f64>) -> Vec<f64> {
    let (r, n) = h.shape();
    let (mut ri, mut ci, mut vi) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..r {
        for j in 0..n {
            ri.push(i);
            ci.push(j);
            vi.push(h[(i, j)]);
        }
    }
    let a = ClCsc::new_from_triplets(r, n, ri, ci, vi);
    let q: Vec<f64> = c.iter().map(|v| -v).collect();
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .build()
        .expect("settings");
    let cones = [SupportedConeT::NonnegativeConeT(r)];
    let mut solver = DefaultSolver::new(
        &ClCsc::zeros((n, n)),
        &q,
        &a,
        b.as_slice(),
        &cones,
        settings,
    )
    .expect("setup");
    solver.solve();
    solver.solution.x.clone()
}

#[test]
fn double_integrator_set_is_invariant_admissible_and_maximal() {
    let pb = double_integrator();
    let set = lqr_invariant_set(&pb).expect("set");
    eprintln!(
        "double integrator: {} rows, determinedness index {}",
        set.rows(),
        set.determinedness_index
    );
    check_set(&pb, &set, &lqr(&pb));
}

/// 12 states, 5 inputs, weights over eleven decades (Q from 1.4e-6 to
/// 3.8e5, R from 7.8e-5 to 5.3): the gain's rows are so nearly parallel
/// that Clarabel ends an LP of the iteration at its iteration limit, which
/// was an error ("no invariant set"). An undecided LP now keeps its row.
#[test]
fn an_ill_conditioned_gain_gets_its_set() {
    let pb = MpcProblem::from_json_str(include_str!(
        "../../../tests/data/ill_conditioned/terminal_set_weights_11_decades.json"
    ))
    .expect("valid problem");
    let set = lqr_invariant_set(&pb).expect("set");
    eprintln!(
        "ill-conditioned gain: {} rows, determinedness index {}",
        set.rows(),
        set.determinedness_index
    );
    check_set(&pb, &set, &lqr(&pb));
}

#[test]
fn oscillating_masses_set_is_invariant_admissible_and_maximal() {
    let pb = masses();
    let start = std::time::Instant::now();
    let set = lqr_invariant_set(&pb).expect("set");
    eprintln!(
        "oscillating masses: {} rows, determinedness index {} ({:.2} s)",
        set.rows(),
        set.determinedness_index,
        start.elapsed().as_secs_f64()
    );
    check_set(&pb, &set, &lqr(&pb));
}

/// Runs `steps` closed-loop steps on the nominal model from `x0`; every step
/// must be solved, every plan must end in the set and every state bound must
/// hold. Returns the final state.
fn closed_loop(pb: &MpcProblem, formulation: Formulation, x0: &[f64], steps: usize) -> Vec<f64> {
    let set = pb.terminal_set.as_ref().expect("a terminal set");
    let settings = CommonSettings::default();
    let mut ctrl =
        Controller::new(pb, formulation, Backend::Clarabel, &settings).expect("controller");
    let (n, m) = (pb.n(), pb.m());
    let mut x = DVector::from_column_slice(x0);
    let c = &pb.constraints;
    for k in 0..steps {
        let mut u = vec![0.0; m];
        let report = ctrl.step_into(x.as_slice(), &mut u).expect("step");
        assert_eq!(report.status, Status::Solved, "step {k} from {x0:?}");
        assert_eq!(report.outcome, StepOutcome::Solved);
        let plan = ctrl
            .formulation()
            .states(ctrl.plan_z().expect("plan"))
            .expect("states");
        let viol = set.max_violation(plan[pb.horizon].as_slice());
        assert!(viol <= 1e-6, "step {k}: x_N outside the set by {viol:e}");
        x = &pb.model.a * &x + &pb.model.b * DVector::from_vec(u);
        for i in 0..n {
            let lo = c.x_min.as_ref().map_or(f64::NEG_INFINITY, |v| v[i]);
            let hi = c.x_max.as_ref().map_or(f64::INFINITY, |v| v[i]);
            assert!(
                x[i] >= lo - 1e-6 && x[i] <= hi + 1e-6,
                "step {k}: x[{i}] = {}",
                x[i]
            );
        }
    }
    x.as_slice().to_vec()
}

/// Whether the open-loop QP from x0 is solved (x0 in the feasible region).
fn feasible(pb: &MpcProblem, x0: &[f64]) -> bool {
    let mut mq = build(pb, Formulation::Sparse).expect("builds");
    mq.update_x0(x0).expect("x0");
    let mut s = Backend::Clarabel
        .setup(mq.qp(), &CommonSettings::default())
        .expect("setup");
    s.solve().expect("solve").status == Status::Solved
}

/// Initial states spread over directions, scaled down until feasible.
fn feasible_starts(pb: &MpcProblem, count: usize, scale: f64) -> Vec<Vec<f64>> {
    let n = pb.n();
    (0..count)
        .map(|s| {
            let dir: Vec<f64> = (0..n)
                .map(|i| scale * ((1.7 * (i + 1) as f64 + 2.3 * s as f64).sin()))
                .collect();
            let mut f = 1.0;
            while !feasible(pb, &dir.iter().map(|v| f * v).collect::<Vec<_>>()) {
                f *= 0.8;
                assert!(f > 1e-3, "no feasible start along direction {s}");
            }
            dir.iter().map(|v| f * v).collect()
        })
        .collect()
}

#[test]
fn double_integrator_closed_loop_with_the_terminal_set_stays_feasible_for_200_steps() {
    let pb = with_terminal_set(DOUBLE_INTEGRATOR);
    for formulation in Formulation::ALL {
        for x0 in feasible_starts(&pb, 4, 2.0) {
            let x = closed_loop(&pb, formulation, &x0, 200);
            let norm = x.iter().map(|v| v.abs()).fold(0.0, f64::max);
            assert!(norm < 1e-3, "{formulation} from {x0:?}: x_200 = {x:?}");
        }
    }
}

#[test]
fn oscillating_masses_closed_loop_with_the_terminal_set_stays_feasible_for_200_steps() {
    let pb = with_terminal_set(MASSES);
    // the file's x0 is outside the feasible region with the set: scale it in
    let mut f = 1.0;
    while !feasible(&pb, (&pb.x0 * f).as_slice()) {
        f *= 0.9;
    }
    let mut starts = vec![(&pb.x0 * f).as_slice().to_vec()];
    starts.extend(feasible_starts(&pb, 2, 3.0));
    eprintln!("starts: {starts:?}");
    for formulation in Formulation::ALL {
        for x0 in &starts {
            closed_loop(&pb, formulation, x0, 200);
        }
    }
}

#[test]
fn both_formulations_agree_with_the_terminal_set_active() {
    // A short horizon makes x_N ∈ O∞ bind.
    let mut v: serde_json::Value = serde_json::from_str(DOUBLE_INTEGRATOR).unwrap();
    v["horizon"] = 10.into();
    // P = Q (not the DARE): the plain optimum leaves x_N outside the set
    v["cost"].as_object_mut().unwrap().remove("P");
    v["terminal"] = serde_json::json!({"set": "lqr-invariant"});
    let mut pb = MpcProblem::from_json(&v).expect("valid");
    // the largest feasible start along (1.5, 0.3), to a few per cent
    let mut f = 1.0;
    while !feasible(&pb, &[1.5 * f, 0.3 * f]) {
        f *= 0.97;
    }
    f *= 0.9;
    eprintln!("start {:?}", [1.5 * f, 0.3 * f]);
    pb.x0 = dvector![1.5 * f, 0.3 * f];
    v["x0"] = serde_json::json!([1.5 * f, 0.3 * f]);
    let set = pb.terminal_set.as_ref().unwrap();
    let mut plain = v.clone();
    plain.as_object_mut().unwrap().remove("terminal");
    let free = MpcProblem::from_json(&plain).unwrap();
    let settings = CommonSettings {
        tol: 1e-10,
        ..CommonSettings::default()
    };
    let solve = |pb: &MpcProblem, f: Formulation| {
        let mq = build(pb, f).unwrap();
        let mut s = Backend::Clarabel.setup(mq.qp(), &settings).unwrap();
        assert_eq!(s.solve().unwrap().status, Status::Solved);
        mq.inputs(s.solution().z).unwrap()
    };
    // without the set, x_N leaves it: the rows are active
    let u_free = solve(&free, Formulation::Sparse);
    let x_free = free.rollout(&u_free);
    eprintln!(
        "without the set x_N violates it by {:e}",
        set.max_violation(x_free[10].as_slice())
    );
    assert!(set.max_violation(x_free[10].as_slice()) > 1e-3);
    let us = solve(&pb, Formulation::Sparse);
    let uc = solve(&pb, Formulation::Condensed);
    let diff = us
        .iter()
        .zip(&uc)
        .map(|(a, b)| (a - b).amax())
        .fold(0.0, f64::max);
    assert!(diff < 1e-6, "sparse and condensed differ by {diff:e}");
    let x = pb.rollout(&us);
    assert!(set.max_violation(x[10].as_slice()) <= 1e-7);
    assert!(set.max_violation(x[10].as_slice()) >= -1e-6, "a row binds");
    // updating x0 in place equals a fresh build
    let mut mq = build(&pb, Formulation::Condensed).unwrap();
    mq.update_x0(&[0.2, -0.1]).unwrap();
    let mut fresh_pb = pb.clone();
    fresh_pb.x0 = dvector![0.2, -0.1];
    let fresh = build(&fresh_pb, Formulation::Condensed).unwrap();
    assert_eq!(mq.qp().l(), fresh.qp().l());
    assert_eq!(mq.qp().u(), fresh.qp().u());
}

#[test]
fn a_scalar_loop_has_the_closed_form_set() {
    // x⁺ = a x + b u, u = kx, |x| ≤ 1, |u| ≤ 0.2: O∞ = {|x| ≤ min(1, 0.2/|k|)}.
    let (a, b, k) = (1.2, 1.0, -0.8);
    let f = dmatrix![1.0; -1.0; k; -k];
    let g = dvector![1.0, 1.0, 0.2, 0.2];
    let set = maximal_invariant_set(
        &dmatrix![a + b * k],
        &f,
        &g,
        &InvariantSetOptions::default(),
    )
    .unwrap();
    assert_eq!(set.rows(), 2);
    for i in 0..2 {
        assert!((set.bound[i] / set.matrix[(i, 0)].abs() - 0.25).abs() < 1e-12);
    }
}

#[test]
fn no_set_without_bounds_with_the_origin_outside_or_for_an_unstable_loop() {
    let opts = InvariantSetOptions::default();
    let e = maximal_invariant_set(
        &dmatrix![0.5],
        &DMatrix::zeros(0, 1),
        &DVector::zeros(0),
        &opts,
    );
    assert_eq!(e.unwrap_err(), TerminalSetError::NoConstraints);
    let e = maximal_invariant_set(&dmatrix![0.5], &dmatrix![1.0], &dvector![-1.0], &opts);
    assert!(matches!(e, Err(TerminalSetError::OriginOutside { .. })));
    let e = maximal_invariant_set(&dmatrix![1.5], &dmatrix![1.0], &dvector![1.0], &opts);
    assert!(matches!(e, Err(TerminalSetError::NotStable { .. })));
    // a slow loop needs many steps: the caps say so
    let a = dmatrix![0.99, 0.1; -0.1, 0.99];
    let f = dmatrix![1.0, 0.0; -1.0, 0.0];
    let capped = InvariantSetOptions {
        max_iterations: 3,
        ..opts
    };
    let e = maximal_invariant_set(&a, &f, &dvector![1.0, 1.0], &capped);
    assert!(
        matches!(e, Err(TerminalSetError::IterationCap { iterations: 3, .. })),
        "{e:?}"
    );
    let rows = InvariantSetOptions {
        max_rows: 4,
        ..opts
    };
    let e = maximal_invariant_set(&a, &f, &dvector![1.0, 1.0], &rows);
    assert!(
        matches!(e, Err(TerminalSetError::RowCap { max_rows: 4, .. })),
        "{e:?}"
    );
    // the gain must fit the problem
    let pb = double_integrator();
    let e = invariant_set_for_gain(&pb, &dmatrix![1.0], &opts);
    assert!(matches!(e, Err(TerminalSetError::Invalid(_))));
}

#[test]
fn the_terminal_key_is_checked_and_names_terminal_set() {
    let err = |extra: serde_json::Value, drop_bounds: bool| -> MpcError {
        let mut v: serde_json::Value = serde_json::from_str(DOUBLE_INTEGRATOR).unwrap();
        v["terminal"] = extra;
        if drop_bounds {
            v.as_object_mut().unwrap().remove("constraints");
        }
        MpcProblem::from_json(&v).unwrap_err()
    };
    let e = err(serde_json::json!({"set": "lqr"}), false).to_string();
    assert!(e.starts_with("terminal.set: unknown value \"lqr\""), "{e}");
    let e = err(serde_json::json!({"sets": "lqr-invariant"}), false).to_string();
    assert!(e.starts_with("terminal.sets: unknown key"), "{e}");
    let e = err(serde_json::json!({}), false).to_string();
    assert!(e.starts_with("terminal.set: missing"), "{e}");
    let e = err(serde_json::json!({"set": "lqr-invariant"}), true).to_string();
    assert!(
        e.starts_with("terminal.set: no invariant set")
            && e.contains("no state, input or output bounds"),
        "{e}"
    );
    let e = err(serde_json::json!("lqr-invariant"), false);
    assert!(
        matches!(e, MpcError::Shape { ref key, .. } if key == "terminal"),
        "{e}"
    );
    // the origin outside the bounds
    let mut v: serde_json::Value = serde_json::from_str(DOUBLE_INTEGRATOR).unwrap();
    v["constraints"]["x_min"] = serde_json::json!([0.5, -0.5]);
    v["terminal"] = serde_json::json!({"set": "lqr-invariant"});
    let e = MpcProblem::from_json(&v).unwrap_err().to_string();
    assert!(
        e.contains("constraints.x_min[0]") && e.contains("empty"),
        "{e}"
    );
}

#[test]
fn an_unstable_plant_gets_the_set_in_both_formulations() {
    // ρ(A) > 1: the condensed form is pre-stabilized, its terminal rows in v.
    let doc = r#"{
        "format": "mpc-problem/1",
        "model": {"A": [[1.5, 0.1], [0, 0.95]], "B": [[0.0], [0.1]]},
        "horizon": 8,
        "cost": {"Q": {"diag": [1, 1]}, "R": [[0.1]]},
        "constraints": {"u_min": [-1], "u_max": [1], "x_min": [-1, -1], "x_max": [1, 1]},
        "x0": [0, 0],
        "terminal": {"set": "lqr-invariant"}
    }"#;
    let mut pb = MpcProblem::from_json_str(doc).unwrap();
    let x0 = feasible_starts(&pb, 1, 0.6).remove(0);
    pb.x0 = DVector::from_column_slice(&x0);
    let set = pb.terminal_set.as_ref().unwrap();
    check_set(&pb, set, &lqr(&pb));
    let mpc_qp::MpcQp::Condensed(c) = build(&pb, Formulation::Condensed).unwrap() else {
        unreachable!()
    };
    assert!(c.prestabilizing_gain().is_some());
    let settings = CommonSettings {
        tol: 1e-10,
        ..CommonSettings::default()
    };
    let mut us = Vec::new();
    for f in Formulation::ALL {
        let mq = build(&pb, f).unwrap();
        let mut s = Backend::Clarabel.setup(mq.qp(), &settings).unwrap();
        assert_eq!(s.solve().unwrap().status, Status::Solved);
        let u = mq.inputs(s.solution().z).unwrap();
        let x = mq.states(s.solution().z).unwrap();
        assert!(set.max_violation(x[8].as_slice()) <= 1e-7, "{f}");
        us.push(u);
    }
    let diff = us[0]
        .iter()
        .zip(&us[1])
        .map(|(a, b)| (a - b).amax())
        .fold(0.0, f64::max);
    assert!(diff < 1e-6, "sparse and condensed differ by {diff:e}");
    for formulation in Formulation::ALL {
        closed_loop(&pb, formulation, &x0, 200);
    }
}
