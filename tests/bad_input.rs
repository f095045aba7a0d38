//! One test per bad-input rule: every rejected scenario must come back as an
//! error (never a panic) that names the offending field, points at the line
//! and column where that field is written, and maps to exit status 2 (bad
//! input) or 1 (I/O).

use grains::error::Position;
use grains::{GrainsError, LoadedScenario, SimOptions, Simulation};
use std::path::{Path, PathBuf};

const ORIGIN: &str = "test.ron";

/// 1-based (line, column) of the unique occurrence of `needle` in `src`.
fn pos_of(src: &str, needle: &str) -> (usize, usize) {
    let hits: Vec<usize> = src.match_indices(needle).map(|(i, _)| i).collect();
    assert_eq!(
        hits.len(),
        1,
        "test bug: `{needle}` must occur exactly once in the source"
    );
    let off = hits[0];
    let line = src[..off].matches('\n').count() + 1;
    let col = off - src[..off].rfind('\n').map_or(0, |n| n + 1) + 1;
    (line, col)
}

/// Load `src`, which must be rejected; a panic here fails the test too.
fn load_err(src: &str) -> GrainsError {
    match LoadedScenario::from_str(src, ORIGIN) {
        Ok(l) => panic!(
            "scenario should have been rejected but loaded:\n{src}\nresolved:\n{}",
            l.resolved_ron()
        ),
        Err(e) => e,
    }
}

/// Assert that `src` is rejected as `Invalid` on `field`, positioned at the
/// unique occurrence of `key_at` (the field's key as written, e.g.
/// `"restitution: 1.2"`). Returns the message.
fn assert_invalid(src: &str, field: &str, key_at: &str) -> String {
    let e = load_err(src);
    assert_eq!(e.exit_code(), 2, "bad input must exit with 2: {e}");
    assert_eq!(e.field(), Some(field), "wrong field in: {e}");
    let (line, col) = pos_of(src, key_at);
    match &e {
        GrainsError::Invalid {
            origin,
            field: f,
            position,
            message,
        } => {
            assert_eq!(origin, ORIGIN);
            assert_eq!(f, field);
            assert_eq!(
                *position,
                Position {
                    line: Some(line),
                    col: Some(col),
                },
                "`{field}` is written at {line}:{col}, error says {position}: {e}"
            );
            let shown = e.to_string();
            let prefix = format!("{ORIGIN}:{line}:{col}: field `{field}`: ");
            assert!(
                shown.starts_with(&prefix),
                "Display `{shown}` should start with `{prefix}`"
            );
            assert!(!message.is_empty());
            message.clone()
        }
        other => panic!("expected Invalid on `{field}`, got {other:?}"),
    }
}

/// Assert that `src` is rejected as a `Syntax` error with a position; returns
/// (line, col, message).
fn assert_syntax(src: &str) -> (usize, usize, String) {
    let e = load_err(src);
    assert_eq!(e.exit_code(), 2, "bad input must exit with 2: {e}");
    assert_eq!(e.field(), None);
    match &e {
        GrainsError::Syntax {
            origin,
            position,
            message,
        } => {
            assert_eq!(origin, ORIGIN);
            let line = position.line.expect("syntax error has a line");
            let col = position.col.expect("syntax error has a column");
            assert!(line >= 1 && col >= 1);
            let shown = e.to_string();
            let prefix = format!("{ORIGIN}:{line}:{col}: syntax error: ");
            assert!(
                shown.starts_with(&prefix),
                "Display `{shown}` should start with `{prefix}`"
            );
            (line, col, message.clone())
        }
        other => panic!("expected Syntax, got {other:?}"),
    }
}

fn bad_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenarios/bad")
}

// ---------------------------------------------------------------------------
// 0. sanity: the valid baseline loads, so the rejections below are due to the
//    one bad value each contains
// ---------------------------------------------------------------------------

#[test]
fn baseline_scenario_is_accepted() {
    let src = "(\n  name: \"ok\",\n  contact: (\n    restitution: 0.5,\n  ),\n)\n";
    LoadedScenario::from_str(src, ORIGIN).expect("a valid scenario loads");
    LoadedScenario::from_str("()", ORIGIN).expect("the empty scenario (all defaults) loads");
}

// ---------------------------------------------------------------------------
// 1-2. syntax
// ---------------------------------------------------------------------------

