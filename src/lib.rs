//! grains: a 2D discrete-element simulator for dense granular shear flows.
//!
//! The data path reads one way: a RON [`scenario`] is parsed and validated,
//! [`sim::Simulation::new`] builds an ECS world and a step schedule holding
//! only the [`plugin`]s the scenario calls for, each step runs the sets of
//! [`schedule::StepSet`] in order, and observables write the run folder as
//! they go.
//!
//! Units: mean diameter d = 1, density ρ = 1, wall pressure P_w = 1; time in
//! d√(ρ/P), stiffness as k_n/P.

pub mod animate;
pub mod bench;
pub mod bodies;
pub mod broad_phase;
pub mod cache;
pub mod checkpoint;
pub mod cli;
pub mod clock;
pub mod contact;
pub mod core_plugins;
pub mod error;
pub mod figure;
pub mod forcing;
pub mod fuzz;
pub mod integrate;
pub mod observe;
pub mod output;
pub mod plot;
pub mod plugin;
pub mod prepare;
pub mod scenario;
pub mod schedule;
pub mod signals;
pub mod sim;
pub mod simple_shear;
pub mod start;
pub mod steady;
pub mod store;
pub mod study;
pub mod sweep;
pub mod theory;
pub mod thread_probe;
pub mod wall_profile;
pub mod walls;
pub mod watchdog;

pub use error::GrainsError;
pub use plugin::{
    ParamError, PluginRegistry, RunEnd, SimBuilder, SimFinish, SimPlugin, parse_params,
};
pub use scenario::{LoadedScenario, Scenario};
pub use sim::{SimOptions, Simulation};
pub use store::{GrainInit, GrainStore};
