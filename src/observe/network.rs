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
//! rattlers). Removal is iterated until no grain changes, since removing a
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
    /// Iterations of the rattler removal at the last analysis.
    pub rattler_passes: u32,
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
        // iterative rattler removal
        let thr = rattler_threshold(frictional);
        self.contacts_nr.copy_from_slice(&self.contacts);
        self.sliding_nr.copy_from_slice(&self.sliding);
        self.rattler_passes = 0;
        loop {
            let mut changed = false;
            for k in 0..n {
                if st.body[k] == FREE && !self.rattler[k] && self.contacts_nr[k] < thr {
                    self.rattler[k] = true;
                    changed = true;
                }
            }
            self.rattler_passes += 1;
            if !changed {
                break;
            }
            self.contacts_nr.fill(0);
            self.sliding_nr.fill(0);
            for (k, (p, &state)) in nl.pairs.iter().zip(&nl.state).enumerate() {
                let (i, j) = (p.i as usize, p.j as usize);
                if state == OPEN || self.rattler[i] || self.rattler[j] {
                    continue;
                }
                self.contacts_nr[i] += 1;
                self.contacts_nr[j] += 1;
                if self.pair_sliding[k] {
                    self.sliding_nr[i] += 1;
                    self.sliding_nr[j] += 1;
                }
            }
        }
    }
}
