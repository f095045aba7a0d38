//! `fig3`: the shear rate γ̇_m at the centre of the micro-rheometer against
//! its yield parameter Y_m. Runs carry tags: `a: k` puts a run in panel (a)
//! in series k (one wall speed, i.e. one γ̇_b: linearity, γ̇_m/γ̇_b
//! independent of γ̇_b), `b: k` in panel (b) in series k (one cell height,
//! i.e. one H_b: collapse of γ̇_m/γ̇_B, γ̇_B = γ̇_b e^{−H_b/ℓ(Y_b)}).
//! Panel (a)'s series hold Y_b (the point set adjusts the buffers per
//! speed); runs tagged `v: k` are speeds at one fixed buffer amplitude,
//! where Y_b moves with V: their spread and every series' mean Y_b are
//! numbers of the figure, not drawn.
//!
//! Theory (solid lines, no adjustable parameter): the supplement's step
//! solution with the series' mean Y_b, H_b, H_m — (a) sign(Y_m)/ratio,
//! (b) the collapsed 2/[cosh(H_m/ℓ_m) + (ℓ_b/ℓ_m) sinh(H_m/ℓ_m)] — with μ_c
//! and χ from the calibration figures. Magnitudes are drawn on a log axis
//! (γ̇_m has the sign of Y_m).

use super::data::{Numbers, RunData, write_columns};
use super::fig2::{MrRun, analyse_mr, half_height};
use super::plan::PlannedRun;
use super::{FigureName, FigureOptions, FigureOutput, calibration_for, chi_for};
use crate::error::GrainsError;
use crate::plot::{Panel, PanelKind, Series, Style};
use crate::theory::NonLocal;
use crate::theory::fit::linear_lsq;
use crate::theory::micro_rheometer::MicroRheometer;
use std::collections::BTreeMap;

/// Make Fig. 3.
pub fn make(opts: &FigureOptions) -> Result<FigureOutput, GrainsError> {
    let cal = calibration_for(opts)?;
    let chi = chi_for(opts)?;
    super::per_seed(opts, FigureName::Fig3, |dir, runs, outcomes| {
        let mut mr: Vec<(usize, MrRun)> = Vec::new();
        for (k, (r, o)) in runs.iter().zip(&outcomes).enumerate() {
            let h_m = half_height(&r.loaded.scenario).ok_or_else(|| GrainsError::Invalid {
                origin: r.loaded.origin.clone(),
                field: "forcing".into(),
                position: r.loaded.position_of("forcing"),
                message: "fig3 needs a MicroRheometer forcing".into(),
            })?;
            let mu_c = cal.mu_c(r.loaded.scenario.contact.friction);
            mr.push((
                k,
                analyse_mr(RunData::read(&o.dir)?, mu_c, h_m).with_theory(&chi),
            ));
        }
        let mut numbers = Numbers::default();
        let cols = run_columns(&mr, runs, &chi);
        let header = [
            "series_a",
            "series_b",
            "speed",
            "Y_b",
            "Y_m",
            "Y_m_err",
            "H_b",
            "gammadot_b",
            "gammadot_m",
            "gammadot_m_err",
            "ratio_m_b",
            "ratio_m_b_theory",
            "ratio_m_B",
            "series_v",
        ];
        let (pa, pb, curves, curve_names) = series_panels(&mr, runs, &chi);
        linearity(&mr, runs, &chi, &mut numbers);
        theory_numbers(&cols, &mut numbers);
        let csv = dir.join("fig3.csv");
        write_columns(
            &csv,
            "micro-rheometer runs: Y_m, H_b (d), gammadot in sqrt(P/rho)/d; ratio_m_b_theory = signed step solution",
            &header,
            &cols,
        )?;
        let th = dir.join("fig3_theory.csv");
        let names: Vec<&str> = curve_names.iter().map(|s| s.as_str()).collect();
        write_columns(
            &th,
            "theory curves: (a) gammadot_m/gammadot_b, (b) gammadot_m/gammadot_B",
            &names,
            &curves,
        )?;
        FigureOutput::finish(
            dir,
            FigureName::Fig3,
            &[PanelKind::Plot(pa), PanelKind::Plot(pb)],
            (2, (1400, 560)),
            vec![csv, th],
            numbers,
            outcomes,
        )
    })
}

