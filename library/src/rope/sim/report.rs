//! What the settled ropes say: each knot's P-data read off the rope, how far it slipped, and
//! each link's sag and end tensions.

use nalgebra::{Point3, Vector3};

use super::body::Body;
use super::contact::BarShape;
use crate::knot::topology::pdata_from_path;
use crate::plan::KnotPlan;

/// How near the bar's surface a point counts as part of the knot on it, in rope diameters.
const KNOT_TOUCH_DIAMETERS: f64 = 1.0;

/// Where a knot's rope touches its bar: the first and last points (material order) and the
/// mean position along the bar (m from the axis start).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Grip {
    pub(crate) first: usize,
    pub(crate) last: usize,
    pub(crate) along: f64,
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
            },
            Some(g) => Grip { last: i, ..g },
        });
    }
    found.map(|g| Grip {
        along: sum / count,
        ..g
    })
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
