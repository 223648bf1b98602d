//! Polishing: from an approximate primal–dual solution (an interior-point
//! answer), guess the active set, solve the equality-constrained KKT system
//! of that active set exactly, and keep the result only when it checks.
//!
//! An interior-point method stops at a point strictly inside the bounds:
//! every active constraint is missed by about the last barrier parameter,
//! and the answer is accurate to the stopping tolerance, not to the
//! precision of the data. When the active set is known the optimum solves
//! one linear system; polishing guesses that set from the returned point
//! and solves the system (the idea of OSQP's polishing, here with a check
//! of every optimality condition before the point is kept).
//!
//! # The active set
//! On the Ruiz-equilibrated data (frozen at setup, the scaling of the Newton
//! backends), with slack `s̄` and multiplier `ȳ` of each finite side:
//! * an equality row is always active;
//! * an upper side is active when `s̄_u = u − Az < ȳ` (the multiplier is
//!   larger than the slack: at an interior-point optimum an active side has
//!   a slack of order μ and a multiplier of order one, an inactive side the
//!   reverse);
//! * a lower side is active when `s̄_l = Az − l < −ȳ`;
//! * every other row is inactive and gets `y_i = 0`.
//!
//! When the polished point fails the checks below only because of the
//! guess (a bound it violates, a multiplier of the wrong sign), the guess is
//! corrected — a violated side becomes active, a wrong-signed side inactive
//! — and the system solved again, at most four solves in all (a few steps
//! of a primal–dual active-set method started at the interior-point point).
//! This matters when the interior-point answer has not yet resolved a
//! nearly active constraint (a large objective, a loose relative gap).
//!
//! # The system
//! With `Aₐ` the active rows and `bₐ` their active bounds,
//!
//! ```text
//! [ P    Aₐᵀ ] [z ]   [−q ]
//! [ Aₐ   0   ] [yₐ] = [ bₐ]
//! ```
//!
//! is solved for the correction from the given point (so that where the
//! system is singular — dependent active rows, a P singular on them — the
//! point moves to the nearest solution and keeps its multipliers' signs)
//! with the quasi-definite KKT solver of the Newton backends: the
//! pattern of the *whole* matrix `[P + ρI, Aᵀ; A, −(E + δI)]` is analysed
//! once at setup (fill-reducing ordering and symbolic LDLᵀ, or a dense
//! buffer for small problems), and each polish writes the values: an active
//! row keeps its entries of A and `E_i = 0`; an inactive row gets zero
//! entries and `E_i = 1`, so it decouples (`y_i = 0`) and the symbolic
//! pattern never changes whatever the active set. The static regularization
//! (`ρ = δ = 10⁻⁸`, faer's dynamic regularization on top) is removed by
//! iterative refinement against the unregularized matrix, so dependent
//! active rows (e.g. an input bound and a rate bound active together) do
//! not break the solve.
//!
//! # Acceptance
//! The polished `(z, y)` replaces the given point only when, in the units of
//! the problem and at the tolerance `tol` of the solve (residuals of
//! [`Qp::evaluate_with`], the engine's one measure):
//! * it is primal feasible: `‖violation of l ≤ Az ≤ u‖∞ ≤ tol·(1 + ‖Az‖∞)`;
//! * it is dual feasible: `‖Pz + q + Aᵀy‖∞` plus every multiplier of the
//!   wrong sign on a one-sided row at most `tol·(1 + max(‖Pz‖∞, ‖q‖∞, ‖Aᵀy‖∞))`;
//! * it is complementary (which catches a wrong sign on a two-sided row):
//!   `max_i y_i⁺|u_i − A_i z|, y_i⁻|A_i z − l_i| ≤ tol·max(1, |f|)`;
//! * its objective is not worse than the given point's beyond rounding at
//!   that tolerance: `f_polished ≤ f_given + tol·max(1, |f_given|)`.
//!
//! Such a point satisfies the optimality conditions of the convex QP to
//! `tol` with an exact active set (complementarity holds by construction,
//! up to the solve's round-off), so it is a solution at least as good as the
//! one given, usually accurate to the last digits. Otherwise (a guess not
//! corrected in four solves, an infeasible problem, a singular reduced
//! system) the given point is kept.
//!
//! # Cost
//! One numeric factorization and a few triangular solves per round (usually
//! one round), about the cost of one interior-point iteration.
//! [`Polisher::setup`] allocates everything;
//! [`Polisher::polish`] allocates nothing.
//!
//! ```
//! use qp_backends::polish::{PolishOutcome, Polisher};
//! use qp_backends::{CscMatrix, Qp};
//!
//! // minimize ½(4z₀² + 2z₀z₁ + 2z₁²) + z₀ + z₁  s.t.  z₀ + z₁ = 1, 0 ≤ z ≤ 0.7
//! let p = CscMatrix::from_triplets("P", 2, 2, &[0, 0, 1], &[0, 1, 1], &[4.0, 1.0, 2.0])?;
//! let a = CscMatrix::from_triplets("A", 3, 2, &[0, 0, 1, 2], &[0, 1, 0, 1], &[1.0; 4])?;
//! let qp = Qp::new(p, vec![1.0, 1.0], 0.0, a, vec![1.0, 0.0, 0.0], vec![1.0, 0.7, 0.7])?;
//! let mut polisher = Polisher::setup(&qp)?;
//! // An interior-point answer to about 1e-5: z₁ a little inside its bound 0.7.
//! let mut z = [0.300_01, 0.699_99];
//! let mut y = [-2.9, 0.0, 0.2];
//! assert_eq!(polisher.polish(&qp, 1e-4, &mut z, &mut y), PolishOutcome::Accepted);
//! assert!((z[0] - 0.3).abs() < 1e-14 && (z[1] - 0.7).abs() < 1e-14);
//! assert!((y[0] + 2.9).abs() < 1e-12 && (y[2] - 0.2).abs() < 1e-12);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use crate::backends::newton::kkt::{Kkt, NONE};
use crate::backends::newton::scaling::Scaling;
use crate::error::SolverError;
use crate::qp::Qp;
use crate::rows::RowKind;

