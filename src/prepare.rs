//! The seeded loose start: rough walls of glued grains and a jittered hexagonal
//! lattice of polydisperse disks between them, without overlaps; and the
//! state of the compression that follows it.

use crate::scenario::Scenario;
use crate::store::{BOTTOM, FREE, GrainInit, TOP};
use glam::DVec2;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;

/// The grains of a shear cell and the z of its two walls.
pub struct Packing {
    /// Every disk, wall grains included.
    pub grains: Vec<GrainInit>,
    /// z of the bottom and top wall centre lines.
    pub wall_z: [f64; 2],
}

/// Build the loose random start of a shear cell from the scenario's seed.
pub fn shear_cell(s: &Scenario) -> Packing {
    let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
    let g = &s.grains;
    let p = g.polydispersity;
    let diameter = |rng: &mut ChaCha8Rng| g.diameter * (1.0 - p + 2.0 * p * rng.random::<f64>());
    let mass = |d: f64| g.density * PI * d * d / 4.0;
    let width = s.cell.width;
    let d_max = g.diameter * (1.0 + p);

    let mut grains = Vec::new();
    // one wall row: diameters drawn until they span the width, then spaced to fit exactly
    let wall_row = |rng: &mut ChaCha8Rng, body: u8, z: f64, grains: &mut Vec<GrainInit>| {
        let mut ds = Vec::new();
        let mut sum = 0.0;
        while sum < width {
            let d = diameter(rng);
            sum += d;
            ds.push(d);
        }
        let scale = width / sum;
        let mut x = 0.0;
        for d in ds {
            grains.push(GrainInit {
                pos: DVec2::new((x + 0.5 * d) * scale, z),
                vel: DVec2::ZERO,
                omega: 0.0,
                radius: 0.5 * d,
                mass: mass(d),
                body,
            });
            x += d;
        }
    };
    let profiles = crate::wall_profile::WallProfiles::of(s);
    if s.walls.profile_of(true).is_grains() {
        wall_row(&mut rng, BOTTOM, 0.0, &mut grains);
    }

    // jittered hexagonal lattice: nearest-neighbour pitch a ≥ d_max, each
    // grain displaced inside a disc of radius (a − d)/2, so nothing overlaps
    let mean_d2 = g.diameter * g.diameter * (1.0 + p * p / 3.0);
    let a0 = (PI * mean_d2 / (2.0 * 3f64.sqrt() * s.cell.initial_packing_fraction)).sqrt();
    let ncol = ((width / a0).floor() as usize).max(1);
    let a = width / ncol as f64;
    let a = if a < d_max && !s.cell.allow_overlaps {
        width / ((width / d_max).floor().max(1.0))
    } else {
        a
    };
    let ncol = (width / a).round() as usize;
    let h = a * 3f64.sqrt() / 2.0;
    // the first row clears the bottom wall's surface (its grains' tops, or
    // the profile's highest point), the top wall clears the last row
    let z0 = profiles.surface(true, 0.5 * d_max) + 0.5 * a;
    let top_surface = profiles.surface(false, 0.5 * d_max);
    let site_pos = |site: usize| {
        let (r, c) = (site / ncol, site % ncol);
        let shift = if r % 2 == 1 { 0.5 * a } else { 0.0 };
        DVec2::new((c as f64 + 0.5) * a + shift, z0 + r as f64 * h)
    };
    let top_of = |nrow: usize| z0 + (nrow - 1) as f64 * h + 0.5 * a + top_surface;
    let mut nrow = g.count.div_ceil(ncol);
    let mut sites: Vec<usize> = if s.bodies.is_empty() {
        (0..nrow * ncol).collect()
    } else {
        // the lattice sites a body covers (a grain of the site reaches a/2
        // from it, a tenth of a diameter kept clear) are left empty, and
        // rows added until the grains fit
        loop {
            let placed = crate::bodies::placements(s, Some([0.0, top_of(nrow)]));
            let free: Vec<usize> = (0..nrow * ncol)
                .filter(|&k| {
                    !placed
                        .iter()
                        .any(|b| b.overlaps(site_pos(k), 0.5 * a + 0.1 * g.diameter, width))
                })
                .collect();
            if free.len() >= g.count {
                break free;
            }
            nrow += 1;
        }
    };
    // Fisher–Yates with the run's generator
    for k in (1..sites.len()).rev() {
        let j = rng.random_range(0..=k);
        sites.swap(k, j);
    }
    for &site in &sites[..g.count] {
        let (r, c) = (site / ncol, site % ncol);
        let d = diameter(&mut rng);
        let rad = 0.5 * (a - d).max(0.0) * rng.random::<f64>().sqrt();
        let ang = 2.0 * PI * rng.random::<f64>();
        let shift = if r % 2 == 1 { 0.5 * a } else { 0.0 };
        grains.push(GrainInit {
            pos: DVec2::new(
                (c as f64 + 0.5) * a + shift + rad * ang.cos(),
                z0 + r as f64 * h + rad * ang.sin(),
            ),
            vel: DVec2::ZERO,
            omega: 0.0,
            radius: 0.5 * d,
            mass: mass(d),
            body: FREE,
        });
    }
    let z_top = top_of(nrow);
    if s.walls.profile_of(false).is_grains() {
        wall_row(&mut rng, TOP, z_top, &mut grains);
    }
    Packing {
        grains,
        wall_z: [0.0, z_top],
    }
}

/// Result of the compression phase.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct PrepareReport {
    /// Steps taken.
    pub steps: u64,
    /// Whether the gap became steady before `max_prepare_time`.
    pub converged: bool,
    /// The gap at the end.
    pub gap: f64,
    /// Mean wall stress over the last time unit.
    pub sigma_mean: f64,
}

/// Progress of the compression, kept across calls (and checkpoints).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PrepState {
    /// Steps taken.
    pub done: u64,
    /// Steps taken in the current chunk (one time unit).
    pub chunk_done: u64,
    /// Length of the current chunk.
    pub chunk_len: u64,
    /// The gap at the end of the previous chunk (NaN before the first).
    pub last_gap: f64,
    /// Whether the top wall is still a piston.
    pub piston: bool,
    /// Whether the gap became steady.
    pub converged: bool,
    /// The gap at the end of the last chunk.
    pub gap: f64,
    /// The mean wall stress over the last chunk.
    pub sigma_mean: f64,
    /// Whether the compression is over (converged or out of steps).
    pub finished: bool,
}

impl Default for PrepState {
    fn default() -> Self {
        Self {
            done: 0,
            chunk_done: 0,
            chunk_len: 0,
            last_gap: f64::NAN,
            piston: true,
            converged: false,
            gap: 0.0,
            sigma_mean: 0.0,
            finished: false,
        }
    }
}

impl PrepState {
    /// The report of the compression so far.
    pub fn report(&self) -> PrepareReport {
        PrepareReport {
            steps: self.done,
            converged: self.converged,
            gap: self.gap,
            sigma_mean: self.sigma_mean,
        }
    }
}
