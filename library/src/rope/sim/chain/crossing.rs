//! Where a rope touches itself: rows moving two segments far apart along the rope, outside
//! the chain's band, solved with it through a Schur complement.
//!
//! With the band `A_bb` factored and `z = A_bb⁻¹ r_b` its own solve, the far rows' steps
//! solve `S λ_f = r_f − A_fb z` with `S = A_ff − A_fb A_bb⁻¹ A_bf`, and the band's are
//! `λ_b = z − A_bb⁻¹ A_bf λ_f`: the same steps as one solve of the whole system. A far row's
//! column and row of coupling are zero but for the few band rows that share its points, so
//! each entry of `A_fb A_bb⁻¹ A_bf` is the dot product of two half solves
//! ([`super::band::Band::halves`]) that start where the row's coupling starts.

use std::ops::Range;

use nalgebra::Vector3;

use super::super::body::Body;
use super::super::contact::SelfContact;
use super::band::{block, dense_solve};
use super::{ChainWork, Eq};

/// A row moving two segments far apart along the rope (where it touches itself).
#[derive(Debug, Clone)]
pub(super) struct Far {
    /// Which of the pass's [`SelfContact`]s it is.
    pub(super) contact: usize,
    /// The first segment's two points, then the second's.
    pub(super) points: [usize; 4],
    pub(super) grad: [Vector3<f64>; 4],
    pub(super) w: [f64; 4],
    /// The rows of the band that share a point with it: two ranges, in order, not
    /// overlapping.
    near: [Range<usize>; 2],
    /// Where its coupling with the band reaches once the band is eliminated: from its first
    /// near row to the end of that row's block (see [`super::band::Band::cuts`]), twice when
    /// its segments lie in two blocks; the second empty, or after the first.
    pieces: [Range<usize>; 2],
    /// What the substep's earlier passes pushed with (their multipliers' sum): a pass's
    /// multiplier is a Newton step's, and a contact pulls only when the sum does.
    pub(super) before: f64,
}

impl Far {
    /// Its entry against band row `e` (`dirs` the band row's push: A_fb), or the band row's
    /// against it (`dirs` the band row's gradient, a far row pushing along its gradient:
    /// A_bf). Cost: at most eight comparisons.
    fn coupling(&self, e: &Eq, dirs: &[Vector3<f64>; 2]) -> f64 {
        let mut sum = 0.0;
        for (q, p) in self.points.iter().enumerate() {
            for (point, dir) in e.points.iter().zip(dirs).take(e.count) {
                if point == p {
                    sum += self.w[q] * self.grad[q].dot(dir);
                }
            }
        }
        sum
    }

    /// Its entry against another far row.
    fn coupling_far(&self, g: &Far) -> f64 {
        let mut sum = 0.0;
        for (q, p) in self.points.iter().enumerate() {
            for (r, o) in g.points.iter().enumerate() {
                if o == p {
                    sum += self.w[q] * self.grad[q].dot(&g.grad[r]);
                }
            }
        }
        sum
    }

    /// How many entries its pieces hold.
    fn len(&self) -> usize {
        self.pieces[0].len() + self.pieces[1].len()
    }
}

/// The rows of the rope's contacts with itself (`own`, each pair of points `diameter` m apart
/// along its normal) that the active set keeps and that can move, at the placed positions,
/// in `work.far`, their right-hand sides in `work.far_lambda`. Cost: O(contacts).
pub(super) fn far_rows(body: &Body, (own, diameter): (&[SelfContact], f64), work: &mut ChainWork) {
    work.far.clear();
    work.far_lambda.clear();
    let n = body.len();
    // The band rows that share a point with segment `i`: those of points `i − 1` to `i + 1`
    // (a row at point `j` moves `j` and maybe `j + 1`).
    let start = |j: usize| work.row_start.get(j.min(n)).copied().unwrap_or(0);
    let near = |i: usize| start(i.saturating_sub(1))..start(i + 2);
    for (k, c) in own.iter().enumerate() {
        let [a, b] = c.segs;
        let [s, t] = c.at;
        let points = [a, a + 1, b, b + 1];
        let (Some(x), Some(w)) = (
            all(points.map(|p| body.x.get(p).copied())),
            all(points.map(|p| work.w.get(p).copied())),
        ) else {
            continue;
        };
        if work.own_dropped.get(k).copied().unwrap_or(true) || w.iter().all(|w| *w == 0.0) {
            continue;
        }
        let normal = c.normal;
        let gap = (x[0].lerp(&x[1], s) - x[2].lerp(&x[3], t)).dot(&normal);
        // The two ranges of band rows in order, the second cut where it overlaps the first.
        let (r0, r1) = (near(a.min(b)), near(a.max(b)));
        let r1 = r1.start.max(r0.end)..r1.end.max(r0.end);
        work.far.push(Far {
            contact: k,
            points,
            grad: [
                normal * (1.0 - s),
                normal * s,
                -normal * (1.0 - t),
                -normal * t,
            ],
            w,
            near: [r0, r1],
            pieces: [0..0, 0..0],
            before: work
                .own_pushed
                .binary_search_by(|p| p.0.cmp(&c.segs))
                .ok()
                .and_then(|i| work.own_pushed.get(i))
                .map_or(0.0, |p| p.1),
        });
        work.far_lambda.push(diameter - gap);
    }
}

