//! `riccati-ipm` on hand-built staged QPs (chains of stages with box,
//! general, rate and equality rows, a free first state, singular state
//! weights), against Clarabel at tol 1e-12; the refusals (no stage
//! structure, dynamics that are not equalities, stage rows that are, updates that change the
//! structure); updates against a fresh setup; warm start; infeasibility
//! with an independently checked certificate.

use qp_backends::backends::riccati_ipm::{RiccatiIpmBackend, RiccatiIpmSettings};
use qp_backends::{
    Backend, CommonSettings, CscMatrix, Qp, QpError, QpSolver, SolverError, Stage, StageStructure,
    Status,
};

/// A small deterministic generator (64-bit LCG), uniform in [−1, 1).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
    fn chance(&mut self, p: f64) -> bool {
        0.5 * (self.next() + 1.0) < p
    }
}

/// What a generated chain holds.
#[derive(Clone, Copy)]
struct Shape {
    stages: usize,
    nx: usize,
    nv: usize,
    /// The first stage has a state of its own (with a weight and bounds).
    first_state: bool,
    /// Rate rows on input 0 between consecutive stages.
    rate: bool,
    /// General rows (combinations of a stage's variables).
    general: bool,
    /// Some states get no weight at all (P singular on them).
    singular_weights: bool,
    /// Stage rows with l = u.
    equalities: bool,
    /// Diagonal of the state transitions (above 1: an unstable chain).
    growth: f64,
}

/// Triplets of a matrix under construction.
#[derive(Default)]
struct Trip {
    r: Vec<usize>,
    c: Vec<usize>,
    v: Vec<f64>,
}

impl Trip {
    fn push(&mut self, r: usize, c: usize, v: f64) {
        self.r.push(r);
        self.c.push(c);
        self.v.push(v);
    }
}

