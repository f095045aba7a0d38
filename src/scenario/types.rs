//! The serde types of a scenario. Every field has a default, so a scenario
//! file only states what differs from the paper's frictional shear cell.

use serde::{Deserialize, Serialize};

/// A whole experiment: the cell, its grains and contacts, how it is driven,
/// how long it runs and what is measured.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// A short name, written into the run metadata.
    pub name: String,
    /// Seed of the random generator: it fixes the packing and hence the whole run.
    pub seed: u64,
    /// The mobile grains.
    pub grains: GrainsSpec,
    /// The periodic cell.
    pub cell: CellSpec,
    /// The contact law.
    pub contact: ContactSpec,
    /// The two rough walls and the pressure servo.
    pub walls: WallsSpec,
    /// Time stepping and neighbour list.
    pub time: TimeSpec,
    /// Preparation, warm-up and measurement lengths.
    pub run: RunSpec,
    /// Body-force zones (the paper's buffer layers, the micro-rheometer, or any zone).
    pub forcing: Vec<Forcing>,
    /// What to measure.
    pub observables: Vec<Observable>,
    /// Extra plugins by name, each with its own parameters.
    pub plugins: Vec<PluginSpec>,
    /// Rigid bodies of any shape (see `crate::bodies`); left out of the
    /// resolved scenario when there is none.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub bodies: Vec<super::BodySpec>,
    /// Limits that stop a run that has gone unphysical.
    pub watchdog: WatchdogSpec,
    /// Homogeneous simple shear without walls instead of the shear cell:
    /// a box periodic in x and, through Lees–Edwards images, in z, sheared
    /// at an imposed inertial number under the pressure `walls.pressure`
    /// (see `crate::simple_shear`). Absent for the walled cell.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub simple_shear: Option<SimpleShearSpec>,
    /// Limits of the run's size, checked before allocating (see
    /// `scenario::limits`); left out of the resolved scenario when default.
    #[serde(skip_serializing_if = "super::LimitsSpec::is_default")]
    pub limits: super::LimitsSpec,
}

/// Periodic simple shear at imposed pressure (Lees–Edwards boundaries, the
/// box height servo-controlled to hold σ_zz = P, P = `walls.pressure`):
/// the set-up of da Cruz et al. 2005 and Peyneau & Roux 2008. The run's
/// strain is γ̇ t; `run.warmup_strain` (compaction included) is skipped
/// by the averages, `run.strain` is measured.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct SimpleShearSpec {
    /// Imposed inertial number I = γ̇ d / √(P/ρ) (d the mean diameter).
    pub inertial_number: f64,
    /// Relaxation time τ_s of the height servo, in contact times t_c:
    /// ḣ/h = (σ_zz − P) / (τ_s (K + P)), K = Σ k_n d_z⁴/|d|² / (LH) over the
    /// contacts, the affine stiffness dσ_zz/dε_zz of the packing (an upper
    /// bound of the real one): a stress error relaxes in no less than τ_s,
    /// however stiff the packing, and a loose one (K → 0) compacts fast.
    pub servo_time: f64,
    /// Largest |ḣ/h| (per time unit): the rate at which the loose start
    /// compacts.
    pub max_strain_rate: f64,
    /// Sample `simple_shear.csv` and the averages every this many steps.
    pub every: u64,
    /// Bins of the velocity and density profiles over the box height.
    pub bins: usize,
    /// Fewest blocks of the block-averaging error bars.
    pub blocks: usize,
}

impl Default for SimpleShearSpec {
    fn default() -> Self {
        Self {
            inertial_number: 0.1,
            servo_time: 2.0,
            max_strain_rate: 0.1,
            every: 50,
            bins: 10,
            blocks: 8,
        }
    }
}

/// Limits of the watchdog (see `watchdog`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct WatchdogSpec {
    /// Check every this many steps.
    pub every: u64,
    /// Largest overlap as a fraction of the pair's mean diameter.
    pub max_overlap: f64,
    /// Largest energy closure error since shearing began (when measured).
    pub max_energy_closure: f64,
}

