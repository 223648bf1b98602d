//! `mpc-bench simulate` and `mpc-bench scenario`: the documents are exactly
//! as specified, and the closed loop they record is the one computed
//! independently (an open-loop solve from scratch at every step, the
//! nominal model rolled forward).

use std::path::{Path, PathBuf};
use std::process::Command;

use mpc_bench::commands::settings::SettingsArgs;
use mpc_bench::commands::simulate::{self, SimulateArgs};
use mpc_bench::commands::solve::mpc::solve_problem;
use mpc_bench::SolveOptions;
use mpc_qp::{Formulation, MpcProblem, Tracking};
use nalgebra::DVector;
use qp_backends::{Backend, CommonSettings};
use serde_json::{json, Value};

fn sample(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/problems")
        .join(name)
}

fn tmp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mpc-bench-sim-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A problem with everything the conventions touch: output tracking with a
/// changing reference, an input reference, rate bounds, output bounds and a
/// non-zero u_prev.
fn rich_problem_file(dir: &Path) -> PathBuf {
    let reference: Vec<_> = (0..30)
        .map(|k| json!([if k < 6 { 0.5 } else { -0.4 }]))
        .collect();
    let doc = json!({
        "format": "mpc-problem/1",
        "name": "rich",
        "model": {
            "time": "continuous", "sample_time": 0.05,
            "A": [[-3.3978, 0.0227, 0.0972], [0, 0, 1], [-1.0041, 0, -2.2879]],
            "B": [[0.7683], [0], [-5.9902]],
            "C": [[3, -2, 1]]
        },
        "horizon": 10,
        "cost": { "track": "output", "Q": [[10]], "R": [[0.1]], "P": "dare" },
        "constraints": { "u_min": [-1], "u_max": [1], "du_min": [-0.3], "du_max": [0.3], "y_min": [-0.45], "y_max": [0.6] },
        "x0": [0.05, 0.0, 0.1],
        "u_prev": [0.25],
        "reference": reference,
        "u_reference": [[0.0], [0.01], [0.02], [0.0]]
    });
    let path = dir.join("rich.json");
    std::fs::write(&path, doc.to_string()).unwrap();
    path
}

fn args(
    file: PathBuf,
    backend: Backend,
    formulation: Formulation,
    steps: usize,
    out: PathBuf,
) -> SimulateArgs {
    SimulateArgs {
        file,
        backend,
        formulation: Some(formulation),
        steps,
        plant: None,
        disturbance: 0.0,
        seed: 0,
        input_disturbance: Vec::new(),
        output_disturbance: Vec::new(),
        disturbance_start: 0,
        out,
        settings: SettingsArgs {
            tol: Some(1e-10),
            ..SettingsArgs::default()
        },
        accept_budget_exhausted: None,
        no_plots: false,
        memory: Default::default(),
    }
}

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn rows(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|r| {
            r.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap())
                .collect()
        })
        .collect()
}

/// (header, rows of fields) of the trajectory CSV.
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let body = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, body)
}

fn violation(v: &[f64], lo: &Option<DVector<f64>>, hi: &Option<DVector<f64>>) -> f64 {
    let mut w: f64 = 0.0;
    for i in 0..v.len() {
        if let Some(lo) = lo {
            w = w.max(lo[i] - v[i]);
        }
        if let Some(hi) = hi {
            w = w.max(v[i] - hi[i]);
        }
    }
    w
}

