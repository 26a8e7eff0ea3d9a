//! `rope_sim/munter_experiment`: the paper's experiment (`designs/munter-hitch-experiment.json`)
//! laid by its plan and settled, with the default simulation parameters (issue 10 asks ≤ 2 s on
//! one core).

// A benchmark: `criterion_group!` makes an undocumented function, and bad inputs are bugs.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use criterion::{Criterion, criterion_group, criterion_main};
use flyknot::rope::sim::{SimParams, simulate};
use std::hint::black_box;

fn bench_munter(c: &mut Criterion) {
    let design =
        flyknot::Design::from_json(include_str!("../../designs/munter-hitch-experiment.json"))
            .unwrap();
    let plan = flyknot::plan(&design).unwrap();
    let mut g = c.benchmark_group("rope_sim");
    g.sample_size(10);
    g.bench_function("munter_experiment", |b| {
        b.iter(|| simulate(black_box(&design), &plan, &SimParams::default()).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench_munter);
criterion_main!(benches);
