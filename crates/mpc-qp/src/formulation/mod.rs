//! The two QP formulations of an MPC problem and the interface they share.
//!
//! Both [`sparse::SparseQp`] and [`condensed::CondensedQp`]
//! produce a [`qp_backends::Qp`] (`½zᵀPz + qᵀz + c` s.t. `l ≤ Az ≤ u`) whose
//! objective is the cost J of formats.md exactly: no factor ½ is lost (P and
//! q carry a factor 2), and c holds the constant part, so that
//! `qp.objective(z) == problem.cost(inputs(z))` at every z whose states
//! follow the dynamics and whose slacks sit at their optimal values
//! (`s = max(0, lo − v, v − hi)`), which is what [`MpcFormulation::lift`]
//! builds.
//!
//! Both start z with the inputs u_0..u_{N−1} (so `u_0 = z[0..m]`), or with
//! move blocking (`move_blocking`) the block inputs w_0..w_{k−1}, u_j = w_{β(j)}
//! (still `u_0 = z[0..m]`); the sparse one continues with x_1..x_N, both end
//! with the slacks of the soft constraints, ordered by step k = 1..N, and
//! inside a step the slacks of the state rows (in row order, rows with a
//! finite bound only) before those of the output rows. With move blocking
//! every term and row in u reads w_{β(j)} for u_j (duplicates summed: the
//! cost stays summed over all N steps), the input bounds are one row per
//! block, and the rate bounds apply between consecutive blocks (the first
//! block against u_prev); inside a block the change is zero.
//!
//! # Where things live
//! * `cost.rs`: the cost in LQ form (the stage and terminal weights both
//!   builders use, the table of Qₓ, S, Rᵤ, qₓ, qᵤ);
//! * `skeleton.rs`: the part both builders embed (QP, parameters, cost,
//!   model, rows, slack layout) and the per-step update path (which
//!   vectors each setter recomputes);
//! * `params.rs`: the per-step parameters and the checks of runtime arguments;
//! * `rows.rs`: the constraint rows, their blocks, the slack layout;
//! * `blocking.rs`: move blocking, the block layout of the inputs;
//! * `dense.rs`: the allocation-free dense kernels;
//! * [`condensed`], [`sparse`]: the two builders.
use nalgebra::DVector;
use qp_backends::{Backend, ProblemForm, Qp};
use serde::{Deserialize, Serialize};

use crate::error::MpcError;
use crate::problem::MpcProblem;

mod blocking;
pub mod budget;
pub mod condensed;
mod cost;
pub(crate) mod dense;
pub(crate) mod params;
pub(crate) mod rows;
mod skeleton;
pub mod sparse;
mod stages;

pub use budget::{BuildOptions, MemoryEstimate, DEFAULT_MAX_MEMORY};
pub use condensed::CondensedQp;
pub(crate) use cost::LqCost;
pub use sparse::SparseQp;

/// Which QP formulation of the MPC problem to build.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Formulation {
    /// States kept as variables, dynamics as equality rows: block-banded P and A.
    Sparse,
    /// States eliminated through the prediction matrices: dense P over the inputs.
    Condensed,
}

impl Formulation {
    /// Both formulations.
    pub const ALL: [Formulation; 2] = [Formulation::Sparse, Formulation::Condensed];

    /// The formulation a backend is designed for: the condensed one for a
    /// backend that prefers the dense form, the sparse one otherwise
    /// ([`qp_backends::Capabilities::preferred_form`]).
    pub fn preferred_for(backend: Backend) -> Formulation {
        match backend.capabilities().preferred_form {
            ProblemForm::Dense => Formulation::Condensed,
            ProblemForm::Sparse => Formulation::Sparse,
        }
    }

