//! The simulated world: ropes, bars and one substep of their motion.
//!
//! A substep (Macklin et al., "Small steps in physics simulation", 2019): predict every point
//! under gravity and the spool's pull, then passes of each rope's chain solve (lengths, bar
//! contacts and contacts with rope, the other rope held where it is), then velocities from the
//! positions moved, then the spools pay out or take back rope. Everything runs in a fixed order on one thread, so a
//! world stepped the same way gives the same result bit for bit.

use nalgebra::Vector3;

use super::body::{Body, End, PAYOUT_GAP, REEL_GAP, TENSION_SMOOTHING_S};
use super::chain::{self, ChainWork};
use super::contact::{BarShape, Friction, Pairs, RopeContact, SelfContact, deepest_bar};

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
    ropes: Vec<RopeContact>,
    /// The solved rope's contacts with itself.
    own: Vec<SelfContact>,
    /// Each body's solver state, by body: its contacts and their modes last from one pass to
    /// the next (shared, one rope's pass read the other's).
    chains: Vec<ChainWork>,
}

impl World {
    /// A world of `bars` with no rope yet.
    pub(crate) fn new(bars: Vec<BarShape>, physics: Physics) -> World {
        World {
            bodies: Vec::new(),
            bars,
            physics,
            pairs: Pairs::default(),
            ropes: Vec::new(),
            own: Vec::new(),
            chains: Vec::new(),
        }
    }

    /// Advances the world by one substep ending at time `t` (s): new rope paid out now is
    /// born at `t`. Cost: O(points + contact pairs) per solver pass.
    pub(crate) fn substep(&mut self, t: f64) {
        let p = self.physics;
        let dt = p.dt;
        let keep = (-p.damping_per_s * dt).exp();
        let g = Vector3::new(0.0, 0.0, -GRAVITY);
        for body in &mut self.bodies {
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
        // Boxes grown by the rope's radius plus its diameter of motion during the passes.
        self.pairs.find(&self.bodies, 3.0 * p.diameter);
        self.chains
            .resize_with(self.bodies.len(), ChainWork::default);
        for pass in 0..p.iterations {
            for b in 0..self.bodies.len() {
                // Rope on rope: each body's contacts against the other rope where it is now.
                // Its contacts with itself that pushed in this substep's earlier passes.
                let kept = match self.chains.get(b) {
                    Some(work) if pass > 0 => work.kept_contacts(),
                    _ => &[],
                };
                self.pairs.contacts_of(
                    &self.bodies,
                    (b, kept),
                    p.diameter,
                    (&mut self.ropes, &mut self.own),
                );
                let (Some(body), Some(work)) = (self.bodies.get_mut(b), self.chains.get_mut(b))
                else {
                    continue;
                };
                let material = (p.friction, p.diameter);
                let ropes = (self.ropes.as_slice(), self.own.as_slice());
                chain::solve(
                    body,
                    &self.bars,
                    ropes,
                    material,
                    (p.compliance, dt),
                    pass == 0,
                    work,
                );
            }
        }
        let reach = MAX_SPEED * dt;
        let bars = &self.bars;
        for body in &mut self.bodies {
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
            spool(body, t);
        }
    }

    /// How many times the chain has been solved, over every body and pass.
    #[cfg(test)]
    pub(crate) fn solves(&self) -> u64 {
        self.chains.iter().map(|c| c.solves).sum()
    }

    /// Kinetic energy of every rope (J).
    #[cfg(test)]
    pub(crate) fn kinetic_energy(&self) -> f64 {
        self.bodies.iter().map(Body::kinetic_energy).sum()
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