/// The table of the runs: one column per header entry of `fig3.csv`.
fn run_columns(mr: &[(usize, MrRun)], runs: &[PlannedRun], chi: &NonLocal) -> Vec<Vec<f64>> {
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); 14];
    for (k, m) in mr {
        let r = &runs[*k];
        let ell_b = chi.relaxation_length(m.y_b.v).unwrap_or(f64::NAN);
        let gb = m.a.gammadot_b;
        let big_b = gb * (-m.h_b / ell_b).exp();
        for (c, v) in [
            r.def.tags.get("a").copied().unwrap_or(f64::NAN),
            r.def.tags.get("b").copied().unwrap_or(f64::NAN),
            r.loaded.scenario.walls.speed,
            m.y_b.v,
            m.y_m.v,
            m.y_m.e,
            m.h_b,
            gb,
            m.gammadot_m.v,
            m.gammadot_m.e,
            m.gammadot_m.v / gb,
            m.predicted_ratio(),
            m.gammadot_m.v / big_b,
            r.def.tags.get("v").copied().unwrap_or(f64::NAN),
        ]
        .into_iter()
        .enumerate()
        {
            cols[c].push(v);
        }
    }
    cols
}

/// Panels (a) and (b): each series of runs (tag `a` or `b`) with its
/// theory line; and the theory curves over the Y_m grid with their names.
fn series_panels(
    mr: &[(usize, MrRun)],
    runs: &[PlannedRun],
    chi: &NonLocal,
) -> (Panel, Panel, Vec<Vec<f64>>, Vec<String>) {
    let mut pa = Panel {
        title: "(a) γdot_m/γdot_b: linear in γdot_b".into(),
        xlabel: "Ym".into(),
        ylabel: "|γdot_m| / γdot_b".into(),
        log_y: true,
        ..Default::default()
    };
    let mut pb = Panel {
        title: "(b) collapse with γdot_B = γdot_b exp(−Hb/ℓ(Yb))".into(),
        xlabel: "Ym".into(),
        ylabel: "|γdot_m| / γdot_B".into(),
        log_y: true,
        ..Default::default()
    };
    let grid: Vec<f64> = (0..=120).map(|k| -0.97 + 1.94 * k as f64 / 120.0).collect();
    let mut curves = vec![grid.clone()];
    let mut curve_names = vec!["Y_m".to_string()];
    for (tag, panel) in [("a", &mut pa), ("b", &mut pb)] {
        let mut groups: BTreeMap<i64, Vec<usize>> = BTreeMap::new();
        for (i, (k, _)) in mr.iter().enumerate() {
            if let Some(g) = runs[*k].def.tags.get(tag) {
                groups.entry(*g as i64).or_default().push(i);
            }
        }
        for (c, (g, idx)) in groups.iter().enumerate() {
            // series means over the runs where the quantity is defined
            let mean = |f: &dyn Fn(&MrRun) -> f64| {
                let v: Vec<f64> = idx
                    .iter()
                    .map(|&i| f(&mr[i].1))
                    .filter(|v| v.is_finite())
                    .collect();
                v.iter().sum::<f64>() / v.len() as f64
            };
            let (yb, hb, hm) = (mean(&|m| m.y_b.v), mean(&|m| m.h_b), mean(&|m| m.h_m));
            let speed = runs[mr[idx[0]].0].loaded.scenario.walls.speed;
            let y: Vec<f64> = idx.iter().map(|&i| mr[i].1.y_m.v).collect();
            let (v, e): (Vec<f64>, Vec<f64>) = idx
                .iter()
                .map(|&i| {
                    let m = &mr[i].1;
                    let scale = if tag == "a" {
                        m.a.gammadot_b
                    } else {
                        let l = chi.relaxation_length(m.y_b.v).unwrap_or(f64::NAN);
                        m.a.gammadot_b * (-m.h_b / l).exp()
                    };
                    (m.gammadot_m.v.abs() / scale, m.gammadot_m.e / scale)
                })
                .unzip();
            let label = if tag == "a" {
                format!("V = {speed}, γdot_b ≈ {:.3}", mean(&|m| m.a.gammadot_b))
            } else {
                format!("Hb ≈ {hb:.1} d")
            };
            panel.series.push(Series::points(&label, y, v, Some(e), c));
            let th: Vec<f64> = grid
                .iter()
                .map(
                    |&ym| match MicroRheometer::from_yield(chi, yb, ym, hm, hb) {
                        Some(m) if tag == "a" => 1.0 / m.ratio(),
                        Some(m) => m.collapsed_response(),
                        None => f64::NAN,
                    },
                )
                .collect();
            panel.series.push(Series::line(
                if c == 0 { "non-local theory" } else { "" },
                grid.clone(),
                th.clone(),
                Style::Line,
                c,
            ));
            curves.push(th);
            curve_names.push(format!("theory_{tag}{g}"));
        }
    }
    (pa, pb, curves, curve_names)
}

