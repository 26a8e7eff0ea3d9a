//! The editor's state, independent of the platform: the latest scene from the server, what is
//! selected, the edits in flight and the server's answers to them, and the messages waiting to
//! be sent. The view follows the server: an edit changes nothing locally until the server's
//! new scene arrives.

use std::collections::BTreeMap;
use std::sync::Arc;

use flyknot::design::Problem;
use flyknot::design::edit::{Edit, LearnReport, LearnTrial};
use flyknot::knot::library;
use flyknot::output::patch::ScenePatch;
use flyknot::output::scene::Scene;
use flyknot::output::simulated::SimulatedView;
use flyknot::output::wire::{ClientMsg, ServerMsg, Viewer};

use crate::camera::Camera;
use crate::latency::DragLatency;
use crate::timeline::Timeline;

/// The state of the connection to the server.
#[derive(Debug, Clone, PartialEq)]
pub enum Connection {
    /// Opening the socket.
    Connecting,
    /// Open and in sync.
    Open,
    /// Closed; the reason, and when the next attempt is made (seconds from now).
    Closed {
        /// Why it closed.
        reason: String,
        /// Seconds until the next attempt.
        retry_in_s: f32,
    },
}

/// The rope simulation of the design, as far as the editor knows it.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Simulation {
    /// Not asked for.
    #[default]
    NotAsked,
    /// Asked for at this revision; the server is simulating.
    Running {
        /// The revision shown when it was asked for.
        revision: String,
    },
    /// The server's simulation of [`SimulatedView::revision`].
    Done(Arc<SimulatedView>),
    /// The server could not simulate the design.
    Failed {
        /// Why, as the server says it.
        reason: String,
    },
}

/// What the user has selected.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub enum Selection {
    /// A bar, by id.
    Bar(String),
    /// A knot, by id.
    Knot(String),
    /// A link, by its id `"<from>-><to>"`.
    Link(String),
    /// A vehicle, by id.
    Vehicle(String),
}

/// The form field an edit came from, so that a refusal is shown next to it.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Field {
    /// The rope length of a link (by link id).
    LinkLength(String),
    /// A bar's end points (by bar id).
    BarEnds(String),
    /// A knot's type or position (by knot id).
    Knot(String),
    /// The "add bar" form.
    AddBar,
    /// Placing a knot from the palette.
    Place,
    /// The "add rope" form.
    AddRope,
    /// The "add vehicle" form.
    AddVehicle,
    /// A rope's vehicle or place in its vehicle's order (by rope id).
    Rope(String),
    /// The learning panel of a knot (by knot id).
    Learn(String),
    /// Undo and redo.
    History,
    /// An input box of a form, by name.
    Form(String),
}

/// An interaction mode of the 3D view.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Tool {
    /// Orbit, select, hover, and drag knots along their bars.
    Select,
    /// The next click on a bar places a knot of this type there.
    Place(String),
}

/// Everything the editor knows and shows.
#[derive(Debug)]
pub struct Editor {
    /// The design's id.
    pub design: String,
    /// The latest scene from the server (shared: panels hold it while they edit the rest).
    pub scene: Option<Arc<Scene>>,
    /// Problems of a design file that does not validate.
    pub invalid: Option<Vec<Problem>>,
    /// The revision shown.
    pub revision: Option<String>,
    /// Who is viewing the design.
    pub viewers: Vec<Viewer>,
    /// This viewer's id.
    pub me: Option<u64>,
    /// The connection's state.
    pub connection: Connection,
    /// A note from the server (a bad message, the design deleted, …).
    pub notice: Option<String>,
    /// The selection.
    pub selection: Option<Selection>,
    /// The 3D view's camera.
    pub camera: Camera,
    /// Whether the camera has been framed on a scene yet.
    pub framed: bool,
    /// The playback state.
    pub timeline: Timeline,
    /// The interaction mode.
    pub tool: Tool,
    /// Knot types offered by the palette: the library's in its order, but the anchor (a rope's
    /// start, not placed by hand).
    pub knot_types: Vec<String>,
    /// Text being typed into fields, by field.
    pub drafts: BTreeMap<Field, String>,
    /// The server's reasons for refused edits, by field (cleared when the field is edited).
    pub refusals: BTreeMap<Field, String>,
    /// Edits sent and not yet answered: sequence number -> field.
    pub pending: BTreeMap<u64, Field>,
    /// Messages to send.
    pub outbox: Vec<ClientMsg>,
    /// Scenes received (whole or as patches), for measuring.
    pub scenes_received: u64,
    /// Why the scene shown is out of sync with the server, when a patch did not fit it (it
    /// should not happen): the connection then reopens without `since`, so that the server
    /// sends the whole scene.
    pub resync: Option<String>,
    /// The latest learning step the server worked out for each knot, by knot id.
    pub learned: BTreeMap<String, LearnReport>,
    /// Where each field was drawn in the last frame (points), for tests and probes.
    pub field_rects: BTreeMap<Field, egui::Rect>,
    /// The rope simulation asked for, and its answer.
    pub simulation: Simulation,
    /// The drag-to-frame latencies of live editing.
    pub drag_latency: DragLatency,
    /// The revision this viewer's last applied edit made.
    last_applied: Option<String>,
    /// Set when the user asks for a simulation, until the platform sends the request
    /// ([`Editor::take_simulation_request`]).
    simulation_wanted: bool,
    next_seq: u64,
}

