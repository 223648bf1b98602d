//! `mpc-problem/1` parsing: the shared sample problems against their
//! references (ZOH and cost together), and one test per malformed input of
//! formats.md §1, each asserting the error names the key.

use mpc_qp::{MpcError, MpcProblem, Terminal, Tracking};
use nalgebra::DVector;
use serde_json::{json, Value};

// ---------------------------------------------------------------------------
// helpers

fn data(name: &str) -> String {
    let path = format!(
        "{}/../../tests/data/problems/{name}",
        env!("CARGO_MANIFEST_DIR")
    );
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("reading {path}: {e}"))
}

fn rows(v: &Value) -> Vec<DVector<f64>> {
    v.as_array()
        .expect("a list of rows")
        .iter()
        .map(|r| {
            DVector::from_vec(
                r.as_array()
                    .expect("a row")
                    .iter()
                    .map(|x| x.as_f64().expect("a number"))
                    .collect(),
            )
        })
        .collect()
}

/// The problem's cost and rollout at the reference inputs match the reference.
fn check_against_reference(problem: &MpcProblem, reference: &Value) {
    let u = rows(&reference["u"]);
    let x_ref = rows(&reference["x"]);
    assert_eq!(u.len(), problem.horizon, "reference has N inputs");
    let x = problem.rollout(&u);
    assert_eq!(x.len(), x_ref.len());
    let scale = x_ref.iter().map(|v| v.amax()).fold(1.0, f64::max);
    for (k, (a, b)) in x.iter().zip(&x_ref).enumerate() {
        let err = (a - b).amax();
        assert!(
            err <= 1e-8 * scale,
            "{}: x_{k} differs by {err:e}",
            problem.name
        );
    }
    let j_ref = reference["cost"].as_f64().expect("reference cost");
    let j = problem.cost(&u);
    let rel = (j - j_ref).abs() / j_ref.abs().max(1.0);
    assert!(
        rel <= 1e-9,
        "{}: cost {j} vs reference {j_ref} (rel {rel:e})",
        problem.name
    );
}

/// A small valid problem that the malformed-input tests mutate.
fn base() -> Value {
    json!({
        "format": "mpc-problem/1",
        "name": "base",
        "model": {
            "A": [[1.0, 0.1, 0.0], [0.0, 1.0, 0.1], [0.0, 0.0, 1.0]],
            "B": [[0.0], [0.0], [0.1]],
            "C": [[1, 0, 0], [0, 1, 0]]
        },
        "horizon": 5,
        "cost": { "Q": {"diag": [1, 1, 1]}, "R": [[0.1]] },
        "constraints": {
            "u_min": [-1], "u_max": [1],
            "du_min": [-0.5], "du_max": [0.5],
            "x_min": [-5, null, -5], "x_max": [5, null, null],
            "y_min": [-2, -2], "y_max": [2, 2]
        },
        "x0": [0.5, 0, 0],
        "u_prev": [0],
        "reference": [[1, 0, 0], [1, 0, 0]],
        "u_reference": [[0]]
    })
}

/// `base()` with the value at a dotted path replaced (`None` removes the key).
fn with(path: &str, value: Option<Value>) -> Value {
    let mut doc = base();
    set(&mut doc, path, value);
    doc
}

fn set(doc: &mut Value, path: &str, value: Option<Value>) {
    let mut parts: Vec<&str> = path.split('.').collect();
    let last = parts.pop().expect("a non-empty path");
    let mut cur = doc;
    for p in parts {
        let obj = cur.as_object_mut().expect("an object on the path");
        cur = obj.entry(p.to_owned()).or_insert_with(|| json!({}));
    }
    let obj = cur
        .as_object_mut()
        .expect("an object at the end of the path");
    match value {
        Some(v) => {
            obj.insert(last.to_owned(), v);
        }
        None => {
            obj.remove(last);
        }
    }
}

fn key_of(err: &MpcError) -> &str {
    match err {
        MpcError::Shape { key, .. }
        | MpcError::Invalid { key, .. }
        | MpcError::Missing { key }
        | MpcError::NoStabilizingSolution { key, .. } => key,
        other => panic!("unexpected error kind {other:?}"),
    }
}

/// Parsing `doc` fails with an error whose key is `key` (exactly) and whose
/// message contains every fragment of `says`.
#[track_caller]
fn rejects(doc: &Value, key: &str, says: &[&str]) -> MpcError {
    let err = match MpcProblem::from_json(doc) {
        Ok(_) => panic!("accepted a document that should fail at {key}"),
        Err(e) => e,
    };
    assert_eq!(key_of(&err), key, "wrong key in: {err}");
    let text = err.to_string();
    for s in says {
        assert!(text.contains(s), "message {text:?} lacks {s:?}");
    }
    // the text form goes through from_json_str the same way
    let again = MpcProblem::from_json_str(&doc.to_string()).unwrap_err();
    assert_eq!(again, err);
    err
}

