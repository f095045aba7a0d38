//! Weighted least squares with parameter covariances, and the fits of the
//! theory built on it: the local law μ(I) (linear μ_c + b I, and
//! μ_c + (μ_2 − μ_c)/(1 + I_0/I)) from simple-shear points, and the
//! non-local correction χ(κ) from measured relaxation lengths ℓ(Y).
//!
//! Uncertainties: the covariance of a weighted fit is (JᵀWJ)⁻¹ with
//! W = diag(1/σ_k²); when the points carry no σ (unit weights) or when the
//! scatter is larger than the σ say (χ²/dof > 1) it is multiplied by χ²/dof,
//! so a standard error never claims more than the residuals allow.

use super::{LocalRheology, NonLocal};

/// A fitted parameter vector with its covariance matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct Fitted {
    /// The parameters.
    pub params: Vec<f64>,
    /// Their covariance (row-major, params.len()²).
    pub cov: Vec<f64>,
    /// χ² per degree of freedom (NaN with no degree of freedom).
    pub chi2_dof: f64,
    /// Points used.
    pub points: usize,
}

impl Fitted {
    /// The standard error of parameter k.
    pub fn error(&self, k: usize) -> f64 {
        self.cov[k * self.params.len() + k].max(0.0).sqrt()
    }
}

/// Invert a small symmetric positive matrix (Gauss–Jordan with partial
/// pivoting); None when singular.
pub fn invert(a: &[f64], n: usize) -> Option<Vec<f64>> {
    let mut m = a.to_vec();
    let mut inv = vec![0.0; n * n];
    for k in 0..n {
        inv[k * n + k] = 1.0;
    }
    let scale = a.iter().fold(0.0f64, |s, v| s.max(v.abs()));
    if scale.is_nan() || scale <= 0.0 {
        return None;
    }
    for c in 0..n {
        let p = (c..n).max_by(|&i, &j| m[i * n + c].abs().total_cmp(&m[j * n + c].abs()))?;
        if m[p * n + c].abs() <= 1e-14 * scale {
            return None;
        }
        for k in 0..n {
            m.swap(c * n + k, p * n + k);
            inv.swap(c * n + k, p * n + k);
        }
        let d = m[c * n + c];
        for k in 0..n {
            m[c * n + k] /= d;
            inv[c * n + k] /= d;
        }
        for r in 0..n {
            if r != c {
                let f = m[r * n + c];
                if f != 0.0 {
                    for k in 0..n {
                        m[r * n + k] -= f * m[c * n + k];
                        inv[r * n + k] -= f * inv[c * n + k];
                    }
                }
            }
        }
    }
    Some(inv)
}

/// Weighted linear least squares y ≈ Σ_j p_j f_j(x): `rows` gives, for each
/// point, the basis values f_j, the ordinate and its σ (None: unit weight).
/// Returns the parameters and their covariance (see the module doc).
pub fn linear_lsq(rows: &[(Vec<f64>, f64, Option<f64>)]) -> Option<Fitted> {
    let n = rows.first()?.0.len();
    if rows.len() < n || n == 0 {
        return None;
    }
    let weighted = rows.iter().all(|r| r.2.is_some_and(|s| s > 0.0));
    let w = |r: &(Vec<f64>, f64, Option<f64>)| match r.2 {
        Some(s) if weighted => 1.0 / (s * s),
        _ => 1.0,
    };
    let mut a = vec![0.0; n * n];
    let mut b = vec![0.0; n];
    for r in rows {
        let wk = w(r);
        for i in 0..n {
            b[i] += wk * r.0[i] * r.1;
            for j in 0..n {
                a[i * n + j] += wk * r.0[i] * r.0[j];
            }
        }
    }
    let inv = invert(&a, n)?;
    let params: Vec<f64> = (0..n)
        .map(|i| (0..n).map(|j| inv[i * n + j] * b[j]).sum())
        .collect();
    let chi2: f64 = rows
        .iter()
        .map(|r| {
            let f: f64 = (0..n).map(|j| params[j] * r.0[j]).sum();
            w(r) * (r.1 - f).powi(2)
        })
        .sum();
    let dof = rows.len() - n;
    let chi2_dof = if dof > 0 { chi2 / dof as f64 } else { f64::NAN };
    let scale = if !weighted {
        if dof > 0 { chi2_dof } else { f64::NAN }
    } else if chi2_dof.is_finite() {
        chi2_dof.max(1.0)
    } else {
        1.0
    };
    Some(Fitted {
        params,
        cov: inv.iter().map(|v| v * scale).collect(),
        chi2_dof,
        points: rows.len(),
    })
}

