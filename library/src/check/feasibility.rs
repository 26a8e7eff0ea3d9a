//! Feasibility verdicts: every reason a plan cannot be flown or built, with where and when.

use schemars::JsonSchema;
use serde::Serialize;

/// What kind of problem a violation is. Codes are stable strings (`vehicle-thrust-high`, …).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum Code {
    /// The vehicle cannot hover: maximum thrust below its weight.
    VehicleCannotHover,
    /// A piece needs more thrust than the vehicle has.
    VehicleThrustHigh,
    /// A piece needs less thrust than the vehicle's minimum.
    VehicleThrustLow,
    /// A piece needs a faster body rate than the vehicle's limit.
    VehicleBodyRate,
    /// A piece is faster than the vehicle's speed limit.
    VehicleSpeed,
    /// No duration up to the search bound could be proven feasible.
    VehicleUnproven,
    /// The vehicle comes closer to a bar than the clearance allows.
    BarClearance,
    /// The vehicle comes closer to rope already laid than the clearance allows.
    RopeClearance,
    /// The vehicle goes below the ground (z < 0).
    GroundClearance,
    /// Two vehicles come closer than their separation.
    VehicleSeparation,
    /// A link's rope is not longer than the distance between its knots.
    LinkTooShort,
    /// A link's catenary has no solution (e.g. vertically aligned knots).
    LinkCatenary,
    /// A link's rope hangs below the ground (z < 0).
    LinkBelowGround,
    /// A link's rope passes through a bar it is not tied to.
    LinkThroughBar,
    /// Two links' ropes touch away from any knot they share.
    LinkCrossing,
    /// A rope tension exceeds the breaking load.
    RopeBreakingLoad,
    /// A vehicle's ropes need more rope than its spool holds.
    SpoolCapacity,
    /// The knot plane is undefined (approach parallel to the bar).
    KnotPlane,
    /// The visit policies cannot realise the knot.
    KnotUnrealizable,
    /// The flown path does not tie the knot's P-data (a planner bug if it ever appears).
    KnotTopology,
    /// A knot is on no rope and will not be tied.
    KnotUnused,
    /// A knot's cross arcs and joins reach past an end of its bar (minus the clearance): the
    /// rope would slip off the bar.
    KnotPastBarEnd,
    /// A knot's wrap around its bar does not hold its link's tension by friction (eq. 7), or
    /// the simulated knot moves or lets rope through after it is tied.
    KnotSlips,
    /// A knot that does not go around its bar (all its bar passages on one side: the
    /// over-bar) is pulled away from the bar by its ropes on that side: the rope would not
    /// rest on the bar.
    KnotLiftsOff,
    /// The simulated rope, settled, does not have the knot's P-data.
    KnotNotFormed,
    /// A link's simulated sag is off its catenary's by more than 5 %.
    SagMismatch,
}

/// One reason the plan is not feasible.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct Violation {
    /// Kind of problem.
    pub code: Code,
    /// One clear sentence: what, where, by how much.
    pub message: String,
    /// The vehicle concerned, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<String>,
    /// The knot concerned, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub knot: Option<String>,
    /// The link concerned (`"<from>-><to>"`), if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub link: Option<String>,
    /// Time of the problem on the vehicle's timeline (s), if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t: Option<f64>,
}

impl Violation {
    /// A violation with only a code and a message; add context with the `with_*` methods.
    pub fn new(code: Code, message: impl Into<String>) -> Violation {
        Violation {
            code,
            message: message.into(),
            vehicle: None,
            knot: None,
            link: None,
            t: None,
        }
    }

    /// Names the vehicle.
    pub fn with_vehicle(mut self, id: &str) -> Violation {
        self.vehicle = Some(id.to_owned());
        self
    }

    /// Names the knot.
    pub fn with_knot(mut self, id: &str) -> Violation {
        self.knot = Some(id.to_owned());
        self
    }

    /// Names the link.
    pub fn with_link(mut self, id: &str) -> Violation {
        self.link = Some(id.to_owned());
        self
    }

    /// Gives the time (s).
    pub fn at(mut self, t: f64) -> Violation {
        self.t = Some(t);
        self
    }
}

/// The verdict on a plan.
#[derive(Debug, Clone, Default, PartialEq, Serialize, JsonSchema)]
pub struct Feasibility {
    /// True iff there are no violations.
    pub ok: bool,
    /// Every violation found, in plan order.
    pub violations: Vec<Violation>,
}

impl Feasibility {
    /// The verdict on a list of violations.
    pub fn from_violations(violations: Vec<Violation>) -> Feasibility {
        Feasibility {
            ok: violations.is_empty(),
            violations,
        }
    }
}
