//! Checkpoint and restart: a run stopped in each phase and resumed from its
//! checkpoint ends bit-identical to an uninterrupted one (grain store,
//! every registered state, every output file); the binary stopped by
//! SIGTERM and resumed with `--resume` does too; bad checkpoints are refused
//! with clear errors.

use grains::checkpoint::{CHECKPOINT_FILE, Checkpoint};
use grains::sim::RunState;
use grains::{GrainsError, LoadedScenario, SimOptions, Simulation};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// A small frictional cell with a pressure step, buffer forces, every
/// observable and the stationarity test ending the warm-up, so that every
/// registered piece of state matters.
const SCENARIO: &str = r#"(
    name: "ckpt_small",
    seed: 5,
    grains: (count: 120),
    cell: (width: 10.0), contact: (stiffness: 2e3),
    walls: (speed: 1.0, pressure_steps: [(at_strain: 0.2, pressure: 1.2)]),
    run: (warmup_strain: 0.3, steady: (window_strain: 0.15, max_warmup_strain: 5.0), strain: 0.6, checkpoint_every: 7000),
    forcing: [BufferLayers(amplitude: 0.3, thickness: 3.0, sigma: 1.0)],
    observables: [
        TimeSeries(every: 50),
        Profiles(every: 20, bin_width: 1.0),
        EnergyBudget(every: 100),
        Rheology(every: 10, mu_c: Some(0.3), write_every: 50),
        ShearRateField(every: 20, bulk_margin: 2.0, write_every: 30),
    ],
)"#;

fn loaded() -> LoadedScenario {
    LoadedScenario::from_str(SCENARIO, "ckpt_small.ron").unwrap()
}

fn fresh_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grains-ckpt-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn opts(dir: &Path) -> SimOptions {
    SimOptions {
        threads: 1,
        out_dir: Some(dir.to_path_buf()),
        ..Default::default()
    }
}

/// Every file of a run folder except the checkpoint and `meta.json`.
fn outputs(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut m = BTreeMap::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let e = e.unwrap();
        let n = e.file_name().to_string_lossy().to_string();
        if n == CHECKPOINT_FILE || n == "meta.json" {
            continue;
        }
        m.insert(n, std::fs::read(e.path()).unwrap());
    }
    m
}

