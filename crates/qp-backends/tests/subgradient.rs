//! The subgradient backends (the paper's §5) against Clarabel: the smooth
//! case (box only, accelerated rule), the nonsmooth case (penalized rows),
//! the certificate (54) against the true gap, warm starts, statuses, and
//! the gap table.

use qp_backends::backends::subgradient::{
    Certificate, StepRule, SubgradientBackend, SubgradientPdBackend, SubgradientSettings,
};
use qp_backends::io::qp_from_json_str;
use qp_backends::{Backend, CommonSettings, CscMatrix, Qp, QpSolver, Status};

/// A small deterministic generator (xorshift64*), uniform in [−1, 1).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (x >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// Upper triangle of HᵀH + I (H is k×n random) as CSC.
fn gram_plus_identity(rng: &mut Rng, n: usize, k: usize) -> CscMatrix {
    let h: Vec<f64> = (0..k * n).map(|_| rng.next()).collect();
    let (mut rows, mut cols, mut vals) = (vec![], vec![], vec![]);
    for j in 0..n {
        for i in 0..=j {
            let mut v: f64 = (0..k).map(|r| h[r * n + i] * h[r * n + j]).sum();
            if i == j {
                v += 1.0;
            }
            rows.push(i);
            cols.push(j);
            vals.push(v);
        }
    }
    CscMatrix::from_triplets("P", n, n, &rows, &cols, &vals).unwrap()
}

/// Like a condensed MPC problem with input bounds only: dense P = HᵀH + I,
/// random q, −1 ≤ z ≤ 1 as identity rows of A.
fn condensed_like(n: usize, seed: u64) -> Qp {
    let mut rng = Rng(seed);
    let p = gram_plus_identity(&mut rng, n, n);
    let q: Vec<f64> = (0..n).map(|_| 5.0 * rng.next()).collect();
    Qp::new(
        p,
        q,
        0.0,
        CscMatrix::identity(n),
        vec![-1.0; n],
        vec![1.0; n],
    )
    .unwrap()
    .with_name(format!("condensed_n{n}"))
}

/// The box rows −1 ≤ z ≤ 1 followed by `k` dense random inequality rows
/// `l ≤ a_i z ≤ u` that cut through the unconstrained optimum.
fn boxed_with_rows(n: usize, k: usize, seed: u64) -> Qp {
    let mut rng = Rng(seed);
    let p = gram_plus_identity(&mut rng, n, n / 2);
    let q: Vec<f64> = (0..n).map(|_| 3.0 * rng.next()).collect();
    let (mut rows, mut cols, mut vals) = (vec![], vec![], vec![]);
    for j in 0..n {
        rows.push(j);
        cols.push(j);
        vals.push(1.0);
    }
    for i in 0..k {
        for j in 0..n {
            rows.push(n + i);
            cols.push(j);
            vals.push(rng.next());
        }
    }
    let a = CscMatrix::from_triplets("A", n + k, n, &rows, &cols, &vals).unwrap();
    let mut l = vec![-1.0; n + k];
    let mut u = vec![1.0; n + k];
    for i in 0..k {
        l[n + i] = -0.2 - 0.1 * rng.next().abs();
        u[n + i] = 0.2 + 0.1 * rng.next().abs();
    }
    Qp::new(p, q, 0.0, a, l, u)
        .unwrap()
        .with_name(format!("boxed_n{n}_k{k}"))
}

/// The shared sample problems of the workspace.
const SAMPLES: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/data/problems");

