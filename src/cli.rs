//! Command-line arguments and dispatch.

use crate::files::{read_farm, read_farm_and_text};
use crate::plan_opts::PlanOpts;
use anyhow::{Result, bail};
use clap::{Args, CommandFactory, FromArgMatches, Parser, Subcommand};
use std::path::PathBuf;

/// GUARD: an autonomous drone that keeps deer off small farms.
#[derive(Parser, Debug)]
#[command(name = "guard", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Plan energy-efficient coverage tours over a farm (or `plan compare`).
    Plan(Box<PlanCmd>),
    /// Simulate a season dusk to dawn in the digital twin and report it.
    Season(Box<SeasonCmd>),
    /// Simulate one night with its full trace.
    Night(Box<NightCmd>),
    /// Fly a real drone: the mission core against PX4 over MAVLink 2.
    Fly(Box<FlyCmd>),
    /// The season, unattended: the drone computer's service, night after
    /// night, from one config file (see packaging/guard.toml).
    Run(RunCmd),
    /// Check a night's prerequisites for `guard run CONFIG`: the link and
    /// signing, PX4's parameters, home against the dock, the dock, the
    /// camera, the detector, the disk and the clock.
    Doctor {
        /// The service's config (TOML).
        config: PathBuf,
        /// Listen to PX4 for at most this long, seconds.
        #[arg(long, default_value_t = 10.0)]
        listen_s: f64,
    },
    /// The ground station: a web page over a twin night (or a season's
    /// report), live, with the operator's commands.
    Serve(Box<ServeCmd>),
    /// Replay a flight record (MCAP) through this build of the core and
    /// check that it decides the same; or (`--twin`) run a twin night with
    /// the camera rendered and the detector in the loop.
    Replay(Box<ReplayCmd>),
    /// Find deer in images with the ONNX detector (JSON, annotated PNGs).
    Detect(Box<crate::detect_cmd::DetectArgs>),
    /// Find the dock's ArUco tag in images (ids, subpixel corners, pose).
    Tag(Box<crate::tag_cmd::TagArgs>),
    /// Score the detector on a labelled dataset (mAP, PR, F1, recall), and
    /// calibrate the twin's sensing table from it.
    Eval(Box<crate::eval_cmd::EvalArgs>),
    /// Synthetic camera images of the farm with deer: datasets and views.
    Render {
        #[command(subcommand)]
        command: Box<crate::render_cmd::RenderCmd>,
    },
    /// Farm maps: check one and print what GUARD reads from it.
    Farm {
        #[command(subcommand)]
        command: FarmCmd,
    },
}

#[derive(Args, Debug)]
struct RunCmd {
    /// The service's config (TOML).
    config: PathBuf,
    /// Stop after this many nights (simulator runs, tests).
    #[arg(long)]
    nights: Option<u32>,
    /// Where systemd's watchdog is not set, the loop's own: end the
    /// process when the control loop has not run for this long, seconds.
    #[arg(long, default_value_t = 30.0)]
    watchdog_s: f64,
    /// Fault injection for tests: the control loop hangs this many wall
    /// seconds into each night.
    #[arg(long, hide = true)]
    inject_hang_after_s: Option<f64>,
}

#[derive(Subcommand, Debug)]
enum FarmCmd {
    /// Validate a GeoJSON farm map and summarise it in the local frame.
    Check {
        /// The farm map (GeoJSON).
        farm: PathBuf,
    },
}

#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
struct PlanCmd {
    #[command(subcommand)]
    sub: Option<PlanSub>,
    /// The farm map (GeoJSON).
    #[arg(required = true)]
    farm: Option<PathBuf>,
    #[command(flatten)]
    opts: PlanOpts,
    #[command(flatten)]
    out: PlanOut,
}

#[derive(Subcommand, Debug)]
enum PlanSub {
    /// Reproduce the paper's experiment: seeded trials of every solver for
    /// one and two drones, a table and a bar chart.
    Compare {
        /// The farm map (GeoJSON).
        farm: PathBuf,
        #[command(flatten)]
        opts: PlanOpts,
        /// Trials per solver (the paper: 30).
        #[arg(long, default_value_t = 30)]
        trials: usize,
        /// Where to write compare.json, compare.csv and compare.svg.
        #[arg(long, default_value = "out/compare")]
        out_dir: PathBuf,
    },
}

