//! Planning off the async workers, cached by revision, replanned incrementally per design.
//!
//! A revision is a hash of a design file's bytes, so the plan of a revision never changes:
//! the cache needs no invalidation, only a bound on its size. A new revision of a design is
//! planned with that design's [`PlanCache`] ([`flyknot::plan::replan`]): only the vehicles an
//! edit concerns are flown again. Planning runs on tokio's blocking pool (`spawn_blocking`)
//! so a long plan never stalls requests or live viewers. Requests for a revision being planned
//! share that plan (single flight).

use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use tokio::sync::OnceCell;

use flyknot::design::DesignErrors;
use flyknot::plan::PlanCache;
use flyknot::{Design, Plan};

use super::store::DesignId;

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
#[derive(Debug, Clone, thiserror::Error)]
#[error("planning was interrupted: {0}")]
pub struct Interrupted(String);

/// What is computed from a revision, which never changes: the last `N` results kept, and the
/// computations in flight, which requests for the same revision share (single flight).
/// Failures are shared with the requests waiting at the time, not kept.
#[derive(Debug)]
pub struct ByRevision<T, const N: usize> {
    kept: Mutex<VecDeque<(String, T)>>,
    running: Mutex<HashMap<String, Arc<OnceCell<T>>>>,
}

impl<T, const N: usize> Default for ByRevision<T, N> {
    fn default() -> Self {
        ByRevision {
            kept: Mutex::default(),
            running: Mutex::default(),
        }
    }
}

impl<V: Clone, E: Clone, const N: usize> ByRevision<Result<V, E>, N> {
    /// The result for `revision`: kept, shared with its computation in flight, or `compute`d.
    pub async fn get_or_compute(
        &self,
        revision: &str,
        compute: impl Future<Output = Result<V, E>>,
    ) -> Result<V, E> {
        if let Some(hit) = self.kept(revision) {
            return Ok(hit);
        }
        let cell = self
            .running
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .entry(revision.to_owned())
            .or_default()
            .clone();
        let result = cell
            .get_or_init(|| async {
                let result = compute.await;
                if let Ok(value) = &result {
                    self.keep(revision, value.clone());
                }
                result
            })
            .await
            .clone();
        self.running
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .remove(revision);
        result
    }

    /// Keeps `value` as the result for `revision`, dropping the oldest beyond `N`.
    pub fn keep(&self, revision: &str, value: V) {
        let mut kept = self.kept.lock().unwrap_or_else(PoisonError::into_inner);
        if kept.len() >= N {
            kept.pop_front();
        }
        kept.push_back((revision.to_owned(), Ok(value)));
    }

    fn kept(&self, revision: &str) -> Option<V> {
        let kept = self.kept.lock().unwrap_or_else(PoisonError::into_inner);
        kept.iter()
            .find(|(r, _)| r == revision)
            .and_then(|(_, v)| v.as_ref().ok().cloned())
    }
}

/// The plan cache, and each design's replanning cache.
#[derive(Debug, Default)]
pub struct Compute {
    plans: ByRevision<Result<Outcome, Interrupted>, CACHE_SIZE>,
    /// Plans computed so far.
    computed: AtomicUsize,
    /// By design: the cache of its last plan. Taken out while a plan of the design runs (a
    /// plan running at the same time starts from scratch), put back after.
    replans: Mutex<HashMap<DesignId, PlanCache>>,
}

impl Compute {
    /// The plan of design `id`'s text `text` whose revision is `revision`, from the cache or
    /// computed on the blocking pool from the design's last plan.
    pub async fn plan(
        &self,
        id: &DesignId,
        revision: &str,
        text: String,
    ) -> Result<Outcome, Interrupted> {
        self.plans
            .get_or_compute(
                revision,
                self.plan_with(id, move || Design::from_json(&text)),
            )
            .await
    }

    /// How many plans this server has computed (cache hits and shared plans not counted).
    pub fn computed(&self) -> usize {
        self.computed.load(Ordering::Relaxed)
    }

    /// The plan of design `id` as just edited, `design` (its text being saved meanwhile):
    /// like [`Self::plan`], without the text. The caller [remembers](Self::remember) it
    /// under the revision of the text.
    pub async fn plan_design(&self, id: &DesignId, design: Design) -> Result<Outcome, Interrupted> {
        self.plan_with(id, move || Ok(design)).await
    }

    /// Keeps `outcome` as the plan of `revision`.
    pub fn remember(&self, revision: &str, outcome: &Outcome) {
        self.plans.keep(revision, outcome.clone());
    }

    async fn plan_with(
        &self,
        id: &DesignId,
        design: impl FnOnce() -> Result<Design, DesignErrors> + Send + 'static,
    ) -> Result<Outcome, Interrupted> {
        let mut replan = self
            .replans
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .remove(id)
            .unwrap_or_default();
        self.computed.fetch_add(1, Ordering::Relaxed);
        let (outcome, replan) = run_blocking(move || {
            let started = std::time::Instant::now();
            let outcome = design().and_then(|design| {
                let plan = flyknot::plan::replan(&design, &mut replan)?;
                Ok(Planned { design, plan })
            });
            let (flown, reused) = replan.last_counts();
            tracing::debug!(
                ms = started.elapsed().as_secs_f64() * 1e3,
                flown,
                reused,
                "planned"
            );
            (outcome, replan)
        })
        .await?;
        self.replans
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .insert(id.clone(), replan);
        Ok(Arc::new(outcome))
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
