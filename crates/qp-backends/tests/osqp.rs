//! The OSQP backend (cargo feature `osqp`): the shared QP references, the
//! Maros–Meszaros subset with n + m ≤ 2000, statuses, warm start, updates
//! against fresh setups, and input validation.
//!
//! # Tolerances
//! OSQP is a first-order method; its advertised accuracy is its stopping
//! test. At `tol = 1e-9` (`eps_abs = eps_rel = 1e-9`) a `solved` point has
//! * `‖Az − w‖∞ ≤ tol·(1 + max(‖Az‖∞, ‖w‖∞))` with `w ∈ [l, u]`, so our
//!   primal residual (distance of Az to the box) is at most `tol·(1 + ‖Az‖∞)`
//!   up to one ulp-level term;
//! * `‖Pz + q + Aᵀy‖∞ ≤ tol·(1 + max(‖Pz‖∞, ‖Aᵀy‖∞, ‖q‖∞))`.
//!
//! Both bounds are re-checked here from our own residuals
//! ([`osqp_test_holds`]). On top, every `solved` Maros–Meszaros point
//! (polished or not; OSQP keeps a polished point only when its residuals are
//! smaller) is held to the pass test of `shared/data/qp/MANIFEST.md`:
//! `|f − f_ref| ≤ 1e-6·max(1, |f_ref|)`, the published optima having 8
//! significant digits. (HS268 and S268 come out at 5.7e-7: their published
//! optimum 5.7e-7 is itself that far from the true optimum 0.) The shared
//! references (unique, well-conditioned, computed at 1e-10) are held
//! tighter: solved with a successful polish, objective to 1e-8 relative, z
//! to 1e-6 in the ∞-norm. The problems that do not pass are listed in
//! [`STRUGGLES`] with their observed outcome, and that outcome is asserted.
#![cfg(feature = "osqp")]

use std::path::PathBuf;

use qp_backends::backends::osqp::{
    OsqpBackend, OsqpSettings, OsqpStatus, PolishOutcome, OSQP_DEFAULT_MAX_ITER, TIGHT_MAX_ITER,
};
use qp_backends::io::qp_from_json_str;
use qp_backends::{Backend, CommonSettings, CscMatrix, Qp, QpError, QpSolver, SolverError, Status};

/// A data file: `maros/...` from this crate's `tests/data`, the shared
/// sample problems from the workspace's `tests/data/problems`.
fn data(path: &str) -> PathBuf {
    match path.strip_prefix("maros/") {
        Some(file) => PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("tests/data/maros")
            .join(file),
        None => PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/data/problems"
        ))
        .join(path),
    }
}

fn read_qp(path: &str) -> Qp {
    let text = std::fs::read_to_string(data(path)).unwrap_or_else(|e| panic!("{path}: {e}"));
    qp_from_json_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn read_json(path: &str) -> serde_json::Value {
    let text = std::fs::read_to_string(data(path)).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0, |a: f64, x| a.max(x.abs()))
}

/// The accurate settings of the reference tests: tol 1e-9, polishing on.
fn accurate(max_iter: usize) -> OsqpSettings {
    OsqpSettings {
        common: CommonSettings {
            tol: 1e-9,
            max_iter: Some(max_iter),
            polish: true,
            ..CommonSettings::default()
        },
        ..OsqpSettings::default()
    }
}

/// OSQP's own stopping test at `tol`, re-checked from our residuals of the
/// returned `(z, y)`: `(primal ok, dual ok, primal, dual)`.
fn osqp_test_holds(qp: &Qp, z: &[f64], y: &[f64], tol: f64) -> (bool, bool, f64, f64) {
    let r = qp.residuals(z, y);
    let mut az = vec![0.0; qp.m()];
    qp.a().mul_add(z, &mut az);
    let mut pz = vec![0.0; qp.n()];
    qp.p().sym_upper_mul_add(z, &mut pz);
    let mut aty = vec![0.0; qp.n()];
    qp.a().tr_mul_add(y, &mut aty);
    let prim_scale = 1.0 + inf_norm(&az);
    let dual_scale = 1.0 + inf_norm(&pz).max(inf_norm(&aty)).max(inf_norm(qp.q()));
    // One part in 1e6 of slack for rounding between OSQP's and our sums.
    let slack = 1.0 + 1e-6;
    (
        r.primal <= tol * prim_scale * slack,
        r.dual <= tol * dual_scale * slack,
        r.primal / prim_scale,
        r.dual / dual_scale,
    )
}

// ---------------------------------------------------------------------------
// Shared references
// ---------------------------------------------------------------------------