/// Options of the twin's runs.
#[derive(Args, Debug)]
struct TwinOpts {
    /// The farm map (GeoJSON).
    #[arg(long)]
    farm: PathBuf,
    /// Number of drones (one station each).
    #[arg(long, default_value_t = 1)]
    drones: usize,
    /// Seed of every random stream.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Scenario file (TOML); the defaults are documented in
    /// fixtures/scenarios/default.toml.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
}

#[derive(Args, Debug)]
struct SeasonCmd {
    #[command(flatten)]
    twin: TwinOpts,
    /// First evening, YYYY-MM-DD (the farmer plants mid-April).
    #[arg(long, default_value = "2025-04-15")]
    from: String,
    /// Last evening, YYYY-MM-DD (last harvest end of October).
    #[arg(long, default_value = "2025-10-31")]
    to: String,
    /// Night whose battery trace and track are plotted (default: the middle one).
    #[arg(long)]
    trace: Option<String>,
}

#[derive(Args, Debug)]
struct NightCmd {
    #[command(flatten)]
    twin: TwinOpts,
    /// The evening, YYYY-MM-DD.
    #[arg(long)]
    date: String,
    /// Also write the night as a flight record (MCAP, for Foxglove and
    /// `guard replay`).
    #[arg(long)]
    record: Option<PathBuf>,
}

/// Where the station listens, how, and who may command.
#[derive(Args, Debug)]
struct StationOpts {
    /// The operator's token for commands (at least 16 characters). On the
    /// command line every local user can read it (/proc/PID/cmdline):
    /// prefer GUARD_STATION_TOKEN or --token-file. Default: a fresh one,
    /// printed once.
    #[arg(long)]
    token: Option<String>,
    /// The operators' tokens, one a line: `NAME TOKEN` (the log records
    /// NAME as who sent a command) or a token alone. Readable by its owner
    /// only.
    #[arg(long, value_name = "FILE")]
    token_file: Option<PathBuf>,
    /// Live page clients at most.
    #[arg(long, default_value_t = crate::station::MAX_CLIENTS)]
    max_clients: usize,
    /// Live page clients from one address at most.
    #[arg(long, default_value_t = crate::station::MAX_CLIENTS_PER_ADDR)]
    max_clients_per_addr: usize,
    /// Serve HTTPS even on loopback (beyond loopback it is the default).
    #[arg(long)]
    tls: bool,
    /// The TLS certificate chain (PEM), with --tls-key; default: a
    /// self-signed one kept in --tls-dir.
    #[arg(long, value_name = "PEM", requires = "tls_key")]
    tls_cert: Option<PathBuf>,
    /// The TLS private key (PEM), with --tls-cert.
    #[arg(long, value_name = "PEM", requires = "tls_cert")]
    tls_key: Option<PathBuf>,
    /// Where the self-signed certificate is made on first start and kept
    /// (default: $XDG_STATE_HOME/guard/station-tls, or
    /// ~/.local/state/guard/station-tls).
    #[arg(long, value_name = "DIR")]
    tls_dir: Option<PathBuf>,
    /// Serve plain HTTP beyond loopback: the token and the farm cross the
    /// network in clear, and anyone who sees one command can send their own.
    #[arg(long)]
    insecure_plain_http: bool,
    /// A name the station answers to beyond addresses and `localhost`
    /// (the Host a browser sends, e.g. guard.farm.lan); repeatable.
    #[arg(long, value_name = "NAME")]
    allow_host: Vec<String>,
}

impl StationOpts {
    fn args(self, listen: &str) -> Result<crate::station::StationArgs> {
        Ok(crate::station::StationArgs {
            listen: listen.parse().map_err(|e| {
                anyhow::anyhow!("listen address {listen}: {e} (e.g. 127.0.0.1:8780)")
            })?,
            token: self.token,
            token_file: self.token_file,
            max_clients: self.max_clients,
            max_clients_per_addr: self.max_clients_per_addr,
            tls: self.tls,
            tls_cert: self.tls_cert.zip(self.tls_key),
            tls_dir: self.tls_dir,
            insecure_plain_http: self.insecure_plain_http,
            allow_host: self.allow_host,
        })
    }
}

