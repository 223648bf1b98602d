//! Classical (barrier) against improved (primal–dual, Mehrotra) Newton on
//! the MPC samples, both formulations: Newton steps to tol 1e-9. Prints the
//! table (`cargo test --test newton_iterations -- --nocapture`) and writes it
//! to `target/newton_iterations.md`; asserts that both reach the reference
//! and that the improved method needs several times fewer steps in total.

use std::fmt::Write as _;
use std::path::Path;

use mpc_engine::mpc_bench::commands::solve::mpc::solve_problem;
use mpc_engine::mpc_bench::SolveOptions;
use mpc_engine::mpc_qp::{Formulation, MpcProblem};
use mpc_engine::qp_backends::{Backend, CommonSettings, Status};
use serde_json::Value;

#[test]
fn improved_newton_needs_several_times_fewer_steps() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/problems");
    let names = [
        "aircraft_ts005_input_bounds",
        "formats_example",
        "oscillating_masses_N15",
        "soft_double_integrator",
        "uav_state_tracking",
    ];
    let settings = CommonSettings {
        tol: 1e-9,
        ..CommonSettings::default()
    };
    let mut md = String::from("| problem | formulation | newton (barrier) | newton-pd (Mehrotra) | ratio |\n| --- | --- | ---: | ---: | ---: |\n");
    let (mut total_barrier, mut total_pd) = (0usize, 0usize);
    for name in names {
        let problem = MpcProblem::from_json_str(
            &std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap(),
        )
        .unwrap();
        let reference: Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join(format!("{name}.ref.json"))).unwrap(),
        )
        .unwrap();
        let j_star = reference["cost"].as_f64().unwrap();
        for formulation in Formulation::ALL {
            let mut iters = [0usize; 2];
            for (slot, backend) in [Backend::Newton, Backend::NewtonPd].into_iter().enumerate() {
                let doc = solve_problem(
                    &problem,
                    &SolveOptions {
                        backend,
                        formulation: Some(formulation),
                        settings,
                        ..SolveOptions::default()
                    },
                )
                .unwrap();
                assert_eq!(doc.status, Status::Solved, "{name} {formulation} {backend}");
                let cost = doc.cost.unwrap();
                assert!(
                    (cost - j_star).abs() <= 1e-5 * j_star.abs().max(1.0),
                    "{name} {formulation} {backend}: {cost}"
                );
                iters[slot] = doc.iterations;
            }
            total_barrier += iters[0];
            total_pd += iters[1];
            let _ = writeln!(
                md,
                "| {name} | {formulation} | {} | {} | {:.1} |",
                iters[0],
                iters[1],
                iters[0] as f64 / iters[1].max(1) as f64
            );
        }
    }
    let ratio = total_barrier as f64 / total_pd as f64;
    let _ = writeln!(
        md,
        "| **total** | | {total_barrier} | {total_pd} | {ratio:.1} |"
    );
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/newton_iterations.md");
    let _ = std::fs::create_dir_all(out.parent().unwrap());
    std::fs::write(&out, &md).unwrap();
    println!("{md}");
    assert!(
        ratio >= 3.0,
        "the improved method should need several times fewer steps: {ratio:.2}"
    );
}
