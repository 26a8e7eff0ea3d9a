//! Contact shapes: the bars as the rope meets them ([`BarShape`]), and the rope's contacts
//! with itself and with other ropes ([`Pairs`], [`RopeContact`]: segments closer than the
//! rope's diameter, found by sweep and prune, each kept on the side it was on when the
//! substep began). Both are solved inside the chain's system ([`super::chain`]); rope on rope
//! has no friction yet.

use nalgebra::Vector3;

use super::body::Body;
use crate::check::grid::closest_params;

/// A bar as the rope meets it: its axis and the distance from it the rope's centre line keeps.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BarShape {
    pub(crate) a: Vector3<f64>,
    /// Unit axis direction.
    pub(crate) dir: Vector3<f64>,
    /// Axis length (m).
    pub(crate) len: f64,
    /// Bar radius plus the rope's (m).
    pub(crate) reach: f64,
    lo: Vector3<f64>,
    hi: Vector3<f64>,
}

impl BarShape {
    /// The bar from `a` to `b` (m) of radius `radius` met by a rope of radius `rope_radius`.
    pub(crate) fn new(a: Vector3<f64>, b: Vector3<f64>, radius: f64, rope_radius: f64) -> BarShape {
        let reach = radius + rope_radius;
        let len = (b - a).norm();
        let dir = (b - a).try_normalize(0.0).unwrap_or_else(Vector3::zeros);
        let grow = Vector3::repeat(reach);
        BarShape {
            a,
            dir,
            len,
            reach,
            lo: a.inf(&b) - grow,
            hi: a.sup(&b) + grow,
        }
    }

    /// Distance of `p` from the axis (m) and the unit normal from the axis to `p`.
    pub(crate) fn radial(&self, p: &Vector3<f64>) -> (f64, Vector3<f64>) {
        let s = (p - self.a).dot(&self.dir).clamp(0.0, self.len);
        let r = p - (self.a + self.dir * s);
        let d = r.norm();
        (d, if d > 0.0 { r / d } else { Vector3::zeros() })
    }

    /// The unit normal from the axis to `p`; `None` for a point on the axis.
    pub(crate) fn normal_at(&self, p: &Vector3<f64>) -> Option<Vector3<f64>> {
        let (d, normal) = self.radial(p);
        (d > 0.0).then_some(normal)
    }

    /// Whether `p` is inside the bar's box grown by its reach (a cheap rejection).
    pub(crate) fn near(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|i| p[i] >= self.lo[i] && p[i] <= self.hi[i])
    }
}

/// The bar `x` (m) is deepest in, or within `margin` (m) of the surface of, with the unit
/// normal from its axis to `x`; `None` if it is near none. Cost: O(bars), a box test for most.
pub(crate) fn deepest_bar(
    bars: &[BarShape],
    x: &Vector3<f64>,
    margin: f64,
) -> Option<(usize, Vector3<f64>)> {
    let mut best: Option<(f64, usize, Vector3<f64>)> = None;
    for (b, bar) in bars.iter().enumerate() {
        if !bar.near(x) {
            continue;
        }
        let (d, normal) = bar.radial(x);
        let depth = bar.reach - d;
        if depth > -margin && d > 0.0 && best.is_none_or(|(bd, _, _)| depth > bd) {
            best = Some((depth, b, normal));
        }
    }
    best.map(|(_, b, normal)| (b, normal))
}

/// Friction coefficients of a contact (dimensionless).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Friction {
    pub(crate) stat: f64,
    pub(crate) dynamic: f64,
}

/// A segment of a rope: body index and segment index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct SegRef {
    body: u32,
    seg: u32,
}

/// The pairs of rope segments that may touch during a substep, found by sweep and prune.
#[derive(Debug, Default, Clone)]
pub(crate) struct Pairs {
    /// Segments by where their intervals along the sweep axis start.
    order: Vec<(f64, f64, SegRef)>,
    boxes: Vec<[Vector3<f64>; 2]>,
    pairs: Vec<[SegRef; 2]>,
}

