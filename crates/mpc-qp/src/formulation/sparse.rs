//! The sparse QP: states kept as variables, the dynamics as equality rows.
//!
//! # Variables
//! `z = [u_0, …, u_{N−1}, x_1, …, x_N, s]`, `s` the slacks of the soft
//! constraints (see [`super`] for their order). With `move_blocking`, z
//! starts with one input w_b per block instead (u_j = w_{β(j)}, shared by
//! the block's steps in every term and row; see [`super`]).
//!
//! # Objective (block banded)
//! With the LQ form of the stage (see [`super`]):
//!
//! * P: `2Rᵤ` on each u_k block, `2Qₓ` on x_k (k = 1..N−1), `2Pₓ` on x_N,
//!   the cross blocks `2Sᵀ` between u_k and x_k (k = 1..N−1; the stage-0
//!   cross term acts on the fixed x₀ and lands in q), `2·l2` on each slack;
//!   upper triangle, exact zeros dropped;
//! * q: `2(qᵤ_0 + Sᵀx₀)` on u_0, `2qᵤ_k` on u_k, `2qₓ_k` on x_k (k < N),
//!   `2pₓ` on x_N, `l1` on each slack;
//! * c: `stage_0(x₀, u = 0) + Σ_{k=1}^{N−1} stage_k(0, 0) + terminal(0)`,
//!   evaluated as the costs themselves.
//!
//! # Constraints (rows of A, in this order)
//! 1. dynamics, k = 0..N−1: `x_{k+1} − A x_k − B u_k = e` (e the model's
//!    state offset, zero unless set by [`MpcFormulation::update_offsets`]),
//!    the step-0 rows reading `x_1 − B u_0 = A x₀ + e` (l = u);
//! 2. input bounds `u_min ≤ u_k ≤ u_max` (rows with a finite side) and rate
//!    bounds `du_min ≤ u_k − u_{k−1} ≤ du_max`, per step k = 0..N−1, the step-0
//!    rate row being `du_min + u_prev ≤ u_0 ≤ du_max + u_prev`;
//! 3. for k = 1..N: state rows `x_min ≤ x_k ≤ x_max`, then output rows
//!    `y_min − f ≤ C x_k + D u_k ≤ y_max − f` (no D at k = N; f the output
//!    offset). A soft row becomes
//!    `x_k + s ≥ x_min`, `x_k − s ≤ x_max` (one row per finite side, both
//!    sharing s);
//! 4. `s ≥ 0`;
//! 5. the terminal set `H x_N ≤ h`, when the problem has one.
//!
//! The QP carries its stage descriptor ([`qp_backends::StageStructure`],
//! see `formulation/stages.rs`) for the backends that solve the chain of stages
//! (`riccati-ipm`), except with `move_blocking` joining steps.
//!
//! # What changes with the parameters (P and A never change)
//! | parameter | q | c | l, u |
//! | --- | --- | --- | --- |
//! | x₀ | u_0 entries (only when S ≠ 0: output tracking with D ≠ 0) | yes | dynamics rows of step 0 |
//! | r_k | x_k entries (k ≥ 1), u_k entries (output tracking with D ≠ 0) | yes | — |
//! | ū_k | u_k entries | yes | — |
//! | u_prev | — | — | rate rows of step 0 |
//! | e, f | as for r_k (f moves the references of output tracking; e the x̄ of `"dare"`) | yes | dynamics rows (e), output rows (f) |
//!
//! Each setter (the update path of the shared skeleton) recomputes, in
//! place, the whole of the vectors its row lists (`O(N(n² + m²))`) through
//! the builder's own refreshes, the same routines as the build, so the
//! updated QP equals a freshly built one bitwise.

use nalgebra::{DMatrix, DVector};
use qp_backends::{CscMatrix, Qp};

use super::blocking::Blocking;
use super::dense::{mat_tr_vec, mat_vec};
use super::params::check_len;
use super::rows::{
    refresh_bounds, shift_blocks, Family, FamilyBounds, FreeResponse, Rows, Shift, SoftLayout,
};
use super::skeleton::{Refresh, Skeleton};
use super::{BuildOptions, Formulation, LqCost, MpcFormulation};
use crate::error::MpcError;
use crate::problem::MpcProblem;

/// The sparse QP of an MPC problem, with its per-step update buffers.
#[derive(Debug, Clone)]
pub struct SparseQp {
    sk: Skeleton,
    work: SparseWork,
}

