//! `fig4`: the local shear rate Γ̇ on the central line for hard and soft
//! grains — (a, b) space-time diagrams (colour from −40 γ̇ to +40 γ̇), (c) the
//! PDF over time of the space average ⟨Γ̇⟩/γ̇, (d) the PDF of the spatial
//! standard deviation δΓ̇/γ̇, and for the soft grains δΓ̇ restricted to the
//! times |⟨Γ̇⟩| ≥ 5 γ̇. Assembled from the `ShearRateField` outputs of the
//! two runs; the harder one (larger k_n/P) is "hard". Numbers: the
//! standard deviation and excess kurtosis of ⟨Γ̇⟩/γ̇ (stretched tails:
//! large kurtosis), the most probable δΓ̇/γ̇, and the fraction of event times.

use super::data::{Numbers, Table, write_text};
use super::{FigureName, FigureOptions, FigureOutput};
use crate::error::GrainsError;
use crate::plot::{Image, Panel, PanelKind, Series, Style};

/// Rows of the space-time image at most (every k-th sample is drawn).
pub const MAX_ROWS: usize = 600;

/// Mean, standard deviation and excess kurtosis of the finite values.
pub fn moments(v: &[f64]) -> (f64, f64, f64) {
    let x: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    let n = x.len() as f64;
    if n < 2.0 {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let m = x.iter().sum::<f64>() / n;
    let m2 = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n;
    let m4 = x.iter().map(|v| (v - m).powi(4)).sum::<f64>() / n;
    (m, m2.sqrt(), m4 / (m2 * m2) - 3.0)
}

/// Make Fig. 4.
pub fn make(opts: &FigureOptions) -> Result<FigureOutput, GrainsError> {
    super::per_seed(opts, FigureName::Fig4, |dir, runs, outcomes| {
        let mut order: Vec<usize> = (0..runs.len()).collect();
        // hard first
        order.sort_by(|&a, &b| {
            runs[b]
                .loaded
                .scenario
                .contact
                .stiffness
                .total_cmp(&runs[a].loaded.scenario.contact.stiffness)
        });
        let mut numbers = Numbers::default();
        let mut images = Vec::new();
        let mut pc = Panel {
            title: "(c) PDF of ⟨Γdot⟩/γdot".into(),
            xlabel: "⟨Γdot⟩ / γdot".into(),
            ylabel: "PDF".into(),
            log_y: true,
            ..Default::default()
        };
        let mut pd = Panel {
            title: "(d) PDF of δΓdot/γdot".into(),
            xlabel: "δΓdot / γdot".into(),
            ylabel: "PDF".into(),
            log_y: true,
            ..Default::default()
        };
        let mut csv = String::from(
            "# PDFs over time (from each run's gammadot_pdf.csv), x in units of the run's gammadot\n\
         run,k_n_over_P,quantity,x,pdf\n",
        );
        for (c, &i) in order.iter().enumerate() {
            let (r, o) = (&runs[i], &outcomes[i]);
            let kn = r.loaded.scenario.contact.stiffness;
            let kind = if c == 0 { "hard" } else { "soft" };
            let st = Table::read(&o.dir.join("gammadot_spacetime.csv"))?;
            let ts = Table::read(&o.dir.join("gammadot_timeseries.csv"))?;
            let pdf = Table::read(&o.dir.join("gammadot_pdf.csv"))?;
            let xcols: Vec<usize> = (0..st.names.len())
                .filter(|&k| st.names[k].starts_with('x'))
                .collect();
            let strain = st.col("strain").unwrap_or(&[]).to_vec();
            let every = st.len().div_ceil(MAX_ROWS).max(1);
            let rows: Vec<usize> = (0..st.len()).step_by(every).collect();
            // time axis in units of 1/γ̇: the strain is γ̇_wall t, rescale by the bulk γ̇ below
            let mean = ts.col("mean").unwrap_or(&[]).to_vec();
            let ratio = ts.col("mean_over_gammadot").unwrap_or(&[]).to_vec();
            let g = mean
                .iter()
                .zip(&ratio)
                .find(|(m, r)| m.is_finite() && r.is_finite() && **r != 0.0)
                .map_or(f64::NAN, |(m, r)| m / r);
            let time = ts.col("time").unwrap_or(&[]).to_vec();
            let t0 = time.first().copied().unwrap_or(0.0);
            let tg: Vec<f64> = rows
                .iter()
                .map(|&k| (time.get(k).copied().unwrap_or(f64::NAN) - t0) * g.abs())
                .collect();
            let step = if tg.len() > 1 {
                (tg[tg.len() - 1] - tg[0]) / (tg.len() - 1) as f64
            } else {
                1.0
            };
            let mut y_edges: Vec<f64> = tg.iter().map(|t| t - 0.5 * step).collect();
            y_edges.push(tg.last().copied().unwrap_or(0.0) + 0.5 * step);
            let width = r.loaded.scenario.cell.width;
            let nx = xcols.len();
            let x_edges: Vec<f64> = (0..=nx)
                .map(|b| b as f64 * width / nx.max(1) as f64)
                .collect();
            let values: Vec<Vec<f64>> = rows
                .iter()
                .map(|&k| xcols.iter().map(|&c| st.cols[c][k]).collect())
                .collect();
            let _ = strain;
            images.push(Image {
                title: format!(
                    "({}) {kind} grains, kn/P = {kn:e}",
                    if c == 0 { 'a' } else { 'b' }
                ),
                xlabel: "x / d".into(),
                ylabel: "t γdot".into(),
                x_edges,
                y_edges,
                values,
                scale: 40.0,
            });
            let q = pdf.names.iter().position(|n| n == "quantity").unwrap_or(0);
            let (px, pp) = (pdf.col("x").unwrap_or(&[]), pdf.col("pdf").unwrap_or(&[]));
            let pick = |name: &str| -> (Vec<f64>, Vec<f64>) {
                (0..pdf.len())
                    .filter(|&k| pdf.text[q][k] == name)
                    .map(|k| (px[k], pp[k]))
                    .unzip()
            };
            for name in ["mean", "sd", "sd_events"] {
                let (x, p) = pick(name);
                for k in 0..x.len() {
                    csv.push_str(&format!(
                        "{},{kn:e},{name},{:.6e},{:.6e}\n",
                        r.def.name, x[k], p[k]
                    ));
                }
                let col = if c == 0 { 0 } else { 1 };
                match name {
                    "mean" => pc.series.push(Series::line(kind, x, p, Style::Line, col)),
                    "sd" => pd.series.push(Series::line(kind, x, p, Style::Line, col)),
                    _ if c > 0 && !x.is_empty() => pd.series.push(Series::line(
                        &format!("{kind}, |⟨Γdot⟩| ≥ 5γdot"),
                        x,
                        p,
                        Style::Dashed,
                        col,
                    )),
                    _ => {}
                }
            }
            let sd = ts.col("sd_over_gammadot").unwrap_or(&[]).to_vec();
            let (m, s, kurt) = moments(&ratio);
            let (sdm, _, _) = moments(&sd);
            let (sx, sp) = pick("sd");
            let peak = sx
                .iter()
                .zip(&sp)
                .max_by(|a, b| a.1.total_cmp(b.1))
                .map_or(f64::NAN, |(x, _)| *x);
            let events =
                ratio.iter().filter(|v| v.abs() >= 5.0).count() as f64 / ratio.len().max(1) as f64;
            numbers.put(&format!("{kind}_k_n"), kn, 0.0, "k_n/P");
            numbers.put(
                &format!("{kind}_gammadot"),
                g,
                0.0,
                "reference gammadot of the run (gammadot_timeseries.csv header)",
            );
            numbers.put(
                &format!("{kind}_mean_over_gammadot"),
                m,
                0.0,
                "time mean of <Gamma_dot>/gammadot (1 when the bulk shears like the central line)",
            );
            numbers.put(
                &format!("{kind}_std_mean"),
                s,
                0.0,
                "std over time of <Gamma_dot>/gammadot",
            );
            numbers.put(
                &format!("{kind}_kurtosis_mean"),
                kurt,
                0.0,
                "excess kurtosis of <Gamma_dot> (0 for a gaussian)",
            );
            numbers.put(
                &format!("{kind}_sd_mean"),
                sdm,
                0.0,
                "time mean of dGamma_dot/gammadot",
            );
            numbers.put(
                &format!("{kind}_sd_peak"),
                peak,
                0.0,
                "most probable dGamma_dot/gammadot",
            );
            numbers.put(
                &format!("{kind}_event_fraction"),
                events,
                0.0,
                "fraction of times |<Gamma_dot>| >= 5 gammadot",
            );
            numbers.put(&format!("{kind}_samples"), ratio.len() as f64, 0.0, "");
        }
        let csv_path = dir.join("fig4.csv");
        write_text(&csv_path, &csv)?;
        let mut panels: Vec<PanelKind> = images.into_iter().map(PanelKind::Image).collect();
        panels.push(PanelKind::Plot(pc));
        panels.push(PanelKind::Plot(pd));
        FigureOutput::finish(
            dir,
            FigureName::Fig4,
            &panels,
            (2, (1400, 1100)),
            vec![csv_path],
            numbers,
            outcomes,
        )
    })
}