#[test]
fn syntax_error_stray_token_has_position() {
    let src = "\
(
  name: \"stray\",
  contact: (
    friction: 0.4 0.5,
  ),
)
";
    let (line, col, message) = assert_syntax(src);
    assert_eq!(line, 4, "stray `0.5` is on line 4: {message}");
    let (_, stray_col) = pos_of(src, "0.5");
    // the parser stops at the stray token or right before it
    assert!(
        col >= pos_of(src, "friction").1 && col <= stray_col,
        "column {col} should point at or before the stray token (col {stray_col}): {message}"
    );
}

#[test]
fn syntax_error_missing_closing_paren_has_position() {
    let src = "\
(
  name: \"unclosed\",
  contact: (
    friction: 0.4,
  ),
";
    let (line, _col, message) = assert_syntax(src);
    // the error is reported where the input ends, not on line 1
    assert!(
        line >= 5,
        "missing `)` should be reported at the end of the input, got line {line}: {message}"
    );
}

#[test]
fn unknown_field_is_a_syntax_error_naming_it() {
    let src = "\
(
  name: \"typo\",
  contact: (
    stifness: 1e4,
  ),
)
";
    let (line, _col, message) = assert_syntax(src);
    assert!(
        message.contains("stifness"),
        "message should name the unknown field: {message}"
    );
    assert_eq!(line, 4, "`stifness` is on line 4: {message}");
}

#[test]
fn unknown_top_level_section_is_a_syntax_error_naming_it() {
    let src = "\
(
  name: \"typo\",
  grain: (
    count: 10,
  ),
)
";
    let (line, _col, message) = assert_syntax(src);
    assert!(message.contains("grain"), "{message}");
    assert_eq!(line, 3, "`grain` is on line 3: {message}");
}

// ---------------------------------------------------------------------------
// 3-5. grains
// ---------------------------------------------------------------------------

#[test]
fn negative_diameter_is_rejected() {
    let src = "\
(
  name: \"bad\",
  grains: (
    count: 100,
    diameter: -1.0,
  ),
)
";
    let m = assert_invalid(src, "grains.diameter", "diameter: -1.0");
    assert!(m.contains("> 0"), "{m}");
}

#[test]
fn polydispersity_out_of_range_is_rejected() {
    let src = "\
(
  name: \"bad\",
  grains: (
    count: 100,
    polydispersity: 1.5,
  ),
)
";
    let m = assert_invalid(src, "grains.polydispersity", "polydispersity: 1.5");
    assert!(m.contains("1.5"), "{m}");
}

#[test]
fn zero_grain_count_is_rejected() {
    let src = "\
(
  name: \"bad\",
  grains: (
    diameter: 1.0,
    count: 0,
  ),
)
";
    assert_invalid(src, "grains.count", "count: 0");
}

// ---------------------------------------------------------------------------
// 6-8. contact
// ---------------------------------------------------------------------------

#[test]
fn zero_stiffness_is_rejected() {
    let src = "\
(
  name: \"bad\",
  contact: (
    friction: 0.4,
    stiffness: 0.0,
  ),
)
";
    assert_invalid(src, "contact.stiffness", "stiffness: 0.0");
}

#[test]
fn negative_stiffness_is_rejected() {
    let src = "\
(
  name: \"bad\",
  contact: (
    stiffness: -1e4,
  ),
)
";
    assert_invalid(src, "contact.stiffness", "stiffness: -1e4");
}

#[test]
fn unknown_normal_law_is_rejected_naming_the_known_ones() {
    let src = "\
(
  name: \"bad\",
  contact: (
    normal: \"hertzian\",
  ),
)
";
    let m = assert_invalid(src, "contact.normal", "normal: ");
    assert!(m.contains("hertzian") && m.contains("linear, hertz"), "{m}");
}

#[test]
fn unknown_tangential_law_is_rejected_naming_the_known_ones() {
    let src = "\
(
  name: \"bad\",
  contact: (
    tangential: \"coulomb_2\",
  ),
)
";
    let m = assert_invalid(src, "contact.tangential", "tangential: ");
    assert!(m.contains("coulomb, mindlin"), "{m}");
}

#[test]
fn hertz_without_young_modulus_is_rejected() {
    let src = "\
(
  name: \"bad\",
  contact: (
    normal: \"hertz\",
    poisson_ratio: 0.3,
  ),
)
";
    let e = load_err(src);
    assert_eq!(e.field(), Some("contact.young_modulus"), "{e}");
    assert_eq!(e.exit_code(), 2);
}

