//! Building a vehicle's trajectory piece by piece: minimum-jerk primitives timed until they
//! are proven feasible, cross arcs checked against the vehicle's limits.

use nalgebra::{Point3, Vector3};

use crate::check::clearance::{Obstacles, OwnWork};
use crate::check::feasibility::{Code, Violation};
use crate::design::Vehicle;
use crate::motion::cross::CrossArc;
use crate::motion::hold::Delay;
use crate::motion::primitive::{
    AxisPolynomial, Goal, InputFeasibility, InputLimits, Primitive, State,
};
use crate::motion::trajectory::{Role, RopeForce, Segment, SegmentKind, Shape, Trajectory};

/// Gravity in the world frame (m/s²).
pub const GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);
/// Smallest section of the recursive input-feasibility test (s).
const MIN_TIME_SECTION: f64 = 0.02;
/// Duration growth factor between attempts when a primitive is not proven feasible.
const STRETCH: f64 = 1.25;
/// Shorter durations, as fractions of the first guess, tried first when a piece must also
/// satisfy a geometric preference.
const SHORTER: [f64; 3] = [0.5, 0.65, 0.8];
/// Attempts before a primitive is reported as not provably feasible.
pub const ATTEMPTS: usize = 12;
/// Stretches of the first guess tried for a piece that must also satisfy a geometric
/// preference (see [`FlightBuilder::feasible_piece`]).
pub const PREFER_STRETCHES: usize = 3;
/// Sampling period of route clearance checks (s).
const ROUTE_DT: f64 = 0.05;
/// Heights of the stop points tried above (then below) start and goal when the direct way is
/// blocked (m): below is the way out from under a laid rope.
const ROUTE_LIFTS: [f64; 6] = [1.0, 2.0, 4.0, 8.0, -1.0, -2.0];
/// Samples per arc for the limit checks.
const ARC_SAMPLES: usize = 32;
/// Speed (m/s) and acceleration (m/s²) below which a state counts as at rest.
const REST_TOLERANCE: f64 = 1e-6;

/// A vehicle's limits in the units the primitive tests use.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Mass (kg).
    pub mass: f64,
    /// Collective thrust bounds (N).
    pub thrust_min_n: f64,
    /// Collective thrust bounds (N).
    pub thrust_max_n: f64,
    /// Body-rate bound (rad/s).
    pub body_rate: f64,
    /// Speed bound (m/s).
    pub speed: f64,
}

impl Limits {
    /// The limits of a design vehicle.
    pub fn of(v: &Vehicle) -> Limits {
        Limits {
            mass: v.mass_kg,
            thrust_min_n: v.thrust_min_n,
            thrust_max_n: v.thrust_max_n,
            body_rate: v.body_rate_max,
            speed: v.speed_max,
        }
    }

    /// Mass-normalised input limits with `rope_force` (N) pulling on the vehicle: the thrust
    /// window shrinks by the rope force on both sides (conservative for any rope direction).
    fn input(&self, rope_force: f64) -> InputLimits {
        InputLimits {
            thrust_min: (self.thrust_min_n + rope_force) / self.mass,
            thrust_max: (self.thrust_max_n - rope_force) / self.mass,
            body_rate_max: self.body_rate,
            min_time_section: MIN_TIME_SECTION,
        }
    }
}

/// Builds one vehicle's trajectory and collects the limit violations of its pieces.
pub struct FlightBuilder<'a> {
    /// The trajectory so far.
    pub trajectory: Trajectory,
    /// Violations found while building.
    pub violations: Vec<Violation>,
    /// The holds made so far, with their start times (see [`FlightBuilder::holding`]).
    pub delays: Vec<Delay>,
    vehicle: &'a str,
    limits: Limits,
    start: State,
    /// The holds to make, by rest point.
    holds: &'a [Delay],
    /// Rest points passed so far.
    rests: usize,
}

