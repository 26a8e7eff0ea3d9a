//! `POST /api/designs/{id}/knots/{knot}/learn`: one learning step (§IV) for a knot of a stored
//! design, from the errors measured after a trial; with `"write": true` (and `If-Match`) the
//! updated α and the trial are saved into the design.

use axum::Json;
use axum::body::Bytes;
use axum::extract::rejection::{BytesRejection, PathRejection};
use axum::extract::{Path, State};
use axum::http::header::ETAG;
use axum::http::{HeaderMap, StatusCode};
use axum::response::{IntoResponse, Response};
use flyknot::design::edit::LearnTrial;
use flyknot::rope::learning;
use serde::Deserialize;

use super::compute::run_blocking;
use super::error::ApiError;
use super::http::{body_text, etag, if_match, parse_design};
use super::state::AppState;
use super::store::DesignId;

/// The body of a learning request: the [`LearnTrial`] of the knot named in the path, and
/// whether to save the step.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct LearnRequest {
    /// Error of the rope length before the knot (m, measured − designed).
    length_error: f64,
    /// Error of the knot's lateral position along the bar (m).
    lateral_error: f64,
    /// Step σ of eq. 4 (default 1).
    #[serde(default = "default_step")]
    step: f64,
    /// Save the updated α and the trial into the design.
    #[serde(default)]
    write: bool,
}

fn default_step() -> f64 {
    learning::DEFAULT_STEP
}

/// The learning step's outcome as JSON (the new α, the predicted error, the Jacobian), and,
/// when written, the design's new revision as ETag. A bad measurement, an unknown knot or a
/// knot the model does not cover is a 422 naming the reason; nothing is saved then.
pub async fn learn_knot(
    State(state): State<AppState>,
    path: Result<Path<(String, String)>, PathRejection>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Result<Response, ApiError> {
    let Path((id, knot)) = path.map_err(|e| ApiError::malformed(e.body_text()))?;
    let id = DesignId::parse(&id)?;
    let request: LearnRequest = serde_json::from_str(&body_text(body)?)
        .map_err(|e| ApiError::malformed(format!("the body is not a learning request: {e}")))?;
    let stored = state.store.get(&id).await?;
    let write = request.write;
    let text = stored.text;
    let (outcome, updated) = run_blocking(move || {
        let design = parse_design(&text)?;
        let trial = LearnTrial {
            knot,
            length_error_m: request.length_error,
            lateral_error_m: request.lateral_error,
            step: request.step,
        };
        let unprocessable = |e: learning::LearningError| {
            ApiError::new(StatusCode::UNPROCESSABLE_ENTITY, "learning", e.to_string())
        };
        let outcome = trial.outcome(&design).map_err(unprocessable)?;
        let updated = if write {
            let mut d = design;
            learning::apply(&mut d, &outcome).map_err(unprocessable)?;
            Some(d.to_json_pretty())
        } else {
            None
        };
        Ok::<_, ApiError>((outcome, updated))
    })
    .await??;
    match updated {
        Some(text) => {
            let saved = state.store.save(&id, text, if_match(&headers)?).await?;
            Ok(([(ETAG, etag(&saved.revision))], Json(outcome)).into_response())
        }
        None => Ok(Json(outcome).into_response()),
    }
}
