//! The simulated world: ropes, bars and one substep of their motion.
//!
//! A substep (Macklin et al., "Small steps in physics simulation", 2019): predict every point
//! under gravity and the spool's pull, then passes of each rope's chain solve (lengths, bar
//! contacts and contacts with rope, the other rope held where it is), then velocities from the
//! positions moved, then the spools pay out or take back rope. Ropes that touch one another
//! are solved pass by pass in body order; ropes that do not are each stepped alone, which reads
//! nothing of the others, so with the `parallel` feature they run on rayon's threads and give
//! the same bits as one after another. A world stepped the same way gives the same result bit
//! for bit.

use nalgebra::Vector3;

use super::body::{Body, End, PAYOUT_GAP, REEL_GAP, TENSION_SMOOTHING_S};
use super::chain::{self, ChainWork};
use super::contact::{
    BarShape, Friction, Pairs, PointsBox, RopeContact, SelfContact, box_of, boxes_apart, boxes_of,
    deepest_bar, spread_axis,
};

/// Fastest a rope point moves in one substep (m/s): several times a vehicle's top speed.
pub(crate) const MAX_SPEED: f64 = 10.0;

/// Standard gravity (m/s²).
pub(crate) const GRAVITY: f64 = 9.81;

/// The constants of a substep.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Physics {
    /// Substep (s).
    pub(crate) dt: f64,
    /// Solver passes per substep.
    pub(crate) iterations: usize,
    /// Rope compliance 1/EA (1/N).
    pub(crate) compliance: f64,
    /// Viscous damping rate of every point's velocity (1/s).
    pub(crate) damping_per_s: f64,
    /// Rope diameter (m).
    pub(crate) diameter: f64,
    /// Rope-on-bar and rope-on-rope friction.
    pub(crate) friction: Friction,
}

/// Ropes and bars, stepped together.
#[derive(Debug, Clone)]
pub(crate) struct World {
    pub(crate) bodies: Vec<Body>,
    pub(crate) bars: Vec<BarShape>,
    pub(crate) physics: Physics,
    pairs: Pairs,
    /// The box of each body's points this substep, by body.
    boxes: Vec<PointsBox>,
    /// Each body's solver state, by body.
    solvers: Vec<Solver>,
    /// How many substeps in a row, up to the last, found every body's box apart.
    apart_for: usize,
}

/// One body's solver state: its chain's (its contacts and their modes last from one pass to
/// the next), its contacts found for a solve, and what it recorded through a block
/// ([`World::block`]).
#[derive(Debug, Clone, Default)]
struct Solver {
    work: ChainWork,
    scratch: Scratch,
    /// Its box after each substep's prediction, through the block.
    boxes: Vec<PointsBox>,
    /// How many points it had after each substep, through the block.
    lens: Vec<usize>,
}

/// One body's contacts for a solve: with other ropes and with itself, and its pairs where it
/// is stepped alone.
#[derive(Debug, Clone, Default)]
struct Scratch {
    ropes: Vec<RopeContact>,
    own: Vec<SelfContact>,
    pairs: Pairs,
}

/// What every body's part of a substep reads: its constants, the bars, the pairs found among
/// all bodies (none where their boxes are apart: each body finds its own) and the time it
/// ends at (s).
struct Step<'a> {
    physics: Physics,
    bars: &'a [BarShape],
    pairs: Option<&'a Pairs>,
    t: f64,
}

impl World {
    /// A world of `bars` with no rope yet.
    pub(crate) fn new(bars: Vec<BarShape>, physics: Physics) -> World {
        World {
            bodies: Vec::new(),
            bars,
            physics,
            pairs: Pairs::default(),
            boxes: Vec::new(),
            solvers: Vec::new(),
            apart_for: 0,
        }
    }

