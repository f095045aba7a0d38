//! libFuzzer target over grains' input path: the first byte picks what the
//! rest is read as (a scenario, a sweep file or a figure's point set, as
//! `grains::fuzz::check` reads the repository's seed files), and the rest
//! goes through the same load-and-validate path as `grains check`. A panic
//! aborts (libFuzzer's panic hook); a refusal with the wrong exit status is
//! made a panic here, so libFuzzer keeps the input as a crash.
#![no_main]

use grains::fuzz::{Kind, Outcome, Seed, check};
use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;

fuzz_target!(|data: &[u8]| {
    let Some((&k, bytes)) = data.split_first() else {
        return;
    };
    // relative paths in sweeps and point sets resolve from the seeds' folders
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let (kind, path) = match k % 3 {
        0 => (Kind::Scenario, root.join("scenarios/fuzz.ron")),
        1 => (Kind::Sweep, root.join("scenarios/fuzz.sweep.ron")),
        _ => (Kind::Plan, root.join("scenarios/figures/fuzz.ron")),
    };
    let seed = Seed {
        path,
        kind,
        text: String::new(),
    };
    if let Outcome::Failed { key, message } = check(&seed, bytes, false) {
        panic!("{key}: {message}");
    }
});
