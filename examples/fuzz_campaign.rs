//! A long fuzzing campaign over grains' input files (see `grains::fuzz` and
//! docs/reliability.md). `scripts/fuzz_campaign.sh` runs it chunk by chunk.
//!
//! ```text
//! fuzz_campaign --root DIR --seed S --start A --count N --out DIR
//!               [--run-every K] [--mem-mib M] [--hang-secs T]
//! ```
//!
//! Inputs `A..A+N` of seed `S` are checked in a child process (this
//! program with `--child`) under a memory limit of `M` MiB (`ulimit -v`),
//! so that an allocation failure or a stack overflow, which abort, kill
//! the child and not the campaign: the input the child was checking is
//! booked as a failure and the child restarted after it. A child silent
//! for `T` seconds is killed and its input booked as a hang. Every
//! distinct failure (keyed by panic location and message, or by how the
//! child died) is shrunk, in children too, and written to
//! `OUT/failures/KEYHASH.ron` (the reproducer) with `KEYHASH.txt` (key,
//! seed, index, seed file). The counts go to `OUT/chunk-S-A.txt`.

use grains::fuzz::{self, Outcome, Tally};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

struct Args {
    root: PathBuf,
    seed: u64,
    start: u64,
    count: u64,
    out: PathBuf,
    run_every: u64,
    mem_mib: u64,
    hang_secs: u64,
    child: bool,
    check_file: Option<(PathBuf, usize)>,
    dump: Option<u64>,
}

fn args() -> Args {
    let mut a = Args {
        root: PathBuf::from("."),
        seed: 1,
        start: 0,
        count: 10_000,
        out: PathBuf::from("fuzz-out"),
        run_every: 20,
        mem_mib: 4096,
        hang_secs: 600,
        child: false,
        check_file: None,
        dump: None,
    };
    let v: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    let num = |s: &str| -> u64 {
        s.parse().unwrap_or_else(|_| {
            eprintln!("fuzz_campaign: `{s}` is not a count");
            std::process::exit(2)
        })
    };
    while i < v.len() {
        let val = v.get(i + 1).cloned().unwrap_or_default();
        match v[i].as_str() {
            "--root" => a.root = PathBuf::from(&val),
            "--seed" => a.seed = num(&val),
            "--start" => a.start = num(&val),
            "--count" => a.count = num(&val),
            "--out" => a.out = PathBuf::from(&val),
            "--run-every" => a.run_every = num(&val),
            "--mem-mib" => a.mem_mib = num(&val),
            "--hang-secs" => a.hang_secs = num(&val),
            "--dump" => a.dump = Some(num(&val)),
            "--child" => {
                a.child = true;
                i += 1;
                continue;
            }
            "--check-file" => {
                let which = v.get(i + 2).map_or(0, |s| num(s) as usize);
                a.check_file = Some((PathBuf::from(&val), which));
                i += 3;
                continue;
            }
            other => {
                eprintln!("fuzz_campaign: unknown argument `{other}`");
                std::process::exit(2)
            }
        }
        i += 2;
    }
    a
}

fn code(o: &Outcome) -> String {
    match o {
        Outcome::Accepted { ran } => format!("A{}", *ran as u8),
        Outcome::Refused { code } => format!("R{code}"),
        Outcome::RefusedUnpositioned => "U".into(),
        Outcome::Failed { key, .. } => format!("F {key}"),
    }
}

fn decode(s: &str) -> Outcome {
    match s {
        "A1" => Outcome::Accepted { ran: true },
        "A0" => Outcome::Accepted { ran: false },
        "U" => Outcome::RefusedUnpositioned,
        _ if s.starts_with('R') => Outcome::Refused {
            code: s[1..].parse().unwrap_or(0),
        },
        _ => Outcome::Failed {
            key: s.trim_start_matches("F ").to_string(),
            message: String::new(),
        },
    }
}

/// The child: check inputs (or one file) and print `B i` before and `O i
/// OUTCOME` after each.
fn child(a: &Args) {
    let corpus = fuzz::corpus(&a.root);
    fuzz::quiet_panics();
    let out = std::io::stdout();
    let mut out = out.lock();
    if let Some((path, which)) = &a.check_file {
        let bytes = std::fs::read(path).unwrap_or_default();
        let o = fuzz::check(&corpus[*which], &bytes, true);
        let _ = writeln!(out, "O 0 {}", code(&o));
        return;
    }
    for i in a.start..a.start + a.count {
        let (which, bytes) = fuzz::input(&corpus, a.seed, i);
        let _ = writeln!(out, "B {i}");
        let _ = out.flush();
        let run = fuzz::sampled(a.seed, i, a.run_every);
        let o = fuzz::check(&corpus[which], &bytes, run);
        let _ = writeln!(out, "O {i} {}", code(&o));
    }
}

