//! `grains sweep`: expansion of a sweep file (product, zip, labels, `set`),
//! setting defaulted and nested/indexed fields, every input error with the
//! sweep file's position, and tiny sweeps run for real: resume (completed
//! points skipped, an interrupted one resumed from its checkpoint with the
//! outputs of an uninterrupted run, a damaged checkpoint refused and the
//! point rerun), the results table's rows and
//! columns, `--jobs 2` against `--jobs 1`, programmatic sweeps, and the
//! SLURM job-array script run task by task without SLURM.

use grains::GrainsError;
use grains::LoadedScenario;
use grains::scenario::{Forcing, Observable};
use grains::sweep::{
    self, RunOptions, Sweep, SweepEvent, SweepPoint, WALL_TIME_COLUMNS, collect, point_state,
    set_fields,
};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

fn scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios")
}

fn test_scenarios_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenarios")
}

/// Expand sweep text whose base paths are relative to `tests/scenarios`.
fn expand(src: &str) -> Result<Sweep, GrainsError> {
    sweep::from_str(src, "test_sweep.ron", &test_scenarios_dir(), "stem")
}

fn expand_fig(src: &str) -> Result<Sweep, GrainsError> {
    sweep::from_str(src, "test_sweep.ron", &scenarios_dir(), "stem")
}

/// A fresh, empty temporary folder.
fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grains_sweep_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The 1-based line and column of the first occurrence of `needle` in `src`.
fn pos_of(src: &str, needle: &str) -> (usize, usize) {
    let off = src.find(needle).expect("needle in source");
    let before = &src[..off];
    (
        before.matches('\n').count() + 1,
        before.rsplit('\n').next().unwrap().chars().count() + 1,
    )
}

/// The field and line:col of an `Invalid` error (panics on other errors).
fn invalid(e: &GrainsError) -> (String, (usize, usize), String) {
    match e {
        GrainsError::Invalid {
            origin,
            field,
            position,
            message,
        } => {
            assert_eq!(origin, "test_sweep.ron", "{e}");
            (
                field.clone(),
                (
                    position.line.expect("a line"),
                    position.col.expect("a column"),
                ),
                message.clone(),
            )
        }
        other => panic!("expected an invalid-field error, got {other}"),
    }
}

#[test]
fn product_expansion_labels_and_set() {
    let sw = expand(
        r#"(
    base: "small_cell.ron",
    vary: [
        ("walls.speed", [1.0, 2.0]),
        ("grains.count", [100, 150, 200]),
    ],
    set: [("run.strain", 0.5), ("run.warmup_strain", 0.25)],
)"#,
    )
    .unwrap();
    assert_eq!(
        sw.name, "stem",
        "the file stem names a sweep without `name`"
    );
    let labels: Vec<&str> = sw.points.iter().map(|p| p.label.as_str()).collect();
    assert_eq!(
        labels,
        [
            "speed=1.0_count=100",
            "speed=1.0_count=150",
            "speed=1.0_count=200",
            "speed=2.0_count=100",
            "speed=2.0_count=150",
            "speed=2.0_count=200",
        ]
    );
    assert_eq!(sw.fields(), ["walls.speed", "grains.count"]);
    let speeds = [1.0, 1.0, 1.0, 2.0, 2.0, 2.0];
    let counts = [100, 150, 200, 100, 150, 200];
    for (k, p) in sw.points.iter().enumerate() {
        let s = &p.scenario.scenario;
        assert_eq!(s.walls.speed, speeds[k]);
        assert_eq!(s.grains.count, counts[k]);
        assert_eq!(s.run.strain, 0.5);
        assert_eq!(s.run.warmup_strain, 0.25);
        // the rest of the base is kept
        assert_eq!(s.seed, 3);
        assert_eq!(s.cell.width, 15.0);
        assert_eq!(s.observables.len(), 2);
        assert_eq!(s.name, format!("stem_{}", p.label));
        assert_eq!(
            p.assignments,
            [
                ("walls.speed".to_string(), format!("{:.1}", speeds[k])),
                ("grains.count".to_string(), counts[k].to_string()),
            ]
        );
    }
}

