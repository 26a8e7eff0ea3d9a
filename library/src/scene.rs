//! What the viewer draws and the messages of the live protocol, shared by the server and the
//! browser viewer (`web`).
//!
//! A [`Scene`] is built from a design and its [`Plan`]: the bars, every link's predicted
//! catenary with its tensions, every knot's plane and reference points, and every vehicle's
//! path with its timing and a verdict per piece. The viewer never computes physics: it draws
//! the scene and sends [`Edit`]s back.
//!
//! # Wire format
//!
//! Every WebSocket message of `GET /api/designs/{id}/live` is one **binary frame**: one byte
//! [`WIRE_VERSION`] followed by the [postcard](https://docs.rs/postcard) encoding of a
//! [`ServerMsg`] (server → viewer) or a [`ClientMsg`] (viewer → server); see [`encode`] and
//! [`decode`]. Postcard writes integers as varints, strings and sequences as a varint length then
//! the bytes or items, enums as a varint variant index then the fields, `Option` as a 0/1 byte
//! then the value, struct fields in declaration order without names, and every `f32` as its
//! four little-endian IEEE-754 bytes. Geometry is therefore sent as packed `f32` arrays
//! (`points`: `x0 y0 z0 x1 y1 z1 …`, metres; `times`: seconds), not as decimal text: a
//! 200-knot scene is a fraction of its JSON size and decodes without parsing numbers. Field
//! order is part of the format: changing it changes [`WIRE_VERSION`].
//!
//! For debugging, the server also accepts a [`ClientMsg`] as a **text frame** holding its JSON
//! (serde's externally tagged form, e.g. `{"Edit":{"seq":1,"base":"…","edit":{"DeleteBar":
//! {"id":"b3"}}}}`); it always answers in binary.
//!
//! # Protocol
//!
//! On connect the server sends [`ServerMsg::Welcome`], then either the whole scene
//! ([`ServerMsg::Scene`], or [`ServerMsg::Invalid`] when the file on disk does not validate)
//! or, when the viewer resumes with the current revision (`?since=<revision>`),
//! [`ServerMsg::UpToDate`]; then [`ServerMsg::Presence`]. Each [`ClientMsg::Edit`] names the
//! revision it was made against (`base`); the server applies it, saves, replans and sends the
//! new scene to every viewer, the sender included, then answers the sender with
//! [`ServerMsg::Applied`] or [`ServerMsg::Refused`]. An edit against a stale revision is
//! rebased when it commutes with the edits made since (they touch different ids, see
//! [`Edit::touches`]), else refused with the reason. Scenes are coalesced per viewer: a slow
//! viewer skips intermediate scenes and gets the latest.
//!
//! A new scene goes to a viewer that holds the scene of the revision just before it as a
//! [`ServerMsg::Patch`]: a [`ScenePatch`] from that revision ([`ScenePatch::base`]) holding
//! the new length of each list of the scene and only its entries that changed, by index (an
//! edit usually changes a small part of the scene; the whole scene of a 200-knot design is
//! about 550 kB). The viewer applies it to its scene ([`ScenePatch::apply`]). Every other
//! viewer gets the whole [`ServerMsg::Scene`]: one that just connected or resumed from an older
//! revision, one that skipped revisions because it was slow, and every viewer after an
//! [`ServerMsg::Invalid`] or [`ServerMsg::Deleted`]. A viewer whose patch does not fit its
//! scene (it should not happen) reconnects without `since` to get the whole scene.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::design::{Bar, Design, DesignErrors, Knot, LearningRecord, Rope, Vehicle};
use crate::learning::{self, LearningError, Measurement, Outcome};
use crate::plan::{KnotPlan, LinkPlan, Plan, VehiclePlan};
use crate::trajectory::{Segment, SegmentKind, Shape};

/// Version byte that starts every binary frame (see the module docs).
pub const WIRE_VERSION: u8 = 4;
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
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenePath {
    /// Vehicle id.
    pub id: String,
    /// Total flight time (s).
    pub duration_s: f32,
    /// Sample times from take-off (s), non-decreasing.
    pub times: Vec<f32>,
    /// Sample positions, packed `x y z` (m): three per entry of `times`.
    pub points: Vec<f32>,
    /// The pieces, in time order.
    pub pieces: Vec<ScenePiece>,
    /// The rope's pull on the vehicle at each sample (N), one per entry of `times`.
    pub rope_force_n: Vec<f32>,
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

/// A problem that makes a design invalid: its JSON path and the reason.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Problem {
    /// JSON path (`knots[3].bar`), empty for the whole document.
    pub path: String,
    /// What is wrong.
    pub reason: String,
}

impl Problem {
    /// The problems of a rejected design.
    pub fn list(errors: &DesignErrors) -> Vec<Problem> {
        errors
            .0
            .iter()
            .map(|e| Problem {
                path: e.path.clone(),
                reason: e.reason.clone(),
            })
            .collect()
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
            .map(|v| SceneViolation {
                code: serde_json::to_value(v.code)
                    .ok()
                    .and_then(|c| c.as_str().map(str::to_owned))
                    .unwrap_or_default(),
                message: v.message.clone(),
                vehicle: v.vehicle.clone(),
                knot: v.knot.clone(),
                link: v.link.clone(),
                t: v.t.map(|t| t as f32),
            })
            .collect();
        let named = |pick: fn(&SceneViolation) -> Option<&String>, id: &str| {
            violations.iter().any(|v| pick(v).is_some_and(|x| x == id))
        };
        let knot_ids: Vec<&str> = plan.knots.iter().map(|k| k.id.as_str()).collect();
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
                    let history = design
                        .knots
                        .iter()
                        .find(|d| d.id == k.id)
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
            times.push((s.t_start + local) as f32);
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

/// The changes from the scene of one revision to the scene of the next: what a viewer holding
/// the scene of `base` needs to hold the scene of `revision` ([`ServerMsg::Patch`]).
///
/// An edit usually changes a small part of a scene (the knots and links of one bar, the paths
/// of the vehicles that tie them), so a patch is a fraction of the whole scene's size. Each
/// list carries its new length and the entries that are new or differ from the base's entry
/// at the same index; the violations and the scalar fields are sent whole.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenePatch {
    /// The revision of the scene this patch applies to.
    pub base: String,
    /// The revision of the scene it gives.
    pub revision: String,
    /// The design's name.
    pub name: String,
    /// Changes of [`Scene::bars`].
    pub bars: ListPatch<SceneBar>,
    /// Changes of [`Scene::knots`].
    pub knots: ListPatch<SceneKnot>,
    /// Changes of [`Scene::links`].
    pub links: ListPatch<SceneLink>,
    /// Changes of [`Scene::ropes`].
    pub ropes: ListPatch<SceneRope>,
    /// Changes of [`Scene::vehicles`].
    pub vehicles: ListPatch<ScenePath>,
    /// True iff the plan has no violation.
    pub feasible: bool,
    /// Every violation, in plan order (few and small: sent whole).
    pub violations: Vec<SceneViolation>,
}

/// How one list of a [`Scene`] changes: its new length and every entry that is new or differs
/// from the base's entry at the same index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ListPatch<T> {
    /// The list's length after the patch; the base's entries past it are dropped.
    pub len: u64,
    /// `(index, entry)` of every changed or new entry, by increasing index.
    pub changed: Vec<(u64, T)>,
}

