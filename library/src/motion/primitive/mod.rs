//! State-to-state minimum-jerk quadcopter trajectory primitives.
//!
//! Implements the motion primitives of Mueller, Hehn & D'Andrea, *"A
//! computationally efficient algorithm for state-to-state quadrocopter
//! trajectory generation and feasibility verification"* (IROS 2013): each
//! Cartesian axis independently follows the quintic polynomial that
//! minimises the integral of the squared jerk while moving from a fully
//! specified start state (position, velocity, acceleration) to a goal in
//! which any component may be left free, in a fixed duration `T`.
//!
//! * [`Primitive::generate`] solves the boundary-value problem in closed form
//!   (a few dozen flops per axis) for every combination of fixed / free end
//!   position, velocity and acceleration.
//! * [`Primitive::check_input_feasibility`] verifies the collective thrust and
//!   body-rate limits by recursive interval bounds, as in the paper, and then
//!   goes further where it can *prove* a verdict (see [`InputFeasibility`]).
//! * [`Primitive::check_position_feasibility`] decides exactly whether the
//!   trajectory stays strictly inside a half-space.
//! * [`Primitive::max_speed`] gives the exact maximum speed.
//!
//! All quantities are SI: metres, seconds, m/s, m/s², rad/s. Thrust is the
//! *mass-normalised* collective thrust, i.e. the magnitude of `acc − gravity`
//! in m/s². Time `t` is measured from the start of the primitive; evaluating
//! outside `[0, T]` extrapolates the polynomials.
//!
//! Nothing in this module allocates, performs I/O or panics on its inputs.

mod feasibility;
pub mod roots;

pub use feasibility::{InputFeasibility, InputLimits};

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A kinematic state of the vehicle: position (m), velocity (m/s) and
/// acceleration (m/s²), all in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Position, m.
    pub pos: Vector3<f64>,
    /// Velocity, m/s.
    pub vel: Vector3<f64>,
    /// Acceleration, m/s².
    pub acc: Vector3<f64>,
}

impl State {
    /// A state at rest (zero velocity and acceleration) at `pos` (m).
    pub fn at_rest(pos: Vector3<f64>) -> Self {
        Self {
            pos,
            vel: Vector3::zeros(),
            acc: Vector3::zeros(),
        }
    }
}

/// The goal of a primitive: each component of the end position (m), velocity
/// (m/s) and acceleration (m/s²) is either fixed (`Some`) or free (`None`).
///
/// Free components are chosen optimally (minimum jerk cost) by
/// [`Primitive::generate`]. The default goal leaves everything free.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Goal {
    /// End position per axis, m; `None` = free.
    pub pos: [Option<f64>; 3],
    /// End velocity per axis, m/s; `None` = free.
    pub vel: [Option<f64>; 3],
    /// End acceleration per axis, m/s²; `None` = free.
    pub acc: [Option<f64>; 3],
}

/// Wraps every component of `v` in `Some`.
fn fixed(v: &Vector3<f64>) -> [Option<f64>; 3] {
    [Some(v.x), Some(v.y), Some(v.z)]
}

impl Goal {
    /// Everything free (the zero-cost goal: the primitive keeps a constant
    /// acceleration).
    pub fn free() -> Self {
        Self::default()
    }

    /// The full state fixed: position, velocity and acceleration.
    pub fn state(state: &State) -> Self {
        Self {
            pos: fixed(&state.pos),
            vel: fixed(&state.vel),
            acc: fixed(&state.acc),
        }
    }

    /// Only the end position (m) fixed; velocity and acceleration free.
    pub fn position(pos: Vector3<f64>) -> Self {
        Self {
            pos: fixed(&pos),
            ..Self::default()
        }
    }

    /// Only the end velocity (m/s) fixed; position and acceleration free.
    pub fn velocity(vel: Vector3<f64>) -> Self {
        Self {
            vel: fixed(&vel),
            ..Self::default()
        }
    }

    /// Only the end acceleration (m/s²) fixed; position and velocity free.
    pub fn acceleration(acc: Vector3<f64>) -> Self {
        Self {
            acc: fixed(&acc),
            ..Self::default()
        }
    }

