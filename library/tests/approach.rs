//! The approach direction follows the rope (§III-A): a knot's `e_ad` is the direction its link's
//! catenary arrives in (an anchor's, the direction the rope leaves it), unless the design gives
//! `approach`.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use flyknot::Design;
use nalgebra::Vector3;

use common::single_knot;

/// A level link `span` m along x to a knot on a bar along y, `length` m long.
fn level(span: f64, length: f64) -> Design {
    let mut d = single_knot(
        "clove-hitch",
        Vector3::new(0.0, 1.0, 0.0),
        Vector3::new(1.0, 0.0, 0.0),
        span,
    );
    d.ropes[0].links[0].length_m = length;
    d
}

/// The angle (degrees) above the horizontal at which a level catenary of `length` over `span`
/// arrives at its end: `atan(sinh ξ)` with `sinh(ξ)/ξ = length/span`, ξ by bisection.
fn arrival_angle(span: f64, length: f64) -> f64 {
    let (mut lo, mut hi) = (1e-9f64, 50.0f64);
    for _ in 0..200 {
        let xi = 0.5 * (lo + hi);
        if xi.sinh() / xi < length / span {
            lo = xi;
        } else {
            hi = xi;
        }
    }
    (0.5 * (lo + hi)).sinh().atan().to_degrees()
}

/// The angle (degrees) of `e_ad` above the horizontal, and its part along the bar.
fn elevation(design: &Design, knot: &str) -> (f64, Vector3<f64>) {
    let plan = flyknot::plan(design).unwrap();
    let k = plan.knots.iter().find(|k| k.id == knot).unwrap();
    let p = k.plane.expect("a knot plane");
    (p.e_ad.z.asin().to_degrees(), p.e_ad)
}

#[test]
fn a_knot_is_approached_along_its_links_arrival_tangent() {
    for (span, length, about) in [(6.0, 7.2, 51.95), (6.03, 6.06, 9.84)] {
        let want = arrival_angle(span, length);
        assert!((want - about).abs() < 0.01, "{want}");
        let design = level(span, length);
        let (got, e_ad) = elevation(&design, "k1");
        assert!(
            (got - want).abs() < 1e-6,
            "{span}/{length}: {got}° vs {want}°"
        );
        // Towards the knot, orthogonal to the bar.
        assert!(e_ad.x > 0.0 && e_ad.y.abs() < 1e-12);
        // The anchor: the rope leaves it downwards at the same angle.
        let (got, _) = elevation(&design, "k0");
        assert!((got + want).abs() < 1e-6, "anchor {got}° vs {}°", -want);
    }
}

#[test]
fn an_explicit_approach_still_wins() {
    let mut design = level(6.0, 7.2);
    design.knots[1].approach = Some([1.0, 0.0, 0.0]);
    let (got, _) = elevation(&design, "k1");
    assert!(got.abs() < 1e-12, "{got}");
}

#[test]
fn a_too_short_link_is_approached_along_its_chord() {
    let mut design = level(6.0, 7.2);
    design.ropes[0].links[0].length_m = 5.0;
    let (got, _) = elevation(&design, "k1");
    assert!(got.abs() < 1e-12, "{got}");
}

/// A link askew to its bar: the knot's diagram is sheared so that its standing part (through
/// S, below the bar) lies on the line the rope arrives along, and every library knot tied that
/// way is feasible: its P-data, and the clearance d from bars and laid rope everywhere.
#[test]
fn an_askew_link_arrives_along_the_standing_part_and_every_knot_is_tied() {
    for approach in [Vector3::new(1.0, 0.5, 0.0), Vector3::new(1.0, -0.8, 0.0)] {
        for kind in flyknot::knot::library::LIBRARY
            .iter()
            .filter(|k| k.pdata().is_some())
        {
            // The over-bar lies on the +e_n side of its bar, and on a bar along +y, the rope
            // arriving along +x, +e_n faces down: its rope would hang off the bar's underside
            // (`knot-lifts-off`). The bar reversed puts it on top.
            let bar = if kind.name == "over-bar" {
                Vector3::new(0.0, -1.0, 0.0)
            } else {
                Vector3::new(0.0, 1.0, 0.0)
            };
            let mut design = single_knot(kind.name, bar, approach, 6.0);
            design.ropes[0].links[0].length_m = 6.0 * 1.1;
            let plan = flyknot::plan(&design).unwrap();
            assert!(
                plan.feasibility.ok,
                "{} from {approach:?}: {:?}",
                kind.name, plan.feasibility.violations
            );
            // The arrival tangent in closed form: horizontal along the approach, rising at
            // atan(sinh ξ) for the level link.
            let up = arrival_angle(6.0, 6.6).to_radians();
            let h = approach.normalize();
            let t = h * up.cos() + Vector3::z() * up.sin();
            let k = &plan.knots[1];
            let origin = k.plane.unwrap().origin;
            let s = Vector3::from(k.points.unwrap().S) - origin.coords;
            assert!(
                s.normalize().dot(&t) < -1.0 + 1e-9,
                "{}: S {s:?} vs {t:?}",
                kind.name
            );
            let plane = k.plane.unwrap();
            assert!((k.skew - t.dot(&plane.e_bar) / t.dot(&plane.e_ad)).abs() < 1e-9);
        }
    }
}
