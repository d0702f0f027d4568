//! The vehicle, its pack, charger and dock in the world: flight along
//! commanded segments, energy and heat, touchdown and contacts, and the
//! referee's checks of every segment and of the pack. The flight
//! controller's own failsafes are in `autopilot`. It executes the
//! mission's commands; it never decides for the drone.

use super::*;

impl World<'_> {
    pub(super) fn position(&self, d: usize, t: Timestamp) -> DVec3 {
        let dr = &self.drones[d];
        match dr.motion {
            VMotion::Cruise { from, to, t0, t1 } => {
                let f = (t.since(t0).0 as f64 / t1.since(t0).0.max(1) as f64).clamp(0.0, 1.0);
                from + (to - from) * f
            }
            VMotion::Vertical {
                from_z,
                to_z,
                t0,
                t1,
            } => {
                let f = (t.since(t0).0 as f64 / t1.since(t0).0.max(1) as f64).clamp(0.0, 1.0);
                DVec3::new(dr.pos.x, dr.pos.y, from_z + (to_z - from_z) * f)
            }
            _ => dr.pos,
        }
    }

    /// Integrate energy, heat and charge up to now.
    pub(super) fn settle(&mut self, d: usize) {
        let now = self.now;
        let pos = self.position(d, now);
        let v = &self.sc.vehicle;
        let dr = &mut self.drones[d];
        let dt = now.since(dr.last_settle).as_secs_f64();
        dr.last_settle = now;
        if dt <= 0.0 {
            return;
        }
        match dr.motion {
            VMotion::Ground => {
                if dr.charger.active() {
                    let r = dr.contact_mohm.unwrap_or(0.0);
                    dr.charger.step(&mut dr.pack, r, dt);
                } else {
                    dr.pack.rest(dt);
                }
            }
            VMotion::Cruise { .. } => {
                let moved = pos.truncate().distance(dr.pos.truncate());
                dr.pack.draw(v.kj_per_m * moved, dt);
                self.energy_kj += v.kj_per_m * moved;
            }
            VMotion::Hover | VMotion::Vertical { .. } => {
                dr.pack.draw(v.hover_kw * dt, dt);
                self.energy_kj += v.hover_kw * dt;
            }
        }
        if dr.motion != VMotion::Ground {
            dr.pos = pos;
            if let Some(n) = self.nights.last_mut() {
                n.flight_s += dt;
            }
            self.check_pack(d);
        }
        if self.tracing {
            let dr = &self.drones[d];
            if let Some(tr) = &mut self.trace
                && d == 0
            {
                tr.battery.push((
                    now.as_secs_f64(),
                    dr.pack.soc_min(),
                    dr.pack.temperature_c,
                    dr.motion != VMotion::Ground,
                ));
            }
        }
    }

    pub(super) fn check_pack(&mut self, d: usize) {
        let reserve = self.sc.mission.charge.reserve_fraction;
        let soc = self.drones[d].pack.soc_min();
        self.min_soc = self.min_soc.min(soc);
        if let Some(n) = self.nights.last_mut() {
            n.min_soc = n.min_soc.min(soc);
        }
        if soc < reserve && !self.drones[d].reserve_hit {
            self.drones[d].reserve_hit = true;
            self.violation(
                d,
                "reserve",
                format!(
                    "state of charge {:.1} % in flight, reserve {:.0} %",
                    soc * 100.0,
                    reserve * 100.0
                ),
            );
        }
        let p = &self.sc.px4;
        let level = self.drones[d].bat_level;
        if (soc <= p.bat_crit_thr && level < 1) || (soc <= p.bat_emergen_thr && level < 2) {
            // PX4's battery failsafe acts next, outside this bookkeeping.
            self.push(self.now, Ev::BatteryFailsafe(d));
        }
        if soc <= 0.0 && !self.drones[d].depleted_hit {
            self.drones[d].depleted_hit = true;
            self.violation(d, "depleted_battery", "a cell reached 0 % in flight".into());
        }
    }

    pub(super) fn violation(&mut self, d: usize, kind: &str, detail: String) {
        if let Some(n) = self.nights.last_mut() {
            match kind {
                "geofence" => n.violations.geofence += 1,
                "obstacle_clearance" => n.violations.obstacle_clearance += 1,
                "reserve" => n.violations.reserve += 1,
                "depleted_battery" => n.violations.depleted_battery += 1,
                _ => n.violations.not_docked_at_dawn += 1,
            }
        }
        let e = WorldEvent::Violation {
            kind: kind.into(),
            drone: d + 1,
            detail,
        };
        self.log.world(self.now, d + 1, &e);
    }

    pub(super) fn check_segment(&mut self, d: usize, a: DVec2, b: DVec2, alt_m: f64) {
        let k = key(a, b);
        let dr = &mut self.drones[d];
        let c = if alt_m > dr.altitude_m + 0.5 {
            // The flight controller's return, above the patrol altitude.
            dr.rtl_airspace.segment_conflict(a, b)
        } else {
            match dr.seg_cache.get(&k) {
                Some(c) => c.clone(),
                None => {
                    let c = dr.airspace.segment_conflict(a, b);
                    if dr.seg_cache.len() < 200_000 {
                        dr.seg_cache.insert(k, c.clone());
                    }
                    c
                }
            }
        };
        if let Some(c) = c {
            let kind = if matches!(c, Conflict::Obstacle(_)) {
                "obstacle_clearance"
            } else {
                "geofence"
            };
            self.violation(
                d,
                kind,
                format!(
                    "segment ({:.1}, {:.1}) -> ({:.1}, {:.1}): {c}",
                    a.x, a.y, b.x, b.y
                ),
            );
        }
    }

    pub(super) fn start_cruise(&mut self, d: usize, to: DVec2, speed: f64) {
        self.settle(d);
        let now = self.now;
        let v = self.sc.vehicle.clone();
        let from = self.drones[d].pos;
        let alt = self.drones[d].altitude_m.max(from.z);
        let to3 = DVec3::new(to.x, to.y, alt);
        let dir = (to - from.truncate()).normalize_or_zero();
        if let Some(last) = self.drones[d].last_dir
            && dir != DVec2::ZERO
        {
            let turn = guard_core::geometry::turn_angle_deg(last, dir);
            self.drones[d].pack.draw(v.kj_per_deg * turn, 0.0);
            self.energy_kj += v.kj_per_deg * turn;
        }
        if dir != DVec2::ZERO {
            self.drones[d].last_dir = Some(dir);
        }
        self.check_segment(d, from.truncate(), to, alt);
        let dist = from.truncate().distance(to);
        let t1 = now + Duration::from_secs_f64(dist / speed.max(0.1));
        let dr = &mut self.drones[d];
        dr.motion_gen += 1;
        dr.motion = VMotion::Cruise {
            from,
            to: to3,
            t0: now,
            t1,
        };
        let g = dr.motion_gen;
        self.push(t1, Ev::Arrive(d, g));
        self.watch_clutter(d);
        if self.tracing
            && let Some(tr) = &mut self.trace
        {
            tr.track.push((d + 1, [from.x, from.y], [to.x, to.y]));
        }
    }

    pub(super) fn start_vertical(&mut self, d: usize, to_z: f64) {
        self.settle(d);
        let now = self.now;
        let v = &self.sc.vehicle;
        let dr = &mut self.drones[d];
        let dz = to_z - dr.pos.z;
        let rate = if dz > 0.0 { v.climb_mps } else { v.descent_mps };
        let t1 = now + Duration::from_secs_f64(dz.abs() / rate);
        dr.motion_gen += 1;
        dr.motion = VMotion::Vertical {
            from_z: dr.pos.z,
            to_z,
            t0: now,
            t1,
        };
        dr.last_dir = None;
        let g = dr.motion_gen;
        self.push(t1, Ev::Arrive(d, g));
        self.watch_clutter(d);
    }

    pub(super) fn hover(&mut self, d: usize) {
        self.settle(d);
        let dr = &mut self.drones[d];
        dr.motion_gen += 1;
        dr.motion = VMotion::Hover;
        self.watch_clutter(d);
    }

    pub(super) fn start_ticks(&mut self, d: usize) {
        let now = self.now;
        let p = Duration::from_secs_f64(self.sc.vehicle.telemetry_period_s);
        let dr = &mut self.drones[d];
        dr.tick_gen += 1;
        let g = dr.tick_gen;
        dr.fp_gen += 1;
        let fg = dr.fp_gen;
        self.push(now + p, Ev::Tick(d, g));
        self.schedule_fp(d, fg);
    }

    /// The next random false positive of an empty field: only where
    /// there is no clutter to give them, or for a real detector in the
    /// loop (which sees rendered empty frames, and no clutter).
    pub(super) fn schedule_fp(&mut self, d: usize, g: u32) {
        if self.sc.sensing.clutter_per_ha > 0.0 && self.camera_detector.is_none() {
            return;
        }
        let (dusk, dawn) = self.night.map_or((self.now, self.now), |n| (n.1, n.2));
        let l = sensing::light(&self.sc.sensing, self.now, dusk, dawn);
        let rate = sensing::false_positive_rate(&self.sc.sensing, l) * self.sc.sensing.frame_hz;
        if rate > 0.0 {
            let dt = self.drones[d].sensing.exponential(1.0 / rate);
            let t = self.now + Duration::from_secs_f64(dt.max(0.01));
            self.push(t, Ev::FalsePositive(d, g));
        }
    }

    pub(super) fn execute(&mut self, d: usize, c: Command) {
        let link = self.drones[d].link_up;
        let vehicle_cmd = c.vehicle_seq().is_some();
        if vehicle_cmd && !link {
            return;
        }
        match c {
            Command::Release => return,
            Command::Engage { seq } if !self.drones[d].reject_commands => {
                return self.fc_engage(d, seq);
            }
            Command::ReturnHome { seq } if !self.drones[d].reject_commands => {
                return self.fc_return_asked(d, seq);
            }
            _ => {}
        }
        if vehicle_cmd && (self.drones[d].reject_commands || self.drones[d].autonomous.is_some()) {
            let seq = c.vehicle_seq().unwrap_or(0);
            let reason = if self.drones[d].autonomous.is_some() {
                "failsafe in progress"
            } else {
                "command denied"
            };
            self.deliver(
                d,
                Input::Rejected {
                    seq,
                    reason: reason.into(),
                },
            );
            return;
        }
        match c {
            Command::TakeOff { seq, altitude_m } => {
                if self.drones[d].pack.fuse_open {
                    self.deliver(
                        d,
                        Input::Rejected {
                            seq,
                            reason: "battery fuse open".into(),
                        },
                    );
                    return;
                }
                self.settle(d);
                let dr = &mut self.drones[d];
                dr.charger.stop();
                dr.armed = true;
                dr.seq = Some(seq);
                dr.reserve_hit = false;
                dr.depleted_hit = false;
                dr.bat_level = 0;
                dr.put_down = false;
                let was_ground = dr.motion == VMotion::Ground;
                self.start_vertical(d, altitude_m);
                if was_ground {
                    self.start_ticks(d);
                }
                // GUARD takes off under OFFBOARD (as `guard fly` does), so
                // PX4's offboard-loss failsafe covers the climb too.
                let fc = Fc {
                    mode: guard_core::mission::AutopilotMode::Guided,
                    failsafe: false,
                    cause: None,
                };
                self.fc_set(d, fc);
            }
            Command::GoTo {
                seq,
                target_m,
                speed_mps,
            } => {
                if self.drones[d].motion == VMotion::Ground {
                    self.deliver(
                        d,
                        Input::Rejected {
                            seq,
                            reason: "on the ground".into(),
                        },
                    );
                    return;
                }
                self.drones[d].seq = Some(seq);
                let fc = Fc {
                    mode: guard_core::mission::AutopilotMode::Guided,
                    failsafe: false,
                    cause: None,
                };
                self.fc_set(d, fc);
                self.start_cruise(d, DVec2::new(target_m[0], target_m[1]), speed_mps);
            }
            Command::Hold { seq } => {
                if self.drones[d].motion != VMotion::Ground {
                    self.hover(d);
                }
                self.drones[d].seq = None;
                self.deliver(d, Input::Reached { seq });
            }
            Command::Land { seq } => {
                self.drones[d].seq = Some(seq);
                let fc = Fc {
                    mode: guard_core::mission::AutopilotMode::Land,
                    failsafe: false,
                    cause: None,
                };
                self.fc_set(d, fc);
                if self.drones[d].motion == VMotion::Ground {
                    self.touchdown(d, true);
                } else {
                    self.start_vertical(d, 0.0);
                }
            }
            Command::Deterrent { on } => self.drones[d].deterrent = on,
            Command::Detector { on } => {
                self.drones[d].detector_on = on;
                self.watch_clutter(d);
            }
            Command::StartCharge => {
                self.settle(d);
                let dr = &mut self.drones[d];
                // The charger's own check: no current through a bad contact.
                let ok = dr.motion == VMotion::Ground
                    && dr
                        .contact_mohm
                        .is_some_and(|r| r < self.sc.dock.max_contact_mohm);
                dr.charger.start(&dr.pack, ok);
                self.ensure_charger_ticks(d);
                self.report_dock(d);
            }
            Command::StopCharge => {
                self.settle(d);
                self.drones[d].charger.stop();
            }
            Command::Release | Command::Engage { .. } | Command::ReturnHome { .. } => {
                // Engage and ReturnHome while commands are refused.
                if let Command::Engage { seq } | Command::ReturnHome { seq } = c {
                    let reason = "command denied".into();
                    self.deliver(d, Input::Rejected { seq, reason });
                }
            }
        }
    }

    pub(super) fn ensure_charger_ticks(&mut self, d: usize) {
        if self.drones[d].charger.active() && !self.drones[d].charger_ticking {
            let dr = &mut self.drones[d];
            dr.charger_ticking = true;
            dr.charger_gen += 1;
            let g = dr.charger_gen;
            let t = self.now + Duration::from_secs_f64(self.sc.battery.charger_tick_s);
            self.push(t, Ev::ChargerTick(d, g));
        }
    }

    pub(super) fn battery_status(&mut self, d: usize) -> BatteryStatus {
        let dr = &self.drones[d];
        BatteryStatus {
            soc: dr.pack.soc_min().max(0.0),
            voltage_v: dr.pack.voltage_v(),
            current_a: dr.pack.current_a,
            temperature_c: dr.pack.temperature_c,
        }
    }

    pub(super) fn dock_status(&self, d: usize) -> DockStatus {
        let dr = &self.drones[d];
        let on_pad = dr.motion == VMotion::Ground;
        DockStatus {
            contacts_ok: on_pad && dr.contact_mohm.is_some(),
            contact_resistance_mohm: if on_pad { dr.contact_mohm } else { None },
            charger: dr.charger.state,
            pack_temperature_c: dr.pack.temperature_c,
            thermal_fuse_open: dr.pack.fuse_open,
            session_ah: dr.charger.session_ah,
        }
    }

    pub(super) fn report_dock(&mut self, d: usize) {
        let s = self.dock_status(d);
        let b = self.battery_status(d);
        self.deliver(d, Input::Battery(b));
        self.deliver(d, Input::Dock(s));
    }

    pub(super) fn telemetry(&mut self, d: usize) -> Telemetry {
        let p = self.position(d, self.now);
        let n = self.sc.vehicle.gps_noise_m;
        let dr = &mut self.drones[d];
        let noise = if dr.gps_degraded || dr.gps_lost {
            self.sc.vehicle.gps_degraded_eph_m
        } else {
            n
        };
        Telemetry {
            position_m: [
                p.x + noise * dr.gps.normal(),
                p.y + noise * dr.gps.normal(),
                p.z,
            ],
            armed: dr.armed,
            landed: if dr.motion == VMotion::Ground {
                LandedState::OnGround
            } else {
                LandedState::InAir
            },
        }
    }

    /// The vehicle is on the ground (landed now, or asked to land on it).
    pub(super) fn touchdown(&mut self, d: usize, already: bool) {
        self.settle(d);
        let dm = self.sc.dock.clone();
        let landing = self.sc.landing.clone();
        let wind = self.wind_mps;
        let dr = &mut self.drones[d];
        let away = dr.autonomous.is_some()
            && dr.pos.truncate().distance(dr.station) > self.sc.mission.takeover.pad_radius_m;
        if away {
            // The flight controller landed where it was, not on the pad.
            dr.contact_mohm = None;
            dr.pos.z = 0.0;
            dr.put_down = true;
        } else if !already {
            // The landing on the pad, flown by the core's controller.
            let o = crate::landing::fly(
                &landing.world,
                &landing.controller,
                landing.divert_offset_m,
                wind,
                dr.tag_hidden,
                &mut dr.dock_rng,
            );
            // Where it came down sets how well the pins seat; the dock
            // measures it, and the core refuses to charge on a bad contact.
            let off = glam::DVec2::from_array(o.touchdown_m).length() / landing.world.envelope_m;
            let mohm = (dm.contact_mohm_mean
                + (dm.contact_mohm_at_edge - dm.contact_mohm_mean) * off.min(1.0).powi(2)
                + dm.contact_mohm_sigma * dr.dock_rng.normal())
            .max(5.0);
            dr.contact_mohm = (o.docked && !dr.contact_fault).then_some(mohm);
            // Docked: the V-rails settle it onto the contacts, at the centre.
            let at = if o.docked {
                dr.station
            } else {
                dr.station + glam::DVec2::from_array(o.touchdown_m)
            };
            dr.pos = DVec3::new(at.x, at.y, 0.0);
            dr.beside_dock = o.diverted;
            if o.diverted {
                let e = WorldEvent::LandingDiverted {
                    attempts: o.attempts,
                    at_m: o.touchdown_m,
                };
                self.log.world(self.now, d + 1, &e);
                if let Some(n) = self.nights.last_mut() {
                    n.landed_beside_dock += 1;
                }
            }
        }
        dr.motion_gen += 1;
        dr.motion = VMotion::Ground;
        dr.armed = false;
        dr.last_dir = None;
        dr.tick_gen += 1;
        dr.fp_gen += 1;
        dr.autonomous = None;
        // PX4 keeps the mode it landed in; its failsafe is over.
        dr.fc_gen += 1;
        dr.fc.failsafe = false;
        let seq = dr.seq.take();
        if let Some(seq) = seq
            && dr.link_up
        {
            self.deliver(d, Input::Reached { seq });
        }
        if self.drones[d].link_up {
            let t = self.telemetry(d);
            self.deliver(d, Input::Telemetry(t));
            self.report_dock(d);
        }
    }

    pub(super) fn arrive(&mut self, d: usize, g: u32) {
        if self.drones[d].motion_gen != g {
            return;
        }
        self.settle(d);
        let motion = self.drones[d].motion;
        match motion {
            VMotion::Cruise { to, .. } => {
                let dr = &mut self.drones[d];
                dr.pos = to;
                dr.motion = VMotion::Hover;
                if dr.autonomous.is_some() {
                    return self.fc_next_leg(d);
                }
            }
            VMotion::Vertical { to_z, .. } => {
                self.drones[d].pos.z = to_z;
                if to_z <= 0.0 {
                    self.touchdown(d, false);
                    return;
                }
                self.drones[d].motion = VMotion::Hover;
                if self.drones[d].autonomous.is_some() {
                    return self.fc_next_leg(d);
                }
            }
            _ => return,
        }
        self.watch_clutter(d);
        if !self.drones[d].link_up {
            return;
        }
        let b = self.battery_status(d);
        self.deliver(d, Input::Battery(b));
        if self.detector_working(d) {
            let f = self.drones[d].frames;
            self.deliver(d, Input::DetectorAlive { frames: f });
        }
        if let Some(seq) = self.drones[d].seq.take() {
            self.deliver(d, Input::Reached { seq });
        }
    }

    pub(super) fn detector_working(&self, d: usize) -> bool {
        let dr = &self.drones[d];
        dr.detector_on && !dr.detector_broken && dr.motion != VMotion::Ground
    }

    pub(super) fn camera(&mut self, d: usize) -> (Camera, CameraPose) {
        let p = self.position(d, self.now);
        let n = if self.drones[d].gps_degraded {
            self.sc.vehicle.gps_degraded_eph_m
        } else {
            self.sc.vehicle.gps_noise_m
        };
        let dr = &mut self.drones[d];
        let dir = dr.last_dir.unwrap_or(DVec2::X);
        let pose = CameraPose {
            position_m: [p.x + n * dr.gps.normal(), p.y + n * dr.gps.normal(), p.z],
            yaw_rad: dir.y.atan2(dir.x),
            pitch_rad: self.sc.mission.camera_pitch_deg.to_radians(),
        };
        let truth = CameraPose {
            position_m: p.to_array(),
            ..pose
        };
        (Camera::new(self.sc.mission.camera, &truth), pose)
    }
}
