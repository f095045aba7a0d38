//! A run whose measurements did not all reach the disk does not report
//! `completed`: a run folder deleted during the run, and a full disk (a
//! 1 MiB tmpfs, where the machine lets the test mount one), end with exit
//! status 1 and name what was lost, and leave no temporary file behind.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const SCENARIO: &str = r#"(
    name: "faults",
    seed: 3,
    grains: (count: 200, polydispersity: 0.2),
    cell: (width: 10.0),
    walls: (speed: 1.0),
    run: (warmup_strain: 0.2, steady: None, strain: 1.0),
    forcing: [BufferLayers(amplitude: 0.25, thickness: 3.0, sigma: 1.0)],
    observables: [
        TimeSeries(every: 10),
        Rheology(every: 20, mu_c: Some(0.3), write_every: 50),
        ShearRateField(every: 10, bulk_margin: 2.0, write_every: 30),
    ],
)"#;

fn base(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("grains-faults-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("faults.ron"), SCENARIO).unwrap();
    d
}

fn grains(scen: &Path, out: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_grains"));
    c.args([
        "run",
        scen.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ])
    .args(["--threads", "1"])
    .env("GRAINS_CACHE", "off");
    c
}

#[test]
fn a_run_folder_deleted_during_the_run_is_not_completed() {
    let d = base("vanished");
    let out = d.join("run");
    let mut child = grains(&d.join("faults.ron"), &out)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // delete the folder once the measurement writes Γ̇ (file events only)
    while !out.join("gammadot_summary.csv").exists() {
        assert!(child.try_wait().unwrap().is_none(), "the run ended first");
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    // the run may create a file between the listing and the removal
    // (ENOTEMPTY): delete again until the folder is gone
    let mut tries = 0;
    while let Err(e) = std::fs::remove_dir_all(&out) {
        tries += 1;
        assert!(tries < 1000, "cannot delete the run folder: {e}");
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    let o = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("vanished") && err.contains("not all written"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(d);
}

#[test]
fn a_full_disk_is_not_completed() {
    let d = base("full");
    let mnt = d.join("tiny");
    std::fs::create_dir_all(&mnt).unwrap();
    let mounted = Command::new("mount")
        .args([
            "-t",
            "tmpfs",
            "-o",
            "size=1m",
            "tmpfs",
            mnt.to_str().unwrap(),
        ])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !mounted {
        // not root, or no mount in this container: the folder case above
        // covers the status logic; say so instead of passing silently
        eprintln!("SKIPPED: cannot mount a 1 MiB tmpfs here");
        let _ = std::fs::remove_dir_all(d);
        return;
    }
    let out = mnt.join("run");
    let o = grains(&d.join("faults.ron"), &out).output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    let left: Vec<String> = std::fs::read_dir(&out)
        .map(|r| {
            r.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().to_string())
                .filter(|n| n.ends_with(".tmp"))
                .collect()
        })
        .unwrap_or_default();
    let _ = Command::new("umount").arg(&mnt).status();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("No space left") && err.contains("not all written"),
        "{err}"
    );
    assert!(left.is_empty(), "temporary files left: {left:?}");
    let _ = std::fs::remove_dir_all(d);
}