#[derive(Args, Debug)]
struct ReplayCmd {
    /// A flight record (`guard fly --record`, `guard night --record`).
    record: Option<PathBuf>,
    /// Run a twin night with the camera rendered and the ONNX detector in
    /// place of the sensing table.
    #[arg(long)]
    twin: bool,
    /// The farm map (GeoJSON), with --twin.
    #[arg(long)]
    farm: Option<PathBuf>,
    /// The evening, YYYY-MM-DD.
    #[arg(long, default_value = "2025-07-01")]
    date: String,
    /// Seed of every random stream.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Scenario file (TOML).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Hours of the night from dusk.
    #[arg(long, default_value_t = 1.0)]
    window_h: f64,
    /// The detector model (ONNX); its card gives the threshold.
    #[arg(long, default_value = "fixtures/models/deer-yolov8n.onnx")]
    model: PathBuf,
    /// Output folder: the video, the event log, the report.
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Args, Debug)]
struct ServeCmd {
    /// The farm map (GeoJSON).
    #[arg(long)]
    farm: PathBuf,
    /// Run a twin night and show it live.
    #[arg(long)]
    twin: bool,
    /// The evening, YYYY-MM-DD.
    #[arg(long, default_value = "2025-07-01")]
    date: String,
    /// Number of drones (one station each).
    #[arg(long, default_value_t = 1)]
    drones: usize,
    /// Seed of every random stream.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Scenario file (TOML).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Speed-up: seconds of the twin's night per second of wall time.
    #[arg(long, default_value_t = 30.0)]
    speed: f64,
    /// Address to listen on (loopback unless told otherwise).
    #[arg(long, default_value = "127.0.0.1:8780")]
    listen: String,
    #[command(flatten)]
    station: StationOpts,
    /// Write the event log, the command log and the night's summary here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Show this `guard season --out` folder's summary and plots.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Exit when the night is over, instead of serving on.
    #[arg(long)]
    exit_when_done: bool,
    /// Do not render the camera's frames (the page shows the boxes only).
    #[arg(long)]
    no_frames: bool,
    /// Write the night's flight record here (MCAP, for Foxglove and
    /// `guard replay`).
    #[arg(long)]
    record: Option<PathBuf>,
}

