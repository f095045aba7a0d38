//! When the warm-up is over: the MSER truncation rule over batch means of
//! the shear flow.
//!
//! While the cell warms up, [`steady_system`] samples a few cheap global
//! quantities every few steps: the gap, the normal and shear stress on each
//! wall, the translational kinetic energy, the shear rate of the central
//! half of the gap (least-squares slope of u_x(z) over its grains) and the
//! mean u_x of the four quarters of the gap. The samples are averaged over
//! batches of `run.steady.window_strain / 8` of wall strain. At the end of
//! each window (once the minimum warm-up `run.warmup_strain` is past), each
//! quantity's batch series y₁…y_n is put to the marginal standard error rule
//! (MSER, White 1997; the rule Hoad, Robinson & Davies 2010 found the most
//! reliable for warm-up deletion): the truncation d* minimises
//!
//! `MSER(d) = Σ_{i>d} (y_i − ȳ_d)² / (n − d)²`, 0 ≤ d ≤ n/2,
//!
//! the squared standard error of the mean of what is left, which grows when
//! a transient is kept and when good data is thrown away. The flow is steady
//! when every quantity's d* lies in the first third of the series (d* < n/3:
//! at least twice as much stationary data behind it as was cut; on a steady
//! drift d* goes to the far end of its range, near n/2); the verdict names
//! the strain from which each quantity is stationary. Slow stationary fluctuations
//! (intermittent creep below yield) are not mistaken for drift, as a
//! comparison of neighbouring windows with their own errors would.
//! A stationary velocity profile in every quarter means a stationary
//! momentum in each layer, so τ(z) uniform in the bulk (the momentum
//! balance ∂_t(ρu) = ∂_z τ of a cell without x body forces); equal wall
//! shear stresses check the same across the whole gap.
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

/// Batches per window (the decision period).
pub const SUB_BLOCKS: usize = 8;
/// Samples per batch (sets the sampling period from the window length).
pub const SAMPLES_PER_SUB_BLOCK: u64 = 16;

/// The quantities tested, in the order of [`SteadyState::sums`].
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

/// One quantity's MSER truncation at a decision.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Truncation {
    /// The quantity (see [`QUANTITIES`]).
    pub name: String,
    /// Wall strain from which the series is stationary (the end of batch d*).
    pub from_strain: f64,
    /// Mean of the batches after d*.
    pub mean: f64,
    /// Its standard error, √MSER(d*).
    pub error: f64,
    /// Whether d* lies in the first third of the series.
    pub stationary: bool,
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
    /// Decisions taken (windows).
    pub windows: usize,
    /// The last decision, quantity by quantity.
    pub last: Vec<Truncation>,
}

/// The MSER truncation d* ∈ [0, n/2] of a series and MSER(d*).
pub fn mser(y: &[f64]) -> (usize, f64) {
    let n = y.len();
    let mut best = (0, f64::INFINITY);
    // suffix sums from the end: Σy and Σy² of y[d..]
    let (mut s1, mut s2) = (0.0, 0.0);
    let mut stats = vec![(0.0, 0.0); n + 1];
    for d in (0..n).rev() {
        s1 += y[d];
        s2 += y[d] * y[d];
        stats[d] = (s1, s2);
    }
    for (d, &(s1, s2)) in stats.iter().enumerate().take(n / 2 + 1) {
        let m = (n - d) as f64;
        // Σ (y − ȳ)² = Σy² − (Σy)²/m, clamped at 0 against rounding
        let ss = (s2 - s1 * s1 / m).max(0.0);
        let v = ss / (m * m);
        if v < best.1 {
            best = (d, v);
        }
    }
    best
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
    /// Wall strain before which no decision is taken.
    pub min_strain: f64,
    /// Sums of the quantities in the batch in progress.
    pub sums: Vec<f64>,
    /// Samples in the batch in progress.
    pub n: u64,
    /// The complete batches' means, quantity by quantity.
    pub batches: Vec<Vec<f64>>,
    /// Wall strain at the end of each batch.
    pub batch_strain: Vec<f64>,
    /// Decisions taken.
    pub windows_done: usize,
    /// The last decision.
    pub last: Vec<Truncation>,
    /// Set when the flow is found steady: the report.
    pub verdict: Option<SteadyReport>,
}

