//! Capstan friction of a rope wound on a bar (paper §IV-B, eq. 7) and the winding angle θ(t)
//! that enters the knot model (eq. 8).
//!
//! A rope wound by an angle `θ` (rad) on a cylinder with static friction coefficient `μ` holds
//! without slipping while the larger end force `S_high` stays below `S_low exp(μ|θ|)`.
//! Pure arithmetic: no I/O; only [`winding_angle`] and [`contact_angle`] allocate (their
//! results).

use nalgebra::{Point3, Vector3};

/// Capstan amplification `exp(μ |θ|)` (dimensionless) for friction coefficient `mu`
/// (dimensionless, normally ≥ 0) and winding angle `theta` (rad, either sign).
///
/// NaN inputs give NaN; very large `μ|θ|` gives `+∞`. Cost: one `exp`.
pub fn capstan_ratio(mu: f64, theta: f64) -> f64 {
    (mu * theta.abs()).exp()
}

/// Whether a rope wound by `theta` (rad) on a bar with friction coefficient `mu` holds without
/// slipping under end forces `s_low` and `s_high` (N): `s_high < s_low · exp(μ |θ|)` (eq. 7).
///
/// The test is made against the larger of the two forces, so the argument order does not
/// matter. The inequality is strict: with no winding, even equal forces are reported as
/// slipping (the boundary of eq. 7). Any NaN input gives `false`. Cost: one `exp`.
pub fn holds(s_low: f64, s_high: f64, mu: f64, theta: f64) -> bool {
    let (lo, hi) = if s_low <= s_high {
        (s_low, s_high)
    } else {
        (s_high, s_low)
    };
    hi < lo * capstan_ratio(mu, theta)
}

/// Accumulated signed angle (rad) that `path` sweeps around the axis through `axis_point` along
/// `axis_dir`, measured in the plane orthogonal to the axis: the θ(t) of eq. 8 for a rope wound
/// on the bar as the vehicle flies around it.
///
/// Returns one value per path point: `0` at the first point, then the running sum of the
/// signed angles (each in `(−π, π]`) between the projections of consecutive points, so the
/// result is unwrapped (two turns of a helix give `±4π`). Positive is counter-clockwise about
/// `axis_dir` (right-hand rule). Points on the axis (zero projection) or with non-finite
/// coordinates contribute nothing: the next angle is measured from the last usable point.
/// A zero or non-finite `axis_dir` gives all zeros. The result never contains NaN.
///
/// The angle between consecutive samples is taken as the smaller one, so the path must be
/// sampled finely enough that each step turns by less than π. Cost: O(n), one allocation.
pub fn winding_angle(
    axis_point: &Point3<f64>,
    axis_dir: &Vector3<f64>,
    path: &[Point3<f64>],
) -> Vec<f64> {
    windings(axis_point, axis_dir, path).collect()
}

/// How far (rad) the winding must go back from its furthest point before the rope lies on the
/// bar as a new passage: a quarter turn, the rope then bearing on another face of the bar.
/// A smaller reversal is a wiggle of the vehicle that neither lays nor lifts rope.
pub const PASSAGE_REVERSAL_RAD: f64 = std::f64::consts::FRAC_PI_2;

