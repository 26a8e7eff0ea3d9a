//! What the viewer draws and the messages of the live protocol, shared by the server and the
//! browser viewer (`web`).
//!
//! A [`Scene`] is built from a design and its [`Plan`]: the bars, every link's predicted
//! catenary with its tensions, every knot's plane and reference points, and every vehicle's
//! path with its timing and a verdict per piece. The viewer never computes physics: it draws
//! the scene and sends [`Edit`](crate::design::edit::Edit)s back.

use rustc_hash::FxHashMap;
use serde::{Deserialize, Serialize};

use crate::check::feasibility::Violation;
use crate::design::{Bar, Design, Knot, LearningRecord, Rope};
use crate::motion::trajectory::{Segment, SegmentKind, Shape};
use crate::plan::output::{KnotPlan, LinkPlan, Plan, VehiclePlan};

/// Path samples per second of flight on polynomial pieces.
pub const PATH_SAMPLES_PER_S: f64 = 5.0;
/// Fewest samples drawn for one piece (its two ends).
const MIN_PIECE_SAMPLES: usize = 2;
/// Most samples drawn for one polynomial piece.
const MAX_PIECE_SAMPLES: usize = 24;
/// Samples drawn for one cross arc (a semicircle).
const ARC_SAMPLES: usize = 9;

/// Everything the viewer draws for one revision of a design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// The revision of the design this scene shows.
    pub revision: String,
    /// The design's name.
    pub name: String,
    /// The support bars.
    pub bars: Vec<SceneBar>,
    /// The knots with their planes and reference points.
    pub knots: Vec<SceneKnot>,
    /// Every link with its predicted rope shape and tensions.
    pub links: Vec<SceneLink>,
    /// The ropes in design order (a vehicle lays its ropes in this order).
    pub ropes: Vec<SceneRope>,
    /// Every vehicle's timed path.
    pub vehicles: Vec<ScenePath>,
    /// True iff the plan has no violation.
    pub feasible: bool,
    /// Every violation, in plan order.
    pub violations: Vec<SceneViolation>,
}

/// A support bar: a cylinder of `radius_m` around the axis `from → to` (m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneBar {
    /// Bar id.
    pub id: String,
    /// Axis start (m).
    pub from: [f32; 3],
    /// Axis end (m).
    pub to: [f32; 3],
    /// Radius (m).
    pub radius_m: f32,
}

/// A knot: where it is, its diagram plane, and the points the vehicle visits.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneKnot {
    /// Knot id.
    pub id: String,
    /// Knot type (`munter-hitch`, …).
    pub kind: String,
    /// The bar it is tied on.
    pub bar: String,
    /// The rope that ties it, if any.
    pub rope: Option<String>,
    /// The knot plane, when defined.
    pub plane: Option<ScenePlane>,
    /// The reference points N, SW, SE, S in that order (m), when defined.
    pub points: Option<[[f32; 3]; 4]>,
    /// Regions visited in order (`"S"`, `"N"`, …).
    pub visits: Vec<String>,
    /// The visited points, packed `x y z` (m).
    pub visit_points: Vec<f32>,
    /// The learned parameters in use [α0 (m), α1 (N), α2 (N)] (the design's, or the
    /// planner's default when the knot has none).
    pub alpha: [f32; 3],
    /// The knot's learning history, oldest first (one record per measured trial).
    pub learning: Vec<LearningRecord>,
    /// False when a violation names this knot.
    pub ok: bool,
}

/// A rope: which vehicle lays it and the knots it ties, in laying order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneRope {
    /// Rope id.
    pub id: String,
    /// The vehicle that lays it.
    pub vehicle: String,
    /// The anchor knot it starts from.
    pub start: String,
    /// The knots its links end at, in laying order.
    pub knots: Vec<String>,
}

/// A knot plane: origin on the bar axis (m) and its three unit axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScenePlane {
    /// Knot position (m).
    pub origin: [f32; 3],
    /// Unit vector along the bar (the diagram's "right").
    pub e_bar: [f32; 3],
    /// Unit approach direction (the diagram's "up").
    pub e_ad: [f32; 3],
    /// Unit normal towards the diagram's viewer (the "over" side).
    pub e_n: [f32; 3],
}

/// A link's rope between two knots.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneLink {
    /// `"<from>-><to>"`.
    pub id: String,
    /// The rope it belongs to.
    pub rope: String,
    /// Start knot id.
    pub from: String,
    /// End knot id.
    pub to: String,
    /// Rope length (m).
    pub length_m: f32,
    /// Straight distance between the knots (m).
    pub chord_m: f32,
    /// The predicted shape, absent when the rope cannot span the chord.
    pub catenary: Option<SceneCatenary>,
    /// False when a violation names this link.
    pub ok: bool,
}

