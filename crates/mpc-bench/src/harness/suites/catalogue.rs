//! The catalogue: the built-in problems, embedded in the binary, and the
//! built-in suites made of them.
//!
//! * [`MODELS`]: the models of `crates/mpc-bench/data/models/*.json`,
//!   `mpc-problem/1` documents at a default horizon, each with a
//!   `description` key saying where it comes from; [`model`] sets the
//!   horizon N and names the problem `NAME_N{N}`;
//! * [`SAMPLES`]: the shared samples of `tests/data/problems/` with their
//!   `.ref.json` references;
//! * the suites `paper` ([`paper`]), `classic` ([`classic`]), `samples`
//!   ([`samples`]) and the scaling family ([`oscillating_masses`]).
//!
//! Every problem goes through the same validating reader as a file given
//! on the command line.

use serde_json::{json, Value};

use super::loaders::{from_documents, input, mpc};
use super::types::BenchProblem;
use crate::error::BenchError;

/// The built-in models: name and `mpc-problem/1` text (`data/models/NAME.json`).
pub const MODELS: &[(&str, &str)] = &[
    ("afti16", include_str!("../../../data/models/afti16.json")),
    (
        "aircraft",
        include_str!("../../../data/models/aircraft.json"),
    ),
    (
        "double_integrator",
        include_str!("../../../data/models/double_integrator.json"),
    ),
    (
        "osqp_quadcopter",
        include_str!("../../../data/models/osqp_quadcopter.json"),
    ),
    (
        "quadrotor",
        include_str!("../../../data/models/quadrotor.json"),
    ),
];

/// The shared samples of the workspace (`tests/data/problems/`, the one
/// copy every crate's tests read): each problem with its reference, embedded
/// in the binary.
pub const SAMPLES: &[(&str, &str, &str)] = &[
    (
        "aircraft_ts005_input_bounds",
        include_str!("../../../../../tests/data/problems/aircraft_ts005_input_bounds.json"),
        include_str!("../../../../../tests/data/problems/aircraft_ts005_input_bounds.ref.json"),
    ),
    (
        "formats_example",
        include_str!("../../../../../tests/data/problems/formats_example.json"),
        include_str!("../../../../../tests/data/problems/formats_example.ref.json"),
    ),
    (
        "infeasible_double_integrator",
        include_str!("../../../../../tests/data/problems/infeasible_double_integrator.json"),
        include_str!("../../../../../tests/data/problems/infeasible_double_integrator.ref.json"),
    ),
    (
        "oscillating_masses_N15",
        include_str!("../../../../../tests/data/problems/oscillating_masses_N15.json"),
        include_str!("../../../../../tests/data/problems/oscillating_masses_N15.ref.json"),
    ),
    (
        "qp_small_mixed_n8",
        include_str!("../../../../../tests/data/problems/qp_small_mixed_n8.json"),
        include_str!("../../../../../tests/data/problems/qp_small_mixed_n8.ref.json"),
    ),
    (
        "qp_tiny",
        include_str!("../../../../../tests/data/problems/qp_tiny.json"),
        include_str!("../../../../../tests/data/problems/qp_tiny.ref.json"),
    ),
    (
        "soft_double_integrator",
        include_str!("../../../../../tests/data/problems/soft_double_integrator.json"),
        include_str!("../../../../../tests/data/problems/soft_double_integrator.ref.json"),
    ),
    (
        "uav_state_tracking",
        include_str!("../../../../../tests/data/problems/uav_state_tracking.json"),
        include_str!("../../../../../tests/data/problems/uav_state_tracking.ref.json"),
    ),
];

/// The document `text` at horizon `horizon`, named `{base}_N{horizon}`.
fn at_horizon(
    suite: &str,
    base: &str,
    what: &str,
    text: &str,
    horizon: usize,
) -> Result<BenchProblem, BenchError> {
    let mut doc: Value = serde_json::from_str(text).map_err(|e| input(format!("{what}: {e}")))?;
    doc["horizon"] = json!(horizon);
    doc["name"] = json!(format!("{base}_N{horizon}"));
    mpc(suite, doc)
}

/// The catalogue model `name` ([`MODELS`]) at horizon `horizon`, named
/// `{name}_N{horizon}`, in suite `suite`.
pub fn model(name: &str, suite: &str, horizon: usize) -> Result<BenchProblem, BenchError> {
    let text = MODELS
        .iter()
        .find(|m| m.0 == name)
        .map(|m| m.1)
        .ok_or_else(|| {
            let known: Vec<&str> = MODELS.iter().map(|m| m.0).collect();
            input(format!(
                "no built-in model named {name} (known: {})",
                known.join(", ")
            ))
        })?;
    at_horizon(suite, name, name, text, horizon)
}

/// The paper's problems: §6.1 aircraft (N = 30) and §6.2 quadrotor (N = 40).
pub fn paper() -> Result<Vec<BenchProblem>, BenchError> {
    Ok(vec![aircraft("paper", 30)?, quadrotor("paper", 40)?])
}

