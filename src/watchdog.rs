//! The watchdog: a run either stays physical or stops with a reason. Every
//! `every` steps it checks for non-finite positions and velocities, for an
//! overlap above `max_overlap` (in units of the pair's mean diameter), and,
//! when the energy budget is measured, for a closure error above
//! `max_energy_closure`. A tripped watchdog stops the run (exit status 3),
//! keeping every output written so far.

use crate::broad_phase::NeighborList;
use crate::clock::{Clock, Phase};
use crate::error::GrainsError;
use crate::observe::energy::EnergyBudget;
use crate::plugin::{SimBuilder, SimPlugin};
use crate::schedule::StepSet;
use crate::store::GrainStore;
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};

/// Why a run was stopped.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Diagnostic {
    /// Step at which the limit was found crossed.
    pub step: u64,
    /// Which limit: `non_finite`, `overlap` or `energy_closure`.
    pub limit: String,
    /// Stable id of the grain concerned (the first of the pair for an overlap).
    pub grain: Option<u32>,
    /// The value found.
    pub value: f64,
    /// The limit it crossed.
    pub threshold: f64,
    /// A sentence for people.
    pub message: String,
}

/// Limits and state of the watchdog.
#[derive(Resource, Debug, Clone, Serialize, Deserialize)]
pub struct Watchdog {
    /// Check interval in steps.
    pub every: u64,
    /// Largest overlap / mean pair diameter.
    pub max_overlap: f64,
    /// Largest energy closure error since shearing started.
    pub max_energy_closure: f64,
    /// Set when a limit is crossed; the run loop stops.
    pub tripped: Option<Diagnostic>,
}

/// Check the limits (set `Observe`).
pub fn watchdog_system(
    mut wd: ResMut<Watchdog>,
    store: Res<GrainStore>,
    list: Res<NeighborList>,
    clock: Res<Clock>,
    energy: Option<Res<EnergyBudget>>,
) {
    if wd.tripped.is_some() || clock.step % wd.every != 0 {
        return;
    }
    for k in 0..store.len() {
        let ok = store.pos[k].is_finite()
            && store.vel[k].is_finite()
            && store.omega[k].is_finite()
            && store.force[k].is_finite();
        if !ok {
            wd.tripped = Some(Diagnostic {
                step: clock.step,
                limit: "non_finite".into(),
                grain: Some(store.id[k]),
                value: f64::NAN,
                threshold: 0.0,
                message: format!(
                    "grain {} has a non-finite state at step {} (pos {:?}, vel {:?})",
                    store.id[k], clock.step, store.pos[k], store.vel[k]
                ),
            });
            return;
        }
    }
    let mut worst = (0.0, 0usize);
    for (k, (p, &state)) in list.pairs.iter().zip(&list.state).enumerate() {
        if state != crate::broad_phase::OPEN {
            let d = store.radius[p.i as usize] + store.radius[p.j as usize];
            let rel = list.geometry(&store, k).1 / d;
            if rel > worst.0 {
                worst = (rel, k);
            }
        }
    }
    if worst.0 > wd.max_overlap {
        let p = list.pairs[worst.1];
        wd.tripped = Some(Diagnostic {
            step: clock.step,
            limit: "overlap".into(),
            grain: Some(store.id[p.i as usize]),
            value: worst.0,
            threshold: wd.max_overlap,
            message: format!(
                "grains {} and {} overlap by {:.4} of their mean diameter at step {} (limit {}): the contacts are too soft or the time step too large for this load",
                store.id[p.i as usize], store.id[p.j as usize], worst.0, clock.step, wd.max_overlap
            ),
        });
        return;
    }
    if let Some(e) = energy {
        if clock.phase != Phase::Prepare {
            if let Some(a) = e.at_shear_start {
                // judge the closure only once the window holds some work
                if clock.step >= a.step + 20 * wd.every {
                    let c = e.closure_since_shear();
                    if c > wd.max_energy_closure {
                        wd.tripped = Some(Diagnostic {
                            step: clock.step,
                            limit: "energy_closure".into(),
                            grain: None,
                            value: c,
                            threshold: wd.max_energy_closure,
                            message: format!(
                                "the energy budget no longer closes: error {c:.3e} since shearing began (limit {}) at step {}",
                                wd.max_energy_closure, clock.step
                            ),
                        });
                    }
                }
            }
        }
    }
}

/// The watchdog plugin (always scheduled: it is what keeps a run honest).
pub struct WatchdogPlugin;

impl SimPlugin for WatchdogPlugin {
    fn name(&self) -> String {
        "watchdog".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        let w = &b.scenario.watchdog;
        b.insert_resource(Watchdog {
            every: w.every,
            max_overlap: w.max_overlap,
            max_energy_closure: w.max_energy_closure,
            tripped: None,
        });
        b.persist::<Watchdog>("watchdog")?;
        b.add_system(StepSet::Observe, watchdog_system);
        Ok(())
    }
}
