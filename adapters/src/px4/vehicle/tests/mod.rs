//! The PX4 adapter against scripted PX4 messages: modes, takeovers,
//! commands and acks, the upload, setpoints and the tag landing. Tests
//! that need time to pass drive the adapter through [`FakePx4`] (in
//! `fake.rs`), which steps to its deadlines, answers its commands and
//! follows its setpoints; the precision landing (`landing.rs`) keeps a
//! physics loop of its own (velocity lag and estimate bias that the fake
//! does not model).

use super::*;

mod fake;
mod landing;
use fake::FakePx4;

fn cfg() -> VehicleConfig {
    VehicleConfig {
        target_system: 1,
        target_component: 1,
        heartbeat_timeout_s: 3.0,
        ack_timeout_s: 1.0,
        retries: 2,
        setpoint_hz: 20.0,
        acceptance_m: 1.0,
        altitude_tolerance_m: 0.5,
        pad_tolerance_m: 0.1,
        station_m: DVec2::new(100.0, 50.0),
        frame: LocalFrame::new(LatLon {
            lat_deg: 44.9,
            lon_deg: -93.0,
        }),
        max_home_offset_m: 5.0,
        fence_inclusion: vec![
            DVec2::ZERO,
            DVec2::new(200.0, 0.0),
            DVec2::new(200.0, 150.0),
            DVec2::new(0.0, 150.0),
        ],
        fence_exclusions: vec![],
        mission_tour: Some(vec![DVec2::new(20.0, 20.0), DVec2::new(60.0, 20.0)]),
        mission_altitude_m: 15.0,
        precision: None,
        ask_truth: false,
    }
}

fn t(s: f64) -> Timestamp {
    Timestamp(1_000_000_000) + Duration::from_secs_f64(s)
}

fn heartbeat(custom_mode: u32, armed: bool) -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        base_mode: if armed {
            MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        } else {
            MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        },
        system_status: MavState::MAV_STATE_STANDBY,
        mavlink_version: 3,
    })
}

/// PX4 reports the vehicle 15 m up at (north, east) of its origin.
fn at_15m(v: &mut Px4Vehicle, x: f32, y: f32) {
    v.handle_message(
        t(0.0),
        1,
        &MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: 0,
            x,
            y,
            z: -15.0,
            vx: 0.0,
            vy: 0.0,
            vz: 0.0,
        }),
    );
}

fn drain(v: &mut Px4Vehicle) -> (Vec<MavMessage>, Vec<Input>) {
    let mut m = Vec::new();
    while let Some(x) = v.poll_transmit() {
        m.push(x);
    }
    let mut i = Vec::new();
    while let Some(x) = v.poll_input() {
        i.push(x);
    }
    (m, i)
}

#[test]
fn frames_relate_farm_and_ned_through_the_station() {
    let s = DVec2::new(100.0, 50.0);
    let p = DVec3::new(130.0, 90.0, 15.0);
    let ned = farm_to_ned(s, p);
    assert_eq!(ned, [40.0, 30.0, -15.0]);
    assert_eq!(ned_to_farm(s, ned[0], ned[1], ned[2]), p);
    assert_eq!(mode_name(6 << 16), "OFFBOARD");
    assert_eq!(mode_name((4 << 16) | (2 << 24)), "AUTO.TAKEOFF");
}

