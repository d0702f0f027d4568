//! `guard doctor CONFIG`: a night's prerequisites, checked on the drone's
//! computer before the service flies, each with what is wrong and how to
//! fix it: the config, the farm and the plan, the records folder and its
//! free disk, the clock, the MAVLink link and its signing, the PX4
//! parameters GUARD's rules rely on (read over MAVLink), PX4's home
//! against the dock, the dock controller, the camera, and the detector's
//! runtime and execution provider. It reads and listens; it never arms,
//! uploads or sets anything. Exits 2 (a refused command) when any check
//! fails.

use crate::fly_cmd;
use crate::service_config::ServiceConfig;
use anyhow::{Result, bail};
use guard_adapters::dock::DockCodec;
use guard_adapters::flight::clock::wall_now;
use guard_adapters::px4::codec::Codec;
use guard_adapters::px4::link::Link;
use guard_adapters::px4::params::{RULES, Verdict};
use guard_adapters::px4::survey::Survey;
use guard_core::mission::Input;
use std::path::Path;

/// The checks' lines, and how many failed or warned.
#[derive(Default)]
struct Findings {
    fails: usize,
    warns: usize,
}

impl Findings {
    fn say(&mut self, v: Verdict, what: &str, text: &str) {
        let tag = match v {
            Verdict::Ok => "ok  ",
            Verdict::Warn => {
                self.warns += 1;
                "warn"
            }
            Verdict::Fail => {
                self.fails += 1;
                "FAIL"
            }
        };
        println!("{tag}  {what}: {text}");
    }
}

/// Free bytes on the file system holding `dir` (POSIX `df -Pk`).
fn free_bytes(dir: &Path) -> Option<u64> {
    let out = std::process::Command::new("df")
        .arg("-Pk")
        .arg(dir)
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    let kb: u64 = text
        .lines()
        .nth(1)?
        .split_whitespace()
        .nth(3)?
        .parse()
        .ok()?;
    Some(kb * 1024)
}

/// Run `guard doctor`.
pub fn run(config: &Path, listen_s: f64) -> Result<()> {
    let c = ServiceConfig::read(config)?;
    let mut f = Findings::default();
    f.say(Verdict::Ok, "config", &config.display().to_string());
    // The farm and the plan: where the dock is.
    let station = match crate::files::read_farm(&c.farm.map) {
        Ok(farm) => {
            let sc = crate::season_cmd::read_scenario(c.farm.scenario.as_deref());
            match sc.and_then(|(sc, _)| {
                fly_cmd::assignment(
                    &farm,
                    c.farm.plan.as_deref(),
                    &sc,
                    c.farm.drone,
                    c.farm.drones,
                )
            }) {
                Ok(a) => {
                    f.say(
                        Verdict::Ok,
                        "farm",
                        &format!(
                            "'{}', drone {} from ({:.1}, {:.1}), {} waypoints",
                            farm.name,
                            c.farm.drone,
                            a.station_m.x,
                            a.station_m.y,
                            a.tour_m.len()
                        ),
                    );
                    Some((farm, a.station_m))
                }
                Err(e) => {
                    f.say(Verdict::Fail, "plan", &format!("{e:#}"));
                    None
                }
            }
        }
        Err(e) => {
            f.say(Verdict::Fail, "farm", &format!("{e:#}"));
            None
        }
    };
    check_records(&c, &mut f);
    // Our clock: the sun's times come from it.
    let now = wall_now();
    let year = now.date().year;
    if (2025..2100).contains(&year) {
        f.say(Verdict::Ok, "clock", &format!("{} UTC", now.date()));
    } else {
        f.say(
            Verdict::Fail,
            "clock",
            &format!("this computer says the year is {year}: the night's times would be wrong; set the clock (NTP, or an RTC battery)"),
        );
    }
    check_px4(&c, station.as_ref(), listen_s, &mut f)?;
    check_dock(&c, &mut f);
    check_camera(&c, &mut f);
    check_detector(&c, &mut f);
    println!("guard doctor: {} fault(s), {} warning(s)", f.fails, f.warns);
    if f.fails > 0 {
        bail!("{} check(s) failed: fix them before a night", f.fails);
    }
    Ok(())
}

fn check_records(c: &ServiceConfig, f: &mut Findings) {
    let dir = &c.records.dir;
    let probe = dir.join(".guard-doctor");
    let writable = std::fs::create_dir_all(dir)
        .and_then(|()| std::fs::write(&probe, b"x"))
        .and_then(|()| std::fs::remove_file(&probe));
    if let Err(e) = writable {
        f.say(
            Verdict::Fail,
            "records",
            &format!(
                "cannot write in {}: {e}; make it the service user's",
                dir.display()
            ),
        );
        return;
    }
    let budget = (c.records.budget_mb * 1e6) as u64;
    match free_bytes(dir) {
        Some(free) if free >= budget => f.say(
            Verdict::Ok,
            "records",
            &format!(
                "{}: {:.0} MB free, budget {:.0} MB",
                dir.display(),
                free as f64 / 1e6,
                c.records.budget_mb
            ),
        ),
        Some(free) => f.say(
            Verdict::Warn,
            "records",
            &format!(
                "{}: {:.0} MB free, under the budget of {:.0} MB: the disk may fill before the budget does (a full disk drops the record, never the flight); lower budget_mb or free space",
                dir.display(),
                free as f64 / 1e6,
                c.records.budget_mb
            ),
        ),
        None => f.say(Verdict::Warn, "records", "free space unknown"),
    }
}

