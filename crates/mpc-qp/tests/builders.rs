//! The condensed and sparse builders: the objective is J, both formulations
//! agree with constraints, updates equal rebuilds, and (proptest) the stored
//! upper triangle of P is the Hessian of the cost of formats.md in the QP's
//! variables, PSD, with l ≤ u, on random small problems.

mod common;

use common::*;
use mpc_qp::{
    build, Constraints, Formulation, MpcError, MpcFormulation, MpcProblem, MpcQp, SoftWeights,
    Terminal, Tracking,
};
use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use qp_backends::{Backend, CommonSettings, Qp, Status};

fn solve(qp: &Qp) -> (Vec<f64>, f64) {
    let settings = CommonSettings {
        tol: 1e-9,
        ..CommonSettings::default()
    };
    let mut solver = Backend::Clarabel.setup(qp, &settings).unwrap();
    let summary = solver.solve().unwrap();
    assert_eq!(summary.status, Status::Solved);
    (solver.solution().z.to_vec(), summary.objective)
}

/// Bitwise equality of two QPs: every matrix, vector and constant.
fn assert_same_qp(a: &Qp, b: &Qp, what: &str) {
    assert_eq!(a.p(), b.p(), "{what}: P");
    assert_eq!(a.a(), b.a(), "{what}: A");
    assert_eq!(a.q(), b.q(), "{what}: q");
    assert_eq!(a.c().to_bits(), b.c().to_bits(), "{what}: c");
    assert_eq!(a.l(), b.l(), "{what}: l");
    assert_eq!(a.u(), b.u(), "{what}: u");
}

/// Inputs of a fixed pattern, for objective checks at points that are not optimal.
fn some_inputs(pb: &MpcProblem, scale: f64) -> Vec<DVector<f64>> {
    (0..pb.horizon)
        .map(|k| DVector::from_fn(pb.m(), |i, _| scale * ((k * 3 + i) as f64 * 0.7).sin()))
        .collect()
}

/// Whether `mq` is the condensed form pre-stabilized by a feedback gain.
fn prestabilized(mq: &MpcQp) -> bool {
    matches!(mq, MpcQp::Condensed(c) if c.prestabilizing_gain().is_some())
}

#[test]
fn objective_equals_the_cost_j_at_lifted_points() {
    let mut cases = vec![constrained(7, true), constrained(5, false)];
    let mut pb = problem(
        quadrotor_model(),
        12,
        Tracking::Output,
        Terminal::OutputDare { p: psd(3, 3, 0.5) },
    );
    pb.reference = references(3, 1, 1.0);
    pb.constraints.y_min = Some(DVector::from_row_slice(&[-0.2]));
    pb.constraints.soft_y = Some(SoftWeights { l1: 3.0, l2: 0.0 });
    cases.push(pb);
    let mut pb = problem(
        mimo_model(false),
        6,
        Tracking::State,
        Terminal::State { p: psd(3, 2, 0.5) },
    );
    pb.reference = references(3, 3, 1.0);
    pb.u_reference = references(2, 2, 0.3);
    cases.push(pb);
    for pb in &cases {
        for f in Formulation::ALL {
            let mq = build(pb, f).unwrap();
            for scale in [0.0, 0.5, 3.0] {
                let u = some_inputs(pb, scale);
                let z = mq.lift(&u).unwrap();
                let (obj, j) = (mq.qp().objective(&z), pb.cost(&u));
                assert!(
                    rel(obj, j) < 1e-12,
                    "{f}: objective {obj} vs J {j} (scale {scale})"
                );
                // z holds u itself, or v = u − Hx when the condensed form is
                // pre-stabilized (an unstable model): then u comes back to
                // rounding.
                let mut u0 = vec![0.0; pb.m()];
                mq.first_input_into(&z, &mut u0).unwrap();
                if prestabilized(&mq) {
                    assert!(rel_diff(&mq.inputs(&z).unwrap(), &u) < 1e-13);
                    assert!(rel_diff(&[DVector::from_vec(u0)], &u[..1]) < 1e-13);
                } else {
                    assert_eq!(mq.inputs(&z).unwrap(), u);
                    assert_eq!(u0, u[0].as_slice());
                }
                let x = mq.states(&z).unwrap();
                assert!(rel_diff(&x, &pb.rollout(&u)) < 1e-14);
                // A lifted sparse point satisfies the dynamics rows (the first N·n).
                if f == Formulation::Sparse {
                    let mut az = vec![0.0; mq.qp().m()];
                    mq.qp().a().mul_add(&z, &mut az);
                    for i in 0..pb.horizon * pb.n() {
                        assert!((az[i] - mq.qp().l()[i]).abs() < 1e-12, "dynamics row {i}");
                    }
                }
            }
        }
    }
}

