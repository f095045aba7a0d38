//! Rigid bodies (issue 17): grain–body collisions against the analytic
//! values (restitution, contact time, the Coulomb impulse, the rigid-body
//! impulse balance), sticking and sliding on a tilted body, momentum and
//! energy conservation with a free body, a walled cell with a free rod
//! (energy closure, bit-identical resume on other thread counts), and
//! every bad declaration's positioned error.

mod common;
use common::*;
use glam::DVec2;
use grains::bodies::{BodyState, states};
use grains::contact::ContactParams;
use grains::contact::NormalLaw;
use grains::contact::laws::{NormalModel, PairGeometry};
use grains::{GrainsError, LoadedScenario, SimOptions, Simulation};
use std::f64::consts::PI;

/// A periodic box (no walls, no observables) with the given contact and
/// time settings, bodies and extra top-level fields.
fn scene(contact: &str, time: &str, bodies: &str, extra: &str) -> LoadedScenario {
    let src = format!(
        "(cell: (width: 40.0), contact: ({contact}), time: ({time}), observables: [], bodies: [{bodies}], {extra})"
    );
    LoadedScenario::from_str(&src, "test").unwrap_or_else(|e| panic!("{e}"))
}

fn body(sim: &mut Simulation, k: usize) -> BodyState {
    states(&mut sim.world)[k].clone()
}

