//! Input (thrust, body rate) and position (half-space) feasibility tests.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::roots::{self, MAX_DEGREE};
use super::{AxisPolynomial, Primitive};

/// Limits on the inputs of the vehicle, for
/// [`Primitive::check_input_feasibility`].
///
/// Thrusts are *mass-normalised* collective thrusts (m/s²): divide a thrust
/// in newtons by the vehicle mass in kilograms (the flight builder does so, with the rope
/// force taken off both thrust bounds).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InputLimits {
    /// Minimum mass-normalised collective thrust, m/s² (≥ 0 for a real
    /// vehicle; a positive value also bounds the body rate).
    pub thrust_min: f64,
    /// Maximum mass-normalised collective thrust, m/s².
    pub thrust_max: f64,
    /// Maximum body rate magnitude (roll/pitch; yaw is free), rad/s.
    pub body_rate_max: f64,
    /// Sections shorter than this (s) are no longer split by the interval
    /// bounds of the paper; they are then decided by the exact tests (see
    /// [`InputFeasibility`]). Values below `T / 65536` (including zero and
    /// NaN) are raised to `T / 65536` to bound the work.
    pub min_time_section: f64,
}

/// The verdict of [`Primitive::check_input_feasibility`]. The numeric codes
/// ([`InputFeasibility::code`]) are those of the reference implementation,
/// plus `4` for a proven body-rate violation.
///
/// Every verdict but `Indeterminable` is a proof: `Feasible` means the thrust
/// and body-rate limits hold over the whole of `[0, T]`; each `Infeasible…`
/// variant means the named limit is violated at some instant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum InputFeasibility {
    /// The inputs stay within the limits over the whole trajectory (proven).
    Feasible = 0,
    /// Neither feasibility nor infeasibility could be proven.
    Indeterminable = 1,
    /// The thrust exceeds `thrust_max` somewhere (proven).
    InfeasibleThrustHigh = 2,
    /// The thrust falls below `thrust_min` somewhere (proven).
    InfeasibleThrustLow = 3,
    /// The body rate exceeds `body_rate_max` somewhere (proven).
    InfeasibleBodyRate = 4,
}

impl InputFeasibility {
    /// The numeric code: 0 feasible, 1 indeterminable, 2 thrust too high,
    /// 3 thrust too low, 4 body rate too high.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// The verdict with the given [`code`](Self::code), if any.
    pub fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(Self::Feasible),
            1 => Some(Self::Indeterminable),
            2 => Some(Self::InfeasibleThrustHigh),
            3 => Some(Self::InfeasibleThrustLow),
            4 => Some(Self::InfeasibleBodyRate),
            _ => None,
        }
    }

    /// Whether infeasibility was proven.
    pub fn is_infeasible(self) -> bool {
        !matches!(self, Self::Feasible | Self::Indeterminable)
    }
}

/// Depth cap of the interval-bound recursion (a safety net; the effective
/// minimum section already bounds it to about 17 levels).
const MAX_SPLIT_DEPTH: u32 = 40;
/// The effective minimum section is at least `T / 2^MIN_SECTION_LOG2`.
const MIN_SECTION_LOG2: i32 = 16;
/// How many further halvings the exact tests may make below a minimum
/// section.
const MAX_PROOF_DEPTH: u32 = 16;
/// How many exact section tests one check may run in total.
const PROOF_BUDGET: u32 = 2048;
/// Divide-by-zero protection of the reference algorithm, on the squared
/// lower thrust bound, (m/s²)².
const MIN_THRUST_SQ: f64 = 1e-6;
/// Largest acceleration or jerk magnitude (m/s², m/s³) the check works with:
/// beyond it squares could overflow, and the verdict is `Indeterminable`.
const MAX_MAGNITUDE: f64 = 1e150;

/// Interior extremum times of one axis' acceleration (the real roots of its
/// jerk, a quadratic or lower-degree polynomial). Unused slots are NaN,
/// which every interval test rejects.
fn jerk_roots(axis: &AxisPolynomial) -> [f64; 2] {
    let (a, b, c) = (0.5 * axis.alpha, axis.beta, axis.gamma);
    if a != 0.0 {
        let disc = b * b - 4.0 * a * c;
        if disc < 0.0 {
            return [f64::NAN; 2];
        }
        let q = -0.5 * (b + disc.sqrt().copysign(b));
        if q == 0.0 {
            // b = 0 and c = 0: double root at the origin.
            return [0.0, f64::NAN];
        }
        [q / a, c / q]
    } else if b != 0.0 {
        [-c / b, f64::NAN]
    } else {
        // Constant jerk: no interior extremum.
        [f64::NAN; 2]
    }
}