#[test]
fn condensed_and_sparse_agree_with_constraints() {
    for (pb, label) in [
        (constrained(10, true), "soft x and y"),
        (constrained(6, false), "soft y, hard x"),
    ] {
        let mut costs = Vec::new();
        let mut firsts = Vec::new();
        for f in Formulation::ALL {
            let mq = build(&pb, f).unwrap();
            let (z, obj) = solve(mq.qp());
            let u = mq.inputs(&z).unwrap();
            let j = pb.cost(&u);
            assert!(rel(obj, j) < 1e-7, "{label}, {f}: objective {obj} vs J {j}");
            assert!(rel(mq.qp().objective(&z), obj) < 1e-12);
            costs.push(j);
            let mut u0 = vec![0.0; pb.m()];
            mq.first_input_into(&z, &mut u0).unwrap();
            firsts.push(u0);
        }
        assert!(
            rel(costs[0], costs[1]) < 1e-7,
            "{label}: sparse {} vs condensed {}",
            costs[0],
            costs[1]
        );
        // Some constraint is active: the unconstrained optimum is cheaper.
        let ric = mpc_qp::solve_riccati(&pb).unwrap();
        assert!(
            pb.cost(&ric.inputs) > costs[0] + 1e-3 || ric.cost < costs[0] - 1e-3,
            "{label}: nothing active"
        );
        assert!((firsts[0][0] - firsts[1][0]).abs() < 1e-5);
    }
}

/// How many entries of `v` lie within `tol` of a finite bound, and the
/// largest violation.
fn against(v: &DVector<f64>, lo: &Option<DVector<f64>>, hi: &Option<DVector<f64>>) -> (usize, f64) {
    let (mut active, mut worst) = (0, 0.0_f64);
    for i in 0..v.len() {
        for (b, sign) in [(lo, -1.0), (hi, 1.0)] {
            let Some(b) = b else { continue };
            if !b[i].is_finite() {
                continue;
            }
            let excess = sign * (v[i] - b[i]);
            worst = worst.max(excess);
            if excess.abs() <= 1e-6 {
                active += 1;
            }
        }
    }
    (active, worst)
}

/// Every row family (inputs, rates, states, outputs with D ≠ 0) checked
/// against its definition in formats.md on the solution of both
/// formulations, each family with an active bound somewhere.
#[test]
fn hard_state_and_output_bounds_agree_and_hold() {
    let mut pb = constrained(8, false);
    pb.constraints.soft_y = None;
    pb.constraints.y_min = Some(DVector::from_row_slice(&[-3.0, -0.3]));
    pb.constraints.y_max = Some(DVector::from_row_slice(&[1.5, 0.45]));
    pb.constraints.x_min = Some(DVector::from_row_slice(&[-0.01, f64::NEG_INFINITY, -1.0]));
    pb.constraints.x_max = Some(DVector::from_row_slice(&[1.2, f64::INFINITY, 1.0]));
    assert!(pb.model.d.as_ref().is_some_and(|d| d.amax() > 0.0), "D ≠ 0");
    let c = pb.constraints.clone();
    let mut costs = Vec::new();
    for f in Formulation::ALL {
        let mq = build(&pb, f).unwrap();
        let (z, _) = solve(mq.qp());
        let u = mq.inputs(&z).unwrap();
        let x = pb.rollout(&u);
        // [u, Δu, x, y (k < N, with D), y_N]: active bounds and the worst
        // violation of each family
        let mut active = [0usize; 5];
        let mut worst = [0.0f64; 5];
        let mut note = |fam: usize, (a, w): (usize, f64)| {
            active[fam] += a;
            worst[fam] = worst[fam].max(w);
        };
        for k in 0..pb.horizon {
            note(0, against(&u[k], &c.u_min, &c.u_max));
            let prev = if k == 0 {
                pb.u_prev.clone()
            } else {
                u[k - 1].clone()
            };
            note(1, against(&(&u[k] - prev), &c.du_min, &c.du_max));
        }
        for k in 1..=pb.horizon {
            note(2, against(&x[k], &c.x_min, &c.x_max));
            let (fam, y) = if k < pb.horizon {
                (3, pb.output(&x[k], Some(&u[k])))
            } else {
                (4, pb.output(&x[k], None))
            };
            note(fam, against(&y, &c.y_min, &c.y_max));
        }
        for (fam, name) in ["u", "Δu", "x", "y = Cx + Du", "y_N = Cx_N"]
            .iter()
            .enumerate()
        {
            assert!(
                worst[fam] <= 1e-7,
                "{f}: {name} bounds violated by {:e}",
                worst[fam]
            );
            assert!(
                active[fam] > 0,
                "{f}: no {name} bound is active: the test checks nothing there"
            );
        }
        costs.push(pb.cost(&u));
    }
    assert!(
        rel(costs[0], costs[1]) < 1e-7,
        "sparse {} vs condensed {}",
        costs[0],
        costs[1]
    );
}

/// A second set of parameters for the update tests.
fn modified(pb: &MpcProblem) -> MpcProblem {
    let mut p2 = pb.clone();
    p2.x0 = DVector::from_fn(pb.n(), |i, _| 0.3 * i as f64 - 0.4);
    p2.u_prev = DVector::from_fn(pb.m(), |i, _| 0.05 * (i as f64 + 1.0));
    p2.reference = references(pb.horizon + 1, pb.reference_len(), -0.8);
    p2.u_reference = references(pb.horizon, pb.m(), 0.15);
    p2
}

