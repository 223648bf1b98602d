//! MPC on the data-driven predictor: the predictor replaces the model.
//!
//! # The QP
//! Decision variables z = u_f = (u_0, …, u_{N−1}) (N·m, N the problem's
//! horizon). With the predictor's future window starting at the current
//! sample, the predicted outputs are
//!
//! ```text
//! ŷ = (ŷ_0, …, ŷ_{K−1}) = f + G z,   f = Φ_up u_p + Φ_yp y_p,   G = the first N·m columns of Φ_uf
//! ```
//!
//! (rows of the first K output blocks), ŷ_0 being the output at the current
//! sample. The cost is the output-tracking cost of formats.md with no factor ½:
//!
//! ```text
//! J = Σ_{k<N} (ŷ_k − r_k)ᵀQ(ŷ_k − r_k) + (u_k − ū_k)ᵀR(u_k − ū_k) + [(ŷ_N − r_N)ᵀP(ŷ_N − r_N)]
//!   = ½ zᵀHz + qᵀz + c,   H = 2(GᵀQ̄G + R̄),  q = 2GᵀQ̄(f − r) − 2R̄ū,  c = (f − r)ᵀQ̄(f − r) + ūᵀR̄ū
//! ```
//!
//! with Q̄ = blkdiag(Q, …, Q[, P]) and R̄ = blkdiag(R, …, R). H is stored dense
//! as the upper triangle; the constraint rows are, in this order and each
//! block present only when the problem has those bounds: u_min ≤ u_k ≤ u_max
//! (identity rows), du_min ≤ u_k − u_{k−1} ≤ du_max with u_{−1} = u_prev, and
//! y_min − f_k ≤ G_k z ≤ y_max − f_k for k = 1..N.
//!
//! # Alignment with the model-based problem
//! The model-based output-tracking problem (formats.md) weighs y_k = C x_k + D u_k
//! for k = 0..N−1 with Q, and y_N = C x_N with the terminal P
//! ([`Terminal::Output`]), and bounds y_1..y_N. Two alignments are exact:
//!
//! * future window = N + 1 (recommended): K = N + 1 outputs are predicted and
//!   the extra input u_N of the window is fixed at 0, so ŷ_N = C x_N exactly
//!   (even with D ≠ 0). Every stage term, the terminal term and every output
//!   bound of the model-based problem have their data-driven counterpart.
//! * future window = N, allowed only when P = 0 and there are no output bounds:
//!   K = N, no terminal term.
//!
//! For noise-free data of a system of order n, with L at least its
//! observability index and an input persistently exciting of order L+N+n,
//! f + G z equals the model's outputs from the state x_0 reached by the past
//! data, so both problems have the same optimizer. The problem's `x0` is not
//! used: the past data (u_p, y_p) stand for it.
//!
//! # Per-step updates
//! The matrices (H, the constraint matrix) depend only on the predictor and
//! the weights. The past data, the references and u_prev change q, c and the
//! bounds only; the setters recompute those in place in buffers made by
//! [`DataDrivenMpc::new`] (no allocation) and [`DataDrivenMpc::update_solver`]
//! pushes q and the bounds into a backend set up on [`DataDrivenMpc::qp`].
//! The backend keeps the c of its setup (the trait has no update of c); the
//! cost J of a solution z is `self.qp().objective(z)`.

use nalgebra::{DMatrix, DVector};
use qp_backends::{CscMatrix, Qp, QpSolver};

use super::predictor::Predictor;
use crate::error::MpcError;
use crate::problem::{MpcProblem, Terminal, Tracking};

/// Offsets of the constraint-row blocks.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Rows {
    u: Option<usize>,
    du: Option<usize>,
    y: Option<usize>,
    total: usize,
}

