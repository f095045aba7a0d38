//! Building a simulation from a scenario (world, entities, plugins,
//! schedule) and running it through its phases: compression, warm-up,
//! measurement.

use crate::broad_phase::NeighborList;
use crate::clock::{Clock, Phase};
use crate::contact::ContactParams;
use crate::core_plugins::{Glued, Grain, plugins_for, spawn_walls, spawn_zones};
use crate::error::GrainsError;
use crate::observe::{Profiles, TimeSeries};
use crate::plugin::{PluginRegistry, SimBuilder, SimPlugin, SystemInfo};
use crate::scenario::LoadedScenario;
use crate::schedule::{StepSet, step_schedule};
use crate::store::{FREE, GrainInit, GrainStore};
use crate::walls::{ServoTarget, WallBody};
use bevy_ecs::prelude::*;
use serde::Serialize;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// With `threads: 0`, cells with fewer disks than this run on one thread.
pub const AUTO_PARALLEL_MIN_GRAINS: usize = 20_000;

/// How to run: threads, output folder, extra plugins.
#[derive(Clone, Default)]
pub struct SimOptions {
    /// Worker threads for the heavy systems (0 = auto: one thread below
    /// [`AUTO_PARALLEL_MIN_GRAINS`] disks, all cores above).
    pub threads: usize,
    /// The run folder; `None` writes nothing (tests).
    pub out_dir: Option<PathBuf>,
    /// Plugins a scenario may name in `plugins`.
    pub registry: PluginRegistry,
}

/// A simulation: the ECS world, the step schedule built for its scenario,
/// and the thread pool its systems use.
pub struct Simulation {
    /// The world: resources (grain store, neighbour list, clock…) and entities.
    pub world: World,
    schedule: Schedule,
    /// The systems the scenario scheduled, in order.
    pub systems: Vec<SystemInfo>,
    /// The plugins built, in order.
    pub plugins: Vec<String>,
    pool: rayon::ThreadPool,
    /// The scenario.
    pub loaded: LoadedScenario,
    /// Threads of the pool.
    pub threads: usize,
    has_walls: bool,
}

/// Result of the compression phase.
#[derive(Debug, Clone, Serialize)]
pub struct PrepareReport {
    /// Steps taken.
    pub steps: u64,
    /// Whether the gap became steady before `max_prepare_time`.
    pub converged: bool,
    /// The gap at the end.
    pub gap: f64,
    /// Mean wall stress over the last time unit.
    pub sigma_mean: f64,
}

/// What a finished (or interrupted) run reports.
#[derive(Debug, Clone, Serialize)]
pub struct Meta {
    /// grains version.
    pub version: String,
    /// Scenario name.
    pub scenario: String,
    /// Where the scenario came from.
    pub origin: String,
    /// The seed.
    pub seed: u64,
    /// Mobile grains.
    pub n_grains: usize,
    /// Glued wall grains.
    pub n_wall_grains: usize,
    /// Time step.
    pub dt: f64,
    /// Binary contact time of two mean grains.
    pub tc: f64,
    /// Damping ratio realising the restitution.
    pub zeta: f64,
    /// Steps done in all phases.
    pub steps: u64,
    /// Steps done while shearing (warm-up + measurement).
    pub shear_steps: u64,
    /// Threads.
    pub threads: usize,
    /// Wall-clock seconds of the whole run.
    pub wall_seconds: f64,
    /// Mobile grains × steps / wall seconds.
    pub particle_steps_per_second: f64,
    /// `running`, `completed` or `interrupted`.
    pub status: String,
    /// The compression phase.
    pub prepare: Option<PrepareReport>,
    /// Shear strain reached.
    pub strain: f64,
    /// Neighbour-list builds.
    pub neighbor_builds: u64,
    /// Energy closure error since shearing began, when the budget is measured.
    pub energy_closure: Option<f64>,
    /// Why the watchdog stopped the run (status `failed`).
    pub failure: Option<crate::watchdog::Diagnostic>,
    /// The scheduled systems.
    pub systems: Vec<SystemInfo>,
}

/// Lengths a command line may override.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOverrides {
    /// Measured shear steps (replaces `run.strain`).
    pub steps: Option<u64>,
    /// Measured shear strain.
    pub strain: Option<f64>,
}

