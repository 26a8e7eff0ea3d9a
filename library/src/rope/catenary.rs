//! The catenary: the shape and tensions of a rope hanging under its own weight between two ends
//! (paper §IV-B, eq. 5-6).
//!
//! In the vertical plane through both ends, with `x` horizontal from the start and `z` up, the
//! rope follows
//!
//! ```text
//! z(x) = a cosh((x - x0)/a) - a cosh(x0/a),      a = H / w  (metres)
//! ```
//!
//! where `H` is the (constant) horizontal tension, `w` the weight per metre and `x0` the
//! horizontal position of the vertex. The parameter `a` (the paper's `f̄h`) is the unique root of
//! eq. 6, `(2a sinh(dx/2a))² + dz² − l² = 0`, for a rope longer than its chord. The tension at
//! the higher end is `w a cosh(dx/(2a) + atanh(|dz|/l))` (eq. 5 with the parenthesis where it
//! belongs), and the two end tensions differ by exactly `w |dz|`.
//!
//! [`solve`] finds `a` to full double precision for any representable input (very slack,
//! nearly taut, nearly vertical ropes included) without overflow, and [`between`] places the
//! result between two points of the world frame (z up, gravity along −z).
//!
//! Everything here is pure arithmetic: no allocation except [`Catenary3::sample`], no I/O.

use nalgebra::{Point3, Vector3};
use schemars::JsonSchema;
use serde::Serialize;

/// Why an input was rejected (see [`CatenaryError::Invalid`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum InvalidReason {
    /// The value is NaN or infinite.
    NotFinite,
    /// The value must be strictly greater than zero.
    NotPositive,
    /// The value must be greater than or equal to zero.
    Negative,
}

impl std::fmt::Display for InvalidReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::NotFinite => "a finite number",
            Self::NotPositive => "greater than zero",
            Self::Negative => "zero or greater",
        })
    }
}

/// Why no catenary could be computed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error, Serialize, JsonSchema)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum CatenaryError {
    /// The rope is not longer than the straight line between its ends: it cannot hang there.
    /// This is a feasibility violation of the caller's configuration, not a numerical failure.
    #[error(
        "the rope ({length} m) is not longer than the straight distance between its ends \
         ({chord} m), so it cannot hang between them"
    )]
    TooShort {
        /// Rope length (m).
        length: f64,
        /// Straight-line distance between the ends (m).
        chord: f64,
    },
    /// An argument is NaN, infinite, or out of its domain.
    #[error("{field} must be {reason}, but it is {value}")]
    Invalid {
        /// Name of the offending argument.
        field: &'static str,
        /// The offending value.
        value: f64,
        /// What the value should have been.
        reason: InvalidReason,
    },
    /// The ends are vertically aligned (zero horizontal separation).
    #[error(
        "the ends are vertically aligned (zero horizontal separation), and no catenary hangs \
         between vertically aligned ends"
    )]
    VerticallyAligned,
    /// The inputs are valid but a result does not fit in an `f64`: it overflows (say, a tension
    /// with an enormous weight per metre) or underflows to zero.
    #[error("the catenary's tensions or dimensions exceed the range of double precision numbers")]
    OutOfRange,
}

/// A solved catenary in the vertical plane through both ends.
///
/// Horizontal coordinate `x` is measured from the start towards the end (`0 ≤ x ≤ dx`),
/// heights are relative to the start, z up. All lengths in metres, tensions in newtons.
/// Obtain one from [`solve`]; every field of a returned value is finite.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
#[non_exhaustive]
pub struct Catenary {
    /// Horizontal distance between the ends (m, > 0).
    pub dx: f64,
    /// Height of the end above the start (m, may be negative).
    pub dz: f64,
    /// Rope length (m).
    pub length: f64,
    /// Rope weight per metre (N/m).
    pub weight_per_m: f64,
    /// Catenary parameter `a = H / w` (the paper's `f̄h`, m).
    pub a: f64,
    /// Horizontal tension `H = w a` (N), constant along the rope.
    pub horizontal_tension: f64,
    /// Tension at the start (N).
    pub tension_from: f64,
    /// Tension at the end (N).
    pub tension_to: f64,
    /// Largest vertical drop of the rope below the straight chord between the ends (m, ≥ 0).
    pub sag: f64,
    /// Horizontal position of the vertex (lowest point) of the full catenary, measured from the
    /// start (m); it lies outside `[0, dx]` when the rope rises or falls monotonically.
    pub vertex_x: f64,
    /// Height of the lowest point of the rope within the span, relative to the start (m, ≤ 0
    /// and ≤ `dz`).
    pub lowest_z: f64,
    /// `ξ = dx / (2a)`, the root of `sinh(ξ)/ξ = sqrt(l² − dz²)/dx` (dimensionless).
    pub xi: f64,
    /// `m = atanh(dz / l)`: the catenary's own coordinate `(x − x0)/a` at the middle of the span
    /// (dimensionless).
    pub m: f64,
}

