//! Triangle and line geometry built on the CPU for the 3D view: cylinders for bars, tubes for
//! ropes, small spheres for knots and vehicles, lines for the grid and flight paths.

use bytemuck::{Pod, Zeroable};
use nalgebra::Vector3;

/// Sides of a bar cylinder.
const BAR_SIDES: usize = 16;
/// Sides of a rope tube.
const TUBE_SIDES: usize = 8;
/// Sides of a rope tube drawn a few pixels across ([`Detail::Coarse`]): the same look at that
/// size, for half the vertices.
const COARSE_TUBE_SIDES: usize = 4;

/// How finely ropes are drawn: coarsely when they are a few pixels across on the screen (a
/// whole design of a thousand knots framed), where the vertices of fine tubes cost a software
/// rasterizer most of its frame and show nothing more.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Detail {
    /// Round tubes.
    #[default]
    Full,
    /// Tubes of four sides.
    Coarse,
}

impl Detail {
    /// The detail for ropes `radius_px` pixels thick on the screen, coming from `self`: coarse
    /// under 2 pixels, full over 2.5 (between them it stays, so that zooming across the
    /// threshold does not rebuild the mesh back and forth).
    pub fn for_radius_px(self, radius_px: f32) -> Detail {
        if radius_px < 2.0 {
            Detail::Coarse
        } else if radius_px > 2.5 {
            Detail::Full
        } else {
            self
        }
    }

    /// How far (m) a polyline drawn at this detail may stray from its points, beside ropes
    /// drawn with radius `radius` (m): half of it coarse (about a pixel at the camera target's
    /// distance), nothing at full detail.
    pub fn tolerance(self, radius: f32) -> f32 {
        match self {
            Detail::Full => 0.0,
            Detail::Coarse => radius / 2.0,
        }
    }
}

/// One vertex: position (m), normal (zero for unlit lines) and sRGB colour.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct Vertex {
    /// Position, world frame (m).
    pub pos: [f32; 3],
    /// Unit normal, or zero for geometry drawn unlit.
    pub normal: [f32; 3],
    /// Colour, sRGB with alpha.
    pub color: [u8; 4],
}

/// Geometry of one frame: an indexed triangle list and a line list.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Mesh {
    /// Triangle vertices.
    pub tri_vertices: Vec<Vertex>,
    /// Triangle indices, three per triangle.
    pub tri_indices: Vec<u32>,
    /// Line vertices, two per segment.
    pub lines: Vec<Vertex>,
}