impl Default for WatchdogSpec {
    fn default() -> Self {
        Self {
            every: 100,
            max_overlap: 0.05,
            max_energy_closure: 0.05,
        }
    }
}

impl Default for Scenario {
    fn default() -> Self {
        Self {
            name: "shear_cell".into(),
            seed: 1,
            grains: GrainsSpec::default(),
            cell: CellSpec::default(),
            contact: ContactSpec::default(),
            walls: WallsSpec::default(),
            time: TimeSpec::default(),
            run: RunSpec::default(),
            forcing: Vec::new(),
            observables: vec![
                Observable::TimeSeries(TimeSeriesSpec::default()),
                Observable::Profiles(ProfilesSpec::default()),
                Observable::EnergyBudget(EnergyBudgetSpec::default()),
            ],
            plugins: Vec::new(),
            bodies: Vec::new(),
            watchdog: WatchdogSpec::default(),
            simple_shear: None,
            limits: super::LimitsSpec::default(),
        }
    }
}

/// The mobile grains: how many and their size distribution.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct GrainsSpec {
    /// Number of mobile grains.
    pub count: usize,
    /// Mean diameter (the length unit: keep it 1 unless you know why not).
    pub diameter: f64,
    /// Diameters are uniform in [(1−p) d, (1+p) d].
    pub polydispersity: f64,
    /// 2D density (mass per area), the mass unit.
    pub density: f64,
}

impl GrainsSpec {
    /// Mass ρπd²/4 of a grain of the mean diameter.
    pub fn mean_mass(&self) -> f64 {
        self.density * std::f64::consts::PI * self.diameter * self.diameter / 4.0
    }
}

impl Default for GrainsSpec {
    fn default() -> Self {
        Self {
            count: 2000,
            diameter: 1.0,
            polydispersity: 0.2,
            density: 1.0,
        }
    }
}

/// The periodic cell.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct CellSpec {
    /// Period along x, in d.
    pub width: f64,
    /// Packing fraction of the loose random start before compression.
    pub initial_packing_fraction: f64,
    /// Accept a start denser than a non-overlapping lattice allows: the
    /// grains then start overlapping and must relax (a stability test).
    pub allow_overlaps: bool,
}

impl Default for CellSpec {
    fn default() -> Self {
        Self {
            width: 40.0,
            initial_packing_fraction: 0.6,
            allow_overlaps: false,
        }
    }
}

/// The contact laws: a normal law and a tangential law picked by name
/// (`crate::contact::laws`), the viscoelastic linear law with Coulomb
/// friction by default, and their parameters.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ContactSpec {
    /// The normal law: `linear` (the default: spring-dashpot, `stiffness`)
    /// or `hertz` (Hertz with Tsuji's damping, `young_modulus` and
    /// `poisson_ratio`).
    #[serde(skip_serializing_if = "is_linear")]
    pub normal: String,
    /// The tangential law: `coulomb` (the default: constant k_t =
    /// `tangential_ratio` k_n) or `mindlin` (k_t = 8 G* √(R* δ), from
    /// `young_modulus` and `poisson_ratio`), each capped by Coulomb's μ_p.
    #[serde(skip_serializing_if = "is_coulomb")]
    pub tangential: String,
    /// Normal stiffness k_n / P_w (dimensionless in 2D; the linear law).
    pub stiffness: f64,
    /// k_t / k_n (the coulomb tangential law).
    pub tangential_ratio: f64,
    /// Coulomb coefficient μ_p; 0 selects the frictionless law (no tangential code runs).
    pub friction: f64,
    /// Normal restitution coefficient, realised exactly for every pair (the
    /// dashpot is calibrated for the no-tension cut-off).
    pub restitution: f64,
    /// Young's modulus E of the grains in units of P_w / d̄ (the hertz and
    /// mindlin laws).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub young_modulus: Option<f64>,
    /// Poisson's ratio ν of the grains, in (−1, 0.5) (the hertz and
    /// mindlin laws).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub poisson_ratio: Option<f64>,
}

fn is_linear(s: &str) -> bool {
    s == "linear"
}

fn is_coulomb(s: &str) -> bool {
    s == "coulomb"
}