impl Pairs {
    /// Finds the segment pairs of `bodies` whose boxes, grown by `reach` (m), overlap; skips
    /// pairs on one rope less than `2 reach` of rope apart (they are neighbours, not a
    /// crossing). Sweeps along `axis` (0, 1, 2 for x, y, z), best the one the ropes spread
    /// furthest along ([`spread_axis`] of their [`boxes_of`]): a link hanging across the sweep axis has all its
    /// segments' intervals overlapping, every pair of them a candidate. Cost:
    /// O(n log n + candidates).
    pub(crate) fn find(&mut self, bodies: &[Body], axis: usize, reach: f64) {
        self.sweep(
            (|b| bodies.get(b as usize), 0..bodies.len() as u32),
            axis,
            reach,
        );
    }

    /// [`Pairs::find`] for body `b` alone: the pairs of its segments with one another, the
    /// ones `find` finds for it among all bodies along the same `axis`, in the same order
    /// (the sweep's order restricted to one body is the order of its own sweep). Cost: as
    /// `find` over its segments.
    pub(crate) fn find_alone(&mut self, (body, b): (&Body, u32), axis: usize, reach: f64) {
        self.sweep((|i| (i == b).then_some(body), b..b + 1), axis, reach);
    }

    fn sweep<'b>(
        &mut self,
        (bodies, indices): (impl Fn(u32) -> Option<&'b Body>, std::ops::Range<u32>),
        axis: usize,
        reach: f64,
    ) {
        self.order.clear();
        for b in indices {
            let Some(body) = bodies(b) else { continue };
            for (i, w) in body.x.windows(2).enumerate() {
                let (Some(p), Some(q)) = (w.first(), w.get(1)) else {
                    continue;
                };
                self.order.push((
                    p[axis].min(q[axis]) - reach,
                    p[axis].max(q[axis]) + reach,
                    SegRef {
                        body: b,
                        seg: i as u32,
                    },
                ));
            }
        }
        self.order.sort_by(|a, b| a.0.total_cmp(&b.0));
        self.pairs.clear();
        self.boxes.clear();
        for &(_, _, r) in &self.order {
            let Some(s) = seg_state(&bodies, r) else {
                // Not there (never, for the segments just listed): a box that meets none.
                let (lo, hi) = (
                    Vector3::repeat(f64::INFINITY),
                    -Vector3::repeat(f64::INFINITY),
                );
                self.boxes.push([lo, hi]);
                continue;
            };
            let [p, q] = s.x;
            let grow = Vector3::repeat(reach);
            self.boxes.push([p.inf(&q) - grow, p.sup(&q) + grow]);
        }
        for i in 0..self.order.len() {
            let (_, hi, a) = self.order[i];
            let [alo, ahi] = self.boxes[i];
            for j in i + 1..self.order.len() {
                let (lo, _, b) = self.order[j];
                if lo > hi {
                    break;
                }
                let [blo, bhi] = self.boxes[j];
                if (0..3).all(|k| alo[k] <= bhi[k] && blo[k] <= ahi[k])
                    && !(a.body == b.body
                        && bodies(a.body).is_some_and(|body| near_along(body, a.seg, b.seg, reach)))
                {
                    self.pairs.push([a, b]);
                }
            }
        }
    }

    /// Whether any pair found joins two different ropes: if none does, each rope's solve reads
    /// only itself. Cost: O(pairs).
    pub(crate) fn join_bodies(&self) -> bool {
        self.pairs.iter().any(|[p, q]| p.body != q.body)
    }

