//! Property tests of the `mpc-problem/1` reader (seeded, deterministic):
//! garbage text, garbage JSON and valid documents with one key replaced by
//! junk never panic; valid random problems parse, validate, keep their data
//! and can be costed.

use mpc_qp::{MpcError, MpcProblem, Terminal, Tracking};
use nalgebra::DVector;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use serde_json::{json, Map, Value};

fn config(cases: u32) -> Config {
    Config {
        cases,
        rng_seed: RngSeed::Fixed(0x6d70_632d_7172),
        failure_persistence: None,
        ..Config::default()
    }
}

// ---------------------------------------------------------------------------
// junk

const WORDS: &[&str] = &[
    "dare",
    "output",
    "outputs",
    "state",
    "continuous",
    "discrete",
    "mpc-problem/1",
    "diag",
    "",
    "NaN",
    "Infinity",
];

const KEYS: &[&str] = &[
    "format",
    "name",
    "model",
    "time",
    "sample_time",
    "A",
    "B",
    "C",
    "D",
    "horizon",
    "cost",
    "track",
    "Q",
    "R",
    "P",
    "constraints",
    "u_min",
    "u_max",
    "du_min",
    "du_max",
    "x_min",
    "x_max",
    "y_min",
    "y_max",
    "soft",
    "x",
    "y",
    "l1",
    "l2",
    "x0",
    "u_prev",
    "reference",
    "u_reference",
    "diag",
    "extra",
];

fn extreme_number() -> impl Strategy<Value = f64> {
    prop::sample::select(vec![
        0.0,
        -0.0,
        1.0,
        -1.0,
        0.5,
        1e308,
        -1e308,
        f64::MAX,
        f64::MIN,
        f64::MIN_POSITIVE,
        5e-324,
        1e16,
        -7.0,
        9_007_199_254_740_993.0,
    ])
}

fn number() -> impl Strategy<Value = Value> {
    prop_oneof![
        any::<i64>().prop_map(|i| json!(i)),
        any::<u64>().prop_map(|i| json!(i)),
        any::<f64>().prop_filter_map("finite", |f| serde_json::Number::from_f64(f)
            .map(Value::Number)),
        extreme_number().prop_map(|f| json!(f)),
        (-3i64..6).prop_map(|i| json!(i)),
    ]
}

fn leaf() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        number(),
        number(),
        "[a-zA-Z_/ ]{0,12}".prop_map(Value::String),
        prop::sample::select(WORDS).prop_map(|s| json!(s)),
    ]
}

fn key() -> impl Strategy<Value = String> {
    prop_oneof![
        prop::sample::select(KEYS).prop_map(str::to_owned),
        "[a-z_]{0,6}",
    ]
}

/// Arbitrary nested JSON.
fn junk() -> impl Strategy<Value = Value> {
    leaf().prop_recursive(4, 48, 6, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..6).prop_map(Value::Array),
            prop::collection::vec((key(), inner), 0..6)
                .prop_map(|kv| Value::Object(kv.into_iter().collect::<Map<_, _>>())),
        ]
    })
}

/// Matrix-like junk: nested arrays of random (often wrong) sizes with
/// entries that are mostly numbers, sometimes null, strings or arrays; or a
/// `diag` object of a random length.
fn shape_junk() -> impl Strategy<Value = Value> {
    let entry = prop_oneof![
        8 => number(),
        1 => Just(Value::Null),
        1 => leaf(),
        1 => prop::collection::vec(number(), 0..3).prop_map(Value::Array),
    ];
    prop_oneof![
        prop::collection::vec(prop::collection::vec(entry.clone(), 0..5), 0..5)
            .prop_map(|rows| Value::Array(rows.into_iter().map(Value::Array).collect())),
        prop::collection::vec(entry.clone(), 0..5).prop_map(Value::Array),
        prop::collection::vec(entry, 0..5).prop_map(|d| json!({ "diag": d })),
        junk(),
    ]
}

