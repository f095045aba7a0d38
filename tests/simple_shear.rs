//! Simple shear in a Lees–Edwards box: the boundary's kinematics (a grain
//! crossing it, a pair interacting across it), momentum conservation
//! across it, a steady run against the walled calibration, restart from a
//! checkpoint, and positioned errors.

mod common;

use common::disk;
use glam::DVec2;
use grains::broad_phase::{NeighborList, OPEN};
use grains::simple_shear::{self, LeBox};
use grains::store::GrainInit;
use grains::{GrainsError, LoadedScenario, SimOptions, Simulation};

/// A frictional simple-shear scenario of `count` grains, 16 d wide; the
/// extra fields go into `simple_shear: (..)`. At the former default dt =
/// t_c/50: the frozen-servo tolerance and the resume test's stopping step
/// (7000, inside the warm-up) are set in steps of that dt.
fn scenario(count: usize, seed: u64, extra: &str, run: &str) -> LoadedScenario {
    let src = format!(
        "(name: \"ss\", seed: {seed}, grains: (count: {count}), cell: (width: 16.0), \
         time: (dt_over_tc: 0.02), \
         contact: (friction: 0.4), simple_shear: (inertial_number: 0.1, {extra}), \
         run: ({run}), observables: [])"
    );
    LoadedScenario::from_str(&src, "ss.ron").expect("valid simple-shear scenario")
}

fn one_thread() -> SimOptions {
    SimOptions {
        threads: 1,
        ..Default::default()
    }
}

/// The servo frozen (τ_s = 10¹² t_c: ḣ/h below 1e-13 per time unit), for
/// tests of the boundary at fixed height.
const FROZEN: &str = "servo_time: 1e12";

/// A box of height `h` holding `grains`, the servo frozen.
fn frozen_box(grains: &[GrainInit], h: f64) -> Simulation {
    let l = scenario(256, 1, FROZEN, "");
    Simulation::simple_shear_with_grains(&l, grains, h, &one_thread()).unwrap()
}

/// A free grain moving up through the top of the box reappears at the
/// bottom with x − δ and u_x − γ̇H: its velocity relative to the local
/// affine flow γ̇ (z − H/2) is the one it has on its unwrapped trajectory
/// (where the flow is γ̇H faster), and its x is the unwrapped
/// trajectory's less δ(t). No force acts, so the only error is rounding
/// (positions ~20 d: 1e-9 is many orders above it).
#[test]
fn crossing_grain_keeps_its_velocity_relative_to_the_affine_flow() {
    let h = 12.0;
    let l = scenario(256, 1, FROZEN, "");
    let gd = simple_shear::gamma_dot(&l.scenario, l.scenario.simple_shear.as_ref().unwrap());
    let (z0, x0) = (h - 0.05, 5.0);
    let peculiar = DVec2::new(0.03, 0.4);
    let v0 = peculiar + DVec2::new(gd * (z0 - 0.5 * h), 0.0);
    let mut sim = frozen_box(&[disk(DVec2::new(x0, z0), v0, 1.0)], h);
    let dt = sim.clock().dt;
    let n = 3000u64;
    sim.steps(n);
    let b = sim.world.resource::<LeBox>().clone();
    assert_eq!(b.crossings, 1, "the grain crossed the top once");
    assert!(
        (b.height - h).abs() < 1e-9,
        "frozen servo: H = {}",
        b.height
    );
    let st = sim.store();
    let (p, v) = (st.pos[0], st.vel[0]);
    let t = n as f64 * dt;
    let z_expect = z0 + v0.y * t - h;
    assert!(z_expect > 0.0 && z_expect < 1.0, "test set-up: {z_expect}");
    assert!((p.y - z_expect).abs() < 1e-9, "z {} vs {z_expect}", p.y);
    // the velocity relative to the affine flow at its new place is the one
    // relative to the flow at its unwrapped place z + H
    let rel = v - DVec2::new(b.affine_vx(p.y), 0.0);
    let rel_unwrapped = v0 - DVec2::new(b.affine_vx(p.y + h), 0.0);
    assert!(
        (rel - rel_unwrapped).length() < 1e-9,
        "relative velocity {rel} vs {rel_unwrapped}"
    );
    // (the free grain rose by v_z t through the flow: its relative velocity
    // is the initial one less γ̇ v_z t)
    assert!((rel.x - (peculiar.x - gd * v0.y * t)).abs() < 1e-9);
    // (γ̇H at the crossing: the frozen servo has drifted H by ~1e-10)
    assert!(
        (v.x - (v0.x - gd * h)).abs() < 1e-9,
        "u_x jumped by −γ̇H: {} vs {}",
        v.x,
        v0.x - gd * h
    );
    // x: the unwrapped trajectory less the image shift δ(t) = γ̇ H t
    let w = st.width;
    let x_expect = (x0 + v0.x * t - gd * h * t).rem_euclid(w);
    let mut dx = (p.x - x_expect).abs();
    dx = dx.min(w - dx);
    assert!(dx < 1e-9, "x {} vs {x_expect}", p.x);
}

