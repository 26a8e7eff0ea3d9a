use super::*;

const G: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

fn limits() -> InputLimits {
    InputLimits {
        thrust_min: 5.0,
        thrust_max: 25.0,
        body_rate_max: 20.0,
        min_time_section: 0.02,
    }
}

/// Deterministic xorshift generator for reproducible random cases.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn vec(&mut self, s: f64) -> Vector3<f64> {
        Vector3::new(self.range(-s, s), self.range(-s, s), self.range(-s, s))
    }
    fn state(&mut self) -> State {
        State {
            pos: self.vec(2.0),
            vel: self.vec(2.0),
            acc: self.vec(3.0),
        }
    }
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * b.abs().max(1.0)
}

/// Checks a verdict against dense sampling of thrust and body rate.
fn assert_consistent_with_sampling(p: &Primitive, l: &InputLimits, verdict: InputFeasibility) {
    let n = 20_000;
    let (mut f_lo, mut f_hi, mut w_hi) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
    for k in 0..=n {
        let t = p.duration() * k as f64 / n as f64;
        let f = p.thrust(t, &G);
        f_lo = f_lo.min(f);
        f_hi = f_hi.max(f);
        let w = p.body_rate(t, &G);
        if w.is_finite() {
            w_hi = w_hi.max(w);
        }
    }
    let msg = format!("verdict {verdict:?}: sampled thrust [{f_lo}, {f_hi}], rate {w_hi}");
    match verdict {
        InputFeasibility::Feasible => {
            assert!(
                f_lo >= l.thrust_min && f_hi <= l.thrust_max && w_hi <= l.body_rate_max,
                "{msg}"
            )
        }
        InputFeasibility::InfeasibleThrustHigh => assert!(f_hi > l.thrust_max - 1e-9, "{msg}"),
        InputFeasibility::InfeasibleThrustLow => assert!(f_lo < l.thrust_min + 1e-9, "{msg}"),
        InputFeasibility::InfeasibleBodyRate => assert!(w_hi > l.body_rate_max - 1e-9, "{msg}"),
        InputFeasibility::Indeterminable => {}
    }
}

#[test]
fn rest_to_rest_matches_textbook_minimum_jerk() {
    let p0 = Vector3::new(0.3, -1.0, 2.0);
    let pf = Vector3::new(1.3, 0.5, 1.0);
    let t_end = 1.7;
    let prim = Primitive::generate(
        &State::at_rest(p0),
        &Goal::state(&State::at_rest(pf)),
        t_end,
    )
    .unwrap();
    for k in 0..=100 {
        let t = t_end * k as f64 / 100.0;
        let tau = t / t_end;
        let s = 10.0 * tau.powi(3) - 15.0 * tau.powi(4) + 6.0 * tau.powi(5);
        let want = p0 + (pf - p0) * s;
        assert!((prim.position(t) - want).norm() < 1e-12, "t = {t}");
    }
    // Known cost: 720 d² / T⁶ per axis.
    let want_cost = 720.0 * (pf - p0).norm_squared() / t_end.powi(6);
    assert!(close(prim.cost(), want_cost, 1e-12));
}

#[test]
fn all_components_free_is_constant_acceleration() {
    let start = State {
        pos: Vector3::new(1.0, 2.0, 3.0),
        vel: Vector3::new(0.5, -0.5, 0.1),
        acc: Vector3::new(0.2, 0.0, -1.0),
    };
    let prim = Primitive::generate(&start, &Goal::free(), 2.0).unwrap();
    for a in prim.axes() {
        assert_eq!((a.alpha, a.beta, a.gamma), (0.0, 0.0, 0.0));
    }
    assert_eq!(prim.cost(), 0.0);
    let t = 1.5;
    let want = start.pos + start.vel * t + start.acc * (t * t / 2.0);
    assert!((prim.position(t) - want).norm() < 1e-14);
    assert_eq!(prim.jerk(t), Vector3::zeros());
    // Degenerate polynomials everywhere: checks must still work.
    let v = prim.check_input_feasibility(&limits(), &G);
    assert_eq!(v, InputFeasibility::Feasible);
    assert_consistent_with_sampling(&prim, &limits(), v);
    let speed = prim.max_speed();
    // |v|² is a convex quadratic here: the maximum is at an end.
    assert!(close(
        speed,
        prim.velocity(2.0).norm().max(start.vel.norm()),
        1e-12
    ));
}

