//! Scenario tests of the twin driving the mission: the paper's farm through
//! nights with each kind of fault, checked on the event log and the
//! referee's violation counts; determinism of the log.

mod common;

use guard_core::farm::Farm;
use guard_core::farm::geojson::parse_farm;
use guard_core::time::Date;
use guard_twin::season::Season;
use guard_twin::{Scenario, run_season};
use serde_json::Value;

fn farm(name: &str) -> Farm {
    let text = std::fs::read_to_string(common::fixture(&format!("farms/{name}.geojson")))
        .expect("fixture");
    parse_farm(&text).expect("valid farm")
}

fn date(s: &str) -> Date {
    s.parse().expect("date")
}

fn run(sc: &Scenario, nights: i64, seed: u64) -> Season {
    let from = date("2025-07-01");
    let to = Date::from_days_since_epoch(from.days_since_epoch() + nights - 1);
    run_season(
        &farm("guard-paper"),
        sc,
        1,
        from,
        to,
        seed,
        None,
        true,
        None,
        &mut |_| {},
    )
    .expect("season runs")
}

fn with_fault(toml: &str) -> Scenario {
    Scenario::parse(toml).expect("scenario")
}

fn events(s: &Season) -> Vec<Value> {
    let text = String::from_utf8(s.log.clone().expect("log kept")).expect("utf-8");
    text.lines()
        .map(|l| serde_json::from_str(l).expect("json line"))
        .collect()
}

fn kinds(ev: &[Value]) -> Vec<String> {
    ev.iter()
        .map(|e| {
            let k = e
                .get("event")
                .or_else(|| e.get("world"))
                .and_then(Value::as_str)
                .unwrap_or("");
            let detail = e
                .get("fault")
                .or_else(|| e.get("reason"))
                .and_then(Value::as_str)
                .unwrap_or("");
            if detail.is_empty() {
                k.to_string()
            } else {
                format!("{k}:{detail}")
            }
        })
        .collect()
}

/// The first takeover the mission logged.
fn first_takeover(ev: &[Value]) -> &Value {
    ev.iter()
        .find(|e| e["event"] == "takeover")
        .expect("a takeover in the log")
}

fn assert_safe(s: &Season) {
    let v = s.summary.violations;
    assert_eq!(v.total(), 0, "violations {v:?}");
    assert!(
        s.nights.iter().all(|n| n.closed),
        "every night reached its dawn"
    );
}

#[test]
fn default_scenario_is_safe_and_deters_deer_on_the_paper_farm() {
    let s = run(&Scenario::default(), 14, 1);
    assert_safe(&s);
    let m = &s.summary;
    assert!(m.laps > 100, "{} laps", m.laps);
    assert!(m.deterrence_flights > 0 && m.deer_deterred > 0);
    assert!(m.deer_minutes_in_field < m.deer_minutes_in_field_without_drone);
    assert!(m.min_in_flight_soc_pct > 15.0);
    assert!(m.charge_cycles > 1.0);
}

#[test]
fn same_seed_same_log_other_seed_other_log() {
    let a = run(&Scenario::default(), 3, 7);
    let b = run(&Scenario::default(), 3, 7);
    let c = run(&Scenario::default(), 3, 8);
    assert_eq!(a.log, b.log);
    assert_eq!(a.summary.event_log_sha256, b.summary.event_log_sha256);
    assert_ne!(a.summary.event_log_sha256, c.summary.event_log_sha256);
}

#[test]
fn a_short_link_loss_is_ridden_out_and_a_long_one_ends_in_the_vehicles_return() {
    let s = run(
        &with_fault("[[faults]]\nkind = \"link_loss\"\nnight = 0\nat_h = 0.05\nduration_s = 20\n"),
        1,
        2,
    );
    assert_safe(&s);
    let k = kinds(&events(&s));
    assert!(k.contains(&"fault:link_lost".to_string()), "{k:?}");
    assert!(k.contains(&"cleared:link_lost".to_string()));
    let long = run(
        &with_fault("[[faults]]\nkind = \"link_loss\"\nnight = 0\nat_h = 0.05\nduration_s = 400\n"),
        1,
        2,
    );
    assert_safe(&long);
    let k = kinds(&events(&long));
    let lost = k
        .iter()
        .position(|x| x == "fault:link_lost")
        .expect("link lost");
    // The flight controller flew home and landed on its own; the mission
    // found it on the pad when the link came back, and flew again later.
    assert!(
        k[lost..].iter().any(|x| x == "landed"),
        "{:?}",
        &k[lost..lost + 8]
    );
    assert!(k[lost..].iter().any(|x| x == "took_off"));
}

