//! The performance profile and the summary table agree: on a real run in
//! which one backend runs instances the other does not (the warm-start
//! cases: `active-set` takes a warm start, `clarabel` does not), the
//! plateau of every backend's profile equals its success rate in the
//! summary, computed over the instances it ran.

use std::path::{Path, PathBuf};

use mpc_bench::harness::metrics::{instances_run, max_finite_ratio, performance_profile};
use mpc_bench::harness::plots::profile_table;
use mpc_bench::harness::report::summarize;
use mpc_bench::harness::run::{run, RunConfig};
use mpc_bench::harness::suites::SuiteSpec;
use qp_backends::Backend;

/// Three shared samples (a QP, an MPC problem, an infeasible MPC problem) in
/// a folder suite.
fn tiny_suite() -> PathBuf {
    let dir = std::env::temp_dir()
        .join(format!("mpc-bench-profile-{}", std::process::id()))
        .join("tiny");
    std::fs::create_dir_all(&dir).unwrap();
    let samples = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/problems");
    for name in ["qp_tiny", "formats_example", "infeasible_double_integrator"] {
        for ext in ["json", "ref.json"] {
            let f = format!("{name}.{ext}");
            std::fs::copy(samples.join(&f), dir.join(&f)).unwrap();
        }
    }
    dir
}

#[test]
fn the_plateau_of_each_backend_is_its_success_rate_over_the_instances_it_ran() {
    let dir = tiny_suite();
    let mut cfg = RunConfig::quick(vec![SuiteSpec::Path(dir)]);
    cfg.repeats = 1;
    cfg.backends = vec![Backend::Clarabel, Backend::ActiveSet];
    let results = run(&cfg).unwrap();
    let warm = |b: Backend| {
        results
            .measurements
            .iter()
            .filter(|m| m.backend == b && m.warm)
            .count()
    };
    assert_eq!(warm(Backend::Clarabel), 0, "clarabel takes no warm start");
    assert!(
        warm(Backend::ActiveSet) > 0,
        "active-set runs the warm cases"
    );

    let (backends, table) = profile_table(&results);
    let plateau_at = 2.0 * max_finite_ratio(&table);
    let profile = performance_profile(&table, backends.len(), &[plateau_at]);
    let ran = instances_run(&table, backends.len());
    let summary = summarize(&results);
    for (s, b) in backends.iter().enumerate() {
        let row = summary.iter().find(|r| r.backend == *b).unwrap();
        assert_eq!(
            ran[s], row.cases,
            "{b}: the profile's denominator is the cases it ran"
        );
        assert_eq!(
            profile[s][0], row.success_rate,
            "{b}: plateau {} vs success rate {} ({} of {})",
            profile[s][0], row.success_rate, row.successes, row.cases
        );
    }
    // The exact backends solve every instance they run, the infeasible one
    // included (a certified `primal_infeasible` is a success): plateau 1.
    assert!(profile.iter().all(|p| p[0] == 1.0), "{profile:?}");
}
