//! Rendering tests of the editor: the real UI and the real 3D renderer, drawn headless with
//! wgpu (Mesa's lavapipe on machines without a GPU) and compared with committed snapshots
//! (`tests/snapshots/`, `UPDATE_SNAPSHOTS=1` rewrites them). Pixel tests check the colours of
//! known elements, so a wrong scene fails even where a snapshot would be regenerated.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use egui::Vec2;
use egui_kittest::kittest::{Queryable as _, by};
use egui_kittest::{Harness, SnapshotOptions};
use flyknot::Design;
use flyknot::design::edit::{Edit, LearnReport, LearnTrial};
use flyknot::output::scene::Scene;
use flyknot::output::simulated::SimulatedView;
use flyknot::output::wire::{ClientMsg, ServerMsg, Viewer};
use flyknot::rope::sim::{SimParams, simulate};
use flyknot_web::app::App;
use flyknot_web::editor::{Field, Selection};
use flyknot_web::{geometry, learn, palette, render};

const MUNTER: &str = include_str!("../../designs/munter-hitch-experiment.json");
const INFEASIBLE: &str = include_str!("../../designs/infeasible-demo.json");
const CANOPY: &str = include_str!("../../designs/canopy.json");
const SIZE: Vec2 = Vec2::new(1100.0, 700.0);

fn scene_of(json: &str) -> Scene {
    let design = Design::from_json(json).expect("example design parses");
    scene_of_design(&design)
}

fn scene_of_design(design: &Design) -> Scene {
    let plan = flyknot::plan(design).expect("example design plans");
    Scene::build("rev-test", design, &plan)
}

fn app_with(scene: Scene) -> App {
    let mut app = App::new("munter-hitch-experiment");
    app.editor.receive(ServerMsg::Welcome {
        viewer: 1,
        revision: scene.revision.clone(),
    });
    app.editor.receive(ServerMsg::Scene(scene));
    app.editor.receive(ServerMsg::Presence {
        viewers: vec![
            Viewer {
                id: 1,
                name: "me".into(),
            },
            Viewer {
                id: 2,
                name: "ana".into(),
            },
        ],
    });
    app
}

fn harness(app: App) -> Harness<'static, App> {
    let rs = egui_kittest::wgpu::create_render_state(
        egui_kittest::wgpu::default_wgpu_setup(),
        egui_wgpu::RendererOptions::PREDICTABLE,
    );
    render::install(&rs);
    Harness::builder()
        .with_size(SIZE)
        .renderer(egui_kittest::wgpu::WgpuTestRenderer::from_render_state(rs))
        .build_ui_state(|ui, app: &mut App| app.ui(ui), app)
}

/// Snapshots tolerate the small differences between software rasterizers.
fn options() -> SnapshotOptions {
    SnapshotOptions::new().threshold(2.0).max_failed_pixels(400)
}

/// The pixel (RGB) at a point of the UI (points).
fn pixel(img: &image::RgbaImage, p: egui::Pos2, ppp: f32) -> [u8; 3] {
    let (x, y) = ((p.x * ppp).round() as u32, (p.y * ppp).round() as u32);
    let px = img.get_pixel(x.min(img.width() - 1), y.min(img.height() - 1));
    [px[0], px[1], px[2]]
}

/// True when `got` is `want` under the renderer's shading (between 0.5 and 1.0 of it), in
/// any of the pixels around.
fn shaded(img: &image::RgbaImage, p: egui::Pos2, ppp: f32, want: [u8; 4]) -> bool {
    (-2..=2).any(|dx| {
        (-2..=2).any(|dy| {
            let got = pixel(img, p + Vec2::new(dx as f32, dy as f32), ppp);
            (50..=100).any(|s| {
                (0..3).all(|k| {
                    (f32::from(got[k]) - f32::from(want[k]) * s as f32 / 100.0).abs() <= 14.0
                })
            })
        })
    })
}

#[test]
fn the_munter_experiment_is_drawn() {
    let mut h = harness(app_with(scene_of(MUNTER)));
    h.run();
    h.snapshot_options("munter_scene", &options());
}

