//! The table of the built-in plugins: which of them a run gets is decided
//! by its scenario in [`plugins_for`]: a frictionless scenario gets no
//! tangential code, a scenario without zones gets no forcing system, an
//! observable not asked for is never scheduled. Each plugin lives beside
//! the systems it adds, in the module of its feature.

use crate::broad_phase::BroadPhasePlugin;
use crate::contact::{ContactParams, ContactPlugin};
use crate::forcing::{GaussianZone, LinearZone, RectangularZone, UniformZone, ZonePlugin};
use crate::integrate::IntegrationPlugin;
use crate::observe::gammadot::ShearRateFieldPlugin;
use crate::observe::profiles::ProfilesPlugin;
use crate::observe::rheology::RheologyPlugin;
use crate::observe::timeseries::TimeSeriesPlugin;
use crate::plugin::SimPlugin;
use crate::scenario::{Observable, Profile, Scenario};
use crate::walls::{PressureStepsPlugin, ServoPlugin, WallsPlugin};

/// The built-in plugins a scenario calls for, in build order (`contact`
/// is its resolved contact model).
pub fn plugins_for(s: &Scenario, contact: &ContactParams, walls: bool) -> Vec<Box<dyn SimPlugin>> {
    if s.simple_shear.is_some() {
        return crate::simple_shear::plugins(s, contact);
    }
    let mut v: Vec<Box<dyn SimPlugin>> =
        vec![Box::new(IntegrationPlugin), Box::new(BroadPhasePlugin)];
    let energy = s
        .observables
        .iter()
        .any(|o| matches!(o, Observable::EnergyBudget(_)));
    v.push(Box::new(ContactPlugin {
        energy,
        frictional: contact.frictional(),
    }));
    let zones: Vec<_> = s.forcing.iter().flat_map(|f| f.zones()).collect();
    let has = |p: fn(&Profile) -> bool| zones.iter().any(|z| p(&z.profile));
    if has(|p| matches!(p, Profile::Gaussian { .. })) {
        v.push(Box::new(ZonePlugin::<GaussianZone>::default()));
    }
    if has(|p| matches!(p, Profile::Rectangular { .. })) {
        v.push(Box::new(ZonePlugin::<RectangularZone>::default()));
    }
    if has(|p| matches!(p, Profile::Uniform)) {
        v.push(Box::new(ZonePlugin::<UniformZone>::default()));
    }
    if has(|p| matches!(p, Profile::Linear { .. })) {
        v.push(Box::new(ZonePlugin::<LinearZone>::default()));
    }
    if !s.bodies.is_empty() {
        v.push(Box::new(crate::bodies::BodiesPlugin { energy }));
    }
    if walls {
        if s.walls.profiled() {
            v.push(Box::new(crate::wall_profile::WallProfilePlugin { energy }));
        }
        v.push(Box::new(WallsPlugin));
        v.push(Box::new(ServoPlugin));
        if s.run.steady.is_some() {
            v.push(Box::new(crate::steady::SteadyPlugin));
        }
        if !s.walls.pressure_steps.is_empty() {
            v.push(Box::new(PressureStepsPlugin(
                s.walls.pressure_steps.clone(),
            )));
        }
    }
    for o in &s.observables {
        match o {
            Observable::TimeSeries(t) => v.push(Box::new(TimeSeriesPlugin(t.every))),
            Observable::Profiles(p) => v.push(Box::new(ProfilesPlugin(p.every, p.bin_width))),
            Observable::EnergyBudget(e) => v.push(Box::new(
                crate::observe::energy::EnergyBudgetPlugin(e.every),
            )),
            Observable::Rheology(r) => v.push(Box::new(RheologyPlugin(r.clone()))),
            Observable::ShearRateField(g) => v.push(Box::new(ShearRateFieldPlugin(g.clone()))),
            Observable::Snapshots(sn) => v.push(Box::new(
                crate::observe::snapshots::SnapshotsPlugin(sn.clone()),
            )),
        }
    }
    v
}
