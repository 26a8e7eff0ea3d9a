//! From a design to a plan: every knot laid out and realised, every link's catenary, every
//! vehicle's timed trajectory, and the feasibility verdicts.

use std::collections::HashMap;
use std::f64::consts::PI;

use nalgebra::{Point3, Vector3};
use schemars::JsonSchema;
use serde::Serialize;

use crate::catenary;
use crate::clearance::{self, Footprint, KNOT_ZONE, Obstacles, Seen, Track};
use crate::cross::CrossArc;
use crate::design::{Bar, Design, DesignErrors, Knot};
use crate::feasibility::{Code, Feasibility, Violation};
use crate::flight::{FlightBuilder, at_rest};
use crate::knots;
use crate::pdata::{CrossMove, PData};
use crate::plane::KnotPlane;
use crate::policy::{self, Layout, RealizeError};
use crate::primitive::Primitive;
use crate::schedule::{self, Delay, Holds};
use crate::topology::pdata_from_path;
use crate::trajectory::{Role, RopeForce, SegmentKind, Shape, Trajectory};

/// Angle trimmed from each end of a cross arc (rad): the arcs are entered and left through
/// minimum-jerk joins (§III-B) so the path stays continuous up to acceleration.
pub const ARC_TRIM: f64 = 0.3;
/// Time to come to rest after a knot's last arc, and to reach the first arc from rest (s):
/// the long moves between knots are then rest-to-rest, straight and monotone in duration.
const SETTLE_TIME: f64 = 0.6;
/// How far the vehicle leaves a finished knot in its plane, in distances of the last point
/// from the knot.
const EXIT_CLEARANCES: f64 = 1.5;
/// Height above home the vehicle returns to before landing (m).
const LANDING_HEIGHT_M: f64 = 1.0;
/// Points per link catenary in the plan.
pub const CATENARY_POINTS: usize = 33;
/// Samples per cross arc and per join in the knot topology proof.
const PROOF_SAMPLES: usize = 24;

/// The plan of a design: what to fly, what the ropes will look like, and whether it works.
#[derive(Debug, Clone, Serialize)]
pub struct Plan {
    /// The design's name.
    pub name: String,
    /// Every knot of the design, in design order.
    pub knots: Vec<KnotPlan>,
    /// Every link, rope by rope in laying order.
    pub links: Vec<LinkPlan>,
    /// Every vehicle's timed trajectory.
    pub vehicles: Vec<VehiclePlan>,
    /// The verdicts.
    pub feasibility: Feasibility,
    /// Each vehicle's sampled positions, kept for the separation schedule.
    #[serde(skip)]
    pub(crate) tracks: Vec<Track>,
}

/// A knot's topology, plane, points and visiting order.
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct KnotPlan {
    /// Knot id.
    pub id: String,
    /// Knot type.
    #[serde(rename = "type")]
    pub kind: String,
    /// The bar it is tied on.
    pub bar: String,
    /// The rope that ties it, if any.
    pub rope: Option<String>,
    /// The vehicle that ties it, if any.
    pub vehicle: Option<String>,
    /// P-data (absent for an anchor).
    pub pdata: Option<PData>,
    /// Cross moves in order.
    pub cross_moves: Vec<CrossMove>,
    /// The knot plane (absent when undefined).
    pub plane: Option<KnotPlane>,
    /// The reference points N, SW, SE and S at clearance d from bar and rope (m).
    pub points: Option<KnotPoints>,
    /// Regions visited in order (`"S"`, `"N"`, …): the first is the arrival point.
    pub visits: Vec<&'static str>,
    /// The visited points (m): visit `i + 1` ends cross move `i`.
    pub visit_points: Vec<[f64; 3]>,
    /// Clearance d (m).
    pub clearance_m: f64,
    /// Arc speed (m/s).
    pub arc_speed: f64,
    /// Trajectory parameters [α0 (m), α1 (N), α2 (N)] in use.
    pub alpha: [f64; 3],
    /// When the vehicle starts and ends its cross arcs (s), if it ties the knot.
    pub window: Option<[f64; 2]>,
}

/// The reference points of a knot plane (Fig. 3), in metres.
#[derive(Debug, Clone, Copy, Serialize, JsonSchema)]
#[allow(non_snake_case)]
pub struct KnotPoints {
    /// Above the bar, on the approach line.
    pub N: [f64; 3],
    /// Below the bar, left of the standing part.
    pub SW: [f64; 3],
    /// Below the bar, right of the standing part.
    pub SE: [f64; 3],
    /// The arrival point on the standing part.
    pub S: [f64; 3],
}

/// A link's rope: its ends, its length and its predicted catenary.
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct LinkPlan {
    /// `"<from>-><to>"`.
    pub id: String,
    /// The rope it belongs to.
    pub rope: String,
    /// The vehicle laying it.
    pub vehicle: String,
    /// Start knot id.
    pub from: String,
    /// End knot id.
    pub to: String,
    /// Rope length (m).
    pub length: f64,
    /// Straight distance between the knots (m).
    pub chord: f64,
    /// The predicted shape and tensions (absent when the rope cannot span the chord).
    pub catenary: Option<CatenaryPlan>,
    /// When the link is complete: the end of its knot's last arc (s), if flown.
    pub t_done: Option<f64>,
}

