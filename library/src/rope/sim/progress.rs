//! How a knot forms while its rope is laid: the most of the design's P-data the rope had at
//! once, when, and when it lost it, and what the vehicle was flying then.
//!
//! A designer whose knot does not settle formed wants to know where it went wrong: whether
//! the rope never made a crossing the plan's path makes, or made the knot and lost it (and in
//! which cross move). The rope is read in the knot plane every [`PROGRESS_STEP_S`] as the
//! settled rope is ([`super::report::read_pdata`]); a reading is compared with the design's
//! *prefixes* ([`PData::prefix`]), the diagrams of its first passages, which is what a rope
//! laid move by move has on its way.

use schemars::JsonSchema;
use serde::Serialize;

use crate::knot::pdata::PData;
use crate::motion::trajectory::{SegmentKind, Trajectory};
use crate::plan::KnotPlan;

/// Time between two readings of a knot's rope while it is laid and settles (s).
pub const PROGRESS_STEP_S: f64 = 0.1;

/// How far a knot got while its rope was laid and settled.
#[derive(Debug, Clone, PartialEq, Serialize, JsonSchema)]
pub struct KnotProgress {
    /// The most columns of the design's P-data the rope had at once: its reading equal to
    /// the design's diagram of that many first passages (0: not even the first).
    pub columns: usize,
    /// How many columns the design's P-data has.
    pub of: usize,
    /// When the rope first had them (s, plan time; absent with 0 columns).
    pub at_s: Option<f64>,
    /// When it no longer had them, if it lost them and never had them again (s).
    pub lost_at_s: Option<f64>,
    /// What the knot's vehicle was flying when the rope lost them: `cross move i of n`, `the
    /// join after cross move i`, `the approach` (to this knot), `a hold`, `laying knot K`
    /// (a later knot of its rope), or `holding the rope` (after its last move with it, while
    /// the ropes settle).
    pub lost_during: Option<String>,
}

/// Follows one knot's readings (see the module docs).
#[derive(Debug, Clone)]
pub(crate) struct Tracker {
    /// The design's prefixes, `prefixes[i]` of its first `i + 1` passages (none where those
    /// have no crossing of their own yet: a first passage under rope laid later).
    prefixes: Vec<Option<PData>>,
    best: usize,
    at: Option<f64>,
    lost: Option<f64>,
}

impl Tracker {
    /// A tracker of a knot whose design has P-data `want`.
    pub(crate) fn new(want: &PData) -> Tracker {
        let m = u32::try_from(want.len()).unwrap_or(u32::MAX);
        Tracker {
            prefixes: (1..=m).map(|l| want.prefix(l)).collect(),
            best: 0,
            at: None,
            lost: None,
        }
    }

    /// The rope reads `reading` at time `t` (s): `None` where it has no P-data there.
    /// Cost: O(M) comparisons of P-data of at most M columns.
    pub(crate) fn look(&mut self, t: f64, reading: Option<&PData>) {
        let columns = reading.map_or(0, |r| {
            self.prefixes
                .iter()
                .rposition(|p| p.as_ref() == Some(r))
                .map_or(0, |i| i + 1)
        });
        if columns > self.best {
            self.best = columns;
            self.at = Some(t);
            self.lost = None;
        } else if columns == self.best {
            self.lost = None;
        } else if self.lost.is_none() {
            self.lost = Some(t);
        }
    }

    /// What the readings say, with what the vehicle flying `trajectory` did when the knot
    /// was lost: its cross moves are the pieces of plan knot `knot` (an index in `knots`, the
    /// plan's), and after `release` (s) it holds the rope.
    pub(crate) fn progress(
        &self,
        trajectory: &Trajectory,
        knot: (usize, &[KnotPlan]),
        release: f64,
    ) -> KnotProgress {
        KnotProgress {
            columns: self.best,
            of: self.prefixes.len(),
            at_s: self.at,
            lost_at_s: self.lost,
            lost_during: self.lost.map(|t| during(trajectory, knot, release, t)),
        }
    }
}