#[test]
fn poisson_ratio_out_of_range_is_rejected() {
    let src = "\
(
  name: \"bad\",
  contact: (
    normal: \"hertz\",
    tangential: \"mindlin\",
    young_modulus: 1e4,
    poisson_ratio: 0.5,
  ),
)
";
    assert_invalid(src, "contact.poisson_ratio", "poisson_ratio: 0.5");
}

#[test]
fn a_parameter_of_a_law_not_chosen_is_rejected() {
    // the linear law would silently ignore a modulus
    let src = "\
(
  name: \"bad\",
  contact: (
    young_modulus: 1e4,
  ),
)
";
    let m = assert_invalid(src, "contact.young_modulus", "young_modulus: 1e4");
    assert!(m.contains("hertz"), "{m}");
    // and the hertz law a stiffness
    let src = "\
(
  name: \"bad\",
  contact: (
    normal: \"hertz\",
    tangential: \"mindlin\",
    young_modulus: 1e4,
    poisson_ratio: 0.3,
    stiffness: 1e5,
  ),
)
";
    assert_invalid(src, "contact.stiffness", "stiffness: 1e5");
}

#[test]
fn restitution_above_one_is_rejected() {
    let src = "\
(
  name: \"bad\",
  contact: (
    stiffness: 1e4,
    restitution: 1.2,
  ),
)
";
    let m = assert_invalid(src, "contact.restitution", "restitution: 1.2");
    assert!(m.contains("1.2"), "{m}");
}

#[test]
fn negative_restitution_is_rejected() {
    let src = "\
(
  name: \"bad\",
  contact: (
    restitution: -0.1,
  ),
)
";
    assert_invalid(src, "contact.restitution", "restitution: -0.1");
}

#[test]
fn zero_restitution_is_rejected_explaining_the_infinite_dashpot() {
    let src = "\
(
  name: \"bad\",
  contact: (
    friction: 0.4,
    restitution: 0.0,
  ),
)
";
    let m = assert_invalid(src, "contact.restitution", "restitution: 0.0");
    assert!(
        m.contains("infinite dashpot"),
        "message should explain why e = 0 is refused: {m}"
    );
}

#[test]
fn negative_friction_is_rejected() {
    let src = "\
(
  name: \"bad\",
  contact: (
    stiffness: 1e4,
    friction: -0.4,
  ),
)
";
    assert_invalid(src, "contact.friction", "friction: -0.4");
}

// ---------------------------------------------------------------------------
// 9-10. time
// ---------------------------------------------------------------------------

#[test]
fn dt_above_stability_limit_is_rejected() {
    let src = "\
(
  name: \"bad\",
  time: (
    skin: 0.2,
    dt_over_tc: 0.5,
  ),
)
";
    let m = assert_invalid(src, "time.dt_over_tc", "dt_over_tc: 0.5");
    assert!(m.contains("stability limit"), "{m}");
    assert!(
        m.contains("allow_unstable"),
        "message should say how to override: {m}"
    );
}

#[test]
fn dt_above_stability_limit_is_accepted_with_allow_unstable() {
    let src = "\
(
  name: \"unstable_on_purpose\",
  time: (
    skin: 0.2,
    dt_over_tc: 0.5,
    allow_unstable: true,
  ),
)
";
    let l = LoadedScenario::from_str(src, ORIGIN)
        .unwrap_or_else(|e| panic!("allow_unstable: true must accept dt_over_tc 0.5: {e}"));
    assert!(l.scenario.time.allow_unstable);
    assert!(
        l.derived.dt >= l.derived.dt_limit,
        "the test premise: 0.5 t_c is above the limit (dt {}, limit {})",
        l.derived.dt,
        l.derived.dt_limit
    );
}

#[test]
fn zero_skin_is_rejected() {
    let src = "\
(
  name: \"bad\",
  time: (
    dt_over_tc: 0.02,
    skin: 0.0,
  ),
)
";
    assert_invalid(src, "time.skin", "skin: 0.0");
}

#[test]
fn negative_skin_is_rejected() {
    let src = "\
(
  name: \"bad\",
  time: (
    skin: -0.1,
  ),
)
";
    assert_invalid(src, "time.skin", "skin: -0.1");
}

// ---------------------------------------------------------------------------
// 11-12. cell
// ---------------------------------------------------------------------------

