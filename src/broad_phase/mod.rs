//! Broad phase: a cell list, periodic in x, feeding a Verlet neighbour list
//! with a skin. The list is rebuilt when the largest displacement since the
//! last build exceeds half the skin; at each rebuild the grains are re-sorted
//! by cell for cache locality and the tangential contact history is carried
//! over to the new list.

pub(crate) mod cells;
mod neighbors;

pub use cells::CellGrid;
pub use neighbors::{NeighborList, OPEN, Pair, PairForce, SLIDING, STICKING, broad_phase_system};
