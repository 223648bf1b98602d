//! `riccati-ipm` on the sparse MPC formulation, against independent
//! solutions:
//!
//! * closed loops with warm start (the `uav-tracking` and `aircraft`
//!   scenarios of `mpc-bench scenario`, and the `uav_state_tracking` and
//!   `aircraft_ts005_input_bounds` samples run in a loop, 150 steps each):
//!   every step's first input equals newton-pd's at tol 1e-12 on the same
//!   QP within 1e-7; the iterations per step are reported, warm and cold
//!   (`cargo test --release --test riccati_ipm -- --nocapture`; the table is
//!   also written to `target/riccati_ipm_closed_loop.md`);
//! * an update of one stage of time-invariant dynamics (whose stages share
//!   one copy of their blocks) against a fresh setup and Clarabel;
//! * the centrality correctors: on by default where the stage blocks make
//!   the factorization dear (the masses), off where they do not (the soft
//!   double integrator); fewer iterations on the masses at N = 100, the same
//!   optimum as plain Mehrotra and Clarabel;
//! * the early polish on box rows alone: the aircraft with input bounds
//!   ends its cold solve after one or two iterations, at Clarabel's optimum;
//! * stages larger than the MPC samples' (12 to 20 states, 4 to 8 inputs,
//!   padded stage sizes 20 to 32: the widest register blocks of the lane
//!   kernels, faer's products, the column-by-column fallback): newton-pd's
//!   first input within 1e-7 and Clarabel's optimum, and infeasibility
//!   reported with Clarabel when the state bounds are tight;
//! * a warm start from the answer of an infeasible solve (its certificate)
//!   on a perturbed x₀: restarted cold when it stalls, infeasibility
//!   reported as Clarabel reports it.

use std::fmt::Write as _;
use std::path::Path;

use mpc_engine::mpc_bench::commands::scenario::{aircraft_problem, uav_prediction, uav_problem};
use mpc_engine::mpc_qp::{
    Controller, ControllerOptions, Formulation, MpcFormulation, MpcProblem, StepOutcome,
};
use mpc_engine::qp_backends::{Backend, CommonSettings, Status};

