//! Reading a run folder's outputs back (`rheology.csv`,
//! `rheology_scalars.csv`, `gammadot_*.csv`) and the analysis the figures
//! share: Y(z) with the calibrated μ_c, the positions where |Y| crosses 1,
//! γ̇_b there, Y_b in the bulk, and a weighted fit of the relaxation length
//! with its error.

use crate::error::GrainsError;
use crate::observe::fits;
use crate::theory::fit::linear_lsq;
use std::collections::BTreeMap;
use std::path::Path;

fn io(path: &Path, e: impl std::fmt::Display) -> GrainsError {
    GrainsError::Io {
        message: e.to_string(),
        path: path.display().to_string(),
    }
}

/// A CSV table with named columns (comment lines `#` skipped, the first
/// other line is the header; non-numbers read as NaN).
#[derive(Debug, Clone, Default)]
pub struct Table {
    /// Column names.
    pub names: Vec<String>,
    /// Columns.
    pub cols: Vec<Vec<f64>>,
    /// Non-numeric cells, column by column (for text columns).
    pub text: Vec<Vec<String>>,
}

impl Table {
    /// Read a CSV file.
    pub fn read(path: &Path) -> Result<Table, GrainsError> {
        let s = std::fs::read_to_string(path).map_err(|e| io(path, e))?;
        let mut t = Table::default();
        for line in s
            .lines()
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        {
            let cells: Vec<&str> = line.split(',').map(|c| c.trim()).collect();
            if t.names.is_empty() {
                t.names = cells.iter().map(|c| c.to_string()).collect();
                t.cols = vec![Vec::new(); cells.len()];
                t.text = vec![Vec::new(); cells.len()];
                continue;
            }
            for (k, c) in t.cols.iter_mut().enumerate() {
                let cell = cells.get(k).copied().unwrap_or("");
                c.push(cell.parse().unwrap_or(f64::NAN));
                t.text[k].push(cell.to_string());
            }
        }
        if t.names.is_empty() {
            return Err(io(path, "no header line"));
        }
        Ok(t)
    }

    /// A column by name.
    pub fn col(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|k| self.cols[k].as_slice())
    }

    /// Rows.
    pub fn len(&self) -> usize {
        self.cols.first().map_or(0, |c| c.len())
    }

    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A value with its standard error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Val {
    /// Value.
    pub v: f64,
    /// Standard error.
    pub e: f64,
}

/// The rheology outputs of one run.
#[derive(Debug, Clone)]
pub struct RunData {
    /// Bin centres.
    pub z: Vec<f64>,
    /// Profile columns by name, with `NAME_err` for errors.
    pub prof: Table,
    /// Scalars by name.
    pub scalars: BTreeMap<String, Val>,
}

impl RunData {
    /// Read `rheology.csv` and `rheology_scalars.csv` of a run folder.
    pub fn read(dir: &Path) -> Result<RunData, GrainsError> {
        let prof = Table::read(&dir.join("rheology.csv"))?;
        let sc = Table::read(&dir.join("rheology_scalars.csv"))?;
        let mut scalars = BTreeMap::new();
        if let (Some(k), Some(v), Some(e)) = (
            sc.names.iter().position(|n| n == "name"),
            sc.col("value"),
            sc.col("error"),
        ) {
            for (i, n) in sc.text[k].iter().enumerate() {
                scalars.insert(n.clone(), Val { v: v[i], e: e[i] });
            }
        }
        let z = prof
            .col("z")
            .ok_or_else(|| io(&dir.join("rheology.csv"), "no z column"))?
            .to_vec();
        Ok(RunData { z, prof, scalars })
    }

    /// A profile column (NaN-filled when absent).
    pub fn col(&self, name: &str) -> Vec<f64> {
        self.prof
            .col(name)
            .map(|c| c.to_vec())
            .unwrap_or_else(|| vec![f64::NAN; self.z.len()])
    }

