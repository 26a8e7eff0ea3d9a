//! The inspector: the selected element's values, editable with units. Every change is sent to
//! the server as an edit; a refusal is shown under the field with the server's reason.

use egui::{RichText, Ui};
use flyknot::design::edit::Edit;
use flyknot::output::scene::Scene;

use crate::editor::{Editor, Field, Selection};
use crate::learn;
use crate::refusal::{self, REFUSED};

/// A text field of a length or coordinate in metres: returns the parsed value when the user
/// commits it (Enter or leaving the field). The draft is kept until the server answers.
pub fn metres_field(
    ui: &mut Ui,
    ed: &mut Editor,
    field: &Field,
    current: &str,
    hint: &str,
) -> Option<f64> {
    let mut text = ed
        .drafts
        .get(field)
        .cloned()
        .unwrap_or_else(|| current.to_owned());
    let mut committed = None;
    ui.horizontal(|ui| {
        let resp = ui.add(
            egui::TextEdit::singleline(&mut text)
                .desired_width(90.0)
                .hint_text(hint)
                .id_salt(field),
        );
        ed.field_rects.insert(field.clone(), resp.rect);
        ui.label("m");
        if ed.is_pending(field) {
            ui.spinner();
        }
        if resp.changed() {
            ed.refusals.remove(field);
        }
        if resp.lost_focus() && text != current {
            match text.trim().parse::<f64>() {
                Ok(v) if v.is_finite() => committed = Some(v),
                _ => {
                    ed.refusals.insert(
                        field.clone(),
                        format!("\"{text}\" is not a number of metres"),
                    );
                }
            }
        }
    });
    if text != current || ed.is_pending(field) || ed.refusals.contains_key(field) {
        ed.drafts.insert(field.clone(), text);
    } else {
        ed.drafts.remove(field);
    }
    refusal::show(ui, ed, field);
    committed
}

/// Shows the inspector of the selection.
pub fn show(ui: &mut Ui, ed: &mut Editor) {
    let Some(scene) = ed.scene.clone() else {
        ui.label("No scene yet.");
        return;
    };
    match ed.selection.clone() {
        Some(Selection::Link(id)) => link(ui, ed, &scene, &id),
        Some(Selection::Bar(id)) => bar(ui, ed, &scene, &id),
        Some(Selection::Knot(id)) => knot(ui, ed, &scene, &id),
        Some(Selection::Vehicle(id)) => vehicle(ui, ed, &scene, &id),
        None => overview(ui, ed, &scene),
    }
}

fn overview(ui: &mut Ui, ed: &mut Editor, scene: &Scene) {
    ui.label(format!(
        "{} bars, {} knots, {} links, {} vehicles",
        scene.bars.len(),
        scene.knots.len(),
        scene.links.len(),
        scene.vehicles.len()
    ));
    ui.label("Click an element in the view, or pick it here.");
    egui::ScrollArea::vertical().show(ui, |ui| {
        pick_list(ui, ed, "Links", true, &scene.links, |l| {
            (
                format!("{}  {:.3} m", l.id, l.length_m),
                Selection::Link(l.id.clone()),
            )
        });
        pick_list(ui, ed, "Knots", false, &scene.knots, |k| {
            (
                format!("{}  {}", k.id, k.kind),
                Selection::Knot(k.id.clone()),
            )
        });
        pick_list(ui, ed, "Bars", false, &scene.bars, |b| {
            (b.id.clone(), Selection::Bar(b.id.clone()))
        });
        pick_list(ui, ed, "Vehicles", false, &scene.vehicles, |v| {
            (v.id.clone(), Selection::Vehicle(v.id.clone()))
        });
    });
}

/// Most height a list of the overview takes (points); a longer one scrolls.
const LIST_HEIGHT: f32 = 260.0;

/// A collapsible list of `items` under `title`, each a label that selects it: only the rows in
/// view are laid out, so a list of a thousand knots costs what a screenful does.
fn pick_list<T>(
    ui: &mut Ui,
    ed: &mut Editor,
    title: &str,
    open: bool,
    items: &[T],
    row: impl Fn(&T) -> (String, Selection),
) {
    egui::CollapsingHeader::new(title)
        .default_open(open)
        .show(ui, |ui| {
            let height = ui.spacing().interact_size.y;
            egui::ScrollArea::vertical()
                .id_salt(title)
                .max_height(LIST_HEIGHT)
                .auto_shrink([false, true])
                .show_rows(ui, height, items.len(), |ui, range| {
                    for item in items.get(range).unwrap_or_default() {
                        let (text, selection) = row(item);
                        if ui.selectable_label(false, text).clicked() {
                            ed.selection = Some(selection);
                        }
                    }
                });
        });
}

