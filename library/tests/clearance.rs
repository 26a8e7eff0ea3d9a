//! The sampled clearance checks find what a flown path comes too close to: bars, laid rope and
//! the ground, at the right time, and nothing when the path stays clear.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use flyknot::check::clearance;
use flyknot::check::feasibility::{Code, Violation};
use flyknot::design::{Bar, Design};
use flyknot::knot::library::DEFAULT_CLEARANCE_M;
use flyknot::plan::{CatenaryPlan, LinkPlan, Plan};
use nalgebra::{Point3, Vector3};

fn planned() -> (Design, Plan) {
    let design = Design::from_json(include_str!("../../designs/munter-hitch-experiment.json"))
        .expect("the paper's design parses");
    let plan = flyknot::plan(&design).expect("valid design");
    assert!(plan.feasibility.ok, "{:?}", plan.feasibility.violations);
    (design, plan)
}

/// Where the vehicle is at `t` (m).
fn position(plan: &Plan, t: f64) -> Point3<f64> {
    let v = plan.vehicles.first().expect("one vehicle");
    Point3::from(v.trajectory.state(t).expect("within the flight").pos)
}

fn check(design: &Design, plan: &Plan, links: &[LinkPlan]) -> Vec<Violation> {
    clearance::check(design, &plan.knots, links, &plan.vehicles)
}

/// A short bar (or a rope piece) through `p`, across the vehicle's velocity at `t`.
fn across(plan: &Plan, t: f64, offset: f64) -> (Point3<f64>, Point3<f64>) {
    let v = plan.vehicles.first().expect("one vehicle");
    let s = v.trajectory.state(t).expect("within the flight");
    let side = s
        .vel
        .cross(&Vector3::z())
        .try_normalize(1e-9)
        .unwrap_or(Vector3::x());
    let up = side
        .cross(&s.vel)
        .try_normalize(1e-9)
        .unwrap_or(Vector3::z());
    let p = Point3::from(s.pos) + up * offset;
    (p - side * 0.5, p + side * 0.5)
}

#[test]
fn a_bar_across_the_path_is_reported_at_its_closest_approach() {
    let (mut design, plan) = planned();
    let duration = plan.vehicles[0].duration;
    // On the way home, where the path does not come back.
    let t = 0.97 * duration;
    // The clearance is the whole of d: a bar 0.9 d off the path (less its radius) is too close.
    let required = DEFAULT_CLEARANCE_M;
    for (offset, expect) in [
        (0.0, true),
        (0.6 * required, true),
        (0.9 * required, true),
        (3.0 * required, false),
    ] {
        let (a, b) = across(&plan, t, offset);
        design.bars.push(Bar {
            id: "intruder".into(),
            from: a.coords.into(),
            to: b.coords.into(),
            radius_m: 0.01,
        });
        let found: Vec<_> = check(&design, &plan, &plan.links)
            .into_iter()
            .filter(|v| v.code == Code::BarClearance && v.message.contains("intruder"))
            .collect();
        assert_eq!(
            found.len(),
            usize::from(expect),
            "offset {offset}: {found:?}"
        );
        if let Some(v) = found.first() {
            // The worst approach is reported: at least as close as the crossing made.
            let at = position(&plan, v.t.expect("a time"));
            let gap = |p: &Point3<f64>| {
                let s = ((p - a).dot(&(b - a)) / (b - a).norm_squared()).clamp(0.0, 1.0);
                (p - (a + (b - a) * s)).norm() - 0.01
            };
            assert!(
                gap(&at) < required && gap(&at) <= gap(&position(&plan, t)) + 0.05,
                "reported {} m from the bar, crossed {} m from it",
                gap(&at),
                gap(&position(&plan, t))
            );
        }
        design.bars.pop();
    }
}

