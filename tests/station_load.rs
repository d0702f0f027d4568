//! The ground station under load, its report, its arguments.
//!
//! 50 browser-like WebSocket clients watch a whole twin night served by
//! `guard serve --twin` for about a minute. Every client is kept up to
//! date within a second, the server's memory stays flat, and the night's
//! event log is byte for byte the one the same night gives with nobody
//! watching, and the start of `guard night`'s log (watching changes
//! nothing; pacing changes nothing).

mod common;

use futures_util::StreamExt;
use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const CLIENTS: usize = 50;
/// Virtual seconds per wall second: the night (8.7 h served) in about 63 s.
const SPEED: &str = "500";
const TOKEN: &str = "load-test-token-0123456789";

/// Starts `guard serve --twin` and gives its address (the caller waits
/// for the child).
#[allow(clippy::zombie_processes)]
fn serve(out: &std::path::Path) -> (Child, String) {
    let mut child = Command::new(common::guard_bin())
        .args([
            "serve",
            "--twin",
            "--no-frames",
            "--exit-when-done",
            "--seed",
            "7",
        ])
        .args([
            "--speed",
            SPEED,
            "--listen",
            "127.0.0.1:0",
            // Every client comes from 127.0.0.1 here.
            "--max-clients-per-addr",
            "60",
        ])
        .env("GUARD_STATION_TOKEN", TOKEN)
        .arg("--farm")
        .arg(common::fixture("farms/guard-paper.geojson"))
        .arg("--out")
        .arg(out)
        .stderr(Stdio::piped())
        .spawn()
        .expect("guard serve starts");
    let mut err = BufReader::new(child.stderr.take().expect("stderr"));
    let mut line = String::new();
    loop {
        line.clear();
        if err.read_line(&mut line).unwrap_or(0) == 0 {
            let _ = child.wait();
            panic!("guard serve ended before it listened");
        }
        if let Some(rest) = line.trim().strip_prefix("station: http://") {
            let addr = rest.trim_end_matches('/').to_string();
            std::thread::spawn(move || for _ in err.lines() {});
            return (child, addr);
        }
    }
}

