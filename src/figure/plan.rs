//! A figure's point set: `scenarios/figures/NAME.ron` names the runs a
//! figure needs — each a scenario file (relative to the plan) with a few
//! overrides — and the reduction `--quick` applies to all of them.
//!
//! ```ron
//! (
//!     figure: "fig1",
//!     quick: (count: 240, width: 12.0, warmup_strain: 1.0, strain: 4.0),
//!     runs: [
//!         (name: "frictionless_a", scenario: "../fig1c_dz_frictionless_a.ron"),
//!         (name: "frictional_b", scenario: "../fig1d_dz_frictional_b.ron",
//!          set: (buffer_amplitude: 0.35), tags: {"group": 1.0}),
//!     ],
//!     quick_runs: None, // a different list for --quick, when given
//!     seeds: 3,         // independent runs of every point (default 1)
//!     quick_seeds: 2,   // the same with --quick (default: `seeds`)
//! )
//! ```
//!
//! With `seeds: n > 1` every point runs n times, with the scenario's seed
//! (after the overrides) plus 0, 1, …, n − 1, into the folders `RUN_s0`,
//! `RUN_s1`, … (`RUN` alone with one seed); the figure is analysed once
//! per seed and its numbers are the mean over seeds with the seed scatter
//! (see [`super::per_seed`]).

use crate::error::{GrainsError, Position};
use crate::scenario::{
    Forcing, LoadedScenario, Observable, locate_field, ron_options, ron_value, set_fields,
};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Overrides applied to a run's scenario (each optional).
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct Overrides {
    /// `grains.count`.
    pub count: Option<usize>,
    /// `cell.width`.
    pub width: Option<f64>,
    /// `run.warmup_strain`.
    pub warmup_strain: Option<f64>,
    /// `run.strain`.
    pub strain: Option<f64>,
    /// `run.steady.max_warmup_strain` (the cap of the stationarity test).
    pub max_warmup_strain: Option<f64>,
    /// `walls.speed`.
    pub speed: Option<f64>,
    /// `simple_shear.inertial_number` (a simple-shear scenario only).
    pub inertial_number: Option<f64>,
    /// The amplitude f̂_z of the `BufferLayers` forcing.
    pub buffer_amplitude: Option<f64>,
    /// The amplitude f̂_x of the `MicroRheometer` forcing.
    pub mr_amplitude: Option<f64>,
    /// The half height H_m of the `MicroRheometer` forcing.
    pub mr_half_height: Option<f64>,
    /// `contact.stiffness` (k_n/P).
    pub stiffness: Option<f64>,
    /// `contact.friction` (μ_p).
    pub friction: Option<f64>,
    /// `seed`.
    pub seed: Option<u64>,
    /// `every` of the `Rheology` observable.
    pub rheology_every: Option<u64>,
    /// `every` of the `ShearRateField` observable.
    pub gammadot_every: Option<u64>,
    /// The x force F of every body pulled by a constant force
    /// (`motion: Applied`), its z component 0.
    pub body_force: Option<f64>,
    /// The x velocity of every body moved at an imposed velocity
    /// (`motion: Imposed`), its z component 0.
    pub body_velocity: Option<f64>,
}

