//! A 1D solver of the linearised non-local relation below yield,
//! d² γ̇'' = χ⁻¹(1 − |Y(z)|) γ̇, for any Y(z), with γ̇ prescribed at both ends
//! (where |Y| reaches 1). Second-order finite differences, tridiagonal solve.

use super::NonLocal;

/// Solve on [z_0, z_1] with `n` interior points; `y` gives Y(z) (|Y| < 1
/// inside), `g0`, `g1` the shear rates at the ends. Returns (z, γ̇) at n + 2
/// points including the ends.
pub fn solve_linearised(
    nl: &NonLocal,
    y: impl Fn(f64) -> f64,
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
        let nl = NonLocal { nu: 8.0 };
        let (yb, ym, hm, hb) = (0.9, -0.5, 5.0, 10.0);
        let mr = MicroRheometer {
            h_m: hm,
            h_b: hb,
            ell_b: nl.relaxation_length(yb).unwrap(),
            ell_m: nl.relaxation_length(ym).unwrap(),
        };
        let edge = hm + hb;
        let y = |z: f64| if z.abs() < hm { ym } else { yb };
        let (z, g) = solve_linearised(&nl, y, -edge, edge, 1.0, 1.0, 4000);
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
}
