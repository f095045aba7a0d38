//! Grain–body contacts. Each part of each body (a *collider*) keeps the
//! stable ids of its candidate grains, sorted, with each candidate's
//! contact state, tangential spring and last force in arrays aligned with
//! them. The lists are rebuilt when the neighbour list is or when a body
//! has moved `h = (skin − range)/2` (any of its points, see
//! [`super::motion::body_drift_system`]): a candidate is a grain whose
//! disk, grown by `skin + h`, meets the part's bounding box. Between two
//! neighbour-list builds a grain stays within `h` of where it was at the
//! first, so it moves at most `2h` from where a body's rebuild in between
//! saw it, and the body at most `h`: every grain that can touch the part
//! before the next rebuild is listed. At a rebuild the springs of the grains still listed are
//! carried over by a merge of the two sorted id lists.
//!
//! Each step, every candidate is tested against its part (parry's exact
//! projection, [`super::shape::BodyShape::touch`]) and a touching one gets
//! the scenario's contact laws — the same [`NormalLaw`] and
//! [`TangentialLaw`] as grain–grain pairs, monomorphised — with the pair's
//! effective mass `1/m* = 1/m_g + 1/M + (r × n)²/I` (the body's mass seen
//! along the normal at the contact point `r`, nothing for a fixed or
//! imposed body), so the restitution is the requested one against any
//! body, and the effective radius of the grain against the part's
//! curvature there (the grain's own radius on a flat side). Both forces are
//! applied at the grain's surface point `x_g − r_g n`, so the contact
//! conserves momentum and angular momentum exactly. Bodies, parts and
//! candidates are visited in a fixed order, one thread: the sums do not
//! depend on the thread count.

use super::{Body, BodyState};
use crate::broad_phase::{NeighborList, OPEN, PairForce, SLIDING, STICKING};
use crate::clock::Clock;
use crate::contact::ContactModel;
use crate::contact::laws::{NormalLaw, PairGeometry, TangentialLaw};
use crate::store::GrainStore;
use bevy_ecs::prelude::*;
use glam::DVec2;
use serde::{Deserialize, Serialize};

/// One part of one body and its candidate grains.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Collider {
    /// The body's index (spawn order).
    pub body: u32,
    /// The part's index in the body's shape.
    pub part: u32,
    /// Stable ids of the candidate grains, increasing.
    pub ids: Vec<u32>,
    /// Contact state of each candidate ([`OPEN`], [`STICKING`], [`SLIDING`]).
    pub state: Vec<u8>,
    /// Tangential spring of each candidate (frictional laws).
    pub hist: Vec<DVec2>,
    /// Force on the grain and the torque on it of each candidate this step
    /// (`t` is the torque itself).
    pub out: Vec<PairForce>,
}

/// The grain–body contacts of a run (a resource, checkpointed).
#[derive(Resource, Debug, Clone, Default, Serialize, Deserialize)]
pub struct BodyContacts {
    /// Every collider, by body then part.
    pub colliders: Vec<Collider>,
    /// The neighbour list's build count when the candidates were listed.
    pub builds: u64,
    /// A body moved far enough that the candidates must be listed again.
    pub dirty: bool,
    /// Candidate list builds so far.
    pub rebuilds: u64,
    /// Stored energy of the grain–body springs after the last step.
    pub elastic: f64,
    /// Whether the energy budget is measured (the contact system reports
    /// work and dissipation, the kick the stored and kinetic energy).
    pub energy: bool,
    /// The largest grain–body overlap of the last step over the grain's
    /// diameter, the grain's stable id and the body's index (for the
    /// watchdog).
    pub worst_overlap: (f64, u32, u32),
}

impl BodyContacts {
    /// Contacts in touch now, over every collider.
    pub fn touching(&self) -> usize {
        self.colliders
            .iter()
            .map(|c| c.state.iter().filter(|&&s| s != OPEN).count())
            .sum()
    }

