//! Contact laws as sub-models, each in its own file, as LAMMPS' `granular`
//! pair style splits its normal, damping, tangential and rolling models: a
//! [`NormalLaw`] (force, damping, stored energy, contact time, stability
//! limit) and a [`TangentialLaw`] (the history spring's stiffness and the
//! Coulomb cap), each owning its parameters and its per-pair constants. The
//! kernel is generic over both, so every combination is monomorphised.
//!
//! A scenario picks them by name (`contact.normal`, `contact.tangential`)
//! from [`NORMAL_LAWS`] and [`TANGENTIAL_LAWS`]; [`dispatch`] hands the
//! resolved pair of laws, as types, to whatever needs them (the contact
//! plugins schedule their systems through it). Rolling or twisting
//! resistance and cohesion would be further traits of the same shape (a
//! per-pair constant, a force or torque from the pair's kinematics, a
//! stored energy), each a type parameter of the kernel with a "none" law
//! that compiles to nothing, as [`Frictionless`] does for the tangential
//! part.
//!
//! To add a law: write its file (the law, its `Pair` constants, its trait
//! impl and its `resolve` from the scenario), then register it here: a
//! variant of [`NormalModel`] (or [`TangentialModel`]), an entry in its
//! name table, and an arm in its `visit`.

pub mod coulomb;
pub mod hertz;
pub mod linear;
pub mod mindlin;

pub use coulomb::{Coulomb, Frictionless, tangential_force, tangential_spring};
pub use hertz::Hertz;
pub use linear::LinearDashpot;
pub use mindlin::Mindlin;

use crate::scenario::ContactSpec;
use glam::DVec2;

/// What a law needs to know of a pair to derive its constants: effective
/// mass and radius (a glued wall grain counts as infinitely heavy, with its
/// radius).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairGeometry {
    /// Effective mass m_i m_j/(m_i + m_j), or the free grain's mass
    /// against a wall grain.
    pub meff: f64,
    /// Effective radius r_i r_j/(r_i + r_j).
    pub reff: f64,
}

/// A normal contact law: the force along the normal as a function of
/// overlap δ and approach rate δ̇, never attractive.
pub trait NormalLaw: Copy + Send + Sync + std::fmt::Debug + 'static {
    /// Constants of one pair, derived from its [`PairGeometry`] at every
    /// neighbour-list build (`()` when there are none).
    type Pair: Copy + Default + Send + Sync + std::fmt::Debug + 'static;
    /// The constants of a pair.
    fn pair(&self, g: PairGeometry) -> Self::Pair;
    /// Normal force magnitude (≥ 0) at overlap `delta` > 0 and approach
    /// rate `vn` = δ̇.
    fn force(&self, p: &Self::Pair, delta: f64, vn: f64) -> f64;
    /// One contact's term of the stored-energy sum: the kernel sums these
    /// and [`Self::energy_of_sum`] turns the sum into twice the stored
    /// normal energy (so that a law with a common factor applies it once).
    fn energy_term(&self, p: &Self::Pair, delta: f64) -> f64;
    /// Twice the stored normal energy of contacts whose terms sum to `sum`.
    fn energy_of_sum(&self, sum: f64) -> f64;
    /// Duration of a binary collision of a pair closing at speed `v`.
    fn contact_time(&self, g: PairGeometry, v: f64) -> f64;
    /// Tangent stiffness dF/dδ of a pair carrying the force `force`.
    fn stiffness_at(&self, g: PairGeometry, force: f64) -> f64;
    /// Largest stable velocity-Verlet step of the normal mode of a pair
    /// carrying at most `force`.
    fn stability_limit(&self, g: PairGeometry, force: f64) -> f64;
    /// Overlap of a pair carrying the static force `force`.
    fn overlap_at(&self, g: PairGeometry, force: f64) -> f64;
    /// The law's damping constant (ζ of the linear law, α of Tsuji's),
    /// reported as `zeta` in `meta.json`.
    fn damping_constant(&self) -> f64;
}

