//! Whole-scenario benchmarks (`grains bench`): particle-steps per second of
//! the shear phase, the time split by system set, the neighbour-rebuild
//! frequency and cost, and the peak memory of the process; plus the scaling
//! measurement over cell widths (`grains bench --scale`) and its plot.
//!
//! Nothing here asserts on speed: these are measurements, not tests.
//!
//! The per-set split comes from an opt-in profiler
//! ([`Simulation::enable_profiler`]): one tiny timestamp system before each
//! [`crate::schedule::StepSet`] and one after the last, each reading the monotonic clock once
//! and accumulating into [`SetTimes`]. A simulation that does not enable it
//! schedules nothing extra.
//!
//! Wide cells (`--width-factor K`): preparing a loose start of K × 2000 grains
//! costs K times the (already long) compression of the base cell, so a wide
//! cell is instead made by preparing and shearing the base cell, then tiling
//! its state K times along x (walls included; the tiles are periodic images,
//! so the seams are ordinary contacts), with a small seeded velocity jitter
//! so the copies decorrelate. The timed steps are shear steps of that tiled
//! cell after a short warm-up; its compression is not re-run.

use crate::broad_phase::NeighborList;
use crate::error::GrainsError;
use crate::plugin::PluginRegistry;
use crate::scenario::LoadedScenario;
use crate::sim::{SimOptions, Simulation};
use crate::store::{FREE, GrainInit, GrainStore};
use bevy_ecs::prelude::*;
use glam::DVec2;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// Names of the profiled sets, in execution order (as in [`crate::schedule::StepSet::ALL`]).
pub const SET_NAMES: [&str; 7] = [
    "Drift",
    "Broad",
    "Contacts",
    "BodyForces",
    "WallControl",
    "Kick",
    "Observe",
];

pub use crate::schedule::{SetTimes, add_set_timers};

fn proc_status_kib(key: &str) -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with(key))?;
    line[key.len()..]
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()
}

/// Peak resident memory of this process in bytes (`VmHWM` of
/// `/proc/self/status`), `None` where it cannot be read.
pub fn peak_memory_bytes() -> Option<u64> {
    proc_status_kib("VmHWM:").map(|k| k * 1024)
}

/// Current resident memory of this process in bytes (`VmRSS`).
pub fn current_memory_bytes() -> Option<u64> {
    proc_status_kib("VmRSS:").map(|k| k * 1024)
}

/// CPU time and run-queue wait time summed over this process's threads, in
/// seconds (`/proc/self/task/*/schedstat`): the wait tells how long the
/// benchmark's threads were runnable but had no core (a shared machine).
pub fn sched_seconds() -> (f64, f64) {
    let (mut cpu, mut wait) = (0u64, 0u64);
    if let Ok(dir) = std::fs::read_dir("/proc/self/task") {
        for e in dir.flatten() {
            if let Ok(s) = std::fs::read_to_string(e.path().join("schedstat")) {
                let mut it = s.split_whitespace().map(|x| x.parse::<u64>().unwrap_or(0));
                cpu += it.next().unwrap_or(0);
                wait += it.next().unwrap_or(0);
            }
        }
    }
    (cpu as f64 * 1e-9, wait as f64 * 1e-9)
}

/// The 1-minute load average of the machine.
pub fn load_average() -> f64 {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(f64::NAN)
}

/// Reset the peak-memory mark to the current resident size (Linux
/// `/proc/self/clear_refs` with `5`); returns whether it worked.
pub fn reset_peak_memory() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// What to measure.
#[derive(Clone)]
pub struct BenchOptions {
    /// Timed shear steps.
    pub steps: u64,
    /// Shear steps before timing (on the base cell when tiling).
    pub warmup: u64,
    /// Worker threads (0 = the simulator's automatic choice).
    pub threads: usize,
    /// Tile the prepared cell this many times along x (1 = the scenario as is).
    pub width_factor: usize,
    /// Shear steps of the tiled cell before timing (includes its first list build).
    pub tiled_warmup: u64,
    /// Enable the per-set profiler during the timed steps.
    pub profile: bool,
    /// Plugins the scenario may name.
    pub registry: PluginRegistry,
    /// The packing cache's folder (`None`: compress, store nothing): the
    /// base cell's compressed state is taken from it or stored in it (see
    /// [`crate::cache`]).
    pub packing_cache: Option<std::path::PathBuf>,
}

