//! The time step's two units (`time.dt_over_tc`, `time.dt_over_tosc`), the
//! default step and its stability cap, and the realised restitution that
//! `grains study accuracy` reports (a head-on collision at the run's dt).

use grains::error::Position;
use grains::scenario::{DEFAULT_DT_OVER_LIMIT, DEFAULT_DT_OVER_TOSC};
use grains::study::realised_restitution;
use grains::{GrainsError, LoadedScenario};
use std::f64::consts::PI;

/// t_osc = π √(m_eff/k_n) of two mean grains (d = ρ = 1, m_eff = π/8).
fn tosc_analytic(kn: f64) -> f64 {
    PI * (PI / 8.0 / kn).sqrt()
}

fn load(src: &str) -> LoadedScenario {
    LoadedScenario::from_str(src, "test.ron").unwrap_or_else(|e| panic!("{src}: {e}"))
}

#[test]
fn dt_over_tosc_is_a_fraction_of_the_undamped_half_period() {
    for (k, e) in [(1e4, 0.1), (1e5, 0.5), (1e3, 0.9)] {
        let l = load(&format!(
            "(contact: (stiffness: {k:e}, restitution: {e}), time: (dt_over_tosc: 0.03))"
        ));
        let d = &l.derived;
        let t = tosc_analytic(k);
        // both are a few floating-point operations on the same numbers
        assert!((d.tosc - t).abs() < 1e-12 * t, "t_osc {} vs {t}", d.tosc);
        assert!(
            (d.dt - 0.03 * t).abs() < 1e-12 * t,
            "dt {} vs {}",
            d.dt,
            0.03 * t
        );
        assert!((d.dt_over_tosc - 0.03).abs() < 1e-12);
        assert!((d.dt_over_tc * d.tc - d.dt).abs() < 1e-12 * d.dt);
        assert_eq!(d.dt_source, "time.dt_over_tosc");
        // an undamped collision lasts t_osc; a damped no-tension one less
        assert!(d.tc < d.tosc, "t_c {} not below t_osc {}", d.tc, d.tosc);
    }
}

#[test]
fn dt_over_tc_still_sets_the_step() {
    let l = load("(time: (dt_over_tc: 0.02))");
    let d = &l.derived;
    assert!((d.dt - 0.02 * d.tc).abs() < 1e-15);
    assert_eq!(d.dt_source, "time.dt_over_tc");
    // e = 0.1 (the default): the overdamped no-tension contact lasts
    // 0.5896 t_osc (the relation of contact::params, solved independently
    // in docs/accuracy.md), so t_c/50 = 0.01179 t_osc
    assert!(
        (d.tc / d.tosc - 0.58956).abs() < 1e-4,
        "t_c/t_osc = {}",
        d.tc / d.tosc
    );
}

#[test]
fn default_step_is_the_documented_fraction_capped_by_the_stability_limit() {
    let l = load("()");
    let d = &l.derived;
    assert_eq!(d.dt_source, "default");
    let want = (DEFAULT_DT_OVER_TOSC * d.tosc).min(DEFAULT_DT_OVER_LIMIT * d.dt_limit);
    assert!((d.dt - want).abs() < 1e-15, "dt {} vs {want}", d.dt);
    // at e = 0.1 the cap is not active: the default is DEFAULT_DT_OVER_TOSC t_osc
    assert!((d.dt_over_tosc - DEFAULT_DT_OVER_TOSC).abs() < 1e-12);
    // at e = 0.01 the stability limit (dashpot-dominated) caps it
    let l = load("(contact: (restitution: 0.01))");
    let d = &l.derived;
    assert!(
        (d.dt - DEFAULT_DT_OVER_LIMIT * d.dt_limit).abs() < 1e-15,
        "e = 0.01: dt {} vs cap {}",
        d.dt,
        DEFAULT_DT_OVER_LIMIT * d.dt_limit
    );
    assert!(d.dt < DEFAULT_DT_OVER_TOSC * d.tosc);
}

