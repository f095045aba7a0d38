//! `fig1`: δZ(z) for frictionless (c) and frictional (d) grains at two bulk
//! yield parameters Y_b each, with A cosh(z/ξ) fitted over the bins more
//! than [`MARGIN`] from the walls. δZ is counted with the mean contact
//! number Z of all grains (the paper's definition: δZ = 4 − Z, 3 + ζ − Z);
//! the `Rheology` observable's `dZ` column removes rattlers first, which in
//! these flowing, hypostatic packings strips most grains (rattler fraction
//! up to 1 in frictionless bins), so it is only reported as a number. Y_b = τ/(μ_c P) in the bulk with the
//! calibrated μ_c (labels only: δZ and its fit do not depend on μ_c).
//! Runs are told apart by their μ_p (frictional when > 0).

use super::data::{Numbers, RunData, write_text};
use super::{FigureName, FigureOptions, FigureOutput, calibration_for};
use crate::error::GrainsError;
use crate::observe::fits::fit_cosh;
use crate::plot::{Panel, PanelKind, Series, Style};

/// Distance from the walls' grain centre lines left out of the profiles.
pub const MARGIN: f64 = 2.0;

/// Make Fig. 1(c–d).
pub fn make(opts: &FigureOptions) -> Result<FigureOutput, GrainsError> {
    let cal = calibration_for(opts)?;
    super::per_seed(opts, FigureName::Fig1, |dir, runs, outcomes| {
        let mut numbers = Numbers::default();
        let mut panels = [
            Panel {
                title: "(c) frictionless".into(),
                xlabel: "z / d".into(),
                ylabel: "δZ = 4 − Z".into(),
                ..Default::default()
            },
            Panel {
                title: "(d) frictional (μp = 0.4)".into(),
                xlabel: "z / d".into(),
                ylabel: "δZ = 3 + ζ − Z".into(),
                ..Default::default()
            },
        ];
        let mut csv = String::from(
            "# delta Z profiles (rattlers removed) and the A cosh(z/xi) fits; z from the cell centre in d\n\
         run,mu_p,Y_b,z,dZ,dZ_err,fit\n",
        );
        let mut count = [0usize; 2];
        let mut all_pos = (0usize, 0usize);
        for (r, o) in runs.iter().zip(&outcomes) {
            let d = RunData::read(&o.dir)?;
            let mu_p = r.loaded.scenario.contact.friction;
            let fr = usize::from(mu_p > 0.0);
            let a = d.analyse(cal.mu_c(mu_p), MARGIN);
            let bins = d.inside(MARGIN);
            // δZ from the contact number of all grains (the paper's Z):
            // frictionless 4 − Z, frictional 3 + ζ − Z
            let (zc, zce, zeta, zetae) =
                (d.col("Z"), d.col("Z_err"), d.col("zeta"), d.col("zeta_err"));
            let dz: Vec<f64> = (0..d.z.len())
                .map(|k| {
                    if fr == 1 {
                        3.0 + zeta[k] - zc[k]
                    } else {
                        4.0 - zc[k]
                    }
                })
                .collect();
            let dze: Vec<f64> = (0..d.z.len())
                .map(|k| {
                    if fr == 1 {
                        zce[k].hypot(zetae[k])
                    } else {
                        zce[k]
                    }
                })
                .collect();
            let dz_nr = d.col("dZ");
            let z: Vec<f64> = bins.iter().map(|&k| d.z[k]).collect();
            let y: Vec<f64> = bins.iter().map(|&k| dz[k]).collect();
            let ye: Vec<f64> = bins.iter().map(|&k| dze[k]).collect();
            let fit = fit_cosh(&z, &y, 0.1, 1.0e3);
            let fitted: Vec<f64> = z.iter().map(|&z| fit.a * (z / fit.xi).cosh()).collect();
            let pos = y.iter().filter(|v| v.is_finite() && **v > 0.0).count();
            let fin = y.iter().filter(|v| v.is_finite()).count();
            all_pos.0 += pos;
            all_pos.1 += fin;
            let c = 1 + count[fr];
            count[fr] += 1;
            let label = format!("Yb = {:.2}", a.y_b.v);
            panels[fr].series.push(Series::points(
                &label,
                z.clone(),
                y.clone(),
                Some(ye.clone()),
                c,
            ));
            panels[fr].series.push(Series::line(
                &format!("A cosh(z/ξ): A = {:.3}, ξ = {:.1}", fit.a, fit.xi),
                z.clone(),
                fitted.clone(),
                Style::Line,
                c,
            ));
            for k in 0..z.len() {
                csv.push_str(&format!(
                    "{},{mu_p},{:.5},{:.4},{:.6e},{:.3e},{:.6e}\n",
                    r.def.name, a.y_b.v, z[k], y[k], ye[k], fitted[k]
                ));
            }
            let n = &r.def.name;
            numbers.put(
                &format!("{n}_Y_b"),
                a.y_b.v,
                a.y_b.e,
                "bulk Y with the calibrated mu_c",
            );
            numbers.put(&format!("{n}_A"), fit.a, 0.0, "cosh fit amplitude");
            numbers.put(&format!("{n}_xi"), fit.xi, 0.0, "cosh fit length (d)");
            numbers.put(
                &format!("{n}_dZ_min"),
                y.iter()
                    .copied()
                    .filter(|v| v.is_finite())
                    .fold(f64::INFINITY, f64::min),
                0.0,
                "smallest dZ over the profile",
            );
            let nr: Vec<f64> = bins
                .iter()
                .map(|&k| dz_nr[k])
                .filter(|v| v.is_finite())
                .collect();
            numbers.put(
                &format!("{n}_dZ_nr_mean"),
                nr.iter().sum::<f64>() / nr.len().max(1) as f64,
                0.0,
                "mean over the bins of dZ without rattlers (the Rheology column dZ)",
            );
            numbers.put(
                &format!("{n}_dZ_nr_bins"),
                nr.len() as f64,
                0.0,
                "bins where dZ without rattlers is defined",
            );
            numbers.put(
                &format!("{n}_dZ_positive_fraction"),
                pos as f64 / fin.max(1) as f64,
                0.0,
                "fraction of bins with dZ > 0",
            );
        }
        numbers.put(
            "dZ_positive_fraction",
            all_pos.0 as f64 / all_pos.1.max(1) as f64,
            0.0,
            "all runs",
        );
        let csv_path = dir.join("fig1.csv");
        write_text(&csv_path, &csv)?;
        let panels: Vec<PanelKind> = panels.into_iter().map(PanelKind::Plot).collect();
        FigureOutput::finish(
            dir,
            FigureName::Fig1,
            &panels,
            (2, (1400, 560)),
            vec![csv_path],
            numbers,
            outcomes,
        )
    })
}
