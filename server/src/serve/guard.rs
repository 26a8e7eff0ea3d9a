//! Who may talk to the server: the `Host` a request names and the `Origin` a browser sends.
//!
//! - **Host** (DNS rebinding): a page on `attacker.example` whose name is made to resolve to
//!   127.0.0.1 reaches the server with `Host: attacker.example`. Only an IP literal (the form
//!   the bound address takes), `localhost`, or a name the user gave with `--allow-host` is
//!   answered; any other Host gets 421 `misdirected`.
//! - **Origin** (cross-site requests): a browser names the page that makes a request in
//!   `Origin` (always for WebSockets and writes). A request with an Origin other than the
//!   server's own (`http://<Host>`) or one given with `--allow-origin` gets 403
//!   `cross-origin`. Requests without an Origin (the CLI, curl, same-origin navigation) pass.

use axum::extract::{Request, State};
use axum::http::StatusCode;
use axum::http::header::{HOST, ORIGIN};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use super::error::ApiError;
use super::state::AppState;

/// The names and origins a server accepts beyond its own.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Allowed {
    /// Host names (without port, lower case) answered besides IP literals and `localhost`.
    pub hosts: Vec<String>,
    /// Origins (`scheme://host[:port]`, lower case, no trailing slash) besides the server's own.
    pub origins: Vec<String>,
}

impl Allowed {
    /// Whether a request naming `host` (the `Host` header) may be answered.
    fn host(&self, host: &str) -> bool {
        let name = host_name(host).to_ascii_lowercase();
        name == "localhost"
            || name.parse::<std::net::IpAddr>().is_ok()
            || self.hosts.contains(&name)
    }

    /// Whether a request from `origin` to the server named `host` may be answered.
    fn origin(&self, origin: &str, host: Option<&str>) -> bool {
        let origin = origin.trim_end_matches('/').to_ascii_lowercase();
        host.is_some_and(|h| origin == format!("http://{}", h.to_ascii_lowercase()))
            || self.origins.contains(&origin)
    }
}

/// `host` without its port: `[::1]:8080` → `::1`, `localhost:8080` → `localhost`.
fn host_name(host: &str) -> &str {
    if let Some(rest) = host.strip_prefix('[') {
        return rest.split(']').next().unwrap_or(rest);
    }
    match host.rsplit_once(':') {
        Some((name, port)) if port.bytes().all(|b| b.is_ascii_digit()) => name,
        _ => host,
    }
}

/// Normalises a `--allow-origin` value: lower case, no trailing slash; refuses what is not
/// `http://…` or `https://…` with a host.
pub fn parse_origin(s: &str) -> Result<String, String> {
    let o = s.trim().trim_end_matches('/').to_ascii_lowercase();
    let rest = o
        .strip_prefix("http://")
        .or_else(|| o.strip_prefix("https://"));
    match rest {
        Some(host) if !host.is_empty() && !host.contains('/') => Ok(o),
        _ => Err(format!(
            "{s:?} is not an origin: give scheme and host, e.g. http://editor.example:8080"
        )),
    }
}

/// Normalises a `--allow-host` value: a host name without port, lower case.
pub fn parse_host(s: &str) -> Result<String, String> {
    let h = s.trim().to_ascii_lowercase();
    if h.is_empty() || h.contains(['/', ':', ' ']) {
        Err(format!(
            "{s:?} is not a host name: give the name alone, e.g. flyknot.lan"
        ))
    } else {
        Ok(h)
    }
}

/// Refuses a request whose `Host` the server does not answer (421) or whose `Origin` is
/// another site's (403), before anything else looks at it.
pub async fn check(State(state): State<AppState>, request: Request, next: Next) -> Response {
    let headers = request.headers();
    let host = headers.get(HOST).and_then(|v| v.to_str().ok());
    if let Some(h) = host
        && !state.allowed.host(h)
    {
        return ApiError::new(
            StatusCode::MISDIRECTED_REQUEST,
            "misdirected",
            format!("this server does not answer to the name {h:?}; start it with --allow-host to add a name"),
        )
        .into_response();
    }
    if let Some(origin) = headers.get(ORIGIN) {
        let allowed = origin.to_str().is_ok_and(|o| state.allowed.origin(o, host));
        if !allowed {
            let shown = String::from_utf8_lossy(origin.as_bytes()).into_owned();
            return ApiError::new(
                StatusCode::FORBIDDEN,
                "cross-origin",
                format!("requests from {shown:?} are refused: only the editor this server serves may use it; start it with --allow-origin to add one"),
            )
            .into_response();
        }
    }
    next.run(request).await
}

#[cfg(test)]
mod tests {
    use super::*;

    fn allowed() -> Allowed {
        Allowed {
            hosts: vec!["flyknot.lan".into()],
            origins: vec!["https://editor.example".into()],
        }
    }

    #[test]
    fn hosts_are_ip_literals_localhost_or_given() {
        let a = allowed();
        for ok in [
            "127.0.0.1:8080",
            "127.0.0.1",
            "[::1]:8080",
            "localhost:8080",
            "LOCALHOST",
            "10.0.0.7:80",
            "flyknot.lan:8080",
        ] {
            assert!(a.host(ok), "{ok}");
        }
        for bad in [
            "attacker.example",
            "attacker.example:8080",
            "localhost.attacker.example",
            "127.0.0.1.nip.io:8080",
            "",
        ] {
            assert!(!a.host(bad), "{bad}");
        }
    }

    #[test]
    fn origins_are_the_servers_own_or_given() {
        let a = allowed();
        assert!(a.origin("http://127.0.0.1:8080", Some("127.0.0.1:8080")));
        assert!(a.origin("http://LOCALHOST:8080/", Some("localhost:8080")));
        assert!(a.origin("https://editor.example", Some("127.0.0.1:8080")));
        assert!(!a.origin("http://evil.example", Some("127.0.0.1:8080")));
        // Another port of the same machine is another origin.
        assert!(!a.origin("http://127.0.0.1:3000", Some("127.0.0.1:8080")));
        assert!(!a.origin("null", Some("127.0.0.1:8080")));
        assert!(!a.origin("http://127.0.0.1:8080", None));
    }

    #[test]
    fn flags_are_normalised_or_refused() {
        assert_eq!(
            parse_origin("HTTP://Editor.Example:8080/").as_deref(),
            Ok("http://editor.example:8080")
        );
        assert!(parse_origin("editor.example").is_err());
        assert!(parse_origin("http://").is_err());
        assert!(parse_origin("http://a/b").is_err());
        assert_eq!(parse_host("Flyknot.LAN").as_deref(), Ok("flyknot.lan"));
        assert!(parse_host("flyknot.lan:8080").is_err());
        assert!(parse_host("").is_err());
    }
}
