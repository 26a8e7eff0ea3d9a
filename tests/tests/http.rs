//! The HTTP API of `flyknot serve` over real HTTP on an ephemeral port: designs with
//! revisions and 412s, compute endpoints, every bad input and its status, the token.

// A test: a failed assumption is a failed test.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use flyknot::output::simulated::{MAX_VIEW_POINTS, SimulatedView};
use flyknot_server::serve::{Limits, Options, Server};
use flyknot_tests::{MUNTER, base, folder, grid_text, options};
use reqwest::{Client, StatusCode};
use serde_json::Value;

const ID: &str = "munter-hitch-experiment";

async fn error_code(r: reqwest::Response) -> (StatusCode, Value) {
    let status = r.status();
    let body: Value = r.json().await.unwrap();
    (status, body["error"].clone())
}

/// Sends `request` and returns the status and the `error` object of the answer.
async fn refusal(request: reqwest::RequestBuilder) -> (StatusCode, Value) {
    error_code(request.send().await.unwrap()).await
}

/// Sends `request` and asserts that it is refused with `status` and error `code`.
async fn refused(request: reqwest::RequestBuilder, status: StatusCode, code: &str) {
    let (got, err) = refusal(request).await;
    assert_eq!((got, err["code"].as_str()), (status, Some(code)), "{err}");
}

fn etag(r: &reqwest::Response) -> String {
    r.headers()["etag"].to_str().unwrap().to_owned()
}

/// The status code of a GET of `path` sent byte for byte.
async fn raw_get(addr: std::net::SocketAddr, path: &str) -> String {
    use tokio::io::{AsyncReadExt as _, AsyncWriteExt as _};
    let mut tcp = tokio::net::TcpStream::connect(addr).await.unwrap();
    let request = format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n");
    tcp.write_all(request.as_bytes()).await.unwrap();
    let mut answer = String::new();
    tcp.read_to_string(&mut answer).await.unwrap();
    answer.split(' ').nth(1).unwrap_or_default().to_owned()
}

#[tokio::test]
async fn designs_have_revisions_and_stale_saves_are_refused() {
    let dir = folder(&[]).unwrap();
    let server = Server::start(options(dir.path())).await.unwrap();
    let url = format!("{}/api/designs/{ID}", base(&server));
    let http = Client::new();

    let created = http.put(&url).body(MUNTER).send().await.unwrap();
    assert_eq!(created.status(), StatusCode::CREATED);
    let rev1 = etag(&created);

    let got = http.get(&url).send().await.unwrap();
    assert_eq!(got.status(), StatusCode::OK);
    assert_eq!(etag(&got), rev1);
    assert_eq!(got.text().await.unwrap(), MUNTER);

    // Overwriting needs If-Match, and the current revision.
    let edited = MUNTER.replace("Munter hitch experiment", "Edited");
    refused(
        http.put(&url).body(edited.clone()),
        StatusCode::PRECONDITION_FAILED,
        "if-match-required",
    )
    .await;
    refused(
        http.put(&url)
            .header("If-Match", "\"0000\"")
            .body(edited.clone()),
        StatusCode::PRECONDITION_FAILED,
        "stale-revision",
    )
    .await;
    assert_eq!(
        std::fs::read_to_string(dir.path().join(format!("{ID}.json"))).unwrap(),
        MUNTER,
        "a refused save changes nothing"
    );

    let saved = http
        .put(&url)
        .header("If-Match", &rev1)
        .body(edited.clone())
        .send()
        .await
        .unwrap();
    assert_eq!(saved.status(), StatusCode::OK);
    let rev2 = etag(&saved);
    assert_ne!(rev1, rev2);
    // The previous revision is kept in the history folder.
    let kept = dir
        .path()
        .join(".history")
        .join(ID)
        .join(format!("{}.json", rev1.trim_matches('"')));
    assert_eq!(std::fs::read_to_string(kept).unwrap(), MUNTER);

    let list: Value = http
        .get(format!("{}/api/designs", base(&server)))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert_eq!(list[0]["id"], ID);
    assert_eq!(list[0]["name"], "Edited (§V-C)");
    assert_eq!(
        format!("\"{}\"", list[0]["revision"].as_str().unwrap()),
        rev2
    );

    // Deleting needs the current revision too.
    let stale = http
        .delete(&url)
        .header("If-Match", &rev1)
        .send()
        .await
        .unwrap();
    assert_eq!(stale.status(), StatusCode::PRECONDITION_FAILED);
    let deleted = http
        .delete(&url)
        .header("If-Match", &rev2)
        .send()
        .await
        .unwrap();
    assert_eq!(deleted.status(), StatusCode::NO_CONTENT);
    assert_eq!(
        http.get(&url).send().await.unwrap().status(),
        StatusCode::NOT_FOUND
    );
    server.stop().await.unwrap();
}

