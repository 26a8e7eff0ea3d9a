//! Scene patches: what changed between two scenes of a design, so that a viewer holding the
//! first gets only the entries that differ (see [`crate::output::wire`]).

use serde::{Deserialize, Serialize};

use crate::output::scene::{
    Scene, SceneBar, SceneKnot, SceneLink, ScenePath, ScenePiece, SceneRope, SceneViolation,
};

/// The changes from the scene of one revision to the scene of the next: what a viewer holding
/// the scene of `base` needs to hold the scene of `revision` ([`crate::output::wire::ServerMsg::Patch`]).
///
/// An edit usually changes a small part of a scene (the knots and links of one bar, the paths
/// of the vehicles that tie them), so a patch is a fraction of the whole scene's size. Each
/// list carries its new length and the entries that are new or differ from the base's entry
/// at the same index; a changed vehicle path, only its pieces and the samples of those that
/// changed more than in time ([`PathChange`]); the violations and the scalar fields are sent
/// whole.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenePatch {
    /// The revision of the scene this patch applies to.
    pub base: String,
    /// The revision of the scene it gives.
    pub revision: String,
    /// The design's name.
    pub name: String,
    /// Changes of [`Scene::bars`].
    pub bars: ListPatch<SceneBar>,
    /// Changes of [`Scene::knots`].
    pub knots: ListPatch<SceneKnot>,
    /// Changes of [`Scene::links`].
    pub links: ListPatch<SceneLink>,
    /// Changes of [`Scene::ropes`].
    pub ropes: ListPatch<SceneRope>,
    /// Changes of [`Scene::vehicles`].
    pub vehicles: ListPatch<PathChange>,
    /// True iff the plan has no violation.
    pub feasible: bool,
    /// Every violation, in plan order (few and small: sent whole).
    pub violations: Vec<SceneViolation>,
}

/// How one list of a [`Scene`] changes: its new length and every entry that is new or differs
/// from the base's entry at the same index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ListPatch<T> {
    /// The list's length after the patch; the base's entries past it are dropped.
    pub len: u64,
    /// `(index, entry)` of every changed or new entry, by increasing index.
    pub changed: Vec<(u64, T)>,
}

/// How one vehicle's path changes: sent whole, or as its new pieces with their samples, each
/// run of samples either new or kept from the base's path at the same index.
///
/// A one-bar edit re-flies the vehicles that tie the bar's knots: the pieces near the edit
/// change, and the later ones only start later. Their samples, timed from their piece's start
/// ([`ScenePath::times`]), are the same bit for bit, so they are kept, not sent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum PathChange {
    /// The whole new path (the vehicle is new, or nothing of its old samples is kept).
    Whole(ScenePath),
    /// The new path made of the base path's samples and new ones.
    Pieces {
        /// Total flight time (s).
        duration_s: f32,
        /// Every piece of the new path ([`ScenePath::pieces`]).
        pieces: Vec<ScenePiece>,
        /// The samples in order: runs kept from the base path or new.
        samples: Vec<Samples>,
    },
}

/// A run of a [`PathChange::Pieces`] path's samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Samples {
    /// `count` samples of the base path from index `first`, as they are there.
    Kept {
        /// Index of the first.
        first: u64,
        /// How many.
        count: u64,
    },
    /// New samples, as in [`ScenePath`]: times from their piece's start (s), points packed
    /// `x y z` (m) and the rope's pull (N).
    New {
        /// Times (s).
        times: Vec<f32>,
        /// Points (m), three per time.
        points: Vec<f32>,
        /// Rope pull (N), one per time.
        rope_force_n: Vec<f32>,
    },
}

