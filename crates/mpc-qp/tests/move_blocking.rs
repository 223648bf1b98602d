//! Move blocking: the blocked QP has k·m input variables in the condensed
//! form (the sparse one shares them across a block's steps); both
//! formulations agree to 1e-9 and equal an independent solve of the blocked
//! QP (the unblocked sparse QP with the equality rows u_{j+1} = u_j inside
//! each block); blocking [1, …, 1] gives the unblocked QP bit for bit; the
//! cost is J summed over all N steps; the rate bounds act between blocks;
//! validation names `move_blocking`.

mod common;

use common::*;
use mpc_qp::{
    build, Controller, Formulation, MpcError, MpcFormulation, MpcProblem, SoftWeights, Terminal,
    Tracking,
};
use nalgebra::{DMatrix, DVector};
use qp_backends::{Backend, CommonSettings, CscMatrix, Qp, Status};

fn assert_same_qp(a: &Qp, b: &Qp, what: &str) {
    assert_eq!(a.p(), b.p(), "{what}: P");
    assert_eq!(a.a(), b.a(), "{what}: A");
    assert_eq!(a.q(), b.q(), "{what}: q");
    assert_eq!(a.c().to_bits(), b.c().to_bits(), "{what}: c");
    assert_eq!(a.l(), b.l(), "{what}: l");
    assert_eq!(a.u(), b.u(), "{what}: u");
}

fn blocked(pb: &MpcProblem, blocks: &[usize]) -> MpcProblem {
    let mut out = pb.clone();
    out.move_blocking = Some(blocks.to_vec());
    out.validate().expect("valid blocking");
    out
}

/// The unblocked sparse QP of `pb` with the rows u_{j+1} − u_j = 0 inside
/// each block appended: the blocked problem written independently.
fn independent_blocked_qp(pb: &MpcProblem, blocks: &[usize]) -> Qp {
    let mut plain = pb.clone();
    plain.move_blocking = None;
    let mq = build(&plain, Formulation::Sparse).unwrap();
    let qp = mq.qp();
    let m = pb.m();
    let (mut ri, mut ci, mut vi): (Vec<usize>, Vec<usize>, Vec<f64>) = (vec![], vec![], vec![]);
    for (r, c, v) in qp.a().triplets() {
        ri.push(r);
        ci.push(c);
        vi.push(v);
    }
    let mut row = qp.m();
    let mut start = 0;
    for &len in blocks {
        for j in start..start + len - 1 {
            for i in 0..m {
                ri.extend([row, row]);
                ci.extend([j * m + i, (j + 1) * m + i]);
                vi.extend([-1.0, 1.0]);
                row += 1;
            }
        }
        start += len;
    }
    let extra = row - qp.m();
    let a = CscMatrix::from_triplets("A", row, qp.n(), &ri, &ci, &vi).unwrap();
    let mut l = qp.l().to_vec();
    let mut u = qp.u().to_vec();
    l.extend(std::iter::repeat_n(0.0, extra));
    u.extend(std::iter::repeat_n(0.0, extra));
    Qp::new(qp.p().clone(), qp.q().to_vec(), qp.c(), a, l, u).unwrap()
}

fn inputs_of(z: &[f64], m: usize, nh: usize) -> Vec<DVector<f64>> {
    (0..nh)
        .map(|k| DVector::from_column_slice(&z[k * m..(k + 1) * m]))
        .collect()
}

/// max_k ‖a_k − b_k‖∞ / max(1, max ‖b_k‖∞).
fn diff(a: &[DVector<f64>], b: &[DVector<f64>]) -> f64 {
    rel_diff(a, b)
}

/// The unconstrained minimizer of ½zᵀPz + qᵀz (a QP without rows).
fn unconstrained_min(qp: &Qp) -> Vec<f64> {
    assert_eq!(qp.m(), 0);
    let p = dense_sym(qp.p());
    let rhs = -DVector::from_column_slice(qp.q());
    p.cholesky().expect("P ≻ 0").solve(&rhs).as_slice().to_vec()
}

