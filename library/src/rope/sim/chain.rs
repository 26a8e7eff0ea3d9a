//! The rope's length constraints and its contacts with the bars, solved together along the
//! chain, with Coulomb friction on the bars.
//!
//! Each segment's length constraint `C = |x_{i+1} − x_i| − L_i` couples only its two points,
//! and a bar contact only its one point: ordered along the rope (point `i`'s contact row,
//! then segment `i`), one linearised XPBD step of all of them,
//! `(J M⁻¹ Jᵀ + α̃) Δλ = −C − α̃ λ`, is a banded system (half-bandwidth 2) solved exactly in
//! O(n) by an LDLᵀ factorisation. Tension then travels the whole rope in one step, and a light
//! rope wound on a bar carries a heavy load without stretching: contacts solved apart from the
//! chain (Gauss–Seidel) let the chain pull light points through the bar on every pass (Deul et
//! al., "Direct position-based solver for stiff rods", 2018, solves trees the same way).
//!
//! Friction works on *runs*, the stretches of consecutive points touching one bar, because
//! that is where the capstan law lives: a wound rope's static friction is not determined
//! point by point (the rope is inextensible), but a run holds exactly while its end tensions
//! keep `T_high ≤ T_low · exp(μ_s θ)` (eq. 7), θ the angle the rope turns through along it.
//! Each substep starts with every run *held*: its points fixed where they were, on the bar's
//! surface, unless it was already sliding (kinetic friction lasts until the slide stops).
//! After a solve, a held run whose end tensions break eq. 7, or that the rope pulls off the
//! bar, *slides*: its points get normal rows (`distance − reach = 0`). Sliding points the bar
//! would have to pull are freed, free points the solve would push into a bar join the sliding
//! ones, and the system is solved again until nothing changes. Then kinetic friction enters
//! the system itself: a normal row pushes its point along `n − μ_k ŝ` (ŝ its slide), so the
//! friction force is `μ_k` times the normal force of the same solve (the system is then no
//! longer symmetric, and is solved by a banded LU). A run the friction would move back
//! against its slide sticks instead (Coulomb friction stops a slide, never reverses it).
//! Over a substep `Δt` a multiplier over `Δt²` is a force.

use std::ops::Range;

use nalgebra::Vector3;

use super::body::Body;
use super::contact::{
    BarShape, Friction, MAX_ROPE_CONTACTS, RopeContact, SelfContact, deepest_bar,
};
use super::world::GRAVITY;

/// Half-bandwidth of the system: between segment `i − 1` and segment `i` lie at most the
/// bar contact rows of point `i` (normal, along the bar) and [`MAX_ROPE_CONTACTS`] rope
/// contact rows of segment `i`.
const BAND: usize = 3 + MAX_ROPE_CONTACTS;

/// Smallest pivot, relative to its row's diagonal: a row that constrains nothing the rows
/// before it do not gets no step.
const PIVOT: f64 = 1e-10;

/// Most solves of one pass's active set.
const MAX_SOLVES: usize = 8;

/// How near its bar's surface a point counts as touching it, in rope diameters: a point
/// resting on a bar is held, not lost to rounding at each substep.
const TOUCH_DIAMETERS: f64 = 0.25;

/// How near its bar's surface (m) a sliding point counts as on it, and gets its normal row:
/// a point placed on the surface lies there within rounding, and without its row the solve
/// drew it inside (by 16 µm at a canopy anchor), caught it there and solved again.
const ON_SURFACE_M: f64 = 1e-9;

/// Least compression (N) that makes a segment slack: a rope does not push, but a segment the
/// solve leaves pushing with rounding's worth of force (1e-14 N), or with the 1e-8 N a rope's
/// compliance leaves below its anchor, is not compressed. A thousandth of the weight of a
/// 2 cm segment of a light rope (12 g/m: 2.4 mN). Without it such segments near a rope's
/// anchor went slack, were stretched a fraction of a micrometre by the next solve and went
/// taut again, each time solving the chain again: a third of the munter's repeated solves,
/// nearly half of the canopy's.
const SLACK_FORCE_N: f64 = 1e-6;

/// Largest error (m) a pass may leave in a row for the next pass to be skipped: a
/// thousandth of what 1 N stretches a 2 cm segment of the stiff rope (1 µm), and over a
/// 1 ms substep a velocity of 1 µm/s, a thousandth of the settling speed. A solve's
/// linearisation error shrinks quadratically from pass to pass (on the munter about 10⁻⁴,
/// 10⁻⁷ and 10⁻¹¹ m after the first three), so a rope at rest or moving smoothly needs two
/// or three of its four.
const RESIDUAL_M: f64 = 1e-9;

/// Slowest slide over a bar that is still kinetic friction (m/s): a point slower starts its
/// substep held.
const STICK_SPEED: f64 = 1e-2;

/// A point touching a bar during a substep.
#[derive(Debug, Clone, Copy)]
struct Contact {
    bar: usize,
    /// Unit normal from the axis to the point.
    normal: Vector3<f64>,
    sliding: bool,
    /// A sliding point whose run still holds along the bar keeps its place along the bar
    /// (a row), sliding only around it.
    axial: bool,
    /// A sliding point gets a normal row once it is inside the bar (placed there, or pushed
    /// there by a solve): contacts only push.
    pressed: bool,
}

/// A run of consecutive points touching one bar.
#[derive(Debug, Clone, Copy)]
struct Run {
    first: usize,
    last: usize,
    sliding: bool,
}

/// What a row of the system constrains.
#[derive(Debug, Clone, Copy)]
enum Row {
    /// The length of segment `i`.
    Segment(usize),
    /// Point `i`'s distance from its bar (a sliding contact).
    Normal,
    /// Point `i`'s place along its bar (a sliding contact whose run holds along the bar).
    Axial,
    /// Rope contact `k` of the pass (a segment touched by other rope).
    Rope(usize),
}

/// How a row of the system acts on its one or two points.
#[derive(Debug, Clone, Copy)]
struct Eq {
    /// Its points in rope order: `[i, i + 1]`, or `[i, i]` for a one-point row: its last
    /// point is always `points[1]`.
    points: [usize; 2],
    /// How many of `points` it has: 1 or 2.
    count: usize,
    /// Its gradient at each point.
    grad: [Vector3<f64>; 2],
    /// The direction it pushes each point: its gradient, but `n − tilt` for a normal row
    /// (kinetic friction).
    push: [Vector3<f64>; 2],
    /// Each point's inverse mass in the solve.
    w: [f64; 2],
    /// Its compliance term `α̃ = compliance · L / Δt²` on the diagonal (a segment's; 0 for
    /// the rest).
    soft: f64,
}

