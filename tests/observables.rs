//! The observables of issue 4 on cases with known answers: a hand-built
//! static packing (contacts, rattlers, sliding, stress by hand), exact Γ̇ and
//! γ̇ for uniform, sheared and rigidly rotating velocity fields, the fits on
//! noisy synthetic data, and the force balance of the stress profile in a
//! short shear-cell run with buffer layers.

mod common;
use common::*;
use glam::DVec2;
use grains::broad_phase::NeighborList;
use grains::contact::ContactParams;
use grains::observe::blocks::{Blocks, block_average};
use grains::observe::fits;
use grains::observe::gammadot::ShearRateField;
use grains::observe::{Rheology, RheologyResult};
use grains::scenario::{RheologySpec, ShearRateFieldSpec};
use grains::store::{FREE, GrainInit, GrainStore};
use grains::{LoadedScenario, SimOptions, Simulation};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::atomic::AtomicBool;

/// Contact separation of the hand-built clusters (overlap 0.01 for d = 1).
const S: f64 = 0.99;

/// Hex cluster (7 grains, 12 contacts), triangle (3, 3), star (4, 3) and
/// an isolated grain: 15 grains, 18 contacts. Returns the grains and the
/// contact list (pairs of ids).
fn clusters() -> (Vec<GrainInit>, Vec<(usize, usize)>) {
    let mut g = Vec::new();
    let mut c = Vec::new();
    let at = |x: f64, z: f64| disk(DVec2::new(x, z), DVec2::ZERO, 1.0);
    let dir = |deg: f64| DVec2::new(deg.to_radians().cos(), deg.to_radians().sin());
    // hex: centre 0, ring 1..=6
    let hc = DVec2::new(10.0, 0.3);
    g.push(at(hc.x, hc.y));
    for k in 0..6 {
        let p = hc + S * dir(60.0 * k as f64 + 15.0);
        g.push(at(p.x, p.y));
        c.push((0, 1 + k));
        c.push((1 + k, 1 + (k + 1) % 6));
    }
    // triangle 7, 8, 9
    let t = DVec2::new(20.0, 2.7);
    for k in 0..3 {
        let p = t + S / 3f64.sqrt() * dir(90.0 + 120.0 * k as f64);
        g.push(at(p.x, p.y));
    }
    c.extend([(7, 8), (8, 9), (7, 9)]);
    // star: centre 10, leaves 11..13
    let s = DVec2::new(30.0, -2.2);
    g.push(at(s.x, s.y));
    for k in 0..3 {
        let p = s + S * dir(30.0 + 120.0 * k as f64);
        g.push(at(p.x, p.y));
        c.push((10, 11 + k));
    }
    // isolated 14
    g.push(at(35.0, 4.0));
    (g, c)
}

fn rheology_sim(friction: f64, grains: &[GrainInit]) -> Simulation {
    let src = format!(
        "(cell: (width: 40.0), contact: (friction: {friction}), \
         observables: [Rheology(every: 1, bin_width: 1.0)])"
    );
    let l = LoadedScenario::from_str(&src, "test").unwrap();
    let mut sim = sim_of(&l, grains);
    sim.start_measure();
    sim.step();
    sim
}

/// Global totals from the per-bin profiles: (grains, contact ends,
/// non-rattler grains, non-rattler contact ends, sliding ends, non-rattler sliding ends).
fn network_totals(r: &RheologyResult) -> [f64; 6] {
    let (n, z, znr, rf, zeta, zetanr) = (
        r.values("grains"),
        r.values("Z"),
        r.values("Z_nr"),
        r.values("rattler_fraction"),
        r.values("zeta"),
        r.values("zeta_nr"),
    );
    let mut t = [0.0; 6];
    let f = |x: f64| if x.is_finite() { x } else { 0.0 };
    for b in 0..n.len() {
        let ends = f(z[b]) * n[b];
        let nr = n[b] * (1.0 - f(rf[b]));
        let nr_ends = f(znr[b]) * nr;
        t[0] += n[b];
        t[1] += ends;
        t[2] += nr;
        t[3] += nr_ends;
        t[4] += f(zeta[b]) * ends;
        t[5] += f(zetanr[b]) * nr_ends;
    }
    t
}

