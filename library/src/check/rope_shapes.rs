//! The ropes' shapes in the world: each link's predicted rope (its catenary, as the plan's
//! polyline) must hang above the ground, outside every bar it is not tied to, and apart from
//! every other link except where the two meet at a knot.
//!
//! The polyline of a catenary cuts inside the curve by at most `h²/(8a)` for pieces of length
//! `h` (the catenary's curvature is at most `1/a`, at its vertex); the ground test uses the
//! exact lowest point instead.

use std::collections::BTreeMap;

use nalgebra::{Point3, Vector3};
use rustc_hash::FxHashMap;

use crate::check::clearance::KNOT_ZONE;
use crate::check::feasibility::{Code, Violation};
use crate::check::grid::Capsule;
use crate::design::Design;
use crate::plan::output::{KnotPlan, LinkPlan};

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
/// Cost: O(n log n) over the links and bars (sweep and prune on their boxes), plus the pieces
/// within each overlap of two boxes, tested pairwise.
pub fn check(design: &Design, knots: &[KnotPlan], links: &[LinkPlan]) -> Vec<Violation> {
    let rope_radius = 0.5 * design.rope.diameter_m;
    let bar_index: FxHashMap<&str, usize> = design
        .bars
        .iter()
        .enumerate()
        .map(|(i, b)| (b.id.as_str(), i))
        .collect();
    let knot_index: FxHashMap<&str, usize> = knots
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
    let polylines: Vec<&[[f64; 3]]> = links.iter().map(LinkPlan::rope).collect();
    // Every link and bar as a box grown by its radius: two can come within their radii of
    // each other only where their boxes overlap.
    let mut boxes: Vec<Boxed> = Vec::with_capacity(links.len() + design.bars.len());
    for (i, points) in polylines.iter().enumerate() {
        if let Some((lo, hi)) = bounds(points.iter().map(|&p| Point3::from(p)), rope_radius) {
            boxes.push(Boxed {
                lo,
                hi,
                item: Item::Link(i),
            });
        }
    }
    for (i, b) in design.bars.iter().enumerate() {
        if let Some((lo, hi)) = bounds([b.start(), b.end()].into_iter(), b.radius_m) {
            boxes.push(Boxed {
                lo,
                hi,
                item: Item::Bar(i),
            });
        }
    }
    // Deepest approach per (link, bar) and per (earlier link, later link): (gap, point).
    let mut through: BTreeMap<(usize, usize), (f64, Point3<f64>)> = BTreeMap::new();
    let mut crossing: BTreeMap<(usize, usize), (f64, Point3<f64>)> = BTreeMap::new();
    for (a, b) in overlapping(&mut boxes) {
        let (lo, hi) = (a.lo.sup(&b.lo), a.hi.inf(&b.hi));
        match (a.item, b.item) {
            (Item::Link(i), Item::Link(j)) => {
                let (i, j) = (i.min(j), i.max(j));
                let near_i = within(polylines.get(i), &lo, &hi, rope_radius);
                let near_j: Vec<_> = within(polylines.get(j), &lo, &hi, rope_radius).collect();
                for [p, q] in near_i {
                    for &[r, t] in &near_j {
                        let c = Capsule {
                            a: r,
                            b: t,
                            radius: 0.0,
                            owner: j,
                        };
                        let (x, y) = c.closest_points(&p, &q);
                        let gap = (x - y).norm() - 2.0 * rope_radius;
                        let shared = |e: &Ends, other: &Ends| {
                            e.zones.iter().flatten().any(|&(k, o, r)| {
                                other.zones.iter().flatten().any(|z| z.0 == k)
                                    && (x - o).norm() < r
                                    && (y - o).norm() < r
                            })
                        };
                        let at_knot = ends
                            .get(i)
                            .zip(ends.get(j))
                            .is_some_and(|(e, other)| shared(e, other));
                        if gap < 0.0 && !at_knot {
                            deepest(&mut crossing, (i, j), gap, nalgebra::center(&x, &y));
                        }
                    }
                }
            }
            (Item::Link(i), Item::Bar(k)) | (Item::Bar(k), Item::Link(i)) => {
                let Some(bar) = design.bars.get(k) else {
                    continue;
                };
                if ends.get(i).is_some_and(|e| e.bars.contains(&Some(k))) {
                    continue;
                }
                let c = Capsule {
                    a: bar.start(),
                    b: bar.end(),
                    radius: bar.radius_m,
                    owner: k,
                };
                for [p, q] in within(polylines.get(i), &lo, &hi, rope_radius) {
                    let (x, _) = c.closest_points(&p, &q);
                    let gap = c.segment_distance(&p, &q) - rope_radius;
                    if gap < 0.0 {
                        deepest(&mut through, (i, k), gap, x);
                    }
                }
            }
            (Item::Bar(_), Item::Bar(_)) => {}
        }
    }
    let mut out = Vec::new();
    for (i, link) in links.iter().enumerate() {
        if let Some(v) = below_ground(link) {
            out.push(v);
        }
        let through = through
            .range((i, 0)..(i + 1, 0))
            .map(|(&(_, b), &(gap, x))| (b, gap, x));
        let crossing = crossing
            .range((i, 0)..(i + 1, 0))
            .map(|(&(_, j), &(gap, x))| (j, gap, x));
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

/// Keeps, per pair, the smallest `gap` and its point.
fn deepest(
    found: &mut BTreeMap<(usize, usize), (f64, Point3<f64>)>,
    pair: (usize, usize),
    gap: f64,
    x: Point3<f64>,
) {
    let e = found.entry(pair).or_insert((gap, x));
    if gap < e.0 {
        *e = (gap, x);
    }
}

/// What a box holds: a link or a bar, by index.
#[derive(Debug, Clone, Copy)]
enum Item {
    Link(usize),
    Bar(usize),
}

/// An item's box `[lo, hi]` (m), grown by its radius.
#[derive(Debug, Clone, Copy)]
struct Boxed {
    lo: Vector3<f64>,
    hi: Vector3<f64>,
    item: Item,
}

/// The box of `points` grown by `grow` (m); `None` without points.
fn bounds(
    points: impl Iterator<Item = Point3<f64>>,
    grow: f64,
) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let mut points = points.peekable();
    let first = points.peek()?.coords;
    let (lo, hi) = points.fold((first, first), |(lo, hi), p| {
        (lo.inf(&p.coords), hi.sup(&p.coords))
    });
    Some((lo.add_scalar(-grow), hi.add_scalar(grow)))
}

/// The pairs of `boxes` that overlap, by sweep and prune along the axis their boxes spread
/// most on (the boxes are sorted along it). Cost: O(n log n + pairs overlapping on that axis).
fn overlapping(boxes: &mut [Boxed]) -> Vec<(Boxed, Boxed)> {
    let spread = |k: usize| {
        let (lo, hi) = boxes
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), b| {
                (lo.min(b.lo[k]), hi.max(b.hi[k]))
            });
        hi - lo
    };
    let axis = (0..3)
        .max_by(|&a, &b| spread(a).total_cmp(&spread(b)))
        .unwrap_or(0);
    boxes.sort_by(|a, b| a.lo[axis].total_cmp(&b.lo[axis]));
    let mut out = Vec::new();
    for (n, a) in boxes.iter().enumerate() {
        for b in boxes.iter().skip(n + 1) {
            if b.lo[axis] > a.hi[axis] {
                break;
            }
            if (0..3).all(|k| a.lo[k] <= b.hi[k] && b.lo[k] <= a.hi[k]) {
                out.push((*a, *b));
            }
        }
    }
    out
}

/// The straight pieces of `polyline` whose boxes, grown by `grow`, meet the box `[lo, hi]`.
fn within<'a>(
    polyline: Option<&'a &[[f64; 3]]>,
    lo: &'a Vector3<f64>,
    hi: &'a Vector3<f64>,
    grow: f64,
) -> impl Iterator<Item = [Point3<f64>; 2]> + 'a {
    let pieces = polyline.into_iter().flat_map(|points| points.windows(2));
    let pieces = pieces.filter_map(|w| match w {
        [a, b] => Some([Point3::from(*a), Point3::from(*b)]),
        _ => None,
    });
    pieces.filter(move |[p, q]| {
        let (plo, phi) = (p.coords.inf(&q.coords), p.coords.sup(&q.coords));
        (0..3).all(|k| plo[k] - grow <= hi[k] && lo[k] <= phi[k] + grow)
    })
}

/// [`Code::LinkBelowGround`] if the lowest point of `link`'s rope
/// ([`crate::plan::CatenaryPlan::lowest`]:
/// the catenary's vertex where it lies within the span, else the lowest point of the
/// polyline) is below z = 0.
fn below_ground(link: &LinkPlan) -> Option<Violation> {
    let lowest = Point3::from(link.catenary.as_ref()?.lowest);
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
