//! Edits of a design, as an editor sends them: each names the ids it touches (so that edits
//! made concurrently commute when they touch different ids) and applies to a design or says
//! why not.

use serde::{Deserialize, Serialize};

use crate::design::{Bar, Design, DesignErrors, Knot, Rope, Vehicle};
use crate::rope::learning::{self, LearningError, Measurement, Outcome};

/// The errors measured after a trial of one knot, and the step to take (§IV, eq. 4): the one
/// learning request. The editor sends it ([`Edit::Learn`], and `ClientMsg::Preview` to see a
/// step before saving it); the HTTP route and `flyknot learn` build it from their inputs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnTrial {
    /// Knot id.
    pub knot: String,
    /// Measured rope-length error Δl of the link before the knot (m, measured − designed).
    pub length_error_m: f64,
    /// Measured lateral error Δy of the knot along its bar (m).
    pub lateral_error_m: f64,
    /// Step size σ (dimensionless, [`learning::DEFAULT_STEP`] by default).
    pub step: f64,
}

impl LearnTrial {
    /// The learning step for this trial on `design` (nothing is changed).
    ///
    /// Cost: about fifty runs of the knot model.
    pub fn outcome(&self, design: &Design) -> Result<Outcome, LearningError> {
        let measured = Measurement {
            length_error_m: self.length_error_m,
            lateral_error_m: self.lateral_error_m,
        };
        learning::step(design, &self.knot, measured, self.step)
    }
}

/// What a learning step gives, as sent to the viewer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnReport {
    /// Knot id.
    pub knot: String,
    /// The measured rope-length error (m).
    pub length_error_m: f64,
    /// The measured lateral error (m).
    pub lateral_error_m: f64,
    /// Parameters [α0 (m), α1 (N), α2 (N)] the trial was flown with.
    pub alpha_before: [f64; 3],
    /// The updated parameters [α0 (m), α1 (N), α2 (N)].
    pub alpha_after: [f64; 3],
    /// The rope-length error the model predicts for the next trial (m).
    pub predicted_length_error_m: f64,
    /// The lateral error the model predicts for the next trial (m).
    pub predicted_lateral_error_m: f64,
    /// The step size σ used.
    pub step: f64,
    /// The parameters held at a bound (`"alpha[1]"`, …).
    pub clamped: Vec<String>,
    /// This error over the previous iteration's, when the knot has a history.
    pub error_growth: Option<f64>,
    /// Whether the step was saved into the design.
    pub saved: bool,
}

impl LearnReport {
    /// The report of `outcome`, saved or not.
    pub fn of(outcome: &Outcome, saved: bool) -> LearnReport {
        LearnReport {
            knot: outcome.knot.clone(),
            length_error_m: outcome.measured.length_error_m,
            lateral_error_m: outcome.measured.lateral_error_m,
            alpha_before: outcome.alpha_before,
            alpha_after: outcome.alpha_after,
            predicted_length_error_m: outcome.predicted.length_error_m,
            predicted_lateral_error_m: outcome.predicted.lateral_error_m,
            step: outcome.step,
            clamped: outcome.clamped.iter().map(|&c| c.to_owned()).collect(),
            error_growth: outcome.error_growth,
            saved,
        }
    }
}

/// Serde adapter for a [`Vehicle`] inside an edit: carried as the vehicle's own JSON text.
///
/// The design file leaves out an absent `yaw_rate_max` (`skip_serializing_if`), which a
/// format without field names (the postcard wire) cannot read back; the JSON text keeps the
/// design type as the one definition of a vehicle, with its own validation of fields.
mod vehicle_as_json {
    use serde::{Deserialize as _, Deserializer, Serializer, de::Error as _, ser::Error as _};

    use crate::design::Vehicle;

    pub(super) fn serialize<S: Serializer>(v: &Vehicle, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&serde_json::to_string(v).map_err(S::Error::custom)?)
    }

    pub(super) fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vehicle, D::Error> {
        let text = String::deserialize(d)?;
        serde_json::from_str(&text).map_err(D::Error::custom)
    }
}

