//! The 3D view widget: camera input, the paint callback, labels, the tension legend, hover
//! values, selection, placing knots from the palette, dragging knots along their bars and
//! bars by their ends.

use std::sync::Arc;

use egui::{Align2, Color32, FontId, Pos2, Rect, Sense, Stroke, Ui, Vec2};
use flyknot::design::edit::Edit;
use flyknot::output::scene::Scene;
use nalgebra::{Matrix4, Vector3};

use crate::camera::{self, Camera};
use crate::editor::{Editor, Field, Selection, Tool};
use crate::geometry::{self, Look};
use crate::mesh::{Detail, Mesh};
use crate::palette;
use crate::pick;
use crate::render::{Frame3d, SceneCallback};

/// Pointer distance (px) within which an element is hovered.
const PICK_PX: f32 = 10.0;
/// A bar drawn shorter than this (px) offers no ends to drag: its ends would cover it.
const END_BAR_PX: f32 = 3.0 * PICK_PX;
/// Most labels drawn of one kind before only the selected one is labelled.
const MAX_LABELS: usize = 40;

/// What the mesh was built from, so it is rebuilt only when that changes.
#[derive(Debug, Clone, PartialEq)]
struct MeshKey {
    revision: String,
    selection: Option<Selection>,
    t_bits: Option<u32>,
    /// The simulated revision and the index of its frame drawn.
    simulated: Option<(String, usize)>,
    detail: Detail,
}

/// State of the 3D view kept across frames.
#[derive(Debug, Default)]
pub struct View {
    key: Option<MeshKey>,
    mesh: Arc<Mesh>,
    version: u64,
    /// Where the dragged knot's or bar end's marker was drawn (bits of its point), and its
    /// mesh.
    ghost: Option<[u32; 3]>,
    overlay: Arc<Mesh>,
    overlay_version: u64,
    drag: Option<Drag>,
    /// The radius ropes are drawn with (m), by the revision it was worked out for.
    rope_radius: Option<(String, f32)>,
    /// How finely the mesh draws ropes.
    detail: Detail,
    /// Screen positions (points) of the last frame's elements, for tests and probes.
    pub anchors: Anchors,
}

/// A drag in the view: its place goes to the server while dragging (a live preview), one
/// edit at a time.
#[derive(Debug, Clone, PartialEq)]
struct Drag {
    what: Dragged,
    /// The last edit sent during the drag.
    sent: Option<Edit>,
    /// The pointer was released: the last place waits to be sent.
    released: bool,
}

/// What is dragged, and where to.
#[derive(Debug, Clone, PartialEq)]
enum Dragged {
    /// A knot along its bar, at `at_m` (m from the bar's `from` end).
    Knot {
        knot: String,
        bar: String,
        at_m: f32,
    },
    /// One end of a bar (`to` or `from`), grabbed at `end`, moved in the plane through it
    /// facing the pointer's ray then (`normal`), `offset` from the pointer (as grabbed), now
    /// at `at`; the other end stays at `fixed` (the design's decimals).
    BarEnd {
        bar: String,
        to: bool,
        fixed: [f64; 3],
        end: [f32; 3],
        normal: Vector3<f32>,
        offset: Vector3<f32>,
        at: [f32; 3],
    },
}

impl Dragged {
    /// Follows the pointer's `ray` (the knot's bar in `scene`); whether the place moved by a
    /// millimetre or more.
    fn follow(&mut self, ray: &camera::Ray, scene: &Scene) -> bool {
        match self {
            Dragged::Knot { bar, at_m, .. } => {
                let Some(b) = scene.bars.iter().find(|b| &b.id == bar) else {
                    return false;
                };
                let next = pick::along_bar(ray, b.from, b.to);
                let moved = round_mm(next) != round_mm(*at_m);
                *at_m = next;
                moved
            }
            Dragged::BarEnd {
                end,
                normal,
                offset,
                at,
                ..
            } => {
                let Some(under) = pick::on_plane(ray, *end, *normal) else {
                    return false;
                };
                let next: [f32; 3] = (Vector3::from(under) + *offset).into();
                let moved = next.map(round_mm) != at.map(round_mm);
                *at = next;
                moved
            }
        }
    }

