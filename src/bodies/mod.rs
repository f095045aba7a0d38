//! Rigid bodies of any shape (parry2d): entities with a shape
//! ([`shape::BodyShape`]: ball, cuboid, capsule, convex polygon, or a
//! compound of these), a mass and a moment of inertia, and a motion
//! ([`motion::Motion`]: free, fixed, imposed, under a constant load, or
//! tethered), declared in the scenario's `bodies: [...]`
//! ([`crate::scenario::BodySpec`]). The grains touch them through
//! [`contact`], with the scenario's contact laws.
//!
//! Only a scenario with bodies gets [`BodiesPlugin`] (from
//! [`crate::core_plugins::plugins_for`]); the disk–disk kernel is not
//! touched, so a scene without bodies runs the code it ran before. In a
//! step: the bodies drift after the grains (`Drift`), their contacts are
//! added after the grain–grain kernel (`Contacts`), they are kicked after
//! the grains (`Kick`) and logged and checked in `Observe` (`bodies.csv`,
//! with the snapshots their outlines, and the watchdog's limits: a
//! non-finite body, a grain–body overlap above `watchdog.max_overlap`).
//!
//! Energy: with the energy budget, the bodies report through
//! [`crate::observe::energy::PluginEnergy`]: `work` is the work done on the
//! bodies by everything but the grains (the constant load, the tether, the
//! constraint holding a fixed or imposed body), `potential` the free
//! bodies' kinetic energy plus the grain–body springs' stored energy, and
//! `dissipation` what the grain–body contacts dissipated (the trapezoidal
//! work of their forces on grains and bodies less the change of their
//! stored energy), so `energy.csv`'s `w_plugin`, `u_plugin` and `d_plugin`
//! hold the bodies' share.

pub mod contact;
pub mod motion;
pub mod output;
pub mod shape;

pub use contact::{BodyContacts, Collider, body_contact_system};
pub use motion::{Motion, body_drift_system, body_kick_system, body_watchdog_system};
pub use shape::BodyShape;

use crate::contact::{Laws, NormalLaw, TangentialLaw, WithLaws};
use crate::error::GrainsError;
use crate::plugin::{SimBuilder, SimFinish, SimPlugin};
use crate::scenario::{Anchor, Scenario};
use crate::schedule::StepSet;
use bevy_ecs::prelude::*;
use glam::DVec2;
use serde::{Deserialize, Serialize};

/// What does not change in a body: its shape (in the frame of its centre
/// of mass), mass, inertia and motion (a component; rebuilt from the
/// scenario on resume).
#[derive(Component, Debug, Clone)]
pub struct Body {
    /// Its index in the scenario's `bodies` list.
    pub index: u32,
    /// Its name.
    pub name: String,
    /// The shape, centred on the centre of mass.
    pub shape: BodyShape,
    /// Mass.
    pub mass: f64,
    /// 1/mass.
    pub inv_mass: f64,
    /// Moment of inertia about the centre of mass.
    pub inertia: f64,
    /// 1/inertia.
    pub inv_inertia: f64,
    /// How it moves.
    pub motion: Motion,
    /// What a fixed or imposed body's z follows (the walls' servo moves
    /// them; a free body ignores it).
    pub anchor: Anchor,
    /// Largest distance of the shape from the centre of mass.
    pub reach: f64,
    /// Its colliders' range in [`BodyContacts::colliders`].
    pub colliders: std::ops::Range<usize>,
}

