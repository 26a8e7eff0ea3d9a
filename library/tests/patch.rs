//! A scene patch for a one-bar edit of a planned 200-knot design is a small part of the whole
//! scene: the edit changes the knots and links around one bar and one vehicle's path of four,
//! and of that path only the pieces near the edit; its later pieces only start later.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use flyknot::Design;
use flyknot::design::edit::Edit;
use flyknot::output::patch::{PathChange, Samples, ScenePatch};
use flyknot::output::scene::Scene;
use flyknot::output::wire::{self, ServerMsg};

#[path = "../benches/synthetic.rs"]
mod synthetic;

fn planned(d: &Design, revision: &str) -> Scene {
    Scene::build(revision, d, &flyknot::plan(d).unwrap())
}

#[test]
fn a_one_bar_edit_patch_is_small() {
    let design = synthetic::grid(200);
    let before = planned(&design, "r1");
    let mut moved = design.clone();
    let bar = &design.bars[1];
    let up = |p: [f64; 3]| [p[0], p[1], p[2] + 0.01];
    Edit::MoveBar {
        id: bar.id.clone(),
        from: up(bar.from),
        to: up(bar.to),
    }
    .apply(&mut moved)
    .unwrap();
    let after = planned(&moved, "r2");
    let patch = ScenePatch::between(&before, &after);
    assert_eq!(patch.apply(&before).as_ref(), Ok(&after));
    assert_eq!(patch.vehicles.changed.len(), 1, "one vehicle of four");
    // The re-flown vehicle's path goes by pieces: the samples of the pieces the edit only
    // moved in time are kept, most of the path's.
    let (index, change) = &patch.vehicles.changed[0];
    let PathChange::Pieces { samples, .. } = change else {
        panic!("the path is sent whole");
    };
    let count = |kept: bool| -> u64 {
        samples
            .iter()
            .map(|run| match run {
                Samples::Kept { count, .. } if kept => *count,
                Samples::New { times, .. } if !kept => times.len() as u64,
                _ => 0,
            })
            .sum()
    };
    let path = &after.vehicles[*index as usize];
    assert_eq!(count(true) + count(false), path.samples() as u64);
    assert!(
        count(false) * 4 < count(true),
        "{} samples new, {} kept",
        count(false),
        count(true)
    );
    let whole = wire::encode(&ServerMsg::Scene(after.clone()))
        .unwrap()
        .len();
    let path_bytes = wire::encode(path).unwrap().len();
    let part = wire::encode(&ServerMsg::Patch(patch.clone()))
        .unwrap()
        .len();
    println!(
        "one-bar edit of a 200-knot design: patch {part} bytes, whole scene {whole} bytes ({:.1} %); \
         the re-flown path {path_bytes} bytes, {} of its {} samples sent",
        100.0 * part as f64 / whole as f64,
        count(false),
        path.samples()
    );
    assert!(
        part * 4 < path_bytes,
        "patch {part} bytes, path {path_bytes} bytes"
    );
}

#[test]
fn a_scene_drawn_after_the_last_one_is_the_scene_drawn_afresh() {
    let design = synthetic::grid(200);
    let plan = flyknot::plan(&design).unwrap();
    let before = Scene::build("r1", &design, &plan);
    let mut moved = design.clone();
    moved.bars[1].from[2] += 0.01;
    moved.bars[1].to[2] += 0.01;
    // The last knot's vehicle gets a new violation time too: its path must be drawn again.
    moved.vehicles[3].speed_max = 0.5;
    let replanned = flyknot::plan(&moved).unwrap();
    let fresh = Scene::build("r2", &moved, &replanned);
    let after = Scene::build_after(Some((&plan, &before)), "r2", &moved, &replanned);
    assert_eq!(after, fresh);
    let reused = before
        .vehicles
        .iter()
        .zip(&fresh.vehicles)
        .filter(|(a, b)| a == b)
        .count();
    assert_eq!(reused, 2, "two of four vehicles unchanged");
}
