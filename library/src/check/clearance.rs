//! Sampled clearance checks of a plan: vehicles against bars, rope already laid, the ground
//! and each other.
//!
//! The clearance `d` of a knot is the design target (the cross arcs keep exactly `d` from the
//! bar surface); a vehicle closer than d to a bar surface or to laid rope (by more than
//! [`CLEARANCE_TOLERANCE_M`]) is a violation. Near a knot, the rope ends at that knot are the vehicle's own work and are
//! not counted as obstacles within [`KNOT_ZONE`] clearances of it.

use std::cell::RefCell;

use nalgebra::{Point3, Vector3};
use rustc_hash::{FxHashMap, FxHashSet};

use crate::check::feasibility::{Code, Violation};
use crate::check::grid::{Capsule, Cover, for_cells};
use crate::check::kept_grid::KeptGrid;
use crate::check::track::{CHUNK, bounds};
use crate::check::track::{SAMPLE_DT, Track};
use crate::design::Design;
use crate::knot::library::DEFAULT_CLEARANCE_M;
use crate::plan::output::{KnotPlan, LinkPlan, VehiclePlan};

/// Shortfall of the clearance (m) still taken as kept: the rounding of points placed at exactly
/// d (the arcs, the visited points), far below any flying precision.
pub const CLEARANCE_TOLERANCE_M: f64 = 1e-6;
/// Radius around a knot, in knot clearances `c = d + bar radius`, where the rope ends at that
/// knot are not obstacles.
pub const KNOT_ZONE: f64 = 3.0;

/// Rope a vehicle handles on purpose while it routes: the links `links` (indices in the plan),
/// within `radius` (m) of any point of `around` (the route's ends, at the knots it works at).
/// All other laid rope is an obstacle everywhere.
#[derive(Debug, Clone, Copy, Default)]
pub struct OwnWork<'a> {
    /// The links whose rope is the vehicle's own work near `around`.
    pub links: &'a [usize],
    /// Where the vehicle works (m).
    pub around: &'a [Point3<f64>],
    /// How far from `around` the own rope is ignored (m).
    pub radius: f64,
}

impl OwnWork<'_> {
    /// Whether rope piece `c` is the vehicle's own work: of one of its links, and coming within
    /// the radius of where it works.
    fn covers(&self, c: &Capsule) -> bool {
        self.links.contains(&c.owner) && self.around.iter().any(|q| c.distance(q) < self.radius)
    }
}

/// What a vehicle must keep clear of while routing: the bars of a design and the rope laid so
/// far (each link from the time it is complete), indexed for fast queries.
pub struct Obstacles {
    bars: KeptGrid,
    ropes: KeptGrid,
    /// When each indexed link was complete (s), by link index; `None` until laid.
    done: Vec<Option<f64>>,
    reach: f64,
    /// The cells queried since recording started, if recording.
    footprint: RefCell<Option<Footprint>>,
}

/// The grid cells a vehicle's queries looked at: all its routes depend on is what lies there.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Footprint {
    cells: FxHashSet<[i64; 3]>,
    /// A query covered more cells than the grid indexes one by one: it saw everything.
    everything: bool,
}

/// What a footprint saw of the obstacles: every bar with a piece in its cells (or a large one)
/// as its index and the generation of its axis; and every link with rope there, the vehicle's
/// own left out, as its index, the generation of its polyline and the time it was laid (its
/// bits, `u64::MAX` if not laid). Equal contents give equal query results.
#[derive(Debug, Clone, PartialEq)]
pub struct Seen {
    bars: Vec<[u64; 2]>,
    ropes: Vec<[u64; 3]>,
}

/// What recorded queries looked at (their [`Footprint`]) and what they saw there ([`Seen`]),
/// from [`Obstacles::take_looked`]: what a result computed from those queries depends on of
/// the obstacles.
#[derive(Debug, Clone, PartialEq)]
pub struct Looked {
    footprint: Footprint,
    seen: Seen,
    /// The links left out as the vehicle's own.
    own: Vec<usize>,
    /// The epochs of the bar and rope grids when it was last known to hold.
    epochs: [u64; 2],
}

