//! The pair loop over the neighbour list and the fixed-order gather of
//! per-pair forces onto grains. The pairs are processed row by row (a row is
//! the pairs whose first slot is one grain), in chunks of whole rows spread
//! over rayon's pool; each pair writes only its own output slot, the row's
//! sum is written to the row's grain as the row ends, and a second pass adds
//! the pairs where a grain is second, in increasing pair order. The sums are
//! therefore formed in the same fixed order for any thread count, and the
//! result is bit-identical.

use super::normal::normal_force;
use super::params::ContactParams;
use super::tangential::tangential_force;
use crate::broad_phase::{NeighborList, OPEN, Pair, PairForce, SLIDING, STICKING};
use crate::clock::Clock;
use crate::store::GrainStore;
use bevy_ecs::prelude::*;
use glam::DVec2;
use rayon::prelude::*;

/// Grains (rows) per chunk of the pair loop; chunk boundaries do not depend
/// on the thread count.
const ROW_CHUNK: usize = 256;
/// Grains per chunk of the second gather pass.
const GRAIN_CHUNK: usize = 1024;

#[inline(always)]
fn perp(n: DVec2) -> DVec2 {
    DVec2::new(-n.y, n.x)
}

/// Energy terms of one step summed over pairs: elastic energy stored in the
/// normal and tangential springs, energy dissipated by the normal force
/// (dashpot, and the spring energy lost when the no-tension cut applies),
/// and energy dissipated by Coulomb sliding.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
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

/// The grain arrays the pair loop reads.
#[derive(Clone, Copy)]
struct View<'a> {
    pos: &'a [DVec2],
    radius: &'a [f64],
    vel_pred: &'a [DVec2],
    omega_pred: &'a [f64],
    vel: &'a [DVec2],
    omega: &'a [f64],
    width: f64,
    half_width: f64,
    /// The Lees–Edwards image of the periodic z direction (read only by
    /// the `LE` kernel).
    le: LeImage,
}

/// The Lees–Edwards periodic image in z of a simple-shear box (see
/// `crate::simple_shear`): the copy of the box above is displaced by
/// `shift` along x and moves at `dvx` along x relative to the box.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LeImage {
    /// Box height H (the z period).
    pub height: f64,
    /// x offset δ of the image above, in [−L/2, L/2).
    pub shift: f64,
    /// x velocity γ̇ H of the image above relative to the box.
    pub dvx: f64,
}

impl LeImage {
    /// The separation `b − a` (`d = pos_b − pos_a`, x components wrapped
    /// into [0, L)) to the nearest image of `b`, and the x velocity to add
    /// to `b`'s velocity for that image. Valid for pairs closer than half
    /// the period in both directions.
    #[inline(always)]
    pub fn nearest(&self, mut d: DVec2, width: f64) -> (DVec2, f64) {
        let hh = 0.5 * self.height;
        let mut dv = 0.0;
        if d.y > hh {
            d.y -= self.height;
            d.x -= self.shift;
            dv = -self.dvx;
        } else if d.y < -hh {
            d.y += self.height;
            d.x += self.shift;
            dv = self.dvx;
        }
        // |d.x| < 1.5 L here (|δ| ≤ L/2): at most two period shifts
        let hw = 0.5 * width;
        for _ in 0..2 {
            if d.x > hw {
                d.x -= width;
            } else if d.x < -hw {
                d.x += width;
            }
        }
        (d, dv)
    }
}