#[test]
fn only_acceleration_fixed_gives_linear_acceleration() {
    let start = State::at_rest(Vector3::zeros());
    let af = Vector3::new(1.0, -2.0, 0.5);
    let prim = Primitive::generate(&start, &Goal::acceleration(af), 0.5).unwrap();
    for (a, &want) in prim.axes().iter().zip(af.iter()) {
        assert_eq!((a.alpha, a.beta), (0.0, 0.0));
        assert!(close(a.gamma, want / 0.5, 1e-15));
    }
    assert!((prim.acceleration(0.5) - af).norm() < 1e-14);
    let v = prim.check_input_feasibility(&limits(), &G);
    assert_consistent_with_sampling(&prim, &limits(), v);
    assert_eq!(v, InputFeasibility::Feasible);
}

#[test]
fn every_goal_combination_meets_constraints_and_optimality() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for mask in 0..8u32 {
        for _ in 0..20 {
            let start = rng.state();
            let end = rng.state();
            let t_end = rng.range(0.3, 3.0);
            let goal = Goal {
                pos: if mask & 1 != 0 {
                    Goal::state(&end).pos
                } else {
                    [None; 3]
                },
                vel: if mask & 2 != 0 {
                    Goal::state(&end).vel
                } else {
                    [None; 3]
                },
                acc: if mask & 4 != 0 {
                    Goal::state(&end).acc
                } else {
                    [None; 3]
                },
            };
            let prim = Primitive::generate(&start, &goal, t_end).unwrap();
            let at_end = prim.state(t_end);
            let at_start = prim.state(0.0);
            assert!((at_start.pos - start.pos).norm() < 1e-12);
            assert!((at_start.vel - start.vel).norm() < 1e-12);
            assert!((at_start.acc - start.acc).norm() < 1e-12);
            for (i, a) in prim.axes().iter().enumerate() {
                let scale = 1e-9 * (1.0 + a.alpha.abs() + a.beta.abs() + a.gamma.abs());
                if mask & 1 != 0 {
                    assert!((at_end.pos[i] - end.pos[i]).abs() < scale);
                } else {
                    assert_eq!(a.alpha, 0.0, "free position needs alpha = 0");
                }
                if mask & 2 != 0 {
                    assert!((at_end.vel[i] - end.vel[i]).abs() < scale);
                } else {
                    assert!(
                        a.snap(t_end).abs() < scale,
                        "free velocity needs snap(T) = 0"
                    );
                }
                if mask & 4 != 0 {
                    assert!((at_end.acc[i] - end.acc[i]).abs() < scale);
                } else {
                    assert!(
                        a.jerk(t_end).abs() < scale,
                        "free acceleration needs jerk(T) = 0"
                    );
                }
            }
        }
    }
}

