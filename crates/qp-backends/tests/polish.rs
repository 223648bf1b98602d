//! Polishing of the interior-point backends (`clarabel`, `newton`,
//! `newton-pd`) at their default settings, against independent references:
//! the qpbenchmark MPC set (`tests/data/qp-mpc`, 62 problems, objectives by
//! Clarabel at 1e-10 cross-checked by HiGHS or OSQP to 1e-6, agreeing to
//! ~1e-11 on all but the two QUADCMPC, whose optimum is 0) and the `qp/1`
//! samples of the workspace (`tests/data/problems`, references at 1e-10
//! cross-checked by PIQP to ~3e-11).
//!
//! Held to: status `solved`, the point polished, objective within 1e-8
//! relative (`|f − f_ref| / max(1, |f_ref|)`) of the reference; with
//! polishing off the point is reported unpolished.

use std::path::{Path, PathBuf};

use qp_backends::io::qp_from_json_str;
use qp_backends::{Backend, CommonSettings, Qp, Status};

/// The interior-point backends that polish.
const POLISHING: [Backend; 3] = [Backend::Clarabel, Backend::Newton, Backend::NewtonPd];

/// Relative objective accuracy at the default settings.
const COST_TOL: f64 = 1e-8;

fn read_qp(path: &Path) -> Qp {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    qp_from_json_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn rel(f: f64, fref: f64) -> f64 {
    (f - fref).abs() / fref.abs().max(1.0)
}

/// (name, QP, reference objective) of the MPC set.
fn qp_mpc_set() -> Vec<(String, Qp, f64)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/qp-mpc");
    let text = std::fs::read_to_string(dir.join("manifest.json")).expect("manifest");
    let list: serde_json::Value = serde_json::from_str(&text).expect("manifest JSON");
    let set: Vec<_> = list
        .as_array()
        .expect("a list")
        .iter()
        .map(|e| {
            let file = e["file"].as_str().expect("file");
            (
                e["name"].as_str().expect("name").to_string(),
                read_qp(&dir.join(file)),
                e["objective_ref"].as_f64().expect("objective_ref"),
            )
        })
        .collect();
    assert_eq!(set.len(), 62, "the MPC set");
    set
}

/// (name, QP, reference objective) of the workspace's `qp/1` samples.
fn qp_samples() -> Vec<(String, Qp, f64)> {
    let dir = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/data/problems"
    ));
    ["qp_tiny", "qp_small_mixed_n8"]
        .into_iter()
        .map(|name| {
            let qp = read_qp(&dir.join(format!("{name}.json")));
            let text = std::fs::read_to_string(dir.join(format!("{name}.ref.json"))).unwrap();
            let r: serde_json::Value = serde_json::from_str(&text).unwrap();
            (name.to_string(), qp, r["objective"].as_f64().unwrap())
        })
        .collect()
}

/// Every backend in [`POLISHING`] at its defaults on `set`: the failures.
fn failures_at_defaults(set: &[(String, Qp, f64)]) -> Vec<String> {
    let mut failures = Vec::new();
    for backend in POLISHING {
        let mut worst = (0.0f64, "");
        for (name, qp, fref) in set {
            let mut s = backend
                .setup(qp, &CommonSettings::default())
                .expect("setup");
            let r = s.solve().expect("solve");
            let err = rel(r.objective, *fref);
            if r.status != Status::Solved || !r.polished || err.is_nan() || err > COST_TOL {
                failures.push(format!(
                    "{backend} {name}: status {}, polished {}, objective {} vs {fref} (rel {err:.1e})",
                    r.status, r.polished, r.objective
                ));
            }
            if err > worst.0 {
                worst = (err, name);
            }
        }
        println!(
            "{backend}: worst relative objective error {:.1e} ({})",
            worst.0, worst.1
        );
    }
    failures
}

#[test]
fn the_mpc_set_is_solved_exactly_at_the_default_settings() {
    let failures = failures_at_defaults(&qp_mpc_set());
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn the_qp_samples_are_solved_exactly_at_the_default_settings() {
    let failures = failures_at_defaults(&qp_samples());
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn polishing_off_returns_the_interior_point_answer() {
    let off = CommonSettings {
        polish: false,
        ..CommonSettings::default()
    };
    for (name, qp, fref) in qp_mpc_set().iter().take(8).chain(&qp_samples()) {
        for backend in POLISHING {
            let mut s = backend.setup(qp, &off).expect("setup");
            let r = s.solve().expect("solve");
            assert!(!r.polished, "{backend} {name}");
            assert!(r.status.has_solution(), "{backend} {name}: {}", r.status);
            // The interior-point answer alone: accurate to its stopping test.
            assert!(
                rel(r.objective, *fref) <= 1e-6,
                "{backend} {name}: {} vs {fref}",
                r.objective
            );
        }
    }
}
