//! Without the cargo feature `osqp`, the OSQP backend is named but not built:
//! setting it up is a clear `NotBuilt` error that says how to enable it.
#![cfg(not(feature = "osqp"))]

use qp_backends::{Backend, CommonSettings, CscMatrix, Qp, SolverError};

#[test]
fn osqp_without_the_feature_is_not_built() {
    assert!(!Backend::Osqp.is_built());
    assert!(!Backend::built().contains(&Backend::Osqp));
    let p =
        CscMatrix::from_triplets("P", 2, 2, &[0, 0, 1], &[0, 1, 1], &[4.0, 1.0, 2.0]).expect("P");
    let a =
        CscMatrix::from_triplets("A", 3, 2, &[0, 0, 1, 2], &[0, 1, 0, 1], &[1.0; 4]).expect("A");
    let qp = Qp::new(
        p,
        vec![1.0, 1.0],
        0.0,
        a,
        vec![1.0, 0.0, 0.0],
        vec![1.0, 0.7, 0.7],
    )
    .expect("QP");
    match Backend::Osqp.setup(&qp, &CommonSettings::default()) {
        Err(err @ SolverError::NotBuilt { backend, hint }) => {
            assert_eq!(backend, Backend::Osqp);
            assert!(hint.contains("--features osqp"), "{hint}");
            assert!(hint.contains("CMake"), "{hint}");
            let msg = err.to_string();
            assert!(
                msg.contains("osqp") && msg.contains("--features osqp"),
                "{msg}"
            );
        }
        Err(other) => panic!("expected NotBuilt, got {other}"),
        Ok(_) => panic!("OSQP set up in a build without the `osqp` feature"),
    }
}
