//! Walls of any profile (issue 17 point 3): today's glued-grain walls are
//! bit-identical to main; a disk on a moving flat frictional wall picks up
//! the rolling speed at the Coulomb acceleration; a flat frictionless wall
//! transmits no shear where glued grains transmit μP; sinusoidal walls hold
//! P_w without letting grains through, and a rougher one transmits more
//! shear; a profiled cell closes its energy budget and resumes bit for
//! bit; every bad declaration gets its positioned error.

mod common;
use common::*;
use glam::DVec2;
use grains::wall_profile::{ProfileContacts, WallProfiles};
use grains::walls::WallBody;
use grains::{GrainsError, LoadedScenario, SimOptions, Simulation};

fn fresh_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("grains-wallprof-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn opts(dir: &std::path::Path, threads: usize) -> SimOptions {
    SimOptions {
        threads,
        out_dir: Some(dir.to_path_buf()),
        ..Default::default()
    }
}

/// FNV-1a, 64 bits.
fn fnv(b: &[u8]) -> u64 {
    b.iter().fold(0xcbf29ce484222325, |h, &x| {
        (h ^ x as u64).wrapping_mul(0x100000001b3)
    })
}

fn load(src: &str, name: &str) -> LoadedScenario {
    LoadedScenario::from_str(src, name).unwrap_or_else(|e| panic!("{e}"))
}

/// The reference run of [`glued_grain_walls_are_bit_identical_to_main`]: a
/// small frictional cell with glued-grain walls (the default profile), a
/// pressure step, buffer layers and the energy, profile and VTK outputs.
const GRAINS_REF: &str = r#"(
    name: "grains_walls_reference",
    seed: 5,
    grains: (count: 250, polydispersity: 0.2),
    cell: (width: 14.0),
    contact: (friction: 0.5),
    walls: (speed: 0.7, pressure_steps: [(at_strain: 0.01, pressure: 1.2)]),
    run: (max_prepare_time: 2.0, warmup_strain: 0.02, steady: None, strain: 1.0),
    forcing: [BufferLayers(amplitude: 0.1, thickness: 3.0, sigma: 1.0)],
    observables: [
        TimeSeries(every: 100),
        EnergyBudget(every: 100),
        Profiles(every: 100, bin_width: 1.0),
        Snapshots(every: 2000, formats: [Vtk]),
    ],
)"#;

/// `Grains` (the default) runs exactly main's code: the files of
/// [`GRAINS_REF`] stopped at step 4000 hash to what main wrote
/// (`grains run FILE --max-steps 4000 --no-cache --threads 1`, FILE holding
/// that text): the series, the profiles and the frame of step 4000, whose
/// VTK arrays hold every bit of every position and velocity; the resolved
/// scenario is main's too (no profile field written). No profile plugin or
/// system is scheduled. The reference was main at aca92e6 until the
/// disk–disk kernel kept the tangential spring as a scalar along the
/// tangent (2026-12-22, `docs/performance.md`): the same contact model with
/// different rounding, so the trajectories differ in their last bits and
/// the hashes (all but the scenario's) are since those of that kernel.
#[test]
fn glued_grain_walls_are_bit_identical_to_main() {
    let l = load(GRAINS_REF, "grains_walls_reference.ron");
    let d = fresh_dir("grains-ref");
    let mut sim = Simulation::new(&l, &opts(&d, 1)).unwrap();
    assert!(!sim.plugins.iter().any(|p| p == "wall_profile"));
    assert!(
        !sim.systems
            .iter()
            .any(|s| s.system.contains("profile_contact"))
    );
    sim.run_to_step(Some(&d), 4000).unwrap();
    for (f, h) in [
        ("scenario.ron", 0x3881f9291f826ed8u64),
        ("timeseries.csv", 0xc3dc15fa96f81b50),
        ("energy.csv", 0xb4c1346b27ff4ecd),
        ("profiles.csv", 0xbaeabc9231985724),
        ("snapshots/grains_0000004000.vtu", 0x32e49b8abb756d63),
    ] {
        let got = fnv(&std::fs::read(d.join(f)).unwrap());
        eprintln!("{f}: {got:#x}");
        assert_eq!(got, h, "{f}: {got:#x} against main's {h:#x}");
    }
}

