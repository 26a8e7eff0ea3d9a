//! Choosing a knot's joins: where each cross arc ends, where the next one begins, and the
//! minimum-jerk join between them, so that the flown knot stays within the vehicle's limits,
//! keeps d from its bar, and reads as the knot's P-data in its plane and in every slightly
//! tilted view (a generic diagram, see [`crate::knot::topology::pdata_generic_in`]).
//!
//! The choices depend on each other: where one join leaves the next arc decides what the joins
//! after it can do. So they are found by a depth-first search over the trims of
//! [`EVEN_TRIMS`] and [`UNEVEN_TRIMS`], with a bounded number of candidate joins, in up to
//! three passes ([`PASSES`]): every join keeping d from the bar and reading alike in every
//! view; then letting a join come closer where none there keeps d (the clearance check
//! reports how close it comes); last, reading the P-data in the knot plane only (the topology
//! proof then reports the diagram as not generic), so that the path still ties the knot.

use std::f64::consts::PI;

use nalgebra::Point3;

use crate::check::clearance::CLEARANCE_TOLERANCE_M;
use crate::knot::pdata::PData;
use crate::knot::plane::KnotPlane;
use crate::knot::topology::{TopologyWorkspace, pdata_from_path_in, tilted_views_agree};
use crate::motion::cross::CrossArc;
use crate::motion::flight::{ATTEMPTS, FlightBuilder, PREFER_STRETCHES};
use crate::motion::primitive::Primitive;
use crate::motion::trajectory::RopeForce;

use super::cache::{EVEN_TRIMS, UNEVEN_TRIMS};
use super::planner::ARC_TRIM;
use super::proof::{extend_path, sample_into};

/// Candidate joins one search may try (each a [`FlightBuilder::feasible_piece`]); a knot whose
/// joins all work at once tries one per join.
const MAX_CANDIDATES: usize = 600;

/// Largest angle (degrees) between the way the rope came to a visited point and the way it
/// leaves at a hairpin (see [`JoinSearch::hairpin`]).
const HAIRPIN_DEG: f64 = 45.0;

/// What the joins of one search pass must do.
#[derive(Debug, Clone, Copy)]
struct Pass {
    /// Every join keeps d from the bar; otherwise joins that keep d are tried first at each
    /// join, then the others.
    keep_d: bool,
    /// The path reads as the P-data in the tilted views too, not only in the knot plane.
    generic: bool,
}

/// The passes of a search, in order.
const PASSES: [Pass; 3] = [
    Pass {
        keep_d: true,
        generic: true,
    },
    Pass {
        keep_d: false,
        generic: true,
    },
    Pass {
        keep_d: false,
        generic: false,
    },
];

/// The join chosen after one cross arc.
#[derive(Debug, Clone)]
pub(super) struct JoinChoice {
    /// Angle trimmed from the end of the arc (rad).
    pub(super) end_trim: f64,
    /// How long the arc is flown, from its start trim to `end_trim` (s).
    pub(super) end: f64,
    /// Angle trimmed from the start of the next arc (rad).
    pub(super) next_trim: f64,
    /// The join, from the arc's end to the next arc's start.
    pub(super) join: Primitive,
}

impl JoinChoice {
    /// What a cache keeps of it: `(end trim, next trim, duration)`.
    pub(super) fn key(&self) -> (f64, f64, f64) {
        (self.end_trim, self.next_trim, self.join.duration())
    }
}

/// One knot's join search: its arcs (whole, in flying order), what the path must read after
/// each arc, and what the joins must keep.
pub(super) struct JoinSearch<'a> {
    /// The vehicle flying the knot (its limits and holds).
    pub(super) flight: &'a FlightBuilder<'a>,
    /// The knot's cross arcs.
    pub(super) arcs: &'a [CrossArc],
    /// The P-data the flown path must have once arc `i + 1` is flown, for each join `i`.
    pub(super) targets: &'a [Option<PData>],
    /// The knot plane.
    pub(super) plane: KnotPlane,
    /// Distance from the bar axis the joins keep (m).
    pub(super) bar_clearance: f64,
    /// Rope force on the joins.
    pub(super) rope_force: RopeForce,
    /// Speed along the arcs (m/s).
    pub(super) speed: f64,
}