#[test]
fn heartbeat_watchdog_fence_upload_and_a_refused_takeoff() {
    let mut v = Px4Vehicle::new(cfg(), t(0.0));
    v.handle_timeout(t(0.0));
    let (m, _) = drain(&mut v);
    assert!(matches!(m[0], MavMessage::HEARTBEAT(_)), "our heartbeat");
    v.handle_message(t(0.1), 1, &heartbeat(0, false));
    let (m, i) = drain(&mut v);
    // PX4's mode first, then the link.
    assert!(
        matches!(&i[..], [Input::Autopilot(_), Input::LinkRestored]),
        "{i:?}"
    );
    assert!(m.iter().any(|x| matches!(x, MavMessage::MISSION_COUNT(c) if c.count == 4 && c.mission_type == MavMissionType::MAV_MISSION_TYPE_FENCE)));
    // No fence on the vehicle yet: take-off refused.
    v.handle_command(
        t(0.2),
        &Command::TakeOff {
            seq: 7,
            altitude_m: 15.0,
        },
    );
    let (_, i) = drain(&mut v);
    assert!(matches!(&i[..], [Input::Rejected { seq: 7, .. }]));
    // PX4 asks for the four vertices and accepts.
    for k in 0..4 {
        v.handle_message(
            t(0.3),
            1,
            &MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq: k,
                target_system: 255,
                target_component: 190,
                mission_type: MavMissionType::MAV_MISSION_TYPE_FENCE,
            }),
        );
    }
    let (m, _) = drain(&mut v);
    assert_eq!(
        m.iter()
            .filter(|x| matches!(x, MavMessage::MISSION_ITEM_INT(_)))
            .count(),
        4
    );
    v.handle_message(
        t(0.4),
        1,
        &MavMessage::MISSION_ACK(MISSION_ACK_DATA {
            target_system: 255,
            target_component: 190,
            mavtype: MavMissionResult::MAV_MISSION_ACCEPTED,
            mission_type: MavMissionType::MAV_MISSION_TYPE_FENCE,
            opaque_id: 0,
        }),
    );
    assert!(v.fence_accepted());
    // Then the tour: take-off, two waypoints, return.
    let (m, _) = drain(&mut v);
    assert!(m.iter().any(|x| matches!(x, MavMessage::MISSION_COUNT(c) if c.count == 4 && c.mission_type == MavMissionType::MAV_MISSION_TYPE_MISSION)), "{m:?}");
    v.handle_message(
        t(0.45),
        1,
        &MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
            seq: 3,
            target_system: 255,
            target_component: 190,
            mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
        }),
    );
    let (m, _) = drain(&mut v);
    assert!(
        matches!(&m[..], [MavMessage::MISSION_ITEM_INT(i)] if i.command == MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH && i.seq == 3)
    );
    assert!(!v.mission_accepted());
    // PX4's home: on the station.
    let home = cfg().frame.to_wgs84(cfg().station_m);
    v.handle_message(
        t(0.45),
        1,
        &MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: 0,
            lat: (home.lat_deg * 1e7) as i32,
            lon: (home.lon_deg * 1e7) as i32,
            alt: 250_000,
            relative_alt: 0,
            vx: 0,
            vy: 0,
            vz: 0,
            hdg: 0,
        }),
    );
    assert!(v.home_offset_m().is_some_and(|d| d < 0.1));
    // Arming denied: the core hears `Rejected` with PX4's reason.
    v.handle_message(
        t(0.45),
        1,
        &MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA::default()),
    );
    v.handle_command(
        t(0.5),
        &Command::TakeOff {
            seq: 8,
            altitude_m: 15.0,
        },
    );
    for k in 0..12 {
        v.handle_timeout(t(0.5 + k as f64 * 0.05));
    }
    drain(&mut v);
    v.handle_message(
        t(1.1),
        1,
        &MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
            result: MavResult::MAV_RESULT_DENIED,
            progress: 0,
            result_param2: 0,
            target_system: 255,
            target_component: 190,
        }),
    );
    let (_, i) = drain(&mut v);
    assert!(
        matches!(&i[..], [Input::Rejected { seq: 8, reason }] if reason.contains("DENIED")),
        "{i:?}"
    );
    // Silence: link lost after the timeout.
    v.handle_timeout(t(3.5));
    let (_, i) = drain(&mut v);
    assert!(i.contains(&Input::LinkLost));
}

fn is_arm(m: &MavMessage, on: bool) -> bool {
    matches!(m, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_COMPONENT_ARM_DISARM && (c.param1 == 1.0) == on)
}

