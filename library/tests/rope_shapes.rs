//! The links' predicted ropes in the world: above the ground, outside the bars they are not
//! tied to, apart from each other; and a link between vertically aligned knots hangs as the
//! catenary's limit, folded below the lower knot.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use flyknot::Design;
use flyknot::check::feasibility::{Code, Violation};
use flyknot::design::{Bar, Knot, Link, Rope};
use nalgebra::Vector3;

use common::single_knot;

/// A level link 6 m along x at 3 m height, `ratio` times its chord long.
fn level(ratio: f64) -> Design {
    let mut d = single_knot(
        "clove-hitch",
        Vector3::new(0.0, 1.0, 0.0),
        Vector3::new(1.0, 0.0, 0.0),
        6.0,
    );
    d.ropes[0].links[0].length_m = 6.0 * ratio;
    d
}

fn violations(design: &Design, code: Code) -> Vec<Violation> {
    let plan = flyknot::plan(design).expect("valid design");
    plan.feasibility
        .violations
        .into_iter()
        .filter(|v| v.code == code)
        .collect()
}

/// The sag of a level catenary of length `l` over `dx`, from `2a sinh(dx/2a) = l` solved by
/// bisection on a (independent of the library's solver).
fn level_sag(dx: f64, l: f64) -> f64 {
    let (mut lo, mut hi) = (1e-3, 1e6);
    for _ in 0..200 {
        let a = 0.5 * (lo + hi);
        if 2.0 * a * (dx / (2.0 * a)).sinh() > l {
            lo = a;
        } else {
            hi = a;
        }
    }
    let a = 0.5 * (lo + hi);
    a * (dx / (2.0 * a)).cosh() - a
}

#[test]
fn a_link_that_sags_below_the_ground_is_named_with_its_lowest_point() {
    assert!(violations(&level(1.005), Code::LinkBelowGround).is_empty());
    // Twice its chord: the rope sags about 4.5 m from 3 m up.
    let design = level(2.0);
    let found = violations(&design, Code::LinkBelowGround);
    assert_eq!(found.len(), 1, "{found:?}");
    assert_eq!(found[0].link.as_deref(), Some("k0->k1"));
    let depth = level_sag(6.0, 12.0) - 3.0;
    assert!(depth > 1.0);
    let want = format!(
        "sags {depth:.3} m below the ground, to (3.000, 0.000, {:.3}) m",
        -depth
    );
    assert!(
        found[0].message.contains(&want),
        "{} vs {want}",
        found[0].message
    );
}

#[test]
fn a_link_through_a_bar_it_is_not_tied_to_is_named_with_the_bar() {
    let mut design = level(1.2);
    let low = 3.0 - level_sag(6.0, 7.2);
    // A bar across the span, at the rope's lowest point.
    let crossing = |z: f64| Bar {
        id: "b2".into(),
        from: [3.0, -1.0, z],
        to: [3.0, 1.0, z],
        radius_m: 0.02,
    };
    design.bars.push(crossing(low + 0.01));
    let found = violations(&design, Code::LinkThroughBar);
    assert_eq!(found.len(), 1, "{found:?}");
    assert_eq!(found[0].link.as_deref(), Some("k0->k1"));
    assert!(found[0].message.contains("bar b2"), "{}", found[0].message);
    // 0.01 m off the axis, inside a 0.02 m bar with a 0.002 m rope radius: 0.012 m deep.
    assert!(
        found[0].message.contains("0.012 m inside"),
        "{}",
        found[0].message
    );
    // Clear of the rope by 5 cm, it is no obstacle.
    design.bars[2] = crossing(low + 0.075);
    assert!(violations(&design, Code::LinkThroughBar).is_empty());
}