/// The linear local law μ = μ_c + b I fitted to (I, μ[, σ_μ]) points.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearLocalFit {
    /// μ_c.
    pub mu_c: f64,
    /// Its standard error.
    pub mu_c_err: f64,
    /// The slope b.
    pub b: f64,
    /// Its standard error.
    pub b_err: f64,
    /// Covariance of (μ_c, b).
    pub cov: [f64; 4],
    /// χ² per degree of freedom.
    pub chi2_dof: f64,
}

impl LinearLocalFit {
    /// μ(I) of the fitted line.
    pub fn mu(&self, i: f64) -> f64 {
        self.mu_c + self.b * i.max(0.0)
    }
}

fn usable(points: &[(f64, f64, Option<f64>)]) -> Vec<(f64, f64, Option<f64>)> {
    points
        .iter()
        .copied()
        .filter(|p| p.0 > 0.0 && p.0.is_finite() && p.1.is_finite())
        .map(|(i, m, e)| (i, m, e.filter(|e| e.is_finite() && *e > 0.0)))
        .collect()
}

/// Fit μ = μ_c + b I (None with fewer than 2 usable points).
pub fn fit_linear_rheology(points: &[(f64, f64, Option<f64>)]) -> Option<LinearLocalFit> {
    let pts = usable(points);
    let rows: Vec<_> = pts.iter().map(|&(i, m, e)| (vec![1.0, i], m, e)).collect();
    let f = linear_lsq(&rows)?;
    Some(LinearLocalFit {
        mu_c: f.params[0],
        mu_c_err: f.error(0),
        b: f.params[1],
        b_err: f.error(1),
        cov: [f.cov[0], f.cov[1], f.cov[2], f.cov[3]],
        chi2_dof: f.chi2_dof,
    })
}

/// The local law μ_c + (μ_2 − μ_c)/(1 + I_0/I) with standard errors.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalFit {
    /// The law.
    pub law: LocalRheology,
    /// Standard errors of (μ_c, μ_2, I_0) from the linearised covariance at
    /// the optimum (large when the I range does not constrain μ_2 and I_0).
    pub errors: [f64; 3],
    /// χ² per degree of freedom.
    pub chi2_dof: f64,
}

/// Fit μ_c + (μ_2 − μ_c)/(1 + I_0/I): for each I_0 the law is linear in
/// (μ_c, μ_2), solved by weighted least squares; I_0 is found on a
/// logarithmic grid over [1e-4, 1e2] refined by golden section; the
/// covariance of the three parameters is that of the Gauss–Newton
/// linearisation at the optimum. None with fewer than 3 usable points.
pub fn fit_local(points: &[(f64, f64, Option<f64>)]) -> Option<LocalFit> {
    let pts = usable(points);
    if pts.len() < 3 {
        return None;
    }
    let at = |i0: f64| -> Option<Fitted> {
        let rows: Vec<_> = pts
            .iter()
            .map(|&(i, m, e)| {
                let s = i / (i + i0);
                (vec![1.0 - s, s], m, e)
            })
            .collect();
        linear_lsq(&rows)
    };
    let weighted = pts.iter().all(|p| p.2.is_some());
    let chi2 = |i0: f64| -> f64 {
        at(i0).map_or(f64::INFINITY, |f| {
            pts.iter()
                .map(|&(i, m, e)| {
                    let s = i / (i + i0);
                    let w = if weighted {
                        1.0 / e.unwrap().powi(2)
                    } else {
                        1.0
                    };
                    w * (m - f.params[0] * (1.0 - s) - f.params[1] * s).powi(2)
                })
                .sum()
        })
    };
    let (lo, hi, n) = (-4.0f64, 2.0f64, 240);
    let mut best = (f64::INFINITY, lo);
    for k in 0..=n {
        let l = lo + (hi - lo) * k as f64 / n as f64;
        let c = chi2(10f64.powf(l));
        if c < best.0 {
            best = (c, l);
        }
    }
    // golden section on log10 I_0 around the grid optimum
    let h = (hi - lo) / n as f64;
    let (mut a, mut b) = ((best.1 - h).max(lo), (best.1 + h).min(hi));
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..60 {
        let (c, d) = (b - g * (b - a), a + g * (b - a));
        if chi2(10f64.powf(c)) < chi2(10f64.powf(d)) {
            b = d;
        } else {
            a = c;
        }
    }
    let i0 = 10f64.powf(0.5 * (a + b));
    let f = at(i0)?;
    let law = LocalRheology {
        mu_c: f.params[0],
        mu_2: f.params[1],
        i0,
    };
    // Gauss–Newton covariance of (μ_c, μ_2, I_0)
    let mut jtj = [0.0; 9];
    for &(i, _, e) in &pts {
        let s = i / (i + i0);
        let w = if weighted {
            1.0 / e.unwrap().powi(2)
        } else {
            1.0
        };
        let j = [1.0 - s, s, -(law.mu_2 - law.mu_c) * i / (i + i0).powi(2)];
        for r in 0..3 {
            for c in 0..3 {
                jtj[r * 3 + c] += w * j[r] * j[c];
            }
        }
    }
    let dof = pts.len() - 3;
    let c2 = chi2(i0);
    let chi2_dof = if dof > 0 { c2 / dof as f64 } else { f64::NAN };
    let scale = if !weighted {
        chi2_dof
    } else if chi2_dof.is_finite() {
        chi2_dof.max(1.0)
    } else {
        1.0
    };
    let errors = match invert(&jtj, 3) {
        Some(inv) => [0, 1, 2].map(|k| (inv[k * 4] * scale).max(0.0).sqrt()),
        None => [f64::INFINITY; 3],
    };
    Some(LocalFit {
        law,
        errors,
        chi2_dof,
    })
}

