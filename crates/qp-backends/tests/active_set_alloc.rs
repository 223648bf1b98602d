//! The `active-set` backend allocates nothing after setup: the first solve
//! included, with updates, warm starts, the proximal iterations of a
//! singular P and an infeasible solve, on another thread than the one
//! that set it up.
//!
//! One `#[test]` only: the counter is per thread.

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::count_allocations;
use qp_backends::backends::active_set::{ActiveSetBackend, ActiveSetSettings};
use qp_backends::io::qp_from_json_str;
use qp_backends::{QpSolver, Status};

#[test]
fn solves_allocate_nothing_after_setup_on_another_thread() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data");
    for file in [
        "qp-mpc/QUADCMPC3.json",
        "qp-mpc/WHLIPBAL3.json",
        "maros/QAFIRO.json",
        "maros/HS118.json",
    ] {
        let text = std::fs::read_to_string(format!("{dir}/{file}")).unwrap();
        let qp = qp_from_json_str(&text).unwrap();
        let solver = ActiveSetBackend::setup(&qp, ActiveSetSettings::default()).unwrap();
        let (count, statuses) = std::thread::spawn(move || {
            let mut s = solver;
            let mut statuses = Vec::with_capacity(50);
            let q0 = qp.q().to_vec();
            let (l0, u0) = (qp.l().to_vec(), qp.u().to_vec());
            let mut q = q0.clone();
            let (mut l, mut u) = (l0.clone(), u0.clone());
            let (mut z, mut y) = (vec![0.0; qp.n()], vec![0.0; qp.m()]);
            let (_, count) = count_allocations(|| {
                for step in 0..50 {
                    let t = (step as f64 * 0.3).sin() * 0.1;
                    for (qi, q0i) in q.iter_mut().zip(&q0) {
                        *qi = q0i * (1.0 + t);
                    }
                    for i in 0..l.len() {
                        if l0[i] != u0[i] {
                            l[i] = l0[i] - t.abs();
                            u[i] = u0[i] + t.abs();
                        }
                    }
                    s.update_q(&q).unwrap();
                    s.update_bounds(&l, &u).unwrap();
                    if step % 2 == 1 {
                        s.warm_start(&z, &y).unwrap();
                    }
                    let sum = s.solve().unwrap();
                    statuses.push(sum.status);
                    z.copy_from_slice(s.solution().z);
                    y.copy_from_slice(s.solution().y);
                }
            });
            (count, statuses)
        })
        .join()
        .unwrap();
        assert_eq!(count, 0, "{file}: {count} allocations");
        assert!(
            statuses.iter().all(|s| *s == Status::Solved),
            "{file}: {statuses:?}"
        );
    }
}
