//! The station on a hostile network: each weakness a probe of `guard
//! serve` found, as a test against a station started in-process on
//! loopback, with plain sockets for clients (what an attacker has).
//! Each failed on the station as it was before its limits and passes
//! now; docs/station.md has the table of probes and tests.

use guard_station::limits::RefusalPolicy;
use guard_station::{Hub, Limits, Order, Station, StationConfig, TlsSource, Tokens, tls};
use serde_json::{Value, json};
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::Arc;
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

const TOKEN: &str = "station-test-token-0123456789";

struct Running {
    station: Station,
    orders: Receiver<Order>,
    hub: Arc<Hub>,
}

fn start_with(
    limits: Limits,
    tls: Option<guard_station::TlsIdentity>,
    log: Option<std::path::PathBuf>,
) -> Running {
    let hub = Hub::new();
    hub.set_setup("twin", 1, json!({ "name": "test farm" }));
    hub.publish_line("event", json!({ "t_us": 1, "event": "patrol_started" }));
    let tokens = Tokens::parse(&format!("alice {TOKEN}\n"), "test").expect("tokens");
    let mut cfg = StationConfig::new("127.0.0.1:0".parse().expect("addr"), tokens);
    cfg.limits = limits;
    cfg.tls = tls;
    cfg.command_log = log;
    let (station, orders) = Station::start(cfg, hub.clone()).expect("station starts");
    Running {
        station,
        orders,
        hub,
    }
}

fn start(limits: Limits) -> Running {
    start_with(limits, None, None)
}

/// A blocking socket to `addr` from the loopback address 127.0.0.`n`
/// (all of 127.0.0.0/8 is this machine: a second "host" for per-address
/// limits).
fn connect_from(addr: SocketAddr, n: u8) -> TcpStream {
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_io()
        .build()
        .expect("runtime");
    let s = rt
        .block_on(async {
            let sock = tokio::net::TcpSocket::new_v4()?;
            sock.bind(SocketAddr::from(([127, 0, 0, n], 0)))?;
            sock.connect(addr).await
        })
        .expect("connects");
    let s = s.into_std().expect("std socket");
    s.set_nonblocking(false).expect("blocking");
    s.set_read_timeout(Some(Duration::from_secs(10)))
        .expect("timeout");
    s
}

/// One HTTP request on a fresh connection: the status, the head, the body.
fn http(addr: SocketAddr, from: u8, request: &str) -> (u16, String, String) {
    let mut s = connect_from(addr, from);
    s.write_all(request.as_bytes()).expect("sends");
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    split_answer(&out)
}

fn split_answer(out: &[u8]) -> (u16, String, String) {
    let text = String::from_utf8_lossy(out).to_string();
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(0);
    (status, head.to_string(), body.to_string())
}