/// Progress of a run, passed to the caller's callback.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// The phase.
    pub phase: Phase,
    /// Steps done in this phase.
    pub done: u64,
    /// Steps planned in this phase (an upper bound while preparing).
    pub total: u64,
    /// Shear strain.
    pub strain: f64,
}

impl Simulation {
    /// The shear cell of a scenario: loose start between the two walls.
    pub fn new(loaded: &LoadedScenario, opts: &SimOptions) -> Result<Self, GrainsError> {
        let p = crate::prepare::shear_cell(&loaded.scenario);
        Self::assemble(loaded, &p.grains, Some(p.wall_z), opts)
    }

    /// A periodic box without walls holding the given grains (x period from
    /// the scenario's `cell.width`): for collision and conservation tests.
    pub fn with_grains(
        loaded: &LoadedScenario,
        grains: &[GrainInit],
        opts: &SimOptions,
    ) -> Result<Self, GrainsError> {
        Self::assemble(loaded, grains, None, opts)
    }

    /// A shear cell from an already prepared state (every disk, wall grains
    /// included, walls' centre lines at `wall_z`), in the preparation phase
    /// with the piston servo: `grains bench --width-factor` tiles a prepared
    /// cell with it.
    pub fn from_packing(
        loaded: &LoadedScenario,
        grains: &[GrainInit],
        wall_z: [f64; 2],
        opts: &SimOptions,
    ) -> Result<Self, GrainsError> {
        Self::assemble(loaded, grains, Some(wall_z), opts)
    }

    /// Opt-in per-set profiler: timestamp systems around every step set,
    /// accumulating into [`crate::bench::SetTimes`]. A simulation that never
    /// calls this schedules nothing extra.
    pub fn enable_profiler(&mut self) {
        crate::bench::add_set_timers(&mut self.world, &mut self.schedule);
    }

    fn assemble(
        loaded: &LoadedScenario,
        grains: &[GrainInit],
        wall_z: Option<[f64; 2]>,
        opts: &SimOptions,
    ) -> Result<Self, GrainsError> {
        let s = &loaded.scenario;
        let d = &loaded.derived;
        let mut world = World::new();
        let params = ContactParams::new(
            s.contact.stiffness * s.walls.pressure,
            s.contact.tangential_ratio,
            s.contact.friction,
            s.contact.restitution,
        )
        .map_err(|m| GrainsError::Invalid {
            origin: loaded.origin.clone(),
            field: "contact.restitution".into(),
            position: loaded.position_of("contact.restitution"),
            message: m,
        })?;
        let store = GrainStore::new(s.cell.width, grains, wall_z.unwrap_or([0.0, 0.0]));
        let wall_entities = wall_z.map(|z| spawn_walls(&mut world, z));
        for (k, g) in grains.iter().enumerate() {
            let e = world.spawn(Grain { id: k as u32 }).id();
            if g.body != FREE {
                if let Some(w) = wall_entities {
                    world.entity_mut(e).insert(Glued {
                        wall: w[(g.body - 1) as usize],
                    });
                }
            }
        }
        world.insert_resource(store);
        world.insert_resource(NeighborList::new(s.time.skin, params.damp_prefactor, false));
        world.insert_resource(params);
        world.insert_resource(Clock::new(d.dt));
        spawn_zones(&mut world, s);

        if let Some(dir) = &opts.out_dir {
            std::fs::create_dir_all(dir).map_err(|e| GrainsError::Io {
                message: format!("cannot create the run folder: {e}"),
                path: dir.display().to_string(),
            })?;
        }
        let mut plugins = plugins_for(s, wall_z.is_some());
        plugins.push(Box::new(crate::watchdog::WatchdogPlugin));
        if wall_z.is_some() {
            plugins.push(Box::new(StrainPlugin));
        }
        let n_builtin = plugins.len();
        for (i, ps) in s.plugins.iter().enumerate() {
            let f = opts
                .registry
                .get(&ps.name)
                .ok_or_else(|| GrainsError::UnknownPlugin {
                    origin: loaded.origin.clone(),
                    name: ps.name.clone(),
                    known: opts.registry.names(),
                })?;
            let p = f(&ps.params)
                .map_err(|e| crate::plugin::param_error(&loaded.origin, &loaded.source, i, &e))?;
            plugins.push(p);
        }

        let mut schedule = step_schedule();
        let mut systems = Vec::new();
        let mut names = Vec::new();
        for (k, p) in plugins.iter().enumerate() {
            let mut b = SimBuilder {
                world: &mut world,
                scenario: s,
                derived: d,
                out_dir: opts.out_dir.clone(),
                schedule: &mut schedule,
                systems: &mut systems,
                current_plugin: p.name(),
                origin: &loaded.origin,
                source: &loaded.source,
                plugin_index: k.checked_sub(n_builtin),
            };
            p.build(&mut b)?;
            names.push(p.name());
        }
        // list systems in execution order
        systems.sort_by_key(|si| {
            StepSet::ALL
                .iter()
                .position(|x| format!("{x:?}") == si.set)
                .unwrap_or(99)
        });
        let threads = if opts.threads == 0 {
            // auto: below ~20 000 disks a step is too short for a second
            // thread to pay for rayon's hand-offs (see docs/performance.md)
            if grains.len() < AUTO_PARALLEL_MIN_GRAINS {
                1
            } else {
                std::thread::available_parallelism()
                    .map(|n| n.get())
                    .unwrap_or(1)
            }
        } else {
            opts.threads
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| GrainsError::Io {
                message: format!("cannot start {threads} threads: {e}"),
                path: String::new(),
            })?;
        let mut sim = Simulation {
            world,
            schedule,
            systems,
            plugins: names,
            pool,
            loaded: loaded.clone(),
            threads,
            has_walls: wall_z.is_some(),
        };
        // compute the forces of the initial state, so the first half kick is right
        sim.initial_forces();
        Ok(sim)
    }