#[test]
fn too_narrow_cell_is_rejected() {
    let src = "\
(
  name: \"bad\",
  cell: (
    initial_packing_fraction: 0.6,
    width: 2.0,
  ),
)
";
    let m = assert_invalid(src, "cell.width", "width: 2.0");
    assert!(
        m.contains("skin"),
        "message should say what the minimum is: {m}"
    );
}

#[test]
fn grains_that_do_not_fit_are_rejected() {
    let src = "\
(
  name: \"bad\",
  cell: (
    width: 40.0,
    initial_packing_fraction: 0.9,
  ),
)
";
    let m = assert_invalid(
        src,
        "cell.initial_packing_fraction",
        "initial_packing_fraction: 0.9",
    );
    assert!(m.contains("fit"), "{m}");
}

// ---------------------------------------------------------------------------
// 13-14. forcing zones
// ---------------------------------------------------------------------------

#[test]
fn micro_rheometer_outside_the_cell_is_rejected() {
    let src = "\
(
  name: \"bad\",
  forcing: [
    MicroRheometer(
      amplitude: 0.1,
      half_height: 100.0,
    ),
  ],
)
";
    let m = assert_invalid(src, "forcing[0].half_height", "half_height: 100.0");
    assert!(m.contains("inside the cell"), "{m}");
}

#[test]
fn zone_centred_outside_the_cell_is_rejected() {
    let src = "\
(
  name: \"bad\",
  forcing: [
    Zone(
      direction: X,
      amplitude: 0.1,
      anchor: Center,
      offset: 500.0,
      profile: Gaussian(sigma: 1.0),
    ),
  ],
)
";
    let m = assert_invalid(src, "forcing[0].offset", "offset: 500.0");
    assert!(m.contains("outside the cell"), "{m}");
}

#[test]
fn second_forcing_entry_is_located_by_index() {
    // the first entry is valid; the error must point into the second one
    let src = "\
(
  name: \"bad\",
  forcing: [
    BufferLayers(amplitude: 0.25, thickness: 5.0),
    MicroRheometer(
      amplitude: 0.1,
      half_height: 100.0,
    ),
  ],
)
";
    assert_invalid(src, "forcing[1].half_height", "half_height: 100.0");
}

#[test]
fn buffer_thicker_than_half_gap_is_rejected() {
    let src = "\
(
  name: \"bad\",
  forcing: [
    BufferLayers(
      amplitude: 0.25,
      thickness: 30.0,
    ),
  ],
)
";
    let m = assert_invalid(src, "forcing[0].thickness", "thickness: 30.0");
    assert!(m.contains("half gap"), "{m}");
}

// ---------------------------------------------------------------------------
// 15. observables
// ---------------------------------------------------------------------------

#[test]
fn time_series_every_zero_is_rejected() {
    let src = "\
(
  name: \"bad\",
  observables: [
    TimeSeries(every: 0),
  ],
)
";
    assert_invalid(src, "observables[0].every", "every: 0");
}

#[test]
fn profiles_every_zero_is_rejected() {
    let src = "\
(
  name: \"bad\",
  observables: [
    TimeSeries(every: 100),
    Profiles(
      every: 0,
      bin_width: 1.0,
    ),
  ],
)
";
    assert_invalid(src, "observables[1].every", "every: 0");
}

// ---------------------------------------------------------------------------
// 16. walls
// ---------------------------------------------------------------------------

#[test]
fn negative_wall_pressure_is_rejected() {
    let src = "\
(
  name: \"bad\",
  walls: (
    speed: 0.5,
    pressure: -1.0,
  ),
)
";
    assert_invalid(src, "walls.pressure", "pressure: -1.0");
}

#[test]
fn negative_pressure_step_is_rejected() {
    let src = "\
(
  name: \"bad\",
  walls: (
    pressure: 1.0,
    pressure_steps: [
      (
        at_strain: 0.5,
        pressure: -2.0,
      ),
    ],
  ),
)
";
    assert_invalid(src, "walls.pressure_steps[0].pressure", "pressure: -2.0");
}

#[test]
fn wall_pressure_written_after_pressure_steps_is_located() {
    // `pressure_steps` must not be mistaken for `pressure`
    let src = "\
(
  name: \"bad\",
  walls: (
    pressure_steps: [(at_strain: 0.5, pressure: 2.0)],
    pressure: -1.0,
  ),
)
";
    assert_invalid(src, "walls.pressure", "pressure: -1.0");
}