/// One change a viewer makes to a design. Lengths in metres, points in world coordinates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Edit {
    /// Add a bar.
    AddBar(Bar),
    /// Move a bar's two ends.
    MoveBar {
        /// Bar id.
        id: String,
        /// New axis start (m).
        from: [f64; 3],
        /// New axis end (m).
        to: [f64; 3],
    },
    /// Delete a bar (refused while knots are on it).
    DeleteBar {
        /// Bar id.
        id: String,
    },
    /// Place a new knot on a bar.
    PlaceKnot {
        /// New knot id.
        id: String,
        /// The bar.
        bar: String,
        /// Distance along the bar from its `from` end (m).
        at_m: f64,
        /// Knot type.
        kind: String,
    },
    /// Move a knot along its bar or to another bar.
    MoveKnot {
        /// Knot id.
        id: String,
        /// The bar it is now on.
        bar: String,
        /// Distance along that bar (m).
        at_m: f64,
    },
    /// Change a knot's type (`pdata` only for `custom`).
    RetypeKnot {
        /// Knot id.
        id: String,
        /// New type.
        kind: String,
        /// P-data rows for a `custom` knot.
        pdata: Option<Vec<Vec<i64>>>,
    },
    /// Change the rope length of the link of `rope` that ends at knot `to`.
    SetLinkLength {
        /// Rope id.
        rope: String,
        /// The knot the link ends at.
        to: String,
        /// New length (m).
        length_m: f64,
    },
    /// Add a rope.
    AddRope(Rope),
    /// Add a vehicle (carried on the wire as the vehicle's JSON text, see `vehicle_as_json`).
    AddVehicle(#[serde(with = "vehicle_as_json")] Vehicle),
    /// Give a rope to another vehicle. The rope keeps its place in the design order, so the
    /// new vehicle lays it where it stands among its own ropes.
    SetRopeVehicle {
        /// Rope id.
        rope: String,
        /// The vehicle that lays it now (refused if it is not; needed for rebasing, since
        /// the old vehicle's rope order changes too).
        from: String,
        /// The vehicle that lays it after the edit.
        to: String,
    },
    /// Change the order in which a vehicle ties its knots: move a rope to place `index`
    /// (0 = laid first) among the ropes of its vehicle, which lays its ropes in design order.
    /// The order of the links within a rope is its geometry (each link starts where the
    /// previous one ends), so it is not reordered.
    MoveRope {
        /// Rope id.
        rope: String,
        /// The rope's vehicle (refused if it is not the rope's).
        vehicle: String,
        /// New place among that vehicle's ropes.
        index: u32,
    },
    /// One learning step for a knot from a measured trial ([`learning::step`]): the knot's α
    /// becomes the updated one and the trial is appended to its learning history.
    Learn(LearnTrial),
    /// Undo the last live edit of this design.
    Undo,
    /// Redo the last undone edit.
    Redo,
}

/// Why an edit cannot be applied.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EditError {
    /// The edit names something the design does not have.
    #[error("unknown {what} \"{id}\"")]
    Unknown {
        /// `bar`, `knot`, `rope` or `link`.
        what: &'static str,
        /// The id it names.
        id: String,
    },
    /// The edit adds something whose id is taken.
    #[error("a {what} \"{id}\" already exists")]
    Duplicate {
        /// `bar`, `knot`, `rope` or `vehicle`.
        what: &'static str,
        /// The id.
        id: String,
    },
    /// The edited design does not validate.
    #[error("the edit makes the design invalid:\n{0}")]
    Invalid(DesignErrors),
    /// Undo and redo act on the edit history, not on a design.
    #[error("undo and redo act on the history of the design, not on its content")]
    History,
    /// The edit expects the design to be otherwise than it is (the reason).
    #[error("{0}")]
    Mismatch(String),
    /// The learning step cannot be taken.
    #[error("the learning step cannot be taken: {0}")]
    Learning(#[from] LearningError),
}