impl Eq {
    /// The row's entry in the system against row `j`: Σ over their shared points of
    /// `w_p (this row's gradient) · (row j's push)`, or with `j`'s gradient for its push
    /// when nothing is `tilted`. Cost: at most four comparisons.
    #[inline(always)]
    fn coupling(&self, j: &Eq, tilted: bool) -> f64 {
        let dirs = if tilted { &j.push } else { &j.grad };
        let (k2, j2) = (self.count > 1, j.count > 1);
        // A two-point row's points are `i` and `i + 1`, so which points the rows share
        // follows from how far apart their first points are. The sum keeps the order of
        // the pairs (0, 0), (0, 1), (1, 0), (1, 1).
        let mut sum = 0.0;
        match self.points[0].wrapping_sub(j.points[0]) {
            0 => {
                sum += self.w[0] * self.grad[0].dot(&dirs[0]);
                if k2 && j2 {
                    sum += self.w[1] * self.grad[1].dot(&dirs[1]);
                }
            }
            1 if j2 => sum += self.w[0] * self.grad[0].dot(&dirs[1]),
            usize::MAX if k2 => sum += self.w[1] * self.grad[1].dot(&dirs[0]),
            _ => {}
        }
        sum
    }
}

/// A row moving two segments far apart along the rope (where it touches itself): outside the
/// band, solved with it through a Schur complement.
#[derive(Debug, Clone)]
struct Far {
    /// Which of the pass's [`SelfContact`]s it is.
    contact: usize,
    /// The first segment's two points, then the second's.
    points: [usize; 4],
    grad: [Vector3<f64>; 4],
    w: [f64; 4],
    /// The rows of the band that share a point with it: two ranges, in order, not
    /// overlapping.
    near: [Range<usize>; 2],
    /// The blocks of the band its column reaches (see [`cuts`]): the second empty, or after
    /// the first.
    span: [Range<usize>; 2],
    /// What the substep's earlier passes pushed with (their multipliers' sum): a pass's
    /// multiplier is a Newton step's, and a contact pulls only when the sum does.
    before: f64,
}

impl Far {
    /// Its entry against band row `e` (`dirs` the band row's push, or its gradient), or the
    /// band row's against it (`dirs` the band row's gradient: a far row pushes along its
    /// gradient). Cost: at most eight comparisons.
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
}

/// Reusable buffers for [`solve`].
#[derive(Debug, Default, Clone)]
pub(crate) struct ChainWork {
    contacts: Vec<Option<Contact>>,
    runs: Vec<Run>,
    /// Positions predicted for the substep (before any constraint).
    predicted: Vec<Vector3<f64>>,
    /// Each sliding point's friction tilt `μ_k ŝ` (ŝ its unit slide): its normal row pushes
    /// it along `n − tilt`.
    tilt: Vec<Vector3<f64>>,
    /// Inverse masses in the solve: 0 for the points of held runs.
    w: Vec<f64>,
    /// Positions after the last solve.
    solved: Vec<Vector3<f64>>,
    rows: Vec<Row>,
    /// Per row: its points and how it acts on them.
    eqs: Vec<Eq>,
    /// Band storage: `band[k][BAND − d]` is the entry of row `k`, column `k − d`.
    band: Vec<[f64; BAND + 1]>,
    /// With kinetic friction the system is not symmetric: `upper[k][BAND − d]` is the entry
    /// of row `k − d`, column `k`.
    upper: Vec<[f64; BAND + 1]>,
    /// The profile: row `k`'s first column that may be nonzero.
    lo: Vec<usize>,
    lambda: Vec<f64>,
    /// Rope contacts the active set dropped (they pulled).
    rope_dropped: Vec<bool>,
    /// Contacts of the rope with itself the active set dropped (they pulled).
    own_dropped: Vec<bool>,
    /// What each contact of the rope with itself has pushed with over the substep's passes so
    /// far (the sum of its multipliers), by its two segments, sorted.
    own_pushed: Vec<([usize; 2], f64)>,
    /// The segment pairs of `own_pushed`: the contacts the next pass lists however far
    /// apart (see [`super::contact::Pairs::contacts_of`]).
    own_kept: Vec<[usize; 2]>,
    /// This solve's rows outside the band, their right-hand sides, then their multiplier
    /// steps.
    far: Vec<Far>,
    far_lambda: Vec<f64>,
    /// Per far row, the band's solve of its column (`far.len()` columns of `rows.len()`).
    cols: Vec<f64>,
    /// The Schur complement of the band in the whole system, `far.len()` squared, row-major.
    schur: Vec<f64>,
    /// Each far row's diagonal before the band is eliminated: its pivot's scale.
    far_scale: Vec<f64>,
    /// Where the band splits into blocks solved apart (see [`cuts`]).
    cuts: Vec<usize>,
    /// The first row each point's rows start at (rows are in point order), and the count.
    row_start: Vec<usize>,
    /// Segments the last solve found slack (a rope does not push): they get no row.
    slack: Vec<bool>,
    /// The row of each point's normal and of each segment, if it has one.
    normal_row: Vec<Option<usize>>,
    segment_row: Vec<Option<usize>>,
    /// Whether the last pass's solves ended with its active set consistent (nothing left to
    /// release, free, catch, slacken or stick): with every row within [`RESIDUAL_M`] of its
    /// target too, a further pass would move nothing.
    consistent: bool,
    /// How many times the chain was solved: a test's measure of how often a pass solves again.
    #[cfg(test)]
    pub(crate) solves: u64,
}

impl ChainWork {
    /// The rope's contacts with itself that have pushed over the substep's passes so far, by
    /// their two segments, sorted: the next pass keeps them in its system.
    pub(crate) fn kept_contacts(&self) -> &[[usize; 2]] {
        &self.own_kept
    }
}

