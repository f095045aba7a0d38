//! Fits and derivatives of profiles: the smooth derivative that gives γ̇(z),
//! `A cosh(z/ξ)` for δZ(z), the exponential relaxation `a e^{z/ℓ} + b e^{−z/ℓ}`
//! of γ̇(z) for ℓ, and the level crossings that give γ̇_b and γ̇_m. Every
//! routine skips non-finite points, so empty bins do no harm.

/// Derivative of `y(z)` by a Gaussian-weighted local linear least-squares
/// fit of width `sigma` around each point (cut at 3σ). Exact for a linear
/// profile; NaN where fewer than two finite points lie in the window.
pub fn smooth_derivative(z: &[f64], y: &[f64], sigma: f64) -> Vec<f64> {
    let mut out = vec![f64::NAN; z.len()];
    for (k, &z0) in z.iter().enumerate() {
        let (mut sw, mut sz, mut sy, mut szz, mut szy) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let mut n = 0;
        for (&zj, &yj) in z.iter().zip(y) {
            let u = zj - z0;
            if !yj.is_finite() || u.abs() > 3.0 * sigma {
                continue;
            }
            let w = (-0.5 * u * u / (sigma * sigma)).exp();
            sw += w;
            sz += w * u;
            sy += w * yj;
            szz += w * u * u;
            szy += w * u * yj;
            n += 1;
        }
        let det = sw * szz - sz * sz;
        if n >= 2 && det > 1e-12 * sw * sw * sigma * sigma {
            out[k] = (sw * szy - sz * sy) / det;
        }
    }
    out
}

/// Minimise `f` over `[lo, hi]` in log scale: a coarse scan then a
/// golden-section refinement. Returns the argument.
pub fn minimise_log(f: impl Fn(f64) -> f64, lo: f64, hi: f64) -> f64 {
    let (a, b) = (lo.ln(), hi.ln());
    let n = 60;
    let mut best = (f64::INFINITY, a);
    for k in 0..=n {
        let t = a + (b - a) * k as f64 / n as f64;
        let v = f(t.exp());
        if v < best.0 {
            best = (v, t);
        }
    }
    let h = (b - a) / n as f64;
    let (mut l, mut r) = (best.1 - h, best.1 + h);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = r - g * (r - l);
    let mut d = l + g * (r - l);
    let (mut fc, mut fd) = (f(c.exp()), f(d.exp()));
    for _ in 0..60 {
        if fc < fd {
            r = d;
            d = c;
            fd = fc;
            c = r - g * (r - l);
            fc = f(c.exp());
        } else {
            l = c;
            c = d;
            fc = fd;
            d = l + g * (r - l);
            fd = f(d.exp());
        }
    }
    (0.5 * (l + r)).exp()
}

/// Result of [`fit_cosh`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoshFit {
    /// Amplitude A.
    pub a: f64,
    /// Length ξ.
    pub xi: f64,
    /// Root-mean-square residual.
    pub rms: f64,
}

/// Least-squares fit of `y = A cosh(z/ξ)` (z from the cell centre), ξ
/// searched in `[xi_min, xi_max]`, A solved linearly for each ξ.
pub fn fit_cosh(z: &[f64], y: &[f64], xi_min: f64, xi_max: f64) -> CoshFit {
    let pts: Vec<(f64, f64)> = pts(z, y);
    let solve = |xi: f64| {
        let (mut cy, mut cc) = (0.0, 0.0);
        for &(z, y) in &pts {
            let c = (z / xi).cosh();
            cy += c * y;
            cc += c * c;
        }
        let a = if cc > 0.0 { cy / cc } else { 0.0 };
        let r: f64 = pts
            .iter()
            .map(|&(z, y)| (y - a * (z / xi).cosh()).powi(2))
            .sum();
        (a, r)
    };
    if pts.len() < 2 {
        return CoshFit {
            a: f64::NAN,
            xi: f64::NAN,
            rms: f64::NAN,
        };
    }
    let xi = minimise_log(|xi| solve(xi).1, xi_min, xi_max);
    let (a, r) = solve(xi);
    CoshFit {
        a,
        xi,
        rms: (r / pts.len() as f64).sqrt(),
    }
}

