//! Homogeneous simple shear without walls: a box periodic in x (length L)
//! and, through Lees–Edwards images, in z (height H), sheared at an imposed
//! rate γ̇ under an imposed normal stress P — the set-up of da Cruz et al.
//! 2005 and Peyneau & Roux 2008, and the reference of μ(I) that the paper
//! calls "calibrated in the simple shear case".
//!
//! * The copy of the box above is displaced along x by δ(t), δ̇ = γ̇ H, and
//!   moves at +γ̇ H relative to the box: a pair across the z boundary
//!   interacts with that image (the `LE` contact kernel, a monomorphised
//!   variant — the walled kernel is unchanged). Grains are wrapped into
//!   [0, H) at neighbour-list builds: crossing the top, x −= δ and
//!   u_x −= γ̇ H (the bottom the opposite), which leaves the velocity
//!   relative to the local affine flow unchanged.
//! * The height servo: ḣ/h = (σ_zz − P) / (τ_s (K + P)), clipped to
//!   ±`max_strain_rate`, with z rescaled affinely; σ_zz is the whole box's
//!   contact plus kinetic stress of the previous step and K its affine
//!   stiffness Σ k_n d_z⁴/|d|² / (LH), an upper bound of dσ_zz/dε_zz: a
//!   stress error relaxes in no less than τ_s however stiff the packing,
//!   and a loose packing (K → 0) compacts at the capped rate. A gain fixed
//!   in stress units cannot do both (K/P is ~10³–10⁴ dense, ~0 loose): it
//!   is either unstable dense or takes tens of strain units to compact.
//! * The neighbour list is rebuilt when 2 max|Δr| + |Δδ| + |ΔH| exceeds
//!   skin − range: the change of any pair's separation, images included,
//!   is bounded by it.
//!
//! The box measures itself (`observe`): μ = τ/σ_zz, φ, Z and I with block
//! errors, and the u_x(z) and φ(z) profiles.

pub mod observe;

use crate::broad_phase::{NeighborList, OPEN};
use crate::clock::{Clock, Phase};
use crate::contact::{
    ContactModel, ContactParams, Laws, LeImage, NormalLaw, TangentialLaw, WithLaws,
    compute_contacts_le,
};
use crate::error::GrainsError;
use crate::plugin::{SimBuilder, SimPlugin};
use crate::scenario::{Scenario, SimpleShearSpec};
use crate::schedule::StepSet;
use crate::store::{FREE, GrainInit, GrainStore};
use bevy_ecs::prelude::*;
use glam::DVec2;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

pub use observe::{SimpleShearSeries, SimpleShearSummary};

/// The imposed shear rate γ̇ = I √(P/ρ) / d of a simple-shear scenario.
pub fn gamma_dot(s: &Scenario, ss: &SimpleShearSpec) -> f64 {
    ss.inertial_number * (s.walls.pressure / s.grains.density).sqrt() / s.grains.diameter
}

/// The Lees–Edwards box: its height and image shift, the imposed rate and
/// pressure, the servo, and the stress of the last step. A resource, kept
/// in checkpoints under `lees_edwards`.
#[derive(Resource, Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LeBox {
    /// Box height H (the z period).
    pub height: f64,
    /// Image shift δ along x, in [−L/2, L/2).
    pub shift: f64,
    /// Imposed shear rate γ̇.
    pub gamma_dot: f64,
    /// Imposed normal stress P.
    pub pressure: f64,
    /// Servo relaxation time τ_s (time units).
    pub servo_time: f64,
    /// Largest |ḣ/h|, the compaction rate.
    pub max_strain_rate: f64,
    /// The strain at which σ_zz first reached P.
    pub compacted_at_strain: Option<f64>,
    /// Affine stiffness K = Σ k_n d_z⁴/|d|² / (LH) of the last step
    /// (reported: an upper bound of dσ_zz/dε_zz).
    pub stiffness: f64,
    /// ḣ/h of the last step.
    pub strain_rate: f64,
    /// σ_zz (contact + kinetic, compressive positive) of the last step.
    pub sigma_zz: f64,
    /// σ_xx of the last step.
    pub sigma_xx: f64,
    /// Shear stress τ = −σ_xz (the force per length along x that the
    /// material above a horizontal line exerts on that below) of the last step.
    pub tau: f64,
    /// The kinetic share of σ_zz.
    pub sigma_zz_kinetic: f64,
    /// The kinetic share of τ.
    pub tau_kinetic: f64,
    /// Height at the last neighbour-list build.
    pub ref_height: f64,
    /// Image shift at the last neighbour-list build.
    pub ref_shift: f64,
    /// Σ m Δu_x of the boundary crossings so far (the box's x momentum
    /// less this is conserved).
    pub wrap_momentum: f64,
    /// Boundary crossings so far.
    pub crossings: u64,
}

