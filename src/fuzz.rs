//! A seeded fuzzer of grains' input files, in the project so that its
//! bounded run is a test (`tests/fuzz.rs`) and its long campaigns a script
//! (`scripts/fuzz_campaign.sh`, driving `examples/fuzz_campaign.rs`).
//!
//! Every scenario, sweep and figure plan file of the repository is a seed
//! ([`corpus`]). Input `k` of seed `s` ([`input`]) is one of them with one
//! to four mutations drawn by a generator seeded from `(s, k)`, so any input
//! is regenerated from its two numbers: byte-level ones (flips, inserted
//! bytes, bytes that are not UTF-8, truncation) and structure-aware ones
//! (a number replaced by a boundary value such as 0, −0, ±1e308, a
//! subnormal, NaN, ±inf or a huge integer; a field deleted, duplicated, or
//! replaced by an unknown one; a list element duplicated, as two
//! identical observables or plugins; a value of the wrong type; a value
//! nested thousands of brackets deep; a fragment of another file spliced
//! in). [`check`] drives the library's load-and-validate path in-process
//! under `catch_unwind` and, for a sample of the accepted scenarios, builds
//! the simulation and runs a few steps of each phase. A panic is a failure,
//! keyed by its location and message; so is a refusal with a status other
//! than 2 (bad input) for text that was given in full. [`shrink`] reduces
//! a failing input to a minimal one with the same key.
//!
//! An allocation failure aborts the process and cannot be caught: the
//! campaign runs its inputs in a child process under a memory limit and
//! counts a child that dies as a failure of the input it was checking.

use crate::GrainsError;
use crate::scenario::LoadedScenario;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// What a seed file is read as.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A scenario (`LoadedScenario`).
    Scenario,
    /// A sweep file (`*.sweep.ron`, `sweep::from_str`).
    Sweep,
    /// A figure's point set (`scenarios/figures/*.ron`, `figure::plan::Plan`).
    Plan,
}

/// A file of the corpus.
#[derive(Debug, Clone)]
pub struct Seed {
    /// Where it is (relative paths in sweeps and plans resolve from its folder).
    pub path: PathBuf,
    /// How it is read.
    pub kind: Kind,
    /// Its text.
    pub text: String,
}

/// Every scenario, sweep and plan file under `root` (a grains checkout):
/// `scenarios/`, `tests/scenarios/`, `tests/fuzz_regressions/` and
/// `plugins/*/scenarios/`, sorted by path (expected-output files left out).
pub fn corpus(root: &Path) -> Vec<Seed> {
    let mut dirs = vec![
        root.join("scenarios"),
        root.join("tests/scenarios"),
        root.join("tests/fuzz_regressions"),
    ];
    if let Ok(rd) = std::fs::read_dir(root.join("plugins")) {
        for e in rd.flatten() {
            dirs.push(e.path().join("scenarios"));
        }
    }
    let mut files = Vec::new();
    while let Some(d) = dirs.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd.flatten() {
            let p = e.path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "ron")
                && !p.to_string_lossy().ends_with(".expect.ron")
            {
                files.push(p);
            }
        }
    }
    files.sort();
    files
        .into_iter()
        .filter_map(|path| {
            let text = std::fs::read_to_string(&path).ok()?;
            let name = path.to_string_lossy();
            let kind = if name.ends_with(".sweep.ron") {
                Kind::Sweep
            } else if path
                .parent()
                .is_some_and(|p| p.ends_with("scenarios/figures"))
            {
                Kind::Plan
            } else {
                Kind::Scenario
            };
            Some(Seed { path, kind, text })
        })
        .collect()
}