impl PathChange {
    /// How `new` differs from `old` (the path at the same index of the base scene, if any):
    /// each piece's samples are kept where the base's piece at the same index has the same,
    /// bit for bit. Cost: O(samples of both).
    fn between(old: Option<&ScenePath>, new: &ScenePath) -> PathChange {
        // A path whose lists disagree in length (not one the scene builds) goes whole.
        let whole = |p: &ScenePath| {
            p.points.len() == 3 * p.times.len() && p.rope_force_n.len() == p.times.len()
        };
        let Some(old) = old.filter(|o| o.id == new.id && whole(o) && whole(new)) else {
            return PathChange::Whole(new.clone());
        };
        let mut samples: Vec<Samples> = Vec::new();
        let mut kept_any = false;
        for k in 0..new.pieces.len() {
            let (a, b) = (new.piece_range(k), old.piece_range(k));
            let fresh = new.samples_in(a.clone()).unwrap_or_default();
            if a.len() == b.len() && old.samples_in(b.clone()) == Some(fresh) {
                kept_any = true;
                match samples.last_mut() {
                    Some(Samples::Kept { first, count }) if *first + *count == b.start as u64 => {
                        *count += b.len() as u64;
                    }
                    _ => samples.push(Samples::Kept {
                        first: b.start as u64,
                        count: b.len() as u64,
                    }),
                }
            } else {
                let [times, points, forces] = fresh;
                match samples.last_mut() {
                    Some(Samples::New {
                        times: t,
                        points: p,
                        rope_force_n: f,
                    }) => {
                        t.extend_from_slice(times);
                        p.extend_from_slice(points);
                        f.extend_from_slice(forces);
                    }
                    _ => samples.push(Samples::New {
                        times: times.to_vec(),
                        points: points.to_vec(),
                        rope_force_n: forces.to_vec(),
                    }),
                }
            }
        }
        // Samples before the first piece or a path whose pieces do not cover its samples:
        // sent whole.
        let covered = new.pieces.first().is_some_and(|p| p.first_sample == 0);
        if !kept_any || !covered {
            return PathChange::Whole(new.clone());
        }
        PathChange::Pieces {
            duration_s: new.duration_s,
            pieces: new.pieces.clone(),
            samples,
        }
    }

    /// The new path, from `base` (the path at the same index of the base scene, if any).
    /// `index` names the path in errors: a kept run outside the base path, or a change by
    /// pieces with no base path, is refused.
    fn apply(self, base: Option<&ScenePath>, index: u64) -> Result<ScenePath, PatchError> {
        let (duration_s, pieces, runs) = match self {
            PathChange::Whole(path) => return Ok(path),
            PathChange::Pieces {
                duration_s,
                pieces,
                samples,
            } => (duration_s, pieces, samples),
        };
        let base = base.ok_or(PatchError::NoBase { index })?;
        let mut path = ScenePath {
            id: base.id.clone(),
            duration_s,
            times: Vec::new(),
            points: Vec::new(),
            pieces,
            rope_force_n: Vec::new(),
        };
        for run in runs {
            match run {
                Samples::Kept { first, count } => {
                    let [times, points, forces] = usize::try_from(first)
                        .ok()
                        .zip(usize::try_from(count).ok())
                        .and_then(|(a, n)| base.samples_in(a..a.checked_add(n)?))
                        .ok_or(PatchError::KeptOutside {
                            index,
                            first,
                            count,
                        })?;
                    path.times.extend_from_slice(times);
                    path.points.extend_from_slice(points);
                    path.rope_force_n.extend_from_slice(forces);
                }
                Samples::New {
                    times,
                    points,
                    rope_force_n,
                } => {
                    path.times.extend(times);
                    path.points.extend(points);
                    path.rope_force_n.extend(rope_force_n);
                }
            }
        }
        Ok(path)
    }
}

impl ListPatch<PathChange> {
    /// These changes as whole paths, made from the paths of `base` they refer to.
    fn resolve(self, base: &[ScenePath]) -> Result<ListPatch<ScenePath>, PatchError> {
        let changed = self
            .changed
            .into_iter()
            .map(|(index, change)| {
                let old = usize::try_from(index).ok().and_then(|i| base.get(i));
                Ok((index, change.apply(old, index)?))
            })
            .collect::<Result<_, PatchError>>()?;
        Ok(ListPatch {
            len: self.len,
            changed,
        })
    }
}

