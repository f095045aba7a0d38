//! The Verlet neighbour list: a half list of candidate pairs sorted by the
//! first slot, the per-pair outputs of the contact kernel, the per-pair
//! contact state and tangential history, and the transposed index used to
//! gather forces in a fixed order (so results do not depend on the thread
//! count). What the contact law derives per pair lives with the law
//! (`crate::contact::ContactModel`).

use super::cells::CellGrid;
use crate::contact::LeImage;
use crate::store::{FREE, GrainStore};
use bevy_ecs::prelude::*;
use glam::DVec2;

/// A candidate pair `i < j`.
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
pub struct Pair {
    /// First slot (the row).
    pub i: u32,
    /// Second slot.
    pub j: u32,
}

/// The force a pair exerted this step: what the gather reads, kept apart
/// from the pair's contact state (`NeighborList::state`) so the gather
/// streams 24 bytes per pair. An open pair's force is zero.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PairForce {
    /// Force on `i` (the force on `j` is its opposite).
    pub f: DVec2,
    /// Torque coefficient `c = n × f_t`: the torque on `i` is `r_i c`, the
    /// torque on `j` is `r_j c` (unchanged when the pair is flipped).
    pub t: f64,
}

/// A pair that is not touching (`NeighborList::state`).
pub const OPEN: u8 = 0;
/// A pair in contact, its tangential force inside the Coulomb cone.
pub const STICKING: u8 = 1;
/// A pair in contact, sliding at the Coulomb limit.
pub const SLIDING: u8 = 2;

/// The contacts of a list being replaced, by first (old) slot.
struct Carry {
    row: Vec<u32>,
    j: Vec<u32>,
    state: Vec<u8>,
    hist: Vec<f64>,
}

/// The neighbour list and everything aligned with it.
#[derive(Resource, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct NeighborList {
    /// Skin in d.
    pub skin: f64,
    /// Interaction range beyond contact that the list must hold (0 for the
    /// core contact law; a plugin with a longer-ranged pair force raises it,
    /// below `skin`). The list is rebuilt before any grain has moved
    /// `(skin − range)/2`, so every pair with a gap below `range` is in it.
    pub range: f64,
    /// Carry tangential history across rebuilds (frictional law only).
    pub keep_history: bool,
    /// Candidate pairs, sorted by `i`.
    pub pairs: Vec<Pair>,
    /// Tangential spring elongation of each pair (frictional law only),
    /// along the pair's tangent `perp(n)`, `n` the unit vector from `i` to
    /// `j`: the spring is `hist[k] perp(n)` (see
    /// [`crate::contact::laws::tangential_spring`]).
    pub hist: Vec<f64>,
    /// Force of each pair this step.
    pub out: Vec<PairForce>,
    /// Contact state of each pair: [`OPEN`], [`STICKING`] or [`SLIDING`].
    pub state: Vec<u8>,
    /// `row_start[i]..row_start[i+1]` are the pairs whose first slot is `i`.
    pub row_start: Vec<u32>,
    /// `rev_start[j]..rev_start[j+1]` index `rev_pair`: the pairs whose second slot is `j`.
    pub rev_start: Vec<u32>,
    /// Pair indices grouped by second slot, in increasing order.
    pub rev_pair: Vec<u32>,
    /// The cell grid of the last build.
    pub grid: CellGrid,
    /// Number of builds so far.
    pub builds: u64,
    /// Force a rebuild at the next broad-phase run.
    pub dirty: bool,
    /// Whether the contact law's per-pair constants were derived from the
    /// current pairs: cleared at every build (and false in a list restored
    /// from a checkpoint, which does not keep it), set by the contact
    /// kernel when it derives them.
    #[serde(skip)]
    pub constants_current: bool,
    /// Each grain's total contact force and torque (`f`, and the torque
    /// itself in `t`) of the last step, by slot: the energy-accounting
    /// kernel's trapezoidal contact work needs the previous step's. Empty
    /// for the plain kernel; re-ordered with the store at every rebuild.
    pub grain_contact: Vec<PairForce>,
}

impl NeighborList {
    /// An empty list that will build on first use.
    pub fn new(skin: f64, keep_history: bool) -> Self {
        Self {
            skin,
            keep_history,
            dirty: true,
            ..Default::default()
        }
    }

    /// The squared displacement that triggers a rebuild, `((skin − range)/2)²`.
    #[inline]
    pub fn rebuild_limit2(&self) -> f64 {
        let h = 0.5 * (self.skin - self.range);
        h * h
    }

    /// Whether some grain moved more than half the skin (less the range)
    /// since the last build
    /// (a full scan of the positions against those of the last build).
    pub fn needs_rebuild(&self, store: &GrainStore) -> bool {
        if self.dirty || store.x_ref.len() != store.len() {
            return true;
        }
        let lim = self.rebuild_limit2();
        store
            .pos
            .iter()
            .zip(&store.x_ref)
            .any(|(&p, &r)| store.min_image(p - r).length_squared() > lim)
    }

