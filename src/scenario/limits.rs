//! Limits on the size of a run, checked by validation before anything is
//! allocated, and the estimate they are checked against (printed by
//! `grains check`).
//!
//! Every array a run allocates is sized by the scenario: the grains (the
//! mobile ones and the wall rows, whose number is `cell.width / d_min`),
//! the lattice sites of the loose start, the cell grids of the neighbour
//! search and of Γ̇, the bins of the profiles, the rows of the in-memory
//! series (one per `every` steps of the run). [`estimate`] computes each in
//! floating point (so that no count overflows) from the loose start's
//! geometry and the gap estimate at φ = 0.82; [`check`] refuses a scenario
//! whose estimate exceeds a limit of [`LimitsSpec`], naming the field that
//! made it large and its position, and how to raise the limit
//! (`limits: (max_memory_mib: …)` in the scenario).

use super::types::*;
use super::validate::Derived;
use crate::error::GrainsError;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// The largest neighbour-grid a run lays out whatever its state (cells):
/// [`crate::broad_phase::cells::CellGrid::layout`] and the Γ̇ cell list
/// make their cells taller rather than exceed it. `limits.max_cells` may
/// not be raised above it, so that every accepted scenario's grids stay
/// below the cap and its results do not depend on it.
pub const GRID_CELL_CAP: u64 = 1 << 28;

/// Bytes per grain of the store, its neighbour pairs and their checkpoint
/// copy (an upper estimate: ~0.35 kB measured at 2000 grains).
const BYTES_PER_GRAIN: f64 = 1024.0;
/// Bytes per cell of a cell grid (start and fill offsets).
const BYTES_PER_CELL: f64 = 8.0;
/// Bytes per row of the time series, the energy budget and the simple-shear series.
const BYTES_PER_ROW: f64 = 192.0;
/// Channels per bin of the rheology profiles (`observe::rheology`'s NCH).
const RHEOLOGY_CHANNELS: f64 = 20.0;

/// Limits of the size of a run (`limits: (...)` in a scenario). Each may be
/// raised on purpose; a scenario above one is refused before it allocates.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct LimitsSpec {
    /// Most grains, the glued wall grains included.
    pub max_grains: u64,
    /// Most cells of one cell grid (neighbour search, Γ̇), at most [`GRID_CELL_CAP`].
    pub max_cells: u64,
    /// Most bins of one observable's profile or histogram.
    pub max_bins: u64,
    /// Most rows of one in-memory series (time series, energy budget, Γ̇ samples).
    pub max_samples: u64,
    /// Most time steps of the whole run (preparation cap, warm-up cap, measurement).
    pub max_steps: u64,
    /// Largest memory estimate of the run, in MiB.
    pub max_memory_mib: u64,
}

impl Default for LimitsSpec {
    fn default() -> Self {
        Self {
            max_grains: 10_000_000,
            max_cells: 1 << 26,
            max_bins: 1_000_000,
            max_samples: 100_000_000,
            max_steps: 10_000_000_000,
            max_memory_mib: 8192,
        }
    }
}

impl LimitsSpec {
    /// Whether these are the default limits (the resolved scenario then
    /// leaves `limits` out, so that its text, and every output, is what it
    /// was before limits existed).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

/// The sizes a scenario asks for, in floating point (no count overflows).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Estimate {
    /// Grains, walls included.
    pub grains: f64,
    /// Sites of the loose start's lattice.
    pub lattice_sites: f64,
    /// Cells of the largest cell grid.
    pub cells: f64,
    /// Bins of the largest profile or histogram.
    pub bins: f64,
    /// Rows of the longest in-memory series.
    pub samples: f64,
    /// Time steps: the preparation's cap, the warm-up's cap and the measurement.
    pub steps: f64,
    /// Memory, in bytes.
    pub memory_bytes: f64,
}

/// What a part of the estimate counts, and so which limit applies.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Grains,
    Sites,
    Cells,
    Bins,
    Rows,
}

/// A contribution to the estimate, with the field to blame.
struct Part {
    kind: Kind,
    what: String,
    field: String,
    count: f64,
    bytes: f64,
}