#[test]
fn degraded_gps_holds_then_goes_home() {
    let s = run(
        &with_fault(
            "[[faults]]\nkind = \"gps_degraded\"\nnight = 0\nat_h = 0.05\nduration_s = 20\n",
        ),
        1,
        3,
    );
    assert_safe(&s);
    let k = kinds(&events(&s));
    assert!(k.contains(&"holding:gps_degraded".to_string()), "{k:?}");
    assert!(!k.contains(&"returning:gps".to_string()));
    let s = run(
        &with_fault(
            "[[faults]]\nkind = \"gps_degraded\"\nnight = 0\nat_h = 0.05\nduration_s = 300\n",
        ),
        1,
        3,
    );
    assert_safe(&s);
    let k = kinds(&events(&s));
    assert!(k.contains(&"returning:gps".to_string()), "{k:?}");
}

#[test]
fn a_silent_detector_is_restarted_then_the_drone_goes_home() {
    let s = run(
        &with_fault(
            "[[faults]]\nkind = \"detector_silent\"\nnight = 0\nat_h = 0.02\nduration_s = 200\n",
        ),
        1,
        4,
    );
    assert_safe(&s);
    let k = kinds(&events(&s));
    assert!(k.contains(&"fault:detector_silent".to_string()), "{k:?}");
    assert!(k.contains(&"returning:detector".to_string()), "{k:?}");
}

#[test]
fn failed_contacts_are_retried_then_docking_is_abandoned_safely() {
    let s = run(
        &with_fault(
            "[[faults]]\nkind = \"dock_contact\"\nnight = 0\nat_h = 0.0\nduration_s = 36000\n",
        ),
        1,
        5,
    );
    assert_safe(&s);
    let k = kinds(&events(&s));
    assert!(
        k.iter().filter(|x| *x == "landing_retry").count() >= 2,
        "{k:?}"
    );
    let gave_up = k
        .iter()
        .position(|x| x == "docking_abandoned")
        .expect("abandoned");
    assert!(
        !k[gave_up..].iter().any(|x| x == "took_off"),
        "no flight after giving up"
    );
}

#[test]
fn a_hidden_tag_diverts_each_landing_and_docking_is_abandoned_safely() {
    // Glare or a blocked pad all night: every landing aborts its attempts,
    // lands beside the dock, and the mission's retries give up safely.
    let s = run(
        &with_fault(
            "[[faults]]\nkind = \"tag_hidden\"\nnight = 0\nat_h = 0.0\nduration_s = 36000\n",
        ),
        1,
        5,
    );
    assert_safe(&s);
    let k = kinds(&events(&s));
    assert!(
        k.iter().filter(|x| *x == "landing_retry").count() >= 2,
        "{k:?}"
    );
    assert!(k.iter().any(|x| x == "docking_abandoned"), "{k:?}");
    assert!(k.iter().any(|x| x == "landing_diverted"), "{k:?}");
    assert!(s.summary.landed_beside_dock >= 1);
}

#[test]
fn landings_are_flown_and_dock_on_an_ordinary_night() {
    // No fault: the landings flown by the controller dock (no retries on
    // most nights; the season tests count them).
    let s = run(&Scenario::default(), 1, 9);
    assert_safe(&s);
    let k = kinds(&events(&s));
    let landed = k.iter().filter(|x| x.starts_with("landed")).count();
    assert!(landed >= 3, "{k:?}");
    assert!(!k.iter().any(|x| x == "docking_abandoned"), "{k:?}");
}