/// Why a [`ScenePatch`] cannot be applied to a scene.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PatchError {
    /// The patch is made against another revision than the scene's.
    #[error("the patch applies to revision {base}, not to the scene of revision {held}")]
    Base {
        /// The revision the patch applies to.
        base: String,
        /// The revision of the scene it was applied to.
        held: String,
    },
    /// An entry's index is not below the list's new length.
    #[error("{list}[{index}] is out of range: the list has {len} entries after the patch")]
    OutOfRange {
        /// The list (`bars`, `knots`, …).
        list: &'static str,
        /// The entry's index.
        index: u64,
        /// The list's new length.
        len: u64,
    },
    /// The list grows but the patch lacks some of its new entries.
    #[error("the patch makes {list} {len} entries long but does not hold every new entry")]
    Incomplete {
        /// The list (`bars`, `knots`, …).
        list: &'static str,
        /// The list's new length.
        len: u64,
    },
}

impl ScenePatch {
    /// The changes from `old` to `new`; entries are compared with `==`, index by index.
    ///
    /// Cost: linear in the size of both scenes, plus a copy of the changed entries.
    pub fn between(old: &Scene, new: &Scene) -> ScenePatch {
        ScenePatch {
            base: old.revision.clone(),
            revision: new.revision.clone(),
            name: new.name.clone(),
            bars: ListPatch::between(&old.bars, &new.bars),
            knots: ListPatch::between(&old.knots, &new.knots),
            links: ListPatch::between(&old.links, &new.links),
            ropes: ListPatch::between(&old.ropes, &new.ropes),
            vehicles: ListPatch::between(&old.vehicles, &new.vehicles),
            feasible: new.feasible,
            violations: new.violations.clone(),
        }
    }

    /// The scene this patch gives from `base`, which must be the scene of revision
    /// [`ScenePatch::base`]; a patch that does not fit is refused, never half applied.
    ///
    /// Cost: a copy of `base`'s unchanged entries and of the patch's entries.
    pub fn apply(&self, base: &Scene) -> Result<Scene, PatchError> {
        let mut scene = base.clone();
        self.clone().apply_to(&mut scene)?;
        Ok(scene)
    }

    /// Turns `scene`, which must be the scene of revision [`ScenePatch::base`], into the
    /// scene this patch gives, moving the patch's entries in: [`ScenePatch::apply`] without
    /// copying the unchanged entries. A patch that does not fit is refused and `scene` left
    /// as it was. Cost: O(changed entries + list lengths).
    pub fn apply_to(self, scene: &mut Scene) -> Result<(), PatchError> {
        if scene.revision != self.base {
            return Err(PatchError::Base {
                base: self.base,
                held: scene.revision.clone(),
            });
        }
        let lens = (
            self.bars.fits("bars", scene.bars.len())?,
            self.knots.fits("knots", scene.knots.len())?,
            self.links.fits("links", scene.links.len())?,
            self.ropes.fits("ropes", scene.ropes.len())?,
            self.vehicles.fits("vehicles", scene.vehicles.len())?,
        );
        self.bars.move_into(&mut scene.bars, lens.0);
        self.knots.move_into(&mut scene.knots, lens.1);
        self.links.move_into(&mut scene.links, lens.2);
        self.ropes.move_into(&mut scene.ropes, lens.3);
        self.vehicles.move_into(&mut scene.vehicles, lens.4);
        scene.revision = self.revision;
        scene.name = self.name;
        scene.feasible = self.feasible;
        scene.violations = self.violations;
        Ok(())
    }
}

impl<T: Clone + PartialEq> ListPatch<T> {
    /// The changes from `old` to `new`.
    fn between(old: &[T], new: &[T]) -> ListPatch<T> {
        // `usize` is at most 64 bits wide on every target: the casts are exact.
        ListPatch {
            len: new.len() as u64,
            changed: new
                .iter()
                .enumerate()
                .filter(|&(i, entry)| old.get(i) != Some(entry))
                .map(|(i, entry)| (i as u64, entry.clone()))
                .collect(),
        }
    }

    /// The new length if these changes fit a list of `old_len` entries: every index within
    /// the new length, every entry past the old end given. `list` names the list in errors.
    fn fits(&self, list: &'static str, old_len: usize) -> Result<usize, PatchError> {
        let incomplete = || PatchError::Incomplete {
            list,
            len: self.len,
        };
        // Every entry past the base's end must be in the patch: this also bounds what is
        // allocated by the size of the patch, whatever length it claims.
        let len = usize::try_from(self.len)
            .ok()
            .filter(|&len| len <= old_len.saturating_add(self.changed.len()))
            .ok_or_else(incomplete)?;
        let mut given = vec![false; len.saturating_sub(old_len)];
        for (index, _) in &self.changed {
            let i = usize::try_from(*index).ok().filter(|&i| i < len).ok_or(
                PatchError::OutOfRange {
                    list,
                    index: *index,
                    len: self.len,
                },
            )?;
            if let Some(g) = i.checked_sub(old_len).and_then(|j| given.get_mut(j)) {
                *g = true;
            }
        }
        given
            .iter()
            .all(|&g| g)
            .then_some(len)
            .ok_or_else(incomplete)
    }

