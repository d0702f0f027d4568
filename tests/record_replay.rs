//! Flight records (MCAP) and their replay: a twin night recorded by
//! `guard serve --twin --record` opens with the `mcap` Python library
//! (every channel with its JSON schema) and replays through `guard replay`
//! to the same commands and events; one changed input is reported as a
//! divergence; and a recorder killed mid-night loses at most its last
//! second. (`tests/fly_px4.rs` records a real-time flight and replays it.)
//!
//! Needs the `mcap` Python library in .venv (scripts/setup.sh); skips,
//! saying so, without it, unless GUARD_REQUIRE_PYMAVLINK is set.

mod common;

use guard_adapters::record::{RecordWriter, read_record};
use guard_core::mission::Input;
use guard_core::mission::record::{Call, Record};
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

const TOKEN: &str = "record-test-token-0123456789";

fn farm() -> String {
    common::fixture("farms/guard-paper.geojson")
        .to_string_lossy()
        .into_owned()
}

/// Records a whole twin night (seed 7) as fast as it runs.
fn record_night(dir: &Path) -> std::path::PathBuf {
    let rec = dir.join("night.mcap");
    let out = common::run_for(
        &[
            "serve",
            "--twin",
            "--farm",
            &farm(),
            "--seed",
            "7",
            "--speed",
            "20000",
            "--listen",
            "127.0.0.1:0",
            "--token",
            TOKEN,
            "--exit-when-done",
            "--no-frames",
            "--record",
            rec.to_str().expect("path"),
            "--out",
            dir.to_str().expect("path"),
        ],
        120,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    rec
}

fn check_mcap(py: &Path, rec: &Path, truncated_ok: bool) -> serde_json::Value {
    let mut cmd = Command::new(py);
    cmd.arg(common::fixture("../scripts/check/check_mcap.py"))
        .arg(rec);
    if truncated_ok {
        cmd.arg("--truncated-ok");
    }
    let out = cmd.output().expect("python runs");
    assert!(
        out.status.success(),
        "check_mcap.py: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON")
}

fn log_times(events: &Path) -> Vec<i64> {
    std::fs::read_to_string(events)
        .expect("event log")
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).expect("json")["t_us"]
                .as_i64()
                .expect("t_us")
        })
        .collect()
}

