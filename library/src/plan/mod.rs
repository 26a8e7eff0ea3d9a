//! From a design to a plan: every knot laid out and realised, every link's catenary, every
//! vehicle's timed trajectory, and the feasibility verdicts.
//!
//! - [`plan`] and [`replan`] are the entry points; [`Plan`] and the types in it are what every
//!   output (plan JSON, scene, exports, recordings) is made from (module `output`, a leaf);
//! - `planner`: the knots laid out and their planes, the links solved, the vehicles flown in
//!   design order, the final checks;
//! - `fly`: flying one vehicle (its knots' arcs and joins, the routes between them), or
//!   reusing its previous flight;
//! - `joins`: choosing a knot's joins so that its flown path keeps d and reads as its
//!   P-data in every slightly tilted view;
//! - `cache`: what [`replan`] keeps between plans ([`PlanCache`]);
//! - `proof`: the topology proof, the P-data of every flown knot path read back;
//! - `knot_checks`: each tied knot within its bar's ends and holding its link (eq. 7);
//! - [`schedule`]: the holds that keep every pair of vehicles apart.

mod cache;
mod fly;
mod joins;
mod knot_checks;
pub(crate) mod output;
mod planner;
mod proof;
pub mod schedule;

pub use cache::PlanCache;
pub use output::{CatenaryPlan, KnotPlan, KnotPoints, LinkPlan, Plan, VehiclePlan};
pub use planner::{ARC_TRIM, CATENARY_POINTS};
pub use proof::{knot_arcs, knot_path, knot_pdata};

use crate::design::{Design, DesignErrors};
use planner::Planner;

/// Plans a design: validates it, then lays out and realises every knot, solves every link and
/// builds every vehicle's trajectory, and checks feasibility.
///
/// Returns the design's problems if it is invalid; an infeasible design still gets a plan,
/// with its violations. Cost: linear in the number of knots and links, plus the clearance
/// checks over the sampled trajectories.
pub fn plan(design: &Design) -> Result<Plan, DesignErrors> {
    design.validate()?;
    Ok(schedule::separate(design, |holds| {
        Planner::new(design, holds, None).run()
    }))
}

/// Plans a design like [`plan`], reusing what `cache` kept of the plans before it, and keeps
/// in it what the next plan can reuse; the plan is the same as [`plan`]'s.
///
/// A vehicle's flight is flown again only if something it depends on changed: the vehicle,
/// its holds, its knots (type, place, plane, layout) and links (length, catenary), or an
/// obstacle (bar or rope laid before) in the grid cells its routes looked at. Otherwise the
/// previous flight is reused as it is. Joins found for a knot geometry are kept across plans
/// too. An edit of one bar thus replans the vehicles that tie knots on it or fly near it.
/// Cost: like [`plan`] for the vehicles flown again, plus O(footprint cells) per vehicle.
pub fn replan(design: &Design, cache: &mut PlanCache) -> Result<Plan, DesignErrors> {
    design.validate()?;
    Ok(schedule::separate(design, |holds| {
        Planner::new(design, holds, Some(&mut *cache)).run()
    }))
}
