//! Checks `flyknot::motion::primitive` against the independent reference data in
//! `reference/primitives.csv` (see the README beside it).

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use flyknot::motion::primitive::{Goal, InputFeasibility, InputLimits, Primitive, State};
use nalgebra::Vector3;

const CSV: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../reference/primitives.csv");

/// One CSV row, looked up by column name.
struct Row<'a> {
    header: &'a [String],
    values: Vec<f64>,
}

impl Row<'_> {
    fn get(&self, name: &str) -> f64 {
        let i = self
            .header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("column {name} missing"));
        self.values[i]
    }
    fn vec(&self, prefix: &str) -> Vector3<f64> {
        Vector3::new(
            self.get(&format!("{prefix}_x")),
            self.get(&format!("{prefix}_y")),
            self.get(&format!("{prefix}_z")),
        )
    }
    fn opt(&self, prefix: &str) -> [Option<f64>; 3] {
        let v = self.vec(prefix);
        [v.x, v.y, v.z].map(|x| if x.is_nan() { None } else { Some(x) })
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * b.abs().max(1.0)
}

/// Dense sampling of thrust and body rate over [0, T].
fn sampled_extremes(p: &Primitive, g: &Vector3<f64>) -> (f64, f64, f64) {
    let n = 20_000;
    let (mut f_lo, mut f_hi, mut w_hi) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
    for k in 0..=n {
        let t = p.duration() * k as f64 / n as f64;
        let f = p.acceleration(t) - g;
        let thrust = f.norm();
        f_lo = f_lo.min(thrust);
        f_hi = f_hi.max(thrust);
        let w = f.cross(&p.jerk(t)).norm() / f.norm_squared();
        if w.is_finite() {
            w_hi = w_hi.max(w);
        }
    }
    (f_lo, f_hi, w_hi)
}

#[test]
fn matches_reference_primitives() {
    let text = std::fs::read_to_string(CSV).unwrap_or_else(|e| panic!("reading {CSV}: {e}"));
    let mut lines = text.lines().filter(|l| !l.trim().is_empty());
    let header: Vec<String> = lines
        .next()
        .expect("header")
        .split(',')
        .map(|s| s.trim().to_owned())
        .collect();
    let mut cases = 0;
    for line in lines {
        let values: Vec<f64> = line
            .split(',')
            .map(|s| {
                s.trim()
                    .parse::<f64>()
                    .unwrap_or_else(|_| panic!("bad number {s:?}"))
            })
            .collect();
        assert_eq!(values.len(), header.len());
        let row = Row {
            header: &header,
            values,
        };
        let case = row.get("case");
        let start = State {
            pos: row.vec("p0"),
            vel: row.vec("v0"),
            acc: row.vec("a0"),
        };
        let goal = Goal {
            pos: row.opt("pf"),
            vel: row.opt("vf"),
            acc: row.opt("af"),
        };
        let prim = Primitive::generate(&start, &goal, row.get("T")).expect("valid case");
        let exact = prim.max_speed();
        let dense = (0..=10_000)
            .map(|i| prim.velocity(row.get("T") * f64::from(i) / 1e4).norm())
            .fold(0.0, f64::max);
        assert!(
            exact >= dense - 1e-9 && exact <= dense + 1e-6,
            "case {case}: exact max speed {exact} vs sampled {dense}"
        );
        assert!(
            prim.speed_within(exact * (1.0 + 1e-9)) && !prim.speed_within(exact * (1.0 - 1e-6)),
            "case {case}: the speed test disagrees with the maximum {exact}"
        );

        for (axis, name) in prim.axes().iter().zip(["x", "y", "z"]) {
            for (got, col) in [
                (axis.alpha, "alpha"),
                (axis.beta, "beta"),
                (axis.gamma, "gamma"),
            ] {
                let want = row.get(&format!("{col}_{name}"));
                assert!(
                    close(got, want),
                    "case {case}: {col}_{name} {got} vs {want}"
                );
            }
        }
        let cost = prim.cost();
        assert!(
            close(cost, row.get("cost")),
            "case {case}: cost {cost} vs {}",
            row.get("cost")
        );
        for k in 0..=4 {
            let t = prim.duration() * k as f64 / 4.0;
            let got = prim.position(t);
            let want = row.vec(&format!("pos_t{k}"));
            for i in 0..3 {
                assert!(
                    close(got[i], want[i]),
                    "case {case}: pos_t{k}[{i}] {} vs {}",
                    got[i],
                    want[i]
                );
            }
        }

        let gravity = row.vec("grav");
        let limits = InputLimits {
            thrust_min: row.get("fmin"),
            thrust_max: row.get("fmax"),
            body_rate_max: row.get("wmax"),
            min_time_section: row.get("min_time_section"),
        };
        let verdict = prim.check_input_feasibility(&limits, &gravity);
        let want = row.get("input_feas") as u8;
        let (f_lo, f_hi, w_hi) = sampled_extremes(&prim, &gravity);
        let msg = format!(
            "case {case}: verdict {verdict:?}, reference {want}, sampled thrust [{f_lo}, {f_hi}], rate {w_hi}"
        );
        if want == InputFeasibility::Indeterminable.code() {
            match verdict {
                InputFeasibility::Feasible => assert!(
                    f_lo >= limits.thrust_min
                        && f_hi <= limits.thrust_max
                        && w_hi <= limits.body_rate_max,
                    "{msg}"
                ),
                InputFeasibility::InfeasibleThrustHigh => {
                    assert!(f_hi > limits.thrust_max, "{msg}")
                }
                InputFeasibility::InfeasibleThrustLow => assert!(f_lo < limits.thrust_min, "{msg}"),
                InputFeasibility::InfeasibleBodyRate => {
                    assert!(w_hi > limits.body_rate_max, "{msg}")
                }
                InputFeasibility::Indeterminable => {}
            }
        } else {
            assert_eq!(verdict.code(), want, "{msg}");
        }
        eprintln!("{msg}");

        let pos_ok = prim.check_position_feasibility(&row.vec("plane_pt"), &row.vec("plane_n"));
        assert_eq!(
            pos_ok,
            row.get("pos_feas") == 0.0,
            "case {case}: position verdict"
        );
        cases += 1;
    }
    assert_eq!(cases, 20);
}