/// (line, column) of the unique `needle` in `src`, 1-based.
fn pos_of(src: &str, needle: &str) -> Position {
    assert_eq!(src.matches(needle).count(), 1, "test bug: `{needle}`");
    let off = src.find(needle).unwrap();
    let line = src[..off].matches('\n').count() + 1;
    let col = off - src[..off].rfind('\n').map_or(0, |n| n + 1) + 1;
    Position {
        line: Some(line),
        col: Some(col),
    }
}

fn invalid(src: &str) -> (String, Position, String) {
    match LoadedScenario::from_str(src, "test.ron") {
        Ok(_) => panic!("should be rejected: {src}"),
        Err(GrainsError::Invalid {
            field,
            position,
            message,
            ..
        }) => (field, position, message),
        Err(e) => panic!("not an Invalid error: {e}"),
    }
}

#[test]
fn both_time_step_fields_are_a_positioned_error() {
    let src = "(\n  time: (\n    dt_over_tc: 0.02,\n    dt_over_tosc: 0.03,\n  ),\n)\n";
    let (field, position, message) = invalid(src);
    assert_eq!(field, "time.dt_over_tosc");
    assert_eq!(position, pos_of(src, "dt_over_tosc: 0.03"));
    assert!(message.contains("at most one"), "{message}");
}

#[test]
fn dt_over_tosc_keeps_the_stability_guard() {
    let src = "(\n  time: (dt_over_tosc: 0.5),\n)\n";
    let (field, position, message) = invalid(src);
    assert_eq!(field, "time.dt_over_tosc");
    assert_eq!(position, pos_of(src, "dt_over_tosc: 0.5"));
    assert!(message.contains("stability limit"), "{message}");
    let (field, _, _) = invalid("(time: (dt_over_tosc: 0.0))");
    assert_eq!(field, "time.dt_over_tosc");
    let (field, _, _) = invalid("(time: (dt_over_tosc: NaN))");
    assert_eq!(field, "time.dt_over_tosc");
}

#[test]
fn realised_restitution_matches_the_no_tension_relation_at_fine_dt() {
    for e in [0.1, 0.5, 0.9] {
        let fine = load(&format!(
            "(contact: (restitution: {e}), time: (dt_over_tosc: 0.001))"
        ));
        let r = realised_restitution(&fine.scenario, &Default::default()).unwrap();
        let tc = fine.derived.tc;
        eprintln!(
            "e = {e}: realised {:.5} [{:.5}, {:.5}], contact time {:.5} t_c",
            r.mean,
            r.min,
            r.max,
            r.duration / tc
        );
        // tests/collisions.rs: within 1 % at t_c/200 with a first-order
        // error; 0.001 t_osc is t_c/590 … t_c/980, so 1 % is generous, for
        // every onset phase
        assert!(r.min <= r.mean && r.mean <= r.max);
        assert!(
            (r.min - e).abs() < 0.01 * e && (r.max - e).abs() < 0.01 * e,
            "e = {e}: {r:?}"
        );
        assert!(
            (r.duration - tc).abs() < 0.01 * tc,
            "e = {e}: duration {} vs t_c {tc}",
            r.duration
        );
        // a coarser step makes the outcome depend more on the onset phase
        let coarse = load(&format!(
            "(contact: (restitution: {e}), time: (dt_over_tosc: 0.04))"
        ));
        let c = realised_restitution(&coarse.scenario, &Default::default()).unwrap();
        eprintln!(
            "e = {e}: at 0.04 t_osc realised {:.5} [{:.5}, {:.5}]",
            c.mean, c.min, c.max
        );
        assert!(
            c.max - c.min > r.max - r.min,
            "e = {e}: phase spread at 0.04 t_osc {c:?} not above that at 0.001 {r:?}"
        );
    }
}