#[test]
fn zip_expansion_and_no_vary() {
    let sw = expand(
        r#"(
    name: "z",
    base: "small_cell.ron",
    combine: Zip,
    vary: [
        ("walls.speed", [1.0, 2.0, 3.0]),
        ("seed", [7, 8, 9]),
    ],
)"#,
    )
    .unwrap();
    assert_eq!(sw.name, "z");
    let got: Vec<(f64, u64)> = sw
        .points
        .iter()
        .map(|p| (p.scenario.scenario.walls.speed, p.scenario.scenario.seed))
        .collect();
    assert_eq!(got, [(1.0, 7), (2.0, 8), (3.0, 9)]);
    assert_eq!(sw.points[2].label, "speed=3.0_seed=9");

    // no vary: one point, the base with its overrides
    let sw = expand(r#"(base: "small_cell.ron", set: [("walls.speed", 2.5)])"#).unwrap();
    assert_eq!(sw.points.len(), 1);
    assert_eq!(sw.points[0].label, "base");
    assert_eq!(sw.points[0].scenario.scenario.walls.speed, 2.5);

    // the built-in default (scenarios/default.ron, 600 grains) when there is no base
    let sw = expand(r#"(vary: [("walls.speed", [0.25])])"#).unwrap();
    assert_eq!(sw.points[0].scenario.scenario.grains.count, 600);
    assert_eq!(sw.points[0].scenario.scenario.walls.speed, 0.25);
}

#[test]
fn labels_stay_unique_and_readable() {
    let sw = expand(
        r#"(
    base: "small_cell.ron",
    vary: [
        ("walls.speed", [1.0, 2.0]),
        ("watchdog.every", [10, 20]),
        ("observables[0].every", [5, 10]),
        ("name", ["a b", "a/b"]),
    ],
    combine: Zip,
)"#,
    )
    .unwrap();
    // two fields called `every`: the full paths; odd characters become `_`
    assert_eq!(
        sw.points[0].label,
        "speed=1.0_watchdog.every=10_observables.0.every=5_name=a_b"
    );
    assert_eq!(sw.points[1].scenario.scenario.name, "a/b");
    for p in &sw.points {
        assert!(!p.label.contains('/'), "{}", p.label);
    }
    // a sweep name that needs escaping in RON still names the points
    let sw = expand(r#"(name: "q\"b", base: "small_cell.ron", vary: [("seed", [1])])"#).unwrap();
    assert_eq!(sw.points[0].scenario.scenario.name, "q\"b_seed=1");
    // equal labels get the point index appended
    let sw = expand(r#"(base: "small_cell.ron", vary: [("name", ["x y", "x,y"])])"#).unwrap();
    assert_eq!(sw.points[0].label, "name=x_y-0");
    assert_eq!(sw.points[1].label, "name=x_y-1");
}

#[test]
fn sets_defaulted_nested_and_indexed_fields() {
    // fig2 states forcing[1] but not its width, nor the contact stiffness
    let dir = temp_dir("fields");
    let mu_c_file = dir.join("mu_c.txt");
    std::fs::write(&mu_c_file, "0.27 # calibrated\n").unwrap();
    let mu_c_file = mu_c_file.display().to_string();
    let sw = expand_fig(
        &r#"(
    base: "fig2_micro_rheometer.ron",
    combine: Zip,
    vary: [
        ("forcing[1].amplitude", [0.1, 0.2]),
        ("forcing[1].width", [2.0, 3.0]),
        ("contact.stiffness", [2e4, 1e5]),
        ("observables[2].mu_c", [0.3, None]),
        ("observables[2].mu_c_file", [None, "MU_C_FILE"]),
        ("forcing[0]", [
            BufferLayers(amplitude: 0.5),
            Zone(direction: Z, amplitude: 0.1, anchor: TopWall, profile: Uniform),
        ]),
        ("walls.speed", [1, 2]),
    ],
    set: [("watchdog.max_overlap", 0.1)],
)"#
        .replace("MU_C_FILE", &mu_c_file),
    )
    .unwrap();
    let base = LoadedScenario::from_file(&scenarios_dir().join("fig2_micro_rheometer.ron"))
        .unwrap()
        .scenario;
    for (k, p) in sw.points.iter().enumerate() {
        let s = &p.scenario.scenario;
        let Forcing::MicroRheometer {
            amplitude,
            half_height,
            width,
        } = s.forcing[1]
        else {
            panic!("forcing[1] stays a micro-rheometer")
        };
        assert_eq!(amplitude, [0.1, 0.2][k]);
        assert_eq!(width, [2.0, 3.0][k]);
        assert_eq!(half_height, 5.0);
        assert_eq!(s.contact.stiffness, [2e4, 1e5][k]);
        assert_eq!(s.contact.friction, base.contact.friction);
        assert_eq!(s.watchdog.max_overlap, 0.1);
        assert_eq!(
            s.walls.speed,
            [1.0, 2.0][k],
            "an integer sets a float field"
        );
        let Observable::Rheology(r) = &s.observables[2] else {
            panic!("observables[2] stays the rheology")
        };
        assert_eq!(r.mu_c, [Some(0.3), None][k]);
        assert_eq!(r.mu_c_file.as_deref(), [None, Some(mu_c_file.as_str())][k]);
        assert_eq!(r.every, 100);
        assert_eq!(s.observables[..2], base.observables[..2]);
    }
    assert_eq!(
        sw.points[0].scenario.scenario.forcing[0],
        Forcing::BufferLayers {
            amplitude: 0.5,
            thickness: 5.0,
            sigma: 1.0
        }
    );
    assert!(matches!(
        sw.points[1].scenario.scenario.forcing[0],
        Forcing::Zone(_)
    ));

    // a field inside a struct set as a whole: later assignments find it
    let sw = expand(
        r#"(base: "small_cell.ron", set: [("walls", (speed: 2.0))], vary: [("walls.pressure", [1.5])])"#,
    )
    .unwrap();
    let w = &sw.points[0].scenario.scenario.walls;
    assert_eq!((w.speed, w.pressure, w.servo_damping), (2.0, 1.5, 0.01));

    // the library call behind it
    let base = LoadedScenario::from_file(&test_scenarios_dir().join("small_cell.ron")).unwrap();
    let l = set_fields(
        &base,
        &[("time.skin", "0.3"), ("run.strain", "1")],
        "programmatic",
    )
    .unwrap();
    assert_eq!((l.scenario.time.skin, l.scenario.run.strain), (0.3, 1.0));
    let e = set_fields(&base, &[("time.skn", "0.3")], "programmatic").unwrap_err();
    assert_eq!(e.field(), Some("time.skn"));
    assert!(
        e.to_string()
            .contains("its fields: dt_over_tc, dt_over_tosc, prepare_dt_over_tc, skin"),
        "{e}"
    );
}

#[test]
fn unknown_fields_are_named_at_their_position() {
    for (path, hint) in [
        ("walls.sped", "no field `sped` (its fields: speed, pressure"),
        ("forcing[0].amplitude", "`forcing` has 0 elements"),
        ("observables[1].every.x", "plain value `20`"),
        ("observables.every", "is a list"),
        ("bogus", "the scenario has no field `bogus`"),
        ("walls..speed", "malformed field path"),
    ] {
        let src = format!(
            "(\n    base: \"small_cell.ron\",\n    vary: [\n        (\"walls.speed\", [1.0]),\n        (\"{path}\", [1.0, 2.0]),\n    ],\n)"
        );
        let e = expand(&src).unwrap_err();
        let (field, pos, msg) = invalid(&e);
        assert_eq!(field, path);
        assert_eq!(pos, pos_of(&src, &format!("\"{path}\"")), "{e}");
        assert!(msg.contains(hint), "{path}: {e}");
    }
    // in `set` too
    let src = "(base: \"small_cell.ron\", set: [(\"run.strian\", 1.0)])";
    let (field, pos, msg) = invalid(&expand(src).unwrap_err());
    assert_eq!(field, "run.strian");
    assert_eq!(pos, pos_of(src, "\"run.strian\""));
    assert!(msg.contains("no field `strian`"), "{msg}");
}

#[test]
fn values_of_the_wrong_type_are_named_at_their_position() {
    let src = "(\n    base: \"small_cell.ron\",\n    vary: [\n        (\"walls.speed\", [1.0, \"fast\"]),\n    ],\n)";
    let e = expand(src).unwrap_err();
    let (field, pos, msg) = invalid(&e);
    assert_eq!(field, "walls.speed");
    assert_eq!(pos, pos_of(src, "\"fast\""), "{e}");
    assert!(
        msg.contains("point `speed=fast`") && msg.contains("`\"fast\"` does not fit"),
        "{e}"
    );

    let src = "(base: \"small_cell.ron\", vary: [(\"grains.count\", [-5])])";
    let (field, pos, _) = invalid(&expand(src).unwrap_err());
    assert_eq!((field.as_str(), pos), ("grains.count", pos_of(src, "-5")));

    let src = "(base: \"small_cell.ron\", set: [(\"forcing\", 2.0)])";
    let (field, pos, msg) = invalid(&expand(src).unwrap_err());
    assert_eq!(field, "forcing");
    assert_eq!(pos, pos_of(src, "2.0"));
    assert!(msg.contains("does not fit"), "{msg}");
}

#[test]
fn zip_lists_of_unequal_length_are_rejected() {
    let src = "(\n    base: \"small_cell.ron\",\n    combine: Zip,\n    vary: [\n        (\"walls.speed\", [1.0, 2.0, 3.0]),\n        (\"seed\", [1, 2]),\n    ],\n)";
    let e = expand(src).unwrap_err();
    let (field, pos, msg) = invalid(&e);
    assert_eq!(field, "seed");
    assert_eq!(pos, pos_of(src, "[1, 2]"), "{e}");
    assert!(
        msg.contains("`walls.speed` has 3 values, `seed` has 2"),
        "{e}"
    );
}

#[test]
fn points_that_fail_validation_name_the_value_and_the_point() {
    // the swept field itself is invalid
    let src = "(\n    base: \"small_cell.ron\",\n    vary: [\n        (\"walls.speed\", [1.0]),\n        (\"contact.restitution\", [0.5, 1.5]),\n    ],\n)";
    let e = expand(src).unwrap_err();
    let (field, pos, msg) = invalid(&e);
    assert_eq!(field, "contact.restitution");
    assert_eq!(pos, pos_of(src, "1.5"), "{e}");
    assert!(
        msg.contains("point `speed=1.0_restitution=1.5`") && msg.contains("must be in [0, 1]"),
        "{e}"
    );
    assert!(
        e.to_string()
            .starts_with("test_sweep.ron:5:39: field `contact.restitution`"),
        "{e}"
    );

    // a value inside a struct set as a whole
    let src = "(base: \"small_cell.ron\", vary: [(\"contact\", [(friction: -1.0)])])";
    let (field, pos, _) = invalid(&expand(src).unwrap_err());
    assert_eq!(field, "contact.friction");
    assert_eq!(pos, pos_of(src, "(friction"));

    // a rule between fields: the skin makes the cell too narrow
    let src =
        "(base: \"small_cell.ron\", vary: [(\"walls.speed\", [1.0]), (\"time.skin\", [0.2, 5.0])])";
    let (field, pos, msg) = invalid(&expand(src).unwrap_err());
    assert_eq!(field, "cell.width");
    assert_eq!(pos, pos_of(src, "1.0"), "the point's first value");
    assert!(msg.contains("point `speed=1.0_skin=5.0` (walls.speed = 1.0, time.skin = 5.0)"));

    // a `set` value that fails validation
    let src = "(base: \"small_cell.ron\", set: [(\"grains.count\", 0)])";
    let (field, pos, _) = invalid(&expand(src).unwrap_err());
    assert_eq!((field.as_str(), pos), ("grains.count", pos_of(src, "0)")));
}

#[test]
fn other_bad_sweep_files() {
    // syntax: the parser's position in the sweep file
    let src = "(\n    base: \"small_cell.ron\",\n    vary: [(\"walls.speed\", [1.0,, 2.0])],\n)";
    match expand(src).unwrap_err() {
        GrainsError::Syntax { position, .. } => assert_eq!(position.line, Some(3)),
        e => panic!("expected a syntax error, got {e}"),
    }
    // unknown top-level key
    let e = expand("(base: \"small_cell.ron\", vari: [])").unwrap_err();
    assert!(
        matches!(e, GrainsError::Syntax { .. }) && e.to_string().contains("vari"),
        "{e}"
    );
    let cases = [
        (
            "(base: \"nope.ron\")",
            "base",
            "\"nope.ron\"",
            "cannot read scenario",
        ),
        (
            "(base: \"small_cell.ron\", vary: [(\"seed\", [])])",
            "seed",
            "[]",
            "empty",
        ),
        (
            "(base: \"small_cell.ron\", vary: [(\"seed\", 3)])",
            "seed",
            "3)",
            "needs a list",
        ),
        (
            "(base: \"small_cell.ron\", vary: [(seed, [3])])",
            "vary[0]",
            "seed,",
            "field path in quotes",
        ),
        (
            "(base: \"small_cell.ron\", vary: [(\"seed\", [3]), (\"seed\", [4])])",
            "seed",
            "\"seed\", [4]",
            "twice",
        ),
        (
            "(base: \"small_cell.ron\", vary: [(\"seed\", [3])], set: [(\"seed\", 4)])",
            "seed",
            "\"seed\", [3]",
            "both in `set` and in `vary`",
        ),
        (
            "(name: \"a/b\", base: \"small_cell.ron\")",
            "name",
            "name:",
            "folder name",
        ),
    ];
    for (src, f, at, hint) in cases {
        let e = expand(src).unwrap_err();
        let (field, pos, msg) = invalid(&e);
        assert_eq!(field, f, "{src}: {e}");
        if f != "name" && f != "base" {
            assert_eq!(pos, pos_of(src, at), "{src}: {e}");
        } else {
            assert_eq!(pos.0, 1, "{src}: {e}");
        }
        assert!(msg.contains(hint), "{src}: {e}");
    }
}

#[test]
fn command_line_reports_bad_sweeps_with_exit_status_2() {
    let dir = temp_dir("cli_bad");
    let base = test_scenarios_dir().join("small_cell.ron");
    let path = dir.join("bad.ron");
    std::fs::write(
        &path,
        format!(
            "(\n    base: {:?},\n    vary: [\n        (\"walls.speed\", [1.0, true]),\n    ],\n)",
            base.display().to_string()
        ),
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_grains"))
        .args(["sweep", path.to_str().unwrap(), "--dry-run"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("bad.ron:4:31: field `walls.speed`") && err.contains("point `speed=true`"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

/// A cell of 60 grains that runs in well under a second.
const TINY: &str = r#"(
    name: "tiny",
    seed: 5,
    grains: (count: 60),
    cell: (width: 8.0),
    walls: (speed: 1.0),
    run: (warmup_strain: 0.1, steady: None, strain: 0.15, max_prepare_time: 20.0),
    observables: [
        TimeSeries(every: 50),
        EnergyBudget(every: 200),
        Rheology(every: 20, write_every: 50, mu_c: 0.3),
    ],
)"#;

/// A sweep of three wall speeds on the tiny cell, its files in `dir`.
fn tiny_sweep(dir: &Path) -> Sweep {
    std::fs::write(dir.join("tiny.ron"), TINY).unwrap();
    let path = dir.join("speeds.ron");
    std::fs::write(
        &path,
        r#"(
    name: "speeds",
    base: "tiny.ron",
    vary: [("walls.speed", [0.5, 1.0, 1.5])],
    set: [("watchdog.max_overlap", 0.1)],
)"#,
    )
    .unwrap();
    sweep::load(&path).unwrap()
}

/// Options that record the events; `stop_at` interrupts the run of that
/// point (1-based) as it starts.
fn recording(jobs: usize, stop_at: Option<usize>) -> (RunOptions, Arc<Mutex<Vec<SweepEvent>>>) {
    let events = Arc::new(Mutex::new(Vec::new()));
    let stop = Arc::new(AtomicBool::new(false));
    let (ev, st) = (events.clone(), stop.clone());
    let opts = RunOptions {
        jobs,
        stop: Some(stop),
        on_event: Some(Arc::new(move |e: &SweepEvent| {
            eprintln!("{e}");
            if let (SweepEvent::Started { index, .. }, Some(k)) = (e, stop_at)
                && *index == k
            {
                st.store(true, Ordering::Relaxed);
            }
            ev.lock().unwrap().push(e.clone());
        })),
        ..Default::default()
    };
    (opts, events)
}

fn kinds(events: &[SweepEvent]) -> Vec<String> {
    let mut v: Vec<String> = events
        .iter()
        .map(|e| match e {
            SweepEvent::Skipped { index, .. } => format!("skip {index}"),
            SweepEvent::Started { index, .. } => format!("start {index}"),
            SweepEvent::Resumed { index, .. } => format!("resume {index}"),
            SweepEvent::Restarted { index, .. } => format!("restart {index}"),
            SweepEvent::Finished { index, status, .. } => format!("finish {index} {status}"),
        })
        .collect();
    v.sort();
    v
}

/// Stop the run of `point` in `dir` at `step`, as Ctrl-C would (checkpoint
/// written, status `interrupted`), as a sweep would have run it.
fn interrupt_point_at(point: &SweepPoint, dir: &Path, step: u64) {
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("scenario.ron"), point.scenario.resolved_ron()).unwrap();
    let mut sim = grains::sim::Simulation::new(
        &point.scenario,
        &grains::sim::SimOptions {
            threads: 1,
            out_dir: Some(dir.to_path_buf()),
            ..Default::default()
        },
    )
    .unwrap();
    let m = sim.run_to_step(Some(dir), step).unwrap();
    assert_eq!(m.status, "interrupted");
}

/// The CSV outputs of a run folder, by name.
fn csvs(dir: &Path) -> Vec<(String, String)> {
    let mut v: Vec<(String, String)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read_to_string(&p).unwrap(),
            )
        })
        .collect();
    v.sort();
    v
}

