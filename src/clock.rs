//! The simulation clock and the phase of the run.

use bevy_ecs::prelude::*;
use serde::{Deserialize, Serialize};

/// Which part of the run is going on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Phase {
    /// Compression of the loose start under P_w, walls at rest in x.
    Prepare,
    /// Shearing before measurement.
    Warmup,
    /// Shearing while profiles accumulate.
    Measure,
}

impl Phase {
    /// A lower-case name for outputs.
    pub fn name(self) -> &'static str {
        match self {
            Phase::Prepare => "prepare",
            Phase::Warmup => "warmup",
            Phase::Measure => "measure",
        }
    }
}

/// Step counter, time and strain; read by every system that needs them.
#[derive(Resource, Debug, Clone, Serialize, Deserialize)]
pub struct Clock {
    /// Time step.
    pub dt: f64,
    /// Steps done.
    pub step: u64,
    /// Time.
    pub time: f64,
    /// Current phase.
    pub phase: Phase,
    /// Time at which shearing started.
    pub shear_start: f64,
    /// Shear strain since shearing started (relative wall displacement / gap).
    pub strain: f64,
    /// Step at which shearing started (the compression may run at another dt).
    pub shear_start_step: Option<u64>,
    /// The compression's time step (`dt` until shearing starts).
    pub dt_prepare: f64,
}

impl Clock {
    /// A clock at t = 0 in the preparation phase.
    pub fn new(dt: f64) -> Self {
        Self {
            dt,
            step: 0,
            time: 0.0,
            phase: Phase::Prepare,
            shear_start: 0.0,
            strain: 0.0,
            shear_start_step: None,
            dt_prepare: dt,
        }
    }

    /// The time at a step of this run (the compression's steps at its own dt).
    pub fn time_at(&self, step: u64) -> f64 {
        match self.shear_start_step {
            Some(s0) if step > s0 => self.shear_start + (step - s0) as f64 * self.dt,
            Some(s0) => s0.min(step) as f64 * self.dt_prepare,
            None => step as f64 * self.dt_prepare,
        }
    }
}
