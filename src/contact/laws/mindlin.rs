//! Mindlin's tangential law (LAMMPS `granular`: `tangential mindlin`,
//! without its tangential damping): the history spring of
//! [`super::tangential_force`] with the no-slip stiffness of two elastic
//! bodies, `k_t = 8 G* a`, where `a = √(R* δ)` is the contact radius and
//! `G* = E / (4 (2 − ν)(1 + ν))` the effective shear modulus of two grains
//! of the same material, capped by Coulomb's `|f_t| ≤ μ_p f_n`. The spring
//! is a displacement; its force `−k_t s` follows k_t as the overlap
//! changes, and its stored energy is booked as `½ k_t |s|²` with the
//! current k_t (what the overlap change does to it shows in the normal
//! dissipation of the energy budget).

use super::{
    Frictionless, LawError, LawInput, NormalModel, PairGeometry, TangentialEntry, TangentialLaw,
    TangentialModel,
};

/// The name-table entry: `tangential: "mindlin"`, with the `young_modulus`
/// and `poisson_ratio` of the grains (as the `hertz` normal law reads them).
pub const ENTRY: TangentialEntry = TangentialEntry {
    name: "mindlin",
    fields: &["young_modulus", "poisson_ratio"],
    resolve,
};

fn resolve(i: &LawInput, _normal: &NormalModel) -> Result<TangentialModel, LawError> {
    let e = super::required("young_modulus", i.spec.young_modulus, "mindlin")?;
    let nu = super::poisson(i.spec.poisson_ratio, "mindlin")?;
    if i.spec.friction <= 0.0 {
        return Ok(TangentialModel::Frictionless(Frictionless));
    }
    let young = e * i.pressure / i.diameter;
    Ok(TangentialModel::Mindlin(Mindlin {
        g_star: young / (4.0 * (2.0 - nu) * (1.0 + nu)),
        mu: i.spec.friction,
    }))
}

/// Mindlin's law: effective shear modulus G* and Coulomb coefficient μ_p.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mindlin {
    /// Effective shear modulus G* (P_w/d̄ units, as the hertz law's E*).
    pub g_star: f64,
    /// Coulomb coefficient μ_p.
    pub mu: f64,
}

impl TangentialLaw for Mindlin {
    const FRICTION: bool = true;
    /// `8 G* √R*`, so that `k_t = this × √δ`.
    type Pair = f64;

    #[inline(always)]
    fn pair(&self, g: PairGeometry) -> f64 {
        8.0 * self.g_star * g.reff.sqrt()
    }

    #[inline(always)]
    fn stiffness(&self, p: &f64, delta: f64) -> f64 {
        *p * delta.sqrt()
    }

    #[inline(always)]
    fn friction(&self) -> f64 {
        self.mu
    }

    #[inline(always)]
    fn energy_term(&self, kt: f64, s2: f64) -> f64 {
        kt * s2
    }

    #[inline(always)]
    fn energy_of_sum(&self, sum: f64) -> f64 {
        sum
    }

    fn stiffness_at(&self, g: PairGeometry, delta: f64) -> f64 {
        8.0 * self.g_star * (g.reff * delta).sqrt()
    }
}
