//! The packing cache (`grains::cache`): a run that takes its compressed
//! packing from the cache writes the same bytes as one that compressed it
//! (`--no-cache`), on any thread count and for a scenario that differs only
//! in a shear-stage field; damaged entries are misses; sweeps and the
//! binary share packings. Every test uses its own temporary cache folder,
//! never the user's.

use grains::cache::{self, PackingInfo};
use grains::sweep::{self, RunOptions};
use grains::{LoadedScenario, SimOptions, Simulation};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A small frictional cell with buffer forces, a pressure step, the
/// stationarity test and every observable (snapshots in a sub-folder
/// included), so that the compression's rows in the appended files and
/// every registered state matter.
const SCENARIO: &str = r#"(
    name: "cache_small",
    seed: 5,
    grains: (count: 120),
    cell: (width: 10.0), contact: (stiffness: 2e3),
    walls: (speed: 1.0, pressure_steps: [(at_strain: 0.2, pressure: 1.2)]),
    run: (warmup_strain: 0.3, steady: (window_strain: 0.15, max_warmup_strain: 3.0), strain: 0.4, checkpoint_every: 7000),
    forcing: [BufferLayers(amplitude: 0.3, thickness: 3.0, sigma: 1.0)],
    observables: [
        TimeSeries(every: 50),
        Profiles(every: 20, bin_width: 1.0),
        EnergyBudget(every: 100),
        Rheology(every: 10, mu_c: Some(0.3), write_every: 50),
        ShearRateField(every: 20, bulk_margin: 2.0, write_every: 30),
        Snapshots(every: 1500, formats: [Vtk]),
    ],
)"#;

fn loaded(text: &str) -> LoadedScenario {
    LoadedScenario::from_str(text, "cache_small.ron").unwrap()
}

fn fresh_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grains-cache-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Run a scenario into `dir`, with the packing cache in `cache` (or none),
/// on `threads` threads; returns the simulation and its packing report.
fn run(text: &str, dir: &Path, cache: Option<&Path>, threads: usize) -> (Simulation, PackingInfo) {
    let l = loaded(text);
    let mut sim = Simulation::new(
        &l,
        &SimOptions {
            threads,
            out_dir: Some(dir.to_path_buf()),
            ..Default::default()
        },
    )
    .unwrap();
    sim.use_packing_cache(cache.map(Path::to_path_buf));
    let m = sim.run_to_end(Some(dir)).unwrap();
    assert_eq!(m.status, "completed");
    (sim, m.packing.expect("a shear cell reports its packing"))
}