    /// List the candidates of every collider again (the grains within
    /// `margin` of a part's bounding box), carrying the springs of the
    /// grains that stay over.
    fn rebuild(&mut self, st: &GrainStore, margin: f64, bodies: &[(&Body, &BodyState)]) {
        let n = st.len();
        for c in &mut self.colliders {
            let (b, s) = bodies[c.body as usize];
            let rot = DVec2::new(s.angle.cos(), s.angle.sin());
            let (lo, hi) = b.shape.part_aabb(c.part as usize, rot);
            let (lo, hi) = (lo - DVec2::splat(margin), hi + DVec2::splat(margin));
            let old_ids = std::mem::take(&mut c.ids);
            let old_state = std::mem::take(&mut c.state);
            let old_hist = std::mem::take(&mut c.hist);
            let old_out = std::mem::take(&mut c.out);
            let mut q = 0;
            for id in 0..n as u32 {
                let k = st.slot_of[id as usize] as usize;
                let d = st.min_image(st.pos[k] - s.pos);
                let r = st.radius[k];
                if d.x + r < lo.x || d.x - r > hi.x || d.y + r < lo.y || d.y - r > hi.y {
                    continue;
                }
                while q < old_ids.len() && old_ids[q] < id {
                    q += 1;
                }
                c.ids.push(id);
                if q < old_ids.len() && old_ids[q] == id {
                    c.state.push(old_state[q]);
                    c.hist.push(old_hist[q]);
                    c.out.push(old_out[q]);
                } else {
                    c.state.push(OPEN);
                    c.hist.push(DVec2::ZERO);
                    c.out.push(PairForce::default());
                }
            }
        }
        self.rebuilds += 1;
        self.dirty = false;
    }
}

/// What the contacts of one step add up to with `ENERGY`.
#[derive(Debug, Clone, Copy, Default)]
struct StepSums {
    /// Σ normal-law energy terms.
    normal: f64,
    /// Σ tangential-law energy terms.
    tangential: f64,
    /// Twice the trapezoidal work per unit time of the contact forces on
    /// the grains (`(F_old + F)·v + (T_old + T) ω`).
    work2: f64,
}

