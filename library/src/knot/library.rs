//! The library of parameterized knots (§II-B): each type's P-data and default parameters.
//!
//! Knot types are data, not code: every type is a P-data matrix, and the same visit policies
//! realise all of them (see [`crate::knot::policy`]). `anchor` is the rope's fixed start (already
//! tied, nothing to fly) and `custom` takes its P-data from the design.

use schemars::JsonSchema;
use serde::Serialize;

use crate::knot::pdata::{CrossMove, PData};

/// Type name of a rope's fixed start: tied beforehand, no cross moves.
pub const ANCHOR: &str = "anchor";
/// Type name of a knot whose P-data comes from the design.
pub const CUSTOM: &str = "custom";

/// Default clearance d from bar and rope (m).
pub const DEFAULT_CLEARANCE_M: f64 = 0.3;
/// Default speed along cross arcs (m/s).
pub const DEFAULT_ARC_SPEED: f64 = 1.0;

/// One entry of the knot library.
#[derive(Debug, Clone, Copy)]
pub struct KnotType {
    /// Type name as used in designs (`type` field).
    pub name: &'static str,
    /// What the knot is and what it is for.
    pub description: &'static str,
    /// P-data rows; empty for the anchor.
    pub rows: [&'static [i64]; 3],
}

impl KnotType {
    /// The validated P-data of this type (`None` for the anchor, which is not flown).
    pub fn pdata(&self) -> Option<PData> {
        if self.rows[0].is_empty() {
            return None;
        }
        PData::from_rows(&self.rows.map(|r| r.to_vec())).ok()
    }
}

/// Every knot type of the library, in the order they are listed to users.
pub const LIBRARY: &[KnotType] = &[
    KnotType {
        name: ANCHOR,
        description: "The rope's fixed start, tied beforehand: nothing is flown.",
        rows: [&[], &[], &[]],
    },
    KnotType {
        name: "over-bar",
        description: "The rope passes over the bar once: a support without a wrap.",
        rows: [&[1], &[0], &[1]],
    },
    KnotType {
        name: "half-hitch",
        description: "Over the bar, back under it, the end tucked under the standing part.",
        rows: [&[1, 2, 3, 4], &[4, 0, 0, 1], &[1, 1, -2, -2]],
    },
    KnotType {
        name: "munter-hitch",
        description: "The paper's §V-C knot: over the bar, under it, over the standing part, \
                      under the bar again.",
        rows: [&[1, 2, 3, 4, 5], &[4, 0, 0, 1, 0], &[-1, 2, -3, 2, -1]],
    },
    KnotType {
        name: "round-turn",
        description: "Two full wraps around the bar progressing to the right.",
        rows: [&[1, 2, 3, 4], &[0, 0, 0, 0], &[1, -2, 3, -4]],
    },
    KnotType {
        name: "clove-hitch",
        description: "Two wraps in the same sense, the second crossing the first, the end \
                      tucked under the crossing.",
        rows: [
            &[1, 2, 3, 4, 5, 6, 7, 8],
            &[4, 0, 0, 1, 8, 0, 0, 5],
            &[-1, 3, -4, 2, 1, 1, -2, -2],
        ],
    },
    KnotType {
        name: "girth-hitch",
        description: "Two wraps in opposite senses on either side of the standing part (a cow \
                      hitch tied with the end), the end tucked under the crossing.",
        rows: GIRTH_HITCH_ROWS,
    },
];

/// P-data of the girth hitch tied with the end (see the `girth_hitch_topology` test, which
/// derives it from its flown path).
const GIRTH_HITCH_ROWS: [&[i64]; 3] = [
    &[1, 2, 3, 4, 5, 6, 7, 8],
    &[4, 0, 0, 1, 8, 0, 0, 5],
    &[-1, 3, -4, 2, 1, -1, 2, -2],
];

/// Looks up a library knot type by name (not `custom`).
pub fn find(name: &str) -> Option<&'static KnotType> {
    LIBRARY.iter().find(|k| k.name == name)
}

/// Names of the library's knot types.
pub fn names() -> impl Iterator<Item = &'static str> {
    LIBRARY.iter().map(|k| k.name)
}

/// A knot type as listed to users (`flyknot knots --json`, `GET /api/knots`).
#[derive(Debug, Clone, Serialize, JsonSchema)]
pub struct KnotListing {
    /// Type name.
    pub name: &'static str,
    /// What it is.
    pub description: &'static str,
    /// P-data (absent for the anchor).
    pub pdata: Option<PData>,
    /// Cross moves extracted from the P-data.
    pub cross_moves: Vec<CrossMove>,
    /// Default clearance d (m).
    pub clearance_m: f64,
    /// Default arc speed (m/s).
    pub arc_speed: f64,
}

/// The whole library as listed to users.
pub fn listing() -> Vec<KnotListing> {
    LIBRARY
        .iter()
        .map(|k| {
            let pdata = k.pdata();
            KnotListing {
                name: k.name,
                description: k.description,
                cross_moves: pdata.as_ref().map(PData::cross_moves).unwrap_or_default(),
                pdata,
                clearance_m: DEFAULT_CLEARANCE_M,
                arc_speed: DEFAULT_ARC_SPEED,
            }
        })
        .collect()
}