/// The obstacle grids of a plan, kept for the next plan's obstacles (see
/// [`Obstacles::into_kept`]).
#[derive(Debug)]
pub(crate) struct KeptObstacles {
    bars: KeptGrid,
    ropes: KeptGrid,
}

impl Obstacles {
    /// Indexes the bars of `design` for queries up to `reach` metres from their surfaces; no
    /// rope yet (see [`Self::index_ropes`]).
    pub fn new(design: &Design, reach: f64) -> Obstacles {
        Obstacles::keeping(design, reach, None)
    }

    /// [`Self::new`], with the grids `kept` from the previous plan's obstacles (see
    /// [`Self::into_kept`]) if they were laid out for the same reach: only the bars, and
    /// then the links' ropes, that moved are indexed again, and recorded footprints that
    /// none of them touched are known to see what they saw (see [`Self::still`]).
    pub(crate) fn keeping(design: &Design, reach: f64, kept: Option<KeptObstacles>) -> Obstacles {
        let cell = (4.0 * reach).max(0.5);
        let (mut bars, ropes) = match kept {
            Some(k) => (k.bars.laid_out(cell, reach), k.ropes.laid_out(cell, reach)),
            None => (KeptGrid::new(cell, reach), KeptGrid::new(cell, reach)),
        };
        let axes: Vec<([[f64; 3]; 2], f64)> = design
            .bars
            .iter()
            .map(|b| ([b.start().coords.into(), b.end().coords.into()], b.radius_m))
            .collect();
        bars.index(axes.iter().map(|(axis, radius)| (axis.as_slice(), *radius)));
        Obstacles {
            bars,
            ropes,
            done: Vec::new(),
            reach,
            footprint: RefCell::new(None),
        }
    }

    /// Starts (again) recording the cells queried, from an empty footprint.
    pub fn record(&self) {
        self.footprint.replace(Some(Footprint::default()));
    }

    /// What the queries since [`Self::record`] looked at, and what lies there now, leaving
    /// out the rope of the links `own`; recording stops. `None` when they saw everything (or
    /// nothing was recording). Cost: O(cells × capsules per cell).
    pub fn take_looked(&self, own: &[usize]) -> Option<Looked> {
        let footprint = self.footprint.take()?;
        let seen = self.seen(&footprint, own)?;
        Some(Looked {
            footprint,
            seen,
            own: own.to_vec(),
            epochs: self.epochs(),
        })
    }

    /// Whether the cells `looked` covers still hold what it saw there (the rope of the links
    /// `own` left out): queries there give the same results as then. If so, `looked` is
    /// known to hold at these obstacles' epochs.
    ///
    /// Cost: where `looked` held for the previous plan's obstacles (those these were kept
    /// from) and the cells indexed again since are none of its cells, O(the fewer of those
    /// cells and its cells + the links it saw); otherwise as [`Self::take_looked`].
    pub fn still(&self, looked: &mut Looked, own: &[usize]) -> bool {
        if looked.own != own || looked.footprint.everything {
            return false;
        }
        let now = self.epochs();
        let cells = &looked.footprint.cells;
        let untouched = looked.epochs == now
            || (looked.epochs.map(|e| e + 1) == now
                && !self.bars.changed_any(cells)
                && !self.ropes.changed_any(cells));
        let holds = if untouched {
            // The cells list the same pieces: only when the ropes there were laid can differ.
            looked
                .seen
                .ropes
                .iter()
                .all(|&[l, _, done]| self.done_bits(l as usize) == done)
        } else {
            self.seen(&looked.footprint, own).as_ref() == Some(&looked.seen)
        };
        if holds {
            looked.epochs = now;
        }
        holds
    }

    /// The epochs of the bar and rope grids.
    fn epochs(&self) -> [u64; 2] {
        [self.bars.epoch(), self.ropes.epoch()]
    }

    /// When link `l` was laid, as bits; `u64::MAX` if it was not.
    fn done_bits(&self, l: usize) -> u64 {
        self.laid_at(l).map_or(u64::MAX, f64::to_bits)
    }

    /// When link `l` was laid (s), if it was.
    fn laid_at(&self, l: usize) -> Option<f64> {
        self.done.get(l).copied().flatten()
    }