/// A disk falling onto the flat top edge (z = 1) of a fixed polygon at
/// velocity `v` (x, z), with `contact`: (restitution measured from the
/// normal velocities, contact duration from the first overlap to the end
/// of the no-tension force, final tangential velocity, final spin,
/// contact time of the law, grain mass).
fn flat_edge(contact: &str, v: DVec2) -> (f64, f64, f64, f64, f64, f64) {
    let l = scene(
        contact,
        "dt_over_tc: 0.005",
        "(shape: Polygon(vertices: [(-8.0, -1.0), (8.0, -1.0), (8.0, 1.0), (-8.0, 1.0)]), position: (20.0, 0.0), motion: Fixed)",
        "",
    );
    let g = vec![disk(DVec2::new(16.0, 1.52), v, 1.0)];
    let mut sim = sim_of(&l, &g);
    let prm = *sim.world.resource::<ContactParams>();
    let m = g[0].mass;
    let r = 0.5;
    let dt = sim.clock().dt;
    // the law's force before the no-tension cut, whose zero ends the contact
    let raw = |delta: f64, ddelta: f64| match prm.normal {
        NormalModel::Linear(l) => l.kn * delta + l.damp_prefactor * m.sqrt() * ddelta,
        NormalModel::Hertz(h) => {
            let p = h.pair(PairGeometry { meff: m, reff: r });
            let d = delta.max(0.0);
            p.k * d * d.sqrt() + p.eta * d.sqrt().sqrt() * ddelta
        }
    };
    // overlap and the uncut force from the synchronised state
    let state = |sim: &Simulation| {
        let st = sim.store();
        let delta = r - (st.pos[0].y - 1.0);
        let ddelta = -st.vel[0].y;
        (delta, raw(delta, ddelta), st.vel[0], st.omega[0])
    };
    let (mut t_start, mut t_end) = (None, None);
    let mut prev = state(&sim);
    for k in 1..200_000 {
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
    let tc = prm.contact_time_of(PairGeometry { meff: m, reff: r }, v.y.abs());
    (
        prev.2.y / -v.y,
        t_end.unwrap() - t_start.unwrap(),
        prev.2.x,
        prev.3,
        tc,
        m,
    )
}

/// Normal incidence on a polygon's flat edge, for the linear and the
/// Hertz–Mindlin laws: the realised restitution and the contact time are
/// the law's against a wall of infinite mass (Hertz's at the impact
/// speed, with the grain's radius on the flat side). At
/// dt = t_c/200 the disk–disk collisions of `tests/collisions.rs` are
/// within 1 % (the velocity-Verlet error at this step), and so must these
/// (the same integrator and law, the mass of the grain alone).
#[test]
fn disk_on_a_flat_edge_has_the_law_restitution_and_contact_time() {
    for law in [
        "",
        "normal: \"hertz\", tangential: \"mindlin\", young_modulus: 1e4, poisson_ratio: 0.3,",
    ] {
        for e in [0.1, 0.5, 0.9] {
            let (er, dur, _, _, tc, _) = flat_edge(
                &format!("{law} friction: 0.0, restitution: {e}"),
                DVec2::new(0.0, -0.5),
            );
            eprintln!("{law} e = {e}: measured {er:.5}, contact {dur:.5e} vs t_c {tc:.5e}");
            assert!((er - e).abs() < 0.01 * e, "e = {e}: measured {er}");
            assert!((dur - tc).abs() < 0.01 * tc, "e = {e}: {dur} vs {tc}");
        }
    }
}

/// Oblique incidence with friction, sliding throughout the contact (the
/// tangential speed 2 is above 3 μ (1+e) v_n = 0.9, the limit below which
/// a disk of I = m r²/2 stops slipping): the normal restitution is still
/// the law's, the tangential velocity loses μ (1+e) v_n and the spin gains
/// −2 μ (1+e) v_n / r. The spring loads from zero at the start of the
/// contact, below the cap for a time ≈ μ c v_n / (k_t v_t) (c the dashpot):
/// at k_t = k_n/2 that is ~40 of the contact's 200 steps and the impulse
/// falls 1.8 % short (measured), at k_t = 4 k_n (used here) 0.2 %
/// (measured); tolerance 1 %.
#[test]
fn oblique_sliding_impact_takes_the_coulomb_impulse() {
    let (e, mu) = (0.5, 0.4);
    let (vt, vn) = (2.0, 0.5);
    let (er, dur, vt_end, w_end, tc, _) = flat_edge(
        &format!("friction: {mu}, tangential_ratio: 4.0, restitution: {e}"),
        DVec2::new(vt, -vn),
    );
    let jt = mu * (1.0 + e) * vn;
    let w_expected = -2.0 * jt / 0.5;
    eprintln!(
        "oblique: e {er:.5} contact {dur:.4e} (t_c {tc:.4e}); Δv_t {:.5} vs {:.5}; ω {w_end:.5} vs {w_expected:.5}",
        vt - vt_end,
        jt
    );
    assert!((er - e).abs() < 0.01 * e, "{er}");
    assert!((dur - tc).abs() < 0.01 * tc);
    assert!(((vt - vt_end) - jt).abs() < 0.01 * jt, "{vt_end}");
    assert!(
        (w_end - w_expected).abs() < 0.01 * w_expected.abs(),
        "{w_end}"
    );
}

/// A disk resting on the top face of a fixed cuboid tilted by θ, under a
/// uniform body force g = 1 towards −z. `spin`: whether the disk may turn.
/// Returns its displacement along the slope (uphill positive) at the end,
/// its acceleration along the slope over the second half of the run, and
/// the slip speed of its contact point then.
fn on_slope(tan_theta: f64, mu: f64, spin: bool) -> (f64, f64, f64) {
    let theta = tan_theta.atan();
    let l = scene(
        &format!("friction: {mu}, tangential_ratio: 0.5, restitution: 0.5"),
        "dt_over_tosc: 0.02",
        &format!(
            "(shape: Cuboid(half_extents: (12.0, 1.0)), position: (20.0, 0.0), angle: {theta}, motion: Fixed)"
        ),
        "forcing: [Zone(direction: Z, amplitude: -1.0, anchor: Center, profile: Uniform)]",
    );
    let n = DVec2::new(-theta.sin(), theta.cos());
    let t_up = DVec2::new(theta.cos(), theta.sin());
    let m = PI / 4.0;
    let prm = ContactParams::new(1e4, 0.5, mu, 0.5).unwrap();
    let delta0 = m * theta.cos() / prm.kn;
    let x0 = DVec2::new(20.0, 0.0) + (1.0 + 0.5 - delta0) * n;
    let mut sim = sim_of(&l, &[disk(x0, DVec2::ZERO, 1.0)]);
    if !spin {
        sim.world
            .resource_mut::<grains::GrainStore>()
            .inv_inertia
            .fill(0.0);
    }
    let dt = sim.clock().dt;
    let steps = (4.0 / dt) as u64;
    sim.steps(steps / 2);
    let v_half = sim.store().vel[0].dot(t_up);
    sim.steps(steps - steps / 2);
    let st = sim.store();
    let v_end = st.vel[0].dot(t_up);
    let slip = (st.vel[0] + st.omega[0] * (-0.5 * n).perp()).dot(t_up);
    let a = (v_end - v_half) / ((steps - steps / 2) as f64 * dt);
    ((st.pos[0] - x0).dot(t_up), a, slip)
}

/// Without rotation, the disk is a block: it sticks below tan θ = μ_p (it
/// creeps only by the spring's deflection, m g sin θ / k_t ≈ 5e-5 d;
/// bound 1e-3 d) and slides above with a = g (sin θ − μ cos θ) (measured
/// within 1e-4 relative: the Coulomb cap is exact once sliding; tolerance
/// 1 %). Free to turn, it rolls without slipping for tan θ < 3 μ_p with
/// a = (2/3) g sin θ (same tolerance; the contact point's slip speed
/// stays at the spring's creep, below 1e-3).
#[test]
fn a_disk_on_a_tilted_body_sticks_below_mu_and_slides_above() {
    let mu = 0.4;
    let (s, a, _) = on_slope(0.3, mu, false);
    eprintln!("tan θ = 0.3, no spin: moved {s:.3e}, a = {a:.3e}");
    assert!(s.abs() < 1e-3, "sticks: moved {s}");
    for tan in [0.5, 0.8] {
        let th = f64::atan(tan);
        let (s, a, _) = on_slope(tan, mu, false);
        let expected = -(th.sin() - mu * th.cos());
        eprintln!("tan θ = {tan}, no spin: moved {s:.3e}, a = {a:.5} vs {expected:.5}");
        assert!(s < -0.1, "slides down: {s}");
        assert!(
            (a - expected).abs() < 0.01 * expected.abs(),
            "{a} vs {expected}"
        );
    }
    let th = f64::atan(0.5);
    let (s, a, slip) = on_slope(0.5, mu, true);
    let expected = -2.0 / 3.0 * th.sin();
    eprintln!("tan θ = 0.5, rolling: moved {s:.3e}, a = {a:.5} vs {expected:.5}, slip {slip:.2e}");
    assert!(
        (a - expected).abs() < 0.01 * expected.abs(),
        "{a} vs {expected}"
    );
    assert!(slip.abs() < 1e-3, "rolls without slipping: {slip}");
}

/// A disk hits a free rectangle (a polygon) off-centre, frictionless: the
/// body takes the impulse J = (1+e) v₀ m* with 1/m* = 1/m + 1/M + b²/I
/// (its effective mass at the lever b), turns at ω = −b J / I and moves at
/// −J/M; momentum and angular momentum about the origin are conserved to
/// rounding (both forces act at the grain's surface point). The body
/// turns by ~1e-3 rad during the contact, which moves the lever and the
/// normal slightly: the impulse agrees to 0.1 % (measured), tolerance 1 %.
#[test]
fn a_free_polygon_hit_off_centre_takes_the_rigid_body_impulse() {
    let e = 0.5;
    let b = 1.2;
    let l = scene(
        &format!("friction: 0.0, restitution: {e}"),
        "dt_over_tc: 0.005",
        "(shape: Polygon(vertices: [(-2.0, -0.5), (2.0, -0.5), (2.0, 0.5), (-2.0, 0.5)]), position: (20.0, 0.0))",
        "",
    );
    let v0 = 1.0;
    let g = vec![disk(DVec2::new(20.0 + b, 1.03), DVec2::new(0.0, -v0), 1.0)];
    let mut sim = sim_of(&l, &g);
    let bodies = grains::bodies::bodies(&mut sim.world);
    let (mm, ii) = (bodies[0].mass, bodies[0].inertia);
    assert!((mm - 4.0).abs() < 1e-12 && (ii - 4.0 * 17.0 / 12.0).abs() < 1e-9);
    let m = g[0].mass;
    let mom = |sim: &mut Simulation| {
        let bs = body(sim, 0);
        let st = sim.store();
        let p = m * st.vel[0] + mm * bs.vel;
        let lz = m * st.pos[0].perp_dot(st.vel[0])
            + 0.5 * m * 0.25 * st.omega[0]
            + mm * bs.pos.perp_dot(bs.vel)
            + ii * bs.omega;
        (p, lz)
    };
    let (p0, l0) = mom(&mut sim);
    let mut touched = false;
    for _ in 0..100_000 {
        sim.step();
        let c = sim
            .world
            .resource::<grains::bodies::BodyContacts>()
            .touching();
        touched |= c > 0;
        if touched && c == 0 {
            break;
        }
    }
    sim.steps(10);
    let (p1, l1) = mom(&mut sim);
    let bs = body(&mut sim, 0);
    let j = (1.0 + e) * v0 / (1.0 / m + 1.0 / mm + b * b / ii);
    eprintln!(
        "body V = {:?}, ω = {:.6} vs −J/M = {:.6}, −bJ/I = {:.6}; ΔP = {:?}, ΔL = {:.2e}",
        bs.vel,
        bs.omega,
        -j / mm,
        -b * j / ii,
        p1 - p0,
        l1 - l0
    );
    assert!((p1 - p0).length() < 1e-12, "momentum {p0} → {p1}");
    assert!((l1 - l0).abs() < 1e-11, "angular momentum {l0} → {l1}");
    assert!((bs.vel.y + j / mm).abs() < 0.01 * j / mm, "{:?}", bs.vel);
    assert!(
        (bs.omega + b * j / ii).abs() < 0.01 * b * j / ii,
        "{}",
        bs.omega
    );
    let vg = sim.store().vel[0].y;
    assert!((vg - (-v0 + j / m)).abs() < 0.01 * j / m, "{vg}");
}

/// A small deterministic generator in [−1, 1) (test input only).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// A periodic box of 300 grains flying about a free compound body (a
/// cuboid with a ball at one end), frictional: the total momentum of
/// grains and body is conserved to rounding (every contact force acts on
/// both, opposite), and the energy budget closes: with no input work, the
/// kinetic energy lost equals the dissipation booked, to the integration
/// error (measured 2e-5 of the initial kinetic energy; bound 1e-3).
#[test]
fn momentum_and_energy_are_conserved_in_a_box_with_a_free_body() {
    let l = LoadedScenario::from_str(
        "(cell: (width: 40.0), contact: (friction: 0.4, restitution: 0.7), \
         observables: [EnergyBudget(every: 100)], \
         bodies: [(shape: Compound(parts: [(shape: Cuboid(half_extents: (3.0, 0.8))), \
         (shape: Ball(radius: 1.2), position: (3.0, 0.0))]), position: (20.0, 0.0), \
         angle: 0.3, velocity: (0.5, -0.2), angular_velocity: 0.4)])",
        "box",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let mut rng = Lcg(3);
    let mut g = Vec::new();
    for a in 0..30 {
        for c in 0..10 {
            let p = DVec2::new(
                0.7 + 1.3 * a as f64,
                -8.0 + 1.6 * c as f64 + if c >= 5 { 3.0 } else { 0.0 },
            );
            if (p - DVec2::new(21.5, 0.0)).length() < 5.5 {
                continue;
            }
            let mut d = disk(
                p,
                0.8 * DVec2::new(rng.next(), rng.next()),
                1.0 + 0.2 * rng.next(),
            );
            d.omega = rng.next();
            g.push(d);
        }
    }
    let mut sim = sim_of(&l, &g);
    let bodies = grains::bodies::bodies(&mut sim.world);
    let mm = bodies[0].mass;
    let total = |sim: &mut Simulation| {
        let b = body(sim, 0);
        sim.store().momentum() + mm * b.vel
    };
    let p0 = total(&mut sim);
    let scale: f64 = g.iter().map(|x| x.mass * x.vel.length()).sum();
    let mut max_touch = 0;
    for _ in 0..60 {
        sim.steps(100);
        let c = sim
            .world
            .resource::<grains::bodies::BodyContacts>()
            .touching();
        max_touch = max_touch.max(c);
    }
    let p1 = total(&mut sim);
    let eb = sim
        .world
        .resource::<grains::observe::energy::EnergyBudget>();
    let first = eb.rows.first().copied().unwrap();
    let last = eb.rows.last().copied().unwrap();
    let ke0: f64 = g
        .iter()
        .map(|x| {
            0.5 * x.mass * x.vel.length_squared()
                + 0.25 * x.mass * x.radius * x.radius * x.omega * x.omega
        })
        .sum();
    let (_, residual) = last.window(&first);
    let lost = (first.kinetic + first.u_plugin) - (last.kinetic + last.u_plugin);
    eprintln!(
        "ΔP = {:?} (scale {scale:.3}), body contacts at most {max_touch}; residual {residual:.3e} of KE₀ {ke0:.3}, kinetic lost {lost:.3}",
        p1 - p0
    );
    assert!(max_touch > 0, "the body was hit");
    assert!(lost > 0.05 * ke0, "the contacts dissipated: {lost}");
    assert!((p1 - p0).length() < 1e-12 * scale, "{p0} → {p1}");
    assert!(residual.abs() < 1e-3 * ke0, "residual {residual}");
}

/// A small walled cell (400 grains, 16 d wide, buffer layers) with a free
/// capsule rod 5 d long at its centre and a fixed ball on the bottom wall,
/// compressed and sheared a little.
const ROD_CELL: &str = r#"(
    name: "rod_cell",
    seed: 5,
    grains: (count: 400, polydispersity: 0.2),
    cell: (width: 16.0),
    walls: (speed: 0.5),
    run: (max_prepare_time: 8.0, warmup_strain: 0.02, steady: None, strain: 0.06, checkpoint_every: 100000),
    forcing: [BufferLayers(amplitude: 0.15, thickness: 5.0, sigma: 1.0)],
    bodies: [
        (name: "rod", shape: Capsule(length: 5.0, radius: 0.5), position: (8.0, 0.0), angle: 0.2),
        (name: "bump", shape: Ball(radius: 1.0), position: (2.0, 2.0), anchor: BottomWall, motion: Fixed),
    ],
    observables: [TimeSeries(every: 100), EnergyBudget(every: 100)],
)"#;

fn fresh_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("grains-bodies-{}-{name}", std::process::id()));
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

