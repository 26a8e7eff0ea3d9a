//! The rope simulation on knots laid by their plans (issue 10; see `flyknot::rope::sim`):
//! what it already gets right, so that it does not regress. A round turn and a half hitch
//! settle with exactly their P-data, each link hanging as its catenary within 1 cm of rope;
//! a knot on a nearly frictionless rope slips and is reported.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

use flyknot::Design;
use flyknot::check::feasibility::{Code, Violation};
use flyknot::plan::Plan;
use flyknot::rope::sim::{KnotProgress, PROGRESS_STEP_S, SimParams, Simulation, simulate};
use nalgebra::{Point3, Vector3};

/// The simulation's verdict `code` naming knot k1, if any.
fn verdict(sim: &Simulation, code: Code) -> Option<&Violation> {
    sim.feasibility
        .violations
        .iter()
        .find(|v| v.code == code && v.knot.as_deref() == Some("k1"))
}

/// A `kind` knot on a bar along `bar_dir`, its 2.5 m link arriving along `approach`
/// ([`common::single_knot`]), planned and simulated with the default constants.
fn simulated(
    kind: &str,
    bar_dir: Vector3<f64>,
    approach: Vector3<f64>,
) -> (Design, Plan, Simulation) {
    let design = common::single_knot(kind, bar_dir, approach, 2.5);
    let plan = flyknot::plan(&design).expect("plans");
    let sim = simulate(&design, &plan, &SimParams::default()).expect("simulates");
    (design, plan, sim)
}

/// The P-data rows of `kind` as the settled rope reads them, as the design has them, and the
/// knot's progress while it was laid.
fn settled(kind: &str) -> ([Vec<i64>; 3], [Vec<i64>; 3], KnotProgress) {
    let (design, plan, sim) = simulated(
        kind,
        Vector3::new(0.0, 1.0, 0.0),
        Vector3::new(1.0, 0.0, -0.2),
    );
    assert!(sim.settled, "{kind} settles");
    // A link 0.5 % longer than its span: its sag moves by a third for each centimetre of rope
    // the spool pays out more or less while the knot is tied. The link hangs as a catenary of
    // its designed length within 1 cm of rope: its sag lies between those of the catenaries
    // 1 cm shorter and 1 cm longer.
    let link = &sim.links[0];
    let planned = plan.links[0].catenary.as_ref().expect("a catenary");
    let (a, b) = (planned.points[0], planned.points[planned.points.len() - 1]);
    let sag_of = |length: f64| {
        flyknot::rope::catenary::between(
            &Point3::from(a),
            &Point3::from(b),
            length,
            design.rope.weight_per_m,
        )
        .expect("a catenary")
        .catenary
        .sag
    };
    let length = design.ropes[0].links[0].length_m;
    let (lo, hi) = (sag_of(length - 0.01), sag_of(length + 0.01));
    assert!(
        (lo..=hi).contains(&link.sag_m),
        "{kind}: sag {} outside [{lo}, {hi}] (designed {})",
        link.sag_m,
        planned.sag
    );
    let knot = sim.knots.iter().find(|k| k.id == "k1").expect("k1");
    let got = knot.pdata.as_ref().expect("read back").rows();
    let design_rows = plan.knots[1].pdata.as_ref().expect("P-data").rows();
    let progress = knot.progress.clone().expect("a tied knot's progress");
    // Its progress reads from its first cross arc on, and the rope has all of it by the
    // time the last arc ends at the latest.
    let [start, end] = plan.knots[1].window.expect("a window");
    if let Some(at) = progress.at_s {
        assert!(
            at >= start && at <= end + PROGRESS_STEP_S,
            "{kind}: {progress:?}"
        );
    }
    (got, design_rows, progress)
}

/// The round turn and the half hitch settle with their P-data: the rope had all of it while
/// the knot was tied and never lost it.
#[test]
fn a_round_turn_and_a_half_hitch_settle_with_their_p_data() {
    for kind in ["round-turn", "half-hitch"] {
        let (got, want, progress) = settled(kind);
        assert_eq!(got, want, "{kind}");
        assert_eq!(progress.columns, want[0].len(), "{kind}: {progress:?}");
        assert_eq!(progress.of, want[0].len(), "{kind}");
        assert_eq!(progress.lost_at_s, None, "{kind}: {progress:?}");
    }
}

