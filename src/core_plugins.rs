//! The built-in plugins. Which of them a run gets is decided by its scenario
//! in [`plugins_for`]: a frictionless scenario gets no tangential code, a
//! scenario without zones gets no forcing system, an observable not asked
//! for is never scheduled.

use crate::broad_phase::broad_phase_system;
use crate::contact::{contact_energy_system, contact_system};
use crate::error::GrainsError;
use crate::forcing::{
    GaussianZone, LinearZone, RectangularZone, UniformZone, ZoneForce, ZoneProfile, zone_system,
};
use crate::integrate::{drift_system, kick_system};
use crate::observe::profiles::profiles_system;
use crate::observe::timeseries::timeseries_system;
use crate::observe::{Profiles, TimeSeries};
use crate::plugin::{SimBuilder, SimPlugin};
use crate::scenario::{Observable, PressureStep, Profile, Scenario};
use crate::schedule::StepSet;
use crate::walls::{ServoTarget, WallBody, servo_system, wall_force_system};
use bevy_ecs::prelude::*;
use std::marker::PhantomData;

/// Velocity Verlet (always present).
pub struct IntegrationPlugin;
impl SimPlugin for IntegrationPlugin {
    fn name(&self) -> String {
        "integration".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        b.add_system(StepSet::Drift, drift_system);
        b.add_system(StepSet::Kick, kick_system);
        b.persist::<crate::store::GrainStore>("grains")?;
        b.persist::<crate::clock::Clock>("clock")?;
        Ok(())
    }
}

/// Cell list + Verlet list (always present).
pub struct BroadPhasePlugin;
impl SimPlugin for BroadPhasePlugin {
    fn name(&self) -> String {
        "broad_phase".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        b.add_system(StepSet::Broad, broad_phase_system);
        b.persist::<crate::broad_phase::NeighborList>("neighbor_list")?;
        Ok(())
    }
}

/// The normal spring-dashpot law alone (μ_p = 0); the flag selects the
/// kernel that also accounts contact energy (for the energy budget).
pub struct FrictionlessContactPlugin(pub bool);
impl SimPlugin for FrictionlessContactPlugin {
    fn name(&self) -> String {
        "contact_frictionless".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        if self.0 {
            b.add_system(StepSet::Contacts, contact_energy_system::<false>);
        } else {
            b.add_system(StepSet::Contacts, contact_system::<false>);
        }
        Ok(())
    }
}

/// The normal law plus the tangential spring with Coulomb cap and its
/// history; the flag selects the energy-accounting kernel.
pub struct FrictionalContactPlugin(pub bool);
impl SimPlugin for FrictionalContactPlugin {
    fn name(&self) -> String {
        "contact_frictional".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        b.world
            .resource_mut::<crate::broad_phase::NeighborList>()
            .keep_history = true;
        if self.0 {
            b.add_system(StepSet::Contacts, contact_energy_system::<true>);
        } else {
            b.add_system(StepSet::Contacts, contact_system::<true>);
        }
        Ok(())
    }
}

/// Rigid walls: the force sums on their grains.
pub struct WallsPlugin;
impl SimPlugin for WallsPlugin {
    fn name(&self) -> String {
        "walls".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        b.add_system(StepSet::WallControl, wall_force_system);
        b.insert_resource(crate::walls::WallStats::default());
        b.add_system(StepSet::WallControl, crate::walls::wall_stats_system);
        b.persist_components::<WallBody, ()>("walls")?;
        b.persist::<crate::walls::WallStats>("wall_stats")?;
        Ok(())
    }
}

