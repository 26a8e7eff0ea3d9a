//! Rerun recordings of a whole build, for review before construction (`flyknot record`, the
//! server's `recording.rrd`).
//!
//! One timeline, `time` (seconds from take-off, shared by all vehicles). Entity paths are stable
//! (world frame ENU, metres, z up):
//!
//! | path | what | when |
//! |---|---|---|
//! | `structure/bars/<bar>` | `LineStrips3D`: the bar axis, radius = the bar's | static |
//! | `structure/knots/<knot>/plane` | `Arrows3D`: `e_bar`, `e_ad`, `e_n` from the knot point | static |
//! | `structure/knots/<knot>/points` | `Points3D`: N, SW, SE, S (labelled) | static |
//! | `vehicles/<vehicle>/position` | `Points3D`: one point, the setpoint of the CSV export | every 1/50 s |
//! | `vehicles/<vehicle>/heading` | `Arrows3D`: the body x axis (slew-limited yaw), 0.4 m | every 1/50 s |
//! | `vehicles/<vehicle>/path` | `LineStrips3D`: the path flown so far | every 0.1 s |
//! | `vehicles/<vehicle>/rope_force` | `Scalars`: rope force commanded (N) | every 1/50 s |
//! | `vehicles/<vehicle>/speed` | `Scalars`: speed (m/s) | every 1/50 s |
//! | `vehicles/<vehicle>/delays` | `TextLog` (INFO): each hold giving way to another vehicle | at the hold |
//! | `ropes/<link>` | `LineStrips3D`: while laid, from the link's first knot over the current support point to the vehicle (straight pieces); once complete, the link's catenary | while laid, then at completion |
//! | `feasibility` | `TextLog` (ERROR): `<code>: <message>` of each violation (those at the same time as several texts of one entry) | at its time (0 if none) |
//!
//! | `ropes/<link>/simulated` | `LineStrips3D`: the rope of the link as the rope simulation lays and settles it (`flyknot simulate --record`) | every 1/10 s of simulated time |
//!
//! `<link>` is the link id `<from>-><to>`, one path part (Rerun prints it escaped: `a1-\>n2`).
//! A simulated rope is cut into its links where it comes nearest to each knot on its bar; a
//! link not yet reached ends at the rope's free end.

use std::collections::HashMap;

use anyhow::Context as _;
use flyknot::output::export::{self, Setpoint};
use flyknot::plan::{LinkPlan, VehiclePlan};
use flyknot::rope::sim::Simulation;
use flyknot::{Design, Plan};
use nalgebra::Vector3;
use rerun::{
    Arrows3D, EntityPath, EntityPathPart, LineStrips3D, Points3D, RecordingStream,
    RecordingStreamBuilder, Scalars, TextLog, ViewCoordinates,
};

/// The Rerun application id of Flyknot recordings.
pub const APPLICATION_ID: &str = "flyknot";
/// The timeline: seconds from take-off.
pub const TIMELINE: &str = "time";
/// Rate of the vehicle samples (Hz): the default setpoint rate, so that the logged positions
/// are those of the CSV export.
pub const RATE_HZ: f64 = export::DEFAULT_RATE_HZ;
/// Every how many samples the path so far is logged.
const PATH_EVERY: usize = 5;
/// Length of the heading arrow (m).
const HEADING_ARROW_M: f64 = 0.4;
/// Radius of a vehicle's point (m).
const VEHICLE_RADIUS_M: f32 = 0.1;
/// Radius of rope lines (m).
const ROPE_RADIUS_M: f32 = 0.01;

/// The recording of a plan as the bytes of an `.rrd` file (through Rerun's memory sink).
pub fn to_bytes(design: &Design, plan: &Plan) -> anyhow::Result<Vec<u8>> {
    to_memory(|rec| log_plan(rec, design, plan))
}

/// The bytes of an `.rrd` file of what `log` logs (through Rerun's memory sink).
fn to_memory(log: impl FnOnce(&RecordingStream) -> anyhow::Result<()>) -> anyhow::Result<Vec<u8>> {
    let (rec, storage) = RecordingStreamBuilder::new(APPLICATION_ID)
        .memory()
        .context("cannot start a Rerun recording")?;
    log(&rec)?;
    rec.flush_blocking()
        .context("cannot flush the Rerun recording")?;
    storage
        .drain_as_bytes()
        .context("cannot encode the Rerun recording")
}

/// Rate of the simulated rope frames of [`to_bytes_simulated`] (Hz).
pub const SIMULATED_RATE_HZ: f64 = 10.0;
/// How near a simulated rope must come to a knot's axis point to have reached it (m): the bar
/// radius and the rope around it, with room.
const REACHED_M: f64 = 0.1;