/// Frictionless: Z = 36/15, rattlers (fewer than 3 contacts, iterated):
/// triangle, star and isolated grain, so Z_nr = 24/7 over 7 grains; the
/// contact stress of every bin equals k_n δ n⊗l split by hand over the bins
/// each branch vector crosses, plus the kinetic part from the velocities.
#[test]
fn static_packing_frictionless_contacts_and_stress_by_hand() {
    let (g, contacts) = clusters();
    let sim = rheology_sim(0.0, &g);
    let r = sim.world.resource::<Rheology>().result();
    let t = network_totals(&r);
    eprintln!("frictionless totals {t:?}");
    assert!((t[0] - 15.0).abs() < 1e-9);
    assert!(
        (t[1] / t[0] - 36.0 / 15.0).abs() < 1e-9,
        "Z = {}",
        t[1] / t[0]
    );
    assert!((t[2] - 7.0).abs() < 1e-9, "non-rattlers {}", t[2]);
    assert!(
        (t[3] / t[2] - 24.0 / 7.0).abs() < 1e-9,
        "Z_nr = {}",
        t[3] / t[2]
    );
    assert_eq!(t[4], 0.0);
    // δZ = 4 − Z_nr in the hex cluster's bins only
    let dz = r.values("dZ");
    let znr = r.values("Z_nr");
    for b in 0..dz.len() {
        if znr[b].is_finite() {
            assert!((dz[b] - (4.0 - znr[b])).abs() < 1e-12);
        }
    }
    // over all grains (the paper's δZ): 4 − Z in every bin with grains, and
    // different from the non-rattler value where a bin holds rattlers
    let (dza, z) = (r.values("dZ_all"), r.values("Z"));
    let (mut n, mut differ) = (0, 0);
    for b in 0..dza.len() {
        if z[b].is_finite() {
            assert!((dza[b] - (4.0 - z[b])).abs() < 1e-12);
            n += 1;
            differ += usize::from(dz[b].is_nan() || (dza[b] - dz[b]).abs() >= 1e-9);
        }
    }
    assert!(n >= 3 && differ >= 1, "{n} bins, {differ} with rattlers");

    // stress by hand
    let st = sim.store();
    let kn = sim.world.resource::<ContactParams>().kn;
    let rh = sim.world.resource::<Rheology>();
    let (z_lo, bw, nb, w) = (rh.z_lo, 1.0, rh.nbins, 40.0);
    let mut cxx = vec![0.0; nb];
    let mut czz = vec![0.0; nb];
    let mut cxz = vec![0.0; nb];
    for &(a, b) in &contacts {
        let (pa, pb) = (st.pos[slot(&sim, a)], st.pos[slot(&sim, b)]);
        let l = pb - pa;
        let delta = 1.0 - l.length();
        assert!((delta - 0.01).abs() < 1e-9);
        let f = kn * delta * l / l.length(); // force of a on b (repulsive)
        let (za, zb) = (pa.y.min(pb.y), pa.y.max(pb.y));
        for k in 0..nb {
            let (lo, hi) = (z_lo + k as f64 * bw, z_lo + (k + 1) as f64 * bw);
            let frac = if zb - za < 1e-12 {
                if za >= lo && za < hi { 1.0 } else { 0.0 }
            } else {
                ((zb.min(hi) - za.max(lo)).max(0.0)) / (zb - za)
            };
            cxx[k] += f.x * l.x * frac / (w * bw);
            czz[k] += f.y * l.y * frac / (w * bw);
            cxz[k] += f.x * l.y * frac / (w * bw);
        }
    }
    // kinetic part by hand from the store's velocities
    let mut m = vec![[0.0; 6]; nb];
    for k in 0..st.len() {
        if st.body[k] != FREE {
            continue;
        }
        let b = ((st.pos[k].y - z_lo) / bw).floor() as usize;
        let (mm, v) = (st.mass[k], st.vel[k]);
        let e = &mut m[b];
        e[0] += mm;
        e[1] += mm * v.x;
        e[2] += mm * v.y;
        e[3] += mm * v.x * v.x;
        e[4] += mm * v.y * v.y;
        e[5] += mm * v.x * v.y;
    }
    let kin = |e: &[f64; 6], a: usize, b: usize, ab: usize| {
        if e[0] > 0.0 {
            (e[ab] - e[a] * e[b] / e[0]) / (w * bw)
        } else {
            0.0
        }
    };
    let (sxx, szz, tau) = (r.values("sigma_xx"), r.values("sigma_zz"), r.values("tau"));
    let scale = czz.iter().fold(0.0f64, |a, b| a.max(b.abs()));
    assert!(scale > 1.0, "the packing is loaded: max sigma_zz {scale}");
    let mut worst: f64 = 0.0;
    for k in 0..nb {
        let e = &m[k];
        let want = [
            cxx[k] + kin(e, 1, 1, 3),
            czz[k] + kin(e, 2, 2, 4),
            -(cxz[k] + kin(e, 1, 2, 5)),
        ];
        for (got, want) in [sxx[k], szz[k], tau[k]].iter().zip(want) {
            worst = worst.max((got - want).abs());
        }
    }
    eprintln!("stress by hand: max |σ| = {scale:.4}, worst deviation {worst:.3e}");
    assert!(worst < 1e-9 * scale, "worst deviation {worst:e}");
    // the trace: Σ_bins (σxx + σzz) W Δz = Σ_c f·l (kinetic part negligible here)
    let total: f64 = (0..nb).map(|k| (cxx[k] + czz[k]) * w * bw).sum();
    let by_contacts = contacts.len() as f64 * kn * 0.01 * S;
    assert!((total - by_contacts).abs() < 1e-9 * by_contacts);
}

