//! The SVG plots of closed-loop runs: the tracked signal against the
//! reference (one run, or a scenario's overlay) and the inputs against
//! their bounds.

use std::path::Path;

use mpc_qp::Tracking;

use super::closed_loop::Simulation;
use crate::error::BenchError;

fn plot_error(path: &Path, e: impl std::fmt::Display) -> BenchError {
    BenchError::Io {
        path: path.display().to_string(),
        source: std::io::Error::other(e.to_string()),
    }
}

fn finite_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = 0.05 * (hi - lo).max(1e-9);
    (lo - pad, hi + pad)
}

/// Plots the tracked signal of each run (outputs for output tracking,
/// states otherwise) against the reference of the first run: one SVG, one
/// line per run and component, the reference dashed. `components` selects
/// which components to draw (all when `None`).
pub fn plot_tracking(
    runs: &[(String, &Simulation)],
    path: &Path,
    title: &str,
    components: Option<&[usize]>,
) -> Result<(), BenchError> {
    use plotters::prelude::*;
    let Some((_, first)) = runs.first() else {
        return Ok(());
    };
    let steps = first.steps();
    let (t0, t1) = (0.0, first.time(steps.max(1)));
    let all: Vec<usize> = (0..first.r[0].len()).collect();
    let comps: Vec<usize> = components
        .unwrap_or(&all)
        .iter()
        .copied()
        .filter(|&i| i < first.r[0].len() && i < first.tracked(0).len())
        .collect();
    let comps = &comps;
    let values = runs
        .iter()
        .flat_map(|(_, s)| {
            (0..=s.steps()).flat_map(move |k| comps.iter().map(move |&i| s.tracked(k)[i]))
        })
        .chain(
            first
                .r
                .iter()
                .flat_map(|r| comps.iter().map(move |&i| r[i])),
        );
    let (y0, y1) = finite_range(values);
    let what = match first.track {
        Tracking::State => "x",
        Tracking::Output => "y",
    };
    let root = SVGBackend::new(path, (960, 540)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1, y0..y1)
        .map_err(|e| plot_error(path, e))?;
    chart
        .configure_mesh()
        .x_desc(if first.sample_time.is_some() {
            "t [s]"
        } else {
            "k"
        })
        .y_desc(what)
        .draw()
        .map_err(|e| plot_error(path, e))?;
    for &i in comps {
        let pts: Vec<(f64, f64)> = (0..=steps)
            .map(|k| (first.time(k), first.r[k][i]))
            .collect();
        chart
            .draw_series(DashedLineSeries::new(pts, 6, 4, BLACK.stroke_width(2)))
            .map_err(|e| plot_error(path, e))?
            .label(format!("r{i}"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    }
    let mut color = 0;
    for (name, sim) in runs {
        for &i in comps {
            let c = Palette99::pick(color).to_rgba();
            color += 1;
            let pts: Vec<(f64, f64)> = (0..=sim.steps())
                .map(|k| (sim.time(k), sim.tracked(k)[i]))
                .collect();
            let label = if comps.len() == 1 {
                name.clone()
            } else {
                format!("{name} {what}{i}")
            };
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                .map_err(|e| plot_error(path, e))?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(|e| plot_error(path, e))?;
    root.present().map_err(|e| plot_error(path, e))?;
    Ok(())
}

/// Plots the inputs of a run against their (finite) bounds.
pub fn plot_inputs(sim: &Simulation, path: &Path) -> Result<(), BenchError> {
    use plotters::prelude::*;
    let steps = sim.steps();
    let (lo, hi) = &sim.u_bounds;
    let (t0, t1) = (0.0, sim.time(steps.max(1)));
    let values = sim
        .u
        .iter()
        .flatten()
        .copied()
        .chain(lo.iter().copied())
        .chain(hi.iter().copied());
    let (y0, y1) = finite_range(values);
    let root = SVGBackend::new(path, (960, 400)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(format!("inputs ({})", sim.backend), ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(t0..t1, y0..y1)
        .map_err(|e| plot_error(path, e))?;
    chart
        .configure_mesh()
        .x_desc(if sim.sample_time.is_some() {
            "t [s]"
        } else {
            "k"
        })
        .y_desc("u")
        .draw()
        .map_err(|e| plot_error(path, e))?;
    for i in 0..lo.len() {
        let c = Palette99::pick(i).to_rgba();
        // Zero-order hold: u_k holds on [t_k, t_{k+1}).
        let mut pts = Vec::with_capacity(2 * steps);
        for k in 0..steps {
            pts.push((sim.time(k), sim.u[k][i]));
            pts.push((sim.time(k + 1), sim.u[k][i]));
        }
        chart
            .draw_series(LineSeries::new(pts, c.stroke_width(2)))
            .map_err(|e| plot_error(path, e))?
            .label(format!("u{i}"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
        for b in [lo[i], hi[i]] {
            if b.is_finite() {
                chart
                    .draw_series(DashedLineSeries::new(
                        vec![(t0, b), (t1, b)],
                        6,
                        4,
                        c.stroke_width(1),
                    ))
                    .map_err(|e| plot_error(path, e))?;
            }
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| plot_error(path, e))?;
    root.present().map_err(|e| plot_error(path, e))?;
    Ok(())
}
