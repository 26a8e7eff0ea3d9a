//! Feasibility: the verdicts a plan carries, and the clearance of flown paths.
//!
//! - [`feasibility`]: violation codes and verdicts;
//! - [`clearance`]: bars and laid rope as obstacles, and the clearance queries on them;
//! - `grid`: straight obstacle pieces and the hash grid the queries search;
//! - `kept_grid`: bars or ropes in such a grid, kept from one plan to the next;
//! - [`rope_shapes`]: the links' predicted ropes against the ground, the bars and each other;
//! - [`track`]: a vehicle's sampled positions, for the clearance and separation checks.

pub mod clearance;
pub mod feasibility;
pub(crate) mod grid;
pub(crate) mod kept_grid;
pub mod rope_shapes;
pub mod track;
