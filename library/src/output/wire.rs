//! The live protocol of `GET /api/designs/{id}/live`: its messages and their binary codec.
//!
//! # Wire format
//!
//! Every WebSocket message of `GET /api/designs/{id}/live` is one **binary frame**: one byte
//! [`WIRE_VERSION`] followed by the [postcard](https://docs.rs/postcard) encoding of a
//! [`ServerMsg`] (server → viewer) or a [`ClientMsg`] (viewer → server); see [`encode`] and
//! [`decode`]. Postcard writes integers as varints, strings and sequences as a varint length then
//! the bytes or items, enums as a varint variant index then the fields, `Option` as a 0/1 byte
//! then the value, struct fields in declaration order without names, and every `f32` as its
//! four little-endian IEEE-754 bytes. Geometry is therefore sent as packed `f32` arrays
//! (`points`: `x0 y0 z0 x1 y1 z1 …`, metres; `times`: seconds), not as decimal text: a
//! 200-knot scene is a fraction of its JSON size and decodes without parsing numbers. Field
//! order is part of the format: changing it changes [`WIRE_VERSION`].
//!
//! For debugging, the server also accepts a [`ClientMsg`] as a **text frame** holding its JSON
//! (serde's externally tagged form, e.g. `{"Edit":{"seq":1,"base":"…","edit":{"DeleteBar":
//! {"id":"b3"}}}}`); it always answers in binary.
//!
//! # Protocol
//!
//! On connect the server sends [`ServerMsg::Welcome`], then either the whole scene
//! ([`ServerMsg::Scene`], or [`ServerMsg::Invalid`] when the file on disk does not validate)
//! or, when the viewer resumes with the current revision (`?since=<revision>`),
//! [`ServerMsg::UpToDate`]; then [`ServerMsg::Presence`]. Each [`ClientMsg::Edit`] names the
//! revision it was made against (`base`); the server applies it, saves, replans and sends the
//! new scene to every viewer, the sender included, then answers the sender with
//! [`ServerMsg::Applied`] or [`ServerMsg::Refused`]. An edit against a stale revision is
//! rebased when it commutes with the edits made since (they touch different ids, see
//! [`Edit::touches`]), else refused with the reason. Scenes are coalesced per viewer: a slow
//! viewer skips intermediate scenes and gets the latest.
//!
//! A new scene goes to a viewer that holds the scene of the revision just before it as a
//! [`ServerMsg::Patch`]: a [`ScenePatch`] from that revision ([`ScenePatch::base`]) holding
//! the new length of each list of the scene and only its entries that changed, by index, a
//! changed vehicle path by its pieces with the samples of those that only moved in time kept
//! ([`crate::output::patch::PathChange`]). An edit usually changes a small part of the scene:
//! the whole scene of a 200-knot design is about 540 kB, the patch of a one-bar edit about
//! 16 kB (its re-flown path alone would be 98 kB whole). The viewer applies it to its scene
//! ([`ScenePatch::apply`]). Every other viewer gets the whole [`ServerMsg::Scene`]: one that
//! just connected or resumed from an older revision, one that skipped revisions because it was
//! slow, and every viewer after an [`ServerMsg::Invalid`] or [`ServerMsg::Deleted`]. A viewer whose patch does not fit its
//! scene (it should not happen) reconnects without `since` to get the whole scene.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::design::Problem;
use crate::design::edit::{Edit, LearnReport, LearnTrial};
use crate::output::patch::ScenePatch;
use crate::output::scene::Scene;

/// Version byte that starts every binary frame (see the module docs).
pub const WIRE_VERSION: u8 = 6;
/// A viewer of a design, as listed in [`ServerMsg::Presence`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Viewer {
    /// Connection id, unique while the server runs.
    pub id: u64,
    /// The name the viewer gave (`?name=`), or `viewer-<id>`.
    pub name: String,
}

