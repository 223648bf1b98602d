//! The Clarabel backend: the interior-point conic solver, on the nonnegative
//! and zero cones.
//!
//! # Mapping
//! Clarabel solves `min ½xᵀPx + qᵀx` s.t. `Âx + s = b̂`, `s ∈ K`. Each row of
//! `l ≤ Az ≤ u` becomes
//! * `l_i = u_i`: one zero-cone row `A_i z + s = u_i`, `s = 0`;
//! * finite `u_i`: one nonnegative row `A_i z + s = u_i`, `s ≥ 0`;
//! * finite `l_i`: one nonnegative row `−A_i z + s = −l_i`, `s ≥ 0`;
//! * an infinite side (`|b| ≥ 10²⁰`, the rule of [`crate::rows`])
//!   contributes nothing (a free row is dropped).
//!
//! Duals come back as `y_i = z_eq` for an equality, `y_i = z_up − z_lo`
//! otherwise: OSQP's convention of `qp-solution/1` (positive where the upper
//! bound binds), with `Pz + q + Aᵀy = 0` at the optimum.
//!
//! # Updates
//! Presolve, zero dropping and chordal decomposition are off so that
//! Clarabel's own data-update calls (`update_q`, `update_b`, `update_P`,
//! `update_A`) apply without a new setup. The row classification above is
//! frozen at setup: an update that makes an infinite side finite (or turns
//! an equality into an inequality) is refused with an error.
//!
//! # Polishing
//! With [`CommonSettings::polish`] (the default) a point Clarabel returns
//! as solved, almost solved or at its iteration limit is polished
//! ([`crate::polish`]): an exact solve on its active set, kept only when it
//! passes the optimality checks at `tol`; a kept point is reported as
//! `solved` with [`SolveSummary::polished`] set.
//!
//! # Warm start
//! Clarabel is an interior-point method and takes no starting point:
//! `warm_start` returns [`SolverError::Unsupported`].

use std::time::Instant;

use clarabel::algebra::CscMatrix as ClCsc;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use crate::backend::{Backend, Capabilities, QpSolver};
use crate::error::SolverError;
use crate::polish::{PolishOutcome, Polisher};
use crate::qp::Qp;
use crate::rows::{RowClassification, RowKind};
use crate::settings::CommonSettings;
use crate::solution::{SolutionView, SolveSummary, Status};

/// Settings of the Clarabel backend.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClarabelSettings {
    /// The shared block: `tol` sets Clarabel's `tol_gap_abs`, `tol_gap_rel`
    /// and `tol_feas` and the acceptance test of polishing; `max_iter`
    /// defaults to 200; `polish` polishes a solved point (see the module docs).
    pub common: CommonSettings,
    /// Ruiz equilibration of the data (Clarabel's default: on).
    pub equilibrate: bool,
}

impl Default for ClarabelSettings {
    fn default() -> Self {
        Self {
            common: CommonSettings::default(),
            equilibrate: true,
        }
    }
}

impl ClarabelSettings {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), SolverError> {
        self.common.validate()
    }

    fn to_clarabel(self) -> Result<DefaultSettings<f64>, SolverError> {
        let c = self.common;
        DefaultSettingsBuilder::default()
            .verbose(c.verbose)
            .max_iter(c.max_iter_or(200).min(u32::MAX as usize) as u32)
            .time_limit(c.time_limit.unwrap_or(f64::INFINITY))
            .tol_gap_abs(c.tol)
            .tol_gap_rel(c.tol)
            .tol_feas(c.tol)
            .tol_infeas_abs(c.tol.min(1e-8))
            .tol_infeas_rel(c.tol.min(1e-8))
            .equilibrate_enable(self.equilibrate)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .build()
            .map_err(|e| SolverError::InvalidSettings {
                what: "clarabel",
                reason: e.to_string(),
            })
    }
}

/// The Clarabel backend set up on one QP.
pub struct ClarabelBackend {
    qp: Qp,
    solver: DefaultSolver<f64>,
    /// The row kinds, frozen at setup.
    kinds: RowClassification,
    /// Clarabel row of each equality / upper / lower side (`usize::MAX` for none).
    eq_row: Vec<usize>,
    up_row: Vec<usize>,
    lo_row: Vec<usize>,
    /// For each stored entry of Â: (index into A's values, sign).
    a_map: Vec<(usize, f64)>,
    b_hat: Vec<f64>,
    a_hat_vals: Vec<f64>,
    /// Owned copies handed to Clarabel's update calls.
    q_buf: Vec<f64>,
    p_buf: Vec<f64>,
    z: Vec<f64>,
    y: Vec<f64>,
    work_n: Vec<f64>,
    work_m: Vec<f64>,
    /// The polishing workspace (`None` with polishing off).
    polisher: Option<Polisher>,
    tol: f64,
    verbose: bool,
    setup_time_s: f64,
}

