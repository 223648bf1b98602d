//! The condensed QP: the states are eliminated, the inputs (and slacks) remain.
//!
//! # Variables
//! `z = [u_0, …, u_{N−1}, s]`, `s` the slacks of the soft constraints (see
//! [`super`] for their order).
//!
//! # Prediction
//! `x_k = x̃_k + Σ_{j<k} Γ_{k,j} u_j` with `Γ_{k,j} = A^{k−1−j}B` and the free
//! response `x̃_0 = x₀`, `x̃_{k+1} = A x̃_k + e` (`x̃_k = A^k x₀` when the model
//! offset e is zero, as at build; see [`MpcFormulation::update_offsets`]),
//! kept in a buffer with `C x̃_k + f` (f the output offset).
//!
//! # Objective
//! `J = uᵀMu + 2fᵀu + c₀ + Σ (l1·s + l2·s²)`, stored as `P = 2M` (a dense
//! upper triangle in CSC form, exact zeros dropped; slack diagonal `2·l2`),
//! `q = 2f` (slack entries `l1`), `c = c₀`. With the LQ form of the stage
//! (see [`super`]) and `L_{N−1} = Pₓ`, `L_j = Qₓ + AᵀL_{j+1}A`:
//!
//! * `M(i, j) = (A^{j−i}B)ᵀ L_j B + δ_{ij} Rᵤ + [i < j] (A^{j−1−i}B)ᵀ S` (i ≤ j);
//! * `f_j = Bᵀμ_j + Sᵀx̃_j + qᵤ_j`, with `μ_{N−1} = Pₓx̃_N + pₓ`,
//!   `μ_{j−1} = Qₓx̃_j + qₓ_j + Aᵀμ_j`;
//! * `c₀ = Σ_{k<N} stage_k(x̃_k, u = 0) + terminal(x̃_N)`, evaluated as the
//!   costs themselves (no expanded constants).
//!
//! # Constraints (rows of A, in this order)
//! 1. input bounds `u_min ≤ u_k ≤ u_max` (rows with a finite side), k = 0..N−1;
//!    interleaved per step with the rate bounds `du_min ≤ u_k − u_{k−1} ≤ du_max`,
//!    whose step-0 row reads `du_min + u_prev ≤ u_0 ≤ du_max + u_prev`;
//! 2. for k = 1..N: state rows `x_min − x̃_k ≤ Γ_k u ≤ x_max − x̃_k`, then
//!    output rows `y_min − C x̃_k − f ≤ (CΓ_k + D E_k) u ≤ y_max − C x̃_k − f`
//!    (`E_k` selects u_k; no D term at k = N). A soft row becomes
//!    `Γ_k u + s ≥ x_min − x̃_k` and `Γ_k u − s ≤ x_max − x̃_k` (one row per
//!    finite side, both sharing s);
//! 3. `s ≥ 0`;
//! 4. the terminal set, when the problem has one: `H Γ_N u ≤ h − H x̃_N`.
//!
//! # What changes with the parameters (P and A never change)
//! | parameter | q | c | l, u |
//! | --- | --- | --- | --- |
//! | x₀ | input entries | yes | state, output and terminal-set rows |
//! | r_k, ū_k | input entries | yes | — |
//! | u_prev | — | — | rate rows of step 0 |
//! | e, f | input entries | yes | state, output and terminal-set rows |
//!
//! Each setter (the update path of the shared skeleton) recomputes, in
//! place, the whole of the vectors its row lists (`O(N n² + N n m)` for q
//! and c, one pass over the rows for l, u) through the builder's own
//! refreshes, the same routines as the build, so the updated QP equals a
//! freshly built one bitwise.

use nalgebra::{DMatrix, DVector};
use qp_backends::{CscMatrix, Qp};

