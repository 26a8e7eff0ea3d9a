//! Per-vehicle flight plans in the formats labs fly: timed setpoints (CSV), Crazyflie /
//! Crazyswarm piecewise polynomials (`poly`), and the plan's segments (JSON), in the ENU world
//! frame or converted to NED.
//!
//! Everything here is pure: [`files`] returns each file's name and text, and the caller writes
//! them (the command line to a folder, the server into a zip).
//!
//! Frames: ENU is the plan's world frame (x east, y north, z up; yaw about +z from +x,
//! counter-clockwise seen from above). NED has x north = ENU y, y east = ENU x, z down = −ENU z;
//! yaw about +z (down) from +x (north), clockwise seen from above: `yaw_ned = π/2 − yaw_enu`,
//! `yaw_rate_ned = −yaw_rate_enu`.

use std::f64::consts::FRAC_PI_2;
use std::fmt::Write as _;
use std::str::FromStr;

use nalgebra::{DMatrix, DVector, Matrix4, Matrix4x3, Vector3};
use serde::Serialize;

use crate::motion::heading;
use crate::motion::hold::Delay;
use crate::motion::trajectory::{Segment, SegmentKind, Shape};
use crate::plan::{Plan, VehiclePlan};

/// Highest setpoint rate accepted (Hz).
pub const MAX_RATE_HZ: f64 = 10_000.0;
/// Most samples an export may hold, all vehicles together (at 50 Hz: 11 h of flight). A plan
/// flown slowly and exported at a high rate would otherwise ask for 10⁸ rows.
pub const MAX_ROWS: usize = 2_000_000;
/// Default setpoint rate: the command rate of §V-A (Hz).
pub const DEFAULT_RATE_HZ: f64 = 50.0;
/// Header of the setpoint CSV.
pub const CSV_HEADER: &str = "t,x,y,z,vx,vy,vz,ax,ay,az,yaw,yaw_rate,rope_force";
/// Largest position error (m) of a fitted polynomial piece against the planned cross arc: an
/// arc is split into more pieces until its fit is within it (a stated bound of the format;
/// minimum-jerk pieces are written exactly).
pub const POLY_POSITION_TOLERANCE_M: f64 = 0.001;
/// Largest heading error (rad) of a fitted yaw polynomial against the slew-limited heading
/// sampled at the export rate: a piece is split until its fit is within it.
pub const POLY_YAW_TOLERANCE_RAD: f64 = 0.01;
/// Most pieces one trajectory segment is split into for the polynomial fit.
const MAX_SPLIT: usize = 64;
/// Points per piece at which a fit is measured.
const FIT_SAMPLES: usize = 64;
/// Coefficients per axis and piece in the `poly` format (degree 7).
pub const POLY_COEFFICIENTS: usize = 8;

/// Why an export cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExportError {
    /// The rate is not a finite number in (0, [`MAX_RATE_HZ`]].
    #[error("rate must be a finite number of hertz in (0, {MAX_RATE_HZ}], found {0}")]
    Rate(f64),
    /// The plan at this rate has more samples than an export may hold: lower the rate.
    #[error(
        "rate: {rate} Hz gives {rows} setpoints over the plan's vehicles, more than the {limit} an export may hold; use a rate of at most {max_rate:.3} Hz"
    )]
    TooManyRows {
        /// The rate asked for (Hz).
        rate: f64,
        /// Samples it gives, all vehicles together.
        rows: usize,
        /// [`MAX_ROWS`].
        limit: usize,
        /// The highest rate whose export fits (Hz).
        max_rate: f64,
    },
    /// A part of no pieces.
    #[error("max-pieces must be at least 1, found {0}")]
    MaxPieces(usize),
    /// An unknown format name.
    #[error("unknown export format \"{0}\": use csv, poly, json or crazyflie")]
    Format(String),
    /// An unknown frame name.
    #[error("unknown frame \"{0}\": use enu or ned")]
    Frame(String),
}

/// The coordinate frame of an export.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Frame {
    /// The plan's world frame: x east, y north, z up; yaw about +z from +x.
    #[default]
    Enu,
    /// x north (= ENU y), y east (= ENU x), z down (= −ENU z); yaw about +z (down) from north.
    Ned,
}

impl FromStr for Frame {
    type Err = ExportError;

    fn from_str(s: &str) -> Result<Frame, ExportError> {
        match s {
            "enu" => Ok(Frame::Enu),
            "ned" => Ok(Frame::Ned),
            other => Err(ExportError::Frame(other.to_owned())),
        }
    }
}

impl Frame {
    /// A position, velocity or acceleration (ENU) in this frame.
    pub fn vector(self, v: &Vector3<f64>) -> Vector3<f64> {
        match self {
            Frame::Enu => *v,
            Frame::Ned => Vector3::new(v.y, v.x, -v.z),
        }
    }

    /// A heading (rad, ENU) in this frame, wrapped to (−π, π].
    pub fn yaw(self, yaw: f64) -> f64 {
        match self {
            Frame::Enu => heading::wrap(yaw),
            Frame::Ned => heading::wrap(FRAC_PI_2 - yaw),
        }
    }

