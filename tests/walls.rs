//! The paper's cell holds P_w on both walls: with the buffer layers the
//! packing must stay in contact with both (the supplement: "their position
//! is controlled to ensure a constant normal stress P_w at the walls"), and
//! the warm-up ends when the flow is steady, or the run says it is not.
//!
//! With the bottom wall fixed (`walls.servo: Top`, grains before the fix),
//! the default cell's bottom wall carried no load on 100 % of the warm-up
//! samples and 31 % of the measured ones (issue "Physics", measured on the
//! default run); the criteria below are the issue's: each wall unloaded on
//! fewer than 1 % of the steps after warm-up, ⟨σ_bottom⟩ = ⟨σ_top⟩ within 3 %.

use grains::scenario::{Scenario, ron_options};
use grains::{LoadedScenario, SimOptions, Simulation};
use std::path::PathBuf;

fn scenario(file: &str) -> Scenario {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(file);
    LoadedScenario::from_file(&p).unwrap().scenario
}

fn load(s: &Scenario) -> LoadedScenario {
    let text = ron_options()
        .to_string_pretty(s, ron::ser::PrettyConfig::default())
        .unwrap();
    LoadedScenario::from_str(&text, &format!("{}.ron", s.name)).unwrap()
}

/// A one-thread simulation of a scenario.
fn sim(s: &Scenario) -> Simulation {
    let opts = SimOptions {
        threads: 1,
        ..Default::default()
    };
    Simulation::new(&load(s), &opts).unwrap()
}

fn run(s: &Scenario) -> grains::sim::Meta {
    sim(s).run_to_end(None).unwrap()
}

/// Both walls loaded and equally loaded while measuring.
fn assert_both_walls_hold(m: &grains::sim::Meta, what: &str) {
    let w = m.walls.expect("wall statistics").measure.expect("measured");
    eprintln!(
        "{what}: sigma bottom {:.4} top {:.4}, unloaded {:.4} / {:.4}, tau {:.4} / {:.4}",
        w.bottom.sigma_mean,
        w.top.sigma_mean,
        w.bottom.unloaded_fraction,
        w.top.unloaded_fraction,
        w.bottom.tau_mean,
        w.top.tau_mean
    );
    for (name, l) in [("bottom", w.bottom), ("top", w.top)] {
        assert!(l.samples > 1000, "{what}: {name} sampled {}", l.samples);
        assert!(
            l.unloaded_fraction < 0.01,
            "{what}: the {name} wall carried no load on {:.1} % of the steps",
            100.0 * l.unloaded_fraction
        );
    }
    let mean = 0.5 * (w.bottom.sigma_mean + w.top.sigma_mean);
    assert!(
        (w.bottom.sigma_mean - w.top.sigma_mean).abs() < 0.03 * mean,
        "{what}: sigma bottom {} against top {}",
        w.bottom.sigma_mean,
        w.top.sigma_mean
    );
}

#[test]
fn default_cell_keeps_both_walls_loaded() {
    // the built-in default (600 grains) and the paper-size cell it reduces
    // (2000 grains; the default until 2026-12-22), buffers f̂_z = 0.25, on
    // a fixed, shortened protocol: the packing left the fixed bottom wall
    // right after compression, so the first strain units are where it failed.
    // The stresses are compared over a measured span long enough for the
    // packing's collective motion to average out: over 0.3 strain units the
    // 600-grain cell's walls differed by 4.2 % (seed 1, 2026-12-22, the
    // scalar-spring kernel; τ 0.32 against 0.46, still accelerating), over
    // 1.0 by 0.2–0.8 % (seeds 1–3)
    for (file, strain) in [("default.ron", 1.0), ("paper_cell.ron", 0.3)] {
        let mut s = scenario(file);
        s.run.steady = None;
        s.run.warmup_strain = 0.2;
        s.run.strain = strain;
        s.observables.clear();
        let m = run(&s);
        assert_eq!(m.status, "completed", "{file}");
        let w = m.walls.unwrap().warmup.unwrap();
        assert!(
            w.bottom.unloaded_fraction < 0.01,
            "{file} warm-up: bottom unloaded {}",
            w.bottom.unloaded_fraction
        );
        assert_both_walls_hold(&m, file);
    }
}

/// A figure cell at the size of its `--quick` plan (the cells the figure
/// tests run), measured after a fixed warm-up.
fn quick_cell(file: &str, count: usize, width: f64) -> Scenario {
    let mut s = scenario(file);
    s.grains.count = count;
    s.cell.width = width;
    s.run.steady = None;
    s.run.warmup_strain = 1.0;
    s.run.strain = 2.0;
    s.observables.clear();
    s
}

