//! The knot model of §IV-B (eq. 5-8): how the rope state `q = [l, y]` of a knot evolves while
//! the vehicle flies the knot's planned trajectory.
//!
//! * `l` is the length of rope in the link before the knot (m), `y` the knot's lateral position
//!   along its bar from the designed point, positive towards the bar's `to` end (m).
//! * The vehicle pulls the rope with the spool force `f_u(t) > 0` (N): α1 while it is left of
//!   the knot, α2 while it is right of it, blended over [`ModelParams::side_blend_m`] so the
//!   model is smooth in α (the paper asks for a smooth model, §IV-B).
//! * The link pulls back with its catenary tension `f_r(l, y)` (eq. 5-6, [`crate::rope::catenary`])
//!   at the knot end, along the rope's tangent there.
//! * `P` (eq. 8) projects each pull onto the two coordinates: the part of the pull transverse
//!   to the bar draws rope around the bar (the vehicle's out of the link, the link's into it)
//!   and so drives `l`; the part along the bar drives `y`. It depends on the vehicle position
//!   and the bar direction, as in the paper.
//! * Friction: `C_i = exp(μ_i θ(t))`, where θ(t) is the rope's contact angle on the bar so far:
//!   the wrap of its passages ([`friction::contact_angle`] of the flown path's
//!   [`friction::winding_angle`]). Each passage counts its net winding, a return around the bar
//!   (a munter hitch winds back under it) is a passage of its own, and the vehicle swinging
//!   back and forth on one face of the bar adds nothing; so the knot holds better and better
//!   as it is tied, as §IV-C observes.
//!
//! ```text
//! q̈ = P (f_u + f_r) / (m C1) − b C2 q̇          (eq. 8, pulls as vectors)
//! ```
//!
//! with the effective mass `m` and damping rate `b` of [`ModelParams`]. The model is
//! integrated with the fixed-step fourth-order Runge–Kutta method of `ode_solvers` from the
//! start of the knot's first cross arc to the end of its exit, starting at rest with the
//! designed link length. Pure: no I/O; a run plans the design once and integrates a few
//! thousand steps.

use std::cell::Cell;

use nalgebra::{Point3, Vector3};
use ode_solvers::{Rk4, System, Vector5};
use serde::Serialize;

use crate::design::{Design, DesignErrors, RopeMaterial};
use crate::knot::library;
use crate::knot::pdata::Crossed;
use crate::motion::trajectory::Trajectory;
use crate::plan::{self, Plan};
use crate::rope::catenary::{self, CatenaryError, InvalidReason};
use crate::rope::friction;

/// Default effective mass of the rope drawn through the knot, spool inertia included (kg).
pub const DEFAULT_MASS_KG: f64 = 0.05;
/// Default viscous damping rate of the rope sliding on the bar before winding (1/s).
pub const DEFAULT_DAMPING_PER_S: f64 = 10.0;
/// Default width over which the spool force passes from α1 to α2 across the knot (m).
pub const DEFAULT_SIDE_BLEND_M: f64 = 0.03;
/// Largest integration step (s): two steps per 50 Hz command period (§V-A).
pub const MAX_STEP_S: f64 = 0.01;
/// Largest product of the step and the fastest decay rate of the model: RK4 is stable up to
/// 2.78; at 1 its decay per step (0.375) is within 2 % of the exact e⁻¹.
const STIFF_STEP: f64 = 1.0;
/// Below this slack (fraction of the chord) the link's tension grows linearly, as a rope
/// starting to stretch, instead of diverging: the catenary has no solution for a taut rope.
const MIN_SLACK_FRACTION: f64 = 1e-3;

/// The physical constants of the knot model (SI units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ModelParams {
    /// Static friction coefficient μ1 of rope on bar (dimensionless): `C1 = exp(μ1 θ)`.
    pub static_friction: f64,
    /// Dynamic friction coefficient μ2 of rope on bar (dimensionless): `C2 = exp(μ2 θ)`.
    pub dynamic_friction: f64,
    /// Rope weight per metre (N/m), for the link's catenary.
    pub weight_per_m: f64,
    /// Effective mass m of the rope drawn through the knot (kg).
    pub mass_kg: f64,
    /// Damping rate b of the rope sliding on the bar with no winding (1/s).
    pub damping_per_s: f64,
    /// Width of the blend between the left and right spool forces (m).
    pub side_blend_m: f64,
    /// Force-tracking lag of the spool at zero force (s); 0: the force is applied as commanded.
    pub lag_s: f64,
    /// Growth of the force-tracking lag with the commanded force (s/N).
    pub lag_s_per_n: f64,
    /// Rope in the link beyond the design length when the knot starts (m).
    pub payout_overrun_m: f64,
    /// Offset of the flown path from the planned one along the bar (m).
    pub lateral_bias_m: f64,
}

