//! Feasibility: the verdicts a plan carries, and the clearance of flown paths.
//!
//! - [`feasibility`]: violation codes and verdicts;
//! - [`clearance`]: bars and laid rope as obstacles, and the clearance queries on them;
//! - [`track`]: a vehicle's sampled positions, for the clearance and separation checks.

pub mod clearance;
pub mod feasibility;
pub mod track;
