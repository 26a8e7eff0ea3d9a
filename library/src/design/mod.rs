//! The design document (`flyknot/1`): bars, knots on bars, ropes of links, and the vehicles
//! that lay them, with validation that names the JSON path of every problem.
//!
//! A design is read in two steps: [`Design::from_json`] parses the text (a syntax or type error
//! is reported with its path) and then validates the whole document, collecting *every* semantic
//! problem (unknown references, non-finite numbers, lengths ≤ 0, duplicate ids, invalid P-data…)
//! as one [`DesignError`] each, so a user can fix them all in one pass.
//!
//! [`edit`] holds the edits an editor makes to a design.

pub mod edit;

use std::fmt;

use nalgebra::{Point3, Vector3};
use rustc_hash::{FxHashMap, FxHashSet};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::knot::library;
use crate::knot::pdata::PData;

/// The only document format this version reads and writes.
pub const FORMAT: &str = "flyknot/1";

/// A tensile structure to build: the rope material, the vehicles, the bars (supports), the knots
/// placed on bars, and the ropes that join knots by links.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Design {
    /// Always `"flyknot/1"`.
    pub format: String,
    /// Human-readable name of the structure.
    pub name: String,
    /// The rope material (one for the whole structure).
    pub rope: RopeMaterial,
    /// The vehicles that lay the ropes.
    pub vehicles: Vec<Vehicle>,
    /// The supports: straight bars (cylinders).
    pub bars: Vec<Bar>,
    /// The knots, each on a bar.
    pub knots: Vec<Knot>,
    /// The ropes: each starts at an anchor knot and runs through its links in order.
    pub ropes: Vec<Rope>,
}

/// Rope material properties.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RopeMaterial {
    /// Weight per metre w (N/m).
    pub weight_per_m: f64,
    /// Rope diameter (m).
    pub diameter_m: f64,
    /// Static friction coefficient μ₁ of rope on bar (eq. 7-8).
    pub static_friction: f64,
    /// Dynamic (Coulomb) friction coefficient μ₂ of rope on bar (eq. 8).
    pub dynamic_friction: f64,
    /// Breaking load (N): a predicted tension above it is a violation.
    pub breaking_load_n: f64,
}

/// A quadcopter with a rope spool.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Vehicle {
    /// Unique vehicle id.
    pub id: String,
    /// Mass including spool and rope (kg).
    pub mass_kg: f64,
    /// Minimum collective thrust (N).
    pub thrust_min_n: f64,
    /// Maximum collective thrust (N).
    pub thrust_max_n: f64,
    /// Maximum body rate (rad/s).
    pub body_rate_max: f64,
    /// Maximum speed (m/s).
    pub speed_max: f64,
    /// Rope on the spool (m).
    pub spool_m: f64,
    /// Take-off and landing position (m, world frame).
    pub home: [f64; 3],
    /// Minimum distance to any other vehicle (m).
    pub separation_m: f64,
    /// Heading slew-rate limit (rad/s); default [`DEFAULT_YAW_RATE_MAX`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub yaw_rate_max: Option<f64>,
}

/// Default heading slew-rate limit (rad/s).
pub const DEFAULT_YAW_RATE_MAX: f64 = 2.0;

impl Vehicle {
    /// The heading slew-rate limit in rad/s.
    pub fn yaw_rate_limit(&self) -> f64 {
        self.yaw_rate_max.unwrap_or(DEFAULT_YAW_RATE_MAX)
    }
}

/// A straight support bar: a cylinder from `from` to `to`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Bar {
    /// Unique bar id.
    pub id: String,
    /// One end of the axis (m).
    pub from: [f64; 3],
    /// The other end of the axis (m); `from → to` is the knot diagram's "right".
    pub to: [f64; 3],
    /// Radius (m).
    pub radius_m: f64,
}

impl Bar {
    /// The axis start as a point.
    pub fn start(&self) -> Point3<f64> {
        Point3::from(self.from)
    }

    /// The axis end as a point.
    pub fn end(&self) -> Point3<f64> {
        Point3::from(self.to)
    }

    /// Axis length (m).
    pub fn length(&self) -> f64 {
        (self.end() - self.start()).norm()
    }

    /// Unit direction `from → to` (zero for a zero-length bar, which validation refuses).
    pub fn direction(&self) -> Vector3<f64> {
        (self.end() - self.start())
            .try_normalize(0.0)
            .unwrap_or_else(Vector3::zeros)
    }

