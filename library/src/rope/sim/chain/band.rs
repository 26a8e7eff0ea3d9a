//! The chain's banded system: its storage, its factorisation (LDLᵀ, or LU when kinetic
//! friction tilts it) and the solves with the factors, whole or from a row on.
//!
//! Row `k` of the system couples only the rows back to `lo[k]` (the profile, nondecreasing,
//! at most [`BAND`] back); no fill-in leaves the profile. A row with no positive pivot
//! (nothing in it can move that the rows before it do not) gets a zero pivot, and a zero step
//! in every solve.

use std::ops::Range;

use super::super::contact::MAX_ROPE_CONTACTS;

/// Half-bandwidth of the system. Rows come in point order, point `i`'s bar rows (normal,
/// along the bar), then segment `i`'s rope contacts (at most [`MAX_ROPE_CONTACTS`]), then
/// its length: segment `i`'s row shares point `i` with the first rope contact of segment
/// `i − 1`, and between them lie that segment's other contacts and length, point `i`'s two
/// bar rows and segment `i`'s contacts: `2 · MAX_ROPE_CONTACTS + 3` rows back.
pub(super) const BAND: usize = 3 + 2 * MAX_ROPE_CONTACTS;

/// Smallest pivot, relative to its row's diagonal: a row that constrains nothing the rows
/// before it do not gets no step.
pub(super) const PIVOT: f64 = 1e-10;

/// One row of band storage: entry `BAND − d` is the row's coupling `d` rows back.
pub(super) type BandRow = [f64; BAND + 1];

/// A banded system, then its factors.
#[derive(Debug, Default, Clone)]
pub(super) struct Band {
    /// `lower[k][BAND − d]` is the entry of row `k`, column `k − d`; once factored, L's
    /// (unit diagonal, not stored) and the pivots (D, or U's diagonal).
    pub(super) lower: Vec<BandRow>,
    /// With kinetic friction the system is not symmetric (`tilted`): `upper[k][BAND − d]` is
    /// the entry of row `k − d`, column `k`; once factored, U's.
    pub(super) upper: Vec<BandRow>,
    /// The profile: row `k`'s first column that may be nonzero.
    pub(super) lo: Vec<usize>,
    pub(super) tilted: bool,
}

impl Band {
    /// Empties it for a system of `tilted` (nonsymmetric) rows.
    pub(super) fn clear(&mut self, tilted: bool) {
        self.lower.clear();
        self.upper.clear();
        self.lo.clear();
        self.tilted = tilted;
    }

    /// Factors it in place: LDLᵀ ([`ldlt_factor`]), or LU ([`lu_factor`]) when tilted.
    pub(super) fn factor(&mut self) {
        if self.tilted {
            lu_factor(&mut self.lower, &mut self.upper, &self.lo);
        } else {
            ldlt_factor(&mut self.lower, &self.lo);
        }
    }

    /// Solves the factored system for `rhs` in place: the right-hand side of the rows from
    /// `start` on, as many as it has, a block of the system that no row outside couples with
    /// (see [`Band::cuts`]), or all of it. Cost: O(Σ (k − lo[k])) over the block.
    pub(super) fn solve(&self, (rhs, start): (&mut [f64], usize)) {
        forward(&self.lower, &self.lo, (rhs, start), |_| Some(1.0));
        let len = rhs.len();
        let (lower, lo) = (
            block_of(&self.lower, start, len),
            block_of(&self.lo, start, len),
        );
        if self.tilted {
            let upper = block_of(&self.upper, start, len);
            backward(upper, lo, (rhs, start), |k| lower.get(k).map(|r| r[BAND]));
        } else {
            divide_by_pivots(lower, rhs);
            backward(lower, lo, (rhs, start), |_| Some(1.0));
        }
    }

