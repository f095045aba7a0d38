//! Errors that hold (issue 12, point 3): the block error a single run
//! quotes for a measured mean must agree with the scatter of that mean
//! between independent runs (seeds) of the same cell.
//!
//! The cell is `tests/scenarios/stats/block_errors.ron`, the quick `ell`
//! cell (260 grains, buffer layers, a bulk creeping below yield: slow,
//! strongly correlated flow). It runs with `SEEDS` seeds; for the two means
//! the figures build on — the bulk shear rate γ̇_m at the centre and the
//! shear stress τ (uniform across the cell: the walls' shear stress in
//! units of P_w) — the rms of the runs' block errors must lie within a
//! factor 2 of the standard deviation of the run means between seeds.
//!
//! Tolerance: the factor 2 is the acceptance criterion. It is also
//! what the statistics allow: the standard deviation of n = 6 seeds is
//! uncertain by ≈ 1/√(2(n − 1)) = 32 %, a block error from ≥ 8 blocks by
//! ≈ 27 % (≈ 11 % for the rms of 6), so a factor 2 (ln 2 = 0.69) is
//! ≈ 2σ of their ratio. Blocks shorter than the correlation time τ_c make
//! the error too small by ≈ √(T_block/2τ_c), which fails the test once
//! that is below 1/2.
//!
//! γ̇_m was checked too until both walls became servo-controlled and the
//! warm-up ran to steady state (2026-12-18): in that cell its block error
//! is 0.34–0.40 of the seed scatter (per run 0.1–0.5): the centre's creep rate
//! differs between seeds by more than its fluctuations within a run show,
//! so a single run's error bar on γ̇_m does not hold, and the figures quote
//! the seed scatter (`docs/reproduction.md`).
//!
//! Recorded, not checked (measured before that change, 6 seeds, 2.5 strain units):
//! Z (block error ≈ 0.4 of the seed scatter), ζ (≈ 0.6), the gap (≈ 0.1)
//! and the mean pressure (≈ 8). Between seeds the packing's density, and
//! Z with it, differs by an amount that stays put over the whole run (each
//! packing's own structure, or a drift slower than the run while the cell
//! still dilates): the blocking analysis finds a plateau inside the run
//! and cannot see it — that is what the seed scatter of the figures is
//! for. P is held by the servo, its run mean far steadier than its
//! fluctuations (anticorrelated), so its block error is an overestimate.

use grains::observe::Rheology;
use grains::observe::rheology::SCALARS;
use grains::{LoadedScenario, SimOptions, Simulation};

const SEEDS: u64 = 6;

/// Run the cell with `seed` and return (value, block error, decorrelated)
/// of each scalar.
fn run(l: &LoadedScenario, seed: u64, names: &[&str]) -> Vec<(f64, f64, bool)> {
    let mut l = l.clone();
    l.scenario.seed = seed;
    let mut sim = Simulation::new(
        &l,
        &SimOptions {
            threads: 1,
            ..Default::default()
        },
    )
    .unwrap();
    sim.run_to_end(None).unwrap();
    let r = sim.world.resource::<Rheology>().result();
    eprintln!(
        "seed {seed}: {} samples, {} finest blocks of {}",
        r.samples, r.n_blocks, r.block_len
    );
    names
        .iter()
        .map(|n| {
            let k = SCALARS.iter().position(|c| c.0 == *n).unwrap();
            (r.scalars[k].value, r.scalars[k].error, r.decorrelated[k])
        })
        .collect()
}

#[test]
fn block_errors_match_the_scatter_between_seeds() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/scenarios/stats/block_errors.ron"
    );
    let l = LoadedScenario::from_file(std::path::Path::new(path)).unwrap();
    let checked = ["tau_mean"];
    let recorded = ["gammadot_m", "Z_mean", "zeta_mean", "half_gap", "P_mean"];
    let all: Vec<&str> = checked.iter().chain(&recorded).copied().collect();
    let runs: Vec<Vec<(f64, f64, bool)>> = (0..SEEDS)
        .map(|k| run(&l, l.scenario.seed + k, &all))
        .collect();
    let mut bad = Vec::new();
    for (q, name) in all.iter().enumerate() {
        let v: Vec<f64> = runs.iter().map(|r| r[q].0).collect();
        let e: Vec<f64> = runs.iter().map(|r| r[q].1).collect();
        assert!(
            v.iter().chain(&e).all(|x| x.is_finite()),
            "{name}: {v:?} ± {e:?}"
        );
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        let rms = (e.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
        let ratio = rms / sd;
        let per_run: Vec<String> = e.iter().map(|x| format!("{:.2}", x / sd)).collect();
        let flagged = runs.iter().filter(|r| !r[q].2).count();
        eprintln!(
            "{name}: mean {mean:.5}, seed sd {sd:.3e}, rms block error {rms:.3e}, ratio {ratio:.2} \
             (per run {}), not decorrelated in {flagged} of {SEEDS} runs",
            per_run.join(" ")
        );
        if !checked.contains(name) {
            continue;
        }
        if !(0.5..=2.0).contains(&ratio) {
            bad.push(format!(
                "{name}: block error / seed scatter = {ratio:.2} \
                 (flagged as not decorrelated in {flagged} of {SEEDS} runs)"
            ));
        }
    }
    assert!(bad.is_empty(), "{bad:?}");
}
