//! One live session per design: the task that owns the design's current state, applies
//! viewers' edits one at a time (validate → apply → save → replan → broadcast), rebases stale
//! edits that commute, keeps undo/redo, and follows saves made outside the session.
//!
//! Broadcasting is by `tokio::sync::watch`: the room replaces one [`Published`] value per
//! revision, the encoded whole scene and the encoded patch from the previous revision's scene,
//! and each viewer's writer sends the latest one when it is ready: the patch when it last sent
//! that viewer the previous revision, else the whole scene. So a slow viewer coalesces updates
//! (latest scene wins) and never holds back the room or the other viewers. Per-viewer answers
//! go through a small bounded queue; a viewer that lets it fill up is dropped.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use axum::body::Bytes;
use flyknot::design::Problem;
use flyknot::design::edit::{Edit, LearnReport, LearnTrial, Touch};
use flyknot::output::patch::ScenePatch;
use flyknot::output::scene::Scene;
use flyknot::output::wire::{self, ServerMsg, Viewer};
use tokio::sync::{broadcast, mpsc, oneshot, watch};

use super::compute::{Compute, Outcome, run_blocking};
use super::store::{Change, DesignId, IfMatch, Store, StoreError, revision_of};

/// Applied edits remembered for rebasing.
const LOG_SIZE: usize = 256;
/// A knot or bar moved again by the same viewer within this is the same drag (one undo step).
const DRAG_PAUSE: std::time::Duration = std::time::Duration::from_secs(2);
/// What a drag moves: a knot (along its bar) or a bar (by its ends). Knots and bars have
/// ids of their own, which may be the same.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Dragged {
    Knot(String),
    Bar(String),
}
/// Undo steps kept.
const UNDO_SIZE: usize = 100;

/// A command to a room.
#[derive(Debug)]
pub enum Cmd {
    /// A viewer joins; the room answers with its channels.
    Join {
        /// Viewer id.
        viewer: u64,
        /// Shown name.
        name: String,
        /// Where the room sends this viewer's answers.
        replies: mpsc::Sender<Bytes>,
        /// The room's answer.
        answer: oneshot::Sender<Joined>,
    },
    /// A viewer leaves.
    Leave {
        /// Viewer id.
        viewer: u64,
    },
    /// A viewer renames itself.
    Name {
        /// Viewer id.
        viewer: u64,
        /// New name.
        name: String,
    },
    /// A viewer's edit.
    Edit {
        /// Viewer id.
        viewer: u64,
        /// The viewer's sequence number.
        seq: u64,
        /// The revision the edit was made against.
        base: String,
        /// The change.
        edit: Edit,
    },
    /// A viewer asks for a learning step without saving it.
    Preview {
        /// Viewer id.
        viewer: u64,
        /// The viewer's sequence number.
        seq: u64,
        /// The measured trial.
        trial: LearnTrial,
    },
}

/// What a viewer gets on joining.
#[derive(Debug)]
pub struct Joined {
    /// The design's revision now.
    pub revision: String,
    /// The latest scene (or `Invalid`/`Deleted`) frames.
    pub scene: watch::Receiver<Published>,
    /// The latest presence frame.
    pub presence: watch::Receiver<Bytes>,
}

/// What the room publishes for one revision of the design.
#[derive(Debug, Clone, Default)]
pub struct Published {
    /// The revision (empty when the file is gone).
    pub revision: String,
    /// Its whole frame: [`ServerMsg::Scene`], [`ServerMsg::Invalid`] or [`ServerMsg::Deleted`].
    pub whole: Frame,
    /// When `whole` is a scene and the room had the scene of the revision before: that
    /// revision and the [`ServerMsg::Patch`] frame from its scene.
    pub patch: Option<(String, Bytes)>,
}

/// A frame encoded once, when first asked for: a whole scene is not encoded while every
/// viewer takes the patch.
#[derive(Debug, Clone, Default)]
pub struct Frame(Arc<LazyFrame>);

#[derive(Debug, Default)]
struct LazyFrame {
    msg: Option<Arc<ServerMsg>>,
    bytes: std::sync::OnceLock<Bytes>,
}

impl Frame {
    /// A frame already encoded.
    pub fn encoded(bytes: Bytes) -> Frame {
        Frame(Arc::new(LazyFrame {
            msg: None,
            bytes: bytes.into(),
        }))
    }

