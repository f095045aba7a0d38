//! Running a sweep's points in parallel (one thread each), skipping the
//! points already completed, resuming the interrupted ones from their
//! checkpoints, and writing the results table as points finish.

use super::table::{assemble, point_row, same_scenario};
use super::{Sweep, SweepPoint};
use crate::checkpoint::{CHECKPOINT_FILE, Checkpoint};
use crate::error::GrainsError;
use crate::plugin::PluginRegistry;
use crate::sim::{RunOverrides, SimOptions, Simulation};
use std::fmt;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// A receiver of progress events.
pub type EventSink = Arc<dyn Fn(&SweepEvent) + Send + Sync>;

/// How to run a sweep.
#[derive(Clone, Default)]
pub struct RunOptions {
    /// Runs at once, each single-threaded (0 = one per core).
    pub jobs: usize,
    /// Plugins the scenarios may name.
    pub registry: PluginRegistry,
    /// Set to stop: runs in progress end `interrupted`, no new run starts.
    pub stop: Option<Arc<AtomicBool>>,
    /// Receives every progress event; `None` prints them on stderr.
    pub on_event: Option<EventSink>,
    /// The packing cache's folder (`None`: every point compresses its own
    /// packing): points that share a packing compress it once (see
    /// [`crate::cache`]).
    pub packing_cache: Option<std::path::PathBuf>,
}

/// Progress of a sweep, one event per point start, finish or skip.
#[derive(Debug, Clone, PartialEq)]
pub enum SweepEvent {
    /// The point's folder already holds a completed run of the same scenario.
    Skipped {
        /// 1-based index of the point.
        index: usize,
        /// Points in the sweep.
        total: usize,
        /// The point's label.
        label: String,
    },
    /// The point's folder holds an interrupted (or killed) run of the same
    /// scenario with its checkpoint: the run goes on from there.
    Resumed {
        /// 1-based index of the point.
        index: usize,
        /// Points in the sweep.
        total: usize,
        /// The point's label.
        label: String,
        /// The step the checkpoint was written at.
        step: u64,
    },
    /// The point's checkpoint could not be used (another grains version, a
    /// damaged file, ...): the run starts over (a `Started` follows).
    Restarted {
        /// 1-based index of the point.
        index: usize,
        /// Points in the sweep.
        total: usize,
        /// The point's label.
        label: String,
        /// Why the checkpoint was refused.
        reason: String,
    },
    /// A run started from the beginning.
    Started {
        /// 1-based index of the point.
        index: usize,
        /// Points in the sweep.
        total: usize,
        /// The point's label.
        label: String,
    },
    /// A run ended.
    Finished {
        /// 1-based index of the point.
        index: usize,
        /// Points in the sweep.
        total: usize,
        /// The point's label.
        label: String,
        /// `completed`, `failed` (watchdog), `interrupted`, or `error`.
        status: String,
        /// Wall seconds of the run.
        seconds: f64,
        /// The watchdog's diagnostic or the error, if any.
        message: Option<String>,
    },
}

impl fmt::Display for SweepEvent {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SweepEvent::Skipped {
                index,
                total,
                label,
            } => write!(f, "[{index}/{total}] skip   {label} (completed earlier)"),
            SweepEvent::Resumed {
                index,
                total,
                label,
                step,
            } => write!(
                f,
                "[{index}/{total}] resume {label} from its checkpoint at step {step}"
            ),
            SweepEvent::Restarted {
                index,
                total,
                label,
                reason,
            } => write!(
                f,
                "[{index}/{total}] cannot resume {label} ({reason}): starting over"
            ),
            SweepEvent::Started {
                index,
                total,
                label,
            } => write!(f, "[{index}/{total}] start  {label}"),
            SweepEvent::Finished {
                index,
                total,
                label,
                status,
                seconds,
                message,
            } => {
                write!(
                    f,
                    "[{index}/{total}] finish {label}: {status} in {seconds:.1} s"
                )?;
                if let Some(m) = message {
                    write!(f, " ({m})")?;
                }
                Ok(())
            }
        }
    }
}

