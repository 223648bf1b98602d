//! From documents to benchmark problems: one `mpc-problem/1` or `qp/1`
//! document with its optional reference, and the data sets read by path —
//! a data set with a `manifest.json` (suites `maros-meszaros`, `qp-mpc`)
//! and a folder of problem files (`--suite PATH`).

use std::path::{Path, PathBuf};

use mpc_qp::MpcProblem;
use qp_backends::Status;
use serde_json::Value;

use super::types::{BenchProblem, BuiltinSuite, ProblemData, RefSource, Reference};
use crate::error::BenchError;
use crate::files::read_json;

/// An input error with message `e`.
pub(crate) fn input(e: impl std::fmt::Display) -> BenchError {
    BenchError::Input(e.to_string())
}

/// A built-in `mpc-problem/1` document as a problem of `suite` (no reference:
/// the harness solves for one).
pub(crate) fn mpc(suite: &str, doc: Value) -> Result<BenchProblem, BenchError> {
    let problem = MpcProblem::from_json(&doc).map_err(|e| input(format!("{suite}: {e}")))?;
    Ok(BenchProblem {
        suite: suite.to_string(),
        name: problem.name.clone(),
        data: ProblemData::Mpc(Box::new(problem)),
        reference: None,
        scaling: None,
    })
}

/// A problem document (either format) with its optional reference document.
pub(crate) fn from_documents(
    suite: &str,
    name: &str,
    doc: &Value,
    reference: Option<&Value>,
) -> Result<BenchProblem, BenchError> {
    let format = doc.get("format").and_then(Value::as_str).unwrap_or("");
    let (data, value_key) = match format {
        qp_backends::io::QP_FORMAT => {
            let qp = qp_backends::io::qp_from_json(doc).map_err(|e| input(format!("{suite}/{name}: {e}")))?;
            (ProblemData::Qp(Box::new(qp)), "objective")
        }
        mpc_qp::parse::FORMAT => {
            let pb = MpcProblem::from_json(doc).map_err(|e| input(format!("{suite}/{name}: {e}")))?;
            (ProblemData::Mpc(Box::new(pb)), "cost")
        }
        other => {
            return Err(input(format!(
                "{suite}/{name}: format: unknown format \"{other}\", expected \"qp/1\" or \"mpc-problem/1\""
            )))
        }
    };
    let reference = match reference {
        None => None,
        Some(r) => {
            let status = r
                .get("status")
                .and_then(Value::as_str)
                .and_then(Status::parse)
                .ok_or_else(|| {
                    input(format!(
                        "{suite}/{name}.ref.json: status: expected a status name"
                    ))
                })?;
            Some(Reference {
                status,
                value: r.get(value_key).and_then(Value::as_f64),
                source: RefSource::RefFile,
            })
        }
    };
    Ok(BenchProblem {
        suite: suite.to_string(),
        name: name.to_string(),
        data,
        reference,
        scaling: None,
    })
}

/// A manifest entry: name, file, n + m, reference objective.
type ManifestEntry = (String, String, usize, Option<f64>);

fn manifest_values(dir: &Path) -> Result<Vec<ManifestEntry>, BenchError> {
    let path = dir.join("manifest.json");
    let v = read_json(&path)?;
    let arr = v.as_array().ok_or_else(|| {
        input(format!(
            "{}: expected a JSON array of problems",
            path.display()
        ))
    })?;
    arr.iter()
        .enumerate()
        .map(|(i, e)| {
            let name = e.get("name").and_then(Value::as_str).ok_or_else(|| {
                input(format!("{}: [{i}].name: expected a string", path.display()))
            })?;
            let file = e.get("file").and_then(Value::as_str).unwrap_or(name);
            let size = e.get("n").and_then(Value::as_u64).unwrap_or(0)
                + e.get("m").and_then(Value::as_u64).unwrap_or(0);
            Ok((
                name.to_string(),
                file.to_string(),
                size as usize,
                e.get("objective_ref").and_then(Value::as_f64),
            ))
        })
        .collect()
}

/// A data set with a `manifest.json` (`[{name, file, n, m, objective_ref}]`).
/// Quick: at most 8 problems with n + m ≤ 1000, evenly spread through the
/// manifest; full: every problem with n + m ≤ 20000.
pub fn manifest_suite(
    suite: &str,
    dir: &Path,
    full: bool,
) -> Result<Vec<BenchProblem>, BenchError> {
    if !dir.is_dir() {
        return Err(input(format!(
            "suite {suite}: no data folder at {}",
            dir.display()
        )));
    }
    let mut entries = manifest_values(dir)?;
    entries.sort_by(|a, b| a.0.cmp(&b.0));
    let limit = if full { 20_000 } else { 1000 };
    entries.retain(|e| e.2 <= limit);
    if !full && entries.len() > 8 {
        let k = entries.len();
        entries = (0..8).map(|i| entries[i * k / 8].clone()).collect();
    }
    entries
        .into_iter()
        .map(|(name, file, _, value)| {
            let doc = read_json(&dir.join(&file))?;
            let mut p = from_documents(suite, &name, &doc, None)?;
            p.reference = value.map(|v| Reference {
                status: Status::Solved,
                value: Some(v),
                source: RefSource::Manifest,
            });
            Ok(p)
        })
        .collect()
}

/// Every `*.json` problem file of a folder (not `*.ref.json`, not
/// `manifest.json`), sorted by name, with `NAME.ref.json` or the folder's
/// manifest value as reference when there is one.
pub fn folder(suite: &str, dir: &Path) -> Result<Vec<BenchProblem>, BenchError> {
    if !dir.is_dir() {
        let names: Vec<&str> = BuiltinSuite::ALL.iter().map(|b| b.name()).collect();
        return Err(input(format!(
            "--suite {}: not a built-in suite ({}) and no folder at that path",
            dir.display(),
            names.join(", ")
        )));
    }
    let manifest = if dir.join("manifest.json").is_file() {
        manifest_values(dir)?
    } else {
        Vec::new()
    };
    let read = std::fs::read_dir(dir).map_err(|source| BenchError::Io {
        path: dir.display().to_string(),
        source,
    })?;
    let mut files: Vec<PathBuf> = read
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let n = p
                .file_name()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default();
            n.ends_with(".json") && !n.ends_with(".ref.json") && n != "manifest.json"
        })
        .collect();
    files.sort();
    let mut out = Vec::new();
    for f in files {
        let stem = f
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        let doc = read_json(&f)?;
        let ref_path = dir.join(format!("{stem}.ref.json"));
        let r = if ref_path.is_file() {
            Some(read_json(&ref_path)?)
        } else {
            None
        };
        let mut p = from_documents(suite, &stem, &doc, r.as_ref())?;
        if p.reference.is_none() {
            if let Some(v) = manifest
                .iter()
                .find(|e| e.0 == stem || e.1 == format!("{stem}.json"))
                .and_then(|e| e.3)
            {
                p.reference = Some(Reference {
                    status: Status::Solved,
                    value: Some(v),
                    source: RefSource::Manifest,
                });
            }
        }
        out.push(p);
    }
    if out.is_empty() {
        return Err(input(format!(
            "--suite {}: the folder holds no problem files (*.json)",
            dir.display()
        )));
    }
    Ok(out)
}