/// Checks one simulate run against an independent computation.
fn check_run(file: &Path, backend: Backend, formulation: Formulation, steps: usize, tag: &str) {
    let out = tmp_dir(tag);
    simulate::run(&args(
        file.to_path_buf(),
        backend,
        formulation,
        steps,
        out.clone(),
    ))
    .expect("simulate runs");
    let pb = MpcProblem::from_json_str(&std::fs::read_to_string(file).unwrap()).unwrap();
    let (n, m, p) = (pb.n(), pb.m(), pb.p());

    // summary.json: exactly the keys of the format.
    let summary = read_json(&out.join("summary.json"));
    let mut keys: Vec<&str> = summary
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    keys.sort_unstable();
    assert_eq!(
        keys,
        [
            "backend",
            "format",
            "formulation",
            "iterations",
            "max_violation",
            "solve_time_s",
            "statuses",
            "steps",
            "tracking_rms",
            "u",
            "x"
        ]
    );
    assert_eq!(summary["format"], "mpc-simulation/1");
    assert_eq!(summary["steps"], steps);
    assert_eq!(summary["backend"], backend.name());
    assert_eq!(summary["formulation"], formulation.name());
    let x = rows(&summary["x"]);
    let u = rows(&summary["u"]);
    assert_eq!(x.len(), steps + 1);
    assert_eq!(u.len(), steps);
    assert_eq!(x[0], pb.x0.as_slice());
    let mut tkeys: Vec<&str> = summary["solve_time_s"]
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    tkeys.sort_unstable();
    assert_eq!(tkeys, ["max", "median", "p95"]);
    let t = &summary["solve_time_s"];
    let (med, p95, max) = (
        t["median"].as_f64().unwrap(),
        t["p95"].as_f64().unwrap(),
        t["max"].as_f64().unwrap(),
    );
    assert!(0.0 < med && med <= p95 && p95 <= max, "{t}");
    let mut ikeys: Vec<&str> = summary["iterations"]
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    ikeys.sort_unstable();
    assert_eq!(ikeys, ["max", "median"]);
    let counted: u64 = summary["statuses"]
        .as_object()
        .unwrap()
        .values()
        .map(|v| v.as_u64().unwrap())
        .sum();
    assert_eq!(counted, steps as u64);

    // trajectory.csv: header, T rows of steps and the final row.
    let (header, body) = read_csv(&out.join("trajectory.csv"));
    let rl = pb.reference_len();
    let mut expected_header = vec!["k".to_string()];
    expected_header.extend((0..n).map(|i| format!("x{i}")));
    expected_header.extend((0..m).map(|i| format!("u{i}")));
    expected_header.extend((0..p).map(|i| format!("y{i}")));
    expected_header.extend((0..rl).map(|i| format!("r{i}")));
    expected_header.extend(["status".to_string(), "solve_time_s".to_string()]);
    assert_eq!(header, expected_header);
    assert_eq!(body.len(), steps + 1);
    let f = |s: &str| s.parse::<f64>().unwrap();
    let mut status_counts = std::collections::BTreeMap::<String, u64>::new();
    for (k, row) in body.iter().enumerate() {
        assert_eq!(row.len(), header.len(), "row {k}");
        assert_eq!(row[0], k.to_string());
        for i in 0..n {
            assert_eq!(f(&row[1 + i]), x[k][i], "x at row {k}");
        }
        let r_k = pb.reference_at(k);
        for i in 0..rl {
            assert_eq!(f(&row[1 + n + m + p + i]), r_k[i], "r at row {k}");
        }
        let yk: Vec<f64> = (0..p).map(|i| f(&row[1 + n + m + i])).collect();
        if p > 0 {
            let xk = DVector::from_column_slice(&x[k]);
            let expect = if k < steps {
                pb.output(&xk, Some(&DVector::from_column_slice(&u[k])))
            } else {
                pb.output(&xk, None)
            };
            for i in 0..p {
                assert!(
                    (yk[i] - expect[i]).abs() <= 1e-12 * (1.0 + expect[i].abs()),
                    "y at row {k}"
                );
            }
        }
        if k < steps {
            for i in 0..m {
                assert_eq!(f(&row[1 + n + i]), u[k][i], "u at row {k}");
            }
            *status_counts
                .entry(row[header.len() - 2].clone())
                .or_default() += 1;
            assert!(f(&row[header.len() - 1]) > 0.0);
        } else {
            // The last row: x_T, y_T, r_T; no input, status or time.
            for i in 0..m {
                assert_eq!(row[1 + n + i], "");
            }
            assert_eq!(row[header.len() - 2], "");
            assert_eq!(row[header.len() - 1], "");
        }
    }
    let st: std::collections::BTreeMap<String, u64> = summary["statuses"]
        .as_object()
        .unwrap()
        .iter()
        .map(|(k, v)| (k.clone(), v.as_u64().unwrap()))
        .collect();
    assert_eq!(st, status_counts);

    // The closed loop computed independently.
    let opts = SolveOptions {
        backend: Backend::Clarabel,
        formulation: Some(formulation),
        settings: CommonSettings {
            tol: 1e-10,
            ..CommonSettings::default()
        },
        ..SolveOptions::default()
    };
    let mut u_prev = pb.u_prev.as_slice().to_vec();
    for k in 0..steps {
        let mut fresh = pb.clone();
        fresh.x0 = DVector::from_column_slice(&x[k]);
        fresh.u_prev = DVector::from_column_slice(&u_prev);
        fresh.reference = (0..=pb.horizon).map(|j| pb.reference_at(k + j)).collect();
        fresh.u_reference = (0..pb.horizon).map(|j| pb.u_reference_at(k + j)).collect();
        let sol = solve_problem(&fresh, &opts).unwrap();
        if backend == Backend::Clarabel {
            let expect = &sol.u.as_ref().expect("feasible at every step")[0];
            for i in 0..m {
                assert!(
                    (u[k][i] - expect[i]).abs() <= 1e-8,
                    "{tag}: u at k = {k}: {} vs {}",
                    u[k][i],
                    expect[i]
                );
            }
        }
        let next = &pb.model.a * DVector::from_column_slice(&x[k])
            + &pb.model.b * DVector::from_column_slice(&u[k]);
        for i in 0..n {
            assert!(
                (x[k + 1][i] - next[i]).abs() <= 1e-12 * (1.0 + next[i].abs()),
                "{tag}: x at k = {}",
                k + 1
            );
        }
        u_prev.clone_from(&u[k]);
    }

    // tracking_rms and max_violation as defined.
    let mut sum = 0.0;
    for k in 1..=steps {
        let r = pb.reference_at(k);
        let v: Vec<f64> = match pb.track {
            Tracking::State => x[k].clone(),
            Tracking::Output => body[k][1 + n + m..1 + n + m + p]
                .iter()
                .map(|s| f(s))
                .collect(),
        };
        sum += v
            .iter()
            .zip(r.iter())
            .map(|(a, b)| (a - b).powi(2))
            .sum::<f64>();
    }
    let rms = (sum / steps as f64).sqrt();
    let got = summary["tracking_rms"].as_f64().unwrap();
    assert!(
        (got - rms).abs() <= 1e-12 * (1.0 + rms),
        "{tag}: tracking_rms {got} vs {rms}"
    );
    let c = &pb.constraints;
    let mut worst: f64 = 0.0;
    let mut prev = pb.u_prev.as_slice().to_vec();
    for k in 0..steps {
        worst = worst.max(violation(&u[k], &c.u_min, &c.u_max));
        let du: Vec<f64> = u[k].iter().zip(&prev).map(|(a, b)| a - b).collect();
        worst = worst.max(violation(&du, &c.du_min, &c.du_max));
        prev.clone_from(&u[k]);
    }
    for k in 1..=steps {
        if c.soft_x.is_none() {
            worst = worst.max(violation(&x[k], &c.x_min, &c.x_max));
        }
        if p > 0 && c.soft_y.is_none() {
            let yk: Vec<f64> = body[k][1 + n + m..1 + n + m + p]
                .iter()
                .map(|s| f(s))
                .collect();
            worst = worst.max(violation(&yk, &c.y_min, &c.y_max));
        }
    }
    let got = summary["max_violation"].as_f64().unwrap();
    assert!(
        (got - worst).abs() <= 1e-15 + 1e-12 * worst,
        "{tag}: max_violation {got} vs {worst}"
    );
    for svg in ["outputs.svg", "inputs.svg"] {
        let text = std::fs::read_to_string(out.join(svg)).unwrap();
        assert!(
            text.starts_with("<svg") && text.contains("polyline"),
            "{svg}"
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn simulate_matches_the_independent_closed_loop_on_every_kind_of_problem() {
    let dir = tmp_dir("problems");
    let rich = rich_problem_file(&dir);
    for formulation in Formulation::ALL {
        check_run(
            &rich,
            Backend::Clarabel,
            formulation,
            20,
            &format!("rich-{formulation}"),
        );
    }
    check_run(
        &sample("formats_example.json"),
        Backend::Clarabel,
        Formulation::Sparse,
        12,
        "formats",
    );
    check_run(
        &sample("uav_state_tracking.json"),
        Backend::Clarabel,
        Formulation::Condensed,
        12,
        "uav",
    );
    check_run(
        &sample("soft_double_integrator.json"),
        Backend::Clarabel,
        Formulation::Sparse,
        12,
        "soft",
    );
    // Another backend: the trajectory conventions and the summary hold for it too.
    if Backend::NewtonPd.is_built() {
        check_run(
            &rich,
            Backend::NewtonPd,
            Formulation::Sparse,
            10,
            "rich-newton-pd",
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn infeasible_problem_records_the_fallback_and_finite_inputs() {
    let out = tmp_dir("infeasible");
    let file = sample("infeasible_double_integrator.json");
    simulate::run(&args(
        file,
        Backend::Clarabel,
        Formulation::Sparse,
        8,
        out.clone(),
    ))
    .unwrap();
    let summary = read_json(&out.join("summary.json"));
    assert_eq!(summary["statuses"], json!({"primal_infeasible": 8}));
    let u = rows(&summary["u"]);
    assert!(u.iter().flatten().all(|v| v.is_finite() && v.abs() <= 0.5));
    // x starts at −4 < x_min = −2: the violation is that of the state bound.
    assert!(summary["max_violation"].as_f64().unwrap() >= 1.0);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn plant_mismatch_and_seeded_disturbance() {
    let dir = tmp_dir("plant");
    let rich = rich_problem_file(&dir);
    let mut plant_doc: Value =
        serde_json::from_str(&std::fs::read_to_string(&rich).unwrap()).unwrap();
    plant_doc["model"]["B"] = json!([[0.9], [0], [-6.5]]);
    let plant_file = dir.join("plant.json");
    std::fs::write(&plant_file, plant_doc.to_string()).unwrap();
    let plant = MpcProblem::from_json_str(&plant_doc.to_string()).unwrap();

    let run = |seed: u64, sigma: f64, plant: Option<PathBuf>, tag: &str| {
        let out = dir.join(tag);
        let mut a = args(
            rich.clone(),
            Backend::Clarabel,
            Formulation::Condensed,
            15,
            out.clone(),
        );
        a.plant = plant;
        a.disturbance = sigma;
        a.seed = seed;
        a.no_plots = true;
        simulate::run(&a).unwrap();
        let s = read_json(&out.join("summary.json"));
        (rows(&s["x"]), rows(&s["u"]))
    };
    // Mismatch: the states follow the plant's model, not the problem's.
    let (x, u) = run(0, 0.0, Some(plant_file.clone()), "mismatch");
    for k in 0..15 {
        let next = &plant.model.a * DVector::from_column_slice(&x[k])
            + &plant.model.b * DVector::from_column_slice(&u[k]);
        for i in 0..3 {
            assert!((x[k + 1][i] - next[i]).abs() <= 1e-12 * (1.0 + next[i].abs()));
        }
    }
    // Disturbance: reproducible by seed, different across seeds, of the right size.
    let (x1, u1) = run(7, 0.01, None, "seed7a");
    let (x2, _) = run(7, 0.01, None, "seed7b");
    let (x3, _) = run(8, 0.01, None, "seed8");
    assert_eq!(x1, x2);
    assert_ne!(x1, x3);
    let nominal = MpcProblem::from_json_str(&std::fs::read_to_string(&rich).unwrap()).unwrap();
    let mut sq = 0.0;
    for k in 0..15 {
        let next = &nominal.model.a * DVector::from_column_slice(&x1[k])
            + &nominal.model.b * DVector::from_column_slice(&u1[k]);
        for i in 0..3 {
            sq += (x1[k + 1][i] - next[i]).powi(2);
        }
    }
    let sigma_hat = (sq / 45.0).sqrt();
    assert!((0.005..0.02).contains(&sigma_hat), "σ̂ = {sigma_hat}");
    // Bad arguments are errors, not panics.
    let mut bad = args(
        rich.clone(),
        Backend::Clarabel,
        Formulation::Sparse,
        5,
        dir.join("bad"),
    );
    bad.disturbance = -1.0;
    assert!(simulate::run(&bad).is_err());
    let mut bad = args(
        rich.clone(),
        Backend::Clarabel,
        Formulation::Sparse,
        5,
        dir.join("bad"),
    );
    bad.plant = Some(sample("aircraft_ts005_input_bounds.json"));
    assert!(simulate::run(&bad).is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_commands_run_from_the_binary() {
    let dir = tmp_dir("cli");
    let sim_out = dir.join("sim");
    let o = Command::new(env!("CARGO_BIN_EXE_mpc-bench"))
        .args([
            "simulate",
            sample("formats_example.json").to_str().unwrap(),
            "--backend",
            "clarabel",
        ])
        .args([
            "--formulation",
            "condensed",
            "--steps",
            "5",
            "--out",
            sim_out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(read_json(&sim_out.join("summary.json"))["steps"], 5);
    let o = Command::new(env!("CARGO_BIN_EXE_mpc-bench"))
        .args(["simulate", "/nonexistent.json"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));

    let sc_out = dir.join("uav");
    let o = Command::new(env!("CARGO_BIN_EXE_mpc-bench"))
        .args([
            "scenario",
            "uav-tracking",
            "--steps",
            "12",
            "--budgets",
            "10",
        ])
        .args([
            "--backends",
            "clarabel,subgradient",
            "--out",
            sc_out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(sc_out.join("scenario.md")).unwrap();
    assert!(md.contains("| clarabel | sparse | default |"), "{md}");
    let report = read_json(&sc_out.join("scenario.json"));
    assert_eq!(report["steps"], 12);
    let expected_rows = 1 + usize::from(Backend::Subgradient.is_built());
    assert_eq!(report["rows"].as_array().unwrap().len(), expected_rows);
    let svg = std::fs::read_to_string(sc_out.join("outputs.svg")).unwrap();
    assert!(svg.contains("polyline"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// An output-tracking problem of a stable 3-state, 2-input, 2-output model,
/// with `offset_free` when `kind` is given.
fn offset_free_doc(kind: Option<&str>, b_scale: f64) -> Value {
    let b: Vec<Vec<f64>> = [[0.5, 0.0], [0.1, 0.3], [0.0, 0.4]]
        .iter()
        .map(|r| r.iter().map(|v| v * b_scale).collect())
        .collect();
    let mut v = json!({
        "format": "mpc-problem/1",
        "name": "offset-free",
        "model": {
            "A": [[0.9, 0.1, 0.0], [0.0, 0.8, 0.1], [0.05, 0.0, 0.7]],
            "B": b,
            "C": [[1, 0, 0], [0, 0, 1]]
        },
        "horizon": 15,
        "cost": {"track": "output", "Q": {"diag": [1, 1]}, "R": {"diag": [0.1, 0.1]}, "P": "dare"},
        "constraints": {"u_min": [-5, -5], "u_max": [5, 5]},
        "x0": [0, 0, 0],
        "reference": [[1.0, -0.5]]
    });
    if let Some(kind) = kind {
        v["offset_free"] = json!({"disturbance": kind});
    }
    v
}

#[test]
fn simulate_closes_the_offset_free_loop_through_the_plants_outputs() {
    let dir = tmp_dir("offset-free");
    let plant = dir.join("plant.json");
    std::fs::write(&plant, offset_free_doc(None, 1.15).to_string()).unwrap();
    // y_T = C x_T + d_out against r = (1, −0.5), from the summary's x_T
    let run = |kind: Option<&str>, tag: &str| -> f64 {
        let file = dir.join(format!("{tag}.json"));
        std::fs::write(&file, offset_free_doc(kind, 1.0).to_string()).unwrap();
        let out = dir.join(tag);
        let o = Command::new(env!("CARGO_BIN_EXE_mpc-bench"))
            .args([
                "simulate",
                file.to_str().unwrap(),
                "--steps",
                "300",
                "--no-plots",
            ])
            .args(["--plant", plant.to_str().unwrap(), "--tol", "1e-10"])
            .args([
                "--input-disturbance",
                "0.1,-0.05",
                "--output-disturbance=0.2,-0.1",
            ])
            .args(["--disturbance-start", "20", "--out", out.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let s = read_json(&out.join("summary.json"));
        let x = rows(&s["x"]);
        let xt = &x[300];
        let y = [xt[0] + 0.2, xt[2] - 0.1];
        let (csv_header, csv_rows) = read_csv(&out.join("trajectory.csv"));
        let y0 = csv_header.iter().position(|h| h == "y0").unwrap();
        let last: f64 = csv_rows[300][y0].parse().unwrap();
        assert!((last - y[0]).abs() < 1e-12, "the CSV records y with d_out");
        (y[0] - 1.0).abs().max((y[1] + 0.5).abs())
    };
    let plain = run(None, "plain");
    assert!(plain > 1e-3, "plain: offset {plain:e}");
    for kind in ["output", "input"] {
        let e = run(Some(kind), kind);
        assert!(e < 1e-6, "{kind}: error {e:e}");
    }
    // wrong lengths are refused with exit 2
    let file = dir.join("output.json");
    let o = Command::new(env!("CARGO_BIN_EXE_mpc-bench"))
        .args([
            "simulate",
            file.to_str().unwrap(),
            "--steps",
            "3",
            "--no-plots",
        ])
        .args([
            "--input-disturbance",
            "0.1",
            "--out",
            dir.join("bad").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--input-disturbance"));
    let _ = std::fs::remove_dir_all(&dir);
}
