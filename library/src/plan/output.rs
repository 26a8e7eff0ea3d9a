//! What a plan is: the types [`crate::plan::plan`] returns and every output is made from.

use nalgebra::{Point3, Vector3};
use schemars::JsonSchema;
use serde::Serialize;

use crate::check::feasibility::Feasibility;
use crate::check::track::Track;
use crate::knot::pdata::{CrossMove, PData};
use crate::knot::plane::KnotPlane;
use crate::motion::hold::Delay;
use crate::motion::trajectory::Trajectory;

/// The plan of a design: what to fly, what the ropes will look like, and whether it works.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    /// The design's name.
    pub name: String,
    /// Every knot of the design, in design order.
    pub knots: Vec<KnotPlan>,
    /// Every link, rope by rope in laying order.
    pub links: Vec<LinkPlan>,
    /// Every vehicle's timed trajectory.
    pub vehicles: Vec<VehiclePlan>,
    /// The verdicts.
    pub feasibility: Feasibility,
    /// Each vehicle's sampled positions, kept for the separation schedule.
    #[serde(skip)]
    pub(crate) tracks: Vec<Track>,
}

/// A knot's topology, plane, points and visiting order.
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct KnotPlan {
    /// Knot id.
    pub id: String,
    /// Knot type.
    #[serde(rename = "type")]
    pub kind: String,
    /// The bar it is tied on.
    pub bar: String,
    /// The rope that ties it, if any.
    pub rope: Option<String>,
    /// The vehicle that ties it, if any.
    pub vehicle: Option<String>,
    /// P-data (absent for an anchor).
    pub pdata: Option<PData>,
    /// Cross moves in order.
    pub cross_moves: Vec<CrossMove>,
    /// The knot plane (absent when undefined).
    pub plane: Option<KnotPlane>,
    /// How the rope's approach leans along the bar: its tangent's part along `e_bar` over its
    /// part along `e_ad` (0 when the rope arrives square to the bar). The knot's diagram is
    /// sheared by it, `(u, v) ↦ (u + skew·v, v)`, so that the standing part, the line `u = 0`
    /// of the diagram below the bar, lies where the rope arrives.
    pub skew: f64,
    /// The reference points N, SW, SE and S at clearance d from bar and rope (m).
    pub points: Option<KnotPoints>,
    /// Regions visited in order (`"S"`, `"N"`, …): the first is the arrival point.
    pub visits: Vec<&'static str>,
    /// The visited points (m): visit `i + 1` ends cross move `i`.
    pub visit_points: Vec<[f64; 3]>,
    /// Clearance d (m).
    pub clearance_m: f64,
    /// Arc speed (m/s).
    pub arc_speed: f64,
    /// Trajectory parameters [α0 (m), α1 (N), α2 (N)] in use.
    pub alpha: [f64; 3],
    /// When the vehicle starts and ends its cross arcs (s), if it ties the knot.
    pub window: Option<[f64; 2]>,
}

/// The reference points of a knot plane (Fig. 3), in metres.
#[derive(Debug, Clone, Copy, Serialize, JsonSchema)]
#[allow(non_snake_case)]
pub struct KnotPoints {
    /// Above the bar, on the approach line.
    pub N: [f64; 3],
    /// Below the bar, left of the standing part.
    pub SW: [f64; 3],
    /// Below the bar, right of the standing part.
    pub SE: [f64; 3],
    /// The arrival point on the standing part.
    pub S: [f64; 3],
}

/// A link's rope: its ends, its length and its predicted catenary.
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct LinkPlan {
    /// `"<from>-><to>"`.
    pub id: String,
    /// The rope it belongs to.
    pub rope: String,
    /// The vehicle laying it.
    pub vehicle: String,
    /// Start knot id.
    pub from: String,
    /// End knot id.
    pub to: String,
    /// Rope length (m).
    pub length: f64,
    /// Straight distance between the knots (m).
    pub chord: f64,
    /// The predicted shape and tensions (absent when the rope cannot span the chord).
    pub catenary: Option<CatenaryPlan>,
    /// When the link is complete: the end of its knot's last arc (s), if flown.
    pub t_done: Option<f64>,
}

/// A link's catenary (§IV-B, eq. 5-6).
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct CatenaryPlan {
    /// Catenary parameter a = H/w (m); 0 where the ends are vertically aligned and the rope
    /// hangs folded below the lower one (the catenary's limit).
    pub a: f64,
    /// Horizontal tension H (N; 0 for a folded rope).
    pub horizontal_tension: f64,
    /// Tension at the `from` knot (N).
    pub tension_from: f64,
    /// Tension at the `to` knot (N).
    pub tension_to: f64,
    /// Largest vertical drop below the chord (m).
    pub sag: f64,
    /// The shape, from `from` to `to` (m).
    pub points: Vec<[f64; 3]>,
    /// The rope's lowest point (m): the catenary's vertex where it lies within the span, else
    /// the lowest of `points` (an end, or a folded rope's fold). Kept for the ground check,
    /// which would otherwise solve the catenary again; not part of the plan's output.
    #[serde(skip)]
    #[schemars(skip)]
    pub lowest: [f64; 3],
    /// The rope's unit tangents at `from` and at `to`, pointing from `from` towards `to`
    /// (straight down and up for a folded rope). Kept for the knot planes, which would
    /// otherwise solve the catenary again; not part of the plan's output.
    #[serde(skip)]
    #[schemars(skip)]
    pub tangents: [[f64; 3]; 2],
}

/// A vehicle's plan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VehiclePlan {
    /// Vehicle id.
    pub id: String,
    /// Total flight time (s).
    pub duration: f64,
    /// Heading slew-rate limit (rad/s).
    pub yaw_rate_max: f64,
    /// The knots it ties, in order.
    pub knots: Vec<String>,
    /// The holds it makes to keep its separation from other vehicles (see [`crate::plan::schedule`]).
    pub delays: Vec<Delay>,
    /// The timed pieces.
    #[serde(flatten)]
    pub trajectory: Trajectory,
}

impl LinkPlan {
    /// The predicted rope's polyline (m), from `from` to `to`; empty without a catenary.
    pub fn rope(&self) -> &[[f64; 3]] {
        self.catenary.as_ref().map_or(&[], |c| &c.points)
    }
}

impl KnotPlan {
    /// The world point (m) of diagram coordinates `(u, v)` (m, `u` along the bar, `v` along
    /// the approach) in the knot's sheared diagram (see [`KnotPlan::skew`]); `None` without a
    /// plane. Cost: O(1).
    pub fn diagram_point(&self, u: f64, v: f64) -> Option<Point3<f64>> {
        Some(diagram_point(&self.plane?, self.skew, u, v))
    }
}

/// The world point of diagram coordinates `(u, v)` on `plane` sheared by `skew`.
pub(crate) fn diagram_point(plane: &KnotPlane, skew: f64, u: f64, v: f64) -> Point3<f64> {
    plane.to_world(&Vector3::new(u + skew * v, v, 0.0))
}
