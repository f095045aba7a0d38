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

/// The non-local correction χ(κ) ≈ ν κ, linear near the yield condition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NonLocal {
    /// The coefficient ν (≈ 8 in Bouzid et al. 2013).
    pub nu: f64,
}

impl NonLocal {
    /// χ(κ).
    pub fn chi(&self, kappa: f64) -> f64 {
        self.nu * kappa
    }

    /// χ⁻¹(x).
    pub fn chi_inv(&self, x: f64) -> f64 {
        x / self.nu
    }

    /// The relaxation length ℓ(Y) = d / √(χ⁻¹(1 − |Y|)) for |Y| < 1, in d.
    /// None at or above yield, where the linearised solution is not a relaxation.
    pub fn relaxation_length(&self, y: f64) -> Option<f64> {
        let x = 1.0 - y.abs();
        if x > 0.0 && self.nu > 0.0 {
            Some(1.0 / self.chi_inv(x).sqrt())
        } else {
            None
        }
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
    fn relaxation_length_diverges_at_yield() {
        let nl = NonLocal { nu: 8.0 };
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
        let nl = NonLocal { nu: 8.0 };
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
}
