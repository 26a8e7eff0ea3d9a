//! Holds: the hovers a vehicle makes at rest points of its flight to give way to another
//! vehicle (see [`crate::plan::schedule`], which decides them).

use rustc_hash::FxHashMap;
use schemars::JsonSchema;
use serde::Serialize;

/// A hold a vehicle makes at a rest point of its flight to give way to another vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct Delay {
    /// The rest point held at, counting from 0 = home before take-off: every piece of the
    /// flight that starts at rest (apart from holds) starts at a rest point.
    pub rest_point: usize,
    /// When the hold starts (s from take-off).
    pub t: f64,
    /// How long the vehicle hovers (s).
    pub duration: f64,
    /// The vehicle it gives way to.
    pub gives_way_to: String,
    /// Why, in one sentence.
    pub reason: String,
}

/// The holds of every vehicle, by vehicle id.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Holds(FxHashMap<String, Vec<Delay>>);

impl Holds {
    /// The holds of vehicle `id`, in no particular order (empty if it has none).
    pub fn of(&self, id: &str) -> &[Delay] {
        self.0.get(id).map_or(&[], Vec::as_slice)
    }

    /// Adds `delay` to vehicle `id`: a hold at a rest point that already has one grows.
    pub(crate) fn add(&mut self, id: &str, delay: Delay) {
        let list = self.0.entry(id.to_owned()).or_default();
        match list.iter_mut().find(|d| d.rest_point == delay.rest_point) {
            Some(d) => {
                d.duration += delay.duration;
                d.gives_way_to = delay.gives_way_to;
                d.reason = delay.reason;
            }
            None => list.push(delay),
        }
    }
}