// ---------------------------------------------------------------------------
// 17. I/O
// ---------------------------------------------------------------------------

#[test]
fn missing_file_is_an_io_error() {
    let path = bad_dir().join("this_file_does_not_exist.ron");
    assert!(!path.exists());
    let e = match LoadedScenario::from_file(&path) {
        Ok(_) => panic!("a missing file cannot load"),
        Err(e) => e,
    };
    assert_eq!(e.exit_code(), 1, "I/O errors exit with 1: {e}");
    assert_eq!(e.field(), None);
    let shown_path = path.display().to_string();
    match &e {
        GrainsError::Io { message, path: p } => {
            assert_eq!(p, &shown_path);
            assert!(!message.is_empty());
        }
        other => panic!("expected Io, got {other:?}"),
    }
    assert!(
        e.to_string().contains(&shown_path),
        "the message shown should name the path: {e}"
    );
}

#[test]
fn bad_file_reports_its_path_and_position() {
    let path = bad_dir().join("restitution.ron");
    let src = std::fs::read_to_string(&path).expect("fixture exists");
    let e = match LoadedScenario::from_file(&path) {
        Ok(_) => panic!("{} must be rejected", path.display()),
        Err(e) => e,
    };
    assert_eq!(e.exit_code(), 2);
    assert_eq!(e.field(), Some("contact.restitution"));
    let (line, col) = pos_of(&src, "restitution: 1.2");
    let prefix = format!(
        "{}:{line}:{col}: field `contact.restitution`",
        path.display()
    );
    assert!(
        e.to_string().starts_with(&prefix),
        "`{e}` should start with `{prefix}`"
    );
}

// ---------------------------------------------------------------------------
// 18. plugins
// ---------------------------------------------------------------------------

#[test]
fn unknown_plugin_is_reported_when_building_the_simulation() {
    let src = "\
(
  name: \"plugin\",
  plugins: [
    (name: \"no_such_plugin\"),
  ],
)
";
    // the plugin is only resolved when building, so loading succeeds
    let loaded = LoadedScenario::from_str(src, ORIGIN).expect("loads");
    let e = match Simulation::new(&loaded, &SimOptions::default()) {
        Ok(_) => panic!("an unknown plugin must not build"),
        Err(e) => e,
    };
    assert_eq!(e.exit_code(), 2, "{e}");
    match &e {
        GrainsError::UnknownPlugin { origin, name, .. } => {
            assert_eq!(origin, ORIGIN);
            assert_eq!(name, "no_such_plugin");
        }
        other => panic!("expected UnknownPlugin, got {other:?}"),
    }
    let shown = e.to_string();
    assert!(shown.contains("no_such_plugin"), "{shown}");
    assert!(shown.contains("plugins"), "{shown}");
}

#[test]
fn snapshot_settings_are_checked() {
    let m = assert_invalid(
        "(\n  observables: [\n    TimeSeries(every: 10),\n    Snapshots(every: 0),\n  ],\n)",
        "observables[1].every",
        "every: 0",
    );
    assert!(m.contains("at least 1"), "{m}");
    let m = assert_invalid(
        "(observables: [Snapshots(every: 10, formats: [])])",
        "observables[0].formats",
        "formats",
    );
    assert!(m.contains("Vtk, LammpsDump"), "{m}");
    let m = assert_invalid(
        "(observables: [Snapshots(every: 10, formats: [Vtk, LammpsDump, Vtk])])",
        "observables[0].formats",
        "formats",
    );
    assert!(m.contains("Vtk twice"), "{m}");
    assert_invalid(
        "(observables: [Snapshots(gammadot_delta: 0.0)])",
        "observables[0].gammadot_delta",
        "gammadot_delta",
    );
    assert_invalid(
        "(observables: [Snapshots(gammadot_cutoff: -1.0)])",
        "observables[0].gammadot_cutoff",
        "gammadot_cutoff",
    );
    // an unknown format is a syntax error at its position
    let e = load_err("(observables: [Snapshots(formats: [Xyz])])");
    assert!(
        matches!(e, GrainsError::Syntax { .. }) && e.to_string().contains("Xyz"),
        "{e}"
    );
}

/// A plugin for the parameter tests: `(strength: f64 > 0, range: f64 > 0)`.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ProbeParams {
    strength: f64,
    range: f64,
}

