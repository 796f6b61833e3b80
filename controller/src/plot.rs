//! SVG line plots with plotters: branches with stable parts solid and unstable parts dashed,
//! time series, and marked points.

/// Why a plot could not be written.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// No finite point to draw.
    #[error("nothing to plot in {0}")]
    Empty(String),
    /// The drawing backend failed (for instance, the file cannot be written).
    #[error("drawing {what}: {reason}")]
    Drawing {
        /// The file, or the part being drawn.
        what: String,
        /// The backend's message.
        reason: String,
    },
    /// One panel of a stacked plot failed.
    #[error("panel {panel}: {inner}")]
    Panel {
        /// The panel, from 1.
        panel: usize,
        /// Why.
        inner: Box<PlotError>,
    },
}

/// Result of a plot.
pub type Result<T> = std::result::Result<T, PlotError>;

/// A backend failure while drawing `what`.
fn drawing(what: impl std::fmt::Display) -> impl Fn(&dyn std::fmt::Display) -> PlotError {
    move |e| PlotError::Drawing {
        what: what.to_string(),
        reason: e.to_string(),
    }
}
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

const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
    RGBColor(188, 189, 34),
    RGBColor(127, 127, 127),
];

/// Title, axis labels (with units) and the amplitude axis' scale of a plot.
#[derive(Clone, Debug, PartialEq)]
pub struct PlotSpec {
    /// Title.
    pub title: String,
    /// x-axis label with unit, e.g. `ω [rad/s]`.
    pub x_label: String,
    /// y-axis label with unit, e.g. `|x| [m]`.
    pub y_label: String,
    /// Logarithmic y axis (non-positive values are left out).
    pub log_y: bool,
}

impl PlotSpec {
    /// A plot with linear axes.
    pub fn new(
        title: impl Into<String>,
        x_label: impl Into<String>,
        y_label: impl Into<String>,
    ) -> Self {
        PlotSpec {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            log_y: false,
        }
    }

    /// The same plot with a logarithmic y axis.
    pub fn log_y(mut self) -> Self {
        self.log_y = true;
        self
    }

    /// A logarithmic y axis where the positive values of `series` span more than two decades.
    pub fn log_y_if_wide(mut self, series: &[Series]) -> Self {
        let ys = series
            .iter()
            .flat_map(|s| s.segments.iter().flatten())
            .map(|p| p.1)
            .filter(|y| *y > 0.0 && y.is_finite());
        let (lo, hi) = ys.fold((f64::INFINITY, 0.0f64), |(a, b), y| (a.min(y), b.max(y)));
        self.log_y = hi > 0.0 && hi / lo > 100.0;
        self
    }
}

/// Writes an SVG plot of `series` to `path` (linear axes).
pub fn line_plot(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
) -> Result<()> {
    plot(path, &PlotSpec::new(title, x_label, y_label), series)
}

/// The series' points in plot coordinates (log10 of y on a log axis), finite ones only.
fn plotted(spec: &PlotSpec, seg: &[(f64, f64)]) -> Vec<(f64, f64)> {
    seg.iter()
        .filter(|(x, y)| x.is_finite() && y.is_finite() && (!spec.log_y || *y > 0.0))
        .map(|&(x, y)| (x, if spec.log_y { y.log10() } else { y }))
        .collect()
}

fn bounds(spec: &PlotSpec, series: &[Series]) -> Option<(f64, f64, f64, f64)> {
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.segments.iter().flat_map(|g| plotted(spec, g)))
        .collect();
    if pts.is_empty() {
        return None;
    }
    let fold = |f: fn(&(f64, f64)) -> f64| {
        pts.iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            })
    };
    let ((x0, x1), (y0, y1)) = (fold(|p| p.0), fold(|p| p.1));
    let pad = |a: f64, b: f64| {
        if b > a {
            (b - a) * 0.05
        } else {
            a.abs().max(1e-12) * 0.1
        }
    };
    let (px, py) = (if x1 > x0 { 0.0 } else { pad(x0, x1) }, pad(y0, y1));
    Some((x0 - px, x1 + px, y0 - py, y1 + py))
}

