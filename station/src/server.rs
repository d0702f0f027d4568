//! The HTTP and WebSocket server: the page and its assets, the hub's
//! snapshots as JSON, live updates over `/api/live`, and operator
//! commands on `POST /api/command`.
//!
//! It runs on its own thread with its own Tokio runtime, so a driver's
//! loop (the twin's pacing, `guard fly`'s) stays plain blocking code: it
//! publishes into the [`Hub`] and reads [`Order`]s from a channel.
//! Refusals answer with a status and a sentence saying what was wrong;
//! nothing refused reaches the driver.

use crate::auth::{NonceGuard, Token};
use crate::hub::{Hub, wall_ms};
use axum::Router;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{ConnectInfo, DefaultBodyLimit, Path, State};
use axum::http::{HeaderMap, HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::io::Write;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use tokio::sync::broadcast::error::RecvError;

/// The largest command body accepted, bytes.
pub const MAX_BODY_BYTES: usize = 1024;

/// What an operator can ask from the page.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Request {
    /// Stop patrolling, fly home, land on the dock and stay.
    ReturnHome,
    /// Stop where the current segment ends and hover.
    Pause,
    /// Go on: a paused patrol flies on, a stopped drone may fly again.
    Resume,
}

/// A command that passed every check, for the driver.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Order {
    /// Its number in this station's log.
    pub id: u64,
    /// Which drone, from 1.
    pub drone: usize,
    /// What.
    pub request: Request,
    /// Who sent it: the peer's address and the name it gave.
    pub from: String,
}

/// The body of `POST /api/command`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct CommandBody {
    drone: usize,
    request: Request,
    nonce: String,
    #[serde(default)]
    operator: Option<String>,
}

/// How to run the station.
pub struct StationConfig {
    /// Where to listen (loopback unless the user says otherwise).
    pub listen: SocketAddr,
    /// The operator's token.
    pub token: Token,
    /// Append every command (accepted or refused) here, one JSON a line.
    pub command_log: Option<PathBuf>,
    /// Live clients at most; more are refused (503).
    pub max_clients: usize,
}

/// Why the station did not start.
#[derive(Debug, thiserror::Error)]
pub enum StationError {
    /// The address could not be bound.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address.
        addr: SocketAddr,
        /// Why.
        source: std::io::Error,
    },
    /// The command log could not be opened.
    #[error("cannot write the command log {path}: {source}")]
    CommandLog {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The runtime could not start.
    #[error("cannot start the station's runtime: {0}")]
    Runtime(std::io::Error),
}

struct App {
    hub: Arc<Hub>,
    token: Token,
    nonces: Mutex<NonceGuard>,
    orders: Mutex<mpsc::Sender<Order>>,
    log: Mutex<Option<std::fs::File>>,
    next_id: AtomicU64,
    clients: AtomicUsize,
    max_clients: usize,
}