/// What an edit reads or writes, for deciding whether two edits commute.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Touch {
    /// A bar, by id.
    Bar(String),
    /// A knot, by id.
    Knot(String),
    /// A rope, by id.
    Rope(String),
    /// A vehicle, by id.
    Vehicle(String),
    /// The whole design (undo, redo, a save from outside the live session).
    All,
}

impl Touch {
    /// Whether two touches may refer to the same element.
    pub fn overlaps(&self, other: &Touch) -> bool {
        matches!((self, other), (Touch::All, _) | (_, Touch::All)) || self == other
    }
}

impl Edit {
    /// Every element this edit reads or writes. Two edits commute (either order gives the same
    /// design) when no touch of one overlaps a touch of the other.
    pub fn touches(&self) -> Vec<Touch> {
        match self {
            Edit::AddBar(b) => vec![Touch::Bar(b.id.clone())],
            Edit::MoveBar { id, .. } | Edit::DeleteBar { id } => vec![Touch::Bar(id.clone())],
            Edit::PlaceKnot { id, bar, .. } | Edit::MoveKnot { id, bar, .. } => {
                vec![Touch::Knot(id.clone()), Touch::Bar(bar.clone())]
            }
            Edit::RetypeKnot { id, .. } => vec![Touch::Knot(id.clone())],
            Edit::SetLinkLength { rope, to, .. } => {
                vec![Touch::Rope(rope.clone()), Touch::Knot(to.clone())]
            }
            Edit::AddRope(r) => {
                let mut t = vec![
                    Touch::Rope(r.id.clone()),
                    Touch::Vehicle(r.vehicle.clone()),
                    Touch::Knot(r.start.clone()),
                ];
                t.extend(r.links.iter().map(|l| Touch::Knot(l.to.clone())));
                t
            }
            Edit::AddVehicle(v) => vec![Touch::Vehicle(v.id.clone())],
            Edit::SetRopeVehicle { rope, from, to } => vec![
                Touch::Rope(rope.clone()),
                Touch::Vehicle(from.clone()),
                Touch::Vehicle(to.clone()),
            ],
            Edit::MoveRope { rope, vehicle, .. } => {
                vec![Touch::Rope(rope.clone()), Touch::Vehicle(vehicle.clone())]
            }
            // It writes the knot's α and history only; the measurement is applied to the
            // design as it is when the step arrives.
            Edit::Learn(t) => vec![Touch::Knot(t.knot.clone())],
            Edit::Undo | Edit::Redo => vec![Touch::All],
        }
    }

    /// Applies the edit to `design` and validates the result; on error `design` may be
    /// partly changed, so apply to a copy.
    pub fn apply(&self, design: &mut Design) -> Result<(), EditError> {
        self.apply_learning(design).map(drop)
    }

