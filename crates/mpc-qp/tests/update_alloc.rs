//! The per-step update path of both builders allocates nothing: a counting
//! global allocator (per thread, so the harness's own threads do not count)
//! over many updates of x₀, u_prev, the references and the input references,
//! plus `first_input` and `shift`.

mod common;

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use common::*;
use counting_alloc::allocations;
use mpc_qp::{build, Formulation, MpcFormulation, SoftWeights, Terminal, Tracking};
use nalgebra::DVector;

#[test]
fn updates_allocate_nothing() {
    // Every kind of row and term: output tracking with D, OutputDare (the x̄
    // map), rate bounds, soft state and output bounds.
    let mut cases = vec![constrained(12, true)];
    let mut pb = problem(
        quadrotor_model(),
        30,
        Tracking::Output,
        Terminal::OutputDare { p: psd(3, 3, 0.2) },
    );
    pb.constraints.du_min = Some(DVector::from_row_slice(&[-0.5]));
    pb.constraints.du_max = Some(DVector::from_row_slice(&[0.5]));
    pb.constraints.x_max = Some(DVector::from_row_slice(&[1.0, 2.0, 3.0]));
    pb.constraints.soft_x = Some(SoftWeights { l1: 1.0, l2: 2.0 });
    cases.push(pb);
    let mut pb = problem(
        mimo_model(false),
        8,
        Tracking::State,
        Terminal::State { p: psd(3, 3, 0.1) },
    );
    pb.constraints.y_min = Some(DVector::from_row_slice(&[-1.0, -1.0]));
    cases.push(pb);
    // Move blocking (the per-step terms summed into blocks, the blocked shift).
    let mut pb = constrained(12, true);
    pb.move_blocking = Some(vec![1, 2, 4, 5]);
    cases.push(pb);

    for pb in &cases {
        for f in Formulation::ALL {
            // The counter works: a build allocates.
            let at_build = allocations();
            let mut mq = build(pb, f).unwrap();
            assert!(
                allocations() > at_build,
                "the counting allocator counts nothing"
            );
            let (n, m, rl, nh) = (pb.n(), pb.m(), pb.reference_len(), pb.horizon);
            // Buffers of the caller, made before counting.
            let mut x0 = vec![0.0; n];
            let mut up = vec![0.0; m];
            let mut r = vec![0.0; rl];
            let mut ub = vec![0.0; m];
            let mut e = vec![0.0; n];
            let mut fy = vec![0.0; pb.p()];
            let z = vec![0.1; mq.qp().n()];
            let mut zs = vec![0.0; mq.qp().n()];
            let mut u_all = vec![0.0; pb.horizon * m];
            let mut u0 = vec![0.0; m];
            let mut checksum = 0.0;

            let before = allocations();
            for step in 0..500 {
                let t = step as f64 * 0.01;
                for (i, v) in x0.iter_mut().enumerate() {
                    *v = (t + i as f64).sin();
                }
                for (i, v) in up.iter_mut().enumerate() {
                    *v = 0.1 * (t * 2.0 + i as f64).cos();
                }
                mq.update_x0(&x0).unwrap();
                mq.update_u_prev(&up).unwrap();
                e.iter_mut().for_each(|v| *v = 0.01 * t);
                fy.iter_mut().for_each(|v| *v = -0.02 * t);
                mq.update_offsets(&e, &fy).unwrap();
                for k in 0..=nh {
                    for (i, v) in r.iter_mut().enumerate() {
                        *v = (t + 0.1 * k as f64 + i as f64).cos();
                    }
                    mq.set_reference(k, &r).unwrap();
                }
                for k in 0..nh {
                    ub.iter_mut().for_each(|v| *v = 0.01 * k as f64);
                    mq.set_u_reference(k, &ub).unwrap();
                }
                mq.set_references_with(&mut |k, rk| {
                    rk.iter_mut().for_each(|v| *v += 1e-3 * k as f64)
                })
                .unwrap();
                mq.set_u_references_with(&mut |_, uk| uk.iter_mut().for_each(|v| *v *= 0.5))
                    .unwrap();
                // Refused updates allocate nothing either.
                assert!(mq.update_x0(&x0[1..]).is_err());
                mq.first_input_into(&z, &mut u0).unwrap();
                checksum += u0[0];
                mq.shift(&z, &mut zs).unwrap();
                mq.inputs_into(&z, &mut u_all).unwrap();
                checksum += u_all[0];
                checksum += mq.qp().c() + mq.qp().q()[0] + zs[0];
            }
            let count = allocations() - before;
            assert_eq!(count, 0, "{f}: {count} allocations over 500 update steps");
            assert!(checksum.is_finite());
        }
    }
}
