//! The harness's metrics against hand computations, its suites' rules, and
//! its errors on bad input.

use mpc_bench::harness::metrics::{
    fit_power_law, gap, instances_run, max_finite_ratio, performance_profile, performance_ratios,
    shifted_geometric_mean, success, ProfileEntry, TimeStats,
};
use mpc_bench::harness::regress::{status_rank, status_regressed};
use mpc_bench::harness::run::{perturbed_x0, RunConfig};
use mpc_bench::harness::suites::{self, ProblemData, SuiteSpec};
use mpc_bench::BenchError;
use qp_backends::Status;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

#[test]
fn shifted_geometric_mean_matches_hand_values() {
    // exp((ln 2 + ln 4) / 2) − 1 = √8 − 1.
    let v = shifted_geometric_mean(&[1.0, 3.0], 1.0).unwrap();
    assert!(close(v, 8f64.sqrt() - 1.0, 1e-15), "{v}");
    // The report's shift, 10 ms: √(0.02 · 0.04) − 0.01.
    let v = shifted_geometric_mean(&[0.01, 0.03], 0.01).unwrap();
    assert!(close(v, 0.0008f64.sqrt() - 0.01, 1e-14), "{v}");
    // A single value is itself; equal values are themselves.
    assert!(close(
        shifted_geometric_mean(&[0.25], 0.01).unwrap(),
        0.25,
        1e-15
    ));
    assert!(close(
        shifted_geometric_mean(&[0.5, 0.5, 0.5], 0.01).unwrap(),
        0.5,
        1e-15
    ));
    // Zeros are allowed (the shift keeps the logarithm finite).
    assert!(shifted_geometric_mean(&[0.0, 0.0], 0.01).unwrap().abs() < 1e-15);
    assert_eq!(shifted_geometric_mean(&[], 0.01), None);
    assert_eq!(shifted_geometric_mean(&[1.0, f64::NAN], 0.01), None);
    assert_eq!(shifted_geometric_mean(&[-1.0], 0.01), None);
    assert_eq!(shifted_geometric_mean(&[1.0], 0.0), None);
}

#[test]
fn power_law_fit_matches_hand_values() {
    // Exact power law t = 2 N^1.5.
    let pts: Vec<(f64, f64)> = [10.0, 20.0, 40.0, 80.0]
        .iter()
        .map(|&n: &f64| (n, 2.0 * n.powf(1.5)))
        .collect();
    let f = fit_power_law(&pts).unwrap();
    assert!(
        close(f.exponent, 1.5, 1e-12)
            && close(f.factor, 2.0, 1e-12)
            && close(f.r_squared, 1.0, 1e-12),
        "{f:?}"
    );
    assert_eq!(f.points, 4);
    // (1, 1), (2, 4), (4, 8): in units of ln 2, x = 0, 1, 2 and y = 0, 2, 3, so
    // slope = Sxy/Sxx = 3/2, intercept = 5/3 − 3/2 = 1/6 (factor 2^(1/6)),
    // R² = Sxy²/(Sxx·Syy) = 9/(2·42/9) = 81/84.
    let f = fit_power_law(&[(1.0, 1.0), (2.0, 4.0), (4.0, 8.0)]).unwrap();
    assert!(close(f.exponent, 1.5, 1e-12), "{f:?}");
    assert!(close(f.factor, 2f64.powf(1.0 / 6.0), 1e-12), "{f:?}");
    assert!(close(f.r_squared, 81.0 / 84.0, 1e-12), "{f:?}");
    assert!(fit_power_law(&[(10.0, 1.0)]).is_none());
    assert!(fit_power_law(&[(10.0, 1.0), (10.0, 2.0)]).is_none());
    assert!(fit_power_law(&[(10.0, 1.0), (20.0, 0.0)]).is_none());
}

