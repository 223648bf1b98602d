//! Temporary scratch harness (to be deleted).
use std::path::Path;
use qp_backends::backends::newton::{NewtonBackend, NewtonSettings};
use qp_backends::io::qp_from_json_str;
use qp_backends::{CommonSettings, QpSolver};

#[test]
#[ignore]
fn scratch_all_mm() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/maros");
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    let tol: f64 = std::env::var("SC_TOL").ok().and_then(|s| s.parse().ok()).unwrap_or(1e-8);
    let (mut tot, mut fails) = (0, 0);
    for e in v.as_array().unwrap() {
        let (n, m) = (e["n"].as_u64().unwrap(), e["m"].as_u64().unwrap());
        if n + m > 2000 { continue; }
        if let Ok(only) = std::env::var("SC_ONLY") { if only != e["name"].as_str().unwrap() { continue; } }
        let name = e["name"].as_str().unwrap();
        let fref = e["objective_ref"].as_f64().unwrap();
        let qp = qp_from_json_str(&std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap()).unwrap();
        let mut s = NewtonBackend::setup(&qp, NewtonSettings { common: CommonSettings { tol, ..Default::default() }, ..Default::default() }).unwrap();
        let t = std::time::Instant::now();
        let r = s.solve().unwrap();
        let rel = (r.objective - fref).abs() / fref.abs().max(1.0);
        let ok = r.status.has_solution() && rel <= 1e-5;
        tot += r.iterations;
        if !ok { fails += 1; }
        println!("{name:10} {:5} {:>18} {:5} rel {rel:9.2e} {:7.3}s {}", n + m, r.status.to_string(), r.iterations, t.elapsed().as_secs_f64(), if ok { "" } else { "FAIL" });
    }
    println!("TOTAL steps {tot} fails {fails}");
}