#[test]
fn update_equals_rebuild_bitwise() {
    let mut cases = vec![constrained(6, true)];
    let mut pb = problem(
        quadrotor_model(),
        9,
        Tracking::Output,
        Terminal::OutputDare { p: psd(3, 3, 0.2) },
    );
    pb.constraints.x_max = Some(DVector::from_row_slice(&[1.0, 2.0, f64::INFINITY]));
    pb.constraints.du_min = Some(DVector::from_row_slice(&[-0.5]));
    pb.constraints.soft_x = Some(SoftWeights { l1: 1.0, l2: 1.0 });
    cases.push(pb);
    let mut pb = problem(
        mimo_model(false),
        5,
        Tracking::State,
        Terminal::State { p: psd(3, 3, 0.1) },
    );
    pb.constraints.y_min = Some(DVector::from_row_slice(&[-1.0, -1.0]));
    pb.constraints.du_max = Some(DVector::from_row_slice(&[0.2, 0.2]));
    cases.push(pb);
    for pb in &cases {
        let p2 = modified(pb);
        for f in Formulation::ALL {
            let fresh = build(&p2, f).unwrap();
            // One setter at a time.
            let mut mq = build(pb, f).unwrap();
            mq.update_x0(p2.x0.as_slice()).unwrap();
            mq.update_u_prev(p2.u_prev.as_slice()).unwrap();
            for k in 0..=pb.horizon {
                mq.set_reference(k, p2.reference_at(k).as_slice()).unwrap();
            }
            for k in 0..pb.horizon {
                mq.set_u_reference(k, p2.u_reference_at(k).as_slice())
                    .unwrap();
            }
            assert_same_qp(mq.qp(), fresh.qp(), &format!("{f}, single setters"));
            assert_eq!(mq.x0(), p2.x0.as_slice());
            assert_eq!(
                mq.reference(pb.horizon).unwrap(),
                p2.reference_at(pb.horizon).as_slice()
            );
            assert!(mq.reference(pb.horizon + 1).is_none() && mq.u_reference(pb.horizon).is_none());
            // The window setters, in the other order.
            let mut mq = build(pb, f).unwrap();
            let rl = pb.reference_len();
            mq.set_references_with(&mut |k, r| r.copy_from_slice(p2.reference_at(k).as_slice()))
                .unwrap();
            mq.set_u_references_with(&mut |k, u| {
                u.copy_from_slice(p2.u_reference_at(k).as_slice())
            })
            .unwrap();
            mq.update_u_prev(p2.u_prev.as_slice()).unwrap();
            mq.update_x0(p2.x0.as_slice()).unwrap();
            assert_same_qp(mq.qp(), fresh.qp(), &format!("{f}, window setters"));
            // And back: the original QP again.
            mq.update_x0(pb.x0.as_slice()).unwrap();
            mq.update_u_prev(pb.u_prev.as_slice()).unwrap();
            mq.set_references_with(&mut |k, r| r.copy_from_slice(pb.reference_at(k).as_slice()))
                .unwrap();
            mq.set_u_references_with(&mut |k, u| {
                u.copy_from_slice(pb.u_reference_at(k).as_slice())
            })
            .unwrap();
            assert_same_qp(mq.qp(), build(pb, f).unwrap().qp(), &format!("{f}, back"));
            assert_eq!(rl, mq.reference(0).unwrap().len());
        }
    }
}

#[test]
fn bad_updates_are_errors_and_change_nothing() {
    let pb = constrained(4, true);
    for f in Formulation::ALL {
        let mut mq = build(&pb, f).unwrap();
        let before = mq.qp().clone();
        assert!(matches!(
            mq.update_x0(&[1.0, 2.0]),
            Err(MpcError::DimensionMismatch { .. })
        ));
        assert!(matches!(
            mq.update_x0(&[1.0, f64::NAN, 0.0]),
            Err(MpcError::NonFinite { index: 1, .. })
        ));
        assert!(mq.update_u_prev(&[f64::INFINITY, 0.0]).is_err());
        assert!(mq.set_reference(5, &[0.0, 0.0]).is_err());
        assert!(mq.set_reference(4, &[0.0]).is_err());
        assert!(mq.set_u_reference(4, &[0.0, 0.0]).is_err());
        assert!(mq
            .set_references_with(&mut |k, r| if k == 2 {
                r[0] = f64::NAN
            })
            .is_err());
        assert!(mq
            .set_u_references_with(&mut |_, u| u[1] = f64::INFINITY)
            .is_err());
        assert_same_qp(mq.qp(), &before, &format!("{f}, after refused updates"));
        let z = vec![0.0; mq.qp().n() + 1];
        let mut u0 = vec![0.0; 2];
        assert!(
            mq.inputs(&z).is_err()
                && mq.states(&z).is_err()
                && mq.first_input_into(&z, &mut u0).is_err()
        );
        let mut out = vec![0.0; 3];
        assert!(mq.shift(&z[1..], &mut out).is_err());
        assert!(mq.lift(&[DVector::zeros(2)]).is_err());
    }
    // Bad problems are errors at build.
    let mut bad = pb.clone();
    bad.constraints.u_min = Some(DVector::from_row_slice(&[2.0, 0.0]));
    assert!(
        build(&bad, Formulation::Sparse).is_err() && build(&bad, Formulation::Condensed).is_err()
    );
    let mut bad = pb.clone();
    bad.model.b = DMatrix::zeros(2, 2);
    assert!(
        build(&bad, Formulation::Sparse).is_err() && build(&bad, Formulation::Condensed).is_err()
    );
    let mut bad = pb;
    bad.reference = vec![DVector::zeros(3)];
    assert!(
        build(&bad, Formulation::Sparse).is_err() && build(&bad, Formulation::Condensed).is_err()
    );
}

