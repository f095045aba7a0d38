//! The signals that stop a run cleanly (SIGINT, SIGTERM, SIGHUP), and which
//! one arrived, so that the exit status can say it (128 + the signal number,
//! the shell's convention: 130 for Ctrl-C, 143 for SIGTERM); and SIGUSR1,
//! which asks a running `grains run` to draw its pictures now.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// The stop flag a run polls at each chunk, and the signal that set it.
pub struct StopSignals {
    /// Set by any of the handled signals.
    pub stop: Arc<AtomicBool>,
    caught: Arc<AtomicUsize>,
}

impl StopSignals {
    /// Install the handlers (a handler that cannot be installed leaves that
    /// signal's default action in place).
    pub fn install() -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let caught = Arc::new(AtomicUsize::new(0));
        for sig in [
            signal_hook::consts::SIGINT,
            signal_hook::consts::SIGTERM,
            signal_hook::consts::SIGHUP,
        ] {
            let _ = signal_hook::flag::register_usize(sig, caught.clone(), sig as usize);
            let _ = signal_hook::flag::register(sig, stop.clone());
        }
        Self { stop, caught }
    }

    /// The signal that stopped the run, if one did.
    pub fn caught(&self) -> Option<i32> {
        match self.caught.load(Ordering::Relaxed) {
            0 => None,
            s => Some(s as i32),
        }
    }
}

/// Set `flag` on `SIGUSR1` (the run loop then draws the pictures and clears
/// it, see [`crate::sim::Simulation::draw_request`]); a handler that cannot
/// be installed leaves the signal's default action in place.
pub fn on_draw_request(flag: Arc<AtomicBool>) {
    let _ = signal_hook::flag::register(signal_hook::consts::SIGUSR1, flag);
}

/// The signal's name, for messages.
pub fn name(sig: i32) -> &'static str {
    match sig {
        signal_hook::consts::SIGINT => "SIGINT",
        signal_hook::consts::SIGTERM => "SIGTERM",
        signal_hook::consts::SIGHUP => "SIGHUP",
        _ => "a signal",
    }
}
