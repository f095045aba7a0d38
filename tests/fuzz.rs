//! The fuzzing harness's bounded run (see `grains::fuzz`): a fixed seed's
//! first inputs, mutations of every scenario, sweep and figure plan file of
//! the repository, must all be accepted or refused with status 2 (1 for a
//! sweep's or plan's missing file) — no panic, no wrong status — and the
//! sampled accepted scenarios must build and run a few steps of each phase.
//! Every failure a campaign found is a file of `tests/fuzz_regressions/`,
//! checked here with what its first line expects.

use grains::fuzz::{self, Outcome, Tally};
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// Inputs of the bounded run (`GRAINS_FUZZ_INPUTS` overrides).
const INPUTS: u64 = 20_000;
/// One accepted input in this many is built and run.
const RUN_EVERY: u64 = 30;
const SEED: u64 = 15;

#[test]
fn bounded_campaign_finds_nothing() {
    let corpus = fuzz::corpus(root());
    assert!(
        corpus.len() >= 30,
        "the corpus lost its files: {}",
        corpus.len()
    );
    for k in [fuzz::Kind::Scenario, fuzz::Kind::Sweep, fuzz::Kind::Plan] {
        assert!(corpus.iter().any(|s| s.kind == k), "no {k:?} seed");
    }
    let n: u64 = std::env::var("GRAINS_FUZZ_INPUTS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(INPUTS);
    fuzz::quiet_panics();
    let start = std::time::Instant::now();
    // two workers: the inputs are independent and each is regenerated from (seed, index)
    let tallies: Vec<Tally> = std::thread::scope(|sc| {
        let hs: Vec<_> = (0..2u64)
            .map(|w| {
                let corpus = &corpus;
                sc.spawn(move || {
                    let mut t = Tally::default();
                    for i in (w..n).step_by(2) {
                        let (which, bytes) = fuzz::input(corpus, SEED, i);
                        let run = fuzz::sampled(SEED, i, RUN_EVERY);
                        let o = fuzz::check(&corpus[which], &bytes, run);
                        t.book(&o, i, &bytes, which);
                    }
                    t
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let mut t = tallies[0].clone();
    let u = &tallies[1];
    t.inputs += u.inputs;
    t.accepted += u.accepted;
    t.ran += u.ran;
    t.refused += u.refused;
    t.refused_io += u.refused_io;
    t.unpositioned += u.unpositioned;
    for (k, v) in &u.failures {
        t.failures.entry(k.clone()).or_insert_with(|| v.clone());
    }
    eprintln!(
        "fuzz: {} in {:.1} s",
        t.summary(),
        start.elapsed().as_secs_f64()
    );
    assert_eq!(t.inputs, n);
    // the mutations reach both sides of validation, and the runs happen
    assert!(t.accepted > n / 50, "{}", t.summary());
    assert!(t.refused > n / 2, "{}", t.summary());
    assert!(t.ran >= n / 1000, "{}", t.summary());
    let mut report = String::new();
    for (key, (count, index, bytes, which)) in &t.failures {
        report.push_str(&format!(
            "\n{key} ×{count}: first at input {index} (seed file {}):\n{}\n",
            corpus[*which].path.display(),
            String::from_utf8_lossy(&bytes[..bytes.len().min(2000)])
        ));
    }
    assert!(t.failures.is_empty(), "{}\n{report}", t.summary());
}

/// Each file of tests/fuzz_regressions reproduces a failure found by the
/// harness or the issue; its first line says what must happen now:
/// `// expect: refused FIELD` (status 2 on FIELD, positioned),
/// `// expect: unknown FIELD` (status 2, a syntax error at FIELD's line and
/// column naming it as unknown) or `// expect: runs` (builds and runs a few
/// steps of each phase).
#[test]
fn fuzz_regressions_are_refused_or_run() {
    let dir = root().join("tests/fuzz_regressions");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "ron"))
        .collect();
    files.sort();
    assert!(files.len() >= 12, "{files:?}");
    fuzz::quiet_panics();
    for p in &files {
        let bytes = std::fs::read(p).unwrap();
        let text = String::from_utf8_lossy(&bytes).to_string();
        let expect = text
            .lines()
            .next()
            .and_then(|l| l.strip_prefix("// expect: "))
            .unwrap_or_else(|| panic!("{}: no `// expect:` line", p.display()))
            .to_string();
        let seed = fuzz::Seed {
            path: p.clone(),
            kind: fuzz::Kind::Scenario,
            text: text.clone(),
        };
        let o = fuzz::check(&seed, &bytes, true);
        assert!(
            fuzz::failure_key(&o).is_none(),
            "{}: {o:?}\n{text}",
            p.display()
        );
        if expect == "runs" {
            assert_eq!(o, Outcome::Accepted { ran: true }, "{}", p.display());
        } else if let Some(field) = expect.strip_prefix("unknown ") {
            let e = grains::LoadedScenario::from_str(&text, "r.ron")
                .err()
                .unwrap_or_else(|| panic!("{}: accepted", p.display()));
            assert_eq!(e.exit_code(), 2, "{}: {e}", p.display());
            let at = text
                .lines()
                .enumerate()
                .skip(1)
                .find_map(|(i, l)| l.find(&format!("{field}:")).map(|c| (i + 1, c + 1)))
                .unwrap_or_else(|| panic!("{}: `{field}:` not in the file", p.display()));
            match &e {
                grains::GrainsError::Syntax {
                    position, message, ..
                } => {
                    assert_eq!(
                        (position.line, position.col),
                        (Some(at.0), Some(at.1)),
                        "{}: {e}",
                        p.display()
                    );
                    assert!(message.contains(field), "{}: {e}", p.display());
                }
                _ => panic!("{}: {e:?}", p.display()),
            }
        } else {
            let field = expect
                .strip_prefix("refused ")
                .unwrap_or_else(|| panic!("{}: bad expect line", p.display()));
            let e = grains::LoadedScenario::from_str(&text, "r.ron")
                .err()
                .unwrap_or_else(|| panic!("{}: accepted", p.display()));
            assert_eq!(e.exit_code(), 2, "{}: {e}", p.display());
            assert_eq!(e.field(), Some(field), "{}: {e}", p.display());
            match &e {
                grains::GrainsError::Invalid { position, .. } => {
                    assert!(
                        position.line.is_some(),
                        "{}: unpositioned: {e}",
                        p.display()
                    )
                }
                _ => panic!("{}: {e:?}", p.display()),
            }
        }
    }
}
