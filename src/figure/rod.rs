//! `rod`: the rod micro-rheometer of Reddy, Forterre & Pouliquen (2011),
//! the experiment the letter's micro-rheometer stands in for: a rigid rod
//! in the bulk of the buffered cell (below yield), pulled along x by a
//! constant force F, creeps at a speed set by the distant flow. Runs carry
//! tags: `plough` marks the run that measures the rod's yield force F_c
//! (the rod moved at a slow imposed speed through the cell with its walls
//! almost at rest: F_c is the mean drag on it), `v: k` puts a run in
//! series k (one wall speed).
//!
//! Per run: the creep velocity v, the rod's unwrapped x displacement per
//! unit time less the mean flow u(z) at its height (`rheology.csv`), over
//! the measured rows of `bodies.csv`, with the error from [`BLOCKS`]
//! blocks; Y_b and γ̇_b from the `Rheology` observable as in fig2.
//! (a) v/(γ̇_b d) against F/F_c: the letter's property (i), v ∝ γ̇_b,
//! makes the series collapse — `linearity_spread` is the ratio of the
//! series' intercepts fitted with one common slope (1 when proportional);
//! property (ii), roughly exponential in the distance to yield 1 − F/F_c,
//! is the common slope `log_slope_vs_1_minus_F_over_Fc` with the fit's
//! χ²/dof. (b) v against F/F_c, not rescaled.
//!
//! Theory (dashed lines, drawn when the output tree or `--calibration`
//! holds the calibration and ell numbers): the letter's analogy taken
//! literally — the micro-rheometer step solution with Y_m = F/F_c, a band
//! as thick as the rod (H_m = its half width), the run's Y_b and H_b, and
//! v = 2 H_m γ̇_m, the velocity jump across the band. It has no adjustable
//! parameter, and the analogy is the letter's, not a derivation:
//! `theory_over_measured` says how far it is.

use super::data::{Numbers, RunData, Table, Val, write_columns};
use super::fig3::common_slope_spread;
use super::plan::PlannedRun;
use super::{FigureName, FigureOptions, FigureOutput};
use crate::error::GrainsError;
use crate::observe::fits::interpolate;
use crate::plot::{Panel, PanelKind, Series, Style};
use crate::scenario::{MotionSpec, Observable, Scenario};
use crate::theory::NonLocal;
use crate::theory::micro_rheometer::MicroRheometer;
use std::path::Path;

/// Blocks the measured span of a run is cut into for the error of its
/// creep velocity (and of the plough's drag).
pub const BLOCKS: usize = 8;

/// Margin from the walls' centre lines of the rheology analysis (as fig2).
const MARGIN: f64 = super::fig2::MARGIN;

/// The measured track of body 0 of a run: time, x, z above the cell
/// centre, the grains' x force on it.
#[derive(Debug, Clone, Default)]
pub struct Track {
    /// Time.
    pub t: Vec<f64>,
    /// x (wrapped into the cell).
    pub x: Vec<f64>,
    /// z less the cell centre's.
    pub z: Vec<f64>,
    /// The grains' contact force along x.
    pub fx: Vec<f64>,
}

/// Body 0's rows of `bodies.csv` from the first measured step on (the
/// first `measure` row of `timeseries.csv`).
pub fn read_track(dir: &Path) -> Result<Track, GrainsError> {
    let ts = Table::read(&dir.join("timeseries.csv"))?;
    let phase = ts.names.iter().position(|n| n == "phase");
    let steps = ts.col("step").unwrap_or(&[]);
    let first = phase
        .and_then(|p| ts.text[p].iter().position(|s| s == "measure"))
        .and_then(|k| steps.get(k).copied())
        .unwrap_or(f64::INFINITY);
    let b = Table::read(&dir.join("bodies.csv"))?;
    let col = |n: &str| -> Result<&[f64], GrainsError> {
        b.col(n).ok_or_else(|| GrainsError::Io {
            message: format!("no `{n}` column"),
            path: dir.join("bodies.csv").display().to_string(),
        })
    };
    let (step, body, t, x, z, fx) = (
        col("step")?,
        col("body")?,
        col("time")?,
        col("x")?,
        col("z_rel")?,
        col("fx_contact")?,
    );
    let mut tr = Track::default();
    for k in 0..b.len() {
        if body[k] == 0.0 && step[k] >= first {
            tr.t.push(t[k]);
            tr.x.push(x[k]);
            tr.z.push(z[k]);
            tr.fx.push(fx[k]);
        }
    }
    Ok(tr)
}

