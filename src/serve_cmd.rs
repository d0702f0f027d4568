//! `guard serve`: the ground station (`guard-station`) over a twin night
//! run at a chosen speed-up, or over a finished season's report. (A real
//! flight is watched with `guard fly --serve`, the station attached to
//! the flight's own driver.)
//!
//! The twin night here is the very night `guard night` runs: the world is
//! paced in pieces (`World::run_until`), which gives the same run, so
//! watching changes nothing; only an operator's command does, and the
//! event log says when it was heard.

use crate::files::write_file;
use crate::station::{StationArgs, operator_input, start_station, station_map};
use anyhow::{Context, Result, bail};
use guard_adapters::record::RecordWriter;
use guard_core::farm::Farm;
use guard_core::mission::Assignment;
use guard_core::time::{Date, Duration, Timestamp};
use guard_station::Hub;
use guard_station::hub::MediaFile;
use guard_twin::{RunConfig, World};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// What `guard serve` was asked.
pub struct ServeArgs {
    /// The station.
    pub station: StationArgs,
    /// Run a twin night.
    pub twin: bool,
    /// Drones.
    pub drones: usize,
    /// Seed.
    pub seed: u64,
    /// Scenario file.
    pub scenario: Option<PathBuf>,
    /// The evening.
    pub date: Date,
    /// Virtual seconds per wall second.
    pub speed: f64,
    /// Write the event log, the command log and the night's summary here.
    pub out: Option<PathBuf>,
    /// A `guard season` output folder to show as the report.
    pub report: Option<PathBuf>,
    /// Exit once the night is over (else keep serving until killed).
    pub exit_when_done: bool,
    /// Render the camera's frames (with deer) for the page.
    pub frames: bool,
    /// Write the night's flight record (MCAP) here.
    pub record: Option<PathBuf>,
    /// The farm map's text, for the record.
    pub farm_geojson: String,
}

/// Refuses a symbolic link in a report folder: the station serves the
/// folder's own files, never what a link points at.
fn no_symlink(path: &Path) -> Result<()> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => bail!(
            "--report: {} is a symbolic link; the station serves only the report folder's own files (copy the file in instead)",
            path.display()
        ),
        _ => Ok(()),
    }
}

/// A season folder's summary and plots, as the report.
fn read_report(dir: &Path) -> Result<(Value, BTreeMap<String, MediaFile>)> {
    let path = dir.join("summary.json");
    no_symlink(&path)?;
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "--report {}: no summary.json (is it a `guard season --out` folder?)",
            dir.display()
        )
    })?;
    let summary: Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    let mut files = BTreeMap::new();
    let entries =
        std::fs::read_dir(dir).with_context(|| format!("cannot list {}", dir.display()))?;
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        if name.ends_with(".svg") {
            no_symlink(&e.path())?;
            let bytes = std::fs::read(e.path())
                .with_context(|| format!("cannot read {}", e.path().display()))?;
            files.insert(
                name,
                MediaFile {
                    content_type: "image/svg+xml",
                    bytes: Arc::new(bytes),
                },
            );
        }
    }
    Ok((summary, files))
}

