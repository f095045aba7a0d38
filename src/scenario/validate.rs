//! Physical and geometric checks of a parsed scenario, each naming the field
//! and its position, and the numbers derived from a valid scenario.

use super::types::*;
use crate::contact::params::ContactParams;
use crate::error::GrainsError;
use serde::Serialize;
use std::f64::consts::PI;

/// Numbers derived from a scenario, printed by `grains check` and written to `meta.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Derived {
    /// Smallest and largest grain diameters.
    pub d_min: f64,
    /// Largest grain diameter.
    pub d_max: f64,
    /// Binary contact time t_c of two mean grains.
    pub tc: f64,
    /// Half period π √(m_eff/k_n) of the undamped normal oscillation of two
    /// mean grains (m_eff = m̄/2): the time unit of `time.dt_over_tosc`.
    pub tosc: f64,
    /// Time step.
    pub dt: f64,
    /// dt / t_c.
    pub dt_over_tc: f64,
    /// dt / t_osc.
    pub dt_over_tosc: f64,
    /// Where dt came from: `time.dt_over_tc`, `time.dt_over_tosc` or `default`.
    pub dt_source: String,
    /// The compression's time step.
    pub dt_prepare: f64,
    /// The largest stable time step (lightest pair).
    pub dt_limit: f64,
    /// Damping ratio realising the requested restitution.
    pub zeta: f64,
    /// Estimated gap 2H after compression (for a packing fraction 0.82).
    pub gap_estimate: f64,
    /// Estimated shearing steps (warm-up + measurement) from `gap_estimate`.
    pub shear_steps_estimate: u64,
    /// Largest preparation steps.
    pub prepare_steps_max: u64,
    /// The contact model: the laws the scenario names and their constants
    /// (derived here once; the simulation inserts it as a resource).
    #[serde(skip)]
    pub contact: ContactParams,
}

struct Ctx<'a> {
    src: &'a str,
    origin: &'a str,
}

impl Ctx<'_> {
    fn err(&self, field: &str, message: impl Into<String>) -> GrainsError {
        GrainsError::Invalid {
            origin: self.origin.to_string(),
            field: field.to_string(),
            position: super::locate_field(self.src, field),
            message: message.into(),
        }
    }
    /// An error about `fields[0]`, blamed on the first of `fields` written
    /// in the file: when `fields[0]` holds its default, the given field
    /// that made the default impossible is named (with the default's name
    /// in the message).
    fn err_among(&self, fields: &[&str], message: impl Into<String>) -> GrainsError {
        let given = fields
            .iter()
            .find(|f| super::locate_field(self.src, f).line.is_some())
            .unwrap_or(&fields[0]);
        let message = message.into();
        if *given == fields[0] {
            self.err(given, message)
        } else {
            self.err(
                given,
                format!("makes the default `{}` impossible: it {message}", fields[0]),
            )
        }
    }
    fn positive(&self, field: &str, v: f64) -> Result<(), GrainsError> {
        if v.is_finite() && v > 0.0 && v.is_normal() {
            Ok(())
        } else if v.is_finite() && v > 0.0 {
            Err(self.subnormal(field, v))
        } else {
            check_positive(v).map_err(|m| self.err(field, m))
        }
    }
    fn non_negative(&self, field: &str, v: f64) -> Result<(), GrainsError> {
        if v.is_finite() && (v == 0.0 || (v > 0.0 && v.is_normal())) {
            Ok(())
        } else if v.is_finite() && v > 0.0 {
            Err(self.subnormal(field, v))
        } else {
            Err(self.err(field, format!("must be a finite number >= 0, got {v}")))
        }
    }
    /// A positive number below f64's normal range (< 2.2e-308): every
    /// product or quotient with it loses its precision or overflows.
    fn subnormal(&self, field: &str, v: f64) -> GrainsError {
        self.err(
            field,
            format!(
                "{v:e} is below the smallest normal f64 ({:e}): arithmetic with it loses \
                 precision and its inverse overflows; give 0 or a normal number",
                f64::MIN_POSITIVE
            ),
        )
    }
}

/// The numbers of a scenario that need no checking context (used by tests and tools).
pub fn derive(s: &Scenario) -> Result<Derived, GrainsError> {
    validate(s, "", "<scenario>")
}

/// Check every rule; the first violation is returned with its field and position.
pub fn validate(s: &Scenario, src: &str, origin: &str) -> Result<Derived, GrainsError> {
    super::limits::duplicates(s, src, origin)?;
    let d = rules(s, src, origin)?;
    super::limits::check(s, &d, src, origin)?;
    Ok(d)
}

