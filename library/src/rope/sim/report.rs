//! What the settled ropes say: each knot's P-data read off the rope, how far it slipped, and
//! each link's sag and end tensions.

use nalgebra::{Point3, Vector3};

use super::body::Body;
use super::contact::BarShape;
use crate::knot::topology::pdata_from_path;
use crate::plan::KnotPlan;

/// How near the bar's surface a point counts as part of the knot on it, in rope diameters.
const KNOT_TOUCH_DIAMETERS: f64 = 1.0;

/// Where a knot's rope touches its bar: the first and last points (material order), the
/// mean position along the bar (m from the axis start), and the material coordinate where
/// the rope comes onto the bar (m from the anchor).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Grip {
    pub(crate) first: usize,
    pub(crate) last: usize,
    pub(crate) along: f64,
    /// Interpolated along the segment that comes within the touching distance, so that
    /// rope let through the knot reads continuously, not in whole segments: a lift-off
    /// point that moves by a millimetre can change which point is `first`.
    pub(crate) enters: f64,
}

/// The points of `body` born in `born` (s, half-open) that touch `bar` (within a rope
/// diameter `diameter` of its surface); `None` if none does.
pub(crate) fn grip(body: &Body, bar: &BarShape, born: (f64, f64), diameter: f64) -> Option<Grip> {
    let mut found: Option<Grip> = None;
    let mut sum = 0.0;
    let mut count = 0.0;
    for (i, (x, b)) in body.x.iter().zip(&body.born).enumerate() {
        if *b < born.0 || *b >= born.1 {
            continue;
        }
        let (d, _) = bar.radial(x);
        if d > bar.reach + KNOT_TOUCH_DIAMETERS * diameter {
            continue;
        }
        sum += (x - bar.a).dot(&bar.dir);
        count += 1.0;
        found = Some(match found {
            None => Grip {
                first: i,
                last: i,
                along: 0.0,
                enters: enters(body, bar, i, bar.reach + KNOT_TOUCH_DIAMETERS * diameter),
            },
            Some(g) => Grip { last: i, ..g },
        });
    }
    found.map(|g| Grip {
        along: sum / count,
        ..g
    })
}

/// The material coordinate (m from the anchor) where the rope, coming from point
/// `first − 1`, comes within `touch` (m) of `bar`'s axis before point `first`: linear in the
/// two points' distances. Point `first`'s own coordinate if the point before it is within
/// `touch` too or there is none. Cost: O(first).
fn enters(body: &Body, bar: &BarShape, first: usize, touch: f64) -> f64 {
    let at = body.material(first);
    let Some(before) = first.checked_sub(1) else {
        return at;
    };
    let (Some(a), Some(b), Some(rest)) =
        (body.x.get(before), body.x.get(first), body.rest.get(before))
    else {
        return at;
    };
    let (out, inside) = (bar.radial(a).0 - touch, touch - bar.radial(b).0);
    if out > 0.0 && inside >= 0.0 {
        at - rest * inside / (out + inside)
    } else {
        at
    }
}

/// The point of `body` born in `born` (s, half-open) nearest `bar`'s axis: where the rope of
/// a knot that no longer touches its bar (it came off) is now; `None` if no point was born
/// then.
pub(crate) fn nearest(body: &Body, bar: &BarShape, born: (f64, f64)) -> Option<usize> {
    body.x
        .iter()
        .zip(&body.born)
        .enumerate()
        .filter(|(_, (_, b))| **b >= born.0 && **b < born.1)
        .map(|(i, (x, _))| (i, bar.radial(x).0))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

/// The P-data of the knot at `grip` on `bar`, read in the plan's knot plane: the rope within
/// `c` (m, the distance of the knot's S from the axis) of the axis on either side of the grip,
/// from the standing part to where the rope leaves, as the plan's proof reads its flown path
/// from S to the last visit.
pub(crate) fn read_pdata(
    body: &Body,
    bar: &BarShape,
    grip: &Grip,
    c: f64,
    knot: &KnotPlan,
) -> Option<crate::knot::pdata::PData> {
    let plane = knot.plane?;
    let mut first = grip.first;
    while first > 0 && body.x.get(first - 1).is_some_and(|x| bar.radial(x).0 < c) {
        first -= 1;
    }
    let mut last = grip.last;
    while body.x.get(last + 1).is_some_and(|x| bar.radial(x).0 < c) {
        last += 1;
    }
    let path: Vec<Point3<f64>> = body
        .x
        .get(first..=last)?
        .iter()
        .map(|x| Point3::from(*x))
        .collect();
    pdata_from_path(&path, &plane).ok()
}

/// The sag of the rope between points `from` and `to` of `body`: the largest vertical drop of
/// a point below the chord between them at the same horizontal position (m); for a chord
/// with (nearly) no horizontal span, the drop below its lower end.
pub(crate) fn sag(body: &Body, from: usize, to: usize) -> f64 {
    let (Some(a), Some(b)) = (body.x.get(from), body.x.get(to)) else {
        return 0.0;
    };
    let horizontal = Vector3::new(b.x - a.x, b.y - a.y, 0.0);
    let span = horizontal.norm();
    body.x
        .get(from..=to)
        .unwrap_or_default()
        .iter()
        .map(|p| {
            if span < 1e-6 {
                a.z.min(b.z) - p.z
            } else {
                let s = (Vector3::new(p.x - a.x, p.y - a.y, 0.0).dot(&horizontal) / (span * span))
                    .clamp(0.0, 1.0);
                a.z + s * (b.z - a.z) - p.z
            }
        })
        .fold(0.0, f64::max)
}

/// Tension of segment `j` of `body` after a substep of `dt` (s), in N.
pub(crate) fn tension(body: &Body, j: usize, dt: f64) -> f64 {
    body.lambda
        .get(j)
        .map_or(0.0, |l| (-l).max(0.0) / (dt * dt))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A straight rope coming straight down onto a bar along y at the origin (radius 2 cm,
    /// rope 4 mm), its first point `0.1 − shift` (m) above the bar's top: 2 cm segments.
    fn rope_onto_bar(shift: f64) -> (Body, BarShape) {
        let bar = BarShape::new(
            Vector3::new(0.0, -1.0, 0.0),
            Vector3::new(0.0, 1.0, 0.0),
            0.02,
            0.002,
        );
        let points: Vec<Vector3<f64>> = (0..7)
            .map(|i| Vector3::new(0.0, 0.0, bar.reach + 0.1 - shift - i as f64 * 0.02))
            .collect();
        (Body::new(&points, 0.012, true, 0.02), bar)
    }

    #[test]
    fn rope_comes_onto_a_bar_where_it_crosses_the_touching_distance_not_at_a_point() {
        let born = (f64::NEG_INFINITY, f64::INFINITY);
        let enters = |shift: f64| {
            let (body, bar) = rope_onto_bar(shift);
            grip(&body, &bar, born, 0.004).expect("touches").enters
        };
        // The rope comes within a diameter of the surface 4 mm above it: 0.096 m from the
        // anchor with no shift, and as much less as the rope is moved down.
        assert!((enters(0.0) - 0.096).abs() < 1e-9, "{}", enters(0.0));
        // Moved by less than a segment, the point that first touches changes, yet the entry
        // moves by as much as the rope did, not by a whole segment.
        for shift in [0.005, 0.011, 0.017] {
            let moved = enters(0.0) - enters(shift);
            assert!(
                (moved - shift).abs() < 1e-9,
                "shift {shift}: entry moved {moved}"
            );
        }
    }
}
