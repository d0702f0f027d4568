//! A hardware-in-the-loop twin for flights against PX4 SITL (`guard fly
//! --sim-deer SEED`, the service's `[sim] deer_seed`): the twin's deer come
//! in at the twin's hours, graze, and flee from the vehicle as SIH truly
//! flies it; the patrol camera sees them, and the field's clutter, through
//! the scenario's sensing table from SIH's true pose. PX4 flies, GUARD's
//! core decides, the twin supplies the world. The world's night is the
//! twin's night of `date`, started when the flight starts.
//!
//! Never for a real flight: nothing here flies anything, and the truth is
//! used for the world alone (the mission gets PX4's estimate).

use anyhow::{Context, Result};
use guard_adapters::flight::SimWorld;
use guard_adapters::px4::vehicle::TruePose;
use guard_core::camera::{Camera, CameraPose, Intrinsics};
use guard_core::farm::Farm;
use guard_core::plan::solvers::SolverKind;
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
}

impl<'a> TwinWorld<'a> {
    /// The world of `farm` under `sc` (its deer, sensing table, clutter)
    /// on the night of `date`, drawn with `seed`; the patrol camera is the
    /// scenario's mission camera.
    pub fn new(farm: &'a Farm, sc: &'a Scenario, seed: u64, date: Date) -> Result<TwinWorld<'a>> {
        // The world flies no drone of its own: its plan is never flown,
        // so the quickest one does.
        let mut pc = sc.plan.clone();
        pc.solver = SolverKind::BackAndForth;
        let plan = guard_core::plan::plan(farm, &pc).context("planning the farm for the world")?;
        let cfg = RunConfig {
            from: date,
            to: date,
            seed,
            with_drones: false,
            trace_night: None,
            keep_log: false,
            record_missions: false,
        };
        let mut world = World::new(farm, &plan, sc, cfg).map_err(anyhow::Error::msg)?;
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
        })
    }

    /// Herds scared off so far.
    pub fn scares(&self) -> u32 {
        self.world.scares()
    }
}

impl SimWorld for TwinWorld<'_> {
    fn look(
        &mut self,
        now: Timestamp,
        truth: &TruePose,
        deterrent: bool,
    ) -> Option<Vec<Detection>> {
        let offset = *self.offset.get_or_insert_with(|| {
            let dusk = self.world.patrol_window().map_or(now, |w| w.0);
            dusk.since(now)
        });
        let world_now = now + offset;
        if world_now > self.world.now() {
            self.world.run_until(world_now);
        }
        self.world.set_visitor(truth.position_m, deterrent);
        if now < self.next {
            return None;
        }
        self.next = now.max(self.next) + self.period;
        let cam = Camera::new(
            self.camera,
            &CameraPose {
                position_m: truth.position_m.to_array(),
                yaw_rad: truth.yaw_rad,
                pitch_rad: self.pitch_rad,
            },
        );
        let detections = self.world.visitor_frame(&cam);
        self.frames.0 += 1;
        self.frames.1 += u64::from(!detections.is_empty());
        Some(detections)
    }
}
