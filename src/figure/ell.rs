//! `ell` (supplement, Fig. "relaxation length"): cells without a
//! micro-rheometer at several buffer amplitudes, so several bulk yield
//! parameters Y_b < 1. In each run where |Y| crosses 1 on both sides, γ̇(z)
//! is fitted with a e^{z/ℓ} + b e^{−z/ℓ} where the stress is homogeneous,
//! |z| < H − H_g/2 − 3σ (outside the buffer layers; the routine and region
//! of the `Rheology` observable, weighted, ℓ error from the χ² profile),
//! and Y_b is the inverse-variance mean of Y over the same region. Fits
//! with χ²/dof > 3 are counted (`poor_ell_fits`), flagged in `ell.csv` and
//! warned about in the log. From the (Y_b, ℓ) pairs:
//!
//! * ν of the near-yield law ℓ = d √ν |1 − Y_b|^(−1/2) (χ = ν κ);
//! * the free exponent β of ℓ ∝ (1 − Y_b)^β (the paper: −1/2);
//! * the calibrated χ(κ) = ν κ + ν₂ κ|κ| through χ⁻¹(1 − |Y|) = d²/ℓ², with
//!   at least 4 points; it is the one used downstream (`nu_used`,
//!   `nu2_used`) when ν₂ differs from 0 by more than twice its error,
//!   else the linear χ;
//! * with μ_c left free, the μ_b = τ/P at which ℓ diverges and the ν that
//!   goes with it ([`fit_ell_divergence`]: `mu_c_from_ell`,
//!   `nu_free_mu_c`), a check of the calibrated μ_c.

use super::data::{Numbers, RunData, Val, homogeneous_half_width, write_columns};
use super::{FigureName, FigureOptions, FigureOutput, calibration_for};
use crate::error::GrainsError;
use crate::observe::fits::POOR_CHI2_DOF;
use crate::observe::rheology::buffer_geometry;
use crate::plot::{Panel, PanelKind, Series, Style};
use crate::theory::NonLocal;
use crate::theory::fit::{ChiFit, Fitted, fit_chi, fit_ell_divergence, linear_lsq};

/// Distance from the walls' grain centre lines left out of the analysis.
pub const MARGIN: f64 = 2.0;

/// Inverse-variance mean of `y` (errors `e`) over the bins with |z| < `z_max`.
fn mean_in(z: &[f64], y: &[f64], e: &[f64], z_max: f64) -> Val {
    let (mut s, mut w) = (0.0, 0.0);
    for k in 0..z.len() {
        if z[k].abs() < z_max && y[k].is_finite() && e[k] > 0.0 {
            let wk = 1.0 / (e[k] * e[k]);
            s += wk * y[k];
            w += wk;
        }
    }
    if w > 0.0 {
        Val {
            v: s / w,
            e: (1.0 / w).sqrt(),
        }
    } else {
        Val {
            v: f64::NAN,
            e: f64::NAN,
        }
    }
}

