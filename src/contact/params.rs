//! Contact-law constants derived from the scenario: stiffnesses, the damping
//! ratio that realises the requested restitution, the binary contact time and
//! the integrator's stability limit.
//!
//! The normal force is `f_n = max(0, k_n δ + c δ̇)` with `c = 2 ζ √(k_n m_eff)`
//! set per pair from its effective mass. Because the force is cut at zero (no
//! attraction), a contact ends when `k_n δ + c δ̇` reaches zero, before the
//! overlap does, and the realised restitution is larger than the textbook
//! `exp(−π ζ/√(1−ζ²))` (Schwager & Pöschel, PRE 2007). grains solves the exact
//! no-tension relation for ζ, so every pair and every wall contact has exactly
//! the requested e.

/// Realised restitution and contact duration (in units of 1/ω₀) of a
/// no-tension linear spring-dashpot with damping ratio `zeta`.
pub fn no_tension_collision(zeta: f64) -> (f64, f64) {
    let b = zeta;
    if zeta < 1.0 - 1e-9 {
        let w = (1.0 - b * b).sqrt();
        let th = (2.0 * b * w).atan2(b * b - w * w);
        let t = th / w;
        let e = -(-b * t).exp() * ((w * t).cos() - b / w * (w * t).sin());
        (e, t)
    } else if zeta <= 1.0 + 1e-9 {
        // critical damping: δ = t e^{-t}, force zero at t = 2
        ((-2.0f64).exp(), 2.0)
    } else {
        let w = (b * b - 1.0).sqrt();
        let t = (2.0 * b * w / (b * b + w * w)).atanh() / w;
        // e^{-bt}(cosh wt − (b/w) sinh wt), written to avoid cancellation
        let ep = (-(b - w) * t).exp();
        let em = (-(b + w) * t).exp();
        let e = -(0.5 * (ep + em) - 0.5 * b / w * (ep - em));
        (e, t)
    }
}

/// The damping ratio ζ whose no-tension collision has restitution `e`.
/// Errors for e outside (0, 1]: e = 0 needs an infinite dashpot.
pub fn damping_ratio_for_restitution(e: f64) -> Result<f64, String> {
    if !(e > 0.0 && e <= 1.0) {
        return Err(format!(
            "must be in (0, 1], got {e} (e = 0 would need an infinite dashpot; use e.g. 0.01)"
        ));
    }
    if e == 1.0 {
        return Ok(0.0);
    }
    // e(ζ) decreases monotonically from 1 to 0; bisect in log ζ.
    let (mut lo, mut hi) = (1e-12f64.ln(), 1e6f64.ln());
    if no_tension_collision(hi.exp()).0 > e {
        return Err(format!(
            "{e} is below the smallest restitution representable"
        ));
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if no_tension_collision(mid.exp()).0 > e {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok((0.5 * (lo + hi)).exp())
}

/// The constants the contact kernels read.
#[derive(Debug, Clone, Copy, bevy_ecs::prelude::Resource)]
pub struct ContactParams {
    /// Normal stiffness k_n.
    pub kn: f64,
    /// Tangential stiffness k_t.
    pub kt: f64,
    /// Coulomb coefficient μ_p.
    pub mu: f64,
    /// Damping ratio ζ (the same for every pair).
    pub zeta: f64,
    /// 2 ζ √k_n, so that a pair's dashpot is this × √m_eff.
    pub damp_prefactor: f64,
}

impl ContactParams {
    /// Build from stiffness, tangential ratio, friction and restitution.
    pub fn new(kn: f64, kt_ratio: f64, mu: f64, e: f64) -> Result<Self, String> {
        let zeta = damping_ratio_for_restitution(e)?;
        Ok(Self {
            kn,
            kt: kt_ratio * kn,
            mu,
            zeta,
            damp_prefactor: 2.0 * zeta * kn.sqrt(),
        })
    }

    /// Duration of a binary contact between bodies of effective mass `meff`.
    pub fn contact_time(&self, meff: f64) -> f64 {
        let w0 = (self.kn / meff).sqrt();
        no_tension_collision(self.zeta).1 / w0
    }

    /// Largest stable velocity-Verlet step for the lightest pair `meff_min`:
    /// normal mode with damping, `2(√(1+ζ²) − ζ)/ω_n`, and the tangential
    /// mode of two disks with rotation, `ω_t² = 3 k_t / m_eff`.
    pub fn stability_limit(&self, meff_min: f64) -> f64 {
        let wn = (self.kn / meff_min).sqrt();
        let z = self.zeta;
        let normal = 2.0 * ((1.0 + z * z).sqrt() - z) / wn;
        if self.mu > 0.0 && self.kt > 0.0 {
            let wt = (3.0 * self.kt / meff_min).sqrt();
            normal.min(2.0 / wt)
        } else {
            normal
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn calibration_inverts() {
        for e in [0.01, 0.1, 0.5, 0.9, 0.99] {
            let z = damping_ratio_for_restitution(e).unwrap();
            assert!((no_tension_collision(z).0 - e).abs() < 1e-10);
        }
        assert!(damping_ratio_for_restitution(0.0).is_err());
        assert!(damping_ratio_for_restitution(1.2).is_err());
        // small damping: textbook limit e ≈ exp(-π ζ)
        let (e, t) = no_tension_collision(1e-4);
        assert!((e - (-std::f64::consts::PI * 1e-4f64).exp()).abs() < 1e-6);
        assert!((t - std::f64::consts::PI).abs() < 1e-3);
    }
}
