//! The build panel: the knot palette (pick a type, then click a bar), and the forms that add
//! a bar, a rope or a vehicle. Each sends one edit; refusals show under the form.

use egui::Ui;
use flyknot::design::edit::Edit;
use flyknot::design::{Bar, Link, Rope, Vehicle};

use crate::editor::{Editor, Field, Tool};
use crate::refusal;

/// Defaults of a new vehicle: the paper's quadcopter (§V-A) with a 40 m spool.
const NEW_VEHICLE: Vehicle = Vehicle {
    id: String::new(),
    mass_kg: 0.6,
    thrust_min_n: 1.5,
    thrust_max_n: 14.0,
    body_rate_max: 10.0,
    speed_max: 3.0,
    spool_m: 40.0,
    home: [0.0, 0.0, 0.0],
    separation_m: 1.0,
    yaw_rate_max: None,
};

/// Reads a draft as numbers separated by spaces or commas.
fn numbers(text: &str) -> Option<Vec<f64>> {
    text.split([' ', ','])
        .filter(|s| !s.is_empty())
        .map(|s| s.parse::<f64>().ok().filter(|v| v.is_finite()))
        .collect()
}

fn draft<'a>(ed: &'a mut Editor, field: Field, key: &str, default: &str) -> &'a mut String {
    ed.drafts
        .entry(Field::Form(format!("{field:?}:{key}")))
        .or_insert_with(|| default.to_owned())
}

fn text_row(
    ui: &mut Ui,
    ed: &mut Editor,
    field: Field,
    key: &str,
    default: &str,
    unit: &str,
) -> String {
    ui.horizontal(|ui| {
        ui.label(key);
        let text = draft(ed, field, key, default);
        ui.add(egui::TextEdit::singleline(text).desired_width(110.0));
        ui.label(unit);
        text.clone()
    })
    .inner
}

/// Shows the build panel.
pub fn show(ui: &mut Ui, ed: &mut Editor) {
    ui.heading("Knot palette");
    ui.label("Pick a type, then click a bar.");
    ui.horizontal_wrapped(|ui| {
        for t in ed.knot_types.clone() {
            let on = ed.tool == Tool::Place(t.clone());
            if ui.selectable_label(on, &t).clicked() {
                ed.tool = if on { Tool::Select } else { Tool::Place(t) };
            }
        }
    });
    refusal::show(ui, ed, &Field::Place);
    ui.separator();
    egui::CollapsingHeader::new("Add a bar").show(ui, |ui| add_bar(ui, ed));
    egui::CollapsingHeader::new("Add a rope").show(ui, |ui| add_rope(ui, ed));
    egui::CollapsingHeader::new("Add a vehicle").show(ui, |ui| add_vehicle(ui, ed));
}

fn add_bar(ui: &mut Ui, ed: &mut Editor) {
    let n = ed.scene.as_ref().map_or(0, |s| s.bars.len());
    let id = text_row(ui, ed, Field::AddBar, "id", &format!("b{n}"), "");
    let from = text_row(ui, ed, Field::AddBar, "from", "0 1 2", "m");
    let to = text_row(ui, ed, Field::AddBar, "to", "0 -1 2", "m");
    let radius = text_row(ui, ed, Field::AddBar, "radius", "0.02", "m");
    if ui.button("Add bar").clicked() {
        match (numbers(&from), numbers(&to), radius.trim().parse::<f64>()) {
            (Some(a), Some(b), Ok(r)) if a.len() == 3 && b.len() == 3 => {
                let bar = Bar {
                    id: id.trim().to_owned(),
                    from: [a[0], a[1], a[2]],
                    to: [b[0], b[1], b[2]],
                    radius_m: r,
                };
                ed.send(Field::AddBar, Edit::AddBar(bar));
            }
            _ => {
                ed.refusals.insert(
                    Field::AddBar,
                    "give the ends as three numbers each (x y z, m) and a radius in m".to_owned(),
                );
            }
        }
    }
    refusal::show(ui, ed, &Field::AddBar);
}

fn add_rope(ui: &mut Ui, ed: &mut Editor) {
    let (n, vehicle) = ed.scene.as_ref().map_or((0, String::new()), |s| {
        (
            s.links.len(),
            s.vehicles.first().map(|v| v.id.clone()).unwrap_or_default(),
        )
    });
    let id = text_row(ui, ed, Field::AddRope, "id", &format!("r{}", n + 1), "");
    let vehicle = text_row(ui, ed, Field::AddRope, "vehicle", &vehicle, "");
    let start = text_row(ui, ed, Field::AddRope, "start knot", "", "");
    let to = text_row(ui, ed, Field::AddRope, "to knot", "", "");
    let length = text_row(ui, ed, Field::AddRope, "length", "", "m");
    if ui.button("Add rope").clicked() {
        match length.trim().parse::<f64>() {
            Ok(l) if l.is_finite() => {
                let rope = Rope {
                    id: id.trim().to_owned(),
                    vehicle: vehicle.trim().to_owned(),
                    start: start.trim().to_owned(),
                    links: vec![Link {
                        to: to.trim().to_owned(),
                        length_m: l,
                    }],
                };
                ed.send(Field::AddRope, Edit::AddRope(rope));
            }
            _ => {
                ed.refusals.insert(
                    Field::AddRope,
                    "the length must be a number of metres".to_owned(),
                );
            }
        }
    }
    refusal::show(ui, ed, &Field::AddRope);
}

fn add_vehicle(ui: &mut Ui, ed: &mut Editor) {
    let n = ed.scene.as_ref().map_or(0, |s| s.vehicles.len());
    let id = text_row(ui, ed, Field::AddVehicle, "id", &format!("q{}", n + 1), "");
    let home = text_row(ui, ed, Field::AddVehicle, "home", "-1 0 0", "m");
    if ui.button("Add vehicle").clicked() {
        match numbers(&home) {
            Some(h) if h.len() == 3 => {
                let spec = Vehicle {
                    id: id.trim().to_owned(),
                    home: [h[0], h[1], h[2]],
                    ..NEW_VEHICLE
                };
                ed.send(Field::AddVehicle, Edit::AddVehicle(spec));
            }
            _ => {
                ed.refusals.insert(
                    Field::AddVehicle,
                    "give home as three numbers (x y z, m)".to_owned(),
                );
            }
        }
    }
    refusal::show(ui, ed, &Field::AddVehicle);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_read_lists() {
        assert_eq!(numbers("1, 2 3"), Some(vec![1.0, 2.0, 3.0]));
        assert_eq!(numbers("1 x"), None);
        assert_eq!(numbers("1 NaN"), None);
    }
}
