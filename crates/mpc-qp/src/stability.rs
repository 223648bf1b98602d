//! §4 of the paper: stability of the linear state feedback u = Hx, and what it certifies.
//!
//! For x⁺ = Ax + Bu with the stage cost xᵀQx + 2xᵀSu + uᵀRu (S = 0 for state tracking; for
//! output tracking the state weight is CᵀQC, the input weight R + DᵀQD and the cross weight
//! CᵀQD) and a gain H (m×n; the LQR gain of the DARE or any user gain), [`analyze`] reports:
//!
//! - **`dare_P`, `lqr_gain`**: the stabilizing DARE solution P and H* = −(R + BᵀPB)⁻¹(BᵀPA + Sᵀ)
//!   ([`crate::dare::solve_dare`]). xᵀPx is the optimal infinite-horizon cost of the
//!   *unconstrained* problem. The paper's (35) carries a spurious factor 2; its −I choice in (32)
//!   gives a Lyapunov equation for a fixed gain, not the optimum.
//! - **`closed_loop_eigenvalues`, `spectral_radius`, `stable`**: the eigenvalues λᵢ of
//!   A_cl = A + BH and ρ = maxᵢ|λᵢ|; `stable` is ρ < 1, i.e. xₖ → 0 under u = Hx.
//! - **`lyapunov_K`**: the solution of the discrete Lyapunov equation
//!   A_clᵀKA_cl − K = −(Q + SH + HᵀSᵀ + HᵀRH), so that V(x) = xᵀKx is the cost-to-go of the gain
//!   H. When ρ < 1 it exists, is unique and K ⪰ 0 (K ≻ 0 when Q + SH + HᵀSᵀ + HᵀRH ≻ 0 or the
//!   pair is observable). Conversely (Stein): a K ≻ 0 with a positive definite right-hand side
//!   implies ρ < 1. **`lyapunov_min_eigenvalue`** > 0 is the certificate.
//!   For n ≤ [`KRONECKER_MAX_N`] the equation is solved by the Kronecker system, which also
//!   gives the (unique, not PSD) K of an unstable closed loop; for larger n by doubling, which
//!   converges only for ρ < 1, so an unstable loop then reports `lyapunov_K = null`, meaning
//!   "no positive definite solution" (by Stein's theorem). `null` also means a singular
//!   Kronecker system (λᵢλⱼ = 1 for some pair).
//! - **`lyapunov_residual`**: the largest eigenvalue of the matrix of (29),
//!   A_clᵀKA_cl − K + H̄ᵀRH̄ with H̄ = H + R⁻¹Sᵀ (H̄ = H when S = 0). Completing the square,
//!   Q + SH + HᵀSᵀ + HᵀRH = Q̄ + H̄ᵀRH̄ with Q̄ = Q − SR⁻¹Sᵀ ⪰ 0, so for the K above this matrix is
//!   −Q̄ and the number is −λ_min(Q̄) ≤ 0 up to rounding: (29) ≼ 0 holds. A positive value means
//!   (29) fails for this K.
//! - **`lmi_max_eigenvalue`**: the largest eigenvalue of the *symmetric* block matrix of (31),
//!
//!   ```text
//!   [ −K     A_clᵀ   H̄ᵀ  ]
//!   [ A_cl  −K⁻¹     0   ]
//!   [ H̄      0     −R⁻¹  ]
//!   ```
//!
//!   (the paper prints the off-diagonal blocks untransposed, which is not symmetric; this is
//!   the symmetric form). Its Schur complement with respect to the negative definite lower
//!   block diag(−K⁻¹, −R⁻¹) is exactly the matrix of (29), so ≤ 0 means the LMI holds; it is
//!   `null` when K is singular. Joint synthesis of (H, K) by this LMI needs the change of
//!   variables Y = K⁻¹, L = HY to be convex; here it is only *checked* for a given H.
//! - **`mpc_gain_matches_lqr`**: max |H₀ − H*| over the entries, where H₀ is the first-step gain
//!   of the finite-horizon Riccati recursion over the problem's horizon N with terminal weight
//!   P (K_N = P, S_k = R + BᵀK_{k+1}B, H_k = −S_k⁻¹(BᵀK_{k+1}A + Sᵀ)). ≈ 0 shows that MPC with
//!   terminal weight P = DARE and no active constraints applies the LQR law.
//!
//! # What these numbers do not certify
//!
//! They are statements about the *unconstrained linear* loop u = Hx. With input, rate or state
//! constraints, the MPC law is piecewise affine and equals Hx only where no constraint is
//! active; far from the origin the QP may be infeasible, or the active-set assumptions behind
//! the Riccati law fail, and neither ρ < 1 nor K ≻ 0 then says anything about the closed loop.
//! Recursive feasibility and stability of constrained MPC need a terminal set in addition to
//! the terminal weight P: the maximal positively invariant set of x⁺ = (A + BH*)x inside
//! the constraints, imposed on x_N. [`stability_report`] computes it
//! ([`crate::terminal_set`], field `terminal_set`), and `"terminal": {"set": "lqr-invariant"}`
//! imposes it in both formulations.
//!
//! A serialized report carries `"format": "mpc-stability/1"` first, matrices as row-major
//! nested arrays, eigenvalues as `[re, im]` pairs, and `null` for a number that does not exist.

