//! Deer in the world: visits entering the field, grazing, leaving, fleeing
//! from a drone and coming back, and the camera frames of the sensing model.

use super::*;

impl World<'_> {
    pub(super) fn start_visit(&mut self, v: Visit) {
        let h = v.herd;
        if self.herds[h].in_field() {
            return;
        }
        let m = &self.sc.deer;
        let dur = v.entry.distance(v.spot) / m.walk_mps;
        let now = self.now;
        let herd = &mut self.herds[h];
        herd.generation += 1;
        herd.motion = Motion::Moving {
            from: v.entry,
            to: v.spot,
            t0: now,
            t1: now + Duration::from_secs_f64(dur),
            exit: false,
        };
        herd.graze_left_s = v.graze_s;
        herd.incursion_start = Some(now);
        herd.fleeing = false;
        herd.incursion = self.incursions.len();
        let g = herd.generation;
        let size = herd.size;
        self.incursions.push(Incursion {
            herd: h,
            size,
            start_s: now.as_secs_f64(),
            end_s: now.as_secs_f64(),
            entry_m: [v.entry.x, v.entry.y],
            spot_m: [v.spot.x, v.spot.y],
            detected: false,
            deterred: false,
        });
        if let Some(n) = self.nights.last_mut() {
            n.incursions += 1;
        }
        self.log.world(
            now,
            0,
            &WorldEvent::DeerEntered {
                herd: h,
                size,
                at_m: [v.entry.x, v.entry.y],
            },
        );
        self.push(now + Duration::from_secs_f64(dur), Ev::HerdStep(h, g));
        self.start_sensing();
    }

    /// Starts drawing frames, unless they are being drawn.
    pub(super) fn start_sensing(&mut self) {
        if !self.sense_on && (!self.drones.is_empty() || self.visitor.is_some()) {
            self.sense_on = true;
            let now = self.now;
            self.push(now, Ev::Sense);
        }
    }

    pub(super) fn herd_step(&mut self, h: usize, g: u32) {
        if self.herds[h].generation != g {
            return;
        }
        let now = self.now;
        let m = self.sc.deer.clone();
        match self.herds[h].motion {
            Motion::Moving {
                to, exit: false, ..
            } => {
                let until = now + Duration::from_secs_f64(self.herds[h].graze_left_s);
                self.herds[h].motion = Motion::Grazing { at: to, until };
                self.push(until, Ev::HerdStep(h, g));
            }
            Motion::Grazing { at, .. } => {
                let out = self.terrain.nearest_edge(at);
                let t1 = now + Duration::from_secs_f64(at.distance(out) / m.walk_mps);
                self.herds[h].graze_left_s = 0.0;
                self.herds[h].motion = Motion::Moving {
                    from: at,
                    to: out,
                    t0: now,
                    t1,
                    exit: true,
                };
                self.push(t1, Ev::HerdStep(h, g));
            }
            Motion::Moving { exit: true, .. } => {
                self.close_incursion(h, now);
                self.herds[h].motion = Motion::Away;
                self.herds[h].generation += 1;
                self.log.world(now, 0, &WorldEvent::DeerLeft { herd: h });
            }
            Motion::Away => {}
        }
    }

    pub(super) fn close_incursion(&mut self, h: usize, now: Timestamp) {
        let Some(start) = self.herds[h].incursion_start.take() else {
            return;
        };
        let minutes = now.since(start).as_secs_f64() / 60.0 * f64::from(self.herds[h].size);
        if let Some(i) = self.incursions.get_mut(self.herds[h].incursion) {
            i.end_s = now.as_secs_f64();
        }
        if let Some(n) = self.nights.last_mut() {
            n.deer_minutes += minutes;
        }
    }

    pub(super) fn flee(&mut self, h: usize, from_drone: DVec2) {
        let now = self.now;
        let m = self.sc.deer.clone();
        let Some(p) = self.herds[h].position(now) else {
            return;
        };
        let away = (p - from_drone).normalize_or_zero();
        let out = self.terrain.nearest_edge(p + away * 30.0);
        let unfinished = match self.herds[h].motion {
            Motion::Grazing { until, .. } => until.since(now).as_secs_f64().max(0.0),
            Motion::Moving { exit: false, .. } => self.herds[h].graze_left_s,
            _ => 0.0,
        };
        let remaining = unfinished * m.return_appetite_share;
        let herd = &mut self.herds[h];
        herd.scares += 1;
        herd.fleeing = true;
        herd.generation += 1;
        let t1 = now + Duration::from_secs_f64(p.distance(out) / m.flee_mps);
        herd.motion = Motion::Moving {
            from: p,
            to: out,
            t0: now,
            t1,
            exit: true,
        };
        let g = herd.generation;
        let after = herd
            .incursion_start
            .map_or(0.0, |s| now.since(s).as_secs_f64());
        self.time_to_deter.push(after);
        if let Some(i) = self.incursions.get_mut(self.herds[h].incursion) {
            i.deterred = true;
        }
        self.log.world(
            now,
            0,
            &WorldEvent::DeerFled {
                herd: h,
                after_s: after,
            },
        );
        self.push(t1, Ev::HerdStep(h, g));
        // They come back later to finish eating.
        if remaining > 300.0 {
            let back = now
                + Duration::from_secs_f64(
                    t1.since(now).as_secs_f64()
                        + self.behaviour_rng.exponential(m.return_mean_min * 60.0),
                );
            if let Some((_, _, dawn)) = self.night
                && back < dawn
            {
                let v = Visit {
                    herd: h,
                    arrive: back,
                    entry: self.terrain.edge_point(&mut self.behaviour_rng),
                    spot: self.terrain.crop_point(&mut self.behaviour_rng),
                    graze_s: remaining,
                };
                self.visits.push(v);
                let k = self.visits.len() - 1;
                self.push(back, Ev::Visit(k));
            }
        }
    }

    /// One frame for each drone whose camera may see something: every
    /// drone while deer are in the field, else those near clutter.
    pub(super) fn sense(&mut self) {
        let now = self.now;
        let herds_in = self.herds.iter().any(|h| h.in_field());
        if !herds_in && !self.drones.iter().any(|d| d.clutter_frames) {
            self.sense_on = false;
            return;
        }
        let (dusk, dawn) = self.night.map_or((now, now), |n| (n.1, n.2));
        let l = sensing::light(&self.sc.sensing, now, dusk, dawn);
        let fp_rate = sensing::false_positive_rate(&self.sc.sensing, l);
        let fid = self.sc.deer.flight_initiation_m;
        let check = Duration::from_secs_f64(self.sc.deer.flee_check_s);
        for d in 0..self.drones.len() {
            if !self.detector_working(d) {
                self.drones[d].clutter_frames = false;
                continue;
            }
            if !herds_in && !self.drones[d].clutter_frames {
                continue;
            }
            let (cam, pose) = self.camera(d);
            let mut dets = Vec::new();
            let looking = self.camera_tap.is_some() || self.camera_detector.is_some();
            let mut moment = looking.then(|| CameraMoment::empty(now, d, &cam, pose, l));
            for h in 0..self.herds.len() {
                let mut buf = std::mem::take(&mut self.deer_buf);
                self.herds[h].deer(now, &mut buf);
                if let Some(m) = &mut moment {
                    MomentDeer::of_herd(&self.herds[h], h, &buf, &mut m.deer);
                }
                sensing::frame_detections(
                    &self.sc.sensing,
                    &cam,
                    l,
                    &buf,
                    &mut self.drones[d].sensing,
                    &mut dets,
                );
                self.deer_buf = buf;
            }
            let deer_boxes = dets.len();
            if self.sc.sensing.clutter_per_ha > 0.0 {
                self.clutter.detections(
                    &self.sc.sensing,
                    &cam,
                    l,
                    &mut self.drones[d].sensing,
                    &mut dets,
                );
            } else if self.drones[d].sensing.chance(fp_rate) {
                dets.push(sensing::false_positive(&cam, &mut self.drones[d].sensing));
            }
            let clutter_seen = dets.len() > deer_boxes;
            if let (Some(m), Some(detect)) = (&moment, &mut self.camera_detector) {
                // A closed loop: the real detector's boxes, not the table's.
                dets = detect(m);
            }
            if let (Some(m), Some(tap)) = (&moment, &mut self.camera_tap) {
                tap(m);
            }
            self.drones[d].frames += 1;
            // With no deer in the field and no deterrence flight, an empty
            // frame past the tracker's window changes nothing the mission
            // keeps (its tracks age by time, seen at the next frame): it is
            // drawn and counted, not handed over.
            let idle = !herds_in
                && dets.is_empty()
                && !self.drones[d].deterrent
                && self.drones[d].quiet_frames >= self.sc.mission.tracker.window_frames;
            if !idle {
                self.deliver_frame(
                    d,
                    Frame {
                        taken_at: now,
                        camera: pose,
                        detections: dets,
                    },
                );
            }
            self.after_clutter_frame(d, clutter_seen, now);
        }
        // Flee checks: deer near an airborne drone.
        for h in 0..self.herds.len() {
            if !self.herds[h].in_field()
                || self.herds[h].fleeing
                || now.since(self.herds[h].last_check) < check
            {
                continue;
            }
            let Some(p) = self.herds[h].position(now) else {
                continue;
            };
            let mut airborne = (0..self.drones.len())
                .filter(|&d| self.drones[d].motion != VMotion::Ground)
                .map(|d| (self.position(d, now), self.drones[d].deterrent))
                .chain(self.visitor_in_air());
            let near = airborne.find(|(q, _)| DVec3::new(p.x, p.y, 0.0).distance(*q) <= fid);
            if let Some((q, deterrent)) = near {
                self.herds[h].last_check = now;
                let pr = deer::flee_probability(&self.sc.deer, self.herds[h].scares, deterrent);
                if self.behaviour_rng.chance(pr) {
                    self.flee(h, q.truncate());
                }
            }
        }
        let t = now + Duration::from_secs_f64(1.0 / self.sc.sensing.frame_hz);
        self.push(t, Ev::Sense);
    }
}