    /// The point at distance `at_m` along the axis from `from`.
    pub fn point_at(&self, at_m: f64) -> Point3<f64> {
        self.start() + self.direction() * at_m
    }
}

/// A knot placed on a bar.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Knot {
    /// Unique knot id.
    pub id: String,
    /// The bar the knot is tied on.
    pub bar: String,
    /// Distance along the bar from its `from` end (m).
    pub at_m: f64,
    /// Knot type: a name from the knot library, or `custom` with `pdata`.
    #[serde(rename = "type")]
    pub kind: String,
    /// P-data (3 rows) of a `custom` knot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pdata: Option<Vec<Vec<i64>>>,
    /// Clearance d from bar and rope (m); default [`library::DEFAULT_CLEARANCE_M`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clearance_m: Option<f64>,
    /// Approach direction (unit vector); default: from the previous knot of its rope.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub approach: Option<[f64; 3]>,
    /// Speed along the cross arcs (m/s); default [`library::DEFAULT_ARC_SPEED`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arc_speed: Option<f64>,
    /// Learned parameters [α0 lateral shift of N (m), α1 rope force left (N), α2 rope force
    /// right (N)].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha: Option<[f64; 3]>,
    /// The learning history of this knot (§IV-A), oldest first: one record per measured trial,
    /// so that learning survives restarts. Written by [`crate::rope::learning::apply`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub learning: Option<Vec<LearningRecord>>,
}

/// One iteration of the knot's learning (eq. 4): the final-state error measured after a trial
/// flown with `alpha_before`, and the parameters `alpha_after` it led to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LearningRecord {
    /// Measured rope-length error Δl = l − l_design of the link before the knot (m).
    pub length_error_m: f64,
    /// Measured lateral error Δy of the knot along its bar, towards `to` positive (m).
    pub lateral_error_m: f64,
    /// The step size σ of the update (dimensionless).
    pub step: f64,
    /// Parameters [α0 (m), α1 (N), α2 (N)] the trial was flown with.
    pub alpha_before: [f64; 3],
    /// Parameters [α0 (m), α1 (N), α2 (N)] after the update.
    pub alpha_after: [f64; 3],
}

impl Knot {
    /// A knot of type `kind` on `bar` at `at_m` metres from its `from` end, every optional
    /// parameter at its default (no P-data, approach from the previous knot, nothing learned).
    pub fn new(
        id: impl Into<String>,
        bar: impl Into<String>,
        at_m: f64,
        kind: impl Into<String>,
    ) -> Knot {
        Knot {
            id: id.into(),
            bar: bar.into(),
            at_m,
            kind: kind.into(),
            pdata: None,
            clearance_m: None,
            approach: None,
            arc_speed: None,
            alpha: None,
            learning: None,
        }
    }
}

/// A rope: laid by one vehicle from its `start` knot through each link in order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Rope {
    /// Unique rope id.
    pub id: String,
    /// The vehicle that lays it.
    pub vehicle: String,
    /// The anchor knot the rope starts from.
    pub start: String,
    /// The links, in laying order.
    pub links: Vec<Link>,
}

/// A link: rope of a given length from the previous knot of the rope to knot `to`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Link {
    /// The knot this link ends at.
    pub to: String,
    /// Rope length between the two knots (m).
    pub length_m: f64,
}

/// One problem in a design: the JSON path of the offending value and the reason.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, thiserror::Error)]
#[error("{path}: {reason}")]
pub struct DesignError {
    /// JSON path, e.g. `knots[3].bar` (empty for the whole document).
    pub path: String,
    /// What is wrong and, where it helps, what would be right.
    pub reason: String,
}

/// Every problem found in a design, one per line when displayed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, thiserror::Error)]
pub struct DesignErrors(pub Vec<DesignError>);

impl fmt::Display for DesignErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

