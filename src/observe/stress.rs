//! Stress across the gap by slab coarse-graining (Irving–Kirkwood in
//! slabs): the kinetic part from velocity fluctuations about the local mean
//! flow, the contact part from each contact's force and branch vector, the
//! branch vector split over the z bins it crosses in proportion to the
//! length inside each.
//!
//! Sign convention: σ is **compressive-positive** (granular practice), so
//! that P = σ_zz > 0 and, in steady state, ∂σ_zz/∂z = f_z and ∂σ_xz/∂z = f_x
//! with f the body-force density. The contact part of bin b is
//! `σ_ab = 1/(W Δz) Σ_c f_a^{i→j} l_b^{ij} s_c(b)` with `l^{ij} = r_j − r_i`,
//! `f^{i→j}` the force of i on j and `s_c(b)` the fraction of the branch
//! vector inside bin b; the kinetic part is
//! `σ_ab = 1/(W Δz) [Σ m v_a v_b − (Σ m v_a)(Σ m v_b)/Σ m]` over the grain
//! centres in the bin. The shear stress is τ = −σ_xz, positive for the shear
//! driven by a top wall at +V (then dτ/dz = −f_x: τ drops by the applied force
//! per length across each micro-rheometer line, going inward).

/// Add `value · s(b)` to `out[b·stride + channel]` for every bin `b` the
/// segment from `za` to `zb` crosses, `s(b)` being the fraction of the
/// segment's length inside bin b (bins of width `bw` from 0, `nb` bins; a
/// horizontal segment goes whole to the bin of `za`; parts outside are
/// dropped).
#[inline]
pub fn split_segment(
    out: &mut [f64],
    stride: usize,
    nb: usize,
    bw: f64,
    za: f64,
    zb: f64,
    channels: &[(usize, f64)],
) {
    let (a, b) = if za <= zb { (za, zb) } else { (zb, za) };
    let len = b - a;
    if len <= 1e-12 * bw {
        // (for x ≥ 0, `x as usize` is ⌊x⌋; below 0 the test fails either way)
        let k = za / bw;
        if k >= 0.0 && (k as usize) < nb {
            let base = k as usize * stride;
            for &(c, v) in channels {
                out[base + c] += v;
            }
        }
        return;
    }
    // ⌊x⌋ clamped at 0 is `x.max(0) as usize`: no libm floor per contact
    let k0 = (a / bw).max(0.0) as usize;
    if b < 0.0 {
        return;
    }
    let k1 = ((b / bw) as usize).min(nb.saturating_sub(1));
    for k in k0..=k1 {
        let lo = (k as f64 * bw).max(a);
        let hi = ((k + 1) as f64 * bw).min(b);
        if hi <= lo {
            continue;
        }
        let s = (hi - lo) / len;
        let base = k * stride;
        for &(c, v) in channels {
            out[base + c] += v * s;
        }
    }
}

/// The kinetic stress `[Σ m v_a v_b − (Σ m v_a)(Σ m v_b)/Σ m] / area` from
/// the sums of one bin (0 for an empty bin).
#[inline]
pub fn kinetic_stress(mass: f64, mva: f64, mvb: f64, mvab: f64, area: f64) -> f64 {
    if mass > 0.0 {
        (mvab - mva * mvb / mass) / area
    } else {
        0.0
    }
}
