//! A wall profile's geometry: one period of a polyline in the wall's frame
//! (x along the wall, h towards the grains), built from a
//! [`WallProfile`] and checked, and the exact contact of a disk with one
//! of its segments.
//!
//! Segment k runs from vertex k to vertex k + 1 (the last one to vertex 0
//! moved by the width). The grains are on its left (h up when the segment
//! points along +x). A segment owns its interior; a vertex belongs to the
//! segment it starts, and only a convex vertex (a peak towards the grains)
//! is a contact of its own, for a disk centre in its Voronoi wedge (past the
//! end of the segment before, before the start of the segment after): a
//! disk on a flat stretch or in a valley touches the segments' interiors,
//! one contact per face, and a disk over a peak the vertex, never two
//! features for one contact point.

use crate::scenario::WallProfile;
use glam::DVec2;

/// A profile error: the field below the profile (empty for the profile
/// itself) and the message.
pub type ProfileError = (String, String);

/// One period of a wall's profile, ready for the contact loop.
#[derive(Debug, Clone, Default)]
pub struct ProfileGeometry {
    /// The cell's width (the period).
    pub width: f64,
    /// Start vertex of each segment (wall frame, mean line at h = 0).
    pub start: Vec<DVec2>,
    /// Each segment's vector (end − start).
    pub edge: Vec<DVec2>,
    /// 1/|edge|².
    pub inv_len2: Vec<f64>,
    /// Each segment's unit normal towards the grains (its left).
    pub normal: Vec<DVec2>,
    /// Whether the vertex a segment starts at is convex (a peak).
    pub convex_start: Vec<bool>,
    /// x of each segment's midpoint (the image of a grain is taken nearest it).
    pub mid_x: Vec<f64>,
    /// Each segment's bounding box (lower corner).
    pub lo: Vec<DVec2>,
    /// Each segment's bounding box (upper corner).
    pub hi: Vec<DVec2>,
    /// Largest height of the profile.
    pub h_max: f64,
    /// Smallest height of the profile.
    pub h_min: f64,
}

/// Where a disk touches a profile: the normal towards the disk (wall
/// frame) and the overlap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileTouch {
    /// Unit normal from the profile towards the disk's centre.
    pub n: DVec2,
    /// Overlap δ > 0.
    pub delta: f64,
}

fn finite_positive(field: &str, v: f64) -> Result<(), ProfileError> {
    crate::scenario::check_positive(v).map_err(|m| (field.into(), m))
}

/// The most segments a profile may have over the width (the candidate
/// listing visits each for every grain near the wall).
pub const MAX_SEGMENTS: usize = 100_000;

/// The most vertices a polyline may list (its crossing check compares
/// every pair of segments).
pub const MAX_POLYLINE_POINTS: usize = 4096;

/// An amplitude: finite, > 0, and at most the width (a taller wall is not
/// a rough wall but a channel).
fn amplitude_ok(a: f64, width: f64) -> Result<(), ProfileError> {
    finite_positive("amplitude", a)?;
    if a > width {
        return Err((
            "amplitude".into(),
            format!("is {a}: at most the cell's width {width}"),
        ));
    }
    Ok(())
}

/// The number of wavelengths in the width, if λ divides it.
fn periods(wavelength: f64, width: f64) -> Result<usize, ProfileError> {
    finite_positive("wavelength", wavelength)?;
    let m = width / wavelength;
    let k = m.round();
    if k < 1.0 || (m - k).abs() > 1e-9 * m.max(1.0) {
        return Err((
            "wavelength".into(),
            format!(
                "must divide the cell's width {width} (the profile is periodic with the cell): {width}/{wavelength} = {m} is not a whole number"
            ),
        ));
    }
    Ok(k as usize)
}

