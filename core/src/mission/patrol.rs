//! The patrol: asking the policy what to do next, moving along the tour,
//! landing, and the decision at each waypoint. The shield has the last
//! word; this never overrides it.

use super::*;

impl<P: Policy> Mission<P> {
    /// Asks the policy for `decision`, with `allowed` the actions the
    /// safety rules leave open, and answers with its choice when allowed,
    /// else with `rules` (the shield's), counting the override.
    pub(super) fn ask(
        &mut self,
        now: Timestamp,
        decision: Decision,
        track: Option<(TrackId, f64, DVec2)>,
        margin_kj: f64,
        allowed: Actions,
        rules: Action,
    ) -> Action {
        let night_fraction = match self.window {
            Some((dusk, dawn)) if dawn > dusk => {
                (now.since(dusk).as_secs_f64() / dawn.since(dusk).as_secs_f64()).clamp(0.0, 1.0)
            }
            _ => 0.0,
        };
        let obs = Observation {
            decision,
            detection_confidence: track.map_or(0.0, |t| t.1),
            track: track.map(|t| t.0),
            track_distance_m: track.map_or(0.0, |t| t.2.distance(self.at)),
            flight: self.flight_status(),
            battery_soc: self.charge.soc(),
            energy_margin_kj: margin_kj,
            waypoint_index: self.next_wp,
            waypoints_total: self.a.tour_m.len(),
            night_fraction,
            deer_this_flight: self.deer_this_flight,
            allowed,
        };
        self.policy_asked += 1;
        let wanted = self.policy.decide(&obs);
        if allowed.contains(wanted) {
            wanted
        } else {
            self.shield_overrides += 1;
            rules
        }
    }

    /// The drone is at `self.at` with nothing to fly: choose what next.
    pub(super) fn advance(&mut self, now: Timestamp) {
        if self.phase != Phase::Airborne || self.holding {
            return;
        }
        if self.replan {
            self.replan = false;
            self.plan_activity(now);
            return;
        }
        if let Some(p) = self.route.pop_front() {
            self.target_is_goal = self.route.is_empty() && self.activity == Activity::Patrol;
            self.goto(now, p);
            return;
        }
        match self.activity {
            Activity::Patrol => self.patrol_decision(now),
            Activity::Deter { track, .. } => {
                if let Some(t) = self.tracker.get(track).copied()
                    && self.should_retarget(t.position_m)
                {
                    self.replan = true;
                    self.advance(now);
                } else {
                    self.check_deterrence(now);
                }
            }
            Activity::Return(_) => {
                // Over the pad: land.
                self.landing_attempt = 1;
                self.land(now);
            }
        }
    }

    pub(super) fn land(&mut self, now: Timestamp) {
        self.set_deterrent(false);
        self.phase = Phase::Landing { touched: false };
        let seq = self.next_seq();
        self.send_vehicle(
            now,
            Command::Land { seq },
            self.a.altitude_m / self.cfg.descent_mps + self.cfg.landing_settle_s,
        );
    }

    /// Plan the route of the current activity from `self.at`.
    pub(super) fn plan_activity(&mut self, now: Timestamp) {
        match self.activity {
            Activity::Patrol => {
                let goal = self.goal(self.next_wp);
                let path = self.safe_path(self.at, goal).unwrap_or_else(|| vec![goal]);
                self.route = path.into();
                self.advance(now);
            }
            Activity::Return(_) => {
                let station = self.a.station_m;
                let path = self
                    .safe_path(self.at, station)
                    .unwrap_or_else(|| vec![station]);
                self.route = path.into();
                self.advance(now);
            }
            Activity::Deter {
                track,
                since,
                from_m,
                ..
            } => {
                let last = self.tracker.get(track).map(|t| t.position_m);
                let Some(herd) = last else {
                    self.check_deterrence(now);
                    return;
                };
                let target = self.safe_target(herd);
                match self.safe_path(self.at, target) {
                    Some(path) => {
                        let leg = self.route_kj(&path);
                        let home = self.home_from(target).unwrap_or(f64::INFINITY);
                        if !self.charge.can_afford(leg + self.contingency_kj(), home) {
                            self.start_return(now, ReturnReason::Battery);
                            return;
                        }
                        self.activity = Activity::Deter {
                            track,
                            since,
                            from_m,
                            last_m: herd,
                        };
                        self.route = path.into();
                        self.advance(now);
                    }
                    None => self.end_deterrence(now, DeterOutcome::Lost),
                }
            }
        }
    }

    /// At a tour point: go on, deter, or go home.
    pub(super) fn patrol_decision(&mut self, now: Timestamp) {
        if let Some(r) = self.shield(now) {
            self.start_return(now, r);
            return;
        }
        let goal = self.goal(self.next_wp);
        let on_tour = self.came_from.is_some() && self.at == self.prev_goal();
        let path = if on_tour {
            self.legs[self.next_wp].clone()
        } else {
            self.safe_path(self.at, goal).unwrap_or_else(|| vec![goal])
        };
        let leg = self.route_kj(&path);
        let home = self.home_kj_of_goal(self.next_wp);
        let margin = self.charge.energy_left_kj()
            - leg
            - home
            - self.contingency_kj()
            - self.charge.reserve_kj();
        let t_need = self.route_len(&path) / self.cfg.cruise_speed_mps
            + self.home_time_s(goal)
            + self.cfg.dawn_margin_s;
        let forced = if margin < 0.0 {
            Some(ReturnReason::Battery)
        } else if let Some((_, dawn)) = self.window
            && now + Duration::from_secs_f64(t_need) >= dawn
        {
            Some(ReturnReason::Dawn)
        } else {
            None
        };
        if let Some(r) = forced {
            let home = Actions::of(&[Action::ReturnToDock]);
            self.ask(
                now,
                Decision::Waypoint,
                None,
                margin,
                home,
                Action::ReturnToDock,
            );
            self.start_return(now, r);
            return;
        }
        if self.paused {
            // Hover here; the rules above are checked again soon.
            self.pause_check = Some(now + Duration::from_secs_f64(PAUSE_CHECK_S));
            return;
        }
        let open = Actions::of(&[Action::Continue, Action::ReturnToDock]);
        match self.ask(
            now,
            Decision::Waypoint,
            None,
            margin,
            open,
            Action::Continue,
        ) {
            Action::ReturnToDock => self.start_return(now, ReturnReason::Policy),
            _ => {
                self.route = path.into();
                self.advance(now);
            }
        }
    }

    pub(super) fn prev_goal(&self) -> DVec2 {
        if self.next_wp == 0 {
            self.a.station_m
        } else {
            self.a.tour_m[self.next_wp - 1]
        }
    }
}
