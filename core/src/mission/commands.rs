//! Commands to the vehicle and their results: numbering, sending with an
//! expected duration, resending after a restart of the link, and what a
//! reached, rejected or abandoned command means. It never chooses where
//! to fly: it carries out what the patrol, deterrence and shield decided.

use super::*;

impl<P: Policy> Mission<P> {
    pub(super) fn next_seq(&mut self) -> u32 {
        self.seq = self.seq.wrapping_add(1);
        self.seq
    }

    pub(super) fn send_vehicle(&mut self, now: Timestamp, cmd: Command, expected_s: f64) {
        let deadline = now + Duration::from_secs_f64(expected_s * 1.5 + self.cfg.command_timeout_s);
        let sent = self.link_up;
        if sent {
            self.commands.push_back(cmd.clone());
        }
        self.pending = Some(Pending {
            cmd,
            deadline,
            tries: 0,
            sent,
        });
    }

    pub(super) fn goto(&mut self, now: Timestamp, p: DVec2) {
        let speed = match self.activity {
            Activity::Deter { .. } => self.cfg.deter_speed_mps,
            _ => self.cfg.cruise_speed_mps,
        };
        let seq = self.next_seq();
        self.target = Some(p);
        let dist = self.at.distance(p);
        self.send_vehicle(
            now,
            Command::GoTo {
                seq,
                target_m: [p.x, p.y, self.a.altitude_m],
                speed_mps: speed,
            },
            dist / speed,
        );
    }

    pub(super) fn set_deterrent(&mut self, on: bool) {
        if self.deterrent_on != on {
            self.deterrent_on = on;
            self.commands.push_back(Command::Deterrent { on });
        }
    }

    pub(super) fn resend_pending(&mut self, now: Timestamp) {
        if let Some(p) = &mut self.pending
            && !p.sent
        {
            p.sent = true;
            p.deadline = now + Duration::from_secs_f64(self.cfg.command_timeout_s * 3.0);
            self.commands.push_back(p.cmd.clone());
        }
    }

    pub(super) fn on_reached(&mut self, now: Timestamp, seq: u32) {
        let Some(p) = &self.pending else { return };
        if p.cmd.vehicle_seq() != Some(seq) {
            return;
        }
        let cmd = p.cmd.clone();
        self.pending = None;
        match (self.phase, cmd) {
            (Phase::Yielded, Command::Engage { .. }) => self.reengaged(now),
            (Phase::TakingOff { retry: true }, _) => {
                // Hop done: land again.
                self.phase = Phase::Landing { touched: false };
                let seq = self.next_seq();
                self.send_vehicle(
                    now,
                    Command::Land { seq },
                    self.cfg.retry_altitude_m / self.cfg.descent_mps + self.cfg.landing_settle_s,
                );
            }
            (Phase::TakingOff { retry: false }, _) => {
                self.takeoff_refusals = 0;
                self.takeoff_retry_at = None;
                self.phase = Phase::Airborne;
                self.activity = Activity::Patrol;
                self.at = self.a.station_m;
                self.came_from = None;
                self.target = None;
                self.replan = true;
                self.advance(now);
            }
            (Phase::Landing { .. }, Command::Land { .. }) => {
                self.phase = Phase::Landing { touched: true };
                self.events.push_back(Event::Landed {
                    attempt: self.landing_attempt.max(1),
                });
            }
            (Phase::Airborne, Command::GoTo { .. }) => {
                let Some(t) = self.target.take() else { return };
                self.came_from = Some(self.at);
                self.at = t;
                if self.target_is_goal {
                    self.target_is_goal = false;
                    if self.next_wp >= self.a.tour_m.len() {
                        self.next_wp = 0;
                        self.laps += 1;
                        self.events
                            .push_back(Event::LapComplete { laps: self.laps });
                    } else {
                        self.next_wp += 1;
                    }
                }
                self.advance(now);
            }
            _ => {}
        }
    }