    /// A heading rate (rad/s, ENU) in this frame.
    pub fn yaw_rate(self, rate: f64) -> f64 {
        match self {
            Frame::Enu => rate,
            Frame::Ned => -rate,
        }
    }

    /// Polynomial coefficients of x, y, z (ENU, ascending powers) in this frame.
    fn axes<const N: usize>(self, [x, y, z]: [[f64; N]; 3]) -> [[f64; N]; 3] {
        match self {
            Frame::Enu => [x, y, z],
            Frame::Ned => [y, x, z.map(|c| -c)],
        }
    }

    /// Yaw polynomial coefficients (ENU, ascending powers, unwrapped) in this frame.
    fn yaw_coefficients(self, c: [f64; POLY_COEFFICIENTS]) -> [f64; POLY_COEFFICIENTS] {
        match self {
            Frame::Enu => c,
            Frame::Ned => {
                let mut out = c.map(|k| -k);
                out[0] += FRAC_PI_2;
                out
            }
        }
    }
}

/// An export file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Format {
    /// `<vehicle>.csv`: setpoints at the export rate ([`CSV_HEADER`]).
    #[default]
    Csv,
    /// `<vehicle>.poly.csv`: Crazyflie / Crazyswarm piecewise polynomials.
    Poly,
    /// `<vehicle>.json`: the plan's segments with kinds, times and coefficients.
    Json,
    /// `<vehicle>/part-<k>.csv` and `<vehicle>/manifest.json`: the polynomial pieces in parts
    /// that each fit a Crazyflie's trajectory memory (see [`Options::max_pieces`]).
    Crazyflie,
}

impl FromStr for Format {
    type Err = ExportError;

    fn from_str(s: &str) -> Result<Format, ExportError> {
        match s {
            "csv" => Ok(Format::Csv),
            "poly" => Ok(Format::Poly),
            "json" => Ok(Format::Json),
            "crazyflie" => Ok(Format::Crazyflie),
            other => Err(ExportError::Format(other.to_owned())),
        }
    }
}

impl Format {
    /// The file name of vehicle `id`'s plan in this format.
    pub fn file_name(self, id: &str) -> String {
        match self {
            Format::Csv => format!("{id}.csv"),
            Format::Poly => format!("{id}.poly.csv"),
            Format::Json => format!("{id}.json"),
            Format::Crazyflie => format!("{id}/manifest.json"),
        }
    }
}

/// What to export: format, setpoint rate (Hz; also the heading samples the yaw polynomials
/// are fitted to) and frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// File format.
    pub format: Format,
    /// Setpoint rate (Hz).
    pub rate: f64,
    /// Coordinate frame.
    pub frame: Frame,
    /// Pieces per part of the `crazyflie` format (at least 1).
    pub max_pieces: usize,
}

/// Pieces a Crazyflie holds in its 4 KB trajectory memory: 31 uncompressed poly4d pieces.
pub const CRAZYFLIE_MAX_PIECES: usize = 31;

impl Default for Options {
    fn default() -> Options {
        Options {
            format: Format::Csv,
            rate: DEFAULT_RATE_HZ,
            frame: Frame::Enu,
            max_pieces: CRAZYFLIE_MAX_PIECES,
        }
    }
}

/// One exported file: its name (no folder) and its text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct File {
    /// File name, e.g. `q1.poly.csv`.
    pub name: String,
    /// Contents.
    pub text: String,
}

/// Every vehicle's files of a plan, in plan order; nothing is returned if any file cannot be
/// made (so a caller never writes a partial set). Errors as [`check`].
pub fn files(plan: &Plan, options: &Options) -> Result<Vec<File>, ExportError> {
    check(plan, options)?;
    let mut out = Vec::new();
    for v in &plan.vehicles {
        out.extend(vehicle_files(plan, v, options)?);
    }
    Ok(out)
}

/// Vehicle `v`'s files of `plan` (those of [`files`], for callers that write them one vehicle
/// at a time): one file, or for the `crazyflie` format its parts and manifest, named
/// `<vehicle>/…`. Call [`check`] first. Cost: O(samples) for `v`.
pub fn vehicle_files(
    plan: &Plan,
    v: &VehiclePlan,
    options: &Options,
) -> Result<Vec<File>, ExportError> {
    let text = match options.format {
        Format::Csv => csv(v, options.rate, options.frame)?,
        Format::Poly => poly_csv(v, options.rate, options.frame)?,
        Format::Json => json(plan, v, options.rate, options.frame)?,
        Format::Crazyflie => return crazyflie(v, options),
    };
    Ok(vec![File {
        name: options.format.file_name(&v.id),
        text,
    }])
}

