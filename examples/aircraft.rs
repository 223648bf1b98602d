//! §6.1: the 7-state aircraft makes a 2° pitch-angle step with its
//! elevator inputs bounded by ±4 and its pitch rate, read through the
//! paper's rank-deficient C (two equal rows), bounded by ±12 °/s.
//!
//! ```text
//! cargo run --example aircraft
//! ```

use mpc_engine::mpc_bench::commands::scenario::{aircraft_problem, AIRCRAFT_PITCH_DEG};
use mpc_engine::mpc_qp::{Controller, Formulation};
use mpc_engine::qp_backends::{Backend, CommonSettings};
use nalgebra::DVector;

/// Final pitch angle and largest |pitch rate| (both in degrees) after `steps` samples.
pub fn run(steps: usize) -> Result<(f64, f64), Box<dyn std::error::Error>> {
    let problem = aircraft_problem()?;
    let mut ctrl = Controller::new(
        &problem,
        Formulation::Sparse,
        Backend::Clarabel,
        &CommonSettings::default(),
    )?;
    let deg = 57.2958;
    let mut x = problem.x0.clone();
    let mut max_rate: f64 = 0.0;
    for k in 0..steps {
        let u = DVector::from_column_slice(ctrl.step(x.as_slice())?);
        x = &problem.model.a * &x + &problem.model.b * &u;
        max_rate = max_rate.max((x[2] * deg).abs());
        if k % 20 == 19 {
            println!(
                "t = {:.2} s: pitch {:+.3}°, pitch rate {:+.3}°/s, u = {:+.3?}",
                (k + 1) as f64 * 0.05,
                x[1] * deg,
                x[2] * deg,
                u.as_slice()
            );
        }
    }
    Ok((x[1] * deg, max_rate))
}

#[allow(dead_code)]
fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (pitch, max_rate) = run(120)?;
    assert!(
        (pitch - AIRCRAFT_PITCH_DEG).abs() < 0.05,
        "the pitch settles at 2°: {pitch}"
    );
    assert!(
        max_rate <= 12.0 + 1e-6,
        "the pitch-rate bound holds: {max_rate}"
    );
    Ok(())
}