    /// Advances the world by one substep ending at time `t` (s): new rope paid out now is
    /// born at `t`. Cost: O(points + contact pairs) per solver pass.
    pub(crate) fn substep(&mut self, t: f64) {
        let p = self.physics;
        for body in &mut self.bodies {
            predict(body, &p);
        }
        let reach = reach(&p);
        let n = self.bodies.len();
        self.solvers.resize_with(n, Solver::default);
        boxes_of(&self.bodies, &mut self.boxes);
        let apart = boxes_apart(&self.boxes, reach);
        self.apart_for = if apart { self.apart_for + 1 } else { 0 };
        if !apart {
            self.pairs
                .find(&self.bodies, spread_axis(&self.boxes), reach);
        }
        let boxes = &self.boxes;
        let step = Step {
            physics: p,
            bars: &self.bars,
            pairs: (!apart).then_some(&self.pairs),
            t,
        };
        if !apart && self.pairs.join_bodies() {
            // Ropes touching one another: pass by pass, each rope against the others where
            // they are now.
            for pass in 0..p.iterations {
                for b in 0..n {
                    let Some(solver) = self.solvers.get_mut(b) else {
                        continue;
                    };
                    let bodies = &self.bodies;
                    let work = &mut solver.work;
                    let scratch = &mut solver.scratch;
                    scratch.contacts(&step, (|i| bodies.get(i as usize), b), work, pass);
                    if let Some(body) = self.bodies.get_mut(b) {
                        step.solve(body, scratch, work, pass);
                    }
                }
            }
            for body in &mut self.bodies {
                step.finish(body);
            }
        } else {
            // No rope touches another: each is stepped alone, the same bits in any order, so
            // on as many threads as there are ropes where the build allows.
            let own = |b: usize| apart.then(|| boxes.get(b..=b).unwrap_or_default());
            each_body(
                (&mut self.bodies, &mut self.solvers, &mut vec![(); n]),
                |b, body, solver, _| step.alone(b, body, solver, own(b)),
            );
        }
    }

    /// Whether the last `steps` substeps, at least, found every body's box apart: then the
    /// next ones likely will too, and a [`World::block`] of them is worth trying.
    pub(crate) fn apart_for(&self, steps: usize) -> bool {
        self.apart_for >= steps
    }

    /// Steps the world through the substeps ending at `times` (s), as many
    /// [`World::substep`]s would bit for bit, where at each of them every body's box stays
    /// apart from the others': then no body reads another, and each runs through the whole
    /// block on its own (on rayon's threads with the `parallel` feature) instead of all
    /// meeting at every substep, the slowest rope's substep holding the others up.
    ///
    /// Arguments: the times; each body's `lanes` entry, what it carries through the block;
    /// `before(b, body, t)`, which readies body `b` for the substep ending at `t` (its end),
    /// and `after(body, lane, i, t)`, which reads it after substep `i` of the block. Returns how many points the world had
    /// after each substep, or `None` where at some substep two boxes were not apart: then the
    /// world and the lanes are as they were, for the caller to step substep by substep (also
    /// when there is not one lane per body).
    /// Cost: what the substeps cost, plus a copy of every body and its solver state.
    pub(crate) fn block<L: Clone + Send>(
        &mut self,
        times: &[f64],
        lanes: &mut [L],
        before: impl Fn(usize, &mut Body, f64) + Sync,
        after: impl Fn(&Body, &mut L, usize, f64) + Sync,
    ) -> Option<Vec<usize>> {
        let p = self.physics;
        let n = self.bodies.len();
        if lanes.len() != n {
            return None;
        }
        self.solvers.resize_with(n, Solver::default);
        let saved = (self.bodies.clone(), self.solvers.clone(), lanes.to_vec());
        let bars = &self.bars;
        each_body(
            (&mut self.bodies, &mut self.solvers, lanes),
            |b, body, solver, lane| {
                solver.boxes.clear();
                solver.lens.clear();
                for (i, &t) in times.iter().enumerate() {
                    before(b, body, t);
                    predict(body, &p);
                    let own = box_of(body);
                    let step = Step {
                        physics: p,
                        bars,
                        pairs: None,
                        t,
                    };
                    step.alone(b, body, solver, Some(std::slice::from_ref(&own)));
                    solver.boxes.push(own);
                    solver.lens.push(body.len());
                    after(body, lane, i, t);
                }
            },
        );
        let reach = reach(&p);
        let mut points = Vec::with_capacity(times.len());
        for i in 0..times.len() {
            self.boxes.clear();
            self.boxes.extend(
                self.solvers
                    .iter()
                    .map(|s| s.boxes.get(i).copied().flatten()),
            );
            if !boxes_apart(&self.boxes, reach) {
                let (bodies, solvers, kept) = saved;
                (self.bodies, self.solvers) = (bodies, solvers);
                lanes.clone_from_slice(&kept);
                self.apart_for = 0;
                return None;
            }
            points.push(self.solvers.iter().filter_map(|s| s.lens.get(i)).sum());
        }
        self.apart_for += times.len();
        Some(points)
    }