use super::dense::{mat_tr_vec, mat_vec};
use super::params::check_len;
use super::rows::{
    refresh_bounds, shift_blocks, Family, FamilyBounds, Moving, Rows, Shift, SoftLayout,
};
use super::skeleton::{Refresh, Skeleton};
use super::{Formulation, LqCost, MpcFormulation};
use crate::error::MpcError;
use crate::problem::{symmetrized, MpcProblem};

/// The condensed QP of an MPC problem, with its per-step update buffers.
#[derive(Debug, Clone)]
pub struct CondensedQp {
    sk: Skeleton,
    work: CondensedWork,
}

/// The condensed formulation's own buffers and refreshes.
#[derive(Debug, Clone)]
struct CondensedWork {
    /// x̃_0..x̃_N.
    free: Vec<f64>,
    /// C x̃_0..C x̃_N.
    free_y: Vec<f64>,
    /// qₓ_0..qₓ_{N−1} and pₓ at block N.
    qx_all: Vec<f64>,
    /// qᵤ_0..qᵤ_{N−1}.
    qu_all: Vec<f64>,
    mu: Vec<f64>,
    tmp: Vec<f64>,
    /// H of the terminal set, when there is one.
    terminal_h: Option<DMatrix<f64>>,
    /// H x̃_N.
    free_t: Vec<f64>,
}

