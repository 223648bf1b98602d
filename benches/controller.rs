//! One step of the receding-horizon controller (`mpc_qp::Controller::step`:
//! update x₀ and u_prev in place, warm start, solve) with each built backend
//! on the three problems of the `backends` bench, sparse formulation, in
//! closed loop on the nominal model (the loop restarts from x₀ every 50
//! steps, so the measured steps cover the transient).
//!
//! Run: `cargo bench --bench controller`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use mpc_bench::harness::suites::{self, ProblemData};
use mpc_qp::{Controller, Formulation, MpcProblem};
use nalgebra::DVector;
use qp_backends::{Backend, CommonSettings};

fn problems() -> Vec<MpcProblem> {
    [
        suites::double_integrator("bench", 30),
        suites::quadrotor("bench", 40),
        suites::oscillating_masses("bench", 30),
    ]
    .into_iter()
    .map(|p| match p.expect("the built-in problems are valid").data {
        ProblemData::Mpc(pb) => *pb,
        ProblemData::Qp(_) => unreachable!("the three problems are MPC problems"),
    })
    .collect()
}

fn controller(c: &mut Criterion) {
    let settings = CommonSettings::default();
    for pb in problems() {
        let mut group = c.benchmark_group(format!("controller/{}", pb.name));
        group.sample_size(20);
        group.measurement_time(Duration::from_secs(2));
        group.warm_up_time(Duration::from_millis(500));
        for backend in Backend::built() {
            let Ok(mut ctrl) = Controller::new(&pb, Formulation::Sparse, backend, &settings) else {
                continue;
            };
            let mut x = pb.x0.clone();
            let mut k = 0usize;
            group.bench_function(backend.name(), |b| {
                b.iter(|| {
                    if k % 50 == 0 {
                        ctrl.reset();
                        x = pb.x0.clone();
                    }
                    k += 1;
                    let u = DVector::from_column_slice(
                        ctrl.step(x.as_slice()).expect("a finite state"),
                    );
                    x = &pb.model.a * &x + &pb.model.b * black_box(u);
                })
            });
        }
        group.finish();
    }
}

criterion_group!(benches, controller);
criterion_main!(benches);