fn rss_kib(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find(|l| l.starts_with("VmRSS:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()
}

fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

/// What one client saw: state messages, the worst lag from the server's
/// stamp, the longest wait between two states (after the first).
#[derive(Debug, Default, Clone, Copy)]
struct Seen {
    states: u64,
    worst_lag_ms: i64,
    worst_gap_ms: u128,
}

async fn client(addr: String) -> Result<Seen, String> {
    let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{addr}/api/live"))
        .await
        .map_err(|e| format!("connect: {e}"))?;
    let mut seen = Seen::default();
    let mut last: Option<Instant> = None;
    while let Some(m) = ws.next().await {
        let Ok(m) = m else { break };
        // The station pings its viewers; the client library answers.
        let tokio_tungstenite::tungstenite::Message::Text(text) = m else {
            continue;
        };
        let v: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| format!("not JSON: {e}"))?;
        if v["type"] == "state" {
            let sent = v["sent_ms"].as_i64().ok_or("a state without sent_ms")?;
            seen.states += 1;
            // The first states are the catch-up; from then on, live.
            if seen.states > 1 {
                seen.worst_lag_ms = seen.worst_lag_ms.max(now_ms() - sent);
                if let Some(t) = last {
                    seen.worst_gap_ms = seen.worst_gap_ms.max(t.elapsed().as_millis());
                }
            }
            last = Some(Instant::now());
        }
    }
    Ok(seen)
}

#[test]
fn fifty_clients_watch_a_night_and_change_nothing() {
    let dir = common::tempdir("station-load");
    // The same night, nobody watching.
    let (mut alone, _) = serve(&dir.join("alone"));
    // Watched by 50 clients.
    let (mut watched, addr) = serve(&dir.join("watched"));
    let pid = watched.id();
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .expect("runtime");
    let started = Instant::now();
    let tasks: Vec<_> = (0..CLIENTS)
        .map(|_| rt.spawn(client(addr.clone())))
        .collect();
    // Memory after the clients joined, then through the night.
    std::thread::sleep(Duration::from_secs(10));
    let rss_start = rss_kib(pid).expect("server RSS");
    let mut rss_max = rss_start;
    while watched.try_wait().expect("wait").is_none() {
        assert!(
            started.elapsed() < Duration::from_secs(240),
            "the watched night did not end"
        );
        if let Some(r) = rss_kib(pid) {
            rss_max = rss_max.max(r);
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    let seen: Vec<Seen> = rt.block_on(async {
        let mut v = Vec::new();
        for t in tasks {
            v.push(t.await.expect("client task").expect("client"));
        }
        v
    });
    assert!(alone.wait().expect("alone").success());
    let wall = started.elapsed().as_secs_f64();
    let worst_lag = seen.iter().map(|s| s.worst_lag_ms).max().unwrap_or(0);
    let worst_gap = seen.iter().map(|s| s.worst_gap_ms).max().unwrap_or(0);
    let least = seen.iter().map(|s| s.states).min().unwrap_or(0);
    eprintln!(
        "{CLIENTS} clients for {wall:.0} s: at least {least} states each, worst lag {worst_lag} ms, worst gap {worst_gap} ms; server RSS {rss_start} KiB after 10 s, at most {rss_max} KiB"
    );
    assert_eq!(seen.len(), CLIENTS);
    assert!(least > 100, "a client got only {least} states");
    assert!(worst_lag <= 1000, "a client was {worst_lag} ms behind");
    assert!(
        worst_gap <= 1000,
        "a client waited {worst_gap} ms for a state"
    );
    assert!(
        rss_max <= rss_start + 16 * 1024,
        "the server grew from {rss_start} KiB to {rss_max} KiB"
    );
    let a = std::fs::read(dir.join("alone/events.jsonl")).expect("log");
    let w = std::fs::read(dir.join("watched/events.jsonl")).expect("log");
    assert!(a.len() > 1000, "a night with {} bytes of log", a.len());
    assert!(a == w, "watching changed the event log");
    // And it is `guard night`'s night, up to where the station stops.
    let night = dir.join("night");
    common::run_ok(&[
        "night",
        "--farm",
        common::fixture("farms/guard-paper.geojson")
            .to_str()
            .expect("path"),
        "--date",
        "2025-07-01",
        "--seed",
        "7",
        "--out",
        night.to_str().expect("path"),
    ]);
    let n = std::fs::read(night.join("events.jsonl")).expect("night log");
    assert!(
        n.starts_with(&w),
        "the served night differs from guard night's"
    );
}

/// A finished season's report on the page's report panel: its summary and
/// plots, served as `guard season` wrote them.
#[test]
fn a_season_report_is_served_as_guard_season_wrote_it() {
    let dir = common::tempdir("station-report");
    let season = dir.join("season");
    common::run_ok(&[
        "season",
        "--farm",
        common::fixture("farms/guard-paper.geojson")
            .to_str()
            .expect("path"),
        "--from",
        "2025-07-01",
        "--to",
        "2025-07-03",
        "--out",
        season.to_str().expect("path"),
    ]);
    let mut child = Command::new(common::guard_bin())
        .args(["serve", "--listen", "127.0.0.1:0", "--report"])
        .env("GUARD_STATION_TOKEN", TOKEN)
        .arg(&season)
        .arg("--farm")
        .arg(common::fixture("farms/guard-paper.geojson"))
        .stderr(Stdio::piped())
        .spawn()
        .expect("guard serve starts");
    let mut err = BufReader::new(child.stderr.take().expect("stderr"));
    let mut line = String::new();
    let addr = loop {
        line.clear();
        if err.read_line(&mut line).unwrap_or(0) == 0 {
            let _ = child.wait();
            panic!("guard serve ended before it listened");
        }
        if let Some(rest) = line.trim().strip_prefix("station: http://") {
            break rest.trim_end_matches('/').to_string();
        }
    };
    // The report reaches a live client.
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    let report: serde_json::Value = rt.block_on(async {
        let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{addr}/api/live"))
            .await
            .expect("connect");
        loop {
            let m = ws.next().await.expect("a message").expect("ok");
            let tokio_tungstenite::tungstenite::Message::Text(text) = m else {
                continue;
            };
            let v: serde_json::Value = serde_json::from_str(&text).expect("json");
            if v["type"] == "report" {
                break v;
            }
        }
    });
    let written: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(season.join("summary.json")).expect("summary"),
    )
    .expect("json");
    assert_eq!(report["summary"], written);
    let files: Vec<&str> = report["files"]
        .as_array()
        .expect("files")
        .iter()
        .filter_map(|f| f.as_str())
        .collect();
    assert!(files.contains(&"damage.svg"), "{files:?}");
    let (code, svg) = common::http(&addr, "GET", "/api/report/damage.svg", &[], "");
    assert_eq!(code, 200);
    assert_eq!(
        svg.as_bytes(),
        std::fs::read(season.join("damage.svg"))
            .expect("svg")
            .as_slice()
    );
    let (code, _) = common::http(&addr, "GET", "/api/report/nothing.svg", &[], "");
    assert_eq!(code, 404);
    let _ = child.kill();
    let _ = child.wait();
}

/// Bad arguments get a sentence naming what is wrong, before anything
/// listens.
#[test]
fn bad_station_arguments_are_refused_with_a_reason() {
    let farm = common::fixture("farms/guard-paper.geojson");
    let farm = farm.to_str().expect("path");
    for (args, needle) in [
        (vec!["serve", "--farm", farm], "needs --twin"),
        (
            vec!["serve", "--farm", farm, "--twin", "--speed", "0"],
            "--speed 0",
        ),
        (
            vec!["serve", "--farm", farm, "--twin", "--token", "short"],
            "--token: a token needs at least 16 characters",
        ),
        (
            vec!["serve", "--farm", farm, "--twin", "--listen", "here"],
            "listen address here",
        ),
        (
            vec!["serve", "--farm", farm, "--report", "/nonexistent"],
            "no summary.json",
        ),
    ] {
        let out = common::run_for(&args, 30);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(err.contains(needle), "{args:?}: no '{needle}' in {err}");
    }
}

/// What `guard serve` says on stderr up to where it listens (or until it
/// ends); then it is stopped.
fn said_at_start(args: &[&str], env: &[(&str, &str)]) -> String {
    let mut cmd = Command::new(common::guard_bin());
    cmd.args(args).stderr(Stdio::piped());
    for (k, v) in env {
        cmd.env(k, v);
    }
    let mut child = cmd.spawn().expect("guard serve starts");
    let mut err = BufReader::new(child.stderr.take().expect("stderr"));
    let mut said = String::new();
    let mut line = String::new();
    while err.read_line(&mut line).unwrap_or(0) > 0 {
        said.push_str(&line);
        if line.contains("station: http") {
            break;
        }
        line.clear();
    }
    let _ = child.kill();
    let _ = child.wait();
    said
}

#[test]
fn beyond_loopback_the_station_speaks_tls_unless_told_what_plain_http_gives_up() {
    let dir = common::tempdir("station-tls-cli");
    let farm = common::fixture("farms/guard-paper.geojson");
    let farm = farm.to_str().expect("path");
    let tls_dir = dir.join("tls");
    let tls_dir = tls_dir.to_str().expect("path");
    let base = [
        "serve",
        "--farm",
        farm,
        "--twin",
        "--no-frames",
        "--speed",
        "1",
    ];
    let env = [("GUARD_STATION_TOKEN", TOKEN)];
    let said = said_at_start(
        &[&base[..], &["--listen", "0.0.0.0:0", "--tls-dir", tls_dir]].concat(),
        &env,
    );
    assert!(said.contains("station: https://0.0.0.0:"), "{said}");
    assert!(said.contains("made now and kept in"), "{said}");
    let pin = said
        .lines()
        .find_map(|l| l.split("public-key pin (SHA-256, base64) ").nth(1))
        .and_then(|r| r.split_whitespace().next())
        .expect("a pin")
        .to_string();
    // The next start keeps the certificate, and so the pin.
    let again = said_at_start(
        &[&base[..], &["--listen", "0.0.0.0:0", "--tls-dir", tls_dir]].concat(),
        &env,
    );
    assert!(
        again.contains(&pin) && !again.contains("made now"),
        "{again}"
    );
    let plain = said_at_start(
        &[
            &base[..],
            &["--listen", "0.0.0.0:0", "--insecure-plain-http"],
        ]
        .concat(),
        &env,
    );
    assert!(
        plain.contains("WARNING: plain HTTP") && plain.contains("station: http://0.0.0.0:"),
        "{plain}"
    );
    assert!(!plain.contains(TOKEN), "the token reached the log");
}

#[test]
fn tokens_come_from_a_private_file_or_the_environment_and_a_report_never_follows_a_link() {
    let dir = common::tempdir("station-tokens");
    let farm = common::fixture("farms/guard-paper.geojson");
    let farm = farm.to_str().expect("path");
    let tokens = dir.join("tokens.txt");
    std::fs::write(&tokens, format!("alice {TOKEN}\n")).expect("write");
    use std::os::unix::fs::PermissionsExt;
    std::fs::set_permissions(&tokens, std::fs::Permissions::from_mode(0o644)).expect("chmod");
    let tokens_s = tokens.to_str().expect("path");
    let out = common::run_for(
        &["serve", "--farm", farm, "--twin", "--token-file", tokens_s],
        30,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success()
            && err.contains("readable by others (mode 644)")
            && err.contains("chmod 600"),
        "{err}"
    );
    assert!(!err.contains(TOKEN), "{err}");
    std::fs::set_permissions(&tokens, std::fs::Permissions::from_mode(0o600)).expect("chmod");
    let said = said_at_start(
        &[
            "serve",
            "--farm",
            farm,
            "--twin",
            "--no-frames",
            "--speed",
            "1",
            "--listen",
            "127.0.0.1:0",
            "--token-file",
            tokens_s,
        ],
        &[],
    );
    assert!(
        said.contains("station: http://127.0.0.1:") && !said.contains("station token"),
        "{said}"
    );
    let out = common::run_for(
        &[
            "serve",
            "--farm",
            farm,
            "--twin",
            "--token",
            "cli-token-0123456789abc",
            "--listen",
            "127.0.0.1:0",
            "--speed",
            "1",
        ],
        3,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--token on the command line is visible to every local user"),
        "{err}"
    );
    // A report folder whose plot is a link out of it.
    let report = dir.join("report");
    std::fs::create_dir_all(&report).expect("dir");
    std::fs::write(report.join("summary.json"), "{}").expect("write");
    std::os::unix::fs::symlink("/etc/hostname", report.join("damage.svg")).expect("link");
    let out = common::run_for(
        &[
            "serve",
            "--farm",
            farm,
            "--report",
            report.to_str().expect("path"),
            "--listen",
            "127.0.0.1:0",
        ],
        30,
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("damage.svg is a symbolic link"),
        "{err}"
    );
}