/// Numbers at the edges of what f64, u64, i64 and i32 hold.
pub const BOUNDARY_NUMBERS: &[&str] = &[
    "0",
    "-0",
    "0.0",
    "-0.0",
    "1",
    "-1",
    "1e308",
    "-1e308",
    "1.7976931348623157e308",
    "1e-308",
    "1e-320",
    "4e-324",
    "-1e-320",
    "1e-9",
    "1e9",
    "1e-300",
    "NaN",
    "inf",
    "-inf",
    "18446744073709551615",
    "18446744073709551616",
    "9223372036854775807",
    "-9223372036854775808",
    "2147483648",
    "4294967296",
    "4294967295",
    "65536",
    "-2147483649",
    "0.5",
    "2",
    "3",
];

/// Values of other types, to put where a number, a string or a struct is expected.
const WRONG_TYPES: &[&str] = &[
    "\"text\"",
    "\"\"",
    "true",
    "()",
    "[]",
    "[1, 2]",
    "(x: 1)",
    "Some(1)",
    "None",
    "'c'",
    "Uniform",
    "{}",
    "{\"a\": 1}",
    "b\"bytes\"",
];

/// Field names no type has.
const UNKNOWN_FIELDS: &[&str] = &["colour", "count2", "r#type", "limits", "every", "name"];

/// A token of RON text found by the mutator's lexer.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Tok {
    Number,
    Ident,
    Str,
}

fn tokens(t: &[u8]) -> Vec<(Tok, usize, usize)> {
    let mut v = Vec::new();
    let mut i = 0;
    while i < t.len() {
        let c = t[i];
        if c == b'/' && t.get(i + 1) == Some(&b'/') {
            while i < t.len() && t[i] != b'\n' {
                i += 1;
            }
        } else if c == b'"' {
            let s = i;
            i += 1;
            while i < t.len() && t[i] != b'"' {
                if t[i] == b'\\' {
                    i += 1;
                }
                i += 1;
            }
            i = (i + 1).min(t.len());
            v.push((Tok::Str, s, i));
        } else if c.is_ascii_digit()
            || (c == b'-' && t.get(i + 1).is_some_and(|d| d.is_ascii_digit()))
        {
            let s = i;
            i += 1;
            while i < t.len()
                && (t[i].is_ascii_alphanumeric()
                    || t[i] == b'.'
                    || t[i] == b'_'
                    || ((t[i] == b'-' || t[i] == b'+') && matches!(t[i - 1], b'e' | b'E')))
            {
                i += 1;
            }
            v.push((Tok::Number, s, i));
        } else if c.is_ascii_alphabetic() || c == b'_' {
            let s = i;
            while i < t.len() && (t[i].is_ascii_alphanumeric() || t[i] == b'_') {
                i += 1;
            }
            v.push((Tok::Ident, s, i));
        } else {
            i += 1;
        }
    }
    v
}

/// The end of the value starting at `from`: the first `,` or closing
/// bracket at depth 0.
fn value_end(t: &[u8], from: usize) -> usize {
    let mut depth = 0i32;
    let mut i = from;
    while i < t.len() {
        match t[i] {
            b'(' | b'[' | b'{' => depth += 1,
            b')' | b']' | b'}' => {
                if depth == 0 {
                    return i;
                }
                depth -= 1;
            }
            b',' if depth == 0 => return i,
            b'"' => {
                i += 1;
                while i < t.len() && t[i] != b'"' {
                    if t[i] == b'\\' {
                        i += 1;
                    }
                    i += 1;
                }
            }
            _ => {}
        }
        i += 1;
    }
    t.len()
}

/// `key: value` fields: (start of key, start of value, end of value).
fn fields(t: &[u8]) -> Vec<(usize, usize, usize)> {
    let toks = tokens(t);
    let mut v = Vec::new();
    for &(k, s, e) in &toks {
        if k != Tok::Ident {
            continue;
        }
        let mut j = e;
        while j < t.len() && t[j] == b' ' {
            j += 1;
        }
        if t.get(j) == Some(&b':') {
            let vs = j + 1;
            v.push((s, vs, value_end(t, vs)));
        }
    }
    v
}

