//! The pair loop over the neighbour list and the fixed-order gather of
//! per-pair forces onto grains. The pairs are processed in pair order (sorted
//! by row: a row is the pairs whose first slot is one grain), in chunks of
//! whole rows spread over rayon's pool, each chunk in blocks of pairs: a
//! first pass finds a block's touching pairs without branching on the
//! outcome, a second computes their forces. Each pair writes only its own
//! output slot and adds its force to its row's sum, in pair order; a second
//! gather pass adds the pairs where a grain is second, in increasing pair
//! order. The sums are therefore formed in the same fixed order for any
//! thread count, and the result is bit-identical.

use super::laws::{Laws, NormalLaw, PairGeometry, TangentialLaw, tangential_spring};
use crate::broad_phase::{NeighborList, OPEN, Pair, PairForce, SLIDING, STICKING};
use crate::clock::Clock;
use crate::store::{FREE, GrainStore};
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
///
/// Each pair's exact discrete dissipation over a step is the trapezoidal
/// work of its force and torques on the actual step displacements less the
/// change of its stored energy. Summed over pairs, the work is the work of
/// each grain's total contact force and torque (trapezoidal between the
/// last step's and this step's) on that grain's displacement and rotation,
/// and the stored energies telescope to the change of the total: so the
/// kernel needs no per-pair bookkeeping beyond the spring energy and the
/// slip losses it already has in registers (see `docs/performance.md`).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ContactEnergy {
    /// The normal and tangential springs' stored energy summed over
    /// contacts after this step (Σ ½ k_n δ² + ½ k_t |s|² for the linear law).
    pub elastic: f64,
    /// Dashpot and no-tension losses this step: the pairs' exact discrete
    /// dissipation (trapezoidal work on the actual displacements less the
    /// change of stored energy) minus the slip share, as
    /// `−W_contact − (E_el − E_el,before) − D_slip`.
    pub normal_dissipation: f64,
    /// Σ ½ k_t (|s_trial|² − |s_capped|²): Coulomb sliding losses this step.
    pub slip_dissipation: f64,
}

/// What one chunk of the pair loop accumulates with `ENERGY`: the sums
/// its contacts' stored energy is formed from, and its slip losses.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ChunkEnergy {
    /// Σ of the normal law's energy terms over the chunk's contacts
    /// ([`NormalLaw::energy_term`]: δ² for the linear law).
    pub delta2: f64,
    /// Σ of the tangential law's energy terms of the chunk's springs
    /// ([`TangentialLaw::energy_term`]: |s|² for the Coulomb law).
    pub spring2: f64,
    /// Σ of the slip losses of the chunk's sliding contacts.
    pub slip: f64,
    /// Σ over the chunk's grains of `(F_old + F)·v + (T_old + T) ω`: twice
    /// the contact work on them per unit time (filled by the gather).
    pub work2: f64,
}

/// The contact model of a run as the kernel reads it: the laws, each
/// pair's constants (aligned with the neighbour list's pairs, derived at
/// every build; not checkpointed) and the energy kernel's per-chunk
/// scratch.
#[derive(Resource, Debug)]
pub struct ContactModel<N: NormalLaw, T: TangentialLaw> {
    /// The laws.
    pub laws: Laws<N, T>,
    /// The constants of each pair of the list.
    pub pair: Vec<(N::Pair, T::Pair)>,
    /// Per-chunk energy sums of the energy-accounting kernel (scratch,
    /// reused every step; empty for the plain kernel).
    pub chunk_energy: Vec<ChunkEnergy>,
}

impl<N: NormalLaw, T: TangentialLaw> ContactModel<N, T> {
    /// A model of the laws `laws`, its pair constants derived at first use.
    pub fn new(laws: Laws<N, T>) -> Self {
        Self {
            laws,
            pair: Vec::new(),
            chunk_energy: Vec::new(),
        }
    }

