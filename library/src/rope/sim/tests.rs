//! Physics tests of the rope simulation against closed forms.

use std::f64::consts::{PI, TAU};

use nalgebra::Vector3;

use super::body::Body;
use super::contact::{BarShape, Friction};
use super::world::{GRAVITY, Physics, World};
use crate::rope::catenary;

fn physics(diameter: f64, mu: f64, damping: f64) -> Physics {
    Physics {
        dt: 1e-3,
        iterations: 4,
        compliance: 1e-5,
        damping_per_s: damping,
        diameter,
        friction: Friction {
            stat: mu,
            dynamic: mu,
        },
    }
}

/// A straight rope from `a` to `b` in `n` segments.
fn straight(a: Vector3<f64>, b: Vector3<f64>, n: usize) -> Vec<Vector3<f64>> {
    (0..=n).map(|i| a.lerp(&b, i as f64 / n as f64)).collect()
}

/// A rope of 0.012 N/m lying straight from `a` to `b` (a metre apart) in 50 segments of 2 cm,
/// its first point fixed if `anchored`.
fn metre_of_rope(a: Vector3<f64>, b: Vector3<f64>, anchored: bool) -> Body {
    Body::new(&straight(a, b, 50), 0.012 / GRAVITY, anchored, 0.02)
}

#[test]
fn a_rope_hanging_from_two_points_settles_on_the_catenary() {
    // 2.2 m of rope between points 2 m apart, 0.3 m apart in height: laid as a V and let go.
    let (a, b) = (Vector3::new(0.0, 0.0, 2.0), Vector3::new(2.0, 0.0, 2.3));
    let length = 2.2;
    let n = 110;
    let sag_point = Vector3::new(1.0, 0.0, 2.0 - (length * length / 4.0 - 1.0_f64).sqrt());
    let mut points = straight(a, sag_point, n / 2);
    points.extend(straight(sag_point, b, n / 2).into_iter().skip(1));
    let weight = 0.012;
    let mut body = Body::new(&points, weight / GRAVITY, true, 0.02);
    body.pin_end();
    let mut world = World::new(Vec::new(), physics(0.004, 0.0, 2.0));
    world.bodies.push(body);
    for k in 0..8000 {
        world.substep(k as f64 * 1e-3);
    }
    assert!(world.kinetic_energy() < 1e-9, "{}", world.kinetic_energy());
    let body = &world.bodies[0];
    let length: f64 = body.rest.iter().sum();
    let c = catenary::solve(2.0, 0.3, length, weight).expect("catenary");
    let simulated = body
        .x
        .iter()
        .map(|p| (a.z + p.x * 0.15) - p.z)
        .fold(0.0, f64::max);
    assert!(
        (simulated - c.sag).abs() <= 0.01 * c.sag,
        "sag {simulated} vs {}",
        c.sag
    );
    let tension = -body.lambda[0] / 1e-6;
    assert!(
        (tension - c.tension_at(0.0)).abs() <= 0.01 * c.tension_at(0.0),
        "tension {tension} vs {}",
        c.tension_at(0.0)
    );
}

/// The bar [`over_the_bar`] lays rope over: along y at height 2 m, 2 m long, of radius 2 cm
/// (`BAR_RADIUS`), for a 4 mm rope.
fn the_bar() -> BarShape {
    BarShape::new(
        Vector3::new(0.0, -1.0, 2.0),
        Vector3::new(0.0, 1.0, 2.0),
        BAR_RADIUS,
        0.002,
    )
}

/// Radius of [`the_bar`] (m).
const BAR_RADIUS: f64 = 0.02;

/// A rope over the bar along y at height 2 m: up the left side (0.5 m), half round the top at
/// `radius` (m) from the axis, down the right side, a point about every `step` (m).
fn over_the_bar(radius: f64, step: f64) -> Vec<Vector3<f64>> {
    let (side, arc) = (0.5, PI * radius);
    let count = ((2.0 * side + arc) / step).round() as usize;
    let step = (2.0 * side + arc) / count as f64;
    (0..=count)
        .map(|k| {
            let s = k as f64 * step;
            if s < side {
                Vector3::new(-radius, 0.0, 2.0 - side + s)
            } else if s < side + arc {
                let phi = PI * (1.0 - (s - side) / arc);
                Vector3::new(radius * phi.cos(), 0.0, 2.0 + radius * phi.sin())
            } else {
                Vector3::new(radius, 0.0, 2.0 - (s - side - arc))
            }
        })
        .collect()
}