#[test]
fn shift_moves_every_block_one_step() {
    let pb = constrained(5, true);
    for f in Formulation::ALL {
        let mq = build(&pb, f).unwrap();
        let u = some_inputs(&pb, 2.0);
        let z = mq.lift(&u).unwrap();
        let mut out = vec![0.0; z.len()];
        mq.shift(&z, &mut out).unwrap();
        // The input blocks of z (u, or v when pre-stabilized) move one step.
        let m = pb.m();
        for k in 0..pb.horizon - 1 {
            assert_eq!(out[k * m..(k + 1) * m], z[(k + 1) * m..(k + 2) * m]);
        }
        let last = (pb.horizon - 1) * m;
        assert_eq!(out[last..last + m], z[last..last + m]);
        if !prestabilized(&mq) {
            let us = mq.inputs(&out).unwrap();
            for k in 0..pb.horizon - 1 {
                assert_eq!(us[k], u[k + 1]);
            }
            assert_eq!(us[pb.horizon - 1], u[pb.horizon - 1]);
        }
        if f == Formulation::Sparse {
            let (xs, x) = (mq.states(&out).unwrap(), mq.states(&z).unwrap());
            for k in 1..pb.horizon {
                assert_eq!(xs[k], x[k + 1]);
            }
        }
        // The slacks of the last step are repeated, the others moved.
        let len = z.len();
        assert!(
            z[len - 1] != 0.0 || z[len - 2] != 0.0,
            "some slack is active"
        );
        assert_eq!(out[len - 1], z[len - 1]);
    }
}

#[test]
fn formulation_names_and_serde() {
    assert_eq!(
        serde_json::to_string(&Formulation::Sparse).unwrap(),
        "\"sparse\""
    );
    let f: Formulation = serde_json::from_str("\"condensed\"").unwrap();
    assert_eq!(f, Formulation::Condensed);
    assert_eq!(Formulation::Condensed.to_string(), "condensed");
    let mq = MpcQp::build(&constrained(3, false), Formulation::Sparse).unwrap();
    assert_eq!(mq.formulation(), Formulation::Sparse);
    assert_eq!((mq.horizon(), mq.n_states(), mq.n_inputs()), (3, 3, 2));
    // Sparse: u, x, slacks; the condensed one has only u and slacks.
    let mc = MpcQp::build(&constrained(3, false), Formulation::Condensed).unwrap();
    assert_eq!(mq.qp().n() - mc.qp().n(), 3 * 3);
}

// ---------------------------------------------------------------------------
// Properties on random small problems.
// ---------------------------------------------------------------------------

fn mat(rows: usize, cols: usize, v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_fn(rows, cols, |i, j| v[(i * cols + j) % v.len()])
}

#[derive(Debug, Clone)]
struct Spec {
    n: usize,
    m: usize,
    p: usize,
    horizon: usize,
    output: bool,
    dare: bool,
    with_d: bool,
    vals: Vec<f64>,
    bounds: Vec<f64>,
    which: Vec<bool>,
    soft: (bool, bool),
}

fn spec() -> impl Strategy<Value = Spec> {
    (
        1usize..4,
        1usize..3,
        1usize..3,
        1usize..6,
        any::<bool>(),
        any::<bool>(),
        any::<bool>(),
        prop::collection::vec(-1.0f64..1.0, 40),
        prop::collection::vec(0.1f64..2.0, 16),
        prop::collection::vec(any::<bool>(), 16),
        (any::<bool>(), any::<bool>()),
    )
        .prop_map(
            |(n, m, p, horizon, output, dare, with_d, vals, bounds, which, soft)| Spec {
                n,
                m,
                p,
                horizon,
                output,
                dare,
                with_d,
                vals,
                bounds,
                which,
                soft,
            },
        )
}

