//! What leaves the library.
//!
//! - [`scene`]: what the browser editor draws, its patches and the live wire protocol;
//! - [`simulated`]: what the editor draws of a rope simulation;
//! - [`export`]: per-vehicle flight plans (setpoint CSV, Crazyflie polynomials, segments JSON).

pub mod export;
pub mod patch;
pub mod scene;
pub mod simulated;
pub mod wire;