/// χ²/dof above which a relaxation fit is flagged as poor: the model
/// a e^{z/ℓ} + b e^{−z/ℓ} does not describe the profile within its errors
/// (with honest errors χ²/dof scatters around 1 by ~√(2/dof)).
pub const POOR_CHI2_DOF: f64 = 3.0;

/// Result of [`fit_exp_relaxation`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelaxationFit {
    /// Coefficient of e^{z/ℓ}.
    pub plus: f64,
    /// Coefficient of e^{−z/ℓ}.
    pub minus: f64,
    /// Relaxation length ℓ.
    pub ell: f64,
    /// Standard error of ℓ: half the interval where χ² stays within
    /// Δχ² = max(1, χ²/dof) of its minimum (infinite when a side is open
    /// inside the search range).
    pub ell_err: f64,
    /// χ² per degree of freedom (points − 3).
    pub chi2_dof: f64,
    /// Points fitted.
    pub points: usize,
}

impl RelaxationFit {
    /// The fitted y at z.
    pub fn at(&self, z: f64) -> f64 {
        self.plus * (z / self.ell).exp() + self.minus * (-z / self.ell).exp()
    }

    /// χ²/dof above [`POOR_CHI2_DOF`].
    pub fn poor(&self) -> bool {
        self.chi2_dof.is_nan() || self.chi2_dof > POOR_CHI2_DOF
    }
}

/// Weighted least-squares fit of `y = a e^{z/ℓ} + b e^{−z/ℓ}` (the
/// linearised non-local rheology in a homogeneous stress field) to
/// `(z, y, σ_y)` points, weights 1/σ²; ℓ searched in `[l_min, l_max]`,
/// (a, b) solved linearly for each ℓ, ℓ's error from the χ² profile (see
/// [`RelaxationFit`]). Points with a non-finite value or a non-positive
/// error are skipped; `None` with fewer than 4 points. The one routine of
/// the `Rheology` observable and of the `ell` figure.
pub fn fit_exp_relaxation(
    pts: &[(f64, f64, f64)],
    l_min: f64,
    l_max: f64,
) -> Option<RelaxationFit> {
    let pts: Vec<(f64, f64, f64)> = pts
        .iter()
        .copied()
        .filter(|&(z, y, e)| z.is_finite() && y.is_finite() && e.is_finite() && e > 0.0)
        .collect();
    if pts.len() < 4 {
        return None;
    }
    // centre z for conditioning
    let zm = pts.iter().map(|p| p.0).sum::<f64>() / pts.len() as f64;
    let solve = |l: f64| {
        let (mut pp, mut pm, mut mm, mut py, mut my) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &(z, y, s) in &pts {
            let w = 1.0 / (s * s);
            let (e, f) = (((z - zm) / l).exp(), (-(z - zm) / l).exp());
            pp += w * e * e;
            pm += w * e * f;
            mm += w * f * f;
            py += w * e * y;
            my += w * f * y;
        }
        let det = pp * mm - pm * pm;
        if det.is_nan() || det.abs() <= 1e-14 * pp * mm {
            return None;
        }
        let (a, b) = ((py * mm - my * pm) / det, (my * pp - py * pm) / det);
        let c: f64 = pts
            .iter()
            .map(|&(z, y, s)| {
                ((y - a * ((z - zm) / l).exp() - b * (-(z - zm) / l).exp()) / s).powi(2)
            })
            .sum();
        Some((a, b, c))
    };
    let chi2 = |l: f64| solve(l).map_or(f64::INFINITY, |r| r.2);
    let ell = minimise_log(chi2, l_min, l_max);
    let (a, b, cmin) = solve(ell)?;
    let dof = (pts.len() - 3) as f64;
    let delta = (cmin / dof).max(1.0);
    // walk out on a log grid until χ² rises by delta on each side
    let bound = |dir: f64| -> f64 {
        let mut l = ell;
        for _ in 0..2000 {
            l *= (dir * 0.005f64).exp();
            if !(l_min..=l_max).contains(&l) {
                return f64::INFINITY;
            }
            if chi2(l) > cmin + delta {
                return l;
            }
        }
        f64::INFINITY
    };
    let (l_lo, l_hi) = (bound(-1.0), bound(1.0));
    let ell_err = if l_lo.is_finite() && l_hi.is_finite() {
        0.5 * (l_hi - l_lo)
    } else {
        f64::INFINITY
    };
    Some(RelaxationFit {
        plus: a * (-zm / ell).exp(),
        minus: b * (zm / ell).exp(),
        ell,
        ell_err,
        chi2_dof: cmin / dof,
        points: pts.len(),
    })
}