    /// Notes a query of the cells of the box `[lo, hi]`.
    fn note(&self, lo: &Vector3<f64>, hi: &Vector3<f64>) {
        let mut recording = self.footprint.borrow_mut();
        let Some(f) = recording.as_mut() else { return };
        match self.bars.grid.cover(lo, hi) {
            Cover::Cells(range) => for_cells(range, |key| {
                f.cells.insert(key);
            }),
            // A box without cells (not finite) is not trusted to have seen nothing.
            Cover::All | Cover::Nothing => f.everything = true,
        }
    }

    /// What `footprint` sees of these obstacles, leaving out the rope of the links `own`.
    /// `None` when the footprint saw everything. Cost: O(capsules listed in its cells).
    fn seen(&self, footprint: &Footprint, own: &[usize]) -> Option<Seen> {
        if footprint.everything {
            return None;
        }
        let bars = &self.bars;
        let seen_bars = set_bits(&mark(bars, footprint))
            .filter_map(|b| Some([b as u64, bars.generation(b)?]))
            .collect();
        let ropes = &self.ropes;
        let seen_ropes = set_bits(&mark(ropes, footprint))
            .filter(|l| !own.contains(l))
            .filter_map(|l| Some([l as u64, ropes.generation(l)?, self.done_bits(l)]))
            .collect();
        Some(Seen {
            bars: seen_bars,
            ropes: seen_ropes,
        })
    }

    /// The grid's cell size and reach (m): footprints compare only between equal grids.
    pub fn grid(&self) -> [f64; 2] {
        [self.bars.grid.cell, self.reach]
    }