#[test]
fn the_take_off_is_flown_under_offboard_so_a_lost_link_is_px4s_to_answer() {
    let mut px4 = FakePx4::on_the_pad(cfg());
    px4.ned = [0.1, -0.2, 0.0];
    px4.run_for(0.2);
    let from = px4.sent.len();
    px4.command(&Command::TakeOff {
        seq: 9,
        altitude_m: 15.0,
    });
    let reached = px4.run_until(10.0, |i| matches!(i, Input::Reached { seq: 9 }));
    assert!(reached.is_some(), "{:?}", px4.inputs);
    let sent = px4.sent_since(from);
    // Setpoints first (PX4 disarmed in OFFBOARD arms only with them).
    let arm_at = sent
        .iter()
        .position(|m| is_arm(m, true))
        .expect("arming sent");
    let setpoints_before = sent[..arm_at]
        .iter()
        .filter(|m| matches!(m, MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)))
        .count();
    assert!(
        setpoints_before >= 10,
        "{setpoints_before} setpoints before arming"
    );
    let switch_at = sent
        .iter()
        .position(|m| matches!(m, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_DO_SET_MODE))
        .expect("OFFBOARD asked for");
    assert!(arm_at < switch_at, "OFFBOARD only once armed");
    assert_eq!(set_mode_requests(&sent), 1, "one switch");
    assert_eq!(
        px4.sends_of(MavCmd::MAV_CMD_NAV_TAKEOFF),
        0,
        "PX4's own take-off mode has no failsafe for a lost companion"
    );
    // Setpoints straight above where it stood; up at 15 m when done.
    let above = sent.iter().find_map(|m| match m {
        MavMessage::SET_POSITION_TARGET_LOCAL_NED(p) => Some((p.x, p.y, p.z)),
        _ => None,
    });
    assert_eq!(above, Some((0.1, -0.2, -15.0)));
    assert!(px4.ned[2] <= -14.5, "{:?}", px4.ned);
    // The link goes silent: setpoints stop, so PX4's failsafe answers.
    px4.talking = false;
    let lost = px4.run_until(5.0, |i| *i == Input::LinkLost);
    let (at, _) = lost.expect("link lost");
    let after = px4
        .sent
        .iter()
        .filter(|(t, m)| *t > at && matches!(m, MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)))
        .count();
    px4.run_for(2.0);
    assert_eq!(after, 0, "no setpoint after the link was lost");
}

#[test]
fn a_take_off_px4_will_not_let_climb_is_disarmed_on_the_ground() {
    let mut px4 = FakePx4::on_the_pad(cfg());
    px4.answer = Box::new(|c| {
        Some(if c.command == MavCmd::MAV_CMD_DO_SET_MODE {
            MavResult::MAV_RESULT_TEMPORARILY_REJECTED
        } else {
            MavResult::MAV_RESULT_ACCEPTED
        })
    });
    px4.command(&Command::TakeOff {
        seq: 9,
        altitude_m: 15.0,
    });
    let refused = px4.run_until(5.0, |i| matches!(i, Input::Rejected { seq: 9, .. }));
    assert!(refused.is_some(), "{:?}", px4.inputs);
    assert!(px4.sent.iter().any(|(_, m)| is_arm(m, false)), "no disarm");
    assert!(!px4.armed, "PX4 left armed on the ground");
    assert_eq!(px4.ned[2], 0.0, "it never climbed");
}

#[test]
fn an_unanswered_command_is_retried_then_rejected() {
    let mut px4 = FakePx4::flying(cfg(), 0.02, -0.01);
    px4.answer = Box::new(|c| {
        (c.command != MavCmd::MAV_CMD_NAV_LAND).then_some(MavResult::MAV_RESULT_ACCEPTED)
    });
    let start = px4.now;
    px4.command(&Command::Land { seq: 3 });
    let rejected = px4.run_until(10.0, |i| matches!(i, Input::Rejected { seq: 3, .. }));
    let (at, _) = rejected.expect("rejected");
    assert_eq!(
        px4.sends_of(MavCmd::MAV_CMD_NAV_LAND),
        3,
        "the first send and two retries"
    );
    // Three ack timeouts of 1 s, and not much later.
    let waited = at.since(start).as_secs_f64();
    assert!((3.0..3.2).contains(&waited), "rejected after {waited} s");
    assert!(px4.v.link_up(), "PX4 was heard all along");
}

