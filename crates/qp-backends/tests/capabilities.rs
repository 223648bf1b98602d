//! The backend facts callers ask instead of a backend's identity, and the
//! one infinity rule every backend follows.

use qp_backends::{
    Backend, CommonSettings, CscMatrix, ProblemForm, Qp, QpError, RowKind, SolverError, Stage,
    StageStructure, Status,
};

/// The tiny QP of formats.md with the bounds of its two box rows replaced:
/// min ½(4z₀² + 2z₀z₁ + 2z₁²) + z₀ + z₁ s.t. z₀ + z₁ = 1, lo ≤ z ≤ hi.
fn tiny(lo: f64, hi: f64) -> Qp {
    let p = CscMatrix::from_triplets("P", 2, 2, &[0, 0, 1], &[0, 1, 1], &[4.0, 1.0, 2.0]).unwrap();
    let a = CscMatrix::from_triplets("A", 3, 2, &[0, 0, 1, 2], &[0, 1, 0, 1], &[1.0; 4]).unwrap();
    Qp::new(
        p,
        vec![1.0, 1.0],
        0.0,
        a,
        vec![1.0, lo, lo],
        vec![1.0, hi, hi],
    )
    .unwrap()
}

/// A two-stage QP with the same row kinds, for the backends that need a
/// stage descriptor: min ½(v² + x²) s.t. x = 2 + v (the dynamics row),
/// lo ≤ v ≤ hi, lo ≤ x ≤ hi; unbounded, the optimum is v = −1, x = 1,
/// objective 1.
fn staged_tiny(lo: f64, hi: f64) -> Qp {
    let a = CscMatrix::from_triplets(
        "A",
        3,
        2,
        &[0, 1, 0, 2],
        &[0, 0, 1, 1],
        &[-1.0, 1.0, 1.0, 1.0],
    )
    .unwrap();
    let stages = StageStructure::new(vec![
        Stage {
            state: vec![],
            inputs: vec![0],
            dynamics: vec![0],
            rows: vec![1],
        },
        Stage {
            state: vec![1],
            inputs: vec![],
            dynamics: vec![],
            rows: vec![2],
        },
    ])
    .unwrap();
    Qp::new(
        CscMatrix::identity(2),
        vec![0.0; 2],
        0.0,
        a,
        vec![2.0, lo, lo],
        vec![2.0, hi, hi],
    )
    .unwrap()
    .with_stages(stages)
    .unwrap()
}

/// The test QP for `backend` with box bounds lo, hi, its unbounded optimal
/// objective and first variable.
fn problem_for(backend: Backend, lo: f64, hi: f64) -> (Qp, f64, f64) {
    if backend.capabilities().needs_stages {
        (staged_tiny(lo, hi), 1.0, -1.0)
    } else {
        (tiny(lo, hi), 1.875, 0.25)
    }
}

#[test]
fn a_backend_that_needs_stages_refuses_a_qp_without_them() {
    for backend in Backend::built() {
        let res = backend.setup(&tiny(0.0, 0.7), &CommonSettings::default());
        if backend.capabilities().needs_stages {
            match res {
                Err(SolverError::Unsupported { backend: b, .. }) => assert_eq!(b, backend),
                Err(e) => panic!("{backend}: {e}"),
                Ok(_) => panic!("{backend}: accepted a QP without stages"),
            }
        } else {
            assert!(res.is_ok(), "{backend}");
        }
    }
}

#[test]
fn static_capabilities_are_those_of_a_set_up_solver() {
    for backend in Backend::built() {
        let qp = problem_for(backend, 0.0, 0.7).0;
        let solver = backend
            .setup(&qp, &CommonSettings::default())
            .expect("setup");
        assert_eq!(solver.capabilities(), backend.capabilities(), "{backend}");
    }
}

#[test]
fn capabilities_say_what_callers_used_to_match_on() {
    for backend in Backend::ALL {
        let c = backend.capabilities();
        let first_order = matches!(backend, Backend::Subgradient | Backend::SubgradientPd);
        // A fixed-budget first-order method's best iterate is its answer, with a certificate.
        assert_eq!(c.budget_iterate_usable, first_order, "{backend}");
        assert_eq!(c.gap_certificate, first_order, "{backend}");
        // The first-order methods and the dual active-set method (a dense
        // Hessian factor) want the dense form; the others the sparse one.
        let form = if first_order || backend == Backend::ActiveSet {
            ProblemForm::Dense
        } else {
            ProblemForm::Sparse
        };
        assert_eq!(c.preferred_form, form, "{backend}");
    }
}

