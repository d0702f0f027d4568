//! The tag landing: tag fixes from the camera into the core's landing
//! controller, its setpoints and touchdown, the servo's trace, and SIH's
//! truth kept for a simulated camera. Nothing here flies by the truth.

use super::*;

impl Px4Vehicle {
    /// Whether a precision landing is under way and wants tag fixes.
    pub fn wants_tag(&self) -> bool {
        matches!(self.task, Task::LandPrecise { .. } | Task::Touchdown { .. })
    }

    /// A fix of the dock's tag from a frame taken at `taken`: where the tag
    /// is from the vehicle, farm metres.
    pub fn tag_fix(&mut self, taken: Timestamp, fix: TagFix) {
        if let Some(l) = &mut self.landing {
            l.fix = Some((taken, fix));
            let t = taken.since(l.start).as_secs_f64();
            l.servo
                .fix(t, DVec2::from_array(fix.offset_m), fix.height_m);
        }
    }

    /// One step of the landing controller (10 a second).
    pub(super) fn landing_step(&mut self, now: Timestamp) {
        let pr = self.cfg.precision.map(|p| p.landing).unwrap_or_default();
        if let Task::Touchdown { seq, until, hold } = self.task {
            self.touchdown_step(now, seq, until, hold, &pr);
            return;
        }
        let (Task::LandPrecise { seq }, Some(p)) = (self.task, self.position) else {
            return;
        };
        let Some(l) = self.landing.as_mut().filter(|l| now >= l.next) else {
            return;
        };
        l.next = now + Duration::from_secs_f64(0.1);
        // Each fix once, as its frame saw it, with the frame's age (the
        // controller places it with the estimate of that moment); one from
        // a frame too old says where the tag was, not where it is.
        let fix = l
            .fix
            .take()
            .filter(|(at, _)| now.since(*at).as_secs_f64() <= pr.lost_hold_s / 2.0)
            .map(|(at, f)| TagFix {
                age_s: now.since(at).as_secs_f64(),
                ..f
            });
        l.fixes += u32::from(fix.is_some());
        let fixes = l.fixes;
        let t_s = now.since(l.start).as_secs_f64();
        let step = l.ctl.step(t_s, p.to_array(), fix);
        let attempts = l.ctl.attempt();
        l.servo.stretch_to(l.ctl.cadence_stretch());
        let servo = l
            .servo
            .command(t_s, l.ctl.height_setpoint(), pr.descend_mps);
        let latest_fix = l.servo.latest_fix_s();
        if self.tracing_landing() {
            self.trace_servo(t_s, "descend", servo, latest_fix);
        }
        match step {
            LandingStep::Setpoint(q) => {
                let q = DVec3::from_array(q);
                self.start_setpoints(q);
                // Over the tag, steer on what the camera sees: the servo's
                // velocity (towards the tag, to the controller's height,
                // with PX4's velocity bias taken out), free of the position
                // estimate's wander.
                if let Some(c) = servo {
                    self.velocity = Some(c.velocity_mps);
                }
            }
            LandingStep::Touchdown(_) => {
                let by_camera = match (servo, latest_fix) {
                    (Some(c), _) => {
                        format!("{:.2} m from the tag", c.from_tag_m.truncate().length())
                    }
                    (None, Some(f)) => format!("its last fix {:.2} s old", t_s - f),
                    (None, None) => "no fix".into(),
                };
                self.say(format!(
                    "precision landing: touching down {by_camera} by the camera after {t_s:.1} s ({fixes} fixes)"
                ));
                // Down from the next step (a tenth of a second).
                self.task = Task::Touchdown {
                    seq,
                    until: now + Duration::from_secs_f64(TOUCHDOWN_TIMEOUT_S),
                    hold: servo.map_or(DVec2::ZERO, |c| c.correction_mps.truncate()),
                };
            }
            LandingStep::Abort { attempt, reason } => {
                self.say(format!(
                    "precision landing: attempt {attempt} aborted ({reason:?}) after {fixes} fixes: climbing to try again"
                ));
            }
            LandingStep::Divert(q) => {
                let spot = DVec3::new(q[0], q[1], pr.acquire_alt_m);
                self.say(format!(
                    "precision landing: the tag was not found in {attempts} attempts: landing on the safe spot beside the dock ({:.1}, {:.1})",
                    q[0],
                    q[1]
                ));
                self.landing = None;
                self.task = Task::LandBeside { seq, spot };
                self.start_setpoints(spot);
            }
        }
    }

