//! The results table of a sweep: one row per point, gathered from the point
//! folders (so a sweep run here, one run by SLURM and a resumed one give the
//! same table).

use super::{Sweep, SweepPoint};
use crate::error::GrainsError;
use crate::scenario::{Scenario, ron_options};
use std::collections::HashMap;
use std::path::Path;

/// Columns taken from each point's `meta.json`, after `label`, the swept
/// fields, `status` and `message`.
pub const META_COLUMNS: &[&str] = &[
    "n_grains",
    "steps",
    "shear_steps",
    "strain",
    "dt",
    "tc",
    "neighbor_builds",
    "energy_closure",
    "prepare_steps",
    "prepare_converged",
    "prepare_gap",
    "prepare_sigma_mean",
    "wall_seconds",
    "particle_steps_per_second",
];

/// The columns that depend on the machine's speed, not on the physics.
pub const WALL_TIME_COLUMNS: &[&str] = &["wall_seconds", "particle_steps_per_second"];

/// The time-series columns averaged over the measurement (as `ts_<name>`).
const TS_MEANS: &[&str] = &[
    "gap",
    "sigma_top",
    "tau_top",
    "sigma_bottom",
    "tau_bottom",
    "pressure",
    "ke_trans",
    "ke_rot",
    "z_mean",
];

/// A table of text cells with named columns.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ResultsTable {
    /// Column names.
    pub columns: Vec<String>,
    /// Rows, each as long as `columns` (empty cells for absent values).
    pub rows: Vec<Vec<String>>,
}

fn csv_cell(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// Split one CSV line (quotes as written by [`ResultsTable::to_csv`]).
fn split_csv(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out
}

impl ResultsTable {
    /// The table as CSV: a header line, then one line per row.
    pub fn to_csv(&self) -> String {
        let mut s = String::new();
        for row in std::iter::once(&self.columns).chain(&self.rows) {
            let cells: Vec<String> = row.iter().map(|c| csv_cell(c)).collect();
            s.push_str(&cells.join(","));
            s.push('\n');
        }
        s
    }

    /// Parse CSV written by [`to_csv`](Self::to_csv) (fields without line breaks).
    pub fn from_csv(text: &str) -> Result<Self, String> {
        let mut lines = text.lines().filter(|l| !l.starts_with('#'));
        let columns = split_csv(lines.next().ok_or("empty table")?);
        let mut rows = Vec::new();
        for (i, l) in lines.enumerate() {
            let r = split_csv(l);
            if r.len() != columns.len() {
                return Err(format!(
                    "row {} has {} cells, the header {}",
                    i + 1,
                    r.len(),
                    columns.len()
                ));
            }
            rows.push(r);
        }
        Ok(Self { columns, rows })
    }

    /// Write the CSV atomically.
    pub fn write(&self, path: &Path) -> Result<(), GrainsError> {
        crate::output::write_atomic(path, &self.to_csv()).map_err(|e| GrainsError::Io {
            message: format!("cannot write: {e}"),
            path: path.display().to_string(),
        })
    }

    /// The index of a column.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// The cell of row `row` in column `name` (`None` if either is absent).
    pub fn get(&self, row: usize, name: &str) -> Option<&str> {
        let c = self.column(name)?;
        self.rows.get(row).map(|r| r[c].as_str())
    }

    /// A numeric cell (`None` when empty or not a number).
    pub fn number(&self, row: usize, name: &str) -> Option<f64> {
        self.get(row, name)?.parse().ok()
    }

    /// The table without the given columns (e.g. [`WALL_TIME_COLUMNS`]).
    pub fn without(&self, names: &[&str]) -> Self {
        let keep: Vec<usize> = (0..self.columns.len())
            .filter(|&i| !names.contains(&self.columns[i].as_str()))
            .collect();
        Self {
            columns: keep.iter().map(|&i| self.columns[i].clone()).collect(),
            rows: self
                .rows
                .iter()
                .map(|r| keep.iter().map(|&i| r[i].clone()).collect())
                .collect(),
        }
    }
}

/// Whether `dir/scenario.ron` is the point's scenario (compared parsed, so
/// formatting does not matter).
pub(crate) fn same_scenario(dir: &Path, point: &SweepPoint) -> bool {
    let Ok(text) = std::fs::read_to_string(dir.join("scenario.ron")) else {
        return false;
    };
    match ron_options().from_str::<Scenario>(&text) {
        Ok(s) => s == point.scenario.scenario,
        Err(_) => false,
    }
}

fn json_cell(v: Option<&serde_json::Value>) -> String {
    match v {
        None | Some(serde_json::Value::Null) => String::new(),
        Some(serde_json::Value::String(s)) => s.clone(),
        Some(x) => x.to_string(),
    }
}

/// `name,value,error,unit` files (rheology_scalars.csv, gammadot_summary.csv)
/// as (column, value) pairs: `<prefix><name>` and `<prefix><name>_err`.
fn scalar_file(path: &Path, prefix: &str, out: &mut Vec<(String, String)>) {
    let Ok(text) = std::fs::read_to_string(path) else {
        return;
    };
    let mut header = true;
    for l in text.lines().filter(|l| !l.starts_with('#')) {
        if header {
            header = false;
            continue;
        }
        let f: Vec<&str> = l.split(',').collect();
        if f.len() >= 3 {
            out.push((format!("{prefix}{}", f[0]), f[1].to_string()));
            out.push((format!("{prefix}{}_err", f[0]), f[2].to_string()));
        }
    }
}

/// Means over the measurement phase of `timeseries.csv` as `ts_<column>`,
/// and `ts_mu_top` = ⟨τ_top⟩/⟨σ_top⟩.
fn timeseries_means(path: &Path, out: &mut Vec<(String, String)>) {
    let Ok(text) = std::fs::read_to_string(path) else {
        return;
    };
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let Some(header) = lines.next() else { return };
    let cols: Vec<&str> = header.split(',').collect();
    let Some(phase) = cols.iter().position(|c| *c == "phase") else {
        return;
    };
    let idx: Vec<Option<usize>> = TS_MEANS
        .iter()
        .map(|n| cols.iter().position(|c| c == n))
        .collect();
    let mut sums = vec![0.0f64; TS_MEANS.len()];
    let mut n = 0usize;
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        if f.len() != cols.len() || !matches!(f[phase], "measure" | "2") {
            continue;
        }
        for (k, i) in idx.iter().enumerate() {
            if let Some(i) = i {
                sums[k] += f[*i].parse::<f64>().unwrap_or(f64::NAN);
            }
        }
        n += 1;
    }
    if n == 0 {
        return;
    }
    let mean = |k: usize| sums[k] / n as f64;
    for (k, name) in TS_MEANS.iter().enumerate() {
        if idx[k].is_some() {
            out.push((format!("ts_{name}"), format!("{:e}", mean(k))));
        }
    }
    if let (Some(_), Some(_)) = (idx[1], idx[2]) {
        out.push(("ts_mu_top".into(), format!("{:e}", mean(2) / mean(1))));
    }
    out.push(("ts_samples".into(), n.to_string()));
}

