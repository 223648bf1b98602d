//! The skeleton both builders embed: the QP, the per-step parameters, the
//! LQ cost, the model, the constraint rows and their blocks, the soft
//! layout and the family bounds, with the whole per-step update path.
//!
//! # Per-step updates
//! The matrices P and A never change after the build. The parameters x₀,
//! u_prev, r_0..r_N and ū_0..ū_{N−1} are stored in buffers made at build;
//! every setter below validates its argument (length, finiteness, index),
//! stores it and recomputes, in place, the vectors that depend on it:
//!
//! | setter | recomputed |
//! | --- | --- |
//! | [`Skeleton::update_x0`] | free response, l and u, q and c |
//! | [`Skeleton::update_u_prev`] | l and u |
//! | [`Skeleton::update_offsets`] | free response, l and u, q and c |
//! | [`Skeleton::update_step`] (all of a sample's parameters) | free response, l and u, q and c, once |
//! | [`Skeleton::set_reference`], [`Skeleton::set_u_reference`] and the window setters | q and c |
//!
//! How each is recomputed is the builder's own [`Refresh`] (see
//! [`super::condensed`] and [`super::sparse`]). The build fills q, c, l, u
//! with the same routines ([`Skeleton::refresh_all`]), so an updated QP
//! equals a freshly built one bitwise. Nothing on the update path allocates.

use nalgebra::{DMatrix, DVector};
use qp_backends::Qp;

use super::blocking::Blocking;
use super::cost::LqCost;
use super::params::{check_inputs, check_len, check_vec, Params};
use super::rows::{BoundRow, FamilyBounds, Rows, SoftLayout};
use crate::error::MpcError;
use crate::model::Model;
use crate::problem::{MpcProblem, SoftWeights};

/// What a builder recomputes, in place, when a parameter changes.
pub(crate) trait Refresh {
    /// The free response from the current x₀ (the builder's own buffers).
    fn free(&mut self, sk: &Skeleton);
    /// l and u of `sk.qp` from the constant bounds, u_prev and the free response.
    fn bounds(&self, sk: &mut Skeleton);
    /// q and c of `sk.qp` from the references and the free response.
    fn cost(&mut self, sk: &mut Skeleton);
}

/// The part of a formulation both builders share.
#[derive(Debug, Clone)]
pub(crate) struct Skeleton {
    /// The QP, with the vectors of the current parameters.
    pub qp: Qp,
    /// The per-step parameters.
    pub params: Params,
    /// The cost in LQ form, with its scratch.
    pub lq: LqCost,
    /// The model (A, B for the rollout).
    pub model: Model,
    /// C (0×n without outputs).
    pub c: DMatrix<f64>,
    /// D (p×m, zero when absent).
    pub d: DMatrix<f64>,
    /// Number of outputs p.
    pub p: usize,
    /// Constant bounds of each constraint row and how they move.
    pub rows: Vec<BoundRow>,
    /// The blocks `(offset, rows per step, N)` of rows that move with the time step.
    pub row_blocks: Vec<(usize, usize, usize)>,
    /// Where the slacks live in z.
    pub soft: SoftLayout,
    /// The slack weights of one step, in z order.
    pub slack_w: Vec<SoftWeights>,
    /// State bounds.
    pub xb: FamilyBounds,
    /// Output bounds.
    pub yb: FamilyBounds,
    /// The block layout of the inputs (one step per block without move blocking).
    pub blocking: Blocking,
    /// Scratch of N·m: the per-step input terms before they are summed into blocks.
    pub per_step: Vec<f64>,
}

impl Skeleton {
    /// The skeleton of `pb` with the builder's QP (P and A final, vectors
    /// still placeholders), cost, rows and slack layout; complete it with
    /// [`Skeleton::refresh_all`].
    pub fn new(
        pb: &MpcProblem,
        qp: Qp,
        lq: LqCost,
        rows: Rows,
        soft: SoftLayout,
        xb: FamilyBounds,
        yb: FamilyBounds,
        blocking: Blocking,
    ) -> Self {
        let (n, m, p) = (pb.n(), pb.m(), pb.p());
        let c = pb.model.c.clone().unwrap_or_else(|| DMatrix::zeros(0, n));
        let d = pb.model.d.clone().unwrap_or_else(|| DMatrix::zeros(p, m));
        let slack_w = soft.weights_per_step();
        Self {
            qp,
            params: Params::new(pb),
            lq,
            model: pb.model.clone(),
            c,
            d,
            p,
            rows: rows.bounds,
            row_blocks: rows.blocks,
            soft,
            slack_w,
            xb,
            yb,
            blocking,
            per_step: vec![0.0; pb.horizon * m],
        }
    }

    /// u_0..u_{N−1} (N·m, flat) of z's block inputs, allocation-free.
    pub fn expand_inputs(&self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        check_len("z", z.len(), self.qp.n())?;
        check_len("inputs", out.len(), self.params.horizon * self.params.m)?;
        self.blocking.expand(z, out);
        Ok(())
    }

    /// Number of input entries in z: k·m (N·m without move blocking).
    pub fn n_block_inputs(&self) -> usize {
        self.blocking.count() * self.params.m
    }

    /// Fills every vector of the QP from the current parameters (the build
    /// and [`Skeleton::update_x0`]).
    pub fn refresh_all(&mut self, k: &mut impl Refresh) {
        k.free(self);
        k.bounds(self);
        k.cost(self);
    }

