//! Planning with a cache gives the plan planned from scratch (to rounding), edit after edit,
//! while flying again only the vehicles an edit concerns.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[path = "../benches/synthetic.rs"]
mod synthetic;

use flyknot::Design;
use flyknot::plan::{PlanCache, plan, replan};

/// The plan as JSON: every number to the last bit (shortest round-trip printing).
fn json(design: &Design, cache: Option<&mut PlanCache>) -> serde_json::Value {
    let planned = match cache {
        Some(c) => replan(design, c),
        None => plan(design),
    };
    serde_json::to_value(planned.expect("valid design")).expect("plans serialise")
}

/// Replans `design` after each edit and compares with a plan from scratch; returns the
/// vehicles (flown, reused) of each replan.
/// An edit of a design, with what it does.
type Edit = (&'static str, fn(&mut Design));

fn check_edits(mut design: Design, edits: &[Edit]) -> Vec<(usize, usize)> {
    let mut cache = PlanCache::default();
    let first = json(&design, Some(&mut cache));
    assert_eq!(
        same(&first, &json(&design, None), "plan"),
        Ok(()),
        "first plan"
    );
    let (flown, reused) = cache.last_counts();
    assert_eq!(flown + reused, design.vehicles.len());
    let mut counts = Vec::new();
    for (what, edit) in edits {
        edit(&mut design);
        let incremental = json(&design, Some(&mut cache));
        if let Err(at) = same(&incremental, &json(&design, None), "plan") {
            panic!(
                "{}: after \"{what}\" the replanned plan differs from the plan from scratch at {at}",
                design.name
            );
        }
        counts.push(cache.last_counts());
    }
    counts
}

/// Whether two plans are the same: equal structure, strings and verdicts, and numbers equal to
/// rounding (a join found for one knot is reused for the knots laid out alike, whose positions
/// differ in the last bits); else the path of the first difference.
fn same(a: &serde_json::Value, b: &serde_json::Value, path: &str) -> Result<(), String> {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (
                x.as_f64().unwrap_or(f64::NAN),
                y.as_f64().unwrap_or(f64::NAN),
            );
            let ok = (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1.0);
            ok.then_some(()).ok_or(format!("{path}: {x} vs {y}"))
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .try_for_each(|(i, (x, y))| same(x, y, &format!("{path}[{i}]"))),
        (Value::Object(x), Value::Object(y)) if x.len() == y.len() => {
            x.iter().try_for_each(|(k, v)| {
                let w = y.get(k).ok_or(format!("{path}.{k}: missing"))?;
                same(v, w, &format!("{path}.{k}"))
            })
        }
        _ if a == b => Ok(()),
        _ => Err(format!("{path}: {a} vs {b}")),
    }
}

fn load(text: &str) -> Design {
    Design::from_json(text).expect("design parses")
}

#[test]
fn a_grid_replans_only_the_vehicle_an_edit_concerns() {
    let design = synthetic::grid(200);
    let vehicles = design.vehicles.len();
    let counts = check_edits(
        design,
        &[
            ("nothing", |_| {}),
            ("raise a bar of the first row", |d| {
                d.bars[1].from[2] += 0.01;
                d.bars[1].to[2] += 0.01;
            }),
            ("slide a knot of the last row along its bar", |d| {
                if let Some(k) = d.knots.last_mut() {
                    k.at_m -= 0.1;
                }
            }),
            ("lengthen a link", |d| d.ropes[7].links[3].length_m += 0.05),
            ("retype a knot", |d| d.knots[25].kind = "clove-hitch".into()),
            ("slow a vehicle down", |d| d.vehicles[1].speed_max = 2.5),
            ("put a bar across the first row's route", |d| {
                let mut bar = d.bars[0].clone();
                bar.id = "across".into();
                bar.from = [15.0, -2.0, 3.88];
                bar.to = [15.0, 2.0, 3.88];
                d.bars.push(bar);
            }),
            ("take it away again", |d| {
                d.bars.pop();
            }),
        ],
    );
    assert_eq!(counts[0], (0, vehicles), "nothing changed, nothing flown");
    for (i, &(flown, _)) in counts.iter().enumerate().skip(1) {
        assert!(
            flown < vehicles,
            "edit {i} flew all {vehicles} vehicles again"
        );
        assert!(flown >= 1, "edit {i} flew nothing again");
    }
}

#[test]
fn shared_designs_replan_like_from_scratch() {
    for text in [
        include_str!("../../designs/canopy.json"),
        include_str!("../../designs/footbridge.json"),
        include_str!("../../designs/infeasible-demo.json"),
        include_str!("../../designs/munter-hitch-experiment.json"),
        include_str!("../../server/tests/fixtures/crossing-pair.json"),
    ] {
        check_edits(
            load(text),
            &[
                ("raise the first bar", |d| {
                    d.bars[0].from[2] += 0.02;
                    d.bars[0].to[2] += 0.02;
                }),
                ("slide the last knot", |d| {
                    if let Some(k) = d.knots.last_mut() {
                        k.at_m *= 0.95;
                    }
                }),
                ("move the first vehicle's home", |d| {
                    d.vehicles[0].home[0] += 0.5
                }),
                ("shorten the first link", |d| {
                    d.ropes[0].links[0].length_m *= 0.999
                }),
                // Another vehicle's laid rope sags more (in the crossing pair, where q1 passes
                // too near it): the vehicles flying near it are checked again.
                ("lengthen the last rope's first link", |d| {
                    if let Some(r) = d.ropes.last_mut() {
                        r.links[0].length_m *= 1.01
                    }
                }),
                ("raise the first bar back", |d| {
                    d.bars[0].from[2] -= 0.02;
                    d.bars[0].to[2] -= 0.02;
                }),
            ],
        );
    }
}

#[test]
fn structural_edits_replan_like_from_scratch() {
    check_edits(
        synthetic::grid(100),
        &[
            ("heavier rope", |d| d.rope.weight_per_m *= 1.5),
            ("swap the first two ropes", |d| d.ropes.swap(0, 1)),
            ("give a rope to another vehicle", |d| {
                d.ropes[2].vehicle = d.vehicles[1].id.clone()
            }),
            ("a new vehicle takes the last rope", |d| {
                let mut v = d.vehicles[0].clone();
                v.id = "late".into();
                v.home = [-6.0, 40.0, 0.0];
                d.vehicles.push(v);
                if let Some(r) = d.ropes.last_mut() {
                    r.vehicle = "late".into();
                }
            }),
            ("a larger clearance for one knot", |d| {
                d.knots[12].clearance_m = Some(0.45)
            }),
            ("drop the last rope", |d| {
                d.ropes.pop();
            }),
            ("a slower arc speed", |d| d.knots[3].arc_speed = Some(0.6)),
        ],
    );
}