/// A tangential contact law: a spring on the tangential displacement kept
/// per contact, capped by Coulomb's `|f_t| ≤ μ_p f_n` (see
/// [`tangential_force`]), with a stiffness that may depend on the overlap.
pub trait TangentialLaw: Copy + Send + Sync + std::fmt::Debug + 'static {
    /// Whether there is a tangential force at all: `false` compiles the
    /// tangential code and the spring history out of the kernel.
    const FRICTION: bool;
    /// Constants of one pair (`()` when there are none).
    type Pair: Copy + Default + Send + Sync + std::fmt::Debug + 'static;
    /// The constants of a pair.
    fn pair(&self, g: PairGeometry) -> Self::Pair;
    /// Tangential stiffness k_t of a pair at overlap `delta`.
    fn stiffness(&self, p: &Self::Pair, delta: f64) -> f64;
    /// Coulomb coefficient μ_p.
    fn friction(&self) -> f64;
    /// One contact's term of the stored-energy sum, from its stiffness
    /// `kt` and spring elongation `s2` = |s|² (see
    /// [`NormalLaw::energy_term`]).
    fn energy_term(&self, kt: f64, s2: f64) -> f64;
    /// Twice the stored tangential energy of contacts whose terms sum to `sum`.
    fn energy_of_sum(&self, sum: f64) -> f64;
    /// Tangential stiffness of a pair of geometry `g` at overlap `delta`.
    fn stiffness_at(&self, g: PairGeometry, delta: f64) -> f64;
}

/// A normal law and a tangential law: what the contact kernel is generic over.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Laws<N, T> {
    /// The normal law.
    pub normal: N,
    /// The tangential law.
    pub tangential: T,
}

/// One surface contact's force from [`Laws::surface_force`].
#[derive(Debug, Clone, Copy)]
pub struct SurfaceForce {
    /// The force on the contact's first body (the surface: a rigid body or
    /// a profiled wall), whose velocity relative to the grain was given.
    pub f: DVec2,
    /// The torque coefficient n × f_t (the grain's torque is −r times it).
    pub c: f64,
    /// Whether the tangential spring slid (Coulomb cap reached).
    pub sliding: bool,
    /// The tangential stiffness at this overlap (0 without friction).
    pub kt: f64,
}

impl<N: NormalLaw, T: TangentialLaw> Laws<N, T> {
    /// The force of a grain–surface contact (grain–body, grain–profiled
    /// wall): the normal law at overlap `delta` and normal velocity
    /// `vrel · n`, then the tangential spring `hist` with friction `mu`.
    /// `vrel` is the surface's velocity less the grain's at the contact, `n`
    /// points from the surface to the grain. The disk–disk kernel keeps its
    /// own copy of these lines (its energy accounting and its hot loop).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub fn surface_force(
        &self,
        pc: &(N::Pair, T::Pair),
        delta: f64,
        n: DVec2,
        vrel: DVec2,
        hist: &mut DVec2,
        dt: f64,
        mu: f64,
    ) -> SurfaceForce {
        let vn = vrel.dot(n);
        let fn_mag = self.normal.force(&pc.0, delta, vn);
        let mut out = SurfaceForce {
            f: -fn_mag * n,
            c: 0.0,
            sliding: false,
            kt: 0.0,
        };
        if T::FRICTION {
            let vt = vrel - vn * n;
            out.kt = self.tangential.stiffness(&pc.1, delta);
            let (ft, sliding, _lost) = tangential_force(hist, n, vt, dt, out.kt, mu, fn_mag);
            out.f += ft;
            out.c = n.perp_dot(ft);
            out.sliding = sliding;
        }
        out
    }

    /// Both laws' constants of a pair.
    #[inline(always)]
    pub fn pair(&self, g: PairGeometry) -> (N::Pair, T::Pair) {
        (self.normal.pair(g), self.tangential.pair(g))
    }

    /// Largest stable velocity-Verlet step of a pair carrying at most
    /// `force`: the normal mode's, and the tangential mode of two disks
    /// with rotation, `ω_t² = 3 k_t / m_eff`, at the overlap of that force.
    pub fn stability_limit(&self, g: PairGeometry, force: f64) -> f64 {
        let normal = self.normal.stability_limit(g, force);
        let mu = self.tangential.friction();
        let kt = self
            .tangential
            .stiffness_at(g, self.normal.overlap_at(g, force));
        if T::FRICTION && mu > 0.0 && kt > 0.0 {
            let wt = (3.0 * kt / g.meff).sqrt();
            normal.min(2.0 / wt)
        } else {
            normal
        }
    }
}

