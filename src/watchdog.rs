//! The watchdog: a run either stays physical or stops with a reason. Every
//! `every` steps it checks for non-finite positions and velocities, for an
//! overlap above `max_overlap` (in units of the pair's mean diameter), and,
//! when the energy budget is measured, for a closure error above
//! `max_energy_closure`, and for a state outside the physical bounds of
//! [`Bounds`] (a kinetic energy, a gap or a strain no cell could reach). A
//! tripped watchdog stops the run (exit status 3), keeping every output
//! written so far.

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
    /// Which limit: `non_finite`, `overlap`, `energy_closure`, or a physical
    /// bound of [`Bounds`]: `density`, `gap`, `kinetic_energy`.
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

/// How far beyond its energy scale a cell's kinetic energy may go before
/// the state counts as unphysical (see [`Bounds`]).
pub const KINETIC_MARGIN: f64 = 1.0e6;
/// How far beyond its loose start (or the gap at φ = 1) the gap may grow.
pub const GAP_MARGIN: f64 = 100.0;

/// The physical bounds of a run's state, from its scenario (not kept in
/// checkpoints: they are recomputed from it).
///
/// The argument. Energy enters a cell only through the walls, the body
/// forces and, with `cell.allow_overlaps`, the elastic energy of the
/// start; the contacts only dissipate it. A grain dragged at the wall
/// speed V has a kinetic energy m̄V²/2; the pressure force P·d on a grain,
/// acting over a grain diameter, gives it at most P·d² ≈ m̄ P/ρ (4/π); a
/// body force of acceleration f̂ over the cell's height H gives m̄ f̂ H; an
/// overlapping start stores at most k_n d_max² per grain (three contacts
/// of overlap d_max/√3 at most). So the mean kinetic energy per mobile
/// grain is bounded by E* = m̄ (V² + 2 P/ρ + f̂ H) (+ k_n d_max² while
/// preparing an overlapping start), with V = γ̇ H for simple shear, and a
/// state above [`KINETIC_MARGIN`] · E* is no flow any cell could reach.
/// The gap (the walls' distance, or the box height) holds the grains'
/// area A over the width W: below A / (2W) the packing fraction would
/// exceed 2, however the grains overlap (the density runs of issue 15
/// reached 9.2e18); above [`GAP_MARGIN`] times the loose start's (or
/// A/W) the grains no longer touch the walls that are supposed to
/// shear them. A strain or wall force that is not finite is a NaN in every
/// output derived from it.
#[derive(Resource, Debug, Clone)]
pub struct Bounds {
    /// Largest mean kinetic energy per mobile grain while shearing.
    pub kinetic_per_grain: f64,
    /// Largest mean kinetic energy per mobile grain while preparing.
    pub kinetic_per_grain_prepare: f64,
    /// Smallest gap (or box height).
    pub gap_min: f64,
    /// Largest gap (or box height).
    pub gap_max: f64,
    /// The energy scale E* the kinetic bound is a multiple of.
    pub energy_scale: f64,
}

impl Bounds {
    /// The bounds of scenario `s` (see the type's documentation).
    pub fn of(s: &crate::scenario::Scenario, d: &crate::scenario::Derived) -> Self {
        use std::f64::consts::PI;
        let g = &s.grains;
        let m = g.mean_mass();
        let m_min = g.density * PI * d.d_min * d.d_min / 4.0;
        let p = s
            .walls
            .pressure_steps
            .iter()
            .map(|st| st.pressure)
            .fold(s.walls.pressure, f64::max);
        let loose = crate::scenario::loose_height(s);
        let mean_d2 = g.diameter * g.diameter * (1.0 + g.polydispersity * g.polydispersity / 3.0);
        let area = g.count as f64 * PI * mean_d2 / 4.0;
        let dense = area / s.cell.width;
        let height = loose.max(2.0 * d.gap_estimate).max(dense);
        let f_hat = s
            .forcing
            .iter()
            .flat_map(|f| f.zones())
            .map(|z| match z.scale {
                crate::scenario::Scale::PerMass => z.amplitude.abs(),
                crate::scenario::Scale::PerGrain => z.amplitude.abs() / m_min,
            })
            .sum::<f64>();
        let v = match &s.simple_shear {
            Some(ss) => crate::simple_shear::gamma_dot(s, ss) * height,
            None => s.walls.speed.abs(),
        };
        let e = m * (v * v + 2.0 * p / g.density + f_hat * height);
        let overlap = if s.cell.allow_overlaps {
            s.contact.stiffness * p * d.d_max * d.d_max
        } else {
            0.0
        };
        Self {
            kinetic_per_grain: KINETIC_MARGIN * e,
            kinetic_per_grain_prepare: KINETIC_MARGIN * (e + overlap),
            gap_min: 0.5 * dense,
            gap_max: GAP_MARGIN * loose.max(dense).max(d.gap_estimate),
            energy_scale: e,
        }
    }