    /// Indexes the links' ropes, one polyline (m) per link in link order (empty for a link
    /// without rope); each is an obstacle once laid (see [`Self::laid`]). Links indexed
    /// before with the same polyline are kept as they are. Forgets what was laid. Cost:
    /// O(points), plus O(cells covered) per piece of a link indexed anew.
    pub fn index_ropes<'a>(&mut self, ropes: impl ExactSizeIterator<Item = &'a [[f64; 3]]>) {
        self.done = vec![None; ropes.len()];
        self.ropes.index(ropes.map(|r| (r, 0.0)));
    }

    /// Link `owner`'s rope is laid from time `t_done` (s) on.
    pub fn laid(&mut self, owner: usize, t_done: f64) {
        if let Some(slot) = self.done.get_mut(owner) {
            *slot = Some(t_done);
        }
    }

    /// The grids, to keep for the next plan's obstacles (see [`Self::keeping`]).
    pub(crate) fn into_kept(self) -> KeptObstacles {
        KeptObstacles {
            bars: self.bars,
            ropes: self.ropes,
        }
    }

    /// Distance from `p` to the nearest bar surface within the indexed reach (m), or infinity
    /// if no bar is that near. Cost: O(bars in the point's grid cell).
    pub fn clearance(&self, p: &Point3<f64>) -> f64 {
        self.near(p).map(|(_, d)| d).fold(f64::INFINITY, f64::min)
    }

    /// The bars within the indexed reach of `p` (and perhaps some farther): index in the
    /// design and distance to the surface (m).
    pub fn near<'a>(&'a self, p: &'a Point3<f64>) -> impl Iterator<Item = (usize, f64)> + 'a {
        self.note(&p.coords, &p.coords);
        self.bars.grid.near(p).map(|c| (c.owner, c.distance(p)))
    }

    /// Distance from `p` at time `t` to the nearest bar or laid rope within the reach (m),
    /// the vehicle's `own` work excepted.
    pub fn clearance_at(&self, p: &Point3<f64>, t: f64, own: &OwnWork) -> f64 {
        let rope = self
            .ropes
            .grid
            .near(p)
            .filter(|c| self.counts(c, t, own))
            .map(|c| c.distance(p));
        rope.fold(self.clearance(p), f64::min)
    }

    /// Whether every point of `path`, at time `t`, keeps `clearance` (m, at most the indexed
    /// reach) from every bar and laid rope, the vehicle's `own` work excepted. Points are
    /// tested in chunks: only obstacles whose boxes come within `clearance` of a chunk's box
    /// are measured. Cost: O(points + cells covered).
    pub fn path_clear(&self, path: &[Point3<f64>], t: f64, own: &OwnWork, clearance: f64) -> bool {
        let mut near = Near::default();
        path.chunks(CHUNK).all(|chunk| {
            let (lo, hi) = bounds(chunk.iter().map(|p| &p.coords));
            self.near_box(&lo, &hi, clearance, |c| self.counts(c, t, own), &mut near);
            chunk
                .iter()
                .all(|p| self.capsules(&near).all(|c| c.distance(p) >= clearance))
        })
    }

    /// Whether the straight segment `[from, to]` flown at time `t` keeps `clearance` (m, at
    /// most the indexed reach) from every bar and laid rope, the vehicle's `own` work
    /// excepted: exact distances between segments, on pieces of the segment no longer than a
    /// grid cell. Cost: O(length / cell × nearby obstacles).
    pub fn segment_clear(
        &self,
        [from, to]: [&Point3<f64>; 2],
        t: f64,
        own: &OwnWork,
        clearance: f64,
    ) -> bool {
        let pieces = ((to - from).norm() / self.bars.grid.cell)
            .ceil()
            .clamp(1.0, 1e6) as usize;
        let mut near = Near::default();
        (0..pieces).all(|i| {
            let p = from + (to - from) * (i as f64 / pieces as f64);
            let q = from + (to - from) * ((i + 1) as f64 / pieces as f64);
            let (lo, hi) = (p.coords.inf(&q.coords), p.coords.sup(&q.coords));
            self.near_box(&lo, &hi, clearance, |c| self.counts(c, t, own), &mut near);
            self.capsules(&near)
                .all(|c| c.segment_distance(&p, &q) >= clearance)
        })
    }

    /// Fills `near` with the bars and the rope pieces taken by `rope` whose boxes come within
    /// `gap` (m, at most the indexed reach) of the box `[lo, hi]`: every one that may be that
    /// near some point of the box. Noted in the footprint when recording. Cost: O(cells the
    /// box covers + capsules there).
    fn near_box(
        &self,
        lo: &Vector3<f64>,
        hi: &Vector3<f64>,
        gap: f64,
        rope: impl Fn(&Capsule) -> bool,
        near: &mut Near,
    ) {
        self.note(lo, hi);
        let bars = &self.bars.grid;
        bars.in_box(lo, hi, &mut near.bars);
        near.bars
            .retain(|&i| bars.item(i).is_some_and(|c| c.near_box(lo, hi, gap)));
        self.ropes.grid.in_box(lo, hi, &mut near.ropes);
        near.ropes.retain(|&i| {
            self.ropes
                .grid
                .item(i)
                .is_some_and(|c| c.near_box(lo, hi, gap) && rope(c))
        });
    }

    /// The bars, then the rope pieces, of `near`.
    fn capsules<'a>(&'a self, near: &'a Near) -> impl Iterator<Item = &'a Capsule> + 'a {
        let bars = near.bars.iter().filter_map(|&i| self.bars.grid.item(i));
        bars.chain(near.ropes.iter().filter_map(|&i| self.ropes.grid.item(i)))
    }

    /// Whether rope piece `c` is an obstacle at time `t`: laid by then, and not the vehicle's
    /// `own` work.
    fn counts(&self, c: &Capsule, t: f64, own: &OwnWork) -> bool {
        self.laid_at(c.owner).is_some_and(|d| d <= t) && !own.covers(c)
    }
}

/// A bit set with the owner of every piece listed in the cells of `footprint` in `kept` (and
/// of every large one) set: each once, although a piece is listed in every cell within reach
/// of it.
fn mark(kept: &KeptGrid, footprint: &Footprint) -> Vec<u64> {
    let grid = &kept.grid;
    let mut marked = vec![0_u64; kept.owners().div_ceil(64)];
    let cells = footprint.cells.iter().filter_map(|c| grid.cells.get(c));
    let owners = cells.flatten().chain(&grid.large);
    for k in owners.filter_map(|&i| Some(grid.item(i)?.owner)) {
        if let Some(word) = marked.get_mut(k / 64) {
            *word |= 1 << (k % 64);
        }
    }
    marked
}

