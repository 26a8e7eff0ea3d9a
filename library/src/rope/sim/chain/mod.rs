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
use super::contact::{BarShape, Friction, RopeContact, SelfContact, deepest_bar};
use super::world::GRAVITY;
use band::{BAND, Band};
use crossing::{Far, far_rows, solve_far};

mod band;
mod crossing;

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
    /// The system of the rows, then its factors.
    system: Band,
    lambda: Vec<f64>,
    /// Rope contacts the active set dropped (they pulled).
    rope_dropped: Vec<bool>,
    /// Contacts of the rope with itself the active set dropped (they pulled).
    own_dropped: Vec<bool>,
    /// What each contact of the rope with itself has pushed with over the substep's passes so
    /// far (the sum of its multipliers), by its two segments, sorted.
    own_pushed: Vec<([usize; 2], f64)>,
    /// This solve's rows outside the band, their right-hand sides, then their multiplier
    /// steps.
    far: Vec<Far>,
    far_lambda: Vec<f64>,
    /// Per far row, its column and its row of coupling with the band over its pieces, then
    /// their halves (see [`crossing`]), one far row after the other.
    cols: Vec<f64>,
    lefts: Vec<f64>,
    /// The Schur complement of the band in the whole system, `far.len()` squared, row-major.
    schur: Vec<f64>,
    /// Each far row's diagonal before the band is eliminated: its pivot's scale.
    far_scale: Vec<f64>,
    /// Where the band splits into blocks solved apart (see [`Band::cuts`]), and the blocks
    /// the far rows reach.
    cuts: Vec<usize>,
    blocks: Vec<Range<usize>>,
    /// A right-hand side over the band.
    scratch: Vec<f64>,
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
    /// their two segments, sorted, with what they pushed: the next pass keeps them in its
    /// system (see [`super::contact::Pairs::contacts_of`]).
    pub(crate) fn kept_contacts(&self) -> &[([usize; 2], f64)] {
        &self.own_pushed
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
    work.system.clear(tilted);
    let mut first = 0;
    for (k, (row, ek)) in rows.iter().zip(eqs.iter()).enumerate() {
        let low = ek.points[0];
        while let Some(ef) = eqs.get(first)
            && first < k
            && ef.points[1] < low
        {
            first += 1;
        }
        // Within the band by its width's count (see [`BAND`]); the bound only guards it.
        debug_assert!(first + BAND >= k, "row {k} reaches back to {first}");
        let lo = first.max(k.saturating_sub(BAND));
        // The row is filled where it is kept: one built on the stack entry by entry and
        // copied in whole stalled on reading back what was just written (a tenth of the
        // rows' cost).
        let system = &mut work.system;
        system.lo.push(lo);
        system.lower.push([0.0; BAND + 1]);
        if tilted {
            system.upper.push([0.0; BAND + 1]);
        }
        let (Some(lower), mut upper) = (
            system.lower.last_mut(),
            system.upper.last_mut().filter(|_| tilted),
        ) else {
            continue;
        };
        for (d, (rj, ej)) in rows[lo..=k].iter().zip(&eqs[lo..=k]).rev().enumerate() {
            lower[BAND - d] = ek.coupling(ej, tilted);
            if d > 0
                && let Some(upper) = upper.as_deref_mut()
            {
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
    }
    far_rows(body, (own, diameter), work);
    if !work.far.is_empty() {
        work.system.cuts(&mut work.cuts);
    }
    work.system.factor();
    work.system.solve((&mut work.lambda, 0));
    if !work.far.is_empty() {
        solve_far(work);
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
