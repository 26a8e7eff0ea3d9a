//! Synthetic designs of any size for benchmarks and scaling tests: rows of short bars, one
//! rope per row tying a mix of library knots, five ropes per vehicle.

use flyknot::design::{Bar, Design, Knot, Link, Rope, RopeMaterial, Vehicle};

/// Knot types cycled through along each rope.
const TYPES: [&str; 5] = [
    "munter-hitch",
    "clove-hitch",
    "half-hitch",
    "round-turn",
    "over-bar",
];
/// Links per rope.
const LINKS: usize = 10;

/// A design with about `knots` tied knots (rounded up to whole ropes of ten links).
pub fn grid(knots: usize) -> Design {
    let rows = knots.div_ceil(LINKS).max(1);
    let mut d = Design {
        format: flyknot::design::FORMAT.into(),
        name: format!("synthetic grid of {rows} ropes"),
        rope: RopeMaterial {
            weight_per_m: 0.012,
            diameter_m: 0.004,
            static_friction: 0.35,
            dynamic_friction: 0.25,
            breaking_load_n: 800.0,
        },
        vehicles: Vec::new(),
        bars: Vec::new(),
        knots: Vec::new(),
        ropes: Vec::new(),
    };
    for row in 0..rows {
        let y = row as f64 * 4.0;
        let vehicle = format!("q{}", row / 5);
        if row % 5 == 0 {
            d.vehicles.push(Vehicle {
                id: vehicle.clone(),
                mass_kg: 0.6,
                thrust_min_n: 1.5,
                thrust_max_n: 14.0,
                body_rate_max: 10.0,
                speed_max: 3.0,
                spool_m: 400.0,
                home: [-2.0, y, 0.0],
                separation_m: 1.0,
                yaw_rate_max: None,
            });
        }
        let mut links = Vec::new();
        for i in 0..=LINKS {
            let bar = format!("b{row}-{i}");
            let x = i as f64 * 6.0;
            d.bars.push(Bar {
                id: bar.clone(),
                from: [x, y + 1.0, 3.0],
                to: [x, y - 1.0, 3.0],
                radius_m: 0.02,
            });
            let id = format!("k{row}-{i}");
            d.knots.push(Knot::new(
                id.clone(),
                bar,
                1.0,
                if i == 0 {
                    "anchor"
                } else {
                    TYPES[(row + i) % TYPES.len()]
                },
            ));
            if i > 0 {
                links.push(Link {
                    to: id,
                    length_m: 6.06,
                });
            }
        }
        d.ropes.push(Rope {
            id: format!("r{row}"),
            vehicle,
            start: format!("k{row}-0"),
            links,
        });
    }
    d
}
