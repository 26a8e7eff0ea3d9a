//! The learning panel of a knot (§IV): the designer enters the errors measured after a trial,
//! asks the server for the learning step (a preview, or saved into the design as an
//! [`Edit::Learn`]), and sees the updated α, the predicted error and the error of every
//! recorded iteration (like the paper's Fig. 5). The server does all the learning.

use egui::{Align2, Color32, FontId, Pos2, RichText, Sense, Stroke, Ui, Vec2};
use flyknot::design::LearningRecord;
use flyknot::design::edit::{Edit, LearnReport, LearnTrial};
use flyknot::output::scene::SceneKnot;
use flyknot::rope::learning::DEFAULT_STEP;

use crate::editor::{Editor, Field};
use crate::refusal::{self, REFUSED};

/// Colour of the length error.
const LENGTH_COLOR: Color32 = Color32::from_rgb(255, 170, 40);
/// Colour of the lateral error.
const LATERAL_COLOR: Color32 = Color32::from_rgb(90, 170, 255);
/// Label of the length error input.
pub const LENGTH_LABEL: &str = "length error Δl";
/// Label of the lateral error input.
pub const LATERAL_LABEL: &str = "lateral error Δy";
/// Label of the step size input.
pub const STEP_LABEL: &str = "step σ";

/// The three inputs of the panel, as draft fields of the editor.
fn inputs(knot: &str) -> [Field; 3] {
    ["length", "lateral", "step"].map(|n| Field::Form(format!("learn-{n}:{knot}")))
}

/// Shows the learning panel of knot `k`.
pub fn panel(ui: &mut Ui, ed: &mut Editor, k: &SceneKnot) {
    let field = Field::Learn(k.id.clone());
    let [a0, a1, a2] = k.alpha;
    ui.label(format!("α in use = [{a0:.4} m, {a1:.3} N, {a2:.3} N]"));
    ui.label("Errors measured after a trial:");
    let [length, lateral, step] = inputs(&k.id);
    egui::Grid::new(("learn inputs", &k.id))
        .num_columns(3)
        .show(ui, |ui| {
            for (input, label, unit) in [
                (&length, LENGTH_LABEL, "m"),
                (&lateral, LATERAL_LABEL, "m"),
                (&step, STEP_LABEL, ""),
            ] {
                let name = ui.label(label);
                let default = if input == &step {
                    format!("{DEFAULT_STEP}")
                } else {
                    String::new()
                };
                let mut text = ed.drafts.get(input).cloned().unwrap_or(default);
                let resp = ui
                    .add(
                        egui::TextEdit::singleline(&mut text)
                            .desired_width(90.0)
                            .id_salt(input),
                    )
                    .labelled_by(name.id);
                ed.field_rects.insert(input.clone(), resp.rect);
                if resp.changed() {
                    ed.refusals.remove(&field);
                }
                ed.drafts.insert(input.clone(), text);
                ui.label(unit);
                ui.end_row();
            }
        });
    let (preview, save) = ui
        .horizontal(|ui| {
            let preview = ui
                .button("Preview")
                .on_hover_text("work out the step without saving it")
                .clicked();
            let save = ui
                .button("Save trial")
                .on_hover_text("save the updated α and the trial into the design")
                .clicked();
            if ed.is_pending(&field) {
                ui.spinner();
            }
            (preview, save)
        })
        .inner;
    if preview || save {
        match trial(ed, &k.id) {
            Ok(t) if save => {
                ed.send(field.clone(), Edit::Learn(t));
            }
            Ok(t) => ed.preview(field.clone(), t),
            Err(reason) => {
                ed.refusals.insert(field.clone(), reason);
            }
        }
    }
    refusal::show(ui, ed, &field);
    if let Some(r) = ed.learned.get(&k.id) {
        report(ui, r);
    }
    ui.label(format!("Error per iteration ({} trials)", k.learning.len()));
    history_plot(ui, &k.learning);
}

/// The trial typed into the panel of `knot`, or why it cannot be read.
fn trial(ed: &Editor, knot: &str) -> Result<LearnTrial, String> {
    let [length, lateral, step] = inputs(knot);
    let read = |f: &Field, what: &str| {
        let text = ed.drafts.get(f).map(|t| t.trim()).unwrap_or_default();
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(format!("the {what} \"{text}\" is not a number")),
        }
    };
    Ok(LearnTrial {
        knot: knot.to_owned(),
        length_error_m: read(&length, "length error (m)")?,
        lateral_error_m: read(&lateral, "lateral error (m)")?,
        step: read(&step, "step σ")?,
    })
}

