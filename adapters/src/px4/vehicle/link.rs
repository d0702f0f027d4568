//! The link's health: our heartbeat to PX4 once a second, and what a
//! silent PX4 means (setpoints stop, so that PX4's own offboard-loss
//! failsafe acts, and the core hears `LinkLost`). It never takes control
//! back: only the core's `Engage` does.

use super::*;

/// A companion computer's heartbeat, as GUARD sends it to PX4.
pub fn companion_heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

impl Px4Vehicle {
    /// Our heartbeat, due once a second.
    pub(super) fn send_heartbeat(&mut self, now: Timestamp) {
        self.out.push_back(companion_heartbeat());
        self.next_heartbeat = now + Duration::from_secs(1);
    }

    /// PX4's heartbeat has been silent too long.
    pub(super) fn heartbeat_lost(&mut self) {
        self.link_up = false;
        // GUARD cannot see: its setpoints stop, so that PX4's own
        // offboard-loss failsafe takes the vehicle (even when only PX4's
        // side of the link failed), and only the core's decision takes
        // it back.
        self.setpoint = None;
        self.offboard_grant = false;
        self.say(format!(
            "no heartbeat from PX4 for {:.1} s: setpoints stopped",
            self.cfg.heartbeat_timeout_s
        ));
        self.inputs.push_back(Input::LinkLost);
    }
}
