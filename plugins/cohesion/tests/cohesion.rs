//! The cohesion plugin against numbers that could fail: the capture
//! threshold of a head-on collision (simulated, against the continuous
//! contact law integrated finely and against the leading-order formula
//! from e and W_a), the energy budget closing with the plugin's potential
//! energy (and not without it), cohesion raising τ/P in a shear cell, the
//! skin check and the parameter errors.

use glam::DVec2;
use grains::contact::params::damping_ratio_for_restitution;
use grains::store::{FREE, GrainInit};
use grains::{GrainsError, LoadedScenario, SimOptions, Simulation};
use grains_cohesion::{Cohesion, escape_speed};
use std::f64::consts::PI;

const E: f64 = 0.5;
const KN: f64 = 1.0e4;
const FC: f64 = 0.5;
const RANGE: f64 = 0.05;

fn opts() -> SimOptions {
    SimOptions {
        threads: 1,
        registry: grains_cohesion::registry(),
        ..Default::default()
    }
}

fn law() -> Cohesion {
    Cohesion {
        force: FC,
        range: RANGE,
        walls: true,
    }
}

/// The continuous-time pair law with the attraction on, integrated with
/// RK4 at a step 1e-4 of the contact time: whether a pair approaching at
/// `v0` from the edge of the range escapes, and the contact's restitution
/// (exit over entry speed at g = 0).
fn ode_escapes(v0: f64) -> (bool, f64) {
    let m_eff = 0.5 * PI / 4.0;
    let zeta = damping_ratio_for_restitution(E).unwrap();
    let c = 2.0 * zeta * (KN * m_eff).sqrt();
    let coh = law();
    let acc = |g: f64, u: f64| {
        let rep = if g < 0.0 {
            (KN * -g + c * -u).max(0.0)
        } else {
            0.0
        };
        (rep - coh.attraction(g)) / m_eff
    };
    let h = 2.0e-6;
    let (mut g, mut u) = (RANGE, -v0);
    let (mut v_in, mut e_c) = (f64::NAN, f64::NAN);
    let mut t = 0.0;
    while t < 1.0 {
        let (g0, u0) = (g, u);
        let k1 = (u, acc(g, u));
        let k2 = (
            u + 0.5 * h * k1.1,
            acc(g + 0.5 * h * k1.0, u + 0.5 * h * k1.1),
        );
        let k3 = (
            u + 0.5 * h * k2.1,
            acc(g + 0.5 * h * k2.0, u + 0.5 * h * k2.1),
        );
        let k4 = (u + h * k3.1, acc(g + h * k3.0, u + h * k3.1));
        g += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
        u += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        t += h;
        if g0 > 0.0 && g <= 0.0 && v_in.is_nan() {
            v_in = -u0;
        }
        if g0 < 0.0 && g >= 0.0 && e_c.is_nan() {
            e_c = u / v_in;
        }
        if g > RANGE && u > 0.0 {
            return (true, e_c);
        }
    }
    (false, e_c)
}

/// Two unit disks approaching head-on at `v0` from just beyond the range,
/// simulated with the plugin: whether they escape each other.
fn sim_escapes(v0: f64) -> bool {
    let src = format!(
        "(cell: (width: 40.0), contact: (stiffness: {KN}, friction: 0.0, restitution: {E}), \
         time: (dt_over_tc: 0.005), observables: [], \
         plugins: [(name: \"cohesion\", params: (force: {FC}, range: {RANGE}))])"
    );
    let l = LoadedScenario::from_str(&src, "test").unwrap();
    let disk = |x: f64, v: f64| GrainInit {
        pos: DVec2::new(x, 0.0),
        vel: DVec2::new(v, 0.0),
        omega: 0.0,
        radius: 0.5,
        mass: PI / 4.0,
        body: FREE,
    };
    let g0 = RANGE + 1e-3;
    let grains = [disk(10.0, 0.5 * v0), disk(11.0 + g0, -0.5 * v0)];
    let mut sim = Simulation::with_grains(&l, &grains, &opts()).unwrap();
    let dt = sim.clock().dt;
    let mut touched = false;
    for _ in 0..(1.5 / dt) as usize {
        sim.step();
        let st = sim.store();
        let (a, b) = (st.slot_of[0] as usize, st.slot_of[1] as usize);
        let gap = (st.pos[b].x - st.pos[a].x) - 1.0;
        touched |= gap < 0.0;
        if touched && gap > RANGE && st.vel[b].x - st.vel[a].x > 0.0 {
            return true;
        }
    }
    assert!(touched, "the pair never met");
    false
}

fn threshold(escapes: impl Fn(f64) -> bool, lo: f64, hi: f64, iters: usize) -> f64 {
    let (mut lo, mut hi) = (lo, hi);
    assert!(!escapes(lo) && escapes(hi), "bracket [{lo}, {hi}]");
    for _ in 0..iters {
        let mid = 0.5 * (lo + hi);
        if escapes(mid) { hi = mid } else { lo = mid }
    }
    0.5 * (lo + hi)
}

