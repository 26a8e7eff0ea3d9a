//! What [`crate::plan::replan`] keeps from one plan of a design for the next: vehicle
//! flights with what they depended on, knot layouts and joins, the obstacle grids.

use nalgebra::Vector3;
use rustc_hash::FxHashMap;

use crate::check::clearance::{Approaches, KeptObstacles, Looked};
use crate::check::feasibility::Violation;
use crate::check::track::Track;
use crate::knot::plane::KnotPlane;
use crate::knot::policy::{Layout, RealizeError};

use super::output::*;

/// What [`crate::plan::replan`] keeps from one plan of a design for the next.
#[derive(Debug, Default)]
pub struct PlanCache {
    pub(super) joins: FxHashMap<JoinKey, Joins>,
    pub(super) layouts: Layouts,
    pub(super) flights: FxHashMap<String, Flight>,
    /// The bars and the links' ropes as the last plan's obstacles indexed them.
    pub(super) obstacles: Option<KeptObstacles>,
    /// The last plan's link shapes, by link index.
    pub(super) shapes: Vec<super::planner::KeptShape>,
    pub(super) flown: usize,
    pub(super) reused: usize,
}

impl PlanCache {
    /// How many vehicle flights the last plan flew and how many it reused.
    pub fn last_counts(&self) -> (usize, usize) {
        (self.flown, self.reused)
    }
}

/// Knot layouts by P-data rows (see [`policy::realize`]).
pub(super) type Layouts = FxHashMap<[Vec<i64>; 3], Result<Layout, RealizeError>>;

/// Join geometries (and knot layouts) kept at most; beyond, the cache starts again.
pub(super) const JOINS_KEPT: usize = 4096;

/// A vehicle's flight and what it depended on.
#[derive(Debug)]
pub(super) struct Flight {
    /// Everything the flight read, but the obstacles (postcard bytes).
    pub(super) signature: Vec<u8>,
    /// The grid cells its routes looked at, and what was there.
    pub(super) looked: Looked,
    pub(super) plan: VehiclePlan,
    /// The violations found while flying it.
    pub(super) violations: Vec<Violation>,
    /// The links it completed, with when (s).
    pub(super) done: Vec<(usize, f64)>,
    /// The knots it tied, with their windows (s).
    pub(super) windows: Vec<(usize, [f64; 2])>,
    /// Whether the last plan reused it.
    pub(super) reused: bool,
    /// The topology violations of its knots, by knot index, once proven.
    pub(super) proven: Option<Vec<(usize, Violation)>>,
    /// Its sampled track, once sampled.
    pub(super) track: Option<Track>,
    /// Its clearance checks, once checked.
    pub(super) checked: Option<Checked>,
}

/// A vehicle's clearance checks (its closest approaches) and what they depended on besides
/// its track: the obstacles they looked at, the clearances and knot zones they used.
#[derive(Debug)]
pub(super) struct Checked {
    /// The grid cells the checks looked at, and what was there.
    pub(super) looked: Looked,
    /// The links whose rope the checks measured.
    pub(super) ropes: Vec<usize>,
    pub(super) depends: Vec<u64>,
    pub(super) found: Approaches,
}

/// The joins chosen for a knot: `(end trim, next trim, duration)` of each, and whether its
/// arcs and joins were flown within the vehicle's limits.
#[derive(Debug, Clone)]
pub(super) struct Joins {
    pub(super) choices: Vec<(f64, f64, f64)>,
    pub(super) arcs_ok: bool,
}

/// What determines a knot's joins: its visited points relative to the knot and the sides of
/// its arcs, the orientation of its plane (gravity matters), its arc speed and rope forces, and
/// the vehicle's limits, each rounded to 1e-9.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub(super) struct JoinKey(pub(super) Vec<i64>);

impl JoinKey {
    pub(super) fn of(
        plan: &KnotPlan,
        plane: &KnotPlane,
        limits: &crate::motion::flight::Limits,
    ) -> JoinKey {
        let origin = plane.origin.coords;
        let mut v: Vec<f64> = plan
            .visit_points
            .iter()
            .flat_map(|p| (Vector3::from(*p) - origin).data.0[0])
            .collect();
        v.extend(plan.cross_moves.iter().map(|m| f64::from(u8::from(m.over))));
        v.extend(
            [plane.e_bar, plane.e_ad, plane.e_n]
                .iter()
                .flat_map(|e| e.data.0[0]),
        );
        v.extend([plan.arc_speed, plan.alpha[1], plan.alpha[2]]);
        v.extend([
            limits.mass,
            limits.thrust_min_n,
            limits.thrust_max_n,
            limits.body_rate,
            limits.speed,
        ]);
        JoinKey(v.into_iter().map(|x| (x * 1e9).round() as i64).collect())
    }
}

/// Trims (rad) tried for the end of an arc and the start of the next, in order, when looking
/// for a clean join between them: about even ones, which round the corner at the visited point.
pub(super) const EVEN_TRIMS: [(f64, f64); 10] = [
    (0.3, 0.3),
    (0.5, 0.5),
    (0.2, 0.2),
    (0.7, 0.7),
    (0.3, 0.6),
    (0.6, 0.3),
    (0.1, 0.1),
    (0.9, 0.9),
    (0.15, 0.6),
    (0.6, 0.15),
];

/// Uneven trims, tried first at a hairpin and after [`EVEN_TRIMS`] elsewhere. Where two arcs
/// meet at a sharp hairpin in the knot plane (the rope dips through the plane and comes back
/// beside itself), only a join that leaves one arc near the visited point and meets the other
/// well along it turns wide enough in the plane to read alike in every tilted view (see
/// [`crate::knot::topology::pdata_generic_in`]) and still keeps d from the bar; the long trims
/// of the next arc also let a join that touches the plane and goes back (two arcs on one side)
/// turn without curling.
pub(super) const UNEVEN_TRIMS: [(f64, f64); 24] = [
    (0.6, 1.2),
    (1.2, 0.6),
    (0.4, 0.8),
    (0.8, 0.4),
    (0.3, 0.9),
    (0.9, 0.3),
    (0.3, 0.8),
    (0.8, 0.3),
    (0.3, 1.1),
    (1.1, 0.3),
    (0.2, 1.0),
    (1.0, 0.2),
    (0.2, 1.1),
    (1.1, 0.2),
    (0.5, 1.1),
    (1.1, 0.5),
    (0.4, 1.2),
    (1.2, 0.4),
    (0.4, 1.5),
    (1.5, 0.4),
    (0.3, 1.5),
    (1.5, 0.3),
    (0.2, 1.4),
    (1.4, 0.2),
];