/// Elements of lists: (start, end) of each top-level element of each `[...]`.
fn list_items(t: &[u8]) -> Vec<(usize, usize)> {
    let mut v = Vec::new();
    for (i, &c) in t.iter().enumerate() {
        if c != b'[' {
            continue;
        }
        let mut s = i + 1;
        loop {
            while s < t.len() && t[s].is_ascii_whitespace() {
                s += 1;
            }
            if s >= t.len() || t[s] == b']' {
                break;
            }
            let e = value_end(t, s);
            if e <= s {
                break;
            }
            v.push((s, e));
            if e >= t.len() || t[e] != b',' {
                break;
            }
            s = e + 1;
        }
    }
    v
}

fn pick<'a, T>(rng: &mut ChaCha8Rng, v: &'a [T]) -> Option<&'a T> {
    if v.is_empty() {
        None
    } else {
        Some(&v[rng.random_range(0..v.len())])
    }
}

fn splice(t: &mut Vec<u8>, s: usize, e: usize, with: &[u8]) {
    t.splice(s..e, with.iter().copied());
}

/// Apply one mutation drawn from `rng` to `t`; `other` is another file of
/// the corpus, for splicing.
fn mutate(rng: &mut ChaCha8Rng, t: &mut Vec<u8>, other: &[u8]) {
    let op = rng.random_range(0..20u32);
    match op {
        // a number scaled by a power of ten, negated or nudged: values a
        // scenario may well accept, so that the sample runs see them
        16 | 17 => {
            let toks: Vec<_> = tokens(t)
                .into_iter()
                .filter(|x| x.0 == Tok::Number)
                .collect();
            if let Some(&(_, s, e)) = pick(rng, &toks) {
                let old = String::from_utf8_lossy(&t[s..e]).to_string();
                let v: f64 = old.parse().unwrap_or(1.0);
                let int = !old.contains(['.', 'e', 'E']);
                let new = match rng.random_range(0..4u32) {
                    0 => v * 10f64.powi(rng.random_range(-6..=6)),
                    1 => -v,
                    2 => v + 1.0,
                    _ => v * (0.5 + rng.random::<f64>()),
                };
                let text = if int && new.fract() == 0.0 && new.abs() < 1e15 {
                    format!("{}", new as i64)
                } else {
                    format!("{new:e}")
                };
                splice(t, s, e, text.as_bytes());
            }
        }
        // an observable, forcing or section added
        18 | 19 => {
            const ADD: &[&str] = &[
                "observables: [Rheology(every: 1, bin_width: 0.5, blocks: 2, write_every: 1)], ",
                "observables: [ShearRateField(every: 1, write_every: 1, blocks: 2)], ",
                "observables: [Snapshots(every: 1, formats: [Vtk, LammpsDump])], ",
                "observables: [TimeSeries(every: 1), EnergyBudget(every: 1), Profiles(every: 1)], ",
                "observables: [], simple_shear: (inertial_number: 0.1, every: 1), forcing: [], ",
                "forcing: [BufferLayers(amplitude: 0.25, thickness: 2.0)], ",
                "forcing: [MicroRheometer(amplitude: 0.1, half_height: 1.0)], ",
                "forcing: [Zone(direction: Z, amplitude: -1.0, anchor: TopWall, profile: Uniform)], ",
                "walls: (pressure_steps: [(at_strain: 0.0, pressure: 2.0)], servo: Top), ",
                "cell: (allow_overlaps: true, initial_packing_fraction: 0.95), ",
                "run: (steady: None, warmup_strain: 0.0, strain: 0.0), ",
                "time: (allow_unstable: true, dt_over_tc: 0.9), ",
                "grains: (count: 1, polydispersity: 0.0), ",
                "grains: (count: 3000, polydispersity: 0.99), ",
            ];
            if let Some(at) = t.iter().position(|&c| c == b'(') {
                let add = pick(rng, ADD).copied().unwrap_or("");
                splice(t, at + 1, at + 1, add.as_bytes());
            }
        }
        // a number replaced by a boundary value (the most frequent: it is
        // where the limits and the arithmetic live)
        0..=4 => {
            let toks: Vec<_> = tokens(t)
                .into_iter()
                .filter(|x| x.0 == Tok::Number)
                .collect();
            if let (Some(&(_, s, e)), Some(b)) = (pick(rng, &toks), pick(rng, BOUNDARY_NUMBERS)) {
                splice(t, s, e, b.as_bytes());
            }
        }
        // a field deleted (with its comma)
        5 => {
            if let Some(&(k, _, e)) = pick(rng, &fields(t)) {
                let e = if t.get(e) == Some(&b',') { e + 1 } else { e };
                splice(t, k, e, b"");
            }
        }
        // a field duplicated
        6 => {
            if let Some(&(k, _, e)) = pick(rng, &fields(t)) {
                let mut f = t[k..e].to_vec();
                f.extend_from_slice(b", ");
                splice(t, k, k, &f);
            }
        }
        // an unknown field, or a known name with a boundary value
        7 => {
            if let Some(&(k, _, _)) = pick(rng, &fields(t)) {
                let name = pick(rng, UNKNOWN_FIELDS).copied().unwrap_or("x");
                let val = pick(rng, BOUNDARY_NUMBERS).copied().unwrap_or("1");
                splice(t, k, k, format!("{name}: {val}, ").as_bytes());
            }
        }
        // a list element duplicated (two identical observables, plugins, forcings…)
        8 => {
            if let Some(&(s, e)) = pick(rng, &list_items(t)) {
                let mut f = t[s..e].to_vec();
                f.extend_from_slice(b", ");
                splice(t, s, s, &f);
            }
        }
        // a value of the wrong type
        9 => {
            if let (Some(&(_, vs, ve)), Some(w)) = (pick(rng, &fields(t)), pick(rng, WRONG_TYPES)) {
                splice(t, vs, ve, format!(" {w}").as_bytes());
            }
        }
        // a value nested deep
        10 => {
            if let Some(&(_, vs, ve)) = pick(rng, &fields(t)) {
                let n = [2usize, 64, 200, 5_000, 50_000][rng.random_range(0..5)];
                let (o, c) = [(b'(', b')'), (b'[', b']'), (b'{', b'}')][rng.random_range(0..3)];
                let mut f = vec![o; n];
                f.extend_from_slice(&t[vs..ve]);
                f.extend(std::iter::repeat_n(c, n));
                splice(t, vs, ve, &f);
            }
        }
        // truncation
        11 => {
            if !t.is_empty() {
                let at = rng.random_range(0..t.len());
                t.truncate(at);
            }
        }
        // bytes flipped, inserted, or made invalid UTF-8
        12 => {
            let n = rng.random_range(1..4usize);
            for _ in 0..n {
                if t.is_empty() {
                    break;
                }
                let at = rng.random_range(0..t.len());
                match rng.random_range(0..4u32) {
                    0 => t[at] ^= 1 << rng.random_range(0..8u32),
                    1 => t.insert(at, rng.random::<u8>()),
                    2 => t.insert(at, [0xff, 0xc3, 0x80, 0xe2][rng.random_range(0..4)]),
                    _ => {
                        t.remove(at);
                    }
                }
            }
        }
        // an identifier replaced by another of the file (variant swaps, key swaps)
        13 => {
            let ids: Vec<_> = tokens(t)
                .into_iter()
                .filter(|x| x.0 == Tok::Ident)
                .collect();
            if let (Some(&(_, s, e)), Some(&(_, s2, e2))) = (pick(rng, &ids), pick(rng, &ids)) {
                let w = t[s2..e2].to_vec();
                splice(t, s, e, &w);
            }
        }
        // a fragment of another file spliced in
        14 => {
            let f = fields(other);
            if let (Some(&(k, _, e)), Some(&(at, _, _))) = (pick(rng, &f), pick(rng, &fields(t))) {
                let mut frag = other[k..e].to_vec();
                frag.extend_from_slice(b", ");
                splice(t, at, at, &frag);
            }
        }
        // a string value replaced (paths, names, plugin names)
        _ => {
            let strs: Vec<_> = tokens(t).into_iter().filter(|x| x.0 == Tok::Str).collect();
            let repl = [
                "\"\"",
                "\"/\"",
                "\"../../../../etc/passwd\"",
                "\"a\\u{0}b\"",
                "\"é\"",
                "\"timeseries\"",
            ];
            if let (Some(&(_, s, e)), Some(r)) = (pick(rng, &strs), pick(rng, &repl)) {
                splice(t, s, e, r.as_bytes());
            }
        }
    }
}

