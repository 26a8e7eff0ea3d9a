//! Helpers for Flyknot's end-to-end tests: a real server on an ephemeral loopback port over a
//! temporary designs folder, an HTTP client, and a live (WebSocket) client speaking the binary
//! protocol of [`flyknot::output::scene`].

use std::path::Path;
use std::time::Duration;

use anyhow::{Context as _, bail};
use flyknot::output::scene::Scene;
use flyknot::output::wire::{self, ClientMsg, ServerMsg};
use flyknot_server::serve::{Limits, Options, Server};
use futures_util::{SinkExt as _, StreamExt as _};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

/// Synthetic designs of any size (shared with the library's benchmarks).
#[path = "../../library/benches/synthetic.rs"]
pub mod synthetic;

/// The paper's experiment, as shipped in `designs/`.
pub const MUNTER: &str = include_str!("../../designs/munter-hitch-experiment.json");

/// How long a test waits for one message before failing.
pub const TIMEOUT: Duration = Duration::from_secs(30);

/// A temporary designs folder holding `designs` (`(id, text)` pairs).
pub fn folder(designs: &[(&str, &str)]) -> anyhow::Result<tempfile::TempDir> {
    let dir = tempfile::tempdir()?;
    for (id, text) in designs {
        std::fs::write(dir.path().join(format!("{id}.json")), text)?;
    }
    Ok(dir)
}

/// Options for a test server over `dir`: an ephemeral loopback port, a fast poll.
pub fn options(dir: &Path) -> Options {
    Options {
        dir: dir.to_owned(),
        addr: "127.0.0.1:0".parse().unwrap_or(Options::default().addr),
        poll_interval: Duration::from_millis(50),
        limits: Limits::default(),
        ..Options::default()
    }
}

/// The base URL of a server.
pub fn base(server: &Server) -> String {
    format!("http://{}", server.addr())
}

/// A design's JSON text from a synthetic grid of about `knots` knots.
pub fn grid_text(knots: usize) -> String {
    synthetic::grid(knots).to_json_pretty()
}

/// A live viewer connection. It applies scene patches to the scene it holds, so that callers
/// see every new scene as a whole [`ServerMsg::Scene`].
pub struct Live {
    ws: WebSocketStream<MaybeTlsStream<TcpStream>>,
    /// The latest scene received, as its message (kept whole so that [`Live::until`] shows it
    /// without a copy).
    scene: Option<ServerMsg>,
    /// The message last received when it is not a scene.
    other: Option<ServerMsg>,
    /// Size of the last binary frame received (bytes).
    pub last_frame_len: usize,
    /// Scenes received as patches ([`ServerMsg::Patch`]).
    pub patches_received: usize,
}

impl Live {
    /// Connects to `/api/designs/{id}/live` with an optional query (`since=…&name=…`).
    pub async fn connect(
        addr: std::net::SocketAddr,
        id: &str,
        query: &str,
    ) -> anyhow::Result<Live> {
        let url = format!("ws://{addr}/api/designs/{id}/live?{query}");
        let (ws, _) = tokio_tungstenite::connect_async(url).await?;
        Ok(Live {
            ws,
            scene: None,
            other: None,
            last_frame_len: 0,
            patches_received: 0,
        })
    }

    /// Sends a message as a binary frame.
    pub async fn send(&mut self, msg: &ClientMsg) -> anyhow::Result<()> {
        self.ws
            .send(Message::Binary(wire::encode(msg)?.into()))
            .await?;
        Ok(())
    }

    /// Sends a raw frame.
    pub async fn send_raw(&mut self, msg: Message) -> anyhow::Result<()> {
        self.ws.send(msg).await?;
        Ok(())
    }

    /// The next server message, a patch given as the whole scene it makes; `None` when the
    /// server closed the connection.
    pub async fn next(&mut self) -> anyhow::Result<Option<ServerMsg>> {
        Ok(if self.read().await? {
            self.latest().cloned()
        } else {
            None
        })
    }

    /// Reads messages until `pick` returns something.
    pub async fn until<T>(
        &mut self,
        mut pick: impl FnMut(&ServerMsg) -> Option<T>,
    ) -> anyhow::Result<T> {
        loop {
            if !self.read().await? {
                bail!("the server closed the connection");
            }
            if let Some(t) = self.latest().and_then(&mut pick) {
                return Ok(t);
            }
        }
    }

    /// Reads the next message (see [`Live::latest`]); false when the server closed the
    /// connection.
    async fn read(&mut self) -> anyhow::Result<bool> {
        loop {
            let msg = tokio::time::timeout(TIMEOUT, self.ws.next())
                .await
                .context("no message from the server in time")?;
            match msg {
                None | Some(Ok(Message::Close(_))) => return Ok(false),
                Some(Ok(Message::Binary(b))) => {
                    self.last_frame_len = b.len();
                    self.keep(wire::decode(&b)?)?;
                    return Ok(true);
                }
                Some(Ok(Message::Text(t))) => bail!("unexpected text frame {t}"),
                Some(Ok(_)) => continue,
                Some(Err(e)) => return Err(e.into()),
            }
        }
    }

    /// Keeps the message just received, applying a patch to the scene held.
    fn keep(&mut self, msg: ServerMsg) -> anyhow::Result<()> {
        self.other = None;
        match msg {
            ServerMsg::Patch(patch) => {
                let Some(ServerMsg::Scene(held)) = &mut self.scene else {
                    bail!("a patch from {} but no scene held", patch.base);
                };
                patch.apply_to(held)?;
                self.patches_received += 1;
            }
            msg @ ServerMsg::Scene(_) => self.scene = Some(msg),
            other => self.other = Some(other),
        }
        Ok(())
    }

    /// The message last read, a patch as the scene it makes.
    fn latest(&self) -> Option<&ServerMsg> {
        self.other.as_ref().or(self.scene.as_ref())
    }

    /// The scene of `revision`: the one held if it is of that revision (the server may send
    /// an edit's scene before its answer), else the next of that revision to arrive.
    pub async fn scene_of(&mut self, revision: &str) -> anyhow::Result<Scene> {
        if let Some(ServerMsg::Scene(s)) = &self.scene
            && s.revision == revision
        {
            return Ok(s.clone());
        }
        self.until(|m| match m {
            ServerMsg::Scene(s) if s.revision == revision => Some(s.clone()),
            _ => None,
        })
        .await
    }

    /// Reads the greeting (`Welcome` and the first scene) and returns the scene.
    pub async fn first_scene(&mut self) -> anyhow::Result<Scene> {
        self.until(|m| match m {
            ServerMsg::Scene(s) => Some(s.clone()),
            _ => None,
        })
        .await
    }
}
