//! A shifted warm start pays for OSQP on the MPC samples, as the controller
//! uses it: solve at x₀, move the plant one sample with the applied u₀, and
//! re-solve from the previous solution and multipliers shifted one step
//! (each block of z and of the constraint rows moved one step earlier, the
//! last repeated). Every solver here is set up fresh on the new QP, so OSQP's
//! own reuse of its previous iterate plays no part: the shifted start must
//! take no more iterations than a cold start, and must differ from it
//! somewhere (or it was not applied).
#![cfg(feature = "osqp")]

use std::path::Path;

use mpc_engine::mpc_qp::{build, Formulation, MpcFormulation, MpcProblem};
use mpc_engine::qp_backends::{Backend, CommonSettings, Status};

/// The multipliers moved one step earlier block by block (the controller's
/// shift of y over the formulation's row blocks).
fn shift_rows(y: &[f64], blocks: &[(usize, usize, usize)]) -> Vec<f64> {
    let mut out = y.to_vec();
    for &(off, size, count) in blocks {
        for k in 0..count {
            let src = off + (k + 1).min(count - 1) * size;
            let dst = off + k * size;
            out[dst..dst + size].copy_from_slice(&y[src..src + size]);
        }
    }
    out
}

#[test]
fn a_shifted_warm_start_takes_no_more_iterations_than_a_cold_one() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/problems");
    let settings = CommonSettings {
        tol: 1e-6,
        ..CommonSettings::default()
    };
    let (mut cases, mut fewer) = (0, 0);
    for name in [
        "aircraft_ts005_input_bounds",
        "formats_example",
        "oscillating_masses_N15",
        "soft_double_integrator",
        "uav_state_tracking",
    ] {
        let problem = MpcProblem::from_json_str(
            &std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap(),
        )
        .unwrap();
        for f in Formulation::ALL {
            let mut mpc = build(&problem, f).unwrap();
            let mut first = Backend::Osqp.setup(mpc.qp(), &settings).unwrap();
            assert_eq!(first.solve().unwrap().status, Status::Solved, "{name} {f}");
            let (z0, y0) = (first.solution().z.to_vec(), first.solution().y.to_vec());
            // the next sample: the plant moves with u₀, u_prev becomes u₀
            let u0 = mpc.inputs(&z0).unwrap()[0].as_slice().to_vec();
            let x1 = &problem.model.a * &problem.x0
                + &problem.model.b * nalgebra::DVector::from_column_slice(&u0);
            mpc.update_x0(x1.as_slice()).unwrap();
            mpc.update_u_prev(&u0).unwrap();
            let mut z = vec![0.0; z0.len()];
            mpc.shift(&z0, &mut z).unwrap();
            let y = shift_rows(&y0, mpc.row_blocks());

            let mut warm = Backend::Osqp.setup(mpc.qp(), &settings).unwrap();
            warm.warm_start(&z, &y).unwrap();
            let w = warm.solve().unwrap();
            let mut cold = Backend::Osqp.setup(mpc.qp(), &settings).unwrap();
            let c = cold.solve().unwrap();
            assert_eq!(w.status, Status::Solved, "{name} {f}: warm");
            assert_eq!(c.status, Status::Solved, "{name} {f}: cold");
            println!(
                "{name} {f}: shifted warm {} cold {}",
                w.iterations, c.iterations
            );
            assert!(
                w.iterations <= c.iterations,
                "{name} {f}: shifted warm {} > cold {}",
                w.iterations,
                c.iterations
            );
            cases += 1;
            fewer += usize::from(w.iterations < c.iterations);
        }
    }
    assert_eq!(cases, 10);
    assert!(fewer > 0, "the shifted warm start never changed anything");
}
