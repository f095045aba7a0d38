//! The fabric sums go into checkpoints (key `fabric`): a run stopped during
//! the measurement and resumed writes the same `fabric.csv`, byte for byte,
//! as an uninterrupted one; a checkpoint without them is refused.

use grains::checkpoint::{CHECKPOINT_FILE, Checkpoint};
use grains::sim::RunState;
use grains::{LoadedScenario, SimOptions, Simulation};
use std::path::{Path, PathBuf};

const SCENARIO: &str = r#"(
    grains: (count: 150), cell: (width: 10.0), contact: (stiffness: 2e3), walls: (speed: 1.0),
    run: (warmup_strain: 0.2, steady: None, strain: 0.5),
    observables: [TimeSeries(every: 10)],
    plugins: [(name: "fabric", params: (every: 5, bin_width: 1.0, blocks: 4, write_every: 7))],
)"#;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grains-fabric-ck-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn opts(d: &Path) -> SimOptions {
    SimOptions {
        threads: 1,
        out_dir: Some(d.to_path_buf()),
        registry: grains_fabric::registry(),
    }
}

#[test]
fn fabric_sums_round_trip_through_a_checkpoint() {
    let l = LoadedScenario::from_str(SCENARIO, "fabric.ron").unwrap();
    let da = dir("full");
    let mut full = Simulation::new(&l, &opts(&da)).unwrap();
    assert!(full.checkpoint_keys().iter().any(|k| k == "fabric"));
    full.run_to_end(Some(&da)).unwrap();
    let rs = full.world.resource::<RunState>().clone();
    let at = rs.prepare.as_ref().unwrap().steps + rs.warm_steps + rs.measure_steps / 2 + 3;
    drop(full); // writes fabric.csv

    let db = dir("stopped");
    let mut sim = Simulation::new(&l, &opts(&db)).unwrap();
    let m = sim.run_to_step(Some(&db), at).unwrap();
    assert_eq!(m.status, "interrupted");
    drop(sim);
    let path = db.join(CHECKPOINT_FILE);
    let ck = Checkpoint::read(&path).unwrap();
    let mut sim = Simulation::resume(&l, &path, &opts(&db)).unwrap();
    sim.run_to_end(Some(&db)).unwrap();
    drop(sim);
    let f = |d: &Path| std::fs::read_to_string(d.join("fabric.csv")).unwrap();
    let (a, b) = (f(&da), f(&db));
    assert!(a.lines().count() > 3, "fabric.csv too short:\n{a}");
    assert!(a == b, "fabric.csv differs after resume");

    let mut c = ck.clone();
    c.entries.remove("fabric");
    let e = Simulation::resume_from(&l, &c, &opts(&db)).err().unwrap();
    assert_eq!(e.exit_code(), 2);
    assert!(e.to_string().contains("fabric"), "{e}");
    for d in [da, db] {
        let _ = std::fs::remove_dir_all(d);
    }
}
