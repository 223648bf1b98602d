//! The sparse QP: states kept as variables, the dynamics as equality rows.
//!
//! # Variables
//! `z = [u_0, …, u_{N−1}, x_1, …, x_N, s]`, `s` the slacks of the soft
//! constraints (see [`crate::formulation`] for their order).
//!
//! # Objective (block banded)
//! With the LQ form of the stage ([`crate::formulation`]):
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
//! 1. dynamics, k = 0..N−1: `x_{k+1} − A x_k − B u_k = 0`, the step-0 rows
//!    reading `x_1 − B u_0 = A x₀` (l = u);
//! 2. input bounds `u_min ≤ u_k ≤ u_max` (rows with a finite side) and rate
//!    bounds `du_min ≤ u_k − u_{k−1} ≤ du_max`, per step k = 0..N−1, the step-0
//!    rate row being `du_min + u_prev ≤ u_0 ≤ du_max + u_prev`;
//! 3. for k = 1..N: state rows `x_min ≤ x_k ≤ x_max`, then output rows
//!    `y_min ≤ C x_k + D u_k ≤ y_max` (no D at k = N). A soft row becomes
//!    `x_k + s ≥ x_min`, `x_k − s ≤ x_max` (one row per finite side, both
//!    sharing s);
//! 4. `s ≥ 0`.
//!
//! The QP carries its stage descriptor ([`qp_backends::StageStructure`]):
//! stage k holds x_k (k ≥ 1), u_k (k < N) and the slacks of step k, the
//! dynamics rows of step k and the bound rows of step k, for the backends
//! that solve the chain of stages (`riccati-ipm`).
//!
//! # What changes with the parameters (P and A never change)
//! | parameter | q | c | l, u |
//! | --- | --- | --- | --- |
//! | x₀ | u_0 entries (only when S ≠ 0: output tracking with D ≠ 0) | yes | dynamics rows of step 0 |
//! | r_k | x_k entries (k ≥ 1), u_k entries (output tracking with D ≠ 0) | yes | — |
//! | ū_k | u_k entries | yes | — |
//! | u_prev | — | — | rate rows of step 0 |
//!
//! Each setter recomputes, in place, the whole of the vectors its row lists
//! (`O(N(n² + m²))`), with the same routines as the build, so the updated QP
//! equals a freshly built one bitwise.

use nalgebra::{DMatrix, DVector};
use qp_backends::{CscMatrix, Qp};

use crate::error::MpcError;
use crate::formulation::{
    check_inputs, check_len, check_problem, mat_tr_vec, mat_vec, refresh_bounds, rollout,
    shift_blocks, BoundRow, Family, FamilyBounds, Formulation, LqCost, MpcFormulation, Params,
    Rows, Shift, SoftLayout,
};
use crate::problem::{MpcProblem, SoftWeights};

