//! The SVG plots of a report (plotters): the performance profile, the solve
//! time against the horizon, and the gap of every case per backend.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use plotters::prelude::*;
use qp_backends::Backend;

use super::metrics::{self, ProfileEntry};
use super::report::{instance_key, scaling_fits};
use super::run::RunResults;
use crate::error::BenchError;

fn err(path: &Path, e: impl std::fmt::Display) -> BenchError {
    BenchError::Input(format!("{}: cannot draw the plot: {e}", path.display()))
}

/// The table of the performance profile: one row per instance (a case
/// without its backend), one column per backend: the median solve time of a
/// success (the summary's rule, [`crate::harness::run::Measurement::success`]),
/// a failure, or not run (no measurement of that backend for that instance:
/// e.g. a warm-start case of a backend without warm start).
pub fn profile_table(results: &RunResults) -> (Vec<Backend>, Vec<Vec<ProfileEntry>>) {
    let backends: Vec<Backend> = results
        .measurements
        .iter()
        .map(|m| m.backend)
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let mut rows: BTreeMap<String, Vec<ProfileEntry>> = BTreeMap::new();
    for m in &results.measurements {
        let row = rows
            .entry(instance_key(m))
            .or_insert_with(|| vec![ProfileEntry::NotRun; backends.len()]);
        if let Some(j) = backends.iter().position(|b| *b == m.backend) {
            row[j] = match (m.success, m.solve_time) {
                (true, Some(t)) => ProfileEntry::Solved(t.median),
                _ => ProfileEntry::Failed,
            };
        }
    }
    (backends, rows.into_values().collect())
}

/// Writes `performance_profile.svg`, `time_vs_n.svg` (when the run has a
/// scaling family) and `gap_per_backend.svg` into `dir`; returns the files written.
pub fn write_all(results: &RunResults, dir: &Path) -> Result<Vec<String>, BenchError> {
    let mut files = Vec::new();
    let p = dir.join("performance_profile.svg");
    performance_profile(results, &p)?;
    files.push("performance_profile.svg".to_string());
    let p = dir.join("time_vs_n.svg");
    if time_vs_n(results, &p)? {
        files.push("time_vs_n.svg".to_string());
    }
    let p = dir.join("gap_per_backend.svg");
    gap_per_backend(results, &p)?;
    files.push("gap_per_backend.svg".to_string());
    Ok(files)
}

fn performance_profile(results: &RunResults, path: &Path) -> Result<(), BenchError> {
    let (backends, table) = profile_table(results);
    let tau_max = (metrics::max_finite_ratio(&table) * 1.5).max(2.0);
    let taus: Vec<f64> = (0..=300).map(|i| tau_max.powf(i as f64 / 300.0)).collect();
    let profile = metrics::performance_profile(&table, backends.len(), &taus);
    let ran = metrics::instances_run(&table, backends.len());
    let root = SVGBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "Performance profile: each backend over the instances it ran (of {}); successes as in the summary",
                table.len()
            ),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d((1.0..tau_max).log_scale(), 0.0..1.02)
        .map_err(|e| err(path, e))?;
    chart
        .configure_mesh()
        .x_desc("τ (time ratio to the best backend)")
        .y_desc("fraction of the instances the backend ran")
        .draw()
        .map_err(|e| err(path, e))?;
    for (s, b) in backends.iter().enumerate() {
        let color = Palette99::pick(s).to_rgba();
        chart
            .draw_series(LineSeries::new(
                taus.iter().zip(&profile[s]).map(|(t, r)| (*t, *r)),
                color.stroke_width(2),
            ))
            .map_err(|e| err(path, e))?
            .label(format!("{} ({} instances)", b.name(), ran[s]))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))
}

fn time_vs_n(results: &RunResults, path: &Path) -> Result<bool, BenchError> {
    let fits = scaling_fits(results);
    if fits.is_empty() {
        return Ok(false);
    }
    let all: Vec<(usize, f64)> = fits.iter().flat_map(|f| f.points.iter().copied()).collect();
    let (nmin, nmax) = all
        .iter()
        .fold((usize::MAX, 0), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (tmin, tmax) = all.iter().fold((f64::INFINITY, 0.0f64), |(a, b), p| {
        (a.min(p.1), b.max(p.1))
    });
    if !(tmin > 0.0 && tmax.is_finite()) {
        return Ok(false);
    }
    let root = SVGBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("Solve time against the horizon ({})", fits[0].family),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(
            ((nmin as f64 * 0.9)..(nmax as f64 * 1.1)).log_scale(),
            ((tmin * 0.7)..(tmax * 1.5)).log_scale(),
        )
        .map_err(|e| err(path, e))?;
    chart
        .configure_mesh()
        .x_desc("horizon N")
        .y_desc("median solve time (s)")
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .draw()
        .map_err(|e| err(path, e))?;
    for (i, f) in fits.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let pts: Vec<(f64, f64)> = f.points.iter().map(|&(n, t)| (n as f64, t)).collect();
        let label = format!(
            "{} {} (p = {})",
            f.backend,
            f.formulation,
            f.fit.map_or("-".into(), |x| format!("{:.2}", x.exponent))
        );
        chart
            .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))
            .map_err(|e| err(path, e))?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
        chart
            .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, color.filled())))
            .map_err(|e| err(path, e))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(path, e))?;
    root.present().map_err(|e| err(path, e))?;
    Ok(true)
}

fn gap_per_backend(results: &RunResults, path: &Path) -> Result<(), BenchError> {
    const FLOOR: f64 = 1e-16;
    let backends: Vec<Backend> = results
        .measurements
        .iter()
        .map(|m| m.backend)
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let gmax = results
        .measurements
        .iter()
        .filter_map(|m| m.gap)
        .fold(1.0f64, f64::max);
    let root = SVGBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(path, e))?;
    let nb = backends.len().max(1) as f64;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Optimality gap |value − ref| / max(1, |ref|) of every case (floor 1e-16)",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5..(nb - 0.5), (FLOOR * 0.5..gmax * 3.0).log_scale())
        .map_err(|e| err(path, e))?;
    let names: Vec<String> = backends.iter().map(|b| b.name().to_string()).collect();
    chart
        .configure_mesh()
        .x_labels(backends.len().max(1))
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                names.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .y_desc("gap")
        .draw()
        .map_err(|e| err(path, e))?;
    for (i, b) in backends.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let ms: Vec<_> = results
            .measurements
            .iter()
            .filter(|m| m.backend == *b)
            .filter_map(|m| m.gap.map(|g| (g, m.success)))
            .collect();
        let k = ms.len().max(1) as f64;
        chart
            .draw_series(ms.iter().enumerate().map(|(j, (g, ok))| {
                // Spread the points of one backend across its column.
                let x = i as f64 - 0.3 + 0.6 * (j as f64 + 0.5) / k;
                let style = if *ok {
                    color.filled()
                } else {
                    color.stroke_width(1)
                };
                Circle::new((x, g.max(FLOOR)), 3, style)
            }))
            .map_err(|e| err(path, e))?;
    }
    root.present().map_err(|e| err(path, e))
}
