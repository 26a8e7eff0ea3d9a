//! `flyknot serve`: the editor server. It keeps the designs of one folder (module `store`),
//! plans them on request (`compute`), answers the HTTP API of `docs/server-protocol.md` (`api`,
//! with `http` and `state`) and streams each design's scene to every viewer that has it open
//! (`room`, `live`).
//!
//! It binds 127.0.0.1 unless told otherwise and refuses a non-loopback address without a
//! token. It closes connections that do not send a request's headers in time (which also ends
//! idle ones), holds at most a set number open, and on shutdown waits for the requests in
//! flight only up to a grace period (`conn`). It answers only requests naming it by an IP literal, `localhost` or a name it was
//! given, and from no other site's pages (`guard`). On Ctrl-C or SIGTERM it stops accepting, closes the live sockets, and waits for the saves in
//! flight before exiting.

mod api;
mod compute;
mod conn;
mod error;
mod guard;
mod http;
mod learn;
mod live;
mod room;
mod simulate;
mod state;
mod store;
mod token;
mod zipstream;

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context as _;
use tokio::sync::watch;
use tokio::task::JoinHandle;

use self::compute::Compute;
use self::room::Hub;
use self::state::AppState;
use self::store::Store;

/// Size and rate limits of the API.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Largest request body (bytes); larger bodies get 413.
    pub body_bytes: usize,
    /// Largest live message from a viewer (bytes).
    pub ws_message_bytes: usize,
    /// Live messages per second a viewer may send on average.
    pub ws_messages_per_s: f64,
    /// Live messages a viewer may send in one burst.
    pub ws_burst: f64,
    /// Connections open at once; more are closed as soon as they are accepted.
    pub connections: usize,
    /// Time a client has to send a request's headers, from its connection or from the end of
    /// the previous response (so also how long an idle connection stays open).
    pub header_timeout: Duration,
    /// Time a client has to send a request's body; 408 after it.
    pub body_timeout: Duration,
    /// How long a shutdown waits for the requests in flight before closing their connections.
    pub shutdown_grace: Duration,
}

impl Default for Limits {
    fn default() -> Limits {
        Limits {
            body_bytes: 4 << 20,
            ws_message_bytes: 64 << 10,
            ws_messages_per_s: 100.0,
            ws_burst: 200.0,
            connections: 4096,
            header_timeout: Duration::from_secs(10),
            body_timeout: Duration::from_secs(30),
            shutdown_grace: Duration::from_secs(5),
        }
    }
}

/// How to run the server.
#[derive(Debug, Clone)]
pub struct Options {
    /// The designs folder.
    pub dir: PathBuf,
    /// Address to bind (port 0 picks a free one).
    pub addr: SocketAddr,
    /// The token `/api` requests must carry; required when `addr` is not loopback.
    pub token: Option<String>,
    /// Open the editor in a browser once listening.
    pub open: bool,
    /// The built browser editor, served at `/` when it has an `index.html`.
    pub web_dir: PathBuf,
    /// How often the folder is checked for files edited by hand.
    pub poll_interval: Duration,
    /// Size and rate limits.
    pub limits: Limits,
    /// Host names and origins answered besides IP literals, `localhost` and the server's own
    /// origin (see `--allow-host`, `--allow-origin`).
    pub allowed: Allowed,
}

pub use self::guard::{Allowed, parse_host, parse_origin};

impl Default for Options {
    fn default() -> Options {
        Options {
            dir: PathBuf::from("designs"),
            addr: SocketAddr::from(([127, 0, 0, 1], 8080)),
            token: None,
            open: false,
            web_dir: PathBuf::from("web/dist"),
            poll_interval: Duration::from_millis(500),
            limits: Limits::default(),
            allowed: Allowed::default(),
        }
    }
}

/// A running server.
#[derive(Debug)]
pub struct Server {
    addr: SocketAddr,
    shutdown: watch::Sender<bool>,
    task: JoinHandle<std::io::Result<()>>,
    poller: JoinHandle<()>,
    store: Arc<Store>,
    compute: Arc<Compute>,
}