impl Default for ContactSpec {
    fn default() -> Self {
        Self {
            normal: "linear".into(),
            tangential: "coulomb".into(),
            stiffness: 1.0e4,
            tangential_ratio: 0.5,
            friction: 0.4,
            restitution: 0.1,
            young_modulus: None,
            poisson_ratio: None,
        }
    }
}

/// The two walls: rough rows of glued grains, or any periodic profile.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct WallsSpec {
    /// Wall speed V: the top wall moves at +V, the bottom at −V along x.
    pub speed: f64,
    /// Imposed normal stress P_w on the servo-controlled walls (the stress unit).
    pub pressure: f64,
    /// Which walls the pressure servo moves in z: both (the paper's cell,
    /// the default) or only the top one, the bottom one fixed.
    pub servo: ServoWalls,
    /// Damping of the shear-phase servo, β: each servo wall moves at
    /// v_z = (σ_zz − P_w)/c with c = β · 2√(k_n m̄)/d, the critical damping of
    /// one wall–grain contact per grain diameter of wall. Scales with k_n, so
    /// that the gap relaxes in about β · 2 n √(m̄/k_n) for n layers.
    pub servo_damping: f64,
    /// Changes of P_w during the run (after preparation).
    pub pressure_steps: Vec<PressureStep>,
    /// The walls' profile (both walls, each in its own frame, so the
    /// bottom wall is the mirror image of the top one): rows of glued
    /// grains (`Grains`, the default), or a rigid periodic line (`Flat`,
    /// `Sinusoid`, `Sawtooth`, `Polyline`) that the grains touch with the
    /// scenario's contact laws. See [`WallProfile`].
    #[serde(skip_serializing_if = "skip_grains")]
    pub profile: WallProfile,
    /// The bottom wall's profile, when it differs from `profile`.
    #[serde(skip_serializing_if = "skip_none")]
    pub bottom_profile: Option<WallProfile>,
    /// Friction coefficient of the grain–profile contacts (default: the
    /// scenario's `contact.friction`); 0 makes a profiled wall frictionless
    /// with frictional grains. Only with a profiled wall.
    #[serde(skip_serializing_if = "skip_none")]
    pub profile_friction: Option<f64>,
}