#[test]
fn ropes_and_bars_have_their_colours_where_they_are_drawn() {
    let scene = scene_of(MUNTER);
    let (lo, hi) = geometry::tension_range(&scene);
    let link = scene.links[0].clone();
    let mut h = harness(app_with(scene));
    h.run();
    let img = h.render().expect("renders");
    let ppp = h.ctx.pixels_per_point();
    let anchors = h.state().view.anchors.clone();
    let (_, rope) = anchors
        .rope_mid
        .iter()
        .find(|(i, _)| *i == 0)
        .expect("the rope is on screen");
    let mid = geometry::tensions_along(&link)[link.catenary.as_ref().unwrap().points.len() / 6];
    assert!(
        shaded(&img, *rope, ppp, palette::tension(mid, lo, hi)),
        "the rope at {rope:?} is {:?}, not its tension colour",
        pixel(&img, *rope, ppp)
    );
    for (i, bar) in &anchors.bar_mid {
        assert!(
            shaded(&img, *bar, ppp, palette::BAR),
            "bar {i} at {bar:?} is {:?}",
            pixel(&img, *bar, ppp)
        );
    }
    // Somewhere away from everything the background shows.
    let view = h.state().view.anchors.bar_mid[0].1;
    let empty = egui::Pos2::new(view.x, 80.0);
    assert!(
        shaded(&img, empty, ppp, palette::BACKGROUND),
        "{:?}",
        pixel(&img, empty, ppp)
    );
}

#[test]
fn the_inspector_sends_a_link_length_and_shows_a_refusal() {
    let scene = scene_of(MUNTER);
    let link = scene.links[0].clone();
    let mut app = app_with(scene);
    app.editor.selection = Some(Selection::Link(link.id.clone()));
    let mut h = harness(app);
    h.run();
    let current = format!("{:.3}", link.length_m);
    let input = || by().role(egui::accesskit::Role::TextInput).value(&current);
    h.get(input()).focus();
    h.run_steps(2);
    h.key_combination_modifiers(egui::Modifiers::COMMAND, &[egui::Key::A]);
    h.get(input()).type_text("5.9");
    h.run_steps(2);
    h.key_press(egui::Key::Enter);
    h.run_steps(2);
    let sent = h.state_mut().editor.outbox.drain(..).collect::<Vec<_>>();
    let [ClientMsg::Edit { seq, base, edit }] = sent.as_slice() else {
        panic!("expected one edit, got {sent:?}");
    };
    assert_eq!(base, "rev-test");
    assert_eq!(
        edit,
        &Edit::SetLinkLength {
            rope: link.rope.clone(),
            to: link.to.clone(),
            length_m: 5.9
        }
    );
    h.state_mut().editor.receive(ServerMsg::Refused {
        seq: *seq,
        reason: "ropes[0].links[0].length_m: 5.9 m is shorter than the chord 6.03 m".into(),
    });
    h.run_steps(3);
    assert!(
        h.state()
            .editor
            .refusals
            .contains_key(&Field::LinkLength(link.id.clone()))
    );
    h.get_by_label_contains("shorter than the chord");
    h.snapshot_options("inspector_refusal", &options());
}

#[test]
fn the_selected_knot_shows_its_plane_and_points() {
    let scene = scene_of(MUNTER);
    let knot = scene
        .knots
        .iter()
        .find(|k| k.kind == "munter-hitch")
        .unwrap()
        .id
        .clone();
    let mut app = app_with(scene);
    app.editor.selection = Some(Selection::Knot(knot));
    let mut h = harness(app);
    h.run();
    h.snapshot_options("knot_selected", &options());
}

#[test]
fn the_timeline_shows_the_vehicle_and_the_rope_behind_it() {
    let scene = scene_of(MUNTER);
    let half = flyknot_web::editor::duration(&scene) * 0.5;
    let mut app = app_with(scene);
    app.editor.timeline.t = Some(half);
    let mut h = harness(app);
    h.run();
    h.snapshot_options("timeline_half", &options());
}

#[test]
fn a_violation_click_frames_it() {
    let scene = scene_of(INFEASIBLE);
    assert!(!scene.feasible);
    let first = scene.violations[0].clone();
    let mut h = harness(app_with(scene));
    h.run();
    h.get_by_label_contains(&first.message).click();
    h.run();
    assert!(
        h.state().editor.selection.is_some(),
        "{first:?} selected nothing"
    );
    h.snapshot_options("violation_framed", &options());
}