impl Overrides {
    /// The scenario fields these overrides set on `l` (dotted path, RON
    /// value), `name` first; Err((override field, message)) for an override
    /// the scenario has nothing to apply to.
    pub fn assignments(
        &self,
        l: &LoadedScenario,
        name: &str,
    ) -> Result<Vec<(String, String)>, (String, String)> {
        let s = &l.scenario;
        let mut out = vec![("name".to_string(), ron_value(name))];
        let mut put = |field: &str, v: String| out.push((field.to_string(), v));
        if let Some(v) = self.count {
            put("grains.count", ron_value(&v));
        }
        if let Some(v) = self.width {
            put("cell.width", ron_value(&v));
        }
        if let Some(v) = self.warmup_strain {
            put("run.warmup_strain", ron_value(&v));
        }
        if let Some(v) = self.strain {
            put("run.strain", ron_value(&v));
        }
        if let (Some(v), Some(_)) = (self.max_warmup_strain, &s.run.steady) {
            put("run.steady.max_warmup_strain", ron_value(&v));
        }
        if let Some(v) = self.speed {
            put("walls.speed", ron_value(&v));
        }
        if let Some(v) = self.inertial_number {
            if s.simple_shear.is_none() {
                return Err((
                    "inertial_number".into(),
                    format!("the scenario `{}` has no simple_shear section", l.origin),
                ));
            }
            put("simple_shear.inertial_number", ron_value(&v));
        }
        if let Some(v) = self.stiffness {
            put("contact.stiffness", ron_value(&v));
        }
        if let Some(v) = self.friction {
            put("contact.friction", ron_value(&v));
        }
        if let Some(v) = self.seed {
            put("seed", ron_value(&v));
        }
        let mut found_buffer = self.buffer_amplitude.is_none();
        let mut found_mr = self.mr_amplitude.is_none() && self.mr_half_height.is_none();
        for (i, f) in s.forcing.iter().enumerate() {
            match f {
                Forcing::BufferLayers { .. } => {
                    if let Some(v) = self.buffer_amplitude {
                        put(&format!("forcing[{i}].amplitude"), ron_value(&v));
                        found_buffer = true;
                    }
                }
                Forcing::MicroRheometer { .. } => {
                    if let Some(v) = self.mr_amplitude {
                        put(&format!("forcing[{i}].amplitude"), ron_value(&v));
                    }
                    if let Some(v) = self.mr_half_height {
                        put(&format!("forcing[{i}].half_height"), ron_value(&v));
                    }
                    found_mr = true;
                }
                Forcing::Zone(_) => {}
            }
        }
        if !found_buffer {
            return Err((
                "buffer_amplitude".into(),
                format!("the scenario `{}` has no BufferLayers forcing", l.origin),
            ));
        }
        if !found_mr {
            let f = if self.mr_amplitude.is_some() {
                "mr_amplitude"
            } else {
                "mr_half_height"
            };
            return Err((
                f.into(),
                format!("the scenario `{}` has no MicroRheometer forcing", l.origin),
            ));
        }
        let (mut found_force, mut found_vel) =
            (self.body_force.is_none(), self.body_velocity.is_none());
        for (i, b) in s.bodies.iter().enumerate() {
            match b.motion {
                crate::scenario::MotionSpec::Applied { .. } => {
                    if let Some(v) = self.body_force {
                        put(&format!("bodies[{i}].motion.force"), ron_value(&(v, 0.0)));
                        found_force = true;
                    }
                }
                crate::scenario::MotionSpec::Imposed { .. } => {
                    if let Some(v) = self.body_velocity {
                        put(
                            &format!("bodies[{i}].motion.velocity"),
                            ron_value(&(v, 0.0)),
                        );
                        found_vel = true;
                    }
                }
                _ => {}
            }
        }
        if !found_force {
            return Err((
                "body_force".into(),
                format!(
                    "the scenario `{}` has no body with `motion: Applied`",
                    l.origin
                ),
            ));
        }
        if !found_vel {
            return Err((
                "body_velocity".into(),
                format!(
                    "the scenario `{}` has no body with `motion: Imposed`",
                    l.origin
                ),
            ));
        }
        let (mut found_rh, mut found_gd) =
            (self.rheology_every.is_none(), self.gammadot_every.is_none());
        for (i, o) in s.observables.iter().enumerate() {
            match o {
                Observable::Rheology(_) => {
                    if let Some(v) = self.rheology_every {
                        put(&format!("observables[{i}].every"), ron_value(&v));
                    }
                    found_rh = true;
                }
                Observable::ShearRateField(_) => {
                    if let Some(v) = self.gammadot_every {
                        put(&format!("observables[{i}].every"), ron_value(&v));
                    }
                    found_gd = true;
                }
                _ => {}
            }
        }
        if !found_rh || !found_gd {
            let f = if !found_rh {
                "rheology_every"
            } else {
                "gammadot_every"
            };
            return Err((
                f.into(),
                format!("the scenario `{}` lacks that observable", l.origin),
            ));
        }
        Ok(out)
    }

    /// These overrides, then `other`'s on top.
    pub fn then(&self, other: &Overrides) -> Overrides {
        macro_rules! pick {
            ($($f:ident),*) => { Overrides { $($f: other.$f.or(self.$f.clone()),)* } };
        }
        pick!(
            count,
            width,
            warmup_strain,
            strain,
            max_warmup_strain,
            speed,
            inertial_number,
            buffer_amplitude,
            mr_amplitude,
            mr_half_height,
            stiffness,
            friction,
            seed,
            rheology_every,
            gammadot_every,
            body_force,
            body_velocity
        )
    }
}

