//! `grains theory`: the non-local rheology's predictions from the command line.

use super::micro_rheometer::MicroRheometer;
use super::{NonLocal, calibrate_nu};
use crate::error::GrainsError;
use clap::Subcommand;
use std::path::PathBuf;

/// The theory subcommands.
#[derive(Subcommand, Debug)]
pub enum TheoryCmd {
    /// Relaxation lengths and γ̇_b/|γ̇_m| of a micro-rheometer (no adjustable parameter once ν is calibrated).
    MicroRheometer {
        /// ν of χ(κ) = ν κ.
        #[arg(long, default_value_t = 8.0)]
        nu: f64,
        /// Bulk yield parameter Y_b (|Y_b| < 1).
        #[arg(long, allow_hyphen_values = true)]
        yb: f64,
        /// Yield parameter in the band Y_m (|Y_m| < 1).
        #[arg(long, allow_hyphen_values = true)]
        ym: f64,
        /// Half thickness H_m of the band, in d.
        #[arg(long)]
        hm: f64,
        /// Distance H_b from the band to where |Y| = 1, in d.
        #[arg(long)]
        hb: f64,
    },
    /// Calibrate ν from measured relaxation lengths: a CSV with columns Y, ell[, ell_err].
    Calibrate {
        /// The CSV file (lines starting with # are comments; a header line is allowed).
        file: PathBuf,
    },
    /// Fit the local law μ(I) = μ_c + (μ_2 − μ_c)/(1 + I_0/I) to simple-shear
    /// measurements: a CSV with columns I, mu[, mu_err].
    FitLocal {
        /// The CSV file.
        file: PathBuf,
    },
}

/// Read (x, y[, err]) rows from a CSV, skipping comments and a header.
fn read_points(file: &PathBuf, what: &str) -> Result<Vec<(f64, f64, Option<f64>)>, GrainsError> {
    let text = std::fs::read_to_string(file).map_err(|e| GrainsError::Io {
        message: format!("cannot read: {e}"),
        path: file.display().to_string(),
    })?;
    let mut pts = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let cols: Vec<&str> = line.split(',').map(|c| c.trim()).collect();
        let parse = |k: usize| cols.get(k).and_then(|c| c.parse::<f64>().ok());
        match (parse(0), parse(1)) {
            (Some(x), Some(y)) => pts.push((x, y, parse(2))),
            _ if pts.is_empty() => continue, // a header
            _ => {
                return Err(GrainsError::Invalid {
                    origin: file.display().to_string(),
                    field: what.into(),
                    position: crate::error::Position {
                        line: Some(n + 1),
                        col: Some(1),
                    },
                    message: format!("expected two numbers, got `{line}`"),
                });
            }
        }
    }
    Ok(pts)
}

/// Run a theory subcommand.
pub fn run(cmd: TheoryCmd) -> Result<(), GrainsError> {
    match cmd {
        TheoryCmd::MicroRheometer { nu, yb, ym, hm, hb } => {
            let nl = NonLocal::linear(nu);
            let bad = |field: &str, v: f64| GrainsError::Invalid {
                origin: "command line".into(),
                field: field.into(),
                position: Default::default(),
                message: format!("must satisfy |Y| < 1 (below yield), got {v}"),
            };
            let ell_b = nl.relaxation_length(yb).ok_or_else(|| bad("--yb", yb))?;
            let ell_m = nl.relaxation_length(ym).ok_or_else(|| bad("--ym", ym))?;
            for (f, v) in [("--hm", hm), ("--hb", hb), ("--nu", nu)] {
                if !(v > 0.0 && v.is_finite()) {
                    return Err(GrainsError::Invalid {
                        origin: "command line".into(),
                        field: f.into(),
                        position: Default::default(),
                        message: format!("must be > 0, got {v}"),
                    });
                }
            }
            let mr = MicroRheometer {
                h_m: hm,
                h_b: hb,
                ell_b,
                ell_m,
            };
            println!(
                "ell_b={ell_b:.6} ell_m={ell_m:.6} ratio_full={:.6e} ratio_far={:.6e}",
                mr.ratio(),
                mr.ratio_far()
            );
            Ok(())
        }
        TheoryCmd::Calibrate { file } => {
            let pts = read_points(&file, "Y, ell")?;
            let (nu, err) = calibrate_nu(&pts).ok_or_else(|| GrainsError::Invalid {
                origin: file.display().to_string(),
                field: "Y".into(),
                position: Default::default(),
                message: "no point below yield (|Y| < 1) with a positive ell".into(),
            })?;
            println!("nu={nu:.6} nu_err={err:.6} points={}", pts.len());
            Ok(())
        }
        TheoryCmd::FitLocal { file } => {
            let pts = read_points(&file, "I, mu")?;
            let bad = || GrainsError::Invalid {
                origin: file.display().to_string(),
                field: "I".into(),
                position: Default::default(),
                message: "needs at least 3 points with I > 0".into(),
            };
            let f = super::fit::fit_local(&pts).ok_or_else(bad)?;
            let lin = super::fit::fit_linear_rheology(&pts).ok_or_else(bad)?;
            println!(
                "mu_c={:.6} mu_c_err={:.2e} mu_2={:.6} mu_2_err={:.2e} I_0={:.6e} I_0_err={:.2e} chi2_per_dof={:.4} points={}",
                f.law.mu_c,
                f.errors[0],
                f.law.mu_2,
                f.errors[1],
                f.law.i0,
                f.errors[2],
                f.chi2_dof,
                pts.len()
            );
            println!(
                "linear: mu_c={:.6} mu_c_err={:.2e} b={:.6} b_err={:.2e} chi2_per_dof={:.4}",
                lin.mu_c, lin.mu_c_err, lin.b, lin.b_err, lin.chi2_dof
            );
            Ok(())
        }
    }
}