/// A point stopped half-way through its measurement is resumed by the next
/// sweep from its checkpoint, and its outputs are, byte for byte, those of
/// the same point run without a stop; a point whose checkpoint is damaged
/// is refused with the reason and run again from the start.
#[test]
fn sweep_resumes_an_interrupted_point_from_its_checkpoint() {
    let dir = temp_dir("resume_ck");
    let sw = tiny_sweep(&dir);
    let reference = dir.join("reference");
    let (opts, _) = recording(1, None);
    sweep::run(&sw, &reference, &opts).unwrap();
    let meta = |d: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("meta.json")).unwrap()).unwrap()
    };
    let out = dir.join("out");
    for k in [1, 2] {
        let p = &sw.points[k];
        let m = meta(&reference.join(&p.label));
        let (steps, shear) = (
            m["steps"].as_u64().unwrap(),
            m["shear_steps"].as_u64().unwrap(),
        );
        // a quarter of the shear steps before the end: inside the measurement
        interrupt_point_at(p, &out.join(&p.label), steps - shear / 4);
        assert_eq!(point_state(&out.join(&p.label), p), "interrupted");
    }
    let ck = out.join(&sw.points[2].label).join("checkpoint.bin");
    let mut bytes = std::fs::read(&ck).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x40;
    std::fs::write(&ck, bytes).unwrap();

    let (opts, events) = recording(1, None);
    let t = sweep::run(&sw, &out, &opts).unwrap();
    let ev = events.lock().unwrap().clone();
    assert_eq!(
        kinds(&ev),
        [
            "finish 1 completed",
            "finish 2 completed",
            "finish 3 completed",
            "restart 3",
            "resume 2",
            "start 1",
            "start 3"
        ]
    );
    let step = ev
        .iter()
        .find_map(|e| match e {
            SweepEvent::Resumed { step, .. } => Some(*step),
            _ => None,
        })
        .unwrap();
    let m = meta(&reference.join(&sw.points[1].label));
    assert_eq!(
        step,
        m["steps"].as_u64().unwrap() - m["shear_steps"].as_u64().unwrap() / 4
    );
    let reason = ev
        .iter()
        .find_map(|e| match e {
            SweepEvent::Restarted { reason, .. } => Some(reason.clone()),
            _ => None,
        })
        .unwrap();
    assert!(reason.contains("checkpoint"), "{reason}");
    for p in &sw.points {
        let (a, b) = (csvs(&reference.join(&p.label)), csvs(&out.join(&p.label)));
        assert!(
            a.len() >= 3,
            "{:?}",
            a.iter().map(|x| &x.0).collect::<Vec<_>>()
        );
        assert_eq!(
            a.iter().map(|x| &x.0).collect::<Vec<_>>(),
            b.iter().map(|x| &x.0).collect::<Vec<_>>()
        );
        for ((name, x), (_, y)) in a.iter().zip(&b) {
            assert!(
                x == y,
                "{}: {name} differs from the uninterrupted run",
                p.label
            );
        }
    }
    let resumed = meta(&out.join(&sw.points[1].label));
    assert_eq!(resumed["sessions"].as_u64(), Some(2));
    assert_eq!(resumed["status"].as_str(), Some("completed"));
    assert_eq!(t.get(1, "status"), Some("completed"));
}