/// The server's last learning step for the knot.
fn report(ui: &mut Ui, r: &LearnReport) {
    let [b0, b1, b2] = r.alpha_before;
    let [a0, a1, a2] = r.alpha_after;
    egui::Grid::new(("learn report", &r.knot))
        .num_columns(2)
        .show(ui, |ui| {
            ui.label("α before");
            ui.label(format!("[{b0:.4} m, {b1:.3} N, {b2:.3} N]"));
            ui.end_row();
            ui.label("updated α");
            ui.label(format!("[{a0:.4} m, {a1:.3} N, {a2:.3} N]"));
            ui.end_row();
            ui.label("predicted error");
            ui.label(format!(
                "Δl {:.4} m, Δy {:.4} m",
                r.predicted_length_error_m, r.predicted_lateral_error_m
            ));
            ui.end_row();
            if let Some(g) = r.error_growth {
                ui.label("error growth");
                ui.label(format!("{g:.2}× the previous trial's"));
                ui.end_row();
            }
        });
    if !r.clamped.is_empty() {
        ui.label(RichText::new(format!("held at a bound: {}", r.clamped.join(", "))).small());
    }
    if r.error_growth.is_some_and(|g| g > 1.0) {
        ui.label(RichText::new("the error grew: try a smaller step σ").color(REFUSED));
    }
    ui.label(
        RichText::new(if r.saved {
            "saved into the design"
        } else {
            "preview: not saved"
        })
        .small(),
    );
}

/// The measured length and lateral errors of every recorded iteration, on one axis (m).
fn history_plot(ui: &mut Ui, history: &[LearningRecord]) {
    let (rect, _) = ui.allocate_exact_size(Vec2::new(ui.available_width(), 100.0), Sense::hover());
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 2.0, Color32::from_gray(20));
    let font = FontId::proportional(11.0);
    if history.is_empty() {
        painter.text(
            rect.center(),
            Align2::CENTER_CENTER,
            "no trials recorded yet",
            font,
            Color32::GRAY,
        );
        return;
    }
    let max = history
        .iter()
        .flat_map(|r| [r.length_error_m.abs(), r.lateral_error_m.abs()])
        .fold(1e-6, f64::max);
    let inner = rect.shrink2(Vec2::new(10.0, 16.0));
    let last = history.len().saturating_sub(1).max(1) as f32;
    let at = |i: usize, e: f64| {
        Pos2::new(
            inner.left() + i as f32 / last * inner.width(),
            inner.center().y - (e / max) as f32 * inner.height() * 0.5,
        )
    };
    painter.hline(
        inner.x_range(),
        inner.center().y,
        Stroke::new(1.0, Color32::from_gray(70)),
    );
    for (color, pick) in [
        (
            LENGTH_COLOR,
            (|r: &LearningRecord| r.length_error_m) as fn(&LearningRecord) -> f64,
        ),
        (LATERAL_COLOR, |r: &LearningRecord| r.lateral_error_m),
    ] {
        let points: Vec<Pos2> = history
            .iter()
            .enumerate()
            .map(|(i, r)| at(i, pick(r)))
            .collect();
        for &p in &points {
            painter.circle_filled(p, 2.5, color);
        }
        painter.add(egui::Shape::line(points, Stroke::new(1.5, color)));
    }
    painter.text(
        rect.left_top() + Vec2::new(4.0, 2.0),
        Align2::LEFT_TOP,
        format!("Δl (±{max:.3} m)"),
        font.clone(),
        LENGTH_COLOR,
    );
    painter.text(
        rect.right_top() + Vec2::new(-4.0, 2.0),
        Align2::RIGHT_TOP,
        "Δy",
        font.clone(),
        LATERAL_COLOR,
    );
    painter.text(
        rect.center_bottom() + Vec2::new(0.0, -2.0),
        Align2::CENTER_BOTTOM,
        format!("iteration 1 … {}", history.len()),
        font,
        Color32::GRAY,
    );
}
