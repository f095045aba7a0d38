//! The one field-override path: a sweep's `set_fields`, a figure's
//! `Overrides` and the study's variants resolve to the same scenario, byte
//! for byte, as setting the fields on the scenario's struct did before.

use grains::LoadedScenario;
use grains::figure::plan::{Overrides, apply};
use grains::scenario::{Forcing, Observable, ron_options};
use grains::sweep::set_fields;
use std::path::Path;

fn scenario(name: &str) -> LoadedScenario {
    LoadedScenario::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join(name)).unwrap()
}

/// The scenario `f` makes of `l`'s struct, rendered and validated: the way
/// every override was made before there was one path.
fn by_struct(
    l: &LoadedScenario,
    origin: &str,
    f: impl FnOnce(&mut grains::scenario::Scenario),
) -> LoadedScenario {
    let mut s = l.scenario.clone();
    f(&mut s);
    let text = ron_options()
        .to_string_pretty(&s, ron::ser::PrettyConfig::default())
        .unwrap();
    LoadedScenario::from_str(&text, origin).unwrap()
}

fn same(a: &LoadedScenario, b: &LoadedScenario) {
    assert_eq!(a.resolved_ron(), b.resolved_ron());
    assert_eq!(a.source, b.source);
    assert_eq!(a.origin, b.origin);
    assert_eq!(format!("{:?}", a.derived), format!("{:?}", b.derived));
}

#[test]
fn figures_and_sweeps_resolve_the_same_scenario() {
    let l = scenario("scenarios/fig2_micro_rheometer.ron");
    let set = Overrides {
        count: Some(700),
        width: Some(21.5),
        warmup_strain: Some(0.3),
        strain: Some(1.25),
        speed: Some(0.1 + 0.2), // a value with no short decimal form
        stiffness: Some(2e4),
        friction: Some(0.4),
        seed: Some(u64::MAX - 3),
        mr_amplitude: Some(0.07),
        mr_half_height: Some(4.5),
        rheology_every: Some(50),
        ..Default::default()
    };
    let figure = apply(&l, &set, "fig_test", "plan.ron").unwrap();
    let old = by_struct(&l, "plan.ron", |s| {
        s.name = "fig_test".into();
        s.grains.count = 700;
        s.cell.width = 21.5;
        s.run.warmup_strain = 0.3;
        s.run.strain = 1.25;
        s.walls.speed = 0.1 + 0.2;
        s.contact.stiffness = 2e4;
        s.contact.friction = 0.4;
        s.seed = u64::MAX - 3;
        for f in &mut s.forcing {
            if let Forcing::MicroRheometer {
                amplitude,
                half_height,
                ..
            } = f
            {
                *amplitude = 0.07;
                *half_height = 4.5;
            }
        }
        for o in &mut s.observables {
            if let Observable::Rheology(r) = o {
                r.every = 50;
            }
        }
    });
    same(&figure, &old);
    // the sweep's path with the same assignments
    let assignments = set.assignments(&l, "fig_test").unwrap();
    let pairs: Vec<(&str, &str)> = assignments
        .iter()
        .map(|(f, v)| (f.as_str(), v.as_str()))
        .collect();
    let sweep = set_fields(&l, &pairs, "plan.ron").unwrap();
    same(&sweep, &old);
    // no override: the scenario as it was loaded
    let unchanged = apply(&l, &Overrides::default(), "x", "plan.ron").unwrap();
    assert_eq!(unchanged.source, l.source);
}

#[test]
fn an_override_the_scenario_cannot_take_names_it() {
    let l = scenario("scenarios/default.ron");
    let bad = Overrides {
        speed: Some(f64::NAN),
        ..Default::default()
    };
    let (field, message) = apply(&l, &bad, "x", "plan.ron").unwrap_err();
    assert_eq!(field, "speed");
    assert!(message.contains("walls.speed"), "{message}");
    let e = set_fields(&l, &[("walls.sped", "0.3")], "p").unwrap_err();
    assert!(e.to_string().contains("walls.sped"), "{e}");
}
