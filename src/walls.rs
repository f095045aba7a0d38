//! The two rough walls: rigid rows of glued grains moving at ±V along x, the
//! bottom one fixed in z, the top one servo-controlled in z.
//!
//! The top wall is driven in z by [`servo_system`] in one of two modes:
//!
//! * while compressing the loose start it is a Newtonian piston of the mass of
//!   its grains, loaded by P_w per length (fast approach; the grains'
//!   dissipation damps its rebound, as in LAMMPS' `fix rigid` + `addforce`);
//! * while shearing it is a massless dashpot: `v_z = (σ_zz − P_w)/c`. A first
//!   order law has no inertia, so the gap relaxes without overshoot, and in
//!   steady state the gap does not drift, so the time-averaged wall stress is
//!   exactly P_w. `c = β · 2√(k_n m̄)/d` is scaled with the contact stiffness:
//!   the servo's discrete stability needs `dt/c · k_n/d < 2`, and the gap's
//!   relaxation time `c n d / k_n = 2 β n √(m̄/k_n)` is of the order of the
//!   elastic crossing time of the n layers, far below the shear time 1/γ̇.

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

/// Marks the wall whose z is servo-controlled.
#[derive(Component, Debug, Clone)]
pub struct Servo;

/// How the servo moves the top wall.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum ServoMode {
    /// Newtonian piston of this total mass, loaded by P_w · width.
    Piston {
        /// Total mass of the wall.
        mass: f64,
    },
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
    /// Time step (for the piston).
    pub dt: f64,
    /// The shear-phase dashpot per unit length, c = β 2√(k_n m̄)/d, used
    /// when the servo switches to [`ServoMode::Dashpot`].
    pub dashpot_c: f64,
    /// Dashpot of the wall's contacts against its normal motion, taken as
    /// one contact per wall grain, N_w · 2ζ√(k_n m̄), for the implicit update.
    pub contact_damping: f64,
    /// Σ σ_zz on the servo wall since the last reset (for averages).
    pub sigma_sum: f64,
    /// Samples in `sigma_sum`.
    pub sigma_samples: u64,
}

/// Sum the contact forces on each wall's grains and the wall's work (set
/// `WallControl`, before the servo).
pub fn wall_force_system(
    store: Res<GrainStore>,
    clock: Res<crate::clock::Clock>,
    mut walls: Query<&mut WallBody>,
) {
    for mut w in &mut walls {
        let side = if w.bottom { 0 } else { 1 };
        let f: DVec2 = store.wall_slots[side]
            .iter()
            .map(|&k| store.force[k as usize])
            .sum();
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
    mut target: ResMut<ServoTarget>,
    mut walls: Query<&mut WallBody, With<Servo>>,
) {
    for mut w in &mut walls {
        let sigma = wall_normal_stress(&w, store.width);
        target.sigma_sum += sigma;
        target.sigma_samples += 1;
        let sign = if w.bottom { -1.0 } else { 1.0 };
        let cd = target.contact_damping;
        let l = store.width;
        // outward speed u = sign · v_z; outward force excess (σ − P) L
        let u0 = sign * w.vz;
        let excess = (sigma - target.pressure) * l;
        let u = match target.mode {
            ServoMode::Dashpot { c } => (excess + cd * u0) / (c * l + cd),
            ServoMode::Piston { mass } => u0 + target.dt * excess / (mass + cd * target.dt),
        };
        w.vz = sign * u;
    }
}