/// The generator of input `index` of campaign seed `seed`.
fn rng_for(seed: u64, index: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(index);
    r
}

/// Input `index` of campaign `seed`: (the seed file it mutates, its bytes).
pub fn input(corpus: &[Seed], seed: u64, index: u64) -> (usize, Vec<u8>) {
    let mut rng = rng_for(seed, index);
    let which = rng.random_range(0..corpus.len());
    let other = rng.random_range(0..corpus.len());
    let mut t = corpus[which].text.as_bytes().to_vec();
    let n = rng.random_range(1..=4u32);
    for _ in 0..n {
        mutate(&mut rng, &mut t, corpus[other].text.as_bytes());
    }
    (which, t)
}

/// What checking one input gave.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// Loaded and valid; `ran` says whether the sample run was made.
    Accepted {
        /// The short run was made (and did not panic).
        ran: bool,
    },
    /// Refused with a positioned message (or one about the file as a whole).
    Refused {
        /// The exit status the command line would give.
        code: i32,
    },
    /// Refused with an `Invalid` error whose field is written in the text
    /// but which carries no position.
    RefusedUnpositioned,
    /// A panic, or a refusal with the wrong exit status: a bug.
    Failed {
        /// What identifies it: the panic's location and message's first
        /// line, or the wrong status.
        key: String,
        /// The whole message.
        message: String,
    },
}

