//! Realisation of every library knot: the policies lay it out, the planner flies it, and the
//! flown path ties exactly the knot's P-data at any bar pose.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use common::single_knot;
use flyknot::check::feasibility::Code;
use flyknot::knot::library;
use flyknot::knot::pdata::PData;
use flyknot::knot::policy;
use flyknot::knot::topology::pdata_from_path;
use nalgebra::{Point3, Vector3};

/// Semicircle chord path (units of c) from hand-placed points: the standing part from
/// (0, -6) to S = (0, -1), then one arc per move, `true` = over.
fn chord_path(points: &[(f64, f64)], over: &[bool]) -> Vec<Point3<f64>> {
    let mut path = vec![Point3::new(0.0, -6.0, 0.0), Point3::new(0.0, -1.0, 0.0)];
    for (w, &up) in points.windows(2).zip(over) {
        let [(u0, v0), (u1, v1)] = [w[0], w[1]];
        let r = ((u1 - u0).powi(2) + (v1 - v0).powi(2)).sqrt() / 2.0;
        for i in 1..=32 {
            let phi = std::f64::consts::PI * f64::from(i) / 32.0;
            let s = (1.0 - phi.cos()) / 2.0;
            let h = r * phi.sin() * if up { 1.0 } else { -1.0 };
            path.push(Point3::new(u0 + s * (u1 - u0), v0 + s * (v1 - v0), h));
        }
    }
    path
}

#[test]
fn girth_hitch_topology() {
    // Wrap 1 over-then-under right of the standing part, across over the standing part, wrap 2
    // under-then-over on the left (the opposite sense), the end tucked under the crossing.
    let points = [
        (0.0, -1.0),
        (0.5, 1.0),
        (1.0, -1.0),
        (1.0, -2.0),
        (-1.0, -2.0),
        (-1.0, 1.0),
        (-0.5, -1.0),
        (-0.5, -3.0),
    ];
    let over = [true, false, true, true, false, true, false];
    let got = pdata_from_path(&chord_path(&points, &over), &policy::diagram_plane())
        .expect("a clean diagram");
    let girth = library::find("girth-hitch")
        .and_then(library::KnotType::pdata)
        .expect("in the library");
    assert_eq!(got, girth);
    let clove = library::find("clove-hitch")
        .and_then(library::KnotType::pdata)
        .expect("in the library");
    assert_ne!(girth, clove, "the second wrap runs in the opposite sense");
}

/// Bar directions and approach directions the knots are tied at: the paper's horizontal bar,
/// a bar along x, tilted bars, a vertical bar, and a climbing approach.
fn poses() -> Vec<(Vector3<f64>, Vector3<f64>)> {
    vec![
        (Vector3::new(0.0, -1.0, 0.0), Vector3::new(1.0, 0.0, 0.0)),
        (Vector3::new(1.0, 0.0, 0.0), Vector3::new(0.0, 1.0, 0.0)),
        (Vector3::new(1.0, 1.0, 1.0), Vector3::new(1.0, -1.0, 0.0)),
        (Vector3::new(0.0, 0.0, 1.0), Vector3::new(1.0, 0.0, 0.0)),
        (Vector3::new(0.0, 1.0, 0.3), Vector3::new(-1.0, 0.0, 0.4)),
    ]
}

fn tied_knots() -> impl Iterator<Item = &'static library::KnotType> {
    library::LIBRARY.iter().filter(|k| k.pdata().is_some())
}

/// Knots outside the library, given as custom P-data: under-first passes, a left-progressing
/// round turn, a triple turn, a mirrored half hitch and a munter followed by a round turn.
const CUSTOM: [&str; 7] = [
    "[[1],[0],[-1]]",
    "[[1,2],[0,0],[-1,2]]",
    "[[1,2,3,4],[0,0,0,0],[4,-3,2,-1]]",
    "[[1,2,3,4,5,6],[0,0,0,0,0,0],[1,-2,3,-4,5,-6]]",
    "[[1,2,3,4],[4,0,0,1],[-1,1,-2,2]]",
    "[[1,2,3,4,5,6,7],[4,0,0,1,0,0,0],[-1,2,-3,2,-1,4,-5]]",
    "[[1,2,3,4,5,6,7,8],[4,0,0,1,0,0,0,0],[-1,3,-4,2,-1,2,-5,6]]",
];