impl ModelParams {
    /// The learner's model for a rope material: the material's friction and weight, the
    /// default mass, damping and blend, a spool that applies the commanded force at once, and
    /// a vehicle that flies the plan exactly.
    pub fn of(rope: &RopeMaterial) -> ModelParams {
        ModelParams {
            static_friction: rope.static_friction,
            dynamic_friction: rope.dynamic_friction,
            weight_per_m: rope.weight_per_m,
            mass_kg: DEFAULT_MASS_KG,
            damping_per_s: DEFAULT_DAMPING_PER_S,
            side_blend_m: DEFAULT_SIDE_BLEND_M,
            lag_s: 0.0,
            lag_s_per_n: 0.0,
            payout_overrun_m: 0.0,
            lateral_bias_m: 0.0,
        }
    }
}

/// Why the model cannot be run for a knot.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModelError {
    /// The design does not have this knot.
    #[error("the design has no knot \"{0}\"")]
    UnknownKnot(String),
    /// The design is invalid.
    #[error("the design is invalid:\n{0}")]
    Design(DesignErrors),
    /// The knot is of a kind, or in a place, the model does not cover.
    #[error("knot \"{knot}\" ({kind}) cannot be learned: {reason}")]
    NotCovered {
        /// Knot id.
        knot: String,
        /// Knot type.
        kind: String,
        /// Why.
        reason: String,
    },
    /// The link's catenary could not be computed during the run.
    #[error("knot \"{knot}\": the link's catenary failed during the knot: {source}")]
    Catenary {
        /// Knot id.
        knot: String,
        /// The catenary's error.
        source: CatenaryError,
    },
    /// The integration produced a non-finite state (parameters far out of range).
    #[error(
        "knot \"{knot}\": the knot model's state is no longer finite: the parameters are far out of range"
    )]
    NotFinite {
        /// Knot id.
        knot: String,
    },
}

/// The final rope state of a knot and its error against the design.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct KnotState {
    /// Rope length l of the link before the knot (m).
    pub length_m: f64,
    /// Lateral position y of the knot along its bar from the designed point (m).
    pub lateral_m: f64,
    /// `l − l_design` (m).
    pub length_error_m: f64,
    /// `y − 0` (m).
    pub lateral_error_m: f64,
}

impl KnotState {
    /// The error `Δq = [Δl, Δy]` (m).
    pub fn error(&self) -> [f64; 2] {
        [self.length_error_m, self.lateral_error_m]
    }
}

/// One knot's trial as the model sees it: the knot, its link, and the vehicle's planned
/// trajectory while it ties the knot with parameters `alpha`.
#[derive(Debug, Clone)]
pub struct Trial {
    /// Knot id.
    pub knot: String,
    /// Trajectory parameters [α0 (m), α1 (N), α2 (N)] the trial is planned with.
    pub alpha: [f64; 3],
    /// Knot position on the bar axis (m).
    pub origin: Point3<f64>,
    /// Unit bar direction (`from → to`).
    pub e_bar: Vector3<f64>,
    /// Position of the previous knot of the rope, where the link starts (m).
    pub previous: Point3<f64>,
    /// Designed rope length of the link (m).
    pub link_length_m: f64,
    /// Rope force on the approach, before the first cross arc (N).
    pub approach_force_n: f64,
    /// Start of the knot's first cross arc (s).
    pub t_start: f64,
    /// End of the knot's exit, when the vehicle has left the knot (s).
    pub t_end: f64,
    /// Clearance plus bar radius: the distance of N from the bar (m).
    pub reach_m: f64,
    /// The largest rope force the vehicle can apply (N): its thrust above hover, at most the
    /// rope's breaking load.
    pub force_limit_n: f64,
    trajectory: Trajectory,
}

impl Trial {
    /// Plans `design` with knot `knot_id` flown with `alpha` (or the parameters in use, for
    /// `None`) and extracts the knot's trial.
    ///
    /// Errors: an unknown knot, an invalid design, or a knot the model does not cover (an
    /// anchor, a knot on no rope or without a link before it, a knot whose cross moves never
    /// cross the bar, or one that could not be laid out or flown).
    pub fn plan(
        design: &Design,
        knot_id: &str,
        alpha: Option<[f64; 3]>,
    ) -> Result<Trial, ModelError> {
        let index = design
            .knots
            .iter()
            .position(|k| k.id == knot_id)
            .ok_or_else(|| ModelError::UnknownKnot(knot_id.to_owned()))?;
        let mut design = design.clone();
        if let (Some(a), Some(k)) = (alpha, design.knots.get_mut(index)) {
            k.alpha = Some(a);
        }
        let plan = plan::plan(&design).map_err(ModelError::Design)?;
        Trial::from_plan(&design, &plan, index)
    }