/// One disk (d = 1, density 1) resting under a gravity-like body force g
/// on a flat frictional bottom wall, the top wall far away (its piston
/// needs ~7 time units to come down 30 d; the test lasts ~1). Stepped by
/// hand, the cell stays in its preparation phase: the step is
/// `prepare_dt_over_tc`.
fn disk_on_flat_wall(mu: f64) -> (Simulation, f64) {
    let g = 1.0;
    let src = format!(
        r#"(
        grains: (count: 1, polydispersity: 0.0),
        cell: (width: 10.0),
        contact: (friction: {mu}),
        walls: (speed: 0.0, servo: Top, profile: Flat),
        time: (dt_over_tc: 0.01, prepare_dt_over_tc: Some(0.01)),
        forcing: [Zone(direction: Z, amplitude: {a}, anchor: Center, profile: Uniform)],
        observables: [],
    )"#,
        a = -g
    );
    let l = load(&src, "disk.ron");
    let m = std::f64::consts::PI / 4.0;
    // the overlap of static equilibrium, m g = k_n δ
    let kn = l.scenario.contact.stiffness;
    let grains = vec![disk(DVec2::new(5.0, 0.5 - m * g / kn), DVec2::ZERO, 1.0)];
    let sim = Simulation::from_packing(
        &l,
        &grains,
        [0.0, 31.0],
        &SimOptions {
            threads: 1,
            ..Default::default()
        },
    )
    .unwrap();
    (sim, g)
}

fn set_bottom_speed(sim: &mut Simulation, v: f64) {
    let mut q = sim.world.query::<&mut WallBody>();
    for mut w in q.iter_mut(&mut sim.world) {
        if w.bottom {
            w.vx = v;
        }
    }
}

/// The bottom wall starts moving at V under a resting disk: Coulomb
/// friction μ m g drives it, a = μ g and ω̇ r = 2 μ g (I = m r²/2), so the
/// contact point's speed v + ω r reaches V at t* = V/(3 μ g) and the disk
/// then rolls at v = V/3, ω r = 2V/3. The fitted acceleration over the
/// sliding phase and the rolling speeds (means over the rolling phase)
/// are within 1 % (the normal force is m g within the settled dashpot's
/// residue, and the spring's sticking onset lasts ~√(m/k_t) ≈ 0.03 of t*);
/// t* within 2 % (the onset and the end of slip are resolved to a few
/// spring times).
#[test]
fn a_disk_on_a_moving_flat_wall_picks_up_its_speed() {
    let mu = 0.4;
    let (mut sim, g) = disk_on_flat_wall(mu);
    // settle at rest (the dashpot damps the contact in a few t_c)
    sim.steps(2_000);
    let v_wall = 0.5;
    set_bottom_speed(&mut sim, v_wall);
    let dt = sim.clock().dt;
    let t_star = v_wall / (3.0 * mu * g);
    let n = (2.0 * t_star / dt) as usize;
    let (mut ts, mut vs) = (Vec::new(), Vec::new());
    let (mut roll_v, mut roll_w, mut roll_n) = (0.0, 0.0, 0.0);
    let mut t_slip_end = None;
    for k in 1..=n {
        sim.step();
        let st = sim.store();
        let t = k as f64 * dt;
        let (v, w, r) = (st.vel[0].x, st.omega[0], st.radius[0]);
        if t > 0.1 * t_star && t < 0.9 * t_star {
            ts.push(t);
            vs.push(v);
        }
        if t > 1.2 * t_star {
            roll_v += v;
            roll_w += w * r;
            roll_n += 1.0;
        }
        if t_slip_end.is_none() && v + w * r >= v_wall * (1.0 - 1e-3) {
            t_slip_end = Some(t);
        }
    }
    let mt = ts.iter().sum::<f64>() / ts.len() as f64;
    let mv = vs.iter().sum::<f64>() / vs.len() as f64;
    let a = ts
        .iter()
        .zip(&vs)
        .map(|(t, v)| (t - mt) * (v - mv))
        .sum::<f64>()
        / ts.iter().map(|t| (t - mt) * (t - mt)).sum::<f64>();
    let st = sim.store();
    // the rolling phase's means: the stuck tangential spring, loaded to
    // μ m g when the slip ends, oscillates about zero force (k_t has no
    // dashpot), so the speeds oscillate about the rolling ones
    let (v, wr) = (roll_v / roll_n, roll_w / roll_n);
    let t_end = t_slip_end.unwrap();
    eprintln!(
        "a = {a:.6} (μg = {:.6}), slip ends at {t_end:.5} (t* = {t_star:.5}), ⟨v⟩ = {v:.6} (V/3 = {:.6}), ⟨ωr⟩ = {wr:.6} (2V/3)",
        mu * g,
        v_wall / 3.0,
    );
    assert!((a - mu * g).abs() < 0.01 * mu * g, "a = {a}");
    assert!((t_end - t_star).abs() < 0.02 * t_star, "t = {t_end}");
    assert!((v - v_wall / 3.0).abs() < 0.01 * v_wall / 3.0, "v = {v}");
    assert!((wr - 2.0 * v_wall / 3.0).abs() < 0.01 * v_wall, "ωr = {wr}");
    // the disk stays on the wall, at the static overlap
    assert!((st.pos[0].y - 0.5).abs() < 1e-3);
}