/// Output-tracking MPC with the data-driven predictor in place of the model.
#[derive(Debug, Clone)]
pub struct DataDrivenMpc {
    horizon: usize,
    m: usize,
    p: usize,
    past: usize,
    outputs: usize,
    phi_up: DMatrix<f64>,
    phi_yp: DMatrix<f64>,
    g: DMatrix<f64>,
    qbar: DMatrix<f64>,
    rbar: DMatrix<f64>,
    w: DMatrix<f64>,
    rows: Rows,
    u_lo: DVector<f64>,
    u_hi: DVector<f64>,
    du_lo: DVector<f64>,
    du_hi: DVector<f64>,
    y_lo: DVector<f64>,
    y_hi: DVector<f64>,
    u_p: DVector<f64>,
    y_p: DVector<f64>,
    r: DVector<f64>,
    ubar: DVector<f64>,
    u_prev: DVector<f64>,
    f: DVector<f64>,
    e: DVector<f64>,
    qe: DVector<f64>,
    qv: DVector<f64>,
    rub: DVector<f64>,
    r_next: DVector<f64>,
    ubar_next: DVector<f64>,
    undo: DVector<f64>,
    qp: Qp,
}

fn bound(v: &Option<DVector<f64>>, len: usize, fill: f64) -> DVector<f64> {
    v.clone()
        .unwrap_or_else(|| DVector::from_element(len, fill))
}

fn check_len_only(what: &'static str, got: usize, len: usize) -> Result<(), MpcError> {
    if got != len {
        return Err(MpcError::DimensionMismatch {
            what,
            expected: len,
            got,
        });
    }
    Ok(())
}

fn check(what: &'static str, v: &[f64], len: usize) -> Result<(), MpcError> {
    if v.len() != len {
        return Err(MpcError::DimensionMismatch {
            what,
            expected: len,
            got: v.len(),
        });
    }
    if let Some(index) = v.iter().position(|x| !x.is_finite()) {
        return Err(MpcError::NonFinite { what, index });
    }
    Ok(())
}