use nalgebra::{Cholesky, Complex, DMatrix, Schur, SymmetricEigen};
use serde::ser::{Serialize, SerializeStruct, Serializer};

use crate::dare::{riccati_gain, solve_dare, DareError, Data};
use crate::error::MpcError;
use crate::problem::{MpcProblem, Tracking};
use crate::terminal_set::{invariant_set_for_gain, InvariantSet, InvariantSetOptions};

/// The `format` string of a serialized [`StabilityReport`].
pub const FORMAT: &str = "mpc-stability/1";

/// The §4 analysis of one gain (see the module documentation for what each number certifies).
#[derive(Debug, Clone, PartialEq)]
pub struct StabilityReport {
    /// The stabilizing DARE solution P (n×n); `None` when a user gain was analyzed and the
    /// DARE has no stabilizing solution. Serialized as `dare_P`.
    pub dare_p: Option<DMatrix<f64>>,
    /// The LQR gain H* (m×n), u = H*x; `None` with `dare_p`.
    pub lqr_gain: Option<DMatrix<f64>>,
    /// Eigenvalues of A + BH for the analyzed gain as `[re, im]`, by decreasing modulus.
    pub closed_loop_eigenvalues: Vec<[f64; 2]>,
    /// The spectral radius of A + BH.
    pub spectral_radius: f64,
    /// `spectral_radius < 1`.
    pub stable: bool,
    /// The solution K of the Lyapunov equation; `None` when there is no unique solution or
    /// (n > [`KRONECKER_MAX_N`], unstable loop) no positive definite one. Serialized as
    /// `lyapunov_K`.
    pub lyapunov_k: Option<DMatrix<f64>>,
    /// The smallest eigenvalue of K (> 0: K ≻ 0 certifies stability).
    pub lyapunov_min_eigenvalue: Option<f64>,
    /// The largest eigenvalue of the matrix of (29), A_clᵀKA_cl − K + H̄ᵀRH̄ (≤ 0: (29) holds).
    pub lyapunov_residual: Option<f64>,
    /// The largest eigenvalue of the symmetric block matrix of (31) (≤ 0: the LMI holds).
    pub lmi_max_eigenvalue: Option<f64>,
    /// max |H₀ − H*| between the first-step gain of the horizon-N Riccati recursion with
    /// terminal weight P and the LQR gain; `None` with `dare_p`.
    pub mpc_gain_matches_lqr: Option<f64>,
    /// The maximal positively invariant set of x⁺ = (A + BH)x inside the problem's state,
    /// input and output bounds ([`crate::terminal_set`]), or why there is none (no bounds, an
    /// unstable loop, a cap reached). [`analyze`] has no bounds and leaves the reason
    /// [`NO_BOUNDS_GIVEN`]; [`stability_report`] computes it. Serialized as `terminal_set`
    /// (`null` on an error, with the reason in `terminal_set_reason`).
    pub terminal_set: Result<InvariantSet, String>,
}

/// The reason [`analyze`] gives for its missing terminal set.
pub const NO_BOUNDS_GIVEN: &str = "no state, input or output bounds given (analyze takes none)";

/// A matrix serialized as row-major nested arrays.
struct Rows<'a>(&'a DMatrix<f64>);

