//! Offset-free tracking: a constant disturbance in the model, estimated by a
//! steady-state Kalman filter, and the MPC problem posed around the steady
//! state the estimate asks for (Pannocchia & Rawlings 2003; Maeder,
//! Borrelli & Morari 2009).
//!
//! # The disturbance model ([`AugmentedModel`])
//! A constant disturbance d (d⁺ = d) enters the model as
//!
//! * **output** ([`Disturbance::Output`], d of length p): y = Cx + Du + d;
//! * **input** ([`Disturbance::Input`], d of length m): x⁺ = Ax + Bu + Bd;
//!
//! i.e. x⁺ = Ax + Bu + B_d d, y = Cx + Du + C_d d with (B_d, C_d) = (0, I) or
//! (B, 0). On ξ = (x, d): ξ⁺ = A_a ξ + B_a u, y = C_a ξ + D u with
//! A_a = [[A, B_d], [0, I]], B_a = [B; 0], C_a = [C, C_d]. The pair (C_a, A_a)
//! must be detectable ([`AugmentedModel::check_detectable`]: the PBH test on
//! every mode |λ| ≥ 1): for an output disturbance A must have no eigenvalue
//! at 1, for an input disturbance [[A − I, B], [C, D]] must have full column
//! rank n + m (no more inputs than outputs, no transmission zero at 1).
//!
//! # The estimator ([`OffsetFreeDesign`])
//! The steady-state Kalman filter of the augmented model with process noise
//! covariance W = diag(`process_noise`) on ξ and measurement noise covariance
//! V = diag(`measurement_noise`): the prior covariance P solves the DARE of the
//! dual problem, P = A_a P A_aᵀ + W − A_a P C_aᵀ(C_a P C_aᵀ + V)⁻¹ C_a P A_aᵀ
//! ([`crate::dare::solve_dare`] on (A_aᵀ, C_aᵀ, W, V)), and the filter gain is
//! L = P C_aᵀ(C_a P C_aᵀ + V)⁻¹. Defaults ([`OffsetFree::new`]): W = 1·I,
//! V = 10⁻²·I, in the units of the model's states, disturbances and outputs
//! (scale them with the model: W relative to the size of one sample's state
//! change, V to the sensors' noise).
//!
//! At sample k the controller is given the output measured before u_k is
//! applied, y_k = C x_k + D u_{k−1} + C_d d (u_{−1} = the problem's u_prev):
//!
//! ```text
//! ξ⁻_k = A_a ξ̂_{k−1} + B_a u_{k−1}    (ξ⁻_0 = (x0, 0): the problem's x0, no disturbance)
//! ξ̂_k  = ξ⁻_k + L (y_k − C_a ξ⁻_k − D u_{k−1})
//! ```
//!
//! # The target and the MPC problem
//! The steady state (x_s, u_s) for a reference r and the estimate d̂ is the
//! engine's minimum-norm steady-state solve
//! ([`MpcProblem::steady_state_pinv`]) of (A − I)x_s + B u_s = −B_d d̂,
//! C x_s + D u_s = r − C_d d̂. Each step poses the problem around it: x₀ = x̂,
//! the model offsets e = B_d d̂ and f = C_d d̂
//! ([`MpcFormulation::update_offsets`]: the prediction model is the augmented
//! one, the output bounds hold for y = Cx + Du + C_d d̂), and the input
//! reference ū_{k+j} = u_s for r_{k+j}; a `"dare"` terminal term then weighs
//! x_N − x_s. Whenever the closed loop settles with no bound active and the
//! target exact, y = r: the estimator's fixed point makes the model output
//! equal the measured one, and the MPC's equals the target's.
//!
//! Offset-free tracking needs output tracking (`cost.track = "output"`), and
//! the input reference is the target (a `u_reference` is refused). A problem
//! solved once (`solve`, [`crate::build`]) takes d̂ = 0: x₀ = x0, no offsets,
//! ū_k = u_s of r_k ([`MpcProblem::u_reference_at`]).
//!
//! ```
//! use mpc_qp::{Controller, Formulation, MpcProblem};
//! use qp_backends::{Backend, CommonSettings};
//! let problem = MpcProblem::from_json_str(r#"{
//!   "format": "mpc-problem/1",
//!   "model": {"A": [[0.9]], "B": [[0.5]], "C": [[1]]},
//!   "horizon": 10,
//!   "cost": {"track": "output", "Q": [[1]], "R": [[0.1]], "P": "dare"},
//!   "x0": [0], "reference": [[1]],
//!   "offset_free": {"disturbance": "input"}
//! }"#)?;
//! let mut ctrl = Controller::offset_free(&problem, Formulation::Condensed, Backend::Clarabel,
//!                                        &CommonSettings::default())?;
//! // The plant's gain is 20 % lower than the model's, and 0.3 is added to its input.
//! let mut x = 0.0;
//! for _ in 0..100 {
//!     let u = ctrl.step(&[x])?[0]; // y = x, measured before u is applied
//!     x = 0.9 * x + 0.4 * (u + 0.3);
//! }
//! assert!((x - 1.0).abs() < 1e-6, "y = {x}");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use nalgebra::{DMatrix, DVector};
use qp_backends::Qp;

