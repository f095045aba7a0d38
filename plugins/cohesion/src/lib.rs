//! A grains plugin for wet (cohesive) grains: every pair of the neighbour
//! list attracts with a force along the line of centres, added on top of
//! the core contact law,
//!
//! `F_a(g) = F_c` in contact (gap `g ≤ 0`), `F_c (1 − g/δ)` for `0 < g < δ`,
//! `0` beyond,
//!
//! with `F_c` = `force` (in P·d, so `force` is the cohesion number
//! η = F_c/(P d)) and `δ` = `range` (in d). The force is continuous, and
//! conservative with the potential
//! `U(g) = −F_c (δ − g)²/(2δ)` for `0 ≤ g < δ`, `U(g) = −F_c δ/2 + F_c g`
//! in contact, `0` beyond; the work of the attraction from `g = δ` to
//! contact is `W_a = F_c δ/2`.
//!
//! Capture of a head-on collision (see [`escape_speed`]): a pair approaching
//! at `v₀` reaches contact at `v₁² = v₀² + 2W_a/m_eff`, leaves it at
//! `e_c v₁` (`e_c` the restitution of the contact with the attraction on,
//! `e` to leading order in `F_c/(k_n δ_max)`), and escapes if
//! `½ m_eff e_c² v₁² > W_a`; so it sticks below
//! `v* = √(2W_a/m_eff) √(1 − e_c²)/e_c`.
//!
//! Scenario: `plugins: [(name: "cohesion", params: (force: 0.5, range: 0.05))]`
//! with an optional `walls: false` to keep the wall grains dry. `range`
//! must be below `time.skin`: the plugin makes the neighbour list rebuild
//! before any grain has moved `(skin − range)/2`, so that every pair closer
//! than `range` is in the list. With the energy budget on, the plugin
//! reports its potential energy in [`grains::observe::energy::PluginEnergy`].
//!
//! The loop runs once per step over the list's pairs in order (contiguous,
//! no allocation), in the `BodyForces` set, after the contact kernel has
//! written the contact forces. On the steps a stress observable samples
//! (and only then) it records each bond's force in
//! [`grains::observe::PairForceLog`], so that `Rheology`'s stress holds the
//! cohesive forces with the contact forces.

use bevy_ecs::prelude::*;
use grains::broad_phase::NeighborList;
use grains::clock::Clock;
use grains::observe::PairForceLog;
use grains::observe::energy::PluginEnergy;
use grains::schedule::StepSet;
use grains::store::{FREE, GrainStore};
use grains::{GrainsError, ParamError, PluginRegistry, SimBuilder, SimPlugin, parse_params};
use serde::{Deserialize, Serialize};

/// The plugin's parameters, as written in a scenario.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, Resource, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Cohesion {
    /// F_c: the attraction in contact, in P·d (the cohesion number η).
    pub force: f64,
    /// δ: the range beyond contact over which the attraction decays
    /// linearly to zero, in d (below `time.skin`).
    pub range: f64,
    /// Whether the glued wall grains attract the mobile ones too.
    #[serde(default = "yes")]
    pub walls: bool,
}

fn yes() -> bool {
    true
}

impl Cohesion {
    /// The attraction's magnitude at gap `gap` (negative: overlap).
    #[inline(always)]
    pub fn attraction(&self, gap: f64) -> f64 {
        if gap <= 0.0 {
            self.force
        } else if gap < self.range {
            self.force * (1.0 - gap / self.range)
        } else {
            0.0
        }
    }

    /// The potential energy of a pair at gap `gap`, zero beyond the range.
    #[inline(always)]
    pub fn potential(&self, gap: f64) -> f64 {
        if gap <= 0.0 {
            -0.5 * self.force * self.range + self.force * gap
        } else if gap < self.range {
            let r = self.range - gap;
            -0.5 * self.force * r * r / self.range
        } else {
            0.0
        }
    }

    /// W_a = F_c δ/2, the work of the attraction from the edge of its range to contact.
    pub fn work_to_contact(&self) -> f64 {
        0.5 * self.force * self.range
    }
}

/// The leading-order escape speed of a head-on collision: a pair of
/// effective mass `m_eff` approaching at `v₀` from beyond the range sticks
/// when `v₀ < √(2W_a/m_eff) √(1 − e²)/e`, `W_a` the work of the attraction
/// to contact and `e` the restitution of the contact itself. Exact when the
/// contact's restitution with the attraction on equals `e`; the attraction
/// inside the contact (a shift `F_c/k_n` of the spring's rest point) changes
/// it by a relative `O(F_c/(k_n δ_max))`, `δ_max` the largest overlap.
pub fn escape_speed(e: f64, work_to_contact: f64, m_eff: f64) -> f64 {
    (2.0 * work_to_contact / m_eff).sqrt() * (1.0 - e * e).sqrt() / e
}

