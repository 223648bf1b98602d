//! The benchmark suites: problems built in code (as `mpc-problem/1`
//! documents, so that every problem goes through the same validating
//! reader), the shared samples embedded in the binary, and folders of
//! `mpc-problem/1` / `qp/1` files.
//!
//! | suite | problems | reference |
//! | --- | --- | --- |
//! | `paper` | §6.1 aircraft (n = 7, m = 2, ZOH Ts = 0.05 s, N = 30, \|u\| ≤ 4, \|Δu\| ≤ 1.5) and §6.2 quadrotor (n = 3, m = 1, output tracking of r = 1, ZOH Ts = 0.05 s, N = 40, \|u\| ≤ 2, \|Δu\| ≤ 0.5, y ≤ 1.1, P = DARE) | Clarabel 1e-10 |
//! | `classic` | double integrator (N = 30), OSQP's quadcopter (N = 10), Wang–Boyd oscillating masses (N = 30), AFTI-16 (N = 20) | Clarabel 1e-10 |
//! | `random` | OSQP benchmark "Control" generator, n ∈ `--sizes`, m = n/2, N = 10 | Clarabel 1e-10 |
//! | `samples` | the shared samples (crates/mpc-bench/data/samples) | their `.ref.json` |
//! | `scaling` | oscillating masses, N ∈ `--horizons` | Clarabel 1e-10 |
//! | `maros-meszaros` | `DATA/qp/*.json` (`--data DATA`) | manifest (published optima) |
//! | `qp-mpc` | `DATA/qp-mpc/*.json` | manifest (Clarabel + second solver) |
//! | a folder | every `*.json` in it | `NAME.ref.json`, else `manifest.json`, else Clarabel 1e-10 |

use std::path::{Path, PathBuf};

use mpc_qp::MpcProblem;
use nalgebra::DMatrix;
use qp_backends::{Qp, Status};
use serde_json::{json, Value};

use crate::error::BenchError;
use crate::files::read_json;
use crate::noise::Sampler;

/// The built-in samples: each problem with its reference, embedded in the binary.
pub const SAMPLES: &[(&str, &str, &str)] = &[
    (
        "aircraft_ts005_input_bounds",
        include_str!("../../data/samples/aircraft_ts005_input_bounds.json"),
        include_str!("../../data/samples/aircraft_ts005_input_bounds.ref.json"),
    ),
    (
        "formats_example",
        include_str!("../../data/samples/formats_example.json"),
        include_str!("../../data/samples/formats_example.ref.json"),
    ),
    (
        "infeasible_double_integrator",
        include_str!("../../data/samples/infeasible_double_integrator.json"),
        include_str!("../../data/samples/infeasible_double_integrator.ref.json"),
    ),
    (
        "oscillating_masses_N15",
        include_str!("../../data/samples/oscillating_masses_N15.json"),
        include_str!("../../data/samples/oscillating_masses_N15.ref.json"),
    ),
    (
        "qp_small_mixed_n8",
        include_str!("../../data/samples/qp_small_mixed_n8.json"),
        include_str!("../../data/samples/qp_small_mixed_n8.ref.json"),
    ),
    (
        "qp_tiny",
        include_str!("../../data/samples/qp_tiny.json"),
        include_str!("../../data/samples/qp_tiny.ref.json"),
    ),
    (
        "soft_double_integrator",
        include_str!("../../data/samples/soft_double_integrator.json"),
        include_str!("../../data/samples/soft_double_integrator.ref.json"),
    ),
    (
        "uav_state_tracking",
        include_str!("../../data/samples/uav_state_tracking.json"),
        include_str!("../../data/samples/uav_state_tracking.ref.json"),
    ),
];

/// The family name of the scaling suite (time against N).
pub const SCALING_FAMILY: &str = "oscillating_masses";

/// A built-in suite, by the name used with `--suite`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum BuiltinSuite {
    /// The paper's §6.1 aircraft and §6.2 quadrotor.
    Paper,
    /// Double integrator, OSQP's quadcopter, oscillating masses, AFTI-16.
    Classic,
    /// The OSQP benchmark's random "Control" problems.
    Random,
    /// The shared samples, embedded.
    Samples,
    /// The oscillating masses at several horizons (time against N).
    Scaling,
    /// The Maros–Meszaros QPs of `--data DIR/qp`.
    MarosMeszaros,
    /// The qpbenchmark MPC QPs of `--data DIR/qp-mpc`.
    QpMpc,
}

