//! The `active-set` backend: every shared sample against its reference at
//! default settings, and closed loops whose every applied input equals an
//! independent open-loop solve (`newton-pd` on the sparse formulation at
//! tolerance 1e-12) of the same sample.

use std::path::Path;

use mpc_engine::mpc_bench::commands::scenario::problems::{uav_prediction, uav_problem};
use mpc_engine::mpc_bench::{solve_value, SolveOptions};
use mpc_engine::mpc_qp::{build, Controller, Formulation, MpcFormulation, MpcProblem, StepOutcome};
use mpc_engine::qp_backends::{Backend, CommonSettings, Status};
use nalgebra::DVector;
use serde_json::Value;

fn samples() -> Vec<(String, Value, Value)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/problems");
    let mut out = Vec::new();
    for entry in std::fs::read_dir(&dir).expect("the samples folder exists") {
        let path = entry.expect("readable entry").path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if !name.ends_with(".json") || name.ends_with(".ref.json") {
            continue;
        }
        let stem = name.trim_end_matches(".json").to_string();
        let read = |p: &Path| -> Value {
            serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
        };
        let reference = read(&dir.join(format!("{stem}.ref.json")));
        out.push((stem, read(&path), reference));
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1.0)
}

fn flatten(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(flatten).collect(),
        Value::Number(x) => vec![x.as_f64().unwrap()],
        other => panic!("unexpected {other}"),
    }
}

/// Status, cost within 1e-9 relative, inputs within 1e-6 (the references'
/// two methods agree to ~2e-7 on u), both formulations, default settings.
#[test]
fn active_set_meets_every_reference_at_default_settings() {
    let mut checked = 0;
    for (name, doc, reference) in samples() {
        for formulation in Formulation::ALL {
            let opts = SolveOptions {
                backend: Backend::ActiveSet,
                formulation: Some(formulation),
                settings: CommonSettings::default(),
                ..SolveOptions::default()
            };
            let sol = solve_value(&doc, &opts).unwrap_or_else(|e| panic!("{name}: {e}"));
            let status = sol["status"].as_str().unwrap();
            assert_eq!(
                status,
                reference["status"].as_str().unwrap(),
                "{name} {formulation}"
            );
            checked += 1;
            if status != "solved" {
                continue;
            }
            let is_qp = doc["format"] == "qp/1";
            let (key, vkey) = if is_qp {
                ("objective", "z")
            } else {
                ("cost", "u")
            };
            let (got, want) = (sol[key].as_f64().unwrap(), reference[key].as_f64().unwrap());
            assert!(
                rel(got, want) <= 1e-9,
                "{name} {formulation}: {key} {got} vs {want} ({:.1e})",
                rel(got, want)
            );
            let (gv, wv) = (flatten(&sol[vkey]), flatten(&reference[vkey]));
            assert_eq!(gv.len(), wv.len());
            let worst = gv
                .iter()
                .zip(&wv)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                worst <= 1e-6,
                "{name} {formulation}: {vkey} differs by {worst:.1e}"
            );
        }
    }
    assert!(checked >= 16, "{checked} sample solves");
}

/// u_0 of fresh open-loop solves of `pb` at x, u_prev and the reference
/// window `refs`, sparse formulation, tolerance 1e-12, by Clarabel and by
/// `newton-pd`. Neither interior point is reliably within 1e-8 of the
/// optimum in u at that tolerance (Clarabel stops up to 7e-8 away on the
/// UAV scenario, `newton-pd` up to 2e-7 on the masses), so an input is
/// held to the closer of the two.
fn independent_u0(
    pb: &MpcProblem,
    x: &[f64],
    u_prev: &[f64],
    refs: Option<&[DVector<f64>]>,
) -> [Vec<f64>; 2] {
    let mut fresh = pb.clone();
    fresh.x0 = DVector::from_column_slice(x);
    fresh.u_prev = DVector::from_column_slice(u_prev);
    if let Some(r) = refs {
        fresh.reference = r.to_vec();
    }
    let mq = build(&fresh, Formulation::Sparse).expect("build");
    let settings = CommonSettings {
        tol: 1e-12,
        max_iter: Some(500),
        ..CommonSettings::default()
    };
    [Backend::Clarabel, Backend::NewtonPd].map(|backend| {
        let mut solver = backend.setup(mq.qp(), &settings).expect("setup");
        let summary = solver.solve().expect("solve");
        assert!(
            summary.status.has_solution(),
            "independent {backend} solve: {}",
            summary.status
        );
        let mut u0 = vec![0.0; pb.m()];
        mq.first_input_into(solver.solution().z, &mut u0).unwrap();
        u0
    })
}