/// Reduced solves per polish: the guess and at most this many − 1 corrections.
const MAX_ROUNDS: usize = 4;

/// What one [`Polisher::polish`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PolishOutcome {
    /// The polished point passed every check and replaced the given one.
    Accepted,
    /// The given point is not finite (nothing to start from).
    NoPoint,
    /// The reduced KKT matrix could not be factored, or its solution is not finite.
    SolveFailed,
    /// The polished point violates a bound beyond the tolerance (an active
    /// side was missed).
    PrimalInfeasible,
    /// Stationarity or a multiplier sign fails beyond the tolerance (a side
    /// was taken as active that is not).
    DualInfeasible,
    /// A two-sided row has a multiplier of the wrong sign beyond the tolerance.
    NotComplementary,
    /// The polished objective is worse than the given one beyond the tolerance.
    ObjectiveWorse,
}

/// Which bound of a row the active-set guess holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Active {
    No,
    Lower,
    Upper,
    Equality,
}

/// The polishing workspace for one QP's pattern and row kinds (see the
/// module docs). Set up once; every [`Polisher::polish`] reads the QP's
/// current data, so updates of q, bounds and matrix values need nothing
/// more as long as the pattern and the row kinds stay those of the setup.
pub struct Polisher {
    n: usize,
    m: usize,
    kinds: Vec<RowKind>,
    /// KKT row of each row of A (NONE for a free row).
    krow: Vec<usize>,
    sc: Scaling,
    kkt: Kkt,
    active: Vec<Active>,
    p_vals: Vec<f64>,
    a_vals: Vec<f64>,
    e_diag: Vec<f64>,
    sol: Vec<f64>,
    rhs: Vec<f64>,
    start: Vec<f64>,
    z: Vec<f64>,
    y: Vec<f64>,
    az: Vec<f64>,
    work_n: Vec<f64>,
    work_m: Vec<f64>,
    active_rows: usize,
    rounds: usize,
    /// Thresholds of the last check: primal, dual, complementarity.
    ptol: f64,
    dtol: f64,
    ctol: f64,
}