/// A running station; stops when dropped.
pub struct Station {
    addr: SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Station {
    /// Binds, starts serving `hub`, and gives the channel the operator's
    /// orders arrive on.
    pub fn start(
        cfg: StationConfig,
        hub: Arc<Hub>,
    ) -> Result<(Station, mpsc::Receiver<Order>), StationError> {
        let listener =
            std::net::TcpListener::bind(cfg.listen).map_err(|source| StationError::Bind {
                addr: cfg.listen,
                source,
            })?;
        let addr = listener.local_addr().map_err(|source| StationError::Bind {
            addr: cfg.listen,
            source,
        })?;
        listener
            .set_nonblocking(true)
            .map_err(|source| StationError::Bind { addr, source })?;
        let log = match &cfg.command_log {
            Some(path) => Some(
                std::fs::OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(path)
                    .map_err(|source| StationError::CommandLog {
                        path: path.clone(),
                        source,
                    })?,
            ),
            None => None,
        };
        let (tx, rx) = mpsc::channel();
        let app = Arc::new(App {
            hub,
            token: cfg.token,
            nonces: Mutex::new(NonceGuard::new(100_000)),
            orders: Mutex::new(tx),
            log: Mutex::new(log),
            next_id: AtomicU64::new(1),
            clients: AtomicUsize::new(0),
            max_clients: cfg.max_clients,
        });
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_io()
            .enable_time()
            .thread_name("guard-station")
            .build()
            .map_err(StationError::Runtime)?;
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let thread = std::thread::Builder::new()
            .name("guard-station".into())
            .spawn(move || {
                rt.block_on(async move {
                    let listener = match tokio::net::TcpListener::from_std(listener) {
                        Ok(l) => l,
                        Err(e) => {
                            eprintln!("station: {e}");
                            return;
                        }
                    };
                    let app = router(app).into_make_service_with_connect_info::<SocketAddr>();
                    let served = axum::serve(listener, app).with_graceful_shutdown(async {
                        let _ = stop_rx.await;
                    });
                    if let Err(e) = served.await {
                        eprintln!("station: {e}");
                    }
                });
                rt.shutdown_timeout(std::time::Duration::from_secs(1));
            })
            .map_err(StationError::Runtime)?;
        Ok((
            Station {
                addr,
                stop: Some(stop_tx),
                thread: Some(thread),
            },
            rx,
        ))
    }

    /// Where it listens.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }
}

impl Drop for Station {
    fn drop(&mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        // Live WebSockets keep a graceful shutdown waiting: the runtime's
        // shutdown timeout ends them.
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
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

fn refuse(status: StatusCode, why: &str) -> Response {
    (status, axum::Json(json!({ "error": why }))).into_response()
}

fn router(app: Arc<App>) -> Router {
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

/// Counts a live client for as long as it lives.
struct ClientSlot(Arc<App>);

impl Drop for ClientSlot {
    fn drop(&mut self) {
        self.0.clients.fetch_sub(1, Ordering::SeqCst);
    }
}

async fn live(ws: WebSocketUpgrade, State(a): State<Arc<App>>) -> Response {
    if a.clients.fetch_add(1, Ordering::SeqCst) >= a.max_clients {
        a.clients.fetch_sub(1, Ordering::SeqCst);
        return refuse(
            StatusCode::SERVICE_UNAVAILABLE,
            "too many live clients; try again later",
        );
    }
    let slot = ClientSlot(a);
    ws.on_upgrade(move |socket| client(socket, slot))
}

async fn client(mut socket: WebSocket, slot: ClientSlot) {
    let hub = slot.0.hub.clone();
    let mut rx = hub.subscribe();
    for m in hub.catch_up() {
        if socket.send(Message::Text(m.as_ref().into())).await.is_err() {
            return;
        }
    }
    loop {
        tokio::select! {
            r = rx.recv() => {
                let m = match r {
                    Ok(m) => m,
                    // Fell behind: skip to the latest snapshot.
                    Err(RecvError::Lagged(_)) => match hub.latest_state() {
                        Some(m) => m,
                        None => continue,
                    },
                    Err(RecvError::Closed) => break,
                };
                if socket.send(Message::Text(m.as_ref().into())).await.is_err() {
                    break;
                }
            }
            m = socket.recv() => match m {
                None | Some(Err(_)) | Some(Ok(Message::Close(_))) => break,
                // What a client says is ignored: commands go by POST.
                Some(Ok(_)) => {}
            },
        }
    }
    drop(slot);
}

impl App {
    /// Logs a command, accepted or not, with who sent it.
    fn record(&self, line: serde_json::Value) {
        if let Ok(mut f) = self.log.lock()
            && let Some(file) = f.as_mut()
        {
            let _ = writeln!(file, "{line}").and_then(|()| file.flush());
        }
        self.hub.publish_line("command", line);
    }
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
        a.record(json!({
            "id": id, "wall_ms": wall_ms(), "from": peer.to_string(), "agent": agent,
            "command": what, "outcome": format!("refused ({}): {why}", status.as_u16()),
        }));
        refuse(status, &why)
    };
    let offered = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "));
    match offered {
        None => {
            return refused(
                StatusCode::UNAUTHORIZED,
                "no token: send `Authorization: Bearer TOKEN`".into(),
                json!(null),
            );
        }
        Some(t) if !a.token.matches(t) => {
            return refused(StatusCode::UNAUTHORIZED, "wrong token".into(), json!(null));
        }
        Some(_) => {}
    }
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
    let body: CommandBody = match serde_json::from_slice(&body) {
        Ok(b) => b,
        Err(e) => {
            return refused(
                StatusCode::BAD_REQUEST,
                format!(
                    "the body must be JSON {{\"drone\": N, \"request\": \"return_home\" | \"pause\" | \"resume\", \"nonce\": \"...\"}}: {e}"
                ),
                json!(null),
            );
        }
    };
    let what = json!({ "drone": body.drone, "request": body.request });
    if let Some(op) = &body.operator
        && (op.len() > 40 || op.chars().any(char::is_control))
    {
        return refused(
            StatusCode::BAD_REQUEST,
            "operator: at most 40 printable characters".into(),
            what,
        );
    }
    let drones = a.hub.drones();
    if body.drone == 0 || body.drone > drones {
        return refused(
            StatusCode::BAD_REQUEST,
            format!("no drone {}: drones are 1..={drones}", body.drone),
            what,
        );
    }
    let nonce_ok = a
        .nonces
        .lock()
        .map_err(|_| "the nonce guard is broken".to_string())
        .and_then(|mut g| g.check(&body.nonce));
    if let Err(why) = nonce_ok {
        return refused(StatusCode::CONFLICT, why, what);
    }
    let from = match &body.operator {
        Some(op) => format!("{op} at {peer}"),
        None => peer.to_string(),
    };
    let order = Order {
        id,
        drone: body.drone,
        request: body.request,
        from: from.clone(),
    };
    let sent = a
        .orders
        .lock()
        .map_err(|_| ())
        .and_then(|tx| tx.send(order).map_err(|_| ()));
    if sent.is_err() {
        return refused(
            StatusCode::SERVICE_UNAVAILABLE,
            "the mission is not running (its driver ended)".into(),
            what,
        );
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
