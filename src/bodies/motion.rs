//! How a body moves: free bodies (and those under a constant load or a
//! tether) are integrated with the grains' velocity Verlet, with the same
//! velocity prediction for the force evaluation; fixed and imposed bodies
//! follow their kinematics. The drift also measures how far each body has
//! moved since its candidate grains were listed.

use super::{Body, BodyContacts, BodyState};
use crate::clock::Clock;
use crate::store::GrainStore;
use bevy_ecs::prelude::*;
use glam::DVec2;

/// A body's motion, resolved from [`crate::scenario::MotionSpec`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// Integrated under the contact forces.
    Free,
    /// Never moves.
    Fixed,
    /// Constant velocity and angular velocity.
    Imposed {
        /// Velocity.
        velocity: DVec2,
        /// Angular velocity.
        angular_velocity: f64,
    },
    /// Free, with a constant force and torque.
    Applied {
        /// Force.
        force: DVec2,
        /// Torque.
        torque: f64,
    },
    /// Free, with a spring-dashpot to an anchor moving at `anchor_velocity`.
    Tethered {
        /// Spring constant.
        stiffness: f64,
        /// Dashpot on the velocity relative to the anchor.
        damping: f64,
        /// The anchor's velocity.
        anchor_velocity: DVec2,
    },
}

impl Motion {
    /// From the scenario's declaration.
    pub fn from_spec(m: &crate::scenario::MotionSpec) -> Self {
        use crate::scenario::MotionSpec as M;
        let v = |p: (f64, f64)| DVec2::new(p.0, p.1);
        match *m {
            M::Free => Motion::Free,
            M::Fixed => Motion::Fixed,
            M::Imposed {
                velocity,
                angular_velocity,
            } => Motion::Imposed {
                velocity: v(velocity),
                angular_velocity,
            },
            M::Applied { force, torque } => Motion::Applied {
                force: v(force),
                torque,
            },
            M::Tethered {
                stiffness,
                damping,
                anchor_velocity,
            } => Motion::Tethered {
                stiffness,
                damping,
                anchor_velocity: v(anchor_velocity),
            },
        }
    }

    /// Whether the contact forces move the body (free, applied, tethered).
    pub fn dynamic(&self) -> bool {
        !matches!(self, Motion::Fixed | Motion::Imposed { .. })
    }

    /// The force and torque on the body other than the grains' (`fc`,
    /// `tc`), at its state `s` (positions of this step, predicted
    /// velocities): the load, the tether, or for a kinematic body the
    /// constraint that cancels the grains' push.
    #[inline]
    pub fn external(&self, s: &BodyState, fc: DVec2, tc: f64) -> (DVec2, f64) {
        match *self {
            Motion::Free => (DVec2::ZERO, 0.0),
            Motion::Fixed | Motion::Imposed { .. } => (-fc, -tc),
            Motion::Applied { force, torque } => (force, torque),
            Motion::Tethered {
                stiffness,
                damping,
                anchor_velocity,
            } => (
                -stiffness * s.tether_stretch - damping * (s.vel_pred - anchor_velocity),
                0.0,
            ),
        }
    }
}

/// Open the step for every body (set `Drift`, after the grains' drift):
/// half kick, drift and prediction of the dynamic bodies, the kinematics of
/// the others (which also follow their anchor's z: a wall's, as the servo
/// moves it, or the cell centre's); flags the candidate lists for a rebuild when a body has
/// moved more than half the skin (less the list's range) since they were
/// made.
#[allow(clippy::too_many_arguments)]
pub fn body_drift_system(
    store: Res<GrainStore>,
    list: Res<crate::broad_phase::NeighborList>,
    clock: Res<Clock>,
    mut contacts: ResMut<BodyContacts>,
    mut bodies: Query<(&Body, &mut BodyState)>,
    walls: Query<&crate::walls::WallBody>,
) {
    let dt = clock.dt;
    let h = 0.5 * dt;
    let w = store.width;
    let limit = 0.5 * (list.skin - list.range);
    // the walls have moved already (the grains' drift runs first)
    let mut wz = [(false, 0.0); 2];
    let mut nw = 0;
    for wall in &walls {
        if nw < 2 {
            wz[nw] = (wall.bottom, wall.z);
            nw += 1;
        }
    }
    let mut dirty = false;
    for (b, mut s) in &mut bodies {
        let s = &mut *s;
        // a kinematic body moves with its anchor in z
        let follow = |s: &mut BodyState| {
            let az = crate::forcing::anchor_z(&wz[..nw], b.anchor);
            let dz = az - s.anchor_z;
            s.anchor_z = az;
            DVec2::new(0.0, dz / dt)
        };
        match b.motion {
            Motion::Fixed => {
                let v = follow(s);
                s.vel = v;
                s.vel_pred = v;
                s.pos += v * dt;
            }
            Motion::Imposed {
                velocity,
                angular_velocity,
            } => {
                let v = velocity + follow(s);
                s.vel = v;
                s.omega = angular_velocity;
                s.vel_pred = v;
                s.omega_pred = angular_velocity;
                s.pos += v * dt;
                s.angle += angular_velocity * dt;
            }
            _ => {
                let a = s.force * b.inv_mass;
                let al = s.torque * b.inv_inertia;
                s.vel += a * h;
                s.omega += al * h;
                s.pos += s.vel * dt;
                s.angle += s.omega * dt;
                s.vel_pred = s.vel + a * h;
                s.omega_pred = s.omega + al * h;
                if let Motion::Tethered {
                    anchor_velocity, ..
                } = b.motion
                {
                    s.tether_stretch += (s.vel - anchor_velocity) * dt;
                }
            }
        }
        if s.pos.x < 0.0 || s.pos.x >= w {
            s.pos.x = s.pos.x.rem_euclid(w);
        }
        let mut d = s.pos - s.pos_ref;
        if d.x > 0.5 * w {
            d.x -= w;
        } else if d.x < -0.5 * w {
            d.x += w;
        }
        if d.length() + (s.angle - s.angle_ref).abs() * b.reach > limit {
            dirty = true;
        }
    }
    if dirty {
        contacts.dirty = true;
    }
}