/// Whether `plan` can be exported with `options`: [`ExportError::Rate`] for a rate outside
/// (0, [`MAX_RATE_HZ`]], [`ExportError::TooManyRows`] when its samples, all vehicles together,
/// would exceed [`MAX_ROWS`]. Cost: O(vehicles).
pub fn check(plan: &Plan, options: &Options) -> Result<(), ExportError> {
    check_rate(options.rate)?;
    if options.max_pieces == 0 {
        return Err(ExportError::MaxPieces(0));
    }
    check_rows(&plan.vehicles.iter().collect::<Vec<_>>(), options.rate)
}

fn check_rate(rate: f64) -> Result<(), ExportError> {
    if rate.is_finite() && rate > 0.0 && rate <= MAX_RATE_HZ {
        Ok(())
    } else {
        Err(ExportError::Rate(rate))
    }
}

/// [`ExportError::TooManyRows`] if `vehicles` sampled at `rate` Hz give more than
/// [`MAX_ROWS`] samples together.
fn check_rows(vehicles: &[&VehiclePlan], rate: f64) -> Result<(), ExportError> {
    let rows = vehicles
        .iter()
        .map(|v| rows(v, rate))
        .fold(0usize, usize::saturating_add);
    if rows <= MAX_ROWS {
        return Ok(());
    }
    let total: f64 = vehicles.iter().map(|v| v.duration.max(0.0)).sum();
    let spare = MAX_ROWS.saturating_sub(2 * vehicles.len()) as f64;
    Err(ExportError::TooManyRows {
        rate,
        rows,
        limit: MAX_ROWS,
        max_rate: if total > 0.0 {
            spare / total
        } else {
            MAX_RATE_HZ
        },
    })
}

/// The samples of vehicle `v` at `rate` Hz: one every `1/rate` s from 0, and its end (an upper
/// bound, exact unless the end falls on a sample). Cost: O(1).
pub fn rows(v: &VehiclePlan, rate: f64) -> usize {
    let n = (v.duration.max(0.0) * rate).floor();
    if n.is_finite() && n < 1e18 {
        n as usize + 2
    } else {
        usize::MAX
    }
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

/// Samples a vehicle's plan at `rate` Hz from 0 to its end (the end included); refuses more
/// than [`MAX_ROWS`] samples.
///
/// The heading points the rope release point (at the back) at the last support point and is
/// slew-rate limited. Cost: O(samples · log segments).
pub fn setpoints(vehicle: &VehiclePlan, rate: f64) -> Result<Vec<Setpoint>, ExportError> {
    check_rate(rate)?;
    check_rows(&[vehicle], rate)?;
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

/// The setpoint CSV of a vehicle in `frame` (header [`CSV_HEADER`], one row per setpoint;
/// times in s, lengths in m, angles in rad, forces in N, nine decimals).
pub fn csv(vehicle: &VehiclePlan, rate: f64, frame: Frame) -> Result<String, ExportError> {
    let points = setpoints(vehicle, rate)?;
    let mut out = String::with_capacity(points.len() * 200);
    out.push_str(CSV_HEADER);
    out.push('\n');
    for p in points {
        let (pos, vel, acc) = (
            frame.vector(&p.pos),
            frame.vector(&p.vel),
            frame.vector(&p.acc),
        );
        // Writing to a String cannot fail.
        let _ = writeln!(
            out,
            "{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9},{:.9}",
            p.t,
            pos.x,
            pos.y,
            pos.z,
            vel.x,
            vel.y,
            vel.z,
            acc.x,
            acc.y,
            acc.z,
            frame.yaw(p.yaw),
            frame.yaw_rate(p.yaw_rate),
            p.rope_force
        );
    }
    Ok(out)
}

/// One piece of the polynomial format (ENU): on local time `s ∈ [0, duration]`,
/// `x(s) = Σ x[k] s^k`, and likewise y, z (m) and the unwrapped yaw (rad).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PolyPiece {
    /// Index of the plan segment the piece belongs to.
    pub segment: usize,
    /// Duration (s).
    pub duration: f64,
    /// x coefficients, ascending powers of local time.
    pub x: [f64; POLY_COEFFICIENTS],
    /// y coefficients, ascending powers of local time.
    pub y: [f64; POLY_COEFFICIENTS],
    /// z coefficients, ascending powers of local time.
    pub z: [f64; POLY_COEFFICIENTS],
    /// Yaw coefficients (unwrapped heading), ascending powers of local time.
    pub yaw: [f64; POLY_COEFFICIENTS],
}

/// How closely a vehicle's pieces follow its plan.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct FitReport {
    /// Largest position error of any piece against the planned trajectory (m), measured at
    /// 65 uniform points per piece and at every heading sample: rounding only for
    /// minimum-jerk pieces.
    pub position_error_m: f64,
    /// Largest heading error against the slew-limited heading (rad), measured likewise.
    pub yaw_error_rad: f64,
}

