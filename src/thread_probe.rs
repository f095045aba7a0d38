//! The automatic thread count, chosen by measurement on the run's own steps.
//!
//! With `--threads 0` (the default) and more than one core, a simulation
//! holds two pools, one of a single thread and one of every core, and runs
//! its first steps on them in turn, [`PROBE_CHUNK_STEPS`] steps at a time,
//! [`PROBE_CHUNKS`] chunks each. The pool that took less time in total
//! runs the next [`REPROBE_STEPS`] steps, then the probe runs again (the
//! cell's state and the machine's load change over a run: a loose start is
//! not a dense flow, and a busy core is not a free one). The all-core pool
//! must be faster by [`PROBE_MARGIN`] to win, since a second thread that
//! gains nothing only takes a core from other work. A run is bit-identical
//! for any thread count, so the probe changes the wall time, never the
//! result.

use serde::Serialize;

/// Steps in each timed chunk (about 20 ms for 2000 grains on one core: long
/// against a pool hand-off and a timer read, short against the run).
pub const PROBE_CHUNK_STEPS: u64 = 200;
/// Timed chunks per pool; the pools alternate, so a change of the machine's
/// load during the probe falls on both.
pub const PROBE_CHUNKS: u32 = 4;
/// Steps between the end of one probe and the start of the next (≈ 10 s of
/// a 2000-grain cell; the probe's own cost is then below 1 %).
pub const REPROBE_STEPS: u64 = 50_000;
/// The all-core pool keeps the run only if its time per step is below this
/// fraction of the single thread's.
pub const PROBE_MARGIN: f64 = 0.95;

/// What the probe measured and chose (in `meta.json` as `thread_probe`).
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct ThreadChoice {
    /// Threads of the all-core pool.
    pub cores: usize,
    /// Wall nanoseconds per step on one thread over the probe.
    pub ns_per_step_one: f64,
    /// Wall nanoseconds per step on all cores over the probe.
    pub ns_per_step_all: f64,
    /// The thread count the run continued with.
    pub threads: usize,
}

/// The probe: the pool the run is not using, the time each pool took in the
/// current probe, and the steps until the next one.
pub struct ThreadProbe {
    /// The pool the run is not using now.
    pub spare: rayon::ThreadPool,
    /// Whether [`Self::spare`] is the one-thread pool.
    pub spare_is_single: bool,
    cores: usize,
    nanos: [f64; 2],
    steps: [u64; 2],
    chunks: [u32; 2],
    /// 0: the single thread runs the current chunk, 1: all cores.
    turn: usize,
    in_chunk: u64,
    /// Steps until the next probe starts (0: probing).
    countdown: u64,
    /// Probes completed.
    pub probes: u32,
    /// Steps run on one thread and on all cores (probes included).
    pub steps_on: [u64; 2],
}

/// Where the next steps run: the active pool untimed, or one pool timed.
pub enum Slot {
    /// The active pool, not timed, for at most this many steps.
    Untimed(u64),
    /// Pool `turn` (0 single, 1 all cores), timed, for at most this many
    /// steps; `spare` says whether that is the spare pool.
    Timed {
        turn: usize,
        steps: u64,
        spare: bool,
    },
}

impl ThreadProbe {
    /// A probe of the all-core pool (`cores` threads, the simulation's
    /// active pool at first) against a new one-thread pool.
    pub fn new(cores: usize) -> Result<Self, rayon::ThreadPoolBuildError> {
        Ok(Self {
            spare: rayon::ThreadPoolBuilder::new().num_threads(1).build()?,
            spare_is_single: true,
            cores,
            nanos: [0.0; 2],
            steps: [0; 2],
            chunks: [0; 2],
            turn: 0,
            in_chunk: 0,
            countdown: 0,
            probes: 0,
            steps_on: [0; 2],
        })
    }

    /// Where the next of the `left` steps run, and at most how many.
    pub fn next(&self, left: u64) -> Slot {
        if self.countdown > 0 {
            return Slot::Untimed(left.min(self.countdown));
        }
        Slot::Timed {
            turn: self.turn,
            steps: left.min(PROBE_CHUNK_STEPS - self.in_chunk),
            spare: (self.turn == 0) == self.spare_is_single,
        }
    }

