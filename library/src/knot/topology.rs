//! Topology from a path: the P-data of a sampled 3D rope path projected on a knot plane.
//!
//! This is how a plan proves that it ties the knot it claims (`docs/conventions.md`): the planned or
//! predicted rope path is projected onto the knot plane and its crossings are read off exactly as
//! §II-B prescribes.
//!
//! Conventions (`docs/conventions.md`):
//! - Diagram coordinates `(u, v, h)` from [`KnotPlane::to_local`]: `u` along `e_bar` (right),
//!   `v` along `e_ad` (up), height `h` along `e_n` (towards the viewer, "over").
//! - The bar is the line `v = 0` of the diagram (its axis through the origin along `e_bar`).
//! - Walking the path from its first point, every crossing event gets the next label.
//! - Rope-bar: the path changes the sign of `v`; over if `h > 0` there; rank = order of `u` among
//!   all bar crossings (1 = smallest `u`).
//! - Rope-rope: two non-adjacent segments cross in projection; each passage gets a column whose
//!   partner is the other's label; `+` for the passage with larger interpolated `h`; `|attr| = 1`
//!   if this passage crosses the other from the other's left to its right (left of a direction
//!   `d` is `d` rotated by +90° seen from `+e_n`), `2` if from right to left.
//!
//! Degenerate positions are resolved by consistent half-open rules, equivalent to moving the
//! offending vertex by an infinitesimal amount: a vertex exactly on the bar line counts as lying
//! on its `+e_ad` side (`v ≥ 0`), and a vertex exactly on the line of another segment counts as
//! lying on that segment's left. So a path passing exactly through the bar line or exactly
//! through another part of the rope at one of its own sample points is read as an ordinary
//! crossing, counted once. What has no consistent reading is an error ([`TopologyError`]):
//! crossings at (nearly) equal heights, two samples projecting on the same spot, collinear
//! overlapping segments, two crossings at one spot.
//!
//! Cost: O(n log n + k log k) for n points and k crossings on sensibly sampled paths: a
//! bounding-box hierarchy over contiguous runs of the path finds the candidate segment pairs, and
//! runs whose directions fit in less than a half-turn are never tested against themselves (such a
//! run advances strictly along one direction, so it cannot cross itself). About 60 µs for the
//! 4000-point reference paths and 2 µs for 100 points (release build, 2-core machine).
//! [`pdata_from_path_in`] reuses buffers across calls.

use nalgebra::Point3;

use crate::knot::pdata::{Column, PData};
use crate::knot::plane::KnotPlane;

/// Relative tolerance (times the path's coordinate scale) below which two heights, two bar
/// positions or two crossing positions count as equal.
pub const RELATIVE_TOLERANCE: f64 = 1e-9;

/// Largest absolute local coordinate (m): keeps every product of coordinate differences finite.
pub const MAX_COORDINATE: f64 = 1e150;

/// Segments per leaf of the bounding-box hierarchy.
const LEAF_SEGMENTS: usize = 8;

/// Largest pseudo-angle width (see [`pseudo_angle`]; 2 = 180°) of the directions of a run of
/// segments that counts as monotone. Below 2, every segment of the run advances along one common
/// direction, so no two of them can meet; the margin keeps rounding irrelevant.
const MONOTONE_WIDTH: f64 = 1.9;

/// Why a path has no well-defined P-data. Segment `k` joins path points `k` and `k + 1`
/// (0-based indices into the input slice).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TopologyError {
    /// A path needs at least two points.
    #[error("a rope path needs at least 2 points, got {points}")]
    TooFewPoints {
        /// Number of points given.
        points: usize,
    },
    /// A local coordinate is so large that products of coordinates could overflow.
    #[error("point {point} lies farther than {limit:e} m from the knot origin along an axis")]
    TooFar {
        /// Index of the point.
        point: usize,
        /// The largest supported absolute local coordinate (m).
        limit: f64,
    },
    /// A coordinate (of the point, or of its projection when the plane is not finite) is NaN or
    /// infinite.
    #[error("point {point} has a non-finite coordinate (in the world or on the knot plane)")]
    NonFinite {
        /// Index of the point.
        point: usize,
    },
    /// The projected path crosses neither the bar nor itself: P-data needs at least one column.
    #[error("the path crosses neither the bar nor itself: there is no P-data (M >= 1) for it")]
    NoCrossings,
    /// Two segments cross in projection at (nearly) the same height: over/under is undefined.
    #[error(
        "segments {segment} and {other_segment} cross at nearly equal heights (gap {gap:e} m): which one is over is undefined"
    )]
    EqualHeights {
        /// The earlier segment.
        segment: usize,
        /// The later segment.
        other_segment: usize,
        /// The height difference at the crossing (m).
        gap: f64,
    },
    /// A segment crosses the bar line (nearly) at the bar's axis height.
    #[error(
        "segment {segment} crosses the bar line at height {height:e} m, (nearly) through the bar axis: over/under is undefined"
    )]
    OnBarAxis {
        /// The segment.
        segment: usize,
        /// Its height at the crossing (m).
        height: f64,
    },
    /// Two segments lie on one line in projection and overlap.
    #[error("segments {segment} and {other_segment} overlap collinearly in projection")]
    CollinearOverlap {
        /// The earlier segment.
        segment: usize,
        /// The later segment.
        other_segment: usize,
    },
    /// Two non-consecutive samples project onto exactly the same spot.
    #[error(
        "points {point} and {other_point} project onto the same spot of the knot plane: the path passes through its own sample point there"
    )]
    SharedVertex {
        /// The earlier point.
        point: usize,
        /// The later point.
        other_point: usize,
    },
    /// Two bar crossings at (nearly) the same position along the bar: ranks are undefined.
    #[error(
        "segments {segment} and {other_segment} cross the bar line at (nearly) the same position along the bar: ranks are undefined"
    )]
    CoincidentBarCrossings {
        /// The earlier segment.
        segment: usize,
        /// The later segment.
        other_segment: usize,
    },
    /// Two crossings at (nearly) the same spot of one segment (e.g. a triple point, or a rope
    /// touching the bar line or another passage): their order is undefined.
    #[error(
        "segment {segment} has two crossings at (nearly) the same spot (it touches or passes through another crossing): their order is undefined"
    )]
    CoincidentCrossings {
        /// The segment.
        segment: usize,
    },
    /// More crossings than a P-data matrix can hold.
    #[error("the path has {crossings} crossings, more than a P-data matrix can hold")]
    TooManyCrossings {
        /// Number of crossing passages found.
        crossings: usize,
    },
    /// The diagram is not generic: seen from a slightly tilted view, the path reads otherwise
    /// than in the knot plane (parts of it at different heights lie too close in projection,
    /// or it passes a point of the plane straight along the normal and curls there).
    #[error(
        "seen with the knot plane tilted by {degrees} degrees about {axis}, the path reads \
         {read}: its diagram is not generic"
    )]
    NotGeneric {
        /// The tilt axis: `"e_bar"` or `"e_ad"`.
        axis: &'static str,
        /// The tilt (degrees, signed by the right-hand rule about `axis`).
        degrees: f64,
        /// What the tilted view reads: its P-data, or why it has none.
        read: String,
    },
}

