//! The command line: `run`, `check`, `sweep`, `study`, `theory`, `bench` and `animate`. Plugin crates build their
//! own binary by calling [`main_with`] with their registry, so a new plugin
//! needs no edit of grains' sources.

use crate::error::GrainsError;
use crate::plugin::PluginRegistry;
use crate::scenario::LoadedScenario;
use crate::sim::{Progress, RunOverrides, SimOptions, Simulation};
use clap::{Parser, Subcommand};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Parser)]
#[command(
    name = "grains",
    version,
    about = "2D DEM shear cells of dense granular flow"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a scenario (the built-in default when none is given).
    Run(RunArgs),
    /// Validate a scenario and print it resolved, with derived numbers and scheduled systems.
    Check {
        /// Scenario file (RON); the built-in default when omitted.
        scenario: Option<PathBuf>,
    },
    /// Predictions of the non-local rheology (relaxation lengths, micro-rheometer, calibration of ν).
    Theory {
        #[command(subcommand)]
        what: crate::theory::command::TheoryCmd,
    },
    /// Make a figure of Bouzid et al. (2015): run what it needs and draw it with the theory over the data.
    Figure(crate::figure::FigureArgs),
    /// Studies of the numerics: `study accuracy SCENARIO` (accuracy against cost).
    Study {
        /// Which study.
        #[command(subcommand)]
        what: crate::study::StudyCommand,
    },
    /// Run a sweep file's points in parallel (or write a SLURM job array), with a results table.
    Sweep(crate::sweep::SweepArgs),
    /// Time a scenario's shearing steps and print particle-steps per second.
    Bench(BenchArgs),
    /// Write an animated GIF of a run's snapshot frames (its `snapshots/grains_*.dump`), the grains coloured by Γ̇, v_x or their contact number.
    Animate(crate::animate::AnimateArgs),
}

/// The arguments of `grains run`.
#[derive(clap::Args)]
struct RunArgs {
    /// Scenario file (RON).
    scenario: Option<PathBuf>,
    /// Run folder (default: runs/<scenario name>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Worker threads (0 = auto: one thread or all cores, whichever runs
    /// the first steps faster; the result is the same for any count).
    #[arg(long, default_value_t = 0, value_parser = thread_count)]
    threads: usize,
    /// Measured shear steps (replaces the scenario's `run.strain`; the
    /// preparation and the warm-up come before them: `--max-steps` caps
    /// the whole run).
    #[arg(long, value_parser = step_count)]
    steps: Option<u64>,
    /// Stop the run after this many steps in all (preparation, warm-up and
    /// measurement counted), as Ctrl-C does: outputs and checkpoint
    /// written, `meta.json` `interrupted`, resumable with --resume.
    #[arg(long, value_parser = step_count)]
    max_steps: Option<u64>,
    /// Branch: start from the final state of the run in this folder (its
    /// checkpoint) and shear on under SCENARIO (another wall speed,
    /// pressure, forcing …) without compressing again.
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["resume", "packing"])]
    from: Option<PathBuf>,
    /// Start from an external packing (a CSV `x,z,radius[,vx,vz,omega][,type]`
    /// with a `# width W` line, or a LAMMPS data file, `Atoms # sphere`),
    /// compressed to P_w from there.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["resume", "from"])]
    packing: Option<PathBuf>,
    /// Set a scenario field before running, FIELD=VALUE with a dotted path
    /// and a RON value (repeatable; later ones win), e.g. --set
    /// run.warmup_strain=1.0 --set walls.speed=0.5; checked like the file.
    #[arg(long = "set", value_name = "FIELD=VALUE", value_parser = crate::scenario::fields::parse_assignment)]
    set: Vec<(String, String)>,
    /// Measured shear strain (replaces `run.strain`).
    #[arg(long, value_parser = strain_value)]
    strain: Option<f64>,
    /// Continue the run in this folder from its checkpoint (with the
    /// scenario and plan it was started with, and its thread count
    /// unless --threads names another; a SCENARIO given too must be the
    /// same).
    /// With --steps or --strain, continue a completed run for that many
    /// more measured steps or that much more wall strain.
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["out", "set"])]
    resume: Option<PathBuf>,
    /// Neither read nor write the packing cache ($GRAINS_CACHE, else
    /// $XDG_CACHE_HOME/grains/packings, else ~/.cache/grains/packings):
    /// compress the packing here.
    #[arg(long)]
    no_cache: bool,
}

