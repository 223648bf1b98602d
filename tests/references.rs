//! Every shared sample against its trusted reference (`*.ref.json`), through
//! the same path as `mpc-bench solve`: Clarabel, both formulations.
//!
//! Held to: the reference status; for the interior-point backends at
//! tolerance 1e-9, cost (objective) within 1e-8 relative and inputs within
//! 1e-6 — what the references justify: their own two methods agree to
//! ~3e-11 on the cost and ~2e-7 on u. Every check counts what it compared.

use std::path::Path;

use mpc_engine::mpc_bench::{solve_value, SolveOptions};
use mpc_engine::mpc_qp::Formulation;
use mpc_engine::qp_backends::{Backend, CommonSettings};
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
        let doc: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let rpath = dir.join(format!("{stem}.ref.json"));
        let reference: Value =
            serde_json::from_str(&std::fs::read_to_string(rpath).unwrap()).unwrap();
        out.push((stem, doc, reference));
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    assert!(
        out.len() >= 8,
        "expected the shared samples, found {}",
        out.len()
    );
    out
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1.0)
}

/// Checks one backend on every sample: status, then cost within `cost_tol`
/// relative and inputs within `u_tol`. A backend that does not certify
/// infeasibility (`newton`) must still not claim a solution of an infeasible sample.
fn check(
    backend: Backend,
    formulation: Formulation,
    settings: CommonSettings,
    cost_tol: f64,
    u_tol: f64,
) -> usize {
    let mut compared = 0;
    let all = samples();
    let solved = all
        .iter()
        .filter(|(_, _, r)| r["status"] == "solved")
        .count();
    for (name, doc, reference) in all {
        let opts = SolveOptions {
            backend,
            formulation,
            settings,
            ..SolveOptions::default()
        };
        let sol = solve_value(&doc, &opts).unwrap_or_else(|e| panic!("{name}: {e}"));
        let status = sol["status"].as_str().unwrap();
        let want_status = reference["status"].as_str().unwrap();
        if want_status == "primal_infeasible" && backend == Backend::Newton {
            assert!(
                !status.starts_with("solved"),
                "{name}: newton claims {status} on an infeasible problem"
            );
            continue;
        }
        assert_eq!(
            status, want_status,
            "{name} ({backend}, {formulation:?}): status"
        );
        if status != "solved" {
            continue;
        }
        let is_qp = doc["format"] == "qp/1";
        let key = if is_qp { "objective" } else { "cost" };
        let got = sol[key].as_f64().unwrap();
        let want = reference[key].as_f64().unwrap();
        assert!(
            rel(got, want) <= cost_tol,
            "{name} ({backend}, {formulation:?}): {key} {got} vs reference {want}"
        );
        let (vkey, rkey) = if is_qp { ("z", "z") } else { ("u", "u") };
        let got_v: Vec<f64> = flatten(&sol[vkey]);
        let want_v: Vec<f64> = flatten(&reference[rkey]);
        assert_eq!(got_v.len(), want_v.len(), "{name}: length of {vkey}");
        let worst = got_v
            .iter()
            .zip(&want_v)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            worst <= u_tol,
            "{name} ({backend}, {formulation:?}): {vkey} differs by {worst:.2e}"
        );
        compared += 1;
    }
    assert_eq!(
        compared, solved,
        "{backend}: every solved reference compared"
    );
    compared
}

fn flatten(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(flatten).collect(),
        Value::Number(x) => vec![x.as_f64().unwrap()],
        other => panic!("unexpected {other}"),
    }
}

fn tight() -> CommonSettings {
    CommonSettings {
        tol: 1e-9,
        ..CommonSettings::default()
    }
}

#[test]
fn clarabel_sparse_meets_every_reference() {
    check(Backend::Clarabel, Formulation::Sparse, tight(), 1e-8, 1e-6);
}

#[test]
fn clarabel_condensed_meets_every_reference() {
    check(
        Backend::Clarabel,
        Formulation::Condensed,
        tight(),
        1e-8,
        1e-6,
    );
}

/// The improved Newton method (primal–dual interior point): 1e-8 relative on the cost.
#[test]
fn newton_pd_meets_every_reference() {
    for f in Formulation::ALL {
        check(Backend::NewtonPd, f, tight(), 1e-8, 1e-6);
    }
}