    /// The formulation for `backend` on `problem`: [`Formulation::preferred_for`],
    /// except that a move-blocked problem (a block longer than one step)
    /// whose model is unstable over the horizon (ρ(A) > 1 and ρ(A)^N > 10,
    /// the condensed form's test for pre-stabilization) gets the sparse
    /// form. A held input cannot be pre-stabilized, so its condensed
    /// Hessian's conditioning grows like ρ(A)^{2N}: on a plant with an
    /// eigenvalue −1.3, N = 60 in blocks of 39, 12 and 9 steps, every
    /// backend (Clarabel included) returned `solved` on the condensed form
    /// 12–31 % above the optimum that both solve exactly on the sparse one.
    ///
    /// ```
    /// use mpc_qp::{Formulation, MpcProblem};
    /// use qp_backends::Backend;
    /// let doc = |blocks: &str| format!(r#"{{"format": "mpc-problem/1",
    ///     "model": {{"A": [[1.3]], "B": [[1]]}}, "horizon": 20,
    ///     "cost": {{"Q": [[1]], "R": [[1]]}}, "x0": [1]{blocks}}}"#);
    /// let plain = MpcProblem::from_json_str(&doc("")).unwrap();
    /// let blocked = MpcProblem::from_json_str(&doc(r#", "move_blocking": [10, 10]"#)).unwrap();
    /// assert_eq!(Formulation::preferred_for_problem(Backend::ActiveSet, &plain), Formulation::Condensed);
    /// assert_eq!(Formulation::preferred_for_problem(Backend::ActiveSet, &blocked), Formulation::Sparse);
    /// ```
    pub fn preferred_for_problem(backend: Backend, problem: &MpcProblem) -> Formulation {
        let form = Formulation::preferred_for(backend);
        let blocked = problem
            .move_blocking
            .as_ref()
            .is_some_and(|b| b.iter().any(|&len| len > 1));
        if form == Formulation::Condensed && blocked && condensed::unstable_over_horizon(problem) {
            Formulation::Sparse
        } else {
            form
        }
    }

    /// The name used on the command line and in documents.
    pub fn name(self) -> &'static str {
        match self {
            Formulation::Sparse => "sparse",
            Formulation::Condensed => "condensed",
        }
    }
}

impl std::fmt::Display for Formulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What both formulations offer: the QP, the per-step updates and the map
/// from a QP solution back to inputs and states.
///
/// Object safe, so a caller may hold a `Box<dyn MpcFormulation>`; the
/// [`MpcQp`] enum is the usual run-time choice.
pub trait MpcFormulation {
    /// Which formulation this is.
    fn formulation(&self) -> Formulation;

    /// The QP, with the vectors of the current parameters.
    fn qp(&self) -> &Qp;

    /// Horizon N.
    fn horizon(&self) -> usize;

    /// Number of states n.
    fn n_states(&self) -> usize;

    /// Number of inputs m.
    fn n_inputs(&self) -> usize;

    /// The current x₀.
    fn x0(&self) -> &[f64];

    /// The current u_prev.
    fn u_prev(&self) -> &[f64];

    /// The current r_k (k = 0..=N), `None` past N.
    fn reference(&self, k: usize) -> Option<&[f64]>;

    /// The current ū_k (k = 0..N−1), `None` past N−1.
    fn u_reference(&self, k: usize) -> Option<&[f64]>;

    /// Sets the measured state x₀ (length n) and recomputes what depends on it.
    fn update_x0(&mut self, x0: &[f64]) -> Result<(), MpcError>;

    /// Sets the previous input u_prev (length m) and recomputes the rate bounds of step 0.
    fn update_u_prev(&mut self, u_prev: &[f64]) -> Result<(), MpcError>;

    /// Sets the constant offsets of the prediction model, x⁺ = Ax + Bu + e
    /// and y = Cx + Du + f (`e` of length n, `f` of length p): a known or
    /// estimated constant disturbance (the offset-free controller's
    /// B_d d̂ and C_d d̂), zero at build. Recomputes what depends on them
    /// (free response, l, u, q, c); the x̄ of a `"dare"` terminal term
    /// becomes the steady state of the offset model.
    fn update_offsets(&mut self, e: &[f64], f: &[f64]) -> Result<(), MpcError>;

    /// The current offsets (e, f).
    fn offsets(&self) -> (&[f64], &[f64]);

    /// One sample's parameters at once: x₀, u_prev and both reference
    /// windows (flat: r_0..r_N, then ū_0..ū_{N−1}), with one recomputation of
    /// the QP's vectors (the receding-horizon controller's per-step update;
    /// the builders override the default, which calls the setters one by
    /// one). On an error nothing changes.
    fn update_step(
        &mut self,
        x0: &[f64],
        u_prev: &[f64],
        refs: &[f64],
        urefs: &[f64],
    ) -> Result<(), MpcError> {
        let (n, m, nh) = (self.n_states(), self.n_inputs(), self.horizon());
        params::check_vec("x0", x0, n)?;
        params::check_vec("u_prev", u_prev, m)?;
        let rl = refs.len() / (nh + 1);
        params::check_vec("reference", refs, (nh + 1) * rl)?;
        params::check_vec("u_reference", urefs, nh * m)?;
        self.set_references_with(&mut |j, r| r.copy_from_slice(&refs[j * rl..(j + 1) * rl]))?;
        self.set_u_references_with(&mut |j, u| u.copy_from_slice(&urefs[j * m..(j + 1) * m]))?;
        self.update_u_prev(u_prev)?;
        self.update_x0(x0)
    }

