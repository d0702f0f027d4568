//! The ground station as the command-line program starts it, for `guard
//! serve` and `guard fly --serve` alike: where it listens and whether over
//! TLS, the operators' tokens (from a token file, GUARD_STATION_TOKEN, the
//! command line, or generated and printed once), the farm drawn for the
//! page, and an operator's request as the core's input.

use anyhow::{Context, Result, bail};
use guard_core::farm::Farm;
use guard_core::mission::{Assignment, Input};
use guard_station::{
    Hub, Limits, Order, Request, Station, StationConfig, TlsSource, Token, Tokens, tls,
};
use serde_json::{Value, json};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The environment variable a token may come from (not seen by other
/// local users, unlike the command line).
pub const TOKEN_ENV: &str = "GUARD_STATION_TOKEN";

/// Live page clients at most, by default.
pub const MAX_CLIENTS: usize = 200;
/// Live page clients from one address at most, by default.
pub const MAX_CLIENTS_PER_ADDR: usize = 20;

/// Where and how the station listens.
pub struct StationArgs {
    /// Address to listen on.
    pub listen: SocketAddr,
    /// The operator's token from the command line.
    pub token: Option<String>,
    /// A file of operators' tokens.
    pub token_file: Option<PathBuf>,
    /// Live clients at most.
    pub max_clients: usize,
    /// Live clients from one address at most.
    pub max_clients_per_addr: usize,
    /// HTTPS even on loopback.
    pub tls: bool,
    /// The operator's certificate and key.
    pub tls_cert: Option<(PathBuf, PathBuf)>,
    /// Where a self-signed certificate is kept.
    pub tls_dir: Option<PathBuf>,
    /// Plain HTTP beyond loopback, knowingly.
    pub insecure_plain_http: bool,
    /// Names answered to beyond addresses and `localhost`.
    pub allow_host: Vec<String>,
}

/// Reads a token file: it must be readable by its owner only (like an SSH
/// key), since it holds every operator's token.
fn read_token_file(path: &Path) -> Result<Tokens> {
    use std::os::unix::fs::PermissionsExt;
    let meta = std::fs::metadata(path)
        .with_context(|| format!("--token-file {}: cannot read it", path.display()))?;
    let mode = meta.permissions().mode();
    if mode & 0o077 != 0 {
        bail!(
            "--token-file {}: readable by others (mode {:o}); make it the owner's alone: chmod 600 {}",
            path.display(),
            mode & 0o777,
            path.display()
        );
    }
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("--token-file {}: cannot read it", path.display()))?;
    Tokens::parse(&text, &format!("--token-file {}", path.display())).map_err(anyhow::Error::msg)
}

/// The operators' tokens: a token file, else the environment, else the
/// command line (with a warning), else a fresh one printed once.
fn tokens(a: &StationArgs) -> Result<Tokens> {
    let env = std::env::var(TOKEN_ENV)
        .ok()
        .filter(|t| !t.trim().is_empty());
    let given = [a.token_file.is_some(), env.is_some(), a.token.is_some()];
    if given.iter().filter(|g| **g).count() > 1 {
        bail!(
            "give the station's token one way: --token-file, {TOKEN_ENV} or --token (more than one is set)"
        );
    }
    if let Some(path) = &a.token_file {
        return read_token_file(path);
    }
    if let Some(t) = env {
        return Ok(Tokens::single(
            Token::new(&t).map_err(|e| anyhow::anyhow!("{TOKEN_ENV}: {e}"))?,
        ));
    }
    if let Some(t) = &a.token {
        eprintln!(
            "station: warning: --token on the command line is visible to every local user (/proc/PID/cmdline); use {TOKEN_ENV} or --token-file"
        );
        return Ok(Tokens::single(
            Token::new(t).map_err(|e| anyhow::anyhow!("--token: {e}"))?,
        ));
    }
    let (t, text) = Token::generate().context("generating a token")?;
    eprintln!("station token (give it to the page; it is not shown again): {text}");
    Ok(Tokens::single(t))
}

