//! The condensed QP: the states are eliminated, the inputs (and slacks) remain.
//!
//! # Variables
//! `z = [u_0, …, u_{N−1}, s]`, `s` the slacks of the soft constraints (see
//! [`super`] for their order).
//!
//! # Pre-stabilization (unstable plants)
//! Condensing with the powers of an unstable A loses digits: the entries of
//! `A^k B` grow like ρ(A)^k, the Hessian's conditioning like ρ(A)^{2N}, and
//! a backend then returns inputs far from the optimum while reporting
//! success. So **when the model is unstable over the horizon** — the
//! spectral radius of A exceeds 1 (by more than 1e-8, the rounding of an
//! eigenvalue on the unit circle) and ρ(A)^N exceeds 10 — the builder
//! writes `u_k = H x_k + v_k`, H the LQR gain of the stage cost
//! (`(A, B, Qₓ, Rᵤ, S)`, [`crate::dare::solve_dare`]; with `Qₓ + I` when
//! that DARE has no stabilizing solution), and condenses in v: the
//! closed loop `Â = A + BH` is stable, so every prediction matrix stays
//! bounded. Then z holds v instead of u ([`MpcFormulation::inputs`] and
//! [`MpcFormulation::first_input_into`] map back, `u_k = v_k + H x_k`, the
//! states rolled out with Â), the stage cost reads (u = v + Hx)
//! `xᵀQ̂x + 2xᵀŜv + vᵀRᵤv + 2q̂ₓᵀx + 2qᵤᵀv` with `Q̂ = Qₓ + SH + HᵀSᵀ + HᵀRᵤH`,
//! `Ŝ = S + HᵀRᵤ`, `q̂ₓ = qₓ + Hᵀqᵤ`, and the input and rate bounds become
//! general rows in v (their multipliers are those of the same rows in u:
//! a change of variables leaves them unchanged). Otherwise (a stable
//! plant, or a marginally stable one — integrators, undamped oscillators,
//! whose powers grow at most polynomially — or growth below 10 over the
//! horizon) H = 0: z holds u and the input bounds stay single-entry rows,
//! which the active-set backend treats as simple bounds. [`CondensedQp::prestabilizing_gain`] says which applies.
//!
//! # Move blocking
//! With `move_blocking` (see [`super`]), z holds one input w_b per block
//! (`z = [w_0, …, w_{k−1}, s]`, k·m input variables), u_j = w_{β(j)}:
//! the Hessian is Σ_{i ∈ b, j ∈ c} M(i, j) per pair of blocks, the linear
//! term Σ_{j ∈ b} f_j, every row in u sums its coefficients over a block's
//! steps, the input bounds are one row per block and the rate bounds apply
//! between consecutive blocks. A held input is not a function of v, so a
//! blocked problem is **not pre-stabilized**: it condenses in w with the
//! powers of A even on an unstable plant (prefer the sparse form there:
//! [`crate::Formulation::preferred_for_problem`], the default of `solve`
//! and `simulate`, picks it when the plant is unstable over the horizon).
//! Blocks of one step each are the unblocked form exactly,
//! pre-stabilization included.
//!
//! # Prediction
//! `x_k = x̃_k + Σ_{j<k} Γ_{k,j} v_j` with `Γ_{k,j} = Â^{k−1−j}B` (Â = A and
//! v = u without pre-stabilization) and the free response `x̃_0 = x₀`,
//! `x̃_{k+1} = Â x̃_k + e` (`x̃_k = Â^k x₀` when the model offset e is zero, as
//! at build; see [`MpcFormulation::update_offsets`]), kept in a buffer.
//!
//! # Objective
//! `J = vᵀMv + 2fᵀv + c₀ + Σ (l1·s + l2·s²)`, stored as `P = 2M` (a dense
//! upper triangle in CSC form, exact zeros dropped; slack diagonal `2·l2`),
//! `q = 2f` (slack entries `l1`), `c = c₀`. With the LQ form of the stage
//! (see [`super`]; Q̂, Ŝ, q̂ₓ as above, equal to Qₓ, S, qₓ when H = 0) and
//! `L_{N−1} = Pₓ`, `L_j = Q̂ + ÂᵀL_{j+1}Â`:
//!
//! * `M(i, j) = (Â^{j−i}B)ᵀ L_j B + δ_{ij} Rᵤ + [i < j] (Â^{j−1−i}B)ᵀ Ŝ` (i ≤ j);
//! * `f_j = Bᵀμ_j + Ŝᵀx̃_j + qᵤ_j`, with `μ_{N−1} = Pₓx̃_N + pₓ`,
//!   `μ_{j−1} = Q̂x̃_j + q̂ₓ_j + Âᵀμ_j`;
//! * `c₀ = Σ_{k<N} stage_k(x̃_k, u = H x̃_k) + terminal(x̃_N)`, evaluated as
//!   the costs themselves (no expanded constants).
//!
//! # Constraints (rows of A, in this order)
//! 1. input bounds `u_min ≤ u_k ≤ u_max` (rows with a finite side), k = 0..N−1;
//!    interleaved per step with the rate bounds `du_min ≤ u_k − u_{k−1} ≤ du_max`,
//!    whose step-0 row reads `du_min + u_prev ≤ u_0 ≤ du_max + u_prev`
//!    (pre-stabilized: `u_k = H x̃_k + v_k + Σ_{j<k} HÂ^{k−1−j}B v_j` in each
//!    row, the bounds moved by `−H x̃_k`);
//! 2. for k = 1..N: state rows `x_min − x̃_k ≤ Γ_k v ≤ x_max − x̃_k`, then
//!    output rows `y_min − Ĉ x̃_k − f ≤ (ĈΓ_k + D E_k) v ≤ y_max − Ĉ x̃_k − f`
//!    (`Ĉ = C + DH`, `E_k` selects v_k; at k = N, C and no D term; f the
//!    model's output offset). A soft row becomes `Γ_k v + s ≥ x_min − x̃_k`
//!    and `Γ_k v − s ≤ x_max − x̃_k` (one row per finite side, both sharing s);
//! 3. `s ≥ 0`;
//! 4. the terminal set, when the problem has one: `H_set Γ_N v ≤ h − H_set x̃_N`.
//!
//! # What changes with the parameters (P and A never change)
//! | parameter | q | c | l, u |
//! | --- | --- | --- | --- |
//! | x₀ | input entries | yes | state, output and terminal-set rows (and input and rate rows when pre-stabilized) |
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