/// The mean of `v` and its error from the scatter of `blocks` block means.
pub fn block_mean(v: &[f64], blocks: usize) -> Val {
    let n = v.len();
    if n < 2 * blocks || blocks < 2 {
        return Val {
            v: f64::NAN,
            e: f64::NAN,
        };
    }
    let means: Vec<f64> = (0..blocks)
        .map(|b| {
            let s = &v[b * n / blocks..(b + 1) * n / blocks];
            s.iter().sum::<f64>() / s.len() as f64
        })
        .collect();
    let m = means.iter().sum::<f64>() / blocks as f64;
    let var = means.iter().map(|q| (q - m).powi(2)).sum::<f64>() / (blocks - 1) as f64;
    Val {
        v: m,
        e: (var / blocks as f64).sqrt(),
    }
}

/// The creep velocity of a track in a cell `width` wide: the unwrapped x
/// displacement less ∫ u(z(t)) dt (trapezoidal), per unit time, and its
/// error from `blocks` consecutive blocks of equal sample count.
pub fn creep_velocity(tr: &Track, width: f64, u: &dyn Fn(f64) -> f64, blocks: usize) -> Val {
    let n = tr.t.len();
    if n < 2 * blocks || blocks < 2 {
        return Val {
            v: f64::NAN,
            e: f64::NAN,
        };
    }
    // the relative displacement at every row
    let mut rel = vec![0.0; n];
    for k in 1..n {
        let mut dx = tr.x[k] - tr.x[k - 1];
        dx -= width * (dx / width).round();
        let flow = 0.5 * (u(tr.z[k]) + u(tr.z[k - 1])) * (tr.t[k] - tr.t[k - 1]);
        rel[k] = rel[k - 1] + dx - flow;
    }
    let span = |a: usize, b: usize| (rel[b] - rel[a]) / (tr.t[b] - tr.t[a]);
    let v = span(0, n - 1);
    let bv: Vec<f64> = (0..blocks)
        .map(|b| span(b * (n - 1) / blocks, (b + 1) * (n - 1) / blocks))
        .collect();
    let m = bv.iter().sum::<f64>() / blocks as f64;
    let var = bv.iter().map(|q| (q - m).powi(2)).sum::<f64>() / (blocks - 1) as f64;
    Val {
        v,
        e: (var / blocks as f64).sqrt(),
    }
}

/// The x force of the scenario's first body pulled by a constant force.
fn pull(s: &Scenario) -> Option<f64> {
    s.bodies.iter().find_map(|b| match b.motion {
        MotionSpec::Applied { force, .. } => Some(force.0),
        _ => None,
    })
}

/// The half width of body 0 across x (its extent in z at its angle 0).
fn half_width(s: &Scenario) -> f64 {
    s.bodies
        .first()
        .and_then(|b| {
            crate::bodies::shape::BodyShape::from_spec(&b.shape)
                .ok()
                .map(|sh| (sh, b.angle))
        })
        .map(|(sh, angle)| {
            let (lo, hi) = sh.z_extent(angle);
            0.5 * (hi - lo)
        })
        .unwrap_or(f64::NAN)
}

/// μ_c of the scenario's `Rheology` observable, if it names one.
fn scenario_mu_c(s: &Scenario) -> Option<f64> {
    s.observables.iter().find_map(|o| match o {
        Observable::Rheology(r) => r.mu_c,
        _ => None,
    })
}

/// One creep run, analysed.
#[derive(Debug, Clone)]
pub struct CreepRun {
    /// Series (tag `v`).
    pub series: i64,
    /// Wall speed V.
    pub speed: f64,
    /// The pull F.
    pub force: f64,
    /// The creep velocity.
    pub v: Val,
    /// −⟨grains' x force⟩ / F: 1 when the drag balances the pull.
    pub drag_balance: f64,
    /// The rod's mean height above the centre.
    pub z_mean: f64,
    /// Y in the bulk.
    pub y_b: Val,
    /// γ̇ where Y crosses 1.
    pub gammadot_b: f64,
    /// Distance from the rod's edge to the crossings (half their distance less H_m).
    pub h_b: f64,
    /// Half width of the rod.
    pub h_m: f64,
    /// The rod's velocity in the lab frame (no flow subtracted).
    pub v_lab: Val,
    /// The walls' mean shear stress over the measurement (meta.json), bottom and top.
    pub tau_walls: (f64, f64),
    /// (τ_bottom − τ_top) W / F: 1 when the walls carry the pull (the
    /// periodic rods are a line force F/W, which the cell's stress jumps by).
    pub wall_balance: f64,
}