    /// Moves these changes into `list`, whose new length `len` they were checked to fit
    /// (see [`Self::fits`]).
    fn move_into(self, list: &mut Vec<T>, len: usize) {
        list.truncate(len);
        let mut past: Vec<Option<T>> = Vec::new();
        past.resize_with(len - list.len(), || None);
        let old_len = list.len();
        for (index, entry) in self.changed {
            let Ok(i) = usize::try_from(index) else {
                continue;
            };
            match (
                list.get_mut(i),
                i.checked_sub(old_len).and_then(|j| past.get_mut(j)),
            ) {
                (Some(slot), _) | (None, Some(Some(slot))) => *slot = entry,
                (None, Some(slot)) => *slot = Some(entry),
                (None, None) => {}
            }
        }
        list.extend(past.into_iter().flatten());
    }
}

/// A viewer of a design, as listed in [`ServerMsg::Presence`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Viewer {
    /// Connection id, unique while the server runs.
    pub id: u64,
    /// The name the viewer gave (`?name=`), or `viewer-<id>`.
    pub name: String,
}

/// A message from the server to a viewer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ServerMsg {
    /// First message: who this viewer is and the design's current revision.
    Welcome {
        /// This connection's viewer id.
        viewer: u64,
        /// The design's current revision.
        revision: String,
    },
    /// The whole scene of a revision (replaces any earlier one).
    Scene(Scene),
    /// The design file at `revision` does not validate: no scene until it is fixed.
    Invalid {
        /// The revision on disk.
        revision: String,
        /// Every problem.
        problems: Vec<Problem>,
    },
    /// The viewer resumed at the current revision: its scene is up to date.
    UpToDate {
        /// The current revision.
        revision: String,
    },
    /// Who is viewing the design now.
    Presence {
        /// Every viewer, this one included.
        viewers: Vec<Viewer>,
    },
    /// The edit `seq` of this viewer was applied and saved as `revision`.
    Applied {
        /// The viewer's sequence number of the edit.
        seq: u64,
        /// The revision it produced.
        revision: String,
        /// True if it was made against an older revision and rebased.
        rebased: bool,
    },
    /// The edit `seq` of this viewer was not applied; nothing changed.
    Refused {
        /// The viewer's sequence number of the edit.
        seq: u64,
        /// Why, in one sentence or one line per problem.
        reason: String,
    },
    /// The design file was deleted.
    Deleted,
    /// A message the server could not read; the connection stays open.
    Error {
        /// Stable code (`bad-message`).
        code: String,
        /// What was wrong.
        message: String,
    },
    /// The outcome of a learning step ([`ClientMsg::Preview`], or an [`Edit::Learn`] before
    /// its [`ServerMsg::Applied`]).
    Learned {
        /// The sequence number of the request.
        seq: u64,
        /// What the step gives.
        report: LearnReport,
    },
    /// The server is closing this connection (`rate-limited`, `too-large`, `slow-viewer`,
    /// `shutting-down`).
    Closing {
        /// Stable code.
        code: String,
        /// Why.
        message: String,
    },
    /// The scene of a new revision as changes to the scene of [`ScenePatch::base`], which the
    /// viewer holds (replaces it with [`ScenePatch::apply`]'s result). Last variant: postcard
    /// numbers variants by position.
    Patch(ScenePatch),
}

/// A message from a viewer to the server.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ClientMsg {
    /// Apply `edit` to the design at revision `base`.
    Edit {
        /// The viewer's sequence number, echoed in the answer.
        seq: u64,
        /// The revision the edit was made against.
        base: String,
        /// The change.
        edit: Edit,
    },
    /// Change the name shown to other viewers.
    Name(String),
    /// Work out a learning step on the current design without saving it; answered with
    /// [`ServerMsg::Learned`] or [`ServerMsg::Refused`].
    Preview {
        /// The viewer's sequence number, echoed in the answer.
        seq: u64,
        /// The measured trial.
        trial: LearnTrial,
    },
}

/// The errors measured after a trial of one knot, and the step to take (§IV, eq. 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnTrial {
    /// Knot id.
    pub knot: String,
    /// Measured rope-length error Δl of the link before the knot (m, measured − designed).
    pub length_error_m: f64,
    /// Measured lateral error Δy of the knot along its bar (m).
    pub lateral_error_m: f64,
    /// Step size σ (dimensionless, [`learning::DEFAULT_STEP`] by default).
    pub step: f64,
}

impl LearnTrial {
    /// The learning step for this trial on `design` (nothing is changed).
    ///
    /// Cost: about fifty runs of the knot model.
    pub fn outcome(&self, design: &Design) -> Result<Outcome, EditError> {
        let measured = Measurement {
            length_error_m: self.length_error_m,
            lateral_error_m: self.lateral_error_m,
        };
        Ok(learning::step(design, &self.knot, measured, self.step)?)
    }
}

/// What a learning step gives, as sent to the viewer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnReport {
    /// Knot id.
    pub knot: String,
    /// The measured rope-length error (m).
    pub length_error_m: f64,
    /// The measured lateral error (m).
    pub lateral_error_m: f64,
    /// Parameters [α0 (m), α1 (N), α2 (N)] the trial was flown with.
    pub alpha_before: [f64; 3],
    /// The updated parameters [α0 (m), α1 (N), α2 (N)].
    pub alpha_after: [f64; 3],
    /// The rope-length error the model predicts for the next trial (m).
    pub predicted_length_error_m: f64,
    /// The lateral error the model predicts for the next trial (m).
    pub predicted_lateral_error_m: f64,
    /// The step size σ used.
    pub step: f64,
    /// The parameters held at a bound (`"alpha[1]"`, …).
    pub clamped: Vec<String>,
    /// This error over the previous iteration's, when the knot has a history.
    pub error_growth: Option<f64>,
    /// Whether the step was saved into the design.
    pub saved: bool,
}