fn check_px4(
    c: &ServiceConfig,
    station: Option<&(guard_core::farm::Farm, glam::DVec2)>,
    listen_s: f64,
    f: &mut Findings,
) -> Result<()> {
    let key = match &c.link.signing_key_file {
        Some(p) => match fly_cmd::read_key(p) {
            Ok(k) => Some(k),
            Err(e) => {
                f.say(Verdict::Fail, "signing", &format!("{e:#}"));
                return Ok(());
            }
        },
        None => None,
    };
    let mut link = match Link::open(&c.link.url) {
        Ok(l) => l,
        Err(e) => {
            f.say(Verdict::Fail, "link", &format!("{}: {e}", c.link.url));
            return Ok(());
        }
    };
    let mut codec = Codec::new(245, 191, key);
    let names: Vec<&'static str> = RULES.iter().map(|r| r.name).collect();
    let mut survey = Survey::new(c.link.system_id, &names);
    let start = std::time::Instant::now();
    let limit = listen_s.min(c.link.connect_timeout_s).max(1.0);
    let (mut refused, mut first_refusal) = (0u64, None::<String>);
    while start.elapsed().as_secs_f64() < limit && !survey.complete() {
        for m in survey.poll_transmit(wall_now()) {
            let _ = link.send(&codec.encode(&m));
        }
        if let Some(bytes) = link.recv(std::time::Duration::from_millis(50)) {
            codec.push(&bytes);
            while let Some(r) = codec.next_frame() {
                match r {
                    Ok((h, m)) => survey.handle_message(wall_now(), h.system_id, &m),
                    Err(e) => {
                        refused += 1;
                        first_refusal.get_or_insert(e.to_string());
                    }
                }
            }
        }
    }
    let r = survey.report();
    let signing = if key.is_some() {
        "signed"
    } else {
        "unsigned (signing off)"
    };
    let Some((mode, armed)) = &r.heartbeat else {
        f.say(
            Verdict::Fail,
            "link",
            &format!(
                "no PX4 heartbeat on {} within {limit:.0} s{}: is PX4 on, the cable or port right{}?",
                c.link.url,
                first_refusal
                    .map(|e| format!("; {refused} frame(s) refused, the first: {e}"))
                    .unwrap_or_default(),
                if key.is_some() {
                    ", and PX4's signing key the same as signing_key_file"
                } else {
                    ""
                }
            ),
        );
        return Ok(());
    };
    f.say(
        Verdict::Ok,
        "link",
        &format!(
            "PX4 on {}, {signing}: {mode}, {}",
            c.link.url,
            if *armed { "armed" } else { "disarmed" }
        ),
    );
    for rule in &RULES {
        match r.params.get(rule.name) {
            Some(v) => {
                let (verdict, why) = (rule.judge)(*v);
                let fix = if verdict == Verdict::Ok {
                    String::new()
                } else {
                    format!("; GUARD wants {} (param set {} ...)", rule.want, rule.name)
                };
                // PX4's floats are f32: shown as such.
                let shown = format!("{}", *v as f32);
                f.say(verdict, rule.name, &format!("{shown}: {why}{fix}"));
            }
            None => f.say(
                Verdict::Fail,
                rule.name,
                &format!("not read within {limit:.0} s: is this PX4 (1.14 or later)?"),
            ),
        }
    }
    match (&r.home, station) {
        (Some(home), Some((farm, st))) => {
            let off = farm.frame.to_local(*home).distance(*st);
            if off <= c.link.max_home_offset_m {
                f.say(
                    Verdict::Ok,
                    "home",
                    &format!(
                        "PX4's home is {off:.1} m from the dock (limit {:.1} m)",
                        c.link.max_home_offset_m
                    ),
                );
            } else {
                f.say(
                    Verdict::Fail,
                    "home",
                    &format!(
                        "PX4's home is {off:.1} m from the dock (limit {:.1} m): is the drone on its pad, and the map's station where the dock is?",
                        c.link.max_home_offset_m
                    ),
                );
            }
        }
        (None, _) if r.on_ground == Some(false) || *armed => f.say(
            Verdict::Warn,
            "home",
            "the drone is not disarmed on the ground: its home is checked on the pad",
        ),
        (None, _) => f.say(Verdict::Fail, "home", "PX4 sent no position on the ground"),
        (Some(_), None) => {}
    }
    match r.clock_us {
        Some((px4_us, ours)) => {
            let d = (px4_us as f64 - ours.0 as f64).abs() / 1e6;
            if d <= 5.0 {
                f.say(Verdict::Ok, "PX4's clock", &format!("{d:.1} s from ours"));
            } else {
                f.say(
                    Verdict::Warn,
                    "PX4's clock",
                    &format!(
                        "{d:.0} s from ours: one of them is wrong (PX4 takes its time from GPS)"
                    ),
                );
            }
        }
        None => f.say(Verdict::Warn, "PX4's clock", "PX4 sent no SYSTEM_TIME"),
    }
    Ok(())
}