impl Catenary {
    /// Height of the rope above the start (m) at horizontal distance `x` (m) from the start.
    ///
    /// `x` is clamped to `[0, dx]` (the rope does not exist outside the span); NaN gives NaN.
    /// `z_at(0) = 0` and `z_at(dx) = dz` up to rounding. Cost: a few transcendental calls.
    pub fn z_at(&self, x: f64) -> f64 {
        let q = self.xi * (x.clamp(0.0, self.dx) / self.dx);
        // a [cosh(u0 + 2q) − cosh(u0)] = 2a sinh(u0 + q) sinh(q), with u0 = m − ξ.
        // |z| never exceeds the rope length; the clamp only removes rounding at the f64 limits.
        scaled_sinh_sinh(2.0 * self.a, self.m - self.xi + q, q).clamp(-self.length, self.length)
    }

    /// Arc length of the rope (m) from the start to horizontal distance `x` (m).
    ///
    /// `x` is clamped to `[0, dx]`; `length_to(dx)` equals the rope length up to rounding.
    /// Cost: a few transcendental calls.
    pub fn length_to(&self, x: f64) -> f64 {
        let q = self.xi * (x.clamp(0.0, self.dx) / self.dx);
        // a [sinh(u0 + 2q) − sinh(u0)] = 2a cosh(u0 + q) sinh(q).
        scaled_cosh_sinh(2.0 * self.a, self.m - self.xi + q, q).clamp(0.0, self.length)
    }

    /// Rope tension (N) at horizontal distance `x` (m) from the start: `H cosh((x − x0)/a)`.
    ///
    /// `x` is clamped to `[0, dx]`. Cost: one `cosh`-like call.
    pub fn tension_at(&self, x: f64) -> f64 {
        let q = self.xi * (x.clamp(0.0, self.dx) / self.dx);
        // The tension is largest at the higher end; the clamp only removes rounding.
        let t_max = self.tension_from.max(self.tension_to);
        scaled_cosh(self.horizontal_tension, self.m - self.xi + 2.0 * q).clamp(0.0, t_max)
    }

    /// Slope `dz/dx` of the rope at horizontal distance `x` (m), clamped to `[0, dx]`.
    pub fn slope_at(&self, x: f64) -> f64 {
        let q = self.xi * (x.clamp(0.0, self.dx) / self.dx);
        (self.m - self.xi + 2.0 * q).sinh()
    }
}