#[test]
fn shared_qp_references_are_reached() {
    for name in ["qp_tiny", "qp_small_mixed_n8"] {
        let qp = read_qp(&format!("{name}.json"));
        let reference = read_json(&format!("{name}.ref.json"));
        assert_eq!(reference["status"], "solved", "{name}");
        let f_ref = reference["objective"].as_f64().expect("objective");
        let z_ref: Vec<f64> = reference["z"]
            .as_array()
            .expect("z")
            .iter()
            .map(|v| v.as_f64().expect("number"))
            .collect();
        let mut s = OsqpBackend::setup(&qp, accurate(OSQP_DEFAULT_MAX_ITER)).expect("setup");
        let sum = s.solve().expect("solve");
        assert_eq!(sum.status, Status::Solved, "{name}");
        assert_eq!(s.info().polish, PolishOutcome::Successful, "{name}");
        let sol = s.solution();
        let (p_ok, d_ok, pr, dr) = osqp_test_holds(&qp, sol.z, sol.y, 1e-9);
        assert!(p_ok && d_ok, "{name}: scaled residuals {pr:e} {dr:e}");
        assert!(
            (sum.objective - f_ref).abs() <= 1e-8 * f_ref.abs().max(1.0),
            "{name}: objective {} vs {f_ref}",
            sum.objective
        );
        let dz = sol
            .z
            .iter()
            .zip(&z_ref)
            .fold(0.0f64, |a, (x, r)| a.max((x - r).abs()));
        assert!(dz <= 1e-6, "{name}: |z - z_ref| = {dz:e}");
        assert!(sum.iterations >= 1 && sum.solve_time_s >= 0.0);
        assert!(sum.primal_residual.is_finite() && sum.dual_residual.is_finite());
    }
}

// ---------------------------------------------------------------------------
// Maros–Meszaros, n + m ≤ 2000
// ---------------------------------------------------------------------------

/// Iteration limit of the Maros–Meszaros run: OSQP's default (4000) is made
/// for `tol ≈ 1e-3`; at `tol = 1e-9` ADMM's linear rate needs many more.
const MM_MAX_ITER: usize = 100_000;

/// How a problem fails the pass test (status Solved, OSQP's stopping test
/// re-checked, objective within 1e-6 relative of the published optimum).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Struggle {
    /// Ends with this status (not Solved) within MM_MAX_ITER iterations.
    Status(Status),
    /// Solved, but the objective misses the published optimum by more than 1e-6 relative.
    Objective,
}

/// The Maros–Meszaros problems (n + m ≤ 2000) OSQP does not pass at tol 1e-9
/// with polishing and MM_MAX_ITER iterations, with the observed outcome.
/// The test asserts that each still fails exactly this way, so the list
/// stays true (remove an entry when OSQP starts passing it).
///
/// Why: ADMM converges linearly, at a rate set by the conditioning of the
/// scaled KKT system; 1e-9 is six orders below the accuracy OSQP is built
/// for. The Q* problems of Brunel (netlib LPs with a small quadratic term:
/// degenerate, badly scaled, rows with coefficients over many decades) and
/// PRIMALC* (hundreds of ρ updates: the residual ratio never settles) do not
/// reach 1e-9 in 100 000 iterations; QETAMACR and QFORPLAN only reach
/// OSQP's "inaccurate" level (10× the tolerance). Polishing cannot help:
/// OSQP polishes only a `solved` point.
const STRUGGLES: &[(&str, Struggle)] = &[
    ("PRIMALC1", Struggle::Status(Status::MaxIterations)),
    ("PRIMALC2", Struggle::Status(Status::MaxIterations)),
    ("PRIMALC5", Struggle::Status(Status::MaxIterations)),
    ("PRIMALC8", Struggle::Status(Status::MaxIterations)),
    ("QBANDM", Struggle::Status(Status::MaxIterations)),
    ("QBORE3D", Struggle::Status(Status::MaxIterations)),
    ("QBRANDY", Struggle::Status(Status::MaxIterations)),
    ("QCAPRI", Struggle::Status(Status::MaxIterations)),
    ("QE226", Struggle::Status(Status::MaxIterations)),
    ("QETAMACR", Struggle::Status(Status::SolvedInaccurate)),
    ("QFORPLAN", Struggle::Status(Status::SolvedInaccurate)),
    ("QGROW15", Struggle::Status(Status::MaxIterations)),
    ("QGROW7", Struggle::Status(Status::MaxIterations)),
    ("QPCBOEI2", Struggle::Status(Status::MaxIterations)),
    ("QSCAGR25", Struggle::Status(Status::MaxIterations)),
    ("QSCAGR7", Struggle::Status(Status::MaxIterations)),
    ("QSCFXM1", Struggle::Status(Status::MaxIterations)),
    ("QSCORPIO", Struggle::Status(Status::MaxIterations)),
    ("QSCTAP1", Struggle::Status(Status::MaxIterations)),
    ("QSHARE1B", Struggle::Status(Status::MaxIterations)),
    ("QSHARE2B", Struggle::Status(Status::MaxIterations)),
    ("QSTAIR", Struggle::Status(Status::MaxIterations)),
];

