//! The two walls: rigid rows of glued grains (or any profile, see
//! [`crate::wall_profile`]) moving at ±V along x,
//! each servo-controlled in z to hold the normal stress P_w (the supplement's
//! cell; `walls.servo: Top` fixes the bottom one, as grains once did).
//!
//! Each servo wall is driven in z by [`servo_system`], against its own
//! stress error, in one of two modes:
//!
//! * while compressing the loose start it is a Newtonian piston of the mass of
//!   its grains, loaded by P_w per length (fast approach; the grains'
//!   dissipation damps its rebound, as in LAMMPS' `fix rigid` + `addforce`);
//! * while shearing it is a massless dashpot: `v_n = (σ_zz − P_w)/c` outward. A first
//!   order law has no inertia, so the gap relaxes without overshoot, and in
//!   steady state the gap does not drift, so the time-averaged wall stress is
//!   exactly P_w. `c = β · 2√(k_n m̄)/d` is scaled with the contact stiffness:
//!   the servo's discrete stability needs `dt/c · k_n/d < 2`, and the gap's
//!   relaxation time `c n d / k_n = 2 β n √(m̄/k_n)` is of the order of the
//!   elastic crossing time of the n layers, far below the shear time 1/γ̇.
//!
//! With both walls servoed, the packing cannot float off either wall: a wall
//! that carries less than P_w moves in until it does. The cell's centre
//! moves at (σ_top − σ_bottom)/(2c), a random walk of zero mean (the body
//! forces are symmetric); the zones anchored to the walls or the centre
//! follow it.

use crate::store::GrainStore;
use bevy_ecs::prelude::*;
use glam::DVec2;

/// A rigid wall (one entity per wall).
#[derive(Component, Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct WallBody {
    /// True for the bottom wall, false for the top one.
    pub bottom: bool,
    /// z of the centre line of its grains.
    pub z: f64,
    /// Accumulated x displacement.
    pub x_shift: f64,
    /// x velocity.
    pub vx: f64,
    /// z velocity (set by the servo for the top wall).
    pub vz: f64,
    /// Total contact force the grains exert on the wall this step.
    pub force: DVec2,
    /// Work the wall did on the grains this step: −½(F₀ + F) · v dt, the
    /// trapezoidal rule over the forces before and after the step, with the
    /// velocity the wall moved at during the step (before the servo updates
    /// it). The trapezoid matters: v_z is correlated with F, and F·v alone
    /// would bias the budget by the variance of F.
    pub work: f64,
}

/// Marks a wall whose z is servo-controlled.
#[derive(Component, Debug, Clone)]
pub struct Servo;

/// How the servo moves the top wall.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum ServoMode {
    /// Newtonian piston of the mass of its grains, loaded by P_w · width.
    Piston,
    /// Massless dashpot: v_z = (σ_zz − P_w)/c, c per unit length of wall.
    Dashpot {
        /// Damping coefficient per unit length.
        c: f64,
    },
}

/// Target and mode of the pressure servo.
#[derive(Resource, Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ServoTarget {
    /// The imposed normal stress P_w now.
    pub pressure: f64,
    /// How the wall responds.
    pub mode: ServoMode,
    /// Mass of each wall's grains (bottom, top), the piston's inertia.
    pub wall_mass: [f64; 2],
    /// The shear-phase dashpot per unit length, c = β 2√(k_n m̄)/d, used
    /// when the servo switches to [`ServoMode::Dashpot`].
    pub dashpot_c: f64,
    /// Dashpot of each wall's contacts against its normal motion (bottom,
    /// top), taken as one contact per wall grain, N_w · 2ζ√(k_n m̄), for the
    /// implicit update.
    pub contact_damping: [f64; 2],
    /// Σ σ_zz over the servo walls since the last reset (for averages).
    pub sigma_sum: f64,
    /// Wall samples in `sigma_sum` (one per servo wall per step).
    pub sigma_samples: u64,
}