/// The calibration of χ from measured (Y_k, ℓ_k[, σ_ℓ]) pairs: below yield
/// χ⁻¹(1 − |Y|) = d²/ℓ², i.e. each pair is a point (κ_k = d²/ℓ_k²,
/// χ_k = 1 − |Y_k|) of χ. Fitted: χ(κ) = ν κ (`quadratic` false) or
/// ν κ + ν₂ κ² (true), in effective variance (σ_χ = χ'(κ) σ_κ,
/// σ_κ = 2 d² σ_ℓ/ℓ³, iterated).
#[derive(Debug, Clone, PartialEq)]
pub struct ChiFit {
    /// The calibrated correction.
    pub chi: NonLocal,
    /// Standard error of ν.
    pub nu_err: f64,
    /// Standard error of ν₂ (0 for the linear form).
    pub nu2_err: f64,
    /// χ² per degree of freedom.
    pub chi2_dof: f64,
    /// Points used.
    pub points: usize,
}

/// Fit χ to relaxation lengths (see [`ChiFit`]); lengths in d. None with no
/// usable point (|Y| < 1, ℓ > 0) or fewer than 2 for the quadratic form.
pub fn fit_chi(points: &[(f64, f64, Option<f64>)], quadratic: bool) -> Option<ChiFit> {
    let pts: Vec<(f64, f64, Option<f64>)> = points
        .iter()
        .filter(|p| p.0.abs() < 1.0 && p.1.is_finite() && p.1 > 0.0)
        .map(|&(y, l, e)| {
            (
                1.0 / (l * l),
                1.0 - y.abs(),
                e.filter(|e| e.is_finite() && *e > 0.0)
                    .map(|e| 2.0 * e / l.powi(3)),
            )
        })
        .collect();
    let np = if quadratic { 2 } else { 1 };
    if pts.len() < np {
        return None;
    }
    let (mut nu, mut nu2) = (1.0, 0.0);
    // initial ν: through-the-origin on χ = ν κ
    {
        let (sxy, sxx) = pts
            .iter()
            .fold((0.0, 0.0), |(a, b), p| (a + p.0 * p.1, b + p.0 * p.0));
        if sxx > 0.0 {
            nu = sxy / sxx;
        }
    }
    let mut fit = None;
    for _ in 0..4 {
        let rows: Vec<_> = pts
            .iter()
            .map(|&(k, x, sk)| {
                let basis = if quadratic { vec![k, k * k] } else { vec![k] };
                let slope = (nu + 2.0 * nu2 * k).abs().max(1e-12);
                (basis, x, sk.map(|s| slope * s))
            })
            .collect();
        let f = linear_lsq(&rows)?;
        nu = f.params[0];
        nu2 = if quadratic { f.params[1] } else { 0.0 };
        fit = Some(f);
    }
    let f = fit?;
    Some(ChiFit {
        chi: NonLocal { nu, nu2 },
        nu_err: f.error(0),
        nu2_err: if quadratic { f.error(1) } else { 0.0 },
        chi2_dof: f.chi2_dof,
        points: f.points,
    })
}