fn problems() -> Vec<MpcProblem> {
    let mut out = vec![constrained(9, false), constrained(9, true)];
    let mut pb = problem(
        quadrotor_model(),
        9,
        Tracking::Output,
        Terminal::OutputDare { p: psd(3, 3, 0.5) },
    );
    pb.reference = references(12, 1, 1.0);
    pb.constraints.du_min = Some(DVector::from_row_slice(&[-0.3]));
    pb.constraints.du_max = Some(DVector::from_row_slice(&[0.3]));
    pb.constraints.y_max = Some(DVector::from_row_slice(&[0.9]));
    pb.constraints.soft_y = Some(SoftWeights { l1: 2.0, l2: 3.0 });
    out.push(pb);
    // An unstable plant (the unblocked condensed form is pre-stabilized).
    // From closer to the origin: blocked inputs cannot hold its state bounds
    // from the default x0.
    let mut pb = constrained(9, false);
    pb.model.a[(0, 0)] = 1.4;
    pb.x0 *= 0.05;
    let mpc_qp::MpcQp::Condensed(c) = build(&pb, Formulation::Condensed).unwrap() else {
        unreachable!()
    };
    assert!(c.prestabilizing_gain().is_some());
    out.push(pb);
    out
}

#[test]
fn one_step_blocks_give_the_unblocked_qp_bit_for_bit() {
    for pb in problems() {
        let ones = blocked(&pb, &vec![1; pb.horizon]);
        for f in Formulation::ALL {
            let mut a = build(&pb, f).unwrap();
            let mut b = build(&ones, f).unwrap();
            assert_same_qp(a.qp(), b.qp(), "build");
            assert_eq!(a.row_blocks(), b.row_blocks());
            // and after updates
            for mq in [&mut a, &mut b] {
                mq.update_x0(&vec![0.3; pb.n()]).unwrap();
                mq.update_u_prev(&vec![-0.1; pb.m()]).unwrap();
                mq.set_references_with(&mut |k, r| r.iter_mut().for_each(|v| *v = 0.1 * k as f64))
                    .unwrap();
            }
            assert_same_qp(a.qp(), b.qp(), "updated");
        }
    }
}

#[test]
fn the_blocked_qp_has_one_input_per_block() {
    let pb = constrained(9, false);
    let bl = blocked(&pb, &[2, 3, 4]);
    let (m, n, nh) = (pb.m(), pb.n(), pb.horizon);
    let c = build(&bl, Formulation::Condensed).unwrap();
    let s = build(&bl, Formulation::Sparse).unwrap();
    let slacks = build(&pb, Formulation::Condensed).unwrap().qp().n() - nh * m;
    assert_eq!(c.qp().n(), 3 * m + slacks);
    assert_eq!(s.qp().n(), 3 * m + nh * n + slacks);
    // The rows: input bounds once per block, rate rows between blocks only.
    let rows_unblocked = build(&pb, Formulation::Condensed).unwrap().qp().m();
    let per_step_u_rows = 2 + 2; // u bounds (2 finite inputs) and rate bounds (2)
    assert_eq!(c.qp().m(), rows_unblocked - (nh - 3) * per_step_u_rows);
}

#[test]
fn both_formulations_equal_an_independent_solve_of_the_blocked_qp_unconstrained() {
    // No bounds: every QP is solved exactly by a linear solve.
    for (pb, blocks) in [
        (
            problem(
                mimo_model(true),
                10,
                Tracking::Output,
                Terminal::OutputDare { p: psd(3, 3, 0.4) },
            ),
            vec![1, 2, 3, 4],
        ),
        (
            problem(
                mimo_model(false),
                8,
                Tracking::State,
                Terminal::State { p: psd(3, 3, 0.1) },
            ),
            vec![3, 5],
        ),
        (
            problem(
                quadrotor_model(),
                12,
                Tracking::Output,
                Terminal::Output { p: psd(1, 1, 0.7) },
            ),
            vec![2, 2, 2, 6],
        ),
    ] {
        let mut pb = pb;
        pb.reference = references(5, pb.reference_len(), 1.0);
        let bl = blocked(&pb, &blocks);
        let (m, nh) = (pb.m(), pb.horizon);
        let ind = independent_blocked_qp(&bl, &blocks);
        let z_ind = kkt_solve(&ind);
        let u_ind = inputs_of(&z_ind, m, nh);
        let j_ind = bl.cost(&u_ind);
        let sparse = build(&bl, Formulation::Sparse).unwrap();
        let u_s = sparse.inputs(&kkt_solve(sparse.qp())).unwrap();
        let cond = build(&bl, Formulation::Condensed).unwrap();
        let u_c = cond.inputs(&unconstrained_min(cond.qp())).unwrap();
        assert!(
            diff(&u_s, &u_ind) < 1e-9,
            "sparse vs independent: {:e}",
            diff(&u_s, &u_ind)
        );
        assert!(
            diff(&u_c, &u_ind) < 1e-9,
            "condensed vs independent: {:e}",
            diff(&u_c, &u_ind)
        );
        assert!(diff(&u_s, &u_c) < 1e-9);
        assert!(rel(bl.cost(&u_c), j_ind) < 1e-9);
        // blocking costs something: the unblocked optimum is cheaper
        let free = mpc_qp::solve_riccati(&pb).unwrap();
        assert!(pb.cost(&free.inputs) < j_ind - 1e-9);
    }
}

