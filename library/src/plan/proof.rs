//! The topology proof: the P-data of every flown knot path, read back in its knot plane.

use nalgebra::{Point3, Vector3};
use rustc_hash::FxHashMap;

use crate::check::feasibility::{Code, Violation};
use crate::design::Knot;
use crate::knot::library;
use crate::knot::pdata::PData;
use crate::knot::plane::KnotPlane;
use crate::knot::topology::{TopologyWorkspace, pdata_from_path_in, tilted_views_agree};
use crate::motion::cross::CrossArc;
use crate::motion::trajectory::Trajectory;
use crate::rope::friction;

use super::cache::*;
use super::output::*;
use super::planner::*;

impl Planner<'_> {
    /// Checks that each flown knot path has the knot's P-data; the knots of a reused flight
    /// keep their verdicts, the others' are kept in `flights`.
    pub(super) fn prove_topology(
        &mut self,
        knots: &[KnotPlan],
        links: &[LinkPlan],
        vehicles: &[VehiclePlan],
        flights: &mut FxHashMap<String, Flight>,
    ) {
        let by_id: FxHashMap<&str, &VehiclePlan> =
            vehicles.iter().map(|v| (v.id.as_str(), v)).collect();
        let mut fresh: FxHashMap<&str, Vec<(usize, Violation)>> = FxHashMap::default();
        // What the flown path of each knot geometry gives the checks.
        let mut shapes: FxHashMap<&JoinKey, FlownShape> = FxHashMap::default();
        for (k, plan) in knots.iter().enumerate() {
            let (Some(pdata), Some(plane), Some(vid)) = (&plan.pdata, plan.plane, &plan.vehicle)
            else {
                continue;
            };
            if let Some(Flight {
                reused: true,
                proven: Some(proven),
                ..
            }) = flights.get(vid)
            {
                self.violations.extend(
                    proven
                        .iter()
                        .filter(|(i, _)| *i == k)
                        .map(|(_, v)| v.clone()),
                );
                continue;
            }
            let found = fresh.entry(vid.as_str()).or_default();
            let trajectory = by_id.get(vid.as_str()).map(|v| &v.trajectory);
            let geometry = self.geometries.get(&k);
            let shape = match geometry.and_then(|g| shapes.get(g)) {
                Some(known) => known.clone(),
                None => {
                    let Some(path) = trajectory.and_then(|t| knot_path(t, plan)) else {
                        continue;
                    };
                    let shape = FlownShape::of(&path, &plane, pdata);
                    if let Some(g) = geometry {
                        shapes.insert(g, shape.clone());
                    }
                    shape
                }
            };
            let mut violations = self.knot_checks(k, plan, &shape, links, trajectory);
            violations.extend(shape.problem.map(|m| {
                Violation::new(Code::KnotTopology, format!("knot {}: {m}", plan.id))
                    .with_knot(&plan.id)
            }));
            for violation in violations {
                found.push((k, violation.clone()));
                self.violations.push(violation);
            }
        }
        for (vid, proven) in fresh {
            if let Some(f) = flights.get_mut(vid) {
                f.proven = Some(proven);
            }
        }
    }
}

/// What the checks of a tied knot read from its flown path (standing part, arcs and joins),
/// relative to its knot plane. Knots of one geometry (see [`JoinKey`]) fly the same path
/// relative to their origin, so one reading serves them all.
#[derive(Debug, Clone)]
pub(super) struct FlownShape {
    /// The path's extent along `e_bar` from the knot's origin (m): least and greatest.
    pub(super) along: [f64; 2],
    /// The rope's contact angle on the bar along the path (rad, ≥ 0): the wrap of its
    /// passages, [`friction::contact_angle`].
    pub(super) wrap: f64,
    /// What is wrong with its topology, read as a generic diagram: `None` if nothing.
    pub(super) problem: Option<String>,
}

