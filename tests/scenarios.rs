//! Scenario-based tests: every `tests/scenarios/NAME.ron` is run (short) and
//! checked against `NAME.expect.ron`. Add a pair of files to add a test.
//!
//! Checks (all optional but `prepare_converged`):
//! - `wall_stress_rel_tol`: |⟨σ_zz(top)⟩ − P_w| / P_w over the measurement;
//! - `antisymmetry_tol`: max over bins of |u(z) + u(−z)| / V (bins with grains);
//! - `wall_velocity_min`: the outermost bins with grains move with their wall: ±u/V ≥ this;
//! - `packing_fraction`: bulk φ (bins at least 3 d from the walls) within (lo, hi);
//! - `systems_present` / `systems_absent`: names in the scheduled systems;
//! - `energy_closure_max`: the energy budget closes since shearing began;
//! - `max_overlap`: the watchdog's overlap limit for the run (it checks every
//!   `watchdog.every` steps, and also stops on any non-finite value).
//!
//! Every run must end `completed`: a run the watchdog stops fails its test.

use grains::{LoadedScenario, SimOptions, Simulation};
use serde::Deserialize;

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
struct Expect {
    prepare_converged: bool,
    wall_stress_rel_tol: Option<f64>,
    antisymmetry_tol: Option<f64>,
    wall_velocity_min: Option<f64>,
    packing_fraction: Option<Vec<f64>>,
    systems_present: Vec<String>,
    systems_absent: Vec<String>,
    energy_closure_max: Option<f64>,
    max_overlap: Option<f64>,
}

fn run_one(path: &std::path::Path) -> Result<(), String> {
    let l = LoadedScenario::from_file(path).map_err(|e| e.to_string())?;
    let exp_path = path.with_extension("expect.ron");
    let exp: Expect = grains::scenario::ron_options()
        .from_str(&std::fs::read_to_string(&exp_path).map_err(|e| format!("{exp_path:?}: {e}"))?)
        .map_err(|e| format!("{exp_path:?}: {e}"))?;
    let mut l = l;
    if let Some(m) = exp.max_overlap {
        l.scenario.watchdog.max_overlap = m;
    }
    let mut sim = Simulation::new(
        &l,
        &SimOptions {
            threads: 1,
            ..Default::default()
        },
    )
    .map_err(|e| e.to_string())?;
    let names: Vec<String> = sim.systems.iter().map(|s| s.system.clone()).collect();
    for s in &exp.systems_present {
        if !names.contains(s) {
            return Err(format!("system {s} not scheduled: {names:?}"));
        }
    }
    for s in &exp.systems_absent {
        if names.contains(s) {
            return Err(format!("system {s} scheduled but should not be"));
        }
    }
    let meta = sim.run_to_end(None).map_err(|e| e.to_string())?;
    if meta.status != "completed" {
        return Err(format!("run ended {}: {:?}", meta.status, meta.failure));
    }
    let prep = meta.prepare.clone().unwrap();
    let mut report = format!(
        "{}: prepare {} steps, gap {:.3}",
        l.scenario.name, prep.steps, prep.gap
    );
    if exp.prepare_converged && !prep.converged {
        return Err(format!("preparation did not converge: {prep:?}"));
    }
    if let Some(max) = exp.energy_closure_max {
        let c = meta.energy_closure.ok_or("no energy budget")?;
        report += &format!(", energy closure {c:.2e}");
        if !(c < max) {
            return Err(format!("{report}: energy closure {c} above {max}"));
        }
    }
    let v = l.scenario.walls.speed;
    if let Some(tol) = exp.wall_stress_rel_tol {
        let ts = sim.timeseries().ok_or("no time series")?;
        let rows: Vec<_> = ts.phase_rows(2).collect();
        let mean = rows.iter().map(|r| r.sigma_top).sum::<f64>() / rows.len() as f64;
        // compare with the imposed P_w of the same rows (it may step during a run)
        let pw = rows.iter().map(|r| r.pressure).sum::<f64>() / rows.len() as f64;
        report += &format!(", <σ_top> = {mean:.4} (P_w {pw:.3})");
        if ((mean - pw) / pw).abs() > tol {
            return Err(format!("{report}: mean wall stress {mean} vs P_w {pw}"));
        }
    }
    let prof = sim.profiles().ok_or("no profiles")?;
    let (z, u, phi) = (prof.z(), prof.velocity(), prof.packing_fraction());
    let filled: Vec<usize> = (0..z.len())
        .filter(|&b| u[b].is_finite() && phi[b] > 0.3)
        .collect();
    if let Some(tol) = exp.antisymmetry_tol {
        let n = z.len();
        let mut worst: f64 = 0.0;
        for &b in &filled {
            let m = n - 1 - b; // mirror bin (bins are symmetric about 0)
            if u[m].is_finite() && phi[m] > 0.3 {
                worst = worst.max((u[b] + u[m]).abs() / v);
            }
        }
        report += &format!(", antisymmetry {worst:.3}");
        if worst > tol {
            return Err(format!("{report}: u(z) + u(-z) up to {worst} V"));
        }
    }
    if let Some(min) = exp.wall_velocity_min {
        let (lo, hi) = (filled[0], *filled.last().unwrap());
        report += &format!(", u_wall_bins = ({:.3}, {:.3})", u[lo], u[hi]);
        if -u[lo] / v < min || u[hi] / v < min {
            return Err(format!("{report}: grains at the walls do not follow them"));
        }
    }
    if let Some(r) = exp.packing_fraction {
        let (a, b) = (r[0], r[1]);
        let (zlo, zhi) = (z[filled[0]] + 3.0, z[*filled.last().unwrap()] - 3.0);
        let bulk: Vec<f64> = (0..z.len())
            .filter(|&k| z[k] > zlo && z[k] < zhi)
            .map(|k| phi[k])
            .collect();
        let m = bulk.iter().sum::<f64>() / bulk.len() as f64;
        report += &format!(", φ_bulk = {m:.4}");
        if m < a || m > b {
            return Err(format!("{report}: bulk packing fraction out of range"));
        }
    }
    eprintln!("{report}");
    Ok(())
}