#[test]
fn tiny_sweep_runs_resumes_and_tabulates() {
    let dir = temp_dir("resume");
    let sw = tiny_sweep(&dir);
    let out = dir.join("out");

    // first run, interrupted as the second point starts: the first point
    // completes, the second ends interrupted, the third never starts
    let (opts, events) = recording(1, Some(2));
    let t = sweep::run(&sw, &out, &opts).unwrap();
    assert_eq!(
        kinds(&events.lock().unwrap()),
        [
            "finish 1 completed",
            "finish 2 interrupted",
            "start 1",
            "start 2"
        ]
    );
    let status: Vec<&str> = (0..3).map(|r| t.get(r, "status").unwrap()).collect();
    assert_eq!(status, ["completed", "interrupted", "missing"]);
    assert_eq!(
        point_state(&out.join(&sw.points[1].label), &sw.points[1]),
        "interrupted"
    );
    let first_meta = std::fs::read_to_string(out.join("speed=0.5/meta.json")).unwrap();

    // second run: the completed point is skipped, the interrupted one
    // resumes from the checkpoint written as it stopped, the third runs
    let (opts, events) = recording(1, None);
    let t = sweep::run(&sw, &out, &opts).unwrap();
    assert_eq!(
        kinds(&events.lock().unwrap()),
        [
            "finish 2 completed",
            "finish 3 completed",
            "resume 2",
            "skip 1",
            "start 3"
        ]
    );
    assert_eq!(
        std::fs::read_to_string(out.join("speed=0.5/meta.json")).unwrap(),
        first_meta,
        "the skipped point's run folder is untouched"
    );

    // the table: one row per point in order, the swept values, the status,
    // the run's scalars, the rheology scalars and time-series means
    assert_eq!(t.rows.len(), 3);
    let head: Vec<&str> = t.columns.iter().take(5).map(|s| s.as_str()).collect();
    assert_eq!(
        head,
        ["label", "walls.speed", "status", "message", "n_grains"]
    );
    for c in [
        "steps",
        "strain",
        "energy_closure",
        "prepare_gap",
        "wall_seconds",
        "gammadot_m",
        "gammadot_m_err",
        "P_mean",
        "Z_mean_err",
        "mu_c",
        "ts_gap",
        "ts_mu_top",
        "ts_ke_trans",
    ] {
        assert!(t.column(c).is_some(), "column {c} in {:?}", t.columns);
    }
    for (r, v) in ["0.5", "1.0", "1.5"].iter().enumerate() {
        assert_eq!(t.get(r, "label").unwrap(), format!("speed={v}"));
        assert_eq!(t.get(r, "walls.speed"), Some(*v));
        assert_eq!(t.get(r, "status"), Some("completed"));
        assert_eq!(t.number(r, "n_grains"), Some(60.0));
        assert!(t.number(r, "strain").unwrap() >= 0.15);
        let mu = t.number(r, "ts_mu_top").unwrap();
        assert!(mu > 0.05 && mu < 1.5, "mu_top = {mu}");
        assert_eq!(t.number(r, "mu_c"), Some(0.3));
    }
    // the file is the table, and every point folder can be rerun alone
    let text = std::fs::read_to_string(out.join("results.csv")).unwrap();
    assert_eq!(sweep::ResultsTable::from_csv(&text).unwrap(), t);
    assert!(out.join("sweep.ron").exists());
    for p in &sw.points {
        let l = LoadedScenario::from_file(&out.join(&p.label).join("scenario.ron")).unwrap();
        assert_eq!(l.scenario, p.scenario.scenario);
    }

    // third run: everything skipped
    let (opts, events) = recording(2, None);
    let t3 = sweep::run(&sw, &out, &opts).unwrap();
    assert_eq!(
        kinds(&events.lock().unwrap()),
        ["skip 1", "skip 2", "skip 3"]
    );
    assert_eq!(t3, t);

    // a changed scenario makes the folders stale: rerun, not skipped
    let changed = sweep::from_str(
        &std::fs::read_to_string(dir.join("speeds.ron"))
            .unwrap()
            .replace("0.1)", "0.2)"),
        "changed",
        &dir,
        "x",
    )
    .unwrap();
    assert_eq!(
        point_state(&out.join("speed=0.5"), &changed.points[0]),
        "stale"
    );
    let t = collect(&changed, &out, &Default::default());
    assert_eq!(t.get(0, "status"), Some("stale"));
    assert_eq!(
        t.get(0, "steps"),
        Some(""),
        "a stale run's values are left out"
    );
}

