//! A knot on its own: its topology and how a vehicle's path realises it.
//!
//! - [`pdata`]: the P-data matrix (§II-A/B), its validation and its cross moves;
//! - [`topology`]: the P-data of a sampled path projected on a knot plane (the proof that a
//!   path ties the knot it claims);
//! - [`plane`]: the knot plane and its points N, SW, SE and S (§III-A);
//! - [`policy`]: the visit policy, from cross moves to the points visited;
//! - [`library`]: the parameterized knot types and their defaults.

pub mod library;
pub mod pdata;
pub mod plane;
pub mod policy;
pub mod topology;
