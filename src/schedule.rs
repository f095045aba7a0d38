//! The ordered system sets of one time step.

use bevy_ecs::prelude::*;
use std::time::Instant;

/// The stages of a step, run in this order once per step.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StepSet {
    /// Open the velocity-Verlet step: half kick, drift, move walls.
    Drift,
    /// Neighbour-list maintenance.
    Broad,
    /// Contact forces.
    Contacts,
    /// Body forces of the forcing zones.
    BodyForces,
    /// Wall force sums and the pressure servo.
    WallControl,
    /// Close the step: second half kick, advance the clock.
    Kick,
    /// Observables (see synchronised positions and velocities).
    Observe,
}

/// The place of one system within its [`StepSet`]: the `k`-th system a
/// scenario's plugins added to that set. Each slot runs after the previous
/// one, so the order within a set is the order of `add_system` calls and
/// does not change when other systems (an observable) are added elsewhere.
#[derive(SystemSet, Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Slot(pub StepSet, pub u32);

impl StepSet {
    /// All sets, in execution order.
    pub const ALL: [StepSet; 7] = [
        StepSet::Drift,
        StepSet::Broad,
        StepSet::Contacts,
        StepSet::BodyForces,
        StepSet::WallControl,
        StepSet::Kick,
        StepSet::Observe,
    ];
}

/// A schedule with the sets chained in order, on the single-threaded executor
/// (the multi-threaded one costs more per run than a whole small step;
/// parallelism lives inside the heavy systems, on rayon's pool).
pub fn step_schedule() -> Schedule {
    let mut s = Schedule::default();
    s.set_executor(bevy_ecs::schedule::SingleThreadedExecutor::new());
    s.configure_sets(
        (
            StepSet::Drift,
            StepSet::Broad,
            StepSet::Contacts,
            StepSet::BodyForces,
            StepSet::WallControl,
            StepSet::Kick,
            StepSet::Observe,
        )
            .chain(),
    );
    s
}

/// Accumulated wall time per step set, written by the profiler's timestamp
/// systems (see [`add_set_timers`]).
#[derive(Resource, Debug, Clone, Default)]
pub struct SetTimes {
    /// Nanoseconds spent in each set (index as in [`StepSet::ALL`]), from the
    /// timestamp before the set to the one before the next set.
    pub nanos: [u64; 7],
    /// Completed profiled steps.
    pub steps: u64,
    last: Option<Instant>,
}

impl SetTimes {
    /// Forget everything measured so far.
    pub fn reset(&mut self) {
        *self = SetTimes::default();
    }

    /// Seconds per set.
    pub fn seconds(&self) -> [f64; 7] {
        self.nanos.map(|n| n as f64 * 1e-9)
    }
}

/// The timestamp system placed before set `K` (K = 7: after the last set).
fn set_timer<const K: usize>(mut t: ResMut<SetTimes>) {
    let now = Instant::now();
    if K > 0
        && let Some(last) = t.last
    {
        t.nanos[K - 1] += (now - last).as_nanos() as u64;
    }
    if K == 7 {
        t.steps += 1;
        t.last = None;
    } else {
        t.last = Some(now);
    }
}

/// Add the profiler to a step schedule: a [`SetTimes`] resource and eight
/// timestamp systems, one before each set (after the previous one) and one
/// after the last. Called by `Simulation::enable_profiler`.
pub fn add_set_timers(world: &mut World, schedule: &mut Schedule) {
    world.insert_resource(SetTimes::default());
    let s = StepSet::ALL;
    schedule.add_systems(set_timer::<0>.before(s[0]));
    schedule.add_systems(set_timer::<1>.after(s[0]).before(s[1]));
    schedule.add_systems(set_timer::<2>.after(s[1]).before(s[2]));
    schedule.add_systems(set_timer::<3>.after(s[2]).before(s[3]));
    schedule.add_systems(set_timer::<4>.after(s[3]).before(s[4]));
    schedule.add_systems(set_timer::<5>.after(s[4]).before(s[5]));
    schedule.add_systems(set_timer::<6>.after(s[5]).before(s[6]));
    schedule.add_systems(set_timer::<7>.after(s[6]));
}