/// A link's catenary (§IV-B, eq. 5-6).
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct CatenaryPlan {
    /// Catenary parameter a = H/w (m).
    pub a: f64,
    /// Horizontal tension H (N).
    pub horizontal_tension: f64,
    /// Tension at the `from` knot (N).
    pub tension_from: f64,
    /// Tension at the `to` knot (N).
    pub tension_to: f64,
    /// Largest vertical drop below the chord (m).
    pub sag: f64,
    /// The shape, from `from` to `to` (m).
    pub points: Vec<[f64; 3]>,
}

/// A vehicle's plan.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VehiclePlan {
    /// Vehicle id.
    pub id: String,
    /// Total flight time (s).
    pub duration: f64,
    /// Heading slew-rate limit (rad/s).
    pub yaw_rate_max: f64,
    /// The knots it ties, in order.
    pub knots: Vec<String>,
    /// The holds it makes to keep its separation from other vehicles (see [`schedule`]).
    pub delays: Vec<Delay>,
    /// The timed pieces.
    #[serde(flatten)]
    pub trajectory: Trajectory,
}

/// Plans a design: validates it, then lays out and realises every knot, solves every link and
/// builds every vehicle's trajectory, and checks feasibility.
///
/// Returns the design's problems if it is invalid; an infeasible design still gets a plan,
/// with its violations. Cost: linear in the number of knots and links, plus the clearance
/// checks over the sampled trajectories.
pub fn plan(design: &Design) -> Result<Plan, DesignErrors> {
    design.validate()?;
    Ok(schedule::separate(design, |holds| {
        Planner::new(design, holds, None).run()
    }))
}

/// Plans a design like [`plan`], reusing what `cache` kept of the plans before it, and keeps
/// in it what the next plan can reuse; the plan is the same as [`plan`]'s.
///
/// A vehicle's flight is flown again only if something it depends on changed: the vehicle,
/// its holds, its knots (type, place, plane, layout) and links (length, catenary), or an
/// obstacle (bar or rope laid before) in the grid cells its routes looked at. Otherwise the
/// previous flight is reused as it is. Joins found for a knot geometry are kept across plans
/// too. An edit of one bar thus replans the vehicles that tie knots on it or fly near it.
/// Cost: like [`plan`] for the vehicles flown again, plus O(footprint cells) per vehicle.
pub fn replan(design: &Design, cache: &mut PlanCache) -> Result<Plan, DesignErrors> {
    design.validate()?;
    Ok(schedule::separate(design, |holds| {
        Planner::new(design, holds, Some(&mut *cache)).run()
    }))
}

/// What [`replan`] keeps from one plan of a design for the next.
#[derive(Debug, Default)]
pub struct PlanCache {
    joins: HashMap<JoinKey, Joins>,
    layouts: Layouts,
    flights: HashMap<String, Flight>,
    flown: usize,
    reused: usize,
}

impl PlanCache {
    /// How many vehicle flights the last plan flew and how many it reused.
    pub fn last_counts(&self) -> (usize, usize) {
        (self.flown, self.reused)
    }
}

/// Knot layouts by P-data rows (see [`policy::realize`]).
type Layouts = HashMap<[Vec<i64>; 3], Result<Layout, RealizeError>>;

/// Join geometries (and knot layouts) kept at most; beyond, the cache starts again.
const JOINS_KEPT: usize = 4096;

/// A vehicle's flight and what it depended on.
#[derive(Debug)]
struct Flight {
    /// Everything the flight read, but the obstacles (postcard bytes).
    signature: Vec<u8>,
    /// The grid cells its routes looked at, and what was there.
    footprint: Footprint,
    seen: Seen,
    plan: VehiclePlan,
    /// The violations found while flying it.
    violations: Vec<Violation>,
    /// The links it completed, with when (s).
    done: Vec<(usize, f64)>,
    /// The knots it tied, with their windows (s).
    windows: Vec<(usize, [f64; 2])>,
    /// Whether the last plan reused it.
    reused: bool,
    /// The topology violations of its knots, by knot index, once proven.
    proven: Option<Vec<(usize, Violation)>>,
    /// Its sampled track, once sampled.
    track: Option<Track>,
}

/// Where a knot sits in the ropes: its rope, its vehicle, and the knot before it.
#[derive(Debug, Clone, Copy)]
struct Place {
    rope: usize,
    prev: Option<usize>,
    next: Option<usize>,
    link: Option<usize>,
}

struct Planner<'a> {
    design: &'a Design,
    /// Where the flights are kept for the next plan, and the previous ones (see [`replan`]).
    cache: Option<&'a mut PlanCache>,
    previous: HashMap<String, Flight>,
    /// The holds each vehicle makes (from [`schedule::separate`]).
    holds: &'a Holds,
    /// Joins chosen for knots flown so far, per knot geometry.
    joins: HashMap<JoinKey, Joins>,
    /// Knot layouts found so far.
    layouts: Layouts,
    knot_index: HashMap<&'a str, usize>,
    bar_index: HashMap<&'a str, &'a Bar>,
    places: Vec<Option<Place>>,
    /// Tension at the end knot of each link (N), where its catenary exists.
    tensions: Vec<Option<f64>>,
    /// The bars, indexed for routing.
    obstacles: Obstacles,
    /// Clearance kept from bars by transits (m).
    route_clearance: f64,
    violations: Vec<Violation>,
}