impl Polisher {
    /// Equilibrates the data, assembles the pattern of the full KKT matrix,
    /// runs its symbolic analysis and allocates the whole workspace.
    pub fn setup(qp: &Qp) -> Result<Self, SolverError> {
        qp.validate()?;
        let (n, m) = (qp.n(), qp.m());
        let kinds = qp.row_kinds().kinds().to_vec();
        let mut krow = vec![NONE; m];
        let mut nk = 0;
        for (i, k) in kinds.iter().enumerate() {
            if *k != RowKind::Free {
                krow[i] = nk;
                nk += 1;
            }
        }
        let sc = Scaling::ruiz(qp.p(), qp.q(), qp.a());
        let kkt = Kkt::new(qp.p(), qp.a(), &krow, nk, None)?;
        let dim = kkt.dim();
        Ok(Self {
            n,
            m,
            kinds,
            krow,
            sc,
            kkt,
            active: vec![Active::No; m],
            p_vals: vec![0.0; qp.p().nnz()],
            a_vals: vec![0.0; qp.a().nnz()],
            e_diag: vec![0.0; nk],
            sol: vec![0.0; dim],
            rhs: vec![0.0; dim],
            start: vec![0.0; dim],
            z: vec![0.0; n],
            y: vec![0.0; m],
            az: vec![0.0; m],
            work_n: vec![0.0; n],
            work_m: vec![0.0; m],
            active_rows: 0,
            rounds: 0,
            ptol: 0.0,
            dtol: 0.0,
            ctol: 0.0,
        })
    }

    /// Number of rows (equalities included) the last polish took as active.
    pub fn active_rows(&self) -> usize {
        self.active_rows
    }

    /// Number of reduced solves of the last polish (1: the first guess was
    /// kept or refused as it stood; more: the active set was corrected).
    pub fn rounds(&self) -> usize {
        self.rounds
    }

    /// Polishes `(z, y)` (multipliers in OSQP's convention) for `qp` (the
    /// data as the backend holds them, with the pattern and row kinds of the
    /// setup) at tolerance `tol`. On [`PolishOutcome::Accepted`] the polished
    /// point has replaced `z` and `y`; otherwise they are untouched.
    /// Allocation-free.
    pub fn polish(&mut self, qp: &Qp, tol: f64, z: &mut [f64], y: &mut [f64]) -> PolishOutcome {
        debug_assert!(qp.n() == self.n && qp.m() == self.m);
        if z.iter().chain(y.iter()).any(|v| !v.is_finite()) {
            return PolishOutcome::NoPoint;
        }
        self.guess_active_set(qp, z, y);
        let given = qp.objective_with(z, &mut self.work_n);
        let mut outcome = PolishOutcome::SolveFailed;
        self.rounds = 0;
        for _ in 0..MAX_ROUNDS {
            self.rounds += 1;
            if let Err(failed) = self.solve_reduced(qp, z, y) {
                return failed;
            }
            outcome = self.check(qp, tol, given);
            if outcome == PolishOutcome::Accepted {
                z.copy_from_slice(&self.z);
                y.copy_from_slice(&self.y);
                break;
            }
            let correctable = matches!(
                outcome,
                PolishOutcome::PrimalInfeasible
                    | PolishOutcome::DualInfeasible
                    | PolishOutcome::NotComplementary
            );
            if !(correctable && self.correct_active_set(qp)) {
                break;
            }
        }
        outcome
    }

