//! When the warm-up is over: a stationarity test over successive windows of
//! the shear flow.
//!
//! While the cell warms up, [`steady_system`] samples a few cheap global
//! quantities every few steps: the gap, the normal and shear stress on each
//! wall, the translational kinetic energy, the shear rate of the central
//! half of the gap (least-squares slope of u_x(z) over its grains) and the
//! mean u_x of the four quarters of the gap. The samples fall into windows
//! of `run.steady.window_strain` of wall strain, each cut into
//! [`SUB_BLOCKS`] sub-blocks whose means give the window's standard error.
//! At the end of each window (once the minimum warm-up `run.warmup_strain`
//! is past) the last two windows are compared quantity by quantity; the
//! flow is steady when every quantity agrees,
//!
//! `|m₂ − m₁| ≤ k √(e₁² + e₂²) + tolerance · scale`,
//!
//! with k = `run.steady.sigmas` and the scale of each quantity its natural
//! unit (d for the gap, P_w for stresses, V for velocities, 2V/gap for the
//! shear rate, the mean for the kinetic energy). A stationary velocity
//! profile in every quarter means a stationary momentum in each layer, so
//! τ(z) uniform in the bulk (the momentum balance ∂_t(ρu) = ∂_z τ of a cell
//! without x body forces); equal wall shear stresses check the same across
//! the whole gap.
//!
//! The run loop stops each warm-up chunk at a window end, so the decision
//! (and the switch to measuring) falls on the same step however the run is
//! chunked, checkpointed or resumed. After `run.steady.max_warmup_strain`
//! without a verdict the run measures anyway and says it is not steady.

use crate::clock::{Clock, Phase};
use crate::store::{FREE, GrainStore};
use crate::walls::{WallBody, wall_normal_stress, wall_shear_stress};
use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};

/// Sub-blocks per window (their means give the window's error).
pub const SUB_BLOCKS: usize = 8;
/// Samples per sub-block (sets the sampling period from the window length).
pub const SAMPLES_PER_SUB_BLOCK: u64 = 16;

/// The quantities compared, in the order of [`SteadyState::sums`].
pub const QUANTITIES: [&str; 11] = [
    "gap",
    "sigma_bottom",
    "sigma_top",
    "tau_bottom",
    "tau_top",
    "ke_trans",
    "gammadot_centre",
    "ux_quarter_1",
    "ux_quarter_2",
    "ux_quarter_3",
    "ux_quarter_4",
];
const NQ: usize = QUANTITIES.len();

/// The means and errors of one window.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Window {
    /// Mean of each quantity over the window.
    pub mean: Vec<f64>,
    /// Standard error of each mean (sub-block scatter / √n).
    pub error: Vec<f64>,
}

/// One quantity's comparison of the last two windows.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Comparison {
    /// The quantity (see [`QUANTITIES`]).
    pub name: String,
    /// Its mean over the earlier window.
    pub before: f64,
    /// Its mean over the later window.
    pub after: f64,
    /// The largest change that counts as steady.
    pub allowed: f64,
}

/// What `meta.json` says of the warm-up's end.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SteadyReport {
    /// Whether the flow was found steady before the strain cap.
    pub steady: bool,
    /// Wall strain at which it was found steady (or the cap was reached).
    pub strain: f64,
    /// Step of the decision.
    pub step: u64,
    /// Windows compared.
    pub windows: usize,
    /// The last comparison (why it was steady, or what still drifted).
    pub last: Vec<Comparison>,
}

/// The stationarity detector's state (a resource, checkpointed).
#[derive(Resource, Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SteadyState {
    /// Steps per window (fixed when shearing starts; 0 before).
    pub window_steps: u64,
    /// Sampling period in steps.
    pub every: u64,
    /// Step at which shearing started.
    pub start_step: u64,
    /// Wall strain before the first window may be compared.
    pub min_strain: f64,
    /// k of the test.
    pub sigmas: f64,
    /// Relative tolerance on each quantity's scale.
    pub tolerance: f64,
    /// P_w and V, the scales of stresses and velocities.
    pub scales: (f64, f64),
    /// Sums of the quantities in the sub-block in progress.
    pub sums: Vec<f64>,
    /// Samples in the sub-block in progress.
    pub n: u64,
    /// Means of the complete sub-blocks of the window in progress.
    pub sub_means: Vec<Vec<f64>>,
    /// The last complete windows (at most two).
    pub windows: Vec<Window>,
    /// Windows completed in all.
    pub windows_done: usize,
    /// The last comparison.
    pub last: Vec<Comparison>,
    /// Set when the flow is found steady: the report.
    pub verdict: Option<SteadyReport>,
}

