//! Parameter sweeps: a base scenario plus lists of values for named fields,
//! combined as a cartesian product or zipped, run in parallel (or as a SLURM
//! job array) into one run folder per point, with a results table.
//!
//! A sweep file (RON, see `docs/sweeps.md`):
//!
//! ```ron
//! (
//!     name: "fig3_linearity",
//!     base: "fig2_micro_rheometer.ron",   // relative to the sweep file
//!     combine: Product,                    // or Zip
//!     vary: [
//!         ("forcing[1].amplitude", [0.1, 0.2, 0.3]),
//!         ("walls.speed", [0.25, 0.5]),
//!     ],
//!     set: [("run.strain", 2.0)],
//! )
//! ```
//!
//! A field is set by rendering the base with every default filled in,
//! splicing the value's RON text in place of the field's value and parsing
//! the result again, so that any field can be swept (defaulted, nested,
//! indexed, whole structs or lists) and each point is validated like a
//! scenario file; errors name the field and the sweep file's line:col.

mod runner;
pub mod slurm;
mod table;

pub use runner::{EventSink, RunOptions, SweepEvent, point_state, run};
pub use table::{META_COLUMNS, ResultsTable, WALL_TIME_COLUMNS, collect};

pub use crate::scenario::set_fields;

use crate::error::{GrainsError, Position};
use crate::scenario::fields::{self, SetError, set_field};
use crate::scenario::{LoadedScenario, ron_options};
use ron::value::RawValue;
use serde::Deserialize;
use std::path::Path;

/// How the lists of `vary` combine into points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
pub enum Combine {
    /// Every combination (the first field varies slowest).
    #[default]
    Product,
    /// The k-th values of every list together (all lists the same length).
    Zip,
}

/// The sweep file as written: values are kept as raw RON text, borrowed from
/// the file so that their positions are known.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile<'a> {
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    base: Option<String>,
    #[serde(default)]
    combine: Combine,
    #[serde(borrow, default)]
    vary: Vec<(&'a RawValue, &'a RawValue)>,
    #[serde(borrow, default)]
    set: Vec<(&'a RawValue, &'a RawValue)>,
}

/// One point of a sweep: its folder label, the values it sets and the
/// resulting scenario.
#[derive(Debug, Clone)]
pub struct SweepPoint {
    /// The point's folder name under the sweep folder (unique in the sweep).
    pub label: String,
    /// The swept fields and their values (RON text), in the order of `vary`;
    /// these are the leading columns of the results table.
    pub assignments: Vec<(String, String)>,
    /// The point's scenario, validated.
    pub scenario: LoadedScenario,
}

impl SweepPoint {
    /// A point from a scenario built by code; `assignments` only label the
    /// results table's columns.
    pub fn new(
        label: impl Into<String>,
        assignments: Vec<(String, String)>,
        scenario: LoadedScenario,
    ) -> Self {
        Self {
            label: label.into(),
            assignments,
            scenario,
        }
    }
}

/// A sweep: a name and its points.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// Name (the default sweep folder is `runs/<name>`).
    pub name: String,
    /// The points, in the order of the results table.
    pub points: Vec<SweepPoint>,
    /// Where it came from (the sweep file, or `<programmatic>`).
    pub origin: String,
    /// The sweep file's text, copied into the sweep folder as `sweep.ron`.
    pub source: Option<String>,
}

impl Sweep {
    /// A sweep of scenarios built by code, run by the same runner as a file.
    /// Labels must be unique, non-empty folder names (no `/`, not `.`/`..`).
    pub fn from_points(name: &str, points: Vec<SweepPoint>) -> Result<Self, GrainsError> {
        let origin = "<programmatic sweep>".to_string();
        let err = |field: String, message: String| GrainsError::Invalid {
            origin: origin.clone(),
            field,
            position: Position::default(),
            message,
        };
        if let Some(m) = bad_folder_name(name) {
            return Err(err("name".into(), m));
        }
        for (i, p) in points.iter().enumerate() {
            if let Some(m) = bad_folder_name(&p.label) {
                return Err(err(format!("points[{i}].label"), m));
            }
            if let Some(j) = points[..i].iter().position(|q| q.label == p.label) {
                return Err(err(
                    format!("points[{i}].label"),
                    format!("`{}` is also the label of point {j}", p.label),
                ));
            }
        }
        Ok(Self {
            name: name.to_string(),
            points,
            origin,
            source: None,
        })
    }

