//! The Hertz–Mindlin contact laws against analytic results, as the linear
//! law is tested in `collisions.rs`: restitution and contact time of
//! head-on collisions, Hertz's elastic contact time in closed form and its
//! v^{-1/5} scaling, the stored energy of the δ^{3/2} spring, and the
//! energy budget of a sheared cell.

mod common;
use common::*;
use glam::DVec2;
use grains::contact::ContactParams;
use grains::contact::laws::{NormalLaw, NormalModel, PairGeometry};
use grains::store::BOTTOM;

/// E d̄/P_w and ν of the tests' grains.
const YOUNG: f64 = 1e4;
const NU: f64 = 0.3;

fn contact(e: f64, friction: f64) -> String {
    format!(
        "normal: \"hertz\", tangential: \"mindlin\", young_modulus: {YOUNG}, \
         poisson_ratio: {NU}, friction: {friction}, restitution: {e}"
    )
}

/// A head-on collision: grain 0 moving +x at v/2 into grain 1 (moving −x
/// at v/2, or glued to a wall at rest with grain 0 at v). Returns (realised
/// e, contact time measured, contact time of the law, the pair geometry).
fn head_on(
    e: f64,
    d1: f64,
    d2: f64,
    glued: bool,
    v: f64,
    dt_over_tc: f64,
) -> (f64, f64, f64, PairGeometry) {
    let l = box_scenario(&contact(e, 0.0), &format!("dt_over_tc: {dt_over_tc}"));
    let prm = l.derived.contact;
    let NormalModel::Hertz(law) = prm.normal else {
        panic!("the hertz law")
    };
    let gap = 0.5 * (d1 + d2) + 0.02;
    let mut g = vec![
        disk(DVec2::new(10.0, 5.0), DVec2::new(0.5 * v, 0.0), d1),
        disk(DVec2::new(10.0 + gap, 5.0), DVec2::new(-0.5 * v, 0.0), d2),
    ];
    if glued {
        g[0].vel.x = v;
        g[1].body = BOTTOM;
        g[1].vel = DVec2::ZERO;
    }
    let (m1, m2) = (g[0].mass, g[1].mass);
    let meff = if glued { m1 } else { m1 * m2 / (m1 + m2) };
    let (r1, r2) = (0.5 * d1, 0.5 * d2);
    let geo = PairGeometry {
        meff,
        reff: r1 * r2 / (r1 + r2),
    };
    let pc = law.pair(geo);
    // the collision lasts t_c; its dt is the scenario's (set from the
    // mean pair's t_c): set it from this pair's t_c instead
    let tc = prm.contact_time_of(geo, v);
    let mut sim = sim_of(&l, &g);
    sim.world.resource_mut::<grains::clock::Clock>().dt = dt_over_tc * tc;
    let dt = sim.clock().dt;
    let rs = r1 + r2;
    // (overlap, uncut normal force, closing speed)
    let state = |sim: &grains::Simulation| {
        let st = sim.store();
        let (a, b) = (slot(sim, 0), slot(sim, 1));
        let delta = rs - (st.pos[b] - st.pos[a]).length();
        let vn = st.vel[a].x - st.vel[b].x;
        let f = if delta > 0.0 {
            pc.k * delta.powf(1.5) + pc.eta * delta.powf(0.25) * vn
        } else {
            0.0
        };
        (delta, f, vn)
    };
    let (mut t_start, mut t_end) = (None, None);
    let mut prev = state(&sim);
    for k in 1..2_000_000 {
        sim.step();
        let cur = state(&sim);
        let t = k as f64 * dt;
        if t_start.is_none() && prev.0 <= 0.0 && cur.0 > 0.0 {
            t_start = Some(t - dt * cur.0 / (cur.0 - prev.0));
        }
        if t_start.is_some() && t_end.is_none() && prev.1 > 0.0 && cur.1 <= 0.0 {
            t_end = Some(t - dt * cur.1 / (cur.1 - prev.1));
        }
        if t_end.is_some() && cur.0 < -0.01 {
            break;
        }
        prev = cur;
    }
    (-prev.2 / v, t_end.unwrap() - t_start.unwrap(), tc, geo)
}