    /// Derive the pair constants again if the list was rebuilt (or
    /// restored) since they were.
    #[inline]
    pub fn refresh(&mut self, st: &GrainStore, nl: &mut NeighborList) {
        if nl.constants_current && self.pair.len() == nl.pairs.len() {
            return;
        }
        self.pair.clear();
        self.pair.extend(nl.pairs.iter().map(|p| {
            let (i, j) = (p.i as usize, p.j as usize);
            let (mi, mj) = (st.mass[i], st.mass[j]);
            let meff = match (st.body[i], st.body[j]) {
                (FREE, FREE) => mi * mj / (mi + mj),
                (FREE, _) => mi,
                _ => mj,
            };
            let (ri, rj) = (st.radius[i], st.radius[j]);
            self.laws.pair(PairGeometry {
                meff,
                reff: ri * rj / (ri + rj),
            })
        }));
        nl.constants_current = true;
    }
}

/// The grain arrays the pair loop reads.
#[derive(Clone, Copy)]
struct View<'a> {
    pos: &'a [DVec2],
    radius: &'a [f64],
    vel_pred: &'a [DVec2],
    omega_pred: &'a [f64],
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

/// Pairs per block of the pair loop: the first pass finds a block's
/// touching pairs, the second computes their forces; the scratch of a block
/// lives on the stack (blocks do not change any sum's order).
const BLOCK: usize = 128;

/// A candidate pair found touching by the first pass of the pair loop:
/// its index in the block, the separation `d = x_j − x_i` (the chosen
/// image) and `|d|²`, so the second pass neither reloads the positions nor
/// repeats the image selection.
#[derive(Debug, Clone, Copy, Default)]
struct Touch {
    /// Separation from the first grain to the (image of the) second.
    d: DVec2,
    /// `|d|²`.
    r2: f64,
    /// The Lees–Edwards image's extra x velocity of the second grain
    /// (`LE` kernel only).
    dv_le: f64,
    /// Pair index relative to the block's first pair.
    k: u32,
}

/// First pass over a block of pairs (`pairs`, their states `s`): the
/// separation of every candidate and whether it touches. Each candidate's
/// `Touch` is written at the next free slot of `touch` and the slot kept
/// only when the pair touches, and likewise its index in `opened` when it
/// was a contact and no longer touches: no branch on either outcome (the
/// first is close to a coin toss). Returns the numbers of touching and of
/// opened pairs, each in pair order at the front of its array.
#[inline(always)]
fn touching_pairs<const LE: bool>(
    pairs: &[Pair],
    s: &[u8],
    touch: &mut [Touch; BLOCK],
    opened: &mut [u32; BLOCK],
    st: &View,
) -> (usize, usize) {
    let (mut m, mut q) = (0, 0);
    for (k, (p, &sk)) in pairs.iter().zip(s).enumerate().take(BLOCK) {
        let (i, j) = (p.i as usize, p.j as usize);
        let mut d = st.pos[j] - st.pos[i];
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
        let rs = st.radius[i] + st.radius[j];
        let r2 = d.length_squared();
        let hit = r2 < rs * rs;
        // m, q ≤ k < BLOCK: the writes are in bounds
        let t = &mut touch[m];
        t.d = d;
        t.r2 = r2;
        t.k = k as u32;
        if LE {
            t.dv_le = dv_le;
        }
        opened[q] = k as u32;
        m += hit as usize;
        q += (!hit & (sk != OPEN)) as usize;
    }
    (m, q)
}

/// What one pair's kernel writes: its force, its state and its spring.
struct PairOut<'a> {
    out: &'a mut PairForce,
    state: &'a mut u8,
    /// The spring along the tangent `perp(n)` (see [`tangential_spring`]).
    hist: &'a mut f64,
}

/// What every pair's kernel reads: the grains, the laws and the step.
#[derive(Clone, Copy)]
struct Ctx<'a, N, T> {
    view: View<'a>,
    laws: &'a Laws<N, T>,
    dt: f64,
}