// ---------------------------------------------------------------------------
// the shared samples

#[test]
fn base_document_parses() {
    let p = MpcProblem::from_json(&base()).expect("base is valid");
    assert_eq!((p.n(), p.m(), p.p(), p.horizon), (3, 1, 2, 5));
    assert_eq!(p.name, "base");
    assert_eq!(p.track, Tracking::State);
    assert_eq!(
        p.terminal,
        Terminal::State { p: p.q.clone() },
        "default P = Q"
    );
    let x_min = p.constraints.x_min.as_ref().expect("x_min");
    assert_eq!(x_min[1], f64::NEG_INFINITY, "null lower bound is −∞");
    let x_max = p.constraints.x_max.as_ref().expect("x_max");
    assert_eq!(x_max[2], f64::INFINITY, "null upper bound is +∞");
    assert_eq!(p.model.sample_time, None);
    p.validate().expect("a parsed problem validates");
}

fn sample(name: &str) -> (MpcProblem, Value) {
    let problem = MpcProblem::from_json_str(&data(&format!("{name}.json")))
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let reference: Value =
        serde_json::from_str(&data(&format!("{name}.ref.json"))).expect("reference JSON");
    problem.validate().expect("a parsed problem validates");
    (problem, reference)
}

#[test]
fn sample_aircraft_matches_reference() {
    let (p, r) = sample("aircraft_ts005_input_bounds");
    assert_eq!((p.n(), p.m(), p.horizon), (7, 2, 20));
    assert_eq!(p.model.sample_time, Some(0.05));
    check_against_reference(&p, &r);
}

#[test]
fn sample_oscillating_masses_matches_reference() {
    let (p, r) = sample("oscillating_masses_N15");
    assert_eq!((p.n(), p.m(), p.horizon), (12, 3, 15));
    check_against_reference(&p, &r);
}

#[test]
fn sample_soft_double_integrator_matches_reference() {
    let (p, r) = sample("soft_double_integrator");
    let w = p.constraints.soft_x.expect("soft x");
    assert_eq!((w.l1, w.l2), (2.0, 10.0));
    assert!(p.constraints.soft_y.is_none());
    check_against_reference(&p, &r);
}

#[test]
fn sample_uav_state_tracking_matches_reference() {
    let (p, r) = sample("uav_state_tracking");
    assert_eq!(p.u_reference.len(), 1);
    check_against_reference(&p, &r);
}

#[test]
fn sample_infeasible_double_integrator_parses() {
    // the reference is `primal_infeasible`: no trajectory to compare, only the parse
    let (p, r) = sample("infeasible_double_integrator");
    assert_eq!(r["status"], "primal_infeasible");
    assert_eq!((p.n(), p.m(), p.horizon), (2, 1, 10));
    let x_max = p.constraints.x_max.expect("x_max");
    assert_eq!(x_max.as_slice(), &[2.0, f64::INFINITY]);
}

/// The formats.md example without its `"dare"` terminal: the rollout
/// (ZOH of the quadrotor) matches the reference independently of the DARE.
#[test]
fn sample_formats_example_rollout_matches_reference() {
    let mut doc: Value = serde_json::from_str(&data("formats_example.json")).expect("JSON");
    set(&mut doc, "cost.P", None);
    let p = MpcProblem::from_json(&doc).expect("formats example with P = Q");
    assert_eq!(p.terminal, Terminal::Output { p: p.q.clone() });
    let r: Value = serde_json::from_str(&data("formats_example.ref.json")).expect("JSON");
    let u = rows(&r["u"]);
    let x_ref = rows(&r["x"]);
    for (k, (a, b)) in p.rollout(&u).iter().zip(&x_ref).enumerate() {
        assert!((a - b).amax() <= 1e-8, "x_{k}");
    }
}

/// NEEDS THE DARE (`dare::solve_dare`, written by another engineer): the
/// formats.md example uses `"P": "dare"` with output tracking, so its cost
/// includes (x_N − x̄)ᵀP(x_N − x̄) with P the cross-term DARE solution.
#[test]
fn sample_formats_example_with_dare_matches_reference() {
    let (p, r) = sample("formats_example");
    assert_eq!(p.track, Tracking::Output);
    assert!(matches!(p.terminal, Terminal::OutputDare { .. }));
    check_against_reference(&p, &r);
}

// ---------------------------------------------------------------------------
// the document and `format`

#[test]
fn rejects_text_that_is_not_json_naming_where() {
    let cases = [
        ("not json", "(document)"),
        ("", "(document)"),
        ("{\"format\": ", "format"),
        // non-finite numbers cannot be written in JSON: out of range, or NaN
        ("{\"x0\": [0, 1e999]}", "x0[1]"),
        (
            "{\"format\": \"mpc-problem/1\",\n \"model\": {\"A\": [[1, NaN]]}}",
            "model.A[0][1]",
        ),
        (
            "{\"model\": {\"A\": [[1]], \"B\": [[-Infinity]]}}",
            "model.B[0][0]",
        ),
        (
            "{\"constraints\": {\"soft\": {\"x\": {\"l1\": 1e400}}}}",
            "constraints.soft.x.l1",
        ),
        ("{\"reference\": [[1], [2], [3, ]]}", "reference[2]"),
    ];
    for (text, key) in cases {
        let err = MpcProblem::from_json_str(text).unwrap_err();
        assert_eq!(key_of(&err), key, "{text:?}: {err}");
        assert!(
            err.to_string().contains("not a valid JSON document"),
            "{err}"
        );
    }
}

