//! What every request handler shares: the designs folder, the plan and simulation caches, the
//! live sessions,
//! the token, the limits and the names and origins it answers.

use std::sync::Arc;

use tokio::sync::watch;

use super::Limits;
use super::compute::Compute;
use super::guard::Allowed;
use super::room::Hub;
use super::simulate::Simulations;
use super::store::Store;

/// What every handler shares.
#[derive(Debug, Clone)]
pub struct AppState {
    /// The designs folder.
    pub store: Arc<Store>,
    /// The plan cache.
    pub compute: Arc<Compute>,
    /// The rope simulations' cache.
    pub simulations: Arc<Simulations>,
    /// The live sessions.
    pub hub: Arc<Hub>,
    /// The token `/api` requests must carry, if any.
    pub token: Option<Arc<str>>,
    /// Size and rate limits.
    pub limits: Limits,
    /// The host names and origins answered besides the server's own.
    pub allowed: Arc<Allowed>,
    /// Becomes true when the server shuts down.
    pub shutdown: watch::Receiver<bool>,
}