/// Solve the catenary of a rope hanging between two ends.
///
/// # Arguments
/// * `dx` – horizontal distance between the ends (m, finite, > 0; 0 gives
///   [`CatenaryError::VerticallyAligned`]).
/// * `dz` – height of the end minus height of the start (m, finite, any sign).
/// * `length` – rope length (m, finite, > 0, and longer than the chord `sqrt(dx² + dz²)`).
/// * `weight_per_m` – rope weight per metre (N/m, finite, > 0).
///
/// # Returns
/// The [`Catenary`], or
/// * [`CatenaryError::Invalid`] for a non-finite or out-of-domain argument,
/// * [`CatenaryError::TooShort`] if `length ≤ chord` (checked first among the geometric errors),
/// * [`CatenaryError::VerticallyAligned`] if `dx == 0`,
/// * [`CatenaryError::OutOfRange`] if a result does not fit in an `f64` (overflows, or `a` or a
///   tension underflows to zero).
///
/// # Accuracy and cost
/// `l² − dx² − dz²` is formed with error-free products, so the slack is not lost to
/// cancellation; `ξ = dx/(2a)` is found by Newton's method on `ln(sinh ξ/ξ) = ln ρ`
/// (convex and increasing, so globally convergent) from series or asymptotic initial guesses,
/// typically in 1–5 iterations. Results are accurate to a few ulps for well-conditioned inputs.
/// Cost: O(1), a few dozen floating-point transcendental calls, no allocation.
pub fn solve(dx: f64, dz: f64, length: f64, weight_per_m: f64) -> Result<Catenary, CatenaryError> {
    check_finite("dx", dx)?;
    check_rope(dz, length, weight_per_m)?;
    if dx < 0.0 {
        return Err(invalid("dx", dx, InvalidReason::Negative));
    }
    let l = length;
    let w = weight_per_m;
    let adz = dz.abs();
    let chord = dx.hypot(dz);
    let too_short = CatenaryError::TooShort { length, chord };
    if l <= chord {
        return Err(too_short);
    }

    // Work in units where l ≈ 1 (exact power-of-two scaling) so squares neither overflow nor
    // underflow.
    let k = ilogb(l);
    let ls = mul_pow2(l, -k);
    let dxs = mul_pow2(dx, -k);
    let dzs = mul_pow2(dz, -k);
    let excess = diff_of_squares(ls, dxs, dzs); // l² − dx² − dz² (scaled), accurate to ~1 ulp
    if excess <= 0.0 {
        return Err(too_short);
    }
    if dx == 0.0 {
        return Err(CatenaryError::VerticallyAligned);
    }

    // ρ = sqrt(l² − dz²)/dx and ρ − 1 = (l² − chord²) / (dx (sqrt(l² − dz²) + dx)).
    let big_l = (dxs * dxs + excess).sqrt();
    let rho_m1 = excess / (dxs * (big_l + dxs));
    let ln_rho = if rho_m1.is_finite() && rho_m1 < 1.0 {
        rho_m1.ln_1p()
    } else {
        // ln(dxs) from the unscaled dx, in case dxs is subnormal or zero.
        big_l.ln() - (dx.ln() - f64::from(k) * std::f64::consts::LN_2)
    };
    let xi = solve_xi(rho_m1, ln_rho);

    let a = dx / (2.0 * xi);
    // m = atanh(|dz|/l) = ½ ln1p(2|dz| / (l − |dz|)), with l − |dz| exact when it is small.
    let m_abs = 0.5 * (2.0 * adz / (l - adz)).ln_1p();
    let m = m_abs.copysign(dz);

    // T_low / w = a cosh(ξ − |m|) = (l coth ξ − |dz|)/2 = l / expm1(2ξ) + (l − |dz|)/2:
    // a sum of positive terms, free of cancellation and overflow.
    let t_low = w * (l / (2.0 * xi).exp_m1() + 0.5 * (l - adz));
    let t_high = t_low + w * adz;
    let (tension_from, tension_to) = if dz >= 0.0 {
        (t_low, t_high)
    } else {
        (t_high, t_low)
    };
    let horizontal_tension = w * a;

    let sag = sag_of(dx, dz, a, xi, m);
    let vertex_x = 0.5 * dx - a * m;
    let lowest_z = if m_abs < xi {
        // The vertex lies inside the span: z(x0) = a (1 − cosh(u0)) = −2a sinh²(u0/2).
        let u0 = m - xi;
        let half = 0.5 * u0;
        (-scaled_sinh_sinh(2.0 * a, half, half)).min(0.0).min(dz)
    } else {
        0.0f64.min(dz)
    };

    let c = Catenary {
        dx,
        dz,
        length,
        weight_per_m,
        a,
        horizontal_tension,
        tension_from,
        tension_to,
        sag,
        vertex_x,
        lowest_z,
        xi,
        m,
    };
    let fields = [
        c.a,
        c.horizontal_tension,
        c.tension_from,
        c.tension_to,
        c.sag,
        c.vertex_x,
        c.lowest_z,
        c.xi,
        c.m,
    ];
    let positive = [
        c.a,
        c.xi,
        c.horizontal_tension,
        c.tension_from,
        c.tension_to,
    ];
    if fields.iter().all(|v| v.is_finite()) && positive.iter().all(|&v| v > 0.0) {
        Ok(c)
    } else {
        Err(CatenaryError::OutOfRange)
    }
}