/// The force on `i` after one step, and the sum of the two grains' forces.
fn pair_force(grains: &[GrainInit], h: f64, shift: f64) -> (DVec2, DVec2, f64) {
    let mut sim = frozen_box(grains, h);
    sim.world.resource_mut::<LeBox>().shift = shift;
    sim.world.resource_mut::<LeBox>().ref_shift = shift;
    sim.step();
    let st = sim.store();
    let (a, b) = (st.slot_of[0] as usize, st.slot_of[1] as usize);
    let kn = sim.world.resource::<grains::contact::ContactParams>().kn;
    (st.force[a], st.force[a] + st.force[b], kn)
}

/// Two grains touching across the z boundary (the image above displaced
/// by δ and moving at +γ̇H) feel the force of the same pair touching
/// inside the box with the same relative position and relative velocity.
/// At zero relative velocity it is the spring alone, k_n δ along the line
/// of centres (no dashpot, no tangential force); with a relative velocity
/// the two configurations agree to rounding (both ≈ 1e-12 of the force).
#[test]
fn pair_across_the_boundary_feels_the_unshifted_force() {
    let h = 12.0;
    let l = scenario(256, 1, FROZEN, "");
    let gd = simple_shear::gamma_dot(&l.scenario, l.scenario.simple_shear.as_ref().unwrap());
    let dv = gd * h;
    let shift = 3.7;
    let sep = DVec2::new(0.5, 0.8); // from i to j (or j's image), |sep| = 0.943
    let d = 0.96; // both diameters: overlap 0.017
    let vi = DVec2::new(0.1, -0.05);
    for rel in [DVec2::ZERO, DVec2::new(0.05, -0.08)] {
        // across: i near the top, j near the bottom; j's image above is at
        // x_j + δ and moves at v_j + γ̇H
        let pi = DVec2::new(6.0, h - 0.3);
        let pj = pi + sep - DVec2::new(shift, h);
        let across = [disk(pi, vi, d), disk(pj, vi + rel - DVec2::new(dv, 0.0), d)];
        // inside: the same pair in the middle of the box
        let qi = DVec2::new(6.0, 0.5 * h - 0.4);
        let inside = [disk(qi, vi, d), disk(qi + sep, vi + rel, d)];
        let (fa, suma, kn) = pair_force(&across, h, shift);
        let (fb, sumb, _) = pair_force(&inside, h, shift);
        let scale = fb.length();
        assert!(scale > 1.0, "the pair is in contact: |f| = {scale}");
        assert!(
            (fa - fb).length() < 1e-9 * scale,
            "across {fa} vs inside {fb}"
        );
        assert!(suma.length() < 1e-12 * scale && sumb.length() < 1e-12 * scale);
        if rel == DVec2::ZERO {
            let overlap = d - sep.length();
            let f = -kn * overlap * sep.normalize();
            assert!(
                (fa - f).length() < 1e-9 * scale,
                "across {fa} vs k_n δ n = {f}"
            );
        }
    }
}

