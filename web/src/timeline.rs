//! Playback of the build: the time shown, play/pause and speed, and reading a vehicle's
//! sampled path at a time (position, heading, speed, rope force). Nothing is simulated: the
//! server's samples are interpolated.

use flyknot::output::scene::ScenePath;

/// Playback speeds offered (× real time).
pub const SPEEDS: [f32; 6] = [0.25, 0.5, 1.0, 2.0, 4.0, 8.0];

/// The timeline's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timeline {
    /// The time shown (s); `None` shows the finished structure.
    pub t: Option<f32>,
    /// True while playing.
    pub playing: bool,
    /// Playback speed (× real time).
    pub speed: f32,
}

impl Default for Timeline {
    fn default() -> Timeline {
        Timeline {
            t: None,
            playing: false,
            speed: 1.0,
        }
    }
}

impl Timeline {
    /// Advances by `dt` seconds of wall time when playing; stops at `duration`.
    pub fn advance(&mut self, dt: f32, duration: f32) {
        if !self.playing {
            return;
        }
        let t = self.t.unwrap_or(0.0) + dt * self.speed;
        if t >= duration {
            self.t = Some(duration);
            self.playing = false;
        } else {
            self.t = Some(t.max(0.0));
        }
    }

    /// Starts playing, from the start when at the end.
    pub fn play(&mut self, duration: f32) {
        if self.t.is_none_or(|t| t >= duration) {
            self.t = Some(0.0);
        }
        self.playing = true;
    }
}

/// A vehicle's state read off its samples at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Position (m).
    pub pos: [f32; 3],
    /// Unit direction of travel (the drawn heading), or zero when hovering.
    pub heading: [f32; 3],
    /// Speed (m/s).
    pub speed: f32,
    /// Rope force on the vehicle (N).
    pub rope_force: f32,
    /// Index of the last sample at or before the time.
    pub index: usize,
}

fn point(path: &ScenePath, i: usize) -> Option<[f32; 3]> {
    let p = path.points.get(3 * i..3 * i + 3)?;
    Some([p[0], p[1], p[2]])
}

/// The path's state at time `t` (clamped to the path), or `None` for an empty path.
pub fn sample(path: &ScenePath, t: f32) -> Option<Sample> {
    let i = path.index_at(t)?;
    state(path, path.samples(), i, t)
}

