//! What the station answers: the page and its assets, the hub's
//! snapshots as JSON, the live feed, and operator commands on
//! `POST /api/command`, with every check a command passes (the origin,
//! the token, the body, the drone, the nonce, the night still running,
//! room in the order queue).
//!
//! Refusals answer with a status and a sentence saying what was wrong;
//! nothing refused reaches the driver. Refusals are recorded one by one
//! up to a rate and counted beyond it ([`crate::limits::Refusals`]), so
//! a flood cannot push the night out of the timeline or fill the disk.
//! It never decides anything about the mission.

use crate::auth::{NonceError, NonceGuard, Tokens};
use crate::command::{MAX_BODY_BYTES, Order, parse_body};
use crate::hub::{Hub, wall_ms};
use crate::limits::{Refusal, RefusalSummary, Refusals, Viewers};
use crate::live::{LiveTimes, viewer};
use crate::policy::HostPolicy;
use axum::Router;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::ws::WebSocketUpgrade;
use axum::extract::{ConnectInfo, DefaultBodyLimit, Path, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use serde_json::json;
use std::io::Write;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, mpsc};

/// The state every request handler shares.
pub struct App {
    pub(crate) hub: Arc<Hub>,
    pub(crate) tokens: Tokens,
    pub(crate) nonces: Mutex<NonceGuard>,
    pub(crate) orders: Mutex<mpsc::SyncSender<Order>>,
    /// Why commands are no longer taken (the night is over), once it is.
    pub(crate) closed: Mutex<Option<String>>,
    pub(crate) log: Mutex<Option<std::fs::File>>,
    pub(crate) next_id: AtomicU64,
    pub(crate) viewers: Arc<Viewers>,
    pub(crate) refusals: Refusals,
    pub(crate) hosts: HostPolicy,
    pub(crate) live: LiveTimes,
    pub(crate) ws_max_message: usize,
}

const INDEX_HTML: &str = include_str!("../web/index.html");
const APP_JS: &str = include_str!("../web/app.js");
const APP_CSS: &str = include_str!("../web/app.css");
const LEAFLET_JS: &str = include_str!("../web/vendor/leaflet/leaflet.js");
const LEAFLET_CSS: &str = include_str!("../web/vendor/leaflet/leaflet.css");

