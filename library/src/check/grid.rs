//! Straight obstacle pieces (bar axes, pieces of rope) and a uniform hash grid of them, for the
//! clearance queries of flown paths and of the ropes' shapes.

use nalgebra::{Point3, Vector3};
use rustc_hash::FxHashMap;

/// A straight obstacle piece: a bar axis or a piece of laid rope.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Capsule {
    pub(crate) a: Point3<f64>,
    pub(crate) b: Point3<f64>,
    pub(crate) radius: f64,
    /// Index of the bar or link.
    pub(crate) owner: usize,
}

impl Capsule {
    /// Whether the capsule's bounding box comes within `gap` (m) of the box `[lo, hi]`: a
    /// cheap necessary condition for some point of the box to be within `gap` of the capsule.
    pub(crate) fn near_box(&self, lo: &Vector3<f64>, hi: &Vector3<f64>, gap: f64) -> bool {
        let grow = self.radius + gap;
        let (clo, chi) = (
            self.a.coords.inf(&self.b.coords),
            self.a.coords.sup(&self.b.coords),
        );
        (0..3).all(|i| clo[i] - grow <= hi[i] && lo[i] - grow <= chi[i])
    }

    /// Distance from the segment `[p, q]` to the capsule's surface (m; negative where they
    /// cross), from the closest points of the two segments (see [`Self::closest_points`]).
    /// Cost: a few dozen flops.
    pub(crate) fn segment_distance(&self, p: &Point3<f64>, q: &Point3<f64>) -> f64 {
        let (x, y) = self.closest_points(p, q);
        (x - y).norm() - self.radius
    }

    /// The closest points of the segment `[p, q]` and the capsule's axis: the first on
    /// `[p, q]`, the second on the axis (see [`closest_params`]). Cost: a few dozen flops.
    pub(crate) fn closest_points(
        &self,
        p: &Point3<f64>,
        q: &Point3<f64>,
    ) -> (Point3<f64>, Point3<f64>) {
        let (s, t) = closest_params(&p.coords, &q.coords, &self.a.coords, &self.b.coords);
        (p + (q - p) * s, self.a + (self.b - self.a) * t)
    }