impl DataDrivenMpc {
    /// Builds the QP of `problem` (output tracking, [`Terminal::Output`]) on
    /// `predictor`, with the past data at zero until [`DataDrivenMpc::set_past`].
    ///
    /// Takes from the problem: horizon N, Q, R, P, the bounds on u, Δu and y,
    /// u_prev, the references r_0..r_{K−1} and ū_0..ū_{N−1}. Errors: an
    /// invalid problem ([`MpcProblem::validate`]), state
    /// tracking, a DARE or state terminal term, state bounds, soft
    /// constraints, a terminal set or offset-free tracking (the predictor has
    /// no state), move blocking, dimensions that differ from
    /// the predictor's, a future window other than N+1 (or N with P = 0 and no
    /// output bounds).
    pub fn new(predictor: &Predictor, problem: &MpcProblem) -> Result<Self, MpcError> {
        let unsupported = |key: &str, reason: &str| MpcError::Invalid {
            key: key.into(),
            reason: format!("data-driven MPC: {reason}"),
        };
        problem.validate()?;
        if problem.track != Tracking::Output {
            return Err(unsupported(
                "cost.track",
                "only output tracking is supported (there is no state)",
            ));
        }
        let pt = match &problem.terminal {
            Terminal::Output { p } => p.clone(),
            _ => {
                return Err(unsupported(
                    "cost.P",
                    "the terminal term must be an output weight (y_N − r_N)ᵀP(y_N − r_N), not a state or \"dare\" term",
                ))
            }
        };
        let c = &problem.constraints;
        if c.x_min.is_some() || c.x_max.is_some() || c.soft_x.is_some() || c.soft_y.is_some() {
            return Err(unsupported(
                "constraints",
                "state bounds and soft constraints are not supported",
            ));
        }
        if problem.terminal_set.is_some() {
            return Err(unsupported(
                "terminal.set",
                "a terminal set is a set of states, and the predictor has none",
            ));
        }
        if problem.offset_free.is_some() {
            return Err(unsupported(
                "offset_free",
                "the disturbance model is a state-space model; the predictor is fitted from data",
            ));
        }
        if problem
            .move_blocking
            .as_ref()
            .is_some_and(|b| b.iter().any(|&l| l > 1))
        {
            return Err(unsupported(
                "move_blocking",
                "the data-driven QP decides one input per step",
            ));
        }
        let (m, p, nh) = (predictor.m(), predictor.p(), problem.horizon);
        if problem.m() != m {
            return Err(MpcError::DimensionMismatch {
                what: "problem inputs (predictor m)",
                expected: m,
                got: problem.m(),
            });
        }
        if problem.reference_len() != p || problem.q.nrows() != p {
            return Err(MpcError::DimensionMismatch {
                what: "problem outputs (predictor p)",
                expected: p,
                got: problem.reference_len(),
            });
        }
        let has_y = c.y_min.is_some() || c.y_max.is_some();
        let outputs = if predictor.future() == nh + 1 {
            nh + 1
        } else if predictor.future() == nh && !has_y && pt.iter().all(|&v| v == 0.0) {
            nh
        } else {
            return Err(MpcError::Invalid {
                key: "future".into(),
                reason: format!(
                    "data-driven MPC: the predictor's future window must be horizon + 1 = {} \
                     (or the horizon {nh} when P = 0 and there are no output bounds), got {}",
                    nh + 1,
                    predictor.future()
                ),
            });
        };
        let (l, pk, mn) = (predictor.past(), p * outputs, m * nh);
        let phi_up = predictor.phi_up().rows(0, pk).into_owned();
        let phi_yp = predictor.phi_yp().rows(0, pk).into_owned();
        let g = predictor.phi_uf().view((0, 0), (pk, mn)).into_owned();
        let mut qbar = DMatrix::zeros(pk, pk);
        for k in 0..outputs {
            let wk = if k < nh { &problem.q } else { &pt };
            qbar.view_mut((k * p, k * p), (p, p)).copy_from(wk);
        }
        let mut rbar = DMatrix::zeros(mn, mn);
        for k in 0..nh {
            rbar.view_mut((k * m, k * m), (m, m)).copy_from(&problem.r);
        }
        let w = 2.0 * g.transpose() * &qbar;
        let h = &w * &g + 2.0 * &rbar; // 2(GᵀQ̄G + R̄)

        // Constraint rows.
        let mut total = 0;
        let mut take = |present: bool, len: usize| {
            present.then(|| {
                total += len;
                total - len
            })
        };
        let u_off = take(c.u_min.is_some() || c.u_max.is_some(), mn);
        let du_off = take(c.du_min.is_some() || c.du_max.is_some(), mn);
        let y_off = take(has_y, p * nh);
        let rows = Rows {
            u: u_off,
            du: du_off,
            y: y_off,
            total,
        };
        let (mut ri, mut ci, mut vi) = (Vec::new(), Vec::new(), Vec::new());
        if let Some(o) = u_off {
            for j in 0..mn {
                ri.push(o + j);
                ci.push(j);
                vi.push(1.0);
            }
        }
        if let Some(o) = du_off {
            for j in 0..mn {
                ri.push(o + j);
                ci.push(j);
                vi.push(1.0);
                if j >= m {
                    ri.push(o + j);
                    ci.push(j - m);
                    vi.push(-1.0);
                }
            }
        }
        if let Some(o) = y_off {
            for r in 0..p * nh {
                for j in 0..mn {
                    ri.push(o + r);
                    ci.push(j);
                    vi.push(g[(p + r, j)]);
                }
            }
        }
        let a = CscMatrix::from_triplets("A", total, mn, &ri, &ci, &vi)?;
        let mut colptr = Vec::with_capacity(mn + 1);
        let mut rowval = Vec::with_capacity(mn * (mn + 1) / 2);
        let mut nzval = Vec::with_capacity(mn * (mn + 1) / 2);
        colptr.push(0);
        for j in 0..mn {
            for i in 0..=j {
                rowval.push(i);
                nzval.push(0.5 * (h[(i, j)] + h[(j, i)]));
            }
            colptr.push(rowval.len());
        }
        let hp = CscMatrix {
            nrows: mn,
            ncols: mn,
            colptr,
            rowval,
            nzval,
        };
        let (inf, ninf) = (f64::INFINITY, f64::NEG_INFINITY);
        let qp = Qp::new(
            hp,
            vec![0.0; mn],
            0.0,
            a,
            vec![ninf; total],
            vec![inf; total],
        )?
        .with_name(format!("{}-data-driven", problem.name));
        let mut r = DVector::zeros(pk);
        for k in 0..outputs {
            r.rows_mut(k * p, p).copy_from(&problem.reference_at(k));
        }
        let mut ubar = DVector::zeros(mn);
        for k in 0..nh {
            ubar.rows_mut(k * m, m)
                .copy_from(&problem.u_reference_at(k));
        }
        let mut me = Self {
            horizon: nh,
            m,
            p,
            past: l,
            outputs,
            phi_up,
            phi_yp,
            g,
            qbar,
            rbar,
            w,
            rows,
            u_lo: bound(&c.u_min, m, ninf),
            u_hi: bound(&c.u_max, m, inf),
            du_lo: bound(&c.du_min, m, ninf),
            du_hi: bound(&c.du_max, m, inf),
            y_lo: bound(&c.y_min, p, ninf),
            y_hi: bound(&c.y_max, p, inf),
            u_p: DVector::zeros(m * l),
            y_p: DVector::zeros(p * l),
            r,
            ubar,
            u_prev: problem.u_prev.clone(),
            f: DVector::zeros(pk),
            e: DVector::zeros(pk),
            qe: DVector::zeros(pk),
            qv: DVector::zeros(mn),
            rub: DVector::zeros(mn),
            r_next: DVector::zeros(pk),
            ubar_next: DVector::zeros(mn),
            undo: DVector::zeros(2 * m + p),
            qp,
        };
        me.refresh()?;
        Ok(me)
    }

