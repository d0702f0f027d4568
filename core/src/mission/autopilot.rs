//! When the flight controller acts on its own: its reports, a landing the
//! mission did not command, a takeover (carrying out `takeover.rs`'s pure
//! rules), asking PX4 to return, and taking the vehicle back when the rules
//! allow. It never fights the flight controller.

use super::*;

impl<P: Policy> Mission<P> {
    pub(super) fn on_telemetry(&mut self, now: Timestamp, t: &Telemetry) {
        let p = DVec2::new(t.position_m[0], t.position_m[1]);
        if p.is_finite() {
            self.last_position = Some(p);
        }
        let own = match self.phase {
            Phase::Airborne | Phase::Yielded => true,
            Phase::TakingOff { .. } => self.takeoff_offboard,
            _ => false,
        };
        if own && t.landed == LandedState::OnGround && !t.armed && p.is_finite() {
            self.came_down_on_its_own(now, p);
        }
    }

    /// The vehicle landed on its own (the flight controller's failsafe, a
    /// pilot) and is disarmed at `p`: on the pad it docks as usual;
    /// elsewhere it stays.
    pub(super) fn came_down_on_its_own(&mut self, now: Timestamp, p: DVec2) {
        if self.phase != Phase::Yielded {
            // It came down while GUARD could not hear it (a lost link):
            // record the takeover it did not see happen.
            let s = AutopilotStatus {
                mode: self
                    .autopilot_mode
                    .filter(|m| *m != AutopilotMode::Guided)
                    .unwrap_or(AutopilotMode::Land),
                failsafe: true,
                armed: false,
                cause: None,
                detail: "found on the ground".into(),
            };
            let rules = self.cfg.takeover;
            let mut ctx = self.takeover_context(now);
            // Found as the link came back: the loss hid the landing, however
            // long it lasted.
            ctx.link_recent |= self.last_link_loss.is_some()
                && now.since(self.link_since) <= Duration::from_secs_f64(rules.link_recent_s);
            let cause = takeover::cause(&s, &ctx, &rules);
            self.events.push_back(Event::Takeover {
                cause,
                mode: s.mode,
                answer: TakeoverAnswer::Yield,
                detail: s.detail,
            });
        }
        self.pending = None;
        self.takeover = None;
        self.holding = false;
        self.target = None;
        self.route.clear();
        self.end_deterrence(now, DeterOutcome::Aborted);
        self.set_deterrent(false);
        self.commands.push_back(Command::Release);
        let distance_m = p.distance(self.a.station_m);
        if distance_m < self.cfg.takeover.pad_radius_m {
            self.phase = Phase::Landing { touched: true };
            self.landing_attempt = 1;
            self.events.push_back(Event::Landed { attempt: 1 });
        } else {
            self.phase = Phase::Away;
            self.commands.push_back(Command::Detector { on: false });
            self.events.push_back(Event::Fault {
                fault: Fault::Takeover,
                detail: format!(
                    "the flight controller put the drone down {distance_m:.1} m from its pad"
                ),
            });
            self.events.push_back(Event::LandedAway {
                position_m: [p.x, p.y],
                distance_m,
            });
        }
    }

    /// An operator says the drone that was put down away is back: docked
    /// when telemetry puts it on its pad.
    pub(super) fn back_from_away(&mut self, now: Timestamp) {
        let d = self
            .last_position
            .map_or(f64::INFINITY, |p| p.distance(self.a.station_m));
        if d < self.cfg.takeover.pad_radius_m {
            self.on_docked(now);
        } else {
            self.events.push_back(Event::NoGo {
                reason: format!("the drone is {d:.1} m from its pad: bring it back first"),
            });
        }
    }

    pub(super) fn on_autopilot(&mut self, now: Timestamp, s: AutopilotStatus) {
        use AutopilotMode as M;
        self.autopilot_mode = Some(s.mode);
        if let Some(t) = &mut self.takeover {
            t.failsafe = s.failsafe;
            if let Some(c) = s.cause.filter(|c| !t.named && *c != t.cause) {
                // It named the cause after it took the vehicle.
                t.named = true;
                t.cause = c;
                if !t.acted {
                    let may = self.reengaged < self.cfg.takeover.max_reengagements;
                    t.answer = takeover::answer(c, t.mode, may);
                }
                let answer = t.answer;
                if takeover::stops_flying(c) {
                    self.operator_stop = true;
                }
                self.events.push_back(Event::TakeoverNamed {
                    cause: c,
                    answer,
                    detail: s.detail.clone(),
                });
            }
            if t.mode != s.mode {
                t.mode = s.mode;
                t.mode_since = now;
                self.events.push_back(Event::AutopilotMode {
                    mode: s.mode,
                    detail: s.detail,
                });
            }
            return;
        }
        if !s.armed {
            // On the ground after a landing: whatever mode it shows now is
            // not flying anyone's way (PX4 shows the mode it would go back
            // to, OFFBOARD too). A take-off GUARD was flying that PX4
            // disarmed came down under PX4's failsafe (the climb is
            // straight up: where it was is where it is); said now, before
            // a restored link resends the take-off.
            if matches!(self.phase, Phase::TakingOff { .. })
                && self.takeoff_offboard
                && let Some(p) = self.last_position
            {
                self.came_down_on_its_own(now, p);
            }
            return;
        }
        if s.mode == M::Guided {
            // GUARD's own control: nothing was taken.
            self.engaged = true;
            if matches!(self.phase, Phase::TakingOff { .. }) {
                self.takeoff_offboard = true;
            }
            return;
        }
        let taken = match self.phase {
            // Armed in whatever mode it was in, before PX4 takes OFFBOARD
            // for the take-off: only a failsafe counts; after, any mode.
            Phase::TakingOff { .. } => s.failsafe || self.takeoff_offboard,
            Phase::Airborne => {
                s.failsafe
                    || !matches!(s.mode, M::TakeOff | M::Hold)
                    || (self.engaged && s.mode != M::Guided)
            }
            // Its own landing is what GUARD asked for; a take-off mode is
            // the hop's own take-off (a retried landing), its heartbeat
            // late.
            Phase::Landing { touched: false } => {
                s.failsafe || !matches!(s.mode, M::Land | M::TakeOff)
            }
            _ => false,
        };
        if taken {
            self.take_over(now, &s, None);
        }
    }