fn rules(s: &Scenario, src: &str, origin: &str) -> Result<Derived, GrainsError> {
    let c = Ctx { src, origin };
    let g = &s.grains;
    if g.count == 0 {
        return Err(c.err("grains.count", "must be at least 1"));
    }
    c.positive("grains.diameter", g.diameter)?;
    if !(g.polydispersity >= 0.0 && g.polydispersity < 1.0) {
        return Err(c.err(
            "grains.polydispersity",
            format!("must be in [0, 1), got {}", g.polydispersity),
        ));
    }
    c.positive("grains.density", g.density)?;
    let d_min = g.diameter * (1.0 - g.polydispersity);
    let d_max = g.diameter * (1.0 + g.polydispersity);

    let k = &s.contact;
    c.positive("contact.stiffness", k.stiffness)?;
    c.non_negative("contact.tangential_ratio", k.tangential_ratio)?;
    c.non_negative("contact.friction", k.friction)?;
    if !(k.restitution.is_finite() && k.restitution >= 0.0 && k.restitution <= 1.0) {
        return Err(c.err(
            "contact.restitution",
            format!("must be in [0, 1], got {}", k.restitution),
        ));
    }
    let w = &s.walls;
    c.positive("walls.pressure", w.pressure)?;
    if !w.speed.is_finite() {
        return Err(c.err("walls.speed", "must be finite"));
    }
    c.positive("walls.servo_damping", w.servo_damping)?;
    for (i, st) in w.pressure_steps.iter().enumerate() {
        c.non_negative(
            &format!("walls.pressure_steps[{i}].at_strain"),
            st.at_strain,
        )?;
        c.positive(&format!("walls.pressure_steps[{i}].pressure"), st.pressure)?;
    }
    let params = contact_model(&c, s)?;

    let t = &s.time;
    c.positive("time.skin", t.skin)?;
    let mass = |d: f64| g.density * PI * d * d / 4.0;
    let m_mean = mass(g.diameter);
    let tc = params.contact_time(0.5 * m_mean);
    let tosc = PI * (0.5 * m_mean / params.kn).sqrt();
    let dt_limit = params.stability_limit_of(crate::contact::laws::PairGeometry {
        meff: 0.5 * mass(d_min),
        reff: 0.25 * d_min,
    });
    super::limits::time_scales(
        s,
        src,
        origin,
        [
            ("t_c", tc),
            ("t_osc", tosc),
            ("the stability limit", dt_limit),
        ],
    )?;
    let (dt, dt_source) = match (t.dt_over_tc, t.dt_over_tosc) {
        (Some(_), Some(_)) => {
            return Err(c.err(
                "time.dt_over_tosc",
                "give at most one of time.dt_over_tc and time.dt_over_tosc (both set the time step)",
            ));
        }
        (Some(f), None) => {
            c.positive("time.dt_over_tc", f)?;
            (f * tc, "time.dt_over_tc")
        }
        (None, Some(f)) => {
            c.positive("time.dt_over_tosc", f)?;
            (f * tosc, "time.dt_over_tosc")
        }
        (None, None) => (default_dt(tosc, dt_limit), "default"),
    };
    if dt >= dt_limit && !t.allow_unstable {
        let field = if dt_source == "default" {
            "time"
        } else {
            dt_source
        };
        return Err(c.err(
            field,
            format!(
                "dt = {dt:.4e} ({:.4} t_c, {:.4} t_osc) is above the stability limit {dt_limit:.4e} \
                 ({:.4} t_c, {:.4} t_osc) of the lightest pair (two grains of diameter {d_min}); \
                 lower dt_over_tc or dt_over_tosc, or set time.allow_unstable: true",
                dt / tc,
                dt / tosc,
                dt_limit / tc,
                dt_limit / tosc
            ),
        ));
    }

    let dt_prepare = match t.prepare_dt_over_tc {
        Some(f) => {
            c.positive("time.prepare_dt_over_tc", f)?;
            f * tc
        }
        None => (0.1 * tc).min(0.5 * dt_limit).max(dt),
    };
    if t.prepare_dt_over_tc.is_some() && dt_prepare >= dt_limit && !t.allow_unstable {
        return Err(c.err(
            "time.prepare_dt_over_tc",
            format!(
                "the compression's dt = {dt_prepare:.4e} ({:.4} t_c) is above the stability limit \
                 {dt_limit:.4e} ({:.4} t_c) of the lightest pair; lower prepare_dt_over_tc",
                dt_prepare / tc,
                dt_limit / tc
            ),
        ));
    }

    let cell = &s.cell;
    c.positive("cell.width", cell.width)?;
    let reach = d_max + t.skin;
    if cell.width < 3.0 * reach {
        return Err(c.err_among(
            &[
                "cell.width",
                "time.skin",
                "grains.polydispersity",
                "grains.diameter",
            ],
            format!(
                "must be at least 3 (d_max + skin) = {:.3} for the periodic cell list, got {}",
                3.0 * reach,
                cell.width
            ),
        ));
    }
    check_wall_profiles(&c, s, params.frictional())?;
    let phi0 = cell.initial_packing_fraction;
    // the loose start is a jittered hexagonal lattice of pitch ≥ d_max
    let mean_d2 = g.diameter * g.diameter * (1.0 + g.polydispersity * g.polydispersity / 3.0);
    let phi_max = PI * mean_d2 / (2.0 * 3f64.sqrt() * d_max * d_max);
    let phi_cap = if cell.allow_overlaps { 0.95 } else { phi_max };
    if !(phi0 > 0.0 && phi0 <= phi_cap) {
        return Err(c.err_among(
            &[
                "cell.initial_packing_fraction",
                "grains.polydispersity",
                "cell.allow_overlaps",
            ],
            format!(
                "must be in (0, {phi_cap:.3}] so that the {} grains fit the cell without overlap (set cell.allow_overlaps: true for an overlapping start, up to 0.95), got {phi0}",
                g.count
            ),
        ));
    }

    let wd = &s.watchdog;
    if wd.every == 0 {
        return Err(c.err("watchdog.every", "must be at least 1"));
    }
    c.positive("watchdog.max_overlap", wd.max_overlap)?;
    c.positive("watchdog.max_energy_closure", wd.max_energy_closure)?;
    let r = &s.run;
    c.positive("run.max_prepare_time", r.max_prepare_time)?;
    c.positive("run.prepare_tolerance", r.prepare_tolerance)?;
    c.non_negative("run.warmup_strain", r.warmup_strain)?;
    c.non_negative("run.strain", r.strain)?;
    if let Some(st) = &r.steady {
        c.positive("run.steady.window_strain", st.window_strain)?;
        let least = r.warmup_strain + 2.0 * st.window_strain;
        if !(st.max_warmup_strain.is_finite() && st.max_warmup_strain >= least) {
            return Err(c.err(
                "run.steady.max_warmup_strain",
                format!(
                    "must be at least run.warmup_strain + 2 · window_strain = {least} \
                     (two windows of batches), got {}",
                    st.max_warmup_strain
                ),
            ));
        }
    }
    if r.checkpoint_every == 0 {
        return Err(c.err(
            "run.checkpoint_every",
            "must be at least 1 (steps between checkpoints)",
        ));
    }

    let area = g.count as f64 * PI * mean_d2 / 4.0;
    let gap_estimate = area / (0.82 * cell.width) + d_max;
    let half = 0.5 * gap_estimate;
    for (i, f) in s.forcing.iter().enumerate() {
        check_forcing(&c, i, f, half, d_max)?;
    }
    super::bodies::check_bodies(
        &super::bodies::BodyCheck {
            s,
            half_gap: half,
            d_min,
            d_max,
            dt,
            contact: params,
        },
        &|field, m| c.err(field, m),
    )?;
    for (i, o) in s.observables.iter().enumerate() {
        match o {
            Observable::TimeSeries(ts) => {
                if ts.every == 0 {
                    return Err(c.err(&format!("observables[{i}].every"), "must be at least 1"));
                }
            }
            Observable::EnergyBudget(e) => {
                if e.every == 0 {
                    return Err(c.err(&format!("observables[{i}].every"), "must be at least 1"));
                }
            }
            Observable::Profiles(p) => {
                if p.every == 0 {
                    return Err(c.err(&format!("observables[{i}].every"), "must be at least 1"));
                }
                c.positive(&format!("observables[{i}].bin_width"), p.bin_width)?;
            }
            Observable::Rheology(r) => {
                let f = |n: &str| format!("observables[{i}].{n}");
                if r.every == 0 {
                    return Err(c.err(&f("every"), "must be at least 1"));
                }
                if r.write_every == 0 {
                    return Err(c.err(&f("write_every"), "must be at least 1"));
                }
                if r.blocks < 2 {
                    return Err(c.err(&f("blocks"), "must be at least 2"));
                }
                c.positive(&f("bin_width"), r.bin_width)?;
                c.positive(&f("smoothing"), r.smoothing)?;
                c.non_negative(&f("fit_margin"), r.fit_margin)?;
                if !(r.sliding_tolerance >= 0.0 && r.sliding_tolerance < 1.0) {
                    return Err(c.err(
                        &f("sliding_tolerance"),
                        format!("must be in [0, 1), got {}", r.sliding_tolerance),
                    ));
                }
                if let Some(m) = r.mu_c {
                    c.positive(&f("mu_c"), m)?;
                }
                if r.mu_c.is_none() {
                    if let Some(path) = &r.mu_c_file {
                        super::read_mu_c(path).map_err(|m| c.err(&f("mu_c_file"), m))?;
                    }
                }
            }
            Observable::Snapshots(sn) => {
                let f = |n: &str| format!("observables[{i}].{n}");
                if sn.every == 0 {
                    return Err(c.err(&f("every"), "must be at least 1"));
                }
                if sn.formats.is_empty() {
                    return Err(c.err(
                        &f("formats"),
                        "must name at least one format (Vtk, LammpsDump, Contacts)",
                    ));
                }
                for (k, a) in sn.formats.iter().enumerate() {
                    if sn.formats[..k].contains(a) {
                        return Err(c.err(
                            &f("formats"),
                            format!("lists {a:?} twice (each format at most once)"),
                        ));
                    }
                }
                c.positive(&f("gammadot_delta"), sn.gammadot_delta)?;
                c.positive(&f("gammadot_cutoff"), sn.gammadot_cutoff)?;
            }
            Observable::ShearRateField(g) => {
                let f = |n: &str| format!("observables[{i}].{n}");
                if g.every == 0 {
                    return Err(c.err(&f("every"), "must be at least 1"));
                }
                if g.write_every == 0 {
                    return Err(c.err(&f("write_every"), "must be at least 1"));
                }
                if g.blocks < 2 {
                    return Err(c.err(&f("blocks"), "must be at least 2"));
                }
                if g.pdf_bins == 0 {
                    return Err(c.err(&f("pdf_bins"), "must be at least 1"));
                }
                c.positive(&f("delta"), g.delta)?;
                c.positive(&f("cutoff"), g.cutoff)?;
                c.positive(&f("band"), g.band)?;
                c.positive(&f("x_bin"), g.x_bin)?;
                c.non_negative(&f("bulk_margin"), g.bulk_margin)?;
                c.positive(&f("colour_range"), g.colour_range)?;
                c.non_negative(&f("event_threshold"), g.event_threshold)?;
                if let Some(v) = g.gamma_ref {
                    c.positive(&f("gamma_ref"), v)?;
                }
            }
        }
    }
    if let Some(ss) = &s.simple_shear {
        let estimate = check_simple_shear(&c, s, ss, area, reach, dt)?;
        return Ok(Derived {
            d_min,
            d_max,
            tc,
            tosc,
            dt,
            dt_over_tc: dt / tc,
            dt_over_tosc: dt / tosc,
            dt_source: dt_source.to_string(),
            dt_prepare: dt,
            dt_limit,
            zeta: params.zeta,
            gap_estimate: estimate.0,
            shear_steps_estimate: estimate.1,
            prepare_steps_max: 0,
            contact: params,
        });
    }
    let shear_time = if w.speed != 0.0 {
        (r.warmup_strain + r.strain) * gap_estimate / (2.0 * w.speed.abs())
    } else {
        0.0
    };
    Ok(Derived {
        d_min,
        d_max,
        tc,
        tosc,
        dt,
        dt_over_tc: dt / tc,
        dt_over_tosc: dt / tosc,
        dt_source: dt_source.to_string(),
        dt_prepare,
        dt_limit,
        zeta: params.zeta,
        gap_estimate,
        shear_steps_estimate: (shear_time / dt).ceil() as u64,
        prepare_steps_max: (r.max_prepare_time / dt_prepare).ceil() as u64,
        contact: params,
    })
}

