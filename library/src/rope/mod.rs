//! The rope's physics.
//!
//! - [`catenary`]: shape, sag and end tensions of a hanging link (§IV-B, eq. 5-6);
//! - [`friction`]: capstan friction around the bar (eq. 7) and the winding angle;
//! - [`model`]: the knot model (eq. 8), how the rope state of a knot evolves while it is tied;
//! - [`learning`]: the iterative learning that corrects a knot's parameters (eq. 3-4).

pub mod catenary;
pub mod friction;
pub mod learning;
pub mod model;
pub mod sim;
