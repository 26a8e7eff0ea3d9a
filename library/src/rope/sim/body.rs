//! One rope as the simulation holds it: a chain of point masses joined by inextensible
//! segments, laid in material order from its anchor (index 0) to the end at the spool.

use nalgebra::Vector3;

/// How the rope's last point is held.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum End {
    /// Free: the rope was released (or never held).
    Free,
    /// Held fast at `at` (m) by a vehicle that has let go of the knot: the spool locked.
    Held { at: Vector3<f64> },
    /// Held by a vehicle's spool at `at` (m), moving at `vel` (m/s), pulling with `force` (N):
    /// the spool pays rope out whenever the rope's end trails the spool by more than
    /// [`PAYOUT_GAP`] segments and takes it back when it is nearer than [`REEL_GAP`].
    Spool {
        at: Vector3<f64>,
        vel: Vector3<f64>,
        force: f64,
    },
}

/// Time constant of the low-passed segment tensions (s).
pub(crate) const TENSION_SMOOTHING_S: f64 = 0.02;

/// Gap (in segment lengths) from the rope's last point to the spool beyond which a segment is
/// paid out. Above 1 + [`REEL_GAP`], so a point taken back is not paid out again at once.
pub(crate) const PAYOUT_GAP: f64 = 1.5;
/// Gap (in segment lengths) below which the spool takes the rope's last segment back.
pub(crate) const REEL_GAP: f64 = 0.25;

/// A rope: positions, velocities and inverse masses of its points, the rest lengths of the
/// segments between them and the multipliers of their length constraints.
#[derive(Debug, Clone)]
pub(crate) struct Body {
    /// Point positions (m), material order.
    pub(crate) x: Vec<Vector3<f64>>,
    /// Positions at the start of the substep (m).
    pub(crate) prev: Vec<Vector3<f64>>,
    /// Velocities (m/s).
    pub(crate) v: Vec<Vector3<f64>>,
    /// Inverse masses (1/kg); 0 for a fixed point.
    pub(crate) w: Vec<f64>,
    /// When each point left the spool (s); `NEG_INFINITY` for points laid at the start.
    pub(crate) born: Vec<f64>,
    /// Rest length of segment `i` (points `i`, `i + 1`), m.
    pub(crate) rest: Vec<f64>,
    /// The substep's accumulated multiplier of segment `i`'s length constraint (kg·m); the
    /// segment's tension is `−λ/Δt²` (N).
    pub(crate) lambda: Vec<f64>,
    /// Segment `i`'s tension over the last substep (N·Δt², the last `−λ`): where a sliding
    /// contact's normal force is read from.
    pub(crate) tension: Vec<f64>,
    /// Segment `i`'s tension low-passed over [`TENSION_SMOOTHING_S`] (N·Δt²): what decides
    /// whether a run holds, steady where one substep's tension jitters.
    pub(crate) smooth: Vec<f64>,
    /// How the last point is held.
    pub(crate) end: End,
    /// Mass per metre (kg/m).
    pub(crate) mass_per_m: f64,
    /// Segment length new rope is paid out in (m).
    pub(crate) segment: f64,
    /// Whether the first point is fixed.
    anchored: bool,
    /// Whether the last point is fixed too (a test's second anchor).
    pinned_end: bool,
    /// Loads on the first and last points (kg).
    end_mass: [f64; 2],
}

impl Body {
    /// A rope laid straight through `points` (m), each consecutive pair one segment, of mass
    /// `mass_per_m` (kg/m), its first point fixed when `anchored`, paying out in segments of
    /// `segment` (m).
    pub(crate) fn new(
        points: &[Vector3<f64>],
        mass_per_m: f64,
        anchored: bool,
        segment: f64,
    ) -> Body {
        let mut body = Body {
            x: Vec::with_capacity(points.len()),
            prev: Vec::with_capacity(points.len()),
            v: Vec::with_capacity(points.len()),
            w: Vec::with_capacity(points.len()),
            born: Vec::with_capacity(points.len()),
            rest: Vec::with_capacity(points.len()),
            lambda: Vec::with_capacity(points.len()),
            tension: Vec::with_capacity(points.len()),
            smooth: Vec::with_capacity(points.len()),
            end: End::Free,
            mass_per_m,
            segment,
            anchored,
            pinned_end: false,
            end_mass: [0.0; 2],
        };
        for p in points {
            body.push(*p, Vector3::zeros(), f64::NEG_INFINITY);
        }
        body
    }

