//! The rope simulated as it is laid: proof that each knot really forms and holds.
//!
//! The plan proves that the vehicle's *path* has the knot's P-data; the rope is not the path.
//! Here every rope of a design is simulated as its vehicle flies the plan: a discretised
//! inextensible rope (`body`, `chain`) under gravity, paid out by the spool at the plan's
//! rope force, in contact with the bars (Coulomb friction: the capstan law per run of contact)
//! and with laid rope (`contact`), its anchor fixed. After the last move the vehicle holds
//! the rope's end fast, the world settles, and `report` reads each knot's P-data off the
//! settled rope with the library's own topology code, how far it slipped, and each link's
//! sag and end tensions; `progress` reads each knot's rope the same way every 0.1 s while it
//! is laid, so a knot that does not form says how far it got and when it came undone.
//!
//! **Experimental.** Tested against closed forms (a hanging rope is the catenary within 1 %,
//! Atwood's machine within 2 %, the capstan holds up to e^{μθ} within 5 % and a rope sliding
//! over a rough bar slides as the capstan law says within 10–20 %, a rope falling two
//! diameters a substep across another stays on its side, a rope pulled with 2 N at each end
//! over a bar stays on it, a rope over a fixed rope slides as Atwood's machine within 3 % with
//! points every 5 mm and 8 passes). Of the library knots laid by their plans on a bar square
//! to the approach, the round turn and the half hitch settle with their whole P-data (at an
//! oblique pose the half hitch loses its last crossing: the skewed link and the tuck's tail
//! together slide its wrap along the bar). The paper's munter hitch forms and slips 4 mm, but
//! the tying draws rope into it over its first contact and its link settles 5.4 mm short, its
//! sag 9.6 % under the catenary's (`sag-mismatch`) until learned on the rope plant
//! ([`crate::rope::learning::simulate_on_rope`]); the clove and girth hitches reach 6 of their
//! 8 columns (docs/physics.md traces each). Rope pulled harder than
//! about 3 N at each end over a bar cuts through it: its segments, held at their ends, cut
//! the bar. Rope on rope has no friction yet, so a knot's crossings do not pinch either: the
//! knot verdicts say what this model does, not yet what a real rope does. `flyknot simulate`, the server's
//! `…/simulation` and the editor's Simulate report them as this module finds them (issue 10).
//!
//! Pure and deterministic: no I/O, a fixed order of operations. With the `parallel` feature
//! (the server and CLI build it; wasm does not) ropes that do not touch one another are stepped
//! on rayon's threads, with the same bits as on one.

mod body;
mod chain;
mod contact;
mod drive;
mod progress;
mod report;
mod world;

#[cfg(test)]
mod tests;

use nalgebra::Vector3;
use schemars::JsonSchema;
use serde::Serialize;

use crate::check::feasibility::{Code, Feasibility, Violation};
use crate::design::Design;
use crate::knot::pdata::PData;
use crate::plan::{Plan, knot_pdata};
use body::{Body, End};
use contact::{BarShape, Friction};
pub use progress::{KnotProgress, PROGRESS_STEP_S};
use report::Grip;
use world::{GRAVITY, Physics, World};

/// A knot slips when it moves more than this along its bar, or lets this much rope through
/// it, after it is tied (m).
pub const SLIP_LIMIT_M: f64 = 0.01;
/// A link's settled sag off its catenary's by more than this fraction is a mismatch.
pub const SAG_TOLERANCE: f64 = 0.05;
/// Substeps between two looks at whether the ropes have settled.
const SETTLE_CHECK_STEPS: u64 = 100;
/// Most rope points a simulation holds (all ropes): about 4 km of rope at 2 cm.
pub const MAX_POINTS: usize = 200_000;

