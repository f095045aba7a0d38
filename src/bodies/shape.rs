//! A body's shape: parry2d shapes (ball, cuboid, capsule, convex polygon)
//! placed in the body's frame, a compound being several of them. parry
//! gives the mass properties and, for the ball, the cuboid and the capsule,
//! the exact projection of a point onto the shape (its concrete
//! [`PointQuery`] impls, statically dispatched); parry's projection onto a
//! convex polygon goes through GJK, so the polygon's is an exact loop over
//! its edges here.

use crate::scenario::ShapeSpec;
use glam::DVec2;
use parry2d_f64::mass_properties::MassProperties;
use parry2d_f64::math::Pose;
use parry2d_f64::query::PointQuery;
use parry2d_f64::shape::{Ball, Capsule, ConvexPolygon, Cuboid};

/// One convex part's geometry.
#[derive(Debug, Clone)]
pub enum PartKind {
    /// A disk.
    Ball(Ball),
    /// A rectangle centred on the part's origin.
    Cuboid(Cuboid),
    /// A stadium along the part's x axis.
    Capsule(Capsule),
    /// A convex polygon, counter-clockwise.
    Polygon(ConvexPolygon),
}

/// One part of a body: its geometry and its pose in the body's frame.
#[derive(Debug, Clone)]
pub struct Part {
    /// The geometry in the part's frame.
    pub kind: PartKind,
    /// The part's origin in the body's frame.
    pub offset: DVec2,
    /// (cos, sin) of the part's angle in the body's frame.
    pub rot: DVec2,
}

/// Where a disk touches a part: the unit normal out of the part towards
/// the disk's centre, the overlap, and the part's radius of curvature
/// there (infinite on a flat side or a corner).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Touch {
    /// Unit normal from the part towards the disk, in the frame of the query.
    pub n: DVec2,
    /// Overlap δ > 0.
    pub delta: f64,
    /// Radius of curvature of the part at the contact.
    pub curvature_radius: f64,
}

/// A body's shape: its parts in the body's frame.
#[derive(Debug, Clone)]
pub struct BodyShape {
    /// The parts.
    pub parts: Vec<Part>,
}

/// Rotate `v` by (cos, sin) `r`.
#[inline(always)]
pub fn rotate(r: DVec2, v: DVec2) -> DVec2 {
    DVec2::new(r.x * v.x - r.y * v.y, r.y * v.x + r.x * v.y)
}

/// Rotate `v` by the inverse of (cos, sin) `r`.
#[inline(always)]
pub fn unrotate(r: DVec2, v: DVec2) -> DVec2 {
    DVec2::new(r.x * v.x + r.y * v.y, -r.y * v.x + r.x * v.y)
}

/// A shape error: the path below `shape` (empty for the shape itself) and
/// the message.
pub type ShapeError = (String, String);

fn positive(field: &str, v: f64) -> Result<(), ShapeError> {
    crate::scenario::check_positive(v).map_err(|m| (field.into(), m))
}