/// The walls' mean shear stress (bottom, top) over a run's measurement,
/// from `meta.json`'s `walls.measure` (NaN where the run has none).
pub fn wall_shear(dir: &Path) -> Result<(f64, f64), GrainsError> {
    let p = dir.join("meta.json");
    let io = |m: String| GrainsError::Io {
        message: m,
        path: p.display().to_string(),
    };
    let text = std::fs::read_to_string(&p).map_err(|e| io(format!("cannot read: {e}")))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| io(format!("cannot parse: {e}")))?;
    let tau = |w: &str| {
        v["walls"]["measure"][w]["tau_mean"]
            .as_f64()
            .unwrap_or(f64::NAN)
    };
    Ok((tau("bottom"), tau("top")))
}

/// Analyse one creep run with μ_c.
fn analyse_creep(r: &PlannedRun, dir: &Path, mu_c: f64) -> Result<CreepRun, GrainsError> {
    let s = &r.loaded.scenario;
    let data = RunData::read(dir)?;
    let a = data.analyse(mu_c, MARGIN);
    let tr = read_track(dir)?;
    let u_col = data.col("u");
    let z = data.z.clone();
    let u = move |q: f64| {
        let v = interpolate(&z, &u_col, q);
        if v.is_finite() { v } else { 0.0 }
    };
    let v = creep_velocity(&tr, s.cell.width, &u, BLOCKS);
    let force = pull(s).unwrap_or(f64::NAN);
    let fx = if tr.fx.is_empty() {
        f64::NAN
    } else {
        tr.fx.iter().sum::<f64>() / tr.fx.len() as f64
    };
    let z_mean = if tr.z.is_empty() {
        f64::NAN
    } else {
        tr.z.iter().sum::<f64>() / tr.z.len() as f64
    };
    let h_m = half_width(s);
    let v_lab = creep_velocity(&tr, s.cell.width, &|_| 0.0, BLOCKS);
    let tau_walls = wall_shear(dir)?;
    Ok(CreepRun {
        series: r.def.tags.get("v").copied().unwrap_or(0.0) as i64,
        speed: s.walls.speed,
        force,
        v,
        drag_balance: -fx / force,
        z_mean,
        y_b: a.y_b,
        gammadot_b: a.gammadot_b,
        h_b: 0.5 * (a.z_b[1] - a.z_b[0]) - h_m,
        h_m,
        v_lab,
        tau_walls,
        wall_balance: (tau_walls.0 - tau_walls.1) * s.cell.width / force,
    })
}

impl CreepRun {
    /// The analogy's prediction of v: 2 H_m γ̇_m of the step solution with
    /// Y_m = F/F_c (NaN at or above yield, or without crossings).
    pub fn predicted(&self, nl: &NonLocal, f_c: f64) -> f64 {
        match MicroRheometer::from_yield(nl, self.y_b.v, self.force / f_c, self.h_m, self.h_b) {
            Some(m) if self.gammadot_b.is_finite() => 2.0 * self.h_m * self.gammadot_b / m.ratio(),
            _ => f64::NAN,
        }
    }
}

/// The theory's constants when the tree a figure reads from has them.
fn theory_for(opts: &FigureOptions) -> Option<(super::Calibration, NonLocal)> {
    let have = super::dependency_numbers(opts, FigureName::Calibration, "mu_c_frictional").is_ok()
        && super::dependency_numbers(opts, FigureName::Ell, "nu_used").is_ok();
    if !have {
        return None;
    }
    Some((
        super::calibration_for(opts).ok()?,
        super::chi_for(opts).ok()?,
    ))
}