    /// End position (m) and velocity (m/s) fixed; acceleration free.
    pub fn position_velocity(pos: Vector3<f64>, vel: Vector3<f64>) -> Self {
        Self {
            pos: fixed(&pos),
            vel: fixed(&vel),
            ..Self::default()
        }
    }

    /// End velocity (m/s) and acceleration (m/s²) fixed; position free.
    pub fn velocity_acceleration(vel: Vector3<f64>, acc: Vector3<f64>) -> Self {
        Self {
            vel: fixed(&vel),
            acc: fixed(&acc),
            ..Self::default()
        }
    }
}

/// Errors of [`Primitive::generate`] and [`Primitive::new`].
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PrimitiveError {
    /// An input is NaN or infinite.
    #[error("`{field}` is {value}, but it must be a finite number")]
    NonFinite {
        /// Which input, e.g. `"start.vel.y"`, `"goal.pos.x"`, `"duration"`.
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// The duration is zero or negative.
    #[error("`duration` is {duration} s, but it must be strictly positive")]
    NonPositiveDuration {
        /// The offending duration, s.
        duration: f64,
    },
    /// The closed-form coefficients overflowed (the duration is too short
    /// for the requested change of state, or the inputs are huge).
    #[error(
        "the coefficients of axis {axis} are not finite: `duration` = {duration} s is too short \
         for the requested change of state"
    )]
    Overflow {
        /// Axis index (0 = x, 1 = y, 2 = z).
        axis: usize,
        /// The duration, s.
        duration: f64,
    },
}

/// Halvings of the interval tried by [`Primitive::speed_within`] before the exact maximum.
pub const SPEED_SUBDIVISIONS: u32 = 3;

const INV_6: f64 = 1.0 / 6.0;
const INV_24: f64 = 1.0 / 24.0;
const INV_120: f64 = 1.0 / 120.0;

/// One axis of a primitive: the quintic
/// `p(t) = p0 + v0 t + a0 t²/2 + gamma t³/6 + beta t⁴/24 + alpha t⁵/120`.
///
/// Units: `p0` m, `v0` m/s, `a0` m/s², `gamma` m/s³ (initial jerk), `beta`
/// m/s⁴ (initial snap), `alpha` m/s⁵ (constant crackle).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct AxisPolynomial {
    /// Initial position, m.
    pub p0: f64,
    /// Initial velocity, m/s.
    pub v0: f64,
    /// Initial acceleration, m/s².
    pub a0: f64,
    /// Fifth derivative (constant), m/s⁵.
    pub alpha: f64,
    /// Initial fourth derivative (snap), m/s⁴.
    pub beta: f64,
    /// Initial third derivative (jerk), m/s³.
    pub gamma: f64,
}

impl AxisPolynomial {
    /// The minimum-jerk axis from `(p0, v0, a0)` to the goal components
    /// `(pf, vf, af)` (`None` = free) in `duration` s (> 0, checked by the
    /// caller).
    ///
    /// Free components follow from the optimality conditions (Pontryagin):
    /// free end position ⇒ `alpha = 0`; free end velocity ⇒ snap(T) = 0;
    /// free end acceleration ⇒ jerk(T) = 0.
    fn minimum_jerk(
        [p0, v0, a0]: [f64; 3],
        pf: Option<f64>,
        vf: Option<f64>,
        af: Option<f64>,
        duration: f64,
    ) -> Self {
        let t = duration;
        let t2 = t * t;
        let t3 = t2 * t;
        let t4 = t3 * t;
        let t5 = t4 * t;
        // Differences to the free (zero-jerk) motion.
        let dp = pf.map(|pf| pf - p0 - v0 * t - 0.5 * a0 * t2);
        let dv = vf.map(|vf| vf - v0 - a0 * t);
        let da = af.map(|af| af - a0);
        let (alpha, beta, gamma) = match (dp, dv, da) {
            (Some(dp), Some(dv), Some(da)) => (
                (60.0 * t2 * da - 360.0 * t * dv + 720.0 * dp) / t5,
                (-24.0 * t3 * da + 168.0 * t2 * dv - 360.0 * t * dp) / t5,
                (3.0 * t4 * da - 24.0 * t3 * dv + 60.0 * t2 * dp) / t5,
            ),
            (Some(dp), Some(dv), None) => (
                (-120.0 * t * dv + 320.0 * dp) / t5,
                (72.0 * t2 * dv - 200.0 * t * dp) / t5,
                (-12.0 * t3 * dv + 40.0 * t2 * dp) / t5,
            ),
            (Some(dp), None, Some(da)) => (
                (-15.0 * t2 * da + 90.0 * dp) / (2.0 * t5),
                (15.0 * t3 * da - 90.0 * t * dp) / (2.0 * t5),
                (-3.0 * t4 * da + 30.0 * t2 * dp) / (2.0 * t5),
            ),
            (None, Some(dv), Some(da)) => (
                0.0,
                (6.0 * t * da - 12.0 * dv) / t3,
                (-2.0 * t2 * da + 6.0 * t * dv) / t3,
            ),
            (Some(dp), None, None) => (20.0 * dp / t5, -20.0 * dp / t4, 10.0 * dp / t3),
            (None, Some(dv), None) => (0.0, -3.0 * dv / t3, 3.0 * dv / t2),
            (None, None, Some(da)) => (0.0, 0.0, da / t),
            (None, None, None) => (0.0, 0.0, 0.0),
        };
        Self {
            p0,
            v0,
            a0,
            alpha,
            beta,
            gamma,
        }
    }

