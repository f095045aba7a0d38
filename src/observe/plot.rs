//! PNG pictures of the observables with plotters and a bundled font
//! (DejaVu Sans, compiled into the binary), so they draw on a bare machine:
//! profiles with error bands, PDFs on log axes, and a space-time image.

use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;
use std::sync::Once;

static FONT: Once = Once::new();
const FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
const SANS: &str = "sans-serif";

/// Register the bundled font under "sans-serif" (once per process).
pub fn ensure_font() {
    FONT.call_once(|| {
        let _ = plotters::style::register_font(SANS, FontStyle::Normal, FONT_BYTES);
    });
}

/// One curve of a plot: points, an optional error (half-width of the band) and a label.
pub struct Curve<'a> {
    /// Legend label.
    pub label: &'a str,
    /// Abscissae.
    pub x: &'a [f64],
    /// Ordinates.
    pub y: &'a [f64],
    /// Standard errors (drawn as a band ±err), if any.
    pub err: Option<&'a [f64]>,
}

const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(0, 0, 0),
];

fn err_str<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

fn range(vals: impl Iterator<Item = f64>, log: bool) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals.filter(|v| v.is_finite() && (!log || *v > 0.0)) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return None;
    }
    if log {
        return Some((lo / 1.5, hi * 1.5));
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    Some((lo - pad, hi + pad))
}

/// Draw curves `y(x)` with error bands to a PNG. With `log_y` the y axis is
/// logarithmic (non-positive points are dropped).
pub fn plot_curves(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    curves: &[Curve],
    log_y: bool,
) -> Result<(), String> {
    ensure_font();
    let xr = range(curves.iter().flat_map(|c| c.x.iter().copied()), false);
    let yr = range(
        curves.iter().flat_map(|c| {
            let e = c.err;
            c.y.iter().enumerate().flat_map(move |(k, &y)| {
                let s = e.map(|e| e[k]).filter(|e| e.is_finite()).unwrap_or(0.0);
                [y - s, y + s]
            })
        }),
        log_y,
    );
    let (Some(xr), Some(yr)) = (xr, yr) else {
        return Ok(()); // nothing to draw
    };
    let root = BitMapBackend::new(path, (800, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(err_str)?;
    let mut b = ChartBuilder::on(&root);
    b.caption(title, (SANS, 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(75);
    let pts = |c: &Curve, k: usize| (c.x[k], c.y[k]);
    let ok = |x: f64, y: f64| x.is_finite() && y.is_finite() && (!log_y || y > 0.0);
    macro_rules! body {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(xlabel)
                .y_desc(ylabel)
                .label_style((SANS, 14))
                .draw()
                .map_err(err_str)?;
            for (ci, c) in curves.iter().enumerate() {
                let col = COLOURS[ci % COLOURS.len()];
                if let Some(e) = c.err {
                    let mut up = Vec::new();
                    let mut dn = Vec::new();
                    for k in 0..c.x.len() {
                        let (x, y) = pts(c, k);
                        if ok(x, y) && e[k].is_finite() && (!log_y || y - e[k] > 0.0) {
                            up.push((x, y + e[k]));
                            dn.push((x, y - e[k]));
                        }
                    }
                    dn.reverse();
                    up.extend(dn);
                    if up.len() > 2 {
                        chart
                            .draw_series(std::iter::once(Polygon::new(up, col.mix(0.25))))
                            .map_err(err_str)?;
                    }
                }
                // break the line at missing points
                let mut seg: Vec<(f64, f64)> = Vec::new();
                let mut segs = Vec::new();
                for k in 0..c.x.len() {
                    let (x, y) = pts(c, k);
                    if ok(x, y) {
                        seg.push((x, y));
                    } else if !seg.is_empty() {
                        segs.push(std::mem::take(&mut seg));
                    }
                }
                if !seg.is_empty() {
                    segs.push(seg);
                }
                for (si, s) in segs.into_iter().enumerate() {
                    let marks: Vec<(f64, f64)> = s.clone();
                    let a = chart
                        .draw_series(LineSeries::new(s, col.stroke_width(2)))
                        .map_err(err_str)?;
                    if si == 0 && !c.label.is_empty() {
                        a.label(c.label).legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                        });
                    }
                    chart
                        .draw_series(marks.into_iter().map(|p| Circle::new(p, 2, col.filled())))
                        .map_err(err_str)?;
                }
            }
            if curves.iter().any(|c| !c.label.is_empty()) {
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .label_font((SANS, 14))
                    .draw()
                    .map_err(err_str)?;
            }
        }};
    }
    if log_y {
        body!(
            b.build_cartesian_2d(xr.0..xr.1, (yr.0..yr.1).log_scale())
                .map_err(err_str)?
        );
    } else {
        body!(
            b.build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
                .map_err(err_str)?
        );
    }
    root.present().map_err(err_str)?;
    Ok(())
}

