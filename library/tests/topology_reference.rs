//! Topology from a path against the reference rope paths (`reference/knots/`), plus
//! invariances (rigid motion, resampling, mirroring) and a hand-built chord diagram of the munter
//! hitch.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::f64::consts::PI;
use std::time::Instant;

use flyknot::knot::pdata::PData;
use flyknot::knot::plane::KnotPlane;
use flyknot::knot::topology::{
    TopologyError, TopologyWorkspace, pdata_from_path, pdata_from_path_in,
};
use nalgebra::{Point3, Rotation3, Unit, Vector3};

const DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../reference/knots");

struct Case {
    name: String,
    path: Vec<Point3<f64>>,
    expected: PData,
}

fn vec3(v: &serde_json::Value) -> Vector3<f64> {
    let c = |i: usize| {
        v.get(i)
            .and_then(serde_json::Value::as_f64)
            .unwrap_or_else(|| panic!("not a 3-vector: {v}"))
    };
    Vector3::new(c(0), c(1), c(2))
}

fn load() -> (KnotPlane, Vec<Case>) {
    let text = std::fs::read_to_string(format!("{DIR}/cases.json")).expect("read cases.json");
    let json: serde_json::Value = serde_json::from_str(&text).expect("parse cases.json");
    let f = &json["frame"];
    let plane = KnotPlane {
        origin: Point3::from(vec3(&f["bar_point"])),
        e_bar: vec3(&f["bar_dir"]),
        e_ad: vec3(&f["approach"]),
        e_n: vec3(&f["normal"]),
    };
    assert!((plane.e_bar.cross(&plane.e_ad) - plane.e_n).norm() < 1e-9);
    let cases = json["cases"].as_object().expect("cases object");
    let mut out = Vec::new();
    for (name, c) in cases {
        let file = c["csv"].as_str().expect("csv name");
        let csv = std::fs::read_to_string(format!("{DIR}/{file}")).expect("read csv");
        let mut lines = csv.lines();
        assert_eq!(lines.next().map(str::trim), Some("x,y,z"));
        let path: Vec<Point3<f64>> = lines
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                let v: Vec<f64> = l
                    .split(',')
                    .map(|x| x.trim().parse().expect("number"))
                    .collect();
                assert_eq!(v.len(), 3, "{l}");
                Point3::new(v[0], v[1], v[2])
            })
            .collect();
        assert_eq!(Some(path.len() as u64), c["points"].as_u64(), "{name}");
        let expected: PData = serde_json::from_value(c["expected"].clone()).expect("expected");
        out.push(Case {
            name: name.clone(),
            path,
            expected,
        });
    }
    assert_eq!(out.len(), 4);
    (plane, out)
}