    /// As [`Self::needs_rebuild`], but from the largest displacement the
    /// drift recorded while moving the grains when there is one (consumed,
    /// so a step without a drift falls back to the scan).
    pub fn needs_rebuild_after_drift(&self, store: &mut GrainStore) -> bool {
        match store.max_disp2.take() {
            Some(m2) if !self.dirty && store.x_ref.len() == store.len() => {
                m2 > self.rebuild_limit2()
            }
            _ => self.needs_rebuild(store),
        }
    }

    /// Re-sort the store by cell and rebuild the list, carrying history over.
    pub fn rebuild(&mut self, store: &mut GrainStore) {
        self.rebuild_impl::<false>(store, LeImage::default());
    }

    /// As [`Self::rebuild`] in a Lees–Edwards box: periodic in z with the
    /// image `le` (every z in [0, H) — `crate::simple_shear` wraps the
    /// grains first). The box must be at least 3 cells high.
    pub fn rebuild_le(&mut self, store: &mut GrainStore, le: LeImage) {
        self.rebuild_impl::<true>(store, le);
    }

    fn rebuild_impl<const LE: bool>(&mut self, store: &mut GrainStore, le: LeImage) {
        let n = store.len();
        let rmax = store.radius.iter().cloned().fold(0.0, f64::max);
        let reach = 2.0 * rmax + self.skin;
        if LE {
            self.grid.layout_periodic(store.width, le.height, reach);
        } else {
            self.grid.layout(&store.pos, store.width, reach);
        }
        let perm = self.grid.sort(&store.pos);
        store.permute(&perm);
        if self.grain_contact.len() == n {
            let old = std::mem::take(&mut self.grain_contact);
            self.grain_contact = perm.iter().map(|&p| old[p as usize]).collect();
        } else {
            self.grain_contact.clear();
        }

        // the old list's contacts (open pairs carry nothing: their output
        // and spring are zero), in old slots, for the transfer; the list's
        // own arrays are then rebuilt in place, so the old and the new list
        // are never held at once
        let carry = self.take_contacts(n);
        let old_np = self.pairs.len();
        self.pairs.clear();
        // room for the new list without doubling growth (capacity that is
        // never written costs address space, not memory)
        self.pairs.reserve_exact((old_np + old_np / 8).max(4 * n));

        if LE {
            self.push_candidates_le(store, le);
        } else {
            self.push_candidates(store);
        }

        let np = self.pairs.len();
        self.out.clear();
        self.out.resize(np, PairForce::default());
        self.state.clear();
        self.state.resize(np, OPEN);
        self.hist.clear();
        if self.keep_history {
            self.hist.resize(np, 0.0);
        }
        // carry each surviving contact's state and history over (its force
        // is written by the next kernel before anything reads it)
        if let Some(c) = &carry {
            for (k, p) in self.pairs.iter().enumerate() {
                let (oa, ob) = (perm[p.i as usize] as usize, perm[p.j as usize] as usize);
                // a pair whose slots swapped keeps its spring's scalar: the
                // spring vector and the tangent both change sign
                let (lo, hi) = if oa < ob { (oa, ob) } else { (ob, oa) };
                let (s, e) = (c.row[lo] as usize, c.row[lo + 1] as usize);
                for q in s..e {
                    if c.j[q] as usize == hi {
                        self.state[k] = c.state[q];
                        if self.keep_history && !c.hist.is_empty() {
                            self.hist[k] = c.hist[q];
                        }
                        break;
                    }
                }
            }
        }
        drop(carry);

        // transposed index: pairs grouped by j, increasing pair index
        self.rev_start.clear();
        self.rev_start.resize(n + 1, 0);
        for p in &self.pairs {
            self.rev_start[p.j as usize + 1] += 1;
        }
        for k in 0..n {
            self.rev_start[k + 1] += self.rev_start[k];
        }
        self.rev_pair.clear();
        self.rev_pair.resize(np, 0);
        let mut fill: Vec<u32> = self.rev_start[..n].to_vec();
        for (k, p) in self.pairs.iter().enumerate() {
            let f = &mut fill[p.j as usize];
            self.rev_pair[*f as usize] = k as u32;
            *f += 1;
        }

        store.x_ref.clear();
        store.x_ref.extend_from_slice(&store.pos);
        store.max_disp2 = None;
        self.builds += 1;
        self.dirty = false;
        self.constants_current = false;
    }

    /// The candidate pairs of the walled (z-bounded) grid, row by row.
    fn push_candidates(&mut self, store: &GrainStore) {
        let n = store.len();
        let g = &self.grid;
        self.row_start.clear();
        self.row_start.reserve_exact(n + 1);
        self.row_start.push(0);
        for i in 0..n {
            let pi = store.pos[i];
            let ri = store.radius[i];
            let wall_i = store.body[i] != FREE;
            let (cx, cz) = g.cell(pi);
            let (xs, nxs) = g.x_neighbours(cx);
            let z_lo = cz.saturating_sub(1);
            let z_hi = (cz + 1).min(g.nz - 1);
            for czn in z_lo..=z_hi {
                for &cxn in &xs[..nxs] {
                    let c = czn * g.nx + cxn;
                    let (a, b) = (g.start[c] as usize, g.start[c + 1] as usize);
                    for j in a.max(i + 1)..b {
                        if wall_i && store.body[j] != FREE {
                            continue;
                        }
                        let d = store.min_image(store.pos[j] - pi);
                        let cut = ri + store.radius[j] + self.skin;
                        if d.length_squared() < cut * cut {
                            self.pairs.push(Pair {
                                i: i as u32,
                                j: j as u32,
                            });
                        }
                    }
                }
            }
            self.row_start.push(self.pairs.len() as u32);
        }
    }