#[test]
fn rejects_a_document_that_is_not_an_object() {
    for doc in [json!([1, 2]), json!(null), json!("mpc-problem/1"), json!(3)] {
        rejects(&doc, "(document)", &["JSON object"]);
    }
}

#[test]
fn rejects_missing_or_unknown_format() {
    rejects(&with("format", None), "format", &["missing"]);
    rejects(
        &with("format", Some(json!("mpc-problem/2"))),
        "format",
        &["mpc-problem/1"],
    );
    rejects(
        &with("format", Some(json!("qp/1"))),
        "format",
        &["unknown format"],
    );
    rejects(&with("format", Some(json!(1))), "format", &["a string"]);
}

#[test]
fn rejects_unknown_keys_at_every_level() {
    // a misspelt key, free text under a made-up key, a feature this reader does not know
    for key in ["horizn", "comment", "warm_start", "Horizon"] {
        rejects(
            &with(key, Some(json!({"anything": [1, "x", null]}))),
            key,
            &[
                "unknown key",
                "accepts format, name, description, meta, model",
            ],
        );
    }
    rejects(
        &with("model.E", Some(json!([[1]]))),
        "model.E",
        &["unknown key", "A, B"],
    );
    rejects(
        &with("cost.q", Some(json!([[1]]))),
        "cost.q",
        &["unknown key"],
    );
    rejects(
        &with("constraints.umin", Some(json!([1]))),
        "constraints.umin",
        &["u_min"],
    );
    rejects(
        &with("cost.R", Some(json!({"diag": [1], "off": 0}))),
        "cost.R.off",
        &["diag"],
    );
}

#[test]
fn metadata_keys_are_typed_and_ignored() {
    let mut doc = base();
    set(&mut doc, "description", Some(json!("a triple integrator")));
    set(
        &mut doc,
        "meta",
        Some(json!({"source": [1, {"x": null}], "by": "me"})),
    );
    let with_meta = MpcProblem::from_json(&doc).expect("metadata is accepted");
    assert_eq!(with_meta, MpcProblem::from_json(&base()).unwrap());
    rejects(
        &with("description", Some(json!(3))),
        "description",
        &["a string"],
    );
    rejects(&with("meta", Some(json!([1]))), "meta", &["an object"]);
}

#[test]
fn rejects_duplicate_keys_naming_them() {
    let text = base().to_string();
    let cases = [
        // the first Q is invalid, the last valid: a plain reader would keep the last
        (
            text.replacen("\"Q\":", "\"Q\":{\"diag\":[-1,1,1]},\"Q\":", 1),
            "cost.Q",
        ),
        (
            text.replacen("\"horizon\":5", "\"horizon\":5,\"horizon\":6", 1),
            "horizon",
        ),
        (
            text.replacen("\"u_min\":[-1]", "\"u_min\":[-1],\"u_min\":[-1]", 1),
            "constraints.u_min",
        ),
    ];
    for (doc, key) in cases {
        assert_ne!(doc, text, "the edit applies");
        let err = MpcProblem::from_json_str(&doc).unwrap_err();
        assert_eq!(key_of(&err), key, "{err}");
        assert!(err.to_string().contains("duplicate key"), "{err}");
    }
}

#[test]
fn messages_stay_on_one_line_and_short() {
    let long = "x".repeat(1_000_000);
    let cases = [
        with("format", Some(json!(long.clone()))),
        with("cost.track", Some(json!(format!("out\nput{long}")))),
        with(&format!("hori\nzon{long}"), Some(json!(1))),
        with("model.time", Some(json!("cont\u{7}inuous"))),
    ];
    for doc in cases {
        let err = MpcProblem::from_json(&doc).unwrap_err().to_string();
        assert!(!err.contains(char::is_control), "{err:?}");
        assert!(
            err.chars().count() < 400,
            "{} characters",
            err.chars().count()
        );
    }
}

#[test]
fn rejects_a_name_that_is_not_a_string() {
    rejects(&with("name", Some(json!(7))), "name", &["a string"]);
    let p = MpcProblem::from_json(&with("name", None)).expect("name is optional");
    assert_eq!(p.name, "unnamed");
}

// ---------------------------------------------------------------------------
// the model