/// A vehicle's trajectory as degree-7 polynomial pieces (ENU): one per minimum-jerk piece
/// (exact; split only where the heading needs it) and as many per cross arc as its fit within
/// [`POLY_POSITION_TOLERANCE_M`] needs, then consecutive pieces merged wherever one
/// polynomial holds them within the bounds (`merge`). Each arc piece is the degree-7 Hermite interpolant of
/// the arc's position, velocity, acceleration and jerk at both of its ends, so the pieces join
/// continuously up to acceleration like the plan. The yaw polynomials are least-squares fits
/// to the slew-limited heading sampled at `rate` Hz, continuous from piece to piece.
/// Cost: O(segments · pieces · samples).
pub fn poly_pieces(
    vehicle: &VehiclePlan,
    rate: f64,
) -> Result<(Vec<PolyPiece>, FitReport), ExportError> {
    let heading = Heading::of(vehicle, rate)?;
    let (pieces, mut report) = segment_pieces(vehicle, &heading);
    let pieces = merge(pieces, vehicle, &heading, &mut report);
    Ok((pieces, report))
}

/// Each segment's own pieces (see [`poly_pieces`], before merging): what the JSON export
/// lists under each segment.
fn segment_pieces(vehicle: &VehiclePlan, heading: &Heading) -> (Vec<PolyPiece>, FitReport) {
    let mut pieces = Vec::new();
    let mut report = FitReport::default();
    for (index, seg) in vehicle.trajectory.segments.iter().enumerate() {
        if seg.duration() <= 0.0 {
            continue;
        }
        let mut n = 1;
        let (fitted, fit) = loop {
            let (fitted, fit) = split_fit(index, seg, n, heading);
            let within = fit.position_error_m <= POLY_POSITION_TOLERANCE_M
                && fit.yaw_error_rad <= POLY_YAW_TOLERANCE_RAD;
            if within || n >= MAX_SPLIT {
                break (fitted, fit);
            }
            // The fewest equal pieces that fit: one more at a time while few, then doubling.
            n = if n < 8 { n + 1 } else { (2 * n).min(MAX_SPLIT) };
        };
        report.position_error_m = report.position_error_m.max(fit.position_error_m);
        report.yaw_error_rad = report.yaw_error_rad.max(fit.yaw_error_rad);
        pieces.extend(fitted);
    }
    (pieces, report)
}

/// Segment `seg` as `n` pieces of equal duration, with their worst errors.
fn split_fit(
    index: usize,
    seg: &Segment,
    n: usize,
    heading: &Heading,
) -> (Vec<PolyPiece>, FitReport) {
    let h = seg.duration() / n as f64;
    let mut report = FitReport::default();
    let pieces = (0..n)
        .map(|i| {
            let (a, b) = (
                h * i as f64,
                if i + 1 == n {
                    seg.duration()
                } else {
                    h * (i + 1) as f64
                },
            );
            let [x, y, z] = position_coefficients(seg, a, b, n == 1);
            let yaw = yaw_coefficients(heading, seg.t_start + a, seg.t_start + b);
            let piece = PolyPiece {
                segment: index,
                duration: b - a,
                x,
                y,
                z,
                yaw,
            };
            let t0 = seg.t_start + a;
            for t in heading.fit_times(t0, t0 + piece.duration) {
                let s = t - t0;
                let err = (piece.position(s) - seg.state_local(a + s).pos).norm();
                let yaw_err = (eval(&piece.yaw, s) - heading.at(t)).abs();
                report.position_error_m = report.position_error_m.max(err);
                report.yaw_error_rad = report.yaw_error_rad.max(yaw_err);
            }
            piece
        })
        .collect();
    (pieces, report)
}

impl PolyPiece {
    /// Position at local time `s` (s), m.
    pub fn position(&self, s: f64) -> Vector3<f64> {
        Vector3::new(eval(&self.x, s), eval(&self.y, s), eval(&self.z, s))
    }
}

/// `Σ c[k] s^k` by Horner's rule.
fn eval(c: &[f64], s: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &k| acc * s + k)
}

/// The position polynomials of `seg` on local times `[a, b]`, in powers of `s − a`: the
/// minimum-jerk coefficients themselves when `whole`, shifted exactly otherwise; for an arc,
/// the degree-7 Hermite interpolant of its state and jerk at `a` and `b`.
fn position_coefficients(
    seg: &Segment,
    a: f64,
    b: f64,
    whole: bool,
) -> [[f64; POLY_COEFFICIENTS]; 3] {
    match &seg.shape {
        Shape::Polynomial(p) => p.axes().each_ref().map(|axis| {
            let c = axis.monomial_coefficients();
            let mut out = [0.0; POLY_COEFFICIENTS];
            for (o, k) in out.iter_mut().zip(c) {
                *o = k;
            }
            if whole { out } else { taylor_shift(&out, a) }
        }),
        Shape::Arc(arc) => {
            let (s0, s1) = (arc.state(a), arc.state(b));
            hermite(
                b - a,
                [s0.pos, s0.vel, s0.acc, arc.jerk(a)],
                [s1.pos, s1.vel, s1.acc, arc.jerk(b)],
            )
        }
    }
}

