//! Flyknot's pure core: from a tensile-structure design to knots, trajectories, rope shapes
//! and feasibility verdicts, after Augugliaro et al., "Knot-tying with flying machines for
//! aerial construction" (IROS 2015).
//!
//! No I/O and no async: everything here is a function of its arguments, so the same code runs
//! in the server, the command line and the browser (wasm32). Units are SI throughout (metres,
//! seconds, newtons, radians); the world frame is right-handed with z up.
//!
//! The modules follow the flow of the data, bottom-up:
//!
//! - [`knot`]: a knot's topology (P-data, cross moves, topology of a path), its plane and
//!   points, the visit policy and the knot library;
//! - [`design`]: the design document, its validation and the edits an editor makes;
//! - [`rope`]: the rope's physics: catenary, capstan friction, the knot model and learning;
//! - [`motion`]: what a vehicle flies: minimum-jerk primitives, cross arcs, trajectories,
//!   heading, holds and the flight builder;
//! - [`check`]: verdicts, and the clearance of flown paths from bars and laid rope;
//! - [`plan`](mod@plan): design → [`Plan`] ([`plan::plan`]), and [`plan::replan`] for editors;
//! - [`output`]: what leaves the library: the scene a viewer draws and its wire protocol,
//!   and the per-vehicle flight exports.
//!
//! The data flows one way: [`Design`] (validated) → [`plan::plan`] → [`Plan`] (knots,
//! trajectories, catenaries, verdicts) → [`output`]. An editor replanning after each edit uses
//! [`plan::replan`] with a [`plan::PlanCache`]: the same plan, flying again only the vehicles
//! the edit concerns.

pub mod check;
pub mod design;
pub mod knot;
pub mod motion;
pub mod output;
pub mod plan;
pub mod rope;

pub use design::Design;
pub use plan::{Plan, plan};

#[cfg(test)]
mod fixtures;
