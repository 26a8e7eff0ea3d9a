//! Cross trajectories (§III-B, eq. 1-2): constant-speed semicircles over or under an obstacle.

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::motion::primitive::State;

/// A semicircle from `p0` to `p1` on the plane spanned by `e_par` and `e_perp` (orthogonal to
/// the knot plane), flown at constant angular velocity `omega`:
/// `p(φ) = center + radius·(e_par cos φ + e_perp sin φ)`, `φ = phi_start + omega·t`.
///
/// With `e_par = (p0 − p1)/‖p0 − p1‖` and `radius = ‖p0 − p1‖/2` (eq. 2), `φ = 0` is `p0`
/// and `φ = π` is `p1`; `e_perp = ±e_n` puts the arc over or under the knot plane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CrossArc {
    /// Centre: the midpoint of `p0` and `p1` (m).
    pub center: Point3<f64>,
    /// Radius r (m).
    pub radius: f64,
    /// Unit vector from the centre to `p0`.
    pub e_par: Vector3<f64>,
    /// Unit vector orthogonal to the knot plane, on the side the arc passes.
    pub e_perp: Vector3<f64>,
    /// Angular velocity ω (rad/s).
    pub omega: f64,
    /// Angle φ at local time 0 (rad).
    pub phi_start: f64,
}

impl CrossArc {
    /// The semicircle of eq. 1-2 from `p0` to `p1` on the side `e_perp` (unit, orthogonal to
    /// `p1 − p0`), flown at `speed` (m/s), starting at `φ = 0`. Returns `None` when `p0 = p1`
    /// or `speed ≤ 0`.
    pub fn between(
        p0: &Point3<f64>,
        p1: &Point3<f64>,
        e_perp: &Vector3<f64>,
        speed: f64,
    ) -> Option<CrossArc> {
        let d = p0 - p1;
        let len = d.norm();
        if len <= f64::EPSILON || speed.is_nan() || speed <= 0.0 {
            return None;
        }
        let radius = len / 2.0;
        Some(CrossArc {
            center: nalgebra::center(p0, p1),
            radius,
            e_par: d / len,
            e_perp: *e_perp,
            omega: speed / radius,
            phi_start: 0.0,
        })
    }

    /// The same arc flown only over `φ ∈ [trim, π − trim]`: its local time 0 is at `φ = trim`.
    pub fn trimmed(&self, trim: f64) -> CrossArc {
        CrossArc {
            phi_start: trim,
            ..*self
        }
    }

    /// Time to sweep `angle` radians (s).
    pub fn duration_for(&self, angle: f64) -> f64 {
        angle / self.omega
    }

    /// Position, velocity and acceleration at local time `t` (s).
    pub fn state(&self, t: f64) -> State {
        let phi = self.phi_start + self.omega * t;
        let (s, c) = phi.sin_cos();
        let radial = self.e_par * c + self.e_perp * s;
        let tangent = -self.e_par * s + self.e_perp * c;
        State {
            pos: self.center.coords + radial * self.radius,
            vel: tangent * (self.radius * self.omega),
            acc: -radial * (self.radius * self.omega * self.omega),
        }
    }

    /// Position at local time `t` (m).
    pub fn position(&self, t: f64) -> Vector3<f64> {
        let (s, c) = (self.phi_start + self.omega * t).sin_cos();
        self.center.coords + (self.e_par * c + self.e_perp * s) * self.radius
    }

    /// Jerk at local time `t` (m/s³).
    pub fn jerk(&self, t: f64) -> Vector3<f64> {
        let phi = self.phi_start + self.omega * t;
        let (s, c) = phi.sin_cos();
        let tangent = -self.e_par * s + self.e_perp * c;
        -tangent * (self.radius * self.omega.powi(3))
    }
}