#[test]
fn errors_name_the_field() {
    let s = State::at_rest(Vector3::zeros());
    let g = Goal::position(Vector3::new(1.0, 0.0, 0.0));
    assert_eq!(
        Primitive::generate(&s, &g, 0.0),
        Err(PrimitiveError::NonPositiveDuration { duration: 0.0 })
    );
    assert!(matches!(
        Primitive::generate(&s, &g, -1.0),
        Err(PrimitiveError::NonPositiveDuration { .. })
    ));
    assert!(matches!(
        Primitive::generate(&s, &g, f64::NAN),
        Err(PrimitiveError::NonFinite {
            field: "duration",
            ..
        })
    ));
    assert!(matches!(
        Primitive::generate(&s, &g, f64::INFINITY),
        Err(PrimitiveError::NonFinite {
            field: "duration",
            ..
        })
    ));
    let mut bad = s;
    bad.vel.y = f64::NAN;
    let err = Primitive::generate(&bad, &g, 1.0).unwrap_err();
    assert!(matches!(
        err,
        PrimitiveError::NonFinite {
            field: "start.vel.y",
            ..
        }
    ));
    assert!(err.to_string().contains("start.vel.y"));
    let mut bad_goal = g;
    bad_goal.acc[2] = Some(f64::NEG_INFINITY);
    assert!(matches!(
        Primitive::generate(&s, &bad_goal, 1.0),
        Err(PrimitiveError::NonFinite {
            field: "goal.acc.z",
            ..
        })
    ));
    // Free components may hold anything: `None` is never read.
    assert!(Primitive::generate(&s, &Goal::free(), 1e-3).is_ok());
    assert!(matches!(
        Primitive::generate(&s, &g, 1e-70),
        Err(PrimitiveError::Overflow { axis: 0, .. })
    ));
}

#[test]
fn cost_matches_numeric_quadrature() {
    let mut rng = Rng(12345);
    for _ in 0..20 {
        let t_end = rng.range(0.5, 2.5);
        let prim = Primitive::generate(&rng.state(), &Goal::state(&rng.state()), t_end).unwrap();
        // Composite 3-point Gauss-Legendre, exact for the quartic integrand.
        let n = 10;
        let h = t_end / n as f64;
        let nodes = [
            (-(0.6f64.sqrt()), 5.0 / 9.0),
            (0.0, 8.0 / 9.0),
            (0.6f64.sqrt(), 5.0 / 9.0),
        ];
        let mut sum = 0.0;
        for k in 0..n {
            let mid = (k as f64 + 0.5) * h;
            for (x, w) in nodes {
                sum += w * prim.jerk(mid + 0.5 * h * x).norm_squared();
            }
        }
        let numeric = sum * 0.5 * h / t_end;
        assert!(
            close(prim.cost(), numeric, 1e-10),
            "{} vs {numeric}",
            prim.cost()
        );
    }
}

#[test]
fn speed_within_agrees_with_the_exact_maximum() {
    let mut rng = Rng(4242);
    for i in 0..200 {
        let t_end = rng.range(0.3, 3.0);
        let goal = if i % 3 == 0 {
            Goal::state(&rng.state())
        } else {
            Goal::position(rng.vec(2.0))
        };
        let prim = Primitive::generate(&rng.state(), &goal, t_end).unwrap();
        let exact = prim.max_speed();
        for factor in [0.5, 0.9, 0.999, 1.001, 1.1, 2.0] {
            assert_eq!(
                prim.speed_within(exact * factor),
                factor > 1.0,
                "case {i}: max {exact}, limit factor {factor}"
            );
        }
    }
}

#[test]
fn max_speed_matches_dense_sampling() {
    let mut rng = Rng(777);
    for i in 0..40 {
        let t_end = rng.range(0.3, 3.0);
        let goal = if i % 2 == 0 {
            Goal::state(&rng.state())
        } else {
            Goal::position(rng.vec(2.0))
        };
        let prim = Primitive::generate(&rng.state(), &goal, t_end).unwrap();
        let exact = prim.max_speed();
        let n = 20_000;
        let sampled = (0..=n)
            .map(|k| prim.velocity(t_end * k as f64 / n as f64).norm())
            .fold(0.0, f64::max);
        assert!(exact >= sampled - 1e-12, "{exact} < {sampled}");
        assert!(
            exact <= sampled * (1.0 + 1e-6) + 1e-9,
            "{exact} >> {sampled}"
        );
    }
}

