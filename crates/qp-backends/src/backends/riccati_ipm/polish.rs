//! Polishing through the Riccati recursion: from the interior-point point,
//! guess the active sides, solve the equality-constrained stage QP of that
//! guess exactly, and keep the result only when it passes the engine's one
//! acceptance test ([`crate::polish`]'s).
//!
//! # The reduced system without a general KKT factorization
//! With `Aₐ` the active bound rows and `bₐ` their active bounds, the
//! polished point solves
//!
//! ```text
//! [ P     A_dynᵀ  Aₐᵀ ] [z ]   [ −q    ]
//! [ A_dyn  0      0   ] [π ] = [ b_dyn ]
//! [ Aₐ     0      0   ] [yₐ]   [ bₐ    ]
//! ```
//!
//! The active rows are put into the stage Hessians as penalties
//! `ρ_i aᵢᵀaᵢ` (`ρ_i = ρ₀ / ‖aᵢ‖²`, ρ₀ = 10⁸ times the largest diagonal
//! entry of P): one backward Riccati factorization, exactly the one of an
//! interior-point iteration with the barrier weights replaced by ρ on the
//! active rows and 0 on the others. That factorization solves the
//! regularized system (`−I/ρ` in the active block) exactly; the system
//! above is then reached by iterative refinement: each round computes the
//! residuals of the *unregularized* system at the current point
//! (`r_d = Pz + q + Aᵀy`, `rₐ = Aₐz − bₐ`, `r_dyn = A_dyn z − b_dyn`) and
//! solves for the correction with gradient `r_d + Σ ρ_i aᵢᵀ rₐ,ᵢ` and
//! dynamics offsets `−r_dyn`, the correction of `yₐ` being
//! `ρ(Aₐ Δz + rₐ)`. The error contracts by about `1/(1 + ρ σ)` per round
//! (σ the curvature of the reduced problem along the active rows), so a
//! handful of rounds reach the rounding level (a round is not spent on a
//! residual that is rounding already: one far above what the previous
//! contraction predicts, whose level grows with the size of the problem);
//! starting from the
//! interior-point multipliers keeps them where the active rows are
//! dependent (an input bound and a rate bound active together).
//!
//! # The guess and its corrections
//! A side is active when its slack, per unit of the row's norm, is smaller
//! than its multiplier times that norm (`s/‖aᵢ‖ < λ‖aᵢ‖`: at an
//! interior-point optimum an active side has a slack of order μ and a
//! multiplier of order one, an inactive side the reverse). Each solved
//! guess is first held to the acceptance test at 1e-11 (where a right
//! active set lands, up to rounding); when it fails there because of the
//! guess, a violated side becomes active and an active side with a
//! multiplier of the wrong sign inactive, and the system is solved again
//! (at most `rounds` solves, and only while each correction reduces the
//! excess over the test: guesses that cycle are given up). A guess that
//! passes only at `tol` (a side wrongly held active with a multiplier of
//! the wrong sign within tol, a side missed by less than tol) is kept as
//! the fallback, taken when no exact one is found.
//!
//! # Cost
//! One Riccati factorization and a few solves per guess: about one
//! interior-point iteration. The acceptance test reads the stage products
//! of the refinement's last round (Az, Pz, Aᵀy at the polished point)
//! instead of multiplying by the QP's A and P again, and so does a
//! correction. The stages after the last one with an active
//! row carry no weight, so their factors are those of P and the dynamics
//! alone: made once (per update of P or A) and copied, only the stages up
//! to the last active row are factored per guess (on long horizons whose
//! constraints bind early, a few stages). That zero-weight factorization
//! is made at setup when polishing is on (with the rest of the work that
//! depends on P and A alone), and again at the first polish after an
//! update of P or A. Nothing is allocated.

use crate::polish::{Check, PolishOutcome, Thresholds};

use crate::error::SolverError;

use super::{FreeFactors, Ipm};