    fn initial_forces(&mut self) {
        // the loose start has no contact; build the list so that the first
        // step starts from a consistent state (forces are zero)
        let world = &mut self.world;
        self.pool.install(|| {
            world.resource_scope(|world, mut list: Mut<NeighborList>| {
                list.rebuild(&mut world.resource_mut::<GrainStore>());
            });
        });
    }

    /// Advance `n` steps, or fewer if the watchdog trips.
    pub fn steps(&mut self, n: u64) {
        let (world, schedule) = (&mut self.world, &mut self.schedule);
        self.pool.install(|| {
            for _ in 0..n {
                schedule.run(world);
                if world
                    .get_resource::<crate::watchdog::Watchdog>()
                    .is_some_and(|w| w.tripped.is_some())
                {
                    break;
                }
            }
        });
    }

    /// Why the watchdog stopped the run, if it did.
    pub fn halted(&self) -> Option<&crate::watchdog::Diagnostic> {
        self.world
            .get_resource::<crate::watchdog::Watchdog>()
            .and_then(|w| w.tripped.as_ref())
    }

    /// Advance one step.
    pub fn step(&mut self) {
        self.steps(1)
    }

    /// The grain store.
    pub fn store(&self) -> &GrainStore {
        self.world.resource::<GrainStore>()
    }

    /// The clock.
    pub fn clock(&self) -> &Clock {
        self.world.resource::<Clock>()
    }

    /// The bottom and top walls, if the simulation has walls.
    pub fn walls(&mut self) -> Option<(WallBody, WallBody)> {
        let mut q = self.world.query::<&WallBody>();
        let mut b = None;
        let mut t = None;
        for w in q.iter(&self.world) {
            if w.bottom {
                b = Some(w.clone())
            } else {
                t = Some(w.clone())
            }
        }
        Some((b?, t?))
    }

    fn set_wall_speed(&mut self, v: f64) {
        let mut q = self.world.query::<&mut WallBody>();
        for mut w in q.iter_mut(&mut self.world) {
            w.vx = if w.bottom { -v } else { v };
        }
    }