/// Σ m u_x less the jumps booked at the boundary crossings, and Σ m u_z,
/// are conserved in a dense sheared box with contacts across the boundary
/// (pair forces are equal and opposite, images included): they change by
/// rounding only, far below 1e-9 of Σ m |u| over 30 000 steps. The box is
/// compacted first; the servo's affine rescaling of z moves no momentum.
#[test]
fn momentum_is_conserved_across_the_boundary() {
    let l = scenario(256, 2, "", "warmup_strain: 0.0, strain: 0.0");
    let mut sim = Simulation::new(&l, &one_thread()).unwrap();
    // about 2 strain units: the loose start compacts in ≈ 1.5 at I = 0.1
    sim.steps(85_000);
    let b = sim.world.resource::<LeBox>().clone();
    assert!(
        b.compacted_at_strain.is_some(),
        "the box is dense: σ_zz reached P"
    );
    let momentum = |sim: &Simulation| {
        let st = sim.store();
        let p = st.momentum();
        let scale: f64 = (0..st.len()).map(|k| st.mass[k] * st.vel[k].length()).sum();
        (p, sim.world.resource::<LeBox>().wrap_momentum, scale)
    };
    let (p0, w0, scale) = momentum(&sim);
    let c0 = sim.world.resource::<LeBox>().crossings;
    let mut across = 0usize;
    for _ in 0..30 {
        sim.steps(1000);
        // contacts whose partners sit on both sides of the boundary
        let st = sim.store();
        let list = sim.world.resource::<NeighborList>();
        let hh = 0.5 * sim.world.resource::<LeBox>().height;
        across += list
            .pairs
            .iter()
            .zip(&list.state)
            .filter(|(p, s)| {
                **s != OPEN && (st.pos[p.j as usize].y - st.pos[p.i as usize].y).abs() > hh
            })
            .count();
    }
    let (p1, w1, _) = momentum(&sim);
    let c1 = sim.world.resource::<LeBox>().crossings;
    assert!(
        across > 30,
        "contacts across the boundary: {across} over 30 samples"
    );
    assert!(
        c1 > c0,
        "grains crossed the boundary in the window ({c0} → {c1})"
    );
    let dx = (p1.x - w1) - (p0.x - w0);
    let dz = p1.y - p0.y;
    assert!(
        dx.abs() < 1e-9 * scale,
        "Σ m u_x − jumps changed by {dx:e} (scale {scale})"
    );
    assert!(dz.abs() < 1e-9 * scale, "Σ m u_z changed by {dz:e}");
    // and the jumps themselves are not zero: conservation is not trivial
    assert!((w1 - w0).abs() > 1e-3, "jumps {w0} → {w1}");
}

/// The walled calibration's steady μ(I) (issue 12: steady walled runs give
/// μ_c ≈ 0.248 and b ≈ 1.25 for μ = μ_c + b I, frictional, μ_p = 0.4).
fn mu_walled(i: f64) -> f64 {
    0.248 + 1.25 * i
}

/// A small steady Lees–Edwards run (256 grains, compacted within the 3
/// strain units of warm-up, 4 measured) at I = 0.1: the servo holds
/// σ_zz = P, μ agrees with the walled calibration, and the flow is
/// homogeneous (affine u_x(z), uniform φ(z)).
///
/// Tolerances, from measurements of this box (seeds 1–4, 4 strain units):
/// σ_zz = 0.963–0.997 (block errors 0.03–0.04), so |σ_zz − P| < 0.08;
/// I = 0.100–0.102, so |I − 0.1| < 0.006; μ = 0.377–0.397 (seed sd 0.009,
/// block errors 0.005–0.008), while the walled fit's error at I = 0.1 is
/// not quoted (its μ_c is known to ±0.003, its b moved from 1.96 to 1.25
/// with the protocol), so |μ − μ_walled(I)| < 0.03, about 3 seed sd; the
/// profile's largest departure from the affine ζ − 1/2 was 0.018–0.048
/// of γ̇H (bin errors ≈ 0.008, the rest slow fluctuations of a 16 d box),
/// so < 0.1; bin φ within 4 of its block errors of the box's (the
/// largest departure seen was 2.7 errors).
#[test]
fn steady_simple_shear_matches_the_walled_calibration() {
    let l = scenario(256, 3, "", "warmup_strain: 3.0, strain: 4.0");
    let mut sim = Simulation::new(&l, &one_thread()).unwrap();
    let meta = sim.run_to_end(None).unwrap();
    assert_eq!(meta.status, "completed");
    let s = sim.simple_shear_summary();
    eprintln!(
        "I = {:.4} ± {:.4}, μ = {:.4} ± {:.4}, σ_zz = {:.4} ± {:.4}, φ = {:.4} ± {:.4}, Z = {:.3} ± {:.3}, profile dev {:.4}, compacted at strain {:?}",
        s.inertial_number.value,
        s.inertial_number.error,
        s.mu.value,
        s.mu.error,
        s.sigma_zz.value,
        s.sigma_zz.error,
        s.phi.value,
        s.phi.error,
        s.z.value,
        s.z.error,
        s.max_profile_deviation,
        s.compacted_at_strain
    );
    let c = s.compacted_at_strain.expect("the box compacted");
    assert!(c < 3.0, "compacted within the warm-up: at strain {c}");
    assert!(
        (s.sigma_zz.value - 1.0).abs() < 0.08,
        "σ_zz = {}",
        s.sigma_zz.value
    );
    assert!(
        (s.inertial_number.value - 0.1).abs() < 0.006,
        "I = {}",
        s.inertial_number.value
    );
    let mw = mu_walled(s.inertial_number.value);
    assert!(
        (s.mu.value - mw).abs() < 0.03,
        "μ = {} ± {} vs walled {mw}",
        s.mu.value,
        s.mu.error
    );
    assert!(
        s.max_profile_deviation < 0.1,
        "u_x(z): {:?}",
        s.velocity_profile
    );
    for (k, p) in s.phi_profile.iter().enumerate() {
        assert!(
            (p.value - s.phi.value).abs() < 4.0 * p.error,
            "φ of bin {k}: {} ± {} vs {}",
            p.value,
            p.error,
            s.phi.value
        );
    }
}