/// One solver pass over `body`: its lengths (compliance `compliance`, 1/EA in 1/N) and its
/// contacts with `bars` (rope diameter `diameter`, m) under `friction`, over a substep of
/// `dt` (s). `fresh` starts the substep's contacts anew (the first pass); later passes keep
/// the contacts and their modes. Moves the points and accumulates the segments' multipliers
/// in `body.lambda`. A later pass after one that left every row within [`RESIDUAL_M`] of its
/// target, with no new contact, is skipped: it would move nothing. Cost: O(n) per solve, at
/// most [`MAX_SOLVES`] solves, none for a skipped pass; no allocation once `work` has grown.
pub(crate) fn solve(
    body: &mut Body,
    bars: &[BarShape],
    (ropes, own): (&[RopeContact], &[SelfContact]),
    (friction, diameter): (Friction, f64),
    (compliance, dt): (f64, f64),
    fresh: bool,
    work: &mut ChainWork,
) {
    let n = body.len();
    if n < 2 {
        return;
    }
    work.predicted.clear();
    work.predicted.extend_from_slice(&body.x);
    if fresh || work.contacts.len() != n {
        work.contacts.clear();
        work.contacts.resize(n, None);
    }
    if fresh || work.tilt.len() != n {
        work.tilt.clear();
        work.tilt.resize(n, Vector3::zeros());
    }
    work.slack.clear();
    work.slack.resize(n, false);
    work.rope_dropped.clear();
    work.rope_dropped.resize(ropes.len(), false);
    work.own_dropped.clear();
    work.own_dropped.resize(own.len(), false);
    if fresh {
        work.own_pushed.clear();
    }
    // Contacts kept from the last pass face the axis where their points are now: a point
    // the last pass carried round the bar, pushed along its old normal, would be left inside.
    for (c, x) in work.contacts.iter_mut().zip(&body.x) {
        if let Some(c) = c
            && let Some(normal) = bars.get(c.bar).and_then(|bar| bar.normal_at(x))
        {
            c.normal = normal;
        }
    }
    let touched = touch(body, bars, (TOUCH_DIAMETERS * diameter, dt), work);
    group_runs(work);
    // A pass after one that left nothing to do, with no new contact, would move nothing. The
    // last pass's rows and positions are still in `work` (this rope's own), so its residual
    // is read here, only when a pass may be skipped, not after every pass.
    if !fresh
        && !touched
        && work.consistent
        && residual(body, bars, work) < RESIDUAL_M
        && ropes_apart(body, (ropes, own), diameter)
    {
        return;
    }
    let mut consistent = false;
    for _ in 0..MAX_SOLVES {
        place(body, bars, work);
        factor_and_solve(body, bars, (ropes, own, diameter), (compliance, dt), work);
        let mut changed = release_runs(body, bars, friction, dt, work);
        changed |= free_pulled(work);
        changed |= catch_penetrating(body, bars, work);
        changed |= update_slack(body, dt, work);
        if !changed {
            consistent = true;
            break;
        }
        group_runs(work);
    }
    // Kinetic friction against the slides of the first pass's settled active set, in the
    // system (later passes keep these tilts); a run it would turn back sticks, and the rest
    // are solved again.
    let mut again = fresh && update_tilt(body, friction, work);
    for _ in 0..MAX_SOLVES {
        if again {
            place(body, bars, work);
            factor_and_solve(body, bars, (ropes, own, diameter), (compliance, dt), work);
        }
        again = stick_reversed(body, work);
        if !again {
            break;
        }
    }
    body.x.copy_from_slice(&work.solved);
    work.own_pushed.clear();
    for (f, step) in work.far.iter().zip(&work.far_lambda) {
        if let Some(c) = own.get(f.contact)
            && f.before + step > 0.0
        {
            work.own_pushed.push((c.segs, f.before + step));
        }
    }
    work.own_pushed.sort_by_key(|p| p.0);
    work.own_kept.clear();
    work.own_kept.extend(work.own_pushed.iter().map(|p| p.0));
    for (k, row) in work.rows.iter().enumerate() {
        if let Row::Segment(i) = *row
            && let (Some(l), Some(step)) = (body.lambda.get_mut(i), work.lambda.get(k))
        {
            *l += step;
        }
    }
    work.consistent = consistent && !again;
}

/// Whether every rope contact of the pass, with other rope and with itself (`diameter` m
/// apart), is met within [`RESIDUAL_M`] already (each is listed because the ropes are closer
/// than a diameter). Cost: O(contacts).
fn ropes_apart(body: &Body, (ropes, own): (&[RopeContact], &[SelfContact]), diameter: f64) -> bool {
    let at = |seg: usize, s: f64| Some(body.x.get(seg)?.lerp(body.x.get(seg + 1)?, s));
    ropes
        .iter()
        .all(|r| at(r.seg, r.s).is_none_or(|p| r.reach - p.dot(&r.normal) < RESIDUAL_M))
        && own
            .iter()
            .all(|c| match (at(c.segs[0], c.at[0]), at(c.segs[1], c.at[1])) {
                (Some(a), Some(b)) => diameter - (a - b).dot(&c.normal) < RESIDUAL_M,
                _ => true,
            })
}

/// The largest error (m) the last solve's rows have at the positions it gave (`work.solved`,
/// which the pass copied into `body.x`): a segment's `|len − L + α̃ λ|` (its length off what
/// its tension stretches it to), a pressed point's distance off its bar's surface. Axial and
/// rope rows are linear, and met. Cost: O(rows).
fn residual(body: &Body, bars: &[BarShape], work: &ChainWork) -> f64 {
    let x = &work.solved;
    let mut worst: f64 = 0.0;
    for (row, e) in work.rows.iter().zip(&work.eqs) {
        let error = match *row {
            Row::Segment(i) => match (x.get(i), x.get(i + 1), body.rest.get(i), body.lambda.get(i))
            {
                (Some(a), Some(b), Some(rest), Some(l)) => (b - a).norm() - rest + e.soft * l,
                _ => 0.0,
            },
            Row::Normal => match (work.contacts.get(e.points[0]), x.get(e.points[0])) {
                (Some(Some(c)), Some(p)) => bars
                    .get(c.bar)
                    .map_or(0.0, |bar| bar.reach - bar.radial(p).0),
                _ => 0.0,
            },
            Row::Axial | Row::Rope(_) => 0.0,
        };
        worst = worst.max(error.abs());
    }
    worst
}

/// New contacts: each moving point within `touch` (m) of a bar's surface (the deepest bar)
/// that has none yet, over a substep of `dt` (s). A new contact slides if a neighbour does, or
/// if the point was already sliding over the bar faster than [`STICK_SPEED`]. Returns whether
/// any point got one.
fn touch(body: &Body, bars: &[BarShape], (touch, dt): (f64, f64), work: &mut ChainWork) -> bool {
    let mut touched = false;
    let gravity = Vector3::new(0.0, 0.0, -GRAVITY * dt);
    for i in 0..body.len() {
        if body.w[i] == 0.0 || work.contacts[i].is_some() {
            continue;
        }
        if let Some((bar, normal)) = deepest_bar(bars, &body.x[i], touch) {
            let neighbour_slides = [i.wrapping_sub(1), i + 1].iter().any(
                |&j| matches!(work.contacts.get(j), Some(Some(c)) if c.bar == bar && c.sliding),
            );
            // Its velocity at the end of the last substep (before this one's gravity).
            let v = body.v[i] - gravity;
            let moving = (v - normal * v.dot(&normal)).norm() > STICK_SPEED;
            work.contacts[i] = Some(Contact {
                bar,
                normal,
                sliding: neighbour_slides || moving,
                axial: true,
                pressed: false,
            });
            touched = true;
        }
    }
    touched
}