/// Make the rod figure.
pub fn make(opts: &FigureOptions) -> Result<FigureOutput, GrainsError> {
    let theory = theory_for(opts);
    if theory.is_none() {
        (opts.log)(
            "rod: no calibration and ell numbers in the output tree (or --calibration): \
             mu_c from the scenario's Rheology observable, no theory line",
        );
    }
    super::per_seed(opts, FigureName::Rod, |dir, runs, outcomes| {
        let mut numbers = Numbers::default();
        // F_c from the plough run
        let mut f_c = Val {
            v: f64::NAN,
            e: f64::NAN,
        };
        let mut creep: Vec<CreepRun> = Vec::new();
        for (r, o) in runs.iter().zip(&outcomes) {
            if r.def.tags.contains_key("plough") {
                let tr = read_track(&o.dir)?;
                let drag: Vec<f64> = tr.fx.iter().map(|f| -f).collect();
                f_c = block_mean(&drag, BLOCKS);
                continue;
            }
            let s = &r.loaded.scenario;
            let mu_c = match &theory {
                Some((cal, _)) => cal.mu_c(s.contact.friction),
                None => scenario_mu_c(s).unwrap_or(f64::NAN),
            };
            creep.push(analyse_creep(r, &o.dir, mu_c)?);
        }
        numbers.put(
            "F_c",
            f_c.v,
            f_c.e,
            "yield force of the rod (P_w d): mean drag at the plough's imposed speed, block error",
        );
        let nl = theory.as_ref().map(|t| t.1);
        let pred: Vec<f64> = creep
            .iter()
            .map(|c| nl.map_or(f64::NAN, |n| c.predicted(&n, f_c.v)))
            .collect();
        let cols = columns(&creep, &pred, f_c.v);
        let csv = dir.join("rod.csv");
        write_columns(
            &csv,
            "rod runs: force F and F_c in P_w d, v (creep velocity, relative to the mean flow at the rod's height) in sqrt(P/rho), gammadot_b in sqrt(P/rho)/d, z_mean and H_b in d; v_theory = 2 H_m gammadot_m of the step solution with Y_m = F/F_c; v_lab the rod's velocity in the lab frame; tau_bottom, tau_top the walls' mean shear stress (P_w); wall_balance = (tau_bottom - tau_top) W / F",
            &[
                "series",
                "speed",
                "F",
                "F_over_Fc",
                "v",
                "v_err",
                "v_over_gammadot_b",
                "v_over_gammadot_b_err",
                "drag_balance",
                "z_mean",
                "Y_b",
                "gammadot_b",
                "H_b",
                "v_theory",
                "v_lab",
                "v_lab_err",
                "v_lab_over_V",
                "tau_bottom",
                "tau_top",
                "wall_balance",
            ],
            &cols,
        )?;
        put_numbers(&creep, &pred, f_c.v, &mut numbers);
        let panels = panels(&creep, &pred, f_c.v);
        FigureOutput::finish(
            dir,
            FigureName::Rod,
            &panels,
            (3, (2100, 560)),
            vec![csv],
            numbers,
            outcomes,
        )
    })
}

/// The table of `rod.csv`, one column per header entry.
fn columns(creep: &[CreepRun], pred: &[f64], f_c: f64) -> Vec<Vec<f64>> {
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); 20];
    for (c, p) in creep.iter().zip(pred) {
        for (k, v) in [
            c.series as f64,
            c.speed,
            c.force,
            c.force / f_c,
            c.v.v,
            c.v.e,
            c.v.v / c.gammadot_b,
            c.v.e / c.gammadot_b,
            c.drag_balance,
            c.z_mean,
            c.y_b.v,
            c.gammadot_b,
            c.h_b,
            *p,
            c.v_lab.v,
            c.v_lab.e,
            c.v_lab.v / c.speed,
            c.tau_walls.0,
            c.tau_walls.1,
            c.wall_balance,
        ]
        .into_iter()
        .enumerate()
        {
            cols[k].push(v);
        }
    }
    cols
}

/// The series numbers, in order.
fn series_of(creep: &[CreepRun]) -> Vec<i64> {
    let mut s: Vec<i64> = creep.iter().map(|c| c.series).collect();
    s.sort();
    s.dedup();
    s
}

