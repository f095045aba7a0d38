//! The scenario's rigid bodies (`bodies: [...]`): their serde types and
//! their checks, each error on the dotted field (`bodies[0].shape.radius`)
//! with its line and column. The bodies themselves live in
//! [`crate::bodies`].

use super::types::{Anchor, Scenario};
use serde::{Deserialize, Serialize};

/// A rigid body: a shape, its mass, where it starts and how it moves.
///
/// ```ron
/// bodies: [(
///     name: "rod",
///     shape: Capsule(length: 5.0, radius: 0.5),
///     position: (20.0, 0.0),
///     anchor: Center,
///     motion: Applied(force: (2.0, 0.0)),
/// )],
/// ```
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    /// A name, for outputs (`bodies.csv`).
    #[serde(default)]
    pub name: String,
    /// The shape, in the body's own frame (its x axis along the body).
    pub shape: ShapeSpec,
    /// Where the shape's frame origin starts: x in the cell (wrapped into
    /// the period), z from the anchor, in d.
    #[serde(default)]
    pub position: (f64, f64),
    /// What the z of `position` is measured from (in the loose start: a
    /// free body moves with the packing from there, a fixed or imposed one
    /// follows the anchor's z).
    #[serde(default = "centre")]
    pub anchor: Anchor,
    /// Initial orientation: the angle of the body's x axis from the cell's
    /// x axis, in radians (counter-clockwise, x towards z).
    #[serde(default)]
    pub angle: f64,
    /// Mass per area (2D density); with neither `density` nor `mass`, the
    /// grains' density.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub density: Option<f64>,
    /// The mass itself (instead of `density`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<f64>,
    /// Moment of inertia about the centre of mass (with `mass`; without it,
    /// the uniform body's `mass × I/m`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia: Option<f64>,
    /// Initial velocity of the centre of mass (a free, applied or tethered
    /// body).
    #[serde(default)]
    pub velocity: (f64, f64),
    /// Initial angular velocity (a free, applied or tethered body).
    #[serde(default)]
    pub angular_velocity: f64,
    /// How the body moves.
    #[serde(default)]
    pub motion: MotionSpec,
}

fn centre() -> Anchor {
    Anchor::Center
}

/// A body's shape (parry2d shapes), in its own frame.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum ShapeSpec {
    /// A disk of radius `radius` centred on the origin.
    Ball {
        /// Radius, in d.
        radius: f64,
    },
    /// A rectangle centred on the origin.
    Cuboid {
        /// Half the sides along the body's x and z, in d.
        half_extents: (f64, f64),
    },
    /// A stadium along the body's x axis, centred on the origin: total
    /// length `length` tip to tip (≥ 2 radius), width 2 `radius`.
    Capsule {
        /// Tip-to-tip length, in d.
        length: f64,
        /// Radius of the caps (half the width), in d.
        radius: f64,
    },
    /// A convex polygon: its vertices in order (either sense), at least 3.
    Polygon {
        /// The vertices (x, z), in d.
        vertices: Vec<(f64, f64)>,
    },
    /// A union of the shapes above, each placed in the body's frame. Each
    /// part touches a grain on its own (overlapping parts push twice).
    Compound {
        /// The parts.
        parts: Vec<PartSpec>,
    },
}

/// One part of a [`ShapeSpec::Compound`].
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PartSpec {
    /// The part's shape (not itself a compound).
    pub shape: ShapeSpec,
    /// Its origin in the body's frame.
    #[serde(default)]
    pub position: (f64, f64),
    /// Its angle in the body's frame.
    #[serde(default)]
    pub angle: f64,
}