/// The folder a self-signed certificate is kept in by default.
fn default_tls_dir() -> Result<PathBuf> {
    let state = std::env::var_os("XDG_STATE_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".local/state")));
    match state {
        Some(s) => Ok(s.join("guard/station-tls")),
        None => bail!(
            "no HOME or XDG_STATE_HOME to keep the station's certificate in: give --tls-dir DIR"
        ),
    }
}

/// The TLS identity to serve with, if any: beyond loopback TLS is the
/// default, and plain HTTP there needs --insecure-plain-http.
fn tls_identity(a: &StationArgs) -> Result<Option<guard_station::TlsIdentity>> {
    let beyond = !a.listen.ip().is_loopback();
    let wanted = a.tls || a.tls_cert.is_some() || (beyond && !a.insecure_plain_http);
    if a.insecure_plain_http && (a.tls || a.tls_cert.is_some()) {
        bail!("--insecure-plain-http and --tls/--tls-cert contradict each other: choose one");
    }
    if !wanted {
        if beyond {
            eprintln!(
                "station: WARNING: plain HTTP on {} (--insecure-plain-http): the token and the farm cross the network in clear, and whoever sees one command can send their own",
                a.listen
            );
        }
        return Ok(None);
    }
    let source = match &a.tls_cert {
        Some((cert, key)) => TlsSource::Files {
            cert: cert.clone(),
            key: key.clone(),
        },
        None => {
            let mut names = vec!["localhost".to_string()];
            if !a.listen.ip().is_unspecified() {
                names.push(a.listen.ip().to_string());
            }
            names.extend(a.allow_host.iter().cloned());
            TlsSource::SelfSigned {
                dir: match &a.tls_dir {
                    Some(d) => d.clone(),
                    None => default_tls_dir()?,
                },
                names,
            }
        }
    };
    let id = tls::load(&source).context("the station's TLS certificate")?;
    eprintln!("station: TLS certificate {}", id.describe);
    eprintln!("station: certificate SHA-256 {}", id.cert_sha256);
    eprintln!(
        "station: public-key pin (SHA-256, base64) {} (check it on first visit, or pin it)",
        id.spki_sha256_base64
    );
    Ok(Some(id))
}

/// Starts the station: its tokens, TLS, limits and address.
pub fn start_station(
    a: &StationArgs,
    hub: Arc<Hub>,
    command_log: Option<PathBuf>,
) -> Result<(Station, std::sync::mpsc::Receiver<Order>)> {
    let tokens = tokens(a)?;
    let tls = tls_identity(a)?;
    let scheme = if tls.is_some() { "https" } else { "http" };
    if !a.listen.ip().is_loopback() {
        eprintln!(
            "station: listening on {}, beyond this machine: anyone who can reach it sees the farm; commands still need a token",
            a.listen
        );
    }
    let (station, orders) = Station::start(
        StationConfig {
            listen: a.listen,
            tokens,
            command_log,
            tls,
            allowed_hosts: a.allow_host.clone(),
            limits: Limits {
                max_clients: a.max_clients,
                max_clients_per_addr: a.max_clients_per_addr,
                ..Limits::default()
            },
        },
        hub,
    )?;
    eprintln!("station: {scheme}://{}/", station.addr());
    Ok((station, orders))
}

/// The farm and the tours, in local metres, as the page draws them.
pub fn station_map(farm: &Farm, tours: &[Assignment]) -> Value {
    let pts = |v: &[glam::DVec2]| v.iter().map(|p| [p.x, p.y]).collect::<Vec<_>>();
    json!({
        "name": farm.name,
        "origin": { "lat_deg": farm.frame.origin.lat_deg, "lon_deg": farm.frame.origin.lon_deg },
        "boundary": pts(&farm.boundary.outer),
        "holes": farm.boundary.holes.iter().map(|h| pts(h)).collect::<Vec<_>>(),
        "obstacles": farm.obstacles.iter().map(|o| json!({
            "name": o.name, "kind": o.kind, "height_m": o.height_m,
            "outline": pts(&o.footprint.outline()),
        })).collect::<Vec<_>>(),
        "no_fly": farm.no_fly.iter().map(|z| pts(&z.footprint.outline())).collect::<Vec<_>>(),
        "non_observable": farm.non_observable.iter().map(|z| pts(&z.footprint.outline())).collect::<Vec<_>>(),
        "stations": farm.stations.iter().map(|s| json!({ "id": s.id.0, "at": [s.position.x, s.position.y] })).collect::<Vec<_>>(),
        "tours": tours.iter().map(|a| {
            let mut t = vec![[a.station_m.x, a.station_m.y]];
            t.extend(pts(&a.tour_m));
            t.push([a.station_m.x, a.station_m.y]);
            t
        }).collect::<Vec<_>>(),
    })
}

/// The core's input for an operator's request.
pub fn operator_input(r: Request) -> Input {
    match r {
        Request::ReturnHome => Input::OperatorStop,
        Request::Pause => Input::OperatorPause,
        Request::Resume => Input::OperatorResume,
    }
}
