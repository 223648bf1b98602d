//! The cost of the front door: reading and validating a 4096-state diagonal
//! model (the largest dimension the reader takes; definiteness by the sparse
//! Cholesky test, once), and refusing a billion-step horizon before any
//! allocation.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use mpc_engine::mpc_qp::{build, Formulation, MpcProblem};

fn diagonal_model(n: usize) -> String {
    let ones = vec!["1"; n].join(",");
    let halves = vec!["0.5"; n].join(",");
    let b = vec!["[1]"; n].join(",");
    format!(
        r#"{{"format": "mpc-problem/1",
        "model": {{"A": {{"diag": [{halves}]}}, "B": [{b}]}},
        "horizon": 10, "cost": {{"Q": {{"diag": [{ones}]}}, "R": [[1]]}},
        "x0": [{}]}}"#,
        vec!["0"; n].join(",")
    )
}

fn bench_front_door(c: &mut Criterion) {
    let mut g = c.benchmark_group("front_door");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    let text = diagonal_model(4096);
    g.bench_function("parse_and_validate_4096_diagonal", |b| {
        b.iter(|| MpcProblem::from_json_str(black_box(&text)).unwrap())
    });
    let huge = r#"{"format": "mpc-problem/1", "model": {"A": [[1, 0.1], [0, 1]], "B": [[0], [0.1]]},
        "horizon": 1000000000, "cost": {"Q": {"diag": [1, 1]}, "R": [[1]]}, "x0": [1, 0]}"#;
    let problem = MpcProblem::from_json_str(huge).unwrap();
    g.bench_function("refuse_a_billion_step_horizon", |b| {
        b.iter(|| build(black_box(&problem), Formulation::Condensed).unwrap_err())
    });
    g.finish();
}

criterion_group!(benches, bench_front_door);
criterion_main!(benches);
