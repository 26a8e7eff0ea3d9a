//! Synthetic designs of any size for benchmarks and scaling tests: rows of short bars, one
//! rope per row tying a mix of library knots, five ropes per vehicle; and the rope and
//! vehicle that test designs are built of.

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

/// The rope of the test designs: 12 g/m, 4 mm, breaking at 800 N.
pub fn rope() -> RopeMaterial {
    RopeMaterial {
        weight_per_m: 0.012,
        diameter_m: 0.004,
        static_friction: 0.35,
        dynamic_friction: 0.25,
        breaking_load_n: 800.0,
    }
}

/// The quadcopter of the test designs (the paper's, §V-A), at `home` (m) with `spool_m`
/// metres of rope.
pub fn quadcopter(id: &str, home: [f64; 3], spool_m: f64) -> Vehicle {
    Vehicle {
        id: id.into(),
        mass_kg: 0.6,
        thrust_min_n: 1.5,
        thrust_max_n: 14.0,
        body_rate_max: 10.0,
        speed_max: 3.0,
        spool_m,
        home,
        separation_m: 1.0,
        yaw_rate_max: None,
    }
}

/// A design with about `knots` tied knots (rounded up to whole ropes of ten links).
pub fn grid(knots: usize) -> Design {
    let rows = knots.div_ceil(LINKS).max(1);
    let mut d = Design {
        format: flyknot::design::FORMAT.into(),
        name: format!("synthetic grid of {rows} ropes"),
        rope: rope(),
        vehicles: Vec::new(),
        bars: Vec::new(),
        knots: Vec::new(),
        ropes: Vec::new(),
    };
    for row in 0..rows {
        let y = row as f64 * 4.0;
        let vehicle = format!("q{}", row / 5);
        if row % 5 == 0 {
            d.vehicles.push(quadcopter(&vehicle, [-2.0, y, 0.0], 400.0));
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
