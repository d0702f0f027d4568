//! `guard run CONFIG`: the season, unattended, as the drone computer's
//! service. It asks the core's calendar (`guard_core::schedule`) what to do
//! now: sleep until shortly before dusk, or fly tonight's night. Each night
//! is one `guard fly` (`fly_cmd::run`) with the night's window, ending
//! docked after dawn; the mission's start-up rules decide what to do with
//! the vehicle as it is found, so a restart at any moment picks up where
//! the drone is. Each night's record and event log are named by its date,
//! and the records folder is kept within its disk budget first. The
//! watchdog is fed from the control loop and from the waits between
//! nights. The station (`[station]`) is started once and outlives the
//! nights: each flight feeds it, and between nights it says why GUARD is
//! not flying and refuses commands. This file waits, starts and says; it
//! decides nothing about flying.
//!
//! A simulator run (`[sim]`) keeps its own calendar: nights and days of
//! fixed lengths at the simulator's speed, anchored in the records folder
//! (`sim-clock.json`) so that a restart goes on with the same nights.

use crate::fly_cmd::{Attached, FlyArgs, Stopped};
use crate::service_config::ServiceConfig;
use crate::station::StationArgs;
use anyhow::{Context, Result, bail};
use guard_adapters::flight::FlightEnd;
use guard_adapters::flight::clock::wall_now;
use guard_adapters::service::records;
use guard_adapters::service::watchdog::{Keeper, Watchdog};
use guard_core::schedule::{Calendar, Compressed, Wake};
use guard_core::sun::Night;
use guard_core::time::{Duration, Timestamp};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// What `guard run` was asked beyond its config.
pub struct RunOpts {
    /// Stop after this many nights (simulator runs, tests).
    pub nights: Option<u32>,
    /// The loop's own watchdog limit where systemd's is not set, seconds.
    pub watchdog_s: f64,
    /// Fault injection: each night's control loop hangs this many wall
    /// seconds after it starts (the watchdog's test).
    pub hang_after_s: Option<f64>,
}

/// Wall seconds between tries when the vehicle cannot be flown (no link,
/// a refused start).
const RETRY_S: f64 = 10.0;
/// Wall seconds between looks at a drone left away from its pad: the
/// first, and the longest as they double.
const AWAY_RETRY_S: (f64, f64) = (60.0, 600.0);

/// The service's time: the wall clock's, or a simulator's calendar.
enum ServiceClock {
    Wall,
    Sim { anchor: SimAnchor, scale: f64 },
}

/// A simulator calendar's anchor: mission time `mission_us` was the wall
/// clock's `wall_us`; the first night starts at `epoch_us`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
struct SimAnchor {
    wall_us: i64,
    mission_us: i64,
    epoch_us: i64,
}

impl ServiceClock {
    fn now(&self) -> Timestamp {
        match self {
            ServiceClock::Wall => wall_now(),
            ServiceClock::Sim { anchor, scale } => {
                let wall = wall_now().since(Timestamp(anchor.wall_us)).as_secs_f64();
                Timestamp(anchor.mission_us) + Duration::from_secs_f64(wall * scale)
            }
        }
    }

    fn scale(&self) -> f64 {
        match self {
            ServiceClock::Wall => 1.0,
            ServiceClock::Sim { scale, .. } => *scale,
        }
    }
}

/// The simulator calendar's anchor, in the records folder.
const SIM_CLOCK: &str = "sim-clock.json";
/// The places learned as clutter, kept from night to night.
const CLUTTER_MAP: &str = "clutter-map.json";

