//! Settings of the dual active-set backend.

use crate::error::SolverError;
use crate::settings::CommonSettings;

/// Settings of the dual active-set backend (see [`super`] for the method).
///
/// Every tolerance acts in the scaled space of the least-distance problem,
/// where each constraint row has unit norm, so they are independent of how
/// the rows of `A` are scaled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveSetSettings {
    /// The shared block. `tol` is the acceptance test of the final point
    /// (primal and dual residuals relative to the data, as the other
    /// backends report them: `solved` below it, `solved_inaccurate` above);
    /// `max_iter` bounds the working-set changes of one solve (default
    /// `10·(n + m) + 100`); `time_limit` is checked every iteration.
    pub common: CommonSettings,
    /// A constraint outside the working set counts as violated when it
    /// exceeds its bound by more than this, relative to `max(1, |l_i|, |u_i|)`
    /// over its finite sides (default 1e-10), or than the rounding level
    /// `1e-13·|a_i z_u|` of the transform (z_u the unconstrained minimizer),
    /// when larger. The final point satisfies the rows of the working set
    /// exactly and the others to this tolerance.
    pub primal_tol: f64,
    /// A multiplier of the equality-constrained problem on the working set
    /// counts as negative below `−dual_tol·max(1, max λ)` (default 1e-12).
    pub dual_tol: f64,
    /// A row whose scaled distance² to the span of the working set falls
    /// below this is linearly dependent on it (default 1e-11).
    pub singular_tol: f64,
    /// Cholesky pivots of `P` below `pivot_tol·max Pᵢᵢ` (or `P = 0`) mark
    /// `P` as singular: the solve then runs proximal-point outer iterations
    /// on `P + εI` (default 1e-11).
    pub pivot_tol: f64,
    /// The proximal weight ε relative to `max Pᵢᵢ` (absolute when `P = 0`),
    /// used only when `P` is singular (default 1e-6).
    pub prox_weight: f64,
    /// The proximal iterations stop when `ε‖z_{k+1} − z_k‖∞` (the stationarity
    /// error it leaves) falls below `prox_tol·max(1, ‖q‖∞, ‖Pz‖∞)` (default
    /// 1e-11; `tol / 2` of the common settings when that is smaller).
    pub prox_tol: f64,
    /// Outer proximal iterations per solve (default 1000).
    pub max_prox_iter: usize,
    /// One step of iterative refinement of the final working set's KKT
    /// system in the original variables (default on).
    pub refine: bool,
}

impl Default for ActiveSetSettings {
    fn default() -> Self {
        Self {
            common: CommonSettings::default(),
            primal_tol: 1e-10,
            dual_tol: 1e-12,
            singular_tol: 1e-11,
            pivot_tol: 1e-11,
            prox_weight: 1e-6,
            prox_tol: 1e-11,
            max_prox_iter: 1000,
            refine: true,
        }
    }
}

impl ActiveSetSettings {
    /// Checks every field; called by setup.
    pub fn validate(&self) -> Result<(), SolverError> {
        self.common.validate()?;
        for (what, v) in [
            ("primal_tol", self.primal_tol),
            ("dual_tol", self.dual_tol),
            ("singular_tol", self.singular_tol),
            ("pivot_tol", self.pivot_tol),
            ("prox_weight", self.prox_weight),
            ("prox_tol", self.prox_tol),
        ] {
            if !(v.is_finite() && v > 0.0 && v < 1.0) {
                return Err(SolverError::InvalidSettings {
                    what,
                    reason: format!("must lie in (0, 1), got {v}"),
                });
            }
        }
        if self.max_prox_iter == 0 {
            return Err(SolverError::InvalidSettings {
                what: "max_prox_iter",
                reason: "must be at least 1".into(),
            });
        }
        Ok(())
    }
}