/// A rope over a horizontal bar with weights `m1` and `m2` (kg) on its ends: how far the
/// heavier end has moved after `seconds` (s, at most 1; m).
fn capstan_slide(mu: f64, m1: f64, m2: f64, seconds: f64) -> f64 {
    let bar = the_bar();
    // A point every centimetre, on the bar's surface.
    let points = over_the_bar(BAR_RADIUS + 0.002, 0.01);
    let weight = 0.012;
    let mut body = Body::new(&points, weight / GRAVITY, false, 0.02);
    body.load_ends(m1, m2);
    let mut world = World::new(vec![bar], physics(0.004, mu, 0.0));
    world.bodies.push(body);
    let start = world.bodies[0].x.last().map_or(0.0, |p| p.z);
    for k in 0..(seconds * 1000.0).round() as usize {
        world.substep(k as f64 * 1e-3);
    }
    start - world.bodies[0].x.last().map_or(0.0, |p| p.z)
}

#[test]
fn a_rope_resting_on_a_bar_from_its_anchor_is_solved_once_a_substep() {
    // Anchored on top of a horizontal bar, over its far side and 0.5 m down, with 10 g on
    // its end. The anchor holds the rope on the bar whatever friction could: the run next
    // to it is held, and once the rope has come to rest no pass solves the chain twice. Nor
    // do the later passes solve it at all: the first leaves nothing for them to do.
    let bar = the_bar();
    let points: Vec<Vector3<f64>> = over_the_bar(BAR_RADIUS + 0.002, 0.02)
        .into_iter()
        .skip_while(|p| p.x < 0.0)
        .collect();
    let mut body = Body::new(&points, 0.012 / GRAVITY, true, 0.02);
    body.load_ends(0.0, 0.010);
    let p = physics(0.004, 0.35, 2.0);
    let mut world = World::new(vec![bar], p);
    world.bodies.push(body);
    let mut step = 0;
    let mut run = |world: &mut World, seconds: f64| {
        for _ in 0..(seconds / p.dt).round() as usize {
            world.substep(step as f64 * p.dt);
            step += 1;
        }
    };
    run(&mut world, 1.0);
    let before = world.solves();
    run(&mut world, 0.5);
    let substeps = (0.5 / p.dt).round() as u64;
    assert_eq!(world.solves() - before, substeps, "solves in 0.5 s of rest");
    assert!(world.kinetic_energy() < 1e-9, "{}", world.kinetic_energy());
}

#[test]
fn each_rope_keeps_its_own_bar_contacts_between_passes() {
    // Two ropes of as many points: one at rest over the bar (its points on it held), one
    // falling freely 3 m away. Each pass's contacts are the rope's own: the falling rope falls
    // as a free body, g t²/2, whatever the other rope touches (a contact state shared by the
    // two froze the falling rope's points where the resting one's touch the bar).
    let resting = over_the_bar(BAR_RADIUS + 0.002, 0.02);
    let n = resting.len() - 1;
    let falling = straight(Vector3::new(3.0, -0.5, 2.0), Vector3::new(3.0, 0.5, 2.0), n);
    let p = physics(0.004, 0.35, 0.0);
    let mut world = World::new(vec![the_bar()], p);
    world
        .bodies
        .push(Body::new(&resting, 0.012 / GRAVITY, false, 0.02));
    world
        .bodies
        .push(Body::new(&falling, 0.012 / GRAVITY, false, 0.02));
    let steps = 300;
    for k in 0..steps {
        world.substep(k as f64 * p.dt);
    }
    let t = steps as f64 * p.dt;
    // Semi-implicit Euler's fall after `steps` substeps: g dt² (1 + 2 + … + steps).
    let want = GRAVITY * p.dt * p.dt * (steps * (steps + 1)) as f64 / 2.0;
    for (i, (x, x0)) in world.bodies[1].x.iter().zip(&falling).enumerate() {
        let fell = x0.z - x.z;
        assert!(
            (fell - want).abs() < 1e-9,
            "point {i} fell {fell} m in {t} s, not {want} m"
        );
    }
}

/// Two ropes that never touch, in a world of two bars: one sliding over [`the_bar`], one
/// falling onto a second bar 3 m away; and the world's constants.
fn two_ropes_apart() -> (Vec<BarShape>, Physics, [Body; 2]) {
    let far = Vector3::new(3.0, 0.0, 0.0);
    let sliding = over_the_bar(BAR_RADIUS + 0.002, 0.02);
    let falling: Vec<_> = sliding
        .iter()
        .map(|x| x + far + Vector3::z() * 0.05)
        .collect();
    let second_bar = BarShape::new(
        Vector3::new(0.0, -1.0, 2.0) + far,
        Vector3::new(0.0, 1.0, 2.0) + far,
        BAR_RADIUS,
        0.002,
    );
    let rope = |points: &[Vector3<f64>]| {
        let mut body = Body::new(points, 0.012 / GRAVITY, false, 0.02);
        if let Some(w) = body.w.first_mut() {
            *w /= 50.0; // a heavy end: the rope slides
        }
        body
    };
    (
        vec![the_bar(), second_bar],
        physics(0.004, 0.1, 0.5),
        [rope(&sliding), rope(&falling)],
    )
}

