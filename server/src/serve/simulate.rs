//! Rope simulations (`GET /api/designs/{id}/simulation`) off the async workers, cached by
//! revision, one per design at a time.
//!
//! A revision's simulation never changes, so the cache needs only a bound on its size.
//! Requests for a revision being simulated share that run (single flight). A request for a
//! newer revision of a design stops the run of its older one (it answers 409 `superseded`):
//! the design changed, and seconds of simulation of what it was are wasted work.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use axum::http::StatusCode;
use flyknot::rope::sim::{SimError, SimParams, simulate_until};

use super::compute::{ByRevision, Outcome, run_blocking};
use super::error::ApiError;
use super::store::DesignId;

/// Simulations kept in the cache.
const CACHE_SIZE: usize = 8;

/// A simulation's report: the JSON of [`flyknot::rope::sim::Simulation`] (no frames).
pub type Report = Arc<Vec<u8>>;

/// The simulation cache, the runs in flight and each design's current run.
#[derive(Debug, Default)]
pub struct Simulations {
    reports: ByRevision<Result<Report, ApiError>, CACHE_SIZE>,
    /// By design: the revision being simulated and the flag that stops it.
    current: Mutex<HashMap<DesignId, (String, Arc<AtomicBool>)>>,
}

impl Simulations {
    /// The simulation report of design `id` at `revision`, planned as `outcome`: from the
    /// cache, shared with a run in flight, or simulated on the blocking pool (stopping the run
    /// of an older revision of the same design).
    ///
    /// Errors: 422 for an invalid design or one too large to simulate, 409 `superseded` if a
    /// newer revision's simulation stopped this one, 500 if the run was interrupted.
    pub async fn report(
        &self,
        id: &DesignId,
        revision: &str,
        outcome: Outcome,
    ) -> Result<Report, ApiError> {
        self.reports
            .get_or_compute(revision, self.run(id, revision, outcome))
            .await
    }

    /// Simulates one revision, registered as its design's current run.
    async fn run(
        &self,
        id: &DesignId,
        revision: &str,
        outcome: Outcome,
    ) -> Result<Report, ApiError> {
        let stop = Arc::new(AtomicBool::new(false));
        if let Some((_, older)) = self
            .current
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .insert(id.clone(), (revision.to_owned(), stop.clone()))
        {
            older.store(true, Ordering::Relaxed);
        }
        let flag = stop.clone();
        let result = run_blocking(move || {
            let planned = match &*outcome {
                Ok(p) => p,
                Err(errors) => return Err(ApiError::invalid(errors)),
            };
            let stopped = || flag.load(Ordering::Relaxed);
            match simulate_until(
                &planned.design,
                &planned.plan,
                &SimParams::default(),
                &stopped,
            ) {
                Ok(sim) => serde_json::to_vec_pretty(&sim)
                    .map(Arc::new)
                    .map_err(|e| ApiError::internal(e.to_string())),
                Err(SimError::Stopped { .. }) => Err(ApiError::new(
                    StatusCode::CONFLICT,
                    "superseded",
                    "the design changed while it was simulated; ask for its simulation again",
                )),
                Err(e) => Err(ApiError::new(
                    StatusCode::UNPROCESSABLE_ENTITY,
                    "cannot-simulate",
                    e.to_string(),
                )),
            }
        })
        .await;
        // This run is over: forget it unless a newer one took its place.
        let mut current = self.current.lock().unwrap_or_else(PoisonError::into_inner);
        if current.get(id).is_some_and(|(_, f)| Arc::ptr_eq(f, &stop)) {
            current.remove(id);
        }
        result?
    }
}
