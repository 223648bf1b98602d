//! The seeded random numbers of the command line: uniform draws and standard
//! normal draws from one ChaCha8 stream, so a seed fixes every random suite
//! problem and every disturbance sequence on every platform.
//!
//! A normal draw is Box–Muller on two uniforms: with u₁ ∈ (0, 1] and
//! u₂ ∈ [0, 1), z = √(−2 ln u₁) · cos(2π u₂) is N(0, 1). It consumes two
//! uniforms of the stream (u₁ first) and uses only the cosine branch, so the
//! stream is the same whatever else is drawn in between.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A seeded stream of uniform and standard normal numbers.
#[derive(Debug, Clone)]
pub struct Sampler {
    rng: ChaCha8Rng,
}

impl Sampler {
    /// The stream of `seed` (ChaCha8).
    pub fn seeded(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// A uniform draw in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.rng.random::<f64>()
    }

    /// A standard normal draw (Box–Muller, see the module docs).
    pub fn standard_normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seed_fixes_the_stream() {
        let (mut a, mut b, mut c) = (Sampler::seeded(7), Sampler::seeded(7), Sampler::seeded(8));
        let xa: Vec<f64> = (0..16).map(|_| a.standard_normal()).collect();
        let xb: Vec<f64> = (0..16).map(|_| b.standard_normal()).collect();
        let xc: Vec<f64> = (0..16).map(|_| c.standard_normal()).collect();
        assert_eq!(xa, xb);
        assert_ne!(xa, xc);
    }

    #[test]
    fn a_normal_draw_is_box_muller_on_the_next_two_uniforms() {
        let (mut s, mut u) = (Sampler::seeded(3), Sampler::seeded(3));
        for _ in 0..8 {
            let z = s.standard_normal();
            let (u1, u2) = (1.0 - u.uniform(), u.uniform());
            let expected = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
            assert_eq!(z, expected);
        }
    }

    #[test]
    fn normal_draws_have_mean_zero_and_variance_one() {
        let mut s = Sampler::seeded(11);
        let k = 200_000;
        let x: Vec<f64> = (0..k).map(|_| s.standard_normal()).collect();
        let mean = x.iter().sum::<f64>() / k as f64;
        let var = x.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (k - 1) as f64;
        // standard errors: 1/√k ≈ 2.2e-3 for the mean, √(2/k) ≈ 3.2e-3 for the variance
        assert!(mean.abs() < 0.012, "mean {mean}");
        assert!((var - 1.0).abs() < 0.016, "variance {var}");
        let within_1 = x.iter().filter(|v| v.abs() <= 1.0).count() as f64 / k as f64;
        assert!(
            (within_1 - 0.682_689).abs() < 0.006,
            "P(|z| ≤ 1) = {within_1}"
        );
    }
}