impl Editor {
    /// An editor of design `design`, not yet connected.
    pub fn new(design: &str) -> Editor {
        Editor {
            design: design.to_owned(),
            scene: None,
            invalid: None,
            revision: None,
            viewers: Vec::new(),
            me: None,
            connection: Connection::Connecting,
            notice: None,
            selection: None,
            camera: Camera::default(),
            framed: false,
            timeline: Timeline::default(),
            tool: Tool::Select,
            knot_types: library::names()
                .filter(|&n| n != library::ANCHOR)
                .map(str::to_owned)
                .collect(),
            drafts: BTreeMap::new(),
            refusals: BTreeMap::new(),
            pending: BTreeMap::new(),
            outbox: Vec::new(),
            scenes_received: 0,
            resync: None,
            learned: BTreeMap::new(),
            field_rects: BTreeMap::new(),
            simulation: Simulation::NotAsked,
            drag_latency: DragLatency::default(),
            simulation_wanted: false,
            last_applied: None,
            next_seq: 1,
        }
    }

    /// Takes in one message from the server.
    pub fn receive(&mut self, msg: ServerMsg) {
        match msg {
            ServerMsg::Welcome { viewer, revision } => {
                self.me = Some(viewer);
                self.connection = Connection::Open;
                self.notice = None;
                // The scene (or `UpToDate`) that follows sets the revision shown.
                let _ = revision;
            }
            ServerMsg::Scene(scene) => self.show(scene),
            ServerMsg::Patch(patch) => self.patch(&patch),
            ServerMsg::Invalid { revision, problems } => {
                self.revision = Some(revision);
                self.invalid = Some(problems);
                self.scene = None;
            }
            ServerMsg::UpToDate { revision } => self.revision = Some(revision),
            ServerMsg::Presence { viewers } => self.viewers = viewers,
            ServerMsg::Applied { seq, revision, .. } => {
                self.drag_latency.applied(seq, &revision);
                self.last_applied = Some(revision);
                if let Some(field) = self.pending.remove(&seq) {
                    self.refusals.remove(&field);
                    self.drafts.remove(&field);
                }
            }
            ServerMsg::Refused { seq, reason } => {
                self.drag_latency.refused(seq);
                if let Some(field) = self.pending.remove(&seq) {
                    self.refusals.insert(field, reason);
                } else {
                    self.notice = Some(reason);
                }
            }
            ServerMsg::Learned { seq, report } => {
                // A saved step is answered once more, with `Applied`, after the save.
                if !report.saved
                    && let Some(field) = self.pending.remove(&seq)
                {
                    self.refusals.remove(&field);
                }
                self.learned.insert(report.knot.clone(), report);
            }
            ServerMsg::Deleted => {
                self.notice = Some(format!("the design \"{}\" was deleted", self.design));
                self.scene = None;
            }
            ServerMsg::Error { message, .. } => self.notice = Some(message),
            ServerMsg::Closing { message, .. } => self.notice = Some(message),
        }
    }

    /// Shows the scene `patch` gives from the scene shown; asks for the whole scene again
    /// when it does not fit.
    fn patch(&mut self, patch: &ScenePatch) {
        let patched = match self.scene.as_deref() {
            Some(scene) => patch.apply(scene).map_err(|e| e.to_string()),
            None => Err(format!("a patch from revision {} but no scene", patch.base)),
        };
        match patched {
            Ok(scene) => self.show(scene),
            Err(reason) => self.resync = Some(reason),
        }
    }