/// Asserts that `a` and `b` hold the same ropes, bit for bit.
fn assert_same_bits(a: &[Body], b: &[Body]) {
    assert_eq!(a.len(), b.len(), "rope count");
    for (r, (x, y)) in a.iter().zip(b).enumerate() {
        assert!(x.x.len() == y.x.len(), "rope {r} changed length");
        for (i, (p, q)) in x.x.iter().zip(&y.x).enumerate() {
            assert!(p == q, "rope {r} point {i} at {p:?} and at {q:?}");
        }
    }
}

#[test]
fn ropes_apart_move_as_each_would_alone() {
    // The world steps each rope alone (on rayon's threads with the `parallel` feature), and
    // each must move bit for bit as it does in a world of its own.
    let (bars, p, [sliding, falling]) = two_ropes_apart();
    let (from_sliding, from_falling) = (sliding.x.clone(), falling.x.clone());
    let step = |bodies: Vec<Body>| {
        let mut world = World::new(bars.clone(), p);
        world.bodies = bodies;
        for k in 0..400 {
            world.substep(k as f64 * p.dt);
        }
        world.bodies
    };
    let together = step(vec![sliding.clone(), falling.clone()]);
    let alone: Vec<Body> = [step(vec![sliding]), step(vec![falling])]
        .into_iter()
        .flatten()
        .collect();
    assert_same_bits(&together, &alone);
    // The two did move: one slid over its bar, the other fell onto its own.
    let moved = |b: &Body, from: &[Vector3<f64>]| {
        b.x.iter()
            .zip(from)
            .map(|(x, y)| (x - y).norm())
            .fold(0.0, f64::max)
    };
    let (slid, fell) = (
        moved(&together[0], &from_sliding),
        moved(&together[1], &from_falling),
    );
    assert!(slid > 0.01 && fell > 0.01, "slid {slid} m, fell {fell} m");
}

#[test]
fn a_block_of_substeps_moves_ropes_apart_as_substeps_do() {
    let (bars, p, ropes) = two_ropes_apart();
    let times: Vec<f64> = (0..400).map(|k| k as f64 * p.dt).collect();
    let mut by_substep = World::new(bars.clone(), p);
    by_substep.bodies = ropes.to_vec();
    for &t in &times {
        by_substep.substep(t);
    }
    let mut by_block = World::new(bars, p);
    by_block.bodies = ropes.to_vec();
    // Each rope's lane counts the substeps it was readied for and read after.
    let mut lanes = vec![(0_usize, 0_usize); 2];
    for block in times.chunks(100) {
        let points = by_block.block(
            block,
            &mut lanes,
            |_, _, _| {},
            |_, lane, i, _| *lane = (lane.0 + 1, i + 1),
        );
        let want = by_block.bodies.iter().map(Body::len).sum::<usize>();
        assert_eq!(points.as_deref().and_then(<[_]>::last), Some(&want));
    }
    assert_same_bits(&by_block.bodies, &by_substep.bodies);
    assert_eq!(lanes, vec![(400, 100); 2]);
}

#[test]
fn a_block_where_ropes_come_near_leaves_the_world_as_it_was() {
    // A rope falling towards one hanging over the bar below it: their boxes are apart at
    // first, then meet within the block, which is then undone whole.
    let sliding = Body::new(
        &over_the_bar(BAR_RADIUS + 0.002, 0.02),
        0.012 / GRAVITY,
        false,
        0.02,
    );
    let above = straight(
        Vector3::new(-0.4, 0.0, 2.15),
        Vector3::new(0.4, 0.0, 2.15),
        40,
    );
    let falling = Body::new(&above, 0.012 / GRAVITY, false, 0.02);
    let p = physics(0.004, 0.1, 0.5);
    let mut world = World::new(vec![the_bar()], p);
    world.bodies = vec![sliding, falling];
    let before = world.bodies.clone();
    let mut lanes = vec![0_usize; 2];
    let times: Vec<f64> = (0..300).map(|k| k as f64 * p.dt).collect();
    let points = world.block(&times, &mut lanes, |_, _, _| {}, |_, lane, _, _| *lane += 1);
    assert!(points.is_none(), "the falling rope reached the other's box");
    assert_eq!(lanes, vec![0; 2]);
    assert_same_bits(&world.bodies, &before);
    // Stepped substep by substep from there, it moves as a world that never tried the block.
    let mut fresh = World::new(vec![the_bar()], p);
    fresh.bodies = before;
    for &t in &times {
        world.substep(t);
        fresh.substep(t);
    }
    assert_same_bits(&world.bodies, &fresh.bodies);
}