const NONE: usize = usize::MAX;

impl ClarabelBackend {
    /// Converts the QP to Clarabel's cone form and sets the solver up.
    pub fn setup(qp: &Qp, settings: ClarabelSettings) -> Result<Self, SolverError> {
        let start = Instant::now();
        settings.validate()?;
        qp.check_solvable()?;
        let cl_settings = settings.to_clarabel()?;
        let (n, m) = (qp.n(), qp.m());
        let (l, u) = (qp.l(), qp.u());
        let kinds = qp.row_kinds();
        // Clarabel rows: equalities first (zero cone), then inequality sides.
        let (mut eq_row, mut up_row, mut lo_row) = (vec![NONE; m], vec![NONE; m], vec![NONE; m]);
        let mut next = 0;
        for (i, kind) in kinds.kinds().iter().enumerate() {
            if *kind == RowKind::Equality {
                eq_row[i] = next;
                next += 1;
            }
        }
        let n_eq = next;
        for (i, kind) in kinds.kinds().iter().enumerate() {
            if kind.has_upper() {
                up_row[i] = next;
                next += 1;
            }
            if kind.has_lower() {
                lo_row[i] = next;
                next += 1;
            }
        }
        let m_hat = next;
        // Â column by column, rows sorted.
        let a = qp.a();
        let mut colptr = Vec::with_capacity(n + 1);
        let mut rowval = Vec::new();
        let mut a_map = Vec::new();
        let mut col_entries: Vec<(usize, usize, f64)> = Vec::new();
        colptr.push(0);
        for j in 0..n {
            col_entries.clear();
            for k in a.colptr[j]..a.colptr[j + 1] {
                let i = a.rowval[k];
                if eq_row[i] != NONE {
                    col_entries.push((eq_row[i], k, 1.0));
                }
                if up_row[i] != NONE {
                    col_entries.push((up_row[i], k, 1.0));
                }
                if lo_row[i] != NONE {
                    col_entries.push((lo_row[i], k, -1.0));
                }
            }
            col_entries.sort_by_key(|e| e.0);
            for &(r, k, s) in &col_entries {
                rowval.push(r);
                a_map.push((k, s));
            }
            colptr.push(rowval.len());
        }
        let a_hat_vals: Vec<f64> = a_map.iter().map(|&(k, s)| s * a.nzval[k]).collect();
        let a_hat = ClCsc::new(m_hat, n, colptr, rowval, a_hat_vals.clone());
        let p = qp.p();
        let p_cl = ClCsc::new(n, n, p.colptr.clone(), p.rowval.clone(), p.nzval.clone());
        let mut b_hat = vec![0.0; m_hat];
        fill_b(&eq_row, &up_row, &lo_row, l, u, &mut b_hat);
        let mut cones = Vec::new();
        if n_eq > 0 {
            cones.push(SupportedConeT::ZeroConeT(n_eq));
        }
        if m_hat > n_eq {
            cones.push(SupportedConeT::NonnegativeConeT(m_hat - n_eq));
        }
        let solver = DefaultSolver::new(&p_cl, qp.q(), &a_hat, &b_hat, &cones, cl_settings)
            .map_err(|e| SolverError::Backend {
                backend: Backend::Clarabel,
                message: e.to_string(),
            })?;
        let polisher = if settings.common.polish {
            Some(Polisher::setup(qp)?)
        } else {
            None
        };
        Ok(Self {
            qp: qp.clone(),
            solver,
            kinds,
            eq_row,
            up_row,
            lo_row,
            a_map,
            b_hat,
            a_hat_vals,
            q_buf: qp.q().to_vec(),
            p_buf: qp.p().nzval.clone(),
            z: vec![0.0; n],
            y: vec![0.0; m],
            work_n: vec![0.0; n],
            work_m: vec![0.0; m],
            polisher,
            tol: settings.common.tol,
            verbose: settings.common.verbose,
            setup_time_s: start.elapsed().as_secs_f64(),
        })
    }
}

fn fill_b(
    eq_row: &[usize],
    up_row: &[usize],
    lo_row: &[usize],
    l: &[f64],
    u: &[f64],
    b: &mut [f64],
) {
    for i in 0..eq_row.len() {
        if eq_row[i] != NONE {
            b[eq_row[i]] = u[i];
        }
        if up_row[i] != NONE {
            b[up_row[i]] = u[i];
        }
        if lo_row[i] != NONE {
            b[lo_row[i]] = -l[i];
        }
    }
}

