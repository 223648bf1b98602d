//! The Riccati-structured interior-point backend (`riccati-ipm`): Mehrotra's
//! predictor–corrector whose Newton system is solved stage by stage, by a
//! backward Riccati recursion and a forward substitution, in
//! `O(K (n_v + n_ξ)³)` per iteration for K stages.
//!
//! It needs a **staged QP**: a [`Qp`](crate::Qp) carrying a
//! [`StageStructure`](crate::StageStructure) (the sparse MPC formulation
//! attaches one). A QP without one (a `qp/1` file, the condensed
//! formulation) is refused at setup with [`SolverError::Unsupported`](crate::SolverError::Unsupported).
//!
//! # The stage QP
//! Stage k = 0..K−1 holds inputs v_k (controls and soft-constraint slacks)
//! and states x_k; the dynamics rows are the equalities
//! `x_{k+1} = Ā_k x_k + B̄_k v_k + b_k`, P is block diagonal by stage, and
//! the other rows of stage k (bounds `l ≤ A_i z ≤ u`) touch stage k's
//! variables and possibly the inputs of stage k−1:
//!
//! ```text
//! minimize   Σ_k ½ [v_k; x_k]ᵀ P_k [v_k; x_k] + q_kᵀ [v_k; x_k]
//! subject to x_{k+1} = Ā_k x_k + B̄_k v_k + b_k,   l_i ≤ A_i z ≤ u_i (bound rows)
//! ```
//!
//! # The Newton system
//! Each finite side of a bound row gets a slack s > 0 and a multiplier
//! λ > 0 (`A_i z + s_u = u_i`, `−A_i z + s_l = −l_i`), the dynamics rows a
//! free multiplier π. Eliminating Δs and Δλ from the linearized
//! optimality conditions (weights `w = λ/s`, biases b of the predictor or
//! corrector target) leaves
//!
//! ```text
//! (P + Σ_i W_i A_iᵀA_i) Δz + A_dynᵀ Δπ = −r_d − Σ_i β_i A_iᵀ,   A_dyn Δz = −r_eq,
//! W_i = w_u + w_l,   β_i = b_u − b_l,   Δλ_u = b_u + w_u A_iΔz,   Δλ_l = b_l − w_l A_iΔz,
//! ```
//!
//! an equality-constrained LQ problem on the same stages. Its Hessian is
//! block diagonal by stage except for the rows that touch the previous
//! stage's inputs (the rate rows `u_k − u_{k−1}`), and it is solved exactly,
//! without regularization or iterative refinement.
//!
//! * **Box rows** (one entry, `u_min ≤ u_k,i`, `x_min ≤ x_k,i`, `s ≥ 0`)
//!   add `W_i a²` to one diagonal entry of the stage Hessian.
//! * **General rows** (outputs `C x_k + D u_k`, soft rows `x_k ± s`, rate
//!   rows) add the symmetric rank-one terms `W_i a_iᵀ a_i`, over the row's
//!   entries only (a sparse rank-k update of the stage block).
//! * **Rate rows** couple consecutive stages. They are handled by
//!   **augmenting the state** with the inputs of the previous stage that
//!   such rows touch (the *carried inputs* c_k, copies of v_{k−1} entries):
//!   stage k works on `[v_k; x_k; c_k]` with `ξ_k = [x_k; c_k]` and
//!   `ξ_{k+1} = T_k [v_k; x_k] + [b_k; 0]`, `T_k = [[B̄_k, Ā_k], [S_k, 0]]`
//!   (S_k selects the carried entries of v_k). Chosen over a banded
//!   extension of the recursion because it keeps the recursion exactly the
//!   positive definite Riccati form (one kernel, no off-diagonal stage
//!   blocks in the factorization), it only grows the state by the inputs
//!   that have rate rows (n + m_rate instead of n), and it leaves the QP and
//!   its multipliers unchanged: the copies exist only inside the backend.
//! * **Slacks** of soft constraints are stage inputs like u_k: they do not
//!   enter the dynamics, so they cost only the size of the input block.
//!
//! # The Riccati recursion in Cholesky form
//! With the cost-to-go `V_{k+1}(ξ) = ½ ξᵀP_{k+1}ξ + p_{k+1}ᵀξ`, stage k
//! forms (matrix part once per iteration, in `riccati.rs`)
//!
//! ```text
//! M_k = H_k + T_kᵀ P_{k+1} T_k                   (H_k: P block + row terms, on [v; x; c])
//! L_k L_kᵀ = M_vv                                (Cholesky of the input block)
//! K_k = L_k⁻¹ M_vξ,   P_k = M_ξξ − K_kᵀ K_k      (triangular solve, rank-n_v update)
//! ```
//!
//! and per right-hand side (h the gradient, c̃_k the dynamics offsets)
//! `m_k = h_k + T_kᵀ(P_{k+1} c̃_k + p_{k+1})`, `k̃_k = L_k⁻¹ m_v`,
//! `p_k = m_ξ − K_kᵀ k̃_k`; then forward from ξ_0 (empty for an MPC QP,
//! x_0 being data; otherwise `P_0 ξ_0 = −p_0`):
//! `v_k = −L_k⁻ᵀ(K_k ξ_k + k̃_k)`, `ξ_{k+1} = T_k [v_k; x_k] + c̃_k`, and the
//! dynamics multipliers `π_k = −(P_{k+1} ξ_{k+1} + p_{k+1})` on the state
//! rows. The cost-to-go is kept as a factor, `P_{k+1} = L Lᵀ`, so that
//! `T_kᵀ P_{k+1} T_k = Y_kᵀ Y_k` with `Y_k = Lᵀ T_k` is positive
//! semidefinite by construction. P_k itself may be singular (a state
//! without weight or bound, e.g. the aircraft's actuator states at the
//! terminal stage): its factorization gives a zero column for a pivot at
//! most 1e-14 of its largest diagonal entry (zero in exact arithmetic),
//! and only a singular P_0 with a first-stage state is an error. M_vv is
//! positive definite whenever the input weights are (R ≻ 0; a slack has
//! its s ≥ 0 row); should its factorization still break down, the input
//! block's diagonal is shifted by 1e-12·max|diag| once and the breakdown
//! counted (never seen on the test problems).
//!
//! Each stage's factorization is one left-looking Cholesky sweep over M_k:
//! its input columns give L_k and, below it, K_kᵀ; its ξ columns continue
//! into the factor of the Schur complement P_k (zero pivots for the
//! directions P_k does not weigh). The stage blocks are stored padded to
//! whole 4-lane columns (see `stage_data.rs`) and the kernels are direct
//! loops four lanes wide, with the column sums of a product held in
//! registers: at the stage sizes of MPC problems (d of 5 to 20) general
//! kernels spend more on dispatch and remainders than on arithmetic
//! (measured: faer's products and Cholesky factorization, which these
//! loops replaced, left the aircraft's cold solve 17 % slower). Stages
//! whose product passes 16³ multiply–adds use faer's product. Short
//! copies and fills of stage vectors (up to 16 entries) are fixed-size
//! moves inlined at the call: a plain copy loop becomes a call to memcpy,
//! which costs more than the copy at these sizes. Likewise the per-side
//! passes of an iteration (weights, biases, step bounds, Δy) are flat
//! sweeps over the sides, a row's sums gathered by row, not a loop per
//! row over its one or two sides. Every buffer is made at setup, so
//! `solve` allocates nothing.
//!
//! # Iteration and stopping test
//! Exactly `newton-pd`'s (see [`super::newton::pdip`]): residuals
//! `r_d = Pz + q + Aᵀy`, `r_p` in slack form, `r_eq`; predictor with the
//! affine target, centering `σ = (μ_aff/μ)³`, corrector with Mehrotra's
//! second-order term on the same factorization; one step
//! `α = min(1, 0.99·α_max)` for primal and dual. It stops with `solved` when
//! `‖r_p‖∞ ≤ tol·(1 + ‖Az‖∞)`, `‖r_d‖∞ ≤ tol·(1 + max(‖Pz‖∞, ‖q‖∞, ‖Aᵀy‖∞))`,
//! `sᵀλ ≤ tol·max(1, |f|)` and `|f_primal − f_dual| ≤ tol·max(1, |f|)`, in
//! the units of the QP (no equilibration: a row or column scaling would
//! break the unit next-state coefficients of the dynamics), and with
//! `solved_inaccurate` for the same test at `√tol` at a limit.
//!
//! The factorization also solves the predictor: each stage's backward
//! vector step runs right after its factors are made, in the same sweep.
//!
//! # Centrality correctors
//! When the Mehrotra step is short (below 0.9), a **Gondzio centrality
//! corrector** may follow: the products `s_j λ_j` at a step 0.2 longer are
//! moved into the box `[0.1, 10]·σμ`, the Newton system is solved for that
//! change alone (zero residuals, the iteration's factorization: one more
//! solve), and the sum is kept when its step gains at least a tenth of the
//! aim. By default ([`RiccatiIpmSettings::centrality_correctors`] `= None`)
//! one corrector is allowed per iteration when the stage blocks make the
//! factorization at least four times a solve's cost (counted in the
//! kernels' multiply–adds: it grows with the stage size n_v + n_ξ), none
//! otherwise: a corrector is worth its solve only when it saves some of a
//! dearer factorization. Measured: on the oscillating masses (12 states,
//! 3 inputs) the cold solve needs 7 iterations instead of 9 from N = 50 on;
//! on 350 random and ill-conditioned problems with 1 to 6 states (blocks
//! too small, so mostly no corrector) the instructions executed grow by
//! 0.6 % and 1.7 % (Valgrind counts), against 6 % and 8 % with a corrector
//! wherever a step is short.
//!
//! # Infeasibility
//! Every iteration the multipliers and their step are tested as
//! certificates of primal infeasibility, the iterate and its step as
//! certificates of dual infeasibility, with the checks shared with
//! `newton-pd` (see `backends/certificates.rs`): a reported
//! `primal_infeasible` always comes with a checked certificate in `y`.
//!
//! # Polishing and the early end
//! With [`CommonSettings::polish`](crate::CommonSettings::polish) (the
//! default) the answer is polished as `newton-pd`'s is — active-set guess,
//! exact solve of the equality-constrained QP of that guess, kept only when
//! it passes the shared acceptance test at `tol`, at most four guesses —
//! but the reduced system is solved through the same Riccati recursion
//! (the active rows as penalties, then iterative refinement against the
//! unregularized system; see `polish.rs`): one factorization and two or
//! three solves, about one iteration. The same polish is tried on the
//! iterates: once the guessed active set has about settled (at most a
//! tenth of its sides changed since the previous iteration) and the
//! iterate passes the optimality test at 100 % (at once when every bound
//! row is a box: there the corrections are a primal–dual active-set
//! method that finds the active set from afar; with general rows such far
//! tries failed and cost their guesses, 8 % of the instructions on 350
//! random problems and a quarter of the quadrotor altitude model's cold
//! solve), a polished iterate that passes the acceptance test at `tol/100`
//! ends the solve as `solved` (at most two such tries per solve). With
//! general rows a try from an iterate that passes the test only above
//! 1e-2 solves its first guess alone: a right far guess needs no
//! correction (the quadrotor tracking sample ends after 3 iterations), and
//! the corrections of a wrong one did not settle on the measured problems
//! (−8.5 % instructions on the rate-limited aircraft and on the quadrotor
//! altitude model N = 100, −12 % on the formats example; the random sets
//! within 0.2 %); such a single guess whose first solve clearly violates
//! an inactive side (by 1e-3 of |Az|) is given up at once. From an
//! iterate that passes the test at 1e-3 a try needs no settled guess (its
//! corrections find the rest): the rate-limited aircraft and the
//! quadrotor altitude model then end an iteration or two sooner. On the
//! quadrotor this ends
//! a cold solve after 3 iterations instead of 7, on the aircraft after 1
//! instead of 8–10 (the corrections of the guess then act as a
//! primal–dual active-set method), and warm-started closed-loop steps
//! mostly after one iteration; the inputs are exact to the last digits
//! (within 1e-11 of an independent solve at 1e-12 on the closed loops of
//! the tests, against 3e-7 for the unpolished answer at the default tol).
//!
//! # Warm start
//! [`QpSolver::warm_start`](crate::QpSolver::warm_start)`(z, y)` (e.g. the
//! controller's previous plan and multipliers shifted one step) sets the
//! start of the next solve: z and the dynamics multipliers as given, the
//! slacks `s = h − A_i z` and multipliers `λ_u = y⁺`, `λ_l = y⁻` of each
//! side, each clipped to at least `warm_start_margin` (default 1e-3) so
//! that the start lies inside s, λ > 0. A warm-started solve that ends
//! `numerical_error` (steps cut to nothing: a start far from the new
//! problem's central path, such as the certificate an infeasible previous
//! solve returned) runs once more from the cold start; its iterations
//! count both.
//!
//! # Equality stage rows
//! A stage row with `l = u` is refused (`Unsupported`, at setup and on an
//! update): as two inequality sides, both slacks go to zero together and
//! their weights λ/s grow without bound (past 1e15 at μ = 1e-7 on a test
//! chain), so the recursion loses every digit. Equalities belong in the
//! dynamics rows. The sparse MPC formulation has none otherwise (and no
//! descriptor at all when `move_blocking` joins steps).
//!
//! # Performance
//! Criterion medians, solve only, one cold solve of the same sparse QP at
//! the default settings (polishing on for both interior points;
//! `cargo bench --bench riccati_ipm -- --warm-up-time 1 --measurement-time 3`,
//! shared 2-core machine, one run):
//!
//! | problem | N | riccati-ipm | newton-pd | clarabel | vs newton-pd |
//! | --- | ---: | ---: | ---: | ---: | ---: |
//! | quadrotor (`uav_state_tracking`) | 30 | 180 µs | 836 µs | 917 µs | 4.6× |
//! | quadrotor | 100 | 430 µs | 2.01 ms | 3.23 ms | 4.7× |
//! | aircraft (`aircraft_ts005_input_bounds`) | 30 | 246 µs | 2.64 ms | 3.47 ms | 10.7× |
//! | aircraft | 100 | 1.23 ms | 8.27 ms | 9.34 ms | 6.7× |
//! | masses (`oscillating_masses_N15`) | 30 | 2.24 ms | 12.6 ms | 14.9 ms | 5.6× |
//! | masses | 100 | 6.91 ms | 48.7 ms | 53.2 ms | 7.1× |
//!
//! (The machine is shared with other work: the same binaries run at one
//! of two speeds about 1.6× apart, switching within minutes; this run
//! was at the slower one, e.g. 108 µs, 487 µs and 546 µs for the first row
//! at the faster. The ratios within a run are what compare.)
//!
//! On the bench's own paper models, whose stage blocks are small (d = 5
//! and 11), the margin is smaller. Instructions executed per cold solve
//! (Valgrind, the same binary): the §6.1 aircraft with rate limits
//! N = 30 4.67 million against newton-pd's 20.3 million (4.3×), the §6.2
//! quadrotor altitude model (3 states, 1 input, rate and output rows)
//! N = 40 2.78 against 11.6 million (4.2×); at N = 100 16.2 and 7.74
//! million. The bench report (`mpc-bench bench --suite paper`, a fresh
//! setup and its cold solve per repeat, 20 repeats), two runs: aircraft
//! N = 30 0.79 ms against 2.94–2.97 ms (3.7×), quadrotor altitude N = 40
//! 0.47 ms against 1.70–1.72 ms (3.6×); six runs of the previous build on
//! a loaded day gave 3.4–3.9× and 3.3–3.6×.
//! What took them off: the padded lane kernels (see the Riccati recursion
//! above; the aircraft from 8.3 to 6.7 million), one guess per far early
//! polish (to 6.2 million), the flat per-side passes (−5 % and −9 %), the
//! inlined short copies, a single far guess given up as soon as its first
//! solve violates an inactive side clearly (−5 % on the aircraft: its far
//! try at the third iteration fails), the acceptance test of a polished
//! point from the refinement's own stage products (and the summary from
//! it), and the early polish from an unsettled guess near the solution
//! (−11 % and −12 %). What remains is spread over the recursion's
//! per-stage steps (a few dozen short loops per stage), none above a few
//! percent of a solve.
//!
//! Closed loop (`mpc-bench scenario`, warm-started, median per step, one
//! run): the quadrotor tracking 34.0 µs (Clarabel 357 µs, 10.5×), the
//! aircraft 65.2 µs (Clarabel 914 µs, 14×), one iteration per step at the
//! median (`docs/scenarios`).
//!
//! Time against N on the masses (N = 10, 20, 50, 100, 200, 500, 1000), the
//! exponent p of t ≈ c·N^p fitted on the medians of the report of
//! `mpc-bench bench --full --suite scaling` (a fresh setup and its solve
//! per repeat, the horizons timed in interleaved rounds): three full runs
//! 1.02, 1.02 and 1.02 (R² 0.999–1.000; N = 10 0.29–0.31 ms, N = 1000
//! 32.9–34.9 ms), six runs of `riccati-ipm` alone 1.07 (N = 500 slow in
//! most rounds, R² 0.995), 1.03, 1.05, 1.02, 1.02 and 1.02 (the first of
//! the last three at the slower speed throughout: N = 10 0.48 ms, N = 1000
//! 54 ms). Timed horizon after horizon, as
//! the suite did before, five runs gave 1.06, 0.86, 1.06, 0.90 and 1.05:
//! the machine switches between two speeds about 1.6× apart, and a switch
//! midway bent the fit either way. `cargo bench --bench riccati_ipm`
//! (re-solves of set-up solvers; its fit from its own interleaved rounds)
//! fits 1.037: 4.05 µs per stage and iteration at N = 10, 4.27 at N = 20,
//! 4.63–4.83 from N = 50 to 500 and 5.02 at N = 1000, 7 iterations at
//! every N; timed horizon after horizon, as criterion's groups run, the
//! same re-solves had fitted 1.055 and 1.074. Two causes, measured apart:
//! * **The work**, in instructions per cold solve (Valgrind): 329 thousand
//!   per stage at N = 10, 359 at N = 20, 403 at N = 50 and 393–405 from
//!   N = 100 to 1000 (3.29 million at N = 10, 393 million at N = 1000);
//!   fitted, p = 1.033. Flat from N = 50 on; the step from N = 10 to 50 is
//!   the problem's own change (the horizon shorter than the masses'
//!   settling: 39 active sides at N = 20, 120 from N = 100 on): the
//!   iterates' steps are shorter (0.73–0.85 against 0.86–0.91), so three
//!   to four more centrality correctors are kept and the first polishing guess
//!   holds a few sides wrongly active (its correction is a second guess).
//!   With the refinement no longer spending a round on a residual at
//!   rounding level (its level grows with N), N = 1000 takes 4 solves of
//!   the polish instead of 6; the fit was 1.049 before.
//! * **Memory**: the iterates, the per-side arrays and the factors are
//!   about 10–18 KB per stage (counted from the arrays; 10–18 MB at
//!   N = 1000), streamed by some
//!   twenty passes per iteration; past N ≈ 200 they leave the 1.25 MB L2.
//!   Re-solves of set-up solvers timed in interleaved rounds (15 rounds,
//!   three runs) take per stage 25.6–26.9 µs at N = 10, 30.5–31.8 from
//!   N = 50 to 200 and 32.0–33.7 at N = 1000, fits 1.037, 1.043 and 1.037:
//!   the memory part is a few percent, at N = 1000. The first solve after
//!   a setup costs more than a re-solve: 2–3 % at N = 10, 14 % at
//!   N = 1000 (its memory touched the first time).
//!   Cachegrind (a 2 MB last level) counts about 4 100 missed lines per
//!   stage and solve at N = 1000, spread over the Riccati solves, the
//!   direction, bias and residual passes and the factorization (none
//!   above a quarter).
//!
//! So p ≤ 1.05 holds in the report, with little margin: what would give
//! more is less memory streamed per iteration at large N — the per-side
//! passes fused into the Riccati sweeps (each stage's sides handled while
//! its factors are in cache) and a compact (lower-triangular) cost-to-go
//! factor; each side already packs its row and sign in 32 bits (−10.7 %
//! last-level misses at N = 1000).
//! Where the work does not depend on N the method is linear: stages with
//! equal blocks (time-invariant dynamics and weights) read one copy of
//! them, the solves read only the compact factors L_k, K_k and the
//! cost-to-go factor, the predictor's solve shares the factorization's
//! sweep, each per-side pass is one flat sweep, and a polishing
//! guess refactors only the stages up to its last active row.
//!
//! ```
//! use qp_backends::backends::riccati_ipm::{RiccatiIpmBackend, RiccatiIpmSettings};
//! use qp_backends::{CscMatrix, Qp, QpSolver, Stage, StageStructure, Status};
//!
//! // min ½(v² + x²) with x = 2 + v (x the next stage's state) and v ≥ −0.5.
//! let p = CscMatrix::identity(2);
//! let a = CscMatrix::from_triplets("A", 2, 2, &[0, 1, 0], &[0, 0, 1], &[-1.0, 1.0, 1.0])?;
//! let qp = Qp::new(p, vec![0.0; 2], 0.0, a, vec![2.0, -0.5], vec![2.0, f64::INFINITY])?
//!     .with_stages(StageStructure::new(vec![
//!         Stage { state: vec![], inputs: vec![0], dynamics: vec![0], rows: vec![1] },
//!         Stage { state: vec![1], inputs: vec![], dynamics: vec![], rows: vec![] },
//!     ])?)?;
//! let mut solver = RiccatiIpmBackend::setup(&qp, RiccatiIpmSettings::default())?;
//! let summary = solver.solve()?;
//! assert_eq!(summary.status, Status::Solved);
//! // Unconstrained optimum v = −1 violates v ≥ −0.5: v = −0.5, x = 1.5.
//! let z = solver.solution().z;
//! assert!((z[0] + 0.5).abs() < 1e-7 && (z[1] - 1.5).abs() < 1e-7);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod backend;
mod ipm;
mod kernels;
mod riccati;
mod settings;
mod stage_data;

pub use backend::RiccatiIpmBackend;
pub use settings::RiccatiIpmSettings;
