//! The numbers the harness reports, as pure functions tested against hand
//! computations: order statistics of repeated timings, the optimality gap,
//! the shifted geometric mean, the growth exponent of time against the
//! horizon, and the Dolan–Moré performance profile.

use serde::Serialize;

/// The shift of [`shifted_geometric_mean`] used in the report, in seconds
/// (10 ms, the shift qpbenchmark applies to runtimes).
pub const TIME_SHIFT_S: f64 = 0.01;

/// Relative optimality gap accepted as a success (see [`success`]).
pub const SUCCESS_GAP: f64 = 1e-3;

/// Constraint violation accepted as a success for a budget-limited outcome
/// (see [`success`]).
pub const SUCCESS_VIOLATION: f64 = 1e-6;

/// Below this many samples [`TimeStats::of`] gives no 95th percentile (a
/// benchmark case repeats a handful of times: its p95 would be its maximum).
pub const P95_MIN_SAMPLES: usize = 20;

/// The median of `v` (the mean of the two middle values for an even count);
/// NaN when `v` is empty. NaN entries sort last ([`f64::total_cmp`]).
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    sorted_median(&s)
}

/// The nearest-rank percentile `pct` (0 < pct ≤ 100) of `v`: the ⌈pct/100 · k⌉-th
/// smallest of the k values; NaN when `v` is empty.
pub fn percentile(v: &[f64], pct: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    sorted_percentile(&s, pct)
}

fn sorted_median(s: &[f64]) -> f64 {
    match s.len() {
        0 => f64::NAN,
        k if k % 2 == 1 => s[k / 2],
        k => 0.5 * (s[k / 2 - 1] + s[k / 2]),
    }
}

fn sorted_percentile(s: &[f64], pct: f64) -> f64 {
    if s.is_empty() {
        return f64::NAN;
    }
    // Nearest rank: the smallest sample with at least pct % at or below it.
    let rank = ((pct / 100.0) * s.len() as f64).ceil() as usize;
    s[rank.clamp(1, s.len()) - 1]
}

/// Median, extremes and the 95th percentile of timings, in seconds: the
/// repeated solves of a benchmark case, the steps of a closed loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TimeStats {
    /// The median (mean of the two middle samples for an even count).
    pub median: f64,
    /// The smallest sample.
    pub min: f64,
    /// The largest sample.
    pub max: f64,
    /// The 95th percentile (nearest rank); `None` below the constructor's
    /// minimum count ([`P95_MIN_SAMPLES`] for [`TimeStats::of`]).
    pub p95: Option<f64>,
    /// Number of samples.
    pub samples: usize,
}

impl TimeStats {
    /// Statistics of `samples`, the 95th percentile from [`P95_MIN_SAMPLES`]
    /// samples on; `None` when there are none or one is not finite.
    pub fn of(samples: &[f64]) -> Option<TimeStats> {
        Self::with_p95_from(samples, P95_MIN_SAMPLES)
    }

    /// Statistics of `samples`, the 95th percentile from `p95_min` samples
    /// on (1: always); `None` when there are none or one is not finite.
    pub fn with_p95_from(samples: &[f64], p95_min: usize) -> Option<TimeStats> {
        if samples.is_empty() || samples.iter().any(|t| !t.is_finite()) {
            return None;
        }
        let mut v = samples.to_vec();
        v.sort_by(f64::total_cmp);
        let k = v.len();
        Some(TimeStats {
            median: sorted_median(&v),
            min: v[0],
            max: v[k - 1],
            p95: (k >= p95_min).then(|| sorted_percentile(&v, 95.0)),
            samples: k,
        })
    }
}

/// The optimality gap of `value` against `reference`:
/// |value − reference| / max(1, |reference|) (relative for large values,
/// absolute below 1); `None` when either is missing or not finite.
pub fn gap(value: Option<f64>, reference: Option<f64>) -> Option<f64> {
    match (value, reference) {
        (Some(v), Some(r)) if v.is_finite() && r.is_finite() => {
            Some((v - r).abs() / r.abs().max(1.0))
        }
        _ => None,
    }
}

/// The success rule of the summary.
///
/// * When the reference is infeasible (`reference_has_solution == false`),
///   success is reporting the same status (`same_status`).
/// * `solved` / `solved_inaccurate`: success when the gap, if a reference
///   value exists, is at most [`SUCCESS_GAP`].
/// * `max_iterations` / `time_limit` (the fixed-budget subgradient methods
///   end there by design): success when the returned iterate has a gap of at
///   most [`SUCCESS_GAP`] **and** a constraint violation of at most
///   [`SUCCESS_VIOLATION`].
/// * Anything else fails.
pub fn success(
    status: qp_backends::Status,
    same_status: bool,
    reference_has_solution: bool,
    gap: Option<f64>,
    violation: Option<f64>,
) -> bool {
    use qp_backends::Status::*;
    if !reference_has_solution {
        return same_status;
    }
    let gap_ok = gap.is_none_or(|g| g <= SUCCESS_GAP);
    match status {
        Solved | SolvedInaccurate => gap_ok,
        MaxIterations | TimeLimit => {
            gap.is_some_and(|g| g <= SUCCESS_GAP)
                && violation.is_some_and(|v| v <= SUCCESS_VIOLATION)
        }
        PrimalInfeasible | DualInfeasible | NumericalError => false,
    }
}

