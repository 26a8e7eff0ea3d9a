//! Edit → scene at every viewer, over real WebSockets on loopback, for a 200-knot design with
//! 1 and 10 viewers and a 1 000-knot design with 50: p50 and p99 latency, the size of the scene frame (binary) next to the
//! plan's JSON, and the size of the patch frames that carry the scenes after an edit. Run with
//! `cargo bench -p flyknot-tests --bench live`.

// A benchmark: `criterion_group!` makes an undocumented function, and bad inputs are bugs.
#![allow(missing_docs, clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::time::{Duration, Instant};

use flyknot::Design;
use flyknot::design::edit::Edit;
use flyknot::output::wire::{ClientMsg, ServerMsg};
use flyknot_server::serve::{Limits, Options, Server};
use flyknot_tests::{Live, folder, grid_text, options};

const EDITS: usize = 100;

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted.get(i).copied().unwrap_or_default()
}

async fn run(knots: usize, viewers: usize) -> anyhow::Result<()> {
    let text = grid_text(knots);
    let design = Design::from_json(&text)?;
    let dir = folder(&[("grid", &text)])?;
    // The edits come back to back: lift the rate limit, which is not what is measured.
    let server = Server::start(Options {
        limits: Limits {
            ws_messages_per_s: 1e6,
            ws_burst: 1e6,
            ..Limits::default()
        },
        ..options(dir.path())
    })
    .await?;
    let mut lives = Vec::new();
    let mut revision = String::new();
    for i in 0..viewers {
        let mut live = Live::connect(server.addr(), "grid", &format!("name=b{i}")).await?;
        revision = live.first_scene().await?.revision;
        lives.push(live);
    }
    let scene_bytes = lives.first().map_or(0, |l| l.last_frame_len);
    let parts = breakdown(&text)?;
    let plan_json = reqwest::get(format!("http://{}/api/designs/grid/plan", server.addr()))
        .await?
        .bytes()
        .await?
        .len();
    let bar = design
        .bars
        .get(1)
        .ok_or_else(|| anyhow::anyhow!("no bar"))?;
    // Every viewer waits for the scenes on its own task, as separate browsers would: viewer 0
    // sends each edit (its `sent` time starts the clock) and sees its own scene too.
    let (reports, mut reported) = tokio::sync::mpsc::unbounded_channel();
    let (edits, edit_queue) = tokio::sync::mpsc::unbounded_channel::<ClientMsg>();
    let mut edit_queue = Some(edit_queue);
    let mut tasks = Vec::new();
    for mut live in lives {
        let (reports, mut queue, mut before) =
            (reports.clone(), edit_queue.take(), revision.clone());
        tasks.push(tokio::spawn(async move {
            for _ in 0..EDITS {
                if let Some(queue) = &mut queue {
                    let edit = queue
                        .recv()
                        .await
                        .ok_or_else(|| anyhow::anyhow!("no edit"))?;
                    live.send(&edit).await?;
                }
                let rev = live
                    .until(|m| match m {
                        ServerMsg::Scene(s) if s.revision != before => Some(s.revision.clone()),
                        ServerMsg::Refused { reason, .. } => panic!("refused: {reason}"),
                        _ => None,
                    })
                    .await?;
                if live.last_frame_len == 0 {
                    anyhow::bail!("empty frame");
                }
                let _ = reports.send((Instant::now(), rev.clone(), live.last_frame_len));
                before = rev;
            }
            Ok::<_, anyhow::Error>(live.patches_received)
        }));
    }
    let mut latencies = Vec::with_capacity(EDITS);
    let mut frames = Vec::with_capacity(EDITS);
    for n in 0..EDITS {
        // A new height each time: every edit is a new revision, never a plan-cache hit.
        let dz = (n + 1) as f64 * 1e-4;
        let up = |p: [f64; 3]| [p[0], p[1], p[2] + dz];
        let edit = ClientMsg::Edit {
            seq: n as u64,
            base: revision.clone(),
            edit: Edit::MoveBar {
                id: bar.id.clone(),
                from: up(bar.from),
                to: up(bar.to),
            },
        };
        let sent = Instant::now();
        edits.send(edit)?;
        let mut slowest = Duration::ZERO;
        for _ in 0..viewers {
            let (at, rev, frame) = reported
                .recv()
                .await
                .ok_or_else(|| anyhow::anyhow!("a viewer stopped"))?;
            slowest = slowest.max(at - sent);
            frames.push(frame);
            revision = rev;
        }
        latencies.push(slowest);
    }
    let mut patches = 0;
    for task in tasks {
        patches += task.await??;
    }
    latencies.sort();
    frames.sort();
    let frame_p50 = frames.get(frames.len() / 2).copied().unwrap_or_default();
    println!(
        "live/{knots}-knots/{viewers}-viewers: edit -> scene at all viewers p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms over {EDITS} edits; scene frame {scene_bytes} bytes ({parts}; plan JSON {plan_json} bytes); after an edit {patches} of {} scenes came as patches, frame p50 {frame_p50} bytes ({:.1} % of the scene frame)",
        percentile(&latencies, 0.5).as_secs_f64() * 1e3,
        percentile(&latencies, 0.99).as_secs_f64() * 1e3,
        latencies.last().copied().unwrap_or_default().as_secs_f64() * 1e3,
        EDITS * viewers,
        100.0 * frame_p50 as f64 / scene_bytes.max(1) as f64,
    );
    drop(edits);
    server.stop().await
}

/// Bytes of a value on the wire.
fn wire_len<T: serde::Serialize>(value: &T) -> anyhow::Result<usize> {
    Ok(flyknot::output::wire::encode(value)?.len())
}

/// Bytes of each part of the scene of `text` on the wire.
fn breakdown(text: &str) -> anyhow::Result<String> {
    let design = Design::from_json(text)?;
    let mut plan_times = Vec::new();
    let mut plan = flyknot::plan(&design)?;
    for _ in 0..20 {
        let t = Instant::now();
        plan = flyknot::plan(&design)?;
        plan_times.push(t.elapsed());
    }
    plan_times.sort();
    let t = Instant::now();
    let scene = flyknot::output::scene::Scene::build("r", &design, &plan);
    let frame = flyknot::output::wire::encode(&scene)?;
    let build = t.elapsed();
    let samples: usize = scene.vehicles.iter().map(|v| v.times.len()).sum();
    let pieces: usize = scene.vehicles.iter().map(|v| v.pieces.len()).sum();
    Ok(format!(
        "plan alone p50 {:.2} ms, scene build+encode {:.2} ms for {} bytes; bars {}, knots {}, links {}, paths {} ({pieces} pieces, {samples} samples), violations {}",
        percentile(&plan_times, 0.5).as_secs_f64() * 1e3,
        build.as_secs_f64() * 1e3,
        frame.len(),
        wire_len(&scene.bars)?,
        wire_len(&scene.knots)?,
        wire_len(&scene.links)?,
        wire_len(&scene.vehicles)?,
        wire_len(&scene.violations)?
    ))
}

#[tokio::main]
async fn main() -> anyhow::Result<()> {
    for (knots, viewers) in [(200, 1), (200, 10), (1000, 50)] {
        run(knots, viewers).await?;
    }
    Ok(())
}
