//! Designs shared by the integration tests.
#![allow(dead_code)] // each test binary uses its own subset

use flyknot::design::{Bar, Design, Knot, Link, Rope};
use nalgebra::Vector3;

#[path = "../../benches/synthetic.rs"]
pub mod synthetic;

/// A one-knot design: an anchor and a knot of `kind` on two bars `span` apart along
/// `approach`, the knot's bar along `bar_dir`.
pub fn single_knot(kind: &str, bar_dir: Vector3<f64>, approach: Vector3<f64>, span: f64) -> Design {
    let a = Vector3::new(0.0, 0.0, 3.0);
    let k = a + approach.normalize() * span;
    // The knot's bar is 4 m long with the knot in its middle: long enough for every library
    // and test knot to stay its clearance inside the bar's ends.
    let half = bar_dir.normalize() * 2.0;
    let along_a = (approach.cross(&Vector3::z()))
        .try_normalize(1e-9)
        .unwrap_or(Vector3::x());
    Design {
        format: flyknot::design::FORMAT.into(),
        name: format!("{kind} test"),
        rope: synthetic::rope(),
        vehicles: vec![synthetic::quadcopter("q1", [-2.0, -2.0, 0.0], 40.0)],
        bars: vec![
            Bar {
                id: "b0".into(),
                from: (a - along_a).into(),
                to: (a + along_a).into(),
                radius_m: 0.02,
            },
            Bar {
                id: "b1".into(),
                from: (k - half).into(),
                to: (k + half).into(),
                radius_m: 0.02,
            },
        ],
        knots: vec![
            Knot::new("k0", "b0", 1.0, "anchor"),
            Knot::new("k1", "b1", 2.0, kind),
        ],
        ropes: vec![Rope {
            id: "r1".into(),
            vehicle: "q1".into(),
            start: "k0".into(),
            links: vec![Link {
                to: "k1".into(),
                length_m: span * 1.005,
            }],
        }],
    }
}