/// Run `guard serve`.
pub fn run(farm: &Farm, a: &ServeArgs) -> Result<()> {
    if !a.twin && a.report.is_none() {
        bail!(
            "guard serve needs --twin (a simulated night) or --report DIR (a finished season); to watch a real flight, run `guard fly --serve ADDR`"
        );
    }
    if !(a.speed.is_finite() && a.speed > 0.0 && a.speed <= 100_000.0) {
        bail!("--speed {}: expected a speed-up in (0, 100000]", a.speed);
    }
    let hub = Hub::new();
    let report = a.report.as_deref().map(read_report).transpose()?;
    if let Some(out) = &a.out {
        std::fs::create_dir_all(out)
            .with_context(|| format!("cannot create folder {}", out.display()))?;
    }
    let command_log = a.out.as_ref().map(|o| o.join("commands.jsonl"));
    if !a.twin {
        return serve_report(farm, a, hub, report.unwrap_or_default(), command_log);
    }
    let (sc, weather) = crate::season_cmd::read_scenario(a.scenario.as_deref())?;
    if weather.is_some() {
        bail!(
            "guard serve --twin runs the scenario's seeded weather; a weather.csv is not supported here"
        );
    }
    if a.drones == 0 {
        bail!("--drones must be at least 1");
    }
    let mut pc = sc.plan.clone();
    pc.drones = a.drones;
    let plan = guard_core::plan::plan(farm, &pc).context("planning the farm")?;
    let tours: Vec<Assignment> = (0..plan.drones.len())
        .filter_map(|i| Assignment::from_plan(&plan, farm, i))
        .collect();
    let mut map = station_map(farm, &tours);
    map["camera"] = json!(sc.mission.camera);
    hub.set_setup("twin", tours.len(), map);
    if let Some((summary, files)) = report {
        hub.publish_report(summary, files);
    }
    let cfg = RunConfig {
        from: a.date,
        to: a.date,
        seed: a.seed,
        with_drones: true,
        trace_night: None,
        keep_log: true,
        record_missions: a.record.is_some(),
    };
    // The latest camera moments with deer in the field, so the one whose
    // frame gave the mission boxes can be drawn.
    type Moments = std::collections::VecDeque<guard_twin::CameraMoment>;
    let moments: std::rc::Rc<std::cell::RefCell<Moments>> = Default::default();
    let tap = moments.clone();
    let mut world = World::new(farm, &plan, &sc, cfg)
        .map_err(anyhow::Error::msg)?
        .on_camera_frame(move |m| {
            if !m.deer.is_empty() {
                let mut q = tap.borrow_mut();
                q.push_back(m.clone());
                if q.len() > 64 {
                    q.pop_front();
                }
            }
        });
    let (frames_tx, frames_rx) = std::sync::mpsc::channel::<(Timestamp, usize, Vec<u8>)>();
    let mut painter = if a.frames {
        FramePainter::spawn(farm, sc.mission.camera, hub.clone(), frames_tx)
    } else {
        None
    };
    let mut record = match &a.record {
        Some(path) => Some(crate::twin_record::create(
            path,
            farm,
            &a.farm_geojson,
            &tours,
            &sc,
        )?),
        None => None,
    };
    let mut log_file = match &a.out {
        Some(o) => {
            let p = o.join("events.jsonl");
            Some(
                std::fs::File::create(&p)
                    .with_context(|| format!("cannot write the event log {}", p.display()))?,
            )
        }
        None => None,
    };
    let (station, orders) = start_station(&a.station, hub.clone(), command_log)?;
    let mut flush =
        |world: &mut World, hub: &Hub, record: &mut Option<RecordWriter>| -> Result<()> {
            let bytes = match record {
                Some(r) => crate::twin_record::drain(world, r),
                None => world.take_log(),
            };
            if bytes.is_empty() {
                return Ok(());
            }
            if let Some(f) = &mut log_file {
                f.write_all(&bytes)
                    .and_then(|()| f.flush())
                    .context("writing the event log")?;
            }
            hub.publish_log(&bytes);
            Ok(())
        };
    // Noon to just before dusk at full speed: nothing flies by day.
    let mut t = world.now();
    while world.patrol_window().is_none() {
        t = t + Duration::from_secs(3600);
        if !world.run_until(t) {
            bail!("the twin ended before the night began");
        }
    }
    let (dusk, dawn) = world.patrol_window().unwrap_or((t, t));
    let start = dusk - Duration::from_secs(30);
    world.run_until(start);
    flush(&mut world, &hub, &mut record)?;
    let end = dawn + Duration::from_secs(15 * 60);
    eprintln!(
        "twin: {} drone(s), {} seed {}, dusk {} to dawn {}, at {}x: {:.1} min of wall time",
        tours.len(),
        a.date,
        a.seed,
        clock(dusk),
        clock(dawn),
        a.speed,
        end.since(start).as_secs_f64() / a.speed / 60.0
    );
    let wall0 = Instant::now();
    let mut last_state = Instant::now() - std::time::Duration::from_secs(1);
    let mut running = true;
    while running {
        let target = start + Duration::from_secs_f64(wall0.elapsed().as_secs_f64() * a.speed);
        let target = if target > end { end } else { target };
        running = match &mut record {
            // A record gets the drones' state every second of the night.
            Some(r) => crate::twin_record::run_until(&mut world, target, r),
            None => world.run_until(target),
        } && target < end;
        while let Ok(o) = orders.try_recv() {
            let at = world.now();
            match world.operator(o.drone, operator_input(o.request)) {
                Ok(()) => eprintln!(
                    "[{}] operator #{} from {}: {:?} to drone {}",
                    clock(at),
                    o.id,
                    o.from,
                    o.request,
                    o.drone
                ),
                Err(e) => eprintln!("operator #{}: {e}", o.id),
            }
        }
        flush(&mut world, &hub, &mut record)?;
        if last_state.elapsed() >= std::time::Duration::from_millis(200) || !running {
            last_state = Instant::now();
            let view = world.view();
            if let Some(p) = &mut painter {
                let mut q = moments.borrow_mut();
                for (d, dr) in view.drones.iter().enumerate() {
                    if let Some(f) = &dr.last_frame
                        && let Some(k) = q.iter().position(|m| m.drone == d && m.time == f.taken_at)
                        && let Some(m) = q.remove(k)
                    {
                        p.offer(m);
                    }
                }
                q.clear();
            }
            if let Some(r) = &mut record {
                while let Ok((t, drone, jpeg)) = frames_rx.try_recv() {
                    r.camera_image(t, drone, &jpeg, "jpeg");
                }
            }
            hub.publish_state(&view);
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    flush(&mut world, &hub, &mut record)?;
    let outcome = world.into_outcome();
    if let Some(r) = &mut record {
        while let Ok((t, drone, jpeg)) = frames_rx.try_recv() {
            r.camera_image(t, drone, &jpeg, "jpeg");
        }
    }
    if let (Some(r), Some(path)) = (record.take(), &a.record) {
        let n = r.finish()?;
        eprintln!("flight record {} ({n} messages)", path.display());
    }
    station.close_orders(&format!(
        "the night is over (dawn was at {}): the drones take no more commands",
        clock(dawn)
    ));
    drop(orders);
    let summary = night_summary(&outcome, a.seed, tours.len())?;
    eprintln!("twin: the night is over: {summary}");
    if let Some(o) = &a.out {
        write_file(
            &o.join("summary.json"),
            &(serde_json::to_string_pretty(&summary)? + "\n"),
        )?;
    }
    hub.publish_report(summary, BTreeMap::new());
    if a.exit_when_done {
        drop(station);
        return Ok(());
    }
    eprintln!("station: the night is over; still serving, Ctrl-C to stop");
    loop {
        std::thread::park();
    }
}

/// Serves a finished season's report alone, until killed.
fn serve_report(
    farm: &Farm,
    a: &ServeArgs,
    hub: Arc<Hub>,
    (summary, files): (Value, BTreeMap<String, MediaFile>),
    command_log: Option<PathBuf>,
) -> Result<()> {
    hub.set_setup("report", 0, station_map(farm, &[]));
    hub.publish_report(summary, files);
    let (station, _orders) = start_station(&a.station, hub, command_log)?;
    station.close_orders(
        "this station shows a finished season's report: there is no drone to command",
    );
    eprintln!("station: showing the report; Ctrl-C to stop");
    loop {
        std::thread::park();
    }
}

/// The night's row of `guard night`'s nights.csv (violations flattened),
/// with the seed, the drones and the event log's hash.
fn night_summary(outcome: &guard_twin::world::Outcome, seed: u64, drones: usize) -> Result<Value> {
    let mut summary = match outcome.nights.first() {
        Some(n) => serde_json::to_value(n)?,
        None => json!({}),
    };
    if let Value::Object(m) = &mut summary {
        if let Some(Value::Object(v)) = m.remove("violations") {
            for (k, x) in v {
                m.insert(format!("violations_{k}"), x);
            }
        }
        m.insert("seed".into(), json!(seed));
        m.insert("drones".into(), json!(drones));
        m.insert("event_log_lines".into(), json!(outcome.log_lines));
        m.insert("event_log_sha256".into(), json!(outcome.log_sha256));
    }
    Ok(summary)
}

/// Draws the twin camera's frames for the station: the latest sensing
/// moment with deer, at most one a second, on a thread of its own (a
/// lavapipe frame takes tens of milliseconds), published with the boxes
/// the twin's sensing gave the mission.
struct FramePainter {
    tx: std::sync::mpsc::SyncSender<guard_twin::CameraMoment>,
    last: Instant,
}

impl FramePainter {
    /// Starts the renderer; `None` (said on stderr) when it cannot draw.
    fn spawn(
        farm: &Farm,
        intr: guard_core::camera::Intrinsics,
        hub: Arc<Hub>,
        done: std::sync::mpsc::Sender<(Timestamp, usize, Vec<u8>)>,
    ) -> Option<FramePainter> {
        use guard_render::{Renderer, Style};
        let r = match Renderer::new(intr) {
            Ok(r) => r,
            Err(e) => {
                eprintln!("station: no camera images (the renderer cannot start: {e}); boxes only");
                return None;
            }
        };
        let (tx, rx) = std::sync::mpsc::sync_channel::<guard_twin::CameraMoment>(1);
        let farm = farm.clone();
        std::thread::Builder::new()
            .name("station-frames".into())
            .spawn(move || {
                let model = r.load_farm(&farm, &Style::default());
                while let Ok(m) = rx.recv() {
                    let deer = crate::twin_camera::deer_of(&m);
                    let light = crate::twin_camera::light_of(&m);
                    let jpeg = r
                        .render(&model, &deer, &m.pose, &light)
                        .map_err(|e| e.to_string())
                        .and_then(|f| crate::jpeg::encode(f.width, f.height, &f.rgb));
                    match jpeg {
                        // One JPEG for the page and the record alike.
                        Ok(jpeg) => {
                            let _ = done.send((m.time, m.drone + 1, jpeg.clone()));
                            hub.publish_frame(
                                jpeg,
                                "image/jpeg",
                                json!({ "taken_at": m.time, "drone": m.drone + 1, "deer": m.deer.len() }),
                            )
                        }
                        Err(e) => eprintln!("station: a camera frame failed: {e}"),
                    }
                }
            })
            .ok()?;
        Some(FramePainter {
            tx,
            last: Instant::now() - std::time::Duration::from_secs(2),
        })
    }

    /// Hands over a moment unless one was drawn less than a second ago or
    /// the painter is busy.
    fn offer(&mut self, m: guard_twin::CameraMoment) {
        if self.last.elapsed() >= std::time::Duration::from_secs(1) && self.tx.try_send(m).is_ok() {
            self.last = Instant::now();
        }
    }
}

/// A time of day, UTC.
fn clock(t: Timestamp) -> String {
    let s = t.0.div_euclid(1_000_000).rem_euclid(86_400);
    format!("{:02}:{:02}:{:02}Z", s / 3600, (s / 60) % 60, s % 60)
}
