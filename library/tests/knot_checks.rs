//! The checks of each tied knot against its bar, its link and its vehicle: a knot must stay its
//! clearance inside its bar's ends, its wrap must hold its link by friction (capstan, eq. 7),
//! a knot that does not go around its bar must be pressed onto it by its ropes, and its cross
//! arcs must be within the vehicle's limits.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use flyknot::Design;
use flyknot::check::feasibility::Code;
use flyknot::design::{Bar, Knot, Link};
use nalgebra::Vector3;

use common::single_knot;

fn codes_of(design: &Design, knot: &str) -> Vec<Code> {
    let plan = flyknot::plan(design).expect("valid design");
    plan.feasibility
        .violations
        .iter()
        .filter(|v| v.knot.as_deref() == Some(knot))
        .map(|v| v.code)
        .collect()
}

fn munter() -> Design {
    single_knot(
        "munter-hitch",
        Vector3::new(0.0, -1.0, 0.0),
        Vector3::new(1.0, 0.0, 0.0),
        6.0,
    )
}

#[test]
fn a_knot_in_the_middle_of_its_bar_is_within_its_ends() {
    assert!(!codes_of(&munter(), "k1").contains(&Code::KnotPastBarEnd));
}

#[test]
fn a_knot_near_its_bar_end_reaches_past_it() {
    let mut design = munter();
    // 0.25 m from the bar's `to` end: the munter hitch's arcs spread wider than that.
    design.knots[1].at_m = 3.75;
    let plan = flyknot::plan(&design).unwrap();
    let past: Vec<_> = plan
        .feasibility
        .violations
        .iter()
        .filter(|v| v.code == Code::KnotPastBarEnd)
        .collect();
    assert_eq!(past.len(), 1, "{:?}", plan.feasibility.violations);
    assert_eq!(past[0].knot.as_deref(), Some("k1"));
    assert!(
        past[0].message.contains("`to` end of bar b1"),
        "{}",
        past[0].message
    );
    // The same at the other end names the `from` end.
    design.knots[1].at_m = 0.25;
    let plan = flyknot::plan(&design).unwrap();
    assert!(
        plan.feasibility
            .violations
            .iter()
            .any(|v| v.code == Code::KnotPastBarEnd && v.message.contains("`from` end of bar b1"))
    );
}

/// A rope anchored at k0, over the bar at k1, on to k2: the first link slack (1.2 times its
/// span), the second of the given slack.
fn two_links(second_slack: f64) -> Design {
    let mut d = single_knot(
        "over-bar",
        Vector3::new(0.0, -1.0, 0.0),
        Vector3::new(1.0, 0.0, 0.0),
        6.0,
    );
    d.ropes[0].links[0].length_m = 6.0 * 1.2;
    let k1 = d.bars[1].point_at(2.0);
    let end = k1 + Vector3::new(6.0, 0.0, 0.0);
    d.bars.push(Bar {
        id: "b2".into(),
        from: (end - Vector3::new(0.0, 2.0, 0.0)).into(),
        to: (end + Vector3::new(0.0, 2.0, 0.0)).into(),
        radius_m: 0.02,
    });
    d.knots.push(Knot::new("k2", "b2", 2.0, "over-bar"));
    d.ropes[0].links.push(Link {
        to: "k2".into(),
        length_m: 6.0 * second_slack,
    });
    d
}

#[test]
fn a_single_wrap_holds_a_link_of_like_tension() {
    assert!(!codes_of(&two_links(1.2), "k1").contains(&Code::KnotSlips));
}

#[test]
fn a_single_wrap_does_not_hold_a_much_tighter_link() {
    // The second link nearly taut pulls many times the first link's tension; one wrap over
    // the bar (θ ≈ π, μ = the rope's static friction) holds only exp(μπ) times.
    let design = two_links(1.0005);
    let plan = flyknot::plan(&design).unwrap();
    let ratio = (design.rope.static_friction * std::f64::consts::PI).exp();
    let (first, second) = (&plan.links[0], &plan.links[1]);
    let pull = first.catenary.as_ref().unwrap().tension_to;
    let beyond = second.catenary.as_ref().unwrap().tension_from;
    assert!(
        beyond > 1.5 * ratio * pull,
        "{beyond} vs {pull}: make the second link tighter"
    );
    let slips: Vec<_> = plan
        .feasibility
        .violations
        .iter()
        .filter(|v| v.code == Code::KnotSlips)
        .collect();
    assert_eq!(slips.len(), 1, "{:?}", plan.feasibility.violations);
    assert_eq!(slips[0].knot.as_deref(), Some("k1"));
    assert!(
        slips[0].message.contains("k1 slips"),
        "{}",
        slips[0].message
    );
}

