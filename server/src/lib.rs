//! Flyknot's editor server, as a library so that the `flyknot` binary and the end-to-end tests
//! run the same code.

pub mod atomic;
pub mod record;
pub mod serve;
