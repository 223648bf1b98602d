//! Reading and writing the `qp/1` and `qp-solution/1` JSON documents.
//!
//! `qp/1` (see `docs/formats.md`): `format`, optional `name`, `n`, `m`, `P` and
//! `A` as 0-based triplets `{rows, cols, vals}` with duplicates summed (`P`
//! upper triangle only), `q`, optional `c` (default 0), and bound vectors `l`,
//! `u` whose `null` entries mean unbounded, and the free metadata
//! `description` (a string) and `meta` (any object). Every other key is
//! refused, at the top level and inside `P` and `A`; the text is read by
//! [`crate::json::parse_document`] (duplicate keys refused, invalid JSON
//! located by key). Every malformed input is an error that names the key.

use serde::Serialize;
use serde_json::{Map, Value};

use crate::csc::CscMatrix;
use crate::error::QpError;
use crate::json::{parse_document, quote, DOCUMENT_KEY};
use crate::qp::Qp;
use crate::solution::{SolveSummary, Status};

/// The `format` string of a QP document.
pub const QP_FORMAT: &str = "qp/1";
/// The `format` string of a QP solution document.
pub const QP_SOLUTION_FORMAT: &str = "qp-solution/1";

fn err(key: impl Into<String>, reason: impl Into<String>) -> QpError {
    QpError::Format {
        key: key.into(),
        reason: reason.into(),
    }
}

/// The keys a `qp/1` document accepts.
pub const QP_KEYS: &[&str] = &[
    "format",
    "name",
    "description",
    "meta",
    "n",
    "m",
    "P",
    "q",
    "c",
    "A",
    "l",
    "u",
];

/// The keys of a triplet matrix (`P`, `A`).
const TRIPLET_KEYS: &[&str] = &["rows", "cols", "vals"];

/// Reads a `qp/1` document from JSON text (through
/// [`crate::json::parse_document`]: duplicate keys refused, invalid JSON
/// located by key).
pub fn qp_from_json_str(text: &str) -> Result<Qp, QpError> {
    qp_from_json(&parse_document(text)?)
}

/// An error naming the first key of `obj` outside `allowed`.
fn refuse_unknown(obj: &Map<String, Value>, parent: &str, allowed: &[&str]) -> Result<(), QpError> {
    match obj.keys().find(|k| !allowed.contains(&k.as_str())) {
        None => Ok(()),
        Some(extra) => {
            let key = crate::json::key_text(extra);
            let (path, owner) = if parent.is_empty() {
                (key, "a qp/1 document".to_string())
            } else {
                (format!("{parent}.{key}"), parent.to_string())
            };
            Err(err(
                path,
                format!("unknown key; {owner} accepts {}", allowed.join(", ")),
            ))
        }
    }
}

/// Reads a `qp/1` document from a parsed JSON value.
pub fn qp_from_json(v: &Value) -> Result<Qp, QpError> {
    let obj = v
        .as_object()
        .ok_or_else(|| err(DOCUMENT_KEY, "expected a JSON object"))?;
    match obj.get("format") {
        Some(Value::String(s)) if s == QP_FORMAT => {}
        Some(Value::String(s)) => {
            return Err(err(
                "format",
                format!("unknown format {}, expected \"{QP_FORMAT}\"", quote(s)),
            ))
        }
        Some(_) => return Err(err("format", "expected a string")),
        None => return Err(err("format", "missing required key")),
    }
    refuse_unknown(obj, "", QP_KEYS)?;
    let name = match obj.get("name") {
        None | Some(Value::Null) => String::new(),
        Some(Value::String(s)) => s.clone(),
        Some(_) => return Err(err("name", "expected a string")),
    };
    match obj.get("description") {
        None | Some(Value::Null) | Some(Value::String(_)) => {}
        Some(_) => return Err(err("description", "expected a string (free text)")),
    }
    match obj.get("meta") {
        None | Some(Value::Null) | Some(Value::Object(_)) => {}
        Some(_) => return Err(err("meta", "expected an object (free metadata)")),
    }
    let n = get_usize(obj, "n")?;
    let m = get_usize(obj, "m")?;
    let q = get_number_vec(obj, "q", Some(n))?;
    let c = match obj.get("c") {
        None | Some(Value::Null) => 0.0,
        Some(x) => number(x).ok_or_else(|| err("c", "expected a finite number"))?,
    };
    let p = get_triplets(obj, "P", n, n)?;
    if let Some((row, col, _)) = p.triplets().find(|&(i, j, _)| i > j) {
        return Err(err(
            "P",
            format!("entry ({row}, {col}) is below the diagonal; list the upper triangle only"),
        ));
    }
    let a = get_triplets(obj, "A", m, n)?;
    let l = get_bound_vec(obj, "l", m, f64::NEG_INFINITY)?;
    let u = get_bound_vec(obj, "u", m, f64::INFINITY)?;
    for i in 0..m {
        if l[i] > u[i] {
            return Err(err(
                format!("l[{i}]"),
                format!(
                    "lower bound {} is above the upper bound u[{i}] = {}",
                    l[i], u[i]
                ),
            ));
        }
    }
    Ok(Qp::new(p, q, c, a, l, u)?.with_name(name))
}