impl LeBox {
    /// A box of height `height` for the scenario's simple shear (`tc`: the
    /// binary contact time, the unit of the servo time).
    pub fn new(s: &Scenario, ss: &SimpleShearSpec, height: f64, tc: f64) -> Self {
        Self {
            height,
            shift: 0.0,
            gamma_dot: gamma_dot(s, ss),
            pressure: s.walls.pressure,
            servo_time: ss.servo_time * tc,
            max_strain_rate: ss.max_strain_rate,
            compacted_at_strain: None,
            stiffness: 0.0,
            strain_rate: 0.0,
            sigma_zz: 0.0,
            sigma_xx: 0.0,
            tau: 0.0,
            sigma_zz_kinetic: 0.0,
            tau_kinetic: 0.0,
            ref_height: height,
            ref_shift: 0.0,
            wrap_momentum: 0.0,
            crossings: 0,
        }
    }

    /// The image the contact kernel and the list use.
    pub fn image(&self) -> LeImage {
        LeImage {
            height: self.height,
            shift: self.shift,
            dvx: self.gamma_dot * self.height,
        }
    }

    /// The x velocity of the affine flow at height z: γ̇ (z − H/2).
    pub fn affine_vx(&self, z: f64) -> f64 {
        self.gamma_dot * (z - 0.5 * self.height)
    }
}

/// The loose start of a simple-shear box: a jittered hexagonal lattice
/// of pitch ≥ d_max (no overlap, the seam across z included) with the
/// affine velocity u_x = γ̇ (z − H/2); returns the grains and H.
pub fn loose_box(s: &Scenario, ss: &SimpleShearSpec) -> (Vec<GrainInit>, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
    let g = &s.grains;
    let p = g.polydispersity;
    let width = s.cell.width;
    let d_max = g.diameter * (1.0 + p);
    let mean_d2 = g.diameter * g.diameter * (1.0 + p * p / 3.0);
    let a0 = (PI * mean_d2 / (2.0 * 3f64.sqrt() * s.cell.initial_packing_fraction)).sqrt();
    let mut ncol = ((width / a0).floor() as usize).max(1);
    if width / (ncol as f64) < d_max && !s.cell.allow_overlaps {
        ncol = ((width / d_max).floor() as usize).max(1);
    }
    let a = width / ncol as f64;
    let h = a * 3f64.sqrt() / 2.0;
    let nrow = g.count.div_ceil(ncol);
    // the top row and the image of the bottom row are a apart in z
    let height = nrow as f64 * h + (a - h);
    let gd = gamma_dot(s, ss);
    let mut sites: Vec<usize> = (0..nrow * ncol).collect();
    for k in (1..sites.len()).rev() {
        let j = rng.random_range(0..=k);
        sites.swap(k, j);
    }
    let mut grains = Vec::with_capacity(g.count);
    for &site in &sites[..g.count] {
        let (r, c) = (site / ncol, site % ncol);
        let d = g.diameter * (1.0 - p + 2.0 * p * rng.random::<f64>());
        let rad = 0.5 * (a - d).max(0.0) * rng.random::<f64>().sqrt();
        let ang = 2.0 * PI * rng.random::<f64>();
        let shift = if r % 2 == 1 { 0.5 * a } else { 0.0 };
        let z = 0.5 * a + r as f64 * h + rad * ang.sin();
        grains.push(GrainInit {
            pos: DVec2::new((c as f64 + 0.5) * a + shift + rad * ang.cos(), z),
            vel: DVec2::new(gd * (z - 0.5 * height), 0.0),
            omega: 0.0,
            radius: 0.5 * d,
            mass: g.density * PI * d * d / 4.0,
            body: FREE,
        });
    }
    (grains, height)
}

