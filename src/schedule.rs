//! The ordered system sets of one time step.

use bevy_ecs::prelude::*;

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