    /// The rope-on-rope contacts of body `b` closer than `diameter` (m), the bodies looked up
    /// by index through `bodies` (one that is not there has no contacts): in `out`, where a
    /// segment of it is touched by another rope, that rope held where it is (a rope touched
    /// by one solved before it in the pass, a lower index, takes up all the overlap, by one
    /// solved after it half), each segment keeping its [`MAX_ROPE_CONTACTS`] deepest, sorted
    /// by segment; in `own`, where it touches itself, one contact moving both segments, its
    /// [`MAX_SELF_CONTACTS`] deepest, counting those of `kept` (pairs of its segments,
    /// sorted, that pushed in the substep's earlier passes, with what they pushed) however
    /// far apart they are now: a contact
    /// that has pushed stays in the substep's system while its multipliers' sum pushes (a
    /// contact met exactly would be listed or not by rounding, and the solve would rattle
    /// between the two). Cost: O(pairs · log kept).
    pub(crate) fn contacts_of<'b>(
        &self,
        bodies: impl Fn(u32) -> Option<&'b Body>,
        (b, kept): (usize, &[([usize; 2], f64)]),
        diameter: f64,
        (out, own): (&mut Vec<RopeContact>, &mut Vec<SelfContact>),
    ) {
        out.clear();
        own.clear();
        for &[p, q] in &self.pairs {
            let one_rope = p.body == q.body;
            for (mine, other) in [(p, q), (q, p)] {
                if mine.body as usize != b || (one_rope && mine != p) {
                    continue;
                }
                let (Some(sa), Some(sb)) = (seg_state(&bodies, mine), seg_state(&bodies, other))
                else {
                    continue;
                };
                let (s, t) = closest_params(&sa.x[0], &sa.x[1], &sb.x[0], &sb.x[1]);
                let pa = sa.x[0].lerp(&sa.x[1], s);
                let pb = sb.x[0].lerp(&sb.x[1], t);
                let d = pa - pb;
                let dist = d.norm();
                // The side each was on at the substep's start: a crossing that the substep's
                // motion carried through (the separation reversed) is pushed back to it, so
                // rope never passes through rope, however fast it moves.
                let before = sa.prev[0].lerp(&sa.prev[1], s) - sb.prev[0].lerp(&sb.prev[1], t);
                let through = d.dot(&before) < 0.0 && dist < PASS_THROUGH_DIAMETERS * diameter;
                let held = || {
                    one_rope
                        && kept
                            .binary_search_by_key(&[mine.seg as usize, other.seg as usize], |k| k.0)
                            .is_ok()
                };
                let normal = match before.try_normalize(0.0) {
                    Some(side) if through => side,
                    _ if dist == 0.0 || (dist >= diameter && !held()) => continue,
                    _ => d / dist,
                };
                let sep = d.dot(&normal);
                if one_rope {
                    own.push(SelfContact {
                        segs: [mine.seg as usize, other.seg as usize],
                        at: [s, t],
                        normal,
                        overlap: diameter - sep,
                    });
                    continue;
                }
                // Each side of a crossing takes half the overlap; another rope solved before
                // this one in the pass has taken its half already, so this one takes up what
                // is left (with half, each pass closed only half of it).
                out.push(RopeContact {
                    seg: mine.seg as usize,
                    s,
                    other: pb,
                    normal,
                    reach: if (other.body as usize) < b {
                        pb.dot(&normal) + diameter
                    } else {
                        pb.dot(&normal) + (sep + diameter) / 2.0
                    },
                });
            }
        }
        // Deepest first within a segment (a deeper contact reaches further past its point).
        out.sort_by(|x, y| {
            x.seg.cmp(&y.seg).then(
                (x.reach - x.normal.dot(&x.other)).total_cmp(&(y.reach - y.normal.dot(&y.other))),
            )
        });
        let mut run = (usize::MAX, 0);
        out.retain(|c| {
            run = if c.seg == run.0 {
                (c.seg, run.1 + 1)
            } else {
                (c.seg, 1)
            };
            run.1 <= MAX_ROPE_CONTACTS
        });
        if own.len() > MAX_SELF_CONTACTS {
            own.sort_by(|x, y| y.overlap.total_cmp(&x.overlap));
            own.truncate(MAX_SELF_CONTACTS);
        }
    }
}

/// How near (in rope diameters) two segments whose separation reversed during a substep must
/// be for it to count as a pass through: more than a substep's motion at the fastest
/// ([`super::world::MAX_SPEED`] 10 m/s over 1 ms is 2.5 diameters of a 4 mm rope).
const PASS_THROUGH_DIAMETERS: f64 = 4.0;

/// Most rope-on-rope contacts one segment takes in a solve (each widens the chain's band).
pub(crate) const MAX_ROPE_CONTACTS: usize = 3;

/// A segment touched by another piece of rope: at parameter `s` along segment `seg`, pushed
/// along `normal` until its point there is `reach` (m) along `normal` (half the overlap).
#[derive(Debug, Clone, Copy)]
pub(crate) struct RopeContact {
    pub(crate) seg: usize,
    pub(crate) s: f64,
    /// The other segment's closest point (m), held for the solve.
    pub(crate) other: Vector3<f64>,
    /// Unit direction from the other segment to this one.
    pub(crate) normal: Vector3<f64>,
    /// Where along `normal` the touched point must reach: its projection plus half the
    /// overlap.
    pub(crate) reach: f64,
}

