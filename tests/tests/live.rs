//! The live socket over real WebSockets: viewers editing one design at once converge, stale
//! edits are rebased or refused, later scenes arrive as patches, viewers resume, hand edits
//! reach viewers, bad input is answered and floods are dropped.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use flyknot::Design;
use flyknot::design::edit::{Edit, LearnTrial};
use flyknot::output::scene::Scene;
use flyknot::output::wire::{ClientMsg, ServerMsg};
use flyknot_server::serve::Server;
use flyknot_tests::{Live, MUNTER, base, folder, grid_text, options};
use tokio_tungstenite::tungstenite::Message;

/// Moves bar `i` of `design` up by `dz` metres.
fn lift_bar(design: &Design, i: usize, dz: f64) -> Edit {
    let bar = &design.bars[i];
    let up = |p: [f64; 3]| [p[0], p[1], p[2] + dz];
    Edit::MoveBar {
        id: bar.id.clone(),
        from: up(bar.from),
        to: up(bar.to),
    }
}

async fn current_revision(server: &Server, id: &str) -> String {
    let r = reqwest::get(format!("{}/api/designs/{id}", base(server)))
        .await
        .unwrap();
    r.headers()["etag"]
        .to_str()
        .unwrap()
        .trim_matches('"')
        .to_owned()
}

/// Reads until the answer to edit `seq`, remembering the latest scene seen.
async fn answer(live: &mut Live, seq: u64, latest: &mut Option<Scene>) -> ServerMsg {
    live.until(|m| match m {
        ServerMsg::Scene(s) => {
            *latest = Some(s.clone());
            None
        }
        ServerMsg::Applied { seq: s, .. } | ServerMsg::Refused { seq: s, .. } if *s == seq => {
            Some(m.clone())
        }
        _ => None,
    })
    .await
    .unwrap()
}

/// The scene of `revision`, unless `latest` already is it.
async fn settle(live: &mut Live, latest: Option<Scene>, revision: &str) -> Scene {
    match latest {
        Some(s) if s.revision == revision => s,
        _ => live.scene_of(revision).await.unwrap(),
    }
}

fn edit(seq: u64, base: &str, edit: Edit) -> ClientMsg {
    ClientMsg::Edit {
        seq,
        base: base.to_owned(),
        edit,
    }
}

#[tokio::test]
async fn two_viewers_converge_rebasing_what_commutes_and_refusing_what_conflicts() {
    let text = grid_text(20);
    let design = Design::from_json(&text).unwrap();
    let dir = folder(&[("grid", &text)]).unwrap();
    let server = Server::start(options(dir.path())).await.unwrap();
    let mut a = Live::connect(server.addr(), "grid", "name=alice")
        .await
        .unwrap();
    let mut b = Live::connect(server.addr(), "grid", "name=bob")
        .await
        .unwrap();
    let rev0 = a.first_scene().await.unwrap().revision;
    assert_eq!(b.first_scene().await.unwrap().revision, rev0);
    let viewers = b
        .until(|m| match m {
            ServerMsg::Presence { viewers } if viewers.len() == 2 => Some(viewers.clone()),
            _ => None,
        })
        .await
        .unwrap();
    assert!(viewers.iter().any(|v| v.name == "alice"));

    // Both edit revision 0 at once, different bars: both apply, the later one rebased.
    a.send(&edit(1, &rev0, lift_bar(&design, 1, 0.1)))
        .await
        .unwrap();
    b.send(&edit(1, &rev0, lift_bar(&design, 2, 0.1)))
        .await
        .unwrap();
    let (mut la, mut lb) = (None, None);
    let ra = answer(&mut a, 1, &mut la).await;
    let rb = answer(&mut b, 1, &mut lb).await;
    let rebased: Vec<bool> = [&ra, &rb]
        .iter()
        .map(|m| match m {
            ServerMsg::Applied { rebased, .. } => *rebased,
            other => panic!("not applied: {other:?}"),
        })
        .collect();
    assert_eq!(rebased.iter().filter(|&&r| r).count(), 1, "{ra:?} {rb:?}");

    // Both retype the same knot from the same revision: one applies, the other is refused.
    let rev2 = current_revision(&server, "grid").await;
    let retype = |kind: &str| Edit::RetypeKnot {
        id: "k0-3".into(),
        kind: kind.into(),
        pdata: None,
    };
    a.send(&edit(2, &rev2, retype("half-hitch"))).await.unwrap();
    b.send(&edit(2, &rev2, retype("round-turn"))).await.unwrap();
    let answers = [
        answer(&mut a, 2, &mut la).await,
        answer(&mut b, 2, &mut lb).await,
    ];
    let refused: Vec<&String> = answers
        .iter()
        .filter_map(|m| match m {
            ServerMsg::Refused { reason, .. } => Some(reason),
            _ => None,
        })
        .collect();
    assert_eq!(refused.len(), 1, "{answers:?}");
    assert!(refused[0].contains("conflicts"), "{}", refused[0]);

    let last = current_revision(&server, "grid").await;
    let sa = settle(&mut a, la, &last).await;
    let sb = settle(&mut b, lb, &last).await;
    assert_eq!(sa, sb);
    let saved =
        Design::from_json(&std::fs::read_to_string(dir.path().join("grid.json")).unwrap()).unwrap();
    assert_eq!(saved.bars[1].from[2], design.bars[1].from[2] + 0.1);
    assert_eq!(saved.bars[2].from[2], design.bars[2].from[2] + 0.1);
    server.stop().await.unwrap();
}

