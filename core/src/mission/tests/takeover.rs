//! Takeovers on the scripted bench: what GUARD does when PX4, a pilot or
//! a ground station takes the vehicle (PX4's failsafes, link-loss holds,
//! a vehicle that will not arm or fly), and never fighting them.

use super::*;

#[test]
fn a_failsafe_landing_in_the_field_is_never_undone() {
    let mut b = Bench::patrolling();
    // GPS goes; PX4's failsafe descends blind.
    b.input(Input::Gps(GpsStatus {
        fix: false,
        eph_m: 99.0,
    }));
    let t0 = b.now;
    b.px4_has_it = true;
    b.input(autopilot(AutopilotMode::Land, true));
    b.run(t0 + Duration::from_secs(1));
    assert_eq!(
        b.takeovers(),
        vec![(TakeoverCause::PositionLoss, TakeoverAnswer::Yield)]
    );
    assert_eq!(b.m.flight_status(), FlightStatus::Autopilot);
    assert!(b.commands_since(t0).contains(&Command::Release));
    // The GPS comes back while PX4 lands; GUARD keeps its hands off.
    b.input(Input::Gps(GpsStatus {
        fix: true,
        eph_m: 0.05,
    }));
    b.run(t0 + Duration::from_secs(30));
    // On the ground in the field, disarmed.
    b.input(telemetry_at(DVec2::new(60.0, 40.0), true));
    b.run(t0 + Duration::from_secs(4 * 3600));
    assert!(b.m.landed_away());
    assert!(
        b.log
            .iter()
            .any(|e| matches!(e, Event::LandedAway { distance_m, .. } if *distance_m > 50.0))
    );
    let after: Vec<_> = b.commands_since(t0).into_iter().filter(flies).collect();
    assert!(after.is_empty(), "commands after PX4's landing: {after:?}");
    // An operator's word is not enough while telemetry has it in the field.
    b.input(Input::OperatorResume);
    assert!(b.m.landed_away());
    // Carried back to the pad: it docks, charges, and may fly again.
    b.input(telemetry_at(DVec2::new(10.2, 10.1), true));
    b.input(Input::OperatorResume);
    assert_eq!(b.m.flight_status(), FlightStatus::Docked);
}

#[test]
fn a_link_loss_hold_is_taken_back_once_and_flown_home() {
    let mut b = Bench::patrolling();
    let t0 = b.now;
    b.input(Input::LinkLost);
    b.px4_has_it = true;
    b.now = b.now + Duration::from_secs(20);
    // PX4 held on its own; its heartbeat says so before the link is back.
    b.input(autopilot(AutopilotMode::Hold, false));
    b.input(Input::LinkRestored);
    b.run(b.now + Duration::from_secs(3));
    assert_eq!(
        b.takeovers(),
        vec![(TakeoverCause::LinkLoss, TakeoverAnswer::ReengageOnce)]
    );
    assert!(
        !b.commands_since(t0)
            .iter()
            .any(|c| matches!(c, Command::Engage { .. })),
        "not before the link is steady"
    );
    b.run(b.now + Duration::from_secs(10));
    let engages = |b: &Bench| {
        b.commands_since(t0)
            .iter()
            .filter(|c| matches!(c, Command::Engage { .. }))
            .count()
    };
    assert_eq!(engages(&b), 1);
    assert!(b.log.iter().any(|e| matches!(
        e,
        Event::Reengaged {
            cause: TakeoverCause::LinkLoss
        }
    )));
    assert!(b.log.iter().any(|e| matches!(
        e,
        Event::Returning {
            reason: ReturnReason::Takeover,
            ..
        }
    )));
    b.input(autopilot(AutopilotMode::Guided, false));
    // PX4 takes it again in the same flight: no second re-engagement.
    b.px4_has_it = true;
    b.input(autopilot(AutopilotMode::Hold, false));
    b.run(b.now + Duration::from_secs(120));
    assert_eq!(engages(&b), 1);
    assert_eq!(b.takeovers()[1].1, TakeoverAnswer::AskReturn);
    assert_eq!(
        b.commands_since(t0)
            .iter()
            .filter(|c| matches!(c, Command::ReturnHome { .. }))
            .count(),
        1
    );
}