use super::blocking::Blocking;
use super::dense::{mat_tr_vec, mat_vec};
use super::params::check_len;
use super::rows::{
    refresh_bounds, shift_blocks, Family, FamilyBounds, FreeResponse, Rows, Shift, SoftLayout,
};
use super::skeleton::{Refresh, Skeleton};
use super::{BuildOptions, Formulation, LqCost, MpcFormulation};
use crate::dare::solve_dare;
use crate::error::MpcError;
use crate::problem::{symmetrized, MpcProblem};
use crate::stability::spectral_radius;

/// The condensed QP of an MPC problem, with its per-step update buffers.
#[derive(Debug, Clone)]
pub struct CondensedQp {
    sk: Skeleton,
    work: Box<CondensedWork>,
}

/// The condensed formulation's own data, buffers and refreshes.
#[derive(Debug, Clone)]
struct CondensedWork {
    /// The pre-stabilizing gain H (m×n), `u_k = H x_k + v_k`; `None`: z holds u.
    gain: Option<DMatrix<f64>>,
    /// Â = A + BH (A without pre-stabilization).
    a_hat: DMatrix<f64>,
    /// Q̂ and Ŝ of the stage cost in (x, v).
    qx_hat: DMatrix<f64>,
    s_hat: DMatrix<f64>,
    /// Ĉ = C + DH, the output map of the stages k < N.
    c_hat: DMatrix<f64>,
    /// x̃_0..x̃_N.
    free: Vec<f64>,
    /// Ĉ x̃_0..Ĉ x̃_{N−1}, C x̃_N.
    free_y: Vec<f64>,
    /// H x̃_0..H x̃_{N−1} (empty without pre-stabilization).
    free_u: Vec<f64>,
    /// q̂ₓ_0..q̂ₓ_{N−1} and pₓ at block N.
    qx_all: Vec<f64>,
    /// qᵤ_0..qᵤ_{N−1}.
    qu_all: Vec<f64>,
    mu: Vec<f64>,
    tmp: Vec<f64>,
    /// H_set of the terminal set, when there is one.
    terminal_h: Option<DMatrix<f64>>,
    /// H_set x̃_N.
    free_t: Vec<f64>,
    /// Scratch of the input-recovering rollout: a state and an input.
    x_cur: Vec<f64>,
    x_next: Vec<f64>,
}