    /// The trial of knot `index` of `design` from its `plan`, already made: [`Trial::plan`]
    /// without planning again. Errors as there, but for planning.
    pub fn from_plan(design: &Design, plan: &Plan, index: usize) -> Result<Trial, ModelError> {
        let (knot, kp) = design
            .knots
            .get(index)
            .zip(plan.knots.get(index))
            .ok_or_else(|| ModelError::UnknownKnot(index.to_string()))?;
        let not_covered = |reason: &str| ModelError::NotCovered {
            knot: knot.id.clone(),
            kind: knot.kind.clone(),
            reason: reason.to_owned(),
        };
        if knot.kind == library::ANCHOR {
            return Err(not_covered(
                "an anchor is tied beforehand and nothing is flown, so there is nothing to learn",
            ));
        }
        if !kp
            .cross_moves
            .iter()
            .any(|m| matches!(m.crossed, Crossed::Bar { .. }))
        {
            return Err(not_covered(
                "its cross moves never cross the bar, so the rope does not wind on it",
            ));
        }
        let rope = design
            .ropes
            .iter()
            .find(|r| r.links.iter().any(|l| l.to == knot.id))
            .ok_or_else(|| not_covered("it is on no rope"))?;
        let link_no = rope
            .links
            .iter()
            .position(|l| l.to == knot.id)
            .ok_or_else(|| not_covered("it is on no rope"))?;
        let link_length_m = rope.links.get(link_no).map_or(0.0, |l| l.length_m);
        let previous_id = match link_no.checked_sub(1) {
            None => rope.start.as_str(),
            Some(j) => rope
                .links
                .get(j)
                .map_or(rope.start.as_str(), |l| l.to.as_str()),
        };
        let origin_of = |id: &str| {
            let k = design.knots.iter().find(|k| k.id == id)?;
            let bar = design.bars.iter().find(|b| b.id == k.bar)?;
            Some((bar.point_at(k.at_m), bar))
        };
        let (previous, _) =
            origin_of(previous_id).ok_or_else(|| not_covered("its link has no start knot"))?;
        let (origin, bar) = origin_of(&knot.id).ok_or_else(|| not_covered("it is on no bar"))?;
        let link = catenary::between(&previous, &origin, link_length_m, design.rope.weight_per_m)
            .map_err(|e| ModelError::Catenary {
            knot: knot.id.clone(),
            source: e,
        })?;
        let (Some([t_start, _]), Some(vehicle_id)) = (kp.window, kp.vehicle.as_ref()) else {
            return Err(not_covered(
                "it could not be laid out or flown (see `flyknot check`)",
            ));
        };
        let vehicle = plan
            .vehicles
            .iter()
            .find(|v| &v.id == vehicle_id)
            .ok_or_else(|| not_covered("its vehicle has no trajectory"))?;
        let design_vehicle = design.vehicles.iter().find(|v| &v.id == vehicle_id);
        let hover_margin = design_vehicle.map_or(0.0, |v| {
            v.thrust_max_n - v.mass_kg * crate::motion::flight::GRAVITY.norm()
        });
        let t_end = vehicle
            .trajectory
            .segments
            .iter()
            .filter(|s| s.knot == Some(index) && s.t_start >= t_start - 1e-9)
            .map(|s| s.t_end)
            .fold(t_start, f64::max);
        Ok(Trial {
            knot: knot.id.clone(),
            alpha: kp.alpha,
            origin,
            e_bar: bar.direction(),
            previous,
            link_length_m,
            approach_force_n: link.catenary.tension_to,
            t_start,
            t_end,
            reach_m: kp.clearance_m + bar.radius_m,
            force_limit_n: hover_margin.min(design.rope.breaking_load_n),
            trajectory: vehicle.trajectory.clone(),
        })
    }

