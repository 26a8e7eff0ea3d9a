//! Checks of each tied knot against its bar and its link, once its vehicle is flown: the
//! flown knot stays within its bar's ends, its wrap holds the link (eq. 7), and a knot that
//! does not go around its bar is pressed onto it by its ropes. They read the knot's flown
//! path, so they run with the topology proof (`proof`) and are kept with it for flights a
//! replan reuses.

use nalgebra::{Point3, Vector3};

use crate::check::feasibility::{Code, Violation};
use crate::knot::pdata::PData;
use crate::knot::plane::KnotPlane;
use crate::motion::trajectory::{RopeForce, Trajectory};
use crate::plan::output::{CatenaryPlan, KnotPlan, LinkPlan};
use crate::rope::friction;

use super::planner::Planner;
use super::proof::FlownShape;

/// A one-sided knot lifts off its bar when its ropes pull it away from the bar by more than
/// this fraction of its link's tension at the knot: a margin for rounding, since any pull
/// away lifts the rope. (On 21 rope's-last over-bars at bar poses off the axes, the pull was
/// 1.4-4.0 % of the link's tension away from the bar where the simulated rope hung off it,
/// and 1.9-8.9 % into it where the simulated rope stayed on it.)
const LIFT_MARGIN: f64 = 1e-3;

