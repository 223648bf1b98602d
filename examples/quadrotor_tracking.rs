//! §6.2 in user code: the quadrotor follows a target that suddenly
//! accelerates at step 52; the controller only sees the target's current
//! position and velocity and extrapolates them over its horizon. Every
//! built backend among clarabel, newton-pd and subgradient (100 iterations
//! per step) is run; `mpc-bench scenario uav-tracking` is the full table.
//!
//! ```text
//! cargo run --example quadrotor_tracking
//! ```

use mpc_engine::mpc_bench::commands::scenario::{uav_problem, uav_target, UAV_TS};
use mpc_engine::mpc_qp::{Controller, Formulation};
use mpc_engine::qp_backends::{Backend, CommonSettings};
use nalgebra::DVector;

/// Closed-loop RMS tracking error of each backend over `steps` samples.
pub fn run(steps: usize) -> Result<Vec<(Backend, f64)>, Box<dyn std::error::Error>> {
    let problem = uav_problem(steps)?;
    let mut results = Vec::new();
    for backend in [Backend::Clarabel, Backend::NewtonPd, Backend::Subgradient] {
        if !backend.is_built() {
            continue;
        }
        // The formulation the backend is designed for; a fixed budget of 100
        // iterations per step for a method whose budget-limited iterate is usable.
        let formulation = Formulation::preferred_for(backend);
        let budget = backend.capabilities().budget_iterate_usable.then_some(100);
        let settings = CommonSettings {
            max_iter: budget,
            ..CommonSettings::default()
        };
        let mut ctrl = Controller::new(&problem, formulation, backend, &settings)?;
        let mut x = problem.x0.clone();
        let mut sum_sq = 0.0;
        for k in 0..steps {
            // What the camera gives: the target now and its velocity.
            let p = uav_target(k);
            let v = if k == 0 {
                0.0
            } else {
                (p - uav_target(k - 1)) / UAV_TS
            };
            ctrl.set_references_with(&mut |j, r| r[0] = p + j as f64 * UAV_TS * v)?;
            let u = DVector::from_column_slice(ctrl.step(x.as_slice())?);
            x = &problem.model.a * &x + &problem.model.b * &u;
            let y = problem.output(&x, None)[0];
            sum_sq += (y - uav_target(k + 1)).powi(2);
        }
        let rms = (sum_sq / steps as f64).sqrt();
        println!("{backend:>12}: tracking RMS {rms:.4} m over {steps} steps");
        results.push((backend, rms));
    }
    Ok(results)
}

#[allow(dead_code)]
fn main() -> Result<(), Box<dyn std::error::Error>> {
    for (backend, rms) in run(150)? {
        assert!(rms < 1.0, "{backend}: the target is followed (RMS {rms})");
    }
    Ok(())
}
