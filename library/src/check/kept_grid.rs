//! Obstacles (bars, the links' ropes) as pieces in a hash grid, indexed owner by owner so that
//! the grid can be kept from one plan to the next: after an edit only the owners that moved
//! are indexed again, and the grid knows which cells that changed.

use std::ops::Range;

use nalgebra::Point3;
use rustc_hash::FxHashSet;

use super::grid::{Capsule, Cover, Grid, for_cells};

/// Polylines of capsules (one per owner: a bar's axis, a link's rope) in a [`Grid`] whose
/// cells reach `reach` metres around them, with the cells the last indexing changed.
pub(crate) struct KeptGrid {
    pub(crate) grid: Grid,
    reach: f64,
    /// What is indexed of each owner.
    owners: Vec<Indexed>,
    /// The generation the next polyline indexed gets.
    next: u64,
    /// How many times it was indexed.
    epoch: u64,
    /// The cells whose lists the last indexing changed; `None` when it changed the whole grid
    /// (or pieces listed apart from the cells).
    changed: Option<FxHashSet<[i64; 3]>>,
}

/// One owner's indexed polyline (m) and radius (m), the grid indices of its pieces, and its
/// generation.
#[derive(Default)]
struct Indexed {
    points: Vec<[f64; 3]>,
    radius: f64,
    ids: Range<u32>,
    /// Numbers the polylines indexed: one generation, one polyline, over all the grids laid
    /// out from this one (see [`KeptGrid::laid_out`]).
    generation: u64,
}

impl KeptGrid {
    /// An empty grid of cells `cell` (m) for queries up to `reach` (m).
    pub(crate) fn new(cell: f64, reach: f64) -> KeptGrid {
        KeptGrid {
            grid: Grid::new(cell),
            reach,
            owners: Vec::new(),
            next: 0,
            epoch: 0,
            changed: None,
        }
    }

    /// This grid if it is laid out for cells `cell` and reach `reach` (m), else an empty
    /// one for them whose generations and epochs follow this one's.
    pub(crate) fn laid_out(self, cell: f64, reach: f64) -> KeptGrid {
        if self.grid.cell.to_bits() == cell.to_bits() && self.reach.to_bits() == reach.to_bits() {
            return self;
        }
        KeptGrid {
            next: self.next,
            epoch: self.epoch,
            ..KeptGrid::new(cell, reach)
        }
    }

    /// How many owners are indexed: their indices are below it.
    pub(crate) fn owners(&self) -> usize {
        self.owners.len()
    }

    /// The generation of owner `owner`'s polyline: equal generations of one grid (and of
    /// those laid out from it) are equal polylines of equal radii.
    pub(crate) fn generation(&self, owner: usize) -> Option<u64> {
        self.owners.get(owner).map(|l| l.generation)
    }

    /// How many times it was indexed (see [`Self::index`]).
    pub(crate) fn epoch(&self) -> u64 {
        self.epoch
    }

    /// Whether the last indexing changed what some cell of `cells` lists (or may have).
    /// Cost: O(the fewer of the cells changed and `cells`).
    pub(crate) fn changed_any(&self, cells: &FxHashSet<[i64; 3]>) -> bool {
        match &self.changed {
            None => true,
            Some(changed) if changed.len() <= cells.len() => {
                changed.iter().any(|c| cells.contains(c))
            }
            Some(changed) => cells.iter().any(|c| changed.contains(c)),
        }
    }