/// A predicted catenary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneCatenary {
    /// The shape from `from` to `to`, packed `x y z` (m).
    pub points: Vec<f32>,
    /// Tension at the `from` knot (N).
    pub tension_from_n: f32,
    /// Tension at the `to` knot (N).
    pub tension_to_n: f32,
    /// Horizontal tension H (N).
    pub horizontal_tension_n: f32,
    /// Largest vertical drop below the chord (m).
    pub sag_m: f32,
}

/// A vehicle's path: samples in time, cut into pieces.
///
/// Each sample's time is kept from the start of its piece, so that a piece that only moves in
/// time (an edit earlier in the flight made it start later) keeps its samples bit for bit and
/// a patch refers to them instead of sending them again ([`crate::output::patch::PathChange`]).
/// [`ScenePath::time`] gives a sample's time from take-off.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenePath {
    /// Vehicle id.
    pub id: String,
    /// Total flight time (s).
    pub duration_s: f32,
    /// Sample times from the start of their piece (s), non-decreasing within a piece.
    pub times: Vec<f32>,
    /// Sample positions, packed `x y z` (m): three per entry of `times`.
    pub points: Vec<f32>,
    /// The pieces, in time order.
    pub pieces: Vec<ScenePiece>,
    /// The rope's pull on the vehicle at each sample (N), one per entry of `times`.
    pub rope_force_n: Vec<f32>,
}

impl ScenePath {
    /// How many samples the path has: entries of `times` with their point.
    pub fn samples(&self) -> usize {
        self.times.len().min(self.points.len() / 3)
    }

    /// The samples `range`: their times, points (packed, three per time) and rope pulls;
    /// `None` unless every list holds them all.
    pub fn samples_in(&self, range: std::ops::Range<usize>) -> Option<[&[f32]; 3]> {
        let points = range.start.checked_mul(3)?..range.end.checked_mul(3)?;
        Some([
            self.times.get(range.clone())?,
            self.points.get(points)?,
            self.rope_force_n.get(range)?,
        ])
    }

    /// The samples of piece `k`, as a range of indices: from its first sample to the next
    /// piece's (or the path's end); empty for a piece out of range.
    pub fn piece_range(&self, k: usize) -> std::ops::Range<usize> {
        let n = self.samples();
        let first = |k: usize| self.pieces.get(k).map(|p| (p.first_sample as usize).min(n));
        match first(k) {
            Some(a) => a..first(k + 1).unwrap_or(n).max(a),
            None => n..n,
        }
    }

    /// The index of the piece sample `i` belongs to: the last whose first sample is at or
    /// before it.
    fn piece_of(&self, i: usize) -> Option<usize> {
        let k = self
            .pieces
            .partition_point(|p| p.first_sample as usize <= i);
        k.checked_sub(1)
    }

    /// The time from take-off (s) of sample `i`, of piece `k`: the piece's start plus the
    /// sample's time within it, its end for its last sample, so that a piece's last sample
    /// and the next piece's first read the same time, exactly.
    fn time_in(&self, k: usize, i: usize) -> Option<f32> {
        let t = *self.times.get(i)?;
        let Some(p) = self.pieces.get(k) else {
            return Some(t);
        };
        let last = i + 1 >= self.piece_range(k).end;
        Some(if last {
            p.t_end
        } else {
            (p.t_start + t).min(p.t_end)
        })
    }

    /// Sample `i`'s time from take-off (s): its piece's start plus its time within the piece
    /// (its piece's end for a piece's last sample); a sample before every piece counts from
    /// take-off. Cost: O(log pieces).
    pub fn time(&self, i: usize) -> Option<f32> {
        match self.piece_of(i) {
            Some(k) => self.time_in(k, i),
            None => self.times.get(i).copied(),
        }
    }

    /// The last sample at or before time `t` (s from take-off), or the first if none is;
    /// `None` for a path without samples. Cost: O(log samples).
    pub fn index_at(&self, t: f32) -> Option<usize> {
        let n = self.samples();
        if n == 0 {
            return None;
        }
        if self.pieces.is_empty() {
            let before = self
                .times
                .get(..n)
                .map_or(0, |ts| ts.partition_point(|&x| x <= t));
            return Some(before.saturating_sub(1));
        }
        // The last piece starting at or before `t`, then its last sample at or before it.
        let k = self.pieces.partition_point(|p| p.t_start <= t);
        let Some(k) = k.checked_sub(1) else {
            return Some(0);
        };
        let range = self.piece_range(k);
        let (mut lo, mut hi) = (range.start, range.end);
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if self.time_in(k, mid).is_some_and(|x| x <= t) {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        Some(lo.saturating_sub(1).min(n - 1))
    }
}

/// One piece of a vehicle's path and its verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenePiece {
    /// What the piece is for.
    pub kind: SegmentKind,
    /// Start time (s).
    pub t_start: f32,
    /// End time (s).
    pub t_end: f32,
    /// Index in `times` of the piece's first sample; its samples run to the next piece's.
    pub first_sample: u32,
    /// The knot the piece ties or approaches, if any.
    pub knot: Option<String>,
    /// False when a violation of this vehicle falls within the piece.
    pub ok: bool,
}