impl SteadyState {
    /// A detector with the scenario's minimum warm-up, not yet started.
    pub fn new(min_strain: f64) -> Self {
        Self {
            window_steps: 0,
            every: 1,
            start_step: 0,
            min_strain,
            sums: vec![0.0; NQ],
            n: 0,
            batches: vec![Vec::new(); NQ],
            batch_strain: Vec::new(),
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

    /// The report at the strain cap, when no decision found it steady.
    pub fn not_steady(&self, step: u64, strain: f64) -> SteadyReport {
        SteadyReport {
            steady: false,
            strain,
            step,
            windows: self.windows_done,
            last: self.last.clone(),
        }
    }

    fn sample(&mut self, q: &[f64; NQ], strain: f64) {
        for (s, v) in self.sums.iter_mut().zip(q) {
            *s += v;
        }
        self.n += 1;
        if self.n < SAMPLES_PER_SUB_BLOCK {
            return;
        }
        for (b, s) in self.batches.iter_mut().zip(&mut self.sums) {
            b.push(*s / self.n as f64);
            *s = 0.0;
        }
        self.batch_strain.push(strain);
        self.n = 0;
    }

    /// Put every quantity to the MSER rule; true when all are stationary.
    fn decide(&mut self) -> bool {
        self.windows_done += 1;
        let n = self.batch_strain.len();
        self.last = (0..NQ)
            .map(|k| {
                let y = &self.batches[k];
                let (d, v) = mser(y);
                let kept = &y[d..];
                Truncation {
                    name: QUANTITIES[k].into(),
                    from_strain: if d == 0 {
                        0.0
                    } else {
                        self.batch_strain[d - 1]
                    },
                    mean: kept.iter().sum::<f64>() / kept.len() as f64,
                    error: v.sqrt(),
                    stationary: 3 * d < n,
                }
            })
            .collect();
        n >= 2 * SUB_BLOCKS && self.last.iter().all(|t| t.stationary)
    }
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
    for k in 0..store.len() {
        if store.body[k] != FREE {
            continue;
        }
        let (p, v) = (store.pos[k], store.vel[k]);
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
    q[5] = store.kinetic_energy().0;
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
    st.sample(&q, clock.strain);
    if since.is_multiple_of(st.window_steps) && clock.strain >= st.min_strain && st.decide() {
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
        if s.run.steady.is_none() {
            return Ok(());
        }
        b.insert_resource(SteadyState::new(s.run.warmup_strain));
        b.add_system(crate::schedule::StepSet::Observe, steady_system);
        b.persist::<SteadyState>("steady")?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A deterministic pseudo-random number in [0, 1).
    fn noise(i: usize) -> f64 {
        ((i as f64 * 12.9898).sin() * 43758.5453).fract().abs()
    }

    #[test]
    fn mser_keeps_all_of_a_stationary_series() {
        let y: Vec<f64> = (0..64).map(noise).collect();
        let (d, v) = mser(&y);
        assert!(d < 16, "d* = {d}");
        // √MSER is the standard error of the mean, ≈ (1/√12)/√64 for uniform noise
        assert!((v.sqrt() - 0.2887 / 8.0).abs() < 0.01, "{}", v.sqrt());
    }

    #[test]
    fn mser_cuts_a_transient() {
        // an exponential relaxation of amplitude 10 over ≈ 10 batches, then noise
        let y: Vec<f64> = (0..64)
            .map(|i| 10.0 * (-(i as f64) / 3.0).exp() + noise(i))
            .collect();
        let (d, _) = mser(&y);
        assert!((5..=20).contains(&d), "d* = {d}");
    }

    #[test]
    fn a_ramp_is_never_stationary() {
        let y: Vec<f64> = (0..64).map(|i| i as f64 * 0.1 + noise(i)).collect();
        let (d, _) = mser(&y);
        assert!(3 * d >= 64, "d* = {d} goes to the far end on a drift");
    }

    fn feed(s: &mut SteadyState, batches: usize, f: impl Fn(usize) -> f64) -> Vec<bool> {
        let mut verdicts = Vec::new();
        for i in 0..batches * SAMPLES_PER_SUB_BLOCK as usize {
            let b = i / SAMPLES_PER_SUB_BLOCK as usize;
            s.sample(&[f(b) + 0.1 * noise(i); NQ], b as f64);
            if (i + 1) % (SUB_BLOCKS * SAMPLES_PER_SUB_BLOCK as usize) == 0 {
                verdicts.push(s.decide());
            }
        }
        verdicts
    }

    #[test]
    fn slow_stationary_fluctuations_are_steady_and_a_drift_is_not() {
        // a slow oscillation of period 6 batches is stationary
        let mut s = SteadyState::new(0.0);
        let v = feed(&mut s, 48, |b| (b as f64).sin());
        assert!(!v[0], "one window is too short to decide");
        assert!(v[2..].iter().all(|&b| b), "{v:?}");
        // a steady drift never is; the verdict says which quantity drifts
        let mut s = SteadyState::new(0.0);
        let v = feed(&mut s, 48, |b| b as f64 * 0.05);
        assert!(v.iter().all(|&b| !b), "{v:?}");
        assert!(s.last.iter().all(|t| !t.stationary));
    }

    #[test]
    fn windows_end_on_fixed_steps() {
        let mut s = SteadyState::new(0.0);
        s.start(1000, 1000);
        // 128 samples a window: every 7 steps, 896 steps a window
        assert_eq!(s.every, 7);
        assert_eq!(s.window_steps, 896);
        assert_eq!(s.steps_to_window_end(1000), 896);
        assert_eq!(s.steps_to_window_end(1895), 1);
        assert_eq!(s.steps_to_window_end(1896), 896);
    }
}
