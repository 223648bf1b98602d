//! Per-step time of the receding-horizon controller with the hot-started
//! `active-set` backend (condensed, its preferred formulation) against
//! `newton-pd` and Clarabel (sparse, theirs), in one run, on the closed
//! loops of the paper's scenarios: the §6.2 UAV tracking its moving target
//! (150 steps, constant-velocity prediction window), the §6.1 aircraft
//! pitch step (120 steps), and the oscillating-masses sample from its x0
//! (60 steps). One criterion iteration is a whole closed loop from a reset
//! controller; the reported throughput is per controller step (update,
//! warm start, solve). The working-set changes per step of the active set
//! are printed once per scenario.
//!
//! Run: `cargo bench --bench active_set`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use mpc_bench::commands::scenario::problems::{aircraft_problem, uav_prediction, uav_problem};
use mpc_qp::{Controller, Formulation, MpcProblem};
use nalgebra::DVector;
use qp_backends::{Backend, CommonSettings};

const MASSES: &str = include_str!("../tests/data/problems/oscillating_masses_N15.json");

struct Scenario {
    name: &'static str,
    problem: MpcProblem,
    steps: usize,
    uav_window: bool,
}

fn scenarios() -> Vec<Scenario> {
    vec![
        Scenario {
            name: "uav-tracking",
            problem: uav_problem(150).expect("scenario"),
            steps: 150,
            uav_window: true,
        },
        Scenario {
            name: "aircraft",
            problem: aircraft_problem().expect("scenario"),
            steps: 120,
            uav_window: false,
        },
        Scenario {
            name: "oscillating-masses",
            problem: MpcProblem::from_json_str(MASSES).expect("sample"),
            steps: 60,
            uav_window: false,
        },
    ]
}

/// Runs the closed loop from a reset controller; returns the iterations.
fn closed_loop(ctrl: &mut Controller, sc: &Scenario) -> usize {
    ctrl.reset();
    let pb = &sc.problem;
    let mut x = pb.x0.clone();
    let mut iterations = 0;
    for k in 0..sc.steps {
        if sc.uav_window {
            ctrl.set_references_with(&mut |j, r| r[0] = uav_prediction(k, j))
                .expect("window");
        }
        let u = DVector::from_column_slice(ctrl.step(x.as_slice()).expect("a finite state"));
        iterations += ctrl.last_report().map_or(0, |r| r.iterations);
        x = &pb.model.a * &x + &pb.model.b * black_box(u);
    }
    iterations
}

fn per_step(c: &mut Criterion) {
    let settings = CommonSettings::default();
    for sc in scenarios() {
        let mut group = c.benchmark_group(format!("step/{}", sc.name));
        group.sample_size(10);
        group.measurement_time(Duration::from_secs(3));
        group.warm_up_time(Duration::from_millis(500));
        group.throughput(Throughput::Elements(sc.steps as u64));
        for backend in [Backend::ActiveSet, Backend::NewtonPd, Backend::Clarabel] {
            let formulation = Formulation::preferred_for(backend);
            let mut ctrl =
                Controller::new(&sc.problem, formulation, backend, &settings).expect("controller");
            let iterations = closed_loop(&mut ctrl, &sc);
            eprintln!(
                "{} {backend} ({formulation}): {:.2} iterations per step",
                sc.name,
                iterations as f64 / sc.steps as f64
            );
            group.bench_function(format!("{backend}/{formulation}"), |b| {
                b.iter(|| closed_loop(&mut ctrl, &sc))
            });
        }
        group.finish();
    }
}

criterion_group!(benches, per_step);
criterion_main!(benches);