/// What a point's folder holds: `completed` (same scenario, completed),
/// `missing` (no run), `stale` (a run of another scenario), or the status of
/// an unfinished run (`running`, `interrupted`, `failed`).
pub fn point_state(dir: &Path, point: &SweepPoint) -> String {
    if !dir.join("meta.json").exists() {
        return "missing".into();
    }
    if !same_scenario(dir, point) {
        return "stale".into();
    }
    crate::output::read_meta(dir)
        .and_then(|m| m.get("status").and_then(|s| s.as_str()).map(String::from))
        .unwrap_or_else(|| "missing".into())
}

fn io(e: std::io::Error, p: &Path) -> GrainsError {
    GrainsError::Io {
        message: format!("cannot write: {e}"),
        path: p.display().to_string(),
    }
}

/// Make `dir` ready for a fresh run of `point`: the stale `meta.json` goes
/// first (so that a run killed from here on is never taken as completed),
/// then any checkpoint of an earlier run (so that the next sweep never
/// resumes it), then the point's resolved scenario is written as
/// `scenario.ron`.
pub(crate) fn prepare_folder(dir: &Path, point: &SweepPoint) -> Result<(), GrainsError> {
    std::fs::create_dir_all(dir).map_err(|e| io(e, dir))?;
    for f in ["meta.json", CHECKPOINT_FILE] {
        let f = dir.join(f);
        match std::fs::remove_file(&f) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(io(e, &f)),
        }
    }
    let p = dir.join("scenario.ron");
    crate::output::write_atomic(&p, &point.scenario.resolved_ron()).map_err(|e| io(e, &p))
}

/// Whether the point's folder holds a run of its scenario that stopped
/// before the end (`interrupted`, or `running`: killed) and a checkpoint.
pub(crate) fn resumable(dir: &Path, point: &SweepPoint) -> bool {
    matches!(point_state(dir, point).as_str(), "interrupted" | "running")
        && dir.join(CHECKPOINT_FILE).is_file()
}

/// How a point's run was opened.
enum Opened {
    /// From the beginning.
    Fresh,
    /// From its checkpoint, written at this step.
    Resumed(u64),
    /// From the beginning, the checkpoint refused for this reason.
    Restarted(String),
}

/// The point's simulation: resumed from its checkpoint when the folder
/// holds a resumable run (the checkpoint's header must match the point's
/// scenario, the grains version and one thread), else new in a fresh folder.
fn open_point(
    point: &SweepPoint,
    dir: &Path,
    registry: &PluginRegistry,
    cache: Option<&Path>,
) -> Result<(Simulation, Opened), GrainsError> {
    let (mut sim, how) = open_point_uncached(point, dir, registry)?;
    sim.use_packing_cache(cache.map(Path::to_path_buf));
    Ok((sim, how))
}

fn open_point_uncached(
    point: &SweepPoint,
    dir: &Path,
    registry: &PluginRegistry,
) -> Result<(Simulation, Opened), GrainsError> {
    let opts = SimOptions {
        threads: 1,
        out_dir: Some(dir.to_path_buf()),
        registry: registry.clone(),
    };
    let mut refused = None;
    if resumable(dir, point) {
        let path = dir.join(CHECKPOINT_FILE);
        let resumed = Checkpoint::read(&path).and_then(|ck| {
            Simulation::resume_from(&point.scenario, &ck, &opts).map(|s| (s, ck.header.step))
        });
        match resumed {
            Ok((sim, step)) => return Ok((sim, Opened::Resumed(step))),
            Err(e) => refused = Some(e.to_string()),
        }
    }
    prepare_folder(dir, point)?;
    let sim = Simulation::new(&point.scenario, &opts)?;
    Ok((sim, refused.map_or(Opened::Fresh, Opened::Restarted)))
}