impl Design {
    /// Parses and validates a design document.
    ///
    /// Returns every problem found: a syntax or type error (with its JSON path) stops parsing;
    /// otherwise every semantic problem of [`Design::validate`] is listed.
    pub fn from_json(text: &str) -> Result<Design, DesignErrors> {
        // serde reads a struct from a JSON array too (fields by position): a design is an
        // object with named fields only.
        if !text.trim_start().starts_with('{') {
            return Err(DesignErrors(vec![DesignError {
                path: String::new(),
                reason: "a design is a JSON object (`{\"format\": \"flyknot/1\", …}`)".into(),
            }]));
        }
        let mut de = serde_json::Deserializer::from_str(text);
        let design: Design = serde_path_to_error::deserialize(&mut de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            DesignErrors(vec![DesignError {
                path: if path == "." { String::new() } else { path },
                reason: json_reason(text, &inner),
            }])
        })?;
        de.end().map_err(|e| {
            DesignErrors(vec![DesignError {
                path: String::new(),
                reason: json_reason(text, &e),
            }])
        })?;
        design.validate()?;
        Ok(design)
    }

    /// Serialises the design as pretty JSON (stable field order, readable and diffable).
    pub fn to_json_pretty(&self) -> String {
        // Serialising plain data structs with string keys cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// The JSON Schema of the document, generated from the types.
    pub fn json_schema() -> serde_json::Value {
        serde_json::to_value(schemars::schema_for!(Design)).unwrap_or_default()
    }

    /// Checks every semantic rule and returns all problems, each with its JSON path.
    ///
    /// Rules: the format tag; finite numbers; positive lengths, masses, radii and speeds;
    /// unique, well-formed ids; references to existing bars, knots and vehicles; knots within
    /// their bar; known knot types and valid P-data for `custom`; ropes starting at an anchor;
    /// each knot tied at most once. Cost: linear in the size of the design.
    pub fn validate(&self) -> Result<(), DesignErrors> {
        let mut v = Validator::default();
        if self.format != FORMAT {
            v.err(
                &"format",
                format!("must be \"{FORMAT}\", found \"{}\"", self.format),
            );
        }
        self.validate_rope(&mut v);
        self.validate_vehicles(&mut v);
        self.validate_bars(&mut v);
        self.validate_knots(&mut v);
        self.validate_ropes(&mut v);
        if v.errors.is_empty() {
            Ok(())
        } else {
            Err(DesignErrors(v.errors))
        }
    }

    fn validate_rope(&self, v: &mut Validator) {
        let r = &self.rope;
        v.positive(&"rope.weight_per_m", r.weight_per_m);
        v.positive(&"rope.diameter_m", r.diameter_m);
        v.non_negative(&"rope.static_friction", r.static_friction);
        v.non_negative(&"rope.dynamic_friction", r.dynamic_friction);
        v.positive(&"rope.breaking_load_n", r.breaking_load_n);
    }

    fn validate_vehicles(&self, v: &mut Validator) {
        let mut seen = FxHashSet::default();
        for (i, q) in self.vehicles.iter().enumerate() {
            let p = At("vehicles", i);
            v.id(&format_args!("{p}.id"), &q.id, &mut seen, "vehicle");
            v.positive(&format_args!("{p}.mass_kg"), q.mass_kg);
            v.non_negative(&format_args!("{p}.thrust_min_n"), q.thrust_min_n);
            if v.positive(&format_args!("{p}.thrust_max_n"), q.thrust_max_n)
                && q.thrust_min_n.is_finite()
                && q.thrust_max_n <= q.thrust_min_n
            {
                v.err(
                    &format_args!("{p}.thrust_max_n"),
                    format!(
                        "must exceed thrust_min_n ({} N), found {} N",
                        q.thrust_min_n, q.thrust_max_n
                    ),
                );
            }
            v.positive(&format_args!("{p}.body_rate_max"), q.body_rate_max);
            v.positive(&format_args!("{p}.speed_max"), q.speed_max);
            v.non_negative(&format_args!("{p}.spool_m"), q.spool_m);
            v.point(&format_args!("{p}.home"), &q.home);
            v.non_negative(&format_args!("{p}.separation_m"), q.separation_m);
            if let Some(y) = q.yaw_rate_max {
                v.positive(&format_args!("{p}.yaw_rate_max"), y);
            }
        }
    }

    fn validate_bars(&self, v: &mut Validator) {
        let mut seen = FxHashSet::default();
        for (i, b) in self.bars.iter().enumerate() {
            let p = At("bars", i);
            v.id(&format_args!("{p}.id"), &b.id, &mut seen, "bar");
            let ends_ok = v.point(&format_args!("{p}.from"), &b.from)
                & v.point(&format_args!("{p}.to"), &b.to);
            if ends_ok && b.length() <= MIN_BAR_LENGTH_M {
                v.err(
                    &format_args!("{p}.to"),
                    format!("bar has zero length: `to` must differ from `from` by more than {MIN_BAR_LENGTH_M} m"),
                );
            }
            v.positive(&format_args!("{p}.radius_m"), b.radius_m);
        }
    }

    fn validate_knots(&self, v: &mut Validator) {
        let bars: FxHashMap<&str, &Bar> = self.bars.iter().map(|b| (b.id.as_str(), b)).collect();
        let mut seen = FxHashSet::default();
        for (i, k) in self.knots.iter().enumerate() {
            let p = At("knots", i);
            v.id(&format_args!("{p}.id"), &k.id, &mut seen, "knot");
            let at_ok = v.non_negative(&format_args!("{p}.at_m"), k.at_m);
            match bars.get(k.bar.as_str()) {
                None => v.err(
                    &format_args!("{p}.bar"),
                    format!("unknown bar \"{}\"", k.bar),
                ),
                Some(b) => {
                    let len = b.length();
                    if at_ok && len.is_finite() && k.at_m > len {
                        v.err(
                            &format_args!("{p}.at_m"),
                            format!(
                                "{} m is beyond the end of bar \"{}\" ({len:.3} m long)",
                                k.at_m, b.id
                            ),
                        );
                    }
                }
            }
            self.validate_knot_type(v, p, k);
            if let Some(d) = k.clearance_m {
                v.positive(&format_args!("{p}.clearance_m"), d);
            }
            if let Some(s) = k.arc_speed {
                v.positive(&format_args!("{p}.arc_speed"), s);
            }
            if let Some(a) = &k.approach {
                let path = format!("{p}.approach");
                if v.point(&path, a) {
                    let e = Vector3::from(*a);
                    if e.norm() < 1e-9 {
                        v.err(&path, "must be a non-zero direction".into());
                    } else if let Some(b) = bars.get(k.bar.as_str()) {
                        let along = e.normalize().dot(&b.direction()).abs();
                        if along > 1.0 - 1e-6 {
                            v.err(
                                &path,
                                format!(
                                    "is parallel to bar \"{}\": the knot plane would be undefined",
                                    b.id
                                ),
                            );
                        }
                    }
                }
            }
            if let Some(a) = &k.alpha {
                v.alpha(&format_args!("{p}.alpha"), a);
            }
            for (j, r) in k.learning.iter().flatten().enumerate() {
                let rp = format!("{p}.learning[{j}]");
                v.finite(&format_args!("{rp}.length_error_m"), r.length_error_m);
                v.finite(&format_args!("{rp}.lateral_error_m"), r.lateral_error_m);
                v.positive(&format_args!("{rp}.step"), r.step);
                v.alpha(&format_args!("{rp}.alpha_before"), &r.alpha_before);
                v.alpha(&format_args!("{rp}.alpha_after"), &r.alpha_after);
            }
        }
    }

    fn validate_knot_type(&self, v: &mut Validator, p: At, k: &Knot) {
        if k.kind == library::CUSTOM {
            match &k.pdata {
                None => v.err(
                    &format_args!("{p}.pdata"),
                    "a custom knot needs a pdata matrix (3 rows)".into(),
                ),
                Some(rows) => {
                    if let Err(errs) = PData::from_rows(rows) {
                        for e in errs.0 {
                            v.err(&format_args!("{p}.pdata"), e.to_string());
                        }
                    }
                }
            }
        } else if library::find(&k.kind).is_none() {
            v.err(
                &format_args!("{p}.type"),
                format!(
                    "unknown knot type \"{}\"; known: {}, or \"custom\" with pdata",
                    k.kind,
                    library::names().collect::<Vec<_>>().join(", ")
                ),
            );
        } else if k.pdata.is_some() {
            v.err(
                &format_args!("{p}.pdata"),
                format!("only a custom knot takes pdata; \"{}\" has its own", k.kind),
            );
        }
    }

    fn validate_ropes(&self, v: &mut Validator) {
        let knots: FxHashMap<&str, &Knot> = self.knots.iter().map(|k| (k.id.as_str(), k)).collect();
        let vehicles: FxHashSet<&str> = self.vehicles.iter().map(|q| q.id.as_str()).collect();
        let mut seen = FxHashSet::default();
        // Where each knot is tied first.
        let mut tied: FxHashMap<&str, Tie> = FxHashMap::default();
        for (i, r) in self.ropes.iter().enumerate() {
            let p = At("ropes", i);
            v.id(&format_args!("{p}.id"), &r.id, &mut seen, "rope");
            if !vehicles.contains(r.vehicle.as_str()) {
                v.err(
                    &format_args!("{p}.vehicle"),
                    format!("unknown vehicle \"{}\"", r.vehicle),
                );
            }
            let mut use_knot = |v: &mut Validator, at: Tie, id: &str| {
                if let Some(first) = tied.get(id) {
                    v.err(
                        &at,
                        format!("knot \"{id}\" is already used at {first}; a knot is tied once"),
                    );
                } else if let Some((key, _)) = knots.get_key_value(id) {
                    tied.insert(key, at);
                }
            };
            match knots.get(r.start.as_str()) {
                None => v.err(
                    &format_args!("{p}.start"),
                    format!("unknown knot \"{}\"", r.start),
                ),
                Some(k) if k.kind != library::ANCHOR => v.err(
                    &format_args!("{p}.start"),
                    format!(
                        "a rope starts at an anchor knot; \"{}\" is a {}",
                        k.id, k.kind
                    ),
                ),
                Some(_) => use_knot(v, Tie::Start(i), &r.start),
            }
            if r.links.is_empty() {
                v.err(
                    &format_args!("{p}.links"),
                    "a rope needs at least one link".into(),
                );
            }
            for (j, l) in r.links.iter().enumerate() {
                let lp = LinkAt(i, j);
                v.positive(&format_args!("{lp}.length_m"), l.length_m);
                match knots.get(l.to.as_str()) {
                    None => v.err(
                        &format_args!("{lp}.to"),
                        format!("unknown knot \"{}\"", l.to),
                    ),
                    Some(k) if k.kind == library::ANCHOR => v.err(
                        &format_args!("{lp}.to"),
                        format!(
                            "\"{}\" is an anchor: anchors start ropes, links end at tied knots",
                            k.id
                        ),
                    ),
                    Some(_) => use_knot(v, Tie::To(i, j), &l.to),
                }
            }
        }
    }
}

