//! `solve()` of both Newton backends allocates nothing after setup: a
//! counting global allocator over repeated update → solve cycles, on the
//! dense and on the sparse KKT path, polishing included (on by default, and
//! asserted to have run). One test in this file, since the allocator is
//! global.

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::count_allocations;
use std::path::Path;

use qp_backends::backends::newton::{
    KktMethod, NewtonBackend, NewtonPdBackend, NewtonPdSettings, NewtonSettings,
};
use qp_backends::io::qp_from_json_str;
use qp_backends::{QpSolver, Status};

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
}