#[tokio::test]
async fn plans_exports_and_the_editor_page() {
    let dir = folder(&[(ID, MUNTER)]).unwrap();
    let server = Server::start(options(dir.path())).await.unwrap();
    let api = format!("{}/api", base(&server));
    let http = Client::new();

    let plan: Value = http
        .get(format!("{api}/designs/{ID}/plan"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert!(plan["links"][0]["catenary"]["sag"].as_f64().unwrap() > 0.0);
    assert!(plan["feasibility"]["ok"].is_boolean());

    let posted = http
        .post(format!("{api}/plan"))
        .body(MUNTER)
        .send()
        .await
        .unwrap();
    assert_eq!(posted.status(), StatusCode::OK);
    let posted: Value = posted.json().await.unwrap();
    assert_eq!(posted["links"], plan["links"]);

    let zip = http
        .get(format!("{api}/designs/{ID}/export?format=csv"))
        .send()
        .await
        .unwrap();
    assert_eq!(zip.status(), StatusCode::OK);
    assert_eq!(zip.headers()["content-type"], "application/zip");
    let bytes = zip.bytes().await.unwrap();
    // A zip (streamed as it is written) whose one file is the export the library makes.
    assert_eq!(&bytes[..4], b"PK\x03\x04");
    let mut archive = zip::ZipArchive::new(std::io::Cursor::new(bytes.to_vec())).unwrap();
    assert_eq!(archive.len(), 1);
    let mut text = String::new();
    std::io::Read::read_to_string(&mut archive.by_name("q1.csv").unwrap(), &mut text).unwrap();
    let design = flyknot::Design::from_json(MUNTER).unwrap();
    let options = flyknot::output::export::Options {
        format: flyknot::output::export::Format::Csv,
        ..Default::default()
    };
    let files = flyknot::output::export::files(&flyknot::plan(&design).unwrap(), &options).unwrap();
    assert_eq!(text, files[0].text);

    let knots: Value = http
        .get(format!("{api}/knots"))
        .send()
        .await
        .unwrap()
        .json()
        .await
        .unwrap();
    assert!(knots.as_array().unwrap().len() > 3);

    let page = http.get(base(&server)).send().await.unwrap();
    assert_eq!(page.status(), StatusCode::OK);
    assert!(page.text().await.unwrap().contains("/api/designs"));
    server.stop().await.unwrap();
}

#[tokio::test]
async fn every_bad_input_gets_its_status() {
    let dir = folder(&[(ID, MUNTER)]).unwrap();
    let server = Server::start(Options {
        limits: Limits {
            body_bytes: 64 << 10,
            ..Limits::default()
        },
        ..options(dir.path())
    })
    .await
    .unwrap();
    let api = format!("{}/api", base(&server));
    let http = Client::new();
    let put = |id: &str, body: String| http.put(format!("{api}/designs/{id}")).body(body).send();

    let (status, err) = error_code(put("new", "{ not json".into()).await.unwrap()).await;
    assert_eq!(
        (status, err["code"].as_str()),
        (StatusCode::BAD_REQUEST, Some("malformed"))
    );

    let invalid = MUNTER.replace("\"bar\": \"b1\"", "\"bar\": \"nope\"");
    let (status, err) = error_code(put("new", invalid.clone()).await.unwrap()).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    assert_eq!(err["path"], "knots[1].bar");
    assert!(err["message"].as_str().unwrap().contains("unknown bar"));
    let (status, _) = refusal(http.post(format!("{api}/plan")).body(invalid)).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);

    let huge = format!("{{\"name\": \"{}\"}}", "x".repeat(100 << 10));
    let (status, err) = error_code(put("new", huge).await.unwrap()).await;
    assert_eq!(
        (status, err["code"].as_str()),
        (StatusCode::PAYLOAD_TOO_LARGE, Some("too-large"))
    );

    for path in [
        "designs/unknown",
        "designs/unknown/plan",
        "designs/unknown/export",
        "designs/unknown/live",
        "designs/unknown/recording.rrd",
        "nothing-here",
    ] {
        let (status, err) = refusal(http.get(format!("{api}/{path}"))).await;
        assert_eq!(status, StatusCode::NOT_FOUND, "{path}: {err}");
    }

    // Ids that try to leave the folder, or are not ids, are refused before any file access.
    for id in [
        "..%2F..%2Fetc%2Fpasswd",
        "%2E%2E%2Fx",
        ".history",
        "Upper",
        "a.json",
        "-x",
        "a%00b",
        &"a".repeat(65),
    ] {
        let (status, err) = refusal(http.get(format!("{api}/designs/{id}"))).await;
        assert_eq!(
            (status, err["code"].as_str()),
            (StatusCode::BAD_REQUEST, Some("invalid-id")),
            "{id}"
        );
        let r = http
            .put(format!("{api}/designs/{id}"))
            .body(MUNTER)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), StatusCode::BAD_REQUEST, "{id}");
    }
    // Raw dot segments, as a client that does not normalise them sends them.
    for path in [
        "/api/designs/../../etc/passwd",
        "/api/designs/%2e%2e/plan",
        "/../Cargo.toml",
    ] {
        let status = raw_get(server.addr(), path).await;
        assert!(status == "400" || status == "404", "{path}: {status}");
    }
    let mut names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [".history", "munter-hitch-experiment.json"],
        "nothing else was written"
    );

    let (status, _) = refusal(http.get(format!("{api}/designs/{ID}/export?format=pdf"))).await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    let (status, _) = refusal(http.get(format!("{api}/designs/{ID}/export?rate=-1"))).await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    for (query, name) in [
        ("format=poly", &b"q1.poly.csv"[..]),
        ("format=json&frame=ned", &b"q1.json"[..]),
    ] {
        let zip = http
            .get(format!("{api}/designs/{ID}/export?{query}"))
            .send()
            .await
            .unwrap();
        assert_eq!(zip.status(), StatusCode::OK, "{query}");
        let bytes = zip.bytes().await.unwrap();
        assert_eq!(&bytes[..4], b"PK\x03\x04");
        assert!(bytes.windows(name.len()).any(|w| w == name), "{query}");
    }
    let (status, _) = refusal(http.get(format!("{api}/designs/{ID}/export?frame=ecef"))).await;
    assert_eq!(status, StatusCode::BAD_REQUEST);
    let rrd = http
        .get(format!("{api}/designs/{ID}/recording.rrd"))
        .send()
        .await
        .unwrap();
    assert_eq!(rrd.status(), StatusCode::OK);
    // An .rrd file starts with Rerun's magic bytes.
    assert_eq!(&rrd.bytes().await.unwrap()[..4], b"RRF2");
    let (status, _) = refusal(http.get(format!("{api}/designs/{ID}/live"))).await;
    assert_eq!(
        status,
        StatusCode::BAD_REQUEST,
        "live without a WebSocket upgrade"
    );

    // A design broken by hand is reported, not planned.
    std::fs::write(dir.path().join("broken.json"), "{\"format\": 3}").unwrap();
    let (status, _) = refusal(http.get(format!("{api}/designs/broken/plan"))).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    server.stop().await.unwrap();
}

