//! The contact network of one instant: contacts per grain, sliding contacts,
//! rattlers, and the contact force each grain receives, computed from the
//! contact kernel's per-pair outputs into reusable per-slot buffers.
//!
//! **Contacts** are the pairs the kernel found overlapping this step
//! (`NeighborList::state` not `OPEN`), between two mobile grains or a mobile grain and a
//! wall grain (glued grains are never counted as grains themselves).
//!
//! **Sliding**: a contact slides when its tangential force is at the Coulomb
//! limit to a relative tolerance, `|f_t| ≥ (1 − tol) μ_p f_n` (or when the
//! kernel capped it, `state == 2`). Frictionless contacts never slide.
//!
//! **Rattlers** follow the jamming literature (O'Hern et al. 2003 for
//! frictionless disks; Silbert 2010, Henkes, van Hecke & van Saarloos 2010 for
//! frictional ones): a mobile grain is a rattler when it has fewer than
//! D + 1 = 3 contacts without friction, or fewer than 2 contacts with
//! friction, counting only contacts with non-rattlers (wall grains are never
//! rattlers). Removal goes on until no grain changes, since removing a
//! rattler can turn its neighbours into rattlers.

use crate::broad_phase::{NeighborList, OPEN, SLIDING};
use crate::store::{FREE, GrainStore};
use glam::DVec2;

/// Reusable per-slot and per-pair buffers of the network analysis.
#[derive(Debug, Default, Clone, serde::Serialize, serde::Deserialize)]
pub struct Network {
    /// Contacts of each slot (all contacts).
    pub contacts: Vec<u32>,
    /// Sliding contacts of each slot.
    pub sliding: Vec<u32>,
    /// Contacts of each slot with non-rattlers (0 for rattlers).
    pub contacts_nr: Vec<u32>,
    /// Sliding contacts of each slot with non-rattlers.
    pub sliding_nr: Vec<u32>,
    /// Whether each slot is a rattler.
    pub rattler: Vec<bool>,
    /// Whether each pair slides (aligned with `NeighborList::pairs`).
    pub pair_sliding: Vec<bool>,
    /// Sum of the contact forces on each slot.
    pub contact_force: Vec<DVec2>,
    /// Contact adjacency (CSR over slots, scratch of the rattler removal).
    #[serde(skip)]
    adj_start: Vec<u32>,
    #[serde(skip)]
    adj: Vec<u32>,
    #[serde(skip)]
    stack: Vec<u32>,
}

/// Fewest contacts of a non-rattler: D + 1 = 3 frictionless, 2 frictional.
pub fn rattler_threshold(frictional: bool) -> u32 {
    if frictional { 2 } else { 3 }
}

