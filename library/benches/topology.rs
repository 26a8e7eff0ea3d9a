//! Timing of `pdata_from_path` on the reference paths (~4000 points) and on a short path.

// A benchmark: `criterion_group!` makes an undocumented function, and bad inputs are bugs.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use flyknot::knot::plane::KnotPlane;
use flyknot::knot::topology::{TopologyWorkspace, pdata_from_path, pdata_from_path_in};
use nalgebra::{Point3, Vector3};

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../reference/knots");

fn vec3(v: &serde_json::Value) -> Vector3<f64> {
    let c = |i: usize| {
        v.get(i)
            .and_then(serde_json::Value::as_f64)
            .unwrap_or(f64::NAN)
    };
    Vector3::new(c(0), c(1), c(2))
}

fn load(name: &str) -> (Vec<Point3<f64>>, KnotPlane) {
    let cases: serde_json::Value = std::fs::read_to_string(format!("{DIR}/cases.json"))
        .ok()
        .and_then(|s| serde_json::from_str(&s).ok())
        .unwrap_or_default();
    let f = &cases["frame"];
    let plane = KnotPlane {
        origin: Point3::from(vec3(&f["bar_point"])),
        e_bar: vec3(&f["bar_dir"]),
        e_ad: vec3(&f["approach"]),
        e_n: vec3(&f["normal"]),
    };
    let csv = std::fs::read_to_string(format!("{DIR}/{name}.csv")).unwrap_or_default();
    let path = csv
        .lines()
        .skip(1)
        .filter_map(|l| {
            let v: Vec<f64> = l.split(',').filter_map(|x| x.trim().parse().ok()).collect();
            (v.len() == 3).then(|| Point3::new(v[0], v[1], v[2]))
        })
        .collect();
    (path, plane)
}

fn bench(c: &mut Criterion) {
    let (munter, plane) = load("munter");
    c.bench_function("pdata_from_path munter (4155 points)", |b| {
        b.iter(|| pdata_from_path(black_box(&munter), black_box(&plane)))
    });
    let short: Vec<Point3<f64>> = munter.iter().step_by(munter.len() / 100).copied().collect();
    let mut ws = TopologyWorkspace::new();
    c.bench_function(
        "pdata_from_path_in munter (~100 points, reused buffers)",
        |b| b.iter(|| pdata_from_path_in(black_box(&short), black_box(&plane), &mut ws)),
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