impl CondensedQp {
    /// Builds the condensed QP of `problem`.
    ///
    /// Errors: a shape or value the builder cannot use, or a lower bound
    /// above its upper bound.
    pub fn build(problem: &MpcProblem) -> Result<Self, MpcError> {
        problem.validate()?;
        let pb = problem;
        let (n, m, p, nh) = (pb.n(), pb.m(), pb.p(), pb.horizon);
        let (a, b) = (&pb.model.a, &pb.model.b);
        let c = pb.model.c.clone().unwrap_or_else(|| DMatrix::zeros(0, n));
        let d = pb.model.d.clone().unwrap_or_else(|| DMatrix::zeros(p, m));
        let lq = LqCost::new(pb);

        // A^d B, d = 0..N−1, and C A^d B.
        let mut ab: Vec<DMatrix<f64>> = Vec::with_capacity(nh);
        ab.push(b.clone());
        for dd in 1..nh {
            let next = a * &ab[dd - 1];
            ab.push(next);
        }
        let cab: Vec<DMatrix<f64>> = ab.iter().map(|x| &c * x).collect();

        // G_j = L_j B, L_{N−1} = Pₓ, L_j = Qₓ + AᵀL_{j+1}A.
        let mut g: Vec<DMatrix<f64>> = vec![DMatrix::zeros(n, m); nh];
        let mut l_mat = lq.px.clone();
        for j in (0..nh).rev() {
            g[j] = &l_mat * b;
            if j > 0 {
                l_mat = &lq.qx + a.transpose() * &l_mat * a;
                l_mat = symmetrized(&l_mat);
            }
        }

        let xb = FamilyBounds::new(&pb.constraints.x_min, &pb.constraints.x_max, n);
        let yb = FamilyBounds::new(&pb.constraints.y_min, &pb.constraints.y_max, p);
        let nu = nh * m;
        let soft = SoftLayout::new(pb, nu, &xb, &yb);
        let slack_w = soft.weights_per_step();
        let nz = nu + soft.total();

        // P: upper triangle, column by column.
        let mut colptr = Vec::with_capacity(nz + 1);
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        colptr.push(0);
        for j in 0..nh {
            // Blocks M(i, j) for i ≤ j, each m×m.
            let blocks: Vec<DMatrix<f64>> = (0..=j)
                .map(|i| {
                    let mut blk = ab[j - i].transpose() * &g[j];
                    if i == j {
                        blk += &lq.ru;
                    } else {
                        blk += ab[j - 1 - i].transpose() * &lq.s;
                    }
                    blk
                })
                .collect();
            for bcol in 0..m {
                for (i, blk) in blocks.iter().enumerate() {
                    let amax = if i == j { bcol + 1 } else { m };
                    for arow in 0..amax {
                        // The diagonal block is symmetric in exact arithmetic: average it.
                        let v = if i == j {
                            0.5 * (blk[(arow, bcol)] + blk[(bcol, arow)])
                        } else {
                            blk[(arow, bcol)]
                        };
                        if v != 0.0 {
                            rowval.push(i * m + arow);
                            nzval.push(2.0 * v);
                        }
                    }
                }
                colptr.push(rowval.len());
            }
        }
        for k in 1..=nh {
            for (jj, w) in slack_w.iter().enumerate() {
                if w.l2 != 0.0 {
                    rowval.push(soft.first_col(k) + jj);
                    nzval.push(2.0 * w.l2);
                }
                colptr.push(rowval.len());
            }
        }
        let p_mat = CscMatrix {
            nrows: nz,
            ncols: nz,
            colptr,
            rowval,
            nzval,
        };

        // Constraint rows.
        let ubd = FamilyBounds::new(&pb.constraints.u_min, &pb.constraints.u_max, m);
        let dub = FamilyBounds::new(&pb.constraints.du_min, &pb.constraints.du_max, m);
        let mut rows = Rows::default();
        rows.push_input_rows(nh, m, &ubd, &dub);
        rows.push_state_output_rows(
            &soft,
            &xb,
            &yb,
            nh,
            |family, k, i, out| {
                for j in 0..k {
                    let blk = match family {
                        Family::State => &ab[k - 1 - j],
                        Family::Output => &cab[k - 1 - j],
                    };
                    for bc in 0..m {
                        out.push((j * m + bc, blk[(i, bc)]));
                    }
                }
                if family == Family::Output && k < nh {
                    for bc in 0..m {
                        out.push((k * m + bc, d[(i, bc)]));
                    }
                }
            },
            |family, k, i| match family {
                Family::State => Shift::MinusFree(k, i),
                Family::Output => Shift::MinusFreeOutput(k, i),
            },
        );
        // H x_N = H x̃_N + Σ_j H A^{N−1−j} B u_j.
        rows.push_terminal_rows(
            pb.terminal_set.as_ref(),
            |h, i, out| {
                for j in 0..nh {
                    let blk = &ab[nh - 1 - j];
                    for bc in 0..m {
                        let v: f64 = (0..n).map(|t| h[(i, t)] * blk[(t, bc)]).sum();
                        out.push((j * m + bc, v));
                    }
                }
            },
            Shift::MinusFreeTerminal,
        );
        let qp = rows.assemble(p_mat, nz, &pb.name)?;

        let mut sk = Skeleton::new(pb, qp, lq, rows, soft, xb, yb);
        let mut work = CondensedWork {
            free: vec![0.0; (nh + 1) * n],
            free_y: vec![0.0; (nh + 1) * p],
            qx_all: vec![0.0; (nh + 1) * n],
            qu_all: vec![0.0; nh * m],
            mu: vec![0.0; n],
            tmp: vec![0.0; n],
            terminal_h: pb.terminal_set.as_ref().map(|s| s.matrix.clone()),
            free_t: vec![0.0; pb.terminal_set.as_ref().map_or(0, |s| s.rows())],
        };
        sk.refresh_all(&mut work);
        sk.qp.validate()?;
        Ok(Self { sk, work })
    }
}

impl Refresh for CondensedWork {
    /// x̃_0 = x₀, x̃_{k+1} = A x̃_k + e, and C x̃_k + f.
    fn free(&mut self, sk: &Skeleton) {
        let n = sk.params.n;
        let p = sk.p;
        self.free[..n].copy_from_slice(&sk.params.x0);
        for k in 0..sk.params.horizon {
            let (done, rest) = self.free.split_at_mut((k + 1) * n);
            mat_vec(&sk.model.a, &done[k * n..], &mut rest[..n], false);
            for (v, e) in rest[..n].iter_mut().zip(&sk.params.offset_x) {
                *v += e;
            }
        }
        if p > 0 {
            for k in 0..=sk.params.horizon {
                let fy = &mut self.free_y[k * p..(k + 1) * p];
                mat_vec(&sk.c, &self.free[k * n..(k + 1) * n], fy, false);
                for (v, f) in fy.iter_mut().zip(&sk.params.offset_y) {
                    *v += f;
                }
            }
        }
        if let Some(h) = &self.terminal_h {
            let nh = sk.params.horizon;
            mat_vec(h, &self.free[nh * n..(nh + 1) * n], &mut self.free_t, false);
        }
    }

