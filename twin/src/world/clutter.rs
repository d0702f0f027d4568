//! Clutter: the things at fixed places in the field that the detector
//! takes for deer, and when a drone's camera comes to them. A frame is
//! only drawn while something may be seen (deer in the field, clutter in
//! or near the view) and, after that, for the tracker's window of empty
//! frames, so that a track built on clutter meets the misses a real one
//! would. The next approach to clutter is found from each leg's straight
//! line, never by drawing empty frames all night.

use super::{ClutterSummary, Ev, VMotion, World};
use crate::deer::Terrain;
use crate::rng::{Rand, Stream};
use crate::scenario::Scenario;
use crate::sensing::{self, Light};
use glam::DVec2;
use guard_core::camera::{Camera, CameraPose};
use guard_core::farm::Farm;
use guard_core::time::{Duration, Timestamp};

/// The field's clutter and how a frame sees it.
#[derive(Debug, Clone)]
pub(super) struct Clutter {
    /// Where each piece stands, local metres.
    pub(super) at: Vec<DVec2>,
    /// The chance a piece in view is taken for a deer in a frame, by light
    /// (day, dusk, night).
    chance: [f64; 3],
    /// Ground a patrol frame sees within the farthest reach, m².
    view_m2: f64,
    /// The circle around the ground a patrol frame sees: its centre ahead
    /// of the drone along its heading, m, and its radius, m.
    ahead_m: f64,
    radius_m: f64,
}

fn light_index(l: Light) -> usize {
    match l {
        Light::Day => 0,
        Light::Dusk => 1,
        Light::Night => 2,
    }
}

impl Clutter {
    /// The clutter of `farm` under scenario `sc` for the run's `seed`:
    /// `clutter_per_ha` pieces a hectare of the field, away from buildings
    /// and trees; none when that is 0 or no patrol frame sees the ground.
    pub(super) fn new(farm: &Farm, terrain: &Terrain, sc: &Scenario, seed: u64) -> Clutter {
        let m = &sc.sensing;
        let cam = Camera::new(
            sc.mission.camera,
            &CameraPose {
                position_m: [0.0, 0.0, sc.plan.altitude_m],
                yaw_rad: 0.0,
                pitch_rad: sc.mission.camera_pitch_deg.to_radians(),
            },
        );
        let lights = [Light::Day, Light::Dusk, Light::Night];
        let mut chance = [0.0; 3];
        for l in lights {
            if let Some((area, _, _)) = sensing::view_of(&cam, sensing::reach_m(m, l)) {
                chance[light_index(l)] = sensing::clutter_chance(m, l, area);
            }
        }
        // One circle for every light: the farthest-reaching light's view.
        // Its centre lies on the heading's line (the camera is not turned
        // sideways), so only its distance ahead matters.
        let reach = lights
            .map(|l| sensing::reach_m(m, l))
            .into_iter()
            .fold(0.0, f64::max);
        let (view_m2, ahead_m, radius_m) =
            sensing::view_of(&cam, reach).map_or((0.0, 0.0, 0.0), |(a, c, r)| (a, c.x, r));
        let area_ha = farm.boundary.area_m2() / 10_000.0;
        let n = if chance.iter().any(|c| *c > 0.0) {
            (m.clutter_per_ha * area_ha).round() as usize
        } else {
            0
        };
        let mut rng = Rand::new(seed, Stream::Clutter.id(0));
        let at = (0..n).map(|_| terrain.crop_point(&mut rng)).collect();
        Clutter {
            at,
            chance,
            view_m2,
            ahead_m,
            radius_m,
        }
    }

    /// What a report says of it.
    pub(super) fn summary(&self) -> ClutterSummary {
        ClutterSummary {
            pieces: self.at.len(),
            chance_day_dusk_night: self.chance,
            view_m2: self.view_m2,
        }
    }

    /// The false positives of a frame from `cam` in light `l`: each piece
    /// in view and within reach taken for a deer with its chance.
    pub(super) fn detections(
        &self,
        m: &crate::scenario::SensingModel,
        cam: &Camera,
        l: Light,
        rng: &mut Rand,
        out: &mut Vec<guard_core::mission::Detection>,
    ) {
        if !self.at.is_empty() {
            let chance = self.chance[light_index(l)];
            sensing::clutter_detections(m, cam, l, &self.at, chance, rng, out);
        }
    }