#[test]
fn jobs_do_not_change_the_table() {
    let dir = temp_dir("jobs");
    let sw = tiny_sweep(&dir);
    let (o1, _) = recording(1, None);
    let (o2, e2) = recording(2, None);
    let t1 = sweep::run(&sw, &dir.join("j1"), &o1).unwrap();
    let t2 = sweep::run(&sw, &dir.join("j2"), &o2).unwrap();
    assert_eq!(kinds(&e2.lock().unwrap()).len(), 6);
    assert!(t1.column("wall_seconds").is_some());
    assert_eq!(
        t1.without(WALL_TIME_COLUMNS),
        t2.without(WALL_TIME_COLUMNS),
        "--jobs 2 and --jobs 1 give the same table"
    );
    for r in 0..3 {
        assert_eq!(t1.get(r, "status"), Some("completed"));
    }
}

#[test]
fn programmatic_sweep_through_the_same_runner() {
    let dir = temp_dir("prog");
    let base = LoadedScenario::from_str(TINY, "tiny").unwrap();
    let points: Vec<SweepPoint> = [("a", "0.5"), ("b", "2.0")]
        .iter()
        .map(|(label, v)| {
            let l = set_fields(&base, &[("walls.speed", v)], label).unwrap();
            SweepPoint::new(*label, vec![("V".to_string(), v.to_string())], l)
        })
        .collect();
    let sw = Sweep::from_points("prog", points.clone()).unwrap();
    let (opts, _) = recording(2, None);
    let t = sweep::run(&sw, &dir, &opts).unwrap();
    assert_eq!(t.columns[..3], ["label", "V", "status"]);
    assert_eq!(t.get(1, "V"), Some("2.0"));
    assert_eq!(t.get(1, "status"), Some("completed"));
    assert!(!dir.join("sweep.ron").exists(), "no sweep file to copy");

    let mut dup = points.clone();
    dup[1].label = "a".into();
    let e = Sweep::from_points("prog", dup).unwrap_err();
    assert_eq!(e.field(), Some("points[1].label"));
    let mut bad = points;
    bad[0].label = "../x".into();
    assert!(Sweep::from_points("prog", bad).is_err());
}