/// Types `text` into the input labelled `label`.
fn type_into(h: &mut Harness<'static, App>, label: &str, text: &str) {
    h.get_by_label(label).focus();
    h.run_steps(2);
    h.key_combination_modifiers(egui::Modifiers::COMMAND, &[egui::Key::A]);
    h.get_by_label(label).type_text(text);
    h.run_steps(2);
}

#[test]
fn the_learning_panel_sends_a_trial_and_shows_the_answers() {
    // Two trials already recorded, so that the plot has a history.
    let mut design = Design::from_json(MUNTER).expect("example design parses");
    for (dl, dy) in [(0.08, -0.03), (0.03, -0.01)] {
        Edit::Learn(LearnTrial {
            knot: "k1".into(),
            length_error_m: dl,
            lateral_error_m: dy,
            step: 1.0,
        })
        .apply(&mut design)
        .expect("the example knot learns");
    }
    let mut app = app_with(scene_of_design(&design));
    app.editor.selection = Some(Selection::Knot("k1".into()));
    let mut h = harness(app);
    h.run();
    type_into(&mut h, learn::LENGTH_LABEL, "0.012");
    type_into(&mut h, learn::LATERAL_LABEL, "-0.004");
    h.get_by_label("Save trial").click();
    h.run_steps(2);
    let trial = LearnTrial {
        knot: "k1".into(),
        length_error_m: 0.012,
        lateral_error_m: -0.004,
        step: 1.0,
    };
    let sent = h.state_mut().editor.outbox.drain(..).collect::<Vec<_>>();
    let [ClientMsg::Edit { seq, base, edit }] = sent.as_slice() else {
        panic!("expected one edit, got {sent:?}");
    };
    assert_eq!(base, "rev-test");
    assert_eq!(edit, &Edit::Learn(trial.clone()));
    h.state_mut().editor.receive(ServerMsg::Refused {
        seq: *seq,
        reason:
            "the learning step cannot be taken: knot \"k1\": the model's Jacobian is rank deficient"
                .into(),
    });
    h.run_steps(3);
    assert!(
        h.state()
            .editor
            .refusals
            .contains_key(&Field::Learn("k1".into()))
    );
    h.get_by_label_contains("rank deficient");
    // A preview is answered with the step, not saved.
    h.get_by_label("Preview").click();
    h.run_steps(2);
    let sent = h.state_mut().editor.outbox.drain(..).collect::<Vec<_>>();
    let [ClientMsg::Preview { seq, trial: asked }] = sent.as_slice() else {
        panic!("expected one preview, got {sent:?}");
    };
    assert_eq!(asked, &trial);
    let outcome = trial.outcome(&design).expect("the step is taken");
    h.state_mut().editor.receive(ServerMsg::Learned {
        seq: *seq,
        report: LearnReport::of(&outcome, false),
    });
    h.run_steps(3);
    assert!(h.state().editor.pending.is_empty());
    assert!(h.state().editor.refusals.is_empty());
    h.get_by_label("updated α");
    h.get_by_label("preview: not saved");
    h.get_by_label_contains("Error per iteration (2 trials)");
    h.snapshot_options("learning_panel", &options());
}