/// Add the cohesive forces of every pair of the list within range to the
/// grains' forces, recording each into `log` when given; returns the
/// pairs' total potential energy when `ENERGY` (0 otherwise). One pass
/// over the pairs in list order.
pub fn add_cohesion<const ENERGY: bool>(
    st: &mut GrainStore,
    list: &NeighborList,
    c: &Cohesion,
    mut log: Option<&mut PairForceLog>,
) -> f64 {
    let GrainStore {
        pos,
        radius,
        force,
        body,
        width,
        ..
    } = st;
    let (w, hw) = (*width, 0.5 * *width);
    let mut u = 0.0;
    for p in &list.pairs {
        let (i, j) = (p.i as usize, p.j as usize);
        if !c.walls && (body[i] != FREE || body[j] != FREE) {
            continue;
        }
        let mut d = pos[j] - pos[i];
        if d.x > hw {
            d.x -= w;
        } else if d.x < -hw {
            d.x += w;
        }
        let rs = radius[i] + radius[j];
        let reach = rs + c.range;
        let r2 = d.length_squared();
        if r2 >= reach * reach {
            continue;
        }
        let r = r2.sqrt();
        let gap = r - rs;
        let f = (c.attraction(gap) / r) * d;
        force[i] += f;
        force[j] -= f;
        if let Some(l) = log.as_deref_mut() {
            l.push(p.i, p.j, f);
        }
        if ENERGY {
            u += c.potential(gap);
        }
    }
    u
}

/// The cohesive forces (set `BodyForces`).
pub fn cohesion_system(
    mut store: ResMut<GrainStore>,
    list: Res<NeighborList>,
    c: Res<Cohesion>,
    clock: Res<Clock>,
    mut log: ResMut<PairForceLog>,
) {
    let rec = log.begin(&clock);
    add_cohesion::<false>(&mut store, &list, &c, rec.then_some(&mut *log));
}

/// The cohesive forces, reporting their potential energy to the energy
/// budget (scheduled instead of [`cohesion_system`] when it is measured).
pub fn cohesion_energy_system(
    mut store: ResMut<GrainStore>,
    list: Res<NeighborList>,
    c: Res<Cohesion>,
    clock: Res<Clock>,
    mut log: ResMut<PairForceLog>,
    mut energy: ResMut<PluginEnergy>,
) {
    let rec = log.begin(&clock);
    energy.potential += add_cohesion::<true>(&mut store, &list, &c, rec.then_some(&mut *log));
}

impl SimPlugin for Cohesion {
    fn name(&self) -> String {
        "cohesion".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        let skin = b.scenario.time.skin;
        if !(self.range < skin) {
            return Err(b.invalid(
                "range",
                format!(
                    "must be below the neighbour-list skin time.skin = {skin} (the list holds \
                     only pairs closer than the skin), got {}: raise time.skin or lower range",
                    self.range
                ),
            ));
        }
        {
            let mut list = b.world.resource_mut::<NeighborList>();
            list.range = list.range.max(self.range);
        }
        b.insert_resource(*self);
        if b.energy_budget() {
            b.add_system(StepSet::BodyForces, cohesion_energy_system);
        } else {
            b.add_system(StepSet::BodyForces, cohesion_system);
        }
        Ok(())
    }
}

/// Parse the scenario parameters and check them.
pub fn factory(params: &ron::Value) -> Result<Box<dyn SimPlugin>, ParamError> {
    let c: Cohesion = parse_params(params)?;
    if !(c.force.is_finite() && c.force > 0.0) {
        return Err(ParamError::new(
            "force",
            format!("must be a finite number > 0 (F_c in P·d), got {}", c.force),
        ));
    }
    if !(c.range.is_finite() && c.range > 0.0) {
        return Err(ParamError::new(
            "range",
            format!("must be a finite number > 0 (δ in d), got {}", c.range),
        ));
    }
    Ok(Box::new(c))
}

/// A registry holding this plugin under the name `cohesion`.
pub fn registry() -> PluginRegistry {
    let mut r = PluginRegistry::new();
    r.register("cohesion", factory);
    r
}
