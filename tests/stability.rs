//! Energy budget and stability: the budget closes on a short shear-cell run,
//! the watchdog stops a run that goes unphysical (keeping its outputs), and a
//! grain thrown into the packing at a hundred times the wall speed does not
//! blow the run up.

use grains::{LoadedScenario, SimOptions, Simulation};
use std::sync::atomic::AtomicBool;

const CELL: &str = r#"(
    name: "energy_cell",
    seed: 4,
    grains: (count: 300),
    cell: (width: 15.0),
    walls: (speed: 1.0),
    run: (warmup_strain: 0.3, steady: None, strain: 0.5),
    forcing: [BufferLayers(amplitude: 0.2)],
    observables: [EnergyBudget(every: 200)],
)"#;

fn opts() -> SimOptions {
    SimOptions {
        threads: 1,
        ..Default::default()
    }
}

fn run(src: &str, out: Option<&std::path::Path>) -> (Simulation, grains::sim::Meta) {
    let l = LoadedScenario::from_str(src, "test").unwrap();
    let o = SimOptions {
        out_dir: out.map(|p| p.to_path_buf()),
        ..opts()
    };
    let mut sim = Simulation::new(&l, &o).unwrap();
    let meta = sim.run_to_end(out).unwrap();
    (sim, meta)
}

#[test]
fn energy_budget_closes_on_a_short_shear_run() {
    let (sim, meta) = run(CELL, None);
    assert_eq!(meta.status, "completed", "{:?}", meta.failure);
    let c = meta.energy_closure.expect("energy closure in meta");
    let eb = sim
        .world
        .resource::<grains::observe::energy::EnergyBudget>();
    let a = eb.at_shear_start.unwrap();
    let (w, r) = eb.now.window(&a);
    eprintln!(
        "W = {w:.4} (walls {:.4}, body {:.4}), residual {r:.3e}, closure {c:.3e}; D_n {:.4} D_slip {:.4}",
        eb.now.w_walls - a.w_walls,
        eb.now.w_body - a.w_body,
        eb.now.d_normal - a.d_normal,
        eb.now.d_slip - a.d_slip
    );
    assert!(
        w > 0.0,
        "the walls must do positive work on a sheared packing"
    );
    assert!(eb.now.d_slip - a.d_slip > 0.0, "frictional grains slide");
    assert!(c < 1e-3, "closure {c}");
}

#[test]
fn watchdog_stops_an_unstable_run_and_keeps_its_outputs() {
    // a step far above the stability limit, explicitly allowed
    let src = CELL.replace(
        "walls: (speed: 1.0),",
        "walls: (speed: 1.0), time: (dt_over_tc: 0.6, allow_unstable: true),",
    );
    let dir = std::env::temp_dir().join(format!("grains-watchdog-{}", std::process::id()));
    let (_sim, meta) = run(&src, Some(&dir));
    assert_eq!(meta.status, "failed");
    let d = meta.failure.expect("a diagnostic");
    assert!(
        d.limit == "overlap" || d.limit == "non_finite",
        "limit {}",
        d.limit
    );
    assert!(d.grain.is_some());
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("meta.json")).unwrap()).unwrap();
    assert_eq!(m["status"], "failed");
    assert!(m["failure"]["message"].as_str().unwrap().contains("step"));
    let e = grains::GrainsError::Halted {
        message: d.message.clone(),
    };
    assert_eq!(e.exit_code(), 3);
    let _ = std::fs::remove_dir_all(dir);
}

/// A grain thrown at a hundred times the typical grain speed (the RMS speed
/// of the sheared packing) is absorbed: no non-finite value, the overlap
/// stays under the analytic bound of an undamped head-on impact
/// v √(m/k_n), and the extra kinetic energy is dissipated.
#[test]
fn a_grain_thrown_at_a_hundred_times_the_typical_speed_is_absorbed() {
    // the kick is energy put in by hand, outside the budget: the closure limit
    // would (rightly) trip, so it is lifted here
    let src = CELL.replace(
        "observables:",
        "watchdog: (every: 1, max_energy_closure: 1e9), observables:",
    );
    let l = LoadedScenario::from_str(&src, "test").unwrap();
    let mut sim = Simulation::new(&l, &opts()).unwrap();
    let stop = AtomicBool::new(false);
    let prep = sim.prepare(&stop, &mut |_| {});
    assert!(prep.converged);
    sim.start_shear();
    sim.steps(5000);
    let (v_typ, m, kn) = {
        let st = sim.store();
        let (mut mv2, mut mt) = (0.0, 0.0);
        for k in 0..st.len() {
            if st.body[k] == grains::store::FREE {
                mv2 += st.mass[k] * st.vel[k].length_squared();
                mt += st.mass[k];
            }
        }
        let kn = sim.world.resource::<grains::contact::ContactParams>().kn;
        ((mv2 / mt).sqrt(), st.mass[st.slot_of[150] as usize], kn)
    };
    let v = 100.0 * v_typ;
    let bound = v * (m / kn).sqrt();
    sim.world
        .resource_mut::<grains::watchdog::Watchdog>()
        .max_overlap = bound;
    {
        let mut st = sim.world.resource_mut::<grains::GrainStore>();
        let k = st.slot_of[150] as usize;
        st.vel[k] = glam::DVec2::new(v, -v) / 2f64.sqrt();
    }
    let ke0 = {
        let (a, b) = sim.store().kinetic_energy();
        a + b
    };
    sim.steps(20000);
    assert!(
        sim.halted().is_none(),
        "v = {v:.2} (typical {v_typ:.3}), bound {bound:.4}: {:?}",
        sim.halted()
    );
    let (a, b) = sim.store().kinetic_energy();
    assert!(
        a + b < 0.5 * ke0,
        "the kick was not dissipated: {} vs {ke0}",
        a + b
    );
    assert!(sim.store().pos.iter().all(|p| p.is_finite()));
}