    /// Number of points.
    pub(crate) fn len(&self) -> usize {
        self.x.len()
    }

    /// Appends a point at `p` moving at `vel`, born at `t`, and recomputes the masses of it and
    /// its neighbour (each point carries half of each adjacent segment).
    pub(crate) fn push(&mut self, p: Vector3<f64>, vel: Vector3<f64>, t: f64) {
        if let Some(&q) = self.x.last() {
            self.rest.push((p - q).norm());
            self.lambda.push(0.0);
            self.tension.push(0.0);
            let last = self.smooth.last().copied().unwrap_or(0.0);
            self.smooth.push(last);
        }
        self.x.push(p);
        self.prev.push(p);
        self.v.push(vel);
        self.w.push(0.0);
        self.born.push(t);
        self.remass_tail();
    }

    /// Removes the last point (the spool takes its segment back); keeps at least two points.
    pub(crate) fn pop(&mut self) {
        if self.x.len() <= 2 {
            return;
        }
        self.x.pop();
        self.prev.pop();
        self.v.pop();
        self.w.pop();
        self.born.pop();
        self.rest.pop();
        self.lambda.pop();
        self.tension.pop();
        self.smooth.pop();
        self.remass_tail();
    }

    /// Inverse masses of the last two points from their segments.
    fn remass_tail(&mut self) {
        let n = self.x.len();
        for i in n.saturating_sub(2)..n {
            self.remass(i);
        }
    }

    /// Inverse mass of point `i`: half of each adjacent segment, plus the end loads; 0 for the
    /// anchor and for a lone point.
    pub(crate) fn remass(&mut self, i: usize) {
        let n = self.x.len();
        let left = i.checked_sub(1).and_then(|j| self.rest.get(j)).copied();
        let right = self.rest.get(i).copied();
        let mut mass = self.mass_per_m * (left.unwrap_or(0.0) + right.unwrap_or(0.0)) / 2.0;
        if i == 0 {
            mass += self.end_mass[0];
        }
        if i + 1 == n {
            mass += self.end_mass[1];
        }
        let fixed = (i == 0 && self.anchored) || (i + 1 == n && self.pinned_end) || mass <= 0.0;
        if let Some(w) = self.w.get_mut(i) {
            *w = if fixed { 0.0 } else { 1.0 / mass };
        }
    }

    /// Hangs `first` and `last` (kg) on the rope's two ends (a test's weights).
    #[cfg(test)]
    pub(crate) fn load_ends(&mut self, first: f64, last: f64) {
        self.end_mass = [first, last];
        self.remass(0);
        self.remass(self.x.len().saturating_sub(1));
    }

    /// Holds the rope's last point fast at `at` (m) from now on.
    pub(crate) fn hold_end(&mut self, at: Vector3<f64>) {
        if matches!(self.end, End::Held { .. }) {
            return;
        }
        self.end = End::Held { at };
        self.pinned_end = true;
        let last = self.x.len().saturating_sub(1);
        if let (Some(x), Some(v)) = (self.x.get_mut(last), self.v.get_mut(last)) {
            *x = at;
            *v = Vector3::zeros();
        }
        self.remass(last);
    }

    /// Fixes the last point where it is (a test's second anchor).
    #[cfg(test)]
    pub(crate) fn pin_end(&mut self) {
        self.pinned_end = true;
        self.remass(self.x.len().saturating_sub(1));
    }

    /// Kinetic energy of the moving points (J).
    #[cfg(test)]
    pub(crate) fn kinetic_energy(&self) -> f64 {
        self.v
            .iter()
            .zip(&self.w)
            .filter(|(_, w)| **w > 0.0)
            .map(|(v, w)| 0.5 * v.norm_squared() / w)
            .sum()
    }

    /// Material coordinate of point `i`: rope length from the anchor (m).
    pub(crate) fn material(&self, i: usize) -> f64 {
        self.rest.iter().take(i).sum()
    }
}