/// One run of a figure.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RunDef {
    /// The run's name: its folder under `runs/`.
    pub name: String,
    /// Scenario file, relative to the plan file.
    pub scenario: String,
    /// Overrides.
    #[serde(default)]
    pub set: Overrides,
    /// Numbers the figure groups or labels runs by (e.g. "series").
    #[serde(default)]
    pub tags: BTreeMap<String, f64>,
}

/// A figure's point set.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    /// The figure name (must match the file's figure).
    pub figure: String,
    /// Overrides applied to every run with `--quick`.
    #[serde(default)]
    pub quick: Overrides,
    /// The runs.
    pub runs: Vec<RunDef>,
    /// The runs with `--quick`, when different from `runs`.
    #[serde(default)]
    pub quick_runs: Option<Vec<RunDef>>,
    /// Independent runs (seeds) of every point (default 1).
    #[serde(default)]
    pub seeds: Option<usize>,
    /// Seeds with `--quick` (default: `seeds`).
    #[serde(default)]
    pub quick_seeds: Option<usize>,
}

/// A run ready to go: its definition and its validated scenario.
#[derive(Debug, Clone)]
pub struct PlannedRun {
    /// The definition.
    pub def: RunDef,
    /// The scenario with the overrides applied (named `FIGURE_RUN` when any
    /// is set, `FIGURE_RUN_sK` for seed K > 0 of several).
    pub loaded: LoadedScenario,
    /// Which of the point's seeds (0-based; the scenario's seed plus this).
    pub seed_index: usize,
    /// The run's folder under `runs/`: the name, or `NAME_sK` with several seeds.
    pub folder: String,
}

/// The folder name under which the point sets built into the binary are
/// found: `<built-in>/scenarios/figures/NAME.ron`, copies of the
/// repository's `scenarios/figures/` and of the scenarios they name, taken
/// when the binary was built.
pub const BUILTIN_PREFIX: &str = "<built-in>";

/// The built-in point sets' folder (see [`BUILTIN_PREFIX`]).
pub fn builtin_plans() -> PathBuf {
    Path::new(BUILTIN_PREFIX).join("scenarios").join("figures")
}

/// The files built into the binary, by path under `scenarios/`.
const BUILTIN: &[(&str, &str)] = &[
    (
        "figures/calibration.ron",
        include_str!("../../scenarios/figures/calibration.ron"),
    ),
    (
        "figures/ell.ron",
        include_str!("../../scenarios/figures/ell.ron"),
    ),
    (
        "figures/fig1.ron",
        include_str!("../../scenarios/figures/fig1.ron"),
    ),
    (
        "figures/fig2.ron",
        include_str!("../../scenarios/figures/fig2.ron"),
    ),
    (
        "figures/fig3.ron",
        include_str!("../../scenarios/figures/fig3.ron"),
    ),
    (
        "figures/fig4.ron",
        include_str!("../../scenarios/figures/fig4.ron"),
    ),
    (
        "figures/rod.ron",
        include_str!("../../scenarios/figures/rod.ron"),
    ),
    (
        "rod_creep.ron",
        include_str!("../../scenarios/rod_creep.ron"),
    ),
    (
        "rod_plough.ron",
        include_str!("../../scenarios/rod_plough.ron"),
    ),
    (
        "calibration_simple_shear.ron",
        include_str!("../../scenarios/calibration_simple_shear.ron"),
    ),
    (
        "calibration_simple_shear_frictionless.ron",
        include_str!("../../scenarios/calibration_simple_shear_frictionless.ron"),
    ),
    (
        "fig1c_dz_frictionless_a.ron",
        include_str!("../../scenarios/fig1c_dz_frictionless_a.ron"),
    ),
    (
        "fig1c_dz_frictionless_b.ron",
        include_str!("../../scenarios/fig1c_dz_frictionless_b.ron"),
    ),
    (
        "fig1d_dz_frictional_a.ron",
        include_str!("../../scenarios/fig1d_dz_frictional_a.ron"),
    ),
    (
        "fig1d_dz_frictional_b.ron",
        include_str!("../../scenarios/fig1d_dz_frictional_b.ron"),
    ),
    (
        "fig2_micro_rheometer.ron",
        include_str!("../../scenarios/fig2_micro_rheometer.ron"),
    ),
    (
        "fig4a_gammadot_hard.ron",
        include_str!("../../scenarios/fig4a_gammadot_hard.ron"),
    ),
    (
        "fig4b_gammadot_soft.ron",
        include_str!("../../scenarios/fig4b_gammadot_soft.ron"),
    ),
    (
        "simple_shear.ron",
        include_str!("../../scenarios/simple_shear.ron"),
    ),
];

