//! The browser entry point: takes the design and the live socket the page opened for it
//! (`web/static/index.html` picks the design: `?design=<id>`, else the first the server lists),
//! starts eframe's web runner on the page's canvas,
//! and publishes a small probe (`probe()`: revision, timings, where ropes and fields are drawn)
//! that the end-to-end test and the measurements read.

use std::cell::RefCell;
use std::rc::Rc;

use flyknot::output::simulated::SimulatedView;
use flyknot::output::wire;

use wasm_bindgen::JsCast as _;
use wasm_bindgen::prelude::*;
use wasm_bindgen_futures::JsFuture;

use crate::app::App;
use crate::connection::Connection;
use crate::editor::{Field, Selection, Simulation};
use crate::{geometry, palette, render};

/// Frames the probe's figures are the median of.
const FRAME_WINDOW: usize = 30;

/// The last [`FRAME_WINDOW`] values of a per-frame figure (ms).
#[derive(Default)]
struct Recent(std::collections::VecDeque<f64>);

impl Recent {
    fn push(&mut self, v: f64) {
        if self.0.len() == FRAME_WINDOW {
            self.0.pop_front();
        }
        self.0.push_back(v);
    }

    /// The median, `None` before any value.
    fn median(&self) -> Option<f64> {
        let mut v: Vec<f64> = self.0.iter().copied().collect();
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied()
    }
}

/// What the probe shows, kept each frame cheaply (small fields, shared scene, anchors by
/// index) and written out as JSON only when asked for.
#[derive(Default)]
struct Probe {
    /// The small fields, as JSON.
    fields: serde_json::Map<String, serde_json::Value>,
    /// The scene shown, for the anchors' ids.
    scene: Option<std::sync::Arc<flyknot::output::scene::Scene>>,
    /// Where the ropes and bars were drawn.
    anchors: crate::view::Anchors,
    /// The links' part, worked out once per scene revision when the probe is read (not on
    /// the frame that shows a new revision: at a thousand links it costs that frame).
    links: Option<(String, serde_json::Value)>,
}

thread_local! {
    static PROBE: RefCell<Probe> = RefCell::default();
}

/// The editor's state for tests and measurements, as JSON.
#[wasm_bindgen]
pub fn probe() -> String {
    PROBE.with(|p| {
        let mut p = p.borrow_mut();
        let revision = p.scene.as_ref().map(|s| &s.revision);
        if p.links.as_ref().map(|(r, _)| r) != revision {
            p.links = p
                .scene
                .as_ref()
                .map(|s| (s.revision.clone(), links_probe(s)));
        }
        let mut json = p.fields.clone();
        let pos = |q: &egui::Pos2| serde_json::json!([q.x, q.y]);
        // Anchors are kept by index into the scene's lists; the probe names them.
        let named = |at: &[(usize, egui::Pos2)], id: &dyn Fn(usize) -> Option<String>| {
            at.iter()
                .filter_map(|(i, q)| Some((id(*i)?, pos(q))))
                .collect::<serde_json::Map<_, _>>()
        };
        if let Some(scene) = &p.scene {
            let link = |i: usize| scene.links.get(i).map(|l| l.id.clone());
            let bar = |i: usize| scene.bars.get(i).map(|b| b.id.clone());
            let knot = |i: usize| scene.knots.get(i).map(|k| k.id.clone());
            json.insert("rope_mid".into(), named(&p.anchors.rope_mid, &link).into());
            json.insert("bar_mid".into(), named(&p.anchors.bar_mid, &bar).into());
            json.insert("bar_end".into(), named(&p.anchors.bar_end, &bar).into());
            json.insert("knot_at".into(), named(&p.anchors.knot, &knot).into());
        }
        json.insert(
            "links".into(),
            p.links
                .as_ref()
                .map_or(serde_json::Value::Null, |(_, l)| l.clone()),
        );
        serde_json::Value::Object(json).to_string()
    })
}

/// The body of a GET of `url`, or why there is none: the server's own message for an error
/// answer (`{"code", "message"}`), else the HTTP status.
async fn fetch_bytes(url: &str) -> Result<Vec<u8>, String> {
    let js = |e: JsValue| e.as_string().unwrap_or_else(|| format!("{e:?}"));
    let window = web_sys::window().ok_or("no window")?;
    let resp: web_sys::Response = JsFuture::from(window.fetch_with_str(url))
        .await
        .map_err(js)?
        .dyn_into()
        .map_err(js)?;
    if !resp.ok() {
        let status = resp.status();
        let text = match resp.text() {
            Ok(p) => JsFuture::from(p).await.ok().and_then(|t| t.as_string()),
            Err(_) => None,
        };
        let message = text
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v.get("message")?.as_str().map(str::to_owned));
        return Err(message.unwrap_or_else(|| format!("HTTP {status}")));
    }
    let buf = JsFuture::from(resp.array_buffer().map_err(js)?)
        .await
        .map_err(js)?;
    Ok(js_sys::Uint8Array::new(&buf).to_vec())
}

