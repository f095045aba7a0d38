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
