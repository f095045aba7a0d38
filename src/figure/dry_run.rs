//! `grains figure NAME --dry-run` (and `grains figure all --dry-run`):
//! every run that will really run — the calibration and ℓ runs a figure
//! triggers included, the runs already completed in the output tree
//! skipped — with its packing (compressed, shared with an earlier run, or
//! taken from the packing cache) and the estimated CPU time.
//!
//! The CPU time is particle-steps × nanoseconds per particle-step, the
//! latter measured on the spot by a probe: for each kind of run in the
//! plan (walls or simple shear, frictional or not, body forces, energy
//! budget, rheology and Γ̇ observables) a cell of at most
//! [`PROBE_GRAINS`] grains of that scenario is compressed (at most
//! [`PROBE_PREPARE_TIME`]) and sheared [`PROBE_STEPS`] timed steps on one
//! thread. Shear steps come from the
//! scenario's gap estimate (warm-up at its minimum, and at its cap for the
//! upper figure); the compression is bounded by its step cap.

use super::plan::PlannedRun;
use super::{FigureName, FigureOptions, dependencies, dependency_numbers, planned_runs, runs_dir};
use crate::error::GrainsError;
use crate::scenario::{LoadedScenario, Observable, Scenario};
use crate::sim::{SimOptions, Simulation};
use std::collections::BTreeMap;
use std::fmt::Write;
use std::time::Instant;

/// Largest cell of a probe, in mobile grains.
pub const PROBE_GRAINS: usize = 600;
/// Longest compression of a probe cell, in time units.
pub const PROBE_PREPARE_TIME: f64 = 10.0;
/// Timed shear steps of a probe.
pub const PROBE_STEPS: u64 = 500;

/// One run of the plan.
#[derive(Debug, Clone)]
pub struct DryRunEntry {
    /// The figure it belongs to.
    pub figure: FigureName,
    /// Its folder name.
    pub run: String,
    /// Mobile grains.
    pub grains: usize,
    /// `run`, `resume` (from its checkpoint) or `skip` (completed).
    pub state: String,
    /// `compress KEY`, `shared KEY` (compressed by an earlier run of the
    /// plan), `cached KEY` (in the packing cache) or `-` (no compression).
    pub packing: String,
    /// Shear steps with the warm-up at its minimum.
    pub shear_steps: u64,
    /// Shear steps with the warm-up at its cap.
    pub shear_steps_cap: u64,
    /// Compression steps, at most (0 when shared or cached).
    pub prepare_steps_max: u64,
    /// The probe kind (see [`kind_of`]).
    pub kind: String,
}

/// The whole plan: why each figure is made, and its runs.
#[derive(Debug, Clone, Default)]
pub struct DryRun {
    /// Each figure made, in order, with why.
    pub figures: Vec<(FigureName, String)>,
    /// Dependencies read from numbers already made.
    pub notes: Vec<String>,
    /// Every run.
    pub entries: Vec<DryRunEntry>,
    /// The scenario of the first run of each kind (what the probe runs).
    pub kinds: BTreeMap<String, LoadedScenario>,
}

/// The kind of a run, for the probe: what changes the cost of a step.
pub fn kind_of(s: &Scenario) -> String {
    let mut k = vec![if s.simple_shear.is_some() {
        "simple shear"
    } else {
        "walls"
    }];
    k.push(
        if s.contact.friction > 0.0 && s.contact.tangential_ratio > 0.0 {
            "frictional"
        } else {
            "frictionless"
        },
    );
    if !s.forcing.is_empty() {
        k.push("body forces");
    }
    let has = |f: fn(&Observable) -> bool| s.observables.iter().any(f);
    if has(|o| matches!(o, Observable::EnergyBudget(_))) {
        k.push("energy budget");
    }
    if has(|o| matches!(o, Observable::Rheology(_))) {
        k.push("rheology");
    }
    if has(|o| matches!(o, Observable::ShearRateField(_))) {
        k.push("Γ̇ field");
    }
    k.join(" + ")
}

fn add(
    opts: &FigureOptions,
    name: FigureName,
    why: String,
    out: &mut DryRun,
) -> Result<(), GrainsError> {
    if out.figures.iter().any(|(n, _)| *n == name) {
        return Ok(());
    }
    for (dep, key) in dependencies(name) {
        if out.figures.iter().any(|(n, _)| *n == dep) {
            continue;
        }
        match dependency_numbers(opts, dep, key) {
            Ok(p) => out.notes.push(format!(
                "{}: `{key}` read from {}",
                name.name(),
                p.display()
            )),
            Err(p) if opts.calibration.is_some() => {
                return Err(GrainsError::Invalid {
                    origin: "command line".into(),
                    field: "--calibration".into(),
                    position: Default::default(),
                    message: format!(
                        "{} has no `{key}` (make the `{}` figure into that tree first)",
                        p.display(),
                        dep.name()
                    ),
                });
            }
            Err(p) => add(
                opts,
                dep,
                format!("needed by {} (no `{key}` in {})", name.name(), p.display()),
                out,
            )?,
        }
    }
    out.figures.push((name, why));
    Ok(())
}

