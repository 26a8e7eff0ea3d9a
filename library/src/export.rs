//! Per-vehicle flight plans: timed setpoints (CSV) sampled from a plan.

use std::fmt::Write as _;

use nalgebra::Vector3;
use serde::Serialize;

use crate::heading;
use crate::plan::VehiclePlan;

/// Highest setpoint rate accepted (Hz).
pub const MAX_RATE_HZ: f64 = 10_000.0;
/// Default setpoint rate: the command rate of §V-A (Hz).
pub const DEFAULT_RATE_HZ: f64 = 50.0;
/// Header of the setpoint CSV.
pub const CSV_HEADER: &str = "t,x,y,z,vx,vy,vz,ax,ay,az,yaw,yaw_rate,rope_force";

/// Why an export cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExportError {
    /// The rate is not a finite number in (0, [`MAX_RATE_HZ`]].
    #[error("rate must be a finite number of hertz in (0, {MAX_RATE_HZ}], found {0}")]
    Rate(f64),
}

/// One setpoint of a vehicle (world frame, ENU, SI units).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Setpoint {
    /// Time from take-off (s).
    pub t: f64,
    /// Position (m).
    pub pos: Vector3<f64>,
    /// Velocity (m/s).
    pub vel: Vector3<f64>,
    /// Acceleration (m/s²).
    pub acc: Vector3<f64>,
    /// Heading (rad, about +z from +x, in (−π, π]).
    pub yaw: f64,
    /// Heading rate (rad/s), within the vehicle's slew-rate limit.
    pub yaw_rate: f64,
    /// Rope force commanded to the spool (N).
    pub rope_force: f64,
}

/// Samples a vehicle's plan at `rate` Hz from 0 to its end (the end included).
///
/// The heading points the rope release point (at the back) at the last support point and is
/// slew-rate limited. Cost: O(samples · log segments).
pub fn setpoints(vehicle: &VehiclePlan, rate: f64) -> Result<Vec<Setpoint>, ExportError> {
    if !(rate.is_finite() && rate > 0.0 && rate <= MAX_RATE_HZ) {
        return Err(ExportError::Rate(rate));
    }
    let traj = &vehicle.trajectory;
    let mut raw = Vec::new();
    for t in traj.sample_times(rate) {
        let Some(i) = traj.segment_index(t) else {
            continue;
        };
        let Some(seg) = traj.segments.get(i) else {
            continue;
        };
        let s = seg.state_local(t - seg.t_start);
        let target = seg.support.and_then(|p| heading::desired_yaw(&s.pos, &p));
        raw.push((t, s, target, seg.rope_force.at(&s.pos)));
    }
    let yaw_in: Vec<(f64, Option<f64>)> = raw.iter().map(|r| (r.0, r.2)).collect();
    let yaws = heading::track(&yaw_in, vehicle.yaw_rate_max);
    Ok(raw
        .iter()
        .zip(yaws)
        .map(|((t, s, _, f), (yaw, yaw_rate))| Setpoint {
            t: *t,
            pos: s.pos,
            vel: s.vel,
            acc: s.acc,
            yaw,
            yaw_rate,
            rope_force: *f,
        })
        .collect())
}

/// The setpoint CSV of a vehicle (header [`CSV_HEADER`], one row per setpoint).
pub fn csv(vehicle: &VehiclePlan, rate: f64) -> Result<String, ExportError> {
    let points = setpoints(vehicle, rate)?;
    let mut out = String::with_capacity(points.len() * 160);
    out.push_str(CSV_HEADER);
    out.push('\n');
    for p in points {
        // Writing to a String cannot fail.
        let _ = writeln!(
            out,
            "{:.4},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.4}",
            p.t,
            p.pos.x,
            p.pos.y,
            p.pos.z,
            p.vel.x,
            p.vel.y,
            p.vel.z,
            p.acc.x,
            p.acc.y,
            p.acc.z,
            p.yaw,
            p.yaw_rate,
            p.rope_force
        );
    }
    Ok(out)
}