#[tokio::test]
async fn a_token_guards_the_api_and_is_required_off_loopback() {
    let dir = folder(&[(ID, MUNTER)]).unwrap();
    let refused = Server::start(Options {
        addr: "0.0.0.0:0".parse().unwrap(),
        ..options(dir.path())
    })
    .await;
    assert!(refused.unwrap_err().to_string().contains("token"));

    let server = Server::start(Options {
        token: Some("s3cret".into()),
        ..options(dir.path())
    })
    .await
    .unwrap();
    let url = format!("{}/api/designs", base(&server));
    let http = Client::new();
    assert_eq!(
        http.get(&url).send().await.unwrap().status(),
        StatusCode::UNAUTHORIZED
    );
    for wrong in ["s3cre", "s3cret!", "S3cret", ""] {
        let r = http.get(&url).bearer_auth(wrong).send().await.unwrap();
        assert_eq!(r.status(), StatusCode::UNAUTHORIZED, "{wrong:?}");
    }
    let ok = http.get(&url).bearer_auth("s3cret").send().await.unwrap();
    assert_eq!(ok.status(), StatusCode::OK);
    let ok = http
        .get(format!("{url}?token=s3cret"))
        .send()
        .await
        .unwrap();
    assert_eq!(ok.status(), StatusCode::OK);
    // The editor's own page needs the token too; opened with ?token= it answers with the
    // cookie the page's later requests (its files, API calls, live socket) carry.
    let page = format!("{}/", base(&server));
    assert_eq!(
        http.get(&page).send().await.unwrap().status(),
        StatusCode::UNAUTHORIZED
    );
    let opened = http
        .get(format!("{page}?token=s3cret"))
        .send()
        .await
        .unwrap();
    assert_eq!(opened.status(), StatusCode::OK);
    let cookie = opened.headers()["set-cookie"].to_str().unwrap().to_owned();
    assert!(
        cookie.contains("HttpOnly") && cookie.contains("SameSite=Strict"),
        "{cookie}"
    );
    assert!(
        !cookie.contains("s3cret"),
        "the cookie carries the token itself: {cookie}"
    );
    let pair = cookie.split(';').next().unwrap().to_owned();
    let with_cookie = http.get(&url).header("Cookie", &pair).send().await.unwrap();
    assert_eq!(with_cookie.status(), StatusCode::OK);
    let forged = http
        .get(&url)
        .header("Cookie", "flyknot_token=00")
        .send()
        .await
        .unwrap();
    assert_eq!(forged.status(), StatusCode::UNAUTHORIZED);
    server.stop().await.unwrap();
}