#[test]
fn fig1_cell_keeps_both_walls_loaded() {
    let m = run(&quick_cell("fig1d_dz_frictional_a.ron", 260, 12.0));
    assert_both_walls_hold(&m, "fig1d");
}

#[test]
fn fig2_cell_keeps_both_walls_loaded() {
    let mut s = quick_cell("fig2_micro_rheometer.ron", 300, 12.0);
    for f in &mut s.forcing {
        if let grains::scenario::Forcing::MicroRheometer { half_height, .. } = f {
            *half_height = 2.0;
        }
    }
    let m = run(&s);
    assert_both_walls_hold(&m, "fig2");
}

/// A small sheared cell for the stationarity test.
fn small() -> Scenario {
    let mut s = scenario("fig1d_dz_frictional_a.ron");
    s.name = "steady_small".into();
    s.grains.count = 200;
    s.cell.width = 10.0;
    s.walls.speed = 1.0;
    s.run.warmup_strain = 0.5;
    s.run.strain = 1.0;
    s.observables.clear();
    s
}

#[test]
fn warmup_ends_when_the_flow_is_steady() {
    let mut s = small();
    // the former default dt (t_c/50): at the default 0.03 t_osc (since
    // 2026-12-18) this seed's 200-grain cell got no steady verdict within
    // 10 strain units (ke_trans, γ̇ of the centre and u_x of the lowest
    // quarter still drifting at the cap). A survey of 18 seeds at each dt
    // (docs/reproduction.md) found 2 of 18 without a verdict at both dts
    // and overlapping verdict strains: a realisation in the long tail, not
    // a dt effect. This test is about the detector, so it keeps the
    // trajectory it was written for
    s.time.dt_over_tc = Some(0.02);
    s.time.dt_over_tosc = None;
    let st = s.run.steady.as_mut().unwrap();
    st.window_strain = 0.5;
    st.max_warmup_strain = 10.0;
    let mut sim = sim(&s);
    let m = sim.run_to_end(None).unwrap();
    let v = m.steady.expect("a verdict");
    eprintln!(
        "steady at strain {:.3} after {} windows",
        v.strain, v.windows
    );
    assert!(v.steady, "{v:?}");
    // at least the minimum warm-up and two windows, before the cap; the
    // windows are planned in steps at the gap when shearing starts, so a
    // gap that dilates by a few % shortens them in strain by as much
    assert!(
        v.strain >= 0.95 * (0.5 + 2.0 * 0.5) && v.strain < 10.0,
        "{}",
        v.strain
    );
    for t in &v.last {
        assert!(t.stationary && t.from_strain < v.strain, "{t:?}");
    }
    // the measurement starts on the verdict's step and runs its planned length
    let measured = m.steps - v.step;
    let planned = sim.world.resource::<grains::sim::RunState>().measure_steps;
    assert!(
        measured == planned,
        "measured {measured} steps after the verdict, planned {planned}"
    );
}

#[test]
fn a_run_that_never_settles_says_so() {
    // a cap too short for a decision to see a steady series (the loose
    // packing still dilating over the first windows): the run goes to the
    // cap, measures anyway and reports that it is not steady
    let mut s = small();
    s.run.warmup_strain = 0.0;
    let st = s.run.steady.as_mut().unwrap();
    st.window_strain = 0.5;
    st.max_warmup_strain = 1.0;
    let m = run(&s);
    assert_eq!(m.status, "completed");
    let v = m.steady.expect("a verdict");
    assert!(!v.steady, "{v:?}");
    // the cap is planned in steps at the gap when shearing starts: the
    // strain it reaches is off by the gap's change since (a few %)
    assert!((v.strain - 1.0).abs() < 0.05, "the cap: {}", v.strain);
    assert!(v.windows >= 2 && !v.last.is_empty(), "{v:?}");
    assert!(
        m.strain > v.strain + 0.9,
        "measured after the cap: {}",
        m.strain
    );
}

#[test]
fn the_bottom_wall_can_still_be_fixed() {
    // `servo: Top` keeps the old cell: the bottom wall never moves
    let mut s = small();
    s.walls.servo = grains::scenario::ServoWalls::Top;
    s.run.steady = None;
    let mut sim = sim(&s);
    let z0 = sim.walls().unwrap().0.z;
    sim.run_to_end(None).unwrap();
    let (b, t) = sim.walls().unwrap();
    assert_eq!(b.z, z0);
    assert!(t.z > b.z);
}