/// The arguments of `grains bench`.
#[derive(clap::Args)]
struct BenchArgs {
    /// Scenario file (RON); the built-in default when omitted.
    scenario: Option<PathBuf>,
    /// Timed shear steps.
    #[arg(long, default_value_t = 20000)]
    steps: u64,
    /// Worker threads (0 = auto: measured on the first steps, as `run`).
    #[arg(long, default_value_t = 1, value_parser = thread_count)]
    threads: usize,
    /// Steps of shear before timing.
    #[arg(long, default_value_t = 5000)]
    warmup: u64,
    /// Tile the prepared cell K times along x (N and the width × K) and time that.
    #[arg(long, default_value_t = 1)]
    width_factor: usize,
    /// Scaling measurement: time tiled cells for every `--factors` K and `--scale-threads` T.
    #[arg(long)]
    scale: bool,
    /// Width factors of `--scale`.
    #[arg(long, value_delimiter = ',', default_value = "1,10,100")]
    factors: Vec<usize>,
    /// Thread counts of `--scale`.
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    scale_threads: Vec<usize>,
    /// Timed steps of a `--scale` point: max(steps / K, min-steps).
    #[arg(long, default_value_t = 2000)]
    min_steps: u64,
    /// Write the `--scale` curve as a PNG plot here.
    #[arg(long)]
    plot: Option<PathBuf>,
    /// Write the reports as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Do not schedule the per-set profiler.
    #[arg(long)]
    no_profile: bool,
    /// Neither read nor write the packing cache (compress the base cell here).
    #[arg(long)]
    no_cache: bool,
}

fn load(path: &Option<PathBuf>) -> Result<LoadedScenario, GrainsError> {
    match path {
        Some(p) => LoadedScenario::from_file(p),
        None => Ok(LoadedScenario::builtin_default()),
    }
}

/// Run the command line with the given extra plugins; returns the exit status
/// (0 ok, 1 I/O failure, 2 bad input).
pub fn main_with(registry: PluginRegistry) -> i32 {
    let cli = Cli::parse();
    match dispatch(cli, registry) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e}");
            e.exit_code()
        }
    }
}

/// Most steps `--steps` may ask for (10¹²: about a day of a million-grain
/// cell at 10⁷ particle-steps per second per core, times ten thousand).
pub const MAX_STEPS: u64 = 1_000_000_000_000;
/// Most wall strain `--strain` may ask for (the longest figure run is ~10²).
pub const MAX_STRAIN: f64 = 1e6;

/// `--threads`: 0 (auto) up to 4 threads per core; more only oversubscribes
/// the machine (and thousands of threads fail to start).
fn thread_count(s: &str) -> Result<usize, String> {
    let n: usize = s.parse().map_err(|e| format!("{e}"))?;
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    if n > 4 * cores.max(1) {
        return Err(format!(
            "{n} threads on a machine with {cores} cores: at most {} (4 per core), or 0 for auto",
            4 * cores
        ));
    }
    Ok(n)
}

/// `--steps`: 1 to [`MAX_STEPS`].
fn step_count(s: &str) -> Result<u64, String> {
    let n: u64 = s.parse().map_err(|e| format!("{e}"))?;
    if n == 0 || n > MAX_STEPS {
        return Err(format!("{n} steps: give 1 to {MAX_STEPS}"));
    }
    Ok(n)
}

/// `--strain`: a finite wall strain in (0, [`MAX_STRAIN`]].
fn strain_value(s: &str) -> Result<f64, String> {
    let x: f64 = s.parse().map_err(|e| format!("{e}"))?;
    if !(x.is_finite() && x > 0.0 && x <= MAX_STRAIN) {
        return Err(format!(
            "{s}: the measured strain must be a finite number in (0, {MAX_STRAIN:e}]"
        ));
    }
    Ok(x)
}