#[tokio::test]
async fn a_knot_learns_from_measured_errors_and_saves_on_request() {
    let dir = folder(&[(ID, MUNTER)]).unwrap();
    let server = Server::start(options(dir.path())).await.unwrap();
    let http = Client::new();
    let url = format!("{}/api/designs/{ID}/knots/k1/learn", base(&server));

    let answer = http
        .post(&url)
        .body(r#"{"length_error": 0.18, "lateral_error": 0.03}"#)
        .send()
        .await
        .unwrap();
    assert_eq!(answer.status(), StatusCode::OK);
    let outcome: Value = answer.json().await.unwrap();
    let alpha = outcome["alpha_after"].as_array().expect("new alpha");
    assert_eq!(alpha.len(), 3);
    assert!(
        alpha[1].as_f64().unwrap() > 0.0 && alpha[2].as_f64().unwrap() > 0.0,
        "rope forces stay positive"
    );
    let unchanged = std::fs::read_to_string(dir.path().join(format!("{ID}.json"))).unwrap();
    assert_eq!(unchanged, MUNTER, "nothing is saved without write");

    refused(
        http.post(&url)
            .body(r#"{"length_error": 99.0, "lateral_error": 0.0}"#),
        StatusCode::UNPROCESSABLE_ENTITY,
        "learning",
    )
    .await;
    let (status, _) = refusal(
        http.post(format!(
            "{}/api/designs/{ID}/knots/nope/learn",
            base(&server)
        ))
        .body(r#"{"length_error": 0.1, "lateral_error": 0.0}"#),
    )
    .await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);

    let current = etag(
        &http
            .get(format!("{}/api/designs/{ID}", base(&server)))
            .send()
            .await
            .unwrap(),
    );
    let saved = http
        .post(&url)
        .header("If-Match", current.clone())
        .body(r#"{"length_error": 0.18, "lateral_error": 0.03, "write": true}"#)
        .send()
        .await
        .unwrap();
    assert_eq!(saved.status(), StatusCode::OK);
    assert_ne!(etag(&saved), current, "a new revision");
    let text = std::fs::read_to_string(dir.path().join(format!("{ID}.json"))).unwrap();
    let design: Value = serde_json::from_str(&text).unwrap();
    assert!(
        design["knots"][1]["alpha"].is_array() && design["knots"][1]["learning"].is_array(),
        "α and the trial are stored"
    );
}

/// Files in the designs folder that are not regular files are never followed or read: a link
/// (even to a file outside), a folder and a FIFO named like designs are refused with 422 and
/// their kind, left out of the listing, and reported once at start-up; a history folder that
/// is a link is never written through; a file over the body limit is refused, not read.
#[tokio::test]
async fn files_that_are_not_regular_designs_are_never_followed_or_read() {
    let outside = tempfile::tempdir().unwrap();
    let secret = outside.path().join("secret.json");
    std::fs::write(&secret, MUNTER).unwrap();
    let dir = folder(&[(ID, MUNTER)]).unwrap();
    let p = dir.path();
    std::os::unix::fs::symlink(&secret, p.join("evil.json")).unwrap();
    std::fs::create_dir(p.join("folder.json")).unwrap();
    let fifo = std::process::Command::new("mkfifo")
        .arg(p.join("pipe.json"))
        .status()
        .unwrap();
    assert!(fifo.success());
    std::fs::write(p.join("huge.json"), " ".repeat(5000) + MUNTER).unwrap();
    // The history folder of one design is a link to the outside folder.
    std::fs::create_dir_all(p.join(".history")).unwrap();
    std::os::unix::fs::symlink(outside.path(), p.join(".history").join(ID)).unwrap();

    let mut opts = options(p);
    opts.limits = Limits {
        body_bytes: 4000,
        ..Limits::default()
    };
    let server = Server::start(opts).await.unwrap();
    let http = Client::new();
    let api = format!("{}/api/designs", base(&server));
    for (id, kind) in [
        ("evil", "a symbolic link"),
        ("folder", "a folder"),
        ("pipe", "a FIFO"),
    ] {
        let (status, err) = refusal(http.get(format!("{api}/{id}"))).await;
        assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{id}: {err}");
        assert_eq!(err["code"], "not-a-file", "{id}: {err}");
        let message = err["message"].as_str().unwrap();
        assert!(message.contains(kind), "{id}: {message}");
        assert!(
            !message.contains(&*p.to_string_lossy()),
            "no server path: {message}"
        );
    }
    refused(
        http.get(format!("{api}/huge")),
        StatusCode::UNPROCESSABLE_ENTITY,
        "file-too-large",
    )
    .await;
    let listed: Value = http.get(&api).send().await.unwrap().json().await.unwrap();
    let ids: Vec<&str> = listed
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|d| d["id"].as_str())
        .collect();
    assert!(
        !ids.contains(&"evil") && !ids.contains(&"folder") && !ids.contains(&"pipe"),
        "{ids:?}"
    );
    // A save that would keep the old revision through the linked history folder is refused,
    // and nothing is written outside.
    let current = http.get(format!("{api}/{ID}")).send().await.unwrap();
    let tag = etag(&current);
    let (status, _) = refusal(
        http.put(format!("{api}/{ID}"))
            .header("If-Match", tag)
            .body(MUNTER.replace("Munter hitch experiment", "Edited")),
    )
    .await;
    assert_eq!(status, StatusCode::INTERNAL_SERVER_ERROR);
    let outside_files: Vec<_> = std::fs::read_dir(outside.path()).unwrap().collect();
    assert_eq!(outside_files.len(), 1, "only the secret: {outside_files:?}");
    assert_eq!(
        std::fs::read_to_string(p.join(format!("{ID}.json"))).unwrap(),
        MUNTER
    );
    server.stop().await.unwrap();
}

/// Smaller holes: a design as a JSON array, a weak If-Match tag, a method a route does not
/// answer: each a JSON error with its status, and nothing changes.
#[tokio::test]
async fn arrays_weak_tags_and_wrong_methods_are_refused_as_json() {
    let dir = folder(&[(ID, MUNTER)]).unwrap();
    let server = Server::start(options(dir.path())).await.unwrap();
    let http = Client::new();
    let url = format!("{}/api/designs/{ID}", base(&server));
    let design: Value = serde_json::from_str(MUNTER).unwrap();
    let positional: Vec<Value> = design.as_object().unwrap().values().cloned().collect();
    refused(
        http.post(format!("{}/api/plan", base(&server)))
            .body(serde_json::to_string(&positional).unwrap()),
        StatusCode::UNPROCESSABLE_ENTITY,
        "invalid-design",
    )
    .await;
    let tag = etag(&http.get(&url).send().await.unwrap());
    refused(
        http.put(&url)
            .header("If-Match", format!("W/{tag}"))
            .body(MUNTER.replace("Munter hitch experiment", "Edited")),
        StatusCode::PRECONDITION_FAILED,
        "stale-revision",
    )
    .await;
    let (status, err) = refusal(http.patch(&url)).await;
    assert_eq!(status, StatusCode::METHOD_NOT_ALLOWED);
    assert_eq!(err["code"], "method-not-allowed", "{err}");
    assert_eq!(
        std::fs::read_to_string(dir.path().join(format!("{ID}.json"))).unwrap(),
        MUNTER
    );
    server.stop().await.unwrap();
}

/// DNS rebinding and cross-site pages: a Host that is not the server's gets 421, an Origin that
/// is not its own (or given with `--allow-origin`) 403, on the API, the editor and the live
/// socket alike; the CLI and curl, which send no Origin, pass.
#[tokio::test]
async fn other_sites_and_other_names_are_refused() {
    let dir = folder(&[(ID, MUNTER)]).unwrap();
    let mut opts = options(dir.path());
    opts.allowed = flyknot_server::serve::Allowed {
        hosts: vec!["flyknot.lan".into()],
        origins: vec!["https://editor.example".into()],
    };
    let server = Server::start(opts).await.unwrap();
    let addr = server.addr();
    let url = format!("{}/api/designs/{ID}", base(&server));
    let http = Client::new();
    let own = format!("http://{addr}");
    assert_eq!(
        http.get(&url).send().await.unwrap().status(),
        StatusCode::OK
    );
    for origin in [own.as_str(), "https://editor.example"] {
        let r = http
            .get(&url)
            .header("Origin", origin)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), StatusCode::OK, "{origin}");
    }
    for origin in ["http://evil.example", "null", "http://127.0.0.1:1"] {
        refused(
            http.put(&url).header("Origin", origin).body(MUNTER),
            StatusCode::FORBIDDEN,
            "cross-origin",
        )
        .await;
    }
    for host in ["attacker.example", "attacker.example:8080"] {
        refused(
            http.get(&url).header("Host", host),
            StatusCode::MISDIRECTED_REQUEST,
            "misdirected",
        )
        .await;
        refused(
            http.get(format!("{}/", base(&server))).header("Host", host),
            StatusCode::MISDIRECTED_REQUEST,
            "misdirected",
        )
        .await;
    }
    for host in [format!("localhost:{}", addr.port()), "flyknot.lan".into()] {
        let r = http.get(&url).header("Host", &host).send().await.unwrap();
        assert_eq!(r.status(), StatusCode::OK, "{host}");
    }
    // The design was not touched by the refused writes.
    let text = http.get(&url).send().await.unwrap().text().await.unwrap();
    assert_eq!(text, MUNTER);
    // A live socket from another site is refused before the upgrade.
    use tokio_tungstenite::tungstenite::client::IntoClientRequest as _;
    let mut request = format!("ws://{addr}/api/designs/{ID}/live")
        .into_client_request()
        .unwrap();
    request
        .headers_mut()
        .insert("Origin", "http://evil.example".parse().unwrap());
    match tokio_tungstenite::connect_async(request).await {
        Err(tokio_tungstenite::tungstenite::Error::Http(r)) => {
            assert_eq!(r.status(), StatusCode::FORBIDDEN)
        }
        other => panic!(
            "a cross-origin socket was not refused: {:?}",
            other.map(|_| ())
        ),
    }
    server.stop().await.unwrap();
}