/// Frictional, with one triangle grain spinning fast so that its two
/// contacts slide in the first step: rattlers (fewer than 2 contacts) are the
/// star (iterated: the centre loses its leaves) and the isolated grain, so
/// Z_nr = 30/10; ζ = 4/36 over all contact ends, ζ_nr = 2/15 over the
/// non-rattler contacts, δZ = 3 + ζ_nr − Z_nr = 2/15 overall.
#[test]
fn static_packing_frictional_rattlers_and_sliding() {
    let (mut g, _) = clusters();
    g[7].omega = 200.0;
    let sim = rheology_sim(0.4, &g);
    let nl = sim.world.resource::<NeighborList>();
    let capped = nl
        .state
        .iter()
        .filter(|&&s| s == grains::broad_phase::SLIDING)
        .count();
    assert_eq!(
        capped, 2,
        "the kernel capped the spinning grain's two contacts"
    );
    let r = sim.world.resource::<Rheology>().result();
    let t = network_totals(&r);
    eprintln!("frictional totals {t:?}");
    assert!((t[1] / t[0] - 2.4).abs() < 1e-9);
    assert!((t[2] - 10.0).abs() < 1e-9, "non-rattlers {}", t[2]);
    assert!((t[3] / t[2] - 3.0).abs() < 1e-9, "Z_nr = {}", t[3] / t[2]);
    assert!(
        (t[4] / t[1] - 4.0 / 36.0).abs() < 1e-9,
        "zeta = {}",
        t[4] / t[1]
    );
    assert!(
        (t[5] / t[3] - 2.0 / 15.0).abs() < 1e-9,
        "zeta_nr = {}",
        t[5] / t[3]
    );
    let dz_global = 3.0 + t[5] / t[3] - t[3] / t[2];
    assert!((dz_global - 2.0 / 15.0).abs() < 1e-9);
    // per bin: δZ = 3 + ζ_nr − Z_nr
    let (dz, znr, zetanr) = (r.values("dZ"), r.values("Z_nr"), r.values("zeta_nr"));
    let (dza, z, zeta) = (r.values("dZ_all"), r.values("Z"), r.values("zeta"));
    let mut n = 0;
    for b in 0..dz.len() {
        if znr[b].is_finite() {
            assert!((dz[b] - (3.0 + zetanr[b] - znr[b])).abs() < 1e-12);
            n += 1;
        }
        if zeta[b].is_finite() {
            assert!((dza[b] - (3.0 + zeta[b] - z[b])).abs() < 1e-12);
        }
    }
    assert!(n >= 2);
}

/// A jittered lattice of free disks in a periodic box 20 wide, 20 high.
fn lattice(seed: u64) -> Vec<GrainInit> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut g = Vec::new();
    for i in 0..20 {
        for j in 0..20 {
            let x = i as f64 + 0.5 + 0.3 * (rng.random::<f64>() - 0.5);
            let z = j as f64 - 9.5 + 0.3 * (rng.random::<f64>() - 0.5);
            g.push(disk(DVec2::new(x, z), DVec2::ZERO, 0.9));
        }
    }
    g
}

fn field_spec() -> ShearRateFieldSpec {
    ShearRateFieldSpec {
        delta: 1.0,
        cutoff: 3.0,
        ..Default::default()
    }
}

/// The reference γ̇ of the Γ̇ outputs: by default the central line's (the
/// paper's γ̇), which in a flow faster near the walls is the slower central
/// shear rate; `reference: Bulk` takes the mean over the bulk instead;
/// `gamma_ref` overrides both. Piecewise-linear u(z): slope 0.2 for
/// |z| < 5 (Γ̇ exact on the central line, whose neighbours within 3δ stay
/// inside), 1.0 beyond.
#[test]
fn gammadot_reference_is_the_central_line_by_default() {
    let g = lattice(3);
    let mut st = GrainStore::new(20.0, &g, [0.0, 0.0]);
    let (g1, g2) = (0.2, 1.0);
    for k in 0..st.len() {
        let z = st.pos[k].y;
        let u = if z.abs() < 5.0 {
            g1 * z
        } else {
            z.signum() * 5.0 * g1 + g2 * (z - z.signum() * 5.0)
        };
        st.vel[k] = DVec2::new(u, 0.0);
    }
    let run = |spec: ShearRateFieldSpec| {
        let mut f = ShearRateField::new(spec, None);
        f.sample(&st, None, 0.0, 0.0);
        f.sample(&st, None, 1.0, 0.0);
        f
    };
    let central = run(field_spec());
    let reference = central.gamma_ref();
    eprintln!("central-line reference {reference:.12}");
    assert!((reference - g1).abs() < 1e-10, "{reference}");
    assert!(central.spacetime.iter().filter(|x| x.is_finite()).count() >= 10);
    let bulk = run(ShearRateFieldSpec {
        reference: grains::scenario::GammaReference::Bulk,
        ..field_spec()
    });
    let b = bulk.gamma_ref();
    eprintln!("bulk reference {b:.4} (mean {:.4})", bulk.mean[0]);
    assert!((b - bulk.mean[0]).abs() < 1e-12 && b > 1.5 * g1, "{b}");
    let fixed = run(ShearRateFieldSpec {
        gamma_ref: Some(0.7),
        ..field_spec()
    });
    assert_eq!(fixed.gamma_ref(), 0.7);
}

