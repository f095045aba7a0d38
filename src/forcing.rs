//! Body-force zones: an axis profile × a direction × an amplitude, placed
//! relative to the cell centre or a wall. Each zone is an entity carrying a
//! [`ZoneForce`] and one profile component; each profile kind has its own
//! plugin and system, scheduled only when a scenario has such a zone.

use crate::scenario::{Anchor, Axis, Scale};
use crate::store::{FREE, GrainStore};
use crate::walls::WallBody;
use bevy_ecs::prelude::*;
use glam::DVec2;

/// The common part of a zone.
#[derive(Component, Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ZoneForce {
    /// Name, for outputs.
    pub name: String,
    /// Direction of the force.
    pub direction: Axis,
    /// Signed amplitude.
    pub amplitude: f64,
    /// Per mass or per grain.
    pub scale: Scale,
    /// What z is measured from.
    pub anchor: Anchor,
    /// Offset of the profile centre from the anchor.
    pub offset: f64,
    /// Total force the zone applied at the last step.
    pub applied: DVec2,
    /// Work the zone did on the grains at the last step, Σ f · v dt.
    pub work: f64,
}

/// A z profile of a zone kind.
pub trait ZoneProfile: Component + Send + Sync + 'static {
    /// The profile's value at distance `u` from its centre.
    fn value(&self, u: f64) -> f64;
    /// Beyond |u| > reach the value is zero (or below 1e-14 for a Gaussian).
    fn reach(&self) -> f64;
}

/// Gaussian profile exp(−u²/2σ²), cut at 8σ.
#[derive(Component, Debug, Clone, Copy)]
pub struct GaussianZone {
    /// σ.
    pub sigma: f64,
}
impl ZoneProfile for GaussianZone {
    #[inline]
    fn value(&self, u: f64) -> f64 {
        let x = u / self.sigma;
        (-0.5 * x * x).exp()
    }
    fn reach(&self) -> f64 {
        8.0 * self.sigma
    }
}

/// Rectangular profile Π(u/w).
#[derive(Component, Debug, Clone, Copy)]
pub struct RectangularZone {
    /// w.
    pub width: f64,
}
impl ZoneProfile for RectangularZone {
    #[inline]
    fn value(&self, u: f64) -> f64 {
        if u.abs() < 0.5 * self.width { 1.0 } else { 0.0 }
    }
    fn reach(&self) -> f64 {
        0.5 * self.width
    }
}

/// Uniform profile.
#[derive(Component, Debug, Clone, Copy)]
pub struct UniformZone;
impl ZoneProfile for UniformZone {
    #[inline]
    fn value(&self, _u: f64) -> f64 {
        1.0
    }
    fn reach(&self) -> f64 {
        f64::INFINITY
    }
}

/// Linear profile u/length within |u| < half_width.
#[derive(Component, Debug, Clone, Copy)]
pub struct LinearZone {
    /// Scale of u.
    pub length: f64,
    /// Half width of the band.
    pub half_width: f64,
}
impl ZoneProfile for LinearZone {
    #[inline]
    fn value(&self, u: f64) -> f64 {
        if u.abs() < self.half_width {
            u / self.length
        } else {
            0.0
        }
    }
    fn reach(&self) -> f64 {
        self.half_width
    }
}

/// z of each anchor from the current wall positions (centre 0 without walls).
pub fn anchor_z(walls: &[(bool, f64)], anchor: Anchor) -> f64 {
    let bot = walls.iter().find(|w| w.0).map(|w| w.1);
    let top = walls.iter().find(|w| !w.0).map(|w| w.1);
    match anchor {
        Anchor::BottomWall => bot.unwrap_or(0.0),
        Anchor::TopWall => top.unwrap_or(0.0),
        Anchor::Center => match (bot, top) {
            (Some(b), Some(t)) => 0.5 * (b + t),
            _ => 0.0,
        },
    }
}

/// Add the forces of every zone of profile kind `K` (set `BodyForces`).
pub fn zone_system<K: ZoneProfile>(
    mut store: ResMut<GrainStore>,
    mut zones: Query<(&mut ZoneForce, &K)>,
    walls: Query<&WallBody>,
    clock: Res<crate::clock::Clock>,
    list: Res<crate::broad_phase::NeighborList>,
) {
    let dt = clock.dt;
    let mut wz = [(false, 0.0); 2];
    let mut nw = 0;
    for w in &walls {
        if nw < 2 {
            wz[nw] = (w.bottom, w.z);
            nw += 1;
        }
    }
    let st = &mut *store;
    for (mut zone, prof) in &mut zones {
        let c = anchor_z(&wz[..nw], zone.anchor) + zone.offset;
        let reach = prof.reach();
        let dir = match zone.direction {
            Axis::X => DVec2::X,
            Axis::Z => DVec2::Y,
        };
        let per_mass = zone.scale == Scale::PerMass;
        let amp = zone.amplitude;
        let mut total = DVec2::ZERO;
        let mut work = 0.0;
        // only the cell rows the band can reach (grains have moved less
        // than half the skin since the list sorted them by row); the same
        // grains in the same order as a scan of every slot
        let slots = list.grid.slots_in_band(
            c - reach,
            c + reach,
            0.5 * list.skin * (1.0 + 1e-9),
            st.len(),
        );
        for k in slots {
            if st.body[k] != FREE {
                continue;
            }
            let u = st.pos[k].y - c;
            if u.abs() > reach {
                continue;
            }
            let mut f = amp * prof.value(u);
            if per_mass {
                f *= st.mass[k];
            }
            let fv = f * dir;
            st.force[k] += fv;
            total += fv;
            work += fv.dot(st.vel_pred[k]) * dt;
        }
        zone.applied = total;
        zone.work = work;
    }
}

use crate::error::GrainsError;
use crate::plugin::{SimBuilder, SimPlugin};
use crate::schedule::StepSet;
use std::marker::PhantomData;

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
pub fn spawn_zones(world: &mut World, s: &crate::scenario::Scenario) {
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
                crate::scenario::Profile::Gaussian { sigma } => {
                    world.spawn((base, GaussianZone { sigma }));
                }
                crate::scenario::Profile::Rectangular { width } => {
                    world.spawn((base, RectangularZone { width }));
                }
                crate::scenario::Profile::Uniform => {
                    world.spawn((base, UniformZone));
                }
                crate::scenario::Profile::Linear { length, half_width } => {
                    world.spawn((base, LinearZone { length, half_width }));
                }
            }
        }
    }
}