/// An entry of one of a design's lists, `list[index]`: a field's path is formatted from it
/// only when a problem names it.
#[derive(Debug, Clone, Copy)]
struct At(&'static str, usize);

impl fmt::Display for At {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}[{}]", self.0, self.1)
    }
}

/// Link `j` of rope `i`: `ropes[i].links[j]`.
#[derive(Debug, Clone, Copy)]
struct LinkAt(usize, usize);

impl fmt::Display for LinkAt {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ropes[{}].links[{}]", self.0, self.1)
    }
}

/// Where a rope ties a knot: its start, or the end of one of its links.
#[derive(Debug, Clone, Copy)]
enum Tie {
    /// `ropes[i].start`.
    Start(usize),
    /// `ropes[i].links[j].to`.
    To(usize, usize),
}

impl fmt::Display for Tie {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Tie::Start(i) => write!(f, "ropes[{i}].start"),
            Tie::To(i, j) => write!(f, "{}.to", LinkAt(i, j)),
        }
    }
}

/// Largest coordinate or length a design may use (m): a structure a few kilometres across at
/// most, so that sampled trajectories stay bounded.
pub const MAX_EXTENT_M: f64 = 1e4;

/// Smallest value a positive quantity may take (SI units): below it trajectories degenerate.
pub const MIN_POSITIVE: f64 = 1e-3;

