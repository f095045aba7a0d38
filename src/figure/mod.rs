//! `grains figure NAME [--quick] [--out DIR] [--jobs N] [--calibration DIR]`:
//! one command per figure of Bouzid et al. (2015) that runs what the figure
//! needs and draws it — a PNG and the CSV of what is drawn — with the
//! non-local theory over the data and no adjustable parameter.
//!
//! Each figure's runs are a point set `scenarios/figures/NAME.ron` (see
//! [`plan`]); they run through `grains sweep` ([`crate::sweep`]) into
//! `OUT/NAME/runs/RUN/` (normal run folders, with the sweep's
//! `results.csv`) and are reused when already complete for the same scenario. `--quick` applies the
//! point set's reduction (small cells, short strains) and defaults the
//! output tree to `runs/figures-quick` instead of `runs/figures`.
//!
//! Calibration: μ_c (and the μ(I) law) come from `OUT/calibration/
//! calibration_numbers.csv`, ν (and the calibrated χ) from
//! `OUT/ell/ell_numbers.csv`. A figure that needs them and does not find
//! them in its output tree makes those figures first, in the same tree;
//! with `--calibration DIR` they are read from the tree `DIR` instead
//! (an error if missing there). `fig1`, `ell`, `fig2` and `fig3` need μ_c;
//! `fig2` and `fig3` also need ν; `calibration` and `fig4` need nothing;
//! `rod` uses μ_c and ν when the tree has them (its theory line) and is
//! made without them otherwise.
//!
//! Seeds: a point set with `seeds: n` runs every point n times; the figure
//! is analysed per seed ([`per_seed`]) and `NAME_numbers.csv` holds, for
//! each number, the mean over seeds with the standard error from the
//! scatter between seeds, and `NAME_block_err` the mean of the seeds' own
//! (block-averaging) errors.

pub mod calibration;
pub mod data;
pub mod dry_run;
pub mod ell;
pub mod fig1;
pub mod fig2;
pub mod fig3;
pub mod fig4;
pub mod plan;
pub mod rod;
pub mod runner;

use crate::error::GrainsError;
use crate::theory::{LocalRheology, NonLocal};
use data::Numbers;
use plan::Plan;
use runner::RunOutcome;
use std::path::{Path, PathBuf};

/// The figures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FigureName {
    /// δZ(z), frictionless and frictional, two Y_b, with A cosh(z/ξ) fits.
    Fig1,
    /// ℓ(Y_b) with the |1 − Y_b|^(−1/2) fit: ν and the calibration of χ.
    Ell,
    /// The micro-rheometer cell: Y(z), u(z), γ̇(z) with the 1D solver.
    Fig2,
    /// γ̇_m against Y_m: linearity in γ̇_b, collapse with γ̇_B for several H_b.
    Fig3,
    /// Γ̇ space-time diagrams, PDFs of ⟨Γ̇⟩ and δΓ̇, hard and soft grains.
    Fig4,
    /// Simple-shear calibration of μ(I), φ(I), Z(I), frictional and frictionless.
    Calibration,
    /// The rod micro-rheometer: creep velocity against F/F_c at three wall speeds.
    Rod,
}

impl FigureName {
    /// The name used for files and folders.
    pub fn name(self) -> &'static str {
        match self {
            FigureName::Fig1 => "fig1",
            FigureName::Ell => "ell",
            FigureName::Fig2 => "fig2",
            FigureName::Fig3 => "fig3",
            FigureName::Fig4 => "fig4",
            FigureName::Calibration => "calibration",
            FigureName::Rod => "rod",
        }
    }
}

/// What `grains figure` makes: one figure, or all of them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FigureChoice {
    /// δZ(z), frictionless and frictional, two Y_b, with A cosh(z/ξ) fits.
    Fig1,
    /// ℓ(Y_b) with the |1 − Y_b|^(−1/2) fit: ν and the calibration of χ.
    Ell,
    /// The micro-rheometer cell: Y(z), u(z), γ̇(z) with the 1D solver.
    Fig2,
    /// γ̇_m against Y_m: linearity in γ̇_b, collapse with γ̇_B for several H_b.
    Fig3,
    /// Γ̇ space-time diagrams, PDFs of ⟨Γ̇⟩ and δΓ̇, hard and soft grains.
    Fig4,
    /// Simple-shear calibration of μ(I), φ(I), Z(I), frictional and frictionless.
    Calibration,
    /// The rod micro-rheometer: creep velocity against F/F_c at three wall speeds.
    Rod,
    /// Every figure, dependencies first: calibration, ell, fig1, fig2, fig3, fig4, rod.
    All,
}

