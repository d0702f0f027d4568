//! The listener: it accepts connections (at most a set number, shedding
//! the oldest idle one for a new one), speaks TLS on them when the
//! station has an identity (and answers a plain-HTTP request on a TLS
//! port with a sentence saying so), serves HTTP/1.1 with a deadline on
//! each request's headers, checks each request's `Host` (and a browser's
//! `Origin` for the live feed) before routing it, and adds the security
//! headers to every answer.
//!
//! It runs on its own thread with its own Tokio runtime, so a driver's
//! loop (the twin's pacing, `guard fly`'s) stays plain blocking code: it
//! publishes into the [`Hub`] and reads [`Order`]s from a bounded
//! channel. It never blocks the driver and never decides anything about
//! the mission.

use crate::auth::{NonceGuard, Tokens};
use crate::command::Order;
use crate::hub::{Hub, wall_ms};
use crate::limits::{ConnSlot, Connections, RefusalPolicy, Refusals, Viewers};
use crate::live::LiveTimes;
use crate::policy::{HostPolicy, secure_headers};
use crate::routes::{App, refuse, router};
use crate::tls::TlsIdentity;
use axum::extract::ConnectInfo;
use axum::http::{Request, StatusCode};
use hyper::body::Incoming;
use hyper_util::rt::{TokioIo, TokioTimer};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::AtomicU64;
use std::sync::{Arc, Mutex, mpsc};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::net::TcpStream;
use tower_service::Service;

/// Every limit the station keeps, with defaults for a farm network.
#[derive(Debug, Clone)]
pub struct Limits {
    /// Open connections at most (page loads, API calls, handshakes); a
    /// new one beyond it sheds an idle one of the address holding most.
    pub max_connections: usize,
    /// Open connections from one address at most; a new one beyond it
    /// sheds that address's own oldest idle one.
    pub max_connections_per_addr: usize,
    /// Live viewers at most.
    pub max_clients: usize,
    /// Live viewers from one address at most.
    pub max_clients_per_addr: usize,
    /// A request's headers (and a TLS handshake) must arrive within this;
    /// an idle kept-alive connection is closed after it too.
    pub header_timeout: Duration,
    /// A live viewer is pinged this often.
    pub ping_every: Duration,
    /// A live viewer silent this long (no pong) is closed.
    pub live_idle: Duration,
    /// One send to a live viewer may wait this long.
    pub send_timeout: Duration,
    /// The largest WebSocket message or frame a viewer may send, bytes.
    pub ws_max_message: usize,
    /// Orders waiting for the driver at most.
    pub order_queue: usize,
    /// How refused requests are recorded and throttled.
    pub refusals: RefusalPolicy,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_connections: 256,
            max_connections_per_addr: 64,
            max_clients: 200,
            max_clients_per_addr: 20,
            header_timeout: Duration::from_secs(10),
            ping_every: Duration::from_secs(15),
            live_idle: Duration::from_secs(45),
            send_timeout: Duration::from_secs(10),
            ws_max_message: 4096,
            order_queue: 16,
            refusals: RefusalPolicy::default(),
        }
    }
}

/// How to run the station.
pub struct StationConfig {
    /// Where to listen (loopback unless the user says otherwise).
    pub listen: SocketAddr,
    /// The operators' tokens.
    pub tokens: Tokens,
    /// Append commands here, one JSON a line: every accepted one, and
    /// refusals as [`Limits::refusals`] lets them be listed (the rest in a
    /// summary line a window).
    pub command_log: Option<PathBuf>,
    /// Serve HTTPS with this identity (else plain HTTP).
    pub tls: Option<TlsIdentity>,
    /// Names the station answers to beyond addresses and `localhost`.
    pub allowed_hosts: Vec<String>,
    /// The limits.
    pub limits: Limits,
}

