//! `newton-pd` (and the classical `newton`) against Clarabel on the sparse
//! MPC QPs of the quadrotor and the 12-state oscillating masses, N = 10, 30,
//! 100. Setup is outside the timing; each sample is one cold solve (neither
//! interior-point method takes a warm start). Compare the medians of one run.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mpc_engine::mpc_qp::{build, Formulation, MpcFormulation, MpcProblem};
use mpc_engine::qp_backends::{Backend, CommonSettings};
use std::time::Duration;

const UAV: &str = include_str!("../tests/data/problems/uav_state_tracking.json");
const MASSES: &str = include_str!("../tests/data/problems/oscillating_masses_N15.json");

fn with_horizon(text: &str, n: usize) -> MpcProblem {
    let mut doc: serde_json::Value = serde_json::from_str(text).expect("sample JSON");
    doc["horizon"] = n.into();
    MpcProblem::from_json(&doc).expect("valid sample")
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("newton_vs_clarabel");
    group
        .measurement_time(Duration::from_secs(2))
        .sample_size(20);
    let settings = CommonSettings::default();
    for (family, text) in [("quadrotor", UAV), ("masses", MASSES)] {
        for n in [10usize, 30, 100] {
            let qp = build(&with_horizon(text, n), Formulation::Sparse).expect("builds");
            for backend in [Backend::Clarabel, Backend::NewtonPd, Backend::Newton] {
                let mut solver = backend.setup(qp.qp(), &settings).expect("setup");
                group.bench_with_input(
                    BenchmarkId::new(format!("{family}/{backend}"), n),
                    &n,
                    |b, _| b.iter(|| solver.solve().expect("solve")),
                );
            }
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