/// Why a [`ScenePatch`] cannot be applied to a scene.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PatchError {
    /// The patch is made against another revision than the scene's.
    #[error("the patch applies to revision {base}, not to the scene of revision {held}")]
    Base {
        /// The revision the patch applies to.
        base: String,
        /// The revision of the scene it was applied to.
        held: String,
    },
    /// An entry's index is not below the list's new length.
    #[error("{list}[{index}] is out of range: the list has {len} entries after the patch")]
    OutOfRange {
        /// The list (`bars`, `knots`, …).
        list: &'static str,
        /// The entry's index.
        index: u64,
        /// The list's new length.
        len: u64,
    },
    /// A vehicle path changed by pieces has no path at its index in the base scene.
    #[error("vehicles[{index}] is changed by pieces, but the base scene has no path there")]
    NoBase {
        /// The path's index.
        index: u64,
    },
    /// A kept run of samples lies outside the base path.
    #[error("vehicles[{index}] keeps {count} samples from {first}, past the base path's end")]
    KeptOutside {
        /// The path's index.
        index: u64,
        /// The run's first sample.
        first: u64,
        /// Its length.
        count: u64,
    },
    /// The list grows but the patch lacks some of its new entries.
    #[error("the patch makes {list} {len} entries long but does not hold every new entry")]
    Incomplete {
        /// The list (`bars`, `knots`, …).
        list: &'static str,
        /// The list's new length.
        len: u64,
    },
}

impl ScenePatch {
    /// The changes from `old` to `new`; entries are compared with `==`, index by index.
    ///
    /// Cost: linear in the size of both scenes, plus a copy of the changed entries.
    pub fn between(old: &Scene, new: &Scene) -> ScenePatch {
        ScenePatch {
            base: old.revision.clone(),
            revision: new.revision.clone(),
            name: new.name.clone(),
            bars: ListPatch::between(&old.bars, &new.bars),
            knots: ListPatch::between(&old.knots, &new.knots),
            links: ListPatch::between(&old.links, &new.links),
            ropes: ListPatch::between(&old.ropes, &new.ropes),
            vehicles: ListPatch::diff(&old.vehicles, &new.vehicles, PathChange::between),
            feasible: new.feasible,
            violations: new.violations.clone(),
        }
    }

    /// The scene this patch gives from `base`, which must be the scene of revision
    /// [`ScenePatch::base`]; a patch that does not fit is refused, never half applied.
    ///
    /// Cost: a copy of `base`'s unchanged entries and of the patch's entries.
    pub fn apply(&self, base: &Scene) -> Result<Scene, PatchError> {
        let mut scene = base.clone();
        self.clone().apply_to(&mut scene)?;
        Ok(scene)
    }

    /// Turns `scene`, which must be the scene of revision [`ScenePatch::base`], into the
    /// scene this patch gives, moving the patch's entries in: [`ScenePatch::apply`] without
    /// copying the unchanged entries. A patch that does not fit is refused and `scene` left
    /// as it was. Cost: O(changed entries + list lengths).
    pub fn apply_to(self, scene: &mut Scene) -> Result<(), PatchError> {
        if scene.revision != self.base {
            return Err(PatchError::Base {
                base: self.base,
                held: scene.revision.clone(),
            });
        }
        let vehicles = self.vehicles.resolve(&scene.vehicles)?;
        let lens = (
            self.bars.fits("bars", scene.bars.len())?,
            self.knots.fits("knots", scene.knots.len())?,
            self.links.fits("links", scene.links.len())?,
            self.ropes.fits("ropes", scene.ropes.len())?,
            vehicles.fits("vehicles", scene.vehicles.len())?,
        );
        self.bars.move_into(&mut scene.bars, lens.0);
        self.knots.move_into(&mut scene.knots, lens.1);
        self.links.move_into(&mut scene.links, lens.2);
        self.ropes.move_into(&mut scene.ropes, lens.3);
        vehicles.move_into(&mut scene.vehicles, lens.4);
        scene.revision = self.revision;
        scene.name = self.name;
        scene.feasible = self.feasible;
        scene.violations = self.violations;
        Ok(())
    }
}

