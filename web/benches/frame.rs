//! The editor's CPU per frame on a generated design of 1 000 knots (1 100 with the grid's
//! anchors), natively and without a GPU: a frame of layout while the camera orbits (what the
//! browser adds is painting), and the scene's mesh built after an edit. Run with
//! `cargo bench -p flyknot-web --bench frame`.

// A benchmark: `criterion_group!` makes an undocumented function, and bad inputs are bugs.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

#[path = "../../library/benches/synthetic.rs"]
#[allow(dead_code)]
mod synthetic;

use criterion::{Criterion, criterion_group, criterion_main};
use egui_kittest::Harness;
use flyknot::output::scene::Scene;
use flyknot::output::wire::ServerMsg;
use flyknot_web::app::App;
use flyknot_web::geometry::{self, Look};
use flyknot_web::mesh::Detail;

const KNOTS: usize = 1000;

fn scene() -> Scene {
    let design = synthetic::grid(KNOTS);
    let plan = flyknot::plan(&design).expect("the grid plans");
    Scene::build("r", &design, &plan)
}

fn frames(c: &mut Criterion) {
    let scene = scene();
    let mut group = c.benchmark_group("editor");
    group.sample_size(20);
    let mut app = App::new("grid");
    app.editor.receive(ServerMsg::Welcome {
        viewer: 1,
        revision: "r".into(),
    });
    app.editor.receive(ServerMsg::Scene(scene.clone()));
    let mut h = Harness::builder()
        .with_size(egui::Vec2::new(1280.0, 800.0))
        .build_ui_state(|ui, app: &mut App| app.ui(ui), app);
    h.run_steps(5);
    group.bench_function(format!("orbit-frame/{KNOTS}"), |b| {
        b.iter(|| {
            h.state_mut().editor.camera.orbit(0.01, 0.0);
            h.step();
        });
    });
    for (detail, name) in [
        (Detail::Full, "scene-mesh"),
        (Detail::Coarse, "scene-mesh-coarse"),
    ] {
        let look = Look {
            selection: None,
            t: None,
            simulated: None,
            detail,
        };
        group.bench_function(format!("{name}/{KNOTS}"), |b| {
            b.iter(|| geometry::mesh(&scene, &look));
        });
    }
    group.finish();
}

criterion_group!(benches, frames);
criterion_main!(benches);
