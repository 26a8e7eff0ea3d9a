//! Planning arbitrary valid designs (bars at any pose, any library knot, slack or taut links,
//! one to three vehicles) never panics, and what it returns keeps the plan's contracts: every
//! knot and link is there, tensions at a link's ends differ by w·δz, each trajectory is
//! continuous in time, every library knot is realised and flown with exactly its P-data, and
//! replanning from the plan's cache gives the same verdicts.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[allow(dead_code)] // the rope and vehicle of the test designs, not the grid
#[path = "../benches/synthetic.rs"]
mod synthetic;

use flyknot::check::feasibility::Code;
use flyknot::design::{Bar, Design, Knot, Link, Rope};
use flyknot::knot::library;
use flyknot::plan::{PlanCache, plan, replan};
use proptest::prelude::*;

/// A bar: centre, direction (not normalised) and half length.
fn bar() -> impl Strategy<Value = ([f64; 3], [f64; 3], f64)> {
    (
        (-8.0..8.0f64, -8.0..8.0f64, 1.5..6.0f64),
        prop::array::uniform3(-1.0..1.0f64),
        0.5..2.0f64,
    )
        .prop_filter("a direction", |(_, d, _)| {
            d.iter().map(|x| x * x).sum::<f64>() > 0.05
        })
        .prop_map(|((x, y, z), d, h)| ([x, y, z], d, h))
}

fn design() -> impl Strategy<Value = Design> {
    let kinds: Vec<&'static str> = library::names().filter(|k| *k != library::ANCHOR).collect();
    (
        prop::collection::vec(bar(), 2..6),
        prop::collection::vec(
            (prop::sample::select(kinds), 0.0..1.0f64, 1.0005..1.3f64),
            1..5,
        ),
        1usize..4,
    )
        .prop_map(|(bars, knots_on, vehicles)| {
            let bars: Vec<Bar> = bars
                .iter()
                .enumerate()
                .map(|(i, (c, d, h))| {
                    let n = d.iter().map(|x| x * x).sum::<f64>().sqrt();
                    let u = d.map(|x| x / n * h);
                    Bar {
                        id: format!("b{i}"),
                        from: [c[0] - u[0], c[1] - u[1], c[2] - u[2]],
                        to: [c[0] + u[0], c[1] + u[1], c[2] + u[2]],
                        radius_m: 0.02,
                    }
                })
                .collect();
            let len = |b: &Bar| {
                (0..3)
                    .map(|i| (b.to[i] - b.from[i]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            };
            let point = |b: &Bar, at: f64| {
                let l = len(b);
                [0, 1, 2].map(|i| b.from[i] + (b.to[i] - b.from[i]) * at / l)
            };
            // With two vehicles or more, the second half of the knots is tied by vehicle q1 on
            // a rope of its own from a second anchor.
            let split = if vehicles > 1 {
                knots_on.len() / 2
            } else {
                usize::MAX
            };
            let (a0, a1) = (len(&bars[0]) / 2.0, len(&bars[0]) / 5.0);
            let mut knots = vec![
                Knot::new("k0", "b0", a0, library::ANCHOR),
                Knot::new("a1", "b0", a1, library::ANCHOR),
            ];
            let mut ropes = vec![Rope {
                id: "r0".into(),
                vehicle: "q0".into(),
                start: "k0".into(),
                links: Vec::new(),
            }];
            let mut links = Vec::new();
            let mut prev = point(&bars[0], a0);
            for (i, (kind, at, slack)) in knots_on.iter().enumerate() {
                if i == split {
                    if let Some(r) = ropes.first_mut() {
                        r.links = std::mem::take(&mut links);
                    }
                    ropes.push(Rope {
                        id: "r1".into(),
                        vehicle: "q1".into(),
                        start: "a1".into(),
                        links: Vec::new(),
                    });
                    prev = point(&bars[0], a1);
                }
                let b = &bars[1 + i % (bars.len() - 1)];
                let at_m = len(b) * (0.1 + 0.8 * at);
                let here = point(b, at_m);
                let chord = (0..3)
                    .map(|j| (here[j] - prev[j]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                knots.push(Knot::new(format!("k{}", i + 1), b.id.clone(), at_m, *kind));
                links.push(Link {
                    to: format!("k{}", i + 1),
                    length_m: (chord * slack).max(chord + 0.01),
                });
                prev = here;
            }
            if let Some(r) = ropes.last_mut() {
                r.links = links;
            }
            let vehicles = (0..vehicles)
                .map(|i| {
                    synthetic::quadcopter(
                        &format!("q{i}"),
                        [-10.0 - 2.0 * i as f64, 0.0, 0.0],
                        200.0,
                    )
                })
                .collect();
            Design {
                format: flyknot::design::FORMAT.into(),
                name: "arbitrary".into(),
                rope: synthetic::rope(),
                vehicles,
                bars,
                knots,
                ropes,
            }
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn arbitrary_designs_plan_within_the_contracts(design in design()) {
        prop_assume!(design.validate().is_ok());
        let p = plan(&design).expect("a valid design plans");
        prop_assert_eq!(p.knots.len(), design.knots.len());
        prop_assert_eq!(p.links.len(), design.ropes.iter().map(|r| r.links.len()).sum::<usize>());
        let w = design.rope.weight_per_m;
        for l in &p.links {
            if let Some(c) = &l.catenary {
                let (a, b) = (c.points.first().unwrap(), c.points.last().unwrap());
                prop_assert!((c.tension_to - c.tension_from - w * (b[2] - a[2])).abs() < 1e-9);
                prop_assert!(c.horizontal_tension > 0.0 && c.sag >= -1e-12);
            }
        }
        for v in &p.vehicles {
            for pair in v.trajectory.segments.windows(2) {
                prop_assert!((pair[1].t_start - pair[0].t_end).abs() < 1e-9);
            }
            for s in &v.trajectory.segments {
                let x = s.state_local(s.duration() / 2.0);
                prop_assert!(x.pos.iter().chain(&x.vel).chain(&x.acc).all(|c| c.is_finite()));
            }
        }
        for violation in &p.feasibility.violations {
            prop_assert!(!violation.message.is_empty());
            // Every laid-out knot is flown with exactly its P-data.
            prop_assert!(
                !matches!(violation.code, Code::KnotTopology | Code::KnotUnrealizable),
                "{}",
                violation.message
            );
        }
        let mut cache = PlanCache::default();
        let again = replan(&design, &mut cache).expect("a valid design plans");
        let codes = |f: &flyknot::check::feasibility::Feasibility| -> Vec<Code> {
            f.violations.iter().map(|v| v.code).collect()
        };
        prop_assert_eq!(codes(&again.feasibility), codes(&p.feasibility));
    }
}