impl LearnReport {
    /// The report of `outcome`, saved or not.
    pub fn of(outcome: &Outcome, saved: bool) -> LearnReport {
        LearnReport {
            knot: outcome.knot.clone(),
            length_error_m: outcome.measured.length_error_m,
            lateral_error_m: outcome.measured.lateral_error_m,
            alpha_before: outcome.alpha_before,
            alpha_after: outcome.alpha_after,
            predicted_length_error_m: outcome.predicted.length_error_m,
            predicted_lateral_error_m: outcome.predicted.lateral_error_m,
            step: outcome.step,
            clamped: outcome.clamped.iter().map(|&c| c.to_owned()).collect(),
            error_growth: outcome.error_growth,
            saved,
        }
    }
}

/// A vehicle to add (every field of the design's vehicle, the optional ones as `Option`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleSpec {
    /// Unique vehicle id.
    pub id: String,
    /// Mass including spool and rope (kg).
    pub mass_kg: f64,
    /// Minimum collective thrust (N).
    pub thrust_min_n: f64,
    /// Maximum collective thrust (N).
    pub thrust_max_n: f64,
    /// Maximum body rate (rad/s).
    pub body_rate_max: f64,
    /// Maximum speed (m/s).
    pub speed_max: f64,
    /// Rope on the spool (m).
    pub spool_m: f64,
    /// Take-off and landing position (m).
    pub home: [f64; 3],
    /// Minimum distance to any other vehicle (m).
    pub separation_m: f64,
    /// Heading slew-rate limit (rad/s), if not the default.
    pub yaw_rate_max: Option<f64>,
}

/// One change a viewer makes to a design. Lengths in metres, points in world coordinates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Edit {
    /// Add a bar.
    AddBar(Bar),
    /// Move a bar's two ends.
    MoveBar {
        /// Bar id.
        id: String,
        /// New axis start (m).
        from: [f64; 3],
        /// New axis end (m).
        to: [f64; 3],
    },
    /// Delete a bar (refused while knots are on it).
    DeleteBar {
        /// Bar id.
        id: String,
    },
    /// Place a new knot on a bar.
    PlaceKnot {
        /// New knot id.
        id: String,
        /// The bar.
        bar: String,
        /// Distance along the bar from its `from` end (m).
        at_m: f64,
        /// Knot type.
        kind: String,
    },
    /// Move a knot along its bar or to another bar.
    MoveKnot {
        /// Knot id.
        id: String,
        /// The bar it is now on.
        bar: String,
        /// Distance along that bar (m).
        at_m: f64,
    },
    /// Change a knot's type (`pdata` only for `custom`).
    RetypeKnot {
        /// Knot id.
        id: String,
        /// New type.
        kind: String,
        /// P-data rows for a `custom` knot.
        pdata: Option<Vec<Vec<i64>>>,
    },
    /// Change the rope length of the link of `rope` that ends at knot `to`.
    SetLinkLength {
        /// Rope id.
        rope: String,
        /// The knot the link ends at.
        to: String,
        /// New length (m).
        length_m: f64,
    },
    /// Add a rope.
    AddRope(Rope),
    /// Add a vehicle.
    AddVehicle(VehicleSpec),
    /// Give a rope to another vehicle. The rope keeps its place in the design order, so the
    /// new vehicle lays it where it stands among its own ropes.
    SetRopeVehicle {
        /// Rope id.
        rope: String,
        /// The vehicle that lays it now (refused if it is not; needed for rebasing, since
        /// the old vehicle's rope order changes too).
        from: String,
        /// The vehicle that lays it after the edit.
        to: String,
    },
    /// Change the order in which a vehicle ties its knots: move a rope to place `index`
    /// (0 = laid first) among the ropes of its vehicle, which lays its ropes in design order.
    /// The order of the links within a rope is its geometry (each link starts where the
    /// previous one ends), so it is not reordered.
    MoveRope {
        /// Rope id.
        rope: String,
        /// The rope's vehicle (refused if it is not the rope's).
        vehicle: String,
        /// New place among that vehicle's ropes.
        index: u32,
    },
    /// One learning step for a knot from a measured trial ([`learning::step`]): the knot's α
    /// becomes the updated one and the trial is appended to its learning history.
    Learn(LearnTrial),
    /// Undo the last live edit of this design.
    Undo,
    /// Redo the last undone edit.
    Redo,
}

/// Why an edit cannot be applied.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EditError {
    /// The edit names something the design does not have.
    #[error("unknown {what} \"{id}\"")]
    Unknown {
        /// `bar`, `knot`, `rope` or `link`.
        what: &'static str,
        /// The id it names.
        id: String,
    },
    /// The edit adds something whose id is taken.
    #[error("a {what} \"{id}\" already exists")]
    Duplicate {
        /// `bar`, `knot`, `rope` or `vehicle`.
        what: &'static str,
        /// The id.
        id: String,
    },
    /// The edited design does not validate.
    #[error("the edit makes the design invalid:\n{0}")]
    Invalid(DesignErrors),
    /// Undo and redo act on the edit history, not on a design.
    #[error("undo and redo act on the history of the design, not on its content")]
    History,
    /// The edit expects the design to be otherwise than it is (the reason).
    #[error("{0}")]
    Mismatch(String),
    /// The learning step cannot be taken.
    #[error("the learning step cannot be taken: {0}")]
    Learning(#[from] LearningError),
}

/// What an edit reads or writes, for deciding whether two edits commute.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Touch {
    /// A bar, by id.
    Bar(String),
    /// A knot, by id.
    Knot(String),
    /// A rope, by id.
    Rope(String),
    /// A vehicle, by id.
    Vehicle(String),
    /// The whole design (undo, redo, a save from outside the live session).
    All,
}

impl Touch {
    /// Whether two touches may refer to the same element.
    pub fn overlaps(&self, other: &Touch) -> bool {
        matches!((self, other), (Touch::All, _) | (_, Touch::All)) || self == other
    }
}