impl FigureChoice {
    /// The figures, in the order they are made.
    pub fn figures(self) -> Vec<FigureName> {
        use FigureName::*;
        match self {
            FigureChoice::All => vec![Calibration, Ell, Fig1, Fig2, Fig3, Fig4, Rod],
            FigureChoice::Fig1 => vec![Fig1],
            FigureChoice::Ell => vec![Ell],
            FigureChoice::Fig2 => vec![Fig2],
            FigureChoice::Fig3 => vec![Fig3],
            FigureChoice::Fig4 => vec![Fig4],
            FigureChoice::Calibration => vec![Calibration],
            FigureChoice::Rod => vec![Rod],
        }
    }
}

/// The figures a figure needs made first (for μ_c, and ν), in order.
pub fn dependencies(name: FigureName) -> Vec<(FigureName, &'static str)> {
    use FigureName::*;
    match name {
        Fig1 | Ell => vec![(Calibration, "mu_c_frictional")],
        Fig2 | Fig3 => vec![(Calibration, "mu_c_frictional"), (Ell, "nu_used")],
        // the rod figure draws its theory line only when the tree has these
        Fig4 | Calibration | Rod => vec![],
    }
}

/// The command line of `grains figure`.
#[derive(clap::Args, Debug, Clone)]
pub struct FigureArgs {
    /// Which figure (`all`: every one, dependencies first).
    #[arg(value_enum)]
    pub name: FigureChoice,
    /// Reduced runs (small cells, short strains): a minute or two per figure on one core.
    #[arg(long)]
    pub quick: bool,
    /// Output tree (default runs/figures, or runs/figures-quick with --quick).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Runs at a time (one thread each).
    #[arg(long, default_value_t = 1)]
    pub jobs: usize,
    /// Read μ_c and ν from this output tree (its calibration/ and ell/) instead of making them.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Folder of the point sets (default: ./scenarios/figures when it
    /// exists, else the copies built into the binary).
    #[arg(long)]
    pub plans: Option<PathBuf>,
    /// Print every run that will run (the calibration and ell runs a figure
    /// triggers included) and the estimated CPU time, without running anything.
    #[arg(long)]
    pub dry_run: bool,
    /// Neither read nor write the packing cache.
    #[arg(long)]
    pub no_cache: bool,
    /// Run and analyse only the first N seeds of every point whose point set
    /// has more (a staged run: `--seeds 1`, later `--seeds 2` adds the
    /// second seed and reuses the first's completed runs).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=1000))]
    pub seeds: Option<u16>,
}

/// How to make a figure.
pub struct FigureOptions {
    /// Output tree.
    pub out: PathBuf,
    /// Reduced runs.
    pub quick: bool,
    /// Runs at a time.
    pub jobs: usize,
    /// Calibration tree to read from (None: the output tree, made if missing).
    pub calibration: Option<PathBuf>,
    /// Folder of the point sets (a `<built-in>/…` path names the copies
    /// built into the binary, see [`plan::builtin_plans`]).
    pub plans: PathBuf,
    /// Progress messages.
    pub log: std::sync::Arc<dyn Fn(&str) + Send + Sync>,
    /// The packing cache's folder (`None`: no cache), see [`crate::cache`].
    pub packing_cache: Option<PathBuf>,
    /// Set to stop: the runs in progress write their checkpoint and end
    /// `interrupted`, no new run starts (`None`: run to the end).
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    /// Only the first N seeds of every point (`None`: all the point set's).
    pub max_seeds: Option<usize>,
}

/// The point sets' folder: `plans` when given, else `./scenarios/figures`
/// when it exists, else the built-in copies.
pub fn resolve_plans(plans: Option<&Path>) -> PathBuf {
    match plans {
        Some(p) => p.to_path_buf(),
        None if Path::new("scenarios/figures").is_dir() => PathBuf::from("scenarios/figures"),
        None => plan::builtin_plans(),
    }
}