    /// The number of integration steps for this trial under `params`: the knot's duration
    /// divided by a step of at most [`MAX_STEP_S`], short enough for the fastest decay rate of
    /// the model (the damping at full winding, the spool lag). Runs to be compared (finite
    /// differences) must use the same count, so that the result is smooth in the parameters.
    pub fn steps(&self, params: &ModelParams) -> usize {
        let contact = self.contact_angles(params, 64);
        let theta_max = contact.last().copied().unwrap_or(0.0);
        let mut rate = params.damping_per_s * (params.dynamic_friction * theta_max).exp();
        if params.lag_s > 0.0 {
            rate = rate.max(1.0 / params.lag_s);
        }
        let dt = if rate.is_finite() && rate > 0.0 {
            MAX_STEP_S.min(STIFF_STEP / rate)
        } else {
            MAX_STEP_S
        };
        let n = ((self.t_end - self.t_start) / dt).ceil();
        if n.is_finite() && n >= 1.0 {
            n as usize
        } else {
            1
        }
    }

    /// Rope contact angle θ (rad) on the bar at `n + 1` evenly spaced times over the knot: the
    /// rope comes from the previous knot and follows the flown path.
    fn contact_angles(&self, params: &ModelParams, n: usize) -> Vec<f64> {
        let path: Vec<Point3<f64>> = std::iter::once(self.previous)
            .chain((0..=n).map(|i| self.position(params, self.time(i as f64 / n as f64))))
            .collect();
        let signed = friction::winding_angle(&self.origin, &self.e_bar, &path);
        let mut contact = friction::contact_angle(&signed, friction::PASSAGE_REVERSAL_RAD);
        // The first value is at the previous knot, before the knot's first sample.
        contact.remove(0);
        contact
    }

    /// Time (s) at fraction `s` of the knot.
    fn time(&self, s: f64) -> f64 {
        self.t_start + (self.t_end - self.t_start) * s
    }

    /// Vehicle position at time `t` (m), with the flown path's lateral bias.
    fn position(&self, params: &ModelParams, t: f64) -> Point3<f64> {
        let planned = self
            .trajectory
            .state(t)
            .map_or(self.origin, |s| Point3::from(s.pos));
        planned + self.e_bar * params.lateral_bias_m
    }

    /// Integrates the knot model over the knot with `steps` steps (see [`Trial::steps`]) and
    /// returns the final rope state.
    ///
    /// Errors: the link's catenary failing on the way, or a non-finite final state.
    pub fn run(&self, params: &ModelParams, steps: usize) -> Result<KnotState, ModelError> {
        let steps = steps.max(1);
        let dt = (self.t_end - self.t_start) / steps as f64;
        // θ on the grid of the RK4 stages (every half step).
        let theta = self.contact_angles(params, 2 * steps);
        let rhs = Rhs {
            trial: self,
            params,
            dt,
            theta,
            failure: Cell::new(None),
        };
        let initial = Vector5::new(
            self.link_length_m + params.payout_overrun_m,
            0.0,
            0.0,
            0.0,
            self.approach_force_n,
        );
        let mut solver = Rk4::new(&rhs, 0.0, initial, steps as f64, 1.0);
        let integrated = solver.integrate();
        let last = solver.y_out().last().copied();
        let not_finite = || ModelError::NotFinite {
            knot: self.knot.clone(),
        };
        match rhs.failure.get() {
            None => {}
            Some(CatenaryError::Invalid {
                reason: InvalidReason::NotFinite,
                ..
            }) => return Err(not_finite()),
            Some(source) => {
                return Err(ModelError::Catenary {
                    knot: self.knot.clone(),
                    source,
                });
            }
        }
        let q = integrated.ok().and(last).ok_or_else(not_finite)?;
        let (l, y) = (q[0], q[1]);
        if !(l.is_finite() && y.is_finite()) {
            return Err(not_finite());
        }
        Ok(KnotState {
            length_m: l,
            lateral_m: y,
            length_error_m: l - self.link_length_m,
            lateral_error_m: y,
        })
    }
}

/// The right-hand side of eq. 8 in step units: the independent variable is `s = (t − t0)/dt`,
/// so that RK4 with a unit step takes exactly the planned number of steps.
///
/// State: `[l, y, l̇, ẏ, f]` with `f` the force the spool actually applies (N).
struct Rhs<'a> {
    trial: &'a Trial,
    params: &'a ModelParams,
    /// Step duration (s).
    dt: f64,
    /// Contact angle (rad) at every half step.
    theta: Vec<f64>,
    /// The first catenary failure met, if any.
    failure: Cell<Option<CatenaryError>>,
}