    /// The frame of `msg`, encoded when first asked for.
    pub fn of(msg: Arc<ServerMsg>) -> Frame {
        Frame(Arc::new(LazyFrame {
            msg: Some(msg),
            bytes: std::sync::OnceLock::new(),
        }))
    }

    /// The encoded frame. Cost: the encoding, the first time.
    pub fn bytes(&self) -> Bytes {
        self.0
            .bytes
            .get_or_init(|| self.0.msg.as_deref().map(frame).unwrap_or_default())
            .clone()
    }
}

impl Published {
    /// The frame for a viewer last sent the frame of revision `sent`: the patch when it is from
    /// that revision, else the whole frame. A patch is always from the revision of a scene
    /// (never of an `Invalid` or `Deleted` frame), which the viewer then holds.
    pub fn frame_for(&self, sent: Option<&str>) -> Bytes {
        match &self.patch {
            Some((base, patch)) if sent == Some(base.as_str()) => patch.clone(),
            _ => self.whole.bytes(),
        }
    }
}

/// Why a viewer could not join.
#[derive(Debug, thiserror::Error)]
pub enum JoinError {
    /// The design could not be loaded.
    #[error("design \"{0}\" cannot be opened")]
    Unavailable(DesignId),
}

/// Every live room, by design.
#[derive(Debug)]
pub struct Hub {
    rooms: Mutex<HashMap<DesignId, mpsc::UnboundedSender<Cmd>>>,
    store: Arc<Store>,
    compute: Arc<Compute>,
    next_viewer: AtomicU64,
}

impl Hub {
    /// A hub over a store.
    pub fn new(store: Arc<Store>, compute: Arc<Compute>) -> Hub {
        Hub {
            rooms: Mutex::default(),
            store,
            compute,
            next_viewer: AtomicU64::new(1),
        }
    }

    /// A fresh viewer id.
    pub fn viewer_id(&self) -> u64 {
        self.next_viewer.fetch_add(1, Ordering::Relaxed)
    }

    /// Joins the room of design `id` (starting it if needed); returns the room's command
    /// channel and the viewer's channels.
    pub async fn join(
        self: &Arc<Self>,
        id: &DesignId,
        viewer: u64,
        name: String,
        replies: mpsc::Sender<Bytes>,
    ) -> Result<(mpsc::UnboundedSender<Cmd>, Joined), JoinError> {
        let (answer, joined) = oneshot::channel();
        let cmd = Cmd::Join {
            viewer,
            name,
            replies,
            answer,
        };
        let room = {
            let mut rooms = self.rooms.lock().unwrap_or_else(PoisonError::into_inner);
            let running = match rooms.get(id) {
                Some(tx) => tx
                    .send(cmd)
                    .map(|()| tx.clone())
                    .map_err(|mpsc::error::SendError(c)| c),
                None => Err(cmd),
            };
            running.unwrap_or_else(|cmd| {
                let (tx, rx) = mpsc::unbounded_channel();
                // A fresh channel whose receiver is alive cannot be closed.
                let _ = tx.send(cmd);
                rooms.insert(id.clone(), tx.clone());
                tokio::spawn(Room::run(self.clone(), id.clone(), rx));
                tx
            })
        };
        self.joined(room, joined, id).await
    }

    async fn joined(
        &self,
        room: mpsc::UnboundedSender<Cmd>,
        joined: oneshot::Receiver<Joined>,
        id: &DesignId,
    ) -> Result<(mpsc::UnboundedSender<Cmd>, Joined), JoinError> {
        joined
            .await
            .map(|j| (room, j))
            .map_err(|_| JoinError::Unavailable(id.clone()))
    }

    /// Removes the room of `id` if it has no pending command; returns whether it did.
    fn retire(&self, id: &DesignId, cmds: &mpsc::UnboundedReceiver<Cmd>) -> bool {
        let mut rooms = self.rooms.lock().unwrap_or_else(PoisonError::into_inner);
        if cmds.is_empty() {
            rooms.remove(id);
            true
        } else {
            false
        }
    }
}

/// A viewer in a room.
#[derive(Debug)]
struct Member {
    name: String,
    replies: mpsc::Sender<Bytes>,
}

/// An applied change, for rebasing: the revision it replaced and what it touched.
#[derive(Debug)]
struct Logged {
    base: String,
    touches: Vec<Touch>,
}

/// The design as the room holds it.
#[derive(Debug, Default)]
struct Current {
    /// Revision on disk (empty when the file is gone).
    revision: String,
    /// The file's text.
    text: String,
    /// The validated design, if the file is valid.
    design: Option<flyknot::Design>,
}