impl JoinSearch<'_> {
    /// The joins of `cached` (a knot of the same geometry flown before), rebuilt; `None` if
    /// one of them no longer builds within the limits.
    pub(super) fn replay(&self, cached: &[(f64, f64, f64)]) -> Option<Vec<JoinChoice>> {
        let mut start_trim = ARC_TRIM;
        let mut out = Vec::with_capacity(cached.len());
        for (i, &(end_trim, next_trim, duration)) in cached.iter().enumerate() {
            let (arc, next) = (self.arcs.get(i)?, self.arcs.get(i + 1)?);
            let flying = arc.trimmed(start_trim);
            let end = flying.duration_for(PI - end_trim - start_trim);
            let join = self.flight.piece_of_duration(
                &flying.state(end),
                &next.trimmed(next_trim).state(0.0),
                duration,
                self.rope_force,
            )?;
            out.push(JoinChoice {
                end_trim,
                end,
                next_trim,
                join,
            });
            start_trim = next_trim;
        }
        Some(out)
    }

    /// Chooses every join, given the knot's rope `drawn` before its first arc (its standing
    /// part). Returns the joins and whether they are all there; if not, the longest run of
    /// joins found from the first arc on (the rest are left to the caller).
    /// Cost: at most [`MAX_CANDIDATES`] candidate joins per pass, each a feasibility search
    /// and up to five topology readings of the path so far per duration tried.
    pub(super) fn run(&self, drawn: &[Point3<f64>]) -> (Vec<JoinChoice>, bool) {
        let mut deepest = Vec::new();
        for pass in PASSES {
            let mut state = Dfs {
                budget: MAX_CANDIDATES,
                drawn: drawn.to_vec(),
                out: Vec::new(),
                deepest: Vec::new(),
            };
            if self.dfs(0, ARC_TRIM, pass, &mut state) {
                return (state.out, true);
            }
            if state.deepest.len() > deepest.len() || deepest.is_empty() {
                deepest = state.deepest;
            }
        }
        (deepest, false)
    }

    /// Places join `i` and all after it, from arc `i` flown from `start_trim`.
    fn dfs(&self, i: usize, start_trim: f64, pass: Pass, state: &mut Dfs) -> bool {
        if i + 1 >= self.arcs.len() {
            return true;
        }
        let keep: &[bool] = if pass.keep_d { &[true] } else { &[true, false] };
        let (first, then) = if self.hairpin(i) {
            (&UNEVEN_TRIMS[..], &EVEN_TRIMS[..])
        } else {
            (&EVEN_TRIMS[..], &UNEVEN_TRIMS[..])
        };
        for &keep_d in keep {
            for &trims in first.iter().chain(then) {
                if state.budget == 0 {
                    return false;
                }
                state.budget -= 1;
                let need = Pass {
                    keep_d,
                    generic: pass.generic,
                };
                let Some(choice) = self.candidate(i, start_trim, trims, need, &state.drawn) else {
                    continue;
                };
                let len = state.drawn.len();
                self.draw(i, start_trim, &choice, &mut state.drawn);
                state.out.push(choice);
                if state.out.len() > state.deepest.len() {
                    state.deepest.clone_from(&state.out);
                }
                if self.dfs(i + 1, trims.1, pass, state) {
                    return true;
                }
                state.out.pop();
                state.drawn.truncate(len);
            }
        }
        false
    }

    /// Whether arcs `i` and `i + 1` meet at a hairpin: the rope passes through the knot plane
    /// there and leaves within [`HAIRPIN_DEG`] of the way it came.
    fn hairpin(&self, i: usize) -> bool {
        let (Some(arc), Some(next)) = (self.arcs.get(i), self.arcs.get(i + 1)) else {
            return false;
        };
        // `e_par` points from an arc's end back to its start.
        let through = arc.e_perp.dot(&next.e_perp) < 0.0;
        through && -arc.e_par.dot(&next.e_par) > HAIRPIN_DEG.to_radians().cos()
    }

    /// Appends arc `i` as flown up to `choice`'s end, and its join, to `path`.
    fn draw(&self, i: usize, start_trim: f64, choice: &JoinChoice, path: &mut Vec<Point3<f64>>) {
        if let Some(arc) = self.arcs.get(i) {
            let flying = arc.trimmed(start_trim);
            sample_into(path, choice.end, |t| flying.state(t).pos);
        }
        sample_into(path, choice.join.duration(), |t| choice.join.position(t));
    }

    /// The join after arc `i` (flown from `start_trim`) with the given trims: the shortest one
    /// within the limits that keeps d from the bar (if `need.keep_d`) and after which the
    /// path, with the next arc, reads as the target P-data in the knot plane and (if
    /// `need.generic`) in every tilted view.
    fn candidate(
        &self,
        i: usize,
        start_trim: f64,
        (end_trim, next_trim): (f64, f64),
        need: Pass,
        drawn: &[Point3<f64>],
    ) -> Option<JoinChoice> {
        let (arc, next) = (self.arcs.get(i)?, self.arcs.get(i + 1)?);
        let want = self.targets.get(i)?.as_ref()?;
        let flying = arc.trimmed(start_trim);
        let end = flying.duration_for(PI - end_trim - start_trim);
        let to = next.trimmed(next_trim);
        let min = (end_trim * arc.radius + next_trim * next.radius) / self.speed;
        let origin = self.plane.origin.coords;
        let mut ws = TopologyWorkspace::new();
        // The path before the join (the rope so far, then this arc to its end) and after it
        // (the next arc) are the same for every duration tried: sampled once.
        let mut head = drawn.to_vec();
        sample_into(&mut head, end, |t| flying.state(t).pos);
        let mut tail = Vec::new();
        sample_into(&mut tail, to.duration_for(PI - ARC_TRIM - next_trim), |t| {
            to.state(t).pos
        });
        let mut path = Vec::new();
        let mut clean = |join: &Primitive| {
            if need.keep_d
                && join.min_distance_to_line(&origin, &self.plane.e_bar)
                    < self.bar_clearance - CLEARANCE_TOLERANCE_M
            {
                return false;
            }
            path.clone_from(&head);
            sample_into(&mut path, join.duration(), |t| join.position(t));
            extend_path(&mut path, tail.iter().copied());
            pdata_from_path_in(&path, &self.plane, &mut ws).is_ok_and(|got| &got == want)
                && (!need.generic || tilted_views_agree(&path, &self.plane, want, &mut ws).is_ok())
        };
        let (from, goal) = (flying.state(end), to.state(0.0));
        // A generic join is short; the last resort may also be long (and curl).
        let stretches = if need.generic {
            PREFER_STRETCHES
        } else {
            ATTEMPTS
        };
        let join = self.flight.feasible_piece(
            &from,
            &goal,
            min,
            self.rope_force,
            stretches,
            &mut clean,
        )?;
        // Its duration to the nanosecond, so that every knot of this geometry flies the same
        // join, whichever found it first (see `JoinKey`).
        let rounded = (join.duration() * 1e9).round() / 1e9;
        let join = self
            .flight
            .piece_of_duration(&from, &goal, rounded, self.rope_force)
            .filter(|j| clean(j))
            .unwrap_or(join);
        Some(JoinChoice {
            end_trim,
            end,
            next_trim,
            join,
        })
    }
}

/// The state of one depth-first pass.
struct Dfs {
    /// Candidate joins left.
    budget: usize,
    /// The knot's rope as drawn so far.
    drawn: Vec<Point3<f64>>,
    /// The joins chosen so far.
    out: Vec<JoinChoice>,
    /// The longest run of joins found.
    deepest: Vec<JoinChoice>,
}