fn load(name: &str) -> Qp {
    let path = format!("{SAMPLES}/{name}.json");
    qp_from_json_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn reference_objective(name: &str) -> f64 {
    let path = format!("{SAMPLES}/{name}.ref.json");
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    v["objective"].as_f64().unwrap()
}

/// The same QP with the extra rows lo ≤ z_j ≤ hi appended (making V bounded).
fn with_box(qp: &Qp, lo: f64, hi: f64) -> Qp {
    let (n, m) = (qp.n(), qp.m());
    let (mut rows, mut cols, mut vals): (Vec<_>, Vec<_>, Vec<_>) = (vec![], vec![], vec![]);
    for (i, j, v) in qp.a().triplets() {
        rows.push(i);
        cols.push(j);
        vals.push(v);
    }
    for j in 0..n {
        rows.push(m + j);
        cols.push(j);
        vals.push(1.0);
    }
    let a = CscMatrix::from_triplets("A", m + n, n, &rows, &cols, &vals).unwrap();
    let mut l = qp.l().to_vec();
    let mut u = qp.u().to_vec();
    l.extend(std::iter::repeat_n(lo, n));
    u.extend(std::iter::repeat_n(hi, n));
    Qp::new(qp.p().clone(), qp.q().to_vec(), qp.c(), a, l, u)
        .unwrap()
        .with_name(format!("{}_boxed", qp.name()))
}

/// The tiny QP of formats.md without its equality row: a smooth box problem.
fn tiny_box_only() -> Qp {
    let p = CscMatrix::from_triplets("P", 2, 2, &[0, 0, 1], &[0, 1, 1], &[4.0, 1.0, 2.0]).unwrap();
    Qp::new(
        p,
        vec![-3.0, 1.0],
        0.0,
        CscMatrix::identity(2),
        vec![0.0, 0.0],
        vec![0.7, 0.7],
    )
    .unwrap()
    .with_name("tiny_box_only")
}

fn clarabel_objective(qp: &Qp) -> f64 {
    let settings = CommonSettings {
        tol: 1e-10,
        ..Default::default()
    };
    let mut s = Backend::Clarabel.setup(qp, &settings).unwrap();
    let sum = s.solve().unwrap();
    assert_eq!(sum.status, Status::Solved);
    sum.objective
}

/// The penalized objective f_ρ at z.
fn penalized(qp: &Qp, z: &[f64], rho: f64) -> f64 {
    let mut az = vec![0.0; qp.m()];
    qp.a().mul_add(z, &mut az);
    let viol: f64 = (0..qp.m())
        .map(|i| (az[i] - qp.u()[i]).max(0.0) + (qp.l()[i] - az[i]).max(0.0))
        .sum();
    qp.objective(z) + rho * viol
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1.0)
}

fn settings(rule: StepRule, max_iter: usize) -> SubgradientSettings {
    SubgradientSettings {
        common: CommonSettings {
            max_iter: Some(max_iter),
            ..Default::default()
        },
        step_rule: rule,
        ..Default::default()
    }
}

/// The reference accuracy of Clarabel's optimum (solved at tol 1e-10):
/// comparisons of a bound with a true gap allow for it.
fn ref_slack(pstar: f64) -> f64 {
    1e-9 * pstar.abs().max(1.0)
}

/// (true gap f_ρ(z) − p⋆ of the returned point, summary, certificate) after a solve.
fn run_projected(
    qp: &Qp,
    s: SubgradientSettings,
) -> (f64, qp_backends::SolveSummary, Certificate, f64) {
    let mut b = SubgradientBackend::setup(qp, s).unwrap();
    let sum = b.solve().unwrap();
    let pen = penalized(qp, b.solution().z, b.rho());
    (pen, sum, b.certificate(), b.rho())
}

fn run_pd(qp: &Qp, s: SubgradientSettings) -> (f64, qp_backends::SolveSummary, Certificate, f64) {
    let mut b = SubgradientPdBackend::setup(qp, s).unwrap();
    let sum = b.solve().unwrap();
    let pen = penalized(qp, b.solution().z, b.rho());
    (pen, sum, b.certificate(), b.rho())
}

#[test]
fn smooth_box_problems_reach_clarabel_with_the_accelerated_rule() {
    let mut problems = vec![tiny_box_only()];
    for (n, seed) in [(20, 1), (40, 2), (60, 3)] {
        problems.push(condensed_like(n, seed));
    }
    for qp in &problems {
        let pstar = clarabel_objective(qp);
        let mut b = SubgradientBackend::setup(qp, settings(StepRule::Auto, 1000)).unwrap();
        assert_eq!(b.step_rule(), StepRule::Accelerated);
        let sum = b.solve().unwrap();
        println!(
            "{}: {} iterations, objective {:.12} vs Clarabel {:.12} (rel {:.1e}), bound {:?}",
            qp.name(),
            sum.iterations,
            sum.objective,
            pstar,
            rel(sum.objective, pstar),
            sum.gap_bound
        );
        assert_eq!(sum.status, Status::Solved, "{}", qp.name());
        assert!(
            sum.iterations <= 500,
            "{}: {} iterations",
            qp.name(),
            sum.iterations
        );
        assert!(rel(sum.objective, pstar) <= 1e-8, "{}", qp.name());
        assert!(sum.primal_residual <= 1e-8 && sum.dual_residual <= 1e-8);
        let bound = sum.gap_bound.expect("the box is bounded");
        assert!(sum.objective - pstar <= bound + ref_slack(pstar));
        // The primal–dual backend runs the same method on a smooth problem.
        let mut pd = SubgradientPdBackend::setup(qp, settings(StepRule::Auto, 1000)).unwrap();
        let sum_pd = pd.solve().unwrap();
        assert_eq!(sum_pd.status, Status::Solved);
        assert!(rel(sum_pd.objective, pstar) <= 1e-8);
    }
}