/// Solves one Maros–Meszaros problem: its report line, its observed
/// [`Struggle`] (`None` when it passes), and a failure message when OSQP's
/// `solved` does not hold up on our residuals.
fn solve_mm(name: &str, file: &str, f_ref: f64) -> (String, Option<Struggle>, Option<String>) {
    let qp = read_qp(&format!("maros/{file}"));
    let outcome = OsqpBackend::setup(&qp, accurate(MM_MAX_ITER)).and_then(|mut s| {
        let sum = s.solve()?;
        let sol = s.solution();
        let (ok, pr, dr) = if sum.status.has_solution() {
            let (p_ok, d_ok, pr, dr) = osqp_test_holds(&qp, sol.z, sol.y, 1e-9);
            (p_ok && d_ok, pr, dr)
        } else {
            (false, f64::NAN, f64::NAN)
        };
        Ok((sum, s.info().polish, ok, pr, dr))
    });
    match outcome {
        // No error is expected: an error fails the test through `failure`.
        Err(err) => (
            format!("{name:10} error {err}"),
            None,
            Some(format!("{name}: {err}")),
        ),
        Ok((sum, polish, test_ok, pr, dr)) => {
            let err = (sum.objective - f_ref).abs() / f_ref.abs().max(1.0);
            let line = format!(
                "{name:10} {:18} iters {:6} polish {polish:?} err {err:.1e} scaled res {pr:.1e} {dr:.1e}",
                sum.status.as_str(),
                sum.iterations,
            );
            if sum.status != Status::Solved {
                (line, Some(Struggle::Status(sum.status)), None)
            } else if !test_ok {
                let msg = format!("{name}: solved, but OSQP's stopping test fails on our residuals: {pr:e} {dr:e}");
                (line, None, Some(msg))
            } else if err > 1e-6 {
                (line, Some(Struggle::Objective), None)
            } else {
                (line, None, None)
            }
        }
    }
}

#[test]
fn maros_meszaros_small_subset() {
    let manifest = read_json("maros/manifest.json");
    let entries: Vec<(String, String, f64)> = manifest
        .as_array()
        .expect("manifest is a list")
        .iter()
        .filter(|e| e["n"].as_u64().expect("n") + e["m"].as_u64().expect("m") <= 2000)
        .map(|e| {
            (
                e["name"].as_str().expect("name").to_string(),
                e["file"].as_str().expect("file").to_string(),
                e["objective_ref"].as_f64().expect("objective_ref"),
            )
        })
        .collect();
    assert_eq!(
        entries.len(),
        67,
        "the n + m <= 2000 subset has 67 problems"
    );
    for (listed, _) in STRUGGLES {
        assert!(
            entries.iter().any(|e| e.0 == *listed),
            "{listed} is not in the subset"
        );
    }
    // The problems are independent: solve them on every core.
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results = std::sync::Mutex::new(Vec::new());
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(8);
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some((name, file, f_ref)) = entries.get(k) else {
                    break;
                };
                let r = solve_mm(name, file, *f_ref);
                results.lock().expect("no poisoned lock").push((k, r));
            });
        }
    });
    let mut results = results.into_inner().expect("no poisoned lock");
    results.sort_by_key(|r| r.0);
    let mut failures = Vec::new();
    for (k, (line, observed, failure)) in &results {
        println!("{line}");
        let name = &entries[*k].0;
        failures.extend(failure.clone());
        let expected = STRUGGLES.iter().find(|(s, _)| s == name).map(|&(_, k)| k);
        if *observed != expected {
            failures.push(format!(
                "{name}: observed {observed:?}, listed {expected:?}"
            ));
        }
    }
    assert_eq!(results.len(), 67);
    let passed = results
        .iter()
        .filter(|r| r.1 .1.is_none() && r.1 .2.is_none())
        .count();
    println!(
        "{passed} of 67 pass; {} listed as struggles",
        STRUGGLES.len()
    );
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

// ---------------------------------------------------------------------------
// A sparse MPC-like QP built by hand
// ---------------------------------------------------------------------------

/// A linear system `x⁺ = A x + B u` (dense, row-major) with box limits.
struct System {
    nx: usize,
    nu: usize,
    a: Vec<f64>,
    b: Vec<f64>,
    x_max: f64,
    u_max: f64,
}

/// The double integrator of `shared/problems/*double_integrator*`.
fn double_integrator() -> System {
    System {
        nx: 2,
        nu: 1,
        a: vec![1.0, 0.2, 0.0, 1.0],
        b: vec![0.02, 0.2],
        x_max: 2.0,
        u_max: 0.5,
    }
}

/// Three masses on springs, two forces, explicit Euler with step 0.1.
fn masses() -> System {
    let (k, c, dt) = (1.0, 0.1, 0.1);
    let (nm, nx, nu) = (3, 6, 2);
    let mut a = vec![0.0; nx * nx];
    for i in 0..nx {
        a[i * nx + i] = 1.0;
    }
    for i in 0..nm {
        a[i * nx + nm + i] += dt;
        a[(nm + i) * nx + i] -= 2.0 * k * dt;
        if i > 0 {
            a[(nm + i) * nx + i - 1] += k * dt;
        }
        if i + 1 < nm {
            a[(nm + i) * nx + i + 1] += k * dt;
        }
        a[(nm + i) * nx + nm + i] -= c * dt;
    }
    let mut b = vec![0.0; nx * nu];
    b[nm * nu] = dt; // force 0 on mass 0
    b[(nm + 2) * nu + 1] = dt; // force 1 on mass 2
    System {
        nx,
        nu,
        a,
        b,
        x_max: 4.0,
        u_max: 0.5,
    }
}

