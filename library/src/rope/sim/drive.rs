//! The ropes laid by the plan: which vehicle holds which rope when, where it is anchored and
//! how hard its spool pulls.

use nalgebra::Vector3;

use crate::design::Design;
use crate::motion::trajectory::{RopeForce, Trajectory};
use crate::plan::Plan;

/// One design rope as its vehicle lays it.
#[derive(Debug, Clone)]
pub(crate) struct Laying<'a> {
    /// Index of the rope in the design.
    pub(crate) rope: usize,
    /// The vehicle's trajectory.
    pub(crate) trajectory: &'a Trajectory,
    /// When the spool starts paying out: the start of the first piece laying this rope (s).
    pub(crate) attach: f64,
    /// When the vehicle lets the rope go: the end of the last such piece (s).
    pub(crate) release: f64,
    /// Where the rope is fixed: the anchor knot's bar surface, towards the vehicle (m).
    pub(crate) anchor: Vector3<f64>,
}

impl Laying<'_> {
    /// The spool's position (m), velocity (m/s) and pull (N) at time `t` (s).
    pub(crate) fn spool(&self, t: f64) -> Option<(Vector3<f64>, Vector3<f64>, f64)> {
        let i = self.trajectory.segment_index(t)?;
        let segment = self.trajectory.segments.get(i)?;
        let state = segment.state_local(t - segment.t_start);
        let force = match segment.rope_force {
            RopeForce::None => 0.0,
            f => f.at(&state.pos),
        };
        Some((state.pos, state.vel, force))
    }
}

/// Every rope of `design` that `plan` lays, in design order; a rope whose vehicle never
/// pulls it (no piece with a rope force) is left out.
pub(crate) fn layings<'a>(design: &Design, plan: &'a Plan, rope_radius: f64) -> Vec<Laying<'a>> {
    let mut out = Vec::new();
    for (r, rope) in design.ropes.iter().enumerate() {
        let Some(vehicle) = plan.vehicles.iter().find(|v| v.id == rope.vehicle) else {
            continue;
        };
        let knots_of_rope = |k: usize| {
            plan.knots
                .get(k)
                .is_some_and(|kp| kp.rope.as_deref() == Some(rope.id.as_str()))
        };
        let mut span: Option<(f64, f64)> = None;
        for s in &vehicle.trajectory.segments {
            if s.rope_force != RopeForce::None && s.knot.is_some_and(knots_of_rope) {
                span = Some(span.map_or((s.t_start, s.t_end), |(a, b)| {
                    (a.min(s.t_start), b.max(s.t_end))
                }));
            }
        }
        let Some((attach, release)) = span else {
            continue;
        };
        let Some(anchor_knot) = design.knots.iter().find(|k| k.id == rope.start) else {
            continue;
        };
        let Some(bar) = design.bars.iter().find(|b| b.id == anchor_knot.bar) else {
            continue;
        };
        let Some(start) = vehicle.trajectory.state(attach) else {
            continue;
        };
        let axis = bar.point_at(anchor_knot.at_m).coords;
        let dir = bar.direction();
        let off = start.pos - axis;
        let out_dir = (off - dir * off.dot(&dir))
            .try_normalize(1e-12)
            .unwrap_or_else(Vector3::z);
        out.push(Laying {
            rope: r,
            trajectory: &vehicle.trajectory,
            attach,
            release,
            anchor: axis + out_dir * (bar.radius_m + rope_radius),
        });
    }
    out
}