/// A small sheared cell (200 frictional grains, μ_p = 0.4) between walls
/// of `profile`, run to its end: its `meta.json` walls block.
fn sheared_cell(walls: &str, name: &str) -> (grains::sim::Meta, f64) {
    let src = format!(
        r#"(
        name: "{name}",
        seed: 2,
        grains: (count: 200, polydispersity: 0.2),
        cell: (width: 12.0),
        walls: (speed: 0.5, {walls}),
        run: (max_prepare_time: 20.0, warmup_strain: 0.5, steady: None, strain: 1.5),
        forcing: [],
        observables: [],
    )"#
    );
    let l = load(&src, name);
    let d = fresh_dir(name);
    let mut sim = Simulation::new(&l, &opts(&d, 1)).unwrap();
    let m = sim.run_to_end(Some(&d)).unwrap();
    assert_eq!(m.status, "completed", "{name}");
    let worst = sim
        .world
        .get_resource::<ProfileContacts>()
        .map_or(0.0, |p| p.max_overlap);
    (m, worst)
}

fn ratio(m: &grains::sim::Meta) -> (f64, f64, [f64; 2], [f64; 2]) {
    let w = m.walls.unwrap().measure.unwrap();
    let (b, t) = (w.bottom, w.top);
    (
        0.5 * (b.tau_mean / b.sigma_mean + t.tau_mean / t.sigma_mean),
        0.5 * (b.sigma_mean + t.sigma_mean),
        [b.sigma_mean, t.sigma_mean],
        [b.unloaded_fraction, t.unloaded_fraction],
    )
}

/// A flat frictionless wall's force on a grain is along z: it transmits no
/// shear (|τ_w| below 1e-9 P_w, rounding), and the grains slide on it,
/// while glued-grain walls in the same cell transmit τ ≈ μ P (the cell's
/// effective friction, 0.2–0.45 for μ_p = 0.4; measured 0.287). The servo
/// holds P_w either way (within 3 %, see the sinusoid test; measured 1.0000
/// and 1.0017).
#[test]
fn a_flat_frictionless_wall_transmits_no_shear_where_glued_grains_do() {
    let (flat, _) = sheared_cell("profile: Flat, profile_friction: Some(0.0)", "flat0");
    let (glued, _) = sheared_cell("", "glued");
    let (rf, sf, ..) = ratio(&flat);
    let (rg, sg, ..) = ratio(&glued);
    eprintln!("flat frictionless: τ/P = {rf:.3e}, σ = {sf:.4}; glued: τ/P = {rg:.4}, σ = {sg:.4}");
    assert!(rf.abs() < 1e-9, "flat frictionless τ/P = {rf}");
    assert!(rg > 0.2 && rg < 0.45, "glued τ/P = {rg}");
    assert!((sf - 1.0).abs() < 0.03 && (sg - 1.0).abs() < 0.03);
}