/// Linearity: for each series of panel (a) (one wall speed) the geometric
/// mean of |γ̇_m|/γ̇_b over the micro-rheometer amplitudes all series
/// share; the spread is the largest over the smallest. Collapse: over the
/// series of panel (b) (one cell height each) the same spread of
/// |γ̇_m|/γ̇_b (before) and of |γ̇_m|/γ̇_B (after rescaling by
/// γ̇_B = γ̇_b e^{−H_b/ℓ(Y_b)}); the collapse holds when after < before.
fn linearity(mr: &[(usize, MrRun)], runs: &[PlannedRun], chi: &NonLocal, numbers: &mut Numbers) {
    let amp_of = |k: usize| {
        runs[k]
            .loaded
            .scenario
            .forcing
            .iter()
            .find_map(|f| match f {
                crate::scenario::Forcing::MicroRheometer { amplitude, .. } => {
                    Some((amplitude * 1e6).round() as i64)
                }
                _ => None,
            })
    };
    // the spread of |γ̇_m|/scale over the series of panel `tag`
    let spread_of = |tag: &str, scale: &dyn Fn(&MrRun) -> f64| {
        let mut series: BTreeMap<i64, BTreeMap<i64, f64>> = BTreeMap::new();
        for (k, m) in mr {
            if let (Some(g), Some(a)) = (runs[*k].def.tags.get(tag), amp_of(*k)) {
                series
                    .entry(*g as i64)
                    .or_default()
                    .insert(a, (m.gammadot_m.v / scale(m)).abs());
            }
        }
        ratio_spread(&series)
    };
    let (spread, shared) = spread_of("a", &|m| m.a.gammadot_b);
    numbers.put(
        "linearity_ratio_spread",
        spread,
        0.0,
        "max/min over wall speeds of the geometric mean of |gammadot_m/gammadot_b| (shared MR amplitudes)",
    );
    numbers.put("linearity_amplitudes", shared as f64, 0.0, "");
    if let Some((spread, err, used)) = intercept_spread(mr, runs, "a") {
        numbers.put(
            "linearity_at_equal_Ym_spread",
            spread,
            err,
            "exp(max - min) over wall speeds of the intercepts a_k of ln|gammadot_m/gammadot_b| = a_k + s (1 - |Y_m|), one slope s for all speeds (|Y_m| < 1)",
        );
        numbers.put(
            "linearity_at_equal_Ym_runs",
            used as f64,
            0.0,
            "runs in that fit",
        );
    }
    if let Some((spread, err, _)) = intercept_spread(mr, runs, "v") {
        numbers.put(
            "linearity_fixed_forcing_at_equal_Ym_spread",
            spread,
            err,
            "the same over the speeds of series v (buffer amplitude fixed)",
        );
    }
    // the bulk stress ratio each series of speeds holds: the linearity test
    // compares like with like only when Y_b is the same in every series
    for tag in ["a", "v"] {
        let yb = series_mean_y_b(mr, runs, tag);
        for (g, y) in &yb {
            numbers.put(
                &format!("{tag}{g}_Y_b"),
                *y,
                0.0,
                "series mean of Y_b over its runs",
            );
        }
        if yb.len() >= 2 {
            let (lo, hi) = yb
                .values()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &y| {
                    (lo.min(y), hi.max(y))
                });
            numbers.put(
                &format!("linearity_{tag}_Y_b_range"),
                hi - lo,
                0.0,
                "max - min over the series of their mean Y_b",
            );
        }
    }
    let (fixed, _) = spread_of("v", &|m| m.a.gammadot_b);
    if fixed.is_finite() {
        numbers.put(
            "linearity_fixed_forcing_spread",
            fixed,
            0.0,
            "the same spread over the speeds of series v (buffer amplitude fixed, so Y_b changes with V)",
        );
    }
    let (raw, shared_b) = spread_of("b", &|m| m.a.gammadot_b);
    let (collapsed, _) = spread_of("b", &|m| {
        let l = chi.relaxation_length(m.y_b.v).unwrap_or(f64::NAN);
        m.a.gammadot_b * (-m.h_b / l).exp()
    });
    numbers.put(
        "collapse_spread_raw",
        raw,
        0.0,
        "max/min over cell heights of the geometric mean of |gammadot_m/gammadot_b| (shared MR amplitudes)",
    );
    numbers.put(
        "collapse_spread_rescaled",
        collapsed,
        0.0,
        "the same of |gammadot_m/gammadot_B|, gammadot_B = gammadot_b exp(-H_b/ell(Y_b))",
    );
    numbers.put("collapse_amplitudes", shared_b as f64, 0.0, "");
}