/// A [`Catenary`] placed in the world frame (z up, gravity along −z) between two points.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Catenary3 {
    /// The planar solution (x along `direction`, z up, relative to `from`).
    pub catenary: Catenary,
    /// Start point (m).
    pub from: Point3<f64>,
    /// End point (m).
    pub to: Point3<f64>,
    /// Horizontal unit vector from `from` towards `to` (its z component is 0).
    pub direction: Vector3<f64>,
}

impl Catenary3 {
    /// Point of the rope (m) at horizontal progress `s` from `from` (`s = 0`) to `to`
    /// (`s = 1`); `s` is clamped to `[0, 1]`, NaN gives NaN coordinates.
    ///
    /// `point_at(0)` is exactly `from` and `point_at(1)` exactly `to`. Cost: O(1).
    pub fn point_at(&self, s: f64) -> Point3<f64> {
        if s >= 1.0 {
            return self.to;
        }
        let x = s.max(0.0) * self.catenary.dx;
        let z = self.catenary.z_at(x);
        self.from + self.direction * x + Vector3::new(0.0, 0.0, z)
    }

    /// Unit tangent of the rope at horizontal progress `s` (clamped to `[0, 1]`), pointing the
    /// way from `from` to `to`: `(direction + z·slope)/‖…‖` with the slope `dz/dx` there, so at
    /// `s = 1` the direction in which the rope arrives at `to`. A slope beyond the range of
    /// doubles gives the vertical. Cost: O(1).
    pub fn tangent_at(&self, s: f64) -> Vector3<f64> {
        let slope = self.catenary.slope_at(s.clamp(0.0, 1.0) * self.catenary.dx);
        let n = slope.hypot(1.0);
        if n.is_finite() {
            (self.direction + Vector3::z() * slope) / n
        } else {
            Vector3::z() * slope.signum()
        }
    }

    /// `n` points of the rope (at least 2) at evenly spaced horizontal progress, the first
    /// exactly `from` and the last exactly `to`. Cost: O(n), one allocation.
    pub fn sample(&self, n: usize) -> Vec<Point3<f64>> {
        let n = n.max(2);
        let last = (n - 1) as f64;
        (0..n).map(|i| self.point_at(i as f64 / last)).collect()
    }
}

/// Solve the catenary of a rope of `length` (m) and weight `weight_per_m` (N/m) hanging between
/// two world points (z up, gravity along −z).
///
/// Returns the [`Catenary3`], or the errors of [`solve`] (with `field` `"from"`/`"to"` for a
/// non-finite coordinate; [`CatenaryError::VerticallyAligned`] when the points share x and y).
/// Cost: that of [`solve`].
pub fn between(
    from: &Point3<f64>,
    to: &Point3<f64>,
    length: f64,
    weight_per_m: f64,
) -> Result<Catenary3, CatenaryError> {
    for (field, p) in [("from", from), ("to", to)] {
        if let Some(&bad) = p.coords.iter().find(|c| !c.is_finite()) {
            return Err(invalid(field, bad, InvalidReason::NotFinite));
        }
    }
    let d = to - from;
    let dx = d.x.hypot(d.y);
    let catenary = solve(dx, d.z, length, weight_per_m)?;
    let direction = Vector3::new(d.x / dx, d.y / dx, 0.0);
    Ok(Catenary3 {
        catenary,
        from: *from,
        to: *to,
        direction,
    })
}

