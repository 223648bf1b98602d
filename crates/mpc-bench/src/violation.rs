//! The violation of an MPC problem's hard bounds by a trajectory: one measure
//! for the harness (a plan, its states rolled out) and for the closed loop
//! (the states and outputs the plant produced).
//!
//! For inputs u_0..u_{T−1}, states x_0..x_T and outputs y_0..y_T it is the
//! largest max(lo − v, v − hi, 0) over
//! * u_k against `u_min`, `u_max` and u_k − u_{k−1} against `du_min`,
//!   `du_max` (u_{−1} = the problem's `u_prev`), k = 0..T−1;
//! * x_k against `x_min`, `x_max` and y_k against `y_min`, `y_max`,
//!   k = 1..T (x_0 is given, not chosen).
//!
//! Soft state or output bounds (`constraints.soft`) are not hard and not
//! counted; neither are outputs when there are none (no C). An absent bound
//! (±∞) is never violated; NaN entries count as no violation (the harness
//! reports non-finite points apart).

use mpc_qp::MpcProblem;
use nalgebra::DVector;

fn bound_violation(v: &[f64], lo: &Option<DVector<f64>>, hi: &Option<DVector<f64>>) -> f64 {
    let mut worst: f64 = 0.0;
    for (i, &vi) in v.iter().enumerate() {
        if let Some(lo) = lo {
            worst = worst.max(lo[i] - vi);
        }
        if let Some(hi) = hi {
            worst = worst.max(vi - hi[i]);
        }
    }
    worst
}

/// The largest violation of the hard bounds of `pb` along the trajectory
/// (`x`: x_0..x_T, `u`: u_0..u_{T−1}, `y`: y_0..y_T, each y_k empty when
/// there are no outputs; see the module docs).
pub fn hard_bound_violation(
    pb: &MpcProblem,
    x: &[Vec<f64>],
    u: &[Vec<f64>],
    y: &[Vec<f64>],
) -> f64 {
    let c = &pb.constraints;
    let mut worst: f64 = 0.0;
    let mut prev = pb.u_prev.as_slice().to_vec();
    let mut du = vec![0.0; prev.len()];
    for uk in u {
        worst = worst.max(bound_violation(uk, &c.u_min, &c.u_max));
        for ((d, a), b) in du.iter_mut().zip(uk).zip(&prev) {
            *d = a - b;
        }
        worst = worst.max(bound_violation(&du, &c.du_min, &c.du_max));
        prev.clone_from(uk);
    }
    for k in 1..x.len() {
        if c.soft_x.is_none() {
            worst = worst.max(bound_violation(&x[k], &c.x_min, &c.x_max));
        }
        if c.soft_y.is_none() {
            if let Some(yk) = y.get(k).filter(|yk| !yk.is_empty()) {
                worst = worst.max(bound_violation(yk, &c.y_min, &c.y_max));
            }
        }
    }
    worst
}

/// The largest violation of the hard bounds of `pb` by the plan `u` with its
/// states rolled out exactly from x₀ through the problem's model, and the
/// outputs y_k = C x_k + D u_k (k < N), y_N = C x_N.
pub fn plan_violation(pb: &MpcProblem, u: &[DVector<f64>]) -> f64 {
    let x = pb.rollout(u);
    let nh = u.len();
    let has_y_bounds =
        pb.model.c.is_some() && (pb.constraints.y_min.is_some() || pb.constraints.y_max.is_some());
    let y: Vec<Vec<f64>> = (0..x.len())
        .map(|k| {
            if !has_y_bounds {
                Vec::new()
            } else if k < nh {
                pb.output(&x[k], Some(&u[k])).as_slice().to_vec()
            } else {
                pb.output(&x[k], None).as_slice().to_vec()
            }
        })
        .collect();
    let rows =
        |v: &[DVector<f64>]| -> Vec<Vec<f64>> { v.iter().map(|r| r.as_slice().to_vec()).collect() };
    hard_bound_violation(pb, &rows(&x), &rows(u), &y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn problem(extra: serde_json::Value) -> MpcProblem {
        let mut doc = json!({
            "format": "mpc-problem/1",
            "name": "di",
            "model": {"A": [[1, 0.1], [0, 1]], "B": [[0.005], [0.1]], "C": [[1, 0]]},
            "horizon": 2,
            "cost": {"Q": {"diag": [1, 0.1]}, "R": [[0.1]]},
            "constraints": {"u_min": [-1], "u_max": [1], "du_min": [-0.5], "du_max": [0.5],
                            "x_min": [null, -0.2], "x_max": [null, 0.2], "y_max": [0.9]},
            "x0": [1, 0],
            "u_prev": [0.25]
        });
        if let Some(s) = extra.get("soft") {
            doc["constraints"]["soft"] = s.clone();
        }
        MpcProblem::from_json(&doc).unwrap()
    }

    #[test]
    fn each_bound_counts_by_hand() {
        let pb = problem(json!({}));
        let x0 = vec![1.0, 0.0];
        // u: 1.5 exceeds u_max by 0.5; Δu = 1.5 − 0.25 exceeds du_max by 0.75
        let v = hard_bound_violation(&pb, std::slice::from_ref(&x0), &[vec![1.5]], &[vec![]]);
        assert!((v - 0.75).abs() < 1e-15, "{v}");
        // x_1 velocity −0.5 below −0.2 by 0.3; y_1 = 1.2 above 0.9 by 0.3 (within 1e-15)
        let x = [x0, vec![1.2, -0.5]];
        let v = hard_bound_violation(&pb, &x, &[vec![0.25]], &[vec![1.0], vec![1.2]]);
        assert!((v - 0.3).abs() < 1e-12, "{v}");
        // x_0 is not chosen: its violation does not count
        let x = [vec![5.0, 5.0], vec![0.0, 0.0]];
        assert_eq!(
            hard_bound_violation(&pb, &x, &[vec![0.25]], &[vec![], vec![]]),
            0.0
        );
    }

    #[test]
    fn soft_bounds_are_not_counted() {
        let pb = problem(json!({"soft": {"x": {"l1": 10}, "y": {"l1": 10}}}));
        let x = [vec![1.0, 0.0], vec![3.0, -3.0]];
        let v = hard_bound_violation(&pb, &x, &[vec![0.25]], &[vec![1.0], vec![3.0]]);
        assert_eq!(v, 0.0);
    }

    #[test]
    fn a_plan_is_measured_on_its_rollout() {
        let pb = problem(json!({}));
        let u = vec![
            DVector::from_element(1, 0.75),
            DVector::from_element(1, -1.25),
        ];
        let x = pb.rollout(&u);
        let rows: Vec<Vec<f64>> = x.iter().map(|r| r.as_slice().to_vec()).collect();
        let y: Vec<Vec<f64>> = x.iter().map(|r| vec![r[0]]).collect();
        let by_hand = hard_bound_violation(&pb, &rows, &[vec![0.75], vec![-1.25]], &y);
        // Δu_1 = −2 violates du_min by 1.5; u_1 violates u_min by 0.25
        assert!((by_hand - 1.5).abs() < 1e-15, "{by_hand}");
        assert_eq!(plan_violation(&pb, &u), by_hand);
    }
}
