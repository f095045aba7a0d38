//! Multi-panel figures in the paper's style: simulation data as symbols with
//! error bars, theory as solid lines, fits as dashed lines; space-time
//! images with the blue–white–red scale. PNG with the bundled font.

use crate::error::GrainsError;
use crate::observe::plot::{diverging, ensure_font};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

const SANS: &str = "sans-serif";

/// Palette of series colours.
pub const COLOURS: [RGBColor; 7] = [
    RGBColor(0, 0, 0),
    RGBColor(214, 39, 40),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
];

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Style {
    /// Symbols with error bars (simulation data).
    Points,
    /// A solid line (theory without adjustable parameter).
    Line,
    /// A dashed line (a fit).
    Dashed,
}

/// One series of a panel.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend label ("" for none).
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates.
    pub y: Vec<f64>,
    /// Error bars (standard errors), if any.
    pub err: Option<Vec<f64>>,
    /// Style.
    pub style: Style,
    /// Index into [`COLOURS`].
    pub colour: usize,
}

impl Series {
    /// Data points with error bars.
    pub fn points(label: &str, x: Vec<f64>, y: Vec<f64>, err: Option<Vec<f64>>, c: usize) -> Self {
        Series {
            label: label.into(),
            x,
            y,
            err,
            style: Style::Points,
            colour: c,
        }
    }
    /// A line.
    pub fn line(label: &str, x: Vec<f64>, y: Vec<f64>, style: Style, c: usize) -> Self {
        Series {
            label: label.into(),
            x,
            y,
            err: None,
            style,
            colour: c,
        }
    }
}

/// A panel of curves.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    /// Title (e.g. "(c) frictionless").
    pub title: String,
    /// x label.
    pub xlabel: String,
    /// y label.
    pub ylabel: String,
    /// Series.
    pub series: Vec<Series>,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// Logarithmic x axis.
    pub log_x: bool,
}

/// A space-time image panel.
#[derive(Debug, Clone)]
pub struct Image {
    /// Title.
    pub title: String,
    /// x label.
    pub xlabel: String,
    /// y label.
    pub ylabel: String,
    /// Column edges.
    pub x_edges: Vec<f64>,
    /// Row edges.
    pub y_edges: Vec<f64>,
    /// values[row][col].
    pub values: Vec<Vec<f64>>,
    /// The colour scale spans ±scale.
    pub scale: f64,
}

/// Any panel.
#[derive(Debug, Clone)]
pub enum PanelKind {
    /// Curves.
    Plot(Panel),
    /// An image.
    Image(Image),
}

fn e<E: std::fmt::Debug>(path: &Path) -> impl Fn(E) -> GrainsError + '_ {
    move |x| GrainsError::Io {
        message: format!("cannot draw: {x:?}"),
        path: path.display().to_string(),
    }
}

fn range(vals: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return if log { (0.1, 10.0) } else { (0.0, 1.0) };
    }
    if log {
        return (lo / 1.6, hi * 1.6);
    }
    let pad = if hi > lo {
        0.06 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    (lo - pad, hi + pad)
}

/// A tick label: on a log axis only mantissas 1, 2 and 5 are labelled.
fn tick(v: f64, log: bool) -> String {
    if !log {
        let a = v.abs();
        return if a < 1e-12 {
            "0".into()
        } else if a != 0.0 && !(1e-3..1e4).contains(&a) {
            format!("{v:.0e}")
        } else {
            format!("{}", (v * 1e6).round() / 1e6)
        };
    }
    if v <= 0.0 {
        return String::new();
    }
    let e = v.log10().floor();
    let m = (v / 10f64.powf(e) * 1000.0).round() / 1000.0;
    if [1.0, 2.0, 5.0].contains(&m) {
        if (-3.0..4.0).contains(&e) {
            format!("{}", (v * 1e6).round() / 1e6)
        } else {
            format!("{v:.0e}")
        }
    } else {
        String::new()
    }
}

/// Draw panels on a grid of `cols` columns into a PNG of `w` × `h` pixels.
pub fn draw(
    path: &Path,
    panels: &[PanelKind],
    cols: usize,
    (w, h): (u32, u32),
) -> Result<(), GrainsError> {
    ensure_font();
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(e(path))?;
    let rows = panels.len().div_ceil(cols.max(1));
    let areas = root.split_evenly((rows, cols.max(1)));
    for (p, a) in panels.iter().zip(areas.iter()) {
        match p {
            PanelKind::Plot(p) => plot(path, a, p)?,
            PanelKind::Image(i) => image(path, a, i)?,
        }
    }
    root.present().map_err(e(path))?;
    Ok(())
}