/// The built-in plugins of a simple-shear scenario, in build order.
pub fn plugins(s: &Scenario, contact: &ContactParams) -> Vec<Box<dyn SimPlugin>> {
    let ss = s.simple_shear.clone().expect("a simple-shear scenario");
    let frictional = contact.frictional();
    vec![
        Box::new(crate::integrate::IntegrationPlugin),
        Box::new(LeesEdwardsPlugin {
            spec: ss.clone(),
            frictional,
        }),
        Box::new(observe::SimpleShearSeriesPlugin(ss)),
    ]
}

/// The Lees–Edwards box: image shift and height servo, the periodic-z
/// neighbour list, the LE contact kernel, and the box stress.
pub struct LeesEdwardsPlugin {
    /// The scenario's simple-shear section.
    pub spec: SimpleShearSpec,
    /// Whether the contact law has friction.
    pub frictional: bool,
}

impl SimPlugin for LeesEdwardsPlugin {
    fn name(&self) -> String {
        "lees_edwards".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        let (_, height) = loose_box(b.scenario, &self.spec);
        b.insert_resource(LeBox::new(b.scenario, &self.spec, height, b.derived.tc));
        // shearing from the first step: there is no wall preparation
        b.world.resource_mut::<Clock>().phase = Phase::Warmup;
        {
            let mut list = b.world.resource_mut::<NeighborList>();
            list.keep_history = self.frictional;
            // the build's first list is not periodic in z
            list.dirty = true;
        }
        b.add_system(StepSet::Drift, le_box_system);
        b.add_system(StepSet::Broad, le_broad_phase_system);
        let prm = *b.world.resource::<ContactParams>();
        crate::contact::laws::dispatch(&prm.normal, &prm.tangential, LeContacts(&mut *b));
        b.add_system(StepSet::Kick, le_stress_system);
        b.persist::<NeighborList>("neighbor_list")?;
        b.persist::<LeBox>("lees_edwards")?;
        Ok(())
    }
}

/// After the drift (set `Drift`): the image shift advances by γ̇ H dt, the
/// height follows the servo with z rescaled affinely, the strain by γ̇ dt.
pub fn le_box_system(
    mut store: ResMut<GrainStore>,
    mut b: ResMut<LeBox>,
    mut clock: ResMut<Clock>,
) {
    let dt = clock.dt;
    let w = store.width;
    b.shift += b.gamma_dot * b.height * dt;
    if b.shift >= 0.5 * w {
        b.shift -= w;
    } else if b.shift < -0.5 * w {
        b.shift += w;
    }
    if b.compacted_at_strain.is_none() && b.sigma_zz >= b.pressure {
        b.compacted_at_strain = Some(clock.strain);
    }
    let rate = ((b.sigma_zz - b.pressure) / (b.servo_time * (b.stiffness + b.pressure)))
        .clamp(-b.max_strain_rate, b.max_strain_rate);
    b.strain_rate = rate;
    let f = 1.0 + rate * dt;
    b.height *= f;
    for p in store.pos.iter_mut() {
        p.y *= f;
    }
    clock.strain += b.gamma_dot * dt;
}

/// Wrap every grain into the primary box (z in [0, H), x in [0, L)),
/// applying the Lees–Edwards jump to x and u_x at each crossing.
fn wrap_into_box(store: &mut GrainStore, b: &mut LeBox) {
    let (h, shift, dv, w) = (b.height, b.shift, b.gamma_dot * b.height, store.width);
    let GrainStore {
        pos,
        vel,
        vel_pred,
        mass,
        ..
    } = store;
    for k in 0..pos.len() {
        let mut p = pos[k];
        let mut jumps = 0i64;
        while p.y >= h {
            p.y -= h;
            p.x -= shift;
            jumps -= 1;
        }
        while p.y < 0.0 {
            p.y += h;
            p.x += shift;
            jumps += 1;
        }
        if jumps != 0 {
            let du = jumps as f64 * dv;
            vel[k].x += du;
            vel_pred[k].x += du;
            b.wrap_momentum += mass[k] * du;
            b.crossings += jumps.unsigned_abs();
            p.x = p.x.rem_euclid(w);
            if p.x >= w {
                p.x = 0.0;
            }
            pos[k] = p;
        }
    }
}