#[test]
fn both_formulations_equal_an_independent_solve_of_the_blocked_qp_with_bounds() {
    let settings = CommonSettings {
        tol: 1e-12,
        max_iter: Some(1000),
        ..CommonSettings::default()
    };
    for pb in problems() {
        for blocks in [vec![2, 3, 4], vec![1, 1, 3, 4], vec![9]] {
            let bl = blocked(&pb, &blocks);
            let (m, nh) = (pb.m(), pb.horizon);
            let solve = |qp: &Qp, backend: Backend| {
                let mut s = backend.setup(qp, &settings).unwrap();
                let st = s.solve().unwrap();
                assert_eq!(st.status, Status::Solved, "{backend} on {blocks:?}");
                s.solution().z.to_vec()
            };
            let ind = independent_blocked_qp(&bl, &blocks);
            let u_ind = inputs_of(&solve(&ind, Backend::ActiveSet), m, nh);
            for f in Formulation::ALL {
                let mq = build(&bl, f).unwrap();
                let u = mq.inputs(&solve(mq.qp(), Backend::ActiveSet)).unwrap();
                let d = diff(&u, &u_ind);
                assert!(d < 1e-9, "{f} {blocks:?}: {d:e} from the independent solve");
                // constant within blocks
                let mut start = 0;
                for &len in &blocks {
                    for j in start..start + len {
                        assert_eq!(u[j], u[start]);
                    }
                    start += len;
                }
                // the rate bounds hold between blocks, from u_prev on
                if let (Some(lo), Some(hi)) = (&pb.constraints.du_min, &pb.constraints.du_max) {
                    let mut prev = pb.u_prev.clone();
                    for uj in &u {
                        for i in 0..m {
                            let du = uj[i] - prev[i];
                            assert!(du >= lo[i] - 1e-8 && du <= hi[i] + 1e-8, "{f}: Δu = {du}");
                        }
                        prev = uj.clone();
                    }
                }
                // and Clarabel agrees
                let uc = mq.inputs(&solve(mq.qp(), Backend::Clarabel)).unwrap();
                assert!(diff(&uc, &u_ind) < 1e-6, "{f} clarabel {blocks:?}");
            }
        }
    }
}

#[test]
fn the_objective_is_j_summed_over_all_steps() {
    for pb in problems() {
        let blocks = [2, 3, 4];
        let bl = blocked(&pb, &blocks);
        for f in Formulation::ALL {
            let mq = build(&bl, f).unwrap();
            for scale in [0.0, 0.4, 2.0] {
                let w: Vec<DVector<f64>> = (0..3)
                    .map(|b| DVector::from_fn(pb.m(), |i, _| scale * ((b * 2 + i) as f64).sin()))
                    .collect();
                let u: Vec<DVector<f64>> = (0..9)
                    .map(|j| {
                        w[if j < 2 {
                            0
                        } else if j < 5 {
                            1
                        } else {
                            2
                        }]
                        .clone()
                    })
                    .collect();
                let z = mq.lift(&u).unwrap();
                let (obj, j) = (mq.qp().objective(&z), bl.cost(&u));
                assert!(rel(obj, j) < 1e-11, "{f}: objective {obj} vs J {j}");
                assert_eq!(mq.inputs(&z).unwrap(), u);
                let x = mq.states(&z).unwrap();
                assert!(rel_diff(&x, &bl.rollout(&u)) < 1e-12);
                // the warm start moves the expanded sequence one step and blocks it again
                let mut zs = vec![0.0; z.len()];
                mq.shift(&z, &mut zs).unwrap();
                let us = mq.inputs(&zs).unwrap();
                assert_eq!(us[0], u[1]);
                assert_eq!(us[2], u[3]);
                assert_eq!(us[5], u[6]);
            }
            // inputs that are not blocked have no z
            let mut u = vec![DVector::zeros(pb.m()); 9];
            u[1][0] = 1.0;
            let e = mq.lift(&u).unwrap_err();
            assert!(matches!(e, MpcError::Invalid { ref key, .. } if key == "move_blocking"));
        }
    }
}