    /// The QP for the current past data and references (solve it with any backend).
    pub fn qp(&self) -> &Qp {
        &self.qp
    }
    /// Horizon N (number of decided inputs).
    pub fn horizon(&self) -> usize {
        self.horizon
    }
    /// Number of predicted outputs K in the cost: N + 1 (terminal output) or N.
    pub fn predicted_outputs(&self) -> usize {
        self.outputs
    }
    /// The free response f = Φ_up u_p + Φ_yp y_p (p·K).
    pub fn free_response(&self) -> &DVector<f64> {
        &self.f
    }
    /// The prediction matrix G (p·K × m·N): ŷ = f + G z.
    pub fn input_response(&self) -> &DMatrix<f64> {
        &self.g
    }

    /// Sets the past data u_p = (u_{−L}, …, u_{−1}) (m·L) and
    /// y_p = (y_{−L}, …, y_{−1}) (p·L), oldest first; updates q, c and the bounds in place.
    pub fn set_past(&mut self, u_p: &[f64], y_p: &[f64]) -> Result<(), MpcError> {
        check("u_p", u_p, self.m * self.past)?;
        check("y_p", y_p, self.p * self.past)?;
        self.u_p.as_mut_slice().copy_from_slice(u_p);
        self.y_p.as_mut_slice().copy_from_slice(y_p);
        self.refresh()
    }

    /// Appends the sample (u, y) just applied and measured to the past window
    /// (dropping the oldest) and sets u_prev = u; updates in place.
    ///
    /// On an error nothing changes (also when the new data make the cost
    /// overflow: the window is shifted back).
    pub fn push_sample(&mut self, u: &[f64], y: &[f64]) -> Result<(), MpcError> {
        let (m, p, l) = (self.m, self.p, self.past);
        check("u", u, m)?;
        check("y", y, p)?;
        // Keep the dropped oldest sample and u_prev to undo the push.
        let undo = self.undo.as_mut_slice();
        undo[..m].copy_from_slice(&self.u_p.as_slice()[..m]);
        undo[m..m + p].copy_from_slice(&self.y_p.as_slice()[..p]);
        undo[m + p..].copy_from_slice(self.u_prev.as_slice());
        let up = self.u_p.as_mut_slice();
        up.copy_within(m.., 0);
        up[m * (l - 1)..].copy_from_slice(u);
        let yp = self.y_p.as_mut_slice();
        yp.copy_within(p.., 0);
        yp[p * (l - 1)..].copy_from_slice(y);
        self.u_prev.as_mut_slice().copy_from_slice(u);
        let Err(e) = self.refresh() else {
            return Ok(());
        };
        let undo = self.undo.as_slice();
        let up = self.u_p.as_mut_slice();
        up.copy_within(..m * (l - 1), m);
        up[..m].copy_from_slice(&undo[..m]);
        let yp = self.y_p.as_mut_slice();
        yp.copy_within(..p * (l - 1), p);
        yp[..p].copy_from_slice(&undo[m..m + p]);
        self.u_prev.as_mut_slice().copy_from_slice(&undo[m + p..]);
        // The restored data refreshed before: this recomputes f and succeeds.
        let _ = self.refresh();
        Err(e)
    }

