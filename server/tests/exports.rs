//! The exported flight plans read back by independent code: the polynomial pieces agree with
//! the setpoints, add up to the plan and join continuously; a crossing pair of vehicles is
//! delayed until it keeps its separation; bad requests leave no files behind.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_flyknot");
/// The position tolerance the poly format states for fitted arcs and merged pieces (m).
const ARC_TOLERANCE_M: f64 = 0.001;
/// The yaw tolerance the poly format states (rad).
const YAW_TOLERANCE_RAD: f64 = 0.01;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn crossing() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/crossing-pair.json")
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("the binary runs")
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("flyknot-exports-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn export(design: &Path, dir: &Path, format: &str) {
    export_with(design, dir, &["--format", format]);
}

/// `flyknot export DESIGN --out DIR` with `flags`, which must succeed.
fn export_with(design: &Path, dir: &Path, flags: &[&str]) {
    let mut args = vec![
        "export",
        design.to_str().expect("utf-8"),
        "--out",
        dir.to_str().expect("utf-8"),
    ];
    args.extend(flags);
    let out = run(&args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Rows of a CSV file by column name.
fn read_csv(path: &Path) -> Vec<HashMap<String, f64>> {
    let text = std::fs::read_to_string(path).expect("the file exists");
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .expect("a header")
        .split(',')
        .map(str::to_owned)
        .collect();
    lines
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split(',').map(|x| x.parse::<f64>().expect("a number")))
                .collect()
        })
        .collect()
}

/// A piece of the poly file: start time, duration, and 8 coefficients per x, y, z, yaw.
struct Piece {
    start: f64,
    duration: f64,
    c: [[f64; 8]; 4],
}

fn read_poly(path: &Path) -> Vec<Piece> {
    let text = std::fs::read_to_string(path).expect("the file exists");
    let mut lines = text.lines();
    let header = lines.next().expect("a header");
    let mut expected = vec!["Duration".to_owned()];
    for axis in ["x", "y", "z", "yaw"] {
        expected.extend((0..8).map(|k| format!("{axis}^{k}")));
    }
    assert_eq!(header, expected.join(","));
    let mut start = 0.0;
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().expect("a number")).collect();
            assert_eq!(v.len(), 33, "Duration and 32 coefficients");
            let mut c = [[0.0; 8]; 4];
            for (a, axis) in c.iter_mut().enumerate() {
                axis.copy_from_slice(&v[1 + 8 * a..9 + 8 * a]);
            }
            let p = Piece {
                start,
                duration: v[0],
                c,
            };
            start += v[0];
            p
        })
        .collect()
}

fn horner(c: &[f64; 8], s: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &k| acc * s + k)
}

fn derivative(c: &[f64; 8], s: f64) -> f64 {
    (1..8).rev().fold(0.0, |acc, k| acc * s + k as f64 * c[k])
}

impl Piece {
    fn at(&self, t: f64) -> [f64; 4] {
        let s = t - self.start;
        [0, 1, 2, 3].map(|a| horner(&self.c[a], s))
    }
}

/// The piece active at `t`: the last one starting at or before it.
fn piece_at(pieces: &[Piece], t: f64) -> &Piece {
    let i = pieces.partition_point(|p| p.start <= t);
    &pieces[i.saturating_sub(1)]
}

fn wrap(a: f64) -> f64 {
    let a = a.rem_euclid(std::f64::consts::TAU);
    if a > std::f64::consts::PI {
        a - std::f64::consts::TAU
    } else {
        a
    }
}

