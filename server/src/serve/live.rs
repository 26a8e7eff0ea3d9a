//! The live WebSocket of one viewer (`GET /api/designs/{id}/live?since=<revision>&name=<name>`):
//! the protocol and wire format are documented in [`flyknot::output::scene`].
//!
//! Each connection runs a reader and a writer. The reader decodes the viewer's messages,
//! enforces the size and rate limits (a viewer over them is told why with
//! [`ServerMsg::Closing`] and dropped) and forwards edits to the design's room. The writer
//! sends the latest scene and presence frames (coalesced: a slow viewer skips to the newest)
//! and this viewer's answers, and closes the socket when the server shuts down. It remembers
//! the revision it last sent the viewer, so that a new scene goes as a patch when it follows
//! that revision and whole otherwise (see [`Published::frame_for`]).

use std::sync::Arc;

use axum::body::Bytes;
use axum::extract::ws::{CloseFrame, Message, WebSocket, WebSocketUpgrade};
use axum::response::Response;
use futures_util::stream::{SplitSink, SplitStream};
use futures_util::{SinkExt as _, StreamExt as _};
use serde::Deserialize;
use tokio::sync::{mpsc, watch};
use tokio::time::Instant;

use super::Limits;
use super::room::{Cmd, Hub, Published};
use super::store::DesignId;
use flyknot::output::wire::{self, ClientMsg, ServerMsg};

/// Longest viewer name kept (characters).
const MAX_NAME: usize = 64;
/// Answers queued for one viewer before it is dropped as too slow.
const REPLY_QUEUE: usize = 64;

/// Query of the live endpoint.
#[derive(Debug, Default, Deserialize)]
pub struct LiveQuery {
    /// The revision the viewer already shows (on reconnect): when current, the whole scene is
    /// not sent again.
    pub since: Option<String>,
    /// The name shown to other viewers.
    pub name: Option<String>,
}

/// Accepts the upgrade and runs the connection.
pub fn upgrade(
    ws: WebSocketUpgrade,
    hub: Arc<Hub>,
    id: DesignId,
    query: LiveQuery,
    limits: Limits,
    shutdown: watch::Receiver<bool>,
) -> Response {
    // The socket layer refuses a frame over the limit from its header, before reading it.
    ws.max_message_size(limits.ws_message_bytes)
        .max_frame_size(limits.ws_message_bytes)
        .on_upgrade(move |socket| run(socket, hub, id, query, limits, shutdown))
}

/// Why a connection ends.
enum End {
    /// The viewer closed it or the socket failed.
    Gone,
    /// The server closes it, telling the viewer why.
    Closing(&'static str, String),
}

type Sink = SplitSink<WebSocket, Message>;

async fn send(sink: &mut Sink, frame: Bytes) -> Result<(), End> {
    sink.send(Message::Binary(frame))
        .await
        .map_err(|_| End::Gone)
}

fn encoded(msg: &ServerMsg) -> Bytes {
    Bytes::from(wire::encode(msg).unwrap_or_default())
}

async fn run(
    socket: WebSocket,
    hub: Arc<Hub>,
    id: DesignId,
    query: LiveQuery,
    limits: Limits,
    mut shutdown: watch::Receiver<bool>,
) {
    let viewer = hub.viewer_id();
    let name = query
        .name
        .map(|n| n.chars().take(MAX_NAME).collect())
        .unwrap_or_else(|| format!("viewer-{viewer}"));
    let (replies_tx, mut replies) = mpsc::channel(REPLY_QUEUE);
    let (mut sink, mut stream) = socket.split();
    let (room, mut joined) = match hub.join(&id, viewer, name, replies_tx).await {
        Ok(j) => j,
        Err(e) => {
            let _ = send(&mut sink, encoded(&closing("unavailable", e.to_string()))).await;
            let _ = sink.close().await;
            return;
        }
    };
    tracing::info!(id = %id, viewer, "viewer connected");
    let end: Result<(), End> = async {
        send(
            &mut sink,
            encoded(&ServerMsg::Welcome {
                viewer,
                revision: joined.revision.clone(),
            }),
        )
        .await?;
        let latest = joined.scene.borrow_and_update().clone();
        let mut sent = None;
        if query.since.as_deref() == Some(joined.revision.as_str()) {
            send(
                &mut sink,
                encoded(&ServerMsg::UpToDate {
                    revision: joined.revision.clone(),
                }),
            )
            .await?;
            sent = query.since;
        }
        // Unless the viewer is up to date (the room may have moved on since it joined).
        if sent.as_deref() != Some(latest.revision.as_str()) {
            send_scene(&mut sink, &latest, &mut sent).await?;
        }
        let (notes_tx, mut notes) = mpsc::channel(REPLY_QUEUE);
        tokio::select! {
            end = write(&mut sink, &mut joined.scene, sent, &mut joined.presence, &mut replies, &mut notes, &mut shutdown) => Err(end),
            end = read(&mut stream, &room, viewer, limits, &notes_tx) => Err(end),
        }
    }
    .await;
    let _ = room.send(Cmd::Leave { viewer });
    if let Err(End::Closing(code, message)) = end {
        tracing::info!(id = %id, viewer, code, %message, "viewer dropped");
        let _ = send(&mut sink, encoded(&closing(code, message.clone()))).await;
        let _ = sink
            .send(Message::Close(Some(CloseFrame {
                code: 1008,
                reason: code.into(),
            })))
            .await;
    }
    let _ = sink.close().await;
    tracing::info!(id = %id, viewer, "viewer disconnected");
}

fn closing(code: &str, message: String) -> ServerMsg {
    ServerMsg::Closing {
        code: code.to_owned(),
        message,
    }
}

/// Sends `latest` to a viewer last sent revision `sent` (as a patch when it is from that
/// revision) and remembers it as sent.
async fn send_scene(
    sink: &mut Sink,
    latest: &Published,
    sent: &mut Option<String>,
) -> Result<(), End> {
    send(sink, latest.frame_for(sent.as_deref())).await?;
    *sent = Some(latest.revision.clone());
    Ok(())
}

/// Sends every frame `replies` holds now, without waiting for more.
async fn send_ready(sink: &mut Sink, replies: &mut mpsc::Receiver<Bytes>) -> Result<(), End> {
    while let Ok(frame) = replies.try_recv() {
        send(sink, frame).await?;
    }
    Ok(())
}

/// Sends scenes, presence, answers and notes until the connection ends; `sent` is the
/// revision of the scene (or `Invalid` frame) last sent to this viewer. A new scene goes
/// before an answer ready at the same time (an edit's scene is published before its
/// `Applied`): a browser handles one message per frame when its frames are slow, and the
/// scene is what the designer waits to see.
async fn write(
    sink: &mut Sink,
    scene: &mut watch::Receiver<Published>,
    mut sent: Option<String>,
    presence: &mut watch::Receiver<Bytes>,
    replies: &mut mpsc::Receiver<Bytes>,
    notes: &mut mpsc::Receiver<Bytes>,
    shutdown: &mut watch::Receiver<bool>,
) -> End {
    presence.mark_changed();
    loop {
        let step = tokio::select! {
            biased;
            _ = shutdown.changed() => Err(End::Closing("shutting-down", "the server is shutting down".into())),
            r = scene.changed() => match r {
                Ok(()) => {
                    let latest = scene.borrow_and_update().clone();
                    match send_scene(sink, &latest, &mut sent).await {
                        // The answers ready meanwhile go next, so that scenes published
                        // back to back never hold them back.
                        Ok(()) => send_ready(sink, replies).await,
                        err => err,
                    }
                }
                Err(_) => Err(End::Gone),
            },
            r = replies.recv() => match r {
                Some(frame) => send(sink, frame).await,
                None => Err(End::Closing("slow-viewer", "this viewer fell too far behind".into())),
            },
            Some(frame) = notes.recv() => send(sink, frame).await,
            r = presence.changed() => match r {
                Ok(()) => {
                    let frame = presence.borrow_and_update().clone();
                    send(sink, frame).await
                }
                Err(_) => Err(End::Gone),
            },
        };
        if let Err(end) = step {
            return end;
        }
    }
}

/// A token bucket: `rate` messages per second on average, bursts up to `burst`.
struct Bucket {
    tokens: f64,
    rate: f64,
    burst: f64,
    last: Instant,
}

impl Bucket {
    fn new(rate: f64, burst: f64) -> Bucket {
        Bucket {
            tokens: burst,
            rate,
            burst,
            last: Instant::now(),
        }
    }

