//! The suite and case types of the harness: which suite (`--suite` names a
//! built-in one or a folder), a problem with its data and its reference,
//! and what the loaders need besides the suite.

use std::path::PathBuf;

use mpc_qp::MpcProblem;
use qp_backends::{Qp, Status};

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
