//! Planning off the async workers, cached by revision.
//!
//! A revision is a hash of a design file's bytes, so the plan of a revision never changes:
//! the cache needs no invalidation, only a bound on its size. Planning runs on tokio's
//! blocking pool (`spawn_blocking`) so a long plan never stalls requests or live viewers.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex, PoisonError};

use flyknot::design::DesignErrors;
use flyknot::{Design, Plan};

/// Plans kept in the cache.
const CACHE_SIZE: usize = 16;

/// A design and its plan.
#[derive(Debug)]
pub struct Planned {
    /// The validated design.
    pub design: Design,
    /// Its plan.
    pub plan: Plan,
}

/// The outcome of planning a revision: the plan, or every problem of the design.
pub type Outcome = Arc<Result<Planned, DesignErrors>>;

/// Planning failed for a reason other than the design (the blocking task was cancelled or
/// panicked).
#[derive(Debug, thiserror::Error)]
#[error("planning was interrupted: {0}")]
pub struct Interrupted(String);

/// The plan cache.
#[derive(Debug, Default)]
pub struct Compute {
    cache: Mutex<VecDeque<(String, Outcome)>>,
}

impl Compute {
    /// The plan of design text `text` whose revision is `revision`, from the cache or
    /// computed on the blocking pool.
    pub async fn plan(&self, revision: &str, text: String) -> Result<Outcome, Interrupted> {
        if let Some(hit) = self.cached(revision) {
            return Ok(hit);
        }
        let outcome: Outcome = Arc::new(
            run_blocking(move || {
                let design = Design::from_json(&text)?;
                let plan = flyknot::plan(&design)?;
                Ok(Planned { design, plan })
            })
            .await?,
        );
        let mut cache = self.cache.lock().unwrap_or_else(PoisonError::into_inner);
        if cache.len() >= CACHE_SIZE {
            cache.pop_front();
        }
        cache.push_back((revision.to_owned(), outcome.clone()));
        Ok(outcome)
    }

    fn cached(&self, revision: &str) -> Option<Outcome> {
        let cache = self.cache.lock().unwrap_or_else(PoisonError::into_inner);
        cache
            .iter()
            .find(|(r, _)| r == revision)
            .map(|(_, o)| o.clone())
    }
}

/// Runs CPU-bound work on the blocking pool.
pub async fn run_blocking<T: Send + 'static>(
    f: impl FnOnce() -> T + Send + 'static,
) -> Result<T, Interrupted> {
    tokio::task::spawn_blocking(f)
        .await
        .map_err(|e| Interrupted(e.to_string()))
}
