//! The planner: a design's knots laid out, its links solved and its vehicles flown in order.

use nalgebra::{Point3, Vector3};
use rustc_hash::FxHashMap;

use crate::check::clearance::{self, Approaches, Obstacles, TrackCheck};
use crate::check::feasibility::{Code, Feasibility, Violation};
use crate::check::track::Track;
use crate::design::{Bar, Design, Knot};
use crate::knot::library;
use crate::knot::pdata::PData;
use crate::knot::plane::KnotPlane;
use crate::knot::policy::{self};
use crate::motion::hold::Holds;
use crate::rope::catenary;

use super::cache::*;
use super::output::*;
use super::proof::*;

/// Angle trimmed from each end of a cross arc (rad): the arcs are entered and left through
/// minimum-jerk joins (§III-B) so the path stays continuous up to acceleration.
pub const ARC_TRIM: f64 = 0.3;
/// Time to come to rest after a knot's last arc, and to reach the first arc from rest (s):
/// the long moves between knots are then rest-to-rest, straight and monotone in duration.
pub(super) const SETTLE_TIME: f64 = 0.6;
/// How far the vehicle leaves a finished knot in its plane, in distances of the last point
/// from the knot.
pub(super) const EXIT_CLEARANCES: f64 = 1.5;
/// Height above home the vehicle returns to before landing (m).
pub(super) const LANDING_HEIGHT_M: f64 = 1.0;
/// Scale of the visited points' grid over c: the joins cut the corners at the visited points
/// by up to about 1.5 % of c, so the points sit that much farther out and the flown knot keeps
/// the clearance d everywhere.
pub const VISIT_MARGIN: f64 = 1.02;
/// Points per link catenary in the plan.
pub const CATENARY_POINTS: usize = 33;
/// Fewest samples per cross arc and per join in the knot topology proof.
pub(super) const PROOF_SAMPLES: usize = 24;
/// Longest time between samples in the knot topology proof (s): at the knot's speeds (about
/// 1 m/s) samples at most a few centimetres apart, so a join that curls is seen to.
pub(super) const PROOF_STEP_S: f64 = 0.05;

/// Where a knot sits in the ropes: its rope, its vehicle, and the knot before it.
#[derive(Debug, Clone, Copy)]
pub(super) struct Place {
    pub(super) rope: usize,
    pub(super) prev: Option<usize>,
    pub(super) next: Option<usize>,
    pub(super) link: Option<usize>,
}

pub(super) struct Planner<'a> {
    pub(super) design: &'a Design,
    /// Where the flights are kept for the next plan, and the previous ones (see [`replan`]).
    pub(super) cache: Option<&'a mut PlanCache>,
    pub(super) previous: FxHashMap<String, Flight>,
    /// The holds each vehicle makes (from [`schedule::separate`]).
    pub(super) holds: &'a Holds,
    /// Joins chosen for knots flown so far, per knot geometry.
    pub(super) joins: FxHashMap<JoinKey, Joins>,
    /// The geometry of each knot flown with a complete set of joins (by knot index): knots of
    /// one geometry fly the same path relative to their origin, so one topology proof serves
    /// them all.
    pub(super) geometries: FxHashMap<usize, JoinKey>,
    /// Knot layouts found so far.
    pub(super) layouts: Layouts,
    pub(super) knot_index: FxHashMap<&'a str, usize>,
    pub(super) bar_index: FxHashMap<&'a str, &'a Bar>,
    pub(super) places: Vec<Option<Place>>,
    /// Tension at the end knot of each link (N), where its catenary exists.
    pub(super) tensions: Vec<Option<f64>>,
    /// The previous plan's link shapes, by link index, and this plan's.
    pub(super) shapes: [Vec<KeptShape>; 2],
    /// The bars, indexed for routing.
    pub(super) obstacles: Obstacles,
    /// Clearance kept from bars by transits (m).
    pub(super) route_clearance: f64,
    pub(super) violations: Vec<Violation>,
}

