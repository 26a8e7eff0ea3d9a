//! Flyknot's browser viewer and editor: it draws the scene the server streams (bars, ropes
//! coloured by tension, knots, flight paths coloured by verdict) in 3D with wgpu, and sends
//! the designer's edits back over the live WebSocket. It computes no physics.
//!
//! The UI ([`app`]) and its state ([`editor`]) are platform-independent and tested natively
//! with egui_kittest; the browser glue (the eframe web runner, the WebSocket with reconnects
//! and the HTTP reads) is in `web` and `connection`, compiled for wasm32 only.

pub mod app;
pub mod camera;
#[cfg(target_arch = "wasm32")]
mod connection;
pub mod editor;
pub mod forms;
pub mod geometry;
pub mod inspector;
pub mod latency;
pub mod learn;
pub mod mesh;
pub mod palette;
pub mod pick;
pub mod refusal;
pub mod render;
pub mod review;
pub mod timeline;
pub mod toolbar;
pub mod view;
#[cfg(target_arch = "wasm32")]
mod web;
