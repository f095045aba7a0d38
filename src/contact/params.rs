//! The contact model of a scenario, derived once (by validation, see
//! [`crate::scenario::Derived::contact`]): the normal and tangential laws
//! it names, and the reference constants the rest of grains reads (the
//! time scales, the servo's damping, the box stiffness of simple shear).

pub use super::laws::linear::{damping_ratio_for_restitution, no_tension_collision};
use super::laws::{
    self, Coulomb, Frictionless, LawInput, Laws, LinearDashpot, NormalLaw, NormalModel,
    PairGeometry, TangentialLaw, TangentialModel, WithLaws,
};

/// How much above the reference force P_w d̄ the stability limit of a law
/// whose stiffness grows with the force (Hertz's) is evaluated: force
/// chains of dense flows carry a few times the mean contact force, and the
/// limit varies only as the force's 1/6 power.
pub const STABILITY_FORCE_FACTOR: f64 = 100.0;

/// The resolved contact model: the laws and reference constants.
#[derive(Debug, Clone, Copy, PartialEq, bevy_ecs::prelude::Resource)]
pub struct ContactParams {
    /// The normal law.
    pub normal: NormalModel,
    /// The tangential law (frictionless at μ_p = 0).
    pub tangential: TangentialModel,
    /// Normal stiffness k_n (the linear law's; for a law whose stiffness
    /// varies, its tangent stiffness at the reference force of a mean pair).
    pub kn: f64,
    /// Tangential stiffness k_t (likewise at the reference force).
    pub kt: f64,
    /// Coulomb coefficient μ_p.
    pub mu: f64,
    /// The normal law's damping constant (ζ of the linear law, α of Tsuji's).
    pub zeta: f64,
    /// A pair's normal dashpot is this × √m_eff (2ζ√k_n for the linear
    /// law; at the reference force for Hertz's).
    pub damp_prefactor: f64,
    /// Effective radius of the reference pair (two mean grains).
    pub reff: f64,
    /// Reference closing speed √(P_w/ρ) of the contact time.
    pub speed: f64,
    /// Reference force P_w d̄.
    pub force: f64,
}

impl ContactParams {
    /// The linear law of stiffness `kn` and restitution `e` with the
    /// Coulomb spring `kt_ratio` k_n and friction `mu` (frictionless when
    /// either is 0), for unit grains (reference pair radius ¼, speed 1,
    /// force 1; only a law whose constants depend on them reads those).
    pub fn new(kn: f64, kt_ratio: f64, mu: f64, e: f64) -> Result<Self, String> {
        let n = LinearDashpot::new(kn, e)?;
        let t = if mu > 0.0 && kt_ratio > 0.0 {
            TangentialModel::Coulomb(Coulomb {
                kt: kt_ratio * kn,
                mu,
            })
        } else {
            TangentialModel::Frictionless(Frictionless)
        };
        Ok(Self {
            normal: NormalModel::Linear(n),
            tangential: t,
            kn,
            kt: kt_ratio * kn,
            mu,
            zeta: n.zeta,
            damp_prefactor: n.damp_prefactor,
            reff: 0.25,
            speed: 1.0,
            force: 1.0,
        })
    }