    /// The two halves of the factored system's inverse applied to a column `a` and to a row
    /// `r` that are zero before row `start` (both given from `start` to the end of their
    /// block): `a` becomes `L⁻¹ a` and `r` becomes `U⁻ᵀ r` (`D⁻¹ L⁻¹ r` when symmetric), so
    /// that `r · A⁻¹ a` is the dot product of the two. Cost: O(Σ (k − lo[k])) from `start`
    /// to the block's end.
    pub(super) fn halves(&self, (a, r): (&mut [f64], &mut [f64]), start: usize) {
        forward(&self.lower, &self.lo, (a, start), |_| Some(1.0));
        let lower = block_of(&self.lower, start, r.len());
        if self.tilted {
            // Uᵀ is lower triangular: (Uᵀ)_{k, k−d} = U_{k−d, k} = upper[k][BAND − d].
            forward(&self.upper, &self.lo, (r, start), |k| {
                lower.get(k).map(|row| row[BAND])
            });
        } else {
            forward(&self.lower, &self.lo, (r, start), |_| Some(1.0));
            divide_by_pivots(lower, r);
        }
    }

    /// The rows the system splits at, in order, 0 and its size among them: row `k` is one
    /// when no row from `k` on couples with a row before it (a point that cannot move, the
    /// anchor or a held run, decouples the rows on either side), so the blocks between are
    /// solved apart. Read before factoring. Cost: O(Σ (k − lo[k])).
    pub(super) fn cuts(&self, out: &mut Vec<usize>) {
        out.clear();
        let m = self.lower.len();
        // Walking back, the least column any row from `k` on reaches (within its profile).
        let mut reach = m;
        for k in (0..m).rev() {
            let width = self.lo.get(k).map_or(0, |lo| k.saturating_sub(*lo));
            for d in (1..=width.min(BAND)).rev() {
                let entry = |rows: &[BandRow]| rows.get(k).is_some_and(|r| r[BAND - d] != 0.0);
                if entry(&self.lower) || (self.tilted && entry(&self.upper)) {
                    reach = reach.min(k - d);
                    break;
                }
            }
            if reach >= k {
                out.push(k);
            }
        }
        out.reverse();
        out.push(m);
    }
}

/// The block of the system (between two of `cuts`, see [`Band::cuts`]) that holds the rows
/// `rows`, or the blocks from the first's to the last's.
pub(super) fn block(cuts: &[usize], rows: &Range<usize>) -> Range<usize> {
    let start = cuts.partition_point(|c| *c <= rows.start).saturating_sub(1);
    let end = cuts.partition_point(|c| *c < rows.end);
    cuts.get(start).copied().unwrap_or(0)..cuts.get(end).copied().unwrap_or(rows.end)
}

/// Solves the dense `k × k` system `a` (row-major, overwritten) for `rhs` in place by
/// Gaussian elimination without pivoting; a row whose pivot falls below [`PIVOT`] times
/// `scale` (its diagonal before the band was eliminated: it constrains nothing the other
/// rows do not) gets a zero step. Cost: O(k³).
pub(super) fn dense_solve(a: &mut [f64], (k, scale): (usize, &[f64]), rhs: &mut [f64]) {
    if a.len() < k * k || rhs.len() < k || scale.len() < k {
        return;
    }
    for j in 0..k {
        let pivot = a[j * k + j];
        if pivot <= PIVOT * scale[j] {
            // A removed row: a zero pivot, and no elimination below it.
            a[j * k + j] = 0.0;
            continue;
        }
        for i in j + 1..k {
            let f = a[i * k + j] / pivot;
            if f == 0.0 {
                continue;
            }
            for l in j..k {
                a[i * k + l] -= f * a[j * k + l];
            }
            rhs[i] -= f * rhs[j];
        }
    }
    for j in (0..k).rev() {
        if a[j * k + j] == 0.0 {
            rhs[j] = 0.0;
            continue;
        }
        let mut x = rhs[j];
        for l in j + 1..k {
            x -= a[j * k + l] * rhs[l];
        }
        rhs[j] = x / a[j * k + j];
    }
}

