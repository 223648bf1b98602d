//! Open-loop-unstable plants: the condensed formulation is pre-stabilized
//! (u = Hx + v) and both formulations give the exact MPC law at every exact
//! backend's default settings.
//!
//! References: the Riccati recursion (unconstrained problems), and the
//! sparse formulation solved by Clarabel at tolerance 1e-12 (constrained
//! ones), each independent of the condensed builder.

use mpc_qp::{build, solve_riccati, Formulation, MpcFormulation, MpcProblem};
use nalgebra::{DMatrix, DVector};
use qp_backends::{Backend, CommonSettings, Status};

/// The exact backends (those that report a solution, not a budget iterate).
fn exact_backends() -> Vec<Backend> {
    Backend::built()
        .into_iter()
        .filter(|b| !b.capabilities().budget_iterate_usable && *b != Backend::Osqp)
        .collect()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1.0)
}

/// A discrete unconstrained state-tracking problem.
fn unconstrained(a: DMatrix<f64>, b: DMatrix<f64>, horizon: usize, x0: Vec<f64>) -> MpcProblem {
    let (n, m) = (a.nrows(), b.ncols());
    let json = serde_json::json!({
        "format": "mpc-problem/1",
        "name": "unstable",
        "model": {
            "A": (0..n).map(|i| (0..n).map(|j| a[(i, j)]).collect::<Vec<_>>()).collect::<Vec<_>>(),
            "B": (0..n).map(|i| (0..m).map(|j| b[(i, j)]).collect::<Vec<_>>()).collect::<Vec<_>>(),
        },
        "horizon": horizon,
        "cost": {"Q": {"diag": vec![1.0; n]}, "R": {"diag": vec![1.0; m]}},
        "x0": x0,
    });
    MpcProblem::from_json(&json).expect("a valid problem")
}

/// A seeded matrix with entries in [−1, 1).
fn seeded(rows: usize, cols: usize, seed: u64) -> DMatrix<f64> {
    let mut s = seed;
    DMatrix::from_fn(rows, cols, |_, _| {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        2.0 * ((s >> 11) as f64 / (1u64 << 53) as f64) - 1.0
    })
}

/// `seeded` scaled to spectral radius `rho`.
fn with_spectral_radius(n: usize, rho: f64, seed: u64) -> DMatrix<f64> {
    let a = seeded(n, n, seed);
    let r = a
        .clone()
        .complex_eigenvalues()
        .iter()
        .map(|c| c.norm())
        .fold(0.0, f64::max);
    a * (rho / r)
}

/// Solves `pb` in `f` with `backend` at its defaults: (status, u_0, J of
/// the formulation's own trajectory).
fn solve(pb: &MpcProblem, f: Formulation, backend: Backend) -> (Status, Vec<f64>, f64) {
    solve_with(pb, f, backend, &CommonSettings::default())
}

fn solve_with(
    pb: &MpcProblem,
    f: Formulation,
    backend: Backend,
    settings: &CommonSettings,
) -> (Status, Vec<f64>, f64) {
    let mq = build(pb, f).expect("build");
    let mut solver = backend.setup(mq.qp(), settings).expect("setup");
    let summary = solver.solve().expect("solve");
    let z = solver.solution().z;
    let mut u0 = vec![0.0; pb.m()];
    mq.first_input_into(z, &mut u0).expect("u0");
    let (u, x) = (mq.inputs(z).unwrap(), mq.states(z).unwrap());
    let j = pb.cost_of_trajectory(&x, &u);
    (summary.status, u0, j)
}

#[test]
fn unconstrained_unstable_plants_give_the_riccati_law() {
    let cases = [
        (
            "x⁺ = 10x + u, N = 20",
            unconstrained(
                DMatrix::from_element(1, 1, 10.0),
                DMatrix::from_element(1, 1, 1.0),
                20,
                vec![1.0],
            ),
        ),
        (
            "x⁺ = 100x + u, N = 200",
            unconstrained(
                DMatrix::from_element(1, 1, 100.0),
                DMatrix::from_element(1, 1, 1.0),
                200,
                vec![1.0],
            ),
        ),
        (
            "3 states, ρ = 1.15, N = 80",
            unconstrained(
                with_spectral_radius(3, 1.15, 7),
                seeded(3, 2, 8),
                80,
                vec![1.0, -0.5, 0.25],
            ),
        ),
        (
            "2 states, ρ = 1.2, N = 100",
            unconstrained(
                with_spectral_radius(2, 1.2, 11),
                seeded(2, 1, 12),
                100,
                vec![0.3, 1.0],
            ),
        ),
    ];
    let mut checked = 0;
    for (label, pb) in &cases {
        let ric = solve_riccati(pb).expect("riccati");
        let u0_ref = ric.inputs[0].as_slice();
        let condensed = build(pb, Formulation::Condensed).unwrap();
        let MpcQp::Condensed(c) = &condensed else {
            unreachable!()
        };
        assert!(
            c.prestabilizing_gain().is_some(),
            "{label}: an unstable plant is pre-stabilized"
        );
        for f in Formulation::ALL {
            let staged = build(pb, f).unwrap().qp().stages().is_some();
            assert_eq!(staged, f == Formulation::Sparse, "{label}, {f}");
            for backend in exact_backends() {
                // A backend that needs stages runs on the sparse form only.
                if backend.capabilities().needs_stages && !staged {
                    continue;
                }
                let (status, u0, j) = solve(pb, f, backend);
                assert_eq!(status, Status::Solved, "{label}, {f}, {backend}");
                let du = u0
                    .iter()
                    .zip(u0_ref)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                let scale = u0_ref.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                assert!(
                    rel(j, ric.cost) < 1e-8 && du < 1e-8 * scale,
                    "{label}, {f}, {backend}: J {j} vs Riccati {}, u0 {u0:?} vs {u0_ref:?}",
                    ric.cost
                );
                checked += 1;
            }
        }
    }
    let staged_only = exact_backends()
        .iter()
        .filter(|b| b.capabilities().needs_stages)
        .count();
    assert_eq!(
        checked,
        cases.len() * (2 * exact_backends().len() - staged_only)
    );
}