impl Serialize for Rows<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let rows: Vec<Vec<f64>> = self
            .0
            .row_iter()
            .map(|r| r.iter().copied().collect())
            .collect();
        rows.serialize(serializer)
    }
}

impl Serialize for StabilityReport {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut st = serializer.serialize_struct("StabilityReport", 13)?;
        st.serialize_field("format", FORMAT)?;
        st.serialize_field("dare_P", &self.dare_p.as_ref().map(Rows))?;
        st.serialize_field("lqr_gain", &self.lqr_gain.as_ref().map(Rows))?;
        st.serialize_field("closed_loop_eigenvalues", &self.closed_loop_eigenvalues)?;
        st.serialize_field("spectral_radius", &self.spectral_radius)?;
        st.serialize_field("stable", &self.stable)?;
        st.serialize_field("lyapunov_K", &self.lyapunov_k.as_ref().map(Rows))?;
        st.serialize_field("lyapunov_min_eigenvalue", &self.lyapunov_min_eigenvalue)?;
        st.serialize_field("lyapunov_residual", &self.lyapunov_residual)?;
        st.serialize_field("lmi_max_eigenvalue", &self.lmi_max_eigenvalue)?;
        st.serialize_field("mpc_gain_matches_lqr", &self.mpc_gain_matches_lqr)?;
        match &self.terminal_set {
            Ok(set) => {
                st.serialize_field("terminal_set", set)?;
                st.skip_field("terminal_set_reason")?;
            }
            Err(reason) => {
                st.serialize_field("terminal_set", &None::<InvariantSet>)?;
                st.serialize_field("terminal_set_reason", reason)?;
            }
        }
        st.end()
    }
}