fn random_problem(s: &Spec) -> MpcProblem {
    let v = &s.vals;
    let a = mat(s.n, s.n, &v[0..]);
    let b = mat(s.n, s.m, &v[7..]);
    let c = mat(s.p, s.n, &v[13..]);
    let d = mat(s.p, s.m, &v[19..]);
    let rl = if s.output { s.p } else { s.n };
    let lq = mat(rl, rl, &v[23..]);
    let lr = mat(s.m, s.m, &v[29..]);
    let lp = mat(if s.dare || !s.output { s.n } else { s.p }, 2, &v[31..]);
    let terminal = match (s.output, s.dare) {
        (false, _) => Terminal::State {
            p: &lp * lp.transpose(),
        },
        (true, false) => Terminal::Output {
            p: &lp * lp.transpose(),
        },
        (true, true) => Terminal::OutputDare {
            p: &lp * lp.transpose(),
        },
    };
    let bound = |len: usize, off: usize, sign: f64| -> Option<DVector<f64>> {
        s.which[off % 16].then(|| {
            DVector::from_fn(len, |i, _| {
                if s.which[(off + i + 1) % 16] {
                    sign * s.bounds[(off + i) % 16]
                } else {
                    sign * f64::INFINITY
                }
            })
        })
    };
    let constraints = Constraints {
        u_min: bound(s.m, 0, -1.0),
        u_max: bound(s.m, 2, 1.0),
        du_min: bound(s.m, 4, -1.0),
        du_max: bound(s.m, 6, 1.0),
        x_min: bound(s.n, 8, -1.0),
        x_max: bound(s.n, 10, 1.0),
        y_min: bound(s.p, 12, -1.0),
        y_max: bound(s.p, 14, 1.0),
        soft_x: s.soft.0.then_some(SoftWeights {
            l1: 1.0,
            l2: s.bounds[3],
        }),
        soft_y: s.soft.1.then_some(SoftWeights {
            l1: 0.0,
            l2: s.bounds[5],
        }),
    };
    MpcProblem {
        name: "random".into(),
        model: mpc_qp::Model {
            a,
            b,
            c: Some(c),
            d: s.with_d.then_some(d),
            sample_time: None,
        },
        horizon: s.horizon,
        track: if s.output {
            Tracking::Output
        } else {
            Tracking::State
        },
        q: &lq * lq.transpose(),
        r: &lr * lr.transpose() + DMatrix::identity(s.m, s.m) * 0.1,
        terminal,
        constraints,
        x0: DVector::from_fn(s.n, |i, _| 2.0 * v[(i + 33) % 40]),
        u_prev: DVector::from_fn(s.m, |i, _| v[(i + 37) % 40]),
        reference: vec![DVector::from_fn(rl, |i, _| v[(i + 3) % 40])],
        u_reference: Vec::new(),
        terminal_set: None,
        offset_free: None,
        move_blocking: None,
    }
}

/// The cost of formats.md at inputs `u` and states `x` (x_0..x_N, not
/// necessarily following the dynamics), without the soft penalties.
fn cost_along(pb: &MpcProblem, x: &[DVector<f64>], u: &[DVector<f64>]) -> f64 {
    let quad = |w: &DMatrix<f64>, e: &DVector<f64>| (e.transpose() * w * e)[(0, 0)];
    let nh = pb.horizon;
    let mut j = 0.0;
    for k in 0..nh {
        let e = match pb.track {
            Tracking::State => &x[k] - pb.reference_at(k),
            Tracking::Output => pb.output(&x[k], Some(&u[k])) - pb.reference_at(k),
        };
        j += quad(&pb.q, &e) + quad(&pb.r, &(&u[k] - pb.u_reference_at(k)));
    }
    let r_n = pb.reference_at(nh);
    j + match &pb.terminal {
        Terminal::State { p } => quad(p, &(&x[nh] - &r_n)),
        Terminal::Output { p } => quad(p, &(pb.output(&x[nh], None) - &r_n)),
        Terminal::OutputDare { p } => quad(p, &(&x[nh] - pb.steady_state(&r_n))),
    }
}

/// The slack weights in z order (per step k = 1..N: the soft state rows
/// with a finite bound, then the soft output rows).
fn slack_weights(pb: &MpcProblem) -> Vec<SoftWeights> {
    let c = &pb.constraints;
    let rows = |lo: &Option<DVector<f64>>, hi: &Option<DVector<f64>>, len: usize| {
        (0..len)
            .filter(|&i| {
                lo.as_ref().is_some_and(|b| b[i].is_finite())
                    || hi.as_ref().is_some_and(|b| b[i].is_finite())
            })
            .count()
    };
    let mut per_step = Vec::new();
    if let Some(w) = c.soft_x {
        per_step.extend(std::iter::repeat_n(w, rows(&c.x_min, &c.x_max, pb.n())));
    }
    if let Some(w) = c.soft_y {
        per_step.extend(std::iter::repeat_n(w, rows(&c.y_min, &c.y_max, pb.p())));
    }
    (0..pb.horizon).flat_map(|_| per_step.clone()).collect()
}

/// The objective of formats.md as a function of the variables z of a
/// formulation, before any constraint: the inputs, the states (sparse) or
/// their rollout (condensed), the slacks paying l1·s + l2·s².
fn definition_objective(pb: &MpcProblem, f: Formulation, z: &[f64]) -> f64 {
    let (n, m, nh) = (pb.n(), pb.m(), pb.horizon);
    let u: Vec<DVector<f64>> = (0..nh)
        .map(|k| DVector::from_column_slice(&z[k * m..(k + 1) * m]))
        .collect();
    let (x, slacks_at) = match f {
        Formulation::Condensed => (pb.rollout(&u), nh * m),
        Formulation::Sparse => {
            let mut x = vec![pb.x0.clone()];
            for k in 0..nh {
                let at = nh * m + k * n;
                x.push(DVector::from_column_slice(&z[at..at + n]));
            }
            (x, nh * (m + n))
        }
    };
    let soft: f64 = slack_weights(pb)
        .iter()
        .zip(&z[slacks_at..])
        .map(|(w, s)| w.l1 * s + w.l2 * s * s)
        .sum();
    cost_along(pb, &x, &u) + soft
}