/// The recording of a plan as [`to_bytes`], with the ropes of a rope simulation over time
/// (`ropes/<link>/simulated`; `sim` simulated with frames, see [`SIMULATED_RATE_HZ`]).
pub fn to_bytes_simulated(
    design: &Design,
    plan: &Plan,
    sim: &Simulation,
) -> anyhow::Result<Vec<u8>> {
    to_memory(|rec| {
        log_plan(rec, design, plan)?;
        log_simulated(rec, plan, sim)
    })
}

/// Logs each simulated frame's ropes, cut into their links.
fn log_simulated(rec: &RecordingStream, plan: &Plan, sim: &Simulation) -> anyhow::Result<()> {
    let origins = knot_origins(plan);
    for frame in &sim.frames {
        rec.set_duration_secs(TIMELINE, frame.t);
        for (settled, points) in sim.ropes.iter().zip(&frame.ropes) {
            let mut start = 0;
            for link in plan.links.iter().filter(|l| l.rope == settled.id) {
                let Some(piece) = points.get(start..).filter(|p| p.len() >= 2) else {
                    break;
                };
                // Where the rope comes nearest the link's end knot, if it reached it.
                let nearest = origins.get(link.to.as_str()).and_then(|o| {
                    piece
                        .iter()
                        .map(|p| (Vector3::new(p[0], p[1], p[2]).cast::<f64>() - o).norm())
                        .enumerate()
                        .min_by(|a, b| a.1.total_cmp(&b.1))
                        .filter(|(_, d)| *d < REACHED_M)
                        .map(|(i, _)| i)
                });
                let end = nearest.map_or(piece.len(), |i| i + 1);
                let strip = piece.get(..end.max(2)).unwrap_or(piece);
                rec.log(
                    path(&["ropes", &link.id, "simulated"]),
                    &LineStrips3D::new([strip.to_vec()]).with_radii([ROPE_RADIUS_M]),
                )?;
                match nearest {
                    Some(i) => start += i,
                    None => break,
                }
            }
        }
    }
    Ok(())
}

/// Streams the recording of a plan to a running Rerun viewer at `url`
/// (e.g. `rerun+http://127.0.0.1:9876/proxy`).
pub fn stream(design: &Design, plan: &Plan, url: &str) -> anyhow::Result<()> {
    let rec = RecordingStreamBuilder::new(APPLICATION_ID)
        .connect_grpc_opts(url)
        .with_context(|| format!("cannot connect to a Rerun viewer at {url}"))?;
    log_plan(&rec, design, plan)?;
    rec.flush_blocking()
        .with_context(|| format!("cannot send the recording to {url}"))
}

/// An entity path from parts, each taken literally (no escaping needed in ids).
fn path(parts: &[&str]) -> EntityPath {
    EntityPath::new(parts.iter().map(|p| EntityPathPart::new(*p)).collect())
}