/// Fetches the simulation view of design `id` into `answer`, then asks for a repaint.
fn fetch_simulation(id: &str, answer: SimAnswer, ctx: egui::Context) {
    let url = format!("/api/designs/{id}/simulation/view");
    wasm_bindgen_futures::spawn_local(async move {
        let got = fetch_bytes(&url).await.and_then(|bytes| {
            wire::decode::<SimulatedView>(&bytes)
                .map_err(|e| format!("unreadable simulation from the server: {e}"))
        });
        *answer.borrow_mut() = Some(got);
        ctx.request_repaint();
    });
}

/// Where a fetched simulation waits for the next frame.
type SimAnswer = Rc<RefCell<Option<Result<SimulatedView, String>>>>;

/// The probe's links: each one's id, length, sag and the colour of its middle.
fn links_probe(s: &flyknot::output::scene::Scene) -> serde_json::Value {
    let (lo, hi) = geometry::tension_range(s);
    s.links
        .iter()
        .map(|l| {
            let t = geometry::tensions_along(l);
            serde_json::json!({
                "id": l.id,
                "length_m": l.length_m,
                "sag_m": l.catenary.as_ref().map(|c| c.sag_m),
                "mid_color": t.get(t.len() / 2).map(|&x| palette::tension(x, lo, hi)),
            })
        })
        .collect::<Vec<_>>()
        .into()
}

fn now_ms() -> f64 {
    web_sys::window()
        .and_then(|w| w.performance())
        .map_or(0.0, |p| p.now())
}

/// The eframe app in the browser: the editor and its connection.
struct WebApp {
    app: App,
    connection: Connection,
    simulation: SimAnswer,
    first_scene_frame_ms: Option<f64>,
    /// When the app was created (eframe's graphics ready) and when the first scene was taken in
    /// (ms since the page's start), to split the time to the first frame.
    created_ms: f64,
    first_scene_ms: Option<f64>,
    last_frame_ms: Option<f64>,
    intervals: Recent,
    /// Time spent laying out the UI in recent frames (ms), apart from painting it.
    ui_ms: Recent,
    /// CPU time of recent frames as eframe measures it (ms): layout and painting.
    cpu_ms: Recent,
    /// Frames drawn.
    frames: u64,
    /// The graphics adapter drawing (its type and name, as wgpu reports them).
    adapter: String,
    /// When the first frames started (ms since the page's start), to see where the time to
    /// the first scene frame goes.
    first_frames_ms: Vec<f64>,
}

/// Frames whose start is kept in [`WebApp::first_frames_ms`].
const FIRST_FRAMES: usize = 8;

impl eframe::App for WebApp {
    fn ui(&mut self, ui: &mut egui::Ui, frame: &mut eframe::Frame) {
        if self.first_frames_ms.len() < FIRST_FRAMES {
            self.first_frames_ms.push(now_ms());
        }
        self.connection.poll(&mut self.app.editor);
        if self.first_scene_ms.is_none() && self.app.editor.scene.is_some() {
            self.first_scene_ms = Some(now_ms());
        }
        if let Some(answer) = self.simulation.borrow_mut().take() {
            self.app.editor.simulated(answer);
        }
        let ui_start = now_ms();
        self.app.ui(ui);
        self.ui_ms.push(now_ms() - ui_start);
        // An edit made in this frame leaves now, before the frame is drawn, unless egui runs
        // the UI again (the next pass queues the same edits, sent once).
        if !ui.ctx().will_discard() {
            self.connection.flush(&mut self.app.editor);
        }
        self.frames += 1;

        if let Some(cpu_s) = frame.info().cpu_usage {
            self.cpu_ms.push(f64::from(cpu_s) * 1000.0);
        }
        if self.app.editor.take_simulation_request() {
            let ctx = ui.ctx().clone();
            fetch_simulation(&self.app.editor.design, self.simulation.clone(), ctx);
        }
        let now = now_ms();
        if let Some(last) = self.last_frame_ms {
            self.intervals.push(now - last);
        }
        self.last_frame_ms = Some(now);
        if self.first_scene_frame_ms.is_none() && self.app.editor.scene.is_some() {
            self.first_scene_frame_ms = Some(now);
        }
        self.publish();
    }
}

