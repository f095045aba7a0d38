//! The plugin pattern: a plugin inserts its resources and adds its systems
//! into the step's sets in one `build`, as bevy's plugins do, and writes
//! its final outputs in `finish`, which the run loop calls once whenever a
//! run ends (completed, stopped by the watchdog, interrupted). The schedule
//! of a run holds only what its scenario's plugins add. External crates add
//! plugins through a [`PluginRegistry`] without touching grains' sources
//! (see `docs/plugins.md` for a walk-through).
//!
//! What a plugin may rely on:
//! - the grain arrays ([`crate::store::GrainStore`], slots re-ordered at
//!   neighbour-list rebuilds, `id`/`slot_of` map to stable ids) and the
//!   neighbour list's pairs and per-pair kernel outputs
//!   ([`crate::broad_phase::NeighborList`]: `pairs`, `out`, `row_start`);
//! - forces and torques: the contact kernel *overwrites* `force`/`torque` in
//!   the `Contacts` set, so a plugin adds its own with `+=` in a system
//!   scheduled after it (`Contacts` — systems of a set run in the order added
//!   and the built-in plugins are built first — or `BodyForces`);
//! - the energy budget: a force that does work must report it through
//!   [`crate::observe::energy::PluginEnergy`] (work, potential energy or
//!   dissipation) when [`SimBuilder::energy_budget`] is true, or the closure
//!   watchdog stops the run;
//! - errors: [`ParamError`] from a factory and [`SimBuilder::invalid`] from
//!   `build` are reported with the field's path and file position;
//! - the end of a run: [`SimPlugin::finish`] writes what the plugin writes
//!   once (files rewritten from accumulators); its error makes the run
//!   `failed` and is listed in `meta.json`'s `output_errors`. Nothing is
//!   written from `Drop`;
//! - pictures: [`SimPlugin::draw`] draws the plugin's PNGs from its state
//!   (through [`crate::plot`]), after `finish` at the end of a run and
//!   whenever a draw is requested mid-run
//!   ([`crate::sim::Simulation::draw`], `SIGUSR1` to `grains run`), never
//!   at every write of its CSV files.

use crate::checkpoint::{Persisted, check_fn, component_fns, resource_fns};
use crate::error::GrainsError;
use crate::scenario::{Derived, Scenario};
use crate::schedule::{Slot, StepSet};
use bevy_ecs::component::Mutable;
use bevy_ecs::prelude::*;
use bevy_ecs::query::QueryFilter;
use bevy_ecs::schedule::ScheduleConfigs;
use bevy_ecs::system::ScheduleSystem;
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

/// A feature of a simulation: its resources and systems, and what it does
/// when the run ends.
pub trait SimPlugin: Send + Sync {
    /// A short name, shown by `grains check`.
    fn name(&self) -> String;
    /// Insert resources, spawn entities and add systems.
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError>;
    /// The end of a run (completed, failed or interrupted; an interrupted
    /// run that is resumed ends again): write the final outputs. Called once
    /// per ending, in build order, before `meta.json` is written; an error
    /// (an [`GrainsError::Io`] naming the file) makes the run `failed`.
    fn finish(&self, f: &mut SimFinish) -> Result<(), GrainsError> {
        let _ = f;
        Ok(())
    }
    /// Draw the plugin's pictures (PNGs) from its state in `world`: called
    /// after every plugin's `finish` at the end of a run, and when a draw
    /// is requested mid-run ([`crate::sim::Simulation::draw`]). An error (a
    /// [`GrainsError::Io`] naming the file) at the end makes the run
    /// `failed`.
    fn draw(&self, world: &World) -> Result<(), GrainsError> {
        let _ = world;
        Ok(())
    }
}

/// How a run ended, as [`SimPlugin::finish`] sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunEnd {
    /// Every phase ran to its end.
    Completed,
    /// The watchdog stopped the run, or the run loop met an error.
    Failed,
    /// Stopped by a signal or at a requested step, with a checkpoint.
    Interrupted,
}

/// What a plugin's `finish` works on.
pub struct SimFinish<'a> {
    /// The world.
    pub world: &'a mut World,
    /// The scenario that was run.
    pub scenario: &'a Scenario,
    /// The run folder of the run that ends (where its `meta.json` goes), if
    /// any; a plugin's own files go where [`SimBuilder::out_dir`] said.
    pub out_dir: Option<&'a Path>,
    /// How the run ended.
    pub end: RunEnd,
}

