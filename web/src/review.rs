//! Review panels: the feasibility list (a click frames the violation), the rope simulation, the timeline (play,
//! pause, scrub, speed) and the plot of rope force and speed of the selected vehicle.

use egui::{Align2, Color32, FontId, Pos2, RichText, Sense, Stroke, Ui, Vec2};
use flyknot::output::scene::{Scene, SceneViolation};
use nalgebra::Vector3;

use crate::editor::{self, Editor, Selection, Simulation};
use crate::geometry;
use crate::refusal::REFUSED;
use crate::timeline::{self, SPEEDS};

/// Colour of a verdict that is good news.
const OK_COLOR: Color32 = Color32::from_rgb(90, 210, 130);
/// Colour of the speed curve.
const SPEED_COLOR: Color32 = OK_COLOR;
/// Colour of the rope force curve.
const FORCE_COLOR: Color32 = Color32::from_rgb(255, 170, 40);

/// The feasibility panel.
pub fn feasibility(ui: &mut Ui, ed: &mut Editor) {
    let Some(scene) = ed.scene.clone() else {
        return;
    };
    if scene.feasible {
        ui.label(RichText::new("Feasible: no violations").color(OK_COLOR));
        return;
    }
    ui.label(RichText::new(format!("{} violations", scene.violations.len())).color(REFUSED));
    egui::ScrollArea::vertical()
        .id_salt("violations")
        .show(ui, |ui| {
            for (i, v) in scene.violations.iter().enumerate() {
                violation_button(ui, ed, &scene, v);
                if i + 1 < scene.violations.len() {
                    ui.separator();
                }
            }
        });
}

/// The rope simulation panel: its state, each knot formed or not, each link's settled sag
/// against its catenary, and the verdicts the simulation adds to the plan's (a click frames
/// them, as in the feasibility list).
pub fn simulation(ui: &mut Ui, ed: &mut Editor) {
    let Some(scene) = ed.scene.clone() else {
        return;
    };
    let view = match &ed.simulation {
        Simulation::NotAsked => {
            ui.label(RichText::new("Not simulated: press Simulate in the top bar").weak());
            return;
        }
        Simulation::Running { .. } => {
            ui.horizontal(|ui| {
                ui.spinner();
                ui.label("simulating the ropes as they are laid...");
            });
            return;
        }
        Simulation::Failed { reason } => {
            ui.label(RichText::new(format!("cannot simulate: {reason}")).color(REFUSED));
            return;
        }
        Simulation::Done(view) => view.clone(),
    };
    if ed.shown_simulation().is_none() {
        ui.label(
            RichText::new("The design changed since it was simulated: press Simulate again").weak(),
        );
        return;
    }
    let formed = view.knots.iter().filter(|k| k.formed).count();
    let color = |ok: bool| if ok { OK_COLOR } else { REFUSED };
    ui.label(
        RichText::new(format!("{formed} of {} knots formed", view.knots.len()))
            .color(color(formed == view.knots.len())),
    );
    ui.label(if view.settled {
        format!("settled after {:.1} s", view.simulated_s)
    } else {
        format!("not at rest after {:.1} s", view.simulated_s)
    });
    egui::Grid::new("simulated links")
        .num_columns(3)
        .show(ui, |ui| {
            ui.label(RichText::new("link").weak());
            ui.label(RichText::new("sag").weak());
            ui.label(RichText::new("catenary").weak());
            ui.end_row();
            for l in &view.links {
                ui.label(&l.id);
                ui.label(format!("{:.3} m", l.sag_m));
                ui.label(
                    l.catenary_sag_m
                        .map_or("-".to_owned(), |c| format!("{c:.3} m")),
                );
                ui.end_row();
            }
        });
    let added: Vec<&SceneViolation> = view
        .violations
        .iter()
        .filter(|v| !scene.violations.contains(v))
        .collect();
    if added.is_empty() {
        ui.label(RichText::new("the simulation adds no violations").color(OK_COLOR));
    }
    for v in added {
        violation_button(ui, ed, &scene, v);
    }
}

/// A violation as a button: its code and message; a click frames it.
fn violation_button(ui: &mut Ui, ed: &mut Editor, scene: &Scene, v: &SceneViolation) {
    let text = format!("{}: {}", v.code, v.message);
    if ui
        .add(egui::Button::selectable(false, text).wrap())
        .on_hover_text("frame it in the view")
        .clicked()
    {
        frame_violation(ed, scene, v);
    }
}

/// Selects what a violation names and turns the camera to it; moves the timeline to its time.
pub fn frame_violation(ed: &mut Editor, scene: &Scene, v: &SceneViolation) {
    let ext = geometry::extent(scene);
    let at_time = v.vehicle.as_ref().zip(v.t).and_then(|(id, t)| {
        let path = scene.vehicles.iter().find(|p| &p.id == id)?;
        Some((t, timeline::sample(path, t)?.pos))
    });
    let target = if let Some(link) = v
        .link
        .as_ref()
        .and_then(|id| scene.links.iter().find(|l| &l.id == id))
    {
        ed.selection = Some(Selection::Link(link.id.clone()));
        geometry::sag_point(link).or_else(|| geometry::knot_pos(scene, &link.to))
    } else if let Some(k) = v.knot.as_ref() {
        ed.selection = Some(Selection::Knot(k.clone()));
        geometry::knot_pos(scene, k)
    } else if let Some((_, p)) = at_time {
        if let Some(id) = &v.vehicle {
            ed.selection = Some(Selection::Vehicle(id.clone()));
        }
        Some(p)
    } else {
        None
    };
    if let Some((t, _)) = at_time {
        ed.timeline.t = Some(t);
        ed.timeline.playing = false;
    }
    if let Some(p) = target {
        ed.camera.frame(Vector3::from(p), ext.radius * 0.35);
    }
}

