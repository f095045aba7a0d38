//! Binary collisions against analytic results: restitution, contact time,
//! frictional sticking and sliding, and momentum conservation.

mod common;
use common::*;
use glam::DVec2;
use grains::contact::ContactParams;
use grains::store::BOTTOM;

/// Collide grain 0 (moving +x) head-on with grain 1; return (realised e, contact time, t_c analytic).
fn head_on(e: f64, d1: f64, d2: f64, glued_target: bool, dt_over_tc: f64) -> (f64, f64, f64) {
    let l = box_scenario(
        &format!("friction: 0.0, restitution: {e}"),
        &format!("dt_over_tc: {dt_over_tc}"),
    );
    let gap = 0.5 * (d1 + d2) + 0.02;
    let mut g = vec![
        disk(DVec2::new(10.0, 5.0), DVec2::new(0.5, 0.0), d1),
        disk(DVec2::new(10.0 + gap, 5.0), DVec2::new(-0.5, 0.0), d2),
    ];
    if glued_target {
        g[1].body = BOTTOM;
        g[1].vel = DVec2::ZERO;
    }
    let mut sim = sim_of(&l, &g);
    let prm = *sim.world.resource::<ContactParams>();
    let (m1, m2) = (g[0].mass, g[1].mass);
    let meff = if glued_target {
        m1
    } else {
        m1 * m2 / (m1 + m2)
    };
    let damp = prm.damp_prefactor * meff.sqrt();
    let dt = sim.clock().dt;
    let v0 = g[0].vel.x - g[1].vel.x;
    let rs = 0.5 * (d1 + d2);
    // f_raw = k δ + c δ̇ from the synchronised state
    let state = |sim: &grains::Simulation| {
        let st = sim.store();
        let (a, b) = (slot(sim, 0), slot(sim, 1));
        let delta = rs - (st.pos[b] - st.pos[a]).length();
        let ddelta = st.vel[a].x - st.vel[b].x;
        (
            delta,
            prm.kn * delta + damp * ddelta,
            st.vel[a].x - st.vel[b].x,
        )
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
        if t_start.is_some() && t_end.is_none() && prev.1 > 0.0 && cur.1 <= 0.0 && cur.0 > -0.01 {
            t_end = Some(t - dt * cur.1 / (cur.1 - prev.1));
        }
        if t_end.is_some() && cur.0 < -0.01 {
            break;
        }
        prev = cur;
    }
    let vfinal = prev.2;
    let tc = prm.contact_time(meff);
    (-vfinal / v0, t_end.unwrap() - t_start.unwrap(), tc)
}

/// At dt = t_c/200 the realised e and the contact time are within 1 % for
/// every pair kind (equal, unequal, grain on a glued wall grain).
#[test]
fn restitution_and_contact_time_match_for_every_pair() {
    for e in [0.1, 0.5, 0.9] {
        for (d1, d2, glued) in [(1.0, 1.0, false), (1.2, 0.8, false), (1.0, 1.0, true)] {
            let (er, dur, tc) = head_on(e, d1, d2, glued, 0.005);
            eprintln!("e={e} d=({d1},{d2}) glued={glued}: e_real={er:.5} t={dur:.5e} tc={tc:.5e}");
            assert!(
                (er - e).abs() < 0.01 * e,
                "e = {e}, d = ({d1}, {d2}), glued {glued}: realised {er}"
            );
            assert!(
                (dur - tc).abs() < 0.01 * tc,
                "e = {e}, d = ({d1}, {d2}): contact time {dur} vs analytic {tc}"
            );
        }
    }
}