static LAST_PANIC: Mutex<Option<(String, String)>> = Mutex::new(None);
static CHECKING: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
static HOOK: std::sync::Once = std::sync::Once::new();

/// While any [`check`] runs, record panics (location, message; of any
/// thread) instead of printing them; other panics go to the previous hook.
/// Call once before checking inputs (later calls do nothing).
pub fn quiet_panics() {
    HOOK.call_once(|| {
        let prev = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if CHECKING.load(std::sync::atomic::Ordering::SeqCst) == 0 {
                return prev(info);
            }
            let loc = info
                .location()
                .map(|l| format!("{}:{}", l.file(), l.line()))
                .unwrap_or_default();
            let msg = if let Some(s) = info.payload().downcast_ref::<&str>() {
                s.to_string()
            } else if let Some(s) = info.payload().downcast_ref::<String>() {
                s.clone()
            } else {
                String::new()
            };
            if let Ok(mut g) = LAST_PANIC.lock() {
                *g = Some((loc, msg));
            }
        }));
    });
}

/// The number a panic message starts with replaced by `N`, so that one bug
/// with different values is one key.
fn generalise(msg: &str) -> String {
    let first = msg.lines().next().unwrap_or("");
    let mut out = String::new();
    let mut last_digit = false;
    for c in first.chars() {
        if c.is_ascii_digit() {
            if !last_digit {
                out.push('N');
            }
            last_digit = true;
        } else {
            out.push(c);
            last_digit = false;
        }
    }
    out.chars().take(160).collect()
}

/// Steps of each phase in the sample runs.
pub const RUN_STEPS: u64 = 12;

/// Largest grain count (walls included) of a sample run.
pub const RUN_MAX_GRAINS: f64 = 6000.0;

