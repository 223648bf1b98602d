//! Our Clarabel backend against Clarabel called directly on the same QP
//! (the cone form our backend builds: equality rows in the zero cone, finite
//! sides in the nonnegative cone), on the sparse MPC QPs of the quadrotor and
//! the 12-state oscillating masses. Both sides solve the same data from the
//! same settings, polishing off; the ratio of medians measures our wrapper
//! (the mapping of duals back, our own residuals and objective). Goal:
//! ratio ≤ 1.1. A third series, `polished`, is our backend at its defaults
//! (polishing on): its ratio to `ours` is the cost of polishing.

use std::time::Duration;

use clarabel::algebra::CscMatrix as ClCsc;
use clarabel::solver::{DefaultSettingsBuilder, DefaultSolver, IPSolver, SupportedConeT};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mpc_engine::mpc_qp::{build, Formulation, MpcFormulation, MpcProblem};
use mpc_engine::qp_backends::{Backend, CommonSettings, Qp};

const UAV: &str = include_str!("../tests/data/problems/uav_state_tracking.json");
const MASSES: &str = include_str!("../tests/data/problems/oscillating_masses_N15.json");

fn with_horizon(text: &str, n: usize) -> MpcProblem {
    let mut doc: serde_json::Value = serde_json::from_str(text).expect("sample JSON");
    doc["horizon"] = n.into();
    MpcProblem::from_json(&doc).expect("valid sample")
}

/// Clarabel set up directly, with the cone form and settings of our backend.
fn direct(qp: &Qp) -> DefaultSolver<f64> {
    let (n, m) = (qp.n(), qp.m());
    let (l, u) = (qp.l(), qp.u());
    let eq: Vec<usize> = (0..m).filter(|&i| l[i] == u[i]).collect();
    let mut rows: Vec<(usize, f64, f64)> = eq.iter().map(|&i| (i, 1.0, u[i])).collect();
    for i in (0..m).filter(|&i| l[i] != u[i]) {
        if u[i].is_finite() {
            rows.push((i, 1.0, u[i]));
        }
        if l[i].is_finite() {
            rows.push((i, -1.0, -l[i]));
        }
    }
    let (mut ri, mut ci, mut vi) = (Vec::new(), Vec::new(), Vec::new());
    let a = qp.a().transpose(); // rows of A as columns
    for (r, &(i, sign, _)) in rows.iter().enumerate() {
        for k in a.colptr[i]..a.colptr[i + 1] {
            ri.push(r);
            ci.push(a.rowval[k]);
            vi.push(sign * a.nzval[k]);
        }
    }
    let a_hat = ClCsc::new_from_triplets(rows.len(), n, ri, ci, vi);
    let b: Vec<f64> = rows.iter().map(|r| r.2).collect();
    let p = qp.p();
    let p_cl = ClCsc::new(n, n, p.colptr.clone(), p.rowval.clone(), p.nzval.clone());
    let cones = [
        SupportedConeT::ZeroConeT(eq.len()),
        SupportedConeT::NonnegativeConeT(rows.len() - eq.len()),
    ];
    let tol = CommonSettings::default().tol;
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(tol)
        .tol_gap_rel(tol)
        .tol_feas(tol)
        .tol_infeas_abs(tol.min(1e-8))
        .tol_infeas_rel(tol.min(1e-8))
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .build()
        .expect("settings");
    DefaultSolver::new(&p_cl, qp.q(), &a_hat, &b, &cones, settings).expect("setup")
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("clarabel_direct");
    group
        .measurement_time(Duration::from_secs(2))
        .sample_size(20);
    for (family, text) in [("quadrotor", UAV), ("masses", MASSES)] {
        for n in [10usize, 30, 100] {
            let mpc = build(&with_horizon(text, n), Formulation::Sparse).expect("builds");
            let unpolished = CommonSettings {
                polish: false,
                ..CommonSettings::default()
            };
            let mut ours = Backend::Clarabel
                .setup(mpc.qp(), &unpolished)
                .expect("setup");
            group.bench_with_input(BenchmarkId::new(format!("{family}/ours"), n), &n, |b, _| {
                b.iter(|| ours.solve().expect("solve"))
            });
            let mut polished = Backend::Clarabel
                .setup(mpc.qp(), &CommonSettings::default())
                .expect("setup");
            group.bench_with_input(
                BenchmarkId::new(format!("{family}/polished"), n),
                &n,
                |b, _| b.iter(|| polished.solve().expect("solve")),
            );
            let mut theirs = direct(mpc.qp());
            group.bench_with_input(
                BenchmarkId::new(format!("{family}/direct"), n),
                &n,
                |b, _| b.iter(|| theirs.solve()),
            );
        }
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
