//! What a closed-loop run writes: the statistics of its steps, the
//! `summary.json` document (`mpc-simulation/1`), `trajectory.csv`, and the
//! files of `--out DIR`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use serde::{Serialize, Serializer};

use super::closed_loop::Simulation;
use super::plots::{plot_inputs, plot_tracking};
use crate::error::BenchError;
use crate::files::{create_dir, write_json, write_text};
use crate::harness::metrics::{median, TimeStats};

/// The `format` string of a simulation summary.
pub const SIMULATION_FORMAT: &str = "mpc-simulation/1";

/// Median and maximum of the iteration counts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct IterationStats {
    /// Middle value (mean of the two middle ones for an even count).
    pub median: f64,
    /// Largest.
    pub max: usize,
}

/// The `summary.json` document (`mpc-simulation/1`).
#[derive(Debug, Clone, Serialize)]
pub struct SimulationSummary {
    /// Always `"mpc-simulation/1"`.
    pub format: &'static str,
    /// T.
    pub steps: usize,
    /// Backend name.
    pub backend: String,
    /// Formulation name.
    pub formulation: String,
    /// x_0..x_T.
    pub x: Vec<Vec<f64>>,
    /// u_0..u_{T−1}.
    pub u: Vec<Vec<f64>>,
    /// sqrt((1/T) Σ_{k=1}^{T} ‖e_k‖²).
    pub tracking_rms: f64,
    /// Largest violation of the hard bounds.
    pub max_violation: f64,
    /// Step times, written as {`median`, `p95`, `max`}.
    #[serde(serialize_with = "step_times")]
    pub solve_time_s: TimeStats,
    /// Iterations.
    pub iterations: IterationStats,
    /// Steps per status name.
    pub statuses: BTreeMap<String, usize>,
}

/// The `solve_time_s` object of the summary: {`median`, `p95`, `max`}.
fn step_times<S: Serializer>(t: &TimeStats, s: S) -> Result<S::Ok, S::Error> {
    #[derive(Serialize)]
    struct StepTimes {
        median: f64,
        p95: f64,
        max: f64,
    }
    StepTimes {
        median: t.median,
        p95: t.p95.unwrap_or(t.max),
        max: t.max,
    }
    .serialize(s)
}

impl Simulation {
    /// Statistics of the step times (the 95th percentile of any count;
    /// all zero for T = 0).
    pub fn time_stats(&self) -> TimeStats {
        TimeStats::with_p95_from(&self.step_time_s, 1).unwrap_or(TimeStats {
            median: 0.0,
            min: 0.0,
            max: 0.0,
            p95: Some(0.0),
            samples: 0,
        })
    }

    /// Statistics of the iteration counts.
    pub fn iteration_stats(&self) -> IterationStats {
        let it: Vec<f64> = self.iterations.iter().map(|&i| i as f64).collect();
        IterationStats {
            median: if it.is_empty() { 0.0 } else { median(&it) },
            max: self.iterations.iter().copied().max().unwrap_or(0),
        }
    }

    /// Steps per status name (only the names that occurred).
    pub fn status_counts(&self) -> BTreeMap<String, usize> {
        let mut counts = BTreeMap::new();
        for s in &self.statuses {
            *counts.entry(s.as_str().to_string()).or_insert(0) += 1;
        }
        counts
    }

    /// Steps per failure-policy outcome (`solved`, `budget_accepted`, `fallback`).
    pub fn outcome_counts(&self) -> BTreeMap<String, usize> {
        let mut counts = BTreeMap::new();
        for o in &self.outcomes {
            *counts.entry(o.as_str().to_string()).or_insert(0) += 1;
        }
        counts
    }

    /// The `summary.json` document.
    pub fn summary(&self) -> SimulationSummary {
        SimulationSummary {
            format: SIMULATION_FORMAT,
            steps: self.steps(),
            backend: self.backend.name().to_string(),
            formulation: self.formulation.name().to_string(),
            x: self.x.clone(),
            u: self.u.clone(),
            tracking_rms: self.tracking_rms,
            max_violation: self.max_violation,
            solve_time_s: self.time_stats(),
            iterations: self.iteration_stats(),
            statuses: self.status_counts(),
        }
    }

    /// `trajectory.csv` as text (see the module docs).
    pub fn trajectory_csv(&self) -> String {
        let (n, m) = (
            self.x[0].len(),
            self.u.first().map_or(self.u_bounds.0.len(), Vec::len),
        );
        let (p, q) = (self.y[0].len(), self.r[0].len());
        let mut s = String::from("k");
        let mut head = |name: &str, count: usize| {
            for i in 0..count {
                let _ = write!(s, ",{name}{i}");
            }
        };
        head("x", n);
        head("u", m);
        head("y", p);
        head("r", q);
        s.push_str(",status,solve_time_s\n");
        let join = |s: &mut String, v: &[f64]| {
            for x in v {
                let _ = write!(s, ",{x}");
            }
        };
        for k in 0..=self.steps() {
            let _ = write!(s, "{k}");
            join(&mut s, &self.x[k]);
            if k < self.steps() {
                join(&mut s, &self.u[k]);
            } else {
                s.push_str(&",".repeat(m));
            }
            join(&mut s, &self.y[k]);
            join(&mut s, &self.r[k]);
            if k < self.steps() {
                let _ = writeln!(s, ",{},{}", self.statuses[k], self.step_time_s[k]);
            } else {
                s.push_str(",,\n");
            }
        }
        s
    }

    /// Writes `trajectory.csv`, `summary.json` and (with `plots`) the two SVGs into `dir`.
    pub fn write(&self, dir: &Path, plots: bool) -> Result<(), BenchError> {
        create_dir(dir)?;
        write_text(&dir.join("trajectory.csv"), &self.trajectory_csv())?;
        write_json(&dir.join("summary.json"), &self.summary())?;
        if plots {
            plot_tracking(
                &[(self.backend.name().to_string(), self)],
                &dir.join("outputs.svg"),
                "closed loop",
                None,
            )?;
            plot_inputs(self, &dir.join("inputs.svg"))?;
        }
        Ok(())
    }
}