/// The text of a built-in file (`<built-in>/scenarios/...`, `..` resolved),
/// `None` when the path is not built-in or names no such file.
pub fn builtin_file(path: &Path) -> Option<&'static str> {
    let mut parts: Vec<String> = Vec::new();
    for c in path.components() {
        match c {
            std::path::Component::ParentDir => {
                parts.pop();
            }
            std::path::Component::CurDir => {}
            c => parts.push(c.as_os_str().to_string_lossy().to_string()),
        }
    }
    if parts.len() < 3 || parts[0] != BUILTIN_PREFIX || parts[1] != "scenarios" {
        return None;
    }
    let rel = parts[2..].join("/");
    BUILTIN.iter().find(|(p, _)| *p == rel).map(|(_, t)| *t)
}

/// Read a scenario file, or a built-in one.
fn load_scenario(file: &Path) -> Result<LoadedScenario, GrainsError> {
    if file.starts_with(BUILTIN_PREFIX) {
        return match builtin_file(file) {
            Some(t) => LoadedScenario::from_str(t, &file.display().to_string()),
            None => Err(GrainsError::Io {
                message: "no such built-in scenario".into(),
                path: file.display().to_string(),
            }),
        };
    }
    LoadedScenario::from_file(file)
}

fn invalid(origin: &Path, field: String, position: Position, message: String) -> GrainsError {
    GrainsError::Invalid {
        origin: origin.display().to_string(),
        field,
        position,
        message,
    }
}

impl Plan {
    /// Read a plan file.
    pub fn load(path: &Path) -> Result<(Plan, String), GrainsError> {
        let src = if path.starts_with(BUILTIN_PREFIX) {
            builtin_file(path)
                .map(str::to_string)
                .ok_or_else(|| GrainsError::Io {
                    message: "no such built-in point set".into(),
                    path: path.display().to_string(),
                })?
        } else {
            let bytes = std::fs::read(path).map_err(|e| GrainsError::Io {
                message: format!(
                    "cannot read the figure's point set: {e} (the point sets are the grains \
                     repository's scenarios/figures/NAME.ron: pass --plans DIR naming that \
                     folder, or leave --plans out to use ./scenarios/figures when it exists and \
                     otherwise the copies built into this binary)"
                ),
                path: path.display().to_string(),
            })?;
            // bytes that are not UTF-8 are bad input (exit 2), with their position
            crate::scenario::text_of(bytes, &path.display().to_string())?
        };
        let plan: Plan = ron_options()
            .from_str(&src)
            .map_err(|e| GrainsError::from_ron(e, &path.display().to_string()))?;
        Ok((plan, src))
    }