/// The constants of a simulation (SI units). [`SimParams::default`] is what `flyknot
/// simulate` uses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, JsonSchema)]
pub struct SimParams {
    /// Rope segment length (m); at most 0.02.
    pub segment_m: f64,
    /// Substep (s); at most 0.001.
    pub substep_s: f64,
    /// Most solver passes per substep (a pass after one that left nothing to do is skipped).
    pub passes: usize,
    /// Axial stiffness EA of the rope (N).
    pub stiffness_n: f64,
    /// Viscous damping of the rope's motion while it is laid (1/s): air drag, roughly.
    pub damping_per_s: f64,
    /// Damping while the released ropes settle (1/s).
    pub settle_damping_per_s: f64,
    /// The ropes have settled when no point moves faster than this (m/s), over 0.1 s.
    pub settle_speed_m_s: f64,
    /// Longest time the ropes are given to settle after the last release (s).
    pub max_settle_s: f64,
    /// Rate of the recorded rope frames (Hz); 0 records none.
    pub frame_rate_hz: f64,
}

impl Default for SimParams {
    fn default() -> Self {
        SimParams {
            segment_m: 0.02,
            substep_s: 1e-3,
            passes: 4,
            stiffness_n: 2e4,
            damping_per_s: 0.5,
            settle_damping_per_s: 3.0,
            settle_speed_m_s: 1e-3,
            max_settle_s: 15.0,
            frame_rate_hz: 0.0,
        }
    }
}

/// Why a simulation could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// A parameter is out of range; the field and what it must be.
    #[error("{field}: {reason}")]
    Params {
        /// The parameter.
        field: &'static str,
        /// What it must be.
        reason: String,
    },
    /// The ropes need more points than [`MAX_POINTS`]: use longer segments or fewer ropes.
    #[error("the ropes need {points} points, more than the {limit} a simulation holds")]
    TooLarge {
        /// Points the ropes reached.
        points: usize,
        /// The limit.
        limit: usize,
    },
    /// The caller asked to stop (see [`simulate_until`]) at simulated time `t` (s).
    #[error("the simulation was stopped at t = {t:.2} s")]
    Stopped {
        /// Simulated time when it stopped (s).
        t: f64,
    },
}

/// Substeps between two checks of [`simulate_until`]'s stop condition: 0.1 s of simulated
/// time at the default substep, a few milliseconds of computing.
const STOP_CHECK_STEPS: u64 = 100;

/// A knot as the settled rope ties it.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct KnotOutcome {
    /// Knot id.
    pub id: String,
    /// Whether the settled rope, read in the knot plane, has the design's P-data (an anchor:
    /// always).
    pub formed: bool,
    /// The P-data read off the settled rope (absent for an anchor, or where it has none).
    pub pdata: Option<PData>,
    /// How far the knot moved along its bar, or let rope through, after it was tied (m);
    /// absent where the rope does not touch the knot's bar (nothing to measure: the knot is
    /// not formed).
    pub slip_m: Option<f64>,
    /// Where the settled knot sits along its bar from its designed point (m, positive towards
    /// the bar's `to` end): the mean position of the rope's points on the bar, as the paper's
    /// lateral error Δy is measured. Absent where the rope does not touch the bar.
    pub lateral_m: Option<f64>,
    /// How far the knot got while its rope was laid and settled: the most of its P-data the
    /// rope had at once, when, and when and in which move it lost it (absent for an anchor).
    pub progress: Option<KnotProgress>,
}

/// A link as the settled rope hangs.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct LinkOutcome {
    /// `"<from>-><to>"`.
    pub id: String,
    /// Start knot id.
    pub from: String,
    /// End knot id.
    pub to: String,
    /// Settled sag: the largest drop below the chord between where the rope leaves the two
    /// bars (m); at a knot whose rope came off its bar, the chord ends at the rope's point
    /// nearest the bar's axis.
    pub sag_m: f64,
    /// The plan's catenary sag (m), if it has one.
    pub catenary_sag_m: Option<f64>,
    /// Rope between the two bars (m).
    pub length_m: f64,
    /// Tension where the rope leaves the `from` knot (N).
    pub tension_from_n: f64,
    /// Tension where it reaches the `to` knot (N).
    pub tension_to_n: f64,
}

/// A rope's settled polyline, anchor first.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct SettledRope {
    /// Rope id.
    pub id: String,
    /// The points (m).
    pub points: Vec<[f64; 3]>,
}

/// The ropes at one time of the simulation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Frame {
    /// Time on the plan's timeline (s).
    pub t: f64,
    /// Each laid rope's points (m), in [`Simulation::ropes`] order.
    pub ropes: Vec<Vec<[f32; 3]>>,
}