#[test]
fn min_distance_to_line_matches_dense_sampling() {
    let mut rng = Rng(9191);
    for i in 0..40 {
        let t_end = rng.range(0.3, 3.0);
        let prim = Primitive::generate(&rng.state(), &Goal::state(&rng.state()), t_end).unwrap();
        let point = rng.vec(1.5);
        // Any length: the direction is normalised.
        let direction = rng.vec(1.0) * if i % 2 == 0 { 1.0 } else { 30.0 };
        let exact = prim.min_distance_to_line(&point, &direction);
        let e = direction.normalize();
        let n = 20_000;
        let sampled = (0..=n)
            .map(|k| {
                let d = prim.position(t_end * k as f64 / n as f64) - point;
                (d - e * d.dot(&e)).norm()
            })
            .fold(f64::INFINITY, f64::min);
        assert!(exact <= sampled + 1e-12, "case {i}: {exact} > {sampled}");
        assert!(exact >= sampled - 1e-6, "case {i}: {exact} << {sampled}");
    }
    let prim = Primitive::generate(&rng.state(), &Goal::state(&rng.state()), 1.0).unwrap();
    assert!(
        prim.min_distance_to_line(&Vector3::zeros(), &Vector3::zeros())
            .is_nan()
    );
}

#[test]
fn changing_duration_gives_fresh_verdicts() {
    // The stale-cache pitfall: extrema computed for one duration reused for
    // another. Regenerate the same boundary problem with many durations.
    let mut rng = Rng(4242);
    let l = limits();
    let mut seen = [0usize; 5];
    for _ in 0..15 {
        let start = rng.state();
        let goal = Goal::state(&rng.state());
        for k in 0..12 {
            let t_end = 0.4 + 0.25 * k as f64;
            let prim = Primitive::generate(&start, &goal, t_end).unwrap();
            let v = prim.check_input_feasibility(&l, &G);
            seen[v.code() as usize] += 1;
            assert_consistent_with_sampling(&prim, &l, v);
            // Idempotent and independent of earlier calls.
            assert_eq!(v, prim.check_input_feasibility(&l, &G));
        }
    }
    assert!(seen[0] > 0 && seen[2] + seen[3] + seen[4] > 0, "{seen:?}");
}

#[test]
fn random_verdicts_agree_with_sampling() {
    let mut rng = Rng(99);
    let l = limits();
    for i in 0..200 {
        let t_end = rng.range(0.4, 3.0);
        let goal = match i % 4 {
            0 => Goal::state(&rng.state()),
            1 => Goal::position(rng.vec(2.0)),
            2 => Goal::velocity_acceleration(rng.vec(1.0), rng.vec(2.0)),
            _ => Goal::position_velocity(rng.vec(2.0), rng.vec(1.0)),
        };
        let prim = Primitive::generate(&rng.state(), &goal, t_end).unwrap();
        let v = prim.check_input_feasibility(&l, &G);
        assert_consistent_with_sampling(&prim, &l, v);
    }
}

#[test]
fn body_rate_violation_is_detected() {
    // Thrust comfortably inside the limits, but a fast swing of its direction.
    let start = State {
        pos: Vector3::zeros(),
        vel: Vector3::zeros(),
        acc: Vector3::new(-4.0, 0.0, 0.0),
    };
    let end = State {
        pos: Vector3::new(0.0, 0.0, 0.0),
        vel: Vector3::zeros(),
        acc: Vector3::new(4.0, 0.0, 0.0),
    };
    let prim = Primitive::generate(&start, &Goal::state(&end), 0.3).unwrap();
    let mut l = limits();
    l.thrust_max = 1e3;
    l.thrust_min = 0.5;
    l.body_rate_max = 1.0;
    let v = prim.check_input_feasibility(&l, &G);
    assert_consistent_with_sampling(&prim, &l, v);
    assert_eq!(v, InputFeasibility::InfeasibleBodyRate);
}

#[test]
fn bad_limits_are_indeterminable() {
    let prim = Primitive::generate(&State::at_rest(Vector3::zeros()), &Goal::free(), 1.0).unwrap();
    let mut l = limits();
    l.thrust_max = f64::NAN;
    assert_eq!(
        prim.check_input_feasibility(&l, &G),
        InputFeasibility::Indeterminable
    );
    let mut l = limits();
    l.min_time_section = 0.0; // clamped, must terminate
    assert_eq!(
        prim.check_input_feasibility(&l, &G),
        InputFeasibility::Feasible
    );
    let g = Vector3::new(0.0, 0.0, f64::NAN);
    assert_eq!(
        prim.check_input_feasibility(&limits(), &g),
        InputFeasibility::Indeterminable
    );
    assert_eq!(
        InputFeasibility::from_code(4),
        Some(InputFeasibility::InfeasibleBodyRate)
    );
    assert_eq!(InputFeasibility::InfeasibleThrustLow.code(), 3);
}