/// One pair of row `i` (centre `pi`, radius `ri`). Writes the pair's force,
/// state, spring and (with `ENERGY`) overlap, and returns its force on `i`
/// and its torque coefficient `c` (torque `r c` on either grain); an open
/// pair returns zeros.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair_kernel<const FRICTION: bool, const ENERGY: bool, const LE: bool>(
    i: usize,
    pi: DVec2,
    ri: f64,
    p: &Pair,
    out: &mut PairForce,
    state: &mut u8,
    overlap: &mut f64,
    hist: &mut DVec2,
    st: &View,
    prm: &ContactParams,
    dt: f64,
    en: &mut ContactEnergy,
) -> (DVec2, f64) {
    let j = p.j as usize;
    let mut d = st.pos[j] - pi;
    // the Lees–Edwards image's extra x velocity of `j` (LE kernel only)
    let mut dv_le = 0.0;
    if LE {
        (d, dv_le) = st.le.nearest(d, st.width);
    } else {
        // minimum image along x: the same image as `d.x - w round(d.x / w)`
        // for any pair closer than half the period (all candidate pairs)
        if d.x > st.half_width {
            d.x -= st.width;
        } else if d.x < -st.half_width {
            d.x += st.width;
        }
    }
    let rj = st.radius[j];
    let rs = ri + rj;
    let r2 = d.length_squared();
    if r2 >= rs * rs {
        if ENERGY {
            // keep the signed separation for the next step's bookkeeping
            let gap = rs - r2.sqrt();
            if *state != OPEN {
                // opened during this step: its stored energy is gone, less the
                // trapezoidal work its last force did over the step
                let e0 = 0.5 * prm.kn * *overlap * *overlap
                    + if FRICTION {
                        0.5 * prm.kt * hist.length_squared()
                    } else {
                        0.0
                    };
                let w = 0.5 * pair_work(out, &PairForce::default(), st, i, j, ri, rj, dt);
                en.normal_dissipation += e0 - w;
            }
            *out = PairForce::default();
            *state = OPEN;
            *overlap = gap;
            if FRICTION {
                *hist = DVec2::ZERO;
            }
        } else if *state != OPEN {
            // opened this step (an open pair's force and spring are zero
            // already, so the common case writes nothing)
            *out = PairForce::default();
            *state = OPEN;
            if FRICTION {
                *hist = DVec2::ZERO;
            }
        }
        return (DVec2::ZERO, 0.0);
    }
    let dist = r2.sqrt();
    let n = d / dist;
    let delta = rs - dist;
    let mut vrel =
        st.vel_pred[i] - st.vel_pred[j] + (st.omega_pred[i] * ri + st.omega_pred[j] * rj) * perp(n);
    if LE {
        vrel.x -= dv_le;
    }
    let vn = vrel.dot(n);
    let fn_mag = normal_force(prm.kn, p.damp, delta, vn);
    let mut f = -fn_mag * n;
    let (mut c, mut new_state) = (0.0, STICKING);
    // energy stored in this pair before the step (the spring is rotated
    // into the tangent plane length-preserving, so |s| is the old one)
    let e_old = if ENERGY && *state != OPEN {
        0.5 * prm.kn * *overlap * *overlap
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
        c = n.perp_dot(ft);
        if sliding {
            new_state = SLIDING;
        }
        if ENERGY {
            en.slip_dissipation += lost;
            en.normal_dissipation -= lost;
        }
    }
    *out = PairForce { f, t: c };
    *state = new_state;
    if ENERGY {
        *overlap = delta;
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
        let w = pair_work(&old, out, st, i, j, ri, rj, dt);
        en.elastic += e_new;
        en.normal_dissipation += -w - (e_new - e_old);
    }
    (f, c)
}

/// Work done on the two grains of a pair over the step by its force and
/// torques, trapezoidal between the outputs `a` (previous step) and `b`
/// (this step), on the step's displacements `v_{n+½} dt` and rotations.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair_work(
    a: &PairForce,
    b: &PairForce,
    st: &View,
    i: usize,
    j: usize,
    ri: f64,
    rj: f64,
    dt: f64,
) -> f64 {
    let dr = (st.vel[i] - st.vel[j]) * dt;
    0.5 * ((a.f + b.f).dot(dr)
        + (ri * a.t + ri * b.t) * st.omega[i] * dt
        + (rj * a.t + rj * b.t) * st.omega[j] * dt)
}

/// Compute every pair's force (law chosen at compile time) and gather them.
pub fn compute_contacts<const FRICTION: bool>(
    st: &mut GrainStore,
    nl: &mut NeighborList,
    prm: &ContactParams,
    dt: f64,
) {
    contacts_impl::<FRICTION, false, false>(st, nl, prm, dt, LeImage::default());
}