/// The indices of the points of the polyline `points` (packed `x y z`) that keep it within
/// `tolerance` (m) of every point left out (Douglas–Peucker), in order, its ends always.
/// Cost: O(n log n) typically, O(n²) at worst.
pub fn simplified(points: &[f32], tolerance: f32) -> Vec<usize> {
    let n = points.len() / 3;
    let at = |i: usize| {
        points
            .get(3 * i..3 * i + 3)
            .map_or(Vector3::zeros(), |c| Vector3::new(c[0], c[1], c[2]))
    };
    if n < 3 {
        return (0..n).collect();
    }
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    let mut spans = vec![(0, n - 1)];
    while let Some((a, b)) = spans.pop() {
        let (pa, pb) = (at(a), at(b));
        let chord = pb - pa;
        let len2 = chord.norm_squared();
        let distance = |p: Vector3<f32>| {
            let t = if len2 > 0.0 {
                ((p - pa).dot(&chord) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (p - (pa + chord * t)).norm()
        };
        let far = (a + 1..b)
            .map(|i| (i, distance(at(i))))
            .max_by(|x, y| x.1.total_cmp(&y.1));
        if let Some((i, d)) = far
            && d > tolerance
        {
            keep[i] = true;
            spans.push((a, i));
            spans.push((i, b));
        }
    }
    (0..n).filter(|i| keep[*i]).collect()
}

/// The points of the polyline `points` (packed `x y z`) that [`simplified`] keeps within
/// `tolerance` (m), and the colour of each (of `colors`, one per point, the last for the
/// rest; none if `colors` is empty).
fn thinned(points: &[f32], colors: &[[u8; 4]], tolerance: f32) -> (Vec<f32>, Vec<[u8; 4]>) {
    let kept = simplified(points, tolerance);
    let mut pts = Vec::with_capacity(3 * kept.len());
    let mut cols = Vec::with_capacity(kept.len());
    for i in kept {
        pts.extend(points.get(3 * i..3 * i + 3).unwrap_or_default());
        cols.extend(colors.get(i).or(colors.last()));
    }
    (pts, cols)
}

fn v3(p: [f32; 3]) -> Vector3<f32> {
    Vector3::new(p[0], p[1], p[2])
}

/// The unit circle in `N` steps: `(cos, sin)` of `i/N` of a turn, worked out once per shape
/// instead of once per vertex.
fn circle<const N: usize>() -> [(f32, f32); N] {
    std::array::from_fn(|i| {
        let t = i as f32 / N as f32 * std::f32::consts::TAU;
        (t.cos(), t.sin())
    })
}

/// Two unit vectors orthogonal to `axis` (unit) and to each other.
fn basis(axis: &Vector3<f32>) -> (Vector3<f32>, Vector3<f32>) {
    let helper = if axis.z.abs() < 0.9 {
        Vector3::z()
    } else {
        Vector3::x()
    };
    let u = axis.cross(&helper).normalize();
    let w = axis.cross(&u);
    (u, w)
}

impl Mesh {
    /// The index the next triangle vertex gets.
    fn base(&self) -> u32 {
        u32::try_from(self.tri_vertices.len()).unwrap_or(u32::MAX)
    }

    fn push_tri_vertex(&mut self, pos: Vector3<f32>, normal: Vector3<f32>, color: [u8; 4]) {
        self.tri_vertices.push(Vertex {
            pos: pos.into(),
            normal: normal.into(),
            color,
        });
    }

    /// A line segment from `a` to `b`.
    pub fn line(&mut self, a: [f32; 3], b: [f32; 3], color: [u8; 4]) {
        for pos in [a, b] {
            self.lines.push(Vertex {
                pos,
                normal: [0.0; 3],
                color,
            });
        }
    }

    /// A polyline through `points` (packed `x y z`).
    pub fn polyline(&mut self, points: &[f32], color: [u8; 4]) {
        self.polyline_within(points, 0.0, color);
    }

    /// [`Mesh::polyline`] through only the points it needs to stay within `tolerance` (m) of
    /// the line (all of them for 0). Cost: O(points · log points) typically.
    pub fn polyline_within(&mut self, points: &[f32], tolerance: f32, color: [u8; 4]) {
        if tolerance > 0.0 {
            let (pts, _) = thinned(points, &[], tolerance);
            return self.polyline_within(&pts, 0.0, color);
        }
        let n = points.len() / 3;
        self.lines.reserve(2 * n.saturating_sub(1));
        let point = |i: usize| points.get(3 * i..3 * i + 3).map(|c| [c[0], c[1], c[2]]);
        for i in 1..n {
            if let (Some(a), Some(b)) = (point(i - 1), point(i)) {
                self.line(a, b, color);
            }
        }
    }

    /// A closed cylinder of `radius` around the axis `a -> b`.
    pub fn cylinder(&mut self, a: [f32; 3], b: [f32; 3], radius: f32, color: [u8; 4]) {
        let (a, b) = (v3(a), v3(b));
        let axis = b - a;
        let Some(dir) = axis.try_normalize(1e-9) else {
            return;
        };
        let (u, w) = basis(&dir);
        let base = self.base();
        let ring = circle::<BAR_SIDES>();
        for &(cos, sin) in &ring {
            let n = u * cos + w * sin;
            self.push_tri_vertex(a + n * radius, n, color);
            self.push_tri_vertex(b + n * radius, n, color);
        }
        let sides = BAR_SIDES as u32;
        for i in 0..sides {
            let j = (i + 1) % sides;
            let (a0, b0, a1, b1) = (
                base + 2 * i,
                base + 2 * i + 1,
                base + 2 * j,
                base + 2 * j + 1,
            );
            self.tri_indices.extend([a0, a1, b0, b0, a1, b1]);
        }
        for (end, normal) in [(a, -dir), (b, dir)] {
            let center = self.base();
            self.push_tri_vertex(end, normal, color);
            for &(cos, sin) in &ring {
                self.push_tri_vertex(end + (u * cos + w * sin) * radius, normal, color);
            }
            for i in 0..sides {
                let j = (i + 1) % sides;
                self.tri_indices
                    .extend([center, center + 1 + i, center + 1 + j]);
            }
        }
    }

    /// A tube of `radius` along `points` (packed `x y z`), one colour per point. Coarse,
    /// it keeps only the points it needs to stay within half its radius of the line (about a
    /// pixel at that size, at the camera target's distance).
    pub fn tube(&mut self, points: &[f32], radius: f32, colors: &[[u8; 4]], detail: Detail) {
        match detail {
            Detail::Full => self.tube_of::<TUBE_SIDES>(points, radius, colors),
            Detail::Coarse => {
                let (pts, cols) = thinned(points, colors, detail.tolerance(radius));
                self.tube_of::<COARSE_TUBE_SIDES>(&pts, radius, &cols);
            }
        }
    }

    /// [`Mesh::tube`] with `N` sides.
    fn tube_of<const N: usize>(&mut self, points: &[f32], radius: f32, colors: &[[u8; 4]]) {
        let pts: Vec<Vector3<f32>> = points
            .chunks_exact(3)
            .map(|c| Vector3::new(c[0], c[1], c[2]))
            .collect();
        if pts.len() < 2 {
            return;
        }
        let sides = N as u32;
        let ring = circle::<N>();
        self.tri_vertices.reserve(pts.len() * N);
        self.tri_indices
            .reserve(pts.len().saturating_sub(1) * N * 6);
        let mut prev_u: Option<Vector3<f32>> = None;
        let mut rings = 0u32;
        let base = self.base();
        for (i, p) in pts.iter().enumerate() {
            let next = pts.get(i + 1).unwrap_or(p);
            let before = if i == 0 { p } else { &pts[i - 1] };
            let Some(tangent) = (next - before).try_normalize(1e-9) else {
                continue;
            };
            // Carry the ring's frame along the tube so it does not twist.
            let u = match prev_u {
                Some(pu) => (pu - tangent * pu.dot(&tangent))
                    .try_normalize(1e-6)
                    .unwrap_or_else(|| basis(&tangent).0),
                None => basis(&tangent).0,
            };
            let w = tangent.cross(&u);
            prev_u = Some(u);
            let color = colors.get(i).or(colors.last()).copied().unwrap_or([255; 4]);
            for &(cos, sin) in &ring {
                let n = u * cos + w * sin;
                self.push_tri_vertex(p + n * radius, n, color);
            }
            rings += 1;
        }
        for r in 1..rings {
            let (r0, r1) = (base + (r - 1) * sides, base + r * sides);
            for s in 0..sides {
                let t = (s + 1) % sides;
                self.tri_indices
                    .extend([r0 + s, r0 + t, r1 + s, r1 + s, r0 + t, r1 + t]);
            }
        }
    }

    /// An octahedral "sphere" of `radius` at `center`: cheap and readable as a marker.
    pub fn marker(&mut self, center: [f32; 3], radius: f32, color: [u8; 4]) {
        let c = v3(center);
        let axes = [
            Vector3::x(),
            -Vector3::x(),
            Vector3::y(),
            -Vector3::y(),
            Vector3::z(),
            -Vector3::z(),
        ];
        // The eight faces, as indices into `axes`, counter-clockwise seen from outside.
        let faces = [
            [0, 2, 4],
            [2, 1, 4],
            [1, 3, 4],
            [3, 0, 4],
            [2, 0, 5],
            [1, 2, 5],
            [3, 1, 5],
            [0, 3, 5],
        ];
        for f in faces {
            let n = (axes[f[0]] + axes[f[1]] + axes[f[2]]).normalize();
            let base = self.base();
            for k in f {
                self.push_tri_vertex(c + axes[k] * radius, n, color);
            }
            self.tri_indices.extend([base, base + 1, base + 2]);
        }
    }

    /// A cone from `base` (radius `radius`) to `tip`: a vehicle's heading arrow.
    pub fn cone(&mut self, base: [f32; 3], tip: [f32; 3], radius: f32, color: [u8; 4]) {
        let (b, t) = (v3(base), v3(tip));
        let Some(dir) = (t - b).try_normalize(1e-9) else {
            return;
        };
        let (u, w) = basis(&dir);
        let first = self.base();
        self.push_tri_vertex(t, dir, color);
        for (cos, sin) in circle::<BAR_SIDES>() {
            let n = u * cos + w * sin;
            self.push_tri_vertex(b + n * radius, (n + dir * 0.5).normalize(), color);
        }
        let sides = BAR_SIDES as u32;
        for i in 0..sides {
            let j = (i + 1) % sides;
            self.tri_indices
                .extend([first, first + 1 + i, first + 1 + j]);
        }
    }

    /// Grid lines on the ground plane z = 0 around `center`, every `step` m, `half` steps out.
    pub fn grid(&mut self, center: [f32; 2], step: f32, half: i32, color: [u8; 4]) {
        let (cx, cy) = (
            (center[0] / step).round() * step,
            (center[1] / step).round() * step,
        );
        let extent = step * half as f32;
        for i in -half..=half {
            let o = step * i as f32;
            self.line(
                [cx + o, cy - extent, 0.0],
                [cx + o, cy + extent, 0.0],
                color,
            );
            self.line(
                [cx - extent, cy + o, 0.0],
                [cx + extent, cy + o, 0.0],
                color,
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn indices_stay_in_range() {
        let mut m = Mesh::default();
        m.cylinder([0.0; 3], [0.0, 0.0, 1.0], 0.1, [255; 4]);
        for detail in [Detail::Full, Detail::Coarse] {
            m.tube(
                &[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, -0.5],
                0.01,
                &[[1; 4]],
                detail,
            );
        }
        m.marker([1.0; 3], 0.1, [2; 4]);
        m.cone([0.0; 3], [1.0, 0.0, 0.0], 0.1, [3; 4]);
        let n = m.tri_vertices.len() as u32;
        assert!(m.tri_indices.iter().all(|&i| i < n));
        assert_eq!(m.tri_indices.len() % 3, 0);
    }

    #[test]
    fn degenerate_input_draws_nothing() {
        let mut m = Mesh::default();
        m.cylinder([1.0; 3], [1.0; 3], 0.1, [255; 4]);
        m.tube(&[1.0, 2.0], 0.1, &[], Detail::Full);
        assert!(m.tri_vertices.is_empty() && m.tri_indices.is_empty());
    }

    /// How far point `p` lies from the polyline `line` (packed `x y z`).
    fn off_line(p: Vector3<f32>, line: &[f32]) -> f32 {
        let pts: Vec<Vector3<f32>> = line
            .chunks_exact(3)
            .map(|c| Vector3::new(c[0], c[1], c[2]))
            .collect();
        pts.windows(2)
            .map(|w| {
                let d = w[1] - w[0];
                let t = ((p - w[0]).dot(&d) / d.norm_squared()).clamp(0.0, 1.0);
                (p - (w[0] + d * t)).norm()
            })
            .fold(f32::INFINITY, f32::min)
    }

    #[test]
    fn a_simplified_polyline_keeps_its_ends_and_stays_within_its_tolerance() {
        // A straight line keeps its two ends.
        let straight: Vec<f32> = (0..20).flat_map(|i| [i as f32 * 0.1, 0.0, 1.0]).collect();
        assert_eq!(simplified(&straight, 1e-4), vec![0, 19]);
        // A sagging curve keeps more points the tighter the tolerance, and every point left
        // out lies within the tolerance of what is kept.
        let sag: Vec<f32> = (0..33)
            .flat_map(|i| {
                let x = i as f32 / 32.0 * 10.0;
                [x, 0.0, 0.02 * (x - 5.0) * (x - 5.0)]
            })
            .collect();
        let mut counts = Vec::new();
        for tolerance in [0.1, 0.01, 0.001] {
            let kept = simplified(&sag, tolerance);
            assert_eq!((kept.first(), kept.last()), (Some(&0), Some(&32)));
            assert!(kept.windows(2).all(|w| w[0] < w[1]));
            let line: Vec<f32> = kept
                .iter()
                .flat_map(|&i| sag[3 * i..3 * i + 3].to_vec())
                .collect();
            for p in sag.chunks_exact(3) {
                let d = off_line(Vector3::new(p[0], p[1], p[2]), &line);
                assert!(d <= tolerance * 1.0001, "{d} > {tolerance}");
            }
            counts.push(kept.len());
        }
        assert!(counts[0] < counts[1] && counts[1] < counts[2], "{counts:?}");
        // Two points or fewer are kept as they are.
        assert_eq!(simplified(&[0.0, 0.0, 0.0, 1.0, 1.0, 1.0], 1.0), vec![0, 1]);
        assert!(simplified(&[], 1.0).is_empty());
    }

    #[test]
    fn a_coarse_tube_keeps_the_colour_of_each_point_it_keeps() {
        // A straight stretch (its middle point dropped), then a sharp bend (kept).
        let points = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, 0.0, 2.0, 1.0, 0.0];
        let colors = [[1; 4], [2; 4], [3; 4], [4; 4]];
        let mut m = Mesh::default();
        m.tube(&points, 0.01, &colors, Detail::Coarse);
        let rings: Vec<[u8; 4]> = m
            .tri_vertices
            .chunks(COARSE_TUBE_SIDES)
            .map(|ring| ring[0].color)
            .collect();
        assert_eq!(rings, [[1; 4], [3; 4], [4; 4]]);
        assert!(m.tri_vertices.iter().all(|v| v.color != [2; 4]));
    }

    #[test]
    fn coarse_tubes_have_half_the_vertices_and_the_detail_changes_with_hysteresis() {
        // A bend far larger than the tube: coarse keeps all three points.
        let points = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 2.0, 0.0, -0.5];
        let count = |detail| {
            let mut m = Mesh::default();
            m.tube(&points, 0.01, &[[1; 4]], detail);
            (m.tri_vertices.len(), m.tri_indices.len())
        };
        assert_eq!(count(Detail::Full), (3 * TUBE_SIDES, 2 * TUBE_SIDES * 6));
        assert_eq!(
            count(Detail::Coarse),
            (3 * COARSE_TUBE_SIDES, 2 * COARSE_TUBE_SIDES * 6)
        );
        assert_eq!(Detail::Full.for_radius_px(1.9), Detail::Coarse);
        assert_eq!(Detail::Coarse.for_radius_px(2.2), Detail::Coarse);
        assert_eq!(Detail::Full.for_radius_px(2.2), Detail::Full);
        assert_eq!(Detail::Coarse.for_radius_px(2.6), Detail::Full);
    }
}
