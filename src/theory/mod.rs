//! The non-local rheology of dense granular flows (Bouzid et al. 2013, 2015):
//! the local μ(I) law, the gradient expansion |Y| = μ(I)/μ_c [1 − χ(κ)] with
//! κ = d² ∇²I / I and χ(κ) ≈ ν κ, its relaxation length ℓ(Y) below yield,
//! the analytic micro-rheometer solution, a 1D solver of the linearised
//! relation for any Y(z) profile, and the calibration of ν from measured ℓ.
//!
//! Lengths are in d. Below yield (|Y| < 1) the linearisation around I = 0
//! gives d² δI'' = χ⁻¹(1 − |Y|) δI, so δI ∝ exp(±z/ℓ) with
//! ℓ = d / √(χ⁻¹(1 − |Y|)) = d √(ν / (1 − |Y|)) for the linear χ.

pub mod command;
pub mod fit;
pub mod micro_rheometer;
pub mod solver;

/// The local rheology μ(I) = μ_c + (μ_2 − μ_c) / (1 + I_0 / I) of homogeneous
/// shear flows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalRheology {
    /// Quasi-static friction μ_c.
    pub mu_c: f64,
    /// Friction at large I.
    pub mu_2: f64,
    /// Crossover inertial number I_0.
    pub i0: f64,
}

impl LocalRheology {
    /// μ(I).
    pub fn mu(&self, i: f64) -> f64 {
        if i <= 0.0 {
            self.mu_c
        } else {
            self.mu_c + (self.mu_2 - self.mu_c) / (1.0 + self.i0 / i)
        }
    }

    /// The inverse, I(μ) for μ_c < μ < μ_2 (None outside).
    pub fn inertial_number(&self, mu: f64) -> Option<f64> {
        if mu > self.mu_c && mu < self.mu_2 {
            Some(self.i0 * (mu - self.mu_c) / (self.mu_2 - mu))
        } else {
            None
        }
    }
}

/// Calibrate the local law from simple-shear measurements (I_k, μ_k[, σ_k]):
/// see [`fit::fit_local`] (which also gives the parameter errors). Returns
/// the law and its χ² per degree of freedom (None with fewer than 3 points).
pub fn fit_local_rheology(points: &[(f64, f64, Option<f64>)]) -> Option<(LocalRheology, f64)> {
    fit::fit_local(points).map(|f| (f.law, f.chi2_dof))
}

/// The non-local correction χ(κ) = ν κ + ν₂ κ|κ|: linear near the yield
/// condition (ν₂ = 0 is the letter's χ ≈ ν κ), with an optional quadratic
/// term calibrated from measured relaxation lengths further from it
/// ([`fit::fit_chi`]). Odd in κ, so above yield (1 − |Y| < 0) χ⁻¹ is the
/// mirror image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NonLocal {
    /// The coefficient ν (≈ 8 in Bouzid et al. 2013).
    pub nu: f64,
    /// The quadratic coefficient ν₂ (0: linear χ).
    pub nu2: f64,
}

impl NonLocal {
    /// The linear χ(κ) = ν κ.
    pub fn linear(nu: f64) -> Self {
        Self { nu, nu2: 0.0 }
    }

    /// χ(κ).
    pub fn chi(&self, kappa: f64) -> f64 {
        self.nu * kappa + self.nu2 * kappa * kappa.abs()
    }

    /// χ⁻¹(x): the κ ≥ 0 branch continuous with x/ν for x ≥ 0, mirrored for
    /// x < 0. NaN where the quadratic has no real inverse (ν₂ < 0 beyond the
    /// maximum of χ).
    pub fn chi_inv(&self, x: f64) -> f64 {
        let (s, a) = (x.signum(), x.abs());
        if self.nu2 == 0.0 {
            return x / self.nu;
        }
        let disc = self.nu * self.nu + 4.0 * self.nu2 * a;
        if disc < 0.0 {
            return f64::NAN;
        }
        // (−ν + √disc)/(2ν₂) written without cancellation
        s * 2.0 * a / (self.nu + disc.sqrt())
    }

    /// The relaxation length ℓ(Y) = d / √(χ⁻¹(1 − |Y|)) for |Y| < 1, in d.
    /// None at or above yield, where the linearised solution is not a relaxation.
    pub fn relaxation_length(&self, y: f64) -> Option<f64> {
        let x = 1.0 - y.abs();
        let k = self.chi_inv(x);
        if x > 0.0 && self.nu > 0.0 && k > 0.0 {
            Some(1.0 / k.sqrt())
        } else {
            None
        }
    }

    /// The ν-limit of ℓ near yield: d √ν |1 − |Y||^(−1/2) (any Y ≠ ±1).
    pub fn relaxation_length_near_yield(&self, y: f64) -> f64 {
        (self.nu / (1.0 - y.abs()).abs()).sqrt()
    }
}

