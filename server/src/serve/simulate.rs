//! Rope simulations (`GET /api/designs/{id}/simulation`, and `…/simulation/view` for the
//! editor) off the async workers, cached by revision, one per design at a time.
//!
//! A revision's simulation never changes, so the cache needs only a bound on its size.
//! Requests for a revision being simulated share that run (single flight). A request for a
//! newer revision of a design stops the run of its older one (it answers 409 `superseded`):
//! the design changed, and seconds of simulation of what it was are wasted work.

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use axum::body::Bytes;
use axum::http::StatusCode;
use flyknot::output::simulated::SimulatedView;
use flyknot::output::wire;
use flyknot::rope::sim::{SimError, SimParams, simulate_until};

use super::compute::{ByRevision, Outcome, run_blocking};
use super::error::ApiError;
use super::store::DesignId;

/// Simulations kept in the cache.
const CACHE_SIZE: usize = 8;

/// Rate of the ropes' frames in the editor's view (Hz): the recording's rate.
const VIEW_RATE_HZ: f64 = crate::record::SIMULATED_RATE_HZ;

/// A simulated revision, encoded once for each of its readers.
#[derive(Debug)]
pub struct Simulated {
    /// The JSON of [`flyknot::rope::sim::Simulation`], without its frames (as
    /// `flyknot simulate --json`).
    pub json: Bytes,
    /// The [`SimulatedView`] the editor draws, as one [`wire`] frame.
    pub view: Bytes,
}

/// A simulation's report, shared.
pub type Report = Arc<Simulated>;

/// The simulation cache, the runs in flight and each design's current run.
#[derive(Debug, Default)]
pub struct Simulations {
    reports: ByRevision<Result<Report, ApiError>, CACHE_SIZE>,
    /// By design: the revision being simulated and the flag that stops it.
    current: Mutex<HashMap<DesignId, (String, Arc<AtomicBool>)>>,
}

impl Simulations {
    /// The simulation of design `id` at `revision`, planned as `outcome`: from the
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
        let simulated = revision.to_owned();
        let result = run_blocking(move || {
            let planned = match &*outcome {
                Ok(p) => p,
                Err(errors) => return Err(ApiError::invalid(errors)),
            };
            let stopped = || flag.load(Ordering::Relaxed);
            let params = SimParams {
                frame_rate_hz: VIEW_RATE_HZ,
                ..SimParams::default()
            };
            match simulate_until(&planned.design, &planned.plan, &params, &stopped) {
                Ok(mut sim) => {
                    let view = wire::encode(&SimulatedView::of(&sim, &simulated))
                        .map_err(|e| ApiError::internal(e.to_string()))?;
                    sim.frames = Vec::new();
                    let json = serde_json::to_vec_pretty(&sim)
                        .map_err(|e| ApiError::internal(e.to_string()))?;
                    Ok(Arc::new(Simulated {
                        json: json.into(),
                        view: view.into(),
                    }))
                }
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
