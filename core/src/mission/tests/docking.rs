//! Docking and charging on the scripted bench: contacts that close badly,
//! a refused hop back onto the pad, docking given up safely, a pack that
//! reads higher once down, and a charge the dock did not start.

use super::*;

#[test]
fn contacts_that_close_badly_are_not_charged_through_and_the_landing_is_retried() {
    let mut b = Bench::new();
    b.contacts_high = 1;
    let end = b.now + Duration::from_secs(3 * 3600);
    b.run(end);
    let retry = b
        .log
        .iter()
        .position(|e| matches!(e, Event::LandingRetry { attempt: 2 }))
        .expect("a second landing");
    assert!(
        b.log[..retry].iter().any(|e| matches!(e, Event::Fault { fault: Fault::DockContact, detail } if detail.contains("80 mOhm"))),
        "{:#?}",
        b.log
    );
    // No charge through the bad contact: the first charge follows the retry.
    let first_charge = b
        .log
        .iter()
        .position(|e| matches!(e, Event::ChargeStarted { .. }))
        .expect("a charge");
    assert!(first_charge > retry, "{:#?}", b.log);
}

/// A vehicle that lands on bad contacts and then refuses the hop back
/// onto the pad (PX4 SITL refused to arm for health failures): the
/// mission asks a few times, then gives docking up and waits for an
/// operator, not asking every two seconds all night.
#[test]
fn a_refused_hop_back_onto_the_pad_gives_docking_up() {
    let mut b = Bench::new();
    b.contacts_fail = 1;
    b.takeoffs_before_refusal = Some(1);
    let end = b.now + Duration::from_secs(3 * 3600);
    b.run(end);
    assert!(
        b.log
            .iter()
            .any(|e| matches!(e, Event::LandingRetry { attempt: 2 })),
        "{:#?}",
        b.log
    );
    assert!(
        b.log
            .iter()
            .any(|e| matches!(e, Event::DockingAbandoned { attempts: 1 })),
        "{:#?}",
        b.log
    );
    assert!(b.m.docking_abandoned());
    let takeoffs = b
        .cmds
        .iter()
        .filter(|(_, c)| matches!(c, Command::TakeOff { .. }))
        .count();
    let tries = MissionConfig::default().command_retries as usize + 1;
    assert_eq!(takeoffs, 1 + tries, "{:#?}", b.cmds);
}

#[test]
fn retries_a_failed_docking_then_gives_up_safely() {
    let mut b = Bench::new();
    b.contacts_fail = 1;
    let end = b.now + Duration::from_secs(3 * 3600);
    b.run(end);
    assert!(
        b.log
            .iter()
            .any(|e| matches!(e, Event::LandingRetry { attempt: 2 }))
    );
    assert!(!b.m.docking_abandoned());

    let mut b = Bench::new();
    b.contacts_fail = 99;
    let end = b.now + Duration::from_secs(3 * 3600);
    b.run(end);
    assert!(
        b.log
            .iter()
            .any(|e| matches!(e, Event::DockingAbandoned { attempts: 3 }))
    );
    assert!(b.m.docking_abandoned());
    assert_eq!(b.count(|e| matches!(e, Event::TookOff { .. })), 1);
}

/// PX4 SITL's pack came down on 50 % and read 75 % a moment after it
/// disarmed (its simulated pack refills; a real LiPo's resting voltage reads
/// high too), while GUARD's last telemetry still said armed: with nothing
/// charging it, GUARD took off again on that reading. It must not.
#[test]
fn a_pack_that_reads_higher_once_down_is_not_flown_without_a_charge() {
    let mut b = Bench::new();
    b.charger_dead = true;
    b.armed_telemetry = true;
    b.run(b.now + Duration::from_secs(600));
    assert_eq!(b.m.flight_status(), FlightStatus::Patrolling);
    b.soc = 0.2;
    b.telemetry_in_flight();
    b.input(Input::Battery(battery(0.2)));
    b.run(b.now + Duration::from_secs(120));
    assert_eq!(b.m.flight_status(), FlightStatus::Docked, "{:#?}", b.log);
    // Down, the pack rests and reads high; nothing charges it.
    b.input(Input::Battery(battery(0.75)));
    b.run(b.now + Duration::from_secs(3600));
    let take_offs = |b: &Bench| b.count(|e| matches!(e, Event::TookOff { .. }));
    assert_eq!(take_offs(&b), 1, "took off again on a pack nothing charged");
    let why = b.log.iter().rev().find_map(|e| match e {
        Event::NoGo { reason } => Some(reason.clone()),
        _ => None,
    });
    assert!(
        why.as_deref()
            .is_some_and(|w| w.contains("reads 75 %") && w.contains("nothing has charged it")),
        "{why:?}"
    );
    // A charge that goes in counts: it flies again.
    b.charger_dead = false;
    b.input(b.dock(true, ChargerState::ConstantCurrent));
    b.input(Input::Battery(battery(0.65)));
    b.run(b.now + Duration::from_secs(600));
    assert!(
        take_offs(&b) >= 2,
        "{:#?}",
        &b.log[b.log.len().saturating_sub(8)..]
    );
}

