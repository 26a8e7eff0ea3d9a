//! `catenary/solve` on representative spans.

// A benchmark: `criterion_group!` makes an undocumented function, and bad inputs are bugs.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use criterion::{Criterion, criterion_group, criterion_main};
use flyknot::rope::catenary;
use std::hint::black_box;

fn bench_solve(c: &mut Criterion) {
    let mut g = c.benchmark_group("catenary/solve");
    let spans = [
        ("paper_6.03m", 6.03, 0.0, 6.06, 0.012),
        ("taut_1e-4", 20.0, 3.0, 20.0f64.hypot(3.0) * 1.0001, 0.05),
        ("slack_steep", 2.0, -8.0, 12.0, 0.3),
        ("very_slack", 0.5, 0.0, 50.0, 0.01),
    ];
    for (name, dx, dz, l, w) in spans {
        g.bench_function(name, |b| {
            b.iter(|| catenary::solve(black_box(dx), black_box(dz), black_box(l), black_box(w)))
        });
    }
    g.finish();
}

criterion_group!(benches, bench_solve);
criterion_main!(benches);
