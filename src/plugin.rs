//! The plugin pattern: a plugin inserts its resources and adds its systems
//! into the step's sets in one `build`, as bevy's plugins do. The schedule of
//! a run holds only what its scenario's plugins add. External crates add
//! plugins through a [`PluginRegistry`] without touching grains' sources.

use crate::checkpoint::{Persisted, check_fn, component_fns, resource_fns};
use crate::error::GrainsError;
use crate::scenario::Scenario;
use crate::schedule::StepSet;
use bevy_ecs::component::Mutable;
use bevy_ecs::prelude::*;
use bevy_ecs::query::QueryFilter;
use bevy_ecs::schedule::ScheduleConfigs;
use bevy_ecs::system::ScheduleSystem;
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::path::PathBuf;

/// A feature of a simulation: its resources and systems.
pub trait SimPlugin: Send + Sync {
    /// A short name, shown by `grains check`.
    fn name(&self) -> String;
    /// Insert resources, spawn entities and add systems.
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError>;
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
}

impl SimBuilder<'_> {
    /// Add a system to a set. Systems within one set run in the order added.
    pub fn add_system<M, S>(&mut self, set: StepSet, system: S) -> &mut Self
    where
        S: IntoScheduleConfigs<ScheduleSystem, M> + 'static,
    {
        let name = short_type_name(std::any::type_name::<S>());
        let configs: ScheduleConfigs<ScheduleSystem> = system.into_configs().in_set(set);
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

/// Makes a plugin from the parameters written in a scenario.
pub type PluginFactory = fn(&ron::Value) -> Result<Box<dyn SimPlugin>, String>;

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