#[test]
fn position_feasibility_degenerate_and_touching() {
    let up = Vector3::new(0.0, 0.0, 1.0);
    let hover = Primitive::generate(
        &State::at_rest(Vector3::new(0.0, 0.0, 1.0)),
        &Goal::free(),
        1.0,
    )
    .unwrap();
    // Constant distance 1 (degree 0).
    assert!(hover.check_position_feasibility(&Vector3::zeros(), &up));
    assert!(!hover.check_position_feasibility(&Vector3::new(0.0, 0.0, 1.0), &up));
    assert!(!hover.check_position_feasibility(&Vector3::zeros(), &-up));
    assert!(!hover.check_position_feasibility(&Vector3::zeros(), &Vector3::zeros()));
    // Linear motion crossing the plane (degree 1).
    let mut s = State::at_rest(Vector3::new(0.0, 0.0, 1.0));
    s.vel.z = -2.0;
    let fall = Primitive::generate(&s, &Goal::free(), 1.0).unwrap();
    assert!(!fall.check_position_feasibility(&Vector3::zeros(), &up));
    assert!(fall.check_position_feasibility(&Vector3::new(0.0, 0.0, -1.5), &up));
    // Interior dip below the plane with both ends above: rest-to-rest with
    // an undershoot, from z = 1 down and back (parabola, degree 2).
    let mut s = State::at_rest(Vector3::new(0.0, 0.0, 1.0));
    s.vel.z = -2.0;
    s.acc.z = 2.0;
    let dip = Primitive::generate(&s, &Goal::free(), 2.0).unwrap(); // z = 1 - 2t + t², min 0 at t=1
    assert!(!dip.check_position_feasibility(&Vector3::zeros(), &up));
    assert!(!dip.check_position_feasibility(&Vector3::new(0.0, 0.0, 0.01), &up));
    assert!(dip.check_position_feasibility(&Vector3::new(0.0, 0.0, -0.01), &up));
    // Random quintics against dense sampling.
    let mut rng = Rng(31337);
    for _ in 0..200 {
        let t_end = rng.range(0.5, 3.0);
        let prim = Primitive::generate(&rng.state(), &Goal::state(&rng.state()), t_end).unwrap();
        let q = rng.vec(2.0);
        let n = rng.vec(1.0);
        let exact = prim.check_position_feasibility(&q, &n);
        let samples = 20_000;
        let min_d = (0..=samples)
            .map(|k| (prim.position(t_end * k as f64 / samples as f64) - q).dot(&n))
            .fold(f64::INFINITY, f64::min);
        if min_d.abs() > 1e-6 {
            assert_eq!(exact, min_d > 0.0, "min sampled distance {min_d}");
        }
    }
}

#[test]
fn monomial_coefficients_agree_with_evaluation() {
    let mut rng = Rng(5);
    let prim = Primitive::generate(&rng.state(), &Goal::state(&rng.state()), 1.2).unwrap();
    for a in prim.axes() {
        let c = a.monomial_coefficients();
        for t in [0.0, 0.3, 1.2] {
            assert!(close(roots::eval(&c, t), a.position(t), 1e-13));
        }
    }
}

#[test]
fn new_validates() {
    let ax = AxisPolynomial::default();
    assert!(Primitive::new([ax; 3], 1.0).is_ok());
    let bad = AxisPolynomial {
        alpha: f64::NAN,
        ..ax
    };
    assert!(matches!(
        Primitive::new([ax, bad, ax], 1.0),
        Err(PrimitiveError::Overflow { axis: 1, .. })
    ));
}