#[test]
fn links_that_cross_away_from_a_knot_are_named_and_links_meeting_at_a_knot_are_not() {
    // A second rope, its link across the first one's at mid-span, equally slack: both ropes'
    // lowest points are the same point.
    let mut design = level(1.1);
    design.bars.push(Bar {
        id: "b2".into(),
        from: [2.0, -3.0, 3.0],
        to: [4.0, -3.0, 3.0],
        radius_m: 0.02,
    });
    design.bars.push(Bar {
        id: "b3".into(),
        from: [1.0, 3.0, 3.0],
        to: [5.0, 3.0, 3.0],
        radius_m: 0.02,
    });
    design.knots.push(Knot::new("k2", "b2", 1.0, "anchor"));
    design.knots.push(Knot::new("k3", "b3", 2.0, "clove-hitch"));
    design.ropes.push(Rope {
        id: "r2".into(),
        vehicle: "q1".into(),
        start: "k2".into(),
        links: vec![Link {
            to: "k3".into(),
            length_m: 6.6,
        }],
    });
    let found = violations(&design, Code::LinkCrossing);
    assert_eq!(found.len(), 1, "{found:?}");
    let low = 3.0 - level_sag(6.0, 6.6);
    let at = format!("(3.000, 0.000, {low:.3})");
    assert!(
        found[0].message.contains("k0->k1 and k2->k3"),
        "{}",
        found[0].message
    );
    assert!(
        found[0].message.contains(&at),
        "{} vs {at}",
        found[0].message
    );
    // The second rope 1 m higher passes above the first: no crossing.
    for b in &mut design.bars[2..] {
        b.from[2] += 1.0;
        b.to[2] += 1.0;
    }
    assert!(violations(&design, Code::LinkCrossing).is_empty());
    // Consecutive links of one rope meet at their knot, by design.
    let mut chain = level(1.1);
    chain.bars.push(Bar {
        id: "b2".into(),
        from: [12.0, -1.0, 3.0],
        to: [12.0, 1.0, 3.0],
        radius_m: 0.02,
    });
    chain.knots.push(Knot::new("k2", "b2", 1.0, "clove-hitch"));
    chain.ropes[0].links.push(Link {
        to: "k2".into(),
        length_m: 6.6,
    });
    assert!(violations(&chain, Code::LinkCrossing).is_empty());
}

/// The knot 2 m straight below the anchor, on `length` m of rope.
fn vertical(length: f64) -> Design {
    let mut design = level(1.1);
    design.bars[1] = Bar {
        id: "b1".into(),
        from: [0.0, -2.0, 1.0],
        to: [0.0, 2.0, 1.0],
        radius_m: 0.02,
    };
    design.ropes[0].links[0].length_m = length;
    design
}

#[test]
fn a_link_between_vertically_aligned_knots_hangs_folded_below_the_lower_one() {
    let design = vertical(3.0);
    let plan = flyknot::plan(&design).unwrap();
    assert!(
        !plan
            .feasibility
            .violations
            .iter()
            .any(|v| v.code == Code::LinkCatenary),
        "{:?}",
        plan.feasibility.violations
    );
    let link = &plan.links[0];
    let c = link
        .catenary
        .as_ref()
        .expect("the fold is the link's shape");
    let w = design.rope.weight_per_m;
    // δz = −2 m: the anchor's strand is (l − δz)/2 = 2.5 m long, the knot's (l + δz)/2 = 0.5 m.
    assert!((c.tension_from - w * 2.5).abs() < 1e-12, "{c:?}");
    assert!((c.tension_to - w * 0.5).abs() < 1e-12, "{c:?}");
    // The fold is 2.5 m below the anchor, the chord's top: the catenary's sag in the limit.
    assert!((c.sag - 2.5).abs() < 1e-12);
    assert_eq!(c.horizontal_tension, 0.0);
    let lowest = c.points.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min);
    assert!((lowest - 0.5).abs() < 1e-12, "fold at {lowest}");
    // Every point on the vertical line, the rope's length along the polyline.
    assert!(
        c.points
            .iter()
            .all(|p| p[0].abs() < 1e-12 && p[1].abs() < 1e-12)
    );
    let along: f64 = c.points.windows(2).map(|w| (w[1][2] - w[0][2]).abs()).sum();
    assert!((along - 3.0).abs() < 1e-9, "{along}");
}

/// A nearly taut vertical link: its fold lies within one sample of the lower knot, and the
/// polyline still starts and ends at the knots (it once put the fold in place of the start).
#[test]
fn a_nearly_taut_vertical_link_keeps_its_ends_at_the_knots() {
    // 2 m straight down on 2.01 m of rope: the fold is 5 mm below the knot.
    let design = vertical(2.01);
    let plan = flyknot::plan(&design).unwrap();
    let c = plan.links[0].catenary.as_ref().expect("a fold");
    let (first, last) = (c.points[0], c.points[c.points.len() - 1]);
    let w = design.rope.weight_per_m;
    assert!((first[2] - 3.0).abs() < 1e-12, "starts at {first:?}");
    assert!((last[2] - 1.0).abs() < 1e-12, "ends at {last:?}");
    assert!((c.tension_to - c.tension_from - w * (last[2] - first[2])).abs() < 1e-12);
    let lowest = c.points.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min);
    assert!((lowest - 0.995).abs() < 1e-12, "fold at {lowest}");
}
