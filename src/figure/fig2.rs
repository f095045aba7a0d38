//! `fig2`: the micro-rheometer cell. (b) Y(z) = τ/(μ_c P), (c) the velocity
//! u(z)/(γ̇_b d) and (d) |γ̇(z)|/γ̇_b, with the theory's prediction: the 1D
//! solver of the linearised non-local relation fed with the measured
//! (imposed) Y(z) and P(z) between the points z_b where |Y| crosses 1,
//! I(z_b) from the measured γ̇_b there, μ_c and χ from the calibration
//! figures. Nothing is fitted. The velocity offset u(0) is a gauge (the
//! relation gives γ̇): theory and data are both drawn from u(0) = 0.
//!
//! Also the analytic step solution (supplement): γ̇_m/γ̇_b =
//! 1/ratio(H_m, H_b, ℓ(Y_b), ℓ(Y_m)) with H_b = (z_b,top − z_b,bottom)/2 − H_m.
//!
//! And the same solver started where the stress becomes homogeneous,
//! |z| = z_h = H − H_g/2 − 3σ (the `ell` figure's fit region), with the
//! measured I there (`gammadot_m_solver_homogeneous`, dashed): the
//! linearised relation holds where γ̇ is small and P uniform, which the
//! Y = 1 crossings, inside the buffer layers, are not. It is a second
//! prediction with no adjustable parameter, not a replacement of the
//! paper's protocol; both are reported.

use super::data::{Numbers, RunData, homogeneous_half_width, write_columns};
use super::{FigureName, FigureOptions, FigureOutput, calibration_for, chi_for};
use crate::error::GrainsError;
use crate::observe::fits::interpolate;
use crate::observe::rheology::buffer_geometry;
use crate::plot::{Panel, PanelKind, Series, Style};
use crate::scenario::{Forcing, Scenario};
use crate::theory::NonLocal;
use crate::theory::micro_rheometer::MicroRheometer;
use crate::theory::solver::solve_profile;

/// Distance from the walls' grain centre lines left out of the analysis.
pub const MARGIN: f64 = 2.0;

/// H_m of a scenario's micro-rheometer (None without one).
pub fn half_height(s: &Scenario) -> Option<f64> {
    s.forcing.iter().find_map(|f| match f {
        Forcing::MicroRheometer { half_height, .. } => Some(*half_height),
        _ => None,
    })
}

/// The measured and predicted quantities of one micro-rheometer run.
#[derive(Debug, Clone)]
pub struct MrRun {
    /// The data.
    pub data: RunData,
    /// Analysis with μ_c.
    pub a: super::data::Analysis,
    /// H_m.
    pub h_m: f64,
    /// H_b = half distance between the crossings − H_m.
    pub h_b: f64,
    /// Y inside the band (inverse-variance mean over |z| ≤ H_m − 1).
    pub y_m: super::data::Val,
    /// Y outside the band, inside the crossings.
    pub y_b: super::data::Val,
    /// γ̇ at the centre (mean over |z| ≤ 1) and error.
    pub gammadot_m: super::data::Val,
    /// The analytic step solution (None when |Y_b| or |Y_m| ≥ 1).
    pub step: Option<MicroRheometer>,
}

/// Analyse a micro-rheometer run.
pub fn analyse_mr(d: RunData, mu_c: f64, h_m: f64) -> MrRun {
    let a = d.analyse(mu_c, MARGIN);
    let [z0, z1] = a.z_b;
    let mean = |keep: &dyn Fn(f64) -> bool, v: &[f64], e: &[f64]| {
        let bins: Vec<usize> = (0..d.z.len()).filter(|&k| keep(d.z[k])).collect();
        let (m, s) = super::calibration::bulk_mean(v, e, &bins);
        super::data::Val { v: m, e: s }
    };
    let y_m = mean(&|z: f64| z.abs() <= h_m - 1.0, &a.y, &a.y_err);
    let y_b = mean(
        &|z: f64| z.abs() >= h_m + 1.0 && z > z0 + 1.0 && z < z1 - 1.0,
        &a.y,
        &a.y_err,
    );
    let gd = d.col("gammadot");
    let gde = d.col("gammadot_err");
    let gammadot_m = mean(&|z: f64| z.abs() <= 1.0, &gd, &gde);
    let h_b = 0.5 * (z1 - z0) - h_m;
    MrRun {
        data: d,
        a,
        h_m,
        h_b,
        y_m,
        y_b,
        gammadot_m,
        step: None,
    }
}

impl MrRun {
    /// Attach the analytic step solution under χ.
    pub fn with_theory(mut self, chi: &NonLocal) -> Self {
        self.step = MicroRheometer::from_yield(chi, self.y_b.v, self.y_m.v, self.h_m, self.h_b);
        self
    }

    /// Predicted γ̇_m/γ̇_b of the step solution, signed like Y_m.
    pub fn predicted_ratio(&self) -> f64 {
        self.step
            .map_or(f64::NAN, |m| self.y_m.v.signum() / m.ratio())
    }
}