fn sample(name: &str) -> MpcProblem {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/problems")
        .join(format!("{name}.json"));
    MpcProblem::from_json_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The first input of an independent solve of `qp` by newton-pd at tol 1e-12.
fn reference_u0(qp: &mpc_engine::qp_backends::Qp, m: usize) -> Vec<f64> {
    let settings = CommonSettings {
        tol: 1e-12,
        max_iter: Some(200),
        ..CommonSettings::default()
    };
    let mut solver = Backend::NewtonPd.setup(qp, &settings).expect("setup");
    let summary = solver.solve().expect("solve");
    assert!(
        summary.status.has_solution(),
        "newton-pd at 1e-12: {}",
        summary.status
    );
    solver.solution().z[..m].to_vec()
}

/// A reference window set at every step: `window(k, j, r)` writes r_{k+j}.
type Window<'a> = &'a dyn Fn(usize, usize, &mut [f64]);

/// Iteration statistics of a closed loop.
struct LoopStats {
    iterations: Vec<usize>,
    worst_u: f64,
}

/// Runs `steps` closed-loop steps of `pb` on its own model with riccati-ipm
/// at tolerance `tol` (warm start on or off); `window(k, j, r)` sets the
/// reference window when given. Every step's first input is compared with
/// an independent solve of the same QP; with `check`, within 1e-7.
fn closed_loop(
    pb: &MpcProblem,
    steps: usize,
    tol: f64,
    warm: bool,
    check: bool,
    window: Option<Window<'_>>,
) -> LoopStats {
    let options = ControllerOptions {
        warm_start: warm,
        ..ControllerOptions::for_backend(Backend::RiccatiIpm)
    };
    let mut ctrl = Controller::with_options(
        pb,
        Formulation::Sparse,
        Backend::RiccatiIpm,
        &CommonSettings {
            tol,
            ..CommonSettings::default()
        },
        options,
    )
    .expect("controller");
    let (n, m) = (pb.n(), pb.m());
    let mut x = pb.x0.as_slice().to_vec();
    let mut u = vec![0.0; m];
    let mut stats = LoopStats {
        iterations: Vec::new(),
        worst_u: 0.0,
    };
    for k in 0..steps {
        if let Some(w) = window {
            ctrl.set_references_with(&mut |j, r| w(k, j, r)).unwrap();
        }
        let report = ctrl.step_into(&x, &mut u).expect("a finite state");
        assert_eq!(report.status, Status::Solved, "{} step {k}", pb.name);
        assert_eq!(report.outcome, StepOutcome::Solved);
        stats.iterations.push(report.iterations);
        {
            let want = reference_u0(ctrl.formulation().qp(), m);
            let got = ctrl.plan_input(0).unwrap();
            let diff = got
                .iter()
                .zip(&want)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            stats.worst_u = stats.worst_u.max(diff);
            assert!(
                !check || diff <= 1e-7,
                "{} step {k}: u0 {got:?} vs independent {want:?} ({diff:.2e})",
                pb.name
            );
        }
        let (a, b) = (&pb.model.a, &pb.model.b);
        let next: Vec<f64> = (0..n)
            .map(|i| {
                (0..n).map(|j| a[(i, j)] * x[j]).sum::<f64>()
                    + (0..m).map(|j| b[(i, j)] * u[j]).sum::<f64>()
            })
            .collect();
        x = next;
    }
    stats
}

fn mean(v: &[usize]) -> f64 {
    v.iter().sum::<usize>() as f64 / v.len() as f64
}

#[test]
fn closed_loops_with_warm_start_match_an_independent_solve() {
    let uav_window = |k: usize, j: usize, r: &mut [f64]| r[0] = uav_prediction(k, j);
    let cases: Vec<(&str, MpcProblem, Option<Window<'_>>)> = vec![
        (
            "scenario uav-tracking",
            uav_problem(150).unwrap(),
            Some(&uav_window),
        ),
        ("scenario aircraft", aircraft_problem().unwrap(), None),
        ("uav_state_tracking", sample("uav_state_tracking"), None),
        (
            "aircraft_ts005_input_bounds",
            sample("aircraft_ts005_input_bounds"),
            None,
        ),
    ];
    let mut md = String::from(
        "| closed loop (150 steps) | tol | warm: mean | median | max | cold: mean | median | max | saved | max abs(u0 − ref) |\n| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n",
    );
    let stat = |v: &[usize]| {
        let mut s = v.to_vec();
        s.sort_unstable();
        (mean(v), s[s.len() / 2], *s.last().unwrap())
    };
    for (label, pb, window) in &cases {
        // Checked at tol 1e-10; the default tol 1e-8 (reported only) leaves
        // input errors up to ~1e-6 where the cost is flat in u (Clarabel at
        // 1e-10 and newton-pd at 1e-8 likewise differ by 1e-7 there).
        for (tol, check) in [(1e-10, true), (1e-8, false)] {
            let warm = closed_loop(pb, 150, tol, true, check, *window);
            let cold = closed_loop(pb, 150, tol, false, false, *window);
            let (wm, wmed, wmax) = stat(&warm.iterations);
            let (cm, cmed, cmax) = stat(&cold.iterations);
            let _ = writeln!(
                md,
                "| {label} | {tol:.0e} | {wm:.2} | {wmed} | {wmax} | {cm:.2} | {cmed} | {cmax} | {:.0}% | {:.1e} |",
                100.0 * (1.0 - wm / cm),
                warm.worst_u
            );
            println!(
                "{label} (tol {tol:.0e}): iterations per step, warm {:?}",
                warm.iterations
            );
        }
    }
    println!("{md}");
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/riccati_ipm_closed_loop.md");
    let _ = std::fs::create_dir_all(out.parent().unwrap());
    let _ = std::fs::write(&out, &md);
}

/// Time-invariant dynamics let every stage read one copy of its blocks; an
/// update that changes one stage's dynamics (and the P block of another)
/// must end that sharing for them: the updated solve equals a fresh setup
/// of the changed QP, bit for bit, and differs from the unchanged one.
#[test]
fn an_update_of_one_stage_equals_a_fresh_setup() {
    use mpc_engine::mpc_qp::build;
    let f = build(&sample("oscillating_masses_N15"), Formulation::Sparse).unwrap();
    let qp = f.qp().clone();
    let stages = qp.stages().expect("the sparse form has stages").stages();
    let (dyn_rows, p_cols) = (&stages[3].dynamics, &stages[5].inputs);
    let settings = CommonSettings::default();
    let mut solver = Backend::RiccatiIpm.setup(&qp, &settings).unwrap();
    let before = solver.solve().unwrap();
    let a = qp.a();
    let mut av = a.nzval.clone();
    for j in 0..a.ncols {
        for k in a.colptr[j]..a.colptr[j + 1] {
            // The unit next-state coefficients must stay 1.
            if dyn_rows.contains(&a.rowval[k]) && av[k] != 1.0 {
                av[k] *= 0.9;
            }
        }
    }
    let p = qp.p();
    let mut pv = p.nzval.clone();
    for j in p_cols {
        for k in p.colptr[*j]..p.colptr[*j + 1] {
            pv[k] *= 3.0;
        }
    }
    let mut moved = qp.clone();
    moved.set_a_values(&av).unwrap();
    moved.set_p_values(&pv).unwrap();
    solver.update_a_values(&av).unwrap();
    solver.update_p_values(&pv).unwrap();
    let updated = solver.solve().unwrap();
    let mut fresh = Backend::RiccatiIpm.setup(&moved, &settings).unwrap();
    let reference = fresh.solve().unwrap();
    assert_eq!(updated.status, Status::Solved);
    assert_eq!(updated.objective, reference.objective);
    assert_eq!(solver.solution().z, fresh.solution().z);
    assert!((updated.objective - before.objective).abs() > 1e-6 * before.objective.abs());
    // And the changed QP's answer is the one an independent solver gives.
    let mut clarabel = Backend::Clarabel.setup(&moved, &settings).unwrap();
    let c = clarabel.solve().unwrap();
    assert!((c.objective - updated.objective).abs() <= 1e-9 * c.objective.abs().max(1.0));
}

/// The sample `name` with horizon `n`.
fn sample_with_horizon(name: &str, n: usize) -> MpcProblem {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/problems")
        .join(format!("{name}.json"));
    let mut doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    doc["horizon"] = n.into();
    MpcProblem::from_json(&doc).unwrap()
}

/// Solves `qp` with riccati-ipm at the default settings but for the
/// correctors: (status, iterations, objective, z).
fn solve_with_correctors(
    qp: &mpc_engine::qp_backends::Qp,
    correctors: Option<usize>,
) -> (Status, usize, f64, Vec<f64>) {
    use mpc_engine::qp_backends::backends::riccati_ipm::{RiccatiIpmBackend, RiccatiIpmSettings};
    use mpc_engine::qp_backends::QpSolver;
    let settings = RiccatiIpmSettings {
        centrality_correctors: correctors,
        ..RiccatiIpmSettings::default()
    };
    let mut solver = RiccatiIpmBackend::setup(qp, settings).unwrap();
    let s = solver.solve().unwrap();
    (
        s.status,
        s.iterations,
        s.objective,
        solver.solution().z.to_vec(),
    )
}

/// Asserts that Clarabel at tol 1e-10 finds the objective `objective` of
/// `qp` within 1e-9 relative.
fn assert_clarabel_agrees(qp: &mpc_engine::qp_backends::Qp, objective: f64) {
    let settings = CommonSettings {
        tol: 1e-10,
        ..CommonSettings::default()
    };
    let mut clarabel = Backend::Clarabel.setup(qp, &settings).unwrap();
    let c = clarabel.solve().unwrap();
    assert!(
        (c.objective - objective).abs() <= 1e-9 * c.objective.abs().max(1.0),
        "Clarabel {} vs {objective}",
        c.objective
    );
}

#[test]
fn centrality_correctors_save_iterations_where_the_factorization_is_dear() {
    use mpc_engine::mpc_qp::build;
    // The masses at N = 100: plain Mehrotra takes short steps (0.6–0.8)
    // for six iterations; the correctors lengthen them.
    let masses = sample_with_horizon("oscillating_masses_N15", 100);
    let f = build(&masses, Formulation::Sparse).unwrap();
    let plain = solve_with_correctors(f.qp(), Some(0));
    let auto = solve_with_correctors(f.qp(), None);
    assert_eq!(plain.0, Status::Solved);
    assert_eq!(auto.0, Status::Solved);
    assert!(
        auto.1 < plain.1,
        "iterations with correctors {} vs plain {}",
        auto.1,
        plain.1
    );
    // Both polished to the same optimum, which Clarabel confirms.
    let scale = plain.3.iter().fold(1.0f64, |a, v| a.max(v.abs()));
    let dz = plain
        .3
        .iter()
        .zip(&auto.3)
        .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
    assert!(dz <= 1e-10 * scale, "|z − z_plain| = {dz:e}");
    assert_clarabel_agrees(f.qp(), auto.2);

    // A double integrator: stage blocks of size 3, the factorization about
    // a solve's cost: no corrector by default, so the very same iterates.
    let small = build(&sample("soft_double_integrator"), Formulation::Sparse).unwrap();
    let plain = solve_with_correctors(small.qp(), Some(0));
    let auto = solve_with_correctors(small.qp(), None);
    assert_eq!((auto.0, auto.1), (plain.0, plain.1));
    assert_eq!(auto.3, plain.3);
    // Forced on, it still reaches the same optimum.
    let forced = solve_with_correctors(small.qp(), Some(2));
    assert_eq!(forced.0, Status::Solved);
    assert!((forced.2 - plain.2).abs() <= 1e-10 * plain.2.abs().max(1.0));
}

#[test]
fn on_box_rows_alone_the_early_polish_ends_a_cold_solve_from_afar() {
    use mpc_engine::mpc_qp::build;
    // The aircraft with input bounds only: every bound row a box, so the
    // early polish is tried after the first iteration, far from the
    // solution, and its corrections find the active set.
    for n in [30, 100] {
        let f = build(
            &sample_with_horizon("aircraft_ts005_input_bounds", n),
            Formulation::Sparse,
        )
        .unwrap();
        let (status, iterations, objective, _) = solve_with_correctors(f.qp(), None);
        assert_eq!(status, Status::Solved);
        assert!(iterations <= 2, "N = {n}: {iterations} iterations");
        assert_clarabel_agrees(f.qp(), objective);
    }
}

/// A deterministic MPC problem with `n` states and `m` inputs (entries
/// from a fixed linear congruential sequence), input, rate and state
/// bounds when `rates` is set, input and state bounds otherwise; the
/// states within ±`x_bound`.
fn large_problem(n: usize, m: usize, rates: bool, x_bound: f64) -> MpcProblem {
    let mut s = 0x2545_f491_4f6c_dd1du64;
    let mut next = move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) - 0.5
    };
    let a: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            (0..n)
                .map(|j| 0.1 * next() + if i == j { 0.95 } else { 0.0 })
                .collect()
        })
        .collect();
    let b: Vec<Vec<f64>> = (0..n).map(|_| (0..m).map(|_| next()).collect()).collect();
    let x0: Vec<f64> = (0..n).map(|_| 4.0 * next()).collect();
    let mut constraints = serde_json::json!({
        "u_min": vec![-0.5; m], "u_max": vec![0.5; m],
        "x_min": vec![-x_bound; n], "x_max": vec![x_bound; n],
    });
    let mut doc = serde_json::json!({
        "format": "mpc-problem/1",
        "name": format!("large_n{n}_m{m}"),
        "model": { "A": a, "B": b },
        "horizon": 10,
        "cost": { "Q": { "diag": vec![1.0; n] }, "R": { "diag": vec![0.1; m] } },
        "x0": x0,
    });
    if rates {
        constraints["du_min"] = vec![-0.2; m].into();
        constraints["du_max"] = vec![0.2; m].into();
        doc["u_prev"] = vec![0.0; m].into();
    }
    doc["constraints"] = constraints;
    MpcProblem::from_json(&doc).unwrap()
}