    /// Where its marker is drawn.
    fn marker(&self, scene: &Scene) -> Option<[f32; 3]> {
        match self {
            Dragged::Knot { bar, at_m, .. } => {
                let b = scene.bars.iter().find(|b| &b.id == bar)?;
                Some(pick::bar_point(b.from, b.to, *at_m))
            }
            Dragged::BarEnd { at, .. } => Some(*at),
        }
    }

    /// The edit that puts it where it is now (rounded to the millimetre), the field it edits,
    /// and what is selected once the drag ends.
    fn edit(&self) -> (Edit, Field, Selection) {
        match self {
            Dragged::Knot { knot, bar, at_m } => (
                Edit::MoveKnot {
                    id: knot.clone(),
                    bar: bar.clone(),
                    at_m: round_mm(*at_m),
                },
                Field::Knot(knot.clone()),
                Selection::Knot(knot.clone()),
            ),
            Dragged::BarEnd {
                bar, to, fixed, at, ..
            } => {
                let moved = at.map(round_mm);
                let (from, to) = if *to {
                    (*fixed, moved)
                } else {
                    (moved, *fixed)
                };
                (
                    Edit::MoveBar {
                        id: bar.clone(),
                        from,
                        to,
                    },
                    Field::BarEnds(bar.clone()),
                    Selection::Bar(bar.clone()),
                )
            }
        }
    }
}

/// Where some elements were drawn in the last frame (screen points).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Anchors {
    /// The middle sample of each rope's catenary, by the link's index in the scene.
    pub rope_mid: Vec<(usize, Pos2)>,
    /// The middle of each bar, by the bar's index in the scene.
    pub bar_mid: Vec<(usize, Pos2)>,
    /// The end (`to`) of each bar, by the bar's index in the scene.
    pub bar_end: Vec<(usize, Pos2)>,
    /// Each knot with a plane, at its origin (where it is picked), by its index in the scene.
    pub knot: Vec<(usize, Pos2)>,
}

/// An element under the pointer.
#[derive(Debug, Clone, PartialEq)]
enum Hit {
    Bar {
        id: String,
        at_m: f32,
    },
    /// A bar's end: its `to` end, or its `from` end.
    BarEnd {
        id: String,
        to: bool,
    },
    Knot(String),
    Link(String),
}

/// The projection of one frame.
struct Projector {
    view_proj: Matrix4<f32>,
    rect: Rect,
    /// The view's aspect ratio (width over height).
    aspect: f32,
}

impl Projector {
    fn to_screen(&self, p: [f32; 3]) -> Option<Pos2> {
        let ndc = camera::project(&self.view_proj, p)?;
        (ndc[2] >= 0.0 && ndc[2] <= 1.0).then(|| {
            Pos2::new(
                self.rect.left() + (ndc[0] + 1.0) * 0.5 * self.rect.width(),
                self.rect.top() + (1.0 - ndc[1]) * 0.5 * self.rect.height(),
            )
        })
    }

    fn polyline(&self, points: &[f32]) -> Vec<Pos2> {
        points
            .chunks_exact(3)
            .filter_map(|p| self.to_screen([p[0], p[1], p[2]]))
            .collect()
    }

    fn ndc(&self, p: Pos2) -> [f32; 2] {
        [
            (p.x - self.rect.left()) / self.rect.width() * 2.0 - 1.0,
            1.0 - (p.y - self.rect.top()) / self.rect.height() * 2.0,
        ]
    }
}

/// The camera that frames a scene.
pub fn framing(scene: &Scene) -> Camera {
    let ext = geometry::extent(scene);
    let mut cam = Camera::default();
    cam.frame(Vector3::from(ext.center), ext.radius);
    cam
}

impl View {
    /// The vertices of the scene's mesh drawn last (triangles and lines), for measurements.
    pub fn mesh_vertices(&self) -> usize {
        self.mesh.tri_vertices.len() + self.mesh.lines.len()
    }

    /// How finely the mesh drawn last draws ropes.
    pub fn detail(&self) -> Detail {
        self.detail
    }