#[test]
fn every_scenario_meets_its_expectations() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenarios");
    let mut failures = Vec::new();
    let mut n = 0;
    let mut entries: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    entries.sort();
    for p in entries {
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        if !name.ends_with(".ron") || name.ends_with(".expect.ron") {
            continue;
        }
        n += 1;
        if let Err(e) = run_one(&p) {
            failures.push(format!("{name}: {e}"));
        }
    }
    assert!(n >= 2, "no scenarios found in {dir:?}");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The default scenario and every scenario in `scenarios/` validate and build
/// (sweep files, `*.sweep.ron`, are checked in `tests/sweep.rs`).
#[test]
fn shipped_scenarios_are_valid() {
    let _ = LoadedScenario::builtin_default();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        if e.path().to_string_lossy().ends_with(".sweep.ron") {
            continue; // sweep files: tests/sweep.rs
        }
        if e.path().is_dir() {
            continue; // figures/: the figures' point sets, tests/figures.rs
        }
        let l = LoadedScenario::from_file(&e.path()).unwrap_or_else(|err| panic!("{err}"));
        Simulation::new(
            &l,
            &SimOptions {
                threads: 1,
                ..Default::default()
            },
        )
        .unwrap();
        // the resolved form parses back to the same scenario
        let back = LoadedScenario::from_str(&l.resolved_ron(), "resolved").unwrap();
        assert_eq!(back.scenario, l.scenario);
    }
}

/// The scenario example in README.md is valid.
#[test]
fn readme_example_is_valid() {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let start = readme.find("```ron").expect("a ron example") + 6;
    let end = start + readme[start..].find("```").unwrap();
    LoadedScenario::from_str(&readme[start..end], "README.md").unwrap_or_else(|e| panic!("{e}"));
}
