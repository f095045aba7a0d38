//! A figure's runs go through `grains sweep` ([`crate::sweep`]): the point
//! set becomes a programmatic [`Sweep`] (one point per run, labelled by the
//! run's folder name — the point's name, with `_sK` for seed K of several —, its overrides as the results table's leading columns), run
//! `jobs` at a time into `OUT/NAME/runs/RUN/` with the sweep's resume (a
//! folder holding a completed run of the same scenario is skipped) and its
//! `results.csv`. A point that does not complete is an error naming it.

use super::plan::PlannedRun;
use crate::error::GrainsError;
use crate::sweep::{RunOptions, Sweep, SweepEvent, SweepPoint};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// What one run cost and where its folder is.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    /// The run's folder name (see [`PlannedRun::folder`]).
    pub name: String,
    /// Its folder.
    pub dir: PathBuf,
    /// Wall seconds of the run (from its meta.json).
    pub wall_seconds: f64,
    /// Mobile grains × steps (all phases).
    pub particle_steps: f64,
}

/// The sweep of a figure's runs.
pub fn sweep_of(name: &str, runs: &[PlannedRun]) -> Result<Sweep, GrainsError> {
    let points = runs
        .iter()
        .map(|r| {
            let set = ron::to_string(&r.def.set).unwrap_or_default();
            SweepPoint::new(
                r.folder.clone(),
                vec![("set".to_string(), set)],
                r.loaded.clone(),
            )
        })
        .collect();
    Sweep::from_points(name, points)
}

/// Run (or reuse) every planned run under `root/<name>`, `jobs` at a time.
pub fn run_all(
    name: &str,
    runs: &[PlannedRun],
    root: &Path,
    jobs: usize,
    log: Arc<dyn Fn(&str) + Send + Sync>,
    packing_cache: Option<PathBuf>,
    stop: Option<Arc<std::sync::atomic::AtomicBool>>,
) -> Result<Vec<RunOutcome>, GrainsError> {
    let sweep = sweep_of(name, runs)?;
    let l = log.clone();
    let opts = RunOptions {
        jobs: jobs.max(1),
        on_event: Some(Arc::new(move |e: &SweepEvent| l(&e.to_string()))),
        packing_cache,
        stop,
        ..Default::default()
    };
    crate::sweep::run(&sweep, root, &opts)?;
    runs.iter()
        .map(|r| {
            let dir = root.join(&r.folder);
            let m = crate::output::read_meta(&dir);
            let status = m
                .as_ref()
                .and_then(|m| m["status"].as_str().map(String::from))
                .unwrap_or_else(|| "missing".into());
            if status != "completed" {
                let why = m
                    .as_ref()
                    .and_then(|m| m["failure"]["message"].as_str().map(String::from))
                    .unwrap_or_default();
                return Err(GrainsError::Halted {
                    message: format!(
                        "run `{}` ({}) ended `{status}` {why} (see {}/results.csv)",
                        r.folder,
                        dir.display(),
                        root.display()
                    ),
                });
            }
            let m = m.unwrap_or_default();
            let f = |k: &str| m[k].as_f64().unwrap_or(f64::NAN);
            Ok(RunOutcome {
                name: r.folder.clone(),
                dir,
                wall_seconds: f("wall_seconds"),
                particle_steps: f("n_grains") * f("steps"),
            })
        })
        .collect()
}