/// `meta.json` without what differs between sessions (timings, session
/// count, where the scenario was read from).
fn meta_core(dir: &Path) -> serde_json::Value {
    let s = std::fs::read_to_string(dir.join("meta.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&s).unwrap();
    let o = v.as_object_mut().unwrap();
    for k in [
        "wall_seconds",
        "particle_steps_per_second",
        "sessions",
        "origin",
        "last_checkpoint",
        // the automatic thread count's choice and timings
        "threads",
        "thread_probe",
        "thread_probes",
    ] {
        assert!(o.remove(k).is_some(), "meta.json lacks {k}");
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
    for (name, bytes) in &oa {
        assert!(
            bytes == &ob[name],
            "{name} differs between the uninterrupted and the resumed run"
        );
    }
    assert_eq!(meta_core(a), meta_core(b));
}

fn bits(v: &[glam::DVec2]) -> Vec<(u64, u64)> {
    v.iter().map(|p| (p.x.to_bits(), p.y.to_bits())).collect()
}

fn bits1(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn same<T: PartialEq>(a: &[T], b: &[T], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: lengths");
    let differ = a.iter().zip(b).filter(|(x, y)| x != y).count();
    assert_eq!(differ, 0, "{what} differ at {differ} of {} slots", a.len());
}

/// The grain store's arrays, bit for bit.
fn assert_same_store(a: &Simulation, b: &Simulation) {
    let (x, y) = (a.store(), b.store());
    same(&x.id, &y.id, "slot order");
    same(&bits(&x.pos), &bits(&y.pos), "positions");
    same(&bits(&x.vel), &bits(&y.vel), "velocities");
    same(
        &bits(&x.vel_pred),
        &bits(&y.vel_pred),
        "predicted velocities",
    );
    same(&bits(&x.force), &bits(&y.force), "forces");
    same(&bits1(&x.omega), &bits1(&y.omega), "angular velocities");
    same(&bits1(&x.torque), &bits1(&y.torque), "torques");
}

/// Every registered state but the run's bookkeeping, byte for byte in its
/// serialised form, and the run state without its timings.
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
    let strip = |s: &Simulation| RunState {
        wall_seconds: 0.0,
        sessions: 0,
        ..s.world.resource::<RunState>().clone()
    };
    assert_eq!(strip(a), strip(b));
}

#[test]
fn resumed_in_every_phase_is_bit_identical() {
    let l = loaded();
    let da = fresh_dir("full");
    let mut full = Simulation::new(&l, &opts(&da)).unwrap();
    let m = full.run_to_end(Some(&da)).unwrap();
    assert_eq!(m.status, "completed");
    assert!(
        da.join(CHECKPOINT_FILE).exists(),
        "periodic checkpoints are written"
    );
    let rs = full.world.resource::<RunState>().clone();
    let prep = m.prepare.as_ref().unwrap().steps;
    // the warm-up ends where the stationarity test decides, before its cap
    let warm_end = m.steady.as_ref().expect("a steady verdict").step;
    assert!(m.steady.as_ref().unwrap().steady, "{:?}", m.steady);
    assert!(prep > 0 && warm_end > prep && warm_end < prep + rs.warm_steps);
    assert!(rs.measure_steps > 0);
    // stop mid-way through each phase, each stop off the checkpoint period
    let stops = [
        (prep / 2 + 1, "prepare"),
        ((prep + warm_end) / 2 + 3, "warmup"),
        (warm_end + rs.measure_steps / 2 + 7, "measure"),
    ];
    let db = fresh_dir("pieces");
    let mut sim = Simulation::new(&l, &opts(&db)).unwrap();
    for (k, &(at, phase)) in stops.iter().enumerate() {
        assert_ne!(at % l.scenario.run.checkpoint_every, 0);
        let m = sim.run_to_step(Some(&db), at).unwrap();
        assert_eq!(m.status, "interrupted");
        assert_eq!(m.sessions, k as u64 + 1);
        assert_eq!(sim.clock().step, at);
        drop(sim);
        let ck = Checkpoint::read(&db.join(CHECKPOINT_FILE)).unwrap();
        assert_eq!((ck.header.step, ck.header.phase.as_str()), (at, phase));
        sim = Simulation::resume(&l, &db.join(CHECKPOINT_FILE), &opts(&db)).unwrap();
        assert_eq!(sim.clock().step, at);
    }
    let m = sim.run_to_end(Some(&db)).unwrap();
    assert_eq!(m.status, "completed");
    assert_eq!(m.sessions, 4);
    assert_same_store(&full, &sim);
    assert_same_state(&mut full, &mut sim);
    // the files rewritten from accumulators are written again when the
    // simulations are dropped
    drop(full);
    drop(sim);
    assert_same_outputs(&da, &db);
    for d in [da, db] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// A cell large enough for the parallel paths (1200 grains: several
/// contact-kernel row chunks, more than one gather chunk), the observables
/// of `SCENARIO`.
const WIDE: &str = r#"(
    name: "ckpt_wide",
    seed: 8,
    grains: (count: 1200),
    cell: (width: 30.0), contact: (stiffness: 2e3),
    walls: (speed: 1.0),
    run: (warmup_strain: 0.04, steady: None, strain: 0.08),
    forcing: [BufferLayers(amplitude: 0.3, thickness: 3.0, sigma: 1.0)],
    observables: [
        TimeSeries(every: 50),
        EnergyBudget(every: 100),
        Rheology(every: 20, mu_c: Some(0.3), write_every: 50),
        ShearRateField(every: 40, bulk_margin: 2.0, write_every: 30),
    ],
)"#;

/// Stopped on two threads and resumed on one, then stopped on one and
/// resumed on two, a run ends bit-identical to the uninterrupted one-thread
/// run: store, every registered state, every output file. (Γ̇ differs by
/// rounding between thread counts only above 4096 slots.)
#[test]
fn resumed_on_other_thread_counts_is_bit_identical() {
    let l = LoadedScenario::from_str(WIDE, "ckpt_wide.ron").unwrap();
    let on = |d: &Path, threads| SimOptions { threads, ..opts(d) };
    let da = fresh_dir("wide_full");
    let mut full = Simulation::new(&l, &on(&da, 1)).unwrap();
    let m = full.run_to_end(Some(&da)).unwrap();
    assert_eq!(m.status, "completed");
    assert!(full.store().len() > 1024);
    let rs = full.world.resource::<RunState>().clone();
    let prep = m.prepare.as_ref().unwrap().steps;
    let stops = [
        (prep + rs.warm_steps / 2 + 1, 2),
        (prep + rs.warm_steps + rs.measure_steps / 2 + 5, 1),
    ];
    let db = fresh_dir("wide_pieces");
    let mut sim = Simulation::new(&l, &on(&db, stops[0].1)).unwrap();
    for (k, &(at, threads)) in stops.iter().enumerate() {
        assert_eq!(sim.threads, threads);
        let m = sim.run_to_step(Some(&db), at).unwrap();
        assert_eq!(m.status, "interrupted");
        drop(sim);
        // the next session on the other thread count
        let next = 3 - threads;
        sim = Simulation::resume(&l, &db.join(CHECKPOINT_FILE), &on(&db, next)).unwrap();
        assert_eq!(sim.clock().step, at, "stop {k}");
    }
    assert_eq!(sim.threads, 2);
    let m = sim.run_to_end(Some(&db)).unwrap();
    assert_eq!(m.status, "completed");
    assert_same_store(&full, &sim);
    assert_same_state(&mut full, &mut sim);
    drop(full);
    drop(sim);
    let (oa, ob) = (outputs(&da), outputs(&db));
    assert_eq!(oa, ob, "outputs differ");
    for d in [da, db] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// The automatic thread count (`threads: 0`) runs its probe's chunks on one
/// thread and on all cores in turn: the run stays bit-identical to the
/// one-thread run, and the probe books every step on one pool or the other.
#[test]
fn auto_thread_probe_is_bit_identical() {
    let l = LoadedScenario::from_str(WIDE, "ckpt_wide.ron").unwrap();
    let da = fresh_dir("auto_one");
    let mut one = Simulation::new(&l, &opts(&da)).unwrap();
    one.run_to_end(Some(&da)).unwrap();
    let db = fresh_dir("auto_probe");
    let mut auto = Simulation::new(
        &l,
        &SimOptions {
            threads: 0,
            ..opts(&db)
        },
    )
    .unwrap();
    let m = auto.run_to_end(Some(&db)).unwrap();
    assert_eq!(m.status, "completed");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if cores > 1 {
        let c = m
            .thread_probe
            .expect("a probe on a machine with several cores");
        assert!(c.threads == 1 || c.threads == cores);
        assert!(c.ns_per_step_one > 0.0 && c.ns_per_step_all > 0.0);
        let (probes, on) = m.thread_probes;
        assert!(probes >= 1);
        // each pool ran the probe's chunks: 4 × 200 steps at least
        assert!(on[0] >= 800 && on[1] >= 800, "{on:?}");
        assert_eq!(on[0] + on[1], m.steps);
    } else {
        assert!(m.thread_probe.is_none());
    }
    assert_same_store(&one, &auto);
    assert_same_state(&mut one, &mut auto);
    drop(one);
    drop(auto);
    assert_eq!(outputs(&da), outputs(&db), "outputs differ");
    for d in [da, db] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn restart_without_the_contact_history_diverges() {
    // the comparison above can fail: lose one piece of state (the tangential
    // springs) at a checkpoint and the trajectory is no longer the same
    let l = loaded();
    let o = SimOptions::default();
    let mut a = Simulation::new(&l, &o).unwrap();
    a.steps(20_000);
    let ck = a.checkpoint().unwrap();
    let mut b = Simulation::resume_from(&l, &ck, &o).unwrap();
    let mut c = Simulation::resume_from(&l, &ck, &o).unwrap();
    let springs = c
        .world
        .resource::<grains::broad_phase::NeighborList>()
        .hist
        .iter()
        .filter(|h| **h != 0.0)
        .count();
    assert!(springs > 0, "the packing has loaded tangential springs");
    c.world
        .resource_mut::<grains::broad_phase::NeighborList>()
        .hist
        .fill(0.0);
    for s in [&mut a, &mut b, &mut c] {
        s.steps(500);
    }
    same(&bits(&a.store().pos), &bits(&b.store().pos), "positions");
    assert!(bits(&a.store().pos) != bits(&c.store().pos));
}

fn grains_bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_grains"));
    // never the user's packing cache (and every run compresses its own)
    c.env("GRAINS_CACHE", "off");
    c
}

/// Wait until the run in `dir` has written its first checkpoint and a
/// `timeseries.csv` row after it (no timing: file events only).
fn past_first_checkpoint(child: &mut std::process::Child, dir: &Path) {
    let (ck, ts) = (dir.join(CHECKPOINT_FILE), dir.join("timeseries.csv"));
    let alive = |c: &mut std::process::Child| {
        assert!(
            c.try_wait().unwrap().is_none(),
            "the run ended before its first checkpoint"
        );
        std::thread::sleep(std::time::Duration::from_millis(1));
    };
    while !ck.exists() {
        alive(child);
    }
    let len = |p: &Path| std::fs::metadata(p).map(|m| m.len()).unwrap_or(0);
    let seen = len(&ts);
    while len(&ts) <= seen {
        alive(child);
    }
}

#[test]
fn sigterm_or_sigkill_then_resume_matches_an_uninterrupted_run() {
    let base = fresh_dir("process");
    let scen = base.join("ckpt_small.ron");
    std::fs::write(&scen, SCENARIO).unwrap();
    let (da, db) = (base.join("full"), base.join("stopped"));
    let st = grains_bin()
        .args(["run", scen.to_str().unwrap(), "--out", da.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );

    let mut child = grains_bin()
        .args(["run", scen.to_str().unwrap(), "--out", db.to_str().unwrap()])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // the first periodic checkpoint (step 7000 of ~34 000) shows the run
    // is under way with its signal handler installed; a row written after
    // it, that the run is past it
    let ck = db.join(CHECKPOINT_FILE);
    past_first_checkpoint(&mut child, &db);
    let k = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(k.success());
    let st = child.wait().unwrap();
    // a clean stop, but not a completed run: 128 + SIGTERM (15)
    assert_eq!(
        st.code(),
        Some(143),
        "SIGTERM ends the run with 143: {st:?}"
    );
    let meta = std::fs::read_to_string(db.join("meta.json")).unwrap();
    assert!(meta.contains("\"status\": \"interrupted\""), "{meta}");
    let h = Checkpoint::read(&ck).unwrap().header;
    assert!(h.step > 7000, "checkpoint at the interruption: {}", h.step);

    let st = grains_bin()
        .args(["run", "--resume", db.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    let meta = std::fs::read_to_string(db.join("meta.json")).unwrap();
    assert!(meta.contains("\"status\": \"completed\""), "{meta}");
    assert!(meta.contains("\"sessions\": 2"), "{meta}");
    assert_same_outputs(&da, &db);

    // a crash (SIGKILL) after a checkpoint: the appended files hold rows
    // past it, which the resumed run cuts off and writes again
    let dc = base.join("killed");
    let mut child = grains_bin()
        .args(["run", scen.to_str().unwrap(), "--out", dc.to_str().unwrap()])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    past_first_checkpoint(&mut child, &dc);
    child.kill().unwrap();
    child.wait().unwrap();
    let st = grains_bin()
        .args(["run", "--resume", dc.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(
        st.status.success(),
        "{}",
        String::from_utf8_lossy(&st.stderr)
    );
    assert_same_outputs(&da, &dc);

    // resuming the completed run says so and changes nothing
    let before = outputs(&da);
    let st = grains_bin()
        .args(["run", "--resume", da.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert!(st.status.success(), "{err}");
    assert!(err.contains("is a completed run"), "{err}");
    assert_eq!(
        before,
        outputs(&da),
        "a completed run's outputs are left alone"
    );

    // another run's checkpoint copied into this folder is refused (exit 2),
    // naming the first line where the two scenarios differ
    let other = base.join("other.ron");
    std::fs::write(&other, SCENARIO.replacen("seed: ", "seed: 1", 1)).unwrap();
    assert_ne!(
        std::fs::read(&other).unwrap(),
        std::fs::read(&scen).unwrap()
    );
    let de = base.join("other");
    let mut child = grains_bin()
        .args([
            "run",
            other.to_str().unwrap(),
            "--out",
            de.to_str().unwrap(),
        ])
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    past_first_checkpoint(&mut child, &de);
    child.kill().unwrap();
    child.wait().unwrap();
    let mut m = std::fs::read_to_string(db.join("meta.json")).unwrap();
    m = m.replace("\"status\": \"completed\"", "\"status\": \"interrupted\"");
    std::fs::write(db.join("meta.json"), m).unwrap();
    std::fs::copy(de.join(CHECKPOINT_FILE), db.join(CHECKPOINT_FILE)).unwrap();
    let st = grains_bin()
        .args(["run", "--resume", db.to_str().unwrap()])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&st.stderr);
    assert_eq!(st.status.code(), Some(2), "{err}");
    assert!(
        err.contains("belongs to another run") && err.contains("seed"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(base);
}

/// A short run folder with a checkpoint in it.
fn folder_with_checkpoint(name: &str) -> (LoadedScenario, PathBuf) {
    let l = loaded();
    let d = fresh_dir(name);
    let mut sim = Simulation::new(&l, &opts(&d)).unwrap();
    sim.run_to_step(Some(&d), 300).unwrap();
    (l, d)
}

fn refusal(r: Result<Simulation, GrainsError>) -> String {
    let e = r.err().expect("refused");
    assert_eq!(e.exit_code(), 2, "{e}");
    assert!(matches!(e, GrainsError::Checkpoint { .. }), "{e:?}");
    e.to_string()
}

#[test]
fn bad_checkpoints_are_refused_with_clear_errors() {
    let (l, d) = folder_with_checkpoint("refuse");
    let path = d.join(CHECKPOINT_FILE);
    let good = std::fs::read(&path).unwrap();
    let resume = |l: &LoadedScenario| Simulation::resume(l, &path, &opts(&d));
    assert!(resume(&l).is_ok());

    // another grains version (same length, so only the version differs)
    let v = env!("CARGO_PKG_VERSION").as_bytes();
    let at = good.windows(v.len()).position(|w| w == v).unwrap();
    let mut t = good.clone();
    t[at..at + v.len()].copy_from_slice(&vec![b'9'; v.len()]);
    std::fs::write(&path, &t).unwrap();
    let m = refusal(resume(&l));
    assert!(
        m.contains("written by grains 9") && m.contains("version"),
        "{m}"
    );
    // the binary says the same, with exit status 2
    let st = grains_bin()
        .args(["run", "--resume", d.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("written by grains 9"));

    // truncated at any point: never a panic, always a clear error
    for n in [0, 5, 20, good.len() / 2, good.len() - 1] {
        std::fs::write(&path, &good[..n]).unwrap();
        let m = refusal(resume(&l));
        assert!(
            m.contains("truncated") || m.contains("not a grains checkpoint"),
            "{n}: {m}"
        );
    }
    // a flipped bit in the body
    let mut t = good.clone();
    let k = good.len() - 100;
    t[k] ^= 1;
    std::fs::write(&path, &t).unwrap();
    assert!(refusal(resume(&l)).contains("checksum"));

    std::fs::write(&path, &good).unwrap();
    // another scenario
    let other =
        LoadedScenario::from_str(&SCENARIO.replace("seed: 5", "seed: 6"), "other.ron").unwrap();
    let m = refusal(resume(&other));
    assert!(m.contains("another scenario") && m.contains("seed"), "{m}");
    let scen = d.join("other.ron");
    std::fs::write(&scen, SCENARIO.replace("seed: 5", "seed: 6")).unwrap();
    let st = grains_bin()
        .args([
            "run",
            scen.to_str().unwrap(),
            "--resume",
            d.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(st.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&st.stderr).contains("another scenario"));
    // another thread count is accepted (see `resumed_on_other_thread_counts_is_bit_identical`)
    assert!(
        Simulation::resume(
            &l,
            &path,
            &SimOptions {
                threads: 2,
                ..opts(&d)
            },
        )
        .is_ok()
    );
    // a missing checkpoint
    let m = refusal(Simulation::resume(&l, &d.join("nothing.bin"), &opts(&d)));
    assert!(m.contains("no checkpoint"), "{m}");

    // a key registered but missing, or present but not registered
    let ck = Checkpoint::read(&path).unwrap();
    let mut c = ck.clone();
    c.entries.remove("profiles");
    let m = refusal(Simulation::resume_from(&l, &c, &opts(&d)));
    assert!(m.contains("has no `profiles`"), "{m}");
    let mut c = ck.clone();
    c.entries.insert("bogus".into(), vec![1, 2, 3]);
    let m = refusal(Simulation::resume_from(&l, &c, &opts(&d)));
    assert!(m.contains("holds `bogus`"), "{m}");
    // a value that does not decode as the registered type
    let mut c = ck.clone();
    c.entries.insert("clock".into(), vec![1]);
    let m = refusal(Simulation::resume_from(&l, &c, &opts(&d)));
    assert!(m.contains("cannot restore `clock`"), "{m}");
    let mut c = ck.clone();
    c.entries.get_mut("walls").unwrap().push(0);
    let m = refusal(Simulation::resume_from(&l, &c, &opts(&d)));
    assert!(
        m.contains("cannot restore `walls`") && m.contains("left over"),
        "{m}"
    );
    // an appended output shorter than the checkpoint recorded
    std::fs::write(d.join("timeseries.csv"), "").unwrap();
    let e = Simulation::resume(&l, &path, &opts(&d)).err().unwrap();
    assert!(e.to_string().contains("timeseries.csv"), "{e}");
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn checkpoint_every_is_validated_with_its_position() {
    let src = SCENARIO.replace("checkpoint_every: 7000", "checkpoint_every: 0");
    let e = LoadedScenario::from_str(&src, "c.ron").unwrap_err();
    assert_eq!(e.field(), Some("run.checkpoint_every"));
    assert_eq!(e.exit_code(), 2);
    // line 7 of the scenario, where the field is
    assert!(e.to_string().starts_with("c.ron:7:"), "{e}");
}

#[test]
fn every_core_state_is_registered() {
    let l = loaded();
    let sim = Simulation::new(&l, &SimOptions::default()).unwrap();
    let keys = sim.checkpoint_keys();
    for k in [
        "run",
        "grains",
        "clock",
        "neighbor_list",
        "walls",
        "servo",
        "pressure_schedule",
        "zones<GaussianZone>",
        "watchdog",
        "timeseries",
        "profiles",
        "energy_budget",
        "step_contact_energy",
        "rheology",
        "shear_rate_field",
    ] {
        assert!(
            keys.iter().any(|x| x == k),
            "`{k}` not registered: {keys:?}"
        );
    }
}
