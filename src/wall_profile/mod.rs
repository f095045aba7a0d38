//! Walls of any profile (issue 17): a wall may be a rigid periodic line —
//! flat, sinusoidal, a sawtooth or any polyline ([`crate::scenario::WallProfile`])
//! — instead of a row of glued grains. It moves as the glued walls do (±V
//! along x, the pressure servo in z, [`crate::walls`]): only its contacts
//! differ. The grains touch its segments with the scenario's contact laws
//! ([`contact`]), as they touch a rigid body's parts, and the z sum of
//! those contact forces is the wall's normal force the servo reads.
//!
//! Only a scenario with a profiled wall gets [`WallProfilePlugin`] (from
//! [`crate::core_plugins::plugins_for`]): a cell of glued-grain walls runs
//! exactly the systems it ran before. The plugin adds, through
//! `add_system`, the contact system of the scenario's laws (`Contacts`,
//! after the grain–grain kernel and the bodies), the watchdog's overlap
//! check ([`contact::profile_watchdog_system`], `Observe`) and, with the
//! `Snapshots` observable, [`output::profile_outline_system`] (`Observe`). Its state,
//! [`ProfileContacts`] (the candidate pairs with their springs), is
//! checkpointed under `wall_profile_contacts`.
//!
//! Geometry: the wall's frame has x along the wall (moving with it) and h
//! towards the grains from the wall's *reference line*, at the wall's z:
//! the profile's mean line. The gap and the strain are measured between
//! the two reference lines, as between the glued walls' centre lines.

pub mod contact;
pub mod geometry;
pub mod output;

pub use contact::{ProfileContacts, profile_contact_system};
pub use geometry::ProfileGeometry;

use crate::contact::{Laws, NormalLaw, TangentialLaw, WithLaws};
use crate::error::GrainsError;
use crate::plugin::{SimBuilder, SimPlugin};
use crate::schedule::StepSet;
use bevy_ecs::prelude::*;

/// The geometry of each wall's profile (bottom, top; `None` for a wall of
/// grains), built from the scenario (a resource, not checkpointed).
#[derive(Resource, Debug, Clone, Default)]
pub struct WallProfiles(pub [Option<ProfileGeometry>; 2]);

impl WallProfiles {
    /// The profiles a (validated) scenario declares.
    pub fn of(s: &crate::scenario::Scenario) -> Self {
        let g = |bottom: bool| {
            ProfileGeometry::from_spec(s.walls.profile_of(bottom), s.cell.width, bottom)
                .ok()
                .flatten()
        };
        WallProfiles([g(true), g(false)])
    }

    /// The highest point of a wall's surface above its reference line,
    /// towards the grains: the profile's top, or `grain_top` (half the
    /// largest diameter) for a wall of grains.
    pub fn surface(&self, bottom: bool, grain_top: f64) -> f64 {
        match &self.0[usize::from(!bottom)] {
            Some(g) => g.h_max,
            None => grain_top,
        }
    }
}

/// Profiled walls: their contacts, their state in the checkpoint and
/// their outlines beside the snapshots.
pub struct WallProfilePlugin {
    /// Whether the scenario measures the energy budget.
    pub energy: bool,
}

impl SimPlugin for WallProfilePlugin {
    fn name(&self) -> String {
        "wall_profile".into()
    }

    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        let profiles = WallProfiles::of(b.scenario);
        let prm = *b.world.resource::<crate::contact::ContactParams>();
        let friction = b
            .scenario
            .walls
            .profile_friction
            .unwrap_or(b.scenario.contact.friction);
        b.insert_resource(ProfileContacts {
            profiled: [profiles.0[0].is_some(), profiles.0[1].is_some()],
            friction,
            ..Default::default()
        });
        b.insert_resource(profiles);
        crate::contact::laws::dispatch(
            &prm.normal,
            &prm.tangential,
            Schedule {
                b,
                energy: self.energy,
            },
        );
        if let Some(every) = b.scenario.observables.iter().find_map(|o| match o {
            crate::scenario::Observable::Snapshots(sn) => Some(sn.every),
            _ => None,
        }) && let Some(dir) = b.out_dir.clone()
        {
            b.insert_resource(output::ProfileOutlines { every, dir });
            b.add_system(StepSet::Observe, output::profile_outline_system);
        }
        b.add_system(StepSet::Observe, contact::profile_watchdog_system);
        b.persist::<ProfileContacts>("wall_profile_contacts")?;
        Ok(())
    }
}

/// Schedule the contact system of the scenario's laws.
struct Schedule<'a, 'w> {
    b: &'a mut SimBuilder<'w>,
    energy: bool,
}

impl WithLaws for Schedule<'_, '_> {
    type Out = ();
    fn run<N: NormalLaw, T: TangentialLaw>(self, _laws: Laws<N, T>) {
        if self.energy {
            self.b
                .add_system(StepSet::Contacts, profile_contact_system::<N, T, true>);
        } else {
            self.b
                .add_system(StepSet::Contacts, profile_contact_system::<N, T, false>);
        }
    }
}