use crate::dare::{fmt_complex, solve_dare, unreachable_mode, DareError, UnreachableMode};
use crate::error::MpcError;
use crate::formulation::dense::mat_vec;
use crate::formulation::params::check_len;
use crate::formulation::{MpcFormulation, MpcQp};
use crate::model::Model;
use crate::problem::{MpcProblem, Tracking};

/// Where the constant disturbance enters the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Disturbance {
    /// y = Cx + Du + d, d of length p.
    Output,
    /// x⁺ = Ax + Bu + Bd, d of length m.
    Input,
}

impl Disturbance {
    /// `output` or `input`, as in the file.
    pub fn name(self) -> &'static str {
        match self {
            Disturbance::Output => "output",
            Disturbance::Input => "input",
        }
    }

    /// The length n_d of d for `model`: p (output) or m (input).
    pub fn len(self, model: &Model) -> usize {
        match self {
            Disturbance::Output => model.p(),
            Disturbance::Input => model.m(),
        }
    }
}

/// The `offset_free` key of a problem: the disturbance model and the noise
/// covariances of its Kalman filter (both diagonal).
#[derive(Debug, Clone, PartialEq)]
pub struct OffsetFree {
    /// Where d enters.
    pub disturbance: Disturbance,
    /// The diagonal of W, the process-noise covariance on ξ = (x, d):
    /// n + n_d entries, finite, ≥ 0.
    pub process_noise: DVector<f64>,
    /// The diagonal of V, the measurement-noise covariance: p entries, finite, > 0.
    pub measurement_noise: DVector<f64>,
}

impl OffsetFree {
    /// The default process-noise variance (W = 1·I).
    pub const DEFAULT_PROCESS_NOISE: f64 = 1.0;
    /// The default measurement-noise variance (V = 10⁻²·I).
    pub const DEFAULT_MEASUREMENT_NOISE: f64 = 1e-2;

    /// The default noise covariances for `model` (which needs C).
    pub fn new(disturbance: Disturbance, model: &Model) -> Self {
        let nx = model.n() + disturbance.len(model);
        Self {
            disturbance,
            process_noise: DVector::from_element(nx, Self::DEFAULT_PROCESS_NOISE),
            measurement_noise: DVector::from_element(model.p(), Self::DEFAULT_MEASUREMENT_NOISE),
        }
    }
}

/// The model with the disturbance as n_d more states (see the [module docs](self)).
#[derive(Debug, Clone, PartialEq)]
pub struct AugmentedModel {
    /// Where d enters.
    pub disturbance: Disturbance,
    /// A_a = [[A, B_d], [0, I]].
    pub a: DMatrix<f64>,
    /// B_a = [B; 0].
    pub b: DMatrix<f64>,
    /// C_a = [C, C_d].
    pub c: DMatrix<f64>,
    /// D (zero when the model has none).
    pub d: DMatrix<f64>,
    /// B_d (n×n_d).
    pub bd: DMatrix<f64>,
    /// C_d (p×n_d).
    pub cd: DMatrix<f64>,
}