struct Room {
    hub: Arc<Hub>,
    id: DesignId,
    current: Current,
    members: BTreeMap<u64, Member>,
    log: VecDeque<Logged>,
    undo: Vec<String>,
    redo: Vec<String>,
    /// The last edit if it moved a knot or a bar: who moved which, and when (a drag in
    /// progress).
    drag: Option<((u64, Dragged), std::time::Instant)>,
    scene: watch::Sender<Published>,
    /// The scene last published, to make the next one's patch from (none after an `Invalid`
    /// or `Deleted` frame).
    last_scene: Option<Arc<ServerMsg>>,
    /// The plan `last_scene` was drawn from: its unchanged vehicle paths are reused.
    last_plan: Option<Outcome>,
    presence: watch::Sender<Bytes>,
}

/// Encodes a server message; the message types always encode.
fn frame(msg: &ServerMsg) -> Bytes {
    Bytes::from(wire::encode(msg).unwrap_or_default())
}

impl Room {
    async fn run(hub: Arc<Hub>, id: DesignId, mut cmds: mpsc::UnboundedReceiver<Cmd>) {
        let mut changes = hub.store.subscribe();
        let mut room = Room {
            hub: hub.clone(),
            id: id.clone(),
            current: Current::default(),
            members: BTreeMap::new(),
            log: VecDeque::new(),
            undo: Vec::new(),
            drag: None,
            redo: Vec::new(),
            scene: watch::channel(Published::default()).0,
            last_scene: None,
            last_plan: None,
            presence: watch::channel(Bytes::new()).0,
        };
        match hub.store.get(&id).await {
            Ok(stored) => room.show(stored.revision, stored.text).await,
            Err(e) => {
                tracing::warn!(id = %id, error = %e, "live session cannot open the design");
                // Pending joins see their answer dropped.
                hub.retire(&id, &cmds);
                return;
            }
        }
        tracing::info!(id = %id, "live session opened");
        loop {
            tokio::select! {
                cmd = cmds.recv() => match cmd {
                    Some(cmd) => {
                        // Everything queued meanwhile, with the learning previews coalesced.
                        let mut batch = vec![cmd];
                        while let Ok(more) = cmds.try_recv() {
                            batch.push(more);
                        }
                        let (batch, superseded) = coalesce(batch);
                        for (viewer, seq, by) in superseded {
                            let reason = format!("superseded by preview {by}");
                            room.reply(viewer, &ServerMsg::Refused { seq, reason });
                        }
                        for cmd in batch {
                            room.handle(cmd).await;
                        }
                    }
                    None => break,
                },
                change = changes.recv() => room.on_change(change).await,
            }
            if room.members.is_empty() && hub.retire(&id, &cmds) {
                break;
            }
        }
        tracing::info!(id = %id, "live session closed");
    }

    async fn handle(&mut self, cmd: Cmd) {
        match cmd {
            Cmd::Join {
                viewer,
                name,
                replies,
                answer,
            } => {
                self.members.insert(viewer, Member { name, replies });
                self.update_presence();
                let _ = answer.send(Joined {
                    revision: self.current.revision.clone(),
                    scene: self.scene.subscribe(),
                    presence: self.presence.subscribe(),
                });
            }
            Cmd::Leave { viewer } => {
                if self.members.remove(&viewer).is_some() {
                    self.update_presence();
                }
            }
            Cmd::Name { viewer, name } => {
                if let Some(m) = self.members.get_mut(&viewer) {
                    m.name = name;
                    self.update_presence();
                }
            }
            Cmd::Edit {
                viewer,
                seq,
                base,
                edit,
            } => {
                let reply = match self.apply(viewer, &base, &edit).await {
                    Ok((revision, rebased, learned)) => {
                        if let Some(report) = learned {
                            self.reply(viewer, &ServerMsg::Learned { seq, report });
                        }
                        ServerMsg::Applied {
                            seq,
                            revision,
                            rebased,
                        }
                    }
                    Err(reason) => {
                        tracing::info!(id = %self.id, viewer, seq, %reason, "edit refused");
                        ServerMsg::Refused { seq, reason }
                    }
                };
                self.reply(viewer, &reply);
            }
            Cmd::Preview { viewer, seq, trial } => {
                // A viewer gone meanwhile does not have its work done.
                if !self.members.contains_key(&viewer) {
                    return;
                }
                let reply = match self.preview(trial).await {
                    Ok(report) => ServerMsg::Learned { seq, report },
                    Err(reason) => ServerMsg::Refused { seq, reason },
                };
                self.reply(viewer, &reply);
            }
        }
    }