/// Sinusoidal walls (frictionless contacts, so that only the geometry
/// grips): no grain penetrates them (the largest grain–wall overlap over
/// the run stays below 2 % of a diameter, the order of the grain–grain
/// overlaps at k_n/P = 1e4, where m̄ g-like forces give ~1e-4 d and the
/// collisions ~1e-3–1e-2 d; measured 2.8e-3 and 3.3e-3), both walls hold
/// P_w (⟨σ⟩ within 3 %: the dashpot servo's mean error is c Δz / T for a
/// wall that ends Δz from where it began, c ≈ 1.8, Δz ~ 0.2 d of gap
/// fluctuation, T ≈ 25 time units of measurement, so ~1.5 %; measured
/// within 1.8 %; unloaded under 1 % of the samples, measured 0), and the
/// rougher profile (A/λ = 0.125) transmits more shear than the smoother
/// one (A/λ = 0.025) by more than 0.05 in τ/P: a wavier wall's normal
/// forces lean against the flow more (measured 0.30 against 0.074).
#[test]
fn sinusoidal_walls_hold_pressure_and_rougher_ones_grip_more() {
    let mut r = Vec::new();
    for (a, name) in [(0.1, "smooth"), (0.5, "rough")] {
        let (m, worst) = sheared_cell(
            &format!(
                "profile: Sinusoid(amplitude: {a}, wavelength: 4.0), profile_friction: Some(0.0)"
            ),
            name,
        );
        let (tau, _, sigma, unloaded) = ratio(&m);
        eprintln!(
            "A = {a}: τ/P = {tau:.4}, σ = {sigma:?}, unloaded {unloaded:?}, max overlap {worst:.4e} d"
        );
        for s in sigma {
            assert!((s - 1.0).abs() < 0.03, "{name}: σ = {s}");
        }
        for u in unloaded {
            assert!(u < 0.01, "{name}: unloaded {u}");
        }
        assert!(worst > 0.0 && worst < 0.02, "{name}: overlap {worst}");
        r.push(tau);
    }
    assert!(r[1] > r[0] + 0.05, "rough {} vs smooth {}", r[1], r[0]);
}

/// Every grain is on the grains' side of both profiles (a heightfield:
/// above the bottom line and below the top one at its x).
fn all_inside(sim: &mut Simulation) -> bool {
    let profiles = sim.world.resource::<WallProfiles>().clone();
    let (b, t) = sim.walls().unwrap();
    let st = sim.store();
    (0..st.len()).all(|k| {
        [(&b, 1.0), (&t, -1.0)].iter().all(|(w, s)| {
            let Some(g) = &profiles.0[usize::from(!w.bottom)] else {
                return true;
            };
            let u = (st.pos[k].x - w.x_shift).rem_euclid(st.width);
            let h = s * (st.pos[k].y - w.z);
            // the line's height at u
            (0..g.len()).all(|i| {
                let c = g.image(i, DVec2::new(u, h));
                let (a, e) = (g.start[i], g.edge[i]);
                if e.x <= 0.0 || c.x < a.x || c.x > a.x + e.x {
                    return true;
                }
                h > a.y + e.y * (c.x - a.x) / e.x
            })
        })
    })
}

