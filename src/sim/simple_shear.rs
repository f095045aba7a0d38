//! The simple-shear box's side of the run: its construction from a
//! scenario (no walls, Lees–Edwards images), the plan of its stages (it
//! shears from the first step) and its summary. The box itself, its
//! systems and plugins are in [`crate::simple_shear`].

use super::{RunState, SimOptions, Simulation, Stage};
use crate::broad_phase::NeighborList;
use crate::error::GrainsError;
use crate::scenario::LoadedScenario;
use crate::simple_shear::{LeBox, SimpleShearSeries, SimpleShearSummary, loose_box};
use crate::store::GrainInit;

impl Simulation {
    /// The simulation of a simple-shear scenario from its loose start
    /// (`resuming`: for [`Simulation::resume_from`]).
    pub(crate) fn simple_shear(
        loaded: &LoadedScenario,
        opts: &SimOptions,
        resuming: bool,
    ) -> Result<Self, GrainsError> {
        let ss = loaded
            .scenario
            .simple_shear
            .as_ref()
            .expect("a simple-shear scenario");
        let (grains, _) = loose_box(&loaded.scenario, ss);
        let mut sim = Self::assemble_box(loaded, &grains, opts, resuming)?;
        // the build's initial list is not periodic in z: the first step's
        // broad phase rebuilds it
        sim.world.resource_mut::<NeighborList>().dirty = true;
        Ok(sim)
    }

    /// A simple-shear simulation holding the given grains in a box of height
    /// `height` (tests), image shift 0.
    pub fn simple_shear_with_grains(
        loaded: &LoadedScenario,
        grains: &[GrainInit],
        height: f64,
        opts: &SimOptions,
    ) -> Result<Self, GrainsError> {
        let mut sim = Self::assemble_box(loaded, grains, opts, false)?;
        {
            let mut b = sim.world.resource_mut::<LeBox>();
            b.height = height;
            b.ref_height = height;
        }
        sim.world.resource_mut::<NeighborList>().dirty = true;
        Ok(sim)
    }

    /// The plan of a simple-shear run, which shears from its first step:
    /// the warm-up and measured steps at the imposed γ̇ (the run loop calls
    /// this for the stage `Prepare`, which such a run skips).
    pub(crate) fn plan_simple_shear(&mut self, rs: &mut RunState) {
        let dt = self.clock().dt;
        let gd = self.world.resource::<LeBox>().gamma_dot;
        let steps_for = |strain: f64| (strain / (gd * dt)).ceil() as u64;
        let r = &self.loaded.scenario.run;
        rs.warm_steps = steps_for(r.warmup_strain);
        rs.measure_steps = match (rs.overrides.steps, rs.overrides.strain) {
            (Some(n), _) => n,
            (None, Some(s)) => steps_for(s),
            (None, None) => steps_for(r.strain),
        };
        rs.stage = Stage::Warmup;
        rs.stage_done = 0;
    }

    /// The block-averaged measurement of a simple-shear run so far.
    pub fn simple_shear_summary(&self) -> SimpleShearSummary {
        let b = self.world.resource::<LeBox>();
        let s = &self.loaded.scenario;
        self.world
            .resource::<SimpleShearSeries>()
            .summary(b, s.grains.diameter, s.grains.density)
    }
}
