//! The `mpc-bench solve` command as a user runs it: documents on stdout, exit
//! 0 whatever the status, exit 2 with a one-line message naming the key for
//! bad input, never a panic.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_mpc-bench"))
}

fn sample(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/problems")
        .join(name)
}

fn tmp_file(tag: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mpc-bench-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{tag}.json"));
    std::fs::write(&path, text).unwrap();
    path
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

#[test]
fn solves_an_mpc_sample_with_both_formulations() {
    for formulation in ["sparse", "condensed"] {
        let path = sample("uav_state_tracking.json");
        let o = run(&[
            "solve",
            path.to_str().unwrap(),
            "--formulation",
            formulation,
            "--tol",
            "1e-9",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let doc: Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(doc["format"], "mpc-solution/1");
        assert_eq!(doc["status"], "solved");
        assert_eq!(doc["formulation"], formulation);
        assert_eq!(doc["u"].as_array().unwrap().len(), 25);
        assert_eq!(doc["x"].as_array().unwrap().len(), 26);
        let cost = doc["cost"].as_f64().unwrap();
        assert!(
            (cost - 1.3413752947777486).abs() <= 1e-6 * 1.3413752947777486,
            "{cost}"
        );
    }
}

#[test]
fn solves_a_qp_and_writes_to_a_file() {
    let out = std::env::temp_dir().join(format!("mpc-bench-cli-out-{}.json", std::process::id()));
    let o = run(&[
        "solve",
        sample("qp_tiny.json").to_str().unwrap(),
        "--output",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(doc["format"], "qp-solution/1");
    assert_eq!(doc["status"], "solved");
    assert!((doc["objective"].as_f64().unwrap() - 1.88).abs() < 1e-7);
    let y: Vec<f64> = doc["y"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(
        (y[0] + 2.9).abs() < 1e-6 && (y[2] - 0.2).abs() < 1e-6,
        "OSQP sign convention: {y:?}"
    );
}

/// Polishing is on by default and reported; `--no-polish` turns it off.
#[test]
fn polished_is_reported_and_no_polish_turns_it_off() {
    for (file, newton) in [
        ("qp_tiny.json", "newton"),
        ("formats_example.json", "newton-pd"),
    ] {
        let path = sample(file);
        for backend in ["clarabel", newton] {
            let polished = |extra: &[&str]| {
                let mut args = vec!["solve", path.to_str().unwrap(), "--backend", backend];
                args.extend_from_slice(extra);
                let o = run(&args);
                assert!(o.status.success(), "{}", stderr(&o));
                let doc: Value = serde_json::from_slice(&o.stdout).unwrap();
                assert_eq!(doc["status"], "solved", "{file} {backend} {extra:?}");
                doc["polished"].clone()
            };
            assert_eq!(polished(&[]), Value::Bool(true), "{file} {backend}");
            assert_eq!(
                polished(&["--no-polish"]),
                Value::Bool(false),
                "{file} {backend}"
            );
        }
    }
}

#[test]
fn infeasible_is_a_document_with_exit_zero() {
    let o = run(&[
        "solve",
        sample("infeasible_double_integrator.json")
            .to_str()
            .unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc["status"], "primal_infeasible");
    assert!(doc["cost"].is_null() && doc["u"].is_null());
}

#[test]
fn bad_input_exits_two_naming_the_key() {
    let base: Value =
        serde_json::from_str(&std::fs::read_to_string(sample("uav_state_tracking.json")).unwrap())
            .unwrap();
    type Edit = Box<dyn Fn(&mut Value)>;
    let cases: Vec<(&str, Edit, &str)> = vec![
        (
            "format",
            Box::new(|d| d["format"] = "mpc-problem/9".into()),
            "format",
        ),
        (
            "b_shape",
            Box::new(|d| d["model"]["B"] = serde_json::json!([[1], [0]])),
            "model.B",
        ),
        (
            "x0_len",
            Box::new(|d| d["x0"] = serde_json::json!([0, 0])),
            "x0",
        ),
        (
            "r_neg",
            Box::new(|d| d["cost"]["R"] = serde_json::json!([[-1]])),
            "cost.R",
        ),
        (
            "q_asym",
            Box::new(|d| d["cost"]["Q"] = serde_json::json!([[1, 2, 0], [0, 1, 0], [0, 0, 1]])),
            "cost.Q",
        ),
        (
            "u_bounds",
            Box::new(|d| d["constraints"]["u_min"] = serde_json::json!([2])),
            "constraints.u_min",
        ),
        (
            "no_horizon",
            Box::new(|d| {
                d.as_object_mut().unwrap().remove("horizon");
            }),
            "horizon",
        ),
        (
            "ts",
            Box::new(|d| d["model"]["sample_time"] = serde_json::json!(-1)),
            "model.sample_time",
        ),
        (
            "blocking_sum",
            Box::new(|d| d["move_blocking"] = serde_json::json!([5, 5])),
            "move_blocking",
        ),
        (
            "blocking_entry",
            Box::new(|d| d["move_blocking"] = serde_json::json!([5, 0, 20])),
            "move_blocking[1]",
        ),
        (
            "offset_free_undetectable",
            Box::new(|d| {
                // n = 3 states, one output: an input disturbance is detectable,
                // a second output-disturbance channel is not asked for; an
                // output disturbance on a plant with an integrator is not.
                d["model"]["A"] = serde_json::json!([[0, 1, 0], [0, 0, 1], [0, 0, 0]]);
                d["model"]["time"] = "continuous".into();
                d["cost"] = serde_json::json!({"track": "output", "Q": [[1]], "R": [[0.1]]});
                d["reference"] = serde_json::json!([[1]]);
                d.as_object_mut().unwrap().remove("u_reference");
                d["offset_free"] = serde_json::json!({"disturbance": "output"});
            }),
            "offset_free.disturbance",
        ),
        (
            "terminal_set_value",
            Box::new(|d| d["terminal"] = serde_json::json!({"set": "maximal"})),
            "terminal.set",
        ),
    ];
    for (tag, edit, key) in cases {
        let mut doc = base.clone();
        edit(&mut doc);
        let path = tmp_file(tag, &doc.to_string());
        let o = run(&["solve", path.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{tag}: {}", stderr(&o));
        let msg = stderr(&o);
        assert!(
            msg.contains(key),
            "{tag}: message {msg:?} should name {key}"
        );
        assert_eq!(
            msg.trim_end().lines().count(),
            1,
            "{tag}: one line: {msg:?}"
        );
        assert!(!msg.contains("panicked"), "{tag}: {msg}");
    }
    for (tag, text) in [("garbage", "{not json"), ("array", "[1, 2]"), ("empty", "")] {
        let path = tmp_file(tag, text);
        let o = run(&["solve", path.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{tag}");
    }
    let o = run(&["solve", "/nonexistent/problem.json"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn usage_errors_exit_two() {
    let path = sample("qp_tiny.json");
    let o = run(&["solve", path.to_str().unwrap(), "--backend", "simplex"]);
    assert_eq!(o.status.code(), Some(2));
    let o = run(&["solve", path.to_str().unwrap(), "--tol", "-1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("tol"));
    let o = run(&["solve"]);
    assert_eq!(o.status.code(), Some(2));
}

#[cfg(not(feature = "osqp"))]
#[test]
fn osqp_without_the_feature_says_how_to_enable_it() {
    let o = run(&[
        "solve",
        sample("qp_tiny.json").to_str().unwrap(),
        "--backend",
        "osqp",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--features osqp"), "{}", stderr(&o));
}

#[test]
fn stability_reports_the_terminal_set() {
    let o = run(&[
        "stability",
        sample("oscillating_masses_N15.json").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: Value = serde_json::from_slice(&o.stdout).unwrap();
    let set = &doc["terminal_set"];
    let h = set["H"].as_array().unwrap();
    let b = set["h"].as_array().unwrap();
    assert!(!h.is_empty() && h.len() == b.len());
    assert!(h.iter().all(|row| row.as_array().unwrap().len() == 12));
    assert!(set["determinedness_index"].as_u64().unwrap() >= 1);
    assert!(doc.get("terminal_set_reason").is_none());
    // No bounds: no set, with the reason.
    let text = r#"{"format": "mpc-problem/1", "model": {"A": [[1, 0.1], [0, 1]], "B": [[0], [0.1]]},
        "horizon": 5, "cost": {"Q": {"diag": [1, 1]}, "R": [[1]]}, "x0": [1, 0]}"#;
    let o = run(&["stability", tmp_file("unbounded", text).to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(doc["terminal_set"].is_null());
    let reason = doc["terminal_set_reason"].as_str().unwrap();
    assert!(
        reason.contains("no state, input or output bounds"),
        "{reason}"
    );
}

#[test]
fn stability_prints_the_report() {
    let o = run(&[
        "stability",
        sample("uav_state_tracking.json").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc["format"], "mpc-stability/1");
    assert_eq!(doc["stable"], true);
    let rho = doc["spectral_radius"].as_f64().unwrap();
    assert!(rho > 0.0 && rho < 1.0, "{rho}");
    assert_eq!(doc["dare_P"].as_array().unwrap().len(), 3);
    assert_eq!(doc["lqr_gain"].as_array().unwrap().len(), 1);
    assert!(doc["lyapunov_min_eigenvalue"].as_f64().unwrap() > 0.0);
    assert!(doc["lmi_max_eigenvalue"].as_f64().unwrap() <= 0.0);
    assert!(doc["mpc_gain_matches_lqr"].as_f64().is_some());
    // A destabilizing user gain: the loop is unstable and the Lyapunov certificate fails.
    let gain = tmp_file("gain", r#"{"gain": [[100, 0, 0]]}"#);
    let o = run(&[
        "stability",
        sample("uav_state_tracking.json").to_str().unwrap(),
        "--gain",
        gain.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let doc: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(doc["stable"], false);
    assert!(doc["terminal_set"].is_null());
    let reason = doc["terminal_set_reason"].as_str().unwrap();
    assert!(reason.contains("not stable"), "{reason}");
    let bad = tmp_file("gain_bad", r#"[[1, 2]]"#);
    let o = run(&[
        "stability",
        sample("uav_state_tracking.json").to_str().unwrap(),
        "--gain",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "a 1×2 gain for n = 3 is an error");
    assert!(stderr(&o).contains("gain"), "{}", stderr(&o));
}
