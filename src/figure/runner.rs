//! A minimal runner for a figure's list of scenarios: each in its own run
//! folder, `jobs` at a time (plain threads), one thread each; a folder whose
//! `meta.json` says `completed` for the very same resolved scenario is
//! reused instead of re-run, so an interrupted figure resumes and the
//! calibration is shared by the figures of one output tree.
//!
//! This stands in for `grains sweep` (`src/sweep/`), which had not landed on
//! main when the figures were written; the two are meant to be unified.

use super::plan::PlannedRun;
use crate::error::GrainsError;
use crate::sim::{RunOverrides, SimOptions, Simulation};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// What one run cost and where its folder is.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// The run's name.
    pub name: String,
    /// Its folder.
    pub dir: PathBuf,
    /// Whether an earlier identical run was reused.
    pub reused: bool,
    /// Wall seconds of the run (as recorded in its meta.json when reused).
    pub wall_seconds: f64,
    /// Mobile grains × steps.
    pub particle_steps: f64,
}

/// Whether `dir` holds a completed run of exactly this scenario.
pub fn is_complete(dir: &Path, resolved: &str) -> bool {
    let same = std::fs::read_to_string(dir.join("scenario.ron")).is_ok_and(|s| s == resolved);
    let done = std::fs::read_to_string(dir.join("meta.json"))
        .ok()
        .and_then(|m| serde_json::from_str::<serde_json::Value>(&m).ok())
        .is_some_and(|v| v["status"] == "completed");
    same && done
}

fn meta_numbers(dir: &Path) -> (f64, f64) {
    let v = std::fs::read_to_string(dir.join("meta.json"))
        .ok()
        .and_then(|m| serde_json::from_str::<serde_json::Value>(&m).ok());
    match v {
        Some(v) => {
            let w = v["wall_seconds"].as_f64().unwrap_or(f64::NAN);
            let n = v["n_grains"].as_f64().unwrap_or(f64::NAN);
            let s = v["steps"].as_f64().unwrap_or(f64::NAN);
            (w, n * s)
        }
        None => (f64::NAN, f64::NAN),
    }
}

/// Run (or reuse) every planned run under `root/<name>`, `jobs` at a time.
/// A run the watchdog stops is an error naming it.
pub fn run_all(
    runs: &[PlannedRun],
    root: &Path,
    jobs: usize,
    log: &(dyn Fn(&str) + Sync),
) -> Result<Vec<RunOutcome>, GrainsError> {
    let one = |r: &PlannedRun| -> Result<RunOutcome, GrainsError> {
        let dir = root.join(&r.def.name);
        let resolved = r.loaded.resolved_ron();
        if is_complete(&dir, &resolved) {
            let (w, ps) = meta_numbers(&dir);
            log(&format!("reusing {}", dir.display()));
            return Ok(RunOutcome {
                name: r.def.name.clone(),
                dir,
                reused: true,
                wall_seconds: w,
                particle_steps: ps,
            });
        }
        log(&format!(
            "running {} ({} grains) -> {}",
            r.def.name,
            r.loaded.scenario.grains.count,
            dir.display()
        ));
        let t0 = Instant::now();
        let meta = {
            let mut sim = Simulation::new(
                &r.loaded,
                &SimOptions {
                    threads: 1,
                    out_dir: Some(dir.clone()),
                    registry: Default::default(),
                },
            )?;
            sim.run(
                Some(&dir),
                RunOverrides::default(),
                Arc::new(AtomicBool::new(false)),
                &mut |_| {},
            )?
            // the simulation drops here: the observables write their final files
        };
        if let Some(d) = &meta.failure {
            return Err(GrainsError::Halted {
                message: format!("run `{}` ({}): {}", r.def.name, dir.display(), d.message),
            });
        }
        log(&format!(
            "finished {} in {:.1} s",
            r.def.name,
            t0.elapsed().as_secs_f64()
        ));
        Ok(RunOutcome {
            name: r.def.name.clone(),
            dir,
            reused: false,
            wall_seconds: meta.wall_seconds,
            particle_steps: meta.n_grains as f64 * meta.steps as f64,
        })
    };
    // plain threads pulling from a shared index: each simulation has its own
    // one-thread pool, and nesting those under a rayon pool would interleave
    // runs on one worker instead of running them side by side
    let next = AtomicUsize::new(0);
    let slots: Vec<Mutex<Option<Result<RunOutcome, GrainsError>>>> =
        runs.iter().map(|_| Mutex::new(None)).collect();
    std::thread::scope(|s| {
        for _ in 0..jobs.clamp(1, runs.len().max(1)) {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= runs.len() {
                        break;
                    }
                    *slots[k].lock().unwrap() = Some(one(&runs[k]));
                }
            });
        }
    });
    slots
        .into_iter()
        .map(|m| m.into_inner().unwrap().expect("every run was taken"))
        .collect()
}
