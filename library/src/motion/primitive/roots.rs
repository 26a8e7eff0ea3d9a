//! Real roots and range bounds of low-degree polynomials on a closed interval.
//!
//! Polynomials are given as slices of coefficients in **ascending** powers,
//! `c[0] + c[1] t + … + c[n] tⁿ`, of degree at most [`MAX_DEGREE`]. Nothing
//! here allocates: results live in the fixed-capacity [`Roots`] buffer.
//!
//! The root finder isolates roots recursively: the real roots of the
//! derivative split the interval into pieces on which the polynomial is
//! monotone, and each piece whose end values differ in sign holds exactly one
//! root, found by safeguarded Newton iteration (Newton steps that leave the
//! bracket fall back to bisection). It never divides by the leading
//! coefficient, so tiny or vanishing leading coefficients (degenerate
//! polynomials) are handled like any other.

/// Largest polynomial degree accepted by the functions of this module.
///
/// Coefficients beyond index `MAX_DEGREE` are ignored.
pub const MAX_DEGREE: usize = 12;

/// Iteration cap of the bracketed root refinement (bisection alone would
/// need about 64 halvings to reach machine precision on any bracket).
const MAX_ITERATIONS: usize = 100;

/// A fixed-capacity, ascending list of real roots found in an interval.
///
/// Holds at most [`MAX_DEGREE`] values; see [`real_roots_in`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Roots {
    values: [f64; MAX_DEGREE],
    len: usize,
}

impl Default for Roots {
    fn default() -> Self {
        Self::new()
    }
}

impl Roots {
    /// An empty list.
    pub const fn new() -> Self {
        Self {
            values: [0.0; MAX_DEGREE],
            len: 0,
        }
    }

    /// The roots, in ascending order.
    pub fn as_slice(&self) -> &[f64] {
        self.values.get(..self.len).unwrap_or(&[])
    }

    /// Number of roots.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no root was found.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Appends `t` unless the buffer is full or `t` repeats the last root.
    fn push(&mut self, t: f64) {
        if self.as_slice().last() == Some(&t) {
            return;
        }
        if let Some(slot) = self.values.get_mut(self.len) {
            *slot = t;
            self.len += 1;
        }
    }
}

/// Evaluates `c[0] + c[1] t + … + c[n] tⁿ` by Horner's rule.
///
/// Cost: `n` multiply-adds.
#[inline]
pub fn eval(coeffs: &[f64], t: f64) -> f64 {
    coeffs.iter().rev().fold(0.0, |acc, &c| acc * t + c)
}

/// `(p(t), p'(t), e)` where `e` bounds the rounding error of the Horner
/// evaluation of `p(t)` (a small multiple of `ε Σ |c_k| |t|^k`).
#[inline]
fn eval_for_newton(coeffs: &[f64], t: f64) -> (f64, f64, f64) {
    let mut p = 0.0;
    let mut dp = 0.0;
    let mut abs = 0.0;
    let at = t.abs();
    for &c in coeffs.iter().rev() {
        dp = dp * t + p;
        p = p * t + c;
        abs = abs * at + c.abs();
    }
    (p, dp, 4.0 * f64::EPSILON * abs)
}

/// Degree of the polynomial once exactly-zero leading coefficients are
/// dropped (the zero polynomial has degree 0 here), capped at [`MAX_DEGREE`].
fn degree(coeffs: &[f64]) -> usize {
    let n = coeffs.len().min(MAX_DEGREE + 1);
    coeffs
        .get(..n)
        .unwrap_or(&[])
        .iter()
        .rposition(|&c| c != 0.0)
        .unwrap_or(0)
}

/// The real roots of a polynomial in the closed interval `[lo, hi]`, ascending.
///
/// Every point where the polynomial changes sign inside `[lo, hi]` (every
/// root of odd multiplicity) is found and refined to about machine precision;
/// a root of even multiplicity (a touching zero, which is never a sign change
/// nor an extremum of an antiderivative) is reported only when the
/// polynomial evaluates to exactly zero there. This is exactly what is
/// needed to find the extrema of a function from the roots of its
/// derivative. The zero polynomial and constants report no roots.
///
/// # Arguments
/// * `coeffs` — coefficients in ascending powers, degree ≤ [`MAX_DEGREE`]
///   (higher coefficients are ignored).
/// * `lo`, `hi` — the interval; an empty (`lo > hi`) or non-finite interval,
///   or non-finite coefficients, give no roots.
///
/// # Cost
/// `O(n³)` polynomial evaluations in the worst case for degree `n` (a few
/// Newton steps per monotone piece at each derivative level); no allocation.
pub fn real_roots_in(coeffs: &[f64], lo: f64, hi: f64) -> Roots {
    let mut out = Roots::new();
    if !lo.is_finite() || !hi.is_finite() || lo > hi {
        return out;
    }
    let deg = degree(coeffs);
    let Some(c) = coeffs.get(..=deg) else {
        return out;
    };
    if c.iter().any(|x| !x.is_finite()) {
        return out;
    }
    let tol = f64::EPSILON * (lo.abs().max(hi.abs())).max(f64::MIN_POSITIVE);
    roots_rec(c, lo, hi, tol, &mut out);
    out
}