    /// As [`MpcFormulation::update_step`], with the model offsets e and f of
    /// [`MpcFormulation::update_offsets`] set in the same recomputation (the
    /// offset-free controller's per-step update). On an error nothing changes.
    fn update_step_with_offsets(
        &mut self,
        x0: &[f64],
        u_prev: &[f64],
        refs: &[f64],
        urefs: &[f64],
        e: &[f64],
        f: &[f64],
    ) -> Result<(), MpcError> {
        params::check_vec("offset_x", e, self.n_states())?;
        params::check_vec("offset_y", f, self.offsets().1.len())?;
        self.update_step(x0, u_prev, refs, urefs)?;
        self.update_offsets(e, f)
    }

    /// Sets r_k (k = 0..=N; length n for state tracking, p for output tracking).
    fn set_reference(&mut self, k: usize, r: &[f64]) -> Result<(), MpcError>;

    /// Sets ū_k (k = 0..N−1, length m).
    fn set_u_reference(&mut self, k: usize, u: &[f64]) -> Result<(), MpcError>;

    /// Sets the whole reference window at once: `fill(k, r_k)` is called for
    /// k = 0..=N with the current r_k, to be overwritten in place; the QP is
    /// recomputed once. When an entry comes back non-finite nothing changes
    /// and an error is returned.
    fn set_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError>;

    /// Sets the whole input-reference window at once (k = 0..N−1), like
    /// [`MpcFormulation::set_references_with`].
    fn set_u_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError>;

    /// The blocks `(offset, rows per step, N)` of constraint rows that move
    /// with the time step, in row order (e.g. dynamics, input and rate rows,
    /// state and output rows, slack rows; the terminal-set rows are one
    /// block of count 1, kept in place), recorded where the rows are
    /// built: the multipliers of a warm start shift block by block.
    fn row_blocks(&self) -> &[(usize, usize, usize)];

    /// The inputs u_0..u_{N−1} of z (z's first N·m entries, except for the
    /// pre-stabilized condensed form, whose z holds v: see
    /// [`condensed`]).
    fn inputs(&self, z: &[f64]) -> Result<Vec<DVector<f64>>, MpcError> {
        params::check_len("z", z.len(), self.qp().n())?;
        let m = self.n_inputs();
        Ok((0..self.horizon())
            .map(|k| DVector::from_column_slice(&z[k * m..(k + 1) * m]))
            .collect())
    }

    /// The states x_0..x_N of z (the condensed formulation rolls them out from x₀).
    fn states(&self, z: &[f64]) -> Result<Vec<DVector<f64>>, MpcError>;

    /// The inputs u_0..u_{N−1} of z into `out` (N·m entries, u_0 first),
    /// allocation-free ([`MpcFormulation::inputs`] without the vectors).
    fn inputs_into(&mut self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        params::check_len("z", z.len(), self.qp().n())?;
        let nm = self.horizon() * self.n_inputs();
        params::check_len("inputs", out.len(), nm)?;
        out.copy_from_slice(&z[..nm]);
        Ok(())
    }

    /// u_0 of z into `out` (length m), allocation-free: the input a
    /// receding-horizon controller applies.
    fn first_input_into(&self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        params::check_len("z", z.len(), self.qp().n())?;
        params::check_len("first input", out.len(), self.n_inputs())?;
        out.copy_from_slice(&z[..self.n_inputs()]);
        Ok(())
    }

    /// The z of inputs u_0..u_{N−1}: states rolled out from x₀ (sparse) and
    /// slacks at their optimal values, so that `qp().objective(&lift(u))`
    /// equals `problem.cost(u)`.
    fn lift(&self, u: &[DVector<f64>]) -> Result<Vec<f64>, MpcError>;

    /// A warm start for the next sample: every block of z (inputs, states,
    /// slacks) moved one step earlier, the last one repeated. `out` has the
    /// length of z; allocation-free.
    fn shift(&self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError>;
}

/// A formulation chosen at run time.
#[derive(Debug, Clone)]
pub enum MpcQp {
    /// The sparse formulation.
    Sparse(SparseQp),
    /// The condensed formulation.
    Condensed(CondensedQp),
}

/// Builds the QP of `problem` in the chosen formulation, within the
/// default memory budget ([`budget`]).
pub fn build(problem: &MpcProblem, formulation: Formulation) -> Result<MpcQp, MpcError> {
    MpcQp::build(problem, formulation)
}

impl MpcQp {
    /// Builds the QP of `problem` in the chosen formulation, within the
    /// default memory budget ([`budget`]).
    pub fn build(problem: &MpcProblem, formulation: Formulation) -> Result<Self, MpcError> {
        Self::build_with(problem, formulation, &BuildOptions::default())
    }