/// The loose start's lattice (as `prepare::shear_cell` and
/// `simple_shear::loose_box` lay it out): (columns, rows, pitch, height).
fn loose_lattice(s: &Scenario) -> (f64, f64, f64, f64) {
    let g = &s.grains;
    let p = g.polydispersity;
    let width = s.cell.width;
    let d_max = g.diameter * (1.0 + p);
    let mean_d2 = g.diameter * g.diameter * (1.0 + p * p / 3.0);
    let a0 = (PI * mean_d2 / (2.0 * 3f64.sqrt() * s.cell.initial_packing_fraction)).sqrt();
    let mut ncol = (width / a0).floor().max(1.0);
    if width / ncol < d_max && !s.cell.allow_overlaps {
        ncol = (width / d_max).floor().max(1.0);
    }
    let a = width / ncol;
    let nrow = (g.count as f64 / ncol).ceil();
    let height = (nrow + 1.0) * a * 3f64.sqrt() / 2.0 + a + d_max;
    (ncol, nrow, a, height)
}

/// Height of the loose start (the walls' gap, or the simple-shear box),
/// before compression: the largest the cell is meant to be.
pub fn loose_height(s: &Scenario) -> f64 {
    loose_lattice(s).3
}

/// Cells of a grid of cells at least `size` wide over `width × height`.
fn grid(width: f64, height: f64, size: f64) -> f64 {
    (width / size).floor().max(1.0) * ((height / size).floor() + 1.0)
}

