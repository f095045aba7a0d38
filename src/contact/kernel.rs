//! The pair loop over the neighbour list and the fixed-order gather of
//! per-pair forces onto grains. Work is split over rayon's pool; because each
//! pair writes only its own slot and each grain sums its pairs in a fixed
//! order, the result is bit-identical for any thread count.

use super::normal::normal_force;
use super::params::ContactParams;
use super::tangential::tangential_force;
use crate::broad_phase::{NeighborList, Pair, PairForce};
use crate::clock::Clock;
use crate::store::GrainStore;
use bevy_ecs::prelude::*;
use glam::DVec2;
use rayon::prelude::*;

const PAIR_CHUNK: usize = 2048;
const GRAIN_CHUNK: usize = 1024;

#[inline(always)]
fn perp(n: DVec2) -> DVec2 {
    DVec2::new(-n.y, n.x)
}

/// Energy terms of one step summed over pairs: elastic energy stored in the
/// normal and tangential springs, energy dissipated by the normal force
/// (dashpot, and the spring energy lost when the no-tension cut applies),
/// and energy dissipated by Coulomb sliding.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactEnergy {
    /// Σ ½ k_n δ² + ½ k_t |s|² over contacts, after this step.
    pub elastic: f64,
    /// Dashpot and no-tension losses this step: the pairs' exact discrete
    /// dissipation (trapezoidal work on the actual displacements less the
    /// change of stored energy) minus the slip share.
    pub normal_dissipation: f64,
    /// Σ ½ k_t (|s_trial|² − |s_capped|²): Coulomb sliding losses this step.
    pub slip_dissipation: f64,
}

