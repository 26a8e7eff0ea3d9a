//! Request and response helpers shared by the handlers: ids from paths, revisions as ETags
//! and `If-Match`, bodies as text and as designs, each refusal as its [`ApiError`].

use axum::body::Bytes;
use axum::extract::Path;
use axum::extract::rejection::{BytesRejection, PathRejection};
use axum::http::header::IF_MATCH;
use axum::http::{HeaderMap, HeaderValue, StatusCode};
use flyknot::Design;

use super::error::ApiError;
use super::store::{DesignId, IfMatch};

pub fn design_id(path: Result<Path<String>, PathRejection>) -> Result<DesignId, ApiError> {
    let Path(id) = path.map_err(|e| ApiError::malformed(e.body_text()))?;
    Ok(DesignId::parse(&id)?)
}

pub fn etag(revision: &str) -> HeaderValue {
    HeaderValue::from_str(&format!("\"{revision}\"")).unwrap_or(HeaderValue::from_static("\"\""))
}

pub fn if_match(headers: &HeaderMap) -> Result<Option<IfMatch>, ApiError> {
    headers
        .get(IF_MATCH)
        .map(|v| {
            v.to_str()
                .map(IfMatch::parse)
                .map_err(|_| ApiError::malformed("If-Match is not ASCII text"))
        })
        .transpose()
}

/// The body as text, 413 over the limit, 408 if it did not arrive in time, 400 if it is not
/// UTF-8.
pub fn body_text(body: Result<Bytes, BytesRejection>) -> Result<String, ApiError> {
    let bytes = body.map_err(|e| {
        if timed_out(&e) {
            ApiError::new(
                StatusCode::REQUEST_TIMEOUT,
                "body-timeout",
                "the body did not arrive in time: send it whole within the server's body timeout",
            )
        } else if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
            ApiError::new(
                StatusCode::PAYLOAD_TOO_LARGE,
                "too-large",
                "the body is larger than this server accepts",
            )
        } else {
            ApiError::malformed(e.body_text())
        }
    })?;
    String::from_utf8(bytes.to_vec()).map_err(|_| ApiError::malformed("the body is not UTF-8"))
}

/// A posted design: 400 if the body is not JSON, 422 with every problem if it is not a
/// valid design.
pub fn parse_design(text: &str) -> Result<Design, ApiError> {
    serde_json::from_str::<serde::de::IgnoredAny>(text)
        .map_err(|e| ApiError::malformed(format!("the body is not JSON: {e}")))?;
    Design::from_json(text).map_err(|e| ApiError::invalid(&e))
}

/// Whether reading the body failed on its deadline (somewhere in the error's sources).
fn timed_out(e: &BytesRejection) -> bool {
    let mut source: Option<&(dyn std::error::Error + 'static)> = Some(e);
    while let Some(s) = source {
        if s.is::<tower_http::timeout::TimeoutError>() {
            return true;
        }
        source = s.source();
    }
    false
}