    /// The revision to resume from on reconnecting: the scene's, unless a patch did not fit
    /// it (then none, and the server sends the whole scene).
    pub fn resume_from(&self) -> Option<String> {
        match self.resync {
            Some(_) => None,
            None => self.scene.as_ref().map(|s| s.revision.clone()),
        }
    }

    /// Shows a new scene, keeping the selection when it still exists.
    fn show(&mut self, scene: Scene) {
        self.revision = Some(scene.revision.clone());
        self.invalid = None;
        self.scenes_received += 1;
        if let Some(sel) = &self.selection {
            let exists = match sel {
                Selection::Bar(id) => scene.bars.iter().any(|b| &b.id == id),
                Selection::Knot(id) => scene.knots.iter().any(|k| &k.id == id),
                Selection::Link(id) => scene.links.iter().any(|l| &l.id == id),
                Selection::Vehicle(id) => scene.vehicles.iter().any(|v| &v.id == id),
            };
            if !exists {
                self.selection = None;
            }
        }
        if let Some(t) = self.timeline.t {
            let end = duration(&scene);
            self.timeline.t = Some(t.min(end));
        }
        self.scene = Some(Arc::new(scene));
    }

    /// Queues `edit` against the revision shown, remembering the field it came from. The
    /// same edit queued twice in one frame (egui may run a frame's UI twice) is sent once.
    /// Returns the edit's sequence number when it was queued now.
    pub fn send(&mut self, field: Field, edit: Edit) -> Option<u64> {
        let queued = self
            .outbox
            .iter()
            .any(|m| matches!(m, ClientMsg::Edit { edit: e, .. } if e == &edit));
        (!queued).then(|| {
            let base = self.revision.clone().unwrap_or_default();
            self.queue(field, |seq| ClientMsg::Edit { seq, base, edit })
        })
    }

    /// Queues a learning step to be worked out without saving it (sent once per frame, like
    /// [`Editor::send`]).
    pub fn preview(&mut self, field: Field, trial: LearnTrial) {
        let queued = self
            .outbox
            .iter()
            .any(|m| matches!(m, ClientMsg::Preview { trial: t, .. } if t == &trial));
        if !queued {
            self.queue(field, |seq| ClientMsg::Preview { seq, trial });
        }
    }

    /// Queues the message `make` gives for the next sequence number, remembering `field` to
    /// show the answer at; returns the sequence number.
    fn queue(&mut self, field: Field, make: impl FnOnce(u64) -> ClientMsg) -> u64 {
        let seq = self.next_seq;
        self.next_seq += 1;
        self.refusals.remove(&field);
        self.pending.insert(seq, field);
        self.outbox.push(make(seq));
        seq
    }

    /// Called when the connection drops: edits in flight will get no answer.
    pub fn disconnected(&mut self, reason: String, retry_in_s: f32) {
        for (_, field) in std::mem::take(&mut self.pending) {
            self.refusals
                .insert(field, "not sent: the connection dropped".to_owned());
        }
        self.connection = Connection::Closed { reason, retry_in_s };
    }

    /// Asks for the rope simulation of the revision shown (the platform fetches it, see
    /// [`Editor::take_simulation_request`]); nothing while one is running.
    pub fn request_simulation(&mut self) {
        if matches!(self.simulation, Simulation::Running { .. }) {
            return;
        }
        if let Some(revision) = self.revision.clone() {
            self.simulation = Simulation::Running { revision };
            self.simulation_wanted = true;
        }
    }

    /// Whether a simulation was asked for since the last call: the platform then fetches it
    /// and hands the answer to [`Editor::simulated`].
    pub fn take_simulation_request(&mut self) -> bool {
        std::mem::take(&mut self.simulation_wanted)
    }

    /// Takes in the server's simulation, or why there is none.
    pub fn simulated(&mut self, answer: Result<SimulatedView, String>) {
        self.simulation = match answer {
            Ok(view) => Simulation::Done(Arc::new(view)),
            Err(reason) => Simulation::Failed { reason },
        };
    }