/// Sum the contact forces on each wall's grains and the wall's work (set
/// `WallControl`, before the servo).
///
/// A profiled wall ([`crate::wall_profile`]) has no grains: its force is
/// the sum of its grain–profile contact forces, formed by its contact system.
pub fn wall_force_system(
    store: Res<GrainStore>,
    clock: Res<crate::clock::Clock>,
    profile: Option<Res<crate::wall_profile::ProfileContacts>>,
    mut walls: Query<&mut WallBody>,
) {
    for mut w in &mut walls {
        let side = if w.bottom { 0 } else { 1 };
        let f: DVec2 = match &profile {
            Some(p) if p.profiled[side] => p.force[side],
            _ => store.wall_slots[side]
                .iter()
                .map(|&k| store.force[k as usize])
                .sum(),
        };
        let avg = 0.5 * (w.force + f);
        w.force = f;
        w.work = -(avg.x * w.vx + avg.y * w.vz) * clock.dt;
    }
}

/// Normal stress the grains exert on a wall (positive in compression).
pub fn wall_normal_stress(w: &WallBody, width: f64) -> f64 {
    if w.bottom {
        -w.force.y / width
    } else {
        w.force.y / width
    }
}

/// Shear stress on a wall: the x force per length the grains exert against its motion.
pub fn wall_shear_stress(w: &WallBody, width: f64) -> f64 {
    if w.bottom {
        w.force.x / width
    } else {
        -w.force.x / width
    }
}

/// The pressure servo (set `WallControl`, after the force sums).
///
/// The update is implicit in the contact dashpots: the wall force depends on
/// the wall's own speed through the dashpots of its contacts, `F(v) ≈ F −
/// C (v − v₀)`. An explicit update chatters at the step period when those
/// dashpots are stiffer than the servo; solving the servo law with that
/// response removes the chatter. `C` ([`ServoTarget::contact_damping`]) is a
/// constant (the dashpot of one contact per wall grain): a fluctuating
/// estimate would correlate with the wall's acceleration and bias ⟨σ_zz⟩.
pub fn servo_system(
    store: Res<GrainStore>,
    clock: Res<crate::clock::Clock>,
    mut target: ResMut<ServoTarget>,
    mut walls: Query<&mut WallBody, With<Servo>>,
) {
    for mut w in &mut walls {
        let sigma = wall_normal_stress(&w, store.width);
        target.sigma_sum += sigma;
        target.sigma_samples += 1;
        let (sign, side) = if w.bottom { (-1.0, 0) } else { (1.0, 1) };
        let cd = target.contact_damping[side];
        let l = store.width;
        // outward speed u = sign · v_z; outward force excess (σ − P) L
        let u0 = sign * w.vz;
        let excess = (sigma - target.pressure) * l;
        let u = match target.mode {
            ServoMode::Dashpot { c } => (excess + cd * u0) / (c * l + cd),
            ServoMode::Piston => u0 + clock.dt * excess / (target.wall_mass[side] + cd * clock.dt),
        };
        w.vz = sign * u;
    }
}

/// One wall's load over one phase: sums over every step.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WallLoad {
    /// Steps sampled.
    pub samples: u64,
    /// Σ σ_zz.
    pub sigma_sum: f64,
    /// Σ τ.
    pub tau_sum: f64,
    /// Steps on which the wall carried no compressive load (σ_zz ≤ 0).
    pub unloaded: u64,
}

/// A wall's load over a phase, as `meta.json` reports it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WallLoadReport {
    /// Mean normal stress ⟨σ_zz⟩.
    pub sigma_mean: f64,
    /// Mean shear stress ⟨τ⟩ against the wall's motion.
    pub tau_mean: f64,
    /// Fraction of steps with no compressive load.
    pub unloaded_fraction: f64,
    /// Steps sampled.
    pub samples: u64,
}

impl WallLoad {
    fn add(&mut self, sigma: f64, tau: f64) {
        self.samples += 1;
        self.sigma_sum += sigma;
        self.tau_sum += tau;
        self.unloaded += u64::from(sigma <= 0.0);
    }

