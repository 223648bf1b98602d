//! Runs the body of every example in `examples/` (each example keeps its
//! body in a `run` function, included here as a module, so this test does
//! not rebuild or spawn anything), with the example's own checks.

#[path = "../examples/aircraft.rs"]
mod aircraft;
#[path = "../examples/data_driven.rs"]
mod data_driven;
#[path = "../examples/embed_controller.rs"]
mod embed_controller;
#[path = "../examples/offset_free.rs"]
mod offset_free;
#[path = "../examples/quadrotor_tracking.rs"]
mod quadrotor_tracking;

/// The examples this file runs; a new example must be added here.
const COVERED: [&str; 5] = [
    "aircraft.rs",
    "data_driven.rs",
    "embed_controller.rs",
    "offset_free.rs",
    "quadrotor_tracking.rs",
];

#[test]
fn every_example_is_covered() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let mut found: Vec<String> = std::fs::read_dir(&dir)
        .expect("examples/ exists")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".rs"))
        .collect();
    found.sort();
    assert_eq!(found, COVERED, "tests/examples.rs must run every example");
}

#[test]
fn data_driven_settles_at_the_reference() {
    let y = data_driven::run().expect("runs");
    assert!((y - 1.0).abs() < 1e-2, "y = {y}");
}

#[test]
fn embed_controller_settles_at_the_reference() {
    let y = embed_controller::run().expect("runs");
    assert!((y - 1.0).abs() < 1e-2, "y = {y}");
}

#[test]
fn offset_free_removes_the_offset_the_plain_controller_keeps() {
    let (plain, offset_free) = offset_free::run(400).expect("runs");
    assert!(plain > 1e-3, "plain controller: |y − r| = {plain:e}");
    assert!(offset_free < 1e-6, "offset-free: |y − r| = {offset_free:e}");
}

#[test]
fn quadrotor_tracking_follows_the_target() {
    let results = quadrotor_tracking::run(80).expect("runs");
    assert!(results
        .iter()
        .any(|(b, _)| *b == mpc_engine::qp_backends::Backend::Clarabel));
    for (backend, rms) in results {
        assert!(rms.is_finite() && rms < 1.0, "{backend}: RMS {rms}");
    }
}

#[test]
fn aircraft_makes_the_pitch_step_within_the_rate_bound() {
    let (pitch, max_rate) = aircraft::run(120).expect("runs");
    assert!((pitch - 2.0).abs() < 0.05, "pitch {pitch}°");
    assert!(max_rate <= 12.0 + 1e-6, "pitch rate {max_rate}°/s");
}