thread_local! {
    static EVERY_FIELD: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Run `f` with the walls' profile fields serialised even at their
/// defaults (they are left out of a resolved scenario of glued walls, so
/// that it reads as before profiles existed): the text that
/// [`super::fields`] splices assignments into must hold every field.
pub fn with_every_field<R>(f: impl FnOnce() -> R) -> R {
    EVERY_FIELD.with(|c| c.set(true));
    let r = f();
    EVERY_FIELD.with(|c| c.set(false));
    r
}

fn every_field() -> bool {
    EVERY_FIELD.with(|c| c.get())
}

fn skip_grains(p: &WallProfile) -> bool {
    p.is_grains() && !every_field()
}

fn skip_none<T>(o: &Option<T>) -> bool {
    o.is_none() && !every_field()
}

impl WallsSpec {
    /// The profile of the bottom (`bottom = true`) or the top wall.
    pub fn profile_of(&self, bottom: bool) -> &WallProfile {
        match (&self.bottom_profile, bottom) {
            (Some(p), true) => p,
            _ => &self.profile,
        }
    }

    /// Whether either wall is a profile rather than glued grains.
    pub fn profiled(&self) -> bool {
        !self.profile_of(true).is_grains() || !self.profile_of(false).is_grains()
    }
}

/// The profile of a wall, in the wall's own frame: x along the wall (the
/// profile moves with the wall), h the height towards the grains above the
/// wall's *reference line* (the line whose z the servo moves and whose
/// distance to the other wall's is the gap). A profile is periodic in x
/// with the cell's width.
///
/// ```ron
/// walls: (profile: Sinusoid(amplitude: 0.5, wavelength: 4.0), bottom_profile: Some(Flat)),
/// ```
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub enum WallProfile {
    /// A row of glued grains (the paper's rough wall); the reference line
    /// is the line of their centres.
    #[default]
    Grains,
    /// A flat line: the reference line itself.
    Flat,
    /// h = A sin(2π x/λ), drawn as `segments` chords per wavelength; the
    /// reference line is its mean line. λ must divide the cell's width.
    Sinusoid {
        /// A, the half peak-to-peak height, in d (> 0).
        amplitude: f64,
        /// λ, in d (> 0, the width a whole multiple of it).
        wavelength: f64,
        /// Chords per wavelength (at least 4; default 32).
        #[serde(default = "sinusoid_segments")]
        segments: u32,
    },
    /// Teeth of height 2A: over each wavelength h goes linearly from −A
    /// to +A and back vertically, the vertical faces facing the way the
    /// wall moves at V > 0 (+x on the top wall, −x on the bottom one: both
    /// walls push the grains with their steep faces); the reference line
    /// is its mean line.
    Sawtooth {
        /// A, half the teeth's height, in d (> 0).
        amplitude: f64,
        /// λ, in d (> 0, the width a whole multiple of it).
        wavelength: f64,
    },
    /// Any periodic line: one period's vertices `(x, h)` in order along the
    /// wall, x in [0, width); the period is closed by the segment from the
    /// last vertex to the first one moved by the width (a last vertex at
    /// x = width, equal to the first moved by the width, may be written and
    /// is dropped). The line may overhang but not cross itself; each
    /// segment spans at most half the width in x. Heights are shifted so
    /// that the mean line is the reference line.
    Polyline {
        /// The vertices, at least 2.
        points: Vec<(f64, f64)>,
    },
}

fn sinusoid_segments() -> u32 {
    32
}

impl WallProfile {
    /// Whether this is today's wall of glued grains.
    pub fn is_grains(&self) -> bool {
        matches!(self, WallProfile::Grains)
    }
}

impl Default for WallsSpec {
    fn default() -> Self {
        Self {
            speed: 0.5,
            pressure: 1.0,
            servo: ServoWalls::Both,
            servo_damping: 0.01,
            pressure_steps: Vec::new(),
            profile: WallProfile::Grains,
            bottom_profile: None,
            profile_friction: None,
        }
    }
}

/// Which walls hold the imposed pressure.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
pub enum ServoWalls {
    /// Both walls move against their own stress error (the supplement:
    /// "their position is controlled to ensure a constant normal stress P_w
    /// at the walls"); the cell's centre then only diffuses.
    Both,
    /// Only the top wall moves; the bottom one is fixed in z. With buffer
    /// layers the packing can float off the fixed wall for long stretches.
    Top,
}

/// A step change of the imposed pressure.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PressureStep {
    /// Shear strain (from the start of shearing) at which P_w changes.
    pub at_strain: f64,
    /// The new P_w.
    pub pressure: f64,
}

/// The default time step as a fraction of t_osc (`time.dt_over_tosc`):
/// the largest dt of the accuracy study at which neither study cell (I ≈
/// 0.09 without buffers at e = 0.1 and 0.9; the buffered low-I cell, two
/// seeds pooled) shows an observable significantly different from its
/// finest run (docs/accuracy.md, "The default time step"). It is t_c/19.7
/// at e = 0.1 (2.5 times the former t_c/50), t_c/28.8 at e = 0.5 and
/// t_c/32.6 at e = 0.9.
pub const DEFAULT_DT_OVER_TOSC: f64 = 0.03;

/// The default time step's cap as a fraction of the stability limit of the
/// lightest pair: the default is never a larger fraction of that limit than
/// at the most dissipative restitution the study measured (e = 0.1, ±20 %
/// sizes: limit 0.1794 t_osc, 0.03/0.1794 = 0.1672, rounded up so that the
/// cap is not active there). For e < 0.1, where the dashpot's time
/// 1/(2ζω₀) rather than the oscillation sets the integration error, and
/// for wider size distributions, dt shrinks with the limit.
pub const DEFAULT_DT_OVER_LIMIT: f64 = 0.168;

/// The default time step for an oscillation time `tosc` and a stability
/// limit `dt_limit`: `min(DEFAULT_DT_OVER_TOSC t_osc, DEFAULT_DT_OVER_LIMIT dt_limit)`.
pub fn default_dt(tosc: f64, dt_limit: f64) -> f64 {
    (DEFAULT_DT_OVER_TOSC * tosc).min(DEFAULT_DT_OVER_LIMIT * dt_limit)
}