#[test]
fn rejects_missing_model_a_b() {
    rejects(&with("model", None), "model", &["missing"]);
    rejects(&with("model.A", None), "model.A", &["missing"]);
    rejects(&with("model.B", None), "model.B", &["missing"]);
    rejects(&with("model", Some(json!([1]))), "model", &["an object"]);
}

#[test]
fn rejects_model_dimension_mismatches() {
    rejects(
        &with("model.A", Some(json!([[1, 0, 0], [0, 1, 0]]))),
        "model.A",
        &["square matrix (n×n)", "2×3 matrix"],
    );
    rejects(
        &with("model.B", Some(json!([[0.0], [0.1]]))),
        "model.B",
        &["3×m matrix (n×m)", "2×1 matrix"],
    );
    rejects(
        &with("model.C", Some(json!([[1, 0]]))),
        "model.C",
        &["p×3 matrix (p×n)", "1×2 matrix"],
    );
    rejects(
        &with("model.D", Some(json!([[0], [0], [0]]))),
        "model.D",
        &["2×1 matrix (p×m)", "3×1 matrix"],
    );
    rejects(
        &with("model.D", Some(json!({"diag": [0, 0]}))),
        "model.D",
        &["2×1 matrix (p×m)", "2×2"],
    );
}

#[test]
fn rejects_malformed_matrices() {
    rejects(
        &with("model.A", Some(json!([]))),
        "model.A",
        &["at least one row"],
    );
    rejects(
        &with("model.A", Some(json!([[]]))),
        "model.A[0]",
        &["at least one entry"],
    );
    rejects(
        &with("model.A", Some(json!([[1, 0, 0], [0, 1], [0, 0, 1]]))),
        "model.A[1]",
        &["3 entries (as row 0)", "array of 2 entries"],
    );
    rejects(
        &with("model.A", Some(json!([1, 0, 0]))),
        "model.A[0]",
        &["matrix row"],
    );
    rejects(
        &with("model.A", Some(json!([[1, 0, 0], [0, "1", 0], [0, 0, 1]]))),
        "model.A[1][1]",
        &["a number", "string \"1\""],
    );
    rejects(
        &with("model.A", Some(json!([[1, 0, 0], [0, null, 0], [0, 0, 1]]))),
        "model.A[1][1]",
        &["a number", "null"],
    );
    rejects(&with("model.A", Some(json!("eye"))), "model.A", &["matrix"]);
    rejects(
        &with("model.A", Some(json!({"diag": []}))),
        "model.A.diag",
        &["at least one"],
    );
    rejects(
        &with("model.A", Some(json!({"diag": [1, true, 1]}))),
        "model.A.diag[1]",
        &["number"],
    );
    rejects(
        &with("model.A", Some(json!({}))),
        "model.A.diag",
        &["missing"],
    );
}

#[test]
fn rejects_matrices_beyond_the_size_limit() {
    let big: Vec<f64> = vec![1.0; mpc_qp::model::MAX_DIMENSION + 1];
    rejects(
        &with("model.A", Some(json!({ "diag": big }))),
        "model.A.diag",
        &["at most 4096"],
    );
}

#[test]
fn rejects_d_without_c() {
    let mut doc = with("model.C", None);
    set(&mut doc, "constraints.y_min", None);
    set(&mut doc, "constraints.y_max", None);
    MpcProblem::from_json(&doc).expect("no C, no y bounds, state tracking: fine");
    set(&mut doc, "model.D", Some(json!([[0]])));
    rejects(&doc, "model.D", &["without model.C"]);
}

#[test]
fn rejects_missing_c_for_output_tracking_and_y_bounds() {
    let doc = with("model.C", None);
    rejects(
        &doc,
        "model.C (required by constraints.y_min)",
        &["missing"],
    );
    let mut doc = with("model.C", None);
    set(&mut doc, "constraints.y_min", None);
    rejects(
        &doc,
        "model.C (required by constraints.y_max)",
        &["missing"],
    );
    let mut doc = with("model.C", None);
    set(&mut doc, "constraints", None);
    set(&mut doc, "cost.track", Some(json!("output")));
    rejects(
        &doc,
        "model.C (required by cost.track = \"output\")",
        &["missing"],
    );
}

#[test]
fn rejects_unknown_model_time_and_bad_sample_time() {
    rejects(
        &with("model.time", Some(json!("cont"))),
        "model.time",
        &["unknown value \"cont\"", "\"discrete\"", "\"continuous\""],
    );
    rejects(
        &with("model.time", Some(json!(0))),
        "model.time",
        &["a string"],
    );
    rejects(
        &with("model.time", Some(json!("continuous"))),
        "model.sample_time (required by model.time = \"continuous\")",
        &["missing"],
    );
    for ts in [json!(0), json!(-0.1)] {
        let mut doc = with("model.time", Some(json!("continuous")));
        set(&mut doc, "model.sample_time", Some(ts));
        rejects(&doc, "model.sample_time", &["> 0"]);
    }
    let mut doc = with("model.time", Some(json!("continuous")));
    set(&mut doc, "model.sample_time", Some(json!("50ms")));
    rejects(&doc, "model.sample_time", &["a number"]);
}