impl FigureOptions {
    /// Options from the command line.
    pub fn from_args(a: &FigureArgs) -> Self {
        FigureOptions {
            out: a.out.clone().unwrap_or_else(|| {
                PathBuf::from(if a.quick {
                    "runs/figures-quick"
                } else {
                    "runs/figures"
                })
            }),
            quick: a.quick,
            jobs: a.jobs.max(1),
            calibration: a.calibration.clone(),
            plans: resolve_plans(a.plans.as_deref()),
            log: std::sync::Arc::new(|m| eprintln!("grains figure: {m}")),
            packing_cache: crate::cache::dir_for(a.no_cache),
            stop: None,
            max_seeds: a.seeds.map(usize::from),
        }
    }
}

/// What a figure produced.
#[derive(Debug, Clone)]
pub struct FigureOutput {
    /// The figure's folder.
    pub dir: PathBuf,
    /// The PNG.
    pub png: PathBuf,
    /// The CSV files of what is drawn.
    pub csv: Vec<PathBuf>,
    /// The numbers (also in `NAME_numbers.csv`).
    pub numbers: Numbers,
    /// The runs.
    pub runs: Vec<RunOutcome>,
}

impl FigureOutput {
    /// The end of every figure: draw `panels` into `dir/NAME.png` (`ncols`
    /// per row, `size` in pixels) beside its CSVs, already written.
    pub(crate) fn finish(
        dir: PathBuf,
        name: FigureName,
        panels: &[crate::plot::PanelKind],
        (ncols, size): (usize, (u32, u32)),
        csv: Vec<PathBuf>,
        numbers: Numbers,
        runs: Vec<RunOutcome>,
    ) -> Result<Self, GrainsError> {
        let png = dir.join(format!("{}.png", name.name()));
        crate::plot::draw(&png, panels, ncols, size)?;
        Ok(Self {
            dir,
            png,
            csv,
            numbers,
            runs,
        })
    }
}

/// The calibrated constants a figure draws its theory with.
#[derive(Debug, Clone, Copy)]
pub struct Calibration {
    /// μ_c of frictional grains.
    pub mu_c_frictional: f64,
    /// μ_c of frictionless grains.
    pub mu_c_frictionless: f64,
    /// The μ(I) law of frictional grains.
    pub law_frictional: LocalRheology,
}

impl Calibration {
    /// μ_c for grains of Coulomb coefficient μ_p.
    pub fn mu_c(&self, mu_p: f64) -> f64 {
        if mu_p > 0.0 {
            self.mu_c_frictional
        } else {
            self.mu_c_frictionless
        }
    }
}

pub(crate) fn figure_dir(opts: &FigureOptions, name: FigureName) -> PathBuf {
    opts.out.join(name.name())
}

fn numbers_path(tree: &Path, name: FigureName) -> PathBuf {
    tree.join(name.name())
        .join(format!("{}_numbers.csv", name.name()))
}

/// The planned runs of a figure's point set (in `--quick` mode or not).
pub fn planned_runs(
    opts: &FigureOptions,
    name: FigureName,
) -> Result<Vec<plan::PlannedRun>, GrainsError> {
    let path = opts.plans.join(format!("{}.ron", name.name()));
    let (p, src) = Plan::load(&path)?;
    if p.figure != name.name() {
        return Err(GrainsError::Invalid {
            origin: path.display().to_string(),
            field: "figure".into(),
            position: crate::scenario::locate_field(&src, "figure"),
            message: format!("is `{}`, expected `{}`", p.figure, name.name()),
        });
    }
    Ok(first_seeds(p.planned(&path, &src, opts.quick)?, opts))
}

/// The planned runs of the first `opts.max_seeds` seeds (all without it).
fn first_seeds(mut runs: Vec<plan::PlannedRun>, opts: &FigureOptions) -> Vec<plan::PlannedRun> {
    if let Some(n) = opts.max_seeds {
        runs.retain(|r| r.seed_index < n);
    }
    runs
}

/// Whether a figure's numbers hold `key` in the tree a figure reads its
/// calibration from: `Ok(path)` when there, `Err(path)` when not.
pub fn dependency_numbers(
    opts: &FigureOptions,
    dep: FigureName,
    key: &str,
) -> Result<PathBuf, PathBuf> {
    let tree = opts.calibration.clone().unwrap_or_else(|| opts.out.clone());
    let path = numbers_path(&tree, dep);
    match Numbers::read(&path).ok().filter(|n| n.get(key).is_some()) {
        Some(_) => Ok(path),
        None => Err(path),
    }
}