/// A message from the server to a viewer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ServerMsg {
    /// First message: who this viewer is and the design's current revision.
    Welcome {
        /// This connection's viewer id.
        viewer: u64,
        /// The design's current revision.
        revision: String,
    },
    /// The whole scene of a revision (replaces any earlier one).
    Scene(Scene),
    /// The design file at `revision` does not validate: no scene until it is fixed.
    Invalid {
        /// The revision on disk.
        revision: String,
        /// Every problem.
        problems: Vec<Problem>,
    },
    /// The viewer resumed at the current revision: its scene is up to date.
    UpToDate {
        /// The current revision.
        revision: String,
    },
    /// Who is viewing the design now.
    Presence {
        /// Every viewer, this one included.
        viewers: Vec<Viewer>,
    },
    /// The edit `seq` of this viewer was applied and saved as `revision`.
    Applied {
        /// The viewer's sequence number of the edit.
        seq: u64,
        /// The revision it produced.
        revision: String,
        /// True if it was made against an older revision and rebased.
        rebased: bool,
    },
    /// The edit `seq` of this viewer was not applied; nothing changed.
    Refused {
        /// The viewer's sequence number of the edit.
        seq: u64,
        /// Why, in one sentence or one line per problem.
        reason: String,
    },
    /// The design file was deleted.
    Deleted,
    /// A message the server could not read; the connection stays open.
    Error {
        /// Stable code (`bad-message`).
        code: String,
        /// What was wrong.
        message: String,
    },
    /// The outcome of a learning step ([`ClientMsg::Preview`], or an [`Edit::Learn`] before
    /// its [`ServerMsg::Applied`]).
    Learned {
        /// The sequence number of the request.
        seq: u64,
        /// What the step gives.
        report: LearnReport,
    },
    /// The server is closing this connection (`rate-limited`, `too-large`, `slow-viewer`,
    /// `shutting-down`).
    Closing {
        /// Stable code.
        code: String,
        /// Why.
        message: String,
    },
    /// The scene of a new revision as changes to the scene of [`ScenePatch::base`], which the
    /// viewer holds (replaces it with [`ScenePatch::apply`]'s result). Last variant: postcard
    /// numbers variants by position.
    Patch(ScenePatch),
}

/// A message from a viewer to the server.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ClientMsg {
    /// Apply `edit` to the design at revision `base`.
    Edit {
        /// The viewer's sequence number, echoed in the answer.
        seq: u64,
        /// The revision the edit was made against.
        base: String,
        /// The change.
        edit: Edit,
    },
    /// Change the name shown to other viewers.
    Name(String),
    /// Work out a learning step on the current design without saving it; answered with
    /// [`ServerMsg::Learned`] or [`ServerMsg::Refused`].
    Preview {
        /// The viewer's sequence number, echoed in the answer.
        seq: u64,
        /// The measured trial.
        trial: LearnTrial,
    },
}

/// Why a frame cannot be encoded or decoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    /// An empty frame.
    #[error("empty frame")]
    Empty,
    /// The first byte is not [`WIRE_VERSION`].
    #[error("wire version {found} is not the supported version {WIRE_VERSION}")]
    Version {
        /// The version byte found.
        found: u8,
    },
    /// The body is not a valid postcard encoding of the expected message.
    #[error("malformed message: {0}")]
    Postcard(String),
}

/// Encodes a message as one binary frame: [`WIRE_VERSION`] then postcard.
pub fn encode<T: Serialize>(msg: &T) -> Result<Vec<u8>, WireError> {
    postcard::to_extend(msg, vec![WIRE_VERSION]).map_err(|e| WireError::Postcard(e.to_string()))
}

