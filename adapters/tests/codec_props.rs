//! Property tests of the MAVLink 2 codec: random bytes never panic it, and
//! real frames mixed with noise come out whole at any chunking.

use guard_adapters::px4::codec::Codec;
use mavlink::dialects::common::*;
use proptest::prelude::*;

fn msg(k: u32, x: f32) -> MavMessage {
    match k % 3 {
        0 => MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: k,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        }),
        1 => MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
            time_boot_ms: k,
            x,
            y: -x,
            z: 1.5,
            vx: 0.0,
            vy: 0.0,
            vz: 0.0,
        }),
        _ => MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command: MavCmd::MAV_CMD_NAV_TAKEOFF,
            result: MavResult::MAV_RESULT_ACCEPTED,
            progress: 0,
            result_param2: 0,
            target_system: 1,
            target_component: 1,
        }),
    }
}

proptest! {
    #[test]
    fn garbage_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..4000), chunk in 1usize..300) {
        let mut c = Codec::new(255, 190, None);
        for part in bytes.chunks(chunk) {
            c.push(part);
            while c.next_frame().is_some() {}
        }
    }

    #[test]
    fn frames_survive_noise_and_any_chunking(
        items in prop::collection::vec((any::<u32>(), -1e4f32..1e4, prop::collection::vec(any::<u8>(), 0..40)), 1..20),
        chunk in 1usize..200,
    ) {
        let mut tx = Codec::new(1, 1, None);
        let mut bytes = Vec::new();
        let mut sent = Vec::new();
        for (k, x, noise) in &items {
            // Noise without a start byte cannot fake a frame.
            bytes.extend(noise.iter().map(|b| if *b == 0xFD { 0 } else { *b }));
            let m = msg(*k, *x);
            bytes.extend(tx.encode(&m));
            sent.push(m);
        }
        let mut rx = Codec::new(255, 190, None);
        let mut got = Vec::new();
        for part in bytes.chunks(chunk) {
            rx.push(part);
            while let Some(r) = rx.next_frame() {
                if let Ok((_, m)) = r {
                    got.push(m);
                }
            }
        }
        prop_assert_eq!(got, sent);
    }
}
