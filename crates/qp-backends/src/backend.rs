//! The solver-backend trait and the [`Backend`] enum that names the backends.

use serde::{Deserialize, Serialize};

use crate::error::SolverError;
use crate::qp::Qp;
use crate::settings::CommonSettings;
use crate::solution::{SolutionView, SolveSummary};

/// The form of QP a backend is designed for (this crate knows no MPC: a
/// caller maps it onto its own formulations).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ProblemForm {
    /// Few variables with a dense Hessian and simple bounds (what eliminating
    /// equality-coupled variables gives, e.g. a condensed MPC QP).
    Dense,
    /// The structured sparse form: more variables, equality rows, sparse P
    /// and A (e.g. a sparse MPC QP).
    Sparse,
}

/// What a backend can do beyond solving, and how its results are to be read.
/// Code outside this crate asks these facts, never a backend's identity.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Capabilities {
    /// `update_p_values` / `update_a_values` are supported without a new setup.
    pub matrix_updates: bool,
    /// `warm_start` changes where the next solve starts.
    pub warm_start: bool,
    /// The solve certifies infeasibility (reports `primal_infeasible` soundly).
    pub detects_infeasibility: bool,
    /// A budget-limited solve (`max_iterations`, `time_limit`) still returns
    /// a usable point: the best iterate of a fixed-budget first-order method,
    /// not an interior-point iterate cut short.
    pub budget_iterate_usable: bool,
    /// [`crate::SolveSummary::gap_bound`] is a certificate (an a-posteriori
    /// bound on the optimality gap) when it is `Some`.
    pub gap_certificate: bool,
    /// The form of QP the method is designed for.
    pub preferred_form: ProblemForm,
    /// The backend solves only QPs carrying a stage descriptor
    /// ([`Qp::with_stages`]) and refuses any other at setup.
    pub needs_stages: bool,
}

/// A QP solver set up once for one problem; the sparsity pattern is frozen at
/// setup, data are updated in place, and each `solve` starts from the
/// current warm start (or the solver's own default).
///
/// Object safe: the harness and the controller hold `Box<dyn QpSolver>`.
pub trait QpSolver: Send {
    /// Which backend this is.
    fn backend(&self) -> Backend;

    /// What it supports.
    fn capabilities(&self) -> Capabilities;

    /// Replaces the linear term q (length n).
    fn update_q(&mut self, q: &[f64]) -> Result<(), SolverError>;

    /// Replaces the bounds l, u (length m each, `l ≤ u`).
    fn update_bounds(&mut self, l: &[f64], u: &[f64]) -> Result<(), SolverError>;

    /// Replaces the stored values of P's upper triangle, in the storage order
    /// of the P given at setup (pattern unchanged).
    fn update_p_values(&mut self, values: &[f64]) -> Result<(), SolverError>;

    /// Replaces the stored values of A, in the storage order of the A given
    /// at setup (pattern unchanged).
    fn update_a_values(&mut self, values: &[f64]) -> Result<(), SolverError>;

    /// Sets the starting point of the next solve: primal z (length n) and
    /// multipliers y (length m, OSQP's sign convention).
    fn warm_start(&mut self, z: &[f64], y: &[f64]) -> Result<(), SolverError>;

    /// Solves the current problem.
    fn solve(&mut self) -> Result<SolveSummary, SolverError>;

    /// The solution of the last solve (meaningful when its status has a solution).
    fn solution(&self) -> SolutionView<'_>;

    /// The QP as the backend currently holds it (after updates).
    fn qp(&self) -> &Qp;
}

/// The backends the engine knows, by the names used on the command line and
/// in documents. Code matches on this enum, never on strings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Backend {
    /// Clarabel, the interior-point conic solver (pure Rust).
    Clarabel,
    /// OSQP, the operator-splitting QP solver (C library; cargo feature `osqp`).
    Osqp,
    /// Projected subgradient with exact penalties (the paper's §5 method).
    Subgradient,
    /// Primal–dual (Arrow–Hurwicz) subgradient on the Lagrangian.
    SubgradientPd,
    /// Classical Newton: log-barrier with damped Newton steps.
    Newton,
    /// Improved Newton: primal–dual interior point, Mehrotra predictor–corrector.
    NewtonPd,
    /// Interior point on the stage structure: Mehrotra predictor–corrector,
    /// Newton system by a Riccati recursion (needs a staged QP: the sparse
    /// MPC formulation).
    RiccatiIpm,
    /// Dual active set on the least-distance form, hot-started across solves.
    ActiveSet,
}

impl Backend {
    /// Every backend the engine names, built in or not.
    pub const ALL: [Backend; 8] = [
        Backend::Clarabel,
        Backend::Osqp,
        Backend::Subgradient,
        Backend::SubgradientPd,
        Backend::Newton,
        Backend::NewtonPd,
        Backend::RiccatiIpm,
        Backend::ActiveSet,
    ];

    /// The name used on the command line and in documents.
    pub fn name(self) -> &'static str {
        match self {
            Backend::Clarabel => "clarabel",
            Backend::Osqp => "osqp",
            Backend::Subgradient => "subgradient",
            Backend::SubgradientPd => "subgradient-pd",
            Backend::Newton => "newton",
            Backend::NewtonPd => "newton-pd",
            Backend::RiccatiIpm => "riccati-ipm",
            Backend::ActiveSet => "active-set",
        }
    }

    /// Parses a backend name; `None` for a name the engine does not know.
    pub fn parse(name: &str) -> Option<Backend> {
        Backend::ALL.into_iter().find(|b| b.name() == name)
    }

    /// What this backend can do: static facts, known without a setup (a
    /// set-up solver's [`QpSolver::capabilities`] returns the same).
    pub fn capabilities(self) -> Capabilities {
        crate::backends::capabilities(self)
    }

    /// Whether this backend is compiled into this build.
    pub fn is_built(self) -> bool {
        match self {
            Backend::Osqp => cfg!(feature = "osqp"),
            _ => crate::backends::is_implemented(self),
        }
    }

    /// The backends compiled into this build.
    pub fn built() -> Vec<Backend> {
        Backend::ALL.into_iter().filter(|b| b.is_built()).collect()
    }

    /// Sets this backend up on `qp` with the common settings (the backend's
    /// own settings take their defaults).
    pub fn setup(
        self,
        qp: &Qp,
        settings: &CommonSettings,
    ) -> Result<Box<dyn QpSolver>, SolverError> {
        crate::backends::setup(self, qp, settings)
    }
}

impl Default for Backend {
    /// The engine's default backend, `active-set`: exact (the KKT point of
    /// its final working set) and the fastest per controller step, hot-started
    /// across solves; it prefers the condensed formulation.
    fn default() -> Self {
        Backend::ActiveSet
    }
}

impl std::fmt::Display for Backend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}