#[test]
fn smooth_error_decreases_geometrically() {
    let qp = condensed_like(40, 2);
    let pstar = clarabel_objective(&qp);
    // tol far below reach: every run uses its whole budget.
    let errors: Vec<(usize, f64)> = [10, 20, 40, 60, 80, 100]
        .into_iter()
        .map(|k| {
            let mut s = settings(StepRule::Accelerated, k);
            s.common.tol = 1e-300;
            let mut b = SubgradientBackend::setup(&qp, s).unwrap();
            let sum = b.solve().unwrap();
            assert_eq!(sum.status, Status::MaxIterations);
            (k, sum.objective - pstar)
        })
        .collect();
    println!("accelerated error against iterations: {errors:?}");
    // Least-squares fit of log(error) = a + k·log(r) over the errors above
    // Clarabel's accuracy.
    let pts: Vec<(f64, f64)> = errors
        .iter()
        .filter(|&&(_, e)| e > 1e-9)
        .map(|&(k, e)| (k as f64, e.ln()))
        .collect();
    assert!(
        pts.len() >= 3,
        "too few points above the reference accuracy: {errors:?}"
    );
    let nf = pts.len() as f64;
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / nf,
        pts.iter().map(|p| p.1).sum::<f64>() / nf,
    );
    let slope = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
        / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    let rate = slope.exp();
    println!("fitted linear rate per iteration: {rate:.4}");
    assert!(rate < 0.9, "rate {rate}");
    // Geometric, not merely O(1/k²): doubling the iterations from 40 to 80
    // shrinks the error far more than the factor 4 of the O(1/k²) bound.
    let e = |k: usize| {
        errors
            .iter()
            .find(|p| p.0 == k)
            .map(|p| p.1.max(1e-16))
            .unwrap_or(f64::NAN)
    };
    assert!(e(80) <= e(40) / 100.0, "{errors:?}");
}

#[test]
fn nonsmooth_projected_method_within_1e3_and_bound_54_holds() {
    for qp in [
        load("qp_tiny"),
        boxed_with_rows(20, 3, 7),
        boxed_with_rows(40, 6, 3),
    ] {
        let pstar = clarabel_objective(&qp);
        let (pen, sum, cert, rho) = run_projected(&qp, SubgradientSettings::default());
        println!(
            "{}: rho {rho:.3}, objective rel error {:.2e}, true gap f_rho - p* {:.2e}, (54) {:?}, reported {:?}, primal {:.1e}",
            qp.name(),
            rel(sum.objective, pstar),
            pen - pstar,
            cert.bound_54,
            sum.gap_bound,
            sum.primal_residual
        );
        assert_eq!(
            sum.iterations,
            qp_backends::backends::subgradient::DEFAULT_MAX_ITER
        );
        assert_eq!(sum.status, Status::MaxIterations);
        assert!(rel(sum.objective, pstar) <= 1e-3, "{}", qp.name());
        assert!(rel(pen, pstar) <= 1e-3, "{}: penalized", qp.name());
        let b54 = cert.bound_54.expect("bounded V");
        assert!(pen - pstar <= b54 + ref_slack(pstar), "{}", qp.name());
        assert!(pen - pstar <= sum.gap_bound.unwrap() + ref_slack(pstar));
    }
}

