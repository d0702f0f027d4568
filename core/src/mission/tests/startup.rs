//! The start-up rules carried out: the mission started by a real driver
//! (`startup_rules` on) finds the vehicle in each state a restart can
//! leave it in, and does what `startup.rs` says, on the scripted bench.

use super::*;
use crate::mission::startup::{Found, StartAnswer};

/// A mission that finds the vehicle at start, on the bench with the
/// window open (dusk 60 s after the bench's start).
fn starting() -> Bench {
    let cfg = MissionConfig {
        startup_rules: true,
        ..MissionConfig::default()
    };
    let mut b = Bench::with(cfg, 8 * 3600);
    b.now = b.now + Duration::from_secs(120);
    b
}

fn status(mode: AutopilotMode, armed: bool) -> Input {
    Input::Autopilot(AutopilotStatus {
        mode,
        failsafe: false,
        armed,
        cause: None,
        detail: format!("{mode:?}"),
    })
}

fn at(p: [f64; 3], armed: bool, landed: LandedState) -> Input {
    Input::Telemetry(Telemetry {
        position_m: p,
        armed,
        landed,
    })
}

impl Bench {
    /// An input, and the events it gave.
    fn feed(&mut self, i: Input) {
        self.input(i);
        self.run(self.now);
    }

    fn started(&self) -> Vec<(Found, StartAnswer)> {
        self.log
            .iter()
            .filter_map(|e| match e {
                Event::Started { found, answer, .. } => Some((*found, *answer)),
                _ => None,
            })
            .collect()
    }

    fn flew(&self) -> Vec<Command> {
        self.cmds
            .iter()
            .map(|(_, c)| c.clone())
            .filter(flies)
            .collect()
    }
}

#[test]
fn nothing_is_flown_before_the_vehicle_has_been_heard() {
    let mut b = starting();
    // Telemetry before any heartbeat: "disarmed" is only the adapter's
    // default, so it decides nothing.
    b.feed(at([10.0, 10.0, 0.0], false, LandedState::OnGround));
    b.run(b.now + Duration::from_secs(600));
    assert!(b.started().is_empty());
    assert!(b.flew().is_empty(), "{:?}", b.flew());
    assert_eq!(b.m.flight_status(), FlightStatus::Autopilot);
}

#[test]
fn disarmed_on_its_pad_it_flies_the_night_as_usual() {
    let mut b = starting();
    b.feed(status(AutopilotMode::Hold, false));
    b.feed(at([10.1, 9.9, 0.0], false, LandedState::OnGround));
    assert_eq!(b.started(), vec![(Found::OnPad, StartAnswer::Dock)]);
    b.run(b.now + Duration::from_secs(600));
    assert!(
        b.flew()
            .first()
            .is_some_and(|c| matches!(c, Command::TakeOff { .. }))
    );
    assert!(b.log.iter().any(|e| matches!(e, Event::LapComplete { .. })));
}

#[test]
fn a_restart_on_its_pad_with_a_low_pack_charges_it_then_flies() {
    let mut b = starting();
    b.soc = 0.35;
    b.feed(Input::Battery(battery(0.35)));
    b.feed(status(AutopilotMode::Hold, false));
    b.feed(at([10.1, 9.9, 0.0], false, LandedState::OnGround));
    assert_eq!(b.started(), vec![(Found::OnPad, StartAnswer::Dock)]);
    b.run(b.now + Duration::from_secs(5));
    assert!(
        b.cmds.is_empty(),
        "before the dock has spoken: {:?}",
        b.cmds
    );
    let d = b.dock(true, ChargerState::Idle);
    b.feed(d);
    b.run(b.now + Duration::from_secs(3 * 3600));
    let charge = b.cmds.iter().position(|(_, c)| *c == Command::StartCharge);
    let takeoff = b
        .cmds
        .iter()
        .position(|(_, c)| matches!(c, Command::TakeOff { .. }));
    assert!(charge.is_some(), "no charge asked for: {:?}", b.cmds);
    assert!(
        takeoff.zip(charge).is_some_and(|(t, c)| t > c),
        "{:?}",
        b.cmds
    );
    assert!(
        b.log
            .iter()
            .any(|e| matches!(e, Event::ChargeComplete { .. }))
    );
}

#[test]
fn armed_on_the_ground_it_waits_for_px4_to_disarm_then_flies() {
    let mut b = starting();
    b.feed(status(AutopilotMode::Hold, true));
    b.feed(at([10.0, 10.0, 0.0], true, LandedState::OnGround));
    b.run(b.now + Duration::from_secs(30));
    assert_eq!(
        b.started(),
        vec![(
            Found::ArmedOnGround { distance_m: 0.0 },
            StartAnswer::AwaitDisarm
        )]
    );
    assert!(b.flew().is_empty(), "{:?}", b.flew());
    // PX4's COM_DISARM_PRFLT disarms it.
    b.feed(status(AutopilotMode::Hold, false));
    b.feed(at([10.0, 10.0, 0.0], false, LandedState::OnGround));
    assert_eq!(b.started()[1], (Found::OnPad, StartAnswer::Dock));
    b.run(b.now + Duration::from_secs(600));
    assert!(matches!(b.flew().first(), Some(Command::TakeOff { .. })));
}