/// How a body moves.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub enum MotionSpec {
    /// Integrated with velocity Verlet under the grains' contact forces.
    #[default]
    Free,
    /// Does not move relative to its anchor: a body anchored to a wall
    /// follows that wall's z as the servo moves it (the compression
    /// included), one anchored to the centre follows the centre's z.
    Fixed,
    /// Moves at a constant velocity and angular velocity whatever the
    /// grains do (the work to hold it is booked as input), relative to its
    /// anchor's z motion as a fixed body.
    Imposed {
        /// Velocity of the centre of mass.
        #[serde(default)]
        velocity: (f64, f64),
        /// Angular velocity.
        #[serde(default)]
        angular_velocity: f64,
    },
    /// Free, with a constant force at the centre of mass and a constant torque.
    Applied {
        /// The force (x, z).
        #[serde(default)]
        force: (f64, f64),
        /// The torque.
        #[serde(default)]
        torque: f64,
    },
    /// Free, pulled by a linear spring (and dashpot) from its centre of mass
    /// to an anchor point that starts there and moves at `anchor_velocity`.
    Tethered {
        /// Spring constant k (force per length).
        stiffness: f64,
        /// Dashpot c on the velocity relative to the anchor.
        #[serde(default)]
        damping: f64,
        /// Velocity of the anchor point.
        #[serde(default)]
        anchor_velocity: (f64, f64),
    },
}

/// What validation needs to place the bodies: the cell and the grains.
pub(crate) struct BodyCheck<'a> {
    pub s: &'a Scenario,
    /// Half the estimated compressed gap (wall grain centre lines at ±).
    pub half_gap: f64,
    pub d_min: f64,
    pub d_max: f64,
    pub dt: f64,
    pub contact: crate::contact::ContactParams,
}

/// A finite pair.
fn finite2(v: (f64, f64)) -> bool {
    v.0.is_finite() && v.1.is_finite()
}