/// A projected segment with non-zero length.
#[derive(Debug, Clone, Copy)]
struct Seg {
    /// Original segment index (joins points `k` and `k + 1`).
    k: usize,
    a: [f64; 2],
    b: [f64; 2],
    ha: f64,
    hb: f64,
    lo: [f64; 2],
    hi: [f64; 2],
    /// Pseudo-angle of the direction `b - a`, in [0, 4).
    dir: f64,
}

#[derive(Debug, Clone, Copy)]
enum Kind {
    Bar {
        u: f64,
        over: bool,
    },
    Rope {
        pair: usize,
        slot: usize,
        over: bool,
        side: u8,
    },
}

#[derive(Debug, Clone, Copy)]
struct Event {
    /// Index into the segment list.
    seg: usize,
    /// Parameter along the segment, in [0, 1].
    t: f64,
    kind: Kind,
    /// Bar rank, filled once all bar crossings are known.
    rank: u32,
}

/// Reusable buffers for [`pdata_from_path_in`] (keeps a search loop free of allocations beyond
/// the returned matrix).
#[derive(Debug, Default, Clone)]
pub struct TopologyWorkspace {
    local: Vec<[f64; 3]>,
    segs: Vec<Seg>,
    events: Vec<Event>,
    pairs: Vec<[u32; 2]>,
    bars: Vec<(f64, usize)>,
    nodes: Vec<Node>,
    stack: Vec<(usize, usize)>,
}

/// A node of the bounding-box hierarchy over the segment list: a contiguous range of segments.
#[derive(Debug, Clone, Copy)]
struct Node {
    /// Segment list indices `start..end`.
    start: usize,
    end: usize,
    lo: [f64; 2],
    hi: [f64; 2],
    /// Smallest circular pseudo-angle interval `[dir_start, dir_start + dir_width]` holding all
    /// segment directions; `dir_width > MONOTONE_WIDTH` means "not monotone".
    dir_start: f64,
    dir_width: f64,
    /// Child node indices; `None` for a leaf.
    children: Option<(usize, usize)>,
}

impl Node {
    fn monotone(&self) -> bool {
        self.dir_width <= MONOTONE_WIDTH
    }
}

impl TopologyWorkspace {
    /// Empty buffers; they grow to the largest path seen. Cost: O(1).
    pub fn new() -> Self {
        Self::default()
    }
}

/// The P-data of a rope path projected on a knot plane.
///
/// Why: to prove that a planned (or predicted) rope path ties the knot it claims, and to compare
/// partial paths with a target knot's prefixes in a search.
/// Arguments: `path` — the sampled rope polyline, start terminal first (world frame, m);
/// `plane` — the knot plane (orthonormal frame; the bar axis is its `e_bar` line through
/// `origin`). Returns the P-data, or why it is undefined (see the module docs for the rules).
/// Cost: see the module docs; allocates its buffers each call — use [`pdata_from_path_in`] in
/// loops.
pub fn pdata_from_path(path: &[Point3<f64>], plane: &KnotPlane) -> Result<PData, TopologyError> {
    pdata_from_path_in(path, plane, &mut TopologyWorkspace::new())
}

/// Tilt (rad) of the views in which [`pdata_generic_in`] reads a path besides its knot plane: 1°.
pub const GENERIC_TILT_RAD: f64 = std::f64::consts::PI / 180.0;