/// Calibrate ν from measured relaxation lengths ℓ_k at yield parameters Y_k
/// (|Y_k| < 1): least squares of ℓ² (1 − |Y|) = ν d² through the origin,
/// weighted by 1/σ_k² when standard errors of ℓ are given (σ of ℓ² is 2 ℓ σ_ℓ).
/// Returns (ν, its standard error).
pub fn calibrate_nu(points: &[(f64, f64, Option<f64>)]) -> Option<(f64, f64)> {
    // model: ℓ² = ν x with x = 1/(1 − |Y|)
    let (mut sxx, mut sxy, mut n) = (0.0, 0.0, 0usize);
    let mut rows = Vec::new();
    for &(y, ell, err) in points {
        let one_minus = 1.0 - y.abs();
        if one_minus <= 0.0 || !ell.is_finite() || ell <= 0.0 {
            continue;
        }
        let x = 1.0 / one_minus;
        let w = match err {
            Some(e) if e > 0.0 => 1.0 / (2.0 * ell * e).powi(2),
            _ => 1.0,
        };
        sxx += w * x * x;
        sxy += w * x * ell * ell;
        rows.push((x, ell * ell, w));
        n += 1;
    }
    if n < 1 || sxx <= 0.0 {
        return None;
    }
    let nu = sxy / sxx;
    // standard error from the residual scatter (or the weights when n = 1)
    let err = if n > 1 {
        let chi2: f64 = rows
            .iter()
            .map(|&(x, l2, w)| w * (l2 - nu * x).powi(2))
            .sum();
        (chi2 / (n - 1) as f64 / sxx).sqrt()
    } else {
        (1.0 / sxx).sqrt()
    };
    Some((nu, err))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn local_law_inverts() {
        let r = LocalRheology {
            mu_c: 0.26,
            mu_2: 0.6,
            i0: 0.3,
        };
        for i in [1e-3, 0.01, 0.1, 1.0] {
            let mu = r.mu(i);
            assert!((r.inertial_number(mu).unwrap() - i).abs() < 1e-12 * (1.0 + i));
        }
        assert_eq!(r.inertial_number(0.2), None);
    }

    #[test]
    fn local_law_is_recovered_from_noisy_simple_shear() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let truth = LocalRheology {
            mu_c: 0.26,
            mu_2: 0.65,
            i0: 0.28,
        };
        let pts: Vec<_> = [0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.4, 0.8]
            .iter()
            .map(|&i| {
                (
                    i,
                    truth.mu(i) + 0.004 * (2.0 * rng.random::<f64>() - 1.0),
                    Some(0.004),
                )
            })
            .collect();
        let (law, chi2) = fit_local_rheology(&pts).unwrap();
        assert!((law.mu_c - 0.26).abs() < 0.01, "{law:?}");
        assert!((law.mu(0.1) - truth.mu(0.1)).abs() < 0.01, "{law:?}");
        assert!(chi2 < 3.0, "χ² = {chi2}");
        assert!(fit_local_rheology(&pts[..2]).is_none());
    }

    #[test]
    fn relaxation_length_diverges_at_yield() {
        let nl = NonLocal::linear(8.0);
        assert!((nl.relaxation_length(0.0).unwrap() - 8f64.sqrt()).abs() < 1e-12);
        // ℓ ∝ (1 − |Y|)^(-1/2): halving the distance to yield multiplies ℓ by √2
        let (a, b) = (
            nl.relaxation_length(0.8).unwrap(),
            nl.relaxation_length(0.9).unwrap(),
        );
        assert!((b / a - 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(nl.relaxation_length(1.0), None);
        assert_eq!(nl.relaxation_length(-1.2), None);
        assert_eq!(nl.relaxation_length(-0.5), nl.relaxation_length(0.5));
    }

    #[test]
    fn nu_is_recovered_from_noisy_lengths() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let nl = NonLocal::linear(8.0);
        let pts: Vec<(f64, f64, Option<f64>)> = [0.3, 0.5, 0.7, 0.8, 0.9, 0.95]
            .iter()
            .map(|&y| {
                let l = nl.relaxation_length(y).unwrap();
                let noise = 1.0 + 0.03 * (2.0 * rng.random::<f64>() - 1.0);
                (y, l * noise, Some(0.03 * l))
            })
            .collect();
        let (nu, err) = calibrate_nu(&pts).unwrap();
        assert!((nu - 8.0).abs() < 0.4, "ν = {nu} ± {err}");
        assert!(err > 0.0 && err < 0.5);
        assert!(calibrate_nu(&[(1.2, 3.0, None)]).is_none());
    }

    #[test]
    fn quadratic_chi_inverts_and_tends_to_the_nu_limit() {
        let nl = NonLocal { nu: 8.0, nu2: 5.0 };
        for k in [-0.3, -0.01, 0.0, 1e-4, 0.02, 0.1, 1.0] {
            assert!(
                (nl.chi_inv(nl.chi(k)) - k).abs() < 1e-12 * (1.0 + k.abs()),
                "κ = {k}"
            );
        }
        // near yield the quadratic term fades: ℓ → d√ν |1 − Y|^(−1/2)
        let y = 1.0 - 1e-6;
        let (l, lim) = (
            nl.relaxation_length(y).unwrap(),
            nl.relaxation_length_near_yield(y),
        );
        assert!((l / lim - 1.0).abs() < 1e-6, "{l} vs {lim}");
        // far from yield it departs from the limit: ν₂ > 0 makes χ⁻¹ smaller, ℓ longer
        let (l0, lim0) = (
            nl.relaxation_length(0.0).unwrap(),
            nl.relaxation_length_near_yield(0.0),
        );
        assert!(l0 > 1.02 * lim0, "{l0} vs {lim0}");
        // a negative ν₂ has no inverse beyond the maximum of χ
        let neg = NonLocal {
            nu: 8.0,
            nu2: -20.0,
        }; // χ peaks at 0.8
        assert!(neg.chi_inv(100.0).is_nan());
        assert_eq!(neg.relaxation_length(0.0), None);
        assert!(
            NonLocal::linear(8.0).relaxation_length_near_yield(-0.5)
                == NonLocal::linear(8.0).relaxation_length(0.5).unwrap()
        );
    }
}