    pub(super) fn on_rejected(&mut self, now: Timestamp, seq: u32, reason: String) {
        let Some(p) = &mut self.pending else { return };
        if p.cmd.vehicle_seq() != Some(seq) {
            return;
        }
        if matches!(p.cmd, Command::Engage { .. }) {
            // Refused: never insist; leave it to the autopilot.
            self.events.push_back(Event::Fault {
                fault: Fault::CommandRejected,
                detail: format!("taking control back refused: {reason}"),
            });
            self.pending = None;
            if let Some(t) = &mut self.takeover {
                t.answer = TakeoverAnswer::AskReturn;
                t.acted = false;
            }
            self.ask_return(now);
            return;
        }
        self.events.push_back(Event::Fault {
            fault: Fault::CommandRejected,
            detail: format!("command {seq} refused: {reason}"),
        });
        if p.tries < self.cfg.command_retries {
            p.tries += 1;
            // Send it again after a short pause (handled by the deadline).
            p.sent = false;
            p.deadline = now + Duration::from_secs(2);
            return;
        }
        if let Phase::TakingOff { retry: true } = self.phase {
            // The hop back onto the pad, refused each time: the vehicle
            // did not arm, so it sits disarmed by the dock. Asking every
            // few seconds all night would not move it (PX4 SITL refused
            // for health failures after a landing beside the dock); give
            // docking up and wait for an operator, as after the last
            // landing on bad contacts.
            self.pending = None;
            self.phase = Phase::Abandoned;
            let attempts = self.landing_attempt.saturating_sub(1).max(1);
            self.events.push_back(Event::DockingAbandoned { attempts });
            return;
        }
        self.give_up_command(now);
    }

    /// The command in flight is past its deadline: sent again (once the
    /// link is up), or given up after `command_retries`.
    pub(super) fn command_overdue(&mut self, now: Timestamp) {
        let Some(p) = &self.pending else { return };
        if !self.link_up {
            return;
        }
        if !p.sent {
            self.resend_pending(now);
        } else if p.tries < self.cfg.command_retries {
            if let Some(p) = &mut self.pending {
                p.tries += 1;
                p.sent = false;
            }
            self.resend_pending(now);
        } else {
            self.give_up_command(now);
        }
    }

    pub(super) fn give_up_command(&mut self, now: Timestamp) {
        let Some(p) = self.pending.take() else { return };
        match (self.phase, &p.cmd) {
            (Phase::TakingOff { retry: false }, _) => {
                // Ask again later, later each time: a vehicle that will not
                // arm is not asked every few seconds all night.
                self.phase = Phase::Docked;
                self.takeoff_refusals += 1;
                let wait_s = self.cfg.takeoff_retry_s * f64::from(self.takeoff_refusals.min(10));
                self.takeoff_retry_at = Some(now + Duration::from_secs_f64(wait_s));
                self.events.push_back(Event::NoGo {
                    reason: format!(
                        "the vehicle refused to take off: trying again in {wait_s:.0} s"
                    ),
                });
            }
            (Phase::Airborne, Command::GoTo { .. })
                if !matches!(self.activity, Activity::Return(_)) =>
            {
                // Keep the target: going home starts from it.
                self.start_return(now, ReturnReason::VehicleRefused);
                if let Some(t) = self.target {
                    self.goto(now, t);
                }
            }
            (Phase::Airborne, Command::GoTo { .. }) if !self.engaged => {
                // It never let GUARD fly it: its own return takes it home.
                let s = AutopilotStatus {
                    mode: AutopilotMode::Hold,
                    failsafe: false,
                    armed: true,
                    cause: Some(TakeoverCause::Refused),
                    detail: "GUARD's control refused".into(),
                };
                self.take_over(now, &s, Some(TakeoverCause::Refused));
            }
            _ => {
                // Nothing better to do than to ask again.
                self.pending = Some(Pending {
                    tries: 0,
                    sent: false,
                    ..p
                });
                self.resend_pending(now);
            }
        }
    }
}