fn judge(e: &GrainsError, text: &str, kind: Kind) -> Outcome {
    let code = e.exit_code();
    let io_ok = matches!(e, GrainsError::Io { .. }) && kind != Kind::Scenario;
    if code != 2 && !io_ok {
        return Outcome::Failed {
            key: format!("exit status {code} for bad input"),
            message: e.to_string(),
        };
    }
    if let GrainsError::Invalid {
        field, position, ..
    } = e
    {
        let key = field.rsplit('.').next().unwrap_or(field);
        let key = key.split('[').next().unwrap_or(key);
        if position.line.is_none() && text.contains(&format!("{key}:")) && kind == Kind::Scenario {
            return Outcome::RefusedUnpositioned;
        }
    }
    Outcome::Refused { code }
}

fn run_sample(l: &LoadedScenario) -> Result<(), GrainsError> {
    let opts = crate::SimOptions {
        threads: 1,
        out_dir: None,
        registry: Default::default(),
    };
    // the watchdog checks every step: a run that blows up stops at once
    // (an unstable one would otherwise lay out grids up to their cap on
    // each neighbour rebuild until the watchdog's next check)
    let mut l = l.clone();
    l.scenario.watchdog.every = 1;
    let mut sim = crate::Simulation::new(&l, &opts)?;
    sim.steps(RUN_STEPS);
    if l.scenario.simple_shear.is_none() {
        sim.start_shear();
        sim.steps(RUN_STEPS);
        sim.start_measure();
        sim.steps(RUN_STEPS);
    } else {
        sim.steps(2 * RUN_STEPS);
    }
    Ok(())
}

/// Check one input read as `seed` is; with `run`, an accepted scenario small
/// enough ([`RUN_MAX_GRAINS`]) is built and run [`RUN_STEPS`] steps of each
/// phase, its watchdog checking every step. Panics are caught (call [`quiet_panics`] first to keep them
/// quiet); an abort is not.
pub fn check(seed: &Seed, bytes: &[u8], run: bool) -> Outcome {
    let origin = "fuzz.ron";
    CHECKING.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
    let r = std::panic::catch_unwind(|| -> Outcome {
        let text = match crate::scenario::text_of(bytes.to_vec(), origin) {
            Ok(t) => t,
            Err(e) => return judge(&e, "", seed.kind),
        };
        match seed.kind {
            Kind::Scenario => match LoadedScenario::from_str(&text, origin) {
                Err(e) => judge(&e, &text, seed.kind),
                Ok(l) => {
                    let small =
                        crate::scenario::estimate(&l.scenario, &l.derived).grains <= RUN_MAX_GRAINS;
                    if run && small && l.scenario.plugins.is_empty() {
                        match run_sample(&l) {
                            Ok(()) => Outcome::Accepted { ran: true },
                            Err(e) => judge(&e, &text, seed.kind),
                        }
                    } else {
                        Outcome::Accepted { ran: false }
                    }
                }
            },
            Kind::Sweep => {
                let dir = seed.path.parent().unwrap_or(Path::new("."));
                match crate::sweep::from_str(&text, origin, dir, "fuzz") {
                    Err(e) => judge(&e, &text, seed.kind),
                    Ok(_) => Outcome::Accepted { ran: false },
                }
            }
            Kind::Plan => {
                let plan: Result<crate::figure::plan::Plan, _> =
                    crate::scenario::ron_options().from_str(&text);
                match plan {
                    Err(e) => judge(&GrainsError::from_ron(e, origin), &text, seed.kind),
                    Ok(p) => match p.planned(&seed.path, &text, true) {
                        Err(e) => judge(&e, &text, seed.kind),
                        Ok(_) => Outcome::Accepted { ran: false },
                    },
                }
            }
        }
    });
    CHECKING.fetch_sub(1, std::sync::atomic::Ordering::SeqCst);
    match r {
        Ok(o) => o,
        Err(_) => {
            let (loc, msg) = LAST_PANIC
                .lock()
                .ok()
                .and_then(|mut g| g.take())
                .unwrap_or_default();
            Outcome::Failed {
                key: format!("panic at {loc}: {}", generalise(&msg)),
                message: msg,
            }
        }
    }
}