/// Steps of shear for a strain at the scenario's gap estimate.
fn cap_steps(l: &LoadedScenario) -> u64 {
    let s = &l.scenario;
    let d = &l.derived;
    if s.simple_shear.is_some() {
        return d.shear_steps_estimate;
    }
    let warm = s.run.warmup_strain;
    let cap = s
        .run
        .steady
        .as_ref()
        .map_or(warm, |st| st.max_warmup_strain.max(warm));
    let total = warm + s.run.strain;
    if total <= 0.0 {
        return d.shear_steps_estimate;
    }
    (d.shear_steps_estimate as f64 * (cap + s.run.strain) / total).ceil() as u64
}

/// Every run the figures `targets` make, their dependencies first.
pub fn plan(opts: &FigureOptions, targets: &[FigureName]) -> Result<DryRun, GrainsError> {
    let mut out = DryRun::default();
    for &t in targets {
        add(opts, t, "requested".into(), &mut out)?;
    }
    let mut compressed: BTreeMap<String, String> = BTreeMap::new();
    for (name, _) in out.figures.clone() {
        let runs: Vec<PlannedRun> = planned_runs(opts, name)?;
        let sweep = super::runner::sweep_of(name.name(), &runs)?;
        let root = runs_dir(opts, name);
        for (r, p) in runs.iter().zip(&sweep.points) {
            let dir = root.join(&r.folder);
            let state = match crate::sweep::point_state(&dir, p).as_str() {
                "completed" => "skip",
                "interrupted" | "running"
                    if dir.join(crate::checkpoint::CHECKPOINT_FILE).is_file() =>
                {
                    "resume"
                }
                _ => "run",
            };
            let l = &r.loaded;
            let key = crate::cache::key(l);
            let (packing, prep) = match (&key, state) {
                (_, "skip") => ("-".to_string(), 0),
                (None, _) => ("-".to_string(), 0),
                (Some(k), _) => {
                    let short = &k.hex[..8];
                    let cache = opts.packing_cache.as_deref();
                    if state == "resume" {
                        (format!("resume {short}"), l.derived.prepare_steps_max)
                    } else if let (Some(_), Some(first)) = (cache, compressed.get(&k.hex)) {
                        (format!("shared {short} ({first})"), 0)
                    } else if cache
                        .and_then(|d| crate::cache::lookup(&crate::cache::entry_path(d, k), k))
                        .is_some_and(|(_, files)| files)
                    {
                        (format!("cached {short}"), 0)
                    } else {
                        compressed.insert(k.hex.clone(), format!("{}/{}", name.name(), r.folder));
                        (format!("compress {short}"), l.derived.prepare_steps_max)
                    }
                }
            };
            let kind = kind_of(&l.scenario);
            if state != "skip" {
                out.kinds.entry(kind.clone()).or_insert_with(|| l.clone());
            }
            out.entries.push(DryRunEntry {
                figure: name,
                run: r.folder.clone(),
                grains: l.scenario.grains.count,
                state: state.into(),
                packing,
                shear_steps: if state == "skip" {
                    0
                } else {
                    l.derived.shear_steps_estimate
                },
                shear_steps_cap: if state == "skip" { 0 } else { cap_steps(l) },
                prepare_steps_max: prep,
                kind,
            });
        }
    }
    Ok(out)
}

/// What the probe measured: nanoseconds per particle-step by kind (or why
/// it could not), and its own wall seconds.
#[derive(Debug, Clone, Default)]
pub struct Probe {
    /// Kind → ns per particle-step, or the error.
    pub ns: BTreeMap<String, Result<f64, String>>,
    /// Wall seconds of the probe.
    pub seconds: f64,
}

/// A small cell of a scenario for the probe.
fn probe_scenario(l: &LoadedScenario) -> Result<LoadedScenario, GrainsError> {
    use crate::scenario::ron_value;
    let s = &l.scenario;
    let mut set = Vec::new();
    if s.simple_shear.is_none() && s.grains.count > PROBE_GRAINS {
        let f = PROBE_GRAINS as f64 / s.grains.count as f64;
        set.push(("grains.count".to_string(), ron_value(&PROBE_GRAINS)));
        // the same height: the width in proportion
        set.push(("cell.width".into(), ron_value(&(s.cell.width * f).max(6.0))));
    }
    set.push(("run.checkpoint_every".into(), ron_value(&u64::MAX)));
    // dense enough to have the contacts of a sheared packing, cheap enough
    // to be a probe
    let prepare = s.run.max_prepare_time.min(PROBE_PREPARE_TIME);
    set.push(("run.max_prepare_time".into(), ron_value(&prepare)));
    crate::scenario::set_fields(l, &set, &format!("probe of {}", l.origin))
}