impl BuiltinSuite {
    /// Every built-in suite.
    pub const ALL: [BuiltinSuite; 7] = [
        BuiltinSuite::Paper,
        BuiltinSuite::Classic,
        BuiltinSuite::Random,
        BuiltinSuite::Samples,
        BuiltinSuite::Scaling,
        BuiltinSuite::MarosMeszaros,
        BuiltinSuite::QpMpc,
    ];

    /// The suites of a run without `--suite` (no data folder needed).
    pub const DEFAULT: [BuiltinSuite; 5] = [
        BuiltinSuite::Paper,
        BuiltinSuite::Classic,
        BuiltinSuite::Random,
        BuiltinSuite::Samples,
        BuiltinSuite::Scaling,
    ];

    /// The name used with `--suite` and in case keys.
    pub fn name(self) -> &'static str {
        match self {
            BuiltinSuite::Paper => "paper",
            BuiltinSuite::Classic => "classic",
            BuiltinSuite::Random => "random",
            BuiltinSuite::Samples => "samples",
            BuiltinSuite::Scaling => "scaling",
            BuiltinSuite::MarosMeszaros => "maros-meszaros",
            BuiltinSuite::QpMpc => "qp-mpc",
        }
    }
}

/// What `--suite` names: a built-in suite or a folder of problem files.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SuiteSpec {
    /// A built-in suite.
    Builtin(BuiltinSuite),
    /// A folder of `mpc-problem/1` and `qp/1` files.
    Path(PathBuf),
}

impl SuiteSpec {
    /// A built-in name, else a path (checked when the suite is loaded).
    pub fn parse(s: &str) -> SuiteSpec {
        match BuiltinSuite::ALL.into_iter().find(|b| b.name() == s) {
            Some(b) => SuiteSpec::Builtin(b),
            None => SuiteSpec::Path(PathBuf::from(s)),
        }
    }

    /// The suite's name in case keys: the built-in name, or the folder's last component.
    pub fn name(&self) -> String {
        match self {
            SuiteSpec::Builtin(b) => b.name().to_string(),
            SuiteSpec::Path(p) => p
                .file_name()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_else(|| p.display().to_string()),
        }
    }

    /// How it is written on the command line.
    pub fn arg(&self) -> String {
        match self {
            SuiteSpec::Builtin(b) => b.name().to_string(),
            SuiteSpec::Path(p) => p.display().to_string(),
        }
    }
}

/// Where a reference value comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RefSource {
    /// A `NAME.ref.json` beside the problem (the shared samples).
    RefFile,
    /// The value in a data set's `manifest.json`.
    Manifest,
    /// A Clarabel solve at tolerance 1e-10 by the harness.
    Clarabel,
    /// No reference could be obtained.
    None,
}

impl RefSource {
    /// The label written in reports (`ref_source`).
    pub fn as_str(self) -> &'static str {
        match self {
            RefSource::RefFile => "ref.json",
            RefSource::Manifest => "manifest",
            RefSource::Clarabel => "clarabel-1e-10",
            RefSource::None => "none",
        }
    }
}

/// A trusted answer: the status and, when it has one, the optimal value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// The reference status.
    pub status: Status,
    /// The optimal cost (MPC) or objective (QP).
    pub value: Option<f64>,
    /// Where it comes from.
    pub source: RefSource,
}

/// The data of a problem.
#[derive(Debug, Clone)]
pub enum ProblemData {
    /// An MPC problem (solved in each formulation; `problem.cost(u)` reported).
    Mpc(Box<MpcProblem>),
    /// A QP (solved as it is; its objective reported).
    Qp(Box<Qp>),
}

/// One problem of a suite.
#[derive(Debug, Clone)]
pub struct BenchProblem {
    /// The suite's name.
    pub suite: String,
    /// The problem's name (unique within the suite).
    pub name: String,
    /// The data.
    pub data: ProblemData,
    /// The reference given with the problem, if any (else the harness solves for one).
    pub reference: Option<Reference>,
    /// The family and horizon, for the scaling fit.
    pub scaling: Option<(String, usize)>,
}

/// What the loaders need besides the suite: sizes, horizons, data folder, quick or full.
#[derive(Debug, Clone)]
pub struct SuiteOptions {
    /// State dimensions of the random suite.
    pub sizes: Vec<usize>,
    /// Horizons of the scaling suite.
    pub horizons: Vec<usize>,
    /// The folder holding `qp/` and `qp-mpc/`.
    pub data: Option<PathBuf>,
    /// `--full`: every problem of the data sets (else a cross-section).
    pub full: bool,
    /// Seed of the random suite.
    pub seed: u64,
}