/// Analyzes the gain `gain` (m×n), or the LQR gain when `None`, for x⁺ = Ax + Bu and the stage
/// cost xᵀQx + 2xᵀSu + uᵀRu, with `horizon` (≥ 1) the MPC horizon for `mpc_gain_matches_lqr`.
///
/// Errors: [`MpcError::Shape`] / [`MpcError::Invalid`] for wrong shapes, non-finite entries,
/// weights that are not symmetric, R not positive definite or Q − SR⁻¹Sᵀ not PSD (keys `A`, `B`,
/// `Q`, `R`, `S`, `gain`, `horizon`, `weights`); [`MpcError::NoStabilizingSolution`] (key
/// `cost.P`) when no gain is given and the DARE has no stabilizing solution. With a user gain
/// that case is not an error: the DARE fields are `None` and the gain is analyzed.
///
/// ```
/// use mpc_qp::stability::analyze;
/// use nalgebra::dmatrix;
/// let a = dmatrix![1.0, 0.2; 0.0, 1.0];
/// let b = dmatrix![0.02; 0.2];
/// let q = dmatrix![1.0, 0.0; 0.0, 1.0];
/// let r = dmatrix![0.1];
/// let rep = analyze(&a, &b, &q, &r, None, None, 20).unwrap();
/// assert!(rep.stable && rep.lyapunov_min_eigenvalue.unwrap() > 0.0);
/// assert!(rep.lmi_max_eigenvalue.unwrap() <= 0.0);
/// let json = serde_json::to_value(&rep).unwrap();
/// assert_eq!(json["format"], "mpc-stability/1");
/// ```
pub fn analyze(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    gain: Option<&DMatrix<f64>>,
    horizon: usize,
) -> Result<StabilityReport, MpcError> {
    let (n, m) = (a.nrows(), b.ncols());
    let shape = |key: &str, mat: &DMatrix<f64>, want: (usize, usize), what: &str| {
        if mat.shape() != want {
            return Err(MpcError::Shape {
                key: key.into(),
                expected: format!("{}×{} matrix ({what})", want.0, want.1),
                got: format!("{}×{}", mat.nrows(), mat.ncols()),
            });
        }
        match mat.iter().position(|v| !v.is_finite()) {
            Some(i) => Err(MpcError::Invalid {
                key: key.into(),
                reason: format!(
                    "entry ({}, {}) is not a finite number",
                    i % mat.nrows().max(1),
                    i / mat.nrows().max(1)
                ),
            }),
            None => Ok(()),
        }
    };
    shape("A", a, (n, n), "n×n")?;
    shape("B", b, (n, m), "n×m")?;
    shape("Q", q, (n, n), "n×n")?;
    shape("R", r, (m, m), "m×m")?;
    if let Some(s) = s {
        shape("S", s, (n, m), "n×m")?;
    }
    if let Some(h) = gain {
        shape("gain", h, (m, n), "m×n, u = Hx")?;
    }
    if horizon == 0 {
        return Err(MpcError::Invalid {
            key: "horizon".into(),
            reason: "expected N ≥ 1, got 0".into(),
        });
    }
    let data = Data::validate(a, b, q, r, s).map_err(dare_to_mpc)?;
    let dare = match solve_dare(a, b, q, r, s) {
        Ok(sol) => Some(sol),
        Err(e @ DareError::Invalid(_)) => return Err(dare_to_mpc(e)),
        Err(e) if gain.is_none() => return Err(dare_to_mpc(e)),
        Err(_) => None,
    };
    // Without a gain a DARE failure has returned above, so the LQR gain is present.
    let h = match (gain, dare.as_ref()) {
        (Some(h), _) => h.clone(),
        (None, Some(sol)) => sol.gain.clone(),
        (None, None) => {
            return Err(MpcError::NoStabilizingSolution {
                key: "cost.P".into(),
                reason: "no gain to analyze".into(),
            })
        }
    };

    let acl = a + b * &h;
    let mut eig = eigenvalues(&acl).ok_or_else(|| MpcError::Invalid {
        key: "gain".into(),
        reason: "the eigenvalues of A + BH could not be computed".into(),
    })?;
    eig.sort_by(|x, y| y.norm().total_cmp(&x.norm()).then(y.im.total_cmp(&x.im)));
    let spectral_radius = eig.iter().map(|z| z.norm()).fold(0.0, f64::max);

    // H̄ = H + R⁻¹Sᵀ, and the Lyapunov right-hand side Q + SH + HᵀSᵀ + HᵀRH = Q̄ + H̄ᵀRH̄.
    let hbar = &h + &data.rinv_st;
    let mut w = &data.q + h.transpose() * &data.r * &h;
    if let Some(s) = data.s.as_ref() {
        w += s * &h + h.transpose() * s.transpose();
    }
    let w = symmetric_part(&w);
    let lyapunov_k = solve_discrete_lyapunov(&acl, &w);
    let lyapunov_min_eigenvalue = lyapunov_k
        .as_ref()
        .and_then(symmetric_eigenvalues)
        .and_then(|v| v.first().copied());
    let lyapunov_residual = lyapunov_k.as_ref().and_then(|k| {
        let m29 = acl.transpose() * k * &acl - k + hbar.transpose() * &data.r * &hbar;
        symmetric_eigenvalues(&m29).and_then(|v| v.last().copied())
    });
    let lmi_max_eigenvalue = lyapunov_k
        .as_ref()
        .and_then(|k| lmi_matrix(k, &acl, &hbar, &data.r))
        .and_then(|mat| symmetric_eigenvalues(&mat))
        .and_then(|v| v.last().copied());

    let mpc_gain_matches_lqr = match dare.as_ref() {
        Some(sol) => {
            let h0 = finite_horizon_first_gain(&data.a, &data.b, &data.q, &data.r, data.s.as_ref(), &sol.p, horizon)
                .ok_or_else(|| MpcError::Invalid {
                    key: "cost.P".into(),
                    reason: "the finite-horizon Riccati recursion broke down (R + BᵀKB not positive definite)".into(),
                })?;
            Some((h0 - &sol.gain).amax())
        }
        None => None,
    };

    Ok(StabilityReport {
        dare_p: dare.as_ref().map(|d| d.p.clone()),
        lqr_gain: dare.as_ref().map(|d| d.gain.clone()),
        closed_loop_eigenvalues: eig.iter().map(|z| [z.re, z.im]).collect(),
        spectral_radius,
        stable: spectral_radius < 1.0,
        lyapunov_k,
        lyapunov_min_eigenvalue,
        lyapunov_residual,
        lmi_max_eigenvalue,
        mpc_gain_matches_lqr,
        terminal_set: Err(NO_BOUNDS_GIVEN.into()),
    })
}