impl Edit {
    /// Every element this edit reads or writes. Two edits commute (either order gives the same
    /// design) when no touch of one overlaps a touch of the other.
    pub fn touches(&self) -> Vec<Touch> {
        match self {
            Edit::AddBar(b) => vec![Touch::Bar(b.id.clone())],
            Edit::MoveBar { id, .. } | Edit::DeleteBar { id } => vec![Touch::Bar(id.clone())],
            Edit::PlaceKnot { id, bar, .. } | Edit::MoveKnot { id, bar, .. } => {
                vec![Touch::Knot(id.clone()), Touch::Bar(bar.clone())]
            }
            Edit::RetypeKnot { id, .. } => vec![Touch::Knot(id.clone())],
            Edit::SetLinkLength { rope, to, .. } => {
                vec![Touch::Rope(rope.clone()), Touch::Knot(to.clone())]
            }
            Edit::AddRope(r) => {
                let mut t = vec![
                    Touch::Rope(r.id.clone()),
                    Touch::Vehicle(r.vehicle.clone()),
                    Touch::Knot(r.start.clone()),
                ];
                t.extend(r.links.iter().map(|l| Touch::Knot(l.to.clone())));
                t
            }
            Edit::AddVehicle(v) => vec![Touch::Vehicle(v.id.clone())],
            Edit::SetRopeVehicle { rope, from, to } => vec![
                Touch::Rope(rope.clone()),
                Touch::Vehicle(from.clone()),
                Touch::Vehicle(to.clone()),
            ],
            Edit::MoveRope { rope, vehicle, .. } => {
                vec![Touch::Rope(rope.clone()), Touch::Vehicle(vehicle.clone())]
            }
            // It writes the knot's α and history only; the measurement is applied to the
            // design as it is when the step arrives.
            Edit::Learn(t) => vec![Touch::Knot(t.knot.clone())],
            Edit::Undo | Edit::Redo => vec![Touch::All],
        }
    }

    /// Applies the edit to `design` and validates the result; on error `design` may be
    /// partly changed, so apply to a copy.
    pub fn apply(&self, design: &mut Design) -> Result<(), EditError> {
        self.apply_learning(design).map(drop)
    }

    /// [`Edit::apply`], also returning the outcome of an [`Edit::Learn`].
    pub fn apply_learning(&self, design: &mut Design) -> Result<Option<Outcome>, EditError> {
        let mut learned = None;
        match self {
            Edit::AddBar(b) => {
                fresh("bar", &b.id, design.bars.iter().map(|x| &x.id))?;
                design.bars.push(b.clone());
            }
            Edit::MoveBar { id, from, to } => {
                let bar = find_mut("bar", id, &mut design.bars, |b| &b.id)?;
                bar.from = *from;
                bar.to = *to;
            }
            Edit::DeleteBar { id } => {
                find_mut("bar", id, &mut design.bars, |b| &b.id)?;
                design.bars.retain(|b| &b.id != id);
            }
            Edit::PlaceKnot {
                id,
                bar,
                at_m,
                kind,
            } => {
                fresh("knot", id, design.knots.iter().map(|x| &x.id))?;
                design
                    .knots
                    .push(Knot::new(id.clone(), bar.clone(), *at_m, kind.clone()));
            }
            Edit::MoveKnot { id, bar, at_m } => {
                let knot = find_mut("knot", id, &mut design.knots, |k| &k.id)?;
                knot.bar = bar.clone();
                knot.at_m = *at_m;
            }
            Edit::RetypeKnot { id, kind, pdata } => {
                let knot = find_mut("knot", id, &mut design.knots, |k| &k.id)?;
                knot.kind = kind.clone();
                knot.pdata = pdata.clone();
            }
            Edit::SetLinkLength { rope, to, length_m } => {
                let r = find_mut("rope", rope, &mut design.ropes, |r| &r.id)?;
                let link =
                    r.links
                        .iter_mut()
                        .find(|l| &l.to == to)
                        .ok_or_else(|| EditError::Unknown {
                            what: "link",
                            id: format!("{rope}->{to}"),
                        })?;
                link.length_m = *length_m;
            }
            Edit::AddRope(r) => {
                fresh("rope", &r.id, design.ropes.iter().map(|x| &x.id))?;
                design.ropes.push(r.clone());
            }
            Edit::AddVehicle(v) => {
                fresh("vehicle", &v.id, design.vehicles.iter().map(|x| &x.id))?;
                design.vehicles.push(Vehicle {
                    id: v.id.clone(),
                    mass_kg: v.mass_kg,
                    thrust_min_n: v.thrust_min_n,
                    thrust_max_n: v.thrust_max_n,
                    body_rate_max: v.body_rate_max,
                    speed_max: v.speed_max,
                    spool_m: v.spool_m,
                    home: v.home,
                    separation_m: v.separation_m,
                    yaw_rate_max: v.yaw_rate_max,
                });
            }
            Edit::SetRopeVehicle { rope, from, to } => {
                if !design.vehicles.iter().any(|v| &v.id == to) {
                    return Err(EditError::Unknown {
                        what: "vehicle",
                        id: to.clone(),
                    });
                }
                let r = find_mut("rope", rope, &mut design.ropes, |r| &r.id)?;
                if &r.vehicle != from {
                    return Err(EditError::Mismatch(format!(
                        "rope \"{rope}\" is laid by vehicle \"{}\", not \"{from}\"",
                        r.vehicle
                    )));
                }
                r.vehicle = to.clone();
            }
            Edit::MoveRope {
                rope,
                vehicle,
                index,
            } => move_rope(design, rope, vehicle, *index)?,
            Edit::Learn(t) => {
                let outcome = t.outcome(design)?;
                learning::apply(design, &outcome)?;
                learned = Some(outcome);
            }
            Edit::Undo | Edit::Redo => return Err(EditError::History),
        }
        design.validate().map_err(EditError::Invalid)?;
        Ok(learned)
    }
}