    /// The simulation to draw: one of the revision shown (a simulation of an earlier revision
    /// is not drawn over the new design).
    pub fn shown_simulation(&self) -> Option<&SimulatedView> {
        match &self.simulation {
            Simulation::Done(view) if Some(&view.revision) == self.revision.as_ref() => Some(view),
            _ => None,
        }
    }

    /// Whether the scene shown is that of this viewer's last applied edit (or it made none):
    /// an edit sent now is made against what that edit did.
    pub fn shows_last_applied(&self) -> bool {
        self.last_applied
            .as_ref()
            .is_none_or(|r| self.revision.as_ref() == Some(r))
    }

    /// True while an edit from `field` awaits the server's answer.
    pub fn is_pending(&self, field: &Field) -> bool {
        self.pending.values().any(|f| f == field)
    }
}

/// The build's total time: the longest vehicle flight (s).
pub fn duration(scene: &Scene) -> f32 {
    scene
        .vehicles
        .iter()
        .map(|v| v.duration_s)
        .fold(0.0, f32::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refusals_land_next_to_their_field() {
        let mut ed = Editor::new("d");
        ed.receive(ServerMsg::Welcome {
            viewer: 3,
            revision: "r1".into(),
        });
        assert_eq!(ed.connection, Connection::Open);
        ed.receive(ServerMsg::UpToDate {
            revision: "r1".into(),
        });
        let field = Field::LinkLength("k0->k1".into());
        ed.send(
            field.clone(),
            Edit::SetLinkLength {
                rope: "r1".into(),
                to: "k1".into(),
                length_m: 1.0,
            },
        );
        let Some(ClientMsg::Edit { seq, base, .. }) = ed.outbox.first().cloned() else {
            panic!("no edit queued");
        };
        assert_eq!(base, "r1");
        assert!(ed.is_pending(&field));
        ed.receive(ServerMsg::Refused {
            seq,
            reason: "links[0].length_m: shorter than the chord".into(),
        });
        assert!(!ed.is_pending(&field));
        assert!(ed.refusals[&field].contains("chord"));
    }

    #[test]
    fn a_dropped_connection_fails_pending_edits() {
        let mut ed = Editor::new("d");
        ed.send(Field::History, Edit::Undo);
        ed.disconnected("closed".into(), 1.0);
        assert!(ed.pending.is_empty());
        assert!(ed.refusals.contains_key(&Field::History));
        assert!(matches!(ed.connection, Connection::Closed { .. }));
    }

    fn scene(revision: &str, names: &[&str]) -> Scene {
        Scene {
            revision: revision.into(),
            name: "d".into(),
            bars: names
                .iter()
                .map(|&id| flyknot::output::scene::SceneBar {
                    id: id.into(),
                    from: [0.0; 3],
                    to: [1.0, 0.0, 0.0],
                    radius_m: 0.02,
                })
                .collect(),
            knots: vec![],
            links: vec![],
            ropes: vec![],
            vehicles: vec![],
            feasible: true,
            violations: vec![],
        }
    }

    #[test]
    fn patches_update_the_scene_and_one_that_does_not_fit_resyncs() {
        let mut ed = Editor::new("d");
        let (r1, r2, r3) = (
            scene("r1", &["a"]),
            scene("r2", &["a", "b"]),
            scene("r3", &["c"]),
        );
        ed.receive(ServerMsg::Scene(r1.clone()));
        ed.selection = Some(Selection::Bar("a".into()));
        ed.receive(ServerMsg::Patch(ScenePatch::between(&r1, &r2)));
        assert_eq!(ed.scene.as_deref(), Some(&r2));
        assert_eq!(ed.revision.as_deref(), Some("r2"));
        assert_eq!(ed.scenes_received, 2);
        assert_eq!(ed.resume_from().as_deref(), Some("r2"));
        // A patch from another revision: the scene stays, and the editor asks for it whole.
        ed.receive(ServerMsg::Patch(ScenePatch::between(&r1, &r3)));
        assert_eq!(ed.scene.as_deref(), Some(&r2));
        assert!(ed.resync.as_deref().is_some_and(|r| r.contains("r1")));
        assert_eq!(ed.resume_from(), None);
        ed.receive(ServerMsg::Patch(ScenePatch::between(&r2, &r3)));
        assert_eq!(ed.scene.as_deref(), Some(&r3));
        assert_eq!(ed.selection, None, "bar a is gone");
    }
}