/// As [`compute_contacts`] in a Lees–Edwards box (periodic in z with the
/// image `le`): the same kernel with the image selection compiled in.
pub fn compute_contacts_le<const FRICTION: bool>(
    st: &mut GrainStore,
    nl: &mut NeighborList,
    prm: &ContactParams,
    dt: f64,
    le: LeImage,
) {
    contacts_impl::<FRICTION, false, true>(st, nl, prm, dt, le);
}

/// As [`compute_contacts`], and return the step's contact energy terms.
pub fn compute_contacts_with_energy<const FRICTION: bool>(
    st: &mut GrainStore,
    nl: &mut NeighborList,
    prm: &ContactParams,
    dt: f64,
) -> ContactEnergy {
    contacts_impl::<FRICTION, true, false>(st, nl, prm, dt, LeImage::default())
}

/// A raw pointer shared by the chunks of the pair loop, each of which
/// touches a disjoint range of it.
#[derive(Clone, Copy)]
struct SharedMut<T>(*mut T);
unsafe impl<T: Send> Send for SharedMut<T> {}
unsafe impl<T: Send> Sync for SharedMut<T> {}
impl<T> SharedMut<T> {
    /// The elements `a..b`.
    ///
    /// # Safety
    /// The range is in bounds and no other live slice overlaps it.
    #[inline(always)]
    #[allow(clippy::mut_from_ref)]
    unsafe fn slice(&self, a: usize, b: usize) -> &mut [T] {
        unsafe { std::slice::from_raw_parts_mut(self.0.add(a), b - a) }
    }
}

fn contacts_impl<const FRICTION: bool, const ENERGY: bool, const LE: bool>(
    st: &mut GrainStore,
    nl: &mut NeighborList,
    prm: &ContactParams,
    dt: f64,
    le: LeImage,
) -> ContactEnergy {
    let mut total = ContactEnergy::default();
    let n = st.len();
    if ENERGY {
        // from now on every rebuild carries the overlaps
        nl.keep_overlap = true;
    }
    let NeighborList {
        pairs,
        out,
        state,
        overlap,
        hist,
        row_start,
        rev_start,
        rev_pair,
        chunk_energy,
        ..
    } = nl;
    assert_eq!(row_start.len(), n + 1, "neighbour list out of date");
    assert_eq!(out.len(), pairs.len());
    assert_eq!(state.len(), pairs.len());
    if FRICTION && hist.len() != pairs.len() {
        hist.resize(pairs.len(), DVec2::ZERO);
    }
    if ENERGY && overlap.len() != pairs.len() {
        overlap.resize(pairs.len(), 0.0);
    }
    let GrainStore {
        pos,
        radius,
        vel_pred,
        omega_pred,
        vel,
        omega,
        force,
        torque,
        width,
        ..
    } = st;
    let view = View {
        pos,
        radius,
        vel_pred,
        omega_pred,
        vel,
        omega,
        width: *width,
        half_width: 0.5 * *width,
        le,
    };
    let nchunks = n.div_ceil(ROW_CHUNK);
    chunk_energy.clear();
    chunk_energy.resize(nchunks, ContactEnergy::default());
    let out_p = SharedMut(out.as_mut_ptr());
    let state_p = SharedMut(state.as_mut_ptr());
    let overlap_p = SharedMut(if ENERGY {
        overlap.as_mut_ptr()
    } else {
        std::ptr::null_mut()
    });
    let hist_p = SharedMut(if FRICTION {
        hist.as_mut_ptr()
    } else {
        std::ptr::null_mut()
    });
    let pairs: &[Pair] = pairs;
    let row_start: &[u32] = row_start;
    let chunk = |(c, ((fc, tc), e)): (usize, ((&mut [DVec2], &mut [f64]), &mut ContactEnergy))| {
        let g0 = c * ROW_CHUNK;
        let (k0, k1) = (row_start[g0] as usize, row_start[g0 + fc.len()] as usize);
        // SAFETY: chunks cover disjoint row ranges, hence disjoint pair ranges
        let o = unsafe { out_p.slice(k0, k1) };
        let s = unsafe { state_p.slice(k0, k1) };
        let ov: &mut [f64] = if ENERGY {
            unsafe { overlap_p.slice(k0, k1) }
        } else {
            &mut []
        };
        let mut dummy = DVec2::ZERO;
        let mut dummy_ov = 0.0;
        let h: &mut [DVec2] = if FRICTION {
            unsafe { hist_p.slice(k0, k1) }
        } else {
            &mut []
        };
        let mut acc = ContactEnergy::default();
        for (r, (f_out, t_out)) in fc.iter_mut().zip(tc.iter_mut()).enumerate() {
            let i = g0 + r;
            let (a, b) = (row_start[i] as usize - k0, row_start[i + 1] as usize - k0);
            let pi = view.pos[i];
            let ri = view.radius[i];
            let mut fi = DVec2::ZERO;
            let mut ti = 0.0;
            for k in a..b {
                let hk = if FRICTION { &mut h[k] } else { &mut dummy };
                let ok = if ENERGY { &mut ov[k] } else { &mut dummy_ov };
                let (f, cc) = pair_kernel::<FRICTION, ENERGY, LE>(
                    i,
                    pi,
                    ri,
                    &pairs[k0 + k],
                    &mut o[k],
                    &mut s[k],
                    ok,
                    hk,
                    &view,
                    prm,
                    dt,
                    &mut acc,
                );
                fi += f;
                ti += ri * cc;
            }
            *f_out = fi;
            *t_out = ti;
        }
        *e = acc;
    };
    if rayon::current_num_threads() > 1 && n > ROW_CHUNK {
        force
            .par_chunks_mut(ROW_CHUNK)
            .zip(torque.par_chunks_mut(ROW_CHUNK))
            .zip(chunk_energy.par_iter_mut())
            .enumerate()
            .for_each(chunk);
    } else {
        force
            .chunks_mut(ROW_CHUNK)
            .zip(torque.chunks_mut(ROW_CHUNK))
            .zip(chunk_energy.iter_mut())
            .enumerate()
            .for_each(chunk);
    }
    if ENERGY {
        // fixed-order reduction: independent of the thread count
        for e in chunk_energy.iter() {
            total.add(e);
        }
    }
    gather_second(force, torque, radius, out, rev_start, rev_pair);
    total
}

