//! The ground station as the command-line program starts it, for `guard
//! serve` and `guard fly --serve` alike: where it listens, the token
//! (given, or generated and printed once), the farm drawn for the page,
//! and an operator's request as the core's input.

use anyhow::{Context, Result};
use guard_core::farm::Farm;
use guard_core::mission::{Assignment, Input};
use guard_station::{Hub, Order, Request, Station, StationConfig, Token};
use serde_json::{Value, json};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;

/// Where and how the station listens.
pub struct StationArgs {
    /// Address to listen on.
    pub listen: SocketAddr,
    /// The operator's token (else one is generated and printed).
    pub token: Option<String>,
    /// Live clients at most.
    pub max_clients: usize,
}

/// Starts the station: the token given or a fresh one (printed once).
pub fn start_station(
    a: &StationArgs,
    hub: Arc<Hub>,
    command_log: Option<PathBuf>,
) -> Result<(Station, std::sync::mpsc::Receiver<Order>)> {
    let token = match &a.token {
        Some(t) => Token::new(t).map_err(|e| anyhow::anyhow!("--token: {e}"))?,
        None => {
            let (t, text) = Token::generate().context("generating a token")?;
            eprintln!("station token (give it to the page; it is not shown again): {text}");
            t
        }
    };
    if !a.listen.ip().is_loopback() {
        eprintln!(
            "station: listening on {}, beyond this machine: anyone who can reach it sees the farm; commands still need the token",
            a.listen
        );
    }
    let (station, orders) = Station::start(
        StationConfig {
            listen: a.listen,
            token,
            command_log,
            max_clients: a.max_clients,
        },
        hub,
    )?;
    eprintln!("station: http://{}/", station.addr());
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