/// The rope length (m) whose catenary between `from` and `to` hangs with sag `sag` (m, its
/// [`Catenary::sag`]): the inverse of [`between`]'s sag, to read a hanging rope's length off
/// its measured sag (the paper reconstructs rope shapes this way, Fig. 7). The sag grows
/// monotonically with the length, so the length is found by bisection to 10⁻⁹ of the chord.
///
/// Errors: those of [`between`]; [`CatenaryError::Invalid`] with `field` `"sag"` for a sag
/// that is not a finite number greater than zero. Cost: about 40 to 80 solves of [`between`].
pub fn length_for_sag(
    from: &Point3<f64>,
    to: &Point3<f64>,
    sag: f64,
    weight_per_m: f64,
) -> Result<f64, CatenaryError> {
    if !sag.is_finite() {
        return Err(invalid("sag", sag, InvalidReason::NotFinite));
    }
    if sag <= 0.0 {
        return Err(invalid("sag", sag, InvalidReason::NotPositive));
    }
    let chord = (to - from).norm();
    let sag_of = |length: f64| between(from, to, length, weight_per_m).map(|c| c.catenary.sag);
    // Bracket: double the extra rope until the catenary hangs at least as deep.
    let (mut lo, mut extra) = (chord * (1.0 + 1e-12), sag.max(1e-9 * chord));
    while sag_of(chord + extra)? < sag && extra < 1e12 * chord.max(1.0) {
        extra *= 2.0;
    }
    let mut hi = chord + extra;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if sag_of(mid)? < sag {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-9 * chord.max(1e-3) {
            break;
        }
    }
    Ok(0.5 * (lo + hi))
}

/// The limit of a catenary as its horizontal span goes to zero: a rope whose ends are vertically
/// aligned hangs straight down from both ends to a fold below the lower one.
///
/// Heights are relative to the start, z up, as in [`Catenary`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
#[non_exhaustive]
pub struct Fold {
    /// Height of the end above the start (m, may be negative).
    pub dz: f64,
    /// Rope length (m).
    pub length: f64,
    /// Tension at the start (N): the weight of the strand below it.
    pub tension_from: f64,
    /// Tension at the end (N): the weight of the strand below it.
    pub tension_to: f64,
    /// Height of the fold, relative to the start (m): `(dz − length)/2`.
    pub lowest_z: f64,
    /// Largest vertical drop below the (vertical) chord (m): the fold's depth below the higher
    /// end, `(length + |dz|)/2`, the limit of [`Catenary::sag`] as the span closes.
    pub sag: f64,
}

impl Fold {
    /// Height above the start (m) of the point at rope length `s` (m) from the start, `s`
    /// clamped to `[0, length]`: down the start's strand, then up the end's. Cost: O(1).
    pub fn z_at_length(&self, s: f64) -> f64 {
        let s = s.clamp(0.0, self.length);
        let down = -self.lowest_z;
        if s <= down {
            -s
        } else {
            self.lowest_z + (s - down)
        }
    }
}

/// The [`Fold`] of a rope of `length` (m) and weight `weight_per_m` (N/m) between two vertically
/// aligned ends, the end `dz` (m) above the start. The two strands, of lengths `(l ∓ dz)/2`,
/// hang from the ends, so the tensions are `w (l − dz)/2` at the start and `w (l + dz)/2` at the
/// end, and differ by `w dz` as on any catenary.
///
/// Errors as [`solve`]: [`CatenaryError::TooShort`] when `length ≤ |dz|`,
/// [`CatenaryError::Invalid`] for a non-finite or non-positive argument. Cost: O(1).
pub fn fold(dz: f64, length: f64, weight_per_m: f64) -> Result<Fold, CatenaryError> {
    check_rope(dz, length, weight_per_m)?;
    if length <= dz.abs() {
        return Err(CatenaryError::TooShort {
            length,
            chord: dz.abs(),
        });
    }
    let w = weight_per_m;
    Ok(Fold {
        dz,
        length,
        tension_from: w * (length - dz) / 2.0,
        tension_to: w * (length + dz) / 2.0,
        lowest_z: (dz - length) / 2.0,
        sag: (length + dz.abs()) / 2.0,
    })
}

// ---------------------------------------------------------------------------------------------
// Numerics.

fn invalid(field: &'static str, value: f64, reason: InvalidReason) -> CatenaryError {
    CatenaryError::Invalid {
        field,
        value,
        reason,
    }
}