impl PartKind {
    fn from_spec(s: &ShapeSpec) -> Result<Self, ShapeError> {
        match s {
            ShapeSpec::Ball { radius } => {
                positive("radius", *radius)?;
                Ok(PartKind::Ball(Ball::new(*radius)))
            }
            ShapeSpec::Cuboid { half_extents } => {
                if !(half_extents.0.is_finite()
                    && half_extents.1.is_finite()
                    && half_extents.0 > 0.0
                    && half_extents.1 > 0.0)
                {
                    return Err((
                        "half_extents".into(),
                        format!("must be two finite numbers > 0, got {half_extents:?}"),
                    ));
                }
                Ok(PartKind::Cuboid(Cuboid::new(DVec2::new(
                    half_extents.0,
                    half_extents.1,
                ))))
            }
            ShapeSpec::Capsule { length, radius } => {
                positive("radius", *radius)?;
                positive("length", *length)?;
                if *length < 2.0 * radius {
                    return Err((
                        "length".into(),
                        format!(
                            "is the tip-to-tip length: at least 2 radius = {}, got {length}",
                            2.0 * radius
                        ),
                    ));
                }
                Ok(PartKind::Capsule(Capsule::new_x(
                    0.5 * length - radius,
                    *radius,
                )))
            }
            ShapeSpec::Polygon { vertices } => {
                if vertices.len() < 3 {
                    return Err((
                        "vertices".into(),
                        format!("needs at least 3 vertices, got {}", vertices.len()),
                    ));
                }
                if let Some(k) = vertices
                    .iter()
                    .position(|v| !(v.0.is_finite() && v.1.is_finite()))
                {
                    return Err((format!("vertices[{k}]"), "must be finite".into()));
                }
                let mut p: Vec<DVec2> = vertices.iter().map(|v| DVec2::new(v.0, v.1)).collect();
                let n = p.len();
                let area2: f64 = (0..n).map(|k| p[k].perp_dot(p[(k + 1) % n])).sum();
                let scale = p.iter().map(|v| v.length_squared()).fold(0.0, f64::max);
                if area2.abs() <= 1e-12 * scale {
                    return Err(("vertices".into(), "encloses no area".into()));
                }
                if area2 < 0.0 {
                    p.reverse();
                }
                // strictly convex: every turn to the left
                for k in 0..n {
                    let (a, b, c) = (p[k], p[(k + 1) % n], p[(k + 2) % n]);
                    if (b - a).perp_dot(c - b) <= 1e-12 * scale {
                        // the vertex at the turn, in the order written
                        let at = if area2 < 0.0 {
                            n - 1 - (k + 1) % n
                        } else {
                            (k + 1) % n
                        };
                        return Err((
                            format!("vertices[{at}]"),
                            "makes the polygon non-convex (or three vertices collinear): give a convex polygon, or a Compound of convex parts".into(),
                        ));
                    }
                }
                ConvexPolygon::from_convex_polyline_unmodified(p)
                    .map(PartKind::Polygon)
                    .ok_or(("vertices".into(), "is not a polygon".into()))
            }
            ShapeSpec::Compound { .. } => Err((
                String::new(),
                "a compound's part cannot itself be a compound".into(),
            )),
        }
    }

    /// Mass properties at `density`, in the part's frame.
    fn mass_properties(&self, density: f64) -> MassProperties {
        match self {
            PartKind::Ball(b) => MassProperties::from_ball(density, b.radius),
            PartKind::Cuboid(c) => MassProperties::from_cuboid(density, c.half_extents),
            PartKind::Capsule(c) => {
                MassProperties::from_capsule(density, c.segment.a, c.segment.b, c.radius)
            }
            PartKind::Polygon(p) => MassProperties::from_convex_polygon(density, p.points()),
        }
    }

    /// Points whose hull, grown by the returned radius, is the part.
    fn support(&self) -> (Vec<DVec2>, f64) {
        match self {
            PartKind::Ball(b) => (vec![DVec2::ZERO], b.radius),
            PartKind::Cuboid(c) => {
                let h = c.half_extents;
                (
                    vec![
                        DVec2::new(-h.x, -h.y),
                        DVec2::new(h.x, -h.y),
                        DVec2::new(h.x, h.y),
                        DVec2::new(-h.x, h.y),
                    ],
                    0.0,
                )
            }
            PartKind::Capsule(c) => (vec![c.segment.a, c.segment.b], c.radius),
            PartKind::Polygon(p) => (p.points().to_vec(), 0.0),
        }
    }