impl Default for BenchOptions {
    fn default() -> Self {
        Self {
            steps: 20_000,
            warmup: 5_000,
            threads: 1,
            width_factor: 1,
            tiled_warmup: 300,
            profile: true,
            registry: PluginRegistry::default(),
            packing_cache: None,
        }
    }
}

/// Time spent in one step set during the timed steps.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SetShare {
    /// The set.
    pub set: String,
    /// Seconds in total.
    pub seconds: f64,
    /// Nanoseconds per particle-step.
    pub ns_per_particle_step: f64,
    /// Fraction of the profiled time.
    pub fraction: f64,
}

/// What one benchmark measured.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct BenchReport {
    /// Scenario name.
    pub scenario: String,
    /// How the timed cell was made and what was timed.
    pub mode: String,
    /// Mobile grains N.
    pub n_grains: usize,
    /// Glued wall grains.
    pub n_wall_grains: usize,
    /// Threads of the simulation's pool.
    pub threads: usize,
    /// Time step.
    pub dt: f64,
    /// Binary contact time t_c.
    pub tc: f64,
    /// Timed steps.
    pub steps: u64,
    /// Wall seconds of the timed steps.
    pub wall_seconds: f64,
    /// N × steps / wall seconds.
    pub particle_steps_per_second: f64,
    /// Wall nanoseconds per particle-step.
    pub ns_per_particle_step: f64,
    /// Simulated time per wall second (steps × dt / wall seconds).
    pub sim_time_per_wall_second: f64,
    /// Neighbour-list builds during the timed steps.
    pub neighbor_builds: u64,
    /// Timed steps per build.
    pub steps_per_build: f64,
    /// Wall milliseconds of one list rebuild, timed separately after the run.
    pub rebuild_ms: f64,
    /// Candidate pairs in the list, per mobile grain.
    pub pairs_per_grain: f64,
    /// Pairs in contact, per mobile grain (free–free counted once).
    pub contacts_per_grain: f64,
    /// Time per step set (empty if not profiled).
    pub sets: Vec<SetShare>,
    /// Fraction of the wall time the profiler attributed to sets.
    pub profiled_fraction: f64,
    /// Peak resident memory of the process, bytes (`VmHWM`).
    pub peak_memory_bytes: u64,
    /// Resident memory just before the timed cell was built, bytes.
    pub baseline_memory_bytes: u64,
    /// Whether the peak mark was reset before building the timed cell.
    pub peak_reset: bool,
    /// Peak memory per mobile grain, bytes.
    pub peak_bytes_per_grain: f64,
    /// (peak − baseline) per mobile grain, bytes: what the cell itself costs.
    pub incremental_bytes_per_grain: f64,
    /// CPU seconds of all threads during the timed steps (spinning rayon
    /// workers count).
    pub cpu_seconds: f64,
    /// CPU nanoseconds per particle-step (all threads): with one thread, a
    /// figure that other load on a shared machine inflates much less than the
    /// wall time.
    pub cpu_ns_per_particle_step: f64,
    /// Seconds the threads were runnable but waiting for a core during the
    /// timed steps (other load on the machine).
    pub runqueue_wait_seconds: f64,
    /// 1-minute load average when the timed steps started.
    pub load_average: f64,
    /// Compression steps of the (base) cell.
    pub prepare_steps: u64,
    /// Wall seconds of the compression (of reading it, from the cache).
    pub prepare_seconds: f64,
    /// Where the base cell's packing came from.
    pub packing: Option<crate::cache::PackingInfo>,
}