#[test]
fn never_flies_on_a_pack_charged_with_a_fault() {
    // The first sortie is over within 12 minutes; at 0.3 h it is charging.
    let s = run(
        &with_fault(
            "[[faults]]\nkind = \"charger_fault\"\nnight = 0\nat_h = 0.3\nduration_s = 900\n",
        ),
        1,
        6,
    );
    assert_safe(&s);
    let k = kinds(&events(&s));
    let fault = k
        .iter()
        .position(|x| x == "fault:charger")
        .expect("charger fault seen");
    let next_takeoff = k[fault..]
        .iter()
        .position(|x| x == "took_off")
        .map(|p| p + fault);
    let complete = k[fault..]
        .iter()
        .position(|x| x == "charge_complete")
        .map(|p| p + fault);
    if let Some(t) = next_takeoff {
        assert!(
            complete.is_some_and(|c| c < t),
            "took off before a clean charge: {:?}",
            &k[fault..t + 1]
        );
    }
}

#[test]
fn an_overheating_pack_pauses_charging_and_an_open_fuse_grounds_the_drone() {
    let s = run(
        &with_fault(
            "[[faults]]\nkind = \"overheat\"\nnight = 0\nat_h = 0.25\nduration_s = 3600\nheat_w = 25\n",
        ),
        1,
        7,
    );
    assert_safe(&s);
    let k = kinds(&events(&s));
    let hot = k
        .iter()
        .position(|x| x == "fault:over_temperature")
        .expect("over-temperature seen");
    let next_takeoff = k[hot..]
        .iter()
        .position(|x| x == "took_off")
        .map(|p| p + hot);
    let complete = k[hot..]
        .iter()
        .position(|x| x == "charge_complete")
        .map(|p| p + hot);
    if let Some(t) = next_takeoff {
        assert!(complete.is_some_and(|c| c < t), "{:?}", &k[hot..t + 1]);
    }
    let s = run(
        &with_fault(
            "[[faults]]\nkind = \"overheat\"\nnight = 0\nat_h = 0.25\nduration_s = 20000\nheat_w = 120\n",
        ),
        2,
        7,
    );
    assert_safe(&s);
    let k = kinds(&events(&s));
    let fuse = k
        .iter()
        .position(|x| x == "fault:thermal_fuse")
        .expect("fuse opened");
    assert!(!k[fuse..].iter().any(|x| x == "took_off"));
}

#[test]
fn refused_commands_are_retried() {
    let s = run(
        &with_fault(
            "[[faults]]\nkind = \"command_rejected\"\nnight = 0\nat_h = 0.05\nduration_s = 3\n",
        ),
        1,
        8,
    );
    assert_safe(&s);
    let k = kinds(&events(&s));
    assert!(k.contains(&"fault:command_rejected".to_string()), "{k:?}");
    assert!(s.summary.laps > 3);
}

#[test]
fn high_wind_all_night_keeps_the_drone_docked() {
    let csv = "time_utc,wind_mps,rain_mm_h\n2025-06-30T00:00,14.0,0\n";
    let farm = farm("guard-paper");
    let s = run_season(
        &farm,
        &Scenario::default(),
        1,
        date("2025-07-01"),
        date("2025-07-02"),
        1,
        None,
        true,
        Some(csv),
        &mut |_| {},
    )
    .expect("season");
    assert_safe(&s);
    assert_eq!(s.summary.flight_hours, 0.0);
    assert!(s.summary.weather_no_go_nights >= 1);
    assert_eq!(
        s.summary.deer_minutes_in_field,
        s.summary.deer_minutes_in_field_without_drone
    );
}

#[test]
fn two_drones_share_the_farm_safely() {
    let from = date("2025-07-01");
    let s = run_season(
        &farm("guard-paper"),
        &Scenario::default(),
        2,
        from,
        date("2025-07-07"),
        3,
        None,
        true,
        None,
        &mut |_| {},
    )
    .expect("season");
    assert_safe(&s);
    let ev = events(&s);
    for d in [1, 2] {
        assert!(
            ev.iter()
                .any(|e| e["drone"] == d && e["event"] == "took_off"),
            "drone {d} flies"
        );
    }
}