impl StationConfig {
    /// Plain HTTP on `listen` for these tokens, with the default limits.
    pub fn new(listen: SocketAddr, tokens: Tokens) -> StationConfig {
        StationConfig {
            listen,
            tokens,
            command_log: None,
            tls: None,
            allowed_hosts: Vec::new(),
            limits: Limits::default(),
        }
    }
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

/// A running station; stops when dropped.
pub struct Station {
    addr: SocketAddr,
    app: Arc<App>,
    conns: Arc<Connections>,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// What each connection's task needs.
#[derive(Clone)]
struct Shared {
    app: Arc<App>,
    router: axum::Router,
    tls: Option<tokio_rustls::TlsAcceptor>,
    header_timeout: Duration,
}

impl Station {
    /// Binds, starts serving `hub`, and gives the channel the operator's
    /// orders arrive on (at most [`Limits::order_queue`] wait in it).
    pub fn start(
        cfg: StationConfig,
        hub: Arc<Hub>,
    ) -> Result<(Station, mpsc::Receiver<Order>), StationError> {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_io()
            .enable_time()
            .thread_name("guard-station")
            .build()
            .map_err(StationError::Runtime)?;
        let listener = rt
            .block_on(async { listen(cfg.listen) })
            .map_err(|source| StationError::Bind {
                addr: cfg.listen,
                source,
            })?;
        let addr = listener.local_addr().map_err(|source| StationError::Bind {
            addr: cfg.listen,
            source,
        })?;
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
        let lim = cfg.limits;
        let (tx, rx) = mpsc::sync_channel(lim.order_queue.max(1));
        let app = Arc::new(App {
            hub,
            tokens: cfg.tokens,
            nonces: Mutex::new(NonceGuard::new(100_000)),
            orders: Mutex::new(tx),
            closed: Mutex::new(None),
            log: Mutex::new(log),
            next_id: AtomicU64::new(1),
            viewers: Viewers::new(lim.max_clients, lim.max_clients_per_addr),
            refusals: Refusals::new(lim.refusals, wall_ms()),
            hosts: HostPolicy::new(&cfg.allowed_hosts),
            live: LiveTimes {
                ping_every: lim.ping_every,
                idle: lim.live_idle,
                send: lim.send_timeout,
            },
            ws_max_message: lim.ws_max_message,
        });
        let shared = Shared {
            app: app.clone(),
            router: router(app.clone()),
            tls: cfg
                .tls
                .map(|t| tokio_rustls::TlsAcceptor::from(t.config.clone())),
            header_timeout: lim.header_timeout,
        };
        let conns = Connections::new(lim.max_connections, lim.max_connections_per_addr);
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let conns_loop = conns.clone();
        let window = lim.refusals.window_ms;
        let thread = std::thread::Builder::new()
            .name("guard-station".into())
            .spawn(move || {
                rt.block_on(async move {
                    let roller = shared.app.clone();
                    tokio::spawn(async move {
                        let mut tick =
                            tokio::time::interval(Duration::from_millis(window.clamp(100, 1000)));
                        loop {
                            tick.tick().await;
                            roller.roll_refusals(wall_ms());
                        }
                    });
                    tokio::select! {
                        () = accept_loop(listener, conns_loop, shared) => {}
                        _ = stop_rx => {}
                    }
                });
                // Live sockets and connections still open end here.
                rt.shutdown_timeout(Duration::from_secs(1));
            })
            .map_err(StationError::Runtime)?;
        Ok((
            Station {
                addr,
                app,
                conns,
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

    /// From now on every command is refused (503) with this reason (the
    /// night is over, say), instead of waiting for a driver that has
    /// stopped reading.
    pub fn close_orders(&self, why: &str) {
        self.app.close_orders(why);
    }

    /// Commands are taken again (the service's next night).
    pub fn open_orders(&self) {
        self.app.open_orders();
    }

    /// Open connections now (live viewers aside).
    pub fn open_connections(&self) -> usize {
        self.conns.open()
    }
}

impl Drop for Station {
    fn drop(&mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Connections waiting to be accepted at most (the kernel caps it at
/// `net.core.somaxconn`): a flood of connects must not crowd out the
/// operator's before the accept loop sheds them.
const BACKLOG: u32 = 4096;

fn listen(addr: SocketAddr) -> std::io::Result<tokio::net::TcpListener> {
    let s = if addr.is_ipv4() {
        tokio::net::TcpSocket::new_v4()?
    } else {
        tokio::net::TcpSocket::new_v6()?
    };
    s.set_reuseaddr(true)?;
    s.bind(addr)?;
    s.listen(BACKLOG)
}

async fn accept_loop(listener: tokio::net::TcpListener, conns: Arc<Connections>, shared: Shared) {
    let mut said: Option<tokio::time::Instant> = None;
    loop {
        let (tcp, peer) = match listener.accept().await {
            Ok(x) => x,
            // Out of file descriptors, or a connection reset before it was
            // taken: say so (once a minute at most), wait a little, go on.
            Err(e) => {
                if said.is_none_or(|t| t.elapsed() > Duration::from_secs(60)) {
                    eprintln!("station: cannot accept a connection: {e}");
                    said = Some(tokio::time::Instant::now());
                }
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
        };
        let Some(slot) = conns.admit(peer.ip()) else {
            // Every open connection has a request in flight.
            drop(tcp);
            continue;
        };
        let _ = tcp.set_nodelay(true);
        tokio::spawn(connection(tcp, peer, slot, shared.clone()));
    }
}

/// The first byte of a TLS handshake record.
const TLS_HANDSHAKE: u8 = 0x16;

async fn connection(tcp: TcpStream, peer: SocketAddr, slot: ConnSlot, s: Shared) {
    let shed = slot.shed.clone();
    let work = async {
        match s.tls.clone() {
            None => serve_http(tcp, peer, &slot, &s).await,
            Some(acceptor) => {
                let mut first = [0u8; 1];
                match tokio::time::timeout(s.header_timeout, tcp.peek(&mut first)).await {
                    Ok(Ok(1)) if first[0] == TLS_HANDSHAKE => {}
                    Ok(Ok(1)) => return refuse_plain_http(tcp, s.header_timeout).await,
                    _ => return,
                }
                if let Ok(Ok(tls)) =
                    tokio::time::timeout(s.header_timeout, acceptor.accept(tcp)).await
                {
                    serve_http(tls, peer, &slot, &s).await;
                }
            }
        }
    };
    tokio::select! {
        () = work => {}
        () = shed.notified() => {}
    }
}

/// A plain-HTTP request on the TLS port: read what it sent, answer 400
/// in plain text saying to use HTTPS, close.
async fn refuse_plain_http(mut tcp: TcpStream, limit: Duration) {
    let mut buf = [0u8; 2048];
    let _ = tokio::time::timeout(limit.min(Duration::from_secs(1)), tcp.read(&mut buf)).await;
    let body = "This station speaks HTTPS only: open it as https://, not http:// (over plain HTTP the operator's token would cross the network in clear).\n";
    let answer = format!(
        "HTTP/1.1 400 Bad Request\r\nContent-Type: text/plain; charset=utf-8\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    );
    let _ = tokio::time::timeout(limit, tcp.write_all(answer.as_bytes())).await;
    let _ = tcp.shutdown().await;
}

async fn serve_http<IO>(io: IO, peer: SocketAddr, slot: &ConnSlot, s: &Shared)
where
    IO: AsyncRead + AsyncWrite + Unpin + Send + 'static,
{
    let service = hyper::service::service_fn(|mut req: Request<Incoming>| {
        let busy = slot.busy();
        let app = s.app.clone();
        let mut router = s.router.clone();
        req.extensions_mut().insert(ConnectInfo(peer));
        async move {
            let _busy = busy;
            let checked = match req.uri().path() {
                // A command checks its Host and Origin itself, so that the
                // refusal is logged like any other.
                "/api/command" => Ok(()),
                "/api/live" => app.hosts.check(req.headers(), true),
                _ => app.hosts.check(req.headers(), false),
            };
            let mut resp = match checked {
                Ok(()) => match router.call(req).await {
                    Ok(r) => r,
                    Err(never) => match never {},
                },
                Err((status, why)) => refuse(
                    StatusCode::from_u16(status).unwrap_or(StatusCode::FORBIDDEN),
                    &why,
                ),
            };
            secure_headers(resp.headers_mut());
            Ok::<_, std::convert::Infallible>(resp)
        }
    });
    let mut http = hyper::server::conn::http1::Builder::new();
    http.timer(TokioTimer::new())
        .header_read_timeout(s.header_timeout)
        .max_buf_size(16 * 1024);
    let _ = http
        .serve_connection(TokioIo::new(io), service)
        .with_upgrades()
        .await;
}