/// Moves rope `rope` of `vehicle` to place `index` among that vehicle's ropes.
fn move_rope(design: &mut Design, rope: &str, vehicle: &str, index: u32) -> Result<(), EditError> {
    let at = design
        .ropes
        .iter()
        .position(|r| r.id == rope)
        .ok_or_else(|| EditError::Unknown {
            what: "rope",
            id: rope.to_owned(),
        })?;
    if design.ropes[at].vehicle != vehicle {
        return Err(EditError::Mismatch(format!(
            "rope \"{rope}\" is laid by vehicle \"{}\", not \"{vehicle}\"",
            design.ropes[at].vehicle
        )));
    }
    let moved = design.ropes.remove(at);
    let siblings: Vec<usize> = (0..design.ropes.len())
        .filter(|&i| design.ropes[i].vehicle == vehicle)
        .collect();
    let index = usize::try_from(index).unwrap_or(usize::MAX);
    let to = match (siblings.get(index), siblings.last()) {
        (Some(&i), _) => i,
        (None, Some(&last)) if index == siblings.len() => last + 1,
        (None, None) if index == 0 => at,
        _ => {
            return Err(EditError::Mismatch(format!(
                "vehicle \"{vehicle}\" lays {} ropes: place {index} is out of range",
                siblings.len() + 1
            )));
        }
    };
    design.ropes.insert(to, moved);
    Ok(())
}

/// Refuses an id already in use.
fn fresh<'a>(
    what: &'static str,
    id: &str,
    mut ids: impl Iterator<Item = &'a String>,
) -> Result<(), EditError> {
    if ids.any(|x| x == id) {
        Err(EditError::Duplicate {
            what,
            id: id.to_owned(),
        })
    } else {
        Ok(())
    }
}

/// The element with id `id`, or an [`EditError::Unknown`].
fn find_mut<'a, T>(
    what: &'static str,
    id: &str,
    items: &'a mut [T],
    key: impl Fn(&T) -> &String,
) -> Result<&'a mut T, EditError> {
    items
        .iter_mut()
        .find(|x| key(x) == id)
        .ok_or_else(|| EditError::Unknown {
            what,
            id: id.to_owned(),
        })
}

/// Why a frame cannot be encoded or decoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    /// An empty frame.
    #[error("empty frame")]
    Empty,
    /// The first byte is not [`WIRE_VERSION`].
    #[error("wire version {found} is not the supported version {WIRE_VERSION}")]
    Version {
        /// The version byte found.
        found: u8,
    },
    /// The body is not a valid postcard encoding of the expected message.
    #[error("malformed message: {0}")]
    Postcard(String),
}

/// Encodes a message as one binary frame: [`WIRE_VERSION`] then postcard.
pub fn encode<T: Serialize>(msg: &T) -> Result<Vec<u8>, WireError> {
    postcard::to_extend(msg, vec![WIRE_VERSION]).map_err(|e| WireError::Postcard(e.to_string()))
}

