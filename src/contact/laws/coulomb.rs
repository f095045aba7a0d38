//! The tangential spring with Coulomb's cap: an elastic spring `k_t` whose
//! elongation is kept per contact, rotated into the current tangent plane each
//! step, and capped by Coulomb's `|f_t| ≤ μ_p f_n` (the spring is shortened to
//! the cap while sliding). [`Coulomb`] has a constant `k_t`; other laws
//! (Mindlin's) reuse the same spring with a stiffness that depends on
//! the overlap. [`Frictionless`] is the law without tangential force.
//! The disk–disk kernel keeps the spring as a scalar along the tangent
//! ([`tangential_spring`]: the same model, without the rotation's square
//! root and division); the grain–body and grain–wall-segment contacts keep
//! it as a vector ([`tangential_force`]).

use super::{
    LawError, LawInput, NormalModel, PairGeometry, TangentialEntry, TangentialLaw, TangentialModel,
};

/// The name-table entry: `tangential: "coulomb"` (the default), with
/// k_t = `tangential_ratio` × the normal law's stiffness at the reference
/// force (k_n itself for the linear law).
pub const ENTRY: TangentialEntry = TangentialEntry {
    name: "coulomb",
    fields: &["tangential_ratio"],
    resolve,
};

fn resolve(i: &LawInput, normal: &NormalModel) -> Result<TangentialModel, LawError> {
    let (mu, ratio) = (i.spec.friction, i.spec.tangential_ratio);
    if !(mu > 0.0 && ratio > 0.0) {
        return Ok(TangentialModel::Frictionless(Frictionless));
    }
    let kn = super::normal_stiffness(normal, i.mean_pair, i.force);
    Ok(TangentialModel::Coulomb(Coulomb { kt: ratio * kn, mu }))
}
use glam::DVec2;

/// A constant tangential stiffness k_t with Coulomb coefficient μ_p.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coulomb {
    /// Tangential stiffness k_t.
    pub kt: f64,
    /// Coulomb coefficient μ_p.
    pub mu: f64,
}

impl TangentialLaw for Coulomb {
    const FRICTION: bool = true;
    type Pair = ();

    #[inline(always)]
    fn pair(&self, _g: PairGeometry) {}

    #[inline(always)]
    fn stiffness(&self, _: &(), _delta: f64) -> f64 {
        self.kt
    }

    #[inline(always)]
    fn friction(&self) -> f64 {
        self.mu
    }

    #[inline(always)]
    fn energy_term(&self, _kt: f64, s2: f64) -> f64 {
        s2
    }

    #[inline(always)]
    fn energy_of_sum(&self, sum: f64) -> f64 {
        self.kt * sum
    }

    fn stiffness_at(&self, _g: PairGeometry, _delta: f64) -> f64 {
        self.kt
    }
}

/// No tangential force: the frictionless law (μ_p = 0 or k_t = 0); its
/// kernel contains no tangential code and keeps no spring history.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Frictionless;

impl TangentialLaw for Frictionless {
    const FRICTION: bool = false;
    type Pair = ();

    #[inline(always)]
    fn pair(&self, _g: PairGeometry) {}

    #[inline(always)]
    fn stiffness(&self, _: &(), _delta: f64) -> f64 {
        0.0
    }

    #[inline(always)]
    fn friction(&self) -> f64 {
        0.0
    }

    #[inline(always)]
    fn energy_term(&self, _kt: f64, _s2: f64) -> f64 {
        0.0
    }

    #[inline(always)]
    fn energy_of_sum(&self, sum: f64) -> f64 {
        sum
    }

    fn stiffness_at(&self, _g: PairGeometry, _delta: f64) -> f64 {
        0.0
    }
}