fn spawn(a: &Args, extra: &[String]) -> Child {
    let exe = std::env::current_exe().expect("own path");
    let mut cmd = format!(
        "ulimit -v {} 2>/dev/null; exec \"$0\" --child --root \"$1\"",
        a.mem_mib * 1024
    );
    for (k, _) in extra.iter().enumerate() {
        cmd.push_str(&format!(" \"${}\"", k + 2));
    }
    Command::new("sh")
        .arg("-c")
        .arg(cmd)
        .arg(exe)
        .arg(&a.root)
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the child starts")
}

/// Lines of the child's stdout, with a timeout; `None` at its end or a hang.
fn lines(child: &mut Child) -> mpsc::Receiver<String> {
    let (tx, rx) = mpsc::channel();
    let so = child.stdout.take().expect("piped");
    std::thread::spawn(move || {
        for l in BufReader::new(so).lines().map_while(Result::ok) {
            if tx.send(l).is_err() {
                break;
            }
        }
    });
    rx
}

/// How a child that stopped early died.
fn death(child: &mut Child, hung: bool) -> String {
    if hung {
        let _ = child.kill();
        let _ = child.wait();
        return "hang (no answer in time)".into();
    }
    let status = child.wait().ok();
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = std::io::Read::read_to_string(&mut e, &mut err);
    }
    let last = err
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("")
        .to_string();
    // "memory allocation of N bytes failed" → one key for every N
    let last: String = if last.starts_with("memory allocation of") {
        "memory allocation failed".into()
    } else {
        last.chars().take(160).collect()
    };
    use std::os::unix::process::ExitStatusExt;
    match status {
        Some(s) if s.signal().is_some() => {
            format!("abort: signal {} ({last})", s.signal().unwrap_or(0))
        }
        Some(s) => format!("abort: exit {:?} ({last})", s.code()),
        None => format!("abort: ({last})"),
    }
}

/// Check one file in a child: its outcome, or how the child died.
fn check_in_child(a: &Args, path: &Path, which: usize) -> Outcome {
    let mut c = spawn(
        a,
        &[
            "--check-file".into(),
            path.display().to_string(),
            which.to_string(),
        ],
    );
    let rx = lines(&mut c);
    match rx.recv_timeout(Duration::from_secs(a.hang_secs)) {
        Ok(l) => {
            let _ = c.wait();
            decode(l.splitn(3, ' ').nth(2).unwrap_or(""))
        }
        Err(e) => Outcome::Failed {
            key: death(&mut c, matches!(e, mpsc::RecvTimeoutError::Timeout)),
            message: String::new(),
        },
    }
}

/// Most refusals without a position kept per chunk.
const KEEP_UNPOSITIONED: usize = 50;

/// Keep input `i`, refused without a position, as
/// `OUT/unpositioned/SEED-I.ron` (with its seed file in `SEED-I.txt`), so
/// that `grains check` shows the message; at most [`KEEP_UNPOSITIONED`]
/// per chunk.
fn keep_unpositioned(a: &Args, corpus: &[fuzz::Seed], i: u64, kept: &mut usize) {
    if *kept >= KEEP_UNPOSITIONED {
        return;
    }
    *kept += 1;
    let dir = a.out.join("unpositioned");
    let (which, bytes) = fuzz::input(corpus, a.seed, i);
    let name = format!("{}-{i}", a.seed);
    let ok = std::fs::create_dir_all(&dir).is_ok()
        && std::fs::write(dir.join(format!("{name}.ron")), &bytes).is_ok()
        && std::fs::write(
            dir.join(format!("{name}.txt")),
            format!(
                "seed: {}\nindex: {i}\nseed file: {}\n",
                a.seed,
                corpus[which].path.display()
            ),
        )
        .is_ok();
    if !ok {
        eprintln!("fuzz_campaign: cannot keep input {i} in {}", dir.display());
    }
}