impl<T> ListPatch<T> {
    /// The changes from the list `old` to `new`: for every entry of `new` that is new or
    /// differs from `old`'s at its index, `change` of the old entry there (if any) and it.
    fn diff<S: PartialEq>(
        old: &[S],
        new: &[S],
        change: impl Fn(Option<&S>, &S) -> T,
    ) -> ListPatch<T> {
        // `usize` is at most 64 bits wide on every target: the casts are exact.
        ListPatch {
            len: new.len() as u64,
            changed: new
                .iter()
                .enumerate()
                .filter(|&(i, entry)| old.get(i) != Some(entry))
                .map(|(i, entry)| (i as u64, change(old.get(i), entry)))
                .collect(),
        }
    }
}

impl<T: Clone + PartialEq> ListPatch<T> {
    /// The changes from `old` to `new`: the new and changed entries, whole.
    fn between(old: &[T], new: &[T]) -> ListPatch<T> {
        ListPatch::diff(old, new, |_, entry| entry.clone())
    }

    /// The new length if these changes fit a list of `old_len` entries: every index within
    /// the new length, every entry past the old end given. `list` names the list in errors.
    fn fits(&self, list: &'static str, old_len: usize) -> Result<usize, PatchError> {
        let incomplete = || PatchError::Incomplete {
            list,
            len: self.len,
        };
        // Every entry past the base's end must be in the patch: this also bounds what is
        // allocated by the size of the patch, whatever length it claims.
        let len = usize::try_from(self.len)
            .ok()
            .filter(|&len| len <= old_len.saturating_add(self.changed.len()))
            .ok_or_else(incomplete)?;
        let mut given = vec![false; len.saturating_sub(old_len)];
        for (index, _) in &self.changed {
            let i = usize::try_from(*index).ok().filter(|&i| i < len).ok_or(
                PatchError::OutOfRange {
                    list,
                    index: *index,
                    len: self.len,
                },
            )?;
            if let Some(g) = i.checked_sub(old_len).and_then(|j| given.get_mut(j)) {
                *g = true;
            }
        }
        given
            .iter()
            .all(|&g| g)
            .then_some(len)
            .ok_or_else(incomplete)
    }