impl<'a> FlightBuilder<'a> {
    /// Starts at rest at `home`.
    pub fn new(vehicle: &'a Vehicle) -> FlightBuilder<'a> {
        FlightBuilder {
            trajectory: Trajectory::default(),
            violations: Vec::new(),
            delays: Vec::new(),
            vehicle: &vehicle.id,
            limits: Limits::of(vehicle),
            start: at_rest(Vector3::from(vehicle.home)),
            holds: &[],
            rests: 0,
        }
    }

    /// Makes the given holds: before the piece leaving rest point `rest_point` (0 = home, then
    /// every piece that starts at rest, see [`starts_at_rest`]), the vehicle hovers for the
    /// hold's duration. The holds made are in [`FlightBuilder::delays`], with their times.
    pub fn holding(self, holds: &'a [Delay]) -> FlightBuilder<'a> {
        FlightBuilder { holds, ..self }
    }

    /// The state where the next piece starts.
    pub fn current(&self) -> State {
        self.trajectory.end_state().unwrap_or(self.start)
    }

    /// Flies from the current state to `goal` avoiding bars and laid rope: directly if the
    /// primitive keeps `clearance` (m) from every obstacle (the vehicle's `own` work excepted)
    /// and stays above the ground, otherwise through the first collision-free route of stop
    /// points above the start and the goal (rest-to-rest primitives fly straight lines). If no
    /// route is clear the direct piece is flown and the clearance check reports it.
    pub fn route_to(
        &mut self,
        goal: &State,
        obstacles: &Obstacles,
        clearance: f64,
        own: &OwnWork,
        role: Role,
    ) {
        let start = self.current();
        let ends = [Point3::from(start.pos), Point3::from(goal.pos)];
        let t0 = self.trajectory.duration();
        // The ends are where they must be: within `clearance` of an end closer to an obstacle
        // than that, the route asks a little less than the end has; elsewhere all of it.
        let at_ends = obstacles
            .clearance_at(&ends[0], t0, own)
            .min(obstacles.clearance_at(&ends[1], t0, own));
        let near_ends = near_end_clearance(clearance, at_ends);
        let clear = |p: &Primitive| {
            let (a, b) = (p.state(0.0), p.state(p.duration()));
            if is_at_rest(&a) && is_at_rest(&b) {
                // Rest to rest, a minimum-jerk piece flies the straight line between its ends
                // (to within what the rest tolerance lets it stray).
                let stray = 2.0 * REST_TOLERANCE * (p.duration() + p.duration().powi(2));
                let line = [Point3::from(a.pos), Point3::from(b.pos)];
                let segment_clear = |[x, y]: [Point3<f64>; 2], gap: f64| {
                    obstacles.segment_clear([&x, &y], t0, own, gap + stray)
                };
                return line.iter().all(|x| x.z >= -1e-9)
                    && segment_clear(line, near_ends)
                    && (near_ends >= clearance
                        || away_from(line, &ends, clearance)
                            .into_iter()
                            .all(|part| segment_clear(part, clearance)));
            }
            let n = (p.duration() / ROUTE_DT).ceil().max(1.0) as usize;
            let path: Vec<Point3<f64>> = (0..=n)
                .map(|i| Point3::from(p.position(p.duration() * i as f64 / n as f64)))
                .collect();
            let away = || -> Vec<Point3<f64>> {
                path.iter()
                    .filter(|x| ends.iter().all(|e| (*x - e).norm() > clearance))
                    .copied()
                    .collect()
            };
            path.iter().all(|x| x.z >= -1e-9)
                && obstacles.path_clear(&path, t0, own, near_ends)
                && (near_ends >= clearance || obstacles.path_clear(&away(), t0, own, clearance))
        };
        let direct = self.timed(&start, goal, 0.0, role.rope_force);
        if direct.as_ref().is_some_and(|(p, _)| clear(p)) {
            self.push_timed(direct, role);
            return;
        }
        for lift in ROUTE_LIFTS {
            let up = Vector3::z() * lift;
            let stops = [at_rest(start.pos + up), at_rest(goal.pos + up)];
            let mut from = start;
            let mut pieces = Vec::new();
            for to in stops.iter().chain(std::iter::once(goal)) {
                match self.timed(&from, to, 0.0, role.rope_force) {
                    Some(piece) if clear(&piece.0) => pieces.push(piece),
                    _ => break,
                }
                from = *to;
            }
            if pieces.len() == stops.len() + 1 {
                for piece in pieces {
                    self.push_timed(Some(piece), role);
                }
                return;
            }
        }
        self.push_timed(direct, role);
    }

    /// Flies a minimum-jerk primitive from the current state to `goal`, at least `min_duration`
    /// long, stretched until it is proven within the vehicle's thrust, body-rate and speed
    /// limits (or reported).
    pub fn fly_to(&mut self, goal: &State, min_duration: f64, role: Role) {
        let start = self.current();
        let piece = self.timed(&start, goal, min_duration, role.rope_force);
        self.push_timed(piece, role);
    }

    /// A primitive from `start` to `goal`, at least `min_duration` long, proven within the
    /// vehicle's limits under `rope_force` and taken by `accept`; `None` if no duration tried
    /// gives one. Nothing is flown: see [`Self::push_piece`].
    ///
    /// Durations tried: shorter ones first (they wander less), then `stretches` stretches of the
    /// first guess by 1.25 each (at most [`ATTEMPTS`]); a longer piece between the same states
    /// mostly swings wider, so a few ([`PREFER_STRETCHES`]) usually do.
    pub fn feasible_piece(
        &self,
        start: &State,
        goal: &State,
        min_duration: f64,
        rope_force: RopeForce,
        stretches: usize,
        accept: &mut dyn FnMut(&Primitive) -> bool,
    ) -> Option<Primitive> {
        let (input, duration, goal_spec) = self.first_guess(start, goal, min_duration, rope_force);
        SHORTER
            .iter()
            .map(|f| duration * f)
            .chain((0..stretches.min(ATTEMPTS)).map(|i| duration * STRETCH.powi(i as i32)))
            .map_while(|d| Primitive::generate(start, &goal_spec, d).ok())
            .find(|p| self.problem(p, &input).is_none() && accept(p))
    }

    /// What every duration tried from `start` to `goal` shares: the input limits under the
    /// larger rope force at either end, the first guess of the duration (at least
    /// `min_duration`) and the goal.
    fn first_guess(
        &self,
        start: &State,
        goal: &State,
        min_duration: f64,
        rope_force: RopeForce,
    ) -> (InputLimits, f64, Goal) {
        let force = rope_force.at(&goal.pos).max(rope_force.at(&start.pos));
        let duration = initial_duration(start, goal, &self.limits).max(min_duration);
        (self.limits.input(force), duration, Goal::state(goal))
    }

    /// Why `p` is not proven within the limits (`input`, and the speed limit): the input
    /// verdict and the speed (NaN where the inputs already fail); `None` if it is proven.
    fn problem(&self, p: &Primitive, input: &InputLimits) -> Option<(InputFeasibility, f64)> {
        let verdict = p.check_input_feasibility(input, &GRAVITY);
        // The exact speed bound costs a root search: only for pieces that pass the inputs.
        let speed = if verdict != InputFeasibility::Feasible {
            f64::NAN
        } else if p.speed_within(self.limits.speed) {
            0.0 // proven within the limit, mostly without the exact maximum
        } else {
            p.max_speed()
        };
        (verdict != InputFeasibility::Feasible || speed > self.limits.speed)
            .then_some((verdict, speed))
    }

    /// The primitive from `start` to `goal` of exactly `duration` seconds if it is proven within
    /// the vehicle's limits under `rope_force`.
    pub fn piece_of_duration(
        &self,
        start: &State,
        goal: &State,
        duration: f64,
        rope_force: RopeForce,
    ) -> Option<Primitive> {
        let p = Primitive::generate(start, &Goal::state(goal), duration).ok()?;
        let force = rope_force.at(&goal.pos).max(rope_force.at(&start.pos));
        let feasible = p.check_input_feasibility(&self.limits.input(force), &GRAVITY)
            == InputFeasibility::Feasible;
        (feasible && p.speed_within(self.limits.speed)).then_some(p)
    }

    /// The vehicle's limits.
    pub fn limits(&self) -> Limits {
        self.limits
    }

    /// Appends a primitive already proven feasible (by [`Self::feasible_piece`]).
    pub fn push_piece(&mut self, piece: Primitive, role: Role) {
        self.trajectory
            .push(piece.duration(), Shape::Polynomial(piece), role);
    }

    /// The primitive from `start` to `goal`, at least `min_duration` long, stretched until it
    /// is proven feasible; with the limit it still breaks if none could be proven.
    fn timed(
        &self,
        start: &State,
        goal: &State,
        min_duration: f64,
        rope_force: RopeForce,
    ) -> Option<(Primitive, Option<(InputFeasibility, f64)>)> {
        let (input, duration, goal_spec) = self.first_guess(start, goal, min_duration, rope_force);
        let mut last = None;
        for i in 0..ATTEMPTS {
            let Ok(p) = Primitive::generate(start, &goal_spec, duration * STRETCH.powi(i as i32))
            else {
                break;
            };
            match self.problem(&p, &input) {
                None => return Some((p, None)),
                problem => last = Some((p, problem)),
            }
        }
        last
    }

    /// Appends a timed primitive, reporting the limit it breaks if it was not proven feasible.
    fn push_timed(
        &mut self,
        piece: Option<(Primitive, Option<(InputFeasibility, f64)>)>,
        role: Role,
    ) {
        let Some((p, problem)) = piece else {
            self.violations.push(
                Violation::new(
                    Code::VehicleUnproven,
                    "no trajectory piece could be generated between these states",
                )
                .with_vehicle(self.vehicle)
                .at(self.trajectory.duration()),
            );
            return;
        };
        if is_at_rest(&p.state(0.0)) {
            self.hold_at_rest_point(&p, role);
        }
        if let Some((verdict, speed)) = problem {
            let t = self.trajectory.duration();
            let (code, what) = match verdict {
                InputFeasibility::InfeasibleThrustHigh => (
                    Code::VehicleThrustHigh,
                    "needs more thrust than the vehicle has".to_owned(),
                ),
                InputFeasibility::InfeasibleThrustLow => (
                    Code::VehicleThrustLow,
                    "needs less thrust than the vehicle's minimum".to_owned(),
                ),
                InputFeasibility::InfeasibleBodyRate => (
                    Code::VehicleBodyRate,
                    "needs a faster body rate than the vehicle's limit".to_owned(),
                ),
                _ if speed > self.limits.speed => (
                    Code::VehicleSpeed,
                    format!(
                        "reaches {speed:.2} m/s, above the vehicle's {:.2} m/s",
                        self.limits.speed
                    ),
                ),
                _ => (
                    Code::VehicleUnproven,
                    "could not be proven within the vehicle's thrust and body-rate limits"
                        .to_owned(),
                ),
            };
            self.violations.push(
                Violation::new(
                    code,
                    format!(
                        "{:?} piece at t = {t:.2} s {what}, even stretched to {:.1} s",
                        role.kind,
                        p.duration()
                    ),
                )
                .with_vehicle(self.vehicle)
                .at(t),
            );
        }
        let d = p.duration();
        self.trajectory.push(d, Shape::Polynomial(p), role);
    }

    /// Counts the rest point `p` leaves and hovers there first if a hold is due.
    fn hold_at_rest_point(&mut self, p: &Primitive, role: Role) {
        let rest = self.rests;
        self.rests += 1;
        let Some(hold) = self.holds.iter().find(|h| h.rest_point == rest) else {
            return;
        };
        let here = p.position(0.0);
        let axis = |p0| AxisPolynomial {
            p0,
            ..AxisPolynomial::default()
        };
        let Ok(hover) = Primitive::new([axis(here.x), axis(here.y), axis(here.z)], hold.duration)
        else {
            return;
        };
        self.delays.push(Delay {
            t: self.trajectory.duration(),
            ..hold.clone()
        });
        self.trajectory.push(
            hold.duration,
            Shape::Polynomial(hover),
            role.as_kind(SegmentKind::Hold),
        );
    }

    /// Flies `duration` seconds of a cross arc, checking its thrust, body rate and speed.
    pub fn fly_arc(&mut self, arc: CrossArc, duration: f64, role: Role) {
        let rope_force = role.rope_force;
        let t0 = self.trajectory.duration();
        let speed = arc.radius * arc.omega;
        let mut worst: Option<(Code, String, f64)> = None;
        if speed > self.limits.speed {
            worst = Some((
                Code::VehicleSpeed,
                format!(
                    "flies at {speed:.2} m/s, above the vehicle's {:.2} m/s",
                    self.limits.speed
                ),
                0.0,
            ));
        }
        for i in 0..=ARC_SAMPLES {
            if worst.is_some() {
                break;
            }
            let t = duration * i as f64 / ARC_SAMPLES as f64;
            let s = arc.state(t);
            let input = self.limits.input(rope_force.at(&s.pos));
            let f = s.acc - GRAVITY;
            let thrust = f.norm();
            let rate = f.cross(&arc.jerk(t)).norm() / (thrust * thrust).max(1e-12);
            worst = if thrust > input.thrust_max {
                Some((
                    Code::VehicleThrustHigh,
                    format!(
                        "needs {thrust:.2} m/s² of thrust, above {:.2}",
                        input.thrust_max
                    ),
                    t,
                ))
            } else if thrust < input.thrust_min {
                Some((
                    Code::VehicleThrustLow,
                    format!(
                        "needs {thrust:.2} m/s² of thrust, below {:.2}",
                        input.thrust_min
                    ),
                    t,
                ))
            } else if rate > input.body_rate_max {
                Some((
                    Code::VehicleBodyRate,
                    format!(
                        "needs a body rate of {rate:.2} rad/s, above {:.2}",
                        input.body_rate_max
                    ),
                    t,
                ))
            } else {
                None
            };
        }
        if let Some((code, what, t)) = worst {
            self.violations.push(
                Violation::new(code, format!("cross arc at t = {:.2} s {what}", t0 + t))
                    .with_vehicle(self.vehicle)
                    .at(t0 + t),
            );
        }
        self.fly_arc_checked(arc, duration, role);
    }

    /// Flies `duration` seconds of a cross arc already checked: one the vehicle flew within
    /// its limits at the same orientation, speed and rope forces (see [`Self::fly_arc`]).
    pub fn fly_arc_checked(&mut self, arc: CrossArc, duration: f64, role: Role) {
        self.trajectory
            .push(duration, Shape::Arc(arc), role.as_kind(SegmentKind::Cross));
    }
}

/// A first guess of a primitive's duration from its distance and the vehicle's speed and
/// acceleration margins (s); the feasibility loop stretches it as needed.
fn initial_duration(start: &State, goal: &State, limits: &Limits) -> f64 {
    let distance = (goal.pos - start.pos).norm();
    let accel = ((limits.thrust_max_n / limits.mass) - GRAVITY.norm()).max(0.5) * 0.5;
    let by_speed = 1.875 * distance / (0.8 * limits.speed);
    let by_accel = (5.8 * distance / accel).sqrt();
    by_speed.max(by_accel).max(0.2)
}

/// Whether a state is at rest (zero velocity and acceleration, within rounding).
fn is_at_rest(s: &State) -> bool {
    s.vel.norm() <= REST_TOLERANCE && s.acc.norm() <= REST_TOLERANCE
}

/// Whether a piece is a polynomial (not a hold) that starts at rest: such pieces start at the
/// rest points where a vehicle can hold to give way (see [`crate::plan::schedule`]).
pub fn starts_at_rest(seg: &Segment) -> bool {
    matches!(seg.shape, Shape::Polynomial(_))
        && seg.kind != SegmentKind::Hold
        && is_at_rest(&seg.state_local(0.0))
}

/// The clearance (m) a move asks near an end that has `at_end` (m) from the nearest obstacle:
/// all of `clearance`, or, where the end is itself closer than that, a little less than it has
/// (the end is where it must be).
pub fn near_end_clearance(clearance: f64, at_end: f64) -> f64 {
    if at_end < clearance {
        0.95 * at_end
    } else {
        clearance
    }
}

/// The parts of the segment `[a, b]` farther than `r` (m) from each of `ends`: the segment less
/// the balls of radius `r` around them, as up to three segments. Cost: O(1).
fn away_from([a, b]: [Point3<f64>; 2], ends: &[Point3<f64>; 2], r: f64) -> Vec<[Point3<f64>; 2]> {
    let d = b - a;
    let len2 = d.norm_squared();
    // The parameter intervals of [0, 1] inside each ball, sorted.
    let mut inside: Vec<(f64, f64)> = ends
        .iter()
        .filter_map(|e| {
            if len2 <= 0.0 {
                return ((a - e).norm() <= r).then_some((0.0, 1.0));
            }
            let m = (e - a).dot(&d) / len2;
            let h2 = r * r - ((a + d * m) - e).norm_squared();
            (h2 > 0.0).then(|| {
                let w = (h2 / len2).sqrt();
                ((m - w).max(0.0), (m + w).min(1.0))
            })
        })
        .filter(|(lo, hi)| lo < hi)
        .collect();
    inside.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut out = Vec::new();
    let mut from = 0.0;
    for (lo, hi) in inside {
        if lo > from {
            out.push([a + d * from, a + d * lo]);
        }
        from = f64::max(from, hi);
    }
    if from < 1.0 {
        out.push([a + d * from, b]);
    }
    out
}

/// The state of a vehicle hovering at `pos`.
pub fn at_rest(pos: Vector3<f64>) -> State {
    State {
        pos,
        vel: Vector3::zeros(),
        acc: Vector3::zeros(),
    }
}