#[tokio::test]
async fn twenty_viewers_editing_at_once_converge() {
    let text = grid_text(30);
    let design = Design::from_json(&text).unwrap();
    assert!(design.bars.len() >= 20);
    let dir = folder(&[("grid", &text)]).unwrap();
    let server = Server::start(options(dir.path())).await.unwrap();
    let mut tasks = Vec::new();
    for i in 0..20 {
        let (addr, edit_i) = (server.addr(), lift_bar(&design, i, 0.05));
        tasks.push(tokio::spawn(async move {
            let mut live = Live::connect(addr, "grid", &format!("name=v{i}"))
                .await
                .unwrap();
            let base = live.first_scene().await.unwrap().revision;
            live.send(&edit(1, &base, edit_i)).await.unwrap();
            let mut latest = None;
            let answer = answer(&mut live, 1, &mut latest).await;
            (live, latest, answer)
        }));
    }
    let mut clients = Vec::new();
    for t in tasks {
        let (live, latest, answer) = t.await.unwrap();
        assert!(matches!(answer, ServerMsg::Applied { .. }), "{answer:?}");
        clients.push((live, latest));
    }
    let last = current_revision(&server, "grid").await;
    let mut scenes = Vec::new();
    for (mut live, latest) in clients {
        scenes.push(settle(&mut live, latest, &last).await);
    }
    assert!(scenes.windows(2).all(|w| w[0] == w[1]));
    let saved =
        Design::from_json(&std::fs::read_to_string(dir.path().join("grid.json")).unwrap()).unwrap();
    for i in 0..20 {
        assert!(
            (saved.bars[i].from[2] - design.bars[i].from[2] - 0.05).abs() < 1e-12,
            "bar {i}"
        );
    }
    server.stop().await.unwrap();
}

#[tokio::test]
async fn a_viewer_resumes_from_its_revision() {
    let dir = folder(&[("m", MUNTER)]).unwrap();
    let server = Server::start(options(dir.path())).await.unwrap();
    let mut a = Live::connect(server.addr(), "m", "").await.unwrap();
    let rev0 = a.first_scene().await.unwrap().revision;
    drop(a);

    // Back at the current revision: no scene is sent again.
    let mut a = Live::connect(server.addr(), "m", &format!("since={rev0}"))
        .await
        .unwrap();
    let up = a
        .until(|m| match m {
            ServerMsg::UpToDate { revision } => Some(revision.clone()),
            ServerMsg::Scene(_) => Some(String::new()),
            _ => None,
        })
        .await
        .unwrap();
    assert_eq!(up, rev0);
    drop(a);

    // Someone edits while it is away: on resuming it gets the new scene.
    let mut b = Live::connect(server.addr(), "m", "").await.unwrap();
    b.first_scene().await.unwrap();
    let length = Edit::SetLinkLength {
        rope: "r1".into(),
        to: "k1".into(),
        length_m: 6.2,
    };
    b.send(&edit(1, &rev0, length)).await.unwrap();
    let mut latest = None;
    let ServerMsg::Applied { revision: rev1, .. } = answer(&mut b, 1, &mut latest).await else {
        panic!("edit refused");
    };
    let mut a = Live::connect(server.addr(), "m", &format!("since={rev0}"))
        .await
        .unwrap();
    let scene = a.first_scene().await.unwrap();
    assert_eq!(scene.revision, rev1);
    assert!((scene.links[0].length_m - 6.2).abs() < 1e-6);
    server.stop().await.unwrap();
}