/// The neighbour list of the Lees–Edwards box (set `Broad`): rebuilt, after
/// wrapping the grains into the box, when 2 max|Δr| + |Δδ| + |ΔH| since the
/// last build exceeds skin − range.
pub fn le_broad_phase_system(
    mut store: ResMut<GrainStore>,
    mut list: ResMut<NeighborList>,
    mut b: ResMut<LeBox>,
) {
    store.max_disp2 = None;
    let needs = list.dirty || store.x_ref.len() != store.len() || {
        let m2 = store
            .pos
            .iter()
            .zip(&store.x_ref)
            .map(|(&p, &r)| store.min_image(p - r).length_squared())
            .fold(0.0, f64::max);
        let w = store.width;
        let mut ds = (b.shift - b.ref_shift).abs();
        if ds > 0.5 * w {
            ds = w - ds;
        }
        2.0 * m2.sqrt() + ds + (b.height - b.ref_height).abs() > list.skin - list.range
    };
    if needs {
        wrap_into_box(&mut store, &mut b);
        list.rebuild_le(&mut store, b.image());
        b.ref_height = b.height;
        b.ref_shift = b.shift;
    }
}

/// Insert the [`ContactModel`] of the laws and schedule their LE kernel.
struct LeContacts<'a, 'w>(&'a mut SimBuilder<'w>);

impl WithLaws for LeContacts<'_, '_> {
    type Out = ();
    fn run<N: NormalLaw, T: TangentialLaw>(self, laws: Laws<N, T>) {
        self.0.world.insert_resource(ContactModel::new(laws));
        self.0
            .add_system(StepSet::Contacts, le_contact_system::<N, T>);
    }
}

/// Contact forces in the Lees–Edwards box (set `Contacts`).
pub fn le_contact_system<N: NormalLaw, T: TangentialLaw>(
    mut store: ResMut<GrainStore>,
    mut list: ResMut<NeighborList>,
    mut model: ResMut<ContactModel<N, T>>,
    clock: Res<Clock>,
    b: Res<LeBox>,
) {
    compute_contacts_le(&mut store, &mut list, &mut model, clock.dt, b.image());
}

/// The box stress σ = (1/LH) [Σ_contacts −f_i ⊗ d_ij + Σ_grains m v' ⊗ v']
/// (compressive positive, v' the velocity less the affine flow), after the
/// closing kick (set `Kick`): what the servo and the observer read.
pub fn le_stress_system(
    store: Res<GrainStore>,
    list: Res<NeighborList>,
    params: Res<ContactParams>,
    mut b: ResMut<LeBox>,
) {
    let (sxx, szz, tau, szz_k, tau_k, k) = box_stress(&store, &list, &b, params.kn);
    b.stiffness = k;
    b.sigma_xx = sxx;
    b.sigma_zz = szz;
    b.tau = tau;
    b.sigma_zz_kinetic = szz_k;
    b.tau_kinetic = tau_k;
}

/// σ_xx, σ_zz, τ = −σ_xz, the kinetic shares of σ_zz and τ, and the
/// affine stiffness K (normal stiffness `kn`) of the box (see
/// [`le_stress_system`]), summed in slot order.
pub fn box_stress(
    store: &GrainStore,
    list: &NeighborList,
    b: &LeBox,
    kn: f64,
) -> (f64, f64, f64, f64, f64, f64) {
    let img = b.image();
    let w = store.width;
    let (mut sxx, mut szz, mut tau, mut stiff) = (0.0, 0.0, 0.0, 0.0);
    for (k, p) in list.pairs.iter().enumerate() {
        if list.state[k] == OPEN {
            continue;
        }
        let (i, j) = (p.i as usize, p.j as usize);
        let (d, _) = img.nearest(store.pos[j] - store.pos[i], w);
        let f = list.out[k].f;
        sxx -= f.x * d.x;
        szz -= f.y * d.y;
        tau += f.x * d.y;
        let d2z = d.y * d.y;
        stiff += kn * d2z * d2z / d.length_squared();
    }
    let (mut kxx, mut kzz, mut ktau) = (0.0, 0.0, 0.0);
    for k in 0..store.len() {
        let m = store.mass[k];
        let v = store.vel[k] - DVec2::new(b.affine_vx(store.pos[k].y), 0.0);
        kxx += m * v.x * v.x;
        kzz += m * v.y * v.y;
        ktau -= m * v.x * v.y;
    }
    let a = w * b.height;
    (
        (sxx + kxx) / a,
        (szz + kzz) / a,
        (tau + ktau) / a,
        kzz / a,
        ktau / a,
        stiff / a,
    )
}