/// The P-data of a rope path read as a generic diagram: in the knot plane and in the four
/// views tilted by [`GENERIC_TILT_RAD`] either way about `e_bar` and about `e_ad`.
///
/// Why: a path whose parts at different heights nearly coincide in projection (an arc over the
/// chord of another, a join that dips straight through the plane and curls) reads one way in
/// the exact plane and another way in a view tilted by a degree; such a diagram does not say
/// what the rope does, since neither the rope nor a view is ever exactly in the plane. A
/// generic diagram keeps its crossings under small changes of view.
/// Arguments: as [`pdata_from_path_in`]. Returns the P-data if all five views agree, else the
/// plane's own error or [`TopologyError::NotGeneric`] naming the first tilted view that
/// disagrees. The bar stays the line `v = 0` of each view: over these tilts its height there
/// changes by under 2 % of the distance along it, far below the clearance at which rope
/// crosses it.
/// Cost: five times [`pdata_from_path_in`].
pub fn pdata_generic_in(
    path: &[Point3<f64>],
    plane: &KnotPlane,
    ws: &mut TopologyWorkspace,
) -> Result<PData, TopologyError> {
    let pdata = pdata_from_path_in(path, plane, ws)?;
    tilted_views_agree(path, plane, &pdata, ws)?;
    Ok(pdata)
}

/// Whether `path` reads as `pdata` (its reading in `plane`) in the four views of
/// [`pdata_generic_in`]: `Ok` if so, else [`TopologyError::NotGeneric`] naming the first view
/// that reads otherwise. For searches that compare the plane's own reading with a target
/// first and need the tilted views only when it matches. Cost: four times
/// [`pdata_from_path_in`].
pub fn tilted_views_agree(
    path: &[Point3<f64>],
    plane: &KnotPlane,
    pdata: &PData,
    ws: &mut TopologyWorkspace,
) -> Result<(), TopologyError> {
    let (sin, cos) = GENERIC_TILT_RAD.sin_cos();
    for (axis, sign) in [
        ("e_bar", 1.0),
        ("e_bar", -1.0),
        ("e_ad", 1.0),
        ("e_ad", -1.0),
    ] {
        let s = sign * sin;
        // The plane rotated by ±tilt about the axis (right-handed, e_n = e_bar × e_ad).
        let view = if axis == "e_bar" {
            KnotPlane {
                e_ad: plane.e_ad * cos + plane.e_n * s,
                e_n: plane.e_n * cos - plane.e_ad * s,
                ..*plane
            }
        } else {
            KnotPlane {
                e_bar: plane.e_bar * cos - plane.e_n * s,
                e_n: plane.e_n * cos + plane.e_bar * s,
                ..*plane
            }
        };
        let read = match pdata_from_path_in(path, &view, ws) {
            Ok(p) if &p == pdata => continue,
            Ok(p) => p.to_string(),
            Err(e) => e.to_string(),
        };
        return Err(TopologyError::NotGeneric {
            axis,
            degrees: sign * GENERIC_TILT_RAD.to_degrees(),
            read,
        });
    }
    Ok(())
}

/// [`pdata_from_path`] with caller-owned buffers, for repeated calls (a search loop).
///
/// Arguments: as [`pdata_from_path`], plus `ws`, which may be reused across calls with any
/// paths. Returns the same result as [`pdata_from_path`]. Cost: as [`pdata_from_path`], without
/// allocations once the buffers have grown (the returned matrix aside).
pub fn pdata_from_path_in(
    path: &[Point3<f64>],
    plane: &KnotPlane,
    ws: &mut TopologyWorkspace,
) -> Result<PData, TopologyError> {
    if path.len() < 2 {
        return Err(TopologyError::TooFewPoints { points: path.len() });
    }
    let eps = RELATIVE_TOLERANCE * project(path, plane, ws)?;
    build_segments(ws);
    ws.events.clear();
    ws.pairs.clear();
    bar_events(&ws.segs, &mut ws.events, eps)?;
    check_adjacent(&ws.segs)?;
    find_rope_crossings(ws, eps)?;
    assemble(ws, eps)
}

/// Projects the path into `ws.local`; returns the largest absolute local coordinate or extent
/// (the scale for the tolerances).
fn project(
    path: &[Point3<f64>],
    plane: &KnotPlane,
    ws: &mut TopologyWorkspace,
) -> Result<f64, TopologyError> {
    ws.local.clear();
    ws.local.reserve(path.len());
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for (point, p) in path.iter().enumerate() {
        let l = plane.to_local(p);
        let l = [l.x, l.y, l.z];
        // Finite local coordinates of a finite plane imply a finite point; a non-finite point
        // always gives non-finite local coordinates (NaN or inf times a unit axis).
        if !l.iter().all(|c| c.is_finite()) {
            return Err(TopologyError::NonFinite { point });
        }
        if !l.iter().all(|c| c.abs() <= MAX_COORDINATE) {
            return Err(TopologyError::TooFar {
                point,
                limit: MAX_COORDINATE,
            });
        }
        for d in 0..3 {
            lo[d] = if l[d] < lo[d] { l[d] } else { lo[d] };
            hi[d] = if l[d] > hi[d] { l[d] } else { hi[d] };
        }
        ws.local.push(l);
    }
    Ok((0..3)
        .map(|d| lo[d].abs().max(hi[d].abs()).max(hi[d] - lo[d]))
        .fold(0.0, f64::max))
}

/// Projected segments of non-zero length. A run of samples projecting onto one spot (a piece of
/// rope along `e_n`) collapses into the vertex; the segment leaving it starts at the run's last
/// sample, so heights stay exact.
fn build_segments(ws: &mut TopologyWorkspace) {
    ws.segs.clear();
    for (k, w) in ws.local.windows(2).enumerate() {
        let (Some(p), Some(q)) = (w.first(), w.get(1)) else {
            continue;
        };
        let (a, b) = ([p[0], p[1]], [q[0], q[1]]);
        if a == b {
            continue;
        }
        ws.segs.push(Seg {
            k,
            a,
            b,
            ha: p[2],
            hb: q[2],
            lo: [a[0].min(b[0]), a[1].min(b[1])],
            hi: [a[0].max(b[0]), a[1].max(b[1])],
            dir: pseudo_angle(sub(b, a)),
        });
    }
}

