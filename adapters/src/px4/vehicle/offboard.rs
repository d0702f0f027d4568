//! Offboard setpoints: started before asking for OFFBOARD (as PX4
//! requires) and streamed at 20 Hz, positions or the landing's velocities.
//! It never switches PX4's mode by itself.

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
}
