//! The paper's online subgradient method (§5) on the standard QP, as two
//! backends: [`SubgradientBackend`] (`subgradient`, projected subgradient
//! on an exact penalty) and [`SubgradientPdBackend`] (`subgradient-pd`,
//! primal–dual Arrow–Hurwicz on the Lagrangian).
//!
//! # The split: V and the penalized rows
//! A row of `l ≤ Az ≤ u` with exactly one stored entry `a·z_j` is a simple
//! bound on z_j; the tightest such bounds make the box V = {lo ≤ z ≤ hi},
//! onto which the projection is a clamp. Every other row (two or more
//! stored entries) is *penalized*. A box that is empty, or a row with no
//! stored entry and 0 ∉ [l, u], gives the status `primal_infeasible` (a
//! sound certificate; no other infeasibility is detected).
//!
//! # The iterations
//! * `subgradient` ([`projected`]): z_{t+1} = Π_V(z_t − γ_t g_t) with
//!   g_t ∈ ∂f_ρ(z_t), f_ρ(z) = ½zᵀPz + qᵀz + c + ρ Σ dist(a_iz, [l_i, u_i])
//!   (an equality row is ρ|a_iz − b_i|). The penalty is exact (f_ρ and the
//!   QP have the same minimizers) when ρ > ‖y⋆‖∞ over the penalized rows.
//! * `subgradient-pd` ([`primal_dual`]): descent in z on V, projected ascent
//!   in y⁺, y⁻ ≥ 0 (a free y on equalities); y = y⁺ − y⁻ is reported.
//! * Without penalized rows f is smooth, and both run the accelerated
//!   projected gradient ([`accelerated`], FISTA with step 1/L and gradient
//!   restart), which converges linearly when P ≻ 0 on the box.
//!
//! # Step rules ([`StepRule`])
//! Constant γ_t = c; diminishing γ_t = c/√(t+1); Polyak
//! γ_t = c·(f(z_t) − f⋆)/‖g_t‖² for a given target f⋆; accelerated (1/L).
//! The default `Auto` takes the accelerated rule for a smooth problem;
//! otherwise the √ rule for `subgradient` and the constant rule for
//! `subgradient-pd` (a contraction on a strongly convex problem: linear
//! convergence). Unless set, c = 1/L for the √ rule and 1/(L√T) for the
//! constant rule of `subgradient` (T the budget), c = 1/(L + ‖A_pen‖₂) for
//! `subgradient-pd` (dual step σ_t = γ_t), c = 1 for Polyak.
//! The step counter restarts at 0 in every solve.
//!
//! # How L and ρ are chosen ([`estimate`])
//! L = λ_max(P) by 100 steps of power iteration (×1.02, capped by the
//! rigorous ‖P‖_∞); the accelerated rule checks the descent inequality at
//! every step and doubles L when it fails. ρ: a short augmented-Lagrangian
//! run at setup (20 multiplier updates × 100 accelerated inner steps,
//! penalty 100·L/‖A_pen‖₂²) gives a
//! multiplier estimate ŷ, and ρ = 2‖ŷ‖∞ + 0.01·max(‖q‖∞, 1)/max|A_pen|.
//! This is an estimate, not a proven bound on ‖y⋆‖∞ (none is available from
//! the data in general); the factor 2 is the safety margin. Both can be
//! overridden ([`SubgradientSettings::rho`], [`SubgradientSettings::lipschitz`]).
//! ρ is re-estimated after matrix-value updates; after updates of q or the
//! bounds it is kept (call [`SubgradientBackend::reestimate_rho`]).
//!
//! # Stopping test and statuses
//! Every `check_every` iterations the returned candidate (best iterate, or
//! the ergodic average with `averaging`) is evaluated by our own code: the
//! residuals of [`crate::Qp::residuals_with`] at (z, y), y being the
//! multiplier estimate of the penalized rows (the γ-weighted average of the
//! penalty subgradients ρ·s_t for `subgradient`, the dual iterate for
//! `subgradient-pd`) completed by the box multipliers recovered from
//! stationarity. The solve stops with `solved` when the primal, dual and
//! complementarity residuals are ≤ tol and the gap bound (when there is one)
//! is ≤ tol·max(1, |f|). Otherwise it runs to the iteration budget
//! (`max_iter`, default [`DEFAULT_MAX_ITER`]) or the time limit and reports
//! `max_iterations` / `time_limit`; [`crate::QpSolver::solution`] then still
//! holds the best iterate (and the summary its objective, residuals and
//! bound). A non-finite objective gives `numerical_error`.
//!
//! # The certificate ([`certificate`])
//! `gap_bound` is the smallest of: the bound (54) with the erratum,
//! `min_t f_ρ(z_t) − f⋆ ≤ (D²/2 + ½Σγ_t²‖g_t‖²)/Σγ_t` (projected rules;
//! f⋆ = min_V f_ρ, D the diameter of V); the accelerated bound 2L·D²/(k+1)²
//! (accelerated rule); and a duality bound f_ρ(z) − [L(z̄, y) + min_{w∈V}
//! ∇L(z̄, y)ᵀ(w − z̄)] from the multiplier estimate. It bounds
//! `f_ρ(z_returned) − p⋆`, p⋆ the QP optimum: the certificate is for the
//! penalized problem, and since f⋆ ≤ p⋆ it is also one for the QP; f⋆ = p⋆
//! when ρ is exact. It needs V bounded (every variable boxed on both
//! sides); `None` otherwise. The parts are available from
//! [`SubgradientBackend::certificate`].
//!
//! # Online use
//! `max_iter` is the per-call budget; `warm_start(z, y)` sets the start of
//! the next solve (z projected onto V; y seeds the primal–dual multipliers),
//! and without one a solve starts from the previous solution, which is what
//! an MPC controller wants after shifting it. Every buffer is allocated at
//! setup: updates, warm starts and solves allocate nothing.
//!
//! # Which MPC formulation suits it
//! The condensed form with input bounds only is a box: V is the input box,
//! the projection is a clamp, there is no penalized row, the method is
//! smooth and the accelerated rule converges linearly (P = the condensed
//! Hessian ≻ 0). State or output bounds in the condensed form become
//! penalized rows. The sparse form keeps the dynamics as equality rows;
//! they all become penalties (or multipliers), which makes the method
//! nonsmooth and slow (O(1/√T)): use the sparse form with an interior-point
//! or ADMM backend instead.
//!
//! # The true gap against iterations
//! Generated by the root test `tests/subgradient_gap_table.rs` (which also
//! checks that no true gap exceeds its certificate), condensed formulation,
//! cold start, default constants. Entries: the relative gap
//! (J(u) − J*)/max(1, |J*|) of the returned best iterate against the
//! sample's trusted reference, and in parentheses the reported certificate
//! on the same scale (`none`: the box V is unbounded). A negative gap is a
//! best iterate slightly outside the penalized constraints.
//!
//! | problem | method, step rule | T = 10 | T = 100 | T = 1000 | T = 10000 |
//! | --- | --- | --- | --- | --- | --- |
//! | uav_state_tracking | subgradient, constant | 2.3e-2 (7.4e-1) | 2.9e-3 (1.3e-1) | 3.3e-4 (3.0e-2) | 3.0e-6 (2.2e-3) |
//! | uav_state_tracking | subgradient, c/sqrt(t+1) | 9.9e-3 (4.3e-1) | 1.1e-3 (7.0e-2) | 3.4e-5 (8.2e-3) | 1.0e-8 (1.2e-4) |
//! | uav_state_tracking | subgradient, Polyak (f* = J*) | 1.4e-3 (8.9e-2) | 8.1e-5 (1.3e-2) | 8.3e-6 (3.8e-3) | 8.7e-7 (1.2e-3) |
//! | uav_state_tracking | subgradient-pd, constant | 3.8e-3 (1.7e-1) | 8.5e-6 (3.9e-3) | -1.2e-13 (1.7e-10) | -1.2e-13 (1.7e-10) |
//! | uav_state_tracking | subgradient-pd, c/sqrt(t+1) | 1.4e-2 (5.5e-1) | 1.5e-3 (8.7e-2) | 7.2e-5 (1.2e-2) | 6.9e-8 (3.1e-4) |
//! | oscillating_masses_N15 | subgradient, constant | 1.4e-2 (5.4e-2) | 6.8e-4 (8.0e-3) | 9.8e-6 (2.0e-3) | 6.0e-7 (5.8e-4) |
//! | oscillating_masses_N15 | subgradient, c/sqrt(t+1) | 4.7e-3 (7.8e-2) | 3.6e-5 (2.0e-2) | 2.2e-6 (6.3e-3) | 6.1e-7 (2.0e-3) |
//! | oscillating_masses_N15 | subgradient, Polyak (f* = J*) | 2.3e-2 (6.8e-2) | 3.3e-3 (1.8e-2) | 3.9e-4 (7.8e-3) | 6.5e-5 (4.4e-3) |
//! | oscillating_masses_N15 | subgradient-pd, constant | 1.4e-4 (1.0e-2) | -1.2e-3 (5.4e-3) | -1.1e-3 (4.1e-3) | -3.7e-4 (5.4e-4) |
//! | oscillating_masses_N15 | subgradient-pd, c/sqrt(t+1) | 6.7e-3 (2.5e-2) | -1.1e-3 (6.8e-3) | -1.2e-3 (6.1e-3) | -1.2e-3 (5.3e-3) |
//! | formats_example | subgradient, constant | 1.7e-1 (1.8e0) | 7.8e-2 (1.0e0) | 2.2e-2 (2.8e-1) | 4.9e-3 (8.4e-2) |
//! | formats_example | subgradient, c/sqrt(t+1) | 1.3e-1 (1.7e0) | 4.2e-2 (5.2e-1) | 1.1e-2 (1.5e-1) | 5.1e-4 (3.3e-2) |
//! | formats_example | subgradient, Polyak (f* = J*) | 2.6e-2 (4.3e-1) | 1.5e-3 (5.6e-2) | 3.1e-4 (2.1e-2) | 6.7e-5 (9.0e-3) |
//! | formats_example | subgradient-pd, constant | 8.2e-2 (1.1e0) | 2.3e-2 (3.3e-1) | 2.3e-2 (3.3e-1) | -1.8e-3 (5.3e-3) |
//! | formats_example | subgradient-pd, c/sqrt(t+1) | 1.3e-1 (1.7e0) | 4.2e-2 (5.2e-1) | 2.4e-2 (3.3e-1) | 2.4e-2 (3.3e-1) |
//!
//! The √ rule suits the projected method, the constant rule the primal–dual
//! one (a contraction near the optimum: it reaches machine precision on the
//! UAV sample); the primal–dual √ rule stalls on `formats_example`, whose
//! rate bounds are active over five steps.

pub mod accelerated;
pub mod certificate;
mod engine;
pub mod estimate;
pub mod primal_dual;
pub mod projected;
pub mod settings;
mod split;
mod steps;

pub use certificate::Certificate;
pub use primal_dual::SubgradientPdBackend;
pub use projected::SubgradientBackend;
pub use settings::{StepRule, SubgradientSettings, DEFAULT_MAX_ITER};
