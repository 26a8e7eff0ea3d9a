//! The HTTP API (`docs/server-protocol.md`): designs with revisions, plans, exports, the live socket
//! and the browser editor.

use std::path::Path as FsPath;
use std::time::Instant;

use axum::body::Bytes;
use axum::extract::rejection::{BytesRejection, PathRejection, QueryRejection};
use axum::extract::ws::WebSocketUpgrade;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::{DefaultBodyLimit, Path, Query, Request, State};
use axum::http::header::{CONTENT_DISPOSITION, CONTENT_TYPE, ETAG};
use axum::http::{HeaderMap, HeaderValue, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{any, get, post};
use axum::{Json, Router};
use flyknot::knot::library;
use flyknot::output::export;
use serde::Deserialize;
use tower_http::services::ServeDir;
use tower_http::timeout::DeadlineBody;

use super::compute::{Outcome, run_blocking};
use super::error::ApiError;
use super::http::{body_text, design_id, etag, if_match, parse_design};
use super::live::{self, LiveQuery};
use super::simulate::Simulated;
use super::state::AppState;
use super::store::DesignId;

/// The whole application: `/api` routes and the editor at `/`, all behind the Host and Origin
/// checks and the token.
pub fn router(state: AppState, web_dir: &FsPath) -> Router {
    let api = Router::new()
        .route("/api/knots", get(list_knots))
        .route("/api/designs", get(list_designs))
        .route(
            "/api/designs/{id}",
            get(get_design).put(put_design).delete(delete_design),
        )
        .route("/api/designs/{id}/plan", get(plan_design))
        .route("/api/designs/{id}/export", get(export_design))
        .route("/api/designs/{id}/recording.rrd", get(recording))
        .route("/api/designs/{id}/simulation", get(simulation))
        .route("/api/designs/{id}/simulation/view", get(simulation_view))
        .route("/api/designs/{id}/live", get(live_socket))
        .route(
            "/api/designs/{id}/knots/{knot}/learn",
            post(super::learn::learn_knot),
        )
        .route("/api/plan", post(plan_posted))
        .route("/api/{*rest}", any(no_such_route))
        .method_not_allowed_fallback(method_not_allowed)
        .layer(DefaultBodyLimit::max(state.limits.body_bytes))
        .layer(middleware::from_fn_with_state(state.clone(), body_deadline));
    let app = if web_dir.join("index.html").is_file() {
        api.fallback_service(ServeDir::new(web_dir).precompressed_gzip())
    } else {
        api.route("/", get(editor_missing)).fallback(no_such_route)
    };
    app.layer(middleware::from_fn_with_state(
        state.clone(),
        super::token::check,
    ))
    .layer(middleware::from_fn_with_state(
        state.clone(),
        super::guard::check,
    ))
    .layer(middleware::from_fn(log_request))
    .with_state(state)
}

/// One log line per request: method, path, status, duration.
async fn log_request(request: Request, next: Next) -> Response {
    let start = Instant::now();
    let method = request.method().clone();
    let path = request.uri().path().to_owned();
    let response = next.run(request).await;
    tracing::info!(
        %method,
        %path,
        status = response.status().as_u16(),
        ms = start.elapsed().as_secs_f64() * 1e3,
        "request"
    );
    response
}

/// Gives a request's body a deadline, the server's body timeout from when its headers came:
/// a body still arriving then fails as [`tower_http::timeout::TimeoutError`] (a 408, see
/// [`super::http::body_text`]), so a stalled client cannot hold a handler.
async fn body_deadline(State(state): State<AppState>, request: Request, next: Next) -> Response {
    let (parts, body) = request.into_parts();
    let body = axum::body::Body::new(DeadlineBody::new(state.limits.body_timeout, body));
    next.run(Request::from_parts(parts, body)).await
}

async fn editor_missing() -> Html<&'static str> {
    Html(concat!(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>Flyknot</title></head>",
        "<body><h1>Flyknot</h1><p>The browser editor is not built (no <code>web/dist</code>).",
        " The API is here: <a href=\"/api/designs\">/api/designs</a>,",
        " <a href=\"/api/knots\">/api/knots</a>.</p></body></html>"
    ))
}

async fn no_such_route() -> ApiError {
    ApiError::new(StatusCode::NOT_FOUND, "no-route", "no such route")
}

