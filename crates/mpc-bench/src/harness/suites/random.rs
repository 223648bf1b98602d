//! The random suite: the OSQP benchmark's "Control" problems, generated from
//! a seed by the harness's own sampler ([`crate::noise`]), so a seed gives
//! the same problems on every platform.

use nalgebra::DMatrix;
use serde_json::json;

use super::loaders::{input, mpc};
use super::types::BenchProblem;
use crate::error::BenchError;
use crate::noise::Sampler;

/// The OSQP benchmark's "Control" problem (osqp_benchmarks,
/// problem_classes/control.py), seeded with ChaCha8 (`seed` and n):
/// A = I + 0.1·randn(n, n), scaled to spectral radius 1 − 1e-5 when it is
/// at least that (the original maps only the eigenvalues outside the
/// circle through the eigendecomposition; scaling the whole matrix keeps it
/// real and marginally stable the same way), B = randn(n, m) with m = n/2,
/// R = 0.1·I, Q = diag(10·rand) with each entry kept with probability 0.7,
/// Q_N = DARE, u ∈ [−rand, rand], x ∈ [−rand, rand], x₀ uniform in
/// [x_min/2, x_max/2], horizon 10.
pub fn random_control(n: usize, seed: u64) -> Result<BenchProblem, BenchError> {
    if !(2..=512).contains(&n) {
        return Err(input(format!(
            "--sizes: {n} is out of range (2 to 512 states)"
        )));
    }
    let m = n / 2;
    let mut rng = Sampler::seeded(seed.wrapping_mul(1_000_003).wrapping_add(n as u64));
    let mut a = DMatrix::<f64>::identity(n, n);
    for i in 0..n {
        for j in 0..n {
            a[(i, j)] += 0.1 * rng.standard_normal();
        }
    }
    let rho = a
        .complex_eigenvalues()
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max);
    let target = 1.0 - 1e-5;
    if rho >= target {
        a *= target / rho;
    }
    let b: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..m).map(|_| rng.standard_normal()).collect())
        .collect();
    let q: Vec<f64> = (0..n)
        .map(|_| {
            let w = 10.0 * rng.uniform();
            if rng.uniform() < 0.7 {
                w
            } else {
                0.0
            }
        })
        .collect();
    let u_min: Vec<f64> = (0..m).map(|_| -rng.uniform()).collect();
    let u_max: Vec<f64> = (0..m).map(|_| rng.uniform()).collect();
    let x_min: Vec<f64> = (0..n).map(|_| -rng.uniform()).collect();
    let x_max: Vec<f64> = (0..n).map(|_| rng.uniform()).collect();
    let x0: Vec<f64> = (0..n)
        .map(|i| 0.5 * x_min[i] + rng.uniform() * 0.5 * (x_max[i] - x_min[i]))
        .collect();
    let a_rows: Vec<Vec<f64>> = (0..n)
        .map(|i| (0..n).map(|j| a[(i, j)]).collect())
        .collect();
    let mut p = mpc(
        "random",
        json!({
            "format": "mpc-problem/1",
            "name": format!("control_n{n}"),
            "model": {"A": a_rows, "B": b},
            "horizon": 10,
            "cost": {"Q": {"diag": q}, "R": {"diag": vec![0.1; m]}, "P": "dare"},
            "constraints": {"u_min": u_min, "u_max": u_max, "x_min": x_min, "x_max": x_max},
            "x0": x0
        }),
    )?;
    p.suite = "random".into();
    Ok(p)
}