    /// Indexes the polylines `items` (m) with their radii (m), one per owner in owner order
    /// (an empty one for an owner without pieces): an owner whose polyline and radius are
    /// the ones indexed before, bit for bit, is kept; others are removed and added again,
    /// and owners past the end removed. When more pieces were removed than are held, the grid
    /// is built again from scratch. Notes the cells it changed, and counts an epoch.
    ///
    /// Queries give the same results as on a grid built from scratch (they do not depend on
    /// the order pieces were added in). Cost: O(points) to compare, plus O(cells covered) per
    /// piece indexed again.
    pub(crate) fn index<'a>(
        &mut self,
        items: impl ExactSizeIterator<Item = (&'a [[f64; 3]], f64)>,
    ) {
        let n = items.len();
        self.epoch += 1;
        let first = self.owners.is_empty() && self.grid.len() == 0;
        self.changed = (!first).then(FxHashSet::default);
        for (owner, (points, radius)) in items.enumerate() {
            if self.owners.len() <= owner {
                self.owners.push(Indexed::default());
            }
            let Some(old) = self.owners.get(owner) else {
                continue;
            };
            let same = old.radius.to_bits() == radius.to_bits()
                && old.points.len() == points.len()
                && old
                    .points
                    .iter()
                    .flatten()
                    .zip(points.iter().flatten())
                    .all(|(a, b)| a.to_bits() == b.to_bits());
            if !same {
                self.remove(owner);
                let ids = self.add(owner, points, radius);
                let generation = self.next;
                self.next += 1;
                if let Some(slot) = self.owners.get_mut(owner) {
                    *slot = Indexed {
                        points: points.to_vec(),
                        radius,
                        ids,
                        generation,
                    };
                }
            }
        }
        for owner in n..self.owners.len() {
            self.remove(owner);
        }
        self.owners.truncate(n);
        if self.grid.len() - self.grid.live() > self.grid.live() {
            self.rebuild();
        }
    }

    /// Adds owner `owner`'s polyline `points` as pieces of `radius`; returns their indices.
    fn add(&mut self, owner: usize, points: &[[f64; 3]], radius: f64) -> Range<u32> {
        let first = self.grid.len() as u32;
        for w in points.windows(2) {
            if let [a, b] = w {
                let c = Capsule {
                    a: Point3::from(*a),
                    b: Point3::from(*b),
                    radius,
                    owner,
                };
                let cover = self.grid.insert(c, self.reach);
                self.note(cover);
            }
        }
        first..self.grid.len() as u32
    }

    /// Removes owner `owner`'s pieces from the grid.
    fn remove(&mut self, owner: usize) {
        let Some(old) = self.owners.get_mut(owner) else {
            return;
        };
        let ids = std::mem::take(&mut old.ids);
        old.points.clear();
        for id in ids {
            if let Some(cover) = self.grid.remove(id, self.reach) {
                self.note(cover);
            }
        }
    }

    /// Notes the cells `cover` whose lists adding or removing a capsule changed.
    fn note(&mut self, cover: Cover) {
        let Some(changed) = self.changed.as_mut() else {
            return;
        };
        match cover {
            Cover::Cells(range) => for_cells(range, |key| {
                changed.insert(key);
            }),
            Cover::All | Cover::Nothing => self.changed = None,
        }
    }

    /// Builds the grid again from the owners' polylines, in owner order: what the cells list
    /// is unchanged.
    fn rebuild(&mut self) {
        self.grid = Grid::new(self.grid.cell);
        let changed = self.changed.take();
        let owners = std::mem::take(&mut self.owners);
        self.owners = owners
            .into_iter()
            .enumerate()
            .map(|(owner, l)| Indexed {
                ids: self.add(owner, &l.points, l.radius),
                ..l
            })
            .collect();
        self.changed = changed;
    }
}