fn input(e: impl std::fmt::Display) -> BenchError {
    BenchError::Input(e.to_string())
}

fn mpc(suite: &str, doc: Value) -> Result<BenchProblem, BenchError> {
    let problem = MpcProblem::from_json(&doc).map_err(|e| input(format!("{suite}: {e}")))?;
    Ok(BenchProblem {
        suite: suite.to_string(),
        name: problem.name.clone(),
        data: ProblemData::Mpc(Box::new(problem)),
        reference: None,
        scaling: None,
    })
}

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

/// The paper's problems: §6.1 aircraft and §6.2 quadrotor.
pub fn paper() -> Result<Vec<BenchProblem>, BenchError> {
    Ok(vec![aircraft("paper", 30)?, quadrotor("paper", 40)?])
}

/// The §6.1 aircraft: A of shared/problems/aircraft_ts005_input_bounds.json,
/// B 7×2 with 20.2 at (4, 0) and (5, 1), continuous, ZOH with Ts = 0.05 s;
/// the weights and x₀ of that file; |u| ≤ 4 and |Δu| ≤ 1.5 (u_prev = 0).
pub fn aircraft(suite: &str, horizon: usize) -> Result<BenchProblem, BenchError> {
    let a = json!([
        [-0.322, 0.064, 0.0364, -0.9917, 0.0003, 0.0008, 0],
        [0, 0, 1, 0.0037, 0, 0, 0],
        [-30.64, 0, -3.678, 0.0046, -0.7333, 0.1315, 0],
        [8.5396, 0, -0.025, -0.476, -0.0319, -0.062, 0],
        [0, 0, 0, 0, -20.2, 0, 0],
        [0, 0, 0, 0, 0, -20.2, 0],
        [0, 0, 0, 57.29, 0, 0, 0]
    ]);
    let mut b = vec![vec![0.0; 2]; 7];
    b[4][0] = 20.2;
    b[5][1] = 20.2;
    mpc(
        suite,
        json!({
            "format": "mpc-problem/1",
            "name": format!("aircraft_N{horizon}"),
            "model": {"time": "continuous", "sample_time": 0.05, "A": a, "B": b},
            "horizon": horizon,
            "cost": {"Q": {"diag": [20, 10, 1, 20, 0, 0, 0.01]}, "R": {"diag": [0.01, 0.01]}},
            "constraints": {"u_min": [-4, -4], "u_max": [4, 4], "du_min": [-1.5, -1.5], "du_max": [1.5, 1.5]},
            "x0": [0.02, 0.3, 0.1, 0.05, 0, 0, 0]
        }),
    )
}

/// The §6.2 quadrotor altitude model (A, B, C of the paper), ZOH with
/// Ts = 0.05 s, tracking y = 1 with Q = 10, R = 0.1, P = DARE; |u| ≤ 2,
/// |Δu| ≤ 0.5, y ≤ 1.1 (overshoot limit).
pub fn quadrotor(suite: &str, horizon: usize) -> Result<BenchProblem, BenchError> {
    mpc(
        suite,
        json!({
            "format": "mpc-problem/1",
            "name": format!("quadrotor_N{horizon}"),
            "model": {
                "time": "continuous", "sample_time": 0.05,
                "A": [[-3.3978, 0.0227, 0.0972], [0, 0, 1], [-1.0041, 0, -2.2879]],
                "B": [[0.7683], [0], [-5.9902]],
                "C": [[3, -2, 1]]
            },
            "horizon": horizon,
            "cost": {"track": "output", "Q": [[10]], "R": [[0.1]], "P": "dare"},
            "constraints": {"u_min": [-2], "u_max": [2], "du_min": [-0.5], "du_max": [0.5], "y_max": [1.1]},
            "x0": [0, 0, 0],
            "u_prev": [0],
            "reference": [[1.0]]
        }),
    )
}

/// The classic problems.
pub fn classic() -> Result<Vec<BenchProblem>, BenchError> {
    Ok(vec![
        double_integrator("classic", 30)?,
        osqp_quadcopter("classic", 10)?,
        oscillating_masses("classic", 30)?,
        afti16("classic", 20)?,
    ])
}