#[test]
fn a_backend_error_names_the_backend_as_a_value() {
    let qp = tiny(0.0, 0.7);
    let mut solver = Backend::Clarabel
        .setup(&qp, &CommonSettings::default())
        .expect("setup");
    match solver.warm_start(&[0.0; 2], &[0.0; 3]) {
        Err(SolverError::Unsupported { backend, .. }) => assert_eq!(backend, Backend::Clarabel),
        other => panic!("expected Unsupported, got {other:?}"),
    }
}

#[test]
fn every_backend_reads_huge_bounds_as_infinite() {
    // The box rows with both sides at ±1e25 are free rows, exactly as with ±∞:
    // every backend sees the same problem and runs the same iterations; the
    // optimum of z₀ + z₁ = 1 alone is z = (1/4, 3/4), objective 15/8 (for a
    // backend that needs stages, the staged QP's v = −1, objective 1).
    let settings = CommonSettings {
        tol: 1e-9,
        max_iter: Some(20_000),
        ..CommonSettings::default()
    };
    for backend in Backend::built() {
        let (inf, _, _) = problem_for(backend, f64::NEG_INFINITY, f64::INFINITY);
        let (huge, objective, z0) = problem_for(backend, -1e25, 1e25);
        assert!(huge.row_kinds().kinds()[1..]
            .iter()
            .all(|k| *k == RowKind::Free));
        let mut a = backend.setup(&inf, &settings).expect("setup ∞");
        let mut b = backend.setup(&huge, &settings).expect("setup 1e25");
        let (sa, sb) = (a.solve().expect("solve ∞"), b.solve().expect("solve 1e25"));
        assert_eq!(sa.status, sb.status, "{backend}");
        assert_eq!(sa.iterations, sb.iterations, "{backend}");
        for (x, y) in a.solution().z.iter().zip(b.solution().z) {
            assert_eq!(x.to_bits(), y.to_bits(), "{backend}: {x} vs {y}");
        }
        if sb.status.has_solution() {
            assert!(
                (sb.objective - objective).abs() < 1e-5,
                "{backend}: {}",
                sb.objective
            );
            assert!((b.solution().z[0] - z0).abs() < 1e-4, "{backend}");
        } else {
            // Only a first-order method may run out of budget on this nonsmooth problem.
            assert!(
                backend.capabilities().budget_iterate_usable,
                "{backend}: {:?}",
                sb.status
            );
        }
        // An update from ±∞ to ±1e25 keeps the row kinds; a finite side does not.
        a.update_bounds(huge.l(), huge.u()).expect("same kinds");
        let (mut l, mut u) = (huge.l().to_vec(), huge.u().to_vec());
        l[1] = 0.0;
        u[1] = 0.7;
        match a.update_bounds(&l, &u) {
            // Backends that freeze the row kinds at setup refuse the change by name.
            Err(SolverError::Unsupported { backend: b, .. }) => assert_eq!(b, backend),
            // The others take it and solve the boxed problem.
            Ok(()) => {
                let s = a.solve().expect("solve boxed");
                assert!(
                    s.status.has_solution() || s.status == Status::MaxIterations,
                    "{backend}: {:?}",
                    s.status
                );
            }
            Err(e) => panic!("{backend}: {e}"),
        }
    }
}

#[test]
fn a_bound_at_the_wrong_infinity_is_refused_with_its_row() {
    let p = CscMatrix::identity(1);
    let a = CscMatrix::identity(1);
    let err = Qp::new(
        p.clone(),
        vec![0.0],
        0.0,
        a.clone(),
        vec![1e21],
        vec![f64::INFINITY],
    )
    .unwrap_err();
    assert!(
        matches!(
            err,
            QpError::BoundAtInfinity {
                what: "l",
                row: 0,
                ..
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("1e20"), "{err}");
    let err = Qp::new(p, vec![0.0], 0.0, a, vec![f64::NEG_INFINITY], vec![-1e20]).unwrap_err();
    assert!(
        matches!(
            err,
            QpError::BoundAtInfinity {
                what: "u",
                row: 0,
                ..
            }
        ),
        "{err}"
    );
}