fn parts(s: &Scenario, d: &Derived) -> (Vec<Part>, f64) {
    let g = &s.grains;
    let width = s.cell.width;
    let walls = s.simple_shear.is_none();
    let wall_grains = if walls {
        2.0 * ((width / d.d_min).ceil() + 1.0)
    } else {
        0.0
    };
    let (ncol, nrow, _, loose_height) = loose_lattice(s);
    let height = loose_height.max(2.0 * d.gap_estimate);
    let reach = d.d_max + s.time.skin;

    // steps: the preparation's cap, then the shear with the warm-up's cap
    let warm = match &s.run.steady {
        Some(st) => st.max_warmup_strain.max(s.run.warmup_strain),
        None => s.run.warmup_strain,
    };
    let shear_steps = if let Some(ss) = &s.simple_shear {
        let gd = crate::simple_shear::gamma_dot(s, ss);
        (warm + s.run.strain) / gd / d.dt
    } else if s.walls.speed != 0.0 {
        (warm + s.run.strain) * d.gap_estimate / (2.0 * s.walls.speed.abs()) / d.dt
    } else {
        0.0
    };
    let prepare = if walls {
        d.prepare_steps_max as f64
    } else {
        0.0
    };
    let steps = prepare + shear_steps.ceil();
    let measured = if s.run.strain > 0.0 && warm + s.run.strain > 0.0 {
        shear_steps * s.run.strain / (warm + s.run.strain)
    } else {
        0.0
    };

    let mut v = vec![
        Part {
            kind: Kind::Grains,
            what: format!(
                "{} mobile grains and {wall_grains} glued in the walls",
                g.count
            ),
            field: "grains.count".into(),
            count: g.count as f64 + wall_grains,
            bytes: (g.count as f64 + wall_grains) * BYTES_PER_GRAIN,
        },
        Part {
            kind: Kind::Sites,
            what: format!("the loose start's lattice of {ncol} × {nrow} sites"),
            field: "cell.initial_packing_fraction".into(),
            count: ncol * nrow,
            bytes: ncol * nrow * 8.0,
        },
        Part {
            kind: Kind::Cells,
            what: format!(
                "the neighbour grid of cells {reach:.3} wide over {width} × {height:.4e}"
            ),
            field: "cell.initial_packing_fraction".into(),
            count: grid(width, height, reach),
            bytes: grid(width, height, reach) * BYTES_PER_CELL,
        },
    ];
    if wall_grains > g.count as f64 {
        v[0].field = "cell.width".into();
    }
    let series = |v: &mut Vec<Part>, i: usize, every: u64, what: &str, steps: f64, row: f64| {
        let n = (steps / every as f64).ceil() + 1.0;
        v.push(Part {
            kind: Kind::Rows,
            what: format!("{n:.4e} rows of {what} (one every {every} of {steps:.4e} steps)"),
            field: format!("observables[{i}].every"),
            count: n,
            bytes: n * row,
        });
    };
    let bins = |v: &mut Vec<Part>, i: usize, field: &str, bw: f64, per_bin: f64| {
        let n = ((d.gap_estimate * 2.0 + 4.0 * bw) / bw).ceil() + 1.0;
        v.push(Part {
            kind: Kind::Bins,
            what: format!(
                "{n:.4e} bins of width {bw:e} across a gap of about {:.4e}",
                2.0 * d.gap_estimate
            ),
            field: format!("observables[{i}].{field}"),
            count: n,
            bytes: n * per_bin,
        });
    };
    for (i, o) in s.observables.iter().enumerate() {
        match o {
            Observable::TimeSeries(t) => {
                series(&mut v, i, t.every, "the time series", steps, BYTES_PER_ROW)
            }
            Observable::EnergyBudget(e) => series(
                &mut v,
                i,
                e.every,
                "the energy budget",
                steps,
                BYTES_PER_ROW,
            ),
            Observable::Profiles(p) => bins(&mut v, i, "bin_width", p.bin_width, 32.0),
            Observable::Rheology(r) => {
                bins(
                    &mut v,
                    i,
                    "bin_width",
                    r.bin_width,
                    3.0 * RHEOLOGY_CHANNELS * 8.0,
                );
                let n = v[v.len() - 1].count;
                v.push(Part {
                    kind: Kind::Bins,
                    what: format!(
                        "{} blocks of the block averages, {n:.4e} bins each",
                        r.blocks
                    ),
                    field: format!("observables[{i}].blocks"),
                    count: r.blocks as f64,
                    bytes: 2.0 * r.blocks as f64 * n * RHEOLOGY_CHANNELS * 8.0,
                });
            }
            Observable::ShearRateField(f) => {
                let nx = (width / f.x_bin).round().max(1.0);
                v.push(Part {
                    kind: Kind::Bins,
                    what: format!("{nx:.4e} x bins of width {:e}", f.x_bin),
                    field: format!("observables[{i}].x_bin"),
                    count: nx,
                    bytes: 0.0,
                });
                v.push(Part {
                    kind: Kind::Bins,
                    what: format!("{} bins of each PDF", f.pdf_bins),
                    field: format!("observables[{i}].pdf_bins"),
                    count: f.pdf_bins as f64,
                    bytes: f.pdf_bins as f64 * 3.0 * 16.0,
                });
                v.push(Part {
                    kind: Kind::Bins,
                    what: format!("{} blocks of the error bars", f.blocks),
                    field: format!("observables[{i}].blocks"),
                    count: f.blocks as f64,
                    bytes: f.blocks as f64 * 64.0,
                });
                series(
                    &mut v,
                    i,
                    f.every,
                    "the Γ̇ space-time diagram",
                    measured,
                    nx * 8.0 + 48.0,
                );
                let rc = f.cutoff * f.delta;
                let c = grid(width, height, rc);
                v.push(Part {
                    kind: Kind::Cells,
                    what: format!("the Γ̇ cell grid of cells {rc:.4e} wide"),
                    field: format!("observables[{i}].cutoff"),
                    count: c,
                    bytes: c * BYTES_PER_CELL,
                });
            }
            Observable::Snapshots(sn) => {
                let rc = sn.gammadot_cutoff * sn.gammadot_delta;
                let c = grid(width, height, rc);
                v.push(Part {
                    kind: Kind::Cells,
                    what: format!("the Γ̇ cell grid of cells {rc:.4e} wide"),
                    field: format!("observables[{i}].gammadot_cutoff"),
                    count: c,
                    bytes: c * BYTES_PER_CELL,
                });
            }
        }
    }
    if let Some(ss) = &s.simple_shear {
        v.push(Part {
            kind: Kind::Bins,
            what: format!("{} bins of the box profiles", ss.bins),
            field: "simple_shear.bins".into(),
            count: ss.bins as f64,
            bytes: ss.bins as f64 * (2.0 * ss.blocks as f64 + 3.0) * 32.0,
        });
        v.push(Part {
            kind: Kind::Bins,
            what: format!("{} blocks of the box averages", ss.blocks),
            field: "simple_shear.blocks".into(),
            count: ss.blocks as f64,
            bytes: 0.0,
        });
        series(
            &mut v,
            0,
            ss.every,
            "simple_shear.csv",
            steps,
            BYTES_PER_ROW,
        );
        let last = v.len() - 1;
        v[last].field = "simple_shear.every".into();
    }
    (v, steps)
}

/// The sizes `s` asks for (`d` its derived numbers).
pub fn estimate(s: &Scenario, d: &Derived) -> Estimate {
    let (parts, steps) = parts(s, d);
    let mut e = Estimate {
        steps,
        ..Default::default()
    };
    for p in &parts {
        e.memory_bytes += p.bytes;
        let slot = match p.kind {
            Kind::Grains => &mut e.grains,
            Kind::Sites => &mut e.lattice_sites,
            Kind::Cells => &mut e.cells,
            Kind::Bins => &mut e.bins,
            Kind::Rows => &mut e.samples,
        };
        *slot = slot.max(p.count);
    }
    e
}