    /// Draws the 3D view of the editor's scene filling `ui`, and handles its input.
    pub fn show(&mut self, ui: &mut Ui, ed: &mut Editor) {
        let (rect, response) = ui.allocate_exact_size(ui.available_size(), Sense::click_and_drag());
        let painter = ui.painter_at(rect);
        let Some(scene) = ed.scene.clone() else {
            painter.rect_filled(rect, 0.0, palette::color32(palette::BACKGROUND));
            let text = match &ed.invalid {
                Some(problems) => format!(
                    "The design does not validate:\n{}",
                    problems
                        .iter()
                        .map(|p| format!("{}: {}", p.path, p.reason))
                        .collect::<Vec<_>>()
                        .join("\n")
                ),
                None => "Waiting for the scene...".to_owned(),
            };
            painter.text(
                rect.center(),
                Align2::CENTER_CENTER,
                text,
                FontId::proportional(16.0),
                Color32::LIGHT_GRAY,
            );
            return;
        };
        if !ed.framed {
            ed.camera = framing(&scene);
            ed.framed = true;
        }
        let now_ms = ui.input(|i| i.time) * 1000.0;
        if ed.drag_latency.frame(now_ms, Some(&scene.revision)) {
            ui.ctx().request_repaint();
        }
        self.camera_input(ui, &response, ed);
        let aspect = rect.width() / rect.height().max(1.0);
        let proj = Projector {
            view_proj: ed.camera.view_proj(aspect),
            rect,
            aspect,
        };
        // While the camera turns under a drag nothing is hovered: the picking (every knot,
        // rope and bar projected) would cost a frame's worth at a thousand knots.
        let orbiting = self.drag.is_none() && response.dragged() && !response.drag_started();
        // Bars' ends are grabbed to drag them, but not while placing knots on bars.
        let ends = !matches!(ed.tool, Tool::Place(_));
        let hover = response
            .hover_pos()
            .filter(|_| !orbiting)
            .and_then(|p| hit(&scene, &proj, &ed.camera, p, ends));
        // A drag (primary button, no Shift: that pans) grabs what was under the pointer where
        // the button went down: egui starts it only once the pointer has moved a few pixels,
        // frames later under a software renderer, by when it may be past a bar's end.
        let (press, shift) = ui.input(|i| (i.pointer.press_origin(), i.modifiers.shift));
        let grab = press
            .filter(|_| response.drag_started_by(egui::PointerButton::Primary) && !shift)
            .and_then(|p| Some((p, hit(&scene, &proj, &ed.camera, p, ends)?)));
        self.edit_input(
            &response,
            ed,
            (&scene, &proj),
            (hover.as_ref(), grab),
            now_ms,
        );

        let ghost = self.drag.as_ref().and_then(|d| d.what.marker(&scene));
        let simulated = ed
            .shown_simulation()
            .and_then(|s| Some((s.revision.as_str(), s.frame_at(ed.timeline.t)?)));
        let rope_m = match &self.rope_radius {
            Some((revision, r)) if revision == &scene.revision => *r,
            _ => {
                let r = geometry::rope_radius(&geometry::extent(&scene));
                self.rope_radius = Some((scene.revision.clone(), r));
                r
            }
        };
        let height_px = rect.height() * ui.ctx().pixels_per_point();
        self.detail = self
            .detail
            .for_radius_px(rope_m * ed.camera.pixels_per_metre(height_px));
        let key = MeshKey {
            revision: scene.revision.clone(),
            selection: ed.selection.clone(),
            t_bits: ed.timeline.t.map(f32::to_bits),
            simulated: simulated.map(|(rev, (i, _))| (rev.to_owned(), i)),
            detail: self.detail,
        };
        if self.key.as_ref() != Some(&key) {
            let look = Look {
                selection: ed.selection.as_ref(),
                t: ed.timeline.t,
                simulated: simulated.map(|(_, (_, f))| f),
                detail: self.detail,
            };
            self.mesh = Arc::new(geometry::mesh(&scene, &look));
            self.version += 1;
            self.key = Some(key);
        }
        let ghost_bits = ghost.map(|g| g.map(f32::to_bits));
        if ghost_bits != self.ghost {
            self.overlay =
                Arc::new(ghost.map_or_else(Mesh::default, |g| geometry::ghost(&scene, g)));
            self.overlay_version += 1;
            self.ghost = ghost_bits;
        }
        let frame = Frame3d {
            mesh: self.mesh.clone(),
            version: self.version,
            overlay: self.overlay.clone(),
            overlay_version: self.overlay_version,
            view_proj: proj.view_proj.into(),
            clear: palette::BACKGROUND,
        };
        painter.add(egui_wgpu::Callback::new_paint_callback(
            rect,
            SceneCallback { frame, rect },
        ));
        self.labels(&painter, &scene, &proj, ed);
        legend(&painter, &scene, rect, ed.shown_simulation().is_some());
        if let Some(h) = &hover {
            let text = describe(&scene, h);
            if !text.is_empty() {
                response.clone().on_hover_text_at_pointer(text);
            }
        }
        if let Tool::Place(kind) = &ed.tool {
            painter.text(
                rect.left_top() + Vec2::new(10.0, 10.0),
                Align2::LEFT_TOP,
                format!("Click a bar to place a {kind} (Esc to stop)"),
                FontId::proportional(14.0),
                palette::color32(palette::SELECTED),
            );
        }
    }