/// Runs `steps` closed-loop steps of `pb` on its nominal model, the
/// reference window from `window(k)` when given, comparing every applied
/// input with [`independent_u0`]: (worst difference, iterations per step).
fn closed_loop(
    pb: &MpcProblem,
    formulation: Formulation,
    steps: usize,
    window: Option<&dyn Fn(usize) -> Vec<DVector<f64>>>,
) -> (f64, Vec<usize>) {
    let mut ctrl = Controller::new(
        pb,
        formulation,
        Backend::ActiveSet,
        &CommonSettings::default(),
    )
    .expect("controller");
    let (a, b) = (&pb.model.a, &pb.model.b);
    let mut x = pb.x0.clone();
    let mut worst: f64 = 0.0;
    let mut iterations = Vec::new();
    for k in 0..steps {
        let refs = window.map(|w| w(k));
        if let Some(r) = &refs {
            ctrl.set_reference_window(r).expect("window");
        }
        let u_prev = ctrl.u_prev().to_vec();
        let mut u = vec![0.0; pb.m()];
        let report = ctrl.step_into(x.as_slice(), &mut u).expect("step");
        assert_eq!(
            report.outcome,
            StepOutcome::Solved,
            "step {k}: {}",
            report.status
        );
        assert_eq!(report.status, Status::Solved, "step {k}");
        iterations.push(report.iterations);
        let references = independent_u0(pb, x.as_slice(), &u_prev, refs.as_deref());
        let diff = |r: &Vec<f64>| {
            u.iter()
                .zip(r)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
        };
        worst = worst.max(diff(&references[0]).min(diff(&references[1])));
        x = a * &x + b * DVector::from_column_slice(&u);
    }
    (worst, iterations)
}

fn median(v: &[usize]) -> usize {
    let mut s = v.to_vec();
    s.sort_unstable();
    s[s.len() / 2]
}

/// The §6.2 quadrotor scenario: the target moves at 0.2 m/s, accelerates to
/// 5 m/s from step 52; the reference window is the constant-velocity
/// prediction; 150 steps, input and rate bounds active during the chase.
#[test]
fn uav_tracking_closed_loop_equals_the_exact_mpc_law() {
    let pb = uav_problem(150).expect("scenario problem");
    let horizon = pb.horizon;
    let window = |k: usize| -> Vec<DVector<f64>> {
        (0..=horizon)
            .map(|j| DVector::from_element(1, uav_prediction(k, j)))
            .collect()
    };
    for formulation in Formulation::ALL {
        let (worst, iterations) = closed_loop(&pb, formulation, 150, Some(&window));
        eprintln!(
            "uav-tracking {formulation}: worst |Δu| {worst:.2e}, working-set changes per step: median {}, max {}",
            median(&iterations),
            iterations.iter().max().unwrap()
        );
        assert!(
            worst <= 1e-8,
            "{formulation}: applied inputs differ by {worst:.2e}"
        );
    }
}

/// The oscillating masses sample in closed loop from its x0 (input and
/// state bounds), 60 steps.
#[test]
fn oscillating_masses_closed_loop_equals_the_exact_mpc_law() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/problems/oscillating_masses_N15.json");
    let pb = MpcProblem::from_json_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    for formulation in Formulation::ALL {
        let (worst, iterations) = closed_loop(&pb, formulation, 60, None);
        eprintln!(
            "oscillating masses {formulation}: worst |Δu| {worst:.2e}, working-set changes per step: median {}, max {}",
            median(&iterations),
            iterations.iter().max().unwrap()
        );
        assert!(
            worst <= 1e-8,
            "{formulation}: applied inputs differ by {worst:.2e}"
        );
    }
}