/// A double integrator (Ts = 0.1 s): position and velocity, |u| ≤ 0.5,
/// |v| ≤ 0.5, from rest at position 1; Q = diag(1, 0.1), R = 0.1, P = DARE.
pub fn double_integrator(suite: &str, horizon: usize) -> Result<BenchProblem, BenchError> {
    mpc(
        suite,
        json!({
            "format": "mpc-problem/1",
            "name": format!("double_integrator_N{horizon}"),
            "model": {"A": [[1, 0.1], [0, 1]], "B": [[0.005], [0.1]]},
            "horizon": horizon,
            "cost": {"Q": {"diag": [1, 0.1]}, "R": [[0.1]], "P": "dare"},
            "constraints": {"u_min": [-0.5], "u_max": [0.5], "x_min": [null, -0.5], "x_max": [null, 0.5]},
            "x0": [1, 0]
        }),
    )
}

/// The 12-state quadcopter of OSQP's documentation, "Model predictive
/// control (MPC)" example (osqp.org/docs/examples/mpc.html): the published
/// discrete-time Ad, Bd, input bounds 9.6 − u₀ ≤ u ≤ 13 − u₀ with
/// u₀ = 10.5916 (hover), |φ|, |θ| ≤ π/6, z ≥ −1, Q = diag(0, 0, 10, 10, 10,
/// 10, 0, 0, 0, 5, 5, 5), Q_N = Q, R = 0.1·I, x₀ = 0, reference
/// x_r = e₃ (altitude 1). The example's horizon is N = 10.
pub fn osqp_quadcopter(suite: &str, horizon: usize) -> Result<BenchProblem, BenchError> {
    let ad = json!([
        [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0],
        [0.0488, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0016, 0.0, 0.0, 0.0992, 0.0, 0.0],
        [0.0, -0.0488, 0.0, 0.0, 1.0, 0.0, 0.0, -0.0016, 0.0, 0.0, 0.0992, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0992],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        [0.9734, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0488, 0.0, 0.0, 0.9846, 0.0, 0.0],
        [0.0, -0.9734, 0.0, 0.0, 0.0, 0.0, 0.0, -0.0488, 0.0, 0.0, 0.9846, 0.0],
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.9846]
    ]);
    let bd = json!([
        [0.0, -0.0726, 0.0, 0.0726],
        [-0.0726, 0.0, 0.0726, 0.0],
        [-0.0152, 0.0152, -0.0152, 0.0152],
        [0.0, -0.0006, 0.0, 0.0006],
        [0.0006, 0.0, -0.0006, 0.0],
        [0.0106, 0.0106, 0.0106, 0.0106],
        [0.0, -1.4512, 0.0, 1.4512],
        [-1.4512, 0.0, 1.4512, 0.0],
        [-0.3049, 0.3049, -0.3049, 0.3049],
        [0.0, -0.0236, 0.0, 0.0236],
        [0.0236, 0.0, -0.0236, 0.0],
        [0.2107, 0.2107, 0.2107, 0.2107]
    ]);
    let u0 = 10.5916;
    let pi6 = std::f64::consts::PI / 6.0;
    let q = json!({"diag": [0.0, 0.0, 10.0, 10.0, 10.0, 10.0, 0.0, 0.0, 0.0, 5.0, 5.0, 5.0]});
    let mut x_min: Vec<Value> = vec![Value::Null; 12];
    let mut x_max: Vec<Value> = vec![Value::Null; 12];
    x_min[0] = json!(-pi6);
    x_min[1] = json!(-pi6);
    x_max[0] = json!(pi6);
    x_max[1] = json!(pi6);
    x_min[5] = json!(-1.0);
    let mut xr = vec![0.0; 12];
    xr[2] = 1.0;
    mpc(
        suite,
        json!({
            "format": "mpc-problem/1",
            "name": format!("osqp_quadcopter_N{horizon}"),
            "model": {"A": ad, "B": bd},
            "horizon": horizon,
            "cost": {"Q": q.clone(), "R": {"diag": [0.1, 0.1, 0.1, 0.1]}, "P": q},
            "constraints": {
                "u_min": [9.6 - u0, 9.6 - u0, 9.6 - u0, 9.6 - u0],
                "u_max": [13.0 - u0, 13.0 - u0, 13.0 - u0, 13.0 - u0],
                "x_min": x_min, "x_max": x_max
            },
            "x0": vec![0.0; 12],
            "reference": [xr]
        }),
    )
}