/// Penalty of an active row relative to the largest diagonal entry of P.
const RHO_REL: f64 = 1e8;
/// Refinement rounds per solve of the reduced system.
const MAX_REFINE: usize = 8;
/// The refinement stops when the relative residual is below this.
const REFINED: f64 = 1e-14;
/// Below this relative residual, a refinement round that falls short of
/// its predicted reduction by more than [`STALLED`] is at the rounding
/// level: the refinement stops (see `solve_active`).
const FLOOR_REFINED: f64 = 100.0 * REFINED;
/// How far above its prediction (the previous round's contraction applied
/// again) a residual must be to be taken for rounding.
const STALLED: f64 = 100.0;
/// The exact test: a polished point passing the acceptance test at this
/// tolerance (or at tol when tighter) is taken at once; one passing only at
/// tol is kept while the corrections look for a better guess.
const EXACT_TOL: f64 = 1e-11;
/// A single guess whose first solve violates an inactive side by more than
/// this (relative to the size of Az) is given up (see `solve_active`).
const GIVE_UP_VIOLATION: f64 = 1e-3;
/// A guess is stable when at most this fraction of its active sides
/// changed since the previous iteration's.
const STABLE_CHANGE: f64 = 0.1;

/// Where a polish starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum From {
    /// The published point (`z_out`, `y_out`): the end of a solve.
    Published,
    /// The current iterate (`z`, `y`) with the guess of the last
    /// [`Ipm::guess_is_stable`]: an attempt to end the solve early.
    Iterate,
}

impl Ipm {
    /// Polishes from `from` at tolerance `tol` with at most `rounds`
    /// guesses; on [`PolishOutcome::Accepted`] the polished point replaces
    /// the published one. From the published point the polished objective
    /// may not exceed the published one beyond `tol` (the shared test);
    /// from an iterate, which need not be feasible, the optimality
    /// conditions alone decide. Uses the iteration's factorization and
    /// scratch (both recomputed by the next iteration).
    pub(crate) fn polish(&mut self, tol: f64, rounds: usize, from: From) -> PolishOutcome {
        let given = match from {
            From::Published => {
                if self
                    .z_out
                    .iter()
                    .chain(self.y_out.iter())
                    .any(|v| !v.is_finite())
                {
                    return PolishOutcome::NoPoint;
                }
                self.pol_z0.copy_from_slice(&self.z_out);
                self.pol_y0.copy_from_slice(&self.y_out);
                self.az.iter_mut().for_each(|v| *v = 0.0);
                self.qp.a().mul_add(&self.z_out, &mut self.az);
                self.guess_active_sides(From::Published);
                self.pol_act.copy_from_slice(&self.pol_guess);
                self.qp.objective_with(&self.z_out, &mut self.work_n)
            }
            From::Iterate => {
                self.pol_z0.copy_from_slice(&self.z);
                self.pol_y0.copy_from_slice(&self.y);
                self.pol_act.copy_from_slice(&self.pol_guess);
                f64::INFINITY
            }
        };
        // Each guess is first held to the exact test (near rounding, where a
        // right active set lands); a point that passes only at `tol` (a
        // side wrongly active with a multiplier of the wrong sign within
        // tol, or a side missed by less than tol) is kept as the fallback
        // while the corrections look for the exact set.
        let exact = EXACT_TOL.min(tol);
        let mut outcome = PolishOutcome::SolveFailed;
        let mut fallback = false;
        let mut fallback_eval = (f64::NAN, crate::qp::Residuals::NAN);
        let mut last_excess = f64::INFINITY;
        self.pol_rounds = 0;
        self.pol_solves = 0;
        for _ in 0..rounds {
            self.pol_rounds += 1;
            // A single guess has no correction to make: one clearly
            // violating an inactive side after its first solve has failed.
            if let Err(failed) = self.solve_active(rounds == 1) {
                outcome = failed;
                break;
            }
            let check = self.check_polished();
            let (strict, th) = check.outcome(exact, given);
            if strict == PolishOutcome::Accepted {
                self.z_out.copy_from_slice(&self.pol_z);
                self.y_out.copy_from_slice(&self.pol_y);
                self.pol_eval = check.evaluation();
                return PolishOutcome::Accepted;
            }
            let (loose, _) = check.outcome(tol, given);
            if loose == PolishOutcome::Accepted && !fallback {
                self.pol_best_z.copy_from_slice(&self.pol_z);
                self.pol_best_y.copy_from_slice(&self.pol_y);
                fallback_eval = check.evaluation();
                fallback = true;
            }
            if !fallback {
                outcome = loose;
            }
            // A correction that does not reduce the excess over the test is
            // not converging (the guesses cycle): stop.
            let excess = check.excess(tol);
            if excess >= last_excess {
                break;
            }
            last_excess = excess;
            let correctable = matches!(
                strict,
                PolishOutcome::PrimalInfeasible
                    | PolishOutcome::DualInfeasible
                    | PolishOutcome::NotComplementary
            );
            if !(correctable && self.correct_active_sides(&th)) {
                break;
            }
        }
        if fallback {
            self.z_out.copy_from_slice(&self.pol_best_z);
            self.y_out.copy_from_slice(&self.pol_best_y);
            self.pol_eval = fallback_eval;
            return PolishOutcome::Accepted;
        }
        outcome
    }