impl WebApp {
    /// Publishes the probe: its small fields each frame, the links' part once per scene
    /// revision; the JSON is written when [`probe`] is called.
    fn publish(&self) {
        let ed = &self.app.editor;
        let field = ed.selection.as_ref().and_then(|s| match s {
            Selection::Link(id) => ed.field_rects.get(&Field::LinkLength(id.clone())),
            _ => None,
        });
        let fields = serde_json::json!({
            "design": ed.design,
            "revision": ed.revision,
            "connection": format!("{:?}", ed.connection),
            "scenes": ed.scenes_received,
            "knots": ed.scene.as_ref().map_or(0, |s| s.knots.len()),
            "first_scene_frame_ms": self.first_scene_frame_ms,
            "app_created_ms": self.created_ms,
            "first_scene_ms": self.first_scene_ms,
            "first_frames_ms": self.first_frames_ms,
            // [bytes, began_ms, took_ms] of the largest frame decoded (the scene).
            "largest_decode": self.connection.largest_decode,
            "frames": self.frames,
            "adapter": self.adapter,
            "mesh_vertices": self.app.view.mesh_vertices(),
            "mesh_detail": format!("{:?}", self.app.view.detail()),
            "frame_interval_ms": self.intervals.median(),
            "frame_cpu_ms": self.cpu_ms.median(),
            "frame_ui_ms": self.ui_ms.median(),
            "drag_latency": ed.drag_latency.measured().collect::<Vec<_>>(),
            "selection": ed.selection.as_ref().map(|s| format!("{s:?}")),
            "viewers": ed.viewers.len(),
            "length_field": field.map(|r| [r.min.x, r.min.y, r.max.x, r.max.y]),
            "bar_color": palette::BAR,
            "refusals": ed.refusals.values().collect::<Vec<_>>(),
            "playing": ed.timeline.playing,
            "simulation": match &ed.simulation {
                Simulation::NotAsked => serde_json::json!({"state": "not-asked"}),
                Simulation::Running { revision } => serde_json::json!({"state": "running", "revision": revision}),
                Simulation::Failed { reason } => serde_json::json!({"state": "failed", "reason": reason}),
                Simulation::Done(v) => serde_json::json!({
                    "state": "done",
                    "revision": v.revision,
                    "frames": v.frames.len(),
                    "formed": v.knots.iter().filter(|k| k.formed).count(),
                    "knots": v.knots.len(),
                }),
            },
        });
        PROBE.with(|p| {
            let mut p = p.borrow_mut();
            if let serde_json::Value::Object(map) = fields {
                p.fields = map;
            }
            p.scene = ed.scene.clone();
            p.anchors.clone_from(&self.app.view.anchors);
        });
    }
}

/// Starts the editor of design `design` on the canvas with id `canvas_id`, over the live
/// socket the page opened for it (`socket`, to `/api/designs/{design}/live`) and the frames
/// that arrived on it before (`early`, array buffers): the page opens it first, so that the
/// server plans and sends the scene while the wasm downloads and compiles.
#[wasm_bindgen]
pub async fn start(
    canvas_id: String,
    design: String,
    socket: web_sys::WebSocket,
    early: js_sys::Array,
) -> Result<(), JsValue> {
    let window = web_sys::window().ok_or("no window")?;
    let canvas: web_sys::HtmlCanvasElement = window
        .document()
        .ok_or("no document")?
        .get_element_by_id(&canvas_id)
        .ok_or("no canvas")?
        .dyn_into()?;
    // Reconnections open the socket's URL again (with `?since=`).
    let url = socket.url();
    let id = design;
    let options = eframe::WebOptions::default();
    eframe::WebRunner::new()
        .start(
            canvas,
            options,
            Box::new(move |cc| {
                let adapter = cc
                    .wgpu_render_state
                    .as_ref()
                    .map_or_else(String::new, |rs| {
                        render::install(rs);
                        let info = rs.adapter.get_info();
                        format!("{:?} {} ({})", info.device_type, info.name, info.driver)
                    });
                let app = App::new(&id);
                Ok(Box::new(WebApp {
                    app,
                    connection: Connection::adopt(url, cc.egui_ctx.clone(), socket, &early),
                    simulation: SimAnswer::default(),
                    first_scene_frame_ms: None,
                    created_ms: now_ms(),
                    first_scene_ms: None,
                    last_frame_ms: None,
                    intervals: Recent::default(),
                    ui_ms: Recent::default(),
                    cpu_ms: Recent::default(),
                    frames: 0,
                    adapter,
                    first_frames_ms: Vec::new(),
                }))
            }),
        )
        .await
}