    /// How many times the chain has been solved, over every body and pass.
    #[cfg(test)]
    pub(crate) fn solves(&self) -> u64 {
        self.solvers.iter().map(|s| s.work.solves).sum()
    }

    /// Kinetic energy of every rope (J).
    #[cfg(test)]
    pub(crate) fn kinetic_energy(&self) -> f64 {
        self.bodies.iter().map(Body::kinetic_energy).sum()
    }
}

/// How far apart (m) two points' boxes are grown to find their segments' contacts: the
/// rope's radius plus its diameter of motion during the passes.
fn reach(p: &Physics) -> f64 {
    3.0 * p.diameter
}

/// Predicts `body`'s points for a substep under `p`: the spool's pull on its last point,
/// gravity and damping on every free point; keeps where they were and takes the segments'
/// tensions from the last substep's multipliers.
fn predict(body: &mut Body, p: &Physics) {
    let dt = p.dt;
    let keep = (-p.damping_per_s * dt).exp();
    let g = Vector3::new(0.0, 0.0, -GRAVITY);
    if let (End::Spool { at, force, .. }, Some(&x), Some(&w)) =
        (body.end, body.x.last(), body.w.last())
        && let Some(dir) = (at - x).try_normalize(1e-12)
        && let Some(v) = body.v.last_mut()
    {
        *v += dir * (force * w * dt);
    }
    for ((x, prev), (v, &w)) in body
        .x
        .iter_mut()
        .zip(body.prev.iter_mut())
        .zip(body.v.iter_mut().zip(&body.w))
    {
        *prev = *x;
        if w > 0.0 {
            *v = (*v + g * dt) * keep;
            *x += *v * dt;
        } else {
            *v = Vector3::zeros();
        }
    }
    let blend = (dt / TENSION_SMOOTHING_S).min(1.0);
    for ((t, s), l) in body
        .tension
        .iter_mut()
        .zip(body.smooth.iter_mut())
        .zip(body.lambda.iter_mut())
    {
        *t = (-*l).max(0.0);
        *s += (*t - *s) * blend;
        *l = 0.0;
    }
}

/// Pays rope out of a spool the rope's end trails by more than [`PAYOUT_GAP`] segments, in
/// segments laid straight towards it, or takes the last segment back when the end is nearer
/// than [`REEL_GAP`].
fn spool(body: &mut Body, t: f64) {
    let End::Spool { at, vel, .. } = body.end else {
        return;
    };
    let l = body.segment;
    while let Some(&x) = body.x.last() {
        let gap = at - x;
        let dist = gap.norm();
        if dist > PAYOUT_GAP * l {
            body.push(x + gap * (l / dist), vel, t);
        } else {
            if dist < REEL_GAP * l && body.len() > 2 && body.w.last().is_some_and(|w| *w > 0.0) {
                body.pop();
            }
            break;
        }
    }
}