/// The bits set in `words`, in increasing order.
fn set_bits(words: &[u64]) -> impl Iterator<Item = usize> + '_ {
    words.iter().enumerate().flat_map(|(w, &word)| {
        (0..64)
            .filter(move |b| word >> b & 1 == 1)
            .map(move |b| w * 64 + b)
    })
}

/// The bars and rope pieces near a box (see [`Obstacles::near_box`]), by index in their
/// grids.
#[derive(Default)]
struct Near {
    bars: Vec<u32>,
    ropes: Vec<u32>,
}

/// A knot's zone: its origin and the radius within which its rope ends are the vehicle's own
/// work (m).
type Zone = (Point3<f64>, f64);

/// The zone of a knot that has a plane: its origin and [`KNOT_ZONE`] times the distance of its
/// point S from it (m), within which the rope ends at the knot are the vehicle's own work.
pub(crate) fn knot_zone(plan: &KnotPlan) -> Option<Zone> {
    let origin = plan.plane?.origin;
    let c = plan
        .points
        .map_or(plan.clearance_m, |p| (Point3::from(p.S) - origin).norm());
    Some((origin, KNOT_ZONE * c))
}

/// Runs every sampled clearance check and returns the violations (one per vehicle and obstacle,
/// at the closest approach). Cost: O(samples × nearby obstacles) with a hash grid.
pub fn check(
    design: &Design,
    knots: &[KnotPlan],
    links: &[LinkPlan],
    vehicles: &[VehiclePlan],
) -> Vec<Violation> {
    let reach = knots
        .iter()
        .map(|k| k.clearance_m)
        .fold(DEFAULT_CLEARANCE_M, f64::max);
    let mut obstacles = Obstacles::new(design, reach);
    obstacles.index_ropes(links.iter().map(LinkPlan::rope));
    for (i, l) in links.iter().enumerate() {
        if let Some(t) = l.t_done {
            obstacles.laid(i, t);
        }
    }
    let tracks: Vec<Track> = vehicles
        .iter()
        .map(|v| Track::sample(&v.trajectory))
        .collect();
    check_tracks(design, knots, links, vehicles, &tracks, &obstacles)
}

/// [`check`] with the vehicles' tracks already sampled (by [`Track::sample`], in order) and
/// the obstacles indexed: every bar, and every laid link's catenary from its `t_done`, indexed
/// for a reach of at least the largest knot clearance d.
pub(crate) fn check_tracks(
    design: &Design,
    knots: &[KnotPlan],
    links: &[LinkPlan],
    vehicles: &[VehiclePlan],
    tracks: &[Track],
    obstacles: &Obstacles,
) -> Vec<Violation> {
    let check = TrackCheck::new(knots, links, obstacles);
    let found: Vec<Approaches> = tracks
        .iter()
        .zip(vehicles)
        .map(|(track, vehicle)| check.vehicle(track, vehicle, &mut Vec::new()))
        .collect();
    violations(design, links, vehicles, tracks, &found)
}

/// One vehicle's closest approach to each obstacle it comes too near, by check and obstacle
/// (the bar's or the link's index): the distance, the clearance required and when (m, m, s).
#[derive(Debug, Clone, Default)]
pub(crate) struct Approaches(FxHashMap<(Code, usize), [f64; 3]>);

impl Approaches {
    fn record(&mut self, code: Code, owner: usize, distance: f64, required: f64, t: f64) {
        let e = self
            .0
            .entry((code, owner))
            .or_insert([distance, required, t]);
        if distance < e[0] {
            *e = [distance, required, t];
        }
    }
}

/// The clearance checks of one plan's tracks, vehicle by vehicle: what they share (the knot
/// zones, the largest clearance, the obstacles).
pub(crate) struct TrackCheck<'a> {
    knots: &'a [KnotPlan],
    links: &'a [LinkPlan],
    /// The knot zones at both ends of each link, where its rope is the vehicle's own work.
    zones: Vec<[Option<Zone>; 2]>,
    gap: f64,
    obstacles: &'a Obstacles,
}