fn asset(body: &'static str, content_type: &'static str) -> Response {
    (
        [
            (header::CONTENT_TYPE, content_type),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        body,
    )
        .into_response()
}

fn json_text(body: Option<Arc<str>>) -> Response {
    match body {
        Some(b) => ([(header::CONTENT_TYPE, "application/json")], b.to_string()).into_response(),
        None => refuse(StatusCode::NOT_FOUND, "nothing published yet"),
    }
}

/// An answer with a status and a sentence.
pub fn refuse(status: StatusCode, why: &str) -> Response {
    (status, axum::Json(json!({ "error": why }))).into_response()
}

/// The station's routes over `app`.
pub fn router(app: Arc<App>) -> Router {
    Router::new()
        .route(
            "/",
            get(|| async { asset(INDEX_HTML, "text/html; charset=utf-8") }),
        )
        .route(
            "/app.js",
            get(|| async { asset(APP_JS, "text/javascript; charset=utf-8") }),
        )
        .route(
            "/app.css",
            get(|| async { asset(APP_CSS, "text/css; charset=utf-8") }),
        )
        .route(
            "/vendor/leaflet/leaflet.js",
            get(|| async { asset(LEAFLET_JS, "text/javascript; charset=utf-8") }),
        )
        .route(
            "/vendor/leaflet/leaflet.css",
            get(|| async { asset(LEAFLET_CSS, "text/css; charset=utf-8") }),
        )
        .route(
            "/api/setup",
            get(|State(a): State<Arc<App>>| async move { json_text(a.hub.setup()) }),
        )
        .route(
            "/api/state",
            get(|State(a): State<Arc<App>>| async move { json_text(a.hub.latest_state()) }),
        )
        .route(
            "/api/timeline",
            get(|State(a): State<Arc<App>>| async move {
                let lines: Vec<String> = a.hub.timeline().iter().map(|l| l.to_string()).collect();
                (
                    [(header::CONTENT_TYPE, "application/x-ndjson")],
                    lines.join("\n"),
                )
                    .into_response()
            }),
        )
        .route("/api/frame", get(frame))
        .route("/api/report/{name}", get(report_file))
        .route("/api/live", get(live))
        .route("/api/command", post(command))
        .layer(DefaultBodyLimit::max(MAX_BODY_BYTES))
        .with_state(app)
}

async fn frame(State(a): State<Arc<App>>) -> Response {
    match a.hub.frame() {
        Some(f) => (
            [
                (header::CONTENT_TYPE, f.content_type),
                (header::CACHE_CONTROL, "no-store"),
            ],
            f.bytes.as_ref().clone(),
        )
            .into_response(),
        None => refuse(StatusCode::NOT_FOUND, "no camera frame yet"),
    }
}

async fn report_file(State(a): State<Arc<App>>, Path(name): Path<String>) -> Response {
    match a.hub.report_file(&name) {
        Some(f) => (
            [(header::CONTENT_TYPE, f.content_type)],
            f.bytes.as_ref().clone(),
        )
            .into_response(),
        None => refuse(StatusCode::NOT_FOUND, "no such report file"),
    }
}

async fn live(
    ws: WebSocketUpgrade,
    State(a): State<Arc<App>>,
    ConnectInfo(peer): ConnectInfo<SocketAddr>,
) -> Response {
    let slot = match a.viewers.admit(peer.ip()) {
        Ok(s) => s,
        Err(why) => return refuse(StatusCode::SERVICE_UNAVAILABLE, &why),
    };
    let (hub, times) = (a.hub.clone(), a.live);
    ws.max_message_size(a.ws_max_message)
        .max_frame_size(a.ws_max_message)
        .read_buffer_size(a.ws_max_message.max(4096))
        .write_buffer_size(0)
        .on_upgrade(move |socket| viewer(socket, slot, hub, times))
}

impl App {
    /// Logs a command, accepted or not, and shows it in the timeline.
    fn record(&self, line: serde_json::Value) {
        if let Ok(mut f) = self.log.lock()
            && let Some(file) = f.as_mut()
        {
            let _ = writeln!(file, "{line}").and_then(|()| file.flush());
        }
        self.hub.publish_line("command", line);
    }

    /// Records the summary of a refusal window that ended, if any.
    pub(crate) fn roll_refusals(&self, now_ms: u64) {
        if let Some(s) = self.refusals.roll(now_ms) {
            self.record(summary_line(&s, now_ms));
        }
    }

    /// Refuses commands from now on, saying why.
    pub(crate) fn close_orders(&self, why: &str) {
        if let Ok(mut c) = self.closed.lock() {
            *c = Some(why.to_string());
        }
    }

    /// Takes commands again.
    pub(crate) fn open_orders(&self) {
        if let Ok(mut c) = self.closed.lock() {
            *c = None;
        }
    }
}

fn summary_line(s: &RefusalSummary, now_ms: u64) -> serde_json::Value {
    let by_status: serde_json::Map<String, serde_json::Value> = s
        .by_status
        .iter()
        .map(|(k, v)| (k.to_string(), json!(v)))
        .collect();
    let by_peer: Vec<serde_json::Value> = s
        .by_peer
        .iter()
        .map(|(ip, n)| json!({ "from": ip.to_string(), "refused": n }))
        .collect();
    json!({
        "wall_ms": now_ms, "from": "station", "command": null,
        "outcome": format!(
            "{} more refused request(s) since wall {} ms, counted and not listed one by one",
            s.unrecorded, s.from_ms
        ),
        "refused_unlisted": s.unrecorded, "by_status": by_status, "by_peer": by_peer,
    })
}

async fn command(
    State(a): State<Arc<App>>,
    ConnectInfo(peer): ConnectInfo<SocketAddr>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Response {
    let agent = headers
        .get(header::USER_AGENT)
        .and_then(|v: &HeaderValue| v.to_str().ok())
        .unwrap_or("")
        .chars()
        .take(120)
        .collect::<String>();
    let id = a.next_id.fetch_add(1, Ordering::SeqCst);
    let refused = |status: StatusCode, why: String, what: serde_json::Value| -> Response {
        if a.refusals.note(peer.ip(), status.as_u16()) == Refusal::Record {
            a.record(json!({
                "id": id, "wall_ms": wall_ms(), "from": peer.to_string(), "agent": agent,
                "command": what, "outcome": format!("refused ({}): {why}", status.as_u16()),
            }));
        }
        refuse(status, &why)
    };
    let offered = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "));
    let who = offered.and_then(|t| a.tokens.who(t));
    if who.is_none() && a.refusals.throttled(peer.ip()) {
        return refused(
            StatusCode::TOO_MANY_REQUESTS,
            format!(
                "too many refused requests from {}; wait a few seconds",
                peer.ip()
            ),
            json!(null),
        );
    }
    if let Err((status, why)) = a.hosts.check(&headers, true) {
        let status = StatusCode::from_u16(status).unwrap_or(StatusCode::FORBIDDEN);
        return refused(status, why, json!(null));
    }
    let who = match (offered, who) {
        (None, _) => {
            return refused(
                StatusCode::UNAUTHORIZED,
                "no token: send `Authorization: Bearer TOKEN`".into(),
                json!(null),
            );
        }
        (Some(_), None) => {
            return refused(StatusCode::UNAUTHORIZED, "wrong token".into(), json!(null));
        }
        (Some(_), Some(name)) => name.to_string(),
    };
    let body = match body {
        Ok(b) => b,
        Err(e) => {
            return refused(
                e.status(),
                format!("the body could not be read (at most {MAX_BODY_BYTES} bytes): {e}"),
                json!(null),
            );
        }
    };
    let body = match parse_body(&body) {
        Ok(b) => b,
        Err(why) => return refused(StatusCode::BAD_REQUEST, why, json!(null)),
    };
    let what = json!({ "drone": body.drone, "request": body.request });
    let drones = a.hub.drones();
    if body.drone == 0 || body.drone > drones {
        return refused(
            StatusCode::BAD_REQUEST,
            format!("no drone {}: drones are 1..={drones}", body.drone),
            what,
        );
    }
    // A handler that panicked mid-check leaves a set of seen nonces
    // behind: still the right one to check against.
    let nonce_ok = a
        .nonces
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .check(&body.nonce);
    match nonce_ok {
        Ok(()) => {}
        Err(e @ NonceError::Malformed) => {
            return refused(StatusCode::BAD_REQUEST, e.to_string(), what);
        }
        Err(e @ NonceError::Replayed) => return refused(StatusCode::CONFLICT, e.to_string(), what),
    }
    if let Some(why) = a.closed.lock().ok().and_then(|c| c.clone()) {
        return refused(StatusCode::SERVICE_UNAVAILABLE, why, what);
    }
    let from = match &body.operator {
        Some(op) if op != &who => format!("{who} at {peer} (says {op:?})"),
        _ => format!("{who} at {peer}"),
    };
    let order = Order {
        id,
        drone: body.drone,
        request: body.request,
        from: from.clone(),
    };
    let sent = match a.orders.lock() {
        Ok(tx) => tx.try_send(order),
        Err(_) => Err(mpsc::TrySendError::Disconnected(order)),
    };
    match sent {
        Ok(()) => {}
        Err(mpsc::TrySendError::Full(_)) => {
            return refused(
                StatusCode::SERVICE_UNAVAILABLE,
                "the mission has not yet taken the orders before this one; try again in a moment"
                    .into(),
                what,
            );
        }
        Err(mpsc::TrySendError::Disconnected(_)) => {
            return refused(
                StatusCode::SERVICE_UNAVAILABLE,
                "the mission is not running (its driver ended)".into(),
                what,
            );
        }
    }
    a.record(json!({
        "id": id, "wall_ms": wall_ms(), "from": from, "agent": agent,
        "command": what, "outcome": "accepted",
    }));
    (
        StatusCode::ACCEPTED,
        axum::Json(json!({ "accepted": id, "drone": body.drone, "request": body.request })),
    )
        .into_response()
}