/// The rope's contact angle (rad) on the bar at each value of a running winding angle
/// (from [`winding_angle`]): the wrap of the rope's passages, θ of eq. 8 and 7.
///
/// A passage winds one way; its contact is its net winding. The path only lays a new passage
/// once it goes back more than `reversal` (rad, see [`PASSAGE_REVERSAL_RAD`]) from the
/// passage's furthest point, and that passage counts from there, so motion that does not wind
/// the rope (a vehicle swinging back and forth on one face of the bar, a join's zig-zag) adds
/// nothing, while a knot's return around the bar (the munter hitch's second passage) adds its
/// own wrap. The result starts at 0, never decreases, is continuous in the winding, and never
/// exceeds the winding's total variation (equal to it when every reversal is longer than
/// `reversal`, equal to `|θ_last − θ_first|` for a monotone winding). A negative or NaN
/// `reversal` counts every reversal; non-finite windings are skipped. Cost: O(n), one allocation.
pub fn contact_angle(winding: &[f64], reversal: f64) -> Vec<f64> {
    let reversal = if reversal > 0.0 { reversal } else { 0.0 };
    let mut contact = 0.0;
    // The furthest winding of the current passage and its sense (0 before any motion).
    let mut furthest = winding.first().copied().unwrap_or(0.0);
    let mut sense = 0.0_f64;
    winding
        .iter()
        .map(|&w| {
            let ahead = (w - furthest) * sense;
            if !w.is_finite() {
                // Nothing to learn from this point.
            } else if sense == 0.0 {
                if w != furthest {
                    sense = (w - furthest).signum();
                    contact += (w - furthest).abs();
                    furthest = w;
                }
            } else if ahead > 0.0 {
                contact += ahead;
                furthest = w;
            } else if -ahead > reversal {
                // A new passage the other way, counted from a quarter turn back.
                contact += -ahead - reversal;
                sense = -sense;
                furthest = w;
            }
            contact
        })
        .collect()
}