    /// A scalar (NaN when absent).
    pub fn scalar(&self, name: &str) -> Val {
        self.scalars.get(name).copied().unwrap_or(Val {
            v: f64::NAN,
            e: f64::NAN,
        })
    }

    /// Half gap.
    pub fn half_gap(&self) -> f64 {
        self.scalar("half_gap").v
    }

    /// Indices of the bins farther than `margin` from the walls' centre lines.
    pub fn inside(&self, margin: f64) -> Vec<usize> {
        let lim = self.half_gap() - margin;
        (0..self.z.len())
            .filter(|&k| self.z[k].abs() <= lim)
            .collect()
    }

    /// The analysis with μ_c (see [`Analysis`]).
    pub fn analyse(&self, mu_c: f64, margin: f64) -> Analysis {
        let nb = self.z.len();
        let inside = self.inside(margin);
        let tau = self.col("tau");
        let p = self.col("P");
        let tau_e = self.col("tau_err");
        let gd = self.col("gammadot");
        let mut y = vec![f64::NAN; nb];
        let mut y_e = vec![f64::NAN; nb];
        for &k in &inside {
            if p[k] > 0.0 {
                y[k] = tau[k] / (mu_c * p[k]);
                y_e[k] = tau_e[k] / (mu_c * p[k]);
            }
        }
        let zb = fits::inward_crossings(&self.z, &y, 1.0);
        let mut a = Analysis {
            y,
            y_err: y_e,
            z_b: zb,
            gammadot_b: f64::NAN,
            y_b: Val {
                v: f64::NAN,
                e: f64::NAN,
            },
            ell: Val {
                v: f64::NAN,
                e: f64::NAN,
            },
            ell_fit: None,
            p_b: f64::NAN,
        };
        let crossed = zb[0].is_finite() && zb[1].is_finite() && zb[0] < zb[1];
        // the bulk: bins more than a diameter inside the crossings, or the
        // central half of the fit region when |Y| does not cross 1
        let half_in = 0.5 * (self.half_gap() - margin);
        let bulk: Vec<usize> = (0..nb)
            .filter(|&k| {
                if crossed {
                    self.z[k] > zb[0] + 1.0 && self.z[k] < zb[1] - 1.0
                } else {
                    self.z[k].abs() <= half_in
                }
            })
            .collect();
        let (mut s, mut w, mut sp, mut n) = (0.0, 0.0, 0.0, 0.0);
        for &k in &bulk {
            if a.y[k].is_finite() && a.y_err[k] > 0.0 {
                let wk = 1.0 / (a.y_err[k] * a.y_err[k]);
                s += wk * a.y[k];
                w += wk;
                sp += p[k];
                n += 1.0;
            }
        }
        if w > 0.0 {
            a.y_b = Val {
                v: s / w,
                e: (1.0 / w).sqrt(),
            };
            a.p_b = sp / n;
        }
        if !crossed {
            return a;
        }
        let masked: Vec<f64> = (0..nb)
            .map(|k| if inside.contains(&k) { gd[k] } else { f64::NAN })
            .collect();
        let g0 = fits::interpolate(&self.z, &masked, zb[0]).abs();
        let g1 = fits::interpolate(&self.z, &masked, zb[1]).abs();
        a.gammadot_b = 0.5 * (g0 + g1);
        a
    }

    /// The relaxation fit of γ̇ over the bins with `keep(z)` (see [`fit_relaxation`]).
    pub fn fit_ell(&self, keep: impl Fn(f64) -> bool) -> Option<RelaxFit> {
        let gd = self.col("gammadot");
        let gd_e = self.col("gammadot_err");
        let pts: Vec<(f64, f64, f64)> = (0..self.z.len())
            .filter(|&k| keep(self.z[k]) && gd[k].is_finite() && gd_e[k] > 0.0)
            .map(|k| (self.z[k], gd[k], gd_e[k]))
            .collect();
        fit_relaxation(&pts)
    }
}