    /// Sets x₀ and recomputes the free response, l, u, q and c.
    pub fn update_x0(&mut self, x0: &[f64], k: &mut impl Refresh) -> Result<(), MpcError> {
        self.params.set_x0(x0)?;
        self.refresh_all(k);
        Ok(())
    }

    /// Sets the model offsets e, f (x⁺ = Ax + Bu + e, y = Cx + Du + f) and
    /// recomputes the free response, l, u, q and c.
    pub fn update_offsets(
        &mut self,
        e: &[f64],
        f: &[f64],
        k: &mut impl Refresh,
    ) -> Result<(), MpcError> {
        self.params.set_offsets(e, f)?;
        self.refresh_all(k);
        Ok(())
    }

    /// One sample's parameters at once — the reference windows (flat:
    /// r_0..r_N, ū_0..ū_{N−1}), u_prev and x₀, and the model offsets (e, f)
    /// when given — with one recomputation of every vector (the controller's
    /// per-step update). Every argument is checked first: on an error
    /// nothing changes.
    pub fn update_step(
        &mut self,
        x0: &[f64],
        u_prev: &[f64],
        refs: &[f64],
        urefs: &[f64],
        offsets: Option<(&[f64], &[f64])>,
        k: &mut impl Refresh,
    ) -> Result<(), MpcError> {
        let p = &self.params;
        check_vec("x0", x0, p.n)?;
        check_vec("u_prev", u_prev, p.m)?;
        check_vec("reference", refs, (p.horizon + 1) * p.rl)?;
        check_vec("u_reference", urefs, p.horizon * p.m)?;
        if let Some((e, f)) = offsets {
            check_vec("offset_x", e, p.n)?;
            check_vec("offset_y", f, p.offset_y.len())?;
        }
        let (rl, m) = (p.rl, p.m);
        self.params
            .set_references_with(&mut |j, r| r.copy_from_slice(&refs[j * rl..(j + 1) * rl]))?;
        self.params
            .set_u_references_with(&mut |j, u| u.copy_from_slice(&urefs[j * m..(j + 1) * m]))?;
        self.params.set_u_prev(u_prev)?;
        self.params.set_x0(x0)?;
        if let Some((e, f)) = offsets {
            self.params.set_offsets(e, f)?;
        }
        self.refresh_all(k);
        Ok(())
    }

    /// Sets u_prev and recomputes l and u (the rate rows of step 0).
    pub fn update_u_prev(&mut self, u_prev: &[f64], k: &mut impl Refresh) -> Result<(), MpcError> {
        self.params.set_u_prev(u_prev)?;
        k.bounds(self);
        Ok(())
    }

    /// Sets r_k and recomputes q and c.
    pub fn set_reference(
        &mut self,
        step: usize,
        r: &[f64],
        k: &mut impl Refresh,
    ) -> Result<(), MpcError> {
        self.params.set_reference(step, r)?;
        k.cost(self);
        Ok(())
    }

    /// Sets ū_k and recomputes q and c.
    pub fn set_u_reference(
        &mut self,
        step: usize,
        u: &[f64],
        k: &mut impl Refresh,
    ) -> Result<(), MpcError> {
        self.params.set_u_reference(step, u)?;
        k.cost(self);
        Ok(())
    }

    /// Sets the reference window and recomputes q and c once.
    pub fn set_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
        k: &mut impl Refresh,
    ) -> Result<(), MpcError> {
        self.params.set_references_with(fill)?;
        k.cost(self);
        Ok(())
    }

    /// Sets the input-reference window and recomputes q and c once.
    pub fn set_u_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
        k: &mut impl Refresh,
    ) -> Result<(), MpcError> {
        self.params.set_u_references_with(fill)?;
        k.cost(self);
        Ok(())
    }

    /// The states x_0..x_N of inputs `u` from the current x₀ (x⁺ = Ax + Bu + e
    /// with the current offset e), after checking `u`.
    pub fn rollout(&self, u: &[DVector<f64>]) -> Result<Vec<DVector<f64>>, MpcError> {
        check_inputs(u, self.params.horizon, self.params.m)?;
        let mut x = self.model.rollout(&self.params.x0, u);
        let e = DVector::from_column_slice(&self.params.offset_x);
        if e.iter().any(|v| *v != 0.0) {
            for k in 0..u.len() {
                x[k + 1] = &self.model.a * &x[k] + &self.model.b * &u[k] + &e;
            }
        }
        Ok(x)
    }

    /// A z of length n with the inputs `u` in front (one per block: `u` must
    /// be constant within each block), the states `x` (when `states_at` is
    /// the offset of x_1) and the slacks at their optimal values.
    pub fn lift_with(
        &self,
        u: &[DVector<f64>],
        x: &[DVector<f64>],
        states_at: Option<usize>,
    ) -> Result<Vec<f64>, MpcError> {
        self.blocking.check_blocked(u)?;
        let (n, m) = (self.params.n, self.params.m);
        let mut z = vec![0.0; self.qp.n()];
        for (k, uk) in u.iter().enumerate() {
            let col = self.blocking.col(k, 0);
            z[col..col + m].copy_from_slice(uk.as_slice());
        }
        if let Some(off) = states_at {
            for (k, xk) in x.iter().enumerate().skip(1) {
                let at = off + (k - 1) * n;
                z[at..at + n].copy_from_slice(xk.as_slice());
            }
        }
        self.soft.fill_optimal(
            &self.c,
            &self.d,
            &self.params.offset_y,
            &self.xb,
            &self.yb,
            x,
            u,
            &mut z,
        );
        Ok(z)
    }
}