#[test]
fn large_stage_blocks_agree_with_independent_solvers() {
    use mpc_engine::mpc_qp::build;
    // Padded stage sizes d̂ of 20 (the lane kernels' widest register
    // blocks), 20 with faer's products (d̂·n_ξ² past 16³), and 32 with
    // both faer's products and the kernels' column-by-column fallback.
    // The inputs saturate (|u| ≤ 0.5) while the states stay inside ±20.
    for (n, m, rates) in [(12, 8, false), (16, 4, false), (20, 6, true)] {
        let pb = large_problem(n, m, rates, 20.0);
        let f = build(&pb, Formulation::Sparse).unwrap();
        let (status, _, objective, z) = solve_with_correctors(f.qp(), None);
        assert_eq!(status, Status::Solved, "n = {n}, m = {m}");
        assert_clarabel_agrees(f.qp(), objective);
        let u0 = reference_u0(f.qp(), m);
        let du = u0
            .iter()
            .zip(&z)
            .fold(0.0f64, |a, (r, x)| a.max((r - x).abs()));
        assert!(du <= 1e-7, "n = {n}, m = {m}: |u0 − newton-pd's| = {du:e}");
        // States within ±0.5 from x₀ up to ±2 with |u| ≤ 0.5: infeasible,
        // as Clarabel finds too.
        let f = build(&large_problem(n, m, rates, 0.5), Formulation::Sparse).unwrap();
        let (status, ..) = solve_with_correctors(f.qp(), None);
        assert_eq!(status, Status::PrimalInfeasible, "n = {n}, m = {m}, tight");
        let mut clarabel = Backend::Clarabel
            .setup(f.qp(), &CommonSettings::default())
            .unwrap();
        assert_eq!(clarabel.solve().unwrap().status, Status::PrimalInfeasible);
    }
}