/// The sparse MPC QP: variables `(x_0..x_N, u_0..u_{N-1})`, cost
/// `Σ ½‖x_k‖² + ½·0.1‖u_k‖²`, rows: `x_0 = x0` (the first `nx` rows), the
/// dynamics as equalities, then boxes on `x_1..x_N` and `u`.
fn mpc_qp(sys: &System, horizon: usize, x0: &[f64]) -> Qp {
    let (nx, nu, n_h) = (sys.nx, sys.nu, horizon);
    let n = nx * (n_h + 1) + nu * n_h;
    let xi = |k: usize, i: usize| k * nx + i;
    let ui = |k: usize, j: usize| nx * (n_h + 1) + k * nu + j;
    let (mut pr, mut pc, mut pv) = (vec![], vec![], vec![]);
    for v in 0..n {
        pr.push(v);
        pc.push(v);
        pv.push(if v < nx * (n_h + 1) { 1.0 } else { 0.1 });
    }
    let p = CscMatrix::from_triplets("P", n, n, &pr, &pc, &pv).expect("P");
    let (mut ar, mut ac, mut av) = (vec![], vec![], vec![]);
    let (mut l, mut u) = (vec![], vec![]);
    let mut row = 0;
    for i in 0..nx {
        ar.push(row);
        ac.push(xi(0, i));
        av.push(1.0);
        l.push(x0[i]);
        u.push(x0[i]);
        row += 1;
    }
    for k in 0..n_h {
        for i in 0..nx {
            ar.push(row);
            ac.push(xi(k + 1, i));
            av.push(1.0);
            for j in 0..nx {
                if sys.a[i * nx + j] != 0.0 {
                    ar.push(row);
                    ac.push(xi(k, j));
                    av.push(-sys.a[i * nx + j]);
                }
            }
            for j in 0..nu {
                if sys.b[i * nu + j] != 0.0 {
                    ar.push(row);
                    ac.push(ui(k, j));
                    av.push(-sys.b[i * nu + j]);
                }
            }
            l.push(0.0);
            u.push(0.0);
            row += 1;
        }
    }
    for k in 1..=n_h {
        for i in 0..nx {
            ar.push(row);
            ac.push(xi(k, i));
            av.push(1.0);
            l.push(-sys.x_max);
            u.push(sys.x_max);
            row += 1;
        }
    }
    for k in 0..n_h {
        for j in 0..nu {
            ar.push(row);
            ac.push(ui(k, j));
            av.push(1.0);
            l.push(-sys.u_max);
            u.push(sys.u_max);
            row += 1;
        }
    }
    let a = CscMatrix::from_triplets("A", row, n, &ar, &ac, &av).expect("A");
    Qp::new(p, vec![0.0; n], 0.0, a, l, u).expect("MPC QP")
}

/// Moves the initial state of an MPC QP from [`mpc_qp`] to `x0`.
fn with_x0(qp: &Qp, nx: usize, x0: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let (mut l, mut u) = (qp.l().to_vec(), qp.u().to_vec());
    l[..nx].copy_from_slice(x0);
    u[..nx].copy_from_slice(x0);
    (l, u)
}

// ---------------------------------------------------------------------------
// Warm start
// ---------------------------------------------------------------------------

/// Settings for counting iterations exactly: the stopping test runs every
/// iteration (OSQP's default checks every 25, which rounds counts up).
fn counting(tol: f64) -> OsqpSettings {
    OsqpSettings {
        common: CommonSettings {
            tol,
            max_iter: Some(100_000),
            polish: true,
            ..CommonSettings::default()
        },
        check_termination: 1,
        ..OsqpSettings::default()
    }
}

/// Solves `qp`, changes it by `change`, then re-solves warm (same workspace,
/// warm start from the previous `(z, y)`) and cold (a fresh setup of the
/// changed problem). Returns `(warm, cold)` iteration counts.
fn warm_vs_cold(
    qp: &Qp,
    settings: OsqpSettings,
    change: &dyn Fn(&mut dyn QpSolver),
) -> (usize, usize) {
    let mut warm = OsqpBackend::setup(qp, settings).expect("setup");
    assert_eq!(warm.solve().expect("solve").status, Status::Solved);
    let (z, y) = (warm.solution().z.to_vec(), warm.solution().y.to_vec());
    change(&mut warm);
    warm.warm_start(&z, &y).expect("warm start");
    let w = warm.solve().expect("warm solve");
    assert_eq!(w.status, Status::Solved);
    let mut cold = OsqpBackend::setup(warm.qp(), settings).expect("setup");
    let c = cold.solve().expect("cold solve");
    assert_eq!(c.status, Status::Solved);
    let dz = warm
        .solution()
        .z
        .iter()
        .zip(cold.solution().z)
        .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
    assert!(dz <= 1e-5, "warm and cold solutions differ by {dz:e}");
    (w.iterations, c.iterations)
}