impl AugmentedModel {
    /// The augmented model of `model` (which needs C; the error names `model.C`).
    pub fn new(model: &Model, disturbance: Disturbance) -> Result<Self, MpcError> {
        let c = model.c_or_err("offset_free")?;
        let (n, m, p) = (model.n(), model.m(), model.p());
        let nd = disturbance.len(model);
        let (bd, cd) = match disturbance {
            Disturbance::Output => (DMatrix::zeros(n, nd), DMatrix::identity(p, nd)),
            Disturbance::Input => (model.b.clone(), DMatrix::zeros(p, nd)),
        };
        let mut a = DMatrix::identity(n + nd, n + nd);
        a.view_mut((0, 0), (n, n)).copy_from(&model.a);
        a.view_mut((0, n), (n, nd)).copy_from(&bd);
        let mut b = DMatrix::zeros(n + nd, m);
        b.view_mut((0, 0), (n, m)).copy_from(&model.b);
        let mut ca = DMatrix::zeros(p, n + nd);
        ca.view_mut((0, 0), (p, n)).copy_from(c);
        ca.view_mut((0, n), (p, nd)).copy_from(&cd);
        Ok(Self {
            disturbance,
            a,
            b,
            c: ca,
            d: model.d_or_zero(),
            bd,
            cd,
        })
    }

    /// Number of states n of the plain model.
    pub fn n(&self) -> usize {
        self.bd.nrows()
    }

    /// Length n_d of d.
    pub fn nd(&self) -> usize {
        self.bd.ncols()
    }

    /// (C_a, A_a) is detectable: no mode |λ| ≥ 1 unobservable from y (PBH,
    /// the tolerance of [`crate::dare`]). The error names
    /// `offset_free.disturbance` and says which mode, and whether it is a
    /// mode of the plain model (C, A) or one the disturbance adds.
    pub fn check_detectable(&self) -> Result<(), MpcError> {
        let (n, nd) = (self.n(), self.nd());
        let kind = self.disturbance.name();
        let err = |reason: String| MpcError::Invalid {
            key: "offset_free.disturbance".into(),
            reason,
        };
        let pbh = |a: &DMatrix<f64>, c: &DMatrix<f64>| {
            unreachable_mode(&a.transpose(), &c.transpose()).map_err(|e| err(e.to_string()))
        };
        let describe = |m: UnreachableMode| {
            format!(
                "the mode λ = {} (|λ| = {:.6}) is not observable from y: the smallest singular \
                 value of [A − λI; C] is {:.3e} (tolerance {:.3e})",
                fmt_complex(m.lambda),
                m.lambda.norm(),
                m.sigma_min,
                m.tolerance
            )
        };
        let a = self.a.view((0, 0), (n, n)).into_owned();
        let c = self.c.view((0, 0), (self.c.nrows(), n)).into_owned();
        if let Some(mode) = pbh(&a, &c)? {
            return Err(err(format!(
                "(C, A) is not detectable, with or without a disturbance: {}",
                describe(mode)
            )));
        }
        if let Some(mode) = pbh(&self.a, &self.c)? {
            let hint = match self.disturbance {
                Disturbance::Output => {
                    "an output disturbance cannot be told from a state at an eigenvalue 1 of A \
                     (an integrating plant); take an input disturbance"
                }
                Disturbance::Input => {
                    "an input disturbance needs [[A − I, B], [C, D]] of full column rank n + m: \
                     no more inputs than outputs and no transmission zero at 1"
                }
            };
            return Err(err(format!(
                "the model with an {kind} disturbance (n_d = {nd}) is not detectable: {}; {hint}",
                describe(mode)
            )));
        }
        Ok(())
    }
}