impl BenchReport {
    /// A human-readable summary followed by one `key=value` line for scripts.
    pub fn print(&self) {
        println!(
            "grains bench: {} — {} mobile + {} wall grains, {} thread(s), dt = {:.4e} (t_c = {:.4e})",
            self.scenario, self.n_grains, self.n_wall_grains, self.threads, self.dt, self.tc
        );
        println!("  timed: {}", self.mode);
        if let Some(p) = &self.packing {
            println!("  {}", p.describe());
        }
        println!(
            "  {} steps in {:.3} s: {:.4e} particle-steps/s, {:.2} ns per particle-step, {:.4} time units per wall second",
            self.steps,
            self.wall_seconds,
            self.particle_steps_per_second,
            self.ns_per_particle_step,
            self.sim_time_per_wall_second
        );
        println!(
            "  neighbour list: {} builds (every {:.0} steps), {:.3} ms per rebuild, {:.2} candidate pairs and {:.2} contacts per grain",
            self.neighbor_builds,
            self.steps_per_build,
            self.rebuild_ms,
            self.pairs_per_grain,
            self.contacts_per_grain
        );
        println!(
            "  machine: load average {:.2} at start; threads used {:.2} s of CPU ({:.2} ns per particle-step) and waited {:.3} s for a core ({:.1} % of the wall time)",
            self.load_average,
            self.cpu_seconds,
            self.cpu_ns_per_particle_step,
            self.runqueue_wait_seconds,
            100.0 * self.runqueue_wait_seconds / self.wall_seconds
        );
        if !self.sets.is_empty() {
            println!(
                "  per set ({:.1} % of the wall time profiled):",
                100.0 * self.profiled_fraction
            );
            for s in &self.sets {
                println!(
                    "    {:<12} {:>8.3} s {:>7.2} ns/particle-step {:>6.1} %",
                    s.set,
                    s.seconds,
                    s.ns_per_particle_step,
                    100.0 * s.fraction
                );
            }
        }
        println!(
            "  peak memory (VmHWM): {:.1} MiB = {:.0} bytes per grain ({:.0} bytes per grain above the {:.1} MiB before the cell was built{})",
            self.peak_memory_bytes as f64 / 1048576.0,
            self.peak_bytes_per_grain,
            self.incremental_bytes_per_grain,
            self.baseline_memory_bytes as f64 / 1048576.0,
            if self.peak_reset {
                ""
            } else {
                "; peak mark not reset"
            }
        );
        let mut kv = format!(
            "scenario={} n_grains={} threads={} steps={} wall_s={:.3} steps_per_s={:.1} particle_steps_per_s={:.4e} ns_per_particle_step={:.3} sim_time_per_wall_s={:.4} neighbor_builds={} steps_per_build={:.1} rebuild_ms={:.3} peak_bytes={} bytes_per_grain={:.0} prepare_steps={} load={:.2} runqueue_wait_s={:.3} cpu_ns_per_particle_step={:.3}",
            self.scenario,
            self.n_grains,
            self.threads,
            self.steps,
            self.wall_seconds,
            self.steps as f64 / self.wall_seconds,
            self.particle_steps_per_second,
            self.ns_per_particle_step,
            self.sim_time_per_wall_second,
            self.neighbor_builds,
            self.steps_per_build,
            self.rebuild_ms,
            self.peak_memory_bytes,
            self.peak_bytes_per_grain,
            self.prepare_steps,
            self.load_average,
            self.runqueue_wait_seconds,
            self.cpu_ns_per_particle_step
        );
        for s in &self.sets {
            kv.push_str(&format!(" t_{}={:.4}", s.set, s.seconds));
        }
        println!("{kv}");
    }
}

/// The scenario with its cell widened K times: `cell.width × K` and
/// `grains.count × K` (a polyline wall's period repeated K times,
/// everything else unchanged), re-validated.
pub fn widen(loaded: &LoadedScenario, k: usize) -> Result<LoadedScenario, GrainsError> {
    let mut l = loaded.clone();
    let w0 = l.scenario.cell.width;
    l.scenario.cell.width *= k as f64;
    // a polyline wall lists one period of the old width: repeat it
    let walls = &mut l.scenario.walls;
    for p in std::iter::once(&mut walls.profile).chain(walls.bottom_profile.as_mut()) {
        if let crate::scenario::WallProfile::Polyline { points } = p {
            // (a closing vertex written at x = width is the next period's first)
            let one: Vec<(f64, f64)> = points.iter().filter(|q| q.0 < w0).copied().collect();
            *points = (0..k)
                .flat_map(|c| one.iter().map(move |q| (q.0 + c as f64 * w0, q.1)))
                .collect();
        }
    }
    l.scenario.grains.count *= k;
    if k != 1 {
        l.scenario.name = format!("{}_x{}", l.scenario.name, k);
    }
    let src = l.resolved_ron();
    LoadedScenario::from_str(&src, &format!("{} (width × {k})", loaded.origin))
}

