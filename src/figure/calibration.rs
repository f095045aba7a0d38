//! `calibration`: simple shear (no body force, uniform τ and P) at several
//! wall speeds, frictional and frictionless. Each run gives one point
//! (I, μ = τ/P, φ, Z) averaged over the bulk bins (more than
//! [`BULK_MARGIN`] from the walls' grain centre lines); μ(I) is fitted
//! with the linear form μ_c + b I and with μ_c + (μ_2 − μ_c)/(1 + I_0/I),
//! both with parameter errors.
//!
//! Each series' μ_c (`mu_c_KIND`) is that of the μ_2 form when it has at
//! least 4 points, finite errors, an I_0 inside its search range and a
//! lower χ²/dof than the line; else the linear intercept.
//!
//! Runs of a simple-shear scenario (a Lees–Edwards box, no walls, see
//! `crate::simple_shear`) give whole-box points from their
//! `simple_shear.json`; they form their own series (`frictional_le`,
//! `frictionless_le`), fitted alike and written to
//! `calibration_simple_shear.csv`; the walled cells form `frictional_walled`
//! and `frictionless_walled` (`calibration.csv`).
//!
//! The μ_c used downstream (`mu_c_frictional`, `mu_c_frictionless`) is the
//! Lees–Edwards series' when it has one, else the walled one's: the paper's
//! μ_c is that of homogeneous simple shear, and the walled cell is not
//! homogeneous at low I — its walls fluidise the bulk, which then creeps
//! at τ/P below the local μ_c (measured 2026-12-18: the walled μ(I) lies
//! 0.02 under the Lees–Edwards one at I = 0.02, on it from I = 0.05; and
//! the ℓ(Y_b) of the `ell` figure diverges at μ_b = 0.269 ± 0.008, the
//! Lees–Edwards μ_c, not the walled 0.248; docs/reproduction.md).

use super::data::{Numbers, RunData, write_columns};
use super::{FigureName, FigureOptions, FigureOutput};
use crate::error::GrainsError;
use crate::plot::{Panel, PanelKind, Series, Style};
use crate::theory::fit::{fit_linear_rheology, fit_local};

/// Distance from the walls' grain centre lines left out of the bulk averages.
pub const BULK_MARGIN: f64 = 4.0;

/// One simple-shear point.
#[derive(Debug, Clone, Copy)]
pub struct ShearPoint {
    /// μ_p of the grains.
    pub mu_p: f64,
    /// Wall speed.
    pub speed: f64,
    /// Bulk I and its error.
    pub i: (f64, f64),
    /// Bulk τ/P and its error.
    pub mu: (f64, f64),
    /// Bulk φ and its error.
    pub phi: (f64, f64),
    /// Bulk Z (all grains, as in `fig1`) and its error.
    pub z: (f64, f64),
    /// A whole-box point of a Lees–Edwards simple-shear run (speed 0).
    pub lees_edwards: bool,
}

/// The point of a simple-shear (Lees–Edwards) run, from its
/// `simple_shear.json`.
fn le_point(dir: &std::path::Path, mu_p: f64) -> Result<ShearPoint, GrainsError> {
    let p = dir.join("simple_shear.json");
    let io = |m: String| GrainsError::Io {
        message: m,
        path: p.display().to_string(),
    };
    let text = std::fs::read_to_string(&p).map_err(|e| io(format!("cannot read: {e}")))?;
    let s: crate::simple_shear::SimpleShearSummary =
        serde_json::from_str(&text).map_err(|e| io(format!("cannot parse: {e}")))?;
    let m = |v: crate::simple_shear::observe::Measured| (v.value, v.error);
    Ok(ShearPoint {
        mu_p,
        speed: 0.0,
        i: m(s.inertial_number),
        mu: m(s.mu),
        phi: m(s.phi),
        z: m(s.z),
        lees_edwards: true,
    })
}

/// Mean of a column over bins, weighted by 1/σ², with the standard error
/// inflated by √(χ²/dof) when the bins scatter more than their errors.
pub fn bulk_mean(v: &[f64], e: &[f64], bins: &[usize]) -> (f64, f64) {
    let pts: Vec<(f64, f64)> = bins
        .iter()
        .filter(|&&k| v[k].is_finite() && e[k].is_finite() && e[k] > 0.0)
        .map(|&k| (v[k], e[k]))
        .collect();
    if pts.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let w: f64 = pts.iter().map(|p| 1.0 / (p.1 * p.1)).sum();
    let m = pts.iter().map(|p| p.0 / (p.1 * p.1)).sum::<f64>() / w;
    let chi2 = pts.iter().map(|p| ((p.0 - m) / p.1).powi(2)).sum::<f64>();
    let red = if pts.len() > 1 {
        chi2 / (pts.len() - 1) as f64
    } else {
        1.0
    };
    (m, (1.0 / w).sqrt() * red.max(1.0).sqrt())
}