use mpc_qp::MpcQp;

/// The AFTI-16 aircraft (open-loop unstable), soft output bounds, rate
/// limits, N = 40.
fn afti16(horizon: usize) -> MpcProblem {
    let json = serde_json::json!({
        "format": "mpc-problem/1",
        "name": "afti16-soft",
        "model": {
            "time": "continuous",
            "sample_time": 0.05,
            "A": [[-0.0151, -60.5651, 0, -32.174], [-0.0001, -1.3411, 0.9929, 0],
                  [0.00018, 43.2541, -0.86939, 0], [0, 0, 1, 0]],
            "B": [[-2.516, -13.136], [-0.1689, -0.2514], [-17.251, -1.5766], [0, 0]],
            "C": [[0, 1, 0, 0], [0, 0, 0, 1]]
        },
        "horizon": horizon,
        "cost": {"track": "output", "Q": {"diag": [10, 10]}, "R": {"diag": [0.01, 0.01]}},
        "constraints": {
            "u_min": [-25, -25], "u_max": [25, 25],
            "du_min": [-5, -5], "du_max": [5, 5],
            "y_min": [-0.5, -100], "y_max": [0.5, 100],
            "soft": {"y": {"l1": 100, "l2": 1000}}
        },
        "x0": [0, 0, 0, 0],
        "reference": [[0, 10]]
    });
    MpcProblem::from_json(&json).expect("afti16")
}

#[test]
fn condensed_matches_sparse_on_the_unstable_aircraft() {
    let pb = afti16(40);
    let a_rho = pb
        .model
        .a
        .clone()
        .complex_eigenvalues()
        .iter()
        .map(|c| c.norm())
        .fold(0.0, f64::max);
    assert!(a_rho > 1.0, "AFTI-16 is open-loop unstable (ρ = {a_rho})");
    let tight = CommonSettings {
        tol: 1e-12,
        max_iter: Some(500),
        ..CommonSettings::default()
    };
    let (st, u0_ref, j_ref) = solve_with(&pb, Formulation::Sparse, Backend::Clarabel, &tight);
    assert!(st.has_solution(), "reference solve: {st}");
    let mut failures = Vec::new();
    // The condensed QP has no stages: the backends that need them are out.
    for backend in exact_backends()
        .into_iter()
        .filter(|b| !b.capabilities().needs_stages)
    {
        let (status, u0, j) = solve(&pb, Formulation::Condensed, backend);
        let du = u0
            .iter()
            .zip(&u0_ref)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        if status != Status::Solved || rel(j, j_ref) >= 1e-9 || du >= 1e-6 {
            failures.push(format!(
                "{backend}: {status}, condensed J {j} vs sparse {j_ref} ({:.1e}), |Δu0| {du:.1e}",
                rel(j, j_ref)
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn stable_plants_are_not_pre_stabilized() {
    let pb = unconstrained(
        DMatrix::from_row_slice(2, 2, &[1.0, 0.2, 0.0, 1.0]),
        DMatrix::from_row_slice(2, 1, &[0.02, 0.2]),
        20,
        vec![1.0, 0.0],
    );
    let MpcQp::Condensed(c) = build(&pb, Formulation::Condensed).unwrap() else {
        unreachable!()
    };
    assert!(c.prestabilizing_gain().is_none());
    // z holds the inputs themselves.
    let u: Vec<DVector<f64>> = (0..20)
        .map(|k| DVector::from_element(1, k as f64))
        .collect();
    let z = c.lift(&u).unwrap();
    assert_eq!(
        &z[..20],
        (0..20).map(|k| k as f64).collect::<Vec<_>>().as_slice()
    );
}
