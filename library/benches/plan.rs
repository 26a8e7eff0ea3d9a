//! Planning whole designs of 10, 100 and 1000 knots (target: 1000 knots ≤ 50 ms, linear).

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

criterion_group!(benches, plan_designs);
criterion_main!(benches);