/// What the simulated ropes did: each knot, each link, each settled rope, and the verdicts.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Simulation {
    /// Every knot on a laid rope, in design order.
    pub knots: Vec<KnotOutcome>,
    /// Every laid link, rope by rope.
    pub links: Vec<LinkOutcome>,
    /// Every laid rope, settled.
    pub ropes: Vec<SettledRope>,
    /// The plan's verdicts and the simulation's (`knot-not-formed`, `knot-slips`,
    /// `sag-mismatch`).
    pub feasibility: Feasibility,
    /// Whether the ropes came to rest within [`SimParams::max_settle_s`].
    pub settled: bool,
    /// Simulated time, from the first rope laid to rest (s).
    pub simulated_s: f64,
    /// The ropes over time, at [`SimParams::frame_rate_hz`].
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub frames: Vec<Frame>,
}

impl SimParams {
    fn check(&self) -> Result<(), SimError> {
        let bad = |field, reason: &str| {
            Err(SimError::Params {
                field,
                reason: reason.to_owned(),
            })
        };
        if !(self.segment_m > 0.0 && self.segment_m <= 0.02) {
            return bad("segment_m", "must be in (0, 0.02] m");
        }
        if !(self.substep_s > 0.0 && self.substep_s <= 1e-3) {
            return bad("substep_s", "must be in (0, 0.001] s");
        }
        if self.passes == 0 || self.passes > 16 {
            return bad("passes", "must be 1 to 16");
        }
        for (field, v) in [
            ("stiffness_n", self.stiffness_n),
            ("settle_speed_m_s", self.settle_speed_m_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, "must be a positive number");
            }
        }
        for (field, v) in [
            ("damping_per_s", self.damping_per_s),
            ("settle_damping_per_s", self.settle_damping_per_s),
            ("max_settle_s", self.max_settle_s),
            ("frame_rate_hz", self.frame_rate_hz),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, "must be a number ≥ 0");
            }
        }
        Ok(())
    }
}

/// One knot being followed: its index, bar, the birth times of its rope, and where it gripped
/// its bar when it was tied.
#[derive(Debug, Clone)]
struct Watch {
    knot: usize,
    bar: BarShape,
    body: usize,
    born: (f64, f64),
    /// When its first cross arc starts (s): its rope is read from then on.
    from: f64,
    tied_at: f64,
    tied: Option<Grip>,
    /// Its readings while it is laid and settles (absent for a knot without P-data).
    progress: Option<progress::Tracker>,
}

/// Simulates every rope of `design` as `plan` lays it, lets the released ropes settle, and
/// reports each knot and link (see the module docs).
///
/// Arguments: the design and its plan ([`crate::plan::plan`]), and the simulation's
/// constants. Returns the outcomes, or why the simulation could not run (bad parameters, too
/// much rope). Cost: O(points) per substep and pass, a few solves each; the paper's
/// experiment (`designs/munter-hitch-experiment.json`) is about 10⁷ point-substeps.
pub fn simulate(design: &Design, plan: &Plan, params: &SimParams) -> Result<Simulation, SimError> {
    simulate_until(design, plan, params, &|| false)
}