/// The Wang–Boyd oscillating masses (6 masses, n = 12, m = 3): the model,
/// weights, bounds and x₀ of shared/problems/oscillating_masses_N15.json,
/// at horizon `horizon`.
pub fn oscillating_masses(suite: &str, horizon: usize) -> Result<BenchProblem, BenchError> {
    let text = SAMPLES
        .iter()
        .find(|s| s.0 == "oscillating_masses_N15")
        .map(|s| s.1)
        .ok_or_else(|| input("the oscillating masses sample is missing from the binary"))?;
    let mut doc: Value =
        serde_json::from_str(text).map_err(|e| input(format!("oscillating_masses_N15: {e}")))?;
    doc["horizon"] = json!(horizon);
    doc["name"] = json!(format!("oscillating_masses_N{horizon}"));
    mpc(suite, doc)
}

/// The AFTI-16 aircraft, the linearized attack/pitch model of A. Bemporad's
/// MPC Toolbox demo `afti16.m` (The MathWorks, 2004; after P. Kapasouris,
/// M. Athans, G. Stein, Proc. IFAC NOLCOS 1990, and A. Bemporad, A.
/// Casavola, E. Mosca, IEEE TAC 42(3), 1997): continuous A, B, C, ZOH with
/// Ts = 0.05 s; |u| ≤ 25° (elevator, flaperon), |y₁| ≤ 0.5 (attack angle),
/// |y₂| ≤ 100 (pitch); output weight 10·I as in the demo; R = 0.01·I (the
/// demo weighs neither inputs nor their rates, formats.md needs R ≻ 0);
/// reference: pitch 10°, attack 0; x₀ = 0.
pub fn afti16(suite: &str, horizon: usize) -> Result<BenchProblem, BenchError> {
    mpc(
        suite,
        json!({
            "format": "mpc-problem/1",
            "name": format!("afti16_N{horizon}"),
            "model": {
                "time": "continuous", "sample_time": 0.05,
                "A": [[-0.0151, -60.5651, 0, -32.174],
                      [-0.0001, -1.3411, 0.9929, 0],
                      [0.00018, 43.2541, -0.86939, 0],
                      [0, 0, 1, 0]],
                "B": [[-2.516, -13.136], [-0.1689, -0.2514], [-17.251, -1.5766], [0, 0]],
                "C": [[0, 1, 0, 0], [0, 0, 0, 1]]
            },
            "horizon": horizon,
            "cost": {"track": "output", "Q": {"diag": [10, 10]}, "R": {"diag": [0.01, 0.01]}},
            "constraints": {"u_min": [-25, -25], "u_max": [25, 25], "y_min": [-0.5, -100], "y_max": [0.5, 100]},
            "x0": [0, 0, 0, 0],
            "reference": [[0, 10]]
        }),
    )
}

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