/// Compares every entry (i ≤ j) of the stored upper triangle of P with the
/// second difference of [`definition_objective`] (exact for a quadratic, up
/// to rounding); returns how many entries were compared.
fn p_matches_definition(pb: &MpcProblem, f: Formulation, qp: &Qp) -> Result<usize, TestCaseError> {
    let nz = qp.n();
    let mut upper = DMatrix::<f64>::zeros(nz, nz);
    for (i, j, v) in qp.p().triplets() {
        upper[(i, j)] += v;
    }
    let e = |idx: &[usize]| {
        let mut z = vec![0.0; nz];
        for &i in idx {
            z[i] += 1.0;
        }
        definition_objective(pb, f, &z)
    };
    let f0 = e(&[]);
    let single: Vec<f64> = (0..nz).map(|i| e(&[i])).collect();
    let scale = 1.0 + f0.abs() + single.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    let mut checked = 0;
    for j in 0..nz {
        for i in 0..=j {
            let h = e(&[i, j]) - single[i] - single[j] + f0;
            let tol = 1e-9 * (scale + upper.amax());
            prop_assert!(
                (h - upper[(i, j)]).abs() <= tol,
                "{}: P[{}][{}] = {} but the definition gives {}",
                f,
                i,
                j,
                upper[(i, j)],
                h
            );
            checked += 1;
        }
    }
    Ok(checked)
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 96,
        rng_seed: proptest::test_runner::RngSeed::Fixed(0x6d70_6371),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn builders_give_symmetric_psd_p_and_ordered_bounds(s in spec()) {
        let pb = random_problem(&s);
        for f in Formulation::ALL {
            let mq = build(&pb, f).unwrap();
            let qp = mq.qp();
            prop_assert!(qp.p().is_upper_triangular());
            // Each entry of the stored upper triangle is the second
            // difference of the objective of formats.md in the QP's variables.
            let checked = p_matches_definition(&pb, f, qp)?;
            prop_assert_eq!(checked, qp.n() * (qp.n() + 1) / 2);
            let p = dense_sym(qp.p());
            let scale = p.amax().max(1.0);
            let emin = p.symmetric_eigenvalues().min();
            prop_assert!(emin >= -1e-10 * scale, "{f}: eigenvalue {emin}");
            prop_assert!(qp.l().iter().zip(qp.u()).all(|(l, u)| l <= u));
            prop_assert!(qp.validate().is_ok());
            // The objective at a lifted point is J.
            let u: Vec<DVector<f64>> = (0..pb.horizon)
                .map(|k| DVector::from_fn(pb.m(), |i, _| s.vals[(k + i) % 40]))
                .collect();
            let z = mq.lift(&u).unwrap();
            let (obj, j) = (qp.objective(&z), pb.cost(&u));
            prop_assert!(rel(obj, j) < 1e-11, "{f}: objective {obj} vs J {j}");
        }
    }
}

// ---------------------------------------------------------------------------
// The shared reference problems (tests/data/problems, copied from shared/problems).
// ---------------------------------------------------------------------------

