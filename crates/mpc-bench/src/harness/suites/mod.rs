//! The benchmark suites: the catalogue of built-in models (`mpc-problem/1`
//! documents embedded in the binary, so that every problem goes through the
//! same validating reader), the shared samples, the random generator, and
//! data sets and folders of `mpc-problem/1` / `qp/1` files read by path.
//!
//! * [`types`]: the suite, problem and reference types;
//! * [`catalogue`]: the built-in models and samples, the suites `paper`,
//!   `classic`, `samples`, `scaling`;
//! * [`random`]: the suite `random`;
//! * [`loaders`]: documents to problems, the data sets and folders by path;
//! * [`load`] (here): a suite by name.
//!
//! | suite | problems | reference |
//! | --- | --- | --- |
//! | `paper` | §6.1 aircraft (n = 7, m = 2, ZOH Ts = 0.05 s, N = 30, \|u\| ≤ 4, \|Δu\| ≤ 1.5) and §6.2 quadrotor (n = 3, m = 1, output tracking of r = 1, ZOH Ts = 0.05 s, N = 40, \|u\| ≤ 2, \|Δu\| ≤ 0.5, y ≤ 1.1, P = DARE) | Clarabel 1e-10 |
//! | `classic` | double integrator (N = 30), OSQP's quadcopter (N = 10), Wang–Boyd oscillating masses (N = 30), AFTI-16 (N = 20) | Clarabel 1e-10 |
//! | `random` | OSQP benchmark "Control" generator, n ∈ `--sizes`, m = n/2, N = 10 | Clarabel 1e-10 |
//! | `samples` | the shared samples (`tests/data/problems/`, embedded) | their `.ref.json` |
//! | `scaling` | oscillating masses, N ∈ `--horizons` (above N = 200 the sparse form and the backends preferring it only: [`crate::harness::run::SCALING_DENSE_LIMIT`]) | Clarabel 1e-10 |
//! | `maros-meszaros` | `DATA/qp/*.json` (`--data DATA`) | manifest (published optima) |
//! | `qp-mpc` | `DATA/qp-mpc/*.json` | manifest (Clarabel + second solver) |
//! | a folder | every `*.json` in it | `NAME.ref.json`, else `manifest.json`, else Clarabel 1e-10 |

pub mod catalogue;
pub mod loaders;
pub mod random;
pub mod types;

pub use catalogue::{
    afti16, aircraft, classic, double_integrator, model, oscillating_masses, osqp_quadcopter,
    paper, quadrotor, samples, MODELS, SAMPLES,
};
pub use loaders::{folder, manifest_suite};
pub use random::random_control;
pub use types::{
    BenchProblem, BuiltinSuite, ProblemData, RefSource, Reference, SuiteOptions, SuiteSpec,
    SCALING_FAMILY,
};

use crate::error::BenchError;
use loaders::input;

/// Loads a suite.
pub fn load(spec: &SuiteSpec, opts: &SuiteOptions) -> Result<Vec<BenchProblem>, BenchError> {
    match spec {
        SuiteSpec::Builtin(BuiltinSuite::Paper) => paper(),
        SuiteSpec::Builtin(BuiltinSuite::Classic) => classic(),
        SuiteSpec::Builtin(BuiltinSuite::Random) => opts
            .sizes
            .iter()
            .map(|&n| random_control(n, opts.seed))
            .collect(),
        SuiteSpec::Builtin(BuiltinSuite::Samples) => samples(),
        SuiteSpec::Builtin(BuiltinSuite::Scaling) => opts
            .horizons
            .iter()
            .map(|&n| {
                let mut p = oscillating_masses("scaling", n)?;
                p.scaling = Some((SCALING_FAMILY.to_string(), n));
                Ok(p)
            })
            .collect(),
        SuiteSpec::Builtin(b @ (BuiltinSuite::MarosMeszaros | BuiltinSuite::QpMpc)) => {
            let data = opts.data.as_ref().ok_or_else(|| {
                input(format!(
                    "suite {}: needs --data DIR, the folder holding qp/ and qp-mpc/ (e.g. /work/shared/data)",
                    b.name()
                ))
            })?;
            let sub = if *b == BuiltinSuite::MarosMeszaros {
                "qp"
            } else {
                "qp-mpc"
            };
            manifest_suite(b.name(), &data.join(sub), opts.full)
        }
        SuiteSpec::Path(p) => folder(&spec.name(), p),
    }
}
