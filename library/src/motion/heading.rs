//! Vehicle heading (§III-B): the rope release point, at the back of the vehicle, points at the
//! last support point; the heading follows that target with a slew-rate limit so that a flip
//! (the vehicle passing over the support) becomes a bounded turn.

use std::f64::consts::{PI, TAU};

use nalgebra::{Point3, Vector3};

/// Desired heading (rad, about +z from +x) for a vehicle at `pos` with its rope running to
/// `support`: the body x axis points away from the support. `None` when the two are
/// vertically aligned (no horizontal direction), where the heading is free.
pub fn desired_yaw(pos: &Vector3<f64>, support: &Point3<f64>) -> Option<f64> {
    let d = pos - support.coords;
    (d.x.hypot(d.y) > 1e-6).then(|| d.y.atan2(d.x))
}

/// Wraps an angle to (−π, π].
pub fn wrap(angle: f64) -> f64 {
    let a = angle.rem_euclid(TAU);
    if a > PI { a - TAU } else { a }
}

/// Rate-limited heading tracking over increasing sample times.
///
/// `samples[i] = (t_i, target_i)`: time (s) and desired heading (rad; `None`: hold the current
/// heading); `max_rate` is the slew-rate limit (rad/s). The first sample takes the first defined
/// target. Returns `(yaw, yaw_rate)` per sample, yaw wrapped to (−π, π]; the rate is the one
/// applied until the next sample, so `|yaw_rate| ≤ max_rate` always and yaw is exactly the
/// integral of the rate. Each step turns the shorter way round. Cost: O(n).
pub fn track(samples: &[(f64, Option<f64>)], max_rate: f64) -> Vec<(f64, f64)> {
    let mut yaw = samples.iter().find_map(|s| s.1).unwrap_or(0.0);
    let mut out = Vec::with_capacity(samples.len());
    for (i, &(t, _)) in samples.iter().enumerate() {
        let (step, dt) = match samples.get(i + 1) {
            Some(&(t_next, Some(target))) if t_next > t => {
                let dt = t_next - t;
                let max_step = max_rate.max(0.0) * dt;
                (wrap(target - yaw).clamp(-max_step, max_step), dt)
            }
            _ => (0.0, 1.0),
        };
        out.push((wrap(yaw), step / dt));
        yaw += step;
    }
    out
}