/// Run every point of `sweep` not yet completed into `out_dir/<label>/`,
/// `jobs` at a time, and write `out_dir/results.csv` (rewritten as each
/// point finishes). A point that fails (watchdog, error) does not stop the
/// others; its status is in the table. Returns the table of every point.
pub fn run(
    sweep: &Sweep,
    out_dir: &Path,
    opts: &RunOptions,
) -> Result<super::ResultsTable, GrainsError> {
    std::fs::create_dir_all(out_dir).map_err(|e| io(e, out_dir))?;
    if let Some(src) = &sweep.source {
        let p = out_dir.join("sweep.ron");
        crate::output::write_atomic(&p, src).map_err(|e| io(e, &p))?;
    }
    let total = sweep.points.len();
    let emit = |e: SweepEvent| match &opts.on_event {
        Some(f) => f(&e),
        None => eprintln!("grains sweep {}: {e}", sweep.name),
    };
    let mut todo = Vec::new();
    for (i, p) in sweep.points.iter().enumerate() {
        if point_state(&out_dir.join(&p.label), p) == "completed" {
            emit(SweepEvent::Skipped {
                index: i + 1,
                total,
                label: p.label.clone(),
            });
        } else {
            todo.push(i);
        }
    }
    let jobs = if opts.jobs == 0 {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    } else {
        opts.jobs
    }
    .min(todo.len())
    .max(1);
    let stop = opts
        .stop
        .clone()
        .unwrap_or_else(|| Arc::new(AtomicBool::new(false)));
    let next = AtomicUsize::new(0);
    // every point's row, read once here and again only when its run ends
    let rows: Mutex<Vec<Vec<(String, String)>>> = Mutex::new(
        sweep
            .points
            .iter()
            .map(|p| point_row(p, &out_dir.join(&p.label), None))
            .collect(),
    );
    let results = out_dir.join("results.csv");
    let finish_row = |i: usize, error: Option<&str>| -> Result<(), GrainsError> {
        let p = &sweep.points[i];
        let row = point_row(p, &out_dir.join(&p.label), error);
        let mut rows = rows.lock().unwrap_or_else(|e| e.into_inner());
        rows[i] = row;
        assemble(sweep, &rows).write(&results)
    };
    let first_io: Mutex<Option<GrainsError>> = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| {
                loop {
                    if stop.load(Ordering::Relaxed) {
                        break;
                    }
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&i) = todo.get(k) else { break };
                    let p = &sweep.points[i];
                    let dir = out_dir.join(&p.label);
                    let t0 = Instant::now();
                    let started = || SweepEvent::Started {
                        index: i + 1,
                        total,
                        label: p.label.clone(),
                    };
                    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        let (mut sim, how) = match open_point(
                            p,
                            &dir,
                            &opts.registry,
                            opts.packing_cache.as_deref(),
                        ) {
                            Ok(x) => x,
                            Err(e) => {
                                emit(started());
                                return Err(e);
                            }
                        };
                        match how {
                            Opened::Fresh => emit(started()),
                            Opened::Resumed(step) => emit(SweepEvent::Resumed {
                                index: i + 1,
                                total,
                                label: p.label.clone(),
                                step,
                            }),
                            Opened::Restarted(reason) => {
                                emit(SweepEvent::Restarted {
                                    index: i + 1,
                                    total,
                                    label: p.label.clone(),
                                    reason,
                                });
                                emit(started());
                            }
                        }
                        let meta = sim.run(
                            Some(&dir),
                            RunOverrides::default(),
                            stop.clone(),
                            &mut |_| {},
                        )?;
                        Ok((meta.status, meta.failure.map(|d| d.message)))
                    }));
                    let (status, message) = match r {
                        Ok(Ok(x)) => x,
                        Ok(Err(e)) => ("error".to_string(), Some(e.to_string())),
                        Err(panic) => {
                            let m = panic
                                .downcast_ref::<String>()
                                .cloned()
                                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                                .unwrap_or_else(|| "panic".into());
                            ("error".to_string(), Some(format!("panicked: {m}")))
                        }
                    };
                    let error = message.clone().filter(|_| status == "error");
                    emit(SweepEvent::Finished {
                        index: i + 1,
                        total,
                        label: p.label.clone(),
                        status,
                        seconds: t0.elapsed().as_secs_f64(),
                        message,
                    });
                    if let Err(e) = finish_row(i, error.as_deref()) {
                        first_io
                            .lock()
                            .unwrap_or_else(|e| e.into_inner())
                            .get_or_insert(e);
                    }
                }
            });
        }
    });
    if let Some(e) = first_io.into_inner().unwrap_or_else(|e| e.into_inner()) {
        return Err(e);
    }
    let rows = rows.into_inner().unwrap_or_else(|e| e.into_inner());
    let table = assemble(sweep, &rows);
    table.write(&results)?;
    Ok(table)
}