/// Every file of a run folder, sub-folders included, but the checkpoint
/// and `meta.json`.
fn outputs(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    fn walk(root: &Path, d: &Path, m: &mut BTreeMap<String, Vec<u8>>) {
        for e in std::fs::read_dir(d).unwrap() {
            let p = e.unwrap().path();
            let rel = p.strip_prefix(root).unwrap().to_string_lossy().to_string();
            if p.is_dir() {
                walk(root, &p, m);
            } else if rel != "checkpoint.bin" && rel != "meta.json" {
                m.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    let mut m = BTreeMap::new();
    walk(dir, dir, &mut m);
    m
}

/// `meta.json` without timings, the checkpoint, the thread count, the
/// session count and the packing report.
fn meta_core(dir: &Path) -> serde_json::Value {
    let s = std::fs::read_to_string(dir.join("meta.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&s).unwrap();
    let o = v.as_object_mut().unwrap();
    for k in [
        "wall_seconds",
        "particle_steps_per_second",
        "last_checkpoint",
        "packing",
        "threads",
        "sessions",
    ] {
        o.remove(k);
    }
    v
}

fn assert_same_outputs(a: &Path, b: &Path) {
    let (oa, ob) = (outputs(a), outputs(b));
    assert_eq!(
        oa.keys().collect::<Vec<_>>(),
        ob.keys().collect::<Vec<_>>(),
        "the two runs wrote different files"
    );
    assert!(oa.contains_key("timeseries.csv") && oa.keys().any(|k| k.contains('/')));
    for (name, bytes) in &oa {
        assert!(bytes == &ob[name], "{name} differs");
    }
    assert_eq!(meta_core(a), meta_core(b));
}

/// Every registered state but the run's bookkeeping, byte for byte.
fn assert_same_state(a: &mut Simulation, b: &mut Simulation) {
    let (ca, cb) = (a.checkpoint().unwrap(), b.checkpoint().unwrap());
    assert_eq!(
        ca.entries.keys().collect::<Vec<_>>(),
        cb.entries.keys().collect::<Vec<_>>()
    );
    for (k, v) in &ca.entries {
        if k != "run" {
            assert!(v == &cb.entries[k], "state `{k}` differs");
        }
    }
}

#[test]
fn a_cached_packing_gives_the_same_run_as_compressing() {
    let cache = fresh_dir("store");
    let (da, db, dc, dd) = (
        fresh_dir("nocache"),
        fresh_dir("stores"),
        fresh_dir("hit"),
        fresh_dir("hit2threads"),
    );
    let (mut a, pa) = run(SCENARIO, &da, None, 1);
    assert_eq!(
        (pa.source.as_str(), pa.cache.as_str()),
        ("compressed", "off")
    );
    assert!(pa.prepare_steps > 0);
    let (mut b, pb) = run(SCENARIO, &db, Some(&cache), 1);
    assert_eq!(
        (pb.source.as_str(), pb.cache.as_str()),
        ("compressed", "stored")
    );
    assert_eq!(pb.key, pa.key);
    let entry = cache.join(format!("{}.pack", pb.key));
    assert!(entry.is_file());
    let (mut c, pc) = run(SCENARIO, &dc, Some(&cache), 1);
    assert_eq!((pc.source.as_str(), pc.cache.as_str()), ("cache", "hit"));
    assert_eq!(pc.prepare_steps, pa.prepare_steps);
    // a hit does not count the cached compression in its speed
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dc.join("meta.json")).unwrap()).unwrap();
    assert_eq!(meta["packing"]["source"], "cache");
    assert_eq!(meta["packing"]["key"], pa.key.as_str());
    for d in [&db, &dc] {
        assert_same_outputs(&da, d);
    }
    assert_same_state(&mut a, &mut b);
    assert_same_state(&mut a, &mut c);
    // on two threads, from the packing stored by a one-thread run
    let (mut d, pd) = run(SCENARIO, &dd, Some(&cache), 2);
    assert_eq!(pd.source, "cache");
    assert_same_outputs(&da, &dd);
    assert_same_state(&mut a, &mut d);
    // a run that took its packing from the cache, stopped in its warm-up
    // and resumed from its checkpoint, ends as the uninterrupted one
    let df = fresh_dir("hit_resumed");
    let l = loaded(SCENARIO);
    let o = SimOptions {
        threads: 1,
        out_dir: Some(df.clone()),
        ..Default::default()
    };
    let mut s = Simulation::new(&l, &o).unwrap();
    s.use_packing_cache(Some(cache.clone()));
    let m = s.run_to_step(Some(&df), pa.prepare_steps + 5003).unwrap();
    assert_eq!(m.status, "interrupted");
    assert_eq!(m.packing.unwrap().source, "cache");
    drop(s);
    let mut r = Simulation::resume(&l, &df.join("checkpoint.bin"), &o).unwrap();
    let m = r.run_to_end(Some(&df)).unwrap();
    assert_eq!((m.status.as_str(), m.sessions), ("completed", 2));
    assert_eq!(m.packing.unwrap().source, "cache");
    assert_same_outputs(&da, &df);
    assert_same_state(&mut a, &mut r);
    let _ = std::fs::remove_dir_all(df);
    // the control: a packing that is not the same changes the outputs
    let other = SCENARIO.replace("seed: 5", "seed: 6");
    let de = fresh_dir("otherseed");
    let (_, pe) = run(&other, &de, Some(&cache), 1);
    assert_ne!(pe.key, pa.key);
    assert_eq!(pe.source, "compressed");
    assert!(outputs(&de)["timeseries.csv"] != outputs(&da)["timeseries.csv"]);
    for p in [cache, da, db, dc, dd, de] {
        let _ = std::fs::remove_dir_all(p);
    }
}

/// Two scenarios that differ only in the wall speed, the measured strain
/// and the pressure steps share the packing, and the one that takes it
/// from the other's entry runs exactly as it would compressing its own.
#[test]
fn shear_stage_fields_share_the_packing() {
    let cache = fresh_dir("share");
    let other = SCENARIO
        .replace("speed: 1.0", "speed: 0.7")
        .replace("strain: 0.4", "strain: 0.5")
        .replace(
            "at_strain: 0.2, pressure: 1.2",
            "at_strain: 0.1, pressure: 1.1",
        );
    assert_eq!(
        cache::key(&loaded(SCENARIO)).unwrap(),
        cache::key(&loaded(&other)).unwrap()
    );
    for (name, changed) in [
        ("seed", SCENARIO.replace("seed: 5", "seed: 9")),
        (
            "pressure",
            SCENARIO.replace("speed: 1.0,", "speed: 1.0, pressure: 1.5,"),
        ),
    ] {
        assert_ne!(
            cache::key(&loaded(SCENARIO)).unwrap().hex,
            cache::key(&loaded(&changed)).unwrap().hex,
            "{name}"
        );
    }
    let (d1, d2, d3) = (fresh_dir("first"), fresh_dir("second"), fresh_dir("own"));
    let (_, p1) = run(SCENARIO, &d1, Some(&cache), 1);
    assert_eq!(p1.cache, "stored");
    let (mut s2, p2) = run(&other, &d2, Some(&cache), 1);
    assert_eq!(
        (p2.source.as_str(), p2.key.as_str()),
        ("cache", p1.key.as_str())
    );
    let (mut s3, p3) = run(&other, &d3, None, 1);
    assert_eq!(p3.source, "compressed");
    assert_same_outputs(&d3, &d2);
    assert_same_state(&mut s3, &mut s2);
    for p in [cache, d1, d2, d3] {
        let _ = std::fs::remove_dir_all(p);
    }
}

/// A truncated, a corrupted and a foreign entry are misses: the run
/// compresses (the same outputs) and stores a whole entry again.
#[test]
fn a_damaged_entry_is_a_miss() {
    let cache = fresh_dir("damaged");
    let d0 = fresh_dir("d0");
    let (_, p0) = run(SCENARIO, &d0, Some(&cache), 1);
    let entry = cache.join(format!("{}.pack", p0.key));
    let whole = std::fs::read(&entry).unwrap();
    let mut flipped = whole.clone();
    let k = whole.len() / 2;
    flipped[k] ^= 0x10;
    let damaged: [(&str, Vec<u8>); 4] = [
        ("truncated", whole[..whole.len() / 2].to_vec()),
        ("empty", Vec::new()),
        ("flipped", flipped),
        ("foreign", b"not a packing at all".to_vec()),
    ];
    for (what, bytes) in damaged {
        std::fs::write(&entry, &bytes).unwrap();
        let d = fresh_dir(what);
        let (_, p) = run(SCENARIO, &d, Some(&cache), 1);
        assert_eq!(
            (p.source.as_str(), p.cache.as_str()),
            ("compressed", "stored"),
            "{what}"
        );
        assert_same_outputs(&d0, &d);
        assert_eq!(
            std::fs::read(&entry).unwrap().len(),
            whole.len(),
            "{what}: stored again"
        );
        let _ = std::fs::remove_dir_all(d);
    }
    // an entry of another key under this key's name (a hash collision)
    let other = SCENARIO.replace("seed: 5", "seed: 7");
    let d7 = fresh_dir("seed7");
    let (_, p7) = run(&other, &d7, Some(&cache), 1);
    std::fs::copy(cache.join(format!("{}.pack", p7.key)), &entry).unwrap();
    let d = fresh_dir("collision");
    let (_, p) = run(SCENARIO, &d, Some(&cache), 1);
    assert_eq!(p.source, "compressed");
    assert_same_outputs(&d0, &d);
    for p in [cache, d0, d7, d] {
        let _ = std::fs::remove_dir_all(p);
    }
}

/// A sweep over the wall speed compresses its packing once; the binary
/// says where the packing came from; `--no-cache` neither reads nor writes.
#[test]
fn sweeps_and_the_binary_share_packings() {
    let dir = fresh_dir("sweep");
    let cache = dir.join("cache");
    let base = dir.join("base.ron");
    std::fs::write(&base, SCENARIO).unwrap();
    let sw = dir.join("s.sweep.ron");
    std::fs::write(
        &sw,
        r#"(name: "speeds", base: "base.ron", vary: [("walls.speed", [0.8, 1.0, 1.2])])"#,
    )
    .unwrap();
    let s = sweep::load(&sw).unwrap();
    let opts = RunOptions {
        jobs: 2,
        packing_cache: Some(cache.clone()),
        on_event: Some(std::sync::Arc::new(|e| eprintln!("{e}"))),
        ..Default::default()
    };
    sweep::run(&s, &dir.join("out"), &opts).unwrap();
    let mut sources = Vec::new();
    for p in &s.points {
        let m: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join("out").join(&p.label).join("meta.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(m["status"], "completed");
        sources.push(m["packing"]["source"].as_str().unwrap().to_string());
    }
    sources.sort();
    // two jobs: the first two points may both compress before either stores
    assert!(
        sources == ["cache", "cache", "compressed"]
            || sources == ["cache", "compressed", "compressed"],
        "{sources:?}"
    );
    assert_eq!(
        std::fs::read_dir(&cache).unwrap().count(),
        1,
        "one entry, no temporary left"
    );

    let bin = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_grains"))
            .args(args)
            .env("GRAINS_CACHE", &cache)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let b = base.to_str().unwrap();
    let (r1, r2) = (dir.join("r1"), dir.join("r2"));
    let e = bin(&["run", b, "--out", r1.to_str().unwrap(), "--threads", "1"]);
    assert!(e.contains("from the cache"), "{e}");
    let e = bin(&[
        "run",
        b,
        "--out",
        r2.to_str().unwrap(),
        "--threads",
        "1",
        "--no-cache",
    ]);
    assert!(e.contains("cache off"), "{e}");
    assert_same_outputs(&r1, &r2);
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(r2.join("meta.json")).unwrap()).unwrap();
    assert_eq!(m["packing"]["cache"], "off");
    let _ = std::fs::remove_dir_all(dir);
}