#[test]
fn the_controller_runs_blocked_in_both_formulations() {
    let pb = blocked(&constrained(9, false), &[1, 2, 2, 4]);
    let mut results = Vec::new();
    for f in Formulation::ALL {
        let mut ctrl =
            Controller::new(&pb, f, Backend::ActiveSet, &CommonSettings::default()).unwrap();
        let (mut x, a, b) = (pb.x0.clone(), pb.model.a.clone(), pb.model.b.clone());
        let mut us = Vec::new();
        for _ in 0..30 {
            let u = DVector::from_column_slice(ctrl.step(x.as_slice()).unwrap());
            assert_eq!(ctrl.last_status(), Some(Status::Solved));
            let plan = ctrl.plan().unwrap();
            let m = pb.m();
            assert_eq!(
                &plan[m..2 * m],
                &plan[2 * m..3 * m],
                "steps 1, 2 share a block"
            );
            x = &a * &x + &b * &u;
            us.push(u);
        }
        results.push(us);
    }
    let d = diff(&results[0], &results[1]);
    assert!(d < 1e-8, "the two formulations' loops differ by {d:e}");
}

#[test]
fn the_move_blocking_key_is_checked() {
    let doc = |blocks: serde_json::Value| {
        serde_json::json!({
            "format": "mpc-problem/1",
            "model": {"A": [[1, 0.1], [0, 1]], "B": [[0.005], [0.1]]},
            "horizon": 6,
            "cost": {"Q": {"diag": [1, 1]}, "R": [[0.1]]},
            "constraints": {"u_min": [-1], "u_max": [1], "du_min": [-0.5], "du_max": [0.5]},
            "x0": [1, 0],
            "move_blocking": blocks
        })
    };
    let key = |e: MpcError| match e {
        MpcError::Invalid { key, .. } | MpcError::Shape { key, .. } => key,
        other => panic!("{other:?}"),
    };
    for (blocks, want) in [
        (serde_json::json!([1, 2]), "move_blocking"),
        (serde_json::json!([2, 2, 3]), "move_blocking"),
        (serde_json::json!([]), "move_blocking"),
        (serde_json::json!([2, 0, 4]), "move_blocking[1]"),
        (serde_json::json!([2, -1, 5]), "move_blocking[1]"),
        (serde_json::json!([2, 1.5, 2.5]), "move_blocking[1]"),
        (serde_json::json!([2, "4"]), "move_blocking[1]"),
        (serde_json::json!(6), "move_blocking"),
    ] {
        let e = MpcProblem::from_json(&doc(blocks.clone())).unwrap_err();
        assert_eq!(key(e), want, "{blocks}");
    }
    let pb = MpcProblem::from_json(&doc(serde_json::json!([2, 2.0, 2]))).unwrap();
    assert_eq!(pb.move_blocking, Some(vec![2, 2, 2]));
    // zero change inside a block must be allowed by the rate bounds
    let mut v = doc(serde_json::json!([3, 3]));
    v["constraints"]["du_min"] = serde_json::json!([0.1]);
    v["constraints"]["du_max"] = serde_json::json!([0.5]);
    assert_eq!(key(MpcProblem::from_json(&v).unwrap_err()), "move_blocking");
    // the Riccati recursion has one input per step
    let pb = MpcProblem::from_json(&doc(serde_json::json!([3, 3]))).unwrap();
    assert_eq!(
        key(mpc_qp::solve_riccati(&pb).unwrap_err()),
        "move_blocking"
    );
    let _ = DMatrix::<f64>::zeros(0, 0);
}