/// The state of a shear cell tiled `k` times along x: every disk (walls
/// included) copied at x + c·width for c = 0..k, mobile grains of the copies
/// c > 0 given a seeded random velocity jitter of magnitude up to `jitter`
/// per component. Returns the disks and the walls' centre-line heights.
pub fn tiled_packing(
    sim: &mut Simulation,
    k: usize,
    jitter: f64,
    seed: u64,
) -> (Vec<GrainInit>, [f64; 2]) {
    let (b, t) = sim.walls().expect("tiling needs a shear cell");
    let st = sim.store();
    let w = st.width;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = Vec::with_capacity(st.len() * k);
    for c in 0..k {
        let dx = c as f64 * w;
        for s in 0..st.len() {
            let mut vel = st.vel[s];
            if st.body[s] == FREE && c > 0 && jitter > 0.0 {
                vel += DVec2::new(
                    jitter * (2.0 * rng.random::<f64>() - 1.0),
                    jitter * (2.0 * rng.random::<f64>() - 1.0),
                );
            }
            out.push(GrainInit {
                pos: DVec2::new(st.pos[s].x + dx, st.pos[s].y),
                vel,
                omega: st.omega[s],
                radius: st.radius[s],
                mass: st.mass[s],
                body: st.body[s],
            });
        }
    }
    (out, [b.z, t.z])
}

/// A base cell compressed and sheared, ready to be timed or tiled.
pub struct PreparedCell {
    /// The simulation, in its shear phase.
    pub sim: Simulation,
    /// Compression steps.
    pub prepare_steps: u64,
    /// Wall seconds of the compression (of reading it, from the cache).
    pub prepare_seconds: f64,
    /// Where the packing came from.
    pub packing: Option<crate::cache::PackingInfo>,
}

/// Build the scenario's cell, compress it until steady, start shearing and
/// run `warmup` shear steps.
pub fn prepare_cell(
    loaded: &LoadedScenario,
    threads: usize,
    warmup: u64,
    registry: &PluginRegistry,
) -> Result<PreparedCell, GrainsError> {
    prepare_cell_cached(loaded, threads, warmup, registry, None)
}

/// As [`prepare_cell`], the compressed state taken from (or stored in) the
/// packing cache in `cache` (see [`crate::cache`]).
pub fn prepare_cell_cached(
    loaded: &LoadedScenario,
    threads: usize,
    warmup: u64,
    registry: &PluginRegistry,
    cache: Option<std::path::PathBuf>,
) -> Result<PreparedCell, GrainsError> {
    let mut sim = Simulation::new(
        loaded,
        &SimOptions {
            threads,
            out_dir: None,
            registry: registry.clone(),
        },
    )?;
    sim.use_packing_cache(cache);
    let stop = AtomicBool::new(false);
    let t0 = Instant::now();
    let (prep, packing) = sim.prepare_cached(&stop, &mut |_| {})?;
    let prepare_seconds = t0.elapsed().as_secs_f64();
    sim.start_shear();
    sim.steps(warmup);
    Ok(PreparedCell {
        sim,
        prepare_steps: prep.steps,
        prepare_seconds,
        packing,
    })
}

/// Time `opts.steps` shear steps of a scenario and report.
///
/// With `width_factor == 1` the scenario's own cell is compressed, sheared
/// `warmup` steps and timed. Otherwise the base cell is prepared that way and
/// tiled (see the module documentation) before timing.
pub fn run_bench(loaded: &LoadedScenario, opts: &BenchOptions) -> Result<BenchReport, GrainsError> {
    let base = prepare_cell_cached(
        loaded,
        opts.threads,
        opts.warmup,
        &opts.registry,
        opts.packing_cache.clone(),
    )?;
    bench_prepared(loaded, base, opts.width_factor, opts)
}

