//! The OSQP backend against the `osqp` crate called directly, on the same QPs
//! with the same settings: the cost of the wrapper (validation, bound
//! clipping, copying the solution out, our own objective and residuals).
//!
//! * `cold`: a solve right after setup (setup outside the timing);
//! * `warm`: one receding-horizon step on a set-up solver: new initial state
//!   (bounds update), warm start from the previous solution, solve.
//!
//! Problems: a sparse MPC QP built here (three masses on springs, two
//! forces, horizon N ∈ {20, 50}) and two Maros–Meszaros problems (from
//! `crates/qp-backends/tests/data/maros`). Settings: tol 1e-6, no
//! polishing, OSQP's defaults otherwise (ρ adapted every 25 iterations).
//! Both paths are checked to take the same iterations before timing.
//!
//! Run: `cargo bench --features osqp --bench osqp_direct`; the ratio is the
//! median of `ours` over the median of `direct` per problem and mode.

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion};
use qp_backends::backends::osqp::osqp_crate as raw;
use qp_backends::backends::osqp::{OsqpBackend, OsqpSettings, OSQP_INFTY};
use qp_backends::io::qp_from_json_str;
use qp_backends::{CommonSettings, CscMatrix, Qp, QpSolver};

/// The sparse MPC QP of three masses on springs (explicit Euler, step 0.1):
/// variables (x_0..x_N, u_0..u_{N−1}), cost Σ ½‖x_k‖² + ½·0.1‖u_k‖², rows
/// x_0 = x0 (first 6), dynamics, boxes |x| ≤ 4, |u| ≤ 0.5.
fn masses_qp(horizon: usize, x0: &[f64]) -> Qp {
    let (nm, nx, nu, k, c, dt) = (3, 6, 2, 1.0, 0.1, 0.1);
    let mut a = vec![0.0; nx * nx];
    for i in 0..nx {
        a[i * nx + i] = 1.0;
    }
    for i in 0..nm {
        a[i * nx + nm + i] += dt;
        a[(nm + i) * nx + i] -= 2.0 * k * dt;
        if i > 0 {
            a[(nm + i) * nx + i - 1] += k * dt;
        }
        if i + 1 < nm {
            a[(nm + i) * nx + i + 1] += k * dt;
        }
        a[(nm + i) * nx + nm + i] -= c * dt;
    }
    let mut b = vec![0.0; nx * nu];
    b[nm * nu] = dt;
    b[(nm + 2) * nu + 1] = dt;
    let n = nx * (horizon + 1) + nu * horizon;
    let xi = |k: usize, i: usize| k * nx + i;
    let ui = |k: usize, j: usize| nx * (horizon + 1) + k * nu + j;
    let diag: Vec<f64> = (0..n)
        .map(|v| if v < nx * (horizon + 1) { 1.0 } else { 0.1 })
        .collect();
    let idx: Vec<usize> = (0..n).collect();
    let p = CscMatrix::from_triplets("P", n, n, &idx, &idx, &diag).expect("P");
    let (mut ar, mut ac, mut av, mut l, mut u) = (vec![], vec![], vec![], vec![], vec![]);
    let mut row = 0;
    let mut push_row = |entries: &[(usize, f64)], lo: f64, hi: f64| {
        for &(col, v) in entries {
            ar.push(row);
            ac.push(col);
            av.push(v);
        }
        l.push(lo);
        u.push(hi);
        row += 1;
    };
    for (i, &x) in x0.iter().enumerate() {
        push_row(&[(xi(0, i), 1.0)], x, x);
    }
    for s in 0..horizon {
        for i in 0..nx {
            let mut e = vec![(xi(s + 1, i), 1.0)];
            e.extend(
                (0..nx)
                    .filter(|&j| a[i * nx + j] != 0.0)
                    .map(|j| (xi(s, j), -a[i * nx + j])),
            );
            e.extend(
                (0..nu)
                    .filter(|&j| b[i * nu + j] != 0.0)
                    .map(|j| (ui(s, j), -b[i * nu + j])),
            );
            push_row(&e, 0.0, 0.0);
        }
    }
    for s in 1..=horizon {
        for i in 0..nx {
            push_row(&[(xi(s, i), 1.0)], -4.0, 4.0);
        }
    }
    for s in 0..horizon {
        for j in 0..nu {
            push_row(&[(ui(s, j), 1.0)], -0.5, 0.5);
        }
    }
    let m = l.len();
    let am = CscMatrix::from_triplets("A", m, n, &ar, &ac, &av).expect("A");
    Qp::new(p, vec![0.0; n], 0.0, am, l, u).expect("QP")
}