/// One touching pair `p` (its `Touch` is `t`, its law constants `pc`).
/// Writes the pair's force, state and spring, and returns its force on
/// `i` and its torque coefficient `c` (torque `r c` on either grain). With
/// `ENERGY`, adds the contact's energy terms and slip losses to `en` (no
/// branch beyond the plain kernel's).
#[inline(always)]
fn contact_kernel<N: NormalLaw, T: TangentialLaw, const ENERGY: bool, const LE: bool>(
    p: &Pair,
    t: &Touch,
    pc: &(N::Pair, T::Pair),
    w: PairOut,
    cx: &Ctx<N, T>,
    en: &mut ChunkEnergy,
) -> (DVec2, f64) {
    let st = &cx.view;
    let PairOut { out, state, hist } = w;
    let (i, j) = (p.i as usize, p.j as usize);
    let (ri, rj) = (st.radius[i], st.radius[j]);
    let rs = ri + rj;
    let dist = t.r2.sqrt();
    let n = t.d / dist;
    let delta = rs - dist;
    // v_rel = dv + w perp(n): its normal part is dv·n (perp(n)·n is exactly
    // 0), its tangential part along perp(n) is dv·perp(n) + w
    let mut dv = st.vel_pred[i] - st.vel_pred[j];
    if LE {
        dv.x -= t.dv_le;
    }
    let vn = dv.dot(n);
    let fn_mag = cx.laws.normal.force(&pc.0, delta, vn);
    let mut f = -fn_mag * n;
    let (mut c, mut new_state) = (0.0, STICKING);
    let mut kt = 0.0;
    if T::FRICTION {
        let tn = perp(n);
        let vt = dv.dot(tn) + (st.omega_pred[i] * ri + st.omega_pred[j] * rj);
        let tl = &cx.laws.tangential;
        kt = tl.stiffness(&pc.1, delta);
        let (ft, sliding, lost) = tangential_spring(hist, vt, cx.dt, kt, tl.friction(), fn_mag);
        f += ft * tn;
        // n × (ft perp(n)) = ft
        c = ft;
        if sliding {
            new_state = SLIDING;
            if ENERGY {
                en.slip += lost;
            }
        }
    }
    *out = PairForce { f, t: c };
    *state = new_state;
    if ENERGY {
        en.delta2 += cx.laws.normal.energy_term(&pc.0, delta);
        if T::FRICTION {
            en.spring2 += cx.laws.tangential.energy_term(kt, *hist * *hist);
        }
    }
    (f, c)
}

/// Compute every pair's force (laws chosen at compile time) and gather them.
pub fn compute_contacts<N: NormalLaw, T: TangentialLaw>(
    st: &mut GrainStore,
    nl: &mut NeighborList,
    model: &mut ContactModel<N, T>,
    dt: f64,
) {
    contacts_impl::<N, T, false, false>(st, nl, model, dt, LeImage::default());
}

/// As [`compute_contacts`] in a Lees–Edwards box (periodic in z with the
/// image `le`): the same kernel with the image selection compiled in.
pub fn compute_contacts_le<N: NormalLaw, T: TangentialLaw>(
    st: &mut GrainStore,
    nl: &mut NeighborList,
    model: &mut ContactModel<N, T>,
    dt: f64,
    le: LeImage,
) {
    contacts_impl::<N, T, false, true>(st, nl, model, dt, le);
}

