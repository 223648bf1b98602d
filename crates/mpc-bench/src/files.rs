//! Files for every command: reading a file, a JSON document or an
//! `mpc-problem/1` problem, writing a file or stdout, and creating an output
//! folder. Every error names the path (stdout is `<stdout>`), so a command
//! stops with a one-line message that says which file is wrong.

use std::io::Write;
use std::path::Path;

use mpc_qp::MpcProblem;
use serde::Serialize;
use serde_json::Value;

use crate::error::BenchError;

fn io_error(path: &Path, source: std::io::Error) -> BenchError {
    BenchError::Io {
        path: path.display().to_string(),
        source,
    }
}

/// The text of the file at `path`.
pub fn read_text(path: &Path) -> Result<String, BenchError> {
    std::fs::read_to_string(path).map_err(|source| io_error(path, source))
}

/// The JSON document in the file at `path`, read by
/// [`qp_backends::json::parse_document`] (duplicate keys refused); invalid
/// JSON is an input error naming the file and the key.
pub fn read_json(path: &Path) -> Result<Value, BenchError> {
    let text = read_text(path)?;
    qp_backends::json::parse_document(&text)
        .map_err(|e| BenchError::Input(format!("{}: {e}", path.display())))
}

/// The `mpc-problem/1` problem in the file at `path`; an invalid problem is
/// an input error naming the file and the key.
pub fn read_problem(path: &Path) -> Result<MpcProblem, BenchError> {
    let text = read_text(path)?;
    MpcProblem::from_json_str(&text)
        .map_err(|e| BenchError::Input(format!("{}: {e}", path.display())))
}

/// Writes `text` to the file at `path` as it is (no newline added).
pub fn write_text(path: &Path, text: &str) -> Result<(), BenchError> {
    std::fs::write(path, text).map_err(|source| io_error(path, source))
}

/// `value` as pretty-printed JSON.
pub fn pretty_json<T: Serialize + ?Sized>(value: &T) -> Result<String, BenchError> {
    serde_json::to_string_pretty(value).map_err(|e| BenchError::Input(e.to_string()))
}

/// Writes `value` as pretty-printed JSON and a final newline to the file at `path`.
pub fn write_json<T: Serialize + ?Sized>(path: &Path, value: &T) -> Result<(), BenchError> {
    write_text(path, &format!("{}\n", pretty_json(value)?))
}

/// Writes `text` and a final newline to the file at `path`, or to stdout
/// when `path` is `None`.
pub fn write_out(path: Option<&Path>, text: &str) -> Result<(), BenchError> {
    match path {
        Some(p) => write_text(p, &format!("{text}\n")),
        None => {
            let mut out = std::io::stdout().lock();
            writeln!(out, "{text}").map_err(|source| io_error(Path::new("<stdout>"), source))
        }
    }
}

/// Writes `text` to stdout as it is, ignoring a failed write (a reader that
/// closed the pipe early, as `head` does): progress lines never panic.
pub fn say(text: &str) {
    let mut out = std::io::stdout().lock();
    let _ = out.write_all(text.as_bytes());
}

/// Writes `text` and a newline to stderr, ignoring a failed write (a closed
/// pipe): a message about the run must never stop it or panic.
pub fn note(text: &str) {
    let mut err = std::io::stderr().lock();
    let _ = writeln!(err, "{text}");
}

/// Creates the folder `dir` and its parents (nothing to do when it exists).
pub fn create_dir(dir: &Path) -> Result<(), BenchError> {
    std::fs::create_dir_all(dir).map_err(|source| io_error(dir, source))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("mpc-bench-files-{}-{name}", std::process::id()))
    }

    #[test]
    fn errors_name_the_path() {
        let missing = scratch("missing.json");
        let e = read_text(&missing).unwrap_err();
        assert!(matches!(e, BenchError::Io { .. }), "{e}");
        assert!(e.to_string().contains("missing.json"), "{e}");

        let dir = scratch("dir");
        create_dir(&dir).unwrap();
        let bad = dir.join("bad.json");
        write_text(&bad, "{ not json").unwrap();
        let e = read_json(&bad).unwrap_err().to_string();
        assert!(
            e.contains("bad.json") && e.contains("not a valid JSON document"),
            "{e}"
        );
        let e = read_problem(&bad).unwrap_err().to_string();
        assert!(e.contains("bad.json"), "{e}");
        // a file where a folder should be
        assert!(matches!(create_dir(&bad), Err(BenchError::Io { .. })));
    }

    #[test]
    fn json_round_trips_with_a_final_newline() {
        let dir = scratch("json");
        create_dir(&dir).unwrap();
        let path = dir.join("doc.json");
        let doc = serde_json::json!({"format": "x", "values": [1.5, -2.0]});
        write_json(&path, &doc).unwrap();
        let text = read_text(&path).unwrap();
        assert!(text.ends_with("}\n"), "{text}");
        assert_eq!(read_json(&path).unwrap(), doc);
        write_out(Some(&path), "abc").unwrap();
        assert_eq!(read_text(&path).unwrap(), "abc\n");
    }
}
