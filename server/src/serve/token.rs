//! The server's token, when it has one: every request (the API, the live socket and the editor's
//! own files) must carry it, as `Authorization: Bearer <token>`, as `?token=<token>`, or as the
//! cookie a request with `?token=` is answered with. So a browser opens
//! `http://host:port/?token=<token>` once, and the page, its files, its API calls and its live
//! socket carry the cookie from then on.
//!
//! The cookie holds the token's SHA-256 (hex), not the token: any token fits in a cookie, and the
//! comparisons are of digests, in a time that does not depend on where they differ.

use axum::extract::{Request, State};
use axum::http::header::{AUTHORIZATION, COOKIE, SET_COOKIE};
use axum::http::{HeaderValue, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use sha2::{Digest as _, Sha256};

use super::error::ApiError;
use super::state::AppState;

/// The cookie's name.
const COOKIE_NAME: &str = "flyknot_token";

/// Refuses a request without the server's token (401), when it has one; answers a request that
/// brought it as `?token=` with the cookie that carries it from then on.
pub async fn check(State(state): State<AppState>, request: Request, next: Next) -> Response {
    let Some(token) = &state.token else {
        return next.run(request).await;
    };
    let want = digest(token);
    let bearer = request
        .headers()
        .get(AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .is_some_and(|g| same(&digest(g), &want));
    let query = request
        .uri()
        .query()
        .and_then(|q| q.split('&').find_map(|kv| kv.strip_prefix("token=")))
        .is_some_and(|g| same(&digest(g), &want));
    let cookie = request
        .headers()
        .get_all(COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|kv| kv.trim().strip_prefix(COOKIE_NAME)?.strip_prefix('='))
        .any(|g| same(g, &want));
    if !(bearer || query || cookie) {
        return ApiError::new(
            StatusCode::UNAUTHORIZED,
            "unauthorized",
            "this server needs its token: open the editor at /?token=<token>, or send Authorization: Bearer <token>",
        )
        .into_response();
    }
    let mut response = next.run(request).await;
    if query && !cookie {
        let set = format!("{COOKIE_NAME}={want}; HttpOnly; SameSite=Strict; Path=/");
        if let Ok(v) = HeaderValue::from_str(&set) {
            response.headers_mut().append(SET_COOKIE, v);
        }
    }
    response
}

/// The token's SHA-256 in lower-case hex.
fn digest(token: &str) -> String {
    Sha256::digest(token)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Whether two digests are equal, comparing every byte whatever differs first.
fn same(a: &str, b: &str) -> bool {
    a.len() == b.len()
        && a.bytes()
            .zip(b.bytes())
            .fold(0u8, |acc, (x, y)| std::hint::black_box(acc | (x ^ y)))
            == 0
}
