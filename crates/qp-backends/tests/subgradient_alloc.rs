//! The per-step path of the subgradient backends allocates nothing: after
//! setup, `update_q`, `update_bounds`, `warm_start` and `solve` are counted
//! by a global allocator that counts on this test's thread only.

#[path = "../../../tests/support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::count_allocations;
use qp_backends::backends::subgradient::{
    SubgradientBackend, SubgradientPdBackend, SubgradientSettings,
};
use qp_backends::{CommonSettings, CscMatrix, Qp, QpSolver};

/// n variables boxed in [−1, 1], P tridiagonal ≻ 0, and `k` general rows.
fn problem(n: usize, k: usize) -> Qp {
    let (mut r, mut c, mut v) = (vec![], vec![], vec![]);
    for j in 0..n {
        r.push(j);
        c.push(j);
        v.push(3.0);
        if j + 1 < n {
            r.push(j);
            c.push(j + 1);
            v.push(-1.0);
        }
    }
    let p = CscMatrix::from_triplets("P", n, n, &r, &c, &v).unwrap();
    let (mut r, mut c, mut v) = (vec![], vec![], vec![]);
    for j in 0..n {
        r.push(j);
        c.push(j);
        v.push(1.0);
    }
    for i in 0..k {
        for j in 0..n {
            r.push(n + i);
            c.push(j);
            v.push(((i + 2 * j) % 5) as f64 - 2.0);
        }
    }
    let a = CscMatrix::from_triplets("A", n + k, n, &r, &c, &v).unwrap();
    let q: Vec<f64> = (0..n).map(|j| ((j * 7) % 11) as f64 - 5.0).collect();
    let mut l = vec![-1.0; n + k];
    let mut u = vec![1.0; n + k];
    for i in n..n + k {
        l[i] = -0.5;
        u[i] = 0.5;
    }
    Qp::new(p, q, 0.0, a, l, u).unwrap()
}

#[test]
fn updates_warm_starts_and_solves_allocate_nothing() {
    let settings = SubgradientSettings {
        common: CommonSettings {
            max_iter: Some(200),
            ..Default::default()
        },
        ..Default::default()
    };
    for k in [0, 3] {
        let qp = problem(25, k);
        let mut solvers: Vec<Box<dyn QpSolver>> = vec![
            Box::new(SubgradientBackend::setup(&qp, settings).unwrap()),
            Box::new(SubgradientPdBackend::setup(&qp, settings).unwrap()),
        ];
        let mut q = qp.q().to_vec();
        let (mut l, mut u) = (qp.l().to_vec(), qp.u().to_vec());
        let mut z = vec![0.0; qp.n()];
        let mut y = vec![0.0; qp.m()];
        for s in solvers.iter_mut() {
            s.solve().unwrap();
            let (iterations, allocations) = count_allocations(|| {
                let mut iterations = 0;
                for step in 0..20 {
                    q.iter_mut().for_each(|v| *v *= 0.99);
                    l[0] = -1.0 + 0.01 * step as f64;
                    u[0] = 1.0 - 0.01 * step as f64;
                    s.update_q(&q).unwrap();
                    s.update_bounds(&l, &u).unwrap();
                    z.copy_from_slice(s.solution().z);
                    y.copy_from_slice(s.solution().y);
                    s.warm_start(&z, &y).unwrap();
                    iterations += s.solve().unwrap().iterations;
                }
                iterations
            });
            assert!(iterations > 20, "the solves ran");
            assert_eq!(allocations, 0, "{} with {k} general rows", s.backend());
        }
    }
}
