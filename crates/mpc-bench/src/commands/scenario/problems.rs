//! The problems of the scenarios, as the [module docs of `scenario`](super)
//! define them: the UAV's moving target and its constant-velocity
//! prediction (§6.2), and the aircraft's pitch-angle step (§6.1).

use mpc_qp::{Model, MpcProblem};
use nalgebra::{DMatrix, DVector};
use serde_json::json;

use crate::error::BenchError;

/// Sample time of the UAV scenario.
pub const UAV_TS: f64 = 0.05;
/// The step at which the UAV's target starts to accelerate.
pub const UAV_ACCEL_STEP: usize = 52;

/// The target's position at step k (see the module docs).
pub fn uav_target(k: usize) -> f64 {
    let (v0, v1, acc) = (0.2, 5.0, 2.5);
    let t = k as f64 * UAV_TS;
    let t_a = UAV_ACCEL_STEP as f64 * UAV_TS;
    let t_b = t_a + (v1 - v0) / acc;
    if t <= t_a {
        v0 * t
    } else if t <= t_b {
        v0 * t + 0.5 * acc * (t - t_a).powi(2)
    } else {
        v0 * t_a + (v0 + v1) / 2.0 * (t_b - t_a) + v1 * (t - t_b)
    }
}

/// The UAV tracking problem (see the module docs), with the true target
/// positions p_0..p_{steps + N} as its reference list.
pub fn uav_problem(steps: usize) -> Result<MpcProblem, BenchError> {
    let horizon = 20;
    let reference: Vec<_> = (0..=steps + horizon)
        .map(|k| json!([uav_target(k)]))
        .collect();
    let doc = json!({
        "format": "mpc-problem/1",
        "name": "uav-tracking",
        "model": {
            "time": "continuous",
            "sample_time": UAV_TS,
            "A": [[-3.3978, 0.0227, 0.0972], [0, 0, 1], [-1.0041, 0, -2.2879]],
            "B": [[0.7683], [0], [-5.9902]],
            "C": [[3, -2, 1]]
        },
        "horizon": horizon,
        "cost": { "track": "output", "Q": [[10]], "R": [[0.1]], "P": "dare" },
        "constraints": { "u_min": [-2], "u_max": [2], "du_min": [-0.25], "du_max": [0.25] },
        "x0": [0, 0, 0],
        "u_prev": [0],
        "reference": reference
    });
    MpcProblem::from_json(&doc).map_err(|e| BenchError::Input(format!("uav-tracking: {e}")))
}

/// The constant-velocity prediction of the target made at step k for step k + j.
pub fn uav_prediction(k: usize, j: usize) -> f64 {
    let p = uav_target(k);
    let v = if k == 0 {
        0.0
    } else {
        (p - uav_target(k - 1)) / UAV_TS
    };
    p + j as f64 * UAV_TS * v
}

/// The aircraft's pitch-angle step in degrees.
pub const AIRCRAFT_PITCH_DEG: f64 = 2.0;
/// The step at which the pitch reference steps.
pub const AIRCRAFT_STEP_AT: usize = 10;

/// The aircraft pitch-step problem (see the module docs).
pub fn aircraft_problem() -> Result<MpcProblem, BenchError> {
    let a = [
        [-0.322, 0.064, 0.0364, -0.9917, 0.0003, 0.0008, 0.0],
        [0.0, 0.0, 1.0, 0.0037, 0.0, 0.0, 0.0],
        [-30.64, 0.0, -3.678, 0.0046, -0.7333, 0.1315, 0.0],
        [8.5396, 0.0, -0.025, -0.476, -0.0319, -0.062, 0.0],
        [0.0, 0.0, 0.0, 0.0, -20.2, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, -20.2, 0.0],
        [0.0, 0.0, 0.0, 57.29, 0.0, 0.0, 0.0],
    ];
    let mut b = [[0.0; 2]; 7];
    b[4][0] = 20.2;
    b[5][1] = 20.2;
    let mut c = [[0.0; 7]; 4];
    let deg = 57.2958;
    c[0][3] = deg;
    c[1][2] = deg;
    c[2][0] = deg;
    c[3][2] = deg;
    // The consistent steady state for θ = x₂ = the pitch step.
    let theta = AIRCRAFT_PITCH_DEG / deg;
    let ad = Model::continuous_zoh(
        DMatrix::from_fn(7, 7, |i, j| a[i][j]),
        DMatrix::from_fn(7, 2, |i, j| b[i][j]),
        Some(DMatrix::from_fn(
            1,
            7,
            |_, j| if j == 1 { 1.0 } else { 0.0 },
        )),
        None,
        0.05,
    )
    .map_err(|e| BenchError::Input(format!("aircraft: {e}")))?;
    let probe = MpcProblem {
        name: String::new(),
        model: ad,
        horizon: 1,
        track: mpc_qp::Tracking::Output,
        q: DMatrix::identity(1, 1),
        r: DMatrix::identity(2, 2),
        terminal: mpc_qp::Terminal::Output {
            p: DMatrix::identity(1, 1),
        },
        constraints: Default::default(),
        x0: DVector::zeros(7),
        u_prev: DVector::zeros(2),
        reference: vec![],
        u_reference: vec![],
        terminal_set: None,
        offset_free: None,
        move_blocking: None,
    };
    let xbar: Vec<f64> = probe
        .steady_state(&DVector::from_element(1, theta))
        .iter()
        .copied()
        .collect();
    let reference: Vec<_> = (0..=AIRCRAFT_STEP_AT)
        .map(|k| {
            if k < AIRCRAFT_STEP_AT {
                json!(vec![0.0; 7])
            } else {
                json!(xbar)
            }
        })
        .collect();
    let q_rate = 12.0;
    let doc = json!({
        "format": "mpc-problem/1",
        "name": "aircraft-pitch-step",
        "model": { "time": "continuous", "sample_time": 0.05, "A": a, "B": b, "C": c },
        "horizon": 20,
        "cost": { "track": "state", "Q": {"diag": [1, 200, 1, 1, 0, 0, 0.01]}, "R": {"diag": [0.01, 0.01]}, "P": "dare" },
        "constraints": {
            "u_min": [-4, -4], "u_max": [4, 4],
            "y_min": [null, -q_rate, null, -q_rate], "y_max": [null, q_rate, null, q_rate]
        },
        "x0": [0, 0, 0, 0, 0, 0, 0],
        "reference": reference
    });
    MpcProblem::from_json(&doc).map_err(|e| BenchError::Input(format!("aircraft: {e}")))
}