fn files(dir: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    ["timeseries.csv", "energy.csv", "bodies.csv"]
        .iter()
        .map(|n| (n.to_string(), std::fs::read(dir.join(n)).unwrap()))
        .collect()
}

/// The rod cell: the loose start puts no grain across a body (and all 400
/// of them in the cell), the fixed ball keeps its place above the bottom wall as
/// the servo moves the wall, the energy budget closes to < 1e-3 since shearing began
/// (measured 7.6e-5), the rod is touched by the
/// grains, and a run stopped mid-way on two threads and resumed on one
/// writes the same files, bit for bit, as the uninterrupted one-thread run
/// (the bodies' state and candidate lists with their springs are in the
/// checkpoint; the body sums are formed in a fixed order).
#[test]
fn a_cell_with_a_free_rod_closes_its_energy_and_resumes_bit_identically() {
    let l = LoadedScenario::from_str(ROD_CELL, "rod_cell.ron").unwrap_or_else(|e| panic!("{e}"));
    let da = fresh_dir("full");
    let mut full = Simulation::new(&l, &opts(&da, 1)).unwrap();
    // the loose start leaves the bodies' sites empty
    let (bottom, top) = full.walls().unwrap();
    let placed = grains::bodies::placements(&l.scenario, Some([bottom.z, top.z]));
    let st = full.store();
    assert_eq!(st.n_free, 400);
    for k in 0..st.len() {
        for p in &placed {
            assert!(
                !p.overlaps(st.pos[k], st.radius[k], st.width),
                "grain {k} starts in a body"
            );
        }
    }
    let m = full.run_to_end(Some(&da)).unwrap();
    assert_eq!(m.status, "completed");
    let closure = m.energy_closure.unwrap();
    let bs = body(&mut full, 0);
    let log = std::fs::read_to_string(da.join("bodies.csv")).unwrap();
    let touched = log
        .lines()
        .skip(1)
        .filter(|r| r.rsplit(',').next().is_some_and(|c| c != "0"))
        .count();
    eprintln!(
        "steps {}, closure {closure:.3e}, rod at {:?} angle {:.3}, rows with contacts {touched}",
        m.steps, bs.pos, bs.angle
    );
    assert!(closure < 1e-3, "closure {closure}");
    assert!(touched > 10, "the grains touch the rod");
    // the fixed bump follows the bottom wall's z, which the servo moved
    let bump = body(&mut full, 1);
    let (bottom, _) = full.walls().unwrap();
    eprintln!("bump at {:?}, bottom wall at z = {}", bump.pos, bottom.z);
    assert!(bottom.z > 1.0, "the bottom wall moved in: {}", bottom.z);
    assert!((bump.pos.y - bottom.z - 2.0).abs() < 1e-9 && bump.pos.x == 2.0);
    let db = fresh_dir("pieces");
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
    assert_eq!(body(&mut sim, 0), bs, "the rod's state");
    for ((n, a), (_, b)) in files(&da).iter().zip(files(&db)) {
        assert!(*a == b, "{n} differs after the resume");
    }
}