    /// Moves these changes into `list`, whose new length `len` they were checked to fit
    /// (see [`Self::fits`]).
    fn move_into(self, list: &mut Vec<T>, len: usize) {
        list.truncate(len);
        let mut past: Vec<Option<T>> = Vec::new();
        past.resize_with(len - list.len(), || None);
        let old_len = list.len();
        for (index, entry) in self.changed {
            let Ok(i) = usize::try_from(index) else {
                continue;
            };
            match (
                list.get_mut(i),
                i.checked_sub(old_len).and_then(|j| past.get_mut(j)),
            ) {
                (Some(slot), _) | (None, Some(Some(slot))) => *slot = entry,
                (None, Some(slot)) => *slot = Some(entry),
                (None, None) => {}
            }
        }
        list.extend(past.into_iter().flatten());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Design;
    use crate::fixtures::canopy;
    use crate::output::scene::*;
    use crate::output::wire::{ServerMsg, decode, encode};

    /// The scene of `d` planned, at revision `revision`.
    fn planned(d: &Design, revision: &str) -> Scene {
        Scene::build(revision, d, &crate::plan(d).unwrap())
    }

    /// Makes `list` `len` entries long (new entries copy earlier ones, so they equal some
    /// other index's entry) and changes the entries at `changes` (modulo the length) with
    /// `change`.
    fn reshape<T: Clone>(list: &mut Vec<T>, len: usize, changes: &[usize], change: fn(&mut T)) {
        let source = list.clone();
        if source.is_empty() {
            return;
        }
        *list = (0..len).map(|i| source[i % source.len()].clone()).collect();
        for &c in changes {
            if !list.is_empty() {
                let i = c % list.len();
                change(&mut list[i]);
            }
        }
    }

    /// How one scene differs from a real one: per list (bars, knots, links, ropes, vehicles,
    /// violations), a new length and the indices of the entries changed.
    type Shape = [(usize, Vec<usize>); 6];

    fn reshaped(base: &Scene, tag: &str, shape: &Shape, flip: bool) -> Scene {
        let mut s = base.clone();
        s.revision = format!("{}-{tag}", base.revision);
        if flip {
            s.name.push('!');
            s.feasible = !s.feasible;
        }
        let [bars, knots, links, ropes, vehicles, violations] = shape;
        reshape(&mut s.bars, bars.0, &bars.1, |b| b.radius_m += 0.01);
        reshape(&mut s.knots, knots.0, &knots.1, |k| k.ok = !k.ok);
        reshape(&mut s.links, links.0, &links.1, |l| l.length_m += 0.5);
        reshape(&mut s.ropes, ropes.0, &ropes.1, |r| {
            r.knots.push("x".into())
        });
        reshape(&mut s.vehicles, vehicles.0, &vehicles.1, |v| {
            v.times.push(v.duration_s);
            v.points.extend([0.0; 3]);
        });
        let violation = SceneViolation {
            code: "c".into(),
            message: "m".into(),
            vehicle: None,
            knot: Some("k".into()),
            link: None,
            t: Some(1.5),
        };
        s.violations = vec![violation; violations.0];
        reshape(&mut s.violations, violations.0, &violations.1, |v| {
            v.t = v.t.map(|t| t + 1.0)
        });
        s
    }

    fn shape() -> impl proptest::strategy::Strategy<Value = Shape> {
        let list = || (0usize..12, proptest::collection::vec(0usize..64, 0..4));
        [list(), list(), list(), list(), list(), list()]
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]

        /// Lists growing, shrinking and changing in place, both ways.
        #[test]
        fn a_patch_gives_the_new_scene(
            from in shape(),
            to in shape(),
            flip in proptest::prelude::any::<bool>(),
        ) {
            let base = planned(&canopy(), "r");
            let a = reshaped(&base, "a", &from, false);
            let b = reshaped(&base, "b", &to, flip);
            let patch = ScenePatch::between(&a, &b);
            proptest::prop_assert_eq!(patch.apply(&a), Ok(b.clone()));
            let back = ScenePatch::between(&b, &a);
            proptest::prop_assert_eq!(back.apply(&b), Ok(a.clone()));
            // Through the wire too.
            let frame = encode(&ServerMsg::Patch(patch.clone())).unwrap();
            proptest::prop_assert_eq!(decode::<ServerMsg>(&frame), Ok(ServerMsg::Patch(patch)));
        }
    }

    #[test]
    fn a_patch_between_equal_scenes_holds_no_entry() {
        let a = planned(&canopy(), "r");
        let mut b = a.clone();
        b.revision = "r2".into();
        let patch = ScenePatch::between(&a, &b);
        let lists = [
            patch.bars.changed.len(),
            patch.knots.changed.len(),
            patch.links.changed.len(),
            patch.ropes.changed.len(),
            patch.vehicles.changed.len(),
        ];
        assert_eq!(lists, [0; 5]);
        assert_eq!(patch.apply(&a), Ok(b));
        // Emptied and refilled.
        let empty = Scene {
            bars: vec![],
            knots: vec![],
            links: vec![],
            ropes: vec![],
            vehicles: vec![],
            violations: vec![],
            ..a.clone()
        };
        assert_eq!(ScenePatch::between(&a, &empty).apply(&a), Ok(empty.clone()));
        assert_eq!(ScenePatch::between(&empty, &a).apply(&empty), Ok(a));
    }