/// The state of a body (a component, checkpointed).
#[derive(Component, Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BodyState {
    /// Centre of mass, x wrapped into the period.
    pub pos: DVec2,
    /// Orientation (radians, unwrapped).
    pub angle: f64,
    /// Velocity (synchronised after the kick; v_{n+½} during the step).
    pub vel: DVec2,
    /// Angular velocity.
    pub omega: f64,
    /// Predicted velocity for the force evaluation.
    pub vel_pred: DVec2,
    /// Predicted angular velocity.
    pub omega_pred: f64,
    /// Total force of this step (what the kick applies).
    pub force: DVec2,
    /// Total torque of this step.
    pub torque: f64,
    /// The grains' contact force on the body this step.
    pub contact_force: DVec2,
    /// The grains' contact torque this step.
    pub contact_torque: f64,
    /// The other force this step (load, tether, constraint).
    pub external_force: DVec2,
    /// The other torque this step.
    pub external_torque: f64,
    /// Tethered: the centre of mass less the anchor point.
    pub tether_stretch: DVec2,
    /// z of the body's anchor (the cell centre or a wall's centre line) at
    /// the last step: a fixed or imposed body moves with it in z.
    pub anchor_z: f64,
    /// Position when the candidate grains were last listed.
    pub pos_ref: DVec2,
    /// Angle when the candidate grains were last listed.
    pub angle_ref: f64,
}

/// A body where a scenario puts it: the shape about its centre of mass,
/// the centre of mass and the angle.
#[derive(Debug, Clone)]
pub struct Placement {
    /// The shape, centred on its centre of mass.
    pub shape: BodyShape,
    /// Centre of mass (x wrapped).
    pub pos: DVec2,
    /// Angle.
    pub angle: f64,
    /// z of its anchor.
    pub anchor_z: f64,
}

impl Placement {
    /// Whether a disk of radius `r` at `c` overlaps the body.
    pub fn overlaps(&self, c: DVec2, r: f64, width: f64) -> bool {
        let mut d = c - self.pos;
        d.x -= width * (d.x / width).round();
        let rot = DVec2::new(self.angle.cos(), self.angle.sin());
        (0..self.shape.parts.len()).any(|k| self.shape.touch(k, rot, d, r).is_some())
    }
}

/// The bodies of a (validated) scenario placed in a cell whose walls'
/// centre lines are at `wall_z` (`None`: no walls, the anchors at z = 0).
pub fn placements(s: &Scenario, wall_z: Option<[f64; 2]>) -> Vec<Placement> {
    let (zb, zt) = wall_z.map_or((0.0, 0.0), |w| (w[0], w[1]));
    s.bodies
        .iter()
        .filter_map(|b| {
            let shape = BodyShape::from_spec(&b.shape).ok()?;
            let com = shape.centroid();
            let z0 = match b.anchor {
                Anchor::Center => 0.5 * (zb + zt),
                Anchor::BottomWall => zb,
                Anchor::TopWall => zt,
            };
            let rot = DVec2::new(b.angle.cos(), b.angle.sin());
            let origin = DVec2::new(b.position.0, z0 + b.position.1);
            let mut pos = origin + shape::rotate(rot, com);
            pos.x = pos.x.rem_euclid(s.cell.width);
            Some(Placement {
                shape: shape.shifted(com),
                pos,
                angle: b.angle,
                anchor_z: z0,
            })
        })
        .collect()
}

/// Spawn the body entities of a scenario (walls at `wall_z`) and return
/// the empty candidate lists of their parts.
pub fn spawn_bodies(world: &mut World, s: &Scenario, wall_z: Option<[f64; 2]>) -> BodyContacts {
    let mut contacts = BodyContacts::default();
    for (i, (b, p)) in s.bodies.iter().zip(placements(s, wall_z)).enumerate() {
        let density = b.density.unwrap_or(s.grains.density);
        let (mass, inertia) = p.shape.mass_and_inertia(density, b.mass, b.inertia);
        let motion = Motion::from_spec(&b.motion);
        let first = contacts.colliders.len();
        for part in 0..p.shape.parts.len() {
            contacts.colliders.push(Collider {
                body: i as u32,
                part: part as u32,
                ..Default::default()
            });
        }
        let (vel, omega) = match motion {
            Motion::Fixed => (DVec2::ZERO, 0.0),
            Motion::Imposed {
                velocity,
                angular_velocity,
            } => (velocity, angular_velocity),
            _ => (DVec2::new(b.velocity.0, b.velocity.1), b.angular_velocity),
        };
        let reach = p.shape.bounding_radius();
        world.spawn((
            Body {
                index: i as u32,
                name: b.name.clone(),
                shape: p.shape,
                mass,
                inv_mass: 1.0 / mass,
                inertia,
                inv_inertia: 1.0 / inertia,
                motion,
                anchor: b.anchor,
                reach,
                colliders: first..contacts.colliders.len(),
            },
            BodyState {
                pos: p.pos,
                angle: p.angle,
                vel,
                omega,
                vel_pred: vel,
                omega_pred: omega,
                pos_ref: p.pos,
                angle_ref: p.angle,
                anchor_z: p.anchor_z,
                ..Default::default()
            },
        ));
    }
    contacts
}