/// The contact model the scenario's `contact` section names, with its
/// reference pair (two mean grains), closing speed √(P_w/ρ) and force
/// P_w d̄; an unknown law name or a bad parameter is an error on its field.
fn contact_model(c: &Ctx, s: &Scenario) -> Result<ContactParams, GrainsError> {
    let g = &s.grains;
    let m_mean = g.density * PI * g.diameter * g.diameter / 4.0;
    let input = crate::contact::laws::LawInput {
        spec: &s.contact,
        pressure: s.walls.pressure,
        diameter: g.diameter,
        mean_pair: crate::contact::laws::PairGeometry {
            meff: 0.5 * m_mean,
            reff: 0.25 * g.diameter,
        },
        force: s.walls.pressure * g.diameter,
    };
    let present = |f: &str| {
        super::locate_field(c.src, &format!("contact.{f}"))
            .line
            .is_some()
    };
    let speed = (s.walls.pressure / g.density).sqrt();
    ContactParams::resolve(&input, speed, &present)
        .map_err(|(field, m)| c.err(&format!("contact.{field}"), m))
}

/// The rules of a simple-shear scenario (the box estimate at φ = 0.82 and
/// the shearing steps are returned): no walls to anchor zones or pressure
/// steps to, none of the wall-cell observables, a box at least 4 cells
/// high, a servo slow against the contacts.
fn check_simple_shear(
    c: &Ctx,
    s: &Scenario,
    ss: &SimpleShearSpec,
    area: f64,
    reach: f64,
    dt: f64,
) -> Result<(f64, u64), GrainsError> {
    c.positive("simple_shear.inertial_number", ss.inertial_number)?;
    // the servo rescales the box affinely: the grains must follow it, so
    // its time must exceed the contact time (the packing's fastest response)
    if !(ss.servo_time.is_finite() && ss.servo_time >= 1.0) {
        return Err(c.err(
            "simple_shear.servo_time",
            format!(
                "must be at least 1 (contact times): a faster servo rescales the box before the contacts respond, got {}",
                ss.servo_time
            ),
        ));
    }
    c.positive("simple_shear.max_strain_rate", ss.max_strain_rate)?;
    if ss.max_strain_rate * dt > 1e-3 {
        return Err(c.err(
            "simple_shear.max_strain_rate",
            format!(
                "max_strain_rate · dt = {:.2e} is above 1e-3: the box would change by more than 0.1 % of its height per step",
                ss.max_strain_rate * dt
            ),
        ));
    }
    if ss.every == 0 {
        return Err(c.err("simple_shear.every", "must be at least 1"));
    }
    if ss.bins == 0 {
        return Err(c.err("simple_shear.bins", "must be at least 1"));
    }
    if ss.blocks < 2 {
        return Err(c.err("simple_shear.blocks", "must be at least 2"));
    }
    if !s.forcing.is_empty() {
        return Err(c.err(
            "forcing",
            "must be empty in simple shear: zones are placed relative to the walls, and the box has none",
        ));
    }
    if !s.walls.pressure_steps.is_empty() {
        return Err(c.err(
            "walls.pressure_steps",
            "must be empty in simple shear (the box holds walls.pressure throughout)",
        ));
    }
    if !s.observables.is_empty() {
        return Err(c.err_among(
            &["observables", "simple_shear"],
            "must be empty in simple shear (set `observables: []`): the built-in observables assume walls; the box writes simple_shear.csv, simple_shear_profile.csv and simple_shear.json itself",
        ));
    }
    let height = area / (0.82 * s.cell.width);
    if height < 4.0 * reach {
        return Err(c.err(
            "grains.count",
            format!(
                "{} grains fill a box of about {height:.2} d at φ = 0.82 with cell.width = {}: simple shear needs at least 4 (d_max + skin) = {:.2} (the periodic cell list in z); add grains or narrow the cell",
                s.grains.count,
                s.cell.width,
                4.0 * reach
            ),
        ));
    }
    let gamma_dot =
        ss.inertial_number * (s.walls.pressure / s.grains.density).sqrt() / s.grains.diameter;
    let steps = ((s.run.warmup_strain + s.run.strain) / gamma_dot / dt).ceil() as u64;
    Ok((height, steps))
}

