//! Broad phase: a cell list, periodic in x, feeding a Verlet neighbour list
//! with a skin. The list is rebuilt when the largest displacement since the
//! last build exceeds half the skin; at each rebuild the grains are re-sorted
//! by cell for cache locality and the tangential contact history is carried
//! over to the new list.

pub(crate) mod cells;
mod neighbors;

pub use cells::CellGrid;
pub use neighbors::{NeighborList, OPEN, Pair, PairForce, SLIDING, STICKING, broad_phase_system};

/// Cell list + Verlet list (always present).
pub struct BroadPhasePlugin;
impl crate::plugin::SimPlugin for BroadPhasePlugin {
    fn name(&self) -> String {
        "broad_phase".into()
    }
    fn build(&self, b: &mut crate::plugin::SimBuilder) -> Result<(), crate::GrainsError> {
        b.add_system(crate::schedule::StepSet::Broad, broad_phase_system);
        b.persist::<NeighborList>("neighbor_list")?;
        Ok(())
    }
}
