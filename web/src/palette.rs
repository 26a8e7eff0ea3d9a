//! The colours of the 3D view: bars, the rope tension scale, verdicts, the grid.

use egui::Color32;

/// Background of the 3D view.
pub const BACKGROUND: [u8; 4] = [24, 27, 33, 255];
/// Bars: light steel grey.
pub const BAR: [u8; 4] = [205, 208, 218, 255];
/// Ground grid lines.
pub const GRID: [u8; 4] = [58, 64, 76, 255];
/// Grid lines on whole 5 m.
pub const GRID_MAJOR: [u8; 4] = [84, 92, 108, 255];
/// A piece of flight path without violations.
pub const PATH_OK: [u8; 4] = [90, 210, 130, 255];
/// A piece of flight path with a violation.
pub const PATH_BAD: [u8; 4] = [255, 64, 64, 255];
/// A knot without violations.
pub const KNOT_OK: [u8; 4] = [245, 245, 245, 255];
/// A knot named by a violation.
pub const KNOT_BAD: [u8; 4] = [255, 64, 64, 255];
/// A rope that cannot span its chord (no catenary).
pub const ROPE_SLACKLESS: [u8; 4] = [255, 64, 64, 255];
/// The selection highlight.
pub const SELECTED: [u8; 4] = [255, 230, 0, 255];
/// The selected knot's plane, its points and its visits.
pub const PLANE_EDGE: [u8; 4] = [80, 160, 255, 255];
/// A vehicle in the timeline.
pub const VEHICLE: [u8; 4] = [255, 255, 255, 255];
/// The rope as the simulation lays it (beside the planned catenaries and paths).
pub const SIMULATED: [u8; 4] = [80, 235, 235, 255];

/// Stops of the tension scale from low to high: blue, magenta, orange.
const TENSION_STOPS: [[f32; 3]; 3] = [
    [60.0, 90.0, 235.0],
    [205.0, 60.0, 205.0],
    [255.0, 170.0, 40.0],
];

/// The colour of `tension` on a scale from `lo` to `hi` (N); the middle when the range is empty.
pub fn tension(t: f32, lo: f32, hi: f32) -> [u8; 4] {
    let x = if hi - lo > 1e-6 {
        ((t - lo) / (hi - lo)).clamp(0.0, 1.0)
    } else {
        0.5
    };
    let x = if x.is_finite() { x } else { 0.5 };
    let seg = (x * 2.0).min(1.999);
    let i = seg as usize;
    let f = seg - i as f32;
    let (a, b) = (TENSION_STOPS[i], TENSION_STOPS[i + 1]);
    let c = |k: usize| (a[k] + (b[k] - a[k]) * f).round() as u8;
    [c(0), c(1), c(2), 255]
}

/// An sRGB byte colour as an egui colour.
pub fn color32(c: [u8; 4]) -> Color32 {
    Color32::from_rgba_unmultiplied(c[0], c[1], c[2], c[3])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scale_runs_from_blue_to_orange() {
        assert_eq!(tension(0.0, 0.0, 10.0), [60, 90, 235, 255]);
        assert_eq!(tension(10.0, 0.0, 10.0), [255, 170, 40, 255]);
        assert_eq!(tension(5.0, 0.0, 10.0), [205, 60, 205, 255]);
        assert_eq!(tension(3.0, 3.0, 3.0), [205, 60, 205, 255]);
        assert_eq!(tension(f32::NAN, 0.0, 1.0), [205, 60, 205, 255]);
    }
}
