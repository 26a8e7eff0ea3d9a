//! What the 3D view shows for a scene: the mesh (bars, ropes coloured by tension, knots,
//! flight paths coloured by verdict, the selected knot's plane and points, vehicles and the
//! rope laid behind them at the timeline's time) and where each element is, for labels and
//! picking. Everything is read off the server's scene; nothing is computed but interpolation.

use std::collections::BTreeMap;

use flyknot::output::scene::{Scene, SceneLink, ScenePath};
use flyknot::output::simulated::ViewFrame;

use crate::editor::Selection;
use crate::mesh::{Detail, Mesh};
use crate::palette;
use crate::timeline;

/// The scale of a scene: its bounding sphere.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extent {
    /// Centre (m).
    pub center: [f32; 3],
    /// Radius (m).
    pub radius: f32,
}

/// The bounding sphere of bars, knots and ropes.
pub fn extent(scene: &Scene) -> Extent {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    let mut add = |p: [f32; 3]| {
        for k in 0..3 {
            if p[k].is_finite() {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
    };
    for b in &scene.bars {
        add(b.from);
        add(b.to);
    }
    for l in &scene.links {
        if let Some(c) = &l.catenary {
            c.points
                .chunks_exact(3)
                .for_each(|p| add([p[0], p[1], p[2]]));
        }
    }
    if lo[0] > hi[0] {
        return Extent {
            center: [0.0; 3],
            radius: 5.0,
        };
    }
    let center = [0, 1, 2].map(|k| (lo[k] + hi[k]) * 0.5);
    let d = [0, 1, 2].map(|k| hi[k] - lo[k]);
    let radius = ((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() * 0.5).max(1.0);
    Extent { center, radius }
}

/// The range of rope tensions in a scene (N), for the colour scale: from zero (slack) to the
/// largest tension.
pub fn tension_range(scene: &Scene) -> (f32, f32) {
    let mut lo: f32 = 0.0;
    let mut hi = f32::NEG_INFINITY;
    for c in scene.links.iter().filter_map(|l| l.catenary.as_ref()) {
        for t in [c.tension_from_n, c.tension_to_n, c.horizontal_tension_n] {
            if t.is_finite() {
                lo = lo.min(t);
                hi = hi.max(t);
            }
        }
    }
    if hi.is_finite() { (lo, hi) } else { (0.0, 0.0) }
}

/// The tension (N) at each point of a catenary: `T = H + w (z - z_lowest)`, with the rope's
/// weight per metre `w` read off the end tensions the server computed.
pub fn tensions_along(link: &SceneLink) -> Vec<f32> {
    let Some(c) = &link.catenary else {
        return Vec::new();
    };
    let zs: Vec<f32> = c.points.chunks_exact(3).map(|p| p[2]).collect();
    let (Some(&z_from), Some(&z_to)) = (zs.first(), zs.last()) else {
        return Vec::new();
    };
    let z_min = zs.iter().copied().fold(f32::INFINITY, f32::min);
    let h = c.horizontal_tension_n;
    let (dz, dt) = if z_from - z_min >= z_to - z_min {
        (z_from - z_min, c.tension_from_n - h)
    } else {
        (z_to - z_min, c.tension_to_n - h)
    };
    let w = if dz > 1e-6 { dt / dz } else { 0.0 };
    zs.iter().map(|z| h + w * (z - z_min)).collect()
}

/// The lowest point of a catenary below its chord, where its sag is labelled.
pub fn sag_point(link: &SceneLink) -> Option<[f32; 3]> {
    let c = link.catenary.as_ref()?;
    let pts: Vec<[f32; 3]> = c
        .points
        .chunks_exact(3)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    let (a, b) = (*pts.first()?, *pts.last()?);
    let n = pts.len().max(2) as f32 - 1.0;
    pts.iter()
        .enumerate()
        .map(|(i, p)| {
            let f = i as f32 / n;
            (a[2] + (b[2] - a[2]) * f - p[2], *p)
        })
        .max_by(|x, y| x.0.total_cmp(&y.0))
        .map(|(_, p)| p)
}

/// When each knot is finished on each vehicle's timeline: knot id -> (vehicle, time s).
fn knot_done_times(scene: &Scene) -> BTreeMap<String, (usize, f32)> {
    let mut done = BTreeMap::new();
    for (vi, v) in scene.vehicles.iter().enumerate() {
        for p in &v.pieces {
            if let Some(k) = &p.knot {
                let e = done.entry(k.clone()).or_insert((vi, p.t_end));
                e.1 = e.1.max(p.t_end);
            }
        }
    }
    done
}

/// How the mesh looks: what is selected, the time shown, the simulated ropes.
#[derive(Debug, Clone, PartialEq)]
pub struct Look<'a> {
    /// The selection.
    pub selection: Option<&'a Selection>,
    /// The timeline's time; `None` shows the finished structure.
    pub t: Option<f32>,
    /// The simulated ropes to draw: the simulation's frame at the time shown.
    pub simulated: Option<&'a ViewFrame>,
    /// How finely ropes are drawn.
    pub detail: Detail,
}

/// Display sizes derived from the scene's extent (m), so thin bars and ropes stay visible.
struct Sizes {
    bar: f32,
    rope: f32,
    knot: f32,
    vehicle: f32,
}

/// The radius ropes of a scene of extent `ext` are drawn with (m).
pub fn rope_radius(ext: &Extent) -> f32 {
    sizes(ext).rope
}

fn sizes(ext: &Extent) -> Sizes {
    let r = ext.radius;
    Sizes {
        bar: r * 0.008,
        rope: r * 0.0045,
        knot: r * 0.014,
        vehicle: r * 0.02,
    }
}

/// The mesh of a scene.
pub fn mesh(scene: &Scene, look: &Look<'_>) -> Mesh {
    let ext = extent(scene);
    let size = sizes(&ext);
    let mut m = Mesh::default();
    let step = if ext.radius > 30.0 { 5.0 } else { 1.0 };
    let half = ((ext.radius * 1.5 / step).ceil() as i32).clamp(4, 60);
    m.grid([ext.center[0], ext.center[1]], step, half, palette::GRID);
    let major = step * 5.0;
    m.grid(
        [ext.center[0], ext.center[1]],
        major,
        (half / 5).max(1),
        palette::GRID_MAJOR,
    );
    let selected = |s: Selection| look.selection == Some(&s);
    for b in &scene.bars {
        let color = if selected(Selection::Bar(b.id.clone())) {
            palette::SELECTED
        } else {
            palette::BAR
        };
        m.cylinder(b.from, b.to, b.radius_m.max(size.bar), color);
    }
    let (lo, hi) = tension_range(scene);
    let done = knot_done_times(scene);
    for l in &scene.links {
        let finished = match (look.t, done.get(&l.to)) {
            (Some(t), Some(&(_, end))) => t >= end,
            _ => true,
        };
        let radius = if selected(Selection::Link(l.id.clone())) {
            size.rope * 2.2
        } else {
            size.rope
        };
        match &l.catenary {
            Some(c) if finished => {
                let colors: Vec<[u8; 4]> = tensions_along(l)
                    .iter()
                    .map(|&t| palette::tension(t, lo, hi))
                    .collect();
                m.tube(&c.points, radius, &colors, look.detail);
            }
            Some(_) => {}
            None if finished => {
                // No catenary: the rope cannot span its chord; draw the chord in red.
                if let (Some(a), Some(b)) = (knot_pos(scene, &l.from), knot_pos(scene, &l.to)) {
                    let pts = [a, b].concat();
                    m.tube(&pts, radius, &[palette::ROPE_SLACKLESS], look.detail);
                }
            }
            None => {}
        }
    }
    for k in &scene.knots {
        let Some(p) = k.plane.map(|p| p.origin) else {
            continue;
        };
        let color = if selected(Selection::Knot(k.id.clone())) {
            palette::SELECTED
        } else if k.ok {
            palette::KNOT_OK
        } else {
            palette::KNOT_BAD
        };
        m.marker(p, size.knot, color);
    }
    if let Some(Selection::Knot(id)) = look.selection {
        knot_plane(&mut m, scene, id, &ext);
    }
    for (vi, v) in scene.vehicles.iter().enumerate() {
        // Coarse, a path keeps only the samples it needs to stay within about a pixel.
        path_lines(&mut m, v, look.detail.tolerance(size.rope));
        if let Some(t) = look.t {
            let ctx = Ctx {
                scene,
                done: &done,
                size: &size,
                range: (lo, hi),
            };
            vehicle_at(&mut m, &ctx, vi, v, t);
        }
    }
    if let Some(frame) = look.simulated {
        for rope in &frame.ropes {
            m.tube(rope, size.rope * 0.8, &[palette::SIMULATED], look.detail);
        }
    }
    m
}

/// The marker of a knot being dragged, where it would go (`at`, m): drawn over the scene's
/// mesh, so that dragging does not rebuild it.
pub fn ghost(scene: &Scene, at: [f32; 3]) -> Mesh {
    let size = sizes(&extent(scene));
    let mut m = Mesh::default();
    m.marker(at, size.knot * 1.3, palette::SELECTED);
    m
}

/// A knot's position: its plane's origin (on the bar axis).
pub fn knot_pos(scene: &Scene, id: &str) -> Option<[f32; 3]> {
    let k = scene.knots.iter().find(|k| k.id == id)?;
    k.plane.map(|p| p.origin)
}

fn knot_plane(m: &mut Mesh, scene: &Scene, id: &str, ext: &Extent) {
    let Some(k) = scene.knots.iter().find(|k| k.id == id) else {
        return;
    };
    let Some(plane) = k.plane else {
        return;
    };
    let s = ext.radius * 0.12;
    let o = plane.origin;
    let corner = |a: f32, b: f32| [0, 1, 2].map(|i| o[i] + plane.e_bar[i] * a + plane.e_ad[i] * b);
    let quad = [corner(-s, -s), corner(s, -s), corner(s, s), corner(-s, s)];
    for i in 0..4 {
        m.line(quad[i], quad[(i + 1) % 4], palette::PLANE_EDGE);
    }
    m.line(o, corner(0.0, s), palette::PLANE_EDGE);
    if let Some(points) = k.points {
        for p in points {
            m.marker(p, ext.radius * 0.008, palette::PLANE_EDGE);
        }
    }
    let mut visits: Vec<f32> = Vec::with_capacity(k.visit_points.len());
    visits.extend_from_slice(&k.visit_points);
    m.polyline(&visits, palette::PLANE_EDGE);
}

fn path_lines(m: &mut Mesh, v: &ScenePath, tolerance: f32) {
    let n = v.samples();
    for (i, piece) in v.pieces.iter().enumerate() {
        let start = piece.first_sample as usize;
        let end = v
            .pieces
            .get(i + 1)
            .map_or(n, |next| next.first_sample as usize + 1)
            .min(n);
        if let Some(pts) = v.points.get(3 * start..3 * end) {
            let color = if piece.ok {
                palette::PATH_OK
            } else {
                palette::PATH_BAD
            };
            m.polyline_within(pts, tolerance, color);
        }
    }
}

/// What drawing a vehicle at a time needs to know of the whole scene.
struct Ctx<'a> {
    scene: &'a Scene,
    done: &'a BTreeMap<String, (usize, f32)>,
    size: &'a Sizes,
    range: (f32, f32),
}

fn vehicle_at(m: &mut Mesh, ctx: &Ctx<'_>, vi: usize, v: &ScenePath, t: f32) {
    let Ctx {
        scene,
        done,
        size,
        range,
    } = *ctx;
    let Some(s) = timeline::sample(v, t) else {
        return;
    };
    m.marker(s.pos, size.vehicle, palette::VEHICLE);
    if s.heading != [0.0; 3] {
        let tip = [0, 1, 2].map(|k| s.pos[k] + s.heading[k] * size.vehicle * 3.0);
        m.cone(s.pos, tip, size.vehicle * 0.8, palette::SELECTED);
    }
    // The rope paid out behind the vehicle: from the last knot it finished (or the link's
    // start knot) along the flown path to where it is now.
    let Some(link) = scene.links.iter().find(|l| {
        let to = done.get(&l.to);
        to.is_some_and(|&(owner, end)| owner == vi && t < end)
            && done.get(&l.from).is_none_or(|&(_, end)| t >= end)
    }) else {
        return;
    };
    let start_t = done.get(&link.from).map_or_else(
        || {
            let first = done.get(&link.to).map_or(0.0, |&(_, end)| end);
            done.values()
                .filter(|&&(owner, end)| owner == vi && end <= first && end <= t)
                .map(|&(_, end)| end)
                .fold(0.0, f32::max)
        },
        |&(_, end)| end,
    );
    let Some(from) = knot_pos(scene, &link.from) else {
        return;
    };
    let mut pts: Vec<f32> = from.to_vec();
    let n = v.samples();
    for i in 0..=s.index.min(n.saturating_sub(1)) {
        let (Some(ti), Some(p)) = (v.time(i), v.points.get(3 * i..3 * i + 3)) else {
            continue;
        };
        if ti > start_t {
            pts.extend_from_slice(p);
        }
    }
    pts.extend_from_slice(&s.pos);
    let color = palette::tension(s.rope_force, range.0, range.1);
    m.tube(&pts, size.rope, &[color], Detail::Full);
}

#[cfg(test)]
mod tests {
    use super::*;
    use flyknot::output::scene::SceneCatenary;

    fn link(points: Vec<f32>, from: f32, to: f32, h: f32) -> SceneLink {
        SceneLink {
            id: "a->b".into(),
            rope: "r".into(),
            from: "a".into(),
            to: "b".into(),
            length_m: 1.0,
            chord_m: 1.0,
            catenary: Some(SceneCatenary {
                points,
                tension_from_n: from,
                tension_to_n: to,
                horizontal_tension_n: h,
                sag_m: 0.1,
            }),
            ok: true,
        }
    }

    #[test]
    fn tension_grows_with_height_above_the_lowest_point() {
        let l = link(
            vec![0.0, 0.0, 2.0, 1.0, 0.0, 1.0, 2.0, 0.0, 1.5],
            3.0,
            2.0,
            1.0,
        );
        let t = tensions_along(&l);
        assert_eq!(t, vec![3.0, 1.0, 2.0]);
        assert_eq!(sag_point(&l), Some([1.0, 0.0, 1.0]));
    }
}
