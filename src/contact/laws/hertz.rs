//! Hertz's normal law with Tsuji's damping (LAMMPS `granular`:
//! `hertz/material` with `damping tsuji`; Tsuji, Tanaka & Ishida, Powder
//! Technol. 1992), cut at zero so that contacts never attract:
//!
//! `f_n = max(0, k δ^{3/2} + η δ^{1/4} δ̇)`, `k = 4/3 E* √R*`,
//! `η = α √(m_eff k)`,
//!
//! with the effective modulus `E* = E / (2 (1 − ν²))` of two grains of the
//! same material and the pair's effective radius R* and mass m_eff. As in
//! LAMMPS' 2D granular styles, disks use the 3D (sphere) formulas.
//!
//! Tsuji's form makes the collision scale-free: in units of the elastic
//! maximum overlap `δ₀ = (5 m_eff v²/(4 k))^{2/5}` and of `δ₀/v`, the
//! overlap obeys `x'' = −5/4 x^{3/2} − α √(5/4) x^{1/4} x'` whatever the
//! pair and the impact speed v, so the restitution depends on α alone.
//! grains integrates that equation (with the no-tension cut) and solves
//! for α, so every pair and every wall contact has exactly the requested
//! e, at any speed, as the linear law does.

use super::{LawError, LawInput, NormalEntry, NormalLaw, NormalModel, PairGeometry};

/// The name-table entry: `normal: "hertz"`, with Young's modulus
/// E = `young_modulus` · P_w / d̄ and Poisson's ratio `poisson_ratio`.
pub const ENTRY: NormalEntry = NormalEntry {
    name: "hertz",
    fields: &["young_modulus", "poisson_ratio"],
    resolve,
};

fn resolve(i: &LawInput) -> Result<NormalModel, LawError> {
    let e = super::required("young_modulus", i.spec.young_modulus, "hertz")?;
    let nu = super::poisson(i.spec.poisson_ratio, "hertz")?;
    let young = e * i.pressure / i.diameter;
    Hertz::new(young / (2.0 * (1.0 - nu * nu)), i.spec.restitution)
        .map(NormalModel::Hertz)
        .map_err(|m| ("restitution", m))
}

/// Hertz's law: effective modulus E* and Tsuji's damping constant α.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hertz {
    /// Effective modulus E* (force per length² in 3D; here force per
    /// length per length^{1/2}·length^{3/2}, i.e. P_w/d̄ units).
    pub e_star: f64,
    /// Tsuji's damping constant α (η = α √(m_eff k)).
    pub alpha: f64,
    /// Contact duration of the calibrated collision in units of δ₀/v.
    pub duration: f64,
}

/// A pair's constants: `k = 4/3 E* √R*` and `η = α √(m_eff k)`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct HertzPair {
    /// Spring constant k (f = k δ^{3/2}).
    pub k: f64,
    /// Dashpot constant η (f = η δ^{1/4} δ̇).
    pub eta: f64,
}

impl Hertz {
    /// The law of effective modulus `e_star` realising restitution `e`.
    pub fn new(e_star: f64, e: f64) -> Result<Self, String> {
        let alpha = alpha_for_restitution(e)?;
        let duration = scaled_collision(alpha, true).1;
        Ok(Self {
            e_star,
            alpha,
            duration,
        })
    }

    /// The spring constant k = 4/3 E* √R* of a pair.
    #[inline(always)]
    fn k(&self, g: PairGeometry) -> f64 {
        4.0 / 3.0 * self.e_star * g.reff.sqrt()
    }
}

impl NormalLaw for Hertz {
    type Pair = HertzPair;

    #[inline(always)]
    fn pair(&self, g: PairGeometry) -> HertzPair {
        let k = self.k(g);
        HertzPair {
            k,
            eta: self.alpha * (g.meff * k).sqrt(),
        }
    }

    #[inline(always)]
    fn force(&self, p: &HertzPair, delta: f64, vn: f64) -> f64 {
        let s = delta.sqrt();
        (p.k * delta * s + p.eta * s.sqrt() * vn).max(0.0)
    }

