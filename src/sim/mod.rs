//! Building a simulation from a scenario (world, entities, plugins,
//! schedule) and running it through its phases: compression, warm-up,
//! measurement.

mod simple_shear;

use crate::broad_phase::NeighborList;
use crate::checkpoint::{CHECKPOINT_FILE, Checkpoint, Header, Persisted};
use crate::clock::{Clock, Phase};
use crate::contact::ContactParams;
use crate::core_plugins::plugins_for;
use crate::error::GrainsError;
use crate::forcing::spawn_zones;
use crate::observe::{Profiles, TimeSeries};
use crate::plugin::{PluginRegistry, RunEnd, SimBuilder, SimFinish, SimPlugin, SystemInfo};
pub use crate::prepare::{PrepState, PrepareReport};
use crate::scenario::LoadedScenario;
use crate::schedule::{StepSet, step_schedule};
use crate::store::{FREE, GrainInit, GrainStore};
use crate::store::{Glued, Grain};
use crate::thread_probe::{Slot, ThreadChoice, ThreadProbe};
use crate::walls::{ServoTarget, WallBody};
use crate::walls::{StrainPlugin, spawn_walls};
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

/// How to run: threads, output folder, extra plugins.
#[derive(Clone, Default)]
pub struct SimOptions {
    /// Worker threads for the heavy systems (0 = auto: measured on the run's
    /// first steps, one thread or all cores, see [`crate::thread_probe`]).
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
    /// The plugins themselves, for their [`SimPlugin::finish`].
    built: Vec<Box<dyn SimPlugin>>,
    /// Set to draw the pictures between two chunks (see [`Self::draw_request`]).
    draw_request: Arc<AtomicBool>,
    pool: rayon::ThreadPool,
    /// The scenario.
    pub loaded: LoadedScenario,
    /// Threads of the pool.
    pub threads: usize,
    has_walls: bool,
    persisted: Vec<Persisted>,
    last_checkpoint: Option<CheckpointInfo>,
    /// The automatic thread count's probe, while it runs.
    probe: Option<ThreadProbe>,
    /// What the probe measured and chose, once it has.
    pub thread_choice: Option<ThreadChoice>,
    /// The packing cache's folder (`None`: no cache), see [`crate::cache`].
    packing_cache: Option<PathBuf>,
    /// When the simulation was built: the run folder's files modified since
    /// then are the run's own (what a cached packing carries).
    created: std::time::SystemTime,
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
    /// Outputs that could not be written (the status is then `failed`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub output_errors: Vec<String>,
    /// The automatic thread count's last measurement, when the run probed it.
    pub thread_probe: Option<ThreadChoice>,
    /// Probes of the automatic thread count, and the steps run on one thread
    /// and on all cores (this session).
    pub thread_probes: (u32, [u64; 2]),
    /// Wall-clock seconds of the whole run.
    pub wall_seconds: f64,
    /// Mobile grains × steps / wall seconds.
    pub particle_steps_per_second: f64,
    /// `running`, `completed`, `interrupted` or `failed`.
    pub status: String,
    /// Sessions the run took: 1, plus one per `--resume`.
    pub sessions: u64,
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
    /// The last checkpoint this session wrote.
    pub last_checkpoint: Option<CheckpointInfo>,
    /// The scheduled systems.
    pub systems: Vec<SystemInfo>,
    /// How the warm-up ended: steady (and at which strain) or not, with the
    /// last window comparison (with the stationarity test).
    pub steady: Option<crate::steady::SteadyReport>,
    /// Each wall's mean normal and shear stress and the fraction of steps
    /// it carried no load, in the warm-up and the measurement.
    pub walls: Option<crate::walls::WallsReport>,
    /// Where the packing came from: the cache key, `cache` or
    /// `compressed`, and what the cache did (a shear cell only).
    pub packing: Option<crate::cache::PackingInfo>,
}

impl Meta {
    /// The run's one-line end report (status, steps, strain, time, speed,
    /// run folder), as `grains run` and the Python package print it.
    pub fn summary_line(&self, out: &Path) -> String {
        format!(
            "grains: {} after {} steps, strain {:.3}, {:.1} s, {:.3e} particle-steps/s; outputs in {}",
            self.status,
            self.steps,
            self.strain,
            self.wall_seconds,
            self.particle_steps_per_second,
            out.display()
        )
    }
}

/// A checkpoint written by a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CheckpointInfo {
    /// The step it holds.
    pub step: u64,
    /// Its size in bytes.
    pub bytes: u64,
    /// Seconds to collect, encode and write it (fsync included).
    pub seconds: f64,
}

/// Lengths a command line may override.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct RunOverrides {
    /// Measured shear steps (replaces `run.strain`).
    pub steps: Option<u64>,
    /// Measured shear strain.
    pub strain: Option<f64>,
}

/// The stage of a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Stage {
    /// Compressing the loose start.
    #[default]
    Prepare,
    /// Shearing before measurement.
    Warmup,
    /// Shearing while the observables accumulate.
    Measure,
    /// Every phase done.
    Done,
}

/// Where a run is: its stage, the compression's progress, the shear plan
/// and what `meta.json` reports over all sessions. A resource, kept in
/// checkpoints under the key `run`.
#[derive(Resource, Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct RunState {
    /// The stage.
    pub stage: Stage,
    /// The overrides of the first session (the plan of the whole run).
    pub overrides: RunOverrides,
    /// Progress of the compression.
    pub prep: PrepState,
    /// The compression's report, once it is over.
    pub prepare: Option<PrepareReport>,
    /// Planned warm-up steps (fixed when shearing starts; with the
    /// stationarity test, the cap).
    pub warm_steps: u64,
    /// How the warm-up ended (with the stationarity test).
    pub steady: Option<crate::steady::SteadyReport>,
    /// Planned measured steps (fixed when shearing starts).
    pub measure_steps: u64,
    /// Steps done in the current shear stage.
    pub stage_done: u64,
    /// Steps done while shearing.
    pub shear_steps: u64,
    /// Wall-clock seconds of the run so far (as of the last checkpoint
    /// while it runs).
    pub wall_seconds: f64,
    /// Sessions so far (0 before the first `run`).
    pub sessions: u64,
    /// Where the packing came from (set when the compression ends or is
    /// taken from the packing cache).
    pub packing: Option<crate::cache::PackingInfo>,
}

/// Whether a checkpoint header fits this grains and scenario. Any thread
/// count may continue it: trajectories and every reduction are independent
/// of it (fixed chunks, fixed-order sums); only Γ̇ above 4096 slots on more
/// than one thread sums in another order (rounding, see
/// `observe::gammadot::shear_rate_field`).
fn check_header(h: &Header, loaded: &LoadedScenario) -> Result<(), String> {
    if h.grains_version != env!("CARGO_PKG_VERSION") {
        return Err(format!(
            "written by grains {}, this is grains {}: a checkpoint is only resumed by the version that wrote it",
            h.grains_version,
            env!("CARGO_PKG_VERSION")
        ));
    }
    let ours = loaded.resolved_ron();
    if ours != h.scenario {
        let (n, a, b) = ours
            .lines()
            .zip(h.scenario.lines())
            .enumerate()
            .find(|(_, (a, b))| a != b)
            .map(|(k, (a, b))| (k + 1, a.trim().to_string(), b.trim().to_string()))
            .unwrap_or((
                ours.lines().count().min(h.scenario.lines().count()) + 1,
                String::new(),
                String::new(),
            ));
        return Err(format!(
            "written for another scenario than {} (resolved form, line {n}: `{a}` here, `{b}` in the checkpoint)",
            loaded.origin
        ));
    }
    Ok(())
}