/// A route that exists, asked with a method it does not answer (axum adds `Allow`).
async fn method_not_allowed(method: axum::http::Method) -> ApiError {
    ApiError::new(
        StatusCode::METHOD_NOT_ALLOWED,
        "method-not-allowed",
        format!("this route does not answer {method}"),
    )
}

async fn list_knots() -> Json<Vec<library::KnotListing>> {
    Json(library::listing())
}

async fn list_designs(State(state): State<AppState>) -> Result<Response, ApiError> {
    Ok(Json(state.store.list().await?).into_response())
}

async fn get_design(
    State(state): State<AppState>,
    id: Result<Path<String>, PathRejection>,
) -> Result<Response, ApiError> {
    let stored = state.store.get(&design_id(id)?).await?;
    Ok((
        [
            (CONTENT_TYPE, HeaderValue::from_static("application/json")),
            (ETAG, etag(&stored.revision)),
        ],
        stored.text,
    )
        .into_response())
}

async fn put_design(
    State(state): State<AppState>,
    id: Result<Path<String>, PathRejection>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Result<Response, ApiError> {
    let id = design_id(id)?;
    let text = body_text(body)?;
    // Validating a large design takes a while: off the async workers.
    let text = run_blocking(move || parse_design(&text).map(|_| text)).await??;
    let saved = state.store.save(&id, text, if_match(&headers)?).await?;
    let status = if saved.created {
        StatusCode::CREATED
    } else {
        StatusCode::OK
    };
    Ok((
        status,
        [(ETAG, etag(&saved.revision))],
        Json(serde_json::json!({ "id": id.as_str(), "revision": saved.revision })),
    )
        .into_response())
}

async fn delete_design(
    State(state): State<AppState>,
    id: Result<Path<String>, PathRejection>,
    headers: HeaderMap,
) -> Result<StatusCode, ApiError> {
    state
        .store
        .delete(&design_id(id)?, if_match(&headers)?)
        .await?;
    Ok(StatusCode::NO_CONTENT)
}

/// The plan of a stored design, with the design's revision as ETag.
async fn planned(
    state: &AppState,
    id: Result<Path<String>, PathRejection>,
) -> Result<(String, Outcome), ApiError> {
    planned_id(state, &design_id(id)?).await
}

/// The current revision of design `id` and its plan.
async fn planned_id(state: &AppState, id: &DesignId) -> Result<(String, Outcome), ApiError> {
    let stored = state.store.get(id).await?;
    let outcome = state
        .compute
        .plan(id, &stored.revision, stored.text)
        .await?;
    Ok((stored.revision, outcome))
}

async fn plan_design(
    State(state): State<AppState>,
    id: Result<Path<String>, PathRejection>,
) -> Result<Response, ApiError> {
    let (revision, outcome) = planned(&state, id).await?;
    let json = run_blocking(move || match &*outcome {
        Ok(p) => serde_json::to_vec_pretty(&p.plan).map_err(|e| ApiError::internal(e.to_string())),
        Err(errors) => Err(ApiError::invalid(errors)),
    })
    .await??;
    Ok((
        [
            (CONTENT_TYPE, HeaderValue::from_static("application/json")),
            (ETAG, etag(&revision)),
        ],
        json,
    )
        .into_response())
}

/// Query of the export endpoint.
#[derive(Debug, Deserialize)]
struct ExportQuery {
    /// `csv` (default), `poly`, `json` or `crazyflie`.
    format: Option<String>,
    /// Setpoint rate (Hz).
    rate: Option<f64>,
    /// `enu` (default) or `ned`.
    frame: Option<String>,
    /// Pieces per part of the `crazyflie` format (default 31).
    max_pieces: Option<usize>,
}

async fn export_design(
    State(state): State<AppState>,
    id: Result<Path<String>, PathRejection>,
    query: Result<Query<ExportQuery>, QueryRejection>,
) -> Result<Response, ApiError> {
    let Query(query) = query.map_err(|e| ApiError::malformed(e.body_text()))?;
    let bad = |e: export::ExportError| match e {
        export::ExportError::TooManyRows { .. } => ApiError::new(
            StatusCode::UNPROCESSABLE_ENTITY,
            "export-too-large",
            e.to_string(),
        ),
        _ => ApiError::malformed(e.to_string()),
    };
    let defaults = export::Options::default();
    let options = export::Options {
        format: query
            .format
            .as_deref()
            .map_or(Ok(defaults.format), str::parse)
            .map_err(bad)?,
        rate: query.rate.unwrap_or(defaults.rate),
        frame: query
            .frame
            .as_deref()
            .map_or(Ok(defaults.frame), str::parse)
            .map_err(bad)?,
        max_pieces: query.max_pieces.unwrap_or(defaults.max_pieces),
    };
    let (revision, outcome) = planned(&state, id).await?;
    match &*outcome {
        Ok(p) => export::check(&p.plan, &options).map_err(bad)?,
        Err(errors) => return Err(ApiError::invalid(errors)),
    }
    let body = super::zipstream::export_zip(outcome, options);
    Ok((
        [
            (CONTENT_TYPE, HeaderValue::from_static("application/zip")),
            (
                CONTENT_DISPOSITION,
                HeaderValue::from_static("attachment; filename=\"flight-plans.zip\""),
            ),
            (ETAG, etag(&revision)),
        ],
        body,
    )
        .into_response())
}

async fn recording(
    State(state): State<AppState>,
    id: Result<Path<String>, PathRejection>,
) -> Result<Response, ApiError> {
    let (revision, outcome) = planned(&state, id).await?;
    let rrd = run_blocking(move || match &*outcome {
        Ok(p) => crate::record::to_bytes(&p.design, &p.plan)
            .map_err(|e| ApiError::internal(format!("{e:#}"))),
        Err(errors) => Err(ApiError::invalid(errors)),
    })
    .await??;
    Ok((
        [
            (
                CONTENT_TYPE,
                HeaderValue::from_static("application/vnd.rerun.rrd"),
            ),
            (
                CONTENT_DISPOSITION,
                HeaderValue::from_static("attachment; filename=\"recording.rrd\""),
            ),
            (ETAG, etag(&revision)),
        ],
        rrd,
    )
        .into_response())
}

/// The rope simulation of a design's current revision (see `flyknot::rope::sim`): JSON, as
/// `flyknot simulate --json`, with the revision as ETag.
async fn simulation(
    State(state): State<AppState>,
    id: Result<Path<String>, PathRejection>,
) -> Result<Response, ApiError> {
    simulated(state, id, "application/json", |s| s.json.clone()).await
}

/// What the editor draws of the same simulation: a `SimulatedView` as one wire frame
/// (`flyknot::output::wire`), with the revision as ETag.
async fn simulation_view(
    State(state): State<AppState>,
    id: Result<Path<String>, PathRejection>,
) -> Result<Response, ApiError> {
    simulated(state, id, "application/octet-stream", |s| s.view.clone()).await
}

/// The simulation of the current revision of design `id`, answered as `pick` encodes it.
async fn simulated(
    state: AppState,
    id: Result<Path<String>, PathRejection>,
    content_type: &'static str,
    pick: fn(&Simulated) -> Bytes,
) -> Result<Response, ApiError> {
    let id = design_id(id)?;
    let (revision, outcome) = planned_id(&state, &id).await?;
    let simulated = state.simulations.report(&id, &revision, outcome).await?;
    Ok((
        [
            (CONTENT_TYPE, HeaderValue::from_static(content_type)),
            (ETAG, etag(&revision)),
        ],
        pick(&simulated),
    )
        .into_response())
}

async fn plan_posted(body: Result<Bytes, BytesRejection>) -> Result<Response, ApiError> {
    let text = body_text(body)?;
    let json = run_blocking(move || {
        let design = parse_design(&text)?;
        let plan = flyknot::plan(&design).map_err(|e| ApiError::invalid(&e))?;
        serde_json::to_vec_pretty(&plan).map_err(|e| ApiError::internal(e.to_string()))
    })
    .await??;
    Ok((
        [(CONTENT_TYPE, HeaderValue::from_static("application/json"))],
        json,
    )
        .into_response())
}

async fn live_socket(
    State(state): State<AppState>,
    id: Result<Path<String>, PathRejection>,
    query: Result<Query<LiveQuery>, QueryRejection>,
    ws: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> Result<Response, ApiError> {
    let id = design_id(id)?;
    let Query(query) = query.map_err(|e| ApiError::malformed(e.body_text()))?;
    state.store.get(&id).await?;
    let ws = ws.map_err(|e| ApiError::malformed(e.body_text()))?;
    Ok(live::upgrade(
        ws,
        state.hub.clone(),
        id,
        query,
        state.limits,
        state.shutdown.clone(),
    ))
}
