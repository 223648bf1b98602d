//! The optimal unconstrained controller of paper §3, in its corrected form:
//! a time-varying Riccati recursion with cross term and linear terms.
//!
//! Each stage is written in the LQ form of [`crate::formulation`],
//! `xᵀQₓx + 2xᵀSu + uᵀRᵤu + 2qₓ_kᵀx + 2qᵤ_kᵀu + const_k` (state tracking:
//! `Qₓ = Q, S = 0, Rᵤ = R`; output tracking: `Qₓ = CᵀQC, S = CᵀQD,
//! Rᵤ = R + DᵀQD`, linear terms from r_k and ū_k), the terminal term as
//! `xᵀPₓx + 2pₓᵀx + const` (from [`crate::Terminal`]). With the value function
//! `V_k(x) = xᵀK_k x + 2g_kᵀx + w_k`, `K_N = Pₓ`, `g_N = pₓ`, for k = N−1..0:
//!
//! ```text
//! S_k = Rᵤ + BᵀK_{k+1}B                          (m×m, Cholesky)
//! H_k = −S_k⁻¹ (BᵀK_{k+1}A + Sᵀ)                  feedback gain
//! h_k = −S_k⁻¹ (Bᵀg_{k+1} + qᵤ_k)                 feedforward
//! K_k = Qₓ + AᵀK_{k+1}A + (AᵀK_{k+1}B + S) H_k
//! g_k = qₓ_k + Aᵀg_{k+1} + (AᵀK_{k+1}B + S) h_k  = qₓ_k + (A + BH_k)ᵀg_{k+1} + H_kᵀqᵤ_k
//! w_k = const_k + w_{k+1} + (Bᵀg_{k+1} + qᵤ_k)ᵀ h_k
//! u_k* = H_k x_k + h_k
//! ```
//!
//! For state tracking `qᵤ_k = −Rū_k`, so `h_k = −S_k⁻¹(Bᵀg_{k+1} − Rū_k)` and
//! the ū term of g_k is `−H_kᵀRū_k`, as in paper-notes §3. The m×m form is
//! used, never the printed (12)/(14) with `[I + KBR⁻¹Bᵀ]⁻¹`.
//!
//! The constraints of the problem are ignored (this is the unconstrained
//! optimum); `cost` is `V_0(x₀)`, which equals `problem.cost(inputs)` when no
//! soft-constraint penalty applies.

use nalgebra::{DMatrix, DVector};

use crate::error::MpcError;
use crate::formulation::LqCost;
use crate::problem::MpcProblem;

/// The unconstrained optimum of an MPC problem from the Riccati recursion.
#[derive(Debug, Clone, PartialEq)]
pub struct RiccatiSolution {
    /// Feedback gains H_0..H_{N−1} (m×n): u_k* = H_k x_k + h_k.
    pub gains: Vec<DMatrix<f64>>,
    /// Feedforward terms h_0..h_{N−1} (length m).
    pub feedforward: Vec<DVector<f64>>,
    /// Cost-to-go matrices K_0..K_N (n×n).
    pub cost_to_go: Vec<DMatrix<f64>>,
    /// Linear cost-to-go terms g_0..g_N (length n): V_k(x) = xᵀK_k x + 2g_kᵀx + w_k.
    pub cost_to_go_linear: Vec<DVector<f64>>,
    /// The optimal inputs u_0..u_{N−1} from x₀.
    pub inputs: Vec<DVector<f64>>,
    /// The states x_0..x_N they produce.
    pub states: Vec<DVector<f64>>,
    /// The optimal cost V_0(x₀) (J of formats.md, no factor ½, constants included).
    pub cost: f64,
}

impl RiccatiSolution {
    /// The optimal input at step k from state x: H_k x + h_k; `None` when k ≥ N
    /// or x has the wrong length.
    pub fn input(&self, k: usize, x: &DVector<f64>) -> Option<DVector<f64>> {
        let h = self.gains.get(k)?;
        (x.len() == h.ncols()).then(|| h * x + &self.feedforward[k])
    }
}