    /// The swept fields over all points, in order of first appearance.
    pub fn fields(&self) -> Vec<String> {
        let mut f: Vec<String> = Vec::new();
        for p in &self.points {
            for (k, _) in &p.assignments {
                if !f.contains(k) {
                    f.push(k.clone());
                }
            }
        }
        f
    }
}

/// Why `s` cannot be a folder name, if it cannot.
fn bad_folder_name(s: &str) -> Option<String> {
    if s.is_empty() {
        Some("must not be empty".into())
    } else if s == "." || s == ".." || s.contains('/') || s.contains('\\') || s.contains('\0') {
        Some(format!("`{s}` cannot be a folder name"))
    } else {
        None
    }
}

/// Read and expand a sweep file (the base path is relative to its folder).
pub fn load(path: &Path) -> Result<Sweep, GrainsError> {
    let origin = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| GrainsError::Io {
        message: format!("cannot read sweep file: {e}"),
        path: origin.clone(),
    })?;
    let src = crate::scenario::text_of(bytes, &origin)?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "sweep".into());
    from_str(&src, &origin, dir, &stem)
}

/// A value of the sweep file: its RON text and where it is.
struct Raw {
    text: String,
    position: Position,
}

fn position_in(src: &str, part: &str) -> Position {
    let (base, p) = (src.as_ptr() as usize, part.as_ptr() as usize);
    if p < base || p > base + src.len() {
        return Position::default();
    }
    let before = &src[..p - base];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    Position {
        line: Some(line),
        col: Some(col),
    }
}

fn raw(src: &str, r: &RawValue) -> Raw {
    let t = r.trim().get_ron();
    Raw {
        text: t.to_string(),
        position: position_in(src, t),
    }
}

/// One `(field, value(s))` entry of `vary` or `set`.
struct Entry {
    field: String,
    field_pos: Position,
    values: Vec<Raw>,
    list_pos: Position,
}

/// Characters kept in labels; others become `_`.
fn label_value(text: &str, index: usize) -> String {
    let mut out = String::new();
    for c in text.trim_matches('"').chars() {
        if c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '+') {
            out.push(c);
        } else if !out.ends_with('_') {
            out.push('_');
        }
    }
    let out = out.trim_matches('_').to_string();
    if out.is_empty() || out.len() > 24 {
        format!("v{index}")
    } else {
        out
    }
}

/// The short names of the swept fields in labels: the last field name, or
/// the whole path when two fields share it.
fn short_names(fields: &[String]) -> Vec<String> {
    let last = |f: &str| -> String {
        match fields::parse_path(f).ok().and_then(|s| {
            s.into_iter().rev().find_map(|x| match x {
                fields::Seg::Key(k) => Some(k),
                _ => None,
            })
        }) {
            Some(k) => k,
            None => f.to_string(),
        }
    };
    let lasts: Vec<String> = fields.iter().map(|f| last(f)).collect();
    fields
        .iter()
        .zip(&lasts)
        .map(|(f, l)| {
            if lasts.iter().filter(|x| *x == l).count() > 1 {
                f.replace('[', ".").replace(']', "")
            } else {
                l.clone()
            }
        })
        .collect()
}