/// The error a scenario with this `bodies` entry gets.
fn body_error(body: &str, extra: &str) -> GrainsError {
    let src = format!("(\n  cell: (width: 40.0),\n  {extra}\n  bodies: [\n    {body},\n  ],\n)");
    match LoadedScenario::from_str(&src, "bad.ron") {
        Ok(_) => panic!("accepted: {body}"),
        Err(e) => e,
    }
}

/// Every bad declaration is an error on its dotted field, with the field's
/// line and column, and `grains check` and `grains run` exit with status 2
/// (never a panic).
#[test]
fn bad_body_declarations_get_positioned_errors() {
    let cases: &[(&str, &str, &str)] = &[
        ("(shape: Ball(radius: 0.0))", "", "bodies[0].shape.radius"),
        (
            "(shape: Cuboid(half_extents: (1.0, -2.0)))",
            "",
            "bodies[0].shape.half_extents",
        ),
        (
            "(shape: Capsule(length: 0.5, radius: 0.5))",
            "",
            "bodies[0].shape.length",
        ),
        (
            "(shape: Polygon(vertices: [(0.0, 0.0), (2.0, 0.0), (0.5, 0.5), (0.0, 2.0)]))",
            "",
            "bodies[0].shape.vertices[2]",
        ),
        (
            "(shape: Polygon(vertices: [(0.0, 0.0), (2.0, 0.0)]))",
            "",
            "bodies[0].shape.vertices",
        ),
        (
            "(shape: Compound(parts: [(shape: Ball(radius: 1.0)), (shape: Ball(radius: -1.0), position: (1.0, 0.0))]))",
            "",
            "bodies[0].shape.parts[1].shape.radius",
        ),
        ("(shape: Compound(parts: []))", "", "bodies[0].shape.parts"),
        (
            "(shape: Ball(radius: 1.0), mass: 0.0)",
            "",
            "bodies[0].mass",
        ),
        (
            "(shape: Ball(radius: 1.0), density: 1.0, mass: 2.0)",
            "",
            "bodies[0].mass",
        ),
        (
            "(shape: Ball(radius: 1.0), inertia: 2.0)",
            "",
            "bodies[0].inertia",
        ),
        (
            "(shape: Ball(radius: 1.0), density: 1e-6)",
            "",
            "bodies[0].density",
        ),
        (
            "(shape: Cuboid(half_extents: (3.0, 1.0)), anchor: BottomWall, position: (5.0, 0.5))",
            "",
            "bodies[0].position",
        ),
        (
            "(shape: Ball(radius: 2.0), position: (5.0, 24.0))",
            "",
            "bodies[0].position",
        ),
        (
            "(shape: Capsule(length: 38.0, radius: 0.5))",
            "",
            "bodies[0].shape",
        ),
        (
            "(shape: Ball(radius: 1.0), motion: Tethered(stiffness: 0.0))",
            "",
            "bodies[0].motion.stiffness",
        ),
        (
            "(shape: Ball(radius: 1.0), motion: Applied(force: (1.0, inf)))",
            "",
            "bodies[0].motion.force",
        ),
        (
            "(shape: Ball(radius: 1.0)), (shape: Ball(radius: 1.0), position: (1.0, 0.5))",
            "",
            "bodies[1].position",
        ),
        (
            "(shape: Ball(radius: 1.0))",
            "simple_shear: (inertial_number: 0.1), observables: [], grains: (count: 2000),",
            "bodies",
        ),
    ];
    for (body, extra, field) in cases {
        let e = body_error(body, extra);
        eprintln!("{e}");
        match &e {
            GrainsError::Invalid {
                field: f, position, ..
            } => {
                assert_eq!(f, field, "{body}: {e}");
                assert!(position.line.is_some() && position.col.is_some(), "{e}");
            }
            other => panic!("{body}: not a positioned field error: {other}"),
        }
    }
    // the line and column point at the field
    let e = body_error("(shape: Ball(radius: 0.0))", "");
    assert!(e.to_string().contains("bad.ron:5:18"), "{e}");
    // an unknown shape is a syntax error with its position
    let src = "(bodies: [(shape: Blob(radius: 1.0))])";
    assert!(matches!(
        LoadedScenario::from_str(src, "x"),
        Err(GrainsError::Syntax { .. })
    ));
    // the command line: exit status 2 for check and run
    let dir = fresh_dir("bad");
    let path = dir.join("bad.ron");
    std::fs::write(
        &path,
        "(bodies: [(shape: Polygon(vertices: [(0.0, 0.0), (2.0, 0.0), (0.5, 0.5), (0.0, 2.0)]))])",
    )
    .unwrap();
    let out_dir = dir.join("out").to_str().unwrap().to_string();
    for cmd in ["check", "run"] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_grains"))
            .arg(cmd)
            .arg(&path)
            .args(if cmd == "run" {
                vec!["--out", out_dir.as_str(), "--no-cache"]
            } else {
                vec![]
            })
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        eprintln!("grains {cmd}: {err}");
        assert_eq!(out.status.code(), Some(2), "{cmd}: {err}");
        assert!(
            err.contains("bodies[0].shape.vertices[2]") && err.contains(":1:"),
            "{err}"
        );
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// The reference run of [`a_scene_without_bodies_is_bit_identical`]: a
/// small buffered cell (300 grains, 16 d wide), compressed and sheared
/// for 4000 steps with every core observable.
const NO_BODIES: &str = r#"(
    name: "no_bodies_reference",
    seed: 7,
    grains: (count: 300, polydispersity: 0.2),
    cell: (width: 16.0),
    walls: (speed: 0.5),
    run: (max_prepare_time: 2.0, warmup_strain: 0.02, steady: None, strain: 1.0),
    forcing: [BufferLayers(amplitude: 0.15, thickness: 4.0, sigma: 1.0)],
    observables: [
        TimeSeries(every: 100),
        EnergyBudget(every: 100),
        Profiles(every: 100, bin_width: 1.0),
        Snapshots(every: 2000, formats: [Vtk]),
    ],
)"#;