    /// The active-set guess of the module docs, on the scaled slacks and
    /// multipliers.
    fn guess_active_set(&mut self, qp: &Qp, z: &[f64], y: &[f64]) {
        self.az.iter_mut().for_each(|v| *v = 0.0);
        qp.a().mul_add(z, &mut self.az);
        let (l, u) = (qp.l(), qp.u());
        let mut count = 0;
        for i in 0..self.m {
            let e = self.sc.e[i];
            let y_bar = self.sc.c * y[i] / e;
            let kind = self.kinds[i];
            self.active[i] = match kind {
                RowKind::Free => Active::No,
                RowKind::Equality => Active::Equality,
                _ => {
                    if kind.has_upper() && e * (u[i] - self.az[i]) < y_bar {
                        Active::Upper
                    } else if kind.has_lower() && e * (self.az[i] - l[i]) < -y_bar {
                        Active::Lower
                    } else {
                        Active::No
                    }
                }
            };
            count += (self.active[i] != Active::No) as usize;
        }
        self.active_rows = count;
    }

    /// Writes the values of the reduced system, factors it, solves it and
    /// unscales the solution into `self.z`, `self.y`.
    fn solve_reduced(&mut self, qp: &Qp, z: &[f64], y: &[f64]) -> Result<(), PolishOutcome> {
        let (p, a) = (qp.p(), qp.a());
        self.sc.scale_p(p, &p.nzval, &mut self.p_vals);
        self.sc.scale_a(a, &a.nzval, &mut self.a_vals);
        for (k, &i) in a.rowval.iter().enumerate() {
            if self.active[i] == Active::No {
                self.a_vals[k] = 0.0;
            }
        }
        let n = self.n;
        let (l, u) = (qp.l(), qp.u());
        for j in 0..n {
            self.rhs[j] = -self.sc.c * self.sc.d[j] * qp.q()[j];
            self.start[j] = z[j] / self.sc.d[j];
        }
        for i in 0..self.m {
            let r = self.krow[i];
            if r == NONE {
                continue;
            }
            let (e, rhs) = match self.active[i] {
                Active::No => (1.0, 0.0),
                Active::Upper | Active::Equality => (0.0, self.sc.e[i] * u[i]),
                Active::Lower => (0.0, self.sc.e[i] * l[i]),
            };
            self.e_diag[r] = e;
            self.rhs[n + r] = rhs;
            self.start[n + r] = if self.active[i] == Active::No {
                0.0
            } else {
                self.sc.c * y[i] / self.sc.e[i]
            };
        }
        self.kkt.set_p(p, &self.p_vals);
        self.kkt.set_a(&self.a_vals);
        self.kkt.set_e(&self.e_diag);
        self.kkt.factor().map_err(|_| PolishOutcome::SolveFailed)?;
        // Solve for the correction from the given point: where the reduced
        // system is singular (dependent active rows, a P singular on them)
        // the regularized solves and their refinement move the given point
        // to the nearest solution instead of an arbitrary one, which keeps
        // the multipliers' signs of the given point.
        self.kkt.residual(&self.start, &self.rhs, &mut self.sol);
        self.kkt.solve_to(&mut self.sol, 0.0);
        for (s, x0) in self.sol.iter_mut().zip(&self.start) {
            *s += x0;
        }
        if self.sol.iter().any(|v| !v.is_finite()) {
            return Err(PolishOutcome::SolveFailed);
        }
        for j in 0..n {
            self.z[j] = self.sc.d[j] * self.sol[j];
        }
        for i in 0..self.m {
            let r = self.krow[i];
            self.y[i] = if r == NONE || self.active[i] == Active::No {
                0.0
            } else {
                self.sc.e[i] * self.sol[n + r] / self.sc.c
            };
        }
        Ok(())
    }