/// Factors the banded system of lower part `lower` (its diagonal too) and upper part `upper`
/// in place, by an LU factorisation without pivoting (Doolittle) within its profile `lo`:
/// `lower` becomes L (unit diagonal, not stored) and U's diagonal, `upper` the rest of U.
/// Cost: O(Σ (k − lo[k])²).
fn lu_factor(lower: &mut [BandRow], upper: &mut [BandRow], lo: &[usize]) {
    let n = lower.len().min(upper.len()).min(lo.len());
    for k in 0..n {
        let width = k - lo[k];
        for d in (1..width + 1).rev() {
            let j = k - d;
            let first = lo[k].max(lo[j]);
            // L_kj = (A_kj − Σ_i L_ki U_ij) / U_jj and U_jk = A_jk − Σ_i L_ji U_ik, i < j.
            let (mut l, mut u) = (lower[k][BAND - d], upper[k][BAND - d]);
            for i in first..j {
                l -= lower[k][BAND - (k - i)] * upper[j][BAND - (j - i)];
                u -= lower[j][BAND - (j - i)] * upper[k][BAND - (k - i)];
            }
            let ujj = lower[j][BAND];
            lower[k][BAND - d] = if ujj != 0.0 { l / ujj } else { 0.0 };
            upper[k][BAND - d] = if ujj != 0.0 { u } else { 0.0 };
        }
        let mut ukk = lower[k][BAND];
        for i in lo[k]..k {
            ukk -= lower[k][BAND - (k - i)] * upper[k][BAND - (k - i)];
        }
        lower[k][BAND] = if ukk > PIVOT * lower[k][BAND].abs() {
            ukk
        } else {
            0.0
        };
    }
}

/// Factors the symmetric banded system `band` in place, by LDLᵀ within its profile `lo`:
/// `band[k][BAND]` becomes D_k, `band[k][BAND − d]` L_{k, k−d}. Cost: O(Σ (k − lo[k])²),
/// O(n) for the chain's one or two rows of coupling, O(n · BAND²) at most.
fn ldlt_factor(band: &mut [BandRow], lo: &[usize]) {
    let n = band.len().min(lo.len());
    // The row before's pivot D_{k−1} and this row's L_{k, k−1}, kept in registers: read back
    // from `band` just after they were written, they held up every row (see [`forward`]).
    let mut pivot_before = 0.0;
    for k in 0..n {
        let width = k - lo[k];
        let mut next_to = 0.0;
        for d in (1..width + 1).rev() {
            let j = k - d;
            // L_kj = (A_kj − Σ_{i<j} L_ki L_ji D_i) / D_j over both rows' profiles.
            let mut sum = band[k][BAND - d];
            let reach = k - lo[k].max(lo[j]);
            for e in (d + 1)..=reach {
                let i = k - e;
                sum -= band[k][BAND - e] * band[j][BAND - (j - i)] * band[i][BAND];
            }
            let dj = if d == 1 { pivot_before } else { band[j][BAND] };
            next_to = if dj > 0.0 { sum / dj } else { 0.0 };
            band[k][BAND - d] = next_to;
        }
        let mut dk = band[k][BAND];
        for d in 1..width + 1 {
            let (l, before) = if d == 1 {
                (next_to, pivot_before)
            } else {
                (band[k][BAND - d], band[k - d][BAND])
            };
            dk -= l * l * before;
        }
        // A removed row keeps a zero pivot: its L entries are zero and its step is zero.
        pivot_before = if dk > PIVOT * band[k][BAND].abs() {
            dk
        } else {
            0.0
        };
        band[k][BAND] = pivot_before;
    }
}

/// `v ← L⁻¹ v` for the lower triangular factor whose entry `d` left of the diagonal in row
/// `k` is `lower[k][BAND − d]` and whose diagonal is `pivot(k)` (1 for a unit factor; a zero
/// pivot, a zero step), `v` the rows from `start` on (zero before). Cost: O(Σ (k − lo[k]))
/// over `v`.
fn forward(
    lower: &[BandRow],
    lo: &[usize],
    (v, start): (&mut [f64], usize),
    pivot: impl Fn(usize) -> Option<f64>,
) {
    let len = v.len();
    let (lower, lo) = (block_of(lower, start, len), block_of(lo, start, len));
    // The row before's result, kept in a register: read back from `v` just after it was
    // written, it held up every row (the rows are solved one after another).
    let mut before = 0.0;
    for k in 0..lower.len().min(lo.len()).min(len) {
        let mut x = v[k];
        // How far back row k reaches within the block (so `k − reach` ≥ 0).
        let reach = k + start - lo[k].max(start);
        if reach >= 1 {
            x -= lower[k][BAND - 1] * before;
        }
        for d in 2..reach + 1 {
            x -= lower[k][BAND - d] * v[k - d];
        }
        before = match pivot(k) {
            Some(p) if p != 0.0 => x / p,
            _ => 0.0,
        };
        v[k] = before;
    }
}