/// Γ̇ is exactly 0 for a uniform flow, exactly γ̇ for u = a + γ̇ z, and
/// exactly −ω for a rigid rotation (u = −ω (z − z0), w = ω (x − x0)); the
/// rotation's γ̇(z) from the profile is −ω too. The cell list finds the same
/// neighbours as a brute-force double loop.
#[test]
fn gammadot_exact_for_uniform_shear_and_rotation() {
    let g = lattice(1);
    let mut st = GrainStore::new(20.0, &g, [0.0, 0.0]);
    let mut f = ShearRateField::new(field_spec(), None);
    let n = st.len();
    let check = |f: &ShearRateField, want: f64, what: &str| {
        let worst = f
            .field
            .iter()
            .map(|x| (x - want).abs())
            .fold(0.0f64, f64::max);
        eprintln!("{what}: worst |Γ̇ − {want}| = {worst:.2e}");
        assert!(worst < 1e-10, "{what}: {worst:e}");
    };
    for k in 0..n {
        st.vel[k] = DVec2::new(0.7, -0.3);
    }
    f.compute(&st);
    check(&f, 0.0, "uniform");
    for k in 0..n {
        st.vel[k] = DVec2::new(0.5 + 2.0 * st.pos[k].y, 0.1);
    }
    f.compute(&st);
    check(&f, 2.0, "shear");
    let (omega, x0, z0) = (0.37, 10.0, 1.0);
    for k in 0..n {
        let p = st.pos[k];
        st.vel[k] = DVec2::new(-omega * (p.y - z0), omega * (p.x - x0));
    }
    f.sample(&st, None, 0.0, 0.0);
    check(&f, -omega, "rotation");
    assert!((f.mean[0] + omega).abs() < 1e-10 && f.sd[0] < 1e-9);

    // γ̇ of the rotation from the profile observable
    let mut r = Rheology::new(
        RheologySpec {
            bin_width: 1.0,
            ..Default::default()
        },
        Some(0.3),
        0.0,
        1.0,
        1.0,
        None,
    );
    let nl = NeighborList::default();
    r.sample(&st, &nl, None);
    let res = r.result();
    let gd = res.values("gammadot");
    let good: Vec<f64> = gd.iter().copied().filter(|x| x.is_finite()).collect();
    assert!(good.len() >= 18, "bins with a shear rate: {}", good.len());
    for x in &good {
        assert!((x + omega).abs() < 1e-9, "gammadot {x} vs {}", -omega);
    }

    // random velocities: cell list against brute force
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for k in 0..n {
        st.vel[k] = DVec2::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5);
    }
    f.compute(&st);
    let rc2 = 9.0;
    let mut worst: f64 = 0.0;
    for i in 0..n {
        let (mut num, mut den) = (0.0, 0.0);
        for j in 0..n {
            if j == i {
                continue;
            }
            let d = st.min_image(st.pos[j] - st.pos[i]);
            if d.length_squared() < rc2 {
                let w = (-0.5 * d.length_squared()).exp();
                num += (st.vel[i].x - st.vel[j].x) * (-d.y) * w;
                den += d.y * d.y * w;
            }
        }
        worst = worst.max((num / den - f.field[i]).abs());
    }
    eprintln!("cell list vs brute force: {worst:.2e}");
    assert!(worst < 1e-12);
}

/// The fit routines recover known parameters from synthetic data with 2 %
/// noise; the smooth derivative is exact on a line; block averaging gives
/// the standard error of iid noise.
#[test]
fn fits_on_synthetic_noisy_data() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut noise = |s: f64| {
        // Box–Muller
        let (a, b): (f64, f64) = (rng.random(), rng.random());
        s * (-2.0 * (1.0 - a).ln()).sqrt() * (2.0 * std::f64::consts::PI * b).cos()
    };
    let z: Vec<f64> = (0..41).map(|k| k as f64 - 20.0).collect();
    let (a, xi) = (0.05, 6.0);
    let y: Vec<f64> = z
        .iter()
        .map(|&z| a * (z / xi).cosh() * (1.0 + noise(0.02)))
        .collect();
    let c = fits::fit_cosh(&z, &y, 0.1, 1e3);
    eprintln!("cosh fit: A = {:.5} (0.05), xi = {:.4} (6)", c.a, c.xi);
    assert!((c.a - a).abs() < 0.03 * a && (c.xi - xi).abs() < 0.03 * xi);

    let zr: Vec<f64> = (0..41).map(|k| 0.5 * k as f64 - 10.0).collect();
    let (p, m, l) = (0.3, 0.1, 4.0);
    let yr: Vec<f64> = zr
        .iter()
        .map(|&z| (p * (z / l).exp() + m * (-z / l).exp()) * (1.0 + noise(0.02)))
        .collect();
    let pr: Vec<(f64, f64, f64)> = zr
        .iter()
        .zip(&yr)
        .map(|(&z, &y)| (z, y, 0.02 * (p * (z / l).exp() + m * (-z / l).exp())))
        .collect();
    let e = fits::fit_exp_relaxation(&pr, 0.05, 1e3).unwrap();
    eprintln!(
        "relaxation fit: ell = {:.4} ± {:.4} (4), plus = {:.4} (0.3), minus = {:.4} (0.1), chi2/dof {:.3}",
        e.ell, e.ell_err, e.plus, e.minus, e.chi2_dof
    );
    assert!((e.ell - l).abs() < 0.05 * l);
    // gaussian noise of the stated size: χ²/dof = 1 within 4 × √(2/dof)
    assert!((e.chi2_dof - 1.0).abs() < 4.0 * (2.0f64 / 38.0).sqrt());
    assert!((e.ell - l).abs() < 4.0 * e.ell_err);
    assert!((e.plus - p).abs() < 0.05 * p && (e.minus - m).abs() < 0.1 * m);

    let u: Vec<f64> = z.iter().map(|&z| 3.0 * z + 1.0).collect();
    for d in fits::smooth_derivative(&z, &u, 1.5) {
        assert!((d - 3.0).abs() < 1e-9);
    }
    let yy: Vec<f64> = z.iter().map(|&z| 0.6 + 0.5 * (z / 10.0).powi(2)).collect();
    let [lo, hi] = fits::inward_crossings(&z, &yy, 1.0);
    let want = 0.8f64.sqrt() * 10.0;
    eprintln!("crossings {lo:.4} {hi:.4} (±{want:.4})");
    assert!((lo + want).abs() < 0.05 && (hi - want).abs() < 0.05);

    // block averaging of iid noise: SE = 1/√n
    let xs: Vec<f64> = (0..20000).map(|_| noise(1.0)).collect();
    let (est, len) = block_average(&xs, 20);
    let se = 1.0 / (xs.len() as f64).sqrt();
    eprintln!(
        "block average: {:.4} ± {:.5} (se {se:.5}), blocks of {len}",
        est.value, est.error
    );
    assert!(est.value.abs() < 4.0 * se);
    assert!((est.error / se - 1.0).abs() < 0.4);
    // the merging keeps between max and 2 max − 1 blocks
    let mut b = Blocks::new(1, 8);
    for x in &xs {
        b.sample_mut()[0] += x;
        b.end_sample();
    }
    assert!(
        b.done.len() >= 8 && b.done.len() < 16,
        "{} blocks",
        b.done.len()
    );
    assert_eq!(b.total_n, 20000);
    let e = b.estimate(|s, n| vec![s[0] / n as f64]);
    eprintln!(
        "Blocks: {} blocks of {}, se {:.5}",
        b.done.len(),
        b.block_len,
        e[0].error
    );
    assert!((e[0].error / se - 1.0).abs() < 0.6);
}