#[tokio::test]
async fn undo_redo_and_hand_edits_reach_every_viewer() {
    let dir = folder(&[("m", MUNTER)]).unwrap();
    let server = Server::start(options(dir.path())).await.unwrap();
    let mut a = Live::connect(server.addr(), "m", "").await.unwrap();
    let rev0 = a.first_scene().await.unwrap().revision;
    let mut latest = None;
    a.send(&edit(1, &rev0, Edit::DeleteBar { id: "b9".into() }))
        .await
        .unwrap();
    let refused = answer(&mut a, 1, &mut latest).await;
    assert!(
        matches!(&refused, ServerMsg::Refused { reason, .. } if reason.contains("unknown bar")),
        "{refused:?}"
    );

    let move_knot = Edit::MoveKnot {
        id: "k1".into(),
        bar: "b1".into(),
        at_m: 0.8,
    };
    a.send(&edit(2, &rev0, move_knot)).await.unwrap();
    let ServerMsg::Applied { revision: rev1, .. } = answer(&mut a, 2, &mut latest).await else {
        panic!("move refused");
    };
    a.send(&edit(3, &rev1, Edit::Undo)).await.unwrap();
    let undone = answer(&mut a, 3, &mut latest).await;
    assert!(
        matches!(&undone, ServerMsg::Applied { revision, .. } if *revision == rev0),
        "undo restores the file: {undone:?}"
    );
    a.send(&edit(4, &rev0, Edit::Redo)).await.unwrap();
    let redone = answer(&mut a, 4, &mut latest).await;
    assert!(
        matches!(&redone, ServerMsg::Applied { revision, .. } if *revision == rev1),
        "{redone:?}"
    );

    // A hand edit of the file while viewing: the viewer gets the new scene.
    std::fs::write(
        dir.path().join("m.json"),
        MUNTER.replace("Munter hitch experiment", "By hand"),
    )
    .unwrap();
    let scene = a
        .until(|m| match m {
            ServerMsg::Scene(s) if s.name.starts_with("By hand") => Some(s.clone()),
            _ => None,
        })
        .await
        .unwrap();
    assert_ne!(scene.revision, rev1);
    // An edit against the revision before the hand edit is refused: it replaced everything.
    a.send(&edit(5, &rev1, Edit::DeleteBar { id: "b0".into() }))
        .await
        .unwrap();
    let refused = answer(&mut a, 5, &mut latest).await;
    assert!(matches!(refused, ServerMsg::Refused { .. }));
    server.stop().await.unwrap();
}

/// A drag sends the knot's position as it moves (each one an edit against the revision the
/// last one made); the moves of one drag are one undo step, and a move of another knot is not
/// part of it.
#[tokio::test]
async fn the_moves_of_a_drag_are_one_undo_step() {
    let moves = [0.9, 0.85, 0.8].map(|at_m| Edit::MoveKnot {
        id: "k1".into(),
        bar: "b1".into(),
        at_m,
    });
    let other = Edit::MoveKnot {
        id: "k0".into(),
        bar: "b0".into(),
        at_m: 0.9,
    };
    one_undo_step(MUNTER, moves, other).await;
}