/// Draws the legend in its own area right of the chart, so that it never covers a curve; each
/// entry shows the series' own style (solid, dashed, dots).
fn legend(area: &DrawingArea<SVGBackend, plotters::coord::Shift>, series: &[Series]) -> Result<()> {
    let err = drawing("the legend");
    let named = series.iter().filter(|s| !s.name.is_empty());
    for (k, s) in named.enumerate() {
        let color = PALETTE[s.color % PALETTE.len()];
        let y = 40 + 22 * k as i32;
        match s.style {
            Style::Solid => area.draw(&PathElement::new(
                vec![(8, y), (36, y)],
                color.stroke_width(2),
            )),
            Style::Dashed => [(8, 16), (22, 30)].iter().try_for_each(|&(a, b)| {
                area.draw(&PathElement::new(
                    vec![(a, y), (b, y)],
                    color.stroke_width(2),
                ))
            }),
            Style::Dots => [12, 22, 32]
                .iter()
                .try_for_each(|&x| area.draw(&Circle::new((x, y), 2, color.filled()))),
        }
        .map_err(|e| err(&e))?;
        area.draw(&Text::new(s.name.clone(), (42, y - 7), ("sans-serif", 13)))
            .map_err(|e| err(&e))?;
    }
    Ok(())
}

/// One panel of a plot: its y axis (label with unit, scale) and the series drawn on it.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    /// y-axis label with unit, e.g. `|x| [m]`.
    pub y_label: String,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// The series of this panel.
    pub series: Vec<Series>,
}

impl Panel {
    /// A panel whose y axis is logarithmic where its values span more than two decades.
    pub fn new(y_label: impl Into<String>, series: Vec<Series>) -> Self {
        let log_y = PlotSpec::new("", "", "").log_y_if_wide(&series).log_y;
        Panel {
            y_label: y_label.into(),
            log_y,
            series,
        }
    }
}

/// Series tagged with their unit, split into one panel per unit in order of first appearance,
/// each labelled `what [unit]`.
pub fn panels_by_unit(series: Vec<(String, Series)>, what: &str) -> Vec<Panel> {
    let mut groups: Vec<(String, Vec<Series>)> = vec![];
    for (unit, s) in series {
        match groups.iter_mut().find(|(u, _)| *u == unit) {
            Some((_, g)) => g.push(s),
            None => groups.push((unit, vec![s])),
        }
    }
    groups
        .into_iter()
        .map(|(u, g)| Panel::new(format!("{what} [{u}]"), g))
        .collect()
}

/// The panel's series with colours renumbered by first appearance, so that within a panel no
/// two series share a colour (a series' solid and dashed parts keep one).
fn distinct_colours(series: &[Series]) -> Vec<Series> {
    let mut seen: Vec<usize> = vec![];
    series
        .iter()
        .map(|s| {
            let k = seen.iter().position(|&c| c == s.color).unwrap_or_else(|| {
                seen.push(s.color);
                seen.len() - 1
            });
            Series {
                color: k,
                ..s.clone()
            }
        })
        .collect()
}

/// Writes an SVG plot of `series` to `path` as `spec` says.
pub fn plot(path: &Path, spec: &PlotSpec, series: &[Series]) -> Result<()> {
    let panel = Panel {
        y_label: spec.y_label.clone(),
        log_y: spec.log_y,
        series: series.to_vec(),
    };
    plot_panels(path, &spec.title, &spec.x_label, &[panel])
}