impl Server {
    /// Opens the folder, binds and starts serving.
    pub async fn start(options: Options) -> anyhow::Result<Server> {
        let token = options.token.filter(|t| !t.is_empty());
        if !options.addr.ip().is_loopback() && token.is_none() {
            anyhow::bail!(
                "{} is not a loopback address: serving it needs a token (--token or FLYKNOT_TOKEN)",
                options.addr
            );
        }
        let (store, census) = Store::open(
            &options.dir,
            u64::try_from(options.limits.body_bytes).unwrap_or(u64::MAX),
            |text| {
                flyknot::Design::from_json(text)
                    .map(drop)
                    .map_err(|e| e.to_string().replace('\n', "; "))
            },
        )?;
        let store = Arc::new(store);
        if census.problems.is_empty() {
            tracing::info!(dir = %options.dir.display(), designs = census.designs, "designs folder");
        } else {
            tracing::warn!(
                dir = %options.dir.display(),
                designs = census.designs,
                problems = %census.problems.join("; "),
                "designs folder"
            );
        }
        let compute = Arc::new(Compute::default());
        let hub = Arc::new(Hub::new(store.clone(), compute.clone()));
        let computes = compute.clone();
        let (shutdown, stopped) = watch::channel(false);
        let state = AppState {
            store: store.clone(),
            compute,
            simulations: Arc::default(),
            hub,
            token: token.map(Arc::from),
            limits: options.limits,
            allowed: Arc::new(options.allowed),
            shutdown: stopped.clone(),
        };
        let app = api::router(state, &options.web_dir);
        let listener = tokio::net::TcpListener::bind(options.addr)
            .await
            .with_context(|| format!("cannot listen on {}", options.addr))?;
        let addr = listener.local_addr()?;
        let conn_limits = conn::ConnLimits {
            connections: options.limits.connections.max(1),
            header_timeout: options.limits.header_timeout,
            shutdown_grace: options.limits.shutdown_grace,
        };
        let task = tokio::spawn(conn::serve(listener, app, conn_limits, stopped.clone()));
        let poller = tokio::spawn(poll(store.clone(), options.poll_interval, stopped));
        tracing::info!(%addr, dir = %options.dir.display(), "listening");
        Ok(Server {
            addr,
            shutdown,
            task,
            poller,
            store,
            compute: computes,
        })
    }

    /// How many plans it has computed (cache hits and requests sharing a plan in progress not
    /// counted): for monitoring.
    pub fn plans_computed(&self) -> usize {
        self.compute.computed()
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Stops: no new connections, live sockets closed, saves in flight finished.
    pub async fn stop(self) -> anyhow::Result<()> {
        self.shutdown.send_replace(true);
        let served = self.task.await;
        let _ = self.poller.await;
        self.store.close().await;
        tracing::info!("stopped");
        served.context("the server task failed")??;
        Ok(())
    }
}

/// Checks the folder for hand edits every `interval` until shutdown.
async fn poll(store: Arc<Store>, interval: Duration, mut stopped: watch::Receiver<bool>) {
    let mut tick = tokio::time::interval(interval);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = stopped.changed() => return,
            _ = tick.tick() => {
                if let Err(e) = store.poll().await {
                    tracing::warn!(error = %e, "cannot check the designs folder");
                }
            }
        }
    }
}

/// Runs `flyknot serve` until Ctrl-C or SIGTERM: logs to stderr (`RUST_LOG` filters, default `info`),
/// prints `listening on http://<addr>/` on stdout, and opens the browser if asked.
pub fn run(options: Options) -> anyhow::Result<()> {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .try_init();
    let runtime = tokio::runtime::Runtime::new().context("cannot start the async runtime")?;
    runtime.block_on(async {
        let open = options.open;
        let server = Server::start(options).await?;
        let url = format!("http://{}/", server.addr());
        println!("listening on {url}");
        if open {
            // A machine without a browser still serves: the failure is ignored.
            let _ = std::process::Command::new("xdg-open")
                .arg(&url)
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::null())
                .spawn();
        }
        let signal = stop_signal().await?;
        tracing::info!(signal, "shutting down");
        server.stop().await
    })
}

/// Waits for Ctrl-C (SIGINT) or, on Unix, SIGTERM (what service managers and `kill` send);
/// returns the signal's name.
async fn stop_signal() -> anyhow::Result<&'static str> {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        let mut term = signal(SignalKind::terminate()).context("cannot wait for SIGTERM")?;
        tokio::select! {
            r = tokio::signal::ctrl_c() => r.map(|()| "SIGINT").context("cannot wait for Ctrl-C"),
            _ = term.recv() => Ok("SIGTERM"),
        }
    }
    #[cfg(not(unix))]
    {
        tokio::signal::ctrl_c()
            .await
            .context("cannot wait for Ctrl-C")?;
        Ok("Ctrl-C")
    }
}
