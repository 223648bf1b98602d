//! Trust at the front door: every malformed or adversarial input a user's
//! pipeline may produce, run through the `mpc-bench` binary as a user runs
//! it. Each must exit 2 with one line on stderr naming the document key (or
//! the command-line flag), without a panic, and the process must stay small:
//! each run has its data memory limited to 100 MB (`RLIMIT_DATA`: heap and
//! private mappings), so an allocation past it would abort the run and fail
//! the test. The wall time of each run is printed (speed is measured in the
//! benches; the runs here are bounded by a hang guard only).

use std::io::Read;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The data memory each refused run may use.
const MEMORY_LIMIT: u64 = 100 << 20;

/// What a run of the binary did.
struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    seconds: f64,
}

/// Runs the binary with `args`, its data memory limited to
/// [`MEMORY_LIMIT`]; `close_stderr` hands it a pipe whose read end is closed
/// before it writes.
fn run_with(args: &[&str], close_stderr: bool) -> Run {
    let start = Instant::now();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_mpc-bench"));
    cmd.args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    // SAFETY: setrlimit is async-signal-safe and touches no memory of the parent.
    unsafe {
        cmd.pre_exec(|| {
            let limit = libc::rlimit {
                rlim_cur: MEMORY_LIMIT as libc::rlim_t,
                rlim_max: MEMORY_LIMIT as libc::rlim_t,
            };
            if libc::setrlimit(libc::RLIMIT_DATA, &limit) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let mut child = cmd.spawn().expect("the binary runs");
    let mut out = child.stdout.take().unwrap();
    let err = child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let err_reader = if close_stderr {
        drop(err);
        None
    } else {
        let mut err = err;
        Some(std::thread::spawn(move || {
            let mut s = String::new();
            let _ = err.read_to_string(&mut s);
            s
        }))
    };
    // A hang guard, not a speed assertion (the old behaviour was minutes).
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait") {
            break status;
        }
        if start.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    Run {
        code: status.code(),
        stdout: reader.join().unwrap(),
        stderr: err_reader.map(|h| h.join().unwrap()).unwrap_or_default(),
        seconds: start.elapsed().as_secs_f64(),
    }
}

fn scratch(tag: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mpc-bench-front-door-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{tag}.json"));
    std::fs::write(&path, text).unwrap();
    path
}

/// A refusal: exit 2 (not an abort: the run stayed within [`MEMORY_LIMIT`]),
/// one line naming `key` (and each of `says`), no panic.
#[track_caller]
fn refuses(tag: &str, args: &[&str], key: &str, says: &[&str]) -> Run {
    let r = run_with(args, false);
    eprintln!(
        "{tag}: exit {:?} in {:.3} s: {}",
        r.code,
        r.seconds,
        r.stderr.trim_end()
    );
    assert_eq!(r.code, Some(2), "{tag}: {}", r.stderr);
    let msg = r.stderr.trim_end();
    assert_eq!(msg.lines().count(), 1, "{tag}: one line: {msg:?}");
    assert!(msg.starts_with("error: "), "{tag}: {msg}");
    assert!(
        msg.contains(&format!("{key}: ")),
        "{tag}: {msg:?} should name {key}"
    );
    for s in says {
        assert!(msg.contains(s), "{tag}: {msg:?} lacks {s:?}");
    }
    assert!(!msg.contains("panicked"), "{tag}: {msg}");
    assert!(msg.chars().count() < 600, "{tag}: {} characters", msg.len());
    assert!(r.stdout.is_empty(), "{tag}: stdout {:?}", r.stdout);
    r
}

const TWO_STATE: &str = r#""model": {"A": [[1, 0.1], [0, 1]], "B": [[0], [0.1]]}"#;

fn mpc(horizon: &str, extra: &str) -> String {
    format!(
        r#"{{"format": "mpc-problem/1", {TWO_STATE}, "horizon": {horizon},
        "cost": {{"Q": {{"diag": [1, 1]}}, "R": [[1]]}}, "x0": [1, 0]{extra}}}"#
    )
}

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