fn maros(name: &str) -> Qp {
    let path = format!(
        "{}/crates/qp-backends/tests/data/maros/{name}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    qp_from_json_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn settings() -> OsqpSettings {
    OsqpSettings {
        common: CommonSettings {
            tol: 1e-6,
            polish: false,
            // The raw settings' limit (the default at this tolerance is larger).
            max_iter: Some(4000),
            ..CommonSettings::default()
        },
        ..OsqpSettings::default()
    }
}

/// The same settings, written for the `osqp` crate by hand.
fn raw_settings() -> raw::Settings {
    let s = settings();
    raw::Settings::default()
        .verbose(false)
        .polish(false)
        .max_iter(4000)
        .eps_abs(1e-6)
        .eps_rel(1e-6)
        .eps_prim_inf(s.default_eps_inf())
        .eps_dual_inf(s.default_eps_inf())
        .adaptive_rho_interval(Some(25))
}

fn as_raw(a: &CscMatrix) -> raw::CscMatrix<'_> {
    raw::CscMatrix {
        nrows: a.nrows,
        ncols: a.ncols,
        indptr: a.colptr.as_slice().into(),
        indices: a.rowval.as_slice().into(),
        data: a.nzval.as_slice().into(),
    }
}

fn clip(v: &[f64]) -> Vec<f64> {
    v.iter().map(|x| x.clamp(-OSQP_INFTY, OSQP_INFTY)).collect()
}

fn raw_setup(qp: &Qp) -> raw::Problem {
    raw::Problem::new(
        as_raw(qp.p()),
        qp.q(),
        as_raw(qp.a()),
        &clip(qp.l()),
        &clip(qp.u()),
        &raw_settings(),
    )
    .expect("direct setup")
}

/// One problem and two bound vectors to alternate between (two "steps").
struct Case {
    name: String,
    qp: Qp,
    bounds: [(Vec<f64>, Vec<f64>); 2],
}

fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    let x0 = [1.0, -0.5, 0.8, 0.0, 0.3, -0.2];
    for horizon in [20, 50] {
        let qp = masses_qp(horizon, &x0);
        let mut l1 = qp.l().to_vec();
        let mut u1 = qp.u().to_vec();
        for i in 0..6 {
            l1[i] += 0.02;
            u1[i] += 0.02;
        }
        out.push(Case {
            name: format!("masses_N{horizon}"),
            bounds: [(qp.l().to_vec(), qp.u().to_vec()), (l1, u1)],
            qp,
        });
    }
    for name in ["HS118", "QPCBLEND"] {
        let qp = maros(name);
        // A second step: every finite side moved by 1e-3·(1 + |bound|).
        let mv = |v: &[f64]| {
            v.iter()
                .map(|&x| {
                    if x.is_finite() {
                        x + 1e-3 * (1.0 + x.abs())
                    } else {
                        x
                    }
                })
                .collect::<Vec<_>>()
        };
        out.push(Case {
            name: name.into(),
            bounds: [(qp.l().to_vec(), qp.u().to_vec()), (mv(qp.l()), mv(qp.u()))],
            qp,
        });
    }
    out
}