/// Time step and neighbour list settings.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct TimeSpec {
    /// dt / t_c, where t_c is the binary contact time of two mean grains
    /// (shorter than t_osc for a dissipative contact: 0.59 t_osc at
    /// e = 0.1). At most one of `dt_over_tc` and `dt_over_tosc` may be
    /// given; with neither, dt is the default [`DEFAULT_DT_OVER_TOSC`] t_osc
    /// (see [`default_dt`]).
    pub dt_over_tc: Option<f64>,
    /// dt / t_osc, where t_osc = π √(m_eff / k_n) is the half period of the
    /// undamped normal oscillation of two mean grains (m_eff = m̄/2): the
    /// contact time of an elastic collision, independent of e.
    pub dt_over_tosc: Option<f64>,
    /// dt / t_c while compressing the loose start (shearing uses
    /// `dt_over_tc`). The compression's end state is re-settled and then
    /// sheared at the shear dt, so a coarser step only costs it accuracy
    /// it does not need. `None` (the default): t_c/10, at most half the
    /// stability limit of the lightest pair (≈ 0.3 t_c at ±20 % and
    /// k_t = k_n/2), never below the shear dt; a value given here is used
    /// as it is, and refused above the stability limit.
    pub prepare_dt_over_tc: Option<f64>,
    /// Verlet neighbour-list skin, in d.
    pub skin: f64,
    /// Accept a time step above the integrator's stability limit.
    pub allow_unstable: bool,
}

impl Default for TimeSpec {
    fn default() -> Self {
        Self {
            dt_over_tc: None,
            dt_over_tosc: None,
            prepare_dt_over_tc: None,
            skin: 0.2,
            allow_unstable: false,
        }
    }
}

/// Lengths of the three phases of a run.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct RunSpec {
    /// Longest compression time before shearing starts, in time units.
    pub max_prepare_time: f64,
    /// The gap counts as steady when it changes by less than this (relative)
    /// over one time unit and the mean wall stress is within 5 % of P_w.
    pub prepare_tolerance: f64,
    /// Shear strain before measuring (profiles are not accumulated during
    /// it): exactly this with `steady: None`, at least this otherwise.
    pub warmup_strain: f64,
    /// End the warm-up when the flow is steady (see [`crate::steady`]);
    /// `None` warms up for exactly `warmup_strain`.
    pub steady: Option<SteadySpec>,
    /// Shear strain measured after the warm-up.
    pub strain: f64,
    /// Write a checkpoint into the run folder every this many steps (at
    /// multiples of it), from which `grains run --resume DIR` continues; the
    /// default is a few minutes of a 2000-grain cell. A run also writes one
    /// when interrupted.
    pub checkpoint_every: u64,
}

impl Default for RunSpec {
    fn default() -> Self {
        Self {
            max_prepare_time: 100.0,
            prepare_tolerance: 1.0e-3,
            warmup_strain: 0.3,
            steady: Some(SteadySpec::default()),
            strain: 1.0,
            checkpoint_every: 1_000_000,
        }
    }
}

/// The stationarity test that ends the warm-up (see [`crate::steady`]).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct SteadySpec {
    /// Wall strain between two decisions; the series is averaged over
    /// batches of an eighth of it.
    pub window_strain: f64,
    /// Wall strain of warm-up after which the run measures anyway, and
    /// says it is not steady.
    pub max_warmup_strain: f64,
}

impl Default for SteadySpec {
    fn default() -> Self {
        Self {
            window_strain: 0.5,
            max_warmup_strain: 20.0,
        }
    }
}

/// Direction of a body force.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
pub enum Axis {
    /// Along the walls (the flow direction).
    X,
    /// Across the gap.
    Z,
}

/// What a zone's z coordinate is measured from.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
pub enum Anchor {
    /// The instantaneous centre of the cell, (z_top + z_bottom)/2.
    Center,
    /// The centre line of the top wall's grains.
    TopWall,
    /// The centre line of the bottom wall's grains.
    BottomWall,
}

