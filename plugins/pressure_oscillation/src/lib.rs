//! A grains plugin that modulates the imposed wall pressure while shearing:
//! P_w(t) = P_0 (1 + a sin(2π (t − t_shear)/T)). It shows how an effect is
//! added without touching grains' sources: a `SimPlugin` whose `build` adds
//! one system to the `WallControl` set, registered under a name that
//! scenarios use in `plugins: [(name: "pressure_oscillation", params: (...))]`.
//! Its state (the base pressure) takes part in checkpoints through
//! `SimBuilder::persist`, so `grains run --resume` continues it exactly.

use bevy_ecs::prelude::*;
use grains::clock::{Clock, Phase};
use grains::schedule::StepSet;
use grains::walls::ServoTarget;
use grains::{GrainsError, PluginRegistry, SimBuilder, SimPlugin};
use serde::{Deserialize, Serialize};

/// The plugin's parameters, as written in a scenario.
#[derive(Debug, Clone, Copy, Deserialize, Resource)]
#[serde(deny_unknown_fields)]
pub struct PressureOscillation {
    /// Relative amplitude a (|a| < 1 keeps P_w positive).
    pub amplitude: f64,
    /// Period T in time units.
    pub period: f64,
}

/// The base pressure P_0, read when shearing starts. It is state: a run
/// resumed after shearing started must not read P_0 again from the
/// oscillating target, so it goes into checkpoints (key [`BASE_PRESSURE_KEY`]).
#[derive(Debug, Clone, Copy, Resource, Serialize, Deserialize)]
struct BasePressure(Option<f64>);

/// The checkpoint key of the base pressure.
pub const BASE_PRESSURE_KEY: &str = "pressure_oscillation.base";

fn oscillate(
    p: Res<PressureOscillation>,
    mut base: ResMut<BasePressure>,
    mut target: ResMut<ServoTarget>,
    clock: Res<Clock>,
) {
    if clock.phase == Phase::Prepare {
        return;
    }
    let p0 = *base.0.get_or_insert(target.pressure);
    let t = clock.time - clock.shear_start;
    target.pressure = p0 * (1.0 + p.amplitude * (std::f64::consts::TAU * t / p.period).sin());
}

impl SimPlugin for PressureOscillation {
    fn name(&self) -> String {
        "pressure_oscillation".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        b.insert_resource(*self);
        b.insert_resource(BasePressure(None));
        b.persist::<BasePressure>(BASE_PRESSURE_KEY)?;
        b.add_system(StepSet::WallControl, oscillate);
        Ok(())
    }
}

/// Parse the scenario parameters and check them.
pub fn factory(params: &ron::Value) -> Result<Box<dyn SimPlugin>, String> {
    let p: PressureOscillation = params.clone().into_rust().map_err(|e| e.to_string())?;
    if !(p.amplitude.abs() < 1.0) {
        return Err(format!("amplitude must be in (-1, 1), got {}", p.amplitude));
    }
    if !(p.period > 0.0 && p.period.is_finite()) {
        return Err(format!("period must be > 0, got {}", p.period));
    }
    Ok(Box::new(p))
}

/// A registry holding this plugin.
pub fn registry() -> PluginRegistry {
    let mut r = PluginRegistry::new();
    r.register("pressure_oscillation", factory);
    r
}