    /// Sets the output-reference window in place: `fill(k, r_k)` is called
    /// for k = 0..K−1 with the current r_k, to be overwritten; then q, c and
    /// the bounds are recomputed once. When an entry comes back non-finite
    /// nothing changes and an error is returned. Allocation-free.
    pub fn set_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError> {
        let p = self.p;
        self.r_next.copy_from(&self.r);
        for (k, rk) in self.r_next.as_mut_slice().chunks_mut(p).enumerate() {
            fill(k, rk);
        }
        check("reference", self.r_next.as_slice(), self.p * self.outputs)?;
        std::mem::swap(&mut self.r, &mut self.r_next);
        self.refresh_or_restore(|me| std::mem::swap(&mut me.r, &mut me.r_next))
    }

    /// Sets the input-reference window in place (k = 0..N−1), like
    /// [`DataDrivenMpc::set_references_with`].
    pub fn set_u_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError> {
        let m = self.m;
        self.ubar_next.copy_from(&self.ubar);
        for (k, uk) in self.ubar_next.as_mut_slice().chunks_mut(m).enumerate() {
            fill(k, uk);
        }
        check(
            "u_reference",
            self.ubar_next.as_slice(),
            self.m * self.horizon,
        )?;
        std::mem::swap(&mut self.ubar, &mut self.ubar_next);
        self.refresh_or_restore(|me| std::mem::swap(&mut me.ubar, &mut me.ubar_next))
    }

    /// Refreshes; on an error undoes the change with `restore` and refreshes back.
    fn refresh_or_restore(&mut self, restore: fn(&mut Self)) -> Result<(), MpcError> {
        let Err(e) = self.refresh() else {
            return Ok(());
        };
        restore(self);
        let _ = self.refresh();
        Err(e)
    }

    /// A warm start for the next sample: z = (u_0, …, u_{N−1}) moved one
    /// step earlier, u_{N−1} repeated, into `out` (length m·N); allocation-free.
    pub fn shift(&self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        check_len_only("z", z.len(), self.m * self.horizon)?;
        check_len_only("shift output", out.len(), self.m * self.horizon)?;
        let (m, mn) = (self.m, self.m * self.horizon);
        out[..mn - m].copy_from_slice(&z[m..]);
        out[mn - m..].copy_from_slice(&z[mn - m..]);
        Ok(())
    }

    /// The constraint-row blocks `(offset, rows per step, N)` that move
    /// with the time step: input rows, rate rows, output rows (those present).
    pub(crate) fn row_blocks(&self) -> Vec<(usize, usize, usize)> {
        let (m, p, nh) = (self.m, self.p, self.horizon);
        [(self.rows.u, m), (self.rows.du, m), (self.rows.y, p)]
            .into_iter()
            .filter_map(|(off, size)| off.map(|o| (o, size, nh)))
            .collect()
    }

    /// The past inputs u_p = (u_{−L}, …, u_{−1}) (m·L, oldest first).
    pub fn past_inputs(&self) -> &[f64] {
        self.u_p.as_slice()
    }
    /// The past outputs y_p = (y_{−L}, …, y_{−1}) (p·L, oldest first).
    pub fn past_outputs(&self) -> &[f64] {
        self.y_p.as_slice()
    }
    /// The previous input u_{−1} of the rate bounds.
    pub fn u_prev(&self) -> &[f64] {
        self.u_prev.as_slice()
    }
    /// The output references (r_0, …, r_{K−1}) stacked (p·K).
    pub fn reference(&self) -> &[f64] {
        self.r.as_slice()
    }
    /// The input references (ū_0, …, ū_{N−1}) stacked (m·N).
    pub fn u_reference(&self) -> &[f64] {
        self.ubar.as_slice()
    }
    /// Number of inputs m.
    pub fn n_inputs(&self) -> usize {
        self.m
    }
    /// Number of outputs p.
    pub fn n_outputs(&self) -> usize {
        self.p
    }
    /// Past window L.
    pub fn past(&self) -> usize {
        self.past
    }