/// The runs of consecutive points touching one bar; a run slides if any of its points does,
/// and then all of them do (and slide along the bar if any does).
fn group_runs(work: &mut ChainWork) {
    work.runs.clear();
    let n = work.contacts.len();
    let mut i = 0;
    while i < n {
        let Some(c) = work.contacts[i] else {
            i += 1;
            continue;
        };
        let mut last = i;
        let (mut sliding, mut axial) = (c.sliding, c.axial);
        while let Some(Some(d)) = work.contacts.get(last + 1)
            && d.bar == c.bar
        {
            last += 1;
            sliding |= d.sliding;
            axial &= d.axial;
        }
        for c in work.contacts[i..=last].iter_mut().flatten() {
            c.sliding = sliding;
            c.axial = axial;
        }
        work.runs.push(Run {
            first: i,
            last,
            sliding,
        });
        i = last + 1;
    }
}

/// Where the solve starts from: a held run's points where they were at the start of the
/// substep, on the bar's surface, and fixed; every other point at its prediction.
fn place(body: &mut Body, bars: &[BarShape], work: &mut ChainWork) {
    body.x.copy_from_slice(&work.predicted);
    work.w.clear();
    work.w.extend_from_slice(&body.w);
    for (i, c) in work.contacts.iter().enumerate() {
        let Some(c) = c else { continue };
        let Some(bar) = bars.get(c.bar) else { continue };
        if !c.sliding {
            // Where it was, pushed out of the bar if it was inside (a point resting just
            // off the surface stays where it is).
            let prev = body.prev[i];
            let (d, normal) = bar.radial(&prev);
            body.x[i] = prev + normal * (bar.reach - d).max(0.0);
            work.w[i] = 0.0;
        }
    }
}

/// Lets slide each held run whose end tensions break the capstan relation (eq. 7),
/// `T_high > T_low · exp(μ_s θ)`, or that the rope pulls off its bar (no point of the run has
/// its normal towards the reaction the free segments at its ends need). Returns whether any
/// changed.
fn release_runs(
    body: &Body,
    bars: &[BarShape],
    friction: Friction,
    dt: f64,
    work: &mut ChainWork,
) -> bool {
    let n = body.len();
    let mut changed = false;
    for r in 0..work.runs.len() {
        let Run {
            first,
            last,
            sliding,
        } = work.runs[r];
        if sliding {
            continue;
        }
        // The tensions at its ends, low-passed: a held run's free neighbours jitter from one
        // substep to the next, and one slack instant would let any pull slip it.
        let smooth = |j: usize| body.smooth.get(j).copied().unwrap_or(0.0);
        let t_in = first.checked_sub(1).map_or(0.0, smooth);
        let t_out = if last + 1 < n { smooth(last) } else { 0.0 };
        let (lo, hi) = (t_in.min(t_out), t_in.max(t_out));
        // The run's own weight presses it on the bar too: friction up to μ_s times it holds
        // a run that nothing pulls (both ends slack).
        let own: f64 = (first..=last)
            .filter_map(|i| body.w.get(i).filter(|w| **w > 0.0).map(|w| 1.0 / w))
            .sum::<f64>()
            * GRAVITY
            * dt
            * dt;
        let theta = turning(body, first, last);
        // A run next to a fixed point (the anchor) is held by it, whatever friction says:
        // the rope cannot slide past it. The tension between the two is not read either: a
        // segment between two fixed points has no row, so it read as slack, and the run
        // slipped and was solved again at every substep.
        let fixed = |j: Option<usize>| j.and_then(|j| body.w.get(j)).is_some_and(|w| *w == 0.0);
        let anchored = fixed(first.checked_sub(1)) || fixed(Some(last + 1));
        let slips = !anchored && hi > lo * (friction.stat * theta).exp() + friction.stat * own;
        let pull = first
            .checked_sub(1)
            .map_or(Vector3::zeros(), |j| direction(body, j) * -t_in)
            + if last + 1 < n {
                direction(body, last) * t_out
            } else {
                Vector3::zeros()
            };
        // The bar can only push: the rope comes off when no point of the run has its normal
        // towards the reaction the run needs (the opposite of the free segments' pull).
        let pressed = work.contacts[first..=last]
            .iter()
            .flatten()
            .any(|c| -pull.dot(&c.normal) > 0.0);
        // Along the bar: the free segments' pull along it against μ_s times the run's normal
        // force, ∫T dθ ≈ the mean end tension times θ (plus its own weight).
        let axis = work.contacts[first]
            .and_then(|c| bars.get(c.bar))
            .map_or(Vector3::zeros(), |b| b.dir);
        let normal_force = (t_in + t_out) / 2.0 * theta + own;
        let along = !anchored && pull.dot(&axis).abs() > friction.stat * normal_force;
        if along {
            for c in work.contacts[first..=last].iter_mut().flatten() {
                c.axial = false;
            }
        }
        if slips || along || (pull != Vector3::zeros() && !pressed) {
            for c in work.contacts[first..=last].iter_mut().flatten() {
                c.sliding = true;
            }
            work.runs[r].sliding = true;
            changed = true;
        }
    }
    changed
}

/// Unit direction of segment `j` (zero if degenerate).
fn direction(body: &Body, j: usize) -> Vector3<f64> {
    match (body.x.get(j), body.x.get(j + 1)) {
        (Some(a), Some(b)) => (b - a).try_normalize(0.0).unwrap_or_else(Vector3::zeros),
        _ => Vector3::zeros(),
    }
}

/// The angle (rad) the rope turns through from the segment before point `first` to the
/// segment after point `last`.
fn turning(body: &Body, first: usize, last: usize) -> f64 {
    let mut theta = 0.0;
    let mut before = first.checked_sub(1).map(|j| direction(body, j));
    for j in first..=last.min(body.len().saturating_sub(2)) {
        let after = direction(body, j);
        if let Some(b) = before
            && b != Vector3::zeros()
            && after != Vector3::zeros()
        {
            theta += b.dot(&after).clamp(-1.0, 1.0).acos();
        }
        before = Some(after);
    }
    theta
}

/// Frees the sliding points whose normal multiplier pulls, and drops the rope contacts that
/// pull. Returns whether any was freed.
fn free_pulled(work: &mut ChainWork) -> bool {
    let mut freed = false;
    for (f, l) in work.far.iter().zip(&work.far_lambda) {
        if f.before + l < 0.0
            && let Some(d) = work.own_dropped.get_mut(f.contact)
        {
            *d = true;
            freed = true;
        }
    }
    for (row, l) in work.rows.iter().zip(&work.lambda) {
        if let Row::Rope(k) = *row
            && *l < 0.0
            && let Some(d) = work.rope_dropped.get_mut(k)
        {
            *d = true;
            freed = true;
        }
    }
    for (i, k) in work.normal_row.iter().enumerate() {
        if let Some(k) = k
            && work.lambda.get(*k).is_some_and(|l| *l < 0.0)
        {
            work.contacts[i] = None;
            work.tilt[i] = Vector3::zeros();
            freed = true;
        }
    }
    freed
}