fn bench(c: &mut Criterion) {
    for case in cases() {
        // Same settings ⇒ same iterations, cold and after a step.
        let mut ours = OsqpBackend::setup(&case.qp, settings()).expect("setup");
        let mut direct = raw_setup(&case.qp);
        let it_ours = ours.solve().expect("solve").iterations;
        let it_direct = direct.solve().iter() as usize;
        assert_eq!(it_ours, it_direct, "{}: cold iterations differ", case.name);
        let (z, y) = (ours.solution().z.to_vec(), ours.solution().y.to_vec());
        ours.update_bounds(&case.bounds[1].0, &case.bounds[1].1)
            .expect("bounds");
        ours.warm_start(&z, &y).expect("warm start");
        let it_warm = ours.solve().expect("solve").iterations;
        direct.update_bounds(&clip(&case.bounds[1].0), &clip(&case.bounds[1].1));
        direct.warm_start(&z, &y);
        assert_eq!(
            it_warm,
            direct.solve().iter() as usize,
            "{}: warm iterations differ",
            case.name
        );
        eprintln!(
            "{}: n = {}, m = {}, cold {it_ours} iterations, warm step {it_warm} iterations ({} rho updates)",
            case.name,
            case.qp.n(),
            case.qp.m(),
            ours.info().rho_updates
        );

        let mut group = c.benchmark_group(format!("osqp_direct/{}", case.name));
        group.warm_up_time(Duration::from_millis(500));
        group.measurement_time(Duration::from_secs(3));

        group.bench_function(BenchmarkId::new("cold", "ours"), |b| {
            b.iter_batched(
                || OsqpBackend::setup(&case.qp, settings()).expect("setup"),
                |mut s| {
                    black_box(s.solve().expect("solve"));
                    s
                },
                BatchSize::SmallInput,
            )
        });
        group.bench_function(BenchmarkId::new("cold", "direct"), |b| {
            b.iter_batched(
                || raw_setup(&case.qp),
                |mut p| {
                    black_box(p.solve().iter());
                    p
                },
                BatchSize::SmallInput,
            )
        });

        group.bench_function(BenchmarkId::new("warm", "ours"), |b| {
            let mut s = OsqpBackend::setup(&case.qp, settings()).expect("setup");
            s.solve().expect("solve");
            let (mut z, mut y) = (s.solution().z.to_vec(), s.solution().y.to_vec());
            let mut step = 0;
            b.iter(|| {
                step ^= 1;
                let (l, u) = &case.bounds[step];
                s.update_bounds(l, u).expect("bounds");
                s.warm_start(&z, &y).expect("warm start");
                let sum = s.solve().expect("solve");
                // Like the direct path: only a solved point seeds the next step.
                if sum.status == qp_backends::Status::Solved {
                    z.copy_from_slice(s.solution().z);
                    y.copy_from_slice(s.solution().y);
                }
                black_box(sum)
            })
        });
        group.bench_function(BenchmarkId::new("warm", "direct"), |b| {
            let mut p = raw_setup(&case.qp);
            let (mut z, mut y) = (vec![0.0; case.qp.n()], vec![0.0; case.qp.m()]);
            if let raw::Status::Solved(sol) = p.solve() {
                z.copy_from_slice(sol.x());
                y.copy_from_slice(sol.y());
            }
            let clipped = [
                (clip(&case.bounds[0].0), clip(&case.bounds[0].1)),
                (clip(&case.bounds[1].0), clip(&case.bounds[1].1)),
            ];
            let mut step = 0;
            b.iter(|| {
                step ^= 1;
                let (l, u) = &clipped[step];
                p.update_bounds(l, u);
                p.warm_start(&z, &y);
                let st = p.solve();
                let it = st.iter();
                if let raw::Status::Solved(sol) = st {
                    z.copy_from_slice(sol.x());
                    y.copy_from_slice(sol.y());
                }
                black_box(it)
            })
        });
        group.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