/// A sawtooth top wall over a polyline bottom wall, frictional: the
/// budget closes (< 1e-3 since shearing began, the bound of the bodies'
/// cells: the grain–profile springs' work, storage and dissipation are
/// booked like the bodies'; measured 2.9e-5), the grains
/// stay inside, and a run stopped mid-way on two threads and resumed on
/// one writes the same files, bit for bit, as the uninterrupted one-thread
/// run (the candidate pairs and their springs are checkpointed; the wall
/// sums are formed in a fixed order).
#[test]
fn a_profiled_cell_closes_its_energy_and_resumes_bit_identically() {
    let src = r#"(
        name: "profiled",
        seed: 9,
        grains: (count: 200, polydispersity: 0.2),
        cell: (width: 12.0),
        walls: (
            speed: 0.5,
            profile: Sawtooth(amplitude: 0.3, wavelength: 3.0),
            bottom_profile: Some(Polyline(points: [(0.0, 0.0), (1.5, 0.6), (3.0, 0.0), (6.0, 0.3), (9.0, -0.2), (12.0, 0.0)])),
        ),
        run: (max_prepare_time: 20.0, warmup_strain: 0.1, steady: None, strain: 0.3),
        forcing: [],
        observables: [TimeSeries(every: 100), EnergyBudget(every: 100), Snapshots(every: 5000, formats: [Vtk])],
    )"#;
    let l = load(src, "profiled.ron");
    let da = fresh_dir("profiled-full");
    let mut full = Simulation::new(&l, &opts(&da, 1)).unwrap();
    let m = full.run_to_end(Some(&da)).unwrap();
    assert_eq!(m.status, "completed");
    let closure = m.energy_closure.unwrap();
    let pc = full.world.resource::<ProfileContacts>().clone();
    eprintln!(
        "steps {}, closure {closure:.3e}, touching {}, rebuilds {}, max overlap {:.3e}",
        m.steps,
        pc.touching(),
        pc.rebuilds,
        pc.max_overlap
    );
    assert!(closure < 1e-3, "closure {closure}");
    assert!(pc.touching() > 5);
    assert!(all_inside(&mut full), "a grain went through a wall");
    // the outlines beside the frames
    let vtk = std::fs::read_to_string(da.join("snapshots/walls_0000005000.vtk")).unwrap();
    assert!(vtk.contains("DATASET POLYDATA") && vtk.contains("LINES 2 "));
    let db = fresh_dir("profiled-pieces");
    let at = m.steps / 2 + 7;
    let mut sim = Simulation::new(&l, &opts(&db, 2)).unwrap();
    assert_eq!(
        sim.run_to_step(Some(&db), at).unwrap().status,
        "interrupted"
    );
    drop(sim);
    let ck = db.join(grains::checkpoint::CHECKPOINT_FILE);
    let mut sim = Simulation::resume(&l, &ck, &opts(&db, 1)).unwrap();
    assert_eq!(sim.run_to_end(Some(&db)).unwrap().status, "completed");
    assert_eq!(*sim.world.resource::<ProfileContacts>(), pc);
    for f in [
        "timeseries.csv",
        "energy.csv",
        "snapshots/walls_0000005000.vtk",
    ] {
        assert!(
            std::fs::read(da.join(f)).unwrap() == std::fs::read(db.join(f)).unwrap(),
            "{f} differs after the resume"
        );
    }
}

/// The error a scenario with these `walls` gets.
fn walls_error(walls: &str, extra: &str) -> GrainsError {
    let src = format!("(\n  cell: (width: 12.0),\n  {extra}\n  walls: (\n    {walls},\n  ),\n)");
    match LoadedScenario::from_str(&src, "bad.ron") {
        Ok(_) => panic!("accepted: {walls}"),
        Err(e) => e,
    }
}

