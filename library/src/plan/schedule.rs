//! Scheduling several vehicles so that every pair keeps its separation at all times.
//!
//! Vehicles are planned one after another in design order, each taking off at t = 0 from home.
//! Vehicle `i` gives way to every vehicle before it: the planner finds the first time `i` comes
//! closer than the pair's separation to an earlier vehicle, delays `i` by a hold (a hover) at a
//! rest point of its flight before the conflicting stretch (home before take-off, or any point
//! where a piece starts at rest), replans, and repeats. A conflict no hold can resolve is left
//! in the plan, where the clearance check reports it as a `vehicle-separation` violation naming
//! both vehicles and the time.
//!
//! The separation is guaranteed between samples too: positions are compared every
//! [`track::SAMPLE_DT`] seconds against the separation plus the distance the pair can close
//! in half a sample at both vehicles' top speeds.

use nalgebra::Vector3;
use rustc_hash::FxHashMap;

use crate::check::track::{self, Track};
use crate::design::Design;
use crate::motion::flight::starts_at_rest;
use crate::motion::hold::{Delay, Holds};
use crate::motion::trajectory::{SegmentKind, Trajectory};
use crate::plan::output::Plan;

/// Step of the hold durations tried (s).
pub const HOLD_STEP: f64 = 0.2;
/// Replans at most, over all vehicles, before the schedule is left as it is.
const MAX_REPLANS: usize = 200;

/// Plans with `plan_with` (the planner, given the holds of every vehicle) until no pair of
/// vehicles comes closer than its separation, or no hold helps; returns the last plan.
/// Cost: one plan per hold added (at most a few hundred), plus the sampled pair checks.
pub fn separate(design: &Design, mut plan_with: impl FnMut(&Holds) -> Plan) -> Plan {
    let mut holds = Holds::default();
    let mut plan = plan_with(&holds);
    let mut floors: FxHashMap<usize, Floor> = FxHashMap::default();
    let mut replans = 0;
    while replans < MAX_REPLANS {
        match next_step(design, &plan, &floors) {
            Step::Done => break,
            Step::Stuck(i, floor) => {
                floors.insert(i, floor);
            }
            Step::Hold(i, delay) => {
                let Some(v) = plan.vehicles.get(i) else { break };
                holds.add(&v.id.clone(), delay);
                plan = plan_with(&holds);
                replans += 1;
            }
        }
    }
    plan
}

/// Where a vehicle's schedule could not be fixed: conflicts before `t` are left alone and no
/// hold is placed at rest points up to `rest`.
#[derive(Debug, Clone, Copy)]
struct Floor {
    rest: usize,
    t: f64,
}

/// What to do next.
enum Step {
    /// Every pair is separated (or stuck).
    Done,
    /// Vehicle `i`'s first conflict cannot be resolved: skip past it.
    Stuck(usize, Floor),
    /// Vehicle `i` holds.
    Hold(usize, Delay),
}

/// A rest point of a flight: where a piece starts at rest.
#[derive(Debug, Clone, Copy)]
struct Rest {
    /// When the vehicle arrives there (s): the start of its hold, if any.
    arrive: f64,
    /// When the piece leaving it starts (s).
    leave: f64,
    pos: Vector3<f64>,
    kind: SegmentKind,
}

/// The rest points of a trajectory, in order (index = rest point number).
fn rest_points(trajectory: &Trajectory) -> Vec<Rest> {
    let mut out = Vec::new();
    let mut hold_start = None;
    for seg in &trajectory.segments {
        if seg.kind == SegmentKind::Hold {
            hold_start.get_or_insert(seg.t_start);
            continue;
        }
        if starts_at_rest(seg) {
            out.push(Rest {
                arrive: hold_start.unwrap_or(seg.t_start),
                leave: seg.t_start,
                pos: seg.state_local(0.0).pos,
                kind: seg.kind,
            });
        }
        hold_start = None;
    }
    out
}

/// The vehicle a flight gives way to: its trajectory, the distance it needs (m, sample
/// margin included) and its id.
struct Other<'a> {
    id: &'a str,
    trajectory: &'a Trajectory,
    need: f64,
}

/// A moment two vehicles are too close.
#[derive(Debug, Clone, Copy)]
struct Conflict {
    t: f64,
    other: usize,
    distance: f64,
}