/// A monotone stand-in for the angle of a non-zero direction, in [0, 4) ("diamond angle"):
/// quadrant number plus a fraction. Opposite directions differ by exactly 2.
fn pseudo_angle(d: [f64; 2]) -> f64 {
    let (x, y) = (d[0], d[1]);
    let r = x.abs() + y.abs();
    if r == 0.0 {
        return 0.0;
    }
    let p = if y >= 0.0 {
        if x >= 0.0 { y / r } else { 1.0 - x / r }
    } else if x < 0.0 {
        2.0 - y / r
    } else {
        3.0 + x / r
    };
    if p >= 4.0 { 0.0 } else { p }
}

/// The smallest circular interval (period 4) holding two intervals; width > MONOTONE_WIDTH
/// (possibly infinite) when they do not fit in a monotone one.
fn merge_directions(s1: f64, w1: f64, s2: f64, w2: f64) -> (f64, f64) {
    if w1 > MONOTONE_WIDTH || w2 > MONOTONE_WIDTH {
        return (0.0, f64::INFINITY);
    }
    // Both starts lie in [0, 4), so one wrap suffices.
    let gap = |from: f64, to: f64| {
        let g = to - from;
        if g < 0.0 { g + 4.0 } else { g }
    };
    let from1 = w1.max(gap(s1, s2) + w2);
    let from2 = w2.max(gap(s2, s1) + w1);
    if from1 <= from2 {
        (s1, from1)
    } else {
        (s2, from2)
    }
}

fn lerp(a: f64, b: f64, t: f64) -> f64 {
    a + (b - a) * t
}

/// Rope-bar crossings: `v` changes between `< 0` and `≥ 0` (half-open rule).
fn bar_events(segs: &[Seg], events: &mut Vec<Event>, eps: f64) -> Result<(), TopologyError> {
    for (i, s) in segs.iter().enumerate() {
        let (va, vb) = (s.a[1], s.b[1]);
        if (va < 0.0) == (vb < 0.0) {
            continue;
        }
        // va - vb != 0: exactly one of them is negative.
        let t = (va / (va - vb)).clamp(0.0, 1.0);
        let h = lerp(s.ha, s.hb, t);
        if h.abs() <= eps {
            return Err(TopologyError::OnBarAxis {
                segment: s.k,
                height: h,
            });
        }
        events.push(Event {
            seg: i,
            t,
            kind: Kind::Bar {
                u: lerp(s.a[0], s.b[0], t),
                over: h > 0.0,
            },
            rank: 0,
        });
    }
    Ok(())
}

fn cross(d: [f64; 2], e: [f64; 2]) -> f64 {
    d[0] * e[1] - d[1] * e[0]
}

fn sub(p: [f64; 2], q: [f64; 2]) -> [f64; 2] {
    [p[0] - q[0], p[1] - q[1]]
}

/// Orientation of `p` relative to the directed line of `s`: > 0 left, < 0 right.
/// A function of (segment, point) only, so every use gives the same answer.
fn orient(s: &Seg, p: [f64; 2]) -> f64 {
    cross(sub(s.b, s.a), sub(p, s.a))
}

/// Consecutive projected segments share a vertex; they can only overlap by folding back.
fn check_adjacent(segs: &[Seg]) -> Result<(), TopologyError> {
    for w in segs.windows(2) {
        let (Some(s), Some(r)) = (w.first(), w.get(1)) else {
            continue;
        };
        let (d, e) = (sub(s.b, s.a), sub(r.b, r.a));
        if cross(d, e) == 0.0 && d[0] * e[0] + d[1] * e[1] < 0.0 {
            return Err(TopologyError::CollinearOverlap {
                segment: s.k,
                other_segment: r.k,
            });
        }
    }
    Ok(())
}

/// Whether two boxes overlap (closed).
fn overlap(lo: [f64; 2], hi: [f64; 2], lo2: [f64; 2], hi2: [f64; 2]) -> bool {
    lo[0] <= hi2[0] && lo2[0] <= hi[0] && lo[1] <= hi2[1] && lo2[1] <= hi[1]
}

/// Whether a segment pair may cross: overlapping bounding boxes.
fn candidates(s: &Seg, r: &Seg) -> bool {
    s.lo[0] <= r.hi[0] && r.lo[0] <= s.hi[0] && s.lo[1] <= r.hi[1] && r.lo[1] <= s.hi[1]
}

