//! What the browser editor draws of a rope simulation ([`crate::rope::sim`]): the ropes over
//! time, thinned for drawing, the settled ropes last, and the outcome per knot and link with
//! the simulation's verdicts. Built once per simulated revision by the server and sent whole
//! (`GET /api/designs/{id}/simulation/view`, a [`crate::output::wire`] frame).

use serde::{Deserialize, Serialize};

use crate::output::scene::SceneViolation;
use crate::rope::sim::Simulation;

/// Most points kept of one rope in one frame: enough to draw its wraps on a bar at the scale
/// of a structure, few enough that a minute of simulation at 10 Hz stays a few megabytes.
pub const MAX_VIEW_POINTS: usize = 240;

/// The drawable result of simulating one revision of a design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimulatedView {
    /// The design revision simulated.
    pub revision: String,
    /// Whether the ropes came to rest.
    pub settled: bool,
    /// Simulated time, from the first rope laid to rest (s).
    pub simulated_s: f32,
    /// Rope ids, in the order of each frame's ropes.
    pub ropes: Vec<String>,
    /// The ropes over time, in time order; the last frame is the settled ropes.
    pub frames: Vec<ViewFrame>,
    /// Every knot on a laid rope, in design order.
    pub knots: Vec<ViewKnot>,
    /// Every laid link.
    pub links: Vec<ViewLink>,
    /// Every verdict of the simulation, the plan's included.
    pub violations: Vec<SceneViolation>,
}

/// The ropes at one time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ViewFrame {
    /// Time on the plan's timeline (s).
    pub t: f32,
    /// Each rope laid so far: its points flattened `[x, y, z, x, y, z, …]` (m), at most
    /// [`MAX_VIEW_POINTS`] of them, the first and last always kept.
    pub ropes: Vec<Vec<f32>>,
}

/// A knot as the settled rope ties it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ViewKnot {
    /// Knot id.
    pub id: String,
    /// Whether the settled rope reads as the design's P-data.
    pub formed: bool,
    /// How far it slipped after it was tied (m), where measured.
    pub slip_m: Option<f32>,
}

/// A link as the settled rope hangs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ViewLink {
    /// `"<from>-><to>"`.
    pub id: String,
    /// Settled sag (m).
    pub sag_m: f32,
    /// The plan's catenary sag (m), if it has one.
    pub catenary_sag_m: Option<f32>,
    /// Tension at the `from` end (N).
    pub tension_from_n: f32,
    /// Tension at the `to` end (N).
    pub tension_to_n: f32,
}

impl SimulatedView {
    /// The view of `sim`, the simulation of design `revision`: its frames thinned to
    /// [`MAX_VIEW_POINTS`] per rope, then the settled ropes as a last frame at the end of the
    /// simulated time. Cost: linear in the frames' points.
    pub fn of(sim: &Simulation, revision: &str) -> SimulatedView {
        let mut frames: Vec<ViewFrame> = sim
            .frames
            .iter()
            .map(|f| ViewFrame {
                t: f.t as f32,
                ropes: f.ropes.iter().map(|r| thin(r)).collect(),
            })
            .collect();
        let end = frames
            .last()
            .map_or(0.0, |f| f.t)
            .max(sim.simulated_s as f32);
        frames.push(ViewFrame {
            t: end,
            ropes: sim
                .ropes
                .iter()
                .map(|r| {
                    let points: Vec<[f32; 3]> =
                        r.points.iter().map(|p| p.map(|x| x as f32)).collect();
                    thin(&points)
                })
                .collect(),
        });
        SimulatedView {
            revision: revision.to_owned(),
            settled: sim.settled,
            simulated_s: sim.simulated_s as f32,
            ropes: sim.ropes.iter().map(|r| r.id.clone()).collect(),
            frames,
            knots: sim
                .knots
                .iter()
                .map(|k| ViewKnot {
                    id: k.id.clone(),
                    formed: k.formed,
                    slip_m: k.slip_m.map(|s| s as f32),
                })
                .collect(),
            links: sim
                .links
                .iter()
                .map(|l| ViewLink {
                    id: l.id.clone(),
                    sag_m: l.sag_m as f32,
                    catenary_sag_m: l.catenary_sag_m.map(|s| s as f32),
                    tension_from_n: l.tension_from_n as f32,
                    tension_to_n: l.tension_to_n as f32,
                })
                .collect(),
            violations: sim
                .feasibility
                .violations
                .iter()
                .map(SceneViolation::of)
                .collect(),
        }
    }

    /// The frame to draw at time `t` (s): the last one at or before it, the first before the
    /// first; `None` (the finished structure) gives the settled ropes. `None` only when there
    /// are no frames.
    pub fn frame_at(&self, t: Option<f32>) -> Option<(usize, &ViewFrame)> {
        let i = match t {
            None => self.frames.len().checked_sub(1)?,
            Some(t) => self.frames.partition_point(|f| f.t <= t).saturating_sub(1),
        };
        self.frames.get(i).map(|f| (i, f))
    }
}

/// `points` flattened, every k-th kept so that at most [`MAX_VIEW_POINTS`] remain, the last
/// always among them.
fn thin(points: &[[f32; 3]]) -> Vec<f32> {
    let stride = points.len().div_ceil(MAX_VIEW_POINTS).max(1);
    let last = points.len().saturating_sub(1);
    let mut out = Vec::with_capacity(3 * MAX_VIEW_POINTS.min(points.len()) + 3);
    for (i, p) in points.iter().enumerate() {
        if i % stride == 0 || i == last {
            out.extend_from_slice(p);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_frame_at_a_time_is_the_last_one_laid_by_then() {
        let frame = |t: f32| ViewFrame {
            t,
            ropes: vec![vec![t, 0.0, 0.0]],
        };
        let mut view = SimulatedView {
            revision: "r".into(),
            settled: true,
            simulated_s: 2.0,
            ropes: vec!["r1".into()],
            frames: vec![frame(0.5), frame(1.0), frame(2.0)],
            knots: vec![],
            links: vec![],
            violations: vec![],
        };
        let at = |v: &SimulatedView, t| v.frame_at(t).map(|(i, _)| i);
        assert_eq!(at(&view, Some(0.0)), Some(0), "before the first: the first");
        assert_eq!(at(&view, Some(1.0)), Some(1));
        assert_eq!(at(&view, Some(1.9)), Some(1));
        assert_eq!(at(&view, Some(9.0)), Some(2));
        assert_eq!(at(&view, None), Some(2), "finished: settled");
        view.frames.clear();
        assert_eq!(at(&view, None), None);
        assert_eq!(at(&view, Some(1.0)), None);
    }

    #[test]
    fn thinning_keeps_the_ends_and_the_bound() {
        for n in [0, 1, 2, 239, 240, 241, 1000, 4801] {
            let points: Vec<[f32; 3]> = (0..n).map(|i| [i as f32, 0.0, 0.0]).collect();
            let flat = thin(&points);
            let kept = flat.len() / 3;
            assert!(kept <= MAX_VIEW_POINTS + 1, "{n}: {kept}");
            assert_eq!(kept == 0, n == 0);
            if n > 0 {
                assert_eq!(flat[0], 0.0);
                assert_eq!(flat[flat.len() - 3], (n - 1) as f32);
            }
            if n <= MAX_VIEW_POINTS {
                assert_eq!(kept, n, "short ropes are kept whole");
            }
        }
    }
}
