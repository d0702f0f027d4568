//! COMMAND_LONG and its COMMAND_ACK: sending with retries and a timeout,
//! the message intervals asked of PX4, what an ack or a refusal means for
//! the core's command, and whether a command under way is done by PX4's
//! telemetry. It never decides what to command.

use super::*;

impl Px4Vehicle {
    pub(super) fn command(
        &mut self,
        now: Timestamp,
        command: MavCmd,
        params: [f32; 7],
        for_seq: Option<u32>,
    ) {
        let cmd = COMMAND_LONG_DATA {
            param1: params[0],
            param2: params[1],
            param3: params[2],
            param4: params[3],
            param5: params[4],
            param6: params[5],
            param7: params[6],
            command,
            target_system: self.cfg.target_system,
            target_component: self.cfg.target_component,
            confirmation: 0,
        };
        self.out.push_back(MavMessage::COMMAND_LONG(cmd.clone()));
        self.pending = Some(PendingCommand {
            cmd,
            sent_at: now,
            tries: 0,
            for_seq,
        });
    }

    pub(super) fn reject(&mut self, seq: Option<u32>, reason: String) {
        self.say(format!("rejected: {reason}"));
        if let Some(seq) = seq {
            self.inputs.push_back(Input::Rejected { seq, reason });
        }
        self.task = Task::Idle;
    }

    /// PX4 refused a command (or never answered it). A take-off armed on
    /// the ground that PX4 would not let climb is disarmed: never left
    /// with its motors spinning until PX4's own pre-flight timeout.
    pub(super) fn refused(&mut self, now: Timestamp, seq: Option<u32>, reason: String) {
        let armed_on_ground = matches!(self.task, Task::TakeOff { armed: true, .. })
            && self.landed == LandedState::OnGround;
        self.reject(seq, reason);
        if armed_on_ground {
            self.setpoint = None;
            self.say("take-off refused on the ground: disarming".into());
            self.command(
                now,
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                None,
            );
        }
    }

    pub(super) fn request_intervals(&mut self, now: Timestamp) {
        // (message id, interval in microseconds): what the core needs.
        // LOCAL_POSITION_NED at 50 Hz where GUARD lands on the tag: the
        // servo fits PX4's velocity estimate against the rate of its
        // position over 0.3 s, and at 10 Hz that was three estimates, its
        // correction jumping by up to 2 m/s from one command to the next.
        let local_us = if self.cfg.precision.is_some() {
            20_000.0
        } else {
            100_000.0
        };
        for (id, us) in [
            (33u32, 100_000.0f32),
            (32, local_us),
            (30, 100_000.0),
            (245, 500_000.0),
            (147, 1_000_000.0),
            (24, 1_000_000.0),
            (1, 1_000_000.0),
            // HIL_STATE_QUATERNION, SITL's truth, only when asked for.
            (115, if self.cfg.ask_truth { 50_000.0 } else { -1.0 }),
        ] {
            if us < 0.0 {
                continue;
            }
            let cmd = COMMAND_LONG_DATA {
                param1: id as f32,
                param2: us,
                param3: 0.0,
                param4: 0.0,
                param5: 0.0,
                param6: 0.0,
                param7: 0.0,
                command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                target_system: self.cfg.target_system,
                target_component: self.cfg.target_component,
                confirmation: 0,
            };
            self.out.push_back(MavMessage::COMMAND_LONG(cmd));
        }
        let _ = now;
        self.intervals_requested = true;
    }

    pub(super) fn on_ack(&mut self, now: Timestamp, a: &COMMAND_ACK_DATA) {
        let Some(p) = &self.pending else { return };
        if a.command != p.cmd.command {
            return;
        }
        let for_seq = p.for_seq;
        if a.result == MavResult::MAV_RESULT_IN_PROGRESS {
            if let Some(p) = &mut self.pending {
                p.sent_at = now;
            }
            return;
        }
        let cmd = a.command;
        self.pending = None;
        if a.result != MavResult::MAV_RESULT_ACCEPTED {
            return self.refused(now, for_seq, format!("{cmd:?}: {:?}", a.result));
        }
        match (cmd, self.task) {
            (
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                Task::TakeOff {
                    seq, altitude_m, ..
                },
            ) => {
                self.task = Task::TakeOff {
                    seq,
                    altitude_m,
                    armed: true,
                };
                self.say("arming accepted".into());
            }
            (MavCmd::MAV_CMD_DO_SET_MODE, _) => {
                // Taken as done until the next heartbeat says otherwise; the
                // grant is used up once a heartbeat shows OFFBOARD.
                self.custom_mode = u32::from(px4_mode::OFFBOARD) << 16;
                self.say("OFFBOARD accepted".into());
            }
            (MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, Task::ReturnHome { seq }) => {
                self.task = Task::Idle;
                self.say("PX4 returns home by itself".into());
                self.inputs.push_back(Input::Reached { seq });
            }
            _ => {}
        }
    }

    pub(super) fn check_progress(&mut self, now: Timestamp) {
        let Some(p) = self.position else { return };
        match self.task {
            Task::LandApproach { seq }
                if p.truncate().distance(self.cfg.station_m) <= self.cfg.pad_tolerance_m =>
            {
                self.land_here(now, seq);
            }
            Task::LandBeside { seq, spot }
                if p.truncate().distance(spot.truncate()) <= self.cfg.pad_tolerance_m.max(0.3) =>
            {
                self.beside_dock = true;
                self.land_here(now, seq);
            }
            // Done once up, under GUARD's control (OFFBOARD).
            Task::TakeOff {
                seq, altitude_m, ..
            } if self.pending.is_none()
                && p.z >= altitude_m - self.cfg.altitude_tolerance_m
                && self.in_offboard() =>
            {
                self.task = Task::Idle;
                // Hold here under offboard control from now on.
                self.start_setpoints(p);
                self.inputs.push_back(Input::Reached { seq });
            }
            Task::GoTo { seq, target } => {
                let horiz = p.truncate().distance(target.truncate());
                if horiz <= self.cfg.acceptance_m
                    && (p.z - target.z).abs() <= self.cfg.altitude_tolerance_m
                {
                    self.task = Task::Idle;
                    self.inputs.push_back(Input::Reached { seq });
                }
            }
            _ => {}
        }
    }

    /// The command in flight has had no COMMAND_ACK in `ack_timeout_s`:
    /// sent again (its confirmation counting the tries), or refused after
    /// `retries`.
    pub(super) fn ack_overdue(&mut self, now: Timestamp) {
        let Some(p) = &self.pending else { return };
        if p.tries < self.cfg.retries {
            let mut p = p.clone();
            p.tries += 1;
            p.sent_at = now;
            p.cmd.confirmation = p.tries.min(255) as u8;
            self.out.push_back(MavMessage::COMMAND_LONG(p.cmd.clone()));
            self.pending = Some(p);
        } else {
            let (cmd, seq) = (p.cmd.command, p.for_seq);
            self.pending = None;
            self.refused(
                now,
                seq,
                format!("{cmd:?}: no answer after {} tries", self.cfg.retries + 1),
            );
        }
    }
}