/// Progress of a run, passed to the caller's callback.
#[derive(Debug, Clone, Copy)]
pub struct Progress {
    /// The phase.
    pub phase: Phase,
    /// Steps done in this phase.
    pub done: u64,
    /// Steps planned in this phase (an upper bound while preparing, and in
    /// a warm-up that ends when the flow is steady: its cap).
    pub total: u64,
    /// Shear strain.
    pub strain: f64,
    /// The compression's convergence test at the end of its last time
    /// unit (compression only; `None` inside a time unit).
    pub prepare: Option<PrepProgress>,
    /// The stationarity test so far (a warm-up with `run.steady` only).
    pub steady: Option<SteadyProgress>,
}

/// Where the compression's convergence test stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrepProgress {
    /// Relative change of the gap over the last time unit (NaN at the end
    /// of the first, which has nothing to compare with).
    pub gap_change: f64,
    /// `run.prepare_tolerance`: converged below it (with the walls loaded).
    pub tolerance: f64,
    /// Mean wall stress over the last time unit, over P_w (loaded within 5 %).
    pub sigma_ratio: f64,
    /// Whether the walls are still pistons (before the first rebound).
    pub piston: bool,
}

/// Where the warm-up's stationarity test stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SteadyProgress {
    /// Decisions taken so far.
    pub windows: usize,
    /// Quantities found stationary at the last decision.
    pub stationary: usize,
    /// Quantities tested.
    pub tested: usize,
    /// Strain between two decisions.
    pub window_strain: f64,
    /// No decision before this strain (`run.warmup_strain`).
    pub min_strain: f64,
    /// The warm-up's strain cap (`run.steady.max_warmup_strain`).
    pub cap_strain: f64,
}

impl Simulation {
    /// The shear cell of a scenario: loose start between the two walls.
    pub fn new(loaded: &LoadedScenario, opts: &SimOptions) -> Result<Self, GrainsError> {
        if loaded.scenario.simple_shear.is_some() {
            return Self::simple_shear(loaded, opts, false);
        }
        let p = crate::prepare::shear_cell(&loaded.scenario);
        Self::assemble(loaded, &p.grains, Some(p.wall_z), opts, false)
    }

    /// A periodic box without walls holding the given grains (x period from
    /// the scenario's `cell.width`): for collision and conservation tests.
    pub fn with_grains(
        loaded: &LoadedScenario,
        grains: &[GrainInit],
        opts: &SimOptions,
    ) -> Result<Self, GrainsError> {
        Self::assemble(loaded, grains, None, opts, false)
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
        Self::assemble(loaded, grains, Some(wall_z), opts, false)
    }

    /// A shear cell started from a given state ([`crate::start`]): a
    /// branch of another run shears on at once (its compression is marked
    /// done), an external packing is compressed to P_w first. The packing
    /// cache is not used (the state is not the scenario's random start).
    pub fn from_state(
        loaded: &LoadedScenario,
        state: &crate::start::StartState,
        opts: &SimOptions,
    ) -> Result<Self, GrainsError> {
        if !loaded.scenario.bodies.is_empty() {
            // the given grains know nothing of the bodies, which would be
            // placed across them
            return Err(GrainsError::Usage(format!(
                "{}: a scenario with bodies starts from its own loose packing: --from and --packing do not take bodies yet",
                loaded.origin
            )));
        }
        let w = &loaded.scenario.walls;
        for (bottom, body, name) in [
            (true, crate::store::BOTTOM, "bottom"),
            (false, crate::store::TOP, "top"),
        ] {
            if !w.profile_of(bottom).is_grains() && state.grains.iter().any(|g| g.body == body) {
                return Err(GrainsError::Usage(format!(
                    "{}: the {name} wall is a profile, but the given state has grains glued to it: start a profiled cell from its own loose packing or from a run of the same walls",
                    loaded.origin
                )));
            }
        }
        let mut sim = Self::assemble(loaded, &state.grains, Some(state.wall_z), opts, false)?;
        sim.packing_cache = None;
        if state.skip_compression {
            let gap = state.wall_z[1] - state.wall_z[0];
            let mut rs = sim.world.resource::<RunState>().clone();
            rs.prep = crate::prepare::PrepState {
                finished: true,
                converged: true,
                piston: false,
                gap,
                last_gap: gap,
                sigma_mean: loaded.scenario.walls.pressure,
                ..Default::default()
            };
            rs.packing = Some(crate::cache::PackingInfo {
                key: String::new(),
                source: "branch".into(),
                cache: "off".into(),
                entry: Some(state.origin.clone()),
                prepare_steps: 0,
            });
            sim.world.insert_resource(rs);
        }
        Ok(sim)
    }

    /// Opt-in per-set profiler: timestamp systems around every step set,
    /// accumulating into [`crate::bench::SetTimes`]. A simulation that never
    /// calls this schedules nothing extra.
    pub fn enable_profiler(&mut self) {
        crate::schedule::add_set_timers(&mut self.world, &mut self.schedule);
    }

    /// A wall-less box holding `grains` for a simple-shear scenario (see
    /// [`crate::simple_shear`]); `resuming` as for a resumed run.
    pub(crate) fn assemble_box(
        loaded: &LoadedScenario,
        grains: &[GrainInit],
        opts: &SimOptions,
        resuming: bool,
    ) -> Result<Self, GrainsError> {
        Self::assemble(loaded, grains, None, opts, resuming)
    }

