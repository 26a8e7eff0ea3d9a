//! The ropes' shapes in the world: each link's predicted rope (its catenary, as the plan's
//! polyline) must hang above the ground, outside every bar it is not tied to, and apart from
//! every other link except where the two meet at a knot.
//!
//! The polyline of a catenary cuts inside the curve by at most `h²/(8a)` for pieces of length
//! `h` (the catenary's curvature is at most `1/a`, at its vertex); the ground test uses the
//! exact lowest point instead.

use std::collections::HashMap;

use nalgebra::Point3;

use crate::check::clearance::KNOT_ZONE;
use crate::check::feasibility::{Code, Violation};
use crate::check::grid::{Capsule, Grid};
use crate::design::Design;
use crate::plan::output::{KnotPlan, LinkPlan};
use crate::rope::catenary;

/// Grid cell of the rope and bar queries (m): about a catenary piece of a few-metre link.
const CELL_M: f64 = 0.5;

/// A link's ends as the check needs them: the bars it is tied to, and the knots' zones
/// (origin, radius), within which two links meeting at the knot touch by design.
struct Ends {
    bars: [Option<usize>; 2],
    zones: [Option<(usize, Point3<f64>, f64)>; 2],
}

/// The violations of the links' shapes: [`Code::LinkBelowGround`] where a link's rope dips
/// below z = 0, [`Code::LinkThroughBar`] where it passes through a bar other than those of its
/// two knots (closer to the bar's axis than the bar's radius plus the rope's), and
/// [`Code::LinkCrossing`] where two links come closer than the rope's diameter outside the
/// zone (`KNOT_ZONE` knot clearances) of a knot they share. Each names the link (or both)
/// and the point, once per link and obstacle at the deepest approach.
///
/// Cost: O(pieces × pieces nearby) with a hash grid of the bars and of the rope pieces.
pub fn check(design: &Design, knots: &[KnotPlan], links: &[LinkPlan]) -> Vec<Violation> {
    let rope_radius = 0.5 * design.rope.diameter_m;
    let bar_index: HashMap<&str, usize> = design
        .bars
        .iter()
        .enumerate()
        .map(|(i, b)| (b.id.as_str(), i))
        .collect();
    let knot_index: HashMap<&str, usize> = knots
        .iter()
        .enumerate()
        .map(|(i, k)| (k.id.as_str(), i))
        .collect();
    let end = |id: &str| {
        let k = *knot_index.get(id)?;
        let plan = knots.get(k)?;
        let bar = bar_index.get(plan.bar.as_str()).copied();
        let radius = bar
            .and_then(|b| design.bars.get(b))
            .map_or(0.0, |b| b.radius_m);
        let zone = plan
            .plane
            .map(|p| (k, p.origin, KNOT_ZONE * (plan.clearance_m + radius)));
        Some((bar, zone))
    };
    let ends: Vec<Ends> = links
        .iter()
        .map(|l| {
            let (a, b) = (end(&l.from), end(&l.to));
            Ends {
                bars: [a.and_then(|e| e.0), b.and_then(|e| e.0)],
                zones: [a.and_then(|e| e.1), b.and_then(|e| e.1)],
            }
        })
        .collect();
    let mut bars = Grid::new(CELL_M);
    for (i, b) in design.bars.iter().enumerate() {
        let c = Capsule {
            a: b.start(),
            b: b.end(),
            radius: b.radius_m,
            owner: i,
        };
        bars.insert(c, rope_radius);
    }
    let mut ropes = Grid::new(CELL_M);
    for (i, l) in links.iter().enumerate() {
        for piece in pieces(l) {
            let c = Capsule {
                a: piece[0],
                b: piece[1],
                radius: 0.0,
                owner: i,
            };
            ropes.insert(c, 2.0 * rope_radius);
        }
    }
    let mut out = Vec::new();
    let mut near = Vec::new();
    for (i, link) in links.iter().enumerate() {
        if let Some(v) = below_ground(link, design.rope.weight_per_m) {
            out.push(v);
        }
        let own = ends.get(i);
        // Deepest approach per bar and per other link: (distance, point).
        let mut through: Vec<(usize, f64, Point3<f64>)> = Vec::new();
        let mut crossing: Vec<(usize, f64, Point3<f64>)> = Vec::new();
        for [p, q] in pieces(link) {
            let (lo, hi) = (p.coords.inf(&q.coords), p.coords.sup(&q.coords));
            bars.in_box(&lo, &hi, &mut near);
            for c in near.iter().filter_map(|&b| bars.item(b)) {
                if own.is_some_and(|e| e.bars.contains(&Some(c.owner))) {
                    continue;
                }
                let (x, _) = c.closest_points(&p, &q);
                let gap = c.segment_distance(&p, &q) - rope_radius;
                if gap < 0.0 {
                    deepest(&mut through, c.owner, gap, x);
                }
            }
            ropes.in_box(&lo, &hi, &mut near);
            for c in near.iter().filter_map(|&r| ropes.item(r)) {
                if c.owner <= i {
                    continue;
                }
                let (x, y) = c.closest_points(&p, &q);
                let gap = (x - y).norm() - 2.0 * rope_radius;
                if gap >= 0.0 {
                    continue;
                }
                let at_knot = |e: &Ends, other: &Ends| {
                    e.zones.iter().flatten().any(|&(k, o, r)| {
                        other.zones.iter().flatten().any(|z| z.0 == k)
                            && (x - o).norm() < r
                            && (y - o).norm() < r
                    })
                };
                if own
                    .zip(ends.get(c.owner))
                    .is_some_and(|(e, other)| at_knot(e, other))
                {
                    continue;
                }
                deepest(&mut crossing, c.owner, gap, nalgebra::center(&x, &y));
            }
        }
        let vehicle = link.vehicle.as_str();
        for (b, gap, x) in through {
            let bar = design.bars.get(b).map_or("", |b| b.id.as_str());
            out.push(
                Violation::new(
                    Code::LinkThroughBar,
                    format!(
                        "link {} passes through bar {bar} at {}: its rope comes {:.3} m inside the bar's surface",
                        link.id,
                        point(&x),
                        -gap
                    ),
                )
                .with_link(&link.id)
                .with_vehicle(vehicle),
            );
        }
        for (other, _, x) in crossing {
            let other = links.get(other).map_or("", |l| l.id.as_str());
            out.push(
                Violation::new(
                    Code::LinkCrossing,
                    format!(
                        "links {} and {other} touch at {}, away from any knot they share: the later rope would lie on the earlier one",
                        link.id,
                        point(&x)
                    ),
                )
                .with_link(&link.id)
                .with_vehicle(vehicle),
            );
        }
    }
    out
}