#[test]
fn warm_start_takes_no_more_iterations_than_cold() {
    let mut rows = Vec::new();
    for tol in [1e-6, 1e-9] {
        // MPC QPs: the initial state moves a little (the per-step change).
        for (name, sys, x0, dx) in [
            (
                "double integrator",
                double_integrator(),
                vec![-1.5, 0.5],
                vec![0.02, -0.01],
            ),
            (
                "three masses",
                masses(),
                vec![1.0, -0.5, 0.8, 0.0, 0.3, -0.2],
                vec![0.01; 6],
            ),
        ] {
            let qp = mpc_qp(&sys, 15, &x0);
            let nx = sys.nx;
            let x1: Vec<f64> = x0.iter().zip(&dx).map(|(a, b)| a + b).collect();
            let (l, u) = with_x0(&qp, nx, &x1);
            let (w, c) = warm_vs_cold(&qp, counting(tol), &|s| {
                s.update_bounds(&l, &u).expect("bounds")
            });
            rows.push((format!("{name}, x0 moved, tol {tol:e}"), w, c));
            // A small change of q (a tracking reference).
            let q: Vec<f64> = (0..qp.n()).map(|i| 0.01 * ((i % 5) as f64 - 2.0)).collect();
            let (w, c) = warm_vs_cold(&qp, counting(tol), &|s| s.update_q(&q).expect("q"));
            rows.push((format!("{name}, q changed, tol {tol:e}"), w, c));
        }
        // Small generic QPs: q moved by 1 % of (1 + |q_i|).
        for file in [
            "qp_small_mixed_n8.json",
            "maros/HS118.json",
            "maros/DUALC1.json",
            "maros/CVXQP2_S.json",
        ] {
            let qp = read_qp(file);
            let q: Vec<f64> = qp
                .q()
                .iter()
                .enumerate()
                .map(|(i, v)| v + 0.01 * (1.0 + v.abs()) * ((i % 3) as f64 - 1.0))
                .collect();
            let (w, c) = warm_vs_cold(&qp, counting(tol), &|s| s.update_q(&q).expect("q"));
            rows.push((format!("{file}, q changed, tol {tol:e}"), w, c));
        }
    }
    for (what, w, c) in &rows {
        println!("{what:50} warm {w:6} cold {c:6}");
    }
    for (what, w, c) in &rows {
        assert!(w <= c, "{what}: warm {w} > cold {c}");
    }
    // Warm start must pay somewhere, not just tie.
    assert!(rows.iter().filter(|(_, w, c)| w < c).count() * 2 >= rows.len());
}

// ---------------------------------------------------------------------------
// Updates against fresh setups
// ---------------------------------------------------------------------------

/// Solves the updated backend and a fresh setup of the same data and
/// compares: both solved; z within 1e-6·(1 + ‖z‖∞) and the objectives within
/// 1e-8 relative (two tol-1e-9 solutions of a strictly convex QP).
fn assert_matches_fresh(what: &str, updated: &mut OsqpBackend, settings: OsqpSettings) {
    let a = updated.solve().expect("solve after update");
    let mut fresh = OsqpBackend::setup(updated.qp(), settings).expect("fresh setup");
    let b = fresh.solve().expect("fresh solve");
    assert_eq!(a.status, Status::Solved, "{what}: updated");
    assert_eq!(b.status, Status::Solved, "{what}: fresh");
    let (za, zb) = (updated.solution().z, fresh.solution().z);
    let dz = za
        .iter()
        .zip(zb)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
    assert!(
        dz <= 1e-6 * (1.0 + inf_norm(zb)),
        "{what}: |z_updated - z_fresh| = {dz:e}"
    );
    assert!(
        (a.objective - b.objective).abs() <= 1e-8 * b.objective.abs().max(1.0),
        "{what}: objective {} vs fresh {}",
        a.objective,
        b.objective
    );
}