/// Make Fig. 2.
pub fn make(opts: &FigureOptions) -> Result<FigureOutput, GrainsError> {
    let cal = calibration_for(opts)?;
    let chi = chi_for(opts)?;
    super::per_seed(opts, FigureName::Fig2, |dir, runs, outcomes| {
        let (r, o) = (&runs[0], &outcomes[0]);
        let h_m = half_height(&r.loaded.scenario).ok_or_else(|| GrainsError::Invalid {
            origin: r.loaded.origin.clone(),
            field: "forcing".into(),
            position: r.loaded.position_of("forcing"),
            message: "fig2 needs a MicroRheometer forcing".into(),
        })?;
        let mu_c = cal.mu_c(r.loaded.scenario.contact.friction);
        let m = analyse_mr(RunData::read(&o.dir)?, mu_c, h_m).with_theory(&chi);
        let d = &m.data;
        let [z0, z1] = m.a.z_b;
        let mut numbers = Numbers::default();
        numbers.put("mu_c", mu_c, 0.0, "from the calibration figure");
        numbers.put("nu", chi.nu, 0.0, "from the ell figure");
        numbers.put("nu2", chi.nu2, 0.0, "from the ell figure");
        numbers.put("Y_b", m.y_b.v, m.y_b.e, "");
        numbers.put("Y_m", m.y_m.v, m.y_m.e, "");
        numbers.put("H_m", m.h_m, 0.0, "d");
        numbers.put("H_b", m.h_b, 0.0, "d");
        numbers.put("gammadot_b", m.a.gammadot_b, 0.0, "sqrt(P/rho)/d");
        numbers.put(
            "gammadot_m",
            m.gammadot_m.v,
            m.gammadot_m.e,
            "measured at the centre",
        );
        numbers.put(
            "gammadot_m_step_theory",
            m.predicted_ratio() * m.a.gammadot_b,
            0.0,
            "analytic step solution (full H_b form)",
        );
        let z = &d.z;
        let inside = d.inside(MARGIN);
        let sel = |v: &[f64]| -> Vec<f64> { inside.iter().map(|&k| v[k]).collect() };
        let zi = sel(z);
        let gb = m.a.gammadot_b;
        let u = d.col("u");
        let u0 = interpolate(z, &u, 0.0);
        let gd = d.col("gammadot");
        let gde = d.col("gammadot_err");
        let ue = d.col("u_err");
        let p = d.col("P");
        let mut panels = vec![
            Panel {
                title: "(b) yield parameter".into(),
                xlabel: "z / d".into(),
                ylabel: "Y = τ/(μc P)".into(),
                ..Default::default()
            },
            Panel {
                title: "(c) velocity".into(),
                xlabel: "z / d".into(),
                ylabel: "(u − u(0)) / (γdot_b d)".into(),
                ..Default::default()
            },
            Panel {
                title: "(d) shear rate".into(),
                xlabel: "z / d".into(),
                ylabel: "|γdot| / γdot_b".into(),
                log_y: true,
                ..Default::default()
            },
        ];
        panels[0].series.push(Series::points(
            "simulation",
            zi.clone(),
            sel(&m.a.y),
            Some(sel(&m.a.y_err)),
            0,
        ));
        panels[1].series.push(Series::points(
            "simulation",
            zi.clone(),
            sel(&u).iter().map(|v| (v - u0) / gb).collect(),
            Some(sel(&ue).iter().map(|v| v / gb).collect()),
            0,
        ));
        panels[2].series.push(Series::points(
            "simulation",
            zi.clone(),
            sel(&gd).iter().map(|v| v.abs() / gb).collect(),
            Some(sel(&gde).iter().map(|v| v / gb).collect()),
            0,
        ));
        let mut cols = vec![
            zi.clone(),
            sel(&m.a.y),
            sel(&u).iter().map(|v| v - u0).collect(),
            sel(&gd),
            sel(&gde),
        ];
        let mut header = vec!["z", "Y", "u_minus_u0", "gammadot", "gammadot_err"];
        if z0 < z1 && gb.is_finite() {
            // the measured Y(z) and P(z) as the imposed fields (linear interpolation)
            let ya = m.a.y.clone();
            let yf = |q: f64| interpolate(z, &ya, q).clamp(-0.999, 0.999);
            let pf = |q: f64| interpolate(z, &p, q);
            let rho = r.loaded.scenario.grains.density;
            let dd = r.loaded.scenario.grains.diameter;
            let i_at = |q: f64| interpolate(z, &gd, q).abs() * dd / (pf(q) / rho).sqrt();
            let sp = solve_profile(
                &chi,
                yf,
                pf,
                rho,
                dd,
                (z0, z1),
                (i_at(z0), i_at(z1)),
                800,
                (0.0, 0.0),
            );
            numbers.put(
                "gammadot_m_solver",
                interpolate(&sp.z, &sp.gammadot, 0.0),
                0.0,
                "1D solver on the measured Y(z)",
            );
            // the same from the edges of the homogeneous region
            let z_h = homogeneous_half_width(
                d.half_gap(),
                buffer_geometry(&r.loaded.scenario.forcing),
                MARGIN,
            );
            if z_h > h_m + 1.0 && -z_h > z0 && z_h < z1 {
                let sh = solve_profile(
                    &chi,
                    yf,
                    pf,
                    rho,
                    dd,
                    (-z_h, z_h),
                    (i_at(-z_h), i_at(z_h)),
                    800,
                    (0.0, 0.0),
                );
                numbers.put(
                    "gammadot_m_solver_homogeneous",
                    interpolate(&sh.z, &sh.gammadot, 0.0),
                    0.0,
                    "1D solver on the measured Y(z), from the measured I at |z| = z_h (homogeneous region)",
                );
                numbers.put("z_h", z_h, 0.0, "d: H - H_g/2 - 3 sigma");
                let bins = (
                    z.as_slice(),
                    gd.as_slice(),
                    gde.as_slice(),
                    inside.as_slice(),
                );
                numbers.put(
                    "theory_homogeneous_chi2_per_bin",
                    chi2_per_bin(bins, &sh, |q| q.abs() < z_h - 1.0),
                    0.0,
                    "(data - theory from |z| = z_h)^2/err^2, bins with |z| < z_h - 1",
                );
                let g_h = 0.5 * (interpolate(z, &gd, -z_h).abs() + interpolate(z, &gd, z_h).abs());
                if let Some(st) =
                    MicroRheometer::from_yield(&chi, m.y_b.v, m.y_m.v, m.h_m, z_h - m.h_m)
                {
                    numbers.put(
                        "gammadot_m_step_homogeneous",
                        m.y_m.v.signum() * g_h / st.ratio(),
                        0.0,
                        "analytic step solution with H_b = z_h - H_m and the measured gammadot at |z| = z_h",
                    );
                }
                panels[1].series.push(Series::line(
                    "theory from the homogeneous region's edges",
                    sh.z.clone(),
                    sh.u.iter().map(|v| v / gb).collect(),
                    Style::Dashed,
                    2,
                ));
                panels[2].series.push(Series::line(
                    "theory from the homogeneous region's edges",
                    sh.z.clone(),
                    sh.gammadot.iter().map(|v| v.abs() / gb).collect(),
                    Style::Dashed,
                    2,
                ));
            }
            panels[0].series.push(Series::line(
                "imposed Y(z) used by the theory",
                sp.z.clone(),
                sp.z.iter().map(|&q| yf(q)).collect(),
                Style::Line,
                1,
            ));
            panels[1].series.push(Series::line(
                "non-local theory (no adjustable parameter)",
                sp.z.clone(),
                sp.u.iter().map(|v| v / gb).collect(),
                Style::Line,
                1,
            ));
            panels[2].series.push(Series::line(
                "non-local theory (no adjustable parameter)",
                sp.z.clone(),
                sp.gammadot.iter().map(|v| v.abs() / gb).collect(),
                Style::Line,
                1,
            ));
            // theory on the data grid, for the CSV
            let on = |v: &[f64]| -> Vec<f64> {
                zi.iter()
                    .map(|&q| {
                        if q >= z0 && q <= z1 {
                            interpolate(&sp.z, v, q)
                        } else {
                            f64::NAN
                        }
                    })
                    .collect()
            };
            cols.push(on(&sp.u));
            cols.push(on(&sp.gammadot));
            header.push("u_theory");
            header.push("gammadot_theory");
            // relative misfit of the predicted shear rate in the bulk, in data error bars
            let bins = (
                z.as_slice(),
                gd.as_slice(),
                gde.as_slice(),
                inside.as_slice(),
            );
            numbers.put(
                "theory_chi2_per_bin",
                chi2_per_bin(bins, &sp, |q| q > z0 + 1.0 && q < z1 - 1.0),
                0.0,
                "(data - theory)^2/err^2, bulk bins",
            );
        }
        let csv = dir.join("fig2.csv");
        write_columns(
            &csv,
            "micro-rheometer profiles: z in d, Y, u - u(0) in sqrt(P/rho), gammadot in sqrt(P/rho)/d; theory = 1D solver",
            &header,
            &cols,
        )?;
        let panels: Vec<PanelKind> = panels.into_iter().map(PanelKind::Plot).collect();
        FigureOutput::finish(
            dir,
            FigureName::Fig2,
            &panels,
            (3, (1500, 520)),
            vec![csv],
            numbers,
            outcomes,
        )
    })
}

/// χ² per bin of the measured γ̇ (`gd`, errors `gde`, at `z`) against the
/// solved profile, over the bins `inside` whose z passes `keep` (bins
/// without a finite value, theory or positive error are skipped).
fn chi2_per_bin(
    (z, gd, gde, inside): (&[f64], &[f64], &[f64], &[usize]),
    theory: &crate::theory::solver::SolvedProfile,
    keep: impl Fn(f64) -> bool,
) -> f64 {
    let (mut s2, mut n) = (0.0, 0.0);
    for &k in inside {
        let (q, g, e) = (z[k], gd[k], gde[k]);
        let t = interpolate(&theory.z, &theory.gammadot, q);
        if keep(q) && g.is_finite() && t.is_finite() && e > 0.0 {
            s2 += ((g - t) / e).powi(2);
            n += 1.0;
        }
    }
    s2 / n
}