/// Points the last solve left inside a bar without a normal row get one: free points become
/// sliding contacts, sliding contacts off the surface become pressed. Returns whether any
/// did.
fn catch_penetrating(body: &Body, bars: &[BarShape], work: &mut ChainWork) -> bool {
    let mut caught = false;
    for i in 0..body.len() {
        if body.w[i] == 0.0 || work.normal_row[i].is_some() {
            continue;
        }
        let x = work.solved[i];
        if let Some(c) = &mut work.contacts[i] {
            if c.sliding
                && bars
                    .get(c.bar)
                    .is_some_and(|bar| bar.radial(&x).0 < bar.reach)
            {
                c.pressed = true;
                caught = true;
            }
            continue;
        }
        if let Some((bar, normal)) = deepest_bar(bars, &x, 0.0) {
            // Its row starts from where the point is placed, so it faces the axis from there.
            let normal = bars
                .get(bar)
                .and_then(|b| b.normal_at(&body.x[i]))
                .unwrap_or(normal);
            work.contacts[i] = Some(Contact {
                bar,
                normal,
                sliding: true,
                axial: false,
                pressed: true,
            });
            caught = true;
        }
    }
    caught
}

/// Rope does not push: a segment the last solve compressed (past [`SLACK_FORCE_N`]) goes
/// slack (no row), and a slack one the solve stretched past its length gets its row back.
/// Returns whether any changed.
fn update_slack(body: &Body, dt: f64, work: &mut ChainWork) -> bool {
    let mut changed = false;
    for j in 0..body.len().saturating_sub(1) {
        let flips = match work.segment_row[j] {
            // Compressed: it goes slack.
            Some(k) => work
                .lambda
                .get(k)
                .is_some_and(|l| *l > SLACK_FORCE_N * dt * dt),
            // Slack and stretched: it is taut again.
            None => work.slack[j] && (work.solved[j + 1] - work.solved[j]).norm() > body.rest[j],
        };
        if flips {
            work.slack[j] = work.segment_row[j].is_some();
            changed = true;
        }
    }
    changed
}

/// Sets each sliding point's friction tilt, `μ_k` along its slide over the bar in the last
/// solve (its motion since the substep began, off the normal). Returns whether any point has
/// one.
fn update_tilt(body: &Body, friction: Friction, work: &mut ChainWork) -> bool {
    let mut any = false;
    for i in 0..body.len() {
        work.tilt[i] = Vector3::zeros();
        let Some(Some(c)) = work.contacts.get(i) else {
            continue;
        };
        if !c.sliding || body.w[i] == 0.0 {
            continue;
        }
        let moved = work.solved[i] - body.prev[i];
        if let Some(slide) = (moved - c.normal * moved.dot(&c.normal)).try_normalize(1e-12) {
            work.tilt[i] = slide * friction.dynamic;
            any = true;
        }
    }
    any
}

/// Coulomb friction stops a slide but never reverses it: each sliding run that the last solve
/// moved back against its slide (on the whole, along the tilts) is held instead. Returns
/// whether any was.
fn stick_reversed(body: &Body, work: &mut ChainWork) -> bool {
    let mut any = false;
    for r in 0..work.runs.len() {
        let Run {
            first,
            last,
            sliding,
        } = work.runs[r];
        if !sliding {
            continue;
        }
        let along: f64 = (first..=last)
            .map(|i| (work.solved[i] - body.prev[i]).dot(&work.tilt[i]))
            .sum();
        let tilted = (first..=last).any(|i| work.tilt[i] != Vector3::zeros());
        if tilted && along < 0.0 {
            for i in first..=last {
                if let Some(c) = &mut work.contacts[i] {
                    c.sliding = false;
                }
                work.tilt[i] = Vector3::zeros();
            }
            work.runs[r].sliding = false;
            any = true;
        }
    }
    any
}