    /// The acceptance test's measures at the point of the last
    /// [`Ipm::solve_active`], from the products that it leaves in `az`,
    /// `pz`, `aty` (the stage blocks' products at that point: no pass over
    /// the QP's A and P), or from the QP when some row of A is free (its
    /// Az, which the test's scale reads, is not among the stage products).
    fn check_polished(&mut self) -> Check {
        if self.data.has_free_rows {
            return Check::at(
                &self.qp,
                &self.pol_z,
                &self.pol_y,
                &mut self.work_n,
                &mut self.work_m,
            );
        }
        Check::from_products(
            &self.qp,
            &self.pol_z,
            &self.pol_y,
            [&self.az, &self.pz, &self.aty],
            &mut self.work_n,
        )
    }

    /// Guesses the active sides at the current iterate (with `az = Az`
    /// from its residuals) and returns whether it is stable: at most a
    /// tenth of its active sides changed since the previous call's guess
    /// (exactly equal when none is active), the sign that the iterate has
    /// about found its active set and the corrections can do the rest.
    pub(crate) fn guess_is_stable(&mut self) -> bool {
        self.pol_prev.copy_from_slice(&self.pol_guess);
        self.guess_active_sides(From::Iterate);
        let changed = self
            .pol_guess
            .iter()
            .zip(&self.pol_prev)
            .filter(|(a, b)| a != b)
            .count();
        let active = self.pol_guess.iter().filter(|a| **a != 0).count();
        changed as f64 <= STABLE_CHANGE * active as f64
    }

    /// The guess of the module docs at the point `from` (its multipliers,
    /// with `az` its Az) into `pol_guess`: +1 (upper side active), −1
    /// (lower side) or 0 for each bound row.
    fn guess_active_sides(&mut self, from: From) {
        let (l, u) = (self.qp.l(), self.qp.u());
        let y = match from {
            From::Published => &self.y_out,
            From::Iterate => &self.y,
        };
        for r in 0..self.data.rows.len() {
            let i = self.data.rows[r];
            let norm = self.data.row_norm2[r].sqrt();
            let yi = y[i] * norm;
            let upper = self.data.has_u[i] && (u[i] - self.az[i]) / norm < yi;
            let lower = self.data.has_l[i] && (self.az[i] - l[i]) / norm < -yi;
            self.pol_guess[i] = if upper {
                1
            } else if lower {
                -1
            } else {
                0
            };
        }
    }

    /// After a failed acceptance test with thresholds `th` at `pol_z`,
    /// `pol_y` (with `az` its Az on the bound rows, as
    /// [`Ipm::solve_active`] leaves it): a violated side becomes active, an
    /// active side whose multiplier has the wrong sign beyond the
    /// thresholds inactive (or the other side when that one is violated).
    /// Returns whether anything changed.
    fn correct_active_sides(&mut self, th: &Thresholds) -> bool {
        let (l, u) = (self.qp.l(), self.qp.u());
        let mut changed = false;
        for &i in &self.data.rows {
            let (az, yi) = (self.az[i], self.pol_y[i]);
            let two_sided = self.data.has_u[i] && self.data.has_l[i];
            let above = self.data.has_u[i] && az - u[i] > th.primal;
            let below = self.data.has_l[i] && l[i] - az > th.primal;
            let wrong =
                |v: f64| v > th.dual || (two_sided && v * (u[i] - l[i]) > th.complementarity);
            let next = match self.pol_act[i] {
                1 if wrong(-yi) => -(below as i8),
                -1 if wrong(yi) => above as i8,
                0 if above => 1,
                0 if below => -1,
                same => same,
            };
            changed |= next != self.pol_act[i];
            self.pol_act[i] = next;
        }
        changed
    }

    /// Makes the zero-weight factorization `ric_free` (the factors of P
    /// and the dynamics alone) unless it is made since the last update of
    /// P or A: at setup when polishing is on (like the rest of the work
    /// that depends on P and A alone), otherwise at the first polish.
    pub(crate) fn make_free_factors(&mut self) {
        if self.free == FreeFactors::Unknown {
            self.free = match self.ric_free.factor(&self.data, &self.zero_m) {
                Ok(()) => FreeFactors::Ready,
                Err(_) => FreeFactors::Unusable,
            };
        }
    }

