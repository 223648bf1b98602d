//! Every shared sample against its trusted reference (`*.ref.json`), through
//! the same path as `mpc-bench solve`: the exact backends (Clarabel, the
//! classical and the primal–dual Newton methods) in both formulations **at
//! their default settings** (polishing on), the subgradient and OSQP
//! backends at theirs or at stated settings.
//!
//! The exact backends are held to: the reference status (`primal_infeasible`
//! on the infeasible sample, every one of them certifying it); a polished
//! point; cost (objective) within 1e-8 relative; inputs within 1e-6. The
//! references' own two methods agree to ≤ 3.5e-11 relative on the cost and
//! to ≤ 1.9e-7 on u (aircraft; 5.8e-8 on the oscillating masses), which is
//! what these tolerances leave room for.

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
/// relative and inputs within `u_tol`, and (with `polished`) that every
/// solved point is a polished one.
fn check(
    backend: Backend,
    formulation: Formulation,
    settings: CommonSettings,
    cost_tol: f64,
    u_tol: f64,
    polished: bool,
) -> usize {
    let mut compared = 0;
    let staged_only = backend.capabilities().needs_stages;
    // A backend that needs stages runs on the MPC samples only (a qp/1
    // file has none).
    let all: Vec<_> = samples()
        .into_iter()
        .filter(|(_, d, _)| !(staged_only && d["format"] == "qp/1"))
        .collect();
    let solved = all
        .iter()
        .filter(|(_, _, r)| r["status"] == "solved")
        .count();
    for (name, doc, reference) in all {
        let opts = SolveOptions {
            backend,
            formulation: Some(formulation),
            settings,
            ..SolveOptions::default()
        };
        let sol = solve_value(&doc, &opts).unwrap_or_else(|e| panic!("{name}: {e}"));
        let status = sol["status"].as_str().unwrap();
        let want_status = reference["status"].as_str().unwrap();
        assert_eq!(
            status, want_status,
            "{name} ({backend}, {formulation:?}): status"
        );
        if status != "solved" {
            continue;
        }
        if polished {
            assert_eq!(
                sol["polished"],
                Value::Bool(true),
                "{name} ({backend}, {formulation:?}): not polished"
            );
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

/// Relative cost accuracy of the exact backends at their defaults.
const EXACT_COST: f64 = 1e-8;
/// Input accuracy of the exact backends at their defaults.
const EXACT_U: f64 = 1e-6;

#[test]
fn clarabel_sparse_meets_every_reference() {
    let defaults = CommonSettings::default();
    check(
        Backend::Clarabel,
        Formulation::Sparse,
        defaults,
        EXACT_COST,
        EXACT_U,
        true,
    );
}

#[test]
fn clarabel_condensed_meets_every_reference() {
    let defaults = CommonSettings::default();
    check(
        Backend::Clarabel,
        Formulation::Condensed,
        defaults,
        EXACT_COST,
        EXACT_U,
        true,
    );
}

/// The Riccati-structured interior point, on the MPC samples in the
/// sparse form (the only one with stages), unpolished; the infeasible
/// sample is `primal_infeasible`.
#[test]
fn riccati_ipm_sparse_meets_every_reference() {
    let compared = check(
        Backend::RiccatiIpm,
        Formulation::Sparse,
        CommonSettings::default(),
        EXACT_COST,
        EXACT_U,
        false,
    );
    assert!(compared > 0);
}

/// The improved Newton method (primal–dual interior point).
#[test]
fn newton_pd_meets_every_reference() {
    for f in Formulation::ALL {
        check(
            Backend::NewtonPd,
            f,
            CommonSettings::default(),
            EXACT_COST,
            EXACT_U,
            true,
        );
    }
}

/// The classical (barrier) Newton method; its phase I certifies the
/// infeasible sample.
#[test]
fn newton_meets_every_reference() {
    for f in Formulation::ALL {
        check(
            Backend::Newton,
            f,
            CommonSettings::default(),
            EXACT_COST,
            EXACT_U,
            true,
        );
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
        formulation: Some(Formulation::Condensed),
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

/// OSQP at `--tol 1e-9` and otherwise its defaults (polishing on, the
/// iteration limit of a tight tolerance): 1e-6 relative on the cost of
/// every sample, the status of every one.
#[cfg(feature = "osqp")]
#[test]
fn osqp_meets_every_reference() {
    let settings = CommonSettings {
        tol: 1e-9,
        ..CommonSettings::default()
    };
    for f in Formulation::ALL {
        check(Backend::Osqp, f, settings, 1e-6, 1e-4, false);
    }
}