/// Every body's state, in the scenario's order (tests, scripts).
pub fn states(world: &mut World) -> Vec<BodyState> {
    let mut q = world.query::<(&Body, &BodyState)>();
    let mut v: Vec<(u32, BodyState)> = q.iter(world).map(|(b, s)| (b.index, s.clone())).collect();
    v.sort_by_key(|x| x.0);
    v.into_iter().map(|x| x.1).collect()
}

/// Every body's static data, in the scenario's order.
pub fn bodies(world: &mut World) -> Vec<Body> {
    let mut q = world.query::<&Body>();
    let mut v: Vec<Body> = q.iter(world).cloned().collect();
    v.sort_by_key(|b| b.index);
    v
}

/// The rigid bodies of a scenario: their entities, candidate lists, the
/// systems that move them and their contacts, `bodies.csv`, and their
/// outlines beside the snapshots.
pub struct BodiesPlugin {
    /// Whether the scenario measures the energy budget.
    pub energy: bool,
}

impl SimPlugin for BodiesPlugin {
    fn name(&self) -> String {
        "bodies".into()
    }

    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        let wall_z = {
            let mut q = b.world.query::<&crate::walls::WallBody>();
            let mut z = [None, None];
            for w in q.iter(b.world) {
                z[usize::from(!w.bottom)] = Some(w.z);
            }
            match z {
                [Some(lo), Some(hi)] => Some([lo, hi]),
                _ => None,
            }
        };
        let mut contacts = spawn_bodies(b.world, b.scenario, wall_z);
        contacts.energy = self.energy;
        b.insert_resource(contacts);
        b.add_system(StepSet::Drift, body_drift_system);
        let prm = *b.world.resource::<crate::contact::ContactParams>();
        crate::contact::laws::dispatch(
            &prm.normal,
            &prm.tangential,
            Schedule {
                b,
                energy: self.energy,
            },
        );
        b.add_system(StepSet::Kick, body_kick_system);
        let log =
            output::BodyLog::open(b.scenario, b.out_dir.as_deref(), b.resuming).map_err(|e| {
                GrainsError::Io {
                    message: format!("cannot open bodies.csv: {e}"),
                    path: b
                        .out_dir
                        .as_deref()
                        .map(|d| d.join("bodies.csv").display().to_string())
                        .unwrap_or_default(),
                }
            })?;
        b.insert_resource(log);
        b.add_system(StepSet::Observe, output::body_log_system);
        b.add_system(StepSet::Observe, body_watchdog_system);
        b.persist_components::<BodyState, ()>("bodies")?;
        b.persist::<BodyContacts>("body_contacts")?;
        b.persist_with::<output::BodyLog>("body_log", output::BodyLog::restore)?;
        Ok(())
    }

    fn finish(&self, f: &mut SimFinish) -> Result<(), GrainsError> {
        match f
            .world
            .get_resource::<output::BodyLog>()
            .and_then(|l| l.write_error())
        {
            Some(e) => Err(GrainsError::Io {
                message: e,
                path: "bodies.csv".into(),
            }),
            None => Ok(()),
        }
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
                .add_system(StepSet::Contacts, body_contact_system::<N, T, true>);
        } else {
            self.b
                .add_system(StepSet::Contacts, body_contact_system::<N, T, false>);
        }
    }
}