/// Builds the rows at the placed positions (with the rope's contacts with itself, `diameter`
/// m apart, outside the band), factors the banded system, leaves the multiplier steps in
/// `work.lambda` and `work.far_lambda` and the positions they give in `work.solved`.
fn factor_and_solve(
    body: &Body,
    bars: &[BarShape],
    (ropes, own, diameter): (&[RopeContact], &[SelfContact], f64),
    (compliance, dt): (f64, f64),
    work: &mut ChainWork,
) {
    #[cfg(test)]
    {
        work.solves += 1;
    }
    let n = body.len();
    let (rows, eqs, rhs) = (&mut work.rows, &mut work.eqs, &mut work.lambda);
    rows.clear();
    eqs.clear();
    rhs.clear();
    work.normal_row.clear();
    work.normal_row.resize(n, None);
    work.segment_row.clear();
    work.segment_row.resize(n, None);
    work.row_start.clear();
    let zero = Vector3::zeros();
    let w = &work.w;
    // A one-point row at point `i` with gradient `g`, pushing along `push`.
    let single = |i: usize, g: Vector3<f64>, push: Vector3<f64>| Eq {
        points: [i, i],
        count: 1,
        grad: [g, zero],
        push: [push, zero],
        w: [w[i], 0.0],
        soft: 0.0,
    };
    // A two-point row at points `i`, `i + 1`, pushing along its gradient.
    let pair = |i: usize, g: [Vector3<f64>; 2], soft: f64| Eq {
        points: [i, i + 1],
        count: 2,
        grad: g,
        push: g,
        w: [w[i], w[i + 1]],
        soft,
    };
    // Whether any normal row is tilted by kinetic friction.
    let mut tilted = false;
    // The next rope contact to place (`ropes` is sorted by segment).
    let mut next_rope = 0;
    for i in 0..n {
        work.row_start.push(rows.len());
        // A sliding point off the surface (by more than ON_SURFACE_M) has no row: contacts
        // only push. The rope's centre line lies at `reach` from the axis (the bar's radius
        // plus the rope's).
        if w[i] > 0.0
            && let Some(c) = work.contacts[i]
            && let Some(gap) = bars
                .get(c.bar)
                .map(|bar| bar.reach - bar.radial(&body.x[i]).0)
            && (c.pressed || gap > -ON_SURFACE_M)
        {
            let tilt = work.tilt[i];
            tilted |= tilt != zero;
            work.normal_row[i] = Some(rows.len());
            rows.push(Row::Normal);
            eqs.push(single(i, c.normal, c.normal - tilt));
            rhs.push(gap);
        }
        // A sliding point whose run holds along the bar keeps its place along it.
        if w[i] > 0.0
            && let Some(c) = work.contacts[i]
            && c.sliding
            && c.axial
            && let Some(bar) = bars.get(c.bar)
        {
            rows.push(Row::Axial);
            eqs.push(single(i, bar.dir, bar.dir));
            rhs.push(-(body.x[i] - body.prev[i]).dot(&bar.dir));
        }
        // The segment's rope contacts.
        if i + 1 < n {
            while ropes.get(next_rope).is_some_and(|r| r.seg < i) {
                next_rope += 1;
            }
            for (k, r) in ropes.iter().enumerate().skip(next_rope) {
                if r.seg != i {
                    break;
                }
                if work.rope_dropped[k] || (w[i] == 0.0 && w[i + 1] == 0.0) {
                    continue;
                }
                let p = body.x[i].lerp(&body.x[i + 1], r.s);
                rows.push(Row::Rope(k));
                eqs.push(pair(i, [r.normal * (1.0 - r.s), r.normal * r.s], 0.0));
                rhs.push(r.reach - p.dot(&r.normal));
            }
        }
        // A segment between two fixed points has nothing to move; a slack one is free.
        if i + 1 < n && !work.slack[i] && (w[i] > 0.0 || w[i + 1] > 0.0) {
            let d = body.x[i + 1] - body.x[i];
            let len = d.norm();
            let dir = if len > 0.0 { d / len } else { Vector3::z() };
            let tilde = compliance * body.rest[i] / (dt * dt);
            work.segment_row[i] = Some(rows.len());
            rows.push(Row::Segment(i));
            eqs.push(pair(i, [-dir, dir], tilde));
            rhs.push(-(len - body.rest[i]) - tilde * body.lambda[i]);
        }
    }
    work.row_start.push(rows.len());
    // The system's profile: row `k` couples only the rows back to `lo[k]`, the first that
    // shares a point with it (rows are in point order), one or two rows back for most. Entry
    // (k, j) is row k's coupling with row j; with kinetic friction the system is not
    // symmetric, and only a normal row's push differs from its gradient.
    work.lo.clear();
    work.band.clear();
    work.upper.clear();
    let mut first = 0;
    for (k, (row, ek)) in rows.iter().zip(eqs.iter()).enumerate() {
        let low = ek.points[0];
        while let Some(ef) = eqs.get(first)
            && first < k
            && ef.points[1] < low
        {
            first += 1;
        }
        let lo = first.max(k.saturating_sub(BAND));
        work.lo.push(lo);
        let (mut lower, mut upper) = ([0.0; BAND + 1], [0.0; BAND + 1]);
        for (d, (rj, ej)) in rows[lo..=k].iter().zip(&eqs[lo..=k]).rev().enumerate() {
            lower[BAND - d] = ek.coupling(ej, tilted);
            if tilted && d > 0 {
                let normal = matches!(row, Row::Normal) || matches!(rj, Row::Normal);
                upper[BAND - d] = if normal {
                    ej.coupling(ek, true)
                } else {
                    lower[BAND - d]
                };
            }
        }
        // A segment's compliance on its diagonal (0 for the other rows).
        lower[BAND] += ek.soft;
        work.band.push(lower);
        if tilted {
            work.upper.push(upper);
        }
    }
    far_rows(body, (own, diameter), work);
    if !work.far.is_empty() {
        cuts(tilted, (&work.band, &work.upper), &mut work.cuts);
    }
    factor(tilted, &mut work.band, &mut work.upper, &work.lo);
    apply(
        tilted,
        (&work.band, &work.upper, &work.lo),
        (&mut work.lambda, 0),
    );
    if !work.far.is_empty() {
        solve_far(tilted, work);
    }
    work.solved.clear();
    work.solved.extend_from_slice(&body.x);
    for (e, step) in work.eqs.iter().zip(&work.lambda) {
        for a in 0..e.count.min(2) {
            if let Some(x) = work.solved.get_mut(e.points[a]) {
                *x += e.push[a] * (e.w[a] * step);
            }
        }
    }
    for (f, step) in work.far.iter().zip(&work.far_lambda) {
        for (q, p) in f.points.iter().enumerate() {
            if let Some(x) = work.solved.get_mut(*p) {
                *x += f.grad[q] * (f.w[q] * step);
            }
        }
    }
}

