//! The knot model's Jacobian, the learning loop on the simulated plant, and bad inputs (§IV).

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use flyknot::Design;
use flyknot::rope::learning::{
    self, DEFAULT_STEP, LearningError, Measurement, Plant, jacobian, simulate,
};
use flyknot::rope::model::{ModelError, ModelParams, Trial};

fn munter() -> Design {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../designs/munter-hitch-experiment.json"
    );
    let text = std::fs::read_to_string(path).expect("the experiment design is in the repository");
    Design::from_json(&text).expect("the experiment design is valid")
}

fn clove() -> Design {
    let mut d = munter();
    d.knots[1].kind = "clove-hitch".into();
    d
}

/// ∂q/∂α_j by a five-point stencil with a step ten times the learner's: an independent
/// estimate, accurate to O(h⁴).
fn five_point(
    design: &Design,
    alpha: [f64; 3],
    params: &ModelParams,
    steps: usize,
    j: usize,
) -> [f64; 2] {
    let h = if j == 0 { 1e-3 } else { 1e-3 * alpha[j] };
    let q = |k: f64| {
        let mut a = alpha;
        a[j] += k * h;
        Trial::plan(design, "k1", Some(a))
            .and_then(|t| t.run(params, steps))
            .expect("the model runs")
            .error()
    };
    let (m2, m1, p1, p2) = (q(-2.0), q(-1.0), q(1.0), q(2.0));
    [0, 1].map(|i| (m2[i] - 8.0 * m1[i] + 8.0 * p1[i] - p2[i]) / (12.0 * h))
}

#[test]
fn jacobian_agrees_with_finite_differences_and_physics() {
    let design = munter();
    let params = ModelParams::of(&design.rope);
    for alpha in [[0.0, 0.21, 0.21], [0.03, 0.3, 0.25], [-0.05, 0.18, 0.4]] {
        let j = jacobian(&design, "k1", alpha, &params).expect("J exists");
        let steps = Trial::plan(&design, "k1", Some(alpha))
            .unwrap()
            .steps(&params);
        for col in 0..3 {
            let fd = five_point(&design, alpha, &params, steps, col);
            for (row, (jr, b)) in j.matrix.iter().zip(fd).enumerate() {
                let a = jr[col];
                assert!(
                    (a - b).abs() <= 1e-3 * b.abs() + 1e-6,
                    "alpha {alpha:?}: J[{row}][{col}] = {a}, five-point {b}"
                );
            }
        }
        let [[_, dl1, dl2], [dy0, dy1, dy2]] = j.matrix;
        // Pulling harder on either side draws rope out of the link: it gets shorter.
        assert!(dl1 < 0.0 && dl2 < 0.0, "{:?}", j.matrix);
        // Moving N right, or pulling harder on the right, moves the knot right.
        assert!(dy0 > 0.0, "{:?}", j.matrix);
        assert!(dy2 > dy1, "{:?}", j.matrix);
        assert!(j.correction().is_some(), "J has full row rank");
    }
}

#[test]
fn harder_pull_shortens_the_link_and_winding_locks_it() {
    let design = munter();
    let params = ModelParams::of(&design.rope);
    let t = Trial::plan(&design, "k1", None).unwrap();
    let steps = t.steps(&params);
    // At the design tension the model keeps the design length (within a centimetre).
    let nominal = t.run(&params, steps).unwrap();
    assert!(nominal.length_error_m.abs() < 0.01, "{nominal:?}");
    let lengths: Vec<f64> = [0.1, 0.2, 0.3, 0.5]
        .iter()
        .map(|&f| {
            Trial::plan(&design, "k1", Some([0.0, f, f]))
                .unwrap()
                .run(&params, steps)
                .unwrap()
                .length_m
        })
        .collect();
    assert!(lengths.windows(2).all(|w| w[1] < w[0]), "{lengths:?}");
    // More friction: the knot locks sooner, so extra rope in the link stays there.
    let slack = ModelParams {
        payout_overrun_m: 0.2,
        ..params
    };
    let grippy = ModelParams {
        static_friction: 2.0 * slack.static_friction,
        dynamic_friction: 2.0 * slack.dynamic_friction,
        ..slack
    };
    let kept = |p: &ModelParams| t.run(p, t.steps(p)).unwrap().length_error_m;
    assert!(
        kept(&grippy) > kept(&slack),
        "{} vs {}",
        kept(&grippy),
        kept(&slack)
    );
}