/// The normal laws a scenario can name (see [`NORMAL_LAWS`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NormalModel {
    /// `linear`: the linear spring-dashpot.
    Linear(LinearDashpot),
    /// `hertz`: Hertz's δ^{3/2} with Tsuji's damping.
    Hertz(Hertz),
}

/// The tangential laws a scenario can name (see [`TANGENTIAL_LAWS`]), and
/// the frictionless law any of them becomes at μ_p = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TangentialModel {
    /// No tangential force.
    Frictionless(Frictionless),
    /// `coulomb`: constant k_t with the Coulomb cap.
    Coulomb(Coulomb),
    /// `mindlin`: Mindlin's k_t = 8 G* a with the Coulomb cap.
    Mindlin(Mindlin),
}

/// What a law's `resolve` reads: the scenario's contact section and the
/// scales its dimensionless parameters are given in.
#[derive(Debug, Clone, Copy)]
pub struct LawInput<'a> {
    /// The `contact` section.
    pub spec: &'a ContactSpec,
    /// Wall pressure P_w (the stress unit).
    pub pressure: f64,
    /// Mean grain diameter d̄ (the length unit).
    pub diameter: f64,
    /// Geometry of a pair of mean grains (the reference pair).
    pub mean_pair: PairGeometry,
    /// The reference force P_w d̄ (the mean contact force of a dense
    /// packing under P_w is of this order).
    pub force: f64,
}

/// A law's parameter error: the field under `contact.` and the message.
pub type LawError = (&'static str, String);

/// A normal law's entry in the name table.
pub struct NormalEntry {
    /// The name a scenario gives in `contact.normal`.
    pub name: &'static str,
    /// The `contact` fields the law reads (besides `restitution`).
    pub fields: &'static [&'static str],
    /// The law from the scenario's parameters.
    pub resolve: fn(&LawInput) -> Result<NormalModel, LawError>,
}

/// A tangential law's entry in the name table.
pub struct TangentialEntry {
    /// The name a scenario gives in `contact.tangential`.
    pub name: &'static str,
    /// The `contact` fields the law reads (besides `friction`).
    pub fields: &'static [&'static str],
    /// The law from the scenario's parameters and the resolved normal law
    /// (as the frictionless law when μ_p = 0 or its stiffness is 0).
    pub resolve: fn(&LawInput, &NormalModel) -> Result<TangentialModel, LawError>,
}

/// The normal laws by name; the first is the default.
pub const NORMAL_LAWS: &[NormalEntry] = &[linear::ENTRY, hertz::ENTRY];

/// The tangential laws by name; the first is the default.
pub const TANGENTIAL_LAWS: &[TangentialEntry] = &[coulomb::ENTRY, mindlin::ENTRY];

/// Something to run with the scenario's laws as types (see [`dispatch`]).
pub trait WithLaws {
    /// What it returns.
    type Out;
    /// Run with the laws `laws`.
    fn run<N: NormalLaw, T: TangentialLaw>(self, laws: Laws<N, T>) -> Self::Out;
}

/// Something to run with a normal law as a type (see [`NormalModel::visit`]).
pub trait WithNormal {
    /// What it returns.
    type Out;
    /// Run with the normal law `n`.
    fn run<N: NormalLaw>(self, n: N) -> Self::Out;
}

impl NormalModel {
    /// Run `v` with this law as a type: the one match over normal laws.
    pub fn visit<V: WithNormal>(&self, v: V) -> V::Out {
        match *self {
            NormalModel::Linear(n) => v.run(n),
            NormalModel::Hertz(n) => v.run(n),
        }
    }
}

impl TangentialModel {
    /// Run `v` with this law and the normal law `normal` as types: the one
    /// match over tangential laws.
    pub fn visit<N: NormalLaw, V: WithLaws>(&self, normal: N, v: V) -> V::Out {
        match *self {
            TangentialModel::Frictionless(t) => v.run(Laws {
                normal,
                tangential: t,
            }),
            TangentialModel::Coulomb(t) => v.run(Laws {
                normal,
                tangential: t,
            }),
            TangentialModel::Mindlin(t) => v.run(Laws {
                normal,
                tangential: t,
            }),
        }
    }
}