/// The degree-7 polynomials on `[0, h]` (s, ascending powers of local time) with position,
/// velocity, acceleration and jerk `start` at 0 and `end` at `h` (SI units): the Hermite
/// interpolant. Cost: one 4×4 solve.
fn hermite(
    h: f64,
    start: [Vector3<f64>; 4],
    end: [Vector3<f64>; 4],
) -> [[f64; POLY_COEFFICIENTS]; 3] {
    let [p0, v0, a0, j0] = start;
    let [p1, v1, a1, j1] = end;
    // In τ = s/h: d_k are the low coefficients of q(τ) = p(hτ).
    let d = [p0, v0 * h, a0 * (h * h / 2.0), j0 * (h.powi(3) / 6.0)];
    let [d0, d1, d2, d3] = d;
    let rhs = Matrix4x3::from_rows(&[
        (p1 - (d0 + d1 + d2 + d3)).transpose(),
        (v1 * h - (d1 + d2 * 2.0 + d3 * 3.0)).transpose(),
        (a1 * (h * h) - (d2 * 2.0 + d3 * 6.0)).transpose(),
        (j1 * h.powi(3) - d3 * 6.0).transpose(),
    ]);
    let m = Matrix4::new(
        1.0, 1.0, 1.0, 1.0, 4.0, 5.0, 6.0, 7.0, 12.0, 20.0, 30.0, 42.0, 24.0, 60.0, 120.0, 210.0,
    );
    let high = m.lu().solve(&rhs).unwrap_or_else(Matrix4x3::zeros);
    let mut out = [[0.0; POLY_COEFFICIENTS]; 3];
    for (axis, coeffs) in out.iter_mut().enumerate() {
        for (k, c) in coeffs.iter_mut().enumerate() {
            let tau = match k {
                0..4 => d.get(k).map_or(0.0, |v| v[axis]),
                _ => high[(k - 4, axis)],
            };
            *c = tau / h.powi(k as i32);
        }
    }
    out
}

/// Position, velocity, acceleration and jerk of the polynomials `c` at local time `s`.
fn derivatives(c: &[[f64; POLY_COEFFICIENTS]; 3], s: f64) -> [Vector3<f64>; 4] {
    let mut out = [Vector3::zeros(); 4];
    for (axis, coeffs) in c.iter().enumerate() {
        for (order, slot) in out.iter_mut().enumerate() {
            // Σ k(k−1)…(k−order+1) c_k s^(k−order), by Horner.
            let value = coeffs
                .iter()
                .enumerate()
                .skip(order)
                .rev()
                .fold(0.0, |acc, (k, &ck)| {
                    let falling: f64 = (0..order).map(|i| (k - i) as f64).product();
                    acc * s + falling * ck
                });
            slot[axis] = value;
        }
    }
    out
}

/// Merges runs of consecutive `pieces` into one where a single degree-7 polynomial (the
/// Hermite interpolant of the run's end states and jerks) holds the plan within
/// [`POLY_POSITION_TOLERANCE_M`] and the heading within [`POLY_YAW_TOLERANCE_RAD`]: the ends
/// keep their states, so the pieces still join continuously up to acceleration. Greedy, from
/// the first piece. Cost: O(pieces · samples).
fn merge(
    pieces: Vec<PolyPiece>,
    vehicle: &VehiclePlan,
    heading: &Heading,
    report: &mut FitReport,
) -> Vec<PolyPiece> {
    let mut out: Vec<PolyPiece> = Vec::with_capacity(pieces.len());
    let mut t0 = 0.0;
    for piece in pieces {
        let merged = out.last().and_then(|last| {
            let h = last.duration + piece.duration;
            let [x, y, z] = hermite(
                h,
                derivatives(&[last.x, last.y, last.z], 0.0),
                derivatives(&[piece.x, piece.y, piece.z], piece.duration),
            );
            let yaw = yaw_coefficients(heading, t0, t0 + h);
            let candidate = PolyPiece {
                segment: last.segment,
                duration: h,
                x,
                y,
                z,
                yaw,
            };
            let mut worst = FitReport::default();
            for t in heading.fit_times(t0, t0 + h) {
                let want = vehicle.trajectory.state(t)?.pos;
                let s = t - t0;
                worst.position_error_m = worst
                    .position_error_m
                    .max((candidate.position(s) - want).norm());
                worst.yaw_error_rad = worst
                    .yaw_error_rad
                    .max((eval(&candidate.yaw, s) - heading.at(t)).abs());
            }
            (worst.position_error_m <= POLY_POSITION_TOLERANCE_M
                && worst.yaw_error_rad <= POLY_YAW_TOLERANCE_RAD)
                .then_some((candidate, worst))
        });
        match merged {
            Some((candidate, worst)) => {
                report.position_error_m = report.position_error_m.max(worst.position_error_m);
                report.yaw_error_rad = report.yaw_error_rad.max(worst.yaw_error_rad);
                if let Some(last) = out.last_mut() {
                    *last = candidate;
                }
            }
            None => {
                t0 += out.last().map_or(0.0, |l| l.duration);
                out.push(piece);
            }
        }
    }
    out
}

