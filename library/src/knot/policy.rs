//! Visit policies (§III-A): from a knot's cross moves to the points the vehicle visits.
//!
//! The knot is laid out on its diagram (coordinates `u` along the bar, `v` along the approach
//! direction, `h` over the diagram, in units of the bar clearance `c = d + bar radius`). The
//! rope arrives along the standing part (`u = 0`, `v < 0`) at `S = (0, -1)`. The bar line
//! `v = 0` and the standing part split the diagram into the regions of Fig. 3: `N` above the
//! bar, `SW` and `SE` below it on either side of the standing part.
//!
//! Each cross move is flown as a semicircle (eq. 1-2) from the current point to a point of the
//! region the move leads to; its projection on the diagram is the chord between the two points.
//! A policy chooses the next point from the current point and the move (what is crossed, over or
//! under). Rather than a table per knot type, the policy here is a bounded depth-first search
//! over candidate lateral positions in each region, nearest first: a candidate is kept only if
//! (a) its arc keeps clearance `c` from the bar axis, (b) every crossing with rope already laid
//! clears that rope's own height by at least `d` on the side the sign says, (c) no crossing is
//! degenerate (through a point already visited), and (d) the P-data of the path so far, computed
//! by [`crate::knot::topology::pdata_from_path`], equals the knot's P-data restricted to the passages
//! made so far. So every realisation it returns provably ties the knot it claims; several
//! lateral positions per region arise by themselves where a knot needs them (round turn, clove
//! and girth hitches).

use nalgebra::{Point3, Vector2, Vector3};
use schemars::JsonSchema;
use serde::Serialize;

use crate::knot::pdata::{CrossMove, Crossed, PData};
use crate::knot::plane::KnotPlane;
use crate::knot::topology::pdata_from_path;

/// A region of the knot plane (Fig. 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, JsonSchema)]
pub enum Region {
    /// Where the rope arrives: on the standing part, below the bar.
    S,
    /// Above the bar (the approach side beyond the bar).
    N,
    /// Below the bar, left of the standing part.
    SW,
    /// Below the bar, right of the standing part.
    SE,
}

impl Region {
    /// The region of diagram point `(u, v)`.
    pub fn of(u: f64, v: f64) -> Region {
        if v > 0.0 {
            Region::N
        } else if u < 0.0 {
            Region::SW
        } else if u > 0.0 {
            Region::SE
        } else {
            Region::S
        }
    }

    /// The region's name as printed in plans (`"N"`, `"SW"`, …).
    pub fn name(self) -> &'static str {
        match self {
            Region::S => "S",
            Region::N => "N",
            Region::SW => "SW",
            Region::SE => "SE",
        }
    }
}

/// A visited point, in diagram units of the clearance `c` (multiply by `c` for metres).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
pub struct Visit {
    /// Region of the point.
    pub region: Region,
    /// Lateral position along the bar (units of `c`).
    pub u: f64,
    /// Position along the approach direction (units of `c`).
    pub v: f64,
}

/// A knot's layout: the points in visiting order (the first is `S`) and, for each cross move,
/// whether its arc goes over (`+e_n`) or under.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct Layout {
    /// Visited points; cross move `i` flies from `visits[i]` to `visits[i + 1]`.
    pub visits: Vec<Visit>,
    /// Cross moves in order, as extracted from the P-data.
    pub moves: Vec<CrossMove>,
}

/// Why a knot cannot be realised by the policies.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RealizeError {
    /// A rope-rope cross move crosses the vehicle's own free end.
    #[error(
        "cross move {move_index} (passage {passage}) crosses passage {crossed}, which is on the \
         free rope between the last bar contact and the vehicle: the vehicle would have to fly \
         through its own hanging loop"
    )]
    HangingLoop {
        /// Index of the offending cross move (0-based).
        move_index: usize,
        /// Its passage label.
        passage: u32,
        /// The passage it must cross.
        crossed: u32,
    },
    /// No placement of the visited points ties the knot within the search bounds.
    #[error(
        "no placement of the points N, SW, SE found that realises cross move {move_index} \
         (passage {passage}) with clearance and the right crossings; the knot is not realisable \
         by the visit policies"
    )]
    NoPlacement {
        /// The deepest cross move the search could not place (0-based).
        move_index: usize,
        /// Its passage label.
        passage: u32,
    },
}