#[test]
fn a_polished_solve_reports_the_evaluation_of_its_point_to_rounding() {
    use mpc_engine::mpc_qp::build;
    // The summary of a polished point takes its objective and residuals
    // from the polish's acceptance test, evaluated with the stage blocks'
    // products: they must be those of the point returned, computed afresh
    // from the QP's A and P (the same sums in another order: equal up to
    // rounding).
    for (name, n) in [
        ("aircraft_ts005_input_bounds", 30),
        ("formats_example", 10),
        ("oscillating_masses_N15", 15),
    ] {
        let f = build(&sample_with_horizon(name, n), Formulation::Sparse).unwrap();
        let qp = f.qp();
        let mut solver = Backend::RiccatiIpm
            .setup(qp, &CommonSettings::default())
            .unwrap();
        let summary = solver.solve().unwrap();
        assert_eq!(summary.status, Status::Solved, "{name}");
        assert!(summary.polished, "{name}: not polished");
        let sol = solver.solution();
        let (objective, res) =
            qp.evaluate_with(sol.z, sol.y, &mut vec![0.0; qp.n()], &mut vec![0.0; qp.m()]);
        let rounding = 1e-13 * (1.0 + qp.q().iter().fold(0.0f64, |m, v| m.max(v.abs())));
        assert!(
            (summary.objective - objective).abs() <= 1e-14 * objective.abs().max(1.0),
            "{name}: objective {} against {objective}",
            summary.objective
        );
        for (what, got, fresh) in [
            ("primal", summary.primal_residual, res.primal),
            ("dual", summary.dual_residual, res.dual),
        ] {
            assert!(
                (got - fresh).abs() <= rounding && fresh <= rounding,
                "{name}: {what} residual {got:e} against {fresh:e}"
            );
        }
    }
}

