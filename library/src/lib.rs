//! Flyknot's pure core: from a tensile-structure design to knots, trajectories, rope shapes
//! and feasibility verdicts, after Augugliaro et al., "Knot-tying with flying machines for
//! aerial construction" (IROS 2015).
//!
//! No I/O and no async: everything here is a function of its arguments, so the same code runs
//! in the server, the command line and the browser (wasm32). Units are SI throughout (metres,
//! seconds, newtons, radians); the world frame is right-handed with z up.
//!
//! The data flows one way: [`design::Design`] (validated) → [`plan::plan`] → [`plan::Plan`]
//! (knots, trajectories, catenaries, verdicts) → [`export`] formats. An editor replanning
//! after each edit uses [`plan::replan`] with a [`plan::PlanCache`]: the same plan, flying
//! again only the vehicles the edit concerns.

pub mod catenary;
pub mod clearance;
pub mod cross;
pub mod design;
pub mod export;
pub mod feasibility;
pub mod flight;
pub mod friction;
pub mod heading;
pub mod knots;
pub mod learning;
pub mod model;
pub mod pdata;
pub mod plan;
pub mod plane;
pub mod policy;
pub mod primitive;
pub mod scene;
pub mod schedule;
pub mod topology;
pub mod trajectory;

pub use design::Design;
pub use plan::{Plan, plan};