#[test]
fn a_rope_over_a_frictionless_bar_slides_as_atwoods_machine() {
    let (m1, m2) = (0.010, 0.012);
    let slide = capstan_slide(0.0, m1, m2, 1.0);
    let want = atwood(m1, m2, 0.022, 1.0);
    assert!(
        (slide - want).abs() < 0.02 * want,
        "slid {slide} m, Atwood {want} m"
    );
}

/// How far the heavier end of Atwood's machine with a heavy rope moves in `seconds` (s; m):
/// loads `m1` and `m2` (kg) on 0.5 m of the 12 g/m rope each side of a half turn at `radius`
/// (m). x'' = k0 + k1 x, the rope's weight moving to the heavier side as it slides;
/// x(t) = k0/k1 (cosh(√k1 t) − 1).
fn atwood(m1: f64, m2: f64, radius: f64, seconds: f64) -> f64 {
    let rope_mass = 0.012 / GRAVITY * (1.0 + PI * radius);
    let total = m1 + m2 + rope_mass;
    let (k0, k1) = (GRAVITY * (m2 - m1) / total, 2.0 * 0.012 / total);
    k0 / k1 * ((k1.sqrt() * seconds).cosh() - 1.0)
}

/// Each end hangs its load and 0.5 m of rope: loads for which the heavier side weighs `ratio`
/// times the lighter side's e^{μπ}, the lighter load `m1` (kg).
fn loads_at(mu: f64, m1: f64, ratio: f64) -> f64 {
    let side = 0.012 / GRAVITY * 0.5;
    ratio * (mu * PI).exp() * (m1 + side) - side
}

#[test]
fn a_rope_over_a_rough_bar_holds_up_to_the_capstan_ratio() {
    let (mu, m1) = (0.3, 0.010);
    let holds = capstan_slide(mu, m1, loads_at(mu, m1, 0.95), 1.0);
    let slides = capstan_slide(mu, m1, loads_at(mu, m1, 1.05), 1.0);
    assert!(holds.abs() < 0.005, "below the ratio it slid {holds} m");
    assert!(slides > 0.02, "above the ratio it slid only {slides} m");
}

/// How far the heavier end of [`capstan_slide`]'s rope moves in `seconds` by the capstan law
/// for a sliding rope (m): `T_heavy = T_light e^{μπ}` across the bar, each side carrying its
/// load and its hanging rope (0.5 m at the start, the rope moving to the heavier side).
fn capstan_slide_closed_form(mu: f64, m1: f64, m2: f64, seconds: f64) -> f64 {
    let (e, lam, dt) = ((mu * PI).exp(), 0.012 / GRAVITY, 1e-5);
    let (mut x, mut v) = (0.0f64, 0.0f64);
    for _ in 0..(seconds / dt).round() as usize {
        let (heavy, light) = (m2 + lam * (0.5 + x), m1 + lam * (0.5 - x));
        v += GRAVITY * (heavy - e * light) / (heavy + e * light) * dt;
        x += v * dt;
    }
    x
}

/// Kinetic friction: a rope sliding over a rough bar keeps `T_heavy = T_light e^{μπ}` across
/// it, so it slides as that law says. The acceleration is the difference of the two sides'
/// weights, small near the ratio: at 1.2 e^{μπ} a friction 0.5 % too strong slows it by a
/// tenth, so there the slide is asked within 20 %, elsewhere within 10 %.
#[test]
fn a_rope_sliding_over_a_rough_bar_slides_as_the_capstan_law_says() {
    let (mu, m1) = (0.3, 0.010);
    let ratio = (mu * PI).exp();
    for (excess, seconds, within) in [(1.2, 1.0, 0.2), (1.5, 0.5, 0.1), (2.0, 0.4, 0.1)] {
        let m2 = excess * ratio * m1;
        let slide = capstan_slide(mu, m1, m2, seconds);
        let want = capstan_slide_closed_form(mu, m1, m2, seconds);
        assert!(
            (slide - want).abs() < within * want,
            "at {excess} e^(mu pi) it slid {slide} m in {seconds} s, the capstan law {want} m"
        );
    }
}