/// One violation of the plan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneViolation {
    /// Stable code (`vehicle-thrust-high`, …).
    pub code: String,
    /// One clear sentence.
    pub message: String,
    /// The vehicle concerned, if any.
    pub vehicle: Option<String>,
    /// The knot concerned, if any.
    pub knot: Option<String>,
    /// The link concerned, if any.
    pub link: Option<String>,
    /// Time on the vehicle's timeline (s), if any.
    pub t: Option<f32>,
}

impl SceneViolation {
    /// A plan's (or a simulation's) violation as the editor lists it.
    pub fn of(v: &Violation) -> SceneViolation {
        SceneViolation {
            code: serde_json::to_value(v.code)
                .ok()
                .and_then(|c| c.as_str().map(str::to_owned))
                .unwrap_or_default(),
            message: v.message.clone(),
            vehicle: v.vehicle.clone(),
            knot: v.knot.clone(),
            link: v.link.clone(),
            t: v.t.map(|t| t as f32),
        }
    }
}

impl Scene {
    /// The scene of `design` at `revision`, drawn from its plan.
    ///
    /// Cost: linear in the plan's size (knots, catenary points, path samples).
    pub fn build(revision: &str, design: &Design, plan: &Plan) -> Scene {
        Scene::build_after(None, revision, design, plan)
    }

    /// [`Scene::build`], taking from `previous` (a plan and the scene drawn from it) the path
    /// of every vehicle whose plan, violations and knot ids are the same: after an edit that
    /// replanned one vehicle, only its path is drawn again.
    pub fn build_after(
        previous: Option<(&Plan, &Scene)>,
        revision: &str,
        design: &Design,
        plan: &Plan,
    ) -> Scene {
        let violations: Vec<SceneViolation> = plan
            .feasibility
            .violations
            .iter()
            .map(SceneViolation::of)
            .collect();
        let named = |pick: fn(&SceneViolation) -> Option<&String>, id: &str| {
            violations.iter().any(|v| pick(v).is_some_and(|x| x == id))
        };
        let knot_ids: Vec<&str> = plan.knots.iter().map(|k| k.id.as_str()).collect();
        let designed: FxHashMap<&str, &Knot> =
            design.knots.iter().map(|d| (d.id.as_str(), d)).collect();
        // Paths name knots by their index in the plan: reusable only with the same knot ids.
        let reusable = previous.filter(|(old_plan, _)| {
            old_plan
                .knots
                .iter()
                .map(|k| k.id.as_str())
                .eq(knot_ids.iter().copied())
        });
        Scene {
            revision: revision.to_owned(),
            name: plan.name.clone(),
            bars: design.bars.iter().map(scene_bar).collect(),
            knots: plan
                .knots
                .iter()
                .map(|k| {
                    let history = designed
                        .get(k.id.as_str())
                        .and_then(|d| d.learning.clone())
                        .unwrap_or_default();
                    scene_knot(k, history, !named(|v| v.knot.as_ref(), &k.id))
                })
                .collect(),
            links: plan
                .links
                .iter()
                .map(|l| scene_link(l, !named(|v| v.link.as_ref(), &l.id)))
                .collect(),
            ropes: design.ropes.iter().map(scene_rope).collect(),
            vehicles: plan
                .vehicles
                .iter()
                .map(|v| {
                    reusable
                        .and_then(|(old_plan, old_scene)| {
                            let j = old_plan.vehicles.iter().position(|o| o.id == v.id)?;
                            let same = old_plan.vehicles.get(j) == Some(v)
                                && vehicle_times(&old_scene.violations, &v.id)
                                    .eq(vehicle_times(&violations, &v.id));
                            same.then(|| old_scene.vehicles.get(j).cloned()).flatten()
                        })
                        .unwrap_or_else(|| scene_path(v, &violations, &knot_ids))
                })
                .collect(),
            feasible: plan.feasibility.ok,
            violations,
        }
    }
}

fn f32x3(p: [f64; 3]) -> [f32; 3] {
    p.map(|x| x as f32)
}

