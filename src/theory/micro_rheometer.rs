//! The analytic micro-rheometer solution of the linearised non-local
//! rheology (supplement of Bouzid et al. 2015). Inside the band |z| < H_m the
//! shear rate is γ̇_m cosh(z/ℓ_m); outside, γ̇_+ e^{z/ℓ_b} + γ̇_− e^{−z/ℓ_b};
//! I and dI/dz are continuous at z = H_m, and γ̇ = γ̇_b at z = H_m + H_b,
//! where |Y| reaches 1.

/// Geometry and relaxation lengths of a micro-rheometer problem (lengths in d).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MicroRheometer {
    /// Half thickness H_m of the band.
    pub h_m: f64,
    /// Distance H_b from the band to the point where |Y| crosses 1.
    pub h_b: f64,
    /// ℓ(Y_b) outside the band.
    pub ell_b: f64,
    /// ℓ(Y_m) inside the band.
    pub ell_m: f64,
}

impl MicroRheometer {
    /// The problem for yield parameters Y_b, Y_m (|Y| < 1) under a
    /// non-local correction: ℓ_b = ℓ(Y_b), ℓ_m = ℓ(Y_m). None at or above yield.
    pub fn from_yield(
        nl: &super::NonLocal,
        y_b: f64,
        y_m: f64,
        h_m: f64,
        h_b: f64,
    ) -> Option<Self> {
        Some(Self {
            h_m,
            h_b,
            ell_b: nl.relaxation_length(y_b)?,
            ell_m: nl.relaxation_length(y_m)?,
        })
    }

    /// γ̇_m / γ̇_B with γ̇_B = γ̇_b e^{−H_b/ℓ_b}, in the limit H_b ≫ ℓ_b: the
    /// collapsed response 2 / [cosh(H_m/ℓ_m) + (ℓ_b/ℓ_m) sinh(H_m/ℓ_m)],
    /// independent of H_b.
    pub fn collapsed_response(&self) -> f64 {
        let x = self.h_m / self.ell_m;
        2.0 / (x.cosh() + self.ell_b / self.ell_m * x.sinh())
    }

    /// γ̇_b / |γ̇_m| for finite H_b (the supplement's full expression).
    pub fn ratio(&self) -> f64 {
        let (lm, lb) = (self.ell_m, self.ell_b);
        let (c, s) = ((self.h_m / lm).cosh(), (self.h_m / lm).sinh());
        let (ep, em) = ((self.h_b / lb).exp(), (-self.h_b / lb).exp());
        (lm * c * ep + lb * s * ep + lm * c * em - lb * s * em) / (2.0 * lm)
    }

    /// γ̇_b / |γ̇_m| in the limit H_b ≫ ℓ_b (the letter's Eq. 3).
    pub fn ratio_far(&self) -> f64 {
        let x = self.h_m / self.ell_m;
        0.5 * (self.h_b / self.ell_b).exp() * (x.cosh() + self.ell_b / self.ell_m * x.sinh())
    }

    /// The coefficients (γ̇_+, γ̇_−) of the outer solution for γ̇_m = 1,
    /// from the continuity of γ̇ and dγ̇/dz at z = H_m.
    pub fn outer_coefficients(&self) -> (f64, f64) {
        let (lm, lb, hm) = (self.ell_m, self.ell_b, self.h_m);
        let g = (hm / lm).cosh();
        let dg = (hm / lm).sinh() / lm;
        // a e^{h/lb} + b e^{-h/lb} = g ; (a e^{h/lb} − b e^{-h/lb}) / lb = dg
        let (ep, em) = ((hm / lb).exp(), (-hm / lb).exp());
        let a = 0.5 * (g + lb * dg) / ep;
        let b = 0.5 * (g - lb * dg) / em;
        (a, b)
    }

    /// The shear-rate profile γ̇(z)/γ̇_m for z ≥ 0 (symmetric in z).
    pub fn profile(&self, z: f64) -> f64 {
        let z = z.abs();
        if z <= self.h_m {
            (z / self.ell_m).cosh()
        } else {
            let (a, b) = self.outer_coefficients();
            a * (z / self.ell_b).exp() + b * (-z / self.ell_b).exp()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_solution_is_continuous_and_matches_its_limit() {
        let mr = MicroRheometer {
            h_m: 5.0,
            h_b: 12.0,
            ell_b: 4.0,
            ell_m: 3.0,
        };
        // continuity of γ̇ and its slope at H_m
        let e = 1e-6;
        let (below, above) = (mr.profile(mr.h_m - e), mr.profile(mr.h_m + e));
        assert!((below - above).abs() < 1e-5);
        let slope = |z: f64| (mr.profile(z + e) - mr.profile(z - e)) / (2.0 * e);
        assert!((slope(mr.h_m - 10.0 * e) - slope(mr.h_m + 10.0 * e)).abs() < 1e-4);
        // the ratio is the profile at H_m + H_b
        assert!((mr.ratio() - mr.profile(mr.h_m + mr.h_b)).abs() < 1e-9 * mr.ratio());
        // far limit: relative difference e^{-2 H_b/ℓ_b}-small
        let far = MicroRheometer { h_b: 60.0, ..mr };
        assert!((far.ratio() / far.ratio_far() - 1.0).abs() < 1e-9);
        // ...and at H_b ≈ ℓ_b the limit is visibly off
        let near = MicroRheometer { h_b: 4.0, ..mr };
        assert!((near.ratio() / near.ratio_far() - 1.0).abs() > 1e-2);
    }

    #[test]
    fn uniform_cell_reduces_to_pure_relaxation() {
        // same ℓ inside and out: γ̇ = γ̇_m cosh(z/ℓ) everywhere
        let mr = MicroRheometer {
            h_m: 3.0,
            h_b: 7.0,
            ell_b: 2.5,
            ell_m: 2.5,
        };
        assert!((mr.ratio() - (10.0f64 / 2.5).cosh()).abs() < 1e-9 * mr.ratio());
    }

    #[test]
    fn collapsed_response_is_independent_of_hb() {
        let nl = crate::theory::NonLocal::linear(8.0);
        let a = MicroRheometer::from_yield(&nl, 0.9, -0.5, 5.0, 40.0).unwrap();
        let b = MicroRheometer { h_b: 80.0, ..a };
        for m in [a, b] {
            let want = m.collapsed_response();
            let got = (m.h_b / m.ell_b).exp() / m.ratio_far();
            assert!((got / want - 1.0).abs() < 1e-12);
            // the full ratio agrees once H_b ≫ ℓ_b (e^{−2H_b/ℓ_b} corrections)
            let full = (m.h_b / m.ell_b).exp() / m.ratio();
            assert!((full / want - 1.0).abs() < 1e-3, "{full} vs {want}");
        }
        assert_eq!(a.collapsed_response(), b.collapsed_response());
        // symmetric in the sign of Y_m, monotone towards yield
        let c = MicroRheometer::from_yield(&nl, 0.9, 0.5, 5.0, 40.0).unwrap();
        assert_eq!(a.collapsed_response(), c.collapsed_response());
        let d = MicroRheometer::from_yield(&nl, 0.9, -0.8, 5.0, 40.0).unwrap();
        assert!(d.collapsed_response() > a.collapsed_response());
        assert!(MicroRheometer::from_yield(&nl, 1.0, 0.5, 5.0, 40.0).is_none());
    }
}