fn pdata(path: &[Point3<f64>], plane: &KnotPlane) -> PData {
    pdata_from_path(path, plane).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn reference_cases_reproduce_exactly() {
    let (plane, cases) = load();
    for c in &cases {
        assert_eq!(pdata(&c.path, &plane), c.expected, "case {}", c.name);
    }
}

#[test]
fn rigid_motion_of_path_and_frame_changes_nothing() {
    let (plane, cases) = load();
    let rot = Rotation3::from_axis_angle(&Unit::new_normalize(Vector3::new(0.3, -1.0, 0.7)), 2.1);
    let shift = Vector3::new(-40.0, 13.5, 7.25);
    let moved_plane = KnotPlane {
        origin: rot * plane.origin + shift,
        e_bar: rot * plane.e_bar,
        e_ad: rot * plane.e_ad,
        e_n: rot * plane.e_n,
    };
    for c in &cases {
        let moved: Vec<_> = c.path.iter().map(|p| rot * p + shift).collect();
        assert_eq!(pdata(&moved, &moved_plane), c.expected, "case {}", c.name);
    }
}

#[test]
fn resampling_changes_nothing() {
    let (plane, cases) = load();
    for c in &cases {
        let mut half: Vec<_> = c.path.iter().step_by(2).copied().collect();
        if c.path.len() % 2 == 0
            && let Some(last) = c.path.last()
        {
            half.push(*last);
        }
        assert_eq!(pdata(&half, &plane), c.expected, "case {}", c.name);
    }
}

/// The diagram seen in a mirror along the bar (u → −u): bar ranks reverse, sides swap, over
/// and under stay.
fn mirrored_along_bar(p: &PData) -> PData {
    let [labels, partners, attrs] = p.rows();
    let b = p.bar_crossings() as i64;
    let attrs = partners
        .iter()
        .zip(&attrs)
        .map(|(&q, &a)| {
            let m = if q == 0 { b + 1 - a.abs() } else { 3 - a.abs() };
            m * a.signum()
        })
        .collect();
    PData::from_rows(&[labels, partners, attrs]).expect("mirrored diagram is valid")
}

/// The diagram seen from behind the plane's mirror (h → −h): over and under swap.
fn mirrored_through_plane(p: &PData) -> PData {
    let [labels, partners, attrs] = p.rows();
    let attrs = attrs.iter().map(|a| -a).collect();
    PData::from_rows(&[labels, partners, attrs]).expect("mirrored diagram is valid")
}

#[test]
fn mirrored_path_gives_mirrored_diagram() {
    let (plane, cases) = load();
    let reflect = |p: &Point3<f64>, axis: &Vector3<f64>| {
        let r = p - plane.origin;
        p - axis * (2.0 * r.dot(axis))
    };
    for c in &cases {
        let along: Vec<_> = c.path.iter().map(|p| reflect(p, &plane.e_bar)).collect();
        assert_eq!(
            pdata(&along, &plane),
            mirrored_along_bar(&c.expected),
            "case {} mirrored along the bar",
            c.name
        );
        let through: Vec<_> = c.path.iter().map(|p| reflect(p, &plane.e_n)).collect();
        assert_eq!(
            pdata(&through, &plane),
            mirrored_through_plane(&c.expected),
            "case {} mirrored through the plane",
            c.name
        );
    }
}

/// The cross trajectory of §III-B: a semicircle from `p0` to `p1` in the plane orthogonal to
/// the diagram through the chord, on the `+e_n` side if `over`; `n` samples after `p0`.
fn semicircle(p0: [f64; 2], p1: [f64; 2], over: bool, n: usize) -> Vec<Point3<f64>> {
    let c = [(p0[0] + p1[0]) / 2.0, (p0[1] + p1[1]) / 2.0];
    let r = ((p0[0] - p1[0]).powi(2) + (p0[1] - p1[1]).powi(2)).sqrt() / 2.0;
    let e = [(p0[0] - p1[0]) / (2.0 * r), (p0[1] - p1[1]) / (2.0 * r)];
    let up = if over { 1.0 } else { -1.0 };
    (1..=n)
        .map(|k| {
            let th = PI * k as f64 / n as f64;
            Point3::new(
                c[0] + r * e[0] * th.cos(),
                c[1] + r * e[1] * th.cos(),
                up * r * th.sin(),
            )
        })
        .collect()
}

fn munter_chord_path(samples: usize) -> Vec<Point3<f64>> {
    let (s, n, se, sw, end) = (
        [0.0, -1.0],
        [0.0, 1.0],
        [1.0, -1.0],
        [-1.0, -1.0],
        [-1.0, 1.0],
    );
    // Standing part from (0, -3) up to S, in the diagram plane.
    let mut path: Vec<_> = (0..samples)
        .map(|k| Point3::new(0.0, -3.0 + 2.0 * k as f64 / samples as f64, 0.0))
        .collect();
    path.push(Point3::new(s[0], s[1], 0.0));
    path.extend(semicircle(s, n, true, samples)); // over the bar
    path.extend(semicircle(n, se, false, samples)); // under the bar
    path.extend(semicircle(se, sw, true, samples)); // over the standing part
    path.extend(semicircle(sw, end, false, samples)); // under the bar
    path
}

fn local_plane() -> KnotPlane {
    KnotPlane {
        origin: Point3::origin(),
        e_bar: Vector3::x(),
        e_ad: Vector3::y(),
        e_n: Vector3::z(),
    }
}

#[test]
fn hand_built_munter_chord_diagram() {
    let munter: PData = "[[1,2,3,4,5],[4,0,0,1,0],[-1,2,-3,2,-1]]"
        .parse()
        .expect("munter");
    // The SE → SW chord passes exactly through S, the vertex where the standing part meets the
    // first arc: the half-open rule reads it as one crossing, on the first arc at S.
    for samples in [7, 40, 301] {
        let path = munter_chord_path(samples);
        assert_eq!(pdata(&path, &local_plane()), munter, "{samples} samples");
        // Same in a rotated, translated world frame (the exact coincidence at S is lost there).
        let rot = Rotation3::from_euler_angles(0.4, -1.1, 2.7);
        let shift = Vector3::new(3.0, -2.0, 10.0);
        let moved: Vec<_> = path.iter().map(|p| rot * p + shift).collect();
        let plane = local_plane();
        let moved_plane = KnotPlane {
            origin: rot * plane.origin + shift,
            e_bar: rot * plane.e_bar,
            e_ad: rot * plane.e_ad,
            e_n: rot * plane.e_n,
        };
        assert_eq!(
            pdata(&moved, &moved_plane),
            munter,
            "{samples} samples moved"
        );
    }
}

#[test]
fn prefixes_match_truncated_paths() {
    let (plane, cases) = load();
    for c in &cases {
        let m = c.expected.len() as u32;
        let prefixes: Vec<PData> = (1..=m).filter_map(|k| c.expected.prefix(k)).collect();
        let mut seen = vec![false; prefixes.len()];
        for end in (2..=c.path.len()).step_by(7) {
            match pdata_from_path(&c.path[..end], &plane) {
                Err(TopologyError::NoCrossings) => {}
                Err(e) => panic!("case {} truncated at {end}: {e}", c.name),
                Ok(p) => {
                    let k = prefixes.iter().position(|q| *q == p);
                    let k = k.unwrap_or_else(|| {
                        panic!("case {} truncated at {end}: {p} is no prefix", c.name)
                    });
                    seen[k] = true;
                }
            }
        }
        assert!(
            seen.iter().all(|&s| s),
            "case {}: not every prefix seen",
            c.name
        );
    }
}

#[test]
fn workspace_reuse_gives_same_results_and_timing() {
    let (plane, cases) = load();
    let mut ws = TopologyWorkspace::new();
    for _ in 0..2 {
        for c in &cases {
            let got =
                pdata_from_path_in(&c.path, &plane, &mut ws).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(got, c.expected, "case {}", c.name);
        }
    }
    let munter = cases
        .iter()
        .find(|c| c.name == "munter")
        .expect("munter case");
    let reps = 50;
    let start = Instant::now();
    for _ in 0..reps {
        let _ = pdata_from_path(&munter.path, &plane);
    }
    let full = start.elapsed() / reps;
    let start = Instant::now();
    for _ in 0..reps {
        let _ = pdata_from_path_in(&munter.path, &plane, &mut ws);
    }
    let full_reused = start.elapsed() / reps;
    let short: Vec<_> = munter.path.iter().step_by(41).copied().collect();
    assert_eq!(pdata(&short, &plane), munter.expected);
    let reps = 2000;
    let start = Instant::now();
    for _ in 0..reps {
        let _ = pdata_from_path_in(&short, &plane, &mut ws);
    }
    let small = start.elapsed() / reps;
    println!(
        "pdata_from_path: {} points {full:?} per call ({full_reused:?} with a reused workspace); {} points {small:?} per call (reused workspace)",
        munter.path.len(),
        short.len()
    );
}

#[test]
fn degenerate_reference_variants_are_errors_not_panics() {
    let (plane, cases) = load();
    let c = &cases[0];
    let mut bad = c.path.clone();
    bad[10].x = f64::INFINITY;
    assert_eq!(
        pdata_from_path(&bad, &plane),
        Err(TopologyError::NonFinite { point: 10 })
    );
    // Flatten every path into the knot plane: every crossing is at equal height (or on the
    // bar axis).
    for c in &cases {
        let flat: Vec<_> = c
            .path
            .iter()
            .map(|p| p - plane.e_n * (p - plane.origin).dot(&plane.e_n))
            .collect();
        let r = pdata_from_path(&flat, &plane);
        assert!(
            matches!(
                r,
                Err(TopologyError::OnBarAxis { .. } | TopologyError::EqualHeights { .. })
            ),
            "case {}: {r:?}",
            c.name
        );
    }
}