fn vec3(v: &nalgebra::Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn packed<'a>(points: impl IntoIterator<Item = &'a [f64; 3]>) -> Vec<f32> {
    points.into_iter().flat_map(|p| f32x3(*p)).collect()
}

fn scene_bar(b: &Bar) -> SceneBar {
    SceneBar {
        id: b.id.clone(),
        from: f32x3(b.from),
        to: f32x3(b.to),
        radius_m: b.radius_m as f32,
    }
}

fn scene_rope(r: &Rope) -> SceneRope {
    SceneRope {
        id: r.id.clone(),
        vehicle: r.vehicle.clone(),
        start: r.start.clone(),
        knots: r.links.iter().map(|l| l.to.clone()).collect(),
    }
}

fn scene_knot(k: &KnotPlan, learning: Vec<LearningRecord>, ok: bool) -> SceneKnot {
    SceneKnot {
        id: k.id.clone(),
        kind: k.kind.clone(),
        bar: k.bar.clone(),
        rope: k.rope.clone(),
        plane: k.plane.map(|p| ScenePlane {
            origin: vec3(&p.origin.coords),
            e_bar: vec3(&p.e_bar),
            e_ad: vec3(&p.e_ad),
            e_n: vec3(&p.e_n),
        }),
        points: k.points.map(|p| [p.N, p.SW, p.SE, p.S].map(f32x3)),
        visits: k.visits.iter().map(|&v| v.to_owned()).collect(),
        visit_points: packed(&k.visit_points),
        alpha: k.alpha.map(|a| a as f32),
        learning,
        ok,
    }
}

fn scene_link(l: &LinkPlan, ok: bool) -> SceneLink {
    SceneLink {
        id: l.id.clone(),
        rope: l.rope.clone(),
        from: l.from.clone(),
        to: l.to.clone(),
        length_m: l.length as f32,
        chord_m: l.chord as f32,
        catenary: l.catenary.as_ref().map(|c| SceneCatenary {
            points: packed(&c.points),
            tension_from_n: c.tension_from as f32,
            tension_to_n: c.tension_to as f32,
            horizontal_tension_n: c.horizontal_tension as f32,
            sag_m: c.sag as f32,
        }),
        ok,
    }
}

/// Samples drawn for a piece: a fixed count for arcs, about [`PATH_SAMPLES_PER_S`] otherwise.
fn piece_samples(s: &Segment) -> usize {
    match s.shape {
        Shape::Arc(_) => ARC_SAMPLES,
        Shape::Polynomial(_) => {
            let n = (s.duration() * PATH_SAMPLES_PER_S).ceil();
            if n.is_finite() && n > 0.0 {
                (n as usize + 1).clamp(MIN_PIECE_SAMPLES, MAX_PIECE_SAMPLES)
            } else {
                MIN_PIECE_SAMPLES
            }
        }
    }
}

/// The times of vehicle `id`'s violations (s): what marks its pieces as not ok.
fn vehicle_times<'a>(
    violations: &'a [SceneViolation],
    id: &'a str,
) -> impl Iterator<Item = f64> + 'a {
    violations
        .iter()
        .filter(move |x| x.vehicle.as_deref() == Some(id))
        .filter_map(|x| x.t.map(f64::from))
}

fn scene_path(v: &VehiclePlan, violations: &[SceneViolation], knot_ids: &[&str]) -> ScenePath {
    let mut times = Vec::new();
    let mut points = Vec::new();
    let mut rope_force_n = Vec::new();
    let mut pieces = Vec::with_capacity(v.trajectory.segments.len());
    let mine: Vec<f64> = vehicle_times(violations, &v.id).collect();
    for s in &v.trajectory.segments {
        let first_sample = u32::try_from(times.len()).unwrap_or(u32::MAX);
        let n = piece_samples(s);
        for i in 0..n {
            let local = s.duration() * i as f64 / (n - 1) as f64;
            let state = s.state_local(local);
            times.push(local as f32);
            points.extend(vec3(&state.pos));
            rope_force_n.push(s.rope_force.at(&state.pos) as f32);
        }
        // Times are rounded to f32 for the wire but compared in f64 here.
        let ok = !mine.iter().any(|&t| t >= s.t_start && t <= s.t_end);
        pieces.push(ScenePiece {
            kind: s.kind,
            t_start: s.t_start as f32,
            t_end: s.t_end as f32,
            first_sample,
            knot: s
                .knot
                .and_then(|i| knot_ids.get(i))
                .map(|&id| id.to_owned()),
            ok,
        });
    }
    ScenePath {
        id: v.id.clone(),
        duration_s: v.duration as f32,
        times,
        points,
        pieces,
        rope_force_n,
    }
}