/// Close the step for every dynamic body (set `Kick`, after the grains'
/// kick): the second half kick. With the energy budget, reports the
/// dynamic bodies' kinetic energy and the grain–body springs' stored
/// energy (a fixed or imposed body's motion is the constraint's: the work
/// that holds it is booked instead).
pub fn body_kick_system(
    clock: Res<Clock>,
    contacts: Res<BodyContacts>,
    mut bodies: Query<(&Body, &mut BodyState)>,
    energy: Option<ResMut<crate::observe::energy::PluginEnergy>>,
) {
    let h = 0.5 * clock.dt;
    let mut kinetic = 0.0;
    for (b, mut s) in &mut bodies {
        // a kinematic body's motion is the constraint's, which books the
        // work it does (as the walls' glued grains, it has no kinetic term)
        if b.motion.dynamic() {
            let (f, t) = (s.force, s.torque);
            s.vel += f * b.inv_mass * h;
            s.omega += t * b.inv_inertia * h;
            kinetic += 0.5 * b.mass * s.vel.length_squared() + 0.5 * b.inertia * s.omega * s.omega;
        }
    }
    if contacts.energy
        && let Some(mut e) = energy
    {
        e.potential += kinetic + contacts.elastic;
    }
}

/// The watchdog's checks of the bodies (set `Observe`, before the
/// watchdog's own, at its interval): a body whose state is not finite, or
/// a grain overlapping a body by more than `watchdog.max_overlap` of its
/// diameter, stops the run as the grains' own checks do.
pub fn body_watchdog_system(
    wd: Option<ResMut<crate::watchdog::Watchdog>>,
    clock: Res<Clock>,
    contacts: Res<BodyContacts>,
    bodies: Query<(&Body, &BodyState)>,
) {
    let Some(mut wd) = wd else { return };
    if wd.tripped.is_some() || !clock.step.is_multiple_of(wd.every) {
        return;
    }
    let diag = |limit: &str, grain, value, threshold, message| crate::watchdog::Diagnostic {
        step: clock.step,
        limit: limit.into(),
        grain,
        value,
        threshold,
        message,
    };
    for (b, s) in &bodies {
        let ok = s.pos.is_finite()
            && s.angle.is_finite()
            && s.vel.is_finite()
            && s.omega.is_finite()
            && s.force.is_finite()
            && s.torque.is_finite();
        if !ok {
            wd.tripped = Some(diag(
                "non_finite",
                None,
                f64::NAN,
                0.0,
                format!(
                    "body {} (`{}`) has a non-finite state at step {} (pos {:?}, vel {:?})",
                    b.index, b.name, clock.step, s.pos, s.vel
                ),
            ));
            return;
        }
    }
    let (rel, id, body) = contacts.worst_overlap;
    if rel > wd.max_overlap {
        let th = wd.max_overlap;
        wd.tripped = Some(diag(
            "overlap",
            Some(id),
            rel,
            th,
            format!(
                "grain {id} overlaps body {body} by {rel:.4} of its diameter at step {} (limit {th}): the time step is too long for the forces on the body, or the body is driven too hard",
                clock.step
            ),
        ));
    }
}