/// The sparse QP of an MPC problem, with its per-step update buffers.
#[derive(Debug, Clone)]
pub struct SparseQp {
    qp: Qp,
    params: Params,
    lq: LqCost,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    c: DMatrix<f64>,
    d: DMatrix<f64>,
    rows: Vec<BoundRow>,
    soft: SoftLayout,
    slack_w: Vec<SoftWeights>,
    xb: FamilyBounds,
    yb: FamilyBounds,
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
    /// above its upper bound.
    pub fn build(problem: &MpcProblem) -> Result<Self, MpcError> {
        check_problem(problem)?;
        let pb = problem;
        let (n, m, p, nh) = (pb.n(), pb.m(), pb.p(), pb.horizon);
        let a = pb.model.a.clone();
        let b = pb.model.b.clone();
        let c = pb.model.c.clone().unwrap_or_else(|| DMatrix::zeros(0, n));
        let d = pb.model.d.clone().unwrap_or_else(|| DMatrix::zeros(p, m));
        let lq = LqCost::new(pb);
        let params = Params::new(pb);

        let nu = nh * m;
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
                    put(k * m + ar, k * m + bc, lq.ru[(ar, bc)] + lq.ru[(bc, ar)]);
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
                        put(k * m + ar, xcol(k) + bc, 2.0 * lq.s[(bc, ar)]);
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
                    entries.push((k * m + bc, -b[(i, bc)]));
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
                    Shift::None
                };
                rows.push(&entries, 0.0, 0.0, shift);
            }
        }
        let ubd = FamilyBounds::new(&pb.constraints.u_min, &pb.constraints.u_max, m);
        let dub = FamilyBounds::new(&pb.constraints.du_min, &pb.constraints.du_max, m);
        rows.push_input_rows(nh, m, &ubd, &dub);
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
                            out.push((k * m + bc, d[(i, bc)]));
                        }
                    }
                    for j in 0..n {
                        out.push((xcol(k) + j, c[(i, j)]));
                    }
                }
            },
            |_, _, _| Shift::None,
        );
        let qp = rows
            .assemble(p_mat, nz, &pb.name)?
            .with_stages(crate::stages::sparse_stages(
                n, m, nh, &ubd, &dub, &xb, &yb, &soft,
            )?)?;

        let mut out = Self {
            qp,
            params,
            lq,
            a,
            b,
            c,
            d,
            rows: rows.bounds,
            soft,
            slack_w,
            xb,
            yb,
            free: vec![0.0; 2 * n],
            qx0: vec![0.0; n],
            zero_n: vec![0.0; n],
        };
        out.refresh_free();
        out.refresh_bounds();
        out.refresh_cost();
        out.qp.validate()?;
        Ok(out)
    }

    fn refresh_free(&mut self) {
        let n = self.params.n;
        self.free[..n].copy_from_slice(&self.params.x0);
        let (x0, ax0) = self.free.split_at_mut(n);
        mat_vec(&self.a, x0, ax0, false);
    }

    fn refresh_bounds(&mut self) {
        let (l, u) = self.qp.bounds_mut();
        refresh_bounds(
            &self.rows,
            &self.params.u_prev,
            &self.free,
            self.params.n,
            &[],
            0,
            l,
            u,
        );
    }

    fn refresh_cost(&mut self) {
        let Self {
            qp,
            params,
            lq,
            qx0,
            zero_n,
            soft,
            slack_w,
            ..
        } = self;
        let (n, m, nh) = (params.n, params.m, params.horizon);
        let nu = nh * m;
        let q = qp.q_mut();
        let (qu_all, rest) = q.split_at_mut(nu);
        for k in 0..nh {
            let quk = &mut qu_all[k * m..(k + 1) * m];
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
        lq.terminal_linear(params.r(nh), &mut rest[(nh - 1) * n..nh * n]);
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
        cst += lq.terminal_value(zero_n, params.r(nh));
        *qp.c_mut() = cst;
    }
}

impl MpcFormulation for SparseQp {
    fn formulation(&self) -> Formulation {
        Formulation::Sparse
    }
    crate::formulation::parameter_methods!();
    fn states(&self, z: &[f64]) -> Result<Vec<DVector<f64>>, MpcError> {
        check_len("z", z.len(), self.qp.n())?;
        let (n, m, nh) = (self.params.n, self.params.m, self.params.horizon);
        let mut x = Vec::with_capacity(nh + 1);
        x.push(DVector::from_column_slice(&self.params.x0));
        for k in 1..=nh {
            let off = nh * m + (k - 1) * n;
            x.push(DVector::from_column_slice(&z[off..off + n]));
        }
        Ok(x)
    }
    fn lift(&self, u: &[DVector<f64>]) -> Result<Vec<f64>, MpcError> {
        let (n, m, nh) = (self.params.n, self.params.m, self.params.horizon);
        check_inputs(u, nh, m)?;
        let mut z = vec![0.0; self.qp.n()];
        for (k, uk) in u.iter().enumerate() {
            z[k * m..(k + 1) * m].copy_from_slice(uk.as_slice());
        }
        let x = rollout(&self.a, &self.b, &self.params.x0, u);
        for k in 1..=nh {
            let off = nh * m + (k - 1) * n;
            z[off..off + n].copy_from_slice(x[k].as_slice());
        }
        self.soft
            .fill_optimal(&self.c, &self.d, &self.xb, &self.yb, &x, u, &mut z);
        Ok(z)
    }
    fn shift(&self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        check_len("z", z.len(), self.qp.n())?;
        let (n, m, nh) = (self.params.n, self.params.m, self.params.horizon);
        shift_blocks(
            z,
            out,
            &[
                (0, m, nh),
                (nh * m, n, nh),
                (self.soft.offset, self.soft.per_step(), nh),
            ],
        )
    }
}