fn number(v: &Value) -> Option<f64> {
    v.as_f64().filter(|x| x.is_finite())
}

fn get_usize(obj: &Map<String, Value>, key: &str) -> Result<usize, QpError> {
    let v = obj
        .get(key)
        .ok_or_else(|| err(key, "missing required key"))?;
    v.as_u64()
        .and_then(|x| usize::try_from(x).ok())
        .ok_or_else(|| err(key, "expected a nonnegative integer"))
}

fn get_number_vec(
    obj: &Map<String, Value>,
    key: &str,
    len: Option<usize>,
) -> Result<Vec<f64>, QpError> {
    let arr = obj
        .get(key)
        .ok_or_else(|| err(key, "missing required key"))?
        .as_array()
        .ok_or_else(|| err(key, "expected an array of numbers"))?;
    if let Some(len) = len {
        if arr.len() != len {
            return Err(err(
                key,
                format!("expected an array of length {len}, got {}", arr.len()),
            ));
        }
    }
    arr.iter()
        .enumerate()
        .map(|(i, x)| {
            number(x).ok_or_else(|| err(format!("{key}[{i}]"), "expected a finite number"))
        })
        .collect()
}

fn get_bound_vec(
    obj: &Map<String, Value>,
    key: &str,
    len: usize,
    inf: f64,
) -> Result<Vec<f64>, QpError> {
    let arr = obj
        .get(key)
        .ok_or_else(|| err(key, "missing required key"))?
        .as_array()
        .ok_or_else(|| err(key, "expected an array of numbers or null"))?;
    if arr.len() != len {
        return Err(err(
            key,
            format!("expected an array of length m = {len}, got {}", arr.len()),
        ));
    }
    arr.iter()
        .enumerate()
        .map(|(i, x)| match x {
            Value::Null => Ok(inf),
            _ => number(x)
                .ok_or_else(|| err(format!("{key}[{i}]"), "expected a finite number or null")),
        })
        .collect()
}

fn get_index_vec(obj: &Map<String, Value>, key: &str, sub: &str) -> Result<Vec<usize>, QpError> {
    let path = format!("{key}.{sub}");
    let arr = obj
        .get(sub)
        .ok_or_else(|| err(path.clone(), "missing required key"))?
        .as_array()
        .ok_or_else(|| err(path.clone(), "expected an array of nonnegative integers"))?;
    arr.iter()
        .enumerate()
        .map(|(i, x)| {
            x.as_u64()
                .and_then(|x| usize::try_from(x).ok())
                .ok_or_else(|| err(format!("{path}[{i}]"), "expected a nonnegative integer"))
        })
        .collect()
}

fn get_triplets(
    obj: &Map<String, Value>,
    key: &'static str,
    nrows: usize,
    ncols: usize,
) -> Result<CscMatrix, QpError> {
    let t = obj
        .get(key)
        .ok_or_else(|| err(key, "missing required key"))?
        .as_object()
        .ok_or_else(|| {
            err(
                key,
                "expected an object {\"rows\": [...], \"cols\": [...], \"vals\": [...]}",
            )
        })?;
    refuse_unknown(t, key, TRIPLET_KEYS)?;
    let rows = get_index_vec(t, key, "rows")?;
    let cols = get_index_vec(t, key, "cols")?;
    let vals = get_number_vec(t, "vals", None).map_err(|e| match e {
        QpError::Format { key: k, reason } => err(format!("{key}.{k}"), reason),
        other => other,
    })?;
    if rows.len() != cols.len() || rows.len() != vals.len() {
        return Err(err(
            key,
            format!(
                "rows, cols and vals must have one length (got {}, {}, {})",
                rows.len(),
                cols.len(),
                vals.len()
            ),
        ));
    }
    for (k, (&i, &j)) in rows.iter().zip(&cols).enumerate() {
        if i >= nrows || j >= ncols {
            return Err(err(
                format!("{key}.rows[{k}]"),
                format!("entry ({i}, {j}) is outside the {nrows}×{ncols} shape"),
            ));
        }
    }
    CscMatrix::from_triplets(key, nrows, ncols, &rows, &cols, &vals)
}

