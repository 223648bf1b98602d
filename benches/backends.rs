//! Each built backend on three fixed MPC problems, cold and warm, in both
//! formulations: the double integrator (n = 2, N = 30), the paper's
//! quadrotor (n = 3, output tracking, N = 40) and the oscillating masses
//! (n = 12, m = 3, N = 30), as built by the harness's suites.
//!
//! * cold: a fresh setup (outside the timing), then one solve;
//! * warm: x₀ perturbed as in the harness (q, l, u pushed to the backend
//!   once), then warm start from the unperturbed solution and solve
//!   (backends that take a warm start).
//!
//! Run: `cargo bench --bench backends`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion};
use mpc_bench::harness::run::perturbed_x0;
use mpc_bench::harness::suites::{self, ProblemData};
use mpc_qp::{Formulation, MpcFormulation, MpcProblem, MpcQp};
use qp_backends::{Backend, CommonSettings};

fn problems() -> Vec<MpcProblem> {
    let built = [
        suites::double_integrator("bench", 30),
        suites::quadrotor("bench", 40),
        suites::oscillating_masses("bench", 30),
    ];
    built
        .into_iter()
        .map(|p| match p.expect("the built-in problems are valid").data {
            ProblemData::Mpc(pb) => *pb,
            ProblemData::Qp(_) => unreachable!("the three problems are MPC problems"),
        })
        .collect()
}

fn backends(c: &mut Criterion) {
    let settings = CommonSettings::default();
    for pb in problems() {
        let mut group = c.benchmark_group(format!("backends/{}", pb.name));
        group.sample_size(20);
        group.measurement_time(Duration::from_secs(2));
        group.warm_up_time(Duration::from_millis(500));
        for form in Formulation::ALL {
            let formulated = MpcQp::build(&pb, form).expect("the problem formulates");
            for backend in Backend::built() {
                let qp = formulated.qp();
                if backend.setup(qp, &settings).is_err() {
                    continue;
                }
                group.bench_function(BenchmarkId::new(format!("{backend}/{form}"), "cold"), |b| {
                    b.iter_batched(
                        || backend.setup(qp, &settings).expect("set up once already"),
                        |mut s| black_box(s.solve()),
                        BatchSize::PerIteration,
                    )
                });
                let mut solver = backend.setup(qp, &settings).expect("set up once already");
                if !solver.capabilities().warm_start || solver.solve().is_err() {
                    continue;
                }
                let (z0, y0) = (solver.solution().z.to_vec(), solver.solution().y.to_vec());
                let mut moved = formulated.clone();
                moved
                    .update_x0(perturbed_x0(&pb.x0).as_slice())
                    .expect("a finite x0 of the right length");
                solver.update_q(moved.qp().q()).expect("same length");
                solver
                    .update_bounds(moved.qp().l(), moved.qp().u())
                    .expect("same lengths");
                group.bench_function(BenchmarkId::new(format!("{backend}/{form}"), "warm"), |b| {
                    b.iter(|| {
                        solver.warm_start(&z0, &y0).expect("same lengths");
                        black_box(solver.solve())
                    })
                });
            }
        }
        group.finish();
    }
}

criterion_group!(benches, backends);
criterion_main!(benches);