/// The report for an [`MpcProblem`]: its discretized model, the state-tracking weights (Q, R),
/// or for output tracking the cross-term form (CᵀQC, R + DᵀQD, CᵀQD), and its horizon.
/// `gain` (m×n) is analyzed instead of the LQR gain when given. Errors as in [`analyze`].
///
/// The report's [`StabilityReport::terminal_set`] is the maximal positively invariant set of
/// the analyzed closed loop inside the problem's bounds ([`crate::terminal_set`]), or the
/// reason there is none.
pub fn stability_report(
    problem: &MpcProblem,
    gain: Option<&DMatrix<f64>>,
) -> Result<StabilityReport, MpcError> {
    let model = &problem.model;
    let (q, r, s) = lq_weights(problem)?;
    let mut report = analyze(
        &model.a,
        &model.b,
        &q,
        &r,
        s.as_ref(),
        gain,
        problem.horizon,
    )?;
    let analyzed = gain.or(report.lqr_gain.as_ref());
    report.terminal_set = match analyzed {
        Some(h) => invariant_set_for_gain(problem, h, &InvariantSetOptions::default())
            .map_err(|e| e.to_string()),
        None => Err("no gain to analyze".into()),
    };
    Ok(report)
}

/// The LQR gain H* (m×n, u = H*x) of `problem`: the gain of the stabilizing DARE solution for
/// the weights [`stability_report`] uses.
///
/// Errors: [`MpcError::NoStabilizingSolution`] (key `cost.P`) when the DARE has none.
pub fn lqr_gain(problem: &MpcProblem) -> Result<DMatrix<f64>, MpcError> {
    let (q, r, s) = lq_weights(problem)?;
    solve_dare(&problem.model.a, &problem.model.b, &q, &r, s.as_ref())
        .map(|sol| sol.gain)
        .map_err(dare_to_mpc)
}

/// The LQ weights of a stage cost: state, input, and the cross weight when there is one.
type LqWeights = (DMatrix<f64>, DMatrix<f64>, Option<DMatrix<f64>>);

/// The LQ weights (state, input, cross) of the problem's stage cost: (Q, R, none) for state
/// tracking, (CᵀQC, R + DᵀQD, CᵀQD) for output tracking.
fn lq_weights(problem: &MpcProblem) -> Result<LqWeights, MpcError> {
    let model = &problem.model;
    match problem.track {
        Tracking::State => Ok((problem.q.clone(), problem.r.clone(), None)),
        Tracking::Output => {
            let c = model.c_or_err("cost.track = output")?;
            let d = model.d_or_zero();
            let q_state = symmetric_part(&(c.transpose() * &problem.q * c));
            let r_input = symmetric_part(&(&problem.r + d.transpose() * &problem.q * &d));
            let s = c.transpose() * &problem.q * &d;
            Ok((q_state, r_input, Some(s)))
        }
    }
}

/// The first-step gain H₀ of the finite-horizon Riccati recursion with terminal weight
/// `p_terminal` over `horizon` steps: K_N = P, and for k = N−1 … 0
/// S_k = R + BᵀK_{k+1}B, H_k = −S_k⁻¹(BᵀK_{k+1}A + Sᵀ),
/// K_k = Q + AᵀK_{k+1}A + (AᵀK_{k+1}B + S)H_k.
///
/// `None` when shapes disagree, `horizon` is 0, some S_k is not positive definite or a result
/// is not finite.
pub fn finite_horizon_first_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    p_terminal: &DMatrix<f64>,
    horizon: usize,
) -> Option<DMatrix<f64>> {
    if horizon == 0 || q.shape() != a.shape() {
        return None;
    }
    let mut k = p_terminal.clone();
    let mut h = None;
    for _ in 0..horizon {
        let hk = riccati_gain(a, b, r, s, &k)?;
        let at_k = a.transpose() * &k;
        let mut cross = &at_k * b;
        if let Some(s) = s {
            cross += s;
        }
        k = symmetric_part(&(q + &at_k * a + cross * &hk));
        if !k.iter().all(|v| v.is_finite()) {
            return None;
        }
        h = Some(hk);
    }
    h
}