#[test]
fn laid_rope_counts_from_when_it_is_laid() {
    let (design, plan) = planned();
    let duration = plan.vehicles[0].duration;
    // Well after the knot (the vehicle's own work near it is not an obstacle): on the way home.
    let t = 0.97 * duration;
    let (a, b) = across(&plan, t, 0.0);
    let mut links = plan.links.clone();
    let template = links.first().cloned().expect("a link");
    let rope = |t_done: f64| LinkPlan {
        id: "far->away".into(),
        from: "nowhere".into(),
        to: "else".into(),
        catenary: Some(CatenaryPlan {
            points: vec![a.coords.into(), b.coords.into()],
            ..template.catenary.clone().expect("a catenary")
        }),
        t_done: Some(t_done),
        ..template.clone()
    };
    links.push(rope(0.0));
    let hit = check(&design, &plan, &links);
    assert!(
        hit.iter()
            .any(|v| v.code == Code::RopeClearance && v.link.as_deref() == Some("far->away")),
        "{hit:?}"
    );
    links.pop();
    links.push(rope(duration + 1.0));
    let later = check(&design, &plan, &links);
    assert!(
        later.iter().all(|v| v.code != Code::RopeClearance),
        "rope laid after the flight counted: {later:?}"
    );
}

#[test]
fn going_below_the_ground_is_reported() {
    let (mut design, _) = planned();
    if let Some(v) = design.vehicles.first_mut() {
        v.home[2] = -0.5;
    }
    let plan = flyknot::plan(&design).expect("valid design");
    let ground: Vec<_> = plan
        .feasibility
        .violations
        .iter()
        .filter(|v| v.code == Code::GroundClearance)
        .collect();
    assert_eq!(ground.len(), 1, "{:?}", plan.feasibility.violations);
    let t = ground[0].t.expect("a time");
    assert!(
        position(&plan, t).z < 0.0,
        "reported where the vehicle is above the ground"
    );
}

/// A route ignores only the rope the vehicle works on (its own links, near its ends): another
/// link's rope there is an obstacle.
#[test]
fn only_the_vehicles_own_rope_near_its_work_is_no_obstacle() {
    let (design, _) = planned();
    let mut obstacles = clearance::Obstacles::new(&design, DEFAULT_CLEARANCE_M);
    // Two ropes laid at t = 1 s, 0.1 m and 0.2 m from p.
    let p = Point3::new(20.0, 20.0, 2.0);
    let ropes = [
        [[19.0, 20.1, 2.0], [21.0, 20.1, 2.0]],
        [[19.0, 19.8, 2.0], [21.0, 19.8, 2.0]],
    ];
    obstacles.index_ropes(ropes.iter().map(|r| r.as_slice()));
    obstacles.laid(0, 1.0);
    obstacles.laid(1, 1.0);
    let ends = [p];
    let own = |links: &'static [usize], radius| clearance::OwnWork {
        links,
        around: &ends,
        radius,
    };
    let at = |own: &clearance::OwnWork, t| obstacles.clearance_at(&p, t, own);
    assert!((at(&own(&[], 0.0), 2.0) - 0.1).abs() < 1e-12);
    // Before it is laid, no rope counts.
    assert_eq!(at(&own(&[], 0.0), 0.5), f64::INFINITY);
    // Link 0 is the vehicle's own work near p: link 1 is still there.
    assert!((at(&own(&[0], 1.0), 2.0) - 0.2).abs() < 1e-12);
    // Farther than the radius from the work, its own rope counts again.
    assert!((at(&own(&[0], 0.05), 2.0) - 0.1).abs() < 1e-12);
    let path = [p, Point3::new(20.0, 20.0, 2.5)];
    assert!(!obstacles.path_clear(&path, 2.0, &own(&[0], 1.0), 0.25));
    assert!(obstacles.path_clear(&path, 2.0, &own(&[0, 1], 1.0), 0.25));
    assert!(!obstacles.segment_clear([&path[0], &path[1]], 2.0, &own(&[0], 1.0), 0.25));
}