/// The straight pieces of a link's predicted rope.
fn pieces(link: &LinkPlan) -> impl Iterator<Item = [Point3<f64>; 2]> + '_ {
    let points = link.catenary.as_ref().map_or(&[][..], |c| &c.points[..]);
    points.windows(2).filter_map(|w| match w {
        [a, b] => Some([Point3::from(*a), Point3::from(*b)]),
        _ => None,
    })
}

/// Keeps, per obstacle `owner`, the smallest `gap` and its point.
fn deepest(found: &mut Vec<(usize, f64, Point3<f64>)>, owner: usize, gap: f64, x: Point3<f64>) {
    match found.iter_mut().find(|f| f.0 == owner) {
        Some(f) if gap < f.1 => *f = (owner, gap, x),
        Some(_) => {}
        None => found.push((owner, gap, x)),
    }
}

/// [`Code::LinkBelowGround`] if the lowest point of `link`'s rope is below z = 0: the
/// catenary's vertex where it lies within the span (solved again from the polyline's ends, the
/// knots), else the lowest point of the polyline (an end, or a folded rope's fold).
fn below_ground(link: &LinkPlan, weight_per_m: f64) -> Option<Violation> {
    let points = &link.catenary.as_ref()?.points;
    let mut lowest = points
        .iter()
        .map(|p| Point3::from(*p))
        .min_by(|a, b| a.z.total_cmp(&b.z))?;
    if let (Some(a), Some(b)) = (points.first(), points.last())
        && let Ok(c) = catenary::between(
            &Point3::from(*a),
            &Point3::from(*b),
            link.length,
            weight_per_m,
        )
        && (0.0..=c.catenary.dx).contains(&c.catenary.vertex_x)
    {
        let vertex = c.point_at(c.catenary.vertex_x / c.catenary.dx);
        if vertex.z < lowest.z {
            lowest = vertex;
        }
    }
    (lowest.z < 0.0).then(|| {
        Violation::new(
            Code::LinkBelowGround,
            format!(
                "link {} sags {:.3} m below the ground, to {}: its rope would lie on the ground",
                link.id,
                -lowest.z,
                point(&lowest)
            ),
        )
        .with_link(&link.id)
        .with_vehicle(&link.vehicle)
    })
}

/// A point as `(x, y, z) m` with millimetres.
fn point(p: &Point3<f64>) -> String {
    format!("({:.3}, {:.3}, {:.3}) m", p.x, p.y, p.z)
}