/// The simulator's anchor from the records folder, or a new one whose
/// first night starts after `lead`.
fn sim_anchor(dir: &Path, lead: Duration) -> Result<SimAnchor> {
    let path = dir.join(SIM_CLOCK);
    if path.exists() {
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        return serde_json::from_str(&text)
            .with_context(|| format!("{} is not a simulator clock", path.display()));
    }
    let now = wall_now();
    let a = SimAnchor {
        wall_us: now.0,
        mission_us: now.0,
        epoch_us: (now + lead + Duration::from_secs(5)).0,
    };
    std::fs::write(&path, serde_json::to_string(&a)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(a)
}

/// Sleeps until the service's clock reaches `until`, feeding the watchdog.
fn sleep_until(clock: &ServiceClock, until: Timestamp, wd: &Watchdog) {
    loop {
        wd.feed();
        let left = until.since(clock.now()).as_secs_f64() / clock.scale();
        if left <= 0.0 {
            return;
        }
        std::thread::sleep(std::time::Duration::from_secs_f64(left.min(1.0)));
    }
}

fn sleep_wall(s: f64, wd: &Watchdog) {
    let end = std::time::Instant::now() + std::time::Duration::from_secs_f64(s);
    while std::time::Instant::now() < end {
        wd.feed();
        std::thread::sleep(std::time::Duration::from_millis(500));
    }
}

/// The night's record and event log: `DATE.mcap` and `DATE.jsonl`, with
/// `-2`, `-3`... for a night started again.
fn night_files(dir: &Path, night: &Night) -> (PathBuf, PathBuf) {
    let mut k = 1;
    loop {
        let stem = if k == 1 {
            night.date.to_string()
        } else {
            format!("{}-{k}", night.date)
        };
        let (rec, log) = (
            dir.join(format!("{stem}.mcap")),
            dir.join(format!("{stem}.jsonl")),
        );
        if !rec.exists() && !log.exists() {
            return (rec, log);
        }
        k += 1;
    }
}

/// A stretch of time in words: minutes under two hours, else hours.
fn span(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s.abs() < 7200.0 {
        format!("{:.1} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}

fn say(wd: &Watchdog, text: &str) {
    eprintln!("guard run: {text}");
    wd.status(text);
}

/// Run `guard run`.
pub fn run(config: &Path, o: &RunOpts) -> Result<()> {
    let c = ServiceConfig::read(config)?;
    if o.watchdog_s.is_nan() || o.watchdog_s <= 0.0 {
        bail!("--watchdog-s must be more than 0");
    }
    let (farm, farm_text) = crate::files::read_farm_and_text(&c.farm.map)?;
    std::fs::create_dir_all(&c.records.dir).with_context(|| {
        format!(
            "cannot create the records folder {}",
            c.records.dir.display()
        )
    })?;
    let lead = Duration::from_secs_f64(c.schedule.lead_min * 60.0);
    let (clock, cal) = match &c.sim {
        Some(s) => {
            let anchor = sim_anchor(&c.records.dir, lead)?;
            let cal = Calendar::Compressed(Compressed {
                epoch: Timestamp(anchor.epoch_us),
                night: Duration::from_secs_f64(s.night_h * 3600.0),
                day: Duration::from_secs_f64(s.day_h * 3600.0),
            });
            (
                ServiceClock::Sim {
                    anchor,
                    scale: s.time_scale,
                },
                cal,
            )
        }
        None => (
            ServiceClock::Wall,
            Calendar::Sun {
                lat_deg: farm.frame.origin.lat_deg,
                lon_deg: farm.frame.origin.lon_deg,
                season: c.season()?,
            },
        ),
    };
    let wd = Watchdog::start(std::time::Duration::from_secs_f64(o.watchdog_s));
    wd.ready();
    say(
        &wd,
        &format!(
            "{}: farm '{}', drone {}, link {}, records {} (budget {:.0} MB), watchdog {}",
            config.display(),
            farm.name,
            c.farm.drone,
            c.link.url,
            c.records.dir.display(),
            c.records.budget_mb,
            match wd.keeper() {
                Keeper::Systemd(l) => format!("systemd's ({:.0} s)", l.as_secs_f64()),
                Keeper::Own(l) => format!("the loop's own ({:.0} s)", l.as_secs_f64()),
            }
        ),
    );
    // The station lives as long as the service: by day it shows the last
    // night and refuses commands, saying why.
    let station = match station_args(&c)? {
        Some(s) => {
            let hub = guard_station::Hub::new();
            let (station, orders) = crate::station::start_station(&s, hub.clone(), None)?;
            let orders = Arc::new(std::sync::Mutex::new(orders));
            Some((station, Attached { hub, orders }))
        }
        None => None,
    };
    let asleep = |why: &str| {
        if let Some((station, att)) = &station {
            station.close_orders(&format!("GUARD is not flying: {why}"));
            att.hub
                .publish_line("service", serde_json::json!({ "text": why }));
            // What was sent before the doors closed is not kept for dusk.
            if let Ok(o) = att.orders.lock() {
                while o.try_recv().is_ok() {}
            }
        }
    };
    let budget = (c.records.budget_mb * 1e6) as u64;
    let mut nights_done = 0u32;
    // A person took the drone: GUARD stays down until this dawn.
    let mut handed_over_until: Option<Timestamp> = None;
    let mut away_retry_s = AWAY_RETRY_S.0;
    loop {
        let now = clock.now();
        let wake = guard_core::schedule::wake(&cal, now, lead).context("the service's calendar")?;
        let night = match wake {
            Wake::Sleep { until, night } => {
                let why = format!(
                    "sleeping until {:.0} min before the dusk of {} (in {})",
                    lead.as_secs_f64() / 60.0,
                    night.date,
                    span(until.since(now))
                );
                say(&wd, &why);
                asleep(&why);
                sleep_until(&clock, until, &wd);
                continue;
            }
            Wake::Fly(night) => night,
        };
        if let Some(dawn) = handed_over_until.filter(|d| now < *d) {
            let why = "a person has the drone tonight: staying on the ground until dawn";
            say(&wd, why);
            asleep(why);
            sleep_until(&clock, dawn, &wd);
            continue;
        }
        // The simulator's calendar and the clutter map are kept whatever
        // the budget.
        let anchor = c.records.dir.join(SIM_CLOCK);
        let clutter = c.records.dir.join(CLUTTER_MAP);
        match records::rotate(
            &c.records.dir,
            budget,
            &[anchor.as_path(), clutter.as_path()],
        ) {
            Ok(gone) if !gone.is_empty() => say(
                &wd,
                &format!(
                    "records over budget: removed the {} oldest ({:.1} MB)",
                    gone.len(),
                    gone.iter().map(|k| k.bytes).sum::<u64>() as f64 / 1e6
                ),
            ),
            Ok(_) => {}
            Err(e) => say(&wd, &format!("{e}: records not rotated")),
        }
        let (record, log) = night_files(&c.records.dir, &night);
        say(
            &wd,
            &format!(
                "the night of {}: dusk in {}, dawn in {}; log {}",
                night.date,
                span(night.dusk.since(now)),
                span(night.dawn.since(now)),
                log.display()
            ),
        );
        let att = station.as_ref().map(|(s, att)| {
            s.open_orders();
            att.clone()
        });
        let args = fly_args(&c, &farm_text, &clock, &night, record, log, &wd, o, att)?;
        let flown = crate::fly_cmd::run(&farm, &args);
        if flown.is_err() {
            asleep("the night's flight ended early; the service tries again");
        }
        match flown {
            Ok(FlightEnd::NightDone { laps } | FlightEnd::Done { laps }) => {
                nights_done += 1;
                away_retry_s = AWAY_RETRY_S.0;
                say(
                    &wd,
                    &format!("the night of {} is over: {laps} lap(s), docked", night.date),
                );
                if o.nights.is_some_and(|n| nights_done >= n) {
                    say(
                        &wd,
                        &format!("{nights_done} night(s) flown, as asked: stopping"),
                    );
                    wd.stop();
                    return Ok(());
                }
            }
            Ok(FlightEnd::HandedOver { cause }) => {
                say(
                    &wd,
                    &format!(
                        "PX4 had the drone ({cause:?}) and it is on the pad: not flown again tonight"
                    ),
                );
                handed_over_until = Some(night.dawn);
            }
            Ok(FlightEnd::DryRun { .. }) => {}
            Err(e) => match e.downcast_ref::<Stopped>() {
                Some(s) => {
                    say(&wd, &format!("{s}; looking again in {away_retry_s:.0} s"));
                    sleep_wall(away_retry_s, &wd);
                    away_retry_s = (away_retry_s * 2.0).min(AWAY_RETRY_S.1);
                }
                None => {
                    say(&wd, &format!("{e:#}; trying again in {RETRY_S:.0} s"));
                    sleep_wall(RETRY_S, &wd);
                }
            },
        }
    }
}

/// The station's settings from `[station]`, if there is one.
fn station_args(c: &ServiceConfig) -> Result<Option<StationArgs>> {
    Ok(match &c.station {
        Some(s) => Some(StationArgs {
            listen: s.address.parse().map_err(|e| {
                anyhow::anyhow!("[station] address {}: {e} (e.g. 0.0.0.0:8780)", s.address)
            })?,
            token: None,
            token_file: Some(s.token_file.clone()),
            max_clients: crate::station::MAX_CLIENTS,
            max_clients_per_addr: crate::station::MAX_CLIENTS_PER_ADDR,
            tls: false,
            tls_cert: None,
            tls_dir: Some(
                s.tls_dir
                    .clone()
                    .unwrap_or_else(|| c.records.dir.join("station-tls")),
            ),
            insecure_plain_http: false,
            allow_host: s.allow_host.clone(),
        }),
        None => None,
    })
}

/// One night's `guard fly`, feeding the service's station if it has one.
#[allow(clippy::too_many_arguments)]
fn fly_args(
    c: &ServiceConfig,
    farm_text: &str,
    clock: &ServiceClock,
    night: &Night,
    record: PathBuf,
    log: PathBuf,
    wd: &Arc<Watchdog>,
    o: &RunOpts,
    station: Option<Attached>,
) -> Result<FlyArgs> {
    let model = c
        .detector
        .model
        .clone()
        .unwrap_or_else(|| crate::fly_cmd::default_model(c.camera.device.is_some()));
    Ok(FlyArgs {
        link: c.link.url.clone(),
        plan: c.farm.plan.clone(),
        laps: None,
        dock: c.dock.url.clone(),
        signing_key: c.link.signing_key_file.clone(),
        no_signing: !c.link.signing,
        dry_run: false,
        scenario: c.farm.scenario.clone(),
        drone: c.farm.drone,
        drones: c.farm.drones,
        window_h: None,
        time_scale: clock.scale(),
        log: Some(log),
        max_home_offset_m: c.link.max_home_offset_m,
        connect_timeout_s: c.link.connect_timeout_s,
        system_id: c.link.system_id,
        upload_mission: false,
        frames: c.camera.frames.clone(),
        frames_loop: c.camera.frames_loop,
        camera: c.camera.device.clone(),
        camera_size: c.camera.size.clone(),
        sim_camera: c.camera.sim_light.clone(),
        sim_deer: c
            .sim
            .as_ref()
            .and_then(|s| s.deer_seed.map(|seed| (seed, s.deer_date.clone()))),
        sim_deer_render: c.sim.as_ref().is_some_and(|s| s.deer_render),
        landing_trace: false,
        fps: c.camera.fps.unwrap_or(4.0),
        model,
        allow_unproven_model: c.detector.allow_unproven_model,
        serve: None,
        station,
        record: c.records.flight_record.then_some(record),
        farm_geojson: farm_text.to_string(),
        night: Some((night.dusk, night.dawn)),
        start_at: matches!(clock, ServiceClock::Sim { .. }).then(|| clock.now()),
        watchdog: Some(wd.clone()),
        hang_after_s: o.hang_after_s,
        records_optional: true,
        clutter_map: Some(c.records.dir.join(CLUTTER_MAP)),
    })
}