/// Reads from `tcp` until the server closes it; what it sent, or `None` if it was still open
/// after `within`.
async fn closed_within(
    tcp: &mut tokio::net::TcpStream,
    within: std::time::Duration,
) -> Option<String> {
    use tokio::io::AsyncReadExt as _;
    let mut got = Vec::new();
    let read = tokio::time::timeout(within, async {
        let mut buf = [0u8; 4096];
        loop {
            match tcp.read(&mut buf).await {
                Ok(0) | Err(_) => break,
                Ok(n) => got.extend_from_slice(&buf[..n]),
            }
        }
    })
    .await;
    read.ok()
        .map(|()| String::from_utf8_lossy(&got).into_owned())
}

/// Half-sent headers, an idle kept-alive connection and a stalled body are each cut off at
/// their deadline; beyond the connection cap new connections are closed at once, and a
/// shutdown does not wait on a stalled client past its grace period.
#[tokio::test]
async fn slow_clients_are_cut_off_and_connections_are_capped() {
    use std::time::{Duration, Instant};
    use tokio::io::AsyncWriteExt as _;
    let dir = folder(&[(ID, MUNTER)]).unwrap();
    let mut opts = options(dir.path());
    opts.limits.header_timeout = Duration::from_millis(300);
    opts.limits.body_timeout = Duration::from_millis(300);
    opts.limits.connections = 4;
    opts.limits.shutdown_grace = Duration::from_millis(300);
    let server = Server::start(opts).await.unwrap();
    let addr = server.addr();
    let connect = || tokio::net::TcpStream::connect(addr);

    // Headers never finished: closed after the header timeout, nothing answered.
    let mut tcp = connect().await.unwrap();
    tcp.write_all(b"GET /api/knots HTTP/1.1\r\nHost: 127")
        .await
        .unwrap();
    let start = Instant::now();
    let got = closed_within(&mut tcp, Duration::from_secs(5)).await;
    assert!(got.is_some(), "a half-sent request was kept open");
    assert!(
        start.elapsed() >= Duration::from_millis(250),
        "{:?}",
        start.elapsed()
    );

    // A kept-alive connection answers, then is closed once idle for the header timeout.
    let mut tcp = connect().await.unwrap();
    let request = format!("GET /api/knots HTTP/1.1\r\nHost: {addr}\r\n\r\n");
    tcp.write_all(request.as_bytes()).await.unwrap();
    let got = closed_within(&mut tcp, Duration::from_secs(5))
        .await
        .expect("closed when idle");
    assert!(got.starts_with("HTTP/1.1 200"), "{got}");

    // A body that stops arriving gets 408 at the body timeout.
    let mut tcp = connect().await.unwrap();
    let head = format!(
        "PUT /api/designs/{ID} HTTP/1.1\r\nHost: {addr}\r\nContent-Length: 1000\r\nConnection: close\r\n\r\n{{\"format\""
    );
    tcp.write_all(head.as_bytes()).await.unwrap();
    let got = closed_within(&mut tcp, Duration::from_secs(5))
        .await
        .expect("answered");
    assert!(got.starts_with("HTTP/1.1 408"), "{got}");
    assert!(got.contains("body-timeout"), "{got}");

    // Four connections are the cap: a fifth is closed at once, and a place frees when one
    // of the four goes.
    let mut held = Vec::new();
    for _ in 0..4 {
        held.push(connect().await.unwrap());
    }
    tokio::time::sleep(Duration::from_millis(50)).await;
    let mut fifth = connect().await.unwrap();
    let got = closed_within(&mut fifth, Duration::from_millis(200)).await;
    assert_eq!(got.as_deref(), Some(""), "the fifth connection was served");
    held.pop();
    tokio::time::sleep(Duration::from_millis(50)).await;
    let mut again = connect().await.unwrap();
    again.write_all(request.as_bytes()).await.unwrap();
    let got = closed_within(&mut again, Duration::from_secs(5))
        .await
        .expect("served");
    assert!(got.starts_with("HTTP/1.1 200"), "{got}");
    drop(held);

    // A client stalled in its body does not hold the shutdown past the grace period.
    let mut stalled = connect().await.unwrap();
    stalled.write_all(head.as_bytes()).await.unwrap();
    tokio::time::sleep(Duration::from_millis(50)).await;
    let start = Instant::now();
    server.stop().await.unwrap();
    assert!(
        start.elapsed() < Duration::from_secs(3),
        "{:?}",
        start.elapsed()
    );
    // Nothing was saved from the refused bodies.
    assert_eq!(
        std::fs::read_to_string(dir.path().join(format!("{ID}.json"))).unwrap(),
        MUNTER
    );
}