/// As [`compute_contacts`], and return the step's contact energy terms;
/// `elastic_before` is the contacts' stored energy after the previous step
/// (its [`ContactEnergy::elastic`]; 0 before the first step). The work of
/// the contact forces is formed from each grain's contact force and torque
/// of the previous step, which the list keeps from the first call on
/// (`NeighborList::grain_contact`).
pub fn compute_contacts_with_energy<N: NormalLaw, T: TangentialLaw>(
    st: &mut GrainStore,
    nl: &mut NeighborList,
    model: &mut ContactModel<N, T>,
    dt: f64,
    elastic_before: f64,
) -> ContactEnergy {
    let (delta2, spring2, slip, work2) =
        contacts_impl::<N, T, true, false>(st, nl, model, dt, LeImage::default());
    let l = &model.laws;
    let elastic = 0.5 * (l.normal.energy_of_sum(delta2) + l.tangential.energy_of_sum(spring2));
    let work = 0.5 * dt * work2;
    ContactEnergy {
        elastic,
        normal_dissipation: -work - (elastic - elastic_before) - slip,
        slip_dissipation: slip,
    }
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

/// The pair loop and the gather; with `ENERGY`, returns
/// (Σ normal energy terms, Σ tangential energy terms, Σ slip losses,
/// Σ_grains (F_old + F)·v + (T_old + T) ω), each reduced over fixed chunks
/// in chunk order.
fn contacts_impl<N: NormalLaw, T: TangentialLaw, const ENERGY: bool, const LE: bool>(
    st: &mut GrainStore,
    nl: &mut NeighborList,
    model: &mut ContactModel<N, T>,
    dt: f64,
    le: LeImage,
) -> (f64, f64, f64, f64) {
    let n = st.len();
    model.refresh(st, nl);
    let ContactModel {
        laws,
        pair: pair_consts,
        chunk_energy,
    } = model;
    let NeighborList {
        pairs,
        out,
        state,
        hist,
        row_start,
        rev_start,
        rev_pair,
        grain_contact,
        ..
    } = nl;
    assert_eq!(row_start.len(), n + 1, "neighbour list out of date");
    assert_eq!(out.len(), pairs.len());
    assert_eq!(state.len(), pairs.len());
    if T::FRICTION && hist.len() != pairs.len() {
        hist.resize(pairs.len(), 0.0);
    }
    if ENERGY && grain_contact.len() != n {
        // first energy step: no contact force before it
        grain_contact.clear();
        grain_contact.resize(n, PairForce::default());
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
        width: *width,
        half_width: 0.5 * *width,
        le,
    };
    let nchunks = n.div_ceil(ROW_CHUNK);
    if ENERGY {
        chunk_energy.clear();
        chunk_energy.resize(nchunks, ChunkEnergy::default());
    }
    let out_p = SharedMut(out.as_mut_ptr());
    let state_p = SharedMut(state.as_mut_ptr());
    let hist_p = SharedMut(if T::FRICTION {
        hist.as_mut_ptr()
    } else {
        std::ptr::null_mut()
    });
    let energy_p = SharedMut(if ENERGY {
        chunk_energy.as_mut_ptr()
    } else {
        std::ptr::null_mut()
    });
    let pairs: &[Pair] = pairs;
    let pair_consts: &[(N::Pair, T::Pair)] = pair_consts;
    let cx = Ctx {
        view,
        laws: &*laws,
        dt,
    };
    let row_start: &[u32] = row_start;
    let chunk = |(c, (fc, tc)): (usize, (&mut [DVec2], &mut [f64]))| {
        let g0 = c * ROW_CHUNK;
        let (k0, k1) = (row_start[g0] as usize, row_start[g0 + fc.len()] as usize);
        // SAFETY: chunks cover disjoint row ranges, hence disjoint pair ranges
        let o = unsafe { out_p.slice(k0, k1) };
        let s = unsafe { state_p.slice(k0, k1) };
        let mut dummy = 0.0;
        let h: &mut [f64] = if T::FRICTION {
            unsafe { hist_p.slice(k0, k1) }
        } else {
            &mut []
        };
        let pr = &pairs[k0..k1];
        let pc = &pair_consts[k0..k1];
        // each row's sum in pair order, over the touching pairs only (an
        // open pair's force and torque are zero)
        fc.fill(DVec2::ZERO);
        tc.fill(0.0);
        let mut acc = ChunkEnergy::default();
        let mut touch = [Touch::default(); BLOCK];
        let mut opened = [0u32; BLOCK];
        for b0 in (0..pr.len()).step_by(BLOCK) {
            let b1 = (b0 + BLOCK).min(pr.len());
            let (m, q) =
                touching_pairs::<LE>(&pr[b0..b1], &s[b0..b1], &mut touch, &mut opened, &view);
            for &k in &opened[..q] {
                // opened this step: its stored energy leaves the elastic
                // total and its last force's share of the trapezoidal work
                // is in the grains' old contact forces
                let k = b0 + k as usize;
                o[k] = PairForce::default();
                s[k] = OPEN;
                if T::FRICTION {
                    h[k] = 0.0;
                }
            }
            for t in &touch[..m] {
                let k = b0 + t.k as usize;
                let p = &pr[k];
                let hk = if T::FRICTION { &mut h[k] } else { &mut dummy };
                let w = PairOut {
                    out: &mut o[k],
                    state: &mut s[k],
                    hist: hk,
                };
                let (f, cc) = contact_kernel::<N, T, ENERGY, LE>(p, t, &pc[k], w, &cx, &mut acc);
                let r = p.i as usize - g0;
                fc[r] += f;
                tc[r] += view.radius[p.i as usize] * cc;
            }
        }
        if ENERGY {
            // SAFETY: one chunk, one slot
            unsafe { energy_p.slice(c, c + 1)[0] = acc };
        }
    };
    if rayon::current_num_threads() > 1 && n > ROW_CHUNK {
        force
            .par_chunks_mut(ROW_CHUNK)
            .zip(torque.par_chunks_mut(ROW_CHUNK))
            .enumerate()
            .for_each(chunk);
    } else {
        force
            .chunks_mut(ROW_CHUNK)
            .zip(torque.chunks_mut(ROW_CHUNK))
            .enumerate()
            .for_each(chunk);
    }
    if ENERGY {
        gather_second::<true>(
            force,
            torque,
            radius,
            pairs,
            out,
            rev_start,
            rev_pair,
            Work {
                vel,
                omega,
                old: grain_contact,
                chunks: chunk_energy,
            },
        );
        // fixed-order reduction: independent of the thread count
        let (mut d2, mut s2, mut sl, mut w2) = (0.0, 0.0, 0.0, 0.0);
        for e in chunk_energy.iter() {
            d2 += e.delta2;
            s2 += e.spring2;
            sl += e.slip;
            w2 += e.work2;
        }
        (d2, s2, sl, w2)
    } else {
        gather_second::<false>(
            force,
            torque,
            radius,
            pairs,
            out,
            rev_start,
            rev_pair,
            Work {
                vel,
                omega,
                old: &mut [],
                chunks: &mut [],
            },
        );
        (0.0, 0.0, 0.0, 0.0)
    }
}

/// What the gather of the energy-accounting kernel needs to book the work
/// of the contact forces: the grains' velocities, their contact force and
/// torque of the previous step (replaced by this step's), and the chunks'
/// sums (one per `ROW_CHUNK` grains).
struct Work<'a> {
    vel: &'a [DVec2],
    omega: &'a [f64],
    old: &'a mut [PairForce],
    chunks: &'a mut [ChunkEnergy],
}