fn probe_one(l: &LoadedScenario) -> Result<f64, String> {
    let small = probe_scenario(l).map_err(|e| e.to_string())?;
    let mut sim = Simulation::new(
        &small,
        &SimOptions {
            threads: 1,
            out_dir: None,
            registry: Default::default(),
        },
    )
    .map_err(|e| e.to_string())?;
    let stop = std::sync::atomic::AtomicBool::new(false);
    if small.scenario.simple_shear.is_none() {
        sim.prepare(&stop, &mut |_| {});
        sim.start_shear();
    }
    sim.steps(100);
    let t0 = Instant::now();
    sim.steps(PROBE_STEPS);
    let secs = t0.elapsed().as_secs_f64();
    let n = sim.store().n_free.max(1);
    Ok(secs * 1e9 / (n as f64 * PROBE_STEPS as f64))
}

/// Measure each kind of run of the plan (see the module doc).
pub fn probe(plan: &DryRun) -> Probe {
    let t0 = Instant::now();
    let ns = plan
        .kinds
        .iter()
        .map(|(k, l)| (k.clone(), probe_one(l)))
        .collect();
    Probe {
        ns,
        seconds: t0.elapsed().as_secs_f64(),
    }
}

fn hours(s: f64) -> String {
    if s >= 3600.0 {
        format!("{s:.0} s = {:.1} h", s / 3600.0)
    } else {
        format!("{s:.0} s")
    }
}

/// The listing: a CSV of the runs between `#` comment lines (why each
/// figure is made, the totals and the CPU-time estimate).
pub fn render(opts: &FigureOptions, plan: &DryRun, probe: &Probe) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "# grains figure --dry-run{}: output tree {}, point sets {}, packing cache {}",
        if opts.quick { " --quick" } else { "" },
        opts.out.display(),
        opts.plans.display(),
        opts.packing_cache
            .as_ref()
            .map_or("off".to_string(), |d| d.display().to_string())
    );
    for (f, why) in &plan.figures {
        let n = plan.entries.iter().filter(|e| e.figure == *f).count();
        let _ = writeln!(o, "# {}: {n} runs, {why}", f.name());
    }
    for n in &plan.notes {
        let _ = writeln!(o, "# {n}");
    }
    let _ = writeln!(
        o,
        "figure,run,grains,state,packing,shear_steps,shear_steps_cap,prepare_steps_max,ns_per_particle_step,cpu_seconds,cpu_seconds_cap"
    );
    let (mut lo, mut hi, mut prep, mut unknown) = (0.0, 0.0, 0.0, 0usize);
    let (mut to_run, mut skipped, mut compress, mut shared, mut cached) = (0, 0, 0, 0, 0);
    for e in &plan.entries {
        let ns = match probe.ns.get(&e.kind) {
            Some(Ok(v)) => *v,
            _ => f64::NAN,
        };
        let g = e.grains as f64;
        let cpu = g * e.shear_steps as f64 * ns * 1e-9;
        let cpu_cap = g * e.shear_steps_cap as f64 * ns * 1e-9;
        let cpu_prep = g * e.prepare_steps_max as f64 * ns * 1e-9;
        if e.state == "skip" {
            skipped += 1;
        } else {
            to_run += 1;
            if ns.is_finite() {
                lo += cpu;
                hi += cpu_cap;
                prep += cpu_prep;
            } else {
                unknown += 1;
            }
        }
        match e.packing.split(' ').next() {
            Some("compress") => compress += 1,
            Some("shared") => shared += 1,
            Some("cached") => cached += 1,
            _ => {}
        }
        let _ = writeln!(
            o,
            "{},{},{},{},{},{},{},{},{:.1},{:.1},{:.1}",
            e.figure.name(),
            e.run,
            e.grains,
            e.state,
            e.packing,
            e.shear_steps,
            e.shear_steps_cap,
            e.prepare_steps_max,
            ns,
            cpu + cpu_prep,
            cpu_cap + cpu_prep
        );
    }
    let _ = writeln!(
        o,
        "# {to_run} runs will run ({skipped} completed in the output tree, skipped); packings: {compress} to compress, {shared} shared with an earlier run of the plan, {cached} from the packing cache"
    );
    let _ = writeln!(
        o,
        "# estimated CPU time: {} shearing with every warm-up at its minimum, up to {} with every warm-up at its cap, plus at most {} compressing (the step cap; compressions usually converge far sooner); one thread per run: wall time ≈ CPU time / --jobs",
        hours(lo),
        hours(hi),
        hours(prep)
    );
    if unknown > 0 {
        let _ = writeln!(o, "# {unknown} runs have no estimate (their probe failed)");
    }
    let kinds: Vec<String> = probe
        .ns
        .iter()
        .map(|(k, v)| match v {
            Ok(ns) => format!("{k}: {ns:.0} ns"),
            Err(m) => format!("{k}: probe failed ({m})"),
        })
        .collect();
    let _ = writeln!(
        o,
        "# an estimate from a probe, not a measurement of the runs: ns per particle-step measured here ({:.1} s) over {PROBE_STEPS} shear steps of a cell of at most {PROBE_GRAINS} grains of each kind (small cells cost more per particle-step), on one thread of this machine as loaded now: {}",
        probe.seconds,
        kinds.join("; ")
    );
    o
}