/// Decodes one binary frame made by [`encode`].
pub fn decode<T: DeserializeOwned>(frame: &[u8]) -> Result<T, WireError> {
    match frame.split_first() {
        None => Err(WireError::Empty),
        Some((&WIRE_VERSION, body)) => {
            postcard::from_bytes(body).map_err(|e| WireError::Postcard(e.to_string()))
        }
        Some((&found, _)) => Err(WireError::Version { found }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn design() -> Design {
        let text = include_str!("../../designs/munter-hitch-experiment.json");
        Design::from_json(text).unwrap()
    }

    #[test]
    fn scene_round_trips_through_the_wire() {
        let d = design();
        let plan = crate::plan(&d).unwrap();
        let scene = Scene::build("rev1", &d, &plan);
        assert_eq!(scene.bars.len(), 2);
        assert_eq!(scene.links.len(), 1);
        let path = &scene.vehicles[0];
        assert_eq!(path.points.len(), path.times.len() * 3);
        assert_eq!(path.rope_force_n.len(), path.times.len());
        assert!(path.times.windows(2).all(|w| w[0] <= w[1]));
        let msg = ServerMsg::Scene(scene);
        let frame = encode(&msg).unwrap();
        assert_eq!(frame[0], WIRE_VERSION);
        assert_eq!(decode::<ServerMsg>(&frame).unwrap(), msg);
    }

    #[test]
    fn decode_refuses_bad_frames() {
        assert_eq!(decode::<ClientMsg>(&[]), Err(WireError::Empty));
        assert_eq!(
            decode::<ClientMsg>(&[9, 0]),
            Err(WireError::Version { found: 9 })
        );
        assert!(matches!(
            decode::<ClientMsg>(&[WIRE_VERSION, 0xff, 0xff]),
            Err(WireError::Postcard(_))
        ));
    }

    #[test]
    fn edits_apply_and_validate() {
        let mut d = design();
        Edit::SetLinkLength {
            rope: "r1".into(),
            to: "k1".into(),
            length_m: 6.5,
        }
        .apply(&mut d)
        .unwrap();
        assert_eq!(d.ropes[0].links[0].length_m, 6.5);
        let bad = Edit::DeleteBar { id: "b1".into() }.apply(&mut d.clone());
        assert!(matches!(bad, Err(EditError::Invalid(_))), "{bad:?}");
        let unknown = Edit::MoveKnot {
            id: "nope".into(),
            bar: "b0".into(),
            at_m: 0.5,
        }
        .apply(&mut d.clone());
        assert!(matches!(
            unknown,
            Err(EditError::Unknown { what: "knot", .. })
        ));
        let dup = Edit::PlaceKnot {
            id: "k0".into(),
            bar: "b0".into(),
            at_m: 0.5,
            kind: "over-bar".into(),
        }
        .apply(&mut d.clone());
        assert!(matches!(dup, Err(EditError::Duplicate { .. })));
    }

    #[test]
    fn touches_decide_commutation() {
        let a = Edit::MoveBar {
            id: "b0".into(),
            from: [0.0; 3],
            to: [1.0; 3],
        };
        let b = Edit::RetypeKnot {
            id: "k1".into(),
            kind: "half-hitch".into(),
            pdata: None,
        };
        let c = Edit::MoveKnot {
            id: "k0".into(),
            bar: "b0".into(),
            at_m: 0.2,
        };
        let overlap = |x: &Edit, y: &Edit| {
            x.touches()
                .iter()
                .any(|t| y.touches().iter().any(|u| t.overlaps(u)))
        };
        assert!(!overlap(&a, &b));
        assert!(overlap(&a, &c));
        assert!(overlap(&Edit::Undo, &b));
    }

    fn canopy() -> Design {
        Design::from_json(include_str!("../../designs/canopy.json")).unwrap()
    }

    fn rope_order(d: &Design) -> Vec<(&str, &str)> {
        d.ropes
            .iter()
            .map(|r| (r.id.as_str(), r.vehicle.as_str()))
            .collect()
    }

    #[test]
    fn a_rope_changes_vehicle_and_place() {
        let mut d = canopy();
        let to_q1 = Edit::SetRopeVehicle {
            rope: "east".into(),
            from: "q2".into(),
            to: "q1".into(),
        };
        to_q1.apply(&mut d).unwrap();
        assert_eq!(rope_order(&d), [("west", "q1"), ("east", "q1")]);
        // East is now laid first by q1.
        Edit::MoveRope {
            rope: "east".into(),
            vehicle: "q1".into(),
            index: 0,
        }
        .apply(&mut d)
        .unwrap();
        assert_eq!(rope_order(&d), [("east", "q1"), ("west", "q1")]);
        // And last again.
        Edit::MoveRope {
            rope: "east".into(),
            vehicle: "q1".into(),
            index: 1,
        }
        .apply(&mut d)
        .unwrap();
        assert_eq!(rope_order(&d), [("west", "q1"), ("east", "q1")]);
        let plan = crate::plan(&d).unwrap();
        let scene = Scene::build("r", &d, &plan);
        assert_eq!(scene.ropes[1].vehicle, "q1");
        assert_eq!(scene.ropes[1].knots, ["n8", "s7", "n6"]);
    }

    #[test]
    fn rope_edits_refuse_what_does_not_fit() {
        let d = canopy();
        let wrong_from = Edit::SetRopeVehicle {
            rope: "east".into(),
            from: "q1".into(),
            to: "q1".into(),
        }
        .apply(&mut d.clone());
        assert!(
            matches!(&wrong_from, Err(EditError::Mismatch(m)) if m.contains("\"q2\"")),
            "{wrong_from:?}"
        );
        let no_vehicle = Edit::SetRopeVehicle {
            rope: "east".into(),
            from: "q2".into(),
            to: "q9".into(),
        }
        .apply(&mut d.clone());
        assert!(matches!(
            no_vehicle,
            Err(EditError::Unknown {
                what: "vehicle",
                ..
            })
        ));
        let out_of_range = Edit::MoveRope {
            rope: "west".into(),
            vehicle: "q1".into(),
            index: 2,
        }
        .apply(&mut d.clone());
        assert!(
            matches!(&out_of_range, Err(EditError::Mismatch(m)) if m.contains("out of range")),
            "{out_of_range:?}"
        );
        let unknown = Edit::MoveRope {
            rope: "north".into(),
            vehicle: "q1".into(),
            index: 0,
        }
        .apply(&mut d.clone());
        assert!(matches!(
            unknown,
            Err(EditError::Unknown { what: "rope", .. })
        ));
        // A vehicle's only rope stays where it is.
        let mut same = d.clone();
        Edit::MoveRope {
            rope: "east".into(),
            vehicle: "q2".into(),
            index: 0,
        }
        .apply(&mut same)
        .unwrap();
        assert_eq!(same, d);
    }

    #[test]
    fn rope_edits_conflict_with_edits_of_either_vehicle() {
        let reassign = Edit::SetRopeVehicle {
            rope: "east".into(),
            from: "q2".into(),
            to: "q1".into(),
        };
        let reorder_q1 = Edit::MoveRope {
            rope: "west".into(),
            vehicle: "q1".into(),
            index: 0,
        };
        let reorder_q3 = Edit::MoveRope {
            rope: "south".into(),
            vehicle: "q3".into(),
            index: 0,
        };
        let overlap = |x: &Edit, y: &Edit| {
            x.touches()
                .iter()
                .any(|t| y.touches().iter().any(|u| t.overlaps(u)))
        };
        assert!(overlap(&reassign, &reorder_q1));
        assert!(!overlap(&reassign, &reorder_q3));
        let learn = Edit::Learn(LearnTrial {
            knot: "n2".into(),
            length_error_m: 0.0,
            lateral_error_m: 0.0,
            step: 1.0,
        });
        assert!(!overlap(&learn, &reassign));
    }

    #[test]
    fn a_learning_step_is_saved_into_the_knot() {
        let mut d = design();
        let trial = LearnTrial {
            knot: "k1".into(),
            length_error_m: 0.05,
            lateral_error_m: -0.02,
            step: learning::DEFAULT_STEP,
        };
        let outcome = Edit::Learn(trial.clone())
            .apply_learning(&mut d)
            .unwrap()
            .expect("a learning step has an outcome");
        let knot = d.knots.iter().find(|k| k.id == "k1").unwrap();
        assert_eq!(knot.alpha, Some(outcome.alpha_after));
        let history = knot.learning.as_ref().unwrap();
        assert_eq!(history.len(), 1);
        assert_eq!(history[0].length_error_m, 0.05);
        let report = LearnReport::of(&outcome, true);
        assert_eq!(report.alpha_after, outcome.alpha_after);
        let plan = crate::plan(&d).unwrap();
        let scene = Scene::build("r", &d, &plan);
        let k1 = scene.knots.iter().find(|k| k.id == "k1").unwrap();
        assert_eq!(k1.learning, *history);
        assert_eq!(k1.alpha, outcome.alpha_after.map(|a| a as f32));
        let bad = Edit::Learn(LearnTrial {
            length_error_m: f64::NAN,
            ..trial
        })
        .apply(&mut d.clone());
        assert!(matches!(&bad, Err(EditError::Learning(_))), "{bad:?}");
    }

    #[test]
    fn client_messages_read_as_json_too() {
        let text = r#"{"Edit":{"seq":1,"base":"r","edit":{"DeleteBar":{"id":"b3"}}}}"#;
        let msg: ClientMsg = serde_json::from_str(text).unwrap();
        assert_eq!(
            msg,
            ClientMsg::Edit {
                seq: 1,
                base: "r".into(),
                edit: Edit::DeleteBar { id: "b3".into() }
            }
        );
        let frame = encode(&msg).unwrap();
        assert_eq!(decode::<ClientMsg>(&frame).unwrap(), msg);
    }

    /// The scene of `d` planned, at revision `revision`.
    fn planned(d: &Design, revision: &str) -> Scene {
        Scene::build(revision, d, &crate::plan(d).unwrap())
    }

    /// Makes `list` `len` entries long (new entries copy earlier ones, so they equal some
    /// other index's entry) and changes the entries at `changes` (modulo the length) with
    /// `change`.
    fn reshape<T: Clone>(list: &mut Vec<T>, len: usize, changes: &[usize], change: fn(&mut T)) {
        let source = list.clone();
        if source.is_empty() {
            return;
        }
        *list = (0..len).map(|i| source[i % source.len()].clone()).collect();
        for &c in changes {
            if !list.is_empty() {
                let i = c % list.len();
                change(&mut list[i]);
            }
        }
    }

    /// How one scene differs from a real one: per list (bars, knots, links, ropes, vehicles,
    /// violations), a new length and the indices of the entries changed.
    type Shape = [(usize, Vec<usize>); 6];

    fn reshaped(base: &Scene, tag: &str, shape: &Shape, flip: bool) -> Scene {
        let mut s = base.clone();
        s.revision = format!("{}-{tag}", base.revision);
        if flip {
            s.name.push('!');
            s.feasible = !s.feasible;
        }
        let [bars, knots, links, ropes, vehicles, violations] = shape;
        reshape(&mut s.bars, bars.0, &bars.1, |b| b.radius_m += 0.01);
        reshape(&mut s.knots, knots.0, &knots.1, |k| k.ok = !k.ok);
        reshape(&mut s.links, links.0, &links.1, |l| l.length_m += 0.5);
        reshape(&mut s.ropes, ropes.0, &ropes.1, |r| {
            r.knots.push("x".into())
        });
        reshape(&mut s.vehicles, vehicles.0, &vehicles.1, |v| {
            v.times.push(v.duration_s);
            v.points.extend([0.0; 3]);
        });
        let violation = SceneViolation {
            code: "c".into(),
            message: "m".into(),
            vehicle: None,
            knot: Some("k".into()),
            link: None,
            t: Some(1.5),
        };
        s.violations = vec![violation; violations.0];
        reshape(&mut s.violations, violations.0, &violations.1, |v| {
            v.t = v.t.map(|t| t + 1.0)
        });
        s
    }

    fn shape() -> impl proptest::strategy::Strategy<Value = Shape> {
        let list = || (0usize..12, proptest::collection::vec(0usize..64, 0..4));
        [list(), list(), list(), list(), list(), list()]
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]

        /// Lists growing, shrinking and changing in place, both ways.
        #[test]
        fn a_patch_gives_the_new_scene(
            from in shape(),
            to in shape(),
            flip in proptest::prelude::any::<bool>(),
        ) {
            let base = planned(&canopy(), "r");
            let a = reshaped(&base, "a", &from, false);
            let b = reshaped(&base, "b", &to, flip);
            let patch = ScenePatch::between(&a, &b);
            proptest::prop_assert_eq!(patch.apply(&a), Ok(b.clone()));
            let back = ScenePatch::between(&b, &a);
            proptest::prop_assert_eq!(back.apply(&b), Ok(a.clone()));
            // Through the wire too.
            let frame = encode(&ServerMsg::Patch(patch.clone())).unwrap();
            proptest::prop_assert_eq!(decode::<ServerMsg>(&frame), Ok(ServerMsg::Patch(patch)));
        }
    }

    #[test]
    fn a_patch_between_equal_scenes_holds_no_entry() {
        let a = planned(&canopy(), "r");
        let mut b = a.clone();
        b.revision = "r2".into();
        let patch = ScenePatch::between(&a, &b);
        let lists = [
            patch.bars.changed.len(),
            patch.knots.changed.len(),
            patch.links.changed.len(),
            patch.ropes.changed.len(),
            patch.vehicles.changed.len(),
        ];
        assert_eq!(lists, [0; 5]);
        assert_eq!(patch.apply(&a), Ok(b));
        // Emptied and refilled.
        let empty = Scene {
            bars: vec![],
            knots: vec![],
            links: vec![],
            ropes: vec![],
            vehicles: vec![],
            violations: vec![],
            ..a.clone()
        };
        assert_eq!(ScenePatch::between(&a, &empty).apply(&a), Ok(empty.clone()));
        assert_eq!(ScenePatch::between(&empty, &a).apply(&empty), Ok(a));
    }

    #[test]
    fn a_patch_that_does_not_fit_is_refused() {
        let a = planned(&canopy(), "r1");
        let mut b = a.clone();
        b.revision = "r2".into();
        b.knots[2].ok = !b.knots[2].ok;
        let patch = ScenePatch::between(&a, &b);
        assert_eq!(
            patch.apply(&b),
            Err(PatchError::Base {
                base: "r1".into(),
                held: "r2".into()
            })
        );
        let mut far = patch.clone();
        far.knots.changed[0].0 = u64::MAX;
        assert!(matches!(
            far.apply(&a),
            Err(PatchError::OutOfRange {
                list: "knots",
                index: u64::MAX,
                ..
            })
        ));
        let mut past = patch.clone();
        past.knots.changed[0].0 = past.knots.len;
        assert!(matches!(
            past.apply(&a),
            Err(PatchError::OutOfRange { list: "knots", .. })
        ));
        // A length the entries do not fill, however large.
        for len in [a.knots.len() as u64 + 2, u64::MAX] {
            let mut long = patch.clone();
            long.knots.len = len;
            assert_eq!(
                long.apply(&a),
                Err(PatchError::Incomplete { list: "knots", len })
            );
        }
        // Growing by one entry with some other index changed instead.
        let mut gap = patch.clone();
        gap.knots.len += 1;
        assert!(matches!(gap.apply(&a), Err(PatchError::Incomplete { .. })));
        // Refused in place: nothing of the scene changes, not even the lists that fit.
        let mut late = patch.clone();
        late.vehicles.len = u64::MAX;
        let mut held = a.clone();
        assert!(late.apply_to(&mut held).is_err());
        assert_eq!(held, a);
        patch.apply_to(&mut held).expect("the patch fits");
        assert_eq!(held, b);
    }
}