struct Probe;
impl grains::SimPlugin for Probe {
    fn name(&self) -> String {
        "probe".into()
    }
    fn build(&self, b: &mut grains::SimBuilder) -> Result<(), GrainsError> {
        // a build-time check against the scenario, positioned like the rest
        if b.scenario.time.skin < 0.5 {
            return Err(b.invalid("range", "needs time.skin >= 0.5"));
        }
        Ok(())
    }
}

fn probe_factory(v: &ron::Value) -> Result<Box<dyn grains::SimPlugin>, grains::ParamError> {
    let p: ProbeParams = grains::parse_params(v)?;
    if !(p.strength > 0.0) {
        return Err(grains::ParamError::new(
            "strength",
            format!("must be > 0, got {}", p.strength),
        ));
    }
    let _ = p.range;
    Ok(Box::new(Probe))
}

fn probe_options() -> SimOptions {
    let mut registry = grains::PluginRegistry::new();
    registry.register("probe", probe_factory);
    registry.register("other", probe_factory);
    SimOptions {
        threads: 1,
        registry,
        ..Default::default()
    }
}

/// Build `src` with the probe plugin: it must fail as `Invalid` on `field`
/// positioned at the unique occurrence of `key_at`.
fn assert_plugin_invalid(src: &str, field: &str, key_at: &str) -> String {
    let loaded = LoadedScenario::from_str(src, ORIGIN).expect("loads");
    let e = match Simulation::new(&loaded, &probe_options()) {
        Ok(_) => panic!("should not build:\n{src}"),
        Err(e) => e,
    };
    assert_eq!(e.exit_code(), 2, "{e}");
    let (line, col) = pos_of(src, key_at);
    match &e {
        GrainsError::Invalid {
            field: f, position, ..
        } => {
            assert_eq!(f, field, "{e}");
            assert_eq!(
                (position.line, position.col),
                (Some(line), Some(col)),
                "`{field}` is at {line}:{col}: {e}"
            );
        }
        other => panic!("expected Invalid, got {other:?}"),
    }
    let shown = e.to_string();
    assert!(
        shown.starts_with(&format!("{ORIGIN}:{line}:{col}: field `{field}`")),
        "{shown}"
    );
    shown
}

#[test]
fn unknown_plugin_lists_the_known_ones() {
    let src = "(plugins: [(name: \"prob\")])";
    let loaded = LoadedScenario::from_str(src, ORIGIN).expect("loads");
    let e = Simulation::new(&loaded, &probe_options())
        .err()
        .expect("unknown");
    assert_eq!(e.exit_code(), 2);
    let shown = e.to_string();
    assert!(
        shown.contains("unknown plugin `prob`") && shown.contains("probe, other"),
        "{shown}"
    );
}

#[test]
fn plugin_parameter_errors_name_the_field_and_its_position() {
    // a value the factory rejects, in the second plugin entry
    let src = "\
(
  plugins: [
    (name: \"other\", params: (strength: 1.0, range: 0.1)),
    (name: \"probe\", params: (
        range: 0.1,
        strength: -2.0,
    )),
  ],
  time: (skin: 0.6),
)
";
    let m = assert_plugin_invalid(src, "plugins[1].params.strength", "strength: -2.0");
    assert!(m.contains("must be > 0, got -2"), "{m}");
    // an unknown field
    let src = "(time: (skin: 0.6), plugins: [(name: \"probe\", params: (strength: 1.0, range: 0.1, colour: 3))])";
    let m = assert_plugin_invalid(src, "plugins[0].params.colour", "colour");
    assert!(m.contains("colour"), "{m}");
    // a missing field: positioned at the params
    let src = "(time: (skin: 0.6), plugins: [(name: \"probe\", params: (strength: 1.0))])";
    let m = assert_plugin_invalid(src, "plugins[0].params.range", "params");
    assert!(m.contains("range"), "{m}");
    // a wrong type: the parameters as a whole
    let src =
        "(time: (skin: 0.6), plugins: [(name: \"probe\", params: (strength: \"x\", range: 0.1))])";
    assert_plugin_invalid(src, "plugins[0].params", "params");
    // a check in `build` against the rest of the scenario
    let src =
        "(time: (skin: 0.2), plugins: [(name: \"probe\", params: (strength: 1.0, range: 0.1))])";
    let m = assert_plugin_invalid(src, "plugins[0].params.range", "range");
    assert!(m.contains("time.skin"), "{m}");
}