/// The table of a sweep from its point folders under `out_dir`: one row per
/// point, in order; `errors` holds points whose run could not start (status
/// `error`). Columns: `label`, the swept fields, `status`, `message`,
/// [`META_COLUMNS`], then the union over points of the rheology scalars
/// (`<name>`, `<name>_err`), the Γ̇ summary (`gammadot_<name>`…) and the
/// measurement means of the time series (`ts_<name>`), in order of first
/// appearance. `status` is the run's (`completed`, `failed`, `interrupted`,
/// `running`), `missing` without a run, `stale` when the folder holds a run
/// of another scenario (its values are then left out).
pub fn collect(sweep: &Sweep, out_dir: &Path, errors: &HashMap<String, String>) -> ResultsTable {
    let fields = sweep.fields();
    let mut columns: Vec<String> = vec!["label".into()];
    columns.extend(fields.iter().cloned());
    columns.push("status".into());
    columns.push("message".into());
    columns.extend(META_COLUMNS.iter().map(|s| s.to_string()));
    let mut rows: Vec<HashMap<String, String>> = Vec::new();
    for p in &sweep.points {
        let dir = out_dir.join(&p.label);
        let mut row: HashMap<String, String> = HashMap::new();
        row.insert("label".into(), p.label.clone());
        for (f, v) in &p.assignments {
            row.insert(f.clone(), v.clone());
        }
        let meta = std::fs::read_to_string(dir.join("meta.json"))
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
        let status = match (&meta, errors.get(&p.label)) {
            (_, Some(e)) => {
                row.insert("message".into(), e.clone());
                "error".to_string()
            }
            (None, None) => "missing".into(),
            (Some(_), None) if !same_scenario(&dir, p) => "stale".into(),
            (Some(m), None) => {
                let get = |k: &str| json_cell(m.get(k));
                for c in META_COLUMNS {
                    let v = match c.strip_prefix("prepare_") {
                        Some(k) => json_cell(m.get("prepare").and_then(|p| p.get(k))),
                        None => get(c),
                    };
                    row.insert(c.to_string(), v);
                }
                if let Some(msg) = m
                    .get("failure")
                    .and_then(|f| f.get("message"))
                    .and_then(|s| s.as_str())
                {
                    row.insert("message".into(), msg.to_string());
                }
                let mut extra = Vec::new();
                scalar_file(&dir.join("rheology_scalars.csv"), "", &mut extra);
                scalar_file(&dir.join("gammadot_summary.csv"), "gammadot_", &mut extra);
                timeseries_means(&dir.join("timeseries.csv"), &mut extra);
                for (c, v) in extra {
                    if !columns.contains(&c) {
                        columns.push(c.clone());
                    }
                    row.entry(c).or_insert(v);
                }
                get("status")
            }
        };
        row.insert("status".into(), status);
        rows.push(row);
    }
    ResultsTable {
        rows: rows
            .into_iter()
            .map(|mut r| {
                columns
                    .iter()
                    .map(|c| r.remove(c).unwrap_or_default())
                    .collect()
            })
            .collect(),
        columns,
    }
}
