//! Screen-space geometry for hovering and picking, and the point of a bar under the pointer.

use egui::{Pos2, Vec2};
use nalgebra::Vector3;

use crate::camera::Ray;

/// Distance (px) from `p` to the segment `a`–`b`.
pub fn segment_distance(p: Pos2, a: Pos2, b: Pos2) -> f32 {
    let ab: Vec2 = b - a;
    let len2 = ab.length_sq();
    let t = if len2 > 1e-9 {
        ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * t - p).length()
}

/// Distance (px) from `p` to a polyline.
pub fn polyline_distance(p: Pos2, line: &[Pos2]) -> f32 {
    match line {
        [] => f32::INFINITY,
        [only] => (*only - p).length(),
        _ => line
            .windows(2)
            .map(|w| segment_distance(p, w[0], w[1]))
            .fold(f32::INFINITY, f32::min),
    }
}

/// The distance along the bar `from -> to` (m, clamped to the bar) of its point closest to `ray`.
pub fn along_bar(ray: &Ray, from: [f32; 3], to: [f32; 3]) -> f32 {
    let a = Vector3::from(from);
    let axis = Vector3::from(to) - a;
    let len = axis.norm();
    if len < 1e-9 {
        return 0.0;
    }
    let d = axis / len;
    let w0 = a - ray.origin;
    let b = d.dot(&ray.dir);
    let denom = 1.0 - b * b;
    let s = if denom > 1e-9 {
        (b * ray.dir.dot(&w0) - d.dot(&w0)) / denom
    } else {
        -d.dot(&w0)
    };
    s.clamp(0.0, len)
}

/// Where `ray` meets the plane through `point` with normal `normal` (not necessarily unit);
/// `None` where the ray runs along the plane (within 0.06°) or meets it behind its origin. A bar's end is
/// dragged in the plane through it facing the camera: the pointer moves it on the screen
/// without changing its depth.
pub fn on_plane(ray: &Ray, point: [f32; 3], normal: Vector3<f32>) -> Option<[f32; 3]> {
    let denom = normal.dot(&ray.dir);
    if denom.abs() < 1e-3 * normal.norm() {
        return None;
    }
    let s = normal.dot(&(Vector3::from(point) - ray.origin)) / denom;
    (s >= 0.0).then(|| (ray.origin + ray.dir * s).into())
}

/// The point at distance `at_m` along the bar `from -> to`.
pub fn bar_point(from: [f32; 3], to: [f32; 3], at_m: f32) -> [f32; 3] {
    let a = Vector3::from(from);
    let axis = Vector3::from(to) - a;
    let p = match axis.try_normalize(1e-9) {
        Some(d) => a + d * at_m,
        None => a,
    };
    p.into()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ray_meets_a_plane_where_it_crosses_it_and_not_behind_or_along_it() {
        let ray = Ray {
            origin: Vector3::new(0.0, 0.0, 10.0),
            dir: Vector3::new(0.6, 0.0, -0.8),
        };
        let normal = Vector3::new(0.0, 0.0, 2.0);
        let hit = on_plane(&ray, [5.0, 7.0, 2.0], normal).expect("crosses z = 2");
        // 8 m down at 0.8 a metre: 10 m along the ray, 6 m across.
        for (got, want) in hit.iter().zip([6.0, 0.0, 2.0]) {
            assert!((got - want).abs() < 1e-5, "{hit:?}");
        }
        assert_eq!(
            on_plane(&ray, [0.0, 0.0, 12.0], normal),
            None,
            "behind the eye"
        );
        assert_eq!(
            on_plane(&ray, [0.0, 0.0, 2.0], Vector3::new(0.8, 0.0, 0.6)),
            None,
            "along it"
        );
    }

    #[test]
    fn distances_to_segments() {
        let (a, b) = (Pos2::new(0.0, 0.0), Pos2::new(10.0, 0.0));
        assert_eq!(segment_distance(Pos2::new(5.0, 3.0), a, b), 3.0);
        assert_eq!(segment_distance(Pos2::new(-4.0, 3.0), a, b), 5.0);
        assert_eq!(polyline_distance(Pos2::new(0.0, 1.0), &[]), f32::INFINITY);
    }

    #[test]
    fn the_ray_meets_the_bar_where_it_crosses() {
        let ray = Ray {
            origin: Vector3::new(2.0, 0.0, 5.0),
            dir: -Vector3::z(),
        };
        let s = along_bar(&ray, [0.0, 0.0, 1.0], [4.0, 0.0, 1.0]);
        assert!((s - 2.0).abs() < 1e-5);
        let clamped = along_bar(&ray, [3.0, 0.0, 1.0], [4.0, 0.0, 1.0]);
        assert_eq!(clamped, 0.0);
        assert_eq!(bar_point([0.0; 3], [2.0, 0.0, 0.0], 0.5), [0.5, 0.0, 0.0]);
    }
}
