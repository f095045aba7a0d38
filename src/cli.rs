//! The command line: `run`, `check`, `sweep`, `study`, `theory` and `bench`. Plugin crates build their
//! own binary by calling [`main_with`] with their registry, so a new plugin
//! needs no edit of grains' sources.

use crate::error::GrainsError;
use crate::plugin::PluginRegistry;
use crate::scenario::LoadedScenario;
use crate::sim::{Progress, RunOverrides, SimOptions, Simulation};
use clap::{Parser, Subcommand};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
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
    Run {
        /// Scenario file (RON).
        scenario: Option<PathBuf>,
        /// Run folder (default: runs/<scenario name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (0 = auto: 1 below 20 000 disks, else all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Measured shear steps (replaces the scenario's `run.strain`).
        #[arg(long)]
        steps: Option<u64>,
        /// Measured shear strain (replaces `run.strain`).
        #[arg(long)]
        strain: Option<f64>,
        /// Continue the run in this folder from its checkpoint (with the
        /// scenario and plan it was started with, and its thread count
        /// unless --threads names another; a SCENARIO given too must be the
        /// same).
        #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["out", "steps", "strain"])]
        resume: Option<PathBuf>,
    },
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
    Bench {
        /// Scenario file (RON); the built-in default when omitted.
        scenario: Option<PathBuf>,
        /// Timed shear steps.
        #[arg(long, default_value_t = 20000)]
        steps: u64,
        /// Worker threads (0 = auto: 1 below 20 000 disks, else all cores).
        #[arg(long, default_value_t = 1)]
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
    },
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

