//! Benchmarks of `flyknot::motion::primitive`: generation alone, and generation
//! followed by both feasibility checks, over reference-like cases.

// A benchmark: `criterion_group!` makes an undocumented function, and bad inputs are bugs.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use criterion::{Criterion, criterion_group, criterion_main};
use flyknot::motion::primitive::{Goal, InputLimits, Primitive, State};
use nalgebra::Vector3;
use std::hint::black_box;

struct Case {
    t: f64,
    p0: [f64; 3],
    v0: [f64; 3],
    a0: [f64; 3],
    pf: [Option<f64>; 3],
    vf: [Option<f64>; 3],
    af: [Option<f64>; 3],
    plane_pt: [f64; 3],
    plane_n: [f64; 3],
}

/// Rows of `shared/reference/primitives.csv` (full-state, partial and mixed goals).
const CASES: &[Case] = &[
    // reference case 0
    Case {
        t: 1.3,
        p0: [0.0, 0.0, 2.0],
        v0: [0.0, 0.0, 0.0],
        a0: [0.0, 0.0, 0.0],
        pf: [Some(1.0), Some(0.0), Some(1.0)],
        vf: [Some(0.0), Some(0.0), Some(1.0)],
        af: [Some(0.0), Some(0.0), Some(0.0)],
        plane_pt: [0.0, 0.0, 0.0],
        plane_n: [0.0, 0.0, 1.0],
    },
    // reference case 1
    Case {
        t: 1.11,
        p0: [-1.1, 1.38, 0.33],
        v0: [-0.05, 1.35, -0.66],
        a0: [1.38, -0.69, -2.82],
        pf: [Some(-0.67), Some(-0.64), Some(0.6)],
        vf: [Some(-0.78), Some(1.77), Some(0.26)],
        af: [Some(-1.69), Some(-2.71), Some(1.58)],
        plane_pt: [0.0, 0.0, -1.0],
        plane_n: [0.0, 0.0, 1.0],
    },
    // reference case 2
    Case {
        t: 1.8,
        p0: [-0.44, -0.01, -1.22],
        v0: [1.37, 1.79, -0.06],
        a0: [-2.11, -0.84, -1.09],
        pf: [Some(0.73), Some(-1.05), Some(-1.23)],
        vf: [Some(-0.88), Some(-0.0), Some(-1.92)],
        af: [Some(-0.94), Some(2.45), Some(-2.37)],
        plane_pt: [-1.5, 0.0, 0.0],
        plane_n: [1.0, 0.0, 0.0],
    },
    // reference case 4
    Case {
        t: 1.4,
        p0: [-0.64, 1.76, -1.74],
        v0: [-0.3, -1.52, 0.33],
        a0: [-2.5, 1.73, 1.28],
        pf: [Some(-1.02), Some(0.21), Some(1.5)],
        vf: [Some(-1.32), Some(0.67), Some(0.55)],
        af: [Some(-1.74), Some(1.79), Some(-2.69)],
        plane_pt: [0.0, 0.0, -1.0],
        plane_n: [0.0, 0.0, 1.0],
    },
    // reference case 7
    Case {
        t: 0.6,
        p0: [-0.09, -0.3, 1.26],
        v0: [0.89, -1.9, 0.07],
        a0: [-0.91, 2.44, 0.67],
        pf: [Some(0.66), Some(1.37), Some(1.15)],
        vf: [Some(0.09), Some(-0.87), Some(0.51)],
        af: [Some(-2.55), Some(1.03), Some(-1.09)],
        plane_pt: [0.0, 0.0, -1.0],
        plane_n: [0.0, 0.0, 1.0],
    },
    // reference case 9
    Case {
        t: 3.0,
        p0: [0.26, 1.89, 0.51],
        v0: [0.7, -1.24, 0.06],
        a0: [0.5, 0.0, 0.0],
        pf: [Some(0.08), Some(-1.55), Some(-0.44)],
        vf: [Some(-0.5), Some(0.23), Some(-1.37)],
        af: [Some(0.0), Some(0.5), Some(0.0)],
        plane_pt: [0.0, 0.0, -2.5],
        plane_n: [0.0, 0.0, 1.0],
    },
    // reference case 12
    Case {
        t: 0.8,
        p0: [0.71, -0.37, 0.01],
        v0: [-1.12, 1.67, -0.07],
        a0: [1.71, 2.99, -1.24],
        pf: [Some(1.42), Some(-0.17), Some(-1.17)],
        vf: [Some(1.54), Some(-1.01), Some(0.31)],
        af: [Some(-0.62), Some(2.82), Some(-0.71)],
        plane_pt: [0.0, 0.0, -2.5],
        plane_n: [0.0, 0.0, 1.0],
    },
    // reference case 14
    Case {
        t: 2.57,
        p0: [-0.85, -0.27, 1.61],
        v0: [1.82, 1.34, 0.01],
        a0: [-2.63, 0.89, -1.95],
        pf: [Some(-0.07), Some(0.61), Some(0.69)],
        vf: [Some(-1.39), Some(-1.64), Some(-0.51)],
        af: [None, None, None],
        plane_pt: [-1.5, 0.0, 0.0],
        plane_n: [1.0, 0.0, 0.0],
    },
    // reference case 16
    Case {
        t: 1.01,
        p0: [0.42, -1.66, -1.25],
        v0: [-1.84, 0.84, 1.87],
        a0: [2.82, 2.96, -2.69],
        pf: [None, None, None],
        vf: [Some(0.32), Some(-1.33), Some(1.71)],
        af: [Some(-1.74), Some(-1.27), Some(1.18)],
        plane_pt: [0.0, 0.0, -1.0],
        plane_n: [0.0, 0.0, 1.0],
    },
    // reference case 19
    Case {
        t: 1.3,
        p0: [-1.36, -1.25, -1.39],
        v0: [-1.7, 1.73, 1.89],
        a0: [1.38, -0.67, -0.9],
        pf: [None, None, Some(1.91)],
        vf: [None, None, Some(-1.92)],
        af: [Some(2.39), None, None],
        plane_pt: [0.0, 0.0, -1.0],
        plane_n: [0.0, 0.0, 1.0],
    },
];