#[test]
fn poly_pieces_agree_with_the_setpoints_add_up_to_the_plan_and_join_continuously() {
    for design in [root().join("designs/canopy.json"), crossing()] {
        let dir = temp_dir(design.file_stem().and_then(|s| s.to_str()).expect("name"));
        for format in ["csv", "poly", "json"] {
            export(&design, &dir, format);
        }
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .expect("the folder")
            .map(|e| e.expect("an entry").path())
            .filter(|p| p.to_string_lossy().ends_with(".poly.csv"))
            .collect();
        files.sort();
        assert!(!files.is_empty());
        for poly in files {
            let id = poly
                .file_name()
                .and_then(|n| n.to_str())
                .expect("name")
                .trim_end_matches(".poly.csv")
                .to_owned();
            let pieces = read_poly(&poly);
            let rows = read_csv(&dir.join(format!("{id}.csv")));
            let plan: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(dir.join(format!("{id}.json"))).expect("json"),
            )
            .expect("JSON");
            assert_eq!(plan["frame"], "enu");
            let duration = plan["duration"].as_f64().expect("duration");
            let total: f64 = pieces.iter().map(|p| p.duration).sum();
            assert!(
                (total - duration).abs() < 1e-9,
                "{id}: pieces last {total} s, the plan {duration} s"
            );
            // Every setpoint within the stated bound: the fitted arcs, and the pieces merged
            // across segments (minimum-jerk pieces left alone are exact, which the bound holds).
            let (mut worst, mut yaw_worst) = (0.0f64, 0.0f64);
            for row in &rows {
                let t = row["t"];
                let [x, y, z, yaw] = piece_at(&pieces, t).at(t);
                let err =
                    ((x - row["x"]).powi(2) + (y - row["y"]).powi(2) + (z - row["z"]).powi(2))
                        .sqrt();
                worst = worst.max(err);
                yaw_worst = yaw_worst.max(wrap(yaw - row["yaw"]).abs());
            }
            assert!(
                worst <= ARC_TOLERANCE_M,
                "{id}: the pieces differ from the CSV by {worst} m"
            );
            assert!(
                yaw_worst <= YAW_TOLERANCE_RAD + 1e-9,
                "{id}: yaw differs by {yaw_worst} rad"
            );
            for w in pieces.windows(2) {
                let (a, b) = (&w[0], &w[1]);
                let end = a.at(a.start + a.duration);
                let start = b.at(b.start);
                for axis in 0..4 {
                    assert!(
                        (end[axis] - start[axis]).abs() < 1e-9,
                        "{id}: axis {axis} jumps at t = {}",
                        b.start
                    );
                }
                for axis in 0..3 {
                    let v0 = derivative(&a.c[axis], a.duration);
                    let v1 = derivative(&b.c[axis], 0.0);
                    assert!(
                        (v0 - v1).abs() < 1e-6,
                        "{id}: velocity {axis} jumps at t = {}",
                        b.start
                    );
                }
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn a_crossing_pair_is_delayed_until_the_exported_setpoints_keep_their_separation() {
    let dir = temp_dir("separation");
    export(&crossing(), &dir, "csv");
    export(&crossing(), &dir, "json");
    let design: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(crossing()).expect("fixture")).expect("JSON");
    let separation = design["vehicles"][0]["separation_m"]
        .as_f64()
        .expect("separation");
    let q1 = read_csv(&dir.join("q1.csv"));
    let q2 = read_csv(&dir.join("q2.csv"));
    let plan2: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("q2.json")).expect("json"))
            .expect("JSON");
    let delays = plan2["delays"].as_array().expect("delays");
    assert!(!delays.is_empty(), "q2 gives way to q1");
    assert_eq!(delays[0]["gives_way_to"], "q1");
    assert!(
        delays[0]["reason"]
            .as_str()
            .expect("reason")
            .contains("give way to vehicle q1")
    );
    // Positions at a time; each vehicle stays where it landed after its end.
    let at = |rows: &[HashMap<String, f64>], i: usize| {
        let r = rows.get(i).or(rows.last()).expect("rows");
        [r["x"], r["y"], r["z"]]
    };
    let min_distance = |a: &[HashMap<String, f64>], b: &[HashMap<String, f64>]| {
        (0..a.len().max(b.len()))
            .map(|i| {
                let (p, q) = (at(a, i), at(b, i));
                ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
            })
            .fold(f64::INFINITY, f64::min)
    };
    let scheduled = min_distance(&q1, &q2);
    assert!(
        scheduled >= separation,
        "the vehicles come within {scheduled} m; they need {separation} m"
    );
    // Without its holds (the rows inside them dropped), q2 would collide with q1.
    let holds: Vec<(f64, f64)> = delays
        .iter()
        .map(|d| {
            (
                d["t"].as_f64().expect("t"),
                d["duration"].as_f64().expect("duration"),
            )
        })
        .collect();
    let plain: Vec<HashMap<String, f64>> = q2
        .iter()
        .filter(|r| {
            !holds
                .iter()
                .any(|(t, h)| r["t"] > *t + 1e-9 && r["t"] < t + h - 1e-9)
        })
        .cloned()
        .collect();
    let unscheduled = min_distance(&q1, &plain);
    assert!(
        unscheduled < separation,
        "the plain schedule keeps {unscheduled} m: the test design must collide"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn ned_swaps_east_and_north_and_flips_height_and_heading() {
    let enu = temp_dir("enu");
    let ned = temp_dir("ned");
    let design = root().join("designs/munter-hitch-experiment.json");
    export(&design, &enu, "csv");
    export_with(&design, &ned, &["--frame", "ned"]);
    let (a, b) = (read_csv(&enu.join("q1.csv")), read_csv(&ned.join("q1.csv")));
    assert_eq!(a.len(), b.len());
    for (e, n) in a.iter().zip(&b) {
        assert_eq!((n["x"], n["y"], n["z"]), (e["y"], e["x"], -e["z"]));
        assert_eq!((n["vx"], n["vz"]), (e["vy"], -e["vz"]));
        assert!(wrap(n["yaw"] - (std::f64::consts::FRAC_PI_2 - e["yaw"])).abs() < 1e-8);
        assert_eq!(n["yaw_rate"], -e["yaw_rate"]);
    }
    for d in [enu, ned] {
        let _ = std::fs::remove_dir_all(d);
    }
}

#[test]
fn bad_requests_get_one_clear_error_and_leave_no_files() {
    let design = root().join("designs/canopy.json");
    let design = design.to_str().expect("utf-8");
    let dir = temp_dir("bad");
    let d = dir.to_str().expect("utf-8");
    for (args, needle) in [
        (vec!["--format", "xml"], "unknown export format \"xml\""),
        (vec!["--rate", "0"], "found 0"),
        (vec!["--rate", "NaN"], "found NaN"),
        (vec!["--frame", "ecef"], "unknown frame \"ecef\""),
    ] {
        let mut all = vec!["export", design, "--out", d];
        all.extend(args);
        let out = run(&all);
        assert_eq!(out.status.code(), Some(2), "{all:?}");
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(needle),
            "{all:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(!dir.exists(), "{all:?} created the output folder");
    }
    // An output folder that cannot be created (a file is in the way).
    std::fs::create_dir_all(&dir).expect("dir");
    let blocker = dir.join("file");
    std::fs::write(&blocker, "x").expect("write");
    let inside = blocker.join("out");
    let out = run(&["export", design, "--out", inside.to_str().expect("utf-8")]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot create the output folder"));
    // A file that cannot be written (a folder has its name): nothing temporary is left.
    let target = dir.join("set");
    std::fs::create_dir_all(target.join("q2.poly.csv")).expect("dir");
    let out = run(&[
        "export",
        design,
        "--out",
        target.to_str().expect("utf-8"),
        "--format",
        "poly",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("q2.poly.csv: cannot write"));
    let left: Vec<String> = std::fs::read_dir(&target)
        .expect("dir")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp"))
        .collect();
    assert!(left.is_empty(), "temporary files left: {left:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A plan flown slowly and exported at a high rate would be 10⁷ rows: refused before anything
/// is sampled, naming the rate, the limit and the rate that would fit; that rate works.
#[test]
fn an_export_too_large_is_refused_naming_the_rate() {
    let text = std::fs::read_to_string(root().join("designs/munter-hitch-experiment.json"))
        .expect("design");
    let mut design: serde_json::Value = serde_json::from_str(&text).expect("json");
    design["vehicles"][0]["speed_max"] = serde_json::json!(0.05);
    let dir = temp_dir("too-large");
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("slow.json");
    std::fs::write(&path, design.to_string()).expect("write");
    let out_dir = dir.join("out");
    let p = path.to_str().expect("utf-8");
    let o = out_dir.to_str().expect("utf-8");
    let out = run(&["export", p, "--out", o, "--rate", "10000"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(err.contains("rate: 10000 Hz gives"), "{err}");
    assert!(
        err.contains("more than the 2000000 an export may hold"),
        "{err}"
    );
    assert!(!out_dir.exists(), "a refused export created its folder");
    // The rate it names fits.
    let fits: String = err
        .split("a rate of at most ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .expect("a rate")
        .to_owned();
    let out = run(&["export", p, "--out", o, "--rate", &fits]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The `crazyflie` format of every example design: per vehicle, parts of at most 31 pieces (and
/// of 7 when asked), back to back from take-off, each starting in the state its manifest gives
/// and where the previous part ends; the pieces are the `poly` file's, so the existing format
/// is unchanged; and evaluated in 32-bit floats, as the firmware stores and evaluates them,
/// every part stays within 1 mm of the planned setpoints.
#[test]
fn crazyflie_parts_fit_the_memory_join_up_and_hold_in_float32() {
    for name in ["munter-hitch-experiment", "canopy", "footbridge"] {
        let design = root().join(format!("designs/{name}.json"));
        for max in [31usize, 7] {
            let dir = temp_dir(&format!("cf-{name}-{max}"));
            let max_pieces = max.to_string();
            export_with(
                &design,
                &dir,
                &["--format", "crazyflie", "--max-pieces", &max_pieces],
            );
            export(&design, &dir, "poly");
            export(&design, &dir, "csv");
            let mut vehicles = 0;
            for entry in std::fs::read_dir(&dir).expect("dir") {
                let folder = entry.expect("entry").path();
                if !folder.is_dir() {
                    continue;
                }
                vehicles += 1;
                let vehicle = folder.file_name().unwrap().to_string_lossy().into_owned();
                let manifest: serde_json::Value = serde_json::from_str(
                    &std::fs::read_to_string(folder.join("manifest.json")).expect("manifest"),
                )
                .expect("json");
                assert_eq!(manifest["vehicle"], vehicle.as_str());
                assert_eq!(manifest["frame"], "enu");
                assert_eq!(manifest["max_pieces"], max);
                let whole = read_poly(&dir.join(format!("{vehicle}.poly.csv")));
                let parts = manifest["parts"].as_array().expect("parts");
                let (mut t, mut all) = (0.0f64, Vec::new());
                for (k, part) in parts.iter().enumerate() {
                    assert_eq!(part["file"], format!("part-{k}.csv"));
                    let pieces = read_poly(&folder.join(format!("part-{k}.csv")));
                    assert!(
                        !pieces.is_empty() && pieces.len() <= max,
                        "{} pieces",
                        pieces.len()
                    );
                    assert_eq!(part["pieces"], pieces.len());
                    let t_start = part["t_start"].as_f64().unwrap();
                    let duration = part["duration"].as_f64().unwrap();
                    assert!(
                        (t_start - t).abs() < 1e-9,
                        "part {k} starts at {t_start}, not {t}"
                    );
                    let sum: f64 = pieces.iter().map(|p| p.duration).sum();
                    assert!((sum - duration).abs() < 1e-9);
                    let first = &pieces[0];
                    let start = &part["start"];
                    for a in 0..3 {
                        let pos = start["pos"][a].as_f64().unwrap();
                        assert!((pos - first.c[a][0]).abs() < 1e-12);
                        assert!((start["vel"][a].as_f64().unwrap() - first.c[a][1]).abs() < 1e-12);
                        assert!(
                            (start["acc"][a].as_f64().unwrap() - 2.0 * first.c[a][2]).abs() < 1e-12
                        );
                    }
                    // Where the previous part ends.
                    if let Some(prev) = all.last() {
                        let prev: &Piece = prev;
                        let end = prev.at(prev.start + prev.duration);
                        for a in 0..3 {
                            let pos = start["pos"][a].as_f64().unwrap();
                            assert!((end[a] - pos).abs() < 1e-6, "part {k} jumps: {end:?}");
                        }
                    }
                    for p in pieces {
                        all.push(Piece {
                            start: t + (p.start),
                            ..p
                        });
                    }
                    t += duration;
                }
                // The parts are the poly file's pieces, split.
                assert_eq!(all.len(), whole.len());
                for (a, b) in all.iter().zip(&whole) {
                    assert!(a.duration == b.duration && a.c == b.c);
                }
                // In float32, as the firmware evaluates: within 1 mm of the setpoints.
                let mut worst = 0.0f64;
                for row in read_csv(&dir.join(format!("{vehicle}.csv"))) {
                    let t = row["t"];
                    let p = piece_at(&all, t);
                    let s = (t - p.start).clamp(0.0, p.duration) as f32;
                    for (a, axis) in ["x", "y", "z"].iter().enumerate() {
                        let v = p.c[a]
                            .iter()
                            .rev()
                            .fold(0.0f32, |acc, &k| acc * s + k as f32);
                        worst = worst.max((f64::from(v) - row[*axis]).abs());
                    }
                }
                assert!(worst <= 1e-3, "{name} {vehicle}: {worst} m in float32");
            }
            assert!(vehicles > 0);
            let _ = std::fs::remove_dir_all(&dir);
        }
    }
}