/// A vehicle's position at `t` if it holds `h` seconds at `at` (s) of its trajectory.
fn delayed_position(trajectory: &Trajectory, at: f64, h: f64, t: f64) -> Option<Vector3<f64>> {
    let shifted = if t < at {
        t
    } else if t < at + h {
        at
    } else {
        t - h
    };
    trajectory.state(shifted).map(|s| s.pos)
}

/// The sample times in `[from, to]` at which the flight (held `h` s at `at`) is too close to
/// one of `others`, in time order. Samples are the multiples of [`track::SAMPLE_DT`].
fn conflicts<'a>(
    trajectory: &'a Trajectory,
    (at, h): (f64, f64),
    others: &'a [Other],
    (from, to): (f64, f64),
) -> impl Iterator<Item = Conflict> + 'a {
    let dt = track::SAMPLE_DT;
    let first = (from / dt).floor().max(0.0) as usize;
    let last = (to / dt).ceil().max(0.0) as usize;
    (first..=last).filter_map(move |k| {
        let t = k as f64 * dt;
        let p = delayed_position(trajectory, at, h, t)?;
        others.iter().enumerate().find_map(|(other, o)| {
            let q = o.trajectory.state(t)?.pos;
            let distance = (p - q).norm();
            (distance < o.need).then_some(Conflict { t, other, distance })
        })
    })
}

/// The first of [`conflicts`].
fn first_conflict(
    trajectory: &Trajectory,
    hold: (f64, f64),
    others: &[Other],
    window: (f64, f64),
) -> Option<Conflict> {
    conflicts(trajectory, hold, others, window).next()
}

/// The next hold to add, or the next conflict to give up on, or nothing left to do.
fn next_step(design: &Design, plan: &Plan, floors: &FxHashMap<usize, Floor>) -> Step {
    let limits: FxHashMap<&str, (f64, f64)> = design
        .vehicles
        .iter()
        .map(|v| (v.id.as_str(), (v.separation_m, v.speed_max)))
        .collect();
    let end = plan
        .vehicles
        .iter()
        .map(|v| v.trajectory.duration())
        .fold(0.0, f64::max);
    let sampled: Vec<Track>;
    let tracks: &[Track] = if plan.tracks.len() == plan.vehicles.len() {
        &plan.tracks
    } else {
        sampled = plan
            .vehicles
            .iter()
            .map(|v| Track::sample(&v.trajectory))
            .collect();
        &sampled
    };
    for (i, v) in plan.vehicles.iter().enumerate().skip(1) {
        let Some(&(sep, speed)) = limits.get(v.id.as_str()) else {
            continue;
        };
        let others: Vec<Other> = plan
            .vehicles
            .iter()
            .take(i)
            .filter_map(|o| {
                let &(sep_o, speed_o) = limits.get(o.id.as_str())?;
                Some(Other {
                    id: &o.id,
                    trajectory: &o.trajectory,
                    need: sep.max(sep_o) + (speed + speed_o) * track::SAMPLE_DT / 2.0,
                })
            })
            .collect();
        let floor = floors.get(&i).copied();
        let from = floor.map_or(0.0, |f| f.t);
        let traj = &v.trajectory;
        let from_sample = (from / track::SAMPLE_DT).floor().max(0.0) as usize;
        let first = others
            .iter()
            .zip(tracks)
            .enumerate()
            .filter_map(|(other, (o, track))| {
                let (s, distance) =
                    tracks
                        .get(i)?
                        .first_close(traj, (track, o.trajectory), o.need, from_sample)?;
                Some(Conflict {
                    t: s as f64 * track::SAMPLE_DT,
                    other,
                    distance,
                })
            })
            .min_by(|a, b| a.t.total_cmp(&b.t));
        let Some(conflict) = first else {
            continue;
        };
        let rests = rest_points(traj);
        // The stretch of the conflict: from the last rest point reached before it to the next.
        let stretch = rests.partition_point(|r| r.arrive <= conflict.t);
        let stretch_end = rests.get(stretch).map_or(f64::INFINITY, |r| r.arrive);
        let lowest = floor.map_or(0, |f| f.rest + 1);
        let closest = conflicts(
            traj,
            (0.0, 0.0),
            &others,
            (conflict.t, stretch_end.min(end)),
        )
        .filter(|c| c.other == conflict.other)
        .map(|c| c.distance)
        .fold(conflict.distance, f64::min);
        let candidates = (lowest..stretch).rev();
        for r in candidates {
            let Some(rest) = rests.get(r) else { continue };
            let steps = ((end - rest.leave).max(0.0) / HOLD_STEP).ceil() as usize + 1;
            for k in 1..=steps {
                let h = k as f64 * HOLD_STEP;
                let window = (rest.arrive, (stretch_end + h).min(end + h));
                if first_conflict(traj, (rest.leave, h), &others, window).is_none() {
                    let other = others.get(conflict.other).map_or("", |o| o.id);
                    let [x, y, z] = [rest.pos.x, rest.pos.y, rest.pos.z];
                    return Step::Hold(
                        i,
                        Delay {
                            rest_point: r,
                            t: rest.arrive,
                            duration: h,
                            gives_way_to: other.to_owned(),
                            reason: format!(
                                "vehicle {} holds at ({x:.2}, {y:.2}, {z:.2}) m before its {kind} piece to give way to vehicle {other}: from t = {t:.2} s they would come within {d:.3} m of each other, closer than the {need:.3} m needed (separation plus sampling margin)",
                                v.id,
                                kind = kind_name(rest.kind),
                                d = closest,
                                t = conflict.t,
                                need = others.get(conflict.other).map_or(0.0, |o| o.need),
                            ),
                        },
                    );
                }
            }
        }
        return Step::Stuck(
            i,
            Floor {
                rest: stretch.saturating_sub(1).max(lowest),
                t: stretch_end.min(end) + track::SAMPLE_DT,
            },
        );
    }
    Step::Done
}

