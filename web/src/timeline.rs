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
    let n = path.times.len().min(path.points.len() / 3);
    if n == 0 {
        return None;
    }
    let i = path.times[..n]
        .partition_point(|&x| x <= t)
        .saturating_sub(1);
    let j = (i + 1).min(n - 1);
    let (a, b) = (point(path, i)?, point(path, j)?);
    let (ta, tb) = (path.times[i], path.times[j]);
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

/// Speed (m/s) and rope force (N) at every sample time, for the plot: `(t, speed, force)`.
pub fn series(path: &ScenePath) -> Vec<(f32, f32, f32)> {
    let n = path.times.len().min(path.points.len() / 3);
    (0..n)
        .filter_map(|i| {
            let t = *path.times.get(i)?;
            Some((t, sample(path, t)?.speed, sample(path, t)?.rope_force))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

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
