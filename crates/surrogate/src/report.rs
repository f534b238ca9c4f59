//! Predicted-vs-true plots (PNG, plotters bitmap backend) of a [`TrainReport`], and
//! [`render_png`], the one place where the workspace's plots are encoded.
//!
//! Text needs a font: the DejaVu Sans file of the system is used when present
//! (`/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf`); without it the plots are drawn
//! without labels (the parameter name and R^2 are in the file name and in the report).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::model::TrainReport;

const FONT_PATHS: [&str; 2] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// Registers the system's DejaVu Sans as plotters' `"sans-serif"` font (once per process);
/// false when no font file is found (plots are then drawn without text).
pub fn font_available() -> bool {
    static FONT: OnceLock<bool> = OnceLock::new();
    *FONT.get_or_init(|| {
        for p in FONT_PATHS {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

/// Draws a picture of `size` (width, height, pixels) with `draw` into an RGB buffer and
/// writes it to `path` as PNG (encoded with `image`, whatever the file name's extension).
/// Errors are the drawing's or the encoder's message.
pub fn render_png<F>(path: &Path, size: (u32, u32), draw: F) -> std::result::Result<(), String>
where
    F: for<'b> FnOnce(&DrawingArea<BitMapBackend<'b>, Shift>) -> std::result::Result<(), String>,
{
    let (w, h) = size;
    let mut buffer = vec![0u8; w as usize * h as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buffer, size).into_drawing_area();
        draw(&root)?;
        root.present().map_err(|e| e.to_string())?;
    }
    image::save_buffer_with_format(
        path,
        &buffer,
        w,
        h,
        image::ExtendedColorType::Rgb8,
        image::ImageFormat::Png,
    )
    .map_err(|e| e.to_string())
}

/// Write `pred_vs_true_<name>.png` (600 x 600) per parameter into `dir`: held-out
/// predicted mean against the truth in the normalised space, with the 90 % intervals as
/// vertical bars and the identity line. Returns the paths written. Each file is written to a
/// temporary name and renamed.
pub fn write_plots(report: &TrainReport, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io("create directory", dir, e))?;
    let labels = font_available();
    let mut paths = Vec::new();
    for (j, m) in report.card.metrics.iter().enumerate() {
        let path = dir.join(format!("pred_vs_true_{}.png", m.name));
        let tmp = dir.join(format!(
            ".pred_vs_true_{}.tmp{}.png",
            m.name,
            std::process::id()
        ));
        let plot_err = |e: String| Error::Plot {
            path: path.clone(),
            message: e,
        };
        render_png(&tmp, (600, 600), |root| {
            root.fill(&WHITE).map_err(|e| e.to_string())?;
            let mut builder = ChartBuilder::on(root);
            builder.margin(20);
            if labels {
                let verdict = if m.identifiable {
                    "identifiable"
                } else {
                    "not identifiable"
                };
                builder
                    .caption(
                        format!(
                            "{} ({:?}): R2 = {:.3}, cov90 = {:.2}, {verdict}",
                            m.name, report.card.preset, m.r2, m.coverage90
                        ),
                        ("sans-serif", 18),
                    )
                    .x_label_area_size(40)
                    .y_label_area_size(50);
            }
            let mut chart = builder
                .build_cartesian_2d(0f64..1f64, 0f64..1f64)
                .map_err(|e| e.to_string())?;
            let mut mesh = chart.configure_mesh();
            if labels {
                mesh.x_desc("true (normalised)")
                    .y_desc("predicted (normalised)");
            } else {
                mesh.disable_x_mesh()
                    .disable_y_mesh()
                    .x_labels(0)
                    .y_labels(0);
            }
            if labels {
                mesh.draw().map_err(|e| e.to_string())?;
            }
            let h = &report.held_out;
            chart
                .draw_series(
                    h.truth
                        .iter()
                        .zip(&h.lower)
                        .zip(&h.upper)
                        .map(|((t, l), u)| {
                            PathElement::new(
                                vec![(t[j], l[j]), (t[j], u[j])],
                                RGBColor(170, 190, 230),
                            )
                        }),
                )
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(LineSeries::new(vec![(0.0, 0.0), (1.0, 1.0)], BLACK))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(
                    h.truth
                        .iter()
                        .zip(&h.mean)
                        .map(|(t, p)| Circle::new((t[j], p[j]), 3, BLUE.filled())),
                )
                .map_err(|e| e.to_string())?;
            Ok(())
        })
        .map_err(plot_err)?;
        std::fs::rename(&tmp, &path).map_err(|e| Error::io("rename into", &path, e))?;
        paths.push(path);
    }
    Ok(paths)
}

/// Write `dir/report.json` (the [`TrainReport`]: card with metrics and verdicts, held-out
/// predictions) and the PNGs of [`write_plots`]. Returns every path written.
pub fn write_report(report: &TrainReport, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io("create directory", dir, e))?;
    let path = dir.join("report.json");
    let json = serde_json::to_vec_pretty(report).map_err(|e| Error::Json {
        origin: "training report".into(),
        message: e.to_string(),
    })?;
    crate::dataset::write_atomic(&path, &json)?;
    let mut paths = vec![path];
    paths.extend(write_plots(report, dir)?);
    Ok(paths)
}
