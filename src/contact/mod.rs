//! Contact forces: the linear spring-dashpot normal law, the tangential
//! spring with a Coulomb cap, and the kernel that applies them over the
//! neighbour list (monomorphised per law: the frictionless kernel contains
//! no tangential code).

pub mod kernel;
pub mod normal;
pub mod params;
pub mod tangential;

pub use kernel::{
    ChunkEnergy, ContactEnergy, LeImage, StepContactEnergy, compute_contacts, compute_contacts_le,
    compute_contacts_with_energy, contact_energy_system, contact_system, gather_forces,
};
pub use params::ContactParams;

use crate::error::GrainsError;
use crate::plugin::{SimBuilder, SimPlugin};
use crate::schedule::StepSet;

/// The normal spring-dashpot law alone (μ_p = 0); the flag selects the
/// kernel that also accounts contact energy (for the energy budget).
pub struct FrictionlessContactPlugin(pub bool);
impl SimPlugin for FrictionlessContactPlugin {
    fn name(&self) -> String {
        "contact_frictionless".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        if self.0 {
            b.add_system(StepSet::Contacts, contact_energy_system::<false>);
        } else {
            b.add_system(StepSet::Contacts, contact_system::<false>);
        }
        Ok(())
    }
}

/// The normal law plus the tangential spring with Coulomb cap and its
/// history; the flag selects the energy-accounting kernel.
pub struct FrictionalContactPlugin(pub bool);
impl SimPlugin for FrictionalContactPlugin {
    fn name(&self) -> String {
        "contact_frictional".into()
    }
    fn build(&self, b: &mut SimBuilder) -> Result<(), GrainsError> {
        b.world
            .resource_mut::<crate::broad_phase::NeighborList>()
            .keep_history = true;
        if self.0 {
            b.add_system(StepSet::Contacts, contact_energy_system::<true>);
        } else {
            b.add_system(StepSet::Contacts, contact_system::<true>);
        }
        Ok(())
    }
}
