//! The plugin's state (the base pressure P_0) goes into checkpoints: a run
//! stopped while shearing and resumed ends bit-identical to an
//! uninterrupted one, and a checkpoint without that state is refused.

use grains::checkpoint::{CHECKPOINT_FILE, Checkpoint};
use grains::sim::RunState;
use grains::{LoadedScenario, SimOptions, Simulation};
use grains_pressure_oscillation::BASE_PRESSURE_KEY;
use std::path::{Path, PathBuf};

const SCENARIO: &str = r#"(
    grains: (count: 150), cell: (width: 10.0), contact: (stiffness: 2e3), walls: (speed: 1.0),
    run: (warmup_strain: 0.3, steady: None, strain: 0.5),
    observables: [TimeSeries(every: 10)],
    plugins: [(name: "pressure_oscillation", params: (amplitude: 0.5, period: 2.0))],
)"#;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grains-po-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn opts(d: &Path) -> SimOptions {
    SimOptions {
        threads: 1,
        out_dir: Some(d.to_path_buf()),
        registry: grains_pressure_oscillation::registry(),
    }
}

fn pos_bits(s: &Simulation) -> Vec<(u64, u64)> {
    s.store()
        .pos
        .iter()
        .map(|p| (p.x.to_bits(), p.y.to_bits()))
        .collect()
}

#[test]
fn base_pressure_round_trips_through_a_checkpoint() {
    let l = LoadedScenario::from_str(SCENARIO, "po.ron").unwrap();
    let da = dir("full");
    let mut full = Simulation::new(&l, &opts(&da)).unwrap();
    assert!(
        full.checkpoint_keys()
            .iter()
            .any(|k| k == BASE_PRESSURE_KEY)
    );
    full.run_to_end(Some(&da)).unwrap();
    let rs = full.world.resource::<RunState>().clone();
    let prep = rs.prepare.as_ref().unwrap().steps;
    // stop half way through the measurement, long after P_0 was read
    let at = prep + rs.warm_steps + rs.measure_steps / 2;

    let db = dir("stopped");
    let mut sim = Simulation::new(&l, &opts(&db)).unwrap();
    let m = sim.run_to_step(Some(&db), at).unwrap();
    assert_eq!(m.status, "interrupted");
    drop(sim);
    let path = db.join(CHECKPOINT_FILE);
    let ck = Checkpoint::read(&path).unwrap();
    assert!(ck.entries.contains_key(BASE_PRESSURE_KEY));

    let mut sim = Simulation::resume(&l, &path, &opts(&db)).unwrap();
    sim.run_to_end(Some(&db)).unwrap();
    let (a, b) = (pos_bits(&full), pos_bits(&sim));
    let differ = a.iter().zip(&b).filter(|(x, y)| x != y).count();
    assert_eq!(
        differ,
        0,
        "positions differ at {differ} of {} slots",
        a.len()
    );
    let ts = |d: &Path| std::fs::read(d.join("timeseries.csv")).unwrap();
    assert!(ts(&da) == ts(&db), "timeseries.csv differs");

    // without the plugin's state the checkpoint is refused, not resumed wrong
    let mut c = ck.clone();
    c.entries.remove(BASE_PRESSURE_KEY);
    let e = Simulation::resume_from(&l, &c, &opts(&db)).err().unwrap();
    assert_eq!(e.exit_code(), 2);
    assert!(e.to_string().contains(BASE_PRESSURE_KEY), "{e}");
    for d in [da, db] {
        let _ = std::fs::remove_dir_all(d);
    }
}