#[test]
fn performance_profile_matches_hand_values() {
    use ProfileEntry::{Failed, NotRun, Solved};
    // Instances × solvers.
    let table = vec![
        vec![Solved(1.0), Solved(2.0)], // ratios 1, 2
        vec![Solved(3.0), Solved(1.0)], // ratios 3, 1
        vec![Failed, Solved(4.0)],      // ratios ∞, 1
        vec![Failed, Failed],           // ratios ∞, ∞ (counts in both denominators)
    ];
    let r = performance_ratios(&table);
    assert_eq!(r[0], vec![Some(1.0), Some(2.0)]);
    assert_eq!(r[1], vec![Some(3.0), Some(1.0)]);
    assert_eq!(r[2], vec![Some(f64::INFINITY), Some(1.0)]);
    assert!(r[3].iter().all(|x| x.is_some_and(|v| v.is_infinite())));
    let taus = [1.0, 2.0, 2.9, 3.0, 100.0];
    let p = performance_profile(&table, 2, &taus);
    assert_eq!(p[0], vec![0.25, 0.25, 0.25, 0.5, 0.5]);
    assert_eq!(p[1], vec![0.5, 0.75, 0.75, 0.75, 0.75]);
    // Two more instances only solver 1 ran (warm-start cases, say): solver
    // 0's denominator stays 4, solver 1's becomes 6, and an instance it did
    // not run is no failure of solver 0.
    let mut table = table;
    table.push(vec![NotRun, Solved(2.0)]);
    table.push(vec![NotRun, Failed]);
    assert_eq!(instances_run(&table, 2), vec![4, 6]);
    let p = performance_profile(&table, 2, &taus);
    assert_eq!(p[0], vec![0.25, 0.25, 0.25, 0.5, 0.5]);
    assert_eq!(p[1], vec![0.5, 4.0 / 6.0, 4.0 / 6.0, 4.0 / 6.0, 4.0 / 6.0]);
    assert_eq!(max_finite_ratio(&table), 3.0);
}

#[test]
fn time_statistics_and_gap_match_hand_values() {
    let s = TimeStats::of(&[3.0, 1.0, 2.0]).unwrap();
    assert_eq!(
        (s.median, s.min, s.max, s.p95, s.samples),
        (2.0, 1.0, 3.0, None, 3)
    );
    let s = TimeStats::of(&[4.0, 1.0, 3.0, 2.0]).unwrap();
    assert_eq!(s.median, 2.5);
    // 20 samples 1..=20: nearest-rank p95 is the 19th.
    let v: Vec<f64> = (1..=20).map(f64::from).collect();
    let s = TimeStats::of(&v).unwrap();
    assert_eq!((s.median, s.p95), (10.5, Some(19.0)));
    assert!(TimeStats::of(&[]).is_none());
    assert!(TimeStats::of(&[1.0, f64::NAN]).is_none());
    // Relative above 1, absolute below.
    assert!(close(gap(Some(100.5), Some(100.0)).unwrap(), 0.005, 1e-12));
    assert!(close(gap(Some(0.3), Some(0.1)).unwrap(), 0.2, 1e-12));
    assert!(close(gap(Some(-2.0), Some(-4.0)).unwrap(), 0.5, 1e-12));
    assert_eq!(gap(None, Some(1.0)), None);
    assert_eq!(gap(Some(1.0), Some(f64::NAN)), None);
}

#[test]
fn the_success_rule_is_the_documented_one() {
    // Solved within the gap, or not.
    assert!(success(Status::Solved, true, true, Some(1e-4), Some(1.0)));
    assert!(!success(Status::Solved, true, true, Some(1e-2), Some(0.0)));
    assert!(success(Status::SolvedInaccurate, false, true, None, None));
    // Budget-limited: gap and violation both needed.
    assert!(success(
        Status::MaxIterations,
        false,
        true,
        Some(5e-4),
        Some(1e-7)
    ));
    assert!(!success(
        Status::MaxIterations,
        false,
        true,
        Some(5e-4),
        Some(1e-5)
    ));
    assert!(!success(
        Status::MaxIterations,
        false,
        true,
        Some(2e-3),
        Some(0.0)
    ));
    assert!(!success(
        Status::MaxIterations,
        false,
        true,
        None,
        Some(0.0)
    ));
    // Infeasible reference: the same status is the success.
    assert!(success(Status::PrimalInfeasible, true, false, None, None));
    assert!(!success(Status::MaxIterations, false, false, None, None));
    assert!(!success(Status::NumericalError, false, true, None, None));
}