    /// Where a disk of radius `r` centred at `c` (part frame) overlaps the
    /// part, if it does.
    #[inline]
    fn touch(&self, c: DVec2, r: f64) -> Option<Touch> {
        let (q, inside, curv) = match self {
            PartKind::Ball(b) => {
                let p = b.project_local_point(c, false);
                (p.point, p.is_inside, b.radius)
            }
            PartKind::Cuboid(b) => {
                let p = b.project_local_point(c, false);
                (p.point, p.is_inside, f64::INFINITY)
            }
            PartKind::Capsule(b) => {
                let p = b.project_local_point(c, false);
                let h = b.half_height();
                let curv = if c.x.abs() <= h {
                    f64::INFINITY
                } else {
                    b.radius
                };
                (p.point, p.is_inside, curv)
            }
            PartKind::Polygon(p) => {
                let (q, inside) = project_polygon(p, c);
                (q, inside, f64::INFINITY)
            }
        };
        let d = c - q;
        let dist = d.length();
        let (n, delta) = if dist > 0.0 {
            if inside {
                (-d / dist, r + dist)
            } else {
                (d / dist, r - dist)
            }
        } else {
            // the centre on the boundary: the normal away from the part's origin
            (c.try_normalize().unwrap_or(DVec2::Y), r)
        };
        (delta > 0.0).then_some(Touch {
            n,
            delta,
            curvature_radius: curv,
        })
    }
}

/// The point of a counter-clockwise convex polygon's boundary nearest `c`,
/// and whether `c` is inside: exact, one pass over the edges.
fn project_polygon(p: &ConvexPolygon, c: DVec2) -> (DVec2, bool) {
    let pts = p.points();
    let nrm = p.normals();
    let n = pts.len();
    // inside iff behind every edge; then the nearest edge is the one with
    // the largest (least negative) signed distance
    let mut best_sd = f64::NEG_INFINITY;
    let mut best_k = 0;
    for k in 0..n {
        let sd = (c - pts[k]).dot(nrm[k]);
        if sd > best_sd {
            best_sd = sd;
            best_k = k;
        }
    }
    if best_sd <= 0.0 {
        return (c - best_sd * nrm[best_k], true);
    }
    // outside: the nearest point over the edges
    let mut best = DVec2::ZERO;
    let mut best_d2 = f64::INFINITY;
    for k in 0..n {
        let (a, b) = (pts[k], pts[(k + 1) % n]);
        let e = b - a;
        let t = ((c - a).dot(e) / e.length_squared()).clamp(0.0, 1.0);
        let q = a + t * e;
        let d2 = (c - q).length_squared();
        if d2 < best_d2 {
            best_d2 = d2;
            best = q;
        }
    }
    (best, false)
}

impl BodyShape {
    /// The shape a scenario declares, in the declared frame.
    pub fn from_spec(s: &ShapeSpec) -> Result<Self, ShapeError> {
        let one = |k: PartKind| Part {
            kind: k,
            offset: DVec2::ZERO,
            rot: DVec2::X,
        };
        match s {
            ShapeSpec::Compound { parts } => {
                if parts.is_empty() {
                    return Err(("parts".into(), "needs at least one part".into()));
                }
                let mut v = Vec::new();
                for (k, p) in parts.iter().enumerate() {
                    let at = |(f, m): ShapeError| {
                        let sub = if f.is_empty() {
                            format!("parts[{k}].shape")
                        } else {
                            format!("parts[{k}].shape.{f}")
                        };
                        (sub, m)
                    };
                    let kind = PartKind::from_spec(&p.shape).map_err(at)?;
                    if !(p.position.0.is_finite() && p.position.1.is_finite()) {
                        return Err((format!("parts[{k}].position"), "must be finite".into()));
                    }
                    if !p.angle.is_finite() {
                        return Err((format!("parts[{k}].angle"), "must be finite".into()));
                    }
                    v.push(Part {
                        kind,
                        offset: DVec2::new(p.position.0, p.position.1),
                        rot: DVec2::new(p.angle.cos(), p.angle.sin()),
                    });
                }
                Ok(Self { parts: v })
            }
            s => Ok(Self {
                parts: vec![one(PartKind::from_spec(s)?)],
            }),
        }
    }