/// Recursive worker of [`real_roots_in`]; `c` has its exact degree.
fn roots_rec(c: &[f64], lo: f64, hi: f64, tol: f64, out: &mut Roots) {
    let deg = degree(c);
    match deg {
        0 => {}
        1 => {
            let (c0, c1) = (
                c.first().copied().unwrap_or(0.0),
                c.get(1).copied().unwrap_or(0.0),
            );
            let r = -c0 / c1;
            if r >= lo && r <= hi {
                out.push(r);
            }
        }
        2 => {
            let (c0, c1, c2) = (
                c.first().copied().unwrap_or(0.0),
                c.get(1).copied().unwrap_or(0.0),
                c.get(2).copied().unwrap_or(0.0),
            );
            let disc = c1 * c1 - 4.0 * c0 * c2;
            if disc < 0.0 {
                // No sign change (a rounding-level double root touches zero
                // at most, see `real_roots_in`).
                return;
            }
            // Cancellation-free form: q = -(c1 + sign(c1) √disc) / 2.
            let q = -0.5 * (c1 + disc.sqrt().copysign(c1));
            let (r1, r2) = if q == 0.0 {
                (0.0, 0.0)
            } else {
                (q / c2, c0 / q)
            };
            let (r1, r2) = if r1 <= r2 { (r1, r2) } else { (r2, r1) };
            for r in [r1, r2] {
                if r >= lo && r <= hi {
                    out.push(r);
                }
            }
        }
        _ => {
            let Some(c) = c.get(..=deg) else { return };
            // Derivative coefficients.
            let mut d = [0.0; MAX_DEGREE + 1];
            for (k, (dk, &ck)) in d.iter_mut().zip(c.iter().skip(1)).enumerate() {
                *dk = (k + 1) as f64 * ck;
            }
            let mut critical = Roots::new();
            roots_rec(d.get(..deg).unwrap_or(&[]), lo, hi, tol, &mut critical);

            let mut a = lo;
            let mut fa = eval(c, lo);
            if fa == 0.0 {
                out.push(lo);
            }
            for &b in critical.as_slice().iter().chain(core::iter::once(&hi)) {
                if b <= a {
                    continue;
                }
                let fb = eval(c, b);
                if fb == 0.0 {
                    out.push(b);
                } else if fa != 0.0 && (fa < 0.0) != (fb < 0.0) {
                    out.push(refine(c, a, b, fa, tol));
                }
                a = b;
                fa = fb;
            }
        }
    }
}

/// Refines the single root of a polynomial that is monotone on `[a, b]` and
/// changes sign there (`fa = p(a)` nonzero, of the opposite sign to `p(b)`):
/// Newton steps from the midpoint, replaced by bisection whenever they would
/// leave the shrinking bracket; stops at the rounding-noise level of `p`.
fn refine(c: &[f64], mut a: f64, mut b: f64, fa: f64, tol: f64) -> f64 {
    let negative_at_a = fa < 0.0;
    let mut x = 0.5 * (a + b);
    for _ in 0..MAX_ITERATIONS {
        let (f, df, noise) = eval_for_newton(c, x);
        if f.abs() <= noise {
            // At the rounding-noise level of the evaluation: as good as it gets.
            return x;
        }
        if (f < 0.0) == negative_at_a {
            a = x;
        } else {
            b = x;
        }
        let newton = x - f / df;
        let next = if newton > a && newton < b {
            newton
        } else {
            0.5 * (a + b)
        };
        if (next - x).abs() <= tol || b - a <= tol {
            return next;
        }
        x = next;
    }
    x
}

/// `1 / C(n, k)` for `0 ≤ k ≤ n ≤ MAX_DEGREE`, computed at compile time.
const INV_BINOMIAL: [[f64; MAX_DEGREE + 1]; MAX_DEGREE + 1] = {
    let mut c = [[0.0; MAX_DEGREE + 1]; MAX_DEGREE + 1];
    let mut n = 0;
    while n <= MAX_DEGREE {
        // Pascal's triangle row n, then inverted.
        let mut k = 0;
        let mut value = 1.0;
        while k <= n {
            c[n][k] = 1.0 / value;
            value = value * (n - k) as f64 / (k + 1) as f64;
            k += 1;
        }
        n += 1;
    }
    c
};