    /// [`Edit::apply`], also returning the outcome of an [`Edit::Learn`].
    pub fn apply_learning(&self, design: &mut Design) -> Result<Option<Outcome>, EditError> {
        let mut learned = None;
        match self {
            Edit::AddBar(b) => {
                fresh("bar", &b.id, design.bars.iter().map(|x| &x.id))?;
                design.bars.push(b.clone());
            }
            Edit::MoveBar { id, from, to } => {
                let bar = find_mut("bar", id, &mut design.bars, |b| &b.id)?;
                bar.from = *from;
                bar.to = *to;
            }
            Edit::DeleteBar { id } => {
                find_mut("bar", id, &mut design.bars, |b| &b.id)?;
                design.bars.retain(|b| &b.id != id);
            }
            Edit::PlaceKnot {
                id,
                bar,
                at_m,
                kind,
            } => {
                fresh("knot", id, design.knots.iter().map(|x| &x.id))?;
                design
                    .knots
                    .push(Knot::new(id.clone(), bar.clone(), *at_m, kind.clone()));
            }
            Edit::MoveKnot { id, bar, at_m } => {
                let knot = find_mut("knot", id, &mut design.knots, |k| &k.id)?;
                knot.bar = bar.clone();
                knot.at_m = *at_m;
            }
            Edit::RetypeKnot { id, kind, pdata } => {
                let knot = find_mut("knot", id, &mut design.knots, |k| &k.id)?;
                knot.kind = kind.clone();
                knot.pdata = pdata.clone();
            }
            Edit::SetLinkLength { rope, to, length_m } => {
                let r = find_mut("rope", rope, &mut design.ropes, |r| &r.id)?;
                let link =
                    r.links
                        .iter_mut()
                        .find(|l| &l.to == to)
                        .ok_or_else(|| EditError::Unknown {
                            what: "link",
                            id: format!("{rope}->{to}"),
                        })?;
                link.length_m = *length_m;
            }
            Edit::AddRope(r) => {
                fresh("rope", &r.id, design.ropes.iter().map(|x| &x.id))?;
                design.ropes.push(r.clone());
            }
            Edit::AddVehicle(v) => {
                fresh("vehicle", &v.id, design.vehicles.iter().map(|x| &x.id))?;
                design.vehicles.push(v.clone());
            }
            Edit::SetRopeVehicle { rope, from, to } => {
                if !design.vehicles.iter().any(|v| &v.id == to) {
                    return Err(EditError::Unknown {
                        what: "vehicle",
                        id: to.clone(),
                    });
                }
                let r = find_mut("rope", rope, &mut design.ropes, |r| &r.id)?;
                if &r.vehicle != from {
                    return Err(EditError::Mismatch(format!(
                        "rope \"{rope}\" is laid by vehicle \"{}\", not \"{from}\"",
                        r.vehicle
                    )));
                }
                r.vehicle = to.clone();
            }
            Edit::MoveRope {
                rope,
                vehicle,
                index,
            } => move_rope(design, rope, vehicle, *index)?,
            Edit::Learn(t) => {
                let outcome = t.outcome(design)?;
                learning::apply(design, &outcome)?;
                learned = Some(outcome);
            }
            Edit::Undo | Edit::Redo => return Err(EditError::History),
        }
        design.validate().map_err(EditError::Invalid)?;
        Ok(learned)
    }
}

/// Moves rope `rope` of `vehicle` to place `index` among that vehicle's ropes.
fn move_rope(design: &mut Design, rope: &str, vehicle: &str, index: u32) -> Result<(), EditError> {
    let at = design
        .ropes
        .iter()
        .position(|r| r.id == rope)
        .ok_or_else(|| EditError::Unknown {
            what: "rope",
            id: rope.to_owned(),
        })?;
    if design.ropes[at].vehicle != vehicle {
        return Err(EditError::Mismatch(format!(
            "rope \"{rope}\" is laid by vehicle \"{}\", not \"{vehicle}\"",
            design.ropes[at].vehicle
        )));
    }
    let moved = design.ropes.remove(at);
    let siblings: Vec<usize> = (0..design.ropes.len())
        .filter(|&i| design.ropes[i].vehicle == vehicle)
        .collect();
    let index = usize::try_from(index).unwrap_or(usize::MAX);
    let to = match (siblings.get(index), siblings.last()) {
        (Some(&i), _) => i,
        (None, Some(&last)) if index == siblings.len() => last + 1,
        (None, None) if index == 0 => at,
        _ => {
            return Err(EditError::Mismatch(format!(
                "vehicle \"{vehicle}\" lays {} ropes: place {index} is out of range",
                siblings.len() + 1
            )));
        }
    };
    design.ropes.insert(to, moved);
    Ok(())
}

/// Refuses an id already in use.
fn fresh<'a>(
    what: &'static str,
    id: &str,
    mut ids: impl Iterator<Item = &'a String>,
) -> Result<(), EditError> {
    if ids.any(|x| x == id) {
        Err(EditError::Duplicate {
            what,
            id: id.to_owned(),
        })
    } else {
        Ok(())
    }
}