    /// Means and the unloaded fraction (NaN before any sample).
    pub fn report(&self) -> WallLoadReport {
        let n = self.samples as f64;
        WallLoadReport {
            sigma_mean: self.sigma_sum / n,
            tau_mean: self.tau_sum / n,
            unloaded_fraction: self.unloaded as f64 / n,
            samples: self.samples,
        }
    }
}

/// Both walls' loads in the warm-up and in the measurement, sampled every
/// shearing step (a resource, checkpointed).
#[derive(
    bevy_ecs::prelude::Resource,
    Debug,
    Clone,
    Default,
    PartialEq,
    serde::Serialize,
    serde::Deserialize,
)]
pub struct WallStats {
    /// Warm-up (bottom, top).
    pub warmup: [WallLoad; 2],
    /// Measurement (bottom, top).
    pub measure: [WallLoad; 2],
}

/// One phase of [`WallsReport`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PhaseWalls {
    /// The bottom wall.
    pub bottom: WallLoadReport,
    /// The top wall.
    pub top: WallLoadReport,
}

/// What `meta.json` says of the walls' loads.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WallsReport {
    /// During the warm-up (absent before it).
    pub warmup: Option<PhaseWalls>,
    /// During the measurement (absent before it).
    pub measure: Option<PhaseWalls>,
}

impl WallStats {
    /// The report of both phases so far.
    pub fn report(&self) -> WallsReport {
        let phase = |p: &[WallLoad; 2]| {
            (p[0].samples > 0).then(|| PhaseWalls {
                bottom: p[0].report(),
                top: p[1].report(),
            })
        };
        WallsReport {
            warmup: phase(&self.warmup),
            measure: phase(&self.measure),
        }
    }
}

/// Add this step's wall stresses to [`WallStats`] while shearing (set
/// `WallControl`, after the force sums).
pub fn wall_stats_system(
    store: Res<GrainStore>,
    clock: Res<crate::clock::Clock>,
    mut stats: ResMut<WallStats>,
    walls: Query<&WallBody>,
) {
    let phase = match clock.phase {
        crate::clock::Phase::Prepare => return,
        crate::clock::Phase::Warmup => &mut stats.warmup,
        crate::clock::Phase::Measure => &mut stats.measure,
    };
    for w in &walls {
        let side = if w.bottom { 0 } else { 1 };
        phase[side].add(
            wall_normal_stress(w, store.width),
            wall_shear_stress(w, store.width),
        );
    }
}

use crate::error::GrainsError;
use crate::plugin::{SimBuilder, SimPlugin};
use crate::scenario::PressureStep;
use crate::schedule::StepSet;

/// Rigid walls: the force sums on their grains.
pub struct WallsPlugin;
impl SimPlugin for WallsPlugin {
    fn name(&self) -> String {
        "walls".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        b.add_system(StepSet::WallControl, wall_force_system);
        b.insert_resource(WallStats::default());
        b.add_system(StepSet::WallControl, wall_stats_system);
        b.persist_components::<WallBody, ()>("walls")?;
        b.persist::<WallStats>("wall_stats")?;
        Ok(())
    }
}