    fn take(&mut self) -> bool {
        let now = Instant::now();
        self.tokens = (self.tokens + (now - self.last).as_secs_f64() * self.rate).min(self.burst);
        self.last = now;
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

/// Reads the viewer's messages until the connection ends.
async fn read(
    stream: &mut SplitStream<WebSocket>,
    room: &mpsc::UnboundedSender<Cmd>,
    viewer: u64,
    limits: Limits,
    notes: &mpsc::Sender<Bytes>,
) -> End {
    let mut bucket = Bucket::new(limits.ws_messages_per_s, limits.ws_burst);
    while let Some(received) = stream.next().await {
        let msg = match received {
            Ok(msg) => msg,
            // The socket layer's refusal of a frame or message over the size limit reads
            // "Space limit exceeded: …" (tungstenite's capacity error); anything else is a
            // broken connection.
            Err(e) if e.to_string().contains("Space limit exceeded") => {
                return End::Closing(
                    "too-large",
                    format!(
                        "a message is over the limit of {} bytes ({e})",
                        limits.ws_message_bytes
                    ),
                );
            }
            Err(_) => return End::Gone,
        };
        let len = match &msg {
            Message::Binary(b) => b.len(),
            Message::Text(t) => t.len(),
            Message::Close(_) => return End::Gone,
            Message::Ping(_) | Message::Pong(_) => continue,
        };
        if !bucket.take() {
            return End::Closing(
                "rate-limited",
                format!(
                    "more than {} messages per second (bursts of {})",
                    limits.ws_messages_per_s, limits.ws_burst
                ),
            );
        }
        if len > limits.ws_message_bytes {
            return End::Closing(
                "too-large",
                format!(
                    "a message of {len} bytes is over the limit of {} bytes",
                    limits.ws_message_bytes
                ),
            );
        }
        let decoded = match msg {
            Message::Text(t) => serde_json::from_str::<ClientMsg>(&t).map_err(|e| e.to_string()),
            other => wire::decode::<ClientMsg>(&other.into_data()).map_err(|e| e.to_string()),
        };
        let cmd = match decoded {
            Ok(ClientMsg::Edit { seq, base, edit }) => Cmd::Edit {
                viewer,
                seq,
                base,
                edit,
            },
            Ok(ClientMsg::Name(name)) => Cmd::Name {
                viewer,
                name: name.chars().take(MAX_NAME).collect(),
            },
            Ok(ClientMsg::Preview { seq, trial }) => Cmd::Preview { viewer, seq, trial },
            Err(message) => {
                let note = encoded(&ServerMsg::Error {
                    code: "bad-message".into(),
                    message,
                });
                if notes.try_send(note).is_err() {
                    return End::Closing("slow-viewer", "this viewer fell too far behind".into());
                }
                continue;
            }
        };
        if room.send(cmd).is_err() {
            return End::Gone;
        }
    }
    End::Gone
}