// ---------------------------------------------------------------------------
// 19. exit status and Display format across the board; no panics
// ---------------------------------------------------------------------------

#[test]
fn every_bad_input_exits_with_2_and_never_panics() {
    let cases: &[&str] = &[
        "(",
        "(contact: (stifness: 1e4))",
        "(grains: (count: 0))",
        "(grains: (diameter: -1.0))",
        "(grains: (polydispersity: 1.5))",
        "(grains: (polydispersity: -0.1))",
        "(grains: (density: 0.0))",
        "(grains: (diameter: inf))",
        "(grains: (diameter: NaN))",
        "(contact: (stiffness: 0.0))",
        "(contact: (tangential_ratio: -1.0))",
        "(contact: (friction: -0.4))",
        "(contact: (restitution: 1.2))",
        "(contact: (restitution: -0.1))",
        "(contact: (restitution: 0.0))",
        "(contact: (restitution: NaN))",
        "(walls: (pressure: -1.0))",
        "(walls: (servo_damping: 0.0))",
        "(walls: (speed: inf))",
        "(walls: (pressure_steps: [(at_strain: 0.5, pressure: -2.0)]))",
        "(walls: (pressure_steps: [(at_strain: -0.5, pressure: 2.0)]))",
        "(time: (dt_over_tc: 0.5))",
        "(time: (dt_over_tc: 0.0))",
        "(time: (skin: 0.0))",
        "(cell: (width: 2.0))",
        "(cell: (width: -40.0))",
        "(cell: (initial_packing_fraction: 0.9))",
        "(cell: (initial_packing_fraction: 0.0))",
        "(run: (max_prepare_time: 0.0))",
        "(run: (prepare_tolerance: -1.0))",
        "(run: (strain: -1.0))",
        "(forcing: [MicroRheometer(amplitude: 0.1, half_height: 100.0)])",
        "(forcing: [MicroRheometer(amplitude: 0.1, half_height: 0.0)])",
        "(forcing: [BufferLayers(amplitude: 0.25, thickness: 30.0)])",
        "(forcing: [BufferLayers(amplitude: 0.25, sigma: 0.0)])",
        "(forcing: [Zone(direction: X, amplitude: 0.1, anchor: Center, offset: 500.0, profile: Gaussian(sigma: 1.0))])",
        "(forcing: [Zone(direction: Z, amplitude: 0.1, anchor: TopWall, profile: Rectangular(width: 0.0))])",
        "(forcing: [Zone(direction: Z, amplitude: 0.1, anchor: Center, profile: Linear(length: 1.0, half_width: -1.0))])",
        "(forcing: [Zone(direction: Y, amplitude: 0.1, anchor: Center, profile: Uniform)])",
        "(observables: [TimeSeries(every: 0)])",
        "(observables: [Profiles(every: 10, bin_width: 0.0)])",
        "(plugins: [(params: 1)])",
    ];
    for src in cases {
        let r = std::panic::catch_unwind(|| LoadedScenario::from_str(src, ORIGIN));
        match r {
            Err(_) => panic!("loading panicked on `{src}`"),
            Ok(Ok(_)) => panic!("`{src}` should have been rejected"),
            Ok(Err(e)) => {
                assert_eq!(e.exit_code(), 2, "`{src}` -> {e}");
                assert!(
                    matches!(e, GrainsError::Syntax { .. } | GrainsError::Invalid { .. }),
                    "`{src}` -> {e:?}"
                );
                // a field written in the text is always located
                if let GrainsError::Invalid {
                    ref field,
                    position,
                    ..
                } = e
                {
                    let key = field.rsplit('.').next().unwrap();
                    let key = key.split('[').next().unwrap();
                    if src.contains(&format!("{key}:")) {
                        assert!(
                            position.line.is_some() && position.col.is_some(),
                            "`{src}` -> field `{field}` is in the text but not located: {e}"
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn invalid_display_has_origin_line_col_prefix() {
    let src = "\
(
  name: \"display\",
  contact: (restitution: 1.2),
)
";
    let e = load_err(src);
    let shown = e.to_string();
    assert!(
        shown.starts_with("test.ron:3:"),
        "Display should start with `test.ron:3:`: {shown}"
    );
    let col = pos_of(src, "restitution").1;
    assert!(
        shown.starts_with(&format!("test.ron:3:{col}: field `contact.restitution`: ")),
        "{shown}"
    );
}

#[test]
fn default_made_impossible_blames_the_given_field() {
    // the invalid value is implied, not written (the default cell.width 40
    // is too narrow for a skin of 15): the error names the given field that
    // made the default impossible, at its position, and the default by name
    let src = "\
(
  name: \"narrow\",
  time: (skin: 15.0),
)
";
    let e = load_err(src);
    assert_eq!(e.field(), Some("time.skin"), "{e}");
    assert!(e.to_string().contains("`cell.width`"), "{e}");
    match e {
        GrainsError::Invalid { position, .. } => {
            assert_eq!((position.line, position.col), (Some(3), Some(10)))
        }
        other => panic!("expected Invalid, got {other:?}"),
    }
}

#[test]
fn absent_field_is_not_located_in_a_later_section() {
    // `cell.width` is not written (its default 40 is too narrow for a skin of
    // 15); the `width:` of the micro-rheometer further down is another field
    // and must not be reported as its position: the error goes to the skin
    let src = "\
(
  name: \"narrow\",
  cell: (initial_packing_fraction: 0.6),
  time: (skin: 15.0),
  forcing: [
    MicroRheometer(amplitude: 0.1, half_height: 1.0, width: 1.0),
  ],
)
";
    let e = load_err(src);
    assert_eq!(e.field(), Some("time.skin"), "{e}");
    match e {
        GrainsError::Invalid { position, .. } => assert_eq!(
            position.line,
            Some(4),
            "blamed at {position}, not the skin's line"
        ),
        other => panic!("expected Invalid, got {other:?}"),
    }
}

/// Command-line values that would plan no measurement or 2⁶⁴ steps, or start
/// a hundred thousand threads, are refused by the parser: exit 2, the flag
/// named, nothing run.
#[test]
fn absurd_command_line_values_are_refused() {
    let dir = std::env::temp_dir().join(format!("grains-badcli-{}", std::process::id()));
    for args in [
        &["--strain", "nan"][..],
        &["--strain", "inf"],
        &["--strain", "1e308"],
        &["--strain=-1"],
        &["--steps", "18446744073709551615"],
        &["--steps", "0"],
        &["--threads", "100000"],
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_grains"))
            .args(["run", "--out", dir.to_str().unwrap()])
            .args(args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        let flag = args[0].split("=").next().unwrap();
        assert!(err.contains(flag), "{args:?}: {err}");
        assert!(!dir.exists(), "{args:?} ran something");
    }
}

/// A scenario or sweep file that is not UTF-8 is bad input (exit 2, a syntax
/// error at the line and column of the first bad byte, with its offset), not
/// an I/O failure.
#[test]
fn non_utf8_files_are_bad_input_with_their_position() {
    let dir = std::env::temp_dir().join(format!("grains-utf8-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("bad.ron");
    std::fs::write(&p, b"(\n  name: \"x\xff\",\n)\n").unwrap();
    let e = LoadedScenario::from_file(&p).err().expect("refused");
    assert_eq!(e.exit_code(), 2, "{e}");
    let m = e.to_string();
    assert!(
        m.contains("bad.ron:2:11") && m.contains("byte 12") && m.contains("UTF-8"),
        "{m}"
    );
    let s = dir.join("bad.sweep.ron");
    std::fs::write(&s, b"(base: \"x.ron\", \xc3\x28)").unwrap();
    let e = grains::sweep::load(&s).err().expect("refused");
    assert_eq!(e.exit_code(), 2, "{e}");
    assert!(e.to_string().contains(":1:17"), "{e}");
    let _ = std::fs::remove_dir_all(dir);
}

/// Positive numbers below f64's normal range are refused where a finite
/// positive number is needed (`walls.pressure: 1e-320` used to run 301
/// steps to a strain of 2.45e97 and report `completed`).
#[test]
fn subnormal_numbers_are_refused_with_their_position() {
    for (src, field, key) in [
        ("(walls: (pressure: 1e-320))", "walls.pressure", "pressure"),
        (
            "(contact: (stiffness: 4e-310))",
            "contact.stiffness",
            "stiffness",
        ),
        ("(grains: (density: 1e-315))", "grains.density", "density"),
    ] {
        let m = assert_invalid(src, field, key);
        assert!(m.contains("smallest normal"), "{m}");
    }
    // zero stays a valid non-negative value, and normal tiny numbers pass
    assert!(LoadedScenario::from_str("(walls: (speed: 0.0))", ORIGIN).is_ok());
}