#[test]
fn slurm_script_runs_each_point_and_collects_the_same_table() {
    let dir = temp_dir("slurm");
    let sw = tiny_sweep(&dir);
    // reference: in process
    let (o, _) = recording(1, None);
    let reference = sweep::run(&sw, &dir.join("local"), &o).unwrap();

    // one point already completed in the SLURM folder: left out of the array
    let out = dir.join("slurm");
    let only_first = Sweep::from_points("speeds", vec![sw.points[0].clone()]).unwrap();
    sweep::run(&only_first, &out, &o).unwrap();
    let before = collect(&sw, &out, &Default::default());
    assert_eq!(before.get(1, "status"), Some("missing"));
    // the third point stopped half-way through its measurement: its task
    // resumes it from the checkpoint
    let third = out.join(&sw.points[2].label);
    let m: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            dir.join("local")
                .join(&sw.points[2].label)
                .join("meta.json"),
        )
        .unwrap(),
    )
    .unwrap();
    let stop_at = m["steps"].as_u64().unwrap() - m["shear_steps"].as_u64().unwrap() / 4;
    interrupt_point_at(&sw.points[2], &third, stop_at);

    let opts = sweep::slurm::SlurmOptions {
        partition: Some("debug".into()),
        time: "00:05:00".into(),
        binary: PathBuf::from(env!("CARGO_BIN_EXE_grains")),
        extra: vec!["--mem=100M".into()],
        max_running: Some(1),
    };
    let w = sweep::slurm::write(&sw, &out, &opts).unwrap();
    assert_eq!(w.tasks, 2);
    assert_eq!(w.labels, ["speed=1.0", "speed=1.5"]);
    let script = std::fs::read_to_string(&w.script).unwrap();
    for line in [
        "#SBATCH --array=0-1%1\n",
        "#SBATCH --cpus-per-task=1",
        "#SBATCH --time=00:05:00",
        "#SBATCH --partition=debug",
        "#SBATCH --mem=100M",
        "  'speed=1.0'",
    ] {
        assert!(script.contains(line), "{line} in\n{script}");
    }
    let abs = Path::new(env!("CARGO_BIN_EXE_grains"))
        .canonicalize()
        .unwrap();
    assert!(
        script.contains(&format!("GRAINS=${{GRAINS_BIN:-'{}'}}", abs.display())),
        "{script}"
    );
    assert!(script.contains(&format!(
        "--output={}/logs/%A_%a.out",
        out.canonicalize().unwrap().display()
    )));
    // every remaining point's scenario is in its folder; the second has no
    // run yet, the interrupted third keeps its run and checkpoint
    for p in &sw.points[1..] {
        let d = out.join(&p.label);
        assert_eq!(
            LoadedScenario::from_file(&d.join("scenario.ron"))
                .unwrap()
                .scenario,
            p.scenario.scenario
        );
    }
    assert!(!out.join(&sw.points[1].label).join("meta.json").exists());
    assert_eq!(point_state(&third, &sw.points[2]), "interrupted");
    assert!(third.join("checkpoint.bin").exists());
    // run the array's tasks by hand, as SLURM would
    for k in 0..w.tasks {
        let st = std::process::Command::new("bash")
            .arg(&w.script)
            .env("SLURM_ARRAY_TASK_ID", k.to_string())
            .env("GRAINS_CACHE", "off")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&st.stderr);
        assert!(st.status.success(), "{err}");
        assert_eq!(
            err.contains(&format!(
                "resuming {} at step {stop_at}",
                third.canonicalize().unwrap().display()
            )),
            k == 1,
            "task {k}: {err}"
        );
    }
    // the resumed point's outputs are those of the uninterrupted local run
    let (a, b) = (
        csvs(&dir.join("local").join(&sw.points[2].label)),
        csvs(&third),
    );
    assert_eq!(a, b);
    let t = collect(&sw, &out, &Default::default());
    assert_eq!(
        t.without(WALL_TIME_COLUMNS),
        reference.without(WALL_TIME_COLUMNS)
    );
    // nothing left: no script
    let w = sweep::slurm::write(&sw, &out, &opts).unwrap();
    assert_eq!(w.tasks, 0);
    assert!(!w.script.exists());
}