impl SteadyState {
    /// A detector with the scenario's settings, not yet started.
    pub fn new(
        spec: &crate::scenario::SteadySpec,
        min_strain: f64,
        pressure: f64,
        speed: f64,
    ) -> Self {
        Self {
            window_steps: 0,
            every: 1,
            start_step: 0,
            min_strain,
            sigmas: spec.sigmas,
            tolerance: spec.tolerance,
            scales: (pressure, speed.abs()),
            sums: vec![0.0; NQ],
            n: 0,
            sub_means: Vec::new(),
            windows: Vec::new(),
            windows_done: 0,
            last: Vec::new(),
            verdict: None,
        }
    }

    /// Start the windows when shearing starts, `window_steps` steps each.
    pub fn start(&mut self, step: u64, window_steps: u64) {
        let per_window = SUB_BLOCKS as u64 * SAMPLES_PER_SUB_BLOCK;
        self.every = (window_steps / per_window).max(1);
        self.window_steps = self.every * per_window;
        self.start_step = step;
    }

    /// Steps from `step` to the end of the window in progress.
    pub fn steps_to_window_end(&self, step: u64) -> u64 {
        if self.window_steps == 0 {
            return u64::MAX;
        }
        let done = step.saturating_sub(self.start_step) % self.window_steps;
        self.window_steps - done
    }

    /// The report at the strain cap, when no window pair agreed.
    pub fn not_steady(&self, step: u64, strain: f64) -> SteadyReport {
        SteadyReport {
            steady: false,
            strain,
            step,
            windows: self.windows_done,
            last: self.last.clone(),
        }
    }

    fn sample(&mut self, q: &[f64; NQ]) {
        for (s, v) in self.sums.iter_mut().zip(q) {
            *s += v;
        }
        self.n += 1;
        if self.n < SAMPLES_PER_SUB_BLOCK {
            return;
        }
        let m: Vec<f64> = self.sums.iter().map(|s| s / self.n as f64).collect();
        self.sub_means.push(m);
        self.sums.iter_mut().for_each(|s| *s = 0.0);
        self.n = 0;
        if self.sub_means.len() < SUB_BLOCKS {
            return;
        }
        let subs = std::mem::take(&mut self.sub_means);
        self.windows.push(window_of(&subs));
        if self.windows.len() > 2 {
            self.windows.remove(0);
        }
        self.windows_done += 1;
    }

    /// Compare the last two windows; true when every quantity agrees.
    fn compare(&mut self) -> bool {
        let [w1, w2] = &self.windows[..] else {
            return false;
        };
        let (p, v) = self.scales;
        let gap = w2.mean[0];
        let gd_scale = if gap > 0.0 { 2.0 * v / gap } else { 0.0 };
        let scale = |k: usize| match k {
            0 => 1.0,
            1..=4 => p,
            5 => w2.mean[5].abs().max(w1.mean[5].abs()),
            6 => gd_scale,
            _ => v,
        };
        self.last = (0..NQ)
            .map(|k| Comparison {
                name: QUANTITIES[k].into(),
                before: w1.mean[k],
                after: w2.mean[k],
                allowed: self.sigmas * w1.error[k].hypot(w2.error[k]) + self.tolerance * scale(k),
            })
            .collect();
        self.last
            .iter()
            .all(|c| (c.after - c.before).abs() <= c.allowed)
    }
}

fn window_of(subs: &[Vec<f64>]) -> Window {
    let n = subs.len() as f64;
    let mean: Vec<f64> = (0..NQ)
        .map(|k| subs.iter().map(|s| s[k]).sum::<f64>() / n)
        .collect();
    let error = (0..NQ)
        .map(|k| {
            let v = subs.iter().map(|s| (s[k] - mean[k]).powi(2)).sum::<f64>() / (n - 1.0);
            (v / n).sqrt()
        })
        .collect();
    Window { mean, error }
}

/// The sampled quantities of the cell now (see [`QUANTITIES`]).
fn quantities(store: &GrainStore, walls: &Query<&WallBody>) -> [f64; NQ] {
    let mut q = [0.0; NQ];
    let (mut zb, mut zt) = (0.0, 0.0);
    for w in walls {
        let (s, t) = (
            wall_normal_stress(w, store.width),
            wall_shear_stress(w, store.width),
        );
        if w.bottom {
            zb = w.z;
            (q[1], q[3]) = (s, t);
        } else {
            zt = w.z;
            (q[2], q[4]) = (s, t);
        }
    }
    let gap = zt - zb;
    q[0] = gap;
    let zc = 0.5 * (zb + zt);
    // central half: least-squares slope of u_x(z); quarters: mean u_x
    let (mut n, mut sz, mut su, mut szz, mut szu) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut quarter = [(0.0f64, 0.0f64); 4];
    let mut ke = 0.0;
    for k in 0..store.len() {
        if store.body[k] != FREE {
            continue;
        }
        let (p, v) = (store.pos[k], store.vel[k]);
        ke += 0.5 * store.mass[k] * v.length_squared();
        let u = (p.y - zb) / gap;
        let j = ((u * 4.0).max(0.0) as usize).min(3);
        quarter[j].0 += v.x;
        quarter[j].1 += 1.0;
        let z = p.y - zc;
        if z.abs() < 0.25 * gap {
            n += 1.0;
            sz += z;
            su += v.x;
            szz += z * z;
            szu += z * v.x;
        }
    }
    q[5] = ke;
    let den = n * szz - sz * sz;
    q[6] = if den > 0.0 {
        (n * szu - sz * su) / den
    } else {
        0.0
    };
    for (j, (s, c)) in quarter.iter().enumerate() {
        q[7 + j] = if *c > 0.0 { s / c } else { 0.0 };
    }
    q
}

