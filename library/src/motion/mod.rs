//! What a vehicle flies, piece by piece.
//!
//! - [`primitive`]: state-to-state minimum-jerk primitives and their feasibility tests;
//! - [`cross`]: the constant-speed semicircles of the cross moves (§III-B, eq. 1-2);
//! - [`trajectory`]: a vehicle's timed sequence of pieces;
//! - [`heading`]: the slew-limited heading;
//! - [`hold`]: the hovers a vehicle makes to give way to another;
//! - [`flight`]: building a trajectory whose every piece is proven within the vehicle's limits.

pub mod cross;
pub mod flight;
pub mod heading;
pub mod hold;
pub mod primitive;
pub mod trajectory;