#[test]
fn the_pilot_always_wins_and_a_landing_on_the_pad_docks() {
    let mut b = Bench::patrolling();
    let t0 = b.now;
    b.px4_has_it = true;
    b.input(autopilot(AutopilotMode::Manual, false));
    b.run(t0 + Duration::from_secs(600));
    assert_eq!(
        b.takeovers(),
        vec![(TakeoverCause::Pilot, TakeoverAnswer::Yield)]
    );
    let after: Vec<_> = b
        .commands_since(t0)
        .into_iter()
        .filter(|c| flies(c) || matches!(c, Command::ReturnHome { .. }))
        .collect();
    assert!(after.is_empty(), "{after:?}");
    // The pilot puts it on the pad: it docks as after its own landing.
    b.input(telemetry_at(DVec2::new(10.3, 10.0), true));
    let i = b.dock(true, ChargerState::Idle);
    b.input(i);
    b.run(b.now + Duration::from_secs(3 * 3600));
    assert!(b.log.iter().any(|e| matches!(e, Event::Docked)));
    // ... and stays there until an operator resumes it.
    let took_off = |b: &Bench| b.count(|e| matches!(e, Event::TookOff { .. }));
    assert_eq!(took_off(&b), 1);
    b.px4_has_it = false;
    b.input(Input::OperatorResume);
    b.run(b.now + Duration::from_secs(600));
    assert_eq!(took_off(&b), 2);
    // An operator changing the mode from a ground station is obeyed too.
    let mut b = Bench::patrolling();
    b.px4_has_it = true;
    b.input(autopilot(AutopilotMode::Return, false));
    b.run(b.now + Duration::from_secs(1));
    assert_eq!(
        b.takeovers(),
        vec![(TakeoverCause::Operator, TakeoverAnswer::Yield)]
    );
}

#[test]
fn a_vehicle_that_never_lets_guard_fly_is_sent_home_by_its_own_return() {
    let mut b = Bench::new();
    b.goto_ok = false;
    let end = b.now + Duration::from_secs(1800);
    b.run(end);
    assert!(
        b.takeovers()
            .contains(&(TakeoverCause::Refused, TakeoverAnswer::AskReturn)),
        "{:#?}",
        b.log
    );
    let returns = b
        .cmds
        .iter()
        .filter(|(_, c)| matches!(c, Command::ReturnHome { .. }))
        .count();
    assert_eq!(returns, 1);
    // Refused once to engage: it never insists.
    let mut b = Bench::patrolling();
    b.engage_ok = false;
    let t0 = b.now;
    b.input(Input::LinkLost);
    b.px4_has_it = true;
    b.input(autopilot(AutopilotMode::Hold, false));
    b.input(Input::LinkRestored);
    b.run(t0 + Duration::from_secs(300));
    let c = b.commands_since(t0);
    assert_eq!(
        c.iter()
            .filter(|c| matches!(c, Command::Engage { .. }))
            .count(),
        1
    );
    assert_eq!(
        c.iter()
            .filter(|c| matches!(c, Command::ReturnHome { .. }))
            .count(),
        1
    );
}

#[test]
fn a_vehicle_that_will_not_arm_is_asked_less_and_less_often() {
    let mut b = Bench::new();
    b.takeoff_ok = false;
    let t0 = b.now;
    b.run(t0 + Duration::from_secs(3600));
    let asks: Vec<Timestamp> = b
        .cmds
        .iter()
        .filter(|(_, c)| matches!(c, Command::TakeOff { .. }))
        .map(|(t, _)| *t)
        .collect();
    // Four tries (one and three retries) a round, rounds 60, 120, 180 ... s apart.
    let rounds =
        b.count(|e| matches!(e, Event::NoGo { reason } if reason.contains("refused to take off")));
    assert!((5..=12).contains(&rounds), "{rounds} rounds in an hour");
    assert!(
        asks.len() <= 4 * (rounds + 1),
        "{} take-off commands",
        asks.len()
    );
    b.takeoff_ok = true;
    let t1 = b.now;
    b.run(t1 + Duration::from_secs(1800));
    assert!(
        b.commands_since(t1)
            .iter()
            .any(|c| matches!(c, Command::GoTo { .. })),
        "flies once the vehicle arms"
    );
}

#[test]
fn a_cause_named_after_the_mode_change_renames_the_takeover_once() {
    let mut b = Bench::patrolling();
    let t0 = b.now;
    b.px4_has_it = true;
    // PX4 holds on a failsafe it has not named yet...
    b.input(autopilot(AutopilotMode::Hold, true));
    b.run(t0 + Duration::from_secs(1));
    assert_eq!(
        b.takeovers(),
        vec![(TakeoverCause::Failsafe, TakeoverAnswer::AskReturn)]
    );
    // ... and its health report names the fence a moment later.
    let named = |cause| {
        Input::Autopilot(AutopilotStatus {
            mode: AutopilotMode::Hold,
            failsafe: true,
            armed: true,
            cause: Some(cause),
            detail: "AUTO.LOITER, failsafe; Geofence violation".into(),
        })
    };
    b.input(named(TakeoverCause::Geofence));
    // A second naming in the same takeover changes nothing.
    b.input(named(TakeoverCause::LowBattery));
    b.run(t0 + Duration::from_secs(60));
    let renames: Vec<_> = b
        .log
        .iter()
        .filter_map(|e| match e {
            Event::TakeoverNamed { cause, answer, .. } => Some((*cause, *answer)),
            _ => None,
        })
        .collect();
    assert_eq!(
        renames,
        vec![(TakeoverCause::Geofence, TakeoverAnswer::AskReturn)]
    );
    // One takeover, one request for PX4's own return.
    assert_eq!(b.takeovers().len(), 1);
    let returns = b
        .commands_since(t0)
        .iter()
        .filter(|c| matches!(c, Command::ReturnHome { .. }))
        .count();
    assert_eq!(returns, 1);
    // Home on the pad: a fence GUARD's plan crossed keeps it on the ground
    // until an operator resumes it.
    b.input(telemetry_at(DVec2::new(10.3, 10.0), true));
    let i = b.dock(true, ChargerState::Idle);
    b.input(i);
    b.run(b.now + Duration::from_secs(3 * 3600));
    assert!(b.log.iter().any(|e| matches!(e, Event::Docked)));
    let took_off = b.count(|e| matches!(e, Event::TookOff { .. }));
    assert_eq!(took_off, 1);
}