/// One chunk of the energy gather: its index, its grains' forces, torques
/// and old contact forces, and its sums.
type WorkChunk<'a> = (
    usize,
    (
        ((&'a mut [DVec2], &'a mut [f64]), &'a mut [PairForce]),
        &'a mut ChunkEnergy,
    ),
);

/// The second gather pass over grains `g0..g0 + f.len()` (their forces
/// `f` and torques `t`): add the pairs where a grain is second, in
/// increasing pair order. One flat loop over the grains' entries of the
/// transposed index (grouped by grain, so each grain's sum is formed in the
/// same order as a loop per grain would, without a loop exit per grain).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn gather_range(
    g0: usize,
    f: &mut [DVec2],
    t: &mut [f64],
    radius: &[f64],
    pairs: &[Pair],
    out: &[PairForce],
    rev_start: &[u32],
    rev_pair: &[u32],
) {
    let (a, b) = (rev_start[g0] as usize, rev_start[g0 + f.len()] as usize);
    for &k in &rev_pair[a..b] {
        let k = k as usize;
        let j = pairs[k].j as usize;
        let o = &out[k];
        let r = j - g0;
        f[r] -= o.f;
        t[r] += radius[j] * o.t;
    }
}

/// Second gather pass: add to each grain the pairs where it is second, in
/// increasing pair order, onto the row sums already in `force`/`torque`.
/// With `ENERGY`, also add `(F_old + F)·v + (T_old + T) ω` of each grain to
/// its chunk's `work2` (chunks of `ROW_CHUNK` grains, summed in grain order)
/// and keep `F`, `T` as the next step's old ones.
#[allow(clippy::too_many_arguments)]
fn gather_second<const ENERGY: bool>(
    force: &mut [DVec2],
    torque: &mut [f64],
    radius: &[f64],
    pairs: &[Pair],
    out: &[PairForce],
    rev_start: &[u32],
    rev_pair: &[u32],
    work: Work,
) {
    let one = |g0: usize, f: &mut [DVec2], t: &mut [f64]| {
        gather_range(g0, f, t, radius, pairs, out, rev_start, rev_pair)
    };
    if ENERGY {
        let Work {
            vel,
            omega,
            old,
            chunks,
        } = work;
        // chunks of ROW_CHUNK grains, whatever the thread count
        let run = |(c, (((f, t), o), e)): WorkChunk| {
            let g0 = c * ROW_CHUNK;
            one(g0, f, t);
            let v = &vel[g0..g0 + f.len()];
            let om = &omega[g0..g0 + f.len()];
            let mut w2 = 0.0;
            for (((fk, tk), ok), (vk, wk)) in f
                .iter()
                .zip(t.iter())
                .zip(o.iter_mut())
                .zip(v.iter().zip(om))
            {
                w2 += (ok.f + *fk).dot(*vk) + (ok.t + *tk) * wk;
                *ok = PairForce { f: *fk, t: *tk };
            }
            e.work2 = w2;
        };
        if rayon::current_num_threads() > 1 && force.len() > GRAIN_CHUNK {
            force
                .par_chunks_mut(ROW_CHUNK)
                .zip(torque.par_chunks_mut(ROW_CHUNK))
                .zip(old.par_chunks_mut(ROW_CHUNK))
                .zip(chunks.par_iter_mut())
                .enumerate()
                .for_each(run);
        } else {
            force
                .chunks_mut(ROW_CHUNK)
                .zip(torque.chunks_mut(ROW_CHUNK))
                .zip(old.chunks_mut(ROW_CHUNK))
                .zip(chunks.iter_mut())
                .enumerate()
                .for_each(run);
        }
    } else if rayon::current_num_threads() > 1 && force.len() > GRAIN_CHUNK {
        force
            .par_chunks_mut(GRAIN_CHUNK)
            .zip(torque.par_chunks_mut(GRAIN_CHUNK))
            .enumerate()
            .for_each(|(c, (f, t))| one(c * GRAIN_CHUNK, f, t));
    } else {
        one(0, force, torque);
    }
}