/// Bars shorter than this are refused as zero-length (m).
pub const MIN_BAR_LENGTH_M: f64 = 1e-6;

/// Reason text of a serde_json error reading `text`; a `NaN` or `Infinity` where a number
/// belongs (which JSON cannot express) is named as such.
fn json_reason(text: &str, e: &serde_json::Error) -> String {
    let at = text
        .lines()
        .nth(e.line().saturating_sub(1))
        .and_then(|l| l.get(e.column().saturating_sub(1)..))
        .unwrap_or("");
    let token = at.trim_start_matches('-');
    if ["NaN", "Infinity", "inf"]
        .iter()
        .any(|t| token.starts_with(t))
    {
        return format!(
            "must be a finite number: JSON has no NaN or Infinity (line {}, column {})",
            e.line(),
            e.column()
        );
    }
    let what = match e.classify() {
        serde_json::error::Category::Syntax | serde_json::error::Category::Eof => "malformed JSON",
        serde_json::error::Category::Data => "invalid value",
        serde_json::error::Category::Io => "unreadable input",
    };
    format!("{what}: {e}")
}

/// Collects problems while walking the document.
#[derive(Default)]
struct Validator {
    errors: Vec<DesignError>,
}

impl Validator {
    /// Records a problem at `path` (formatted only here, so that valid fields cost no
    /// formatting).
    fn err(&mut self, path: &dyn fmt::Display, reason: String) {
        self.errors.push(DesignError {
            path: path.to_string(),
            reason,
        });
    }