/// `Some(what meta.json says)` when the run folder holds a completed run.
fn completed_run(dir: &std::path::Path) -> Option<String> {
    let meta = crate::output::read_meta(dir)?;
    (meta.get("status")?.as_str()? == "completed").then(|| {
        format!(
            "meta.json: status completed after {} steps, strain {:.4}",
            meta.get("steps").and_then(|v| v.as_u64()).unwrap_or(0),
            meta.get("strain")
                .and_then(|v| v.as_f64())
                .unwrap_or(f64::NAN)
        )
    })
}

/// Refuse to resume a checkpoint in a folder whose `scenario.ron` (written
/// by the run that made the folder) is another scenario: the outputs would
/// go on with another run's rows. A folder without `scenario.ron` (a
/// checkpoint copied into an empty folder, to branch on purpose) is fine.
fn same_run(
    dir: &std::path::Path,
    l: &LoadedScenario,
    checkpoint: &std::path::Path,
) -> Result<(), GrainsError> {
    let p = dir.join("scenario.ron");
    let Ok(folder) = std::fs::read_to_string(&p) else {
        return Ok(());
    };
    let ours = l.resolved_ron();
    if folder == ours {
        return Ok(());
    }
    let line = folder
        .lines()
        .zip(ours.lines())
        .position(|(a, b)| a != b)
        .map_or(folder.lines().count().min(ours.lines().count()), |k| k);
    Err(GrainsError::Checkpoint {
        path: checkpoint.display().to_string(),
        message: format!(
            "it belongs to another run than this folder's: {} differs from the checkpoint's \
             scenario from line {} on (`{}` against `{}`); to continue that checkpoint on purpose, \
             copy it alone into an empty folder and resume there",
            p.display(),
            line + 1,
            folder.lines().nth(line).unwrap_or("").trim(),
            ours.lines().nth(line).unwrap_or("").trim()
        ),
    })
}

fn dispatch(cli: Cli, registry: PluginRegistry) -> Result<(), GrainsError> {
    match cli.cmd {
        Cmd::Check { scenario } => check(&scenario, registry),
        Cmd::Run(a) => run(a, registry),
        Cmd::Study { what } => crate::study::command(what, registry),
        Cmd::Sweep(args) => crate::sweep::command(args, registry),
        Cmd::Theory { what } => crate::theory::command::run(what),
        Cmd::Figure(a) => crate::figure::command(a),
        Cmd::Bench(a) => bench(a, registry),
        Cmd::Animate(a) => crate::animate::command(a),
    }
}