#[test]
fn a_sortie_against_the_fake_px4_takes_off_flies_and_lands_on_the_pad() {
    let mut px4 = FakePx4::on_the_pad(cfg());
    px4.command(&Command::TakeOff {
        seq: 1,
        altitude_m: 15.0,
    });
    assert!(
        px4.run_until(10.0, |i| matches!(i, Input::Reached { seq: 1 }))
            .is_some()
    );
    // Farm (130, 90) is 40 m north and 30 m east of the station.
    px4.command(&Command::GoTo {
        seq: 2,
        target_m: [130.0, 90.0, 15.0],
        speed_mps: 5.0,
    });
    assert!(
        px4.run_until(20.0, |i| matches!(i, Input::Reached { seq: 2 }))
            .is_some()
    );
    assert!(
        (px4.ned[0] - 40.0).abs() < 1.0 && (px4.ned[1] - 30.0).abs() < 1.0,
        "{:?}",
        px4.ned
    );
    px4.command(&Command::GoTo {
        seq: 3,
        target_m: [100.0, 50.0, 15.0],
        speed_mps: 5.0,
    });
    assert!(
        px4.run_until(20.0, |i| matches!(i, Input::Reached { seq: 3 }))
            .is_some()
    );
    px4.command(&Command::Land { seq: 4 });
    let landed = px4.run_until(30.0, |i| matches!(i, Input::Reached { seq: 4 }));
    assert!(landed.is_some(), "{:?}", px4.inputs);
    assert!(!px4.armed && px4.ned[2] == 0.0);
    let off = (px4.ned[0].powi(2) + px4.ned[1].powi(2)).sqrt();
    assert!(off <= 0.1, "landed {off} m from the pad");
    assert_eq!(px4.sends_of(MavCmd::MAV_CMD_NAV_LAND), 1);
    let rejected: Vec<_> = px4
        .inputs
        .iter()
        .filter(|(_, i)| matches!(i, Input::Rejected { .. }))
        .collect();
    assert!(rejected.is_empty(), "{rejected:?}");
}

#[test]
fn a_repeated_land_goes_on_with_the_landing_under_way() {
    let mut v = Px4Vehicle::new(cfg(), t(0.0));
    v.handle_message(t(0.0), 1, &heartbeat(0, true));
    at_15m(&mut v, 0.02, -0.01);
    drain(&mut v);
    v.handle_command(t(0.0), &Command::Land { seq: 3 });
    let lands = |m: &[MavMessage]| {
        m.iter()
            .filter(|x| matches!(x, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_NAV_LAND))
            .count()
    };
    let (m, _) = drain(&mut v);
    assert_eq!(lands(&m), 1);
    // PX4 acknowledges and lands; the core, not yet told, repeats.
    v.handle_message(
        t(0.2),
        1,
        &MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command: MavCmd::MAV_CMD_NAV_LAND,
            result: MavResult::MAV_RESULT_ACCEPTED,
            ..Default::default()
        }),
    );
    v.handle_command(t(5.0), &Command::Land { seq: 4 });
    let (m, _) = drain(&mut v);
    assert_eq!(lands(&m), 0, "no second NAV_LAND");
    assert!(!v.poll_log().is_some_and(|l| l.contains("settling")));
    // On the ground and disarmed: the newer number is reached.
    v.handle_message(t(9.0), 1, &heartbeat(0, false));
    v.handle_message(
        t(9.0),
        1,
        &MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
            vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
            landed_state: MavLandedState::MAV_LANDED_STATE_ON_GROUND,
        }),
    );
    let (_, i) = drain(&mut v);
    assert!(
        i.iter().any(|x| matches!(x, Input::Reached { seq: 4 })),
        "{i:?}"
    );
}

#[test]
fn attitude_gives_the_heading_and_sys_status_the_battery_without_battery_status() {
    let mut v = Px4Vehicle::new(cfg(), t(0.0));
    v.handle_message(t(0.0), 1, &heartbeat(0, false));
    assert_eq!(v.yaw_rad(), None);
    // PX4 yaw 0 is north: pi/2 counter-clockwise from east.
    v.handle_message(
        t(0.1),
        1,
        &MavMessage::ATTITUDE(ATTITUDE_DATA {
            yaw: 0.0,
            ..Default::default()
        }),
    );
    assert!((v.yaw_rad().expect("yaw") - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    let _ = drain(&mut v);
    let sys = MavMessage::SYS_STATUS(SYS_STATUS_DATA {
        battery_remaining: 64,
        voltage_battery: 22_800,
        current_battery: 1_250,
        ..Default::default()
    });
    v.handle_message(t(0.2), 1, &sys);
    let (_, inputs) = drain(&mut v);
    assert!(
        inputs.iter().any(|i| matches!(i, Input::Battery(b) if (b.soc - 0.64).abs() < 1e-9 && (b.voltage_v - 22.8).abs() < 1e-9)),
        "{inputs:?}"
    );
    // Once BATTERY_STATUS is heard, SYS_STATUS no longer speaks for the pack.
    v.handle_message(
        t(0.3),
        1,
        &MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
            battery_remaining: 63,
            ..Default::default()
        }),
    );
    let _ = drain(&mut v);
    v.handle_message(t(0.4), 1, &sys);
    let (_, inputs) = drain(&mut v);
    assert!(
        !inputs.iter().any(|i| matches!(i, Input::Battery(_))),
        "{inputs:?}"
    );
}

