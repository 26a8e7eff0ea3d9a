//! Checks of each tied knot against its bar and its link, once the vehicles are flown: the
//! flown knot stays within its bar's ends, and its wrap holds the link (eq. 7).

use nalgebra::Point3;

use crate::check::feasibility::{Code, Violation};
use crate::plan::output::{KnotPlan, LinkPlan, VehiclePlan};
use crate::rope::friction;

use super::planner::Planner;
use super::proof::knot_path;

impl Planner<'_> {
    /// Adds a violation for every tied knot whose flown path reaches past its bar's ends
    /// ([`Code::KnotPastBarEnd`]) or whose wrap cannot hold its link ([`Code::KnotSlips`]).
    ///
    /// The wrap is the net angle the knot's rope (standing part, then the flown arcs and
    /// joins) turns around the bar axis. The knot holds (capstan, eq. 7, with the rope's static
    /// friction) when the link's tension at the knot and the pull on the rope beyond it
    /// differ by less than the factor `exp(μ θ)`. The pull beyond is the next link's tension
    /// at the knot, or, for a rope's last knot, the smaller spool force of the knot (α1, α2),
    /// which the vehicle keeps on the rope after it. Cost: O(samples of the knot paths).
    pub(super) fn check_knots(
        &mut self,
        knots: &[KnotPlan],
        links: &[LinkPlan],
        vehicles: &[VehiclePlan],
    ) {
        let mu = self.design.rope.static_friction;
        for (i, k) in knots.iter().enumerate() {
            let Some(link) = self.places.get(i).copied().flatten().and_then(|p| p.link) else {
                continue;
            };
            let (Some(plane), Some(vehicle)) = (k.plane, k.vehicle.as_deref()) else {
                continue;
            };
            let Some(path) = vehicles
                .iter()
                .find(|v| v.id == vehicle)
                .and_then(|v| knot_path(&v.trajectory, k))
            else {
                continue;
            };
            if let Some(bar) = self.bar_index.get(k.bar.as_str()).copied() {
                let (from, length) = (bar.start(), bar.length());
                let e = bar.direction();
                let along = |p: &Point3<f64>| (p - from).dot(&e);
                let (lo, hi) = path
                    .iter()
                    .map(along)
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), s| {
                        (lo.min(s), hi.max(s))
                    });
                let d = k.clearance_m;
                let past = [(d - lo, "from", lo), (hi - (length - d), "to", hi)];
                if let Some(&(by, end, reach)) = past
                    .iter()
                    .filter(|(by, _, _)| *by > 1e-9)
                    .max_by(|a, b| a.0.total_cmp(&b.0))
                {
                    self.violations.push(
                        Violation::new(
                            Code::KnotPastBarEnd,
                            format!(
                                "knot {} reaches {by:.3} m too close to the `{end}` end of bar {}: its arcs run to {reach:.3} m along the {length:.3} m bar and must stay {d:.3} m (its clearance) inside it",
                                k.id, bar.id
                            ),
                        )
                        .with_knot(&k.id)
                        .with_vehicle(vehicle),
                    );
                }
            }
            let Some(pull) = links
                .get(link)
                .and_then(|l| l.catenary.as_ref())
                .map(|c| c.tension_to)
            else {
                continue;
            };
            let beyond = links
                .get(link + 1)
                .filter(|l| l.from == k.id)
                .and_then(|l| l.catenary.as_ref())
                .map_or(k.alpha[1].min(k.alpha[2]), |c| c.tension_from);
            let wrap = friction::winding_angle(&plane.origin, &plane.e_bar, &path)
                .last()
                .map_or(0.0, |w| w.abs());
            if !friction::holds(beyond, pull, mu, wrap) {
                let ratio = friction::capstan_ratio(mu, wrap);
                self.violations.push(
                    Violation::new(
                        Code::KnotSlips,
                        format!(
                            "knot {} slips: it wraps its bar by {:.0}°, which with static friction {mu} holds a ratio of {ratio:.2}, but the link pulls {pull:.2} N against {beyond:.2} N beyond the knot",
                            k.id,
                            wrap.to_degrees()
                        ),
                    )
                    .with_knot(&k.id)
                    .with_vehicle(vehicle),
                );
            }
        }
    }
}
