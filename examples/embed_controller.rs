//! The loop a user copies: build the problem (here from JSON; a problem
//! built in code works the same), make a [`Controller`] once, then at every
//! sample measure, step, apply.
//!
//! ```text
//! cargo run --example embed_controller
//! ```

use mpc_engine::mpc_qp::{Controller, Formulation, MpcProblem};
use mpc_engine::qp_backends::{Backend, CommonSettings};

/// The quadrotor altitude problem of formats.md: output tracking of y = 1.
const PROBLEM: &str = r#"{
  "format": "mpc-problem/1",
  "name": "quadrotor-altitude",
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
  "reference": [[1.0]]
}"#;

/// A stand-in for the real system: the nominal model, advanced by `apply`.
struct Plant {
    problem: MpcProblem,
    x: Vec<f64>,
}

impl Plant {
    fn measure(&self) -> Vec<f64> {
        self.x.clone()
    }
    fn apply(&mut self, u: &[f64]) {
        let x = nalgebra::DVector::from_column_slice(&self.x);
        let u = nalgebra::DVector::from_column_slice(u);
        self.x = (&self.problem.model.a * x + &self.problem.model.b * u)
            .as_slice()
            .to_vec();
    }
    fn output(&self) -> f64 {
        self.problem
            .output(&nalgebra::DVector::from_column_slice(&self.x), None)[0]
    }
}

/// Runs 80 samples (4 s) and returns the final output.
pub fn run() -> Result<f64, Box<dyn std::error::Error>> {
    let problem = MpcProblem::from_json_str(PROBLEM)?;
    let mut ctrl = Controller::new(
        &problem,
        Formulation::Condensed,
        Backend::Clarabel,
        &CommonSettings::default(),
    )?;
    let mut plant = Plant {
        x: problem.x0.as_slice().to_vec(),
        problem,
    };
    for _ in 0..80 {
        let x = plant.measure();
        let u = ctrl.step(&x)?; // never NaN: on a failed solve, the clipped fallback
        plant.apply(u);
    }
    let report = ctrl.last_report().ok_or("no step was taken")?;
    println!(
        "after {} steps: y = {:.4}, last status {}, {} iterations, {:.1} µs per step",
        ctrl.step_count(),
        plant.output(),
        report.status,
        report.iterations,
        report.step_time_s * 1e6
    );
    Ok(plant.output())
}

#[allow(dead_code)]
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let y = run()?;
    assert!(
        (y - 1.0).abs() < 1e-2,
        "the output settles at the reference: y = {y}"
    );
    Ok(())
}
