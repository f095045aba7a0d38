//! Grain–profile contacts: the rigid body path of [`crate::bodies`] for a
//! wall. Each profiled wall keeps its candidate (grain, segment) pairs,
//! sorted by grain id then segment, with each pair's contact state,
//! tangential spring and last force in arrays aligned with them. The
//! candidates are listed again when the neighbour list is rebuilt or the
//! wall has moved `h = (skin − range)/2` since the last listing (the
//! argument of [`crate::bodies::contact`]: a candidate is a grain whose
//! disk grown by `skin + h` meets the segment), the springs
//! of the pairs still listed carried over by a merge.
//!
//! A touching pair gets the scenario's contact laws, monomorphised, with
//! the grain's mass (the wall is driven: its mass is infinite, as a glued
//! grain's is) and the grain's radius (a segment is flat). The wall's
//! velocity is its (V_x, v_z) of the step. Walls, pairs and the force sums
//! go in a fixed order on one thread: the sums do not depend on the
//! thread count.

use super::WallProfiles;
use crate::broad_phase::{NeighborList, OPEN, PairForce, SLIDING, STICKING};
use crate::clock::Clock;
use crate::contact::ContactModel;
use crate::contact::laws::{NormalLaw, PairGeometry, TangentialLaw};
use crate::store::GrainStore;
use crate::walls::WallBody;
use bevy_ecs::prelude::*;
use glam::DVec2;
use serde::{Deserialize, Serialize};

/// One profiled wall's candidate pairs.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct WallPairs {
    /// `id << 32 | segment` of each candidate, increasing.
    pub keys: Vec<u64>,
    /// Contact state of each ([`OPEN`], [`STICKING`], [`SLIDING`]).
    pub state: Vec<u8>,
    /// Tangential spring of each.
    pub hist: Vec<DVec2>,
    /// Force and torque on the grain of each this step.
    pub out: Vec<PairForce>,
    /// The wall's (x shift, z) when the candidates were listed.
    pub at: DVec2,
}

/// The grain–profile contacts of a run (a resource, checkpointed).
#[derive(Resource, Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ProfileContacts {
    /// Bottom and top wall's pairs (empty for a wall of grains).
    pub walls: [WallPairs; 2],
    /// Whether each wall (bottom, top) is a profile.
    pub profiled: [bool; 2],
    /// The contact force the grains exert on each wall this step (what
    /// [`crate::walls::wall_force_system`] takes for a profiled wall).
    pub force: [DVec2; 2],
    /// The neighbour list's build count at the last listing.
    pub builds: u64,
    /// Candidate listings so far.
    pub rebuilds: u64,
    /// Stored energy of the grain–profile springs after the last step.
    pub elastic: f64,
    /// The largest overlap over the grain's diameter this step, the
    /// grain's stable id and its wall (0 bottom, 1 top).
    pub worst_overlap: (f64, u32, u8),
    /// The largest overlap over the grain's diameter since the start.
    pub max_overlap: f64,
    /// Friction coefficient of the grain–profile contacts.
    pub friction: f64,
}

impl ProfileContacts {
    /// Contacts in touch now.
    pub fn touching(&self) -> usize {
        self.walls
            .iter()
            .map(|w| w.state.iter().filter(|&&s| s != OPEN).count())
            .sum()
    }
}

/// A grain's position in a wall's frame (x from the wall's origin wrapped
/// into [0, width), h towards the grains from the reference line).
#[inline(always)]
fn wall_frame(p: DVec2, w: &WallBody, width: f64) -> DVec2 {
    let s = if w.bottom { 1.0 } else { -1.0 };
    DVec2::new((p.x - w.x_shift).rem_euclid(width), s * (p.y - w.z))
}