/// What the vehicle flying `trajectory` is doing at `t` (s), as [`KnotProgress::lost_during`]
/// says it, the cross moves counted among the pieces of plan knot `knot` (of `knots`).
fn during(
    trajectory: &Trajectory,
    (knot, knots): (usize, &[KnotPlan]),
    release: f64,
    t: f64,
) -> String {
    if t > release {
        return "holding the rope".to_owned();
    }
    let crosses: Vec<_> = trajectory
        .segments
        .iter()
        .filter(|s| s.kind == SegmentKind::Cross && s.knot == Some(knot))
        .collect();
    let done = crosses.iter().filter(|s| s.t_start <= t).count();
    let piece = trajectory
        .segment_index(t)
        .and_then(|i| trajectory.segments.get(i));
    if let Some(other) = piece.and_then(|s| s.knot).filter(|&k| k != knot)
        && let Some(kp) = knots.get(other)
    {
        return format!("laying knot {}", kp.id);
    }
    match piece.map(|s| s.kind) {
        Some(SegmentKind::Cross) => format!("cross move {done} of {}", crosses.len()),
        Some(SegmentKind::Join) => format!("the join after cross move {done}"),
        Some(SegmentKind::Approach) => "the approach".to_owned(),
        Some(SegmentKind::Hold) => "a hold".to_owned(),
        Some(SegmentKind::Transit) | None => "holding the rope".to_owned(),
    }
}

impl KnotProgress {
    /// The progress as a clause of a `knot-not-formed` verdict, e.g. `the rope had the
    /// design's first 4 of 5 columns at 9.90 s and lost them at 11.10 s, during cross move 4
    /// of 4`.
    pub fn describe(&self) -> String {
        let had = match self.at_s {
            Some(at) if self.columns == self.of => {
                format!("the rope had all {} columns at {at:.2} s", self.of)
            }
            Some(at) => format!(
                "the rope had the design's first {} of {} columns at {at:.2} s",
                self.columns, self.of
            ),
            None => return "the rope never had the design's first column".to_owned(),
        };
        match (self.lost_at_s, &self.lost_during) {
            (Some(t), Some(what)) => format!("{had} and lost them at {t:.2} s, during {what}"),
            _ => had,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pd(rows: [&[i64]; 3]) -> PData {
        PData::from_rows(&rows.map(<[i64]>::to_vec)).expect("valid P-data")
    }

    /// The readings of a half hitch laid move by move, lost in the end: the tracker keeps
    /// the most it had and when it lost it; getting it back clears the loss.
    #[test]
    fn a_tracker_keeps_the_most_columns_and_when_they_were_lost() {
        let want = pd([&[1, 2, 3, 4], &[4, 0, 0, 1], &[1, 1, -2, -2]]);
        let mut t = Tracker::new(&want);
        let over = pd([&[1], &[0], &[1]]);
        let turn = want.prefix(3).expect("a prefix");
        t.look(1.0, None);
        t.look(2.0, Some(&over));
        t.look(3.0, Some(&turn));
        t.look(4.0, Some(&over));
        assert_eq!((t.best, t.at, t.lost), (3, Some(3.0), Some(4.0)));
        t.look(5.0, Some(&turn));
        assert_eq!(t.lost, None, "had again");
        t.look(6.0, Some(&want));
        t.look(7.0, Some(&pd([&[1, 2], &[2, 1], &[1, -2]])));
        t.look(8.0, None);
        assert_eq!((t.best, t.at, t.lost), (4, Some(6.0), Some(7.0)));
    }

    #[test]
    fn a_progress_reads_as_a_clause() {
        let p = KnotProgress {
            columns: 4,
            of: 5,
            at_s: Some(9.9),
            lost_at_s: Some(11.1),
            lost_during: Some("cross move 4 of 4".into()),
        };
        assert_eq!(
            p.describe(),
            "the rope had the design's first 4 of 5 columns at 9.90 s and lost them at 11.10 s, during cross move 4 of 4"
        );
        let never = KnotProgress {
            columns: 0,
            of: 5,
            at_s: None,
            lost_at_s: None,
            lost_during: None,
        };
        assert_eq!(
            never.describe(),
            "the rope never had the design's first column"
        );
    }
}