/// The checks [`solve`] and [`fold`] share: a finite height difference, a finite positive
/// length and weight.
fn check_rope(dz: f64, length: f64, weight_per_m: f64) -> Result<(), CatenaryError> {
    check_finite("dz", dz)?;
    check_finite("length", length)?;
    check_finite("weight_per_m", weight_per_m)?;
    if length <= 0.0 {
        return Err(invalid("length", length, InvalidReason::NotPositive));
    }
    if weight_per_m <= 0.0 {
        return Err(invalid(
            "weight_per_m",
            weight_per_m,
            InvalidReason::NotPositive,
        ));
    }
    Ok(())
}

fn check_finite(field: &'static str, value: f64) -> Result<(), CatenaryError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(invalid(field, value, InvalidReason::NotFinite))
    }
}

/// Binary exponent of a finite positive `x`: `x = m 2^k` with `1 ≤ m < 2`.
fn ilogb(x: f64) -> i32 {
    let bits = x.to_bits();
    let e = ((bits >> 52) & 0x7ff) as i32;
    if e == 0 {
        // Subnormal: normalise first.
        let y = x * f64::from_bits(((54 + 1023) as u64) << 52);
        (((y.to_bits() >> 52) & 0x7ff) as i32) - 1023 - 54
    } else {
        e - 1023
    }
}

/// `x · 2^k`, exact unless the result over- or underflows.
fn mul_pow2(mut x: f64, mut k: i32) -> f64 {
    let step = |k: i32| f64::from_bits(((k + 1023) as u64) << 52);
    while k > 1000 {
        x *= step(1000);
        k -= 1000;
    }
    while k < -1000 {
        x *= step(-1000);
        k += 1000;
    }
    x * step(k)
}

/// `(s, e)` with `s = fl(a + b)` and `a + b = s + e` exactly.
fn two_sum(a: f64, b: f64) -> (f64, f64) {
    let s = a + b;
    let bb = s - a;
    (s, (a - (s - bb)) + (b - bb))
}

/// `l² − x² − z²` with error-free products and compensated sums (relative error ~1 ulp even
/// when the three squares nearly cancel).
fn diff_of_squares(l: f64, x: f64, z: f64) -> f64 {
    let sq = |v: f64| {
        let p = v * v;
        (p, v.mul_add(v, -p))
    };
    let (pl, el) = sq(l);
    let (px, ex) = sq(x);
    let (pz, ez) = sq(z);
    let (hi, t1) = two_sum(pl, -px);
    let (hi, t2) = two_sum(hi, -pz);
    hi + (((el - ex) - ez) + (t1 + t2))
}

/// `sinh(ξ)/ξ − 1` for `0 ≤ ξ ≤ 1` by its Taylor series (relative error ~1 ulp).
fn sinhc_m1_series(xi: f64) -> f64 {
    let y = xi * xi;
    let mut acc = 1.0;
    for d in [342.0, 272.0, 210.0, 156.0, 110.0, 72.0, 42.0, 20.0] {
        acc = 1.0 + y / d * acc;
    }
    y / 6.0 * acc
}

/// `h(ξ) = ln(sinh ξ / ξ)` for `ξ > 0`, accurate in relative terms and overflow-free.
fn ln_sinhc(xi: f64) -> f64 {
    if xi <= 1.0 {
        sinhc_m1_series(xi).ln_1p()
    } else if xi <= 20.0 {
        (xi.sinh() / xi).ln()
    } else {
        xi - (2.0 * xi).ln() + (-(-2.0 * xi).exp()).ln_1p()
    }
}

/// `h'(ξ) = coth ξ − 1/ξ` for `ξ > 0`.
fn d_ln_sinhc(xi: f64) -> f64 {
    if xi < 0.5 {
        let y = xi * xi;
        xi * (1.0 / 3.0
            + y * (-1.0 / 45.0 + y * (2.0 / 945.0 + y * (-1.0 / 4725.0 + y * (2.0 / 93555.0)))))
    } else {
        1.0 / xi.tanh() - 1.0 / xi
    }
}