#[derive(Args, Debug)]
struct FlyCmd {
    /// MAVLink link: udpin:0.0.0.0:14540 (PX4 SITL's onboard link),
    /// udpout:HOST:PORT, tcp:HOST:PORT or serial:/dev/ttyTHS1:921600.
    #[arg(long)]
    link: String,
    /// The farm map (GeoJSON).
    #[arg(long)]
    farm: PathBuf,
    /// A plan written by `guard plan` (default: plan the farm now).
    #[arg(long)]
    plan: Option<PathBuf>,
    /// Fly this many laps of the tour, then land on the dock and stop.
    #[arg(long)]
    laps: Option<u64>,
    /// The dock controller: tcp:HOST:PORT or serial:DEVICE:BAUD.
    #[arg(long)]
    dock: Option<String>,
    /// MAVLink 2 signing key: a file of 32 bytes or 64 hex digits.
    #[arg(long)]
    signing_key: Option<PathBuf>,
    /// Fly without MAVLink signing.
    #[arg(long)]
    no_signing: bool,
    /// Connect, upload the geofence, check home, print what would happen; never arm.
    #[arg(long)]
    dry_run: bool,
    /// Scenario file (its [plan], [mission] and [landing] sections are used).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Which drone of the plan, from 1.
    #[arg(long, default_value_t = 1)]
    drone: usize,
    /// Drones on the farm, when the plan is made at start (default: the
    /// scenario's [plan] drones); every drone must be given the same.
    #[arg(long)]
    drones: Option<usize>,
    /// Patrol from now for this many hours instead of dusk to dawn.
    #[arg(long)]
    window_h: Option<f64>,
    /// Simulator speed factor; must match the simulator's (1 for a real drone).
    #[arg(long, default_value_t = 1.0)]
    time_scale: f64,
    /// Write the event log (the twin's JSONL format) to this file.
    #[arg(long)]
    log: Option<PathBuf>,
    /// Keep the places learned as clutter (deterrence flights that found
    /// nothing there) in this JSON file: read at start, written as they
    /// are learned, so that the next flight does not chase them again.
    #[arg(long)]
    clutter_map: Option<PathBuf>,
    /// Refuse to fly when PX4's home is farther than this from the station, metres.
    #[arg(long, default_value_t = 5.0)]
    max_home_offset_m: f64,
    /// Give up when PX4 is not heard within this many seconds.
    #[arg(long, default_value_t = 30.0)]
    connect_timeout_s: f64,
    /// PX4's MAVLink system id (MAV_SYS_ID; SITL's instance i is i + 1).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=254))]
    system_id: u8,
    /// Also upload the tour as a PX4 mission (take-off, waypoints, return),
    /// a fall-back for flight without offboard.
    #[arg(long)]
    upload_mission: bool,
    /// Camera frames from a folder of PNG/JPEG images or a video file
    /// (.mjpeg, .y4m), for bench tests and recorded flights, run through
    /// the detector.
    #[arg(long, conflicts_with = "camera")]
    frames: Option<PathBuf>,
    /// Start the frames again after the last one.
    #[arg(long)]
    frames_loop: bool,
    /// A live V4L2 camera (e.g. /dev/video0), run through the detector.
    #[arg(long)]
    camera: Option<PathBuf>,
    /// The size to ask the camera for, WIDTHxHEIGHT (default: its current one).
    #[arg(long, requires = "camera")]
    camera_size: Option<String>,
    /// PX4 SITL only: a simulated downward camera, rendered from the
    /// simulator's true pose in this light (day, dusk or night), with which
    /// GUARD lands on the dock's tag (precision landing).
    #[arg(long, value_name = "LIGHT")]
    sim_camera: Option<String>,
    /// PX4 SITL only: a hardware-in-the-loop twin. The twin's deer (drawn
    /// with this seed) come in, graze and flee from the vehicle as the
    /// simulator flies it, and the patrol camera sees them through the
    /// scenario's sensing table from the simulator's true pose.
    #[arg(long, value_name = "SEED")]
    sim_deer: Option<u64>,
    /// The twin's night whose deer --sim-deer brings (YYYY-MM-DD; in the
    /// scenario's season).
    #[arg(long, value_name = "DATE", default_value = "2025-07-01")]
    sim_deer_date: String,
    /// With --sim-deer: frames with a deer in view are rendered from the
    /// simulator's true pose and run through the detector (--model), not
    /// drawn from the sensing table; as many as this machine can draw and
    /// detect, up to the scenario's frame rate.
    #[arg(long, requires = "sim_deer")]
    sim_deer_render: bool,
    /// With --sim-camera: write each step of the landing's servo to the
    /// log (for tuning it from a flight).
    #[arg(long, requires = "sim_camera")]
    landing_trace: bool,
    /// Camera frames a second given to the detector.
    #[arg(long, default_value_t = 4.0)]
    fps: f64,
    /// The detector model (ONNX); its card beside it gives the threshold
    /// (and the tiling). Default: with --camera, the low-camera model, the
    /// one with a figure on real photographs; else the patrol model.
    #[arg(long)]
    model: Option<PathBuf>,
    /// With --camera: fly a model whose card has no figure on real
    /// photographs (refused otherwise: it may be blind to real deer).
    #[arg(long, requires = "camera")]
    allow_unproven_model: bool,
    /// Attach the ground station: serve its page at this address (e.g.
    /// 127.0.0.1:8780) while flying; commands need the token.
    #[arg(long)]
    serve: Option<String>,
    /// Write a flight record here (MCAP, for Foxglove and `guard replay`).
    #[arg(long)]
    record: Option<PathBuf>,
    #[command(flatten)]
    station: StationOpts,
}

fn parse_date(flag: &str, s: &str) -> Result<guard_core::time::Date> {
    s.parse()
        .map_err(|e: String| anyhow::anyhow!("--{flag}: {e}"))
}

#[derive(Args, Debug)]
struct PlanOut {
    /// Write the plan JSON here instead of standard output.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Write plan.json, drone-N.plan, plan.geojson and plan.svg here.
    #[arg(long)]
    out_dir: Option<PathBuf>,
    /// Write the QGroundControl .plan here (drone number appended for more
    /// than one drone).
    #[arg(long)]
    qgc: Option<PathBuf>,
    /// Write the tours as GeoJSON here.
    #[arg(long)]
    geojson: Option<PathBuf>,
    /// Write an SVG picture here.
    #[arg(long)]
    svg: Option<PathBuf>,
}

/// What `guard --version` prints after the version: the commit, the
/// default patrol model (where this guard finds it) and its card's
/// threshold, a live camera's default model, and the optional features
/// built in.
fn long_version() -> String {
    let features = if cfg!(feature = "v4l2") {
        "v4l2"
    } else {
        "none"
    };
    format!(
        "{}\ncommit {}\nmodel {} (the patrol's default on rendered and recorded frames), threshold {}\nlive camera model {} (the one with a figure on real photographs)\nfeatures {features}",
        env!("CARGO_PKG_VERSION"),
        env!("GUARD_COMMIT"),
        crate::fly_cmd::default_model(false).display(),
        env!("GUARD_MODEL_THRESHOLD"),
        crate::fly_cmd::default_model(true).display(),
    )
}