#[test]
fn discrete_model_with_sample_time_records_it() {
    let p = MpcProblem::from_json(&with("model.sample_time", Some(json!(0.1)))).expect("valid");
    assert_eq!(p.model.sample_time, Some(0.1));
    assert_eq!(
        p.model.a[(0, 1)],
        0.1,
        "a discrete model is not discretized again"
    );
    rejects(
        &with("model.sample_time", Some(json!(-1))),
        "model.sample_time",
        &["> 0"],
    );
}

#[test]
fn rejects_a_continuous_model_that_overflows() {
    let mut doc = with("model.time", Some(json!("continuous")));
    set(&mut doc, "model.sample_time", Some(json!(1.0)));
    set(&mut doc, "model.A", Some(json!({"diag": [1e4, 0, 0]})));
    rejects(&doc, "model.sample_time", &["overflows", "model.A"]);
    set(&mut doc, "model.A", Some(json!({"diag": [1e300, 0, 0]})));
    rejects(&doc, "model.sample_time", &["1-norm"]);
}

// ---------------------------------------------------------------------------
// horizon

#[test]
fn rejects_bad_horizons() {
    rejects(&with("horizon", None), "horizon", &["missing"]);
    for h in [
        json!(0),
        json!(-3),
        json!(2.5),
        json!("5"),
        json!([5]),
        json!(1e300),
        json!(true),
    ] {
        rejects(&with("horizon", Some(h)), "horizon", &["integer N ≥ 1"]);
    }
    let p = MpcProblem::from_json(&with("horizon", Some(json!(7.0)))).expect("7.0 is an integer");
    assert_eq!(p.horizon, 7);
}

// ---------------------------------------------------------------------------
// cost

#[test]
fn rejects_missing_cost_q_r() {
    rejects(&with("cost", None), "cost", &["missing"]);
    rejects(&with("cost.Q", None), "cost.Q", &["missing"]);
    rejects(&with("cost.R", None), "cost.R", &["missing"]);
    rejects(&with("cost.Q", Some(Value::Null)), "cost.Q", &["missing"]);
}

#[test]
fn rejects_unknown_cost_track() {
    rejects(
        &with("cost.track", Some(json!("outputs"))),
        "cost.track",
        &["unknown value \"outputs\"", "\"state\"", "\"output\""],
    );
    rejects(
        &with("cost.track", Some(json!(["state"]))),
        "cost.track",
        &["a string"],
    );
}

#[test]
fn rejects_weight_dimension_mismatches() {
    rejects(
        &with("cost.Q", Some(json!({"diag": [1, 1]}))),
        "cost.Q",
        &["3×3 matrix (n×n)", "2×2"],
    );
    rejects(
        &with("cost.R", Some(json!([[1, 0], [0, 1]]))),
        "cost.R",
        &["1×1 matrix (m×m)"],
    );
    rejects(
        &with("cost.P", Some(json!([[1]]))),
        "cost.P",
        &["3×3 matrix (n×n)"],
    );
    // output tracking: Q and P are p×p, references have length p
    let mut doc = with("cost.track", Some(json!("output")));
    set(&mut doc, "reference", Some(json!([[1, 0]])));
    rejects(&doc, "cost.Q", &["2×2 matrix (p×p)", "3×3"]);
    set(&mut doc, "cost.Q", Some(json!({"diag": [1, 2]})));
    let p = MpcProblem::from_json(&doc).expect("output tracking");
    assert_eq!(p.terminal, Terminal::Output { p: p.q.clone() });
    set(&mut doc, "cost.P", Some(json!({"diag": [1, 2, 3]})));
    rejects(&doc, "cost.P", &["2×2 matrix (p×p)"]);
}

