//! Property tests over whole runs of the twin: random farms, seeds, weather,
//! fault schedules and PX4 failsafe settings (the twin's flight controller
//! takes PX4's actions, and the referee checks its flights too). Whatever
//! happens: never outside the geofence, never inside an obstacle's
//! clearance, never below the reserve in flight, never a depleted pack,
//! docked at every dawn unless PX4 put the drone down in the field; GUARD
//! never flies a drone PX4 put down; every confirmed deer is answered or
//! declined for a reason the rules allow; the same seed gives the same
//! event log. The same holds whatever the supervisor policy chooses: a
//! policy drawing random actions, or the shipped learned one, flies under
//! the same shield.

mod common;

use common::random_farm::{build, cases, spec};
use guard_core::mission::{Action, Observation};
use guard_core::time::Date;
use guard_twin::scenario::{FaultKind, FaultSpec};
use guard_twin::{ExternalPolicy, Ledger, RunConfig, Scenario, World, run_season};
use proptest::prelude::*;
use serde_json::Value;
use std::cell::RefCell;
use std::rc::Rc;

const KINDS: [FaultKind; 9] = [
    FaultKind::LinkLoss,
    FaultKind::GpsDegraded,
    FaultKind::GpsLoss,
    FaultKind::DetectorSilent,
    FaultKind::DockContact,
    FaultKind::ChargerFault,
    FaultKind::Overheat,
    FaultKind::CommandRejected,
    FaultKind::TagHidden,
];

fn faults() -> impl Strategy<Value = Vec<FaultSpec>> {
    prop::collection::vec(
        (0usize..9, 0u32..3, 0.0f64..8.0, 5.0f64..900.0, 0.0f64..60.0),
        0..5,
    )
    .prop_map(|v| {
        v.into_iter()
            .map(|(k, night, at_h, duration_s, heat_w)| FaultSpec {
                kind: KINDS[k],
                night,
                at_h,
                // A flight controller that refuses every command for minutes
                // cannot be flown by anyone: its own failsafes govern then
                // (see docs/twin.md). Refusals here are glitches.
                duration_s: if KINDS[k] == FaultKind::CommandRejected {
                    duration_s.min(30.0)
                } else {
                    duration_s
                },
                heat_w,
                drone: 1,
            })
            .collect()
    })
}

/// Once PX4 put a drone down away from its pad, the drone does not take
/// off again before it is carried back.
fn check_put_down_stays_down(log: &str) -> Result<(), TestCaseError> {
    let mut away = std::collections::BTreeSet::new();
    for l in log.lines() {
        let e: Value = serde_json::from_str(l).expect("json");
        let d = e["drone"].as_u64().unwrap_or(0);
        if e["event"] == "landed_away" {
            away.insert(d);
        } else if e["world"] == "carried_back" {
            away.remove(&d);
        } else if e["event"] == "took_off" {
            prop_assert!(!away.contains(&d), "drone {d} took off from the field");
        }
    }
    Ok(())
}

