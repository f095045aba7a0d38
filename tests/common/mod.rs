//! Helpers shared by the integration tests.
#![allow(dead_code)]

use glam::DVec2;
use grains::store::{FREE, GrainInit};
use grains::{LoadedScenario, SimOptions, Simulation};
use std::f64::consts::PI;

/// A scenario without observables or forcing, for two-body and box tests.
pub fn box_scenario(extra_contact: &str, time: &str) -> LoadedScenario {
    let src = format!(
        "(cell: (width: 40.0), contact: ({extra_contact}), time: ({time}), observables: [])"
    );
    LoadedScenario::from_str(&src, "test").expect("valid test scenario")
}

/// A free disk of density 1.
pub fn disk(pos: DVec2, vel: DVec2, d: f64) -> GrainInit {
    GrainInit {
        pos,
        vel,
        omega: 0.0,
        radius: 0.5 * d,
        mass: PI * d * d / 4.0,
        body: FREE,
    }
}

/// A one-thread simulation of the given grains.
pub fn sim_of(l: &LoadedScenario, g: &[GrainInit]) -> Simulation {
    Simulation::with_grains(
        l,
        g,
        &SimOptions {
            threads: 1,
            ..Default::default()
        },
    )
    .expect("simulation builds")
}

/// Slot of stable id `id`.
pub fn slot(sim: &Simulation, id: usize) -> usize {
    sim.store().slot_of[id] as usize
}
