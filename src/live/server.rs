//! The page server of `hgb train --serve` (a running run: pushed updates, edits, pause) and
//! of `hgb serve` (a finished run's snapshots): axum over a tokio runtime of its own, one
//! worker thread beside the training.
//!
//! Nobody else gets in: the server listens on a loopback address unless told
//! `--serve-allow-remote`, and every request must carry the random token of the printed
//! URL (`?token=...`, or the `X-HGB-Token` header): without it, 403. Request bodies are
//! limited to [`BODY_LIMIT`] bytes (413); an edit that does not parse is refused with 400, one
//! naming what is not there with 404, one that cannot be made with 422, and one after the
//! run ended with 409; the run goes on unaffected. Every answer says `Referrer-Policy:
//! no-referrer`, `Cache-Control: no-store` and `X-Content-Type-Options: nosniff`; a page comes
//! with the Content-Security-Policy that lets only its own script and style run (their nonce)
//! and only ask the server that served it, the rest with one that lets nothing run.

use std::net::SocketAddr;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::Router;
use axum::body::Bytes;
use axum::extract::{Request, State};
use axum::http::{HeaderValue, StatusCode, header};
use axum::middleware::{self, Next};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use serde::Serialize;
use tokio_stream::StreamExt;
use tokio_stream::wrappers::WatchStream;

use crate::error::{Error, Result};
use crate::live::state::{EditRequest, Live, Refusal};
use crate::live::view::{Frame, PageHtml};
use crate::picture::env::EnvPicture;

/// The address `--serve` listens on when given none: loopback, a free port.
pub const DEFAULT_ADDR: &str = "127.0.0.1:0";

/// The largest request body taken, in bytes: an edit is a few dozen.
pub const BODY_LIMIT: usize = 4096;

/// Where to listen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Listen {
    pub addr: SocketAddr,
    /// Allow an address other than a loopback one.
    pub allow_remote: bool,
}

impl Listen {
    /// Refuses an address that is not a loopback one unless `allow_remote`.
    pub fn check(&self) -> Result<()> {
        if self.addr.ip().is_loopback() || self.allow_remote {
            return Ok(());
        }
        Err(Error::Serve {
            addr: self.addr.to_string(),
            reason: "not a loopback address: anyone who can reach it could watch the run; \
                     pass --serve-allow-remote to allow it (the token still guards every request)"
                .into(),
            source: None,
        })
    }
}

/// A running server; stops when dropped.
pub struct Server {
    url: String,
    runtime: Option<tokio::runtime::Runtime>,
    /// Tells the server to stop accepting and to finish its connections.
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    /// The serving task, done once its connections are.
    serving: Option<tokio::task::JoinHandle<()>>,
}

impl Server {
    /// The page's address, with its token.
    pub fn url(&self) -> &str {
        &self.url
    }
}

/// How long a stopping server lets its connections write what they were sent: a page that
/// reads slowly still gets its stream's last update, which a page's stream yields before
/// the run counts the page as gone.
const FLUSH_PATIENCE: Duration = Duration::from_secs(5);

impl Drop for Server {
    fn drop(&mut self) {
        if let Some(stop) = self.stop.take() {
            stop.send(()).ok();
        }
        if let Some(rt) = self.runtime.take() {
            if let Some(serving) = self.serving.take() {
                // shutting the runtime down drops its tasks at once, unwritten bytes and all
                let _ = rt.block_on(async { tokio::time::timeout(FLUSH_PATIENCE, serving).await });
            }
            rt.shutdown_timeout(Duration::from_secs(1));
        }
    }
}

/// A fresh token: 128 bits from the thread's cryptographic generator, seeded by the OS.
fn new_token() -> String {
    format!("{:032x}", rand::random::<u128>())
}

/// Whether `a` and `b` are equal, in a time that does not depend on where they differ.
fn same_token(a: &str, b: &str) -> bool {
    a.len() == b.len()
        && a.bytes()
            .zip(b.bytes())
            .fold(0, |acc, (x, y)| acc | (x ^ y))
            == 0
}