/// All four, if every one is there.
fn all<T: Copy>(v: [Option<T>; 4]) -> Option<[T; 4]> {
    Some([v[0]?, v[1]?, v[2]?, v[3]?])
}

/// Solves the whole system, the band (factored, its solve for its own right-hand side in
/// `work.lambda`) with the far rows (right-hand sides in `work.far_lambda`), as the module
/// says. A far row that constrains nothing the rows before it do not gets a zero step.
/// Cost: per far row, two half solves from its first near row to its block's end; a solve
/// of the blocks the far rows reach; O(far rows³) for S.
pub(super) fn solve_far(work: &mut ChainWork) {
    let ChainWork {
        system,
        eqs,
        lambda,
        far,
        far_lambda,
        cols,
        lefts,
        schur,
        far_scale,
        cuts,
        blocks,
        scratch,
        ..
    } = work;
    let k = far.len();
    if k == 0 {
        return;
    }
    // Each far row's column (A_bf) and row (A_fb) over its pieces, its right-hand side
    // r_f − A_fb z, then the halves of its column and row.
    cols.clear();
    lefts.clear();
    for (f, r) in far.iter_mut().zip(far_lambda.iter_mut()) {
        let first = block(cuts, &f.near[0]);
        let second = block(cuts, &f.near[1]);
        f.pieces = if f.near[1].is_empty() || second.start < first.end {
            [f.near[0].start..second.end.max(first.end), 0..0]
        } else {
            [f.near[0].start..first.end, f.near[1].start..second.end]
        };
        for piece in f.pieces.clone() {
            let at = cols.len();
            for b in piece.clone() {
                let (mut col, mut left) = (0.0, 0.0);
                if let Some(e) = eqs.get(b).filter(|_| f.near.iter().any(|r| r.contains(&b))) {
                    (col, left) = (f.coupling(e, &e.grad), f.coupling(e, &e.push));
                    if let Some(z) = lambda.get(b) {
                        *r -= left * z;
                    }
                }
                cols.push(col);
                lefts.push(left);
            }
            if let (Some(a), Some(r)) = (cols.get_mut(at..), lefts.get_mut(at..)) {
                system.halves((a, r), piece.start);
            }
        }
    }
    // S = A_ff − A_fb A_bb⁻¹ A_bf, and each row's diagonal in A_ff: its pivot's scale.
    schur.clear();
    schur.resize(k * k, 0.0);
    far_scale.clear();
    let mut at_i = 0;
    for (i, (f, row)) in far.iter().zip(schur.chunks_exact_mut(k)).enumerate() {
        let mut at_j = 0;
        for (j, (g, entry)) in far.iter().zip(row.iter_mut()).enumerate() {
            let own = f.coupling_far(g);
            if j == i {
                far_scale.push(own);
            }
            *entry = own - dot(f, at_i, (g, at_j), (lefts, cols));
            at_j += g.len();
        }
        at_i += f.len();
    }
    dense_solve(schur, (k, far_scale), far_lambda);
    // λ_b = z − A_bb⁻¹ (A_bf λ_f), solved over the blocks the far rows reach.
    scratch.clear();
    scratch.resize(lambda.len(), 0.0);
    blocks.clear();
    for (f, step) in far.iter().zip(far_lambda.iter()) {
        for b in f.near.iter().flat_map(|r| r.clone()) {
            if let (Some(e), Some(v)) = (eqs.get(b), scratch.get_mut(b)) {
                *v += f.coupling(e, &e.grad) * step;
            }
        }
        for piece in f.pieces.iter().filter(|p| !p.is_empty()) {
            blocks.push(block(cuts, piece));
        }
    }
    blocks.sort_by_key(|b| b.start);
    blocks.dedup_by(|next, kept| {
        let overlaps = next.start < kept.end;
        if overlaps {
            kept.end = kept.end.max(next.end);
        }
        overlaps
    });
    for rows in blocks.iter() {
        if let (Some(v), Some(l)) = (scratch.get_mut(rows.clone()), lambda.get_mut(rows.clone())) {
            system.solve((v, rows.start));
            for (l, v) in l.iter_mut().zip(v.iter()) {
                *l -= v;
            }
        }
    }
}

/// `Σ_b r_f[b] · a_g[b]` over the rows where `f`'s halves (from `at_f` in `lefts`) and `g`'s
/// (from `at_g` in `cols`) overlap: the entry `(f, g)` of `A_fb A_bb⁻¹ A_bf`.
fn dot(f: &Far, at_f: usize, (g, at_g): (&Far, usize), (lefts, cols): (&[f64], &[f64])) -> f64 {
    let mut sum = 0.0;
    let mut from_f = at_f;
    for pf in &f.pieces {
        let mut from_g = at_g;
        for pg in &g.pieces {
            let rows = pf.start.max(pg.start)..pf.end.min(pg.end);
            if !rows.is_empty() {
                let r = lefts.get(from_f + rows.start - pf.start..from_f + rows.end - pf.start);
                let a = cols.get(from_g + rows.start - pg.start..from_g + rows.end - pg.start);
                sum += r
                    .unwrap_or(&[])
                    .iter()
                    .zip(a.unwrap_or(&[]))
                    .map(|(r, a)| r * a)
                    .sum::<f64>();
            }
            from_g += pg.len();
        }
        from_f += pf.len();
    }
    sum
}