/// At dt = t_c/200 the realised e and the contact time are within 1 % of
/// the law's (e is the requested one exactly, the duration τ(α) δ₀/v from
/// the fine-step integration of the scaled collision) for every pair kind:
/// the tolerance is the linear law's at the same dt (`collisions.rs`), whose
/// error is first order in dt from the contact switching on within a step;
/// measured here: e within 0.2 %, t_c within 0.05 %.
#[test]
fn hertz_restitution_and_contact_time_match_for_every_pair() {
    for e in [0.1, 0.5, 0.9] {
        for (d1, d2, glued) in [(1.0, 1.0, false), (1.2, 0.8, false), (1.0, 1.0, true)] {
            let (er, dur, tc, _) = head_on(e, d1, d2, glued, 1.0, 0.005);
            eprintln!("e={e} d=({d1},{d2}) glued={glued}: e_real={er:.5} t={dur:.5e} tc={tc:.5e}");
            assert!(
                (er - e).abs() < 0.01 * e,
                "e = {e}, d = ({d1}, {d2}), glued {glued}: realised {er}"
            );
            assert!(
                (dur - tc).abs() < 0.01 * tc,
                "e = {e}, d = ({d1}, {d2}): contact time {dur} vs law {tc}"
            );
        }
    }
}

/// The elastic Hertz collision against the closed form of the literature,
/// `t_c = 2.868 (m_eff²/(R* E*² v))^{1/5}` (Johnson, Contact Mechanics
/// §11.4; 2.868 = 2.9432 (15/16)^{2/5}), at two speeds 16× apart (t_c
/// shrinks by 16^{1/5} = 1.74); tolerance 1 % as above (measured: 0.08 %
/// to 0.46 %, depending on where in a step the contact begins). The
/// restitution of a damped Hertz contact is the same at any speed (Tsuji's
/// damping makes the collision scale-free), to 1 % as above.
#[test]
fn hertz_contact_time_follows_the_closed_form_and_e_is_speed_free() {
    let e_star = YOUNG / (2.0 * (1.0 - NU * NU));
    for v in [0.25, 1.0, 4.0] {
        let (er, dur, _, g) = head_on(1.0, 1.0, 1.0, false, v, 0.005);
        let want = 2.868 * (g.meff * g.meff / (g.reff * e_star * e_star * v)).powf(0.2);
        eprintln!("v={v}: e={er:.6} t={dur:.6e} closed form {want:.6e}");
        assert!((er - 1.0).abs() < 1e-3, "v = {v}: elastic e = {er}");
        assert!(
            (dur - want).abs() < 0.01 * want,
            "v = {v}: {dur} vs closed form {want}"
        );
        let (er, ..) = head_on(0.5, 1.0, 1.0, false, v, 0.005);
        assert!((er - 0.5).abs() < 0.005, "v = {v}: e = {er} for 0.5");
    }
}

/// A two-grain box with the energy budget every step; returns the rows
/// (with the kinetic energy of every step) and the pair's ½ m_eff v².
fn collision_budget(e: f64) -> (Vec<grains::observe::energy::EnergyTotals>, f64) {
    let src = format!(
        "(cell: (width: 40.0), contact: ({}), time: (dt_over_tc: 0.005), \
         observables: [EnergyBudget(every: 1)])",
        contact(e, 0.0)
    );
    let l = grains::LoadedScenario::from_str(&src, "test").unwrap();
    let g = vec![
        disk(DVec2::new(10.0, 5.0), DVec2::new(0.5, 0.0), 1.0),
        disk(DVec2::new(11.02, 5.0), DVec2::new(-0.5, 0.0), 1.0),
    ];
    let mut sim = sim_of(&l, &g);
    sim.steps((3.0 * l.derived.tc / sim.clock().dt) as u64 + (0.1 / sim.clock().dt) as u64);
    let eb = sim
        .world
        .resource::<grains::observe::energy::EnergyBudget>();
    let meff = 0.5 * g[0].mass;
    (eb.rows.clone(), 0.5 * meff * 1.0)
}