/// Whether segments ab and cd cross or touch (closed segments).
fn segments_meet(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> bool {
    let o = |p: DVec2, q: DVec2, r: DVec2| (q - p).perp_dot(r - p);
    let on = |p: DVec2, q: DVec2, r: DVec2| {
        r.x >= p.x.min(q.x) && r.x <= p.x.max(q.x) && r.y >= p.y.min(q.y) && r.y <= p.y.max(q.y)
    };
    let (d1, d2, d3, d4) = (o(c, d, a), o(c, d, b), o(a, b, c), o(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && on(c, d, a))
        || (d2 == 0.0 && on(c, d, b))
        || (d3 == 0.0 && on(a, b, c))
        || (d4 == 0.0 && on(a, b, d))
}

impl ProfileGeometry {
    /// The geometry of `p` in a cell of `width`, for the bottom wall or
    /// the top one (a sawtooth's vertical faces face the way its wall moves
    /// at V > 0: +x on the top wall, −x on the bottom one); `None` for
    /// `Grains`.
    pub fn from_spec(
        p: &WallProfile,
        width: f64,
        bottom: bool,
    ) -> Result<Option<Self>, ProfileError> {
        let pts: Vec<DVec2> = match p {
            WallProfile::Grains => return Ok(None),
            WallProfile::Flat => vec![DVec2::ZERO],
            WallProfile::Sinusoid {
                amplitude,
                wavelength,
                segments,
            } => {
                amplitude_ok(*amplitude, width)?;
                let m = periods(*wavelength, width)?;
                if *segments < 4 {
                    return Err((
                        "segments".into(),
                        format!("must be at least 4 chords per wavelength, got {segments}"),
                    ));
                }
                let n = m.saturating_mul(*segments as usize);
                if n > MAX_SEGMENTS {
                    return Err((
                        if m > MAX_SEGMENTS / 4 {
                            "wavelength"
                        } else {
                            "segments"
                        }
                        .into(),
                        format!(
                            "makes {m} wavelengths of {segments} chords, {n} segments: at most {MAX_SEGMENTS}"
                        ),
                    ));
                }
                (0..n)
                    .map(|j| {
                        let x = j as f64 * width / n as f64;
                        let phase = 2.0 * std::f64::consts::PI * (j % *segments as usize) as f64
                            / *segments as f64;
                        DVec2::new(x, amplitude * phase.sin())
                    })
                    .collect()
            }
            WallProfile::Sawtooth {
                amplitude,
                wavelength,
            } => {
                amplitude_ok(*amplitude, width)?;
                let m = periods(*wavelength, width)?;
                if m.saturating_mul(2) > MAX_SEGMENTS {
                    return Err((
                        "wavelength".into(),
                        format!(
                            "makes {m} teeth, {} segments: at most {MAX_SEGMENTS}",
                            m.saturating_mul(2)
                        ),
                    ));
                }
                let lam = width / m as f64;
                (0..m)
                    .flat_map(|k| {
                        let x = k as f64 * lam;
                        let (a, b) = if bottom {
                            (-*amplitude, *amplitude)
                        } else {
                            (*amplitude, -*amplitude)
                        };
                        [DVec2::new(x, a), DVec2::new(x, b)]
                    })
                    .collect()
            }
            WallProfile::Polyline { points } => polyline_points(points, width)?,
        };
        Ok(Some(Self::from_points(pts, width)))
    }

    /// The geometry of one period's vertices (checked), its mean line
    /// moved to h = 0.
    fn from_points(mut pts: Vec<DVec2>, width: f64) -> Self {
        let n = pts.len();
        let next = |pts: &[DVec2], k: usize| {
            if k + 1 < n {
                pts[k + 1]
            } else {
                pts[0] + DVec2::new(width, 0.0)
            }
        };
        // the mean line: the area under the line per width (signed, so an
        // overhang counts as it should)
        let area: f64 = (0..n)
            .map(|k| {
                let (a, b) = (pts[k], next(&pts, k));
                0.5 * (a.y + b.y) * (b.x - a.x)
            })
            .sum();
        let mean = area / width;
        if mean != 0.0 {
            for p in &mut pts {
                p.y -= mean;
            }
        }
        let mut g = ProfileGeometry {
            width,
            h_max: f64::NEG_INFINITY,
            h_min: f64::INFINITY,
            ..Default::default()
        };
        for k in 0..n {
            let (a, b) = (pts[k], next(&pts, k));
            let e = b - a;
            g.start.push(a);
            g.edge.push(e);
            g.inv_len2.push(1.0 / e.length_squared());
            g.normal.push(e.perp() / e.length());
            g.mid_x.push(0.5 * (a.x + b.x));
            g.lo.push(a.min(b));
            g.hi.push(a.max(b));
            g.h_max = g.h_max.max(a.y);
            g.h_min = g.h_min.min(a.y);
        }
        for k in 0..n {
            let prev = g.edge[(k + n - 1) % n];
            // a right turn (seen with the grains on the left) is a peak
            g.convex_start.push(prev.perp_dot(g.edge[k]) < 0.0);
        }
        g
    }

    /// Number of segments in one period.
    pub fn len(&self) -> usize {
        self.start.len()
    }

    /// Whether the profile has no segment (never, once built).
    pub fn is_empty(&self) -> bool {
        self.start.is_empty()
    }

    /// `c` (x in [0, width)) moved by a whole number of widths to the
    /// image nearest segment `k` (whose midpoint is within a width of
    /// [0, width), so one move is enough).
    #[inline(always)]
    pub fn image(&self, k: usize, c: DVec2) -> DVec2 {
        let w = self.width;
        let dx = c.x - self.mid_x[k];
        let x = if dx > 0.5 * w {
            c.x - w
        } else if dx < -0.5 * w {
            c.x + w
        } else {
            c.x
        };
        DVec2::new(x, c.y)
    }

    /// Distance from `c` (x in [0, width)) to segment `k` (its nearest image).
    #[inline]
    pub fn distance(&self, k: usize, c: DVec2) -> f64 {
        let d = self.image(k, c) - self.start[k];
        let t = (d.dot(self.edge[k]) * self.inv_len2[k]).clamp(0.0, 1.0);
        (d - t * self.edge[k]).length()
    }

    /// Where a disk of radius `r` centred at `c` (wall frame, any x)
    /// overlaps segment `k`'s interior or its start vertex, if it does.
    #[inline]
    pub fn touch(&self, k: usize, c: DVec2, r: f64) -> Option<ProfileTouch> {
        let ci = self.image(k, c);
        let d = ci - self.start[k];
        let t = d.dot(self.edge[k]) * self.inv_len2[k];
        if t >= 1.0 {
            return None;
        }
        if t >= 0.0 {
            let n = self.normal[k];
            let sd = d.dot(n);
            return (sd < r && sd > -r).then_some(ProfileTouch { n, delta: r - sd });
        }
        if !self.convex_start[k] {
            return None;
        }
        let p = if k == 0 { self.len() - 1 } else { k - 1 };
        let cp = self.image(p, c);
        let tp = (cp - self.start[p]).dot(self.edge[p]) * self.inv_len2[p];
        if tp < 1.0 {
            return None;
        }
        let dist = d.length();
        (dist < r && dist > 0.0).then(|| ProfileTouch {
            n: d / dist,
            delta: r - dist,
        })
    }

    /// The profile's vertices over the periods covering [x0, x0 + span],
    /// in the wall frame (for outlines).
    pub fn outline(&self, x0: f64, span: f64) -> Vec<DVec2> {
        let w = self.width;
        let first = (x0 / w).floor() as i64 - 1;
        let last = ((x0 + span) / w).ceil() as i64;
        let mut v = Vec::new();
        for p in first..=last {
            for s in &self.start {
                v.push(*s + DVec2::new(p as f64 * w, 0.0));
            }
        }
        v.push(self.start[0] + DVec2::new((last + 1) as f64 * w, 0.0));
        v
    }
}

/// A polyline's vertices, checked: finite, x in [0, width) (a closing
/// vertex at x = width equal to the first moved by the width dropped), at
/// least 2, no zero-length segment, each segment at most half the width
/// wide, no fold-back and no crossing (with the neighbouring periods).
fn polyline_points(points: &[(f64, f64)], width: f64) -> Result<Vec<DVec2>, ProfileError> {
    if points.len() > MAX_POLYLINE_POINTS {
        return Err((
            "points".into(),
            format!(
                "lists {} vertices: at most {MAX_POLYLINE_POINTS} (a finer line is a Sinusoid)",
                points.len()
            ),
        ));
    }
    if let Some(k) = points
        .iter()
        .position(|p| !(p.0.is_finite() && p.1.is_finite()))
    {
        return Err((format!("points[{k}]"), "must be finite".into()));
    }
    if let Some(k) = points.iter().position(|p| p.1.abs() > width) {
        return Err((
            format!("points[{k}]"),
            format!(
                "has h = {}: heights are at most the cell's width {width} from the reference line",
                points[k].1
            ),
        ));
    }
    let mut pts: Vec<DVec2> = points.iter().map(|p| DVec2::new(p.0, p.1)).collect();
    if pts.len() >= 2 {
        let (first, last) = (pts[0], pts[pts.len() - 1]);
        if last.x == width {
            if (last.y - first.y).abs() > 1e-12 * (1.0 + first.y.abs()) || first.x != 0.0 {
                return Err((
                    format!("points[{}]", pts.len() - 1),
                    format!(
                        "is not periodic: a vertex at x = width must repeat the first one moved by the width, ({}, {}), got ({}, {})",
                        first.x + width,
                        first.y,
                        last.x,
                        last.y
                    ),
                ));
            }
            pts.pop();
        }
    }
    if let Some(k) = pts.iter().position(|p| !(p.x >= 0.0 && p.x < width)) {
        return Err((
            format!("points[{k}]"),
            format!(
                "has x = {}: one period's vertices have x in [0, {width}) (the period closes itself)",
                pts[k].x
            ),
        ));
    }
    let n = pts.len();
    if n < 2 {
        return Err((
            "points".into(),
            format!("needs at least 2 vertices in one period, got {n} (a flat wall is `Flat`)"),
        ));
    }
    let seg = |k: usize| {
        let a = pts[k];
        let b = if k + 1 < n {
            pts[k + 1]
        } else {
            pts[0] + DVec2::new(width, 0.0)
        };
        (a, b)
    };
    let scale = width.max(pts.iter().map(|p| p.y.abs()).fold(0.0, f64::max));
    for k in 0..n {
        let (a, b) = seg(k);
        if (b - a).length() <= 1e-9 * scale {
            return Err((
                format!("points[{}]", (k + 1) % n),
                "repeats the vertex before it (a segment of zero length)".into(),
            ));
        }
        if (b.x - a.x).abs() > 0.5 * width {
            return Err((
                format!("points[{k}]"),
                format!(
                    "starts a segment {} wide in x: each segment spans at most half the width ({}); add vertices",
                    (b.x - a.x).abs(),
                    0.5 * width
                ),
            ));
        }
    }
    // adjacent segments must not fold back onto each other
    for k in 0..n {
        let (a, b) = seg(k);
        let (_, c) = seg((k + 1) % n);
        let c = if k + 1 == n {
            c + DVec2::new(width, 0.0)
        } else {
            c
        };
        let (e1, e2) = (b - a, c - b);
        if e1.perp_dot(e2).abs() <= 1e-12 * e1.length() * e2.length() && e1.dot(e2) < 0.0 {
            return Err((
                format!("points[{}]", (k + 1) % n),
                "folds the line back onto itself".into(),
            ));
        }
    }
    // no two non-adjacent segments meet, in this period or with the
    // neighbouring ones
    let adjacent = |i: usize, j: usize, shift: i64| {
        (shift == 0 && j == i + 1)
            || (shift == 1 && i == n - 1 && j == 0)
            || (shift == -1 && i == 0 && j == n - 1)
    };
    for i in 0..n {
        let (a, b) = seg(i);
        for shift in [-1i64, 0, 1] {
            for j in 0..n {
                if (shift == 0 && j <= i) || adjacent(i, j, shift) {
                    continue;
                }
                let (c, d) = seg(j);
                let off = DVec2::new(shift as f64 * width, 0.0);
                if segments_meet(a, b, c + off, d + off) {
                    return Err((
                        format!("points[{i}]"),
                        format!(
                            "starts a segment that crosses the one from points[{j}]{}: the line must not cross itself",
                            if shift == 0 {
                                ""
                            } else {
                                " (in the next period)"
                            }
                        ),
                    ));
                }
            }
        }
    }
    Ok(pts)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn geo(p: WallProfile) -> ProfileGeometry {
        ProfileGeometry::from_spec(&p, 8.0, true).unwrap().unwrap()
    }

    #[test]
    fn a_disk_on_a_flat_wall_touches_anywhere_once() {
        let g = geo(WallProfile::Flat);
        assert_eq!(g.len(), 1);
        for x in [0.0, 1e-9, 3.0, 7.999_999] {
            let t = g.touch(0, DVec2::new(x, 0.4), 0.5).unwrap();
            assert_eq!(t.n, DVec2::Y);
            assert!((t.delta - 0.1).abs() < 1e-12);
        }
    }

    #[test]
    fn a_disk_over_a_peak_touches_the_vertex_once_and_in_a_valley_both_faces() {
        // a triangle wave: peak at x = 2, valleys at 0 and 4
        let p = WallProfile::Polyline {
            points: vec![(0.0, 0.0), (2.0, 1.0), (4.0, 0.0), (6.0, 1.0)],
        };
        let g = geo(p);
        let count = |c: DVec2| (0..g.len()).filter_map(|k| g.touch(k, c, 0.5)).count();
        // right above the peak (h = 1 − mean 0.5 = 0.5)
        assert_eq!(count(DVec2::new(2.0, 0.5 + 0.45)), 1);
        // in the valley at x = 4 (and across the period at x = 0)
        assert_eq!(count(DVec2::new(4.0, -0.5 + 0.5)), 2);
        assert_eq!(count(DVec2::new(0.0, -0.5 + 0.5)), 2);
        assert_eq!(count(DVec2::new(7.99, -0.5 + 0.5)), 2);
    }

    #[test]
    fn bad_polylines_are_refused() {
        let e = |pts: Vec<(f64, f64)>| {
            ProfileGeometry::from_spec(&WallProfile::Polyline { points: pts }, 8.0, true)
                .unwrap_err()
        };
        assert_eq!(e(vec![(0.0, 0.0)]).0, "points");
        assert_eq!(e(vec![(0.0, 0.0), (9.0, 1.0)]).0, "points[1]");
        assert_eq!(e(vec![(0.0, 0.0), (4.0, 1.0), (8.0, 1.0)]).0, "points[2]");
        // a bow tie: 0→(3,1)→(1,1)... crosses
        let (f, _) = e(vec![
            (0.0, 0.0),
            (3.0, 2.0),
            (3.0, 0.0),
            (1.0, 2.0),
            (5.0, 1.0),
        ]);
        assert!(f.starts_with("points["), "{f}");
    }
}