/// The symmetric block matrix of (31): [[−K, A_clᵀ, H̄ᵀ], [A_cl, −K⁻¹, 0], [H̄, 0, −R⁻¹]];
/// `None` when K or R cannot be inverted.
fn lmi_matrix(
    k: &DMatrix<f64>,
    acl: &DMatrix<f64>,
    hbar: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Option<DMatrix<f64>> {
    let (n, m) = (k.nrows(), r.nrows());
    let inverse = |mat: &DMatrix<f64>| -> Option<DMatrix<f64>> {
        let inv = match Cholesky::new(mat.clone()) {
            Some(ch) => ch.inverse(),
            None => mat.clone().try_inverse()?,
        };
        inv.iter()
            .all(|v| v.is_finite())
            .then(|| symmetric_part(&inv))
    };
    let k_inv = inverse(k)?;
    let r_inv = inverse(r)?;
    let mut mat = DMatrix::zeros(2 * n + m, 2 * n + m);
    mat.view_mut((0, 0), (n, n)).copy_from(&(-k));
    mat.view_mut((0, n), (n, n)).copy_from(&acl.transpose());
    mat.view_mut((0, 2 * n), (n, m))
        .copy_from(&hbar.transpose());
    mat.view_mut((n, 0), (n, n)).copy_from(acl);
    mat.view_mut((n, n), (n, n)).copy_from(&(-k_inv));
    mat.view_mut((2 * n, 0), (m, n)).copy_from(hbar);
    mat.view_mut((2 * n, 2 * n), (m, m)).copy_from(&(-r_inv));
    Some(mat)
}

/// The DARE's errors in the crate's error type.
fn dare_to_mpc(e: DareError) -> MpcError {
    match e {
        DareError::Invalid(reason) => MpcError::Invalid {
            key: "weights".into(),
            reason,
        },
        other => MpcError::NoStabilizingSolution {
            key: "cost.P".into(),
            reason: other.to_string(),
        },
    }
}

/// Iteration cap handed to nalgebra's Schur and symmetric eigen solvers (per unit of dimension).
const EIG_ITER_PER_DIM: usize = 10_000;

/// Largest n for which [`solve_discrete_lyapunov`] uses the Kronecker (n²×n²) solve.
pub const KRONECKER_MAX_N: usize = 15;

/// The eigenvalues of a square real matrix, complex in general, from its real Schur form.
///
/// Returns `None` when the matrix has a non-finite entry, is not square, or the Schur iteration
/// does not converge. Complex eigenvalues come in conjugate pairs.
pub fn eigenvalues(m: &DMatrix<f64>) -> Option<Vec<Complex<f64>>> {
    let n = m.nrows();
    if m.ncols() != n || !m.iter().all(|v| v.is_finite()) {
        return None;
    }
    if n == 0 {
        return Some(Vec::new());
    }
    let cap = EIG_ITER_PER_DIM * n;
    let schur = Schur::try_new(m.clone(), f64::EPSILON, cap)
        .or_else(|| Schur::try_new(m.transpose(), f64::EPSILON, cap))?;
    let t = schur.unpack().1;
    let mut out = Vec::with_capacity(n);
    let mut i = 0;
    while i < n {
        if i + 1 < n && t[(i + 1, i)] != 0.0 {
            let (a, b, c, d) = (t[(i, i)], t[(i, i + 1)], t[(i + 1, i)], t[(i + 1, i + 1)]);
            let half_tr = 0.5 * (a + d);
            let half_diff = 0.5 * (a - d);
            let disc = half_diff * half_diff + b * c;
            if disc >= 0.0 {
                // A 2×2 block with real eigenvalues (not split by the iteration): take the root
                // of larger modulus directly and the other from the determinant.
                let sq = disc.sqrt();
                let big = if half_tr >= 0.0 {
                    half_tr + sq
                } else {
                    half_tr - sq
                };
                let small = if big != 0.0 {
                    (a * d - b * c) / big
                } else {
                    0.0
                };
                out.push(Complex::new(big, 0.0));
                out.push(Complex::new(small, 0.0));
            } else {
                let sq = (-disc).sqrt();
                out.push(Complex::new(half_tr, sq));
                out.push(Complex::new(half_tr, -sq));
            }
            i += 2;
        } else {
            out.push(Complex::new(t[(i, i)], 0.0));
            i += 1;
        }
    }
    if out.iter().all(|z| z.re.is_finite() && z.im.is_finite()) {
        Some(out)
    } else {
        None
    }
}

/// The spectral radius max |λᵢ| of a square real matrix (`None` as for [`eigenvalues`]).
pub fn spectral_radius(m: &DMatrix<f64>) -> Option<f64> {
    eigenvalues(m).map(|ev| ev.iter().map(|z| z.norm()).fold(0.0, f64::max))
}

/// The eigenvalues of a symmetric matrix (its symmetric part is used), ascending.
///
/// Returns `None` for a non-square or non-finite matrix or when the iteration does not converge.
pub fn symmetric_eigenvalues(m: &DMatrix<f64>) -> Option<Vec<f64>> {
    let n = m.nrows();
    if m.ncols() != n || !m.iter().all(|v| v.is_finite()) {
        return None;
    }
    if n == 0 {
        return Some(Vec::new());
    }
    let sym = symmetric_part(m);
    let eig = SymmetricEigen::try_new(sym, f64::EPSILON, EIG_ITER_PER_DIM * n)?;
    let mut v: Vec<f64> = eig.eigenvalues.iter().copied().collect();
    v.sort_by(f64::total_cmp);
    Some(v)
}

/// (M + Mᵀ)/2.
pub(crate) fn symmetric_part(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}

/// Solves the discrete Lyapunov (Stein) equation FᵀXF − X = −W for X.
///
/// For n ≤ [`KRONECKER_MAX_N`] the n²×n² system (Fᵀ⊗Fᵀ − I) vec X = −vec W is solved by LU with
/// partial pivoting: this works for any F with λᵢλⱼ ≠ 1 for all eigenvalue pairs (stable or
/// not). For larger n the doubling (squared Smith) iteration X ← X + F_kᵀXF_k, F_k ← F_k² is used;
/// it converges only when the spectral radius of F is below 1, and `None` is returned otherwise.
/// `None` also means a singular Kronecker system, or non-finite data or results.
/// A symmetric W gives a symmetric X (the result is symmetrized).
pub fn solve_discrete_lyapunov(f: &DMatrix<f64>, w: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = f.nrows();
    if f.ncols() != n || w.nrows() != n || w.ncols() != n {
        return None;
    }
    if !f.iter().chain(w.iter()).all(|v| v.is_finite()) {
        return None;
    }
    if n == 0 {
        return Some(DMatrix::zeros(0, 0));
    }
    let x = if n <= KRONECKER_MAX_N {
        lyapunov_kronecker(f, w)?
    } else {
        lyapunov_doubling(f, w)?
    };
    let x = symmetric_part(&x);
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// The Kronecker solve of FᵀXF − X = −W, with one step of iterative refinement.
fn lyapunov_kronecker(f: &DMatrix<f64>, w: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = f.nrows();
    let ft = f.transpose();
    let mut k = ft.kronecker(&ft);
    for i in 0..n * n {
        k[(i, i)] -= 1.0;
    }
    let rhs = DMatrix::from_column_slice(n * n, 1, (-w).as_slice());
    let lu = k.clone().lu();
    let mut x = lu.solve(&rhs)?;
    // One step of iterative refinement: cheap, and it recovers digits lost to growth in LU.
    let r = &rhs - &k * &x;
    if let Some(dx) = lu.solve(&r) {
        x += dx;
    }
    if !x.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(DMatrix::from_column_slice(n, n, x.as_slice()))
}

/// The doubling (squared Smith) iteration for X = FᵀXF + W; needs ρ(F) < 1.
///
/// After step k, X_k = Σ_{j<2^k} (Fʲ)ᵀWFʲ and the error is (F_k)ᵀX F_k with F_k = F^(2^k), so the
/// iteration stops once ‖F_k‖_F² ≤ ε/8 (the tail is then below rounding).
fn lyapunov_doubling(f: &DMatrix<f64>, w: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let mut x = symmetric_part(w);
    let mut fk = f.clone();
    for _ in 0..64 {
        if fk.norm_squared() <= 0.125 * f64::EPSILON {
            return Some(x);
        }
        x += fk.transpose() * &x * &fk;
        fk = &fk * &fk;
        let x_norm = x.norm();
        if !x_norm.is_finite() || x_norm > 1e300 || !fk.iter().all(|v| v.is_finite()) {
            return None;
        }
    }
    None
}