/// Tests segments `i < j` (list indices, `j ≥ i + 2`, boxes overlapping) and records a crossing.
fn test_pair(
    segs: &[Seg],
    i: usize,
    j: usize,
    eps: f64,
    events: &mut Vec<Event>,
    pairs: &mut Vec<[u32; 2]>,
) -> Result<(), TopologyError> {
    let (Some(s), Some(r)) = (segs.get(i), segs.get(j)) else {
        return Ok(());
    };
    for (p, pi) in [(s.a, s.k), (s.b, s.k + 1)] {
        for (q, qi) in [(r.a, r.k), (r.b, r.k + 1)] {
            if p == q {
                return Err(TopologyError::SharedVertex {
                    point: pi,
                    other_point: qi,
                });
            }
        }
    }
    let (oa, ob) = (orient(r, s.a), orient(r, s.b));
    let (oc, od) = (orient(s, r.a), orient(s, r.b));
    if (oa == 0.0 && ob == 0.0) || (oc == 0.0 && od == 0.0) {
        // Collinear: overlapping intervals along the line are an error, disjoint ones are not.
        let d = sub(s.b, s.a);
        let along = |p: [f64; 2]| d[0] * (p[0] - s.a[0]) + d[1] * (p[1] - s.a[1]);
        let (ta, tb) = (along(r.a), along(r.b));
        let len2 = d[0] * d[0] + d[1] * d[1];
        if ta.min(tb) <= len2 && ta.max(tb) >= 0.0 {
            return Err(TopologyError::CollinearOverlap {
                segment: s.k,
                other_segment: r.k,
            });
        }
        return Ok(());
    }
    // Half-open sides: exactly on the line counts as left (`>= 0`, also for -0.0).
    let (sa, sb, sc, sd) = (oa >= 0.0, ob >= 0.0, oc >= 0.0, od >= 0.0);
    if sa == sb || sc == sd {
        return Ok(());
    }
    // Denominators are non-zero: one value is >= 0, the other < 0.
    let ti = (oa / (oa - ob)).clamp(0.0, 1.0);
    let tj = (oc / (oc - od)).clamp(0.0, 1.0);
    let (hi, hj) = (lerp(s.ha, s.hb, ti), lerp(r.ha, r.hb, tj));
    if (hi - hj).abs() <= eps {
        return Err(TopologyError::EqualHeights {
            segment: s.k,
            other_segment: r.k,
            gap: hi - hj,
        });
    }
    // Passage i starts on r's left (sa) → it crosses r from left to right: side 1; r gets 2.
    let (side_i, side_j) = if sa { (1, 2) } else { (2, 1) };
    let pair = pairs.len();
    pairs.push([0, 0]);
    events.push(Event {
        seg: i,
        t: ti,
        kind: Kind::Rope {
            pair,
            slot: 0,
            over: hi > hj,
            side: side_i,
        },
        rank: 0,
    });
    events.push(Event {
        seg: j,
        t: tj,
        kind: Kind::Rope {
            pair,
            slot: 1,
            over: hj > hi,
            side: side_j,
        },
        rank: 0,
    });
    Ok(())
}

/// Rope-rope crossings through a bounding-box hierarchy over the path (contiguous ranges of
/// segments, halved down to leaves of [`LEAF_SEGMENTS`]). Node pairs whose boxes do not
/// overlap are skipped, and so is the inside of every monotone node (its directions fit in less
/// than a half-turn, so it advances strictly along one direction and cannot meet itself).
/// Cost: O(n log n) for smooth paths, plus the pairs of genuinely close segments.
fn find_rope_crossings(ws: &mut TopologyWorkspace, eps: f64) -> Result<(), TopologyError> {
    ws.nodes.clear();
    let Some(root) = build_node(&ws.segs, &mut ws.nodes, 0, ws.segs.len()) else {
        return Ok(());
    };
    let (segs, nodes) = (&ws.segs, &ws.nodes);
    ws.stack.clear();
    ws.stack.push((root, root));
    while let Some((x, y)) = ws.stack.pop() {
        let (Some(nx), Some(ny)) = (nodes.get(x), nodes.get(y)) else {
            continue;
        };
        if x == y {
            if nx.monotone() {
                continue;
            }
            match nx.children {
                Some((l, r)) => ws.stack.extend([(l, l), (r, r), (l, r)]),
                None => leaf_pairs(segs, nx, nx, eps, &mut ws.events, &mut ws.pairs)?,
            }
            continue;
        }
        if !overlap(nx.lo, nx.hi, ny.lo, ny.hi) {
            continue;
        }
        match (nx.children, ny.children) {
            (None, None) => leaf_pairs(segs, nx, ny, eps, &mut ws.events, &mut ws.pairs)?,
            (Some((l, r)), None) => ws.stack.extend([(l, y), (r, y)]),
            (None, Some((l, r))) => ws.stack.extend([(x, l), (x, r)]),
            (Some((xl, xr)), Some((yl, yr))) => {
                if nx.end - nx.start >= ny.end - ny.start {
                    ws.stack.extend([(xl, y), (xr, y)]);
                } else {
                    ws.stack.extend([(x, yl), (x, yr)]);
                }
            }
        }
    }
    Ok(())
}

/// Builds the node over segments `start..end` (and its subtree); returns its index.
fn build_node(segs: &[Seg], nodes: &mut Vec<Node>, start: usize, end: usize) -> Option<usize> {
    if start >= end {
        return None;
    }
    let node = if end - start <= LEAF_SEGMENTS {
        let mut node = Node {
            start,
            end,
            lo: [f64::INFINITY; 2],
            hi: [f64::NEG_INFINITY; 2],
            dir_start: 0.0,
            dir_width: -1.0,
            children: None,
        };
        for s in segs.get(start..end).unwrap_or(&[]) {
            for d in 0..2 {
                node.lo[d] = node.lo[d].min(s.lo[d]);
                node.hi[d] = node.hi[d].max(s.hi[d]);
            }
            (node.dir_start, node.dir_width) = if node.dir_width < 0.0 {
                (s.dir, 0.0)
            } else {
                merge_directions(node.dir_start, node.dir_width, s.dir, 0.0)
            };
        }
        node
    } else {
        let mid = start + (end - start) / 2;
        let l = build_node(segs, nodes, start, mid)?;
        let r = build_node(segs, nodes, mid, end)?;
        let (nl, nr) = (nodes.get(l)?, nodes.get(r)?);
        let (dir_start, dir_width) =
            merge_directions(nl.dir_start, nl.dir_width, nr.dir_start, nr.dir_width);
        Node {
            start,
            end,
            lo: [nl.lo[0].min(nr.lo[0]), nl.lo[1].min(nr.lo[1])],
            hi: [nl.hi[0].max(nr.hi[0]), nl.hi[1].max(nr.hi[1])],
            dir_start,
            dir_width,
            children: Some((l, r)),
        }
    };
    nodes.push(node);
    Some(nodes.len() - 1)
}