#[test]
fn the_vehicle_inspector_reorders_and_reassigns_ropes() {
    let mut design = Design::from_json(CANOPY).expect("example design parses");
    Edit::SetRopeVehicle {
        rope: "east".into(),
        from: "q2".into(),
        to: "q1".into(),
    }
    .apply(&mut design)
    .expect("q1 can lay both ropes");
    let mut app = app_with(scene_of_design(&design));
    app.editor.selection = Some(Selection::Vehicle("q1".into()));
    let mut h = harness(app);
    h.run();
    h.get_all_by_label("Later")
        .next()
        .expect("the first rope can be laid later")
        .click();
    h.run_steps(2);
    let sent = h.state_mut().editor.outbox.drain(..).collect::<Vec<_>>();
    let [ClientMsg::Edit { seq, edit, .. }] = sent.as_slice() else {
        panic!("expected one edit, got {sent:?}");
    };
    assert_eq!(
        edit,
        &Edit::MoveRope {
            rope: "west".into(),
            vehicle: "q1".into(),
            index: 1
        }
    );
    h.state_mut().editor.receive(ServerMsg::Refused {
        seq: *seq,
        reason: "vehicle \"q1\" lays 2 ropes: place 1 is out of range".into(),
    });
    h.run_steps(3);
    h.get_by_label_contains("out of range");
    h.get_all_by_label("laid by")
        .last()
        .expect("the second rope has a vehicle menu")
        .click();
    h.run_steps(2);
    h.get_by_label("q2").click();
    h.run_steps(2);
    let sent = h.state_mut().editor.outbox.drain(..).collect::<Vec<_>>();
    let [ClientMsg::Edit { edit, .. }] = sent.as_slice() else {
        panic!("expected one edit, got {sent:?}");
    };
    assert_eq!(
        edit,
        &Edit::SetRopeVehicle {
            rope: "east".into(),
            from: "q1".into(),
            to: "q2".into()
        }
    );
    h.snapshot_options("vehicle_ropes", &options());
}

/// Pixels of the image that are `want` under the renderer's shading.
fn count_shaded(img: &image::RgbaImage, want: [u8; 4]) -> usize {
    img.pixels()
        .filter(|px| {
            (50..=100).any(|s| {
                (0..3).all(|k| {
                    (f32::from(px[k]) - f32::from(want[k]) * s as f32 / 100.0).abs() <= 14.0
                })
            })
        })
        .count()
}

#[test]
fn simulate_draws_the_simulated_rope_and_lists_its_verdicts() {
    let design = Design::from_json(MUNTER).expect("example design parses");
    let plan = flyknot::plan(&design).expect("example design plans");
    let mut h = harness(app_with(Scene::build("rev-test", &design, &plan)));
    h.run();
    let before = count_shaded(&h.render().expect("renders"), palette::SIMULATED);
    h.get_by_label("Not simulated: press Simulate in the top bar");
    h.get_by_label("Simulate").click();
    h.run_steps(2);
    assert!(h.state_mut().editor.take_simulation_request(), "asked once");
    assert!(!h.state_mut().editor.take_simulation_request());
    h.get_by_label_contains("simulating the ropes");
    // The server's answer: the real simulation of this plan, as the server builds it.
    let params = SimParams {
        frame_rate_hz: 10.0,
        ..SimParams::default()
    };
    let sim = simulate(&design, &plan, &params).expect("simulates");
    let view = SimulatedView::of(&sim, "rev-test");
    let formed = view.knots.iter().filter(|k| k.formed).count();
    let added: Vec<String> = view
        .violations
        .iter()
        .filter(|v| {
            !h.state()
                .editor
                .scene
                .as_ref()
                .unwrap()
                .violations
                .contains(v)
        })
        .map(|v| v.message.clone())
        .collect();
    h.state_mut().editor.simulated(Ok(view));
    h.run_steps(3);
    h.get_by_label(&format!("{formed} of 2 knots formed"));
    for message in &added {
        h.get_by_label_contains(message);
    }
    let after = count_shaded(&h.render().expect("renders"), palette::SIMULATED);
    assert!(
        after > before + 200,
        "the simulated rope is drawn: {before} -> {after} pixels of its colour"
    );
    h.snapshot_options("simulated_rope", &options());
    // Halfway through the flight the rope laid so far is drawn (the planned link is not yet).
    h.state_mut().editor.timeline.t = Some(10.0);
    h.run_steps(2);
    let half = count_shaded(&h.render().expect("renders"), palette::SIMULATED);
    assert!(half > before + 200, "{before} -> {half}");
    // A new revision: the old simulation is not drawn over it.
    let mut scene = Scene::build("rev-2", &design, &plan);
    scene.name = "edited".into();
    h.state_mut().editor.receive(ServerMsg::Scene(scene));
    h.run_steps(3);
    h.get_by_label("The design changed since it was simulated: press Simulate again");
}

