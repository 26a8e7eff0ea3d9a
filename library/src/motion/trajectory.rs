//! A vehicle's timed trajectory: a sequence of pieces (minimum-jerk primitives and cross arcs)
//! continuous up to acceleration, with what the vehicle does on each.

use nalgebra::{Point3, Vector3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize, Serializer};

use crate::motion::cross::CrossArc;
use crate::motion::primitive::{Primitive, State};

/// What a piece of trajectory is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum SegmentKind {
    /// Flying without laying rope: from home to an anchor, between ropes, back home.
    Transit,
    /// Laying a link: from the previous knot to the first cross arc of the next knot.
    Approach,
    /// A cross arc (semicircle) of a knot.
    Cross,
    /// A minimum-jerk join between two cross arcs of a knot.
    Join,
    /// A hover at a rest point, giving way to another vehicle (see the plan's `delays`).
    Hold,
}

/// The geometry of a piece.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A state-to-state minimum-jerk primitive.
    Polynomial(Primitive),
    /// A constant-speed semicircular cross arc.
    Arc(CrossArc),
}

/// The rope force the spool applies on a piece (N).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RopeForce {
    /// No rope attached.
    None,
    /// A constant force.
    Constant(f64),
    /// α1 while the vehicle is left of the knot (`u < 0` along `e_bar`), α2 on the right.
    Sided {
        /// Knot position (m).
        origin: Point3<f64>,
        /// Bar direction at the knot.
        e_bar: Vector3<f64>,
        /// Force on the left (N).
        left: f64,
        /// Force on the right (N).
        right: f64,
    },
}

impl RopeForce {
    /// The force (N) with the vehicle at `pos`.
    pub fn at(&self, pos: &Vector3<f64>) -> f64 {
        match *self {
            RopeForce::None => 0.0,
            RopeForce::Constant(f) => f,
            RopeForce::Sided {
                origin,
                e_bar,
                left,
                right,
            } => {
                if (pos - origin.coords).dot(&e_bar) < 0.0 {
                    left
                } else {
                    right
                }
            }
        }
    }
}

/// What a piece is for and what the vehicle does on it, apart from its geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Role {
    /// What the piece is for.
    pub kind: SegmentKind,
    /// The last support point the rope runs from (heading reference), if rope is attached.
    pub support: Option<Point3<f64>>,
    /// Rope force commanded on the piece.
    pub rope_force: RopeForce,
    /// Index of the knot the piece ties or approaches, in the plan's `knots`.
    pub knot: Option<usize>,
}

impl Role {
    /// A transit without rope, optionally towards knot `knot`.
    pub fn transit(knot: Option<usize>) -> Role {
        Role {
            kind: SegmentKind::Transit,
            support: None,
            rope_force: RopeForce::None,
            knot,
        }
    }

    /// The same role with another kind.
    pub fn as_kind(self, kind: SegmentKind) -> Role {
        Role { kind, ..self }
    }
}

/// One timed piece of a vehicle's trajectory.
///
/// Serialised as `{kind, t_start, t_end, coefficients | arc, support, rope_force, knot}` where
/// `coefficients` are, per axis x, y, z, the six monomial coefficients in ascending powers of
/// local time `t − t_start`.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// What the piece is for.
    pub kind: SegmentKind,
    /// Start time (s, from the vehicle's take-off).
    pub t_start: f64,
    /// End time (s).
    pub t_end: f64,
    /// Geometry; local time runs from 0 to `t_end − t_start`.
    pub shape: Shape,
    /// The last support point the rope runs from (heading reference), if rope is attached.
    pub support: Option<Point3<f64>>,
    /// Rope force commanded on this piece.
    pub rope_force: RopeForce,
    /// Index of the knot this piece ties or approaches, in the plan's `knots`.
    pub knot: Option<usize>,
}

impl Segment {
    /// Duration (s).
    pub fn duration(&self) -> f64 {
        self.t_end - self.t_start
    }

    /// State at local time `t` (s, clamped to the piece).
    pub fn state_local(&self, t: f64) -> State {
        let t = t.clamp(0.0, self.duration());
        match &self.shape {
            Shape::Polynomial(p) => p.state(t),
            Shape::Arc(a) => a.state(t),
        }
    }

    /// Position at local time `t` (s, clamped to the piece): cheaper than [`Self::state_local`].
    pub fn position_local(&self, t: f64) -> Vector3<f64> {
        let t = t.clamp(0.0, self.duration());
        match &self.shape {
            Shape::Polynomial(p) => p.position(t),
            Shape::Arc(a) => a.position(t),
        }
    }
}

/// A whole trajectory: pieces back to back in time.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Trajectory {
    /// The pieces, in time order, each starting when the previous ends.
    pub segments: Vec<Segment>,
}

impl Trajectory {
    /// Total duration (s).
    pub fn duration(&self) -> f64 {
        self.segments.last().map_or(0.0, |s| s.t_end)
    }

    /// Index of the piece active at time `t` (s): the last one starting at or before `t`.
    /// Cost: O(log n).
    pub fn segment_index(&self, t: f64) -> Option<usize> {
        if self.segments.is_empty() {
            return None;
        }
        let i = self.segments.partition_point(|s| s.t_start <= t);
        Some(i.saturating_sub(1))
    }

    /// State at time `t` (s), clamped to the trajectory; `None` if it is empty.
    pub fn state(&self, t: f64) -> Option<State> {
        let i = self.segment_index(t)?;
        let s = self.segments.get(i)?;
        Some(s.state_local(t - s.t_start))
    }

    /// The state at the end of the trajectory.
    pub fn end_state(&self) -> Option<State> {
        let s = self.segments.last()?;
        Some(s.state_local(s.duration()))
    }

    /// Appends a piece of `duration` seconds starting at the current end time.
    pub fn push(&mut self, duration: f64, shape: Shape, role: Role) {
        let t_start = self.duration();
        self.segments.push(Segment {
            kind: role.kind,
            t_start,
            t_end: t_start + duration,
            shape,
            support: role.support,
            rope_force: role.rope_force,
            knot: role.knot,
        });
    }

    /// Uniform sample times from 0 to the end at `rate` Hz, the end included.
    pub fn sample_times(&self, rate: f64) -> impl Iterator<Item = f64> + '_ {
        let end = self.duration();
        let n = if rate > 0.0 && end.is_finite() {
            (end * rate).floor() as usize
        } else {
            0
        };
        (0..=n)
            .map(move |i| i as f64 / rate)
            .chain((n as f64 / rate < end - 1e-9).then_some(end))
    }
}

impl Serialize for Segment {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Json<'a> {
            kind: SegmentKind,
            t_start: f64,
            t_end: f64,
            #[serde(skip_serializing_if = "Option::is_none")]
            coefficients: Option<[[f64; 6]; 3]>,
            #[serde(skip_serializing_if = "Option::is_none")]
            arc: Option<&'a CrossArc>,
            support: Option<[f64; 3]>,
            rope_force: RopeForce,
            knot: Option<usize>,
        }
        let (coefficients, arc) = match &self.shape {
            Shape::Polynomial(p) => (
                Some(p.axes().each_ref().map(|a| a.monomial_coefficients())),
                None,
            ),
            Shape::Arc(a) => (None, Some(a)),
        };
        Json {
            kind: self.kind,
            t_start: self.t_start,
            t_end: self.t_end,
            coefficients,
            arc,
            support: self.support.map(|p| p.coords.into()),
            rope_force: self.rope_force,
            knot: self.knot,
        }
        .serialize(serializer)
    }
}