/// Parse and expand sweep text; `base_dir` resolves `base`, `default_name`
/// names a sweep without `name`.
pub fn from_str(
    src: &str,
    origin: &str,
    base_dir: &Path,
    default_name: &str,
) -> Result<Sweep, GrainsError> {
    let file: SweepFile = ron_options()
        .from_str(src)
        .map_err(|e| GrainsError::from_ron(e, origin))?;
    let at = |field: &str| crate::scenario::locate_field(src, field);
    let invalid = |field: &str, position: Position, message: String| {
        invalid_at(origin, field, position, message)
    };
    let name = file
        .name
        .clone()
        .unwrap_or_else(|| default_name.to_string());
    if let Some(m) = bad_folder_name(&name) {
        return Err(invalid("name", at("name"), m));
    }
    let base = match &file.base {
        None => LoadedScenario::builtin_default(),
        Some(b) => {
            let p = base_dir.join(b);
            match LoadedScenario::from_file(&p) {
                Err(GrainsError::Io { message, path }) => {
                    return Err(invalid("base", at("base"), format!("{path}: {message}")));
                }
                r => r?,
            }
        }
    };

    let vary = entries(src, origin, &file.vary, "vary", true)?;
    let set = entries(src, origin, &file.set, "set", false)?;
    for s in &set {
        if let Some(v) = vary.iter().find(|v| v.field == s.field) {
            return Err(invalid(
                &s.field,
                v.field_pos,
                "is both in `set` and in `vary`".into(),
            ));
        }
    }
    let combos = combinations(origin, file.combine, &vary)?;
    let labels = point_labels(&vary, &combos);

    // every field written out (the walls' profile fields too), so that any
    // field can be set
    let base_text = crate::scenario::fields::render_every_field(&base.scenario);
    // `set` is common to every point: apply it once
    let mut common = base_text;
    for s in &set {
        let v = &s.values[0];
        common = set_field(&common, &s.field, &v.text).map_err(|e| {
            let pos = match e {
                SetError::Path(_) => s.field_pos,
                SetError::Type(_) => v.position,
            };
            invalid(&s.field, pos, e.message(&v.text))
        })?;
    }
    let ctx = PointContext {
        src,
        origin,
        name: &name,
        common: &common,
        vary: &vary,
        set: &set,
    };
    let mut points = Vec::with_capacity(combos.len());
    for (c, label) in combos.iter().zip(labels) {
        points.push(ctx.point(c, label)?);
    }
    Ok(Sweep {
        name,
        points,
        origin: origin.to_string(),
        source: Some(src.to_string()),
    })
}

/// A bad-input error of a sweep file `origin` on `field` at `position`.
fn invalid_at(origin: &str, field: &str, position: Position, message: String) -> GrainsError {
    GrainsError::Invalid {
        origin: origin.to_string(),
        field: field.to_string(),
        position,
        message,
    }
}

/// The `vary` (`lists`: each value a list) or `set` entries of a sweep
/// file, each field path checked and named once.
fn entries(
    src: &str,
    origin: &str,
    list: &[(&RawValue, &RawValue)],
    what: &str,
    lists: bool,
) -> Result<Vec<Entry>, GrainsError> {
    let invalid = |field: &str, position: Position, message: String| {
        invalid_at(origin, field, position, message)
    };
    let mut out: Vec<Entry> = Vec::new();
    for (i, (k, v)) in list.iter().enumerate() {
        let key = raw(src, k);
        let field: String = k.trim().into_rust().map_err(|_| {
            invalid(
                &format!("{what}[{i}]"),
                key.position,
                format!(
                    "expected a field path in quotes, e.g. (\"walls.speed\", ...), got `{}`",
                    key.text
                ),
            )
        })?;
        if let Err(m) = fields::parse_path(&field) {
            return Err(invalid(&field, key.position, m));
        }
        let list_raw = raw(src, v);
        let values = if lists {
            let items: Vec<&RawValue> = v.trim().into_rust().map_err(|_| {
                invalid(
                    &field,
                    list_raw.position,
                    format!(
                        "`vary` needs a list of values, e.g. [0.1, 0.2], got `{}`",
                        list_raw.text
                    ),
                )
            })?;
            if items.is_empty() {
                return Err(invalid(
                    &field,
                    list_raw.position,
                    "the list of values is empty".into(),
                ));
            }
            items.iter().map(|r| raw(src, r)).collect()
        } else {
            vec![raw(src, v)]
        };
        if out.iter().any(|e| e.field == field) {
            return Err(invalid(
                &field,
                key.position,
                format!("appears twice in `{what}`"),
            ));
        }
        out.push(Entry {
            field,
            field_pos: key.position,
            values,
            list_pos: list_raw.position,
        });
    }
    Ok(out)
}