/// A spectral radius within this of 1 is on the unit circle (integrators and
/// undamped oscillators, whose rounded eigenvalues come out at 1 + 1e-14):
/// their powers grow at most polynomially.
const UNIT_CIRCLE_TOL: f64 = 1e-8;

/// Pre-stabilization starts where ρ(A)^N, the growth of the prediction
/// matrices over the horizon, exceeds this.
const GROWTH_LIMIT: f64 = 10.0;

/// Whether the model of `pb` is unstable over the horizon: ρ(A) > 1 (off
/// the unit circle) and ρ(A)^N > [`GROWTH_LIMIT`], where the condensed form
/// pre-stabilizes (see the module docs).
pub(crate) fn unstable_over_horizon(pb: &MpcProblem) -> bool {
    let Some(rho) = spectral_radius(&pb.model.a) else {
        return false;
    };
    let growth = (pb.horizon as f64) * rho.ln();
    !rho.is_nan() && rho > 1.0 + UNIT_CIRCLE_TOL && growth > GROWTH_LIMIT.ln()
}

/// The pre-stabilizing gain of `pb` (see the module docs): `Some(H)` when
/// the model is unstable over the horizon and (A, B) is stabilizable.
fn prestabilizing_gain(pb: &MpcProblem, lq: &LqCost) -> Option<DMatrix<f64>> {
    let (a, b) = (&pb.model.a, &pb.model.b);
    if !unstable_over_horizon(pb) {
        return None;
    }
    let s = (lq.s.iter().any(|v| *v != 0.0)).then_some(&lq.s);
    if let Ok(sol) = solve_dare(a, b, &lq.qx, &lq.ru, s) {
        return Some(sol.gain);
    }
    // A stage weight that leaves an unstable mode unobserved: any
    // stabilizing gain serves, the LQR gain of Qₓ + I for one.
    let n = a.nrows();
    let scale = lq.qx.amax().max(1.0);
    let qx = &lq.qx + DMatrix::identity(n, n) * scale;
    solve_dare(a, b, &qx, &lq.ru, s).ok().map(|sol| sol.gain)
}

/// The matrix the condensed form propagates over the horizon for `pb`:
/// A + BH when it pre-stabilizes, else A.
pub(crate) fn propagated_matrix(pb: &MpcProblem) -> DMatrix<f64> {
    let lq = LqCost::new(pb);
    match prestabilizing_gain(pb, &lq) {
        Some(h) => &pb.model.a + &pb.model.b * h,
        None => pb.model.a.clone(),
    }
}

impl CondensedQp {
    /// Builds the condensed QP of `problem`, pre-stabilized when its model
    /// is unstable (see the module docs).
    ///
    /// Errors: a shape or value the builder cannot use, or a lower bound
    /// above its upper bound; [`MpcError::TooLarge`] over the default
    /// memory budget ([`super::budget`]).
    pub fn build(problem: &MpcProblem) -> Result<Self, MpcError> {
        Self::build_with(problem, &BuildOptions::default())
    }

