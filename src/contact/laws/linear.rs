//! The linear spring-dashpot normal law, cut at zero so that contacts never
//! attract: `f_n = max(0, k_n δ + c δ̇)` with the pair dashpot
//! `c = 2 ζ √(k_n m_eff)` set per pair from its effective mass.
//!
//! Because the force is cut at zero (no attraction), a contact ends when
//! `k_n δ + c δ̇` reaches zero, before the overlap does, and the realised
//! restitution is larger than the textbook `exp(−π ζ/√(1−ζ²))` (Schwager &
//! Pöschel, PRE 2007). grains solves the exact no-tension relation for ζ, so
//! every pair and every wall contact has exactly the requested e.

use super::{LawError, LawInput, NormalEntry, NormalLaw, NormalModel, PairGeometry};

/// The name-table entry: `normal: "linear"` (the default), with
/// k_n = `stiffness` · P_w.
pub const ENTRY: NormalEntry = NormalEntry {
    name: "linear",
    fields: &["stiffness"],
    resolve,
};

fn resolve(i: &LawInput) -> Result<NormalModel, LawError> {
    LinearDashpot::new(i.spec.stiffness * i.pressure, i.spec.restitution)
        .map(NormalModel::Linear)
        .map_err(|m| ("restitution", m))
}

/// The linear spring-dashpot law: stiffness k_n and damping ratio ζ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearDashpot {
    /// Normal stiffness k_n.
    pub kn: f64,
    /// Damping ratio ζ (the same for every pair).
    pub zeta: f64,
    /// 2 ζ √k_n, so that a pair's dashpot is this × √m_eff.
    pub damp_prefactor: f64,
}

impl LinearDashpot {
    /// The law of stiffness `kn` realising restitution `e` exactly.
    pub fn new(kn: f64, e: f64) -> Result<Self, String> {
        let zeta = damping_ratio_for_restitution(e)?;
        Ok(Self {
            kn,
            zeta,
            damp_prefactor: 2.0 * zeta * kn.sqrt(),
        })
    }
}

impl NormalLaw for LinearDashpot {
    /// The pair's dashpot coefficient c = 2ζ√(k_n m_eff).
    type Pair = f64;

    #[inline(always)]
    fn pair(&self, g: PairGeometry) -> f64 {
        self.damp_prefactor * g.meff.sqrt()
    }

    #[inline(always)]
    fn force(&self, damp: &f64, delta: f64, vn: f64) -> f64 {
        (self.kn * delta + *damp * vn).max(0.0)
    }

    #[inline(always)]
    fn energy_term(&self, _: &f64, delta: f64) -> f64 {
        delta * delta
    }

    #[inline(always)]
    fn energy_of_sum(&self, sum: f64) -> f64 {
        self.kn * sum
    }

    fn contact_time(&self, g: PairGeometry, _v: f64) -> f64 {
        let w0 = (self.kn / g.meff).sqrt();
        no_tension_collision(self.zeta).1 / w0
    }

    fn stiffness_at(&self, _g: PairGeometry, _force: f64) -> f64 {
        self.kn
    }

    /// Velocity Verlet's limit for the damped normal mode,
    /// `2(√(1+ζ²) − ζ)/ω_n` (independent of the force).
    fn stability_limit(&self, g: PairGeometry, _force: f64) -> f64 {
        let wn = (self.kn / g.meff).sqrt();
        let z = self.zeta;
        2.0 * ((1.0 + z * z).sqrt() - z) / wn
    }

    fn overlap_at(&self, _g: PairGeometry, force: f64) -> f64 {
        force / self.kn
    }

    fn damping_constant(&self) -> f64 {
        self.zeta
    }
}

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