impl Scratch {
    /// Finds body `b`'s contacts for pass `pass` from the world's pairs, or its own where it
    /// found them alone, the bodies looked up by world index through `bodies` (where no pair
    /// joins two ropes, only `b` itself): against other ropes where they are now, and with
    /// itself, keeping those that pushed in the substep's earlier passes.
    fn contacts<'b>(
        &mut self,
        step: &Step,
        (bodies, b): (impl Fn(u32) -> Option<&'b Body>, usize),
        work: &ChainWork,
        pass: usize,
    ) {
        let kept = if pass > 0 { work.kept_contacts() } else { &[] };
        step.pairs.unwrap_or(&self.pairs).contacts_of(
            bodies,
            (b, kept),
            step.physics.diameter,
            (&mut self.ropes, &mut self.own),
        );
    }
}

impl Step<'_> {
    /// Steps `body` (world index `b`) through the substep's passes alone, reading no other
    /// body: with the pairs it finds itself, swept along the axis its own points spread
    /// furthest along (its box `own`) where every box is apart, so that it moves as it would
    /// in a world of its own, else with the world's.
    fn alone(&self, b: usize, body: &mut Body, solver: &mut Solver, own: Option<&[PointsBox]>) {
        let (work, scratch) = (&mut solver.work, &mut solver.scratch);
        if let Some(own) = own {
            let reach = reach(&self.physics);
            scratch
                .pairs
                .find_alone((body, b as u32), spread_axis(own), reach);
        }
        for pass in 0..self.physics.iterations {
            let alone = |i: u32| (i as usize == b).then_some(&*body);
            scratch.contacts(self, (alone, b), work, pass);
            self.solve(body, scratch, work, pass);
        }
        self.finish(body);
    }

    /// One pass of `body`'s chain solve against the contacts in `scratch`.
    fn solve(&self, body: &mut Body, scratch: &Scratch, work: &mut ChainWork, pass: usize) {
        let p = self.physics;
        chain::solve(
            body,
            self.bars,
            (scratch.ropes.as_slice(), scratch.own.as_slice()),
            (p.friction, p.diameter),
            (p.compliance, p.dt),
            pass == 0,
            work,
        );
    }

    /// After the passes: `body`'s velocities from the positions moved (a step faster than
    /// [`MAX_SPEED`] cut short), then its spool pays out or takes back rope.
    fn finish(&self, body: &mut Body) {
        let dt = self.physics.dt;
        let reach = MAX_SPEED * dt;
        let bars = self.bars;
        for ((v, x), (prev, &w)) in body
            .v
            .iter_mut()
            .zip(body.x.iter_mut())
            .zip(body.prev.iter().zip(&body.w))
        {
            if w > 0.0 {
                // A solve that would move a point faster than any rope here moves is cut
                // short: it is a solver transient (the next substep takes up what is left).
                let step = *x - prev;
                let len = step.norm();
                if len > reach {
                    *x = prev + step * (reach / len);
                    // Cut short along a straight line, it may now cut a bar it was going
                    // round: put it back on the bar's surface.
                    if let Some((b, normal)) = deepest_bar(bars, x, 0.0)
                        && let Some(bar) = bars.get(b)
                    {
                        *x += normal * (bar.reach - bar.radial(x).0);
                    }
                }
                *v = (*x - prev) / dt;
            }
        }
        spool(body, self.t);
    }
}

/// Steps every body alone with `alone(index, body, its solver, its lane)`: on the threads of
/// rayon's pool with the `parallel` feature, else one after another. Each body's step reads
/// only itself, its lane and the world's constants, so both give the same bits.
fn each_body<L: Send>(
    (bodies, solvers, lanes): (&mut [Body], &mut [Solver], &mut [L]),
    alone: impl Fn(usize, &mut Body, &mut Solver, &mut L) + Sync,
) {
    #[cfg(feature = "parallel")]
    {
        use rayon::prelude::*;
        bodies
            .par_iter_mut()
            .zip(solvers.par_iter_mut())
            .zip(lanes.par_iter_mut())
            .enumerate()
            .for_each(|(b, ((body, solver), lane))| alone(b, body, solver, lane));
    }
    #[cfg(not(feature = "parallel"))]
    for (b, ((body, solver), lane)) in bodies.iter_mut().zip(solvers).zip(lanes).enumerate() {
        alone(b, body, solver, lane);
    }
}