impl<'a> Planner<'a> {
    fn new(
        design: &'a Design,
        holds: &'a Holds,
        mut cache: Option<&'a mut PlanCache>,
    ) -> Planner<'a> {
        let knot_index: HashMap<&str, usize> = design
            .knots
            .iter()
            .enumerate()
            .map(|(i, k)| (k.id.as_str(), i))
            .collect();
        let mut places = vec![None; design.knots.len()];
        let mut link_no = 0;
        for (r, rope) in design.ropes.iter().enumerate() {
            let chain: Vec<usize> = std::iter::once(rope.start.as_str())
                .chain(rope.links.iter().map(|l| l.to.as_str()))
                .filter_map(|id| knot_index.get(id).copied())
                .collect();
            for (j, &k) in chain.iter().enumerate() {
                if let Some(slot) = places.get_mut(k) {
                    *slot = Some(Place {
                        rope: r,
                        prev: j.checked_sub(1).and_then(|p| chain.get(p).copied()),
                        next: chain.get(j + 1).copied(),
                        link: (j > 0).then(|| link_no + j - 1),
                    });
                }
            }
            link_no += rope.links.len();
        }
        let route_clearance = design
            .knots
            .iter()
            .filter_map(|k| k.clearance_m)
            .fold(knots::DEFAULT_CLEARANCE_M, f64::max);
        let (joins, layouts, previous) = cache.as_deref_mut().map_or_else(Default::default, |c| {
            if c.joins.len() > JOINS_KEPT {
                c.joins.clear();
            }
            if c.layouts.len() > JOINS_KEPT {
                c.layouts.clear();
            }
            (
                std::mem::take(&mut c.joins),
                std::mem::take(&mut c.layouts),
                std::mem::take(&mut c.flights),
            )
        });
        Planner {
            design,
            cache,
            previous,
            holds,
            joins,
            layouts,
            knot_index,
            bar_index: design.bars.iter().map(|b| (b.id.as_str(), b)).collect(),
            places,
            tensions: Vec::new(),
            obstacles: Obstacles::new(design, route_clearance),
            route_clearance,
            violations: Vec::new(),
        }
    }

    fn bar_of(&self, knot: &Knot) -> Option<&'a Bar> {
        self.bar_index.get(knot.bar.as_str()).copied()
    }

    fn origin(&self, k: usize) -> Option<Point3<f64>> {
        let knot = self.design.knots.get(k)?;
        Some(self.bar_of(knot)?.point_at(knot.at_m))
    }

    fn run(mut self) -> Plan {
        let links = self.links();
        self.tensions = links
            .iter()
            .map(|l| l.catenary.as_ref().map(|c| c.tension_to))
            .collect();
        let mut knots = self.knots(&links);
        let mut vehicles = Vec::new();
        let mut link_done = vec![None; links.len()];
        let mut flights = HashMap::new();
        for v in &self.design.vehicles {
            vehicles.push(self.fly_or_reuse(v, &mut knots, &links, &mut link_done, &mut flights));
        }
        let mut links = links;
        for (l, t) in links.iter_mut().zip(link_done) {
            l.t_done = t;
        }
        self.prove_topology(&knots, &vehicles, &mut flights);
        let tracks: Vec<Track> = vehicles
            .iter()
            .map(|v| {
                let flight = flights.get_mut(&v.id);
                match flight {
                    Some(Flight {
                        reused: true,
                        track: Some(t),
                        ..
                    }) => t.clone(),
                    Some(f) => f.track.insert(Track::sample(v)).clone(),
                    None => Track::sample(v),
                }
            })
            .collect();
        if let Some(cache) = self.cache.as_deref_mut() {
            cache.reused = flights.values().filter(|f| f.reused).count();
            cache.flown = self.design.vehicles.len() - cache.reused;
            cache.flights = flights;
            cache.joins = std::mem::take(&mut self.joins);
            cache.layouts = std::mem::take(&mut self.layouts);
        }
        self.violations.extend(clearance::check_tracks(
            self.design,
            &knots,
            &links,
            &vehicles,
            &tracks,
            &self.obstacles,
        ));
        Plan {
            name: self.design.name.clone(),
            knots,
            links,
            vehicles,
            feasibility: Feasibility::from_violations(self.violations),
            tracks,
        }
    }

    fn links(&mut self) -> Vec<LinkPlan> {
        let w = self.design.rope.weight_per_m;
        let breaking = self.design.rope.breaking_load_n;
        let mut out = Vec::new();
        for rope in &self.design.ropes {
            let mut prev = rope.start.as_str();
            for link in &rope.links {
                let id = format!("{prev}->{}", link.to);
                let ends = self.knot_index.get(prev).and_then(|&a| self.origin(a)).zip(
                    self.knot_index
                        .get(link.to.as_str())
                        .and_then(|&b| self.origin(b)),
                );
                let Some((from, to)) = ends else {
                    prev = &link.to;
                    continue;
                };
                let chord = (to - from).norm();
                let catenary = match catenary::between(&from, &to, link.length_m, w) {
                    Ok(c) => {
                        let t_max = c.catenary.tension_from.max(c.catenary.tension_to);
                        if t_max > breaking {
                            self.violations.push(
                                Violation::new(
                                    Code::RopeBreakingLoad,
                                    format!("link {id} pulls {t_max:.1} N, above the rope's breaking load of {breaking:.1} N"),
                                )
                                .with_link(&id)
                                .with_vehicle(&rope.vehicle),
                            );
                        }
                        Some(CatenaryPlan {
                            a: c.catenary.a,
                            horizontal_tension: c.catenary.horizontal_tension,
                            tension_from: c.catenary.tension_from,
                            tension_to: c.catenary.tension_to,
                            sag: c.catenary.sag,
                            points: c
                                .sample(CATENARY_POINTS)
                                .into_iter()
                                .map(|p| p.coords.into())
                                .collect(),
                        })
                    }
                    Err(catenary::CatenaryError::TooShort { length, chord }) => {
                        self.violations.push(
                            Violation::new(
                                Code::LinkTooShort,
                                format!("link {id} is {length:.3} m of rope for {chord:.3} m between its knots: the rope must be longer than the chord"),
                            )
                            .with_link(&id)
                            .with_vehicle(&rope.vehicle),
                        );
                        None
                    }
                    Err(e) => {
                        self.violations.push(
                            Violation::new(Code::LinkCatenary, format!("link {id}: {e}"))
                                .with_link(&id)
                                .with_vehicle(&rope.vehicle),
                        );
                        None
                    }
                };
                out.push(LinkPlan {
                    id,
                    rope: rope.id.clone(),
                    vehicle: rope.vehicle.clone(),
                    from: prev.to_owned(),
                    to: link.to.clone(),
                    length: link.length_m,
                    chord,
                    catenary,
                    t_done: None,
                });
                prev = &link.to;
            }
        }
        out
    }

    fn knots(&mut self, links: &[LinkPlan]) -> Vec<KnotPlan> {
        let mut out = Vec::with_capacity(self.design.knots.len());
        for (i, knot) in self.design.knots.iter().enumerate() {
            let place = self.places.get(i).copied().flatten();
            if place.is_none() {
                self.violations.push(
                    Violation::new(
                        Code::KnotUnused,
                        format!("knot {} is on no rope and will not be tied", knot.id),
                    )
                    .with_knot(&knot.id),
                );
            }
            let pdata = knot_pdata(knot);
            let bar_radius = self.bar_of(knot).map_or(0.0, |b| b.radius_m);
            let clearance_m = knot.clearance_m.unwrap_or(knots::DEFAULT_CLEARANCE_M);
            let c = clearance_m + bar_radius;
            let rope = place.and_then(|p| self.design.ropes.get(p.rope));
            let tension = place
                .and_then(|p| p.link)
                .and_then(|l| links.get(l))
                .and_then(|l| l.catenary.as_ref())
                .map_or(0.0, |c| c.tension_to);
            let alpha = knot.alpha.unwrap_or([0.0, tension, tension]);
            let plane = self.plane(i, knot, place);
            let mut plan = KnotPlan {
                id: knot.id.clone(),
                kind: knot.kind.clone(),
                bar: knot.bar.clone(),
                rope: rope.map(|r| r.id.clone()),
                vehicle: rope.map(|r| r.vehicle.clone()),
                cross_moves: pdata.as_ref().map(PData::cross_moves).unwrap_or_default(),
                pdata: pdata.clone(),
                plane,
                points: plane.map(|p| KnotPoints {
                    N: p.to_world(&Vector3::new(0.0, c, 0.0)).coords.into(),
                    SW: p.to_world(&Vector3::new(-c, -c, 0.0)).coords.into(),
                    SE: p.to_world(&Vector3::new(c, -c, 0.0)).coords.into(),
                    S: p.to_world(&Vector3::new(0.0, -c, 0.0)).coords.into(),
                }),
                visits: Vec::new(),
                visit_points: Vec::new(),
                clearance_m,
                arc_speed: knot.arc_speed.unwrap_or(knots::DEFAULT_ARC_SPEED),
                alpha,
                window: None,
            };
            if plane.is_none() && knot.kind != knots::ANCHOR {
                self.violations.push(
                    Violation::new(
                        Code::KnotPlane,
                        format!("knot {}: the approach direction is parallel to its bar, so the knot plane is undefined; give an `approach`", knot.id),
                    )
                    .with_knot(&knot.id),
                );
            }
            if let (Some(p), Some(plane)) = (&pdata, plane) {
                let layout = self
                    .layouts
                    .entry(p.rows())
                    .or_insert_with(|| policy::realize(p));
                match layout {
                    Ok(layout) => {
                        for v in &layout.visits {
                            let u = v.u * c
                                + if v.region == policy::Region::N {
                                    alpha[0]
                                } else {
                                    0.0
                                };
                            plan.visits.push(v.region.name());
                            plan.visit_points
                                .push(plane.to_world(&Vector3::new(u, v.v * c, 0.0)).coords.into());
                        }
                    }
                    Err(e) => self.violations.push(
                        Violation::new(
                            Code::KnotUnrealizable,
                            format!("knot {} ({}): {e}", knot.id, knot.kind),
                        )
                        .with_knot(&knot.id),
                    ),
                }
            }
            out.push(plan);
        }
        out
    }

    /// The knot plane: `e_bar` along the bar, `e_ad` from the design or from the previous knot
    /// of the rope (for an anchor: towards the next knot), made orthogonal to `e_bar`.
    fn plane(&self, i: usize, knot: &Knot, place: Option<Place>) -> Option<KnotPlane> {
        let origin = self.origin(i)?;
        let e_bar = self.bar_of(knot)?.direction();
        let wanted = match (knot.approach, place) {
            (Some(a), _) => Vector3::from(a),
            (None, Some(Place { prev: Some(p), .. })) => origin - self.origin(p)?,
            (None, Some(Place { next: Some(n), .. })) => self.origin(n)? - origin,
            _ => Vector3::z(),
        };
        let e_ad =
            (wanted - e_bar * wanted.dot(&e_bar)).try_normalize(1e-6 * wanted.norm().max(1e-12))?;
        Some(KnotPlane {
            origin,
            e_bar,
            e_ad,
            e_n: e_bar.cross(&e_ad),
        })
    }

    /// Flies vehicle `v` (see [`Self::fly_vehicle`]), or, planning with a cache, reuses its
    /// previous flight if nothing it depends on changed; keeps the flight in `flights`.
    fn fly_or_reuse(
        &mut self,
        v: &crate::design::Vehicle,
        knots: &mut [KnotPlan],
        links: &[LinkPlan],
        link_done: &mut [Option<f64>],
        flights: &mut HashMap<String, Flight>,
    ) -> VehiclePlan {
        if self.cache.is_none() {
            return self.fly_vehicle(v, knots, links, link_done);
        }
        let own = self.links_of(&v.id);
        let signature = self.signature(v, knots, links, &own);
        if let Some(old) = self.previous.remove(&v.id)
            && signature.as_ref() == Some(&old.signature)
            && self.obstacles.seen(&old.footprint, &own).as_ref() == Some(&old.seen)
        {
            for &(l, t) in &old.done {
                self.complete_link(l, t, links, link_done);
            }
            for &(k, w) in &old.windows {
                if let Some(plan) = knots.get_mut(k) {
                    plan.window = Some(w);
                }
            }
            self.violations.extend(old.violations.iter().cloned());
            let plan = old.plan.clone();
            flights.insert(
                v.id.clone(),
                Flight {
                    reused: true,
                    ..old
                },
            );
            return plan;
        }
        self.obstacles.record();
        let before = self.violations.len();
        let plan = self.fly_vehicle(v, knots, links, link_done);
        let footprint = self.obstacles.take_footprint();
        if let (Some(signature), Some(seen)) = (signature, self.obstacles.seen(&footprint, &own)) {
            let windows = knots
                .iter()
                .enumerate()
                .filter(|(_, k)| k.vehicle.as_deref() == Some(v.id.as_str()))
                .filter_map(|(i, k)| Some((i, k.window?)))
                .collect();
            let flight = Flight {
                signature,
                footprint,
                seen,
                plan: plan.clone(),
                violations: self.violations.get(before..).unwrap_or_default().to_vec(),
                done: own
                    .iter()
                    .filter_map(|&l| Some((l, link_done.get(l).copied().flatten()?)))
                    .collect(),
                windows,
                reused: false,
                proven: None,
                track: None,
            };
            flights.insert(v.id.clone(), flight);
        }
        plan
    }

    /// Link `l` is complete at `t` (s): noted in `link_done`, and its rope is an obstacle from
    /// then on.
    fn complete_link(
        &mut self,
        l: usize,
        t: f64,
        links: &[LinkPlan],
        link_done: &mut [Option<f64>],
    ) {
        let Some(slot) = link_done.get_mut(l) else {
            return;
        };
        *slot = Some(t);
        if let Some(c) = links.get(l).and_then(|l| l.catenary.as_ref()) {
            self.obstacles.add_rope(l, &c.points, t);
        }
    }

    /// The indices of the links vehicle `id` lays.
    fn links_of(&self, id: &str) -> Vec<usize> {
        let mut first = 0;
        let mut out = Vec::new();
        for rope in &self.design.ropes {
            if rope.vehicle == id {
                out.extend(first..first + rope.links.len());
            }
            first += rope.links.len();
        }
        out
    }

    /// Everything vehicle `v`'s flight reads but the obstacles: the vehicle and its holds, the
    /// routing parameters, its knots (plans, places and bars) and its links (`own`); `None` if
    /// they cannot be encoded (then the flight is never reused).
    fn signature(
        &self,
        v: &crate::design::Vehicle,
        knots: &[KnotPlan],
        links: &[LinkPlan],
        own: &[usize],
    ) -> Option<Vec<u8>> {
        let mine: Vec<(usize, &KnotPlan, Option<Point3<f64>>, f64)> = knots
            .iter()
            .enumerate()
            .filter(|(_, k)| k.vehicle.as_deref() == Some(v.id.as_str()))
            .map(|(i, k)| (i, k, self.origin(i), self.bar_radius(i)))
            .collect();
        let laid: Vec<(usize, Option<&LinkPlan>)> =
            own.iter().map(|&l| (l, links.get(l))).collect();
        let inputs = (
            v,
            self.holds.of(&v.id),
            self.obstacles.grid(),
            self.route_clearance,
            self.design.rope.weight_per_m,
            mine,
            laid,
        );
        postcard::to_allocvec(&inputs).ok()
    }

    fn fly_vehicle(
        &mut self,
        v: &crate::design::Vehicle,
        knots: &mut [KnotPlan],
        links: &[LinkPlan],
        link_done: &mut [Option<f64>],
    ) -> VehiclePlan {
        let mut flight = FlightBuilder::new(v).holding(self.holds.of(&v.id));
        if v.thrust_max_n <= v.mass_kg * crate::flight::GRAVITY.norm() {
            self.violations.push(
                Violation::new(
                    Code::VehicleCannotHover,
                    format!(
                        "vehicle {} has {:.2} N of thrust for a weight of {:.2} N: it cannot hover, so nothing is planned for it",
                        v.id,
                        v.thrust_max_n,
                        v.mass_kg * crate::flight::GRAVITY.norm()
                    ),
                )
                .with_vehicle(&v.id),
            );
            return VehiclePlan {
                id: v.id.clone(),
                duration: 0.0,
                yaw_rate_max: v.yaw_rate_limit(),
                knots: Vec::new(),
                delays: Vec::new(),
                trajectory: flight.trajectory,
            };
        }
        let mut tied = Vec::new();
        let w = self.design.rope.weight_per_m;
        let mut rope_total = 0.0;
        for rope in self.design.ropes.iter().filter(|r| r.vehicle == v.id) {
            let Some(&anchor) = self.knot_index.get(rope.start.as_str()) else {
                continue;
            };
            rope_total += rope.links.iter().map(|l| l.length_m).sum::<f64>();
            let (Some(a_origin), Some(a_plan)) = (self.origin(anchor), knots.get(anchor)) else {
                continue;
            };
            let c_anchor = a_plan.clearance_m + self.bar_radius(anchor);
            // The rope leaves the anchor towards its first knot: start there, at clearance.
            let departure = a_plan
                .plane
                .map_or(a_origin + Vector3::z() * c_anchor, |plane| {
                    plane.to_world(&Vector3::new(0.0, c_anchor, 0.0))
                });
            flight.route_to(
                &at_rest(departure.coords),
                &self.obstacles,
                self.route_clearance,
                KNOT_ZONE * self.route_clearance,
                Role::transit(Some(anchor)),
            );
            let mut prev_origin = a_origin;
            for link in &rope.links {
                let Some(&k) = self.knot_index.get(link.to.as_str()) else {
                    continue;
                };
                let Some(place) = self.places.get(k).copied().flatten() else {
                    continue;
                };
                let tension = place
                    .link
                    .and_then(|l| self.tensions.get(l).copied().flatten())
                    .unwrap_or(w * link.length_m);
                let done = self.fly_knot(&mut flight, k, prev_origin, tension, knots);
                if let (Some(l), Some(t)) = (place.link, done) {
                    self.complete_link(l, t, links, link_done);
                }
                tied.push(link.to.clone());
                prev_origin = self.origin(k).unwrap_or(prev_origin);
            }
        }
        if rope_total > v.spool_m {
            self.violations.push(
                Violation::new(
                    Code::SpoolCapacity,
                    format!(
                        "vehicle {} lays {rope_total:.2} m of rope but its spool holds {:.2} m",
                        v.id, v.spool_m
                    ),
                )
                .with_vehicle(&v.id),
            );
        }
        let home = Vector3::from(v.home);
        flight.route_to(
            &at_rest(home + Vector3::z() * LANDING_HEIGHT_M),
            &self.obstacles,
            self.route_clearance,
            KNOT_ZONE * self.route_clearance,
            Role::transit(None),
        );
        flight.fly_to(&at_rest(home), 0.0, Role::transit(None));
        self.violations.append(&mut flight.violations);
        VehiclePlan {
            id: v.id.clone(),
            duration: flight.trajectory.duration(),
            yaw_rate_max: v.yaw_rate_limit(),
            knots: tied,
            delays: flight.delays,
            trajectory: flight.trajectory,
        }
    }

    fn bar_radius(&self, k: usize) -> f64 {
        self.design
            .knots
            .get(k)
            .and_then(|knot| self.bar_of(knot))
            .map_or(0.0, |b| b.radius_m)
    }

    /// Flies the approach to knot `k` and its cross arcs and joins; returns when the last arc
    /// ends (s), or `None` when the knot could not be laid out (the vehicle then only
    /// approaches it).
    fn fly_knot(
        &mut self,
        flight: &mut FlightBuilder,
        k: usize,
        prev: Point3<f64>,
        tension: f64,
        knots: &mut [KnotPlan],
    ) -> Option<f64> {
        let plan = knots.get_mut(k)?;
        let arcs = knot_arcs(plan);
        let Some(first) = arcs.first() else {
            let origin = self.origin(k)?;
            let back = (prev - origin)
                .try_normalize(1e-9)
                .unwrap_or_else(Vector3::z);
            let stop = origin + back * (plan.clearance_m + self.bar_radius(k));
            let role = Role {
                kind: SegmentKind::Approach,
                support: Some(prev),
                rope_force: RopeForce::Constant(tension),
                knot: Some(k),
            };
            flight.fly_to(&at_rest(stop.coords), 0.0, role);
            return None;
        };
        let plane = plan.plane?;
        let origin = plane.origin;
        let sided = RopeForce::Sided {
            origin,
            e_bar: plane.e_bar,
            left: plan.alpha[1],
            right: plan.alpha[2],
        };
        let speed = plan.arc_speed;
        let clearance = plan.clearance_m;
        let entry = first.trimmed(ARC_TRIM).state(0.0);
        let ready = at_rest(entry.pos - entry.vel * (SETTLE_TIME / 2.0));
        let approach = Role {
            kind: SegmentKind::Approach,
            support: Some(prev),
            rope_force: RopeForce::Constant(tension),
            knot: Some(k),
        };
        let tying = Role {
            kind: SegmentKind::Join,
            support: Some(origin),
            rope_force: sided,
            knot: Some(k),
        };
        let zone = KNOT_ZONE * (clearance + self.bar_radius(k));
        flight.route_to(&ready, &self.obstacles, clearance, zone, approach);
        flight.fly_to(&entry, SETTLE_TIME, approach);
        let t_start = flight.trajectory.duration();
        let mut start_trim = ARC_TRIM;
        let pdata = plan.pdata.clone();
        // The knot's rope as drawn so far: the standing part, then every piece flown.
        let c = plan
            .points
            .map_or(plan.clearance_m, |p| (Point3::from(p.S) - origin).norm());
        let mut drawn = standing_part(&plane, c);
        // Knots laid out alike, in the same orientation, by the same vehicle fly alike: reuse
        // the joins found for the first one (each is still proven feasible here, and the
        // flown path's topology is proven for every knot at the end).
        let key = JoinKey::of(plan, &plane, &flight.limits());
        let mut choices = Vec::new();
        let mut clean_joins = true;
        let violations_before = flight.violations.len();
        // While every join so far is the cached one, the arcs are those of a knot already
        // flown within the limits: no need to check them again.
        let mut as_cached = self.joins.get(&key).is_some_and(|j| j.arcs_ok);
        let fly_arc = |flight: &mut FlightBuilder, arc, duration, role, checked: bool| {
            if checked {
                flight.fly_arc_checked(arc, duration, role);
            } else {
                flight.fly_arc(arc, duration, role);
            }
        };
        for (i, arc) in arcs.iter().enumerate() {
            let support = if i == 0 { prev } else { origin };
            let role = Role {
                support: Some(support),
                ..tying
            };
            let flying = arc.trimmed(start_trim);
            let Some(next) = arcs.get(i + 1) else {
                let duration = flying.duration_for(PI - ARC_TRIM - start_trim);
                fly_arc(flight, flying, duration, role, as_cached);
                break;
            };
            // Choose where this arc ends, where the next begins and the join between them so
            // that the join is feasible and the flown path so far, with the next arc, has
            // exactly the knot's P-data up to that arc's passage: no kink, no extra crossing.
            let target = plan
                .cross_moves
                .get(i + 1)
                .and_then(|m| pdata.as_ref()?.prefix(m.passage));
            let cached = self
                .joins
                .get(&key)
                .and_then(|c| c.choices.get(i))
                .and_then(|&(end_trim, next_trim, duration)| {
                    let end = flying.duration_for(PI - end_trim - start_trim);
                    let to = next.trimmed(next_trim);
                    let join = flight.piece_of_duration(
                        &flying.state(end),
                        &to.state(0.0),
                        duration,
                        sided,
                    )?;
                    Some((end, next_trim, join))
                });
            as_cached &= cached.is_some();
            let found = cached.or_else(|| {
                JOIN_TRIMS.iter().find_map(|&(end_trim, next_trim)| {
                    let end = flying.duration_for(PI - end_trim - start_trim);
                    let to = next.trimmed(next_trim);
                    let min = (end_trim * arc.radius + next_trim * next.radius) / speed;
                    let clean = |join: &Primitive| {
                        let mut path = drawn.clone();
                        sample_into(&mut path, end, |t| flying.state(t).pos);
                        sample_into(&mut path, join.duration(), |t| join.position(t));
                        sample_into(&mut path, to.duration_for(PI - ARC_TRIM - next_trim), |t| {
                            to.state(t).pos
                        });
                        target.as_ref().is_some_and(|want| {
                            pdata_from_path(&path, &plane).is_ok_and(|got| &got == want)
                        })
                    };
                    let join = flight.feasible_piece(
                        &flying.state(end),
                        &to.state(0.0),
                        min,
                        sided,
                        &clean,
                    )?;
                    Some((end, next_trim, join))
                })
            });
            let (end, next_trim) = match found {
                Some((end, next_trim, join)) => {
                    let end_trim = PI - start_trim - end * flying.omega;
                    choices.push((end_trim, next_trim, join.duration()));
                    fly_arc(flight, flying, end, role, as_cached);
                    flight.push_piece(join, tying);
                    (end, next_trim)
                }
                None => {
                    // No clean join: fly the default one; the topology proof reports it.
                    let end = flying.duration_for(PI - ARC_TRIM - start_trim);
                    flight.fly_arc(flying, end, role);
                    let min = ARC_TRIM * (arc.radius + next.radius) / speed;
                    flight.fly_to(&next.trimmed(ARC_TRIM).state(0.0), min, tying);
                    clean_joins = false;
                    (end, ARC_TRIM)
                }
            };
            sample_into(&mut drawn, end, |t| flying.state(t).pos);
            if let Some(Shape::Polynomial(join)) =
                flight.trajectory.segments.last().map(|s| &s.shape)
            {
                sample_into(&mut drawn, join.duration(), |t| join.position(t));
            }
            start_trim = next_trim;
        }
        if clean_joins {
            let arcs_ok = flight.violations.len() == violations_before;
            self.joins.entry(key).or_insert(Joins { choices, arcs_ok });
        }
        let t_end = flight.trajectory.duration();
        plan.window = Some([t_start, t_end]);
        // Come to rest on the last visited point, then leave the knot in its plane, away from
        // the bar and the standing part, before any long move.
        let last = plan
            .visit_points
            .last()
            .map_or(flight.current().pos, |p| Vector3::from(*p));
        flight.fly_to(&at_rest(last), SETTLE_TIME, tying);
        let local = plane.to_local(&Point3::from(last));
        let away = plane.e_bar * local.x.signum() * f64::from(u8::from(local.y < 0.0))
            + plane.e_ad * local.y.signum();
        let c = (Point3::from(last) - origin).norm().max(plan.clearance_m);
        let out = last + away.try_normalize(1e-9).unwrap_or(plane.e_ad) * (EXIT_CLEARANCES * c);
        flight.fly_to(&at_rest(out), 0.0, tying);
        Some(t_end)
    }

    /// Checks that each flown knot path has the knot's P-data; the knots of a reused flight
    /// keep their verdicts, the others' are kept in `flights`.
    fn prove_topology(
        &mut self,
        knots: &[KnotPlan],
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
            let message = match pdata_from_path(&path, &plane) {
                Ok(p) if &p == pdata => continue,
                Ok(p) => format!("knot {}: the flown path ties {p}, not {pdata}", plan.id),
                Err(e) => format!(
                    "knot {}: the flown path's topology is undetermined: {e}",
                    plan.id
                ),
            };
            let violation = Violation::new(Code::KnotTopology, message).with_knot(&plan.id);
            found.push((k, violation.clone()));
            self.violations.push(violation);
        }
        for (vid, proven) in fresh {
            if let Some(f) = flights.get_mut(vid) {
                f.proven = Some(proven);
            }
        }
    }
}