#[test]
fn updates_match_a_fresh_setup() {
    let settings = accurate(100_000);
    let sys = masses();
    let x0 = [1.0, -0.5, 0.8, 0.0, 0.3, -0.2];
    for (name, qp) in [
        ("qp_small_mixed_n8", read_qp("qp_small_mixed_n8.json")),
        ("three masses", mpc_qp(&sys, 15, &x0)),
    ] {
        let mut s = OsqpBackend::setup(&qp, settings).expect("setup");
        s.solve().expect("first solve");

        let q: Vec<f64> = (0..qp.n())
            .map(|i| qp.q()[i] + 0.1 * ((i % 4) as f64 - 1.5))
            .collect();
        s.update_q(&q).expect("update_q");
        assert_eq!(s.qp().q(), &q[..]);
        assert_matches_fresh(&format!("{name}: q"), &mut s, settings);

        // Bounds: shift every finite side by 0.05, keep l ≤ u and equalities.
        let l: Vec<f64> = qp.l().iter().map(|v| v - 0.05).collect();
        let u: Vec<f64> = qp
            .u()
            .iter()
            .zip(qp.l())
            .map(|(v, lo)| if v == lo { v - 0.05 } else { v + 0.05 })
            .collect();
        s.update_bounds(&l, &u).expect("update_bounds");
        assert_matches_fresh(&format!("{name}: bounds"), &mut s, settings);

        let av: Vec<f64> = qp
            .a()
            .nzval
            .iter()
            .enumerate()
            .map(|(k, v)| v * (1.0 + 0.02 * ((k % 5) as f64 - 2.0)))
            .collect();
        s.update_a_values(&av).expect("update_a_values");
        assert_eq!(s.qp().a().nzval, av);
        assert_matches_fresh(&format!("{name}: A values"), &mut s, settings);

        // P scaled by 1.5 stays positive semidefinite.
        let pv: Vec<f64> = qp.p().nzval.iter().map(|v| 1.5 * v).collect();
        s.update_p_values(&pv).expect("update_p_values");
        assert_matches_fresh(&format!("{name}: P values"), &mut s, settings);
    }
}

// ---------------------------------------------------------------------------
// Statuses
// ---------------------------------------------------------------------------

fn one_var(p: f64, q: f64, rows: &[(f64, f64)]) -> Qp {
    let pm = if p == 0.0 {
        CscMatrix::zeros(1, 1)
    } else {
        CscMatrix::from_triplets("P", 1, 1, &[0], &[0], &[p]).expect("P")
    };
    let m = rows.len();
    let a = CscMatrix::from_triplets(
        "A",
        m,
        1,
        &(0..m).collect::<Vec<_>>(),
        &vec![0; m],
        &vec![1.0; m],
    )
    .expect("A");
    Qp::new(
        pm,
        vec![q],
        0.0,
        a,
        rows.iter().map(|r| r.0).collect(),
        rows.iter().map(|r| r.1).collect(),
    )
    .expect("QP")
}

#[test]
fn infeasibility_is_detected() {
    for tol in [1e-6, 1e-8, 1e-9] {
        let settings = OsqpSettings {
            common: CommonSettings {
                tol,
                max_iter: Some(100_000),
                ..CommonSettings::default()
            },
            ..OsqpSettings::default()
        };
        // z ≤ 1 and z ≥ 2.
        let qp = one_var(1.0, 0.0, &[(f64::NEG_INFINITY, 1.0), (2.0, f64::INFINITY)]);
        let mut s = OsqpBackend::setup(&qp, settings).expect("setup");
        let sum = s.solve().expect("solve");
        assert_eq!(sum.status, Status::PrimalInfeasible, "tol {tol}");
        assert!(sum.objective.is_nan() && sum.primal_residual.is_nan());
        // The certificate: Aᵀδy = 0 and uᵀδy⁺ + lᵀδy⁻ < 0, here δy ∝ (1, −1).
        let dy = s.solution().y;
        assert!(
            dy[0] > 0.0 && dy[1] < 0.0 && (dy[0] + dy[1]).abs() <= 1e-6 * dy[0],
            "{dy:?}"
        );

        // The infeasible double integrator: x0 = (−4, 0) outside |x₁| ≤ 2 for every step.
        let qp = mpc_qp(&double_integrator(), 10, &[-4.0, 0.0]);
        let mut s = OsqpBackend::setup(&qp, settings).expect("setup");
        assert_eq!(
            s.solve().expect("solve").status,
            Status::PrimalInfeasible,
            "tol {tol}"
        );

        // min −z s.t. z ≥ 0: unbounded.
        let qp = one_var(0.0, -1.0, &[(0.0, f64::INFINITY)]);
        let mut s = OsqpBackend::setup(&qp, settings).expect("setup");
        let sum = s.solve().expect("solve");
        assert_eq!(sum.status, Status::DualInfeasible, "tol {tol}");
        assert!(
            s.solution().z[0] > 0.0,
            "the certificate is a ray of decrease"
        );
    }
}

#[test]
fn iteration_and_time_limits_give_their_status() {
    let qp = read_qp("maros/QSCAGR7.json");
    let mut settings = accurate(10);
    let mut s = OsqpBackend::setup(&qp, settings).expect("setup");
    let sum = s.solve().expect("solve");
    assert_eq!(sum.status, Status::MaxIterations);
    assert_eq!(sum.iterations, 10);
    assert_eq!(s.info().status, OsqpStatus::MaxIterationsReached);
    // The last iterate is returned, with its residuals.
    assert!(
        sum.objective.is_finite()
            && sum.primal_residual.is_finite()
            && sum.dual_residual.is_finite()
    );

    settings.common.max_iter = Some(1_000_000);
    settings.common.time_limit = Some(1e-6);
    let mut s = OsqpBackend::setup(&qp, settings).expect("setup");
    let sum = s.solve().expect("solve");
    assert_eq!(sum.status, Status::TimeLimit);
    assert!(sum.iterations < 1_000_000);

    // An infinite limit is no limit.
    settings.common.time_limit = Some(f64::INFINITY);
    let mut s = OsqpBackend::setup(&read_qp("qp_tiny.json"), settings).expect("setup");
    assert_eq!(s.solve().expect("solve").status, Status::Solved);
}