/// Check every body; `err(field, message)` makes the positioned error.
pub(crate) fn check_bodies(
    c: &BodyCheck,
    err: &dyn Fn(&str, String) -> crate::error::GrainsError,
) -> Result<(), crate::error::GrainsError> {
    use crate::bodies::shape::BodyShape;
    let s = c.s;
    if s.bodies.is_empty() {
        return Ok(());
    }
    if s.simple_shear.is_some() {
        return Err(err(
            "bodies",
            "must be empty in simple shear (bodies are placed relative to the walls, and the box has none)"
                .into(),
        ));
    }
    let mut boxes: Vec<(f64, f64, f64, f64)> = Vec::new();
    for (i, b) in s.bodies.iter().enumerate() {
        let base = format!("bodies[{i}]");
        let f = |n: &str| format!("{base}.{n}");
        let shape = BodyShape::from_spec(&b.shape).map_err(|(p, m)| {
            let field = if p.is_empty() {
                f("shape")
            } else {
                format!("{}.{p}", f("shape"))
            };
            err(&field, m)
        })?;
        if !finite2(b.position) {
            return Err(err(&f("position"), "must be finite".into()));
        }
        if !b.angle.is_finite() {
            return Err(err(&f("angle"), "must be finite".into()));
        }
        if !finite2(b.velocity) {
            return Err(err(&f("velocity"), "must be finite".into()));
        }
        if !b.angular_velocity.is_finite() {
            return Err(err(&f("angular_velocity"), "must be finite".into()));
        }
        let positive =
            |field: &str, v: f64| super::check_positive(v).map_err(|m| err(&f(field), m));
        if b.density.is_some() && b.mass.is_some() {
            return Err(err(
                &f("mass"),
                "give at most one of density and mass".into(),
            ));
        }
        if let Some(d) = b.density {
            positive("density", d)?;
        }
        if let Some(m) = b.mass {
            positive("mass", m)?;
        }
        if let Some(inertia) = b.inertia {
            if b.mass.is_none() {
                return Err(err(
                    &f("inertia"),
                    "is given with `mass` only (with a density, the shape fixes it)".into(),
                ));
            }
            positive("inertia", inertia)?;
        }
        match &b.motion {
            MotionSpec::Free | MotionSpec::Fixed => {}
            MotionSpec::Imposed {
                velocity,
                angular_velocity,
            } => {
                if !finite2(*velocity) {
                    return Err(err(&f("motion.velocity"), "must be finite".into()));
                }
                if !angular_velocity.is_finite() {
                    return Err(err(&f("motion.angular_velocity"), "must be finite".into()));
                }
            }
            MotionSpec::Applied { force, torque } => {
                if !finite2(*force) {
                    return Err(err(&f("motion.force"), "must be finite".into()));
                }
                if !torque.is_finite() {
                    return Err(err(&f("motion.torque"), "must be finite".into()));
                }
            }
            MotionSpec::Tethered {
                stiffness,
                damping,
                anchor_velocity,
            } => {
                positive("motion.stiffness", *stiffness)?;
                if !(damping.is_finite() && *damping >= 0.0) {
                    return Err(err(
                        &f("motion.damping"),
                        format!("must be a finite number >= 0, got {damping}"),
                    ));
                }
                if !finite2(*anchor_velocity) {
                    return Err(err(&f("motion.anchor_velocity"), "must be finite".into()));
                }
            }
        }
        let density = b.density.unwrap_or(s.grains.density);
        let (mass, inertia) = shape.mass_and_inertia(density, b.mass, b.inertia);
        if !(mass.is_finite() && mass > 0.0 && inertia.is_finite() && inertia > 0.0) {
            return Err(err(
                &f(if b.mass.is_some() { "mass" } else { "density" }),
                format!(
                    "gives a mass {mass:e} and inertia {inertia:e}: both must be finite and > 0"
                ),
            ));
        }
        // the periodic minimum image: the body and its candidate grains
        // within half the period
        let reach = shape.bounding_radius() + c.d_max + s.time.skin;
        if 2.0 * reach >= s.cell.width {
            return Err(err(
                &f("shape"),
                format!(
                    "reaches {reach:.3} d from its centre of mass with a grain and the skin: it must stay below half the cell width ({:.3})",
                    0.5 * s.cell.width
                ),
            ));
        }
        // the stability of its contacts: the lightest grain against the
        // body's smallest effective mass at its farthest point
        let m_min = s.grains.density * std::f64::consts::PI * c.d_min * c.d_min / 4.0;
        if !matches!(b.motion, MotionSpec::Fixed | MotionSpec::Imposed { .. }) {
            let rb = shape.bounding_radius();
            let inv = 1.0 / m_min + 1.0 / mass + rb * rb / inertia;
            let limit = c
                .contact
                .stability_limit_of(crate::contact::laws::PairGeometry {
                    meff: 1.0 / inv,
                    reff: 0.5 * c.d_min,
                });
            if c.dt >= limit && !s.time.allow_unstable {
                return Err(err(
                    &f(if b.mass.is_some() { "mass" } else { "density" }),
                    format!(
                        "makes the body so light that its contacts need dt < {limit:.4e} (dt = {:.4e}): make it heavier",
                        c.dt
                    ),
                ));
            }
        }
        // inside the compressed cell, clear of both walls' grains
        let (lo, hi) = shape.z_extent(b.angle);
        let z0 = match b.anchor {
            Anchor::Center => b.position.1,
            Anchor::BottomWall => -c.half_gap + b.position.1,
            Anchor::TopWall => c.half_gap + b.position.1,
        };
        let clear = c.half_gap - 0.5 * c.d_max;
        if z0 + lo < -clear {
            return Err(err(
                &f("position"),
                format!(
                    "puts the body across the bottom wall: its lowest point is {:.3} d from the cell centre, the wall's grains reach {:.3} (estimated compressed gap)",
                    z0 + lo,
                    -clear
                ),
            ));
        }
        if z0 + hi > clear {
            return Err(err(
                &f("position"),
                format!(
                    "puts the body across the top wall: its highest point is {:.3} d from the cell centre, the wall's grains reach {:.3} (estimated compressed gap)",
                    z0 + hi,
                    clear
                ),
            ));
        }
        let (xlo, xhi) = shape.x_extent(b.angle);
        let bx = (b.position.0 + xlo, b.position.0 + xhi, z0 + lo, z0 + hi);
        for (j, o) in boxes.iter().enumerate() {
            let w = s.cell.width;
            let dx = (0.5 * (bx.0 + bx.1) - 0.5 * (o.0 + o.1)).rem_euclid(w);
            let dx = dx.min(w - dx);
            let sep_x = 0.5 * ((bx.1 - bx.0) + (o.1 - o.0));
            let sep_z = 0.5 * ((bx.3 - bx.2) + (o.3 - o.2));
            let dz = (0.5 * (bx.2 + bx.3) - 0.5 * (o.2 + o.3)).abs();
            if dx < sep_x && dz < sep_z {
                return Err(err(
                    &f("position"),
                    format!(
                        "puts the body's bounding box across that of bodies[{j}]: bodies do not touch each other, keep them apart"
                    ),
                ));
            }
        }
        boxes.push(bx);
    }
    Ok(())
}
