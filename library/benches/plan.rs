//! Planning whole designs of 10, 100 and 1000 knots (target: 1000 knots ≤ 50 ms, linear), and
//! replanning after a one-bar edit with the previous plan's cache.

// A benchmark: `criterion_group!` makes an undocumented function, and bad inputs are bugs.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};

mod synthetic;

fn plan_designs(c: &mut Criterion) {
    let mut group = c.benchmark_group("plan");
    group.sample_size(10);
    for n in [10, 100, 1000] {
        let design = synthetic::grid(n);
        group.bench_with_input(BenchmarkId::from_parameter(n), &design, |b, d| {
            b.iter(|| flyknot::plan(d));
        });
    }
    group.finish();
}

/// Replanning after a live edit: one bar of the first row raised by another 0.1 mm each time
/// (a new geometry for its knots every time, as in the editor), with the cache of the previous
/// plan (only its vehicle is flown again).
fn replan_after_an_edit(c: &mut Criterion) {
    let mut group = c.benchmark_group("replan-one-bar");
    group.sample_size(10);
    for n in [200, 1000] {
        let mut design = synthetic::grid(n);
        let mut cache = flyknot::plan::PlanCache::default();
        let _ = flyknot::plan::replan(&design, &mut cache);
        group.bench_function(BenchmarkId::from_parameter(n), |b| {
            b.iter(|| {
                if let Some(bar) = design.bars.get_mut(1) {
                    bar.from[2] += 1e-4;
                    bar.to[2] += 1e-4;
                }
                flyknot::plan::replan(&design, &mut cache)
            });
        });
    }
    group.finish();
}

criterion_group!(benches, plan_designs, replan_after_an_edit);
criterion_main!(benches);