/// Infeasible random plants (`tests/data/infeasible/`: input, rate and
/// state or output bounds that no trajectory from x₀ meets) are
/// `primal_infeasible` with a checked certificate in both formulations, as
/// Clarabel (the independent check) finds them. On these the joining rows
/// never become linearly dependent on the working set: the certificate is
/// the dual iterate, whose objective grows without bound. On
/// `random_output_bounds_6` (output bounds a stable plant cannot meet from
/// x₀) the condensed iteration ends "optimal" with multipliers near 1e15
/// at a point 1.26 outside the bounds, which was `solved_inaccurate`: the
/// dual iterate left there is the certificate.
#[test]
fn infeasible_random_plants_are_certified() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/infeasible");
    let mut checked = 0;
    for name in ["random_112", "random_16", "random_output_bounds_6"] {
        let text = std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap();
        let doc: Value = serde_json::from_str(&text).unwrap();
        for (backend, formulation) in [
            (Backend::Clarabel, Formulation::Sparse),
            (Backend::ActiveSet, Formulation::Condensed),
            (Backend::ActiveSet, Formulation::Sparse),
        ] {
            let opts = SolveOptions {
                backend,
                formulation: Some(formulation),
                settings: CommonSettings::default(),
                ..SolveOptions::default()
            };
            let sol = solve_value(&doc, &opts).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(
                sol["status"], "primal_infeasible",
                "{name} ({backend}, {formulation:?})"
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 9);
}

/// An infeasible problem the active set cannot certify
/// (`tests/data/infeasible/random_rate_output_289.json`: output bounds and
/// rate bounds only, a stable plant; Clarabel certifies it): the condensed
/// iteration ends "optimal" at a point 1e15 outside the rows, whose dual
/// iterate misses the certificate test by a factor 8. That point is no
/// answer: `numerical_error` (a controller falls back), never `solved` or
/// `solved_inaccurate`, whose inputs a controller would apply.
#[test]
fn a_point_far_outside_the_rows_is_no_answer() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/infeasible/random_rate_output_289.json");
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let solve = |backend, formulation| {
        let opts = SolveOptions {
            backend,
            formulation,
            settings: CommonSettings::default(),
            ..SolveOptions::default()
        };
        solve_value(&doc, &opts).unwrap()["status"].clone()
    };
    assert_eq!(
        solve(Backend::Clarabel, Some(Formulation::Sparse)),
        "primal_infeasible"
    );
    let status = solve(Backend::ActiveSet, Some(Formulation::Condensed));
    assert!(
        status == "primal_infeasible" || status == "numerical_error",
        "active-set on the condensed form: {status}"
    );
}

/// A plant with weights over eight decades (`tests/data/ill_conditioned/`):
/// the condensed Hessian is numerically singular and the proximal steps
/// contract by about 0.99 each, which once looked like a stall and ended
/// `solved` 8.7e-4 from the optimum. Both formulations now reach the
/// optimum of an independent solve (newton-pd on the sparse form at 1e-12)
/// to 1e-8 relative.
#[test]
fn an_ill_conditioned_plant_is_solved_to_the_optimum() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/ill_conditioned/random_122.json");
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let solve = |backend: Backend, formulation: Formulation, tol: f64| {
        let opts = SolveOptions {
            backend,
            formulation: Some(formulation),
            settings: CommonSettings {
                tol,
                ..CommonSettings::default()
            },
            ..SolveOptions::default()
        };
        solve_value(&doc, &opts).expect("solve")
    };
    let reference = solve(Backend::NewtonPd, Formulation::Sparse, 1e-12);
    assert_eq!(reference["status"], "solved");
    let j_ref = reference["cost"].as_f64().unwrap();
    for formulation in Formulation::ALL {
        let sol = solve(Backend::ActiveSet, formulation, 1e-8);
        assert_eq!(sol["status"], "solved", "{formulation:?}");
        let j = sol["cost"].as_f64().unwrap();
        assert!(
            rel(j, j_ref) <= 1e-8,
            "{formulation:?}: cost {j} vs {j_ref} ({:.1e})",
            rel(j, j_ref)
        );
    }
}