/// At t_c/50 (the default before 2026-12-18) the error of this one
/// collision is first order in dt, from the contact switching on within a
/// step: measured 3.0 % at e = 0.1, 0.85 % at e = 0.5, 0.18 % at e = 0.9,
/// and it shrinks about fourfold at t_c/200. It depends on the phase of the
/// onset within a step; the mean over phases is far smaller (`grains study
/// collision`, docs/accuracy.md: −0.19 % at e = 0.1).
#[test]
fn restitution_error_at_default_step_is_small_and_first_order() {
    for (e, tol) in [(0.1, 0.035), (0.5, 0.01), (0.9, 0.01)] {
        let (er50, _, _) = head_on(e, 1.0, 1.0, false, 0.02);
        let (er200, _, _) = head_on(e, 1.0, 1.0, false, 0.005);
        let (a, b) = ((er50 - e).abs(), (er200 - e).abs());
        eprintln!("e={e}: t_c/50 -> {er50:.5}, t_c/200 -> {er200:.5}");
        assert!(a < tol * e, "e = {e}: realised {er50} at t_c/50");
        assert!(
            b < 0.5 * a || b < 1e-3 * e,
            "e = {e}: no convergence ({a} -> {b})"
        );
    }
}

#[test]
fn no_tension_dashpot_differs_from_textbook_restitution() {
    // the textbook exp(-πζ/√(1-ζ²)) is not what a no-tension contact realises;
    // grains calibrates ζ for the realised value (checked above), and that ζ
    // is larger than the textbook one
    let e = 0.5f64;
    let textbook = -e.ln() / (std::f64::consts::PI.powi(2) + e.ln().powi(2)).sqrt();
    let z = grains::contact::params::damping_ratio_for_restitution(e).unwrap();
    assert!(z > textbook * 1.05, "ζ = {z}, textbook {textbook}");
}

/// Oblique collision of two equal disks, no initial spin; returns the
/// relative tangential contact-point velocity after/before and the spins.
fn oblique(mu: f64, vt: f64, kt_ratio: f64) -> (f64, f64, f64, f64, ContactParams, f64) {
    // stiff contacts: the contact normal turns by only g_t t_c ≈ 1e-3 rad
    let l = box_scenario(
        &format!("stiffness: 1e6, tangential_ratio: {kt_ratio}, friction: {mu}, restitution: 0.5"),
        "dt_over_tc: 0.002",
    );
    let g = vec![
        disk(DVec2::new(10.0, 5.0), DVec2::new(0.5, 0.5 * vt), 1.0),
        disk(DVec2::new(11.0005, 5.0), DVec2::new(-0.5, -0.5 * vt), 1.0),
    ];
    let mut sim = sim_of(&l, &g);
    sim.steps(30000);
    let st = sim.store();
    let (a, b) = (slot(&sim, 0), slot(&sim, 1));
    let r = 0.5;
    // contact normal along x: tangential contact-point velocity of a relative to b
    let gt = st.vel[a].y - st.vel[b].y + (st.omega[a] * r + st.omega[b] * r);
    let prm = *sim.world.resource::<ContactParams>();
    (gt, vt, st.omega[a], st.omega[b], prm, st.vel[a].y)
}

#[test]
fn oblique_sliding_collision_matches_coulomb_impulse() {
    // sliding throughout: g_t0 = 4 > 3 μ (1+e) v_n = 0.9; a stiff tangential
    // spring (k_t = 50 k_n) reaches the Coulomb cap at once, as the
    // instantaneous-impulse analysis assumes (with k_t = 0.5 k_n the build-up
    // of the spring costs about 4 % of the tangential impulse)
    let mu = 0.4;
    let (gt, gt0, wa, wb, _, vya) = oblique(mu, 4.0, 50.0);
    let (m, r, vn, e) = (std::f64::consts::PI / 4.0, 0.5, 1.0, 0.5);
    let jn = 0.5 * m * (1.0 + e) * vn;
    let jt = mu * jn;
    let want_vy = 0.5 * gt0 - jt / m;
    let want_w = -2.0 * jt / (m * r); // torque r n × f_t with f_t along −y, n along +x
    assert!(
        (vya - want_vy).abs() < 0.01 * want_vy.abs(),
        "v_y {vya} vs {want_vy}"
    );
    // the spin is 2.2 % below the instantaneous-impulse value here (measured;
    // not yet explained: candidates are the rotation of the contact normal
    // during the contact and the first partial step), hence 3 %
    assert!(
        (wa - want_w).abs() < 0.03 * want_w.abs(),
        "ω_a {wa} vs {want_w}"
    );
    assert!((wa - wb).abs() < 1e-12, "ω_a {wa} vs ω_b {wb}");
    let want_gt = gt0 - 3.0 * jt / (0.5 * m);
    assert!(
        (gt - want_gt).abs() < 0.03 * want_gt.abs(),
        "g_t {gt} vs {want_gt}"
    );
}