/// Time a cell made from an already prepared base cell: the base itself when
/// `k == 1`, otherwise a k-fold tiled copy.
fn bench_prepared(
    loaded: &LoadedScenario,
    base: PreparedCell,
    k: usize,
    opts: &BenchOptions,
) -> Result<BenchReport, GrainsError> {
    let (prepare_steps, prepare_seconds) = (base.prepare_steps, base.prepare_seconds);
    let packing = base.packing.clone();
    let (mut sim, mode, baseline, reset) = if k <= 1 {
        let baseline = current_memory_bytes().unwrap_or(0);
        (
            base.sim,
            format!(
                "shear steps of the scenario's own cell after full compression ({} steps) and {} shear steps",
                prepare_steps, opts.warmup
            ),
            baseline,
            false,
        )
    } else {
        let mut base_sim = base.sim;
        let wide = widen(loaded, k)?;
        let (grains, wall_z) = tiled_packing(&mut base_sim, k, 1e-3, loaded.scenario.seed);
        drop(base_sim);
        let baseline = current_memory_bytes().unwrap_or(0);
        let reset = reset_peak_memory();
        let sim = tile_sim(&wide, grains, wall_z, opts)?;
        (
            sim,
            format!(
                "shear steps of the base cell (compressed {} steps, sheared {} steps) tiled {}× along x, after {} shear steps of the tiled cell; its compression is not re-run",
                prepare_steps, opts.warmup, k, opts.tiled_warmup
            ),
            baseline,
            reset,
        )
    };
    sim.start_measure();
    if opts.profile {
        sim.enable_profiler();
    }
    let builds0 = sim.world.resource::<NeighborList>().builds;
    if let Some(mut t) = sim.world.get_resource_mut::<SetTimes>() {
        t.reset();
    }
    let load = load_average();
    let (cpu0, wait0) = sched_seconds();
    let t0 = Instant::now();
    sim.steps(opts.steps);
    let secs = t0.elapsed().as_secs_f64();
    let (cpu1, wait1) = sched_seconds();
    let builds = sim.world.resource::<NeighborList>().builds - builds0;
    let peak = peak_memory_bytes().unwrap_or(0);

    let n = sim.store().n_free;
    let n_all = sim.store().len();
    let ps = n as f64 * opts.steps as f64;
    let sets = match sim.world.get_resource::<SetTimes>() {
        Some(t) => {
            let secs_by = t.seconds();
            let total: f64 = secs_by.iter().sum();
            SET_NAMES
                .iter()
                .zip(secs_by)
                .map(|(name, s)| SetShare {
                    set: name.to_string(),
                    seconds: s,
                    ns_per_particle_step: s * 1e9 / ps,
                    fraction: if total > 0.0 { s / total } else { 0.0 },
                })
                .collect()
        }
        None => Vec::new(),
    };
    let profiled: f64 = sets.iter().map(|s: &SetShare| s.seconds).sum();
    let (pairs, contacts) = {
        let nl = sim.world.resource::<NeighborList>();
        let (ff, fw) = nl.contact_counts(sim.store());
        (nl.pairs.len(), ff + fw)
    };
    let rebuild_ms = time_rebuild(&mut sim, 3);
    let dt = sim.clock().dt;
    Ok(BenchReport {
        scenario: sim.loaded.scenario.name.clone(),
        mode,
        n_grains: n,
        n_wall_grains: n_all - n,
        threads: sim.threads,
        dt,
        tc: sim.loaded.derived.tc,
        steps: opts.steps,
        wall_seconds: secs,
        particle_steps_per_second: ps / secs,
        ns_per_particle_step: secs * 1e9 / ps,
        sim_time_per_wall_second: opts.steps as f64 * dt / secs,
        neighbor_builds: builds,
        steps_per_build: opts.steps as f64 / builds.max(1) as f64,
        rebuild_ms,
        pairs_per_grain: pairs as f64 / n as f64,
        contacts_per_grain: contacts as f64 / n as f64,
        sets,
        profiled_fraction: profiled / secs,
        peak_memory_bytes: peak,
        baseline_memory_bytes: baseline,
        peak_reset: reset,
        peak_bytes_per_grain: peak as f64 / n as f64,
        incremental_bytes_per_grain: peak.saturating_sub(baseline) as f64 / n as f64,
        cpu_seconds: cpu1 - cpu0,
        cpu_ns_per_particle_step: (cpu1 - cpu0) * 1e9 / ps,
        runqueue_wait_seconds: wait1 - wait0,
        load_average: load,
        prepare_steps,
        prepare_seconds,
        packing,
    })
}