/// Everything offset-free tracking derives from a problem: the augmented
/// model, the steady-state Kalman filter and the maps of the target.
#[derive(Debug, Clone, PartialEq)]
pub struct OffsetFreeDesign {
    /// The augmented model.
    pub model: AugmentedModel,
    /// The steady-state prior covariance P of ξ ((n + n_d)², the DARE of the dual problem).
    pub covariance: DMatrix<f64>,
    /// The filter gain L = P C_aᵀ(C_a P C_aᵀ + V)⁻¹ ((n + n_d)×p).
    pub gain: DMatrix<f64>,
    /// (x_s, u_s) = `target_r`·r + `target_d`·d̂: (n + m)×p.
    pub target_r: DMatrix<f64>,
    /// (n + m)×n_d.
    pub target_d: DMatrix<f64>,
}

impl OffsetFreeDesign {
    /// The design for `problem` and its `offset_free` key `spec`.
    ///
    /// Errors (naming the key): output tracking is required (`offset_free`),
    /// the noise diagonals must have n + n_d and p entries, finite, the
    /// process ones ≥ 0 and the measurement ones positive
    /// (`offset_free.process_noise`, `offset_free.measurement_noise`),
    /// the augmented model must be detectable (`offset_free.disturbance`),
    /// and the filter's DARE must have a stabilizing solution
    /// (`offset_free.process_noise`: a disturbance mode without process noise).
    pub fn new(problem: &MpcProblem, spec: &OffsetFree) -> Result<Self, MpcError> {
        if problem.track != Tracking::Output {
            return Err(MpcError::Invalid {
                key: "offset_free".into(),
                reason: "needs cost.track = \"output\": offset-free tracking removes the offset \
                         of the tracked outputs y"
                    .into(),
            });
        }
        let model = AugmentedModel::new(&problem.model, spec.disturbance)?;
        let (n, nd, p) = (model.n(), model.nd(), problem.p());
        check_diag(
            &spec.process_noise,
            "offset_free.process_noise",
            n + nd,
            "n + n_d",
            false,
        )?;
        check_diag(
            &spec.measurement_noise,
            "offset_free.measurement_noise",
            p,
            "p",
            true,
        )?;
        model.check_detectable()?;

        let w = DMatrix::from_diagonal(&spec.process_noise);
        let v = DMatrix::from_diagonal(&spec.measurement_noise);
        let sol =
            solve_dare(&model.a.transpose(), &model.c.transpose(), &w, &v, None).map_err(|e| {
                let reason = match e {
                    DareError::NoStabilizingSolution(why) => why,
                    other => other.to_string(),
                };
                MpcError::Invalid {
                    key: "offset_free.process_noise".into(),
                    reason: format!(
                        "no steady-state Kalman filter (the DARE of the dual problem): {reason}; \
                         every disturbance needs process noise > 0"
                    ),
                }
            })?;
        let pcov = sol.p;
        let s = &model.c * &pcov * model.c.transpose() + &v;
        let s = (&s + s.transpose()) * 0.5;
        let cp = &model.c * &pcov;
        let lt = s
            .cholesky()
            .map(|ch| ch.solve(&cp))
            .ok_or_else(|| MpcError::Invalid {
                key: "offset_free.measurement_noise".into(),
                reason: "C_a P C_aᵀ + V is not positive definite".into(),
            })?;
        let gain = lt.transpose();

        let pinv = problem.steady_state_pinv();
        let target_r = pinv.columns(n, p).into_owned();
        let target_d = -(pinv.columns(0, n) * &model.bd) - &target_r * &model.cd;
        Ok(Self {
            model,
            covariance: pcov,
            gain,
            target_r,
            target_d,
        })
    }
}

