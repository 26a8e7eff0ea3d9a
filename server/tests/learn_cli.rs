//! `flyknot learn` as a user runs it: the simulated learning as JSON, a step written to the
//! design, and bad inputs that leave the design file untouched.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn experiment() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../designs/munter-hitch-experiment.json")
}

fn flyknot(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flyknot"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// What a successful run printed.
fn printed(args: &[&str]) -> Vec<u8> {
    let out = flyknot(args);
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

/// What one trial of knot k1 of `design` on the rope plant printed, with `flag`
/// (`--json`, `--write`).
fn one_rope_trial(design: &str, flag: &str) -> Vec<u8> {
    printed(&[
        "learn",
        design,
        "--knot",
        "k1",
        "--simulate",
        "1",
        "--plant",
        "rope",
        flag,
    ])
}

/// What a successful run printed, read as JSON.
fn json_of(args: &[&str]) -> serde_json::Value {
    serde_json::from_slice(&printed(args)).expect("JSON")
}

/// A copy of the experiment design in a fresh folder.
fn copy() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join("munter.json");
    std::fs::copy(experiment(), &path).expect("copied");
    (dir, path)
}

#[test]
fn simulate_prints_the_iterations_as_json() {
    let design = experiment();
    let d = design.to_str().unwrap();
    let json = json_of(&["learn", d, "--knot", "k1", "--simulate", "5", "--json"]);
    let its = json["iterations"].as_array().expect("an iterations array");
    assert_eq!(its.len(), 5);
    for it in its {
        let alpha = it["alpha"].as_array().expect("alpha");
        assert_eq!(alpha.len(), 3);
        assert!(alpha[1].as_f64().unwrap() > 0.0 && alpha[2].as_f64().unwrap() > 0.0);
        assert!(it["length_error"].as_f64().unwrap().is_finite());
        assert!(it["lateral_error"].as_f64().unwrap().is_finite());
    }
    let length = |i: usize| its[i]["length_error"].as_f64().unwrap().abs();
    assert!(length(0) > 0.15, "the paper's initial error scale");
    assert!(length(4) < 0.02, "learned within four iterations");
    assert!(json.get("diverged").is_none());
}

#[test]
fn a_measured_step_is_written_to_the_design() {
    let (_dir, path) = copy();
    let p = path.to_str().unwrap();
    let out = flyknot(&[
        "learn",
        p,
        "--knot",
        "k1",
        "--length-error",
        "0.18",
        "--lateral-error",
        "-0.02",
        "--write",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("after:") && text.contains("predicted error"),
        "{text}"
    );
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let knot = &saved["knots"][1];
    assert!(
        knot["alpha"][1].as_f64().unwrap() > 0.2127,
        "pulls harder: {knot}"
    );
    let history = knot["learning"].as_array().expect("a history");
    assert_eq!(history.len(), 1);
    assert_eq!(history[0]["length_error_m"], 0.18);
    assert_eq!(history[0]["alpha_after"], knot["alpha"]);
    // The saved design is valid and learning goes on from it.
    let again = flyknot(&[
        "learn",
        p,
        "--knot",
        "k1",
        "--length-error",
        "0.01",
        "--lateral-error",
        "0",
        "--json",
    ]);
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    let o: serde_json::Value = serde_json::from_slice(&again.stdout).unwrap();
    assert_eq!(o["alpha_before"], knot["alpha"]);
}

#[test]
fn bad_input_exits_2_and_leaves_the_file_byte_identical() {
    let (_dir, path) = copy();
    let p = path.to_str().unwrap();
    let before = std::fs::read(&path).unwrap();
    let cases: [(&[&str], &str); 6] = [
        (
            &[
                "--knot",
                "k9",
                "--length-error",
                "0.1",
                "--lateral-error",
                "0",
            ],
            "no knot \"k9\"",
        ),
        (
            &[
                "--knot",
                "k0",
                "--length-error",
                "0.1",
                "--lateral-error",
                "0",
            ],
            "anchor",
        ),
        (
            &[
                "--knot",
                "k1",
                "--length-error",
                "NaN",
                "--lateral-error",
                "0",
            ],
            "length error",
        ),
        (
            &[
                "--knot",
                "k1",
                "--length-error",
                "0.1",
                "--lateral-error",
                "-7",
            ],
            "lateral error",
        ),
        (
            &[
                "--knot",
                "k1",
                "--length-error",
                "0.1",
                "--lateral-error",
                "0",
                "--step",
                "0",
            ],
            "step size",
        ),
        (
            &["--knot", "k1", "--length-error", "0.1"],
            "--lateral-error",
        ),
    ];
    for (args, says) in cases {
        let mut all = vec!["learn", p];
        all.extend_from_slice(args);
        all.push("--write");
        let out = flyknot(&all);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert_eq!(
            std::fs::read(&path).unwrap(),
            before,
            "{args:?} changed the file"
        );
    }
    let leftovers = std::fs::read_dir(path.parent().unwrap()).unwrap().count();
    assert_eq!(leftovers, 1, "no temporary file is left behind");
}

/// `--plant rope`: each trial is the rope simulation of the design, measured as §V-C measures
/// a knot. The first trial's errors are those `flyknot simulate` reports for the design: the
/// knot's place along its bar, and the rope length whose catenary between the link's ends
/// hangs with the settled sag, less the designed 6.06 m.
#[test]
fn the_rope_plant_measures_what_the_simulation_settles_to() {
    let design = experiment();
    let d = design.to_str().unwrap();
    let learned: serde_json::Value =
        serde_json::from_slice(&one_rope_trial(d, "--json")).expect("JSON");
    let first = &learned["iterations"][0];
    let out = flyknot(&["simulate", d, "--json"]);
    let sim: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let knot = sim["knots"]
        .as_array()
        .unwrap()
        .iter()
        .find(|k| k["id"] == "k1")
        .expect("k1 simulated");
    assert_eq!(first["lateral_error"], knot["lateral_m"]);
    let sag = sim["links"][0]["sag_m"].as_f64().unwrap();
    let plan: serde_json::Value =
        serde_json::from_slice(&flyknot(&["plan", d, "--json"]).stdout).expect("JSON");
    let points = plan["links"][0]["catenary"]["points"].as_array().unwrap();
    let end = |p: &serde_json::Value| {
        let c: Vec<f64> = p
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        nalgebra::Point3::new(c[0], c[1], c[2])
    };
    let length = flyknot::rope::catenary::length_for_sag(
        &end(&points[0]),
        &end(&points[points.len() - 1]),
        sag,
        0.012,
    )
    .unwrap();
    let dl = first["length_error"].as_f64().unwrap();
    assert!(
        (dl - (length - 6.06)).abs() < 1e-6,
        "{dl} vs {}",
        length - 6.06
    );
    // The plant is only for --simulate.
    let out = flyknot(&[
        "learn",
        d,
        "--knot",
        "k1",
        "--plant",
        "rope",
        "--length-error",
        "0",
        "--lateral-error",
        "0",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--simulate"));
}

/// `--simulate N --plant rope --write`: the parameters of the run's best trial go into the
/// design, with no history (the history holds the trials flown and measured), and the design
/// then lays as that trial did; the model plant, whose hidden parameters describe no real rope,
/// writes nothing.
#[test]
fn the_rope_plants_best_trial_is_written_and_lays_as_it_did() {
    let (_dir, path) = copy();
    let p = path.to_str().unwrap();
    let before = std::fs::read(&path).unwrap();
    let out = flyknot(&["learn", p, "--knot", "k1", "--simulate", "2", "--write"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--plant rope"));
    assert_eq!(
        std::fs::read(&path).unwrap(),
        before,
        "the model plant wrote"
    );
    // One trial learns nothing: the design stays as it was.
    let said = one_rope_trial(p, "--write");
    assert!(String::from_utf8_lossy(&said).contains("is unchanged"));
    assert_eq!(std::fs::read(&path).unwrap(), before, "one trial wrote");

    let learned = json_of(&[
        "learn",
        p,
        "--knot",
        "k1",
        "--simulate",
        "3",
        "--step",
        "0.25",
        "--plant",
        "rope",
        "--write",
        "--json",
    ]);
    let its = learned["iterations"].as_array().expect("iterations");
    let size = |it: &serde_json::Value| {
        let e = |k: &str| it[k].as_f64().unwrap();
        e("length_error").hypot(e("lateral_error"))
    };
    let best = its
        .iter()
        .reduce(|b, it| if size(it) < size(b) { it } else { b })
        .unwrap();
    assert!(
        size(best) < size(&its[0]),
        "learning gained nothing: {its:?}"
    );
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let knot = &saved["knots"][1];
    assert_eq!(knot["alpha"], best["alpha"]);
    assert!(
        knot.get("learning").is_none(),
        "a simulated history: {knot}"
    );
    // Laid with them, the knot sits where the best trial measured it, bit for bit.
    let sim: serde_json::Value =
        serde_json::from_slice(&flyknot(&["simulate", p, "--json"]).stdout).expect("JSON");
    let k1 = sim["knots"]
        .as_array()
        .unwrap()
        .iter()
        .find(|k| k["id"] == "k1")
        .expect("k1 simulated");
    assert_eq!(k1["lateral_m"], best["lateral_error"]);
}