fn plot(
    path: &Path,
    area: &DrawingArea<BitMapBackend, Shift>,
    p: &Panel,
) -> Result<(), GrainsError> {
    let xr = range(p.series.iter().flat_map(|s| s.x.iter().copied()), p.log_x);
    let yr = range(
        p.series.iter().flat_map(|s| {
            s.y.iter().enumerate().flat_map(move |(k, &y)| {
                let d = s
                    .err
                    .as_ref()
                    .and_then(|e| e.get(k).copied())
                    .filter(|e| e.is_finite())
                    .unwrap_or(0.0);
                if p.log_y { [y, y] } else { [y - d, y + d] }
            })
        }),
        p.log_y,
    );
    let mut b = ChartBuilder::on(area);
    b.caption(&p.title, (SANS, 20))
        .margin(10)
        .x_label_area_size(42)
        .y_label_area_size(70);
    macro_rules! body {
        ($chart:expr) => {{
            let mut chart = $chart;
            let fx = |v: &f64| tick(*v, p.log_x);
            let fy = |v: &f64| tick(*v, p.log_y);
            chart
                .configure_mesh()
                .x_label_formatter(&fx)
                .y_label_formatter(&fy)
                .x_desc(p.xlabel.as_str())
                .y_desc(p.ylabel.as_str())
                .label_style((SANS, 13))
                .light_line_style(WHITE.mix(0.0))
                .draw()
                .map_err(e(path))?;
            let ok = |x: f64, y: f64| {
                x.is_finite() && y.is_finite() && (!p.log_y || y > 0.0) && (!p.log_x || x > 0.0)
            };
            for s in &p.series {
                let col = COLOURS[s.colour % COLOURS.len()];
                let pts: Vec<(f64, f64)> =
                    s.x.iter()
                        .zip(&s.y)
                        .filter(|(x, y)| ok(**x, **y))
                        .map(|(x, y)| (*x, *y))
                        .collect();
                if pts.is_empty() {
                    continue;
                }
                match s.style {
                    Style::Points => {
                        if let Some(er) = &s.err {
                            let bars: Vec<_> =
                                s.x.iter()
                                    .zip(&s.y)
                                    .zip(er)
                                    .filter(|((x, y), d)| ok(**x, **y) && d.is_finite())
                                    .map(|((x, y), d)| {
                                        let lo = if p.log_y {
                                            (y - d).max(y * 0.05)
                                        } else {
                                            y - d
                                        };
                                        PathElement::new(
                                            vec![(*x, lo), (*x, y + d)],
                                            col.stroke_width(1),
                                        )
                                    })
                                    .collect();
                            chart.draw_series(bars).map_err(e(path))?;
                        }
                        let a = chart
                            .draw_series(pts.iter().map(|&q| Circle::new(q, 3, col.filled())))
                            .map_err(e(path))?;
                        if !s.label.is_empty() {
                            a.label(s.label.as_str())
                                .legend(move |(x, y)| Circle::new((x + 10, y), 3, col.filled()));
                        }
                    }
                    Style::Line | Style::Dashed => {
                        let a = if s.style == Style::Line {
                            chart
                                .draw_series(LineSeries::new(pts, col.stroke_width(2)))
                                .map_err(e(path))?
                        } else {
                            chart
                                .draw_series(DashedLineSeries::new(pts, 6, 4, col.stroke_width(2)))
                                .map_err(e(path))?
                        };
                        if !s.label.is_empty() {
                            a.label(s.label.as_str()).legend(move |(x, y)| {
                                PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                            });
                        }
                    }
                }
            }
            if p.series.iter().any(|s| !s.label.is_empty()) {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font((SANS, 12))
                    .draw()
                    .map_err(e(path))?;
            }
        }};
    }
    match (p.log_x, p.log_y) {
        (false, false) => body!(
            b.build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
                .map_err(e(path))?
        ),
        (false, true) => body!(
            b.build_cartesian_2d(xr.0..xr.1, (yr.0..yr.1).log_scale())
                .map_err(e(path))?
        ),
        (true, false) => body!(
            b.build_cartesian_2d((xr.0..xr.1).log_scale(), yr.0..yr.1)
                .map_err(e(path))?
        ),
        (true, true) => body!(
            b.build_cartesian_2d((xr.0..xr.1).log_scale(), (yr.0..yr.1).log_scale())
                .map_err(e(path))?
        ),
    }
    Ok(())
}

fn image(
    path: &Path,
    area: &DrawingArea<BitMapBackend, Shift>,
    im: &Image,
) -> Result<(), GrainsError> {
    if im.values.is_empty() || im.x_edges.len() < 2 || im.y_edges.len() < 2 {
        return Ok(());
    }
    let (x0, x1) = (im.x_edges[0], *im.x_edges.last().unwrap());
    let (y0, y1) = (im.y_edges[0], *im.y_edges.last().unwrap());
    let mut chart = ChartBuilder::on(area)
        .caption(&im.title, (SANS, 20))
        .margin(10)
        .x_label_area_size(42)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(e(path))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(im.xlabel.as_str())
        .y_desc(im.ylabel.as_str())
        .label_style((SANS, 13))
        .draw()
        .map_err(e(path))?;
    chart
        .draw_series(im.values.iter().enumerate().flat_map(|(r, row)| {
            row.iter().enumerate().map(move |(c, &v)| {
                Rectangle::new(
                    [
                        (im.x_edges[c], im.y_edges[r]),
                        (im.x_edges[c + 1], im.y_edges[r + 1]),
                    ],
                    if v.is_finite() {
                        diverging(v / im.scale).filled()
                    } else {
                        RGBColor(190, 190, 190).filled()
                    },
                )
            })
        }))
        .map_err(e(path))?;
    Ok(())
}
