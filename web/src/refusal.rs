//! How the editor shows a refusal: the server's reason, in red, under the field it concerns.

use egui::{Color32, RichText, Ui};

use crate::editor::{Editor, Field};

/// Colour of a refusal.
pub const REFUSED: Color32 = Color32::from_rgb(255, 110, 110);

/// The server's reason for refusing the last edit of `field`, if any.
pub fn show(ui: &mut Ui, ed: &Editor, field: &Field) {
    if let Some(reason) = ed.refusals.get(field) {
        ui.label(RichText::new(reason).color(REFUSED).small());
    }
}