#[test]
fn custom_knots_are_realised_or_refused_never_mistied() {
    for text in CUSTOM {
        let pdata: PData = text.parse().expect("valid P-data");
        for (bar, approach) in poses() {
            let mut design = single_knot("custom", bar, approach, 6.0);
            design.knots[1].pdata = Some(pdata.rows().to_vec());
            let plan = flyknot::plan(&design).expect("valid design");
            let knot = &plan.knots[1];
            match flyknot::plan::knot_path(&plan.vehicles[0].trajectory, knot) {
                Some(path) => {
                    let plane = knot.plane.expect("plane");
                    assert_eq!(
                        pdata_from_path(&path, &plane).ok(),
                        Some(pdata.clone()),
                        "{text} at {bar:?}"
                    );
                    assert!(
                        plan.feasibility.ok,
                        "{text} at {bar:?}: {:?}",
                        plan.feasibility.violations
                    );
                }
                None => assert!(
                    plan.feasibility
                        .violations
                        .iter()
                        .any(|v| v.code == Code::KnotUnrealizable),
                    "{text}"
                ),
            }
        }
    }
}

#[test]
fn every_library_knot_is_laid_out_by_the_policies() {
    for k in tied_knots() {
        let pdata = k.pdata().expect("tied knots have P-data");
        let layout = policy::realize(&pdata).unwrap_or_else(|e| panic!("{}: {e}", k.name));
        assert_eq!(
            layout.visits.len(),
            pdata.cross_moves().len() + 1,
            "{}",
            k.name
        );
        assert_eq!(
            layout.visits.first().map(|v| v.region),
            Some(policy::Region::S)
        );
    }
}

#[test]
fn flown_knots_tie_their_pdata_at_every_pose() {
    let mut clove_refused = 0;
    for k in tied_knots() {
        let pdata = k.pdata().expect("tied knots have P-data");
        for (bar, approach) in poses() {
            let design = single_knot(k.name, bar, approach, 6.0);
            let plan = flyknot::plan(&design).expect("valid design");
            let what = format!("{} with bar {bar:?}, approach {approach:?}", k.name);
            // The clove hitch's tuck finds no join at some poses that keeps d and reads
            // alike in every tilted view (see `generic_views.rs`): the plan refuses it then,
            // though its path still ties the knot in its plane.
            let refused = k.name == "clove-hitch"
                && plan.feasibility.violations.iter().all(|v| {
                    v.code == Code::BarClearance
                        || (v.code == Code::KnotTopology
                            && v.message.contains("its diagram is not generic"))
                });
            clove_refused += usize::from(refused && !plan.feasibility.ok);
            assert!(
                plan.feasibility.ok || refused,
                "{what}: {:#?}",
                plan.feasibility.violations
            );
            let knot = &plan.knots[1];
            let plane = knot.plane.expect("plane");
            let path = flyknot::plan::knot_path(&plan.vehicles[0].trajectory, knot).expect("flown");
            let got = pdata_from_path(&path, &plane).expect("clean topology");
            assert_eq!(got, pdata, "{what}: the flown path itself ties the knot");
            assert!(
                (plane.e_bar - bar.normalize()).norm() < 1e-12,
                "{what}: e_bar along the bar"
            );
            assert!(
                plane.e_ad.dot(&plane.e_bar).abs() < 1e-12,
                "{what}: e_ad ⟂ e_bar"
            );
        }
    }
    assert!(
        clove_refused <= 1,
        "the clove hitch refused at {clove_refused} poses"
    );
}

