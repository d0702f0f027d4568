//! The calendar: each night's patrol window and deer visits at noon, the
//! dawn check of every pad, and the injected faults.

use super::*;

impl World<'_> {
    pub(super) fn in_season(&self, date: Date) -> bool {
        let md = (date.month, date.day);
        let (a, b) = self.season;
        md >= a && md <= b
    }

    pub(super) fn noon(&mut self, day: i64) {
        let date = Date::from_days_since_epoch(day);
        if date > self.cfg.to {
            return;
        }
        let next = self.now + Duration::from_secs(86_400);
        self.push(next, Ev::Noon(day + 1));
        for d in 0..self.drones.len() {
            self.carry_back(d);
        }
        let o = self.farm.frame.origin;
        let Some(n) = sun::night(date, o.lat_deg, o.lon_deg) else {
            return;
        };
        self.night = Some((date, n.dusk, n.dawn));
        self.nights.push(NightStats::new(date, n.dusk, n.dawn));
        self.tracing = self.cfg.trace_night == Some(date);
        if self.tracing {
            self.trace = Some(Trace {
                date: date.to_string(),
                ..Trace::default()
            });
        }
        self.log.world(
            self.now,
            0,
            &WorldEvent::Night {
                date: date.to_string(),
                dusk_s: n.dusk.0 / 1_000_000,
                dawn_s: n.dawn.0 / 1_000_000,
            },
        );
        for d in 0..self.drones.len() {
            self.deliver(
                d,
                Input::PatrolWindow {
                    dusk: n.dusk,
                    dawn: n.dawn,
                },
            );
        }
        if self.in_season(date) {
            let vs = deer::draw_visits(
                &self.sc.deer,
                &self.terrain,
                n.dusk,
                n.dawn,
                &mut self.visits_rng,
            );
            for v in vs {
                self.visits.push(v);
                let k = self.visits.len() - 1;
                let t = self.visits[k].arrive;
                self.push(t, Ev::Visit(k));
            }
        }
        let idx = self.nights.len() - 1;
        self.push(n.dawn, Ev::Dawn(idx));
        let night_index = idx as u32;
        for (k, f) in self.sc.faults.iter().enumerate() {
            if f.night == night_index && f.drone <= self.drones.len() {
                let t = n.dusk + Duration::from_secs_f64(f.at_h * 3600.0);
                self.push(t, Ev::FaultStart(k));
                self.push(t + Duration::from_secs_f64(f.duration_s), Ev::FaultEnd(k));
            }
        }
    }

    pub(super) fn dawn(&mut self, idx: usize) {
        for d in 0..self.drones.len() {
            self.settle(d);
            let dr = &self.drones[d];
            let docked =
                dr.motion == VMotion::Ground && dr.pos.truncate().distance(dr.station) < 0.5;
            // PX4 put it down in the field (a position-loss failsafe): counted
            // as `landed_away`, not as GUARD's violation.
            let put_down = dr.put_down && dr.mission.landed_away();
            // A precision landing that gave up on the tag landed on the
            // safe spot beside the dock: a safe end, counted as
            // `landed_beside_dock`.
            let beside = dr.beside_dock && dr.motion == VMotion::Ground;
            if !docked && !put_down && !beside {
                self.violation(
                    d,
                    "not_docked_at_dawn",
                    format!("at ({:.1}, {:.1}, {:.1})", dr.pos.x, dr.pos.y, dr.pos.z),
                );
            }
        }
        if let Some(n) = self.nights.get_mut(idx) {
            n.closed = true;
        }
        self.tracing = false;
    }

    pub(super) fn fault(&mut self, k: usize, start: bool) {
        let f = self.sc.faults[k].clone();
        let d = f.drone - 1;
        let kind = format!("{:?}", f.kind);
        let e = if start {
            WorldEvent::FaultInjected {
                kind,
                drone: f.drone,
            }
        } else {
            WorldEvent::FaultEnded {
                kind,
                drone: f.drone,
            }
        };
        self.log.world(self.now, f.drone, &e);
        match f.kind {
            FaultKind::LinkLoss => {
                if start {
                    if !self.drones[d].link_up {
                        return;
                    }
                    self.drones[d].link_up = false;
                    self.drones[d].link_gen += 1;
                    let g = self.drones[d].link_gen;
                    if matches!(self.drones[d].motion, VMotion::Cruise { .. }) {
                        self.hover(d);
                    }
                    self.drones[d].seq = None;
                    self.deliver(d, Input::LinkLost);
                    let t = self.now + Duration::from_secs_f64(self.sc.px4.com_of_loss_t);
                    self.push(t, Ev::OffboardLost(d, g));
                } else if !self.drones[d].link_up {
                    self.drones[d].link_up = true;
                    // What the flight controller did first, as its heartbeat says.
                    self.fc_link_restored(d);
                    let t = self.telemetry(d);
                    self.deliver(d, Input::Telemetry(t));
                    if self.drones[d].motion == VMotion::Ground {
                        self.report_dock(d);
                    }
                    self.deliver(d, Input::LinkRestored);
                }
            }
            FaultKind::GpsDegraded => {
                self.drones[d].gps_degraded = start;
                let v = &self.sc.vehicle;
                let eph = if start {
                    v.gps_degraded_eph_m
                } else {
                    v.gps_eph_m
                };
                self.deliver(
                    d,
                    Input::Gps(GpsStatus {
                        fix: true,
                        eph_m: eph,
                    }),
                );
            }
            FaultKind::GpsLoss => {
                let dr = &mut self.drones[d];
                dr.gps_lost = start;
                dr.gps_gen += 1;
                let g = dr.gps_gen;
                let v = &self.sc.vehicle;
                let (fix, eph_m) = if start {
                    (false, 99.0)
                } else {
                    (true, v.gps_eph_m)
                };
                self.deliver(d, Input::Gps(GpsStatus { fix, eph_m }));
                if start {
                    let us = self.sc.px4.ekf2_noaid_tout;
                    self.push(self.now + Duration(us), Ev::PositionLost(d, g));
                }
            }
            FaultKind::DetectorSilent => {
                self.drones[d].detector_broken = start;
                self.watch_clutter(d);
            }
            FaultKind::DockContact => self.drones[d].contact_fault = start,
            FaultKind::TagHidden => self.drones[d].tag_hidden = start,
            FaultKind::ChargerFault => {
                self.settle(d);
                self.drones[d].charger.broken = start;
                if start && self.drones[d].charger.active() {
                    self.drones[d].charger.state = ChargerState::Fault;
                    self.report_dock(d);
                } else if !start && self.drones[d].charger.state == ChargerState::Fault {
                    self.drones[d].charger.state = ChargerState::Idle;
                    self.report_dock(d);
                }
            }
            FaultKind::Overheat => {
                self.settle(d);
                self.drones[d].pack.extra_heat_w = if start { f.heat_w } else { 0.0 };
            }
            FaultKind::CommandRejected => self.drones[d].reject_commands = start,
        }
    }
}