/// What the interval test needs of one axis, derived once per check from
/// the primitive being checked (so nothing can be stale).
#[derive(Clone, Copy)]
struct AxisData {
    /// Acceleration in monomial form (ascending powers of t).
    acc: [f64; 4],
    /// Jerk in monomial form.
    jerk: [f64; 3],
    /// Gravity component, m/s².
    gravity: f64,
    /// Interior extremum times of the acceleration (NaN = none) and the
    /// values of `acc − gravity` there.
    peak_t: [f64; 2],
    peak_f: [f64; 2],
    /// Interior extremum time of the jerk (NaN = none) and jerk² there.
    jerk_peak_t: f64,
    jerk_peak_sq: f64,
}

impl AxisData {
    fn new(axis: &AxisPolynomial, gravity: f64) -> Self {
        let peak_t = jerk_roots(axis);
        let jerk_peak_t = if axis.alpha != 0.0 {
            -axis.beta / axis.alpha
        } else {
            f64::NAN
        };
        let j = axis.jerk(jerk_peak_t);
        Self {
            acc: [
                axis.a0,
                axis.gamma,
                0.5 * axis.beta,
                axis.alpha * (1.0 / 6.0),
            ],
            jerk: [axis.gamma, axis.beta, 0.5 * axis.alpha],
            gravity,
            peak_t,
            peak_f: peak_t.map(|t| axis.acceleration(t) - gravity),
            jerk_peak_t,
            jerk_peak_sq: j * j,
        }
    }
}

/// The quantities of the interval test at one instant.
#[derive(Clone, Copy)]
struct Sample {
    /// `acc − gravity` per axis, m/s².
    f: [f64; 3],
    /// Jerk² per axis, m²/s⁶.
    jerk_sq: [f64; 3],
    /// `|acc − gravity|`, m/s².
    thrust: f64,
}

/// The smaller of two values (plain compare-select; the check guarantees
/// finite values, see [`MAX_MAGNITUDE`]).
#[inline]
fn lower(a: f64, b: f64) -> f64 {
    if b < a { b } else { a }
}

/// The larger of two values (plain compare-select).
#[inline]
fn upper(a: f64, b: f64) -> f64 {
    if b > a { b } else { a }
}

/// Whether `Σ |c_k| T^k`, a bound on `|p(t)|` for `t ∈ [0, T]`, is at most
/// [`MAX_MAGNITUDE`] for the acceleration and the jerk of an axis.
fn bounded(data: &AxisData, duration: f64) -> bool {
    let bound = |c: &[f64]| {
        c.iter()
            .rev()
            .fold(0.0, |acc: f64, &c| acc * duration + c.abs())
    };
    bound(&data.acc) <= MAX_MAGNITUDE && bound(&data.jerk) <= MAX_MAGNITUDE
}

/// Per-call state of an input feasibility check.
struct InputCheck<'a> {
    primitive: &'a Primitive,
    axes: [AxisData; 3],
    gravity: Vector3<f64>,
    limits: InputLimits,
    min_section: f64,
    /// Remaining exact section tests.
    budget: u32,
}

/// Combines the verdicts of two halves, the first one tested first: an
/// infeasibility proven on either half wins (the first half's if both).
fn combine(first: InputFeasibility, second: impl FnOnce() -> InputFeasibility) -> InputFeasibility {
    use InputFeasibility::*;
    match first {
        Feasible => second(),
        Indeterminable => match second() {
            r if r.is_infeasible() => r,
            _ => Indeterminable,
        },
        r => r,
    }
}