fn rebuild(
    pairs: &mut WallPairs,
    st: &GrainStore,
    geo: &super::ProfileGeometry,
    w: &WallBody,
    margin: f64,
) {
    let old = std::mem::take(pairs);
    let mut q = 0;
    for id in 0..st.len() as u32 {
        let k = st.slot_of[id as usize] as usize;
        if st.inv_mass[k] == 0.0 {
            continue;
        }
        let c = wall_frame(st.pos[k], w, st.width);
        let reach = st.radius[k] + margin;
        if c.y - reach > geo.h_max || c.y + reach < geo.h_min {
            continue;
        }
        for s in 0..geo.len() {
            let ci = geo.image(s, c);
            if ci.x + reach < geo.lo[s].x
                || ci.x - reach > geo.hi[s].x
                || ci.y + reach < geo.lo[s].y
                || ci.y - reach > geo.hi[s].y
                || geo.distance(s, c) >= reach
            {
                continue;
            }
            let key = (u64::from(id) << 32) | s as u64;
            while q < old.keys.len() && old.keys[q] < key {
                q += 1;
            }
            pairs.keys.push(key);
            if q < old.keys.len() && old.keys[q] == key {
                pairs.state.push(old.state[q]);
                pairs.hist.push(old.hist[q]);
                pairs.out.push(old.out[q]);
            } else {
                pairs.state.push(OPEN);
                pairs.hist.push(DVec2::ZERO);
                pairs.out.push(PairForce::default());
            }
        }
    }
    pairs.at = DVec2::new(w.x_shift, w.z);
}

