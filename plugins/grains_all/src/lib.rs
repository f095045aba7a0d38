//! Every plugin crate of `plugins/` in one registry, for the
//! `grains-plugins` binary: grains' command line (`run`, `check`, `bench`,
//! …) with all of them available to scenarios. Adding a plugin crate means
//! adding it to this crate's `Cargo.toml` and its registry below; nothing
//! in grains' own sources changes.

use grains::PluginRegistry;

/// The registries of all plugin crates, merged.
pub fn registry() -> PluginRegistry {
    let mut r = PluginRegistry::new();
    r.merge(grains_pressure_oscillation::registry());
    r.merge(grains_cohesion::registry());
    r.merge(grains_fabric::registry());
    r
}