/// How the force of a zone scales with the grain.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
pub enum Scale {
    /// f = amplitude · m_i · profile (gravity-like, as in the paper).
    PerMass,
    /// f = amplitude · profile, the same for every grain.
    PerGrain,
}

/// The z profile of a zone, in the coordinate u = z − z_anchor − offset.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum Profile {
    /// exp(−u²/2σ²), evaluated out to |u| < 8σ (beyond, below 1.3e-14).
    Gaussian {
        /// Width σ.
        sigma: f64,
    },
    /// 1 for |u| < w/2, else 0 (the paper's Π).
    Rectangular {
        /// Width w.
        width: f64,
    },
    /// 1 everywhere.
    Uniform,
    /// u / length for |u| < half_width, else 0.
    Linear {
        /// The scale of u.
        length: f64,
        /// Half width of the band where it acts.
        half_width: f64,
    },
}

/// One zone of body force: profile × direction × amplitude, placed relative to an anchor.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Zone {
    /// A name for outputs.
    #[serde(default)]
    pub name: String,
    /// The direction of the force.
    pub direction: Axis,
    /// Signed amplitude (f̂ of the paper for `PerMass`).
    pub amplitude: f64,
    /// Per mass (gravity-like) or per grain.
    #[serde(default = "per_mass")]
    pub scale: Scale,
    /// What z is measured from.
    pub anchor: Anchor,
    /// Offset of the profile's centre from the anchor, in d.
    #[serde(default)]
    pub offset: f64,
    /// The z profile.
    pub profile: Profile,
}

fn per_mass() -> Scale {
    Scale::PerMass
}

/// A forcing entry: the paper's two set-ups by name, or a generic zone.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub enum Forcing {
    /// The gravity-like Gaussian buffers of the supplement: f_z = f̂ m [−G(z−H+H_g/2) + G(z+H−H_g/2)].
    BufferLayers {
        /// f̂_z.
        amplitude: f64,
        /// H_g (default 5 d).
        #[serde(default = "five")]
        thickness: f64,
        /// σ (default d).
        #[serde(default = "one")]
        sigma: f64,
    },
    /// The micro-rheometer: f_x = f̂ m [−Π((z−H_m)/w) + Π((z+H_m)/w)].
    MicroRheometer {
        /// f̂_x.
        amplitude: f64,
        /// H_m.
        half_height: f64,
        /// w (default d).
        #[serde(default = "one")]
        width: f64,
    },
    /// Any zone.
    Zone(Zone),
}

fn five() -> f64 {
    5.0
}
fn one() -> f64 {
    1.0
}

impl Forcing {
    /// The generic zones this entry stands for.
    pub fn zones(&self) -> Vec<Zone> {
        match *self {
            Forcing::BufferLayers {
                amplitude,
                thickness,
                sigma,
            } => vec![
                Zone {
                    name: "buffer_top".into(),
                    direction: Axis::Z,
                    amplitude: -amplitude,
                    scale: Scale::PerMass,
                    anchor: Anchor::TopWall,
                    offset: -0.5 * thickness,
                    profile: Profile::Gaussian { sigma },
                },
                Zone {
                    name: "buffer_bottom".into(),
                    direction: Axis::Z,
                    amplitude,
                    scale: Scale::PerMass,
                    anchor: Anchor::BottomWall,
                    offset: 0.5 * thickness,
                    profile: Profile::Gaussian { sigma },
                },
            ],
            Forcing::MicroRheometer {
                amplitude,
                half_height,
                width,
            } => vec![
                Zone {
                    name: "mr_top".into(),
                    direction: Axis::X,
                    amplitude: -amplitude,
                    scale: Scale::PerMass,
                    anchor: Anchor::Center,
                    offset: half_height,
                    profile: Profile::Rectangular { width },
                },
                Zone {
                    name: "mr_bottom".into(),
                    direction: Axis::X,
                    amplitude,
                    scale: Scale::PerMass,
                    anchor: Anchor::Center,
                    offset: -half_height,
                    profile: Profile::Rectangular { width },
                },
            ],
            Forcing::Zone(ref z) => vec![z.clone()],
        }
    }
}