/// Most contacts of a rope with itself in one solve: each costs two half solves of the
/// chain's band and a row of its Schur complement (a knot's crossings on themselves are a
/// few tens).
pub(crate) const MAX_SELF_CONTACTS: usize = 48;

/// A rope touching itself: segment `segs[0]` at parameter `at[0]` and segment `segs[1]` at
/// `at[1]`, far apart along the rope, closer than its diameter. One row of the chain's
/// system moves both segments, each by its own mobility, until the two points are a diameter
/// apart along `normal`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SelfContact {
    pub(crate) segs: [usize; 2],
    pub(crate) at: [f64; 2],
    /// Unit direction from the second segment to the first, held for the solve.
    pub(crate) normal: Vector3<f64>,
    /// By how much they are closer than a diameter along `normal` (m) when found: the
    /// deepest are kept.
    pub(crate) overlap: f64,
}

/// The box `[lo, hi]` (m) of one body's points; `None` for a body without points.
pub(crate) type PointsBox = Option<[Vector3<f64>; 2]>;

/// The box of each of `bodies`' points, in body order, into `out` (its buffer reused).
/// Cost: O(points).
pub(crate) fn boxes_of(bodies: &[Body], out: &mut Vec<PointsBox>) {
    out.clear();
    out.extend(bodies.iter().map(box_of));
}

/// The box of `body`'s points (`None` without a point). Cost: O(points).
pub(crate) fn box_of(body: &Body) -> PointsBox {
    let (first, rest) = body.x.split_first()?;
    let (lo, hi) = rest
        .iter()
        .fold((*first, *first), |(lo, hi), p| (lo.inf(p), hi.sup(p)));
    Some([lo, hi])
}

/// The axis (0, 1, 2 for x, y, z) along which the points in `boxes` ([`boxes_of`]) spread
/// furthest: their union's longest side (0 without a point). Cost: O(boxes).
pub(crate) fn spread_axis(boxes: &[PointsBox]) -> usize {
    let union = boxes
        .iter()
        .flatten()
        .copied()
        .reduce(|[alo, ahi], [blo, bhi]| [alo.inf(&blo), ahi.sup(&bhi)]);
    union.map_or(0, |[lo, hi]| (hi - lo).imax())
}

/// Whether the bodies' point boxes ([`boxes_of`]), grown by `reach` (m), are apart: no
/// segment of one can then be found near another's by [`Pairs::find`]. Cost: O(boxes²).
pub(crate) fn boxes_apart(boxes: &[PointsBox], reach: f64) -> bool {
    let grow = Vector3::repeat(reach);
    let grown = || {
        boxes
            .iter()
            .flatten()
            .map(|[lo, hi]| [lo - grow, hi + grow])
    };
    grown().enumerate().all(|(i, [alo, ahi])| {
        grown()
            .skip(i + 1)
            .all(|[blo, bhi]| (0..3).any(|k| alo[k] > bhi[k] || blo[k] > ahi[k]))
    })
}

/// Whether segments `i` and `j` of `body` are less than `2 reach` of rope apart.
fn near_along(body: &Body, i: u32, j: u32, reach: f64) -> bool {
    let (lo, hi) = (i.min(j) as usize, i.max(j) as usize);
    let mut gap = 0.0;
    for rest in body.rest.iter().take(hi).skip(lo + 1) {
        gap += rest;
        if gap >= 2.0 * reach {
            return false;
        }
    }
    true
}

/// Positions of one segment's two points.
struct SegState {
    x: [Vector3<f64>; 2],
    /// Where they were at the substep's start.
    prev: [Vector3<f64>; 2],
}