fn assert_learns(design: &Design, name: &str) {
    let plant = Plant::default();
    assert_ne!(
        plant.params(&design.rope),
        ModelParams::of(&design.rope),
        "the plant differs from the learner's model"
    );
    let sim = simulate(design, "k1", 5, DEFAULT_STEP, &plant).expect("the simulation runs");
    let errors: Vec<(f64, f64)> = sim
        .iterations
        .iter()
        .map(|i| (i.length_error, i.lateral_error))
        .collect();
    println!("{name}: {errors:?}");
    assert!(sim.diverged.is_none(), "{name}: {:?}", sim.diverged);
    assert_eq!(sim.iterations.len(), 5);
    let (l0, y0) = errors[0];
    assert!(
        (0.15..0.22).contains(&l0),
        "{name}: the first error is at the paper's scale: {l0}"
    );
    assert!(
        y0.abs() > 0.01,
        "{name}: the first lateral error needs correcting: {y0}"
    );
    // Within four iterations the length error is below 2 cm and the lateral below 1 cm, and
    // they stay there.
    let first_good = errors
        .iter()
        .position(|(l, y)| l.abs() < 0.02 && y.abs() < 0.01)
        .expect("converges");
    assert!(first_good <= 4, "{name}: {errors:?}");
    assert!(
        errors[first_good..]
            .iter()
            .all(|(l, y)| l.abs() < 0.02 && y.abs() < 0.01)
    );
    // The forces grew (the link was too long) and stayed within the vehicle's limits.
    let last = sim.iterations.last().unwrap().alpha;
    assert!(last[1] > sim.iterations[0].alpha[1] && last[2] > sim.iterations[0].alpha[2]);
    assert!(last[1] <= 8.2 && last[2] <= 8.2);
}

#[test]
fn munter_hitch_learns_on_the_plant() {
    assert_learns(&munter(), "munter");
}

#[test]
fn clove_hitch_learns_on_the_plant() {
    assert_learns(&clove(), "clove");
}

/// A step three times too large overshoots; the run halves it, learns again from its best
/// trial, and converges, each trial saying the step it was learned with.
#[test]
fn too_large_a_step_is_halved_and_the_learning_converges() {
    let sim = simulate(&munter(), "k1", 8, 3.0, &Plant::default()).expect("runs");
    assert!(sim.diverged.is_none(), "{:?}", sim.diverged);
    let norm = |i: &learning::Iteration| i.length_error.hypot(i.lateral_error);
    let it = &sim.iterations;
    // The step only ever halves, and only after a trial worse than every one before it.
    let mut halvings = 0;
    for i in 1..it.len() - 1 {
        let (Some(before), Some(after)) = (it[i].step, it[i + 1].step) else {
            panic!("steps recorded: {it:?}");
        };
        if after < before {
            halvings += 1;
            assert_eq!(after, before / 2.0, "{it:?}");
            assert!(
                (0..i).all(|j| norm(&it[i]) > norm(&it[j])),
                "trial {i} halved the step: {it:?}"
            );
        } else {
            assert_eq!(after, before, "{it:?}");
        }
    }
    assert!(halvings > 0, "the step 3 overshoots: {it:?}");
    let last = it.last().expect("trials");
    assert!(
        last.length_error.abs() < 0.02 && last.lateral_error.abs() < 0.01,
        "{it:?}"
    );
}

#[test]
fn a_step_records_history_that_survives_the_document() {
    let mut design = munter();
    let measured = Measurement {
        length_error_m: 0.18,
        lateral_error_m: -0.02,
    };
    let o = learning::step(&design, "k1", measured, DEFAULT_STEP).unwrap();
    // Too long a link: pull harder; the knot too far left: move N right.
    assert!(o.alpha_after[1] > o.alpha_before[1] && o.alpha_after[2] > o.alpha_before[2]);
    assert!(o.alpha_after[0] > o.alpha_before[0]);
    assert!(
        o.predicted.norm() < 0.25 * measured.norm(),
        "{:?}",
        o.predicted
    );
    assert_eq!(o.error_growth, None);
    learning::apply(&mut design, &o).unwrap();
    let text = design.to_json_pretty();
    let back = Design::from_json(&text).expect("the learned design is valid");
    assert_eq!(back, design);
    let k = &back.knots[1];
    assert_eq!(k.alpha, Some(o.alpha_after));
    assert_eq!(k.learning.as_deref(), Some(&[o.record()][..]));
    // The next step starts from the learned parameters and compares with the history.
    let worse = Measurement {
        length_error_m: 0.3,
        lateral_error_m: 0.0,
    };
    let o2 = learning::step(&back, "k1", worse, DEFAULT_STEP).unwrap();
    assert_eq!(o2.alpha_before, o.alpha_after);
    assert!(o2.error_growth.unwrap() > 1.0);
}

