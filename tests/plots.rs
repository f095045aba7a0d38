//! The pictures of a run: PNGs are drawn at the end of the run and when a
//! draw is requested mid-run, not at each write of the CSV files; a picture
//! or a CSV file that cannot be written fails the run, naming the file, and
//! reaches the exit status of `grains run`.

use grains::clock::Phase;
use grains::sim::RunOverrides;
use grains::{GrainsError, LoadedScenario, SimOptions, Simulation};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

const SCENARIO: &str = r#"(
    name: "plots",
    seed: 3,
    grains: (count: 200, polydispersity: 0.2),
    cell: (width: 10.0),
    walls: (speed: 1.0),
    run: (warmup_strain: 0.1, steady: None, strain: 0.6),
    forcing: [BufferLayers(amplitude: 0.25, thickness: 3.0, sigma: 1.0)],
    observables: [
        Rheology(every: 10, mu_c: Some(0.3), write_every: 5),
        ShearRateField(every: 10, bulk_margin: 2.0, write_every: 5),
    ],
)"#;

const PNGS: [&str; 4] = [
    "rheology_stress.png",
    "rheology_dZ.png",
    "gammadot_pdf.png",
    "gammadot_spacetime.png",
];

fn folder(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grains-plots-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn simulation(out: &Path) -> Simulation {
    let l = LoadedScenario::from_str(SCENARIO, "plots.ron").unwrap();
    Simulation::new(
        &l,
        &SimOptions {
            threads: 1,
            out_dir: Some(out.to_path_buf()),
            ..Default::default()
        },
    )
    .unwrap()
}

#[test]
fn pngs_are_drawn_at_finish_and_on_request_not_at_each_write() {
    let d = folder("timing");
    let out = d.join("run");
    let mut sim = simulation(&out);
    let request = sim.draw_request();
    // 0: waiting for the CSV files; 1: a draw requested; 2: drawn
    let mut state = 0;
    let mut csv_writes_without_png = 0;
    let stop = Arc::new(AtomicBool::new(false));
    sim.run(Some(&out), RunOverrides::default(), stop, &mut |p| {
        if p.phase != Phase::Measure {
            return;
        }
        let csv = out.join("rheology.csv").exists() && out.join("gammadot_summary.csv").exists();
        let pngs = PNGS.iter().filter(|f| out.join(f).exists()).count();
        match state {
            0 if csv => {
                // the CSV files are written as the run goes, the PNGs not
                assert_eq!(pngs, 0, "a PNG was drawn at a write of the CSV files");
                csv_writes_without_png += 1;
                if csv_writes_without_png == 2 {
                    request.store(true, Ordering::Relaxed);
                    state = 1;
                }
            }
            1 => {
                assert_eq!(pngs, PNGS.len(), "the requested draw did not happen");
                assert!(
                    !request.load(Ordering::Relaxed),
                    "the request was not cleared"
                );
                for f in PNGS {
                    std::fs::remove_file(out.join(f)).unwrap();
                }
                state = 2;
            }
            _ => {}
        }
    })
    .unwrap();
    assert_eq!(state, 2, "the run ended before the request was seen");
    // and drawn again at the end of the run
    for f in PNGS {
        let len = std::fs::metadata(out.join(f)).map(|m| m.len()).unwrap_or(0);
        assert!(len > 0, "{f} was not drawn at finish");
    }
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn a_png_that_cannot_be_written_fails_the_run_naming_it() {
    let d = folder("png");
    let out = d.join("run");
    std::fs::create_dir_all(out.join("gammadot_pdf.png")).unwrap();
    let mut sim = simulation(&out);
    let stop = Arc::new(AtomicBool::new(false));
    let e = sim
        .run(Some(&out), RunOverrides::default(), stop, &mut |_| {})
        .unwrap_err();
    assert!(matches!(e, GrainsError::Io { .. }), "{e}");
    assert!(e.to_string().contains("gammadot_pdf.png"), "{e}");
    let meta = grains::output::read_meta(&out).unwrap();
    assert_eq!(meta["status"], "failed");
    let lost = meta["output_errors"].to_string();
    assert!(lost.contains("gammadot_pdf.png"), "{lost}");
    // the other pictures are drawn all the same
    assert!(out.join("rheology_stress.png").exists());
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn a_csv_that_cannot_be_written_reaches_the_exit_status() {
    let d = folder("csv");
    std::fs::write(d.join("plots.ron"), SCENARIO).unwrap();
    let out = d.join("run");
    std::fs::create_dir_all(out.join("rheology_scalars.csv")).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_grains"))
        .args(["run", d.join("plots.ron").to_str().unwrap()])
        .args(["--out", out.to_str().unwrap(), "--threads", "1"])
        .env("GRAINS_CACHE", "off")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("rheology_scalars.csv") && err.contains("not all written"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(d);
}