/// The coefficients of `p(s + a)` in powers of `s`, given those of `p(s)`.
fn taylor_shift(c: &[f64; POLY_COEFFICIENTS], a: f64) -> [f64; POLY_COEFFICIENTS] {
    let mut out = *c;
    // Repeated synthetic division by (s − a) (Horner's shift).
    for i in 0..POLY_COEFFICIENTS {
        for j in (i..POLY_COEFFICIENTS - 1).rev() {
            let next = out[j + 1];
            out[j] += a * next;
        }
    }
    out
}

/// The slew-limited heading of a vehicle, unwrapped, sampled at the export rate.
struct Heading {
    /// `(t, yaw)`: time (s) and unwrapped heading (rad).
    samples: Vec<(f64, f64)>,
}

impl Heading {
    fn of(vehicle: &VehiclePlan, rate: f64) -> Result<Heading, ExportError> {
        let points = setpoints(vehicle, rate)?;
        let mut samples = Vec::with_capacity(points.len());
        let mut yaw = points.first().map_or(0.0, |p| p.yaw);
        let mut prev: Option<&Setpoint> = None;
        for p in &points {
            if let Some(q) = prev {
                yaw += q.yaw_rate * (p.t - q.t);
            }
            samples.push((p.t, yaw));
            prev = Some(p);
        }
        Ok(Heading { samples })
    }

    /// The sample times in `[t0, t1]` (s).
    fn times_in(&self, t0: f64, t1: f64) -> impl Iterator<Item = f64> + '_ {
        let first = self.samples.partition_point(|s| s.0 < t0);
        self.samples
            .iter()
            .skip(first)
            .map(|s| s.0)
            .take_while(move |&t| t <= t1)
    }

    /// Where a fit on `[t0, t1]` is made and measured: `FIT_SAMPLES + 1` uniform times and
    /// every heading sample in between (s).
    fn fit_times(&self, t0: f64, t1: f64) -> Vec<f64> {
        (0..=FIT_SAMPLES)
            .map(|k| t0 + (t1 - t0) * k as f64 / FIT_SAMPLES as f64)
            .chain(self.times_in(t0, t1))
            .collect()
    }

    /// Heading at `t` (s), linear between samples, held beyond them (rad).
    fn at(&self, t: f64) -> f64 {
        let i = self.samples.partition_point(|s| s.0 <= t);
        match (
            i.checked_sub(1).and_then(|j| self.samples.get(j)),
            self.samples.get(i),
        ) {
            (Some(&(t0, y0)), Some(&(t1, y1))) if t1 > t0 => y0 + (y1 - y0) * (t - t0) / (t1 - t0),
            (Some(&(_, y)), _) | (None, Some(&(_, y))) => y,
            (None, None) => 0.0,
        }
    }
}

/// The degree-7 yaw polynomial on global times `[t0, t1]`, in powers of `t − t0`: equal to the
/// heading at both ends (so pieces join continuously), least squares in between.
fn yaw_coefficients(heading: &Heading, t0: f64, t1: f64) -> [f64; POLY_COEFFICIENTS] {
    const FREE: usize = POLY_COEFFICIENTS - 2;
    let h = t1 - t0;
    let (y0, y1) = (heading.at(t0), heading.at(t1));
    // y(τ) = y0 + (y1 − y0) τ + τ (1 − τ) Σ b_k τ^k, τ = (t − t0)/h.
    let times = heading.fit_times(t0, t1);
    let mut basis = DMatrix::zeros(times.len(), FREE);
    let mut residual = DVector::zeros(times.len());
    for (m, &t) in times.iter().enumerate() {
        let tau = (t - t0) / h;
        residual[m] = heading.at(t) - (y0 + (y1 - y0) * tau);
        for k in 0..FREE {
            basis[(m, k)] = tau * (1.0 - tau) * tau.powi(k as i32);
        }
    }
    let b = basis
        .svd(true, true)
        .solve(&residual, 1e-12)
        .unwrap_or_else(|_| DVector::zeros(FREE));
    let bk = |k: usize| if k < FREE { b[k] } else { 0.0 };
    let mut out = [0.0; POLY_COEFFICIENTS];
    for (m, c) in out.iter_mut().enumerate() {
        let tau = match m {
            0 => y0,
            1 => y1 - y0 + bk(0),
            _ => bk(m - 1) - bk(m - 2),
        };
        *c = tau / h.powi(m as i32);
    }
    out
}

/// Header of the polynomial CSV: `Duration,x^0,…,x^7,y^0,…,y^7,z^0,…,z^7,yaw^0,…,yaw^7`.
pub fn poly_header() -> String {
    let mut h = String::from("Duration");
    for axis in ["x", "y", "z", "yaw"] {
        for k in 0..POLY_COEFFICIENTS {
            let _ = write!(h, ",{axis}^{k}");
        }
    }
    h
}

/// The Crazyflie / Crazyswarm piecewise-polynomial CSV of a vehicle in `frame` (see
/// [`poly_pieces`]; header [`poly_header`]; durations in s, coefficients in m/s^k and rad/s^k,
/// printed so that they read back exactly).
pub fn poly_csv(vehicle: &VehiclePlan, rate: f64, frame: Frame) -> Result<String, ExportError> {
    let (pieces, _) = poly_pieces(vehicle, rate)?;
    Ok(poly_rows(&pieces, frame))
}