impl Network {
    /// Analyse the current contacts. `mu` is μ_p (0 = frictionless), `tol`
    /// the sliding tolerance.
    pub fn analyse(&mut self, st: &GrainStore, nl: &NeighborList, mu: f64, tol: f64) {
        let n = st.len();
        for v in [
            &mut self.contacts,
            &mut self.sliding,
            &mut self.contacts_nr,
            &mut self.sliding_nr,
        ] {
            v.clear();
            v.resize(n, 0);
        }
        self.rattler.clear();
        self.rattler.resize(n, false);
        self.contact_force.clear();
        self.contact_force.resize(n, DVec2::ZERO);
        self.pair_sliding.clear();
        self.pair_sliding.resize(nl.pairs.len(), false);
        let frictional = mu > 0.0;
        for (k, (p, o)) in nl.pairs.iter().zip(&nl.out).enumerate() {
            let state = nl.state[k];
            if state == OPEN {
                continue;
            }
            let (i, j) = (p.i as usize, p.j as usize);
            self.contacts[i] += 1;
            self.contacts[j] += 1;
            self.contact_force[i] += o.f;
            self.contact_force[j] -= o.f;
            if frictional {
                let d = st.min_image(st.pos[j] - st.pos[i]);
                let nrm = d.normalize_or_zero();
                let ft = o.f - o.f.dot(nrm) * nrm;
                // the normal force magnitude: −f·n (f_t is normal to n)
                let fn_mag = -o.f.dot(nrm);
                let slides = state == SLIDING || ft.length() >= (1.0 - tol) * mu * fn_mag;
                if slides && fn_mag > 0.0 {
                    self.pair_sliding[k] = true;
                    self.sliding[i] += 1;
                    self.sliding[j] += 1;
                }
            }
        }
        // rattler removal: peel grains with too few contacts with
        // non-rattlers, updating their neighbours' counts, until none is
        // left (the result is the unique largest set in which every mobile
        // grain keeps `thr` contacts: the fixed point of repeated sweeps)
        let thr = rattler_threshold(frictional);
        self.adj_start.clear();
        self.adj_start.resize(n + 1, 0);
        for k in 0..n {
            self.adj_start[k + 1] = self.adj_start[k] + self.contacts[k];
        }
        self.adj.clear();
        self.adj.resize(self.adj_start[n] as usize, 0);
        // contacts_nr doubles as the fill cursor, then holds the counts
        self.contacts_nr.copy_from_slice(&self.adj_start[..n]);
        for (p, &state) in nl.pairs.iter().zip(&nl.state) {
            if state == OPEN {
                continue;
            }
            let (i, j) = (p.i as usize, p.j as usize);
            self.adj[self.contacts_nr[i] as usize] = p.j;
            self.contacts_nr[i] += 1;
            self.adj[self.contacts_nr[j] as usize] = p.i;
            self.contacts_nr[j] += 1;
        }
        self.contacts_nr.copy_from_slice(&self.contacts);
        self.stack.clear();
        for k in 0..n {
            if st.body[k] == FREE && self.contacts_nr[k] < thr {
                self.rattler[k] = true;
                self.stack.push(k as u32);
            }
        }
        while let Some(k) = self.stack.pop() {
            let k = k as usize;
            for a in self.adj_start[k]..self.adj_start[k + 1] {
                let m = self.adj[a as usize] as usize;
                if self.rattler[m] {
                    continue;
                }
                self.contacts_nr[m] -= 1;
                if st.body[m] == FREE && self.contacts_nr[m] < thr {
                    self.rattler[m] = true;
                    self.stack.push(m as u32);
                }
            }
        }
        for k in 0..n {
            if self.rattler[k] {
                self.contacts_nr[k] = 0;
            }
        }
        for (k, (p, &state)) in nl.pairs.iter().zip(&nl.state).enumerate() {
            let (i, j) = (p.i as usize, p.j as usize);
            if state != OPEN && self.pair_sliding[k] && !self.rattler[i] && !self.rattler[j] {
                self.sliding_nr[i] += 1;
                self.sliding_nr[j] += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::broad_phase::{Pair, PairForce, STICKING};
    use crate::store::GrainInit;

    /// The rattler removal by repeated sweeps over all pairs (the definition).
    fn sweeps(body: &[u8], pairs: &[(usize, usize)], thr: u32) -> Vec<bool> {
        let n = body.len();
        let mut rattler = vec![false; n];
        loop {
            let mut count = vec![0u32; n];
            for &(i, j) in pairs {
                if !rattler[i] && !rattler[j] {
                    count[i] += 1;
                    count[j] += 1;
                }
            }
            let mut changed = false;
            for k in 0..n {
                if body[k] == FREE && !rattler[k] && count[k] < thr {
                    rattler[k] = true;
                    changed = true;
                }
            }
            if !changed {
                return rattler;
            }
        }
    }

    /// Peeling finds the same rattlers, and the same contact counts with
    /// non-rattlers, as repeated sweeps, on random contact graphs from
    /// sparse (almost all rattlers, long removal chains) to dense, with and
    /// without friction, glued grains included.
    #[test]
    fn peeling_matches_repeated_sweeps() {
        let mut seed = 0x9e3779b97f4a7c15u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let n = 300;
        let grains: Vec<GrainInit> = (0..n)
            .map(|k| GrainInit {
                pos: DVec2::new(k as f64, 0.0),
                vel: DVec2::ZERO,
                omega: 0.0,
                radius: 0.5,
                mass: 1.0,
                body: if k % 37 == 0 { 1 } else { FREE },
            })
            .collect();
        let st = GrainStore::new(1e6, &grains, [0.0, 0.0]);
        let mut removed_some = false;
        for (trial, per_grain) in [0.6, 0.9, 1.2, 1.6, 2.5].into_iter().enumerate() {
            for mu in [0.0, 0.4] {
                let m = (per_grain * n as f64) as usize;
                let mut nl = NeighborList::default();
                let mut seen = std::collections::HashSet::new();
                let mut contacts = Vec::new();
                while nl.pairs.len() < m + m / 2 {
                    let (a, b) = ((next() % n as u64) as usize, (next() % n as u64) as usize);
                    let (i, j) = (a.min(b), a.max(b));
                    if i == j || !seen.insert((i, j)) {
                        continue;
                    }
                    let closed = nl.pairs.len() % 3 != 2;
                    nl.pairs.push(Pair {
                        i: i as u32,
                        j: j as u32,
                    });
                    nl.out.push(PairForce::default());
                    nl.state.push(if closed { STICKING } else { OPEN });
                    if closed {
                        contacts.push((i, j));
                    }
                }
                let mut net = Network::default();
                net.analyse(&st, &nl, mu, 1e-6);
                let thr = rattler_threshold(mu > 0.0);
                let want = sweeps(&st.body, &contacts, thr);
                assert_eq!(net.rattler, want, "trial {trial}, mu {mu}");
                let mut count = vec![0u32; n];
                for &(i, j) in &contacts {
                    if !want[i] && !want[j] {
                        count[i] += 1;
                        count[j] += 1;
                    }
                }
                assert_eq!(net.contacts_nr, count, "trial {trial}, mu {mu}");
                let r = want.iter().filter(|&&x| x).count();
                removed_some |= r > 0 && r < n - n / 37;
            }
        }
        assert!(removed_some);
    }
}