/// `v ← D⁻¹ v` for the pivots D of an LDLᵀ factor `lower` (a zero pivot, a zero step).
fn divide_by_pivots(lower: &[BandRow], v: &mut [f64]) {
    for (x, row) in v.iter_mut().zip(lower) {
        *x = if row[BAND] > 0.0 { *x / row[BAND] } else { 0.0 };
    }
}

/// `v ← U⁻¹ v` for the upper factor whose entry `d` above the diagonal in column `k` is
/// `upper[k][BAND − d]` and whose diagonal is `pivot(k)` (a zero pivot, a zero step), `v` a
/// block from row `start` on (`upper` and `lo` given from there). Cost: O(Σ (k − lo[k])).
fn backward(
    upper: &[BandRow],
    lo: &[usize],
    (v, start): (&mut [f64], usize),
    pivot: impl Fn(usize) -> Option<f64>,
) {
    let n = upper.len().min(lo.len()).min(v.len());
    // The row after's result, kept in a register (see [`forward`]).
    let mut after = 0.0;
    for k in (0..n).rev() {
        let mut x = v[k];
        // Column k's entries below the diagonal, nearest first, up to the first row whose
        // profile does not reach back to it.
        let below = BAND.min(n - 1 - k);
        if below >= 1 && lo[k + 1] <= k + start {
            x -= upper[k + 1][BAND - 1] * after;
            for d in 2..below + 1 {
                if lo[k + d] > k + start {
                    break;
                }
                x -= upper[k + d][BAND - d] * v[k + d];
            }
        }
        after = match pivot(k) {
            Some(p) if p != 0.0 => x / p,
            _ => 0.0,
        };
        v[k] = after;
    }
}