/// Make the ℓ(Y_b) figure and the calibration of χ.
pub fn make(opts: &FigureOptions) -> Result<FigureOutput, GrainsError> {
    let cal = calibration_for(opts)?;
    super::per_seed(opts, FigureName::Ell, |dir, runs, outcomes| {
        let mut numbers = Numbers::default();
        let mut pts = Vec::new();
        let mut mu_pts = Vec::new();
        let mut cols: Vec<Vec<f64>> = vec![Vec::new(); 10];
        let mut poor = 0;
        for (r, o) in runs.iter().zip(&outcomes) {
            let d = RunData::read(&o.dir)?;
            let a = d.analyse(cal.mu_c(r.loaded.scenario.contact.friction), MARGIN);
            let [z0, z1] = a.z_b;
            // the homogeneous region, outside the buffer layers
            let z_max = homogeneous_half_width(
                d.half_gap(),
                buffer_geometry(&r.loaded.scenario.forcing),
                MARGIN,
            );
            let y_b = mean_in(&d.z, &a.y, &a.y_err, z_max);
            // ℓ is the bulk's below yield: fitted over the homogeneous
            // region when Y crosses 1 on both sides, or when the bulk's Y_b
            // is below 1 though the crossings lie in the buffers, outside
            // the analysed region (the quick cells at f̂_z = 0.30, 0.45 on
            // 2026-12-22: Y_b = 0.79, 0.72, no crossing within 2 d of the
            // walls)
            let below = z0 < z1 || (y_b.v.is_finite() && y_b.v < 1.0);
            let fit = if below { d.fit_ell(z_max) } else { None };
            let (ell, ell_e, chi2) = fit.map_or((f64::NAN, f64::NAN, f64::NAN), |f| {
                (f.ell, f.ell_err, f.chi2_dof)
            });
            if fit.is_some_and(|f| f.poor()) {
                poor += 1;
                (opts.log)(&format!(
                    "warning: ell fit of run `{}` has chi2/dof = {chi2:.2} > {POOR_CHI2_DOF}: \
                 a e^(z/l) + b e^(-z/l) does not describe its shear-rate profile within the errors",
                    r.folder
                ));
            }
            numbers.put(&format!("{}_Y_b", r.def.name), y_b.v, y_b.e, "");
            numbers.put(&format!("{}_ell", r.def.name), ell, ell_e, "d");
            numbers.put(
                &format!("{}_ell_chi2_dof", r.def.name),
                chi2,
                0.0,
                "of the relaxation fit",
            );
            for (k, v) in [
                r.def.set.buffer_amplitude.unwrap_or(f64::NAN),
                y_b.v,
                y_b.e,
                ell,
                ell_e,
                a.gammadot_b,
                0.5 * (z1 - z0),
                z_max,
                chi2,
                if fit.is_some_and(|f| f.poor()) {
                    1.0
                } else {
                    0.0
                },
            ]
            .into_iter()
            .enumerate()
            {
                cols[k].push(v);
            }
            if y_b.v.abs() < 1.0 && ell.is_finite() && ell_e.is_finite() {
                pts.push((y_b.v, ell, ell_e));
            }
            if ell.is_finite() && ell_e.is_finite() {
                let mu_c = cal.mu_c(r.loaded.scenario.contact.friction);
                mu_pts.push((y_b.v.abs() * mu_c, ell, ell_e));
            }
        }
        let fits = chi_fits(&pts, poor, &mut numbers);
        divergence_numbers(&mu_pts, &mut numbers);
        let (panel, log_panel, csv_lines, header) = ell_panels(&pts, &fits);
        let csv = dir.join("ell.csv");
        write_columns(
            &csv,
            "per run: buffer amplitude, bulk Y_b (calibrated mu_c, over |z| < z_max) and error, ell and error (d, \
         fitted over |z| < z_max), gammadot_b, z_b (d), z_max = H - H_g/2 - 3 sigma (d), chi2/dof of the fit, \
         poor_fit = 1 when chi2/dof > 3",
            &[
                "buffer_amplitude",
                "Y_b",
                "Y_b_err",
                "ell",
                "ell_err",
                "gammadot_b",
                "z_b",
                "z_max",
                "ell_chi2_dof",
                "poor_fit",
            ],
            &cols,
        )?;
        let curves = dir.join("ell_theory.csv");
        write_columns(&curves, "theory curves ell(Y) in d", &header, &csv_lines)?;
        FigureOutput::finish(
            dir,
            FigureName::Ell,
            &[PanelKind::Plot(panel), PanelKind::Plot(log_panel)],
            (2, (1400, 560)),
            vec![csv, curves],
            numbers,
            outcomes,
        )
    })
}

/// The numbers of ℓ's divergence with μ_c left free ([`fit_ell_divergence`]
/// on the (μ_b, ℓ, error) points).
fn divergence_numbers(mu_pts: &[(f64, f64, f64)], numbers: &mut Numbers) {
    if let Some(f) = fit_ell_divergence(mu_pts) {
        numbers.put(
            "mu_c_from_ell",
            f.mu_c,
            f.mu_c_err,
            "mu_b = tau/P at which ell diverges (d^2/ell^2 linear in mu_b, mu_c free)",
        );
        numbers.put(
            "nu_free_mu_c",
            f.nu,
            f.nu_err,
            "nu of the same fit (no calibrated mu_c)",
        );
        numbers.put("divergence_chi2_dof", f.chi2_dof, 0.0, "");
    }
}

/// The fits of ℓ(Y_b): the linear χ (ν), the quadratic one (ν, ν₂, from
/// four points), the free exponent of 1 − Y_b.
struct ChiFits {
    lin: Option<ChiFit>,
    quad: Option<ChiFit>,
    expo: Option<Fitted>,
}

/// The [`ChiFits`] of the (Y_b, ℓ, error) points below yield, and their
/// numbers (with the χ that fig2 and fig3 use, and the count of `poor` fits).
fn chi_fits(pts: &[(f64, f64, f64)], poor: usize, numbers: &mut Numbers) -> ChiFits {
    let fp: Vec<(f64, f64, Option<f64>)> = pts.iter().map(|&(y, l, e)| (y, l, Some(e))).collect();
    let lin = fit_chi(&fp, false);
    let quad = if fp.len() >= 4 {
        fit_chi(&fp, true)
    } else {
        None
    };
    // free exponent: ln ℓ = c + β ln(1 − Y_b)
    let expo = linear_lsq(
        &pts.iter()
            .map(|&(y, l, e)| (vec![1.0, (1.0 - y).ln()], l.ln(), Some(e / l)))
            .collect::<Vec<_>>(),
    );
    let mut used = NonLocal::linear(f64::NAN);
    if let Some(l) = &lin {
        numbers.put(
            "nu",
            l.chi.nu,
            l.nu_err,
            "chi = nu kappa: ell = d sqrt(nu) (1 - Y_b)^(-1/2)",
        );
        numbers.put("nu_chi2_dof", l.chi2_dof, 0.0, "");
        used = l.chi;
    }
    if let Some(q) = &quad {
        numbers.put(
            "quad_nu",
            q.chi.nu,
            q.nu_err,
            "chi = nu kappa + nu2 kappa|kappa|",
        );
        numbers.put("quad_nu2", q.chi.nu2, q.nu2_err, "");
        numbers.put("quad_chi2_dof", q.chi2_dof, 0.0, "");
        if q.chi.nu2.abs() > 2.0 * q.nu2_err && q.chi.relaxation_length(0.0).is_some() {
            used = q.chi;
        }
    }
    if let Some(f) = &expo {
        numbers.put(
            "exponent",
            f.params[1],
            f.error(1),
            "ell ~ (1 - Y_b)^exponent (paper: -1/2)",
        );
    }
    numbers.put(
        "poor_ell_fits",
        poor as f64,
        0.0,
        "runs whose relaxation fit has chi2/dof > 3",
    );
    numbers.put(
        "points",
        pts.len() as f64,
        0.0,
        "(Y_b, ell) pairs below yield",
    );
    numbers.put("nu_used", used.nu, 0.0, "the chi used by fig2 and fig3");
    numbers.put("nu2_used", used.nu2, 0.0, "");
    ChiFits { lin, quad, expo }
}