/// One system as scheduled, for `grains check`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SystemInfo {
    /// The set it runs in.
    pub set: String,
    /// The plugin that added it.
    pub plugin: String,
    /// Its Rust name.
    pub system: String,
}

/// What a plugin's `build` works on.
pub struct SimBuilder<'a> {
    /// The world.
    pub world: &'a mut World,
    /// The scenario being built.
    pub scenario: &'a Scenario,
    /// Numbers derived from the scenario (t_c, dt, diameters…).
    pub derived: &'a Derived,
    /// The run folder, if the run writes one.
    pub out_dir: Option<PathBuf>,
    /// True when the simulation is built to continue from a checkpoint:
    /// files that a run appends to must be opened as they are, not created
    /// (see [`crate::output::CsvFile::create_or_resume`]).
    pub resuming: bool,
    pub(crate) persisted: &'a mut Vec<Persisted>,
    pub(crate) schedule: &'a mut Schedule,
    pub(crate) systems: &'a mut Vec<SystemInfo>,
    pub(crate) current_plugin: String,
    pub(crate) origin: &'a str,
    pub(crate) source: &'a str,
    /// Index of the plugin in the scenario's `plugins` list (`None` for the
    /// built-in plugins).
    pub(crate) plugin_index: Option<usize>,
    /// Whether the energy-budget observable was built before this plugin.
    pub(crate) energy_budget: bool,
}

impl SimBuilder<'_> {
    /// A bad-input error on a field of this plugin's `params` (a dotted path
    /// below `params`, e.g. `range`), positioned at that field in the
    /// scenario file (`plugins[i].params.range`), or at the plugin's entry
    /// when the field is not written. For a built-in plugin `field` is a
    /// path from the scenario's root.
    pub fn invalid(&self, field: &str, message: impl Into<String>) -> GrainsError {
        match self.plugin_index {
            Some(i) => param_error(
                self.origin,
                self.source,
                i,
                &ParamError::new(field, message),
            ),
            None => self.invalid_at(field, message),
        }
    }

    /// A bad-input error on any scenario field (a dotted path from the
    /// root, e.g. `time.skin`), positioned where it is written.
    pub fn invalid_at(&self, path: &str, message: impl Into<String>) -> GrainsError {
        GrainsError::Invalid {
            origin: self.origin.to_string(),
            field: path.to_string(),
            position: crate::scenario::locate_field(self.source, path),
            message: message.into(),
        }
    }

    /// Whether the run measures the energy budget: a plugin whose forces do
    /// work must then report it in [`crate::observe::energy::PluginEnergy`].
    pub fn energy_budget(&self) -> bool {
        self.energy_budget
    }

    /// Add a system to a set. Systems within one set run in the order added
    /// (each after the one added before it, see [`Slot`]).
    pub fn add_system<M, S>(&mut self, set: StepSet, system: S) -> &mut Self
    where
        S: IntoScheduleConfigs<ScheduleSystem, M> + 'static,
    {
        let name = short_type_name(std::any::type_name::<S>());
        // the k-th system of this set runs after the (k−1)-th: without the
        // explicit order the executor's topological sort may reorder the
        // systems of a set whenever systems are added anywhere else
        let label = format!("{set:?}");
        let k = self.systems.iter().filter(|s| s.set == label).count() as u32;
        let mut configs: ScheduleConfigs<ScheduleSystem> =
            system.into_configs().in_set(set).in_set(Slot(set, k));
        if k > 0 {
            configs = configs.after(Slot(set, k - 1));
        }
        self.schedule.add_systems(configs);
        self.systems.push(SystemInfo {
            set: format!("{set:?}"),
            plugin: self.current_plugin.clone(),
            system: name,
        });
        self
    }

    /// Insert a resource.
    pub fn insert_resource<R: Resource>(&mut self, r: R) -> &mut Self {
        self.world.insert_resource(r);
        self
    }

    /// Keep the resource `R` in checkpoints under `key`: it is saved with
    /// its serde form and, on resume, replaces the value the build inserted.
    /// Every piece of state that changes as the run goes must be registered
    /// by the plugin that owns it, or a resumed run diverges. A key already
    /// registered is an error.
    pub fn persist<R>(&mut self, key: &str) -> Result<&mut Self, GrainsError>
    where
        R: Resource + Component<Mutability = Mutable> + Serialize + DeserializeOwned,
    {
        let (save, load) = resource_fns::<R>(None);
        self.register(key, save, load, check_fn::<R>())
    }

    /// As [`Self::persist`], but on resume `restore(current, saved)` merges
    /// the saved value into the one the build inserted: for resources that
    /// also hold what is not state (open files, the run folder), which the
    /// serde form skips.
    pub fn persist_with<R>(
        &mut self,
        key: &str,
        restore: fn(&mut R, R) -> Result<(), String>,
    ) -> Result<&mut Self, GrainsError>
    where
        R: Resource + Component<Mutability = Mutable> + Serialize + DeserializeOwned,
    {
        let (save, load) = resource_fns::<R>(Some(restore));
        self.register(key, save, load, check_fn::<R>())
    }

    /// Keep the component `C` of every entity matching the filter `F` in
    /// checkpoints under `key`, in query order (the build spawns the same
    /// entities in the same order on resume; a different count is an error).
    pub fn persist_components<C, F>(&mut self, key: &str) -> Result<&mut Self, GrainsError>
    where
        C: Component<Mutability = Mutable> + Serialize + DeserializeOwned,
        F: QueryFilter + 'static,
    {
        let (save, load) = component_fns::<C, F>();
        self.register(key, save, load, check_fn::<Vec<C>>())
    }

    fn register(
        &mut self,
        key: &str,
        save: crate::checkpoint::SaveFn,
        load: crate::checkpoint::LoadFn,
        check: crate::checkpoint::CheckFn,
    ) -> Result<&mut Self, GrainsError> {
        if let Some(p) = self.persisted.iter().find(|p| p.key == key) {
            return Err(GrainsError::Checkpoint {
                path: String::new(),
                message: format!(
                    "plugin `{}` registers the checkpoint key `{key}` that plugin `{}` already holds",
                    self.current_plugin, p.plugin
                ),
            });
        }
        self.persisted.push(Persisted {
            key: key.to_string(),
            plugin: self.current_plugin.clone(),
            save,
            load,
            check,
        });
        Ok(self)
    }
}