    /// Builds the condensed QP of `problem` with `options`: the problem is
    /// validated, its estimated memory checked against the budget and
    /// its numerical range checked ([`crate::problem::range`]) before
    /// anything is allocated.
    pub fn build_with(problem: &MpcProblem, options: &BuildOptions) -> Result<Self, MpcError> {
        problem.validate()?;
        problem.check_memory(Formulation::Condensed, options.max_memory)?;
        // one step of the model first: the gain below is solved from it
        problem.check_range_of(&problem.model.a, 1)?;
        let pb = problem;
        let (n, m, p, nh) = (pb.n(), pb.m(), pb.p(), pb.horizon);
        let b = &pb.model.b;
        let c = pb.model.c.clone().unwrap_or_else(|| DMatrix::zeros(0, n));
        let d = pb.model.d.clone().unwrap_or_else(|| DMatrix::zeros(p, m));
        let lq = LqCost::new(pb);
        let blk = Blocking::new(pb);

        // Blocked inputs are held u, not a function of v: no pre-stabilization.
        let gain = if blk.is_identity() {
            prestabilizing_gain(pb, &lq)
        } else {
            None
        };
        let (a_hat, qx_hat, s_hat, c_hat) = match &gain {
            Some(h) => {
                let sh = &lq.s * h;
                let qx_hat =
                    symmetrized(&(&lq.qx + &sh + sh.transpose() + h.transpose() * &lq.ru * h));
                let s_hat = &lq.s + h.transpose() * &lq.ru;
                (&pb.model.a + b * h, qx_hat, s_hat, &c + &d * h)
            }
            None => (pb.model.a.clone(), lq.qx.clone(), lq.s.clone(), c.clone()),
        };
        pb.check_range_of(&a_hat, nh)?;
        let a = &a_hat;

        // Â^d B, d = 0..N−1, with Ĉ Â^d B (stages k < N), C Â^d B (stage N)
        // and H Â^d B (the input rows when pre-stabilized).
        let mut ab: Vec<DMatrix<f64>> = Vec::with_capacity(nh);
        ab.push(b.clone());
        for dd in 1..nh {
            let next = a * &ab[dd - 1];
            ab.push(next);
        }
        let cab: Vec<DMatrix<f64>> = ab.iter().map(|x| &c_hat * x).collect();
        let cab_n: Vec<DMatrix<f64>> = ab.iter().map(|x| &c * x).collect();
        let hab: Vec<DMatrix<f64>> = match &gain {
            Some(h) => ab.iter().map(|x| h * x).collect(),
            None => Vec::new(),
        };

        // G_j = L_j B, L_{N−1} = Pₓ, L_j = Q̂ + ÂᵀL_{j+1}Â.
        let mut g: Vec<DMatrix<f64>> = vec![DMatrix::zeros(n, m); nh];
        let mut l_mat = lq.px.clone();
        for j in (0..nh).rev() {
            g[j] = &l_mat * b;
            if j > 0 {
                l_mat = &qx_hat + a.transpose() * &l_mat * a;
                l_mat = symmetrized(&l_mat);
            }
        }

        let xb = FamilyBounds::new(&pb.constraints.x_min, &pb.constraints.x_max, n);
        let yb = FamilyBounds::new(&pb.constraints.y_min, &pb.constraints.y_max, p);
        let nu = blk.count() * m;
        let soft = SoftLayout::new(pb, nu, &xb, &yb);
        let slack_w = soft.weights_per_step();
        let nz = nu + soft.total();

        // P: the blocks M(i, j), i ≤ j, summed into the blocks of w (block
        // b gets Σ_{i, j ∈ b} M(i, j); one step per block: M itself), upper
        // triangle; then column by column into CSC.
        let mut mb = DMatrix::<f64>::zeros(nu, nu);
        for j in 0..nh {
            for i in 0..=j {
                let mut blk_ij = ab[j - i].transpose() * &g[j];
                if i == j {
                    blk_ij += &lq.ru;
                } else {
                    blk_ij += ab[j - 1 - i].transpose() * &s_hat;
                }
                let same = blk.col(i, 0) == blk.col(j, 0);
                for bcol in 0..m {
                    for arow in 0..m {
                        let (r, c) = (blk.col(i, arow), blk.col(j, bcol));
                        if i == j {
                            // The diagonal block is symmetric in exact arithmetic: average it.
                            if arow <= bcol {
                                mb[(r, c)] += 0.5 * (blk_ij[(arow, bcol)] + blk_ij[(bcol, arow)]);
                            }
                        } else if same {
                            // M(i, j) and M(j, i) = M(i, j)ᵀ both land in block b.
                            if arow <= bcol {
                                mb[(r, c)] += blk_ij[(arow, bcol)] + blk_ij[(bcol, arow)];
                            }
                        } else {
                            mb[(r, c)] += blk_ij[(arow, bcol)];
                        }
                    }
                }
            }
        }
        let mut colptr = Vec::with_capacity(nz + 1);
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        colptr.push(0);
        for col in 0..nu {
            for row in 0..=col {
                let v = mb[(row, col)];
                if v != 0.0 {
                    rowval.push(row);
                    nzval.push(2.0 * v);
                }
            }
            colptr.push(rowval.len());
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
        let blk_cols = &blk;
        let mut rows = Rows::default();
        if gain.is_some() {
            rows.push_prestabilized_input_rows(nh, m, &ubd, &dub, &hab);
        } else {
            rows.push_input_rows(blk.count(), m, &ubd, &dub);
        }
        rows.push_state_output_rows(
            &soft,
            &xb,
            &yb,
            nh,
            |family, k, i, out| {
                for j in 0..k {
                    let coef = match family {
                        Family::State => &ab[k - 1 - j],
                        Family::Output if k < nh => &cab[k - 1 - j],
                        Family::Output => &cab_n[k - 1 - j],
                    };
                    for bc in 0..m {
                        out.push((blk_cols.col(j, bc), coef[(i, bc)]));
                    }
                }
                if family == Family::Output && k < nh {
                    for bc in 0..m {
                        out.push((blk_cols.col(k, bc), d[(i, bc)]));
                    }
                }
            },
            |family, k, i| match family {
                Family::State => Shift::MinusFree(k, i),
                Family::Output => Shift::MinusFreeOutput(k, i),
            },
        );
        // H_set x_N = H_set x̃_N + Σ_j H_set Â^{N−1−j} B v_j.
        rows.push_terminal_rows(
            pb.terminal_set.as_ref(),
            |h, i, out| {
                for j in 0..nh {
                    let coef = &ab[nh - 1 - j];
                    for bc in 0..m {
                        let v: f64 = (0..n).map(|t| h[(i, t)] * coef[(t, bc)]).sum();
                        out.push((blk_cols.col(j, bc), v));
                    }
                }
            },
            Shift::MinusFreeTerminal,
        );
        let qp = rows.assemble(p_mat, nz, &pb.name)?;

        let mut sk = Skeleton::new(pb, qp, lq, rows, soft, xb, yb, blk);
        let mut work = CondensedWork {
            free_u: if gain.is_some() {
                vec![0.0; nh * m]
            } else {
                Vec::new()
            },
            gain,
            a_hat,
            qx_hat,
            s_hat,
            c_hat,
            free: vec![0.0; (nh + 1) * n],
            free_y: vec![0.0; (nh + 1) * p],
            qx_all: vec![0.0; (nh + 1) * n],
            qu_all: vec![0.0; nh * m],
            mu: vec![0.0; n],
            tmp: vec![0.0; n],
            terminal_h: pb.terminal_set.as_ref().map(|s| s.matrix.clone()),
            free_t: vec![0.0; pb.terminal_set.as_ref().map_or(0, |s| s.rows())],
            x_cur: vec![0.0; n],
            x_next: vec![0.0; n],
        };
        sk.refresh_all(&mut work);
        sk.qp.validate()?;
        Ok(Self {
            sk,
            work: Box::new(work),
        })
    }

    /// The pre-stabilizing gain H (m×n) when the model is unstable: z then
    /// holds v with u_k = H x_k + v_k (see the module docs); `None` when z
    /// holds the inputs themselves.
    pub fn prestabilizing_gain(&self) -> Option<&DMatrix<f64>> {
        self.work.gain.as_ref()
    }

    /// u_0..u_{N−1} of z into `out` (N·m, flat), allocation-free.
    fn recover_inputs(&mut self, z: &[f64], out: &mut [f64]) {
        let w = &mut self.work;
        recover_inputs(
            w.gain.as_ref(),
            &w.a_hat,
            &self.sk.model.b,
            &self.sk.params.offset_x,
            &self.sk.params.x0,
            z,
            &self.sk.blocking,
            out,
            (&mut w.x_cur, &mut w.x_next),
        );
    }
}

/// u_k = v_k + H x_k from z's v, the states rolled out with the stable
/// `Â = A + BH` from x₀ (and the model offset e; a copy of z's inputs
/// without pre-stabilization, expanded from the blocks with move blocking);
/// `states` are two n-vectors of scratch.
fn recover_inputs(
    gain: Option<&DMatrix<f64>>,
    a_hat: &DMatrix<f64>,
    b: &DMatrix<f64>,
    e: &[f64],
    x0: &[f64],
    z: &[f64],
    blocking: &Blocking,
    out: &mut [f64],
    states: (&mut Vec<f64>, &mut Vec<f64>),
) {
    let m = b.ncols();
    let nm = out.len();
    let Some(h) = gain else {
        blocking.expand(z, out);
        return;
    };
    let (mut x_cur, mut x_next) = states;
    x_cur.copy_from_slice(x0);
    for k in 0..nm / m.max(1) {
        let vk = &z[k * m..(k + 1) * m];
        let uk = &mut out[k * m..(k + 1) * m];
        mat_vec(h, x_cur, uk, false);
        for i in 0..m {
            uk[i] += vk[i];
        }
        mat_vec(a_hat, x_cur, x_next, false);
        mat_vec(b, vk, x_next, true);
        for (v, ei) in x_next.iter_mut().zip(e) {
            *v += ei;
        }
        std::mem::swap(&mut x_cur, &mut x_next);
    }
}

impl Refresh for CondensedWork {
    /// x̃_0 = x₀, x̃_{k+1} = Â x̃_k + e, the output part Ĉ x̃_k + f (C x̃_N + f),
    /// H x̃_k, and H_set x̃_N.
    fn free(&mut self, sk: &Skeleton) {
        let (n, m, p, nh) = (sk.params.n, sk.params.m, sk.p, sk.params.horizon);
        self.free[..n].copy_from_slice(&sk.params.x0);
        for k in 0..nh {
            let (done, rest) = self.free.split_at_mut((k + 1) * n);
            mat_vec(&self.a_hat, &done[k * n..], &mut rest[..n], false);
            for (v, e) in rest[..n].iter_mut().zip(&sk.params.offset_x) {
                *v += e;
            }
        }
        if p > 0 {
            for k in 0..=nh {
                let cm = if k < nh { &self.c_hat } else { &sk.c };
                let fy = &mut self.free_y[k * p..(k + 1) * p];
                mat_vec(cm, &self.free[k * n..(k + 1) * n], fy, false);
                for (v, f) in fy.iter_mut().zip(&sk.params.offset_y) {
                    *v += f;
                }
            }
        }
        if let Some(h) = &self.gain {
            for k in 0..nh {
                mat_vec(
                    h,
                    &self.free[k * n..(k + 1) * n],
                    &mut self.free_u[k * m..(k + 1) * m],
                    false,
                );
            }
        }
        if let Some(h) = &self.terminal_h {
            mat_vec(h, &self.free[nh * n..(nh + 1) * n], &mut self.free_t, false);
        }
    }

