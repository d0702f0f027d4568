//! `guard fly` against a test vehicle built on pymavlink (an independent
//! MAVLink implementation) that answers as PX4 does, on loopback, at 8x
//! speed: it takes off (the first OFFBOARD switch is refused and retried),
//! rides out a link loss, comes home on a low battery, recharges on the
//! dock through the dock controller's line protocol (which the test
//! vehicle also speaks), finishes a lap of the paper's farm and lands. Also: a dry run, and
//! signing that refuses an unsigned vehicle. And GUARD's takeover rules
//! against the vehicle's PX4-like failsafes: a blind landing after GPS
//! loss is never undone, PX4's battery return is left to finish, a pilot
//! always wins, a link-loss hold is taken back once.
//!
//! `scripts/test.sh` installs pymavlink into `.venv` and sets
//! GUARD_REQUIRE_PYMAVLINK=1, so these run in CI; run alone without it
//! they say why they are skipped.

mod common;

use std::process::{Command, Stdio};

use common::vehicle::*;

#[test]
fn flies_a_lap_through_a_refusal_a_link_loss_and_a_low_battery() {
    let Some(py) = python() else { return };
    let (port, dock_port) = (free_port(), free_tcp_port());
    let dock_arg = dock_port.to_string();
    let _sim = sim(
        &py,
        port,
        &[
            "--speed",
            "8",
            "--reject-first",
            "DO_SET_MODE",
            "--link-loss-at",
            "20",
            "--link-loss-for",
            "6",
            "--drain-pct-per-min",
            "35",
            "--dock-port",
            &dock_arg,
        ],
    );
    wait_for_dock(dock_port);
    let dir = common::tempdir("fly-lap");
    let log = dir.join("events.jsonl");
    let record = dir.join("flight.mcap");
    let out = fly(
        port,
        &[
            "--laps",
            "1",
            "--upload-mission",
            "--dock",
            &format!("tcp:127.0.0.1:{dock_port}"),
            "--no-signing",
            "--window-h",
            "2",
            "--time-scale",
            "8",
            "--log",
            &log.to_string_lossy(),
            "--record",
            &record.to_string_lossy(),
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "guard fly failed:\n{err}");
    // The flight's record replays through the core to the same commands.
    let replayed = common::run_ok(&["replay", &record.to_string_lossy()]);
    let text = String::from_utf8_lossy(&replayed.stdout);
    assert!(text.contains("calls replayed: the same"), "{text}");
    if common::venv_python("mcap", "GUARD_REQUIRE_PYMAVLINK").is_some() {
        let check = Command::new(&py)
            .arg(common::fixture("../scripts/check/check_mcap.py"))
            .arg(&record)
            .output()
            .expect("python runs");
        assert!(
            check.status.success(),
            "{}",
            String::from_utf8_lossy(&check.stderr)
        );
    }
    for needle in [
        "geofence accepted",
        "tour mission accepted (31 items)",
        "MAV_CMD_DO_SET_MODE: MAV_RESULT_TEMPORARILY_REJECTED",
        "\"fault\":\"link_lost\"",
        "\"cleared\",\"fault\":\"link_lost\"",
        "\"reason\":\"battery\"",
        "\"command\":\"start_charge\"",
        "\"event\":\"charge_started\"",
        "\"command\":\"stop_charge\"",
        "\"lap_complete\",\"laps\":1",
        "landed and disarmed",
        "done: 1 lap(s), on the pad",
    ] {
        assert!(
            err.contains(needle),
            "no '{needle}' in the decision log:\n{err}"
        );
    }
    let text = std::fs::read_to_string(&log).expect("event log");
    assert!(
        text.lines()
            .all(|l| serde_json::from_str::<serde_json::Value>(l).is_ok())
    );
    assert!(text.contains("\"event\":\"docked\""));
}

#[test]
fn dry_run_checks_and_never_arms() {
    let Some(py) = python() else { return };
    let port = free_port();
    let _sim = sim(&py, port, &["--speed", "1"]);
    let out = fly(port, &["--no-signing", "--dry-run", "--laps", "2"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("geofence accepted") && stdout.contains("nothing was armed"),
        "{stdout}"
    );
    assert!(!String::from_utf8_lossy(&out.stderr).contains("arming"));
}

#[test]
fn a_dry_run_says_whether_the_camera_sees_the_docks_tag() {
    let Some(py) = python() else { return };
    if common::venv_python("onnxruntime", "GUARD_REQUIRE_ONNX").is_none() {
        return;
    }
    let farm = paper();
    // Over the pad (station S1), 2 m up, looking down; and over the field.
    for (name, x, y, alt, needle) in [
        (
            "pad",
            "105",
            "150",
            "2",
            "the dock's tag (DICT_4X4_50 id 0) is in view",
        ),
        ("field", "60", "60", "15", "no dock tag (DICT_4X4_50)"),
    ] {
        let dir = common::tempdir(&format!("fly-dry-tag-{name}"));
        let out = common::run(&[
            "render",
            "frame",
            "--farm",
            &farm,
            "--x",
            x,
            "--y",
            y,
            "--alt",
            alt,
            "--pitch",
            "-90",
            "--out",
            &dir.join("frame0.png").to_string_lossy(),
        ]);
        if !common::rendered(&out) {
            return;
        }
        let port = free_port();
        let _sim = sim(&py, port, &["--speed", "1"]);
        let out = fly(
            port,
            &[
                "--no-signing",
                "--dry-run",
                "--frames",
                &dir.to_string_lossy(),
            ],
        );
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(stdout.contains(needle), "{name}: {stdout}");
        assert!(stdout.contains("nothing was armed"), "{stdout}");
    }
}

#[test]
fn signing_refuses_an_unsigned_vehicle_and_garbage_never_crashes() {
    let Some(py) = python() else { return };
    let dir = common::tempdir("fly-signing");
    let key = dir.join("key.hex");
    std::fs::write(
        &key,
        "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff\n",
    )
    .expect("key");
    let port = free_port();
    let _sim = sim(&py, port, &["--speed", "1"]);
    let out = fly(
        port,
        &[
            "--signing-key",
            &key.to_string_lossy(),
            "--dry-run",
            "--connect-timeout-s",
            "3",
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("unsigned frame refused") && err.contains("no heartbeat from PX4"),
        "{err}"
    );

    // Garbage on the link: errors are counted, nothing panics.
    let port = free_port();
    let spray = std::thread::spawn(move || {
        let s = std::net::UdpSocket::bind("127.0.0.1:0").expect("socket");
        let mut x: u32 = 12345;
        for _ in 0..400 {
            let mut buf = [0u8; 64];
            for b in &mut buf {
                x = x.wrapping_mul(1_103_515_245).wrapping_add(12_345);
                *b = (x >> 16) as u8;
            }
            buf[0] = 0xFD;
            let _ = s.send_to(&buf, ("127.0.0.1", port));
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
    });
    let out = fly(
        port,
        &["--no-signing", "--dry-run", "--connect-timeout-s", "3"],
    );
    let _ = spray.join();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("no heartbeat from PX4") && !err.contains("panicked"),
        "{err}"
    );

    let out = common::run(&["fly", "--link", "udpin:127.0.0.1:1", "--farm", &paper()]);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--signing-key"),
        "signing is on by default"
    );
}

#[test]
fn refuses_a_vehicle_whose_home_is_not_the_dock() {
    let Some(py) = python() else { return };
    let port = free_port();
    // About 95 m north of the station (argparse keeps the last --home).
    let _sim = sim(
        &py,
        port,
        &["--speed", "1", "--home", "44.85620,-92.81667,250"],
    );
    let out = fly(port, &["--no-signing", "--dry-run"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("from the station: refusing to fly"), "{err}");
}

#[test]
fn flies_with_a_camera_and_answers_the_deer_it_confirms() {
    let Some(py) = python() else { return };
    if common::venv_python("onnxruntime", "GUARD_REQUIRE_ONNX").is_none() {
        return;
    }
    // 640 x 640 frames (the camera model's size), rendered for the test.
    let frames = common::tempdir("fly-frames");
    let farm = paper();
    for (k, light) in ["day", "dusk", "night"].into_iter().enumerate() {
        let png = frames.join(format!("frame{k}.png"));
        let out = common::run(&[
            "render",
            "frame",
            "--farm",
            &farm,
            "--x",
            "60",
            "--y",
            "60",
            "--alt",
            "15",
            "--light",
            light,
            "--out",
            &png.to_string_lossy(),
        ]);
        if !common::rendered(&out) {
            return;
        }
    }
    // The frames as a Motion JPEG clip, the way a recorded flight comes
    // (written by OpenCV, as ffmpeg -f mjpeg would).
    let clip = frames.join("flight.mjpeg");
    let made = std::process::Command::new(&py)
        .args([
            "-c",
            "import sys, cv2\nwith open(sys.argv[1], 'wb') as f:\n    for p in sys.argv[2:]:\n        f.write(cv2.imencode('.jpg', cv2.imread(p))[1].tobytes())",
        ])
        .arg(&clip)
        .args((0..3).map(|k| frames.join(format!("frame{k}.png"))))
        .status()
        .is_ok_and(|s| s.success());
    assert!(made, "OpenCV wrote no clip");
    // Short deterrences: the phantom herd of the test head follows the
    // camera, so each one runs to its time limit.
    let scenario = frames.join("short-deterrence.toml");
    std::fs::write(&scenario, "[mission]\ndeter_max_s = 20.0\n").expect("scenario");
    let port = free_port();
    let _sim = sim(&py, port, &["--speed", "8"]);
    // The test head always sees two deer-sized boxes in the same pixels:
    // on the ground they land in the field ahead of the drone.
    let model = common::fixture("models/test/v8.onnx");
    let out = fly(
        port,
        &[
            "--laps",
            "1",
            "--no-signing",
            "--window-h",
            "2",
            "--time-scale",
            "8",
            "--frames",
            &clip.to_string_lossy(),
            "--frames-loop",
            "--model",
            &model.to_string_lossy(),
            "--scenario",
            &scenario.to_string_lossy(),
            "--record",
            &frames.join("flight.mcap").to_string_lossy(),
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "guard fly failed:\n{err}");
    // The record holds camera frames with deer (JPEG, decoded by OpenCV)
    // when the mcap library is there, and replays the same.
    if common::venv_python("mcap", "GUARD_REQUIRE_PYMAVLINK").is_some() {
        let check = Command::new(&py)
            .arg(common::fixture("../scripts/check/check_mcap.py"))
            .arg(frames.join("flight.mcap"))
            .arg("--images")
            .output()
            .expect("python runs");
        assert!(
            check.status.success(),
            "{}",
            String::from_utf8_lossy(&check.stderr)
        );
    }
    let replayed = common::run_ok(&["replay", &frames.join("flight.mcap").to_string_lossy()]);
    assert!(String::from_utf8_lossy(&replayed.stdout).contains("calls replayed: the same"));
    for needle in [
        "camera: frames from",
        "flight.mjpeg#",
        "deer detection(s) in",
        "\"event\":\"deer_confirmed\"",
        "\"command\":\"deterrent\"",
        "done: 1 lap(s), on the pad",
    ] {
        assert!(
            err.contains(needle),
            "no '{needle}' in the decision log:\n{err}"
        );
    }
    assert!(
        !err.contains("detector_silent"),
        "the detector watchdog tripped:\n{err}"
    );
}

#[test]
fn a_live_camera_refuses_a_model_blind_to_real_deer_unless_told() {
    // Checked on the ground, before any link: no vehicle needed.
    let farm = paper();
    let base = [
        "fly",
        "--link",
        "udpin:127.0.0.1:9",
        "--farm",
        &farm,
        "--no-signing",
        "--camera",
        "/dev/null",
    ];
    let patrol = common::fixture("models/deer-yolov8n.onnx");
    let patrol = patrol.to_string_lossy();
    let mut args = base.to_vec();
    args.extend(["--model", &patrol]);
    let out = common::run(&args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("its card gives mAP@0.5 0.000 on real photographs, under 0.5")
            && err.contains(
                "--model fixtures/models/deer-low-yolov5nu.onnx (the default with --camera)"
            ),
        "{err}"
    );
    // A model without a card is refused too.
    let head = common::fixture("models/test/v8.onnx");
    let head = head.to_string_lossy();
    let mut args = base.to_vec();
    args.extend(["--model", &head]);
    let err = String::from_utf8_lossy(&common::run(&args).stderr).into_owned();
    assert!(err.contains("it has no card"), "{err}");
    // Told to, it flies it with a warning (and goes on to the camera).
    args.push("--allow-unproven-model");
    let err = String::from_utf8_lossy(&common::run(&args).stderr).into_owned();
    assert!(
        err.contains("WARNING: --model") && err.contains("--allow-unproven-model asks"),
        "{err}"
    );
}

#[test]
fn a_detector_slower_than_the_camera_never_delays_the_setpoints() {
    let Some(py) = python() else { return };
    if common::venv_python("onnxruntime", "GUARD_REQUIRE_ONNX").is_none() {
        return;
    }
    // The slow test model takes 0.1-0.3 s a frame on two cores; the
    // camera gives 10 frames a second of mission time, at four times the
    // wall (not eight, so a busy machine's scheduling is not what is
    // measured).
    let dir = common::tempdir("fly-slow-detector");
    let report = dir.join("vehicle.json");
    let port = free_port();
    let _sim = sim(
        &py,
        port,
        &["--speed", "4", "--report", &report.to_string_lossy()],
    );
    std::thread::sleep(std::time::Duration::from_millis(700));
    let plan = short_plan(&dir);
    let frames = common::fixture("render");
    // The test head sees two deer in every frame: short deterrences.
    let scenario = dir.join("short-deterrence.toml");
    std::fs::write(&scenario, "[mission]\ndeter_max_s = 20.0\n").expect("scenario");
    let model = common::fixture("models/test/slow.onnx");
    let out = fly(
        port,
        &[
            "--laps",
            "1",
            "--no-signing",
            "--window-h",
            "1",
            "--time-scale",
            "4",
            "--plan",
            &plan,
            "--frames",
            &frames.to_string_lossy(),
            "--frames-loop",
            "--fps",
            "10",
            "--model",
            &model.to_string_lossy(),
            "--scenario",
            &scenario.to_string_lossy(),
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "guard fly failed:\n{err}");
    assert!(err.contains("done: 1 lap(s), on the pad"), "{err}");
    let r = sim_report(&report);
    // PX4 holds after 0.5 s without a setpoint; the stream is 20 Hz.
    let gap = r["setpoint_gap_max_s"].as_f64().expect("gap");
    assert!(
        gap > 0.0 && gap < 0.25,
        "the longest wait between setpoints was {gap} s:\n{err}"
    );
    assert_eq!(r["takeovers"], serde_json::json!([]), "{err}");
}

#[test]
fn a_hardware_in_the_loop_twin_sends_the_drone_at_the_twins_deer() {
    // The twin's deer (a night with many visits) in the patrol camera,
    // seen from the vehicle's truth: the mission confirms them from PX4's
    // estimate and flies at them, and the deer flee from where the vehicle
    // truly is.
    let Some(py) = python() else { return };
    let dir = common::tempdir("fly-sim-deer");
    let report = dir.join("vehicle.json");
    let port = free_port();
    let _sim = sim(
        &py,
        port,
        &["--speed", "8", "--report", &report.to_string_lossy()],
    );
    std::thread::sleep(std::time::Duration::from_millis(700));
    let scenario = dir.join("many-deer.toml");
    std::fs::write(&scenario, "[deer]\nvisits_per_night = 20.0\n").expect("scenario");
    let log = dir.join("events.jsonl");
    let out = fly(
        port,
        &[
            "--laps",
            "1",
            "--no-signing",
            "--window-h",
            "1",
            "--time-scale",
            "8",
            "--scenario",
            &scenario.to_string_lossy(),
            "--sim-deer",
            "3",
            "--log",
            &log.to_string_lossy(),
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "guard fly failed:\n{err}");
    assert!(
        err.contains("simulated world: the twin's deer of 2025-07-01 (seed 3)"),
        "{err}"
    );
    let kinds: Vec<String> = events_in(&log)
        .iter()
        .filter_map(|e| e["event"].as_str().map(str::to_string))
        .collect();
    for k in [
        "deer_confirmed",
        "deterrence_started",
        "deterrence_ended",
        "docked",
    ] {
        assert!(kinds.iter().any(|x| x == k), "no {k}: {kinds:?}\n{err}");
    }
    let summary = err
        .lines()
        .find(|l| l.contains("patrol frames,"))
        .unwrap_or_else(|| panic!("no world summary:\n{err}"));
    let frames: u64 = summary
        .split_whitespace()
        .nth(2)
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{summary}"));
    assert!(frames > 100, "{summary}");
    // Without --sim-deer-render no frame is drawn.
    assert!(!err.contains("frames with deer in view rendered"), "{err}");
    assert_eq!(
        sim_report(&report)["takeovers"],
        serde_json::json!([]),
        "{err}"
    );

    // Without a simulator's truth there is no world to see: refused with
    // a camera, which makes its own frames.
    let frames_dir = common::fixture("render");
    let refused = fly(
        port,
        &[
            "--no-signing",
            "--sim-deer",
            "3",
            "--frames",
            &frames_dir.to_string_lossy(),
        ],
    );
    assert!(!refused.status.success());
    assert!(
        String::from_utf8_lossy(&refused.stderr)
            .contains("--sim-deer makes the patrol camera's frames"),
        "{}",
        String::from_utf8_lossy(&refused.stderr)
    );
}

#[test]
fn a_hardware_in_the_loop_twin_renders_its_deer_for_the_detector() {
    // The same world with its deer drawn in pixels from the vehicle's
    // truth and run through the patrol detector: at 2x, so that this
    // machine's frames (a fifth of a second each) come often enough.
    let Some(py) = python() else { return };
    let dir = common::tempdir("fly-sim-deer-render");
    let report = dir.join("vehicle.json");
    let port = free_port();
    let _sim = sim(
        &py,
        port,
        &["--speed", "2", "--report", &report.to_string_lossy()],
    );
    std::thread::sleep(std::time::Duration::from_millis(700));
    let scenario = dir.join("many-deer.toml");
    std::fs::write(&scenario, "[deer]\nvisits_per_night = 20.0\n").expect("scenario");
    let log = dir.join("events.jsonl");
    let out = fly(
        port,
        &[
            "--laps",
            "1",
            "--no-signing",
            "--window-h",
            "1",
            "--time-scale",
            "2",
            "--scenario",
            &scenario.to_string_lossy(),
            "--sim-deer",
            "3",
            "--sim-deer-render",
            "--log",
            &log.to_string_lossy(),
        ],
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "guard fly failed:\n{err}");
    assert!(
        err.contains("rendered into the patrol camera from PX4 SITL's truth, detector"),
        "{err}"
    );
    // "simulated world: N frames with deer in view rendered, the detector
    // found something in M; ..."
    let summary = err
        .lines()
        .find(|l| l.contains("frames with deer in view rendered"))
        .unwrap_or_else(|| panic!("no rendering summary:\n{err}"));
    let words: Vec<&str> = summary.split_whitespace().collect();
    let drawn: u64 = words[2].parse().unwrap_or_else(|_| panic!("{summary}"));
    let found: u64 = words[14]
        .trim_end_matches(';')
        .parse()
        .unwrap_or_else(|_| panic!("{summary}"));
    // Which frames are drawn depends on how fast this machine draws and
    // detects (a fifth to a third of a second here), so this asks only that
    // frames were drawn and every one went through the detector. Whether
    // the detector finds the twin's rendered deer is asked with a fixed
    // seed and no clock by the closed-loop night (`record_replay.rs`).
    assert!(drawn >= 5, "{summary}");
    assert!(found <= drawn, "{summary}");
    let kinds: Vec<String> = events_in(&log)
        .iter()
        .filter_map(|e| e["event"].as_str().map(str::to_string))
        .collect();
    assert!(kinds.iter().any(|x| x == "docked"), "{kinds:?}\n{err}");
    assert_eq!(
        sim_report(&report)["takeovers"],
        serde_json::json!([]),
        "{err}"
    );
}

/// A lap against the vehicle with `faults`: the vehicle's report, the
/// event log and guard's output.
fn fly_with_faults(
    name: &str,
    faults: &[&str],
) -> Option<(
    serde_json::Value,
    Vec<serde_json::Value>,
    std::process::Output,
)> {
    fly_against(name, faults, &[])
}

fn takeover(ev: &[serde_json::Value]) -> &serde_json::Value {
    ev.iter()
        .find(|e| e["event"] == "takeover")
        .unwrap_or_else(|| panic!("no takeover in {ev:#?}"))
}

#[test]
fn a_blind_landing_after_gps_loss_is_never_undone() {
    let Some((rep, ev, out)) = fly_with_faults(
        "fly-gps-loss",
        &["--gps-loss-at", "40", "--gps-loss-for", "30"],
    ) else {
        return;
    };
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("put the drone down"), "{err}");
    let t = takeover(&ev);
    assert_eq!(t["cause"], "position_loss", "{t}");
    assert_eq!(t["mode"], "land");
    assert_eq!(t["answer"], "yield");
    assert!(ev.iter().any(|e| e["event"] == "landed_away"));
    // The vehicle took OFFBOARD and arming whenever asked: nobody asked.
    assert_eq!(rep["offboard_while_taken"], 0, "{rep}");
    assert_eq!(rep["arms_after_field_landing"], 0, "{rep}");
    assert_eq!(rep["final"]["armed"], false, "{rep}");
    assert!(
        rep["landed"][0]["from_home_m"].as_f64().unwrap_or(0.0) > 2.0,
        "{rep}"
    );
}

#[test]
fn px4s_battery_return_is_left_to_finish_then_the_lap_goes_on() {
    let Some((rep, ev, out)) = fly_with_faults(
        "fly-battery",
        &["--battery-failsafe-pct", "80", "--drain-pct-per-min", "20"],
    ) else {
        return;
    };
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let t = takeover(&ev);
    // Named by PX4's event (its STATUSTEXT says only "Failsafe activated").
    assert_eq!(t["cause"], "low_battery", "{t}");
    assert!(
        t["detail"]
            .as_str()
            .is_some_and(|d| d.contains("Low battery level: switching to RTL")),
        "{t}"
    );
    assert_eq!(t["mode"], "return");
    assert_eq!(t["answer"], "yield");
    assert_eq!(rep["offboard_while_taken"], 0, "{rep}");
    assert!(
        rep["landed"][0]["from_home_m"].as_f64().unwrap_or(9.0) < 0.5,
        "{rep}"
    );
    assert!(err.contains("done: 1 lap(s), on the pad"), "{err}");
}

#[test]
fn the_pilot_always_wins() {
    let Some((rep, ev, out)) = fly_with_faults("fly-pilot", &["--pilot-at", "40"]) else {
        return;
    };
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("GUARD stays on the ground until started again"),
        "{err}"
    );
    let t = takeover(&ev);
    assert_eq!(t["cause"], "pilot", "{t}");
    assert!(
        t["detail"]
            .as_str()
            .is_some_and(|d| d.contains("Pilot took over using sticks")),
        "{t}"
    );
    assert_eq!(t["answer"], "yield");
    assert_eq!(rep["offboard_while_taken"], 0, "{rep}");
    assert_eq!(ev.iter().filter(|e| e["event"] == "took_off").count(), 1);
}

#[test]
fn a_link_loss_hold_is_taken_back_once() {
    let Some((rep, ev, out)) = fly_with_faults(
        "fly-link-hold",
        &["--link-loss-at", "40", "--link-loss-for", "6"],
    ) else {
        return;
    };
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let t = takeover(&ev);
    assert_eq!(t["cause"], "link_loss", "{t}");
    assert_eq!(t["answer"], "reengage_once");
    assert_eq!(rep["offboard_while_taken"], 1, "{rep}");
    assert_eq!(ev.iter().filter(|e| e["event"] == "reengaged").count(), 1);
    assert!(err.contains("done: 1 lap(s), on the pad"), "{err}");
}

/// One short flight against a vehicle whose GPS is 0.5 m off (0.4 m east,
/// 0.3 m south); the vehicle's report and guard's output.
fn land_through_gps_error(
    py: &std::path::Path,
    name: &str,
    extra: &[&str],
) -> (serde_json::Value, std::process::Output) {
    let port = free_port();
    let dir = common::tempdir(name);
    let plan = short_plan(&dir);
    let report = dir.join("vehicle.json");
    let report_arg = report.to_string_lossy().into_owned();
    let sim = sim(
        py,
        port,
        &[
            "--speed",
            "2",
            "--gps-bias-m",
            "0.4,-0.3",
            "--report",
            &report_arg,
        ],
    );
    std::thread::sleep(std::time::Duration::from_millis(700));
    let mut args = vec![
        "--laps",
        "1",
        "--no-signing",
        "--window-h",
        "1",
        "--time-scale",
        "2",
        "--plan",
        &plan,
    ];
    args.extend_from_slice(extra);
    let out = fly(port, &args);
    std::thread::sleep(std::time::Duration::from_millis(500));
    drop(sim);
    assert!(
        report.exists(),
        "the test vehicle wrote no report; guard fly said:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    (sim_report(&report), out)
}

#[test]
fn a_precision_landing_finds_the_pad_through_a_gps_error() {
    let Some(py) = python() else { return };
    // On GPS alone the drone lands where its estimate says the pad is.
    let (rep, out) = land_through_gps_error(&py, "land-gps", &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let gps_only = rep["touchdowns"][0]["from_pad_m"]
        .as_f64()
        .expect("a touchdown");
    assert!(
        gps_only > 0.3,
        "GPS-only touchdown {gps_only} m from the pad: {rep}"
    );
    // With the downward camera (rendered from the vehicle's truth) it lands
    // on the tag.
    let (rep, out) = land_through_gps_error(&py, "land-tag", &["--sim-camera", "night"]);
    let err = String::from_utf8_lossy(&out.stderr);
    if err.contains("cannot render") {
        assert!(
            std::env::var("GUARD_REQUIRE_RENDER").is_err(),
            "GUARD_REQUIRE_RENDER is set but the simulated camera fails: {err}"
        );
        eprintln!("skipped: no renderer here: {err}");
        return;
    }
    assert!(out.status.success(), "{err}");
    assert!(err.contains("precision landing: touching down"), "{err}");
    let tag = rep["touchdowns"][0]["from_pad_m"]
        .as_f64()
        .expect("a touchdown");
    assert!(
        tag < 0.05,
        "tag-guided touchdown {tag} m from the pad (GPS alone: {gps_only} m): {rep}"
    );
    assert_eq!(rep["touchdowns"].as_array().map(Vec::len), Some(1), "{rep}");
}

/// The ground station attached to a real-time flight (`guard fly
/// --serve`): it shows the drone as the driver sees it, refuses a command
/// without the token, and "return home" with it brings the drone back to
/// the pad (the event log says so).
#[test]
fn the_station_watches_a_flight_and_its_return_home_brings_the_drone_back() {
    let Some(py) = python() else { return };
    let port = free_port();
    let _sim = sim(&py, port, &["--speed", "8"]);
    let dir = common::tempdir("fly-station");
    let log = dir.join("events.jsonl");
    let station = format!("127.0.0.1:{}", free_tcp_port());
    let token = "fly-station-token-0123456789";
    let link = format!("udpin:127.0.0.1:{port}");
    let mut fly = Sim(Command::new(common::guard_bin())
        .args(["fly", "--link", &link, "--farm", &paper(), "--no-signing"])
        .args(["--window-h", "2", "--time-scale", "8", "--token", token])
        .args(["--serve", &station, "--log"])
        .arg(&log)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("guard fly starts"));
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    let state = |what: &str| -> Option<serde_json::Value> {
        let (code, body) = common::http(&station, "GET", "/api/state", &[], "");
        if code != 200 {
            return None;
        }
        let v: serde_json::Value = serde_json::from_str(&body).ok()?;
        Some(v["state"]["drones"][0][what].clone())
    };
    // Patrolling, and moving on the station's snapshots.
    let mut first: Option<[f64; 2]> = None;
    loop {
        assert!(
            std::time::Instant::now() < deadline,
            "the station never showed the drone patrolling and moving"
        );
        std::thread::sleep(std::time::Duration::from_millis(300));
        let (Some(m), Some(p)) = (state("mission"), state("position_m")) else {
            continue;
        };
        if m["status"] != "patrolling" {
            continue;
        }
        let p = [p[0].as_f64().unwrap_or(0.0), p[1].as_f64().unwrap_or(0.0)];
        match first {
            None => first = Some(p),
            Some(q) if (p[0] - q[0]).hypot(p[1] - q[1]) > 3.0 => break,
            Some(_) => {}
        }
    }
    let body = r#"{"drone":1,"request":"return_home","nonce":"fly-station-1"}"#;
    let (code, answer) = common::http(&station, "POST", "/api/command", &[], body);
    assert_eq!(code, 401, "{answer}");
    let auth = format!("Authorization: Bearer {token}");
    let (code, answer) = common::http(&station, "POST", "/api/command", &[&auth], body);
    assert_eq!(code, 202, "{answer}");
    let (code, answer) = common::http(&station, "POST", "/api/command", &[&auth], body);
    assert_eq!(code, 409, "a replayed command was not refused: {answer}");
    loop {
        assert!(
            std::time::Instant::now() < deadline,
            "the event log never showed the return for the operator and the docking:\n{}",
            std::fs::read_to_string(&log).unwrap_or_default()
        );
        std::thread::sleep(std::time::Duration::from_millis(500));
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        if let Some(k) = text.find("\"reason\":\"operator\"")
            && text[k..].contains("\"event\":\"docked\"")
        {
            break;
        }
    }
    let _ = fly.0.kill();
}