fn short_type_name(full: &str) -> String {
    // drop module paths: a::b::f<c::D> -> f<D>
    let mut out = String::new();
    let mut token = String::new();
    for ch in full.chars() {
        if ch.is_alphanumeric() || ch == '_' || ch == ':' {
            token.push(ch);
        } else {
            out.push_str(token.rsplit("::").next().unwrap_or(""));
            token.clear();
            out.push(ch);
        }
    }
    out.push_str(token.rsplit("::").next().unwrap_or(""));
    out
}

/// What is wrong with a plugin's parameters: the field (a dotted path below
/// the plugin's `params`, `None` for the parameters as a whole) and a
/// message. grains turns it into a [`GrainsError::Invalid`] on
/// `plugins[i].params.FIELD` with the field's line and column.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamError {
    /// The field below `params`, e.g. `force` or `bins.width`.
    pub field: Option<String>,
    /// What is wrong and what would be accepted.
    pub message: String,
}

impl ParamError {
    /// An error on one field of the parameters.
    pub fn new(field: &str, message: impl Into<String>) -> Self {
        Self {
            field: Some(field.to_string()),
            message: message.into(),
        }
    }
    /// An error on the parameters as a whole.
    pub fn whole(message: impl Into<String>) -> Self {
        Self {
            field: None,
            message: message.into(),
        }
    }
}

impl From<String> for ParamError {
    fn from(message: String) -> Self {
        Self::whole(message)
    }
}

impl From<&str> for ParamError {
    fn from(message: &str) -> Self {
        Self::whole(message)
    }
}

/// Deserialize a plugin's `params` into `T` (use `#[serde(deny_unknown_fields)]`
/// on it), in the scenario's RON dialect (an `Option` field takes a bare
/// value), naming the field of an unknown, missing or duplicated entry.
/// Parameters are plain data: numbers, strings, booleans, lists, maps and
/// structs (RON values do not keep enum variant names).
pub fn parse_params<T: serde::de::DeserializeOwned>(params: &ron::Value) -> Result<T, ParamError> {
    use ron::error::Error as E;
    let mut text = String::new();
    value_to_ron(params, &mut text);
    crate::scenario::ron_options().from_str(&text).map_err(|e| {
        let e = e.code;
        let field = match &e {
            E::NoSuchStructField { found, .. } => Some(found.clone()),
            E::MissingStructField { field, .. } | E::DuplicateStructField { field, .. } => {
                Some(field.to_string())
            }
            _ => None,
        };
        ParamError {
            field,
            message: e.to_string(),
        }
    })
}

