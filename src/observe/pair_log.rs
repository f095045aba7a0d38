//! Pair forces from outside the contact law (cohesion, any plugin force
//! between two grains), recorded on the steps a stress observable samples.
//!
//! The contact stress of [`Rheology`](super::Rheology) sums each contact's
//! force along its branch vector from the contact kernel's outputs; a force
//! a plugin adds to grain i and, opposite, to grain j (a cohesive bond, a
//! capillary bridge) is a pair force too and belongs in the same sum — left
//! out, it would read as a body force on each grain and the stress would be
//! the contacts' alone. A plugin that adds such forces calls
//! [`PairForceLog::begin`] once per step and, when it returns true, pushes
//! each pair's force with [`PairForceLog::push`]. Recording happens only on
//! the steps an observable will sample (the periods it asked for with
//! [`PairForceLog::request_every`], during the measurement), so a scene
//! without a stress observable records nothing.

use crate::clock::{Clock, Phase};
use bevy_ecs::prelude::*;
use glam::DVec2;

/// The extra pair forces of the step being sampled; always present in a
/// simulation (empty unless a plugin records).
#[derive(Resource, Debug, Default)]
pub struct PairForceLog {
    periods: Vec<u64>,
    /// The step (as the observers will see it) the pairs belong to.
    step: Option<u64>,
    /// (i, j, force on i); j receives the opposite force.
    pairs: Vec<(u32, u32, DVec2)>,
}

impl PairForceLog {
    /// Ask for the pair forces of every step the observers see as a
    /// multiple of `every` during the measurement (called at build).
    pub fn request_every(&mut self, every: u64) {
        if every > 0 && !self.periods.contains(&every) {
            self.periods.push(every);
        }
    }

    /// Called by a force plugin before it adds this step's forces: whether
    /// to push them. Forces are computed before the closing kick advances
    /// the clock, so the step an observer samples is `clock.step + 1`; two
    /// plugins recording in one step add to the same list.
    pub fn begin(&mut self, clock: &Clock) -> bool {
        let seen = clock.step + 1;
        let rec =
            clock.phase == Phase::Measure && self.periods.iter().any(|&p| seen.is_multiple_of(p));
        if rec && self.step != Some(seen) {
            self.pairs.clear();
            self.step = Some(seen);
        }
        rec
    }

    /// Record the force `f` on grain `i` (grain `j` receives `−f`).
    #[inline]
    pub fn push(&mut self, i: u32, j: u32, f: DVec2) {
        self.pairs.push((i, j, f));
    }

    /// The pairs recorded for the step an observer sees as `step` (empty
    /// when nothing was recorded for it).
    pub fn for_step(&self, step: u64) -> &[(u32, u32, DVec2)] {
        if self.step == Some(step) {
            &self.pairs
        } else {
            &[]
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Records only in the measurement, only for the steps an observer
    /// will see as multiples of a requested period (one step after the
    /// forces, past the kick), keeps the pairs of two plugins in one step,
    /// and hands out nothing for another step.
    #[test]
    fn records_only_the_sampled_steps() {
        let mut log = PairForceLog::default();
        let mut clock = Clock::new(1e-3);
        clock.phase = Phase::Measure;
        clock.step = 19;
        assert!(!log.begin(&clock), "nothing requested: nothing recorded");
        log.request_every(20);
        log.request_every(20);
        log.request_every(0);
        assert_eq!(log.periods, [20]);
        clock.step = 18;
        assert!(!log.begin(&clock));
        clock.step = 19;
        assert!(log.begin(&clock));
        log.push(1, 2, DVec2::X);
        assert!(log.begin(&clock), "a second plugin, same step");
        log.push(3, 4, DVec2::Y);
        assert_eq!(log.for_step(20).len(), 2);
        assert!(log.for_step(19).is_empty() && log.for_step(40).is_empty());
        clock.step = 39;
        assert!(log.begin(&clock));
        assert!(log.for_step(40).is_empty(), "a new step starts empty");
        clock.phase = Phase::Warmup;
        clock.step = 59;
        assert!(!log.begin(&clock), "not outside the measurement");
    }
}