fn update_error(e: impl std::fmt::Display) -> SolverError {
    SolverError::Backend {
        backend: Backend::Clarabel,
        message: format!("data update refused: {e}"),
    }
}

fn map_status(s: SolverStatus) -> Status {
    match s {
        SolverStatus::Solved => Status::Solved,
        SolverStatus::AlmostSolved => Status::SolvedInaccurate,
        SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
            Status::PrimalInfeasible
        }
        SolverStatus::DualInfeasible | SolverStatus::AlmostDualInfeasible => Status::DualInfeasible,
        SolverStatus::MaxIterations => Status::MaxIterations,
        SolverStatus::MaxTime => Status::TimeLimit,
        SolverStatus::NumericalError
        | SolverStatus::InsufficientProgress
        | SolverStatus::CallbackTerminated
        | SolverStatus::Unsolved => Status::NumericalError,
    }
}

impl QpSolver for ClarabelBackend {
    fn backend(&self) -> Backend {
        Backend::Clarabel
    }

    fn capabilities(&self) -> Capabilities {
        Backend::Clarabel.capabilities()
    }

    fn update_q(&mut self, q: &[f64]) -> Result<(), SolverError> {
        self.qp.set_q(q)?;
        self.q_buf.copy_from_slice(q);
        self.solver.update_q(&self.q_buf).map_err(update_error)
    }

    fn update_bounds(&mut self, l: &[f64], u: &[f64]) -> Result<(), SolverError> {
        self.kinds.check_update(l, u, Backend::Clarabel)?;
        self.qp.set_bounds(l, u)?;
        fill_b(
            &self.eq_row,
            &self.up_row,
            &self.lo_row,
            l,
            u,
            &mut self.b_hat,
        );
        self.solver.update_b(&self.b_hat).map_err(update_error)
    }

    fn update_p_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.qp.set_p_values(values)?;
        self.p_buf.copy_from_slice(values);
        self.solver.update_P(&self.p_buf).map_err(update_error)
    }

    fn update_a_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.qp.set_a_values(values)?;
        for (dst, &(k, s)) in self.a_hat_vals.iter_mut().zip(&self.a_map) {
            *dst = s * values[k];
        }
        self.solver.update_A(&self.a_hat_vals).map_err(update_error)
    }

    fn warm_start(&mut self, _z: &[f64], _y: &[f64]) -> Result<(), SolverError> {
        Err(SolverError::Unsupported {
            backend: Backend::Clarabel,
            operation: "warm start (an interior-point method takes no starting point)",
        })
    }

    fn solve(&mut self) -> Result<SolveSummary, SolverError> {
        let start = Instant::now();
        self.solver.solve();
        let sol = &self.solver.solution;
        let mut status = map_status(sol.status);
        self.z.copy_from_slice(&sol.x);
        for i in 0..self.y.len() {
            let mut yi = 0.0;
            if self.eq_row[i] != NONE {
                yi = sol.z[self.eq_row[i]];
            }
            if self.up_row[i] != NONE {
                yi += sol.z[self.up_row[i]];
            }
            if self.lo_row[i] != NONE {
                yi -= sol.z[self.lo_row[i]];
            }
            self.y[i] = yi;
        }
        let iterations = sol.iterations as usize;
        let mut polished = false;
        if let Some(polisher) = self.polisher.as_mut().filter(|_| {
            matches!(
                status,
                Status::Solved | Status::SolvedInaccurate | Status::MaxIterations
            )
        }) {
            let outcome = polisher.polish(&self.qp, self.tol, &mut self.z, &mut self.y);
            if self.verbose {
                eprintln!("clarabel: polishing: {outcome:?}");
            }
            if outcome == PolishOutcome::Accepted {
                status = Status::Solved;
                polished = true;
            }
        }
        let solve_time_s = start.elapsed().as_secs_f64();
        let evaluation = self.qp.evaluate_if(
            status.has_solution(),
            &self.z,
            &self.y,
            &mut self.work_n,
            &mut self.work_m,
        );
        Ok(SolveSummary::evaluated(
            status,
            iterations,
            self.setup_time_s,
            solve_time_s,
            evaluation,
            polished,
        ))
    }

    fn solution(&self) -> SolutionView<'_> {
        SolutionView {
            z: &self.z,
            y: &self.y,
        }
    }

    fn qp(&self) -> &Qp {
        &self.qp
    }
}
