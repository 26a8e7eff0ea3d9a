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