/// The figure's numbers: per series V, Y_b and γ̇_b; the linearity and the
/// exponential's slope; the theory's ratio to the measurement.
fn put_numbers(creep: &[CreepRun], pred: &[f64], f_c: f64, numbers: &mut Numbers) {
    let series = series_of(creep);
    for &g in &series {
        let of: Vec<&CreepRun> = creep.iter().filter(|c| c.series == g).collect();
        let mean = |f: &dyn Fn(&CreepRun) -> f64| {
            let v: Vec<f64> = of.iter().map(|c| f(c)).filter(|v| v.is_finite()).collect();
            v.iter().sum::<f64>() / v.len().max(1) as f64
        };
        numbers.put(
            &format!("v{g}_speed"),
            mean(&|c| c.speed),
            0.0,
            "wall speed V",
        );
        numbers.put(
            &format!("v{g}_Y_b"),
            mean(&|c| c.y_b.v),
            0.0,
            "mean bulk Y of the series",
        );
        numbers.put(
            &format!("v{g}_gammadot_b"),
            mean(&|c| c.gammadot_b),
            0.0,
            "mean gammadot where Y crosses 1",
        );
        numbers.put(
            &format!("v{g}_drag_balance"),
            mean(&|c| c.drag_balance),
            0.0,
            "mean -<fx_contact>/F (1: the drag balances the pull)",
        );
        numbers.put(
            &format!("v{g}_lab_over_V"),
            mean(&|c| c.v_lab.v / c.speed),
            0.0,
            "mean of the rod's lab-frame velocity over the top wall's speed (1: carried with the top wall)",
        );
        numbers.put(
            &format!("v{g}_wall_balance"),
            mean(&|c| c.wall_balance),
            0.0,
            "mean (tau_bottom - tau_top) W / F (1: the walls carry the pull in a steady state)",
        );
    }
    // ln(v/γ̇_b) = a_series + s (1 − F/F_c) over the runs that moved forward
    // by more than twice their error
    let pts: Vec<(usize, f64, f64, f64)> = creep
        .iter()
        .filter(|c| c.v.v > 2.0 * c.v.e && c.gammadot_b > 0.0)
        .map(|c| {
            let k = series.iter().position(|&g| g == c.series).unwrap_or(0);
            let r = c.v.v / c.gammadot_b;
            (k, 1.0 - c.force / f_c, r.ln(), c.v.e / c.v.v)
        })
        .collect();
    if let Some((spread, err, n)) = common_slope_spread(&pts, series.len()) {
        numbers.put(
            "linearity_spread",
            spread,
            err,
            "max/min over speeds of v/gammadot_b at equal F/F_c (common-slope fit; 1 when v is proportional to gammadot_b)",
        );
        numbers.put("linearity_points", n as f64, 0.0, "runs in the fit");
    }
    let rows: Vec<(Vec<f64>, f64, Option<f64>)> = pts
        .iter()
        .map(|&(k, x, y, e)| {
            let mut f = vec![0.0; series.len() + 1];
            f[k] = 1.0;
            f[series.len()] = x;
            (f, y, Some(e))
        })
        .collect();
    if let Some(fit) = crate::theory::fit::linear_lsq(&rows) {
        let s = series.len();
        numbers.put(
            "log_slope_vs_1_minus_F_over_Fc",
            fit.params[s],
            fit.error(s),
            "d ln(v/gammadot_b) / d(1 - F/F_c), one slope for all speeds (negative: exponential decrease with the distance to yield)",
        );
        let dof = rows.len() as f64 - (s + 1) as f64;
        let chi2: f64 = rows
            .iter()
            .map(|(f, y, e)| {
                let m: f64 = f.iter().zip(&fit.params).map(|(a, b)| a * b).sum();
                ((y - m) / e.unwrap_or(1.0)).powi(2)
            })
            .sum();
        numbers.put(
            "log_slope_chi2_per_dof",
            if dof > 0.0 { chi2 / dof } else { f64::NAN },
            0.0,
            "of the exponential fit (about 1: exponential within the errors)",
        );
    }
    let ratios: Vec<f64> = creep
        .iter()
        .zip(pred)
        .filter(|(c, p)| p.is_finite() && **p > 0.0 && c.v.v > 0.0)
        .map(|(c, p)| (p / c.v.v).ln())
        .collect();
    if !ratios.is_empty() {
        let m = ratios.iter().sum::<f64>() / ratios.len() as f64;
        let sd = (ratios.iter().map(|r| (r - m).powi(2)).sum::<f64>()
            / (ratios.len().max(2) - 1) as f64)
            .sqrt();
        numbers.put(
            "theory_over_measured",
            m.exp(),
            0.0,
            "geometric mean of v_theory/v over the runs it applies to",
        );
        numbers.put(
            "theory_over_measured_log_sd",
            sd,
            0.0,
            "standard deviation of ln(v_theory/v) over those runs",
        );
    }
}