/// Reference case number of each entry of [`CASES`].
const CASE_IDS: [usize; 10] = [0, 1, 2, 4, 7, 9, 12, 14, 16, 19];

const LIMITS: InputLimits = InputLimits {
    thrust_min: 5.0,
    thrust_max: 25.0,
    body_rate_max: 20.0,
    min_time_section: 0.02,
};
const GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

fn inputs(c: &Case) -> (State, Goal) {
    (
        State {
            pos: c.p0.into(),
            vel: c.v0.into(),
            acc: c.a0.into(),
        },
        Goal {
            pos: c.pf,
            vel: c.vf,
            acc: c.af,
        },
    )
}

/// A prepared case: start, goal, duration, plane point and normal.
type Prepared = (State, Goal, f64, Vector3<f64>, Vector3<f64>);

fn bench(c: &mut Criterion) {
    let prepared: Vec<Prepared> = CASES
        .iter()
        .map(|c| {
            let (s, g) = inputs(c);
            (s, g, c.t, c.plane_pt.into(), c.plane_n.into())
        })
        .collect();
    let full_state = &prepared[1];

    let mut group = c.benchmark_group("primitive");
    group.bench_function("generate", |b| {
        b.iter(|| {
            let (s, g, t, _, _) = full_state;
            Primitive::generate(black_box(s), black_box(g), black_box(*t))
        })
    });
    group.bench_function("max_speed", |b| {
        let (s, g, t, _, _) = full_state;
        let p = Primitive::generate(s, g, *t).expect("valid case");
        b.iter(|| black_box(&p).max_speed())
    });
    // Cycles through all cases: the figure is the mean over the cases.
    group.bench_function("generate_and_check", |b| {
        let mut i = 0;
        b.iter(|| {
            let (s, g, t, q, n) = &prepared[i % prepared.len()];
            i += 1;
            let p =
                Primitive::generate(black_box(s), black_box(g), black_box(*t)).expect("valid case");
            let input = p.check_input_feasibility(black_box(&LIMITS), black_box(&GRAVITY));
            let pos = p.check_position_feasibility(black_box(q), black_box(n));
            (input, pos)
        })
    });
    // Each case alone, to read off the median over cases.
    for (case, prepared) in CASE_IDS.iter().zip(prepared.iter()) {
        group.bench_function(format!("generate_and_check/case{case}"), |b| {
            b.iter(|| {
                let (s, g, t, q, n) = prepared;
                let p = Primitive::generate(black_box(s), black_box(g), black_box(*t))
                    .expect("valid case");
                let input = p.check_input_feasibility(black_box(&LIMITS), black_box(&GRAVITY));
                let pos = p.check_position_feasibility(black_box(q), black_box(n));
                (input, pos)
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