/// An observable to compute, with its sampling interval.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub enum Observable {
    /// Wall gap, wall stresses, kinetic energy and mean contact number over time.
    TimeSeries(TimeSeriesSpec),
    /// Time-averaged u(z) and φ(z) across the gap during the measurement.
    Profiles(ProfilesSpec),
    /// The paper's profiles across the gap with block-averaging error bars:
    /// stress tensor (kinetic + contact), u, γ̇, I, τ/P, Y, φ, contact number
    /// Z (with and without rattlers), sliding fraction ζ, δZ, and the fits
    /// (see `observe::rheology`).
    Rheology(RheologySpec),
    /// The local shear-rate field Γ̇ of the supplement: space-time diagram on
    /// the central line, time series of ⟨Γ̇⟩ and δΓ̇ and their PDFs (see
    /// `observe::gammadot`).
    ShearRateField(ShearRateFieldSpec),
    /// Energy budget: work of walls and body forces, kinetic and elastic
    /// energy, dissipation, and the closure error (see `observe::energy`).
    EnergyBudget(EnergyBudgetSpec),
    /// Particle snapshots every `every` steps in VTK (`.vtu` + `.pvd`, for
    /// ParaView) and LAMMPS dump (for OVITO) formats (see `observe::snapshots`).
    Snapshots(SnapshotsSpec),
}

/// A file format of the particle snapshots.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
pub enum SnapshotFormat {
    /// VTK XML UnstructuredGrid frames (`.vtu`) and a ParaView collection (`.pvd`).
    Vtk,
    /// LAMMPS text dump frames (`.dump`), read by OVITO.
    LammpsDump,
    /// The contacts of each frame as a LAMMPS `dump local` text file
    /// (`snapshots/contacts_STEP.dump`: the two grains' ids, the contact
    /// point, the unit normal, F_n, F_t and the sliding flag), read by
    /// OVITO's "LAMMPS dump local" reader; also draws `force_chains.png`
    /// at the end of the run and on a draw request.
    Contacts,
}

/// Settings of the particle snapshots.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct SnapshotsSpec {
    /// Write a frame every this many steps (all phases, the preparation included).
    pub every: u64,
    /// The formats, each at most once.
    pub formats: Vec<SnapshotFormat>,
    /// Width δ (in d) of the Gaussian weight of the local shear rate Γ̇.
    pub gammadot_delta: f64,
    /// Neighbours farther than `gammadot_cutoff · δ` are left out of Γ̇.
    pub gammadot_cutoff: f64,
}

impl Default for SnapshotsSpec {
    fn default() -> Self {
        Self {
            every: 1000,
            formats: vec![SnapshotFormat::Vtk, SnapshotFormat::LammpsDump],
            gammadot_delta: 1.0,
            gammadot_cutoff: 3.0,
        }
    }
}

/// Settings of the energy budget.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct EnergyBudgetSpec {
    /// Write a row every this many steps (the budget itself is accumulated every step).
    pub every: u64,
}

impl Default for EnergyBudgetSpec {
    fn default() -> Self {
        Self { every: 1000 }
    }
}

/// Settings of the time series.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct TimeSeriesSpec {
    /// Sample every this many steps.
    pub every: u64,
}

impl Default for TimeSeriesSpec {
    fn default() -> Self {
        Self { every: 200 }
    }
}

/// Settings of the profiles.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ProfilesSpec {
    /// Sample every this many steps.
    pub every: u64,
    /// Bin width in z, in d.
    pub bin_width: f64,
}

impl Default for ProfilesSpec {
    fn default() -> Self {
        Self {
            every: 100,
            bin_width: 1.0,
        }
    }
}

/// A plugin named in a scenario, with its parameters as free RON.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PluginSpec {
    /// The plugin's registered name.
    pub name: String,
    /// Its parameters, parsed by the plugin itself.
    #[serde(default = "unit_value")]
    pub params: ron::Value,
}

fn unit_value() -> ron::Value {
    ron::Value::Unit
}