#[test]
fn trajectories_are_continuous_up_to_acceleration() {
    for k in tied_knots() {
        for (bar, approach) in poses() {
            let plan =
                flyknot::plan(&single_knot(k.name, bar, approach, 6.0)).expect("valid design");
            for v in &plan.vehicles {
                let segs = &v.trajectory.segments;
                for (a, b) in segs.iter().zip(segs.iter().skip(1)) {
                    assert!((a.t_end - b.t_start).abs() < 1e-12, "pieces back to back");
                    let end = a.state_local(a.duration());
                    let start = b.state_local(0.0);
                    let what = format!("{} {:?}->{:?} at t = {}", k.name, a.kind, b.kind, a.t_end);
                    assert!(
                        (end.pos - start.pos).norm() < 1e-7,
                        "{what}: position jumps by {}",
                        (end.pos - start.pos).norm()
                    );
                    assert!(
                        (end.vel - start.vel).norm() < 1e-6,
                        "{what}: velocity jumps by {}",
                        (end.vel - start.vel).norm()
                    );
                    assert!(
                        (end.acc - start.acc).norm() < 1e-5,
                        "{what}: acceleration jumps by {}",
                        (end.acc - start.acc).norm()
                    );
                }
            }
        }
    }
}

#[test]
fn heading_rate_never_exceeds_the_slew_limit() {
    for k in tied_knots() {
        let plan = flyknot::plan(&single_knot(
            k.name,
            Vector3::new(0.0, -1.0, 0.0),
            Vector3::x(),
            6.0,
        ))
        .expect("valid design");
        for v in &plan.vehicles {
            let points = flyknot::output::export::setpoints(v, 50.0).expect("valid rate");
            for w in points.windows(2) {
                let [a, b] = [w[0], w[1]];
                assert!(
                    a.yaw_rate.abs() <= v.yaw_rate_max + 1e-12,
                    "{}: rate {}",
                    k.name,
                    a.yaw_rate
                );
                let turned = flyknot::motion::heading::wrap(b.yaw - a.yaw);
                assert!(
                    (turned - a.yaw_rate * (b.t - a.t)).abs() < 1e-9,
                    "{}: yaw is the integral of the rate",
                    k.name
                );
            }
        }
    }
}

#[test]
fn link_end_tensions_differ_by_rope_weight_times_height() {
    let mut design = single_knot(
        "munter-hitch",
        Vector3::new(0.0, -1.0, 0.0),
        Vector3::new(1.0, 0.0, 0.6),
        6.0,
    );
    design.ropes[0].links[0].length_m = 6.5;
    let plan = flyknot::plan(&design).expect("valid design");
    let w = design.rope.weight_per_m;
    for l in &plan.links {
        let c = l.catenary.as_ref().expect("a slack link has a catenary");
        let dz = c.points.last().expect("points")[2] - c.points[0][2];
        assert!(dz > 1.0, "the test link climbs");
        assert!(
            ((c.tension_to - c.tension_from) - w * dz).abs() < 1e-12 * c.tension_to,
            "{} vs {}",
            c.tension_to - c.tension_from,
            w * dz
        );
    }
}

#[test]
fn hanging_loop_is_reported_not_flown() {
    // Passage 3 crosses passage 2 with no bar contact in between: through its own free rope.
    let pdata: PData = "[[1,2,3],[0,3,2],[1,1,-2]]".parse().expect("valid P-data");
    let err = policy::realize(&pdata).expect_err("not realisable");
    assert!(
        matches!(err, policy::RealizeError::HangingLoop { .. }),
        "{err}"
    );
    let mut design = single_knot("custom", Vector3::new(0.0, -1.0, 0.0), Vector3::x(), 6.0);
    design.knots[1].pdata = Some(pdata.rows().to_vec());
    let plan = flyknot::plan(&design).expect("valid design");
    let v = plan
        .feasibility
        .violations
        .iter()
        .find(|v| v.code == Code::KnotUnrealizable)
        .expect("reported");
    assert!(v.message.contains("hanging loop"), "{}", v.message);
    assert_eq!(v.knot.as_deref(), Some("k1"));
}