/// Panels (a) v/γ̇_b and (b) v against F/F_c, with the theory in (a);
/// (c) the lab-frame velocity over V.
fn panels(creep: &[CreepRun], pred: &[f64], f_c: f64) -> Vec<PanelKind> {
    let mut pa = Panel {
        title: "(a) rod creep v/(γdot_b d): proportional to γdot_b".into(),
        xlabel: "F / F_c".into(),
        ylabel: "v / (γdot_b d)".into(),
        log_y: true,
        ..Default::default()
    };
    let mut pb = Panel {
        title: "(b) rod creep velocity".into(),
        xlabel: "F / F_c".into(),
        ylabel: "v / sqrt(P/ρ)".into(),
        log_y: true,
        ..Default::default()
    };
    let mut pc = Panel {
        title: "(c) the rod's lab velocity: carried by the flow".into(),
        xlabel: "F / F_c".into(),
        ylabel: "v_lab / V".into(),
        ..Default::default()
    };
    for (c, g) in series_of(creep).into_iter().enumerate() {
        let mut all: Vec<&CreepRun> = creep.iter().filter(|r| r.series == g).collect();
        all.sort_by(|a, b| a.force.total_cmp(&b.force));
        pc.series.push(Series::points(
            &format!("V = {}", all.first().map_or(f64::NAN, |r| r.speed)),
            all.iter().map(|r| r.force / f_c).collect(),
            all.iter().map(|r| r.v_lab.v / r.speed).collect(),
            Some(all.iter().map(|r| r.v_lab.e / r.speed).collect()),
            c,
        ));
        let mut of: Vec<(&CreepRun, f64)> = creep
            .iter()
            .zip(pred)
            .filter(|(r, _)| r.series == g && r.v.v > 0.0)
            .map(|(r, p)| (r, *p))
            .collect();
        of.sort_by(|a, b| a.0.force.total_cmp(&b.0.force));
        let v = of.first().map_or(f64::NAN, |r| r.0.speed);
        let x: Vec<f64> = of.iter().map(|r| r.0.force / f_c).collect();
        let label = format!("V = {v}");
        pa.series.push(Series::points(
            &label,
            x.clone(),
            of.iter().map(|r| r.0.v.v / r.0.gammadot_b).collect(),
            Some(of.iter().map(|r| r.0.v.e / r.0.gammadot_b).collect()),
            c,
        ));
        let th: Vec<f64> = of.iter().map(|r| r.1 / r.0.gammadot_b).collect();
        if th.iter().any(|t| t.is_finite()) {
            pa.series.push(Series::line(
                if c == 0 { "non-local analogy" } else { "" },
                x.clone(),
                th,
                Style::Dashed,
                c,
            ));
        }
        pb.series.push(Series::points(
            &label,
            x,
            of.iter().map(|r| r.0.v.v).collect(),
            Some(of.iter().map(|r| r.0.v.e).collect()),
            c,
        ));
    }
    vec![
        PanelKind::Plot(pa),
        PanelKind::Plot(pb),
        PanelKind::Plot(pc),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn creep_velocity_unwraps_and_subtracts_the_flow() {
        // a rod drifting at 0.3 in a cell 10 wide, wrapping several times,
        // sitting at z = 2 in a flow u(z) = 0.05 z: the creep is 0.3 − 0.1
        let width = 10.0;
        let mut tr = Track::default();
        for k in 0..400 {
            let t = 0.5 * k as f64;
            tr.t.push(t);
            tr.x.push((1.0 + 0.3 * t).rem_euclid(width));
            tr.z.push(2.0);
            tr.fx.push(0.0);
        }
        let v = creep_velocity(&tr, width, &|z| 0.05 * z, BLOCKS);
        assert!((v.v - 0.2).abs() < 1e-12, "{v:?}");
        assert!(v.e < 1e-12, "{v:?}");
        // too few rows: no number rather than a wrong one
        tr.t.truncate(10);
        assert!(creep_velocity(&tr, width, &|_| 0.0, BLOCKS).v.is_nan());
    }

    #[test]
    fn block_mean_error_is_the_scatter_of_the_blocks() {
        // alternate blocks of 0 and 2: mean 1, block sd 1.069, error sd/√8
        let v: Vec<f64> = (0..80)
            .map(|k| if (k / 10) % 2 == 0 { 0.0 } else { 2.0 })
            .collect();
        let m = block_mean(&v, 8);
        assert!((m.v - 1.0).abs() < 1e-12);
        let sd = (8.0f64 / 7.0).sqrt();
        assert!((m.e - sd / 8f64.sqrt()).abs() < 1e-12, "{m:?}");
    }
}