#[test]
fn bad_parameters_are_refused_naming_the_field() {
    let design = crate::fixtures::munter();
    let plan = crate::plan(&design).expect("plans");
    for (params, field) in [
        (
            super::SimParams {
                segment_m: 0.05,
                ..Default::default()
            },
            "segment_m",
        ),
        (
            super::SimParams {
                substep_s: 0.01,
                ..Default::default()
            },
            "substep_s",
        ),
        (
            super::SimParams {
                stiffness_n: f64::NAN,
                ..Default::default()
            },
            "stiffness_n",
        ),
    ] {
        match super::simulate(&design, &plan, &params) {
            Err(super::SimError::Params { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: {other:?}"),
        }
    }
}

/// The paper's experiment laid by its plan: the same result bit for bit on a second run; it
/// settles; the rope stays inextensible; it starts at its anchor; and every verdict follows
/// the outcome it is about (the knot, formed or not, and how far it slipped; the link's sag
/// against its catenary).
#[test]
fn the_munter_experiment_simulates_deterministically_and_its_verdicts_follow_its_outcomes() {
    use crate::check::feasibility::Code;
    let design = crate::fixtures::munter();
    let plan = crate::plan(&design).expect("plans");
    let params = super::SimParams::default();
    let first = super::simulate(&design, &plan, &params).expect("simulates");
    // Again, recording the ropes at 200 Hz: the same outcome, bit for bit.
    let recording = super::SimParams {
        frame_rate_hz: 200.0,
        ..params
    };
    let mut again = super::simulate(&design, &plan, &recording).expect("simulates");
    let frames = std::mem::take(&mut again.frames);
    assert_eq!(
        serde_json::to_string(&first).expect("json"),
        serde_json::to_string(&again).expect("json")
    );
    // No rope passes through the knot's bar: the angle the rope sweeps round the bar's axis,
    // end to end, changes only as its ends move (by less than a hundredth of a turn a frame
    // as the vehicle flies), and would jump by about a turn where a segment crossed the axis.
    let bar = &design.bars[1];
    let (a, axis) = (bar.start().coords, (bar.end() - bar.start()).normalize());
    let turns: Vec<f64> = frames
        .iter()
        .filter_map(|f| f.ropes.first())
        .map(|rope| {
            let points = rope.iter().map(|p| Vector3::from(p.map(f64::from)));
            sweep_round(a, axis, points) / TAU
        })
        .collect();
    // It sees the rope wind: a turn round the bar as the knot is tied, half of it taken back
    // by the last moves (−1.09 turns at most, −0.47 settled).
    let wound = turns.iter().copied().fold(0.0, f64::min);
    assert!(
        turns.len() > 2000 && wound < -0.9,
        "{} frames, {wound} turns",
        turns.len()
    );
    for (k, w) in turns.windows(2).enumerate() {
        assert!(
            (w[1] - w[0]).abs() < 0.25,
            "frame {k}: the rope's sweep round its bar jumps from {} to {} turns",
            w[0],
            w[1]
        );
    }
    assert!(first.settled, "settles within {} s", params.max_settle_s);
    let has = |code: Code, knot: &str, link: &str| {
        first.feasibility.violations.iter().any(|v| {
            v.code == code && (v.knot.as_deref() == Some(knot) || v.link.as_deref() == Some(link))
        })
    };
    for knot in &first.knots {
        assert_eq!(
            !knot.formed,
            has(Code::KnotNotFormed, &knot.id, ""),
            "{}",
            knot.id
        );
        let slips = knot.slip_m.is_some_and(|s| s > super::SLIP_LIMIT_M);
        assert_eq!(slips, has(Code::KnotSlips, &knot.id, ""), "{}", knot.id);
    }
    let link = first.links.first().expect("the link");
    let want = plan.links[0].catenary.as_ref().expect("a catenary").sag;
    let off = (link.sag_m - want).abs() > super::SAG_TOLERANCE * want;
    assert_eq!(
        off,
        has(Code::SagMismatch, "", &link.id),
        "{} vs {want}",
        link.sag_m
    );
    // Inextensible: every settled segment is its paid-out length (2 cm, the last one laid
    // towards the spool shorter) within the rope's stretch under a few newtons at EA 20 kN.
    let points = &first.ropes[0].points;
    for (k, w) in points
        .windows(2)
        .enumerate()
        .take(points.len().saturating_sub(2))
    {
        let len = (Vector3::from(w[1]) - Vector3::from(w[0])).norm();
        assert!(
            (len - params.segment_m).abs() < 1e-5,
            "segment {k}: {len} m"
        );
    }
    // The settled rope starts at its anchor, on the anchor bar's surface.
    let start = points[0];
    let axis = design.bars[0].point_at(design.knots[0].at_m);
    let off = (Vector3::from(start) - axis.coords).norm();
    assert!((off - 0.022).abs() < 1e-9, "{off}");
}

/// The angle (rad) the polyline `points` (m) sweeps round the axis through `a` along unit
/// `axis`, first point to last: it changes only as the ends move, and jumps by about a turn
/// where a segment crosses the axis.
fn sweep_round(
    a: Vector3<f64>,
    axis: Vector3<f64>,
    points: impl Iterator<Item = Vector3<f64>>,
) -> f64 {
    let u = axis
        .cross(&Vector3::z())
        .try_normalize(1e-9)
        .unwrap_or_else(Vector3::x);
    let v = axis.cross(&u);
    let angle = |p: Vector3<f64>| (p - a).dot(&v).atan2((p - a).dot(&u));
    let angles: Vec<f64> = points.map(angle).collect();
    angles
        .windows(2)
        .filter_map(|w| match w {
            [p, q] => Some((q - p + PI).rem_euclid(TAU) - PI),
            _ => None,
        })
        .sum()
}

/// A simulation asked to stop stops at its next check, saying when.
#[test]
fn a_simulation_stops_when_asked() {
    let design = crate::fixtures::munter();
    let plan = crate::plan(&design).expect("plans");
    let calls = std::sync::atomic::AtomicUsize::new(0);
    let stop = || calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1 > 3;
    match super::simulate_until(&design, &plan, &super::SimParams::default(), &stop) {
        Err(super::SimError::Stopped { t }) => assert!(t > 0.0, "{t}"),
        other => panic!("{other:?}"),
    }
    assert_eq!(calls.load(std::sync::atomic::Ordering::Relaxed), 4);
}

/// A rope falling across another at 8 m/s moves 8 mm (two diameters) a substep: it must meet
/// the other one and stop on it a diameter above, not pass through it between two substeps,
/// from whatever height it falls (forty heights across one substep's fall). It lands in its
/// seventh substep; this follows it for three more. The rope solved second takes up all the
/// overlap the first left: with each taking half (the first already having moved) they
/// closed only half of it a pass, and the landing rope pressed in by up to 2.3 mm of its
/// 4 mm. Later, bouncing on the taut rope, it still passes through from 20 of the 40
/// heights within 0.2 s (see `docs/physics.md`, "Not yet right"): this asserts the landing.
#[test]
fn a_rope_falling_fast_across_another_does_not_pass_through_it() {
    let mut closest = f64::INFINITY;
    for h in 0..40 {
        let above = 0.054 + 0.0002 * h as f64;
        let mut world = World::new(Vec::new(), physics(0.004, 0.0, 0.0));
        let mut held = metre_of_rope(
            Vector3::new(-0.5, 0.0, 2.0),
            Vector3::new(0.5, 0.0, 2.0),
            true,
        );
        held.pin_end();
        // 54 mm above: after six substeps 6 mm apart (not touching), after seven 2 mm below.
        let mut falling = metre_of_rope(
            Vector3::new(0.0, -0.5, 2.0 + above),
            Vector3::new(0.0, 0.5, 2.0 + above),
            false,
        );
        for v in &mut falling.v {
            *v = Vector3::new(0.0, 0.0, -8.0);
        }
        world.bodies.push(held);
        world.bodies.push(falling);
        for k in 0..11 {
            world.substep(k as f64 * 1e-3);
            let gap = world.bodies[1].x[25].z - world.bodies[0].x[25].z;
            assert!(gap > 0.0, "from {above} m, substep {k}: {gap} m below");
            if k >= 7 {
                closest = closest.min(gap);
            }
        }
    }
    assert!(closest > 0.0039, "{closest} m apart, a 4 mm rope");
}

/// A rope pulled hard over a bar stays on it: 2 N on each end of a 4 mm rope in 2 cm segments
/// over a 2 cm bar. (Before its contacts faced the axis from where each pass starts, and a
/// point cut short to the speed limit was put back on the bar's surface, points carried round
/// the bar were left inside it and this rope fell through the bar within 0.4 s; at 3 N on each
/// end it still does.)
#[test]
fn a_rope_pulled_hard_over_a_bar_stays_on_it() {
    let reach = BAR_RADIUS + 0.002;
    let bar = the_bar();
    // Laid 4 mm clear of the bar, a point every 2 cm: it falls onto it.
    let points = over_the_bar(reach + 0.004, 0.02);
    let mut body = Body::new(&points, 0.012 / GRAVITY, false, 0.02);
    body.load_ends(0.2, 0.2);
    let mut world = World::new(vec![bar], physics(0.004, 0.0, 1.0));
    world.bodies.push(body);
    for k in 0..2000 {
        world.substep(k as f64 * 1e-3);
        let deepest = world.bodies[0]
            .x
            .iter()
            .map(|x| reach - bar.radial(x).0)
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(
            deepest < 1e-3,
            "substep {k}: a point {deepest} m inside the bar"
        );
    }
    // Still over the bar: its highest point on the bar's top, within a chord's sagitta.
    let top = world.bodies[0]
        .x
        .iter()
        .map(|x| x.z)
        .fold(f64::MIN, f64::max);
    assert!(
        top > 2.0 + reach - 0.0025 && top < 2.0 + reach + 1e-3,
        "the rope's top at {top} m"
    );
}

/// A rope over another that is fixed (a straight rope along y at height 2 m, every point
/// held), without friction, with weights `m1` and `m2` (kg) on its ends and a point about
/// every `step` (m), stepped for `seconds` (s) with `passes` solver passes: how far the
/// heavier end has moved (m), and the least angle (rad) its polyline swept round the fixed
/// rope's axis, end to end, at any substep: about 2π while it lies over it (its ends hang
/// close by on either side), about 0 once it has passed through.
fn over_a_fixed_rope(m1: f64, m2: f64, (seconds, step, passes): (f64, f64, usize)) -> (f64, f64) {
    let mut fixed = metre_of_rope(
        Vector3::new(0.0, -0.5, 2.0),
        Vector3::new(0.0, 0.5, 2.0),
        true,
    );
    fixed.w.iter_mut().for_each(|w| *w = 0.0);
    // Its points round the other at a radius where its chords clear it (its centre line a
    // diameter from the other's): no overlap to start with.
    let radius = (0.004_f64.powi(2) + (step / 2.0).powi(2)).sqrt();
    let mut body = Body::new(&over_the_bar(radius, step), 0.012 / GRAVITY, false, 0.02);
    body.load_ends(m1, m2);
    let physics = Physics {
        iterations: passes,
        ..physics(0.004, 0.0, 0.0)
    };
    let mut world = World::new(Vec::new(), physics);
    world.bodies.push(fixed);
    world.bodies.push(body);
    let start = world.bodies[1].x.last().map_or(0.0, |p| p.z);
    let mut least = f64::INFINITY;
    for k in 0..(seconds * 1000.0).round() as usize {
        world.substep(k as f64 * 1e-3);
        let points = world.bodies[1].x.iter().copied();
        let swept = sweep_round(Vector3::new(0.0, 0.0, 2.0), Vector3::y(), points);
        least = least.min(swept.abs());
    }
    let slide = start - world.bodies[1].x.last().map_or(0.0, |p| p.z);
    (slide, least)
}

/// A rope over a fixed rope stays over it, never pressed through: in 1 cm segments with the
/// default four passes, pulled 1 : 1.5 without friction for 0.5 s.
#[test]
fn a_rope_over_a_fixed_rope_stays_over_it() {
    let (_, least) = over_a_fixed_rope(0.010, 0.015, (0.5, 0.01, 4));
    assert!(least > 5.0, "swept only {least} rad round the fixed rope");
}

/// A rope over a fixed rope without friction slides as Atwood's machine, as over a bar whose
/// reach is the rope's diameter, within 3 %: points every 5 mm, so that the rope bends
/// smoothly round the other (at 1 cm it slides 40 % short: each joint has to climb over the
/// other rope, and the climb costs energy).
#[test]
fn a_rope_over_a_fixed_rope_slides_as_atwoods_machine() {
    let (m1, m2, seconds) = (0.010, 0.012, 0.6);
    let want = atwood(m1, m2, 0.004, seconds);
    // Eight passes: with four, contacts with rope along a 5 mm polygon round a 4 mm rope do
    // not settle within a substep, and the rope is pressed through.
    let (slide, _) = over_a_fixed_rope(m1, m2, (seconds, 0.005, 8));
    assert!(
        (slide - want).abs() < 0.03 * want,
        "slid {slide} m, Atwood {want} m"
    );
}

/// Seen from above, where rope `b` crosses rope `a`: the least height of `b` over `a` at
/// their crossings (negative when `b` passes under `a` somewhere), and how many crossings.
fn above_at_crossings(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> (f64, usize) {
    let mut least = f64::INFINITY;
    let mut count = 0;
    for i in 0..a.len() - 1 {
        for j in 0..b.len() - 1 {
            let (p, r) = (a[i], a[i + 1] - a[i]);
            let (q, u) = (b[j], b[j + 1] - b[j]);
            let den = r.x * u.y - r.y * u.x;
            if den.abs() < 1e-15 {
                continue;
            }
            let w = q - p;
            let s = (w.x * u.y - w.y * u.x) / den;
            let t = (w.x * r.y - w.y * r.x) / den;
            let dz = (q.z + t * u.z) - (p.z + s * r.z);
            if (0.0..1.0).contains(&s) && (0.0..1.0).contains(&t) && dz.abs() < 0.01 {
                count += 1;
                least = least.min(dz);
            }
        }
    }
    (least, count)
}

/// A rope falling at 2 m/s across itself (a loop: its held first metre, then up and round to a
/// last metre crossing above it) lands on itself and stays above it for 0.2 s from each of 20
/// heights. Its contacts with itself are solved jointly with its chain: before, one row at a
/// time after the chain, it passed through itself from 4 of 40 heights at 2 m/s, 33 at 4 m/s.
#[test]
fn a_rope_falling_across_itself_does_not_pass_through_itself() {
    let mut closest = f64::INFINITY;
    for h in 0..20 {
        let top = 2.054 + 0.0004 * h as f64;
        let mut points = straight(
            Vector3::new(-0.5, 0.0, 2.0),
            Vector3::new(0.5, 0.0, 2.0),
            50,
        );
        let legs = [
            (
                Vector3::new(0.5, 0.0, 2.0),
                Vector3::new(0.5, -0.5, 2.5),
                36,
            ),
            (
                Vector3::new(0.5, -0.5, 2.5),
                Vector3::new(0.0, -0.5, 2.5),
                25,
            ),
            (
                Vector3::new(0.0, -0.5, 2.5),
                Vector3::new(0.0, -0.5, top),
                22,
            ),
            (
                Vector3::new(0.0, -0.5, top),
                Vector3::new(0.0, 0.5, top),
                50,
            ),
        ];
        for (a, b, n) in legs {
            points.extend(straight(a, b, n).into_iter().skip(1));
        }
        let mut body = Body::new(&points, 0.012 / GRAVITY, true, 0.02);
        body.w[50] = 0.0;
        let last_metre = points.len() - 51;
        for v in body.v.iter_mut().skip(last_metre) {
            *v = Vector3::new(0.0, 0.0, -2.0);
        }
        let mut world = World::new(Vec::new(), physics(0.004, 0.0, 0.0));
        world.bodies.push(body);
        for k in 0..200 {
            world.substep(k as f64 * 1e-3);
            let x = &world.bodies[0].x;
            let (above, crossings) = above_at_crossings(&x[..51], &x[last_metre..]);
            assert!(above > 0.0, "from {top} m, substep {k}: {above} m below");
            if crossings > 0 {
                closest = closest.min(above);
            }
        }
    }
    // Measured: 2.2 mm apart at the deepest, landing (the held (s, t, normal) of a row goes
    // stale as kinked segments turn within a pass; see `docs/physics.md`).
    assert!(closest > 0.0015, "{closest} m apart, a 4 mm rope");
}

/// [`over_a_fixed_rope`]'s machine with the fixed rope a stretch of the same rope, far along
/// it: the draped rope (points every `step`, `m1` and `m2` kg on its ends), then a slack
/// connector (one segment 100 m long between points under a metre apart: rope does not
/// push, so it pulls nothing), then the fixed stretch. Stepped for `seconds` (s) with eight
/// passes; returns how far the heavier end moved down (m).
fn over_itself(m1: f64, m2: f64, (seconds, step): (f64, f64)) -> f64 {
    let radius = (0.004_f64.powi(2) + (step / 2.0).powi(2)).sqrt();
    let drape = over_the_bar(radius, step);
    let last = drape.len() - 1;
    let mut points = drape.clone();
    points.push(Vector3::new(1.0, 0.0, 1.5));
    points.extend(straight(
        Vector3::new(0.0, -0.5, 2.0),
        Vector3::new(0.0, 0.5, 2.0),
        50,
    ));
    let mut body = Body::new(&points, 0.012 / GRAVITY, false, 0.02);
    body.rest[last] = 100.0;
    // The drape's inner points weigh what their segments give them (as built); its ends carry
    // their loads and their own half segment (not the connector's), and the rest is fixed.
    let half = |i: usize| (drape[i + 1] - drape[i]).norm() / 2.0 * 0.012 / GRAVITY;
    body.w[0] = 1.0 / (m1 + half(0));
    body.w[last] = 1.0 / (m2 + half(last - 1));
    body.w[last + 1..].fill(0.0);
    let physics = Physics {
        iterations: 8,
        ..physics(0.004, 0.0, 0.0)
    };
    let mut world = World::new(Vec::new(), physics);
    world.bodies.push(body);
    let start = world.bodies[0].x[last].z;
    for k in 0..(seconds * 1000.0).round() as usize {
        world.substep(k as f64 * 1e-3);
    }
    start - world.bodies[0].x[last].z
}

/// Over a fixed stretch of itself, far along it (a knot's crossing), a rope without friction
/// slides as Atwood's machine within 3 %, as it does over another rope: its contacts with
/// itself are solved with its chain, each moving only the segments that can move.
#[test]
fn a_rope_over_itself_slides_as_atwoods_machine() {
    let (m1, m2, seconds) = (0.010, 0.012, 0.6);
    let want = atwood(m1, m2, 0.004, seconds);
    let slide = over_itself(m1, m2, (seconds, 0.005));
    assert!(
        (slide - want).abs() < 0.03 * want,
        "slid {slide} m, Atwood {want} m"
    );
}