    /// Sets the output references (r_0, …, r_{K−1}) stacked (p·K); updates in place.
    pub fn set_reference(&mut self, r: &[f64]) -> Result<(), MpcError> {
        check("reference", r, self.p * self.outputs)?;
        self.r.as_mut_slice().copy_from_slice(r);
        self.refresh()
    }

    /// Sets the input references (ū_0, …, ū_{N−1}) stacked (m·N); updates in place.
    pub fn set_u_reference(&mut self, ubar: &[f64]) -> Result<(), MpcError> {
        check("u_reference", ubar, self.m * self.horizon)?;
        self.ubar.as_mut_slice().copy_from_slice(ubar);
        self.refresh()
    }

    /// Sets the previous input u_{−1} of the rate bounds (m); updates in place.
    pub fn set_u_prev(&mut self, u_prev: &[f64]) -> Result<(), MpcError> {
        check("u_prev", u_prev, self.m)?;
        self.u_prev.as_mut_slice().copy_from_slice(u_prev);
        self.refresh()
    }

    /// Pushes the current q and bounds into a backend set up on [`DataDrivenMpc::qp`].
    pub fn update_solver(&self, solver: &mut dyn QpSolver) -> Result<(), MpcError> {
        solver.update_q(self.qp.q())?;
        solver.update_bounds(self.qp.l(), self.qp.u())?;
        Ok(())
    }

    /// ŷ = f + G z written into `y` (p·K), without allocating.
    pub fn predict_outputs_into(&self, z: &[f64], y: &mut [f64]) -> Result<(), MpcError> {
        check("z", z, self.m * self.horizon)?;
        if y.len() != self.p * self.outputs {
            return Err(MpcError::DimensionMismatch {
                what: "predicted outputs",
                expected: self.p * self.outputs,
                got: y.len(),
            });
        }
        for (i, out) in y.iter_mut().enumerate() {
            let mut s = self.f[i];
            for (j, zj) in z.iter().enumerate() {
                s += self.g[(i, j)] * zj;
            }
            *out = s;
        }
        Ok(())
    }

    /// Recomputes f, q, c and the bounds from the current data (no allocation).
    fn refresh(&mut self) -> Result<(), MpcError> {
        let (m, p, nh) = (self.m, self.p, self.horizon);
        self.f.gemv(1.0, &self.phi_up, &self.u_p, 0.0);
        self.f.gemv(1.0, &self.phi_yp, &self.y_p, 1.0);
        self.e.copy_from(&self.f);
        self.e.axpy(-1.0, &self.r, 1.0);
        self.qv.gemv(1.0, &self.w, &self.e, 0.0);
        self.qv.gemv(-2.0, &self.rbar, &self.ubar, 1.0);
        self.qe.gemv(1.0, &self.qbar, &self.e, 0.0);
        self.rub.gemv(1.0, &self.rbar, &self.ubar, 0.0);
        let c = self.e.dot(&self.qe) + self.ubar.dot(&self.rub);
        if !c.is_finite() || self.qv.iter().any(|v| !v.is_finite()) {
            return Err(MpcError::NonFinite {
                what: "data-driven MPC cost (past data or references too large)",
                index: 0,
            });
        }
        self.qp.q_mut().copy_from_slice(self.qv.as_slice());
        *self.qp.c_mut() = c;
        let rows = self.rows;
        let (l, u) = self.qp.bounds_mut();
        if let Some(o) = rows.u {
            for k in 0..nh {
                for i in 0..m {
                    l[o + k * m + i] = self.u_lo[i];
                    u[o + k * m + i] = self.u_hi[i];
                }
            }
        }
        if let Some(o) = rows.du {
            for k in 0..nh {
                for i in 0..m {
                    let shift = if k == 0 { self.u_prev[i] } else { 0.0 };
                    l[o + k * m + i] = self.du_lo[i] + shift;
                    u[o + k * m + i] = self.du_hi[i] + shift;
                }
            }
        }
        if let Some(o) = rows.y {
            for k in 1..=nh {
                for i in 0..p {
                    let fk = self.f[k * p + i];
                    l[o + (k - 1) * p + i] = self.y_lo[i] - fk;
                    u[o + (k - 1) * p + i] = self.y_hi[i] - fk;
                }
            }
        }
        debug_assert_eq!(rows.total, l.len());
        Ok(())
    }
}