/// `grains check`: validate, then print the resolved scenario, the derived
/// numbers, the plugins and the scheduled systems.
fn check(scenario: &Option<PathBuf>, registry: PluginRegistry) -> Result<(), GrainsError> {
    let l = load(scenario)?;
    let sim = Simulation::new(
        &l,
        &SimOptions {
            threads: 1,
            out_dir: None,
            registry,
        },
    )?;
    println!("// {} — valid\n{}", l.origin, l.resolved_ron());
    let d = &l.derived;
    println!("\nderived:");
    println!("  t_c (two mean grains)   = {:.6e}", d.tc);
    println!(
        "  t_osc = π√(m_eff/k_n)   = {:.6e} (= {:.4} t_c)",
        d.tosc,
        d.tosc / d.tc
    );
    println!(
        "  dt                      = {:.6e} (= {:.6} t_c = {:.6} t_osc, from {})",
        d.dt, d.dt_over_tc, d.dt_over_tosc, d.dt_source
    );
    println!(
        "  dt while compressing    = {:.6e} (= {:.4} t_c = {:.4} t_osc)",
        d.dt_prepare,
        d.dt_prepare / d.tc,
        d.dt_prepare / d.tosc
    );
    println!(
        "  dt stability limit      = {:.6e} (= {:.4} t_c = {:.4} t_osc)",
        d.dt_limit,
        d.dt_limit / d.tc,
        d.dt_limit / d.tosc
    );
    println!("  damping ratio ζ         = {:.6}", d.zeta);
    let st = sim.store();
    println!(
        "  grains                  = {} mobile + {} glued in walls",
        st.n_free,
        st.len() - st.n_free
    );
    if let Some(ss) = &l.scenario.simple_shear {
        let b = sim.world.resource::<crate::simple_shear::LeBox>();
        println!("  simple shear            = Lees–Edwards box, no walls");
        println!(
            "  imposed I, γ̇, P         = {}, {:.6e}, {}",
            ss.inertial_number, b.gamma_dot, b.pressure
        );
        println!("  loose box height        = {:.3}", b.height);
        println!(
            "  box height estimate     = {:.2} (at φ = 0.82)",
            d.gap_estimate
        );
        println!(
            "  height servo            = ḣ/h = (σ_zz − P)/(τ_s (K + P)), τ_s = {:.4e}, |ḣ/h| ≤ {}",
            b.servo_time, b.max_strain_rate
        );
    } else {
        println!("  gap estimate 2H         = {:.2}", d.gap_estimate);
    }
    println!("  prepare steps (max)     = {}", d.prepare_steps_max);
    println!("  shear steps (estimate)  = {}", d.shear_steps_estimate);
    let e = crate::scenario::estimate(&l.scenario, d);
    println!(
        "  steps (at most)         = {:.4e} (preparation cap, warm-up cap, measurement; limit {})",
        e.steps, l.scenario.limits.max_steps
    );
    println!(
        "  memory (estimate)       = {:.1} MiB (limit {} MiB; `limits: (max_memory_mib: …)`)",
        e.memory_bytes / (1024.0 * 1024.0),
        l.scenario.limits.max_memory_mib
    );
    let mut sim = sim;
    for (b, st) in crate::bodies::bodies(&mut sim.world)
        .iter()
        .zip(crate::bodies::states(&mut sim.world))
    {
        println!(
            "  body {} {:<17} = mass {:.6e}, inertia {:.6e}, centre of mass ({:.4}, {:.4}) in the loose start, reach {:.4}, {} part(s), {:?}",
            b.index,
            format!("`{}`", b.name),
            b.mass,
            b.inertia,
            st.pos.x,
            st.pos.y,
            b.reach,
            b.shape.parts.len(),
            b.motion
        );
    }
    println!("\nplugins: {}", sim.plugins.join(", "));
    println!("scheduled systems, in order:");
    for s in &sim.systems {
        println!("  {:<12} {:<40} ({})", s.set, s.system, s.plugin);
    }
    Ok(())
}

/// `grains run`: a fresh run or a resumed one, then its report.
fn run(a: RunArgs, registry: PluginRegistry) -> Result<(), GrainsError> {
    let RunArgs {
        scenario,
        out,
        threads,
        steps,
        max_steps,
        set,
        from,
        packing,
        strain,
        resume,
        no_cache,
    } = a;
    let (l, out, mut sim) = match resume {
        Some(dir) => match resumed(&scenario, dir, threads, no_cache, registry, (steps, strain))? {
            Some(r) => r,
            None => return Ok(()),
        },
        None => {
            let start = match (&from, &packing) {
                (Some(d), _) => Some(crate::start::from_run(d, &registry)?),
                (None, Some(f)) => {
                    let density = load(&scenario)?.scenario.grains.density;
                    Some(crate::start::from_file(f, density)?)
                }
                (None, None) => None,
            };
            fresh(&scenario, &set, start, out, threads, no_cache, registry)?
        }
    };
    // Ctrl-C, SIGTERM and SIGHUP: stop at the next chunk, write the
    // checkpoint, finish the files, status `interrupted`, exit 128 + N
    let signals = crate::signals::StopSignals::install();
    let stop = signals.stop.clone();
    // SIGUSR1: draw the PNGs at the next chunk, go on running
    crate::signals::on_draw_request(sim.draw_request());
    eprintln!(
        "grains: {} ({} grains, dt = {:.3e}, {}) -> {}",
        l.origin,
        sim.store().n_free,
        l.derived.dt,
        if threads == 0 && sim.thread_choice.is_none() && sim.threads > 1 {
            format!("threads: 1 or {}, measured on the first steps", sim.threads)
        } else {
            format!("{} threads", sim.threads)
        },
        out.display()
    );
    let mut reporter = Reporter::new();
    let meta = sim.run_until(
        Some(&out),
        RunOverrides { steps, strain },
        stop,
        &mut |p| reporter.update(p),
        max_steps,
    )?;
    reporter.finish();
    if let Some(n) = max_steps
        && meta.status == "interrupted"
        && signals.caught().is_none()
    {
        eprintln!(
            "grains: stopped at the step cap (--max-steps {n}) after {} steps: the run is not complete",
            meta.steps
        );
    }
    report_run(&meta, &out, &signals)
}