/// The iteration limit a tolerance gets when none is set: OSQP's 4 000,
/// 100 000 from `tol = 1e-6` down; a limit that is set is used as it is.
#[test]
fn a_tight_tolerance_gets_a_larger_iteration_limit() {
    let at = |tol: f64, max_iter: Option<usize>| OsqpSettings {
        common: CommonSettings {
            tol,
            max_iter,
            ..CommonSettings::default()
        },
        ..OsqpSettings::default()
    };
    assert_eq!(at(1e-5, None).default_max_iter(), OSQP_DEFAULT_MAX_ITER);
    assert_eq!(at(1e-6, None).default_max_iter(), TIGHT_MAX_ITER);
    assert_eq!(at(1e-9, None).default_max_iter(), TIGHT_MAX_ITER);
    // GOULDQP2 at 1e-9 needs about 9 000 ADMM iterations: with the tight
    // default it is solved, with OSQP's limit set by hand it stops.
    let qp = read_qp("maros/GOULDQP2.json");
    let sum = OsqpBackend::setup(&qp, at(1e-9, None))
        .expect("setup")
        .solve()
        .expect("solve");
    assert_eq!(sum.status, Status::Solved, "{sum:?}");
    assert!(sum.iterations > OSQP_DEFAULT_MAX_ITER, "{sum:?}");
    let sum = OsqpBackend::setup(&qp, at(1e-9, Some(OSQP_DEFAULT_MAX_ITER)))
        .expect("setup")
        .solve()
        .expect("solve");
    assert_eq!(sum.status, Status::MaxIterations);
}

#[test]
fn nonconvex_p_is_an_error() {
    // P = diag(−1, 1): the KKT factorization at setup shows it.
    let p = CscMatrix::from_triplets("P", 2, 2, &[0, 1], &[0, 1], &[-1.0, 1.0]).expect("P");
    let qp = Qp::new(
        p,
        vec![0.0; 2],
        0.0,
        CscMatrix::identity(2),
        vec![-1.0; 2],
        vec![1.0; 2],
    )
    .expect("QP");
    // Refused at setup by the convexity test every backend runs, naming P.
    match OsqpBackend::setup(&qp, OsqpSettings::default()) {
        Err(SolverError::Qp(QpError::NotConvex { what: "P", .. })) => {}
        other => panic!(
            "expected a nonconvex P refused, got {:?}",
            other.map(|_| ())
        ),
    }
    assert!(matches!(
        Backend::Osqp
            .setup(&qp, &CommonSettings::default())
            .map(|_| ()),
        Err(SolverError::Qp(QpError::NotConvex { what: "P", .. }))
    ));
}

// ---------------------------------------------------------------------------
// The trait, validation, edge cases
// ---------------------------------------------------------------------------