#[test]
fn nonsmooth_primal_dual_method_within_1e3() {
    let n8 = load("qp_small_mixed_n8");
    let n8_ref = reference_objective("qp_small_mixed_n8");
    let cases = [
        (n8.clone(), n8_ref),
        (with_box(&n8, -10.0, 10.0), n8_ref),
        (load("qp_tiny"), reference_objective("qp_tiny")),
        (
            boxed_with_rows(20, 3, 7),
            clarabel_objective(&boxed_with_rows(20, 3, 7)),
        ),
    ];
    let (mut bounds, mut residuals) = (0, 0);
    for (qp, pstar) in cases {
        let (pen, sum, _, _) = run_pd(&qp, SubgradientSettings::default());
        println!(
            "{}: status {}, {} iterations, rel error {:.2e}, f_rho - p* {:.2e}, bound {:?}",
            qp.name(),
            sum.status,
            sum.iterations,
            rel(sum.objective, pstar),
            pen - pstar,
            sum.gap_bound
        );
        assert!(rel(sum.objective, pstar) <= 1e-3, "{}", qp.name());
        assert!(rel(pen, pstar) <= 1e-3, "{}", qp.name());
        match sum.gap_bound {
            Some(b) => {
                assert!(pen - pstar <= b + ref_slack(pstar));
                bounds += 1;
            }
            None => assert_eq!(
                qp.name(),
                "small_mixed_n8",
                "only the unboxed problem has no bound"
            ),
        }
        if sum.status == Status::Solved {
            assert!(sum.primal_residual <= 1e-8 && sum.dual_residual <= 1e-8);
            residuals += 1;
        }
    }
    // three of the four problems are boxed; the residual check is counted
    // so that a change of statuses cannot silently skip it
    assert_eq!(bounds, 3, "gap bounds checked");
    assert_eq!(
        residuals, SOLVED_PD_CASES,
        "solved cases whose residuals were checked"
    );
}

/// How many of the four cases above the primal–dual method solves to its
/// tolerance within the default budget: all four.
const SOLVED_PD_CASES: usize = 4;

#[test]
fn the_bound_holds_for_every_rule_budget_and_problem() {
    let problems = [
        load("qp_tiny"),
        with_box(&load("qp_small_mixed_n8"), -10.0, 10.0),
        boxed_with_rows(20, 3, 7),
        boxed_with_rows(40, 6, 3),
    ];
    let (mut checked, mut pd_bounds) = (0, 0);
    for qp in &problems {
        let pstar = clarabel_objective(qp);
        for rule in [
            StepRule::Constant,
            StepRule::DiminishingSqrt,
            StepRule::Polyak,
        ] {
            for budget in [1, 10, 100, 1000, 5000] {
                for averaging in [false, true] {
                    let mut s = settings(rule, budget);
                    s.polyak_target = Some(pstar);
                    s.averaging = averaging;
                    let (pen, sum, cert, _) = run_projected(qp, s);
                    let gap = pen - pstar;
                    let b54 = cert.bound_54.expect("bounded V");
                    assert!(
                        gap <= b54 + ref_slack(pstar),
                        "{} {rule:?} {budget}: {gap} > {b54}",
                        qp.name()
                    );
                    assert!(gap <= sum.gap_bound.unwrap() + ref_slack(pstar));
                    let (pen, sum, _, _) = run_pd(qp, s);
                    if let Some(b) = sum.gap_bound {
                        assert!(
                            pen - pstar <= b + ref_slack(pstar),
                            "pd {} {rule:?} {budget}",
                            qp.name()
                        );
                        pd_bounds += 1;
                    }
                    checked += 1;
                }
            }
        }
    }
    assert_eq!(checked, 4 * 3 * 5 * 2);
    // every problem here is boxed: the primal–dual bound exists for each run
    assert_eq!(pd_bounds, checked, "primal–dual bounds checked");
}

#[test]
fn an_unbounded_box_gives_no_certificate() {
    let qp = load("qp_small_mixed_n8");
    let (_, sum, cert, _) = run_projected(&qp, settings(StepRule::DiminishingSqrt, 50));
    assert_eq!(sum.gap_bound, None);
    assert_eq!(cert.bound_54, None);
    assert_eq!(sum.status, Status::MaxIterations);
}