fn link(ui: &mut Ui, ed: &mut Editor, scene: &Scene, id: &str) {
    let Some(l) = scene.links.iter().find(|l| l.id == id) else {
        return;
    };
    ui.heading(format!("Link {}", l.id));
    ui.label(format!("rope {}: {} -> {}", l.rope, l.from, l.to));
    ui.label("Rope length");
    let field = Field::LinkLength(l.id.clone());
    let current = format!("{:.3}", l.length_m);
    if let Some(v) = metres_field(ui, ed, &field, &current, "length") {
        ed.send(
            field,
            Edit::SetLinkLength {
                rope: l.rope.clone(),
                to: l.to.clone(),
                length_m: v,
            },
        );
    }
    egui::Grid::new("link values")
        .num_columns(2)
        .show(ui, |ui| {
            ui.label("chord");
            ui.label(format!("{:.3} m", l.chord_m));
            ui.end_row();
            match &l.catenary {
                Some(c) => {
                    ui.label("sag");
                    ui.label(format!("{:.3} m", c.sag_m));
                    ui.end_row();
                    ui.label(format!("tension at {}", l.from));
                    ui.label(format!("{:.2} N", c.tension_from_n));
                    ui.end_row();
                    ui.label(format!("tension at {}", l.to));
                    ui.label(format!("{:.2} N", c.tension_to_n));
                    ui.end_row();
                    ui.label("horizontal tension");
                    ui.label(format!("{:.2} N", c.horizontal_tension_n));
                    ui.end_row();
                }
                None => {
                    ui.label(
                        RichText::new("no catenary: the rope does not span the chord")
                            .color(REFUSED),
                    );
                    ui.end_row();
                }
            }
        });
    if !l.ok {
        ui.label(RichText::new("A violation names this link (see Feasibility).").color(REFUSED));
    }
}

fn bar(ui: &mut Ui, ed: &mut Editor, scene: &Scene, id: &str) {
    let Some(b) = scene.bars.iter().find(|b| b.id == id) else {
        return;
    };
    ui.heading(format!("Bar {}", b.id));
    ui.label(format!("radius {:.3} m", b.radius_m));
    let field = Field::BarEnds(b.id.clone());
    let mut ends = [b.from, b.to].map(|p| p.map(f64::from));
    let mut changed = false;
    for (e, name) in ends.iter_mut().zip(["from", "to"]) {
        ui.label(name);
        ui.horizontal(|ui| {
            for (k, axis) in ["x", "y", "z"].iter().enumerate() {
                let mut v = e[k];
                let resp = ui.add(
                    egui::DragValue::new(&mut v)
                        .speed(0.01)
                        .max_decimals(3)
                        .prefix(format!("{axis} "))
                        .suffix(" m"),
                );
                if resp.drag_stopped() || (resp.lost_focus() && v != e[k]) {
                    changed = true;
                }
                e[k] = v;
            }
        });
    }
    if ed.is_pending(&field) {
        ui.spinner();
    }
    refusal::show(ui, ed, &field);
    if changed {
        ed.send(
            field.clone(),
            Edit::MoveBar {
                id: b.id.clone(),
                from: ends[0],
                to: ends[1],
            },
        );
    }
    if ui.button("Delete bar").clicked() {
        ed.send(field, Edit::DeleteBar { id: b.id.clone() });
    }
    let on: Vec<&str> = scene
        .knots
        .iter()
        .filter(|k| k.bar == b.id)
        .map(|k| k.id.as_str())
        .collect();
    ui.label(format!(
        "knots on it: {}",
        if on.is_empty() {
            "none".to_owned()
        } else {
            on.join(", ")
        }
    ));
}