    /// Mass properties at `density`, in the body's frame.
    fn mass_properties(&self, density: f64) -> MassProperties {
        let mut total = MassProperties::new(DVec2::ZERO, 0.0, 0.0);
        for p in &self.parts {
            let pose = Pose::new(p.offset, p.rot.y.atan2(p.rot.x));
            total += p.kind.mass_properties(density).transform_by(&pose);
        }
        total
    }

    /// The centre of mass (the area centroid) in this shape's frame.
    pub fn centroid(&self) -> DVec2 {
        self.mass_properties(1.0).local_com
    }

    /// Mass and moment of inertia about the centre of mass: uniform at
    /// `density`, or the given `mass` (and `inertia`, else the uniform
    /// body's I/m times `mass`).
    pub fn mass_and_inertia(
        &self,
        density: f64,
        mass: Option<f64>,
        inertia: Option<f64>,
    ) -> (f64, f64) {
        let mp = self.mass_properties(1.0);
        let (m1, i1) = (mp.mass(), mp.principal_inertia());
        match mass {
            Some(m) => (m, inertia.unwrap_or(m * i1 / m1)),
            None => (density * m1, density * i1),
        }
    }

    /// The same shape with its frame's origin moved to `origin`.
    pub fn shifted(&self, origin: DVec2) -> Self {
        Self {
            parts: self
                .parts
                .iter()
                .map(|p| Part {
                    offset: p.offset - origin,
                    ..p.clone()
                })
                .collect(),
        }
    }

    /// Each part's support points in the body frame and their radius.
    fn supports(&self) -> impl Iterator<Item = (Vec<DVec2>, f64)> + '_ {
        self.parts.iter().map(|p| {
            let (pts, r) = p.kind.support();
            (
                pts.into_iter()
                    .map(|q| p.offset + rotate(p.rot, q))
                    .collect(),
                r,
            )
        })
    }

    /// Largest distance of the shape from its frame's origin.
    pub fn bounding_radius(&self) -> f64 {
        self.supports()
            .flat_map(|(pts, r)| pts.into_iter().map(move |q| q.length() + r))
            .fold(0.0, f64::max)
    }

    /// The z range of the shape turned by `angle`, from its origin.
    pub fn z_extent(&self, angle: f64) -> (f64, f64) {
        let a = part_aabb_all(self, DVec2::new(angle.cos(), angle.sin()));
        (a.0.y, a.1.y)
    }

    /// The x range of the shape turned by `angle`, from its origin.
    pub fn x_extent(&self, angle: f64) -> (f64, f64) {
        let a = part_aabb_all(self, DVec2::new(angle.cos(), angle.sin()));
        (a.0.x, a.1.x)
    }

    /// The bounding box of part `k` when the body is turned by (cos, sin)
    /// `rot`, relative to the body's origin.
    pub fn part_aabb(&self, k: usize, rot: DVec2) -> (DVec2, DVec2) {
        let p = &self.parts[k];
        let (pts, r) = p.kind.support();
        let mut lo = DVec2::splat(f64::INFINITY);
        let mut hi = DVec2::splat(f64::NEG_INFINITY);
        for q in pts {
            let w = rotate(rot, p.offset + rotate(p.rot, q));
            lo = lo.min(w);
            hi = hi.max(w);
        }
        (lo - DVec2::splat(r), hi + DVec2::splat(r))
    }

    /// Where a disk of radius `r` at `c` (relative to the body's origin, in
    /// the cell's axes, the body turned by `rot`) overlaps part `k`: the
    /// normal in the cell's axes.
    #[inline]
    pub fn touch(&self, k: usize, rot: DVec2, c: DVec2, r: f64) -> Option<Touch> {
        let p = &self.parts[k];
        let body = unrotate(rot, c);
        let local = unrotate(p.rot, body - p.offset);
        p.kind.touch(local, r).map(|t| Touch {
            n: rotate(rot, rotate(p.rot, t.n)),
            ..t
        })
    }

    /// The outline of the shape turned by `rot`, relative to its origin:
    /// one closed polyline per part (curves as `segments` chords per
    /// half turn), for the snapshots.
    pub fn outline(&self, rot: DVec2, segments: usize) -> Vec<Vec<DVec2>> {
        let arc = |c: DVec2, r: f64, a0: f64, a1: f64, out: &mut Vec<DVec2>| {
            for s in 0..=segments {
                let a = a0 + (a1 - a0) * s as f64 / segments as f64;
                out.push(c + r * DVec2::new(a.cos(), a.sin()));
            }
        };
        self.parts
            .iter()
            .map(|p| {
                let mut v = Vec::new();
                match &p.kind {
                    PartKind::Ball(b) => {
                        arc(DVec2::ZERO, b.radius, 0.0, std::f64::consts::PI, &mut v);
                        arc(
                            DVec2::ZERO,
                            b.radius,
                            std::f64::consts::PI,
                            2.0 * std::f64::consts::PI,
                            &mut v,
                        );
                        v.pop();
                    }
                    PartKind::Cuboid(_) | PartKind::Polygon(_) => v = p.kind.support().0,
                    PartKind::Capsule(c) => {
                        let h = c.half_height();
                        let pi = std::f64::consts::PI;
                        arc(DVec2::new(h, 0.0), c.radius, -0.5 * pi, 0.5 * pi, &mut v);
                        arc(DVec2::new(-h, 0.0), c.radius, 0.5 * pi, 1.5 * pi, &mut v);
                    }
                }
                v.into_iter()
                    .map(|q| rotate(rot, p.offset + rotate(p.rot, q)))
                    .collect()
            })
            .collect()
    }
}