/// The classical (barrier) Newton method, held to the same 1e-8 on the cost.
#[test]
fn newton_meets_every_reference() {
    for f in Formulation::ALL {
        check(Backend::Newton, f, tight(), 1e-8, 1e-6);
    }
}

fn load(name: &str) -> (Value, Value) {
    samples()
        .into_iter()
        .find(|(n, _, _)| n == name)
        .map(|(_, d, r)| (d, r))
        .unwrap_or_else(|| panic!("sample {name}"))
}

fn solve_cost(name: &str, backend: Backend, settings: CommonSettings) -> (Value, f64, f64) {
    let (doc, reference) = load(name);
    let opts = SolveOptions {
        backend,
        formulation: Formulation::Condensed,
        settings,
        ..SolveOptions::default()
    };
    let sol = solve_value(&doc, &opts).unwrap_or_else(|e| panic!("{name}: {e}"));
    let cost = sol["cost"]
        .as_f64()
        .unwrap_or_else(|| panic!("{name}: no cost in {sol}"));
    let want = reference["cost"].as_f64().unwrap();
    (sol, cost, want)
}

/// The smooth case: the condensed aircraft problem has input bounds only, a
/// box, so `subgradient` runs the accelerated projected gradient and reaches
/// the reference to 1e-8 in a few hundred iterations.
#[test]
fn subgradient_smooth_condensed_reaches_the_reference() {
    let settings = CommonSettings {
        tol: 1e-10,
        ..CommonSettings::default()
    };
    for backend in [Backend::Subgradient, Backend::SubgradientPd] {
        let (sol, cost, want) = solve_cost("aircraft_ts005_input_bounds", backend, settings);
        assert!(rel(cost, want) <= 1e-8, "{backend}: cost {cost} vs {want}");
        let it = sol["iterations"].as_u64().unwrap();
        assert!(it <= 500, "{backend}: {it} iterations");
        assert!(
            sol["gap_bound"].as_f64().is_some(),
            "a box gives a certificate"
        );
    }
}

/// The nonsmooth case (rate and state bounds through exact penalties), with
/// the default budget, condensed formulation: within 1e-3 relative of the
/// reference, and nearly feasible. Named exception: `subgradient-pd` on
/// `formats_example` (rate bounds active over five steps) ends at a slightly
/// infeasible best iterate 1.6e-3 below the optimum with the default budget;
/// it reaches 1.4e-6 at 50 000 iterations.
#[test]
fn subgradient_nonsmooth_condensed_within_1e_3() {
    let cases = [
        ("formats_example", Backend::Subgradient),
        ("oscillating_masses_N15", Backend::Subgradient),
        ("oscillating_masses_N15", Backend::SubgradientPd),
        ("soft_double_integrator", Backend::Subgradient),
        ("soft_double_integrator", Backend::SubgradientPd),
        ("uav_state_tracking", Backend::Subgradient),
        ("uav_state_tracking", Backend::SubgradientPd),
    ];
    for (name, backend) in cases {
        let (sol, cost, want) = solve_cost(name, backend, CommonSettings::default());
        assert!(
            rel(cost, want) <= 1e-3,
            "{name} ({backend}): cost {cost} vs {want}"
        );
        let viol = sol["primal_residual"].as_f64().unwrap();
        // The exact penalty leaves small violations at a budget-limited
        // best iterate (largest seen: 7e-3 on the soft double integrator).
        assert!(viol <= 1e-2, "{name} ({backend}): violation {viol}");
    }
    let (_, cost, want) = solve_cost(
        "formats_example",
        Backend::SubgradientPd,
        CommonSettings::default(),
    );
    assert!(
        rel(cost, want) > 1e-3,
        "the named exception now passes: move it to the list above"
    );
}

/// OSQP at tol 1e-9 with polishing: 1e-6 relative on the cost of every MPC
/// sample (its advertised accuracy once polished), the status of every one.
#[cfg(feature = "osqp")]
#[test]
fn osqp_meets_every_reference() {
    let settings = CommonSettings {
        tol: 1e-9,
        polish: true,
        max_iter: Some(100_000),
        ..CommonSettings::default()
    };
    for f in Formulation::ALL {
        check(Backend::Osqp, f, settings, 1e-6, 1e-4);
    }
}
