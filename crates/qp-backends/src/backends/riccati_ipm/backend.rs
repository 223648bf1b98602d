//! The [`QpSolver`] implementation of `riccati-ipm`: setup, in-place
//! updates, warm start, solve.

use std::time::Instant;

use crate::backend::{Backend, Capabilities, QpSolver};
use crate::error::{QpError, SolverError};
use crate::qp::Qp;
use crate::solution::{SolutionView, SolveSummary};

use super::ipm::{Ipm, MAX_ROWS};
use super::settings::RiccatiIpmSettings;
use super::stage_data::{RowRole, StageData};

/// The Riccati-structured interior-point backend set up on one staged QP.
pub struct RiccatiIpmBackend {
    ipm: Ipm,
    settings: RiccatiIpmSettings,
    setup_time_s: f64,
}

impl RiccatiIpmBackend {
    /// Validates the settings and the QP, checks its stage descriptor,
    /// extracts the stage data and allocates the whole workspace.
    ///
    /// Errors: a QP without a stage descriptor (a `qp/1` file, the condensed
    /// formulation) is [`SolverError::Unsupported`]; a descriptor that does
    /// not match the QP, or a dynamics row that is not an equality, is a
    /// [`QpError::Stages`] naming the row or variable.
    pub fn setup(qp: &Qp, settings: RiccatiIpmSettings) -> Result<Self, SolverError> {
        let start = Instant::now();
        settings.validate()?;
        qp.check_solvable()?;
        let Some(stages) = qp.stages() else {
            return Err(SolverError::Unsupported {
                backend: Backend::RiccatiIpm,
                operation: "a QP without a stage structure (it needs the stage structure of the sparse MPC formulation, which has none when move_blocking joins steps, or one attached with `Qp::with_stages`)",
            });
        };
        if qp.m() >= MAX_ROWS {
            return Err(SolverError::Unsupported {
                backend: Backend::RiccatiIpm,
                operation:
                    "a QP with 2³¹ rows or more (each inequality side holds its row in 31 bits)",
            });
        }
        let data = StageData::new(qp, stages)?;
        let mut ipm = Ipm::setup(qp, data);
        if settings.common.polish {
            ipm.make_free_factors();
        }
        Ok(Self {
            ipm,
            settings,
            setup_time_s: start.elapsed().as_secs_f64(),
        })
    }

    /// The settings in use.
    pub fn settings(&self) -> &RiccatiIpmSettings {
        &self.settings
    }
}

impl QpSolver for RiccatiIpmBackend {
    fn backend(&self) -> Backend {
        Backend::RiccatiIpm
    }

    fn capabilities(&self) -> Capabilities {
        crate::backends::capabilities(Backend::RiccatiIpm)
    }

    fn update_q(&mut self, q: &[f64]) -> Result<(), SolverError> {
        Ok(self.ipm.qp.set_q(q)?)
    }

    /// Refuses (before changing anything) bounds that turn a dynamics row
    /// into an inequality, change which sides of a stage row are finite, or
    /// make a stage row an equality.
    fn update_bounds(&mut self, l: &[f64], u: &[f64]) -> Result<(), SolverError> {
        let m = self.ipm.qp.m();
        for (what, v) in [("l", l), ("u", u)] {
            if v.len() != m {
                return Err(SolverError::DimensionMismatch {
                    what,
                    expected: m,
                    got: v.len(),
                });
            }
        }
        let data = &self.ipm.data;
        let big = crate::rows::INFINITE_BOUND;
        for i in 0..m {
            // Inverted or NaN bounds are reported by the QP's own check.
            if l[i].is_nan() || u[i].is_nan() || l[i] > u[i] {
                continue;
            }
            if data.role[i] == RowRole::Bound && l[i] == u[i] {
                return Err(super::stage_data::equality_row());
            }
            let same = match data.role[i] {
                RowRole::Dynamics { .. } => l[i] == u[i],
                RowRole::Free => l[i] <= -big && u[i] >= big,
                RowRole::Bound => (l[i] > -big) == data.has_l[i] && (u[i] < big) == data.has_u[i],
            };
            if !same {
                return Err(SolverError::Unsupported {
                    backend: Backend::RiccatiIpm,
                    operation: "an update that changes which bounds are finite or makes a dynamics row an inequality",
                });
            }
        }
        self.ipm.qp.set_bounds(l, u)?;
        self.ipm.refresh_bounds();
        Ok(())
    }

    fn update_p_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        self.ipm.qp.set_p_values(values)?;
        self.ipm.data.reload_p(values);
        self.ipm.matrices_changed();
        Ok(())
    }

    /// Refuses values that change a dynamics row's unit coefficient on the
    /// next state.
    fn update_a_values(&mut self, values: &[f64]) -> Result<(), SolverError> {
        let nnz = self.ipm.qp.a().nnz();
        if values.len() != nnz {
            return Err(SolverError::DimensionMismatch {
                what: "A values",
                expected: nnz,
                got: values.len(),
            });
        }
        if let Err(idx) = self.ipm.data.check_unit_coefficients(values) {
            return Err(SolverError::Qp(QpError::Stages {
                reason: format!(
                    "A value {idx} is a dynamics row's coefficient on the next state and must stay 1, got {}",
                    values[idx]
                ),
            }));
        }
        self.ipm.qp.set_a_values(values)?;
        self.ipm.data.reload_a(values);
        self.ipm.matrices_changed();
        Ok(())
    }

    /// Sets the start of the next solve (used once): the primal point z and
    /// the multipliers y (OSQP's sign convention), e.g. the previous plan
    /// shifted one step; slacks and multipliers are clipped into the
    /// interior (see [`RiccatiIpmSettings::warm_start_margin`]).
    fn warm_start(&mut self, z: &[f64], y: &[f64]) -> Result<(), SolverError> {
        let (n, m) = (self.ipm.qp.n(), self.ipm.qp.m());
        for (what, v, len) in [("warm start z", z, n), ("warm start y", y, m)] {
            if v.len() != len {
                return Err(SolverError::DimensionMismatch {
                    what,
                    expected: len,
                    got: v.len(),
                });
            }
            if let Some(index) = v.iter().position(|x| !x.is_finite()) {
                return Err(SolverError::Qp(QpError::NonFinite { what, index }));
            }
        }
        self.ipm.set_warm_start(z, y);
        Ok(())
    }

    fn solve(&mut self) -> Result<SolveSummary, SolverError> {
        let start = Instant::now();
        let (status, iterations) = self.ipm.run(&self.settings, &start)?;
        let solve_time_s = start.elapsed().as_secs_f64();
        Ok(self
            .ipm
            .summary(status, iterations, self.setup_time_s, solve_time_s))
    }

    fn solution(&self) -> SolutionView<'_> {
        SolutionView {
            z: &self.ipm.z_out,
            y: &self.ipm.y_out,
        }
    }

    fn qp(&self) -> &Qp {
        &self.ipm.qp
    }
}
