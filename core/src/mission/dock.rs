//! On the ground: whether and when to take off (the no-go reasons), what
//! docking and the dock's reports mean, and starting a charge. It never
//! takes off on a pack that was not charged safely.

use super::*;

impl<P: Policy> Mission<P> {
    pub(super) fn try_take_off(&mut self, now: Timestamp) {
        if self.phase != Phase::Docked || self.pending.is_some() {
            return;
        }
        if self.takeoff_retry_at.is_some_and(|t| now < t) {
            return;
        }
        let reason = self.no_go(now);
        match reason {
            None => {
                let open = Actions::of(&[Action::Continue, Action::Wait]);
                let margin =
                    self.charge.energy_left_kj() - self.contingency_kj() - self.charge.reserve_kj();
                let choice = self.ask(now, Decision::TakeOff, None, margin, open, Action::Continue);
                if choice == Action::Wait {
                    let wait_s = self.cfg.policy_wait_s;
                    self.takeoff_retry_at = Some(now + Duration::from_secs_f64(wait_s));
                    self.events.push_back(Event::PolicyWaits { wait_s });
                    return;
                }
                self.deer_this_flight = 0;
                if self.charging_requested {
                    self.charging_requested = false;
                    self.commands.push_back(Command::StopCharge);
                }
                self.last_nogo = None;
                self.events.push_back(Event::TookOff {
                    soc: self.charge.soc(),
                });
                self.commands.push_back(Command::Detector { on: true });
                self.detector_seen = now;
                self.detector_fault = false;
                self.tracker = Tracker::new(self.cfg.tracker);
                self.engaged = false;
                self.reengaged = 0;
                self.takeoff_offboard = false;
                self.phase = Phase::TakingOff { retry: false };
                let seq = self.next_seq();
                self.send_vehicle(
                    now,
                    Command::TakeOff {
                        seq,
                        altitude_m: self.a.altitude_m,
                    },
                    self.a.altitude_m / self.cfg.climb_mps,
                );
            }
            Some(r) => {
                let in_window = self
                    .window
                    .is_some_and(|(dusk, dawn)| now >= dusk && now < dawn);
                // Report each kind of reason once, not every percent of charge.
                let kind: String = r
                    .chars()
                    .take_while(|c| !c.is_ascii_digit() && *c != '(')
                    .collect();
                if in_window && self.last_nogo.as_deref() != Some(kind.as_str()) {
                    self.events.push_back(Event::NoGo { reason: r });
                    self.last_nogo = Some(kind);
                }
            }
        }
    }

    pub(super) fn no_go(&self, now: Timestamp) -> Option<String> {
        let Some((dusk, dawn)) = self.window else {
            return Some("no patrol window yet".into());
        };
        if now < dusk
            || now + Duration::from_secs_f64(self.cfg.min_sortie_s + self.cfg.dawn_margin_s) >= dawn
        {
            return Some("outside the patrol window".into());
        }
        if self.operator_stop {
            return Some("stopped by the operator".into());
        }
        if self.paused {
            return Some("patrol paused by the operator".into());
        }
        if !self.weather_ok() {
            return Some(format!(
                "weather: wind {:.1} m/s (limit {:.1}), rain {:.1} mm/h (limit {:.1})",
                self.weather.wind_mps,
                self.cfg.max_wind_mps,
                self.weather.rain_mm_h,
                self.cfg.max_rain_mm_h
            ));
        }
        if !self.link_up {
            return Some("no link to the flight controller".into());
        }
        if self.gps_bad_since.is_some() {
            return Some("GPS degraded".into());
        }
        if let Err(e) = self.charge.go_no_go() {
            return Some(e);
        }
        let climb = self.climb_kj(self.a.altitude_m);
        let first = self.goal(self.next_wp);
        let leg = self
            .safe_path(self.a.station_m, first)
            .map_or(f64::INFINITY, |p| {
                let mut full = vec![self.a.station_m];
                full.extend(p);
                path_cost(&self.a.energy, &full).energy_kj
            });
        if !self.charge.can_afford(
            climb + leg + self.contingency_kj(),
            self.home_kj_of_goal(self.next_wp),
        ) {
            return Some("not enough energy for the first leg and the way home".into());
        }
        None
    }

    pub(super) fn on_docked(&mut self, now: Timestamp) {
        self.phase = Phase::Docked;
        self.activity = Activity::Patrol;
        self.target = None;
        self.came_from = None;
        self.route.clear();
        self.replan = false;
        self.at = self.a.station_m;
        self.holding = false;
        self.events.push_back(Event::Docked);
        self.charge.on_landed();
        self.commands.push_back(Command::Detector { on: false });
        self.start_charge(now);
    }