    /// Whether all six coefficients are finite.
    pub fn is_finite(&self) -> bool {
        [self.p0, self.v0, self.a0, self.alpha, self.beta, self.gamma]
            .iter()
            .all(|x| x.is_finite())
    }

    /// Position at time `t` (s), m.
    #[inline]
    pub fn position(&self, t: f64) -> f64 {
        self.p0
            + t * (self.v0
                + t * (0.5 * self.a0
                    + t * (INV_6 * self.gamma
                        + t * (INV_24 * self.beta + t * INV_120 * self.alpha))))
    }

    /// Velocity at time `t` (s), m/s.
    #[inline]
    pub fn velocity(&self, t: f64) -> f64 {
        self.v0
            + t * (self.a0
                + t * (0.5 * self.gamma + t * (INV_6 * self.beta + t * INV_24 * self.alpha)))
    }

    /// Acceleration at time `t` (s), m/s².
    #[inline]
    pub fn acceleration(&self, t: f64) -> f64 {
        self.a0 + t * (self.gamma + t * (0.5 * self.beta + t * INV_6 * self.alpha))
    }

    /// Jerk at time `t` (s), m/s³.
    #[inline]
    pub fn jerk(&self, t: f64) -> f64 {
        self.gamma + t * (self.beta + t * 0.5 * self.alpha)
    }

    /// Snap (fourth derivative) at time `t` (s), m/s⁴.
    #[inline]
    pub fn snap(&self, t: f64) -> f64 {
        self.beta + t * self.alpha
    }

    /// The mean squared jerk `(1/T) ∫₀ᵀ jerk(t)² dt` over `[0, duration]`,
    /// m²/s⁶. Closed form, a dozen flops; NaN for `duration = 0`.
    pub fn cost(&self, duration: f64) -> f64 {
        let (a, b, g, t) = (self.alpha, self.beta, self.gamma, duration);
        let t2 = t * t;
        g * g
            + b * g * t
            + (b * b + a * g) * t2 / 3.0
            + a * b * t2 * t / 4.0
            + a * a * t2 * t2 / 20.0
    }

    /// The position polynomial in monomial form: `[c0, …, c5]` with
    /// `p(t) = Σ c_k t^k` (ascending powers of `t`, `t` in s).
    pub fn monomial_coefficients(&self) -> [f64; 6] {
        [
            self.p0,
            self.v0,
            self.a0 / 2.0,
            self.gamma / 6.0,
            self.beta / 24.0,
            self.alpha / 120.0,
        ]
    }

    /// Velocity in monomial form (ascending powers, degree 4).
    fn velocity_coefficients(&self) -> [f64; 5] {
        [
            self.v0,
            self.a0,
            self.gamma / 2.0,
            self.beta / 6.0,
            self.alpha / 24.0,
        ]
    }