/// The fields that set a run's step count (its strains, speeds, size and
/// the time step), in the order they are blamed when it is too large.
const STEP_FIELDS: &[&str] = &[
    "run.strain",
    "run.warmup_strain",
    "run.steady.max_warmup_strain",
    "run.max_prepare_time",
    "walls.speed",
    "grains.count",
    "cell.width",
    "simple_shear.inertial_number",
    "contact.stiffness",
    "contact.restitution",
    "time.dt_over_tc",
    "time.dt_over_tosc",
    "walls.pressure",
];

/// The first of `fields` written in `src` (the one that made a derived
/// number what it is), else the first.
fn blame<'a>(src: &str, fields: &[&'a str]) -> &'a str {
    fields
        .iter()
        .find(|f| super::locate_field(src, f).line.is_some())
        .unwrap_or(&fields[0])
}

/// Refuse `s` when its estimate exceeds one of its limits, or when its
/// walls would move more than a tenth of the smallest grain per step (the
/// contacts with them could not be resolved).
pub fn check(s: &Scenario, d: &Derived, src: &str, origin: &str) -> Result<(), GrainsError> {
    let err = |field: &str, message: String| GrainsError::Invalid {
        origin: origin.to_string(),
        field: field.to_string(),
        position: super::locate_field(src, field),
        message,
    };
    let l = &s.limits;
    if l.max_cells > GRID_CELL_CAP {
        return Err(err(
            "limits.max_cells",
            format!(
                "must be at most {GRID_CELL_CAP} (the cell grids' own cap), got {}",
                l.max_cells
            ),
        ));
    }
    // a wall that crosses a tenth of the smallest grain in one step
    if s.simple_shear.is_none() && s.walls.speed.abs() * d.dt > 0.1 * d.d_min {
        let f = blame(
            src,
            &[
                "walls.speed",
                "contact.stiffness",
                "walls.pressure",
                "time.dt_over_tc",
                "time.dt_over_tosc",
            ],
        );
        return Err(err(
            f,
            format!(
                "the walls would move |walls.speed| · dt = {:.4e} per step (walls.speed = {:e}, dt = {:.4e}), \
                 more than a tenth of the smallest grain ({:.4}): their contacts cannot be resolved; \
                 lower the speed or the time step",
                s.walls.speed.abs() * d.dt,
                s.walls.speed,
                d.dt,
                0.1 * d.d_min
            ),
        ));
    }
    let (parts, steps) = parts(s, d);
    // above the limit, or not a number
    let over = |count: f64, limit: u64| count.is_nan() || count > limit as f64;
    // each part against its limit (Err: the refusal)
    let part_ok = |p: &Part| -> Result<(), GrainsError> {
        let (limit, name) = match p.kind {
            Kind::Cells => (l.max_cells, "max_cells"),
            Kind::Rows => (l.max_samples, "max_samples"),
            Kind::Grains => (l.max_grains, "max_grains"),
            // the lattice has fewer sites than grains plus a row
            Kind::Sites => (l.max_grains.saturating_mul(4), "max_grains"),
            Kind::Bins => (l.max_bins, "max_bins"),
        };
        if over(p.count, limit) {
            return Err(err(
                &p.field,
                format!(
                    "asks for {} ({:.4e}), above the limit {limit}; raise it with \
                     `limits: ({name}: …)` if you mean it",
                    p.what, p.count
                ),
            ));
        }
        Ok(())
    };
    for p in parts.iter().filter(|p| p.kind != Kind::Rows) {
        part_ok(p)?;
    }
    // the step count before the series: their rows follow from it, and the
    // field to blame for too many steps is the one that asked for them
    if over(steps, l.max_steps) {
        let f = blame(src, STEP_FIELDS);
        return Err(err(
            f,
            format!(
                "the run would take about {steps:.4e} steps (dt = {:.4e}), above the limit {}; \
                 raise it with `limits: (max_steps: …)` if you mean it",
                d.dt, l.max_steps
            ),
        ));
    }
    for p in parts.iter().filter(|p| p.kind == Kind::Rows) {
        part_ok(p)?;
    }
    let total: f64 = parts.iter().map(|p| p.bytes).sum();
    let mib = total / (1024.0 * 1024.0);
    if over(mib, l.max_memory_mib) {
        let big = parts
            .iter()
            .max_by(|a, b| a.bytes.total_cmp(&b.bytes))
            .expect("the grains are always a part");
        // the largest part's field, else (a default) the given field that
        // made it large: the step count for a series' rows, the bin width
        // for a profile's blocks, else the cell's size
        let mut fields: Vec<&str> = vec![big.field.as_str()];
        let bin_width = big.field.replace(".blocks", ".bin_width");
        if big.kind == Kind::Rows {
            fields.extend_from_slice(STEP_FIELDS);
        } else if big.field.ends_with(".blocks") {
            fields.push(&bin_width);
        }
        fields.extend_from_slice(&["grains.count", "cell.width"]);
        return Err(err(
            blame(src, &fields),
            format!(
                "the run would need about {mib:.4e} MiB, above the limit {} MiB; the largest part is {} \
                 ({:.4e} MiB); raise the limit with `limits: (max_memory_mib: …)` if the machine has it",
                l.max_memory_mib,
                big.what,
                big.bytes / (1024.0 * 1024.0)
            ),
        ));
    }
    Ok(())
}