/// The joins chosen for a knot: `(end trim, next trim, duration)` of each, and whether its
/// arcs and joins were flown within the vehicle's limits.
#[derive(Debug, Clone)]
struct Joins {
    choices: Vec<(f64, f64, f64)>,
    arcs_ok: bool,
}

/// What determines a knot's joins: its visited points relative to the knot and the sides of
/// its arcs, the orientation of its plane (gravity matters), its arc speed and rope forces, and
/// the vehicle's limits, each rounded to 1e-9.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
struct JoinKey(Vec<i64>);

impl JoinKey {
    fn of(plan: &KnotPlan, plane: &KnotPlane, limits: &crate::flight::Limits) -> JoinKey {
        let origin = plane.origin.coords;
        let mut v: Vec<f64> = plan
            .visit_points
            .iter()
            .flat_map(|p| (Vector3::from(*p) - origin).data.0[0])
            .collect();
        v.extend(plan.cross_moves.iter().map(|m| f64::from(u8::from(m.over))));
        v.extend(
            [plane.e_bar, plane.e_ad, plane.e_n]
                .iter()
                .flat_map(|e| e.data.0[0]),
        );
        v.extend([plan.arc_speed, plan.alpha[1], plan.alpha[2]]);
        v.extend([
            limits.mass,
            limits.thrust_min_n,
            limits.thrust_max_n,
            limits.body_rate,
            limits.speed,
        ]);
        JoinKey(v.into_iter().map(|x| (x * 1e9).round() as i64).collect())
    }
}