    /// The model a scenario's contact section names (see
    /// [`laws::resolve`]); `speed` is the reference closing speed.
    pub fn resolve(
        input: &LawInput,
        speed: f64,
        present: &dyn Fn(&str) -> bool,
    ) -> Result<Self, laws::LawError> {
        let (normal, tangential) = laws::resolve(input, present)?;
        let g = input.mean_pair;
        let kn = laws::normal_stiffness(&normal, g, input.force);
        struct Ref(PairGeometry, f64);
        impl WithLaws for Ref {
            type Out = (f64, f64);
            fn run<N: NormalLaw, T: TangentialLaw>(self, l: Laws<N, T>) -> (f64, f64) {
                let delta = l.normal.overlap_at(self.0, self.1);
                (
                    l.normal.damping_constant(),
                    l.tangential.stiffness_at(self.0, delta),
                )
            }
        }
        let (zeta, kt_law) = laws::dispatch(&normal, &tangential, Ref(g, input.force));
        // the linear law's constants exactly as it defines them
        let (damp_prefactor, kt) = match normal {
            NormalModel::Linear(n) => (n.damp_prefactor, input.spec.tangential_ratio * n.kn),
            _ => {
                // the dashpot of the linearised contact at the reference
                // force: c = damp_prefactor √m_eff, ζ_ref = c/(2√(k_n m))
                let c = reference_dashpot(&normal, &tangential, g, input.force);
                (c / g.meff.sqrt(), kt_law)
            }
        };
        Ok(Self {
            normal,
            tangential,
            kn,
            kt,
            mu: input.spec.friction,
            zeta,
            damp_prefactor,
            reff: g.reff,
            speed,
            force: input.force,
        })
    }

    /// Duration of a binary contact between bodies of effective mass
    /// `meff` (and the reference radius and closing speed).
    pub fn contact_time(&self, meff: f64) -> f64 {
        self.contact_time_of(
            PairGeometry {
                meff,
                reff: self.reff,
            },
            self.speed,
        )
    }

    /// Duration of a binary contact of the pair `g` closing at `v`.
    pub fn contact_time_of(&self, g: PairGeometry, v: f64) -> f64 {
        struct Tc(PairGeometry, f64);
        impl WithLaws for Tc {
            type Out = f64;
            fn run<N: NormalLaw, T: TangentialLaw>(self, l: Laws<N, T>) -> f64 {
                l.normal.contact_time(self.0, self.1)
            }
        }
        laws::dispatch(&self.normal, &self.tangential, Tc(g, v))
    }

    /// Largest stable velocity-Verlet step for the lightest pair `meff_min`
    /// (at the reference radius): see [`Self::stability_limit_of`].
    pub fn stability_limit(&self, meff_min: f64) -> f64 {
        self.stability_limit_of(PairGeometry {
            meff: meff_min,
            reff: self.reff,
        })
    }

    /// Largest stable velocity-Verlet step of the pair `g`: normal mode
    /// with damping and the tangential mode of two disks with rotation
    /// ([`Laws::stability_limit`]), at [`STABILITY_FORCE_FACTOR`] times the
    /// reference force (which the linear law does not depend on).
    pub fn stability_limit_of(&self, g: PairGeometry) -> f64 {
        struct Lim(PairGeometry, f64);
        impl WithLaws for Lim {
            type Out = f64;
            fn run<N: NormalLaw, T: TangentialLaw>(self, l: Laws<N, T>) -> f64 {
                l.stability_limit(self.0, self.1)
            }
        }
        laws::dispatch(
            &self.normal,
            &self.tangential,
            Lim(g, STABILITY_FORCE_FACTOR * self.force),
        )
    }

    /// Whether the tangential law exerts a force (μ_p > 0 and k_t > 0).
    pub fn frictional(&self) -> bool {
        !matches!(self.tangential, TangentialModel::Frictionless(_))
    }
}

/// The dashpot `η δ^{1/4}`-like coefficient dF/dδ̇ of the pair `g` at the
/// overlap of `force` (from the law's force: its derivative in δ̇).
fn reference_dashpot(
    normal: &NormalModel,
    tangential: &TangentialModel,
    g: PairGeometry,
    force: f64,
) -> f64 {
    struct C(PairGeometry, f64);
    impl WithLaws for C {
        type Out = f64;
        fn run<N: NormalLaw, T: TangentialLaw>(self, l: Laws<N, T>) -> f64 {
            let p = l.normal.pair(self.0);
            let delta = l.normal.overlap_at(self.0, self.1);
            // f(δ, v) is affine in v while positive
            let f0 = l.normal.force(&p, delta, 0.0);
            let dv = 1e-3;
            (l.normal.force(&p, delta, dv) - f0) / dv
        }
    }
    laws::dispatch(normal, tangential, C(g, force))
}
