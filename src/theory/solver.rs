//! A 1D solver of the linearised non-local relation below yield,
//! d² γ̇'' = χ⁻¹(1 − |Y(z)|) γ̇, for any Y(z), with γ̇ prescribed at both ends
//! (where |Y| reaches 1). Second-order finite differences, tridiagonal solve.
//!
//! [`solve_profile`] turns the solution into the fields of a run: the
//! inertial number I(z) (the linearised unknown: d² I'' = χ⁻¹(1 − |Y|) I),
//! the signed shear rate γ̇ = sign(Y) I √(P/ρ)/d (the flow follows the sign
//! of the stress) and the velocity u(z) = u(z_ref) + ∫ γ̇ dz.

use super::NonLocal;

/// The solved fields on the grid.
#[derive(Debug, Clone, PartialEq)]
pub struct SolvedProfile {
    /// Grid, in d.
    pub z: Vec<f64>,
    /// Inertial number I(z) ≥ 0.
    pub i: Vec<f64>,
    /// Signed shear rate γ̇(z), in √(P/ρ)/d.
    pub gammadot: Vec<f64>,
    /// Velocity u(z), in √(P/ρ), equal to `u_ref` at `z_ref`.
    pub u: Vec<f64>,
}

/// Solve the linearised relation for I(z) on [z0, z1] (n interior points)
/// with I = `i0`, `i1` at the ends, then γ̇ and u: `y` is Y(z), `p` the
/// pressure P(z) (in P_w), `rho` the density, `d` the diameter; u is
/// integrated by the trapezoid rule from `u_ref` at the grid point nearest
/// `z_ref`.
#[allow(clippy::too_many_arguments)]
pub fn solve_profile(
    nl: &NonLocal,
    y: impl Fn(f64) -> f64,
    p: impl Fn(f64) -> f64,
    rho: f64,
    d: f64,
    (z0, z1): (f64, f64),
    (i0, i1): (f64, f64),
    n: usize,
    (z_ref, u_ref): (f64, f64),
) -> SolvedProfile {
    let (z, i) = solve_linearised(nl, &y, z0, z1, i0, i1, n);
    let gammadot: Vec<f64> = z
        .iter()
        .zip(&i)
        .map(|(&z, &i)| {
            let sign = if y(z) < 0.0 { -1.0 } else { 1.0 };
            sign * i * (p(z) / rho).sqrt() / d
        })
        .collect();
    let mut u = vec![0.0; z.len()];
    for k in 1..z.len() {
        u[k] = u[k - 1] + 0.5 * (gammadot[k] + gammadot[k - 1]) * (z[k] - z[k - 1]);
    }
    let kr = (0..z.len())
        .min_by(|&a, &b| (z[a] - z_ref).abs().total_cmp(&(z[b] - z_ref).abs()))
        .unwrap_or(0);
    let shift = u_ref - u[kr];
    u.iter_mut().for_each(|v| *v += shift);
    SolvedProfile { z, i, gammadot, u }
}