impl FlownShape {
    /// Reads `path`, which should tie `pdata`, in `plane`. Cost: O(path) plus five topology
    /// readings.
    fn of(path: &[Point3<f64>], plane: &KnotPlane, pdata: &PData) -> FlownShape {
        let along = path
            .iter()
            .map(|p| (p - plane.origin).dot(&plane.e_bar))
            .fold([f64::INFINITY, f64::NEG_INFINITY], |[lo, hi], s| {
                [lo.min(s), hi.max(s)]
            });
        // The plane's own reading first: a path that ties another knot says so, whatever the
        // tilted views read.
        let mut ws = TopologyWorkspace::new();
        let problem = match pdata_from_path_in(path, plane, &mut ws) {
            Ok(p) if &p == pdata => tilted_views_agree(path, plane, pdata, &mut ws)
                .err()
                .map(|e| format!("the flown path's topology is undetermined: {e}")),
            Ok(p) => Some(format!("the flown path ties {p}, not {pdata}")),
            Err(e) => Some(format!("the flown path's topology is undetermined: {e}")),
        };
        FlownShape {
            along,
            wrap: friction::contact_angle(
                &friction::winding_angle(&plane.origin, &plane.e_bar, path),
                friction::PASSAGE_REVERSAL_RAD,
            )
            .last()
            .copied()
            .unwrap_or(0.0),
            problem,
        }
    }
}

/// The P-data of a design knot: the library's, or the design's for `custom`.
pub fn knot_pdata(knot: &Knot) -> Option<PData> {
    if knot.kind == library::CUSTOM {
        knot.pdata
            .as_ref()
            .and_then(|rows| PData::from_rows(rows).ok())
    } else {
        library::find(&knot.kind).and_then(library::KnotType::pdata)
    }
}

/// The cross arcs of a laid-out knot (whole semicircles, `φ` from 0), in flying order (empty if
/// it has no layout).
pub fn knot_arcs(plan: &KnotPlan) -> Vec<CrossArc> {
    let Some(plane) = plan.plane else {
        return Vec::new();
    };
    plan.cross_moves
        .iter()
        .zip(plan.visit_points.windows(2))
        .filter_map(|(mv, w)| {
            let [p0, p1] = w else { return None };
            let side = if mv.over { plane.e_n } else { -plane.e_n };
            CrossArc::between(
                &Point3::from(*p0),
                &Point3::from(*p1),
                &side,
                plan.arc_speed,
            )
        })
        .collect()
}

/// The rope path of a knot for its topology: the standing part from well below `S`, then the
/// flown cross arcs and joins of the knot's window. `None` if the knot was not flown.
/// Cost: O(log n) to find the window plus its samples.
pub fn knot_path(trajectory: &Trajectory, plan: &KnotPlan) -> Option<Vec<Point3<f64>>> {
    let [t0, t1] = plan.window?;
    let mut path = standing_part(plan)?;
    let first = trajectory
        .segments
        .partition_point(|s| s.t_start < t0 - 1e-9);
    let window = trajectory
        .segments
        .iter()
        .skip(first)
        .take_while(|s| s.t_end <= t1 + 1e-9);
    for s in window {
        sample_into(&mut path, s.duration(), |t| s.position_local(t));
    }
    Some(path)
}

/// The standing part of a knot's diagram, the line `u = 0` below the bar (sheared as the
/// diagram is, see [`KnotPlan::skew`]): from `6c` below the bar up to `S` (`c` below it);
/// `None` without a plane.
pub(super) fn standing_part(plan: &KnotPlan) -> Option<Vec<Point3<f64>>> {
    let plane = plan.plane?;
    // c: how far below the bar S is (d plus the bar's radius).
    let c = plan
        .points
        .map_or(plan.clearance_m, |p| -plane.to_local(&Point3::from(p.S)).y);
    Some(vec![
        plan.diagram_point(0.0, -6.0 * c)?,
        plan.diagram_point(0.0, -c)?,
    ])
}

/// Appends evenly timed samples of `pos` over `[0, duration]`, at least [`PROOF_SAMPLES`] + 1
/// and at most [`PROOF_STEP_S`] apart, skipping a first sample where the path already ends.
pub(super) fn sample_into(
    path: &mut Vec<Point3<f64>>,
    duration: f64,
    pos: impl Fn(f64) -> Vector3<f64>,
) {
    // Bounded so that a nonsensical duration cannot exhaust memory.
    let n = ((duration / PROOF_STEP_S).ceil().min(1e5) as usize).max(PROOF_SAMPLES);
    extend_path(
        path,
        (0..=n).map(|i| Point3::from(pos(duration * i as f64 / n as f64))),
    );
}

/// Appends `points` to `path`, skipping each that repeats the point before it (within
/// 1e-12 m): what [`sample_into`] does with its samples, for samples taken beforehand.
pub(super) fn extend_path(
    path: &mut Vec<Point3<f64>>,
    points: impl IntoIterator<Item = Point3<f64>>,
) {
    for p in points {
        if path.last().is_none_or(|q| (q - p).norm() > 1e-12) {
            path.push(p);
        }
    }
}