fn heartbeat_in(custom_mode: u32, status: MavState) -> MavMessage {
    let MavMessage::HEARTBEAT(mut h) = heartbeat(custom_mode, true) else {
        unreachable!()
    };
    h.system_status = status;
    MavMessage::HEARTBEAT(h)
}

/// New mode-switch requests (a retransmission counts its confirmation up).
fn set_mode_requests(m: &[MavMessage]) -> usize {
    m.iter()
        .filter(|x| matches!(x, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_DO_SET_MODE && c.confirmation == 0))
        .count()
}

fn statustext(text: &str) -> MavMessage {
    let mut t = STATUSTEXT_DATA::default();
    for (k, b) in text.bytes().take(50).enumerate() {
        t.text[k] = b;
    }
    t.severity = MavSeverity::MAV_SEVERITY_CRITICAL;
    MavMessage::STATUSTEXT(t)
}

/// A vehicle in OFFBOARD at 15 m, PX4 local north `n`, east `e`.
fn flying(c: VehicleConfig, n: f32, e: f32) -> Px4Vehicle {
    let offboard = u32::from(px4_mode::OFFBOARD) << 16;
    let mut v = Px4Vehicle::new(c, t(0.0));
    v.handle_message(
        t(0.0),
        1,
        &heartbeat_in(offboard, MavState::MAV_STATE_ACTIVE),
    );
    v.handle_message(
        t(0.0),
        1,
        &MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
            vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
            landed_state: MavLandedState::MAV_LANDED_STATE_IN_AIR,
        }),
    );
    at_15m(&mut v, n, e);
    drain(&mut v);
    v
}

fn event(name: &str, args: &[u8]) -> MavMessage {
    let mut e = EVENT_DATA {
        id: super::events::event_id(name),
        ..EVENT_DATA::default()
    };
    e.arguments[..args.len()].copy_from_slice(args);
    MavMessage::EVENT(e)
}

fn autopilot_inputs(v: &mut Px4Vehicle) -> Vec<AutopilotStatus> {
    drain(v)
        .1
        .into_iter()
        .filter_map(|i| match i {
            Input::Autopilot(a) => Some(a),
            _ => None,
        })
        .collect()
}

#[test]
fn px4s_events_name_the_cause_even_after_the_mode_change() {
    let hold = (4 << 16) | (3 << 24);
    let rtl = (4 << 16) | (5 << 24);
    let mut v = flying(cfg(), 20.0, 10.0);
    // A geofence breach: a generic failsafe into Hold, and the health
    // report naming the fence only after the heartbeat shows Hold.
    v.handle_message(
        t(1.0),
        1,
        &event("commander_failsafe_enter_generic", &[0, 0, 4, 3, 5]),
    );
    v.handle_message(t(1.1), 1, &heartbeat_in(hold, MavState::MAV_STATE_CRITICAL));
    let a = autopilot_inputs(&mut v);
    assert!(
        matches!(&a[..], [s] if s.mode == AutopilotMode::Hold && s.cause.is_none()
            && s.detail.contains("Failsafe activated: switching to Hold")),
        "{a:?}"
    );
    v.handle_message(
        t(1.3),
        1,
        &event("check_gf_violation_max_hor_dist", &[1, 0, 0, 0, 7]),
    );
    let a = autopilot_inputs(&mut v);
    assert!(
        matches!(&a[..], [s] if s.mode == AutopilotMode::Hold && s.cause == Some(TakeoverCause::Geofence)),
        "{a:?}"
    );
    // Said once: the same cause again reports nothing new.
    v.handle_message(
        t(1.5),
        1,
        &event("check_gf_violation_max_hor_dist", &[1, 0, 0, 0, 7]),
    );
    v.handle_message(t(1.6), 1, &heartbeat_in(hold, MavState::MAV_STATE_CRITICAL));
    assert!(autopilot_inputs(&mut v).is_empty());
    // A failsafe that names its cause outweighs a check: low battery
    // (reported at once, in Hold), then RTL.
    v.handle_message(
        t(2.0),
        1,
        &event("commander_failsafe_enter", &[0, 0, 4, 3, 6, 3]),
    );
    v.handle_message(t(2.1), 1, &heartbeat_in(rtl, MavState::MAV_STATE_CRITICAL));
    let a = autopilot_inputs(&mut v);
    assert!(
        matches!(&a[..], [h, s] if h.mode == AutopilotMode::Hold
            && h.cause == Some(TakeoverCause::LowBattery)
            && s.mode == AutopilotMode::Return
            && s.cause == Some(TakeoverCause::LowBattery)
            && s.detail.contains("Low battery level: switching to RTL")),
        "{a:?}"
    );
    // Events PX4 sends that name nothing change nothing.
    v.handle_message(t(2.5), 1, &event("commander_arming_check_summary", &[0; 8]));
    assert!(autopilot_inputs(&mut v).is_empty());
}