/// The edits in the outbox (taken), as MoveKnot positions of k1 with their bases.
fn moves_sent(h: &mut Harness<'static, App>) -> Vec<(u64, String, f64)> {
    h.state_mut()
        .editor
        .outbox
        .drain(..)
        .filter_map(|m| match m {
            ClientMsg::Edit {
                seq,
                base,
                edit: Edit::MoveKnot { id, at_m, .. },
            } if id == "k1" => Some((seq, base, at_m)),
            _ => None,
        })
        .collect()
}

#[test]
fn dragging_a_knot_sends_its_place_one_edit_at_a_time() {
    let design = Design::from_json(MUNTER).expect("example design parses");
    let mut h = harness(app_with(scene_of_design(&design)));
    h.run();
    // k1 sits at the middle of bar b1.
    let (_, start) = h.state().view.anchors.bar_mid[1];
    let at = |dy: f32| egui::pos2(start.x, start.y + dy);
    h.input_mut().events.push(egui::Event::PointerMoved(start));
    h.input_mut().events.push(egui::Event::PointerButton {
        pos: start,
        button: egui::PointerButton::Primary,
        pressed: true,
        modifiers: egui::Modifiers::default(),
    });
    h.run_steps(2);
    for dy in [6.0, 12.0] {
        h.input_mut().events.push(egui::Event::PointerMoved(at(dy)));
        h.run_steps(2);
    }
    let first = moves_sent(&mut h);
    assert_eq!(
        first.len(),
        1,
        "one edit in flight while dragging: {first:?}"
    );
    let (seq, base, at_m) = first[0].clone();
    assert_eq!(base, "rev-test");
    assert!(
        (at_m - 1.0).abs() > 1e-3,
        "the knot moved along its bar: {at_m}"
    );
    // More moves wait for the answer and the scene it made.
    h.input_mut()
        .events
        .push(egui::Event::PointerMoved(at(18.0)));
    h.run_steps(2);
    assert!(moves_sent(&mut h).is_empty());
    let mut moved = design.clone();
    moved.knots[1].at_m = at_m;
    h.state_mut().editor.receive(ServerMsg::Applied {
        seq,
        revision: "rev-2".into(),
        rebased: false,
    });
    h.run_steps(2);
    assert!(
        moves_sent(&mut h).is_empty(),
        "not before the new scene is shown"
    );
    let plan = flyknot::plan(&moved).expect("plans");
    h.state_mut()
        .editor
        .receive(ServerMsg::Scene(Scene::build("rev-2", &moved, &plan)));
    h.input_mut()
        .events
        .push(egui::Event::PointerMoved(at(24.0)));
    h.run_steps(2);
    let second = moves_sent(&mut h);
    assert_eq!(second.len(), 1, "{second:?}");
    assert_eq!(second[0].1, "rev-2", "made against the last move's scene");
    assert!((second[0].2 - at_m).abs() > 1e-3);
    // Released while that one is in flight: the last place goes once it is answered.
    h.input_mut()
        .events
        .push(egui::Event::PointerMoved(at(30.0)));
    h.input_mut().events.push(egui::Event::PointerButton {
        pos: at(30.0),
        button: egui::PointerButton::Primary,
        pressed: false,
        modifiers: egui::Modifiers::default(),
    });
    h.run_steps(2);
    assert!(moves_sent(&mut h).is_empty());
    h.state_mut().editor.receive(ServerMsg::Applied {
        seq: second[0].0,
        revision: "rev-3".into(),
        rebased: false,
    });
    moved.knots[1].at_m = second[0].2;
    let plan = flyknot::plan(&moved).expect("plans");
    h.state_mut()
        .editor
        .receive(ServerMsg::Scene(Scene::build("rev-3", &moved, &plan)));
    h.run_steps(3);
    let last = moves_sent(&mut h);
    assert_eq!(last.len(), 1, "{last:?}");
    assert_eq!(last[0].1, "rev-3");
    assert!(last[0].2 != second[0].2);
    // Both answered moves were drawn, and each was timed from its first move to the frame
    // after the one that drew its answer: at least the frames in between.
    let latencies: Vec<f64> = h
        .state()
        .editor
        .drag_latency
        .measured()
        .map(|s| s.total_ms)
        .collect();
    assert_eq!(latencies.len(), 2, "{latencies:?}");
    assert!(latencies.iter().all(|&ms| ms > 0.0), "{latencies:?}");
}