impl std::fmt::Debug for KeptGrid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("KeptGrid")
            .field("owners", &self.owners.len())
            .field("pieces", &self.grid.live())
            .field("reach", &self.reach)
            .field("epoch", &self.epoch)
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// The pieces near a box, as (owner, ends' bits), sorted: what queries see.
    fn near(g: &KeptGrid, lo: [f64; 3], hi: [f64; 3]) -> Vec<(usize, [u64; 6])> {
        let mut ids = Vec::new();
        g.grid
            .in_box(&Vector3::from(lo), &Vector3::from(hi), &mut ids);
        let mut out: Vec<_> = ids
            .iter()
            .filter_map(|&i| g.grid.item(i))
            .map(|c| {
                let e = [c.a.x, c.a.y, c.a.z, c.b.x, c.b.y, c.b.z];
                (c.owner, e.map(f64::to_bits))
            })
            .collect();
        out.sort_unstable();
        out
    }

    fn line(x: f64, n: usize) -> Vec<[f64; 3]> {
        (0..n).map(|i| [x, 0.3 * i as f64, 1.0]).collect()
    }

    fn index(g: &mut KeptGrid, lines: &[Vec<[f64; 3]>]) {
        g.index(lines.iter().map(|l| (l.as_slice(), 0.0)));
    }

    /// A grid indexed again after polylines moved, appeared and went holds what a grid built
    /// from scratch for the last ones holds, cell by cell.
    #[test]
    fn reindexing_matches_a_grid_built_from_scratch() {
        let mut kept = KeptGrid::new(1.2, 0.3);
        index(&mut kept, &[line(0.0, 8), line(1.0, 8), line(2.0, 8)]);
        // Owner 1 moves, 3 appears; then 2 goes; then 1 moves back several times, which
        // removes more pieces than are held and so rebuilds.
        let second = [line(0.0, 8), line(1.5, 5), line(2.0, 8), line(4.0, 3)];
        index(&mut kept, &second);
        index(&mut kept, &[line(0.0, 8), line(1.5, 5)]);
        for k in 0..6 {
            index(
                &mut kept,
                &[line(0.0, 8), line(1.0 + 0.1 * f64::from(k), 5)],
            );
        }
        let last = [line(0.0, 8), line(1.5, 5)];
        index(&mut kept, &last);
        let mut fresh = KeptGrid::new(1.2, 0.3);
        index(&mut fresh, &last);
        assert_eq!(kept.grid.live(), fresh.grid.live());
        assert_eq!(fresh.grid.live(), 7 + 4);
        for x in -2..8 {
            for y in -2..6 {
                let lo = [0.5 * f64::from(x), 0.5 * f64::from(y), 0.9];
                let hi = [lo[0] + 0.4, lo[1] + 0.4, 1.1];
                assert_eq!(near(&kept, lo, hi), near(&fresh, lo, hi), "box at {lo:?}");
            }
        }
        let everywhere = near(&kept, [-10.0; 3], [10.0; 3]);
        assert_eq!(everywhere.len(), 11);
        assert!(everywhere.iter().all(|(owner, _)| *owner < 2));
    }

    /// The cells an indexing changed are those the moved polylines covered, before or after,
    /// and no other; kept polylines keep their generations.
    #[test]
    fn an_indexing_notes_the_cells_it_changed() {
        let mut g = KeptGrid::new(1.0, 0.1);
        let far = vec![[10.5, 10.5, 0.5], [10.6, 10.5, 0.5]];
        index(
            &mut g,
            &[far.clone(), vec![[0.5, 0.5, 0.5], [0.6, 0.5, 0.5]]],
        );
        assert_eq!(g.epoch(), 1);
        let (far_gen, moved_gen) = (g.generation(0), g.generation(1));
        index(
            &mut g,
            &[far.clone(), vec![[3.5, 0.5, 0.5], [3.6, 0.5, 0.5]]],
        );
        assert_eq!(g.epoch(), 2);
        assert_eq!(g.generation(0), far_gen);
        assert_ne!(g.generation(1), moved_gen);
        let cells = |keys: &[[i64; 3]]| keys.iter().copied().collect::<FxHashSet<_>>();
        assert!(g.changed_any(&cells(&[[0, 0, 0]])), "where it was");
        assert!(
            g.changed_any(&cells(&[[3, 0, 0], [7, 7, 7]])),
            "where it is"
        );
        assert!(!g.changed_any(&cells(&[[10, 10, 0], [1, 0, 0], [2, 0, 0]])));
        // Indexing the same again changes nothing.
        index(&mut g, &[far, vec![[3.5, 0.5, 0.5], [3.6, 0.5, 0.5]]]);
        assert!(!g.changed_any(&cells(&[[0, 0, 0], [3, 0, 0]])));
    }
}