/// Grain–body contact forces for the laws `N`, `T` (set `Contacts`, after
/// the grain–grain kernel, which overwrote the forces): each touching
/// candidate's force is added to its grain and to its body; then each
/// body's total force (contacts plus its load, tether or constraint) is
/// formed for the kick. With `ENERGY`, the work of the contact forces on
/// grains and bodies, their dissipation and the external work on the bodies
/// go to [`crate::observe::energy::PluginEnergy`].
#[allow(clippy::too_many_arguments)]
pub fn body_contact_system<N: NormalLaw, T: TangentialLaw, const ENERGY: bool>(
    mut store: ResMut<GrainStore>,
    list: Res<NeighborList>,
    model: Res<ContactModel<N, T>>,
    clock: Res<Clock>,
    mut contacts: ResMut<BodyContacts>,
    mut bodies: Query<(&Body, &mut BodyState)>,
    energy: Option<ResMut<crate::observe::energy::PluginEnergy>>,
) {
    let dt = clock.dt;
    let laws = &model.laws;
    let st = &mut *store;
    let contacts = &mut *contacts;
    if contacts.builds != list.builds || contacts.dirty {
        let mut view: Vec<(&Body, &BodyState)> = bodies.iter().collect();
        view.sort_by_key(|(b, _)| b.index);
        let margin = list.skin + 0.5 * (list.skin - list.range);
        contacts.rebuild(st, margin, &view);
        contacts.builds = list.builds;
        drop(view);
        for (_, mut s) in &mut bodies {
            s.pos_ref = s.pos;
            s.angle_ref = s.angle;
        }
    }
    let mut sums = StepSums::default();
    let mut worst = (0.0, 0, 0);
    let mut w_bodies = 0.0;
    let mut w_external = 0.0;
    for (b, mut s) in &mut bodies {
        let s = &mut *s;
        let rot = DVec2::new(s.angle.cos(), s.angle.sin());
        let (inv_m, inv_i) = if b.motion.dynamic() {
            (b.inv_mass, b.inv_inertia)
        } else {
            (0.0, 0.0)
        };
        let mut fb = DVec2::ZERO;
        let mut tb = 0.0;
        for c in &mut contacts.colliders[b.colliders.clone()] {
            let part = c.part as usize;
            for q in 0..c.ids.len() {
                let k = st.slot_of[c.ids[q] as usize] as usize;
                let d = st.min_image(st.pos[k] - s.pos);
                let r = st.radius[k];
                let old = c.out[q];
                let inv_g = st.inv_mass[k];
                let touch = if inv_g + inv_m > 0.0 {
                    b.shape.touch(part, rot, d, r)
                } else {
                    None
                };
                let Some(t) = touch else {
                    if c.state[q] != OPEN {
                        c.state[q] = OPEN;
                        c.hist[q] = DVec2::ZERO;
                        c.out[q] = PairForce::default();
                        if ENERGY {
                            sums.work2 += old.f.dot(st.vel[k]) + old.t * st.omega[k];
                        }
                    }
                    continue;
                };
                let n = t.n;
                if t.delta > worst.0 * 2.0 * r {
                    worst = (t.delta / (2.0 * r), c.ids[q], b.index);
                }
                // the grain's surface point, relative to the body's centre
                let p = d - r * n;
                let lever = p.perp_dot(n);
                let meff = 1.0 / (inv_g + inv_m + lever * lever * inv_i);
                let reff = if t.curvature_radius.is_finite() {
                    r * t.curvature_radius / (r + t.curvature_radius)
                } else {
                    r
                };
                let pc = laws.pair(PairGeometry { meff, reff });
                let v_body = s.vel_pred + s.omega_pred * p.perp();
                let v_grain = st.vel_pred[k] - st.omega_pred[k] * r * n.perp();
                let vrel = v_body - v_grain;
                // the force on the body (the kernel's first body of a pair)
                let sf = laws.surface_force(
                    &pc,
                    t.delta,
                    n,
                    vrel,
                    &mut c.hist[q],
                    dt,
                    laws.tangential.friction(),
                );
                let (f, cc, kt) = (sf.f, sf.c, sf.kt);
                let state = if sf.sliding { SLIDING } else { STICKING };
                let on_grain = PairForce { f: -f, t: r * cc };
                st.force[k] += on_grain.f;
                st.torque[k] += on_grain.t;
                fb += f;
                tb += p.perp_dot(f);
                c.state[q] = state;
                c.out[q] = on_grain;
                if ENERGY {
                    sums.normal += laws.normal.energy_term(&pc.0, t.delta);
                    if T::FRICTION {
                        sums.tangential +=
                            laws.tangential.energy_term(kt, c.hist[q].length_squared());
                    }
                    sums.work2 +=
                        (old.f + on_grain.f).dot(st.vel[k]) + (old.t + on_grain.t) * st.omega[k];
                }
            }
        }
        let (fe, te) = b.motion.external(s, fb, tb);
        if ENERGY {
            // trapezoidal work on the body's step displacement (v_{n+½} dt)
            w_bodies +=
                0.5 * dt * ((s.contact_force + fb).dot(s.vel) + (s.contact_torque + tb) * s.omega);
            w_external += 0.5
                * dt
                * ((s.external_force + fe).dot(s.vel) + (s.external_torque + te) * s.omega);
        }
        s.contact_force = fb;
        s.contact_torque = tb;
        s.external_force = fe;
        s.external_torque = te;
        s.force = fb + fe;
        s.torque = tb + te;
    }
    contacts.worst_overlap = worst;
    if ENERGY {
        let elastic = 0.5
            * (laws.normal.energy_of_sum(sums.normal)
                + laws.tangential.energy_of_sum(sums.tangential));
        let w_contacts = 0.5 * dt * sums.work2 + w_bodies;
        let dissipation = -w_contacts - (elastic - contacts.elastic);
        contacts.elastic = elastic;
        if let Some(mut e) = energy {
            e.work += w_external;
            e.dissipation += dissipation;
        }
    }
}