fn check_outcome(result: Result<MpcProblem, MpcError>) -> Result<(), TestCaseError> {
    match result {
        Ok(p) => {
            // whatever was accepted is a consistent problem
            prop_assert!(
                p.validate().is_ok(),
                "accepted but invalid: {:?}",
                p.validate()
            );
        }
        Err(e) => {
            // every error renders, and names something
            prop_assert!(!e.to_string().is_empty());
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------
// valid problems

#[derive(Debug, Clone)]
struct Dims {
    n: usize,
    m: usize,
    p: usize,
}

fn mat(rows: usize, cols: usize, scale: f64) -> impl Strategy<Value = Vec<Vec<f64>>> {
    prop::collection::vec(prop::collection::vec(-scale..scale, cols), rows)
}

/// L Lᵀ (+ shift·I): exactly symmetric (same products, same order), PSD.
fn gram(l: &[Vec<f64>], shift: f64) -> Vec<Vec<f64>> {
    let k = l.len();
    (0..k)
        .map(|i| {
            (0..k)
                .map(|j| {
                    let s: f64 = l[i].iter().zip(&l[j]).map(|(a, b)| a * b).sum();
                    if i == j {
                        s + shift
                    } else {
                        s
                    }
                })
                .collect()
        })
        .collect()
}

fn bounds(len: usize) -> impl Strategy<Value = (Vec<Value>, Vec<Value>, bool)> {
    prop::collection::vec((0u8..4, -3.0f64..0.0, 0.0f64..3.0), len).prop_map(|rows| {
        let mut lo = Vec::new();
        let mut hi = Vec::new();
        let mut finite = false;
        for (kind, l, h) in rows {
            let (a, b) = match kind {
                0 => (Value::Null, Value::Null),
                1 => (json!(l), Value::Null),
                2 => (Value::Null, json!(h)),
                _ => (json!(l), json!(h)),
            };
            finite |= kind != 0;
            lo.push(a);
            hi.push(b);
        }
        (lo, hi, finite)
    })
}

fn weight_json(w: Vec<Vec<f64>>, as_diag: bool) -> Value {
    if as_diag {
        let d: Vec<f64> = (0..w.len()).map(|i| w[i][i].abs()).collect();
        json!({ "diag": d })
    } else {
        json!(w)
    }
}

/// A valid random document with its dimensions.
fn valid_problem() -> impl Strategy<Value = (Value, Dims)> {
    (1usize..5, 1usize..4, 1usize..4)
        .prop_flat_map(|(n, m, p)| {
            let output = any::<bool>();
            (Just(Dims { n, m, p }), output).prop_flat_map(move |(dims, output)| {
                let q_dim = if output { dims.p } else { dims.n };
                (
                    Just((dims.clone(), output)),
                    mat(n, n, 1.0),
                    mat(n, m, 1.0),
                    (mat(p, n, 1.0), any::<bool>()),
                    prop::option::of(mat(p, m, 0.5)),
                    prop::option::of(0.01f64..1.0),
                    1usize..12,
                    (mat(q_dim, q_dim, 1.0), any::<bool>(), mat(m, m, 1.0)),
                    (0u8..3, mat(q_dim, q_dim, 1.0)),
                    (bounds(m), bounds(m), bounds(n), bounds(p)),
                    (prop::option::of((0.0f64..5.0, 0.0f64..5.0)), any::<bool>()),
                    (
                        prop::collection::vec(-1.0f64..1.0, n),
                        prop::option::of(prop::collection::vec(-1.0f64..1.0, m)),
                        prop::collection::vec(prop::collection::vec(-1.0f64..1.0, q_dim), 0..4),
                        prop::collection::vec(prop::collection::vec(-1.0f64..1.0, m), 0..3),
                    ),
                )
            })
        })
        .prop_map(
            |(
                (dims, output),
                a,
                b,
                (c, c_flag),
                d,
                ts,
                horizon,
                (lq, q_diag, lr),
                (p_kind, lp),
                bnds,
                soft,
                vecs,
            )| {
                let mut model = Map::new();
                model.insert("A".into(), json!(a));
                model.insert("B".into(), json!(b));
                let with_c = output || d.is_some() || c_flag;
                if with_c {
                    model.insert("C".into(), json!(c));
                    if let Some(d) = d {
                        model.insert("D".into(), json!(d));
                    }
                }
                if let Some(ts) = ts {
                    model.insert("time".into(), json!("continuous"));
                    model.insert("sample_time".into(), json!(ts));
                }
                let mut cost = Map::new();
                cost.insert(
                    "track".into(),
                    json!(if output { "output" } else { "state" }),
                );
                cost.insert("Q".into(), weight_json(gram(&lq, 0.0), q_diag));
                cost.insert("R".into(), weight_json(gram(&lr, 0.1), false));
                match p_kind {
                    0 => {}
                    1 => {
                        cost.insert("P".into(), json!(gram(&lp, 0.0)));
                    }
                    _ => {
                        cost.insert("P".into(), json!("dare"));
                    }
                }
                let ((ulo, uhi, _), (dlo, dhi, _), (xlo, xhi, x_fin), (ylo, yhi, y_fin)) = bnds;
                let mut cons = Map::new();
                cons.insert("u_min".into(), json!(ulo));
                cons.insert("u_max".into(), json!(uhi));
                cons.insert("du_min".into(), json!(dlo));
                cons.insert("du_max".into(), json!(dhi));
                cons.insert("x_min".into(), json!(xlo));
                cons.insert("x_max".into(), json!(xhi));
                if with_c {
                    cons.insert("y_min".into(), json!(ylo));
                    cons.insert("y_max".into(), json!(yhi));
                }
                let (soft_w, soft_family_y) = soft;
                if let Some((l1, l2)) = soft_w {
                    let fam = if soft_family_y && with_c && y_fin {
                        Some("y")
                    } else if x_fin {
                        Some("x")
                    } else {
                        None
                    };
                    if let Some(fam) = fam {
                        // at least one weight positive
                        let w = if l1 == 0.0 && l2 == 0.0 {
                            json!({ "l1": 1.0 })
                        } else {
                            json!({ "l1": l1, "l2": l2 })
                        };
                        cons.insert("soft".into(), json!({ fam: w }));
                    }
                }
                let (x0, u_prev, reference, u_reference) = vecs;
                let mut doc = json!({
                    "format": "mpc-problem/1",
                    "name": "random",
                    "model": model,
                    "horizon": horizon,
                    "cost": cost,
                    "constraints": cons,
                    "x0": x0,
                    "reference": reference,
                    "u_reference": u_reference,
                });
                if let Some(u) = u_prev {
                    doc["u_prev"] = json!(u);
                }
                (doc, dims)
            },
        )
}

/// The dotted paths (as JSON pointers) a mutation may hit.
const PATHS: &[&str] = &[
    "/format",
    "/name",
    "/model",
    "/model/A",
    "/model/B",
    "/model/C",
    "/model/D",
    "/model/time",
    "/model/sample_time",
    "/horizon",
    "/cost",
    "/cost/track",
    "/cost/Q",
    "/cost/R",
    "/cost/P",
    "/constraints",
    "/constraints/u_min",
    "/constraints/u_max",
    "/constraints/du_min",
    "/constraints/x_min",
    "/constraints/x_max",
    "/constraints/y_min",
    "/constraints/y_max",
    "/constraints/soft",
    "/constraints/soft/x",
    "/constraints/soft/x/l1",
    "/x0",
    "/u_prev",
    "/reference",
    "/reference/0",
    "/u_reference",
];

/// Replaces (or, with `None`, removes) the value at a JSON pointer whose
/// parent exists; a missing parent leaves the document as it is.
fn mutate(doc: &mut Value, pointer: &str, value: Option<Value>) {
    let (parent, last) = match pointer.rfind('/') {
        Some(i) => (&pointer[..i], &pointer[i + 1..]),
        None => return,
    };
    let target = if parent.is_empty() {
        Some(doc)
    } else {
        doc.pointer_mut(parent)
    };
    match target {
        Some(Value::Object(obj)) => match value {
            Some(v) => {
                obj.insert(last.to_owned(), v);
            }
            None => {
                obj.remove(last);
            }
        },
        Some(Value::Array(arr)) => {
            if let Ok(i) = last.parse::<usize>() {
                if i < arr.len() {
                    match value {
                        Some(v) => arr[i] = v,
                        None => {
                            arr.remove(i);
                        }
                    }
                }
            }
        }
        _ => {}
    }
}

fn rows_of(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .map(|rows| {
            rows.iter()
                .map(|r| {
                    r.as_array()
                        .map(|r| r.iter().filter_map(Value::as_f64).collect())
                        .unwrap_or_default()
                })
                .collect()
        })
        .unwrap_or_default()
}

// ---------------------------------------------------------------------------
// properties

proptest! {
    #![proptest_config(config(400))]

    #[test]
    fn garbage_text_never_panics(text in "\\PC{0,200}") {
        check_outcome(MpcProblem::from_json_str(&text))?;
    }

    #[test]
    fn garbage_json_never_panics(doc in junk()) {
        check_outcome(MpcProblem::from_json(&doc))?;
        check_outcome(MpcProblem::from_json_str(&doc.to_string()))?;
    }

    #[test]
    fn garbage_under_a_known_format_never_panics(
        mut doc in prop::collection::vec((key(), junk()), 0..10)
            .prop_map(|kv| Value::Object(kv.into_iter().collect::<Map<_, _>>())),
    ) {
        doc["format"] = json!("mpc-problem/1");
        check_outcome(MpcProblem::from_json(&doc))?;
    }
}

/// The checks of one valid random document: `Ok(true)` when every check
/// ran, `Ok(false)` for the one acceptable refusal (`"dare"` on a random
/// model without a stabilizing solution).
fn check_valid(doc: &Value, dims: &Dims) -> Result<bool, TestCaseError> {
    let problem = match MpcProblem::from_json(doc) {
        Ok(p) => p,
        // `"dare"` on a random model: the only acceptable failure is a
        // reported absence of a stabilizing solution
        Err(MpcError::NoStabilizingSolution { key, .. }) if doc["cost"]["P"] == "dare" => {
            prop_assert_eq!(key, "cost.P");
            return Ok(false);
        }
        Err(e) => {
            return Err(TestCaseError::fail(format!(
                "valid document rejected: {e}\n{doc}"
            )))
        }
    };
    prop_assert!(problem.validate().is_ok());
    prop_assert_eq!((problem.n(), problem.m()), (dims.n, dims.m));
    if doc["model"].get("C").is_some() {
        prop_assert_eq!(problem.p(), dims.p);
    }
    prop_assert_eq!(problem.horizon as u64, doc["horizon"].as_u64().unwrap_or(0));
    let output = doc["cost"]["track"] == "output";
    prop_assert_eq!(
        problem.track,
        if output {
            Tracking::Output
        } else {
            Tracking::State
        }
    );
    match (&problem.terminal, &doc["cost"]["P"]) {
        (Terminal::State { p }, Value::Null) | (Terminal::Output { p }, Value::Null) => {
            prop_assert_eq!(p, &problem.q, "default P = Q");
        }
        (Terminal::OutputDare { p }, Value::String(_)) => prop_assert_eq!(p.nrows(), dims.n),
        (Terminal::State { p }, Value::String(_)) => prop_assert_eq!(p.nrows(), dims.n),
        (Terminal::State { .. } | Terminal::Output { .. }, Value::Array(_)) => {}
        (t, pv) => return Err(TestCaseError::fail(format!("terminal {t:?} for P = {pv}"))),
    }
    // a discrete model is stored as written
    if doc["model"].get("time").is_none() {
        let a = rows_of(&doc["model"]["A"]);
        for i in 0..dims.n {
            for j in 0..dims.n {
                prop_assert_eq!(problem.model.a[(i, j)], a[i][j]);
            }
        }
    }
    // the accepted problem can be rolled out and costed (finite)
    let u = vec![DVector::from_element(dims.m, 0.1); problem.horizon];
    let x = problem.rollout(&u);
    prop_assert_eq!(x.len(), problem.horizon + 1);
    let j = problem.cost(&u);
    prop_assert!(j.is_finite() && j >= -1e-9 * j.abs().max(1.0), "cost {}", j);
    Ok(true)
}

/// Valid random problems parse, validate, keep their data and can be
/// costed; the cases refused for `"dare"` are counted, and most cases must
/// run every check.
#[test]
fn valid_random_problems_parse_and_validate() {
    let cases = 300;
    let mut runner = proptest::test_runner::TestRunner::new(config(cases));
    let (full, refused) = (std::cell::Cell::new(0u32), std::cell::Cell::new(0u32));
    runner
        .run(&valid_problem(), |(doc, dims)| {
            if check_valid(&doc, &dims)? {
                full.set(full.get() + 1);
            } else {
                refused.set(refused.get() + 1);
            }
            Ok(())
        })
        .unwrap();
    assert_eq!(full.get() + refused.get(), cases);
    assert!(
        full.get() >= cases * 9 / 10,
        "only {} of {cases} cases ran every check ({} refused for dare)",
        full.get(),
        refused.get()
    );
}

proptest! {
    #![proptest_config(config(300))]

    #[test]
    fn one_key_replaced_by_junk_never_panics(
        (doc, _dims) in valid_problem(),
        path in prop::sample::select(PATHS),
        replacement in prop::option::weighted(0.9, prop_oneof![shape_junk(), junk()]),
    ) {
        let mut doc = doc;
        mutate(&mut doc, path, replacement);
        check_outcome(MpcProblem::from_json(&doc))?;
    }

    #[test]
    fn spliced_document_text_never_panics(
        (doc, _dims) in valid_problem(),
        cut in 0.0f64..1.0,
        keep in 0.0f64..1.0,
        insert in prop_oneof![
            Just(String::new()),
            "\\PC{0,8}",
            prop::sample::select(vec!["NaN", "1e999", "-Infinity", ",", "]", "}", "\"", "{\"", "[["]).prop_map(str::to_owned),
        ],
    ) {
        let text = doc.to_string();
        let chars: Vec<char> = text.chars().collect();
        let at = (cut * chars.len() as f64) as usize;
        let resume = at + ((chars.len() - at) as f64 * keep) as usize;
        let spliced: String = chars[..at]
            .iter()
            .chain(insert.chars().collect::<Vec<_>>().iter())
            .chain(chars[resume.min(chars.len())..].iter())
            .collect();
        check_outcome(MpcProblem::from_json_str(&spliced))?;
    }

    #[test]
    fn two_keys_replaced_by_shape_junk_never_panic(
        (doc, _dims) in valid_problem(),
        edits in prop::collection::vec((prop::sample::select(PATHS), shape_junk()), 2..4),
    ) {
        let mut doc = doc;
        for (path, v) in edits {
            mutate(&mut doc, path, Some(v));
        }
        check_outcome(MpcProblem::from_json(&doc))?;
    }
}