    fn assemble(
        loaded: &LoadedScenario,
        grains: &[GrainInit],
        wall_z: Option<[f64; 2]>,
        opts: &SimOptions,
        resuming: bool,
    ) -> Result<Self, GrainsError> {
        // a second back, against the coarser clock of file times
        let created = std::time::SystemTime::now() - std::time::Duration::from_secs(1);
        let mut world = initial_world(loaded, grains, wall_z)?;
        // the run's own progress is kept like any plugin's state
        let mut persisted = Vec::new();
        {
            let (save, load) = crate::checkpoint::resource_fns::<RunState>(None);
            persisted.push(Persisted {
                key: "run".into(),
                plugin: "simulation".into(),
                save,
                load,
                check: crate::checkpoint::check_fn::<RunState>(),
            });
        }

        if let Some(dir) = &opts.out_dir {
            std::fs::create_dir_all(dir).map_err(|e| GrainsError::Io {
                message: format!("cannot create the run folder: {e}"),
                path: dir.display().to_string(),
            })?;
        }
        let (plugins, n_builtin) = plugins_of(loaded, wall_z.is_some(), &opts.registry)?;
        let built = build_plugins(
            &plugins,
            n_builtin,
            &mut world,
            loaded,
            opts,
            resuming,
            &mut persisted,
        )?;
        let (pool, threads, probe) = thread_pool(opts.threads)?;
        let mut sim = Simulation {
            world,
            schedule: built.schedule,
            systems: built.systems,
            plugins: built.names,
            built: plugins,
            draw_request: Arc::new(AtomicBool::new(false)),
            pool,
            loaded: loaded.clone(),
            threads,
            has_walls: wall_z.is_some(),
            persisted,
            last_checkpoint: None,
            probe,
            thread_choice: None,
            packing_cache: None,
            created,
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
        let Some(probe) = self.probe.as_mut() else {
            run_steps(&mut self.world, &mut self.schedule, &self.pool, n);
            return;
        };
        let mut left = n;
        while left > 0 {
            let (done, k) = match probe.next(left) {
                Slot::Untimed(k) => {
                    let done = run_steps(&mut self.world, &mut self.schedule, &self.pool, k);
                    probe.book_untimed(done);
                    (done, k)
                }
                Slot::Timed { turn, steps, spare } => {
                    let pool = if spare { &probe.spare } else { &self.pool };
                    let start = Instant::now();
                    let done = run_steps(&mut self.world, &mut self.schedule, pool, steps);
                    let nanos = start.elapsed().as_nanos() as f64;
                    if let Some(choice) = probe.book(turn, done, nanos) {
                        probe.swap_to(&mut self.pool, choice.threads);
                        self.threads = choice.threads;
                        self.thread_choice = Some(choice);
                    }
                    (done, steps)
                }
            };
            if done < k {
                return; // the watchdog tripped
            }
            left -= k;
        }
    }

    /// Probes of the automatic thread count so far, and the steps run on one
    /// thread and on all cores (zeros without a probe).
    pub fn thread_probes(&self) -> (u32, [u64; 2]) {
        self.probe
            .as_ref()
            .map_or((0, [0; 2]), |p| (p.probes, p.steps_on))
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
        let mut ps = PrepState::default();
        while !ps.finished && !stop.load(Ordering::Relaxed) && self.halted().is_none() {
            self.prepare_advance(&mut ps, u64::MAX, progress);
        }
        ps.report()
    }

    /// Advance the compression by at most `budget` steps (at least one).
    /// It goes in chunks of one time unit, sampling the wall stress every
    /// step; at the end of a chunk the piston hands over to the dashpot
    /// servo once the wall rebounds, and the preparation is over when the
    /// gap is steady and the wall loaded. A chunk may be split over calls
    /// (and over a checkpoint) without changing the trajectory.
    fn prepare_advance(
        &mut self,
        ps: &mut PrepState,
        budget: u64,
        progress: &mut dyn FnMut(Progress),
    ) {
        let dt = self.clock().dt;
        let per_unit = ((1.0 / dt).ceil() as u64).max(1);
        let max_steps = self.loaded.derived.prepare_steps_max;
        if ps.chunk_done == 0 {
            if ps.done >= max_steps {
                ps.finished = true;
                return;
            }
            ps.chunk_len = per_unit.min(max_steps - ps.done);
            let mut t = self.world.resource_mut::<ServoTarget>();
            t.sigma_sum = 0.0;
            t.sigma_samples = 0;
        }
        let n = (ps.chunk_len - ps.chunk_done).min(budget.max(1));
        self.steps(n);
        ps.chunk_done += n;
        ps.done += n;
        if ps.chunk_done < ps.chunk_len {
            progress(Progress {
                phase: Phase::Prepare,
                done: ps.done,
                total: max_steps,
                strain: 0.0,
                prepare: None,
                steady: None,
            });
            return;
        }
        ps.chunk_done = 0;
        let t = self.world.resource::<ServoTarget>();
        ps.sigma_mean = t.sigma_sum / t.sigma_samples.max(1) as f64;
        let (b, top) = self.walls().expect("walls");
        ps.gap = top.z - b.z;
        let s = &self.loaded.scenario;
        let change = (ps.gap - ps.last_gap).abs() / ps.gap;
        progress(Progress {
            phase: Phase::Prepare,
            done: ps.done,
            total: max_steps,
            strain: 0.0,
            prepare: Some(PrepProgress {
                gap_change: change,
                tolerance: s.run.prepare_tolerance,
                sigma_ratio: ps.sigma_mean / s.walls.pressure,
                piston: ps.piston,
            }),
            steady: None,
        });
        let steady = change < s.run.prepare_tolerance;
        let loaded = (ps.sigma_mean - s.walls.pressure).abs() < 0.05 * s.walls.pressure;
        // the pistons bring the walls in fast; when the gap stops closing
        // (they rebound off the jammed packing), or closes ten times slower
        // than the convergence tolerance under P_w (two pistons can creep in
        // together without ever rebounding), the dashpot servo takes over
        // and settles it
        let at_rest = change < 10.0 * s.run.prepare_tolerance && loaded;
        if ps.piston && ps.done > per_unit && (top.vz - b.vz >= 0.0 || at_rest) {
            ps.piston = false;
            self.set_dashpot_servo();
        }
        if steady && loaded && !ps.piston {
            ps.converged = true;
            ps.finished = true;
            return;
        }
        ps.last_gap = ps.gap;
        if ps.done >= max_steps {
            ps.finished = true;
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
        let dt = self.loaded.derived.dt;
        self.set_wall_speed(v);
        self.set_dashpot_servo();
        let mut c = self.world.resource_mut::<Clock>();
        c.phase = Phase::Warmup;
        c.shear_start = c.time;
        c.shear_start_step = Some(c.step);
        c.dt = dt;
        c.strain = 0.0;
    }

    /// Switch to the measurement phase.
    pub fn start_measure(&mut self) {
        self.world.resource_mut::<Clock>().phase = Phase::Measure;
    }

    /// Continue a completed run (restored from its final checkpoint) for
    /// `steps` more measured steps, or `strain` more wall strain at the
    /// current gap: its observables go on accumulating over the whole
    /// measurement, its files go on where they ended. Returns the added
    /// steps; an error when the run is not complete (its plan is fixed
    /// until it is) or nothing is added.
    pub fn extend_measurement(
        &mut self,
        steps: Option<u64>,
        strain: Option<f64>,
    ) -> Result<u64, String> {
        let rs = self.world.resource::<RunState>().clone();
        if rs.stage != Stage::Done {
            return Err(
                "the run is not complete: --steps and --strain only continue a completed run \
                 (resume it without them; its plan is fixed until it ends)"
                    .into(),
            );
        }
        let n = match (steps, strain) {
            (Some(n), _) => n,
            (None, Some(s)) if self.has_walls => self.steps_for_strain(s),
            (None, Some(_)) => {
                return Err("a simple-shear box is continued by --steps N".into());
            }
            (None, None) => 0,
        };
        if n == 0 {
            return Err(
                "nothing to add: give --steps N or --strain S > 0 (with a moving wall)".into(),
            );
        }
        let mut rs = rs;
        rs.stage = Stage::Measure;
        rs.stage_done = rs.measure_steps;
        rs.measure_steps += n;
        self.world.insert_resource(rs);
        self.start_measure();
        Ok(n)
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
            output_errors: Vec::new(),
            thread_probe: self.thread_choice,
            thread_probes: self.thread_probes(),
            wall_seconds: wall,
            particle_steps_per_second: if wall > 0.0 {
                // the steps this run took: not those of a cached packing
                st.n_free as f64 * (clock.step - self.cached_prepare_steps()) as f64 / wall
            } else {
                0.0
            },
            status: status.into(),
            sessions: self
                .world
                .get_resource::<RunState>()
                .map_or(1, |r| r.sessions.max(1)),
            prepare,
            strain: clock.strain,
            neighbor_builds: self.world.resource::<NeighborList>().builds,
            energy_closure: self
                .world
                .get_resource::<crate::observe::energy::EnergyBudget>()
                .map(|e| e.closure_since_shear()),
            failure: self.halted().cloned(),
            last_checkpoint: self.last_checkpoint,
            systems: self.systems.clone(),
            steady: self
                .world
                .get_resource::<RunState>()
                .and_then(|r| r.steady.clone()),
            walls: self
                .world
                .get_resource::<crate::walls::WallStats>()
                .map(|w| w.report()),
            packing: self
                .world
                .get_resource::<RunState>()
                .and_then(|r| r.packing.clone()),
        }
    }

    /// [`Self::run`] to the end: the scenario's plan, no stop flag, no
    /// progress callback (tests, scripts, library use).
    pub fn run_to_end(&mut self, out_dir: Option<&Path>) -> Result<Meta, GrainsError> {
        self.run(
            out_dir,
            RunOverrides::default(),
            Arc::new(AtomicBool::new(false)),
            &mut |_| {},
        )
    }

    /// [`Self::run_until`] `step` with the scenario's plan, as if interrupted
    /// there (with a run folder, the checkpoint is written): a test or a
    /// script stopping a run at a chosen step.
    pub fn run_to_step(&mut self, out_dir: Option<&Path>, step: u64) -> Result<Meta, GrainsError> {
        self.run_until(
            out_dir,
            RunOverrides::default(),
            Arc::new(AtomicBool::new(false)),
            &mut |_| {},
            Some(step),
        )
    }

    /// Run all phases, writing the run folder as it goes; continues where
    /// the run is when the simulation was restored from a checkpoint.
    pub fn run(
        &mut self,
        out_dir: Option<&Path>,
        ov: RunOverrides,
        stop: Arc<AtomicBool>,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<Meta, GrainsError> {
        self.run_until(out_dir, ov, stop, progress, None)
    }

    /// As [`Self::run`], but also stop as if interrupted once the step
    /// counter reaches `stop_at_step` (the checkpoint is written then, as on
    /// Ctrl-C). The run goes prepare → warm-up → measure as a state machine
    /// ([`RunState`]) that a checkpoint captures at any step. With a run
    /// folder, a checkpoint is written every `run.checkpoint_every` steps
    /// (at multiples of it) and when the run is interrupted; the overrides
    /// are those of the run's first session.
    pub fn run_until(
        &mut self,
        out_dir: Option<&Path>,
        ov: RunOverrides,
        stop: Arc<AtomicBool>,
        progress: &mut dyn FnMut(Progress),
        stop_at_step: Option<u64>,
    ) -> Result<Meta, GrainsError> {
        assert!(
            self.has_walls || self.loaded.scenario.simple_shear.is_some(),
            "run() needs a shear cell or a simple-shear box"
        );
        let t0 = Instant::now();
        let before = self.world.resource::<RunState>().wall_seconds;
        let wall = move || before + t0.elapsed().as_secs_f64();
        let mut rs = self.begin_session(out_dir, ov, &wall)?;
        let interrupted =
            match self.run_stages(&mut rs, out_dir, &stop, progress, stop_at_step, &wall) {
                Ok(i) => i,
                Err(e) => {
                    // the run ends here all the same: the plugins write what
                    // they hold; the error that stopped it is the one told
                    let _ = self.finish(out_dir, RunEnd::Failed);
                    return Err(e);
                }
            };
        let end = if self.halted().is_some() {
            RunEnd::Failed
        } else if interrupted {
            RunEnd::Interrupted
        } else {
            RunEnd::Completed
        };
        let meta = self.end_session(rs, out_dir, end, &wall)?;
        if meta.status == "completed"
            && let Some(d) = out_dir
        {
            // the final state, so that `grains run --resume DIR --strain S`
            // can continue a completed run ([`Self::extend_measurement`]);
            // not a measurement: a failure is told, the run stays completed
            if let Err(e) = self.write_checkpoint(&d.join(CHECKPOINT_FILE)) {
                eprintln!(
                    "grains: the final checkpoint was not written ({e}): this completed run cannot be continued with --resume --strain"
                );
            }
        }
        Ok(meta)
    }

    /// The start of a session of [`Self::run_until`]: a fresh run's packing
    /// from the cache, the overrides of the first session, `scenario.ron`
    /// and a `running` `meta.json`.
    fn begin_session(
        &mut self,
        out_dir: Option<&Path>,
        ov: RunOverrides,
        wall: &dyn Fn() -> f64,
    ) -> Result<RunState, GrainsError> {
        let mut rs = self.world.resource::<RunState>().clone();
        if self.has_walls && rs.sessions == 0 && rs.stage == Stage::Prepare && rs.prep.done == 0 {
            // a fresh run: its packing may be in the cache
            if let Some((prep, info)) = self.take_cached_packing(out_dir)? {
                rs.prep = prep;
                rs.packing = Some(info);
            }
        }
        if rs.sessions == 0 {
            rs.overrides = ov;
        }
        rs.sessions += 1;
        if let Some(d) = out_dir {
            let p = d.join("scenario.ron");
            std::fs::write(&p, self.loaded.resolved_ron()).map_err(|e| GrainsError::Io {
                message: format!("cannot write: {e}"),
                path: p.display().to_string(),
            })?;
        }
        if !self.has_walls && rs.stage == Stage::Prepare {
            // a simple-shear box shears from its first step
            self.plan_simple_shear(&mut rs);
        }
        self.world.insert_resource(rs.clone());
        write_meta(
            out_dir,
            &self.meta("running", rs.prepare.clone(), rs.shear_steps, wall()),
        )?;
        Ok(rs)
    }

    /// The stages of [`Self::run_until`] as a state machine, in chunks of
    /// at most 500 steps, a checkpoint every `run.checkpoint_every` steps;
    /// true when the run was interrupted (its checkpoint written).
    fn run_stages(
        &mut self,
        rs: &mut RunState,
        out_dir: Option<&Path>,
        stop: &AtomicBool,
        progress: &mut dyn FnMut(Progress),
        stop_at_step: Option<u64>,
        wall: &dyn Fn() -> f64,
    ) -> Result<bool, GrainsError> {
        let every = self.loaded.scenario.run.checkpoint_every.max(1);
        let chunk = 500u64;
        loop {
            if self.halted().is_some() || rs.stage == Stage::Done {
                return Ok(false);
            }
            if self.draw_request.swap(false, Ordering::Relaxed) {
                for e in self.draw() {
                    eprintln!("grains: {e}");
                }
            }
            let step = self.clock().step;
            if stop.load(Ordering::Relaxed) || stop_at_step.is_some_and(|s| step >= s) {
                if let Some(d) = out_dir {
                    rs.wall_seconds = wall();
                    self.world.insert_resource(rs.clone());
                    self.write_checkpoint(&d.join(CHECKPOINT_FILE))?;
                }
                return Ok(true);
            }
            let mut budget = chunk;
            if out_dir.is_some() {
                budget = budget.min(every - step % every);
            }
            if let Some(s) = stop_at_step {
                budget = budget.min(s - step);
            }
            match rs.stage {
                Stage::Prepare => self.prepare_stage(rs, budget, out_dir, progress, wall)?,
                Stage::Warmup | Stage::Measure => {
                    if self.shear_stage(rs, budget, progress) {
                        // a stage ended: go round again before the checkpoint
                        continue;
                    }
                }
                Stage::Done => unreachable!("left the loop above"),
            }
            if let Some(d) = out_dir
                && self.halted().is_none()
                && self.clock().step.is_multiple_of(every)
            {
                rs.wall_seconds = wall();
                self.world.insert_resource(rs.clone());
                self.write_checkpoint(&d.join(CHECKPOINT_FILE))?;
            }
        }
    }

    /// Up to `budget` steps of the compression; at its end the packing is
    /// stored, the walls start and the warm-up and measurement are planned.
    fn prepare_stage(
        &mut self,
        rs: &mut RunState,
        budget: u64,
        out_dir: Option<&Path>,
        progress: &mut dyn FnMut(Progress),
        wall: &dyn Fn() -> f64,
    ) -> Result<(), GrainsError> {
        if !rs.prep.finished {
            self.prepare_advance(&mut rs.prep, budget, progress);
        }
        if !rs.prep.finished || self.halted().is_some() {
            return Ok(());
        }
        if rs.packing.is_none() {
            // the end of the compression, before the walls move
            rs.packing = self.store_packing(out_dir, &rs.prep, rs.sessions == 1);
        }
        rs.prepare = Some(rs.prep.report());
        self.world.insert_resource(rs.clone());
        write_meta(
            out_dir,
            &self.meta("running", rs.prepare.clone(), 0, wall()),
        )?;
        self.start_shear();
        let r = self.loaded.scenario.run.clone();
        rs.warm_steps = match &r.steady {
            Some(st) => {
                let (cap, window) = (
                    self.steps_for_strain(st.max_warmup_strain),
                    self.steps_for_strain(st.window_strain),
                );
                let step = self.clock().step;
                self.world
                    .resource_mut::<crate::steady::SteadyState>()
                    .start(step, window);
                cap
            }
            None => self.steps_for_strain(r.warmup_strain),
        };
        rs.measure_steps = match (rs.overrides.steps, rs.overrides.strain) {
            (Some(n), _) => n,
            (None, Some(s)) => self.steps_for_strain(s),
            (None, None) => self.steps_for_strain(r.strain),
        };
        rs.stage = Stage::Warmup;
        rs.stage_done = 0;
        Ok(())
    }

    /// Up to `budget` steps of the warm-up or the measurement, or, when the
    /// stage is over (its steps done, or the warm-up found steady), the
    /// move to the next stage: then true and no step.
    fn shear_stage(
        &mut self,
        rs: &mut RunState,
        budget: u64,
        progress: &mut dyn FnMut(Progress),
    ) -> bool {
        let warmup = rs.stage == Stage::Warmup;
        let (phase, total) = if warmup {
            (Phase::Warmup, rs.warm_steps)
        } else {
            (Phase::Measure, rs.measure_steps)
        };
        let verdict = warmup
            .then(|| self.world.get_resource::<crate::steady::SteadyState>())
            .flatten()
            .map(|st| {
                st.verdict.clone().or_else(|| {
                    // a cell that does not shear (V = 0) has no warm-up to judge
                    (rs.stage_done >= total && total > 0)
                        .then(|| st.not_steady(self.clock().step, self.clock().strain))
                })
            });
        if let Some(Some(v)) = verdict {
            rs.steady = Some(v);
        }
        if rs.stage_done >= total || (warmup && rs.steady.is_some()) {
            if warmup {
                self.start_measure();
                rs.stage = Stage::Measure;
            } else {
                rs.stage = Stage::Done;
            }
            rs.stage_done = 0;
            return true;
        }
        let mut n = budget.min(total - rs.stage_done);
        if warmup && let Some(st) = self.world.get_resource::<crate::steady::SteadyState>() {
            // stop at the window end, where the test decides
            n = n.min(st.steps_to_window_end(self.clock().step));
        }
        self.steps(n);
        rs.stage_done += n;
        rs.shear_steps += n;
        let steady = warmup.then(|| self.steady_progress()).flatten();
        progress(Progress {
            phase,
            done: rs.stage_done,
            total,
            strain: self.clock().strain,
            prepare: None,
            steady,
        });
        false
    }

    /// The end of a session: every plugin's `finish`, then `meta.json` with
    /// the status (`failed` when an output was lost).
    fn end_session(
        &mut self,
        mut rs: RunState,
        out_dir: Option<&Path>,
        end: RunEnd,
        wall: &dyn Fn() -> f64,
    ) -> Result<Meta, GrainsError> {
        let lost = self.finish(out_dir, end);
        let status = match end {
            _ if !lost.is_empty() => "failed",
            RunEnd::Failed => "failed",
            RunEnd::Interrupted => "interrupted",
            RunEnd::Completed => "completed",
        };
        rs.wall_seconds = wall();
        let prep = rs
            .prepare
            .clone()
            .or_else(|| (rs.prep.done > 0).then(|| rs.prep.report()));
        self.world.insert_resource(rs.clone());
        let mut meta = self.meta(status, prep, rs.shear_steps, rs.wall_seconds);
        meta.output_errors = lost.clone();
        let written = write_meta(out_dir, &meta);
        if !lost.is_empty() {
            // a run whose measurements did not all reach the disk is not
            // `completed`, whatever else it did
            return Err(GrainsError::Io {
                message: format!(
                    "the run's outputs were not all written: {}",
                    lost.join("; ")
                ),
                path: out_dir.map(|d| d.display().to_string()).unwrap_or_default(),
            });
        }
        written?;
        Ok(meta)
    }

    /// The end of a run: every plugin's [`SimPlugin::finish`], in build
    /// order, and what could not be written (each failed plugin's error,
    /// and a run folder `out_dir` that vanished). The run loop calls this
    /// once whenever a run ends; a caller that steps a simulation itself
    /// calls it when it is done with it.
    pub fn finish(&mut self, out_dir: Option<&Path>, end: RunEnd) -> Vec<String> {
        let mut lost = Vec::new();
        if let Some(dir) = out_dir
            && !dir.join("scenario.ron").exists()
        {
            lost.push(format!(
                "{}: the run folder (or its scenario.ron) vanished during the run",
                dir.display()
            ));
        }
        let mut f = SimFinish {
            world: &mut self.world,
            scenario: &self.loaded.scenario,
            out_dir,
            end,
        };
        for p in &self.built {
            if let Err(e) = p.finish(&mut f) {
                lost.push(e.to_string());
            }
        }
        lost.extend(self.draw().iter().map(|e| e.to_string()));
        lost
    }

    /// Draw every plugin's pictures now ([`SimPlugin::draw`], in build
    /// order), as the end of a run does; the errors of the plugins that
    /// could not draw. Between chunks of a run a draw is requested through
    /// [`Self::draw_request`].
    pub fn draw(&self) -> Vec<GrainsError> {
        self.built
            .iter()
            .filter_map(|p| p.draw(&self.world).err())
            .collect()
    }

    /// A flag that, once set, makes the run loop draw every plugin's
    /// pictures at the end of the current chunk ([`Self::draw`]) and clear
    /// it; `grains run` sets it on `SIGUSR1`.
    pub fn draw_request(&self) -> Arc<AtomicBool> {
        self.draw_request.clone()
    }

    /// The checkpoint of the current state: every registered value, behind
    /// a header naming this grains version, the resolved scenario, the
    /// thread count, the step and the phase.
    pub fn checkpoint(&mut self) -> Result<Checkpoint, GrainsError> {
        let clock = self.clock();
        let header = Header {
            grains_version: env!("CARGO_PKG_VERSION").into(),
            scenario: self.loaded.resolved_ron(),
            origin: self.loaded.origin.clone(),
            threads: self.threads,
            step: clock.step,
            phase: clock.phase.name().into(),
        };
        let mut entries = std::collections::BTreeMap::new();
        for p in &self.persisted {
            let b = (p.save)(&mut self.world).map_err(|m| GrainsError::Checkpoint {
                path: String::new(),
                message: format!("cannot save `{}` (plugin `{}`): {m}", p.key, p.plugin),
            })?;
            entries.insert(p.key.clone(), b);
        }
        Ok(Checkpoint { header, entries })
    }

    /// Write the checkpoint of the current state to `path`, atomically
    /// (see [`Checkpoint::write`]); returns its size in bytes.
    pub fn write_checkpoint(&mut self, path: &Path) -> Result<u64, GrainsError> {
        let t = Instant::now();
        let bytes = self.checkpoint()?.write(path)?;
        self.last_checkpoint = Some(CheckpointInfo {
            step: self.clock().step,
            bytes,
            seconds: t.elapsed().as_secs_f64(),
        });
        Ok(bytes)
    }

    /// The checkpoint keys this simulation registers, in registration order.
    pub fn checkpoint_keys(&self) -> Vec<String> {
        self.persisted.iter().map(|p| p.key.clone()).collect()
    }

    /// Restore the state of a checkpoint into this simulation, which must
    /// have been built from the same scenario (on any thread count).
    /// Every registered key must be in the checkpoint and every key of the
    /// checkpoint registered, and every value decode as its type (checked
    /// before anything is applied). An error while applying (an appended
    /// output shorter than recorded) leaves the simulation partly restored:
    /// drop it.
    pub fn restore(&mut self, ck: &Checkpoint) -> Result<(), GrainsError> {
        check_header(&ck.header, &self.loaded).map_err(|message| GrainsError::Checkpoint {
            path: String::new(),
            message,
        })?;
        let err = |message: String| GrainsError::Checkpoint {
            path: String::new(),
            message,
        };
        for p in &self.persisted {
            if !ck.entries.contains_key(&p.key) {
                return Err(err(format!(
                    "the checkpoint has no `{}`, which plugin `{}` registers (was it written without that plugin?)",
                    p.key, p.plugin
                )));
            }
        }
        for k in ck.entries.keys() {
            if !self.persisted.iter().any(|p| &p.key == k) {
                return Err(err(format!(
                    "the checkpoint holds `{k}`, which no plugin of this simulation registers (was it written with a plugin this binary lacks?)"
                )));
            }
        }
        // decode everything before applying anything
        for p in &self.persisted {
            (p.check)(&ck.entries[&p.key]).map_err(|m| {
                err(format!(
                    "cannot restore `{}` (plugin `{}`): {m}",
                    p.key, p.plugin
                ))
            })?;
        }
        for p in &self.persisted {
            (p.load)(&mut self.world, &ck.entries[&p.key]).map_err(|m| {
                err(format!(
                    "cannot restore `{}` (plugin `{}`): {m}",
                    p.key, p.plugin
                ))
            })?;
        }
        Ok(())
    }

    /// A shear cell continued from the checkpoint file at `path`: built
    /// from `loaded` (which must be the scenario the checkpoint was written
    /// for) in resume mode — appended outputs in `opts.out_dir` are opened,
    /// not created, and cut back to their length at the checkpoint — then
    /// restored. `opts.threads = 0` takes the checkpoint's thread count;
    /// another count is refused. Continue it with [`Self::run`].
    pub fn resume(
        loaded: &LoadedScenario,
        path: &Path,
        opts: &SimOptions,
    ) -> Result<Self, GrainsError> {
        let ck = Checkpoint::read(path)?;
        Self::resume_from(loaded, &ck, opts).map_err(|e| match e {
            GrainsError::Checkpoint { path: p, message } if p.is_empty() => {
                GrainsError::Checkpoint {
                    path: path.display().to_string(),
                    message,
                }
            }
            e => e,
        })
    }

    /// As [`Self::resume`], from a checkpoint in memory.
    pub fn resume_from(
        loaded: &LoadedScenario,
        ck: &Checkpoint,
        opts: &SimOptions,
    ) -> Result<Self, GrainsError> {
        let threads = if opts.threads == 0 {
            ck.header.threads
        } else {
            opts.threads
        };
        check_header(&ck.header, loaded).map_err(|message| GrainsError::Checkpoint {
            path: String::new(),
            message,
        })?;
        let opts = SimOptions {
            threads,
            ..opts.clone()
        };
        if loaded.scenario.simple_shear.is_some() {
            let mut sim = Self::simple_shear(loaded, &opts, true)?;
            sim.restore(ck)?;
            return Ok(sim);
        }
        let p = crate::prepare::shear_cell(&loaded.scenario);
        let mut sim = Self::assemble(loaded, &p.grains, Some(p.wall_z), &opts, true)?;
        sim.restore(ck)?;
        Ok(sim)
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

/// The packing cache (see [`crate::cache`]): taking a compressed state
/// from it and storing one.
impl Simulation {
    /// Use the packing cache in `dir`, or none (`None`, the default of a
    /// new simulation): a fresh [`Self::run`] then takes its compressed
    /// state from the cache when it is there and stores it when it
    /// compressed it; [`Self::prepare_cached`] does the same without a run
    /// folder.
    pub fn use_packing_cache(&mut self, dir: Option<PathBuf>) {
        self.packing_cache = dir;
    }

    /// The packing cache's folder in use.
    pub fn packing_cache(&self) -> Option<&Path> {
        self.packing_cache.as_deref()
    }

    /// Compression steps of a packing taken from the cache (0 otherwise).
    fn cached_prepare_steps(&self) -> u64 {
        self.world
            .get_resource::<RunState>()
            .and_then(|r| r.packing.as_ref())
            .filter(|p| p.source == "cache")
            .map_or(0, |p| p.prepare_steps)
            .min(self.clock().step)
    }

    /// Where the stationarity test stands (a warm-up with `run.steady`).
    fn steady_progress(&self) -> Option<SteadyProgress> {
        let st = self.world.get_resource::<crate::steady::SteadyState>()?;
        let spec = self.loaded.scenario.run.steady.as_ref()?;
        Some(SteadyProgress {
            windows: st.windows_done,
            stationary: st.last.iter().filter(|t| t.stationary).count(),
            tested: crate::steady::QUANTITIES.len(),
            window_strain: spec.window_strain,
            min_strain: st.min_strain,
            cap_strain: spec.max_warmup_strain,
        })
    }

    /// Restore the compressed state of the cache entry of this scenario,
    /// with the files its run folder held then written into `out_dir`:
    /// `Some` (the compression's progress and the report) on a hit, `None`
    /// on a miss (a missing entry; a damaged one, with a warning). An
    /// entry stored without a run folder (`grains bench`) does not serve a
    /// run with one. Errors only when writing the run folder fails.
    fn take_cached_packing(
        &mut self,
        out_dir: Option<&Path>,
    ) -> Result<Option<(PrepState, crate::cache::PackingInfo)>, GrainsError> {
        use crate::cache::{FILES_KEY, PREP_KEY, SHEAR_ONLY_KEYS, decode};
        if !self.has_walls {
            return Ok(None);
        }
        let (Some(dir), Some(key)) = (self.packing_cache.clone(), crate::cache::key(&self.loaded))
        else {
            return Ok(None);
        };
        let path = crate::cache::entry_path(&dir, &key);
        let Some(ck) = crate::cache::read_entry(&path, &key) else {
            return Ok(None);
        };
        let miss = |m: &str| {
            crate::cache::warn(&path, m);
            Ok(None)
        };
        let prep: PrepState = match ck.entries.get(PREP_KEY).map(|b| decode(b)) {
            Some(Ok(p)) => p,
            _ => return miss("no readable compression state"),
        };
        type Files = Option<std::collections::BTreeMap<String, Vec<u8>>>;
        let files: Files = match ck.entries.get(FILES_KEY).map(|b| decode(b)) {
            Some(Ok(f)) => f,
            _ => return miss("no readable run files"),
        };
        if !prep.finished {
            return miss("its compression is not finished");
        }
        if out_dir.is_some() && files.is_none() {
            // stored by `grains bench`: it has no compression rows to write
            return Ok(None);
        }
        let taken = |k: &str| !SHEAR_ONLY_KEYS.contains(&k);
        for p in self.persisted.iter().filter(|p| taken(&p.key)) {
            match ck.entries.get(&p.key) {
                None => return miss(&format!("it lacks `{}`", p.key)),
                Some(b) => {
                    if let Err(m) = (p.check)(b) {
                        return miss(&format!("`{}` does not decode: {m}", p.key));
                    }
                }
            }
        }
        for k in ck.entries.keys() {
            if k != PREP_KEY
                && k != FILES_KEY
                && !self.persisted.iter().any(|p| &p.key == k && taken(k))
            {
                return miss(&format!(
                    "it holds `{k}`, which this simulation does not take"
                ));
            }
        }
        if let (Some(d), Some(f)) = (out_dir, &files) {
            crate::cache::put_files(d, f).map_err(|e| GrainsError::Io {
                message: format!("cannot write the cached packing's files: {e}"),
                path: d.display().to_string(),
            })?;
        }
        for p in self.persisted.iter().filter(|p| taken(&p.key)) {
            (p.load)(&mut self.world, &ck.entries[&p.key]).map_err(|m| {
                GrainsError::Checkpoint {
                    path: path.display().to_string(),
                    message: format!("cannot restore `{}` from the packing cache: {m}", p.key),
                }
            })?;
        }
        let info = crate::cache::PackingInfo {
            key: key.hex,
            source: "cache".into(),
            cache: "hit".into(),
            entry: Some(path.display().to_string()),
            prepare_steps: prep.done,
        };
        Ok(Some((prep, info)))
    }

    /// At the end of the compression: store the state in the cache (when
    /// one is in use and the compression ran in this session) and say
    /// where the packing came from. A failure to store is a warning.
    fn store_packing(
        &mut self,
        out_dir: Option<&Path>,
        prep: &PrepState,
        whole_session: bool,
    ) -> Option<crate::cache::PackingInfo> {
        use crate::cache::{FILES_KEY, PREP_KEY, SHEAR_ONLY_KEYS, encode};
        if !self.has_walls {
            return None;
        }
        let key = crate::cache::key(&self.loaded)?;
        let mut info = crate::cache::PackingInfo {
            key: key.hex.clone(),
            source: "compressed".into(),
            cache: "off".into(),
            entry: None,
            prepare_steps: prep.done,
        };
        let Some(dir) = self.packing_cache.clone() else {
            return Some(info);
        };
        if !whole_session {
            info.cache = "not stored: the compression was resumed from a checkpoint".into();
            return Some(info);
        }
        let path = crate::cache::entry_path(&dir, &key);
        let mut entries = std::collections::BTreeMap::new();
        let mut fail = None;
        for p in &self.persisted {
            if SHEAR_ONLY_KEYS.contains(&p.key.as_str()) {
                continue;
            }
            match (p.save)(&mut self.world) {
                Ok(b) => {
                    entries.insert(p.key.clone(), b);
                }
                Err(m) => {
                    fail = Some(format!("cannot save `{}`: {m}", p.key));
                    break;
                }
            }
        }
        let files = match out_dir.map(|d| crate::cache::run_files(d, self.created)) {
            Some(Ok(f)) => Some(f),
            Some(Err(e)) => {
                fail.get_or_insert(format!("cannot read the run folder: {e}"));
                None
            }
            None => None,
        };
        let r = fail.map_or(Ok(()), Err).and_then(|()| {
            entries.insert(PREP_KEY.into(), encode(prep)?);
            entries.insert(FILES_KEY.into(), encode(&files)?);
            let header = crate::cache::header(&key, &self.loaded, self.threads, self.clock().step);
            crate::cache::write_entry(&path, &Checkpoint { header, entries })
        });
        match r {
            Ok(_) => {
                info.cache = "stored".into();
                info.entry = Some(path.display().to_string());
            }
            Err(m) => {
                eprintln!("grains: warning: packing cache: {m}");
                info.cache = format!("not stored: {m}");
            }
        }
        Some(info)
    }

    /// [`Self::prepare`] through the packing cache: the compressed state is
    /// taken from it when there, else compressed and stored (without run
    /// files: such an entry serves `grains bench`, not a run with a run
    /// folder). Returns the compression's report and where the packing
    /// came from (`None` without walls).
    pub fn prepare_cached(
        &mut self,
        stop: &AtomicBool,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<(PrepareReport, Option<crate::cache::PackingInfo>), GrainsError> {
        if let Some((prep, info)) = self.take_cached_packing(None)? {
            return Ok((prep.report(), Some(info)));
        }
        let mut ps = PrepState::default();
        while !ps.finished && !stop.load(Ordering::Relaxed) && self.halted().is_none() {
            self.prepare_advance(&mut ps, u64::MAX, progress);
        }
        let info = if ps.finished && self.halted().is_none() {
            self.store_packing(None, &ps, true)
        } else {
            None
        };
        Ok((ps.report(), info))
    }
}

/// The world of a new simulation before its plugins: contact parameters,
/// grain store and entities, walls, neighbour list, clock, zones.
fn initial_world(
    loaded: &LoadedScenario,
    grains: &[GrainInit],
    wall_z: Option<[f64; 2]>,
) -> Result<World, GrainsError> {
    let s = &loaded.scenario;
    let d = &loaded.derived;
    let mut world = World::new();
    let params: ContactParams = d.contact;
    let store = GrainStore::new(s.cell.width, grains, wall_z.unwrap_or([0.0, 0.0]));
    let wall_entities = wall_z.map(|z| spawn_walls(&mut world, z));
    for (k, g) in grains.iter().enumerate() {
        let e = world.spawn(Grain { id: k as u32 }).id();
        if g.body != FREE
            && let Some(w) = wall_entities
        {
            world.entity_mut(e).insert(Glued {
                wall: w[(g.body - 1) as usize],
            });
        }
    }
    world.insert_resource(store);
    world.insert_resource(NeighborList::new(s.time.skin, false));
    world.insert_resource(params);
    // a shear cell compresses first, at the compression's dt
    world.insert_resource(Clock::new(if wall_z.is_some() {
        d.dt_prepare
    } else {
        d.dt
    }));
    world.insert_resource(crate::observe::PairForceLog::default());
    world.insert_resource(RunState::default());
    spawn_zones(&mut world, s);
    Ok(world)
}

/// The plugins of a scenario in build order, and how many are built in:
/// the table's, the watchdog, the strain of a walled cell, then those the
/// scenario names from the registry.
fn plugins_of(
    loaded: &LoadedScenario,
    walls: bool,
    registry: &PluginRegistry,
) -> Result<(Vec<Box<dyn SimPlugin>>, usize), GrainsError> {
    let s = &loaded.scenario;
    let mut plugins = plugins_for(s, &loaded.derived.contact, walls);
    plugins.push(Box::new(crate::watchdog::WatchdogPlugin));
    if walls {
        plugins.push(Box::new(StrainPlugin));
    }
    let n_builtin = plugins.len();
    for (i, ps) in s.plugins.iter().enumerate() {
        let f = registry
            .get(&ps.name)
            .ok_or_else(|| GrainsError::UnknownPlugin {
                origin: loaded.origin.clone(),
                name: ps.name.clone(),
                known: registry.names(),
            })?;
        let p = f(&ps.params)
            .map_err(|e| crate::plugin::param_error(&loaded.origin, &loaded.source, i, &e))?;
        plugins.push(p);
    }

    Ok((plugins, n_builtin))
}

/// What building the plugins made: the step schedule, its systems in
/// execution order, the plugins' names.
struct Built {
    schedule: Schedule,
    systems: Vec<SystemInfo>,
    names: Vec<String>,
}

/// Build every plugin into the world and a new step schedule.
fn build_plugins(
    plugins: &[Box<dyn SimPlugin>],
    n_builtin: usize,
    world: &mut World,
    loaded: &LoadedScenario,
    opts: &SimOptions,
    resuming: bool,
    persisted: &mut Vec<Persisted>,
) -> Result<Built, GrainsError> {
    let s = &loaded.scenario;
    let d = &loaded.derived;
    let mut schedule = step_schedule();
    let mut systems = Vec::new();
    let mut names = Vec::new();
    for (k, p) in plugins.iter().enumerate() {
        let world_has_energy = world.contains_resource::<crate::observe::energy::EnergyBudget>();
        let mut b = SimBuilder {
            world: &mut *world,
            scenario: s,
            derived: d,
            out_dir: opts.out_dir.clone(),
            resuming,
            persisted: &mut *persisted,
            schedule: &mut schedule,
            systems: &mut systems,
            current_plugin: p.name(),
            origin: &loaded.origin,
            source: &loaded.source,
            plugin_index: k.checked_sub(n_builtin),
            energy_budget: world_has_energy,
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
    Ok(Built {
        schedule,
        systems,
        names,
    })
}

/// The thread pool of a run for `--threads` (0: auto, with its probe).
fn thread_pool(
    requested: usize,
) -> Result<(rayon::ThreadPool, usize, Option<ThreadProbe>), GrainsError> {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (threads, probe) = match requested {
        // auto on one core: nothing to measure
        0 if cores == 1 => (1, None),
        // auto: both pools run the first steps in turn, the faster keeps the run
        0 => (
            cores,
            Some(ThreadProbe::new(cores).map_err(|e| GrainsError::Io {
                message: format!("cannot start a one-thread pool: {e}"),
                path: String::new(),
            })?),
        ),
        t => (t, None),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| GrainsError::Io {
            message: format!("cannot start {threads} threads: {e}"),
            path: String::new(),
        })?;
    Ok((pool, threads, probe))
}

/// Write `meta.json` into the run folder `out_dir` (nothing without one).
fn write_meta(out_dir: Option<&Path>, m: &Meta) -> Result<(), GrainsError> {
    if let Some(d) = out_dir {
        let p = d.join("meta.json");
        crate::output::write_atomic(&p, &serde_json::to_string_pretty(m).unwrap()).map_err(
            |e| GrainsError::Io {
                message: format!("cannot write: {e}"),
                path: p.display().to_string(),
            },
        )?;
    }
    Ok(())
}

/// Run up to `n` steps of `schedule` on `pool`, stopping early if the
/// watchdog trips; returns the steps run.
fn run_steps(world: &mut World, schedule: &mut Schedule, pool: &rayon::ThreadPool, n: u64) -> u64 {
    pool.install(|| {
        for k in 0..n {
            schedule.run(world);
            if world
                .get_resource::<crate::watchdog::Watchdog>()
                .is_some_and(|w| w.tripped.is_some())
            {
                return k + 1;
            }
        }
        n
    })
}