impl InputCheck<'_> {
    fn sample(&self, t: f64) -> Sample {
        let mut f = [0.0; 3];
        let mut jerk_sq = [0.0; 3];
        let mut thrust_sq = 0.0;
        for ((fi, ji), ax) in f.iter_mut().zip(jerk_sq.iter_mut()).zip(self.axes.iter()) {
            *fi = roots::eval(&ax.acc, t) - ax.gravity;
            let j = roots::eval(&ax.jerk, t);
            *ji = j * j;
            thrust_sq += *fi * *fi;
        }
        Sample {
            f,
            jerk_sq,
            thrust: thrust_sq.sqrt(),
        }
    }

    /// The interval-bound test of the paper on `[t1, t2]`, given the
    /// samples at both ends.
    fn section(
        &mut self,
        t1: f64,
        t2: f64,
        s1: &Sample,
        s2: &Sample,
        depth: u32,
    ) -> InputFeasibility {
        use InputFeasibility::*;
        if t2 - t1 < self.min_section || depth >= MAX_SPLIT_DEPTH {
            return self.prove(t1, t2, 0);
        }
        let limits = self.limits;
        if s1.thrust > limits.thrust_max || s2.thrust > limits.thrust_max {
            return InfeasibleThrustHigh;
        }
        if s1.thrust < limits.thrust_min || s2.thrust < limits.thrust_min {
            return InfeasibleThrustLow;
        }

        let fmax_allowed_sq = limits.thrust_max * limits.thrust_max;
        let mut fmin_sq = 0.0;
        let mut fmax_sq = 0.0;
        let mut jmax_sq = 0.0;
        for (i, ax) in self.axes.iter().enumerate() {
            let (f1, f2) = (s1.f[i], s2.f[i]);
            let (mut v1, mut v2) = if f1 < f2 { (f1, f2) } else { (f2, f1) };
            for (&tp, &fp) in ax.peak_t.iter().zip(ax.peak_f.iter()) {
                if tp > t1 && tp < t2 {
                    v1 = lower(v1, fp);
                    v2 = upper(v2, fp);
                }
            }
            if v1 * v1 > fmax_allowed_sq || v2 * v2 > fmax_allowed_sq {
                return InfeasibleThrustHigh;
            }
            if v1 * v2 >= 0.0 {
                let m = lower(v1.abs(), v2.abs());
                fmin_sq += m * m;
            }
            let m = upper(v1.abs(), v2.abs());
            fmax_sq += m * m;

            let mut j_sq = upper(s1.jerk_sq[i], s2.jerk_sq[i]);
            if ax.jerk_peak_t > t1 && ax.jerk_peak_t < t2 {
                j_sq = upper(j_sq, ax.jerk_peak_sq);
            }
            jmax_sq += j_sq;
        }

        let fmin = fmin_sq.sqrt();
        let fmax = fmax_sq.sqrt();
        let w_bound = if fmin_sq > MIN_THRUST_SQ {
            (jmax_sq / fmin_sq).sqrt()
        } else {
            f64::INFINITY
        };
        if fmax < limits.thrust_min {
            return InfeasibleThrustLow;
        }
        if fmin > limits.thrust_max {
            return InfeasibleThrustHigh;
        }
        if fmin < limits.thrust_min
            || fmax > limits.thrust_max
            || w_bound > limits.body_rate_max
            || w_bound.is_nan()
        {
            let t_half = 0.5 * (t1 + t2);
            let s_half = self.sample(t_half);
            let first = self.section(t1, t_half, s1, &s_half, depth + 1);
            return combine(first, || self.section(t_half, t2, &s_half, s2, depth + 1));
        }
        Feasible
    }

    /// The exact test of a short section `[t1, t2]`: thrust bounds from the
    /// Bernstein enclosure of `|f|²`, refined to the exact extrema (roots of
    /// `d/dt |f|²`) when a limit is within the enclosure; a rigorous upper
    /// bound on the body rate; sampled body rates (a violation is a proof).
    /// Undecided sections are halved up to [`MAX_PROOF_DEPTH`] more times,
    /// within the overall budget.
    #[inline(never)]
    fn prove(&mut self, t1: f64, t2: f64, depth: u32) -> InputFeasibility {
        use InputFeasibility::*;
        if self.budget == 0 {
            return Indeterminable;
        }
        self.budget -= 1;
        let p = self.primitive;
        let h = t2 - t1;
        if h.is_nan() || h < 0.0 {
            return Indeterminable;
        }
        let limits = self.limits;

        // f(t1 + s) = Σ_k F[i][k] s^k per axis, and ḟ's coefficients.
        let mut f_coeffs = [[0.0; 4]; 3];
        let mut df_coeffs = [[0.0; 3]; 3];
        let mut f_sq = [0.0; MAX_DEGREE + 1];
        let mut tmp = [0.0; MAX_DEGREE + 1];
        for (((fc, dc), axis), ax) in f_coeffs
            .iter_mut()
            .zip(df_coeffs.iter_mut())
            .zip(p.axes.iter())
            .zip(self.axes.iter())
        {
            let [k0, k1, k2, k3] = axis.acceleration_taylor(t1);
            *fc = [k0 - ax.gravity, k1, k2, k3];
            *dc = [k1, 2.0 * k2, 3.0 * k3];
            roots::multiply(fc, fc, &mut tmp);
            for (s, t) in f_sq.iter_mut().zip(tmp.iter()) {
                *s += t;
            }
        }
        let f_sq = f_sq.get(..7).unwrap_or(&[]);

        // Thrust: a rigorous enclosure of |f|² first, exact extrema if needed.
        let lo_allowed_sq = if limits.thrust_min > 0.0 {
            limits.thrust_min * limits.thrust_min
        } else {
            f64::NEG_INFINITY
        };
        let hi_allowed_sq = if limits.thrust_max >= 0.0 {
            limits.thrust_max * limits.thrust_max
        } else {
            f64::NEG_INFINITY
        };
        let (mut f_lo_sq, f_hi_sq) = roots::bernstein_range(f_sq, h);
        if !(f_lo_sq >= lo_allowed_sq && f_hi_sq <= hi_allowed_sq) {
            let mut d = [0.0; 6];
            for (k, dk) in d.iter_mut().enumerate() {
                *dk = (k + 1) as f64 * f_sq.get(k + 1).copied().unwrap_or(0.0);
            }
            let critical = roots::real_roots_in(&d, 0.0, h);
            let mut f_lo = f64::INFINITY;
            let mut f_hi = f64::NEG_INFINITY;
            for &s in critical.as_slice().iter().chain([0.0, h].iter()) {
                let t = if s == h { t2 } else { t1 + s };
                let f = p.thrust(t, &self.gravity);
                f_lo = f_lo.min(f);
                f_hi = f_hi.max(f);
            }
            if f_hi > limits.thrust_max {
                return InfeasibleThrustHigh;
            }
            if f_lo < limits.thrust_min {
                return InfeasibleThrustLow;
            }
            f_lo_sq = f_lo * f_lo;
        }

        // Rigorous body-rate bound: ω² = |f × ḟ|² / |f|⁴ ≤ w² on the section
        // iff P = w² (|f|²)² − (|f|² |ḟ|² − (f·ḟ)²) ≥ 0 there (|f| > 0 is
        // established above); P (degree 12) is bounded below by its Bernstein
        // coefficients.
        if limits.body_rate_max == f64::INFINITY {
            return Feasible;
        }
        if f_lo_sq > MIN_THRUST_SQ && limits.body_rate_max >= 0.0 {
            let mut df_sq = [0.0; MAX_DEGREE + 1];
            let mut f_df = [0.0; MAX_DEGREE + 1];
            for (fc, dc) in f_coeffs.iter().zip(df_coeffs.iter()) {
                roots::multiply(dc, dc, &mut tmp);
                for (s, t) in df_sq.iter_mut().zip(tmp.iter()) {
                    *s += t;
                }
                roots::multiply(fc, dc, &mut tmp);
                for (s, t) in f_df.iter_mut().zip(tmp.iter()) {
                    *s += t;
                }
            }
            let w_sq = limits.body_rate_max * limits.body_rate_max;
            let mut p_coeffs = [0.0; MAX_DEGREE + 1];
            roots::multiply(f_sq, f_sq, &mut tmp);
            for (s, t) in p_coeffs.iter_mut().zip(tmp.iter()) {
                *s = w_sq * t;
            }
            roots::multiply(f_sq, df_sq.get(..5).unwrap_or(&[]), &mut tmp);
            for (s, t) in p_coeffs.iter_mut().zip(tmp.iter()) {
                *s -= t;
            }
            let f_df = f_df.get(..6).unwrap_or(&[]);
            roots::multiply(f_df, f_df, &mut tmp);
            for (s, t) in p_coeffs.iter_mut().zip(tmp.iter()) {
                *s += t;
            }
            if roots::bernstein_range(&p_coeffs, h).0 >= 0.0 {
                return Feasible;
            }
        }

        // Sampled body rates: a violation at any instant is a proof.
        for t in [t1, 0.5 * (t1 + t2), t2] {
            if p.body_rate(t, &self.gravity) > limits.body_rate_max {
                return InfeasibleBodyRate;
            }
        }

        if depth >= MAX_PROOF_DEPTH {
            return Indeterminable;
        }
        let t_half = 0.5 * (t1 + t2);
        let first = self.prove(t1, t_half, depth + 1);
        combine(first, || self.prove(t_half, t2, depth + 1))
    }
}