/// The folder of a figure's runs in the output tree.
pub fn runs_dir(opts: &FigureOptions, name: FigureName) -> PathBuf {
    figure_dir(opts, name).join("runs")
}

/// Load the point set of a figure and run it (or reuse its runs).
pub(crate) fn run_plan(
    opts: &FigureOptions,
    name: FigureName,
) -> Result<(Vec<plan::PlannedRun>, Vec<RunOutcome>), GrainsError> {
    let path = opts.plans.join(format!("{}.ron", name.name()));
    let (p, src) = Plan::load(&path)?;
    if p.figure != name.name() {
        return Err(GrainsError::Invalid {
            origin: path.display().to_string(),
            field: "figure".into(),
            position: crate::scenario::locate_field(&src, "figure"),
            message: format!("is `{}`, expected `{}`", p.figure, name.name()),
        });
    }
    let runs = first_seeds(p.planned(&path, &src, opts.quick)?, opts);
    let root = figure_dir(opts, name).join("runs");
    let out = runner::run_all(
        name.name(),
        &runs,
        &root,
        opts.jobs,
        opts.log.clone(),
        opts.packing_cache.clone(),
        opts.stop.clone(),
    )?;
    Ok((runs, out))
}

/// Run a figure's point set and analyse it once per seed: `build(dir,
/// runs, outcomes)` gets the runs of one seed index (in plan order) and
/// draws into `dir` — the figure's folder for seed 0, `seed_K/` inside it
/// for seed K. The output is seed 0's drawing with the numbers of every
/// seed combined ([`Numbers::combine_seeds`]: mean, seed scatter,
/// `NAME_block_err`) and every run.
pub(crate) fn per_seed<F>(
    opts: &FigureOptions,
    name: FigureName,
    mut build: F,
) -> Result<FigureOutput, GrainsError>
where
    F: FnMut(PathBuf, &[plan::PlannedRun], Vec<RunOutcome>) -> Result<FigureOutput, GrainsError>,
{
    let (runs, outcomes) = run_plan(opts, name)?;
    let dir = figure_dir(opts, name);
    let seeds = runs.iter().map(|r| r.seed_index + 1).max().unwrap_or(1);
    let mut outs: Vec<FigureOutput> = Vec::new();
    for k in 0..seeds {
        let (r, o): (Vec<_>, Vec<_>) = runs
            .iter()
            .zip(&outcomes)
            .filter(|(r, _)| r.seed_index == k)
            .map(|(r, o)| (r.clone(), o.clone()))
            .unzip();
        let d = if k == 0 {
            dir.clone()
        } else {
            dir.join(format!("seed_{k}"))
        };
        std::fs::create_dir_all(&d).map_err(|e| GrainsError::Io {
            message: format!("cannot create the figure folder: {e}"),
            path: d.display().to_string(),
        })?;
        outs.push(build(d, &r, o)?);
    }
    let per: Vec<Numbers> = outs.iter().map(|o| o.numbers.clone()).collect();
    let mut numbers = Numbers::combine_seeds(&per);
    numbers.put(
        "seeds",
        seeds as f64,
        0.0,
        "independent runs of every point",
    );
    let first = outs.swap_remove(0);
    Ok(FigureOutput {
        numbers,
        runs: outcomes,
        ..first
    })
}

fn need(opts: &FigureOptions, dep: FigureName, key: &str) -> Result<Numbers, GrainsError> {
    let (tree, may_make) = match &opts.calibration {
        Some(t) => (t.clone(), false),
        None => (opts.out.clone(), true),
    };
    let path = numbers_path(&tree, dep);
    let fresh = Numbers::read(&path).ok().filter(|n| n.get(key).is_some());
    match fresh {
        Some(n) => Ok(n),
        None if may_make => {
            (opts.log)(&format!(
                "no {} in {}: making the `{}` figure first",
                key,
                path.display(),
                dep.name()
            ));
            Ok(make(dep, opts)?.numbers)
        }
        None => Err(GrainsError::Invalid {
            origin: "command line".into(),
            field: "--calibration".into(),
            position: Default::default(),
            message: format!(
                "{} has no `{key}` (make the `{}` figure into that tree first)",
                path.display(),
                dep.name()
            ),
        }),
    }
}

