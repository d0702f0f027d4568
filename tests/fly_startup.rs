//! GUARD's start-up rules against the pymavlink test vehicle: each state
//! a restart can leave the drone in is set up by the vehicle
//! (`px4_sim.py --start`), and `guard fly` is started into it, as its
//! service would start it after a crash or a reboot. What GUARD may do
//! (core/src/mission/startup.rs): fly from its pad; wait for PX4 to disarm
//! a vehicle armed on the ground; send nothing into an OFFBOARD nobody
//! streams until PX4's offboard-loss failsafe has acted; take a hold back
//! once; leave PX4's return, landing and a pilot alone; stay down away
//! from its pad. Judged by the vehicle's own report of what it was sent
//! and where it came down.
//!
//! `scripts/test.sh` sets GUARD_REQUIRE_PYMAVLINK=1, so these run in CI.

mod common;

use common::vehicle::*;

/// `guard fly` for one short lap, started into the vehicle's `--start`
/// state: the vehicle's report, the event log and guard's output.
fn start_into(
    name: &str,
    vehicle: &[&str],
) -> Option<(
    serde_json::Value,
    Vec<serde_json::Value>,
    std::process::Output,
)> {
    python()?;
    let plan = short_plan(&common::tempdir(&format!("{name}-plan")));
    fly_against(name, vehicle, &["--plan", &plan])
}

/// The start-up rules' words: (state found, answer), in order.
fn started(ev: &[serde_json::Value]) -> Vec<(String, String)> {
    ev.iter()
        .filter(|e| e["event"] == "started")
        .map(|e| {
            let answer = match &e["answer"] {
                serde_json::Value::String(s) => s.clone(),
                other => other
                    .as_object()
                    .and_then(|o| o.keys().next().cloned())
                    .unwrap_or_default(),
            };
            (
                e["found"]["state"].as_str().unwrap_or("").to_string(),
                answer,
            )
        })
        .collect()
}

fn count(ev: &[serde_json::Value], name: &str) -> usize {
    ev.iter().filter(|e| e["event"] == name).count()
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn on_its_pad_after_a_silent_start_it_flies_as_usual() {
    let Some((report, ev, out)) = start_into("start-pad", &["--silent-for", "16"]) else {
        return;
    };
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(started(&ev), vec![("on_pad".into(), "dock".into())]);
    assert_eq!(count(&ev, "lap_complete"), 1);
    assert!(
        report["touchdowns"]
            .as_array()
            .is_some_and(|t| !t.is_empty())
    );
}

#[test]
fn armed_on_its_pad_it_waits_for_px4s_disarm_and_never_arms_meanwhile() {
    let Some((report, ev, out)) = start_into(
        "start-armed",
        &["--start", "armed-pad", "--preflight-disarm-s", "10"],
    ) else {
        return;
    };
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(
        started(&ev),
        vec![
            ("armed_on_ground".into(), "await_disarm".into()),
            ("on_pad".into(), "dock".into())
        ]
    );
    // The first touchdown is PX4's preflight disarm, on the pad, before
    // any take-off.
    let first = &report["touchdowns"][0];
    assert!(
        first["from_pad_m"].as_f64().is_some_and(|d| d < 0.1),
        "{report}"
    );
    assert_eq!(count(&ev, "lap_complete"), 1);
}

#[test]
fn in_an_offboard_nobody_streams_it_sends_nothing_until_px4_holds_then_takes_it_home() {
    let Some((report, ev, out)) = start_into(
        "start-offboard",
        &["--start", "offboard", "--offboard-loss-s", "20"],
    ) else {
        return;
    };
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(report["setpoints_before_failsafe"], 0, "{report}");
    let s = started(&ev);
    assert_eq!(s[0], ("in_air".into(), "await_failsafe".into()), "{s:?}");
    assert_eq!(s[1], ("in_air".into(), "takeover".into()), "{s:?}");
    assert_eq!(count(&ev, "reengaged"), 1);
    // Home, down on the pad (by the vehicle's truth), then the lap.
    let down = &report["touchdowns"][0];
    assert!(
        down["from_pad_m"].as_f64().is_some_and(|d| d < 1.5),
        "{report}"
    );
    assert_eq!(count(&ev, "lap_complete"), 1);
}

#[test]
fn holding_in_the_air_it_is_taken_back_once_and_flown_home() {
    let Some((report, ev, out)) = start_into("start-hold", &["--start", "hold"]) else {
        return;
    };
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(started(&ev), vec![("in_air".into(), "takeover".into())]);
    let t = ev
        .iter()
        .find(|e| e["event"] == "takeover")
        .expect("takeover");
    assert_eq!(t["cause"], "link_loss");
    assert_eq!(t["answer"], "reengage_once");
    assert_eq!(count(&ev, "reengaged"), 1);
    assert_eq!(report["offboard_while_taken"], 1, "{report}");
    let down = &report["touchdowns"][0];
    assert!(
        down["from_pad_m"].as_f64().is_some_and(|d| d < 1.5),
        "{report}"
    );
    assert_eq!(count(&ev, "docked"), 2, "home, then after the lap");
}

#[test]
fn px4s_return_is_left_to_finish_and_it_docks_and_flies_on() {
    let Some((report, ev, out)) = start_into("start-rtl", &["--start", "rtl"]) else {
        return;
    };
    assert!(out.status.success(), "{}", stderr(&out));
    let t = ev
        .iter()
        .find(|e| e["event"] == "takeover")
        .expect("takeover");
    assert_eq!(t["answer"], "yield");
    assert_eq!(report["offboard_while_taken"], 0, "{report}");
    assert_eq!(report["landed"][0]["by"], "rtl", "{report}");
    assert_eq!(count(&ev, "lap_complete"), 1);
}

#[test]
fn px4s_landing_in_the_field_is_left_alone_and_it_stays_there() {
    let Some((report, ev, out)) = start_into("start-land", &["--start", "land"]) else {
        return;
    };
    assert_eq!(out.status.code(), Some(3), "{}", stderr(&out));
    assert_eq!(report["offboard_while_taken"], 0, "{report}");
    assert_eq!(report["arms_after_field_landing"], 0, "{report}");
    assert!(count(&ev, "landed_away") == 1, "{ev:#?}");
    assert_eq!(count(&ev, "took_off"), 0);
}

#[test]
fn under_a_pilots_sticks_the_pilot_keeps_it() {
    let Some((report, ev, out)) = start_into("start-pilot", &["--start", "pilot"]) else {
        return;
    };
    assert!(out.status.success(), "{}", stderr(&out));
    let t = ev
        .iter()
        .find(|e| e["event"] == "takeover")
        .expect("takeover");
    assert_eq!(t["cause"], "pilot");
    assert_eq!(report["offboard_while_taken"], 0, "{report}");
    assert_eq!(count(&ev, "took_off"), 0, "handed over: not flown again");
}

#[test]
fn found_away_from_its_pad_it_stays_down_and_says_so() {
    let Some((report, ev, out)) = start_into("start-away", &["--start", "away"]) else {
        return;
    };
    assert_eq!(out.status.code(), Some(3), "{}", stderr(&out));
    assert!(
        stderr(&out).contains("GUARD started and found the drone on the ground"),
        "{}",
        stderr(&out)
    );
    assert_eq!(started(&ev), vec![("away".into(), "stay_away".into())]);
    assert_eq!(report["final"]["armed"], false);
    assert_eq!(count(&ev, "took_off"), 0);
}