    fn camera_input(&mut self, ui: &Ui, response: &egui::Response, ed: &mut Editor) {
        let h = response.rect.height().max(1.0);
        if self.drag.is_none() && response.dragged() {
            let d = response.drag_delta();
            let pan = response.dragged_by(egui::PointerButton::Secondary)
                || response.dragged_by(egui::PointerButton::Middle)
                || ui.input(|i| i.modifiers.shift);
            if pan {
                ed.camera.pan(d.x / h, d.y / h);
            } else {
                ed.camera.orbit(-d.x * 0.008, d.y * 0.008);
            }
        }
        if response.hovered() {
            let (scroll, zoom) = ui.input(|i| (i.smooth_scroll_delta.y, i.zoom_delta()));
            if scroll != 0.0 {
                ed.camera.zoom((-scroll * 0.002).exp());
            }
            if zoom != 1.0 {
                ed.camera.zoom(1.0 / zoom);
            }
        }
        if response.double_clicked()
            && let Some(scene) = &ed.scene
        {
            ed.camera = framing(scene);
        }
        if ui.input(|i| i.key_pressed(egui::Key::Escape)) {
            ed.tool = Tool::Select;
            self.drag = None;
        }
    }

    /// Handles drags and clicks: `grab` is what a drag just started grabbed, and where the
    /// button went down; `hover` what is under the pointer.
    fn edit_input(
        &mut self,
        response: &egui::Response,
        ed: &mut Editor,
        (scene, proj): (&Scene, &Projector),
        (hover, grab): (Option<&Hit>, Option<(Pos2, Hit)>),
        now_ms: f64,
    ) {
        if let Some((press, grabbed)) = &grab {
            let what = match grabbed {
                Hit::Knot(id) => scene
                    .knots
                    .iter()
                    .find(|k| &k.id == id && k.plane.is_some())
                    .map(|k| Dragged::Knot {
                        knot: k.id.clone(),
                        bar: k.bar.clone(),
                        at_m: 0.0,
                    }),
                Hit::BarEnd { id, to } => scene.bars.iter().find(|b| &b.id == id).and_then(|b| {
                    let (end, fixed) = if *to { (b.to, b.from) } else { (b.from, b.to) };
                    let ray = ed.camera.ray(proj.aspect, proj.ndc(*press));
                    let normal = -ray.dir;
                    let under = pick::on_plane(&ray, end, normal)?;
                    Some(Dragged::BarEnd {
                        bar: b.id.clone(),
                        to: *to,
                        fixed: fixed.map(decimal),
                        end,
                        normal,
                        offset: Vector3::from(end) - Vector3::from(under),
                        at: end,
                    })
                }),
                _ => None,
            };
            if let Some(what) = what {
                self.drag = Some(Drag {
                    what,
                    sent: None,
                    released: false,
                });
            }
        }
        if let Some(drag) = &mut self.drag {
            if let (false, Some(p)) = (drag.released, response.interact_pointer_pos()) {
                let ray = ed.camera.ray(proj.aspect, proj.ndc(p));
                if drag.what.follow(&ray, scene) {
                    ed.drag_latency.moved(now_ms);
                }
            }
            // Live preview: the new place goes to the server while dragging, one edit at a
            // time (the next once the scene of the last is shown), and the scene follows.
            // After the release, the last place is sent the same way.
            let (edit, field, selection) = drag.what.edit();
            drag.released |= response.drag_stopped();
            let ready = !ed.is_pending(&field) && ed.shows_last_applied();
            if ready && drag.sent.as_ref() != Some(&edit) {
                drag.sent = Some(edit.clone());
                if let Some(seq) = ed.send(field, edit) {
                    ed.drag_latency.sent(seq, now_ms);
                }
            } else if ready && drag.released {
                ed.selection = Some(selection);
                self.drag = None;
            }
            return;
        }
        if !response.clicked() {
            return;
        }
        match (&ed.tool, hover) {
            (Tool::Place(kind), Some(Hit::Bar { id, at_m })) => {
                let edit = Edit::PlaceKnot {
                    id: fresh_knot_id(scene),
                    bar: id.clone(),
                    at_m: round_mm(*at_m),
                    kind: kind.clone(),
                };
                ed.send(Field::Place, edit);
            }
            (_, Some(Hit::Bar { id, .. } | Hit::BarEnd { id, .. })) => {
                ed.selection = Some(Selection::Bar(id.clone()));
            }
            (_, Some(Hit::Knot(id))) => ed.selection = Some(Selection::Knot(id.clone())),
            (_, Some(Hit::Link(id))) => ed.selection = Some(Selection::Link(id.clone())),
            (_, None) => ed.selection = None,
        }
    }