/// Blue (−1) – white (0) – red (+1) colour map, saturated outside [−1, 1].
pub fn diverging(t: f64) -> RGBColor {
    let t = if t.is_finite() {
        t.clamp(-1.0, 1.0)
    } else {
        0.0
    };
    let lerp = |a: f64, b: f64, s: f64| (a + (b - a) * s).round() as u8;
    if t < 0.0 {
        let s = -t;
        RGBColor(lerp(255.0, 0.0, s), lerp(255.0, 0.0, s), 255)
    } else {
        RGBColor(255, lerp(255.0, 0.0, t), lerp(255.0, 0.0, t))
    }
}

/// Draw `values[row][col]` as an image: rows along the vertical axis
/// (`y_edges`, one more than rows), columns along the horizontal axis
/// (`x_edges`), coloured from blue at `-scale` to red at `+scale` (grey
/// for a missing value), with a colour bar.
#[allow(clippy::too_many_arguments)]
pub fn plot_image(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    x_edges: &[f64],
    y_edges: &[f64],
    values: &[Vec<f64>],
    scale: f64,
    bar_label: &str,
) -> Result<(), String> {
    ensure_font();
    if values.is_empty() || x_edges.len() < 2 || y_edges.len() < 2 {
        return Ok(());
    }
    let root = BitMapBackend::new(path, (900, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(err_str)?;
    let (main, bar) = root.split_horizontally(780);
    let (x0, x1) = (x_edges[0], *x_edges.last().unwrap());
    let (y0, y1) = (y_edges[0], *y_edges.last().unwrap());
    let mut chart = ChartBuilder::on(&main)
        .caption(title, (SANS, 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(75)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(err_str)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(xlabel)
        .y_desc(ylabel)
        .label_style((SANS, 14))
        .draw()
        .map_err(err_str)?;
    chart
        .draw_series(values.iter().enumerate().flat_map(|(r, row)| {
            row.iter().enumerate().map(move |(c, &v)| {
                Rectangle::new(
                    [(x_edges[c], y_edges[r]), (x_edges[c + 1], y_edges[r + 1])],
                    if v.is_finite() {
                        diverging(v / scale).filled()
                    } else {
                        RGBColor(190, 190, 190).filled()
                    },
                )
            })
        }))
        .map_err(err_str)?;
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(45)
        .margin_bottom(57)
        .margin_right(10)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..1.0, -scale..scale)
        .map_err(err_str)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_desc(bar_label)
        .label_style((SANS, 12))
        .draw()
        .map_err(err_str)?;
    let n = 100;
    cb.draw_series((0..n).map(|k| {
        let a = -scale + 2.0 * scale * k as f64 / n as f64;
        let b = a + 2.0 * scale / n as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            diverging(0.5 * (a + b) / scale).filled(),
        )
    }))
    .map_err(err_str)?;
    root.present().map_err(err_str)?;
    Ok(())
}