/// Make the calibration figure.
pub fn make(opts: &FigureOptions) -> Result<FigureOutput, GrainsError> {
    super::per_seed(opts, FigureName::Calibration, |dir, runs, outcomes| {
        let mut pts = Vec::new();
        for (r, o) in runs.iter().zip(&outcomes) {
            if r.loaded.scenario.simple_shear.is_some() {
                pts.push(le_point(&o.dir, r.loaded.scenario.contact.friction)?);
                continue;
            }
            let d = RunData::read(&o.dir)?;
            let bins = d.inside(BULK_MARGIN);
            let m = |n: &str| bulk_mean(&d.col(n), &d.col(&format!("{n}_err")), &bins);
            pts.push(ShearPoint {
                mu_p: r.loaded.scenario.contact.friction,
                speed: r.loaded.scenario.walls.speed,
                i: m("I"),
                mu: m("mu_eff"),
                phi: m("phi"),
                z: m("Z"),
                lees_edwards: false,
            });
        }
        let mut numbers = Numbers::default();
        let mut panels = vec![
            Panel {
                title: "(a) μ(I) in simple shear".into(),
                xlabel: "I".into(),
                ylabel: "μ = τ/P".into(),
                log_x: true,
                ..Default::default()
            },
            Panel {
                title: "(b) φ(I)".into(),
                xlabel: "I".into(),
                ylabel: "φ".into(),
                log_x: true,
                ..Default::default()
            },
            Panel {
                title: "(c) Z(I), all grains".into(),
                xlabel: "I".into(),
                ylabel: "Z".into(),
                log_x: true,
                ..Default::default()
            },
        ];
        let mut csv_cols: Vec<Vec<f64>> = vec![Vec::new(); 10];
        let mut le_cols: Vec<Vec<f64>> = vec![Vec::new(); 10];
        for (c, (kind, frictional, le)) in [
            ("frictional", true, false),
            ("frictionless", false, false),
            ("frictional_le", true, true),
            ("frictionless_le", false, true),
        ]
        .into_iter()
        .enumerate()
        {
            let set: Vec<&ShearPoint> = pts
                .iter()
                .filter(|p| (p.mu_p > 0.0) == frictional && p.lees_edwards == le)
                .collect();
            if set.is_empty() {
                continue;
            }
            let cols = if le { &mut le_cols } else { &mut csv_cols };
            for p in &set {
                for (k, v) in [
                    p.mu_p, p.speed, p.i.0, p.i.1, p.mu.0, p.mu.1, p.phi.0, p.phi.1, p.z.0, p.z.1,
                ]
                .into_iter()
                .enumerate()
                {
                    cols[k].push(v);
                }
            }
            let fit_pts: Vec<(f64, f64, Option<f64>)> =
                set.iter().map(|p| (p.i.0, p.mu.0, Some(p.mu.1))).collect();
            let lin = fit_linear_rheology(&fit_pts);
            let law = fit_local(&fit_pts);
            let x = |f: fn(&ShearPoint) -> (f64, f64)| -> (Vec<f64>, Vec<f64>, Vec<f64>) {
                (
                    set.iter().map(|p| p.i.0).collect(),
                    set.iter().map(|p| f(p).0).collect(),
                    set.iter().map(|p| f(p).1).collect(),
                )
            };
            let (xi, mu, mue) = x(|p| p.mu);
            panels[0]
                .series
                .push(Series::points(kind, xi.clone(), mu, Some(mue), c + 1));
            let (_, phi, phie) = x(|p| p.phi);
            panels[1]
                .series
                .push(Series::points(kind, xi.clone(), phi, Some(phie), c + 1));
            let (_, z, ze) = x(|p| p.z);
            panels[2]
                .series
                .push(Series::points(kind, xi.clone(), z, Some(ze), c + 1));
            let (lo, hi) = xi
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
            let grid: Vec<f64> = (0..=60)
                .map(|k| (lo / 2.0) * ((hi * 2.0) / (lo / 2.0)).powf(k as f64 / 60.0))
                .collect();
            let mut mu_c = f64::NAN;
            let mut mu_c_err = f64::NAN;
            let mut source = "none";
            if let Some(l) = &lin {
                numbers.put(
                    &format!("lin_mu_c_{kind}"),
                    l.mu_c,
                    l.mu_c_err,
                    "linear fit mu_c + b I",
                );
                numbers.put(&format!("lin_b_{kind}"), l.b, l.b_err, "linear fit slope");
                numbers.put(&format!("lin_chi2_dof_{kind}"), l.chi2_dof, 0.0, "");
                panels[0].series.push(Series::line(
                    &format!("μc + bI: μc = {:.3}±{:.3}", l.mu_c, l.mu_c_err),
                    grid.clone(),
                    grid.iter().map(|&i| l.mu(i)).collect(),
                    Style::Dashed,
                    c + 1,
                ));
                mu_c = l.mu_c;
                mu_c_err = l.mu_c_err;
                source = "linear fit";
            }
            if let Some(f) = &law {
                numbers.put(
                    &format!("law_mu_c_{kind}"),
                    f.law.mu_c,
                    f.errors[0],
                    "mu_c + (mu_2 - mu_c)/(1 + I_0/I)",
                );
                numbers.put(&format!("law_mu_2_{kind}"), f.law.mu_2, f.errors[1], "");
                numbers.put(&format!("law_I_0_{kind}"), f.law.i0, f.errors[2], "");
                numbers.put(&format!("law_chi2_dof_{kind}"), f.chi2_dof, 0.0, "");
                panels[0].series.push(Series::line(
                    &format!("μ2 form: μc = {:.3}±{:.3}", f.law.mu_c, f.errors[0]),
                    grid.clone(),
                    grid.iter().map(|&i| f.law.mu(i)).collect(),
                    Style::Line,
                    c + 1,
                ));
                let better = lin.as_ref().is_none_or(|l| f.chi2_dof < l.chi2_dof);
                let inside = f.law.i0 > 1.01e-4 && f.law.i0 < 0.99e2;
                // three parameters: at least two degrees of freedom before
                // its χ²/dof is compared with the line's (with one, the
                // choice is a coin toss: the quick frictional series of 4
                // points took μ_c = 0.185 ± 0.046 from it on 2026-12-22,
                // against 0.250 ± 0.013 from the line and 0.264 from the
                // Lees–Edwards series)
                let dof_ok = set.len() >= 5;
                if dof_ok && f.errors.iter().all(|e| e.is_finite()) && inside && better {
                    mu_c = f.law.mu_c;
                    mu_c_err = f.errors[0];
                    source = "mu_2 form";
                }
            }
            let series = if le {
                kind.to_string()
            } else {
                format!("{kind}_walled")
            };
            numbers.put(&format!("mu_c_{series}"), mu_c, mu_c_err, source);
            numbers.put(&format!("points_{kind}"), set.len() as f64, 0.0, "");
        }
        downstream_mu_c(&mut numbers);
        let csv = dir.join("calibration.csv");
        write_columns(
            &csv,
            "simple shear: bulk averages per run (errors: weighted standard errors of the bulk bins)\n\
         units: speed sqrt(P/rho); I, mu, phi dimensionless; Z contacts/grain",
            &[
                "mu_p", "speed", "I", "I_err", "mu", "mu_err", "phi", "phi_err", "Z", "Z_err",
            ],
            &csv_cols,
        )?;
        let mut csvs = vec![csv];
        if !le_cols[0].is_empty() {
            let csv = dir.join("calibration_simple_shear.csv");
            write_columns(
                &csv,
                "simple shear in a Lees–Edwards box (no walls): whole-box averages per run (errors: block errors)\n\
                 units: speed 0 (none); I, mu, phi dimensionless; Z contacts/grain",
                &[
                    "mu_p", "speed", "I", "I_err", "mu", "mu_err", "phi", "phi_err", "Z", "Z_err",
                ],
                &le_cols,
            )?;
            csvs.push(csv);
        }
        let panels: Vec<PanelKind> = panels.into_iter().map(PanelKind::Plot).collect();
        FigureOutput::finish(
            dir,
            FigureName::Calibration,
            &panels,
            (3, (1500, 500)),
            csvs,
            numbers,
            outcomes,
        )
    })
}