#[test]
fn the_hops_own_take_off_heard_late_is_no_takeover() {
    let retried = || {
        let mut b = Bench::new();
        b.contacts_fail = 1;
        b.lands_before_hang = Some(1);
        let end = b.now + Duration::from_secs(3 * 3600);
        b.run(end);
        assert!(
            b.log
                .iter()
                .any(|e| matches!(e, Event::LandingRetry { attempt: 2 })),
            "{:#?}",
            b.log
        );
        assert_eq!(b.m.flight_status(), FlightStatus::Landing);
        b
    };
    // PX4's heartbeat still shows the hop's take-off, then its landing.
    let mut b = retried();
    b.input(autopilot(AutopilotMode::TakeOff, false));
    b.input(autopilot(AutopilotMode::Land, false));
    b.run(b.now + Duration::from_secs(1));
    assert!(b.takeovers().is_empty(), "{:#?}", b.log);
    // A ground station's hold in that landing is still a takeover.
    let mut b = retried();
    b.px4_has_it = true;
    b.input(autopilot(AutopilotMode::Hold, false));
    b.run(b.now + Duration::from_secs(1));
    assert_eq!(
        b.takeovers(),
        vec![(TakeoverCause::Operator, TakeoverAnswer::Yield)]
    );
}

/// A take-off flown under OFFBOARD: PX4 has started it, and GUARD's
/// command is not yet answered.
fn climbing_under_offboard() -> Bench {
    let mut b = Bench::new();
    b.px4_has_it = true;
    b.run(b.now + Duration::from_secs(65));
    assert!(
        b.cmds
            .iter()
            .any(|(_, c)| matches!(c, Command::TakeOff { .. })),
        "{:?}",
        b.cmds
    );
    b.input(autopilot(AutopilotMode::Guided, false));
    b.input(telemetry_at(DVec2::new(10.0, 10.0), false));
    b
}

#[test]
fn a_take_off_px4_landed_while_the_link_was_down_docks_and_is_not_flown_on() {
    let mut b = climbing_under_offboard();
    let t0 = b.now;
    b.input(Input::LinkLost);
    // PX4's offboard-loss failsafe lands it on the pad, unheard; then the
    // link is back and the vehicle is found disarmed on the ground.
    b.now = b.now + Duration::from_secs(300);
    b.input(Input::Autopilot(AutopilotStatus {
        mode: AutopilotMode::Land,
        failsafe: false,
        armed: false,
        cause: None,
        detail: "AUTO.LAND".into(),
    }));
    b.input(Input::LinkRestored);
    b.input(telemetry_at(DVec2::new(10.1, 10.0), true));
    b.run(b.now + Duration::from_secs(1));
    assert_eq!(
        b.takeovers(),
        vec![(TakeoverCause::LinkLoss, TakeoverAnswer::Yield)],
        "{:#?}",
        b.log
    );
    assert!(b.log.contains(&Event::Landed { attempt: 1 }));
    let resent: Vec<_> = b.commands_since(t0).into_iter().filter(flies).collect();
    assert!(
        resent.is_empty(),
        "flown on after PX4's landing: {resent:?}"
    );
    // The dock answers: it docks and charges as after its own landing.
    b.px4_has_it = false;
    let d = b.dock(true, ChargerState::Idle);
    b.input(d);
    b.run(b.now + Duration::from_secs(1));
    assert!(b.log.contains(&Event::Docked), "{:#?}", b.log);
}

#[test]
fn leaving_offboard_in_the_take_off_is_a_takeover() {
    // PX4 in its hold without a failsafe flag (COM_OBL_RC_ACT 5 does that).
    let mut b = climbing_under_offboard();
    b.input(autopilot(AutopilotMode::Hold, false));
    b.run(b.now + Duration::from_secs(1));
    assert_eq!(b.takeovers().len(), 1, "{:#?}", b.log);
    assert_eq!(b.m.flight_status(), FlightStatus::Autopilot);
}
