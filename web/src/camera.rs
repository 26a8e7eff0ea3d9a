//! The orbit camera: it turns around a target point (drag), pans in the view plane
//! (secondary drag or shift-drag) and zooms towards the target (scroll). World frame z up.

use nalgebra::{Matrix4, Point3, Vector3, Vector4};

/// Vertical field of view (radians).
const FOV_Y: f32 = 0.8;
/// Closest and farthest distances kept from the target (m).
const DISTANCE_RANGE: (f32, f32) = (0.2, 2000.0);
/// Pitch limits (radians) so the camera never flips over the pole.
const PITCH_LIMIT: f32 = 1.55;

/// An orbit camera looking at `target` from `distance` along the direction given by `yaw`
/// (about +z from +x) and `pitch` (above the ground plane).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// The point looked at (m).
    pub target: Vector3<f32>,
    /// Distance from the target (m).
    pub distance: f32,
    /// Azimuth of the eye around the target (radians).
    pub yaw: f32,
    /// Elevation of the eye above the target (radians).
    pub pitch: f32,
}

impl Default for Camera {
    fn default() -> Camera {
        Camera {
            target: Vector3::zeros(),
            distance: 10.0,
            yaw: -1.2,
            pitch: 0.45,
        }
    }
}

/// A camera ray: origin and unit direction, world frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    /// Where the ray starts (the eye), m.
    pub origin: Vector3<f32>,
    /// Unit direction.
    pub dir: Vector3<f32>,
}

impl Camera {
    /// Frames a sphere of `radius` around `center` (m).
    pub fn frame(&mut self, center: Vector3<f32>, radius: f32) {
        self.target = center;
        let r = radius.max(0.5);
        self.distance = (r / (FOV_Y * 0.5).sin() * 1.1).clamp(DISTANCE_RANGE.0, DISTANCE_RANGE.1);
    }

    /// The eye position (m).
    pub fn eye(&self) -> Vector3<f32> {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + Vector3::new(cy * cp, sy * cp, sp) * self.distance
    }

    /// Turns the camera by the given angles (radians).
    pub fn orbit(&mut self, d_yaw: f32, d_pitch: f32) {
        self.yaw += d_yaw;
        self.pitch = (self.pitch + d_pitch).clamp(-PITCH_LIMIT, PITCH_LIMIT);
    }

    /// Moves the target in the view plane by a fraction of the view height (`dx`, `dy`).
    pub fn pan(&mut self, dx: f32, dy: f32) {
        let forward = (self.target - self.eye()).normalize();
        let right = forward.cross(&Vector3::z()).normalize();
        let up = right.cross(&forward);
        let scale = self.distance * (FOV_Y * 0.5).tan() * 2.0;
        self.target += (-right * dx + up * dy) * scale;
    }

    /// Zooms by `factor` (< 1 comes closer).
    pub fn zoom(&mut self, factor: f32) {
        if factor.is_finite() && factor > 0.0 {
            self.distance = (self.distance * factor).clamp(DISTANCE_RANGE.0, DISTANCE_RANGE.1);
        }
    }

    /// Screen pixels per metre at the target's distance, in a viewport `height_px` tall.
    pub fn pixels_per_metre(&self, height_px: f32) -> f32 {
        height_px / (2.0 * self.distance * (FOV_Y * 0.5).tan())
    }

    /// The view-projection matrix for a viewport of aspect `width / height`, with clip depth
    /// in 0..1 (wgpu's convention).
    pub fn view_proj(&self, aspect: f32) -> Matrix4<f32> {
        let eye = Point3::from(self.eye());
        let view = Matrix4::look_at_rh(&eye, &Point3::from(self.target), &Vector3::z());
        let near = (self.distance * 0.01).max(0.01);
        let far = self.distance * 20.0 + 100.0;
        perspective_zo(FOV_Y, aspect.max(1e-3), near, far) * view
    }

    /// The ray through a point of the viewport given in normalized device coordinates
    /// (`x`, `y` in -1..1, y up).
    pub fn ray(&self, aspect: f32, ndc: [f32; 2]) -> Ray {
        let origin = self.eye();
        let forward = (self.target - origin).normalize();
        let right = forward.cross(&Vector3::z()).normalize();
        let up = right.cross(&forward);
        let h = (FOV_Y * 0.5).tan();
        let dir = (forward + right * (ndc[0] * h * aspect) + up * (ndc[1] * h)).normalize();
        Ray { origin, dir }
    }
}

/// Projects a world point with `view_proj` to normalized device coordinates `[x, y, depth]`,
/// or `None` behind the eye.
pub fn project(view_proj: &Matrix4<f32>, p: [f32; 3]) -> Option<[f32; 3]> {
    let clip = view_proj * Vector4::new(p[0], p[1], p[2], 1.0);
    (clip.w > 1e-6).then(|| [clip.x / clip.w, clip.y / clip.w, clip.z / clip.w])
}

/// A right-handed perspective projection with depth 0 at `near` and 1 at `far`.
fn perspective_zo(fov_y: f32, aspect: f32, near: f32, far: f32) -> Matrix4<f32> {
    let f = 1.0 / (fov_y * 0.5).tan();
    let mut m = Matrix4::zeros();
    m[(0, 0)] = f / aspect;
    m[(1, 1)] = f;
    m[(2, 2)] = far / (near - far);
    m[(2, 3)] = near * far / (near - far);
    m[(3, 2)] = -1.0;
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_target_projects_to_the_centre() {
        let cam = Camera::default();
        let p = project(&cam.view_proj(1.5), cam.target.into()).unwrap();
        assert!(p[0].abs() < 1e-4 && p[1].abs() < 1e-4, "{p:?}");
        assert!(p[2] > 0.0 && p[2] < 1.0);
    }

    #[test]
    fn the_centre_ray_points_at_the_target() {
        let cam = Camera::default();
        let ray = cam.ray(1.5, [0.0, 0.0]);
        let to_target = (cam.target - ray.origin).normalize();
        assert!((ray.dir - to_target).norm() < 1e-5);
    }

    #[test]
    fn zoom_and_orbit_stay_in_range() {
        let mut cam = Camera::default();
        cam.zoom(1e-9);
        assert!(cam.distance >= DISTANCE_RANGE.0);
        cam.zoom(f32::NAN);
        assert!(cam.distance.is_finite());
        cam.orbit(0.0, 10.0);
        assert!(cam.pitch <= PITCH_LIMIT);
    }
}