/// Trims (rad) tried for the end of an arc and the start of the next, in order, when looking
/// for a clean join between them.
const JOIN_TRIMS: [(f64, f64); 10] = [
    (0.3, 0.3),
    (0.5, 0.5),
    (0.2, 0.2),
    (0.7, 0.7),
    (0.3, 0.6),
    (0.6, 0.3),
    (0.1, 0.1),
    (0.9, 0.9),
    (0.15, 0.6),
    (0.6, 0.15),
];

/// The P-data of a design knot: the library's, or the design's for `custom`.
pub fn knot_pdata(knot: &Knot) -> Option<PData> {
    if knot.kind == knots::CUSTOM {
        knot.pdata
            .as_ref()
            .and_then(|rows| PData::from_rows(rows).ok())
    } else {
        knots::find(&knot.kind).and_then(knots::KnotType::pdata)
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
    let (plane, [t0, t1]) = (plan.plane?, plan.window?);
    let c = plan.points.map_or(plan.clearance_m, |p| {
        (Point3::from(p.S) - plane.origin).norm()
    });
    let mut path = standing_part(&plane, c);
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

/// The standing part of a knot's diagram: from `6c` below the bar up to `S` (`c` below it).
fn standing_part(plane: &KnotPlane, c: f64) -> Vec<Point3<f64>> {
    vec![
        plane.to_world(&Vector3::new(0.0, -6.0 * c, 0.0)),
        plane.to_world(&Vector3::new(0.0, -c, 0.0)),
    ]
}

/// Appends [`PROOF_SAMPLES`] + 1 samples of `pos` over `[0, duration]`, skipping a first
/// sample where the path already ends.
fn sample_into(path: &mut Vec<Point3<f64>>, duration: f64, pos: impl Fn(f64) -> Vector3<f64>) {
    for i in 0..=PROOF_SAMPLES {
        let p = Point3::from(pos(duration * i as f64 / PROOF_SAMPLES as f64));
        if path.last().is_none_or(|q| (q - p).norm() > 1e-12) {
            path.push(p);
        }
    }
}