#[test]
fn backend_enum_builds_osqp() {
    fn assert_send<T: Send>() {}
    assert_send::<OsqpBackend>();
    assert!(Backend::Osqp.is_built());
    let qp = read_qp("qp_tiny.json");
    let mut s = Backend::Osqp
        .setup(
            &qp,
            &CommonSettings {
                polish: true,
                ..CommonSettings::default()
            },
        )
        .expect("setup");
    assert_eq!(s.backend(), Backend::Osqp);
    let caps = s.capabilities();
    assert!(caps.matrix_updates && caps.warm_start && caps.detects_infeasibility);
    let sum = s.solve().expect("solve");
    assert_eq!(sum.status, Status::Solved);
    assert!((sum.objective - 1.88).abs() < 1e-7);
    assert!((s.solution().z[0] - 0.3).abs() < 1e-6);
    // The trait's sign convention: y = (−2.9, 0, 0.2) (upper bound of row 2 binds).
    let y = s.solution().y;
    assert!(
        (y[0] + 2.9).abs() < 1e-6 && y[1].abs() < 1e-6 && (y[2] - 0.2).abs() < 1e-6,
        "{y:?}"
    );
    assert!(sum.setup_time_s > 0.0);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let qp = read_qp("qp_small_mixed_n8.json");
    let (n, m) = (qp.n(), qp.m());
    let mut s = OsqpBackend::setup(&qp, accurate(4000)).expect("setup");
    assert!(s.update_q(&vec![0.0; n + 1]).is_err());
    assert!(s.update_q(&[f64::NAN; 8]).is_err());
    assert!(
        s.update_bounds(&vec![1.0; m], &vec![0.0; m]).is_err(),
        "l > u"
    );
    assert!(s.update_bounds(&vec![0.0; m - 1], &vec![1.0; m]).is_err());
    assert!(s.update_bounds(&vec![f64::NAN; m], &vec![1.0; m]).is_err());
    assert!(s.update_p_values(&[1.0]).is_err());
    assert!(s
        .update_a_values(&vec![f64::INFINITY; qp.a().nnz()])
        .is_err());
    assert!(matches!(
        s.warm_start(&[0.0; 3], &vec![0.0; m]),
        Err(SolverError::DimensionMismatch { .. })
    ));
    assert!(s.warm_start(&[f64::NAN; 8], &vec![0.0; m]).is_err());
    // Nothing was changed by the refused calls.
    assert_eq!(s.qp(), &qp);
    assert_eq!(s.solve().expect("solve").status, Status::Solved);

    let base = OsqpSettings::default();
    let bad = [
        OsqpSettings { alpha: 2.0, ..base },
        OsqpSettings { rho: 0.0, ..base },
        OsqpSettings {
            adaptive_rho_tolerance: 1.0,
            ..base
        },
        OsqpSettings {
            sigma: f64::NAN,
            ..base
        },
        OsqpSettings {
            delta: -1.0,
            ..base
        },
        OsqpSettings {
            check_termination: 0,
            ..base
        },
        OsqpSettings {
            adaptive_rho_interval: Some(0),
            ..base
        },
        OsqpSettings {
            eps_prim_inf: Some(0.0),
            ..base
        },
        OsqpSettings {
            eps_dual_inf: Some(f64::INFINITY),
            ..base
        },
        OsqpSettings {
            scaling: usize::MAX,
            ..base
        },
        OsqpSettings {
            common: CommonSettings {
                max_iter: Some(0),
                ..base.common
            },
            ..base
        },
        OsqpSettings {
            common: CommonSettings {
                max_iter: Some(usize::MAX),
                ..base.common
            },
            ..base
        },
        OsqpSettings {
            common: CommonSettings {
                tol: 0.0,
                ..base.common
            },
            ..base
        },
        OsqpSettings {
            common: CommonSettings {
                time_limit: Some(-1.0),
                ..base.common
            },
            ..base
        },
    ];
    for b in bad {
        assert!(
            matches!(b.validate(), Err(SolverError::InvalidSettings { .. })),
            "{b:?}"
        );
        assert!(
            matches!(
                OsqpBackend::setup(&qp, b),
                Err(SolverError::InvalidSettings { .. })
            ),
            "{b:?}"
        );
    }
    base.validate().expect("the defaults are valid");

    // n = 0: refused at setup (as by every backend); an error, not a crash.
    let empty = Qp::new(
        CscMatrix::zeros(0, 0),
        vec![],
        0.0,
        CscMatrix::zeros(0, 0),
        vec![],
        vec![],
    )
    .expect("QP");
    assert!(matches!(
        OsqpBackend::setup(&empty, base),
        Err(SolverError::Qp(QpError::NoVariables))
    ));
}

#[test]
fn unconstrained_and_huge_bounds() {
    // m = 0: min ½‖z‖² + qᵀz, z = −q.
    let qp = Qp::new(
        CscMatrix::identity(3),
        vec![1.0, -2.0, 0.5],
        0.0,
        CscMatrix::zeros(0, 3),
        vec![],
        vec![],
    )
    .expect("QP");
    let mut s = OsqpBackend::setup(&qp, accurate(4000)).expect("setup");
    assert_eq!(s.solve().expect("solve").status, Status::Solved);
    for (z, q) in s.solution().z.iter().zip(qp.q()) {
        assert!((z + q).abs() < 1e-8);
    }
    // Infinite and huge bounds are OSQP's infinity: same solution either way.
    let mk = |big: f64| one_var(1.0, -5.0, &[(-big, 2.0), (f64::NEG_INFINITY, big)]);
    for big in [f64::INFINITY, 1e300, 1e30] {
        let mut s = OsqpBackend::setup(&mk(big), accurate(4000)).expect("setup");
        assert_eq!(s.solve().expect("solve").status, Status::Solved);
        assert!((s.solution().z[0] - 2.0).abs() < 1e-8, "big = {big}");
        assert!(
            (s.solution().y[0] - 3.0).abs() < 1e-6,
            "big = {big}: y = {:?}",
            s.solution().y
        );
    }
}

#[test]
fn warm_start_off_restarts_from_zero() {
    let qp = read_qp("qp_small_mixed_n8.json");
    let settings = OsqpSettings {
        warm_start: false,
        adaptive_rho: false,
        ..counting(1e-9)
    };
    let mut s = OsqpBackend::setup(&qp, settings).expect("setup");
    let first = s.solve().expect("solve");
    let second = s.solve().expect("solve");
    assert_eq!(first.status, Status::Solved);
    // With ρ fixed and a cold start, the second solve repeats the first.
    assert_eq!(first.iterations, second.iterations);
    // An explicit warm start still applies to the next solve only.
    let (z, y) = (s.solution().z.to_vec(), s.solution().y.to_vec());
    s.warm_start(&z, &y).expect("warm start");
    let warm = s.solve().expect("solve");
    assert!(
        warm.iterations < first.iterations,
        "warm {} vs cold {}",
        warm.iterations,
        first.iterations
    );
    assert_eq!(s.solve().expect("solve").iterations, first.iterations);
}