/// FNV-1a, 64 bits.
fn fnv(b: &[u8]) -> u64 {
    b.iter().fold(0xcbf29ce484222325, |h, &x| {
        (h ^ x as u64).wrapping_mul(0x100000001b3)
    })
}

/// A scene without bodies runs exactly as before bodies existed: the
/// files of [`NO_BODIES`] stopped at step 4000 hash to what grains wrote
/// (`grains run FILE --max-steps 4000 --no-cache --threads 1`, FILE
/// holding that text): the series, the profiles and the frame of step
/// 4000, whose VTK arrays hold every bit of every position and velocity.
/// No body plugin is scheduled. The reference was commit fa1ddb4's files
/// until the disk–disk kernel kept the tangential spring as a scalar along
/// the tangent (2026-12-22, `docs/performance.md`): the same contact model,
/// with different rounding, so the trajectories differ in their last bits
/// and the hashes are since those of that commit's kernel (the profiles,
/// empty before the measurement, are unchanged).
#[test]
fn a_scene_without_bodies_is_bit_identical() {
    let l = LoadedScenario::from_str(NO_BODIES, "no_bodies_reference.ron").unwrap();
    let d = fresh_dir("no-bodies");
    let mut sim = Simulation::new(&l, &opts(&d, 1)).unwrap();
    assert!(!sim.plugins.iter().any(|p| p == "bodies"));
    assert!(!sim.systems.iter().any(|s| s.system.contains("body")));
    sim.run_to_step(Some(&d), 4000).unwrap();
    for (f, h) in [
        ("timeseries.csv", 0x84ee2155f83e7c40u64),
        ("energy.csv", 0x3ac28ddd27924731),
        ("profiles.csv", 0x837a71e042a92401),
        ("snapshots/grains_0000004000.vtu", 0xd98295c9aeb1e643),
    ] {
        let got = fnv(&std::fs::read(d.join(f)).unwrap());
        assert_eq!(got, h, "{f}: {got:#x} against the reference {h:#x}");
    }
}