#[test]
fn statuses_infeasible_box_and_iteration_cap() {
    // z ≥ 1 and z ≤ 0 on the same variable.
    let p = CscMatrix::identity(1);
    let a = CscMatrix::from_triplets("A", 2, 1, &[0, 1], &[0, 0], &[1.0, 2.0]).unwrap();
    let qp = Qp::new(
        p,
        vec![0.0],
        0.0,
        a,
        vec![1.0, f64::NEG_INFINITY],
        vec![f64::INFINITY, 0.0],
    )
    .unwrap();
    for backend in [Backend::Subgradient, Backend::SubgradientPd] {
        let mut s = backend.setup(&qp, &CommonSettings::default()).unwrap();
        assert_eq!(s.solve().unwrap().status, Status::PrimalInfeasible);
    }
    // A cap of 3 iterations on a nonsmooth problem: max_iterations, and the
    // returned point is the best iterate (no worse than the start).
    let qp = boxed_with_rows(20, 3, 7);
    let mut b = SubgradientBackend::setup(&qp, settings(StepRule::DiminishingSqrt, 3)).unwrap();
    let sum = b.solve().unwrap();
    assert_eq!((sum.status, sum.iterations), (Status::MaxIterations, 3));
    assert!(penalized(&qp, b.solution().z, b.rho()) <= penalized(&qp, &[0.0; 20], b.rho()));
    // A time limit far below one solve.
    let mut s = settings(StepRule::DiminishingSqrt, 100_000_000);
    s.common.time_limit = Some(1e-4);
    let mut b = SubgradientBackend::setup(&qp, s).unwrap();
    assert_eq!(b.solve().unwrap().status, Status::TimeLimit);
}

#[test]
fn settings_and_misuse_are_errors() {
    use qp_backends::SolverError;
    let qp = load("qp_tiny");
    assert!(matches!(
        SubgradientBackend::setup(&qp, settings(StepRule::Accelerated, 10)),
        Err(SolverError::InvalidSettings {
            what: "step_rule",
            ..
        })
    ));
    assert!(matches!(
        SubgradientBackend::setup(&qp, settings(StepRule::Polyak, 10)),
        Err(SolverError::InvalidSettings { .. })
    ));
    let mut b = SubgradientBackend::setup(&qp, SubgradientSettings::default()).unwrap();
    assert!(matches!(
        b.warm_start(&[0.0], &[0.0; 3]),
        Err(SolverError::DimensionMismatch { .. })
    ));
    assert!(b.warm_start(&[f64::NAN, 0.0], &[0.0; 3]).is_err());
    assert!(b.update_q(&[1.0]).is_err());
    assert!(Backend::Subgradient.is_built() && Backend::SubgradientPd.is_built());
    // A smooth problem set up with the accelerated rule refuses an update
    // that would give a penalized row a finite side.
    let p = CscMatrix::identity(2);
    let a = CscMatrix::from_triplets("A", 1, 2, &[0, 0], &[0, 1], &[1.0, 1.0]).unwrap();
    let inf = f64::INFINITY;
    let qp = Qp::new(p, vec![1.0, 1.0], 0.0, a, vec![-inf], vec![inf]).unwrap();
    let mut b = SubgradientBackend::setup(&qp, SubgradientSettings::default()).unwrap();
    assert_eq!(b.step_rule(), StepRule::Accelerated);
    assert!(matches!(
        b.update_bounds(&[0.0], &[1.0]),
        Err(SolverError::Unsupported { .. })
    ));
}

#[test]
fn warm_start_and_updates() {
    // Smooth: a warm start at the solution stops at the first check.
    let qp = condensed_like(30, 5);
    let mut b = SubgradientBackend::setup(&qp, SubgradientSettings::default()).unwrap();
    let cold = b.solve().unwrap();
    assert_eq!(cold.status, Status::Solved);
    let (z, y) = (b.solution().z.to_vec(), b.solution().y.to_vec());
    b.warm_start(&z, &y).unwrap();
    let warm = b.solve().unwrap();
    assert_eq!(warm.status, Status::Solved);
    assert!(
        warm.iterations <= 10 && warm.iterations < cold.iterations,
        "{} vs {}",
        warm.iterations,
        cold.iterations
    );
    // update_q then solve equals a fresh setup on the changed problem.
    let mut q2 = qp.q().to_vec();
    q2.iter_mut().for_each(|v| *v *= -0.5);
    b.update_q(&q2).unwrap();
    let upd = b.solve().unwrap();
    let mut qp2 = qp.clone();
    qp2.set_q(&q2).unwrap();
    let fresh = SubgradientBackend::setup(&qp2, SubgradientSettings::default())
        .unwrap()
        .solve_summary();
    assert_eq!((upd.status, fresh.status), (Status::Solved, Status::Solved));
    assert!(rel(upd.objective, fresh.objective) <= 1e-8);
    assert!(rel(upd.objective, clarabel_objective(&qp2)) <= 1e-8);
    // Nonsmooth primal–dual: warm started at Clarabel's solution it is solved at once.
    let qp = boxed_with_rows(20, 3, 7);
    let mut c = Backend::Clarabel
        .setup(
            &qp,
            &CommonSettings {
                tol: 1e-12,
                ..Default::default()
            },
        )
        .unwrap();
    c.solve().unwrap();
    let mut pd = SubgradientPdBackend::setup(&qp, SubgradientSettings::default()).unwrap();
    let cold = pd.solve().unwrap();
    pd.warm_start(c.solution().z, c.solution().y).unwrap();
    let warm = pd.solve().unwrap();
    assert_eq!(warm.status, Status::Solved);
    assert!(
        warm.iterations < cold.iterations,
        "{} vs {}",
        warm.iterations,
        cold.iterations
    );
}

