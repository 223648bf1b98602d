//! `regress` in-process on a tiny suite (two shared samples in a folder):
//! a fresh baseline passes (three re-runs: the cases are deterministic), a
//! baseline edited to a better gap than the code reaches fails and names the
//! case, and a baseline edited to a better status fails likewise.

use std::path::{Path, PathBuf};

use mpc_bench::harness::regress::{compare, regress, Baseline, Tolerances};
use mpc_bench::harness::run::{run, RunConfig};
use mpc_bench::harness::suites::SuiteSpec;
use qp_backends::Status;

fn tiny_suite() -> PathBuf {
    let dir = std::env::temp_dir()
        .join(format!("mpc-bench-regress-{}", std::process::id()))
        .join("tiny");
    std::fs::create_dir_all(&dir).unwrap();
    let samples = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/problems");
    for f in [
        "qp_tiny.json",
        "qp_tiny.ref.json",
        "formats_example.json",
        "formats_example.ref.json",
    ] {
        std::fs::copy(samples.join(f), dir.join(f)).unwrap();
    }
    dir
}

fn config(dir: &Path) -> RunConfig {
    let mut c = RunConfig::quick(vec![SuiteSpec::Path(dir.to_path_buf())]);
    c.repeats = 1;
    c
}

#[test]
fn regress_passes_on_a_fresh_baseline_and_names_the_regressed_case() {
    let dir = tiny_suite();
    let cfg = config(&dir);
    let first = run(&cfg).unwrap();
    // Every built backend on the QP and on both formulations of the MPC
    // problem, except that a backend needing a staged QP runs on the sparse
    // form only and is skipped, with its reason, on the other two.
    let built = qp_backends::Backend::built();
    let nb = built.len();
    let staged = built
        .iter()
        .filter(|b| b.capabilities().needs_stages)
        .count();
    assert_eq!(
        first.measurements.iter().filter(|m| !m.warm).count(),
        3 * nb - 2 * staged
    );
    assert_eq!(first.skipped.len(), 2 * staged, "{:?}", first.skipped);
    assert!(first
        .skipped
        .iter()
        .all(|s| s.contains("needs a staged QP")));
    let baseline = Baseline::from_results(&cfg, &first);
    assert_eq!(baseline.cases.len(), first.measurements.len());

    // The baseline file round-trips.
    let file = dir.parent().unwrap().join("baseline.json");
    baseline.write(&file).unwrap();
    let read = Baseline::read(&file).unwrap();
    assert_eq!(read, baseline);

    // Fresh baseline: no regression, three times over.
    let tol = Tolerances::default();
    for _ in 0..3 {
        let (_, rep) = regress(&read, None, None, &tol, false, mpc_qp::DEFAULT_MAX_MEMORY).unwrap();
        assert!(rep.regressions.is_empty(), "{:?}", rep.regressions);
        assert_eq!(rep.checked, baseline.cases.len());
    }

    // A gap better than the code reaches: pick the largest gap above 1e-7.
    let (key, gap) = baseline
        .cases
        .iter()
        .filter_map(|(k, c)| c.gap.map(|g| (k.clone(), g)))
        .filter(|(_, g)| *g > 1e-7)
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .expect("some case has a gap above 1e-7 (a fixed-budget subgradient solve)");
    let mut edited = baseline.clone();
    edited.cases.get_mut(&key).unwrap().gap = Some(gap / 1000.0);
    let rep = compare(&edited, &first, &tol, None);
    assert_eq!(rep.regressions.len(), 1, "{:?}", rep.regressions);
    assert_eq!(rep.regressions[0].key, key);
    assert!(rep.regressions[0].to_string().contains(&key));
    assert!(
        rep.regressions[0].reason.starts_with("gap"),
        "{}",
        rep.regressions[0].reason
    );

    // A better status than the code reaches.
    let (key, _) = baseline
        .cases
        .iter()
        .find(|(_, c)| c.status == Status::MaxIterations)
        .expect("a fixed-budget solve ends at max_iterations");
    let mut edited = baseline.clone();
    edited.cases.get_mut(key).unwrap().status = Status::Solved;
    let (_, rep) = regress(&edited, None, None, &tol, false, mpc_qp::DEFAULT_MAX_MEMORY).unwrap();
    assert_eq!(rep.regressions.len(), 1, "{:?}", rep.regressions);
    assert_eq!(&rep.regressions[0].key, key);
    assert!(rep.regressions[0]
        .reason
        .contains("status solved → max_iterations"));

    // A case the run no longer produces is a regression too.
    let mut edited = baseline.clone();
    let some = edited.cases.values().next().copied().unwrap();
    edited
        .cases
        .insert("tiny/qp_tiny/clarabel/condensed/cold".into(), some);
    let rep = compare(&edited, &first, &tol, None);
    assert_eq!(rep.regressions.len(), 1);
    assert_eq!(rep.regressions[0].reason, "missing from this run");
}