/// A singular P (L1-only soft bounds) with weights over seven decades: the
/// proximal iterations stop at their test, 6e-8 from the optimum on u; the
/// polished answer (the default) is exact: every input within 1e-10 of
/// independent exact answers on the sparse form (riccati-ipm and newton-pd,
/// both polished at 1e-12), and reported `polished`. Without polishing it
/// is not (the check that this test measures something).
#[test]
fn a_proximal_answer_is_polished_to_the_exact_optimum() {
    let path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/ill_conditioned/random_7.json");
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let solve = |backend: Backend, formulation: Formulation, tol: f64, polish: bool| {
        let opts = SolveOptions {
            backend,
            formulation: Some(formulation),
            settings: CommonSettings {
                tol,
                polish,
                ..CommonSettings::default()
            },
            ..SolveOptions::default()
        };
        solve_value(&doc, &opts).expect("solve")
    };
    let inputs = |v: &Value| -> Vec<f64> {
        v["u"]
            .as_array()
            .unwrap()
            .iter()
            .flat_map(|r| r.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
            .collect()
    };
    let diff = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    let exact: Vec<Vec<f64>> = [Backend::RiccatiIpm, Backend::NewtonPd]
        .iter()
        .map(|&b| {
            let r = solve(b, Formulation::Sparse, 1e-12, true);
            assert_eq!(r["status"], "solved", "{b}");
            inputs(&r)
        })
        .collect();
    assert!(
        diff(&exact[0], &exact[1]) <= 1e-10,
        "the references disagree"
    );
    let sol = solve(Backend::ActiveSet, Formulation::Condensed, 1e-8, true);
    assert_eq!(sol["status"], "solved");
    assert_eq!(sol["polished"], true);
    let d = diff(&inputs(&sol), &exact[0]);
    assert!(d <= 1e-10, "polished active-set u differs by {d:.2e}");
    let plain = solve(Backend::ActiveSet, Formulation::Condensed, 1e-8, false);
    assert_eq!(plain["polished"], false);
    let d0 = diff(&inputs(&plain), &exact[0]);
    assert!(d0 > 1e-9, "unpolished u already within {d0:.2e}");
}

/// A move-blocked problem on a plant unstable over the horizon
/// (`tests/data/ill_conditioned/blocked_unstable_N60.json`: eigenvalue
/// −1.3, N = 60 in blocks of 39, 12 and 9 steps, weights over ten decades).
/// Held inputs cannot be pre-stabilized, and on the condensed form every
/// backend returned `solved` far above the optimum (active-set 31 %,
/// Clarabel at 1e-10 17 %). The default formulation is now the sparse one
/// for such a problem, where the default backend meets Clarabel's optimum.
#[test]
fn a_blocked_unstable_problem_defaults_to_the_sparse_form() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/ill_conditioned/blocked_unstable_N60.json");
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let sol = solve_value(&doc, &SolveOptions::default()).unwrap();
    assert_eq!(sol["formulation"], "sparse");
    assert_eq!(sol["status"], "solved");
    let reference = solve_value(
        &doc,
        &SolveOptions {
            backend: Backend::Clarabel,
            formulation: Some(Formulation::Sparse),
            settings: CommonSettings {
                tol: 1e-10,
                ..CommonSettings::default()
            },
            ..SolveOptions::default()
        },
    )
    .unwrap();
    assert_eq!(reference["status"], "solved");
    let (j, j_ref) = (
        sol["cost"].as_f64().unwrap(),
        reference["cost"].as_f64().unwrap(),
    );
    assert!(rel(j, j_ref) <= 1e-8, "J {j} against {j_ref}");
}