/// The sweep files shipped in `scenarios/` (`*.sweep.ron`) expand into valid points.
#[test]
fn shipped_sweeps_expand() {
    let mut n = 0;
    for e in std::fs::read_dir(scenarios_dir()).unwrap().flatten() {
        let p = e.path();
        if p.to_string_lossy().ends_with(".sweep.ron") {
            let sw = sweep::load(&p).unwrap_or_else(|e| panic!("{e}"));
            assert!(!sw.points.is_empty(), "{}", p.display());
            n += 1;
        }
    }
    assert!(n >= 1, "an example sweep in scenarios/");
    let sw = sweep::load(&scenarios_dir().join("wall_speed.sweep.ron")).unwrap();
    let v: Vec<f64> = sw
        .points
        .iter()
        .map(|p| p.scenario.scenario.walls.speed)
        .collect();
    assert_eq!(v, [0.25, 0.5, 1.0]);
    assert_eq!(sw.points[0].label, "speed=0.25");
}

#[test]
fn failed_and_erroring_points_are_reported_and_rerun() {
    let dir = temp_dir("failed");
    std::fs::write(dir.join("tiny.ron"), TINY).unwrap();
    let path = dir.join("bad_points.ron");
    std::fs::write(
        &path,
        r#"(
    base: "tiny.ron",
    combine: Zip,
    vary: [
        ("watchdog.max_overlap", [0.1, 1e-9, 0.1]),
        ("plugins", [[], [], [(name: "no_such_plugin")]]),
    ],
)"#,
    )
    .unwrap();
    let sw = sweep::load(&path).unwrap();
    let out = dir.join("out");
    for pass in 0..2 {
        let (opts, events) = recording(2, None);
        let t = sweep::run(&sw, &out, &opts).unwrap();
        let status: Vec<&str> = (0..3).map(|r| t.get(r, "status").unwrap()).collect();
        assert_eq!(status, ["completed", "failed", "error"]);
        assert!(
            t.get(1, "message").unwrap().contains("overlap"),
            "{:?}",
            t.get(1, "message")
        );
        assert!(
            t.get(2, "message")
                .unwrap()
                .contains("unknown plugin `no_such_plugin`")
        );
        let k = kinds(&events.lock().unwrap());
        if pass == 0 {
            assert_eq!(k.len(), 6, "{k:?}");
        } else {
            // the completed point is skipped, the failed ones run again
            assert_eq!(
                k,
                [
                    "finish 2 failed",
                    "finish 3 error",
                    "skip 1",
                    "start 2",
                    "start 3"
                ]
            );
        }
    }
}