    pub(super) fn start_charge(&mut self, now: Timestamp) {
        if self.charge.fuse_open() {
            return;
        }
        self.charging_requested = true;
        self.charge_asked_at = Some(now);
        self.charge_retry_at = None;
        self.events.push_back(Event::ChargeStarted {
            soc: self.charge.soc(),
        });
        self.commands.push_back(Command::StartCharge);
    }

    /// A charge asked for that the dock has not started (it reports idle on
    /// good contacts `charger_start_s` later) is asked for again: a lost or
    /// refused command would otherwise keep the drone down all night.
    fn charge_started_check(&mut self, now: Timestamp, d: &DockStatus) {
        if d.charger != ChargerState::Idle {
            self.charge_asked_at = None;
            return;
        }
        let Some(asked) = self.charge_asked_at else {
            return;
        };
        let waited_s = now.since(asked).as_secs_f64();
        if self.phase == Phase::Docked
            && self.charging_requested
            && self.charge.contacts_good(d)
            && waited_s >= self.charge.config().charger_start_s
        {
            self.events.push_back(Event::ChargeNotStarted { waited_s });
            self.start_charge(now);
        }
    }

    pub(super) fn on_dock(&mut self, now: Timestamp, d: &DockStatus) {
        self.start_on_dock(now, d);
        self.charge_started_check(now, d);
        for note in self.charge.on_dock(d) {
            match note {
                ChargeNote::Complete { ah } => {
                    self.charging_requested = false;
                    self.events.push_back(Event::ChargeComplete {
                        ah,
                        cycles: self.charge.cycles(),
                    });
                }
                ChargeNote::Fault(fault) => {
                    self.events.push_back(Event::Fault {
                        fault,
                        detail: format!(
                            "charger {:?}, pack {:.1} C",
                            d.charger, d.pack_temperature_c
                        ),
                    });
                    if fault == Fault::Charger && self.charging_requested {
                        self.charging_requested = false;
                        self.commands.push_back(Command::StopCharge);
                        self.charge_retry_at = Some(
                            now + Duration::from_secs_f64(self.charge.config().charger_retry_s),
                        );
                    }
                }
                ChargeNote::Cleared(fault) => self.events.push_back(Event::Cleared { fault }),
            }
        }
        if let Phase::Landing { touched: true } = self.phase {
            let why = match d.contact_resistance_mohm {
                Some(r) if d.contacts_ok => format!("contacts at {r:.0} mOhm"),
                _ => "contacts open".to_string(),
            };
            // A hop back onto the pad costs its climb and its descent; a
            // pack that cannot pay them above the reserve stays down
            // (against PX4 SITL a hop on PX4's low-battery level flew
            // into its critical-battery failsafe, which landed it 2.5 m
            // off the pad).
            let r = self.cfg.retry_altitude_m;
            let can_hop = self
                .charge
                .can_afford(self.climb_kj(r) + self.descent_kj(r), 0.0);
            if self.charge.contacts_good(d) {
                self.on_docked(now);
            } else if self.landing_attempt < self.cfg.landing_attempts && can_hop {
                self.landing_attempt += 1;
                self.events.push_back(Event::Fault {
                    fault: Fault::DockContact,
                    detail: format!("{why} after landing {}", self.landing_attempt - 1),
                });
                self.events.push_back(Event::LandingRetry {
                    attempt: self.landing_attempt,
                });
                self.takeoff_offboard = false;
                self.phase = Phase::TakingOff { retry: true };
                let seq = self.next_seq();
                self.send_vehicle(
                    now,
                    Command::TakeOff {
                        seq,
                        altitude_m: self.cfg.retry_altitude_m,
                    },
                    self.cfg.retry_altitude_m / self.cfg.climb_mps,
                );
            } else {
                self.phase = Phase::Abandoned;
                let short = if can_hop {
                    String::new()
                } else {
                    format!(
                        "; the pack ({:.0} %) cannot pay another hop above its reserve",
                        100.0 * self.charge.soc()
                    )
                };
                self.events.push_back(Event::Fault {
                    fault: Fault::DockContact,
                    detail: format!("{why} after {} landings{short}", self.landing_attempt),
                });
                self.events.push_back(Event::DockingAbandoned {
                    attempts: self.landing_attempt,
                });
            }
        }
    }
}