/// The simulation resumed from the checkpoint in `dir` (`None`: the folder
/// holds a completed run, nothing to resume).
fn resumed(
    scenario: &Option<PathBuf>,
    dir: PathBuf,
    threads: usize,
    no_cache: bool,
    registry: PluginRegistry,
    more: (Option<u64>, Option<f64>),
) -> Result<Option<(LoadedScenario, PathBuf, Simulation)>, GrainsError> {
    let path = dir.join(crate::checkpoint::CHECKPOINT_FILE);
    let ck = crate::checkpoint::Checkpoint::read(&path)?;
    // the scenario given, or the checkpoint's own copy
    let l = match scenario {
        Some(p) => LoadedScenario::from_file(p)?,
        None => LoadedScenario::from_str(&ck.header.scenario, &ck.header.origin)?,
    };
    resume_checkpoint(l, &ck, dir, threads, no_cache, registry, more)
}

/// The simulation of `l` resumed from the checkpoint `ck` read from the
/// run folder `dir` (`None`: the folder holds a completed run, nothing to
/// resume), saying so on stderr: `grains run --resume` and the Python
/// package's `grains.run(resume=...)`. `more` (steps, strain) continues a
/// completed run for that much more measurement
/// ([`Simulation::extend_measurement`]).
pub fn resume_checkpoint(
    l: LoadedScenario,
    ck: &crate::checkpoint::Checkpoint,
    dir: PathBuf,
    threads: usize,
    no_cache: bool,
    registry: PluginRegistry,
    more: (Option<u64>, Option<f64>),
) -> Result<Option<(LoadedScenario, PathBuf, Simulation)>, GrainsError> {
    let path = dir.join(crate::checkpoint::CHECKPOINT_FILE);
    let extend = more.0.is_some() || more.1.is_some();
    if let Some(done) = completed_run(&dir)
        && !extend
    {
        eprintln!(
            "grains: {} is a completed run ({done}); nothing to resume \
             (to measure further: `grains run --resume {} --strain S` adds S \
             wall strain, `--steps N` N steps)",
            dir.display(),
            dir.display()
        );
        return Ok(None);
    }
    let opts = SimOptions {
        threads,
        out_dir: Some(dir.clone()),
        registry,
    };
    let mut sim = Simulation::resume_from(&l, ck, &opts).map_err(|e| match e {
        crate::GrainsError::Checkpoint { path: p, message } if p.is_empty() => {
            crate::GrainsError::Checkpoint {
                path: path.display().to_string(),
                message,
            }
        }
        e => e,
    })?;
    same_run(&dir, &l, &path)?;
    // a compression resumed from a checkpoint is not stored
    // (its run folder's files span sessions), but says so
    sim.use_packing_cache(crate::cache::dir_for(no_cache));
    eprintln!(
        "grains: resuming {} at step {} ({})",
        dir.display(),
        ck.header.step,
        ck.header.phase
    );
    if sim.threads != ck.header.threads {
        eprintln!(
            "grains: on {} threads (the checkpoint's run used {}): the same \
             trajectory; Γ̇ above 4096 grains sums in another order (rounding)",
            sim.threads, ck.header.threads
        );
    }
    if extend {
        let n = sim
            .extend_measurement(more.0, more.1)
            .map_err(GrainsError::Usage)?;
        eprintln!("grains: continuing the completed run for {n} more measured steps");
    }
    Ok(Some((l, dir, sim)))
}