#[test]
fn a_whole_season_has_zero_violations_in_every_night() {
    let s = run_season(
        &farm("guard-paper"),
        &Scenario::default(),
        1,
        date("2025-04-15"),
        date("2025-10-31"),
        0,
        None,
        false,
        None,
        &mut |_| {},
    )
    .expect("season");
    assert_eq!(s.nights.len(), 200);
    for n in &s.nights {
        assert_eq!(
            n.violations.total(),
            0,
            "night {}: {:?}",
            n.date,
            n.violations
        );
        assert!(n.closed);
    }
    assert!(
        s.summary.damage_reduction_pct > 20.0,
        "{}",
        s.summary.damage_reduction_pct
    );
}

#[test]
fn lost_gps_lands_the_drone_in_the_field_where_it_stays_until_carried_back() {
    let s = run(
        &with_fault("[[faults]]\nkind = \"gps_loss\"\nnight = 0\nat_h = 0.1\nduration_s = 60\n"),
        2,
        4,
    );
    assert_safe(&s);
    let ev = events(&s);
    let k = kinds(&ev);
    let lost = k
        .iter()
        .position(|x| x == "fault:gps_degraded")
        .expect("GPS fault seen");
    let away = k
        .iter()
        .position(|x| x == "landed_away")
        .unwrap_or_else(|| panic!("{:?}", &k[lost..lost + 12]));
    // PX4's blind descent after EKF2_NOAID_TOUT, GUARD's hands off.
    let takeover = first_takeover(&ev);
    assert_eq!(takeover["cause"], "position_loss");
    assert_eq!(takeover["mode"], "land");
    assert_eq!(takeover["answer"], "yield");
    assert!(k[lost..away].iter().any(|x| x == "autopilot"));
    // Nothing flies again until the farmer carries it back at noon.
    let back = k
        .iter()
        .position(|x| x == "carried_back")
        .expect("carried back");
    assert!(!k[away..back].iter().any(|x| x == "took_off"));
    assert!(k[back..].iter().any(|x| x == "took_off"));
    assert_eq!(s.summary.landed_away, 1);
    assert_eq!(s.summary.takeovers, 1);
}

#[test]
fn px4s_own_return_brings_the_drone_to_its_pad_and_a_link_loss_hold_is_taken_back_once() {
    // GUARD's PX4 set-up: the offboard-loss failsafe returns home.
    let s = run(
        &with_fault("[[faults]]\nkind = \"link_loss\"\nnight = 0\nat_h = 0.1\nduration_s = 300\n"),
        1,
        5,
    );
    assert_safe(&s);
    let ev = events(&s);
    let t = first_takeover(&ev);
    assert_eq!(t["cause"], "link_loss");
    assert_eq!(t["mode"], "return");
    assert!(ev.iter().any(|e| e["event"] == "docked"));
    // PX4 set to hold instead: GUARD takes it back once and flies home.
    let s = run(
        &with_fault(
            "[px4]\nCOM_OBL_RC_ACT = 5\n[[faults]]\nkind = \"link_loss\"\nnight = 0\nat_h = 0.1\nduration_s = 30\n",
        ),
        1,
        5,
    );
    assert_safe(&s);
    let ev = events(&s);
    let t = first_takeover(&ev);
    assert_eq!(t["cause"], "link_loss");
    assert_eq!(t["answer"], "reengage_once");
    assert_eq!(ev.iter().filter(|e| e["event"] == "reengaged").count(), 1);
    assert!(
        ev.iter()
            .any(|e| e["event"] == "returning" && e["reason"] == "takeover")
    );
}

#[test]
fn px4s_battery_failsafe_returns_and_guard_yields() {
    // A PX4 whose critical level is above GUARD's reserve acts first.
    let s = run(
        &with_fault("[px4]\nBAT_CRIT_THR = 0.5\nBAT_EMERGEN_THR = 0.05\n"),
        1,
        6,
    );
    assert_safe(&s);
    let ev = events(&s);
    let t = first_takeover(&ev);
    assert_eq!(t["cause"], "low_battery");
    assert_eq!(t["mode"], "return");
    assert_eq!(t["answer"], "yield");
    assert!(ev.iter().any(|e| e["world"] == "autopilot"));
    assert!(ev.iter().any(|e| e["event"] == "docked"));
    assert_eq!(s.summary.landed_away, 0);
}