    /// A learning step on the current design, not saved.
    async fn preview(&self, trial: LearnTrial) -> Result<LearnReport, String> {
        let design = self
            .current
            .design
            .clone()
            .ok_or("the design file does not validate: fix it first")?;
        run_blocking(move || trial.outcome(&design))
            .await
            .map_err(|e| e.to_string())?
            .map(|o| LearnReport::of(&o, false))
            .map_err(|e| e.to_string())
    }

    /// Sends an answer to one viewer, dropping the viewer if its queue is full.
    fn reply(&mut self, viewer: u64, msg: &ServerMsg) {
        let Some(m) = self.members.get(&viewer) else {
            return;
        };
        if m.replies.try_send(frame(msg)).is_err() {
            tracing::warn!(id = %self.id, viewer, "viewer dropped: its queue is full");
            self.members.remove(&viewer);
            self.update_presence();
        }
    }

    fn update_presence(&self) {
        let viewers = self
            .members
            .iter()
            .map(|(&id, m)| Viewer {
                id,
                name: m.name.clone(),
            })
            .collect();
        self.presence
            .send_replace(frame(&ServerMsg::Presence { viewers }));
    }

    /// Applies one edit; returns the new revision, whether the edit was rebased and the
    /// report of a learning step, or why it was refused (then nothing changed).
    async fn apply(
        &mut self,
        viewer: u64,
        base: &str,
        edit: &Edit,
    ) -> Result<(String, bool, Option<LearnReport>), String> {
        let rebased = base != self.current.revision;
        if rebased {
            self.check_commutes(base, edit)?;
        }
        let mut learned = None;
        let next = match edit {
            Edit::Undo => Next::Text(self.undo.last().cloned().ok_or("nothing to undo")?),
            Edit::Redo => Next::Text(self.redo.last().cloned().ok_or("nothing to redo")?),
            _ => {
                let mut design = self
                    .current
                    .design
                    .clone()
                    .ok_or("the design file does not validate: fix it first")?;
                // A learning step runs the knot model some fifty times: off the room's task.
                let change = edit.clone();
                let (design, outcome) = run_blocking(move || {
                    let outcome = change.apply_learning(&mut design);
                    (design, outcome)
                })
                .await
                .map_err(|e| e.to_string())?;
                learned = outcome
                    .map_err(|e| e.to_string())?
                    .map(|o| LearnReport::of(&o, true));
                Next::Design(design)
            }
        };
        // Saving (disk) and planning (CPU) run at once on the blocking pool; an edited design
        // is planned while its text is written out and saved.
        let started = std::time::Instant::now();
        let if_match = IfMatch::revision(&self.current.revision);
        let (compute, store, id) = (&self.hub.compute, &self.hub.store, &self.id);
        let ((text, saved), planned) = match next {
            Next::Text(text) => {
                let revision = revision_of(text.as_bytes());
                tokio::join!(
                    async {
                        (
                            text.clone(),
                            store.save(id, text.clone(), Some(if_match)).await,
                        )
                    },
                    compute.plan(id, &revision, text.clone())
                )
            }
            Next::Design(design) => {
                let copy = design.clone();
                let save = async {
                    let text = run_blocking(move || copy.to_json_pretty() + "\n")
                        .await
                        .map_err(|e| e.to_string())?;
                    let saved = store.save(id, text.clone(), Some(if_match)).await;
                    Ok::<_, String>((text, saved))
                };
                let (saved, planned) = tokio::join!(save, compute.plan_design(id, design));
                let (text, saved) = saved?;
                if let (Ok(saved), Ok(outcome)) = (&saved, &planned) {
                    compute.remember(&saved.revision, outcome);
                }
                ((text, saved), planned)
            }
        };
        let saved = saved.map_err(|e| match e {
            StoreError::Stale { .. } => {
                "the design changed on disk at the same time: retry on the new scene".to_owned()
            }
            other => other.to_string(),
        })?;
        let old_text = self.current.text.clone();
        // The moves of one drag (one viewer moving one knot or one bar, each within
        // DRAG_PAUSE of the last) are one undo step: undo puts it back where it was.
        let dragging = match edit {
            Edit::MoveKnot { id, .. } => Some((viewer, Dragged::Knot(id.clone()))),
            Edit::MoveBar { id, .. } => Some((viewer, Dragged::Bar(id.clone()))),
            _ => None,
        };
        match edit {
            Edit::Undo => {
                self.undo.pop();
                self.redo.push(old_text);
            }
            Edit::Redo => {
                self.redo.pop();
                push_bounded(&mut self.undo, old_text);
            }
            _ => {
                let continues = self.drag.as_ref().is_some_and(|(who, when)| {
                    Some(who) == dragging.as_ref() && when.elapsed() < DRAG_PAUSE
                });
                if !continues {
                    push_bounded(&mut self.undo, old_text);
                }
                self.redo.clear();
            }
        }
        self.drag = dragging.map(|who| (who, std::time::Instant::now()));
        self.record(edit.touches());
        match planned {
            Ok(outcome) => self.present(saved.revision.clone(), text, outcome).await,
            Err(e) => tracing::error!(id = %self.id, error = %e, "planning failed"),
        }
        tracing::info!(
            id = %self.id,
            revision = %saved.revision,
            rebased,
            ms = started.elapsed().as_secs_f64() * 1e3,
            "edit applied"
        );
        Ok((saved.revision, rebased, learned))
    }

