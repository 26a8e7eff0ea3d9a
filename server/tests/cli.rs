//! The `flyknot` command line as a user runs it: exit codes, output formats, and one clear
//! line per problem for invalid input.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_flyknot");

fn designs() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../designs")
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("the binary runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("flyknot-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

#[test]
fn check_exit_codes_follow_the_verdict() {
    let ok = run(&[
        "check",
        designs()
            .join("munter-hitch-experiment.json")
            .to_str()
            .expect("utf-8"),
    ]);
    assert_eq!(ok.status.code(), Some(0), "{}", text(&ok.stderr));
    let bad = run(&[
        "check",
        designs()
            .join("infeasible-demo.json")
            .to_str()
            .expect("utf-8"),
        "--json",
    ]);
    assert_eq!(bad.status.code(), Some(1));
    let verdict: serde_json::Value = serde_json::from_slice(&bad.stdout).expect("JSON verdict");
    assert_eq!(verdict["ok"], false);
    let codes: Vec<&str> = verdict["violations"]
        .as_array()
        .expect("violations")
        .iter()
        .filter_map(|v| v["code"].as_str())
        .collect();
    for code in [
        "link-too-short",
        "knot-unrealizable",
        "vehicle-cannot-hover",
        "spool-capacity",
        "knot-unused",
    ] {
        assert!(codes.contains(&code), "{code} missing from {codes:?}");
    }
}

#[test]
fn invalid_designs_exit_2_with_one_line_per_problem() {
    let dir = temp_dir("invalid");
    let text_in =
        std::fs::read_to_string(designs().join("munter-hitch-experiment.json")).expect("example");
    let mut d: serde_json::Value = serde_json::from_str(&text_in).expect("JSON");
    d["knots"][1]["bar"] = "b9".into();
    d["bars"][0]["to"] = d["bars"][0]["from"].clone();
    d["ropes"][0]["links"][0]["length_m"] = (-2.0).into();
    d["vehicles"][0]["id"] = "q1".into();
    d["knots"][0]["id"] = "k1".into();
    let path = dir.join("bad.json");
    std::fs::write(&path, d.to_string()).expect("write");
    let out = run(&["check", path.to_str().expect("utf-8")]);
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    let lines: Vec<&str> = err.lines().collect();
    for needle in [
        "knots[1].bar: unknown bar \"b9\"",
        "bars[0].to: bar has zero length",
        "ropes[0].links[0].length_m: must be positive",
        "knots[1].id: duplicate knot id \"k1\"",
    ] {
        assert!(
            lines.iter().any(|l| l.contains(needle)),
            "{needle} not in:\n{err}"
        );
    }
    assert!(
        lines
            .iter()
            .all(|l| l.starts_with(path.to_str().expect("utf-8"))),
        "every line names the file:\n{err}"
    );

    std::fs::write(&path, "{\"format\": ").expect("write");
    let out = run(&["plan", path.to_str().expect("utf-8")]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("malformed JSON"));

    let out = run(&["check", dir.join("missing.json").to_str().expect("utf-8")]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("cannot read the design"));
}

#[test]
fn plan_json_carries_the_contract_fields() {
    let out = run(&[
        "plan",
        designs()
            .join("munter-hitch-experiment.json")
            .to_str()
            .expect("utf-8"),
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let plan: serde_json::Value = serde_json::from_slice(&out.stdout).expect("plan JSON");
    let knot = &plan["knots"][1];
    assert_eq!(knot["type"], "munter-hitch");
    assert_eq!(
        knot["pdata"],
        serde_json::json!([[1, 2, 3, 4, 5], [4, 0, 0, 1, 0], [-1, 2, -3, 2, -1]])
    );
    assert_eq!(knot["cross_moves"].as_array().map(Vec::len), Some(4));
    for p in ["origin", "e_bar", "e_ad", "e_n"] {
        assert!(knot["plane"][p].is_array(), "plane.{p}");
    }
    for p in ["N", "SW", "SE", "S"] {
        assert!(knot["points"][p].is_array(), "points.{p}");
    }
    assert_eq!(knot["plane"]["e_bar"], serde_json::json!([0.0, -1.0, 0.0]));
    // The rope arrives along its catenary: 6.06 m over 6.03 m level, 9.84° above the chord.
    let e_ad: Vec<f64> = serde_json::from_value(knot["plane"]["e_ad"].clone()).expect("e_ad");
    let up = 9.84f64.to_radians();
    assert!(
        (e_ad[0] - up.cos()).abs() < 1e-4 && e_ad[1] == 0.0,
        "{e_ad:?}"
    );
    assert!((e_ad[2] - up.sin()).abs() < 1e-4, "{e_ad:?}");
    let c = &plan["links"][0]["catenary"];
    for f in [
        "a",
        "horizontal_tension",
        "tension_from",
        "tension_to",
        "sag",
        "points",
    ] {
        assert!(!c[f].is_null(), "catenary.{f}");
    }
    let segments = plan["vehicles"][0]["segments"]
        .as_array()
        .expect("segments");
    let kinds: Vec<&str> = segments.iter().filter_map(|s| s["kind"].as_str()).collect();
    for k in ["transit", "approach", "cross", "join"] {
        assert!(kinds.contains(&k), "{k} missing from {kinds:?}");
    }
    assert!(
        segments
            .iter()
            .filter(|s| s["kind"] != "cross")
            .all(|s| s["coefficients"].as_array().map(Vec::len) == Some(3))
    );
    assert_eq!(plan["feasibility"]["ok"], true);
}

#[test]
fn export_writes_one_csv_per_vehicle_and_refuses_bad_rates() {
    let dir = temp_dir("export");
    let design = designs().join("footbridge.json");
    let out = run(&[
        "export",
        design.to_str().expect("utf-8"),
        "--out",
        dir.to_str().expect("utf-8"),
        "--rate",
        "20",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    for v in ["q1", "q2", "q3"] {
        let csv = std::fs::read_to_string(dir.join(format!("{v}.csv"))).expect("a CSV per vehicle");
        let mut lines = csv.lines();
        assert_eq!(
            lines.next(),
            Some("t,x,y,z,vx,vy,vz,ax,ay,az,yaw,yaw_rate,rope_force")
        );
        let times: Vec<f64> = lines
            .map(|l| {
                l.split(',')
                    .next()
                    .and_then(|t| t.parse().ok())
                    .expect("time")
            })
            .collect();
        assert!(times.windows(2).all(|w| w[1] > w[0]), "times increase");
        assert!(
            times
                .windows(2)
                .take(10)
                .all(|w| (w[1] - w[0] - 0.05).abs() < 1e-9),
            "20 Hz"
        );
    }
    for rate in ["0", "NaN", "-5", "inf"] {
        let empty = temp_dir("bad-rate");
        let out = run(&[
            "export",
            design.to_str().expect("utf-8"),
            "--out",
            empty.to_str().expect("utf-8"),
            "--rate",
            rate,
        ]);
        assert_eq!(out.status.code(), Some(2), "rate {rate}");
        assert!(
            text(&out.stderr).contains("--rate"),
            "rate {rate}: {}",
            text(&out.stderr)
        );
        assert_eq!(
            std::fs::read_dir(&empty).expect("dir").count(),
            0,
            "nothing written for rate {rate}"
        );
    }
}

#[test]
fn knots_lists_the_library() {
    let out = run(&["knots", "--json"]);
    assert_eq!(out.status.code(), Some(0));
    let list: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let names: Vec<&str> = list
        .as_array()
        .expect("list")
        .iter()
        .filter_map(|k| k["name"].as_str())
        .collect();
    for n in [
        "anchor",
        "over-bar",
        "half-hitch",
        "munter-hitch",
        "clove-hitch",
        "round-turn",
        "girth-hitch",
    ] {
        assert!(names.contains(&n), "{n}");
    }
}

/// A reader that stops reading (`flyknot plan … --json | head -1`) ends the output quietly:
/// exit 0, nothing on standard error, no panic. The plan is far larger than a pipe holds, so
/// the writer does meet the closed pipe.
#[test]
fn a_closed_pipe_ends_the_output_quietly() {
    use std::io::{BufRead as _, BufReader};
    let canopy = designs().join("canopy.json");
    let mut child = Command::new(BIN)
        .args(["plan", canopy.to_str().unwrap(), "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert_eq!(first.trim(), "{");
    // The pipe's read end is dropped here, before the listing is written to the end.
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{:?}: {}",
        out.status,
        text(&out.stderr)
    );
    assert!(
        !text(&out.stderr).contains("panicked"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn a_design_is_an_object_not_a_positional_array() {
    let dir = temp_dir("array");
    let file = dir.join("array.json");
    std::fs::write(&file, "[\"flyknot/1\", \"name\"]").unwrap();
    let out = run(&["check", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("a design is a JSON object"),
        "{}",
        text(&out.stderr)
    );
}

/// Each knot's P-data read back from the settled rope of a `simulate` report (`points`, its
/// first rope's) with the library's topology code, independently of the simulation's own
/// reading: the stretch of rope within the knot's reach of its bar's axis (its S's distance,
/// in the plan's knot plane) around the point nearest the knot, read in that plane. It equals
/// the report's `pdata` (none where it reads none), and it is the design's P-data exactly when
/// the knot is reported `formed`.
fn assert_knots_read_back(design: &Path, report: &serde_json::Value, points: &[[f64; 3]]) {
    use flyknot::knot::plane::KnotPlane;
    use nalgebra::Point3;
    let plan = run(&["plan", design.to_str().expect("utf-8"), "--json"]);
    let plan: serde_json::Value = serde_json::from_slice(&plan.stdout).expect("plan JSON");
    let rope: Vec<Point3<f64>> = points.iter().map(|p| Point3::from(*p)).collect();
    let mut read_back = 0;
    for knot in report["knots"].as_array().expect("knots") {
        let planned = plan["knots"]
            .as_array()
            .expect("planned knots")
            .iter()
            .find(|k| k["id"] == knot["id"])
            .expect("the knot is planned");
        if planned["pdata"].is_null() {
            continue;
        }
        let plane: KnotPlane = serde_json::from_value(planned["plane"].clone()).expect("plane");
        let s: [f64; 3] = serde_json::from_value(planned["points"]["S"].clone()).expect("S");
        let reach = -plane.to_local(&Point3::from(s)).y;
        // Distance from the bar's axis (the plane's u axis).
        let off_axis = |p: &Point3<f64>| plane.to_local(p).yz().norm();
        let nearest = (0..rope.len())
            .min_by(|&a, &b| {
                (rope[a] - plane.origin)
                    .norm()
                    .total_cmp(&(rope[b] - plane.origin).norm())
            })
            .expect("points");
        let (mut first, mut last) = (nearest, nearest);
        while first > 0 && off_axis(&rope[first - 1]) < reach {
            first -= 1;
        }
        while last + 1 < rope.len() && off_axis(&rope[last + 1]) < reach {
            last += 1;
        }
        let read = flyknot::knot::topology::pdata_from_path(&rope[first..=last], &plane)
            .map_or(serde_json::Value::Null, |p| {
                serde_json::to_value(p).expect("P-data JSON")
            });
        assert_eq!(
            read, knot["pdata"],
            "knot {}: read back from points {first}..={last}",
            knot["id"]
        );
        assert_eq!(
            knot["formed"] == true,
            read == planned["pdata"],
            "knot {}",
            knot["id"]
        );
        read_back += 1;
    }
    assert!(read_back > 0, "no tied knot to read back");
}

/// `simulate` on the paper's experiment: the verdict's exit code follows `feasibility`, each
/// verdict follows the outcome it is about (a link's sag against its catenary, a knot's
/// slip), the settled rope read back independently from `ropes[].points` is anchored on its
/// bar and inextensible, the recording is written, and a bad design exits 2 as for `check`.
#[test]
fn simulate_reports_the_settled_rope_and_follows_the_verdict() {
    let dir = temp_dir("simulate");
    let design = designs().join("munter-hitch-experiment.json");
    let rrd = dir.join("sim.rrd");
    let out = run(&[
        "simulate",
        design.to_str().expect("utf-8"),
        "--json",
        "--record",
        rrd.to_str().expect("utf-8"),
    ]);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON report");
    let ok = report["feasibility"]["ok"].as_bool().expect("a verdict");
    assert_eq!(out.status.code(), Some(if ok { 0 } else { 1 }));
    assert!(report.get("frames").is_none(), "frames go to the recording");
    let violations = report["feasibility"]["violations"]
        .as_array()
        .expect("violations");
    let verdict = |code: &str, key: &str, id: &serde_json::Value| {
        violations
            .iter()
            .any(|v| v["code"] == code && &v[key] == id)
    };
    let link = &report["links"][0];
    let (sag, want) = (
        link["sag_m"].as_f64().expect("sag"),
        link["catenary_sag_m"].as_f64().expect("catenary sag"),
    );
    assert_eq!(
        (sag - want).abs() > 0.05 * want,
        verdict("sag-mismatch", "link", &link["id"]),
        "sag {sag} vs {want}"
    );
    for key in ["from", "to", "tension_from_n", "tension_to_n"] {
        assert!(!link[key].is_null(), "links[0].{key}");
    }
    // The text says how to learn the length of a link that sags off its catenary, and only
    // then.
    let said = text(&run(&["simulate", design.to_str().expect("utf-8")]).stdout);
    let hint = format!(
        "--knot {} --simulate 6 --plant rope --write",
        link["to"].as_str().expect("to")
    );
    assert_eq!(
        said.contains(&hint),
        verdict("sag-mismatch", "link", &link["id"]),
        "{said}"
    );
    for knot in report["knots"].as_array().expect("knots") {
        let slip = knot["slip_m"].as_f64().unwrap_or(0.0);
        assert_eq!(
            slip > 0.01,
            verdict("knot-slips", "knot", &knot["id"]),
            "{knot}"
        );
        assert_eq!(
            knot["formed"] == false,
            verdict("knot-not-formed", "knot", &knot["id"]),
            "{knot}"
        );
    }
    // The settled rope, read independently: it starts on the anchor bar's surface (the bar
    // along y at x = 0, z = 2 m, radius 2 cm, the rope's radius 2 mm) and its points are the
    // 2 cm segments it was paid out in (the last, towards the spool, shorter).
    let points: Vec<[f64; 3]> =
        serde_json::from_value(report["ropes"][0]["points"].clone()).expect("points");
    let first = points.first().expect("a point");
    assert!(
        (first[0].hypot(first[2] - 2.0) - 0.022).abs() < 1e-9,
        "{first:?}"
    );
    for w in points.windows(2).take(points.len() - 2) {
        let d = ((w[1][0] - w[0][0]).powi(2)
            + (w[1][1] - w[0][1]).powi(2)
            + (w[1][2] - w[0][2]).powi(2))
        .sqrt();
        assert!((d - 0.02).abs() < 1e-4, "a segment of {d} m");
    }
    let bytes = std::fs::read(&rrd).expect("the recording");
    assert!(bytes.len() > 1000);
    assert_knots_read_back(&design, &report, &points);

    let bad = dir.join("bad.json");
    std::fs::write(&bad, "{\"format\": ").expect("write");
    let out = run(&["simulate", bad.to_str().expect("utf-8")]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("malformed JSON"));
}