#[test]
fn a_bad_history_is_refused_with_its_path() {
    let mut design = munter();
    design.knots[1].learning = Some(vec![flyknot::design::LearningRecord {
        length_error_m: f64::NAN,
        lateral_error_m: 0.0,
        step: 0.0,
        alpha_before: [0.0, 0.2, 0.2],
        alpha_after: [0.0, -0.1, 0.2],
    }]);
    let errs = design.validate().unwrap_err().0;
    let paths: Vec<&str> = errs.iter().map(|e| e.path.as_str()).collect();
    assert_eq!(
        paths,
        [
            "knots[1].learning[0].length_error_m",
            "knots[1].learning[0].step",
            "knots[1].learning[0].alpha_after[1]"
        ]
    );
}

#[test]
fn bad_inputs_are_clear_errors() {
    let design = munter();
    let ok = Measurement {
        length_error_m: 0.1,
        lateral_error_m: 0.0,
    };
    let step = |knot: &str, m: Measurement, s: f64| learning::step(&design, knot, m, s);
    assert!(
        matches!(step("k9", ok, 1.0), Err(LearningError::Model(ModelError::UnknownKnot(k))) if k == "k9")
    );
    let anchor = step("k0", ok, 1.0).unwrap_err();
    assert!(matches!(
        anchor,
        LearningError::Model(ModelError::NotCovered { .. })
    ));
    assert!(anchor.to_string().contains("anchor"), "{anchor}");
    for bad in [f64::NAN, f64::INFINITY, 6.5, -7.0] {
        let m = Measurement {
            length_error_m: bad,
            lateral_error_m: 0.0,
        };
        assert!(
            matches!(
                step("k1", m, 1.0),
                Err(LearningError::Measurement {
                    what: "length error",
                    ..
                })
            ),
            "{bad}"
        );
        let m = Measurement {
            length_error_m: 0.0,
            lateral_error_m: bad,
        };
        assert!(
            matches!(
                step("k1", m, 1.0),
                Err(LearningError::Measurement {
                    what: "lateral error",
                    ..
                })
            ),
            "{bad}"
        );
    }
    for bad in [0.0, -1.0, 4.5, f64::NAN] {
        assert!(
            matches!(step("k1", ok, bad), Err(LearningError::Step(_))),
            "{bad}"
        );
    }
    assert!(matches!(
        simulate(&design, "k1", 0, 1.0, &Plant::default()),
        Err(LearningError::NoIterations)
    ));
    // A vehicle with 5 mN of thrust above hover cannot pull the rope; one that cannot even
    // hover cannot fly the knot at all.
    let mut weak = munter();
    weak.vehicles[0].thrust_max_n = weak.vehicles[0].mass_kg * 9.81 + 0.005;
    assert!(matches!(
        learning::step(&weak, "k1", ok, 1.0),
        Err(LearningError::NoForceMargin { .. })
    ));
    weak.vehicles[0].thrust_max_n = 5.0;
    let grounded = learning::step(&weak, "k1", ok, 1.0).unwrap_err();
    assert!(
        grounded
            .to_string()
            .contains("could not be laid out or flown"),
        "{grounded}"
    );
}

/// The paper's §V-C experiment in silico: learning on the simulated rope brings the knot's
/// error from 3 cm to a few millimetres. The rope responds to α0 about four times more than
/// the knot model says, so the default step overshoots and is halved on the way.
#[test]
fn the_papers_experiment_learns_on_the_simulated_rope() {
    let sim = learning::simulate_on_rope(
        &munter(),
        "k1",
        6,
        DEFAULT_STEP,
        &flyknot::rope::sim::SimParams::default(),
    )
    .expect("runs");
    assert!(sim.diverged.is_none(), "{:?}", sim.diverged);
    let norm = |i: &learning::Iteration| i.length_error.hypot(i.lateral_error);
    let (first, last) = (
        &sim.iterations[0],
        &sim.iterations[sim.iterations.len() - 1],
    );
    assert!(norm(first) > 0.02, "{first:?}");
    assert!(
        norm(last) < 0.01 && norm(last) < norm(first) / 3.0,
        "{:?}",
        sim.iterations
    );
    assert!(
        sim.iterations
            .iter()
            .any(|i| i.step.is_some_and(|s| s < DEFAULT_STEP)),
        "{:?}",
        sim.iterations
    );
}