/// A random staged QP of the given shape, feasible by construction (every
/// bound holds at a rolled-out point z̄ with some margin), and its stages.
fn chain(shape: Shape, seed: u64) -> Qp {
    let mut g = Lcg(seed);
    let k_all = shape.stages;
    // Variable layout: per stage [state (if any), inputs].
    let mut state = vec![Vec::new(); k_all];
    let mut inputs = vec![Vec::new(); k_all];
    let mut n = 0;
    for k in 0..k_all {
        if k > 0 || shape.first_state {
            state[k] = (n..n + shape.nx).collect();
            n += shape.nx;
        }
        if k + 1 < k_all {
            inputs[k] = (n..n + shape.nv).collect();
            n += shape.nv;
        }
    }
    // A point z̄: inputs random, states rolled out through the dynamics.
    let mut zbar = vec![0.0; n];
    let mut a_t = Trip::default();
    let mut rows_l = Vec::new();
    let mut rows_u = Vec::new();
    let mut dynamics = vec![Vec::new(); k_all];
    let mut stage_rows = vec![Vec::new(); k_all];
    let mut row = 0;
    for &j in inputs.iter().flatten() {
        zbar[j] = 0.5 * g.next();
    }
    for &j in &state[0] {
        zbar[j] = g.next();
    }
    for k in 0..k_all - 1 {
        let a: Vec<Vec<f64>> = (0..shape.nx)
            .map(|i| {
                (0..shape.nx)
                    .map(|j| if i == j { shape.growth } else { 0.3 * g.next() })
                    .collect()
            })
            .collect();
        let b: Vec<Vec<f64>> = (0..shape.nx)
            .map(|_| (0..shape.nv).map(|_| g.next()).collect())
            .collect();
        for i in 0..shape.nx {
            let mut val = 0.0;
            a_t.push(row, state[k + 1][i], 1.0);
            for (jj, &j) in state[k].iter().enumerate() {
                a_t.push(row, j, -a[i][jj]);
                val += a[i][jj] * zbar[j];
            }
            for (jj, &j) in inputs[k].iter().enumerate() {
                a_t.push(row, j, -b[i][jj]);
                val += b[i][jj] * zbar[j];
            }
            let off = if k == 0 && !shape.first_state {
                g.next()
            } else {
                0.0
            };
            zbar[state[k + 1][i]] = val + off;
            // The row: x⁺ − A x − B v = off.
            rows_l.push(off);
            rows_u.push(off);
            dynamics[k].push(row);
            row += 1;
        }
    }
    // Stage rows, with bounds around z̄.
    let mut add_row = |entries: &[(usize, f64)],
                       k: usize,
                       g: &mut Lcg,
                       a_t: &mut Trip,
                       rows_l: &mut Vec<f64>,
                       rows_u: &mut Vec<f64>,
                       row: &mut usize,
                       equality: bool| {
        let val: f64 = entries.iter().map(|&(j, v)| v * zbar[j]).sum();
        for &(j, v) in entries {
            a_t.push(*row, j, v);
        }
        if equality {
            rows_l.push(val);
            rows_u.push(val);
        } else {
            // Tight on one side half of the time, so constraints bind.
            let lo = if g.chance(0.8) {
                val - 0.05 - 0.3 * (g.next() + 1.0)
            } else {
                f64::NEG_INFINITY
            };
            let hi = if g.chance(0.8) {
                val + 0.05 + 0.3 * (g.next() + 1.0)
            } else {
                f64::INFINITY
            };
            rows_l.push(lo);
            rows_u.push(hi);
        }
        stage_rows[k].push(*row);
        *row += 1;
    };
    for k in 0..k_all {
        let vars: Vec<usize> = state[k].iter().chain(&inputs[k]).copied().collect();
        for &j in &vars {
            if g.chance(0.7) {
                add_row(
                    &[(j, 1.0)],
                    k,
                    &mut g,
                    &mut a_t,
                    &mut rows_l,
                    &mut rows_u,
                    &mut row,
                    false,
                );
            }
        }
        if shape.general && vars.len() >= 2 {
            for _ in 0..2 {
                let entries: Vec<(usize, f64)> = vars.iter().map(|&j| (j, g.next())).collect();
                add_row(
                    &entries,
                    k,
                    &mut g,
                    &mut a_t,
                    &mut rows_l,
                    &mut rows_u,
                    &mut row,
                    false,
                );
            }
        }
        if shape.rate && k >= 1 && !inputs[k].is_empty() {
            let e = [(inputs[k][0], 1.0), (inputs[k - 1][0], -1.0)];
            add_row(
                &e,
                k,
                &mut g,
                &mut a_t,
                &mut rows_l,
                &mut rows_u,
                &mut row,
                false,
            );
        }
        if shape.equalities && k % 3 == 1 && !inputs[k].is_empty() {
            let e = [(inputs[k][0], 1.0), (state[k][0], 0.5)];
            add_row(
                &e,
                k,
                &mut g,
                &mut a_t,
                &mut rows_l,
                &mut rows_u,
                &mut row,
                true,
            );
        }
    }
    // P: per stage Gᵀ G + diagonal on the inputs (positive definite there),
    // on the states unless `singular_weights` drops some; upper triangle.
    let mut p_t = Trip::default();
    let mut q = vec![0.0; n];
    for k in 0..k_all {
        let vars: Vec<usize> = state[k].iter().chain(&inputs[k]).copied().collect();
        let dim = vars.len();
        let gm: Vec<Vec<f64>> = (0..dim)
            .map(|_| (0..dim).map(|_| 0.5 * g.next()).collect())
            .collect();
        for a in 0..dim {
            for b in a..dim {
                let is_state = |c: usize| c < state[k].len();
                let dropped = |c: usize| shape.singular_weights && is_state(c) && c % 2 == 1;
                if dropped(a) || dropped(b) {
                    continue;
                }
                let mut v: f64 = (0..dim).map(|r| gm[r][a] * gm[r][b]).sum();
                if a == b {
                    v += if is_state(a) { 0.5 } else { 1.0 };
                }
                let (i, j) = (vars[a].min(vars[b]), vars[a].max(vars[b]));
                p_t.push(i, j, v);
            }
        }
        for &j in &vars {
            q[j] = g.next();
        }
    }
    let p = CscMatrix::from_triplets("P", n, n, &p_t.r, &p_t.c, &p_t.v).unwrap();
    let m = rows_l.len();
    let a = CscMatrix::from_triplets("A", m, n, &a_t.r, &a_t.c, &a_t.v).unwrap();
    let stages = StageStructure::new(
        (0..k_all)
            .map(|k| Stage {
                state: state[k].clone(),
                inputs: inputs[k].clone(),
                dynamics: dynamics[k].clone(),
                rows: stage_rows[k].clone(),
            })
            .collect(),
    )
    .unwrap();
    Qp::new(p, q, 0.3, a, rows_l, rows_u)
        .unwrap()
        .with_stages(stages)
        .unwrap()
}