#[test]
fn the_status_order_of_regress() {
    assert!(status_rank(Status::Solved) < status_rank(Status::SolvedInaccurate));
    assert!(status_rank(Status::SolvedInaccurate) < status_rank(Status::MaxIterations));
    assert_eq!(
        status_rank(Status::MaxIterations),
        status_rank(Status::TimeLimit)
    );
    assert!(status_rank(Status::TimeLimit) < status_rank(Status::NumericalError));
    assert!(status_regressed(Status::Solved, Status::MaxIterations));
    assert!(!status_regressed(Status::MaxIterations, Status::Solved));
    assert!(!status_regressed(Status::TimeLimit, Status::MaxIterations));
    assert!(status_regressed(Status::PrimalInfeasible, Status::Solved));
    assert!(status_regressed(Status::Solved, Status::PrimalInfeasible));
    assert!(status_regressed(
        Status::PrimalInfeasible,
        Status::DualInfeasible
    ));
    assert!(!status_regressed(
        Status::PrimalInfeasible,
        Status::PrimalInfeasible
    ));
}

#[test]
fn the_random_suite_is_seeded_and_marginally_stable() {
    let a = suites::random_control(8, 1).unwrap();
    let b = suites::random_control(8, 1).unwrap();
    let c = suites::random_control(8, 2).unwrap();
    let (ProblemData::Mpc(a), ProblemData::Mpc(b), ProblemData::Mpc(c)) = (a.data, b.data, c.data)
    else {
        panic!("the random suite builds MPC problems");
    };
    assert_eq!(a, b);
    assert_ne!(a.model.a, c.model.a);
    assert_eq!((a.n(), a.m(), a.horizon), (8, 4, 10));
    let rho = a
        .model
        .a
        .complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max);
    assert!(rho < 1.0, "spectral radius {rho}");
    assert!(suites::random_control(1, 1).is_err());
}

#[test]
fn built_in_suites_load_and_the_perturbation_is_small() {
    let paper = suites::paper().unwrap();
    assert_eq!(paper.len(), 2);
    let ProblemData::Mpc(air) = &paper[0].data else {
        panic!("the aircraft is an MPC problem")
    };
    assert_eq!((air.n(), air.m()), (7, 2));
    let classic = suites::classic().unwrap();
    let dims: Vec<(usize, usize)> = classic
        .iter()
        .map(|p| match &p.data {
            ProblemData::Mpc(pb) => (pb.n(), pb.m()),
            ProblemData::Qp(_) => (0, 0),
        })
        .collect();
    assert_eq!(dims, vec![(2, 1), (12, 4), (12, 3), (4, 2)]);
    assert_eq!(suites::samples().unwrap().len(), suites::SAMPLES.len());
    let x0 = nalgebra::DVector::from_vec(vec![0.0, 2.0, -1.0]);
    let x1 = perturbed_x0(&x0);
    // δᵢ = 0.01 (|x₀ᵢ| + 0.1)(−1)ⁱ.
    assert!(
        close(x1[0], 0.001, 1e-15)
            && close(x1[1], 2.0 - 0.021, 1e-15)
            && close(x1[2], -1.0 + 0.011, 1e-15)
    );
}

#[test]
fn a_missing_data_folder_is_an_error_naming_the_path() {
    let mut cfg = RunConfig::quick(vec![SuiteSpec::parse("maros-meszaros")]);
    let err = mpc_bench::harness::run::run(&cfg).unwrap_err();
    assert!(
        matches!(err, BenchError::Input(ref m) if m.contains("--data")),
        "{err}"
    );
    cfg.suite_options.data = Some("/nonexistent/data-dir".into());
    let err = mpc_bench::harness::run::run(&cfg).unwrap_err();
    assert!(
        err.to_string().contains("/nonexistent/data-dir/qp"),
        "{err}"
    );
    let cfg = RunConfig::quick(vec![SuiteSpec::parse("/nonexistent/suite-folder")]);
    let err = mpc_bench::harness::run::run(&cfg).unwrap_err();
    assert!(
        err.to_string().contains("/nonexistent/suite-folder"),
        "{err}"
    );
}