fn run_cell(src: &str, dir: Option<std::path::PathBuf>) -> Simulation {
    let l = LoadedScenario::from_str(src, "test").unwrap();
    let mut sim = Simulation::new(
        &l,
        &SimOptions {
            threads: 1,
            out_dir: dir,
            ..Default::default()
        },
    )
    .unwrap();
    let t0 = std::time::Instant::now();
    let meta = sim.run_to_end(None).unwrap();
    eprintln!(
        "run: {} steps in {:.1} s",
        meta.steps,
        t0.elapsed().as_secs_f64()
    );
    sim
}

/// A short frictional shear cell with buffer layers: the stress profile
/// balances the applied body force (σ_zz(z) − σ_zz(z_0) = ∫ f_z), τ is
/// uniform without x forcing, Y crosses 1 on both sides of a bulk below
/// yield, and every output file is written.
#[test]
fn shear_cell_force_balance_and_outputs() {
    let dir = std::env::temp_dir().join(format!("grains_obs_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let src = "(
        name: \"obs\", seed: 11,
        grains: (count: 250),
        cell: (width: 12.0),
        walls: (speed: 1.0),
        run: (warmup_strain: 4.0, steady: None, strain: 3.0),
        forcing: [BufferLayers(amplitude: 0.3, thickness: 5.0, sigma: 1.0)],
        observables: [
            Rheology(every: 10, bin_width: 1.0, mu_c: Some(0.3), fit_margin: 1.0),
            ShearRateField(every: 20, bulk_margin: 5.0),
        ],
    )";
    // fit_margin 1 d (default 2): in this 21 d gap Y comes down through 1
    // 1.5–2.5 d from the walls' centre lines, at the default margin's edge —
    // with it the crossings were missed on seeds 11 and 14 (either kernel,
    // 2026-12-22), with 1 d found on seeds 11–15
    let sim = run_cell(src, Some(dir.clone()));
    let rh = sim.world.resource::<Rheology>();
    let r = rh.result();
    let half = r.scalar("half_gap").value;
    eprintln!(
        "samples {}, {} blocks of {}, half gap {half:.3}",
        r.samples, r.n_blocks, r.block_len
    );
    let (z, szz, fz, tau) = (
        r.z.clone(),
        r.col("sigma_zz").to_vec(),
        r.values("f_z"),
        r.col("tau").to_vec(),
    );
    // force balance from next to the bottom wall up to next to the top one
    let inside: Vec<usize> = (0..z.len()).filter(|&k| z[k].abs() < half - 1.0).collect();
    let (k0, k1) = (inside[0], *inside.last().unwrap());
    let mut worst: f64 = 0.0;
    let mut integral = 0.0;
    for k in k0 + 1..=k1 {
        integral += 0.5 * (fz[k - 1] + fz[k]);
        let d = szz[k].value - szz[k0].value - integral;
        worst = worst.max(d.abs());
    }
    let p_bulk = szz[z.len() / 2].value;
    let f_total: f64 = fz.iter().filter(|x| x.is_finite() && **x > 0.0).sum();
    eprintln!(
        "P bulk {p_bulk:.4} ± {:.4}, P next to the walls {:.4} {:.4}, buffer force per length {f_total:.4}, worst imbalance {worst:.4}",
        szz[z.len() / 2].error,
        szz[k0].value,
        szz[k1].value
    );
    assert!(f_total > 0.4, "the buffers push: {f_total}");
    assert!(
        p_bulk - szz[k0].value > 0.3,
        "the buffers raise the bulk pressure"
    );
    assert!(worst < 0.03 * p_bulk, "force balance off by {worst}");
    // τ uniform across the cell
    let tv: Vec<f64> = inside.iter().map(|&k| tau[k].value).collect();
    let tm = tv.iter().sum::<f64>() / tv.len() as f64;
    let tdev = tv.iter().map(|t| (t - tm).abs()).fold(0.0f64, f64::max);
    eprintln!(
        "tau mean {tm:.4}, max deviation {tdev:.4}, error bar {:.4}",
        tau[z.len() / 2].error
    );
    // uniform within the noise: the largest deviation of ~20 correlated bins
    // from their mean is ≈ 2σ of one bin for Gaussian noise, so 3σ (with both
    // walls servo-controlled the bin error is ≈ 5 % of τ here, measured); and
    // the error must be small enough for that to mean something
    let te = tau[z.len() / 2].error;
    assert!(te < 0.1 * tm, "tau error bar {te} too large to test");
    assert!(tm > 0.0 && tdev < 3.0 * te, "tau not uniform: {tv:?}");
    for &k in &inside {
        assert!(szz[k].error.is_finite() && szz[k].error > 0.0);
    }
    for n in [
        "gammadot_m",
        "z_b_bottom",
        "z_b_top",
        "gammadot_b",
        "ell",
        "dZ_cosh_A",
        "dZ_cosh_xi",
    ] {
        let e = r.scalar(n);
        eprintln!("{n} = {:.4} ± {:.4}", e.value, e.error);
    }
    let (zb0, zb1) = (r.scalar("z_b_bottom").value, r.scalar("z_b_top").value);
    assert!(
        zb0 < -2.0 && zb1 > 2.0,
        "Y crosses 1 on both sides: {zb0} {zb1}"
    );
    let (gb, gm) = (r.scalar("gammadot_b").value, r.scalar("gammadot_m").value);
    assert!(
        gb > 2.0 * gm.abs(),
        "the bulk creeps slower than at the yield points"
    );
    drop(sim);
    for f in [
        "rheology.csv",
        "rheology_scalars.csv",
        "rheology_stress.png",
        "rheology_dZ.png",
        "gammadot_timeseries.csv",
        "gammadot_spacetime.csv",
        "gammadot_spacetime.png",
        "gammadot_pdf.csv",
        "gammadot_pdf.png",
    ] {
        let p = dir.join(f);
        let len = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
        assert!(len > 200, "{f} missing or empty");
    }
    let csv = std::fs::read_to_string(dir.join("rheology.csv")).unwrap();
    assert!(csv.starts_with("z,u,u_err,gammadot"), "{}", &csv[..80]);
    let side = std::fs::read_to_string(dir.join("rheology.csv.json")).unwrap();
    let side: grains::output::CsvSidecar = serde_json::from_str(&side).unwrap();
    assert_eq!(side.columns[0].unit, "d");
    assert_eq!(side.columns[1].name, "u");
    assert_eq!(side.columns[1].unit, "sqrt(P/rho)");
    let _ = std::fs::remove_dir_all(&dir);
}

/// In a fast shear without forcing, the time and space average of Γ̇ over
/// the bulk equals the shear rate from the velocity profile over the same
/// bulk within 5 %: the smooth derivative γ̇(z) averaged with the grains'
/// weight (the slope of a straight-line fit of u(z) is printed too).
#[test]
fn gammadot_bulk_average_matches_velocity_profile() {
    let src = "(
        name: \"obs_gd\", seed: 3,
        grains: (count: 200),
        cell: (width: 12.0),
        walls: (speed: 3.0),
        run: (warmup_strain: 3.0, steady: None, strain: 16.0),
        observables: [
            Rheology(every: 20, bin_width: 1.0),
            ShearRateField(every: 20, bulk_margin: 3.0),
        ],
    )";
    let sim = run_cell(src, None);
    let r = sim.world.resource::<Rheology>().result();
    let half = r.scalar("half_gap").value;
    let g = sim.world.resource::<ShearRateField>();
    let (mean, sd, len) = g.summary();
    let lim = half - 3.0;
    let (z, u, gd, n) = (
        &r.z,
        r.values("u"),
        r.values("gammadot"),
        r.values("grains"),
    );
    let bulk: Vec<usize> = (0..z.len())
        .filter(|&k| z[k].abs() < lim && u[k].is_finite())
        .collect();
    let pts: Vec<(f64, f64)> = bulk.iter().map(|&k| (z[k], u[k])).collect();
    let m = pts.len() as f64;
    let (mz, mu) = (
        pts.iter().map(|p| p.0).sum::<f64>() / m,
        pts.iter().map(|p| p.1).sum::<f64>() / m,
    );
    let slope = pts.iter().map(|p| (p.0 - mz) * (p.1 - mu)).sum::<f64>()
        / pts.iter().map(|p| (p.0 - mz).powi(2)).sum::<f64>();
    // grain weight × the fraction of each bin inside the bulk |z| < lim
    let w = |k: usize| n[k] * ((z[k] + 0.5).min(lim) - (z[k] - 0.5).max(-lim)).clamp(0.0, 1.0);
    let all: Vec<usize> = (0..z.len()).filter(|&k| gd[k].is_finite()).collect();
    let weighted =
        all.iter().map(|&k| w(k) * gd[k]).sum::<f64>() / all.iter().map(|&k| w(k)).sum::<f64>();
    eprintln!(
        "<Γ̇> = {:.4} ± {:.4} (blocks of {len} samples), δΓ̇ = {:.4}; from u(z): grain-weighted γ̇ = {weighted:.4}, \
         straight-line slope = {slope:.4} over {} bins, gammadot_m = {:.4}",
        mean.value,
        mean.error,
        sd.value,
        pts.len(),
        r.scalar("gammadot_m").value
    );
    assert!(pts.len() >= 6);
    assert!((mean.value / weighted - 1.0).abs() < 0.05);
    assert!(mean.error.is_finite() && mean.error < 0.05 * mean.value);
}

/// Across each micro-rheometer line the shear stress jumps by the applied
/// force per length: τ(above) − τ(below) = −F_x / L (x-momentum balance
/// ∂σ_xz/∂z = f_x with compression-positive σ, and τ = −σ_xz), with F_x the
/// time-averaged force of the line's zone.
#[test]
fn shear_stress_jumps_by_the_micro_rheometer_force() {
    use grains::forcing::ZoneForce;
    let src = "(
        name: \"mr\", seed: 13,
        grains: (count: 300),
        cell: (width: 15.0),
        walls: (speed: 1.0),
        forcing: [MicroRheometer(amplitude: 0.2, half_height: 4.0, width: 1.0)],
        observables: [Rheology(every: 10, bin_width: 1.0)],
    )";
    let l = LoadedScenario::from_str(src, "test").unwrap();
    let mut sim = Simulation::new(
        &l,
        &SimOptions {
            threads: 1,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(sim.prepare(&AtomicBool::new(false), &mut |_| {}).converged);
    sim.start_shear();
    let warm = sim.steps_for_strain(2.0);
    sim.steps(warm);
    sim.start_measure();
    let n = sim.steps_for_strain(4.0) / 10;
    let (mut f_top, mut f_bot) = (0.0, 0.0);
    for _ in 0..n {
        sim.steps(10);
        let mut q = sim.world.query::<&ZoneForce>();
        for z in q.iter(&sim.world) {
            if z.name == "mr_top" {
                f_top += z.applied.x;
            } else if z.name == "mr_bottom" {
                f_bot += z.applied.x;
            }
        }
    }
    let width = l.scenario.cell.width;
    let (jt, jb) = (f_top / n as f64 / width, f_bot / n as f64 / width);
    let r = sim.world.resource::<Rheology>().result();
    let z = r.z.clone();
    let tau = r.col("tau").to_vec();
    let at = |z0: f64| {
        let k = (0..z.len())
            .min_by(|&a, &b| (z[a] - z0).abs().total_cmp(&(z[b] - z0).abs()))
            .unwrap();
        tau[k]
    };
    let (above, centre, below) = (at(6.5), at(0.0), at(-6.5));
    eprintln!(
        "τ above {:.4}±{:.4}, centre {:.4}±{:.4}, below {:.4}±{:.4}; F/L top {jt:.4}, bottom {jb:.4}",
        above.value, above.error, centre.value, centre.error, below.value, below.error
    );
    assert!(
        jt < 0.0 && jb > 0.0,
        "the lines push left (top) and right (bottom)"
    );
    let tol = |a: f64, e: f64| 0.15 * a.abs() + 3.0 * e;
    let d_top = above.value - centre.value;
    let d_bot = centre.value - below.value;
    assert!(
        (d_top + jt).abs() < tol(jt, above.error.hypot(centre.error)),
        "jump across the top line {d_top} vs −F/L {}",
        -jt
    );
    assert!(
        (d_bot + jb).abs() < tol(jb, below.error.hypot(centre.error)),
        "jump across the bottom line {d_bot} vs −F/L {}",
        -jb
    );
}

/// Γ̇ on one thread (pairs once, over the sorted copies, with a fixed x
/// shift per periodic neighbour cell; the generic scan below 3 columns)
/// equals a brute-force double loop with the minimum image, for periods of
/// 1, 2, 3 and many cell columns, glued grains in the rows at both ends,
/// random positions and velocities.
#[test]
fn gammadot_one_thread_matches_brute_force_on_any_period() {
    use grains::observe::gammadot::{CellList, shear_rate_field};
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for (w, cols) in [(5.0, 1), (7.5, 2), (9.5, 3), (10.0, 3), (31.0, 10)] {
        let nz = 12;
        let mut grains = Vec::new();
        let per_row = (w as usize).max(1);
        for iz in 0..nz {
            for ix in 0..per_row {
                let pos = DVec2::new(
                    (ix as f64 + 0.9 * rng.random::<f64>()) * w / per_row as f64,
                    iz as f64 + 0.9 * rng.random::<f64>(),
                );
                let body = match iz {
                    0 => 1,
                    i if i == nz - 1 => 2,
                    _ => FREE,
                };
                grains.push(GrainInit {
                    pos,
                    vel: DVec2::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5),
                    omega: 0.0,
                    radius: 0.45,
                    mass: 1.0,
                    body,
                });
            }
        }
        let st = GrainStore::new(w, &grains, [0.0, nz as f64]);
        let mut cells = CellList::default();
        cells.build(&st, 3.0);
        assert_eq!(cells.nx, cols, "width {w}");
        let mut out = vec![0.0; st.len()];
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        pool.install(|| shear_rate_field(&st, &mut cells, 1.0, 3.0, &mut out));
        let n = st.len();
        let mut worst: f64 = 0.0;
        for i in 0..n {
            if st.body[i] != FREE {
                assert!(out[i].is_nan());
                continue;
            }
            let (mut num, mut den) = (0.0, 0.0);
            for j in 0..n {
                if j == i {
                    continue;
                }
                let d = st.min_image(st.pos[j] - st.pos[i]);
                let r2 = d.length_squared();
                if r2 < 9.0 {
                    let wgt = (-0.5 * r2).exp();
                    num += (st.vel[j].x - st.vel[i].x) * d.y * wgt;
                    den += d.y * d.y * wgt;
                }
            }
            let want = num / den;
            worst = worst.max((out[i] - want).abs() / (1.0 + want.abs()));
        }
        eprintln!("width {w} ({cols} columns): worst relative difference {worst:.2e}");
        assert!(worst < 1e-12, "width {w}: {worst:e}");
    }
}

/// Γ̇ by pairs visited once (one thread) and by per-grain scans (a pool of
/// two, above 4096 slots) agree to rounding on a noisy sheared packing with
/// glued grains, and a pure shear gives γ̇ exactly by both.
#[test]
fn gammadot_serial_pairs_match_parallel_scans() {
    use grains::observe::gammadot::{CellList, shear_rate_field};
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (w, nz) = (80.0, 70);
    let mut grains = Vec::new();
    for k in 0..(80 * nz) {
        let (ix, iz) = (k % 80, k / 80);
        let pos = DVec2::new(
            ix as f64 + 0.3 * rng.random::<f64>(),
            iz as f64 + 0.3 * rng.random::<f64>(),
        );
        let body = if iz == 0 {
            1
        } else if iz == nz - 1 {
            2
        } else {
            FREE
        };
        let vel = DVec2::new(0.37 * pos.y + 0.1 * (rng.random::<f64>() - 0.5), 0.0);
        grains.push(GrainInit {
            pos,
            vel,
            omega: 0.0,
            radius: 0.5,
            mass: 1.0,
            body,
        });
    }
    let st = GrainStore::new(w, &grains, [0.0, (nz - 1) as f64]);
    let mut cells = CellList::default();
    cells.build(&st, 3.0);
    let mut field = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut out = vec![0.0; st.len()];
        pool.install(|| shear_rate_field(&st, &mut cells, 1.0, 3.0, &mut out));
        out
    };
    let (a, b) = (field(1), field(2));
    let mut finite = 0;
    for (k, (x, y)) in a.iter().zip(&b).enumerate() {
        if st.body[k] == FREE {
            assert!(x.is_finite() && y.is_finite(), "slot {k}: {x} {y}");
            assert!(
                (x - y).abs() <= 1e-12 * (1.0 + x.abs()),
                "slot {k}: {x} vs {y}"
            );
            finite += 1;
        } else {
            assert!(x.is_nan() && y.is_nan());
        }
    }
    assert!(finite > 4096);
    // no noise: exactly the imposed rate at every mobile grain, both ways
    let mut clean = st.clone();
    for k in 0..clean.len() {
        clean.vel[k].x = 0.37 * clean.pos[k].y - 1.0;
    }
    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut out = vec![0.0; clean.len()];
        pool.install(|| shear_rate_field(&clean, &mut cells, 1.0, 3.0, &mut out));
        for k in 0..clean.len() {
            if clean.body[k] == FREE {
                assert!(
                    (out[k] - 0.37).abs() < 1e-12,
                    "{threads} threads, slot {k}: {}",
                    out[k]
                );
            }
        }
    }
}