#[test]
fn in_the_air_under_offboard_it_waits_for_px4s_failsafe_then_takes_the_hold_back_once() {
    let mut b = starting();
    b.px4_has_it = true;
    b.feed(status(AutopilotMode::Guided, true));
    b.feed(at([60.0, 40.0, 15.0], true, LandedState::InAir));
    b.run(b.now + Duration::from_secs(1));
    assert_eq!(
        b.started(),
        vec![(
            Found::InAir {
                mode: AutopilotMode::Guided
            },
            StartAnswer::AwaitFailsafe
        )]
    );
    assert!(b.cmds.is_empty(), "nothing before PX4 acts: {:?}", b.cmds);
    // COM_OF_LOSS_T later PX4 holds.
    b.feed(status(AutopilotMode::Hold, true));
    b.feed(at([60.0, 40.0, 15.0], true, LandedState::InAir));
    assert_eq!(
        b.started()[1].1,
        StartAnswer::Takeover {
            cause: TakeoverCause::LinkLoss
        }
    );
    assert_eq!(
        b.takeovers(),
        vec![(TakeoverCause::LinkLoss, TakeoverAnswer::ReengageOnce)]
    );
    b.run(b.now + Duration::from_secs(10));
    let engages: Vec<_> = b
        .cmds
        .iter()
        .filter(|(_, c)| matches!(c, Command::Engage { .. }))
        .collect();
    assert_eq!(engages.len(), 1);
    assert!(b.log.iter().any(|e| matches!(
        e,
        Event::Returning {
            reason: ReturnReason::Takeover,
            ..
        }
    )));
    // Home from where it held: the first leg starts there.
    let first_goto = b.cmds.iter().find_map(|(_, c)| match c {
        Command::GoTo { target_m, .. } => Some(DVec2::new(target_m[0], target_m[1])),
        _ => None,
    });
    assert!(first_goto.is_some(), "{:?}", b.cmds);
}

#[test]
fn px4s_own_return_is_left_to_finish_and_a_landing_on_the_pad_docks() {
    let mut b = starting();
    b.px4_has_it = true;
    b.feed(status(AutopilotMode::Return, true));
    b.feed(at([60.0, 40.0, 15.0], true, LandedState::InAir));
    assert_eq!(
        b.takeovers(),
        vec![(TakeoverCause::LinkLoss, TakeoverAnswer::Yield)],
        "{:#?}",
        b.log
    );
    b.run(b.now + Duration::from_secs(120));
    assert!(b.flew().is_empty(), "{:?}", b.flew());
    // PX4 lands it on the pad and disarms.
    b.feed(status(AutopilotMode::Land, false));
    b.feed(at([10.3, 10.2, 0.0], false, LandedState::OnGround));
    let i = b.dock(true, ChargerState::Idle);
    b.feed(i);
    b.run(b.now + Duration::from_secs(60));
    assert!(b.log.iter().any(|e| matches!(e, Event::Docked)));
}

#[test]
fn under_a_pilots_sticks_the_pilot_keeps_it() {
    let mut b = starting();
    b.px4_has_it = true;
    b.feed(status(AutopilotMode::Manual, true));
    b.feed(at([60.0, 40.0, 15.0], true, LandedState::InAir));
    assert_eq!(
        b.takeovers(),
        vec![(TakeoverCause::Pilot, TakeoverAnswer::Yield)]
    );
    b.run(b.now + Duration::from_secs(600));
    assert!(b.flew().is_empty(), "{:?}", b.flew());
}

#[test]
fn found_away_from_its_pad_it_stays_until_carried_back() {
    let mut b = starting();
    b.feed(status(AutopilotMode::Hold, false));
    b.feed(at([70.0, 50.0, 0.0], false, LandedState::OnGround));
    assert!(b.m.landed_away());
    assert!(
        matches!(b.started()[0], (Found::Away { distance_m }, StartAnswer::StayAway) if distance_m > 60.0)
    );
    b.run(b.now + Duration::from_secs(3600));
    assert!(b.flew().is_empty(), "{:?}", b.flew());
    // Carried back to the pad; an operator resumes it.
    b.feed(at([10.2, 10.1, 0.0], false, LandedState::OnGround));
    b.feed(Input::OperatorResume);
    assert!(!b.m.landed_away());
    assert!(b.log.iter().any(|e| matches!(e, Event::Docked)));
}

#[test]
fn a_lost_link_at_start_decides_nothing_until_it_is_back() {
    let mut b = starting();
    b.feed(status(AutopilotMode::Hold, false));
    b.feed(Input::LinkLost);
    b.feed(at([10.0, 10.0, 0.0], false, LandedState::OnGround));
    assert!(b.started().is_empty());
    b.feed(Input::LinkRestored);
    b.feed(at([10.0, 10.0, 0.0], false, LandedState::OnGround));
    assert_eq!(b.started(), vec![(Found::OnPad, StartAnswer::Dock)]);
}