/// [`simulate`], stopping with [`SimError::Stopped`] as soon as `stop` returns true (asked every
/// 100 substeps, 0.1 s at the default substep): for a caller whose design changed while it was
/// simulated. With the `parallel` feature the simulation runs on a pool of threads of its
/// own (as many as rayon gives by default, `RAYON_NUM_THREADS` or the cores), and `stop` is
/// asked from one of them: hence `Sync`.
/// Cost: as [`simulate`], plus one call of `stop` per check, and with `parallel` the start of
/// the pool's threads.
pub fn simulate_until(
    design: &Design,
    plan: &Plan,
    params: &SimParams,
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<Simulation, SimError> {
    params.check()?;
    // With `parallel` the substeps run on one of the pool's threads, which then shares the
    // ropes with the pool's other threads directly: from a thread outside the pool, every
    // substep handed its ropes over and waited to be woken (a tenth of the canopy's time went
    // to the kernel, even with one thread). The pool is the simulation's own: in rayon's
    // global pool, a thread waiting for one simulation's ropes could take up a concurrent
    // simulation whole, and hold the first (and its stop condition) until that one ended.
    // Where no thread can be started, it runs on the calling thread.
    #[cfg(feature = "parallel")]
    if let Ok(pool) = rayon::ThreadPoolBuilder::new().build() {
        return pool.install(|| run(design, plan, params, stop));
    }
    run(design, plan, params, stop)
}

/// [`simulate_until`] once its parameters are checked, on the calling thread.
fn run(
    design: &Design,
    plan: &Plan,
    params: &SimParams,
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<Simulation, SimError> {
    let rope_radius = design.rope.diameter_m / 2.0;
    let bars: Vec<BarShape> = design
        .bars
        .iter()
        .map(|b| BarShape::new(b.start().coords, b.end().coords, b.radius_m, rope_radius))
        .collect();
    let physics = Physics {
        dt: params.substep_s,
        iterations: params.passes,
        compliance: 1.0 / params.stiffness_n,
        damping_per_s: params.damping_per_s,
        diameter: design.rope.diameter_m,
        friction: Friction {
            stat: design.rope.static_friction,
            dynamic: design.rope.dynamic_friction,
        },
    };
    let mut world = World::new(bars.clone(), physics);
    let layings = drive::layings(design, plan, rope_radius);
    let mass_per_m = design.rope.weight_per_m / GRAVITY;
    // The knots followed, by the body that lays them.
    let mut watches = watches(design, plan, &layings, &bars);
    let dt = params.substep_s;
    // The knots' ropes are read every PROGRESS_STEP_S, counted in substeps.
    let progress_steps = ((PROGRESS_STEP_S / dt).round() as u64).max(1);
    let t0 = layings
        .iter()
        .map(|l| l.attach)
        .fold(f64::INFINITY, f64::min);
    let t1 = layings
        .iter()
        .map(|l| l.release)
        .fold(f64::NEG_INFINITY, f64::max);
    let mut frames = Vec::new();
    let mut next_frame = t0;
    // One body per laying, in laying order: a lone anchored point until its rope attaches.
    world.bodies = layings
        .iter()
        .map(|l| Body::new(&[l.anchor], mass_per_m, true, params.segment_m))
        .collect();
    // Readies body `b` for the substep ending at `t`: its end where its vehicle is. After
    // its last move the vehicle holds the rope fast where it let go of the knot (its spool
    // locked): the knot then holds its link against the tail.
    let ready = |b: usize, body: &mut Body, t: f64| {
        let Some(laying) = layings.get(b).filter(|l| t >= l.attach) else {
            return;
        };
        match laying.spool(t.min(laying.release)) {
            Some((at, vel, force)) if t <= laying.release => {
                body.end = End::Spool { at, vel, force };
            }
            Some(_) => {
                if let Some(&end) = body.x.last() {
                    body.hold_end(end);
                }
            }
            None => body.end = End::Free,
        }
    };
    // Reads `body`'s knots `watches` after substep number `k`, ending at `t`.
    let read = |body: &Body, watches: &mut Vec<Watch>, k: u64, t: f64| {
        let look = k.is_multiple_of(progress_steps);
        for w in watches {
            if w.tied.is_none() && t >= w.tied_at {
                w.tied = report::grip(body, &w.bar, w.born, physics.diameter);
            }
            if look
                && t >= w.from
                && let (Some(tracker), Some(kp)) = (&mut w.progress, plan.knots.get(w.knot))
            {
                let reading = report::grip(body, &w.bar, w.born, physics.diameter)
                    .and_then(|g| report::read_pdata(body, &w.bar, &g, knot_reach(kp), kp));
                tracker.look(t, reading.as_ref());
            }
        }
    };
    let (mut t, mut settled) = (t0, layings.is_empty());
    // Substeps done; substep `k` (from 1) ends at t0 + (k − 1) dt.
    let mut k: u64 = 0;
    let mut last_check: Vec<Vector3<f64>> = Vec::new();
    let mut times: Vec<f64> = Vec::new();
    while t0.is_finite() && !settled {
        // The next block of substeps: up to the next check of the stop condition or of
        // settling, the next frame, or the end of the laying, where the world is read whole.
        let laying_done = t0 + k as f64 * dt > t1;
        if laying_done {
            world.physics.damping_per_s = params.settle_damping_per_s;
        }
        times.clear();
        for next in k + 1.. {
            let at = t0 + (next - 1) as f64 * dt;
            if (at > t1) != laying_done {
                break;
            }
            times.push(at);
            if next.is_multiple_of(STOP_CHECK_STEPS)
                || next.is_multiple_of(SETTLE_CHECK_STEPS)
                || (params.frame_rate_hz > 0.0 && at >= next_frame)
            {
                break;
            }
        }
        // Ropes apart through the last block likely stay apart through this one: each then
        // runs through it on its own thread. Else, or where they came near, substep by
        // substep.
        let stepped = (times.len() > 1 && world.apart_for(times.len()))
            .then(|| {
                world.block(&times, &mut watches, ready, |body, watches, i, at| {
                    read(body, watches, k + 1 + i as u64, at)
                })
            })
            .flatten();
        let points = match stepped {
            Some(points) => points,
            None => {
                let mut points = Vec::with_capacity(times.len());
                for (i, &at) in times.iter().enumerate() {
                    for (b, body) in world.bodies.iter_mut().enumerate() {
                        ready(b, body, at);
                    }
                    world.substep(at);
                    for (body, watches) in world.bodies.iter().zip(watches.iter_mut()) {
                        read(body, watches, k + 1 + i as u64, at);
                    }
                    points.push(world.bodies.iter().map(Body::len).sum());
                }
                points
            }
        };
        k += times.len() as u64;
        t = times.last().copied().unwrap_or(t);
        // As substep by substep: too much rope at a substep before the block's last ends it
        // there; at the last, the stop condition is asked first.
        let too_large = |points: usize| SimError::TooLarge {
            points,
            limit: MAX_POINTS,
        };
        let (last, earlier) = points.split_last().unwrap_or((&0, &[]));
        if let Some(&points) = earlier.iter().find(|p| **p > MAX_POINTS) {
            return Err(too_large(points));
        }
        if k.is_multiple_of(STOP_CHECK_STEPS) && stop() {
            return Err(SimError::Stopped { t });
        }
        if *last > MAX_POINTS {
            return Err(too_large(*last));
        }
        if params.frame_rate_hz > 0.0 && t >= next_frame {
            frames.push(frame(&world, t));
            next_frame += 1.0 / params.frame_rate_hz;
        }
        // Settled: no point has moved faster than the threshold over the last 0.1 s (a
        // point rattling against a bar within a substep does not count as moving).
        if laying_done && k.is_multiple_of(SETTLE_CHECK_STEPS) {
            let now: Vec<Vector3<f64>> = world
                .bodies
                .iter()
                .flat_map(|b| b.x.iter().copied())
                .collect();
            let window = SETTLE_CHECK_STEPS as f64 * dt;
            let fastest = if now.len() == last_check.len() {
                now.iter()
                    .zip(&last_check)
                    .map(|(a, b)| (a - b).norm() / window)
                    .fold(0.0, f64::max)
            } else {
                f64::INFINITY
            };
            last_check = now;
            if fastest < params.settle_speed_m_s {
                settled = true;
            } else if t - t1 > params.max_settle_s {
                break;
            }
        }
    }
    let watches: Vec<Watch> = watches.into_iter().flatten().collect();
    Ok(outcome(
        design,
        plan,
        &world,
        &layings,
        &watches,
        (t, t - t0.min(t), settled, frames),
    ))
}

/// The knots to follow, by the body (laying) whose rope ties them: each tied knot of a laid
/// rope, with the birth window of its rope (from the previous knot's last arc to the next
/// one's first) and when it is tied.
fn watches(
    design: &Design,
    plan: &Plan,
    layings: &[drive::Laying],
    bars: &[BarShape],
) -> Vec<Vec<Watch>> {
    let mut out: Vec<Vec<Watch>> = layings.iter().map(|_| Vec::new()).collect();
    // Body `body` lays `layings[body]`.
    for (body, (laying, out)) in layings.iter().zip(out.iter_mut()).enumerate() {
        let Some(rope) = design.ropes.get(laying.rope) else {
            continue;
        };
        let ids: Vec<&str> = rope.links.iter().map(|link| link.to.as_str()).collect();
        let windows: Vec<Option<[f64; 2]>> = ids
            .iter()
            .map(|id| {
                plan.knots
                    .iter()
                    .find(|k| k.id == *id)
                    .and_then(|k| k.window)
            })
            .collect();
        for (j, id) in ids.iter().enumerate() {
            let Some(knot) = design.knots.iter().position(|k| k.id == *id) else {
                continue;
            };
            let (Some(Some(window)), Some(bar)) = (
                windows.get(j),
                design
                    .knots
                    .get(knot)
                    .and_then(|k| design.bars.iter().position(|b| b.id == k.bar))
                    .and_then(|b| bars.get(b)),
            ) else {
                continue;
            };
            let before = j
                .checked_sub(1)
                .and_then(|p| windows.get(p).copied().flatten())
                .map_or(f64::NEG_INFINITY, |w| w[1]);
            let after = windows
                .get(j + 1)
                .copied()
                .flatten()
                .map_or(f64::INFINITY, |w| w[0]);
            out.push(Watch {
                knot,
                bar: *bar,
                body,
                born: (before, after),
                from: window[0],
                tied_at: window[1],
                tied: None,
                progress: design
                    .knots
                    .get(knot)
                    .and_then(knot_pdata)
                    .map(|want| progress::Tracker::new(&want)),
            });
        }
    }
    out
}

/// How far from its bar's axis a knot's rope is read (m): the distance of its S from the
/// axis, as the plan's proof reads the flown path from S on (its clearance if unplaced).
fn knot_reach(kp: &crate::plan::KnotPlan) -> f64 {
    kp.points
        .zip(kp.plane)
        .map_or(kp.clearance_m, |(p, plane)| {
            -plane.to_local(&nalgebra::Point3::from(p.S)).y
        })
}

fn frame(world: &World, t: f64) -> Frame {
    Frame {
        t,
        ropes: world
            .bodies
            .iter()
            .map(|b| {
                b.x.iter()
                    .map(|p| [p.x as f32, p.y as f32, p.z as f32])
                    .collect()
            })
            .collect(),
    }
}

/// The outcomes and verdicts from the settled world.
fn outcome(
    design: &Design,
    plan: &Plan,
    world: &World,
    layings: &[drive::Laying],
    watches: &[Watch],
    (end, simulated_s, settled, frames): (f64, f64, bool, Vec<Frame>),
) -> Simulation {
    let diameter = design.rope.diameter_m;
    let dt = world.physics.dt;
    let mut violations = plan.feasibility.violations.clone();
    let mut knots = Vec::new();
    // Where each knot's rope ends its links, by knot and body: its grip's first and last
    // points, or for a knot whose rope came off its bar its point nearest the bar's axis.
    let mut ends: Vec<(usize, usize, [usize; 2])> = Vec::new();
    for (k, kp) in plan.knots.iter().enumerate() {
        let Some(w) = watches.iter().find(|w| w.knot == k) else {
            if kp.rope.is_some() && kp.pdata.is_none() {
                knots.push(KnotOutcome {
                    id: kp.id.clone(),
                    formed: true,
                    pdata: None,
                    slip_m: Some(0.0),
                    lateral_m: None,
                    progress: None,
                });
            }
            continue;
        };
        let Some(body) = world.bodies.get(w.body) else {
            continue;
        };
        let grip = report::grip(body, &w.bar, w.born, diameter);
        let pdata = grip.and_then(|g| report::read_pdata(body, &w.bar, &g, knot_reach(kp), kp));
        // The settled reading is the last one, whatever the substep.
        let progress = w
            .progress
            .as_ref()
            .zip(layings.get(w.body))
            .map(|(tracker, l)| {
                let mut tracker = tracker.clone();
                tracker.look(end, pdata.as_ref());
                tracker.progress(l.trajectory, (k, &plan.knots), l.release)
            });
        let want = design.knots.get(k).and_then(knot_pdata);
        let formed = pdata.is_some() && pdata == want;
        let slip_m = match (grip, w.tied) {
            (Some(g), Some(t)) => Some((g.along - t.along).abs().max((g.enters - t.enters).abs())),
            _ => None,
        };
        if !formed {
            violations.push(
                Violation::new(
                    Code::KnotNotFormed,
                    format!(
                        "knot {}: the settled rope reads P-data {}, the design's is {}{}",
                        kp.id,
                        pdata
                            .as_ref()
                            .map_or("none".into(), |p| format!("{:?}", p.rows())),
                        want.as_ref()
                            .map_or("none".into(), |p| format!("{:?}", p.rows())),
                        progress
                            .as_ref()
                            .map_or(String::new(), |p| format!("; {}", p.describe()))
                    ),
                )
                .with_knot(&kp.id),
            );
        }
        if let Some(slip_m) = slip_m.filter(|s| *s > SLIP_LIMIT_M) {
            violations.push(
                Violation::new(
                    Code::KnotSlips,
                    format!(
                        "knot {}: slips {:.3} m after it is tied (limit {SLIP_LIMIT_M} m)",
                        kp.id, slip_m
                    ),
                )
                .with_knot(&kp.id),
            );
        }
        let knot_ends = grip
            .map(|g| [g.first, g.last])
            .or_else(|| report::nearest(body, &w.bar, w.born).map(|i| [i, i]));
        if let Some(e) = knot_ends {
            ends.push((k, w.body, e));
        }
        let lateral_m = grip
            .zip(design.knots.get(k))
            .map(|(g, knot)| g.along - knot.at_m);
        knots.push(KnotOutcome {
            id: kp.id.clone(),
            formed,
            pdata,
            slip_m,
            lateral_m,
            progress,
        });
    }
    let mut links = Vec::new();
    let mut body_of_rope = vec![None; design.ropes.len()];
    for (body, laying) in layings.iter().enumerate() {
        if let Some(slot) = body_of_rope.get_mut(laying.rope) {
            *slot = Some(body);
        }
    }
    for lp in &plan.links {
        let Some(r) = design.ropes.iter().position(|r| r.id == lp.rope) else {
            continue;
        };
        let Some(Some(b)) = body_of_rope.get(r) else {
            continue;
        };
        let Some(body) = world.bodies.get(*b) else {
            continue;
        };
        let index = |id: &str| design.knots.iter().position(|k| k.id == id);
        let end_of = |k: Option<usize>, last: bool| {
            ends.iter()
                .find(|(ek, eb, _)| Some(*ek) == k && eb == b)
                .map(|(_, _, [first, end])| if last { *end } else { *first })
        };
        let from = end_of(index(&lp.from), true).unwrap_or(0);
        let Some(to) = end_of(index(&lp.to), false) else {
            continue;
        };
        if to <= from {
            continue;
        }
        let sag_m = report::sag(body, from, to);
        let catenary_sag_m = lp.catenary.as_ref().map(|c| c.sag);
        if let Some(want) = catenary_sag_m
            && (sag_m - want).abs() > SAG_TOLERANCE * want
        {
            violations.push(
                Violation::new(
                    Code::SagMismatch,
                    format!(
                        "link {}: settles with a sag of {sag_m:.3} m, the catenary's is {want:.3} m",
                        lp.id
                    ),
                )
                .with_link(&lp.id),
            );
        }
        links.push(LinkOutcome {
            id: lp.id.clone(),
            from: lp.from.clone(),
            to: lp.to.clone(),
            sag_m,
            catenary_sag_m,
            length_m: body.material(to) - body.material(from),
            tension_from_n: report::tension(body, from, dt),
            tension_to_n: report::tension(body, to.saturating_sub(1), dt),
        });
    }
    let ropes = layings
        .iter()
        .zip(&world.bodies)
        .filter_map(|(laying, body)| {
            let rope = design.ropes.get(laying.rope)?;
            Some(SettledRope {
                id: rope.id.clone(),
                points: body
                    .x
                    .iter()
                    .map(|p: &Vector3<f64>| [p.x, p.y, p.z])
                    .collect(),
            })
        })
        .collect();
    Simulation {
        knots,
        links,
        ropes,
        feasibility: Feasibility::from_violations(violations),
        settled,
        simulated_s,
        frames,
    }
}
