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
                prop_assert!(c.sag >= -1e-12);
                // A fold (vertically aligned ends, the catenary's limit) has no horizontal
                // tension; every other link has some.
                let vertical = c.points.iter().all(|p| (p[0] - a[0]).hypot(p[1] - a[1]) < 1e-12);
                prop_assert!(c.horizontal_tension > 0.0 || (vertical && c.horizontal_tension == 0.0));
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
            // Every laid-out knot is flown with exactly its P-data in its plane. In the views
            // tilted by a degree it reads alike too, except where the join search finds no
            // join that does (the clove hitch's tuck at some bar poses): the plan then says
            // its diagram is not generic, and is not feasible.
            let not_generic = violation.message.contains("its diagram is not generic");
            prop_assert!(
                !matches!(violation.code, Code::KnotTopology | Code::KnotUnrealizable)
                    || (violation.code == Code::KnotTopology && not_generic),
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

/// One row of a part: its duration and x, y, z coefficients (ascending powers).
struct Row {
    duration: f64,
    c: [[f64; 8]; 3],
}

/// The rows of a part file in the poly layout (`Duration,x^0,…,yaw^7`).
fn part_rows(text: &str) -> Vec<Row> {
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|line| {
            let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
            assert_eq!(v.len(), 33, "{line}");
            let axis = |a: usize| -> [f64; 8] { std::array::from_fn(|k| v[1 + 8 * a + k]) };
            Row {
                duration: v[0],
                c: [axis(0), axis(1), axis(2)],
            }
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    /// Issue 13 on arbitrary designs: every vehicle's Crazyflie parts hold at most the pieces
    /// asked for, run back to back from take-off to the end of the flight, start in the state
    /// the manifest gives, and evaluated in 32-bit floats as the firmware does, stay within
    /// 1 mm of the plan at 50 Hz.
    #[test]
    fn arbitrary_designs_export_crazyflie_parts_that_fit_join_up_and_hold_in_float32(
        design in design(),
        max in 3usize..32,
    ) {
        use flyknot::output::export::{self, Format, Options};
        prop_assume!(design.validate().is_ok());
        let p = plan(&design).expect("a valid design plans");
        let options = Options { format: Format::Crazyflie, max_pieces: max, ..Options::default() };
        prop_assume!(export::check(&p, &options).is_ok());
        for v in &p.vehicles {
            let files = export::vehicle_files(&p, v, &options).expect("exports");
            let text = |name: String| files.iter().find(|f| f.name == name).map(|f| f.text.clone());
            let manifest: serde_json::Value =
                serde_json::from_str(&text(format!("{}/manifest.json", v.id)).expect("a manifest"))
                    .expect("json");
            prop_assert_eq!(manifest["max_pieces"].as_u64(), Some(max as u64));
            let mut t = 0.0f64;
            let mut all: Vec<(f64, Row)> = Vec::new();
            for (k, part) in manifest["parts"].as_array().expect("parts").iter().enumerate() {
                let rows = part_rows(&text(format!("{}/part-{k}.csv", v.id)).expect("the part"));
                prop_assert!(!rows.is_empty() && rows.len() <= max, "{} pieces", rows.len());
                prop_assert_eq!(part["pieces"].as_u64(), Some(rows.len() as u64));
                prop_assert!((part["t_start"].as_f64().unwrap() - t).abs() < 1e-9);
                let sum: f64 = rows.iter().map(|r| r.duration).sum();
                prop_assert!((part["duration"].as_f64().unwrap() - sum).abs() < 1e-9);
                for a in 0..3 {
                    let c = rows[0].c[a];
                    prop_assert!((part["start"]["pos"][a].as_f64().unwrap() - c[0]).abs() < 1e-12);
                    prop_assert!((part["start"]["vel"][a].as_f64().unwrap() - c[1]).abs() < 1e-12);
                    prop_assert!((part["start"]["acc"][a].as_f64().unwrap() - 2.0 * c[2]).abs() < 1e-12);
                }
                for r in rows {
                    let d = r.duration;
                    all.push((t, r));
                    t += d;
                }
            }
            prop_assert!((t - v.duration).abs() < 1e-6, "parts end at {t}, the flight at {}", v.duration);
            let mut worst = 0.0f64;
            let steps = (v.duration * 50.0) as usize;
            for i in 0..=steps {
                let time = i as f64 / 50.0;
                let j = all.partition_point(|(start, _)| *start <= time).saturating_sub(1);
                let (start, row) = &all[j];
                let s = (time - start).clamp(0.0, row.duration) as f32;
                let want = v.trajectory.state(time).unwrap().pos;
                for a in 0..3 {
                    let got = row.c[a].iter().rev().fold(0.0f32, |acc, &k| acc * s + k as f32);
                    worst = worst.max((f64::from(got) - want[a]).abs());
                }
            }
            prop_assert!(worst <= 1e-3, "{}: {worst} m in float32", v.id);
        }
    }
}
