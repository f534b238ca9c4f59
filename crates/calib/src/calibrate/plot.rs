//! The calibration plot (PNG, plotters bitmap backend): measured and fitted force against
//! time from contact, one panel per curve, with the residuals (fitted - measured) below.
//!
//! Text needs a font: the system's DejaVu Sans is used when present; without it the plot is
//! drawn without labels.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::calibrate::Calibration;
use crate::error::{Result, invalid};

fn span(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let pad = 0.05 * (hi - lo).max(1e-9);
    (lo - pad, hi + pad)
}

/// Writes the plot of `cal` to `path` (800 x 600 per curve), atomically (temporary name in
/// the same directory, then rename).
pub fn write_plot(cal: &Calibration, path: &Path) -> Result<()> {
    crate::files::write_atomic_with(path, ".png", |tmp| draw_into(cal, tmp))
}

fn draw_into(cal: &Calibration, tmp: &Path) -> Result<()> {
    let n = cal.curves.len().max(1) as u32;
    surrogate::report::render_png(tmp, (800, 600 * n), |root| draw(cal, root, n))
        .map_err(|e| invalid("plot", tmp.display(), e))
}

fn draw(
    cal: &Calibration,
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    n: u32,
) -> std::result::Result<(), String> {
    let labels = surrogate::report::font_available();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let panels = root.split_evenly((n as usize, 1));
    for (c, panel) in cal.curves.iter().zip(panels) {
        let (top, bottom) = panel.split_vertically(420);
        let t_max = c.time_s.last().copied().unwrap_or(1.0);
        let (f_lo, f_hi) = span(c.measured_nn.iter().chain(&c.fitted_nn).copied());
        let resid: Vec<f64> = c
            .measured_nn
            .iter()
            .zip(&c.fitted_nn)
            .map(|(m, f)| f - m)
            .collect();
        let (r_lo, r_hi) = span(resid.iter().copied().chain([0.0]));
        let mut b = ChartBuilder::on(&top);
        b.margin(15);
        if labels {
            b.caption(
                format!(
                    "{} ({}): relative RMS error {:.2} %",
                    cal.experiment,
                    c.indenter.name(),
                    100.0 * c.relative_error
                ),
                ("sans-serif", 20),
            )
            .x_label_area_size(30)
            .y_label_area_size(60);
        }
        let mut chart = b
            .build_cartesian_2d(0f64..t_max, f_lo..f_hi)
            .map_err(|e| e.to_string())?;
        if labels {
            chart
                .configure_mesh()
                .y_desc("force (nN)")
                .draw()
                .map_err(|e| e.to_string())?;
        }
        chart
            .draw_series(
                c.time_s
                    .iter()
                    .zip(&c.measured_nn)
                    .map(|(&t, &f)| Circle::new((t, f), 2, RGBColor(120, 120, 120).filled())),
            )
            .map_err(|e| e.to_string())?;
        if !c.fitted_nn.is_empty() {
            chart
                .draw_series(LineSeries::new(
                    c.time_s.iter().copied().zip(c.fitted_nn.iter().copied()),
                    RED.stroke_width(2),
                ))
                .map_err(|e| e.to_string())?;
        }
        let mut b = ChartBuilder::on(&bottom);
        b.margin(15);
        if labels {
            b.x_label_area_size(35).y_label_area_size(60);
        }
        let mut chart = b
            .build_cartesian_2d(0f64..t_max, r_lo..r_hi)
            .map_err(|e| e.to_string())?;
        if labels {
            chart
                .configure_mesh()
                .x_desc("time from contact (s)")
                .y_desc("residual (nN)")
                .draw()
                .map_err(|e| e.to_string())?;
        }
        chart
            .draw_series(LineSeries::new(vec![(0.0, 0.0), (t_max, 0.0)], BLACK))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(
                c.time_s
                    .iter()
                    .zip(&resid)
                    .map(|(&t, &r)| Circle::new((t, r), 2, BLUE.filled())),
            )
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}