/// The state at time `t` (s) of the step from sample `i` of the path's first `n` samples to
/// the next: what [`sample`] reads once it has found `i`.
fn state(path: &ScenePath, n: usize, i: usize, t: f32) -> Option<Sample> {
    let j = (i + 1).min(n.checked_sub(1)?);
    let (a, b) = (point(path, i)?, point(path, j)?);
    let (ta, tb) = (path.time(i)?, path.time(j)?);
    let dt = tb - ta;
    let f = if dt > 1e-6 {
        ((t - ta) / dt).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let lerp = |x: f32, y: f32| x + (y - x) * f;
    let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let len = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    let heading = if len > 1e-6 {
        d.map(|x| x / len)
    } else {
        [0.0; 3]
    };
    let force = |k: usize| path.rope_force_n.get(k).copied().unwrap_or(0.0);
    Some(Sample {
        pos: [lerp(a[0], b[0]), lerp(a[1], b[1]), lerp(a[2], b[2])],
        heading,
        speed: if dt > 1e-6 { len / dt } else { 0.0 },
        rope_force: lerp(force(i), force(j)),
        index: i,
    })
}

/// Speed (m/s) and rope force (N) at every sample time, for the plot: `(t, speed, force)`,
/// each as [`sample`] gives it at that time. Cost: O(n) (plus repeated times).
pub fn series(path: &ScenePath) -> Vec<(f32, f32, f32)> {
    let n = path.samples();
    (0..n)
        .filter_map(|first| {
            // As `sample` reads time `t`: from the last sample at that time.
            let t = path.time(first)?;
            let i = (first..n)
                .take_while(|&k| path.time(k).is_some_and(|u| u <= t))
                .last()
                .unwrap_or(first);
            let s = state(path, n, i, t)?;
            Some((t, s.speed, s.rope_force))
        })
        .collect()
}

/// `values` (time-ordered `(t, y)`, t in `[0, t_end]` s) thinned for a plot `columns` wide:
/// in each column of time the first, the lowest and the highest value, in time order, so
/// that every peak and trough stays drawn. At most `3 · columns` points. Cost: O(n).
pub fn envelope(values: &[(f32, f32)], t_end: f32, columns: usize) -> Vec<(f32, f32)> {
    let columns = columns.max(1);
    let width = (t_end / columns as f32).max(f32::MIN_POSITIVE);
    let mut out = Vec::with_capacity(3 * columns.min(values.len()));
    let mut i = 0;
    while let Some(&(t, _)) = values.get(i) {
        let column = (t / width).floor();
        let end = values[i..]
            .iter()
            .position(|&(u, _)| (u / width).floor() != column)
            .map_or(values.len(), |k| i + k);
        let bucket = &values[i..end];
        let lowest = bucket
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.1.total_cmp(&b.1.1));
        let highest = bucket
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.1.total_cmp(&b.1.1));
        let mut kept = [Some(0), lowest.map(|x| x.0), highest.map(|x| x.0)];
        kept.sort();
        let mut last = None;
        for k in kept.into_iter().flatten() {
            if last != Some(k) {
                out.push(bucket[k]);
                last = Some(k);
            }
        }
        i = end;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use flyknot::motion::trajectory::SegmentKind;
    use flyknot::output::scene::ScenePiece;

    #[test]
    fn the_series_is_the_path_sampled_at_its_times() {
        let mut p = path();
        // Two pieces: a repeated time where they meet, each piece's times from its start.
        p.times = vec![0.0, 1.0, 0.0, 1.0];
        p.points = vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 3.0, 0.0, 0.0];
        p.rope_force_n = vec![0.1, 0.2, 0.3, 0.4];
        let piece = |t_start: f32, first_sample: u32| ScenePiece {
            kind: SegmentKind::Transit,
            t_start,
            t_end: t_start + 1.0,
            first_sample,
            knot: None,
            ok: true,
        };
        p.pieces = vec![piece(0.0, 0), piece(1.0, 2)];
        let series = series(&p);
        let times: Vec<f32> = series.iter().map(|s| s.0).collect();
        assert_eq!(times, [0.0, 1.0, 1.0, 2.0]);
        for (t, speed, force) in series {
            let s = sample(&p, t).unwrap();
            assert_eq!((speed, force), (s.speed, s.rope_force), "at {t}");
        }
        // Within the second piece: from its start.
        let late = sample(&p, 1.5).unwrap();
        assert_eq!((late.pos, late.index), ([2.0, 0.0, 0.0], 2));
    }

    #[test]
    fn the_envelope_keeps_every_peak_within_its_bound() {
        let values: Vec<(f32, f32)> = (0..100_000)
            .map(|i| {
                let t = i as f32 * 0.01;
                (t, (t * 7.0).sin() + if i == 54_321 { 5.0 } else { 0.0 })
            })
            .collect();
        let thin = envelope(&values, 1000.0, 800);
        assert!(thin.len() <= 3 * 800, "{}", thin.len());
        assert!(thin.windows(2).all(|w| w[0].0 <= w[1].0), "in time order");
        let max = thin.iter().map(|v| v.1).fold(f32::MIN, f32::max);
        let min = thin.iter().map(|v| v.1).fold(f32::MAX, f32::min);
        assert_eq!(max, values[54_321].1, "the spike is kept");
        assert!(min < -0.999, "{min}");
        // Few values: all kept.
        let few = [(0.0, 1.0), (0.5, 2.0), (1.0, 0.0)];
        assert_eq!(envelope(&few, 1.0, 800), few.to_vec());
        assert!(envelope(&[], 1.0, 10).is_empty());
    }

    fn path() -> ScenePath {
        ScenePath {
            id: "q1".into(),
            duration_s: 2.0,
            times: vec![0.0, 1.0, 2.0],
            points: vec![0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 2.0, 0.0],
            pieces: vec![],
            rope_force_n: vec![0.0, 1.0, 3.0],
        }
    }

    #[test]
    fn samples_interpolate_between_points() {
        let s = sample(&path(), 0.5).unwrap();
        assert_eq!(s.pos, [0.5, 0.0, 0.0]);
        assert_eq!(s.heading, [1.0, 0.0, 0.0]);
        assert!((s.speed - 1.0).abs() < 1e-6);
        assert!((s.rope_force - 0.5).abs() < 1e-6);
        let late = sample(&path(), 1.5).unwrap();
        assert_eq!(late.pos, [1.0, 1.0, 0.0]);
        assert!((late.speed - 2.0).abs() < 1e-6);
        assert_eq!(sample(&path(), 99.0).unwrap().pos, [1.0, 2.0, 0.0]);
    }

    #[test]
    fn malformed_paths_do_not_panic() {
        let mut p = path();
        p.points.truncate(4);
        assert!(sample(&p, 1.0).is_some());
        p.points.clear();
        assert!(sample(&p, 1.0).is_none());
        assert!(series(&p).is_empty());
    }

    #[test]
    fn playback_stops_at_the_end() {
        let mut tl = Timeline::default();
        tl.play(2.0);
        tl.speed = 4.0;
        tl.advance(1.0, 2.0);
        assert_eq!(tl.t, Some(2.0));
        assert!(!tl.playing);
        tl.play(2.0);
        assert_eq!(tl.t, Some(0.0));
    }
}