fn seg_state<'b>(bodies: impl Fn(u32) -> Option<&'b Body>, r: SegRef) -> Option<SegState> {
    let body = bodies(r.body)?;
    let i = r.seg as usize;
    Some(SegState {
        x: [*body.x.get(i)?, *body.x.get(i + 1)?],
        prev: [*body.prev.get(i)?, *body.prev.get(i + 1)?],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rope::sim::world::GRAVITY;

    fn rope(points: &[[f64; 3]]) -> Body {
        let points: Vec<Vector3<f64>> = points.iter().map(|p| Vector3::from(*p)).collect();
        Body::new(&points, 0.012 / GRAVITY, false, 0.02)
    }

    /// The boxes of `bodies`' points.
    fn boxes(bodies: &[Body]) -> Vec<PointsBox> {
        let mut out = Vec::new();
        boxes_of(bodies, &mut out);
        out
    }

    /// The pairs found, as sorted (body, segment) pairs, each pair's lower segment first.
    fn found(bodies: &[Body]) -> Vec<[(u32, u32); 2]> {
        let mut pairs = Pairs::default();
        pairs.find(bodies, spread_axis(&boxes(bodies)), 0.006);
        let mut out: Vec<[(u32, u32); 2]> = pairs
            .pairs
            .iter()
            .map(|[a, b]| {
                let (a, b) = ((a.body, a.seg), (b.body, b.seg));
                [a.min(b), a.max(b)]
            })
            .collect();
        out.sort();
        out
    }

    #[test]
    fn the_same_pairs_are_found_whatever_axis_the_ropes_lie_along() {
        // A rope along y, looped back over itself, and a second one crossing it along z: the
        // sweep runs along y, then (turned) along x and along z, and finds the same pairs.
        let loop_back: Vec<[f64; 3]> = (0..=20)
            .map(|k| {
                let s = k as f64 * 0.02;
                let (y, z) = if s < 0.2 { (s, 0.0) } else { (0.4 - s, 0.003) };
                [0.001 * k as f64, y, z]
            })
            .collect();
        let across: Vec<[f64; 3]> = (0..=10)
            .map(|k| [0.0, 0.1, -0.1 + 0.02 * k as f64])
            .collect();
        let turns: [fn([f64; 3]) -> [f64; 3]; 3] =
            [|p| p, |[x, y, z]| [y, -x, z], |[x, y, z]| [x, -z, y]];
        let want = found(&[rope(&loop_back), rope(&across)]);
        assert!(want.len() > 10, "{want:?}");
        assert!(
            want.iter().any(|[a, b]| a.0 != b.0),
            "the crossing: {want:?}"
        );
        for turn in turns {
            let turned = |p: &[[f64; 3]]| rope(&p.iter().map(|p| turn(*p)).collect::<Vec<_>>());
            assert_eq!(found(&[turned(&loop_back), turned(&across)]), want);
        }
    }

    #[test]
    fn a_rope_alone_has_the_pairs_found_among_all_in_the_same_order() {
        // A rope looped back over itself and a bent one round its end: their boxes overlap,
        // none of their segments meet. Each rope's pairs found alone are the ones found among
        // both, in the same order (the order its contacts are listed in).
        let looped = |x: f64| -> Body {
            let points: Vec<[f64; 3]> = (0..=30)
                .map(|k| {
                    let s = k as f64 * 0.02;
                    let (y, z) = if s < 0.3 { (s, 0.0) } else { (0.6 - s, 0.003) };
                    [x + 0.001 * k as f64, y, z]
                })
                .collect();
            rope(&points)
        };
        let bent: Vec<[f64; 3]> = (0..=10)
            .map(|k| [0.1, 0.25 + 0.01 * k as f64, 0.0])
            .chain((1..=10).map(|k| [0.1 - 0.02 * k as f64, 0.35, 0.0]))
            .collect();
        let bodies = [looped(0.0), rope(&bent)];
        assert!(!boxes_apart(&boxes(&bodies), 0.006));
        let axis = spread_axis(&boxes(&bodies));
        let mut all = Pairs::default();
        all.find(&bodies, axis, 0.006);
        assert!(!all.join_bodies());
        for (b, body) in bodies.iter().enumerate() {
            let mut alone = Pairs::default();
            alone.find_alone((body, b as u32), axis, 0.006);
            let of = |p: &Pairs| -> Vec<[(u32, u32); 2]> {
                p.pairs
                    .iter()
                    .filter(|[a, _]| a.body == b as u32)
                    .map(|[a, c]| [(a.body, a.seg), (c.body, c.seg)])
                    .collect()
            };
            assert_eq!(of(&alone), of(&all), "rope {b}");
        }
        assert!(all.pairs.len() > 10, "the loop's pairs: {:?}", all.pairs);
        // Ropes far apart are apart; a rope moved onto the other is not.
        assert!(boxes_apart(&boxes(&[looped(0.0), looped(2.0)]), 0.006));
        assert!(!boxes_apart(&boxes(&[looped(0.0), looped(0.0)]), 0.006));
    }
}