/// An export of more rows than the limit is refused as 422 naming the rate, before anything is
/// sampled; the same plan at the default rate exports.
#[tokio::test]
async fn an_export_too_large_is_refused_naming_the_rate() {
    let mut design: Value = serde_json::from_str(MUNTER).unwrap();
    design["vehicles"][0]["speed_max"] = serde_json::json!(0.05);
    let dir = folder(&[(ID, &design.to_string())]).unwrap();
    let server = Server::start(options(dir.path())).await.unwrap();
    let url = format!("{}/api/designs/{ID}/export", base(&server));
    let http = Client::new();
    let (status, err) = refusal(http.get(format!("{url}?rate=10000"))).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{err}");
    assert_eq!(err["code"], "export-too-large");
    let message = err["message"].as_str().unwrap();
    assert!(message.starts_with("rate: 10000 Hz"), "{message}");
    assert!(message.contains("2000000"), "{message}");
    let ok = http.get(&url).send().await.unwrap();
    assert_eq!(ok.status(), StatusCode::OK);
    server.stop().await.unwrap();
}

/// Identical plan requests for one revision share one computation, and all get its answer.
#[tokio::test]
async fn concurrent_plan_requests_share_one_computation() {
    let dir = folder(&[(ID, &grid_text(200))]).unwrap();
    let server = Server::start(options(dir.path())).await.unwrap();
    let url = format!("{}/api/designs/{ID}/plan", base(&server));
    let http = Client::new();
    let answers = futures_util::future::join_all(
        (0..10).map(|_| async { http.get(&url).send().await.unwrap().text().await.unwrap() }),
    )
    .await;
    assert!(
        answers
            .iter()
            .all(|a| a == &answers[0] && a.contains("\"feasibility\""))
    );
    assert_eq!(server.plans_computed(), 1);
    // A later request is a cache hit.
    http.get(&url).send().await.unwrap();
    assert_eq!(server.plans_computed(), 1);
    server.stop().await.unwrap();
}

