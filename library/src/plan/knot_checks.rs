//! Checks of each tied knot against its bar and its link, once its vehicle is flown: the
//! flown knot stays within its bar's ends, and its wrap holds the link (eq. 7). They read the
//! knot's flown path, so they run with the topology proof (`proof`) and are kept with it for
//! flights a replan reuses.

use crate::check::feasibility::{Code, Violation};
use crate::plan::output::{KnotPlan, LinkPlan};
use crate::rope::friction;

use super::planner::Planner;
use super::proof::FlownShape;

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
    /// of the knot (α1, α2), which the vehicle keeps on the rope after it. Cost: O(1).
    pub(super) fn knot_checks(
        &self,
        k: usize,
        plan: &KnotPlan,
        shape: &FlownShape,
        links: &[LinkPlan],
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
        let Some(pull) = links
            .get(link)
            .and_then(|l| l.catenary.as_ref())
            .map(|c| c.tension_to)
        else {
            return out;
        };
        let beyond = links
            .get(link + 1)
            .filter(|l| l.from == plan.id)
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
        out
    }
}