/// A fresh simulation of `scenario` into `out` (default `runs/<name>`),
/// saying where its packing comes from.
fn fresh(
    scenario: &Option<PathBuf>,
    set: &[(String, String)],
    start: Option<crate::start::StartState>,
    out: Option<PathBuf>,
    threads: usize,
    no_cache: bool,
    registry: PluginRegistry,
) -> Result<(LoadedScenario, PathBuf, Simulation), GrainsError> {
    let mut l = load(scenario)?;
    if !set.is_empty() {
        l = crate::scenario::fields::set_fields(&l, set, &format!("{} (--set)", l.origin))?;
    }
    fresh_from(l, start, out, threads, no_cache, registry)
}

/// A fresh simulation of the loaded scenario `l` into `out` (default
/// `runs/<name>`), with the packing cache unless `no_cache`, saying on
/// stderr where its packing comes from: `grains run` and the Python
/// package's `grains.run`.
pub fn fresh_simulation(
    l: LoadedScenario,
    out: Option<PathBuf>,
    threads: usize,
    no_cache: bool,
    registry: PluginRegistry,
) -> Result<(LoadedScenario, PathBuf, Simulation), GrainsError> {
    fresh_from(l, None, out, threads, no_cache, registry)
}

/// [`fresh_simulation`], or, with a `start` state, the simulation started
/// from it ([`crate::start`]; no packing cache).
pub fn fresh_from(
    l: LoadedScenario,
    start: Option<crate::start::StartState>,
    out: Option<PathBuf>,
    threads: usize,
    no_cache: bool,
    registry: PluginRegistry,
) -> Result<(LoadedScenario, PathBuf, Simulation), GrainsError> {
    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&l.scenario.name));
    if let Some(st) = start {
        if (st.width - l.scenario.cell.width).abs() > 1e-9 * st.width {
            return Err(GrainsError::Invalid {
                origin: l.origin.clone(),
                field: "cell.width".into(),
                position: l.position_of("cell.width"),
                message: format!(
                    "{} has the x period {}, the scenario {}: give `--set cell.width={}`",
                    st.origin, st.width, l.scenario.cell.width, st.width
                ),
            });
        }
        let sim = Simulation::from_state(
            &l,
            &st,
            &SimOptions {
                threads,
                out_dir: Some(out.clone()),
                registry,
            },
        )?;
        eprintln!(
            "grains: starting from {} ({} disks{})",
            st.origin,
            st.grains.len(),
            if st.skip_compression {
                ", no compression"
            } else {
                ", compressed to P_w first"
            }
        );
        return Ok((l, out, sim));
    }
    let mut sim = Simulation::new(
        &l,
        &SimOptions {
            threads,
            out_dir: Some(out.clone()),
            registry,
        },
    )?;
    sim.use_packing_cache(crate::cache::dir_for(no_cache));
    if let Some(k) = crate::cache::key(&l) {
        match sim.packing_cache() {
            Some(d) => {
                let e = crate::cache::entry_path(d, &k);
                eprintln!(
                    "grains: packing {} ({})",
                    k.hex,
                    match crate::cache::lookup(&e, &k) {
                        Some((n, true)) =>
                            format!("in the cache: {}, {n} compression steps saved", e.display()),
                        _ => format!("not in the cache {}: compressing", d.display()),
                    }
                );
            }
            None => eprintln!("grains: packing {} (packing cache off: compressing)", k.hex),
        }
    }
    Ok((l, out, sim))
}

