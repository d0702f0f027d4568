//! Deterrence: frames become tracks, a confirmed herd in the drone's own
//! sub-area is answered, the target is moved to a safe point, and the
//! flight ends when the herd has left, is lost or crosses into another
//! drone's sub-area. A flight that finds nothing where its track was
//! confirmed is a strike in the clutter map, and a track confirmed on a
//! place learned as clutter is not answered. It never flies outside the
//! shield's energy rules.

use super::*;

impl<P: Policy> Mission<P> {
    pub(super) fn end_deterrence(&mut self, now: Timestamp, outcome: DeterOutcome) {
        if let Activity::Deter { track, since, .. } = self.activity {
            self.set_deterrent(false);
            self.events.push_back(Event::DeterrenceEnded {
                track,
                outcome,
                duration_s: now.since(since).as_secs_f64(),
            });
            self.activity = Activity::Patrol;
            self.replan = true;
            self.route.clear();
        }
    }

    /// A deterrence flight found nothing at `p`: a strike against the
    /// place, which is known clutter after enough of them.
    fn nothing_there(&mut self, now: Timestamp, p: DVec2) {
        let strikes = self.clutter.strike(p, now);
        if strikes > 0 {
            self.events.push_back(Event::NothingThere {
                position_m: [p.x, p.y],
                strikes,
                known: self.clutter.is_clutter(p),
            });
        }
    }

    /// Whether a herd at `p` is far enough from the drone to follow it.
    pub(super) fn should_retarget(&self, p: DVec2) -> bool {
        // The cheap test first: the safe target is never farther than the herd.
        p.distance(self.at) > self.cfg.deter_retarget_m
            && self.safe_target(p).distance(self.at) > self.cfg.deter_retarget_m
    }

    /// A point near `p` the drone may fly to: `p` itself when free, else
    /// the first free point on the way to the nearest tour waypoint.
    pub(super) fn safe_target(&self, p: DVec2) -> DVec2 {
        let airspace = self.routes.airspace();
        if airspace.point_conflict(p).is_none() {
            return p;
        }
        let nearest = self
            .a
            .tour_m
            .iter()
            .copied()
            .min_by(|x, y| x.distance_squared(p).total_cmp(&y.distance_squared(p)))
            .unwrap_or(self.a.station_m);
        let d = nearest.distance(p);
        let steps = (d.ceil() as usize).max(1);
        for s in 1..steps {
            let q = p + (nearest - p) * (s as f64 / steps as f64);
            if airspace.point_conflict(q).is_none() {
                return q;
            }
        }
        nearest
    }

    pub(super) fn check_deterrence(&mut self, now: Timestamp) {
        let Activity::Deter {
            track,
            since,
            from_m,
            last_m,
        } = self.activity
        else {
            return;
        };
        let outcome = match self.tracker.get(track) {
            _ if now.since(since) >= Duration::from_secs_f64(self.cfg.deter_max_s) => {
                Some(DeterOutcome::TimeLimit)
            }
            Some(t) if !self.owns(t.position_m) => Some(DeterOutcome::DeerLeft),
            Some(_) => None,
            None => {
                let near_edge =
                    self.routes.airspace().point_conflict(last_m).is_some() || !self.owns(last_m);
                Some(if near_edge {
                    DeterOutcome::DeerLeft
                } else {
                    DeterOutcome::Lost
                })
            }
        };
        if let Some(o) = outcome {
            if o == DeterOutcome::Lost && self.clutter.stayed(from_m, last_m) {
                self.nothing_there(now, from_m);
            }
            self.end_deterrence(now, o);
            if self.target.is_none() {
                self.advance(now);
            }
        }
    }

