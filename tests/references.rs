//! Every shared sample against its trusted reference (`*.ref.json`), through
//! the same path as `mpc-bench solve`: Clarabel, both formulations.
//!
//! Held to: the reference status; cost (objective) within 1e-6 relative;
//! inputs within 1e-5 (the references' own two methods agree to ~2e-7 on u).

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
        let reference: Value = serde_json::from_str(&std::fs::read_to_string(rpath).unwrap()).unwrap();
        out.push((stem, doc, reference));
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    assert!(out.len() >= 8, "expected the shared samples, found {}", out.len());
    out
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1.0)
}

fn check(backend: Backend, formulation: Formulation, settings: CommonSettings) {
    for (name, doc, reference) in samples() {
        let opts = SolveOptions { backend, formulation, settings };
        let sol = solve_value(&doc, &opts).unwrap_or_else(|e| panic!("{name}: {e}"));
        let status = sol["status"].as_str().unwrap();
        assert_eq!(status, reference["status"].as_str().unwrap(), "{name} ({formulation:?}): status");
        if status != "solved" {
            continue;
        }
        let is_qp = doc["format"] == "qp/1";
        let key = if is_qp { "objective" } else { "cost" };
        let got = sol[key].as_f64().unwrap();
        let want = reference[key].as_f64().unwrap();
        assert!(rel(got, want) <= 1e-6, "{name} ({formulation:?}): {key} {got} vs reference {want}");
        let (vkey, rkey) = if is_qp { ("z", "z") } else { ("u", "u") };
        let got_v: Vec<f64> = flatten(&sol[vkey]);
        let want_v: Vec<f64> = flatten(&reference[rkey]);
        assert_eq!(got_v.len(), want_v.len(), "{name}: length of {vkey}");
        let worst = got_v.iter().zip(&want_v).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        assert!(worst <= 1e-5, "{name} ({formulation:?}): {vkey} differs by {worst:.2e}");
    }
}

fn flatten(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().flat_map(flatten).collect(),
        Value::Number(x) => vec![x.as_f64().unwrap()],
        other => panic!("unexpected {other}"),
    }
}

fn tight() -> CommonSettings {
    CommonSettings { tol: 1e-9, ..CommonSettings::default() }
}

#[test]
fn clarabel_sparse_meets_every_reference() {
    check(Backend::Clarabel, Formulation::Sparse, tight());
}

#[test]
fn clarabel_condensed_meets_every_reference() {
    check(Backend::Clarabel, Formulation::Condensed, tight());
}
