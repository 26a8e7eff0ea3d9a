//! Durability: a child server process is killed (SIGKILL) at random moments during a stream
//! of saves, 200 times over the same folder; after each kill the design file parses and is
//! exactly one of the revisions that were sent, and so is every file kept in the history.
//! Stopped by SIGTERM instead, it exits cleanly after finishing the saves in flight.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::io::{BufRead as _, BufReader};
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use flyknot::Design;
use flyknot_tests::{MUNTER, folder};

const ROUNDS: usize = 200;
const ID: &str = "crash";

/// A small deterministic generator (xorshift64*), so a failure can be replayed.
struct Rng(u64);

impl Rng {
    fn below(&mut self, n: u64) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) % n
    }
}

/// Starts the server on `dir` and returns it with its address.
fn spawn(dir: &Path) -> (Child, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_serve-child"))
        .arg(dir)
        .env("RUST_LOG", "warn")
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let addr = line
        .trim()
        .strip_prefix("listening on http://")
        .unwrap_or_else(|| panic!("unexpected first line {line:?}"))
        .trim_end_matches('/')
        .to_owned();
    (child, addr)
}

/// The design text of save number `n`: valid, and different for every `n`.
fn version(n: usize) -> String {
    MUNTER.replace(
        "\"name\": \"Munter hitch experiment (§V-C)\"",
        &format!("\"name\": \"crash save {n}\""),
    )
}

/// Saves versions `saves` one after the other over `url`, each on the revision the last one
/// made, until one fails; calls `acked` with the number of each save acknowledged.
fn stream_saves(
    http: &reqwest::Client,
    url: &str,
    mut revision: String,
    saves: std::ops::Range<usize>,
    acked: impl Fn(usize) + Send + 'static,
) -> tokio::task::JoinHandle<()> {
    let (http, url) = (http.clone(), url.to_owned());
    tokio::spawn(async move {
        for n in saves {
            let Ok(r) = http
                .put(&url)
                .header("If-Match", &revision)
                .body(version(n))
                .send()
                .await
            else {
                return;
            };
            match r.headers().get("etag") {
                Some(tag) => revision = tag.to_str().unwrap().to_owned(),
                None => return,
            }
            acked(n);
        }
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn killed_servers_leave_only_whole_saved_revisions() {
    let dir = folder(&[(ID, MUNTER)]).unwrap();
    let file = dir.path().join(format!("{ID}.json"));
    let mut sent = vec![MUNTER.to_owned()];
    let mut rng = Rng(0x5eed_f1ce_u64);
    let http = reqwest::Client::new();
    let start = Instant::now();
    let mut saves = 0;
    for round in 0..ROUNDS {
        let (mut child, addr) = spawn(dir.path());
        let url = format!("http://{addr}/api/designs/{ID}");
        let kill_after = Duration::from_micros(rng.below(30_000));
        let deadline = Instant::now() + kill_after;
        let revision = http.get(&url).send().await.unwrap().headers()["etag"]
            .to_str()
            .unwrap()
            .to_owned();
        // Saves until the deadline, then the kill lands in the middle of the next ones.
        let first = sent.len();
        let stream = stream_saves(&http, &url, revision, first..first + 1000, |_| {});
        tokio::time::sleep_until(deadline.into()).await;
        child.kill().unwrap();
        child.wait().unwrap();
        stream.abort();
        let _ = stream.await;
        sent.extend((first..first + 1000).map(version));

        let text = std::fs::read_to_string(&file).unwrap();
        Design::from_json(&text).unwrap_or_else(|e| panic!("round {round}: torn file: {e}"));
        let at = sent
            .iter()
            .position(|s| *s == text)
            .unwrap_or_else(|| panic!("round {round}: the file is none of the saved revisions"));
        saves = saves.max(at);
        // Keep only what can still be on disk: what was sent up to the file's revision.
        sent.truncate(at + 1);
        for kept in std::fs::read_dir(dir.path().join(".history").join(ID))
            .into_iter()
            .flatten()
        {
            let path = kept.unwrap().path();
            if path.extension().is_some_and(|e| e == "json") {
                let old = std::fs::read_to_string(&path).unwrap();
                Design::from_json(&old).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                assert!(
                    sent.contains(&old),
                    "{}: not a saved revision",
                    path.display()
                );
            }
        }
    }
    assert!(
        saves > ROUNDS,
        "the stream of saves got through: {saves} saves"
    );
    eprintln!(
        "{ROUNDS} kills, {saves} saves, {:.1} s",
        start.elapsed().as_secs_f64()
    );
}

#[cfg(unix)]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_stops_the_server_after_the_saves_in_flight() {
    let dir = folder(&[(ID, MUNTER)]).unwrap();
    let file = dir.path().join(format!("{ID}.json"));
    let (mut child, addr) = spawn(dir.path());
    let http = reqwest::Client::new();
    let url = format!("http://{addr}/api/designs/{ID}");
    let revision = http.get(&url).send().await.unwrap().headers()["etag"]
        .to_str()
        .unwrap()
        .to_owned();
    let (acked, mut ack) = tokio::sync::watch::channel(None::<usize>);
    let stream = stream_saves(&http, &url, revision, 0..10_000, move |n| {
        acked.send_replace(Some(n));
    });
    // Some saves are through, more are coming: stop it now.
    ack.wait_for(|n| n.is_some_and(|n| n >= 20)).await.unwrap();
    let pid = child.id().to_string();
    let killed = Command::new("kill").args(["-TERM", &pid]).status().unwrap();
    assert!(killed.success());
    let status = tokio::task::spawn_blocking(move || child.wait().unwrap())
        .await
        .unwrap();
    assert!(
        status.success(),
        "the server did not exit cleanly: {status}"
    );
    stream.abort();
    let _ = stream.await;
    let last = ack.borrow().unwrap();
    let text = std::fs::read_to_string(&file).unwrap();
    let at = (0..10_000)
        .find(|&n| version(n) == text)
        .expect("the file is one of the saved revisions");
    assert!(
        at >= last,
        "save {last} was acknowledged but the file holds save {at}"
    );
}

/// A client stalled in the middle of its body does not keep SIGTERM from stopping the server:
/// it exits cleanly once the grace period is over, and nothing was written from that body.
#[cfg(unix)]
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_stops_the_server_despite_a_stalled_body() {
    use tokio::io::AsyncWriteExt as _;
    let dir = folder(&[(ID, MUNTER)]).unwrap();
    let (mut child, addr) = spawn(dir.path());
    let mut stalled = tokio::net::TcpStream::connect(addr.as_str()).await.unwrap();
    let head = format!(
        "PUT /api/designs/{ID} HTTP/1.1\r\nHost: {addr}\r\nContent-Length: 100000\r\n\r\n{{\"format\""
    );
    stalled.write_all(head.as_bytes()).await.unwrap();
    tokio::time::sleep(std::time::Duration::from_millis(200)).await;
    let start = std::time::Instant::now();
    let pid = child.id().to_string();
    assert!(
        Command::new("kill")
            .args(["-TERM", &pid])
            .status()
            .unwrap()
            .success()
    );
    let status = tokio::task::spawn_blocking(move || child.wait().unwrap())
        .await
        .unwrap();
    let took = start.elapsed();
    assert!(
        status.success(),
        "the server did not exit cleanly: {status}"
    );
    // The default grace period is 5 s.
    assert!(took < std::time::Duration::from_secs(8), "took {took:?}");
    let text = std::fs::read_to_string(dir.path().join(format!("{ID}.json"))).unwrap();
    assert_eq!(text, MUNTER);
}