fn fresh_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("grains-ss-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A simple-shear run stopped in its warm-up and resumed from the
/// checkpoint writes the same files as an uninterrupted one, byte for byte.
#[test]
fn simple_shear_resumes_bit_identically() {
    let l = scenario(
        256,
        4,
        "",
        "warmup_strain: 0.2, strain: 0.2, checkpoint_every: 3000",
    );
    let opts = |d: &std::path::Path| SimOptions {
        threads: 1,
        out_dir: Some(d.to_path_buf()),
        ..Default::default()
    };
    let a = fresh_dir("a");
    Simulation::new(&l, &opts(&a))
        .unwrap()
        .run_to_end(Some(&a))
        .unwrap();
    let b = fresh_dir("b");
    let m = Simulation::new(&l, &opts(&b))
        .unwrap()
        .run_to_step(Some(&b), 7000)
        .unwrap();
    assert_eq!(m.status, "interrupted");
    let mut sim = Simulation::resume(
        &l,
        &b.join(grains::checkpoint::CHECKPOINT_FILE),
        &SimOptions {
            threads: 2,
            ..opts(&b)
        },
    )
    .unwrap();
    let meta = sim.run_to_end(Some(&b)).unwrap();
    assert_eq!(meta.status, "completed");
    for f in [
        "simple_shear.csv",
        "simple_shear.json",
        "simple_shear_profile.csv",
    ] {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(x.len() > 100, "{f} is written");
        assert!(x == y, "{f} differs after the resume");
    }
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

/// Bad simple-shear input is refused with the field and its position.
#[test]
fn bad_simple_shear_input_is_positioned() {
    let cases = [
        (
            "(grains: (count: 256), cell: (width: 16.0), simple_shear: (servo_time: 0.5), observables: [])",
            "simple_shear.servo_time",
        ),
        (
            "(grains: (count: 256), cell: (width: 16.0), simple_shear: (inertial_number: -1.0), observables: [])",
            "simple_shear.inertial_number",
        ),
        (
            "(grains: (count: 256), cell: (width: 16.0), simple_shear: (), observables: [TimeSeries(every: 10)])",
            "observables",
        ),
        (
            "(grains: (count: 20), cell: (width: 16.0), simple_shear: (), observables: [])",
            "grains.count",
        ),
        (
            "(grains: (count: 256), cell: (width: 16.0), simple_shear: (), observables: [],\n forcing: [BufferLayers(amplitude: 0.3, thickness: 3.0, sigma: 1.0)])",
            "forcing",
        ),
    ];
    for (src, field) in cases {
        match LoadedScenario::from_str(src, "bad.ron") {
            Err(GrainsError::Invalid {
                field: f, position, ..
            }) => {
                assert_eq!(f, field, "{src}");
                let key = field.rsplit('.').next().unwrap();
                let line = src.lines().position(|l| l.contains(key)).unwrap() + 1;
                assert_eq!(position.line, Some(line), "{src}: {position:?}");
            }
            other => panic!("{src}: expected Invalid on {field}, got {other:?}"),
        }
    }
}