/// Second gather pass: add to each grain the pairs where it is second, in
/// increasing pair order, onto the row sums already in `force`/`torque`.
fn gather_second(
    force: &mut [DVec2],
    torque: &mut [f64],
    radius: &[f64],
    out: &[PairForce],
    rev_start: &[u32],
    rev_pair: &[u32],
) {
    let one = |i: usize, f: &mut DVec2, t: &mut f64| {
        let (a, b) = (rev_start[i] as usize, rev_start[i + 1] as usize);
        if a == b {
            return;
        }
        let r = radius[i];
        let mut fi = *f;
        let mut ti = *t;
        for &k in &rev_pair[a..b] {
            let o = &out[k as usize];
            fi -= o.f;
            ti += r * o.t;
        }
        *f = fi;
        *t = ti;
    };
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

/// Sum the per-pair forces onto grains: a grain's own row first, then the
/// pairs where it is second, each in increasing pair order (the order the
/// contact kernel sums them in).
pub fn gather_forces(st: &mut GrainStore, nl: &NeighborList) {
    let NeighborList {
        out,
        row_start,
        rev_start,
        rev_pair,
        ..
    } = nl;
    let GrainStore {
        force,
        torque,
        radius,
        ..
    } = st;
    for (i, (f, t)) in force.iter_mut().zip(torque.iter_mut()).enumerate() {
        let ri = radius[i];
        let mut fi = DVec2::ZERO;
        let mut ti = 0.0;
        for o in &out[row_start[i] as usize..row_start[i + 1] as usize] {
            fi += o.f;
            ti += ri * o.t;
        }
        *f = fi;
        *t = ti;
    }
    gather_second(force, torque, radius, out, rev_start, rev_pair);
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
#[derive(Resource, Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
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