/// The sparse formulation's own buffers and refreshes.
#[derive(Debug, Clone)]
struct SparseWork {
    /// x₀ and A x₀.
    free: Vec<f64>,
    /// Scratch: qₓ of stage 0, the zero state.
    qx0: Vec<f64>,
    zero_n: Vec<f64>,
}

impl SparseQp {
    /// Builds the sparse QP of `problem`.
    ///
    /// Errors: a shape or value the builder cannot use, or a lower bound
    /// above its upper bound; [`MpcError::TooLarge`] over the default
    /// memory budget ([`super::budget`]).
    pub fn build(problem: &MpcProblem) -> Result<Self, MpcError> {
        Self::build_with(problem, &BuildOptions::default())
    }

    /// Builds the sparse QP of `problem` with `options`: the problem is
    /// validated, its estimated memory checked against the budget and
    /// its numerical range checked ([`crate::problem::range`]) before
    /// anything is allocated.
    pub fn build_with(problem: &MpcProblem, options: &BuildOptions) -> Result<Self, MpcError> {
        problem.validate()?;
        problem.check_memory(Formulation::Sparse, options.max_memory)?;
        // the sparse form applies A once per dynamics row, never A^k
        problem.check_range_of(&problem.model.a, 1)?;
        let pb = problem;
        let (n, m, p, nh) = (pb.n(), pb.m(), pb.p(), pb.horizon);
        let (a, b) = (&pb.model.a, &pb.model.b);
        let c = pb.model.c.clone().unwrap_or_else(|| DMatrix::zeros(0, n));
        let d = pb.model.d.clone().unwrap_or_else(|| DMatrix::zeros(p, m));
        let lq = LqCost::new(pb);
        let blk = Blocking::new(pb);
        // u_j's entry i lives at z[ucol(j, i)] (w_{β(j)} with move blocking).
        let ucol = |j: usize, i: usize| blk.col(j, i);

        let nu = blk.count() * m;
        let xcol = |k: usize| nu + (k - 1) * n;
        let xb = FamilyBounds::new(&pb.constraints.x_min, &pb.constraints.x_max, n);
        let yb = FamilyBounds::new(&pb.constraints.y_min, &pb.constraints.y_max, p);
        let soft = SoftLayout::new(pb, nu + nh * n, &xb, &yb);
        let slack_w = soft.weights_per_step();
        let nz = nu + nh * n + soft.total();

        // P, upper triangle.
        let (mut pr, mut pc, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        let mut put = |r: usize, c: usize, v: f64| {
            if v != 0.0 {
                pr.push(r);
                pc.push(c);
                pv.push(v);
            }
        };
        for k in 0..nh {
            for bc in 0..m {
                for ar in 0..=bc {
                    put(ucol(k, ar), ucol(k, bc), lq.ru[(ar, bc)] + lq.ru[(bc, ar)]);
                }
            }
        }
        for k in 1..=nh {
            let w = if k < nh { &lq.qx } else { &lq.px };
            for bc in 0..n {
                for ar in 0..=bc {
                    put(xcol(k) + ar, xcol(k) + bc, w[(ar, bc)] + w[(bc, ar)]);
                }
            }
            if k < nh {
                for bc in 0..n {
                    for ar in 0..m {
                        put(ucol(k, ar), xcol(k) + bc, 2.0 * lq.s[(bc, ar)]);
                    }
                }
            }
            for (jj, w) in slack_w.iter().enumerate() {
                put(soft.first_col(k) + jj, soft.first_col(k) + jj, 2.0 * w.l2);
            }
        }
        let p_mat = CscMatrix::from_triplets("P", nz, nz, &pr, &pc, &pv)?;

        // Constraint rows.
        let mut rows = Rows::default();
        let mut entries = Vec::new();
        for k in 0..nh {
            for i in 0..n {
                entries.clear();
                for bc in 0..m {
                    entries.push((ucol(k, bc), -b[(i, bc)]));
                }
                if k >= 1 {
                    for j in 0..n {
                        entries.push((xcol(k) + j, -a[(i, j)]));
                    }
                }
                entries.push((xcol(k + 1) + i, 1.0));
                let shift = if k == 0 {
                    Shift::PlusFree(1, i)
                } else {
                    Shift::PlusOffsetX(i)
                };
                rows.push(&entries, 0.0, 0.0, shift);
            }
        }
        rows.end_block(nh);
        let ubd = FamilyBounds::new(&pb.constraints.u_min, &pb.constraints.u_max, m);
        let dub = FamilyBounds::new(&pb.constraints.du_min, &pb.constraints.du_max, m);
        rows.push_input_rows(blk.count(), m, &ubd, &dub);
        rows.push_state_output_rows(
            &soft,
            &xb,
            &yb,
            nh,
            |family, k, i, out| match family {
                Family::State => out.push((xcol(k) + i, 1.0)),
                Family::Output => {
                    if k < nh {
                        for bc in 0..m {
                            out.push((ucol(k, bc), d[(i, bc)]));
                        }
                    }
                    for j in 0..n {
                        out.push((xcol(k) + j, c[(i, j)]));
                    }
                }
            },
            |family, _, i| match family {
                Family::State => Shift::None,
                Family::Output => Shift::MinusOffsetY(i),
            },
        );
        rows.push_terminal_rows(
            pb.terminal_set.as_ref(),
            |h, i, out| {
                for j in 0..n {
                    out.push((xcol(nh) + j, h[(i, j)]));
                }
            },
            |_| Shift::None,
        );
        let qp = rows.assemble(p_mat, nz, &pb.name)?;
        let qp = if blk.is_identity() {
            super::stages::with_sparse_stages(qp, n, m, nh, &soft)?
        } else {
            qp
        };

        let mut sk = Skeleton::new(pb, qp, lq, rows, soft, xb, yb, blk);
        let mut work = SparseWork {
            free: vec![0.0; 2 * n],
            qx0: vec![0.0; n],
            zero_n: vec![0.0; n],
        };
        sk.refresh_all(&mut work);
        sk.qp.validate()?;
        Ok(Self { sk, work })
    }
}

impl Refresh for SparseWork {
    /// x₀ and A x₀ + e.
    fn free(&mut self, sk: &Skeleton) {
        let n = sk.params.n;
        self.free[..n].copy_from_slice(&sk.params.x0);
        let (x0, ax0) = self.free.split_at_mut(n);
        mat_vec(&sk.model.a, x0, ax0, false);
        for (v, e) in ax0.iter_mut().zip(&sk.params.offset_x) {
            *v += e;
        }
    }

