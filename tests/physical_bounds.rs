//! The watchdog's physical bounds (`grains::watchdog::Bounds`): a state
//! with a kinetic energy, a gap or a packing fraction no cell could reach
//! stops the run (the watchdog trips: exit status 3, not `completed`),
//! while the valid runs of the rest of the suite never trip them.

use grains::watchdog::{Bounds, KINETIC_MARGIN};
use grains::{LoadedScenario, SimOptions, Simulation};

const SMALL: &str = r#"(
    name: "bounds",
    seed: 4,
    grains: (count: 200),
    cell: (width: 10.0),
    watchdog: (every: 1, max_overlap: 1e9),
    observables: [],
)"#;

fn sim() -> Simulation {
    let l = LoadedScenario::from_str(SMALL, "bounds.ron").expect("valid");
    let mut sim = Simulation::new(
        &l,
        &SimOptions {
            threads: 1,
            ..Default::default()
        },
    )
    .expect("builds");
    sim.steps(5);
    assert!(sim.halted().is_none(), "{:?}", sim.halted());
    sim
}

#[test]
fn the_bounds_follow_from_the_energy_scale() {
    let l = LoadedScenario::from_str(SMALL, "bounds.ron").unwrap();
    let b = Bounds::of(&l.scenario, &l.derived);
    // V = 0.5, P = ρ = 1, no body force: E* = m̄ (V² + 2P/ρ) = (π/4)(0.25 + 2)
    let m = std::f64::consts::PI / 4.0;
    assert!((b.energy_scale - m * 2.25).abs() < 1e-12, "{b:?}");
    assert_eq!(b.kinetic_per_grain, KINETIC_MARGIN * b.energy_scale);
    // no overlapping start: the preparation has the same bound
    assert_eq!(b.kinetic_per_grain_prepare, b.kinetic_per_grain);
    // the gap may not hold the grains at a packing fraction above 2
    let area = 200.0 * m * (1.0 + 0.2f64 * 0.2 / 3.0);
    assert!((b.gap_min - 0.5 * area / 10.0).abs() < 1e-9, "{b:?}");
    assert!(b.gap_max > 10.0 * area / 10.0, "{b:?}");
}

#[test]
fn a_grain_with_absurd_kinetic_energy_stops_the_run() {
    let mut sim = sim();
    {
        let mut st = sim.world.resource_mut::<grains::GrainStore>();
        let k = (0..st.len()).find(|&k| st.body[k] == 0).unwrap();
        // along x (periodic): the grain stays in the cell, nothing overlaps
        st.vel[k].x = 1e9;
    }
    sim.steps(3);
    let d = sim.halted().expect("the watchdog trips");
    assert_eq!(d.limit, "kinetic_energy", "{d:?}");
    assert!(d.value > d.threshold && d.threshold > 0.0, "{d:?}");
    assert!(d.message.contains("energy no cell could reach"), "{d:?}");
}

#[test]
fn a_gap_that_packs_the_grains_above_density_two_stops_the_run() {
    let mut sim = sim();
    let mut q = sim.world.query::<&mut grains::walls::WallBody>();
    let zb = q.iter(&sim.world).find(|w| w.bottom).map(|w| w.z).unwrap();
    for mut w in q.iter_mut(&mut sim.world) {
        if !w.bottom {
            w.z = zb + 1.0;
        }
    }
    sim.steps(1);
    let d = sim.halted().expect("the watchdog trips");
    assert_eq!(d.limit, "density", "{d:?}");
    assert!(d.value < d.threshold, "{d:?}");
}