/// The two panels (ℓ against Y_b, and log–log against 1 − Y_b) with the
/// points and the fitted curves, and the theory curves' columns and header.
fn ell_panels(
    pts: &[(f64, f64, f64)],
    fits: &ChiFits,
) -> (Panel, Panel, Vec<Vec<f64>>, Vec<&'static str>) {
    let ChiFits { lin, quad, expo } = fits;
    let mut y_grid = Vec::new();
    let (ylo, yhi) = pts
        .iter()
        .fold((1.0f64, -1.0f64), |(a, b), p| (a.min(p.0), b.max(p.0)));
    for k in 0..=100 {
        let y = (ylo - 0.1).max(-0.99)
            + ((yhi + 0.04).min(0.995) - (ylo - 0.1).max(-0.99)) * k as f64 / 100.0;
        y_grid.push(y);
    }
    let mut panel = Panel {
        title: "Relaxation length against the bulk yield parameter".into(),
        xlabel: "Yb".into(),
        ylabel: "ℓ / d".into(),
        ..Default::default()
    };
    let mut log_panel = Panel {
        title: "log–log: slope −1/2 expected".into(),
        xlabel: "1 − Yb".into(),
        ylabel: "ℓ / d".into(),
        log_x: true,
        log_y: true,
        ..Default::default()
    };
    let (py, pl, pe): (Vec<f64>, Vec<f64>, Vec<f64>) = (
        pts.iter().map(|p| p.0).collect(),
        pts.iter().map(|p| p.1).collect(),
        pts.iter().map(|p| p.2).collect(),
    );
    panel.series.push(Series::points(
        "simulation",
        py.clone(),
        pl.clone(),
        Some(pe.clone()),
        0,
    ));
    log_panel.series.push(Series::points(
        "simulation",
        py.iter().map(|y| 1.0 - y).collect(),
        pl,
        Some(pe),
        0,
    ));
    let mut csv_lines = vec![y_grid.clone()];
    let mut header = vec!["Y"];
    if let Some(l) = &lin {
        let v: Vec<f64> = y_grid
            .iter()
            .map(|&y| l.chi.relaxation_length_near_yield(y))
            .collect();
        let label = format!("d√ν |1−Yb|^(−1/2), ν = {:.2} ± {:.2}", l.chi.nu, l.nu_err);
        panel.series.push(Series::line(
            &label,
            y_grid.clone(),
            v.clone(),
            Style::Line,
            1,
        ));
        log_panel.series.push(Series::line(
            &label,
            y_grid.iter().map(|y| 1.0 - y).collect(),
            v.clone(),
            Style::Line,
            1,
        ));
        csv_lines.push(v);
        header.push("ell_nu_limit");
    }
    if let Some(q) = &quad {
        let v: Vec<f64> = y_grid
            .iter()
            .map(|&y| q.chi.relaxation_length(y).unwrap_or(f64::NAN))
            .collect();
        panel.series.push(Series::line(
            &format!(
                "calibrated χ: ν = {:.2}, ν2 = {:.2} ± {:.2}",
                q.chi.nu, q.chi.nu2, q.nu2_err
            ),
            y_grid.clone(),
            v.clone(),
            Style::Dashed,
            2,
        ));
        csv_lines.push(v);
        header.push("ell_calibrated_chi");
    }
    if let Some(f) = &expo {
        let (c, b) = (f.params[0], f.params[1]);
        log_panel.series.push(Series::line(
            &format!("free fit: exponent {:.2} ± {:.2}", b, f.error(1)),
            y_grid.iter().map(|y| 1.0 - y).collect(),
            y_grid
                .iter()
                .map(|y| (c + b * (1.0 - y).ln()).exp())
                .collect(),
            Style::Dashed,
            3,
        ));
    }
    (panel, log_panel, csv_lines, header)
}