    /// Refuses an edit made against `base` unless it commutes with every change since.
    fn check_commutes(&self, base: &str, edit: &Edit) -> Result<(), String> {
        let since = self
            .log
            .iter()
            .rposition(|l| l.base == base)
            .ok_or_else(|| {
                format!("revision {base} is not one of the recent revisions of this design: reload")
            })?;
        let touches = edit.touches();
        for later in self.log.iter().skip(since) {
            if let Some(t) = later
                .touches
                .iter()
                .find(|t| touches.iter().any(|u| u.overlaps(t)))
            {
                return Err(format!(
                    "the design changed since revision {base} ({}): the edit conflicts; redo it on revision {}",
                    describe(t),
                    self.current.revision
                ));
            }
        }
        Ok(())
    }

    fn record(&mut self, touches: Vec<Touch>) {
        if self.log.len() >= LOG_SIZE {
            self.log.pop_front();
        }
        self.log.push_back(Logged {
            base: self.current.revision.clone(),
            touches,
        });
    }

    /// A change of the design file: the room's own saves (seen again), saves from outside
    /// the session (HTTP, a hand edit), or a lagging change feed. The file on disk decides.
    async fn on_change(&mut self, change: Result<Change, broadcast::error::RecvError>) {
        match change {
            Ok(c) if c.id != self.id => return,
            Ok(c) if c.revision.as_deref() == Some(self.current.revision.as_str()) => return,
            Ok(_) | Err(broadcast::error::RecvError::Lagged(_)) => {}
            Err(broadcast::error::RecvError::Closed) => return,
        }
        match self.hub.store.get(&self.id).await {
            Ok(stored) if stored.revision == self.current.revision => {}
            Ok(stored) => {
                self.replaced_outside();
                self.show(stored.revision, stored.text).await;
            }
            Err(StoreError::NotFound(_)) => {
                if !self.current.revision.is_empty() {
                    self.replaced_outside();
                    self.current = Current::default();
                    self.last_scene = None;
                    self.last_plan = None;
                    self.scene.send_replace(Published {
                        whole: Frame::encoded(frame(&ServerMsg::Deleted)),
                        ..Published::default()
                    });
                }
            }
            Err(e) => tracing::warn!(id = %self.id, error = %e, "cannot reload the design"),
        }
    }

    /// The design was replaced outside the session: nothing before it can be undone or
    /// rebased over it.
    fn replaced_outside(&mut self) {
        self.undo.clear();
        self.drag = None;
        self.redo.clear();
        self.record(vec![Touch::All]);
    }

    /// Plans `text` at `revision`, makes it current and broadcasts its scene.
    async fn show(&mut self, revision: String, text: String) {
        match self
            .hub
            .compute
            .plan(&self.id, &revision, text.clone())
            .await
        {
            Ok(outcome) => self.present(revision, text, outcome).await,
            Err(e) => tracing::error!(id = %self.id, error = %e, "planning failed"),
        }
    }

