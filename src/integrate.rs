//! Velocity Verlet for translation and rotation, split around the force
//! evaluation: `drift_system` closes nothing and opens the step (half kick,
//! drift, velocity prediction), `kick_system` closes it (second half kick).
//!
//! The dashpot and the tangential spring need velocities at the time of the
//! force evaluation; they read the prediction `v(t+dt) ≈ v(t+dt/2) + a(t) dt/2`
//! (the λ = 1/2 modified Verlet of Groot & Warren), so that the realised
//! restitution does not lag by half a step.

use crate::clock::Clock;
use crate::store::{BOTTOM, FREE, GrainStore, TOP};
use crate::walls::WallBody;
use bevy_ecs::prelude::*;
use glam::DVec2;

/// Squared minimum-image distance of `p` from `r` along x (period `w`,
/// both x in [0, w)).
#[inline(always)]
fn disp2(p: DVec2, r: DVec2, w: f64) -> f64 {
    let mut d = p - r;
    if d.x > 0.5 * w {
        d.x -= w;
    } else if d.x < -0.5 * w {
        d.x += w;
    }
    d.length_squared()
}

/// Open a step: half kick, drift, predicted velocities; walls move rigidly.
/// Also records the largest displacement since the last neighbour-list
/// build (`max_disp2`), so the broad phase need not scan the positions.
pub fn drift(st: &mut GrainStore, walls: &[(u8, DVec2, DVec2)], dt: f64) {
    let h = 0.5 * dt;
    let w = st.width;
    let track = st.x_ref.len() == st.len();
    let mut m2 = 0.0f64;
    for k in 0..st.len() {
        if st.body[k] == FREE {
            let a = st.force[k] * st.inv_mass[k];
            let v = st.vel[k] + a * h;
            let mut p = st.pos[k] + v * dt;
            if p.x < 0.0 || p.x >= w {
                p.x = p.x.rem_euclid(w);
            }
            st.pos[k] = p;
            if track {
                m2 = m2.max(disp2(p, st.x_ref[k], w));
            }
            st.vel[k] = v;
            st.vel_pred[k] = v + a * h;
            let al = st.torque[k] * st.inv_inertia[k];
            let om = st.omega[k] + al * h;
            st.angle[k] += om * dt;
            st.omega[k] = om;
            st.omega_pred[k] = om + al * h;
        }
    }
    // glued grains move rigidly with their wall
    let GrainStore {
        pos,
        vel,
        vel_pred,
        x_ref,
        wall_slots,
        wall_rel,
        ..
    } = st;
    for (s, side) in [BOTTOM, TOP].into_iter().enumerate() {
        let wall = walls.iter().find(|x| x.0 == side);
        for (&k, &rel) in wall_slots[s].iter().zip(&wall_rel[s]) {
            let k = k as usize;
            if let Some(&(_, origin, v)) = wall {
                let mut p = origin + rel;
                p.x = p.x.rem_euclid(w);
                pos[k] = p;
                vel[k] = v;
                vel_pred[k] = v;
            }
            if track {
                m2 = m2.max(disp2(pos[k], x_ref[k], w));
            }
        }
    }
    st.max_disp2 = track.then_some(m2);
}

/// Close a step: second half kick of the free grains.
pub fn kick(st: &mut GrainStore, dt: f64) {
    let h = 0.5 * dt;
    for k in 0..st.len() {
        if st.body[k] == FREE {
            st.vel[k] += st.force[k] * st.inv_mass[k] * h;
            st.omega[k] += st.torque[k] * st.inv_inertia[k] * h;
        }
    }
}

/// System opening the step (set `Drift`).
pub fn drift_system(
    mut store: ResMut<GrainStore>,
    mut walls: Query<&mut WallBody>,
    clock: Res<Clock>,
) {
    let dt = clock.dt;
    let mut w = [(0u8, DVec2::ZERO, DVec2::ZERO); 2];
    let mut n = 0;
    for mut wall in &mut walls {
        wall.z += wall.vz * dt;
        wall.x_shift += wall.vx * dt;
        let side = if wall.bottom {
            BOTTOM
        } else {
            crate::store::TOP
        };
        w[n] = (
            side,
            DVec2::new(wall.x_shift, wall.z),
            DVec2::new(wall.vx, wall.vz),
        );
        n += 1;
    }
    drift(&mut store, &w[..n], dt);
}

/// System closing the step (set `Kick`) and advancing the clock.
pub fn kick_system(mut store: ResMut<GrainStore>, mut clock: ResMut<Clock>) {
    kick(&mut store, clock.dt);
    clock.step += 1;
    clock.time += clock.dt;
}
