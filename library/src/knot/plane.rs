//! The knot plane of §III-A and its points N, SW, SE and S.
//!
//! A knot is drawn on a plane through the knot position `origin` (on the bar axis), spanned
//! by `e_bar` (unit along the bar, the drawing's "right") and `e_ad` (the approach direction
//! made orthogonal to `e_bar`, the drawing's "up"). `e_n = e_bar × e_ad` points towards the
//! viewer of the diagram: "over" means the `+e_n` side.

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// An orthonormal knot frame: origin on the bar axis and three unit axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct KnotPlane {
    /// Knot position on the bar axis (m).
    #[schemars(with = "[f64; 3]")]
    pub origin: Point3<f64>,
    /// Unit vector along the bar: the diagram's "right".
    #[schemars(with = "[f64; 3]")]
    pub e_bar: Vector3<f64>,
    /// Unit approach direction, orthogonal to `e_bar`: the diagram's "up".
    #[schemars(with = "[f64; 3]")]
    pub e_ad: Vector3<f64>,
    /// Unit normal `e_bar × e_ad`, towards the viewer: the "over" side.
    #[schemars(with = "[f64; 3]")]
    pub e_n: Vector3<f64>,
}

impl KnotPlane {
    /// Diagram coordinates `(u, v, h)` of a world point: `u` along `e_bar`, `v` along `e_ad`,
    /// `h` along `e_n` (height over the diagram), all in metres from `origin`.
    ///
    /// Cost: three dot products.
    pub fn to_local(&self, p: &Point3<f64>) -> Vector3<f64> {
        let r = p - self.origin;
        Vector3::new(r.dot(&self.e_bar), r.dot(&self.e_ad), r.dot(&self.e_n))
    }

    /// World point of diagram coordinates `(u, v, h)` in metres (inverse of [`Self::to_local`]).
    pub fn to_world(&self, local: &Vector3<f64>) -> Point3<f64> {
        self.origin + self.e_bar * local.x + self.e_ad * local.y + self.e_n * local.z
    }
}
