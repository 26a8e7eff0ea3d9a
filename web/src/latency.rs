//! The drag-to-frame latency of live editing: from the pointer move a drag edit carries to the
//! frame that shows the server's answer to it. It is what a designer feels while dragging a
//! knot: the time the rope and the verdicts take to follow the cursor.
//!
//! Times are the frames' clock (egui's input time, in milliseconds): a move is timed at the
//! first frame that sees it, the answer at the start of the frame after the one that first
//! drew it (so the drawing of that frame is counted). While an edit is in flight the moves
//! that follow wait (one edit in flight at a time); the next edit is timed from the first of
//! them, so the wait is counted too.

use std::collections::VecDeque;

/// Latencies kept (the latest), enough for a percentile of a drag of a few seconds.
const KEPT: usize = 256;

/// Where the latest drag edit is on its way from the pointer to the screen.
#[derive(Debug, Clone, PartialEq)]
enum Stage {
    /// Nothing in flight.
    Idle,
    /// Sent as edit `seq`; `since` is the time of the first move it carries, `sent` the
    /// time it was sent.
    Sent { seq: u64, since: f64, sent: f64 },
    /// Applied by the server as `revision`, not yet drawn.
    Applied {
        revision: String,
        since: f64,
        sent: f64,
    },
}

/// One drag edit's way from the pointer to the screen (ms).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Sample {
    /// From its first move to the start of the frame after the one that drew its answer.
    pub total_ms: f64,
    /// From its first move to its sending (waiting for the edit before it).
    pub waited_ms: f64,
    /// From its sending to the start of the frame that drew its answer (the server's work,
    /// the network, and the frames drawn meanwhile).
    pub answered_ms: f64,
}

/// Measures drag-to-frame latencies (ms); see the module's documentation.
#[derive(Debug, Clone)]
pub struct DragLatency {
    /// The first move since the last edit was sent (ms), if any.
    unsent: Option<f64>,
    stage: Stage,
    /// An answer first drawn in the last frame, measured at the start of this one: the times
    /// of its first move, its sending and that frame.
    drawn: Option<[f64; 3]>,
    measured: VecDeque<Sample>,
    /// The revision the last frame drew, when the first frame to draw it started, and when
    /// the frame after that one started: a scene may arrive before the answer naming it.
    shown: Option<(String, f64, Option<f64>)>,
}

impl Default for DragLatency {
    fn default() -> Self {
        DragLatency {
            unsent: None,
            stage: Stage::Idle,
            drawn: None,
            measured: VecDeque::new(),
            shown: None,
        }
    }
}

impl DragLatency {
    /// The dragged place changed in the frame of time `now_ms`.
    pub fn moved(&mut self, now_ms: f64) {
        self.unsent.get_or_insert(now_ms);
    }

    /// The drag's place went to the server as edit `seq` in the frame of time `now_ms`; it
    /// carries the moves since the last one sent (or, if none was seen, the present one).
    pub fn sent(&mut self, seq: u64, now_ms: f64) {
        let since = self.unsent.take().unwrap_or(now_ms);
        self.stage = Stage::Sent {
            seq,
            since,
            sent: now_ms,
        };
    }

    /// The server applied edit `seq` as `revision`.
    pub fn applied(&mut self, seq: u64, revision: &str) {
        if let Stage::Sent {
            seq: s,
            since,
            sent,
        } = self.stage
            && s == seq
        {
            self.stage = Stage::Applied {
                revision: revision.to_owned(),
                since,
                sent,
            };
        }
    }

    /// The server refused edit `seq`: it is not measured.
    pub fn refused(&mut self, seq: u64) {
        if matches!(self.stage, Stage::Sent { seq: s, .. } if s == seq) {
            self.stage = Stage::Idle;
        }
    }