/// A problem document (either format) with its optional reference document.
fn from_documents(
    suite: &str,
    name: &str,
    doc: &Value,
    reference: Option<&Value>,
) -> Result<BenchProblem, BenchError> {
    let format = doc.get("format").and_then(Value::as_str).unwrap_or("");
    let (data, value_key) = match format {
        qp_backends::io::QP_FORMAT => {
            let qp = qp_backends::io::qp_from_json(doc).map_err(|e| input(format!("{suite}/{name}: {e}")))?;
            (ProblemData::Qp(Box::new(qp)), "objective")
        }
        mpc_qp::parse::FORMAT => {
            let pb = MpcProblem::from_json(doc).map_err(|e| input(format!("{suite}/{name}: {e}")))?;
            (ProblemData::Mpc(Box::new(pb)), "cost")
        }
        other => {
            return Err(input(format!(
                "{suite}/{name}: format: unknown format \"{other}\", expected \"qp/1\" or \"mpc-problem/1\""
            )))
        }
    };
    let reference = match reference {
        None => None,
        Some(r) => {
            let status = r
                .get("status")
                .and_then(Value::as_str)
                .and_then(Status::parse)
                .ok_or_else(|| {
                    input(format!(
                        "{suite}/{name}.ref.json: status: expected a status name"
                    ))
                })?;
            Some(Reference {
                status,
                value: r.get(value_key).and_then(Value::as_f64),
                source: RefSource::RefFile,
            })
        }
    };
    Ok(BenchProblem {
        suite: suite.to_string(),
        name: name.to_string(),
        data,
        reference,
        scaling: None,
    })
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

/// A manifest entry: name, file, n + m, reference objective.
type ManifestEntry = (String, String, usize, Option<f64>);

fn manifest_values(dir: &Path) -> Result<Vec<ManifestEntry>, BenchError> {
    let path = dir.join("manifest.json");
    let v = read_json(&path)?;
    let arr = v.as_array().ok_or_else(|| {
        input(format!(
            "{}: expected a JSON array of problems",
            path.display()
        ))
    })?;
    arr.iter()
        .enumerate()
        .map(|(i, e)| {
            let name = e.get("name").and_then(Value::as_str).ok_or_else(|| {
                input(format!("{}: [{i}].name: expected a string", path.display()))
            })?;
            let file = e.get("file").and_then(Value::as_str).unwrap_or(name);
            let size = e.get("n").and_then(Value::as_u64).unwrap_or(0)
                + e.get("m").and_then(Value::as_u64).unwrap_or(0);
            Ok((
                name.to_string(),
                file.to_string(),
                size as usize,
                e.get("objective_ref").and_then(Value::as_f64),
            ))
        })
        .collect()
}

/// A data set with a `manifest.json` (`[{name, file, n, m, objective_ref}]`).
/// Quick: at most 8 problems with n + m ≤ 1000, evenly spread through the
/// manifest; full: every problem with n + m ≤ 20000.
pub fn manifest_suite(
    suite: &str,
    dir: &Path,
    full: bool,
) -> Result<Vec<BenchProblem>, BenchError> {
    if !dir.is_dir() {
        return Err(input(format!(
            "suite {suite}: no data folder at {}",
            dir.display()
        )));
    }
    let mut entries = manifest_values(dir)?;
    entries.sort_by(|a, b| a.0.cmp(&b.0));
    let limit = if full { 20_000 } else { 1000 };
    entries.retain(|e| e.2 <= limit);
    if !full && entries.len() > 8 {
        let k = entries.len();
        entries = (0..8).map(|i| entries[i * k / 8].clone()).collect();
    }
    entries
        .into_iter()
        .map(|(name, file, _, value)| {
            let doc = read_json(&dir.join(&file))?;
            let mut p = from_documents(suite, &name, &doc, None)?;
            p.reference = value.map(|v| Reference {
                status: Status::Solved,
                value: Some(v),
                source: RefSource::Manifest,
            });
            Ok(p)
        })
        .collect()
}

/// Every `*.json` problem file of a folder (not `*.ref.json`, not
/// `manifest.json`), sorted by name, with `NAME.ref.json` or the folder's
/// manifest value as reference when there is one.
pub fn folder(suite: &str, dir: &Path) -> Result<Vec<BenchProblem>, BenchError> {
    if !dir.is_dir() {
        let names: Vec<&str> = BuiltinSuite::ALL.iter().map(|b| b.name()).collect();
        return Err(input(format!(
            "--suite {}: not a built-in suite ({}) and no folder at that path",
            dir.display(),
            names.join(", ")
        )));
    }
    let manifest = if dir.join("manifest.json").is_file() {
        manifest_values(dir)?
    } else {
        Vec::new()
    };
    let read = std::fs::read_dir(dir).map_err(|source| BenchError::Io {
        path: dir.display().to_string(),
        source,
    })?;
    let mut files: Vec<PathBuf> = read
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let n = p
                .file_name()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default();
            n.ends_with(".json") && !n.ends_with(".ref.json") && n != "manifest.json"
        })
        .collect();
    files.sort();
    let mut out = Vec::new();
    for f in files {
        let stem = f
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        let doc = read_json(&f)?;
        let ref_path = dir.join(format!("{stem}.ref.json"));
        let r = if ref_path.is_file() {
            Some(read_json(&ref_path)?)
        } else {
            None
        };
        let mut p = from_documents(suite, &stem, &doc, r.as_ref())?;
        if p.reference.is_none() {
            if let Some(v) = manifest
                .iter()
                .find(|e| e.0 == stem || e.1 == format!("{stem}.json"))
                .and_then(|e| e.3)
            {
                p.reference = Some(Reference {
                    status: Status::Solved,
                    value: Some(v),
                    source: RefSource::Manifest,
                });
            }
        }
        out.push(p);
    }
    if out.is_empty() {
        return Err(input(format!(
            "--suite {}: the folder holds no problem files (*.json)",
            dir.display()
        )));
    }
    Ok(out)
}