/// Root `ξ > 0` of `sinh(ξ)/ξ = ρ`, given `ρ − 1` (accurate when small) and `ln ρ`.
fn solve_xi(rho_m1: f64, ln_rho: f64) -> f64 {
    let mut xi = if rho_m1 < 1.5 {
        // Series inversion of ρ − 1 = ξ²/6 + ξ⁴/120 + ξ⁶/5040 + …:
        // ξ² ≈ 6r − 1.8r² + (288/350)r³.
        let r = rho_m1;
        (r * (6.0 + r * (-1.8 + r * (288.0 / 350.0)))).sqrt()
    } else {
        // e^ξ / (2ξ) ≈ ρ: asymptotic expansion of the Lambert-W branch.
        let l1 = ln_rho + std::f64::consts::LN_2;
        let l2 = l1.ln();
        l1 + l2 + l2 / l1
    };
    // Newton on the convex increasing h(ξ) − ln ρ: after at most one step every iterate lies
    // right of the root and decreases monotonically towards it.
    for _ in 0..100 {
        let f = ln_sinhc(xi) - ln_rho;
        let df = d_ln_sinhc(xi);
        let step = f / df;
        if !step.is_finite() {
            break;
        }
        let next = xi - step;
        xi = if next > 0.0 { next } else { 0.5 * xi };
        if step.abs() <= 4e-16 * xi {
            break;
        }
    }
    xi
}

/// `ln sinh(y)` for `y > 0`.
fn ln_sinh(y: f64) -> f64 {
    if y < 20.0 {
        y.sinh().ln()
    } else {
        y - std::f64::consts::LN_2 + (-(-2.0 * y).exp()).ln_1p()
    }
}

/// `ln cosh(y)` for `y ≥ 0`.
fn ln_cosh(y: f64) -> f64 {
    y - std::f64::consts::LN_2 + (-2.0 * y).exp().ln_1p()
}

/// Arguments beyond which `sinh`/`cosh` products are formed in log space.
const LOG_SPACE: f64 = 700.0;

/// `c sinh(p) sinh(q)` for `c > 0`, without intermediate overflow.
fn scaled_sinh_sinh(c: f64, p: f64, q: f64) -> f64 {
    if p.abs() + q.abs() < LOG_SPACE {
        c * (p.sinh() * q.sinh())
    } else if p == 0.0 || q == 0.0 {
        0.0
    } else {
        let v = (c.ln() + ln_sinh(p.abs()) + ln_sinh(q.abs())).exp();
        v * p.signum() * q.signum()
    }
}

/// `c cosh(p) sinh(q)` for `c > 0`, without intermediate overflow.
fn scaled_cosh_sinh(c: f64, p: f64, q: f64) -> f64 {
    if p.abs() + q.abs() < LOG_SPACE {
        c * (p.cosh() * q.sinh())
    } else if q == 0.0 {
        0.0
    } else {
        (c.ln() + ln_cosh(p.abs()) + ln_sinh(q.abs())).exp() * q.signum()
    }
}

/// `c cosh(p)` for `c > 0`, without intermediate overflow.
fn scaled_cosh(c: f64, p: f64) -> f64 {
    if p.abs() < LOG_SPACE {
        c * p.cosh()
    } else {
        (c.ln() + ln_cosh(p.abs())).exp()
    }
}

/// `sinh(x) − x` for `x ≥ 0`.
fn sinh_minus_x(x: f64) -> f64 {
    if x < 1.0 {
        // x³/6 (1 + x²/20 (1 + x²/42 (…)))
        let y = x * x;
        let mut acc = 1.0;
        for d in [342.0, 272.0, 210.0, 156.0, 110.0, 72.0, 42.0, 20.0] {
            acc = 1.0 + y / d * acc;
        }
        x * y / 6.0 * acc
    } else {
        x.sinh() - x
    }
}

