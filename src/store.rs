//! The grain store: contiguous per-grain arrays that the hot loops read,
//! owned by one resource and kept in step with the grain entities through a
//! stable id per grain.

use bevy_ecs::prelude::*;
use glam::DVec2;

/// A grain that moves freely.
pub const FREE: u8 = 0;
/// A grain glued to the bottom wall.
pub const BOTTOM: u8 = 1;
/// A grain glued to the top wall.
pub const TOP: u8 = 2;

/// Initial state of one grain, for building a store.
#[derive(Debug, Clone, Copy)]
pub struct GrainInit {
    /// Centre (x, z).
    pub pos: DVec2,
    /// Velocity.
    pub vel: DVec2,
    /// Angular velocity.
    pub omega: f64,
    /// Radius.
    pub radius: f64,
    /// Mass.
    pub mass: f64,
    /// `FREE`, `BOTTOM` or `TOP`.
    pub body: u8,
}

/// Structure-of-arrays state of every disk, mobile and glued. Slots are
/// re-ordered spatially at neighbour-list rebuilds; `id[slot]` and
/// `slot_of[id]` map between slots and the stable ids that grain entities carry.
#[derive(Resource, Default, Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct GrainStore {
    /// Period along x.
    pub width: f64,
    /// Centres, x wrapped into [0, width).
    pub pos: Vec<DVec2>,
    /// Velocities at the current integer time (after the closing half kick).
    pub vel: Vec<DVec2>,
    /// Velocities predicted for the force evaluation, v(t+dt/2) + a(t) dt/2.
    pub vel_pred: Vec<DVec2>,
    /// Forces of the current step.
    pub force: Vec<DVec2>,
    /// Angular velocity.
    pub omega: Vec<f64>,
    /// Predicted angular velocity for the force evaluation.
    pub omega_pred: Vec<f64>,
    /// Torques of the current step.
    pub torque: Vec<f64>,
    /// Radius.
    pub radius: Vec<f64>,
    /// Mass.
    pub mass: Vec<f64>,
    /// 1/m (0 for glued grains, which move with their wall).
    pub inv_mass: Vec<f64>,
    /// 1/I with I = m r²/2 (0 for glued grains).
    pub inv_inertia: Vec<f64>,
    /// `FREE`, `BOTTOM` or `TOP`.
    pub body: Vec<u8>,
    /// Position of each glued grain relative to its wall's origin, aligned
    /// with `wall_slots` (bottom, top).
    pub wall_rel: [Vec<DVec2>; 2],
    /// Stable id of the grain in each slot.
    pub id: Vec<u32>,
    /// Slot of each stable id.
    pub slot_of: Vec<u32>,
    /// Slots of the bottom (index 0) and top (index 1) wall grains.
    pub wall_slots: [Vec<u32>; 2],
    /// Number of free grains.
    pub n_free: usize,
    /// Positions at the last neighbour-list build (set by the list).
    pub x_ref: Vec<DVec2>,
    /// Largest squared displacement from `x_ref` over all grains, measured
    /// by the drift as it moves them; `None` once the broad phase has read
    /// it (the broad phase then scans the positions itself).
    pub max_disp2: Option<f64>,
}

impl GrainStore {
    /// Build a store from initial states; ids follow the order given.
    pub fn new(width: f64, grains: &[GrainInit], wall_z: [f64; 2]) -> Self {
        let mut s = GrainStore {
            width,
            ..Default::default()
        };
        for (k, g) in grains.iter().enumerate() {
            let free = g.body == FREE;
            s.pos.push(DVec2::new(g.pos.x.rem_euclid(width), g.pos.y));
            s.vel.push(g.vel);
            s.vel_pred.push(g.vel);
            s.force.push(DVec2::ZERO);
            s.omega.push(g.omega);
            s.omega_pred.push(g.omega);
            s.torque.push(0.0);
            s.radius.push(g.radius);
            s.mass.push(g.mass);
            s.inv_mass.push(if free { 1.0 / g.mass } else { 0.0 });
            s.inv_inertia.push(if free {
                2.0 / (g.mass * g.radius * g.radius)
            } else {
                0.0
            });
            s.body.push(g.body);
            match g.body {
                BOTTOM => s.wall_rel[0].push(g.pos - DVec2::new(0.0, wall_z[0])),
                TOP => s.wall_rel[1].push(g.pos - DVec2::new(0.0, wall_z[1])),
                _ => {}
            }
            s.id.push(k as u32);
            s.slot_of.push(k as u32);
            if free {
                s.n_free += 1;
            }
        }
        s.rebuild_wall_slots();
        s
    }