/// Sample the warm-up and decide at each window end (set `Observe`).
pub fn steady_system(
    mut st: ResMut<SteadyState>,
    store: Res<GrainStore>,
    clock: Res<Clock>,
    walls: Query<&WallBody>,
) {
    if clock.phase != Phase::Warmup || st.window_steps == 0 || st.verdict.is_some() {
        return;
    }
    let since = clock.step - st.start_step;
    if since == 0 || !since.is_multiple_of(st.every) {
        return;
    }
    let q = quantities(&store, &walls);
    st.sample(&q);
    if since.is_multiple_of(st.window_steps) && clock.strain >= st.min_strain && st.compare() {
        st.verdict = Some(SteadyReport {
            steady: true,
            strain: clock.strain,
            step: clock.step,
            windows: st.windows_done,
            last: st.last.clone(),
        });
    }
}

/// The stationarity detector (scheduled when the scenario asks for it).
pub struct SteadyPlugin;
impl crate::plugin::SimPlugin for SteadyPlugin {
    fn name(&self) -> String {
        "steady_state".into()
    }
    fn build(&self, b: &mut crate::plugin::SimBuilder) -> Result<(), crate::GrainsError> {
        let s = b.scenario;
        let Some(spec) = &s.run.steady else {
            return Ok(());
        };
        b.insert_resource(SteadyState::new(
            spec,
            s.run.warmup_strain,
            s.walls.pressure,
            s.walls.speed,
        ));
        b.add_system(crate::schedule::StepSet::Observe, steady_system);
        b.persist::<SteadyState>("steady")?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn detector() -> SteadyState {
        let spec = crate::scenario::SteadySpec::default();
        let mut s = SteadyState::new(&spec, 0.0, 1.0, 1.0);
        s.start(0, 1);
        s
    }

    /// Feed `windows` windows of a signal f(sample index) in every quantity.
    fn feed(s: &mut SteadyState, windows: usize, f: impl Fn(usize) -> f64) -> Vec<bool> {
        let per = SUB_BLOCKS * SAMPLES_PER_SUB_BLOCK as usize;
        let mut verdicts = Vec::new();
        for i in 0..windows * per {
            let mut q = [f(i); NQ];
            q[0] += 10.0; // a gap
            s.sample(&q);
            if (i + 1) % per == 0 {
                verdicts.push(s.compare());
            }
        }
        verdicts
    }

    #[test]
    fn a_stationary_noisy_signal_is_steady() {
        // a deterministic pseudo-random signal of unit amplitude, far above
        // the tolerance floor (0.01 of unit scales): steadiness must come
        // from the errors, not the floor
        let mut s = detector();
        s.tolerance = 0.0;
        let v = feed(&mut s, 6, |i| {
            ((i as f64 * 12.9898).sin() * 43758.5453).fract()
        });
        assert!(!v[0], "one window cannot be compared");
        let passed = v[1..].iter().filter(|&&b| b).count();
        assert!(passed >= 3, "white noise should pass the 3σ test: {v:?}");
    }

    #[test]
    fn a_drift_larger_than_the_noise_is_not_steady() {
        // a ramp of 1 per window under noise of amplitude 0.5: the window
        // means differ by 1, their errors are ≈ 0.05
        let mut s = detector();
        let per = (SUB_BLOCKS * SAMPLES_PER_SUB_BLOCK as usize) as f64;
        let v = feed(&mut s, 5, |i| {
            i as f64 / per + 0.5 * ((i as f64 * 12.9898).sin() * 43758.5453).fract()
        });
        assert!(v.iter().all(|&b| !b), "{v:?}");
        let gap = s.last.iter().find(|c| c.name == "gap").unwrap();
        assert!((gap.after - gap.before - 1.0).abs() < 0.1, "{gap:?}");
    }

    #[test]
    fn windows_end_on_fixed_steps() {
        let mut s = detector();
        s.start(1000, 1000);
        // 128 samples a window: every 7 steps, 896 steps a window
        assert_eq!(s.every, 7);
        assert_eq!(s.window_steps, 896);
        assert_eq!(s.steps_to_window_end(1000), 896);
        assert_eq!(s.steps_to_window_end(1895), 1);
        assert_eq!(s.steps_to_window_end(1896), 896);
    }
}