    /// `(4/5) k δ^{5/2}`: twice `∫ k δ^{3/2} dδ`.
    #[inline(always)]
    fn energy_term(&self, p: &HertzPair, delta: f64) -> f64 {
        0.8 * p.k * delta * delta * delta.sqrt()
    }

    #[inline(always)]
    fn energy_of_sum(&self, sum: f64) -> f64 {
        sum
    }

    /// `τ(α) δ₀/v`; elastic, `τ = 2.9432` and `t_c = 2.868 (m²/(R* E*² v))^{1/5}`.
    fn contact_time(&self, g: PairGeometry, v: f64) -> f64 {
        let d0 = (1.25 * g.meff * v * v / self.k(g)).powf(0.4);
        self.duration * d0 / v
    }

    /// `dF/dδ = 3/2 k δ^{1/2}` at the overlap of `force`.
    fn stiffness_at(&self, g: PairGeometry, force: f64) -> f64 {
        1.5 * self.k(g) * self.overlap_at(g, force).sqrt()
    }

    /// The damped normal mode linearised at the overlap of `force`:
    /// `2(√(1+ζ²) − ζ)/ω` with `ω² = (dF/dδ)/m_eff` and
    /// `ζ = η δ^{1/4} / (2 √(m_eff dF/dδ))`.
    fn stability_limit(&self, g: PairGeometry, force: f64) -> f64 {
        let p = self.pair(g);
        let delta = self.overlap_at(g, force);
        let kt = 1.5 * p.k * delta.sqrt();
        let c = p.eta * delta.sqrt().sqrt();
        let w = (kt / g.meff).sqrt();
        let z = c / (2.0 * (kt * g.meff).sqrt());
        2.0 * ((1.0 + z * z).sqrt() - z) / w
    }

    fn overlap_at(&self, g: PairGeometry, force: f64) -> f64 {
        (force / self.k(g)).powf(2.0 / 3.0)
    }

    fn damping_constant(&self) -> f64 {
        self.alpha
    }
}

/// Steps per unit of scaled time of [`scaled_collision`]: the realised e
/// changes by < 1e-9 from 2000 to 4000 (measured at α = 0.1 … 3).
const STEPS_PER_UNIT: f64 = 4000.0;

/// The scaled collision `x'' = −5/4 x^{3/2} − α √(5/4) x^{1/4} x'`,
/// `x(0) = 0`, `x'(0) = 1`, integrated by RK4 until the force
/// `5/4 x^{3/2} + α √(5/4) x^{1/4} x'` reaches zero (`cut`, the no-tension
/// law) or the overlap does (without the cut, the force may attract at the
/// end). Returns (restitution −x' at the end, duration in units of δ₀/v).
pub fn scaled_collision(alpha: f64, cut: bool) -> (f64, f64) {
    let c = alpha * 1.25f64.sqrt();
    let acc = |x: f64, v: f64| {
        let x = x.max(0.0);
        let s = x.sqrt();
        -(1.25 * x * s + c * s.sqrt() * v)
    };
    let force = |x: f64, v: f64| -acc(x, v);
    let h = 1.0 / STEPS_PER_UNIT;
    let (mut x, mut v, mut t) = (0.0f64, 1.0f64, 0.0f64);
    // the end of a collision that never turns back (infinite damping) is
    // not reached: 1e3 units is far beyond any calibrated α's duration
    for _ in 0..(1000.0 * STEPS_PER_UNIT) as usize {
        let (k1x, k1v) = (v, acc(x, v));
        let (k2x, k2v) = (v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v));
        let (k3x, k3v) = (v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v));
        let (k4x, k4v) = (v + h * k3v, acc(x + h * k3x, v + h * k3v));
        let nx = x + h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        let nv = v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        if v < 0.0 {
            // ends within this step: interpolate linearly to the crossing
            // of the overlap (the force ∝ x^{3/2} has no slope there), or
            // of the force where the cut ends the contact at x > 0
            let (a, b) = if nx <= 0.0 {
                (x, nx)
            } else if cut {
                (force(x, v), force(nx, nv))
            } else {
                (1.0, 1.0)
            };
            if b <= 0.0 {
                let f = a / (a - b);
                return (-(v + f * (nv - v)), t + f * h);
            }
        }
        (x, v, t) = (nx, nv, t + h);
    }
    (0.0, t)
}