    fn labels(&mut self, painter: &egui::Painter, scene: &Scene, proj: &Projector, ed: &Editor) {
        let font = FontId::proportional(12.0);
        let text_color = Color32::from_gray(225);
        let sel = ed.selection.as_ref();
        let few_knots = scene.knots.len() <= MAX_LABELS;
        for k in &scene.knots {
            let chosen = matches!(sel, Some(Selection::Knot(id)) if *id == k.id);
            if !(few_knots || chosen) {
                continue;
            }
            if let Some(p) = k.plane.and_then(|pl| proj.to_screen(pl.origin)) {
                painter.text(
                    p + Vec2::new(8.0, -8.0),
                    Align2::LEFT_BOTTOM,
                    format!("{} {}", k.id, k.kind),
                    font.clone(),
                    text_color,
                );
            }
            if chosen && let Some(points) = k.points {
                for (name, p) in ["N", "SW", "SE", "S"].iter().zip(points) {
                    if let Some(s) = proj.to_screen(p) {
                        painter.text(
                            s + Vec2::new(6.0, 0.0),
                            Align2::LEFT_CENTER,
                            *name,
                            FontId::proportional(13.0),
                            palette::color32(palette::PLANE_EDGE),
                        );
                    }
                }
            }
        }
        let few_links = scene.links.len() <= MAX_LABELS;
        self.anchors = Anchors::default();
        for (li, l) in scene.links.iter().enumerate() {
            if let Some(mid) = l.catenary.as_ref().and_then(|c| {
                let i = 3 * (c.points.len() / 6);
                let p = c.points.get(i..i + 3)?;
                proj.to_screen([p[0], p[1], p[2]])
            }) {
                self.anchors.rope_mid.push((li, mid));
            }
            let chosen = matches!(sel, Some(Selection::Link(id)) if *id == l.id);
            if !(few_links || chosen) {
                continue;
            }
            if let (Some(c), Some(p)) = (&l.catenary, geometry::sag_point(l))
                && let Some(s) = proj.to_screen(p)
            {
                painter.text(
                    s + Vec2::new(0.0, 6.0),
                    Align2::CENTER_TOP,
                    format!("sag {:.3} m", c.sag_m),
                    font.clone(),
                    text_color,
                );
            }
        }
        for (bi, b) in scene.bars.iter().enumerate() {
            let mid = [0, 1, 2].map(|k| (b.from[k] + b.to[k]) * 0.5);
            if let Some(s) = proj.to_screen(mid) {
                self.anchors.bar_mid.push((bi, s));
            }
            if let Some(s) = proj.to_screen(b.to) {
                self.anchors.bar_end.push((bi, s));
            }
        }
        for (ki, k) in scene.knots.iter().enumerate() {
            if let Some(s) = k.plane.and_then(|pl| proj.to_screen(pl.origin)) {
                self.anchors.knot.push((ki, s));
            }
        }
        if let Some(t) = ed.timeline.t {
            for v in &scene.vehicles {
                if let Some(s) = crate::timeline::sample(v, t).and_then(|s| proj.to_screen(s.pos)) {
                    painter.text(
                        s + Vec2::new(10.0, 10.0),
                        Align2::LEFT_TOP,
                        &v.id,
                        font.clone(),
                        Color32::WHITE,
                    );
                }
            }
        }
    }
}

/// Rounds a length or a coordinate (m) to whole millimetres, as a designer would type it.
fn round_mm(x: f32) -> f64 {
    (f64::from(x) * 1000.0).round() / 1000.0
}