    pub(super) fn on_confirmed(&mut self, now: Timestamp, id: TrackId) {
        let Some(t) = self.tracker.get(id).copied() else {
            return;
        };
        self.events.push_back(Event::DeerConfirmed {
            track: id,
            position_m: [t.position_m.x, t.position_m.y],
            confidence: t.confidence(),
        });
        self.deer_this_flight = self.deer_this_flight.saturating_add(1);
        if self.phase != Phase::Airborne {
            return;
        }
        let declined = match self.activity {
            Activity::Return(r) => Some(Declined::Returning(r)),
            Activity::Deter { .. } => Some(Declined::Busy),
            Activity::Patrol if self.paused => Some(Declined::Paused),
            Activity::Patrol if !self.owns(t.position_m) => Some(Declined::OtherDrone),
            Activity::Patrol if self.clutter.is_clutter(t.position_m) => {
                Some(Declined::KnownClutter)
            }
            Activity::Patrol => None,
        };
        if let Some(reason) = declined {
            self.events
                .push_back(Event::DeterrenceDeclined { track: id, reason });
            return;
        }
        let offer = Some((id, t.confidence(), t.position_m));
        if let Some(r) = self.shield(now) {
            let home = Actions::of(&[Action::ReturnToDock]);
            self.ask(
                now,
                Decision::Deer,
                offer,
                f64::NEG_INFINITY,
                home,
                Action::ReturnToDock,
            );
            self.events.push_back(Event::DeterrenceDeclined {
                track: id,
                reason: Declined::Returning(r),
            });
            self.start_return(now, r);
            return;
        }
        let from = self.target.unwrap_or(self.at);
        let herd = self.safe_target(t.position_m);
        let leg_len = from.distance(herd) + self.at.distance(from);
        let leg_kj = self.a.energy.segment_kj(leg_len * 1.5) + self.a.energy.turn_kj(360.0);
        let home = self.home_from(herd).unwrap_or(f64::INFINITY);
        let margin = self.charge.energy_left_kj()
            - leg_kj
            - home
            - self.contingency_kj()
            - self.charge.reserve_kj();
        let allowed = if margin < 0.0 {
            Actions::of(&[Action::Continue, Action::ReturnToDock])
        } else {
            Actions::of(&[Action::Deter, Action::Continue, Action::ReturnToDock])
        };
        match self.ask(
            now,
            Decision::Deer,
            offer,
            margin,
            allowed,
            Action::Continue,
        ) {
            Action::Continue if margin < 0.0 => self.events.push_back(Event::DeterrenceDeclined {
                track: id,
                reason: Declined::Energy,
            }),
            Action::Deter => {
                self.events
                    .push_back(Event::DeterrenceStarted { track: id });
                self.set_deterrent(true);
                self.activity = Activity::Deter {
                    track: id,
                    since: now,
                    from_m: t.position_m,
                    last_m: t.position_m,
                };
                self.replan = true;
                self.route.clear();
                if self.target.is_none() && !self.holding {
                    self.advance(now);
                }
            }
            Action::Continue | Action::Wait => self.events.push_back(Event::DeterrenceDeclined {
                track: id,
                reason: Declined::Policy,
            }),
            Action::ReturnToDock => {
                self.events.push_back(Event::DeterrenceDeclined {
                    track: id,
                    reason: Declined::Policy,
                });
                self.start_return(now, ReturnReason::Policy);
            }
        }
    }

    pub(super) fn on_frame(&mut self, now: Timestamp, f: &Frame) {
        self.on_detector_alive(now);
        if self.phase != Phase::Airborne {
            return;
        }
        let cam = Camera::new(self.cfg.camera, &f.camera);
        let sightings: Vec<_> = f
            .detections
            .iter()
            .filter_map(|d| self.filter.locate(&cam, d).ok())
            .collect();
        let confirmed = self.tracker.update(f.taken_at, &sightings);
        for id in confirmed {
            self.on_confirmed(now, id);
        }
        if let Activity::Deter {
            track,
            since,
            from_m,
            ..
        } = self.activity
        {
            if let Some(t) = self.tracker.get(track).copied() {
                self.activity = Activity::Deter {
                    track,
                    since,
                    from_m,
                    last_m: t.position_m,
                };
                if self.target.is_none() && !self.holding && self.should_retarget(t.position_m) {
                    self.replan = true;
                    self.advance(now);
                    return;
                }
            }
            self.check_deterrence(now);
        }
    }
}
