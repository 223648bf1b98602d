//! The true optimality gap of the subgradient backends against the number
//! of iterations, for each step rule, on three MPC samples (condensed
//! formulation), next to the certificate each solve reports. Writes the
//! table to `target/subgradient_mpc_gap_table.md` (pasted into the
//! `qp_backends::backends::subgradient` docs) and checks, on every entry,
//! that the true gap never exceeds the reported bound.
//!
//! True gap: J(u) − J*, with J the cost of formats.md at the returned inputs
//! and J* the sample's trusted reference. The penalized objective the bound
//! speaks of is f_ρ(z) ≥ J(u), so J(u) − J* ≤ f_ρ(z) − f_ρ* ≤ bound.

use std::fmt::Write as _;
use std::path::Path;

use mpc_engine::mpc_qp::{build, Formulation, MpcFormulation, MpcProblem};
use mpc_engine::qp_backends::backends::subgradient::{
    StepRule, SubgradientBackend, SubgradientPdBackend, SubgradientSettings,
};
use mpc_engine::qp_backends::{CommonSettings, QpSolver};
use serde_json::Value;

fn sample(name: &str) -> (MpcProblem, f64) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/problems");
    let text = std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap();
    let reference: Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join(format!("{name}.ref.json"))).unwrap(),
    )
    .unwrap();
    (
        MpcProblem::from_json_str(&text).unwrap(),
        reference["cost"].as_f64().unwrap(),
    )
}

/// How many (problem, rule, budget) runs carry a certificate to check: all
/// 3 × 5 × 4 (each problem bounds every input, so the box V is bounded).
const BOUNDS_CHECKED: usize = 3 * 5 * 4;

#[test]
fn gap_against_iterations_for_each_step_rule() {
    let problems = [
        "uav_state_tracking",
        "oscillating_masses_N15",
        "formats_example",
    ];
    let budgets = [10usize, 100, 1000, 10_000];
    let rules: [(&str, bool, StepRule); 5] = [
        ("subgradient, constant", false, StepRule::Constant),
        ("subgradient, c/sqrt(t+1)", false, StepRule::DiminishingSqrt),
        ("subgradient, Polyak (f* = J*)", false, StepRule::Polyak),
        ("subgradient-pd, constant", true, StepRule::Constant),
        (
            "subgradient-pd, c/sqrt(t+1)",
            true,
            StepRule::DiminishingSqrt,
        ),
    ];
    let mut md = String::from(
        "| problem | method, step rule | T = 10 | T = 100 | T = 1000 | T = 10000 |\n| --- | --- | --- | --- | --- | --- |\n",
    );
    let mut bounds_checked = 0;
    for name in problems {
        let (problem, j_star) = sample(name);
        let formulated = build(&problem, Formulation::Condensed).unwrap();
        for (label, pd, rule) in rules {
            let mut line = format!("| {name} | {label} |");
            let mut gaps = Vec::new();
            for &t in &budgets {
                let settings = SubgradientSettings {
                    common: CommonSettings {
                        max_iter: Some(t),
                        tol: 1e-12,
                        ..CommonSettings::default()
                    },
                    step_rule: rule,
                    polyak_target: (rule == StepRule::Polyak).then_some(j_star),
                    ..SubgradientSettings::default()
                };
                let qp = formulated.qp();
                let mut solver: Box<dyn QpSolver> = if pd {
                    Box::new(SubgradientPdBackend::setup(qp, settings).unwrap())
                } else {
                    Box::new(SubgradientBackend::setup(qp, settings).unwrap())
                };
                let summary = solver.solve().unwrap();
                let u = formulated.inputs(solver.solution().z).unwrap();
                let gap = (problem.cost(&u) - j_star) / j_star.abs().max(1.0);
                if let Some(bound) = summary.gap_bound {
                    let abs_gap = problem.cost(&u) - j_star;
                    // 1e-9 relative: the reference's own accuracy.
                    assert!(
                        abs_gap <= bound + 1e-9 * j_star.abs().max(1.0),
                        "{name} {label} T={t}: gap {abs_gap} above the bound {bound}"
                    );
                    bounds_checked += 1;
                }
                let bound = summary.gap_bound.map_or("none".to_string(), |b| {
                    format!("{:.1e}", b / j_star.abs().max(1.0))
                });
                let _ = write!(line, " {gap:.1e} ({bound}) |");
                gaps.push(gap.abs());
            }
            md.push_str(&line);
            md.push('\n');
            // The rules `Auto` picks (√ for the projected method, constant for
            // the primal–dual one) end within 1e-2 relative at T = 10 000.
            let default_rule = if pd {
                StepRule::Constant
            } else {
                StepRule::DiminishingSqrt
            };
            if rule == default_rule {
                assert!(gaps[3] <= 1e-2, "{name} {label}: {gaps:?}");
            }
        }
    }
    // the certificate exists where the box V is bounded: count the checks so
    // that a change of which problems have one cannot silently skip them
    assert_eq!(bounds_checked, BOUNDS_CHECKED, "certificates checked");
    md.push_str("\nEntries: relative gap (J(u) − J*)/max(1, |J*|) of the returned best iterate, and in parentheses the reported certificate on the same scale (`none` when the box V is unbounded). A negative gap is a best iterate slightly outside the penalized constraints.\n");
    let out = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/subgradient_mpc_gap_table.md");
    let _ = std::fs::create_dir_all(out.parent().unwrap());
    std::fs::write(&out, &md).unwrap();
    println!("{md}");
}
