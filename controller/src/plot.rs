//! SVG line plots with plotters: branches with stable parts solid and unstable parts dashed,
//! time series, and marked points.

use anyhow::{anyhow, Result};
use plotters::prelude::*;
use std::path::Path;

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// Solid line.
    Solid,
    /// Dashed line (unstable branches).
    Dashed,
    /// Dots.
    Dots,
}

/// One named series, possibly in several disconnected segments.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend text (empty: no legend entry).
    pub name: String,
    /// Segments of (x, y) points.
    pub segments: Vec<Vec<(f64, f64)>>,
    /// Drawing style.
    pub style: Style,
    /// Colour index into the palette (series with the same index share a colour).
    pub color: usize,
}

impl Series {
    /// A single solid line.
    pub fn line(name: impl Into<String>, points: Vec<(f64, f64)>, color: usize) -> Self {
        Series {
            name: name.into(),
            segments: vec![points],
            style: Style::Solid,
            color,
        }
    }
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// Writes an SVG plot of `series` to `path`.
pub fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<()> {
    let pts = series
        .iter()
        .flat_map(|s| s.segments.iter().flatten())
        .filter(|(x, y)| x.is_finite() && y.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        return Err(anyhow!("nothing to plot in {}", path.display()));
    }
    let pad = |a: f64, b: f64| {
        if b > a {
            (b - a) * 0.05
        } else {
            a.abs().max(1e-12) * 0.1
        }
    };
    let (py, px) = (pad(y0, y1), if x1 > x0 { 0.0 } else { pad(x0, x1) });
    let root = SVGBackend::new(path, (900, 560)).into_drawing_area();
    let err = |e: &dyn std::fmt::Display| anyhow!("drawing {}: {e}", path.display());
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d((x0 - px)..(x1 + px), (y0 - py)..(y1 + py))
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .draw()
        .map_err(|e| err(&e))?;
    for s in series {
        let color = PALETTE[s.color % PALETTE.len()];
        let mut first = true;
        for seg in &s.segments {
            let seg: Vec<(f64, f64)> = seg
                .iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect();
            if seg.is_empty() {
                continue;
            }
            let anno = match s.style {
                Style::Solid => chart
                    .draw_series(LineSeries::new(seg, color.stroke_width(2)))
                    .map_err(|e| err(&e))?,
                Style::Dashed => chart
                    .draw_series(DashedLineSeries::new(seg, 6, 4, color.stroke_width(2)))
                    .map_err(|e| err(&e))?,
                Style::Dots => chart
                    .draw_series(seg.into_iter().map(|p| Circle::new(p, 2, color.filled())))
                    .map_err(|e| err(&e))?,
            };
            if first && !s.name.is_empty() {
                let style = s.style;
                anno.label(s.name.clone()).legend(move |(x, y)| {
                    let _ = style;
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
                first = false;
            }
        }
    }
    if series.iter().any(|s| !s.name.is_empty()) {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}