/// The pressure servo on the walls the scenario names (`walls.servo`).
pub struct ServoPlugin;
impl SimPlugin for ServoPlugin {
    fn name(&self) -> String {
        "wall_servo".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        let w = &b.scenario.walls;
        let g = &b.scenario.grains;
        let m_mean = g.mean_mass();
        let (wall_mass, n_wall) = {
            let st = b.world.resource::<crate::store::GrainStore>();
            // a profiled wall has no grains: it weighs, and its contacts
            // damp it, as a row of mean grains one diameter apart would
            let profiled = |side: usize| !w.profile_of(side == 0).is_grains();
            let row = st.width / g.diameter;
            let m = |side: usize| {
                if profiled(side) {
                    row * m_mean
                } else {
                    st.wall_slots[side]
                        .iter()
                        .map(|&k| st.mass[k as usize])
                        .sum()
                }
            };
            let n = |side: usize| {
                if profiled(side) {
                    row
                } else {
                    st.wall_slots[side].len() as f64
                }
            };
            ([m(0), m(1)], [n(0), n(1)])
        };
        let prm = *b.world.resource::<crate::contact::ContactParams>();
        let per_grain = prm.damp_prefactor * m_mean.sqrt();
        b.insert_resource(ServoTarget {
            dashpot_c: w.servo_damping * 2.0 * (prm.kn * m_mean).sqrt() / g.diameter,
            contact_damping: [n_wall[0] * per_grain, n_wall[1] * per_grain],
            pressure: w.pressure,
            mode: ServoMode::Piston,
            wall_mass,
            sigma_sum: 0.0,
            sigma_samples: 0,
        });
        if w.servo == crate::scenario::ServoWalls::Both {
            let mut q = b.world.query::<(Entity, &WallBody)>();
            let bottom: Vec<Entity> = q
                .iter(b.world)
                .filter(|(_, w)| w.bottom)
                .map(|(e, _)| e)
                .collect();
            for e in bottom {
                b.world.entity_mut(e).insert(Servo);
            }
        }
        b.add_system(StepSet::WallControl, servo_system);
        b.persist::<ServoTarget>("servo")?;
        Ok(())
    }
}

/// Steps of P_w at given strains.
pub struct PressureStepsPlugin(pub Vec<PressureStep>);

/// The pending pressure steps, sorted by strain.
#[derive(Resource, Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct PressureSchedule(pub Vec<PressureStep>);

fn pressure_steps_system(
    mut sched: ResMut<PressureSchedule>,
    mut target: ResMut<ServoTarget>,
    clock: Res<crate::clock::Clock>,
) {
    if clock.phase == crate::clock::Phase::Prepare {
        return;
    }
    while let Some(s) = sched.0.first() {
        if clock.strain >= s.at_strain {
            target.pressure = s.pressure;
            sched.0.remove(0);
        } else {
            break;
        }
    }
}

impl SimPlugin for PressureStepsPlugin {
    fn name(&self) -> String {
        "pressure_steps".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        let mut v = self.0.clone();
        v.sort_by(|a, c| a.at_strain.total_cmp(&c.at_strain));
        b.insert_resource(PressureSchedule(v));
        b.add_system(StepSet::WallControl, pressure_steps_system);
        b.persist::<PressureSchedule>("pressure_schedule")?;
        Ok(())
    }
}

/// Spawn the wall entities.
pub fn spawn_walls(world: &mut World, z: [f64; 2]) -> [Entity; 2] {
    let b = world
        .spawn(WallBody {
            bottom: true,
            z: z[0],
            x_shift: 0.0,
            vx: 0.0,
            vz: 0.0,
            force: Default::default(),
            work: 0.0,
        })
        .id();
    let t = world
        .spawn((
            WallBody {
                bottom: false,
                z: z[1],
                x_shift: 0.0,
                vx: 0.0,
                vz: 0.0,
                force: Default::default(),
                work: 0.0,
            },
            Servo,
        ))
        .id();
    [b, t]
}

/// Shear strain bookkeeping: γ += 2V dt / gap each shearing step.
pub struct StrainPlugin;

fn strain_system(mut clock: ResMut<crate::clock::Clock>, walls: Query<&WallBody>) {
    if clock.phase == crate::clock::Phase::Prepare {
        return;
    }
    let (mut zb, mut zt, mut v) = (0.0, 0.0, 0.0);
    for w in &walls {
        if w.bottom {
            zb = w.z;
            v -= w.vx;
        } else {
            zt = w.z;
            v += w.vx;
        }
    }
    let gap = zt - zb;
    if gap > 0.0 {
        clock.strain += v.abs() * clock.dt / gap;
    }
}

impl SimPlugin for StrainPlugin {
    fn name(&self) -> String {
        "strain".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        b.add_system(StepSet::Kick, strain_system);
        Ok(())
    }
}