/// Put the μ_c used downstream (`mu_c_frictional`, `mu_c_frictionless`):
/// the Lees–Edwards series' (`mu_c_KIND_le`) where it is finite, else the
/// walled series' (`mu_c_KIND_walled`); the note says which.
fn downstream_mu_c(numbers: &mut Numbers) {
    for kind in ["frictional", "frictionless"] {
        let le = numbers
            .get(&format!("mu_c_{kind}_le"))
            .filter(|v| v.v.is_finite());
        let (v, note) = match le {
            Some(v) => (v, "the Lees-Edwards series' (homogeneous simple shear)"),
            None => match numbers.get(&format!("mu_c_{kind}_walled")) {
                Some(v) => (v, "the walled series' (no Lees-Edwards points)"),
                None => continue,
            },
        };
        numbers.put(&format!("mu_c_{kind}"), v.v, v.e, note);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn downstream_mu_c_prefers_the_lees_edwards_series() {
        let mut n = Numbers::default();
        n.put("mu_c_frictional_walled", 0.248, 0.003, "");
        n.put("mu_c_frictional_le", 0.264, 0.002, "");
        n.put("mu_c_frictionless_walled", 0.118, 0.004, "");
        n.put("mu_c_frictionless_le", f64::NAN, f64::NAN, "");
        downstream_mu_c(&mut n);
        let f = n.get("mu_c_frictional").unwrap();
        assert_eq!((f.v, f.e), (0.264, 0.002));
        // a Lees–Edwards fit that failed falls back on the walled one
        let g = n.get("mu_c_frictionless").unwrap();
        assert_eq!((g.v, g.e), (0.118, 0.004));
        // neither series: nothing put
        let mut empty = Numbers::default();
        downstream_mu_c(&mut empty);
        assert!(empty.get("mu_c_frictional").is_none());
    }
}