fn parent(a: &Args) {
    let corpus = fuzz::corpus(&a.root);
    assert!(
        !corpus.is_empty(),
        "no seed files under {}",
        a.root.display()
    );
    let mut tally = Tally::default();
    let end = a.start + a.count;
    let mut next = a.start;
    let started = std::time::Instant::now();
    let mut empty = 0;
    let mut kept = 0;
    while next < end {
        let mut c = spawn(
            a,
            &[
                "--seed".into(),
                a.seed.to_string(),
                "--start".into(),
                next.to_string(),
                "--count".into(),
                (end - next).to_string(),
                "--run-every".into(),
                a.run_every.to_string(),
            ],
        );
        let rx = lines(&mut c);
        let mut current = None;
        let from = next;
        loop {
            match rx.recv_timeout(Duration::from_secs(a.hang_secs)) {
                Ok(l) => {
                    let mut it = l.splitn(3, ' ');
                    let tag = it.next().unwrap_or("");
                    let i: u64 = it.next().and_then(|s| s.parse().ok()).unwrap_or(0);
                    if tag == "B" {
                        current = Some(i);
                    } else if tag == "O" {
                        let o = decode(it.next().unwrap_or(""));
                        if fuzz::failure_key(&o).is_some() {
                            let (which, bytes) = fuzz::input(&corpus, a.seed, i);
                            tally.book(&o, i, &bytes, which);
                        } else if o == Outcome::RefusedUnpositioned {
                            keep_unpositioned(a, &corpus, i, &mut kept);
                            tally.book(&o, i, &[], 0);
                        } else {
                            tally.book(&o, i, &[], 0);
                        }
                        current = None;
                        next = i + 1;
                    }
                }
                Err(e) => {
                    let hung = matches!(e, mpsc::RecvTimeoutError::Timeout);
                    if let Some(i) = current {
                        let key = death(&mut c, hung);
                        let (which, bytes) = fuzz::input(&corpus, a.seed, i);
                        tally.book(
                            &Outcome::Failed {
                                key,
                                message: String::new(),
                            },
                            i,
                            &bytes,
                            which,
                        );
                        next = i + 1;
                    } else {
                        let _ = c.kill();
                        let _ = c.wait();
                        if next < end && next == from {
                            // a child that answered nothing (a slow start on a loaded
                            // machine): retry a few times, then give up
                            empty += 1;
                            if empty >= 3 {
                                eprintln!(
                                    "fuzz_campaign: three children checked nothing; giving up at {next}"
                                );
                                std::process::exit(1);
                            }
                        }
                    }
                    break;
                }
            }
        }
    }
    let secs = started.elapsed().as_secs_f64();
    std::fs::create_dir_all(a.out.join("failures")).expect("the output folder");
    let mut report = format!(
        "seed {} inputs {}..{} in {secs:.1} s ({:.0} inputs/s)\n{}\n",
        a.seed,
        a.start,
        end,
        a.count as f64 / secs,
        tally.summary()
    );
    let tmp = a.out.join(format!("shrink-{}-{}.ron", a.seed, a.start));
    for (key, (n, index, bytes, which)) in &tally.failures {
        let hash = key.bytes().fold(0xcbf29ce484222325u64, |h, b| {
            (h ^ b as u64).wrapping_mul(0x100000001b3)
        });
        let small = fuzz::shrink(bytes, 400, |cand| {
            std::fs::write(&tmp, cand).expect("the shrink file");
            fuzz::failure_key(&check_in_child(a, &tmp, *which)) == Some(key.as_str())
        });
        let name = format!("{hash:016x}");
        std::fs::write(a.out.join("failures").join(format!("{name}.ron")), &small)
            .expect("the reproducer");
        std::fs::write(
            a.out.join("failures").join(format!("{name}.txt")),
            format!(
                "key: {key}\ncount: {n}\nseed: {}\nindex: {index}\nseed file: {}\nbytes: {} (shrunk from {})\n",
                a.seed,
                corpus[*which].path.display(),
                small.len(),
                bytes.len()
            ),
        )
        .expect("the failure note");
        report.push_str(&format!("FAILURE {name} x{n}: {key}\n"));
    }
    let _ = std::fs::remove_file(&tmp);
    std::fs::write(
        a.out.join(format!("chunk-{}-{}.txt", a.seed, a.start)),
        &report,
    )
    .expect("the chunk report");
    print!("{report}");
}

fn main() {
    let a = args();
    if let Some(i) = a.dump {
        // the bytes of input i of the seed, and its seed file on stderr
        let corpus = fuzz::corpus(&a.root);
        let (which, bytes) = fuzz::input(&corpus, a.seed, i);
        eprintln!("seed file: {}", corpus[which].path.display());
        let _ = std::io::stdout().write_all(&bytes);
        return;
    }
    if a.child {
        child(&a);
    } else {
        parent(&a);
    }
}
