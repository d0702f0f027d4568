//! End to end: run `guard season` and `guard night` as a user would and
//! check what they write, and that bad input gets a clear error.

mod common;

use common::{run, run_ok, tempdir};
use serde_json::Value;

fn paper() -> String {
    common::fixture("farms/guard-paper.geojson")
        .to_string_lossy()
        .into_owned()
}

#[test]
fn season_writes_summary_nights_log_and_plots() {
    let dir = tempdir("season-week");
    let out = dir.to_string_lossy().into_owned();
    let o = run_ok(&[
        "season",
        "--farm",
        &paper(),
        "--from",
        "2025-06-01",
        "--to",
        "2025-06-07",
        "--seed",
        "4",
        "--out",
        &out,
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("7 night(s)"), "{stdout}");
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("7/7 nights"),
        "a progress bar"
    );
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary"))
            .expect("json");
    for key in [
        "nights",
        "flight_hours",
        "laps",
        "deer_incursions",
        "deer_detected",
        "deterrence_flights",
        "median_time_to_deter_s",
        "deer_minutes_in_field",
        "deer_minutes_in_field_without_drone",
        "damage_reduction_pct",
        "energy_kj",
        "charge_cycles",
        "min_in_flight_soc_pct",
        "landings",
        "landing_retries",
        "violations",
        "event_log_sha256",
        "seed",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    for v in [
        "geofence",
        "obstacle_clearance",
        "reserve",
        "depleted_battery",
        "not_docked_at_dawn",
    ] {
        assert_eq!(summary["violations"][v], 0, "{v}");
    }
    assert_eq!(summary["nights"], 7);
    let csv = std::fs::read_to_string(dir.join("nights.csv")).expect("nights.csv");
    assert_eq!(csv.lines().count(), 8, "a header and a row a night");
    // The log's hash is the file's.
    let log = std::fs::read(dir.join("events.jsonl")).expect("events");
    let sha = std::process::Command::new("sha256sum")
        .arg(dir.join("events.jsonl"))
        .output();
    if let Ok(sha) = sha {
        let hex = String::from_utf8_lossy(&sha.stdout);
        assert!(
            hex.starts_with(summary["event_log_sha256"].as_str().expect("hash")),
            "sha256sum agrees"
        );
    }
    assert!(!log.is_empty());
    for svg in ["damage.svg", "battery.svg", "map.svg"] {
        let text = std::fs::read_to_string(dir.join(svg)).expect(svg);
        assert!(
            text.starts_with("<svg") && text.trim_end().ends_with("</svg>"),
            "{svg}"
        );
    }
    // Same seed: the same log, byte for byte.
    let dir2 = tempdir("season-week-again");
    run_ok(&[
        "season",
        "--farm",
        &paper(),
        "--from",
        "2025-06-01",
        "--to",
        "2025-06-07",
        "--seed",
        "4",
        "--out",
        &dir2.to_string_lossy(),
    ]);
    assert_eq!(
        std::fs::read(dir2.join("events.jsonl")).expect("events"),
        log
    );
}

#[test]
fn the_as_flown_scenario_chases_false_positives_and_keeps_every_rule() {
    // The as-flown sensing table (the real detector's recall and false
    // positives) against the assumed one, the same fortnight and seed.
    let run_with = |scenario: &str| -> Value {
        let dir = tempdir(&format!("season-{scenario}"));
        let sc = common::fixture(&format!("scenarios/{scenario}.toml"));
        run_ok(&[
            "season",
            "--farm",
            &paper(),
            "--scenario",
            &sc.to_string_lossy(),
            "--from",
            "2025-07-01",
            "--to",
            "2025-07-14",
            "--out",
            &dir.to_string_lossy(),
        ]);
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary"))
            .expect("json")
    };
    let (assumed, flown) = (run_with("default"), run_with("as-flown"));
    let n = |v: &Value, k: &str| v[k].as_f64().unwrap_or_else(|| panic!("{k}"));
    assert!(
        n(&flown, "false_confirmations") > 10.0 * n(&assumed, "false_confirmations").max(1.0),
        "{flown}"
    );
    assert!(
        n(&flown, "deer_detected") < n(&assumed, "deer_detected"),
        "{flown}"
    );
    for (k, v) in flown["violations"].as_object().expect("violations") {
        assert_eq!(v.as_u64(), Some(0), "{k}");
    }
}

#[test]
fn night_writes_the_full_trace() {
    let dir = tempdir("night");
    run_ok(&[
        "night",
        "--farm",
        &paper(),
        "--date",
        "2025-07-01",
        "--out",
        &dir.to_string_lossy(),
    ]);
    let trace: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("trace.json")).expect("trace"))
            .expect("json");
    assert_eq!(trace["date"], "2025-07-01");
    assert!(trace["battery"].as_array().is_some_and(|b| b.len() > 100));
    assert!(trace["track"].as_array().is_some_and(|t| t.len() > 50));
}

#[test]
fn bad_input_gets_a_clear_error() {
    let dir = tempdir("season-bad");
    let out = dir.to_string_lossy().into_owned();
    let e = run(&[
        "season",
        "--farm",
        &paper(),
        "--from",
        "2025-02-30",
        "--out",
        &out,
    ]);
    assert!(!e.status.success());
    assert!(
        String::from_utf8_lossy(&e.stderr).contains("--from"),
        "{}",
        String::from_utf8_lossy(&e.stderr)
    );

    let bad = dir.join("bad.toml");
    // A season with this scenario text must fail; its error message.
    let fails_with = |text: &str| -> String {
        std::fs::write(&bad, text).expect("write");
        let e = run(&[
            "season",
            "--farm",
            &paper(),
            "--scenario",
            &bad.to_string_lossy(),
            "--out",
            &out,
        ]);
        assert!(!e.status.success(), "{text}");
        String::from_utf8_lossy(&e.stderr).into_owned()
    };
    let err = fails_with("[deer]\nflee_mps = 8\nherd_size = 3\n");
    assert!(
        err.contains("bad.toml") && err.contains("herd_size") && err.contains("line 3"),
        "{err}"
    );
    let err = fails_with("[weather]\ncsv = \"missing.csv\"\n");
    assert!(err.contains("missing.csv"), "{err}");
    let err = fails_with("[vehicle]\nhover_kw = -1\n");
    assert!(err.contains("[vehicle] hover_kw = -1"), "{err}");

    let e = run(&[
        "season",
        "--farm",
        &paper(),
        "--from",
        "2025-05-02",
        "--to",
        "2025-05-01",
        "--out",
        &out,
    ]);
    assert!(String::from_utf8_lossy(&e.stderr).contains("before"));
}

/// An `--out` that cannot be a folder stops the run before it simulates
/// (a whole season used to run first, then fail to write).
#[test]
fn an_out_that_is_a_file_is_refused_before_the_season_runs() {
    let dir = tempdir("season-out-file");
    let file = dir.join("README.md");
    std::fs::write(&file, "a file\n").expect("write");
    let out = run(&[
        "season",
        "--farm",
        &paper(),
        "--out",
        file.to_str().expect("path"),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("it is a file, not a folder"), "{err}");
    assert!(!err.contains("nights"), "it simulated first: {err}");
    assert_eq!(std::fs::read_to_string(&file).expect("read"), "a file\n");
}
