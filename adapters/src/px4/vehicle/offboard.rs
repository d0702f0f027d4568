//! Offboard setpoints: started before asking for OFFBOARD (as PX4
//! requires) and streamed at 20 Hz, positions or the landing's velocities;
//! once ten went out, a take-off's arming and the switch to OFFBOARD. It
//! asks for OFFBOARD only with a grant (one per take-off or `Engage`),
//! never on its own.

use super::*;

impl Px4Vehicle {
    pub(super) fn start_setpoints(&mut self, target: DVec3) {
        self.setpoint = Some(target);
        self.velocity = None;
    }

    /// The setpoint under way: a velocity where one replaces the position,
    /// else the position.
    pub(super) fn send_setpoint(&mut self) {
        use PositionTargetTypemask as M;
        let Some(sp) = self.setpoint else { return };
        let (pos, vel, free) = match self.velocity {
            Some(v) => (
                [0.0; 3],
                farm_velocity_to_ned(v),
                M::POSITION_TARGET_TYPEMASK_X_IGNORE
                    | M::POSITION_TARGET_TYPEMASK_Y_IGNORE
                    | M::POSITION_TARGET_TYPEMASK_Z_IGNORE,
            ),
            None => (
                farm_to_ned(self.cfg.station_m, sp),
                [0.0; 3],
                M::POSITION_TARGET_TYPEMASK_VX_IGNORE
                    | M::POSITION_TARGET_TYPEMASK_VY_IGNORE
                    | M::POSITION_TARGET_TYPEMASK_VZ_IGNORE,
            ),
        };
        let ignore = free
            | M::POSITION_TARGET_TYPEMASK_AX_IGNORE
            | M::POSITION_TARGET_TYPEMASK_AY_IGNORE
            | M::POSITION_TARGET_TYPEMASK_AZ_IGNORE
            | M::POSITION_TARGET_TYPEMASK_YAW_IGNORE
            | M::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE;
        self.out
            .push_back(MavMessage::SET_POSITION_TARGET_LOCAL_NED(
                SET_POSITION_TARGET_LOCAL_NED_DATA {
                    time_boot_ms: 0,
                    x: pos[0],
                    y: pos[1],
                    z: pos[2],
                    vx: vel[0],
                    vy: vel[1],
                    vz: vel[2],
                    afx: 0.0,
                    afy: 0.0,
                    afz: 0.0,
                    yaw: 0.0,
                    yaw_rate: 0.0,
                    type_mask: ignore,
                    target_system: self.cfg.target_system,
                    target_component: self.cfg.target_component,
                    coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
                },
            ));
        self.setpoints_sent += 1;
    }

    pub(super) fn in_offboard(&self) -> bool {
        ((self.custom_mode >> 16) & 0xFF) as u8 == px4_mode::OFFBOARD
    }

    /// The next setpoint is due; once ten went out, a take-off's arming
    /// and then the switch to OFFBOARD (with a grant) follow.
    pub(super) fn setpoint_due(&mut self, now: Timestamp) {
        self.send_setpoint();
        self.next_setpoint = now + Duration::from_secs_f64(1.0 / self.cfg.setpoint_hz);
        if let Task::TakeOff {
            seq, armed: false, ..
        } = self.task
            && self.pending.is_none()
            && self.setpoints_sent >= 10
            && self.link_up
        {
            self.say("arming".into());
            self.command(
                now,
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                Some(seq),
            );
        }
        let want_offboard = matches!(
            self.task,
            Task::TakeOff { armed: true, .. } | Task::GoTo { .. } | Task::Engage { .. }
        );
        if want_offboard
            && self.offboard_grant
            && !self.in_offboard()
            && self.pending.is_none()
            && self.setpoints_sent >= 10
            && self.link_up
        {
            self.say("switching to OFFBOARD".into());
            let seq = match self.task {
                Task::TakeOff { seq, .. } | Task::GoTo { seq, .. } | Task::Engage { seq } => {
                    Some(seq)
                }
                _ => None,
            };
            self.command(
                now,
                MavCmd::MAV_CMD_DO_SET_MODE,
                [1.0, f32::from(px4_mode::OFFBOARD), 0.0, 0.0, 0.0, 0.0, 0.0],
                seq,
            );
        }
    }
}