/// The points of a sweep, as an index into each `vary` list.
fn combinations(
    origin: &str,
    combine: Combine,
    vary: &[Entry],
) -> Result<Vec<Vec<usize>>, GrainsError> {
    let invalid = |field: &str, position: Position, message: String| {
        invalid_at(origin, field, position, message)
    };
    Ok(match combine {
        Combine::Zip => {
            let n = vary.first().map_or(1, |e| e.values.len());
            if let Some(e) = vary.iter().find(|e| e.values.len() != n) {
                return Err(invalid(
                    &e.field,
                    e.list_pos,
                    format!(
                        "combine: Zip needs lists of the same length: `{}` has {n} values, `{}` has {}",
                        vary[0].field,
                        e.field,
                        e.values.len()
                    ),
                ));
            }
            (0..n).map(|k| vec![k; vary.len()]).collect()
        }
        Combine::Product => {
            let mut c: Vec<Vec<usize>> = vec![vec![]];
            for e in vary {
                c = c
                    .into_iter()
                    .flat_map(|p| {
                        (0..e.values.len()).map(move |k| {
                            let mut q = p.clone();
                            q.push(k);
                            q
                        })
                    })
                    .collect();
            }
            c
        }
    })
}

/// The points' labels (`field=value_…`, `base` without `vary`), made
/// unique by a suffix.
fn point_labels(vary: &[Entry], combos: &[Vec<usize>]) -> Vec<String> {
    let fields_: Vec<String> = vary.iter().map(|e| e.field.clone()).collect();
    let short = short_names(&fields_);
    let mut labels: Vec<String> = combos
        .iter()
        .map(|c| {
            if c.is_empty() {
                "base".to_string()
            } else {
                c.iter()
                    .enumerate()
                    .map(|(j, &k)| {
                        format!("{}={}", short[j], label_value(&vary[j].values[k].text, k))
                    })
                    .collect::<Vec<_>>()
                    .join("_")
            }
        })
        .collect();
    let repeated: Vec<bool> = labels
        .iter()
        .map(|l| labels.iter().filter(|m| *m == l).count() > 1)
        .collect();
    for (i, r) in repeated.iter().enumerate() {
        if *r {
            labels[i] = format!("{}-{i}", labels[i]);
        }
    }
    labels
}

/// What every point of a sweep is made from.
struct PointContext<'a> {
    src: &'a str,
    origin: &'a str,
    name: &'a str,
    common: &'a str,
    vary: &'a [Entry],
    set: &'a [Entry],
}

