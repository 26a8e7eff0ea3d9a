//! The topology proof: the P-data of every flown knot path, read back in its knot plane.

use std::collections::HashMap;

use nalgebra::{Point3, Vector3};

use crate::check::feasibility::{Code, Violation};
use crate::design::Knot;
use crate::knot::library;
use crate::knot::pdata::PData;
use crate::knot::topology::pdata_from_path;
use crate::motion::cross::CrossArc;
use crate::motion::trajectory::Trajectory;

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
        flights: &mut HashMap<String, Flight>,
    ) {
        let by_id: HashMap<&str, &VehiclePlan> =
            vehicles.iter().map(|v| (v.id.as_str(), v)).collect();
        let mut fresh: HashMap<&str, Vec<(usize, Violation)>> = HashMap::new();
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
            let Some(path) = by_id
                .get(vid.as_str())
                .and_then(|v| knot_path(&v.trajectory, plan))
            else {
                continue;
            };
            let mut violations = self.knot_checks(k, plan, &path, links);
            let message = match pdata_from_path(&path, &plane) {
                Ok(p) if &p == pdata => None,
                Ok(p) => Some(format!(
                    "knot {}: the flown path ties {p}, not {pdata}",
                    plan.id
                )),
                Err(e) => Some(format!(
                    "knot {}: the flown path's topology is undetermined: {e}",
                    plan.id
                )),
            };
            violations
                .extend(message.map(|m| Violation::new(Code::KnotTopology, m).with_knot(&plan.id)));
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

/// Appends [`PROOF_SAMPLES`] + 1 samples of `pos` over `[0, duration]`, skipping a first
/// sample where the path already ends.
pub(super) fn sample_into(
    path: &mut Vec<Point3<f64>>,
    duration: f64,
    pos: impl Fn(f64) -> Vector3<f64>,
) {
    for i in 0..=PROOF_SAMPLES {
        let p = Point3::from(pos(duration * i as f64 / PROOF_SAMPLES as f64));
        if path.last().is_none_or(|q| (q - p).norm() > 1e-12) {
            path.push(p);
        }
    }
}