#[test]
fn long_statustexts_are_put_together_from_their_chunks() {
    let chunk = |id: u16, seq: u8, text: &str| {
        let MavMessage::STATUSTEXT(mut t) = statustext(text) else {
            unreachable!()
        };
        t.id = id;
        t.chunk_seq = seq;
        MavMessage::STATUSTEXT(t)
    };
    let mut v = Px4Vehicle::new(cfg(), t(0.0));
    drain(&mut v);
    let first = "Arming denied: Resolve system health failures firs";
    assert_eq!(first.len(), 50);
    v.handle_message(t(0.1), 1, &chunk(7, 0, first));
    v.handle_message(t(0.2), 1, &chunk(7, 1, "t"));
    let logs: Vec<String> = std::iter::from_fn(|| v.poll_log()).collect();
    assert!(
        logs.iter()
            .any(|l| l.contains("Arming denied: Resolve system health failures first")),
        "{logs:?}"
    );
    assert!(!logs.iter().any(|l| l.ends_with("firs")), "{logs:?}");
}

#[test]
fn after_px4_takes_over_no_command_switches_it_back_until_the_core_engages() {
    let offboard = u32::from(px4_mode::OFFBOARD) << 16;
    let land = (4 << 16) | (6 << 24);
    let hold = (4 << 16) | (3 << 24);
    let mut px4 = FakePx4::flying(cfg(), 20.0, 10.0);
    // PX4 says only what the test scripts, and answers no command.
    px4.talking = false;
    px4.answer = Box::new(|_| None);
    px4.take_inputs();
    // PX4's failsafe: "Failsafe activated", then AUTO.LAND, CRITICAL.
    px4.receive_at(1.0, &statustext("Failsafe activated"));
    px4.receive_at(1.1, &heartbeat_in(land, MavState::MAV_STATE_CRITICAL));
    let i = px4.take_inputs();
    assert!(
        matches!(&i[..], [Input::Autopilot(a)] if a.mode == AutopilotMode::Land && a.failsafe && a.detail.contains("Failsafe activated")),
        "{i:?}"
    );
    assert!(px4.v.failsafe());
    // A late GoTo of the core's (sent before it heard) is refused at
    // once, and nothing asks PX4 for OFFBOARD, however long it runs.
    px4.command_at(
        1.2,
        &Command::GoTo {
            seq: 5,
            target_m: [50.0, 50.0, 15.0],
            speed_mps: 5.0,
        },
    );
    let i = px4.take_inputs();
    assert!(
        matches!(&i[..], [Input::Rejected { seq: 5, reason }] if reason.contains("AUTO.LAND")),
        "{i:?}"
    );
    px4.command_at(1.3, &Command::Release);
    let from = px4.sent.len();
    px4.run_for(5.0);
    let sent = px4.sent_since(from);
    assert_eq!(set_mode_requests(&sent), 0);
    assert!(
        !sent
            .iter()
            .any(|x| matches!(x, MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)))
    );
    // PX4 holds instead (say after a link loss): the core engages once.
    px4.receive_at(7.0, &heartbeat_in(hold, MavState::MAV_STATE_ACTIVE));
    let i = px4.take_inputs();
    // (The link timed out meanwhile, 3 s after PX4's last heartbeat:
    // PX4's mode comes before its return.)
    assert!(
        matches!(&i[..], [Input::LinkLost, Input::Autopilot(a), Input::LinkRestored] if a.mode == AutopilotMode::Hold && !a.failsafe),
        "{i:?}"
    );
    px4.command_at(7.1, &Command::Engage { seq: 6 });
    let from = px4.sent.len();
    px4.run_for(2.0);
    let sent = px4.sent_since(from);
    assert_eq!(
        set_mode_requests(&sent),
        1,
        "one switch, after the setpoints"
    );
    let first_sp = sent
        .iter()
        .position(|x| matches!(x, MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)));
    let switch = sent.iter().position(
        |x| matches!(x, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_DO_SET_MODE),
    );
    assert!(first_sp < switch);
    // The hold point is where PX4 is (NED 20 N, 10 E, 15 up).
    if let Some(MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp)) = sent.get(first_sp.unwrap_or(0)) {
        assert_eq!((sp.x, sp.y, sp.z), (20.0, 10.0, -15.0));
    }
    px4.receive_at(
        9.2,
        &MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command: MavCmd::MAV_CMD_DO_SET_MODE,
            result: MavResult::MAV_RESULT_ACCEPTED,
            progress: 0,
            result_param2: 0,
            target_system: 255,
            target_component: 190,
        }),
    );
    px4.receive_at(9.5, &heartbeat_in(offboard, MavState::MAV_STATE_ACTIVE));
    let i = px4.take_inputs();
    assert!(i.contains(&Input::Reached { seq: 6 }), "{i:?}");
    // PX4 leaves OFFBOARD again: the grant was used up.
    px4.receive_at(10.0, &heartbeat_in(hold, MavState::MAV_STATE_CRITICAL));
    px4.command_at(
        10.1,
        &Command::GoTo {
            seq: 7,
            target_m: [50.0, 50.0, 15.0],
            speed_mps: 5.0,
        },
    );
    let from = px4.sent.len();
    px4.run_for(3.0);
    let sent = px4.sent_since(from);
    assert_eq!(set_mode_requests(&sent), 0);
    // The core asks PX4 to return by itself: NAV_RETURN_TO_LAUNCH.
    let from = px4.sent.len();
    px4.command_at(14.0, &Command::ReturnHome { seq: 8 });
    let m = px4.sent_since(from);
    assert!(m.iter().any(|x| matches!(x, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH)));
    px4.receive_at(
        14.2,
        &MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command: MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
            result: MavResult::MAV_RESULT_ACCEPTED,
            progress: 0,
            result_param2: 0,
            target_system: 255,
            target_component: 190,
        }),
    );
    let i = px4.take_inputs();
    assert!(i.contains(&Input::Reached { seq: 8 }), "{i:?}");
}

