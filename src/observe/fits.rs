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

/// Result of [`fit_exp_relaxation`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RelaxationFit {
    /// Coefficient of e^{z/ℓ}.
    pub plus: f64,
    /// Coefficient of e^{−z/ℓ}.
    pub minus: f64,
    /// Relaxation length ℓ.
    pub ell: f64,
    /// Root-mean-square residual.
    pub rms: f64,
}

/// Least-squares fit of `y = a e^{z/ℓ} + b e^{−z/ℓ}` (the linearised
/// non-local rheology away from a shear band), ℓ searched in
/// `[l_min, l_max]`, (a, b) solved linearly for each ℓ.
pub fn fit_exp_relaxation(z: &[f64], y: &[f64], l_min: f64, l_max: f64) -> RelaxationFit {
    let pts = pts(z, y);
    if pts.len() < 3 {
        return RelaxationFit {
            plus: f64::NAN,
            minus: f64::NAN,
            ell: f64::NAN,
            rms: f64::NAN,
        };
    }
    // centre z for conditioning
    let zm = pts.iter().map(|p| p.0).sum::<f64>() / pts.len() as f64;
    let solve = |l: f64| {
        let (mut pp, mut pm, mut mm, mut py, mut my) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &(z, y) in &pts {
            let (e, f) = (((z - zm) / l).exp(), (-(z - zm) / l).exp());
            pp += e * e;
            pm += e * f;
            mm += f * f;
            py += e * y;
            my += f * y;
        }
        let det = pp * mm - pm * pm;
        let (a, b) = if det.abs() > 1e-300 {
            ((py * mm - my * pm) / det, (my * pp - py * pm) / det)
        } else {
            (0.0, 0.0)
        };
        let r: f64 = pts
            .iter()
            .map(|&(z, y)| (y - a * ((z - zm) / l).exp() - b * (-(z - zm) / l).exp()).powi(2))
            .sum();
        (a, b, r)
    };
    let ell = minimise_log(|l| solve(l).2, l_min, l_max);
    let (a, b, r) = solve(ell);
    RelaxationFit {
        plus: a * (-zm / ell).exp(),
        minus: b * (zm / ell).exp(),
        ell,
        rms: (r / pts.len() as f64).sqrt(),
    }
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