/// The μ(I) calibration (made in the output tree if missing).
pub fn calibration_for(opts: &FigureOptions) -> Result<Calibration, GrainsError> {
    let n = need(opts, FigureName::Calibration, "mu_c_frictional")?;
    let g = |k: &str| n.get(k).map(|v| v.v).unwrap_or(f64::NAN);
    Ok(Calibration {
        mu_c_frictional: g("mu_c_frictional"),
        mu_c_frictionless: g("mu_c_frictionless"),
        law_frictional: LocalRheology {
            mu_c: g("law_mu_c_frictional"),
            mu_2: g("law_mu_2_frictional"),
            i0: g("law_I_0_frictional"),
        },
    })
}

/// The calibrated non-local correction χ (from the `ell` figure).
pub fn chi_for(opts: &FigureOptions) -> Result<NonLocal, GrainsError> {
    let n = need(opts, FigureName::Ell, "nu_used")?;
    let g = |k: &str| n.get(k).map(|v| v.v).unwrap_or(f64::NAN);
    Ok(NonLocal {
        nu: g("nu_used"),
        nu2: g("nu2_used"),
    })
}

/// Make a figure.
pub fn make(name: FigureName, opts: &FigureOptions) -> Result<FigureOutput, GrainsError> {
    let dir = figure_dir(opts, name);
    std::fs::create_dir_all(&dir).map_err(|e| GrainsError::Io {
        message: format!("cannot create the figure folder: {e}"),
        path: dir.display().to_string(),
    })?;
    let out = match name {
        FigureName::Calibration => calibration::make(opts)?,
        FigureName::Fig1 => fig1::make(opts)?,
        FigureName::Ell => ell::make(opts)?,
        FigureName::Fig2 => fig2::make(opts)?,
        FigureName::Fig3 => fig3::make(opts)?,
        FigureName::Fig4 => fig4::make(opts)?,
        FigureName::Rod => rod::make(opts)?,
    };
    let cost: f64 = out.runs.iter().map(|r| r.wall_seconds).sum();
    let ps: f64 = out.runs.iter().map(|r| r.particle_steps).sum();
    let mut numbers = out.numbers.clone();
    numbers.put("runs", out.runs.len() as f64, 0.0, "runs in the figure");
    numbers.put(
        "run_wall_seconds",
        cost,
        0.0,
        "sum over the runs (one thread each)",
    );
    numbers.put(
        "particle_steps",
        ps,
        0.0,
        "mobile grains x steps, all phases",
    );
    numbers.write(
        &numbers_path(&opts.out, name),
        &format!(
            "grains figure {}{}: the figure's numbers (value, standard error)",
            name.name(),
            if opts.quick { " --quick" } else { "" }
        ),
    )?;
    (opts.log)(&format!("{} written to {}", name.name(), out.png.display()));
    Ok(FigureOutput { numbers, ..out })
}

/// Run `grains figure`.
pub fn command(a: FigureArgs) -> Result<(), GrainsError> {
    let mut opts = FigureOptions::from_args(&a);
    if opts.plans.starts_with(plan::BUILTIN_PREFIX) && !a.dry_run {
        (opts.log)(
            "no ./scenarios/figures here: using the point sets built into this binary (--plans DIR to use others)",
        );
    }
    if a.dry_run {
        let plan = dry_run::plan(&opts, &a.name.figures())?;
        let probe = dry_run::probe(&plan);
        print!("{}", dry_run::render(&opts, &plan, &probe));
        return Ok(());
    }
    // Ctrl-C, SIGTERM and SIGHUP: the runs in progress stop at their next
    // chunk with a checkpoint (status `interrupted`), no new run starts,
    // and the exit status is 128 + the signal
    let signals = crate::signals::StopSignals::install();
    opts.stop = Some(signals.stop.clone());
    let interrupted = |signal: i32| GrainsError::Interrupted {
        signal,
        message: format!(
            "the figure's unfinished runs are resumable: run `grains figure {}` again with the same options",
            format!("{:?}", a.name).to_lowercase()
        ),
    };
    for name in a.name.figures() {
        // with `all`, a figure made earlier as a dependency is made again
        // from its completed runs (nothing reruns), so every one is drawn
        let out = match make(name, &opts) {
            Ok(o) => o,
            Err(e) => return Err(signals.caught().map(interrupted).unwrap_or(e)),
        };
        if let Some(signal) = signals.caught() {
            return Err(interrupted(signal));
        }
        println!("{}", out.png.display());
        for (n, v, e, note) in &out.numbers.rows {
            println!("{n} = {v:.6e} ± {e:.2e}  {note}");
        }
    }
    Ok(())
}