/// The spring of a disk–disk contact kept as a scalar `s` along the tangent
/// `t = perp(n)` (the spring is `s t`): in 2D the vector spring of
/// [`tangential_force`], rotated into the new tangent and rescaled to its
/// length, is exactly `±|s| t` (the sign flips only if the tangent turned
/// by more than a right angle in one step), so the scalar is the same model
/// without the square root and division of the rotation. Advances `s` by
/// the tangential relative velocity `vt = v_rel·t` over `dt` and returns the
/// tangential force on the first grain along `t` (the force is that times
/// `t`, its torque coefficient `n × f_t` that value itself), whether the
/// contact slides, and the slip's energy loss this step, as
/// [`tangential_force`].
#[inline(always)]
pub fn tangential_spring(
    s: &mut f64,
    vt: f64,
    dt: f64,
    kt: f64,
    mu: f64,
    fn_mag: f64,
) -> (f64, bool, f64) {
    let s0 = *s;
    *s += vt * dt;
    let ft = -kt * *s;
    let cap = mu * fn_mag;
    if ft.abs() > cap {
        let ft = cap.copysign(ft);
        *s = if kt > 0.0 { -ft / kt } else { 0.0 };
        let lost = 0.5 * kt * ((s0 + *s) * vt * dt - (*s * *s - s0 * s0));
        (ft, true, lost)
    } else {
        (ft, false, 0.0)
    }
}

/// Advance the spring `s` by the tangential relative velocity `vt` over `dt`
/// and return the tangential force on the first grain, whether the contact
/// slides, and the energy the slip dissipated this step: the trapezoidal
/// work of the spring force on the tangential displacement minus the change
/// of the spring's energy, `k_t ½(s₀ + s)·v_t dt − ½ k_t (|s|² − |s₀|²)`,
/// which is exactly zero while the contact sticks.
#[inline(always)]
pub fn tangential_force(
    s: &mut DVec2,
    n: DVec2,
    vt: DVec2,
    dt: f64,
    kt: f64,
    mu: f64,
    fn_mag: f64,
) -> (DVec2, bool, f64) {
    // keep the spring in the tangent plane, preserving its length
    let len2 = s.length_squared();
    if len2 > 0.0 {
        let proj = *s - s.dot(n) * n;
        let pl2 = proj.length_squared();
        *s = if pl2 > 0.0 {
            proj * (len2 / pl2).sqrt()
        } else {
            DVec2::ZERO
        };
    }
    let s0 = *s;
    *s += vt * dt;
    let mut ft = -kt * *s;
    let cap = mu * fn_mag;
    let f2 = ft.length_squared();
    if f2 > cap * cap {
        ft *= if f2 > 0.0 { cap / f2.sqrt() } else { 0.0 };
        *s = if kt > 0.0 { -ft / kt } else { DVec2::ZERO };
        let lost = 0.5 * kt * ((s0 + *s).dot(vt) * dt - (s.length_squared() - s0.length_squared()));
        (ft, true, lost)
    } else {
        (ft, false, 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The scalar spring along the tangent is the vector spring of
    /// [`tangential_force`] (rotated into the tangent, length kept), to
    /// rounding: same force, sliding verdict and slip loss, over many
    /// steps of a contact whose normal turns, sticking and sliding.
    #[test]
    fn the_scalar_spring_is_the_vector_spring() {
        let (dt, kt, mu) = (1e-3, 5e3, 0.4);
        let (mut s_vec, mut s) = (DVec2::ZERO, 0.0);
        let mut slid = 0;
        for step in 0..4000 {
            let a = 0.37 + 0.002 * step as f64;
            let n = DVec2::new(a.cos(), a.sin());
            let t = DVec2::new(-n.y, n.x);
            let x = step as f64 * 0.013;
            // a relative velocity with a normal part the scalar never sees
            let vrel = (2.0 * x.sin() + 0.3) * t + 0.7 * x.cos() * n;
            let vt = vrel - vrel.dot(n) * n;
            let fn_mag = 20.0 + 15.0 * (0.7 * x).sin();
            let (fv, sv, lv) = tangential_force(&mut s_vec, n, vt, dt, kt, mu, fn_mag);
            let (f, sl, l) = tangential_spring(&mut s, vrel.dot(t), dt, kt, mu, fn_mag);
            assert_eq!(sv, sl, "step {step}");
            slid += sl as u32;
            assert!(
                (fv - f * t).length() <= 1e-9 * fn_mag,
                "step {step}: {fv} against {}",
                f * t
            );
            assert!((s_vec - s * t).length() <= 1e-12, "step {step}");
            assert!(
                (lv - l).abs() <= 1e-12 * (1.0 + lv.abs()),
                "step {step}: {lv} against {l}"
            );
        }
        assert!(slid > 100 && slid < 3900, "slid {slid} of 4000 steps");
    }
}