fn tile_sim(
    wide: &LoadedScenario,
    grains: Vec<GrainInit>,
    wall_z: [f64; 2],
    opts: &BenchOptions,
) -> Result<Simulation, GrainsError> {
    let mut sim = Simulation::from_packing(
        wide,
        &grains,
        wall_z,
        &SimOptions {
            threads: opts.threads,
            out_dir: None,
            registry: opts.registry.clone(),
        },
    )?;
    // the initial states are in the store now: free them before the first
    // list build, so the peak is the cell's own
    drop(grains);
    sim.start_shear();
    sim.steps(opts.tiled_warmup);
    Ok(sim)
}

/// Median wall milliseconds of `reps` neighbour-list rebuilds of the current
/// state, run on the calling thread (the rebuild is serial). Re-sorts the
/// store; call it only after the timed steps.
pub fn time_rebuild(sim: &mut Simulation, reps: usize) -> f64 {
    let mut ms = Vec::with_capacity(reps);
    for _ in 0..reps {
        sim.world
            .resource_scope(|world, mut list: Mut<NeighborList>| {
                let mut st = world.resource_mut::<GrainStore>();
                let t0 = Instant::now();
                list.rebuild(&mut st);
                ms.push(t0.elapsed().as_secs_f64() * 1e3);
            });
    }
    ms.sort_by(f64::total_cmp);
    ms.get(ms.len() / 2).copied().unwrap_or(0.0)
}

/// One point of the scaling curve.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ScalePoint {
    /// Width factor K.
    pub width_factor: usize,
    /// The measurement.
    pub report: BenchReport,
}

/// Timed steps for a width factor: `steps / K`, at least `min_steps`.
pub fn scale_steps(steps: u64, k: usize, min_steps: u64) -> u64 {
    (steps / k as u64).max(min_steps)
}

/// The scaling measurement: prepare the base cell once, then for each thread
/// count and each width factor (ascending) time a tiled cell, resetting the
/// peak-memory mark before each. Prints each report as it is measured.
pub fn run_scale(
    loaded: &LoadedScenario,
    factors: &[usize],
    threads: &[usize],
    opts: &BenchOptions,
    min_steps: u64,
) -> Result<Vec<ScalePoint>, GrainsError> {
    let base = prepare_cell_cached(
        loaded,
        1,
        opts.warmup,
        &opts.registry,
        opts.packing_cache.clone(),
    )?;
    let (prepare_steps, prepare_seconds) = (base.prepare_steps, base.prepare_seconds);
    let packing = base.packing.clone();
    let mut base_sim = base.sim;
    let mut factors = factors.to_vec();
    factors.sort_unstable();
    let mut out = Vec::new();
    for &t in threads {
        for &k in &factors {
            let steps = scale_steps(opts.steps, k, min_steps);
            let wide = widen(loaded, k)?;
            let (grains, wall_z) = tiled_packing(&mut base_sim, k, 1e-3, loaded.scenario.seed);
            let o = BenchOptions {
                steps,
                threads: t,
                width_factor: k,
                ..opts.clone()
            };
            let baseline = current_memory_bytes().unwrap_or(0);
            let reset = reset_peak_memory();
            let sim = tile_sim(&wide, grains, wall_z, &o)?;
            let cell = PreparedCell {
                sim,
                prepare_steps,
                prepare_seconds,
                packing: packing.clone(),
            };
            // time the tiled cell as it is (k = 1 path: no further tiling)
            let mut r = bench_prepared(&wide, cell, 1, &o)?;
            r.mode = format!(
                "shear steps of the base cell (compressed {} steps, sheared {} steps) tiled {}× along x, after {} shear steps of the tiled cell; its compression is not re-run",
                prepare_steps, opts.warmup, k, opts.tiled_warmup
            );
            r.baseline_memory_bytes = baseline;
            r.peak_reset = reset;
            r.incremental_bytes_per_grain =
                r.peak_memory_bytes.saturating_sub(baseline) as f64 / r.n_grains as f64;
            r.print();
            out.push(ScalePoint {
                width_factor: k,
                report: r,
            });
        }
    }
    Ok(out)
}

