//! The normal part of the contact law: a linear spring and a dashpot, cut at
//! zero so that contacts never attract.

/// Normal force magnitude `max(0, k_n δ + c δ̇)` for overlap `delta`,
/// approach rate `vn = δ̇` and pair dashpot `damp`.
#[inline(always)]
pub fn normal_force(kn: f64, damp: f64, delta: f64, vn: f64) -> f64 {
    (kn * delta + damp * vn).max(0.0)
}