/// `GET /api/designs/{id}/simulation`: the rope simulation of the current revision (as
/// `flyknot simulate --json`), shared by concurrent requests and kept per revision; a request
/// for a newer revision stops the run of the older one, which answers 409 `superseded`.
#[tokio::test]
async fn simulations_are_kept_by_revision_and_a_newer_revision_stops_an_older_run() {
    let dir = folder(&[(ID, MUNTER)]).unwrap();
    let server = Server::start(options(dir.path())).await.unwrap();
    let url = format!("{}/api/designs/{ID}", base(&server));
    let http = Client::new();
    let rev1 = etag(&http.get(&url).send().await.unwrap());

    // The first run of revision 1, then an edit saved while it runs, then its simulation.
    let older = tokio::spawn({
        let (http, url) = (http.clone(), url.clone());
        async move { http.get(format!("{url}/simulation")).send().await.unwrap() }
    });
    tokio::time::sleep(std::time::Duration::from_millis(300)).await;
    let edited = MUNTER.replace("Munter hitch experiment", "Edited");
    let saved = http
        .put(&url)
        .header("If-Match", &rev1)
        .body(edited)
        .send()
        .await
        .unwrap();
    assert_eq!(saved.status(), StatusCode::OK);
    let rev2 = etag(&saved);
    let newer = futures_util::future::join_all(
        (0..2).map(|_| async { http.get(format!("{url}/simulation")).send().await.unwrap() }),
    );
    let (older, newer) = tokio::join!(older, newer);
    let (status, err) = error_code(older.unwrap()).await;
    assert_eq!(
        (status, err["code"].as_str()),
        (StatusCode::CONFLICT, Some("superseded"))
    );
    let mut texts = Vec::new();
    for answer in newer {
        assert_eq!(answer.status(), StatusCode::OK);
        assert_eq!(etag(&answer), rev2);
        texts.push(answer.text().await.unwrap());
    }
    assert_eq!(texts[0], texts[1], "concurrent requests share one run");
    let report: Value = serde_json::from_str(&texts[0]).unwrap();
    let link = &report["links"][0];
    let (sag, want) = (
        link["sag_m"].as_f64().unwrap(),
        link["catenary_sag_m"].as_f64().unwrap(),
    );
    let mismatch = report["feasibility"]["violations"]
        .as_array()
        .unwrap()
        .iter()
        .any(|v| v["code"] == "sag-mismatch" && v["link"] == link["id"]);
    assert_eq!(
        (sag - want).abs() > 0.05 * want,
        mismatch,
        "sag {sag} vs {want}"
    );
    assert!(report["ropes"][0]["points"].as_array().unwrap().len() > 100);
    assert!(report.get("frames").is_none());
    // Kept: the same answer again.
    let again = http.get(format!("{url}/simulation")).send().await.unwrap();
    assert_eq!(again.text().await.unwrap(), texts[0]);

    // The editor's view of the same run: the revision, the ropes growing over time and
    // settling on the report's ropes, the same outcomes.
    let answer = http
        .get(format!("{url}/simulation/view"))
        .send()
        .await
        .unwrap();
    assert_eq!(answer.status(), StatusCode::OK);
    assert_eq!(etag(&answer), rev2);
    let bytes = answer.bytes().await.unwrap();
    let view: SimulatedView = flyknot::output::wire::decode(&bytes).unwrap();
    assert_eq!(format!("\"{}\"", view.revision), rev2);
    assert!(view.frames.len() > 100, "{} frames", view.frames.len());
    assert!(view.frames.windows(2).all(|w| w[0].t <= w[1].t));
    let settled = view.frames.last().unwrap();
    let points = report["ropes"][0]["points"].as_array().unwrap();
    let drawn = &settled.ropes[0];
    assert!(drawn.len() / 3 <= MAX_VIEW_POINTS + 1);
    for (got, want) in [
        (&drawn[..3], &points[0]),
        (&drawn[drawn.len() - 3..], &points[points.len() - 1]),
    ] {
        for (g, w) in got.iter().zip(want.as_array().unwrap()) {
            assert!((f64::from(*g) - w.as_f64().unwrap()).abs() < 1e-5);
        }
    }
    let formed: Vec<bool> = report["knots"]
        .as_array()
        .unwrap()
        .iter()
        .map(|k| k["formed"].as_bool().unwrap())
        .collect();
    assert_eq!(
        view.knots.iter().map(|k| k.formed).collect::<Vec<_>>(),
        formed
    );
    assert_eq!(
        view.violations.len(),
        report["feasibility"]["violations"]
            .as_array()
            .unwrap()
            .len()
    );

    // A design broken by hand is reported, not simulated.
    std::fs::write(dir.path().join("broken.json"), "{\"format\": 3}").unwrap();
    let (status, _) =
        refusal(http.get(format!("{}/api/designs/broken/simulation", base(&server)))).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    server.stop().await.unwrap();
}