#[test]
fn huge_horizons_are_refused_before_allocating() {
    let billion = scratch("billion", &mpc("1000000000", ""));
    let text = std::fs::read_to_string(&billion).unwrap();
    assert!(text.len() < 200, "a short file: {} bytes", text.len());
    for formulation in ["sparse", "condensed"] {
        refuses(
            &format!("N = 1e9 {formulation}"),
            &["solve", p(&billion), "--formulation", formulation],
            "horizon",
            &[
                "1000000000 gives a QP with",
                "the limit is 2.0 GiB",
                "set --max-memory to raise it",
            ],
        );
    }
    refuses(
        "N = 1e9 simulate",
        &["simulate", p(&billion), "--steps", "2", "--no-plots"],
        "horizon",
        &["--max-memory"],
    );
    let max = scratch("u64max", &mpc("18446744073709551615", ""));
    refuses(
        "N = 2^64 - 1",
        &["solve", p(&max)],
        "horizon",
        &["gives a QP"],
    );
    let condensed = scratch("n1e5", &mpc("100000", ""));
    refuses(
        "N = 1e5 condensed",
        &["solve", p(&condensed), "--formulation", "condensed"],
        "horizon",
        &["condensed form"],
    );
    // the same file within a raised budget is not refused for its size
    // (a tiny N keeps the run short): the flag is read
    let small = scratch("n10", &mpc("10", ""));
    refuses(
        "a budget too small for anything",
        &["solve", p(&small), "--max-memory", "1kB"],
        "horizon",
        &["the limit is 1.0 kB"],
    );
    refuses(
        "simulate --steps",
        &[
            "simulate",
            p(&small),
            "--steps",
            "1000000000000",
            "--no-plots",
        ],
        "--steps",
        &["closed-loop steps"],
    );
    refuses(
        "scenario --steps",
        &["scenario", "uav-tracking", "--steps", "1000000000000"],
        "--steps",
        &[],
    );
    refuses(
        "predict --samples",
        &["predict", p(&small), "--samples", "1000000000000"],
        "--samples",
        &[],
    );
    refuses(
        "bench --sizes",
        &["bench", "--sizes", "1000000000"],
        "--sizes",
        &[],
    );
    for command in [
        "solve",
        "simulate",
        "stability",
        "predict",
        "bench",
        "regress",
        "scenario",
    ] {
        let r = run_with(&[command, "--help"], false);
        assert!(r.stdout.contains("--max-memory"), "{command} --help");
    }
}