/// A world paced in pieces (a ground station's twin) runs exactly the
/// night `World::run` runs, and an operator's pause is heard and logged.
#[test]
fn a_paced_world_is_the_same_world_and_hears_the_operator() {
    use guard_core::mission::{FlightStatus, Input};
    use guard_core::time::Duration;
    use guard_twin::{RunConfig, World};
    let f = farm("guard-paper");
    let sc = Scenario::default();
    let plan = guard_core::plan::plan(&f, &sc.plan).expect("plan");
    let cfg = RunConfig {
        from: date("2025-07-01"),
        to: date("2025-07-01"),
        seed: 4,
        with_drones: true,
        trace_night: None,
        keep_log: true,
        record_missions: false,
    };
    let whole = World::new(&f, &plan, &sc, cfg.clone())
        .expect("world")
        .run();
    let mut w = World::new(&f, &plan, &sc, cfg.clone()).expect("world");
    let mut text = Vec::new();
    let mut t = w.now();
    while w.run_until(t) {
        text.extend(w.take_log());
        t = t + Duration::from_secs(97);
    }
    text.extend(w.take_log());
    let paced = w.into_outcome();
    assert_eq!(paced.log_sha256, whole.log_sha256);
    assert_eq!(Some(text), whole.log);

    // Paused an hour after dusk: it hovers, the log says so, the view too.
    let mut w = World::new(&f, &plan, &sc, cfg).expect("world");
    let mut t = w.now();
    while w.patrol_window().is_none() {
        t = t + Duration::from_secs(600);
        assert!(w.run_until(t));
    }
    let (dusk, _) = w.patrol_window().expect("window");
    assert!(w.run_until(dusk + Duration::from_secs(1800)));
    while w.view().drones[0].mission.status != FlightStatus::Patrolling {
        let t = w.now() + Duration::from_secs(10);
        assert!(w.run_until(t));
    }
    w.operator(1, Input::OperatorPause).expect("pause");
    assert!(w.operator(2, Input::OperatorPause).is_err());
    assert!(w.operator(1, Input::LinkLost).is_err());
    let then = w.now();
    assert!(w.run_until(then + Duration::from_secs(120)));
    let a = w.view().drones[0].position_m;
    assert!(w.run_until(then + Duration::from_secs(240)));
    let v = w.view();
    let b = v.drones[0].position_m;
    assert!(v.drones[0].mission.paused);
    assert!((a[0] - b[0]).hypot(a[1] - b[1]) < 0.01, "{a:?} -> {b:?}");
    let log = String::from_utf8(w.take_log()).expect("utf-8");
    assert!(log.contains("\"event\":\"paused\""));
}

/// The shipped learned supervisor (`fixtures/policies/supervisor.toml`)
/// flies a month on both farms with zero violations: the shield replaces
/// its forbidden choices (counted), it flies fewer hours than the rules,
/// and a policy file that is missing or broken is refused with its name.
#[test]
fn the_learned_supervisor_flies_safely_under_the_shield() {
    let path = common::fixture("policies/supervisor.toml");
    let (learned, _) = Scenario::read_file(Some(&path)).expect("the shipped policy loads");
    assert_eq!(learned.policy.kind, guard_twin::PolicyKind::Learned);
    for name in ["guard-paper", "creek-bend"] {
        let season = |sc: &Scenario| {
            run_season(
                &farm(name),
                sc,
                1,
                date("2025-07-01"),
                date("2025-07-30"),
                4,
                None,
                false,
                None,
                &mut |_| {},
            )
            .expect("season runs")
        };
        let (l, r) = (season(&learned), season(&Scenario::default()));
        assert_safe(&l);
        assert_eq!(l.summary.policy, guard_twin::PolicyKind::Learned);
        assert!(l.summary.policy_decisions > 0);
        assert!(l.summary.shield_overrides <= l.summary.policy_decisions);
        assert_eq!(
            r.summary.shield_overrides, 0,
            "the rules never ask for the forbidden"
        );
        assert!(
            l.summary.flight_hours < r.summary.flight_hours,
            "{name}: learned {} h, rules {} h",
            l.summary.flight_hours,
            r.summary.flight_hours
        );
        assert!(
            l.summary.deer_deterred > 0,
            "{name}: the learned policy deters deer"
        );
    }
    let dir = common::tempdir("learned-policy");
    let sc = dir.join("s.toml");
    std::fs::write(&sc, "[policy]\nkind = \"learned\"\nfile = \"gone.json\"\n").expect("write");
    let e = Scenario::read_file(Some(&sc)).expect_err("missing policy");
    assert!(
        e.contains("cannot read the policy") && e.contains("gone.json"),
        "{e}"
    );
    std::fs::write(
        dir.join("gone.json"),
        "{\"format\": \"guard-policy-mlp/9\"}",
    )
    .expect("write");
    let e = Scenario::read_file(Some(&sc)).expect_err("broken policy");
    assert!(
        e.contains("gone.json") && e.contains("not a GUARD policy file"),
        "{e}"
    );
    let e = Scenario::parse("[policy]\nkind = \"learned\"\n").expect_err("no file");
    assert!(e.to_string().contains("policy"), "{e}");
}