/// Every bad profile is a `GrainsError::Invalid` on its dotted field with
/// a line and column (exit status 2), never a panic; `grains check` exits
/// with 2 and names the field.
#[test]
fn bad_profiles_get_positioned_errors() {
    let cases: &[(&str, &str, &str)] = &[
        (
            "profile: Sinusoid(amplitude: 0.5, wavelength: 5.0)",
            "",
            "walls.profile.wavelength",
        ),
        (
            "profile: Sinusoid(amplitude: 0.0, wavelength: 4.0)",
            "",
            "walls.profile.amplitude",
        ),
        (
            "profile: Sinusoid(amplitude: -1.0, wavelength: 4.0)",
            "",
            "walls.profile.amplitude",
        ),
        (
            "profile: Sinusoid(amplitude: 0.5, wavelength: 4.0, segments: 2)",
            "",
            "walls.profile.segments",
        ),
        (
            "profile: Sawtooth(amplitude: 0.5, wavelength: 0.0)",
            "",
            "walls.profile.wavelength",
        ),
        (
            "profile: Sawtooth(amplitude: 0.5, wavelength: 24.0)",
            "",
            "walls.profile.wavelength",
        ),
        (
            "profile: Polyline(points: [(0.0, 0.0)])",
            "",
            "walls.profile.points",
        ),
        (
            "profile: Polyline(points: [(0.0, 0.0), (4.0, 1.0), (13.0, 0.0)])",
            "",
            "walls.profile.points[2]",
        ),
        (
            "profile: Polyline(points: [(0.0, 0.0), (-1.0, 1.0), (6.0, 0.0)])",
            "",
            "walls.profile.points[1]",
        ),
        (
            "profile: Polyline(points: [(0.0, 0.0), (4.0, 1.0), (8.0, 0.5), (12.0, 0.3)])",
            "",
            "walls.profile.points[3]",
        ),
        (
            "profile: Polyline(points: [(0.0, 0.0), (4.0, 1.0), (4.0, 1.0), (8.0, 0.0)])",
            "",
            "walls.profile.points[2]",
        ),
        (
            "profile: Polyline(points: [(0.0, 0.0), (4.0, 2.0), (4.0, 0.0), (2.0, 2.0), (7.0, 1.0)])",
            "",
            "walls.profile.points[0]",
        ),
        (
            "profile: Polyline(points: [(0.0, 0.0), (8.0, 1.0)])",
            "",
            "walls.profile.points[0]",
        ),
        (
            "profile: Sinusoid(amplitude: 0.5, wavelength: 1e-9)",
            "",
            "walls.profile.wavelength",
        ),
        (
            "profile: Sawtooth(amplitude: 0.5, wavelength: 1e-12)",
            "",
            "walls.profile.wavelength",
        ),
        (
            "profile: Sinusoid(amplitude: 0.5, wavelength: 4.0, segments: 4000000000)",
            "",
            "walls.profile.segments",
        ),
        (
            "profile: Sinusoid(amplitude: 1e300, wavelength: 4.0)",
            "",
            "walls.profile.amplitude",
        ),
        (
            "profile: Polyline(points: [(0.0, 0.0), (4.0, 1e9)])",
            "",
            "walls.profile.points[1]",
        ),
        (
            "profile: Flat, profile_friction: Some(-0.1)",
            "",
            "walls.profile_friction",
        ),
        ("profile_friction: Some(0.2)", "", "walls.profile_friction"),
        (
            "profile: Flat, profile_friction: Some(0.2)",
            "contact: (friction: 0.0),",
            "walls.profile_friction",
        ),
        (
            "profile: Flat, bottom_profile: Some(Sinusoid(amplitude: 0.5, wavelength: 7.0))",
            "",
            "walls.bottom_profile.wavelength",
        ),
    ];
    for (walls, extra, field) in cases {
        let e = walls_error(walls, extra);
        eprintln!("{walls}: {e}");
        assert_eq!(e.exit_code(), 2, "{e}");
        match &e {
            GrainsError::Invalid {
                field: f, position, ..
            } => {
                assert_eq!(f, field, "{walls}: {e}");
                assert!(position.line.is_some() && position.col.is_some(), "{e}");
            }
            other => panic!("{walls}: not a positioned field error: {other}"),
        }
    }
    // the line and column point at the field
    let e = walls_error("profile: Sinusoid(amplitude: 0.5, wavelength: 5.0)", "");
    assert!(e.to_string().contains("bad.ron:5:39"), "{e}");
    // an unknown profile is a syntax error with its position
    assert!(matches!(
        LoadedScenario::from_str("(walls: (profile: Wavy(amplitude: 1.0)))", "x"),
        Err(GrainsError::Syntax { .. })
    ));
    // the command line: exit status 2
    let dir = fresh_dir("bad");
    let path = dir.join("bad.ron");
    std::fs::write(
        &path,
        "(cell: (width: 12.0), walls: (profile: Sawtooth(amplitude: 0.5, wavelength: 5.0)))",
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_grains"))
        .arg("check")
        .arg(&path)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    eprintln!("grains check: {err}");
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("walls.profile.wavelength") && err.contains(":1:"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

/// The shipped scenario is accepted, and schedules the profile's contact
/// system once, after the grain–grain kernel.
#[test]
fn the_sinusoid_scenario_is_accepted() {
    let l = LoadedScenario::from_file(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/scenarios/wall_sinusoid.ron"
    )))
    .unwrap();
    let sim = Simulation::new(
        &l,
        &SimOptions {
            threads: 1,
            ..Default::default()
        },
    )
    .unwrap();
    let names: Vec<&str> = sim.systems.iter().map(|s| s.system.as_str()).collect();
    let k = names
        .iter()
        .position(|s| s.starts_with("contact_system"))
        .unwrap();
    let p = names
        .iter()
        .position(|s| s.starts_with("profile_contact_system"))
        .unwrap();
    assert!(p > k, "{names:?}");
    assert_eq!(sim.store().n_free, sim.store().len(), "no glued grain");
}

/// The steady-state test reads a profiled wall's stresses as a glued
/// wall's: a sinusoid-walled cell (frictional walls) gets a verdict, steady,
/// after at least the minimum warm-up and two windows (0.95 of it: the
/// windows are planned in steps at the gap when shearing starts, and a
/// dilating gap shortens them in strain by a few %), before the cap (10).
/// Seeds 1, 2, 3, 4, 5 were all steady, at strains 6.6, 5.6, 5.2, 9.0,
/// 5.7; this one is seed 3.
#[test]
fn a_profiled_cell_reaches_a_steady_verdict() {
    let src = r#"(
        name: "steady_profiled",
        seed: 3,
        grains: (count: 200, polydispersity: 0.2),
        cell: (width: 12.0),
        walls: (speed: 1.0, profile: Sinusoid(amplitude: 0.5, wavelength: 3.0)),
        run: (max_prepare_time: 20.0, warmup_strain: 0.5,
              steady: (window_strain: 0.5, max_warmup_strain: 10.0), strain: 0.5),
        forcing: [],
        observables: [],
    )"#;
    let l = load(src, "steady_profiled.ron");
    let mut sim = Simulation::new(
        &l,
        &SimOptions {
            threads: 1,
            ..Default::default()
        },
    )
    .unwrap();
    let m = sim.run_to_end(None).unwrap();
    let v = m.steady.expect("a verdict");
    eprintln!(
        "steady {} at strain {:.3} after {} windows",
        v.steady, v.strain, v.windows
    );
    assert!(v.steady, "{v:?}");
    assert!(v.strain >= 0.95 * 1.5 && v.strain < 10.0, "{}", v.strain);
}