/// Every confirmed track gets an answer right away: a deterrence, or a
/// decline for being busy, going home, short of energy, or another drone's.
fn check_answers(log: &str) -> Result<(), TestCaseError> {
    let ev: Vec<Value> = log
        .lines()
        .map(|l| serde_json::from_str(l).expect("json"))
        .collect();
    for (i, e) in ev.iter().enumerate() {
        if e["event"] != "deer_confirmed" {
            continue;
        }
        let (drone, track) = (&e["drone"], &e["track"]);
        let answer = ev[i + 1..].iter().find(|x| {
            &x["drone"] == drone && &x["track"] == track && x["event"] != "deer_confirmed"
        });
        let Some(a) = answer else {
            return Err(TestCaseError::fail(format!(
                "track {track} of drone {drone} never answered"
            )));
        };
        match a["event"].as_str() {
            Some("deterrence_started") => {}
            Some("deterrence_declined") => {
                let r = &a["reason"];
                let ok = r == "busy"
                    || r == "energy"
                    || r == "other_drone"
                    || r.get("returning").is_some();
                prop_assert!(ok, "declined for {r}");
            }
            other => {
                return Err(TestCaseError::fail(format!(
                    "track {track}: {other:?} before an answer"
                )));
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(10), ..ProptestConfig::default() })]

    #[test]
    fn whole_runs_keep_every_safety_rule(
        s in spec(),
        seed in any::<u64>(),
        wind in 0.0f64..9.0,
        rain in 0.0f64..0.2,
        visits in 0.5f64..6.0,
        faults in faults(),
        start in 0i64..150,
        obl in prop::sample::select(vec![3, 4, 5]),
        low_bat in prop::sample::select(vec![2, 3]),
    ) {
        let Some(farm) = build(&s) else { return Ok(()) };
        let mut sc = Scenario::default();
        sc.plan.grid.spacing_m = s.spacing;
        sc.weather.wind_mean_mps = wind;
        sc.weather.rain_start_per_h = rain;
        sc.deer.visits_per_night = visits;
        sc.px4.com_obl_rc_act = obl;
        sc.px4.com_low_bat_act = low_bat;
        // A PX4 that holds on a lost link hovers until the companion is
        // back: safe only while that fits the contingency hover GUARD keeps
        // in hand (90 s), which is why GUARD's set-up (docs/flying.md)
        // asks for a return instead.
        sc.faults = faults
            .into_iter()
            .map(|mut f| {
                if obl == 5 && f.kind == FaultKind::LinkLoss {
                    f.duration_s = f.duration_s.min(60.0);
                }
                f
            })
            .collect();
        let from = Date::from_days_since_epoch("2025-04-20".parse::<Date>().expect("date").days_since_epoch() + start);
        let to = Date::from_days_since_epoch(from.days_since_epoch() + 3);
        let drones = s.drones.min(farm.stations.len());
        let run = |seed| run_season(&farm, &sc, drones, from, to, seed, None, true, None, &mut |_| {});
        let a = match run(seed) {
            Ok(a) => a,
            // A random farm the planner cannot tour is the planner's to refuse.
            Err(guard_twin::SeasonError::Plan(_)) => return Ok(()),
            Err(e) => return Err(TestCaseError::fail(e.to_string())),
        };
        let v = a.summary.violations;
        prop_assert_eq!(v.total(), 0, "violations {:?} on farm {:?}", v, s);
        prop_assert!(a.nights.iter().all(|n| n.closed));
        let log = String::from_utf8(a.log.clone().expect("log")).expect("utf-8");
        check_answers(&log)?;
        check_put_down_stays_down(&log)?;
        let b = run(seed).expect("second run");
        prop_assert_eq!(a.summary.event_log_sha256, b.summary.event_log_sha256);
    }
}

/// A supervisor that answers every decision at random (seeded).
struct RandomPolicy(guard_twin::rng::Rand);

impl ExternalPolicy for RandomPolicy {
    fn decide(&mut self, _: usize, _: &Observation, _: &Ledger) -> Action {
        Action::ALL[self.0.below(Action::ALL.len())]
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: cases(12), ..ProptestConfig::default() })]

    #[test]
    fn random_and_learned_supervisor_choices_keep_every_safety_rule(
        s in spec(),
        seed in any::<u64>(),
        policy_seed in any::<u64>(),
        visits in 0.5f64..6.0,
        faults in faults(),
        start in 0i64..150,
        learned in any::<bool>(),
    ) {
        let Some(farm) = build(&s) else { return Ok(()) };
        // The shipped learned supervisor, or a policy answering at random.
        let mut sc = if learned {
            Scenario::read_file(Some(&common::fixture("policies/supervisor.toml")))
                .map_err(TestCaseError::fail)?
                .0
        } else {
            Scenario::default()
        };
        sc.plan.grid.spacing_m = s.spacing;
        sc.deer.visits_per_night = visits;
        sc.faults = faults;
        let mut pc = sc.plan.clone();
        pc.drones = s.drones.min(farm.stations.len());
        let Ok(plan) = guard_core::plan::plan(&farm, &pc) else { return Ok(()) };
        if plan.drones.iter().any(|d| !d.valid) {
            return Ok(());
        }
        let from = Date::from_days_since_epoch("2025-04-20".parse::<Date>().expect("date").days_since_epoch() + start);
        let cfg = RunConfig {
            from,
            to: Date::from_days_since_epoch(from.days_since_epoch() + 2),
            seed,
            with_drones: true,
            trace_night: None,
            keep_log: true,
            record_missions: false,
        };
        let mut world = World::new(&farm, &plan, &sc, cfg).map_err(TestCaseError::fail)?;
        if !learned {
            let policy = Rc::new(RefCell::new(RandomPolicy(guard_twin::rng::Rand::new(policy_seed, 7))));
            world = world.with_external_policy(policy);
        }
        let out = world.run();
        prop_assert!(out.stalled.is_none(), "{:?}", out.stalled);
        let v = out.nights.iter().fold(0, |a, n| a + n.violations.total());
        prop_assert_eq!(v, 0, "violations {:?}", out.nights.iter().map(|n| n.violations).collect::<Vec<_>>());
        prop_assert!(out.nights.iter().all(|n| n.closed));
        let (asked, overridden) = out.policy_counts;
        prop_assert!(overridden <= asked);
        let log = String::from_utf8(out.log.expect("log")).expect("utf-8");
        check_put_down_stays_down(&log)?;
    }
}