fn bound_json(x: f64) -> Value {
    if x.is_finite() {
        Value::from(x)
    } else {
        Value::Null
    }
}

/// Writes a QP as a `qp/1` document (triplets in CSC storage order).
pub fn qp_to_json(qp: &Qp) -> Value {
    let trip = |mat: &CscMatrix| {
        let (mut r, mut c, mut v) = (Vec::new(), Vec::new(), Vec::new());
        for (i, j, x) in mat.triplets() {
            r.push(i);
            c.push(j);
            v.push(x);
        }
        serde_json::json!({"rows": r, "cols": c, "vals": v})
    };
    serde_json::json!({
        "format": QP_FORMAT,
        "name": qp.name(),
        "n": qp.n(),
        "m": qp.m(),
        "P": trip(qp.p()),
        "q": qp.q(),
        "c": qp.c(),
        "A": trip(qp.a()),
        "l": qp.l().iter().map(|&x| bound_json(x)).collect::<Vec<_>>(),
        "u": qp.u().iter().map(|&x| bound_json(x)).collect::<Vec<_>>(),
    })
}

/// A `qp-solution/1` document.
#[derive(Debug, Clone, Serialize)]
pub struct QpSolutionDoc {
    /// Always `"qp-solution/1"`.
    pub format: &'static str,
    /// The problem's name.
    pub problem: String,
    /// The backend's name.
    pub backend: String,
    /// How the solve ended.
    pub status: Status,
    /// ½zᵀPz + qᵀz + c, `null` without a solution.
    pub objective: Option<f64>,
    /// Primal solution, `null` without a solution.
    pub z: Option<Vec<f64>>,
    /// Multipliers (OSQP's sign convention), `null` without a solution.
    pub y: Option<Vec<f64>>,
    /// Iterations.
    pub iterations: usize,
    /// Setup seconds.
    pub setup_time_s: f64,
    /// Solve seconds.
    pub solve_time_s: f64,
    /// Primal residual (∞-norm), computed by the engine.
    pub primal_residual: Option<f64>,
    /// Dual residual (∞-norm), computed by the engine.
    pub dual_residual: Option<f64>,
    /// Whether the returned point is a polished one (an exact solve on the
    /// guessed active set; [`SolveSummary::polished`]).
    pub polished: bool,
    /// The subgradient certificate (54) on the optimality gap, when the
    /// backend gives one (`null` when its feasible set is unbounded).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gap_bound: Option<Option<f64>>,
    /// Why the status was downgraded to `numerical_error` (a returned point
    /// or objective that is not finite); absent otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
}