    pub(super) fn takeover_context(&self, now: Timestamp) -> takeover::Context {
        let r = &self.cfg.takeover;
        let recent = |t: Option<Timestamp>, s: f64| {
            t.is_some_and(|t| now.since(t) <= Duration::from_secs_f64(s))
        };
        takeover::Context {
            link_recent: !self.link_up || recent(self.last_link_loss, r.link_recent_s),
            gps_recent: self.gps_bad_since.is_some() || recent(self.last_gps_bad, r.gps_recent_s),
            soc: self.charge.soc(),
        }
    }

    /// The flight controller has the vehicle: hands off, alert, record.
    pub(super) fn take_over(
        &mut self,
        now: Timestamp,
        s: &AutopilotStatus,
        cause: Option<TakeoverCause>,
    ) {
        let rules = self.cfg.takeover;
        let named = cause.is_some() || s.cause.is_some();
        let cause =
            cause.unwrap_or_else(|| takeover::cause(s, &self.takeover_context(now), &rules));
        let may = self.reengaged < rules.max_reengagements;
        let answer = takeover::answer(cause, s.mode, may);
        self.pending = None;
        self.holding = false;
        self.route.clear();
        // Vehicle commands not yet carried out are void.
        self.commands.retain(|c| c.vehicle_seq().is_none());
        self.end_deterrence(now, DeterOutcome::Aborted);
        self.set_deterrent(false);
        self.commands.push_back(Command::Release);
        self.events.push_back(Event::Fault {
            fault: Fault::Takeover,
            detail: format!("{cause:?} ({})", s.detail),
        });
        self.events.push_back(Event::Takeover {
            cause,
            mode: s.mode,
            answer,
            detail: s.detail.clone(),
        });
        if takeover::stops_flying(cause) {
            self.operator_stop = true;
        }
        self.phase = Phase::Yielded;
        self.takeover = Some(Takeover {
            cause,
            answer,
            mode: s.mode,
            mode_since: now,
            failsafe: s.failsafe,
            acted: false,
            named,
        });
        if cause == TakeoverCause::Refused {
            // GUARD already waited out its retries.
            self.ask_return(now);
        }
    }

    pub(super) fn ask_return(&mut self, now: Timestamp) {
        let Some(t) = &mut self.takeover else { return };
        if t.acted {
            return;
        }
        t.acted = true;
        let cause = t.cause;
        self.events.push_back(Event::AskedReturn { cause });
        let seq = self.next_seq();
        self.send_vehicle(now, Command::ReturnHome { seq }, 0.0);
    }

    /// When the takeover's answer is next due.
    pub(super) fn takeover_due(&self) -> Option<Timestamp> {
        let t = self.takeover?;
        if t.acted || t.mode != AutopilotMode::Hold {
            return None;
        }
        let r = &self.cfg.takeover;
        let ask = t.mode_since + Duration::from_secs_f64(r.ask_return_after_s);
        match t.answer {
            TakeoverAnswer::ReengageOnce => {
                let back =
                    self.link_since.max(t.mode_since) + Duration::from_secs_f64(r.reengage_after_s);
                Some(back.min(ask))
            }
            TakeoverAnswer::AskReturn => Some(ask),
            TakeoverAnswer::Yield => None,
        }
    }

    pub(super) fn takeover_timeout(&mut self, now: Timestamp) {
        let Some(t) = self.takeover else { return };
        if t.acted || t.mode != AutopilotMode::Hold || !self.link_up {
            return;
        }
        let r = self.cfg.takeover;
        let held = now.since(t.mode_since).as_secs_f64();
        match t.answer {
            TakeoverAnswer::ReengageOnce => {
                let steady = now.since(self.link_since.max(t.mode_since)).as_secs_f64()
                    >= r.reengage_after_s;
                // PX4 keeps its offboard-loss failsafe flag up until
                // setpoints flow again: for that cause alone, with a good
                // fix and charge, the flag is what engaging clears.
                let clear = !t.failsafe
                    || (t.cause == TakeoverCause::LinkLoss
                        && self.charge.soc() > r.low_battery_soc);
                if steady && clear && self.gps_bad_since.is_none() {
                    if let Some(t) = &mut self.takeover {
                        t.acted = true;
                    }
                    let seq = self.next_seq();
                    self.send_vehicle(now, Command::Engage { seq }, 0.0);
                } else if held >= r.ask_return_after_s {
                    self.ask_return(now);
                }
            }
            TakeoverAnswer::AskReturn if held >= r.ask_return_after_s => self.ask_return(now),
            _ => {}
        }
    }

    /// Control is back after a takeover: finish the segment, go home.
    pub(super) fn reengaged(&mut self, now: Timestamp) {
        let Some(t) = self.takeover.take() else {
            return;
        };
        self.reengaged += 1;
        self.phase = Phase::Airborne;
        self.engaged = true;
        self.events.push_back(Event::Reengaged { cause: t.cause });
        self.activity = Activity::Patrol;
        self.start_return(now, ReturnReason::Takeover);
        if let Some(p) = self.target {
            self.goto(now, p);
        }
    }
}