/// What a finished (or stopped) run tells on the terminal, and its exit:
/// the watchdog's stop and a signal's interruption are errors.
fn report_run(
    meta: &crate::sim::Meta,
    out: &std::path::Path,
    signals: &crate::signals::StopSignals,
) -> Result<(), GrainsError> {
    if let Some(p) = &meta.packing {
        eprintln!("grains: {}", p.describe());
    }
    if let Some(d) = &meta.failure {
        eprintln!(
            "grains: stopped by the watchdog at step {}: {} (outputs kept in {})",
            d.step,
            d.message,
            out.display()
        );
        return Err(GrainsError::Halted {
            message: d.message.clone(),
        });
    }
    eprintln!("{}", meta.summary_line(out));
    if let Some(c) = &meta.thread_probe {
        let (probes, on) = meta.thread_probes;
        eprintln!(
            "grains: threads chosen by {probes} probe(s): {} steps on 1 thread, {} on {}; \
             the last probe took {:.0} µs per step on 1 thread, {:.0} µs on {} \
             (meta.json: thread_probe)",
            on[0],
            on[1],
            c.cores,
            1e-3 * c.ns_per_step_one,
            1e-3 * c.ns_per_step_all,
            c.cores
        );
    }
    if let Some(st) = &meta.steady {
        if st.steady {
            eprintln!(
                "grains: steady after a warm-up of strain {:.3} ({} decisions, MSER)",
                st.strain, st.windows
            );
        } else {
            let drifting: Vec<&str> = st
                .last
                .iter()
                .filter(|c| !c.stationary)
                .map(|c| c.name.as_str())
                .collect();
            eprintln!(
                "grains: NOT steady: warm-up reached its cap, strain {:.3}, with {} still \
                 drifting; measured anyway (meta.json: steady)",
                st.strain,
                if drifting.is_empty() {
                    "no quantity".to_string()
                } else {
                    drifting.join(", ")
                }
            );
        }
    }
    if let Some(m) = meta.walls.as_ref().and_then(|w| w.measure) {
        eprintln!(
            "grains: walls while measuring: sigma bottom {:.4}, top {:.4}; unloaded {:.2} % and {:.2} % of steps",
            m.bottom.sigma_mean,
            m.top.sigma_mean,
            100.0 * m.bottom.unloaded_fraction,
            100.0 * m.top.unloaded_fraction
        );
    }
    if meta.status == "interrupted" {
        let how = format!(
            "checkpoint written; continue with `grains run --resume {}`",
            out.display()
        );
        if let Some(signal) = signals.caught() {
            return Err(GrainsError::Interrupted {
                signal,
                message: how,
            });
        }
        eprintln!("grains: {how}");
    }
    Ok(())
}

/// `grains bench`: one timing, or the scaling measurement with its table,
/// plot and JSON.
fn bench(a: BenchArgs, registry: PluginRegistry) -> Result<(), GrainsError> {
    let BenchArgs {
        scenario,
        steps,
        threads,
        warmup,
        width_factor,
        scale,
        factors,
        scale_threads,
        min_steps,
        plot,
        json,
        no_profile,
        no_cache,
    } = a;
    let l = load(&scenario)?;
    let opts = crate::bench::BenchOptions {
        steps,
        warmup,
        threads,
        width_factor: width_factor.max(1),
        profile: !no_profile,
        registry,
        packing_cache: crate::cache::dir_for(no_cache),
        ..Default::default()
    };
    if scale {
        let points = crate::bench::run_scale(&l, &factors, &scale_threads, &opts, min_steps)?;
        crate::bench::print_scale_table(&points);
        if let Some(p) = &plot {
            crate::bench::plot_scale(&points, p)?;
            println!("plot written to {}", p.display());
        }
        if let Some(p) = &json {
            crate::output::write_json(p, &points)?;
        }
    } else {
        let r = crate::bench::run_bench(&l, &opts)?;
        r.print();
        if let Some(p) = &json {
            crate::output::write_json(p, &r)?;
        }
    }
    Ok(())
}

/// The terminal's view of a run: one line per phase as it really is —
/// the compression with its convergence measure (the gap's relative change
/// per time unit against the tolerance, the wall stress against P_w: no
/// ETA to its step cap), the warm-up with its strain, the stationarity
/// test's decisions and its cap, the measurement with a real ETA. A bar
/// on a terminal, a plain line every few seconds otherwise (on stderr):
/// `grains run`'s and the Python package's progress display.
pub struct Reporter {
    bar: Option<indicatif::ProgressBar>,
    phase: Option<crate::clock::Phase>,
    last_line: Instant,
    started: Instant,
    last_prep: Option<crate::sim::PrepProgress>,
    tty: bool,
}