/// Against PX4 SITL the dock emulator ignored a charge asked for while the
/// skids were still settling on the contacts, and GUARD sat on its pad at
/// 23 % for the rest of the night. A dock still idle on good contacts
/// `charger_start_s` after it was asked is asked again.
#[test]
fn a_charge_the_dock_did_not_start_is_asked_for_again() {
    let mut b = Bench::new();
    b.charger_dead = true;
    b.run(b.now + Duration::from_secs(600));
    assert_eq!(b.m.flight_status(), FlightStatus::Patrolling);
    b.soc = 0.2;
    b.telemetry_in_flight();
    b.input(Input::Battery(battery(0.2)));
    let asks = |b: &Bench| {
        b.cmds
            .iter()
            .filter(|(_, c)| *c == Command::StartCharge)
            .count()
    };
    // Home a second at a time, to be there when the charge is asked for.
    for _ in 0..300 {
        if asks(&b) > 0 {
            break;
        }
        b.run(b.now + Duration::from_secs(1));
    }
    assert_eq!(b.m.flight_status(), FlightStatus::Docked, "{:#?}", b.log);
    let first = asks(&b);
    assert_eq!(first, 1, "{:?}", &b.cmds[b.cmds.len().saturating_sub(4)..]);
    // Idle a moment after it was asked: the dock may still be starting.
    b.now = b.now + Duration::from_secs(4);
    b.input(b.dock(true, ChargerState::Idle));
    b.run(b.now + Duration::from_secs(1));
    assert_eq!(asks(&b), first, "asked again too soon");
    // Open contacts are not the dock's silence: the landing's business.
    b.now = b.now + Duration::from_secs(10);
    b.input(b.dock(false, ChargerState::Idle));
    b.run(b.now + Duration::from_secs(1));
    assert_eq!(asks(&b), first, "asked again on open contacts");
    // Still idle on good contacts after charger_start_s: asked again, and
    // this time the charge goes in and the drone flies.
    b.charger_dead = false;
    b.input(b.dock(true, ChargerState::Idle));
    b.run(b.now + Duration::from_secs(3 * 3600));
    let at: Vec<Timestamp> = b
        .cmds
        .iter()
        .filter(|(_, c)| *c == Command::StartCharge)
        .map(|(t, _)| *t)
        .collect();
    assert!(at.len() >= 2, "asked once only");
    let gap = at[1].since(at[0]).as_secs_f64();
    assert!((10.0..20.0).contains(&gap), "asked again after {gap} s");
    assert!(
        b.log
            .iter()
            .any(|e| matches!(e, Event::ChargeNotStarted { waited_s } if *waited_s >= 10.0)),
        "no charge_not_started"
    );
    let take_offs = b.count(|e| matches!(e, Event::TookOff { .. }));
    assert!(
        take_offs >= 2,
        "{:#?}",
        &b.log[b.log.len().saturating_sub(8)..]
    );
}

/// Against PX4 SITL the tag was lost three times and the drone came down
/// on the safe spot beside the dock on PX4's low-battery level; the hop
/// back onto the pad flew into PX4's critical-battery failsafe, which put
/// it down 2.5 m off the pad. A pack that cannot pay a hop above its
/// reserve stays where it is, and docking is given up.
#[test]
fn no_hop_back_onto_the_pad_on_a_pack_at_its_reserve() {
    let mut b = Bench::new();
    b.contacts_fail = 99;
    b.run(b.now + Duration::from_secs(600));
    assert_eq!(b.m.flight_status(), FlightStatus::Patrolling);
    // Home on the reserve itself (a landing that took too long).
    b.soc = 0.15;
    b.telemetry_in_flight();
    b.input(Input::Battery(battery(0.15)));
    b.run(b.now + Duration::from_secs(1800));
    assert!(
        !b.log
            .iter()
            .any(|e| matches!(e, Event::LandingRetry { .. })),
        "hopped on the reserve"
    );
    assert!(b.m.docking_abandoned());
    assert!(
        b.log.iter().any(|e| matches!(e, Event::Fault { detail, .. }
            if detail.contains("cannot pay another hop above its reserve"))),
        "{:#?}",
        &b.log[b.log.len().saturating_sub(6)..]
    );
}