    fn bounds(&self, sk: &mut Skeleton) {
        let (l, u) = sk.qp.bounds_mut();
        let free = FreeResponse {
            x: &self.free,
            n: sk.params.n,
            y: &[],
            p: 0,
            u: &[],
            m: 0,
            t: &[],
            e: &sk.params.offset_x,
            f: &sk.params.offset_y,
        };
        refresh_bounds(&sk.rows, &sk.params.u_prev, free, l, u);
    }

    fn cost(&mut self, sk: &mut Skeleton) {
        let Skeleton {
            qp,
            params,
            lq,
            soft,
            slack_w,
            blocking,
            per_step,
            ..
        } = sk;
        let Self { qx0, zero_n, .. } = self;
        let (n, m, nh) = (params.n, params.m, params.horizon);
        let nu = blocking.count() * m;
        let q = qp.q_mut();
        let (qu_all, rest) = q.split_at_mut(nu);
        for k in 0..nh {
            let quk = &mut per_step[k * m..(k + 1) * m];
            if k == 0 {
                lq.stage_linear(params.r(0), params.ub(0), qx0, quk);
                mat_tr_vec(&lq.s, &params.x0, quk, true);
            } else {
                lq.stage_linear(
                    params.r(k),
                    params.ub(k),
                    &mut rest[(k - 1) * n..k * n],
                    quk,
                );
            }
        }
        lq.terminal_linear(
            params.r(nh),
            &params.offset_x,
            &mut rest[(nh - 1) * n..nh * n],
        );
        blocking.sum_into_blocks(per_step, qu_all);
        for v in qu_all.iter_mut().chain(rest[..nh * n].iter_mut()) {
            *v *= 2.0;
        }
        for k in 1..=nh {
            let off = soft.first_col(k);
            for (jj, w) in slack_w.iter().enumerate() {
                q[off + jj] = w.l1;
            }
        }
        let mut cst = lq.stage_value_at_zero_input(&params.x0, params.r(0), params.ub(0));
        for k in 1..nh {
            cst += lq.stage_value_at_zero_input(zero_n, params.r(k), params.ub(k));
        }
        cst += lq.terminal_value(zero_n, params.r(nh), &params.offset_x);
        *qp.c_mut() = cst;
    }
}

impl MpcFormulation for SparseQp {
    fn formulation(&self) -> Formulation {
        Formulation::Sparse
    }
    fn qp(&self) -> &Qp {
        &self.sk.qp
    }
    fn horizon(&self) -> usize {
        self.sk.params.horizon
    }
    fn n_states(&self) -> usize {
        self.sk.params.n
    }
    fn n_inputs(&self) -> usize {
        self.sk.params.m
    }
    fn x0(&self) -> &[f64] {
        &self.sk.params.x0
    }
    fn u_prev(&self) -> &[f64] {
        &self.sk.params.u_prev
    }
    fn reference(&self, k: usize) -> Option<&[f64]> {
        self.sk.params.reference(k)
    }
    fn u_reference(&self, k: usize) -> Option<&[f64]> {
        self.sk.params.u_reference(k)
    }
    fn update_x0(&mut self, x0: &[f64]) -> Result<(), MpcError> {
        self.sk.update_x0(x0, &mut self.work)
    }
    fn update_step(
        &mut self,
        x0: &[f64],
        u_prev: &[f64],
        refs: &[f64],
        urefs: &[f64],
    ) -> Result<(), MpcError> {
        self.sk
            .update_step(x0, u_prev, refs, urefs, None, &mut self.work)
    }
    fn update_step_with_offsets(
        &mut self,
        x0: &[f64],
        u_prev: &[f64],
        refs: &[f64],
        urefs: &[f64],
        e: &[f64],
        f: &[f64],
    ) -> Result<(), MpcError> {
        self.sk
            .update_step(x0, u_prev, refs, urefs, Some((e, f)), &mut self.work)
    }
    fn update_u_prev(&mut self, u_prev: &[f64]) -> Result<(), MpcError> {
        self.sk.update_u_prev(u_prev, &mut self.work)
    }
    fn update_offsets(&mut self, e: &[f64], f: &[f64]) -> Result<(), MpcError> {
        self.sk.update_offsets(e, f, &mut self.work)
    }
    fn offsets(&self) -> (&[f64], &[f64]) {
        (&self.sk.params.offset_x, &self.sk.params.offset_y)
    }
    fn set_reference(&mut self, k: usize, r: &[f64]) -> Result<(), MpcError> {
        self.sk.set_reference(k, r, &mut self.work)
    }
    fn set_u_reference(&mut self, k: usize, u: &[f64]) -> Result<(), MpcError> {
        self.sk.set_u_reference(k, u, &mut self.work)
    }
    fn set_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError> {
        self.sk.set_references_with(fill, &mut self.work)
    }
    fn set_u_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError> {
        self.sk.set_u_references_with(fill, &mut self.work)
    }
    fn row_blocks(&self) -> &[(usize, usize, usize)] {
        &self.sk.row_blocks
    }
    fn inputs(&self, z: &[f64]) -> Result<Vec<DVector<f64>>, MpcError> {
        let (m, nh) = (self.sk.params.m, self.sk.params.horizon);
        let mut flat = vec![0.0; nh * m];
        self.sk.expand_inputs(z, &mut flat)?;
        Ok(flat
            .chunks_exact(m.max(1))
            .take(nh)
            .map(DVector::from_column_slice)
            .collect())
    }
    fn inputs_into(&mut self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        self.sk.expand_inputs(z, out)
    }
    fn states(&self, z: &[f64]) -> Result<Vec<DVector<f64>>, MpcError> {
        check_len("z", z.len(), self.sk.qp.n())?;
        let (n, nh) = (self.sk.params.n, self.sk.params.horizon);
        let nu = self.sk.n_block_inputs();
        let mut x = Vec::with_capacity(nh + 1);
        x.push(DVector::from_column_slice(&self.sk.params.x0));
        for k in 1..=nh {
            let off = nu + (k - 1) * n;
            x.push(DVector::from_column_slice(&z[off..off + n]));
        }
        Ok(x)
    }
    fn lift(&self, u: &[DVector<f64>]) -> Result<Vec<f64>, MpcError> {
        let x = self.sk.rollout(u)?;
        self.sk.lift_with(u, &x, Some(self.sk.n_block_inputs()))
    }
    fn shift(&self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        check_len("z", z.len(), self.sk.qp.n())?;
        let (n, nh) = (self.sk.params.n, self.sk.params.horizon);
        let nu = self.sk.n_block_inputs();
        let soft = &self.sk.soft;
        check_len("shift output", out.len(), z.len())?;
        self.sk.blocking.shift(&z[..nu], &mut out[..nu]);
        shift_blocks(z, out, &[(nu, n, nh), (soft.offset, soft.per_step(), nh)])
    }
}
