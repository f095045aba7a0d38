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

/// Calibrate the local law from simple-shear measurements (I_k, μ_k[, σ_k]):
/// for each I_0 on a fine logarithmic grid the law is linear in (μ_c, μ_2 −
/// μ_c), solved by weighted least squares; the I_0 of least χ² wins. Returns
/// the law and its χ² per degree of freedom (None with fewer than 3 points).
pub fn fit_local_rheology(points: &[(f64, f64, Option<f64>)]) -> Option<(LocalRheology, f64)> {
    let pts: Vec<_> = points
        .iter()
        .filter(|p| p.0 > 0.0 && p.0.is_finite() && p.1.is_finite())
        .collect();
    if pts.len() < 3 {
        return None;
    }
    let mut best: Option<(LocalRheology, f64)> = None;
    for k in 0..=400 {
        let i0 = 10f64.powf(-4.0 + 6.0 * k as f64 / 400.0);
        // μ = a + b s, s = I/(I + I0)
        let (mut sw, mut ss, mut sss, mut sm, mut ssm) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &&(i, mu, e) in &pts {
            let w = e.map(|e| 1.0 / (e * e)).unwrap_or(1.0);
            let sv = i / (i + i0);
            sw += w;
            ss += w * sv;
            sss += w * sv * sv;
            sm += w * mu;
            ssm += w * sv * mu;
        }
        let det = sw * sss - ss * ss;
        if det.abs() < 1e-300 {
            continue;
        }
        let b = (sw * ssm - ss * sm) / det;
        let a = (sm - b * ss) / sw;
        let law = LocalRheology {
            mu_c: a,
            mu_2: a + b,
            i0,
        };
        let chi2: f64 = pts
            .iter()
            .map(|&&(i, mu, e)| {
                let w = e.map(|e| 1.0 / (e * e)).unwrap_or(1.0);
                w * (mu - law.mu(i)).powi(2)
            })
            .sum::<f64>()
            / (pts.len() as f64 - 3.0).max(1.0);
        if best.is_none_or(|(_, c)| chi2 < c) {
            best = Some((law, chi2));
        }
    }
    best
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