    /// The seconds from now until a drone at ground point `p` moving at
    /// `v` (m/s) heading along `dir` for `span_s` first has a piece near
    /// its view; `None` if none comes near within the span.
    fn first_near(&self, p: DVec2, dir: DVec2, v: DVec2, span_s: f64) -> Option<f64> {
        let c0 = p + dir * self.ahead_m;
        let r2 = self.radius_m * self.radius_m;
        let vv = v.length_squared();
        let mut first: Option<f64> = None;
        for o in &self.at {
            let a = c0 - *o;
            let c = a.length_squared() - r2;
            let t = if c <= 0.0 {
                0.0
            } else if vv <= 1e-12 {
                continue;
            } else {
                let b = a.dot(v);
                let disc = b * b - vv * c;
                if b >= 0.0 || disc < 0.0 {
                    continue; // moving away, or passing wide
                }
                (-b - disc.sqrt()) / vv
            };
            if t <= span_s && first.is_none_or(|f| t < f) {
                first = Some(t);
            }
        }
        first
    }

    /// Whether a piece is near the view of a drone at `p` heading `dir`.
    fn near(&self, p: DVec2, dir: DVec2) -> bool {
        let c = p + dir * self.ahead_m;
        let r2 = self.radius_m * self.radius_m;
        self.at.iter().any(|o| o.distance_squared(c) <= r2)
    }
}