/// Solves the unconstrained problem by the Riccati recursion (module docs).
///
/// Errors: a shape or value the recursion cannot use, move blocking with a
/// block longer than one step, or an `S_k` that is not positive definite
/// (only possible when R is not).
pub fn solve_riccati(problem: &MpcProblem) -> Result<RiccatiSolution, MpcError> {
    problem.validate()?;
    if problem
        .move_blocking
        .as_ref()
        .is_some_and(|b| b.iter().any(|&l| l > 1))
    {
        return Err(MpcError::Invalid {
            key: "move_blocking".into(),
            reason: "the Riccati recursion decides one input per step; it cannot hold the \
                     input within blocks"
                .into(),
        });
    }
    let pb = problem;
    let (n, m, nh) = (pb.n(), pb.m(), pb.horizon);
    let a = &pb.model.a;
    let b = &pb.model.b;
    let mut lq = LqCost::new(pb);
    let mut qx = vec![0.0; n];
    let mut qu = vec![0.0; m];
    let zero_n = vec![0.0; n];

    let mut k_mat = lq.px.clone();
    let r_n = pb.reference_at(nh);
    lq.terminal_linear(r_n.as_slice(), &zero_n, &mut qx);
    let mut g = DVector::from_column_slice(&qx);
    let mut w = lq.terminal_value(&zero_n, r_n.as_slice(), &zero_n);

    let mut gains = vec![DMatrix::zeros(m, n); nh];
    let mut feedforward = vec![DVector::zeros(m); nh];
    let mut cost_to_go = vec![DMatrix::zeros(n, n); nh + 1];
    let mut cost_to_go_linear = vec![DVector::zeros(n); nh + 1];
    cost_to_go[nh] = k_mat.clone();
    cost_to_go_linear[nh] = g.clone();
    for k in (0..nh).rev() {
        let r_k = pb.reference_at(k);
        let ub_k = pb.u_reference_at(k);
        lq.stage_linear(r_k.as_slice(), ub_k.as_slice(), &mut qx, &mut qu);
        // Constant of the stage: its value at x = 0, u = 0.
        let const_k = lq.stage_value_at_zero_input(&zero_n, r_k.as_slice(), ub_k.as_slice());
        let kb = &k_mat * b;
        let s_k = &lq.ru + b.transpose() * &kb;
        let s_k = (&s_k + s_k.transpose()) * 0.5;
        let chol = s_k.cholesky().ok_or_else(|| MpcError::Invalid {
            key: "cost.R".into(),
            reason: format!("R + BᵀK_{}B is not positive definite", k + 1),
        })?;
        // AᵀKB + S (n×m).
        let cross = a.transpose() * &kb + &lq.s;
        let rhs_h = cross.transpose();
        let gain = -chol.solve(&rhs_h);
        let lin = b.transpose() * &g + DVector::from_column_slice(&qu);
        let ff = -chol.solve(&lin);
        let k_new = &lq.qx + a.transpose() * &k_mat * a + &cross * &gain;
        let k_new = (&k_new + k_new.transpose()) * 0.5;
        let g_new = DVector::from_column_slice(&qx) + a.transpose() * &g + &cross * &ff;
        w += const_k + lin.dot(&ff);
        k_mat = k_new;
        g = g_new;
        gains[k] = gain;
        feedforward[k] = ff;
        cost_to_go[k] = k_mat.clone();
        cost_to_go_linear[k] = g.clone();
    }

    // Stage 0 at the measured x₀: V_0(x₀) = x₀ᵀK_0x₀ + 2g_0ᵀx₀ + w_0.
    let x0 = &pb.x0;
    let cost = (x0.transpose() * &k_mat * x0)[(0, 0)] + 2.0 * g.dot(x0) + w;

    let mut inputs = Vec::with_capacity(nh);
    let mut x = x0.clone();
    for k in 0..nh {
        let u = &gains[k] * &x + &feedforward[k];
        x = a * &x + b * &u;
        inputs.push(u);
    }
    let states = pb.model.rollout(x0.as_slice(), &inputs);
    Ok(RiccatiSolution {
        gains,
        feedforward,
        cost_to_go,
        cost_to_go_linear,
        inputs,
        states,
        cost,
    })
}