impl QpSolutionDoc {
    /// Builds the document from a solve summary and the solution vectors.
    /// `gap_bound` is `Some(..)` for backends that report the certificate.
    pub fn new(
        qp: &Qp,
        backend: &str,
        summary: &SolveSummary,
        z: &[f64],
        y: &[f64],
        gap_bound: Option<Option<f64>>,
    ) -> Self {
        // Budget-limited solves keep their best iterate (reported with its status).
        let mut has = summary.status.has_usable_point(z);
        let finite = |x: f64| if x.is_finite() { Some(x) } else { None };
        let mut status = summary.status;
        let mut message = None;
        // never a solved status with a non-finite objective or point
        let all_finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        if has && !(summary.objective.is_finite() && all_finite(z) && all_finite(y)) {
            message = Some(format!(
                "the backend returned {} with a non-finite objective, point or multiplier",
                summary.status.as_str()
            ));
            status = Status::NumericalError;
            has = false;
        }
        Self {
            format: QP_SOLUTION_FORMAT,
            problem: qp.name().to_string(),
            backend: backend.to_string(),
            status,
            objective: if has { finite(summary.objective) } else { None },
            z: has.then(|| z.to_vec()),
            y: has.then(|| y.to_vec()),
            iterations: summary.iterations,
            setup_time_s: summary.setup_time_s,
            solve_time_s: summary.solve_time_s,
            primal_residual: finite(summary.primal_residual),
            dual_residual: finite(summary.dual_residual),
            polished: summary.polished,
            gap_bound,
            message,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TINY: &str = r#"{"format": "qp/1", "name": "tiny", "n": 2, "m": 3,
      "P": {"rows": [0, 0, 1], "cols": [0, 1, 1], "vals": [4, 1, 2]},
      "q": [1, 1], "c": 0,
      "A": {"rows": [0, 0, 1, 2], "cols": [0, 1, 0, 1], "vals": [1, 1, 1, 1]},
      "l": [1, 0, 0], "u": [1, 0.7, 0.7]}"#;

    #[test]
    fn reads_the_formats_example_and_round_trips() {
        let qp = qp_from_json_str(TINY).unwrap();
        assert_eq!((qp.n(), qp.m(), qp.name()), (2, 3, "tiny"));
        assert!((qp.objective(&[0.3, 0.7]) - 1.88).abs() < 1e-12);
        let back = qp_from_json(&qp_to_json(&qp)).unwrap();
        assert_eq!(back, qp);
    }

    #[test]
    fn a_non_finite_solved_result_is_a_numerical_error() {
        let qp = qp_from_json_str(TINY).unwrap();
        let summary = |objective: f64| SolveSummary {
            status: Status::Solved,
            objective,
            iterations: 3,
            setup_time_s: 0.0,
            solve_time_s: 0.0,
            primal_residual: 0.0,
            dual_residual: 0.0,
            gap_bound: None,
            polished: false,
        };
        let ok = QpSolutionDoc::new(&qp, "x", &summary(1.88), &[0.3, 0.7], &[0.0; 3], None);
        assert_eq!((ok.status, ok.message.is_none()), (Status::Solved, true));
        for (objective, z) in [(f64::INFINITY, [0.3, 0.7]), (1.88, [f64::NAN, 0.7])] {
            let doc = QpSolutionDoc::new(&qp, "x", &summary(objective), &z, &[0.0; 3], None);
            assert_eq!(doc.status, Status::NumericalError);
            assert!(doc.objective.is_none() && doc.z.is_none(), "{doc:?}");
            assert!(doc.message.as_deref().unwrap().contains("non-finite"));
        }
    }

    #[test]
    fn metadata_is_accepted_and_ignored() {
        let text = TINY.replace(
            "\"c\": 0",
            "\"c\": 0, \"description\": \"the tiny QP\", \"meta\": {\"source\": [1, {}]}",
        );
        assert_eq!(
            qp_from_json_str(&text).unwrap(),
            qp_from_json_str(TINY).unwrap()
        );
    }

    #[test]
    fn errors_name_the_key() {
        let cases = [
            (TINY.replace("\"qp/1\"", "\"qp/2\""), "format"),
            (TINY.replace("\"n\": 2,", ""), "n"),
            (TINY.replace("\"q\": [1, 1]", "\"q\": [1]"), "q"),
            (
                TINY.replace("\"l\": [1, 0, 0]", "\"l\": [1, 0, 0.8]"),
                "l[2]",
            ),
            (
                TINY.replace(
                    "\"rows\": [0, 0, 1], \"cols\": [0, 1, 1]",
                    "\"rows\": [0, 1, 1], \"cols\": [0, 0, 1]",
                ),
                "P",
            ),
            (TINY.replace("\"vals\": [4, 1, 2]", "\"vals\": [4, 1]"), "P"),
            (
                TINY.replace("\"u\": [1, 0.7, 0.7]", "\"u\": [1, \"x\", 0.7]"),
                "u[1]",
            ),
            // unknown keys, at the top level and inside a matrix
            (TINY.replace("\"c\": 0", "\"c\": 0, \"cc\": 1"), "cc"),
            (
                TINY.replace("\"vals\": [4, 1, 2]", "\"vals\": [4, 1, 2], \"val\": []"),
                "P.val",
            ),
            // duplicate keys, and JSON that cannot hold a number
            (TINY.replace("\"c\": 0", "\"c\": 0, \"q\": [1, 1]"), "q"),
            (TINY.replace("\"q\": [1, 1]", "\"q\": [1, NaN]"), "q[1]"),
            (TINY.replace("\"c\": 0", "\"c\": 1e999"), "c"),
            (TINY.replace("\"c\": 0", "\"meta\": 3"), "meta"),
        ];
        for (text, key) in cases {
            match qp_from_json_str(&text) {
                Err(QpError::Format { key: k, .. }) => assert_eq!(k, key, "{text}"),
                other => panic!("expected a format error at {key}, got {other:?}"),
            }
        }
    }
}