    /// Compress the loose start under P_w until the gap is steady.
    pub fn prepare(
        &mut self,
        stop: &AtomicBool,
        progress: &mut dyn FnMut(Progress),
    ) -> PrepareReport {
        let s = self.loaded.scenario.clone();
        let dt = self.clock().dt;
        let per_unit = ((1.0 / dt).ceil() as u64).max(1);
        let max_steps = self.loaded.derived.prepare_steps_max;
        let mut done = 0u64;
        let mut last_gap = f64::NAN;
        let mut converged = false;
        let mut piston = true;
        let mut sigma_mean = 0.0;
        let mut gap = 0.0;
        while done < max_steps && !stop.load(Ordering::Relaxed) && self.halted().is_none() {
            // one time unit, sampling the wall stress every step
            let chunk = per_unit.min(max_steps - done);
            {
                let mut t = self.world.resource_mut::<ServoTarget>();
                t.sigma_sum = 0.0;
                t.sigma_samples = 0;
            }
            self.steps(chunk);
            done += chunk;
            let t = self.world.resource::<ServoTarget>();
            sigma_mean = t.sigma_sum / t.sigma_samples.max(1) as f64;
            let (b, t) = self.walls().expect("walls");
            gap = t.z - b.z;
            progress(Progress {
                phase: Phase::Prepare,
                done,
                total: max_steps,
                strain: 0.0,
            });
            // the piston brings the wall down fast; when it rebounds off the
            // jammed packing the dashpot servo takes over and settles the gap
            let (_, top) = self.walls().expect("walls");
            if piston && done > per_unit && top.vz >= 0.0 {
                piston = false;
                self.set_dashpot_servo();
            }
            let steady = (gap - last_gap).abs() / gap < s.run.prepare_tolerance;
            let loaded = (sigma_mean - s.walls.pressure).abs() < 0.05 * s.walls.pressure;
            if steady && loaded && !piston {
                converged = true;
                break;
            }
            last_gap = gap;
        }
        PrepareReport {
            steps: done,
            converged,
            gap,
            sigma_mean,
        }
    }

    /// Put the servo in its dashpot mode (see [`crate::walls`]).
    pub fn set_dashpot_servo(&mut self) {
        let mut q = self.world.query::<&mut WallBody>();
        for mut w in q.iter_mut(&mut self.world) {
            w.vz = 0.0;
        }
        if let Some(mut t) = self.world.get_resource_mut::<ServoTarget>() {
            t.mode = crate::walls::ServoMode::Dashpot { c: t.dashpot_c };
        }
    }

    /// Switch from compression to shearing: walls at ±V, shear servo gain.
    pub fn start_shear(&mut self) {
        let s = &self.loaded.scenario;
        let v = s.walls.speed;
        self.set_wall_speed(v);
        self.set_dashpot_servo();
        let mut c = self.world.resource_mut::<Clock>();
        c.phase = Phase::Warmup;
        c.shear_start = c.time;
        c.strain = 0.0;
    }

    /// Switch to the measurement phase.
    pub fn start_measure(&mut self) {
        self.world.resource_mut::<Clock>().phase = Phase::Measure;
    }

    /// Steps for a shear strain at the current gap.
    pub fn steps_for_strain(&mut self, strain: f64) -> u64 {
        let v = self.loaded.scenario.walls.speed.abs();
        if v == 0.0 {
            return 0;
        }
        let (b, t) = self.walls().expect("walls");
        let gap = t.z - b.z;
        (strain * gap / (2.0 * v) / self.clock().dt).ceil() as u64
    }

    /// The metadata of the run so far.
    pub fn meta(
        &self,
        status: &str,
        prepare: Option<PrepareReport>,
        shear_steps: u64,
        wall: f64,
    ) -> Meta {
        let st = self.store();
        let clock = self.clock();
        Meta {
            version: env!("CARGO_PKG_VERSION").into(),
            scenario: self.loaded.scenario.name.clone(),
            origin: self.loaded.origin.clone(),
            seed: self.loaded.scenario.seed,
            n_grains: st.n_free,
            n_wall_grains: st.len() - st.n_free,
            dt: clock.dt,
            tc: self.loaded.derived.tc,
            zeta: self.loaded.derived.zeta,
            steps: clock.step,
            shear_steps,
            threads: self.threads,
            wall_seconds: wall,
            particle_steps_per_second: if wall > 0.0 {
                st.n_free as f64 * clock.step as f64 / wall
            } else {
                0.0
            },
            status: status.into(),
            prepare,
            strain: clock.strain,
            neighbor_builds: self.world.resource::<NeighborList>().builds,
            energy_closure: self
                .world
                .get_resource::<crate::observe::energy::EnergyBudget>()
                .map(|e| e.closure_since_shear()),
            failure: self.halted().cloned(),
            systems: self.systems.clone(),
        }
    }