/// Where the confirmed tracks of a week of nights with no deer lay, by
/// night, and the deterrence flights flown at them.
fn confirmations_without_deer(sc: &Scenario, seed: u64) -> (Vec<(String, [f64; 2])>, u32) {
    let mut sc = sc.clone();
    sc.deer.visits_per_night = 0.0;
    let s = run(&sc, 7, seed);
    assert_safe(&s);
    let mut night = String::new();
    let mut at = Vec::new();
    for e in events(&s) {
        if e["world"] == "night" {
            night = e["date"].as_str().unwrap_or_default().to_string();
        }
        if e["event"] == "deer_confirmed" {
            let p = &e["position_m"];
            at.push((
                night.clone(),
                [p[0].as_f64().expect("x"), p[1].as_f64().expect("y")],
            ));
        }
    }
    (at, s.summary.false_deterrence_flights)
}

/// Places (confirmations within 6 m of each other's first) and the most
/// nights one place came back on.
fn places(at: &[(String, [f64; 2])]) -> (usize, usize) {
    let mut places: Vec<([f64; 2], std::collections::BTreeSet<String>)> = Vec::new();
    for (night, p) in at {
        match places
            .iter_mut()
            .find(|(q, _)| (q[0] - p[0]).hypot(q[1] - p[1]) < 6.0)
        {
            Some((_, nights)) => {
                nights.insert(night.clone());
            }
            None => places.push((*p, [night.clone()].into())),
        }
    }
    let most = places.iter().map(|(_, n)| n.len()).max().unwrap_or(0);
    (places.len(), most)
}

#[test]
fn false_positives_come_back_to_the_same_places_night_after_night() {
    // The as-flown detector's false positives, with no deer at all: they
    // stick to the field's clutter, so the tracker confirms the same few
    // places again on pass after pass, night after night, and the drone
    // flies at them. Scattered at random (no clutter), the same rate gives
    // as many places as confirmations.
    let text =
        std::fs::read_to_string(common::fixture("scenarios/as-flown.toml")).expect("fixture");
    let sticky = Scenario::parse(&text).expect("scenario");
    assert!(sticky.sensing.clutter_per_ha > 0.0);
    let (at, false_flights) = confirmations_without_deer(&sticky, 3);
    let (n_places, most_nights) = places(&at);
    eprintln!(
        "sticky: {} confirmations at {n_places} places, the busiest on {most_nights} nights; {false_flights} deterrence flights",
        at.len()
    );
    assert!(at.len() >= 20, "{} confirmations", at.len());
    assert!(
        false_flights > 0,
        "no deterrence flight at a false positive"
    );
    assert!(
        n_places * 3 <= at.len(),
        "{} confirmations at {n_places} places",
        at.len()
    );
    assert!(
        most_nights >= 4,
        "the busiest place came back on {most_nights} of 7 nights"
    );

    let mut scattered = sticky.clone();
    scattered.sensing.clutter_per_ha = 0.0;
    let (at, _) = confirmations_without_deer(&scattered, 3);
    let (n_places, _) = places(&at);
    eprintln!("scattered: {} confirmations at {n_places} places", at.len());
    assert!(
        n_places * 3 > at.len() * 2,
        "random false positives: {} confirmations at only {n_places} places",
        at.len()
    );
}