    /// Records a problem unless `x` is finite; returns whether it is.
    fn finite(&mut self, path: &dyn fmt::Display, x: f64) -> bool {
        if x.is_finite() {
            true
        } else {
            self.err(path, format!("must be a finite number, found {x}"));
            false
        }
    }

    fn positive(&mut self, path: &dyn fmt::Display, x: f64) -> bool {
        if !self.finite(path, x) {
            return false;
        }
        if x <= 0.0 {
            self.err(path, format!("must be positive, found {x}"));
            false
        } else if !(MIN_POSITIVE..=MAX_EXTENT_M).contains(&x) {
            self.err(
                path,
                format!(
                    "{x} is outside the range a design may use, [{MIN_POSITIVE}, {MAX_EXTENT_M}]"
                ),
            );
            false
        } else {
            true
        }
    }

    fn non_negative(&mut self, path: &dyn fmt::Display, x: f64) -> bool {
        if !self.finite(path, x) {
            return false;
        }
        if x < 0.0 {
            self.err(path, format!("must not be negative, found {x}"));
            false
        } else if x > MAX_EXTENT_M {
            self.err(
                path,
                format!("{x} is beyond the largest value a design may use, {MAX_EXTENT_M}"),
            );
            false
        } else {
            true
        }
    }

    /// Trajectory parameters: α0 finite, the rope forces α1 and α2 positive.
    fn alpha(&mut self, path: &dyn fmt::Display, a: &[f64; 3]) {
        self.finite(&format_args!("{path}[0]"), a[0]);
        self.positive(&format_args!("{path}[1]"), a[1]);
        self.positive(&format_args!("{path}[2]"), a[2]);
    }

    /// Records a problem unless `x` is finite and within ±[`MAX_EXTENT_M`].
    fn coordinate(&mut self, path: &dyn fmt::Display, x: f64) -> bool {
        if !self.finite(path, x) {
            return false;
        }
        if x.abs() <= MAX_EXTENT_M {
            true
        } else {
            self.err(
                path,
                format!("{x} m is farther than {MAX_EXTENT_M} m from the origin"),
            );
            false
        }
    }

    fn point(&mut self, path: &dyn fmt::Display, p: &[f64; 3]) -> bool {
        let mut ok = true;
        for (i, x) in p.iter().enumerate() {
            ok &= self.coordinate(&format_args!("{path}[{i}]"), *x);
        }
        ok
    }

    fn id<'a>(
        &mut self,
        path: &dyn fmt::Display,
        id: &'a str,
        seen: &mut FxHashSet<&'a str>,
        what: &str,
    ) {
        let well_formed = !id.is_empty()
            && id.len() <= 64
            && id
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
        if !well_formed {
            self.err(
                path,
                format!(
                    "{what} id \"{id}\" must be 1-64 characters of letters, digits, '-' or '_'"
                ),
            );
        } else if !seen.insert(id) {
            self.err(path, format!("duplicate {what} id \"{id}\""));
        }
    }
}

/// A problem that makes a design invalid: its JSON path and the reason.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Problem {
    /// JSON path (`knots[3].bar`), empty for the whole document.
    pub path: String,
    /// What is wrong.
    pub reason: String,
}

impl Problem {
    /// The problems of a rejected design.
    pub fn list(errors: &DesignErrors) -> Vec<Problem> {
        errors
            .0
            .iter()
            .map(|e| Problem {
                path: e.path.clone(),
                reason: e.reason.clone(),
            })
            .collect()
    }
}