/// Where the rope arrives in the diagram (units of `c`).
pub const START: (f64, f64) = (0.0, -1.0);
/// Far end of the standing part used for topology (units of `c`).
const STANDING_FROM: (f64, f64) = (0.0, -6.0);
/// Lateral candidate positions: multiples of `LATERAL_STEP` up to `LATERAL_SLOTS` steps.
const LATERAL_STEP: f64 = 0.5;
const LATERAL_SLOTS: i32 = 6;
/// Rows of candidate points on each side of the bar (units of `c`).
const ROWS: [f64; 2] = [1.0, 2.0];
/// Segments per sampled arc in the topology check.
const ARC_SEGMENTS: usize = 24;
/// Search nodes before giving up.
const MAX_NODES: usize = 20_000;

/// The diagram frame: origin 0, `e_bar = x`, `e_ad = y`, `e_n = z`.
pub fn diagram_plane() -> KnotPlane {
    KnotPlane {
        origin: Point3::origin(),
        e_bar: Vector3::x(),
        e_ad: Vector3::y(),
        e_n: Vector3::z(),
    }
}

/// Lays out a knot: the points visited by its cross moves.
///
/// Crossings of rope clear by one unit `c`, which is at least the rope clearance `d`, so one
/// layout serves every bar radius and clearance (it only scales). Returns the layout, or why the
/// policies cannot realise it. Cost: a bounded search, typically a few hundred topology
/// evaluations of paths of ~100 points; callers cache layouts per P-data.
pub fn realize(pdata: &PData) -> Result<Layout, RealizeError> {
    let moves = pdata.cross_moves();
    check_hanging_loops(pdata, &moves)?;
    let mut search = Search {
        pdata,
        moves: &moves,
        plane: diagram_plane(),
        chords: vec![Chord {
            a: Vector2::new(STANDING_FROM.0, STANDING_FROM.1),
            b: Vector2::new(START.0, START.1),
            height: 0.0,
        }],
        path: vec![
            Point3::new(STANDING_FROM.0, STANDING_FROM.1, 0.0),
            Point3::new(START.0, START.1, 0.0),
        ],
        visits: vec![Visit {
            region: Region::S,
            u: START.0,
            v: START.1,
        }],
        nodes: 0,
        deepest: 0,
    };
    if search.place(0) {
        Ok(Layout {
            visits: search.visits,
            moves,
        })
    } else {
        let move_index = search.deepest.min(moves.len().saturating_sub(1));
        Err(RealizeError::NoPlacement {
            move_index,
            passage: moves.get(move_index).map_or(0, |m| m.passage),
        })
    }
}

/// Refuses rope-rope moves that cross the free rope (no bar contact since the crossed passage).
fn check_hanging_loops(pdata: &PData, moves: &[CrossMove]) -> Result<(), RealizeError> {
    for (i, m) in moves.iter().enumerate() {
        if let Crossed::Rope { passage, .. } = m.crossed {
            let supported = pdata
                .columns()
                .iter()
                .any(|c| c.partner == 0 && c.label > passage && c.label < m.passage);
            if !supported {
                return Err(RealizeError::HangingLoop {
                    move_index: i,
                    passage: m.passage,
                    crossed: passage,
                });
            }
        }
    }
    Ok(())
}

/// A straight piece of the projected diagram with the height profile of its arc.
#[derive(Debug, Clone, Copy)]
struct Chord {
    a: Vector2<f64>,
    b: Vector2<f64>,
    /// Signed arc radius: the height at fraction `s` is `2·height·sqrt(s(1-s))`;
    /// zero for the flat standing part.
    height: f64,
}

impl Chord {
    fn height_at(&self, s: f64) -> f64 {
        2.0 * self.height * (s * (1.0 - s)).max(0.0).sqrt()
    }
}

struct Search<'a> {
    pdata: &'a PData,
    moves: &'a [CrossMove],
    plane: KnotPlane,
    chords: Vec<Chord>,
    path: Vec<Point3<f64>>,
    visits: Vec<Visit>,
    nodes: usize,
    deepest: usize,
}