/// The analysis of one run with a calibrated μ_c.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// Y(z) = τ/(μ_c P) (NaN outside the fit region).
    pub y: Vec<f64>,
    /// Its error.
    pub y_err: Vec<f64>,
    /// Where |Y| comes down through 1 from each wall (NaN: no crossing).
    pub z_b: [f64; 2],
    /// Mean |γ̇| at the two crossings.
    pub gammadot_b: f64,
    /// Y in the bulk (inverse-variance mean more than d inside the
    /// crossings; without crossings, over the central half of the fit region).
    pub y_b: Val,
    /// Relaxation length (filled by the figures that fit it).
    pub ell: Val,
    /// The fit behind `ell`.
    pub ell_fit: Option<RelaxFit>,
    /// Mean pressure in the bulk bins.
    pub p_b: f64,
}

/// γ̇ = a e^{z/ℓ} + b e^{−z/ℓ}, weighted by 1/σ², with ℓ's error from the
/// profile of χ²: Δχ² = max(1, χ²/dof).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelaxFit {
    /// ℓ.
    pub ell: f64,
    /// Its standard error (half the Δχ² interval; infinite when one side is open).
    pub ell_err: f64,
    /// Coefficient of e^{z/ℓ}.
    pub plus: f64,
    /// Coefficient of e^{−z/ℓ}.
    pub minus: f64,
    /// χ² per degree of freedom.
    pub chi2_dof: f64,
}

impl RelaxFit {
    /// The fitted γ̇ at z.
    pub fn at(&self, z: f64) -> f64 {
        self.plus * (z / self.ell).exp() + self.minus * (-z / self.ell).exp()
    }
}

/// Fit (z, γ̇, σ) points (see [`RelaxFit`]); ℓ in [0.2, 500] d.
pub fn fit_relaxation(pts: &[(f64, f64, f64)]) -> Option<RelaxFit> {
    if pts.len() < 4 {
        return None;
    }
    let chi2 = |l: f64| -> Option<(f64, f64, f64)> {
        let rows: Vec<_> = pts
            .iter()
            .map(|&(z, g, e)| (vec![(z / l).exp(), (-z / l).exp()], g, Some(e)))
            .collect();
        let f = linear_lsq(&rows)?;
        let c: f64 = pts
            .iter()
            .map(|&(z, g, e)| {
                let m = f.params[0] * (z / l).exp() + f.params[1] * (-z / l).exp();
                ((g - m) / e).powi(2)
            })
            .sum();
        Some((c, f.params[0], f.params[1]))
    };
    let c = |l: f64| chi2(l).map_or(f64::INFINITY, |r| r.0);
    let (lo, hi) = (0.2f64, 500.0f64);
    let ell = fits::minimise_log(c, lo, hi);
    let (cmin, plus, minus) = chi2(ell)?;
    let dof = (pts.len() - 3) as f64;
    let delta = (cmin / dof).max(1.0);
    // walk out on a log grid until χ² rises by delta on each side
    let bound = |dir: f64| -> f64 {
        let mut l = ell;
        for _ in 0..400 {
            l *= (dir * 0.01f64).exp();
            if !(lo..=hi).contains(&l) {
                return f64::INFINITY;
            }
            if c(l) > cmin + delta {
                return l;
            }
        }
        f64::INFINITY
    };
    let (l_lo, l_hi) = (bound(-1.0), bound(1.0));
    let ell_err = if l_lo.is_finite() && l_hi.is_finite() {
        0.5 * (l_hi - l_lo)
    } else {
        f64::INFINITY
    };
    Some(RelaxFit {
        ell,
        ell_err,
        plus,
        minus,
        chi2_dof: cmin / dof,
    })
}

/// A `name,value,error` numbers file (the figures' machine-readable results).
#[derive(Debug, Clone, Default)]
pub struct Numbers {
    /// Entries in order.
    pub rows: Vec<(String, f64, f64, String)>,
}

