//! `grains figure NAME --dry-run`: every run that will really run (the
//! calibration and ℓ runs a figure triggers included) with the CPU time
//! estimated from a probe; the point sets built into the binary serve
//! outside the repository.

use grains::figure::plan::{BUILTIN_PREFIX, Plan, builtin_file, builtin_plans};
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The built-in copies are the repository's files.
#[test]
fn built_in_point_sets_are_the_repository_files() {
    for name in ["calibration", "ell", "fig1", "fig2", "fig3", "fig4"] {
        let f = format!("{name}.ron");
        let disk = std::fs::read_to_string(repo().join("scenarios/figures").join(&f)).unwrap();
        assert_eq!(
            builtin_file(&builtin_plans().join(&f)),
            Some(disk.as_str()),
            "{f}"
        );
        let path = builtin_plans().join(&f);
        let (p, src) = Plan::load(&path).unwrap();
        for quick in [false, true] {
            for r in p.planned(&path, &src, quick).unwrap() {
                // every scenario a plan names is built in, and the same file
                let file = Path::new(&r.def.scenario);
                let disk =
                    std::fs::read_to_string(repo().join("scenarios/figures").join(file)).unwrap();
                assert_eq!(
                    builtin_file(&builtin_plans().join(file)),
                    Some(disk.as_str()),
                    "{}",
                    r.def.scenario
                );
                assert!(r.loaded.origin.starts_with(BUILTIN_PREFIX));
            }
        }
    }
    assert_eq!(builtin_file(&builtin_plans().join("nothing.ron")), None);
}

fn quick_runs(name: &str) -> usize {
    let path = repo().join("scenarios/figures").join(format!("{name}.ron"));
    let (p, src) = Plan::load(&path).unwrap();
    p.planned(&path, &src, true).unwrap().len()
}

/// Run from a folder outside the repository (the built-in point sets):
/// the quick fig2 lists its own run and the calibration and ell runs it
/// triggers, and a CPU-time line from the probe.
#[test]
fn quick_fig2_lists_the_runs_it_triggers_and_their_cpu_time() {
    let dir = std::env::temp_dir().join(format!("grains-dryrun-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_grains"))
        .args(["figure", "fig2", "--quick", "--dry-run", "--out", "tree"])
        .current_dir(&dir)
        .env("GRAINS_CACHE", dir.join("cache"))
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        o.status.success(),
        "{out}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    eprintln!("{out}");
    assert!(
        out.contains("point sets <built-in>/scenarios/figures"),
        "{out}"
    );
    let rows: Vec<Vec<&str>> = out
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("figure,"))
        .map(|l| l.split(',').collect())
        .collect();
    let count = |f: &str| rows.iter().filter(|r| r[0] == f).count();
    let (nc, ne, nf) = (
        quick_runs("calibration"),
        quick_runs("ell"),
        quick_runs("fig2"),
    );
    assert_eq!(
        (count("calibration"), count("ell"), count("fig2")),
        (nc, ne, nf),
        "{out}"
    );
    assert!(nc + ne > 0);
    let total = nc + ne + nf;
    assert!(out.contains(&format!("# {total} runs will run")), "{out}");
    // the calibration's frictional runs share one packing (their speeds differ)
    assert!(rows.iter().any(|r| r[4].starts_with("shared")), "{out}");
    // the calibration comes first, ell second (it needs μ_c), fig2 last
    let firsts: Vec<&str> = rows.iter().map(|r| r[0]).collect();
    assert_eq!(firsts.first(), Some(&"calibration"));
    assert_eq!(firsts.last(), Some(&"fig2"));
    // every run to do has a finite CPU-time estimate from the probe
    for r in &rows {
        let ns: f64 = r[8].parse().unwrap();
        let cpu: f64 = r[9].parse().unwrap();
        assert!(ns.is_finite() && ns > 1.0 && ns < 1e6, "{r:?}");
        assert!(cpu.is_finite() && cpu > 0.0, "{r:?}");
    }
    let line = out
        .lines()
        .find(|l| l.starts_with("# estimated CPU time:"))
        .unwrap_or_else(|| panic!("no CPU-time line: {out}"));
    assert!(line.contains(" s "), "{line}");
    assert!(
        out.lines()
            .any(|l| l.starts_with("# an estimate from a probe")),
        "{out}"
    );
    // a --plans folder that is not there: the error says where the point sets are
    let o = Command::new(env!("CARGO_BIN_EXE_grains"))
        .args([
            "figure",
            "fig2",
            "--quick",
            "--dry-run",
            "--plans",
            "nowhere",
        ])
        .current_dir(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("--plans") && err.contains("built into"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--seeds 1` plans the first seed of every point only: fig3's full plan
/// (35 points × 3 seeds) lists 35 runs, each the `_s0` run of the full
/// listing; `--seeds 0` is bad input (exit 2).
#[test]
fn seeds_option_keeps_the_first_seeds_only() {
    let dir = std::env::temp_dir().join(format!("grains-dryrun-seeds-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let rows = |extra: &[&str]| -> Vec<String> {
        let mut args = vec!["figure", "fig3", "--dry-run", "--out", "tree"];
        args.extend_from_slice(extra);
        let o = Command::new(env!("CARGO_BIN_EXE_grains"))
            .args(&args)
            .current_dir(&dir)
            .env("GRAINS_CACHE", dir.join("cache"))
            .output()
            .unwrap();
        let out = String::from_utf8_lossy(&o.stdout).to_string();
        assert!(
            o.status.success(),
            "{out}\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
        out.lines()
            .filter(|l| l.starts_with("fig3,"))
            .map(|l| l.split(',').nth(1).unwrap().to_string())
            .collect()
    };
    let all = rows(&[]);
    let first = rows(&["--seeds", "1"]);
    assert_eq!(all.len(), 105, "{all:?}");
    assert_eq!(first.len(), 35, "{first:?}");
    let want: Vec<String> = all.iter().filter(|r| r.ends_with("_s0")).cloned().collect();
    assert_eq!(first, want);
    let o = Command::new(env!("CARGO_BIN_EXE_grains"))
        .args(["figure", "fig3", "--dry-run", "--seeds", "0"])
        .current_dir(&dir)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}