    /// Corrects the active set from the last polished point (the thresholds
    /// of the last [`Polisher::check`]): a row it violates becomes active
    /// on the violated side, an active side whose multiplier has the wrong
    /// sign beyond the tolerance becomes inactive. Returns whether anything
    /// changed.
    fn correct_active_set(&mut self, qp: &Qp) -> bool {
        self.az.iter_mut().for_each(|v| *v = 0.0);
        qp.a().mul_add(&self.z, &mut self.az);
        let (l, u) = (qp.l(), qp.u());
        let (ptol, dtol, ctol) = (self.ptol, self.dtol, self.ctol);
        let mut changed = false;
        let mut count = 0;
        for i in 0..self.m {
            let kind = self.kinds[i];
            let (az, yi) = (self.az[i], self.y[i]);
            let above = kind.has_upper() && az - u[i] > ptol;
            let below = kind.has_lower() && l[i] - az > ptol;
            // A multiplier of the wrong sign that the check would refuse:
            // too large for stationarity, or (two-sided row) for complementarity.
            let wrong = |v: f64| v > dtol || (kind == RowKind::Range && v * (u[i] - l[i]) > ctol);
            let next = match self.active[i] {
                Active::Equality => Active::Equality,
                Active::Upper if wrong(-yi) => {
                    if below {
                        Active::Lower
                    } else {
                        Active::No
                    }
                }
                Active::Lower if wrong(yi) => {
                    if above {
                        Active::Upper
                    } else {
                        Active::No
                    }
                }
                Active::No if above => Active::Upper,
                Active::No if below => Active::Lower,
                same => same,
            };
            changed |= next != self.active[i];
            self.active[i] = next;
            count += (next != Active::No) as usize;
        }
        self.active_rows = count;
        changed
    }

    /// The acceptance test of the module docs at the polished point.
    fn check(&mut self, qp: &Qp, tol: f64, given: f64) -> PolishOutcome {
        let (outcome, th) =
            Check::at(qp, &self.z, &self.y, &mut self.work_n, &mut self.work_m).outcome(tol, given);
        (self.ptol, self.dtol, self.ctol) = (th.primal, th.dual, th.complementarity);
        outcome
    }
}

/// The thresholds of one acceptance test, in the units of the problem.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Thresholds {
    /// Largest bound violation accepted: `tol·(1 + ‖Az‖∞)`.
    pub primal: f64,
    /// Largest stationarity residual accepted: `tol·(1 + max(‖Pz‖∞, ‖q‖∞, ‖Aᵀy‖∞))`.
    pub dual: f64,
    /// Largest complementarity product accepted: `tol·max(1, |f|)`.
    pub complementarity: f64,
}

/// The measures of the acceptance test at one point: its objective, its
/// residuals ([`Qp::evaluate_with`]) and the scales of the relative tests.
/// Every polishing method (this module's, the Riccati one of `riccati-ipm`)
/// accepts a point by this one rule.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Check {
    f: f64,
    res: crate::qp::Residuals,
    pnorm: f64,
    dnorm: f64,
}

impl Check {
    /// Evaluates `(z, y)`. `work_n`, `work_m`: scratch of length n, m.
    pub fn at(qp: &Qp, z: &[f64], y: &[f64], work_n: &mut [f64], work_m: &mut [f64]) -> Self {
        // Az is left in work_m; the sizes of Pz and Aᵀy for the relative
        // dual test come with the products.
        let (f, res, [pz, aty]) = qp.evaluate_parts(z, y, work_n, work_m);
        let pnorm = 1.0 + max_abs(work_m);
        let dnorm = 1.0 + pz.max(aty).max(max_abs(qp.q()));
        Self {
            f,
            res,
            pnorm,
            dnorm,
        }
    }

    /// [`Check::at`] from the products `[Az, Pz, Aᵀy]` at `(z, y)` computed
    /// elsewhere (a backend's structured products; every row's `Az`, as
    /// `at` reads them). `grad`: scratch of length n.
    pub fn from_products(
        qp: &Qp,
        z: &[f64],
        y: &[f64],
        products: [&[f64]; 3],
        grad: &mut [f64],
    ) -> Self {
        let (f, res, [pz, aty]) = qp.evaluate_products(z, y, products, grad);
        let pnorm = 1.0 + max_abs(products[0]);
        let dnorm = 1.0 + pz.max(aty).max(max_abs(qp.q()));
        Self {
            f,
            res,
            pnorm,
            dnorm,
        }
    }

    /// The objective and residuals of the point: what
    /// [`Qp::evaluate_with`] returns for it (the same computation).
    pub fn evaluation(&self) -> (f64, crate::qp::Residuals) {
        (self.f, self.res)
    }