/// A ball on a tether (spring k, dashpot c) to an anchor moving at v_a,
/// no grain near: its stretch is the damped oscillator's,
/// `s(t) = (v₀ − v_a)/ω_d e^{−γt} sin ω_d t` with γ = c/2M and
/// ω_d² = k/M − γ² (velocity Verlet's phase error at ω dt ≈ 1e-3 is
/// ~1e-7 per period; bound 1e-4 of the amplitude), and the budget closes:
/// the tether's work on the ball is its kinetic energy gained (closure
/// below 1e-3, measured 1.4e-8).
#[test]
fn a_tethered_ball_is_a_damped_oscillator_and_closes_its_budget() {
    let (k, c, va, v0) = (10.0, 1.0, 0.1, 0.3);
    let l = LoadedScenario::from_str(
        &format!(
            "(cell: (width: 40.0), observables: [EnergyBudget(every: 100)], \
             bodies: [(shape: Ball(radius: 1.0), position: (20.0, 0.0), velocity: ({v0}, 0.0), \
             motion: Tethered(stiffness: {k}, damping: {c}, anchor_velocity: ({va}, 0.0)))])"
        ),
        "tether",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let mut sim = sim_of(&l, &[disk(DVec2::new(5.0, -15.0), DVec2::ZERO, 1.0)]);
    let mm = PI;
    let gamma = c / (2.0 * mm);
    let wd = (k / mm - gamma * gamma).sqrt();
    let amp = (v0 - va) / wd;
    let dt = sim.clock().dt;
    let mut worst: f64 = 0.0;
    for n in 1..=12 {
        sim.steps(1000);
        let t = (n * 1000) as f64 * dt;
        let s = body(&mut sim, 0).pos.x - 20.0 - va * t;
        let expected = amp * (-gamma * t).exp() * (wd * t).sin();
        worst = worst.max((s - expected).abs());
    }
    let eb = sim
        .world
        .resource::<grains::observe::energy::EnergyBudget>();
    let (first, last) = (eb.rows[0], *eb.rows.last().unwrap());
    let closure = last.closure(&first);
    eprintln!(
        "tether: worst |s − s_exact| = {worst:.3e} of amplitude {amp:.4}; W = {:.4e}, closure {closure:.3e}",
        last.w_plugin - first.w_plugin
    );
    assert!(worst < 1e-4 * amp, "{worst}");
    assert!(closure < 1e-3, "{closure}");
}

/// A cuboid at an imposed velocity ploughs through grains at rest,
/// frictional: the grains are pushed (their kinetic energy grows), the
/// plough keeps its velocity, and the work the constraint does to hold it
/// balances the grains' kinetic energy, the springs' and the dissipation
/// (closure below 1e-3; measured 2.5e-7, the integration error).
#[test]
fn an_imposed_plough_does_the_work_the_budget_books() {
    let l = LoadedScenario::from_str(
        "(cell: (width: 40.0), contact: (friction: 0.4, restitution: 0.3), \
         observables: [EnergyBudget(every: 100)], \
         bodies: [(shape: Cuboid(half_extents: (1.0, 1.5)), position: (8.0, 0.0), \
         motion: Imposed(velocity: (1.0, 0.0), angular_velocity: 0.2))])",
        "plough",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let mut g = Vec::new();
    for a in 0..8 {
        for c in 0..6 {
            g.push(disk(
                DVec2::new(11.0 + 1.05 * a as f64, -2.6 + 1.05 * c as f64),
                DVec2::ZERO,
                1.0,
            ));
        }
    }
    let mut sim = sim_of(&l, &g);
    let mut max_touch = 0;
    for _ in 0..50 {
        sim.steps(100);
        max_touch = max_touch.max(
            sim.world
                .resource::<grains::bodies::BodyContacts>()
                .touching(),
        );
    }
    let b = body(&mut sim, 0);
    let eb = sim
        .world
        .resource::<grains::observe::energy::EnergyBudget>();
    let (first, last) = (eb.rows[0], *eb.rows.last().unwrap());
    let closure = last.closure(&first);
    let w = last.w_plugin - first.w_plugin;
    eprintln!(
        "plough: at most {max_touch} contacts, W = {w:.4e}, grains' KE {:.4e}, closure {closure:.3e}",
        last.kinetic
    );
    assert_eq!(b.vel, DVec2::new(1.0, 0.0));
    assert!(max_touch >= 2 && last.kinetic > 0.01 && w > 0.0);
    assert!(closure < 1e-3, "{closure}");
}

/// A grain thrown at a fixed body at 10 √(P/ρ) overlaps it by about
/// v √(m/k_n) ≈ 0.09 d, above `watchdog.max_overlap` = 0.05: the watchdog
/// stops the run with an `overlap` diagnostic naming the grain; at 1 √(P/ρ)
/// (0.009 d) it does not.
#[test]
fn a_grain_driven_into_a_body_trips_the_watchdog() {
    for (v, trips) in [(10.0, true), (1.0, false)] {
        let l = scene(
            "friction: 0.0, restitution: 0.9",
            "",
            "(shape: Cuboid(half_extents: (4.0, 1.0)), position: (20.0, 0.0), motion: Fixed)",
            "watchdog: (every: 1)",
        );
        let mut sim = sim_of(&l, &[disk(DVec2::new(20.0, 1.6), DVec2::new(0.0, -v), 1.0)]);
        sim.steps(2000);
        let h = sim.halted().cloned();
        eprintln!("v = {v}: {h:?}");
        assert_eq!(h.is_some(), trips, "{h:?}");
        if let Some(d) = h {
            assert_eq!((d.limit.as_str(), d.grain), ("overlap", Some(0)));
            assert!(d.value > 0.05 && d.value < 0.12, "{}", d.value);
        }
    }
}