/// Print the scaling table (Markdown).
pub fn print_scale_table(points: &[ScalePoint]) {
    println!(
        "\n| threads | K | N | steps | particle-steps/s | ns/particle-step | vs N=min | CPU ns/particle-step | steps/build | rebuild ms | peak MiB | peak B/grain | cell B/grain | core wait % |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for p in points {
        let r = &p.report;
        let first = points
            .iter()
            .find(|q| q.report.threads == r.threads)
            .map(|q| q.report.ns_per_particle_step)
            .unwrap_or(r.ns_per_particle_step);
        println!(
            "| {} | {} | {} | {} | {:.3e} | {:.1} | {:.2} | {:.1} | {:.0} | {:.2} | {:.1} | {:.0} | {:.0} | {:.1} |",
            r.threads,
            p.width_factor,
            r.n_grains,
            r.steps,
            r.particle_steps_per_second,
            r.ns_per_particle_step,
            r.ns_per_particle_step / first,
            r.cpu_ns_per_particle_step,
            r.steps_per_build,
            r.rebuild_ms,
            r.peak_memory_bytes as f64 / 1048576.0,
            r.peak_bytes_per_grain,
            r.incremental_bytes_per_grain,
            100.0 * r.runqueue_wait_seconds / r.wall_seconds
        );
    }
}

/// Plot the scaling curve: ns per particle-step against N (log) per thread
/// count, and peak bytes per grain against N, into a PNG.
pub fn plot_scale(points: &[ScalePoint], path: &Path) -> Result<(), GrainsError> {
    use crate::plot::{Panel, PanelKind, Series, Style};
    let mut threads: Vec<usize> = points.iter().map(|p| p.report.threads).collect();
    threads.sort_unstable();
    threads.dedup();
    let n_of = |p: &ScalePoint| p.report.n_grains as f64;
    let nmin = points.iter().map(n_of).fold(f64::INFINITY, f64::min);
    let nmax = points.iter().map(n_of).fold(0.0, f64::max);
    // line and symbols of one colour, the legend on the line
    let curve = |out: &mut Vec<Series>, label: &str, pts: Vec<(f64, f64)>, c: usize| {
        let (x, y): (Vec<f64>, Vec<f64>) = pts.into_iter().unzip();
        out.push(Series::line(label, x.clone(), y.clone(), Style::Line, c));
        out.push(Series::points("", x, y, None, c));
    };
    let colours = [2, 1, 3]; // blue, red, green
    let mut cost = Vec::new();
    for (ci, &t) in threads.iter().enumerate() {
        let pts = points
            .iter()
            .filter(|p| p.report.threads == t)
            .map(|p| (n_of(p), p.report.ns_per_particle_step))
            .collect();
        curve(
            &mut cost,
            &format!("{t} thread(s)"),
            pts,
            colours[ci % colours.len()],
        );
    }
    let bmax = points
        .iter()
        .map(|p| p.report.peak_bytes_per_grain.min(5000.0))
        .fold(500.0, f64::max)
        * 1.2;
    let mut memory = Vec::new();
    if let Some(&t) = threads.first() {
        let of = |f: fn(&BenchReport) -> f64| -> Vec<(f64, f64)> {
            points
                .iter()
                .filter(|p| p.report.threads == t)
                .map(|p| (n_of(p), f(&p.report).min(bmax)))
                .collect()
        };
        curve(
            &mut memory,
            "whole process",
            of(|r| r.peak_bytes_per_grain),
            2,
        );
        curve(
            &mut memory,
            "the cell (peak − RSS before building it)",
            of(|r| r.incremental_bytes_per_grain),
            3,
        );
    }
    memory.push(Series::line(
        "target at N = 1e6: 500 B",
        vec![nmin / 1.5, nmax * 1.5],
        vec![500.0, 500.0],
        Style::Dashed,
        0,
    ));
    let panels = [
        PanelKind::Plot(Panel {
            title: "grains: cost per particle-step vs N (wider cells)".into(),
            xlabel: "mobile grains N".into(),
            ylabel: "wall ns per particle-step".into(),
            series: cost,
            log_x: true,
            log_y: false,
        }),
        PanelKind::Plot(Panel {
            title: "peak memory (VmHWM) per mobile grain".into(),
            xlabel: "mobile grains N".into(),
            ylabel: "bytes per grain".into(),
            series: memory,
            log_x: true,
            log_y: false,
        }),
    ];
    crate::plot::draw(path, &panels, 1, (900, 900))
}