#[test]
fn the_scaling_suite_runs_only_sparse_methods_above_its_dense_limit() {
    use mpc_bench::harness::run::SCALING_DENSE_LIMIT;
    use qp_backends::Backend;
    let mut cfg = RunConfig::quick(vec![SuiteSpec::parse("scaling")]);
    cfg.suite_options.horizons = vec![10, SCALING_DENSE_LIMIT + 1];
    cfg.backends = vec![Backend::RiccatiIpm, Backend::NewtonPd, Backend::ActiveSet];
    cfg.repeats = 1;
    let results = mpc_bench::harness::run::run(&cfg).unwrap();
    let long = format!("N{}", SCALING_DENSE_LIMIT + 1);
    let ran = |backend: &str, form: &str, n: &str| {
        results
            .measurements
            .iter()
            .any(|m| m.problem.contains(n) && m.backend.name() == backend && m.formulation == form)
    };
    let skipped = |backend: &str, form: &str, n: &str| {
        results
            .skipped
            .iter()
            .any(|s| s.contains(n) && s.contains(&format!("/{backend}/{form}:")))
    };
    // At N = 10 every backend runs the forms it can.
    for b in ["riccati-ipm", "newton-pd", "active-set"] {
        assert!(ran(b, "sparse", "N10"), "{b} sparse at N = 10");
    }
    assert!(ran("active-set", "condensed", "N10"));
    // Above the limit: the sparse form with the backends preferring it.
    assert!(ran("riccati-ipm", "sparse", &long));
    assert!(ran("newton-pd", "sparse", &long));
    assert!(!ran("active-set", "sparse", &long) && skipped("active-set", "sparse", &long));
    for b in ["riccati-ipm", "newton-pd", "active-set"] {
        assert!(
            !ran(b, "condensed", &long),
            "{b} condensed ran above the limit"
        );
    }
    assert!(
        skipped("newton-pd", "condensed", &long),
        "{:?}",
        results.skipped
    );
}

#[test]
fn the_scaling_rounds_give_every_case_its_repeats_in_the_usual_order() {
    use qp_backends::Backend;
    let mut cfg = RunConfig::quick(vec![SuiteSpec::parse("scaling")]);
    cfg.suite_options.horizons = vec![10, 20, 40];
    cfg.backends = vec![Backend::RiccatiIpm, Backend::Clarabel];
    cfg.repeats = 3;
    cfg.case_budget_s = 60.0;
    let results = mpc_bench::harness::run::run(&cfg).unwrap();
    // Problem, then formulation, then backend, as in the other suites.
    let mut expected = Vec::new();
    for n in [10, 20, 40] {
        for form in ["sparse", "condensed"] {
            for b in ["riccati-ipm", "clarabel"] {
                // riccati-ipm needs the stages of the sparse form.
                if b == "riccati-ipm" && form == "condensed" {
                    assert!(results
                        .skipped
                        .iter()
                        .any(|s| s.contains(&format!("N{n}/riccati-ipm/condensed:"))));
                    continue;
                }
                expected.push((format!("N{n}"), form.to_string(), b.to_string()));
            }
        }
    }
    let got: Vec<_> = results
        .measurements
        .iter()
        .map(|m| {
            let n = format!("N{}", m.horizon.unwrap());
            (n, m.formulation.clone(), m.backend.name().to_string())
        })
        .collect();
    assert_eq!(got, expected);
    for m in &results.measurements {
        assert!(!m.warm, "{}: the scaling suite runs cold", m.key);
        assert!(
            m.problem.contains(&format!("N{}", m.horizon.unwrap())),
            "{}",
            m.key
        );
        assert_eq!(m.status, Status::Solved, "{}", m.key);
        assert_eq!(m.solve_time.as_ref().unwrap().samples, 3, "{}", m.key);
        assert_eq!(m.setup_time.as_ref().unwrap().samples, 3, "{}", m.key);
        // Each case against the problem's independent reference.
        assert!(m.gap.unwrap() <= 1e-6, "{}: gap {:?}", m.key, m.gap);
    }
}