    fn bounds(&self, sk: &mut Skeleton) {
        let (l, u) = sk.qp.bounds_mut();
        let at = Moving {
            u_prev: &sk.params.u_prev,
            free: &self.free,
            n: sk.params.n,
            free_y: &self.free_y,
            p: sk.p,
            free_t: &self.free_t,
            offset_x: &sk.params.offset_x,
            offset_y: &sk.params.offset_y,
        };
        refresh_bounds(&sk.rows, &at, l, u);
    }

    fn cost(&mut self, sk: &mut Skeleton) {
        let Skeleton {
            qp,
            params,
            lq,
            model,
            soft,
            slack_w,
            ..
        } = sk;
        let (a, b) = (&model.a, &model.b);
        let Self {
            free,
            qx_all,
            qu_all,
            mu,
            tmp,
            ..
        } = self;
        let (n, m, nh) = (params.n, params.m, params.horizon);
        for k in 0..nh {
            lq.stage_linear(
                params.r(k),
                params.ub(k),
                &mut qx_all[k * n..(k + 1) * n],
                &mut qu_all[k * m..(k + 1) * m],
            );
        }
        lq.terminal_linear(params.r(nh), &params.offset_x, &mut qx_all[nh * n..]);
        let q = qp.q_mut();
        // μ_{N−1} = Pₓ x̃_N + pₓ.
        mat_vec(&lq.px, &free[nh * n..], mu, false);
        for i in 0..n {
            mu[i] += qx_all[nh * n + i];
        }
        for j in (0..nh).rev() {
            let qj = &mut q[j * m..(j + 1) * m];
            mat_tr_vec(b, mu, qj, false);
            mat_tr_vec(&lq.s, &free[j * n..(j + 1) * n], qj, true);
            for i in 0..m {
                qj[i] = 2.0 * (qj[i] + qu_all[j * m + i]);
            }
            if j > 0 {
                mat_tr_vec(a, mu, tmp, false);
                mat_vec(&lq.qx, &free[j * n..(j + 1) * n], mu, false);
                for i in 0..n {
                    mu[i] += qx_all[j * n + i] + tmp[i];
                }
            }
        }
        for k in 1..=nh {
            let off = soft.first_col(k);
            for (jj, w) in slack_w.iter().enumerate() {
                q[off + jj] = w.l1;
            }
        }
        let mut cst = 0.0;
        for k in 0..nh {
            cst +=
                lq.stage_value_at_zero_input(&free[k * n..(k + 1) * n], params.r(k), params.ub(k));
        }
        cst += lq.terminal_value(&free[nh * n..], params.r(nh), &params.offset_x);
        *qp.c_mut() = cst;
    }
}

impl MpcFormulation for CondensedQp {
    fn formulation(&self) -> Formulation {
        Formulation::Condensed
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
    fn states(&self, z: &[f64]) -> Result<Vec<DVector<f64>>, MpcError> {
        let u = self.inputs(z)?;
        self.sk.rollout(&u)
    }
    fn lift(&self, u: &[DVector<f64>]) -> Result<Vec<f64>, MpcError> {
        let x = self.sk.rollout(u)?;
        Ok(self.sk.lift_with(u, &x, None))
    }
    fn shift(&self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        check_len("z", z.len(), self.sk.qp.n())?;
        let (m, nh) = (self.sk.params.m, self.sk.params.horizon);
        let soft = &self.sk.soft;
        shift_blocks(z, out, &[(0, m, nh), (soft.offset, soft.per_step(), nh)])
    }
}