/// The design's value behind a scene's `f32` coordinate: the shortest decimal that reads back
/// as that `f32`, so a bar end the drag keeps (typed as `1.1`, drawn as the nearest `f32`)
/// is sent back as `1.1`, not `1.100000023841858` (exactly the design's value when it has at
/// most 7 significant digits).
fn decimal(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(f64::from(x))
}

/// The first knot id `k<n>` not yet used.
fn fresh_knot_id(scene: &Scene) -> String {
    (scene.knots.len()..)
        .map(|n| format!("k{n}"))
        .find(|id| !scene.knots.iter().any(|k| &k.id == id))
        .unwrap_or_else(|| "k-new".to_owned())
}

/// The element nearest the pointer within [`PICK_PX`]: knots first, then bars' ends (with
/// `ends`, to drag them: only of bars drawn at least [`END_BAR_PX`] long, else the bar is
/// all ends), then ropes and bars.
fn hit(scene: &Scene, proj: &Projector, cam: &Camera, p: Pos2, ends: bool) -> Option<Hit> {
    let knot = scene
        .knots
        .iter()
        .filter_map(|k| {
            let s = proj.to_screen(k.plane?.origin)?;
            Some(((s - p).length(), k.id.clone()))
        })
        .filter(|(d, _)| *d <= PICK_PX)
        .min_by(|a, b| a.0.total_cmp(&b.0));
    if let Some((_, id)) = knot {
        return Some(Hit::Knot(id));
    }
    // Each bar projected once, for its ends and for itself: the nearest end within reach
    // (of a bar drawn long enough, where ends are offered), and the nearest bar.
    let mut end: Option<(f32, usize, bool)> = None;
    let mut bar: Option<(f32, usize)> = None;
    for (i, b) in scene.bars.iter().enumerate() {
        let (Some(a), Some(z)) = (proj.to_screen(b.from), proj.to_screen(b.to)) else {
            continue;
        };
        if ends && (z - a).length() >= END_BAR_PX {
            for (to, at) in [(false, a), (true, z)] {
                let d = (at - p).length();
                if d <= PICK_PX && end.is_none_or(|(bd, _, _)| d < bd) {
                    end = Some((d, i, to));
                }
            }
        }
        let d = pick::segment_distance(p, a, z);
        if bar.is_none_or(|(bd, _)| d < bd) {
            bar = Some((d, i));
        }
    }
    if let Some(b) = end.and_then(|(_, i, to)| Some((scene.bars.get(i)?, to))) {
        return Some(Hit::BarEnd {
            id: b.0.id.clone(),
            to: b.1,
        });
    }
    // The nearest link within reach, then a bar only if nearer still (a link wins a tie).
    let mut best: Option<(f32, Hit)> = None;
    let mut consider = |d: f32, h: &dyn Fn() -> Hit| {
        if d <= PICK_PX && best.as_ref().is_none_or(|(bd, _)| d < *bd) {
            best = Some((d, h()));
        }
    };
    for l in &scene.links {
        if let Some(c) = &l.catenary {
            consider(
                pick::polyline_distance(p, &proj.polyline(&c.points)),
                &|| Hit::Link(l.id.clone()),
            );
        }
    }
    if let Some((d, b)) = bar.and_then(|(d, i)| Some((d, scene.bars.get(i)?))) {
        let ray = cam.ray(proj.aspect, proj.ndc(p));
        consider(d, &|| Hit::Bar {
            id: b.id.clone(),
            at_m: pick::along_bar(&ray, b.from, b.to),
        });
    }
    best.map(|(_, h)| h)
}