impl Planner<'_> {
    /// The violations of tied knot `k` (`plan`), whose flown path (standing part, then its arcs
    /// and joins) is read in `shape`: [`Code::KnotPastBarEnd`] when the path comes closer than
    /// the knot's clearance d to an end of its bar, [`Code::KnotSlips`] when its wrap cannot
    /// hold its link.
    ///
    /// The wrap is the rope's contact angle along the path, the wrap of its passages
    /// ([`friction::contact_angle`]). The knot holds (capstan,
    /// eq. 7, with the rope's static friction μ) when the link's tension at the knot and the
    /// pull on the rope beyond it differ by less than the factor `exp(μ θ)`. The pull beyond is
    /// the next link's tension at the knot, or, for a rope's last knot, the smaller spool force
    /// of the knot (α1, α2), which the vehicle keeps on the rope after it.
    ///
    /// A knot whose bar passages are all on one side of the bar ([`one_side`]: the over-bar)
    /// rests on the bar only while its ropes press it there; it is [`Code::KnotLiftsOff`]
    /// when their pull at the knot ([`Self::pull_at`]) points away from the bar on that side,
    /// by more than [`LIFT_MARGIN`] of its link's tension.
    /// `trajectory` is the knot's vehicle's, for the tail a rope's last knot keeps.
    /// Cost: O(1), plus O(pieces of `trajectory`) for a rope's last one-sided knot.
    pub(super) fn knot_checks(
        &self,
        k: usize,
        plan: &KnotPlan,
        shape: &FlownShape,
        links: &[LinkPlan],
        trajectory: Option<&Trajectory>,
    ) -> Vec<Violation> {
        let mut out = Vec::new();
        let (Some(link), Some(plane), Some(vehicle)) = (
            self.places.get(k).copied().flatten().and_then(|p| p.link),
            plan.plane,
            plan.vehicle.as_deref(),
        ) else {
            return out;
        };
        if let Some(bar) = self.bar_index.get(plan.bar.as_str()).copied() {
            let (from, e, length) = (bar.start(), bar.direction(), bar.length());
            // The extent along the bar from its start: the knot's origin's place, plus the
            // path's extent along e_bar, which runs along the bar one way or the other.
            let base = (plane.origin - from).dot(&e);
            let [lo, hi] = shape.along;
            let (lo, hi) = if plane.e_bar.dot(&e) >= 0.0 {
                (base + lo, base + hi)
            } else {
                (base - hi, base - lo)
            };
            let d = plan.clearance_m;
            let past = [(d - lo, "from", lo), (hi - (length - d), "to", hi)];
            if let Some(&(by, end, reach)) = past
                .iter()
                .filter(|(by, _, _)| *by > 1e-9)
                .max_by(|a, b| a.0.total_cmp(&b.0))
            {
                out.push(
                    Violation::new(
                        Code::KnotPastBarEnd,
                        format!(
                            "knot {} reaches {by:.3} m too close to the `{end}` end of bar {}: its arcs run to {reach:.3} m along the {length:.3} m bar and must stay {d:.3} m (its clearance) inside it",
                            plan.id, bar.id
                        ),
                    )
                    .with_knot(&plan.id)
                    .with_vehicle(vehicle),
                );
            }
        }
        let Some(incoming) = links.get(link).and_then(|l| l.catenary.as_ref()) else {
            return out;
        };
        let pull = incoming.tension_to;
        // The link after the knot, if the rope goes on (a rope's links are consecutive).
        let next = links.get(link + 1).filter(|l| l.from == plan.id);
        let beyond = next
            .and_then(|l| l.catenary.as_ref())
            .map_or(plan.alpha[1].min(plan.alpha[2]), |c| c.tension_from);
        let mu = self.design.rope.static_friction;
        let wrap = shape.wrap;
        if !friction::holds(beyond, pull, mu, wrap) {
            let ratio = friction::capstan_ratio(mu, wrap);
            out.push(
                Violation::new(
                    Code::KnotSlips,
                    format!(
                        "knot {} slips: it wraps its bar by {:.0}°, which with static friction {mu} holds a ratio of {ratio:.2}, but the link pulls {pull:.2} N against {beyond:.2} N beyond the knot",
                        plan.id,
                        wrap.to_degrees()
                    ),
                )
                .with_knot(&plan.id)
                .with_vehicle(vehicle),
            );
        }
        if let Some(side) = plan.pdata.as_ref().and_then(one_side)
            && let Some(net) = self.pull_at(k, (incoming, next), (&plane, side), trajectory)
        {
            // The bar pushes the rope only outwards, so the rope stays on the side the P-data
            // puts it on (+e_n over, −e_n under) only while its ropes pull it into the bar.
            let away = net.dot(&(plane.e_n * side));
            if away > LIFT_MARGIN * pull {
                let facing = if (plane.e_n * side).z < 0.0 {
                    ", which faces down"
                } else {
                    ""
                };
                out.push(
                    Violation::new(
                        Code::KnotLiftsOff,
                        format!(
                            "knot {} lies on the {} side of bar {} (the knot plane's {}e_n{facing}), but its ropes pull it {away:.3} N ({:.1} % of its link's tension) away from the bar there, so the rope does not rest on it: reverse the bar (swap its `from` and `to`, which turns e_n = e_bar × e_ad over, and give each knot on it the `at_m` of its place from the new `from`: the bar's length less the old) or tie a knot that goes around the bar",
                            plan.id,
                            if side > 0.0 { "over" } else { "under" },
                            plan.bar,
                            if side > 0.0 { "+" } else { "−" },
                            100.0 * away / pull,
                        ),
                    )
                    .with_knot(&plan.id)
                    .with_vehicle(vehicle),
                );
            }
        }
        out
    }

    /// The net pull of knot `k`'s ropes on it (N), the bar's push aside: its link's tension
    /// back along the link's end tangent (`incoming`, its catenary), and the `next` link's
    /// along its start tangent or, for a rope's last knot, the tail its vehicle keeps: from
    /// where the rope leaves the bar's surface on its `side` (+1 over, −1 under, along the
    /// knot `plane`'s e_n) to where the vehicle's last piece laying the knot ends on
    /// `trajectory`, at that piece's rope force, plus half the tail's weight. `None` without
    /// the next link's catenary (or the tail's piece).
    /// Cost: O(1) with a next link, else O(pieces of `trajectory`).
    fn pull_at(
        &self,
        k: usize,
        (incoming, next): (&CatenaryPlan, Option<&LinkPlan>),
        (plane, side): (&KnotPlane, f64),
        trajectory: Option<&Trajectory>,
    ) -> Option<Vector3<f64>> {
        let tangent = |t: [f64; 3]| Vector3::from(t);
        let back = -tangent(incoming.tangents[1]) * incoming.tension_to;
        if let Some(next) = next {
            let out = next.catenary.as_ref()?;
            return Some(back + tangent(out.tangents[0]) * out.tension_from);
        }
        // The tail leaves the bar's surface on the rope's side, not its axis: the bar's radius
        // over the tail's length turns its direction by a few percent of its tension.
        let reach = self.bar_radius(k) + self.design.rope.diameter_m / 2.0;
        let leaves = plane.origin + plane.e_n * (side * reach);
        let last = trajectory?
            .segments
            .iter()
            .rev()
            .find(|s| s.knot == Some(k) && s.rope_force != RopeForce::None)?;
        let end = Point3::from(last.position_local(last.duration()));
        let tail = end - leaves;
        let length = tail.norm();
        let along = tail.try_normalize(1e-9)?;
        let weight = Vector3::new(0.0, 0.0, -self.design.rope.weight_per_m * length / 2.0);
        Some(back + along * last.rope_force.at(&end.coords) + weight)
    }
}

/// The side of its bar a knot's rope lies on when all its bar passages are on one side: `1.0`
/// for over (+e_n), `-1.0` for under; `None` for a knot that goes around its bar (passages on
/// both sides) or has no bar passage. Cost: O(M).
fn one_side(pdata: &PData) -> Option<f64> {
    let mut sides = pdata
        .columns()
        .iter()
        .filter(|c| c.is_bar())
        .map(|c| c.over());
    let first = sides.next()?;
    sides
        .all(|over| over == first)
        .then_some(if first { 1.0 } else { -1.0 })
}