/// Linearity at equal Y_m: fit ln|γ̇_m/γ̇_b| = a_k + s (1 − |Y_m|) over the
/// runs of the series of panel `tag` with |Y_m| < 1 and a finite ratio
/// (weighted by γ̇_m's error), one intercept a_k per series and one slope s
/// for all: at the same Y_m the series differ by e^{a_k − a_l}, so
/// proportionality to γ̇_b is `exp(max a − min a)` = 1. Returns that spread,
/// its error (from the covariance of the two extreme intercepts) and the
/// runs used; None with fewer than two series or too few runs.
fn intercept_spread(
    mr: &[(usize, MrRun)],
    runs: &[PlannedRun],
    tag: &str,
) -> Option<(f64, f64, usize)> {
    let mut groups: Vec<i64> = Vec::new();
    let mut pts: Vec<(usize, f64, f64, f64)> = Vec::new();
    for (k, m) in mr {
        let Some(g) = runs[*k].def.tags.get(tag) else {
            continue;
        };
        let g = *g as i64;
        let r = (m.gammadot_m.v / m.a.gammadot_b).abs();
        let e = m.gammadot_m.e / m.a.gammadot_b;
        if !(r.is_finite() && r > 0.0 && e > 0.0 && m.y_m.v.abs() < 1.0) {
            continue;
        }
        let c = match groups.iter().position(|&x| x == g) {
            Some(c) => c,
            None => {
                groups.push(g);
                groups.len() - 1
            }
        };
        pts.push((c, 1.0 - m.y_m.v.abs(), r.ln(), e / r));
    }
    common_slope_spread(&pts, groups.len())
}

/// The spread `exp(max a − min a)` of the intercepts of
/// y = a_c + s x fitted to `pts` = (series c < ng, x, y, σ_y) with one slope
/// for all series, its error and the points used.
pub(crate) fn common_slope_spread(
    pts: &[(usize, f64, f64, f64)],
    ng: usize,
) -> Option<(f64, f64, usize)> {
    if ng < 2 {
        return None;
    }
    let rows: Vec<(Vec<f64>, f64, Option<f64>)> = pts
        .iter()
        .map(|&(c, x, y, e)| {
            let mut f = vec![0.0; ng + 1];
            f[c] = 1.0;
            f[ng] = x;
            (f, y, Some(e))
        })
        .collect();
    let fit = linear_lsq(&rows)?;
    let (mut hi, mut lo) = (0, 0);
    for c in 0..ng {
        if fit.params[c] > fit.params[hi] {
            hi = c;
        }
        if fit.params[c] < fit.params[lo] {
            lo = c;
        }
    }
    let n = fit.params.len();
    let var = fit.cov[hi * n + hi] + fit.cov[lo * n + lo] - 2.0 * fit.cov[hi * n + lo];
    let spread = (fit.params[hi] - fit.params[lo]).exp();
    Some((spread, spread * var.max(0.0).sqrt(), pts.len()))
}

/// The mean Y_b of each series of panel `tag` (over its runs where Y_b is
/// finite), by series number.
fn series_mean_y_b(mr: &[(usize, MrRun)], runs: &[PlannedRun], tag: &str) -> BTreeMap<i64, f64> {
    let mut sums: BTreeMap<i64, (f64, usize)> = BTreeMap::new();
    for (k, m) in mr {
        if let Some(g) = runs[*k].def.tags.get(tag) {
            if m.y_b.v.is_finite() {
                let e = sums.entry(*g as i64).or_insert((0.0, 0));
                e.0 += m.y_b.v;
                e.1 += 1;
            }
        }
    }
    sums.into_iter()
        .map(|(g, (s, n))| (g, s / n as f64))
        .collect()
}