/// RON text of a value, writing maps with identifier keys as structs
/// (`(key: value)`), as they were written in the scenario.
fn value_to_ron(v: &ron::Value, out: &mut String) {
    use ron::Value as V;
    let ident = |k: &V| match k {
        V::String(s) => {
            s.chars()
                .next()
                .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
                && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        }
        _ => false,
    };
    match v {
        V::Map(m) if m.iter().all(|(k, _)| ident(k)) => {
            out.push('(');
            for (k, x) in m.iter() {
                if let V::String(k) = k {
                    out.push_str(k);
                }
                out.push(':');
                value_to_ron(x, out);
                out.push(',');
            }
            out.push(')');
        }
        V::Map(m) => {
            out.push('{');
            for (k, x) in m.iter() {
                value_to_ron(k, out);
                out.push(':');
                value_to_ron(x, out);
                out.push(',');
            }
            out.push('}');
        }
        V::Seq(xs) => {
            out.push('[');
            for x in xs {
                value_to_ron(x, out);
                out.push(',');
            }
            out.push(']');
        }
        V::Option(Some(x)) => {
            out.push_str("Some(");
            value_to_ron(x, out);
            out.push(')');
        }
        other => out.push_str(&ron::to_string(other).unwrap_or_else(|_| "()".into())),
    }
}

/// The positioned error of parameter error `e` of the `index`-th plugin of
/// a scenario: the field `plugins[index].params.FIELD` at its position, or
/// at the plugin's `params` (or its entry) when the field is not written.
pub fn param_error(origin: &str, source: &str, index: usize, e: &ParamError) -> GrainsError {
    let base = format!("plugins[{index}]");
    let params = format!("{base}.params");
    let field = match &e.field {
        Some(f) => format!("{params}.{f}"),
        None => params.clone(),
    };
    let mut position = crate::scenario::locate_field(source, &field);
    for fallback in [&params, &base] {
        if position.line.is_none() {
            position = crate::scenario::locate_field(source, fallback);
        }
    }
    if position.line.is_none() {
        position = crate::scenario::locate_field(source, "plugins");
    }
    GrainsError::Invalid {
        origin: origin.to_string(),
        field,
        position,
        message: e.message.clone(),
    }
}

/// Makes a plugin from the parameters written in a scenario.
pub type PluginFactory = fn(&ron::Value) -> Result<Box<dyn SimPlugin>, ParamError>;

/// Named plugins a scenario may ask for in its `plugins` list.
#[derive(Default, Clone)]
pub struct PluginRegistry {
    entries: Vec<(String, PluginFactory)>,
}

impl PluginRegistry {
    /// An empty registry.
    pub fn new() -> Self {
        Self::default()
    }
    /// Register a plugin under a name.
    pub fn register(&mut self, name: &str, factory: PluginFactory) -> &mut Self {
        self.entries.push((name.to_string(), factory));
        self
    }
    /// The registered names.
    pub fn names(&self) -> Vec<String> {
        self.entries.iter().map(|e| e.0.clone()).collect()
    }
    /// The factory for a name.
    pub fn get(&self, name: &str) -> Option<PluginFactory> {
        self.entries.iter().find(|e| e.0 == name).map(|e| e.1)
    }
    /// Add every plugin of another registry (an aggregate binary merges the
    /// registries of its plugin crates); a name already present keeps its
    /// first factory.
    pub fn merge(&mut self, other: PluginRegistry) -> &mut Self {
        for (name, f) in other.entries {
            if self.get(&name).is_none() {
                self.entries.push((name, f));
            }
        }
        self
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn short_names() {
        assert_eq!(
            super::short_type_name("grains::contact::kernel::contact_system<true>"),
            "contact_system<true>"
        );
        assert_eq!(
            super::short_type_name("grains::forcing::zone_system<grains::forcing::GaussianZone>"),
            "zone_system<GaussianZone>"
        );
    }
}
