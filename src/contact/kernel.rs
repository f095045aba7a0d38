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

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn pair_kernel<const FRICTION: bool>(
    p: &Pair,
    out: &mut PairForce,
    hist: &mut DVec2,
    st: &GrainStore,
    prm: &ContactParams,
    dt: f64,
    inv_w: f64,
) {
    let (i, j) = (p.i as usize, p.j as usize);
    let mut d = st.pos[j] - st.pos[i];
    d.x -= st.width * (d.x * inv_w).round();
    let (ri, rj) = (st.radius[i], st.radius[j]);
    let rs = ri + rj;
    let r2 = d.length_squared();
    if r2 >= rs * rs {
        *out = PairForce::default();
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
    if FRICTION {
        let vt = vrel - vn * n;
        let (ft, sliding) = tangential_force(hist, n, vt, dt, prm.kt, prm.mu, fn_mag);
        f += ft;
        let c = n.perp_dot(ft);
        ti = ri * c;
        tj = rj * c;
        if sliding {
            state = 2;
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
}

/// Compute every pair's force (law chosen at compile time) and gather them.
pub fn compute_contacts<const FRICTION: bool>(
    st: &mut GrainStore,
    nl: &mut NeighborList,
    prm: &ContactParams,
    dt: f64,
) {
    let inv_w = 1.0 / st.width;
    {
        let st_ref: &GrainStore = st;
        let NeighborList {
            pairs, out, hist, ..
        } = nl;
        if FRICTION {
            if rayon::current_num_threads() > 1 && pairs.len() > PAIR_CHUNK {
                pairs
                    .par_chunks(PAIR_CHUNK)
                    .zip(out.par_chunks_mut(PAIR_CHUNK))
                    .zip(hist.par_chunks_mut(PAIR_CHUNK))
                    .for_each(|((p, o), h)| {
                        for k in 0..p.len() {
                            pair_kernel::<true>(
                                &p[k], &mut o[k], &mut h[k], st_ref, prm, dt, inv_w,
                            );
                        }
                    });
            } else {
                for ((p, o), h) in pairs.iter().zip(out.iter_mut()).zip(hist.iter_mut()) {
                    pair_kernel::<true>(p, o, h, st_ref, prm, dt, inv_w);
                }
            }
        } else {
            let mut dummy = DVec2::ZERO;
            if rayon::current_num_threads() > 1 && pairs.len() > PAIR_CHUNK {
                pairs
                    .par_chunks(PAIR_CHUNK)
                    .zip(out.par_chunks_mut(PAIR_CHUNK))
                    .for_each(|(p, o)| {
                        let mut dummy = DVec2::ZERO;
                        for k in 0..p.len() {
                            pair_kernel::<false>(
                                &p[k], &mut o[k], &mut dummy, st_ref, prm, dt, inv_w,
                            );
                        }
                    });
            } else {
                for (p, o) in pairs.iter().zip(out.iter_mut()) {
                    pair_kernel::<false>(p, o, &mut dummy, st_ref, prm, dt, inv_w);
                }
            }
        }
    }
    gather_forces(st, nl);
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