fn check_diag(
    v: &DVector<f64>,
    key: &str,
    len: usize,
    sym: &str,
    positive: bool,
) -> Result<(), MpcError> {
    if v.len() != len {
        return Err(MpcError::Shape {
            key: key.into(),
            expected: format!("a number or {{\"diag\": [...]}} of {len} entries ({sym})"),
            got: format!("a diagonal of {} entries", v.len()),
        });
    }
    for (i, &x) in v.iter().enumerate() {
        let ok = x.is_finite() && if positive { x > 0.0 } else { x >= 0.0 };
        if !ok {
            return Err(MpcError::Invalid {
                key: format!("{key}[{i}]"),
                reason: format!(
                    "expected a finite variance {}, got {x}",
                    if positive { "> 0" } else { "≥ 0" }
                ),
            });
        }
    }
    Ok(())
}

/// The QP an offset-free [`crate::Controller`] drives
/// ([`crate::OffsetFreeController`]): a formulation, the estimator and the
/// target, every buffer made at construction.
#[derive(Debug, Clone)]
pub struct OffsetFreeQp {
    qp: MpcQp,
    design: OffsetFreeDesign,
    /// ξ̂ of the last step (or ξ⁻_0 before the first).
    xi: Vec<f64>,
    /// ξ⁻_0 = (x0, 0).
    xi_initial: Vec<f64>,
    /// Whether a step has corrected ξ̂ (the next one predicts first).
    started: bool,
    /// Scratch: the candidate ξ̂ and the prior.
    next: Vec<f64>,
    prior: Vec<f64>,
    innov: Vec<f64>,
    /// e = B_d d̂, f = C_d d̂.
    e: Vec<f64>,
    f: Vec<f64>,
    /// ū_k..ū_{k+N−1} = u_s of r_{k+j}.
    ubar: Vec<f64>,
    /// (x_s, u_s) of r_k.
    target: Vec<f64>,
    /// Scratch of length n + m.
    target_j: Vec<f64>,
}

impl OffsetFreeQp {
    /// The formulation of `problem` (which must have `offset_free`) and its design.
    pub fn new(problem: &MpcProblem, formulation: crate::Formulation) -> Result<Self, MpcError> {
        let spec = problem
            .offset_free
            .as_ref()
            .ok_or_else(|| MpcError::Missing {
                key: "offset_free (the offset-free controller needs the disturbance model)".into(),
            })?;
        let qp = MpcQp::build(problem, formulation)?;
        let design = OffsetFreeDesign::new(problem, spec)?;
        let (n, m, p, nh) = (problem.n(), problem.m(), problem.p(), problem.horizon);
        let nx = n + design.model.nd();
        let mut xi_initial = vec![0.0; nx];
        xi_initial[..n].copy_from_slice(problem.x0.as_slice());
        let mut out = Self {
            qp,
            design,
            xi: xi_initial.clone(),
            xi_initial,
            started: false,
            next: vec![0.0; nx],
            prior: vec![0.0; nx],
            innov: vec![0.0; p],
            e: vec![0.0; n],
            f: vec![0.0; p],
            ubar: vec![0.0; nh * m],
            target: vec![0.0; n + m],
            target_j: vec![0.0; n + m],
        };
        out.compute_target();
        Ok(out)
    }

    /// The formulation, with the parameters of the last step.
    pub fn formulation(&self) -> &MpcQp {
        &self.qp
    }

    /// The design (augmented model, Kalman gain, target maps).
    pub fn design(&self) -> &OffsetFreeDesign {
        &self.design
    }

    /// x̂ of the last step (the problem's x0 before the first).
    pub fn state_estimate(&self) -> &[f64] {
        &self.xi[..self.design.model.n()]
    }

    /// d̂ of the last step (zero before the first).
    pub fn disturbance_estimate(&self) -> &[f64] {
        &self.xi[self.design.model.n()..]
    }

    /// The target (x_s, u_s) of the last step for its reference r_k.
    pub fn target(&self) -> (&[f64], &[f64]) {
        self.target.split_at(self.design.model.n())
    }