/// Writes an SVG of `panels` stacked over a common x axis (one unit per y axis), each with its
/// legend to its right.
pub fn plot_panels(path: &Path, title: &str, x_label: &str, panels: &[Panel]) -> Result<()> {
    if panels.is_empty() {
        return Err(PlotError::Empty(path.display().to_string()));
    }
    let err = drawing(path.display());
    let has_legend = panels
        .iter()
        .any(|p| p.series.iter().any(|s| !s.name.is_empty()));
    let height = if panels.len() == 1 {
        560
    } else {
        40 + 360 * panels.len() as u32
    };
    let root =
        SVGBackend::new(path, (if has_legend { 1180 } else { 900 }, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let rows = if panels.len() == 1 {
        vec![root.clone()]
    } else {
        let (head, body) = root.split_vertically(40);
        head.draw(&Text::new(title.to_string(), (12, 10), ("sans-serif", 20)))
            .map_err(|e| err(&e))?;
        body.split_evenly((panels.len(), 1))
    };
    for (k, (area, panel)) in rows.iter().zip(panels).enumerate() {
        let caption = (panels.len() == 1).then_some(title);
        let spec = PlotSpec {
            title: caption.unwrap_or("").to_string(),
            x_label: x_label.to_string(),
            y_label: panel.y_label.clone(),
            log_y: panel.log_y,
        };
        let series = distinct_colours(&panel.series);
        draw_panel(area, &spec, &series, path).map_err(|e| PlotError::Panel {
            panel: k + 1,
            inner: Box::new(e),
        })?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// Draws one chart (and its legend, right of it) on `area`.
fn draw_panel(
    area: &DrawingArea<SVGBackend, plotters::coord::Shift>,
    spec: &PlotSpec,
    series: &[Series],
    path: &Path,
) -> Result<()> {
    let Some((x0, x1, y0, y1)) = bounds(spec, series) else {
        return Err(PlotError::Empty(path.display().to_string()));
    };
    let err = drawing(path.display());
    let (plot_area, legend_area) = area.split_horizontally(900);
    let mut builder = ChartBuilder::on(&plot_area);
    if !spec.title.is_empty() {
        builder.caption(&spec.title, ("sans-serif", 20));
    }
    let mut chart = builder
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    let log = spec.log_y;
    let y_fmt = move |v: &f64| match (log, v.abs()) {
        (true, _) => format!("{:.0e}", 10f64.powf(*v)),
        (false, a) if a != 0.0 && !(1e-2..1e4).contains(&a) => format!("{v:.2e}"),
        _ => format!("{v:.3}"),
    };
    chart
        .configure_mesh()
        .x_desc(&spec.x_label)
        .y_desc(&spec.y_label)
        .y_label_formatter(&y_fmt)
        .draw()
        .map_err(|e| err(&e))?;
    for s in series {
        let color = PALETTE[s.color % PALETTE.len()];
        for seg in s
            .segments
            .iter()
            .map(|g| plotted(spec, g))
            .filter(|g| !g.is_empty())
        {
            match s.style {
                Style::Solid => chart
                    .draw_series(LineSeries::new(seg, color.stroke_width(2)))
                    .map(|_| ()),
                Style::Dashed => chart
                    .draw_series(DashedLineSeries::new(seg, 6, 4, color.stroke_width(2)))
                    .map(|_| ()),
                Style::Dots => chart
                    .draw_series(seg.into_iter().map(|p| Circle::new(p, 2, color.filled())))
                    .map(|_| ()),
            }
            .map_err(|e| err(&e))?;
        }
    }
    if series.iter().any(|s| !s.name.is_empty()) {
        legend(&legend_area, series)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_axis_is_chosen_where_amplitudes_span_decades_and_every_style_draws() {
        let wide = vec![Series::line("a", vec![(1.0, 1e-4), (2.0, 0.8)], 0)];
        let narrow = vec![Series::line("a", vec![(1.0, 0.1), (2.0, 0.8)], 0)];
        assert!(PlotSpec::new("t", "x", "y").log_y_if_wide(&wide).log_y);
        assert!(!PlotSpec::new("t", "x", "y").log_y_if_wide(&narrow).log_y);
        let dir = std::env::temp_dir().join(format!("qzs-plot-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("p.svg");
        let mut series = wide.clone();
        for style in [Style::Dashed, Style::Dots] {
            series.push(Series {
                name: format!("{style:?}"),
                segments: vec![vec![(1.0, 1e-3), (2.0, 1e-2)]],
                style,
                color: 1,
            });
        }
        plot(
            &path,
            &PlotSpec::new("t", "x [s]", "y [m]").log_y(),
            &series,
        )
        .unwrap();
        let svg = std::fs::read_to_string(&path).unwrap();
        // The legend sits right of the 900 px chart: its texts start beyond x = 900.
        for name in ["Dashed", "Dots"] {
            let at = svg.find(name).expect("legend entry");
            let tag = &svg[svg[..at].rfind("<text").unwrap()..at];
            let x: f64 = tag
                .split("x=\"")
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap()
                .parse()
                .unwrap();
            assert!(x > 900.0, "legend text at x = {x}");
        }
        assert!(svg.contains("y [m]") && svg.contains("1e-4"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
