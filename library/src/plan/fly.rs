//! Flying a vehicle: its knots' cross arcs and joins, the routes between them, or the flight
//! of the previous plan when nothing it depends on changed.

use std::f64::consts::PI;

use nalgebra::{Point3, Vector3};
use rustc_hash::FxHashMap;

use crate::check::clearance::{self, OwnWork};
use crate::check::feasibility::{Code, Violation};
use crate::motion::flight::{FlightBuilder, at_rest, near_end_clearance};
use crate::motion::trajectory::{Role, RopeForce, SegmentKind};

use super::cache::*;
use super::joins::{JoinChoice, JoinSearch};
use super::output::*;
use super::planner::*;
use super::proof::*;

/// What a flight reads of a link it lays, for its signature: the link but its catenary's
/// points and tensions, which its ends, length and the rope's weight determine.
#[derive(serde::Serialize)]
struct LinkInputs<'a> {
    id: &'a str,
    rope: &'a str,
    from: &'a str,
    to: &'a str,
    length: f64,
    chord: f64,
    ends: Option<[&'a [f64; 3]; 2]>,
    t_done: Option<f64>,
}

impl<'a> LinkInputs<'a> {
    fn of(link: &'a LinkPlan) -> LinkInputs<'a> {
        LinkInputs {
            id: &link.id,
            rope: &link.rope,
            from: &link.from,
            to: &link.to,
            length: link.length,
            chord: link.chord,
            ends: link
                .catenary
                .as_ref()
                .and_then(|c| Some([c.points.first()?, c.points.last()?])),
            t_done: link.t_done,
        }
    }
}

impl Planner<'_> {
    /// Flies vehicle `v` (see [`Self::fly_vehicle`]), or, planning with a cache, reuses its
    /// previous flight if nothing it depends on changed; keeps the flight in `flights`.
    pub(super) fn fly_or_reuse(
        &mut self,
        v: &crate::design::Vehicle,
        knots: &mut [KnotPlan],
        links: &[LinkPlan],
        link_done: &mut [Option<f64>],
        flights: &mut FxHashMap<String, Flight>,
    ) -> VehiclePlan {
        if self.cache.is_none() {
            return self.fly_vehicle(v, knots, link_done);
        }
        let own = self.links_of(&v.id);
        let signature = self.signature(v, knots, links, &own);
        if let Some(mut old) = self.previous.remove(&v.id)
            && signature.as_ref() == Some(&old.signature)
            && self.obstacles.still(&mut old.looked, &own)
        {
            for &(l, t) in &old.done {
                self.complete_link(l, t, link_done);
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
        let plan = self.fly_vehicle(v, knots, link_done);
        if let (Some(signature), Some(looked)) = (signature, self.obstacles.take_looked(&own)) {
            let windows = knots
                .iter()
                .enumerate()
                .filter(|(_, k)| k.vehicle.as_deref() == Some(v.id.as_str()))
                .filter_map(|(i, k)| Some((i, k.window?)))
                .collect();
            let flight = Flight {
                signature,
                looked,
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
                checked: None,
            };
            flights.insert(v.id.clone(), flight);
        }
        plan
    }

    /// Link `l` is complete at `t` (s): noted in `link_done`, and its rope is an obstacle from
    /// then on.
    pub(super) fn complete_link(&mut self, l: usize, t: f64, link_done: &mut [Option<f64>]) {
        let Some(slot) = link_done.get_mut(l) else {
            return;
        };
        *slot = Some(t);
        self.obstacles.laid(l, t);
    }

    /// The indices of the links vehicle `id` lays.
    pub(super) fn links_of(&self, id: &str) -> Vec<usize> {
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
    /// routing parameters, the rope (its weight, and its diameter and static friction, which
    /// the knots' checks kept with the flight read), its knots (plans, places and bars) and its
    /// links (`own`); `None` if they cannot be encoded (then the flight is never reused).
    pub(super) fn signature(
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
        // A link's catenary is a function of its ends, its length and the rope's weight
        // (`link_shape`), so its ends stand for its points.
        let laid: Vec<(usize, Option<LinkInputs<'_>>)> = own
            .iter()
            .map(|&l| (l, links.get(l).map(LinkInputs::of)))
            .collect();
        let inputs = (
            v,
            self.holds.of(&v.id),
            self.obstacles.grid(),
            self.route_clearance,
            [
                self.design.rope.weight_per_m,
                self.design.rope.diameter_m,
                self.design.rope.static_friction,
            ],
            mine,
            laid,
        );
        postcard::to_allocvec(&inputs).ok()
    }

    pub(super) fn fly_vehicle(
        &mut self,
        v: &crate::design::Vehicle,
        knots: &mut [KnotPlan],
        link_done: &mut [Option<f64>],
    ) -> VehiclePlan {
        let mut flight = FlightBuilder::new(v).holding(self.holds.of(&v.id));
        if v.thrust_max_n <= v.mass_kg * crate::motion::flight::GRAVITY.norm() {
            self.violations.push(
                Violation::new(
                    Code::VehicleCannotHover,
                    format!(
                        "vehicle {} has {:.2} N of thrust for a weight of {:.2} N: it cannot hover, so nothing is planned for it",
                        v.id,
                        v.thrust_max_n,
                        v.mass_kg * crate::motion::flight::GRAVITY.norm()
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
        // The knot the vehicle finished last: near it, its link's rope is the vehicle's work.
        let mut last: Option<Work> = None;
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
                .diagram_point(0.0, c_anchor)
                .unwrap_or(a_origin + Vector3::z() * c_anchor);
            // Routed to twice that distance, then straight in along the rope's way out, so the
            // anchor's bar is kept at d all the way.
            let outside = a_origin + (departure - a_origin) * 2.0;
            flight.route_to(
                &at_rest(outside.coords),
                &self.obstacles,
                self.route_clearance,
                &Work::own(last.as_ref()),
                Role::transit(Some(anchor)),
            );
            flight.fly_to(&at_rest(departure.coords), 0.0, Role::transit(Some(anchor)));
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
                let done = self.fly_knot(&mut flight, k, (prev_origin, last), tension, knots);
                if let (Some(l), Some(t)) = (place.link, done) {
                    self.complete_link(l, t, link_done);
                }
                if let Some(work) = knots.get(k).and_then(|plan| Work::of(plan, place.link)) {
                    last = Some(work);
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
            &Work::own(last.as_ref()),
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

    pub(super) fn bar_radius(&self, k: usize) -> f64 {
        self.design
            .knots
            .get(k)
            .and_then(|knot| self.bar_of(knot))
            .map_or(0.0, |b| b.radius_m)
    }

    /// Flies the approach to knot `k` from the previous knot at `prev` (the `last` knot the
    /// vehicle finished, whose link is its own work near it) and its cross arcs and joins;
    /// returns when the last arc ends (s), or `None` when the knot could not be laid out (the
    /// vehicle then only approaches it).
    pub(super) fn fly_knot(
        &mut self,
        flight: &mut FlightBuilder,
        k: usize,
        (prev, last): (Point3<f64>, Option<Work>),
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
        // Distance from the bar axis the flown knot keeps: d from the bar's surface.
        let bar_clearance = clearance + self.bar_radius(k);
        flight.route_to(
            &ready,
            &self.obstacles,
            clearance,
            &Work::own(last.as_ref()),
            approach,
        );
        flight.fly_to(&entry, SETTLE_TIME, approach);
        let t_start = flight.trajectory.duration();
        let pdata = plan.pdata.clone();
        // What the flown path must read once each next arc is flown.
        let targets: Vec<_> = (1..arcs.len())
            .map(|i| {
                let m = plan.cross_moves.get(i)?;
                pdata.as_ref()?.prefix(m.passage)
            })
            .collect();
        // Knots laid out alike, in the same orientation, by the same vehicle fly alike: reuse
        // the joins found for the first one (each is still proven feasible here, and the
        // flown path's topology is proven for every knot at the end); its arcs, flown within
        // the limits there, need no check again.
        let key = JoinKey::of(plan, &plane, &flight.limits());
        let cached = self.joins.get(&key);
        let search = JoinSearch {
            flight,
            arcs: &arcs,
            targets: &targets,
            plane,
            bar_clearance,
            rope_force: sided,
            speed,
        };
        let replayed = cached.and_then(|j| search.replay(&j.choices));
        let as_cached = replayed.is_some() && cached.is_some_and(|j| j.arcs_ok);
        let (choices, complete) = match replayed {
            Some(choices) => (choices, true),
            None => search.run(&standing_part(plan).unwrap_or_default()),
        };
        let violations_before = flight.violations.len();
        let mut start_trim = ARC_TRIM;
        for (i, arc) in arcs.iter().enumerate() {
            let support = if i == 0 { prev } else { origin };
            let role = Role {
                support: Some(support),
                ..tying
            };
            let flying = arc.trimmed(start_trim);
            // A knot's arcs are checked against the vehicle's limits, unless they are those
            // of a knot of the same geometry already flown within them.
            let fly_arc = |flight: &mut FlightBuilder, duration| {
                if as_cached {
                    flight.fly_arc_checked(flying, duration, role);
                } else {
                    flight.fly_arc(flying, duration, role);
                }
            };
            if let Some(choice) = choices.get(i) {
                fly_arc(flight, choice.end);
                flight.push_piece(choice.join, tying);
                start_trim = choice.next_trim;
            } else if let Some(next) = arcs.get(i + 1) {
                // No clean join: fly the default one; the topology proof reports it.
                fly_arc(flight, flying.duration_for(PI - ARC_TRIM - start_trim));
                let min = ARC_TRIM * (arc.radius + next.radius) / speed;
                flight.fly_to(&next.trimmed(ARC_TRIM).state(0.0), min, tying);
                start_trim = ARC_TRIM;
            } else {
                fly_arc(flight, flying.duration_for(PI - ARC_TRIM - start_trim));
            }
        }
        if complete {
            self.geometries.insert(k, key.clone());
            let arcs_ok = flight.violations.len() == violations_before;
            self.joins.entry(key).or_insert(Joins {
                choices: choices.iter().map(JoinChoice::key).collect(),
                arcs_ok,
            });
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
        // In the diagram (unsheared: `u` from the standing part), away along the bar when
        // below it, and away from the bar; where that way is not clear of the bars and the
        // laid rope, the first clear of: straight away from the bar, or either of those tilted
        // out of the knot plane, or straight out of it.
        let local = plane.to_local(&Point3::from(last));
        let (u, v) = (local.x - plan.skew * local.y, local.y);
        let (du, dv) = (u.signum() * f64::from(u8::from(v < 0.0)), v.signum());
        let diagram = |du: f64, dv: f64, dn: f64| {
            plane.e_bar * (du + plan.skew * dv) + plane.e_ad * dv + plane.e_n * dn
        };
        let c = (Point3::from(last) - origin).norm().max(plan.clearance_m);
        let exit = |away: Vector3<f64>| {
            last + away.try_normalize(1e-9).unwrap_or(plane.e_ad) * (EXIT_CLEARANCES * c)
        };
        let work = Work::of(plan, self.places.get(k).copied().flatten()?.link);
        let own = Work::own(work.as_ref());
        let from = Point3::from(last);
        let t_now = flight.trajectory.duration();
        let need = near_end_clearance(
            self.route_clearance,
            self.obstacles.clearance_at(&from, t_now, &own),
        );
        let candidates = [
            (du, dv, 0.0),
            (0.0, dv, 0.0),
            (du, dv, 1.0),
            (du, dv, -1.0),
            (0.0, dv, 1.0),
            (0.0, dv, -1.0),
            (0.0, 0.0, 1.0),
            (0.0, 0.0, -1.0),
        ];
        let out = candidates
            .iter()
            .map(|&(du, dv, dn)| exit(diagram(du, dv, dn)))
            .find(|out| {
                out.z >= 0.0
                    && self
                        .obstacles
                        .segment_clear([&from, &Point3::from(*out)], t_now, &own, need)
            })
            .unwrap_or_else(|| exit(diagram(du, dv, 0.0)));
        flight.fly_to(&at_rest(out), 0.0, tying);
        Some(t_end)
    }
}

/// A knot a vehicle has finished: the link it ends (whose rope the vehicle handled there) and
/// the knot's zone (origin and radius, m; see [`clearance::knot_zone`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct Work {
    link: usize,
    origin: Point3<f64>,
    zone: f64,
}

impl Work {
    /// Knot `plan`, finished, ending link `link`; `None` for a knot without a plane or a link.
    fn of(plan: &KnotPlan, link: Option<usize>) -> Option<Work> {
        let (origin, zone) = clearance::knot_zone(plan)?;
        Some(Work {
            link: link?,
            origin,
            zone,
        })
    }

    /// The rope a route may pass closer than its clearance: the link of the knot finished
    /// last, within its zone (the same exception the clearance check makes); none before the
    /// first knot.
    fn own(last: Option<&Work>) -> OwnWork<'_> {
        last.map_or_else(OwnWork::default, |w| OwnWork {
            links: std::slice::from_ref(&w.link),
            around: std::slice::from_ref(&w.origin),
            radius: w.zone,
        })
    }
}
