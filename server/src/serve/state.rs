//! What every request handler shares: the designs folder, the plan cache, the live sessions,
//! the token and the limits.

use std::sync::Arc;

use tokio::sync::watch;

use super::Limits;
use super::compute::Compute;
use super::room::Hub;
use super::store::Store;

/// What every handler shares.
#[derive(Debug, Clone)]
pub struct AppState {
    /// The designs folder.
    pub store: Arc<Store>,
    /// The plan cache.
    pub compute: Arc<Compute>,
    /// The live sessions.
    pub hub: Arc<Hub>,
    /// The token `/api` requests must carry, if any.
    pub token: Option<Arc<str>>,
    /// Size and rate limits.
    pub limits: Limits,
    /// Becomes true when the server shuts down.
    pub shutdown: watch::Receiver<bool>,
}