/// Tests the segment pairs of two leaves (or of one leaf with itself).
fn leaf_pairs(
    segs: &[Seg],
    x: &Node,
    y: &Node,
    eps: f64,
    events: &mut Vec<Event>,
    pairs: &mut Vec<[u32; 2]>,
) -> Result<(), TopologyError> {
    for i in x.start..x.end {
        let from = if x.start == y.start { i + 2 } else { y.start };
        for j in from..y.end {
            let (i, j) = (i.min(j), i.max(j));
            if j < i + 2 {
                continue;
            }
            if let (Some(s), Some(r)) = (segs.get(i), segs.get(j))
                && candidates(s, r)
            {
                test_pair(segs, i, j, eps, events, pairs)?;
            }
        }
    }
    Ok(())
}

/// All pairs: the reference the hierarchy is tested against.
#[cfg(test)]
fn brute_force_crossings(ws: &mut TopologyWorkspace, eps: f64) -> Result<(), TopologyError> {
    let n = ws.segs.len();
    for i in 0..n {
        for j in i + 2..n {
            if let (Some(s), Some(r)) = (ws.segs.get(i), ws.segs.get(j))
                && candidates(s, r)
            {
                test_pair(&ws.segs, i, j, eps, &mut ws.events, &mut ws.pairs)?;
            }
        }
    }
    Ok(())
}

