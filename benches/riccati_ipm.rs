//! `riccati-ipm` against `newton-pd` and Clarabel on the same sparse MPC
//! QPs: the quadrotor (`uav_state_tracking`), the aircraft
//! (`aircraft_ts005_input_bounds`) and the oscillating masses
//! (`oscillating_masses_N15`), each at N = 30 and N = 100 (the sample's
//! horizon overridden). Setup is outside the timing; each sample is one
//! cold solve. Then `riccati-ipm` alone on the masses for N = 10..1000
//! (group `riccati_ipm_scaling`), after which the bench prints the fitted
//! exponent of time against N (least squares on ln t against ln N, from
//! its own median timings of the same solves, in interleaved rounds over
//! the horizons) and the iterations.
//!
//! Run: `cargo bench --bench riccati_ipm`. Compare medians within one run.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mpc_engine::mpc_bench::harness::metrics::fit_power_law;
use mpc_engine::mpc_qp::{build, Formulation, MpcFormulation, MpcProblem};
use mpc_engine::qp_backends::{Backend, CommonSettings, Status};

const UAV: &str = include_str!("../tests/data/problems/uav_state_tracking.json");
const AIRCRAFT: &str = include_str!("../tests/data/problems/aircraft_ts005_input_bounds.json");
const MASSES: &str = include_str!("../tests/data/problems/oscillating_masses_N15.json");

/// The scaling horizons.
const SCALING_N: [usize; 8] = [10, 20, 50, 100, 200, 300, 500, 1000];

/// Interleaved rounds of the bench's own timings for the fit.
const ROUNDS: usize = 15;

fn with_horizon(text: &str, n: usize) -> MpcProblem {
    let mut doc: serde_json::Value = serde_json::from_str(text).expect("sample JSON");
    doc["horizon"] = n.into();
    MpcProblem::from_json(&doc).expect("valid sample")
}

fn compare(c: &mut Criterion) {
    let mut group = c.benchmark_group("riccati_ipm");
    group
        .measurement_time(Duration::from_secs(2))
        .warm_up_time(Duration::from_millis(500))
        .sample_size(20);
    let settings = CommonSettings::default();
    for (family, text) in [
        ("quadrotor", UAV),
        ("aircraft", AIRCRAFT),
        ("masses", MASSES),
    ] {
        for n in [30usize, 100] {
            let qp = build(&with_horizon(text, n), Formulation::Sparse).expect("builds");
            for backend in [Backend::RiccatiIpm, Backend::NewtonPd, Backend::Clarabel] {
                let mut solver = backend.setup(qp.qp(), &settings).expect("setup");
                let status = solver.solve().expect("solve").status;
                assert_eq!(status, Status::Solved, "{family} N = {n} {backend}");
                group.bench_with_input(
                    BenchmarkId::new(format!("{family}/{backend}"), n),
                    &n,
                    |b, _| b.iter(|| black_box(solver.solve().expect("solve"))),
                );
            }
        }
    }
    group.finish();
}

fn scaling(c: &mut Criterion) {
    let mut group = c.benchmark_group("riccati_ipm_scaling");
    group
        .measurement_time(Duration::from_secs(2))
        .warm_up_time(Duration::from_millis(300))
        .sample_size(10);
    let settings = CommonSettings::default();
    let mut solvers = Vec::new();
    for n in SCALING_N {
        let qp = build(&with_horizon(MASSES, n), Formulation::Sparse).expect("builds");
        let mut solver = Backend::RiccatiIpm
            .setup(qp.qp(), &settings)
            .expect("setup");
        group.bench_with_input(BenchmarkId::new("masses", n), &n, |b, _| {
            b.iter(|| black_box(solver.solve().expect("solve")))
        });
        solvers.push(solver);
    }
    group.finish();
    // The bench's own medians of the same re-solves, for the fit, timed in
    // interleaved rounds (one untimed and one timed solve of every horizon
    // per round) so that a change of the machine's speed bears on every N
    // alike; criterion's groups above run one horizon after the other.
    let mut times = vec![Vec::new(); SCALING_N.len()];
    let mut iterations = vec![0; SCALING_N.len()];
    for _ in 0..ROUNDS {
        for (k, solver) in solvers.iter_mut().enumerate() {
            black_box(solver.solve().expect("solve"));
            let t = Instant::now();
            let s = solver.solve().expect("solve");
            times[k].push(t.elapsed().as_secs_f64());
            iterations[k] = s.iterations;
        }
    }
    let mut points = Vec::new();
    let mut lines = Vec::new();
    for (k, n) in SCALING_N.into_iter().enumerate() {
        times[k].sort_by(f64::total_cmp);
        let median = times[k][ROUNDS / 2];
        points.push((n as f64, median));
        lines.push(format!(
            "N = {n:5}: median {:9.1} µs, {} iterations, {:.2} µs per stage and iteration",
            median * 1e6,
            iterations[k],
            median * 1e6 / (n as f64 * iterations[k] as f64)
        ));
    }
    for l in &lines {
        println!("riccati-ipm masses {l}");
    }
    if let Some(fit) = fit_power_law(&points) {
        println!(
            "riccati-ipm masses: time ≈ {:.3e}·N^{:.3} (R² = {:.4}) over N = {:?}",
            fit.factor, fit.exponent, fit.r_squared, SCALING_N
        );
    }
}

criterion_group!(benches, compare, scaling);
criterion_main!(benches);
