//! The Newton baselines (`newton`, `newton-pd`): published Maros–Meszaros
//! optima, the small QP references, Clarabel, infeasible and unbounded
//! problems, statuses, updates, and the iteration table of the two methods.
//!
//! The Maros–Meszaros files with n + m ≤ 2000 (and their manifest) are
//! copied into `tests/data/maros/` so the tests run without `/work/shared`.

use std::path::{Path, PathBuf};

use qp_backends::backends::newton::{
    KktMethod, NewtonBackend, NewtonPdBackend, NewtonPdSettings, NewtonSettings,
};
use qp_backends::io::qp_from_json_str;
use qp_backends::{
    Backend, CommonSettings, CscMatrix, Qp, QpSolver, SolveSummary, SolverError, Status,
};

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("data")
}

/// The shared sample problems of the workspace.
fn samples_dir() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/data/problems"
    ))
}

fn read_qp(path: &Path) -> Qp {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    qp_from_json_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn maros(name: &str) -> Qp {
    read_qp(&data_dir().join("maros").join(format!("{name}.json")))
}

/// (name, n, m, objective_ref) from the Maros–Meszaros manifest.
fn manifest() -> Vec<(String, usize, usize, f64)> {
    let text =
        std::fs::read_to_string(data_dir().join("maros").join("manifest.json")).expect("manifest");
    let v: serde_json::Value = serde_json::from_str(&text).expect("manifest JSON");
    v.as_array()
        .expect("manifest array")
        .iter()
        .map(|e| {
            (
                e["name"].as_str().expect("name").to_string(),
                e["n"].as_u64().expect("n") as usize,
                e["m"].as_u64().expect("m") as usize,
                e["objective_ref"].as_f64().expect("objective_ref"),
            )
        })
        .filter(|(_, n, m, _)| n + m <= 2000)
        .collect()
}

fn solve_pd(qp: &Qp) -> SolveSummary {
    let mut s = NewtonPdBackend::setup(qp, NewtonPdSettings::default()).expect("setup");
    s.solve().expect("solve")
}

fn solve_barrier(qp: &Qp) -> SolveSummary {
    let mut s = NewtonBackend::setup(qp, NewtonSettings::default()).expect("setup");
    s.solve().expect("solve")
}

fn rel_err(f: f64, fref: f64) -> f64 {
    (f - fref).abs() / 1f64.max(fref.abs())
}

/// A solve that counts: status `solved` (not `solved_inaccurate`), the
/// objective within `tol` of the published optimum, and the engine's own
/// residuals within 1e-6 of the data's scale (primal: the largest finite
/// bound; dual: the largest entry of q and P).
fn reaches(qp: &Qp, r: &SolveSummary, fref: f64, tol: f64) -> Result<(), String> {
    let finite = |v: &&f64| v.abs() < 1e20;
    let scale_p = qp
        .l()
        .iter()
        .chain(qp.u())
        .filter(finite)
        .fold(1.0_f64, |a, v| a.max(v.abs()));
    let scale_d = qp
        .q()
        .iter()
        .chain(&qp.p().nzval)
        .fold(1.0_f64, |a, v| a.max(v.abs()));
    let mut why = Vec::new();
    if r.status != Status::Solved {
        why.push(format!("status {}", r.status));
    }
    // written so that a NaN fails
    let within = |v: f64, bound: f64| v <= bound;
    if !within(rel_err(r.objective, fref), tol) {
        why.push(format!(
            "objective {} vs {fref} (rel {:.2e})",
            r.objective,
            rel_err(r.objective, fref)
        ));
    }
    if !within(r.primal_residual, 1e-6 * scale_p) {
        why.push(format!(
            "primal residual {:.2e} (scale {scale_p:.1e})",
            r.primal_residual
        ));
    }
    if !within(r.dual_residual, 1e-6 * scale_d) {
        why.push(format!(
            "dual residual {:.2e} (scale {scale_d:.1e})",
            r.dual_residual
        ));
    }
    if why.is_empty() {
        Ok(())
    } else {
        Err(why.join(", "))
    }
}

/// Problems `newton-pd` misses (status `solved`, objective within 1e-6,
/// residuals within 1e-6 of the data's scale), with the reason. Empty: it
/// reaches every published optimum of the n + m ≤ 2000 subset.
const PD_KNOWN_FAILURES: &[(&str, &str)] = &[];

#[test]
fn newton_pd_reaches_every_maros_meszaros_optimum_with_n_plus_m_up_to_2000() {
    let list = manifest();
    assert_eq!(list.len(), 67, "the n + m ≤ 2000 subset");
    let mut failures = Vec::new();
    let mut checked = 0;
    for (name, _, _, fref) in &list {
        let qp = maros(name);
        let r = solve_pd(&qp);
        let verdict = reaches(&qp, &r, *fref, 1e-6);
        let known = PD_KNOWN_FAILURES.iter().any(|(k, _)| k == name);
        if verdict.is_ok() == known {
            failures.push(format!("{name}: {verdict:?}, known failure: {known}"));
        }
        checked += 1;
    }
    assert!(failures.is_empty(), "{failures:#?}");
    assert_eq!(checked, 67);
}

/// Problems of the small subset (n + m ≤ 300) the classical barrier method
/// misses at 1e-5, with the reason; each is asserted to still fail. Empty:
/// since the barrier-merit line search and the decrement-based centering it
/// reaches every one (QADLITTL included, which the residual-norm line search
/// stalled on).
const BARRIER_KNOWN_FAILURES: &[(&str, &str)] = &[];

#[test]
fn newton_reaches_the_small_maros_meszaros_optima() {
    let mut failures = Vec::new();
    let (mut solved, mut total) = (0, 0);
    for (name, n, m, fref) in manifest() {
        if n + m > 300 {
            continue;
        }
        total += 1;
        let qp = maros(&name);
        let r = solve_barrier(&qp);
        let verdict = reaches(&qp, &r, fref, 1e-5);
        let ok = verdict.is_ok();
        solved += ok as usize;
        let known = BARRIER_KNOWN_FAILURES.iter().any(|(k, _)| *k == name);
        if ok == known {
            failures.push(format!(
                "{name}: {verdict:?} after {} steps, known failure: {known}",
                r.iterations
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
    assert_eq!(
        solved + BARRIER_KNOWN_FAILURES.len(),
        total,
        "{solved} of {total}"
    );
}

/// The small QP samples with their `.ref.json` answers.
fn qp_samples() -> Vec<(String, Qp, f64, Vec<f64>)> {
    ["qp_tiny", "qp_small_mixed_n8"]
        .iter()
        .map(|name| {
            let qp = read_qp(&samples_dir().join(format!("{name}.json")));
            let text = std::fs::read_to_string(samples_dir().join(format!("{name}.ref.json")))
                .expect("ref");
            let v: serde_json::Value = serde_json::from_str(&text).expect("ref JSON");
            assert_eq!(v["status"], "solved");
            let z = v["z"]
                .as_array()
                .expect("z")
                .iter()
                .map(|x| x.as_f64().expect("number"))
                .collect();
            (
                name.to_string(),
                qp,
                v["objective"].as_f64().expect("objective"),
                z,
            )
        })
        .collect()
}

#[test]
fn both_methods_match_the_qp_sample_references() {
    for (name, qp, fref, zref) in qp_samples() {
        for (method, tol) in [(Backend::Newton, 1e-5), (Backend::NewtonPd, 1e-6)] {
            let mut s = method
                .setup(&qp, &CommonSettings::default())
                .expect("setup");
            let r = s.solve().expect("solve");
            assert_eq!(r.status, Status::Solved, "{name} {method}");
            assert!(
                rel_err(r.objective, fref) <= tol,
                "{name} {method}: {} vs {fref}",
                r.objective
            );
            let dz = s
                .solution()
                .z
                .iter()
                .zip(&zref)
                .fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
            assert!(dz < 1e-4, "{name} {method}: ‖z − z_ref‖∞ = {dz}");
            assert!(
                r.primal_residual < 1e-7 && r.dual_residual < 1e-6,
                "{name} {method}: {r:?}"
            );
        }
    }
}

#[test]
fn both_methods_agree_with_clarabel() {
    let mut problems: Vec<(String, Qp)> = qp_samples()
        .into_iter()
        .map(|(n, qp, _, _)| (n, qp))
        .collect();
    for name in [
        "HS21", "HS35", "HS118", "QAFIRO", "DUALC1", "CVXQP1_S", "LOTSCHD",
    ] {
        problems.push((name.to_string(), maros(name)));
    }
    for (name, qp) in problems {
        let mut cl = Backend::Clarabel
            .setup(&qp, &CommonSettings::default())
            .expect("clarabel");
        let rc = cl.solve().expect("clarabel solve");
        assert_eq!(rc.status, Status::Solved, "{name}: clarabel");
        for (method, tol) in [(Backend::Newton, 1e-5), (Backend::NewtonPd, 1e-6)] {
            let mut s = method
                .setup(&qp, &CommonSettings::default())
                .expect("setup");
            let r = s.solve().expect("solve");
            if let Err(why) = reaches(&qp, &r, rc.objective, tol) {
                panic!("{name} {method} against clarabel: {why}");
            }
        }
    }
}

#[test]
fn iteration_table_classical_vs_improved() {
    let mut rows = Vec::new();
    for (name, n, m, _) in manifest() {
        if n + m <= 300 && !BARRIER_KNOWN_FAILURES.iter().any(|(k, _)| *k == name) {
            rows.push((name.clone(), maros(&name)));
        }
    }
    for (name, qp, _, _) in qp_samples() {
        rows.push((name, qp));
    }
    println!(
        "\n{:<18} {:>6} {:>14} {:>14} {:>7}",
        "problem", "n+m", "newton steps", "newton-pd its", "ratio"
    );
    let (mut total_b, mut total_pd) = (0usize, 0usize);
    for (name, qp) in &rows {
        let b = solve_barrier(qp);
        let pd = solve_pd(qp);
        assert!(
            b.status.has_solution() && pd.status.has_solution(),
            "{name}: {} / {}",
            b.status,
            pd.status
        );
        total_b += b.iterations;
        total_pd += pd.iterations;
        let ratio = if pd.iterations > 0 {
            format!("{:7.1}", b.iterations as f64 / pd.iterations as f64)
        } else {
            "      -".to_string()
        };
        println!(
            "{name:<18} {:>6} {:>14} {:>14} {ratio}",
            qp.n() + qp.m(),
            b.iterations,
            pd.iterations
        );
    }
    let ratio = total_b as f64 / total_pd as f64;
    println!(
        "{:<18} {:>6} {total_b:>14} {total_pd:>14} {ratio:7.1}",
        "total", ""
    );
    assert!(
        ratio >= 3.0,
        "the improved method should need several times fewer Newton steps: {ratio}"
    );
}

fn bounds_qp(p: CscMatrix, q: Vec<f64>, a: CscMatrix, l: Vec<f64>, u: Vec<f64>) -> Qp {
    Qp::new(p, q, 0.0, a, l, u).expect("valid QP")
}

/// `x ≥ 1` and `x ≤ 0` through two rows.
fn two_row_infeasible() -> Qp {
    let a = CscMatrix::from_triplets("A", 2, 1, &[0, 1], &[0, 0], &[1.0, 1.0]).expect("A");
    bounds_qp(
        CscMatrix::identity(1),
        vec![0.0],
        a,
        vec![1.0, f64::NEG_INFINITY],
        vec![f64::INFINITY, 0.0],
    )
}

/// Checks `y` (normalized) as a Farkas certificate of `l ≤ Az ≤ u`.
fn assert_farkas(qp: &Qp, y: &[f64]) {
    let mut aty = vec![0.0; qp.n()];
    qp.a().tr_mul_add(y, &mut aty);
    let mut sigma = 0.0;
    for i in 0..qp.m() {
        if y[i] > 0.0 {
            assert!(qp.u()[i].is_finite(), "y_{i} > 0 on an infinite upper side");
            sigma += qp.u()[i] * y[i];
        } else if y[i] < 0.0 {
            assert!(qp.l()[i].is_finite(), "y_{i} < 0 on an infinite lower side");
            sigma += qp.l()[i] * y[i];
        }
    }
    let atv = aty.iter().fold(0.0f64, |a, x| a.max(x.abs()));
    assert!(
        sigma < 0.0 && atv <= 1e-8 * -sigma,
        "σ = {sigma}, ‖Aᵀy‖ = {atv}"
    );
}

#[test]
fn newton_pd_reports_primal_infeasible_with_a_certificate() {
    let qp = two_row_infeasible();
    let mut s = NewtonPdBackend::setup(&qp, NewtonPdSettings::default()).expect("setup");
    let r = s.solve().expect("solve");
    assert_eq!(r.status, Status::PrimalInfeasible);
    assert!(r.objective.is_nan());
    assert_farkas(&qp, s.solution().y);
    assert!(s.capabilities().detects_infeasibility);
}

/// The sparse QP of `infeasible_double_integrator.json` built by hand:
/// x_{k+1} = A x_k + B u_k, x₀ = (−4, 0), |u| ≤ 0.5, −2 ≤ position ≤ 2 for
/// k = 1..N; velocity changes by at most 0.1 per step, so position can
/// never reach −2 in 10 steps.
fn infeasible_double_integrator() -> Qp {
    let nh = 10;
    let (nx, nu) = (2, 1);
    let n = nh * (nx + nu); // x_1..x_N, u_0..u_{N-1}
    let xi = |k: usize, j: usize| (k - 1) * nx + j; // k in 1..=N
    let ui = |k: usize| nh * nx + k; // k in 0..N
    let (a, b) = ([[1.0, 0.2], [0.0, 1.0]], [0.02, 0.2]);
    let x0 = [-4.0, 0.0];
    let (mut rows, mut cols, mut vals) = (vec![], vec![], vec![]);
    let (mut l, mut u) = (vec![], vec![]);
    let mut row = 0;
    for k in 0..nh {
        for j in 0..nx {
            // x_{k+1,j} − Σ A_jc x_{k,c} − B_j u_k = 0 (x_0 moved to the bounds)
            rows.push(row);
            cols.push(xi(k + 1, j));
            vals.push(1.0);
            let mut rhs = 0.0;
            for c in 0..nx {
                if k == 0 {
                    rhs += a[j][c] * x0[c];
                } else if a[j][c] != 0.0 {
                    rows.push(row);
                    cols.push(xi(k, c));
                    vals.push(-a[j][c]);
                }
            }
            rows.push(row);
            cols.push(ui(k));
            vals.push(-b[j]);
            l.push(rhs);
            u.push(rhs);
            row += 1;
        }
    }
    for k in 0..nh {
        rows.push(row);
        cols.push(ui(k));
        vals.push(1.0);
        l.push(-0.5);
        u.push(0.5);
        row += 1;
    }
    for k in 1..=nh {
        rows.push(row);
        cols.push(xi(k, 0));
        vals.push(1.0);
        l.push(-2.0);
        u.push(2.0);
        row += 1;
    }
    let amat = CscMatrix::from_triplets("A", row, n, &rows, &cols, &vals).expect("A");
    bounds_qp(CscMatrix::identity(n), vec![0.0; n], amat, l, u)
}

#[test]
fn newton_pd_reports_the_infeasible_double_integrator() {
    let qp = infeasible_double_integrator();
    let mut s = NewtonPdBackend::setup(&qp, NewtonPdSettings::default()).expect("setup");
    let r = s.solve().expect("solve");
    assert_eq!(r.status, Status::PrimalInfeasible, "{r:?}");
    assert_farkas(&qp, s.solution().y);
    // The same problem without the state bounds is feasible.
    let m = qp.m();
    let (mut l, mut u) = (qp.l().to_vec(), qp.u().to_vec());
    for i in m - 10..m {
        l[i] = -100.0;
        u[i] = 100.0;
    }
    s.update_bounds(&l, &u).expect("update");
    assert_eq!(s.solve().expect("solve").status, Status::Solved);
}

#[test]
fn newton_pd_reports_dual_infeasible() {
    // minimize −z₀ + ½z₁² s.t. z₀ ≥ 0, −1 ≤ z₁ ≤ 1: unbounded along z₀.
    let p = CscMatrix::from_triplets("P", 2, 2, &[1], &[1], &[1.0]).expect("P");
    let qp = bounds_qp(
        p,
        vec![-1.0, 0.0],
        CscMatrix::identity(2),
        vec![0.0, -1.0],
        vec![f64::INFINITY, 1.0],
    );
    let mut s = NewtonPdBackend::setup(&qp, NewtonPdSettings::default()).expect("setup");
    let r = s.solve().expect("solve");
    assert_eq!(r.status, Status::DualInfeasible, "{r:?}");
    let z = s.solution().z;
    assert!(z[0] > 0.99 && z[1].abs() < 1e-6, "ray {z:?}");
    // An LP unbounded below through an equality row: min z₀ + z₁ s.t. z₀ − z₁ = 0, z₀ ≤ 0.
    let a =
        CscMatrix::from_triplets("A", 2, 2, &[0, 0, 1], &[0, 1, 0], &[1.0, -1.0, 1.0]).expect("A");
    let qp = bounds_qp(
        CscMatrix::zeros(2, 2),
        vec![1.0, 1.0],
        a,
        vec![0.0, f64::NEG_INFINITY],
        vec![0.0, 0.0],
    );
    let r = solve_pd(&qp);
    assert_eq!(r.status, Status::DualInfeasible, "{r:?}");
}

/// `z₀ + z₁ = 3` with `0 ≤ z ≤ 1`: an equality row against a box.
fn equality_against_box() -> Qp {
    let a =
        CscMatrix::from_triplets("A", 3, 2, &[0, 0, 1, 2], &[0, 1, 0, 1], &[1.0; 4]).expect("A");
    bounds_qp(
        CscMatrix::identity(2),
        vec![1.0, -1.0],
        a,
        vec![3.0, 0.0, 0.0],
        vec![3.0, 1.0, 1.0],
    )
}

#[test]
fn the_barrier_method_certifies_infeasibility_by_its_phase_one() {
    assert!(Backend::Newton.capabilities().detects_infeasibility);
    for (name, qp) in [
        ("two rows", two_row_infeasible()),
        ("equality against a box", equality_against_box()),
        ("double integrator", infeasible_double_integrator()),
    ] {
        for kkt in [KktMethod::Dense, KktMethod::Sparse] {
            let settings = NewtonSettings {
                kkt: Some(kkt),
                ..NewtonSettings::default()
            };
            let mut s = NewtonBackend::setup(&qp, settings).expect("setup");
            let r = s.solve().expect("solve");
            assert_eq!(r.status, Status::PrimalInfeasible, "{name} {kkt:?}: {r:?}");
            assert!(r.objective.is_nan(), "{name}");
            assert_farkas(&qp, s.solution().y);
        }
    }
    // The phase-I problem follows bound updates: with the position bounds
    // widened the double integrator is feasible and solved.
    let qp = infeasible_double_integrator();
    let mut s = NewtonBackend::setup(&qp, NewtonSettings::default()).expect("setup");
    let m = qp.m();
    let (mut l, mut u) = (qp.l().to_vec(), qp.u().to_vec());
    for i in m - 10..m {
        l[i] = -100.0;
        u[i] = 100.0;
    }
    s.update_bounds(&l, &u).expect("update");
    assert_eq!(s.solve().expect("solve").status, Status::Solved);
    s.update_bounds(qp.l(), qp.u()).expect("update");
    assert_eq!(s.solve().expect("solve").status, Status::PrimalInfeasible);
}

#[test]
fn iteration_limits_give_their_status() {
    let qp = maros("CVXQP1_S");
    let settings = CommonSettings {
        max_iter: Some(2),
        ..Default::default()
    };
    for method in [Backend::Newton, Backend::NewtonPd] {
        let r = method
            .setup(&qp, &settings)
            .expect("setup")
            .solve()
            .expect("solve");
        assert_eq!(r.status, Status::MaxIterations, "{method}");
        assert_eq!(r.iterations, 2, "{method}");
        assert!(r.objective.is_nan());
    }
}

#[test]
fn updates_match_a_fresh_setup() {
    let (_, qp, _, _) = qp_samples().pop().expect("sample");
    let mut q = qp.q().to_vec();
    q[0] += 0.5;
    q[3] -= 0.25;
    let (mut l, mut u) = (qp.l().to_vec(), qp.u().to_vec());
    l[2] -= 0.1;
    u[2] += 0.2;
    let mut pv = qp.p().nzval.clone();
    pv[0] *= 1.5;
    let mut av = qp.a().nzval.clone();
    av[1] *= 0.9;
    let mut fresh = qp.clone();
    fresh.set_q(&q).unwrap();
    fresh.set_bounds(&l, &u).unwrap();
    fresh.set_p_values(&pv).unwrap();
    fresh.set_a_values(&av).unwrap();
    for method in [Backend::Newton, Backend::NewtonPd] {
        let mut s = method
            .setup(&qp, &CommonSettings::default())
            .expect("setup");
        s.solve().expect("first solve");
        s.update_q(&q).unwrap();
        s.update_bounds(&l, &u).unwrap();
        s.update_p_values(&pv).unwrap();
        s.update_a_values(&av).unwrap();
        let r = s.solve().expect("solve");
        let rf = method
            .setup(&fresh, &CommonSettings::default())
            .unwrap()
            .solve()
            .unwrap();
        assert_eq!(r.status, Status::Solved, "{method}");
        assert!(
            rel_err(r.objective, rf.objective) < 1e-7,
            "{method}: {} vs {}",
            r.objective,
            rf.objective
        );
        // Changing which sides are finite is refused, without panicking.
        let mut u2 = u.clone();
        u2[0] = 5.0; // row 0 has an infinite upper side
        assert!(
            matches!(
                s.update_bounds(&l, &u2),
                Err(SolverError::Unsupported { .. })
            ),
            "{method}"
        );
        assert!(s.update_q(&[0.0; 3]).is_err());
    }
}

#[test]
fn dense_and_sparse_kkt_paths_agree() {
    let qp = maros("DUALC1");
    let mut objectives = Vec::new();
    for kkt in [KktMethod::Dense, KktMethod::Sparse] {
        let mut s = NewtonPdBackend::setup(
            &qp,
            NewtonPdSettings {
                kkt: Some(kkt),
                ..Default::default()
            },
        )
        .expect("setup");
        assert_eq!(s.kkt_method(), kkt);
        let r = s.solve().expect("solve");
        assert_eq!(r.status, Status::Solved);
        objectives.push(r.objective);
    }
    assert!(
        rel_err(objectives[0], objectives[1]) < 1e-8,
        "{objectives:?}"
    );
    // The automatic rule: a tiny problem is dense, a large sparse one is sparse.
    let tiny = NewtonBackend::setup(&maros("HS21"), NewtonSettings::default()).unwrap();
    assert_eq!(tiny.kkt_method(), KktMethod::Dense);
    let big = NewtonPdBackend::setup(&maros("GOULDQP2"), NewtonPdSettings::default()).unwrap();
    assert_eq!(big.kkt_method(), KktMethod::Sparse);
}

#[test]
fn settings_are_validated_and_warm_start_is_unsupported() {
    let qp = maros("HS21");
    let bad = NewtonSettings {
        mu_factor: 1.5,
        ..Default::default()
    };
    assert!(matches!(
        NewtonBackend::setup(&qp, bad),
        Err(SolverError::InvalidSettings { .. })
    ));
    let bad = NewtonPdSettings {
        step_fraction: 1.0,
        ..Default::default()
    };
    assert!(matches!(
        NewtonPdBackend::setup(&qp, bad),
        Err(SolverError::InvalidSettings { .. })
    ));
    let bad = NewtonPdSettings {
        common: CommonSettings {
            tol: -1.0,
            ..Default::default()
        },
        ..Default::default()
    };
    assert!(bad.validate().is_err());
    for method in [Backend::Newton, Backend::NewtonPd] {
        assert!(method.is_built());
        let mut s = method.setup(&qp, &CommonSettings::default()).unwrap();
        assert!(!s.capabilities().warm_start);
        assert!(matches!(
            s.warm_start(&[0.0; 2], &[0.0; 3]),
            Err(SolverError::Unsupported { .. })
        ));
        assert_eq!(s.backend(), method);
    }
}

#[test]
fn problems_without_inequalities_and_without_rows() {
    // Equality-constrained: min ½‖z‖² s.t. z₀ + z₁ = 1 → z = (½, ½).
    let a = CscMatrix::from_triplets("A", 2, 2, &[0, 0], &[0, 1], &[1.0, 1.0]).unwrap();
    let qp = bounds_qp(
        CscMatrix::identity(2),
        vec![0.0; 2],
        a,
        vec![1.0, f64::NEG_INFINITY],
        vec![1.0, f64::INFINITY],
    );
    // Unconstrained: min ½‖z‖² − z₀.
    let free = bounds_qp(
        CscMatrix::identity(2),
        vec![-1.0, 0.0],
        CscMatrix::zeros(0, 2),
        vec![],
        vec![],
    );
    for method in [Backend::Newton, Backend::NewtonPd] {
        let mut s = method.setup(&qp, &CommonSettings::default()).unwrap();
        let r = s.solve().unwrap();
        assert_eq!(r.status, Status::Solved, "{method}");
        assert!(
            (s.solution().z[0] - 0.5).abs() < 1e-9 && (r.objective - 0.25).abs() < 1e-9,
            "{method}"
        );
        let mut s = method.setup(&free, &CommonSettings::default()).unwrap();
        let r = s.solve().unwrap();
        assert_eq!(r.status, Status::Solved, "{method}");
        assert!((r.objective + 0.5).abs() < 1e-9, "{method}");
    }
}

/// The rest of the shared Maros–Meszaros set (n + m > 2000), read from
/// `/work/shared` by path; heavy, so ignored by default.
#[test]
#[ignore]
fn newton_pd_on_the_larger_shared_maros_meszaros_problems() {
    let dir = Path::new("/work/shared/data/qp");
    let text = std::fs::read_to_string(dir.join("manifest.json")).expect("shared manifest");
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    for e in v.as_array().unwrap() {
        let (n, m) = (e["n"].as_u64().unwrap(), e["m"].as_u64().unwrap());
        if n + m <= 2000 {
            continue;
        }
        let name = e["name"].as_str().unwrap();
        let fref = e["objective_ref"].as_f64().unwrap();
        let r = solve_pd(&read_qp(&dir.join(e["file"].as_str().unwrap())));
        println!(
            "{name:10} {} its {} rel err {:.2e}",
            r.status,
            r.iterations,
            rel_err(r.objective, fref)
        );
    }
}