    /// SITL's truth: WGS84 to farm metres, the quaternion (NED) to a heading.
    pub(super) fn on_truth(&mut self, now: Timestamp, h: &HIL_STATE_QUATERNION_DATA) {
        let [w, x, y, z] = h.attitude_quaternion.map(f64::from);
        let yaw_ned = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
        let amsl = f64::from(h.alt) / 1000.0;
        // The ground under the pad: the lowest the truth has been while the
        // vehicle stood disarmed (armed and landed state come late, so a
        // take-off may already have begun; it only ever reads higher).
        if !self.armed && self.landed == LandedState::OnGround {
            self.truth_ground_amsl_m = Some(self.truth_ground_amsl_m.map_or(amsl, |g| g.min(amsl)));
        }
        let Some(ground) = self.truth_ground_amsl_m else {
            return;
        };
        let xy = self.cfg.frame.to_local(LatLon {
            lat_deg: f64::from(h.lat) / 1e7,
            lon_deg: f64::from(h.lon) / 1e7,
        });
        if !(xy.is_finite() && yaw_ned.is_finite()) {
            return;
        }
        self.truth = Some(TruePose {
            at: now,
            position_m: DVec3::new(xy.x, xy.y, amsl - ground),
            yaw_rad: std::f64::consts::FRAC_PI_2 - yaw_ned,
        });
    }

    /// NAV_LAND where the vehicle is.
    pub(super) fn land_here(&mut self, now: Timestamp, seq: u32) {
        self.task = Task::Land { seq };
        self.setpoint = None;
        self.landing = None;
        self.say("landing".into());
        self.command(
            now,
            MavCmd::MAV_CMD_NAV_LAND,
            [0.0, 0.0, 0.0, f32::NAN, f32::NAN, f32::NAN, f32::NAN],
            Some(seq),
        );
    }

    /// The offboard touchdown: down at the touchdown speed, the servo
    /// steering while it has fresh fixes from above `TOUCHDOWN_STEER_M`
    /// and the correction it began with held after (the tag fills the view
    /// near the pad), until PX4's land detector disarms; PX4's own landing
    /// finishes it after `until`.
    pub(super) fn touchdown_step(
        &mut self,
        now: Timestamp,
        seq: u32,
        until: Timestamp,
        hold: DVec2,
        pr: &LandingConfig,
    ) {
        if now >= until {
            self.say("precision landing: PX4 has not landed it; NAV_LAND".into());
            self.land_here(now, seq);
            return;
        }
        let Some(l) = self.landing.as_mut().filter(|l| now >= l.next) else {
            return;
        };
        l.next = now + Duration::from_secs_f64(0.1);
        let t_s = now.since(l.start).as_secs_f64();
        let servo = l.servo.command(t_s, 0.0, pr.touchdown_mps);
        let latest_fix = l.servo.latest_fix_s();
        // The servo steers while it has a fresh fix from high enough; then
        // the correction it had when the drop began holds the vehicle's
        // true velocity near zero (its last command would: it may be any
        // swing, and its corrections read PX4's estimate as it meets the
        // ground); on the ground, nothing sideways.
        let xy = match servo {
            _ if self.landed == LandedState::OnGround => DVec2::ZERO,
            Some(c) if c.from_tag_m.z > TOUCHDOWN_STEER_M => c.velocity_mps.truncate(),
            _ => hold,
        };
        if self.tracing_landing() {
            self.trace_servo(t_s, "touchdown", servo, latest_fix);
        }
        if let Some(p) = self.position {
            self.start_setpoints(p);
        }
        self.velocity = Some(DVec3::new(xy.x, xy.y, -pr.touchdown_mps));
        self.check_land_done();
    }

    /// Whether the landing's steps go to the log (`Precision::trace`).
    pub(super) fn tracing_landing(&self) -> bool {
        self.cfg.precision.is_some_and(|p| p.trace)
    }

    /// One step of the servo in the log, for tuning it from a flight:
    /// the landing's clock, the stage, where the vehicle is from the tag,
    /// the latest fix's age, the corrections and the command (farm axes).
    pub(super) fn trace_servo(
        &mut self,
        t_s: f64,
        stage: &str,
        c: Option<ServoCommand>,
        fix_s: Option<f64>,
    ) {
        let age = fix_s.map_or("-".into(), |f| format!("{:.2}", t_s - f));
        let line = match c {
            Some(c) => format!(
                "landing trace t {t_s:.2} {stage} fix_age {age} from_tag {:.3} {:.3} {:.3} drift {:.3} {:.3} correction {:.3} {:.3} command {:.3} {:.3} {:.3}",
                c.from_tag_m.x,
                c.from_tag_m.y,
                c.from_tag_m.z,
                c.drift_mps.x,
                c.drift_mps.y,
                c.correction_mps.x,
                c.correction_mps.y,
                c.velocity_mps.x,
                c.velocity_mps.y,
                c.velocity_mps.z
            ),
            None => format!("landing trace t {t_s:.2} {stage} fix_age {age} no command"),
        };
        self.say(line);
    }

    pub(super) fn check_land_done(&mut self) {
        if let Task::Land { seq } | Task::Touchdown { seq, .. } = self.task
            && self.pending.is_none()
            && self.landed == LandedState::OnGround
            && !self.armed
        {
            self.task = Task::Idle;
            self.setpoint = None;
            self.landing = None;
            self.say("landed and disarmed".into());
            self.inputs.push_back(Input::Reached { seq });
        }
    }
}