/// [`poly_header`] and one row per piece, in `frame`.
fn poly_rows(pieces: &[PolyPiece], frame: Frame) -> String {
    let mut out = poly_header();
    out.push('\n');
    for p in pieces {
        let [x, y, z] = frame.axes([p.x, p.y, p.z]);
        let _ = write!(out, "{:?}", p.duration);
        for c in x
            .iter()
            .chain(&y)
            .chain(&z)
            .chain(&frame.yaw_coefficients(p.yaw))
        {
            let _ = write!(out, ",{c:?}");
        }
        out.push('\n');
    }
    out
}

/// The state a part starts in (export frame): position (m), velocity (m/s), acceleration
/// (m/s²) and yaw (rad), from its first piece at local time 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PartStart {
    /// Position (m).
    pub pos: [f64; 3],
    /// Velocity (m/s).
    pub vel: [f64; 3],
    /// Acceleration (m/s²).
    pub acc: [f64; 3],
    /// Yaw (rad).
    pub yaw: f64,
}

/// One part of the `crazyflie` format, as listed in its manifest.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Part {
    /// File name in the vehicle's folder, `part-<k>.csv`.
    pub file: String,
    /// When the part starts, from take-off (s).
    pub t_start: f64,
    /// Its duration (s): the sum of its pieces'.
    pub duration: f64,
    /// Its pieces (at most the manifest's `max_pieces`).
    pub pieces: usize,
    /// The state it starts in.
    pub start: PartStart,
}

/// The manifest of a vehicle's parts (`<vehicle>/manifest.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Manifest {
    /// Vehicle id.
    pub vehicle: String,
    /// Frame of the parts.
    pub frame: Frame,
    /// Most pieces in a part.
    pub max_pieces: usize,
    /// The parts, back to back from take-off.
    pub parts: Vec<Part>,
}

/// A vehicle's polynomial pieces ([`poly_pieces`]) in parts of at most `options.max_pieces`
/// rows (`<vehicle>/part-<k>.csv`, the `poly` layout) with `<vehicle>/manifest.json`
/// ([`Manifest`]): each part starts where the previous one ends.
fn crazyflie(v: &VehiclePlan, options: &Options) -> Result<Vec<File>, ExportError> {
    if options.max_pieces == 0 {
        return Err(ExportError::MaxPieces(0));
    }
    let (pieces, _) = poly_pieces(v, options.rate)?;
    let frame = options.frame;
    let mut files = Vec::new();
    let mut parts = Vec::new();
    let mut t_start = 0.0;
    for (k, chunk) in pieces.chunks(options.max_pieces).enumerate() {
        let Some(first) = chunk.first() else { continue };
        let [x, y, z] = frame.axes([first.x, first.y, first.z]);
        let yaw = frame.yaw_coefficients(first.yaw);
        let duration: f64 = chunk.iter().map(|p| p.duration).sum();
        let file = format!("part-{k}.csv");
        files.push(File {
            name: format!("{}/{file}", v.id),
            text: poly_rows(chunk, frame),
        });
        parts.push(Part {
            file,
            t_start,
            duration,
            pieces: chunk.len(),
            start: PartStart {
                pos: [x[0], y[0], z[0]],
                vel: [x[1], y[1], z[1]],
                acc: [2.0 * x[2], 2.0 * y[2], 2.0 * z[2]],
                yaw: yaw[0],
            },
        });
        t_start += duration;
    }
    let manifest = Manifest {
        vehicle: v.id.clone(),
        frame,
        max_pieces: options.max_pieces,
        parts,
    };
    files.push(File {
        name: Format::Crazyflie.file_name(&v.id),
        text: serde_json::to_string_pretty(&manifest).unwrap_or_default(),
    });
    Ok(files)
}