fn command_request(addr: SocketAddr, token: Option<&str>, body: &str, extra: &str) -> String {
    let auth = token.map_or(String::new(), |t| format!("Authorization: Bearer {t}\r\n"));
    format!(
        "POST /api/command HTTP/1.1\r\nHost: {addr}\r\n{auth}{extra}Content-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )
}

fn nonce(k: usize) -> String {
    format!("nonce-{k:08}")
}

fn pause(k: usize) -> String {
    format!(
        r#"{{"drone": 1, "request": "pause", "nonce": "{}"}}"#,
        nonce(k)
    )
}

/// Opens a WebSocket to `/api/live` by hand; the socket after the
/// server's answer head, and its status.
fn ws_open(addr: SocketAddr, from: u8, origin: Option<&str>) -> (TcpStream, u16) {
    let mut s = connect_from(addr, from);
    let origin = origin.map_or(String::new(), |o| format!("Origin: {o}\r\n"));
    write!(
        s,
        "GET /api/live HTTP/1.1\r\nHost: {addr}\r\n{origin}Upgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
    )
    .expect("sends");
    let mut head = Vec::new();
    let mut b = [0u8; 1];
    while !head.ends_with(b"\r\n\r\n") {
        match s.read(&mut b) {
            Ok(1) => head.push(b[0]),
            _ => break,
        }
    }
    let status = split_answer(&head).0;
    (s, status)
}

/// A masked client frame header for `len` bytes of `opcode`.
fn frame_head(opcode: u8, len: u64) -> Vec<u8> {
    let mut h = vec![0x80 | opcode];
    if len < 126 {
        h.push(0x80 | len as u8);
    } else if len < 65536 {
        h.push(0x80 | 126);
        h.extend_from_slice(&(len as u16).to_be_bytes());
    } else {
        h.push(0x80 | 127);
        h.extend_from_slice(&len.to_be_bytes());
    }
    h.extend_from_slice(&[1, 2, 3, 4]);
    h
}

/// Reads until the server closes (true) or `limit` passes (false).
fn closed_within(s: &mut TcpStream, limit: Duration) -> bool {
    let t0 = Instant::now();
    s.set_read_timeout(Some(Duration::from_millis(200)))
        .expect("timeout");
    let mut buf = [0u8; 65536];
    while t0.elapsed() < limit {
        match s.read(&mut buf) {
            Ok(0) => return true,
            Ok(_) => {}
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(_) => return true,
        }
    }
    false
}

fn fast_limits() -> Limits {
    Limits {
        header_timeout: Duration::from_secs(2),
        ..Limits::default()
    }
}

#[test]
fn probe_1_a_viewer_cannot_make_the_station_buffer_a_huge_message() {
    let r = start(fast_limits());
    let addr = r.station.addr();
    // A never-finished 60 MiB binary message: the header says so, then a
    // trickle. The old station buffered up to 64 MiB of it; now the frame
    // is refused from its header and the socket closed.
    let (mut s, status) = ws_open(addr, 1, None);
    assert_eq!(status, 101);
    s.write_all(&frame_head(0x2, 60 << 20)).expect("sends");
    let _ = s.write_all(&[0u8; 16 * 1024]);
    assert!(
        closed_within(&mut s, Duration::from_secs(5)),
        "the socket stayed open"
    );
    // Any data message at all closes a viewer: it only listens.
    let (mut s, status) = ws_open(addr, 1, None);
    assert_eq!(status, 101);
    let mut f = frame_head(0x1, 5);
    f.extend(
        b"hello"
            .iter()
            .zip([1u8, 2, 3, 4].iter().cycle())
            .map(|(b, m)| b ^ m),
    );
    s.write_all(&f).expect("sends");
    assert!(
        closed_within(&mut s, Duration::from_secs(5)),
        "a talking viewer stayed open"
    );
}

#[test]
fn probe_3_idle_sockets_past_the_cap_cannot_keep_the_operator_out() {
    let r = start(Limits {
        max_connections: 32,
        ..fast_limits()
    });
    let addr = r.station.addr();
    // Four times the cap of sockets that never send a byte.
    let idle: Vec<TcpStream> = (0..128).map(|_| connect_from(addr, 2)).collect();
    // (How fast it gets through is measured by scripts/bench/station_attack.py,
    // not asserted here.)
    let (status, _, body) = http(addr, 1, &command_request(addr, Some(TOKEN), &pause(1), ""));
    assert_eq!(status, 202, "{body}");
    assert!(r.orders.try_recv().is_ok());
    assert!(r.station.open_connections() <= 32);
    // A socket that sends no request is closed at the header deadline;
    // so is one that sends half a head and stops.
    let mut quiet = connect_from(addr, 3);
    let mut half = connect_from(addr, 3);
    half.write_all(b"GET / HTTP/1.1\r\nHost: x\r\nX-Pad: ")
        .expect("sends");
    assert!(closed_within(&mut quiet, Duration::from_secs(5)));
    assert!(closed_within(&mut half, Duration::from_secs(5)));
    // A head larger than the station's 16 KiB buffer is refused, not kept.
    let mut big = connect_from(addr, 3);
    let pad = "a".repeat(64 * 1024);
    let _ = write!(big, "GET / HTTP/1.1\r\nHost: x\r\nX-Pad: {pad}\r\n\r\n");
    assert!(closed_within(&mut big, Duration::from_secs(5)));
    drop(idle);
}

#[test]
fn probe_4_viewers_that_never_read_are_capped_per_address_and_dropped_when_silent() {
    let r = start(Limits {
        max_clients_per_addr: 5,
        // Long enough that no viewer is dropped while the twenty connect.
        ping_every: Duration::from_millis(300),
        live_idle: Duration::from_secs(2),
        ..fast_limits()
    });
    let addr = r.station.addr();
    let mut held = Vec::new();
    let mut refused = 0;
    for _ in 0..20 {
        match ws_open(addr, 2, None) {
            (s, 101) => held.push(s),
            (_, 503) => refused += 1,
            (_, other) => panic!("status {other}"),
        }
    }
    assert_eq!((held.len(), refused), (5, 15));
    // The operator, from another address, still gets the live view.
    let (mut op, status) = ws_open(addr, 1, None);
    assert_eq!(status, 101);
    let mut first = [0u8; 256];
    let n = op.read(&mut first).expect("catch-up");
    assert!(String::from_utf8_lossy(&first[..n]).contains("setup"));
    // The silent ones (they never read, so never answer a ping) are closed.
    for s in &mut held {
        assert!(
            closed_within(s, Duration::from_secs(5)),
            "a silent viewer stayed"
        );
    }
    assert_eq!(ws_open(addr, 2, None).1, 101, "their places are free again");
}

#[test]
fn probe_5_a_flood_of_refused_requests_is_counted_not_listed_and_the_operator_gets_through() {
    let dir = std::env::temp_dir().join(format!("guard-flood-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let log = dir.join("commands.jsonl");
    let _ = std::fs::remove_file(&log);
    let r = start_with(
        Limits {
            refusals: RefusalPolicy {
                // One window holds the whole flood, even on a slow machine.
                window_ms: 8000,
                record_per_window: 10,
                throttle_after: 20,
            },
            ..fast_limits()
        },
        None,
        Some(log.clone()),
    );
    let addr = r.station.addr();
    let mut statuses = std::collections::BTreeMap::new();
    for k in 0..450 {
        let (status, _, _) = http(
            addr,
            2,
            &command_request(addr, Some("wrong-token-wrong-token"), &pause(k), ""),
        );
        *statuses.entry(status).or_insert(0) += 1;
    }
    assert_eq!(statuses.get(&401), Some(&20), "{statuses:?}");
    assert_eq!(statuses.get(&429), Some(&430), "{statuses:?}");
    // The operator's token is never throttled, even from the same address.
    let (status, _, body) = http(
        addr,
        2,
        &command_request(addr, Some(TOKEN), &pause(9999), ""),
    );
    assert_eq!(status, 202, "{body}");
    let timeline = r.hub.timeline();
    let refusals = timeline.iter().filter(|l| l.contains("refused (")).count();
    assert_eq!(refusals, 10, "refusals listed one by one");
    assert!(
        timeline.iter().any(|l| l.contains("patrol_started")),
        "the night was pushed out"
    );
    // The window's summary says how many went unlisted.
    let t0 = Instant::now();
    let summary = loop {
        if let Some(l) = r
            .hub
            .timeline()
            .iter()
            .find(|l| l.contains("refused_unlisted"))
        {
            break l.to_string();
        }
        assert!(t0.elapsed() < Duration::from_secs(20), "no summary");
        std::thread::sleep(Duration::from_millis(100));
    };
    let v: Value = serde_json::from_str(&summary).expect("json");
    assert_eq!(v["line"]["refused_unlisted"], 440, "{v}");
    assert_eq!(v["line"]["by_status"]["429"], 430, "{v}");
    let logged = std::fs::read_to_string(&log).expect("log");
    assert_eq!(
        logged.lines().count(),
        12,
        "10 refusals, the summary and the accepted one"
    );
    assert!(
        logged.contains("\"from\":\"alice at 127.0.0.2:"),
        "who is the token's name"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn probe_6_other_sites_and_rebound_names_are_refused_and_answers_carry_the_headers() {
    let r = start(fast_limits());
    let addr = r.station.addr();
    let (status, _, body) = http(
        addr,
        1,
        "GET /api/setup HTTP/1.1\r\nHost: rebind.evil.example\r\nConnection: close\r\n\r\n",
    );
    assert_eq!(status, 403, "{body}");
    assert!(body.contains("--allow-host"), "{body}");
    assert_eq!(ws_open(addr, 1, Some("http://evil.example")).1, 403);
    assert_eq!(ws_open(addr, 1, Some(&format!("http://{addr}"))).1, 101);
    let (status, _, body) = http(
        addr,
        1,
        &command_request(
            addr,
            Some(TOKEN),
            &pause(1),
            "Origin: http://evil.example\r\n",
        ),
    );
    assert_eq!(status, 403, "{body}");
    assert!(r.orders.try_recv().is_err());
    let (status, head, _) = http(
        addr,
        1,
        &format!("GET / HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"),
    );
    assert_eq!(status, 200);
    let head = head.to_ascii_lowercase();
    assert!(
        head.contains("content-security-policy: default-src 'self'"),
        "{head}"
    );
    assert!(head.contains("frame-ancestors 'none'"), "{head}");
    assert!(head.contains("x-content-type-options: nosniff"), "{head}");
}

#[test]
fn probe_7_orders_are_bounded_refused_after_the_night_and_a_bad_nonce_is_a_bad_request() {
    let r = start(Limits {
        order_queue: 2,
        ..fast_limits()
    });
    let addr = r.station.addr();
    let (status, _, body) = http(
        addr,
        1,
        &command_request(
            addr,
            Some(TOKEN),
            r#"{"drone": 1, "request": "pause", "nonce": "x"}"#,
            "",
        ),
    );
    assert_eq!(status, 400, "{body}");
    let codes: Vec<u16> = (0..3)
        .map(|k| http(addr, 1, &command_request(addr, Some(TOKEN), &pause(k), "")).0)
        .collect();
    assert_eq!(
        codes,
        [202, 202, 503],
        "the third waits for a driver that is not reading"
    );
    assert!(r.orders.try_recv().is_ok());
    r.station
        .close_orders("the night is over (dawn was at 05:58)");
    let (status, _, body) = http(addr, 1, &command_request(addr, Some(TOKEN), &pause(10), ""));
    assert_eq!(status, 503);
    assert!(body.contains("the night is over"), "{body}");
}

/// A rustls client that trusts exactly one public key (a pinned one).
mod pinned {
    use base64::Engine as _;
    use rustls::client::danger::{HandshakeSignatureValid, ServerCertVerified, ServerCertVerifier};
    use rustls::pki_types::{CertificateDer, ServerName, UnixTime};
    use rustls::{DigitallySignedStruct, SignatureScheme};
    use sha2::{Digest, Sha256};

    #[derive(Debug)]
    pub struct Pin(
        pub String,
        pub std::sync::Arc<rustls::crypto::CryptoProvider>,
    );

    impl ServerCertVerifier for Pin {
        fn verify_server_cert(
            &self,
            end_entity: &CertificateDer<'_>,
            _: &[CertificateDer<'_>],
            _: &ServerName<'_>,
            _: &[u8],
            _: UnixTime,
        ) -> Result<ServerCertVerified, rustls::Error> {
            let spki = guard_station::tls::spki_of(end_entity).map_err(rustls::Error::General)?;
            let pin = base64::engine::general_purpose::STANDARD.encode(Sha256::digest(spki));
            if pin == self.0 {
                Ok(ServerCertVerified::assertion())
            } else {
                Err(rustls::Error::General(format!(
                    "pin {pin} is not {}",
                    self.0
                )))
            }
        }
        fn verify_tls12_signature(
            &self,
            m: &[u8],
            c: &CertificateDer<'_>,
            d: &DigitallySignedStruct,
        ) -> Result<HandshakeSignatureValid, rustls::Error> {
            rustls::crypto::verify_tls12_signature(
                m,
                c,
                d,
                &self.1.signature_verification_algorithms,
            )
        }
        fn verify_tls13_signature(
            &self,
            m: &[u8],
            c: &CertificateDer<'_>,
            d: &DigitallySignedStruct,
        ) -> Result<HandshakeSignatureValid, rustls::Error> {
            rustls::crypto::verify_tls13_signature(
                m,
                c,
                d,
                &self.1.signature_verification_algorithms,
            )
        }
        fn supported_verify_schemes(&self) -> Vec<SignatureScheme> {
            self.1.signature_verification_algorithms.supported_schemes()
        }
    }
}

#[test]
fn probe_2_the_station_speaks_tls_to_a_pinned_client_and_refuses_plain_http() {
    let dir = std::env::temp_dir().join(format!("guard-tls-probe-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let id = tls::load(&TlsSource::SelfSigned {
        dir: dir.clone(),
        names: vec!["localhost".into(), "127.0.0.1".into()],
    })
    .expect("identity");
    let pin = id.spki_sha256_base64.clone();
    let r = start_with(fast_limits(), Some(id), None);
    let addr = r.station.addr();
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let config = rustls::ClientConfig::builder_with_provider(provider.clone())
        .with_safe_default_protocol_versions()
        .expect("versions")
        .dangerous()
        .with_custom_certificate_verifier(Arc::new(pinned::Pin(pin, provider)))
        .with_no_client_auth();
    let name = rustls::pki_types::ServerName::try_from("localhost").expect("name");
    let conn = rustls::ClientConnection::new(Arc::new(config), name).expect("client");
    let mut tls = rustls::StreamOwned::new(conn, connect_from(addr, 1));
    let body = pause(1);
    write!(
        tls,
        "POST /api/command HTTP/1.1\r\nHost: localhost:{}\r\nAuthorization: Bearer {TOKEN}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        addr.port(),
        body.len()
    )
    .expect("sends over TLS");
    let mut out = Vec::new();
    let _ = tls.read_to_end(&mut out);
    let (status, _, text) = split_answer(&out);
    assert_eq!(status, 202, "{text}");
    assert!(r.orders.try_recv().is_ok());
    // Plain HTTP to the TLS port: a plain answer saying to use HTTPS.
    let (status, _, text) = http(addr, 1, &command_request(addr, Some(TOKEN), &pause(2), ""));
    assert_eq!(status, 400);
    assert!(text.contains("HTTPS only"), "{text}");
    assert!(
        r.orders.try_recv().is_err(),
        "nothing said in clear was taken"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