/// Run `v` with the laws of `normal` and `tangential` as types: where a
/// model becomes a monomorphised kernel.
pub fn dispatch<V: WithLaws>(normal: &NormalModel, tangential: &TangentialModel, v: V) -> V::Out {
    struct Step<'a, V>(&'a TangentialModel, V);
    impl<V: WithLaws> WithNormal for Step<'_, V> {
        type Out = V::Out;
        fn run<N: NormalLaw>(self, n: N) -> V::Out {
            self.0.visit(n, self.1)
        }
    }
    normal.visit(Step(tangential, v))
}

/// The tangent stiffness of `normal` for the pair `g` carrying `force`
/// (what a constant-stiffness tangential law scales with).
pub fn normal_stiffness(normal: &NormalModel, g: PairGeometry, force: f64) -> f64 {
    struct K(PairGeometry, f64);
    impl WithNormal for K {
        type Out = f64;
        fn run<N: NormalLaw>(self, n: N) -> f64 {
            n.stiffness_at(self.0, self.1)
        }
    }
    normal.visit(K(g, force))
}

/// The laws a contact section names, resolved: an unknown name, a
/// parameter of a law not chosen, or a bad parameter is an error on its
/// field (`present` says whether a field is written in the scenario file).
pub fn resolve(
    input: &LawInput,
    present: &dyn Fn(&str) -> bool,
) -> Result<(NormalModel, TangentialModel), LawError> {
    let s = input.spec;
    let names = |v: &mut dyn Iterator<Item = &'static str>| v.collect::<Vec<_>>().join(", ");
    let ne = NORMAL_LAWS
        .iter()
        .find(|e| e.name == s.normal)
        .ok_or_else(|| {
            (
                "normal",
                format!(
                    "unknown normal law \"{}\"; the known ones are {}",
                    s.normal,
                    names(&mut NORMAL_LAWS.iter().map(|e| e.name))
                ),
            )
        })?;
    let te = TANGENTIAL_LAWS
        .iter()
        .find(|e| e.name == s.tangential)
        .ok_or_else(|| {
            (
                "tangential",
                format!(
                    "unknown tangential law \"{}\"; the known ones are {}",
                    s.tangential,
                    names(&mut TANGENTIAL_LAWS.iter().map(|e| e.name))
                ),
            )
        })?;
    // a parameter written for a law the scenario does not use does nothing:
    // say so rather than ignore it
    let used = |f: &str| ne.fields.contains(&f) || te.fields.contains(&f);
    let owners = NORMAL_LAWS
        .iter()
        .map(|e| (e.name, "normal", e.fields))
        .chain(
            TANGENTIAL_LAWS
                .iter()
                .map(|e| (e.name, "tangential", e.fields)),
        );
    for (name, kind, fields) in owners {
        for &f in fields {
            if !used(f) && present(f) {
                return Err((
                    f,
                    format!(
                        "is a parameter of the {name} {kind} law, which this scenario does not use \
                         (contact.normal: \"{}\", contact.tangential: \"{}\")",
                        ne.name, te.name
                    ),
                ));
            }
        }
    }
    let normal = (ne.resolve)(input)?;
    let tangential = (te.resolve)(input, &normal)?;
    Ok((normal, tangential))
}

/// A required positive finite parameter of a law.
pub(crate) fn required(field: &'static str, v: Option<f64>, law: &str) -> Result<f64, LawError> {
    match v {
        None => Err((field, format!("the {law} law needs it"))),
        Some(x) => crate::scenario::check_positive(x)
            .map(|()| x)
            .map_err(|m| (field, m)),
    }
}

/// Poisson's ratio of a law: in (−1, 0.5).
pub(crate) fn poisson(v: Option<f64>, law: &str) -> Result<f64, LawError> {
    match v {
        None => Err(("poisson_ratio", format!("the {law} law needs it"))),
        Some(x) if x > -1.0 && x < 0.5 => Ok(x),
        Some(x) => Err(("poisson_ratio", format!("must be in (-1, 0.5), got {x}"))),
    }
}