    /// Run all phases, writing the run folder as it goes.
    pub fn run(
        &mut self,
        out_dir: Option<&std::path::Path>,
        ov: RunOverrides,
        stop: Arc<AtomicBool>,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<Meta, GrainsError> {
        assert!(self.has_walls, "run() needs a shear cell");
        let t0 = Instant::now();
        let write_meta = |m: &Meta| -> Result<(), GrainsError> {
            if let Some(d) = out_dir {
                let p = d.join("meta.json");
                crate::output::write_atomic(&p, &serde_json::to_string_pretty(m).unwrap())
                    .map_err(|e| GrainsError::Io {
                        message: format!("cannot write: {e}"),
                        path: p.display().to_string(),
                    })?;
            }
            Ok(())
        };
        if let Some(d) = out_dir {
            let p = d.join("scenario.ron");
            std::fs::write(&p, self.loaded.resolved_ron()).map_err(|e| GrainsError::Io {
                message: format!("cannot write: {e}"),
                path: p.display().to_string(),
            })?;
        }
        write_meta(&self.meta("running", None, 0, 0.0))?;
        let prep = self.prepare(&stop, progress);
        write_meta(&self.meta("running", Some(prep.clone()), 0, t0.elapsed().as_secs_f64()))?;

        self.start_shear();
        let warm = self.steps_for_strain(self.loaded.scenario.run.warmup_strain);
        let measure = match (ov.steps, ov.strain) {
            (Some(n), _) => n,
            (None, Some(s)) => self.steps_for_strain(s),
            (None, None) => self.steps_for_strain(self.loaded.scenario.run.strain),
        };
        let mut shear_steps = 0;
        let chunk = 500u64;
        for (phase, total) in [(Phase::Warmup, warm), (Phase::Measure, measure)] {
            if phase == Phase::Measure {
                self.start_measure();
            }
            let mut done = 0;
            while done < total && !stop.load(Ordering::Relaxed) && self.halted().is_none() {
                let n = chunk.min(total - done);
                self.steps(n);
                done += n;
                shear_steps += n;
                progress(Progress {
                    phase,
                    done,
                    total,
                    strain: self.clock().strain,
                });
            }
        }
        let status = if self.halted().is_some() {
            "failed"
        } else if stop.load(Ordering::Relaxed) {
            "interrupted"
        } else {
            "completed"
        };
        if self
            .world
            .contains_resource::<crate::observe::energy::EnergyBudget>()
        {
            self.world
                .resource_scope(|world, mut e: Mut<crate::observe::energy::EnergyBudget>| {
                    e.snapshot(world.resource::<GrainStore>());
                });
        }
        if let Some(p) = self.world.get_resource::<Profiles>() {
            p.write().map_err(|e| GrainsError::Io {
                message: format!("cannot write profiles: {e}"),
                path: "profiles.csv".into(),
            })?;
        }
        let meta = self.meta(status, Some(prep), shear_steps, t0.elapsed().as_secs_f64());
        write_meta(&meta)?;
        Ok(meta)
    }

    /// The time series, if the scenario asked for it.
    pub fn timeseries(&self) -> Option<&TimeSeries> {
        self.world.get_resource::<TimeSeries>()
    }

    /// The profiles, if the scenario asked for them.
    pub fn profiles(&self) -> Option<&Profiles> {
        self.world.get_resource::<Profiles>()
    }
}

/// Shear strain bookkeeping: γ += 2V dt / gap each shearing step.
struct StrainPlugin;

fn strain_system(mut clock: ResMut<Clock>, walls: Query<&WallBody>) {
    if clock.phase == Phase::Prepare {
        return;
    }
    let (mut zb, mut zt, mut v) = (0.0, 0.0, 0.0);
    for w in &walls {
        if w.bottom {
            zb = w.z;
            v -= w.vx;
        } else {
            zt = w.z;
            v += w.vx;
        }
    }
    let gap = zt - zb;
    if gap > 0.0 {
        clock.strain += v.abs() * clock.dt / gap;
    }
}

impl SimPlugin for StrainPlugin {
    fn name(&self) -> String {
        "strain".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        b.add_system(StepSet::Kick, strain_system);
        Ok(())
    }
}