#[test]
fn capture_threshold_of_a_head_on_collision() {
    let m_eff = 0.5 * PI / 4.0;
    let formula = escape_speed(E, law().work_to_contact(), m_eff);
    let reference = threshold(|v| ode_escapes(v).0, 0.5 * formula, 2.0 * formula, 30);
    let (_, e_c) = ode_escapes(reference);
    let simulated = threshold(sim_escapes, 0.8 * reference, 1.25 * reference, 12);
    eprintln!(
        "escape speed: formula (e = {E}) {formula:.5}, continuous law {reference:.5} \
         (contact restitution with the attraction {e_c:.5}), simulated {simulated:.5}"
    );
    // the formula with the contact's own restitution is exact
    let exact = escape_speed(e_c, law().work_to_contact(), m_eff);
    assert!(
        (exact / reference - 1.0).abs() < 1e-3,
        "{exact} vs {reference}"
    );
    // the attraction inside the contact only slightly changes e
    assert!(
        (formula / reference - 1.0).abs() < 0.05,
        "{formula} vs {reference}"
    );
    assert!(
        (simulated / reference - 1.0).abs() < 0.01,
        "{simulated} vs {reference}"
    );
    // and on either side of it
    assert!(!sim_escapes(0.95 * reference), "sticks below");
    assert!(sim_escapes(1.05 * reference), "separates above");
}

/// A small cohesive (or dry) shear cell, run through every phase.
fn shear_cell(cohesion: Option<f64>, extra_obs: &str) -> (Simulation, grains::sim::Meta) {
    let plugins = match cohesion {
        Some(f) => format!("[(name: \"cohesion\", params: (force: {f}, range: 0.05))]"),
        None => "[]".into(),
    };
    let src = format!(
        "(seed: 3, grains: (count: 200), cell: (width: 12.0), walls: (speed: 0.5), \
         run: (warmup_strain: 1.0, steady: None, strain: 2.0), \
         observables: [TimeSeries(every: 20){extra_obs}], plugins: {plugins})"
    );
    let l = LoadedScenario::from_str(&src, "test").unwrap();
    let mut sim = Simulation::new(&l, &opts()).unwrap();
    let meta = sim.run_to_end(None).unwrap();
    assert_eq!(meta.status, "completed", "{:?}", meta.failure);
    (sim, meta)
}

/// Time means over the measurement of the walls' normal and shear stresses
/// (top and bottom averaged).
fn wall_stresses(sim: &Simulation) -> (f64, f64) {
    let rows: Vec<_> = sim
        .timeseries()
        .unwrap()
        .rows
        .iter()
        .filter(|r| r.phase == 2)
        .collect();
    let n = rows.len() as f64;
    let sig: f64 = rows
        .iter()
        .map(|r| 0.5 * (r.sigma_top + r.sigma_bottom))
        .sum();
    let tau: f64 = rows.iter().map(|r| 0.5 * (r.tau_top + r.tau_bottom)).sum();
    (sig / n, tau / n)
}

fn mean_friction(sim: &Simulation) -> f64 {
    let (sig, tau) = wall_stresses(sim);
    tau / sig
}

#[test]
fn energy_budget_closes_with_the_cohesive_potential() {
    let (sim, meta) = shear_cell(Some(1.0), ", EnergyBudget(every: 100)");
    assert!(
        sim.systems
            .iter()
            .any(|s| s.system == "cohesion_energy_system")
    );
    let closure = meta.energy_closure.unwrap();
    let eb = sim
        .world
        .resource::<grains::observe::energy::EnergyBudget>();
    let (a, z) = (eb.at_shear_start.unwrap(), *eb.rows.last().unwrap());
    let (w, r) = z.window(&a);
    let du = z.u_plugin - a.u_plugin;
    eprintln!(
        "closure {closure:.3e}; input work {w:.4}, cohesive potential {:.4} -> {:.4}",
        a.u_plugin, z.u_plugin
    );
    assert!(z.u_plugin < 0.0, "bonds hold potential energy");
    assert!(closure < 1e-3, "closure {closure}");
    // leaving the cohesive potential out of the budget leaves its change
    // ΔU as an error (small in steady shear, where the bonds broken balance
    // those made: measured 2.1e-3, twelve times the closure)
    let without = (r + du).abs() / w.abs();
    assert!(
        without > 5.0 * closure && du.abs() > 1e-3 * w.abs(),
        "ΔU = {du}, closure without it {without}"
    );
}