impl Numbers {
    /// Add an entry with a note (units or provenance).
    pub fn put(&mut self, name: &str, v: f64, e: f64, note: &str) {
        self.rows.push((name.into(), v, e, note.into()));
    }
    /// An entry by name.
    pub fn get(&self, name: &str) -> Option<Val> {
        self.rows
            .iter()
            .find(|r| r.0 == name)
            .map(|r| Val { v: r.1, e: r.2 })
    }
    /// Write it.
    pub fn write(&self, path: &Path, comment: &str) -> Result<(), GrainsError> {
        let mut s = String::new();
        for l in comment.lines() {
            s.push_str(&format!("# {l}\n"));
        }
        s.push_str("name,value,error,note\n");
        for (n, v, e, note) in &self.rows {
            s.push_str(&format!("{n},{v:.8e},{e:.3e},{}\n", note.replace(',', ";")));
        }
        crate::output::write_atomic(path, &s).map_err(|e| io(path, e))
    }
    /// Read one back.
    pub fn read(path: &Path) -> Result<Numbers, GrainsError> {
        let t = Table::read(path)?;
        let k = t
            .names
            .iter()
            .position(|n| n == "name")
            .ok_or_else(|| io(path, "no `name` column"))?;
        let (v, e) = (
            t.col("value")
                .ok_or_else(|| io(path, "no `value` column"))?,
            t.col("error")
                .ok_or_else(|| io(path, "no `error` column"))?,
        );
        let note = t.names.iter().position(|n| n == "note");
        Ok(Numbers {
            rows: (0..t.len())
                .map(|i| {
                    (
                        t.text[k][i].clone(),
                        v[i],
                        e[i],
                        note.map(|n| t.text[n][i].clone()).unwrap_or_default(),
                    )
                })
                .collect(),
        })
    }
}

/// Write a figure's CSV text atomically, an I/O error naming the file.
pub fn write_text(path: &Path, text: &str) -> Result<(), GrainsError> {
    crate::output::write_atomic(path, text).map_err(|e| GrainsError::Io {
        message: e.to_string(),
        path: path.display().to_string(),
    })
}

/// Write a CSV of columns (`header` names them; all columns the same length).
pub fn write_columns(
    path: &Path,
    comment: &str,
    header: &[&str],
    cols: &[Vec<f64>],
) -> Result<(), GrainsError> {
    let mut s = String::new();
    for l in comment.lines() {
        s.push_str(&format!("# {l}\n"));
    }
    s.push_str(&header.join(","));
    s.push('\n');
    let n = cols.iter().map(|c| c.len()).max().unwrap_or(0);
    for i in 0..n {
        let row: Vec<String> = cols
            .iter()
            .map(|c| c.get(i).map_or(String::new(), |v| format!("{v:.6e}")))
            .collect();
        s.push_str(&row.join(","));
        s.push('\n');
    }
    crate::output::write_atomic(path, &s).map_err(|e| io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relaxation_fit_recovers_ell_with_an_error() {
        let (a, b, l) = (0.01, 0.004, 4.0);
        let pts: Vec<_> = (0..21)
            .map(|k| {
                let z = -10.0 + k as f64;
                let g = a * (z / l).exp() + b * (-z / l).exp();
                let noise = if k % 2 == 0 { 1.0 } else { -1.0 } * 0.02 * g;
                (z, g + noise, 0.03 * g)
            })
            .collect();
        let f = fit_relaxation(&pts).unwrap();
        assert!((f.ell - l).abs() < 0.2, "{f:?}");
        assert!(f.ell_err > 0.0 && f.ell_err < 0.5, "{f:?}");
        assert!((f.at(0.0) - (a + b)).abs() < 0.05 * (a + b));
        assert!(fit_relaxation(&pts[..3]).is_none());
    }
}