#[test]
fn a_recorded_twin_night_opens_in_foxglove_s_reader_and_replays_the_same() {
    let Some(py) = common::venv_python("mcap", "GUARD_REQUIRE_PYMAVLINK") else {
        return;
    };
    let dir = common::tempdir("record-night");
    let rec = record_night(&dir);
    let v = check_mcap(&py, &rec, false);
    assert_eq!(v["truncated"], false);
    for (topic, schema) in [
        ("/map", "foxglove.GeoJSON"),
        ("/log", "foxglove.Log"),
        ("/drone1/fix", "foxglove.LocationFix"),
        ("/drone1/calls", "guard.Record"),
    ] {
        assert_eq!(v["topics"][topic]["schema"], schema, "{topic}: {v}");
    }
    // The log in the record is the night's event log, line for line.
    let logged: Vec<i64> = v["log_t_us"]
        .as_array()
        .expect("log")
        .iter()
        .filter_map(|x| x.as_i64())
        .collect();
    assert_eq!(logged, log_times(&dir.join("events.jsonl")));
    let out = common::run_ok(&["replay", rec.to_str().expect("path")]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("calls replayed: the same"), "{text}");

    // One input changed: the pack reported near empty half way through
    // the night, in the air (a report on the pad, charging, may change
    // nothing the mission does).
    let read = read_record(&rec).expect("record");
    let calls = read.drones[&1].clone();
    let in_flight: Vec<usize> = calls
        .iter()
        .enumerate()
        .filter(|(_, r)| {
            matches!(
                r,
                Record::Call(Call::Input {
                    input: Input::Battery(b),
                    ..
                }) if b.current_a > 5.0
            )
        })
        .map(|(k, _)| k)
        .collect();
    let k = *in_flight
        .get(in_flight.len() / 2)
        .expect("a battery report in flight");
    let mut changed = calls.clone();
    if let Record::Call(Call::Input {
        input: Input::Battery(b),
        ..
    }) = &mut changed[k]
    {
        b.soc = 0.16;
    }
    let farm_map = guard_core::farm::geojson::parse_farm(&read.setup.farm_geojson).expect("farm");
    let bad = dir.join("changed.mcap");
    let mut w = RecordWriter::create(&bad, farm_map.frame, &read.setup).expect("writer");
    for r in &changed {
        w.mission_record(1, guard_core::time::Timestamp(0), r);
    }
    w.finish().expect("written");
    let out = common::run(&["replay", bad.to_str().expect("path")]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(!out.status.success(), "a changed input replayed the same");
    assert!(text.contains("DIVERGED"), "{text}");
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("decides differently"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn a_recorder_killed_mid_night_loses_at_most_its_last_second() {
    let Some(py) = common::venv_python("mcap", "GUARD_REQUIRE_PYMAVLINK") else {
        return;
    };
    let dir = common::tempdir("record-kill");
    let rec = dir.join("night.mcap");
    let speed = 200.0;
    let mut child = Command::new(common::guard_bin())
        .args([
            "serve",
            "--twin",
            "--seed",
            "7",
            "--no-frames",
            "--listen",
            "127.0.0.1:0",
        ])
        .args([
            "--token",
            TOKEN,
            "--speed",
            "200",
            "--farm",
            &farm(),
            "--record",
        ])
        .arg(&rec)
        .arg("--out")
        .arg(&dir)
        .stderr(Stdio::piped())
        .spawn()
        .expect("guard serve starts");
    let mut err = BufReader::new(child.stderr.take().expect("stderr"));
    let mut line = String::new();
    // The paced night starts when it says so.
    let started = loop {
        line.clear();
        if err.read_line(&mut line).unwrap_or(0) == 0 {
            let _ = child.wait();
            panic!("guard serve ended before the night began");
        }
        if line.starts_with("twin:") {
            break std::time::Instant::now();
        }
    };
    std::thread::sleep(std::time::Duration::from_secs(8));
    let _ = child.kill();
    let killed_after_s = started.elapsed().as_secs_f64();
    let _ = child.wait();
    let v = check_mcap(&py, &rec, true);
    assert_eq!(v["truncated"], true, "a killed recorder left a whole file?");
    // Where the night was when killed: it starts 30 s before dusk.
    let night: serde_json::Value = serde_json::from_str(
        std::fs::read_to_string(dir.join("events.jsonl"))
            .expect("event log")
            .lines()
            .next()
            .expect("the night's line"),
    )
    .expect("json");
    let dusk_s = night["dusk_s"].as_f64().expect("dusk");
    let at_kill_s = dusk_s - 30.0 + killed_after_s * speed;
    let last_s = v["last_ns"].as_f64().expect("last") / 1e9;
    // At most the last second of wall time lost (with half a second for
    // the kill's own timing).
    assert!(
        last_s >= at_kill_s - 1.5 * speed,
        "the record ends {:.0} s of the night before the kill",
        at_kill_s - last_s
    );
    // Its log is the start of the event log, and what it holds replays.
    let logged: Vec<i64> = v["log_t_us"]
        .as_array()
        .expect("log")
        .iter()
        .filter_map(|x| x.as_i64())
        .collect();
    let all = log_times(&dir.join("events.jsonl"));
    assert!(
        all.starts_with(&logged),
        "{logged:?} is not the start of {all:?}"
    );
    let out = common::run_ok(&["replay", rec.to_str().expect("path")]);
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("cut short"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!(
        "killed after {killed_after_s:.1} s: the record ends {:.0} s of the night ({:.2} s of wall time) before the kill",
        at_kill_s - last_s,
        (at_kill_s - last_s) / speed
    );
}

/// `guard night --record`: the recorded run is the very night `guard
/// night` ran (the same event-log hash), and it replays the same.
#[test]
fn guard_night_records_the_night_it_ran() {
    let dir = common::tempdir("record-guard-night");
    let rec = dir.join("night.mcap");
    let out = common::run_ok(&[
        "night",
        "--farm",
        &farm(),
        "--date",
        "2025-07-01",
        "--seed",
        "3",
        "--out",
        dir.to_str().expect("path"),
        "--record",
        rec.to_str().expect("path"),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary"))
            .expect("json");
    let sha = summary["event_log_sha256"].as_str().expect("sha");
    assert!(
        err.contains(&format!("event log sha256 {sha}")),
        "the recorded run differs from the night: {err}"
    );
    let out = common::run_ok(&["replay", rec.to_str().expect("path")]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("calls replayed: the same"));
    // A night flown by the learned supervisor carries it in its record and
    // replays the same with it.
    let learned = dir.join("learned.mcap");
    common::run_ok(&[
        "night",
        "--farm",
        &farm(),
        "--date",
        "2025-07-01",
        "--seed",
        "3",
        "--scenario",
        common::fixture("policies/supervisor.toml")
            .to_str()
            .expect("path"),
        "--out",
        dir.join("learned").to_str().expect("path"),
        "--record",
        learned.to_str().expect("path"),
    ]);
    let out = common::run_ok(&["replay", learned.to_str().expect("path")]);
    assert!(
        String::from_utf8_lossy(&out.stdout).contains("calls replayed: the same"),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    // A file that is not a record says so.
    let out = common::run(&["replay", dir.join("summary.json").to_str().expect("path")]);
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("not MCAP"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `guard replay --twin`: a night with the camera rendered and the real
/// detector in the loop. Its video decodes frame by frame with OpenCV,
/// the same seed gives the same event log, and the report stands beside
/// the table's night.
#[test]
fn a_closed_loop_night_is_filmed_and_deterministic() {
    let Some(py) = common::venv_python("cv2", "GUARD_REQUIRE_PYMAVLINK") else {
        return;
    };
    if common::venv_python("onnxruntime", "GUARD_REQUIRE_ONNX").is_none() {
        return;
    }
    let dir = common::tempdir("closed-loop");
    let run = |name: &str| -> std::process::Output {
        common::run_for(
            &[
                "replay",
                "--twin",
                "--farm",
                &farm(),
                "--seed",
                "7",
                "--window-h",
                "0.2",
                "--model",
                common::fixture("models/deer-yolov8n.onnx")
                    .to_str()
                    .expect("path"),
                "--out",
                dir.join(name).to_str().expect("path"),
            ],
            600,
        )
    };
    let a = run("a");
    if !common::rendered(&a) {
        return;
    }
    let text = String::from_utf8_lossy(&a.stdout);
    assert!(text.contains("closed loop"), "{text}");
    let b = run("b");
    assert!(b.status.success(), "{}", String::from_utf8_lossy(&b.stderr));
    let log_a = std::fs::read(dir.join("a/events.jsonl")).expect("log");
    assert_eq!(
        log_a,
        std::fs::read(dir.join("b/events.jsonl")).expect("log"),
        "the same seed gave another closed-loop night"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("a/report.json")).expect("report"))
            .expect("json");
    let frames = report["video_frames"].as_u64().expect("frames");
    assert!(frames >= 10, "{report}");
    assert!(
        report["closed_loop"]["incursions_detected"].as_u64() >= Some(1),
        "the detector in the loop found no deer: {report}"
    );
    assert!(report["table"]["incursions"] == report["closed_loop"]["incursions"]);
    // OpenCV decodes every frame of the Motion JPEG.
    let script = "import sys, cv2, numpy as np\n\
data = open(sys.argv[1], 'rb').read()\n\
parts = [p for p in data.split(b'\\xff\\xd8')[1:]]\n\
ok = sum(1 for p in parts if cv2.imdecode(np.frombuffer(b'\\xff\\xd8' + p, np.uint8), cv2.IMREAD_COLOR) is not None)\n\
print(len(parts), ok)\n";
    let out = Command::new(&py)
        .args(["-c", script])
        .arg(dir.join("a/replay.mjpeg"))
        .output()
        .expect("python");
    let said = String::from_utf8_lossy(&out.stdout).trim().to_string();
    assert_eq!(
        said,
        format!("{frames} {frames}"),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The twin camera's rendered frames go into the record as JPEG images
/// that OpenCV decodes.
#[test]
fn a_served_night_records_its_camera_frames() {
    let Some(py) = common::venv_python("cv2", "GUARD_REQUIRE_PYMAVLINK") else {
        return;
    };
    if common::venv_python("mcap", "GUARD_REQUIRE_PYMAVLINK").is_none() {
        return;
    }
    let dir = common::tempdir("record-frames");
    let rec = dir.join("night.mcap");
    // Seed 7 at 100x: a herd comes in three minutes after dusk, and is
    // in view for minutes; the first half hour of the night, then a kill.
    let mut child = Command::new(common::guard_bin())
        .args([
            "serve", "--twin", "--seed", "7", "--speed", "100", "--listen",
        ])
        .args([
            "127.0.0.1:0",
            "--token",
            TOKEN,
            "--farm",
            &farm(),
            "--record",
        ])
        .arg(&rec)
        .stderr(Stdio::null())
        .spawn()
        .expect("guard serve starts");
    std::thread::sleep(std::time::Duration::from_secs(25));
    let _ = child.kill();
    let _ = child.wait();
    let check = Command::new(&py)
        .arg(common::fixture("../scripts/check/check_mcap.py"))
        .arg(&rec)
        .args(["--images", "--truncated-ok"])
        .output()
        .expect("python");
    let err = String::from_utf8_lossy(&check.stderr);
    if err.contains("no camera frame") && std::env::var("GUARD_REQUIRE_RENDER").is_err() {
        eprintln!("skipped: no camera frames (no renderer here?): {err}");
        return;
    }
    assert!(check.status.success(), "{err}");
    let v: serde_json::Value = serde_json::from_slice(&check.stdout).expect("json");
    assert!(v["images_decoded"].as_u64() >= Some(1), "{v}");
    assert_eq!(
        v["topics"]["/drone1/camera"]["schema"],
        "foxglove.CompressedImage"
    );
}
