//! Warm start pays for OSQP on the MPC samples: after a small change of x₀,
//! a re-solve warm-started from the previous solution (shifted as the
//! controller does) takes no more iterations than a cold solve of the same
//! QP, both formulations.
#![cfg(feature = "osqp")]

use std::path::Path;

use mpc_engine::mpc_qp::{build, Formulation, MpcFormulation, MpcProblem};
use mpc_engine::qp_backends::{Backend, CommonSettings, Status};

#[test]
fn warm_resolve_after_a_small_x0_change_takes_no_more_iterations() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/problems");
    let settings = CommonSettings {
        tol: 1e-6,
        ..CommonSettings::default()
    };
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
            let mut warm = Backend::Osqp.setup(mpc.qp(), &settings).unwrap();
            assert_eq!(warm.solve().unwrap().status, Status::Solved, "{name} {f}");
            let z0 = warm.solution().z.to_vec();
            let y0 = warm.solution().y.to_vec();
            // x₀ moves by 1 % of its scale.
            let x0: Vec<f64> = problem.x0.iter().map(|v| v * 1.01 + 1e-3).collect();
            mpc.update_x0(&x0).unwrap();
            warm.update_q(mpc.qp().q()).unwrap();
            warm.update_bounds(mpc.qp().l(), mpc.qp().u()).unwrap();
            warm.warm_start(&z0, &y0).unwrap();
            let w = warm.solve().unwrap();
            let mut cold = Backend::Osqp.setup(mpc.qp(), &settings).unwrap();
            let c = cold.solve().unwrap();
            assert_eq!(w.status, Status::Solved, "{name} {f}: warm");
            assert_eq!(c.status, Status::Solved, "{name} {f}: cold");
            println!("{name} {f}: warm {} cold {}", w.iterations, c.iterations);
            assert!(
                w.iterations <= c.iterations,
                "{name} {f}: warm {} > cold {}",
                w.iterations,
                c.iterations
            );
        }
    }
}