    /// Makes `text` at `revision` current and broadcasts the scene of its plan, whole and as
    /// a patch from the scene published before.
    async fn present(&mut self, revision: String, text: String, outcome: Outcome) {
        let rev = revision.clone();
        let previous = self.last_scene.clone();
        let previous_plan = self.last_plan.clone();
        let drawn = outcome.clone();
        let built = run_blocking(move || match &*outcome {
            Ok(p) => {
                let before = previous_plan.as_deref().and_then(|o| o.as_ref().ok());
                let old = previous.as_deref().and_then(scene_of);
                let reuse = before.map(|b| &b.plan).zip(old);
                let scene = Scene::build_after(reuse, &rev, &p.design, &p.plan);
                let patch = old.map(|old| {
                    let patch = ScenePatch::between(old, &scene);
                    (old.revision.clone(), frame(&ServerMsg::Patch(patch)))
                });
                let msg = Arc::new(ServerMsg::Scene(scene));
                let published = Published {
                    revision: rev,
                    whole: Frame::of(msg.clone()),
                    patch,
                };
                (Some(p.design.clone()), Some(msg), published)
            }
            Err(errors) => {
                let whole = frame(&ServerMsg::Invalid {
                    revision: rev.clone(),
                    problems: Problem::list(errors),
                });
                let published = Published {
                    revision: rev,
                    whole: Frame::encoded(whole),
                    patch: None,
                };
                (None, None, published)
            }
        })
        .await;
        match built {
            Ok((design, scene, published)) => {
                self.current = Current {
                    revision,
                    text,
                    design,
                };
                self.last_plan = scene.is_some().then_some(drawn);
                self.last_scene = scene;
                self.scene.send_replace(published);
            }
            Err(e) => tracing::error!(id = %self.id, error = %e, "building the scene failed"),
        }
    }
}

/// The scene of a scene message.
fn scene_of(msg: &ServerMsg) -> Option<&Scene> {
    match msg {
        ServerMsg::Scene(scene) => Some(scene),
        _ => None,
    }
}

/// The design an edit leads to: a saved text (undo, redo) or an edited design.
enum Next {
    Text(String),
    Design(flyknot::Design),
}

fn push_bounded(stack: &mut Vec<String>, text: String) {
    if stack.len() >= UNDO_SIZE {
        stack.remove(0);
    }
    stack.push(text);
}

fn describe(t: &Touch) -> String {
    match t {
        Touch::Bar(id) => format!("bar {id} was changed"),
        Touch::Knot(id) => format!("knot {id} was changed"),
        Touch::Rope(id) => format!("rope {id} was changed"),
        Touch::Vehicle(id) => format!("vehicle {id} was changed"),
        Touch::All => "the whole design was replaced or undone".to_owned(),
    }
}

/// Coalesces a batch of queued commands: of a viewer's learning previews only the last is
/// worked out, and none of a viewer that leaves within the batch. Returns the commands to
/// handle, in order, and the previews superseded (viewer, seq, and the seq that supersedes it),
/// to be answered as refused. Edits are all kept: each is a change the viewer made.
fn coalesce(batch: Vec<Cmd>) -> (Vec<Cmd>, Vec<(u64, u64, u64)>) {
    let leaving: Vec<u64> = batch
        .iter()
        .filter_map(|c| match c {
            Cmd::Leave { viewer } => Some(*viewer),
            _ => None,
        })
        .collect();
    let mut last: BTreeMap<u64, u64> = BTreeMap::new();
    for c in &batch {
        if let Cmd::Preview { viewer, seq, .. } = c {
            last.insert(*viewer, *seq);
        }
    }
    let mut superseded = Vec::new();
    let kept = batch
        .into_iter()
        .filter(|c| match c {
            Cmd::Preview { viewer, seq, .. } => {
                if leaving.contains(viewer) {
                    return false;
                }
                let latest = last.get(viewer).copied().unwrap_or(*seq);
                if latest != *seq {
                    superseded.push((*viewer, *seq, latest));
                }
                latest == *seq
            }
            _ => true,
        })
        .collect();
    (kept, superseded)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_viewer_gets_the_patch_only_from_the_revision_it_was_sent() {
        let published = Published {
            revision: "r3".into(),
            whole: Frame::encoded(Bytes::from_static(b"whole")),
            patch: Some(("r2".into(), Bytes::from_static(b"patch"))),
        };
        assert_eq!(published.frame_for(Some("r2")), "patch");
        // New, skipped r2 (slow), or resumed from elsewhere: the whole scene.
        for sent in [None, Some("r1"), Some("r3")] {
            assert_eq!(published.frame_for(sent), "whole", "{sent:?}");
        }
        let first = Published {
            patch: None,
            ..published
        };
        assert_eq!(first.frame_for(Some("r2")), "whole");
    }
}