    /// The factorization of the guess (its weights in `wrow`): the stages
    /// after the last one with an active row have every weight zero, so
    /// their factors are those of `ric_free`, copied (or still in place
    /// from the previous guess) instead of recomputed; only the stages up
    /// to the last active row are factored.
    fn factor_guess(&mut self) -> Result<(), SolverError> {
        let kk = self.data.stages.len();
        self.make_free_factors();
        if self.free == FreeFactors::Unusable {
            self.ric_free_from = kk;
            return self.ric.factor(&self.data, &self.wrow);
        }
        let d = &self.data;
        let top = (0..kk)
            .rev()
            .find(|&k| {
                d.stages[k]
                    .rows
                    .clone()
                    .any(|r| self.wrow[d.rows[r]] != 0.0)
            })
            .map_or(0, |k| k + 1);
        self.ric
            .copy_stages(&self.ric_free, &self.data, top, self.ric_free_from);
        self.ric_free_from = top;
        self.ric.factor_head(&self.data, &self.wrow, top)
    }

    /// Solves the reduced system of the guess `pol_act` from the start
    /// point `pol_z0`, `pol_y0` (module docs) into `pol_z`, `pol_y`, and
    /// leaves the stage products at that point in `az`, `pz`, `aty`. With
    /// `give_up`, a point violating an inactive side by more than
    /// [`GIVE_UP_VIOLATION`] (relative) after a solve ends the polish as
    /// primal infeasible at once: the refinement moves the point by about
    /// 1/ρ relative, so the acceptance test would fail too.
    fn solve_active(&mut self, give_up: bool) -> Result<(), PolishOutcome> {
        let pmax = self.data.p_diag_max();
        let rho0 = RHO_REL * if pmax > 0.0 { pmax } else { 1.0 };
        for r in 0..self.data.rows.len() {
            let i = self.data.rows[r];
            let act = self.pol_act[i];
            self.wrow[i] = if act != 0 {
                rho0 / self.data.row_norm2[r]
            } else {
                0.0
            };
            self.pol_b[i] = if act > 0 {
                self.qp.u()[i]
            } else {
                self.qp.l()[i]
            };
        }
        if self.factor_guess().is_err() {
            return Err(PolishOutcome::SolveFailed);
        }
        let u = self.qp.u();
        self.pol_z.copy_from_slice(&self.pol_z0);
        self.pol_y.copy_from_slice(&self.pol_y0);
        for &i in &self.data.rows {
            if self.pol_act[i] == 0 {
                self.pol_y[i] = 0.0;
            }
        }
        let q = self.qp.q();
        let l = self.qp.l();
        let (mut last, mut before) = (f64::INFINITY, f64::INFINITY);
        // Whether az, pz, aty hold the products at pol_z, pol_y.
        let mut current = false;
        for round in 0..MAX_REFINE {
            self.data.products(
                &self.pol_z,
                &self.pol_y,
                &mut self.az,
                &mut self.pz,
                &mut self.aty,
                &mut self.work_stage,
            );
            // Residuals of the unregularized system, relative to the sizes
            // of the terms that make them.
            let (mut dres, mut dnorm) = (0.0f64, 1.0f64);
            for j in 0..self.n {
                let r = self.pz[j] + q[j] + self.aty[j];
                self.h[j] = r;
                dres = dres.max(r.abs());
                dnorm = dnorm
                    .max(self.pz[j].abs())
                    .max(q[j].abs())
                    .max(self.aty[j].abs());
            }
            let (mut pres, mut pnorm) = (0.0f64, 1.0f64);
            for &i in &self.data.dyn_rows {
                let r = self.az[i] - u[i];
                self.c[i] = -r;
                pres = pres.max(r.abs());
                pnorm = pnorm.max(self.az[i].abs());
            }
            let mut violation = 0.0f64;
            for &i in &self.data.rows {
                pnorm = pnorm.max(self.az[i].abs());
                let r = if self.pol_act[i] != 0 {
                    self.az[i] - self.pol_b[i]
                } else {
                    if give_up {
                        violation = violation.max(self.az[i] - u[i]).max(l[i] - self.az[i]);
                    }
                    0.0
                };
                self.adz[i] = r;
                pres = pres.max(r.abs());
            }
            let res = (dres / dnorm).max(pres / pnorm);
            if !res.is_finite() {
                return Err(PolishOutcome::SolveFailed);
            }
            if give_up && round > 0 && violation > GIVE_UP_VIOLATION * pnorm {
                return Err(PolishOutcome::PrimalInfeasible);
            }
            // Stop at the rounding level, or when a round no longer gains,
            // or at a residual that is rounding already: the error part
            // contracts by about the same factor each round, so a small
            // residual far above the last contraction's prediction is the
            // rounding of its sums (its level grows with the size of the
            // problem), which another round would not reduce.
            let at_rounding = before.is_finite()
                && res <= FLOOR_REFINED
                && res > STALLED * last * (last / before);
            if res <= REFINED || res > 0.5 * last || at_rounding {
                current = true;
                break;
            }
            before = last;
            last = res;
            // Gradient r_d + Σ ρ aᵢ rₐ,ᵢ of the correction.
            let d = &self.data;
            for (r, &i) in d.rows.iter().enumerate() {
                let g = self.wrow[i] * self.adz[i];
                if g != 0.0 {
                    for e in d.entry_ptr[r]..d.entry_ptr[r + 1] {
                        self.h[d.entry_col[e]] += g * d.entry_val[e];
                    }
                }
            }
            self.pol_solves += 1;
            self.ric
                .solve(&self.data, &self.h, &self.c, &mut self.dz, &mut self.dy);
            if self.dz.iter().any(|v| !v.is_finite()) {
                return Err(PolishOutcome::SolveFailed);
            }
            for (z, dz) in self.pol_z.iter_mut().zip(&self.dz) {
                *z += dz;
            }
            for &i in &self.data.dyn_rows {
                self.pol_y[i] += self.dy[i];
            }
            for (r, &i) in self.data.rows.iter().enumerate() {
                if self.pol_act[i] != 0 {
                    let g = self.data.row_dot(r, &self.dz);
                    self.pol_y[i] += self.wrow[i] * (g + self.adz[i]);
                }
            }
        }
        if self
            .pol_z
            .iter()
            .chain(self.pol_y.iter())
            .any(|v| !v.is_finite())
        {
            return Err(PolishOutcome::SolveFailed);
        }
        if !current {
            self.data.products(
                &self.pol_z,
                &self.pol_y,
                &mut self.az,
                &mut self.pz,
                &mut self.aty,
                &mut self.work_stage,
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backends::riccati_ipm::stage_data::{tests::staged_qp, StageData};

    #[test]
    fn a_single_guess_given_up_early_fails_the_full_test_too() {
        // Every guess of the test chain's bound rows (each finite side, or
        // none), from the zero point: where the single-guess shortcut gives
        // up, the full solve's point fails the acceptance test as primal
        // infeasible; elsewhere both solves give the same point.
        let qp = staged_qp();
        let data = StageData::new(&qp, qp.stages().unwrap()).unwrap();
        let mut ipm = Ipm::setup(&qp, data);
        let rows = ipm.data.rows.clone();
        let choices: Vec<Vec<i8>> = rows
            .iter()
            .map(|&i| {
                let mut c = vec![0];
                if ipm.data.has_u[i] {
                    c.push(1);
                }
                if ipm.data.has_l[i] {
                    c.push(-1);
                }
                c
            })
            .collect();
        let total: usize = choices.iter().map(Vec::len).product();
        let mut given_up = 0;
        for code in 0..total {
            let mut rest = code;
            for (r, &i) in rows.iter().enumerate() {
                ipm.pol_act[i] = choices[r][rest % choices[r].len()];
                rest /= choices[r].len();
            }
            ipm.pol_z0.iter_mut().for_each(|v| *v = 0.0);
            ipm.pol_y0.iter_mut().for_each(|v| *v = 0.0);
            let quick = ipm.solve_active(true);
            let z_quick = ipm.pol_z.clone();
            let full = ipm.solve_active(false);
            match quick {
                Err(PolishOutcome::PrimalInfeasible) => {
                    given_up += 1;
                    assert!(full.is_ok(), "guess {code}: the full solve failed");
                    let check = Check::at(
                        &ipm.qp,
                        &ipm.pol_z,
                        &ipm.pol_y,
                        &mut ipm.work_n,
                        &mut ipm.work_m,
                    );
                    let (outcome, _) = check.outcome(1e-8, f64::INFINITY);
                    assert_eq!(outcome, PolishOutcome::PrimalInfeasible, "guess {code}");
                }
                Ok(()) => {
                    assert!(full.is_ok(), "guess {code}");
                    assert_eq!(z_quick, ipm.pol_z, "guess {code}");
                }
                Err(other) => assert_eq!(full, Err(other), "guess {code}"),
            }
        }
        assert!(given_up > 0, "no guess of {total} was given up");
    }
}