/// The rows of the rope's contacts with itself (`own`, each pair of points `diameter` m apart
/// along its normal) that the active set keeps and that can move, at the placed positions,
/// in `work.far`, their right-hand sides in `work.far_lambda`. Cost: O(contacts).
fn far_rows(body: &Body, (own, diameter): (&[SelfContact], f64), work: &mut ChainWork) {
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
            points
                .map(|p| body.x.get(p).copied())
                .into_iter()
                .collect::<Option<Vec<_>>>(),
            points
                .map(|p| work.w.get(p).copied())
                .into_iter()
                .collect::<Option<Vec<_>>>(),
        ) else {
            continue;
        };
        if work.own_dropped.get(k).copied().unwrap_or(true) || w.iter().all(|w| *w == 0.0) {
            continue;
        }
        let n_ = c.normal;
        let gap = (x[0].lerp(&x[1], s) - x[2].lerp(&x[3], t)).dot(&n_);
        // The two ranges of band rows in order, the second cut where it overlaps the first.
        let (r0, r1) = (near(a.min(b)), near(a.max(b)));
        let r1 = r1.start.max(r0.end)..r1.end.max(r0.end);
        work.far.push(Far {
            contact: k,
            points,
            grad: [n_ * (1.0 - s), n_ * s, -n_ * (1.0 - t), -n_ * t],
            w: [w[0], w[1], w[2], w[3]],
            near: [r0, r1],
            span: [0..0, 0..0],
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

/// Solves the whole system, the band (factored, its solve for its own right-hand side in
/// `work.lambda`) with the far rows (right-hand sides in `work.far_lambda`), through the
/// Schur complement of the band: `S = A_ff − A_fb A_bb⁻¹ A_bf`, `S λ_f = r_f − A_fb z`,
/// `λ_b = z − A_bb⁻¹ A_bf λ_f`. A far row that nothing moves independently of the rows before
/// it gets a zero step. Cost: per far row, a banded solve of the blocks of the band it
/// reaches (a held point splits the band, see [`cuts`]); O(far rows³) for S.
fn solve_far(tilted: bool, work: &mut ChainWork) {
    let ChainWork {
        band,
        upper,
        lo,
        eqs,
        lambda,
        far,
        far_lambda,
        cols,
        schur,
        far_scale,
        cuts,
        ..
    } = work;
    let k = far.len();
    // Each far row's column A_bb⁻¹ A_bf, stored over the blocks it reaches one after the other.
    cols.clear();
    for f in far.iter_mut() {
        let first = block(cuts, &f.near[0]);
        f.span = if f.near[1].is_empty() {
            [first, 0..0]
        } else {
            let second = block(cuts, &f.near[1]);
            if second.start < first.end {
                [first.start..second.end.max(first.end), 0..0]
            } else {
                [first, second]
            }
        };
        for rows in f.span.clone() {
            let at = cols.len();
            cols.extend(rows.clone().map(|b| {
                let e = eqs.get(b).filter(|_| f.near.iter().any(|r| r.contains(&b)));
                e.map_or(0.0, |e| f.coupling(e, &e.grad))
            }));
            if let Some(col) = cols.get_mut(at..) {
                apply(tilted, (band, upper, lo), (col, rows.start));
            }
        }
    }
    // Where each column starts in `cols`, and its entry at band row `b` (zero outside).
    let starts: Vec<usize> = far
        .iter()
        .scan(0, |at, f| {
            let here = *at;
            *at += f.span[0].len() + f.span[1].len();
            Some(here)
        })
        .collect();
    let entry = |c: usize, b: usize| -> f64 {
        let (Some(f), Some(at)) = (far.get(c), starts.get(c)) else {
            return 0.0;
        };
        let [s0, s1] = &f.span;
        let offset = if s0.contains(&b) {
            b - s0.start
        } else if s1.contains(&b) {
            s0.len() + b - s1.start
        } else {
            return 0.0;
        };
        cols.get(at + offset).copied().unwrap_or(0.0)
    };
    schur.clear();
    schur.resize(k * k, 0.0);
    far_scale.clear();
    for (c, (f, row)) in far.iter().zip(schur.chunks_exact_mut(k)).enumerate() {
        for (g, entry) in far.iter().zip(row.iter_mut()) {
            *entry = f.coupling_far(g);
        }
        far_scale.push(row.get(c).copied().unwrap_or(0.0));
        for b in f.near.iter().flat_map(|r| r.clone()) {
            let Some(e) = eqs.get(b) else { continue };
            let a = f.coupling(e, &e.push);
            if a == 0.0 {
                continue;
            }
            for (d, x) in row.iter_mut().enumerate() {
                *x -= a * entry(d, b);
            }
            if let (Some(r), Some(z)) = (far_lambda.get_mut(c), lambda.get(b)) {
                *r -= a * z;
            }
        }
    }
    dense_solve(schur, (k, far_scale), far_lambda);
    for ((f, at), step) in far.iter().zip(&starts).zip(far_lambda.iter()) {
        let mut at = *at;
        for rows in &f.span {
            let col = cols.get(at..at + rows.len()).unwrap_or(&[]);
            for (l, y) in lambda
                .get_mut(rows.clone())
                .unwrap_or(&mut [])
                .iter_mut()
                .zip(col)
            {
                *l -= y * step;
            }
            at += rows.len();
        }
    }
}

/// Solves the dense `k × k` system `a` (row-major, overwritten) for `rhs` in place by
/// Gaussian elimination without pivoting; a row whose pivot falls below [`PIVOT`] times
/// `scale` (its diagonal before the band was eliminated: it constrains nothing the other
/// rows do not) gets a zero step. Cost: O(k³).
fn dense_solve(a: &mut [f64], (k, scale): (usize, &[f64]), rhs: &mut [f64]) {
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

/// Factors the band in place: LDLᵀ ([`ldlt_factor`]), or LU ([`lu_factor`]) when kinetic
/// friction `tilted` it.
fn factor(
    tilted: bool,
    lower: &mut [[f64; BAND + 1]],
    upper: &mut [[f64; BAND + 1]],
    lo: &[usize],
) {
    if tilted {
        lu_factor(lower, upper, lo);
    } else {
        ldlt_factor(lower, lo);
    }
}

/// Solves the factored band (see [`factor`]) for `rhs` in place, the right-hand side of its
/// rows from `start` on (see [`ldlt_apply`]).
fn apply(
    tilted: bool,
    (lower, upper, lo): (&[[f64; BAND + 1]], &[[f64; BAND + 1]], &[usize]),
    rhs: (&mut [f64], usize),
) {
    if tilted {
        lu_apply(lower, upper, lo, rhs);
    } else {
        ldlt_apply(lower, lo, rhs);
    }
}

/// The rows the band splits at, in order, 0 and its size among them: row `k` is one when no
/// row from `k` on couples with a row before it (a point that cannot move, the anchor or a
/// held run, decouples the rows on either side), so the blocks between are solved apart.
/// Read before factoring (`upper` too when `tilted`). Cost: O(rows · BAND).
fn cuts(
    tilted: bool,
    (lower, upper): (&[[f64; BAND + 1]], &[[f64; BAND + 1]]),
    out: &mut Vec<usize>,
) {
    out.clear();
    let m = lower.len();
    // Walking back, the least column any row from `k` on reaches.
    let mut reach = m;
    for k in (0..m).rev() {
        for d in (1..=BAND.min(k)).rev() {
            let entry = |rows: &[[f64; BAND + 1]]| rows.get(k).is_some_and(|r| r[BAND - d] != 0.0);
            if entry(lower) || (tilted && entry(upper)) {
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

/// The block of the band (between two of `cuts`) that holds the rows `rows`, or the blocks
/// from the first's to the last's.
fn block(cuts: &[usize], rows: &Range<usize>) -> Range<usize> {
    let start = cuts.partition_point(|c| *c <= rows.start).saturating_sub(1);
    let end = cuts.partition_point(|c| *c < rows.end);
    cuts.get(start).copied().unwrap_or(0)..cuts.get(end).copied().unwrap_or(rows.end)
}

/// Factors the banded system of lower part `lower` (as [`ChainWork::band`], its diagonal
/// too) and upper part `upper` (see [`ChainWork::upper`]) in place, by an LU factorisation
/// without pivoting (Doolittle) within its profile `lo` (as [`ldlt_factor`]'s): `lower`
/// becomes L (unit diagonal, not stored) and U's diagonal, `upper` the rest of U. A row with
/// no positive pivot gets a zero pivot. Cost: O(Σ (k − lo[k])²).
fn lu_factor(lower: &mut [[f64; BAND + 1]], upper: &mut [[f64; BAND + 1]], lo: &[usize]) {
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

/// Solves the system [`lu_factor`] factored for `rhs` in place, the rows from `start` on (as
/// [`ldlt_apply`]). A row with a zero pivot gets a zero step. Cost: O(Σ (k − lo[k])) over the
/// block.
fn lu_apply(
    lower: &[[f64; BAND + 1]],
    upper: &[[f64; BAND + 1]],
    lo: &[usize],
    (rhs, start): (&mut [f64], usize),
) {
    let len = rhs.len();
    let (lower, upper) = (block_of(lower, start, len), block_of(upper, start, len));
    let lo = block_of(lo, start, len);
    let n = lower.len().min(upper.len()).min(lo.len());
    for k in 0..n {
        for d in 1..k + start - lo[k].max(start) + 1 {
            rhs[k] -= lower[k][BAND - d] * rhs[k - d];
        }
    }
    for k in (0..n).rev() {
        for d in 1..BAND.min(n - 1 - k) + 1 {
            if lo[k + d] > k + start {
                break;
            }
            rhs[k] -= upper[k + d][BAND - d] * rhs[k + d];
        }
        let ukk = lower[k][BAND];
        rhs[k] = if ukk != 0.0 { rhs[k] / ukk } else { 0.0 };
    }
}

/// Factors the symmetric banded system in `band` (see [`ChainWork::band`]) in place, by
/// LDLᵀ within its profile: row `k` has no entry left of column `lo[k]` (nondecreasing, at
/// most [`BAND`] back), and no fill-in leaves the profile. A row with no positive pivot
/// (nothing in it can move) gets a zero pivot. Cost: O(Σ (k − lo[k])²), O(n) for the
/// chain's one or two rows of coupling, O(n · BAND²) at most.
fn ldlt_factor(band: &mut [[f64; BAND + 1]], lo: &[usize]) {
    let n = band.len().min(lo.len());
    // Factor: band[k][BAND] becomes D_k, band[k][BAND − d] becomes L_{k, k−d}.
    for k in 0..n {
        let width = k - lo[k];
        for d in (1..width + 1).rev() {
            let j = k - d;
            // L_kj = (A_kj − Σ_{i<j} L_ki L_ji D_i) / D_j over both rows' profiles.
            let mut sum = band[k][BAND - d];
            let reach = k - lo[k].max(lo[j]);
            for e in (d + 1)..=reach {
                let i = k - e;
                sum -= band[k][BAND - e] * band[j][BAND - (j - i)] * band[i][BAND];
            }
            let dj = band[j][BAND];
            band[k][BAND - d] = if dj > 0.0 { sum / dj } else { 0.0 };
        }
        let mut dk = band[k][BAND];
        for d in 1..width + 1 {
            let l = band[k][BAND - d];
            dk -= l * l * band[k - d][BAND];
        }
        // A removed row keeps a zero pivot: its L entries are zero and its step is zero.
        band[k][BAND] = if dk > PIVOT * band[k][BAND].abs() {
            dk
        } else {
            0.0
        };
    }
}

/// Solves the system [`ldlt_factor`] factored for `rhs` in place, the right-hand side of the
/// rows from `start` on as many as it has: a block of the system that no row outside couples
/// with (see [`cuts`]), or all of it. A row with a zero pivot gets a zero step. Cost:
/// O(Σ (k − lo[k])) over the block.
fn ldlt_apply(band: &[[f64; BAND + 1]], lo: &[usize], (rhs, start): (&mut [f64], usize)) {
    let (band, lo) = (
        block_of(band, start, rhs.len()),
        block_of(lo, start, rhs.len()),
    );
    let n = band.len().min(lo.len());
    for k in 0..n {
        for d in 1..k + start - lo[k].max(start) + 1 {
            rhs[k] -= band[k][BAND - d] * rhs[k - d];
        }
    }
    for k in 0..n {
        let dk = band[k][BAND];
        rhs[k] = if dk > 0.0 { rhs[k] / dk } else { 0.0 };
    }
    // Back: the rows below `k` that reach back to it, a run (the profile is nondecreasing).
    for k in (0..n).rev() {
        for d in 1..BAND.min(n - 1 - k) + 1 {
            if lo[k + d] > k + start {
                break;
            }
            rhs[k] -= band[k + d][BAND - d] * rhs[k + d];
        }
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

    /// What `solve` makes of a fixed right-hand side is the dense solve of `dense`, to 1e-9.
    fn assert_solves_like(dense: &nalgebra::DMatrix<f64>, solve: impl FnOnce(&mut [f64])) {
        let rhs: Vec<f64> = (0..dense.nrows())
            .map(|i| (i as f64 * 0.37).sin())
            .collect();
        let mut x = rhs.clone();
        solve(&mut x);
        let want = dense
            .clone()
            .lu()
            .solve(&nalgebra::DVector::from_vec(rhs))
            .expect("regular");
        for (i, (got, want)) in x.iter().zip(want.iter()).enumerate() {
            assert!((got - want).abs() < 1e-9, "{i}: {got} vs {want}");
        }
    }

    #[test]
    fn the_banded_lu_solves_like_a_dense_solve() {
        // Nonsymmetric, of varying profile: B Cᵀ + 2 I, with C like B but tilted; row k
        // reaches back to lo[k] = k − w_k, and column k up to row lo[k].
        let n = 23;
        let (b, c) = (
            banded(n, |_, _| 0.0),
            banded(n, |i, j| ((i * 3 + j) % 5) as f64 / 20.0),
        );
        let dense = &b * c.transpose() + nalgebra::DMatrix::identity(n, n) * 2.0;
        let lo: Vec<usize> = (0..n).map(|k| k - width(k)).collect();
        let (mut lower, mut upper) = (vec![[0.0; BAND + 1]; n], vec![[0.0; BAND + 1]; n]);
        for k in 0..n {
            for d in 0..=BAND.min(k) {
                lower[k][BAND - d] = dense[(k, k - d)];
                if d > 0 {
                    upper[k][BAND - d] = dense[(k - d, k)];
                }
            }
        }
        lu_factor(&mut lower, &mut upper, &lo);
        assert_solves_like(&dense, |x| lu_apply(&lower, &upper, &lo, (x, 0)));
    }

    #[test]
    fn the_banded_ldlt_solves_like_a_dense_solve() {
        // Symmetric positive definite, of varying profile: B Bᵀ + I/2, row k reaching back to
        // lo[k] = k − w_k.
        let n = 23;
        let b = banded(n, |_, _| 0.0);
        let dense = &b * b.transpose() + nalgebra::DMatrix::identity(n, n) * 0.5;
        let lo: Vec<usize> = (0..n).map(|k| k - width(k)).collect();
        let mut band = vec![[0.0; BAND + 1]; n];
        for k in 0..n {
            for d in 0..=BAND.min(k) {
                band[k][BAND - d] = dense[(k, k - d)];
                if k - d < lo[k] {
                    assert_eq!(dense[(k, k - d)], 0.0, "outside the profile");
                }
            }
        }
        ldlt_factor(&mut band, &lo);
        assert_solves_like(&dense, |x| ldlt_apply(&band, &lo, (x, 0)));
    }
}