fn knot(ui: &mut Ui, ed: &mut Editor, scene: &Scene, id: &str) {
    let Some(k) = scene.knots.iter().find(|k| k.id == id) else {
        return;
    };
    ui.heading(format!("Knot {}", k.id));
    let field = Field::Knot(k.id.clone());
    let mut kind = k.kind.clone();
    egui::ComboBox::from_label("type")
        .selected_text(&kind)
        .show_ui(ui, |ui| {
            for t in ed.knot_types.clone() {
                ui.selectable_value(&mut kind, t.clone(), t);
            }
        });
    if kind != k.kind {
        ed.send(
            field.clone(),
            Edit::RetypeKnot {
                id: k.id.clone(),
                kind,
                pdata: None,
            },
        );
    }
    ui.label(format!("on bar {} (drag it in the view to move it)", k.bar));
    if let (Some(plane), Some(b)) = (k.plane, scene.bars.iter().find(|b| b.id == k.bar)) {
        let d = [0, 1, 2].map(|i| plane.origin[i] - b.from[i]);
        let at = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        ui.label("distance along the bar");
        let pos_field = Field::Knot(format!("{}@", k.id));
        if let Some(v) = metres_field(ui, ed, &pos_field, &format!("{at:.3}"), "at") {
            ed.send(
                pos_field,
                Edit::MoveKnot {
                    id: k.id.clone(),
                    bar: k.bar.clone(),
                    at_m: v,
                },
            );
        }
    }
    if ed.is_pending(&field) {
        ui.spinner();
    }
    refusal::show(ui, ed, &field);
    if let Some(r) = &k.rope {
        ui.label(format!("tied by rope {r}"));
    }
    ui.label(format!("visits {}", k.visits.join(" -> ")));
    if !k.ok {
        ui.label(RichText::new("A violation names this knot (see Feasibility).").color(REFUSED));
    }
    ui.separator();
    egui::CollapsingHeader::new("Learning")
        .id_salt(("learning", &k.id))
        .default_open(true)
        .show(ui, |ui| learn::panel(ui, ed, k));
}

fn vehicle(ui: &mut Ui, ed: &mut Editor, scene: &Scene, id: &str) {
    let Some(v) = scene.vehicles.iter().find(|v| v.id == id) else {
        return;
    };
    ui.heading(format!("Vehicle {}", v.id));
    ui.label(format!(
        "flight time {:.2} s, {} pieces",
        v.duration_s,
        v.pieces.len()
    ));
    let bad = v.pieces.iter().filter(|p| !p.ok).count();
    if bad > 0 {
        ui.label(RichText::new(format!("{bad} pieces with violations")).color(REFUSED));
    }
    let knots: Vec<&str> =
        v.pieces
            .iter()
            .filter_map(|p| p.knot.as_deref())
            .fold(Vec::new(), |mut acc, k| {
                if acc.last() != Some(&k) {
                    acc.push(k);
                }
                acc
            });
    ui.label(format!("ties {}", knots.join(" -> ")));
    ropes(ui, ed, scene, id);
}

/// The ropes vehicle `id` lays, in order: each can move up or down the order or be given to
/// another vehicle.
fn ropes(ui: &mut Ui, ed: &mut Editor, scene: &Scene, id: &str) {
    let mine: Vec<_> = scene.ropes.iter().filter(|r| r.vehicle == id).collect();
    ui.label(format!("Ropes, in laying order ({})", mine.len()));
    for (i, r) in mine.iter().enumerate() {
        let field = Field::Rope(r.id.clone());
        ui.group(|ui| {
            ui.label(format!(
                "{}. {}: {} -> {}",
                i + 1,
                r.id,
                r.start,
                r.knots.join(" -> ")
            ));
            ui.horizontal(|ui| {
                let moved = if ui
                    .add_enabled(i > 0, egui::Button::new("Earlier"))
                    .on_hover_text("lay this rope before the previous one")
                    .clicked()
                {
                    Some(i - 1)
                } else if ui
                    .add_enabled(i + 1 < mine.len(), egui::Button::new("Later"))
                    .on_hover_text("lay this rope after the next one")
                    .clicked()
                {
                    Some(i + 1)
                } else {
                    None
                };
                if let Some(index) = moved.and_then(|m| u32::try_from(m).ok()) {
                    ed.send(
                        field.clone(),
                        Edit::MoveRope {
                            rope: r.id.clone(),
                            vehicle: id.to_owned(),
                            index,
                        },
                    );
                }
                let mut to = r.vehicle.clone();
                egui::ComboBox::new(("rope vehicle", &r.id), "laid by")
                    .selected_text(to.clone())
                    .show_ui(ui, |ui| {
                        for v in &scene.vehicles {
                            ui.selectable_value(&mut to, v.id.clone(), &v.id);
                        }
                    });
                if to != r.vehicle {
                    ed.send(
                        field.clone(),
                        Edit::SetRopeVehicle {
                            rope: r.id.clone(),
                            from: r.vehicle.clone(),
                            to,
                        },
                    );
                }
                if ed.is_pending(&field) {
                    ui.spinner();
                }
            });
            refusal::show(ui, ed, &field);
        });
    }
}