/// Sum the per-pair forces onto grains: a grain's own row first, then the
/// pairs where it is second, each in increasing pair order (the order the
/// contact kernel sums them in).
pub fn gather_forces(st: &mut GrainStore, nl: &NeighborList) {
    let NeighborList {
        pairs,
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
    gather_second::<false>(
        force,
        torque,
        radius,
        pairs,
        out,
        rev_start,
        rev_pair,
        Work {
            vel: &[],
            omega: &[],
            old: &mut [],
            chunks: &mut [],
        },
    );
}

/// System of the `Contacts` set for the laws `N`, `T`.
pub fn contact_system<N: NormalLaw, T: TangentialLaw>(
    mut store: ResMut<GrainStore>,
    mut list: ResMut<NeighborList>,
    mut model: ResMut<ContactModel<N, T>>,
    clock: Res<Clock>,
) {
    compute_contacts(&mut store, &mut list, &mut model, clock.dt);
}

/// The step's contact energy terms, written by [`contact_energy_system`].
#[derive(Resource, Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
pub struct StepContactEnergy(pub ContactEnergy);

/// System of the `Contacts` set that also accounts the contact energy
/// (scheduled instead of [`contact_system`] when a scenario asks for the
/// energy budget).
pub fn contact_energy_system<N: NormalLaw, T: TangentialLaw>(
    mut store: ResMut<GrainStore>,
    mut list: ResMut<NeighborList>,
    mut model: ResMut<ContactModel<N, T>>,
    clock: Res<Clock>,
    mut energy: ResMut<StepContactEnergy>,
) {
    energy.0 = compute_contacts_with_energy(
        &mut store,
        &mut list,
        &mut model,
        clock.dt,
        energy.0.elastic,
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::ContactParams;
    use crate::contact::laws::{Coulomb, LinearDashpot};
    use crate::store::GrainInit;

    type Model = ContactModel<LinearDashpot, Coulomb>;

    /// The linear law with Coulomb friction of `prm`.
    fn model(prm: &ContactParams) -> Model {
        match (prm.normal, prm.tangential) {
            (
                crate::contact::laws::NormalModel::Linear(normal),
                crate::contact::laws::TangentialModel::Coulomb(tangential),
            ) => ContactModel::new(Laws { normal, tangential }),
            _ => unreachable!("a frictional linear law"),
        }
    }

    /// A small deterministic generator in [−1, 1) (test input only).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    /// A jammed-ish square patch of 64 grains, overlapping by ~1 % of d,
    /// with random velocities and spins, and its neighbour list.
    fn patch(seed: u64) -> (GrainStore, NeighborList, ContactParams) {
        let mut g = Lcg(seed);
        let prm = ContactParams::new(1e4, 0.5, 0.2, 0.3).unwrap();
        let mut inits = Vec::new();
        for a in 0..8 {
            for b in 0..8 {
                inits.push(GrainInit {
                    pos: DVec2::new(0.5 + 0.99 * a as f64, 0.99 * b as f64)
                        + 0.01 * DVec2::new(g.next(), g.next()),
                    vel: 0.5 * DVec2::new(g.next(), g.next()),
                    omega: g.next(),
                    radius: 0.5 + 0.01 * g.next(),
                    mass: 1.0,
                    body: FREE,
                });
            }
        }
        let mut st = GrainStore::new(8.0 * 0.99, &inits, [-20.0, 20.0]);
        let mut nl = NeighborList::new(0.5, true);
        nl.rebuild(&mut st);
        (st, nl, prm)
    }

    /// Stored energy of each pair of the list now (0 for an open pair).
    fn pair_energy(st: &GrainStore, nl: &NeighborList, prm: &ContactParams) -> Vec<f64> {
        nl.pairs
            .iter()
            .enumerate()
            .map(|(k, p)| {
                if nl.state[k] == OPEN {
                    return 0.0;
                }
                let (i, j) = (p.i as usize, p.j as usize);
                let d = st.min_image(st.pos[j] - st.pos[i]);
                let delta = st.radius[i] + st.radius[j] - d.length();
                0.5 * prm.kn * delta * delta + 0.5 * prm.kt * nl.hist[k] * nl.hist[k]
            })
            .collect()
    }

    /// A list build carries each contact's spring so that its force is
    /// unchanged, also for the pairs whose two slots swap order (the
    /// scalar along `perp(n)` keeps its value: the spring vector and the
    /// tangent both change sign): the forces and torques of a resting
    /// patch with loaded springs, grain by grain, are the same before and
    /// after a build that reverses the slot order along x.
    #[test]
    fn a_list_build_keeps_every_springs_force() {
        let (mut st, mut nl, prm) = patch(3);
        let mut m = model(&prm);
        // mirror the patch in x: same pairs and distances, and the next
        // build's cell sort reverses most rows
        for k in 0..st.len() {
            st.pos[k].x = (st.width - st.pos[k].x).rem_euclid(st.width);
            st.vel[k] = DVec2::ZERO;
            st.vel_pred[k] = DVec2::ZERO;
            st.omega[k] = 0.0;
            st.omega_pred[k] = 0.0;
        }
        compute_contacts(&mut st, &mut nl, &mut m, 1e-3);
        // springs well inside the Coulomb cone, of both signs
        let mut g = Lcg(5);
        let mut loaded = 0;
        for k in 0..nl.pairs.len() {
            if nl.state[k] != OPEN {
                nl.hist[k] = 1e-5 * g.next();
                loaded += 1;
            }
        }
        compute_contacts(&mut st, &mut nl, &mut m, 1e-3);
        let by_id = |st: &GrainStore| {
            let mut v = vec![(DVec2::ZERO, 0.0); st.len()];
            for k in 0..st.len() {
                v[st.id[k] as usize] = (st.force[k], st.torque[k]);
            }
            v
        };
        let before = by_id(&st);
        let ids: Vec<u32> = st.id.clone();
        nl.rebuild(&mut st);
        assert_ne!(ids, st.id, "the build re-sorts the slots");
        compute_contacts(&mut st, &mut nl, &mut m, 1e-3);
        let after = by_id(&st);
        assert!(loaded > 50, "{loaded} loaded springs");
        let scale = prm.kt * 1e-5;
        for (a, b) in before.iter().zip(&after) {
            assert!((a.0 - b.0).length() <= 1e-9 * scale, "{a:?} against {b:?}");
            assert!((a.1 - b.1).abs() <= 1e-9 * scale, "{a:?} against {b:?}");
        }
    }

    /// The energy kernel's dissipation equals the sum over pairs of each
    /// pair's own exact discrete dissipation (the trapezoidal work of its
    /// force and torques on the step's displacements, less the change of its
    /// stored energy), pairs opening and closing included; and its forces
    /// are the plain kernel's, bit for bit.
    #[test]
    fn energy_kernel_books_each_pairs_discrete_dissipation() {
        let (mut st, mut nl, prm) = patch(7);
        let (mut st_plain, mut nl_plain, _) = patch(7);
        let (mut m, mut m_plain) = (model(&prm), model(&prm));
        let dt = 1e-3;
        let mut g = Lcg(99);
        let mut prev = ContactEnergy::default();
        let mut e_pair = vec![0.0; nl.pairs.len()];
        let (mut d_kernel, mut d_ref, mut slip, mut scale) = (0.0, 0.0, 0.0, 0.0);
        let (mut opened, mut closed) = (0, 0);
        for _ in 0..400 {
            // an arbitrary motion: velocities kicked at random, positions
            // advanced by v dt (the displacement the budget books)
            for s in [&mut st, &mut st_plain] {
                let mut h = Lcg(g.0);
                for k in 0..s.len() {
                    s.vel[k] += 0.05 * DVec2::new(h.next(), h.next());
                    s.omega[k] += 0.05 * h.next();
                    s.vel_pred[k] = s.vel[k];
                    s.omega_pred[k] = s.omega[k];
                    let p = s.pos[k] + s.vel[k] * dt;
                    s.pos[k] = DVec2::new(p.x.rem_euclid(s.width), p.y);
                }
            }
            for _ in 0..3 * st.len() {
                g.next();
            }
            let old_out = nl.out.clone();
            let old_state = nl.state.clone();
            let e = compute_contacts_with_energy(&mut st, &mut nl, &mut m, dt, prev.elastic);
            compute_contacts(&mut st_plain, &mut nl_plain, &mut m_plain, dt);
            assert_eq!(st.force, st_plain.force);
            assert_eq!(st.torque, st_plain.torque);
            let e_new = pair_energy(&st, &nl, &prm);
            let mut d_step = 0.0;
            for (k, p) in nl.pairs.iter().enumerate() {
                let (i, j) = (p.i as usize, p.j as usize);
                let (a, b) = (old_out[k], nl.out[k]);
                let w = 0.5
                    * ((a.f + b.f).dot((st.vel[i] - st.vel[j]) * dt)
                        + (a.t + b.t)
                            * (st.radius[i] * st.omega[i] + st.radius[j] * st.omega[j])
                            * dt);
                d_step += -w - (e_new[k] - e_pair[k]);
                opened += (old_state[k] != OPEN && nl.state[k] == OPEN) as u32;
                closed += (old_state[k] == OPEN && nl.state[k] != OPEN) as u32;
            }
            let total: f64 = e_new.iter().sum();
            assert!(
                (e.elastic - total).abs() <= 1e-12 * total,
                "elastic {} against {total}",
                e.elastic
            );
            d_kernel += e.normal_dissipation + e.slip_dissipation;
            d_ref += d_step;
            slip += e.slip_dissipation;
            scale += d_step.abs();
            e_pair = e_new;
            prev = e;
        }
        eprintln!(
            "D kernel {d_kernel:.12e}, per pair {d_ref:.12e}, slip {slip:.4e}, opened {opened}, closed {closed}"
        );
        // the scene must exercise what is tested: contacts that open and
        // close, and sliding
        assert!(
            opened > 10 && closed > 10,
            "opened {opened}, closed {closed}"
        );
        assert!(slip > 0.0);
        // the two sums hold the same terms in a different order: rounding
        // only, ~1e-16 of Σ|D| per term added (a few thousand terms)
        assert!(
            (d_kernel - d_ref).abs() <= 1e-12 * scale,
            "kernel {d_kernel} against per-pair {d_ref} (scale {scale})"
        );
    }
}
