//! Criterion benchmarks of the hot kernels on a prepared dense packing:
//! the frictional and frictionless contact kernels (pair loop + gather), the
//! gather alone, the neighbour-list rebuild and the per-step rebuild check.
//!
//! The packing is `scenarios/bench_plain.ron` (2000 grains, k_n/P = 1e4),
//! compressed until steady and sheared 2000 steps (this setup takes about
//! half a minute), and the same state tiled 10× along x (20 000 grains).
//! Each kernel runs on 1 and 2 rayon threads. The tangential history is
//! restored before every timed call, so every iteration sees the state of the
//! sheared packing. Run with `cargo bench --bench kernels`.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use grains::bench::{prepare_cell, tiled_packing, widen};
use grains::broad_phase::NeighborList;
use grains::contact::kernel::{ContactModel, compute_contacts, gather_forces};
use grains::contact::laws::{Frictionless, NormalModel, TangentialModel};
use grains::contact::{ContactParams, Laws};
use grains::{GrainStore, LoadedScenario, PluginRegistry, SimOptions, Simulation};
use std::time::{Duration, Instant};

struct Packing {
    label: String,
    store: GrainStore,
    list: NeighborList,
    params: ContactParams,
    dt: f64,
}

fn take(mut sim: Simulation, label: String) -> Packing {
    let params = *sim.world.resource::<ContactParams>();
    let dt = sim.clock().dt;
    let store = sim.world.remove_resource::<GrainStore>().unwrap();
    let list = sim.world.remove_resource::<NeighborList>().unwrap();
    Packing {
        label,
        store,
        list,
        params,
        dt,
    }
}

fn packings() -> Vec<Packing> {
    let src = include_str!("../scenarios/bench_plain.ron");
    let loaded = LoadedScenario::from_str(src, "scenarios/bench_plain.ron").unwrap();
    let registry = PluginRegistry::default();
    eprintln!("preparing the dense packing (compression + 2000 shear steps)…");
    let mut base = prepare_cell(&loaded, 1, 2000, &registry).unwrap().sim;
    let k = 10;
    let wide = widen(&loaded, k).unwrap();
    let (grains, wall_z) = tiled_packing(&mut base, k, 1e-3, 1);
    let mut tiled = Simulation::from_packing(
        &wide,
        &grains,
        wall_z,
        &SimOptions {
            threads: 1,
            out_dir: None,
            registry,
        },
    )
    .unwrap();
    tiled.start_shear();
    tiled.steps(200);
    let n0 = base.store().n_free;
    let n1 = tiled.store().n_free;
    vec![take(base, format!("N{n0}")), take(tiled, format!("N{n1}"))]
}

fn pool(t: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(t)
        .build()
        .unwrap()
}

fn kernels(c: &mut Criterion) {
    let mut packs = packings();
    let pools = [(1usize, pool(1)), (2usize, pool(2))];
    for p in &mut packs {
        let n = p.store.n_free as u64;
        eprintln!(
            "{}: {} disks, {} candidate pairs",
            p.label,
            p.store.len(),
            p.list.pairs.len()
        );
        let mut g = c.benchmark_group(format!("contacts/{}", p.label));
        g.throughput(Throughput::Elements(n));
        g.measurement_time(Duration::from_secs(4));
        let hist0 = p.list.hist.clone();
        // the scenario's linear law, with and without its Coulomb spring
        let NormalModel::Linear(normal) = p.params.normal else {
            panic!("bench_plain uses the linear law")
        };
        let TangentialModel::Coulomb(coulomb) = p.params.tangential else {
            panic!("bench_plain is frictional")
        };
        let mut frictional = ContactModel::new(Laws {
            normal,
            tangential: coulomb,
        });
        let mut frictionless = ContactModel::new(Laws {
            normal,
            tangential: Frictionless,
        });
        for (t, pl) in &pools {
            for friction in [true, false] {
                let name = if friction {
                    "frictional"
                } else {
                    "frictionless"
                };
                g.bench_function(BenchmarkId::new(name, format!("{t}thr")), |b| {
                    b.iter_custom(|iters| {
                        pl.install(|| {
                            let mut total = Duration::ZERO;
                            for _ in 0..iters {
                                if friction {
                                    p.list.hist.copy_from_slice(&hist0);
                                }
                                let t0 = Instant::now();
                                if friction {
                                    compute_contacts(
                                        &mut p.store,
                                        &mut p.list,
                                        &mut frictional,
                                        p.dt,
                                    );
                                } else {
                                    compute_contacts(
                                        &mut p.store,
                                        &mut p.list,
                                        &mut frictionless,
                                        p.dt,
                                    );
                                }
                                total += t0.elapsed();
                            }
                            total
                        })
                    })
                });
            }
            g.bench_function(BenchmarkId::new("gather_only", format!("{t}thr")), |b| {
                b.iter(|| pl.install(|| gather_forces(&mut p.store, &p.list)))
            });
        }
        p.list.hist.clear();
        p.list.hist.extend_from_slice(&hist0);
        g.finish();

        let mut g = c.benchmark_group(format!("broad/{}", p.label));
        g.throughput(Throughput::Elements(n));
        g.measurement_time(Duration::from_secs(4));
        g.bench_function("rebuild", |b| b.iter(|| p.list.rebuild(&mut p.store)));
        g.bench_function("needs_rebuild_check", |b| {
            b.iter(|| std::hint::black_box(p.list.needs_rebuild(&p.store)))
        });
        g.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(Duration::from_secs(1));
    targets = kernels
}
criterion_main!(benches);