fn dispatch(cli: Cli, registry: PluginRegistry) -> Result<(), GrainsError> {
    match cli.cmd {
        Cmd::Check { scenario } => {
            let l = load(&scenario)?;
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
            println!("\nplugins: {}", sim.plugins.join(", "));
            println!("scheduled systems, in order:");
            for s in &sim.systems {
                println!("  {:<12} {:<40} ({})", s.set, s.system, s.plugin);
            }
            Ok(())
        }
        Cmd::Run {
            scenario,
            out,
            threads,
            steps,
            strain,
            resume,
        } => {
            let (l, out, mut sim) = match resume {
                Some(dir) => {
                    let path = dir.join(crate::checkpoint::CHECKPOINT_FILE);
                    let ck = crate::checkpoint::Checkpoint::read(&path)?;
                    // the scenario given, or the checkpoint's own copy
                    let l = match &scenario {
                        Some(p) => LoadedScenario::from_file(p)?,
                        None => LoadedScenario::from_str(&ck.header.scenario, &ck.header.origin)?,
                    };
                    let opts = SimOptions {
                        threads,
                        out_dir: Some(dir.clone()),
                        registry,
                    };
                    let sim = Simulation::resume_from(&l, &ck, &opts).map_err(|e| match e {
                        crate::GrainsError::Checkpoint { path: p, message } if p.is_empty() => {
                            crate::GrainsError::Checkpoint {
                                path: path.display().to_string(),
                                message,
                            }
                        }
                        e => e,
                    })?;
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
                    (l, dir, sim)
                }
                None => {
                    let l = load(&scenario)?;
                    let out = out.unwrap_or_else(|| PathBuf::from("runs").join(&l.scenario.name));
                    let sim = Simulation::new(
                        &l,
                        &SimOptions {
                            threads,
                            out_dir: Some(out.clone()),
                            registry,
                        },
                    )?;
                    (l, out, sim)
                }
            };
            let stop = Arc::new(AtomicBool::new(false));
            {
                // Ctrl-C, SIGTERM and SIGHUP: stop at the next chunk, write
                // the checkpoint, finish the files, status `interrupted`
                let s = stop.clone();
                let _ = ctrlc::set_handler(move || s.store(true, Ordering::Relaxed));
            }
            eprintln!(
                "grains: {} ({} grains, dt = {:.3e}, {} threads) -> {}",
                l.origin,
                sim.store().n_free,
                l.derived.dt,
                sim.threads,
                out.display()
            );
            let mut reporter = Reporter::new();
            let meta = sim.run(Some(&out), RunOverrides { steps, strain }, stop, &mut |p| {
                reporter.update(p)
            })?;
            reporter.finish();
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
            eprintln!(
                "grains: {} after {} steps, strain {:.3}, {:.1} s, {:.3e} particle-steps/s; outputs in {}",
                meta.status,
                meta.steps,
                meta.strain,
                meta.wall_seconds,
                meta.particle_steps_per_second,
                out.display()
            );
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
            if let Some(m) = meta.walls.and_then(|w| w.measure) {
                eprintln!(
                    "grains: walls while measuring: sigma bottom {:.4}, top {:.4}; unloaded {:.2} % and {:.2} % of steps",
                    m.bottom.sigma_mean,
                    m.top.sigma_mean,
                    100.0 * m.bottom.unloaded_fraction,
                    100.0 * m.top.unloaded_fraction
                );
            }
            if meta.status == "interrupted" {
                eprintln!(
                    "grains: checkpoint written; continue with `grains run --resume {}`",
                    out.display()
                );
            }
            Ok(())
        }
        Cmd::Study { what } => crate::study::command(what, registry),
        Cmd::Sweep(args) => crate::sweep::command(args, registry),
        Cmd::Theory { what } => crate::theory::command::run(what),
        Cmd::Figure(a) => crate::figure::command(a),
        Cmd::Bench {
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
        } => {
            let l = load(&scenario)?;
            let opts = crate::bench::BenchOptions {
                steps,
                warmup,
                threads,
                width_factor: width_factor.max(1),
                profile: !no_profile,
                registry,
                ..Default::default()
            };
            let io = |e: std::io::Error, p: &PathBuf| GrainsError::Io {
                message: format!("cannot write: {e}"),
                path: p.display().to_string(),
            };
            if scale {
                let points =
                    crate::bench::run_scale(&l, &factors, &scale_threads, &opts, min_steps)?;
                crate::bench::print_scale_table(&points);
                if let Some(p) = &plot {
                    crate::bench::plot_scale(&points, p).map_err(|m| GrainsError::Io {
                        message: format!("cannot plot: {m}"),
                        path: p.display().to_string(),
                    })?;
                    println!("plot written to {}", p.display());
                }
                if let Some(p) = &json {
                    std::fs::write(p, serde_json::to_string_pretty(&points).unwrap())
                        .map_err(|e| io(e, p))?;
                }
            } else {
                let r = crate::bench::run_bench(&l, &opts)?;
                r.print();
                if let Some(p) = &json {
                    std::fs::write(p, serde_json::to_string_pretty(&r).unwrap())
                        .map_err(|e| io(e, p))?;
                }
            }
            Ok(())
        }
    }
}

/// A progress bar on a terminal, plain lines otherwise.
struct Reporter {
    bar: Option<indicatif::ProgressBar>,
    phase: Option<crate::clock::Phase>,
    last_line: Instant,
}

impl Reporter {
    fn new() -> Self {
        Self {
            bar: None,
            phase: None,
            last_line: Instant::now(),
        }
    }
    fn update(&mut self, p: Progress) {
        let tty = std::io::stderr().is_terminal();
        if self.phase != Some(p.phase) {
            if let Some(b) = self.bar.take() {
                b.finish();
            }
            self.phase = Some(p.phase);
            if tty {
                let b = indicatif::ProgressBar::new(p.total);
                b.set_style(
                    indicatif::ProgressStyle::with_template(
                        "{prefix:>8} [{bar:40}] {pos}/{len} steps {msg} eta {eta}",
                    )
                    .unwrap()
                    .progress_chars("=> "),
                );
                b.set_prefix(p.phase.name());
                self.bar = Some(b);
            } else {
                eprintln!("[{}] started ({} steps at most)", p.phase.name(), p.total);
            }
        }
        if let Some(b) = &self.bar {
            b.set_position(p.done);
            b.set_message(format!("strain {:.3}", p.strain));
        } else if self.last_line.elapsed().as_secs_f64() > 5.0 {
            self.last_line = Instant::now();
            eprintln!(
                "[{}] {}/{} steps, strain {:.3}",
                p.phase.name(),
                p.done,
                p.total,
                p.strain
            );
        }
    }
    fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish();
        }
    }
}
