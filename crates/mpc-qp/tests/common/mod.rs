//! Problems and dense linear algebra shared by the builder and Riccati tests.
#![allow(dead_code)]

use mpc_qp::{Constraints, Model, MpcProblem, SoftWeights, Terminal, Tracking};
use nalgebra::{DMatrix, DVector};
use qp_backends::{CscMatrix, Qp};

/// Exact zero-order hold: exp([[A, B], [0, 0]]·Ts) = [[A_d, B_d], [0, I]].
pub fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, ts: f64) -> (DMatrix<f64>, DMatrix<f64>) {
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

/// The quadrotor altitude model of formats.md, discretized at Ts = 0.05.
pub fn quadrotor_model() -> Model {
    let a = DMatrix::from_row_slice(
        3,
        3,
        &[
            -3.3978, 0.0227, 0.0972, 0.0, 0.0, 1.0, -1.0041, 0.0, -2.2879,
        ],
    );
    let b = DMatrix::from_row_slice(3, 1, &[0.7683, 0.0, -5.9902]);
    let (ad, bd) = zoh(&a, &b, 0.05);
    Model {
        a: ad,
        b: bd,
        c: Some(DMatrix::from_row_slice(1, 3, &[3.0, -2.0, 1.0])),
        d: None,
        sample_time: Some(0.05),
    }
}

/// A 3-state, 2-input, 2-output discrete model with a feedthrough D ≠ 0.
pub fn mimo_model(with_d: bool) -> Model {
    Model {
        a: DMatrix::from_row_slice(3, 3, &[1.0, 0.1, 0.0, 0.0, 0.9, 0.2, 0.1, 0.0, 0.95]),
        b: DMatrix::from_row_slice(3, 2, &[0.0, 0.1, 0.1, 0.0, 0.05, 0.1]),
        c: Some(DMatrix::from_row_slice(
            2,
            3,
            &[1.0, 0.0, 0.0, 0.0, 1.0, 1.0],
        )),
        d: with_d.then(|| DMatrix::from_row_slice(2, 2, &[0.1, 0.0, 0.0, 0.2])),
        sample_time: None,
    }
}

/// A symmetric PSD matrix of size k (rank-deficient when `rank < k`).
pub fn psd(k: usize, rank: usize, seed: f64) -> DMatrix<f64> {
    let l = DMatrix::from_fn(k, rank, |i, j| ((i * 7 + j * 3) as f64 * 0.37 + seed).sin());
    &l * l.transpose()
}

/// A problem with no constraints on the given model.
pub fn problem(model: Model, horizon: usize, track: Tracking, terminal: Terminal) -> MpcProblem {
    let (n, m) = (model.n(), model.m());
    let rl = match track {
        Tracking::State => n,
        Tracking::Output => model.p(),
    };
    let q = psd(rl, rl, 0.3) + DMatrix::identity(rl, rl) * 0.5;
    let r = psd(m, m, 1.1) * 0.1 + DMatrix::identity(m, m) * 0.2;
    let x0 = DVector::from_fn(n, |i, _| 0.5 - 0.3 * i as f64);
    MpcProblem {
        name: "test".into(),
        model,
        horizon,
        track,
        q,
        r,
        terminal,
        constraints: Constraints::default(),
        x0,
        u_prev: DVector::zeros(m),
        reference: Vec::new(),
        u_reference: Vec::new(),
        terminal_set: None,
        offset_free: None,
        move_blocking: None,
    }
}

/// A time-varying reference list of `count` entries of length `len`.
pub fn references(count: usize, len: usize, scale: f64) -> Vec<DVector<f64>> {
    (0..count)
        .map(|k| DVector::from_fn(len, |i, _| scale * (0.4 * k as f64 + i as f64).cos()))
        .collect()
}

/// The full symmetric matrix of an upper-triangle CSC.
pub fn dense_sym(p: &CscMatrix) -> DMatrix<f64> {
    let mut d = DMatrix::zeros(p.nrows, p.ncols);
    for (i, j, v) in p.triplets() {
        d[(i, j)] += v;
        if i != j {
            d[(j, i)] += v;
        }
    }
    d
}

/// A CSC matrix as dense.
pub fn dense(a: &CscMatrix) -> DMatrix<f64> {
    let mut d = DMatrix::zeros(a.nrows, a.ncols);
    for (i, j, v) in a.triplets() {
        d[(i, j)] += v;
    }
    d
}

/// The minimizer of an equality-constrained QP (every row has l = u), from
/// its KKT system [[P, Aᵀ], [A, 0]] [z; y] = [−q; b], solved by LU.
pub fn kkt_solve(qp: &Qp) -> Vec<f64> {
    let (n, m) = (qp.n(), qp.m());
    assert!(
        qp.l().iter().zip(qp.u()).all(|(l, u)| l == u),
        "every row must be an equality"
    );
    let mut k = DMatrix::zeros(n + m, n + m);
    k.view_mut((0, 0), (n, n)).copy_from(&dense_sym(qp.p()));
    let a = dense(qp.a());
    k.view_mut((n, 0), (m, n)).copy_from(&a);
    k.view_mut((0, n), (n, m)).copy_from(&a.transpose());
    let mut rhs = DVector::zeros(n + m);
    for i in 0..n {
        rhs[i] = -qp.q()[i];
    }
    for i in 0..m {
        rhs[n + i] = qp.l()[i];
    }
    let sol = k.lu().solve(&rhs).expect("the KKT matrix is nonsingular");
    sol.as_slice()[..n].to_vec()
}

/// max_k ‖a_k − b_k‖∞ / max(1, max_k ‖b_k‖∞).
pub fn rel_diff(a: &[DVector<f64>], b: &[DVector<f64>]) -> f64 {
    assert_eq!(a.len(), b.len());
    let scale = b.iter().map(|v| v.amax()).fold(1.0, f64::max);
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).amax())
        .fold(0.0, f64::max)
        / scale
}