fn check_dock(c: &ServiceConfig, f: &mut Findings) {
    let Some(url) = &c.dock.url else {
        f.say(
            Verdict::Warn,
            "dock",
            "no dock controller: the pad is taken as the pad, and nothing charges",
        );
        return;
    };
    let link = match Link::open(url) {
        Ok(l) => l,
        Err(e) => {
            f.say(Verdict::Fail, "dock", &format!("{url}: {e}"));
            return;
        }
    };
    let mut codec = DockCodec::new();
    let start = std::time::Instant::now();
    while start.elapsed().as_secs_f64() < 5.0 {
        if let Some(bytes) = link.recv(std::time::Duration::from_millis(100)) {
            for r in codec.push(&bytes) {
                match r {
                    Ok(Input::Dock(d)) => {
                        f.say(
                            Verdict::Ok,
                            "dock",
                            &format!(
                                "{url}: contacts {}, charger {:?}, pack {:.0} C{}",
                                if d.contacts_ok { "closed" } else { "open" },
                                d.charger,
                                d.pack_temperature_c,
                                if d.thermal_fuse_open {
                                    ", THERMAL FUSE OPEN"
                                } else {
                                    ""
                                }
                            ),
                        );
                        return;
                    }
                    Ok(_) => {}
                    Err(e) => {
                        f.say(Verdict::Fail, "dock", &format!("{url}: {e}"));
                        return;
                    }
                }
            }
        }
    }
    f.say(
        Verdict::Fail,
        "dock",
        &format!("{url}: no STATUS line within 5 s: is the dock controller on, and this its port?"),
    );
}

fn check_camera(c: &ServiceConfig, f: &mut Findings) {
    let cam = &c.camera;
    if let Some(dev) = &cam.device {
        if dev.exists() {
            f.say(Verdict::Ok, "camera", &dev.display().to_string());
        } else {
            f.say(
                Verdict::Fail,
                "camera",
                &format!(
                    "{} does not exist: is the camera plugged in (v4l2-ctl --list-devices)?",
                    dev.display()
                ),
            );
        }
    } else if let Some(p) = &cam.frames {
        let v = if p.exists() {
            Verdict::Ok
        } else {
            Verdict::Fail
        };
        f.say(v, "camera", &format!("recorded frames {}", p.display()));
    } else if let Some(light) = &cam.sim_light {
        match guard_render::LightKind::parse(light) {
            Ok(_) => f.say(
                Verdict::Ok,
                "camera",
                &format!("the simulator's downward camera, {light} light"),
            ),
            Err(e) => f.say(Verdict::Fail, "camera", &format!("sim_light: {e}")),
        }
    } else {
        f.say(
            Verdict::Warn,
            "camera",
            "none: the drone patrols without seeing deer",
        );
    }
}

fn check_detector(c: &ServiceConfig, f: &mut Findings) {
    if c.camera.device.is_none() && c.camera.frames.is_none() {
        return;
    }
    let model = c
        .detector
        .model
        .clone()
        .unwrap_or_else(|| fly_cmd::default_model(c.camera.device.is_some()));
    match guard_adapters::onnx::Detector::load(&model, Default::default()) {
        Ok(det) => f.say(
            Verdict::Ok,
            "detector",
            &format!("{} on {}", model.display(), det.provider()),
        ),
        Err(e) => {
            f.say(
                Verdict::Fail,
                "detector",
                &format!(
                    "{}: {e} (is ONNX Runtime installed: ORT_DYLIB_PATH?)",
                    model.display()
                ),
            );
            return;
        }
    }
    if c.camera.device.is_some() {
        match fly_cmd::unproven_on_real(&model) {
            Ok(None) => {}
            Ok(Some(why)) if c.detector.allow_unproven_model => f.say(
                Verdict::Warn,
                "detector",
                &format!("{why}; allowed by the config"),
            ),
            Ok(Some(why)) => f.say(
                Verdict::Fail,
                "detector",
                &format!("{why}; a live camera needs a model proven on real photographs"),
            ),
            Err(e) => f.say(Verdict::Fail, "detector", &format!("{e:#}")),
        }
    }
}