    /// A path whose later pieces only start later goes by pieces, their samples kept, and
    /// gives the new path exactly; a change by pieces that does not fit its base is refused.
    #[test]
    fn a_path_moved_in_time_keeps_its_samples() {
        let a = planned(&canopy(), "r1");
        let mut b = a.clone();
        b.revision = "r2".into();
        let path = &mut b.vehicles[0];
        // The second piece on changes its samples, and every piece after it starts later.
        let second = path.piece_range(1);
        for x in path
            .points
            .get_mut(3 * second.start..3 * second.end)
            .unwrap()
        {
            *x += 0.25;
        }
        for p in path.pieces.iter_mut().skip(1) {
            p.t_start += 0.5;
            p.t_end += 0.5;
        }
        path.duration_s += 0.5;
        let patch = ScenePatch::between(&a, &b);
        let (index, change) = &patch.vehicles.changed[0];
        assert_eq!(*index, 0);
        let PathChange::Pieces { samples, .. } = change else {
            panic!("sent whole: {change:?}");
        };
        let n = b.vehicles[0].samples() as u64;
        let (first, second_len) = (a.vehicles[0].piece_range(0).len() as u64, second.len());
        assert_eq!(
            samples,
            &[
                Samples::Kept {
                    first: 0,
                    count: first
                },
                Samples::New {
                    times: b.vehicles[0].times[second.clone()].to_vec(),
                    points: b.vehicles[0].points[3 * second.start..3 * second.end].to_vec(),
                    rope_force_n: b.vehicles[0].rope_force_n[second.clone()].to_vec(),
                },
                Samples::Kept {
                    first: first + second_len as u64,
                    count: n - first - second_len as u64
                },
            ]
        );
        assert_eq!(patch.apply(&a), Ok(b.clone()));
        // Kept samples past the base path's end, and a change by pieces of a path the base
        // does not have.
        let mut past = patch.clone();
        if let Some((_, PathChange::Pieces { samples, .. })) = past.vehicles.changed.first_mut() {
            samples.push(Samples::Kept { first: n, count: 1 });
        }
        assert_eq!(
            past.apply(&a),
            Err(PatchError::KeptOutside {
                index: 0,
                first: n,
                count: 1
            })
        );
        let mut missing = patch.clone();
        missing.vehicles.changed[0].0 = a.vehicles.len() as u64;
        missing.vehicles.len = a.vehicles.len() as u64 + 1;
        assert_eq!(
            missing.apply(&a),
            Err(PatchError::NoBase {
                index: a.vehicles.len() as u64
            })
        );
    }

    #[test]
    fn a_patch_that_does_not_fit_is_refused() {
        let a = planned(&canopy(), "r1");
        let mut b = a.clone();
        b.revision = "r2".into();
        b.knots[2].ok = !b.knots[2].ok;
        let patch = ScenePatch::between(&a, &b);
        assert_eq!(
            patch.apply(&b),
            Err(PatchError::Base {
                base: "r1".into(),
                held: "r2".into()
            })
        );
        let mut far = patch.clone();
        far.knots.changed[0].0 = u64::MAX;
        assert!(matches!(
            far.apply(&a),
            Err(PatchError::OutOfRange {
                list: "knots",
                index: u64::MAX,
                ..
            })
        ));
        let mut past = patch.clone();
        past.knots.changed[0].0 = past.knots.len;
        assert!(matches!(
            past.apply(&a),
            Err(PatchError::OutOfRange { list: "knots", .. })
        ));
        // A length the entries do not fill, however large.
        for len in [a.knots.len() as u64 + 2, u64::MAX] {
            let mut long = patch.clone();
            long.knots.len = len;
            assert_eq!(
                long.apply(&a),
                Err(PatchError::Incomplete { list: "knots", len })
            );
        }
        // Growing by one entry with some other index changed instead.
        let mut gap = patch.clone();
        gap.knots.len += 1;
        assert!(matches!(gap.apply(&a), Err(PatchError::Incomplete { .. })));
        // Refused in place: nothing of the scene changes, not even the lists that fit.
        let mut late = patch.clone();
        late.vehicles.len = u64::MAX;
        let mut held = a.clone();
        assert!(late.apply_to(&mut held).is_err());
        assert_eq!(held, a);
        patch.apply_to(&mut held).expect("the patch fits");
        assert_eq!(held, b);
    }
}