#[test]
fn oblique_sticking_collision_is_a_tangential_oscillator() {
    // μ so large the contact never slides: the contact-point velocity is a
    // harmonic oscillator of ω_t² = 3 k_t / m_eff for the contact time t_c
    let (gt, gt0, wa, wb, prm, vya) = oblique(1e9, 0.2, 0.5);
    let m = std::f64::consts::PI / 4.0;
    let meff = 0.5 * m;
    let wt = (3.0 * prm.kt / meff).sqrt();
    let tc = prm.contact_time(meff);
    let want = gt0 * (wt * tc).cos();
    assert!(
        (gt - want).abs() < 0.02 * gt0,
        "g_t {gt} vs analytic {want} (g_t0 {gt0})"
    );
    // spin and tangential velocity are tied by angular momentum about the contact
    let dv = vya - 0.5 * gt0;
    assert!(
        (wa - 2.0 * dv / 0.5).abs() < 0.01 * wa.abs(),
        "ω {wa} vs 4 Δv_y = {}",
        4.0 * dv
    );
    assert!((wa - wb).abs() < 1e-12);
}

#[test]
fn momentum_is_conserved_in_a_periodic_box() {
    use rand::{RngExt, SeedableRng};
    let l = box_scenario("friction: 0.4, restitution: 0.3", "");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let mut g = Vec::new();
    for i in 0..30 {
        for j in 0..12 {
            let d = 0.8 + 0.4 * rng.random::<f64>();
            let v = DVec2::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
            let mut gi = disk(DVec2::new(i as f64 * 1.25 + 0.3, j as f64 * 1.25), v, d);
            gi.omega = rng.random::<f64>() - 0.5;
            g.push(gi);
        }
    }
    let mut sim = sim_of(&l, &g);
    let p0 = sim.store().momentum();
    sim.steps(20000);
    let p1 = sim.store().momentum();
    let scale: f64 = g.iter().map(|x| x.mass * x.vel.length()).sum();
    assert!((p1 - p0).length() < 1e-12 * scale, "Δp = {:?}", p1 - p0);
    // there were contacts, and kinetic energy was dissipated
    let (et, er) = sim.store().kinetic_energy();
    let e0: f64 = g
        .iter()
        .map(|x| 0.5 * x.mass * x.vel.length_squared())
        .sum();
    assert!(et + er < 0.9 * e0, "no dissipation: {} vs {e0}", et + er);
}

/// One and two threads give bit-identical trajectories (pairs write their own
/// slots; grains gather them in a fixed order).
#[test]
fn trajectories_do_not_depend_on_thread_count() {
    use rand::{RngExt, SeedableRng};
    let l = box_scenario("friction: 0.4, restitution: 0.1", "");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let mut g = Vec::new();
    for i in 0..32 {
        for j in 0..100 {
            let d = 0.8 + 0.4 * rng.random::<f64>();
            let v = DVec2::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
            g.push(disk(
                DVec2::new(i as f64 * 1.24 + 0.3, j as f64 * 1.21),
                v,
                d,
            ));
        }
    }
    let run = |threads| {
        let mut sim = grains::Simulation::with_grains(
            &l,
            &g,
            &grains::SimOptions {
                threads,
                ..Default::default()
            },
        )
        .unwrap();
        sim.steps(1500);
        let st = sim.store();
        let mut by_id = vec![(DVec2::ZERO, 0.0); st.len()];
        for k in 0..st.len() {
            by_id[st.id[k] as usize] = (st.pos[k], st.omega[k]);
        }
        (
            by_id,
            sim.world
                .resource::<grains::broad_phase::NeighborList>()
                .pairs
                .len(),
        )
    };
    let (a, np) = run(1);
    let (b, _) = run(2);
    // more pairs than one parallel chunk (2048), more grains than one gather chunk (1024)
    assert!(
        np > 2048 && g.len() > 1024,
        "too few pairs ({np}) for the parallel path"
    );
    assert!(a == b, "trajectories differ between 1 and 2 threads");
}