    /// The first bound the state crosses: (limit, value, threshold, sentence).
    fn crossed(
        &self,
        store: &GrainStore,
        clock: &Clock,
        gap: Option<f64>,
        wall_force_finite: bool,
    ) -> Option<(&'static str, f64, f64, String)> {
        if !clock.strain.is_finite() {
            return Some((
                "non_finite",
                clock.strain,
                0.0,
                format!("the strain is {} at step {}", clock.strain, clock.step),
            ));
        }
        if !wall_force_finite {
            return Some((
                "non_finite",
                f64::NAN,
                0.0,
                format!("a wall's force is not finite at step {}", clock.step),
            ));
        }
        if let Some(h) = gap
            && (h.is_nan() || h < self.gap_min || h > self.gap_max)
        {
            let (lim, th) = if h < self.gap_min {
                ("density", self.gap_min)
            } else {
                ("gap", self.gap_max)
            };
            return Some((
                lim,
                h,
                th,
                format!(
                    "the gap is {h:.4e} at step {} (strain {:.4e}), outside [{:.4e}, {:.4e}]: a packing fraction above 2, or grains far from the walls; no cell gets there",
                    clock.step, clock.strain, self.gap_min, self.gap_max
                ),
            ));
        }
        let n = store.n_free.max(1) as f64;
        let ke: f64 = (0..store.len())
            .filter(|&k| store.body[k] == crate::store::FREE)
            .map(|k| 0.5 * store.mass[k] * store.vel[k].length_squared())
            .sum::<f64>()
            / n;
        let limit = if clock.phase == Phase::Prepare {
            self.kinetic_per_grain_prepare
        } else {
            self.kinetic_per_grain
        };
        if ke.is_nan() || ke > limit {
            return Some((
                "kinetic_energy",
                ke,
                limit,
                format!(
                    "the mean kinetic energy per grain is {ke:.4e} at step {} (strain {:.4e}), above {limit:.4e} = {KINETIC_MARGIN:e} × the energy scale m̄ (V² + 2P/ρ + f̂ H) of the walls, the pressure and the body forces: energy no cell could reach",
                    clock.step, clock.strain
                ),
            ));
        }
        None
    }
}

/// Check the limits (set `Observe`).
#[allow(clippy::too_many_arguments)]
pub fn watchdog_system(
    mut wd: ResMut<Watchdog>,
    store: Res<GrainStore>,
    list: Res<NeighborList>,
    clock: Res<Clock>,
    energy: Option<Res<EnergyBudget>>,
    bounds: Option<Res<Bounds>>,
    walls: Query<&crate::walls::WallBody>,
    lebox: Option<Res<crate::simple_shear::LeBox>>,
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
    if let Some(b) = bounds {
        let (mut lo, mut hi, mut finite) = (None, None, true);
        for w in &walls {
            finite &= w.force.is_finite() && w.z.is_finite();
            if w.bottom {
                lo = Some(w.z);
            } else {
                hi = Some(w.z);
            }
        }
        let gap = match (lo, hi, lebox) {
            (Some(l), Some(h), _) => Some(h - l),
            (_, _, Some(le)) => Some(le.height),
            _ => None,
        };
        if let Some((limit, value, threshold, message)) = b.crossed(&store, &clock, gap, finite) {
            wd.tripped = Some(Diagnostic {
                step: clock.step,
                limit: limit.into(),
                grain: None,
                value,
                threshold,
                message,
            });
            return;
        }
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
        b.insert_resource(Bounds::of(b.scenario, b.derived));
        b.persist::<Watchdog>("watchdog")?;
        b.add_system(StepSet::Observe, watchdog_system);
        Ok(())
    }
}