/// The headers of every answer, the pages' and the API's, refusals included: no referrer (the
/// token is in the URL), nothing cached, no content sniffing, and, unless the answer is a page
/// with its own, a policy that lets nothing run.
async fn headers(request: Request, next: Next) -> Response {
    let mut response = next.run(request).await;
    let h = response.headers_mut();
    h.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    );
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    h.entry(header::CONTENT_SECURITY_POLICY)
        .or_insert(HeaderValue::from_static(
            "default-src 'none'; frame-ancestors 'none'",
        ));
    response
}

/// A page with its policy ([`PageHtml::csp`]), which also forbids framing it.
fn page_response(page: &PageHtml) -> Response {
    let policy = format!("{}; frame-ancestors 'none'", page.csp);
    match HeaderValue::from_str(&policy) {
        Ok(policy) => (
            [(header::CONTENT_SECURITY_POLICY, policy)],
            Html(page.html.clone()),
        )
            .into_response(),
        // a nonce is hex: the policy is always a valid header value
        Err(_) => StatusCode::INTERNAL_SERVER_ERROR.into_response(),
    }
}

async fn guard(State(token): State<Arc<str>>, request: Request, next: Next) -> Response {
    let query = request.uri().query().unwrap_or_default();
    let given = query
        .split('&')
        .find_map(|kv| kv.strip_prefix("token="))
        .or_else(|| {
            request
                .headers()
                .get("x-hgb-token")
                .and_then(|v| v.to_str().ok())
        });
    if given.is_some_and(|g| same_token(g, &token)) {
        next.run(request).await
    } else {
        (
            StatusCode::FORBIDDEN,
            "403: this page needs the token of the URL the run printed\n",
        )
            .into_response()
    }
}