/// The classic problems: double integrator (N = 30), OSQP's quadcopter
/// (N = 10), oscillating masses (N = 30), AFTI-16 (N = 20).
pub fn classic() -> Result<Vec<BenchProblem>, BenchError> {
    Ok(vec![
        double_integrator("classic", 30)?,
        osqp_quadcopter("classic", 10)?,
        oscillating_masses("classic", 30)?,
        afti16("classic", 20)?,
    ])
}

/// The §6.1 aircraft (`data/models/aircraft.json`): the A of the shared
/// sample `aircraft_ts005_input_bounds`, B 7×2 with 20.2 at (4, 0) and
/// (5, 1), ZOH with Ts = 0.05 s; |u| ≤ 4, |Δu| ≤ 1.5.
pub fn aircraft(suite: &str, horizon: usize) -> Result<BenchProblem, BenchError> {
    model("aircraft", suite, horizon)
}

/// The §6.2 quadrotor altitude model (`data/models/quadrotor.json`):
/// output tracking of y = 1, P = DARE; |u| ≤ 2, |Δu| ≤ 0.5, y ≤ 1.1.
pub fn quadrotor(suite: &str, horizon: usize) -> Result<BenchProblem, BenchError> {
    model("quadrotor", suite, horizon)
}

/// A double integrator (`data/models/double_integrator.json`, Ts = 0.1 s):
/// |u| ≤ 0.5, |v| ≤ 0.5, from rest at position 1, P = DARE.
pub fn double_integrator(suite: &str, horizon: usize) -> Result<BenchProblem, BenchError> {
    model("double_integrator", suite, horizon)
}

/// The 12-state quadcopter of OSQP's MPC example
/// (`data/models/osqp_quadcopter.json`; its horizon is N = 10).
pub fn osqp_quadcopter(suite: &str, horizon: usize) -> Result<BenchProblem, BenchError> {
    model("osqp_quadcopter", suite, horizon)
}

/// The AFTI-16 aircraft of Bemporad's MPC Toolbox demo
/// (`data/models/afti16.json`): output tracking of pitch 10°, attack 0.
pub fn afti16(suite: &str, horizon: usize) -> Result<BenchProblem, BenchError> {
    model("afti16", suite, horizon)
}

/// The Wang–Boyd oscillating masses (6 masses, n = 12, m = 3): the model,
/// weights, bounds and x₀ of the shared sample `oscillating_masses_N15`, at
/// horizon `horizon`, named `oscillating_masses_N{horizon}`.
pub fn oscillating_masses(suite: &str, horizon: usize) -> Result<BenchProblem, BenchError> {
    let text = SAMPLES
        .iter()
        .find(|s| s.0 == "oscillating_masses_N15")
        .map(|s| s.1)
        .ok_or_else(|| input("the oscillating masses sample is missing from the binary"))?;
    at_horizon(
        suite,
        "oscillating_masses",
        "oscillating_masses_N15",
        text,
        horizon,
    )
}

/// The shared samples embedded in the binary, with their references.
pub fn samples() -> Result<Vec<BenchProblem>, BenchError> {
    SAMPLES
        .iter()
        .map(|&(name, text, ref_text)| {
            let doc: Value =
                serde_json::from_str(text).map_err(|e| input(format!("samples/{name}: {e}")))?;
            let r: Value = serde_json::from_str(ref_text)
                .map_err(|e| input(format!("samples/{name}.ref.json: {e}")))?;
            from_documents("samples", name, &doc, Some(&r))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::harness::suites::ProblemData;

    #[test]
    fn every_model_loads_at_its_own_and_other_horizons() {
        for &(name, text) in MODELS {
            let doc: Value = serde_json::from_str(text).unwrap();
            assert_eq!(doc["name"], name, "data/models/{name}.json names itself");
            assert!(doc["description"].is_string(), "{name}: a description");
            let own = doc["horizon"].as_u64().unwrap() as usize;
            for n in [1, own, 2 * own] {
                let p = model(name, "t", n).unwrap();
                assert_eq!(p.name, format!("{name}_N{n}"));
                let ProblemData::Mpc(pb) = &p.data else {
                    panic!("{name} is an MPC problem")
                };
                assert_eq!(pb.horizon, n);
            }
        }
        let e = model("nope", "t", 3).unwrap_err().to_string();
        assert!(e.contains("nope") && e.contains("aircraft"), "{e}");
    }

    #[test]
    fn the_samples_are_every_shared_problem_file() {
        let dir =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/problems");
        let mut on_disk: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .filter(|n| n.ends_with(".json") && !n.ends_with(".ref.json"))
            .map(|n| n.trim_end_matches(".json").to_string())
            .collect();
        on_disk.sort();
        let embedded: Vec<&str> = SAMPLES.iter().map(|s| s.0).collect();
        assert_eq!(embedded, on_disk);
        for &(name, text, reference) in SAMPLES {
            assert_eq!(
                text,
                std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap()
            );
            let r = std::fs::read_to_string(dir.join(format!("{name}.ref.json"))).unwrap();
            assert_eq!(reference, r);
        }
    }
}