/// The paper's experiment tied with a nearly frictionless rope (μ 0.02 static, 0.01 dynamic):
/// the knot cannot hold its link and slides along its bar, and the simulation says so
/// (`knot-slips`, naming it).
#[test]
fn a_knot_on_a_nearly_frictionless_rope_slips_and_is_reported() {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../designs/munter-hitch-experiment.json"),
    )
    .expect("the example");
    let mut slippery = flyknot::Design::from_json(&text).expect("a design");
    slippery.rope.static_friction = 0.02;
    slippery.rope.dynamic_friction = 0.01;
    let plan = flyknot::plan(&slippery).expect("plans");
    let sim = simulate(&slippery, &plan, &SimParams::default()).expect("simulates");
    let knot = sim.knots.iter().find(|k| k.id == "k1").expect("k1");
    let reported = verdict(&sim, Code::KnotSlips).is_some();
    assert!(
        knot.slip_m
            .is_some_and(|s| s > flyknot::rope::sim::SLIP_LIMIT_M)
            && reported,
        "{:?}",
        knot.slip_m
    );
    // Whether it kept its P-data while sliding (its crossings on themselves held: since they
    // are solved with the chain it does) or came undone, its verdict follows its progress.
    let progress = knot.progress.as_ref().expect("progress");
    let not_formed = verdict(&sim, Code::KnotNotFormed);
    match progress.lost_at_s {
        Some(lost) => assert!(
            progress.at_s.is_some_and(|at| lost > at)
                && not_formed.is_some_and(|v| v.message.ends_with(&progress.describe())),
            "{progress:?}: {not_formed:?}"
        ),
        None => assert_eq!(
            not_formed.is_none(),
            knot.formed,
            "{progress:?}: {not_formed:?}"
        ),
    }
}

/// Every library knot, laid by its plan at a bar pose off the axes: its link is reported, and
/// its progress is consistent with its verdict. A knot that settles formed had all of its
/// P-data and kept it; one that does not either never had all of it or lost it, and its
/// verdict says which.
#[test]
fn every_library_knots_progress_agrees_with_its_verdict() {
    for kind in flyknot::knot::library::LIBRARY
        .iter()
        .filter(|k| k.pdata().is_some())
        .map(|k| k.name)
    {
        let (_, plan, sim) = simulated(
            kind,
            Vector3::new(0.3, 1.0, 0.2),
            Vector3::new(1.0, 0.2, -0.2),
        );
        // Its link is reported, whether the knot's rope stayed on its bar or not.
        let ids = |ids: Vec<&String>| ids.into_iter().cloned().collect::<Vec<_>>();
        assert_eq!(
            ids(sim.links.iter().map(|l| &l.id).collect()),
            ids(plan.links.iter().map(|l| &l.id).collect()),
            "{kind}"
        );
        assert!(
            sim.links
                .iter()
                .all(|l| l.sag_m.is_finite() && l.sag_m >= 0.0 && l.length_m > 0.0),
            "{kind}: {:?}",
            sim.links
        );
        let knot = sim.knots.iter().find(|k| k.id == "k1").expect("k1");
        let progress = knot.progress.as_ref().expect("progress");
        assert!(progress.columns <= progress.of, "{kind}: {progress:?}");
        assert_eq!(
            progress.of,
            plan.knots[1].pdata.as_ref().expect("P-data").len(),
            "{kind}"
        );
        if knot.formed {
            assert_eq!(progress.columns, progress.of, "{kind}: {progress:?}");
            assert_eq!(progress.lost_at_s, None, "{kind}: {progress:?}");
        } else {
            assert!(
                progress.columns < progress.of || progress.lost_at_s.is_some(),
                "{kind}: not formed, yet {progress:?}"
            );
            let not_formed = verdict(&sim, Code::KnotNotFormed);
            assert!(
                not_formed.is_some_and(|v| v.message.ends_with(&progress.describe())),
                "{kind}: {not_formed:?}"
            );
        }
    }
}
