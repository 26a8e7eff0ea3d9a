//! The API's errors: a status and `{"error": {"code", "message", "path"?, "problems"?}}`.

use axum::Json;
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use flyknot::design::DesignErrors;
use flyknot::design::Problem;
use serde::Serialize;

use super::compute::Interrupted;
use super::store::{InvalidId, StoreError};

/// An error answered to an HTTP client.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ApiError {
    /// HTTP status.
    pub status: StatusCode,
    /// Stable code (`not-found`, `stale-revision`, …).
    pub code: &'static str,
    /// One clear sentence (or one line per problem).
    pub message: String,
    /// JSON path of the first problem, for invalid designs.
    pub path: Option<String>,
    /// Every problem of an invalid design.
    pub problems: Vec<Problem>,
}

impl ApiError {
    /// An error without a path.
    pub fn new(status: StatusCode, code: &'static str, message: impl Into<String>) -> ApiError {
        ApiError {
            status,
            code,
            message: message.into(),
            path: None,
            problems: Vec::new(),
        }
    }

    /// 400 for a body that is not JSON at all (a JSON document of the wrong shape is a 422,
    /// see [`ApiError::invalid`]).
    pub fn malformed(message: impl Into<String>) -> ApiError {
        ApiError::new(StatusCode::BAD_REQUEST, "malformed", message)
    }

    /// 422 for a design that does not validate: every problem, the first one's path.
    pub fn invalid(errors: &DesignErrors) -> ApiError {
        let problems = Problem::list(errors);
        ApiError {
            status: StatusCode::UNPROCESSABLE_ENTITY,
            code: "invalid-design",
            message: errors.to_string(),
            path: problems.first().map(|p| p.path.clone()),
            problems,
        }
    }

    /// 500 for a failure of the server itself (logged).
    pub fn internal(message: impl Into<String>) -> ApiError {
        let message = message.into();
        tracing::error!(%message, "internal error");
        ApiError::new(StatusCode::INTERNAL_SERVER_ERROR, "internal", message)
    }
}

impl From<InvalidId> for ApiError {
    fn from(e: InvalidId) -> ApiError {
        ApiError::new(StatusCode::BAD_REQUEST, "invalid-id", e.to_string())
    }
}

impl From<Interrupted> for ApiError {
    fn from(e: Interrupted) -> ApiError {
        ApiError::internal(e.to_string())
    }
}

impl From<StoreError> for ApiError {
    fn from(e: StoreError) -> ApiError {
        let message = e.to_string();
        match e {
            StoreError::NotFound(_) => ApiError::new(StatusCode::NOT_FOUND, "not-found", message),
            StoreError::MissingIfMatch { .. } => ApiError::new(
                StatusCode::PRECONDITION_FAILED,
                "if-match-required",
                message,
            ),
            StoreError::Stale { .. } => {
                ApiError::new(StatusCode::PRECONDITION_FAILED, "stale-revision", message)
            }
            StoreError::NotRegular(..) => {
                ApiError::new(StatusCode::UNPROCESSABLE_ENTITY, "not-a-file", message)
            }
            StoreError::TooLarge { .. } => {
                ApiError::new(StatusCode::UNPROCESSABLE_ENTITY, "file-too-large", message)
            }
            StoreError::NotText(_) => {
                ApiError::new(StatusCode::UNPROCESSABLE_ENTITY, "not-text", message)
            }
            StoreError::Closed => {
                ApiError::new(StatusCode::SERVICE_UNAVAILABLE, "shutting-down", message)
            }
            StoreError::Io { .. } => ApiError::internal(message),
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        #[derive(Serialize)]
        struct Body<'a> {
            error: Inner<'a>,
        }
        #[derive(Serialize)]
        struct Inner<'a> {
            code: &'a str,
            message: &'a str,
            #[serde(skip_serializing_if = "Option::is_none")]
            path: Option<&'a str>,
            #[serde(skip_serializing_if = "<[Problem]>::is_empty")]
            problems: &'a [Problem],
        }
        let body = Body {
            error: Inner {
                code: self.code,
                message: &self.message,
                path: self.path.as_deref(),
                problems: &self.problems,
            },
        };
        (self.status, Json(body)).into_response()
    }
}
