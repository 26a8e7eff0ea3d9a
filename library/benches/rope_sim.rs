//! `rope_sim/munter_experiment`: the paper's experiment (`designs/munter-hitch-experiment.json`)
//! laid by its plan and settled, with the default simulation parameters (issue 10 asks ≤ 2 s on
//! one core). `rope_sim/canopy`: the canopy (`designs/canopy.json`), its two ropes laid at once
//! (issue 10 asks ≤ 20 s); with `--features parallel` its ropes are stepped on two threads
//! where they do not touch. Ten samples of it take about five minutes: `-- munter` skips it.

// A benchmark: `criterion_group!` makes an undocumented function, and bad inputs are bugs.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use criterion::{Criterion, criterion_group, criterion_main};
use flyknot::rope::sim::{SimParams, simulate};
use std::hint::black_box;

/// The design `json` laid by its plan and settled, benchmarked as `rope_sim/<name>`.
fn bench_design(c: &mut Criterion, name: &str, json: &str) {
    let design = flyknot::Design::from_json(json).unwrap();
    let plan = flyknot::plan(&design).unwrap();
    let mut g = c.benchmark_group("rope_sim");
    g.sample_size(10);
    g.bench_function(name, |b| {
        b.iter(|| simulate(black_box(&design), &plan, &SimParams::default()).unwrap())
    });
    g.finish();
}

fn bench_munter(c: &mut Criterion) {
    let json = include_str!("../../designs/munter-hitch-experiment.json");
    bench_design(c, "munter_experiment", json);
}

fn bench_canopy(c: &mut Criterion) {
    bench_design(c, "canopy", include_str!("../../designs/canopy.json"));
}

criterion_group!(benches, bench_munter, bench_canopy);
criterion_main!(benches);