/// The pressure servo on the walls the scenario names (`walls.servo`).
pub struct ServoPlugin;
impl SimPlugin for ServoPlugin {
    fn name(&self) -> String {
        "wall_servo".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        let w = &b.scenario.walls;
        let (wall_mass, n_wall) = {
            let st = b.world.resource::<crate::store::GrainStore>();
            let m = |side: usize| {
                st.wall_slots[side]
                    .iter()
                    .map(|&k| st.mass[k as usize])
                    .sum()
            };
            let n = |side: usize| st.wall_slots[side].len() as f64;
            ([m(0), m(1)], [n(0), n(1)])
        };
        let g = &b.scenario.grains;
        let m_mean = g.mean_mass();
        let prm = *b.world.resource::<crate::contact::ContactParams>();
        let per_grain = prm.damp_prefactor * m_mean.sqrt();
        b.insert_resource(ServoTarget {
            dashpot_c: w.servo_damping * 2.0 * (prm.kn * m_mean).sqrt() / g.diameter,
            contact_damping: [n_wall[0] * per_grain, n_wall[1] * per_grain],
            pressure: w.pressure,
            mode: crate::walls::ServoMode::Piston,
            wall_mass,
            sigma_sum: 0.0,
            sigma_samples: 0,
        });
        if w.servo == crate::scenario::ServoWalls::Both {
            let mut q = b.world.query::<(Entity, &WallBody)>();
            let bottom: Vec<Entity> = q
                .iter(b.world)
                .filter(|(_, w)| w.bottom)
                .map(|(e, _)| e)
                .collect();
            for e in bottom {
                b.world.entity_mut(e).insert(crate::walls::Servo);
            }
        }
        b.add_system(StepSet::WallControl, servo_system);
        b.persist::<ServoTarget>("servo")?;
        Ok(())
    }
}

/// Steps of P_w at given strains.
pub struct PressureStepsPlugin(pub Vec<PressureStep>);

/// The pending pressure steps, sorted by strain.
#[derive(Resource, Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct PressureSchedule(pub Vec<PressureStep>);

fn pressure_steps_system(
    mut sched: ResMut<PressureSchedule>,
    mut target: ResMut<ServoTarget>,
    clock: Res<crate::clock::Clock>,
) {
    if clock.phase == crate::clock::Phase::Prepare {
        return;
    }
    while let Some(s) = sched.0.first() {
        if clock.strain >= s.at_strain {
            target.pressure = s.pressure;
            sched.0.remove(0);
        } else {
            break;
        }
    }
}

impl SimPlugin for PressureStepsPlugin {
    fn name(&self) -> String {
        "pressure_steps".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        let mut v = self.0.clone();
        v.sort_by(|a, c| a.at_strain.total_cmp(&c.at_strain));
        b.insert_resource(PressureSchedule(v));
        b.add_system(StepSet::WallControl, pressure_steps_system);
        b.persist::<PressureSchedule>("pressure_schedule")?;
        Ok(())
    }
}

/// Body-force zones of one profile kind `K`.
pub struct ZonePlugin<K>(PhantomData<K>);
impl<K> Default for ZonePlugin<K> {
    fn default() -> Self {
        Self(PhantomData)
    }
}
impl<K: ZoneProfile> SimPlugin for ZonePlugin<K> {
    fn name(&self) -> String {
        let n = std::any::type_name::<K>();
        format!("zones<{}>", n.rsplit("::").next().unwrap_or(n))
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        b.add_system(StepSet::BodyForces, zone_system::<K>);
        b.persist_components::<ZoneForce, With<K>>(&self.name())?;
        Ok(())
    }
}

/// Spawn the zone entities of a scenario.
pub fn spawn_zones(world: &mut World, s: &Scenario) {
    for f in &s.forcing {
        for z in f.zones() {
            let base = ZoneForce {
                name: z.name.clone(),
                direction: z.direction,
                amplitude: z.amplitude,
                scale: z.scale,
                anchor: z.anchor,
                offset: z.offset,
                applied: Default::default(),
                work: 0.0,
            };
            match z.profile {
                Profile::Gaussian { sigma } => {
                    world.spawn((base, GaussianZone { sigma }));
                }
                Profile::Rectangular { width } => {
                    world.spawn((base, RectangularZone { width }));
                }
                Profile::Uniform => {
                    world.spawn((base, UniformZone));
                }
                Profile::Linear { length, half_width } => {
                    world.spawn((base, LinearZone { length, half_width }));
                }
            }
        }
    }
}

/// The time-series observable.
pub struct TimeSeriesPlugin(pub u64);
impl SimPlugin for TimeSeriesPlugin {
    fn name(&self) -> String {
        "timeseries".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        let ts = TimeSeries::open(self.0, b.out_dir.as_deref(), b.resuming).map_err(|e| {
            GrainsError::Io {
                message: format!("cannot open timeseries.csv: {e}"),
                path: format!("{:?}", b.out_dir),
            }
        })?;
        b.insert_resource(ts);
        b.add_system(StepSet::Observe, timeseries_system);
        b.persist_with::<TimeSeries>("timeseries", TimeSeries::restore)?;
        Ok(())
    }
}