/// Grain–profile contact forces for the laws `N`, `T` (set `Contacts`,
/// after the grain–grain kernel and the bodies): each touching pair's
/// force is added to its grain, and their sum on each wall is kept in
/// [`ProfileContacts::force`]. With `ENERGY`, the springs' stored energy
/// and the contacts' dissipation (the trapezoidal work of the pair forces
/// on the grains and on the walls, less the change of the stored energy)
/// go to [`crate::observe::energy::PluginEnergy`]; the walls' own work is
/// booked by the walls, as for glued grains.
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
pub fn profile_contact_system<N: NormalLaw, T: TangentialLaw, const ENERGY: bool>(
    mut store: ResMut<GrainStore>,
    list: Res<NeighborList>,
    model: Res<ContactModel<N, T>>,
    clock: Res<Clock>,
    profiles: Res<WallProfiles>,
    mut contacts: ResMut<ProfileContacts>,
    walls: Query<&WallBody>,
    energy: Option<ResMut<crate::observe::energy::PluginEnergy>>,
) {
    let dt = clock.dt;
    let laws = &model.laws;
    let st = &mut *store;
    let pc = &mut *contacts;
    let mut wall: [Option<WallBody>; 2] = [None, None];
    for w in &walls {
        wall[usize::from(!w.bottom)] = Some(w.clone());
    }
    let h = 0.5 * (list.skin - list.range);
    let moved = (0..2).any(|side| {
        pc.profiled[side]
            && wall[side]
                .as_ref()
                .is_some_and(|w| (DVec2::new(w.x_shift, w.z) - pc.walls[side].at).length() > h)
    });
    if pc.builds != list.builds || moved {
        let margin = list.skin + h;
        for side in 0..2 {
            if let (Some(geo), Some(w)) = (&profiles.0[side], &wall[side]) {
                rebuild(&mut pc.walls[side], st, geo, w, margin);
            }
        }
        pc.builds = list.builds;
        pc.rebuilds += 1;
    }
    let mu = pc.friction;
    let (mut e_normal, mut e_tangential, mut work2, mut w_walls) = (0.0, 0.0, 0.0, 0.0);
    let mut worst = (0.0f64, 0u32, 0u8);
    for side in 0..2 {
        let (Some(geo), Some(w)) = (&profiles.0[side], &wall[side]) else {
            continue;
        };
        let s = if w.bottom { 1.0 } else { -1.0 };
        let v_wall = DVec2::new(w.vx, w.vz);
        let pairs = &mut pc.walls[side];
        let mut fw = DVec2::ZERO;
        // the pairs come grain by grain: the grain's frame once per grain
        let (mut last, mut k, mut r, mut c) = (usize::MAX, 0, 0.0, DVec2::ZERO);
        for q in 0..pairs.keys.len() {
            let id = (pairs.keys[q] >> 32) as usize;
            let seg = (pairs.keys[q] & 0xffff_ffff) as usize;
            if id != last {
                last = id;
                k = st.slot_of[id] as usize;
                r = st.radius[k];
                c = wall_frame(st.pos[k], w, st.width);
            }
            let old = pairs.out[q];
            let Some(t) = geo.touch(seg, c, r) else {
                if pairs.state[q] != OPEN {
                    pairs.state[q] = OPEN;
                    pairs.hist[q] = DVec2::ZERO;
                    pairs.out[q] = PairForce::default();
                    if ENERGY {
                        work2 += old.f.dot(st.vel[k]) + old.t * st.omega[k];
                    }
                }
                continue;
            };
            if t.delta > worst.0 * 2.0 * r {
                worst = (t.delta / (2.0 * r), id as u32, side as u8);
            }
            // the normal in the cell's frame (the top wall's frame is mirrored)
            let n = DVec2::new(t.n.x, s * t.n.y);
            let pg = laws.pair(PairGeometry {
                meff: st.mass[k],
                reff: r,
            });
            let v_grain = st.vel_pred[k] - st.omega_pred[k] * r * n.perp();
            let vrel = v_wall - v_grain;
            // the force on the wall
            let sf = laws.surface_force(&pg, t.delta, n, vrel, &mut pairs.hist[q], dt, mu);
            let (f, cc, kt) = (sf.f, sf.c, sf.kt);
            let state = if sf.sliding { SLIDING } else { STICKING };
            let on_grain = PairForce { f: -f, t: r * cc };
            st.force[k] += on_grain.f;
            st.torque[k] += on_grain.t;
            fw += f;
            pairs.state[q] = state;
            pairs.out[q] = on_grain;
            if ENERGY {
                e_normal += laws.normal.energy_term(&pg.0, t.delta);
                if T::FRICTION {
                    e_tangential += laws
                        .tangential
                        .energy_term(kt, pairs.hist[q].length_squared());
                }
                work2 += (old.f + on_grain.f).dot(st.vel[k]) + (old.t + on_grain.t) * st.omega[k];
            }
        }
        if ENERGY {
            w_walls += 0.5 * dt * (pc.force[side] + fw).dot(v_wall);
        }
        pc.force[side] = fw;
    }
    pc.worst_overlap = worst;
    pc.max_overlap = pc.max_overlap.max(worst.0);
    if ENERGY {
        let elastic = 0.5
            * (laws.normal.energy_of_sum(e_normal) + laws.tangential.energy_of_sum(e_tangential));
        let w_contacts = 0.5 * dt * work2 + w_walls;
        let dissipation = -w_contacts - (elastic - pc.elastic);
        pc.elastic = elastic;
        if let Some(mut e) = energy {
            e.potential += elastic;
            e.dissipation += dissipation;
        }
    }
}

/// Stop the run when a grain overlaps a profiled wall by more than the
/// watchdog's `max_overlap` of its diameter (set `Observe`, at the
/// watchdog's interval), as a grain–body overlap does.
pub fn profile_watchdog_system(
    wd: Option<ResMut<crate::watchdog::Watchdog>>,
    clock: Res<Clock>,
    contacts: Res<ProfileContacts>,
) {
    let Some(mut wd) = wd else { return };
    if wd.tripped.is_some() || !clock.step.is_multiple_of(wd.every) {
        return;
    }
    let (rel, id, side) = contacts.worst_overlap;
    if rel > wd.max_overlap {
        let th = wd.max_overlap;
        let wall = if side == 0 { "bottom" } else { "top" };
        wd.tripped = Some(crate::watchdog::Diagnostic {
            step: clock.step,
            limit: "overlap".into(),
            grain: Some(id),
            value: rel,
            threshold: th,
            message: format!(
                "grain {id} overlaps the {wall} wall's profile by {rel:.4} of its diameter at step {} (limit {th}): the time step is too long for the forces at the wall",
                clock.step
            ),
        });
    }
}