    /// The runs for `quick` or full mode, each scenario loaded, overridden
    /// and validated. An invalid override is reported at its position in
    /// the plan file.
    pub fn planned(
        &self,
        path: &Path,
        src: &str,
        quick: bool,
    ) -> Result<Vec<PlannedRun>, GrainsError> {
        let (list, key) = match (&self.quick_runs, quick) {
            (Some(q), true) => (q, "quick_runs"),
            _ => (&self.runs, "runs"),
        };
        if list.is_empty() {
            return Err(invalid(
                path,
                key.into(),
                locate_field(src, key),
                "needs at least one run".into(),
            ));
        }
        let (seeds, seeds_key) = match (self.quick_seeds, quick) {
            (Some(n), true) => (n, "quick_seeds"),
            _ => (self.seeds.unwrap_or(1), "seeds"),
        };
        if !(1..=1000).contains(&seeds) {
            return Err(invalid(
                path,
                seeds_key.into(),
                locate_field(src, seeds_key),
                format!("must be between 1 and 1000, got {seeds}"),
            ));
        }
        let base = path.parent().unwrap_or(Path::new("."));
        let mut out = Vec::new();
        let mut names = std::collections::HashSet::new();
        for (k, def) in list.iter().enumerate() {
            let here = |f: &str| locate_field(src, &format!("{key}[{k}].{f}"));
            if def.name.is_empty()
                || !def
                    .name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
            {
                return Err(invalid(
                    path,
                    format!("{key}[{k}].name"),
                    here("name"),
                    format!(
                        "must be a non-empty folder name of letters, digits, _ and -, got `{}`",
                        def.name
                    ),
                ));
            }
            if !names.insert(def.name.clone()) {
                return Err(invalid(
                    path,
                    format!("{key}[{k}].name"),
                    here("name"),
                    format!("`{}` is used by an earlier run", def.name),
                ));
            }
            let file: PathBuf = base.join(&def.scenario);
            let mut l = load_scenario(&file).map_err(|e| match e {
                GrainsError::Io { message, .. } => invalid(
                    path,
                    format!("{key}[{k}].scenario"),
                    here("scenario"),
                    format!("cannot read `{}`: {message}", file.display()),
                ),
                other => other,
            })?;
            let set = if quick {
                self.quick.then(&def.set)
            } else {
                def.set.clone()
            };
            let origin = format!("{} ({key}[{k}] `{}`)", path.display(), def.name);
            l = apply(&l, &set, &format!("{}_{}", self.figure, def.name), &origin).map_err(
                |(field, message)| {
                    let pos = match locate_field(src, &format!("{key}[{k}].set.{field}")) {
                        p if p.line.is_some() => p,
                        _ => locate_field(src, &format!("quick.{field}")),
                    };
                    invalid(path, format!("{key}[{k}].set.{field}"), pos, message)
                },
            )?;
            for k in 0..seeds {
                let (loaded, folder) = if seeds == 1 {
                    (l.clone(), def.name.clone())
                } else {
                    let folder = format!("{}_s{k}", def.name);
                    let reseed = Overrides {
                        seed: Some(l.scenario.seed.wrapping_add(k as u64)),
                        ..Default::default()
                    };
                    let name = format!("{}_{folder}", self.figure);
                    let r = apply(&l, &reseed, &name, &origin)
                        .map_err(|(f, m)| invalid(path, seeds_key.into(), here(&f), m))?;
                    (r, folder)
                };
                out.push(PlannedRun {
                    def: def.clone(),
                    loaded,
                    seed_index: k,
                    folder,
                });
            }
        }
        Ok(out)
    }
}