/// The timeline bar: play/pause, scrub, speed, and "finished".
pub fn timeline_bar(ui: &mut Ui, ed: &mut Editor) {
    let Some(scene) = &ed.scene else {
        return;
    };
    let duration = editor::duration(scene);
    let dt = ui.input(|i| i.stable_dt).min(0.1);
    ed.timeline.advance(dt, duration);
    if ed.timeline.playing {
        ui.ctx().request_repaint();
    }
    let space =
        ui.input(|i| i.key_pressed(egui::Key::Space)) && !ui.ctx().egui_wants_keyboard_input();
    ui.horizontal(|ui| {
        let label = if ed.timeline.playing { "Pause" } else { "Play" };
        let pressed = ui.button(label).on_hover_text("Space").clicked() || space;
        // egui may run a frame's UI twice; toggle once.
        if pressed && ui.ctx().current_pass_index() == 0 {
            if ed.timeline.playing {
                ed.timeline.playing = false;
            } else {
                ed.timeline.play(duration);
            }
        }
        let mut t = ed.timeline.t.unwrap_or(duration);
        let slider = ui.add(
            egui::Slider::new(&mut t, 0.0..=duration.max(0.01))
                .suffix(" s")
                .max_decimals(2)
                .text("time"),
        );
        if slider.changed() {
            ed.timeline.t = Some(t);
        }
        egui::ComboBox::from_label("speed")
            .selected_text(format!("{}x", ed.timeline.speed))
            .width(60.0)
            .show_ui(ui, |ui| {
                for s in SPEEDS {
                    ui.selectable_value(&mut ed.timeline.speed, s, format!("{s}x"));
                }
            });
        if ui
            .button("Finished")
            .on_hover_text("show the whole structure")
            .clicked()
        {
            ed.timeline = timeline::Timeline {
                speed: ed.timeline.speed,
                ..Default::default()
            };
        }
    });
}

/// The plot of rope force and speed over time for the selected vehicle (or the first), its
/// series thinned to the plot's width once per scene, vehicle and width
/// ([`timeline::envelope`]): a long flight has tens of thousands of samples.
#[derive(Debug, Default)]
pub struct Plot {
    /// The revision, vehicle and width (points) the series were made for.
    key: Option<(String, String, u32)>,
    speed: Vec<(f32, f32)>,
    force: Vec<(f32, f32)>,
    max_speed: f32,
    max_force: f32,
}

impl Plot {
    /// Draws the plot.
    pub fn show(&mut self, ui: &mut Ui, ed: &Editor) {
        let Some(scene) = &ed.scene else {
            return;
        };
        let chosen = match &ed.selection {
            Some(Selection::Vehicle(id)) => scene.vehicles.iter().find(|v| &v.id == id),
            _ => None,
        }
        .or(scene.vehicles.first());
        let Some(v) = chosen else {
            ui.label("No vehicles.");
            return;
        };
        let (rect, _) =
            ui.allocate_exact_size(Vec2::new(ui.available_width(), 110.0), Sense::hover());
        let duration = v.duration_s.max(1e-3);
        let key = (scene.revision.clone(), v.id.clone(), rect.width() as u32);
        if self.key.as_ref() != Some(&key) {
            let data = timeline::series(v);
            let columns = rect.width().max(1.0) as usize;
            let pick = |f: fn(&(f32, f32, f32)) -> f32| {
                let values: Vec<(f32, f32)> = data.iter().map(|d| (d.0, f(d))).collect();
                timeline::envelope(&values, duration, columns)
            };
            self.speed = pick(|d| d.1);
            self.force = pick(|d| d.2);
            self.max_speed = data.iter().map(|d| d.1).fold(0.1, f32::max);
            self.max_force = data.iter().map(|d| d.2).fold(0.1, f32::max);
            self.key = Some(key);
        }
        let (max_speed, max_force) = (self.max_speed, self.max_force);
        let painter = ui.painter_at(rect);
        painter.rect_filled(rect, 2.0, Color32::from_gray(20));
        let to_pos = |t: f32, y: f32, max: f32| {
            Pos2::new(
                rect.left() + t / duration * rect.width(),
                rect.bottom() - 4.0 - y / max * (rect.height() - 20.0),
            )
        };
        let speed: Vec<Pos2> = self
            .speed
            .iter()
            .map(|d| to_pos(d.0, d.1, max_speed))
            .collect();
        let force: Vec<Pos2> = self
            .force
            .iter()
            .map(|d| to_pos(d.0, d.1, max_force))
            .collect();
        painter.add(egui::Shape::line(speed, Stroke::new(1.5, SPEED_COLOR)));
        painter.add(egui::Shape::line(force, Stroke::new(1.5, FORCE_COLOR)));
        if let Some(t) = ed.timeline.t {
            let x = rect.left() + t / duration * rect.width();
            painter.vline(x, rect.y_range(), Stroke::new(1.0, Color32::WHITE));
        }
        let font = FontId::proportional(11.0);
        painter.text(
            rect.left_top() + Vec2::new(4.0, 2.0),
            Align2::LEFT_TOP,
            format!("{}: speed (max {max_speed:.2} m/s)", v.id),
            font.clone(),
            SPEED_COLOR,
        );
        painter.text(
            rect.right_top() + Vec2::new(-4.0, 2.0),
            Align2::RIGHT_TOP,
            format!("rope force (max {max_force:.2} N)"),
            font,
            FORCE_COLOR,
        );
    }
}
