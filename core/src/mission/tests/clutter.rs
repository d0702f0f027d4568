//! The clutter map on the bench: a place whose deterrence flights find
//! nothing, twice, is no longer chased; a deer walking off such a place is.

use super::*;
use crate::camera::CameraPose;
use crate::vision::Detection;

impl Bench {
    /// A frame from where the drone is, looking at `p` (ground, local m):
    /// a deer-sized box there when `seen`.
    fn frame_of(&self, p: DVec2, seen: bool) -> Input {
        let cfg = MissionConfig::default();
        let to = p - self.pos;
        let pose = CameraPose {
            position_m: [self.pos.x, self.pos.y, 15.0],
            yaw_rad: to.y.atan2(to.x),
            pitch_rad: cfg.camera_pitch_deg.to_radians(),
        };
        let cam = Camera::new(cfg.camera, &pose);
        let detections = if seen {
            let b = cam
                .box_of(glam::DVec3::new(p.x, p.y, 0.0), 1.6, 1.0)
                .expect("in front of the camera");
            vec![Detection {
                bbox_px: b,
                confidence: 0.6,
                class: 0,
            }]
        } else {
            vec![]
        };
        Input::Frame(Frame {
            taken_at: self.now,
            camera: pose,
            detections,
        })
    }

    /// Once patrolling (after a charge, if it went home): five frames a
    /// quarter of a second apart with `p` in them, seen from 15 m short of
    /// it, then 20 s of flying with empty frames.
    fn pass_over(&mut self, p: DVec2, walks_to: Option<DVec2>) {
        for _ in 0..1000 {
            if self.m.flight_status() == FlightStatus::Patrolling {
                break;
            }
            let t = self.now + Duration::from_secs(30);
            self.run(t);
        }
        assert_eq!(self.m.flight_status(), FlightStatus::Patrolling);
        // The bench's laps are quick and hungry: a pack with the energy
        // for a deterrence flight.
        self.soc = 0.9;
        self.input(Input::Battery(battery(0.9)));
        self.pos = p - DVec2::new(15.0, 0.0);
        for k in 0..5 {
            let at = walks_to.map_or(p, |q| p + (q - p) * (f64::from(k) / 4.0));
            let f = self.frame_of(at, true);
            self.input(f);
            self.now = self.now + Duration::from_secs_f64(0.25);
        }
        let until = self.now + Duration::from_secs(20);
        while self.now < until {
            let t = self.now + Duration::from_secs(1);
            self.run(t);
            let f = self.frame_of(p, false);
            self.input(f);
        }
    }
}

#[test]
fn a_place_found_empty_twice_is_no_longer_chased() {
    let mut b = Bench::patrolling();
    let stump = DVec2::new(70.0, 40.0);
    let started = |e: &Event| matches!(e, Event::DeterrenceStarted { .. });
    for pass in 1..=2 {
        b.pass_over(stump, None);
        assert_eq!(b.count(started), pass, "{:#?}", b.log);
        let strikes: Vec<(u32, bool)> = b
            .log
            .iter()
            .filter_map(|e| match e {
                Event::NothingThere { strikes, known, .. } => Some((*strikes, *known)),
                _ => None,
            })
            .collect();
        assert_eq!(
            strikes.last(),
            Some(&(pass as u32, pass == 2)),
            "{strikes:?}"
        );
    }
    // The third time: confirmed, declined, not flown at.
    b.pass_over(stump + DVec2::new(1.0, 1.0), None);
    assert_eq!(b.count(started), 2);
    assert_eq!(
        b.count(|e| matches!(
            e,
            Event::DeterrenceDeclined {
                reason: Declined::KnownClutter,
                ..
            }
        )),
        1
    );
    assert_eq!(b.m.clutter_map().places().len(), 1);

    // A deer confirmed as it walks off the place is chased.
    b.pass_over(stump, Some(stump + DVec2::new(0.0, 12.0)));
    assert_eq!(b.count(started), 3, "{:#?}", b.log);
}

#[test]
fn with_the_map_off_every_confirmation_is_chased() {
    let mut cfg = MissionConfig::default();
    cfg.clutter_map.learn_after = 0;
    let mut b = Bench::with(cfg, 8 * 3600);
    b.run(b.now + Duration::from_secs(600));
    let stump = DVec2::new(70.0, 40.0);
    for _ in 0..3 {
        b.pass_over(stump, None);
    }
    assert_eq!(b.count(|e| matches!(e, Event::DeterrenceStarted { .. })), 3);
    assert_eq!(b.count(|e| matches!(e, Event::NothingThere { .. })), 0);
}

#[test]
fn a_bad_clutter_map_setting_is_named() {
    let mut cfg = MissionConfig::default();
    cfg.clutter_map.radius_m = 0.0;
    let e = Mission::new(&farm(), assignment(), cfg)
        .err()
        .expect("refused");
    assert!(e.to_string().contains("clutter_map.radius_m"), "{e}");
}

#[test]
fn places_learned_on_an_earlier_night_are_not_chased_tonight() {
    // Last night's map, handed over before the flight (the service's file).
    let mut last_night = Bench::patrolling();
    let stump = DVec2::new(70.0, 40.0);
    last_night.pass_over(stump, None);
    last_night.pass_over(stump, None);
    let places = last_night.m.clutter_map().places().to_vec();
    assert_eq!(places.len(), 1);
    assert_eq!(places[0].strikes, 2);

    let mut b = Bench::new();
    b.input(Input::KnownClutter { places });
    b.pass_over(stump, None);
    assert_eq!(b.count(|e| matches!(e, Event::DeterrenceStarted { .. })), 0);
    assert_eq!(
        b.count(|e| matches!(
            e,
            Event::DeterrenceDeclined {
                reason: Declined::KnownClutter,
                ..
            }
        )),
        1
    );
}