/// Apply overrides and re-validate, through the one field-override path
/// ([`crate::scenario::set_fields`]): Err((override field, message)).
pub fn apply(
    l: &LoadedScenario,
    set: &Overrides,
    name: &str,
    origin: &str,
) -> Result<LoadedScenario, (String, String)> {
    if *set == Overrides::default() {
        // unchanged: keep its own name (and so its resolved text)
        return Ok(l.clone());
    }
    let assignments = set.assignments(l, name)?;
    set_fields(l, &assignments, origin).map_err(|e| {
        let field = e.field().unwrap_or("set").to_string();
        // map the scenario field back to the override that set it
        let over = match field.as_str() {
            "grains.count" => "count",
            "cell.width" => "width",
            "run.warmup_strain" => "warmup_strain",
            "run.strain" => "strain",
            "run.steady.max_warmup_strain" => "max_warmup_strain",
            "walls.speed" => "speed",
            "simple_shear.inertial_number" => "inertial_number",
            "contact.stiffness" => "stiffness",
            "contact.friction" => "friction",
            f if f.ends_with("amplitude") => "amplitude",
            _ => "set",
        };
        // the position inside the generated scenario text means nothing to
        // the user: keep the scenario field and the rule
        let message = match &e {
            GrainsError::Invalid { field, message, .. } => {
                format!("sets `{field}`, which {message}")
            }
            other => other.to_string(),
        };
        (over.to_string(), message)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_apply_and_bad_values_name_the_field() {
        let l = LoadedScenario::from_str(
            r#"(name: "t", grains: (count: 100), cell: (width: 10.0),
               forcing: [BufferLayers(amplitude: 0.2)])"#,
            "t.ron",
        )
        .unwrap();
        let set = Overrides {
            count: Some(150),
            buffer_amplitude: Some(0.3),
            ..Default::default()
        };
        let o = apply(&l, &set, "fig_x", "plan").unwrap();
        assert_eq!(o.scenario.grains.count, 150);
        assert_eq!(o.scenario.name, "fig_x");
        assert!(matches!(
            o.scenario.forcing[0],
            Forcing::BufferLayers { amplitude, .. } if amplitude == 0.3
        ));
        let bad = Overrides {
            mr_amplitude: Some(0.3),
            ..Default::default()
        };
        assert_eq!(apply(&l, &bad, "x", "p").unwrap_err().0, "mr_amplitude");
        let bad = Overrides {
            speed: Some(f64::NAN),
            ..Default::default()
        };
        let e = apply(&l, &bad, "x", "p").unwrap_err();
        assert_eq!(e.0, "speed", "{e:?}");
        // the inertial number of a scenario without simple shear
        let bad = Overrides {
            inertial_number: Some(0.2),
            ..Default::default()
        };
        assert_eq!(apply(&l, &bad, "x", "p").unwrap_err().0, "inertial_number");
        let le = LoadedScenario::from_str(
            r#"(grains: (count: 256), cell: (width: 16.0), simple_shear: (), observables: [])"#,
            "le.ron",
        )
        .unwrap();
        let o = apply(&le, &bad, "x", "p").unwrap();
        assert_eq!(o.scenario.simple_shear.unwrap().inertial_number, 0.2);
        let q = Overrides {
            count: Some(1),
            strain: Some(2.0),
            ..Default::default()
        }
        .then(&set);
        assert_eq!((q.count, q.strain), (Some(150), Some(2.0)));
    }

    /// `seeds: 3` runs each point three times, seeds base + 0, 1, 2, in
    /// folders `NAME_sK`; `quick_seeds` applies with `--quick`; 0 seeds is
    /// an error naming the field and its line.
    #[test]
    fn seeds_multiply_the_runs_into_their_own_folders() {
        let dir = std::env::temp_dir().join(format!("grains_plan_seeds_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("s.ron"),
            r#"(name: "s", seed: 40, grains: (count: 100), cell: (width: 10.0))"#,
        )
        .unwrap();
        let plan = |text: &str| {
            let path = dir.join("p.ron");
            std::fs::write(&path, text).unwrap();
            let (p, src) = Plan::load(&path).unwrap();
            (p, src, path)
        };
        let (p, src, path) = plan(
            "(figure: \"ell\", seeds: 3, quick_seeds: 2,\n runs: [(name: \"a\", scenario: \"s.ron\"), (name: \"b\", scenario: \"s.ron\", set: (seed: 7))])",
        );
        let full = p.planned(&path, &src, false).unwrap();
        let got: Vec<(String, u64, usize)> = full
            .iter()
            .map(|r| (r.folder.clone(), r.loaded.scenario.seed, r.seed_index))
            .collect();
        let want: Vec<(String, u64, usize)> = [
            ("a_s0", 40, 0),
            ("a_s1", 41, 1),
            ("a_s2", 42, 2),
            ("b_s0", 7, 0),
            ("b_s1", 8, 1),
            ("b_s2", 9, 2),
        ]
        .iter()
        .map(|&(f, s, k)| (f.to_string(), s, k))
        .collect();
        assert_eq!(got, want);
        assert_eq!(full[4].loaded.scenario.name, "ell_b_s1");
        assert_eq!(p.planned(&path, &src, true).unwrap().len(), 4);
        let (p, src, path) = plan("(figure: \"ell\", runs: [(name: \"a\", scenario: \"s.ron\")])");
        let one = p.planned(&path, &src, false).unwrap();
        assert_eq!((one.len(), one[0].folder.as_str()), (1, "a"));
        assert_eq!(one[0].loaded.scenario.seed, 40);
        let (p, src, path) =
            plan("(figure: \"ell\",\n seeds: 0,\n runs: [(name: \"a\", scenario: \"s.ron\")])");
        let e = p.planned(&path, &src, false).unwrap_err();
        assert_eq!(e.field(), Some("seeds"), "{e}");
        assert!(e.to_string().contains(":2:"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