fn f32s(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// Each laid-out knot's point on its bar axis (its plane's origin), by id.
fn knot_origins(plan: &Plan) -> HashMap<&str, Vector3<f64>> {
    plan.knots
        .iter()
        .filter_map(|k| Some((k.id.as_str(), k.plane?.origin.coords)))
        .collect()
}

/// Logs everything of a plan to `rec`.
fn log_plan(rec: &RecordingStream, design: &Design, plan: &Plan) -> anyhow::Result<()> {
    rec.log_static("/", &ViewCoordinates::RIGHT_HAND_Z_UP())?;
    log_structure(rec, design, plan)?;
    let origins = knot_origins(plan);
    for v in &plan.vehicles {
        log_vehicle(rec, plan, v, &origins)?;
    }
    for link in &plan.links {
        if let (Some(t), Some(c)) = (link.t_done, &link.catenary) {
            rec.set_duration_secs(TIMELINE, t);
            let points: Vec<[f32; 3]> = c.points.iter().map(|p| p.map(|x| x as f32)).collect();
            rec.log(
                path(&["ropes", &link.id]),
                &LineStrips3D::new([points]).with_radii([ROPE_RADIUS_M]),
            )?;
        }
    }
    // Violations at the same time are one entry of several texts (a timeline keeps one row
    // per entity and time).
    let mut by_time: Vec<(f64, Vec<String>)> = Vec::new();
    for violation in &plan.feasibility.violations {
        let t = violation.t.unwrap_or(0.0);
        let code = serde_json::to_value(violation.code)
            .ok()
            .and_then(|c| c.as_str().map(str::to_owned))
            .unwrap_or_default();
        let text = format!("{code}: {}", violation.message);
        match by_time.iter_mut().find(|(u, _)| *u == t) {
            Some((_, texts)) => texts.push(text),
            None => by_time.push((t, vec![text])),
        }
    }
    for (t, texts) in by_time {
        rec.set_duration_secs(TIMELINE, t);
        let levels = vec![rerun::TextLogLevel::ERROR; texts.len()];
        rec.log(
            "feasibility",
            &TextLog::update_fields()
                .with_many_text(texts)
                .with_many_level(levels),
        )?;
    }
    Ok(())
}

/// The static structure: bars, knot planes and knot points.
fn log_structure(rec: &RecordingStream, design: &Design, plan: &Plan) -> anyhow::Result<()> {
    for bar in &design.bars {
        rec.log_static(
            path(&["structure", "bars", &bar.id]),
            &LineStrips3D::new([[bar.from.map(|x| x as f32), bar.to.map(|x| x as f32)]])
                .with_radii([bar.radius_m as f32]),
        )?;
    }
    for knot in &plan.knots {
        if let Some(plane) = knot.plane {
            let scale = 2.0 * knot.clearance_m;
            rec.log_static(
                path(&["structure", "knots", &knot.id, "plane"]),
                &Arrows3D::from_vectors(
                    [plane.e_bar, plane.e_ad, plane.e_n].map(|e| f32s(&(e * scale))),
                )
                .with_origins([f32s(&plane.origin.coords); 3])
                .with_labels(["e_bar", "e_ad", "e_n"])
                .with_colors([[220, 60, 60], [60, 200, 60], [60, 60, 220]]),
            )?;
        }
        if let Some(p) = knot.points {
            rec.log_static(
                path(&["structure", "knots", &knot.id, "points"]),
                &Points3D::new([p.N, p.SW, p.SE, p.S].map(|q| q.map(|x| x as f32)))
                    .with_labels(["N", "SW", "SE", "S"])
                    .with_radii([0.03]),
            )?;
        }
    }
    Ok(())
}

/// One vehicle over time: its setpoints, path, scalars, the rope it lays and its holds.
fn log_vehicle(
    rec: &RecordingStream,
    plan: &Plan,
    v: &VehiclePlan,
    origins: &HashMap<&str, Vector3<f64>>,
) -> anyhow::Result<()> {
    let points = export::setpoints(v, RATE_HZ)?;
    let id = v.id.as_str();
    let mut flown: Vec<[f32; 3]> = Vec::new();
    for (i, p) in points.iter().enumerate() {
        rec.set_duration_secs(TIMELINE, p.t);
        let here = f32s(&p.pos);
        rec.log(
            path(&["vehicles", id, "position"]),
            &Points3D::new([here]).with_radii([VEHICLE_RADIUS_M]),
        )?;
        let facing = Vector3::new(p.yaw.cos(), p.yaw.sin(), 0.0) * HEADING_ARROW_M;
        rec.log(
            path(&["vehicles", id, "heading"]),
            &Arrows3D::from_vectors([f32s(&facing)]).with_origins([here]),
        )?;
        rec.log(
            path(&["vehicles", id, "rope_force"]),
            &Scalars::single(p.rope_force),
        )?;
        rec.log(
            path(&["vehicles", id, "speed"]),
            &Scalars::single(p.vel.norm()),
        )?;
        if i % PATH_EVERY == 0 || i + 1 == points.len() {
            flown.push(here);
            rec.log(
                path(&["vehicles", id, "path"]),
                &LineStrips3D::new([flown.clone()]),
            )?;
        }
        if let Some((link, shape)) = rope_being_laid(plan, v, p, origins) {
            rec.log(
                path(&["ropes", &link.id]),
                &LineStrips3D::new([shape]).with_radii([ROPE_RADIUS_M]),
            )?;
        }
    }
    for d in &v.delays {
        rec.set_duration_secs(TIMELINE, d.t);
        rec.log(
            path(&["vehicles", id, "delays"]),
            &TextLog::new(format!("holds {:.2} s: {}", d.duration, d.reason))
                .with_level(rerun::TextLogLevel::INFO),
        )?;
    }
    Ok(())
}

/// The link vehicle `v` lays at setpoint `p`, with the rope's current shape: from the link's
/// first knot, over the support point the rope runs from, to the vehicle. `None` while no rope
/// is being laid (transits, holds before the rope, after the link is complete).
fn rope_being_laid<'a>(
    plan: &'a Plan,
    v: &VehiclePlan,
    p: &Setpoint,
    origins: &HashMap<&str, Vector3<f64>>,
) -> Option<(&'a LinkPlan, Vec<[f32; 3]>)> {
    let seg = v
        .trajectory
        .segment_index(p.t)
        .and_then(|i| v.trajectory.segments.get(i))?;
    let support = seg.support?.coords;
    let knot = plan.knots.get(seg.knot?)?;
    let link = plan
        .links
        .iter()
        .find(|l| l.to == knot.id && l.vehicle == v.id)?;
    if link.t_done.is_some_and(|done| p.t >= done) {
        return None;
    }
    let start = origins.get(link.from.as_str()).copied().unwrap_or(support);
    let mut shape = vec![f32s(&start)];
    if (support - start).norm() > 1e-9 {
        shape.push(f32s(&support));
    }
    shape.push(f32s(&p.pos));
    Some((link, shape))
}