impl Rhs<'_> {
    /// Contact angle (rad) at step time `s`, linear between the half-step samples.
    fn theta(&self, s: f64) -> f64 {
        let x = (2.0 * s).max(0.0);
        let i = x.floor() as usize;
        let frac = x - i as f64;
        match (self.theta.get(i), self.theta.get(i + 1)) {
            (Some(a), Some(b)) => a + (b - a) * frac,
            (Some(a), None) => *a,
            _ => self.theta.last().copied().unwrap_or(0.0),
        }
    }

    /// The force the spool is commanded to apply with the vehicle at `p` (N): α1 on the left,
    /// α2 on the right of the knot, blended smoothly across it.
    fn commanded(&self, p: &Point3<f64>) -> f64 {
        let [_, left, right] = self.trial.alpha;
        let u = (p - self.trial.origin).dot(&self.trial.e_bar);
        let right_share = 0.5 * (1.0 + (u / self.params.side_blend_m).tanh());
        left + (right - left) * right_share
    }

    /// The link's tension at the knot (N) and its unit pull direction, with rope length `l`
    /// and the knot at `knot`.
    fn link_pull(&self, l: f64, knot: &Point3<f64>) -> Result<(f64, Vector3<f64>), CatenaryError> {
        let chord = (knot - self.trial.previous).norm();
        let min_slack = MIN_SLACK_FRACTION * chord;
        let l_eff = l.max(chord + min_slack);
        let c = catenary::between(&self.trial.previous, knot, l_eff, self.params.weight_per_m)?;
        let tangent = c.direction + Vector3::z() * c.catenary.slope_at(c.catenary.dx);
        let pull = -tangent.try_normalize(0.0).unwrap_or(c.direction);
        // Below the minimum slack, the tension keeps the catenary's slope dT/dl = −T/(2 slack).
        let stretch = (l_eff - l) * c.catenary.tension_to / (2.0 * min_slack);
        Ok((c.catenary.tension_to + stretch, pull))
    }
}

/// Unit transverse share `|e − (e·b) b|` and along-bar share `e·b` of a unit pull `e` on a
/// bar of unit direction `b`: the rows of P for that pull.
fn project(e: &Vector3<f64>, b: &Vector3<f64>) -> (f64, f64) {
    let along = e.dot(b);
    ((e - b * along).norm(), along)
}

impl System<f64, Vector5<f64>> for &Rhs<'_> {
    fn system(&self, s: f64, x: &Vector5<f64>, dx: &mut Vector5<f64>) {
        let (l, y, l_dot, y_dot, f_applied) = (x[0], x[1], x[2], x[3], x[4]);
        let p = self
            .trial
            .position(self.params, self.trial.t_start + s * self.dt);
        let knot = self.trial.origin + self.trial.e_bar * y;
        let (f_r, e_r) = match self.link_pull(l, &knot) {
            Ok(pull) => pull,
            Err(e) => {
                if self.failure.get().is_none() {
                    self.failure.set(Some(e));
                }
                dx.fill(0.0);
                return;
            }
        };
        let commanded = self.commanded(&p);
        let lag = self.params.lag_s + self.params.lag_s_per_n * commanded;
        let (f_u, f_dot) = if lag > 0.0 {
            (f_applied, (commanded - f_applied) / lag)
        } else {
            (commanded, 0.0)
        };
        let e_u = (p - knot).try_normalize(1e-9).unwrap_or(self.trial.e_bar);
        let (u_perp, u_along) = project(&e_u, &self.trial.e_bar);
        let (r_perp, r_along) = project(&e_r, &self.trial.e_bar);
        // P (f_u + f_r): the vehicle draws rope out of the link, the link draws it back in.
        let q_l = f_r * r_perp - f_u * u_perp;
        let q_y = f_r * r_along + f_u * u_along;
        let theta = self.theta(s);
        let inertia = self.params.mass_kg * (self.params.static_friction * theta).exp();
        let damping = self.params.damping_per_s * (self.params.dynamic_friction * theta).exp();
        let dt = self.dt;
        dx[0] = l_dot * dt;
        dx[1] = y_dot * dt;
        dx[2] = (q_l / inertia - damping * l_dot) * dt;
        dx[3] = (q_y / inertia - damping * y_dot) * dt;
        dx[4] = f_dot * dt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_splits_a_pull_across_and_along_the_bar() {
        let b = Vector3::y();
        let (across, along) = project(&Vector3::x(), &b);
        assert!((across - 1.0).abs() < 1e-15 && along == 0.0);
        let (across, along) = project(&(-Vector3::y()), &b);
        assert!(across < 1e-15 && (along + 1.0).abs() < 1e-15);
        let e = Vector3::new(1.0, 1.0, 0.0).normalize();
        let (across, along) = project(&e, &b);
        assert!((across * across + along * along - 1.0).abs() < 1e-15);
        assert!((along - 0.5f64.sqrt()).abs() < 1e-15);
    }
}