/// Largest drop below the chord.
///
/// With `u = (x − x0)/a` the rope is `a cosh u`; the drop is largest where the slope equals the
/// chord's, `sinh u* = s = dz/dx`, and equals `a` times the Bregman divergence of `cosh`
/// between an end `u_e` and `u*`: `a [cosh u* (cosh d − 1) + s (sinh d − d)]`, `d = u_e − u*`.
/// Choosing the end with `sign(d) = sign(s)` makes both terms non-negative (no cancellation).
fn sag_of(dx: f64, dz: f64, a: f64, xi: f64, m: f64) -> f64 {
    let s = dz / dx;
    let u_star = if s.is_finite() && s.abs() < 1e150 {
        s.asinh()
    } else {
        (std::f64::consts::LN_2 + dz.abs().ln() - dx.ln()).copysign(dz)
    };
    let d = if dz >= 0.0 {
        (m + xi) - u_star
    } else {
        u_star - (m - xi)
    }
    .max(0.0);
    // a s = dz / (2ξ) and a cosh u* = hypot(a, a s), both overflow-free.
    let a_s = dz.abs() / (2.0 * xi);
    let a_c = a.hypot(a_s);
    let sag = if d < LOG_SPACE {
        let half_sinh = (0.5 * d).sinh();
        a_c * (2.0 * half_sinh * half_sinh) + a_s * sinh_minus_x(d)
    } else {
        // cosh d − 1 ≈ sinh d − d ≈ e^d / 2.
        ((a_c + a_s).ln() + d - std::f64::consts::LN_2).exp()
    };
    sag.max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_length_read_off_a_sag_is_the_length_that_hangs_so() {
        let (a, b) = (Point3::new(0.0, 0.0, 3.0), Point3::new(6.03, 0.0, 3.0));
        for (from, to, length) in [
            (a, b, 6.06),
            (a, b, 6.031),
            (a, Point3::new(4.0, 3.0, 1.0), 7.5),
            (a, Point3::new(0.5, 0.0, 9.0), 6.2),
        ] {
            let sag = between(&from, &to, length, 0.02).unwrap().catenary.sag;
            let back = length_for_sag(&from, &to, sag, 0.02).unwrap();
            assert!((back - length).abs() < 1e-7, "{length}: {back}");
        }
        // Level and shallow: s ≈ √(3 C ΔL / 8), the paper's link.
        let sag = (3.0f64 * 6.03 * 0.03 / 8.0).sqrt();
        let l = length_for_sag(&a, &b, sag, 0.02).unwrap();
        assert!((l - 6.06).abs() < 1e-3, "{l}");
        for bad in [0.0, -1.0, f64::NAN] {
            assert!(matches!(
                length_for_sag(&a, &b, bad, 0.02),
                Err(CatenaryError::Invalid { field: "sag", .. })
            ));
        }
    }

    #[test]
    fn paper_experiment() {
        let c = solve(6.03, 0.0, 6.06, 0.012).unwrap();
        assert!((c.a - 17.463_581_938_463_185).abs() < 1e-12 * c.a);
        assert_eq!(c.tension_from, c.tension_to);
        assert!((c.vertex_x - 3.015).abs() < 1e-12);
        assert!((c.lowest_z + c.sag).abs() < 1e-12);
    }

    #[test]
    fn helpers() {
        assert_eq!(ilogb(1.0), 0);
        assert_eq!(ilogb(3.0), 1);
        assert_eq!(ilogb(0.25), -2);
        assert_eq!(ilogb(f64::MIN_POSITIVE), -1022);
        assert_eq!(ilogb(5e-324), -1074);
        assert_eq!(mul_pow2(3.0, 1074), 3.0 * 2f64.powi(1000) * 2f64.powi(74));
        assert_eq!(
            diff_of_squares(1.0 + f64::EPSILON, 1.0, 0.0),
            2.0 * f64::EPSILON + f64::EPSILON * f64::EPSILON
        );
        for xi in [1e-8f64, 1e-3, 0.3, 0.99] {
            let direct = xi.sinh() / xi - 1.0;
            let series = sinhc_m1_series(xi);
            assert!((direct - series).abs() <= 1e-15 + 1e-6 * series, "{xi}");
        }
        for xi in [0.1, 0.49, 0.51, 2.0, 30.0] {
            let h = 1e-6 * xi;
            let fd = (ln_sinhc(xi + h) - ln_sinhc(xi - h)) / (2.0 * h);
            assert!((fd - d_ln_sinhc(xi)).abs() < 1e-6, "{xi}");
        }
        for rho in [1.000_001, 1.1, 2.0, 2.5, 10.0, 1e6, 1e300] {
            let xi = solve_xi(rho - 1.0, f64::ln(rho));
            assert!(
                (ln_sinhc(xi) - rho.ln()).abs() < 1e-15 * rho.ln().max(1.0),
                "{rho}"
            );
        }
    }
}