#[test]
fn cohesion_raises_the_effective_friction() {
    let (wet, _) = shear_cell(Some(1.0), "");
    let (dry, _) = shear_cell(None, "");
    let (mw, md) = (mean_friction(&wet), mean_friction(&dry));
    eprintln!("τ/P: dry {md:.4}, cohesive (F_c = P d) {mw:.4}");
    assert!(mw > md + 0.05, "τ/P: wet {mw} vs dry {md}");
}

#[test]
fn range_beyond_the_skin_is_refused_with_its_position() {
    let src = "(\n  time: (skin: 0.1),\n  plugins: [(name: \"cohesion\", params: (force: 0.5, range: 0.1))],\n)";
    let l = LoadedScenario::from_str(src, "wet.ron").unwrap();
    let e = Simulation::new(&l, &opts()).err().expect("refused");
    match &e {
        GrainsError::Invalid {
            field, position, ..
        } => {
            assert_eq!(field, "plugins[0].params.range");
            assert_eq!((position.line, position.col), (Some(3), Some(53)));
        }
        other => panic!("{other:?}"),
    }
    assert!(e.to_string().contains("time.skin = 0.1"), "{e}");
    // bad values and unknown fields name the field
    for (params, field) in [
        ("(force: -1.0, range: 0.05)", "plugins[0].params.force"),
        ("(force: 1.0, range: 0.0)", "plugins[0].params.range"),
        (
            "(force: 1.0, range: 0.05, wet: true)",
            "plugins[0].params.wet",
        ),
        ("(force: 1.0)", "plugins[0].params.range"),
    ] {
        let src = format!("(plugins: [(name: \"cohesion\", params: {params})])");
        let l = LoadedScenario::from_str(&src, "wet.ron").unwrap();
        let e = Simulation::new(&l, &opts()).err().expect("refused");
        assert_eq!(e.field(), Some(field), "{e}");
        assert_eq!(e.exit_code(), 2);
    }
}

#[test]
fn the_plugin_keeps_the_list_valid_over_its_range() {
    // the list rebuilds before (skin − range)/2 of displacement
    let src =
        "(time: (skin: 0.2), plugins: [(name: \"cohesion\", params: (force: 0.5, range: 0.08))])";
    let l = LoadedScenario::from_str(src, "test").unwrap();
    let sim = Simulation::new(&l, &opts()).unwrap();
    let list = sim.world.resource::<grains::broad_phase::NeighborList>();
    assert_eq!(list.range, 0.08);
    assert!((list.rebuild_limit2() - 0.06f64 * 0.06).abs() < 1e-15);
}

#[test]
fn shipped_scenario_builds() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut n = 0;
    for f in std::fs::read_dir(dir).unwrap() {
        let p = f.unwrap().path();
        let l = LoadedScenario::from_file(&p).unwrap();
        Simulation::new(&l, &opts()).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        n += 1;
    }
    assert!(n >= 1);
}

/// Mean over the bulk bins (more than 3 d inside the wall lines) of a
/// `Rheology` profile column.
fn bulk_mean(r: &grains::observe::RheologyResult, name: &str) -> f64 {
    let half = r.scalar("half_gap").value;
    let v: Vec<f64> =
        r.z.iter()
            .zip(r.values(name))
            .filter(|(z, x)| z.abs() < half - 3.0 && x.is_finite())
            .map(|(_, x)| x)
            .collect();
    assert!(v.len() >= 5, "{name}: {} bulk bins", v.len());
    v.iter().sum::<f64>() / v.len() as f64
}

/// `Rheology`'s stress holds the cohesive bonds (recorded through
/// `PairForceLog` on its sampling steps): in the sheared cohesive cell
/// (F_c = P d) the bulk σ_zz and τ agree with the stresses the walls
/// measure (measured: 0.4 % and 2.6 % apart), and the bonds do not show up
/// as body forces. Without the bonds the contacts alone read
/// σ_zz = 1.90 σ_wall and τ = 1.11 τ_wall (measured): the attraction puts
/// the contact network under extra compression.
#[test]
fn rheology_stress_includes_the_cohesive_forces() {
    let (sim, _) = shear_cell(Some(1.0), ", Rheology(every: 20, mu_c: 0.3)");
    let r = sim.world.resource::<grains::observe::Rheology>().result();
    let (sig_w, tau_w) = wall_stresses(&sim);
    let (p, tau, fz) = (
        bulk_mean(&r, "sigma_zz"),
        bulk_mean(&r, "tau"),
        bulk_mean(&r, "f_z"),
    );
    eprintln!("walls σ {sig_w:.4} τ {tau_w:.4}; bulk σ_zz {p:.4} τ {tau:.4} f_z {fz:.2e}");
    assert!((p / sig_w - 1.0).abs() < 0.04, "σ_zz {p} vs walls {sig_w}");
    assert!((tau / tau_w - 1.0).abs() < 0.06, "τ {tau} vs walls {tau_w}");
    assert!(fz.abs() < 0.02 * sig_w, "no body force in the bulk: {fz}");
}