/// Observables do not touch the physics: small frictional cells, with and
/// without buffer forces and a micro-rheometer, give the same trajectory,
/// bit for bit, with only the time series as with more observables on
/// (rheology alone; every observable: profiles, rheology, Γ̇, energy budget,
/// snapshots). Before the systems of a set were ordered explicitly, adding
/// an observable could swap the wall force sum and the servo (a one-step lag
/// of the servo) and change the run.
#[test]
fn observables_do_not_change_the_trajectory() {
    let base = r#"(
        grains: (count: 160), cell: (width: 10.0), contact: (stiffness: 2e3),
        walls: (speed: 1.0), run: (warmup_strain: 0.1, steady: None, strain: 0.3),
        forcing: [FORCING],
        observables: [OBS],
    )"#;
    let bits = |src: &str| {
        let sim = run_cell(src, None);
        let st = sim.store();
        assert!(st.len() > 100);
        let mut v: Vec<u64> = Vec::new();
        for k in 0..st.len() {
            v.extend(
                [
                    st.pos[k].x,
                    st.pos[k].y,
                    st.vel[k].x,
                    st.vel[k].y,
                    st.omega[k],
                ]
                .map(f64::to_bits),
            );
        }
        (v, sim.clock().step)
    };
    for forcing in [
        "",
        "BufferLayers(amplitude: 0.2, thickness: 3.0, sigma: 1.0), \
         MicroRheometer(amplitude: 0.05, half_height: 2.0, width: 1.0)",
    ] {
        let cell = base.replace("FORCING", forcing);
        let (a, na) = bits(&cell.replace("OBS", "TimeSeries(every: 10)"));
        for obs in [
            "TimeSeries(every: 10), Rheology(every: 3, mu_c: 0.3)",
            "TimeSeries(every: 10), Profiles(every: 7), EnergyBudget(every: 5), \
             Rheology(every: 3, mu_c: 0.3), ShearRateField(every: 4), \
             Snapshots(every: 50, formats: [Vtk])",
        ] {
            let (b, nb) = bits(&cell.replace("OBS", obs));
            assert_eq!(
                na, nb,
                "step counts differ with [{obs}], forcing [{forcing}]"
            );
            let differ = a.iter().zip(&b).filter(|(x, y)| x != y).count();
            assert_eq!(
                differ,
                0,
                "{differ} of {} state words differ with [{obs}], forcing [{forcing}]",
                a.len()
            );
        }
    }
}