impl PointContext<'_> {
    /// The point of combination `c`: the common text with its `vary`
    /// values, loaded and validated; an error names the value that made
    /// the point invalid.
    fn point(&self, c: &[usize], label: String) -> Result<SweepPoint, GrainsError> {
        let (src, origin, name, common, vary, set) = (
            self.src,
            self.origin,
            self.name,
            self.common,
            self.vary,
            self.set,
        );
        let at = |field: &str| crate::scenario::locate_field(src, field);
        let invalid = |field: &str, position: Position, message: String| {
            invalid_at(origin, field, position, message)
        };
        // a RON string, escaped
        let point_name = ron::to_string(&format!("{name}_{label}")).expect("a string serialises");
        let mut text =
            if set.iter().any(|s| s.field == "name") || vary.iter().any(|v| v.field == "name") {
                common.to_string()
            } else {
                set_field(common, "name", &point_name).unwrap_or_else(|_| common.to_string())
            };
        let mut assignments = Vec::new();
        for (e, &k) in vary.iter().zip(c) {
            let v = &e.values[k];
            text = set_field(&text, &e.field, &v.text).map_err(|err| match err {
                // the same for every point: no label
                SetError::Path(_) => invalid(&e.field, e.field_pos, err.message(&v.text)),
                SetError::Type(_) => invalid(
                    &e.field,
                    v.position,
                    format!("point `{label}`: {}", err.message(&v.text)),
                ),
            })?;
            assignments.push((e.field.clone(), v.text.clone()));
        }
        let point_origin = format!("{origin} [{label}]");
        let scenario = LoadedScenario::from_str(&text, &point_origin).map_err(|err| {
            let (field, message) = match &err {
                GrainsError::Invalid { field, message, .. } => (field.clone(), message.clone()),
                other => (String::new(), other.to_string()),
            };
            // the entry that set this field (or a struct/list holding it)
            let covers = |f: &str| {
                field == f
                    || field.starts_with(&format!("{f}."))
                    || field.starts_with(&format!("{f}["))
            };
            let values: Vec<String> = assignments
                .iter()
                .map(|(f, v)| format!("{f} = {v}"))
                .collect();
            let what = format!("point `{label}` ({})", values.join(", "));
            if let Some((e, &k)) = vary.iter().zip(c).find(|(e, _)| covers(&e.field)) {
                invalid(&field, e.values[k].position, format!("{what}: {message}"))
            } else if let Some(s) = set.iter().find(|s| covers(&s.field)) {
                invalid(&field, s.values[0].position, format!("{what}: {message}"))
            } else {
                // a rule between fields: point at the point's first value
                let pos = vary
                    .first()
                    .zip(c.first())
                    .map(|(e, &k)| e.values[k].position)
                    .or(set.first().map(|s| s.values[0].position))
                    .unwrap_or_else(|| at("base"));
                let f = if field.is_empty() {
                    "vary".into()
                } else {
                    field.clone()
                };
                invalid(&f, pos, format!("{what}: {message}"))
            }
        })?;
        Ok(SweepPoint {
            label,
            assignments,
            scenario,
        })
    }
}

/// The `grains sweep` command (see [`crate::cli`]).
pub fn command(
    args: SweepArgs,
    registry: crate::plugin::PluginRegistry,
) -> Result<(), GrainsError> {
    let mut sweep = load(&args.sweep)?;
    if !args.set.is_empty() {
        for p in &mut sweep.points {
            let origin = format!("{} (--set)", p.scenario.origin);
            p.scenario = set_fields(&p.scenario, &args.set, &origin)?;
        }
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("runs").join(&sweep.name));
    if args.dry_run {
        for p in &sweep.points {
            let v: Vec<String> = p
                .assignments
                .iter()
                .map(|(f, v)| format!("{f} = {v}"))
                .collect();
            println!("{}/{}  {}", out.display(), p.label, v.join(", "));
        }
        println!("{} points", sweep.points.len());
        return Ok(());
    }
    if args.collect {
        std::fs::create_dir_all(&out).map_err(|e| GrainsError::Io {
            message: format!("cannot create the sweep folder: {e}"),
            path: out.display().to_string(),
        })?;
        let table = collect(&sweep, &out, &Default::default());
        let path = out.join("results.csv");
        table.write(&path)?;
        let bad: Vec<String> = (0..table.rows.len())
            .filter_map(|r| {
                let st = table.get(r, "status").unwrap_or("");
                (st != "completed").then(|| format!("{} ({st})", table.rows[r][0]))
            })
            .collect();
        eprintln!(
            "grains sweep: collected {} of {} points completed into {}",
            table.rows.len() - bad.len(),
            table.rows.len(),
            path.display()
        );
        if !bad.is_empty() {
            eprintln!("grains sweep: not completed: {}", bad.join(", "));
        }
        return Ok(());
    }
    if args.slurm {
        let o = slurm::SlurmOptions {
            partition: args.partition.clone(),
            time: args.time.clone(),
            binary: match &args.binary {
                Some(b) => b.clone(),
                None => std::env::current_exe().map_err(|e| GrainsError::Io {
                    message: format!("cannot find the grains binary: {e}"),
                    path: String::new(),
                })?,
            },
            extra: args.sbatch.clone(),
            max_running: slurm_max_running(&args)?,
        };
        let w = slurm::write(&sweep, &out, &o)?;
        eprintln!(
            "grains sweep: {} of {} points to run ({} already completed); submit with\n  sbatch {}\nthen gather the results with\n  grains sweep {} --out {} --collect",
            w.tasks,
            sweep.points.len(),
            sweep.points.len() - w.tasks,
            w.script.display(),
            args.sweep.display(),
            out.display()
        );
        return Ok(());
    }
    let signals = crate::signals::StopSignals::install();
    let opts = RunOptions {
        jobs: args.jobs,
        registry,
        stop: Some(signals.stop.clone()),
        on_event: None,
        packing_cache: crate::cache::dir_for(args.no_cache),
    };
    let table = run(&sweep, &out, &opts)?;
    let done = (0..table.rows.len())
        .filter(|&r| table.get(r, "status") == Some("completed"))
        .count();
    eprintln!(
        "grains sweep: {done} of {} points completed; results in {}",
        table.rows.len(),
        out.join("results.csv").display()
    );
    if let Some(signal) = signals.caught() {
        return Err(GrainsError::Interrupted {
            signal,
            message: format!(
                "the unfinished points are resumable: run `grains sweep {} --out {}` again",
                args.sweep.display(),
                out.display()
            ),
        });
    }
    Ok(())
}