fn pts(z: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    z.iter()
        .zip(y)
        .filter(|(z, y)| z.is_finite() && y.is_finite())
        .map(|(&z, &y)| (z, y))
        .collect()
}

/// Linear interpolation of `y` at `z0` (z increasing; NaN outside or next to a NaN).
pub fn interpolate(z: &[f64], y: &[f64], z0: f64) -> f64 {
    for k in 1..z.len() {
        if z[k - 1] <= z0 && z0 <= z[k] {
            let t = (z0 - z[k - 1]) / (z[k] - z[k - 1]);
            return y[k - 1] + t * (y[k] - y[k - 1]);
        }
    }
    f64::NAN
}

/// The two positions where `|y|` comes down through `level` walking in from
/// each end of the profile (z increasing): the outermost crossings, as for
/// the points where Y crosses 1 between a boundary shear band and a bulk
/// below yield. NaN for a side without crossing.
pub fn inward_crossings(z: &[f64], y: &[f64], level: f64) -> [f64; 2] {
    let valid: Vec<usize> = (0..z.len()).filter(|&k| y[k].is_finite()).collect();
    let cross = |a: usize, b: usize| {
        let (ya, yb) = (y[a].abs() - level, y[b].abs() - level);
        z[a] + (z[b] - z[a]) * ya / (ya - yb)
    };
    let mut out = [f64::NAN; 2];
    for w in valid.windows(2) {
        if y[w[0]].abs() >= level && y[w[1]].abs() < level {
            out[0] = cross(w[0], w[1]);
            break;
        }
    }
    for w in valid.windows(2).rev() {
        if y[w[1]].abs() >= level && y[w[0]].abs() < level {
            out[1] = cross(w[0], w[1]);
            break;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Synthetic relaxation with ±2 % alternating noise and 3 % error bars:
    /// ℓ within a few % with a finite error below 0.5, χ²/dof ≈ (2/3)² < 1.
    #[test]
    fn relaxation_fit_recovers_ell_with_an_error() {
        let (a, b, l) = (0.01, 0.004, 4.0);
        let pts: Vec<_> = (0..21)
            .map(|k| {
                let z = -10.0 + k as f64;
                let g = a * (z / l).exp() + b * (-z / l).exp();
                let noise = if k % 2 == 0 { 1.0 } else { -1.0 } * 0.02 * g;
                (z, g + noise, 0.03 * g)
            })
            .collect();
        let f = fit_exp_relaxation(&pts, 0.2, 500.0).unwrap();
        assert!((f.ell - l).abs() < 0.2, "{f:?}");
        assert!(f.ell_err > 0.0 && f.ell_err < 0.5, "{f:?}");
        assert!((f.at(0.0) - (a + b)).abs() < 0.05 * (a + b));
        assert!(f.chi2_dof < 1.0 && !f.poor(), "{f:?}");
        assert!(fit_exp_relaxation(&pts[..3], 0.2, 500.0).is_none());
        // errors 10 times too small: χ²/dof ≈ 44, flagged, and ℓ's error
        // grows with √(χ²/dof) instead of shrinking tenfold
        let tight: Vec<_> = pts.iter().map(|&(z, g, e)| (z, g, 0.1 * e)).collect();
        let t = fit_exp_relaxation(&tight, 0.2, 500.0).unwrap();
        assert!(t.poor() && t.chi2_dof > 20.0, "{t:?}");
        assert!(t.ell_err > 0.5 * f.ell_err, "{t:?} vs {f:?}");
    }
}
