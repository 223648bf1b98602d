//! Solve outcomes: the status and the summary every backend returns.

use serde::{Deserialize, Serialize};

/// How a solve ended. Every outcome a solver can reach is a status inside
/// `Ok`; only misuse and breakdown are errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Converged to the requested tolerance.
    Solved,
    /// Converged to a reduced tolerance.
    SolvedInaccurate,
    /// Stopped at the iteration limit.
    MaxIterations,
    /// Stopped at the time limit.
    TimeLimit,
    /// A certificate of primal infeasibility was found.
    PrimalInfeasible,
    /// A certificate of dual infeasibility (unboundedness) was found.
    DualInfeasible,
    /// The solver broke down numerically during the solve (a failed
    /// factorization, a non-finite iterate): always this status, never an `Err`.
    NumericalError,
}

impl Status {
    /// Every status, in the order of the `mpc-solution/1` format.
    pub const ALL: [Status; 7] = [
        Status::Solved,
        Status::SolvedInaccurate,
        Status::MaxIterations,
        Status::TimeLimit,
        Status::PrimalInfeasible,
        Status::DualInfeasible,
        Status::NumericalError,
    ];

    /// The name used in solution documents (`solved`, `primal_infeasible`, ...).
    pub fn as_str(self) -> &'static str {
        match self {
            Status::Solved => "solved",
            Status::SolvedInaccurate => "solved_inaccurate",
            Status::MaxIterations => "max_iterations",
            Status::TimeLimit => "time_limit",
            Status::PrimalInfeasible => "primal_infeasible",
            Status::DualInfeasible => "dual_infeasible",
            Status::NumericalError => "numerical_error",
        }
    }

    /// Parses a status name as written in solution documents.
    pub fn parse(s: &str) -> Option<Status> {
        Status::ALL.into_iter().find(|st| st.as_str() == s)
    }

    /// `solved` or `solved_inaccurate`: the solution vectors are meaningful.
    pub fn has_solution(self) -> bool {
        matches!(self, Status::Solved | Status::SolvedInaccurate)
    }

    /// Whether the point `z` a solve returned with this status is worth
    /// reporting: a solution, or the finite best iterate of a budget-limited
    /// solve (`max_iterations`, `time_limit`: the normal end of the
    /// fixed-budget subgradient methods).
    pub fn has_usable_point(self, z: &[f64]) -> bool {
        self.has_solution()
            || (matches!(self, Status::MaxIterations | Status::TimeLimit)
                && z.iter().all(|v| v.is_finite()))
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What one `solve` reports. The residuals are computed by this crate from
/// the returned `(z, y)`, not copied from the solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveSummary {
    /// How the solve ended.
    pub status: Status,
    /// ½zᵀPz + qᵀz + c at the returned z (NaN when there is no z).
    pub objective: f64,
    /// Iterations taken, as the solver counts them.
    pub iterations: usize,
    /// Wall-clock seconds spent in setup (conversion, factorization, allocation).
    pub setup_time_s: f64,
    /// Wall-clock seconds spent in this solve.
    pub solve_time_s: f64,
    /// ‖violation of l ≤ Az ≤ u‖∞ at z.
    pub primal_residual: f64,
    /// ‖Pz + q + Aᵀy‖∞ (plus sign violations of y).
    pub dual_residual: f64,
    /// An a-posteriori bound on the optimality gap, when the method provides
    /// one (the subgradient certificate (54)); `None` otherwise.
    pub gap_bound: Option<f64>,
    /// The returned point is a polished one ([`crate::polish`], or OSQP's
    /// own polishing): an exact solve on the guessed active set replaced the
    /// iterate, after passing the optimality checks at the tolerance.
    pub polished: bool,
}

impl SolveSummary {
    /// The summary of a solve that ended with `status`, from the evaluation
    /// `(objective, residuals)` of its point ([`crate::Qp::evaluate_if`]:
    /// NaN without a point); no gap bound.
    pub fn evaluated(
        status: Status,
        iterations: usize,
        setup_time_s: f64,
        solve_time_s: f64,
        (objective, res): (f64, crate::qp::Residuals),
        polished: bool,
    ) -> Self {
        Self {
            status,
            objective,
            iterations,
            setup_time_s,
            solve_time_s,
            primal_residual: res.primal,
            dual_residual: res.dual,
            gap_bound: None,
            polished,
        }
    }

    /// The summary of a solve that produced no point: status
    /// `numerical_error`, NaN objective and residuals, no times (what a
    /// caller records when it could not set up or run a solver at all).
    pub fn breakdown() -> Self {
        Self {
            status: Status::NumericalError,
            objective: f64::NAN,
            iterations: 0,
            setup_time_s: 0.0,
            solve_time_s: 0.0,
            primal_residual: f64::NAN,
            dual_residual: f64::NAN,
            gap_bound: None,
            polished: false,
        }
    }
}

/// A borrowed view of the current primal–dual solution.
#[derive(Debug, Clone, Copy)]
pub struct SolutionView<'a> {
    /// Primal solution z (length n).
    pub z: &'a [f64],
    /// Multipliers y of l ≤ Az ≤ u (length m), OSQP's sign convention:
    /// positive where the upper bound binds, negative where the lower does.
    pub y: &'a [f64],
}