    fn bounds(&self, sk: &mut Skeleton) {
        let free = FreeResponse {
            x: &self.free,
            n: sk.params.n,
            y: &self.free_y,
            p: sk.p,
            u: &self.free_u,
            m: sk.params.m,
            t: &self.free_t,
            e: &sk.params.offset_x,
            f: &sk.params.offset_y,
        };
        let (l, u) = sk.qp.bounds_mut();
        refresh_bounds(&sk.rows, &sk.params.u_prev, free, l, u);
    }

    fn cost(&mut self, sk: &mut Skeleton) {
        let Skeleton {
            qp,
            params,
            lq,
            model,
            soft,
            slack_w,
            blocking,
            per_step,
            ..
        } = sk;
        let b = &model.b;
        let Self {
            gain,
            a_hat,
            qx_hat,
            s_hat,
            free,
            free_u,
            qx_all,
            qu_all,
            mu,
            tmp,
            ..
        } = self;
        let a = &*a_hat;
        let (n, m, nh) = (params.n, params.m, params.horizon);
        for k in 0..nh {
            let (qxk, quk) = (
                &mut qx_all[k * n..(k + 1) * n],
                &mut qu_all[k * m..(k + 1) * m],
            );
            lq.stage_linear(params.r(k), params.ub(k), qxk, quk);
            if let Some(h) = gain {
                // q̂ₓ = qₓ + Hᵀqᵤ.
                mat_tr_vec(h, quk, qxk, true);
            }
        }
        lq.terminal_linear(params.r(nh), &params.offset_x, &mut qx_all[nh * n..]);
        let q = qp.q_mut();
        // μ_{N−1} = Pₓ x̃_N + pₓ.
        mat_vec(&lq.px, &free[nh * n..], mu, false);
        for i in 0..n {
            mu[i] += qx_all[nh * n + i];
        }
        // 2f_j per step into `per_step`, then summed into the blocks of w.
        for j in (0..nh).rev() {
            let qj = &mut per_step[j * m..(j + 1) * m];
            mat_tr_vec(b, mu, qj, false);
            mat_tr_vec(s_hat, &free[j * n..(j + 1) * n], qj, true);
            for i in 0..m {
                qj[i] = 2.0 * (qj[i] + qu_all[j * m + i]);
            }
            if j > 0 {
                mat_tr_vec(a, mu, tmp, false);
                mat_vec(qx_hat, &free[j * n..(j + 1) * n], mu, false);
                for i in 0..n {
                    mu[i] += qx_all[j * n + i] + tmp[i];
                }
            }
        }
        blocking.sum_into_blocks(per_step, q);
        for k in 1..=nh {
            let off = soft.first_col(k);
            for (jj, w) in slack_w.iter().enumerate() {
                q[off + jj] = w.l1;
            }
        }
        let mut cst = 0.0;
        for k in 0..nh {
            let xk = &free[k * n..(k + 1) * n];
            cst += if gain.is_some() {
                lq.stage_value(xk, &free_u[k * m..(k + 1) * m], params.r(k), params.ub(k))
            } else {
                lq.stage_value_at_zero_input(xk, params.r(k), params.ub(k))
            };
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
        self.sk.update_x0(x0, &mut *self.work)
    }
    fn update_step(
        &mut self,
        x0: &[f64],
        u_prev: &[f64],
        refs: &[f64],
        urefs: &[f64],
    ) -> Result<(), MpcError> {
        self.sk
            .update_step(x0, u_prev, refs, urefs, None, &mut *self.work)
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
            .update_step(x0, u_prev, refs, urefs, Some((e, f)), &mut *self.work)
    }
    fn update_u_prev(&mut self, u_prev: &[f64]) -> Result<(), MpcError> {
        self.sk.update_u_prev(u_prev, &mut *self.work)
    }
    fn update_offsets(&mut self, e: &[f64], f: &[f64]) -> Result<(), MpcError> {
        self.sk.update_offsets(e, f, &mut *self.work)
    }
    fn offsets(&self) -> (&[f64], &[f64]) {
        (&self.sk.params.offset_x, &self.sk.params.offset_y)
    }
    fn set_reference(&mut self, k: usize, r: &[f64]) -> Result<(), MpcError> {
        self.sk.set_reference(k, r, &mut *self.work)
    }
    fn set_u_reference(&mut self, k: usize, u: &[f64]) -> Result<(), MpcError> {
        self.sk.set_u_reference(k, u, &mut *self.work)
    }
    fn set_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError> {
        self.sk.set_references_with(fill, &mut *self.work)
    }
    fn set_u_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError> {
        self.sk.set_u_references_with(fill, &mut *self.work)
    }
    fn row_blocks(&self) -> &[(usize, usize, usize)] {
        &self.sk.row_blocks
    }
    fn inputs(&self, z: &[f64]) -> Result<Vec<DVector<f64>>, MpcError> {
        check_len("z", z.len(), self.sk.qp.n())?;
        let (m, nh) = (self.sk.params.m, self.sk.params.horizon);
        let mut flat = vec![0.0; nh * m];
        let n = self.sk.params.n;
        let w = &self.work;
        recover_inputs(
            w.gain.as_ref(),
            &w.a_hat,
            &self.sk.model.b,
            &self.sk.params.offset_x,
            &self.sk.params.x0,
            z,
            &self.sk.blocking,
            &mut flat,
            (&mut vec![0.0; n], &mut vec![0.0; n]),
        );
        Ok(flat
            .chunks_exact(m.max(1))
            .take(nh)
            .map(DVector::from_column_slice)
            .collect())
    }
    fn inputs_into(&mut self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        check_len("z", z.len(), self.sk.qp.n())?;
        check_len(
            "inputs",
            out.len(),
            self.sk.params.horizon * self.sk.params.m,
        )?;
        self.recover_inputs(z, out);
        Ok(())
    }
    fn first_input_into(&self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        check_len("z", z.len(), self.sk.qp.n())?;
        let m = self.sk.params.m;
        check_len("first input", out.len(), m)?;
        match &self.work.gain {
            None => out.copy_from_slice(&z[..m]),
            Some(h) => {
                mat_vec(h, &self.sk.params.x0, out, false);
                for i in 0..m {
                    out[i] += z[i];
                }
            }
        }
        Ok(())
    }
    fn states(&self, z: &[f64]) -> Result<Vec<DVector<f64>>, MpcError> {
        check_len("z", z.len(), self.sk.qp.n())?;
        let (m, nh) = (self.sk.params.m, self.sk.params.horizon);
        // The prediction itself: x_{k+1} = Â x_k + B v_k + e (stable when
        // pre-stabilized).
        let e = DVector::from_column_slice(&self.sk.params.offset_x);
        let mut x = Vec::with_capacity(nh + 1);
        x.push(DVector::from_column_slice(&self.sk.params.x0));
        for k in 0..nh {
            let col = self.sk.blocking.col(k, 0);
            let vk = DVector::from_column_slice(&z[col..col + m]);
            let next = &self.work.a_hat * &x[k] + &self.sk.model.b * vk + &e;
            x.push(next);
        }
        Ok(x)
    }
    fn lift(&self, u: &[DVector<f64>]) -> Result<Vec<f64>, MpcError> {
        let x = self.sk.rollout(u)?;
        let mut z = self.sk.lift_with(u, &x, None)?;
        if let Some(h) = &self.work.gain {
            // v_k = u_k − H x_k.
            let m = self.sk.params.m;
            for (k, xk) in x.iter().take(u.len()).enumerate() {
                let hx = h * xk;
                for i in 0..m {
                    z[k * m + i] -= hx[i];
                }
            }
        }
        Ok(z)
    }
    fn shift(&self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        check_len("z", z.len(), self.sk.qp.n())?;
        check_len("shift output", out.len(), z.len())?;
        let nh = self.sk.params.horizon;
        let nu = self.sk.n_block_inputs();
        let soft = &self.sk.soft;
        self.sk.blocking.shift(&z[..nu], &mut out[..nu]);
        shift_blocks(z, out, &[(soft.offset, soft.per_step(), nh)])
    }
}