/// Settings of the rheology profiles (`observe::rheology`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct RheologySpec {
    /// Sample every this many steps (during the measurement only).
    pub every: u64,
    /// Bin width in z, in d.
    pub bin_width: f64,
    /// Block averaging keeps between `blocks` and `2·blocks − 1` finest
    /// blocks of equal length (the length doubles as the run goes); the
    /// error comes from the blocking analysis over their pairwise mergers
    /// (`observe::blocks`), which needs `blocks` ≥ 16 to have a choice.
    pub blocks: usize,
    /// Critical (dynamical) friction μ_c of Y = τ/(μ_c P); `None` leaves Y,
    /// γ̇_b and the relaxation fit out.
    pub mu_c: Option<f64>,
    /// A file holding μ_c (a single number, `#` comments allowed), read at
    /// start; used when `mu_c` is not given.
    pub mu_c_file: Option<String>,
    /// Width (in d) of the Gaussian-weighted local linear fit of u(z) that
    /// gives γ̇(z).
    pub smoothing: f64,
    /// A contact slides when |f_t| ≥ (1 − tolerance) μ_p f_n.
    pub sliding_tolerance: f64,
    /// Distance (in d) from each wall's grain centre line left out of the fits.
    pub fit_margin: f64,
    /// Rewrite the outputs every this many samples.
    pub write_every: u64,
}

impl Default for RheologySpec {
    fn default() -> Self {
        Self {
            every: 20,
            bin_width: 1.0,
            blocks: 64,
            mu_c: None,
            mu_c_file: None,
            smoothing: 1.0,
            sliding_tolerance: 1.0e-6,
            fit_margin: 2.0,
            write_every: 500,
        }
    }
}

/// The reference shear rate γ̇ of the Γ̇ outputs, measured in the run.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
pub enum GammaReference {
    /// The time average of the mean Γ̇ of the central band (`band`), the
    /// line of the space-time diagram: the paper's γ̇ ("the space average of
    /// Γ̇ in the centre of the shear cell gives the average shear rate γ̇").
    #[default]
    CentralLine,
    /// The time average of ⟨Γ̇⟩ over the bulk (`bulk_margin`), which in a
    /// cell with buffer layers includes their faster shear.
    Bulk,
}

/// Settings of the local shear-rate field Γ̇ (`observe::gammadot`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(default, deny_unknown_fields)]
pub struct ShearRateFieldSpec {
    /// Sample every this many steps (during the measurement only).
    pub every: u64,
    /// Width δ of the Gaussian weight, in d (the paper: δ = d).
    pub delta: f64,
    /// Neighbours farther than `cutoff · δ` are left out.
    pub cutoff: f64,
    /// Full thickness (in d) of the band around the central line whose grains
    /// make the space-time diagram.
    pub band: f64,
    /// Width (in d) of the x bins of the space-time diagram.
    pub x_bin: f64,
    /// ⟨Γ̇⟩ and δΓ̇ are taken over the grains farther than this (in d) from
    /// both walls' grain centre lines (the whole packing without walls).
    pub bulk_margin: f64,
    /// The reference shear rate γ̇ that scales the outputs; `None` takes it
    /// from the run as `reference` says.
    pub gamma_ref: Option<f64>,
    /// Which time average is γ̇ when `gamma_ref` is not given.
    pub reference: GammaReference,
    /// The colour scale of the space-time image spans ±this · γ̇ (paper: 40).
    pub colour_range: f64,
    /// δΓ̇ is also histogrammed over the times where |⟨Γ̇⟩| ≥ this · γ̇ (paper: 5).
    pub event_threshold: f64,
    /// Bins of each PDF.
    pub pdf_bins: usize,
    /// Blocks for the error bars of the scalars.
    pub blocks: usize,
    /// Rewrite the outputs every this many samples.
    pub write_every: u64,
}

impl Default for ShearRateFieldSpec {
    fn default() -> Self {
        Self {
            every: 20,
            delta: 1.0,
            cutoff: 3.0,
            band: 1.0,
            x_bin: 1.0,
            bulk_margin: 3.0,
            gamma_ref: None,
            reference: GammaReference::CentralLine,
            colour_range: 40.0,
            event_threshold: 5.0,
            pdf_bins: 40,
            blocks: 10,
            write_every: 500,
        }
    }
}