    /// Taylor coefficients of the acceleration about `t`:
    /// `acc(t + s) = k0 + k1 s + k2 s² + k3 s³`.
    fn acceleration_taylor(&self, t: f64) -> [f64; 4] {
        [
            self.acceleration(t),
            self.jerk(t),
            self.snap(t) / 2.0,
            self.alpha / 6.0,
        ]
    }
}

/// A three-axis minimum-jerk trajectory of fixed duration.
///
/// Created by [`Primitive::generate`] (or [`Primitive::new`]); immutable.
/// Every query is pure and computes what it needs from the coefficients
/// (nothing is cached, so no result can go stale). Serialises as
/// `{ axes, duration }`; deserialisation validates like [`Primitive::new`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "PrimitiveParts")]
pub struct Primitive {
    axes: [AxisPolynomial; 3],
    duration: f64,
}

/// The unvalidated serialised form of a [`Primitive`].
#[derive(Deserialize)]
struct PrimitiveParts {
    axes: [AxisPolynomial; 3],
    duration: f64,
}

impl TryFrom<PrimitiveParts> for Primitive {
    type Error = PrimitiveError;

    fn try_from(parts: PrimitiveParts) -> Result<Self, Self::Error> {
        Self::new(parts.axes, parts.duration)
    }
}

/// Field names used in error messages, `[quantity][axis]`.
const START_FIELDS: [[&str; 3]; 3] = [
    ["start.pos.x", "start.pos.y", "start.pos.z"],
    ["start.vel.x", "start.vel.y", "start.vel.z"],
    ["start.acc.x", "start.acc.y", "start.acc.z"],
];
const GOAL_FIELDS: [[&str; 3]; 3] = [
    ["goal.pos.x", "goal.pos.y", "goal.pos.z"],
    ["goal.vel.x", "goal.vel.y", "goal.vel.z"],
    ["goal.acc.x", "goal.acc.y", "goal.acc.z"],
];