fn settings(tol: f64) -> CommonSettings {
    CommonSettings {
        tol,
        ..CommonSettings::default()
    }
}

/// The reference: Clarabel at tol 1e-12. Its gap test is relative to the
/// objective, so at 1e-10 a chain with a cost near 260 may stop with a
/// complementarity of 3e-9; on a P with smallest eigenvalue 0.5 that leaves
/// the point up to 1e-4 away (|z − z*|² ≤ 2·gap/λ_min), and 2e-6 was seen.
/// At 1e-12 the point agrees with newton-pd at 1e-12 to 4e-8.
fn clarabel(qp: &Qp) -> (Status, f64, Vec<f64>) {
    let mut s = Backend::Clarabel.setup(qp, &settings(1e-12)).unwrap();
    let sum = s.solve().unwrap();
    (sum.status, sum.objective, s.solution().z.to_vec())
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

const BASE: Shape = Shape {
    stages: 12,
    nx: 3,
    nv: 2,
    first_state: false,
    rate: false,
    general: false,
    singular_weights: false,
    equalities: false,
    growth: 1.2,
};

/// The chains of the generated tests: the base chain, with rate rows, with
/// general rows, with a free first state, with singular state weights, and
/// a longer one with everything.
fn generated_shapes() -> [Shape; 6] {
    [
        BASE,
        Shape { rate: true, ..BASE },
        Shape {
            general: true,
            ..BASE
        },
        Shape {
            first_state: true,
            ..BASE
        },
        Shape {
            singular_weights: true,
            ..BASE
        },
        Shape {
            stages: 40,
            nx: 5,
            nv: 3,
            first_state: true,
            rate: true,
            general: true,
            singular_weights: true,
            equalities: false,
            growth: 1.05,
        },
    ]
}

#[test]
fn generated_chains_match_clarabel() {
    let shapes = generated_shapes();
    for (s, shape) in shapes.iter().enumerate() {
        for seed in 0..4u64 {
            let qp = chain(*shape, 100 * s as u64 + seed);
            let (status, want, zref) = clarabel(&qp);
            assert_eq!(status, Status::Solved, "shape {s} seed {seed}: Clarabel");
            let mut solver = RiccatiIpmBackend::setup(
                &qp,
                RiccatiIpmSettings {
                    common: settings(1e-9),
                    ..Default::default()
                },
            )
            .unwrap();
            let sum = solver.solve().unwrap();
            assert_eq!(sum.status, Status::Solved, "shape {s} seed {seed}");
            let rel = (sum.objective - want).abs() / want.abs().max(1.0);
            assert!(
                rel <= 1e-9,
                "shape {s} seed {seed}: {} vs {want}",
                sum.objective
            );
            let dz = max_diff(solver.solution().z, &zref);
            assert!(dz <= 1e-6, "shape {s} seed {seed}: z differs by {dz:.2e}");
            // The residuals within the stopping test's relative bounds
            // (module docs), recomputed here from the QP.
            let (z, y) = (solver.solution().z, solver.solution().y);
            let inf = |v: &[f64]| v.iter().fold(0.0f64, |a, b| a.max(b.abs()));
            let (mut az, mut pz, mut aty) =
                (vec![0.0; qp.m()], vec![0.0; qp.n()], vec![0.0; qp.n()]);
            qp.a().mul_add(z, &mut az);
            qp.p().sym_upper_mul_add(z, &mut pz);
            qp.a().tr_mul_add(y, &mut aty);
            let res = qp.residuals(z, y);
            let dscale = 1.0 + inf(&pz).max(inf(qp.q())).max(inf(&aty));
            assert!(
                res.primal <= 1e-9 * (1.0 + inf(&az)) && res.dual <= 1e-9 * dscale,
                "shape {s} seed {seed}: {res:?}, dual scale {dscale:.2e}"
            );
        }
    }
}

/// Polishing through the Riccati recursion (default settings) against an
/// independent exact answer: Clarabel at 1e-12 polished by the general
/// sparse-LDLᵀ polisher. Every solve is polished, its point agrees to
/// near rounding (far inside tol = 1e-8), and the early end never takes
/// more iterations than the unpolished solve, fewer on most chains.
#[test]
fn polishing_gives_the_exact_point_and_ends_solves_early() {
    let shapes = generated_shapes();
    let (mut fewer, mut total, mut worst) = (0, 0, 0.0f64);
    for (s, shape) in shapes.iter().enumerate() {
        for seed in 0..4u64 {
            let qp = chain(*shape, 100 * s as u64 + seed);
            let mut reference = Backend::Clarabel.setup(&qp, &settings(1e-12)).unwrap();
            let rsum = reference.solve().unwrap();
            assert!(rsum.status == Status::Solved && rsum.polished);
            let zref = reference.solution().z;
            let mut solver = RiccatiIpmBackend::setup(&qp, RiccatiIpmSettings::default()).unwrap();
            let sum = solver.solve().unwrap();
            assert_eq!(sum.status, Status::Solved, "shape {s} seed {seed}");
            assert!(sum.polished, "shape {s} seed {seed}: not polished");
            let dz = max_diff(solver.solution().z, zref);
            let scale = 1.0 + zref.iter().fold(0.0f64, |a, b| a.max(b.abs()));
            assert!(
                dz <= 1e-10 * scale,
                "shape {s} seed {seed}: z differs by {dz:.2e} (scale {scale:.1e})"
            );
            let rel = (sum.objective - rsum.objective).abs() / rsum.objective.abs().max(1.0);
            assert!(rel <= 1e-12, "shape {s} seed {seed}: objective {rel:.2e}");
            worst = worst.max(dz / scale);
            let mut plain = RiccatiIpmBackend::setup(
                &qp,
                RiccatiIpmSettings {
                    common: CommonSettings {
                        polish: false,
                        ..CommonSettings::default()
                    },
                    ..Default::default()
                },
            )
            .unwrap();
            let psum = plain.solve().unwrap();
            assert_eq!(psum.status, Status::Solved);
            assert!(!psum.polished);
            assert!(
                sum.iterations <= psum.iterations,
                "shape {s} seed {seed}: {} iterations polished, {} without",
                sum.iterations,
                psum.iterations
            );
            fewer += (sum.iterations < psum.iterations) as usize;
            total += 1;
        }
    }
    println!("polished: worst relative |z − z*| {worst:.1e}; early end on {fewer} of {total}");
    assert!(2 * fewer > total, "early end on {fewer} of {total} chains");
}

#[test]
fn a_stage_row_with_equal_bounds_is_refused() {
    let qp = chain(
        Shape {
            equalities: true,
            ..BASE
        },
        500,
    );
    let err = Backend::RiccatiIpm
        .setup(&qp, &CommonSettings::default())
        .err()
        .expect("refused");
    assert!(
        matches!(err, SolverError::Unsupported { .. }) && err.to_string().contains("l = u"),
        "{err}"
    );
    // An update that makes a stage row an equality is refused too.
    let qp = chain(BASE, 501);
    let mut solver = Backend::RiccatiIpm
        .setup(&qp, &CommonSettings::default())
        .unwrap();
    let stage_row = qp.stages().unwrap().stages()[1].rows[0];
    let (mut l, mut u) = (qp.l().to_vec(), qp.u().to_vec());
    let mid = if l[stage_row].is_finite() {
        l[stage_row]
    } else {
        u[stage_row]
    };
    l[stage_row] = mid;
    u[stage_row] = mid;
    let err = solver.update_bounds(&l, &u).expect_err("refused");
    assert!(err.to_string().contains("l = u"), "{err}");
}

#[test]
fn a_qp_without_stage_structure_is_refused_by_name() {
    let qp = chain(BASE, 1);
    let plain = Qp::new(
        qp.p().clone(),
        qp.q().to_vec(),
        qp.c(),
        qp.a().clone(),
        qp.l().to_vec(),
        qp.u().to_vec(),
    )
    .unwrap();
    let err = Backend::RiccatiIpm
        .setup(&plain, &CommonSettings::default())
        .err()
        .expect("refused");
    assert!(
        matches!(
            err,
            SolverError::Unsupported {
                backend: Backend::RiccatiIpm,
                ..
            }
        ),
        "{err:?}"
    );
    let msg = err.to_string();
    assert!(
        msg.contains("riccati-ipm") && msg.contains("stage structure"),
        "{msg}"
    );
}

#[test]
fn structure_breaking_inputs_are_refused() {
    let qp = chain(Shape { rate: true, ..BASE }, 2);
    // A dynamics row that is not an equality.
    let dyn_row = qp.stages().unwrap().stages()[0].dynamics[0];
    let mut bad = qp.clone();
    bad.bounds_mut().0[dyn_row] -= 1.0;
    let err = RiccatiIpmBackend::setup(&bad, RiccatiIpmSettings::default())
        .err()
        .unwrap();
    assert!(
        matches!(&err, SolverError::Qp(QpError::Stages { reason }) if reason.contains("must be an equality")),
        "{err}"
    );
    // Settings.
    let bad_settings = RiccatiIpmSettings {
        step_fraction: 1.0,
        ..Default::default()
    };
    assert!(matches!(
        RiccatiIpmBackend::setup(&qp, bad_settings),
        Err(SolverError::InvalidSettings {
            what: "step_fraction",
            ..
        })
    ));
    let mut solver = RiccatiIpmBackend::setup(&qp, RiccatiIpmSettings::default()).unwrap();
    let first = solver.solve().unwrap();
    // Bounds making a dynamics row an inequality, or a finite side infinite.
    let (mut l, u) = (qp.l().to_vec(), qp.u().to_vec());
    l[dyn_row] -= 1.0;
    assert!(matches!(
        solver.update_bounds(&l, &u),
        Err(SolverError::Unsupported { .. })
    ));
    let finite = (0..qp.m()).find(|&i| qp.l()[i] > f64::NEG_INFINITY && qp.l()[i] < qp.u()[i]);
    let mut l2 = qp.l().to_vec();
    l2[finite.unwrap()] = f64::NEG_INFINITY;
    assert!(solver.update_bounds(&l2, qp.u()).is_err());
    // A's coefficient on a next state: row `dyn_row`, the first state of stage 1.
    let mut vals = qp.a().nzval.clone();
    let col = qp.stages().unwrap().stages()[1].state[0];
    let a = qp.a();
    let unit = (a.colptr[col]..a.colptr[col + 1])
        .find(|&k| a.rowval[k] == dyn_row)
        .unwrap();
    assert_eq!(vals[unit], 1.0);
    vals[unit] = 2.0;
    let err = solver.update_a_values(&vals).unwrap_err();
    assert!(err.to_string().contains("must stay 1"), "{err}");
    // Nothing changed: the same solution.
    let again = solver.solve().unwrap();
    assert_eq!(first.objective, again.objective);
}

#[test]
fn updates_equal_a_fresh_setup() {
    let qp = chain(
        Shape {
            general: true,
            rate: true,
            ..BASE
        },
        3,
    );
    let mut solver = RiccatiIpmBackend::setup(&qp, RiccatiIpmSettings::default()).unwrap();
    solver.solve().unwrap();
    let mut moved = qp.clone();
    let q: Vec<f64> = qp.q().iter().map(|v| 0.7 * v + 0.1).collect();
    moved.set_q(&q).unwrap();
    // Stage rows widened, dynamics rows kept.
    let (l, u): (Vec<f64>, Vec<f64>) = qp
        .l()
        .iter()
        .zip(qp.u())
        .map(|(&a, &b)| if a == b { (a, b) } else { (a - 0.05, b + 0.05) })
        .unzip();
    moved.set_bounds(&l, &u).unwrap();
    let pv: Vec<f64> = qp.p().nzval.iter().map(|v| 1.1 * v).collect();
    moved.set_p_values(&pv).unwrap();
    let av: Vec<f64> = qp
        .a()
        .nzval
        .iter()
        .map(|&v| if v == 1.0 { 1.0 } else { 0.999 * v })
        .collect();
    moved.set_a_values(&av).unwrap();
    solver.update_q(&q).unwrap();
    solver.update_bounds(&l, &u).unwrap();
    solver.update_p_values(&pv).unwrap();
    solver.update_a_values(&av).unwrap();
    let updated = solver.solve().unwrap();
    let mut fresh = RiccatiIpmBackend::setup(&moved, RiccatiIpmSettings::default()).unwrap();
    let reference = fresh.solve().unwrap();
    assert_eq!(updated.status, Status::Solved);
    assert_eq!(updated.objective, reference.objective);
    assert_eq!(solver.solution().z, fresh.solution().z);
}

#[test]
fn a_warm_start_from_the_solution_takes_few_iterations() {
    let qp = chain(
        Shape {
            rate: true,
            general: true,
            ..BASE
        },
        4,
    );
    let mut solver = RiccatiIpmBackend::setup(&qp, RiccatiIpmSettings::default()).unwrap();
    let cold = solver.solve().unwrap();
    let (z, y) = (solver.solution().z.to_vec(), solver.solution().y.to_vec());
    solver.warm_start(&z, &y).unwrap();
    let warm = solver.solve().unwrap();
    assert_eq!(warm.status, Status::Solved);
    assert!(
        warm.iterations < cold.iterations,
        "warm {} vs cold {}",
        warm.iterations,
        cold.iterations
    );
    assert!((warm.objective - cold.objective).abs() <= 1e-8 * cold.objective.abs().max(1.0));
    // The warm start is used once: the next solve is cold again.
    assert_eq!(solver.solve().unwrap().iterations, cold.iterations);
    // Bad warm starts are errors.
    assert!(solver.warm_start(&z[1..], &y).is_err());
    let mut nan = z.clone();
    nan[0] = f64::NAN;
    assert!(solver.warm_start(&nan, &y).is_err());
}

#[test]
fn an_infeasible_chain_has_a_checked_certificate() {
    // x₁ = v₀ with v₀ ∈ [−1, 1] and x₁ ≥ 2.
    let p = CscMatrix::identity(2);
    let a = CscMatrix::from_triplets(
        "A",
        3,
        2,
        &[0, 0, 1, 2],
        &[0, 1, 0, 1],
        &[-1.0, 1.0, 1.0, 1.0],
    )
    .unwrap();
    let qp = Qp::new(
        p,
        vec![0.0, 0.0],
        0.0,
        a,
        vec![0.0, -1.0, 2.0],
        vec![0.0, 1.0, f64::INFINITY],
    )
    .unwrap()
    .with_stages(
        StageStructure::new(vec![
            Stage {
                state: vec![],
                inputs: vec![0],
                dynamics: vec![0],
                rows: vec![1],
            },
            Stage {
                state: vec![1],
                inputs: vec![],
                dynamics: vec![],
                rows: vec![2],
            },
        ])
        .unwrap(),
    )
    .unwrap();
    let mut solver = RiccatiIpmBackend::setup(&qp, RiccatiIpmSettings::default()).unwrap();
    let sum = solver.solve().unwrap();
    assert_eq!(sum.status, Status::PrimalInfeasible);
    // The certificate, checked here from its definition.
    let y = solver.solution().y;
    let mut sigma = 0.0;
    for i in 0..3 {
        if y[i] > 0.0 {
            assert!(qp.u()[i].is_finite());
            sigma += qp.u()[i] * y[i];
        } else if y[i] < 0.0 {
            assert!(qp.l()[i].is_finite());
            sigma += qp.l()[i] * y[i];
        }
    }
    let mut aty = vec![0.0; 2];
    qp.a().tr_mul_add(y, &mut aty);
    let aty_norm = aty.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(
        sigma < 0.0 && aty_norm <= 1e-8 * (-sigma),
        "σ {sigma}, ‖Aᵀy‖ {aty_norm}"
    );
}

#[test]
fn a_long_chain_is_solved() {
    let qp = chain(
        Shape {
            stages: 400,
            rate: true,
            general: true,
            growth: 0.9,
            ..BASE
        },
        5,
    );
    let (status, want, _) = clarabel(&qp);
    assert_eq!(status, Status::Solved);
    let mut solver = RiccatiIpmBackend::setup(&qp, RiccatiIpmSettings::default()).unwrap();
    let sum = solver.solve().unwrap();
    assert_eq!(sum.status, Status::Solved);
    assert!((sum.objective - want).abs() <= 1e-8 * want.abs().max(1.0));
}