#[test]
fn rejects_asymmetric_weights() {
    let asym = json!([[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]);
    rejects(
        &with("cost.Q", Some(asym.clone())),
        "cost.Q",
        &["symmetric", "[0][1]"],
    );
    rejects(&with("cost.P", Some(asym)), "cost.P", &["symmetric"]);
    let mut doc = base();
    set(&mut doc, "model.B", Some(json!([[0, 0], [0, 0], [0.1, 0]])));
    set(&mut doc, "constraints", None);
    set(&mut doc, "u_prev", None);
    set(&mut doc, "u_reference", None);
    set(&mut doc, "cost.R", Some(json!([[1, 0.2], [0.1, 1]])));
    rejects(&doc, "cost.R", &["symmetric"]);
    // within the tolerance (1e-12 relative): accepted and stored symmetrized
    set(
        &mut doc,
        "cost.R",
        Some(json!([[1, 0.2], [0.2000000000000001, 1]])),
    );
    let p = MpcProblem::from_json(&doc).expect("symmetric within 1e-12");
    assert_eq!(p.r[(0, 1)], p.r[(1, 0)]);
}

#[test]
fn rejects_indefinite_and_negative_weights() {
    rejects(
        &with("cost.Q", Some(json!({"diag": [1, -1e-3, 1]}))),
        "cost.Q",
        &["semidefinite"],
    );
    rejects(
        &with("cost.Q", Some(json!([[1, 2, 0], [2, 1, 0], [0, 0, 1]]))),
        "cost.Q",
        &["semidefinite", "smallest eigenvalue is -1"],
    );
    rejects(
        &with("cost.R", Some(json!([[-0.1]]))),
        "cost.R",
        &["positive definite"],
    );
    rejects(
        &with("cost.R", Some(json!([[0]]))),
        "cost.R",
        &["positive definite"],
    );
    rejects(
        &with("cost.P", Some(json!({"diag": [1, 1, -1]}))),
        "cost.P",
        &["semidefinite"],
    );
    // PSD but singular Q and P are fine; Q = 0 is fine
    MpcProblem::from_json(&with("cost.Q", Some(json!({"diag": [1, 0, 0]})))).expect("PSD Q");
    MpcProblem::from_json(&with("cost.Q", Some(json!({"diag": [0, 0, 0]})))).expect("Q = 0");
    let p = MpcProblem::from_json(&with(
        "cost.P",
        Some(json!([[1, 1, 0], [1, 1, 0], [0, 0, 0]])),
    ))
    .expect("singular PSD P");
    assert!(matches!(p.terminal, Terminal::State { .. }));
}

#[test]
fn rejects_unknown_terminal_string() {
    rejects(
        &with("cost.P", Some(json!("care"))),
        "cost.P",
        &["unknown value \"care\"", "\"dare\""],
    );
    rejects(&with("cost.P", Some(json!(1))), "cost.P", &["matrix"]);
}

#[test]
fn rejects_dare_without_a_stabilizing_solution() {
    // an unstable mode (x₂ ↦ 2x₂) that no input reaches: (A, B) not stabilizable
    let mut doc = base();
    set(
        &mut doc,
        "model.A",
        Some(json!([[0.5, 0, 0], [0, 2, 0], [0, 0, 0.5]])),
    );
    set(&mut doc, "model.B", Some(json!([[1], [0], [1]])));
    set(&mut doc, "cost.P", Some(json!("dare")));
    let err = rejects(&doc, "cost.P", &["stabilizing"]);
    assert!(
        matches!(err, MpcError::NoStabilizingSolution { .. }),
        "{err:?}"
    );
}

// ---------------------------------------------------------------------------
// constraints

#[test]
fn rejects_bound_vectors_of_the_wrong_length() {
    rejects(
        &with("constraints.u_min", Some(json!([-1, -1]))),
        "constraints.u_min",
        &["length 1 (m)"],
    );
    rejects(
        &with("constraints.du_max", Some(json!([]))),
        "constraints.du_max",
        &["length 1 (m)"],
    );
    rejects(
        &with("constraints.x_max", Some(json!([1, 1]))),
        "constraints.x_max",
        &["length 3 (n)"],
    );
    rejects(
        &with("constraints.y_min", Some(json!([1]))),
        "constraints.y_min",
        &["length 2 (p)"],
    );
    rejects(
        &with("constraints.u_max", Some(json!(1))),
        "constraints.u_max",
        &["bound vector"],
    );
    rejects(
        &with("constraints", Some(json!([]))),
        "constraints",
        &["an object"],
    );
}

#[test]
fn rejects_bound_entries_that_are_not_numbers_or_null() {
    rejects(
        &with("constraints.x_min", Some(json!([-5, "inf", -5]))),
        "constraints.x_min[1]",
        &["a number or null"],
    );
    rejects(
        &with("constraints.u_max", Some(json!([[1]]))),
        "constraints.u_max[0]",
        &["a number or null"],
    );
}

#[test]
fn rejects_lower_bounds_above_upper_bounds() {
    rejects(
        &with("constraints.u_min", Some(json!([2]))),
        "constraints.u_min[0]",
        &["above"],
    );
    rejects(
        &with("constraints.du_max", Some(json!([-0.6]))),
        "constraints.du_min[0]",
        &["above"],
    );
    rejects(
        &with("constraints.x_min", Some(json!([6, null, -5]))),
        "constraints.x_min[0]",
        &["is above the upper bound"],
    );
    MpcProblem::from_json(&with("constraints.x_min", Some(json!([-5, null, 7]))))
        .expect("x_max[2] is null: no upper bound");
    rejects(
        &with("constraints.y_max", Some(json!([2, -3]))),
        "constraints.y_min[1]",
        &["above"],
    );
    MpcProblem::from_json(&with("constraints.u_min", Some(json!([1])))).expect("equal bounds");
}

#[test]
fn soft_constraints_parse() {
    let mut doc = base();
    set(
        &mut doc,
        "constraints.soft",
        Some(json!({"x": {"l1": 1}, "y": {"l2": 3.5}})),
    );
    let p = MpcProblem::from_json(&doc).expect("valid soft constraints");
    let (x, y) = (
        p.constraints.soft_x.expect("x"),
        p.constraints.soft_y.expect("y"),
    );
    assert_eq!((x.l1, x.l2, y.l1, y.l2), (1.0, 0.0, 0.0, 3.5));
}

#[test]
fn rejects_bad_soft_weights() {
    let soft = |v: Value| with("constraints.soft", Some(v));
    rejects(&soft(json!({"x": {}})), "constraints.soft.x", &["not both"]);
    rejects(
        &soft(json!({"x": {"l1": 0, "l2": 0}})),
        "constraints.soft.x",
        &["both 0"],
    );
    rejects(
        &soft(json!({"x": {"l1": -1}})),
        "constraints.soft.x.l1",
        &["≥ 0"],
    );
    rejects(
        &soft(json!({"y": {"l1": 1, "l2": -2}})),
        "constraints.soft.y.l2",
        &["≥ 0"],
    );
    rejects(
        &soft(json!({"x": {"l1": "1"}})),
        "constraints.soft.x.l1",
        &["a number"],
    );
    rejects(
        &soft(json!({"x": {"l3": 1}})),
        "constraints.soft.x.l3",
        &["unknown key"],
    );
    rejects(
        &soft(json!({"u": {"l1": 1}})),
        "constraints.soft.u",
        &["unknown key", "x, y"],
    );
    rejects(&soft(json!({"x": 5})), "constraints.soft.x", &["an object"]);
    rejects(&soft(json!([1])), "constraints.soft", &["an object"]);
}

#[test]
fn rejects_soft_weights_for_a_family_without_bounds() {
    let mut doc = base();
    set(&mut doc, "constraints.x_min", None);
    set(&mut doc, "constraints.x_max", None);
    set(&mut doc, "constraints.soft", Some(json!({"x": {"l1": 1}})));
    rejects(&doc, "constraints.soft.x", &["no finite entry"]);
    // bounds given but all null: still no bound
    set(
        &mut doc,
        "constraints.x_min",
        Some(json!([null, null, null])),
    );
    rejects(&doc, "constraints.soft.x", &["no finite entry"]);
    let mut doc = base();
    set(&mut doc, "constraints.y_min", None);
    set(&mut doc, "constraints.y_max", None);
    set(&mut doc, "constraints.soft", Some(json!({"y": {"l2": 1}})));
    rejects(&doc, "constraints.soft.y", &["no finite entry"]);
}

// ---------------------------------------------------------------------------
// x0, u_prev, references

#[test]
fn rejects_bad_initial_state_and_previous_input() {
    rejects(&with("x0", None), "x0", &["missing"]);
    rejects(
        &with("x0", Some(json!([0, 0]))),
        "x0",
        &["length 3 (n)", "2 entries"],
    );
    rejects(
        &with("x0", Some(json!([0, null, 0]))),
        "x0[1]",
        &["a number"],
    );
    rejects(
        &with("x0", Some(json!({"diag": [1]}))),
        "x0",
        &["vector of length 3"],
    );
    rejects(
        &with("u_prev", Some(json!([0, 0]))),
        "u_prev",
        &["length 1 (m)"],
    );
    let p = MpcProblem::from_json(&with("u_prev", None)).expect("u_prev is optional");
    assert_eq!(p.u_prev, DVector::zeros(1));
}

#[test]
fn rejects_bad_references() {
    rejects(
        &with(
            "reference",
            Some(json!([[1, 0, 0], [1, 0, 0], [1, 0], [1, 0, 0]])),
        ),
        "reference[2]",
        &["length 3 (n)"],
    );
    rejects(
        &with("reference", Some(json!([1, 0, 0]))),
        "reference[0]",
        &["vector of length 3"],
    );
    rejects(
        &with("reference", Some(json!({"r": 1}))),
        "reference",
        &["list of vectors"],
    );
    rejects(
        &with("reference", Some(json!([[1, 0, "a"]]))),
        "reference[0][2]",
        &["a number"],
    );
    rejects(
        &with("u_reference", Some(json!([[0], [0, 1]]))),
        "u_reference[1]",
        &["length 1 (m)"],
    );
    let p = MpcProblem::from_json(&with("reference", Some(json!([])))).expect("empty list");
    assert_eq!(p.reference_at(3), DVector::zeros(3));
    // output tracking: length p
    let mut doc = with("cost.track", Some(json!("output")));
    set(&mut doc, "cost.Q", Some(json!({"diag": [1, 1]})));
    rejects(&doc, "reference[0]", &["length 2 (p)"]);
}

// ---------------------------------------------------------------------------
// validate() on problems built in code

#[test]
fn validate_catches_inconsistent_problems_built_in_code() {
    let good = MpcProblem::from_json(&base()).expect("base");
    good.validate().expect("base validates");

    let mut p = good.clone();
    p.horizon = 0;
    assert_eq!(key_of(&p.validate().unwrap_err()), "horizon");

    let mut p = good.clone();
    p.x0 = DVector::from_vec(vec![0.0, f64::NAN, 0.0]);
    assert_eq!(key_of(&p.validate().unwrap_err()), "x0[1]");

    let mut p = good.clone();
    p.terminal = Terminal::Output { p: p.q.clone() };
    assert_eq!(
        key_of(&p.validate().unwrap_err()),
        "cost.P",
        "Output terminal with state tracking"
    );

    let mut p = good.clone();
    p.constraints.u_min = Some(DVector::from_vec(vec![f64::INFINITY]));
    assert_eq!(key_of(&p.validate().unwrap_err()), "constraints.u_min[0]");

    let mut p = good.clone();
    p.constraints.x_max = Some(DVector::from_vec(vec![1.0, f64::NAN, 1.0]));
    assert_eq!(key_of(&p.validate().unwrap_err()), "constraints.x_max[1]");

    let mut p = good.clone();
    p.r[(0, 0)] = 0.0;
    assert_eq!(key_of(&p.validate().unwrap_err()), "cost.R");

    let mut p = good.clone();
    p.model.c = None;
    assert!(key_of(&p.validate().unwrap_err()).starts_with("model.C"));

    let mut p = good.clone();
    p.constraints.soft_y = Some(mpc_qp::SoftWeights {
        l1: f64::NAN,
        l2: 1.0,
    });
    assert_eq!(key_of(&p.validate().unwrap_err()), "constraints.soft.y.l1");

    let mut p = good.clone();
    p.reference.push(DVector::zeros(2));
    assert_eq!(key_of(&p.validate().unwrap_err()), "reference[2]");

    let mut p = good;
    p.model.sample_time = Some(0.0);
    assert_eq!(key_of(&p.validate().unwrap_err()), "model.sample_time");
}

#[test]
fn dare_terminal_is_the_dare_of_the_stated_weights() {
    use mpc_qp::dare::solve_dare;
    // state tracking: DARE for (A, B, Q, R)
    let p = MpcProblem::from_json(&with("cost.P", Some(json!("dare")))).expect("stabilizable");
    let want = solve_dare(&p.model.a, &p.model.b, &p.q, &p.r, None).expect("DARE");
    assert_eq!(p.terminal, Terminal::State { p: want.p });
    // output tracking with a feedthrough: DARE for (A, B, CᵀQC, R + DᵀQD, S = CᵀQD)
    let mut doc = with("cost.P", Some(json!("dare")));
    set(&mut doc, "cost.track", Some(json!("output")));
    set(&mut doc, "cost.Q", Some(json!([[2, 0.5], [0.5, 1]])));
    set(&mut doc, "model.D", Some(json!([[0.3], [-0.1]])));
    set(&mut doc, "reference", Some(json!([[1, 0]])));
    let p = MpcProblem::from_json(&doc).expect("output tracking with DARE");
    let c = p.model.c.clone().expect("C");
    let d = p.model.d.clone().expect("D");
    let q = &p.q;
    let qx = c.transpose() * q * &c;
    let ru = &p.r + d.transpose() * q * &d;
    let s = c.transpose() * q * &d;
    let want = solve_dare(&p.model.a, &p.model.b, &qx, &ru, Some(&s)).expect("DARE");
    let Terminal::OutputDare { p: got } = &p.terminal else {
        panic!("expected OutputDare, got {:?}", p.terminal);
    };
    let rel = (got - &want.p).amax() / want.p.amax();
    assert!(
        rel < 1e-12,
        "terminal P differs from the DARE solution by {rel:e}"
    );
}

/// The largest model the reader takes, diagonal: it parses and validates
/// (definiteness by the sparse Cholesky test, no eigendecomposition; the
/// time is measured in `benches/front_door.rs`), and an indefinite weight
/// of that size is found, naming its row.
#[test]
fn a_4096_state_diagonal_model_parses_and_validates() {
    let n = mpc_qp::parse::MAX_DIMENSION;
    let list = |v: &str| vec![v; n].join(",");
    let doc = |q: &str| {
        format!(
            r#"{{"format": "mpc-problem/1",
            "model": {{"A": {{"diag": [{}]}}, "B": [{}]}},
            "horizon": 10, "cost": {{"Q": {{"diag": [{q}]}}, "R": [[1]]}},
            "x0": [{}]}}"#,
            list("0.5"),
            list("[1]"),
            list("0")
        )
    };
    let p = MpcProblem::from_json_str(&doc(&list("1"))).expect("valid");
    assert_eq!(p.n(), n);
    let mut q: Vec<&str> = vec!["1"; n];
    q[n - 7] = "-1";
    let err = MpcProblem::from_json_str(&doc(&q.join(","))).unwrap_err();
    assert_eq!(key_of(&err), "cost.Q");
    assert!(
        err.to_string().contains(&format!("({0}, {0})", n - 7)),
        "{err}"
    );
}