/// |a − b| / max(1, |b|).
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1.0)
}

/// A constrained problem on the MIMO model: input, rate, state and output
/// bounds, soft output (and optionally soft state) bounds, output tracking.
pub fn constrained(horizon: usize, soft_x: bool) -> MpcProblem {
    let mut pb = problem(
        mimo_model(true),
        horizon,
        Tracking::Output,
        Terminal::Output {
            p: psd(2, 2, 0.9) + DMatrix::identity(2, 2),
        },
    );
    pb.x0 = DVector::from_row_slice(&[1.0, -0.5, 0.8]);
    pb.u_prev = DVector::from_row_slice(&[0.2, -0.1]);
    pb.reference = references(4, 2, 1.5);
    pb.u_reference = vec![DVector::from_row_slice(&[0.1, -0.2])];
    pb.constraints = Constraints {
        u_min: Some(DVector::from_row_slice(&[-1.0, f64::NEG_INFINITY])),
        u_max: Some(DVector::from_row_slice(&[1.0, 0.8])),
        du_min: Some(DVector::from_row_slice(&[-0.3, -0.4])),
        du_max: Some(DVector::from_row_slice(&[0.3, f64::INFINITY])),
        x_min: Some(DVector::from_row_slice(&[-2.0, f64::NEG_INFINITY, -1.0])),
        x_max: Some(DVector::from_row_slice(&[1.2, f64::INFINITY, 1.0])),
        y_min: Some(DVector::from_row_slice(&[-1.0, -0.5])),
        y_max: Some(DVector::from_row_slice(&[1.1, 0.5])),
        soft_x: soft_x.then_some(SoftWeights { l1: 2.0, l2: 5.0 }),
        soft_y: Some(SoftWeights { l1: 1.0, l2: 10.0 }),
    };
    pb
}