/// Decodes one binary frame made by [`encode`].
pub fn decode<T: DeserializeOwned>(frame: &[u8]) -> Result<T, WireError> {
    match frame.split_first() {
        None => Err(WireError::Empty),
        Some((&WIRE_VERSION, body)) => {
            postcard::from_bytes(body).map_err(|e| WireError::Postcard(e.to_string()))
        }
        Some((&found, _)) => Err(WireError::Version { found }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::munter as design;
    use crate::output::scene::Scene;

    #[test]
    fn scene_round_trips_through_the_wire() {
        let d = design();
        let plan = crate::plan(&d).unwrap();
        let scene = Scene::build("rev1", &d, &plan);
        assert_eq!(scene.bars.len(), 2);
        assert_eq!(scene.links.len(), 1);
        let path = &scene.vehicles[0];
        assert_eq!(path.points.len(), path.times.len() * 3);
        assert_eq!(path.rope_force_n.len(), path.times.len());
        // Times count from each piece's start, and from take-off never go back.
        for k in 0..path.pieces.len() {
            let times = &path.times[path.piece_range(k)];
            assert!(times.first() == Some(&0.0) && times.windows(2).all(|w| w[0] <= w[1]));
        }
        let from_takeoff: Vec<f32> = (0..path.samples()).filter_map(|i| path.time(i)).collect();
        assert_eq!(from_takeoff.len(), path.samples());
        assert!(from_takeoff.windows(2).all(|w| w[0] <= w[1] + 1e-5));
        assert!((from_takeoff[from_takeoff.len() - 1] - path.duration_s).abs() < 1e-4);
        let msg = ServerMsg::Scene(scene);
        let frame = encode(&msg).unwrap();
        assert_eq!(frame[0], WIRE_VERSION);
        assert_eq!(decode::<ServerMsg>(&frame).unwrap(), msg);
    }

    #[test]
    fn decode_refuses_bad_frames() {
        assert_eq!(decode::<ClientMsg>(&[]), Err(WireError::Empty));
        assert_eq!(
            decode::<ClientMsg>(&[9, 0]),
            Err(WireError::Version { found: 9 })
        );
        assert!(matches!(
            decode::<ClientMsg>(&[WIRE_VERSION, 0xff, 0xff]),
            Err(WireError::Postcard(_))
        ));
    }

    #[test]
    fn client_messages_read_as_json_too() {
        let text = r#"{"Edit":{"seq":1,"base":"r","edit":{"DeleteBar":{"id":"b3"}}}}"#;
        let msg: ClientMsg = serde_json::from_str(text).unwrap();
        assert_eq!(
            msg,
            ClientMsg::Edit {
                seq: 1,
                base: "r".into(),
                edit: Edit::DeleteBar { id: "b3".into() }
            }
        );
        let frame = encode(&msg).unwrap();
        assert_eq!(decode::<ClientMsg>(&frame).unwrap(), msg);
    }

    /// A vehicle edit crosses the wire as the design's own vehicle, with or without the
    /// optional heading limit the design file leaves out when absent.
    #[test]
    fn an_added_vehicle_round_trips_through_the_wire() {
        let mut vehicle = design().vehicles[0].clone();
        for yaw_rate_max in [None, Some(1.5)] {
            vehicle.yaw_rate_max = yaw_rate_max;
            let msg = ClientMsg::Edit {
                seq: 7,
                base: "r".into(),
                edit: Edit::AddVehicle(vehicle.clone()),
            };
            assert_eq!(decode::<ClientMsg>(&encode(&msg).unwrap()).unwrap(), msg);
        }
    }

    /// A scene with one of everything, every number exact in f32.
    fn small_scene() -> Scene {
        use crate::design::LearningRecord;
        use crate::motion::trajectory::SegmentKind;
        use crate::output::scene::*;
        Scene {
            revision: "r1".into(),
            name: "n".into(),
            bars: vec![SceneBar {
                id: "b".into(),
                from: [0.0, 1.0, 2.0],
                to: [0.0, -1.0, 2.0],
                radius_m: 0.5,
            }],
            knots: vec![SceneKnot {
                id: "k".into(),
                kind: "munter-hitch".into(),
                bar: "b".into(),
                rope: Some("r".into()),
                plane: Some(ScenePlane {
                    origin: [0.0, 0.0, 2.0],
                    e_bar: [0.0, -1.0, 0.0],
                    e_ad: [1.0, 0.0, 0.0],
                    e_n: [0.0, 0.0, 1.0],
                }),
                points: Some([
                    [1.0, 0.0, 2.0],
                    [-1.0, 1.0, 2.0],
                    [-1.0, -1.0, 2.0],
                    [-1.0, 0.0, 2.0],
                ]),
                visits: vec!["S".into(), "N".into()],
                visit_points: vec![-1.0, 0.0, 2.0, 1.0, 0.0, 2.0],
                alpha: [0.25, 1.5, 2.0],
                learning: vec![LearningRecord {
                    length_error_m: 0.125,
                    lateral_error_m: -0.0625,
                    step: 1.0,
                    alpha_before: [0.0, 1.0, 1.0],
                    alpha_after: [0.25, 1.5, 2.0],
                }],
                ok: true,
            }],
            links: vec![SceneLink {
                id: "a->k".into(),
                rope: "r".into(),
                from: "a".into(),
                to: "k".into(),
                length_m: 6.0,
                chord_m: 5.5,
                catenary: Some(SceneCatenary {
                    points: vec![0.0, 0.0, 2.0, 5.5, 0.0, 2.0],
                    tension_from_n: 0.5,
                    tension_to_n: 0.75,
                    horizontal_tension_n: 0.25,
                    sag_m: 1.5,
                }),
                ok: false,
            }],
            ropes: vec![SceneRope {
                id: "r".into(),
                vehicle: "q".into(),
                start: "a".into(),
                knots: vec!["k".into()],
            }],
            vehicles: vec![ScenePath {
                id: "q".into(),
                duration_s: 2.0,
                times: vec![0.0, 2.0],
                points: vec![0.0, 0.0, 0.0, 1.0, 0.0, 2.0],
                pieces: vec![ScenePiece {
                    kind: SegmentKind::Cross,
                    t_start: 0.0,
                    t_end: 2.0,
                    first_sample: 0,
                    knot: Some("k".into()),
                    ok: true,
                }],
                rope_force_n: vec![0.5, 0.5],
            }],
            feasible: false,
            violations: vec![SceneViolation {
                code: "c".into(),
                message: "m".into(),
                vehicle: Some("q".into()),
                knot: None,
                link: Some("a->k".into()),
                t: Some(1.5),
            }],
        }
    }

    /// The bytes of fixed messages pin the wire format: changing a field, its order or its
    /// type changes them, and must come with a new [`WIRE_VERSION`] (and new bytes here),
    /// since an editor of the old version would misread the frames without noticing.
    #[test]
    fn golden_bytes_pin_the_wire_format() {
        let hex = |msg: &dyn Fn() -> Vec<u8>| {
            msg().iter().map(|b| format!("{b:02x}")).collect::<String>()
        };
        let scene = hex(&|| encode(&ServerMsg::Scene(small_scene())).unwrap());
        let edit = hex(&|| {
            encode(&ClientMsg::Edit {
                seq: 300,
                base: "r1".into(),
                edit: Edit::DeleteBar { id: "b".into() },
            })
            .unwrap()
        });
        assert_eq!(
            WIRE_VERSION, 6,
            "a new version: update the bytes below to its format"
        );
        assert_eq!(
            scene, SCENE_V6,
            "the scene's wire format changed: bump WIRE_VERSION"
        );
        assert_eq!(
            edit, EDIT_V6,
            "the edit's wire format changed: bump WIRE_VERSION"
        );
    }

    // Version 6 keeps version 5's bytes for these messages: what changed is what a path's
    // sample times count from (their piece's start) and how a patch sends a changed path.
    const SCENE_V6: &str = concat!(
        "0601027231016e010162000000000000803f0000004000000000000080bf000000400000003f01016b0c6d75",
        "6e7465722d686974636801620101720100000000000000000000004000000000000080bf000000000000803f",
        "000000000000000000000000000000000000803f010000803f0000000000000040000080bf0000803f000000",
        "40000080bf000080bf00000040000080bf0000000000000040020153014e06000080bf000000000000004000",
        "00803f00000000000000400000803e0000c03f0000004001000000000000c03f000000000000b0bf00000000",
        "0000f03f0000000000000000000000000000f03f000000000000f03f000000000000d03f000000000000f83f",
        "0000000000000040010104612d3e6b01720161016b0000c0400000b040010600000000000000000000004000",
        "00b04000000000000000400000003f0000403f0000803e0000c03f000101720171016101016b010171000000",
        "40020000000000000040060000000000000000000000000000803f0000000000000040010200000000000000",
        "400001016b01020000003f0000003f00010163016d010171000104612d3e6b010000c03f",
    );
    const EDIT_V6: &str = "0600ac02027231020162";
}