    /// A frame starts at `now_ms` and draws the scene of `revision`: the frame before it
    /// drew the answer waited for (measured now), or this one does (measured next frame).
    /// Returns whether a measurement waits for the next frame (ask for one).
    ///
    /// The scene and the answer travel apart (the protocol does not order them): a scene
    /// drawn before the answer naming its revision arrived is timed from the frame that drew
    /// it, as the designer saw it then.
    pub fn frame(&mut self, now_ms: f64, revision: Option<&str>) -> bool {
        if let Some([since, sent, drawn]) = self.drawn.take() {
            self.measure(now_ms, [since, sent, drawn]);
        }
        self.shown = match (self.shown.take(), revision) {
            (Some((r, first, after)), Some(now)) if r == now => {
                Some((r, first, after.or(Some(now_ms))))
            }
            (_, revision) => revision.map(|r| (r.to_owned(), now_ms, None)),
        };
        if let Stage::Applied {
            revision: r,
            since,
            sent,
        } = &self.stage
            && Some(r.as_str()) == revision
        {
            let (since, sent) = (*since, *sent);
            self.stage = Stage::Idle;
            match self.shown {
                // Drawn after it was sent (a frame sends its edits after it is drawn), by an
                // earlier frame than this one.
                Some((_, first, Some(after))) if first > sent => {
                    self.measure(after, [since, sent, first]);
                }
                _ => self.drawn = Some([since, sent, now_ms]),
            }
        }
        self.drawn.is_some()
    }

    /// Keeps the latency of an edit whose first move was at `since`, sent at `sent` and
    /// first drawn by the frame starting at `drawn`, measured at `at` (all ms).
    fn measure(&mut self, at: f64, [since, sent, drawn]: [f64; 3]) {
        if self.measured.len() == KEPT {
            self.measured.pop_front();
        }
        self.measured.push_back(Sample {
            total_ms: at - since,
            waited_ms: sent - since,
            answered_ms: drawn - sent,
        });
    }

    /// The latencies measured, oldest first: the latest 256 of them.
    pub fn measured(&self) -> impl ExactSizeIterator<Item = Sample> + '_ {
        self.measured.iter().copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_drag_edit_is_timed_from_its_first_move_to_the_frame_after_its_answer_is_drawn() {
        let mut d = DragLatency::default();
        d.moved(100.0);
        d.sent(7, 100.0);
        // Moves while it is in flight wait for the next edit, timed from the first of them.
        d.moved(116.0);
        d.moved(132.0);
        assert!(!d.frame(140.0, Some("r1")));
        d.applied(6, "r0");
        assert!(!d.frame(150.0, Some("r0")), "another edit's answer");
        d.applied(7, "r1");
        assert!(!d.frame(160.0, Some("r0")), "answered but not yet shown");
        assert!(
            d.frame(170.0, Some("r1")),
            "drawn: measured at the next frame"
        );
        d.sent(8, 180.0);
        assert!(!d.frame(186.0, Some("r1")));
        let total = |d: &DragLatency| d.measured().map(|s| s.total_ms).collect::<Vec<_>>();
        assert_eq!(total(&d), [86.0]);
        d.applied(8, "r2");
        d.frame(200.0, Some("r2"));
        d.frame(216.0, Some("r2"));
        assert_eq!(total(&d), [86.0, 100.0]);
        let last = d.measured().last().unwrap();
        assert_eq!((last.waited_ms, last.answered_ms), (64.0, 20.0));
    }

    #[test]
    fn a_scene_drawn_before_its_answer_arrives_is_timed_from_the_frame_that_drew_it() {
        let mut d = DragLatency::default();
        d.moved(100.0);
        d.sent(1, 100.0);
        assert!(!d.frame(180.0, Some("r1")), "the scene came first");
        d.applied(1, "r1");
        assert!(!d.frame(260.0, Some("r1")), "measured now");
        let s = d.measured().last().unwrap();
        assert_eq!((s.total_ms, s.waited_ms, s.answered_ms), (160.0, 0.0, 80.0));
        // A revision already drawn before the edit left is not its answer's drawing.
        d.moved(300.0);
        d.sent(2, 300.0);
        d.applied(2, "r1");
        assert!(d.frame(340.0, Some("r1")));
        d.frame(380.0, Some("r1"));
        assert_eq!(d.measured().last().unwrap().total_ms, 80.0);
    }

    #[test]
    fn a_refused_edit_is_not_measured_and_only_the_latest_are_kept() {
        let mut d = DragLatency::default();
        d.sent(1, 0.0);
        d.refused(1);
        d.applied(1, "r1");
        d.frame(10.0, Some("r1"));
        d.frame(20.0, Some("r1"));
        assert_eq!(d.measured().len(), 0);
        for seq in 0..(KEPT as u64 + 5) {
            let t = seq as f64 * 10.0;
            d.sent(seq, t);
            d.applied(seq, "r");
            d.frame(t + 1.0, Some("r"));
            d.frame(t + 2.0, Some("r"));
        }
        assert_eq!(d.measured().len(), KEPT);
        assert!(
            d.measured()
                .all(|s| s.total_ms == 2.0 && s.answered_ms == 1.0)
        );
    }
}