impl World<'_> {
    /// The drone's heading as its camera has it.
    fn heading(&self, d: usize) -> DVec2 {
        self.drones[d].last_dir.unwrap_or(DVec2::X)
    }

    /// Looks along drone `d`'s current motion, from now, for its next
    /// approach to clutter, and wakes it then. Called whenever the motion
    /// changes, the detector comes back, or its frames stop.
    pub(super) fn watch_clutter(&mut self, d: usize) {
        self.drones[d].clutter_gen += 1;
        if self.clutter.at.is_empty() {
            return;
        }
        let now = self.now;
        let p = self.position(d, now).truncate();
        let dir = self.heading(d);
        let (v, span_s) = match self.drones[d].motion {
            VMotion::Ground => return,
            VMotion::Cruise { from, to, t0, t1 } => {
                let leg_s = t1.since(t0).as_secs_f64().max(1e-6);
                (
                    (to - from).truncate() / leg_s,
                    t1.since(now).as_secs_f64().max(0.0),
                )
            }
            // Hovering or going straight up or down: what is near now
            // stays near until the motion changes.
            VMotion::Hover | VMotion::Vertical { .. } => (DVec2::ZERO, 0.0),
        };
        if let Some(t) = self.clutter.first_near(p, dir, v, span_s) {
            let g = self.drones[d].clutter_gen;
            self.push(now + Duration::from_secs_f64(t), Ev::ClutterNear(d, g));
        }
    }

    /// Drone `d` comes near clutter: its frames begin.
    pub(super) fn clutter_near(&mut self, d: usize, g: u32) {
        // A real detector in the loop sees rendered frames, with no clutter.
        if self.drones[d].clutter_gen != g
            || !self.detector_working(d)
            || self.camera_detector.is_some()
        {
            return;
        }
        self.drones[d].clutter_frames = true;
        self.start_sensing();
    }

    /// After drone `d`'s frame: whether it goes on drawing frames for the
    /// clutter (near its view, or within the tracker's window of the last
    /// false positive). When it stops, its next approach is looked for.
    pub(super) fn after_clutter_frame(&mut self, d: usize, seen: bool, now: Timestamp) {
        if !self.drones[d].clutter_frames {
            return;
        }
        let dr = &mut self.drones[d];
        dr.quiet_frames = if seen {
            0
        } else {
            dr.quiet_frames.saturating_add(1)
        };
        let window = self.sc.mission.tracker.window_frames;
        let p = self.position(d, now).truncate();
        if self.clutter.near(p, self.heading(d)) || self.drones[d].quiet_frames < window {
            return;
        }
        self.drones[d].clutter_frames = false;
        self.watch_clutter(d);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    /// A point of the ground's plane.
    fn ground(p: DVec2) -> DVec3 {
        DVec3::new(p.x, p.y, 0.0)
    }

    fn field(at: Vec<DVec2>) -> Clutter {
        Clutter {
            at,
            chance: [0.5; 3],
            view_m2: 100.0,
            ahead_m: 10.0,
            radius_m: 5.0,
        }
    }

    #[test]
    fn the_first_approach_is_where_the_view_first_reaches_a_piece() {
        let c = field(vec![DVec2::new(50.0, 0.0), DVec2::new(30.0, 0.0)]);
        // Heading east at 5 m/s from the origin: the view's circle (10 m
        // ahead, 5 m wide) reaches the piece at 30 m when the drone is at
        // 15 m, 3 s on.
        let t = c
            .first_near(DVec2::ZERO, DVec2::X, DVec2::new(5.0, 0.0), 60.0)
            .expect("near");
        assert!((t - 3.0).abs() < 1e-9, "{t}");
        // Not within a 2 s leg.
        assert!(
            c.first_near(DVec2::ZERO, DVec2::X, DVec2::new(5.0, 0.0), 2.0)
                .is_none()
        );
        // Flying away: never.
        assert!(
            c.first_near(DVec2::new(100.0, 0.0), DVec2::X, DVec2::new(5.0, 0.0), 60.0)
                .is_none()
        );
        // Passing 6 m to the side of the circle's line: never.
        let wide = field(vec![DVec2::new(30.0, 11.0)]);
        assert!(
            wide.first_near(DVec2::ZERO, DVec2::X, DVec2::new(5.0, 0.0), 60.0)
                .is_none()
        );
        // Hovering with a piece in view: now; without: never.
        assert_eq!(
            c.first_near(DVec2::new(22.0, 0.0), DVec2::X, DVec2::ZERO, 0.0),
            Some(0.0)
        );
        assert!(
            c.first_near(DVec2::ZERO, DVec2::X, DVec2::ZERO, 0.0)
                .is_none()
        );
        assert!(c.near(DVec2::new(22.0, 0.0), DVec2::X));
        assert!(!c.near(DVec2::new(22.0, 0.0), -DVec2::X));
    }

    #[test]
    fn the_circle_holds_every_piece_a_patrol_frame_can_see() {
        let sc = Scenario::default();
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../fixtures/farms/guard-paper.geojson"
        ))
        .expect("fixture");
        let farm = guard_core::farm::geojson::parse_farm(&text).expect("farm");
        let terrain = Terrain::new(&farm);
        let c = Clutter::new(&farm, &terrain, &sc, 1);
        assert!(!c.at.is_empty());
        // A camera heading north-east at the patrol's height: every piece
        // it projects into the image within reach lies in the circle.
        let yaw = 0.7_f64;
        let p = DVec2::new(80.0, 60.0);
        let cam = Camera::new(
            sc.mission.camera,
            &CameraPose {
                position_m: [p.x, p.y, sc.plan.altitude_m],
                yaw_rad: yaw,
                pitch_rad: sc.mission.camera_pitch_deg.to_radians(),
            },
        );
        let dir = DVec2::new(yaw.cos(), yaw.sin());
        let centre = p + dir * c.ahead_m;
        let reach = sensing::reach_m(&sc.sensing, Light::Night);
        let mut seen = 0;
        for i in -60..=60 {
            for j in -60..=60 {
                let q = p + DVec2::new(f64::from(i), f64::from(j));
                let Some((px, _)) = cam.project(ground(q)) else {
                    continue;
                };
                if cam.in_image(px) && ground(q).distance(cam.centre()) <= reach {
                    seen += 1;
                    assert!(
                        q.distance(centre) <= c.radius_m + 1.5,
                        "{q} is in view but {:.1} m from the circle's centre (radius {:.1})",
                        q.distance(centre),
                        c.radius_m
                    );
                }
            }
        }
        assert!(seen > 100, "{seen}");
    }
}