    /// Number of disks (free and glued).
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    /// True when there is no disk.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// Minimum-image separation `b − a` along x. Separations of wrapped
    /// positions (|d.x| < width) take one compare and at most one shift; the
    /// general case falls back to `round` (a libm call without SSE4.1).
    #[inline(always)]
    pub fn min_image(&self, mut d: DVec2) -> DVec2 {
        let w = self.width;
        let h = 0.5 * w;
        if d.x > h {
            d.x -= w;
        } else if d.x < -h {
            d.x += w;
        } else {
            return d;
        }
        if d.x.abs() > h {
            d.x -= w * (d.x / w).round();
        }
        d
    }

    fn rebuild_wall_slots(&mut self) {
        for w in &mut self.wall_slots {
            w.clear();
        }
        for (k, &b) in self.body.iter().enumerate() {
            if b == BOTTOM {
                self.wall_slots[0].push(k as u32);
            } else if b == TOP {
                self.wall_slots[1].push(k as u32);
            }
        }
    }

    /// Re-order every array so that new slot `k` holds old slot `perm[k]`.
    pub fn permute(&mut self, perm: &[u32]) {
        fn apply<T: Copy>(v: &mut Vec<T>, perm: &[u32]) {
            let new: Vec<T> = perm.iter().map(|&p| v[p as usize]).collect();
            *v = new;
        }
        apply(&mut self.pos, perm);
        apply(&mut self.vel, perm);
        apply(&mut self.vel_pred, perm);
        apply(&mut self.force, perm);
        apply(&mut self.omega, perm);
        apply(&mut self.omega_pred, perm);
        apply(&mut self.torque, perm);
        apply(&mut self.radius, perm);
        apply(&mut self.mass, perm);
        apply(&mut self.inv_mass, perm);
        apply(&mut self.inv_inertia, perm);
        apply(&mut self.body, perm);
        apply(&mut self.id, perm);
        // positions of the last list build are stale in the new order (the
        // list sets them again after its re-sort)
        self.x_ref.clear();
        self.max_disp2 = None;
        for (slot, &id) in self.id.iter().enumerate() {
            self.slot_of[id as usize] = slot as u32;
        }
        // the wall grains in their new slot order, with their offsets (the
        // old lists are sorted by slot, so an old slot is found by bisection)
        let old_slots = std::mem::take(&mut self.wall_slots);
        let old_rel = std::mem::take(&mut self.wall_rel);
        for (new, &old) in perm.iter().enumerate() {
            let side = match self.body[new] {
                BOTTOM => 0,
                TOP => 1,
                _ => continue,
            };
            let q = old_slots[side]
                .binary_search(&old)
                .expect("wall grain listed");
            self.wall_slots[side].push(new as u32);
            self.wall_rel[side].push(old_rel[side][q]);
        }
    }

    /// Translational plus rotational kinetic energy of the free grains.
    pub fn kinetic_energy(&self) -> (f64, f64) {
        let mut et = 0.0;
        let mut er = 0.0;
        for k in 0..self.len() {
            if self.body[k] == FREE {
                et += 0.5 * self.mass[k] * self.vel[k].length_squared();
                er += 0.25
                    * self.mass[k]
                    * self.radius[k]
                    * self.radius[k]
                    * self.omega[k]
                    * self.omega[k];
            }
        }
        (et, er)
    }

    /// Total momentum of the free grains.
    pub fn momentum(&self) -> DVec2 {
        (0..self.len())
            .filter(|&k| self.body[k] == FREE)
            .map(|k| self.mass[k] * self.vel[k])
            .sum()
    }
}

/// Marker on wall entities' grains and walls, for queries that need structure.
#[derive(Component, Debug, Clone, Copy)]
pub struct Grain {
    /// Stable id (index into `GrainStore::slot_of`).
    pub id: u32,
}

/// Marks a grain glued to a wall.
#[derive(Component, Debug, Clone, Copy)]
pub struct Glued {
    /// The wall entity it belongs to.
    pub wall: Entity,
}

#[cfg(test)]
mod tests {
    use super::GrainStore;
    use glam::DVec2;

    /// The branch form of the minimum image agrees with the `round` form
    /// everywhere but at exact half-period ties, for any separation.
    #[test]
    fn min_image_matches_round() {
        let st = GrainStore {
            width: 40.0,
            ..Default::default()
        };
        for k in -4000..=4000 {
            let x = k as f64 * 0.0371 + 1e-7;
            let d = st.min_image(DVec2::new(x, 1.5));
            let r = x - 40.0 * (x / 40.0).round();
            assert!(d.x.abs() <= 20.0, "{x} -> {}", d.x);
            assert!((d.x - r).abs() < 1e-12, "{x}: {} vs {r}", d.x);
            assert_eq!(d.y, 1.5);
        }
    }
}