/// A bar dragged by its `to` end sends its ends as they move; the moves of one drag are one
/// undo step, as a knot's are, and the knot on that bar moved next is a step of its own, even
/// with the bar's id (knots and bars have ids of their own).
#[tokio::test]
async fn the_moves_of_a_bar_drag_are_one_undo_step() {
    let design = MUNTER
        .replace(r#""id": "k1""#, r#""id": "b1""#)
        .replace(r#""to": "k1""#, r#""to": "b1""#);
    assert_ne!(design, MUNTER);
    let moves = [-1.1, -1.2, -1.3].map(|y| Edit::MoveBar {
        id: "b1".into(),
        from: [6.03, 1.0, 2.0],
        to: [6.03, y, 2.0],
    });
    let knot = Edit::MoveKnot {
        id: "b1".into(),
        bar: "b1".into(),
        at_m: 0.9,
    };
    one_undo_step(&design, moves, knot).await;
}

/// On `design`: `moves` sent one at a time (seq 1-3, each against the revision the last one
/// made, as the editor's drag does), then `next` right after them. One undo undoes `next`
/// alone, the next undo the three moves at once, and a redo redoes them.
async fn one_undo_step(design: &str, moves: [Edit; 3], next: Edit) {
    let dir = folder(&[("m", design)]).unwrap();
    let server = Server::start(options(dir.path())).await.unwrap();
    let mut a = Live::connect(server.addr(), "m", "").await.unwrap();
    let rev0 = a.first_scene().await.unwrap().revision;
    let mut latest = None;
    let mut dragged = rev0.clone();
    for (seq, to) in (1..).zip(moves) {
        a.send(&edit(seq, &dragged, to)).await.unwrap();
        let ServerMsg::Applied { revision, .. } = answer(&mut a, seq, &mut latest).await else {
            panic!("move {seq} refused");
        };
        dragged = revision;
    }
    a.send(&edit(4, &dragged, next)).await.unwrap();
    let ServerMsg::Applied {
        revision: moved, ..
    } = answer(&mut a, 4, &mut latest).await
    else {
        panic!("the next edit was refused");
    };
    assert_ne!(moved, dragged);
    let mut undo = async |seq: u64, base: &str, e: Edit| {
        a.send(&edit(seq, base, e)).await.unwrap();
        answer(&mut a, seq, &mut latest).await
    };
    let undone = undo(5, &moved, Edit::Undo).await;
    assert!(
        matches!(&undone, ServerMsg::Applied { revision, .. } if *revision == dragged),
        "one undo undoes the next edit alone: {undone:?}"
    );
    let undone = undo(6, &dragged, Edit::Undo).await;
    assert!(
        matches!(&undone, ServerMsg::Applied { revision, .. } if *revision == rev0),
        "one undo puts the drag back where it started: {undone:?}"
    );
    let redone = undo(7, &rev0, Edit::Redo).await;
    assert!(
        matches!(&redone, ServerMsg::Applied { revision, .. } if *revision == dragged),
        "{redone:?}"
    );
    server.stop().await.unwrap();
}

#[tokio::test]
async fn bad_messages_are_answered_and_floods_dropped() {
    let dir = folder(&[("m", MUNTER)]).unwrap();
    let server = Server::start(options(dir.path())).await.unwrap();

    let mut a = Live::connect(server.addr(), "m", "").await.unwrap();
    a.first_scene().await.unwrap();
    a.send_raw(Message::Binary(vec![1, 0xff, 0xff, 0xff].into()))
        .await
        .unwrap();
    let code = a
        .until(|m| match m {
            ServerMsg::Error { code, .. } => Some(code.clone()),
            _ => None,
        })
        .await
        .unwrap();
    assert_eq!(code, "bad-message");
    a.send_raw(Message::Text("{\"Name\": \"still here\"}".into()))
        .await
        .unwrap();
    a.until(|m| match m {
        ServerMsg::Presence { viewers } if viewers.iter().any(|v| v.name == "still here") => {
            Some(())
        }
        _ => None,
    })
    .await
    .unwrap();

    a.send_raw(Message::Binary(vec![1; 100 << 10].into()))
        .await
        .unwrap();
    let closing = a
        .until(|m| match m {
            ServerMsg::Closing { code, .. } => Some(code.clone()),
            _ => None,
        })
        .await
        .unwrap();
    assert_eq!(closing, "too-large");
    assert!(a.next().await.map_or(true, |m| m.is_none()), "then closed");

    let mut b = Live::connect(server.addr(), "m", "").await.unwrap();
    b.first_scene().await.unwrap();
    for i in 0..600 {
        if b.send(&ClientMsg::Name(format!("n{i}"))).await.is_err() {
            break;
        }
    }
    let closing = b
        .until(|m| match m {
            ServerMsg::Closing { code, .. } => Some(code.clone()),
            _ => None,
        })
        .await
        .unwrap();
    assert_eq!(closing, "rate-limited");

    // The design is intact and the server still serves.
    assert_eq!(
        std::fs::read_to_string(dir.path().join("m.json")).unwrap(),
        MUNTER
    );
    let mut c = Live::connect(server.addr(), "m", "").await.unwrap();
    c.first_scene().await.unwrap();
    server.stop().await.unwrap();
}

#[tokio::test]
async fn a_learning_step_is_previewed_then_saved_and_broadcast() {
    let dir = folder(&[("munter", MUNTER)]).unwrap();
    let server = Server::start(options(dir.path())).await.unwrap();
    let mut live = Live::connect(server.addr(), "munter", "name=ana")
        .await
        .unwrap();
    let rev0 = live.first_scene().await.unwrap().revision;
    let trial = LearnTrial {
        knot: "k1".into(),
        length_error_m: 0.04,
        lateral_error_m: -0.01,
        step: 1.0,
    };
    let learned = |seq: u64| {
        move |m: &ServerMsg| match m {
            ServerMsg::Learned { seq: s, report } if *s == seq => Some(report.clone()),
            ServerMsg::Refused { seq: s, reason } if *s == seq => panic!("refused: {reason}"),
            _ => None,
        }
    };
    // A preview answers with the step and saves nothing.
    live.send(&ClientMsg::Preview {
        seq: 1,
        trial: trial.clone(),
    })
    .await
    .unwrap();
    let preview = live.until(learned(1)).await.unwrap();
    assert!(!preview.saved);
    assert_eq!(current_revision(&server, "munter").await, rev0);
    // The edit saves the same step and broadcasts the knot's new α and history.
    live.send(&edit(2, &rev0, Edit::Learn(trial.clone())))
        .await
        .unwrap();
    let saved = live.until(learned(2)).await.unwrap();
    assert!(saved.saved);
    assert_eq!(saved.alpha_after, preview.alpha_after);
    let mut latest = None;
    let ServerMsg::Applied { revision, .. } = answer(&mut live, 2, &mut latest).await else {
        panic!("the learning step was not applied");
    };
    let scene = settle(&mut live, latest, &revision).await;
    let k1 = scene.knots.iter().find(|k| k.id == "k1").unwrap();
    assert_eq!(k1.learning.len(), 1);
    assert_eq!(k1.alpha, saved.alpha_after.map(|a| a as f32));
    // A measurement larger than the link is refused with the reason.
    let too_big = LearnTrial {
        length_error_m: 1e3,
        ..trial
    };
    live.send(&edit(3, &revision, Edit::Learn(too_big)))
        .await
        .unwrap();
    let ServerMsg::Refused { reason, .. } = answer(&mut live, 3, &mut None).await else {
        panic!("a measurement larger than the link was applied");
    };
    assert!(reason.contains("length error"), "{reason}");
}

#[tokio::test]
async fn later_scenes_arrive_as_patches_and_every_viewer_converges() {
    let text = grid_text(30);
    let design = Design::from_json(&text).unwrap();
    let dir = folder(&[("grid", &text)]).unwrap();
    let server = Server::start(options(dir.path())).await.unwrap();
    let addr = server.addr();
    let mut a = Live::connect(addr, "grid", "name=a").await.unwrap();
    let mut b = Live::connect(addr, "grid", "name=b").await.unwrap();
    // Reads nothing while the edits are made.
    let mut slow = Live::connect(addr, "grid", "name=slow").await.unwrap();
    let rev0 = a.first_scene().await.unwrap().revision;
    b.first_scene().await.unwrap();
    let whole_len = b.last_frame_len;
    slow.first_scene().await.unwrap();

    let mut revision = rev0.clone();
    let mut latest = None;
    let mut sb = None;
    for seq in 1..=4 {
        let lift = lift_bar(&design, seq as usize, 0.05);
        a.send(&edit(seq, &revision, lift)).await.unwrap();
        let ServerMsg::Applied { revision: r, .. } = answer(&mut a, seq, &mut latest).await else {
            panic!("edit {seq} refused");
        };
        revision = r;
        sb = Some(b.scene_of(&revision).await.unwrap());
    }
    let sa = settle(&mut a, latest.take(), &revision).await;
    assert!(a.patches_received >= 1, "the editing viewer got no patch");
    assert!(b.patches_received >= 1, "the other viewer got no patch");
    assert!(b.last_frame_len < whole_len, "{} bytes", b.last_frame_len);
    let s_slow = slow.scene_of(&revision).await.unwrap();

    // A viewer connecting now gets the whole scene, and it is what the others hold.
    let mut fresh = Live::connect(addr, "grid", "name=fresh").await.unwrap();
    let sf = fresh.first_scene().await.unwrap();
    assert_eq!(fresh.patches_received, 0);
    assert_eq!(sf.revision, revision);
    assert_eq!(sa, sf);
    assert_eq!(sb, Some(sf.clone()));
    assert_eq!(s_slow, sf);

    // One resuming from an old revision gets the whole scene too; then both get the next
    // scene as a patch.
    let query = format!("name=back&since={rev0}");
    let mut resumed = Live::connect(addr, "grid", &query).await.unwrap();
    assert_eq!(resumed.first_scene().await.unwrap(), sf);
    assert_eq!(resumed.patches_received, 0);
    a.send(&edit(9, &revision, lift_bar(&design, 9, 0.05)))
        .await
        .unwrap();
    let ServerMsg::Applied { revision: last, .. } = answer(&mut a, 9, &mut latest).await else {
        panic!("edit 9 refused");
    };
    let sf = fresh.scene_of(&last).await.unwrap();
    let sr = resumed.scene_of(&last).await.unwrap();
    assert_eq!((fresh.patches_received, resumed.patches_received), (1, 1));
    assert_eq!(sf, sr);
    assert_eq!(sf, settle(&mut a, latest, &last).await);
    server.stop().await.unwrap();
}

/// A burst of learning previews from one viewer is coalesced: every preview gets one answer,
/// the last is worked out, and those a later one superseded while they waited are refused as
/// superseded instead of being computed.
#[tokio::test]
async fn a_burst_of_previews_is_coalesced_to_the_latest() {
    let dir = folder(&[("munter", MUNTER)]).unwrap();
    let server = Server::start(options(dir.path())).await.unwrap();
    let mut live = Live::connect(server.addr(), "munter", "name=ana")
        .await
        .unwrap();
    live.first_scene().await.unwrap();
    const BURST: u64 = 60;
    for seq in 1..=BURST {
        let trial = LearnTrial {
            knot: "k1".into(),
            length_error_m: 0.001 * seq as f64,
            lateral_error_m: 0.0,
            step: 1.0,
        };
        live.send(&ClientMsg::Preview { seq, trial }).await.unwrap();
    }
    let (mut learned, mut superseded) = (Vec::new(), Vec::new());
    while (learned.len() + superseded.len()) < BURST as usize {
        let answer = live
            .until(|m| match m {
                ServerMsg::Learned { seq, .. } => Some((*seq, None)),
                ServerMsg::Refused { seq, reason } => Some((*seq, Some(reason.clone()))),
                _ => None,
            })
            .await
            .unwrap();
        match answer {
            (seq, None) => learned.push(seq),
            (seq, Some(reason)) => {
                assert!(reason.starts_with("superseded by preview"), "{reason}");
                superseded.push(seq);
            }
        }
    }
    assert_eq!(
        learned.last(),
        Some(&BURST),
        "the latest preview is worked out"
    );
    assert!(!superseded.is_empty(), "nothing was coalesced: {learned:?}");
    let mut all: Vec<u64> = learned.iter().chain(&superseded).copied().collect();
    all.sort_unstable();
    assert_eq!(
        all,
        (1..=BURST).collect::<Vec<_>>(),
        "one answer per preview"
    );
    server.stop().await.unwrap();
}