/// One solve through the trait, for the fresh-setup comparison.
trait SolveSummaryOf {
    fn solve_summary(self) -> qp_backends::SolveSummary;
}

impl SolveSummaryOf for SubgradientBackend {
    fn solve_summary(mut self) -> qp_backends::SolveSummary {
        self.solve().unwrap()
    }
}

/// Every problem of the table is boxed: each of its 16 rows × 4 budgets has a bound.
const TABLE_BOUNDS: usize = (3 * 5 + 1) * 4;

#[test]
fn gap_table() {
    let budgets = [10usize, 100, 1000, 5000];
    let problems = [
        condensed_like(30, 4),
        load("qp_tiny"),
        boxed_with_rows(20, 3, 7),
    ];
    let mut md = String::new();
    md.push_str("True gap f_ρ(z) − p⋆ of the returned point (p⋆ from Clarabel at tol 1e-10) against the \
                 iteration budget, cold start, default constants; in parentheses the reported bound \
                 (gap_bound). `pd` is `subgradient-pd`; `accelerated` only applies to the smooth problem; \
                 a gap of order −1e-10 is below Clarabel's accuracy.\n\n");
    md.push_str("| problem | method / rule |");
    for k in budgets {
        md.push_str(&format!(" T = {k} |"));
    }
    md.push_str("\n|---|---|");
    for _ in budgets {
        md.push_str("---|");
    }
    md.push('\n');
    let (mut rows, mut table_bounds) = (0, 0);
    for qp in &problems {
        let pstar = clarabel_objective(qp);
        let smooth = qp.name().starts_with("condensed");
        let mut methods: Vec<(&str, StepRule, bool)> = vec![
            ("subgradient constant", StepRule::Constant, false),
            ("subgradient c/sqrt(t+1)", StepRule::DiminishingSqrt, false),
            ("subgradient polyak (f* = p*)", StepRule::Polyak, false),
            ("pd constant", StepRule::Constant, true),
            ("pd c/sqrt(t+1)", StepRule::DiminishingSqrt, true),
        ];
        if smooth {
            methods.push(("accelerated", StepRule::Accelerated, false));
        }
        for (label, rule, pd) in methods {
            md.push_str(&format!("| {} | {label} |", qp.name()));
            for k in budgets {
                let mut s = settings(rule, k);
                s.common.tol = 1e-300;
                s.polyak_target = Some(pstar);
                let (pen, sum, _, _) = if pd {
                    run_pd(qp, s)
                } else {
                    run_projected(qp, s)
                };
                let gap = pen - pstar;
                if let Some(b) = sum.gap_bound {
                    assert!(gap <= b + ref_slack(pstar), "{} {label} {k}", qp.name());
                    table_bounds += 1;
                }
                let bound = sum
                    .gap_bound
                    .map_or("none".to_string(), |b| format!("{b:.1e}"));
                md.push_str(&format!(" {gap:.1e} ({bound}) |"));
            }
            md.push('\n');
            rows += 1;
        }
    }
    println!("{md}");
    assert_eq!(rows, 3 * 5 + 1);
    assert_eq!(
        table_bounds, TABLE_BOUNDS,
        "gap bounds checked in the table"
    );
    let target = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
        .parent()
        .map(|p| p.join("subgradient_gap_table.md"));
    if let Some(path) = target {
        std::fs::write(&path, &md).unwrap();
        println!("written to {}", path.display());
    }
}