/// The name of a piece kind, as in the plan JSON (`transit`, `approach`, …).
fn kind_name(kind: SegmentKind) -> String {
    format!("{kind:?}").to_lowercase()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::motion::flight::at_rest;
    use crate::motion::primitive::{Goal, Primitive};
    use crate::motion::trajectory::{Role, Shape};

    fn line(from: [f64; 3], to: [f64; 3], duration: f64) -> Trajectory {
        let mut t = Trajectory::default();
        let a = at_rest(Vector3::from(from));
        let b = at_rest(Vector3::from(to));
        let p = Primitive::generate(&a, &Goal::state(&b), duration).expect("valid primitive");
        t.push(duration, Shape::Polynomial(p), Role::transit(None));
        t
    }

    #[test]
    fn a_held_flight_waits_at_the_hold_point_then_flies_the_same_path_later() {
        let t = line([0.0, 0.0, 1.0], [4.0, 0.0, 1.0], 2.0);
        let p = |s| delayed_position(&t, 0.0, 3.0, s).expect("non-empty");
        assert_eq!(p(2.5), Vector3::new(0.0, 0.0, 1.0));
        let original = t.state(1.0).expect("non-empty").pos;
        assert!((p(4.0) - original).norm() < 1e-12);
        assert!((p(10.0) - Vector3::new(4.0, 0.0, 1.0)).norm() < 1e-9);
    }

    #[test]
    fn the_first_conflict_is_the_earliest_sample_below_the_needed_distance() {
        // Two vehicles cross 4 m lines in 2 s: they meet in the middle at t = 1 s.
        let a = line([0.0, 0.0, 1.0], [4.0, 0.0, 1.0], 2.0);
        let b = line([2.0, -2.0, 1.0], [2.0, 2.0, 1.0], 2.0);
        let others = [Other {
            id: "a",
            trajectory: &a,
            need: 1.0,
        }];
        let c = first_conflict(&b, (0.0, 0.0), &others, (0.0, 3.0)).expect("they meet");
        assert!(c.t > 0.5 && c.t < 1.0, "first too close at {}", c.t);
        assert!(c.distance < 1.0);
        // Held at home until a has passed, b never comes closer than 1 m.
        assert!(first_conflict(&b, (0.0, 2.5), &others, (0.0, 6.0)).is_none());
    }

    #[test]
    fn rest_points_start_at_home_and_count_every_piece_leaving_rest() {
        let mut t = line([0.0, 0.0, 1.0], [1.0, 0.0, 1.0], 1.0);
        let p = Primitive::generate(
            &at_rest(Vector3::new(1.0, 0.0, 1.0)),
            &Goal::state(&at_rest(Vector3::new(1.0, 1.0, 1.0))),
            1.0,
        )
        .expect("valid primitive");
        t.push(1.0, Shape::Polynomial(p), Role::transit(None));
        let rests = rest_points(&t);
        assert_eq!(rests.len(), 2);
        assert_eq!(rests.first().map(|r| r.leave), Some(0.0));
        assert_eq!(
            rests.get(1).map(|r| r.pos),
            Some(Vector3::new(1.0, 0.0, 1.0))
        );
    }
}