/// Binds `listen` (after [`Listen::check`]) and serves `routes`, guarded by a fresh token.
fn start(listen: &Listen, routes: Router) -> Result<Server> {
    listen.check()?;
    let fail = |reason: &str| {
        let reason = reason.to_string();
        move |source| Error::Serve {
            addr: listen.addr.to_string(),
            reason,
            source: Some(source),
        }
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .thread_name("hgb-serve")
        .enable_all()
        .build()
        .map_err(fail("starting the server's runtime"))?;
    let listener = runtime
        .block_on(tokio::net::TcpListener::bind(listen.addr))
        .map_err(fail("binding"))?;
    let addr = listener
        .local_addr()
        .map_err(fail("reading the bound address"))?;
    let token: Arc<str> = new_token().into();
    let url = format!("http://{addr}/?token={token}");
    let app = routes
        .layer(axum::extract::DefaultBodyLimit::max(BODY_LIMIT))
        .layer(middleware::from_fn_with_state(token, guard))
        .layer(middleware::from_fn(headers));
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let serving = runtime.spawn(async move {
        let shutdown = async {
            stopped.await.ok();
        };
        if let Err(e) = axum::serve(listener, app)
            .with_graceful_shutdown(shutdown)
            .await
        {
            tracing::warn!(error = %e, "the page server stopped");
        }
    });
    if !listen.addr.ip().is_loopback() {
        tracing::warn!(%addr, "serving beyond this machine (--serve-allow-remote)");
        eprintln!(
            "warning: serving on {addr}, reachable from other machines; the token in the URL \
             is all that guards the run"
        );
    }
    Ok(Server {
        url,
        runtime: Some(runtime),
        stop: Some(stop),
        serving: Some(serving),
    })
}

/// Serves one fixed page (`hgb serve`).
pub fn page(listen: &Listen, page: PageHtml) -> Result<Server> {
    let page = Arc::new(page);
    start(
        listen,
        Router::new().route("/", get(move || async move { page_response(&page) })),
    )
}

/// The live view's state behind the routes.
struct LiveApp {
    live: Arc<Live>,
    env: EnvPicture,
    page: PageHtml,
    /// The latest picture as JSON, made once for every page.
    frame: Mutex<Option<(u64, Arc<str>)>>,
}

impl LiveApp {
    fn frame_json(
        &self,
        version: u64,
        picture: &crate::picture::snapshot::Snapshot,
    ) -> Option<Arc<str>> {
        let mut cache = self.frame.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((v, json)) = cache.as_ref()
            && *v == version
        {
            return Some(json.clone());
        }
        #[derive(Serialize)]
        struct Versioned {
            version: u64,
            #[serde(flatten)]
            frame: Frame,
        }
        let made = Frame::live(picture, &self.env).and_then(|frame| {
            serde_json::to_string(&Versioned { version, frame })
                .map_err(Error::json_write("a live frame"))
        });
        match made {
            Ok(json) => {
                let json: Arc<str> = json.into();
                *cache = Some((version, json.clone()));
                Some(json)
            }
            Err(e) => {
                tracing::warn!(error = %e, "a live frame could not be drawn");
                None
            }
        }
    }
}

/// Serves the live view of a training run: the page, its pushed updates, edits and pause.
pub fn live(listen: &Listen, run: &Path, env: EnvPicture, live: Arc<Live>) -> Result<Server> {
    let app = Arc::new(LiveApp {
        live,
        page: crate::live::view::live_html(run, &env)?,
        env,
        frame: Mutex::new(None),
    });
    let routes = Router::new()
        .route(
            "/",
            get(|State(app): State<Arc<LiveApp>>| async move { page_response(&app.page) }),
        )
        .route("/events", get(events))
        .route("/edit", post(edit))
        .route("/pause", post(|s| set_paused(s, true)))
        .route("/resume", post(|s| set_paused(s, false)))
        .with_state(app);
    start(listen, routes)
}

/// Server-sent events, one `update` per publication ([`updates`]).
async fn events(
    State(app): State<Arc<LiveApp>>,
) -> Sse<impl tokio_stream::Stream<Item = Result<Event, std::convert::Infallible>>> {
    let stream = updates(app).map(|data| Ok(Event::default().event("update").data(data)));
    Sse::new(stream).keep_alive(KeepAlive::new().interval(Duration::from_secs(15)))
}

/// What one page is sent: at each publication it can take, `{"status", "records", "frame"}`,
/// the records it has not had yet and the latest picture when it is new to the page. A page
/// that reads slowly skips publications, never records: the stream holds no update of its
/// own, only the watch's latest version, so nothing piles up behind a slow page. After the
/// update that says the run ended, the stream ends.
fn updates(app: Arc<LiveApp>) -> impl tokio_stream::Stream<Item = String> {
    let viewer = app.live.viewer();
    let mut seen = 0;
    let mut shown = None;
    WatchStream::new(app.live.subscribe()).map(move |_| {
        let _watching = &viewer;
        let u = app.live.update(seen);
        seen += u.records.len();
        let frame = match &u.frame {
            Some((v, picture)) if shown != Some(*v) => {
                shown = Some(*v);
                app.frame_json(*v, picture)
            }
            _ => None,
        };
        format!(
            r#"{{"status":{},"records":{},"frame":{}}}"#,
            serde_json::to_string(&u.status).unwrap_or_else(|_| "null".into()),
            serde_json::to_string(&u.records).unwrap_or_else(|_| "[]".into()),
            frame.as_deref().unwrap_or("null"),
        )
    })
}

fn json(status: StatusCode, body: serde_json::Value) -> Response {
    (
        status,
        [(header::CONTENT_TYPE, "application/json")],
        format!("{body}\n"),
    )
        .into_response()
}

fn refused(refusal: Refusal) -> Response {
    let status = match refusal {
        Refusal::NotFound(_) => StatusCode::NOT_FOUND,
        Refusal::Invalid(_) => StatusCode::UNPROCESSABLE_ENTITY,
        Refusal::Ended => StatusCode::CONFLICT,
        Refusal::Busy => StatusCode::TOO_MANY_REQUESTS,
    };
    json(status, serde_json::json!({ "error": refusal.to_string() }))
}

async fn edit(State(app): State<Arc<LiveApp>>, body: Bytes) -> Response {
    let request: EditRequest = match serde_json::from_slice(&body) {
        Ok(r) => r,
        Err(e) => {
            return json(
                StatusCode::BAD_REQUEST,
                serde_json::json!({ "error": format!("not an edit request: {e}") }),
            );
        }
    };
    match app.live.queue(&request) {
        Ok(episode) => json(
            StatusCode::ACCEPTED,
            serde_json::json!({ "queued": true, "before_episode": episode }),
        ),
        Err(r) => refused(r),
    }
}

async fn set_paused(State(app): State<Arc<LiveApp>>, paused: bool) -> Response {
    match app.live.set_paused(paused) {
        Ok(status) => json(
            StatusCode::OK,
            serde_json::to_value(status).unwrap_or_default(),
        ),
        Err(r) => refused(r),
    }
}

#[cfg(test)]
mod tests {
    use std::pin::Pin;
    use std::task::{Context, Poll, Waker};

    use super::*;
    use crate::live::state::fixtures::{picture, record};

    #[test]
    fn only_loopback_addresses_unless_allowed() {
        let at = |a: &str, allow_remote| Listen {
            addr: a.parse().unwrap(),
            allow_remote,
        };
        assert!(at("127.0.0.1:0", false).check().is_ok());
        assert!(at("[::1]:8080", false).check().is_ok());
        let err = at("0.0.0.0:8080", false).check().unwrap_err().to_string();
        assert!(err.contains("0.0.0.0:8080"), "{err}");
        assert!(at("0.0.0.0:8080", true).check().is_ok());
    }

    /// Polls `stream` once, with no waker to wake: what it has ready now.
    fn ready<S: tokio_stream::Stream + Unpin>(stream: &mut S) -> Poll<Option<S::Item>> {
        Pin::new(stream).poll_next(&mut Context::from_waker(Waker::noop()))
    }

    fn app(live: &Arc<Live>) -> Arc<LiveApp> {
        Arc::new(LiveApp {
            live: live.clone(),
            env: EnvPicture::named("empty-close").unwrap(),
            page: PageHtml {
                html: String::new(),
                csp: String::new(),
            },
            frame: Mutex::new(None),
        })
    }

    fn update(data: Poll<Option<String>>) -> serde_json::Value {
        match data {
            Poll::Ready(Some(data)) => serde_json::from_str(&data).unwrap(),
            other => panic!("no update ready: {other:?}"),
        }
    }

    #[test]
    fn a_page_that_does_not_read_holds_one_update_however_many_are_published() {
        let live = Live::new(200, 2, true);
        let mut stream = Box::pin(updates(app(&live)));
        live.episode(&record(0), 1, Some(picture()));
        let first = update(ready(&mut stream));
        assert_eq!(first["records"].as_array().unwrap().len(), 1);
        let shown = first["frame"]["version"].clone();
        assert!(ready(&mut stream).is_pending());
        // 100 publications while the page reads nothing: one update waits, the latest, with
        // every record the page has not had and the latest picture only
        for e in 1..=100 {
            live.episode(&record(e), e + 1, Some(picture()));
        }
        let next = update(ready(&mut stream));
        let records: Vec<u64> = next["records"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| r["episode"].as_u64().unwrap())
            .collect();
        assert_eq!(records, (1..=100).collect::<Vec<_>>());
        assert_eq!(next["status"]["episode"], 101);
        assert_eq!(next["frame"]["version"], live.update(0).frame.unwrap().0);
        assert_ne!(next["frame"]["version"], shown);
        assert!(ready(&mut stream).is_pending());
        // the end: one last update that says so, then the stream ends, which lets end() return
        let ending = std::thread::spawn({
            let live = live.clone();
            move || live.end()
        });
        let last = loop {
            match ready(&mut stream) {
                Poll::Pending => std::thread::sleep(Duration::from_millis(1)),
                data => break update(data),
            }
        };
        assert_eq!(last["status"]["ended"], true);
        assert!(last["records"].as_array().unwrap().is_empty());
        assert!(matches!(ready(&mut stream), Poll::Ready(None)));
        drop(stream);
        ending.join().unwrap();
        assert!(!live.watched());
        // a page that comes after the end is sent the end, and its stream ends
        let mut late = Box::pin(updates(app(&live)));
        let all = update(ready(&mut late));
        assert_eq!(all["status"]["ended"], true);
        assert_eq!(all["records"].as_array().unwrap().len(), 101);
        assert!(matches!(ready(&mut late), Poll::Ready(None)));
    }

    #[test]
    fn tokens_are_fresh_and_compared_whole() {
        let (a, b) = (new_token(), new_token());
        assert_eq!(a.len(), 32);
        assert_ne!(a, b);
        assert!(same_token(&a, &a.clone()));
        assert!(!same_token(&a, &b));
        assert!(!same_token(&a, &a[..31]));
        assert!(!same_token(&a, ""));
    }
}