/// Parses the process's arguments (exits with clap's message on bad ones).
/// Every subcommand takes negative numbers as values, so `--threshold -0.5`
/// reaches the range check instead of reading as an unknown flag `-0`.
///
/// With `GUARD_CHECK_ARGS=1` in the environment it stops there: a command
/// line that parses exits 0 having done nothing (how `tests/docs_commands.rs`
/// checks the documented commands that need a drone or hours of CPU).
pub fn parse() -> Cli {
    let cmd = negatives_everywhere(
        Cli::command().long_version(&*Box::leak(long_version().into_boxed_str())),
    );
    let cli = Cli::from_arg_matches(&cmd.get_matches()).unwrap_or_else(|e| e.exit());
    if std::env::var_os("GUARD_CHECK_ARGS").is_some_and(|v| v == "1") {
        std::process::exit(0);
    }
    cli
}

/// `allow_negative_numbers` on a command and all its subcommands.
fn negatives_everywhere(mut cmd: clap::Command) -> clap::Command {
    let names: Vec<String> = cmd
        .get_subcommands()
        .map(|s| s.get_name().to_string())
        .collect();
    for n in names {
        cmd = cmd.mut_subcommand(n, negatives_everywhere);
    }
    cmd.allow_negative_numbers(true)
}

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Detect(a) => crate::detect_cmd::run(*a),
        Command::Eval(a) => crate::eval_cmd::run(*a),
        Command::Tag(a) => crate::tag_cmd::run(*a),
        Command::Render { command } => crate::render_cmd::run(*command),
        Command::Plan(p) => match p.sub {
            Some(PlanSub::Compare {
                farm,
                opts,
                trials,
                out_dir,
            }) => {
                let f = read_farm(&farm)?;
                crate::compare::run(&f, &opts, trials, &out_dir)
            }
            None => {
                let Some(farm) = p.farm else {
                    bail!("guard plan needs a farm map: guard plan FARM.geojson");
                };
                let f = read_farm(&farm)?;
                let cfg = p.opts.config()?;
                crate::plan_cmd::run(
                    &f,
                    &cfg,
                    crate::plan_cmd::Outputs {
                        out: p.out.out,
                        out_dir: p.out.out_dir,
                        qgc: p.out.qgc,
                        geojson: p.out.geojson,
                        svg: p.out.svg,
                    },
                )
            }
        },
        Command::Season(c) => {
            let f = read_farm(&c.twin.farm)?;
            let args = crate::season_cmd::SeasonArgs {
                drones: c.twin.drones,
                from: parse_date("from", &c.from)?,
                to: parse_date("to", &c.to)?,
                seed: c.twin.seed,
                scenario: c.twin.scenario,
                out: c.twin.out,
                trace: c
                    .trace
                    .as_deref()
                    .map(|t| parse_date("trace", t))
                    .transpose()?,
                full_trace: false,
            };
            crate::season_cmd::run(&f, &args)
        }
        Command::Night(c) => {
            let (f, farm_text) = read_farm_and_text(&c.twin.farm)?;
            let date = parse_date("date", &c.date)?;
            let args = crate::season_cmd::SeasonArgs {
                drones: c.twin.drones,
                from: date,
                to: date,
                seed: c.twin.seed,
                scenario: c.twin.scenario,
                out: c.twin.out,
                trace: Some(date),
                full_trace: true,
            };
            let scenario = args.scenario.clone();
            crate::season_cmd::run(&f, &args)?;
            match &c.record {
                Some(path) => crate::twin_record::record_night(
                    &f,
                    &farm_text,
                    scenario.as_deref(),
                    c.twin.drones,
                    date,
                    c.twin.seed,
                    path,
                )
                .map(|_| ()),
                None => Ok(()),
            }
        }
        Command::Replay(c) => {
            let c = *c;
            match (c.record, c.twin) {
                (Some(record), false) => crate::replay_cmd::run(&record),
                (None, true) => {
                    let Some(farm) = c.farm else {
                        bail!("guard replay --twin needs --farm FARM.geojson");
                    };
                    let Some(out) = c.out else {
                        bail!("guard replay --twin needs --out DIR");
                    };
                    let f = read_farm(&farm)?;
                    crate::closed_loop::run(
                        &f,
                        &crate::closed_loop::ClosedLoopArgs {
                            date: parse_date("date", &c.date)?,
                            seed: c.seed,
                            scenario: c.scenario,
                            window_h: c.window_h,
                            model: c.model,
                            out,
                        },
                    )
                }
                (Some(_), true) => bail!("give a record or --twin, not both"),
                (None, false) => {
                    bail!(
                        "guard replay needs a record (FILE.mcap) or --twin (a night with the camera in the loop)"
                    )
                }
            }
        }
        Command::Serve(c) => {
            let c = *c;
            let (f, farm_text) = read_farm_and_text(&c.farm)?;
            crate::serve_cmd::run(
                &f,
                &crate::serve_cmd::ServeArgs {
                    station: c.station.args(&c.listen)?,
                    twin: c.twin,
                    drones: c.drones,
                    seed: c.seed,
                    scenario: c.scenario,
                    date: parse_date("date", &c.date)?,
                    speed: c.speed,
                    out: c.out,
                    report: c.report,
                    exit_when_done: c.exit_when_done,
                    frames: !c.no_frames,
                    record: c.record,
                    farm_geojson: farm_text,
                },
            )
        }
        Command::Fly(c) => {
            let c = *c;
            let (f, farm_text) = read_farm_and_text(&c.farm)?;
            let serve = match &c.serve {
                Some(addr) => Some(c.station.args(addr)?),
                None => None,
            };
            let model = c
                .model
                .clone()
                .unwrap_or_else(|| crate::fly_cmd::default_model(c.camera.is_some()));
            crate::fly_cmd::run(
                &f,
                &crate::fly_cmd::FlyArgs {
                    link: c.link,
                    plan: c.plan,
                    laps: c.laps,
                    dock: c.dock,
                    signing_key: c.signing_key,
                    no_signing: c.no_signing,
                    dry_run: c.dry_run,
                    scenario: c.scenario,
                    drone: c.drone,
                    drones: c.drones,
                    window_h: c.window_h,
                    time_scale: c.time_scale,
                    log: c.log,
                    max_home_offset_m: c.max_home_offset_m,
                    connect_timeout_s: c.connect_timeout_s,
                    system_id: c.system_id,
                    upload_mission: c.upload_mission,
                    frames: c.frames,
                    frames_loop: c.frames_loop,
                    camera: c.camera,
                    camera_size: c.camera_size,
                    sim_camera: c.sim_camera,
                    sim_deer: c.sim_deer.map(|s| (s, c.sim_deer_date.clone())),
                    sim_deer_render: c.sim_deer_render,
                    landing_trace: c.landing_trace,
                    fps: c.fps,
                    model,
                    allow_unproven_model: c.allow_unproven_model,
                    serve,
                    station: None,
                    record: c.record,
                    farm_geojson: farm_text,
                    night: None,
                    start_at: None,
                    watchdog: None,
                    hang_after_s: None,
                    records_optional: false,
                    clutter_map: c.clutter_map,
                },
            )
            .map(|_| ())
        }
        Command::Doctor { config, listen_s } => crate::doctor_cmd::run(&config, listen_s),
        Command::Run(c) => crate::run_cmd::run(
            &c.config,
            &crate::run_cmd::RunOpts {
                nights: c.nights,
                watchdog_s: c.watchdog_s,
                hang_after_s: c.inject_hang_after_s,
            },
        ),
        Command::Farm {
            command: FarmCmd::Check { farm },
        } => {
            let f = read_farm(&farm)?;
            let (lo, hi) = f.boundary.bounds();
            println!("farm '{}': valid", f.name);
            println!(
                "  origin {:.6} N {:.6} E; field {:.1} m x {:.1} m, {:.2} ha, {} hole(s)",
                f.frame.origin.lat_deg,
                f.frame.origin.lon_deg,
                hi.x - lo.x,
                hi.y - lo.y,
                f.boundary.area_m2() / 1e4,
                f.boundary.holes.len()
            );
            for o in &f.obstacles {
                println!("  obstacle '{}' ({:?}, {} m)", o.name, o.kind, o.height_m);
            }
            for z in &f.no_fly {
                println!("  no-fly zone '{}'", z.name);
            }
            for z in &f.non_observable {
                println!("  non-observable zone '{}'", z.name);
            }
            for s in &f.stations {
                println!(
                    "  station {} at ({:.2}, {:.2}) m",
                    s.id, s.position.x, s.position.y
                );
            }
            Ok(())
        }
    }
}
