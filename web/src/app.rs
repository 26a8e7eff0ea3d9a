//! The editor's window: the top bar, the build panel, the inspector with the feasibility
//! list, the timeline with its plot, and the 3D view in the middle.

use egui::Ui;

use crate::editor::Editor;
use crate::view::View;
use crate::{forms, inspector, review, toolbar};

/// The whole editor UI and its state, independent of the platform.
#[derive(Debug)]
pub struct App {
    /// What the editor knows.
    pub editor: Editor,
    /// The 3D view's state.
    pub view: View,
    /// The timeline's plot and its thinned series.
    pub plot: review::Plot,
}

impl App {
    /// An editor of design `design`.
    pub fn new(design: &str) -> App {
        App {
            editor: Editor::new(design),
            view: View::default(),
            plot: review::Plot::default(),
        }
    }

    /// Lays out and runs one frame of the UI.
    pub fn ui(&mut self, ui: &mut Ui) {
        let ed = &mut self.editor;
        egui::Panel::top("toolbar").show(ui, |ui| toolbar::show(ui, ed));
        egui::Panel::left("build")
            .default_size(210.0)
            .resizable(true)
            .show(ui, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| forms::show(ui, ed));
            });
        egui::Panel::right("inspector")
            .default_size(270.0)
            .resizable(true)
            .show(ui, |ui| {
                ui.heading("Inspector");
                inspector::show(ui, ed);
                ui.separator();
                ui.heading("Feasibility");
                review::feasibility(ui, ed);
                ui.separator();
                ui.heading("Rope simulation");
                review::simulation(ui, ed);
            });
        egui::Panel::bottom("timeline").show(ui, |ui| {
            review::timeline_bar(ui, ed);
            self.plot.show(ui, ed);
        });
        egui::CentralPanel::default()
            .frame(egui::Frame::NONE)
            .show(ui, |ui| self.view.show(ui, &mut self.editor));
    }
}