/// The knots' `knot-lifts-off` verdicts: the knot plane's normal e_n at knot `k`, whether the
/// plan says the knot lifts off, and the verdict's message.
fn lifts_off(design: &Design, k: usize) -> (Vector3<f64>, Option<String>) {
    let plan = flyknot::plan(design).expect("valid design");
    let knot = &plan.knots[k];
    let lifted = plan
        .feasibility
        .violations
        .iter()
        .find(|v| v.code == Code::KnotLiftsOff && v.knot.as_deref() == Some(knot.id.as_str()));
    (
        knot.plane.expect("a plane").e_n,
        lifted.map(|v| v.message.clone()),
    )
}

/// An over-bar lies on the +e_n side of its bar, and e_n = e_bar × e_ad turns over with the
/// bar's direction. As a rope's last knot, the rope arriving along +x: on a bar along +y, +e_n
/// faces down, and the tail's weight pulls the rope off the bar's underside (the rope
/// simulation lets it hang 2-3 cm below the bar there); on the same bar reversed it lies on
/// top, pressed onto it.
#[test]
fn an_over_bar_under_its_bar_lifts_off_and_on_top_it_does_not() {
    for (bar, under) in [(Vector3::y(), true), (-Vector3::y(), false)] {
        let design = single_knot("over-bar", bar, Vector3::new(1.0, 0.0, -0.2), 2.5);
        let (e_n, lifted) = lifts_off(&design, 1);
        assert_eq!(e_n.z < -0.9, under, "{e_n:?}");
        assert_eq!(lifted.is_some(), under, "{lifted:?}");
        if let Some(message) = lifted {
            assert!(
                message.contains("knot k1 lies on the over side of bar b1")
                    && message.contains("faces down")
                    && message.contains("reverse the bar"),
                "{message}"
            );
        }
    }
}

/// Between two links, an over-bar is pressed onto its bar by both links' tensions, which pull
/// it down and outwards: on top of its bar it holds (the slack first link arrives rising, so
/// e_n leans back, but faces up); on the bar reversed, under it, their pull takes it off. A
/// knot that goes around its bar (the half hitch, the same bar reversed) is never judged so:
/// its wrap holds it either way.
#[test]
fn between_two_links_an_over_bar_rests_only_on_top_of_its_bar() {
    let on_top = two_links(1.2);
    let (e_n, lifted) = lifts_off(&on_top, 1);
    assert!(e_n.z > 0.5 && lifted.is_none(), "{e_n:?} {lifted:?}");
    let mut under = on_top.clone();
    let bar = &mut under.bars[1];
    std::mem::swap(&mut bar.from, &mut bar.to);
    let (e_n, lifted) = lifts_off(&under, 1);
    assert!(e_n.z < -0.5 && lifted.is_some(), "{e_n:?} {lifted:?}");
    let mut wrapped = under;
    wrapped.knots[1].kind = "half-hitch".into();
    assert_eq!(lifts_off(&wrapped, 1).1, None);
}

/// A knot's cross arcs are checked against its vehicle's limits in a plan from scratch, as in
/// a replan that flies them again from a kept join: a vehicle that cannot turn as fast as the
/// arcs need gets a body-rate violation naming a cross arc either way.
#[test]
fn cross_arcs_beyond_the_vehicle_are_reported_from_scratch_and_on_replan() {
    let mut design = single_knot(
        "munter-hitch",
        Vector3::new(0.0, 1.0, 0.0),
        Vector3::new(1.0, 0.0, -0.2),
        2.5,
    );
    for v in &mut design.vehicles {
        v.body_rate_max = 0.5;
    }
    let arcs = |p: &flyknot::plan::Plan| {
        p.feasibility
            .violations
            .iter()
            .filter(|v| v.code == Code::VehicleBodyRate && v.message.starts_with("cross arc"))
            .count()
    };
    let fresh = flyknot::plan(&design).expect("plans");
    assert!(arcs(&fresh) > 0, "{:?}", fresh.feasibility.violations);
    let mut cache = flyknot::plan::PlanCache::default();
    let first = flyknot::plan::replan(&design, &mut cache).expect("plans");
    let again = flyknot::plan::replan(&design, &mut cache).expect("plans");
    assert_eq!((arcs(&first), arcs(&again)), (arcs(&fresh), arcs(&fresh)));
}