impl<'a> Planner<'a> {
    pub(super) fn new(
        design: &'a Design,
        holds: &'a Holds,
        mut cache: Option<&'a mut PlanCache>,
    ) -> Planner<'a> {
        let knot_index: FxHashMap<&str, usize> = design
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
            .fold(library::DEFAULT_CLEARANCE_M, f64::max);
        let kept = cache.as_deref_mut().and_then(|c| c.obstacles.take());
        let shapes = cache
            .as_deref_mut()
            .map(|c| std::mem::take(&mut c.shapes))
            .unwrap_or_default();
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
            geometries: FxHashMap::default(),
            layouts,
            knot_index,
            bar_index: design.bars.iter().map(|b| (b.id.as_str(), b)).collect(),
            places,
            tensions: Vec::new(),
            shapes: [shapes, Vec::new()],
            obstacles: Obstacles::keeping(design, route_clearance, kept),
            route_clearance,
            violations: Vec::new(),
        }
    }

    pub(super) fn bar_of(&self, knot: &Knot) -> Option<&'a Bar> {
        self.bar_index.get(knot.bar.as_str()).copied()
    }

    pub(super) fn origin(&self, k: usize) -> Option<Point3<f64>> {
        let knot = self.design.knots.get(k)?;
        Some(self.bar_of(knot)?.point_at(knot.at_m))
    }

    pub(super) fn run(mut self) -> Plan {
        let links = self.links();
        self.obstacles.index_ropes(links.iter().map(LinkPlan::rope));
        self.tensions = links
            .iter()
            .map(|l| l.catenary.as_ref().map(|c| c.tension_to))
            .collect();
        let mut knots = self.knots(&links);
        self.violations.extend(crate::check::rope_shapes::check(
            self.design,
            &knots,
            &links,
        ));
        let mut vehicles = Vec::new();
        let mut link_done = vec![None; links.len()];
        let mut flights = FxHashMap::default();
        for v in &self.design.vehicles {
            vehicles.push(self.fly_or_reuse(v, &mut knots, &links, &mut link_done, &mut flights));
        }
        let mut links = links;
        for (l, t) in links.iter_mut().zip(link_done) {
            l.t_done = t;
        }
        self.prove_topology(&knots, &links, &vehicles, &mut flights);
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
                    Some(f) => f.track.insert(Track::sample(&v.trajectory)).clone(),
                    None => Track::sample(&v.trajectory),
                }
            })
            .collect();
        let found = self.check_clearances(&knots, &links, &vehicles, &tracks, &mut flights);
        self.violations.extend(clearance::violations(
            self.design,
            &links,
            &vehicles,
            &tracks,
            &found,
        ));
        if let Some(cache) = self.cache {
            cache.reused = flights.values().filter(|f| f.reused).count();
            cache.flown = self.design.vehicles.len() - cache.reused;
            cache.flights = flights;
            cache.joins = self.joins;
            cache.layouts = self.layouts;
            let [_, shapes] = self.shapes;
            cache.shapes = shapes;
            cache.obstacles = Some(self.obstacles.into_kept());
        }
        Plan {
            name: self.design.name.clone(),
            knots,
            links,
            vehicles,
            feasibility: Feasibility::from_violations(self.violations),
            tracks,
        }
    }

    /// Each vehicle's closest approaches to the ground, the bars and the laid rope. A reused
    /// flight keeps its previous checks if the obstacles they looked at, the clearances and
    /// the knot zones they used are unchanged; others are checked and, planning with a cache,
    /// kept with what they depended on.
    fn check_clearances(
        &self,
        knots: &[KnotPlan],
        links: &[LinkPlan],
        vehicles: &[VehiclePlan],
        tracks: &[Track],
        flights: &mut FxHashMap<String, Flight>,
    ) -> Vec<Approaches> {
        let check = TrackCheck::new(knots, links, &self.obstacles);
        let obstacles = &self.obstacles;
        vehicles
            .iter()
            .zip(tracks)
            .map(|(vehicle, track)| {
                let mut flight = flights.get_mut(&vehicle.id);
                if let Some(Flight {
                    reused: true,
                    checked: Some(c),
                    ..
                }) = flight.as_deref_mut()
                    && obstacles.still(&mut c.looked, &[])
                    && check.depends(&vehicle.id, &c.ropes) == c.depends
                {
                    return c.found.clone();
                }
                let mut ropes = Vec::new();
                let Some(flight) = flight else {
                    return check.vehicle(track, vehicle, &mut ropes);
                };
                obstacles.record();
                let found = check.vehicle(track, vehicle, &mut ropes);
                flight.checked = obstacles.take_looked(&[]).map(|looked| Checked {
                    looked,
                    depends: check.depends(&vehicle.id, &ropes),
                    ropes,
                    found: found.clone(),
                });
                found
            })
            .collect()
    }

    pub(super) fn links(&mut self) -> Vec<LinkPlan> {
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
                let catenary = match self.shape(out.len(), &from, &to, link.length_m) {
                    Ok(c) => {
                        let t_max = c.tension_from.max(c.tension_to);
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
                        Some(c)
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

    pub(super) fn knots(&mut self, links: &[LinkPlan]) -> Vec<KnotPlan> {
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
            let clearance_m = knot.clearance_m.unwrap_or(library::DEFAULT_CLEARANCE_M);
            let c = clearance_m + bar_radius;
            let rope = place.and_then(|p| self.design.ropes.get(p.rope));
            let tension = place
                .and_then(|p| p.link)
                .and_then(|l| links.get(l))
                .and_then(|l| l.catenary.as_ref())
                .map_or(0.0, |c| c.tension_to);
            let alpha = knot.alpha.unwrap_or([0.0, tension, tension]);
            let (plane, skew) = self.plane(i, knot, place, links).unzip();
            let skew = skew.unwrap_or(0.0);
            let at = |p: &KnotPlane, u: f64, v: f64| diagram_point(p, skew, u, v).coords.into();
            let mut plan = KnotPlan {
                id: knot.id.clone(),
                kind: knot.kind.clone(),
                bar: knot.bar.clone(),
                rope: rope.map(|r| r.id.clone()),
                vehicle: rope.map(|r| r.vehicle.clone()),
                cross_moves: pdata.as_ref().map(PData::cross_moves).unwrap_or_default(),
                pdata: pdata.clone(),
                plane,
                skew,
                points: plane.map(|p| KnotPoints {
                    N: at(&p, 0.0, c),
                    SW: at(&p, -c, -c),
                    SE: at(&p, c, -c),
                    S: at(&p, 0.0, -c),
                }),
                visits: Vec::new(),
                visit_points: Vec::new(),
                clearance_m,
                arc_speed: knot.arc_speed.unwrap_or(library::DEFAULT_ARC_SPEED),
                alpha,
                window: None,
            };
            if plane.is_none() && knot.kind != library::ANCHOR {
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
                            let c = c * VISIT_MARGIN;
                            let u = v.u * c
                                + if v.region == policy::Region::N {
                                    alpha[0]
                                } else {
                                    0.0
                                };
                            plan.visits.push(v.region.name());
                            plan.visit_points.push(at(&plane, u, v.v * c));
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

    /// The knot plane and the diagram's skew: `e_bar` along the bar, `e_ad` from the design
    /// or, as the paper has it (§III-A), the direction the rope arrives in from the previous
    /// knot: the tangent of the link's catenary at the knot (for an anchor: the direction the
    /// rope leaves it towards the next knot), made orthogonal to `e_bar`; the skew is that
    /// direction's part along `e_bar` over its part along `e_ad` ([`KnotPlan::skew`]). Where the
    /// link has no catenary (too short), the chord stands in for the tangent.
    pub(super) fn plane(
        &self,
        i: usize,
        knot: &Knot,
        place: Option<Place>,
        links: &[LinkPlan],
    ) -> Option<(KnotPlane, f64)> {
        let origin = self.origin(i)?;
        let e_bar = self.bar_of(knot)?.direction();
        let next_link = |n: usize| self.places.get(n).copied().flatten()?.link;
        let wanted = match (knot.approach, place) {
            (Some(a), _) => Vector3::from(a),
            (
                None,
                Some(Place {
                    prev: Some(p),
                    link,
                    ..
                }),
            ) => link
                .and_then(|l| tangent(links.get(l)?, 1))
                .unwrap_or(origin - self.origin(p)?),
            (None, Some(Place { next: Some(n), .. })) => next_link(n)
                .and_then(|l| tangent(links.get(l)?, 0))
                .unwrap_or(self.origin(n)? - origin),
            _ => Vector3::z(),
        };
        let e_ad =
            (wanted - e_bar * wanted.dot(&e_bar)).try_normalize(1e-6 * wanted.norm().max(1e-12))?;
        let skew = wanted.dot(&e_bar) / wanted.dot(&e_ad);
        let plane = KnotPlane {
            origin,
            e_bar,
            e_ad,
            e_n: e_bar.cross(&e_ad),
        };
        Some((plane, skew))
    }
}

/// The unit tangent of `link`'s rope at its `from` knot (`end` 0) or its `to` knot (`end` 1),
/// pointing from `from` to `to` ([`CatenaryPlan::tangents`]). `None` without a catenary.
fn tangent(link: &LinkPlan, end: usize) -> Option<Vector3<f64>> {
    let t = link.catenary.as_ref()?.tangents.get(end)?;
    Some(Vector3::from(*t))
}

impl Planner<'_> {
    /// The shape of link `l` (see [`link_shape`]) from `from` to `to` of `length` (m): the
    /// previous plan's if it had the same ends, length and rope weight, bit for bit. Kept for
    /// the next plan.
    fn shape(
        &mut self,
        l: usize,
        from: &Point3<f64>,
        to: &Point3<f64>,
        length: f64,
    ) -> Result<CatenaryPlan, catenary::CatenaryError> {
        let w = self.design.rope.weight_per_m;
        let key = [from.x, from.y, from.z, to.x, to.y, to.z, length, w].map(f64::to_bits);
        let [previous, shapes] = &mut self.shapes;
        let shape = match previous.get(l) {
            Some((k, kept)) if *k == key => kept.clone(),
            _ => link_shape(from, to, length, w),
        };
        shapes.push((key, shape.clone()));
        shape
    }
}

/// A link shape kept from one plan for the next: the bits of its ends, length and rope weight,
/// and the shape.
pub(super) type KeptShape = ([u64; 8], Result<CatenaryPlan, catenary::CatenaryError>);

/// The shape and tensions of a link of `length` (m) and weight `w` (N/m) hanging from `from` to
/// `to`: its catenary, or where the ends are vertically aligned the catenary's limit, the rope
/// folded below the lower end ([`catenary::fold`]), sampled evenly along the rope with the
/// fold among the points.
fn link_shape(
    from: &Point3<f64>,
    to: &Point3<f64>,
    length: f64,
    w: f64,
) -> Result<CatenaryPlan, catenary::CatenaryError> {
    match catenary::between(from, to, length, w) {
        Ok(c) => {
            let points: Vec<[f64; 3]> = c
                .sample(CATENARY_POINTS)
                .into_iter()
                .map(|p| p.coords.into())
                .collect();
            let within = (0.0..=c.catenary.dx).contains(&c.catenary.vertex_x);
            let vertex = within.then(|| {
                c.point_at(c.catenary.vertex_x / c.catenary.dx)
                    .coords
                    .into()
            });
            Ok(CatenaryPlan {
                a: c.catenary.a,
                horizontal_tension: c.catenary.horizontal_tension,
                tension_from: c.catenary.tension_from,
                tension_to: c.catenary.tension_to,
                sag: c.catenary.sag,
                lowest: lowest(points.iter().chain(&vertex)),
                tangents: [0.0, 1.0].map(|s| c.tangent_at(s).into()),
                points,
            })
        }
        Err(catenary::CatenaryError::VerticallyAligned) => {
            let f = catenary::fold(to.z - from.z, length, w)?;
            let last = (CATENARY_POINTS - 1) as f64;
            // The sample nearest the fold becomes the fold, but never an end: the ends stay
            // at the knots even when the fold is within one sample of one of them.
            let fold_at = (-f.lowest_z / length * last).round().clamp(1.0, last - 1.0);
            let points: Vec<[f64; 3]> = (0..CATENARY_POINTS)
                .map(|i| {
                    let s = if i as f64 == fold_at {
                        -f.lowest_z
                    } else {
                        length * i as f64 / last
                    };
                    [from.x, from.y, from.z + f.z_at_length(s)]
                })
                .collect();
            Ok(CatenaryPlan {
                a: 0.0,
                horizontal_tension: 0.0,
                tension_from: f.tension_from,
                tension_to: f.tension_to,
                sag: f.sag,
                lowest: lowest(points.iter()),
                tangents: [[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]],
                points,
            })
        }
        Err(e) => Err(e),
    }
}

/// The lowest of `points` (m); the origin if there are none.
fn lowest<'a>(points: impl Iterator<Item = &'a [f64; 3]>) -> [f64; 3] {
    points
        .min_by(|a, b| a[2].total_cmp(&b[2]))
        .copied()
        .unwrap_or_default()
}
