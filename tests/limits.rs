//! Limits checked before allocating (`grains::scenario::LimitsSpec`): each
//! refusal names the field that made the run large, at its position, and
//! how to raise the limit; raising it accepts the scenario; the resolved
//! scenario leaves default limits out; `grains check` prints the estimates.

use grains::{GrainsError, LoadedScenario};

fn refused(src: &str) -> (String, Option<usize>, String) {
    match LoadedScenario::from_str(src, "l.ron") {
        Ok(_) => panic!("accepted: {src}"),
        Err(e) => {
            assert_eq!(e.exit_code(), 2, "{e}");
            match &e {
                GrainsError::Invalid {
                    field, position, ..
                } => (field.clone(), position.col, e.to_string()),
                other => panic!("{other:?}"),
            }
        }
    }
}

#[test]
fn each_limit_names_its_field_and_can_be_raised() {
    // grains
    let (f, col, m) = refused("(grains: (count: 20000000))");
    assert_eq!((f.as_str(), col), ("grains.count", Some(11)), "{m}");
    assert!(m.contains("max_grains"), "{m}");
    let ok = "(grains: (count: 20000000), limits: (max_grains: 30000000, max_memory_mib: 100000, max_steps: 100000000000))";
    LoadedScenario::from_str(ok, "l.ron").expect("raised");
    // a column of 20 million grains 40 wide is 1.7e10 steps: the count is blamed
    let (f, _, m) = refused(
        "(grains: (count: 20000000), limits: (max_grains: 30000000, max_memory_mib: 100000))",
    );
    assert_eq!(f, "grains.count", "{m}");
    assert!(m.contains("max_steps"), "{m}");
    LoadedScenario::from_str(ok, "l.ron").expect("raised");
    // memory: 5 million grains fit the grain limit but not 1000 MiB
    let (f, _, m) = refused("(grains: (count: 5000000), limits: (max_memory_mib: 1000))");
    assert_eq!(f, "grains.count", "{m}");
    assert!(m.contains("MiB") && m.contains("max_memory_mib"), "{m}");
    // an in-memory series of 1.6e9 rows (within max_steps, above max_samples)
    let (f, _, m) =
        refused("(run: (strain: 1e4, steady: None), observables: [TimeSeries(every: 1)])");
    assert_eq!(f, "observables[0].every", "{m}");
    assert!(m.contains("max_samples"), "{m}");
    // 1.6e11 steps: the run is too long whatever its series, and the field
    // that asked for the steps is blamed before the series' rows
    let (f, _, m) =
        refused("(run: (strain: 1e6, steady: None), observables: [TimeSeries(every: 1)])");
    assert_eq!(f, "run.strain", "{m}");
    assert!(m.contains("max_steps"), "{m}");
    // bins of a profile against the cell
    let (f, _, m) = refused("(observables: [Profiles(bin_width: 1e-5)])");
    assert_eq!(f, "observables[0].bin_width", "{m}");
    assert!(m.contains("max_bins"), "{m}");
    let ok = "(observables: [Profiles(bin_width: 1e-5)], limits: (max_bins: 100000000))";
    LoadedScenario::from_str(ok, "l.ron").expect("raised");
    // rheology blocks
    let (f, _, m) = refused("(observables: [Rheology(blocks: 1000000000)])");
    assert_eq!(f, "observables[0].blocks", "{m}");
    // the Γ̇ grid of a tiny cut-off
    let (f, _, m) = refused("(observables: [ShearRateField(cutoff: 1e-6)])");
    assert_eq!(f, "observables[0].cutoff", "{m}");
    assert!(m.contains("max_cells"), "{m}");
    // the loose start's grid
    let (f, _, m) = refused(
        "(grains: (count: 9000000), cell: (initial_packing_fraction: 1e-3), limits: (max_grains: 100000000, max_memory_mib: 1000000))",
    );
    assert_eq!(f, "cell.initial_packing_fraction", "{m}");
    // steps
    let (f, _, m) = refused("(run: (strain: 1e9, steady: None), observables: [])");
    assert_eq!(f, "run.strain", "{m}");
    assert!(m.contains("max_steps"), "{m}");
    // the grids' cap cannot be lifted
    let (f, _, m) = refused("(limits: (max_cells: 1000000000000))");
    assert_eq!(f, "limits.max_cells", "{m}");
}

#[test]
fn walls_that_jump_a_grain_per_step_are_refused() {
    let (f, _, m) = refused("(walls: (speed: 1e6))");
    assert_eq!(f, "walls.speed", "{m}");
    assert!(m.contains("per step"), "{m}");
    // a soft contact makes dt long: the stiffness is the given field blamed
    let (f, _, m) = refused("(contact: (stiffness: 1e-9))");
    assert_eq!(f, "contact.stiffness", "{m}");
    // a still wall moves nothing
    LoadedScenario::from_str("(walls: (speed: 0.0))", "l.ron").expect("valid");
}

#[test]
fn time_scales_that_overflow_blame_the_given_field() {
    // issue 15: `walls: (pressure: 1e308)` blamed `time` at "(default)"
    let (f, col, m) = refused("(walls: (pressure: 1e308))");
    assert_eq!((f.as_str(), col), ("walls.pressure", Some(10)), "{m}");
    assert!(m.contains("contact.stiffness = 1e4 (default)"), "{m}");
    // of two given inputs, the one farther from its default
    let (f, _, m) = refused("(contact: (stiffness: 1e300), walls: (pressure: 1e10))");
    assert_eq!(f, "contact.stiffness", "{m}");
}

#[test]
fn duplicated_observables_and_plugins_are_refused_at_the_second() {
    let src = "(observables: [Profiles(every: 10), TimeSeries(every: 5), Profiles(every: 20)])";
    let (f, col, m) = refused(src);
    assert_eq!(f, "observables[2]", "{m}");
    assert_eq!(
        col,
        Some(src.find("Profiles(every: 20)").unwrap() + 1),
        "{m}"
    );
    assert!(m.contains("observables[0]"), "{m}");
    let src = "(plugins: [(name: \"a\"), (name: \"b\"), (name: \"a\")])";
    let (f, col, m) = refused(src);
    assert_eq!(f, "plugins[2].name", "{m}");
    assert_eq!(col, Some(src.rfind("name").unwrap() + 1), "{m}");
}

#[test]
fn default_limits_stay_out_of_the_resolved_scenario() {
    let l = LoadedScenario::from_str("()", "l.ron").unwrap();
    assert!(!l.resolved_ron().contains("limits"));
    let l = LoadedScenario::from_str("(limits: (max_bins: 5000000))", "l.ron").unwrap();
    let r = l.resolved_ron();
    assert!(r.contains("max_bins: 5000000"), "{r}");
    let again = LoadedScenario::from_str(&r, "r.ron").unwrap();
    assert_eq!(again.scenario, l.scenario);
}

#[test]
fn check_prints_the_step_and_memory_estimates() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_grains"))
        .arg("check")
        .output()
        .unwrap();
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    let line = s
        .lines()
        .find(|l| l.contains("memory (estimate)"))
        .unwrap_or_else(|| panic!("{s}"));
    let mib: f64 = line
        .split('=')
        .nth(1)
        .unwrap()
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    // the default cell: 2000 grains and their series, a few MiB
    assert!(mib > 1.0 && mib < 100.0, "{line}");
    assert!(s.contains("steps (at most)"), "{s}");
}