impl<'a> TrackCheck<'a> {
    /// The checks of tracks among `obstacles`, for the plan's `knots` and `links`.
    pub(crate) fn new(
        knots: &'a [KnotPlan],
        links: &'a [LinkPlan],
        obstacles: &'a Obstacles,
    ) -> TrackCheck<'a> {
        let gap = knots
            .iter()
            .map(|k| k.clearance_m)
            .fold(DEFAULT_CLEARANCE_M, f64::max);
        let knot_ids: FxHashMap<&str, usize> = knots
            .iter()
            .enumerate()
            .map(|(i, k)| (k.id.as_str(), i))
            .collect();
        let zone = |id: &str| knot_zone(knots.get(*knot_ids.get(id)?)?);
        let zones = links.iter().map(|l| [zone(&l.from), zone(&l.to)]).collect();
        TrackCheck {
            knots,
            links,
            zones,
            gap,
            obstacles,
        }
    }

    /// The closest approaches of `vehicle` flying `track` to the ground, the bars and the laid
    /// rope (its own near the knots it works at excepted), and in `ropes` the links whose rope
    /// it measured. Each chunk of the track is tested as a whole first: only the bars and rope
    /// pieces whose boxes come within the largest required clearance of the chunk's box are
    /// measured sample by sample. Cost: O(samples × nearby obstacles).
    pub(crate) fn vehicle(
        &self,
        track: &Track,
        vehicle: &VehiclePlan,
        ropes: &mut Vec<usize>,
    ) -> Approaches {
        let (obstacles, links) = (self.obstacles, self.links);
        let mut found = Approaches::default();
        let (mut near, mut samples) = (Near::default(), Vec::new());
        for (k, chunk) in track.chunks.iter().enumerate() {
            let (lo, hi) = (&chunk.lo, &chunk.hi);
            let t_last = ((k + 1) * CHUNK) as f64 * SAMPLE_DT;
            let laid = |c: &Capsule, t: f64| {
                links
                    .get(c.owner)
                    .and_then(|l| l.t_done)
                    .is_some_and(|done| done <= t)
            };
            obstacles.near_box(lo, hi, self.gap, |c| laid(c, t_last), &mut near);
            if near.bars.is_empty() && near.ropes.is_empty() && lo.z >= -1e-6 {
                continue;
            }
            track.chunk(&vehicle.trajectory, k, &mut samples);
            for &(t, p, knot) in &samples {
                let d = knot
                    .and_then(|k| self.knots.get(k))
                    .map_or(DEFAULT_CLEARANCE_M, |k| k.clearance_m);
                let required = d - CLEARANCE_TOLERANCE_M;
                if p.z < -1e-6 {
                    found.record(Code::GroundClearance, 0, p.z, 0.0, t);
                }
                for c in near
                    .bars
                    .iter()
                    .filter_map(|&i| obstacles.bars.grid.item(i))
                {
                    let dist = c.distance(&p);
                    if dist < required {
                        found.record(Code::BarClearance, c.owner, dist, required, t);
                    }
                }
                for c in near
                    .ropes
                    .iter()
                    .filter_map(|&i| obstacles.ropes.grid.item(i))
                {
                    if !laid(c, t) {
                        continue;
                    }
                    let dist = c.distance(&p);
                    if dist >= required {
                        continue;
                    }
                    ropes.push(c.owner);
                    let own_work = self.zones.get(c.owner).is_some_and(|ends| {
                        ends.iter()
                            .flatten()
                            .any(|(o, r)| (p - o).norm() < *r && c.distance(o) < *r)
                    });
                    if !own_work {
                        found.record(Code::RopeClearance, c.owner, dist, required, t);
                    }
                }
            }
        }
        ropes.sort_unstable();
        ropes.dedup();
        found
    }

    /// What a vehicle's approaches depend on besides its track and the obstacles its checks
    /// looked at (their [`Seen`]): the clearances of the knots it ties and the zones of the
    /// links whose rope it measured (`ropes`, from [`Self::vehicle`]), as bits.
    pub(crate) fn depends(&self, vehicle: &str, ropes: &[usize]) -> Vec<u64> {
        let mut out: Vec<u64> = self
            .knots
            .iter()
            .filter(|k| k.vehicle.as_deref() == Some(vehicle))
            .map(|k| k.clearance_m.to_bits())
            .collect();
        for &l in ropes {
            out.push(l as u64);
            for (o, r) in self.zones.get(l).into_iter().flatten().flatten() {
                out.extend([o.x, o.y, o.z, *r].map(f64::to_bits));
            }
        }
        out
    }
}