impl ContactEnergy {
    #[inline(always)]
    fn add(&mut self, o: &ContactEnergy) {
        self.elastic += o.elastic;
        self.normal_dissipation += o.normal_dissipation;
        self.slip_dissipation += o.slip_dissipation;
    }
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair_kernel<const FRICTION: bool, const ENERGY: bool>(
    p: &Pair,
    out: &mut PairForce,
    hist: &mut DVec2,
    st: &GrainStore,
    prm: &ContactParams,
    dt: f64,
    inv_w: f64,
    en: &mut ContactEnergy,
) {
    let (i, j) = (p.i as usize, p.j as usize);
    let mut d = st.pos[j] - st.pos[i];
    d.x -= st.width * (d.x * inv_w).round();
    let (ri, rj) = (st.radius[i], st.radius[j]);
    let rs = ri + rj;
    let r2 = d.length_squared();
    if r2 >= rs * rs {
        let mut gap = 0.0;
        if ENERGY {
            // keep the signed separation for the next step's bookkeeping
            gap = rs - r2.sqrt();
            if out.state != 0 {
                // opened during this step: its stored energy is gone, less the
                // trapezoidal work its last force did over the step
                let e0 = 0.5 * prm.kn * out.overlap * out.overlap
                    + if FRICTION {
                        0.5 * prm.kt * hist.length_squared()
                    } else {
                        0.0
                    };
                let w = 0.5 * pair_work(out, &PairForce::default(), st, i, j, dt);
                en.normal_dissipation += e0 - w;
            }
        }
        *out = PairForce {
            overlap: gap,
            ..PairForce::default()
        };
        if FRICTION {
            *hist = DVec2::ZERO;
        }
        return;
    }
    let dist = r2.sqrt();
    let n = d / dist;
    let delta = rs - dist;
    let vrel =
        st.vel_pred[i] - st.vel_pred[j] + (st.omega_pred[i] * ri + st.omega_pred[j] * rj) * perp(n);
    let vn = vrel.dot(n);
    let fn_mag = normal_force(prm.kn, p.damp, delta, vn);
    let mut f = -fn_mag * n;
    let (mut ti, mut tj, mut state) = (0.0, 0.0, 1u8);
    // energy stored in this pair before the step (the spring is rotated
    // into the tangent plane length-preserving, so |s| is the old one)
    let e_old = if ENERGY && out.state != 0 {
        0.5 * prm.kn * out.overlap * out.overlap
            + if FRICTION {
                0.5 * prm.kt * hist.length_squared()
            } else {
                0.0
            }
    } else {
        0.0
    };
    let old = if ENERGY { *out } else { PairForce::default() };
    if FRICTION {
        let vt = vrel - vn * n;
        let (ft, sliding, lost) = tangential_force(hist, n, vt, dt, prm.kt, prm.mu, fn_mag);
        f += ft;
        let c = n.perp_dot(ft);
        ti = ri * c;
        tj = rj * c;
        if sliding {
            state = 2;
        }
        if ENERGY {
            en.slip_dissipation += lost;
            en.normal_dissipation -= lost;
        }
    }
    *out = PairForce {
        f,
        ti,
        tj,
        overlap: delta,
        fn_mag,
        state,
    };
    if ENERGY {
        // exact discrete budget of the pair: the trapezoidal work of its force
        // and torques on the actual step displacements, less the change of
        // its stored energy, is what it dissipated (the slip share is booked
        // separately above, the rest is the normal law's)
        let e_new = 0.5 * prm.kn * delta * delta
            + if FRICTION {
                0.5 * prm.kt * hist.length_squared()
            } else {
                0.0
            };
        let w = pair_work(&old, out, st, i, j, dt);
        en.elastic += e_new;
        en.normal_dissipation += -w - (e_new - e_old);
    }
}

/// Work done on the two grains of a pair over the step by its force and
/// torques, trapezoidal between the outputs `a` (previous step) and `b`
/// (this step), on the step's displacements `v_{n+½} dt` and rotations.
#[inline(always)]
fn pair_work(a: &PairForce, b: &PairForce, st: &GrainStore, i: usize, j: usize, dt: f64) -> f64 {
    let dr = (st.vel[i] - st.vel[j]) * dt;
    0.5 * ((a.f + b.f).dot(dr)
        + (a.ti + b.ti) * st.omega[i] * dt
        + (a.tj + b.tj) * st.omega[j] * dt)
}

/// Compute every pair's force (law chosen at compile time) and gather them.
pub fn compute_contacts<const FRICTION: bool>(
    st: &mut GrainStore,
    nl: &mut NeighborList,
    prm: &ContactParams,
    dt: f64,
) {
    contacts_impl::<FRICTION, false>(st, nl, prm, dt);
}

/// As [`compute_contacts`], and return the step's contact energy terms.
pub fn compute_contacts_with_energy<const FRICTION: bool>(
    st: &mut GrainStore,
    nl: &mut NeighborList,
    prm: &ContactParams,
    dt: f64,
) -> ContactEnergy {
    contacts_impl::<FRICTION, true>(st, nl, prm, dt)
}

fn contacts_impl<const FRICTION: bool, const ENERGY: bool>(
    st: &mut GrainStore,
    nl: &mut NeighborList,
    prm: &ContactParams,
    dt: f64,
) -> ContactEnergy {
    let inv_w = 1.0 / st.width;
    let mut total = ContactEnergy::default();
    {
        let st_ref: &GrainStore = st;
        let NeighborList {
            pairs,
            out,
            hist,
            chunk_energy,
            ..
        } = nl;
        if !FRICTION && hist.len() != pairs.len() {
            // the frictionless law keeps no history; give the kernel a slot per pair anyway
            hist.resize(pairs.len(), DVec2::ZERO);
        }
        let nchunks = pairs.len().div_ceil(PAIR_CHUNK);
        chunk_energy.clear();
        chunk_energy.resize(nchunks, ContactEnergy::default());
        let chunk = |((p, o), (h, e)): (
            (&[Pair], &mut [PairForce]),
            (&mut [DVec2], &mut ContactEnergy),
        )| {
            let mut acc = ContactEnergy::default();
            for k in 0..p.len() {
                pair_kernel::<FRICTION, ENERGY>(
                    &p[k], &mut o[k], &mut h[k], st_ref, prm, dt, inv_w, &mut acc,
                );
            }
            *e = acc;
        };
        if rayon::current_num_threads() > 1 && pairs.len() > PAIR_CHUNK {
            pairs
                .par_chunks(PAIR_CHUNK)
                .zip(out.par_chunks_mut(PAIR_CHUNK))
                .zip(
                    hist.par_chunks_mut(PAIR_CHUNK)
                        .zip(chunk_energy.par_iter_mut()),
                )
                .for_each(chunk);
        } else {
            pairs
                .chunks(PAIR_CHUNK)
                .zip(out.chunks_mut(PAIR_CHUNK))
                .zip(hist.chunks_mut(PAIR_CHUNK).zip(chunk_energy.iter_mut()))
                .for_each(chunk);
        }
        if ENERGY {
            // fixed-order reduction: independent of the thread count
            for e in chunk_energy.iter() {
                total.add(e);
            }
        }
    }
    gather_forces(st, nl);
    total
}

/// Sum the per-pair forces onto grains: a grain's own row first, then the
/// pairs where it is second, each in increasing pair order.
pub fn gather_forces(st: &mut GrainStore, nl: &NeighborList) {
    let NeighborList {
        out,
        row_start,
        rev_start,
        rev_pair,
        ..
    } = nl;
    let one = |i: usize, f: &mut DVec2, t: &mut f64| {
        let mut fi = DVec2::ZERO;
        let mut ti = 0.0;
        for o in &out[row_start[i] as usize..row_start[i + 1] as usize] {
            fi += o.f;
            ti += o.ti;
        }
        for &k in &rev_pair[rev_start[i] as usize..rev_start[i + 1] as usize] {
            let o = &out[k as usize];
            fi -= o.f;
            ti += o.tj;
        }
        *f = fi;
        *t = ti;
    };
    let GrainStore { force, torque, .. } = st;
    if rayon::current_num_threads() > 1 && force.len() > GRAIN_CHUNK {
        force
            .par_chunks_mut(GRAIN_CHUNK)
            .zip(torque.par_chunks_mut(GRAIN_CHUNK))
            .enumerate()
            .for_each(|(c, (f, t))| {
                for k in 0..f.len() {
                    one(c * GRAIN_CHUNK + k, &mut f[k], &mut t[k]);
                }
            });
    } else {
        for (i, (f, t)) in force.iter_mut().zip(torque.iter_mut()).enumerate() {
            one(i, f, t);
        }
    }
}

/// System of the `Contacts` set for the law selected by `FRICTION`.
pub fn contact_system<const FRICTION: bool>(
    mut store: ResMut<GrainStore>,
    mut list: ResMut<NeighborList>,
    params: Res<ContactParams>,
    clock: Res<Clock>,
) {
    compute_contacts::<FRICTION>(&mut store, &mut list, &params, clock.dt);
}

/// The step's contact energy terms, written by [`contact_energy_system`].
#[derive(Resource, Debug, Clone, Copy, Default)]
pub struct StepContactEnergy(pub ContactEnergy);

/// System of the `Contacts` set that also accounts the contact energy
/// (scheduled instead of [`contact_system`] when a scenario asks for the
/// energy budget).
pub fn contact_energy_system<const FRICTION: bool>(
    mut store: ResMut<GrainStore>,
    mut list: ResMut<NeighborList>,
    params: Res<ContactParams>,
    clock: Res<Clock>,
    mut energy: ResMut<StepContactEnergy>,
) {
    energy.0 = compute_contacts_with_energy::<FRICTION>(&mut store, &mut list, &params, clock.dt);
}