    /// How far the point is from the test's thresholds at tolerance `tol`:
    /// the largest of violation, stationarity and complementarity over its
    /// threshold (at most 1 when those three pass; +∞ when not finite).
    pub fn excess(&self, tol: f64) -> f64 {
        let (_, th) = self.outcome(tol, f64::INFINITY);
        let r = &self.res;
        let e = (r.primal / th.primal)
            .max(r.dual / th.dual)
            .max(r.complementarity / th.complementarity);
        if e.is_nan() {
            f64::INFINITY
        } else {
            e
        }
    }

    /// The acceptance test of the module docs at tolerance `tol`, against
    /// the objective `given` of the point the polished one would replace,
    /// with its thresholds (for an active-set correction).
    pub fn outcome(&self, tol: f64, given: f64) -> (PolishOutcome, Thresholds) {
        let (f, res) = (self.f, &self.res);
        let th = Thresholds {
            primal: tol * self.pnorm,
            dual: tol * self.dnorm,
            complementarity: tol * f.abs().max(1.0),
        };
        let outcome = if !(f.is_finite() && res.primal.is_finite() && res.dual.is_finite()) {
            PolishOutcome::SolveFailed
        } else if res.primal > th.primal {
            PolishOutcome::PrimalInfeasible
        } else if res.dual > th.dual {
            PolishOutcome::DualInfeasible
        } else if res.complementarity > th.complementarity {
            PolishOutcome::NotComplementary
        } else if f > given + tol * given.abs().max(1.0) {
            PolishOutcome::ObjectiveWorse
        } else {
            PolishOutcome::Accepted
        };
        (outcome, th)
    }
}

fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a, x| a.max(x.abs()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::csc::CscMatrix;

    // The tiny QP of formats.md (the qp module's fixture): optimum
    // z = (0.3, 0.7), y = (−2.9, 0, 0.2).
    use crate::qp::tests::tiny;

    #[test]
    fn a_near_optimal_point_polishes_to_the_exact_optimum() {
        let qp = tiny();
        let mut pol = Polisher::setup(&qp).unwrap();
        let mut z = [0.3 + 2e-6, 0.7 - 3e-6];
        let mut y = [-2.9 + 1e-6, 1e-7, 0.2 - 1e-6];
        assert_eq!(
            pol.polish(&qp, 1e-5, &mut z, &mut y),
            PolishOutcome::Accepted
        );
        assert_eq!(pol.active_rows(), 2);
        assert!(
            (z[0] - 0.3).abs() < 1e-15 && (z[1] - 0.7).abs() < 1e-15,
            "{z:?}"
        );
        assert!((y[0] + 2.9).abs() < 1e-13 && y[1] == 0.0 && (y[2] - 0.2).abs() < 1e-13);
    }

    fn one_dimensional(q: f64, l: f64, u: f64) -> Qp {
        let p = CscMatrix::from_triplets("P", 1, 1, &[0], &[0], &[1.0]).unwrap();
        Qp::new(p, vec![q], 0.0, CscMatrix::identity(1), vec![l], vec![u]).unwrap()
    }

    #[test]
    fn a_missed_active_side_is_corrected() {
        // min ½z² − 3z s.t. z ≤ 1: the bound is active at z = 1; a guess
        // with a zero multiplier drops it, the reduced solve gives z = 3,
        // which violates it, and the second solve holds it.
        let qp = one_dimensional(-3.0, f64::NEG_INFINITY, 1.0);
        let mut pol = Polisher::setup(&qp).unwrap();
        let (mut z, mut y) = ([0.5], [0.0]);
        assert_eq!(
            pol.polish(&qp, 1e-8, &mut z, &mut y),
            PolishOutcome::Accepted
        );
        assert_eq!(pol.rounds(), 2);
        assert!(
            (z[0] - 1.0).abs() < 1e-15 && (y[0] - 2.0).abs() < 1e-14,
            "{z:?} {y:?}"
        );
        let (mut z, mut y) = ([1.0 - 1e-6], [2.0]);
        assert_eq!(
            pol.polish(&qp, 1e-8, &mut z, &mut y),
            PolishOutcome::Accepted
        );
        assert_eq!(pol.rounds(), 1);
        assert!(
            (z[0] - 1.0).abs() < 1e-15 && (y[0] - 2.0).abs() < 1e-14,
            "{z:?} {y:?}"
        );
    }

    #[test]
    fn a_wrong_sign_is_corrected_on_one_and_two_sided_rows() {
        // min ½z² − z s.t. z ≥ 0, then 0 ≤ z ≤ 2: the optimum z = 1 is
        // interior; a guess that z ≥ 0 is active gives z = 0 with y = +1
        // (a push on the absent or the upper side), and the second solve
        // drops the row.
        for u in [f64::INFINITY, 2.0] {
            let qp = one_dimensional(-1.0, 0.0, u);
            let mut pol = Polisher::setup(&qp).unwrap();
            let (mut z, mut y) = ([1e-9], [-1.0]);
            assert_eq!(
                pol.polish(&qp, 1e-8, &mut z, &mut y),
                PolishOutcome::Accepted
            );
            assert_eq!((pol.rounds(), pol.active_rows()), (2, 0));
            assert!((z[0] - 1.0).abs() < 1e-15 && y[0] == 0.0, "{z:?} {y:?}");
        }
    }

    #[test]
    fn an_infeasible_problem_is_never_polished() {
        // z ≤ 0 and z ≥ 1: no active set gives a feasible point.
        let p = CscMatrix::from_triplets("P", 1, 1, &[0], &[0], &[1.0]).unwrap();
        let a = CscMatrix::from_triplets("A", 2, 1, &[0, 1], &[0, 0], &[1.0, 1.0]).unwrap();
        let inf = f64::INFINITY;
        let qp = Qp::new(p, vec![0.0], 0.0, a, vec![-inf, 1.0], vec![0.0, inf]).unwrap();
        let mut pol = Polisher::setup(&qp).unwrap();
        for (z0, y0) in [
            ([0.5], [0.0, 0.0]),
            ([0.5], [1.0, -1.0]),
            ([0.0], [1.0, 0.0]),
        ] {
            let (mut z, mut y) = (z0, y0);
            let out = pol.polish(&qp, 1e-8, &mut z, &mut y);
            assert_ne!(out, PolishOutcome::Accepted, "from {z0:?} {y0:?}");
            assert_eq!((z, y), (z0, y0));
        }
    }

    #[test]
    fn dependent_active_rows_still_polish() {
        // min ½|z − (2, 2)|² s.t. z₀ ≤ 1, z₀ ≤ 1 (the same row twice), z₁ free:
        // the two active rows are linearly dependent.
        let p = CscMatrix::identity(2);
        let a = CscMatrix::from_triplets("A", 2, 2, &[0, 1], &[0, 0], &[1.0, 1.0]).unwrap();
        let inf = f64::INFINITY;
        let qp = Qp::new(
            p,
            vec![-2.0, -2.0],
            0.0,
            a,
            vec![-inf, -inf],
            vec![1.0, 1.0],
        )
        .unwrap();
        let mut pol = Polisher::setup(&qp).unwrap();
        let mut z = [1.0 - 1e-7, 2.0];
        let mut y = [0.5, 0.5];
        assert_eq!(
            pol.polish(&qp, 1e-8, &mut z, &mut y),
            PolishOutcome::Accepted
        );
        assert!(
            (z[0] - 1.0).abs() < 1e-12 && (z[1] - 2.0).abs() < 1e-12,
            "{z:?}"
        );
        assert!((y[0] + y[1] - 1.0).abs() < 1e-9, "{y:?}");
    }

    #[test]
    fn a_non_finite_point_is_left_alone() {
        let qp = tiny();
        let mut pol = Polisher::setup(&qp).unwrap();
        let (mut z, mut y) = ([f64::NAN, 0.0], [0.0; 3]);
        assert_eq!(
            pol.polish(&qp, 1e-8, &mut z, &mut y),
            PolishOutcome::NoPoint
        );
    }
}
