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
use rayon::prelude::*;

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

/// Grains per chunk of the parallel integration loops.
const INTEGRATE_CHUNK: usize = 4096;

/// Half kick, drift and prediction of the free grains among the slots
/// `k0..k0 + pos.len()` (the mutable slices are those slots, the shared ones
/// all slots; `x_ref` empty when not tracked). Returns the largest squared
/// displacement from `x_ref`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn drift_free(
    k0: usize,
    pos: &mut [DVec2],
    vel: &mut [DVec2],
    vel_pred: &mut [DVec2],
    omega: &mut [f64],
    omega_pred: &mut [f64],
    force: &[DVec2],
    torque: &[f64],
    inv_mass: &[f64],
    inv_inertia: &[f64],
    body: &[u8],
    x_ref: &[DVec2],
    w: f64,
    dt: f64,
) -> f64 {
    let h = 0.5 * dt;
    let n = pos.len();
    // every slice cut to n: the loop's indices need no bounds checks
    let (vel, vel_pred, omega, omega_pred) = (
        &mut vel[..n],
        &mut vel_pred[..n],
        &mut omega[..n],
        &mut omega_pred[..n],
    );
    let r = k0..k0 + n;
    let (force, torque, inv_mass, inv_inertia, body) = (
        &force[r.clone()],
        &torque[r.clone()],
        &inv_mass[r.clone()],
        &inv_inertia[r.clone()],
        &body[r.clone()],
    );
    let x_ref = if x_ref.is_empty() { x_ref } else { &x_ref[r] };
    let track = !x_ref.is_empty();
    let mut m2 = 0.0f64;
    for q in 0..n {
        if body[q] == FREE {
            let a = force[q] * inv_mass[q];
            let v = vel[q] + a * h;
            let mut p = pos[q] + v * dt;
            if p.x < 0.0 || p.x >= w {
                p.x = p.x.rem_euclid(w);
            }
            pos[q] = p;
            if track {
                m2 = m2.max(disp2(p, x_ref[q], w));
            }
            vel[q] = v;
            vel_pred[q] = v + a * h;
            let al = torque[q] * inv_inertia[q];
            let om = omega[q] + al * h;
            omega[q] = om;
            omega_pred[q] = om + al * h;
        }
    }
    m2
}

/// Open a step: half kick, drift, predicted velocities; walls move rigidly.
/// Also records the largest displacement since the last neighbour-list
/// build (`max_disp2`), so the broad phase need not scan the positions.
pub fn drift(st: &mut GrainStore, walls: &[(u8, DVec2, DVec2)], dt: f64) {
    let w = st.width;
    let track = st.x_ref.len() == st.len();
    let n = st.len();
    let mut m2 = {
        let GrainStore {
            pos,
            vel,
            vel_pred,
            force,
            omega,
            omega_pred,
            torque,
            inv_mass,
            inv_inertia,
            body,
            x_ref,
            ..
        } = &mut *st;
        let (force, torque, inv_mass, inv_inertia, body): (
            &[DVec2],
            &[f64],
            &[f64],
            &[f64],
            &[u8],
        ) = (force, torque, inv_mass, inv_inertia, body);
        let x_ref: &[DVec2] = x_ref;
        // one chunk of grains from slot `k0`; returns its largest displacement
        let run = |k0: usize,
                   pos: &mut [DVec2],
                   vel: &mut [DVec2],
                   vel_pred: &mut [DVec2],
                   omega: &mut [f64],
                   omega_pred: &mut [f64]| {
            drift_free(
                k0,
                pos,
                vel,
                vel_pred,
                omega,
                omega_pred,
                force,
                torque,
                inv_mass,
                inv_inertia,
                body,
                if track { x_ref } else { &[] },
                w,
                dt,
            )
        };
        let nt = rayon::current_num_threads();
        if nt > 1 && n >= 2 * INTEGRATE_CHUNK {
            let ch = n.div_ceil(nt).max(INTEGRATE_CHUNK);
            pos.par_chunks_mut(ch)
                .zip(vel.par_chunks_mut(ch))
                .zip(vel_pred.par_chunks_mut(ch))
                .zip(omega.par_chunks_mut(ch))
                .zip(omega_pred.par_chunks_mut(ch))
                .enumerate()
                .map(|(c, ((((p, v), vp), o), op))| run(c * ch, p, v, vp, o, op))
                .reduce(|| 0.0, f64::max)
        } else {
            run(0, pos, vel, vel_pred, omega, omega_pred)
        }
    };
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
    let GrainStore {
        vel,
        omega,
        force,
        torque,
        inv_mass,
        inv_inertia,
        body,
        ..
    } = st;
    let run = |k0: usize, vel: &mut [DVec2], omega: &mut [f64]| {
        let r = k0..k0 + vel.len();
        let grains = force[r.clone()]
            .iter()
            .zip(&torque[r.clone()])
            .zip(inv_mass[r.clone()].iter().zip(&inv_inertia[r.clone()]))
            .zip(&body[r]);
        for ((v, o), (((f, t), (im, ii)), b)) in vel.iter_mut().zip(omega.iter_mut()).zip(grains) {
            if *b == FREE {
                *v += *f * *im * h;
                *o += *t * *ii * h;
            }
        }
    };
    let nt = rayon::current_num_threads();
    if nt > 1 && vel.len() >= 2 * INTEGRATE_CHUNK {
        let ch = vel.len().div_ceil(nt).max(INTEGRATE_CHUNK);
        vel.par_chunks_mut(ch)
            .zip(omega.par_chunks_mut(ch))
            .enumerate()
            .for_each(|(c, (v, o))| run(c * ch, v, o));
    } else {
        run(0, vel, omega);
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

/// Velocity Verlet (always present).
pub struct IntegrationPlugin;
impl crate::plugin::SimPlugin for IntegrationPlugin {
    fn name(&self) -> String {
        "integration".into()
    }
    fn build(&self, b: &mut crate::plugin::SimBuilder) -> Result<(), crate::GrainsError> {
        use crate::schedule::StepSet;
        b.add_system(StepSet::Drift, drift_system);
        b.add_system(StepSet::Kick, kick_system);
        b.persist::<crate::store::GrainStore>("grains")?;
        b.persist::<crate::clock::Clock>("clock")?;
        Ok(())
    }
}