/// The `len` entries of `rows` from `start` (fewer where it ends).
fn block_of<T>(rows: &[T], start: usize, len: usize) -> &[T] {
    rows.get(start..).map_or(&[], |r| r.get(..len).unwrap_or(r))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// How many columns back row `k` of the test matrices reaches: 0, 1 or 2.
    fn width(k: usize) -> usize {
        ((k * 7) % 3).min(k)
    }

    /// An n × n matrix whose row k reaches back [`width`]`(k)` columns, entries
    /// random-looking, shifted by `tilt(i, j)`.
    fn banded(n: usize, tilt: impl Fn(usize, usize) -> f64) -> nalgebra::DMatrix<f64> {
        let mut b = nalgebra::DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            for j in i - width(i)..=i {
                b[(i, j)] = ((i * 7 + j * 13) % 11) as f64 / 5.0 - 1.0 + 0.05 + tilt(i, j);
            }
        }
        b
    }

    /// The test systems, symmetric (B Bᵀ + I/2) or not (B Cᵀ + 2 I, C like B but tilted), of
    /// varying profile: row k reaches back to lo[k] = k − w_k, and column k up to row lo[k].
    fn system(n: usize, tilted: bool) -> (nalgebra::DMatrix<f64>, Band) {
        let b = banded(n, |_, _| 0.0);
        let dense = if tilted {
            let c = banded(n, |i, j| ((i * 3 + j) % 5) as f64 / 20.0);
            &b * c.transpose() + nalgebra::DMatrix::identity(n, n) * 2.0
        } else {
            &b * b.transpose() + nalgebra::DMatrix::identity(n, n) * 0.5
        };
        let mut band = Band::default();
        band.clear(tilted);
        for k in 0..n {
            band.lo.push(k - width(k));
            let (mut lower, mut upper) = ([0.0; BAND + 1], [0.0; BAND + 1]);
            for d in 0..=BAND.min(k) {
                lower[BAND - d] = dense[(k, k - d)];
                upper[BAND - d] = if d > 0 { dense[(k - d, k)] } else { 0.0 };
                if k - d < band.lo[k] {
                    assert_eq!(dense[(k, k - d)], 0.0, "outside the profile");
                }
            }
            band.lower.push(lower);
            if tilted {
                band.upper.push(upper);
            }
        }
        (dense, band)
    }

    /// A right-hand side that is zero before row `from`, `f(i)` at row `i` from there.
    fn rhs(n: usize, from: usize, f: impl Fn(f64) -> f64) -> Vec<f64> {
        (0..n)
            .map(|i| if i < from { 0.0 } else { f(i as f64) })
            .collect()
    }

    fn sin(i: f64) -> f64 {
        (i * 0.37).sin()
    }

    #[test]
    fn the_banded_solves_are_dense_solves() {
        for tilted in [false, true] {
            let n = 23;
            let (dense, mut band) = system(n, tilted);
            band.factor();
            let mut x = rhs(n, 0, sin);
            band.solve((&mut x, 0));
            let want = dense
                .clone()
                .lu()
                .solve(&nalgebra::DVector::from_vec(rhs(n, 0, sin)))
                .expect("regular");
            for (i, (got, want)) in x.iter().zip(want.iter()).enumerate() {
                assert!(
                    (got - want).abs() < 1e-9,
                    "tilted {tilted}, {i}: {got} vs {want}"
                );
            }
        }
    }

    /// `r · A⁻¹ a` from the two halves, each solved from the row they start at, is the dense
    /// value: what the Schur complement of the band is made of.
    #[test]
    fn the_halves_of_the_inverse_give_its_bilinear_form() {
        for tilted in [false, true] {
            let n = 23;
            let (dense, mut band) = system(n, tilted);
            band.factor();
            let inverse = dense.clone().try_inverse().expect("regular");
            for (from_a, from_r) in [(4, 9), (11, 2), (0, 0), (20, 17)] {
                let (a, r) = (rhs(n, from_a, sin), rhs(n, from_r, |i| (i * 0.91).cos()));
                let want = (nalgebra::DVector::from_vec(r.clone()).transpose()
                    * &inverse
                    * nalgebra::DVector::from_vec(a.clone()))[(0, 0)];
                let start = from_a.min(from_r);
                let (mut a, mut r) = (a[start..].to_vec(), r[start..].to_vec());
                band.halves((&mut a, &mut r), start);
                let got: f64 = a.iter().zip(&r).map(|(a, r)| a * r).sum();
                assert!(
                    (got - want).abs() < 1e-9,
                    "tilted {tilted}: {got} vs {want}"
                );
            }
        }
    }

    #[test]
    fn a_block_is_solved_apart() {
        // Two blocks: rows 0-9 and 10-22 do not couple.
        for tilted in [false, true] {
            let n = 23;
            let (mut dense, mut band) = system(n, tilted);
            for k in 10..n {
                for d in 1..=BAND.min(k) {
                    if k - d < 10 {
                        band.lower[k][BAND - d] = 0.0;
                        dense[(k, k - d)] = 0.0;
                        if tilted {
                            band.upper[k][BAND - d] = 0.0;
                        }
                        dense[(k - d, k)] = 0.0;
                    }
                }
            }
            let mut cuts = Vec::new();
            band.cuts(&mut cuts);
            assert!(cuts.contains(&10) && cuts.first() == Some(&0) && cuts.last() == Some(&n));
            assert_eq!(block(&cuts, &(10..11)).start, 10);
            band.factor();
            let mut whole = rhs(n, 0, sin);
            band.solve((&mut whole, 0));
            let mut part = rhs(n, 0, sin)[10..].to_vec();
            band.solve((&mut part, 10));
            for (got, want) in part.iter().zip(&whole[10..]) {
                assert!(
                    (got - want).abs() < 1e-12,
                    "tilted {tilted}: {got} vs {want}"
                );
            }
        }
    }
}