/// The running winding angle at each point of `path` (see [`winding_angle`]).
fn windings<'a>(
    axis_point: &'a Point3<f64>,
    axis_dir: &Vector3<f64>,
    path: &'a [Point3<f64>],
) -> impl Iterator<Item = f64> + 'a {
    let norm = axis_dir.norm();
    // A zero or non-finite axis winds nothing: every point projects to nothing usable.
    let e = if norm.is_finite() && norm > 0.0 {
        Some(axis_dir / norm)
    } else {
        None
    };
    let mut last: Option<Vector3<f64>> = None;
    let mut theta = 0.0;
    path.iter().map(move |p| {
        let Some(e) = e else {
            return 0.0;
        };
        let v = p - axis_point;
        let perp = v - e * v.dot(&e);
        let len = perp.norm();
        if len.is_finite() && len > 0.0 {
            let u = perp / len;
            if let Some(prev) = last {
                let step = e.dot(&prev.cross(&u)).atan2(prev.dot(&u));
                if step.is_finite() {
                    theta += step;
                }
            }
            last = Some(u);
        }
        theta
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn capstan_values() {
        assert_eq!(capstan_ratio(0.3, 0.0), 1.0);
        assert!((capstan_ratio(0.3, PI) - (0.3 * PI).exp()).abs() < 1e-15);
        assert_eq!(capstan_ratio(0.3, -PI), capstan_ratio(0.3, PI));
        // μ = 0.5, one full turn: amplification e^π ≈ 23.14.
        assert!((capstan_ratio(0.5, 2.0 * PI) - 23.140_692_632_779_27).abs() < 1e-12);
        // 1 N holds 20 N but not 24 N after one turn with μ = 0.5.
        assert!(holds(1.0, 20.0, 0.5, 2.0 * PI));
        assert!(!holds(1.0, 24.0, 0.5, 2.0 * PI));
        assert!(holds(20.0, 1.0, 0.5, -2.0 * PI));
        assert!(!holds(1.0, 1.0, 0.5, 0.0));
        assert!(!holds(f64::NAN, 1.0, 0.5, 1.0));
    }

    fn helix(turns: f64, n: usize, sense: f64) -> Vec<Point3<f64>> {
        (0..=n)
            .map(|i| {
                let t = turns * 2.0 * PI * i as f64 / n as f64;
                Point3::new(
                    0.3 * i as f64 / n as f64,
                    0.5 * (sense * t).cos(),
                    0.5 * (sense * t).sin(),
                )
            })
            .collect()
    }

    #[test]
    fn helix_two_turns() {
        let o = Point3::origin();
        let x = Vector3::x();
        let th = winding_angle(&o, &x, &helix(2.0, 400, 1.0));
        assert_eq!(th[0], 0.0);
        assert!((th[400] - 4.0 * PI).abs() < 1e-9);
        let th = winding_angle(&o, &x, &helix(2.0, 400, -1.0));
        assert!((th[400] + 4.0 * PI).abs() < 1e-9);
        // Reversed axis flips the sign.
        let th = winding_angle(&o, &(-3.0 * x), &helix(2.0, 400, 1.0));
        assert!((th[400] + 4.0 * PI).abs() < 1e-9);
    }

    #[test]
    fn straight_pass_over_bar() {
        // Bar along y at height 0; the path flies over it at height 1 from x = −1e6 to 1e6.
        let path: Vec<_> = (0..=2000)
            .map(|i| Point3::new(-1e6 + 1e3 * i as f64, 5.0, 1.0))
            .collect();
        let th = winding_angle(&Point3::origin(), &Vector3::y(), &path);
        let last = th[path.len() - 1];
        assert!((last.abs() - PI).abs() < 1e-5, "{last}");
        assert!(
            th.windows(2)
                .all(|w| w[1] * last.signum() >= w[0] * last.signum())
        );
    }

    #[test]
    fn contact_counts_passages_not_wiggles() {
        let q = PASSAGE_REVERSAL_RAD;
        let contact = |w: &[f64]| contact_angle(w, q);
        // A monotone winding: its net angle, either sense.
        assert_eq!(contact(&[0.0, -1.0, -3.0]), vec![0.0, 1.0, 3.0]);
        // Back by less than a quarter turn and on again: only the furthest winding counts.
        assert_eq!(contact(&[0.0, 2.0, 1.0, 2.5]), vec![0.0, 2.0, 2.0, 2.5]);
        // Back by a full turn: a new passage, counted from a quarter turn back.
        let back = contact(&[0.0, 2.0 * PI, PI, 0.0]);
        assert!((back[2] - (2.0 * PI + PI - q)).abs() < 1e-12, "{back:?}");
        assert!(
            (back[3] - (2.0 * PI + 2.0 * PI - q)).abs() < 1e-12,
            "{back:?}"
        );
        // With no hysteresis it is the total variation.
        assert_eq!(
            contact_angle(&[0.0, 2.0, 1.0, 2.5], 0.0),
            vec![0.0, 2.0, 3.0, 4.5]
        );
        // A standing start and bad values add nothing.
        assert_eq!(
            contact(&[1.0, 1.0, f64::NAN, 0.5]),
            vec![0.0, 0.0, 0.0, 0.5]
        );
        assert!(contact(&[]).is_empty());
    }

    #[test]
    fn contact_of_a_path_that_swings_on_one_face() {
        // A vehicle swinging ±0.3 rad above a bar along x (as a join's zig-zag does) after
        // winding half a turn on it: the contact stays at half a turn.
        let o = Point3::origin();
        let mut path: Vec<_> = (0..=100)
            .map(|i| {
                let a = -PI / 2.0 + PI * i as f64 / 100.0;
                Point3::new(0.0, a.cos(), a.sin())
            })
            .collect();
        path.extend((0..=200).map(|i| {
            let a = PI / 2.0 + 0.3 * (i as f64 * 0.2).sin();
            Point3::new(0.0, a.cos(), a.sin())
        }));
        let wound = winding_angle(&o, &Vector3::x(), &path);
        let c = contact_angle(&wound, PASSAGE_REVERSAL_RAD);
        let last = c.last().copied().unwrap_or(0.0);
        assert!((last - PI - 0.3).abs() < 1e-3, "{last}");
        // The running sum of |Δθ| counted the swinging as winding: many times more.
        let variation: f64 = wound.windows(2).map(|w| (w[1] - w[0]).abs()).sum();
        assert!(variation > 3.0 * last, "{variation}");
    }

    #[test]
    fn degenerate_inputs() {
        let o = Point3::origin();
        let path = [
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 0.0, 7.0), // on the axis (z)
            Point3::new(f64::NAN, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
        ];
        let th = winding_angle(&o, &Vector3::z(), &path);
        assert_eq!(th.len(), 4);
        assert_eq!(&th[..3], &[0.0, 0.0, 0.0]);
        assert!((th[3] - PI / 2.0).abs() < 1e-15);
        assert_eq!(winding_angle(&o, &Vector3::zeros(), &path), vec![0.0; 4]);
        assert_eq!(
            winding_angle(&o, &Vector3::new(f64::NAN, 0.0, 0.0), &path),
            vec![0.0; 4]
        );
        assert!(winding_angle(&o, &Vector3::z(), &[]).is_empty());
    }
}
