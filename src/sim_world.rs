//! A hardware-in-the-loop twin for flights against PX4 SITL (`guard fly
//! --sim-deer SEED`, the service's `[sim] deer_seed`): the twin's deer come
//! in at the twin's hours, graze, and flee from the vehicle as SIH truly
//! flies it; the patrol camera sees them, and the field's clutter, through
//! the scenario's sensing table from SIH's true pose. PX4 flies, GUARD's
//! core decides, the twin supplies the world. The world's night is the
//! twin's night of `date`, started when the flight starts.
//!
//! With a [`PatrolRenderer`] (`--sim-deer-render`), a frame with a deer in
//! view is drawn in pixels and run through the detector instead
//! ([`crate::sim_patrol`]); frames without one give the clutter's false
//! positives at once.
//!
//! Never for a real flight: nothing here flies anything, and the truth is
//! used for the world alone (the mission gets PX4's estimate).

use crate::sim_patrol::PatrolRenderer;
use anyhow::Result;
use guard_adapters::flight::{SimFrame, SimWorld};
use guard_adapters::px4::vehicle::TruePose;
use guard_core::camera::{Camera, CameraPose, Intrinsics};
use guard_core::farm::Farm;
use guard_core::time::{Date, Duration, Timestamp};
use guard_core::vision::Detection;
use guard_twin::{RunConfig, Scenario, World};

/// The twin's world, seen from PX4's vehicle.
pub struct TwinWorld<'a> {
    world: World<'a>,
    /// World time minus mission time, once the first look has set it.
    offset: Option<Duration>,
    /// The next patrol frame, mission time.
    next: Timestamp,
    period: Duration,
    camera: Intrinsics,
    pitch_rad: f64,
    /// Frames made, and those with deer or clutter in them.
    pub frames: (u64, u64),
    /// Draws the frames with deer in view, when given.
    renderer: Option<PatrolRenderer>,
    /// Frames drawn, those in which the detector found something, and the
    /// wall milliseconds they took in all.
    pub rendered: (u64, u64, f64),
}

impl<'a> TwinWorld<'a> {
    /// The world of `farm` under `sc` (its deer, sensing table, clutter)
    /// on the night of `date`, drawn with `seed`; the patrol camera is the
    /// scenario's mission camera.
    pub fn new(farm: &'a Farm, sc: &'a Scenario, seed: u64, date: Date) -> Result<TwinWorld<'a>> {
        let cfg = RunConfig {
            from: date,
            to: date,
            seed,
            with_drones: false,
            trace_night: None,
            keep_log: false,
            record_missions: false,
        };
        let mut world = World::without_drones(farm, sc, cfg).map_err(anyhow::Error::msg)?;
        // On to the night's dusk.
        let mut t = world.now();
        while world.patrol_window().is_none() {
            t = t + Duration::from_secs(600);
            if !world.run_until(t) {
                anyhow::bail!("the world of {date} has no night");
            }
        }
        Ok(TwinWorld {
            world,
            offset: None,
            next: Timestamp(i64::MIN),
            period: Duration::from_secs_f64(1.0 / sc.sensing.frame_hz),
            camera: sc.mission.camera,
            pitch_rad: sc.mission.camera_pitch_deg.to_radians(),
            frames: (0, 0),
            renderer: None,
            rendered: (0, 0, 0.0),
        })
    }

    /// Frames with deer in view drawn by `r` and run through its detector.
    pub fn with_renderer(mut self, r: PatrolRenderer) -> Self {
        self.renderer = Some(r);
        self
    }

    /// A frame made: counted, and given to the flight.
    fn made(&mut self, taken: Timestamp, detections: Vec<Detection>) -> SimFrame {
        self.frames.0 += 1;
        self.frames.1 += u64::from(!detections.is_empty());
        SimFrame { taken, detections }
    }

    /// The world so far: herds come in, herds scared off, deer-minutes in
    /// the field and the crop they ate (kg).
    pub fn summary(&self) -> (usize, u32, f64, f64) {
        let l = self.world.ledger();
        (
            self.world.herds_come_in(),
            self.world.scares(),
            l.deer_minutes,
            l.damage_kg,
        )
    }
}

impl SimWorld for TwinWorld<'_> {
    fn look(
        &mut self,
        now: Timestamp,
        truth: &TruePose,
        deterrent: bool,
    ) -> Option<Result<SimFrame, String>> {
        let offset = *self.offset.get_or_insert_with(|| {
            let dusk = self.world.patrol_window().map_or(now, |w| w.0);
            dusk.since(now)
        });
        let world_now = now + offset;
        if world_now > self.world.now() {
            self.world.run_until(world_now);
        }
        self.world.set_visitor(truth.position_m, deterrent);
        if let Some(r) = &mut self.renderer {
            match r.poll() {
                Some(Ok(f)) => {
                    self.rendered.0 += 1;
                    self.rendered.1 += u64::from(f.deer_boxes > 0);
                    self.rendered.2 += f.took_ms;
                    return Some(Ok(self.made(f.taken, f.detections)));
                }
                Some(Err(e)) => return Some(Err(e)),
                // The camera waits for the detector.
                None if r.busy() => return None,
                None => {}
            }
        }
        if now < self.next {
            return None;
        }
        self.next = now.max(self.next) + self.period;
        let pose = CameraPose {
            position_m: truth.position_m.to_array(),
            yaw_rad: truth.yaw_rad,
            pitch_rad: self.pitch_rad,
        };
        let cam = Camera::new(self.camera, &pose);
        let Some(r) = &mut self.renderer else {
            let detections = self.world.visitor_frame(&cam);
            return Some(Ok(self.made(now, detections)));
        };
        let view = self.world.visitor_view(&cam, pose)?;
        if r.worth_drawing(&view) {
            r.request(now, view);
            return None;
        }
        Some(Ok(self.made(now, view.clutter)))
    }
}