fn check_forcing(
    c: &Ctx,
    i: usize,
    f: &Forcing,
    half_gap: f64,
    d_max: f64,
) -> Result<(), GrainsError> {
    let base = format!("forcing[{i}]");
    match *f {
        Forcing::BufferLayers {
            amplitude,
            thickness,
            sigma,
        } => {
            if !amplitude.is_finite() {
                return Err(c.err(&format!("{base}.amplitude"), "must be finite"));
            }
            c.positive(&format!("{base}.thickness"), thickness)?;
            c.positive(&format!("{base}.sigma"), sigma)?;
            if thickness > half_gap {
                return Err(c.err(
                    &format!("{base}.thickness"),
                    format!(
                        "buffer thickness {thickness} does not fit the half gap (about {half_gap:.1})"
                    ),
                ));
            }
        }
        Forcing::MicroRheometer {
            amplitude,
            half_height,
            width,
        } => {
            if !amplitude.is_finite() {
                return Err(c.err(&format!("{base}.amplitude"), "must be finite"));
            }
            c.positive(&format!("{base}.half_height"), half_height)?;
            c.positive(&format!("{base}.width"), width)?;
            if half_height + 0.5 * width > half_gap - d_max {
                return Err(c.err(
                    &format!("{base}.half_height"),
                    format!(
                        "the micro-rheometer lines at ±{half_height} must lie inside the cell (half gap about {half_gap:.1})"
                    ),
                ));
            }
        }
        Forcing::Zone(ref z) => {
            if !z.amplitude.is_finite() {
                return Err(c.err(&format!("{base}.amplitude"), "must be finite"));
            }
            if !z.offset.is_finite() {
                return Err(c.err(&format!("{base}.offset"), "must be finite"));
            }
            match z.profile {
                Profile::Gaussian { sigma } => {
                    c.positive(&format!("{base}.profile.sigma"), sigma)?
                }
                Profile::Rectangular { width } => {
                    c.positive(&format!("{base}.profile.width"), width)?
                }
                Profile::Uniform => {}
                Profile::Linear { length, half_width } => {
                    c.positive(&format!("{base}.profile.length"), length)?;
                    c.positive(&format!("{base}.profile.half_width"), half_width)?;
                }
            }
            // the zone centre must lie inside the cell
            let centre = match z.anchor {
                Anchor::Center => z.offset,
                Anchor::TopWall => half_gap + z.offset,
                Anchor::BottomWall => -half_gap + z.offset,
            };
            if z.profile != Profile::Uniform && centre.abs() > half_gap {
                return Err(c.err(
                    &format!("{base}.offset"),
                    format!(
                        "the zone centre at z = {centre:.2} from the cell centre is outside the cell (half gap about {half_gap:.1})"
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// The walls' profiles (`walls.profile`, `walls.bottom_profile`) and
/// `walls.profile_friction`, each error on its dotted field (a field
/// inside `Some(...)` that cannot be located is blamed on the profile).
fn check_wall_profiles(c: &Ctx, s: &Scenario, frictional: bool) -> Result<(), GrainsError> {
    let w = &s.walls;
    let given = [
        ("walls.profile", false, true),
        ("walls.bottom_profile", true, w.bottom_profile.is_some()),
    ];
    for (field, bottom, present) in given {
        if !present {
            continue;
        }
        let p = w.profile_of(bottom);
        if let Err((sub, m)) =
            crate::wall_profile::ProfileGeometry::from_spec(p, s.cell.width, bottom)
        {
            let full = if sub.is_empty() {
                field.to_string()
            } else {
                format!("{field}.{sub}")
            };
            let at = if super::locate_field(c.src, &full).line.is_some() {
                full.clone()
            } else {
                field.to_string()
            };
            let mut e = c.err(&at, m);
            if let GrainsError::Invalid { field: f, .. } = &mut e {
                *f = full;
            }
            return Err(e);
        }
    }
    if w.profiled() && s.simple_shear.is_some() {
        return Err(c.err_among(
            &["walls.profile", "walls.bottom_profile"],
            "must be Grains in simple shear (the box has no walls)",
        ));
    }
    if let Some(mu) = w.profile_friction {
        c.non_negative("walls.profile_friction", mu)?;
        if !w.profiled() {
            return Err(c.err(
                "walls.profile_friction",
                "is the friction of profiled walls: give walls.profile (Flat, Sinusoid, Sawtooth or Polyline), or remove it",
            ));
        }
        if mu > 0.0 && !frictional {
            return Err(c.err(
                "walls.profile_friction",
                format!(
                    "is {mu} but the contact law has no tangential force (contact.tangential or contact.friction): the walls cannot be frictional"
                ),
            ));
        }
    }
    Ok(())
}

/// The rule every positive parameter of a scenario follows (a finite,
/// normal number > 0): `Err` holds the message its field gets. Shared by
/// the validation, the contact laws, the bodies' shapes and motions and the
/// wall profiles, which each wrap it in their own positioned error.
pub fn check_positive(v: f64) -> Result<(), String> {
    if v.is_finite() && v > 0.0 && v.is_normal() {
        Ok(())
    } else {
        Err(format!("must be a finite number > 0, got {v}"))
    }
}
