//! Offset-free tracking against a mismatched plant: the quadrotor altitude
//! loop of `embed_controller`, but the real system's actuator is 15 % weaker
//! than the model says, and from t = 2 s a constant load (an input
//! disturbance of −0.2) acts on it. The plain controller, even fed the true
//! state, settles away from the reference; the offset-free controller
//! (`"offset_free": {"disturbance": "input"}`), fed only the measured
//! altitude, estimates the disturbance and settles on it.
//!
//! ```text
//! cargo run --example offset_free [STEPS]
//! ```

use mpc_engine::mpc_qp::{Controller, Formulation, MpcProblem};
use mpc_engine::qp_backends::{Backend, CommonSettings};
use nalgebra::DVector;

const PROBLEM: &str = r#"{
  "format": "mpc-problem/1",
  "name": "quadrotor-altitude-offset-free",
  "model": {
    "time": "continuous", "sample_time": 0.05,
    "A": [[-3.3978, 0.0227, 0.0972], [0, 0, 1], [-1.0041, 0, -2.2879]],
    "B": [[0.7683], [0], [-5.9902]],
    "C": [[3, -2, 1]]
  },
  "horizon": 30,
  "cost": { "track": "output", "Q": [[10]], "R": [[0.1]], "P": "dare" },
  "constraints": { "u_min": [-2], "u_max": [2], "du_min": [-0.5], "du_max": [0.5] },
  "x0": [0, 0, 0],
  "reference": [[1.0]],
  "offset_free": { "disturbance": "input", "measurement_noise": 1e-4 }
}"#;

/// The real system: the model's A and C, 85 % of its B, a load from step 40.
struct Plant {
    a: nalgebra::DMatrix<f64>,
    b: nalgebra::DMatrix<f64>,
    c: nalgebra::DMatrix<f64>,
    x: DVector<f64>,
    k: usize,
}

impl Plant {
    fn new(problem: &MpcProblem) -> Self {
        Self {
            a: problem.model.a.clone(),
            b: &problem.model.b * 0.85,
            c: problem.model.c.clone().expect("the problem has outputs"),
            x: problem.x0.clone(),
            k: 0,
        }
    }
    fn altitude(&self) -> f64 {
        (&self.c * &self.x)[0]
    }
    fn apply(&mut self, u: &[f64]) {
        let load = if self.k >= 40 { -0.2 } else { 0.0 };
        self.x = &self.a * &self.x + &self.b * (u[0] + load);
        self.k += 1;
    }
}

/// Runs both loops for `steps` samples; returns |y − r| at the end for the
/// plain and the offset-free controller.
pub fn run(steps: usize) -> Result<(f64, f64), Box<dyn std::error::Error>> {
    let problem = MpcProblem::from_json_str(PROBLEM)?;
    let settings = CommonSettings::default();

    // The plain controller: the same problem without offset_free, stepping on the state.
    let mut plain_problem = problem.clone();
    plain_problem.offset_free = None;
    let mut plain = Controller::new(
        &plain_problem,
        Formulation::Condensed,
        Backend::Clarabel,
        &settings,
    )?;
    let mut plant = Plant::new(&problem);
    for _ in 0..steps {
        let u = plain.step(plant.x.as_slice())?;
        plant.apply(u);
    }
    let plain_error = (plant.altitude() - 1.0).abs();

    // The offset-free controller: it only measures the altitude.
    let mut ctrl = Controller::offset_free(
        &problem,
        Formulation::Condensed,
        Backend::Clarabel,
        &settings,
    )?;
    let mut plant = Plant::new(&problem);
    for _ in 0..steps {
        let u = ctrl.step(&[plant.altitude()])?;
        plant.apply(u);
    }
    let error = (plant.altitude() - 1.0).abs();
    let (_, d_hat) = ctrl.estimate();
    println!(
        "after {steps} steps: plain controller |y − r| = {plain_error:.2e}, \
         offset-free |y − r| = {error:.2e} (estimated input disturbance {:.4})",
        d_hat[0]
    );
    Ok((plain_error, error))
}

#[allow(dead_code)]
fn main() -> Result<(), Box<dyn std::error::Error>> {
    // 20 s: the model's slow mode (a pole near 0.9999) sets the pace.
    let steps = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(400);
    let (plain, offset_free) = run(steps)?;
    assert!(
        plain > 1e-3 && offset_free < 1e-6,
        "plain {plain:e}, offset-free {offset_free:e}"
    );
    Ok(())
}
