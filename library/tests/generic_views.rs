//! Flown knots are generic diagrams: the exported 50 Hz setpoints of every library knot, at
//! bar poses along and across the axes, read as the knot's P-data in its plane and in the views
//! tilted by ±1° about its bar and about its approach: a feasible plan flies no curl.
//!
//! The test reads the CSV as a user's tool would: the rows of the knot's window, after the
//! standing part through the plan's `S`, projected on planes it tilts itself.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::single_knot;
use flyknot::check::feasibility::Code;
use flyknot::knot::plane::KnotPlane;
use flyknot::knot::topology::pdata_from_path;
use flyknot::output::export::{Frame, csv};
use nalgebra::{Point3, Rotation3, Unit, Vector3};

/// Bar directions and approach directions: along the axes, askew, steep.
fn poses() -> Vec<(Vector3<f64>, Vector3<f64>)> {
    vec![
        (Vector3::x(), Vector3::y()),
        (Vector3::new(1.0, 0.3, 0.2), Vector3::new(-0.2, 1.0, 0.4)),
        (Vector3::new(0.2, 0.1, 1.0), Vector3::new(1.0, 0.0, 0.0)),
        (Vector3::new(1.0, -0.5, -0.4), Vector3::new(0.3, 1.0, -0.3)),
        (Vector3::new(0.0, 1.0, 0.0), Vector3::new(1.0, 0.2, 0.5)),
        (Vector3::new(0.7, 0.7, 0.1), Vector3::new(-0.7, 0.7, -0.2)),
        (Vector3::new(0.3, 1.0, -0.6), Vector3::new(1.0, 0.0, 0.3)),
    ]
}

/// The knot plane rotated by `degrees` about `axis`.
fn tilted(plane: &KnotPlane, axis: Vector3<f64>, degrees: f64) -> KnotPlane {
    let r = Rotation3::from_axis_angle(&Unit::new_normalize(axis), degrees.to_radians());
    KnotPlane {
        origin: plane.origin,
        e_bar: r * plane.e_bar,
        e_ad: r * plane.e_ad,
        e_n: r * plane.e_n,
    }
}

/// The positions of the CSV rows with `t` in `[t0, t1]`.
fn rows_in(text: &str, [t0, t1]: [f64; 2]) -> Vec<Point3<f64>> {
    text.lines()
        .skip(1)
        .filter_map(|line| {
            let v: Vec<f64> = line
                .split(',')
                .map(|c| c.parse().expect("a number"))
                .collect();
            let &[t, x, y, z, ..] = v.as_slice() else {
                panic!("short row {line}");
            };
            (t0..=t1).contains(&t).then(|| Point3::new(x, y, z))
        })
        .collect()
}

#[test]
fn every_library_knot_flies_a_generic_diagram_in_its_exported_setpoints() {
    let (mut checked, mut clove_refused) = (0, 0);
    for kind in flyknot::knot::library::LIBRARY
        .iter()
        .filter(|k| k.pdata().is_some())
    {
        let want = kind.pdata().expect("P-data");
        for (bar, approach) in poses() {
            let design = single_knot(kind.name, bar, approach, 2.5);
            let plan = flyknot::plan(&design).expect("plans");
            // An over-bar whose +e_n faces down lies under its bar and hangs off it
            // (`knot-lifts-off`): a verdict on the rope, not on the flown path read here.
            let violations = &plan.feasibility.violations;
            if violations.iter().any(|v| v.code == Code::KnotLiftsOff) {
                let e_n = plan.knots[1].plane.expect("a plane").e_n;
                assert!(
                    kind.name == "over-bar" && e_n.z < 0.0,
                    "{} at {bar:?} lifts off, e_n {e_n:?}",
                    kind.name
                );
            }
            let refused = violations.iter().any(|v| v.code != Code::KnotLiftsOff);
            if refused {
                // The clove hitch's tuck (two arcs under the plane, meeting at a visited point
                // and going on the same way) has no generic join that keeps d at some poses;
                // the plan says so rather than fly a curl. Every other knot is tied.
                assert_eq!(
                    kind.name, "clove-hitch",
                    "at {bar:?}: {:?}",
                    plan.feasibility.violations
                );
                clove_refused += 1;
                continue;
            }
            let knot = &plan.knots[1];
            let (plane, points, window) = (
                knot.plane.expect("a plane"),
                knot.points.expect("points"),
                knot.window.expect("flown"),
            );
            // The standing part: from 6 times as far below the bar as S, up to S, on the line
            // through the knot's origin and S (the rope arrives along it).
            let s = Point3::from(points.S);
            let mut path = vec![plane.origin + (s - plane.origin) * 6.0, s];
            let text = csv(&plan.vehicles[0], 50.0, Frame::Enu).expect("exports");
            path.extend(rows_in(&text, window));
            let views = [
                (plane.e_bar, 0.0),
                (plane.e_bar, 1.0),
                (plane.e_bar, -1.0),
                (plane.e_ad, 1.0),
                (plane.e_ad, -1.0),
            ];
            for (axis, degrees) in views {
                let read = pdata_from_path(&path, &tilted(&plane, axis, degrees));
                assert_eq!(
                    read.as_ref(),
                    Ok(&want),
                    "{} at {bar:?}, tilted {degrees}° about {axis:?}",
                    kind.name
                );
            }
            checked += 1;
        }
    }
    assert_eq!(checked + clove_refused, 6 * poses().len());
    assert!(
        clove_refused <= 2,
        "the clove hitch refused at {clove_refused} poses"
    );
}