/// The spread max/min, over series, of the geometric mean of each series'
/// values at the keys (micro-rheometer amplitudes) every series shares, and
/// the number of shared keys (NaN with fewer than two series or no key).
fn ratio_spread(series: &BTreeMap<i64, BTreeMap<i64, f64>>) -> (f64, usize) {
    // a key is shared when every series has a finite, positive value there
    // (a run whose crossings were not found has no γ̇_b: NaN)
    let usable =
        |s: &BTreeMap<i64, f64>, a: &i64| s.get(a).is_some_and(|v| v.is_finite() && *v > 0.0);
    let common: Vec<i64> = series
        .values()
        .next()
        .map(|f| {
            f.keys()
                .filter(|a| series.values().all(|s| usable(s, a)))
                .copied()
                .collect()
        })
        .unwrap_or_default();
    let gm: Vec<f64> = series
        .values()
        .map(|s| (common.iter().map(|a| s[a].ln()).sum::<f64>() / common.len() as f64).exp())
        .collect();
    let spread = if gm.len() >= 2 && !common.is_empty() {
        gm.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            / gm.iter().copied().fold(f64::INFINITY, f64::min)
    } else {
        f64::NAN
    };
    (spread, common.len())
}

/// The exponential dependence on 1 − |Y_m| and the theory's χ² per run,
/// from the table's columns.
fn theory_numbers(cols: &[Vec<f64>], numbers: &mut Numbers) {
    let rows: Vec<_> = (0..cols[0].len())
        .filter(|&i| cols[10][i].abs() > 0.0 && cols[4][i].abs() < 1.0 && cols[9][i] > 0.0)
        .map(|i| {
            let r = cols[10][i].abs();
            let e = cols[9][i] / cols[7][i];
            (vec![1.0, 1.0 - cols[4][i].abs()], r.ln(), Some(e / r))
        })
        .collect();
    if let Some(f) = linear_lsq(&rows) {
        numbers.put(
            "log_slope_vs_1_minus_Ym",
            f.params[1],
            f.error(1),
            "d ln|gammadot_m/gammadot_b| / d(1 - |Y_m|) over all runs",
        );
    }
    let (mut s2, mut n) = (0.0, 0.0);
    for (((&r, &t), &em), &gb) in cols[10].iter().zip(&cols[11]).zip(&cols[9]).zip(&cols[7]) {
        let e = em / gb;
        if r.is_finite() && t.is_finite() && e > 0.0 {
            s2 += ((r - t) / e).powi(2);
            n += 1.0;
        }
    }
    numbers.put(
        "theory_chi2_per_run",
        s2 / n,
        0.0,
        "(ratio - theory)^2/err^2",
    );
    numbers.put("runs_used", n, 0.0, "");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn common_slope_spread_recovers_the_intercept_ratio() {
        // two series on one slope −3, intercepts ln 0.1 and ln 0.2: at equal
        // x they differ by a factor 2, whatever x each series was sampled at
        let mut pts = Vec::new();
        for (c, a, xs) in [
            (0, 0.1f64.ln(), [0.1, 0.3, 0.5]),
            (1, 0.2f64.ln(), [0.6, 0.8, 0.9]),
        ] {
            for x in xs {
                pts.push((c, x, a - 3.0 * x, 0.05));
            }
        }
        let (spread, err, n) = common_slope_spread(&pts, 2).unwrap();
        assert_eq!(n, 6);
        assert!((spread - 2.0).abs() < 1e-9, "{spread}");
        assert!(err > 0.0 && err.is_finite());
        assert!(common_slope_spread(&pts[..3], 1).is_none());
    }

    #[test]
    fn ratio_spread_skips_keys_where_a_series_has_no_value() {
        let s = |v: &[(i64, f64)]| v.iter().copied().collect::<BTreeMap<i64, f64>>();
        let mut m = BTreeMap::new();
        m.insert(0, s(&[(1, 1.0), (2, f64::NAN), (3, 4.0)]));
        m.insert(1, s(&[(1, 2.0), (2, 8.0), (3, 8.0)]));
        // key 2 is NaN in series 0: only keys 1 and 3 count, gm 2 against 4
        let (spread, n) = ratio_spread(&m);
        assert_eq!(n, 2);
        assert!((spread - 2.0).abs() < 1e-12, "{spread}");
    }

    #[test]
    fn ratio_spread_uses_the_shared_amplitudes_only() {
        let s = |v: &[(i64, f64)]| v.iter().copied().collect::<BTreeMap<i64, f64>>();
        let mut series = BTreeMap::new();
        series.insert(0, s(&[(1, 1.0), (2, 4.0), (3, 100.0)]));
        series.insert(1, s(&[(1, 2.0), (2, 8.0)]));
        // shared: amplitudes 1 and 2; geometric means 2 and 4
        let (spread, n) = ratio_spread(&series);
        assert_eq!(n, 2);
        assert!((spread - 2.0).abs() < 1e-12, "{spread}");
        series.remove(&1);
        assert!(ratio_spread(&series).0.is_nan());
    }
}