    /// Builds the QP of `problem` in the chosen formulation with `options`
    /// (the memory budget, checked before anything is allocated).
    pub fn build_with(
        problem: &MpcProblem,
        formulation: Formulation,
        options: &BuildOptions,
    ) -> Result<Self, MpcError> {
        Ok(match formulation {
            Formulation::Sparse => MpcQp::Sparse(SparseQp::build_with(problem, options)?),
            Formulation::Condensed => MpcQp::Condensed(CondensedQp::build_with(problem, options)?),
        })
    }

    fn inner(&self) -> &dyn MpcFormulation {
        match self {
            MpcQp::Sparse(s) => s,
            MpcQp::Condensed(c) => c,
        }
    }

    fn inner_mut(&mut self) -> &mut dyn MpcFormulation {
        match self {
            MpcQp::Sparse(s) => s,
            MpcQp::Condensed(c) => c,
        }
    }
}

impl MpcFormulation for MpcQp {
    fn formulation(&self) -> Formulation {
        self.inner().formulation()
    }
    fn qp(&self) -> &Qp {
        self.inner().qp()
    }
    fn horizon(&self) -> usize {
        self.inner().horizon()
    }
    fn n_states(&self) -> usize {
        self.inner().n_states()
    }
    fn n_inputs(&self) -> usize {
        self.inner().n_inputs()
    }
    fn x0(&self) -> &[f64] {
        self.inner().x0()
    }
    fn u_prev(&self) -> &[f64] {
        self.inner().u_prev()
    }
    fn reference(&self, k: usize) -> Option<&[f64]> {
        self.inner().reference(k)
    }
    fn u_reference(&self, k: usize) -> Option<&[f64]> {
        self.inner().u_reference(k)
    }
    fn update_x0(&mut self, x0: &[f64]) -> Result<(), MpcError> {
        self.inner_mut().update_x0(x0)
    }
    fn update_u_prev(&mut self, u_prev: &[f64]) -> Result<(), MpcError> {
        self.inner_mut().update_u_prev(u_prev)
    }
    fn update_offsets(&mut self, e: &[f64], f: &[f64]) -> Result<(), MpcError> {
        self.inner_mut().update_offsets(e, f)
    }
    fn offsets(&self) -> (&[f64], &[f64]) {
        self.inner().offsets()
    }
    fn set_reference(&mut self, k: usize, r: &[f64]) -> Result<(), MpcError> {
        self.inner_mut().set_reference(k, r)
    }
    fn set_u_reference(&mut self, k: usize, u: &[f64]) -> Result<(), MpcError> {
        self.inner_mut().set_u_reference(k, u)
    }
    fn set_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError> {
        self.inner_mut().set_references_with(fill)
    }
    fn set_u_references_with(
        &mut self,
        fill: &mut dyn FnMut(usize, &mut [f64]),
    ) -> Result<(), MpcError> {
        self.inner_mut().set_u_references_with(fill)
    }
    fn inputs(&self, z: &[f64]) -> Result<Vec<DVector<f64>>, MpcError> {
        self.inner().inputs(z)
    }
    fn states(&self, z: &[f64]) -> Result<Vec<DVector<f64>>, MpcError> {
        self.inner().states(z)
    }
    fn inputs_into(&mut self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        self.inner_mut().inputs_into(z, out)
    }
    fn update_step(
        &mut self,
        x0: &[f64],
        u_prev: &[f64],
        refs: &[f64],
        urefs: &[f64],
    ) -> Result<(), MpcError> {
        self.inner_mut().update_step(x0, u_prev, refs, urefs)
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
        self.inner_mut()
            .update_step_with_offsets(x0, u_prev, refs, urefs, e, f)
    }
    fn first_input_into(&self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        self.inner().first_input_into(z, out)
    }
    fn row_blocks(&self) -> &[(usize, usize, usize)] {
        self.inner().row_blocks()
    }
    fn lift(&self, u: &[DVector<f64>]) -> Result<Vec<f64>, MpcError> {
        self.inner().lift(u)
    }
    fn shift(&self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        self.inner().shift(z, out)
    }
}