/// The shifted geometric mean exp(mean(ln(tᵢ + s))) − s of positive values
/// (Mittelmann's and qpbenchmark's summary of runtimes); `None` for an
/// empty list, a non-finite or negative value, or a non-positive shift.
pub fn shifted_geometric_mean(values: &[f64], shift: f64) -> Option<f64> {
    if values.is_empty()
        || shift.is_nan()
        || shift <= 0.0
        || values.iter().any(|v| !v.is_finite() || *v < 0.0)
    {
        return None;
    }
    let mean_log = values.iter().map(|v| (v + shift).ln()).sum::<f64>() / values.len() as f64;
    Some(mean_log.exp() - shift)
}

/// A power law t ≈ c·N^p fitted by least squares on (ln N, ln t).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PowerFit {
    /// The exponent p (slope on the log–log scale).
    pub exponent: f64,
    /// The factor c.
    pub factor: f64,
    /// Coefficient of determination of the log–log fit (1 for points on a line).
    pub r_squared: f64,
    /// Number of points.
    pub points: usize,
}

/// Fits t ≈ c·N^p to the points (N, t) by least squares on ln t against
/// ln N; `None` with fewer than two points, a non-positive or non-finite
/// coordinate, or all N equal.
pub fn fit_power_law(points: &[(f64, f64)]) -> Option<PowerFit> {
    if points.len() < 2
        || points
            .iter()
            .any(|&(x, y)| !(x > 0.0 && y > 0.0 && x.is_finite() && y.is_finite()))
    {
        return None;
    }
    let k = points.len() as f64;
    let lx: Vec<f64> = points.iter().map(|p| p.0.ln()).collect();
    let ly: Vec<f64> = points.iter().map(|p| p.1.ln()).collect();
    let mx = lx.iter().sum::<f64>() / k;
    let my = ly.iter().sum::<f64>() / k;
    let sxx: f64 = lx.iter().map(|x| (x - mx) * (x - mx)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let sxy: f64 = lx.iter().zip(&ly).map(|(x, y)| (x - mx) * (y - my)).sum();
    let syy: f64 = ly.iter().map(|y| (y - my) * (y - my)).sum();
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let r_squared = if syy > 0.0 {
        (sxy * sxy) / (sxx * syy)
    } else {
        1.0
    };
    Some(PowerFit {
        exponent: slope,
        factor: intercept.exp(),
        r_squared,
        points: points.len(),
    })
}

/// What one solver did on one instance of a performance-profile table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ProfileEntry {
    /// It did not run the instance (a warm-start case of a backend without
    /// warm start, a backend left out of a suite): the instance is not in
    /// this solver's denominator.
    NotRun,
    /// It ran the instance and did not succeed.
    Failed,
    /// It succeeded, in this many seconds.
    Solved(f64),
}

/// Performance ratios r_{p,s} = t_{p,s} / min t_{p,·} of a table
/// (`table[p][s]`, instance p, solver s), the minimum over the solvers that
/// solved p: `None` where s did not run p, +∞ where it failed (and for every
/// solver of an instance no one solved).
pub fn performance_ratios(table: &[Vec<ProfileEntry>]) -> Vec<Vec<Option<f64>>> {
    table
        .iter()
        .map(|row| {
            let best = row
                .iter()
                .filter_map(|e| match e {
                    ProfileEntry::Solved(t) if t.is_finite() && *t >= 0.0 => Some(*t),
                    _ => None,
                })
                .fold(f64::INFINITY, f64::min);
            row.iter()
                .map(|e| match e {
                    ProfileEntry::NotRun => None,
                    ProfileEntry::Solved(t) if t.is_finite() && best.is_finite() => {
                        Some(if best > 0.0 {
                            t / best
                        } else if *t == 0.0 {
                            1.0
                        } else {
                            f64::INFINITY
                        })
                    }
                    _ => Some(f64::INFINITY),
                })
                .collect()
        })
        .collect()
}

/// The Dolan–Moré performance profile with per-solver denominators: for
/// each solver s and each τ in `taus`, the fraction of **the instances s
/// ran** with r_{p,s} ≤ τ (`profile[s][j]` at `taus[j]`; 0 for a solver
/// that ran none). An instance s did not run counts neither for nor against
/// it, so the plateau of s (τ at or above every finite ratio) is its
/// success rate over the instances it ran. `solvers` is the number of
/// columns of `table`.
pub fn performance_profile(
    table: &[Vec<ProfileEntry>],
    solvers: usize,
    taus: &[f64],
) -> Vec<Vec<f64>> {
    let ratios = performance_ratios(table);
    (0..solvers)
        .map(|s| {
            let ran: Vec<f64> = ratios
                .iter()
                .filter_map(|row| row.get(s).copied().flatten())
                .collect();
            let denominator = ran.len().max(1) as f64;
            taus.iter()
                .map(|&tau| ran.iter().filter(|r| **r <= tau).count() as f64 / denominator)
                .collect()
        })
        .collect()
}

/// The number of instances each solver ran (the denominators of
/// [`performance_profile`]).
pub fn instances_run(table: &[Vec<ProfileEntry>], solvers: usize) -> Vec<usize> {
    (0..solvers)
        .map(|s| {
            table
                .iter()
                .filter(|row| row.get(s).is_some_and(|e| *e != ProfileEntry::NotRun))
                .count()
        })
        .collect()
}

/// The largest finite performance ratio (1 when there is none): where a
/// profile stops changing.
pub fn max_finite_ratio(table: &[Vec<ProfileEntry>]) -> f64 {
    performance_ratios(table)
        .iter()
        .flatten()
        .flatten()
        .copied()
        .filter(|r| r.is_finite())
        .fold(1.0, f64::max)
}