/// Fails on the first non-finite value of `values`, naming it by `names`.
fn check_finite(values: [f64; 3], names: &[&'static str; 3]) -> Result<(), PrimitiveError> {
    for (&value, &field) in values.iter().zip(names.iter()) {
        if !value.is_finite() {
            return Err(PrimitiveError::NonFinite { field, value });
        }
    }
    Ok(())
}

/// Fails on the first non-finite fixed value of `values`.
fn check_finite_opt(
    values: &[Option<f64>; 3],
    names: &[&'static str; 3],
) -> Result<(), PrimitiveError> {
    check_finite(values.map(|v| v.unwrap_or(0.0)), names)
}

/// Fails unless `duration` is finite and strictly positive.
fn check_duration(duration: f64) -> Result<(), PrimitiveError> {
    if !duration.is_finite() {
        return Err(PrimitiveError::NonFinite {
            field: "duration",
            value: duration,
        });
    }
    if duration <= 0.0 {
        return Err(PrimitiveError::NonPositiveDuration { duration });
    }
    Ok(())
}

impl Primitive {
    /// The minimum-jerk primitive from `start` to `goal` in `duration` s.
    ///
    /// Each axis independently minimises `∫₀ᵀ jerk² dt` subject to the start
    /// state and the fixed goal components; free goal components are chosen
    /// optimally. Closed form: about 100 flops, no allocation.
    ///
    /// # Errors
    /// * [`PrimitiveError::NonFinite`] if a start component, a fixed goal
    ///   component or the duration is NaN or infinite;
    /// * [`PrimitiveError::NonPositiveDuration`] if `duration ≤ 0`;
    /// * [`PrimitiveError::Overflow`] if the coefficients overflow (absurdly
    ///   short durations).
    pub fn generate(start: &State, goal: &Goal, duration: f64) -> Result<Self, PrimitiveError> {
        let start_parts: [[f64; 3]; 3] = [start.pos.into(), start.vel.into(), start.acc.into()];
        for (values, names) in start_parts.iter().zip(START_FIELDS.iter()) {
            check_finite(*values, names)?;
        }
        let goal_parts = [&goal.pos, &goal.vel, &goal.acc];
        for (values, names) in goal_parts.iter().zip(GOAL_FIELDS.iter()) {
            check_finite_opt(values, names)?;
        }
        check_duration(duration)?;

        let [p, v, a] = start_parts;
        let axis = |i: usize| {
            AxisPolynomial::minimum_jerk(
                [
                    p.get(i).copied().unwrap_or(0.0),
                    v.get(i).copied().unwrap_or(0.0),
                    a.get(i).copied().unwrap_or(0.0),
                ],
                goal.pos.get(i).copied().flatten(),
                goal.vel.get(i).copied().flatten(),
                goal.acc.get(i).copied().flatten(),
                duration,
            )
        };
        Self::new([axis(0), axis(1), axis(2)], duration)
    }

    /// Assembles a primitive from explicit axis polynomials (e.g. computed
    /// elsewhere) and a duration in s.
    ///
    /// # Errors
    /// [`PrimitiveError::NonFinite`] / [`PrimitiveError::NonPositiveDuration`]
    /// for a bad duration, [`PrimitiveError::Overflow`] if a coefficient is
    /// not finite.
    pub fn new(axes: [AxisPolynomial; 3], duration: f64) -> Result<Self, PrimitiveError> {
        check_duration(duration)?;
        if let Some(axis) = axes.iter().position(|a| !a.is_finite()) {
            return Err(PrimitiveError::Overflow { axis, duration });
        }
        Ok(Self { axes, duration })
    }

    /// The duration `T`, s.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The three axis polynomials (x, y, z).
    pub fn axes(&self) -> &[AxisPolynomial; 3] {
        &self.axes
    }

    /// Applies `f` to each axis.
    #[inline]
    fn map(&self, f: impl Fn(&AxisPolynomial) -> f64) -> Vector3<f64> {
        let [x, y, z] = &self.axes;
        Vector3::new(f(x), f(y), f(z))
    }

    /// Position at time `t` (s), m.
    pub fn position(&self, t: f64) -> Vector3<f64> {
        self.map(|a| a.position(t))
    }

    /// Velocity at time `t` (s), m/s.
    pub fn velocity(&self, t: f64) -> Vector3<f64> {
        self.map(|a| a.velocity(t))
    }

    /// Acceleration at time `t` (s), m/s².
    pub fn acceleration(&self, t: f64) -> Vector3<f64> {
        self.map(|a| a.acceleration(t))
    }

    /// Jerk at time `t` (s), m/s³.
    pub fn jerk(&self, t: f64) -> Vector3<f64> {
        self.map(|a| a.jerk(t))
    }

    /// The full state (position, velocity, acceleration) at time `t` (s).
    pub fn state(&self, t: f64) -> State {
        State {
            pos: self.position(t),
            vel: self.velocity(t),
            acc: self.acceleration(t),
        }
    }

    /// The cost: sum over the axes of the mean squared jerk
    /// `(1/T) ∫₀ᵀ jerk² dt`, m²/s⁶.
    pub fn cost(&self) -> f64 {
        self.axes.iter().map(|a| a.cost(self.duration)).sum()
    }

    /// The mass-normalised collective thrust `|acc(t) − gravity|` at time `t`
    /// (s), m/s². `gravity` is the gravitational acceleration, e.g.
    /// `(0, 0, −9.81)` m/s².
    pub fn thrust(&self, t: f64, gravity: &Vector3<f64>) -> f64 {
        (self.acceleration(t) - gravity).norm()
    }

    /// The magnitude of the body rate (rad/s) needed at time `t` (s) to turn
    /// the thrust direction: `|f × ḟ| / |f|²` with `f = acc − gravity`,
    /// `ḟ = jerk`. This is the roll/pitch rate; yaw is free. Infinite when the
    /// thrust vanishes while the jerk does not, NaN when both vanish.
    pub fn body_rate(&self, t: f64, gravity: &Vector3<f64>) -> f64 {
        let f = self.acceleration(t) - gravity;
        let df = self.jerk(t);
        f.cross(&df).norm() / f.norm_squared()
    }

    /// Monomial coefficients of `|v(t)|²` (degree 8, ascending powers of t).
    fn speed_squared_coefficients(&self) -> [f64; roots::MAX_DEGREE + 1] {
        let mut speed_sq = [0.0; roots::MAX_DEGREE + 1];
        let mut tmp = [0.0; roots::MAX_DEGREE + 1];
        for axis in &self.axes {
            let v = axis.velocity_coefficients();
            roots::multiply(&v, &v, &mut tmp);
            for (s, t) in speed_sq.iter_mut().zip(tmp.iter()) {
                *s += t;
            }
        }
        speed_sq
    }

    /// Whether the speed stays within `limit` (m/s) over `[0, T]`, decided exactly: by the
    /// Bernstein coefficients of `|v(t)|²` on the interval and on up to
    /// [`SPEED_SUBDIVISIONS`]-fold halvings of it (a polynomial lies within the hull of its
    /// Bernstein coefficients, and equals them at the ends), and only when those cannot tell,
    /// by [`Primitive::max_speed`]. Cost: a few dozen flops when the first hull decides.
    pub fn speed_within(&self, limit: f64) -> bool {
        let speed_sq = self.speed_squared_coefficients();
        let mut hull = [0.0; roots::MAX_DEGREE + 1];
        let n = roots::bernstein(&speed_sq[..9], self.duration, &mut hull);
        let bound = limit.max(0.0).powi(2);
        roots::bernstein_at_most(&hull[..n], bound, SPEED_SUBDIVISIONS)
            .unwrap_or_else(|| self.max_speed() <= limit)
    }

    /// The exact maximum speed `max |velocity(t)|` over `t ∈ [0, T]`, m/s.
    ///
    /// Evaluates the speed at both ends and at the real roots in `(0, T)` of
    /// `d/dt |v|²`, a degree-7 polynomial (see [`roots::real_roots_in`]).
    /// Cost: about a microsecond; no allocation.
    pub fn max_speed(&self) -> f64 {
        let speed_sq = self.speed_squared_coefficients();
        // d/dt |v|^2, degree 7.
        let mut deriv = [0.0; 8];
        for (k, d) in deriv.iter_mut().enumerate() {
            *d = (k + 1) as f64 * speed_sq.get(k + 1).copied().unwrap_or(0.0);
        }
        let critical = roots::real_roots_in(&deriv, 0.0, self.duration);
        critical
            .as_slice()
            .iter()
            .chain([0.0, self.duration].iter())
            .map(|&t| self.velocity(t).norm())
            .fold(0.0, f64::max)
    }

    /// The exact smallest distance (m) from the piece's path over `[0, T]` to the infinite line
    /// through `point` along `direction` (m; any non-zero length): a lower bound of its
    /// distance to a bar of that axis, so `min_distance_to_line(..) − radius` bounds its
    /// clearance from the bar's surface from below.
    ///
    /// The squared distance is a degree-10 polynomial in `t`; it is evaluated at both ends and
    /// at the real roots in `(0, T)` of its derivative (see [`roots::real_roots_in`]). A zero or
    /// non-finite direction gives NaN. Cost: a few microseconds; no allocation.
    pub fn min_distance_to_line(&self, point: &Vector3<f64>, direction: &Vector3<f64>) -> f64 {
        let Some(e) = direction
            .try_normalize(0.0)
            .filter(|e| e.iter().all(|x| x.is_finite()))
        else {
            return f64::NAN;
        };
        // q(t) = p(t) − point, per axis, and its part across the line r = q − (q·e) e.
        let q: [[f64; 6]; 3] = std::array::from_fn(|i| {
            let mut c = self.axes[i].monomial_coefficients();
            c[0] -= point[i];
            c
        });
        let along: [f64; 6] = std::array::from_fn(|k| (0..3).map(|i| e[i] * q[i][k]).sum());
        let mut sq = [0.0; 11];
        for (c, &ei) in q.iter().zip(e.iter()) {
            let r: [f64; 6] = std::array::from_fn(|k| c[k] - ei * along[k]);
            for (j, rj) in r.iter().enumerate() {
                for (k, rk) in r.iter().enumerate() {
                    sq[j + k] += rj * rk;
                }
            }
        }
        let deriv: [f64; 10] = std::array::from_fn(|k| (k + 1) as f64 * sq[k + 1]);
        // The distance itself at the candidates, free of the expanded square's cancellation.
        let across = |t: f64| {
            let d = self.position(t) - point;
            (d - e * d.dot(&e)).norm()
        };
        roots::real_roots_in(&deriv, 0.0, self.duration)
            .as_slice()
            .iter()
            .chain([0.0, self.duration].iter())
            .map(|&t| across(t))
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests;