impl Reporter {
    /// A reporter with no phase started yet.
    #[allow(clippy::new_without_default)]
    pub fn new() -> Self {
        Self {
            bar: None,
            phase: None,
            last_line: Instant::now(),
            started: Instant::now(),
            last_prep: None,
            tty: std::io::stderr().is_terminal(),
        }
    }

    /// The phase's message (everything but the measurement's bar).
    fn message(&self, p: &Progress) -> String {
        use crate::clock::Phase;
        match p.phase {
            Phase::Prepare => match self.last_prep {
                Some(c) if c.gap_change.is_finite() => format!(
                    "step {}: gap change {:.2e} per time unit (converged below {:.0e}), wall stress {:.3} P_w{}",
                    p.done,
                    c.gap_change,
                    c.tolerance,
                    c.sigma_ratio,
                    if c.piston { ", pistons closing in" } else { "" }
                ),
                _ => format!("step {}: walls closing in", p.done),
            },
            Phase::Warmup => match p.steady {
                Some(s) => format!(
                    "strain {:.3} of at least {:.2}, at most {:.1}: {} steady tests every {:.2}{}",
                    p.strain,
                    s.min_strain,
                    s.cap_strain,
                    s.windows,
                    s.window_strain,
                    if s.windows > 0 {
                        format!(
                            ", last: {}/{} quantities stationary",
                            s.stationary, s.tested
                        )
                    } else {
                        String::new()
                    }
                ),
                None => format!("strain {:.3}", p.strain),
            },
            _ => format!("strain {:.3}", p.strain),
        }
    }

    /// Show the run's progress `p` (the callback of [`Simulation::run`]).
    pub fn update(&mut self, p: Progress) {
        use crate::clock::Phase;
        if let Some(c) = p.prepare {
            self.last_prep = Some(c);
        }
        if self.phase != Some(p.phase) {
            if let Some(b) = self.bar.take() {
                b.finish();
            }
            self.phase = Some(p.phase);
            self.started = Instant::now();
            if self.tty {
                // only the measurement has a known length: a bar with an ETA;
                // the compression and a steady-state warm-up end on a test
                let b = if p.phase == Phase::Measure
                    || (p.phase == Phase::Warmup && p.steady.is_none())
                {
                    let b = indicatif::ProgressBar::new(p.total);
                    b.set_style(
                        indicatif::ProgressStyle::with_template(
                            "{prefix:>8} [{bar:30}] {pos}/{len} steps {msg} eta {eta}",
                        )
                        .unwrap()
                        .progress_chars("=> "),
                    );
                    b
                } else {
                    let b = indicatif::ProgressBar::new_spinner();
                    b.set_style(
                        indicatif::ProgressStyle::with_template(
                            "{prefix:>8} {spinner} {elapsed} {msg}",
                        )
                        .unwrap(),
                    );
                    b
                };
                b.set_prefix(p.phase.name());
                self.bar = Some(b);
            } else {
                eprintln!(
                    "[{}] started{}",
                    p.phase.name(),
                    match p.phase {
                        Phase::Prepare =>
                            format!(" (until the gap is steady; at most {} steps)", p.total),
                        Phase::Warmup if p.steady.is_some() =>
                            " (until the flow is steady, or its strain cap)".to_string(),
                        _ => format!(" ({} steps)", p.total),
                    }
                );
            }
        }
        let msg = self.message(&p);
        if let Some(b) = &self.bar {
            b.set_position(p.done);
            b.set_message(msg);
        } else if self.last_line.elapsed().as_secs_f64() > 5.0 {
            self.last_line = Instant::now();
            let eta = if p.phase == Phase::Measure && p.done > 0 {
                let t = self.started.elapsed().as_secs_f64();
                format!(
                    ", {}/{} steps, eta {:.0} s",
                    p.done,
                    p.total,
                    t * (p.total - p.done.min(p.total)) as f64 / p.done as f64
                )
            } else {
                String::new()
            };
            eprintln!("[{}] {msg}{eta}", p.phase.name());
        }
    }

    /// Close the bar of the last phase.
    pub fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish();
        }
    }
}