fn part_aabb_all(s: &BodyShape, rot: DVec2) -> (DVec2, DVec2) {
    let mut lo = DVec2::splat(f64::INFINITY);
    let mut hi = DVec2::splat(f64::NEG_INFINITY);
    for k in 0..s.parts.len() {
        let (a, b) = s.part_aabb(k, rot);
        lo = lo.min(a);
        hi = hi.max(b);
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// parry's mass properties of a rectangle and the polygon projection.
    #[test]
    fn mass_and_projection() {
        let s = BodyShape::from_spec(&ShapeSpec::Cuboid {
            half_extents: (2.0, 0.5),
        })
        .unwrap();
        let (m, i) = s.mass_and_inertia(1.0, None, None);
        assert!((m - 4.0).abs() < 1e-12);
        // I = m (a² + b²)/12 with sides 4 and 1
        assert!((i - 4.0 * 17.0 / 12.0).abs() < 1e-9, "{i}");
        let p = BodyShape::from_spec(&ShapeSpec::Polygon {
            vertices: vec![(-2.0, -0.5), (-2.0, 0.5), (2.0, 0.5), (2.0, -0.5)],
        })
        .unwrap();
        let (mp, ip) = p.mass_and_inertia(1.0, None, None);
        assert!((mp - m).abs() < 1e-12 && (ip - i).abs() < 1e-9);
        for c in [
            DVec2::new(0.3, 0.9),
            DVec2::new(0.3, 0.2),
            DVec2::new(2.3, 0.7),
            DVec2::new(-1.9, -0.1),
        ] {
            let a = s.touch(0, DVec2::X, c, 0.5);
            let b = p.touch(0, DVec2::X, c, 0.5);
            assert_eq!(a.is_some(), b.is_some(), "{c}");
            if let (Some(a), Some(b)) = (a, b) {
                assert!((a.n - b.n).length() < 1e-12 && (a.delta - b.delta).abs() < 1e-12);
            }
        }
        assert!(
            BodyShape::from_spec(&ShapeSpec::Polygon {
                vertices: vec![(0.0, 0.0), (2.0, 0.0), (0.5, 0.5), (0.0, 2.0)],
            })
            .is_err()
        );
    }
}