#[test]
fn command_line_collect_reports_missing_points() {
    let dir = temp_dir("collect");
    std::fs::write(dir.join("tiny.ron"), TINY).unwrap();
    let path = dir.join("two.ron");
    std::fs::write(
        &path,
        r#"(name: "two", base: "tiny.ron", vary: [("seed", [1, 2])])"#,
    )
    .unwrap();
    let out = dir.join("out");
    let run = |args: &[&str]| {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_grains"))
            .env("GRAINS_CACHE", "off")
            .arg("sweep")
            .arg(&path)
            .arg("--out")
            .arg(&out)
            .args(args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let err = run(&["--collect"]);
    assert!(err.contains("collected 0 of 2 points completed"), "{err}");
    assert!(
        err.contains("not completed: seed=1 (missing), seed=2 (missing)"),
        "{err}"
    );
    let t =
        sweep::ResultsTable::from_csv(&std::fs::read_to_string(out.join("results.csv")).unwrap())
            .unwrap();
    assert_eq!(t.rows.len(), 2);
    assert_eq!(t.get(1, "status"), Some("missing"));
    // run one point by hand from its scenario, as a SLURM task would
    let err = run(&["--slurm", "--time", "00:01:00"]);
    assert!(err.contains("2 of 2 points to run"), "{err}");
    let st = std::process::Command::new(env!("CARGO_BIN_EXE_grains"))
        .env("GRAINS_CACHE", "off")
        .arg("run")
        .arg(out.join("seed=2/scenario.ron"))
        .arg("--out")
        .arg(out.join("seed=2"))
        .output()
        .unwrap();
    assert!(st.status.success());
    let err = run(&["--collect"]);
    assert!(err.contains("collected 1 of 2 points completed"), "{err}");
    assert!(err.contains("not completed: seed=1 (missing)"), "{err}");
    // the sweep itself then runs only the other point, with progress lines
    let err = run(&["--jobs", "1"]);
    assert!(
        err.contains("[2/2] skip   seed=2 (completed earlier)"),
        "{err}"
    );
    assert!(err.contains("[1/2] start  seed=1"), "{err}");
    assert!(err.contains("[1/2] finish seed=1: completed in"), "{err}");
    assert!(err.contains("2 of 2 points completed"), "{err}");
    // --sbatch takes a value starting with `-` (as --help and docs/sweeps.md
    // say), --jobs limits the array's tasks, and the script's binary can be
    // replaced by $GRAINS_BIN or grains on PATH on another machine
    let _ = std::fs::remove_dir_all(&out);
    let err = run(&["--slurm", "--sbatch", "--mem=2G", "--jobs", "3"]);
    assert!(err.contains("2 of 2 points to run"), "{err}");
    let script = std::fs::read_to_string(out.join("sweep.sbatch")).unwrap();
    assert!(script.contains("\n#SBATCH --mem=2G\n"), "{script}");
    assert!(script.contains("\n#SBATCH --array=0-1%3\n"), "{script}");
    assert!(script.contains("GRAINS=${GRAINS_BIN:-'"), "{script}");
    // the binary lines, run by bash with a GRAINS_BIN that is not there:
    // the script falls back to PATH and says so when nothing is found
    let lines: String = script
        .lines()
        .skip_while(|l| !l.starts_with("GRAINS="))
        .take(3)
        .collect::<Vec<_>>()
        .join("\n");
    let sh = std::process::Command::new("bash")
        .arg("-c")
        .arg(format!("set -euo pipefail\n{lines}\necho \"$GRAINS\""))
        .env("GRAINS_BIN", "/nonexistent/grains")
        .env("PATH", "/usr/bin:/bin")
        .output()
        .unwrap();
    assert_eq!(sh.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&sh.stderr).contains("set GRAINS_BIN"));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_grains"))
        .args(["sweep"])
        .arg(&path)
        .arg("--out")
        .arg(&out)
        .args(["--slurm", "--jobs", "3", "--max-running", "2"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("disagree"));
}