/// The failure key of an outcome, if it is a failure.
pub fn failure_key(o: &Outcome) -> Option<&str> {
    match o {
        Outcome::Failed { key, .. } => Some(key),
        _ => None,
    }
}

/// Reduce `bytes` to a smaller input for which `fails` still holds (delta
/// debugging over lines, then bytes; at most `budget` calls of `fails`).
pub fn shrink(bytes: &[u8], budget: usize, mut fails: impl FnMut(&[u8]) -> bool) -> Vec<u8> {
    let mut cur = bytes.to_vec();
    let mut calls = 0usize;
    // chunks from halves down to single bytes
    let mut chunk = cur.len().div_ceil(2).max(1);
    while chunk >= 1 && calls < budget {
        let mut i = 0;
        let mut removed = false;
        while i < cur.len() && calls < budget {
            let end = (i + chunk).min(cur.len());
            let mut cand = cur[..i].to_vec();
            cand.extend_from_slice(&cur[end..]);
            calls += 1;
            if fails(&cand) {
                cur = cand;
                removed = true;
            } else {
                i += chunk;
            }
        }
        if !removed {
            if chunk == 1 {
                break;
            }
            chunk = chunk.div_ceil(2);
        }
    }
    cur
}

/// Counts of outcomes over a range of inputs, and the failures by key.
#[derive(Debug, Default, Clone)]
pub struct Tally {
    /// Inputs checked.
    pub inputs: u64,
    /// Accepted (valid) inputs.
    pub accepted: u64,
    /// Accepted inputs that were built and run.
    pub ran: u64,
    /// Refused with status 2 (bad input).
    pub refused: u64,
    /// Refused with status 1 (a sweep's or plan's missing file).
    pub refused_io: u64,
    /// Refused without a position although the field is in the text.
    pub unpositioned: u64,
    /// Failures: key → (count, first input index, its bytes, its seed file).
    pub failures: std::collections::BTreeMap<String, (u64, u64, Vec<u8>, usize)>,
}

impl Tally {
    /// Book one outcome of input `index` (its bytes, mutating seed file `which`).
    pub fn book(&mut self, o: &Outcome, index: u64, bytes: &[u8], which: usize) {
        self.inputs += 1;
        match o {
            Outcome::Accepted { ran } => {
                self.accepted += 1;
                self.ran += *ran as u64;
            }
            Outcome::Refused { code: 2 } => self.refused += 1,
            Outcome::Refused { .. } => self.refused_io += 1,
            Outcome::RefusedUnpositioned => self.unpositioned += 1,
            Outcome::Failed { key, .. } => {
                let e =
                    self.failures
                        .entry(key.clone())
                        .or_insert((0, index, bytes.to_vec(), which));
                e.0 += 1;
            }
        }
    }

    /// Failures, all inputs.
    pub fn failed(&self) -> u64 {
        self.failures.values().map(|f| f.0).sum()
    }

    /// One line of counts.
    pub fn summary(&self) -> String {
        format!(
            "inputs {} | accepted {} (ran {}) | refused {} (status 2) + {} (status 1, a missing file) | refused without position {} | failures {} ({} distinct)",
            self.inputs,
            self.accepted,
            self.ran,
            self.refused,
            self.refused_io,
            self.unpositioned,
            self.failed(),
            self.failures.len()
        )
    }
}

/// Whether input `index` of a campaign is one of the sampled runs (one in `every`).
pub fn sampled(seed: u64, index: u64, every: u64) -> bool {
    every > 0 && (index ^ seed.rotate_left(17)).is_multiple_of(every)
}