impl Primitive {
    /// Verifies the thrust and body-rate limits over the whole trajectory.
    ///
    /// First the recursive interval test of Mueller et al.: on a section the
    /// thrust is bounded from the per-axis acceleration extrema and the body
    /// rate by `|jerk|max / thrust_min_in_section`; undecided sections are
    /// halved down to `limits.min_time_section`. The verdict equals the
    /// reference implementation's whenever that one is determinate. Where
    /// the reference gives up (a section shorter than the minimum), this
    /// decides with exact tests instead: the thrust over the section from a
    /// Bernstein enclosure of `|f|²` (`f = acc − gravity`), refined to the
    /// exact extrema (roots of `d/dt |f|²`) when a limit lies inside the
    /// enclosure; the body rate `ω = |f × ḟ| / |f|²` proven within the limit
    /// by the Bernstein lower bound of the degree-12 polynomial
    /// `ω_max² |f|⁴ − |f × ḟ|²`, or proven violated by its value at the
    /// section's ends and middle; halving further where needed. Only proofs
    /// give `Feasible` or an `Infeasible…` verdict (up to floating-point
    /// rounding at exact ties).
    ///
    /// # Arguments
    /// * `limits` — thrust (m/s², mass-normalised), body rate (rad/s) and
    ///   minimum section (s);
    /// * `gravity` — gravitational acceleration, m/s², e.g. `(0, 0, −9.81)`.
    ///
    /// # Returns
    /// The verdict; `Indeterminable` if any limit is NaN, the gravity is not
    /// finite, or the acceleration or jerk exceed 1e150 (overflow guard).
    ///
    /// # Cost
    /// Typically 0.05–0.5 µs, a few µs when the exact tests are needed;
    /// bounded in the worst case (at most `2^17` minimum sections and 2048
    /// exact section tests, ~0.1 ms). No allocation.
    pub fn check_input_feasibility(
        &self,
        limits: &InputLimits,
        gravity: &Vector3<f64>,
    ) -> InputFeasibility {
        if limits.thrust_min.is_nan()
            || limits.thrust_max.is_nan()
            || limits.body_rate_max.is_nan()
            || !gravity.iter().all(|g| g.is_finite())
            || !self.axes.iter().all(AxisPolynomial::is_finite)
            || !(self.duration > 0.0 && self.duration.is_finite())
        {
            return InputFeasibility::Indeterminable;
        }
        let floor = self.duration * 2f64.powi(-MIN_SECTION_LOG2);
        let min_section = if limits.min_time_section >= floor {
            limits.min_time_section
        } else {
            floor
        };
        let [x, y, z] = &self.axes;
        let axes = [
            AxisData::new(x, gravity.x),
            AxisData::new(y, gravity.y),
            AxisData::new(z, gravity.z),
        ];
        if !axes.iter().all(|a| bounded(a, self.duration)) {
            return InputFeasibility::Indeterminable;
        }
        let mut check = InputCheck {
            primitive: self,
            axes,
            gravity: *gravity,
            limits: *limits,
            min_section,
            budget: PROOF_BUDGET,
        };
        let s0 = check.sample(0.0);
        let s_end = check.sample(self.duration);
        check.section(0.0, self.duration, &s0, &s_end, 0)
    }