#[test]
fn shared_reference_problems_reach_their_reference_cost() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/data/problems");
    for name in [
        "oscillating_masses_N15",
        "soft_double_integrator",
        "uav_state_tracking",
        "formats_example",
        "aircraft_ts005_input_bounds",
    ] {
        let text = std::fs::read_to_string(format!("{dir}/{name}.json")).unwrap();
        let pb = MpcProblem::from_json_str(&text).unwrap();
        let reference: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(format!("{dir}/{name}.ref.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(reference["status"], "solved");
        let j_ref = reference["cost"].as_f64().unwrap();
        for f in Formulation::ALL {
            let mq = build(&pb, f).unwrap();
            let (z, obj) = solve(mq.qp());
            let j = pb.cost(&mq.inputs(&z).unwrap());
            assert!(
                rel(j, j_ref) < 1e-7,
                "{name}, {f}: J = {j}, reference {j_ref}"
            );
            assert!(
                rel(obj, j_ref) < 1e-7,
                "{name}, {f}: objective = {obj}, reference {j_ref}"
            );
        }
    }
}

// ---------------------------------------------------------------------------
// The row blocks each formulation records, and the formulation a backend prefers.
// ---------------------------------------------------------------------------

/// The row blocks tile the rows of A in order, and each block's rows of step
/// k + 1 repeat the constant bounds of step k (k ≥ 1).
#[test]
fn row_blocks_tile_the_rows_step_by_step() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/data/problems");
    for name in [
        "soft_double_integrator",
        "uav_state_tracking",
        "formats_example",
        "aircraft_ts005_input_bounds",
    ] {
        let text = std::fs::read_to_string(format!("{dir}/{name}.json")).unwrap();
        let pb = MpcProblem::from_json_str(&text).unwrap();
        for f in Formulation::ALL {
            let mq = build(&pb, f).unwrap();
            let blocks = mq.row_blocks();
            let mut next = 0;
            for &(off, size, count) in blocks {
                assert_eq!(off, next, "{name}, {f}: blocks are contiguous");
                assert!(size > 0 && count == pb.horizon, "{name}, {f}");
                next = off + size * count;
            }
            assert_eq!(next, mq.qp().m(), "{name}, {f}: blocks cover every row");
            // The sparse dynamics block holds n rows per step, equalities.
            if f == Formulation::Sparse {
                assert_eq!(blocks[0].1, pb.n(), "{name}: dynamics block");
                let (l, u) = (mq.qp().l(), mq.qp().u());
                assert!((0..pb.n() * pb.horizon).all(|i| l[i] == u[i]), "{name}");
            }
            // With x₀ = 0 and u_prev = 0 nothing shifts the bounds: the rows of
            // steps 1.. of a block repeat their bounds step after step.
            let zero_x0 = {
                let mut q = mq.clone();
                q.update_x0(&vec![0.0; pb.n()]).unwrap();
                q.update_u_prev(&vec![0.0; pb.m()]).unwrap();
                q
            };
            let (l0, u0) = (zero_x0.qp().l(), zero_x0.qp().u());
            for &(off, size, count) in blocks {
                for k in 1..count.saturating_sub(1) {
                    for i in 0..size {
                        let (a, b) = (off + k * size + i, off + (k + 1) * size + i);
                        assert_eq!(
                            (l0[a].to_bits(), u0[a].to_bits()),
                            (l0[b].to_bits(), u0[b].to_bits()),
                            "{name}, {f}: row {a} vs {b}"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn each_backend_gets_the_formulation_of_its_preferred_form() {
    use qp_backends::ProblemForm;
    for backend in Backend::ALL {
        let want = match backend.capabilities().preferred_form {
            ProblemForm::Dense => Formulation::Condensed,
            ProblemForm::Sparse => Formulation::Sparse,
        };
        assert_eq!(Formulation::preferred_for(backend), want, "{backend}");
    }
    // The subgradient methods are designed for the condensed form.
    assert_eq!(
        Formulation::preferred_for(Backend::Subgradient),
        Formulation::Condensed
    );
    assert_eq!(
        Formulation::preferred_for(Backend::NewtonPd),
        Formulation::Sparse
    );
}

/// The problem with the offsets written into the model as one more state
/// that stays at 1: A_a = [[A, e], [0, 1]], B_a = [B; 0], C_a = [C, f].
fn with_constant_state(pb: &MpcProblem, e: &[f64], f: &[f64]) -> MpcProblem {
    let (n, m) = (pb.n(), pb.m());
    let mut a = DMatrix::zeros(n + 1, n + 1);
    a.view_mut((0, 0), (n, n)).copy_from(&pb.model.a);
    for i in 0..n {
        a[(i, n)] = e[i];
    }
    a[(n, n)] = 1.0;
    let mut b = DMatrix::zeros(n + 1, m);
    b.view_mut((0, 0), (n, m)).copy_from(&pb.model.b);
    let c = pb.model.c.as_ref().map(|c| {
        let mut ca = DMatrix::zeros(c.nrows(), n + 1);
        ca.view_mut((0, 0), (c.nrows(), n)).copy_from(c);
        for i in 0..c.nrows() {
            ca[(i, n)] = f[i];
        }
        ca
    });
    let mut out = pb.clone();
    out.model = mpc_qp::Model::discrete(a, b, c, pb.model.d.clone()).unwrap();
    out.x0 = DVector::from_fn(n + 1, |i, _| if i < n { pb.x0[i] } else { 1.0 });
    let extend = |v: &Option<DVector<f64>>, inf: f64| {
        v.as_ref()
            .map(|v| DVector::from_fn(n + 1, |i, _| if i < n { v[i] } else { inf }))
    };
    out.constraints.x_min = extend(&pb.constraints.x_min, f64::NEG_INFINITY);
    out.constraints.x_max = extend(&pb.constraints.x_max, f64::INFINITY);
    out
}

#[test]
fn model_offsets_equal_an_augmented_constant_state() {
    let stable = constrained(6, true);
    // An unstable plant: the condensed form is pre-stabilized (z holds v).
    let mut unstable = constrained(6, true);
    unstable.model.a[(0, 0)] = 1.5;
    let MpcQp::Condensed(c) = build(&unstable, Formulation::Condensed).unwrap() else {
        unreachable!()
    };
    assert!(c.prestabilizing_gain().is_some());
    for pb in [stable, unstable] {
        check_offsets_against_a_constant_state(&pb);
    }
}

fn check_offsets_against_a_constant_state(pb: &MpcProblem) {
    let pb = pb.clone();
    let (e, f) = ([0.1, -0.05, 0.2], [0.3, -0.1]);
    let aug = with_constant_state(&pb, &e, &f);
    let (z_aug, obj_aug) = solve(build(&aug, Formulation::Sparse).unwrap().qp());
    let u_aug = build(&aug, Formulation::Sparse)
        .unwrap()
        .inputs(&z_aug)
        .unwrap();
    for form in Formulation::ALL {
        let mut mq = build(&pb, form).unwrap();
        mq.update_offsets(&e, &f).unwrap();
        assert_eq!(mq.offsets(), (&e[..], &f[..]));
        // the objective at lifted points is J of the augmented problem
        for scale in [0.0, 0.5, 2.0] {
            let u = some_inputs(&pb, scale);
            let obj = mq.qp().objective(&mq.lift(&u).unwrap());
            let j = aug.cost(&u);
            assert!(rel(obj, j) < 1e-12, "{form}: objective {obj} vs J {j}");
            let x = mq.states(&mq.lift(&u).unwrap()).unwrap();
            let xa = aug.rollout(&u);
            for k in 0..=pb.horizon {
                assert!((&x[k] - xa[k].rows(0, 3)).amax() < 1e-13);
            }
        }
        // the optimum is the augmented problem's
        let (z, obj) = solve(mq.qp());
        assert!(rel(obj, obj_aug) < 1e-7, "{form}: {obj} vs {obj_aug}");
        let u = mq.inputs(&z).unwrap();
        assert!(rel_diff(&u, &u_aug) < 1e-5, "{form}: inputs differ");
        // the formulation's own states follow x⁺ = Ax + Bu + e
        let x = mq.states(&z).unwrap();
        let xa = aug.rollout(&u);
        for k in 0..=pb.horizon {
            assert!((&x[k] - xa[k].rows(0, 3)).amax() < 1e-9, "{form}: x_{k}");
        }
        // back to zero offsets: bitwise the fresh build
        mq.update_offsets(&[0.0; 3], &[0.0; 2]).unwrap();
        assert_same_qp(mq.qp(), build(&pb, form).unwrap().qp(), "zero offsets");
        assert!(mq.update_offsets(&[0.0; 2], &[0.0; 2]).is_err());
        assert!(mq.update_offsets(&[0.0; 3], &[f64::NAN, 0.0]).is_err());
    }
}

#[test]
fn model_offsets_move_the_steady_state_of_the_dare_terminal_term() {
    let mut pb = problem(
        mimo_model(true),
        8,
        Tracking::Output,
        Terminal::OutputDare {
            p: psd(3, 3, 0.2) + DMatrix::identity(3, 3),
        },
    );
    pb.reference = references(10, 2, 1.0);
    let (e, f) = ([0.05, -0.1, 0.02], [-0.2, 0.4]);
    let (n, m) = (3, 2);
    // x̄ = state part of pinv([[A − I, B], [C, D]]) (−e, r_N − f), computed here
    let model = &pb.model;
    let (c, d) = (model.c.clone().unwrap(), model.d_or_zero());
    let mut mat = DMatrix::zeros(n + 2, n + m);
    mat.view_mut((0, 0), (n, n))
        .copy_from(&(&model.a - DMatrix::identity(n, n)));
    mat.view_mut((0, n), (n, m)).copy_from(&model.b);
    mat.view_mut((n, 0), (2, n)).copy_from(&c);
    mat.view_mut((n, n), (2, m)).copy_from(&d);
    let r_n = pb.reference_at(pb.horizon);
    let rhs = DVector::from_row_slice(&[-e[0], -e[1], -e[2], r_n[0] - f[0], r_n[1] - f[1]]);
    let xbar = (mat.pseudo_inverse(1e-12).unwrap() * rhs)
        .rows(0, n)
        .into_owned();
    let Terminal::OutputDare { p: pt } = &pb.terminal else {
        unreachable!()
    };
    let ev = DVector::from_row_slice(&e);
    let fv = DVector::from_row_slice(&f);
    let j = |u: &[DVector<f64>]| {
        let mut x = vec![pb.x0.clone()];
        for k in 0..pb.horizon {
            let next = &model.a * &x[k] + &model.b * &u[k] + &ev;
            x.push(next);
        }
        let mut j = 0.0;
        for k in 0..pb.horizon {
            let y = &c * &x[k] + &d * &u[k] + &fv - pb.reference_at(k);
            j += (y.transpose() * &pb.q * &y)[(0, 0)] + (u[k].transpose() * &pb.r * &u[k])[(0, 0)];
        }
        let dx = &x[pb.horizon] - &xbar;
        j + (dx.transpose() * pt * &dx)[(0, 0)]
    };
    for form in Formulation::ALL {
        let mut mq = build(&pb, form).unwrap();
        mq.update_offsets(&e, &f).unwrap();
        for scale in [0.0, 1.0] {
            let u = some_inputs(&pb, scale);
            let obj = mq.qp().objective(&mq.lift(&u).unwrap());
            assert!(rel(obj, j(&u)) < 1e-11, "{form}: {obj} vs {}", j(&u));
        }
    }
}

#[test]
fn one_step_update_with_offsets_equals_the_setters_one_by_one() {
    for pb in [constrained(7, true), {
        let mut pb = constrained(7, false);
        pb.model.a[(0, 0)] = 1.6; // pre-stabilized condensed form
        pb
    }] {
        let (n, m, rl, nh) = (pb.n(), pb.m(), pb.reference_len(), pb.horizon);
        let x0: Vec<f64> = (0..n).map(|i| 0.1 * i as f64 - 0.2).collect();
        let u_prev = vec![0.05; m];
        let refs: Vec<f64> = (0..(nh + 1) * rl).map(|i| (0.3 * i as f64).sin()).collect();
        let urefs: Vec<f64> = (0..nh * m).map(|i| 0.01 * i as f64).collect();
        let (e, f) = (vec![0.02, -0.01, 0.03], vec![0.1, -0.2]);
        for form in Formulation::ALL {
            let mut one = build(&pb, form).unwrap();
            one.update_step_with_offsets(&x0, &u_prev, &refs, &urefs, &e, &f)
                .unwrap();
            let mut many = build(&pb, form).unwrap();
            many.update_offsets(&e, &f).unwrap();
            many.update_step(&x0, &u_prev, &refs, &urefs).unwrap();
            assert_same_qp(one.qp(), many.qp(), "one step vs setters");
            // a bad offset changes nothing
            let before = one.qp().clone();
            assert!(one
                .update_step_with_offsets(&x0, &u_prev, &refs, &urefs, &e, &[f64::NAN, 0.0])
                .is_err());
            assert_same_qp(one.qp(), &before, "refused update");
        }
    }
}