/// The array's concurrency limit of `--slurm`: `--max-running`, or
/// `--jobs` when only it is given; both given and different is an error
/// (never a silently ignored option).
fn slurm_max_running(args: &SweepArgs) -> Result<Option<usize>, GrainsError> {
    let jobs = (args.jobs > 0).then_some(args.jobs);
    match (args.max_running, jobs) {
        (Some(m), Some(j)) if m != j => Err(GrainsError::Usage(format!(
            "--jobs {j} and --max-running {m} disagree: with --slurm both limit the array tasks running at once; give one"
        ))),
        (m, j) => Ok(m.or(j)),
    }
}

/// Arguments of `grains sweep`.
#[derive(Debug, Clone, clap::Args)]
pub struct SweepArgs {
    /// Sweep file (RON, see docs/sweeps.md).
    pub sweep: std::path::PathBuf,
    /// Sweep folder (default: runs/<sweep name>).
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
    /// Runs at once, each on one thread (0 = one per core); with --slurm,
    /// at most this many array tasks at once (as --max-running).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Print the points and their folders, run nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Neither read nor write the packing cache (every point compresses its own packing).
    #[arg(long)]
    pub no_cache: bool,
    /// Write every point's scenario and a SLURM job-array script (sweep.sbatch) instead of running.
    #[arg(long, conflicts_with_all = ["collect", "dry_run"])]
    pub slurm: bool,
    /// Gather the point folders into results.csv (after a --slurm run), reporting missing and failed points.
    #[arg(long, conflicts_with = "dry_run")]
    pub collect: bool,
    /// SLURM partition (#SBATCH --partition).
    #[arg(long, requires = "slurm")]
    pub partition: Option<String>,
    /// SLURM time limit per task (#SBATCH --time), e.g. 02:00:00.
    #[arg(long, requires = "slurm", default_value = "01:00:00")]
    pub time: String,
    /// The grains binary the tasks run (default: this one), made absolute.
    #[arg(long, requires = "slurm")]
    pub binary: Option<std::path::PathBuf>,
    /// At most this many array tasks at once (#SBATCH --array=0-N%M).
    #[arg(long, requires = "slurm")]
    pub max_running: Option<usize>,
    /// Set a field of every point's scenario, FIELD=VALUE (repeatable;
    /// applied after the sweep's own values), e.g. to shorten a sweep:
    /// --set run.strain=0.5 --set run.warmup_strain=0.5.
    #[arg(long = "set", value_name = "FIELD=VALUE", value_parser = crate::scenario::fields::parse_assignment)]
    pub set: Vec<(String, String)>,
    /// Extra #SBATCH lines, e.g. --sbatch "--mem=2G" (repeatable; the
    /// value may start with `-`).
    #[arg(long, requires = "slurm", allow_hyphen_values = true)]
    pub sbatch: Vec<String>,
}