    /// Book `steps` untimed steps on the active pool.
    pub fn book_untimed(&mut self, steps: u64) {
        self.countdown -= steps.min(self.countdown);
        self.steps_on[usize::from(self.spare_is_single)] += steps;
    }

    /// Book `steps` steps that took `nanos` wall nanoseconds on pool `turn`;
    /// returns the choice once both pools have run their chunks (the caller
    /// then makes the chosen pool the active one, see [`Self::swap_to`]).
    pub fn book(&mut self, turn: usize, steps: u64, nanos: f64) -> Option<ThreadChoice> {
        self.nanos[turn] += nanos;
        self.steps[turn] += steps;
        self.steps_on[turn] += steps;
        self.in_chunk += steps;
        if self.in_chunk >= PROBE_CHUNK_STEPS {
            self.in_chunk = 0;
            self.chunks[turn] += 1;
            self.turn = 1 - turn;
        }
        if self.chunks[0] < PROBE_CHUNKS || self.chunks[1] < PROBE_CHUNKS {
            return None;
        }
        let one = self.nanos[0] / self.steps[0] as f64;
        let all = self.nanos[1] / self.steps[1] as f64;
        self.nanos = [0.0; 2];
        self.steps = [0; 2];
        self.chunks = [0; 2];
        self.countdown = REPROBE_STEPS;
        self.probes += 1;
        Some(ThreadChoice {
            cores: self.cores,
            ns_per_step_one: one,
            ns_per_step_all: all,
            threads: if all < PROBE_MARGIN * one {
                self.cores
            } else {
                1
            },
        })
    }

    /// Make the pool of `threads` threads the active one: swap it with
    /// `active` if it is the spare.
    pub fn swap_to(&mut self, active: &mut rayon::ThreadPool, threads: usize) {
        if (threads == 1) == self.spare_is_single {
            std::mem::swap(active, &mut self.spare);
            self.spare_is_single = !self.spare_is_single;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Run the probe on synthetic timings: `ns[turn]` per step.
    fn probe_with(ns: [f64; 2]) -> (ThreadProbe, ThreadChoice, u64) {
        let mut p = ThreadProbe::new(2).unwrap();
        let mut steps = 0;
        loop {
            let Slot::Timed { turn, steps: k, .. } = p.next(1000) else {
                panic!("untimed before the choice");
            };
            steps += k;
            if let Some(c) = p.book(turn, k, ns[turn] * k as f64) {
                return (p, c, steps);
            }
        }
    }

    #[test]
    fn the_faster_pool_wins_beyond_the_margin() {
        // all cores 10 % faster: they keep the run
        let (_, c, steps) = probe_with([100.0, 90.0]);
        assert_eq!(c.threads, 2);
        assert_eq!(steps, 2 * PROBE_CHUNKS as u64 * PROBE_CHUNK_STEPS);
        assert!(
            (c.ns_per_step_one - 100.0).abs() < 1e-9 && (c.ns_per_step_all - 90.0).abs() < 1e-9
        );
        // 3 % faster is within the margin: one thread leaves the core free
        assert_eq!(probe_with([100.0, 97.0]).1.threads, 1);
        // slower all-core pool
        assert_eq!(probe_with([100.0, 130.0]).1.threads, 1);
    }

    #[test]
    fn after_a_choice_the_run_goes_untimed_then_probes_again() {
        let (mut p, c, _) = probe_with([100.0, 90.0]);
        let mut active = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        p.swap_to(&mut active, c.threads);
        // all cores chosen, already active: the spare is still the single thread
        assert!(p.spare_is_single);
        assert_eq!(active.current_num_threads(), 2);
        let mut left = REPROBE_STEPS;
        while left > 0 {
            let Slot::Untimed(k) = p.next(left) else {
                panic!("timed inside the pause");
            };
            p.book_untimed(k);
            left -= k;
        }
        assert!(matches!(p.next(10), Slot::Timed { turn: 0, .. }));
        // choosing one thread swaps the pools
        p.swap_to(&mut active, 1);
        assert!(!p.spare_is_single);
        assert_eq!(active.current_num_threads(), 1);
        assert_eq!(p.spare.current_num_threads(), 2);
        assert_eq!(p.probes, 1);
    }
}