    /// Distance from `p` to the capsule's surface (m; negative inside).
    pub(crate) fn distance(&self, p: &Point3<f64>) -> f64 {
        let ab = self.b - self.a;
        let len2 = ab.norm_squared();
        let s = if len2 > 0.0 {
            ((p - self.a).dot(&ab) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (p - (self.a + ab * s)).norm() - self.radius
    }
}

/// The parameters `(s, t)`, each in `[0, 1]`, of the closest points `p + s (q − p)` and
/// `a + t (b − a)` of the segments `[p, q]` and `[a, b]` (Ericson, *Real-Time Collision
/// Detection*, §5.1.9); a degenerate segment is its first point. Cost: a few dozen flops.
pub(crate) fn closest_params(
    p: &Vector3<f64>,
    q: &Vector3<f64>,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
) -> (f64, f64) {
    let (d1, d2, r) = (q - p, b - a, p - a);
    let (aa, e, f) = (d1.norm_squared(), d2.norm_squared(), d2.dot(&r));
    let eps = 1e-18;
    if aa <= eps && e <= eps {
        return (0.0, 0.0);
    }
    if aa <= eps {
        return (0.0, (f / e).clamp(0.0, 1.0));
    }
    let c = d1.dot(&r);
    if e <= eps {
        return ((-c / aa).clamp(0.0, 1.0), 0.0);
    }
    let bb = d1.dot(&d2);
    let denom = aa * e - bb * bb;
    let s = if denom > eps * aa * e {
        ((bb * f - c * e) / denom).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let t = (bb * s + f) / e;
    if t < 0.0 {
        ((-c / aa).clamp(0.0, 1.0), 0.0)
    } else if t > 1.0 {
        (((bb - c) / aa).clamp(0.0, 1.0), 1.0)
    } else {
        (s, t)
    }
}

/// A uniform hash grid of capsules for near-neighbour queries.
pub(crate) struct Grid {
    pub(crate) cell: f64,
    pub(crate) cells: FxHashMap<[i64; 3], Vec<u32>>,
    /// Capsules too large to register cell by cell.
    pub(crate) large: Vec<u32>,
    /// The capsules by index; `None` where one was removed.
    items: Vec<Option<Capsule>>,
    /// How many were removed.
    removed: usize,
}

impl Grid {
    pub(crate) fn new(cell: f64) -> Grid {
        Grid {
            cell,
            cells: FxHashMap::default(),
            large: Vec::new(),
            items: Vec::new(),
            removed: 0,
        }
    }

    fn key(&self, p: &Vector3<f64>) -> [i64; 3] {
        [p.x, p.y, p.z].map(|x| (x / self.cell).floor() as i64)
    }

    /// Adds a capsule, registered in every cell within `reach` of it; one spanning more than
    /// [`MAX_CELLS`] cells goes to a list that every query scans. Returns the cells it is
    /// registered in.
    pub(crate) fn insert(&mut self, c: Capsule, reach: f64) -> Cover {
        let id = self.items.len() as u32;
        self.items.push(Some(c));
        let cover = self.cover_of(&c, reach);
        match cover {
            Cover::Cells(range) => {
                for_cells(range, |key| self.cells.entry(key).or_default().push(id))
            }
            Cover::All | Cover::Nothing => self.large.push(id),
        }
        cover
    }

    /// Removes capsule `id`, inserted with `reach`, from every cell it is registered in; its
    /// index is not reused. Returns the cells it was registered in, `None` if there was no
    /// such capsule. Cost: O(cells it covers × capsules there).
    pub(crate) fn remove(&mut self, id: u32, reach: f64) -> Option<Cover> {
        let c = self.items.get_mut(id as usize).and_then(Option::take)?;
        self.removed += 1;
        let cover = self.cover_of(&c, reach);
        match cover {
            Cover::Cells(range) => for_cells(range, |key| {
                if let Some(ids) = self.cells.get_mut(&key) {
                    ids.retain(|&i| i != id);
                    if ids.is_empty() {
                        self.cells.remove(&key);
                    }
                }
            }),
            Cover::All | Cover::Nothing => self.large.retain(|&i| i != id),
        }
        Some(cover)
    }

    /// The cells within `reach` of capsule `c`.
    fn cover_of(&self, c: &Capsule, reach: f64) -> Cover {
        let grow = Vector3::repeat(c.radius + reach);
        let lo = c.a.coords.inf(&c.b.coords) - grow;
        let hi = c.a.coords.sup(&c.b.coords) + grow;
        self.cover(&lo, &hi)
    }

    /// How many indices it has given out: its capsules' indices are below it.
    pub(crate) fn len(&self) -> usize {
        self.items.len()
    }

    /// How many capsules it holds now.
    pub(crate) fn live(&self) -> usize {
        self.items.len() - self.removed
    }

    /// Capsule `i`, unless it was removed.
    pub(crate) fn item(&self, i: u32) -> Option<&Capsule> {
        self.items.get(i as usize)?.as_ref()
    }

    /// The cells the box `[lo, hi]` covers.
    pub(crate) fn cover(&self, lo: &Vector3<f64>, hi: &Vector3<f64>) -> Cover {
        if !(0..3).all(|i| lo[i].is_finite() && hi[i].is_finite() && lo[i] <= hi[i]) {
            return Cover::Nothing;
        }
        let (a, b) = (self.key(lo), self.key(hi));
        let span = |i: usize| (i128::from(b[i]) - i128::from(a[i]) + 1).min(MAX_CELLS + 1);
        if span(0) * span(1) * span(2) <= MAX_CELLS {
            Cover::Cells([[a[0], b[0]], [a[1], b[1]], [a[2], b[2]]])
        } else {
            Cover::All
        }
    }

    /// Appends to `out` (sorted, without repeats) the indices of the capsules that may lie
    /// within the reach of some point of the box `[lo, hi]`. Cost: O(cells the box covers).
    pub(crate) fn in_box(&self, lo: &Vector3<f64>, hi: &Vector3<f64>, out: &mut Vec<u32>) {
        out.clear();
        let range = match self.cover(lo, hi) {
            Cover::Nothing => return,
            Cover::All => {
                out.extend(0..self.items.len() as u32);
                return;
            }
            Cover::Cells(range) => range,
        };
        for_cells(range, |key| {
            if let Some(ids) = self.cells.get(&key) {
                out.extend(ids);
            }
        });
        out.extend(&self.large);
        out.sort_unstable();
        out.dedup();
    }

    /// The capsules that may lie within the reach of `p`.
    pub(crate) fn near(&self, p: &Point3<f64>) -> impl Iterator<Item = &Capsule> {
        self.cells
            .get(&self.key(&p.coords))
            .into_iter()
            .flatten()
            .chain(&self.large)
            .filter_map(|&i| self.item(i))
    }
}

/// The cells of a grid a box covers.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Cover {
    /// None: the box is empty or not finite.
    Nothing,
    /// The cells of these key ranges `[lo, hi]` per axis.
    Cells([[i64; 2]; 3]),
    /// More than [`MAX_CELLS`]: every capsule counts as covered.
    All,
}

/// Calls `f` with every cell key of the ranges `[lo, hi]` per axis.
pub(crate) fn for_cells(range: [[i64; 2]; 3], mut f: impl FnMut([i64; 3])) {
    let [[x0, x1], [y0, y1], [z0, z1]] = range;
    for x in x0..=x1 {
        for y in y0..=y1 {
            for z in z0..=z1 {
                f([x, y, z]);
            }
        }
    }
}

/// Cells a capsule may occupy in a grid before it is kept apart (and scanned by every query).
const MAX_CELLS: i128 = 4096;

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn point() -> impl Strategy<Value = Point3<f64>> {
        prop::array::uniform3(-3.0..3.0f64).prop_map(Point3::from)
    }

    proptest! {
        /// The closest distance between segments is never above the distance of any pair of
        /// points on them, and a dense search of pairs comes within its resolution of it.
        #[test]
        fn segment_distance_is_the_closest_approach(
            a in point(), b in point(), p in point(), q in point(), parallel in any::<bool>()
        ) {
            let q = if parallel { p + (b - a) * 0.7 } else { q };
            let c = Capsule { a, b, radius: 0.0, owner: 0 };
            let exact = c.segment_distance(&p, &q);
            let n = 200;
            let mut sampled = f64::INFINITY;
            for i in 0..=n {
                let x = p + (q - p) * (f64::from(i) / f64::from(n));
                sampled = sampled.min(c.distance(&x));
            }
            let step = (q - p).norm() / f64::from(n);
            prop_assert!(exact <= sampled + 1e-9, "{} > {}", exact, sampled);
            prop_assert!(exact >= sampled - step - 1e-9, "{} << {}", exact, sampled);
            prop_assert!((exact - c.segment_distance(&q, &p)).abs() < 1e-9);
        }
    }
}