    /// Whether the whole trajectory stays **strictly** on the side of the
    /// plane through `plane_point` (m) towards which `plane_normal` points.
    ///
    /// Exact: the signed distance `n · (p(t) − q)` is a quintic in `t`; it is
    /// tested at both ends, then bounded below by its Bernstein coefficients
    /// on `[0, T]` (a fast proof of feasibility), and otherwise minimised
    /// over the real roots of its derivative (a quartic, any degree handled).
    /// The normal need not be unit length; a zero or non-finite normal or
    /// point gives `false` (touching the plane counts as infeasible).
    ///
    /// Cost: about 30 ns on the fast path, under a microsecond otherwise.
    pub fn check_position_feasibility(
        &self,
        plane_point: &Vector3<f64>,
        plane_normal: &Vector3<f64>,
    ) -> bool {
        let mut c = [0.0; 6];
        for ((axis, &n), &q) in self
            .axes
            .iter()
            .zip(plane_normal.iter())
            .zip(plane_point.iter())
        {
            let m = axis.monomial_coefficients();
            for (ck, mk) in c.iter_mut().zip(m.iter()) {
                *ck += n * mk;
            }
            if let Some(c0) = c.first_mut() {
                *c0 -= n * q;
            }
        }
        if !c.iter().all(|x| x.is_finite()) {
            return false;
        }
        let t_end = self.duration;
        if !(roots::eval(&c, 0.0) > 0.0 && roots::eval(&c, t_end) > 0.0) {
            return false;
        }
        if roots::bernstein_range(&c, t_end).0 > 0.0 {
            return true;
        }
        let mut d = [0.0; 5];
        for (k, dk) in d.iter_mut().enumerate() {
            *dk = (k + 1) as f64 * c.get(k + 1).copied().unwrap_or(0.0);
        }
        roots::real_roots_in(&d, 0.0, t_end)
            .as_slice()
            .iter()
            .all(|&t| roots::eval(&c, t) > 0.0)
    }
}
