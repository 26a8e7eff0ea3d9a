//! The server under load, over real sockets on loopback: 1 000 idle connections held open, 50
//! viewers joining a live session, staying 250 ms and leaving, over and over, and 20 writers
//! saving a design each with If-Match every 100 ms, while a reader measures GET latency of a
//! design being saved. Reports p50/p99 of the GETs and
//! checks that nothing was lost: every acknowledged save is the design's text at the end.
//! Run with `cargo bench -p flyknot-tests --bench load`.

// A benchmark: bad inputs are bugs.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use flyknot_server::serve::{Limits, Options, Server};
use flyknot_tests::{Live, MUNTER, folder, options};

const IDLE: usize = 1_000;
const VIEWERS: usize = 50;
const WRITERS: usize = 20;
const SECONDS: u64 = 10;
/// How long a viewer stays before it leaves and joins again.
const VIEWER_STAY: Duration = Duration::from_millis(250);
/// Time between a writer's saves.
const WRITER_PERIOD: Duration = Duration::from_millis(100);

/// Design `i`'s text after save `n`: valid, and different for every `n`.
fn version(n: usize) -> String {
    MUNTER.replacen("\"Munter", &format!("\"save {n} Munter"), 1)
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted.get(i).copied().unwrap_or_default()
}

async fn run() -> anyhow::Result<()> {
    let designs: Vec<(String, String)> = (0..WRITERS)
        .map(|i| (format!("d{i}"), MUNTER.to_owned()))
        .collect();
    let refs: Vec<(&str, &str)> = designs
        .iter()
        .map(|(a, b)| (a.as_str(), b.as_str()))
        .collect();
    let dir = folder(&refs)?;
    let server = Server::start(Options {
        limits: Limits {
            // Idle connections are what is held; they must outlive the run.
            header_timeout: Duration::from_secs(3 * SECONDS),
            ..Limits::default()
        },
        ..options(dir.path())
    })
    .await?;
    let addr = server.addr();
    let mut idle = Vec::with_capacity(IDLE);
    for _ in 0..IDLE {
        idle.push(tokio::net::TcpStream::connect(addr).await?);
    }
    let stop = Arc::new(AtomicBool::new(false));
    let joins = Arc::new(AtomicUsize::new(0));
    let mut tasks = Vec::new();
    for v in 0..VIEWERS {
        let (stop, joins) = (stop.clone(), joins.clone());
        tasks.push(tokio::spawn(async move {
            while !stop.load(Ordering::Relaxed) {
                let id = format!("d{}", v % WRITERS);
                if let Ok(mut live) = Live::connect(addr, &id, &format!("name=v{v}")).await
                    && live.first_scene().await.is_ok()
                {
                    joins.fetch_add(1, Ordering::Relaxed);
                    tokio::time::sleep(VIEWER_STAY).await;
                }
            }
            0usize
        }));
    }
    let client = reqwest::Client::new();
    for w in 0..WRITERS {
        let (stop, http) = (stop.clone(), client.clone());
        tasks.push(tokio::spawn(async move {
            let url = format!("http://{addr}/api/designs/d{w}");
            let mut revision = http.get(&url).send().await.unwrap().headers()["etag"]
                .to_str()
                .unwrap()
                .to_owned();
            let mut acked = 0usize;
            while !stop.load(Ordering::Relaxed) {
                let r = http
                    .put(&url)
                    .header("If-Match", &revision)
                    .body(version(acked + 1))
                    .send()
                    .await
                    .unwrap();
                assert!(r.status().is_success(), "save refused: {}", r.status());
                revision = r.headers()["etag"].to_str().unwrap().to_owned();
                acked += 1;
                tokio::time::sleep(WRITER_PERIOD).await;
            }
            acked
        }));
    }
    let mut latencies = Vec::new();
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(SECONDS) {
        let t = Instant::now();
        let r = client
            .get(format!("http://{addr}/api/designs/d0"))
            .send()
            .await?;
        r.bytes().await?;
        latencies.push(t.elapsed());
        tokio::time::sleep(Duration::from_millis(5)).await;
    }
    stop.store(true, Ordering::Relaxed);
    let mut acks = Vec::new();
    for t in tasks {
        acks.push(t.await?);
    }
    // Every writer's last acknowledged save is its design's text.
    for (w, &acked) in acks.iter().skip(VIEWERS).enumerate() {
        let text = std::fs::read_to_string(dir.path().join(format!("d{w}.json")))?;
        anyhow::ensure!(
            text == version(acked),
            "design d{w}: save {acked} was acknowledged but is not on disk"
        );
    }
    latencies.sort_unstable();
    let saves: usize = acks.iter().skip(VIEWERS).sum();
    println!(
        "load: {IDLE} idle connections, {VIEWERS} churning viewers ({} joins), {WRITERS} writers ({saves} saves, none lost) for {SECONDS} s: GET p50 {:.2} ms, p99 {:.2} ms over {} requests",
        joins.load(Ordering::Relaxed),
        percentile(&latencies, 0.5).as_secs_f64() * 1e3,
        percentile(&latencies, 0.99).as_secs_f64() * 1e3,
        latencies.len()
    );
    drop(idle);
    server.stop().await?;
    Ok(())
}

fn main() -> anyhow::Result<()> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?
        .block_on(run())
}
