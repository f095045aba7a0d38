//! The tangential part of the contact law: an elastic spring `k_t` whose
//! elongation is kept per contact, rotated into the current tangent plane each
//! step, and capped by Coulomb's `|f_t| ≤ μ_p f_n` (the spring is shortened to
//! the cap while sliding).

use glam::DVec2;

/// Advance the spring `s` by the tangential relative velocity `vt` over `dt`
/// and return the tangential force on the first grain, whether the contact
/// slides, and the energy the slip dissipated this step: the trapezoidal
/// work of the spring force on the tangential displacement minus the change
/// of the spring's energy, `k_t ½(s₀ + s)·v_t dt − ½ k_t (|s|² − |s₀|²)`,
/// which is exactly zero while the contact sticks.
#[inline(always)]
pub fn tangential_force(
    s: &mut DVec2,
    n: DVec2,
    vt: DVec2,
    dt: f64,
    kt: f64,
    mu: f64,
    fn_mag: f64,
) -> (DVec2, bool, f64) {
    // keep the spring in the tangent plane, preserving its length
    let len2 = s.length_squared();
    if len2 > 0.0 {
        let proj = *s - s.dot(n) * n;
        let pl2 = proj.length_squared();
        *s = if pl2 > 0.0 {
            proj * (len2 / pl2).sqrt()
        } else {
            DVec2::ZERO
        };
    }
    let s0 = *s;
    *s += vt * dt;
    let mut ft = -kt * *s;
    let cap = mu * fn_mag;
    let f2 = ft.length_squared();
    if f2 > cap * cap {
        ft *= if f2 > 0.0 { cap / f2.sqrt() } else { 0.0 };
        *s = if kt > 0.0 { -ft / kt } else { DVec2::ZERO };
        let lost = 0.5 * kt * ((s0 + *s).dot(vt) * dt - (s.length_squared() - s0.length_squared()));
        (ft, true, lost)
    } else {
        (ft, false, 0.0)
    }
}
