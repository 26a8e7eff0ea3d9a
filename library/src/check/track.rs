//! A vehicle's positions sampled every [`SAMPLE_DT`], kept as boxes of chunks of samples for
//! the clearance and separation checks.

use nalgebra::{Point3, Vector3};

use crate::motion::trajectory::Trajectory;

/// Sampling period of the checks (s).
pub const SAMPLE_DT: f64 = 0.05;

/// Samples per chunk of a track's bounding boxes.
pub(crate) const CHUNK: usize = 20;

/// A sample of a track: time (s), position (m) and the knot of its piece.
pub(crate) type Sample = (f64, Point3<f64>, Option<usize>);

/// A vehicle's positions sampled every [`SAMPLE_DT`] (the last held after landing), kept as
/// the bounding boxes of chunks of [`CHUNK`] consecutive samples: the samples themselves are
/// evaluated again only for the chunks a check cannot clear by their boxes.
#[derive(Debug, Clone)]
pub(crate) struct Track {
    /// Samples in all.
    pub(crate) len: usize,
    pub(crate) chunks: Vec<Chunk>,
}

/// A chunk of a track: the trajectory piece of its first sample and the box of its samples.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Chunk {
    pub(crate) segment: usize,
    pub(crate) lo: Vector3<f64>,
    pub(crate) hi: Vector3<f64>,
}

impl Track {
    /// Samples trajectory `traj`. Cost: O(samples + pieces); stores O(samples / CHUNK).
    pub(crate) fn sample(traj: &Trajectory) -> Track {
        let len = if traj.segments.is_empty() {
            0
        } else {
            samples_of(traj)
        };
        let mut chunks = Vec::with_capacity(len.div_ceil(CHUNK));
        let mut buf = Vec::with_capacity(CHUNK);
        let mut segment = 0;
        for c in 0..len.div_ceil(CHUNK) {
            let next = fill(
                traj,
                segment,
                c * CHUNK..((c + 1) * CHUNK).min(len),
                &mut buf,
            );
            let (lo, hi) = bounds(buf.iter().map(|s| &s.1.coords));
            chunks.push(Chunk { segment, lo, hi });
            segment = next;
        }
        Track { len, chunks }
    }

    /// The samples of chunk `c` of this track of trajectory `traj`, written to `out` (empty
    /// past the end).
    pub(crate) fn chunk(&self, traj: &Trajectory, c: usize, out: &mut Vec<Sample>) {
        out.clear();
        if let Some(chunk) = self.chunks.get(c) {
            fill(
                traj,
                chunk.segment,
                c * CHUNK..((c + 1) * CHUNK).min(self.len),
                out,
            );
        }
    }

    /// The box of chunk `c`, the last one's after the end (it holds the last position).
    pub(crate) fn chunk_box(&self, c: usize) -> Option<(Vector3<f64>, Vector3<f64>)> {
        self.chunks
            .get(c)
            .or(self.chunks.last())
            .map(|k| (k.lo, k.hi))
    }

    /// The distances to `other` at the sample indices of chunk `c` where this track has a
    /// sample (the other one holding its last position after its end), as `(index, m)`.
    /// `mine` and `theirs` are the two trajectories; `bufs` is scratch space.
    pub(crate) fn distances<'b>(
        &self,
        mine: &Trajectory,
        other: (&Track, &Trajectory),
        c: usize,
        bufs: &'b mut [Vec<Sample>; 2],
    ) -> impl Iterator<Item = (usize, f64)> + 'b {
        let [a, b] = bufs;
        self.chunk(mine, c, a);
        other
            .0
            .chunk(other.1, c.min(other.0.chunks.len().saturating_sub(1)), b);
        let past_end = c >= other.0.chunks.len();
        let (a, b) = (&*a, &*b);
        a.iter().enumerate().filter_map(move |(j, pa)| {
            let pb = if past_end {
                b.last()
            } else {
                b.get(j).or(b.last())
            }?;
            Some((c * CHUNK + j, (pa.1 - pb.1).norm()))
        })
    }

    /// The first sample index at or after `from` where this track (of trajectory `mine`) is
    /// closer than `need` (m) to `other` at the same time, with the distance; chunks whose
    /// boxes are farther apart are skipped. Cost: O(samples) in the worst case, O(chunks)
    /// when the tracks stay apart.
    pub(crate) fn first_close(
        &self,
        mine: &Trajectory,
        other: (&Track, &Trajectory),
        need: f64,
        from: usize,
    ) -> Option<(usize, f64)> {
        let mut bufs = [Vec::new(), Vec::new()];
        (from / CHUNK..self.chunks.len())
            .filter(|&c| Track::chunks_near(self.chunk_box(c), other.0.chunk_box(c), need))
            .find_map(|c| {
                self.distances(mine, other, c, &mut bufs)
                    .find(|&(s, d)| s >= from && d < need)
            })
    }

    pub(crate) fn chunks_near(
        a: Option<(Vector3<f64>, Vector3<f64>)>,
        b: Option<(Vector3<f64>, Vector3<f64>)>,
        gap: f64,
    ) -> bool {
        let (Some((alo, ahi)), Some((blo, bhi))) = (a, b) else {
            return false;
        };
        (0..3).all(|i| alo[i] - gap <= bhi[i] && blo[i] - gap <= ahi[i])
    }
}

/// Samples of a trajectory every [`SAMPLE_DT`], the last at its end.
fn samples_of(traj: &Trajectory) -> usize {
    (traj.duration() / SAMPLE_DT).ceil() as usize + 1
}

/// Writes to `out` (cleared) samples `indices` of `traj`, walking its pieces from `segment`
/// on; returns the piece of the last sample.
fn fill(
    traj: &Trajectory,
    mut segment: usize,
    indices: std::ops::Range<usize>,
    out: &mut Vec<Sample>,
) -> usize {
    out.clear();
    for i in indices {
        let t = (i as f64 * SAMPLE_DT).min(traj.duration());
        while traj
            .segments
            .get(segment)
            .is_some_and(|s| s.t_end < t && segment + 1 < traj.segments.len())
        {
            segment += 1;
        }
        let Some(seg) = traj.segments.get(segment) else {
            break;
        };
        out.push((
            t,
            Point3::from(seg.position_local(t - seg.t_start)),
            seg.knot,
        ));
    }
    segment
}

/// The bounding box `(lo, hi)` of some points (empty: lo = +∞, hi = −∞).
pub(crate) fn bounds<'a>(
    points: impl Iterator<Item = &'a Vector3<f64>>,
) -> (Vector3<f64>, Vector3<f64>) {
    points.fold(
        (
            Vector3::repeat(f64::INFINITY),
            Vector3::repeat(f64::NEG_INFINITY),
        ),
        |(lo, hi), p| (lo.inf(p), hi.sup(p)),
    )
}
