//! The phase-I problem of the barrier method: the sum of infeasibilities
//! (Boyd & Vandenberghe §11.4.1), whose optimal multipliers certify
//! infeasibility.
//!
//! For the QP's rows `l ≤ Az ≤ u` the phase-I problem is the LP
//!
//! ```text
//! minimize 1ᵀe   subject to  l_i ≤ A_i z − e_i⁺ + e_i⁻ ≤ u_i,   e ≥ 0
//! ```
//!
//! with one elastic `e_i⁺` per row with a finite upper side and one `e_i⁻`
//! per row with a finite lower side (an equality row has both). It is
//! always feasible and bounded below; its optimum `t* = 1ᵀe*` is zero
//! exactly when the QP's constraints are consistent. Its multipliers `y` of
//! the original rows satisfy, from stationarity in z and in e,
//! `Aᵀy = 0`, `0 ≤ y_i ≤ 1` on an upper side, `−1 ≤ y_i ≤ 0` on a lower
//! side, and by duality `σ(y) = Σ u_i y_i⁺ + Σ l_i y_i⁻ = −t*`: when
//! `t* > 0` they are a Farkas certificate of infeasibility, which the
//! barrier backend checks on the QP itself before it reports
//! `primal_infeasible` (the test of `ipm.rs`).
//!
//! The LP is set up once, beside the QP (its z columns are A's columns in
//! the same storage order, so a value update of A is a copy), and solved by
//! the same barrier method, polished, only when a solve of the QP ends
//! without a solution.

use crate::csc::CscMatrix;
use crate::error::SolverError;
use crate::qp::Qp;
use crate::rows::RowKind;

use super::barrier::NewtonBackend;
use super::settings::NewtonSettings;
use crate::backend::QpSolver;

/// The phase-I LP of one QP and the barrier solver set up on it.
pub(crate) struct PhaseOne {
    solver: Box<NewtonBackend>,
    m: usize,
    /// Bounds of the LP (the QP's rows, then `e ≥ 0`).
    l: Vec<f64>,
    u: Vec<f64>,
    /// Values of the LP's A.
    a_vals: Vec<f64>,
    /// Number of A's stored entries (the first entries of the LP's A).
    nnz_a: usize,
}

impl PhaseOne {
    /// Builds the phase-I LP of `qp` and sets the barrier method up on it
    /// with `settings` (polishing on, no phase I of its own); `None` when
    /// the QP has no constraint rows.
    pub fn setup(qp: &Qp, settings: NewtonSettings) -> Result<Option<Self>, SolverError> {
        let (n, m) = (qp.n(), qp.m());
        let kinds = qp.row_kinds();
        let kinds = kinds.kinds();
        // Elastic columns: (row, sign of its entry in that row).
        let mut elastic: Vec<(usize, f64)> = Vec::new();
        for (i, k) in kinds.iter().enumerate() {
            let (up, lo) = match k {
                RowKind::Free => (false, false),
                RowKind::Equality => (true, true),
                k => (k.has_upper(), k.has_lower()),
            };
            if up {
                elastic.push((i, -1.0));
            }
            if lo {
                elastic.push((i, 1.0));
            }
        }
        if elastic.is_empty() {
            return Ok(None);
        }
        let ne = elastic.len();
        let a = qp.a();
        let mut colptr = a.colptr.clone();
        let mut rowval = a.rowval.clone();
        let mut nzval = a.nzval.clone();
        for (k, &(i, sign)) in elastic.iter().enumerate() {
            rowval.push(i);
            nzval.push(sign);
            rowval.push(m + k);
            nzval.push(1.0);
            colptr.push(rowval.len());
        }
        let a1 = CscMatrix {
            nrows: m + ne,
            ncols: n + ne,
            colptr,
            rowval,
            nzval,
        };
        let p1 = CscMatrix::zeros(n + ne, n + ne);
        let mut q1 = vec![0.0; n + ne];
        q1[n..].iter_mut().for_each(|v| *v = 1.0);
        let mut l = qp.l().to_vec();
        let mut u = qp.u().to_vec();
        l.extend(std::iter::repeat_n(0.0, ne));
        u.extend(std::iter::repeat_n(f64::INFINITY, ne));
        let lp = Qp::new(p1, q1, 0.0, a1, l.clone(), u.clone())?;
        let mut inner = settings;
        inner.common.polish = true;
        let solver = NewtonBackend::setup_without_phase_one(&lp, inner)?;
        Ok(Some(Self {
            a_vals: lp.a().nzval.clone(),
            nnz_a: a.nnz(),
            solver: Box::new(solver),
            m,
            l,
            u,
        }))
    }

    /// Follows a bound update of the QP (the row kinds are frozen).
    pub fn update_bounds(&mut self, l: &[f64], u: &[f64]) -> Result<(), SolverError> {
        self.l[..self.m].copy_from_slice(l);
        self.u[..self.m].copy_from_slice(u);
        self.solver.update_bounds(&self.l, &self.u)
    }

    /// Follows a value update of the QP's A (pattern frozen).
    pub fn update_a_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.a_vals[..self.nnz_a].copy_from_slice(values);
        self.solver.update_a_values(&self.a_vals)
    }

    /// Solves the LP within `max_iter` Newton steps and `time_limit`
    /// seconds (what is left of the QP solve's budget); on a solution
    /// returns its multipliers of the QP's rows (the certificate candidate)
    /// and the steps taken.
    pub fn solve(&mut self, max_iter: usize, time_limit: Option<f64>) -> (Option<&[f64]>, usize) {
        self.solver.set_budget(max_iter, time_limit);
        match self.solver.solve() {
            Ok(summary) if summary.status.has_solution() => (
                Some(&self.solver.solution().y[..self.m]),
                summary.iterations,
            ),
            Ok(summary) => (None, summary.iterations),
            Err(_) => (None, 0),
        }
    }
}
