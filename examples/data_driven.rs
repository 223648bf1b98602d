//! Data-driven MPC in three moves: record input–output data, fit the
//! multi-step predictor, control with it. The controller never sees the
//! model: it steps on the measured output and keeps the past window itself.
//!
//! ```text
//! cargo run --example data_driven
//! ```

use mpc_engine::mpc_qp::data_driven::{Dataset, FitOptions, Predictor, SimulationOptions};
use mpc_engine::mpc_qp::{Controller, MpcProblem};
use mpc_engine::qp_backends::{Backend, CommonSettings};
use nalgebra::DVector;

/// Output tracking of y = 1 with bounded inputs and rates; the model is
/// only used to record the data and to play the plant.
const PROBLEM: &str = r#"{
  "format": "mpc-problem/1",
  "name": "data-driven-tracking",
  "model": { "A": [[0.9, 0.2], [-0.1, 0.7]], "B": [[0.0], [1.0]], "C": [[1.0, 0.0]] },
  "horizon": 15,
  "cost": { "track": "output", "Q": [[10]], "R": [[0.1]], "P": [[10]] },
  "constraints": { "u_min": [-1], "u_max": [1], "du_min": [-0.3], "du_max": [0.3] },
  "x0": [0, 0],
  "reference": [[1.0]]
}"#;

/// Records 400 PRBS samples, fits (L = 4, future N + 1), runs 60 samples
/// from rest and returns the final output.
pub fn run() -> Result<f64, Box<dyn std::error::Error>> {
    let problem = MpcProblem::from_json_str(PROBLEM)?;
    let (a, b) = (&problem.model.a, &problem.model.b);
    // 1. record (here: simulated, seeded; from a CSV log: Dataset::from_csv_str)
    let options = SimulationOptions {
        samples: 400,
        seed: 1,
        ..SimulationOptions::default()
    };
    let data = Dataset::simulate(&problem.model, &options)?;
    // 2. fit y_f ≈ Φ [u_p; y_p; u_f]
    let fit = FitOptions {
        past: 4,
        future: problem.horizon + 1,
        lambda: 0.0,
    };
    let predictor = Predictor::fit(&data, &fit)?;
    // 3. control: the plant is at rest, which the zero past window says too
    let settings = CommonSettings::default();
    let mut ctrl = Controller::data_driven(&predictor, &problem, Backend::Clarabel, &settings)?;
    let mut x = DVector::zeros(2);
    let mut y = vec![0.0]; // the output of the last sample
    for _ in 0..60 {
        let u = DVector::from_column_slice(ctrl.step(&y)?);
        y = problem.output(&x, Some(&u)).as_slice().to_vec();
        x = a * &x + b * &u;
    }
    println!("after {} steps: y = {:.4}", ctrl.step_count(), y[0]);
    Ok(y[0])
}

#[allow(dead_code)]
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let y = run()?;
    assert!((y - 1.0).abs() < 1e-2, "the output settles at 1: y = {y}");
    Ok(())
}