    /// Back to ξ⁻_0 = (x0, 0) for the next step.
    pub fn restart(&mut self) {
        self.xi.copy_from_slice(&self.xi_initial);
        self.started = false;
        self.compute_target();
    }

    /// The target of r_k with the current d̂ into `target`.
    fn compute_target(&mut self) {
        let n = self.design.model.n();
        if let Some(r) = self.qp.reference(0) {
            mat_vec(&self.design.target_r, r, &mut self.target, false);
            mat_vec(&self.design.target_d, &self.xi[n..], &mut self.target, true);
        }
    }

    /// One estimator step and the QP around its target (see the module
    /// docs), with the sample's reference window `refs` (r_k..r_{k+N},
    /// flat), in one recomputation of the QP; nothing changes when a result
    /// would not be finite.
    fn load(&mut self, y: &[f64], u_prev: &[f64], refs: &[f64]) -> Result<(), MpcError> {
        let Self {
            qp,
            design,
            xi,
            started,
            next,
            prior,
            innov,
            e,
            f,
            ubar,
            target_j,
            ..
        } = self;
        let model = &design.model;
        let n = model.n();
        let m = model.b.ncols();
        let p = model.c.nrows();
        let nh = qp.horizon();
        check_len("reference window", refs.len(), (nh + 1) * p)?;
        if *started {
            mat_vec(&model.a, xi, prior, false);
            mat_vec(&model.b, u_prev, prior, true);
        } else {
            prior.copy_from_slice(xi);
        }
        mat_vec(&model.c, prior, innov, false);
        mat_vec(&model.d, u_prev, innov, true);
        for (v, yi) in innov.iter_mut().zip(y) {
            *v = yi - *v;
        }
        next.copy_from_slice(prior);
        mat_vec(&design.gain, innov, next, true);
        let d_hat = &next[n..];
        mat_vec(&model.bd, d_hat, e, false);
        mat_vec(&model.cd, d_hat, f, false);
        for j in 0..nh {
            mat_vec(&design.target_r, &refs[j * p..(j + 1) * p], target_j, false);
            mat_vec(&design.target_d, d_hat, target_j, true);
            ubar[j * m..(j + 1) * m].copy_from_slice(&target_j[n..]);
        }
        if let Some(index) = next
            .iter()
            .chain(e.iter())
            .chain(f.iter())
            .chain(ubar.iter())
            .position(|v| !v.is_finite())
        {
            return Err(MpcError::NonFinite {
                what: "offset-free estimate (from the measured y)",
                index,
            });
        }
        qp.update_step_with_offsets(&next[..n], u_prev, refs, ubar, e, f)?;
        std::mem::swap(xi, next);
        *started = true;
        self.compute_target();
        Ok(())
    }
}

impl crate::controller::ControlledQp for OffsetFreeQp {
    fn kind(&self) -> &'static str {
        self.qp.formulation().name()
    }
    fn current_qp(&self) -> &Qp {
        self.qp.qp()
    }
    /// The estimator step with y = y_k and u_prev = u_{k−1}, then the QP
    /// around the target (x̂, the offsets, the reference window, ū = u_s);
    /// `urefs` is not used: the input reference is the target's.
    fn load_step(
        &mut self,
        y: &[f64],
        u_prev: &[f64],
        refs: &[f64],
        _urefs: &[f64],
    ) -> Result<(), MpcError> {
        self.load(y, u_prev, refs)
    }
    fn reference_at(&self, j: usize) -> Option<&[f64]> {
        self.qp.reference(j)
    }
    fn u_reference_at(&self, j: usize) -> Option<&[f64]> {
        self.qp.u_reference(j)
    }
    fn takes_u_reference(&self) -> bool {
        false
    }
    fn shift_solution(&self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        self.qp.shift(z, out)
    }
    fn plan_inputs(&mut self, z: &[f64], out: &mut [f64]) -> Result<(), MpcError> {
        self.qp.inputs_into(z, out)
    }
    fn restart(&mut self) {
        OffsetFreeQp::restart(self);
    }
}