/// Orders the events along the path, labels them, ranks the bar crossings and builds the matrix.
fn assemble(ws: &mut TopologyWorkspace, eps: f64) -> Result<PData, TopologyError> {
    let events = &mut ws.events;
    if events.is_empty() {
        return Err(TopologyError::NoCrossings);
    }
    let too_many = TopologyError::TooManyCrossings {
        crossings: events.len(),
    };
    if events.len() > i32::MAX as usize {
        return Err(too_many);
    }
    events.sort_unstable_by(|x, y| x.seg.cmp(&y.seg).then(x.t.total_cmp(&y.t)));
    for w in events.windows(2) {
        let (Some(x), Some(y)) = (w.first(), w.get(1)) else {
            continue;
        };
        if x.seg == y.seg
            && let Some(s) = ws.segs.get(x.seg)
        {
            let d = sub(s.b, s.a);
            let len = d[0].hypot(d[1]);
            if (y.t - x.t) * len <= eps {
                return Err(TopologyError::CoincidentCrossings { segment: s.k });
            }
        }
    }
    // Bar ranks by u.
    ws.bars.clear();
    for (pos, e) in events.iter().enumerate() {
        if let Kind::Bar { u, .. } = e.kind {
            ws.bars.push((u, pos));
        }
    }
    ws.bars.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let seg_k = |pos: usize| {
        events
            .get(pos)
            .and_then(|e| ws.segs.get(e.seg))
            .map_or(0, |s| s.k)
    };
    for w in ws.bars.windows(2) {
        if let (Some(&(u0, p0)), Some(&(u1, p1))) = (w.first(), w.get(1))
            && u1 - u0 <= eps
        {
            let (a, b) = (seg_k(p0.min(p1)), seg_k(p0.max(p1)));
            return Err(TopologyError::CoincidentBarCrossings {
                segment: a,
                other_segment: b,
            });
        }
    }
    for (rank, &(_, pos)) in ws.bars.iter().enumerate() {
        if let Some(e) = events.get_mut(pos) {
            e.rank = (rank + 1) as u32;
        }
    }
    // Labels in path order; record each pair's two labels.
    for (pos, e) in events.iter().enumerate() {
        if let Kind::Rope { pair, slot, .. } = e.kind
            && let Some(p) = ws.pairs.get_mut(pair).and_then(|p| p.get_mut(slot))
        {
            *p = (pos + 1) as u32;
        }
    }
    let mut columns = Vec::with_capacity(events.len());
    for (pos, e) in events.iter().enumerate() {
        let label = (pos + 1) as u32;
        let (partner, over, magnitude) = match e.kind {
            Kind::Bar { over, .. } => (0, over, e.rank as i32),
            Kind::Rope {
                pair,
                slot,
                over,
                side,
            } => {
                let partner = ws
                    .pairs
                    .get(pair)
                    .and_then(|p| p.get(1 - slot))
                    .copied()
                    .unwrap_or(0);
                (partner, over, i32::from(side))
            }
        };
        columns.push(Column {
            label,
            partner,
            attr: if over { magnitude } else { -magnitude },
        });
    }
    Ok(PData::from_valid_columns(columns))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    fn identity() -> KnotPlane {
        KnotPlane {
            origin: Point3::origin(),
            e_bar: Vector3::x(),
            e_ad: Vector3::y(),
            e_n: Vector3::z(),
        }
    }

    fn pts(p: &[[f64; 3]]) -> Vec<Point3<f64>> {
        p.iter().map(|&[x, y, z]| Point3::new(x, y, z)).collect()
    }

    /// Up over the bar, through the plane at the top, and back down under it: 1 mm beside the
    /// way up, the hairpin reads as two bar crossings in the plane but as a curl (an extra
    /// rope crossing) a degree off; 30 cm beside it, alike in every view.
    #[test]
    fn a_hairpin_closer_than_its_heights_allow_is_not_generic() {
        let hairpin = |beside: f64| {
            pts(&[
                [0.0, -1.5, 0.3],
                [0.0, 1.0, 0.3],
                [beside, 1.0, -0.3],
                [beside + 0.2, -1.5, -0.3],
            ])
        };
        let mut ws = TopologyWorkspace::new();
        let exact = pdata_from_path_in(&hairpin(0.001), &identity(), &mut ws);
        assert_eq!(
            exact.map(|p| p.to_string()),
            Ok("[[1,2],[0,0],[1,-2]]".into())
        );
        match pdata_generic_in(&hairpin(0.001), &identity(), &mut ws) {
            Err(TopologyError::NotGeneric { axis, .. }) => assert_eq!(axis, "e_ad"),
            other => panic!("{other:?}"),
        }
        let wide = pdata_generic_in(&hairpin(0.3), &identity(), &mut ws);
        assert_eq!(
            wide.map(|p| p.to_string()),
            Ok("[[1,2],[0,0],[1,-2]]".into())
        );
    }

    #[test]
    fn single_over_and_under() {
        let p = pdata_from_path(&pts(&[[0.0, -1.0, 1.0], [0.0, 1.0, 1.0]]), &identity());
        assert_eq!(p.map(|p| p.to_string()), Ok("[[1],[0],[1]]".into()));
        let p = pdata_from_path(&pts(&[[0.0, -1.0, -1.0], [0.0, 1.0, -1.0]]), &identity());
        assert_eq!(p.map(|p| p.to_string()), Ok("[[1],[0],[-1]]".into()));
    }

    #[test]
    fn vertex_on_bar_line_counts_once() {
        let plane = identity();
        let through = pts(&[[0.0, -1.0, 1.0], [0.0, 0.0, 1.0], [0.0, 1.0, 1.0]]);
        assert_eq!(
            pdata_from_path(&through, &plane).map(|p| p.to_string()),
            Ok("[[1],[0],[1]]".into())
        );
        let from_above = pts(&[[0.0, 1.0, 1.0], [0.0, 0.0, 1.0], [0.0, -1.0, 1.0]]);
        assert_eq!(
            pdata_from_path(&from_above, &plane).map(|p| p.to_string()),
            Ok("[[1],[0],[1]]".into())
        );
        // Touching the line from below and going back: two crossings at one spot.
        let touch = pts(&[[0.0, -1.0, 1.0], [0.0, 0.0, 1.0], [1.0, -1.0, 1.0]]);
        assert!(matches!(
            pdata_from_path(&touch, &plane),
            Err(TopologyError::CoincidentBarCrossings { .. })
        ));
        // Touching from above: no crossing at all.
        let touch = pts(&[[0.0, 1.0, 1.0], [0.0, 0.0, 1.0], [1.0, 1.0, 1.0]]);
        assert_eq!(
            pdata_from_path(&touch, &plane),
            Err(TopologyError::NoCrossings)
        );
    }

    #[test]
    fn degenerate_inputs_are_errors() {
        let plane = identity();
        assert_eq!(
            pdata_from_path(&pts(&[[0.0, 0.0, 0.0]]), &plane),
            Err(TopologyError::TooFewPoints { points: 1 })
        );
        assert_eq!(
            pdata_from_path(&pts(&[[0.0, 0.0, 0.0], [f64::NAN, 0.0, 0.0]]), &plane),
            Err(TopologyError::NonFinite { point: 1 })
        );
        assert!(matches!(
            pdata_from_path(&pts(&[[0.0, -1.0, 0.0], [0.0, 1.0, 0.0]]), &plane),
            Err(TopologyError::OnBarAxis { segment: 0, .. })
        ));
        // A loop above the bar crossing itself at equal heights.
        let flat = pts(&[
            [0.0, 1.0, 0.5],
            [2.0, 3.0, 0.5],
            [2.0, 1.0, 0.5],
            [0.0, 3.0, 0.5],
        ]);
        assert!(matches!(
            pdata_from_path(&flat, &plane),
            Err(TopologyError::EqualHeights {
                segment: 0,
                other_segment: 2,
                ..
            })
        ));
        let back = pts(&[[0.0, 1.0, 0.5], [2.0, 1.0, 0.5], [1.0, 1.0, 0.6]]);
        assert!(matches!(
            pdata_from_path(&back, &plane),
            Err(TopologyError::CollinearOverlap { .. })
        ));
        let overlap = pts(&[
            [0.0, 1.0, 0.5],
            [2.0, 1.0, 0.5],
            [2.0, 2.0, 0.5],
            [1.0, 1.0, 0.6],
            [-1.0, 1.0, 0.6],
        ]);
        assert!(matches!(
            pdata_from_path(&overlap, &plane),
            Err(TopologyError::CollinearOverlap {
                segment: 0,
                other_segment: 3
            })
        ));
        let revisit = pts(&[
            [0.0, 1.0, 0.5],
            [2.0, 1.0, 0.5],
            [2.0, 2.0, 0.5],
            [0.0, 1.0, 0.6],
        ]);
        assert!(matches!(
            pdata_from_path(&revisit, &plane),
            Err(TopologyError::SharedVertex {
                point: 0,
                other_point: 3
            })
        ));
        let none = pts(&[[0.0, 1.0, 0.5], [2.0, 1.0, 0.5]]);
        assert_eq!(
            pdata_from_path(&none, &plane),
            Err(TopologyError::NoCrossings)
        );
    }

    #[test]
    fn vertical_runs_collapse() {
        // Samples stacked along e_n project onto one spot; the crossing height stays exact.
        let p = pts(&[
            [0.0, -1.0, 1.0],
            [0.0, -1.0, 2.0],
            [0.0, -1.0, 3.0],
            [0.0, 1.0, 3.0],
        ]);
        assert_eq!(
            pdata_from_path(&p, &identity()).map(|p| p.to_string()),
            Ok("[[1],[0],[1]]".into())
        );
    }

    /// The hierarchy finds exactly the crossings that checking all pairs finds.
    #[test]
    fn hierarchy_agrees_with_all_pairs() {
        // Lissajous curves with many self-crossings; height rises along the path, so no two
        // passages cross at equal height. Also with rounding noise on straight runs.
        for (n, fx, fy) in [
            (5usize, 1.0, 2.0),
            (60, 3.0, 4.0),
            (500, 3.0, 4.0),
            (3000, 7.0, 5.0),
        ] {
            let path: Vec<Point3<f64>> = (0..n)
                .map(|k| {
                    let t = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                    Point3::new((fx * t).sin(), (fy * t + 0.3).sin(), t)
                })
                .collect();
            let plane = identity();
            let run = |method: fn(&mut TopologyWorkspace, f64) -> Result<(), TopologyError>| {
                let mut ws = TopologyWorkspace::new();
                let scale = project(&path, &plane, &mut ws).unwrap_or(f64::NAN);
                build_segments(&mut ws);
                let eps = RELATIVE_TOLERANCE * scale;
                assert!(method(&mut ws, eps).is_ok());
                let mut found: Vec<(usize, u64)> =
                    ws.events.iter().map(|e| (e.seg, e.t.to_bits())).collect();
                found.sort_unstable();
                found
            };
            let brute = run(brute_force_crossings);
            let tree = run(find_rope_crossings);
            assert!(n < 100 || brute.len() >= 20, "{n}: {} events", brute.len());
            assert_eq!(tree, brute, "{n} points");
            assert!(pdata_from_path(&path, &plane).is_ok());
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(2000))]

        /// Paths on a coarse integer grid are full of exact degeneracies (vertices on segments
        /// and on the bar line, collinear runs, revisited points, equal heights). Whatever comes
        /// out is an error or a valid matrix (validated again here), never a panic.
        #[test]
        fn grid_paths_never_panic(
            coords in proptest::collection::vec((-3i32..=3, -3i32..=3, -2i32..=2), 2..40),
            far in proptest::prelude::any::<bool>(),
        ) {
            let scale = if far { 1e149 } else { 1.0 };
            let path: Vec<Point3<f64>> = coords
                .iter()
                .map(|&(x, y, z)| {
                    // Heights off the integers, so that fewer crossings hit the bar axis.
                    let h = f64::from(z) + 0.3;
                    Point3::new(f64::from(x) * scale, f64::from(y) * scale, h * scale)
                })
                .collect();
            let plane = identity();
            let brute = {
                let mut ws = TopologyWorkspace::new();
                let scale = project(&path, &plane, &mut ws).unwrap_or(f64::NAN);
                build_segments(&mut ws);
                brute_force_crossings(&mut ws, RELATIVE_TOLERANCE * scale).is_ok()
            };
            match pdata_from_path(&path, &plane) {
                Ok(p) => {
                    proptest::prop_assert!(brute);
                    proptest::prop_assert_eq!(PData::from_columns(p.columns().to_vec()), Ok(p));
                }
                Err(e) => proptest::prop_assert!(!e.to_string().is_empty()),
            }
        }
    }

    #[test]
    fn pseudo_angles() {
        let dirs = [
            [1.0, 0.0],
            [1.0, 1.0],
            [0.0, 1.0],
            [-1.0, 1.0],
            [-1.0, 0.0],
            [-1.0, -1.0],
            [0.0, -1.0],
            [1.0, -0.01],
        ];
        let p: Vec<f64> = dirs.iter().map(|&d| pseudo_angle(d)).collect();
        assert!(p.windows(2).all(|w| w[0] < w[1]), "{p:?}");
        assert!(p.iter().all(|&x| (0.0..4.0).contains(&x)));
        for &d in &dirs {
            let diff = (pseudo_angle([-d[0], -d[1]]) - pseudo_angle(d)).rem_euclid(4.0);
            assert!((diff - 2.0).abs() < 1e-12, "{d:?}");
        }
        assert_eq!(
            merge_directions(3.9, 0.0, 0.1, 0.0),
            (3.9, 0.20000000000000018)
        );
        assert!(merge_directions(0.0, 0.0, 2.0, 0.0).1 > MONOTONE_WIDTH);
    }

    #[test]
    fn half_hitch_by_hand() {
        // Standing part up through x = 0 (under the later tuck), over the bar, back under it
        // to the right, then across the standing part going left, under it.
        let p = pts(&[
            [0.0, -3.0, 0.0],
            [0.0, 1.0, 0.5],
            [1.0, 1.0, -0.5],
            [1.0, -1.0, -0.5],
            [-1.0, -1.0, -0.5],
        ]);
        // Crossing order: the standing part meets the tuck at (0,-1) (label 1, over: h 0.25
        // vs -0.5, from the tuck's left to its right), the bar at u = 0 (2, over, rank 1), the
        // bar at u = 1 (3, under, rank 2), then the tuck itself (4, under, right to left).
        let got = pdata_from_path(&p, &identity()).map(|p| p.to_string());
        assert_eq!(got, Ok("[[1,2,3,4],[4,0,0,1],[1,1,-2,-2]]".into()));
    }
}
