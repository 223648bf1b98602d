//! Build time and per-step update time of the sparse and condensed builders
//! against the horizon N ∈ {10, 20, 50, 100, 200}, on the quadrotor (n = 3,
//! m = 1, p = 1, output tracking) and the oscillating masses (n = 12, m = 3,
//! state tracking; model from the project's copy `tests/data/problems/oscillating_masses_N15.json`).
//!
//! "update" is one sampling instant of a receding-horizon loop: new x₀, new
//! u_prev and the whole reference window r_0..r_N (one recomputation).
//!
//! Run: `cargo bench --bench builders`.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use mpc_qp::{
    build, Constraints, Formulation, Model, MpcFormulation, MpcProblem, Terminal, Tracking,
};
use nalgebra::{DMatrix, DVector};

const HORIZONS: [usize; 5] = [10, 20, 50, 100, 200];

fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, ts: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, m) = (a.nrows(), b.ncols());
    let mut blk = DMatrix::zeros(n + m, n + m);
    blk.view_mut((0, 0), (n, n)).copy_from(a);
    blk.view_mut((0, n), (n, m)).copy_from(b);
    let e = (blk * ts).exp();
    (
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    )
}

fn quadrotor(horizon: usize) -> MpcProblem {
    let a = DMatrix::from_row_slice(
        3,
        3,
        &[
            -3.3978, 0.0227, 0.0972, 0.0, 0.0, 1.0, -1.0041, 0.0, -2.2879,
        ],
    );
    let b = DMatrix::from_row_slice(3, 1, &[0.7683, 0.0, -5.9902]);
    let (ad, bd) = zoh(&a, &b, 0.05);
    MpcProblem {
        name: "quadrotor".into(),
        model: Model {
            a: ad,
            b: bd,
            c: Some(DMatrix::from_row_slice(1, 3, &[3.0, -2.0, 1.0])),
            d: None,
            sample_time: Some(0.05),
        },
        horizon,
        track: Tracking::Output,
        q: DMatrix::from_element(1, 1, 10.0),
        r: DMatrix::from_element(1, 1, 0.1),
        terminal: Terminal::Output {
            p: DMatrix::from_element(1, 1, 10.0),
        },
        constraints: Constraints {
            u_min: Some(DVector::from_element(1, -2.0)),
            u_max: Some(DVector::from_element(1, 2.0)),
            du_min: Some(DVector::from_element(1, -0.5)),
            du_max: Some(DVector::from_element(1, 0.5)),
            y_min: Some(DVector::from_element(1, -1.5)),
            y_max: Some(DVector::from_element(1, 1.5)),
            ..Constraints::default()
        },
        x0: DVector::zeros(3),
        u_prev: DVector::zeros(1),
        reference: vec![DVector::from_element(1, 1.0)],
        u_reference: Vec::new(),
        terminal_set: None,
        offset_free: None,
        move_blocking: None,
    }
}

fn matrix(v: &serde_json::Value) -> DMatrix<f64> {
    let rows: Vec<Vec<f64>> = serde_json::from_value(v.clone()).expect("a row-major matrix");
    DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

fn oscillating_masses(horizon: usize) -> MpcProblem {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/problems/oscillating_masses_N15.json"
    );
    let text = std::fs::read_to_string(path).expect("the oscillating-masses problem file");
    let doc: serde_json::Value = serde_json::from_str(&text).expect("valid JSON");
    let (a, b) = (matrix(&doc["model"]["A"]), matrix(&doc["model"]["B"]));
    let ts = doc["model"]["sample_time"].as_f64().expect("sample_time");
    let (ad, bd) = zoh(&a, &b, ts);
    let x0: Vec<f64> = serde_json::from_value(doc["x0"].clone()).expect("x0");
    let (n, m) = (ad.nrows(), bd.ncols());
    MpcProblem {
        name: "oscillating_masses".into(),
        model: Model {
            a: ad,
            b: bd,
            c: None,
            d: None,
            sample_time: Some(ts),
        },
        horizon,
        track: Tracking::State,
        q: DMatrix::identity(n, n),
        r: DMatrix::identity(m, m),
        terminal: Terminal::State {
            p: DMatrix::identity(n, n),
        },
        constraints: Constraints {
            u_min: Some(DVector::from_element(m, -0.5)),
            u_max: Some(DVector::from_element(m, 0.5)),
            x_min: Some(DVector::from_element(n, -4.0)),
            x_max: Some(DVector::from_element(n, 4.0)),
            ..Constraints::default()
        },
        x0: DVector::from_vec(x0),
        u_prev: DVector::zeros(m),
        reference: Vec::new(),
        u_reference: Vec::new(),
        terminal_set: None,
        offset_free: None,
        move_blocking: None,
    }
}

/// A named problem family, parameterized by the horizon.
type Maker = (&'static str, fn(usize) -> MpcProblem);

fn bench_builders(c: &mut Criterion) {
    let models: [Maker; 2] = [
        ("quadrotor", quadrotor),
        ("oscillating_masses", oscillating_masses),
    ];
    for (name, make) in models {
        for f in Formulation::ALL {
            let mut group = c.benchmark_group(format!("{name}/{f}"));
            group
                .measurement_time(Duration::from_secs(2))
                .warm_up_time(Duration::from_millis(500))
                .sample_size(20);
            for nh in HORIZONS {
                let pb = make(nh);
                group.bench_with_input(BenchmarkId::new("build", nh), &pb, |bch, pb| {
                    bch.iter(|| build(black_box(pb), f).expect("builds"))
                });
                let mut mq = build(&pb, f).expect("builds");
                let mut x0 = pb.x0.as_slice().to_vec();
                let mut u_prev = pb.u_prev.as_slice().to_vec();
                let mut t = 0.0f64;
                group.bench_function(BenchmarkId::new("update", nh), |bch| {
                    bch.iter(|| {
                        t += 1e-3;
                        x0.iter_mut().for_each(|v| *v = 0.999 * *v + 1e-4);
                        u_prev.iter_mut().for_each(|v| *v = 0.1 * t.sin());
                        mq.update_x0(black_box(&x0)).expect("valid x0");
                        mq.update_u_prev(black_box(&u_prev)).expect("valid u_prev");
                        mq.set_references_with(&mut |k, r| {
                            r.iter_mut().for_each(|v| *v = (t + 0.05 * k as f64).sin())
                        })
                        .expect("finite references");
                        black_box(mq.qp().c())
                    })
                });
            }
            group.finish();
        }
    }
}

criterion_group!(benches, bench_builders);
criterion_main!(benches);