#[test]
fn px4_modes_and_texts_map_onto_the_cores_terms() {
    assert_eq!(autopilot_mode(6 << 16), AutopilotMode::Guided);
    assert_eq!(autopilot_mode((4 << 16) | (3 << 24)), AutopilotMode::Hold);
    assert_eq!(autopilot_mode((4 << 16) | (5 << 24)), AutopilotMode::Return);
    assert_eq!(autopilot_mode((4 << 16) | (6 << 24)), AutopilotMode::Land);
    assert_eq!(autopilot_mode(2 << 16), AutopilotMode::Manual);
    assert_eq!(autopilot_mode(3 << 16), AutopilotMode::Manual);
    assert_eq!(autopilot_mode(9 << 16), AutopilotMode::Other);
    assert_eq!(
        cause_in_text("Geofence violated"),
        Some(TakeoverCause::Geofence)
    );
    assert_eq!(
        cause_in_text("Low battery level! Return advised"),
        Some(TakeoverCause::LowBattery)
    );
    assert_eq!(
        cause_in_text("Pilot took over using sticks"),
        Some(TakeoverCause::Pilot)
    );
    assert_eq!(
        cause_in_text("No connection to the offboard"),
        Some(TakeoverCause::LinkLoss)
    );
    assert_eq!(
        cause_in_text("GPS signal lost"),
        Some(TakeoverCause::PositionLoss)
    );
    assert_eq!(cause_in_text("Failsafe activated"), None);
}