/// The plan of one vehicle as JSON, in `frame`:
/// `{format, vehicle, frame, duration, delays, fit, segments[]}` where each segment has `kind`,
/// `t_start`, `t_end` (s), `knot` (id), `support` (m), `coefficients` {x, y, z: six monomial
/// coefficients in ascending powers of local time} for a minimum-jerk piece or `arc` for a
/// cross arc, and `pieces[]` (the polynomial pieces of [`poly_pieces`]: `duration`, `x`, `y`,
/// `z`, `yaw`).
pub fn json(
    plan: &Plan,
    vehicle: &VehiclePlan,
    rate: f64,
    frame: Frame,
) -> Result<String, ExportError> {
    #[derive(Serialize)]
    struct Arc {
        center: [f64; 3],
        radius: f64,
        e_par: [f64; 3],
        e_perp: [f64; 3],
        omega: f64,
        phi_start: f64,
    }
    #[derive(Serialize)]
    struct Coefficients {
        x: [f64; 6],
        y: [f64; 6],
        z: [f64; 6],
    }
    #[derive(Serialize)]
    struct Piece {
        duration: f64,
        x: [f64; POLY_COEFFICIENTS],
        y: [f64; POLY_COEFFICIENTS],
        z: [f64; POLY_COEFFICIENTS],
        yaw: [f64; POLY_COEFFICIENTS],
    }
    #[derive(Serialize)]
    struct Seg<'a> {
        kind: SegmentKind,
        t_start: f64,
        t_end: f64,
        knot: Option<&'a str>,
        support: Option<[f64; 3]>,
        #[serde(skip_serializing_if = "Option::is_none")]
        coefficients: Option<Coefficients>,
        #[serde(skip_serializing_if = "Option::is_none")]
        arc: Option<Arc>,
        pieces: Vec<Piece>,
    }
    #[derive(Serialize)]
    struct Doc<'a> {
        format: &'static str,
        vehicle: &'a str,
        frame: Frame,
        duration: f64,
        delays: &'a [Delay],
        fit: FitReport,
        segments: Vec<Seg<'a>>,
    }
    let (pieces, fit) = segment_pieces(vehicle, &Heading::of(vehicle, rate)?);
    let point = |v: &Vector3<f64>| -> [f64; 3] { frame.vector(v).into() };
    let segments = vehicle
        .trajectory
        .segments
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let (coefficients, arc) = match &s.shape {
                Shape::Polynomial(p) => {
                    let [x, y, z] =
                        frame.axes(p.axes().each_ref().map(|a| a.monomial_coefficients()));
                    (Some(Coefficients { x, y, z }), None)
                }
                Shape::Arc(a) => (
                    None,
                    Some(Arc {
                        center: point(&a.center.coords),
                        radius: a.radius,
                        e_par: point(&a.e_par),
                        e_perp: point(&a.e_perp),
                        omega: a.omega,
                        phi_start: a.phi_start,
                    }),
                ),
            };
            Seg {
                kind: s.kind,
                t_start: s.t_start,
                t_end: s.t_end,
                knot: s
                    .knot
                    .and_then(|k| plan.knots.get(k))
                    .map(|k| k.id.as_str()),
                support: s.support.map(|p| point(&p.coords)),
                coefficients,
                arc,
                pieces: pieces
                    .iter()
                    .filter(|p| p.segment == i)
                    .map(|p| {
                        let [x, y, z] = frame.axes([p.x, p.y, p.z]);
                        Piece {
                            duration: p.duration,
                            x,
                            y,
                            z,
                            yaw: frame.yaw_coefficients(p.yaw),
                        }
                    })
                    .collect(),
            }
        })
        .collect();
    let doc = Doc {
        format: "flyknot-flight/1",
        vehicle: &vehicle.id,
        frame,
        duration: vehicle.duration,
        delays: &vehicle.delays,
        fit,
        segments,
    };
    // Serialising plain numbers and strings cannot fail; NaN would become null.
    Ok(serde_json::to_string_pretty(&doc).unwrap_or_default())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formats_and_frames_parse_by_name_and_reject_others() {
        assert_eq!("poly".parse::<Format>(), Ok(Format::Poly));
        assert_eq!("json".parse::<Format>(), Ok(Format::Json));
        assert_eq!(
            "xml".parse::<Format>(),
            Err(ExportError::Format("xml".into()))
        );
        assert_eq!("ned".parse::<Frame>(), Ok(Frame::Ned));
        assert!("NED".parse::<Frame>().is_err());
        assert_eq!(Format::Poly.file_name("q1"), "q1.poly.csv");
    }

    #[test]
    fn ned_swaps_east_and_north_flips_up_and_turns_yaw_clockwise_from_north() {
        let v = Frame::Ned.vector(&Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(v, Vector3::new(2.0, 1.0, -3.0));
        // Facing east (ENU yaw 0) is NED yaw π/2; facing north (ENU π/2) is NED 0.
        assert!((Frame::Ned.yaw(0.0) - FRAC_PI_2).abs() < 1e-15);
        assert!(Frame::Ned.yaw(FRAC_PI_2).abs() < 1e-15);
        assert_eq!(Frame::Ned.yaw_rate(0.5), -0.5);
        let c = Frame::Ned.yaw_coefficients([0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0]);
        assert_eq!(c, [FRAC_PI_2, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, -2.0]);
    }

    #[test]
    fn a_taylor_shift_re_expands_a_polynomial_about_another_point() {
        let c = [1.0, -2.0, 0.5, 3.0, 0.0, -1.0, 0.25, 0.125];
        let shifted = taylor_shift(&c, 0.7);
        for s in [0.0, 0.3, 1.1] {
            assert!((eval(&shifted, s) - eval(&c, s + 0.7)).abs() < 1e-12);
        }
    }

    #[test]
    fn the_poly_header_lists_eight_coefficients_per_axis() {
        let h = poly_header();
        assert!(h.starts_with("Duration,x^0,x^1,"));
        assert!(h.ends_with(",yaw^6,yaw^7"));
        assert_eq!(h.split(',').count(), 1 + 4 * POLY_COEFFICIENTS);
    }
}