/// The values shown when hovering an element.
fn describe(scene: &Scene, hit: &Hit) -> String {
    match hit {
        Hit::Bar { id, at_m } => scene
            .bars
            .iter()
            .find(|b| &b.id == id)
            .map(|b| {
                let d = [0, 1, 2].map(|k| b.to[k] - b.from[k]);
                let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                format!(
                    "bar {id}\nlength {len:.3} m, radius {:.3} m\npointer at {at_m:.3} m",
                    b.radius_m
                )
            })
            .unwrap_or_default(),
        Hit::BarEnd { id, to } => scene
            .bars
            .iter()
            .find(|b| &b.id == id)
            .map(|b| {
                let (name, [x, y, z]) = if *to { ("to", b.to) } else { ("from", b.from) };
                format!("bar {id}, its `{name}` end\nat ({x:.3}, {y:.3}, {z:.3}) m\ndrag to move it")
            })
            .unwrap_or_default(),
        Hit::Knot(id) => scene
            .knots
            .iter()
            .find(|k| &k.id == id)
            .map(|k| {
                let clearance = k
                    .plane
                    .zip(k.points)
                    .map(|(pl, pts)| {
                        let d = [0, 1, 2].map(|i| pts[0][i] - pl.origin[i]);
                        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
                    })
                    .map_or_else(String::new, |c| format!("\nN at {c:.3} m from the bar axis"));
                format!(
                    "knot {id}: {}\non bar {}, visits {}{}{}",
                    k.kind,
                    k.bar,
                    k.visits.join(" -> "),
                    clearance,
                    if k.ok { "" } else { "\nhas a violation" }
                )
            })
            .unwrap_or_default(),
        Hit::Link(id) => scene
            .links
            .iter()
            .find(|l| &l.id == id)
            .map(|l| match &l.catenary {
                Some(c) => format!(
                    "link {id} (rope {})\nlength {:.3} m, chord {:.3} m\nsag {:.3} m\ntension {:.2} N at {}, {:.2} N at {}\nhorizontal tension {:.2} N",
                    l.rope,
                    l.length_m,
                    l.chord_m,
                    c.sag_m,
                    c.tension_from_n,
                    l.from,
                    c.tension_to_n,
                    l.to,
                    c.horizontal_tension_n
                ),
                None => format!(
                    "link {id} (rope {})\nlength {:.3} m does not span the chord {:.3} m",
                    l.rope, l.length_m, l.chord_m
                ),
            })
            .unwrap_or_default(),
    }
}

/// The tension colour scale, bottom left of the view.
/// The tension scale, and the colour of the simulated rope when one is drawn.
fn legend(painter: &egui::Painter, scene: &Scene, rect: Rect, simulated: bool) {
    let (lo, hi) = geometry::tension_range(scene);
    let size = Vec2::new(180.0, 12.0);
    let origin = rect.left_bottom() + Vec2::new(12.0, -34.0);
    let steps = 36;
    let w = size.x / steps as f32;
    painter.rect_filled(
        Rect::from_min_size(
            origin - Vec2::new(6.0, 22.0),
            Vec2::new(size.x + 12.0, 52.0),
        ),
        4.0,
        Color32::from_black_alpha(150),
    );
    for i in 0..steps {
        let t = lo + (hi - lo) * (i as f32 + 0.5) / steps as f32;
        let r = Rect::from_min_size(
            origin + Vec2::new(i as f32 * w, 0.0),
            Vec2::new(w + 0.5, size.y),
        );
        painter.rect_filled(r, 0.0, palette::color32(palette::tension(t, lo, hi)));
    }
    painter.rect_stroke(
        Rect::from_min_size(origin, size),
        0.0,
        Stroke::new(1.0, Color32::GRAY),
        egui::StrokeKind::Outside,
    );
    let font = FontId::proportional(11.0);
    painter.text(
        origin - Vec2::new(0.0, 4.0),
        Align2::LEFT_BOTTOM,
        "rope tension",
        font.clone(),
        Color32::LIGHT_GRAY,
    );
    painter.text(
        origin + Vec2::new(0.0, size.y + 3.0),
        Align2::LEFT_TOP,
        format!("{lo:.2} N"),
        font.clone(),
        Color32::LIGHT_GRAY,
    );
    painter.text(
        origin + Vec2::new(size.x, size.y + 3.0),
        Align2::RIGHT_TOP,
        format!("{hi:.2} N"),
        font.clone(),
        Color32::LIGHT_GRAY,
    );
    if simulated {
        let at = origin - Vec2::new(0.0, 40.0);
        painter.rect_filled(
            Rect::from_min_size(at - Vec2::new(6.0, 6.0), Vec2::new(size.x + 12.0, 20.0)),
            4.0,
            Color32::from_black_alpha(150),
        );
        painter.line_segment(
            [at + Vec2::new(0.0, 4.0), at + Vec2::new(24.0, 4.0)],
            Stroke::new(3.0, palette::color32(palette::SIMULATED)),
        );
        painter.text(
            at + Vec2::new(30.0, 4.0),
            Align2::LEFT_CENTER,
            "simulated rope",
            font,
            Color32::LIGHT_GRAY,
        );
    }
}