/// Bernstein coefficients of a polynomial over `[0, h]`.
///
/// Writes `b_0 … b_n` (degree `n = coeffs.len() − 1`, at most
/// [`MAX_DEGREE`]) into `out` and returns `n + 1`. The polynomial on
/// `[0, h]` lies within `[min b_j, max b_j]` (convex-hull property), with
/// `b_0 = p(0)` and `b_n = p(h)`. Cost: `n²/2` additions.
pub fn bernstein(coeffs: &[f64], h: f64, out: &mut [f64; MAX_DEGREE + 1]) -> usize {
    let n = coeffs.len().clamp(1, MAX_DEGREE + 1) - 1;
    let inv = INV_BINOMIAL
        .get(n)
        .copied()
        .unwrap_or([0.0; MAX_DEGREE + 1]);
    // Scaled power coefficients e_k = a_k h^k / C(n, k); then
    // b_j = Σ_k C(j, k) e_k, by repeated neighbour sums.
    let mut w = [0.0; MAX_DEGREE + 1];
    let mut hk = 1.0;
    for ((wk, &c), &ik) in w.iter_mut().zip(coeffs.iter()).zip(inv.iter()).take(n + 1) {
        *wk = c * hk * ik;
        hk *= h;
    }
    if let Some(b0) = out.first_mut() {
        *b0 = w[0];
    }
    for j in 1..=n {
        for k in 0..=(n - j) {
            w[k] += w[k + 1];
        }
        if let Some(bj) = out.get_mut(j) {
            *bj = w[0];
        }
    }
    n + 1
}

/// A rigorous enclosure `(lower, upper)` of a polynomial over `[0, h]`, from
/// its Bernstein coefficients (see [`bernstein`]). Cost: `O(n²)`.
pub fn bernstein_range(coeffs: &[f64], h: f64) -> (f64, f64) {
    let mut b = [0.0; MAX_DEGREE + 1];
    let n = bernstein(coeffs, h, &mut b);
    b.iter()
        .take(n)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        })
}

/// Decides whether a polynomial, given by its Bernstein coefficients `b` on an interval, stays
/// at or below `bound` on it: `Some(true)` if it does (every coefficient of some subdivision is
/// at most `bound`), `Some(false)` if it does not (a value at an end of a sub-interval exceeds
/// it), `None` if `depth` halvings (de Casteljau) could not tell. Each halving shrinks the gap
/// between the coefficients and the polynomial about fourfold. Cost: O(2^depth · n²) at worst,
/// O(n) when the first hull decides.
pub fn bernstein_at_most(b: &[f64], bound: f64, depth: u32) -> Option<bool> {
    let (first, last) = (b.first()?, b.last()?);
    if *first > bound || *last > bound {
        return Some(false);
    }
    if b.iter().all(|&x| x <= bound) {
        return Some(true);
    }
    if depth == 0 {
        return None;
    }
    let n = b.len().min(MAX_DEGREE + 1);
    let (mut left, mut right) = ([0.0; MAX_DEGREE + 1], [0.0; MAX_DEGREE + 1]);
    let mut w = [0.0; MAX_DEGREE + 1];
    for (wi, &x) in w.iter_mut().zip(b) {
        *wi = x;
    }
    for j in 0..n {
        if let (Some(l), Some(r)) = (left.get_mut(j), right.get_mut(n - 1 - j)) {
            *l = w[0];
            *r = w[n - 1 - j];
        }
        for k in 0..n.saturating_sub(j + 1) {
            w[k] = 0.5 * (w[k] + w[k + 1]);
        }
    }
    match bernstein_at_most(&left[..n], bound, depth - 1) {
        Some(true) => bernstein_at_most(&right[..n], bound, depth - 1),
        Some(false) => Some(false),
        None => match bernstein_at_most(&right[..n], bound, depth - 1) {
            Some(false) => Some(false),
            _ => None,
        },
    }
}

