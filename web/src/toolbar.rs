//! The top bar: the design, the connection state, who else is viewing, undo/redo, the rope
//! simulation and the downloads (per-vehicle flight plans, the recording of the build).

use egui::{Color32, RichText, Ui};
use flyknot::design::edit::Edit;

use crate::editor::{Connection, Editor, Field, Selection, Simulation};
use crate::refusal;

/// Shows the top bar.
pub fn show(ui: &mut Ui, ed: &mut Editor) {
    ui.horizontal_wrapped(|ui| {
        ui.strong("Flyknot");
        let name = ed
            .scene
            .as_ref()
            .map_or(ed.design.as_str(), |s| s.name.as_str());
        ui.label(name);
        ui.separator();
        let (dot, text) = match &ed.connection {
            Connection::Connecting => (Color32::YELLOW, "connecting...".to_owned()),
            Connection::Open => (Color32::from_rgb(90, 210, 130), "live".to_owned()),
            Connection::Closed { reason, retry_in_s } => (
                Color32::from_rgb(255, 90, 90),
                format!("offline ({reason}); retrying in {retry_in_s:.0} s"),
            ),
        };
        let (r, _) = ui.allocate_exact_size(egui::Vec2::splat(12.0), egui::Sense::hover());
        ui.painter().circle_filled(r.center(), 5.0, dot);
        ui.label(text);
        if let Some(rev) = &ed.revision {
            ui.label(RichText::new(format!("rev {}", rev.get(..8).unwrap_or(rev))).weak());
        }
        ui.separator();
        let others: Vec<&str> = ed
            .viewers
            .iter()
            .filter(|v| Some(v.id) != ed.me)
            .map(|v| v.name.as_str())
            .collect();
        if others.is_empty() {
            ui.label("only you here");
        } else {
            ui.label(format!("also here: {}", others.join(", ")));
        }
        ui.separator();
        if ui.button("Undo").clicked() {
            ed.send(Field::History, Edit::Undo);
        }
        if ui.button("Redo").clicked() {
            ed.send(Field::History, Edit::Redo);
        }
        refusal::show(ui, ed, &Field::History);
        ui.separator();
        let running = matches!(ed.simulation, Simulation::Running { .. });
        if ui
            .add_enabled(!running, egui::Button::new("Simulate"))
            .on_hover_text("simulate the ropes as the plan lays them, and check that each knot forms and holds (takes seconds)")
            .clicked()
        {
            ed.request_simulation();
        }
        if running {
            ui.spinner();
        }
        ui.separator();
        let id = ed.design.clone();
        ui.hyperlink_to(
            "Download flight plans (zip)",
            format!("/api/designs/{id}/export?format=csv"),
        );
        ui.hyperlink_to(
            "Download recording (.rrd)",
            format!("/api/designs/{id}/recording.rrd"),
        );
        if let Some(scene) = &ed.scene {
            ui.separator();
            let mut chosen = match &ed.selection {
                Some(Selection::Vehicle(v)) => Some(v.clone()),
                _ => None,
            };
            egui::ComboBox::from_label("vehicle")
                .selected_text(chosen.clone().unwrap_or_else(|| "none".to_owned()))
                .show_ui(ui, |ui| {
                    for v in &scene.vehicles {
                        ui.selectable_value(&mut chosen, Some(v.id.clone()), &v.id);
                    }
                });
            if let Some(v) = chosen
                && ed.selection != Some(Selection::Vehicle(v.clone()))
            {
                ed.selection = Some(Selection::Vehicle(v));
            }
        }
        if let Some(n) = &ed.notice {
            ui.label(RichText::new(n).color(refusal::REFUSED));
        }
    });
}