/// The profile observable.
pub struct ProfilesPlugin(pub u64, pub f64);
impl SimPlugin for ProfilesPlugin {
    fn name(&self) -> String {
        "profiles".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        let p = Profiles::new(self.0, self.1, b.out_dir.as_deref());
        b.insert_resource(p);
        b.add_system(StepSet::Observe, profiles_system);
        b.persist_with::<Profiles>("profiles", Profiles::restore)?;
        Ok(())
    }
}

/// The built-in plugins a scenario calls for, in build order.
pub fn plugins_for(s: &Scenario, walls: bool) -> Vec<Box<dyn SimPlugin>> {
    if s.simple_shear.is_some() {
        return crate::simple_shear::plugins(s);
    }
    let mut v: Vec<Box<dyn SimPlugin>> =
        vec![Box::new(IntegrationPlugin), Box::new(BroadPhasePlugin)];
    let energy = s
        .observables
        .iter()
        .any(|o| matches!(o, Observable::EnergyBudget(_)));
    if s.contact.friction > 0.0 && s.contact.tangential_ratio > 0.0 {
        v.push(Box::new(FrictionalContactPlugin(energy)));
    } else {
        v.push(Box::new(FrictionlessContactPlugin(energy)));
    }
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
    if walls {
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

/// Marker on wall entities' grains and walls, for queries that need structure.
#[derive(Component, Debug, Clone, Copy)]
pub struct Grain {
    /// Stable id (index into `GrainStore::slot_of`).
    pub id: u32,
}

/// Marks a grain glued to a wall.
#[derive(Component, Debug, Clone, Copy)]
pub struct Glued {
    /// The wall entity it belongs to.
    pub wall: Entity,
}

/// Spawn the wall entities.
pub fn spawn_walls(world: &mut World, z: [f64; 2]) -> [Entity; 2] {
    let b = world
        .spawn(WallBody {
            bottom: true,
            z: z[0],
            x_shift: 0.0,
            vx: 0.0,
            vz: 0.0,
            force: Default::default(),
            work: 0.0,
        })
        .id();
    let t = world
        .spawn((
            WallBody {
                bottom: false,
                z: z[1],
                x_shift: 0.0,
                vx: 0.0,
                vz: 0.0,
                force: Default::default(),
                work: 0.0,
            },
            crate::walls::Servo,
        ))
        .id();
    [b, t]
}

/// The rheology profiles observable (`observe::rheology`).
pub struct RheologyPlugin(pub crate::scenario::RheologySpec);
impl SimPlugin for RheologyPlugin {
    fn name(&self) -> String {
        "rheology".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        let s = b.scenario;
        let mu_c = match (self.0.mu_c, &self.0.mu_c_file) {
            (Some(m), _) => Some(m),
            (None, Some(p)) => {
                Some(
                    crate::observe::rheology::read_mu_c(p).map_err(|m| GrainsError::Io {
                        message: m,
                        path: p.clone(),
                    })?,
                )
            }
            (None, None) => None,
        };
        let mu_p = if s.contact.tangential_ratio > 0.0 {
            s.contact.friction
        } else {
            0.0
        };
        let r = crate::observe::Rheology::new(
            self.0.clone(),
            mu_c,
            mu_p,
            s.grains.diameter,
            s.grains.density,
            b.out_dir.as_deref(),
        )
        .with_buffer(crate::observe::rheology::buffer_geometry(&s.forcing));
        b.insert_resource(r);
        // plugins' pair forces (cohesion, ...) on the steps it samples
        b.world
            .resource_mut::<crate::observe::PairForceLog>()
            .request_every(self.0.every);
        b.add_system(StepSet::Observe, crate::observe::rheology::rheology_system);
        b.persist_with::<crate::observe::Rheology>("rheology", crate::observe::Rheology::restore)?;
        Ok(())
    }
}

/// The local shear-rate field Γ̇ observable (`observe::gammadot`).
pub struct ShearRateFieldPlugin(pub crate::scenario::ShearRateFieldSpec);
impl SimPlugin for ShearRateFieldPlugin {
    fn name(&self) -> String {
        "shear_rate_field".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        let g = crate::observe::ShearRateField::new(self.0.clone(), b.out_dir.as_deref());
        b.insert_resource(g);
        b.add_system(
            StepSet::Observe,
            crate::observe::gammadot::shear_rate_field_system,
        );
        b.persist_with::<crate::observe::ShearRateField>(
            "shear_rate_field",
            crate::observe::ShearRateField::restore,
        )?;
        Ok(())
    }
}