/// Product of two polynomials (ascending coefficients), truncated to degree
/// [`MAX_DEGREE`]. Returns the product's coefficient count.
pub fn multiply(a: &[f64], b: &[f64], out: &mut [f64; MAX_DEGREE + 1]) -> usize {
    *out = [0.0; MAX_DEGREE + 1];
    for (i, &x) in a.iter().enumerate() {
        for (j, &y) in b.iter().enumerate() {
            if let Some(o) = out.get_mut(i + j) {
                *o += x * y;
            }
        }
    }
    (a.len() + b.len()).saturating_sub(1).min(MAX_DEGREE + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn from_roots(roots: &[f64]) -> [f64; MAX_DEGREE + 1] {
        let mut c = [0.0; MAX_DEGREE + 1];
        c[0] = 1.0;
        for (n, &r) in roots.iter().enumerate() {
            // multiply by (t - r)
            for k in (0..=n + 1).rev() {
                let lower = if k > 0 { c[k - 1] } else { 0.0 };
                c[k] = lower - r * c[k];
            }
        }
        c
    }

    #[test]
    fn finds_all_simple_roots() {
        let want = [-0.9, -0.31, 0.0, 0.2, 0.21, 0.5, 0.77, 0.99];
        let c = from_roots(&want);
        let r = real_roots_in(&c[..=want.len()], -1.0, 1.0);
        assert_eq!(r.len(), want.len(), "{:?}", r.as_slice());
        for (a, b) in r.as_slice().iter().zip(want.iter()) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
    }

    #[test]
    fn interval_restricts_roots() {
        let c = from_roots(&[0.1, 0.4, 2.0]);
        let r = real_roots_in(&c[..4], 0.2, 1.0);
        assert_eq!(r.as_slice().len(), 1);
        assert!((r.as_slice()[0] - 0.4).abs() < 1e-14);
    }

    #[test]
    fn degenerate_polynomials() {
        assert!(real_roots_in(&[], 0.0, 1.0).is_empty());
        assert!(real_roots_in(&[0.0, 0.0, 0.0], 0.0, 1.0).is_empty());
        assert!(real_roots_in(&[3.0], 0.0, 1.0).is_empty());
        let r = real_roots_in(&[-0.5, 1.0, 0.0, 0.0], 0.0, 1.0);
        assert_eq!(r.as_slice(), &[0.5]);
        // tiny leading coefficient: roots of t^2 - 0.25 plus a far root.
        let r = real_roots_in(&[-0.25, 0.0, 1.0, 1e-20], -1.0, 1.0);
        assert_eq!(r.len(), 2);
        assert!((r.as_slice()[1] - 0.5).abs() < 1e-14);
        // non-finite inputs
        assert!(real_roots_in(&[f64::NAN, 1.0], 0.0, 1.0).is_empty());
        assert!(real_roots_in(&[0.5, -1.0], f64::NAN, 1.0).is_empty());
    }

    #[test]
    fn double_root_touching_zero_is_not_a_sign_change() {
        // (t - 0.5)^2 (t + 2): the odd root -2 is outside.
        let c = from_roots(&[0.5, 0.5, -2.0]);
        let r = real_roots_in(&c[..4], 0.0, 1.0);
        // Either found exactly or not at all; never a spurious value.
        for &x in r.as_slice() {
            assert!((x - 0.5).abs() < 1e-7);
        }
    }

    #[test]
    fn bernstein_subdivision_decides_bounds() {
        // p(t) = 1 - (2t - 1)^2 = 4t - 4t^2 on [0, 1]: maximum 1 at t = 1/2, while its
        // Bernstein hull reaches 2.
        let p = [0.0, 4.0, -4.0];
        let mut b = [0.0; MAX_DEGREE + 1];
        let n = bernstein(&p, 1.0, &mut b);
        assert_eq!(bernstein_at_most(&b[..n], 1.5, 0), None);
        assert_eq!(bernstein_at_most(&b[..n], 1.01, 8), Some(true));
        assert_eq!(bernstein_at_most(&b[..n], 0.99, 8), Some(false));
        assert_eq!(bernstein_at_most(&b[..n], 2.5, 0), Some(true));
        assert_eq!(bernstein_at_most(&b[..n], -0.5, 0), Some(false));
    }

    #[test]
    fn bernstein_encloses() {
        let c = [0.3, -2.0, 1.0, 4.0, -3.0, 0.5];
        let (lo, hi) = bernstein_range(&c, 1.3);
        for i in 0..=1000 {
            let v = eval(&c, 1.3 * i as f64 / 1000.0);
            assert!(v >= lo - 1e-12 && v <= hi + 1e-12);
        }
        let mut b = [0.0; MAX_DEGREE + 1];
        let n = bernstein(&c, 1.3, &mut b);
        assert_eq!(n, 6);
        assert!((b[0] - eval(&c, 0.0)).abs() < 1e-12);
        assert!((b[5] - eval(&c, 1.3)).abs() < 1e-12);
    }
}