/// The profile fields can be set like any field (`--set`, sweeps, the
/// study), though a resolved scenario of glued walls does not write them:
/// a sweep over the amplitude is a study of wall roughness.
#[test]
fn profile_fields_can_be_set() {
    let base = load("(cell: (width: 12.0), observables: [])", "base.ron");
    assert!(!base.resolved_ron().contains("profile"));
    let l = grains::scenario::set_fields(
        &base,
        &[
            ("walls.profile", "Sinusoid(amplitude: 0.2, wavelength: 4.0)"),
            ("walls.profile.amplitude", "0.3"),
            ("walls.bottom_profile", "Some(Flat)"),
        ],
        "set",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let w = &l.scenario.walls;
    assert_eq!(
        w.profile,
        grains::scenario::WallProfile::Sinusoid {
            amplitude: 0.3,
            wavelength: 4.0,
            segments: 32
        }
    );
    assert_eq!(w.bottom_profile, Some(grains::scenario::WallProfile::Flat));
    // a bad value set is the same positioned-by-field error
    let e = grains::scenario::set_fields(
        &base,
        &[("walls.profile", "Sawtooth(amplitude: 0.3, wavelength: 5.0)")],
        "set",
    )
    .unwrap_err();
    assert!(e.to_string().contains("walls.profile.wavelength"), "{e}");
}
