//! Observables: each is a resource plus a system in the `Observe` set, added
//! only when the scenario asks for it, writing its CSV as the run goes.

pub mod profiles;
pub mod timeseries;

pub use profiles::{Profiles, disk_area_below};
pub use timeseries::{TimeRow, TimeSeries};