/// The violations of the vehicles' approaches (`found`, in vehicle order) and of every pair of
/// vehicles too close, in a total order (by vehicle, time and message).
pub(crate) fn violations(
    design: &Design,
    links: &[LinkPlan],
    vehicles: &[VehiclePlan],
    tracks: &[Track],
    found: &[Approaches],
) -> Vec<Violation> {
    let mut out: Vec<Violation> = vehicles
        .iter()
        .zip(found)
        .flat_map(|(vehicle, found)| {
            let vid = vehicle.id.as_str();
            found.0.iter().map(move |(&(code, owner), &[dist, required, t])| {
                let v = match code {
                    Code::GroundClearance => Violation::new(code, format!("vehicle {vid} goes {:.3} m below the ground at t = {t:.2} s", -dist)),
                    Code::BarClearance => {
                        let bar = design.bars.get(owner).map_or("", |b| b.id.as_str());
                        Violation::new(code, format!("vehicle {vid} passes {dist:.3} m from bar {bar} at t = {t:.2} s; at least {required:.3} m is needed"))
                    }
                    _ => {
                        let link = links.get(owner).map_or("", |l| l.id.as_str());
                        Violation::new(code, format!("vehicle {vid} passes {dist:.3} m from the laid rope of link {link} at t = {t:.2} s; at least {required:.3} m is needed"))
                            .with_link(link)
                    }
                };
                v.with_vehicle(vid).at(t)
            })
        })
        .collect();
    out.extend(separation(tracks, vehicles, design));
    // A total order (messages name the obstacle): the closest approaches are found in a hash
    // map, whose order must not show.
    out.sort_by(|a, b| {
        a.vehicle
            .cmp(&b.vehicle)
            .then(a.t.partial_cmp(&b.t).unwrap_or(std::cmp::Ordering::Equal))
            .then_with(|| a.message.cmp(&b.message))
    });
    out
}

/// Pairs of vehicles closer than the larger of their separations, at the closest approach.
fn separation(tracks: &[Track], vehicles: &[VehiclePlan], design: &Design) -> Vec<Violation> {
    let sep: FxHashMap<&str, f64> = design
        .vehicles
        .iter()
        .map(|v| (v.id.as_str(), v.separation_m))
        .collect();
    let mut out = Vec::new();
    let mut bufs = [Vec::new(), Vec::new()];
    for (i, (a, ta)) in vehicles.iter().zip(tracks).enumerate() {
        for (b, tb) in vehicles.iter().zip(tracks).skip(i + 1) {
            let need = sep
                .get(a.id.as_str())
                .copied()
                .unwrap_or(0.0)
                .max(sep.get(b.id.as_str()).copied().unwrap_or(0.0));
            let (longer, shorter) = if ta.len >= tb.len {
                ((ta, &a.trajectory), (tb, &b.trajectory))
            } else {
                ((tb, &b.trajectory), (ta, &a.trajectory))
            };
            let mut closest: Option<(f64, f64)> = None;
            for c in 0..longer.0.chunks.len() {
                if !Track::chunks_near(longer.0.chunk_box(c), shorter.0.chunk_box(c), need) {
                    continue;
                }
                for (s, dist) in longer.0.distances(longer.1, shorter, c, &mut bufs) {
                    if dist < need && closest.is_none_or(|(d, _)| dist < d) {
                        closest = Some((dist, s as f64 * SAMPLE_DT));
                    }
                }
            }
            if let Some((dist, t)) = closest {
                out.push(
                    Violation::new(
                        Code::VehicleSeparation,
                        format!("vehicles {} and {} come within {dist:.3} m of each other at t = {t:.2} s; they need {need:.3} m", a.id, b.id),
                    )
                    .with_vehicle(&a.id)
                    .at(t),
                );
            }
        }
    }
    out
}