/// ℓ's divergence at yield with μ_c left free: near yield the linear χ
/// gives d²/ℓ² = (1 − μ_b/μ_c)/ν = 1/ν − μ_b/(ν μ_c), a straight line in
/// the bulk friction μ_b = τ/P, which crosses zero at μ_b = μ_c. Fitted to
/// (μ_b, ℓ/d, σ_ℓ) points, weighted by σ(ℓ⁻²) = 2σ_ℓ/ℓ³, it measures the μ_c
/// at which ℓ diverges and ν without a calibrated μ_c — a check of the
/// calibration rather than a replacement of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DivergenceFit {
    /// The μ_b at which d²/ℓ² extrapolates to 0.
    pub mu_c: f64,
    /// Its standard error (from the fit's covariance).
    pub mu_c_err: f64,
    /// ν = 1/(the intercept of d²/ℓ² at μ_b = 0).
    pub nu: f64,
    /// Its standard error.
    pub nu_err: f64,
    /// χ² per degree of freedom.
    pub chi2_dof: f64,
}

/// Fit [`DivergenceFit`] to (μ_b, ℓ, σ_ℓ) points (at least 3 with finite
/// ℓ, σ_ℓ > 0, and two distinct μ_b); None otherwise or when ℓ⁻² does not
/// fall with μ_b.
pub fn fit_ell_divergence(pts: &[(f64, f64, f64)]) -> Option<DivergenceFit> {
    let rows: Vec<(Vec<f64>, f64, Option<f64>)> = pts
        .iter()
        .filter(|p| p.0.is_finite() && p.1.is_finite() && p.1 > 0.0 && p.2 > 0.0)
        .map(|&(mu, l, e)| (vec![1.0, mu], l.powi(-2), Some(2.0 * e / l.powi(3))))
        .collect();
    if rows.len() < 3 {
        return None;
    }
    let f = linear_lsq(&rows)?;
    let (a, b) = (f.params[0], f.params[1]);
    if !(b < 0.0 && a > 0.0) {
        return None;
    }
    let (vaa, vab, vbb) = (f.cov[0], f.cov[1], f.cov[3]);
    // μ_c = −a/b: ∂/∂a = −1/b, ∂/∂b = a/b²
    let (ga, gb) = (-1.0 / b, a / (b * b));
    let var_mu = ga * ga * vaa + 2.0 * ga * gb * vab + gb * gb * vbb;
    Some(DivergenceFit {
        mu_c: -a / b,
        mu_c_err: var_mu.max(0.0).sqrt(),
        nu: 1.0 / a,
        nu_err: vaa.max(0.0).sqrt() / (a * a),
        chi2_dof: f.chi2_dof,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn weighted_line_has_the_textbook_covariance() {
        // y = 1 + 2x, exact, σ = 0.1: covariance = (AᵀWA)⁻¹ (χ² = 0 < 1 keeps it unscaled)
        let xs = [0.0, 1.0, 2.0, 3.0];
        let rows: Vec<_> = xs
            .iter()
            .map(|&x| (vec![1.0, x], 1.0 + 2.0 * x, Some(0.1)))
            .collect();
        let f = linear_lsq(&rows).unwrap();
        assert!((f.params[0] - 1.0).abs() < 1e-12 && (f.params[1] - 2.0).abs() < 1e-12);
        // Σw = 400, Σwx = 600, Σwx² = 1400, det = 400·1400 − 600² = 200000
        assert!((f.cov[0] - 1400.0 / 200000.0).abs() < 1e-12);
        assert!((f.cov[3] - 400.0 / 200000.0).abs() < 1e-12);
        assert!((f.cov[1] + 600.0 / 200000.0).abs() < 1e-12);
        assert!(linear_lsq(&rows[..1]).is_none());
    }

    #[test]
    fn linear_law_errors_match_the_scatter() {
        // many noisy fits: the spread of μ_c matches its reported error
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let (mut vals, mut errs) = (Vec::new(), Vec::new());
        for _ in 0..400 {
            let pts: Vec<_> = [0.01, 0.02, 0.05, 0.1, 0.2]
                .iter()
                .map(|&i| {
                    let noise = 0.005 * (rng.random::<f64>() - 0.5) * 12f64.sqrt();
                    (i, 0.26 + 0.9 * i + noise, Some(0.005))
                })
                .collect();
            let f = fit_linear_rheology(&pts).unwrap();
            vals.push(f.mu_c);
            errs.push(f.mu_c_err);
        }
        let m = vals.iter().sum::<f64>() / vals.len() as f64;
        let sd = (vals.iter().map(|v| (v - m).powi(2)).sum::<f64>() / vals.len() as f64).sqrt();
        let e = errs.iter().sum::<f64>() / errs.len() as f64;
        assert!((m - 0.26).abs() < 3.0 * sd / 20.0, "mean {m}");
        // the reported error is the true spread or (χ² > 1 scaling) somewhat above
        assert!(e > 0.9 * sd && e < 1.6 * sd, "sd {sd} vs error {e}");
    }

    #[test]
    fn local_law_with_errors() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let truth = LocalRheology {
            mu_c: 0.26,
            mu_2: 0.65,
            i0: 0.28,
        };
        let pts: Vec<_> = [0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.4, 0.8, 1.5]
            .iter()
            .map(|&i| {
                (
                    i,
                    truth.mu(i) + 0.003 * (2.0 * rng.random::<f64>() - 1.0),
                    Some(0.003),
                )
            })
            .collect();
        let f = fit_local(&pts).unwrap();
        for (k, (got, want)) in [
            (f.law.mu_c, truth.mu_c),
            (f.law.mu_2, truth.mu_2),
            (f.law.i0, truth.i0),
        ]
        .into_iter()
        .enumerate()
        {
            assert!(f.errors[k] > 0.0 && f.errors[k].is_finite(), "{f:?}");
            assert!((got - want).abs() < 4.0 * f.errors[k], "param {k}: {f:?}");
        }
        assert!(f.errors[0] < 0.005, "{f:?}");
        // a narrow I range leaves μ_2 and I_0 loose: far larger errors
        let narrow: Vec<_> = pts[..4].to_vec();
        let g = fit_local(&narrow).unwrap();
        assert!(g.errors[2] > 5.0 * f.errors[2], "{g:?}");
    }

    #[test]
    fn chi_is_recovered_linear_and_quadratic() {
        let truth = NonLocal { nu: 8.0, nu2: 6.0 };
        let pts: Vec<_> = [0.05, 0.1, 0.2, 0.35, 0.5, 0.7]
            .iter()
            .map(|&y| (y, truth.relaxation_length(y).unwrap(), Some(0.01)))
            .collect();
        let q = fit_chi(&pts, true).unwrap();
        assert!((q.chi.nu - 8.0).abs() < 1e-6, "{q:?}");
        assert!((q.chi.nu2 - 6.0).abs() < 1e-5, "{q:?}");
        // the linear form through these points is biased (ν absorbs ν₂)
        let l = fit_chi(&pts, false).unwrap();
        assert!(l.chi.nu > 8.0 && l.chi.nu2 == 0.0, "{l:?}");
        let lin = NonLocal { nu: 8.0, nu2: 0.0 };
        let pl: Vec<_> = [0.3, 0.6, 0.9]
            .iter()
            .map(|&y| (y, lin.relaxation_length(y).unwrap(), None))
            .collect();
        assert!((fit_chi(&pl, false).unwrap().chi.nu - 8.0).abs() < 1e-9);
        assert!(fit_chi(&[(1.5, 2.0, None)], false).is_none());
    }

    #[test]
    fn ell_divergence_recovers_mu_c_and_nu() {
        // ℓ = √(ν μ_c/(μ_c − μ)) for μ_c = 0.27, ν = 5, with 2 % errors
        let (mu_c, nu): (f64, f64) = (0.27, 5.0);
        let pts: Vec<(f64, f64, f64)> = [0.215, 0.225, 0.235, 0.245, 0.255]
            .iter()
            .map(|&m| {
                let l = (nu * mu_c / (mu_c - m)).sqrt();
                (m, l, 0.02 * l)
            })
            .collect();
        let f = fit_ell_divergence(&pts).unwrap();
        assert!((f.mu_c - mu_c).abs() < 1e-9, "{f:?}");
        assert!((f.nu - nu).abs() < 1e-8, "{f:?}");
        assert!(f.mu_c_err > 0.0 && f.nu_err > 0.0);
        // the error of μ_c grows with the points' errors
        let noisy: Vec<_> = pts.iter().map(|&(m, l, e)| (m, l, 5.0 * e)).collect();
        assert!(fit_ell_divergence(&noisy).unwrap().mu_c_err > 4.0 * f.mu_c_err);
        // ℓ growing away from yield has no divergence to fit
        let wrong: Vec<_> = pts.iter().map(|&(m, l, e)| (0.5 - m, l, e)).collect();
        assert!(fit_ell_divergence(&wrong).is_none());
        assert!(fit_ell_divergence(&pts[..2]).is_none());
    }
}