    /// The candidate pairs of the Lees–Edwards grid: rows wrap in z, and
    /// across the z boundary the neighbouring cells are those around the
    /// grain's x less (above) or plus (below) the image shift.
    fn push_candidates_le(&mut self, store: &GrainStore, le: LeImage) {
        let n = store.len();
        let g = &self.grid;
        self.row_start.clear();
        self.row_start.reserve_exact(n + 1);
        self.row_start.push(0);
        let w = store.width;
        let cell_x = |x: f64| ((x.rem_euclid(w) / g.cw) as usize).min(g.nx - 1);
        for i in 0..n {
            let pi = store.pos[i];
            let ri = store.radius[i];
            let (cx, cz) = g.cell(pi);
            let rows = [
                ((cz + g.nz - 1) % g.nz, cz == 0, le.shift),
                (cz, false, 0.0),
                ((cz + 1) % g.nz, cz + 1 == g.nz, -le.shift),
            ];
            for (czn, wraps, shift) in rows {
                let cxc = if wraps { cell_x(pi.x + shift) } else { cx };
                let (xs, nxs) = g.x_neighbours(cxc);
                for &cxn in &xs[..nxs] {
                    let c = czn * g.nx + cxn;
                    let (a, b) = (g.start[c] as usize, g.start[c + 1] as usize);
                    for j in a.max(i + 1)..b {
                        let (d, _) = le.nearest(store.pos[j] - pi, w);
                        let cut = ri + store.radius[j] + self.skin;
                        if d.length_squared() < cut * cut {
                            self.pairs.push(Pair {
                                i: i as u32,
                                j: j as u32,
                            });
                        }
                    }
                }
            }
            self.row_start.push(self.pairs.len() as u32);
        }
    }

    /// The pairs of the current list in contact (`state != OPEN`), grouped
    /// by first slot, with their state and spring; `None` when there is no
    /// list for `n` slots to carry over.
    fn take_contacts(&self, n: usize) -> Option<Carry> {
        if self.pairs.is_empty()
            || self.row_start.len() != n + 1
            || self.state.len() != self.pairs.len()
        {
            return None;
        }
        let with_hist = self.keep_history && self.hist.len() == self.pairs.len();
        let nc = self.state.iter().filter(|&&s| s != OPEN).count();
        let cap = |on: bool| if on { nc } else { 0 };
        let mut c = Carry {
            row: Vec::with_capacity(n + 1),
            j: Vec::with_capacity(nc),
            state: Vec::with_capacity(nc),
            hist: Vec::with_capacity(cap(with_hist)),
        };
        c.row.push(0);
        for i in 0..n {
            for q in self.row_start[i] as usize..self.row_start[i + 1] as usize {
                if self.state[q] != OPEN {
                    c.j.push(self.pairs[q].j);
                    c.state.push(self.state[q]);
                    if with_hist {
                        c.hist.push(self.hist[q]);
                    }
                }
            }
            c.row.push(c.j.len() as u32);
        }
        Some(c)
    }

    /// Unit normal from `i` to `j` and overlap δ = r_i + r_j − |d| (> 0 in
    /// contact) of pair `k`, from the current positions: what observers use
    /// instead of a stored copy (the kernel saw the same positions).
    pub fn geometry(&self, store: &GrainStore, k: usize) -> (DVec2, f64) {
        let p = self.pairs[k];
        let (i, j) = (p.i as usize, p.j as usize);
        let d = store.min_image(store.pos[j] - store.pos[i]);
        let dist = d.length();
        (d / dist, store.radius[i] + store.radius[j] - dist)
    }

    /// Number of pairs in contact (overlap > 0), split into free–free and free–wall.
    pub fn contact_counts(&self, store: &GrainStore) -> (usize, usize) {
        let (mut ff, mut fw) = (0, 0);
        for (p, &s) in self.pairs.iter().zip(&self.state) {
            if s != OPEN {
                if store.body[p.i as usize] == FREE && store.body[p.j as usize] == FREE {
                    ff += 1;
                } else {
                    fw += 1;
                }
            }
        }
        (ff, fw)
    }
}

/// System of the `Broad` set: rebuild the list when needed.
pub fn broad_phase_system(mut store: ResMut<GrainStore>, mut list: ResMut<NeighborList>) {
    if list.needs_rebuild_after_drift(&mut store) {
        list.rebuild(&mut store);
    }
}