/// Refuse a second observable of a kind, or a second plugin of a name:
/// both would write the same files and hold the same checkpoint key. The
/// error is positioned at the second entry.
pub(super) fn duplicates(s: &Scenario, src: &str, origin: &str) -> Result<(), GrainsError> {
    let err = |field: String, message: String| GrainsError::Invalid {
        origin: origin.to_string(),
        position: super::locate_field(src, &field),
        field,
        message,
    };
    for (k, o) in s.observables.iter().enumerate() {
        let kind = std::mem::discriminant(o);
        if let Some(j) = s.observables[..k]
            .iter()
            .position(|p| std::mem::discriminant(p) == kind)
        {
            let name = format!("{o:?}");
            let name = name.split('(').next().unwrap_or("");
            return Err(err(
                format!("observables[{k}]"),
                format!(
                    "a second {name} (the first is observables[{j}]): each observable at most \
                     once, as both would write the same files"
                ),
            ));
        }
    }
    for (k, p) in s.plugins.iter().enumerate() {
        if let Some(j) = s.plugins[..k].iter().position(|q| q.name == p.name) {
            return Err(err(
                format!("plugins[{k}].name"),
                format!(
                    "plugin `{}` is named twice (the first is plugins[{j}]): each plugin at most once",
                    p.name
                ),
            ));
        }
    }
    Ok(())
}

/// The inputs of the contact time scales, with their defaults.
const SCALE_INPUTS: [(&str, f64); 5] = [
    ("walls.pressure", 1.0),
    ("contact.stiffness", 1.0e4),
    ("grains.density", 1.0),
    ("grains.diameter", 1.0),
    ("contact.restitution", 0.1),
];

/// Refuse time scales (t_c, t_osc, the stability limit) that are not
/// normal positive numbers: they come from k_n = stiffness · pressure and
/// the mean mass, and an overflow or underflow there leaves dt meaningless.
/// The field blamed is the one given in the file farthest (in orders of
/// magnitude) from its default; the message names every input.
pub(super) fn time_scales(
    s: &Scenario,
    src: &str,
    origin: &str,
    scales: [(&str, f64); 3],
) -> Result<(), GrainsError> {
    let Some((name, v)) = scales
        .iter()
        .find(|(_, v)| !(v.is_finite() && v.is_normal() && *v > 0.0))
    else {
        return Ok(());
    };
    let value = |f: &str| match f {
        "walls.pressure" => s.walls.pressure,
        "contact.stiffness" => s.contact.stiffness,
        "grains.density" => s.grains.density,
        "grains.diameter" => s.grains.diameter,
        _ => s.contact.restitution,
    };
    let given = |f: &str| super::locate_field(src, f).line.is_some();
    let field = SCALE_INPUTS
        .iter()
        .filter(|(f, _)| given(f))
        .max_by(|a, b| {
            let far = |(f, d): &(&str, f64)| (value(f).abs() / d).log10().abs();
            far(a).total_cmp(&far(b))
        })
        .map_or("contact.stiffness", |(f, _)| f);
    let inputs: Vec<String> = SCALE_INPUTS
        .iter()
        .map(|(f, _)| {
            format!(
                "{f} = {:e}{}",
                value(f),
                if given(f) { "" } else { " (default)" }
            )
        })
        .collect();
    Err(GrainsError::Invalid {
        origin: origin.to_string(),
        field: field.to_string(),
        position: super::locate_field(src, field),
        message: format!(
            "{name} = {v:e} is not a normal positive number, so no time step can be derived: \
             k_n = stiffness · pressure = {:e} and the mean mass come from {}; bring these \
             closer to their defaults",
            s.contact.stiffness * s.walls.pressure,
            inputs.join(", ")
        ),
    })
}
