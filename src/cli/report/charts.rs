//! The report's PNG charts: speed against error per case (still filters, motion blur) and
//! cost per pixel as the cube grows.

use std::path::Path;

use worldproj::error::{Error, Result};
use worldproj::io::atomic::write_atomic;

use super::still::CurvePoint;
use super::Row;

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            plotters::style::FontStyle::Normal,
            include_bytes!("../../../assets/fonts/DejaVuSans.ttf"),
        );
    });
}

/// Writes an RGB buffer as a PNG, atomically.
fn save_rgb(path: &Path, buf: Vec<u8>, w: u32, h: u32) -> Result<()> {
    let img =
        ::image::RgbImage::from_raw(w, h, buf).ok_or_else(|| Error::invalid("plot buffer"))?;
    write_atomic(path, |tmp| {
        img.save_with_format(tmp, ::image::ImageFormat::Png)
            .map_err(|e| Error::encode(path, format!("cannot write plot: {e}")))
    })
}

/// A tick label with two significant digits and no float noise.
fn short(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (1 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

fn plot_err(e: impl std::fmt::Display) -> Error {
    Error::invalid(format!("plot: {e}"))
}

/// A log-log chart on a bitmap panel.
type LogLogChart<'a, 'b> = plotters::chart::ChartContext<
    'a,
    plotters::prelude::BitMapBackend<'b>,
    plotters::coord::cartesian::Cartesian2d<
        plotters::coord::combinators::LogCoord<f64>,
        plotters::coord::combinators::LogCoord<f64>,
    >,
>;

/// A panel of time per frame against error, both logarithmic, spanning `pts`.
fn speed_error_chart<'a, 'b>(
    panel: &'a plotters::drawing::DrawingArea<
        plotters::prelude::BitMapBackend<'b>,
        plotters::coord::Shift,
    >,
    caption: &str,
    caption_size: u32,
    pts: &[&Row],
) -> Result<LogLogChart<'a, 'b>> {
    use plotters::prelude::*;
    let (tmin, tmax) = pts
        .iter()
        .fold((f64::MAX, 0.0f64), |(a, b), r| (a.min(r.ms), b.max(r.ms)));
    let (emin, emax) = pts.iter().fold((f64::MAX, 0.0f64), |(a, b), r| {
        (a.min(r.rel_rmse), b.max(r.rel_rmse))
    });
    let mut chart = ChartBuilder::on(panel)
        .caption(caption, ("sans-serif", caption_size))
        .margin(8)
        .x_label_area_size(32)
        .y_label_area_size(48)
        .build_cartesian_2d(
            (tmin.max(1e-3) / 1.5..tmax * 1.5).log_scale(),
            (emin.max(1e-6) / 1.5..emax * 1.5).log_scale(),
        )
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_desc("ms / frame")
        .y_desc("rel. RMSE")
        .x_labels(6)
        .y_labels(6)
        .x_label_formatter(&|v| short(*v))
        .y_label_formatter(&|v| short(*v))
        .light_line_style(WHITE)
        .label_style(("sans-serif", 11))
        .draw()
        .map_err(plot_err)?;
    Ok(chart)
}

pub(super) fn plot_filters(path: &Path, rows: &[Row]) -> Result<()> {
    use plotters::prelude::*;
    register_font();
    let (w, h) = (1600u32, 800u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut cases: Vec<&str> = vec![];
        for r in rows {
            if !cases.contains(&r.case.as_str()) {
                cases.push(&r.case);
            }
        }
        let panels = root.split_evenly((2, 4));
        let methods = [
            "nearest",
            "bilinear",
            "trilinear",
            "ewa",
            "supersample 4",
            "supersample 16",
            "supersample 64",
        ];
        let colours = [
            RED,
            MAGENTA,
            CYAN,
            BLUE,
            RGBColor(120, 120, 120),
            RGBColor(60, 60, 60),
            BLACK,
        ];
        for (panel, case) in panels.iter().zip(&cases) {
            let pts: Vec<&Row> = rows
                .iter()
                .filter(|r| r.case == *case && methods.contains(&r.method.as_str()))
                .collect();
            let mut chart = speed_error_chart(panel, case, 18, &pts)?;
            for (m, c) in methods.iter().zip(colours.iter()) {
                if let Some(r) = pts.iter().find(|r| r.method == *m) {
                    chart
                        .draw_series(std::iter::once(Circle::new(
                            (r.ms, r.rel_rmse),
                            5,
                            c.filled(),
                        )))
                        .map_err(plot_err)?
                        .label(*m)
                        .legend(move |(x, y)| Circle::new((x, y), 4, c.filled()));
                }
            }
            let ss: Vec<(f64, f64)> = ["supersample 4", "supersample 16", "supersample 64"]
                .iter()
                .filter_map(|m| {
                    pts.iter()
                        .find(|r| r.method == *m)
                        .map(|r| (r.ms, r.rel_rmse))
                })
                .collect();
            chart
                .draw_series(LineSeries::new(ss, &BLACK))
                .map_err(plot_err)?;
            chart
                .configure_series_labels()
                .label_font(("sans-serif", 10))
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    save_rgb(path, buf, w, h)
}

/// Speed against error for each motion case: the two temporal-supersampling curves (bilinear
/// and EWA per sub-frame, 4 to 64 sub-frames) and the swept-EWA points.
pub(super) fn plot_motion(path: &Path, rows: &[Row]) -> Result<()> {
    use plotters::prelude::*;
    register_font();
    let (w, h) = (1500u32, 900u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut cases: Vec<&str> = vec![];
        for r in rows {
            if !cases.contains(&r.case.as_str()) {
                cases.push(&r.case);
            }
        }
        for (panel, case) in root.split_evenly((2, 3)).iter().zip(&cases) {
            let pts: Vec<&Row> = rows.iter().filter(|r| r.case == *case).collect();
            let mut chart = speed_error_chart(panel, case, 17, &pts)?;
            for (label, colour) in [("bilinear", MAGENTA), ("ewa", BLUE)] {
                let suffix = format!("sub-frames, {label}");
                let line: Vec<(f64, f64)> = pts
                    .iter()
                    .filter(|r| r.method.ends_with(&suffix))
                    .map(|r| (r.ms, r.rel_rmse))
                    .collect();
                chart
                    .draw_series(LineSeries::new(line.clone(), colour.stroke_width(2)))
                    .map_err(plot_err)?
                    .label(format!("4..64 {suffix}"))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour));
                chart
                    .draw_series(line.into_iter().map(|p| Circle::new(p, 3, colour.filled())))
                    .map_err(plot_err)?;
            }
            let variants: Vec<(f64, f64)> = pts
                .iter()
                .filter(|r| r.method.starts_with("swept ewa,"))
                .map(|r| (r.ms, r.rel_rmse))
                .collect();
            let light = RGBColor(240, 150, 150);
            chart
                .draw_series(
                    variants
                        .into_iter()
                        .map(|p| TriangleMarker::new(p, 5, light.stroke_width(1))),
                )
                .map_err(plot_err)?
                .label("swept ewa, one default changed")
                .legend(move |(x, y)| TriangleMarker::new((x, y), 4, light.stroke_width(1)));
            for (label, colour) in [
                ("swept ewa", RED),
                ("still ewa (no blur)", RGBColor(120, 120, 120)),
            ] {
                if let Some(r) = pts.iter().find(|r| r.method == label) {
                    chart
                        .draw_series(std::iter::once(TriangleMarker::new(
                            (r.ms, r.rel_rmse),
                            7,
                            colour.filled(),
                        )))
                        .map_err(plot_err)?
                        .label(label)
                        .legend(move |(x, y)| TriangleMarker::new((x, y), 5, colour.filled()));
                }
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .label_font(("sans-serif", 10))
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    save_rgb(path, buf, w, h)
}

pub(super) fn plot_curve(path: &Path, curve: &[CurvePoint]) -> Result<()> {
    use plotters::prelude::*;
    register_font();
    let (w, h) = (800u32, 450u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let nmax = curve.iter().map(|c| c.0).max().unwrap_or(1) as f64;
        let nmin = curve.iter().map(|c| c.0).min().unwrap_or(1) as f64;
        let tmax = curve.iter().map(|c| c.1.max(c.3)).fold(0.0, f64::max);
        let mut chart = ChartBuilder::on(&root)
            .caption("Cost per pixel as the cube face grows", ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d((nmin / 1.3..nmax * 1.3).log_scale(), 0.0..tmax * 1.2)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_labels(6)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .light_line_style(WHITE)
            .x_desc("face edge (texels)")
            .y_desc("ns / pixel")
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(plot_err)?;
        for (label, colour, sel) in [("ewa", BLUE, 1usize), ("bilinear", MAGENTA, 3)] {
            let pts: Vec<(f64, f64)> = curve
                .iter()
                .map(|c| (c.0 as f64, if sel == 1 { c.1 } else { c.3 }))
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), colour.stroke_width(2)))
                .map_err(plot_err)?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour));
            chart
                .draw_series(pts.into_iter().map(|p| Circle::new(p, 4, colour.filled())))
                .map_err(plot_err)?;
        }
        chart
            .configure_series_labels()
            .label_font(("sans-serif", 12))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    save_rgb(path, buf, w, h)
}

/// Diffuse keys: the mean error of D against the whole shot's time, one line per
/// interpolation through N = 2 .. 20 (N = 1 has no error: its time is a dashed line).
pub(super) fn plot_keys(path: &Path, rows: &[super::keys::KeyRow]) -> Result<()> {
    use plotters::prelude::*;
    use worldproj::named::Named;
    use worldproj::shading::diffuse_keys::KeyInterp;
    register_font();
    let (w, h) = (900u32, 600u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let keyed: Vec<&super::keys::KeyRow> = rows.iter().filter(|r| r.every > 1).collect();
        let tmax = rows.iter().map(|r| r.seconds).fold(0.0f64, f64::max);
        let (emin, emax) = keyed.iter().fold((f64::MAX, 0.0f64), |(a, b), r| {
            (a.min(r.mean_rel * 100.0), b.max(r.mean_rel * 100.0))
        });
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "diffuse keys every N frames: error of D against shot time",
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(
                0.0..tmax * 1.08,
                (emin.max(1e-4) / 1.5..emax.max(1e-3) * 1.5).log_scale(),
            )
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc("whole shot, seconds")
            .y_desc("mean relative error of D, %")
            .y_label_formatter(&|v| short(*v))
            .light_line_style(WHITE)
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(plot_err)?;
        for (interp, colour) in [(KeyInterp::Linear, BLUE), (KeyInterp::Cubic, RED)] {
            let pts: Vec<(f64, f64, usize)> = keyed
                .iter()
                .filter(|r| r.interp == interp)
                .map(|r| (r.seconds, (r.mean_rel * 100.0).max(1e-4), r.every))
                .collect();
            chart
                .draw_series(LineSeries::new(
                    pts.iter().map(|p| (p.0, p.1)),
                    colour.stroke_width(2),
                ))
                .map_err(plot_err)?
                .label(interp.name())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour));
            chart
                .draw_series(pts.iter().map(|p| {
                    EmptyElement::at((p.0, p.1))
                        + Circle::new((0, 0), 4, colour.filled())
                        + Text::new(format!("N={}", p.2), (6, -14), ("sans-serif", 12))
                }))
                .map_err(plot_err)?;
        }
        if let Some(one) = rows.iter().find(|r| r.every == 1) {
            let (lo, hi) = (emin.max(1e-4) / 1.5, emax.max(1e-3) * 1.5);
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(one.seconds, lo), (one.seconds, hi)],
                    6,
                    4,
                    RGBColor(120, 120, 120).stroke_width(1),
                ))
                .map_err(plot_err)?
                .label("N=1 (a map per frame)")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], RGBColor(120, 120, 120))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 12))
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    save_rgb(path, buf, w, h)
}