/// The element with id `id`, or an [`EditError::Unknown`].
fn find_mut<'a, T>(
    what: &'static str,
    id: &str,
    items: &'a mut [T],
    key: impl Fn(&T) -> &String,
) -> Result<&'a mut T, EditError> {
    items
        .iter_mut()
        .find(|x| key(x) == id)
        .ok_or_else(|| EditError::Unknown {
            what,
            id: id.to_owned(),
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::{canopy, munter as design};
    use crate::output::scene::Scene;

    #[test]
    fn edits_apply_and_validate() {
        let mut d = design();
        Edit::SetLinkLength {
            rope: "r1".into(),
            to: "k1".into(),
            length_m: 6.5,
        }
        .apply(&mut d)
        .unwrap();
        assert_eq!(d.ropes[0].links[0].length_m, 6.5);
        let bad = Edit::DeleteBar { id: "b1".into() }.apply(&mut d.clone());
        assert!(matches!(bad, Err(EditError::Invalid(_))), "{bad:?}");
        let unknown = Edit::MoveKnot {
            id: "nope".into(),
            bar: "b0".into(),
            at_m: 0.5,
        }
        .apply(&mut d.clone());
        assert!(matches!(
            unknown,
            Err(EditError::Unknown { what: "knot", .. })
        ));
        let dup = Edit::PlaceKnot {
            id: "k0".into(),
            bar: "b0".into(),
            at_m: 0.5,
            kind: "over-bar".into(),
        }
        .apply(&mut d.clone());
        assert!(matches!(dup, Err(EditError::Duplicate { .. })));
    }

    #[test]
    fn touches_decide_commutation() {
        let a = Edit::MoveBar {
            id: "b0".into(),
            from: [0.0; 3],
            to: [1.0; 3],
        };
        let b = Edit::RetypeKnot {
            id: "k1".into(),
            kind: "half-hitch".into(),
            pdata: None,
        };
        let c = Edit::MoveKnot {
            id: "k0".into(),
            bar: "b0".into(),
            at_m: 0.2,
        };
        let overlap = |x: &Edit, y: &Edit| {
            x.touches()
                .iter()
                .any(|t| y.touches().iter().any(|u| t.overlaps(u)))
        };
        assert!(!overlap(&a, &b));
        assert!(overlap(&a, &c));
        assert!(overlap(&Edit::Undo, &b));
    }

    fn rope_order(d: &Design) -> Vec<(&str, &str)> {
        d.ropes
            .iter()
            .map(|r| (r.id.as_str(), r.vehicle.as_str()))
            .collect()
    }

    #[test]
    fn a_rope_changes_vehicle_and_place() {
        let mut d = canopy();
        let to_q1 = Edit::SetRopeVehicle {
            rope: "east".into(),
            from: "q2".into(),
            to: "q1".into(),
        };
        to_q1.apply(&mut d).unwrap();
        assert_eq!(rope_order(&d), [("west", "q1"), ("east", "q1")]);
        // East is now laid first by q1.
        Edit::MoveRope {
            rope: "east".into(),
            vehicle: "q1".into(),
            index: 0,
        }
        .apply(&mut d)
        .unwrap();
        assert_eq!(rope_order(&d), [("east", "q1"), ("west", "q1")]);
        // And last again.
        Edit::MoveRope {
            rope: "east".into(),
            vehicle: "q1".into(),
            index: 1,
        }
        .apply(&mut d)
        .unwrap();
        assert_eq!(rope_order(&d), [("west", "q1"), ("east", "q1")]);
        let plan = crate::plan(&d).unwrap();
        let scene = Scene::build("r", &d, &plan);
        assert_eq!(scene.ropes[1].vehicle, "q1");
        assert_eq!(scene.ropes[1].knots, ["n8", "s7", "n6"]);
    }

    #[test]
    fn rope_edits_refuse_what_does_not_fit() {
        let d = canopy();
        let wrong_from = Edit::SetRopeVehicle {
            rope: "east".into(),
            from: "q1".into(),
            to: "q1".into(),
        }
        .apply(&mut d.clone());
        assert!(
            matches!(&wrong_from, Err(EditError::Mismatch(m)) if m.contains("\"q2\"")),
            "{wrong_from:?}"
        );
        let no_vehicle = Edit::SetRopeVehicle {
            rope: "east".into(),
            from: "q2".into(),
            to: "q9".into(),
        }
        .apply(&mut d.clone());
        assert!(matches!(
            no_vehicle,
            Err(EditError::Unknown {
                what: "vehicle",
                ..
            })
        ));
        let out_of_range = Edit::MoveRope {
            rope: "west".into(),
            vehicle: "q1".into(),
            index: 2,
        }
        .apply(&mut d.clone());
        assert!(
            matches!(&out_of_range, Err(EditError::Mismatch(m)) if m.contains("out of range")),
            "{out_of_range:?}"
        );
        let unknown = Edit::MoveRope {
            rope: "north".into(),
            vehicle: "q1".into(),
            index: 0,
        }
        .apply(&mut d.clone());
        assert!(matches!(
            unknown,
            Err(EditError::Unknown { what: "rope", .. })
        ));
        // A vehicle's only rope stays where it is.
        let mut same = d.clone();
        Edit::MoveRope {
            rope: "east".into(),
            vehicle: "q2".into(),
            index: 0,
        }
        .apply(&mut same)
        .unwrap();
        assert_eq!(same, d);
    }

    #[test]
    fn rope_edits_conflict_with_edits_of_either_vehicle() {
        let reassign = Edit::SetRopeVehicle {
            rope: "east".into(),
            from: "q2".into(),
            to: "q1".into(),
        };
        let reorder_q1 = Edit::MoveRope {
            rope: "west".into(),
            vehicle: "q1".into(),
            index: 0,
        };
        let reorder_q3 = Edit::MoveRope {
            rope: "south".into(),
            vehicle: "q3".into(),
            index: 0,
        };
        let overlap = |x: &Edit, y: &Edit| {
            x.touches()
                .iter()
                .any(|t| y.touches().iter().any(|u| t.overlaps(u)))
        };
        assert!(overlap(&reassign, &reorder_q1));
        assert!(!overlap(&reassign, &reorder_q3));
        let learn = Edit::Learn(LearnTrial {
            knot: "n2".into(),
            length_error_m: 0.0,
            lateral_error_m: 0.0,
            step: 1.0,
        });
        assert!(!overlap(&learn, &reassign));
    }

    #[test]
    fn a_learning_step_is_saved_into_the_knot() {
        let mut d = design();
        let trial = LearnTrial {
            knot: "k1".into(),
            length_error_m: 0.05,
            lateral_error_m: -0.02,
            step: learning::DEFAULT_STEP,
        };
        let outcome = Edit::Learn(trial.clone())
            .apply_learning(&mut d)
            .unwrap()
            .expect("a learning step has an outcome");
        let knot = d.knots.iter().find(|k| k.id == "k1").unwrap();
        assert_eq!(knot.alpha, Some(outcome.alpha_after));
        let history = knot.learning.as_ref().unwrap();
        assert_eq!(history.len(), 1);
        assert_eq!(history[0].length_error_m, 0.05);
        let report = LearnReport::of(&outcome, true);
        assert_eq!(report.alpha_after, outcome.alpha_after);
        let plan = crate::plan(&d).unwrap();
        let scene = Scene::build("r", &d, &plan);
        let k1 = scene.knots.iter().find(|k| k.id == "k1").unwrap();
        assert_eq!(k1.learning, *history);
        assert_eq!(k1.alpha, outcome.alpha_after.map(|a| a as f32));
        let bad = Edit::Learn(LearnTrial {
            length_error_m: f64::NAN,
            ..trial
        })
        .apply(&mut d.clone());
        assert!(matches!(&bad, Err(EditError::Learning(_))), "{bad:?}");
    }
}