/// Tsuji's α whose no-tension collision has restitution `e` (bisection
/// on [`scaled_collision`]). Errors for e outside (0, 1].
pub fn alpha_for_restitution(e: f64) -> Result<f64, String> {
    if !(e > 0.0 && e <= 1.0) {
        return Err(format!(
            "must be in (0, 1], got {e} (e = 0 would need an infinite dashpot; use e.g. 0.01)"
        ));
    }
    if e == 1.0 {
        return Ok(0.0);
    }
    let (mut lo, mut hi) = (1e-8f64.ln(), 1e2f64.ln());
    if scaled_collision(hi.exp(), true).0 > e {
        return Err(format!(
            "{e} is below the smallest restitution representable"
        ));
    }
    // 1e-12 relative in α: far below the integration's error
    while hi - lo > 1e-12 {
        let mid = 0.5 * (lo + hi);
        if scaled_collision(mid.exp(), true).0 > e {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok((0.5 * (lo + hi)).exp())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The elastic collision against its closed form: duration
    /// `2 ∫₀¹ dx/√(1 − x^{5/2}) = (4/5) Γ(2/5) Γ(1/2)/Γ(9/10) = 2.9432752`
    /// (to 1e-6: the RK4 error at this step is ~1e-12), which is the
    /// literature's `t_c = 2.868 (m²/(R E*² v))^{1/5}` (τ (15/16)^{2/5}),
    /// and e = 1.
    #[test]
    fn elastic_collision_has_hertz_duration() {
        let (e, tau) = scaled_collision(0.0, true);
        assert!((e - 1.0).abs() < 1e-9, "e = {e}");
        assert!((tau - 2.943_275_184).abs() < 1e-6, "τ = {tau}");
        assert!((tau * (15.0f64 / 16.0).powf(0.4) - 2.868).abs() < 1e-3);
    }

    /// The calibration inverts; without the no-tension cut, e(α) is the
    /// relation LIGGGHTS documents for `gran model hertz`,
    /// `α = √5 |β|` with `β = ln e/√(ln²e + π²)` (measured: within 1e-5;
    /// tolerance 1e-4), and LAMMPS' fit for `damping tsuji`, α(e) =
    /// 1.2728 − 4.2783 e + 11.087 e² − 22.348 e³ + 27.467 e⁴ − 18.022 e⁵ +
    /// 4.8218 e⁶, reproduces it with α = √2 × the fit (measured: within
    /// 6e-4, the fit's accuracy; tolerance 2e-3). The cut matters: at the
    /// α of e = 0.1 without it, the no-tension contact realises 0.25.
    #[test]
    fn calibration_inverts_and_matches_the_literature() {
        for e in [0.05, 0.1, 0.5, 0.9, 0.99] {
            let a = alpha_for_restitution(e).unwrap();
            let got = scaled_collision(a, true).0;
            assert!((got - e).abs() < 1e-9, "e = {e}: {got}");
        }
        for e in [0.1f64, 0.3, 0.5, 0.7, 0.9] {
            let l = e.ln();
            let a = 5f64.sqrt() * (-l / (l * l + std::f64::consts::PI.powi(2)).sqrt());
            let got = scaled_collision(a, false).0;
            assert!((got - e).abs() < 1e-4, "e = {e}: α = {a} gives {got}");
            let fit = 1.2728 - 4.2783 * e + 11.087 * e.powi(2) - 22.348 * e.powi(3)
                + 27.467 * e.powi(4)
                - 18.022 * e.powi(5)
                + 4.8218 * e.powi(6);
            let got_fit = scaled_collision(2f64.sqrt() * fit, false).0;
            eprintln!(
                "e = {e}: √5|β| = {a:.4} → {got:.6}; √2 fit = {:.4} → {got_fit:.5}",
                2f64.sqrt() * fit
            );
            assert!(
                (got_fit - e).abs() < 2e-3,
                "e = {e}: √2 × fit gives {got_fit}"
            );
            if e == 0.1 {
                let cut = scaled_collision(a, true).0;
                assert!(cut > 0.2, "the cut raises e: {cut}");
            }
        }
        assert!(alpha_for_restitution(0.0).is_err());
    }
}