/// The stored energy of the δ^{3/2} spring is `(2/5) k δ^{5/2}`: in an
/// elastic collision the kinetic energy goes into it and back, so the
/// budget's normal dissipation stays ~0 throughout (a wrong energy term,
/// e.g. ½ k δ^{5/2}, would show 25 % of the stored energy as dissipation
/// at the deepest overlap); and in a damped one it ends as the kinetic
/// energy lost, ½ m_eff v² (1 − e²). Tolerances: velocity Verlet's energy
/// error at dt = t_c/200 is O(dt²) ≈ 1e-4 of the collision energy
/// (measured: |D_n| ≤ 6e-5 of it while elastic), so 1e-3 of ½ m_eff v²;
/// the realised e is the requested one to 1 % (above), so (1 − e²) to 2 %
/// (measured 0.04 %).
#[test]
fn hertz_stored_energy_and_dissipation_close_the_collision_budget() {
    let (rows, e0) = collision_budget(1.0);
    let peak = rows.iter().map(|r| r.elastic).fold(0.0, f64::max);
    let worst = rows.iter().map(|r| r.d_normal.abs()).fold(0.0, f64::max);
    eprintln!("elastic: peak stored {peak:.6e} of {e0:.6e}, worst |D_n| {worst:.3e}");
    assert!(peak > 0.9 * e0, "the collision stores its energy: {peak}");
    assert!(worst < 1e-3 * e0, "an elastic contact dissipates {worst}");
    for e in [0.3, 0.7] {
        let (rows, e0) = collision_budget(e);
        let last = rows.last().unwrap();
        let first = rows.first().unwrap();
        let lost = first.kinetic - last.kinetic;
        eprintln!(
            "e={e}: D_n {:.6e}, ΔKE {lost:.6e}, (1-e²) E0 {:.6e}",
            last.d_normal,
            (1.0 - e * e) * e0
        );
        assert!(last.elastic == 0.0, "separated");
        assert!((last.d_normal - lost).abs() < 1e-3 * e0);
        assert!((last.d_normal - (1.0 - e * e) * e0).abs() < 0.02 * (1.0 - e * e) * e0);
    }
}

const CELL: &str = r#"(
    name: "energy_cell_hertz",
    seed: 4,
    grains: (count: 300),
    cell: (width: 15.0),
    contact: (normal: "hertz", tangential: "mindlin", young_modulus: 1e4, poisson_ratio: 0.3),
    walls: (speed: 1.0),
    run: (warmup_strain: 0.3, steady: None, strain: 0.5),
    forcing: [BufferLayers(amplitude: 0.2)],
    observables: [EnergyBudget(every: 200)],
)"#;

/// The energy budget of a sheared Hertz–Mindlin cell closes to the same
/// 1e-3 as the linear law's (`stability.rs`; the closure is the
/// integrator's energy error, measured there ~1e-7 and here below 1e-5),
/// with positive normal and sliding dissipation.
#[test]
fn energy_budget_closes_on_a_hertz_mindlin_shear_run() {
    let l = grains::LoadedScenario::from_str(CELL, "test").unwrap();
    let o = grains::SimOptions {
        threads: 1,
        ..Default::default()
    };
    let mut sim = grains::Simulation::new(&l, &o).unwrap();
    let meta = sim.run_to_end(None).unwrap();
    assert_eq!(meta.status, "completed", "{:?}", meta.failure);
    let c = meta.energy_closure.expect("energy closure in meta");
    let eb = sim
        .world
        .resource::<grains::observe::energy::EnergyBudget>();
    let a = eb.at_shear_start.unwrap();
    let (w, r) = eb.now.window(&a);
    let (dn, ds) = (eb.now.d_normal - a.d_normal, eb.now.d_slip - a.d_slip);
    eprintln!("W = {w:.4}, residual {r:.3e}, closure {c:.3e}; D_n {dn:.4} D_slip {ds:.4}");
    assert!(w > 0.0, "the walls do positive work on a sheared packing");
    assert!(dn > 0.0 && ds > 0.0, "D_n {dn}, D_slip {ds}");
    assert!(c < 1e-3, "closure {c}");
}

/// The model resolved from the names: Hertz's E* = E/(2(1−ν²)) and
/// Mindlin's G* = E/(4(2−ν)(1+ν)) in P_w/d̄ units, μ_p = 0 frictionless.
#[test]
fn hertz_mindlin_constants_resolve_from_the_scenario() {
    let l = box_scenario(&contact(0.5, 0.4), "");
    let prm: ContactParams = l.derived.contact;
    let NormalModel::Hertz(h) = prm.normal else {
        panic!("hertz")
    };
    assert!((h.e_star - YOUNG / (2.0 * (1.0 - NU * NU))).abs() < 1e-9 * h.e_star);
    let grains::contact::laws::TangentialModel::Mindlin(m) = prm.tangential else {
        panic!("mindlin")
    };
    assert!((m.g_star - YOUNG / (4.0 * (2.0 - NU) * (1.0 + NU))).abs() < 1e-9 * m.g_star);
    assert_eq!(m.mu, 0.4);
    let l = box_scenario(&contact(0.5, 0.0), "");
    assert!(!l.derived.contact.frictional());
}