/// `tests/data/infeasible/random_soft_output_32.json` (rate and input
/// bounds, soft output bounds and hard state bounds that no trajectory
/// meets): solved cold, then x₀ perturbed as the bench harness does and the
/// solve warm-started from the cold answer (y a normalized certificate).
/// That start cut every step to about 1e-10 and ended `numerical_error`;
/// the stalled warm start now restarts cold, and the answer is Clarabel's.
#[test]
fn a_stalled_warm_start_restarts_cold() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/infeasible/random_soft_output_32.json");
    let pb = MpcProblem::from_json_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let mut f = mpc_engine::mpc_qp::MpcQp::build(&pb, Formulation::Sparse).unwrap();
    let settings = CommonSettings::default();
    let mut solver = Backend::RiccatiIpm.setup(f.qp(), &settings).unwrap();
    assert_eq!(solver.solve().unwrap().status, Status::PrimalInfeasible);
    let (z0, y0) = {
        let v = solver.solution();
        (v.z.to_vec(), v.y.to_vec())
    };
    let x1 = mpc_engine::mpc_bench::harness::run::perturbed_x0(&pb.x0);
    f.update_x0(x1.as_slice()).unwrap();
    solver.update_q(f.qp().q()).unwrap();
    solver.update_bounds(f.qp().l(), f.qp().u()).unwrap();
    solver.warm_start(&z0, &y0).unwrap();
    let warm = solver.solve().unwrap().status;
    let mut clarabel = Backend::Clarabel.setup(f.qp(), &settings).unwrap();
    let reference = clarabel.solve().unwrap().status;
    assert_eq!(reference, Status::PrimalInfeasible);
    assert_eq!(warm, reference);
}