/// Solve on [z_0, z_1] with `n` interior points; `y` gives Y(z) (|Y| < 1
/// inside), `g0`, `g1` the shear rates at the ends. Returns (z, γ̇) at n + 2
/// points including the ends.
pub fn solve_linearised(
    nl: &NonLocal,
    y: &impl Fn(f64) -> f64,
    z0: f64,
    z1: f64,
    g0: f64,
    g1: f64,
    n: usize,
) -> (Vec<f64>, Vec<f64>) {
    let h = (z1 - z0) / (n + 1) as f64;
    let z: Vec<f64> = (0..n + 2).map(|k| z0 + k as f64 * h).collect();
    // (γ_{k−1} − 2γ_k + γ_{k+1}) / h² − q_k γ_k = 0, q = χ⁻¹(1 − |Y|)
    let mut diag = vec![0.0; n];
    let mut rhs = vec![0.0; n];
    for k in 0..n {
        let q = nl.chi_inv(1.0 - y(z[k + 1]).abs());
        diag[k] = -2.0 - q * h * h;
    }
    rhs[0] -= g0;
    rhs[n - 1] -= g1;
    // Thomas algorithm with unit off-diagonals
    let mut c = vec![0.0; n];
    let mut d = vec![0.0; n];
    c[0] = 1.0 / diag[0];
    d[0] = rhs[0] / diag[0];
    for k in 1..n {
        let m = diag[k] - c[k - 1];
        c[k] = 1.0 / m;
        d[k] = (rhs[k] - d[k - 1]) / m;
    }
    let mut g = vec![0.0; n + 2];
    g[0] = g0;
    g[n + 1] = g1;
    g[n] = d[n - 1];
    for k in (0..n - 1).rev() {
        g[k + 1] = d[k] - c[k] * g[k + 2];
    }
    (z, g)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::theory::micro_rheometer::MicroRheometer;

    #[test]
    fn solver_reproduces_the_analytic_micro_rheometer() {
        let nl = NonLocal::linear(8.0);
        let (yb, ym, hm, hb) = (0.9, -0.5, 5.0, 10.0);
        let mr = MicroRheometer {
            h_m: hm,
            h_b: hb,
            ell_b: nl.relaxation_length(yb).unwrap(),
            ell_m: nl.relaxation_length(ym).unwrap(),
        };
        let edge = hm + hb;
        let y = |z: f64| if z.abs() < hm { ym } else { yb };
        let (z, g) = solve_linearised(&nl, &y, -edge, edge, 1.0, 1.0, 4000);
        // normalise by the centre value: γ̇_b/γ̇_m
        let mid = g[g.len() / 2];
        let ratio = 1.0 / mid;
        assert!(
            (ratio / mr.ratio() - 1.0).abs() < 1e-3,
            "{ratio} vs {}",
            mr.ratio()
        );
        // the whole profile
        for k in (0..z.len()).step_by(97) {
            let want = mr.profile(z[k]) * mid;
            assert!((g[k] - want).abs() < 2e-3 * (1.0 + want), "z = {}", z[k]);
        }
    }

    #[test]
    fn solver_relaxation_length_matches_ell_of_y() {
        // uniform Y: the log-slope far from the far end is −1/ℓ(Y), for the
        // linear and for a quadratic χ
        for nl in [NonLocal::linear(8.0), NonLocal { nu: 8.0, nu2: 4.0 }] {
            for yb in [0.3, 0.8, -0.95] {
                let ell = nl.relaxation_length(yb).unwrap();
                let len = 12.0 * ell;
                let (z, g) = solve_linearised(&nl, &|_| yb, 0.0, len, 1.0, 0.0, 6000);
                let (ka, kb) = (z.len() / 6, z.len() / 3);
                let slope = (g[kb].ln() - g[ka].ln()) / (z[kb] - z[ka]);
                assert!(
                    (-1.0 / slope / ell - 1.0).abs() < 1e-3,
                    "Y = {yb}: {} vs {ell}",
                    -1.0 / slope
                );
            }
        }
    }

    #[test]
    fn profile_symmetries_and_velocity() {
        let nl = NonLocal::linear(8.0);
        let (yb, ym, hm, hb) = (0.9, -0.5, 4.0, 8.0);
        let edge = hm + hb;
        let y = |z: f64| if z.abs() < hm { ym } else { yb };
        let sp = solve_profile(
            &nl,
            y,
            |_| 1.5,
            1.0,
            1.0,
            (-edge, edge),
            (0.02, 0.02),
            2001,
            (0.0, 0.0),
        );
        let n = sp.z.len();
        for k in 0..n {
            // I even, γ̇ even, u odd about the centre
            assert!((sp.i[k] - sp.i[n - 1 - k]).abs() < 1e-12);
            assert!((sp.gammadot[k] - sp.gammadot[n - 1 - k]).abs() < 1e-12);
            assert!((sp.u[k] + sp.u[n - 1 - k]).abs() < 1e-9);
            assert!(sp.i[k] > 0.0);
            // γ̇ follows the sign of Y; I = |γ̇| d/√(P/ρ)
            assert_eq!(sp.gammadot[k] < 0.0, y(sp.z[k]) < 0.0, "z = {}", sp.z[k]);
            assert!((sp.gammadot[k].abs() / 1.5f64.sqrt() - sp.i[k]).abs() < 1e-12);
        }
        // u' = γ̇ (centred differences away from the band edges)
        let k = n / 2 + n / 3;
        let du = (sp.u[k + 1] - sp.u[k - 1]) / (sp.z[k + 1] - sp.z[k - 1]);
        assert!((du - sp.gammadot[k]).abs() < 1e-3 * sp.gammadot[k].abs());
        // equal end values and Y = Y_b everywhere: γ̇ = γ̇_b cosh(z/ℓ)/cosh(H/ℓ)
        let ell = nl.relaxation_length(yb).unwrap();
        let flat = solve_profile(
            &nl,
            |_| yb,
            |_| 1.0,
            1.0,
            1.0,
            (-edge, edge),
            (1.0, 1.0),
            4001,
            (0.0, 0.0),
        );
        let mid = flat.i[flat.z.len() / 2];
        assert!((mid - 1.0 / (edge / ell).cosh()).abs() < 1e-5, "{mid}");
    }
}
