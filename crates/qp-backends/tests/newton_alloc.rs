//! `solve()` of both Newton backends allocates nothing after setup: a
//! counting global allocator over repeated update → solve cycles, on the
//! dense and on the sparse KKT path, polishing included (on by default, and
//! asserted to have run), and on an infeasible QP, whose barrier solve
//! ends in the phase-I problem and its certificate. One test in this file,
//! since the allocator is global.

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::count_allocations;
use std::path::Path;

use qp_backends::backends::newton::{
    KktMethod, NewtonBackend, NewtonPdBackend, NewtonPdSettings, NewtonSettings,
};
use qp_backends::io::qp_from_json_str;
use qp_backends::{CscMatrix, Qp, QpSolver, Status};

#[test]
fn solve_allocates_nothing_after_setup() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/maros");
    for name in ["HS118", "CVXQP1_S", "DUALC1"] {
        let text = std::fs::read_to_string(dir.join(format!("{name}.json"))).expect("read");
        let qp = qp_from_json_str(&text).expect("qp");
        let mut solvers: Vec<(String, Box<dyn QpSolver>)> = Vec::new();
        for kkt in [KktMethod::Dense, KktMethod::Sparse] {
            let pd = NewtonPdBackend::setup(
                &qp,
                NewtonPdSettings {
                    kkt: Some(kkt),
                    ..Default::default()
                },
            )
            .expect("setup");
            let b = NewtonBackend::setup(
                &qp,
                NewtonSettings {
                    kkt: Some(kkt),
                    ..Default::default()
                },
            )
            .expect("setup");
            solvers.push((format!("{name} newton-pd {kkt:?}"), Box::new(pd)));
            solvers.push((format!("{name} newton {kkt:?}"), Box::new(b)));
        }
        let mut q = qp.q().to_vec();
        for (label, s) in solvers.iter_mut() {
            for step in 0..3 {
                q[0] = qp.q()[0] + 0.01 * step as f64;
                let (r, allocs) = count_allocations(|| {
                    s.update_q(&q).expect("update");
                    s.update_bounds(qp.l(), qp.u()).expect("bounds");
                    s.solve().expect("solve")
                });
                assert_eq!(r.status, Status::Solved, "{label}");
                assert!(r.polished, "{label}: step {step} was not polished");
                assert_eq!(allocs, 0, "{label}: step {step} allocated {allocs} times");
            }
        }
    }
    // z₀ + z₁ = 3 with 0 ≤ z ≤ 1: infeasible; the barrier method certifies
    // it through its phase I.
    let a =
        CscMatrix::from_triplets("A", 3, 2, &[0, 0, 1, 2], &[0, 1, 0, 1], &[1.0; 4]).expect("A");
    let qp = Qp::new(
        CscMatrix::identity(2),
        vec![1.0, -1.0],
        0.0,
        a,
        vec![3.0, 0.0, 0.0],
        vec![3.0, 1.0, 1.0],
    )
    .expect("qp");
    let mut s = NewtonBackend::setup(&qp, NewtonSettings::default()).expect("setup");
    for step in 0..3 {
        let (r, allocs) = count_allocations(|| s.solve().expect("solve"));
        assert_eq!(r.status, Status::PrimalInfeasible);
        assert_eq!(
            allocs, 0,
            "infeasible: step {step} allocated {allocs} times"
        );
    }
}