#[test]
fn unknown_and_duplicate_keys_are_refused() {
    for (tag, extra, key) in [
        ("misspelt", r#", "horizn": 30"#, "horizn"),
        (
            "a feature this build lacks",
            r#", "warm_start": {"from": "lqr"}"#,
            "warm_start",
        ),
        ("free text", r#", "comment": "tuned by hand""#, "comment"),
    ] {
        let path = scratch(tag, &mpc("10", extra));
        refuses(
            tag,
            &["solve", p(&path)],
            key,
            &["unknown key", "accepts format"],
        );
    }
    // metadata is accepted
    let meta = scratch(
        "meta",
        &mpc("10", r#", "description": "ok", "meta": {"by": 1}"#),
    );
    let r = run_with(&["solve", p(&meta)], false);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    // a key twice, the first one invalid
    let dup = mpc("10", "").replacen(
        r#""cost": {"Q""#,
        r#""cost": {"Q": {"diag": [-1, 1]}, "Q""#,
        1,
    );
    let path = scratch("duplicate", &dup);
    refuses(
        "duplicate Q",
        &["solve", p(&path)],
        "cost.Q",
        &["duplicate key"],
    );
    let dup_qp = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/problems/qp_tiny.json"),
    )
    .unwrap()
    .replacen(r#""q""#, r#""c": 1, "q""#, 1);
    let path = scratch("duplicate_qp", &dup_qp);
    refuses(
        "duplicate c in qp/1",
        &["solve", p(&path)],
        "c",
        &["duplicate key"],
    );
}

#[test]
fn invalid_json_numbers_name_their_key() {
    for (tag, x0, key) in [
        ("nan", "[NaN, 0]", "x0[0]"),
        ("infinity", "[0, Infinity]", "x0[1]"),
        ("out of range", "[1e999, 0]", "x0[0]"),
    ] {
        let text = mpc("10", "").replace(r#""x0": [1, 0]"#, &format!(r#""x0": {x0}"#));
        let path = scratch(tag, &text);
        refuses(
            tag,
            &["solve", p(&path)],
            key,
            &["not a valid JSON document"],
        );
    }
}

#[test]
fn messages_are_one_line_and_quote_little() {
    let newline_key = mpc("10", r#", "hori\nzon": 1"#);
    let path = scratch("newline key", &newline_key);
    refuses(
        "newline in a key",
        &["solve", p(&path)],
        "hori\\nzon",
        &["unknown key"],
    );
    let path = scratch(
        "newline format",
        &mpc("10", "").replace("mpc-problem/1", "mpc-problem/1\\nsecond line"),
    );
    refuses(
        "newline in format",
        &["solve", p(&path)],
        "format",
        &["unknown format"],
    );
    // a 30 MB string (a 100 MB one cannot be read within 100 MB at all)
    let long = "y".repeat(30_000_000);
    let path = scratch("long", &mpc("10", "").replace("mpc-problem/1", &long));
    let r = refuses(
        "a 30 MB format string",
        &["solve", p(&path)],
        "format",
        &["characters)"],
    );
    assert!(r.stderr.len() < 600);
}

#[test]
fn numerical_range_is_refused_naming_the_model() {
    // an unstable continuous model sampled every 5 s: e^40 in one step
    let text = r#"{"format": "mpc-problem/1",
      "model": {"time": "continuous", "sample_time": 5, "A": [[8, 0], [0, -1]], "B": [[1], [1]]},
      "horizon": 20, "cost": {"Q": {"diag": [1, 1]}, "R": [[1]]}, "x0": [1, 0]}"#;
    let path = scratch("unstable", text);
    for formulation in ["sparse", "condensed"] {
        refuses(
            &format!("unstable continuous {formulation}"),
            &["solve", p(&path), "--formulation", formulation],
            "model.sample_time",
            &["no correct digit"],
        );
    }
    // weights and data that would overflow the QP name their key
    for (tag, edit, key) in [
        (
            "huge Q",
            ("{\"diag\": [1, 1]}", "{\"diag\": [1e305, 1e305]}"),
            "cost.Q",
        ),
        ("huge x0", ("\"x0\": [1, 0]", "\"x0\": [1e200, 0]"), "x0"),
        (
            "huge reference",
            (
                "\"x0\": [1, 0]",
                "\"x0\": [1, 0], \"reference\": [[1e250, 0]]",
            ),
            "reference",
        ),
    ] {
        let path = scratch(tag, &mpc("10", "").replace(edit.0, edit.1));
        refuses(
            tag,
            &["solve", p(&path), "--formulation", "condensed"],
            key,
            &[],
        );
    }
}

fn backends() -> Vec<&'static str> {
    let mut b = vec![
        "clarabel",
        "newton",
        "newton-pd",
        "subgradient",
        "subgradient-pd",
        "active-set",
    ];
    if cfg!(feature = "osqp") {
        b.push("osqp");
    }
    b
}

#[test]
fn nonconvex_and_empty_qps_are_refused_by_every_backend() {
    // P = [[1, 2], [2, 1]]: eigenvalues 3 and −1
    let nonconvex = r#"{"format": "qp/1", "n": 2, "m": 1,
      "P": {"rows": [0, 0, 1], "cols": [0, 1, 1], "vals": [1, 2, 1]}, "q": [0, 0],
      "A": {"rows": [0, 0], "cols": [0, 1], "vals": [1, 1]}, "l": [-1], "u": [1]}"#;
    let path = scratch("nonconvex", nonconvex);
    let empty = r#"{"format": "qp/1", "n": 0, "m": 2,
      "P": {"rows": [], "cols": [], "vals": []}, "q": [],
      "A": {"rows": [], "cols": [], "vals": []}, "l": [null, null], "u": [null, null]}"#;
    let empty_path = scratch("empty", empty);
    for backend in backends() {
        refuses(
            &format!("nonconvex {backend}"),
            &["solve", p(&path), "--backend", backend],
            "P",
            &["not convex", "smallest eigenvalue is -1.000000e0"],
        );
        refuses(
            &format!("n = 0 {backend}"),
            &["solve", p(&empty_path), "--backend", backend],
            "n",
            &["no variables"],
        );
    }
}

#[test]
fn a_closed_stderr_is_not_a_panic() {
    let path = scratch("closed", &mpc("10", r#", "horizn": 3"#));
    let r = run_with(&["solve", p(&path)], true);
    assert_eq!(r.code, Some(2), "exit code with stderr closed");
    // a valid run with stderr closed is a normal run
    let ok = scratch("ok", &mpc("10", ""));
    let r = run_with(&["solve", p(&ok)], true);
    assert_eq!(r.code, Some(0));
    assert!(r.stdout.contains("\"status\": \"solved\""), "{}", r.stdout);
}