impl Search<'_> {
    /// Places move `k` and all after it; leaves the state extended on success.
    fn place(&mut self, k: usize) -> bool {
        let Some(mv) = self.moves.get(k) else {
            return true;
        };
        self.deepest = self.deepest.max(k);
        let Some(target) = self.pdata.prefix(mv.passage) else {
            return false;
        };
        let Some(from) = self.visits.last().map(|p| Vector2::new(p.u, p.v)) else {
            return false;
        };
        for to in self.candidates(from, mv) {
            self.nodes += 1;
            if self.nodes > MAX_NODES {
                return false;
            }
            let r = (to - from).norm() / 2.0;
            let chord = Chord {
                a: from,
                b: to,
                height: if mv.over { r } else { -r },
            };
            if !self.clears(&chord, matches!(mv.crossed, Crossed::Bar { .. })) {
                continue;
            }
            let path_len = self.path.len();
            push_arc(&mut self.path, &chord);
            let matches = pdata_from_path(&self.path, &self.plane).is_ok_and(|p| p == target);
            if matches {
                self.chords.push(chord);
                self.visits.push(Visit {
                    region: Region::of(to.x, to.y),
                    u: to.x,
                    v: to.y,
                });
                if self.place(k + 1) {
                    return true;
                }
                self.chords.pop();
                self.visits.pop();
            }
            self.path.truncate(path_len);
        }
        false
    }

    /// Candidate next points for `mv` from `from`, nearest first.
    fn candidates(&self, from: Vector2<f64>, mv: &CrossMove) -> Vec<Vector2<f64>> {
        let below = from.y < 0.0;
        let to_below = match mv.crossed {
            Crossed::Bar { .. } => !below,
            Crossed::Rope { .. } => below,
        };
        let sign = if to_below { -1.0 } else { 1.0 };
        let mut out = Vec::with_capacity(ROWS.len() * (2 * LATERAL_SLOTS as usize + 1));
        for row in ROWS {
            for i in -LATERAL_SLOTS..=LATERAL_SLOTS {
                let p = Vector2::new(f64::from(i) * LATERAL_STEP, sign * row);
                let on_standing_part = to_below && i == 0;
                let visited = self
                    .visits
                    .iter()
                    .any(|q| (Vector2::new(q.u, q.v) - p).norm() < 1e-9);
                if !on_standing_part && !visited {
                    out.push(p);
                }
            }
        }
        out.sort_by(|a, b| {
            let key = |p: &Vector2<f64>| ((p - from).norm(), p.x.abs(), p.x, p.y.abs());
            key(a)
                .partial_cmp(&key(b))
                .unwrap_or(std::cmp::Ordering::Equal)
        });
        out
    }

    /// Clearance from the bar axis (bar moves) and from laid rope at every crossing.
    fn clears(&self, chord: &Chord, crosses_bar: bool) -> bool {
        if crosses_bar {
            let min_dist = (0..=64)
                .map(|i| {
                    let s = f64::from(i) / 64.0;
                    let v = chord.a.y + s * (chord.b.y - chord.a.y);
                    v.hypot(chord.height_at(s))
                })
                .fold(f64::INFINITY, f64::min);
            if min_dist < 1.0 - 1e-9 {
                return false;
            }
        }
        let last = self.chords.len().saturating_sub(1);
        for (i, old) in self.chords.iter().enumerate() {
            let Some((s_new, s_old)) = intersect(chord, old) else {
                continue;
            };
            let at_shared_start = i == last && s_new < 1e-9 && s_old > 1.0 - 1e-9;
            if at_shared_start {
                continue;
            }
            let eps = 1e-6;
            if s_new < eps || s_new > 1.0 - eps || s_old < eps || s_old > 1.0 - eps {
                return false; // through a visited point: degenerate
            }
            if (chord.height_at(s_new) - old.height_at(s_old)).abs() < 1.0 - 1e-9 {
                return false;
            }
        }
        true
    }
}

/// Intersection fractions `(s, t)` of two chords, including their ends; `None` if they do not
/// meet or are parallel.
fn intersect(p: &Chord, q: &Chord) -> Option<(f64, f64)> {
    let r = p.b - p.a;
    let s = q.b - q.a;
    let denom = r.perp(&s);
    if denom.abs() < 1e-12 {
        return None;
    }
    let qp = q.a - p.a;
    let t = qp.perp(&s) / denom;
    let u = qp.perp(&r) / denom;
    let tol = 1e-9;
    ((-tol..=1.0 + tol).contains(&t) && (-tol..=1.0 + tol).contains(&u)).then_some((t, u))
}

/// Appends the sampled semicircle over `chord` (without its first point) to `path`.
fn push_arc(path: &mut Vec<Point3<f64>>, chord: &Chord) {
    for i in 1..=ARC_SEGMENTS {
        let phi = std::f64::consts::PI * i as f64 / ARC_SEGMENTS as f64;
        let s = (1.0 - phi.cos()) / 2.0;
        let xy = chord.a + (chord.b - chord.a) * s;
        path.push(Point3::new(xy.x, xy.y, chord.height * phi.sin()));
    }
}
