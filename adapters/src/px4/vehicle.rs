//! The translation between the mission core's commands and inputs and PX4's
//! MAVLink, sans-IO: messages and the time in, messages and core inputs
//! out. It keeps our 1 Hz heartbeat, watches PX4's (a silence longer than
//! the timeout is `LinkLost`, the next heartbeat `LinkRestored`), waits for
//! every COMMAND_LONG's COMMAND_ACK with retries and a timeout, uploads the
//! geofence with the mission protocol before the first arming, streams
//! offboard position setpoints at 20 Hz (started before switching to
//! OFFBOARD, as PX4 requires), and reports a vehicle command as `Reached`
//! when PX4's telemetry shows it done, or `Rejected` with PX4's reason.
//! Decisions stay in the core: this module only carries them out.
//!
//! PX4 has the last word. Every change of PX4's mode or failsafe flag
//! (HEARTBEAT custom_mode and system_status CRITICAL) goes to the core as
//! `Input::Autopilot`, with the cause PX4's recent events and STATUSTEXT
//! name (and again when a cause is named after the change). The
//! adapter asks for OFFBOARD only with a grant, and a grant is used up by
//! the switch: one after each take-off and one for each `Engage`. So when
//! PX4 leaves OFFBOARD on its own, no later command of the core's can
//! switch it back; only the core's `Engage` can, once. `Release` stops the
//! setpoints and drops whatever was under way.
//!
//! With [`Precision`], a landing is flown by the core's landing controller
//! on the dock's tag: the caller feeds it tag fixes ([`Px4Vehicle::tag_fix`],
//! from a camera), the controller's setpoints go out as offboard
//! setpoints, the last metres as velocities towards what the camera sees,
//! and its touchdown is one NAV_LAND. PX4 SITL's truth
//! (HIL_STATE_QUATERNION) is kept for a simulated camera only
//! ([`Px4Vehicle::true_pose`]); nothing here flies by it.

use super::events::{self, Weight};
use glam::{DVec2, DVec3};
use guard_core::geo::{LatLon, LocalFrame};
use guard_core::landing::{
    LandingConfig, LandingController, ServoCommand, Step as LandingStep, TagFix, TagServo,
};
use guard_core::mission::{
    AutopilotMode, AutopilotStatus, BatteryStatus, Command, GpsStatus, Input, LandedState,
    TakeoverCause, Telemetry,
};
use guard_core::time::{Duration, Timestamp};
use mavlink::dialects::common::*;
use std::collections::VecDeque;

/// PX4's main modes (custom_mode bits 16..24).
pub mod px4_mode {
    /// AUTO (sub-modes in bits 24..32).
    pub const AUTO: u8 = 4;
    /// OFFBOARD.
    pub const OFFBOARD: u8 = 6;
    /// POSCTL.
    pub const POSCTL: u8 = 3;
    /// AUTO.TAKEOFF.
    pub const AUTO_TAKEOFF: u8 = 2;
    /// AUTO.LOITER.
    pub const AUTO_LOITER: u8 = 3;
    /// AUTO.RTL.
    pub const AUTO_RTL: u8 = 5;
    /// AUTO.LAND.
    pub const AUTO_LAND: u8 = 6;
}

/// A PX4 mode decoded from a heartbeat's custom_mode.
pub fn mode_name(custom_mode: u32) -> String {
    let main = ((custom_mode >> 16) & 0xFF) as u8;
    let sub = ((custom_mode >> 24) & 0xFF) as u8;
    match (main, sub) {
        (1, _) => "MANUAL".into(),
        (2, _) => "ALTCTL".into(),
        (3, _) => "POSCTL".into(),
        (4, 1) => "AUTO.READY".into(),
        (4, 2) => "AUTO.TAKEOFF".into(),
        (4, 3) => "AUTO.LOITER".into(),
        (4, 4) => "AUTO.MISSION".into(),
        (4, 5) => "AUTO.RTL".into(),
        (4, 6) => "AUTO.LAND".into(),
        (4, 9) => "AUTO.PRECLAND".into(),
        (5, _) => "ACRO".into(),
        (6, _) => "OFFBOARD".into(),
        (7, _) => "STABILIZED".into(),
        (9, _) => "TERMINATION".into(),
        (m, s) => format!("UNKNOWN({m}.{s})"),
    }
}

/// A PX4 mode in the core's terms.
pub fn autopilot_mode(custom_mode: u32) -> AutopilotMode {
    let main = ((custom_mode >> 16) & 0xFF) as u8;
    let sub = ((custom_mode >> 24) & 0xFF) as u8;
    match (main, sub) {
        (6, _) => AutopilotMode::Guided,
        (4, 2 | 10) => AutopilotMode::TakeOff,
        (4, 3 | 8) => AutopilotMode::Hold,
        (4, 5) => AutopilotMode::Return,
        (4, 6 | 9) => AutopilotMode::Land,
        (4, 4) => AutopilotMode::Mission,
        (1 | 2 | 3 | 5 | 7 | 8 | 10, _) => AutopilotMode::Manual,
        _ => AutopilotMode::Other,
    }
}

/// The takeover cause a PX4 STATUSTEXT names, if any.
pub fn cause_in_text(text: &str) -> Option<TakeoverCause> {
    let t = text.to_ascii_lowercase();
    let has = |w: &[&str]| w.iter().any(|k| t.contains(k));
    if has(&["geofence", "fence"]) {
        Some(TakeoverCause::Geofence)
    } else if has(&["battery"]) {
        Some(TakeoverCause::LowBattery)
    } else if has(&["pilot", "stick", "manual control", "rc override"]) {
        Some(TakeoverCause::Pilot)
    } else if has(&["offboard", "connection", "data link", "telemetry lost"]) {
        Some(TakeoverCause::LinkLoss)
    } else if has(&["gps", "position", "navigation", "estimat"]) {
        Some(TakeoverCause::PositionLoss)
    } else {
        None
    }
}

/// How the adapter talks to PX4.
#[derive(Debug, Clone)]
pub struct VehicleConfig {
    /// PX4's system id.
    pub target_system: u8,
    /// PX4's autopilot component id.
    pub target_component: u8,
    /// No PX4 heartbeat for this long is a lost link, seconds.
    pub heartbeat_timeout_s: f64,
    /// Wait this long for a COMMAND_ACK, seconds.
    pub ack_timeout_s: f64,
    /// Times a command is sent again after a timeout.
    pub retries: u32,
    /// Offboard setpoint rate, Hz (PX4 needs more than 2).
    pub setpoint_hz: f64,
    /// A GoTo is reached within this horizontal distance, metres.
    pub acceptance_m: f64,
    /// ... and this vertical one, metres.
    pub altitude_tolerance_m: f64,
    /// Land only once this close to the pad's centre, metres.
    pub pad_tolerance_m: f64,
    /// The drone's station (PX4's home), farm metres.
    pub station_m: DVec2,
    /// The farm's frame, for WGS84.
    pub frame: LocalFrame,
    /// Refuse to fly when PX4's home is farther than this from the station, metres.
    pub max_home_offset_m: f64,
    /// The geofence to upload before arming: the inclusion ring first,
    /// then exclusion rings, farm metres.
    pub fence_inclusion: Vec<DVec2>,
    /// Exclusion rings.
    pub fence_exclusions: Vec<Vec<DVec2>>,
    /// The tour to upload as a PX4 mission after the fence (take-off, the
    /// waypoints at `mission_altitude_m`, return), for flight without
    /// offboard; `None` uploads none.
    pub mission_tour: Option<Vec<DVec2>>,
    /// The tour's altitude above home, metres.
    pub mission_altitude_m: f64,
    /// Land on the dock's tag with the core's landing controller, fed by
    /// [`Px4Vehicle::tag_fix`]; `None` lands on GPS alone.
    pub precision: Option<Precision>,
    /// Ask PX4 SITL for the simulator's true pose (HIL_STATE_QUATERNION),
    /// for a simulated camera ([`Px4Vehicle::true_pose`]).
    pub ask_truth: bool,
}

/// Precision landing's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Precision {
    /// The controller's.
    pub landing: LandingConfig,
    /// The safe spot beside the dock, from the pad's centre, farm metres.
    pub divert_offset_m: DVec2,
    /// Each step of the servo said in the log (`landing trace ...`).
    pub trace: bool,
}

/// The simulator's true pose of the vehicle, for a simulated camera: never
/// for flying (a real vehicle has only its estimate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruePose {
    /// When it came.
    pub at: Timestamp,
    /// Farm metres; z above where the vehicle stood disarmed.
    pub position_m: DVec3,
    /// Heading, radians counter-clockwise from east.
    pub yaw_rad: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Task {
    Idle,
    /// Setpoints straight above, then arming (`armed` once PX4 accepted),
    /// then OFFBOARD, then climbing. Not PX4's own take-off mode
    /// (NAV_TAKEOFF): in it PX4 has no failsafe for a lost companion and,
    /// with the link gone, hovers until its battery failsafe; under
    /// OFFBOARD, `COM_OBL_RC_ACT` covers the climb as it covers the rest of
    /// the flight. The setpoints come first because PX4 disarmed in
    /// OFFBOARD (after a failsafe landing, or a touchdown under offboard
    /// control) refuses to arm without them.
    TakeOff {
        seq: u32,
        altitude_m: f64,
        armed: bool,
    },
    /// Offboard to a point.
    GoTo {
        seq: u32,
        target: DVec3,
    },
    /// Settling over the pad before landing.
    LandApproach {
        seq: u32,
    },
    /// Landing.
    Land {
        seq: u32,
    },
    /// Precision landing: the controller's setpoints, down to touchdown.
    LandPrecise {
        seq: u32,
    },
    /// The precision landing's last few decimetres: down under offboard
    /// control at the touchdown speed, the servo steering down to
    /// `TOUCHDOWN_STEER_M`, until PX4's land detector disarms (NAV_LAND if
    /// it has not by `until`). `hold`: the servo's correction when it
    /// began, flown once the camera is too close to the tag to steer.
    Touchdown {
        seq: u32,
        until: Timestamp,
        hold: DVec2,
    },
    /// Flying to the safe spot beside the dock, then landing there.
    LandBeside {
        seq: u32,
        spot: DVec3,
    },
    /// Taking control back: setpoints at the hold point, then OFFBOARD.
    Engage {
        seq: u32,
    },
    /// PX4's own return to launch.
    ReturnHome {
        seq: u32,
    },
}

impl Task {
    /// A landing under way, under the core's new number for it (the core
    /// repeats a landing it has not heard finish); `None` for other tasks.
    fn landing_renumbered(self, seq: u32) -> Option<Task> {
        Some(match self {
            Task::LandApproach { .. } => Task::LandApproach { seq },
            Task::LandPrecise { .. } => Task::LandPrecise { seq },
            Task::Touchdown { until, hold, .. } => Task::Touchdown { seq, until, hold },
            Task::LandBeside { spot, .. } => Task::LandBeside { seq, spot },
            Task::Land { .. } => Task::Land { seq },
            _ => return None,
        })
    }
}

#[derive(Debug, Clone)]
struct PendingCommand {
    cmd: COMMAND_LONG_DATA,
    sent_at: Timestamp,
    tries: u32,
    /// The core's command this serves, answered `Rejected` on failure.
    for_seq: Option<u32>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Upload {
    NotSent,
    Sending { sent_at: Timestamp, tries: u32 },
    Accepted,
    Refused,
}

/// The adapter's view of PX4.
pub struct Px4Vehicle {
    cfg: VehicleConfig,
    out: VecDeque<MavMessage>,
    inputs: VecDeque<Input>,
    log: VecDeque<String>,
    last_heartbeat: Option<Timestamp>,
    link_up: bool,
    next_heartbeat: Timestamp,
    next_setpoint: Timestamp,
    armed: bool,
    custom_mode: u32,
    landed: LandedState,
    position: Option<DVec3>,
    home: Option<LatLon>,
    task: Task,
    pending: Option<PendingCommand>,
    setpoint: Option<DVec3>,
    setpoints_sent: u32,
    fence: Upload,
    mission: Upload,
    intervals_requested: bool,
    yaw_rad: Option<f64>,
    battery_status_seen: bool,
    /// May ask PX4 for OFFBOARD (used up by the switch).
    offboard_grant: bool,
    /// PX4's failsafe flag (HEARTBEAT system_status CRITICAL or worse).
    failsafe: bool,
    /// The mode, failsafe flag, armed state and cause last reported to
    /// the core.
    reported: Option<(u32, bool, bool, Option<TakeoverCause>)>,
    /// PX4's recent words: STATUSTEXT and decoded events.
    texts: VecDeque<Said>,
    /// A STATUSTEXT being put together from its chunks: its id and text.
    chunks: Option<(u16, String)>,
    /// The precision landing under way.
    landing: Option<PreciseLanding>,
    /// The last landing ended on the safe spot beside the dock.
    beside_dock: bool,
    /// A velocity setpoint that replaces the position one, farm axes.
    velocity: Option<DVec3>,
    /// The simulator's truth, latest, and the ground's altitude under it.
    truth: Option<TruePose>,
    truth_ground_amsl_m: Option<f64>,
}

/// A precision landing under way: the core's controller and what feeds it.
#[derive(Debug, Clone)]
struct PreciseLanding {
    ctl: LandingController,
    /// When it started, and when the controller next steps (10 a second).
    start: Timestamp,
    next: Timestamp,
    /// The latest fix of the tag, and when its frame was taken.
    fix: Option<(Timestamp, TagFix)>,
    /// The visual servo, fed the camera's fixes and PX4's velocity
    /// estimate, on the landing's clock (seconds from `start`).
    servo: TagServo,
    /// Fixes used so far.
    fixes: u32,
}

/// Something PX4 said, and the cause it names.
#[derive(Debug, Clone)]
struct Said {
    at: Timestamp,
    text: String,
    cause: Option<TakeoverCause>,
    weight: Weight,
}

/// How long the offboard touchdown may take before PX4's own landing
/// (NAV_LAND) finishes it, s.
const TOUCHDOWN_TIMEOUT_S: f64 = 8.0;

/// In the touchdown, the servo steers down to this height above the tag
/// by the camera, m; below it, the vehicle meets the pad within a tenth of
/// a second.
const TOUCHDOWN_STEER_M: f64 = 0.1;

fn farm_to_ned(station: DVec2, p: DVec3) -> [f32; 3] {
    [
        (p.y - station.y) as f32,
        (p.x - station.x) as f32,
        (-p.z) as f32,
    ]
}

/// A farm velocity (east, north, up) as PX4's (north, east, down).
fn farm_velocity_to_ned(v: DVec3) -> [f32; 3] {
    [v.y as f32, v.x as f32, (-v.z) as f32]
}

fn ned_to_farm(station: DVec2, n: f32, e: f32, d: f32) -> DVec3 {
    DVec3::new(
        station.x + f64::from(e),
        station.y + f64::from(n),
        -f64::from(d),
    )
}

impl Px4Vehicle {
    /// A vehicle adapter; nothing is sent until time passes.
    pub fn new(cfg: VehicleConfig, now: Timestamp) -> Self {
        Px4Vehicle {
            cfg,
            out: VecDeque::new(),
            inputs: VecDeque::new(),
            log: VecDeque::new(),
            last_heartbeat: None,
            link_up: false,
            next_heartbeat: now,
            next_setpoint: now,
            armed: false,
            custom_mode: 0,
            landed: LandedState::OnGround,
            position: None,
            home: None,
            task: Task::Idle,
            pending: None,
            setpoint: None,
            setpoints_sent: 0,
            fence: Upload::NotSent,
            mission: Upload::NotSent,
            intervals_requested: false,
            yaw_rad: None,
            battery_status_seen: false,
            offboard_grant: false,
            failsafe: false,
            reported: None,
            texts: VecDeque::new(),
            chunks: None,
            landing: None,
            beside_dock: false,
            velocity: None,
            truth: None,
            truth_ground_amsl_m: None,
        }
    }

    /// Whether PX4's failsafe is active.
    pub fn failsafe(&self) -> bool {
        self.failsafe
    }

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

    /// Whether the last landing ended beside the dock, not on it.
    pub fn landed_beside_dock(&self) -> bool {
        self.beside_dock
    }

    /// PX4's heading estimate, radians counter-clockwise from east.
    pub fn yaw_estimate(&self) -> Option<f64> {
        self.yaw_rad
    }

    /// The simulator's true pose, when PX4 SITL sends it.
    pub fn true_pose(&self) -> Option<TruePose> {
        self.truth
    }

    /// The cause PX4's recent words name: the weightiest, then the latest.
    fn named_cause(&mut self, now: Timestamp) -> Option<TakeoverCause> {
        while self
            .texts
            .front()
            .is_some_and(|s| now.since(s.at) > Duration::from_secs(10))
        {
            self.texts.pop_front();
        }
        self.texts
            .iter()
            .enumerate()
            .filter_map(|(i, s)| s.cause.map(|c| ((s.weight, i), c)))
            .max_by_key(|(k, _)| *k)
            .map(|(_, c)| c)
    }

    /// Tells the core of PX4's mode and failsafe flag when they change, and
    /// again when PX4 names a cause it had not named when they did.
    fn report_autopilot(&mut self, now: Timestamp) {
        let cause = self.named_cause(now);
        let state = (self.custom_mode, self.failsafe, self.armed);
        if let Some((m, f, a, c)) = self.reported
            && (m, f, a) == state
            && (cause.is_none() || cause == c)
        {
            return;
        }
        self.reported = Some((state.0, state.1, state.2, cause));
        let mut detail = mode_name(self.custom_mode);
        if self.failsafe {
            detail.push_str(", failsafe");
        }
        for s in &self.texts {
            detail.push_str("; ");
            detail.push_str(&s.text);
        }
        self.inputs.push_back(Input::Autopilot(AutopilotStatus {
            mode: autopilot_mode(self.custom_mode),
            failsafe: self.failsafe,
            armed: self.armed,
            cause,
            detail,
        }));
    }

    /// Next message to send to PX4.
    pub fn poll_transmit(&mut self) -> Option<MavMessage> {
        self.out.pop_front()
    }

    /// Next input for the mission.
    pub fn poll_input(&mut self) -> Option<Input> {
        self.inputs.pop_front()
    }

    /// Next line for the decision log.
    pub fn poll_log(&mut self) -> Option<String> {
        self.log.pop_front()
    }

    /// Whether PX4 is heard.
    pub fn link_up(&self) -> bool {
        self.link_up
    }

    /// Whether the motors are armed.
    pub fn armed(&self) -> bool {
        self.armed
    }

    /// PX4's mode, decoded.
    pub fn mode(&self) -> String {
        mode_name(self.custom_mode)
    }

    /// Latest position, farm metres.
    pub fn position(&self) -> Option<DVec3> {
        self.position
    }

    /// Whether the geofence was accepted.
    pub fn fence_accepted(&self) -> bool {
        self.fence == Upload::Accepted
    }

    /// Whether the tour mission was accepted (when one is configured).
    pub fn mission_accepted(&self) -> bool {
        self.mission == Upload::Accepted
    }

    /// Distance from PX4's home to the station, metres, once known.
    pub fn home_offset_m(&self) -> Option<f64> {
        self.home
            .map(|h| self.cfg.frame.to_local(h).distance(self.cfg.station_m))
    }

    /// Keeps what PX4 said for naming a takeover's cause.
    fn heard(
        &mut self,
        now: Timestamp,
        text: String,
        cause: Option<TakeoverCause>,
        weight: Weight,
    ) {
        // PX4 repeats its health report: once is enough.
        self.texts.retain(|s| s.text != text);
        self.texts.push_back(Said {
            at: now,
            text,
            cause,
            weight,
        });
        while self.texts.len() > 8 {
            self.texts.pop_front();
        }
    }

    /// A STATUSTEXT's words, once all its chunks are in (PX4 splits texts
    /// longer than 50 bytes, with one id and numbered chunks; a chunk
    /// shorter than 50 bytes is the last).
    fn statustext(&mut self, t: &STATUSTEXT_DATA) -> Option<String> {
        let raw: &[u8] = &t.text[..];
        let n = raw.iter().position(|b| *b == 0).unwrap_or(raw.len());
        let part = String::from_utf8_lossy(&raw[..n]).to_string();
        let text = if t.id == 0 {
            self.chunks = None;
            part
        } else {
            let mut acc = match self.chunks.take() {
                Some((id, acc)) if id == t.id && t.chunk_seq > 0 => acc,
                _ => String::new(),
            };
            acc.push_str(&part);
            if n == raw.len() {
                self.chunks = Some((t.id, acc));
                return None;
            }
            acc
        };
        let text = text.trim().to_string();
        (!text.is_empty()).then_some(text)
    }

    fn say(&mut self, s: String) {
        self.log.push_back(s);
    }

    fn command(&mut self, now: Timestamp, command: MavCmd, params: [f32; 7], for_seq: Option<u32>) {
        let cmd = COMMAND_LONG_DATA {
            param1: params[0],
            param2: params[1],
            param3: params[2],
            param4: params[3],
            param5: params[4],
            param6: params[5],
            param7: params[6],
            command,
            target_system: self.cfg.target_system,
            target_component: self.cfg.target_component,
            confirmation: 0,
        };
        self.out.push_back(MavMessage::COMMAND_LONG(cmd.clone()));
        self.pending = Some(PendingCommand {
            cmd,
            sent_at: now,
            tries: 0,
            for_seq,
        });
    }

    fn reject(&mut self, seq: Option<u32>, reason: String) {
        self.say(format!("rejected: {reason}"));
        if let Some(seq) = seq {
            self.inputs.push_back(Input::Rejected { seq, reason });
        }
        self.task = Task::Idle;
    }

    /// PX4 refused a command (or never answered it). A take-off armed on
    /// the ground that PX4 would not let climb is disarmed: never left
    /// with its motors spinning until PX4's own pre-flight timeout.
    fn refused(&mut self, now: Timestamp, seq: Option<u32>, reason: String) {
        let armed_on_ground = matches!(self.task, Task::TakeOff { armed: true, .. })
            && self.landed == LandedState::OnGround;
        self.reject(seq, reason);
        if armed_on_ground {
            self.setpoint = None;
            self.say("take-off refused on the ground: disarming".into());
            self.command(
                now,
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                None,
            );
        }
    }

    fn request_intervals(&mut self, now: Timestamp) {
        // (message id, interval in microseconds): what the core needs.
        // LOCAL_POSITION_NED at 50 Hz where GUARD lands on the tag: the
        // servo fits PX4's velocity estimate against the rate of its
        // position over 0.3 s, and at 10 Hz that was three estimates, its
        // correction jumping by up to 2 m/s from one command to the next.
        let local_us = if self.cfg.precision.is_some() {
            20_000.0
        } else {
            100_000.0
        };
        for (id, us) in [
            (33u32, 100_000.0f32),
            (32, local_us),
            (30, 100_000.0),
            (245, 500_000.0),
            (147, 1_000_000.0),
            (24, 1_000_000.0),
            (1, 1_000_000.0),
            // HIL_STATE_QUATERNION, SITL's truth, only when asked for.
            (115, if self.cfg.ask_truth { 50_000.0 } else { -1.0 }),
        ] {
            if us < 0.0 {
                continue;
            }
            let cmd = COMMAND_LONG_DATA {
                param1: id as f32,
                param2: us,
                param3: 0.0,
                param4: 0.0,
                param5: 0.0,
                param6: 0.0,
                param7: 0.0,
                command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                target_system: self.cfg.target_system,
                target_component: self.cfg.target_component,
                confirmation: 0,
            };
            self.out.push_back(MavMessage::COMMAND_LONG(cmd));
        }
        let _ = now;
        self.intervals_requested = true;
    }

    #[allow(clippy::too_many_arguments)]
    fn item(
        &self,
        seq: usize,
        command: MavCmd,
        p: DVec2,
        z: f32,
        param1: f32,
        kind: MavMissionType,
    ) -> MISSION_ITEM_INT_DATA {
        let ll = self.cfg.frame.to_wgs84(p);
        let fence = kind == MavMissionType::MAV_MISSION_TYPE_FENCE;
        MISSION_ITEM_INT_DATA {
            param1,
            param2: 0.0,
            param3: 0.0,
            param4: if fence { 0.0 } else { f32::NAN },
            x: (ll.lat_deg * 1e7).round() as i32,
            y: (ll.lon_deg * 1e7).round() as i32,
            z,
            seq: seq as u16,
            command,
            target_system: self.cfg.target_system,
            target_component: self.cfg.target_component,
            frame: if fence {
                MavFrame::MAV_FRAME_GLOBAL
            } else {
                MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT
            },
            current: 0,
            autocontinue: u8::from(!fence),
            mission_type: kind,
        }
    }

    /// The items of an upload: the fence's vertices, or the tour.
    fn items(&self, kind: MavMissionType) -> Vec<MISSION_ITEM_INT_DATA> {
        let mut items = Vec::new();
        if kind == MavMissionType::MAV_MISSION_TYPE_FENCE {
            let mut rings = vec![(
                MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                &self.cfg.fence_inclusion,
            )];
            for r in &self.cfg.fence_exclusions {
                rings.push((MavCmd::MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, r));
            }
            for (command, ring) in rings {
                for p in ring.iter() {
                    items.push(self.item(items.len(), command, *p, 0.0, ring.len() as f32, kind));
                }
            }
        } else if let Some(tour) = &self.cfg.mission_tour {
            let alt = self.cfg.mission_altitude_m as f32;
            let st = self.cfg.station_m;
            items.push(self.item(0, MavCmd::MAV_CMD_NAV_TAKEOFF, st, alt, 0.0, kind));
            for p in tour {
                items.push(self.item(
                    items.len(),
                    MavCmd::MAV_CMD_NAV_WAYPOINT,
                    *p,
                    alt,
                    0.0,
                    kind,
                ));
            }
            items.push(self.item(
                items.len(),
                MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
                st,
                0.0,
                0.0,
                kind,
            ));
        }
        items
    }

    fn upload_mut(&mut self, kind: MavMissionType) -> &mut Upload {
        if kind == MavMissionType::MAV_MISSION_TYPE_FENCE {
            &mut self.fence
        } else {
            &mut self.mission
        }
    }

    fn upload_name(kind: MavMissionType) -> &'static str {
        if kind == MavMissionType::MAV_MISSION_TYPE_FENCE {
            "geofence"
        } else {
            "tour mission"
        }
    }

    fn send_count(&mut self, kind: MavMissionType, now: Timestamp, tries: u32) {
        let n = self.items(kind).len() as u16;
        self.out
            .push_back(MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
                count: n,
                target_system: self.cfg.target_system,
                target_component: self.cfg.target_component,
                mission_type: kind,
                opaque_id: 0,
            }));
        *self.upload_mut(kind) = Upload::Sending {
            sent_at: now,
            tries,
        };
    }

    fn start_setpoints(&mut self, target: DVec3) {
        self.setpoint = Some(target);
        self.velocity = None;
    }

    /// The setpoint under way: a velocity where one replaces the position,
    /// else the position.
    fn send_setpoint(&mut self) {
        use PositionTargetTypemask as M;
        let Some(sp) = self.setpoint else { return };
        let (pos, vel, free) = match self.velocity {
            Some(v) => (
                [0.0; 3],
                farm_velocity_to_ned(v),
                M::POSITION_TARGET_TYPEMASK_X_IGNORE
                    | M::POSITION_TARGET_TYPEMASK_Y_IGNORE
                    | M::POSITION_TARGET_TYPEMASK_Z_IGNORE,
            ),
            None => (
                farm_to_ned(self.cfg.station_m, sp),
                [0.0; 3],
                M::POSITION_TARGET_TYPEMASK_VX_IGNORE
                    | M::POSITION_TARGET_TYPEMASK_VY_IGNORE
                    | M::POSITION_TARGET_TYPEMASK_VZ_IGNORE,
            ),
        };
        let ignore = free
            | M::POSITION_TARGET_TYPEMASK_AX_IGNORE
            | M::POSITION_TARGET_TYPEMASK_AY_IGNORE
            | M::POSITION_TARGET_TYPEMASK_AZ_IGNORE
            | M::POSITION_TARGET_TYPEMASK_YAW_IGNORE
            | M::POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE;
        self.out
            .push_back(MavMessage::SET_POSITION_TARGET_LOCAL_NED(
                SET_POSITION_TARGET_LOCAL_NED_DATA {
                    time_boot_ms: 0,
                    x: pos[0],
                    y: pos[1],
                    z: pos[2],
                    vx: vel[0],
                    vy: vel[1],
                    vz: vel[2],
                    afx: 0.0,
                    afy: 0.0,
                    afz: 0.0,
                    yaw: 0.0,
                    yaw_rate: 0.0,
                    type_mask: ignore,
                    target_system: self.cfg.target_system,
                    target_component: self.cfg.target_component,
                    coordinate_frame: MavFrame::MAV_FRAME_LOCAL_NED,
                },
            ));
        self.setpoints_sent += 1;
    }

    fn in_offboard(&self) -> bool {
        ((self.custom_mode >> 16) & 0xFF) as u8 == px4_mode::OFFBOARD
    }

    /// A command from the mission.
    pub fn handle_command(&mut self, now: Timestamp, c: &Command) {
        match *c {
            Command::TakeOff { seq, altitude_m } => {
                if !self.link_up {
                    return self.reject(Some(seq), "no link to PX4".into());
                }
                if self.fence != Upload::Accepted {
                    return self.reject(Some(seq), "the geofence is not on the vehicle".into());
                }
                let Some(off) = self.home_offset_m() else {
                    return self.reject(Some(seq), "PX4's home position is not known yet".into());
                };
                if off > self.cfg.max_home_offset_m {
                    return self.reject(
                        Some(seq),
                        format!(
                            "PX4's home is {off:.1} m from the station (limit {:.1} m)",
                            self.cfg.max_home_offset_m
                        ),
                    );
                }
                let Some(p) = self.position else {
                    return self.reject(Some(seq), "no position from PX4".into());
                };
                self.task = Task::TakeOff {
                    seq,
                    altitude_m,
                    armed: false,
                };
                self.offboard_grant = true;
                // Arming and then OFFBOARD are sent from handle_timeout,
                // each once 10 setpoints went out.
                self.start_setpoints(DVec3::new(p.x, p.y, altitude_m));
                self.setpoints_sent = 0;
                self.say(format!(
                    "take off to {altitude_m:.1} m under OFFBOARD: setpoints, then arming"
                ));
            }
            Command::GoTo { seq, target_m, .. } => {
                if !self.in_offboard() && !self.offboard_grant {
                    return self.reject(
                        Some(seq),
                        format!(
                            "PX4 is in {} and GUARD takes it back only when the core engages",
                            self.mode()
                        ),
                    );
                }
                let target = DVec3::from_array(target_m);
                self.task = Task::GoTo { seq, target };
                self.start_setpoints(target);
                if !self.in_offboard() && self.pending.is_none() {
                    // PX4 takes OFFBOARD only with setpoints already flowing:
                    // the switch is sent from handle_timeout once 10 went out.
                    self.setpoints_sent = 0;
                }
            }
            Command::Hold { seq } => {
                if let Some(p) = self.position {
                    self.start_setpoints(p);
                }
                self.task = Task::Idle;
                self.inputs.push_back(Input::Reached { seq });
            }
            Command::Land { seq } => {
                // The core repeats a landing it has not heard finish; one
                // under way goes on under the new number (no second
                // settling, no second NAV_LAND).
                if let Some(task) = self.task.landing_renumbered(seq) {
                    self.task = task;
                    self.check_land_done();
                    return;
                }
                self.beside_dock = false;
                if let Some(pr) = self.cfg.precision {
                    let pad = self.cfg.station_m;
                    let spot = pad + pr.divert_offset_m;
                    self.landing = Some(PreciseLanding {
                        ctl: LandingController::new(pr.landing, pad.to_array(), spot.to_array()),
                        start: now,
                        next: now,
                        fix: None,
                        servo: TagServo::new(pr.landing.servo),
                        fixes: 0,
                    });
                    self.task = Task::LandPrecise { seq };
                    self.say("over the pad: precision landing on the dock's tag".into());
                    self.landing_step(now);
                    return;
                }
                // Settle over the pad first (the last leg's acceptance radius
                // may have left the drone a metre off), then land in place.
                let z = self.position.map_or(0.0, |p| p.z);
                let pad = DVec3::new(self.cfg.station_m.x, self.cfg.station_m.y, z);
                self.task = Task::LandApproach { seq };
                self.start_setpoints(pad);
                self.say("over the pad: settling before landing".into());
                self.check_progress(now);
            }
            Command::Deterrent { on } => {
                // The deterrent hangs on relay 0 (best effort, no answer awaited).
                let cmd = COMMAND_LONG_DATA {
                    param1: 0.0,
                    param2: if on { 1.0 } else { 0.0 },
                    param3: 0.0,
                    param4: 0.0,
                    param5: 0.0,
                    param6: 0.0,
                    param7: 0.0,
                    command: MavCmd::MAV_CMD_DO_SET_RELAY,
                    target_system: self.cfg.target_system,
                    target_component: self.cfg.target_component,
                    confirmation: 0,
                };
                self.out.push_back(MavMessage::COMMAND_LONG(cmd));
            }
            Command::Release => {
                self.task = Task::Idle;
                self.setpoint = None;
                self.landing = None;
                self.pending = None;
                self.offboard_grant = false;
                self.say(format!("released: PX4 has the vehicle ({})", self.mode()));
            }
            Command::Engage { seq } => {
                let Some(p) = self.position else {
                    return self.reject(Some(seq), "no position from PX4".into());
                };
                self.task = Task::Engage { seq };
                self.offboard_grant = true;
                self.start_setpoints(p);
                self.setpoints_sent = 0;
                self.say(format!(
                    "taking control back at ({:.1}, {:.1}, {:.1})",
                    p.x, p.y, p.z
                ));
            }
            Command::ReturnHome { seq } => {
                self.task = Task::ReturnHome { seq };
                self.setpoint = None;
                self.offboard_grant = false;
                self.say("asking PX4 to return home by itself".into());
                self.command(
                    now,
                    MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
                    [0.0; 7],
                    Some(seq),
                );
            }
            Command::StartCharge | Command::StopCharge | Command::Detector { .. } => {}
        }
    }

    /// The vehicle's heading from ATTITUDE, radians counter-clockwise from
    /// east (the farm's frame), once PX4 has sent one.
    pub fn yaw_rad(&self) -> Option<f64> {
        self.yaw_rad
    }

    /// A message from PX4.
    pub fn handle_message(&mut self, now: Timestamp, sys: u32, m: &MavMessage) {
        if sys != u32::from(self.cfg.target_system) {
            return;
        }
        match m {
            MavMessage::HEARTBEAT(h) => {
                if h.autopilot == MavAutopilot::MAV_AUTOPILOT_INVALID {
                    return;
                }
                self.last_heartbeat = Some(now);
                let restored = !self.link_up;
                if !self.link_up {
                    self.link_up = true;
                    self.say(format!("PX4 heard, mode {}", mode_name(h.custom_mode)));
                    if !self.intervals_requested {
                        self.request_intervals(now);
                    }
                    if self.fence == Upload::NotSent {
                        self.send_count(MavMissionType::MAV_MISSION_TYPE_FENCE, now, 0);
                    }
                }
                let armed = h
                    .base_mode
                    .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
                if h.custom_mode != self.custom_mode {
                    self.say(format!("mode {}", mode_name(h.custom_mode)));
                }
                let failsafe = matches!(
                    h.system_status,
                    MavState::MAV_STATE_CRITICAL
                        | MavState::MAV_STATE_EMERGENCY
                        | MavState::MAV_STATE_FLIGHT_TERMINATION
                );
                if failsafe != self.failsafe {
                    self.say(if failsafe {
                        "PX4 failsafe active".into()
                    } else {
                        "PX4 failsafe cleared".into()
                    });
                }
                self.failsafe = failsafe;
                self.custom_mode = h.custom_mode;
                if self.in_offboard() {
                    // GUARD has control: the grant is used up, so once PX4
                    // leaves OFFBOARD nothing but the core's Engage asks again.
                    self.offboard_grant = false;
                    if let Task::Engage { seq } = self.task {
                        self.task = Task::Idle;
                        self.say("control is back (OFFBOARD)".into());
                        self.inputs.push_back(Input::Reached { seq });
                    }
                }
                if armed != self.armed {
                    self.armed = armed;
                    self.say(if armed {
                        "armed".into()
                    } else {
                        "disarmed".into()
                    });
                }
                // What PX4 did while GUARD could not hear it comes first.
                self.report_autopilot(now);
                if restored {
                    self.inputs.push_back(Input::LinkRestored);
                }
                self.check_land_done();
            }
            MavMessage::COMMAND_ACK(a) => self.on_ack(now, a),
            MavMessage::STATUSTEXT(t) => {
                if let Some(text) = self.statustext(t) {
                    self.say(format!("PX4 says: {text}"));
                    let cause = cause_in_text(&text);
                    self.heard(now, text, cause, Weight::Text);
                }
            }
            MavMessage::EVENT(e) => {
                if let Some(e) = events::decode(e) {
                    self.say(format!("PX4 event: {}", e.text));
                    self.heard(now, e.text, e.cause, e.weight);
                    // A cause named after the mode changed still counts.
                    if self.reported.is_some() {
                        self.report_autopilot(now);
                    }
                }
            }
            MavMessage::LOCAL_POSITION_NED(p) => {
                let pos = ned_to_farm(self.cfg.station_m, p.x, p.y, p.z);
                self.position = Some(pos);
                if let Some(l) = &mut self.landing {
                    let v = DVec3::new(f64::from(p.vy), f64::from(p.vx), -f64::from(p.vz));
                    let heard_s = now.since(l.start).as_secs_f64();
                    // PX4's stamp for the estimate's rates (0: unstamped).
                    let stamp_s = match p.time_boot_ms {
                        0 => heard_s,
                        ms => f64::from(ms) / 1000.0,
                    };
                    l.servo.estimate_stamped(heard_s, stamp_s, pos, v);
                    if self.tracing_landing() {
                        let boot = p.time_boot_ms;
                        self.say(format!(
                            "landing estimate heard {heard_s:.4} stamp {boot} position {:.4} {:.4} velocity {:.4} {:.4}",
                            pos.x, pos.y, v.x, v.y
                        ));
                    }
                }
                self.inputs.push_back(Input::Telemetry(Telemetry {
                    position_m: pos.to_array(),
                    armed: self.armed,
                    landed: self.landed,
                }));
                self.check_progress(now);
            }
            MavMessage::GLOBAL_POSITION_INT(g)
                if !self.armed && self.landed == LandedState::OnGround =>
            {
                // On the pad, disarmed: this is PX4's home.
                self.home = Some(LatLon {
                    lat_deg: f64::from(g.lat) / 1e7,
                    lon_deg: f64::from(g.lon) / 1e7,
                });
            }
            MavMessage::EXTENDED_SYS_STATE(s) => {
                self.landed = match s.landed_state {
                    MavLandedState::MAV_LANDED_STATE_ON_GROUND => LandedState::OnGround,
                    _ => LandedState::InAir,
                };
                self.check_land_done();
            }
            MavMessage::HIL_STATE_QUATERNION(h) => self.on_truth(now, h),
            MavMessage::ATTITUDE(a) if a.yaw.is_finite() => {
                // PX4's yaw is clockwise from north (NED); the farm's is
                // counter-clockwise from east (ENU).
                self.yaw_rad = Some(std::f64::consts::FRAC_PI_2 - f64::from(a.yaw));
            }
            MavMessage::SYS_STATUS(st)
                if !self.battery_status_seen && st.battery_remaining >= 0 =>
            {
                // Only when PX4 sends no BATTERY_STATUS: the coarser summary.
                self.inputs.push_back(Input::Battery(BatteryStatus {
                    soc: f64::from(st.battery_remaining) / 100.0,
                    voltage_v: f64::from(st.voltage_battery) / 1000.0,
                    current_a: f64::from(st.current_battery) / 100.0,
                    temperature_c: 20.0,
                }));
            }
            MavMessage::BATTERY_STATUS(b) => {
                self.battery_status_seen = true;
                let cells: Vec<f64> = b
                    .voltages
                    .iter()
                    .filter(|v| **v != u16::MAX && **v != 0)
                    .map(|v| f64::from(*v) / 1000.0)
                    .collect();
                let soc = if b.battery_remaining >= 0 {
                    f64::from(b.battery_remaining) / 100.0
                } else {
                    return;
                };
                self.inputs.push_back(Input::Battery(BatteryStatus {
                    soc,
                    voltage_v: cells.iter().sum(),
                    current_a: f64::from(b.current_battery) / 100.0,
                    temperature_c: if b.temperature == i16::MAX {
                        20.0
                    } else {
                        f64::from(b.temperature) / 100.0
                    },
                }));
            }
            MavMessage::GPS_RAW_INT(g) => {
                let fix = matches!(
                    g.fix_type,
                    GpsFixType::GPS_FIX_TYPE_3D_FIX
                        | GpsFixType::GPS_FIX_TYPE_DGPS
                        | GpsFixType::GPS_FIX_TYPE_RTK_FLOAT
                        | GpsFixType::GPS_FIX_TYPE_RTK_FIXED
                );
                let eph_m = if g.eph == u16::MAX {
                    99.0
                } else {
                    f64::from(g.eph) / 100.0
                };
                self.inputs.push_back(Input::Gps(GpsStatus { fix, eph_m }));
            }
            MavMessage::MISSION_REQUEST_INT(r) => {
                let kind = r.mission_type;
                if let Some(item) = self.items(kind).get(usize::from(r.seq)).cloned() {
                    self.out.push_back(MavMessage::MISSION_ITEM_INT(item));
                    if let Upload::Sending { tries, .. } = *self.upload_mut(kind) {
                        *self.upload_mut(kind) = Upload::Sending {
                            sent_at: now,
                            tries,
                        };
                    }
                }
            }
            MavMessage::MISSION_ACK(a) => {
                let kind = a.mission_type;
                if !matches!(
                    kind,
                    MavMissionType::MAV_MISSION_TYPE_FENCE
                        | MavMissionType::MAV_MISSION_TYPE_MISSION
                ) || !matches!(*self.upload_mut(kind), Upload::Sending { .. })
                {
                    return;
                }
                let n = self.items(kind).len();
                if a.mavtype == MavMissionResult::MAV_MISSION_ACCEPTED {
                    *self.upload_mut(kind) = Upload::Accepted;
                    self.say(format!("{} accepted ({n} items)", Self::upload_name(kind)));
                    if kind == MavMissionType::MAV_MISSION_TYPE_FENCE
                        && self.cfg.mission_tour.is_some()
                        && self.mission == Upload::NotSent
                    {
                        self.send_count(MavMissionType::MAV_MISSION_TYPE_MISSION, now, 0);
                    }
                } else {
                    *self.upload_mut(kind) = Upload::Refused;
                    self.say(format!(
                        "{} refused: {:?}",
                        Self::upload_name(kind),
                        a.mavtype
                    ));
                }
            }
            _ => {}
        }
    }

    fn on_ack(&mut self, now: Timestamp, a: &COMMAND_ACK_DATA) {
        let Some(p) = &self.pending else { return };
        if a.command != p.cmd.command {
            return;
        }
        let for_seq = p.for_seq;
        if a.result == MavResult::MAV_RESULT_IN_PROGRESS {
            if let Some(p) = &mut self.pending {
                p.sent_at = now;
            }
            return;
        }
        let cmd = a.command;
        self.pending = None;
        if a.result != MavResult::MAV_RESULT_ACCEPTED {
            return self.refused(now, for_seq, format!("{cmd:?}: {:?}", a.result));
        }
        match (cmd, self.task) {
            (
                MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                Task::TakeOff {
                    seq, altitude_m, ..
                },
            ) => {
                self.task = Task::TakeOff {
                    seq,
                    altitude_m,
                    armed: true,
                };
                self.say("arming accepted".into());
            }
            (MavCmd::MAV_CMD_DO_SET_MODE, _) => {
                // Taken as done until the next heartbeat says otherwise; the
                // grant is used up once a heartbeat shows OFFBOARD.
                self.custom_mode = u32::from(px4_mode::OFFBOARD) << 16;
                self.say("OFFBOARD accepted".into());
            }
            (MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH, Task::ReturnHome { seq }) => {
                self.task = Task::Idle;
                self.say("PX4 returns home by itself".into());
                self.inputs.push_back(Input::Reached { seq });
            }
            _ => {}
        }
    }

    fn check_progress(&mut self, now: Timestamp) {
        let Some(p) = self.position else { return };
        match self.task {
            Task::LandApproach { seq }
                if p.truncate().distance(self.cfg.station_m) <= self.cfg.pad_tolerance_m =>
            {
                self.land_here(now, seq);
            }
            Task::LandBeside { seq, spot }
                if p.truncate().distance(spot.truncate()) <= self.cfg.pad_tolerance_m.max(0.3) =>
            {
                self.beside_dock = true;
                self.land_here(now, seq);
            }
            // Done once up, under GUARD's control (OFFBOARD).
            Task::TakeOff {
                seq, altitude_m, ..
            } if self.pending.is_none()
                && p.z >= altitude_m - self.cfg.altitude_tolerance_m
                && self.in_offboard() =>
            {
                self.task = Task::Idle;
                // Hold here under offboard control from now on.
                self.start_setpoints(p);
                self.inputs.push_back(Input::Reached { seq });
            }
            Task::GoTo { seq, target } => {
                let horiz = p.truncate().distance(target.truncate());
                if horiz <= self.cfg.acceptance_m
                    && (p.z - target.z).abs() <= self.cfg.altitude_tolerance_m
                {
                    self.task = Task::Idle;
                    self.inputs.push_back(Input::Reached { seq });
                }
            }
            _ => {}
        }
    }

    /// One step of the landing controller (10 a second).
    fn landing_step(&mut self, now: Timestamp) {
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
    fn on_truth(&mut self, now: Timestamp, h: &HIL_STATE_QUATERNION_DATA) {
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
    fn land_here(&mut self, now: Timestamp, seq: u32) {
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
    fn touchdown_step(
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
    fn tracing_landing(&self) -> bool {
        self.cfg.precision.is_some_and(|p| p.trace)
    }

    /// One step of the servo in the log, for tuning it from a flight:
    /// the landing's clock, the stage, where the vehicle is from the tag,
    /// the latest fix's age, the corrections and the command (farm axes).
    fn trace_servo(&mut self, t_s: f64, stage: &str, c: Option<ServoCommand>, fix_s: Option<f64>) {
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

    fn check_land_done(&mut self) {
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

    /// When [`Px4Vehicle::handle_timeout`] is next due.
    pub fn poll_timeout(&self) -> Timestamp {
        let mut t = self.next_heartbeat;
        if self.setpoint.is_some() {
            t = t.min(self.next_setpoint);
        }
        if let Some(l) = &self.landing {
            t = t.min(l.next);
        }
        if let Some(p) = &self.pending {
            t = t.min(p.sent_at + Duration::from_secs_f64(self.cfg.ack_timeout_s));
        }
        if let Some(h) = self.last_heartbeat
            && self.link_up
        {
            t = t.min(h + Duration::from_secs_f64(self.cfg.heartbeat_timeout_s));
        }
        for u in [self.fence, self.mission] {
            if let Upload::Sending { sent_at, .. } = u {
                t = t.min(sent_at + Duration::from_secs_f64(self.cfg.ack_timeout_s * 2.0));
            }
        }
        t
    }

    /// Time passed.
    pub fn handle_timeout(&mut self, now: Timestamp) {
        if now >= self.next_heartbeat {
            self.out.push_back(MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                custom_mode: 0,
                mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
                autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
                base_mode: MavModeFlag::empty(),
                system_status: MavState::MAV_STATE_ACTIVE,
                mavlink_version: 3,
            }));
            self.next_heartbeat = now + Duration::from_secs(1);
        }
        if let Some(h) = self.last_heartbeat
            && self.link_up
            && now.since(h) > Duration::from_secs_f64(self.cfg.heartbeat_timeout_s)
        {
            self.link_up = false;
            // GUARD cannot see: its setpoints stop, so that PX4's own
            // offboard-loss failsafe takes the vehicle (even when only PX4's
            // side of the link failed), and only the core's decision takes
            // it back.
            self.setpoint = None;
            self.offboard_grant = false;
            self.say(format!(
                "no heartbeat from PX4 for {:.1} s: setpoints stopped",
                self.cfg.heartbeat_timeout_s
            ));
            self.inputs.push_back(Input::LinkLost);
        }
        self.landing_step(now);
        if self.setpoint.is_some() && now >= self.next_setpoint {
            self.send_setpoint();
            self.next_setpoint = now + Duration::from_secs_f64(1.0 / self.cfg.setpoint_hz);
            if let Task::TakeOff {
                seq, armed: false, ..
            } = self.task
                && self.pending.is_none()
                && self.setpoints_sent >= 10
                && self.link_up
            {
                self.say("arming".into());
                self.command(
                    now,
                    MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                    [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                    Some(seq),
                );
            }
            let want_offboard = matches!(
                self.task,
                Task::TakeOff { armed: true, .. } | Task::GoTo { .. } | Task::Engage { .. }
            );
            if want_offboard
                && self.offboard_grant
                && !self.in_offboard()
                && self.pending.is_none()
                && self.setpoints_sent >= 10
                && self.link_up
            {
                self.say("switching to OFFBOARD".into());
                let seq = match self.task {
                    Task::TakeOff { seq, .. } | Task::GoTo { seq, .. } | Task::Engage { seq } => {
                        Some(seq)
                    }
                    _ => None,
                };
                self.command(
                    now,
                    MavCmd::MAV_CMD_DO_SET_MODE,
                    [1.0, f32::from(px4_mode::OFFBOARD), 0.0, 0.0, 0.0, 0.0, 0.0],
                    seq,
                );
            }
        }
        if let Some(p) = &self.pending
            && now.since(p.sent_at) >= Duration::from_secs_f64(self.cfg.ack_timeout_s)
        {
            if p.tries < self.cfg.retries {
                let mut p = p.clone();
                p.tries += 1;
                p.sent_at = now;
                p.cmd.confirmation = p.tries.min(255) as u8;
                self.out.push_back(MavMessage::COMMAND_LONG(p.cmd.clone()));
                self.pending = Some(p);
            } else {
                let (cmd, seq) = (p.cmd.command, p.for_seq);
                self.pending = None;
                self.refused(
                    now,
                    seq,
                    format!("{cmd:?}: no answer after {} tries", self.cfg.retries + 1),
                );
            }
        }
        for kind in [
            MavMissionType::MAV_MISSION_TYPE_FENCE,
            MavMissionType::MAV_MISSION_TYPE_MISSION,
        ] {
            if let Upload::Sending { sent_at, tries } = *self.upload_mut(kind)
                && now.since(sent_at) >= Duration::from_secs_f64(self.cfg.ack_timeout_s * 2.0)
            {
                if tries < self.cfg.retries {
                    self.send_count(kind, now, tries + 1);
                } else {
                    *self.upload_mut(kind) = Upload::Refused;
                    self.say(format!("{} upload: no answer", Self::upload_name(kind)));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> VehicleConfig {
        VehicleConfig {
            target_system: 1,
            target_component: 1,
            heartbeat_timeout_s: 3.0,
            ack_timeout_s: 1.0,
            retries: 2,
            setpoint_hz: 20.0,
            acceptance_m: 1.0,
            altitude_tolerance_m: 0.5,
            pad_tolerance_m: 0.1,
            station_m: DVec2::new(100.0, 50.0),
            frame: LocalFrame::new(LatLon {
                lat_deg: 44.9,
                lon_deg: -93.0,
            }),
            max_home_offset_m: 5.0,
            fence_inclusion: vec![
                DVec2::ZERO,
                DVec2::new(200.0, 0.0),
                DVec2::new(200.0, 150.0),
                DVec2::new(0.0, 150.0),
            ],
            fence_exclusions: vec![],
            mission_tour: Some(vec![DVec2::new(20.0, 20.0), DVec2::new(60.0, 20.0)]),
            mission_altitude_m: 15.0,
            precision: None,
            ask_truth: false,
        }
    }

    fn t(s: f64) -> Timestamp {
        Timestamp(1_000_000_000) + Duration::from_secs_f64(s)
    }

    fn heartbeat(custom_mode: u32, armed: bool) -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode,
            mavtype: MavType::MAV_TYPE_QUADROTOR,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            base_mode: if armed {
                MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
                    | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            } else {
                MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            },
            system_status: MavState::MAV_STATE_STANDBY,
            mavlink_version: 3,
        })
    }

    /// PX4 reports the vehicle 15 m up at (north, east) of its origin.
    fn at_15m(v: &mut Px4Vehicle, x: f32, y: f32) {
        v.handle_message(
            t(0.0),
            1,
            &MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                time_boot_ms: 0,
                x,
                y,
                z: -15.0,
                vx: 0.0,
                vy: 0.0,
                vz: 0.0,
            }),
        );
    }

    fn drain(v: &mut Px4Vehicle) -> (Vec<MavMessage>, Vec<Input>) {
        let mut m = Vec::new();
        while let Some(x) = v.poll_transmit() {
            m.push(x);
        }
        let mut i = Vec::new();
        while let Some(x) = v.poll_input() {
            i.push(x);
        }
        (m, i)
    }

    #[test]
    fn frames_relate_farm_and_ned_through_the_station() {
        let s = DVec2::new(100.0, 50.0);
        let p = DVec3::new(130.0, 90.0, 15.0);
        let ned = farm_to_ned(s, p);
        assert_eq!(ned, [40.0, 30.0, -15.0]);
        assert_eq!(ned_to_farm(s, ned[0], ned[1], ned[2]), p);
        assert_eq!(mode_name(6 << 16), "OFFBOARD");
        assert_eq!(mode_name((4 << 16) | (2 << 24)), "AUTO.TAKEOFF");
    }

    #[test]
    fn heartbeat_watchdog_fence_upload_and_a_refused_takeoff() {
        let mut v = Px4Vehicle::new(cfg(), t(0.0));
        v.handle_timeout(t(0.0));
        let (m, _) = drain(&mut v);
        assert!(matches!(m[0], MavMessage::HEARTBEAT(_)), "our heartbeat");
        v.handle_message(t(0.1), 1, &heartbeat(0, false));
        let (m, i) = drain(&mut v);
        // PX4's mode first, then the link.
        assert!(
            matches!(&i[..], [Input::Autopilot(_), Input::LinkRestored]),
            "{i:?}"
        );
        assert!(m.iter().any(|x| matches!(x, MavMessage::MISSION_COUNT(c) if c.count == 4 && c.mission_type == MavMissionType::MAV_MISSION_TYPE_FENCE)));
        // No fence on the vehicle yet: take-off refused.
        v.handle_command(
            t(0.2),
            &Command::TakeOff {
                seq: 7,
                altitude_m: 15.0,
            },
        );
        let (_, i) = drain(&mut v);
        assert!(matches!(&i[..], [Input::Rejected { seq: 7, .. }]));
        // PX4 asks for the four vertices and accepts.
        for k in 0..4 {
            v.handle_message(
                t(0.3),
                1,
                &MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                    seq: k,
                    target_system: 255,
                    target_component: 190,
                    mission_type: MavMissionType::MAV_MISSION_TYPE_FENCE,
                }),
            );
        }
        let (m, _) = drain(&mut v);
        assert_eq!(
            m.iter()
                .filter(|x| matches!(x, MavMessage::MISSION_ITEM_INT(_)))
                .count(),
            4
        );
        v.handle_message(
            t(0.4),
            1,
            &MavMessage::MISSION_ACK(MISSION_ACK_DATA {
                target_system: 255,
                target_component: 190,
                mavtype: MavMissionResult::MAV_MISSION_ACCEPTED,
                mission_type: MavMissionType::MAV_MISSION_TYPE_FENCE,
                opaque_id: 0,
            }),
        );
        assert!(v.fence_accepted());
        // Then the tour: take-off, two waypoints, return.
        let (m, _) = drain(&mut v);
        assert!(m.iter().any(|x| matches!(x, MavMessage::MISSION_COUNT(c) if c.count == 4 && c.mission_type == MavMissionType::MAV_MISSION_TYPE_MISSION)), "{m:?}");
        v.handle_message(
            t(0.45),
            1,
            &MavMessage::MISSION_REQUEST_INT(MISSION_REQUEST_INT_DATA {
                seq: 3,
                target_system: 255,
                target_component: 190,
                mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
            }),
        );
        let (m, _) = drain(&mut v);
        assert!(
            matches!(&m[..], [MavMessage::MISSION_ITEM_INT(i)] if i.command == MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH && i.seq == 3)
        );
        assert!(!v.mission_accepted());
        // PX4's home: on the station.
        let home = cfg().frame.to_wgs84(cfg().station_m);
        v.handle_message(
            t(0.45),
            1,
            &MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                time_boot_ms: 0,
                lat: (home.lat_deg * 1e7) as i32,
                lon: (home.lon_deg * 1e7) as i32,
                alt: 250_000,
                relative_alt: 0,
                vx: 0,
                vy: 0,
                vz: 0,
                hdg: 0,
            }),
        );
        assert!(v.home_offset_m().is_some_and(|d| d < 0.1));
        // Arming denied: the core hears `Rejected` with PX4's reason.
        v.handle_message(
            t(0.45),
            1,
            &MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA::default()),
        );
        v.handle_command(
            t(0.5),
            &Command::TakeOff {
                seq: 8,
                altitude_m: 15.0,
            },
        );
        for k in 0..12 {
            v.handle_timeout(t(0.5 + k as f64 * 0.05));
        }
        drain(&mut v);
        v.handle_message(
            t(1.1),
            1,
            &MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                command: MavCmd::MAV_CMD_COMPONENT_ARM_DISARM,
                result: MavResult::MAV_RESULT_DENIED,
                progress: 0,
                result_param2: 0,
                target_system: 255,
                target_component: 190,
            }),
        );
        let (_, i) = drain(&mut v);
        assert!(
            matches!(&i[..], [Input::Rejected { seq: 8, reason }] if reason.contains("DENIED")),
            "{i:?}"
        );
        // Silence: link lost after the timeout.
        v.handle_timeout(t(3.5));
        let (_, i) = drain(&mut v);
        assert!(i.contains(&Input::LinkLost));
    }

    fn ack(command: MavCmd, result: MavResult) -> MavMessage {
        MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command,
            result,
            ..Default::default()
        })
    }

    /// Disarmed on the pad, the fence on board, PX4's home on the station.
    fn on_the_pad() -> Px4Vehicle {
        let mut v = Px4Vehicle::new(cfg(), t(0.0));
        v.handle_message(t(0.0), 1, &heartbeat(0, false));
        v.fence = Upload::Accepted;
        v.home = Some(cfg().frame.to_wgs84(cfg().station_m));
        v.handle_message(
            t(0.0),
            1,
            &MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                x: 0.1,
                y: -0.2,
                ..Default::default()
            }),
        );
        drain(&mut v);
        v
    }

    /// On the pad, told to take off (seq 9, to 15 m), and what it sent in
    /// the next 0.55 s.
    fn taking_off() -> (Px4Vehicle, Vec<MavMessage>) {
        let mut v = on_the_pad();
        v.handle_command(
            t(0.1),
            &Command::TakeOff {
                seq: 9,
                altitude_m: 15.0,
            },
        );
        let mut sent = Vec::new();
        for k in 0..12 {
            v.handle_timeout(t(0.1 + k as f64 * 0.05));
            sent.extend(drain(&mut v).0);
        }
        (v, sent)
    }

    #[test]
    fn the_take_off_is_flown_under_offboard_so_a_lost_link_is_px4s_to_answer() {
        // Setpoints first (PX4 disarmed in OFFBOARD arms only with them).
        let (mut v, mut sent) = taking_off();
        let arm_at = sent.iter().position(|m| matches!(m, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_COMPONENT_ARM_DISARM));
        let setpoints_before = sent[..arm_at.expect("arming sent")]
            .iter()
            .filter(|m| matches!(m, MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)))
            .count();
        assert!(
            setpoints_before >= 10,
            "{setpoints_before} setpoints before arming"
        );
        assert_eq!(set_mode_requests(&sent), 0, "OFFBOARD only once armed");
        let arm = MavCmd::MAV_CMD_COMPONENT_ARM_DISARM;
        v.handle_message(t(0.7), 1, &ack(arm, MavResult::MAV_RESULT_ACCEPTED));
        for k in 0..10 {
            v.handle_timeout(t(0.75 + k as f64 * 0.05));
            sent.extend(drain(&mut v).0);
        }
        assert!(
            !sent.iter().any(|m| matches!(m, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_NAV_TAKEOFF)),
            "PX4's own take-off mode has no failsafe for a lost companion"
        );
        // Setpoints straight above where it stands, then the switch.
        let above = sent.iter().find_map(|m| match m {
            MavMessage::SET_POSITION_TARGET_LOCAL_NED(p) => Some((p.x, p.y, p.z)),
            _ => None,
        });
        assert_eq!(above, Some((0.1, -0.2, -15.0)));
        assert_eq!(set_mode_requests(&sent), 1, "{sent:?}");
        // PX4 takes OFFBOARD and climbs: the take-off is done once up.
        let offboard = u32::from(px4_mode::OFFBOARD) << 16;
        let set_mode = MavCmd::MAV_CMD_DO_SET_MODE;
        v.handle_message(t(1.3), 1, &ack(set_mode, MavResult::MAV_RESULT_ACCEPTED));
        v.handle_message(t(1.4), 1, &heartbeat(offboard, true));
        at_15m(&mut v, 0.1, -0.2);
        let (_, i) = drain(&mut v);
        assert!(i.contains(&Input::Reached { seq: 9 }), "{i:?}");
    }

    #[test]
    fn a_take_off_px4_will_not_let_climb_is_disarmed_on_the_ground() {
        let (mut v, mut sent) = taking_off();
        let arm = MavCmd::MAV_CMD_COMPONENT_ARM_DISARM;
        v.handle_message(t(0.7), 1, &ack(arm, MavResult::MAV_RESULT_ACCEPTED));
        for k in 0..4 {
            v.handle_timeout(t(0.75 + k as f64 * 0.05));
            sent.extend(drain(&mut v).0);
        }
        assert_eq!(set_mode_requests(&sent), 1);
        let set_mode = MavCmd::MAV_CMD_DO_SET_MODE;
        v.handle_message(
            t(1.0),
            1,
            &ack(set_mode, MavResult::MAV_RESULT_TEMPORARILY_REJECTED),
        );
        let (m, i) = drain(&mut v);
        assert!(matches!(&i[..], [Input::Rejected { seq: 9, .. }]), "{i:?}");
        assert!(
            m.iter().any(
                |x| matches!(x, MavMessage::COMMAND_LONG(c) if c.command == arm && c.param1 == 0.0)
            ),
            "no disarm: {m:?}"
        );
    }

    #[test]
    fn an_unanswered_command_is_retried_then_rejected() {
        let mut v = Px4Vehicle::new(cfg(), t(0.0));
        v.handle_message(t(0.0), 1, &heartbeat(0, true));
        // Over the pad (the station is PX4's origin), 15 m up.
        at_15m(&mut v, 0.02, -0.01);
        drain(&mut v);
        v.handle_command(t(0.0), &Command::Land { seq: 3 });
        let mut sent = 0;
        let mut rejected = false;
        for k in 1..8 {
            v.handle_message(t(k as f64 * 0.9), 1, &heartbeat(0, true));
            v.handle_timeout(t(k as f64 * 1.01));
            let (m, i) = drain(&mut v);
            sent += m.iter().filter(|x| matches!(x, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_NAV_LAND)).count();
            rejected |= i
                .iter()
                .any(|x| matches!(x, Input::Rejected { seq: 3, .. }));
        }
        assert_eq!(sent, 3, "the first send and two retries");
        assert!(rejected);
    }
    #[test]
    fn a_repeated_land_goes_on_with_the_landing_under_way() {
        let mut v = Px4Vehicle::new(cfg(), t(0.0));
        v.handle_message(t(0.0), 1, &heartbeat(0, true));
        at_15m(&mut v, 0.02, -0.01);
        drain(&mut v);
        v.handle_command(t(0.0), &Command::Land { seq: 3 });
        let lands = |m: &[MavMessage]| {
            m.iter()
                .filter(|x| matches!(x, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_NAV_LAND))
                .count()
        };
        let (m, _) = drain(&mut v);
        assert_eq!(lands(&m), 1);
        // PX4 acknowledges and lands; the core, not yet told, repeats.
        v.handle_message(
            t(0.2),
            1,
            &MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                command: MavCmd::MAV_CMD_NAV_LAND,
                result: MavResult::MAV_RESULT_ACCEPTED,
                ..Default::default()
            }),
        );
        v.handle_command(t(5.0), &Command::Land { seq: 4 });
        let (m, _) = drain(&mut v);
        assert_eq!(lands(&m), 0, "no second NAV_LAND");
        assert!(!v.poll_log().is_some_and(|l| l.contains("settling")));
        // On the ground and disarmed: the newer number is reached.
        v.handle_message(t(9.0), 1, &heartbeat(0, false));
        v.handle_message(
            t(9.0),
            1,
            &MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
                vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                landed_state: MavLandedState::MAV_LANDED_STATE_ON_GROUND,
            }),
        );
        let (_, i) = drain(&mut v);
        assert!(
            i.iter().any(|x| matches!(x, Input::Reached { seq: 4 })),
            "{i:?}"
        );
    }

    #[test]
    fn attitude_gives_the_heading_and_sys_status_the_battery_without_battery_status() {
        let mut v = Px4Vehicle::new(cfg(), t(0.0));
        v.handle_message(t(0.0), 1, &heartbeat(0, false));
        assert_eq!(v.yaw_rad(), None);
        // PX4 yaw 0 is north: pi/2 counter-clockwise from east.
        v.handle_message(
            t(0.1),
            1,
            &MavMessage::ATTITUDE(ATTITUDE_DATA {
                yaw: 0.0,
                ..Default::default()
            }),
        );
        assert!((v.yaw_rad().expect("yaw") - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        let _ = drain(&mut v);
        let sys = MavMessage::SYS_STATUS(SYS_STATUS_DATA {
            battery_remaining: 64,
            voltage_battery: 22_800,
            current_battery: 1_250,
            ..Default::default()
        });
        v.handle_message(t(0.2), 1, &sys);
        let (_, inputs) = drain(&mut v);
        assert!(
            inputs.iter().any(|i| matches!(i, Input::Battery(b) if (b.soc - 0.64).abs() < 1e-9 && (b.voltage_v - 22.8).abs() < 1e-9)),
            "{inputs:?}"
        );
        // Once BATTERY_STATUS is heard, SYS_STATUS no longer speaks for the pack.
        v.handle_message(
            t(0.3),
            1,
            &MavMessage::BATTERY_STATUS(BATTERY_STATUS_DATA {
                battery_remaining: 63,
                ..Default::default()
            }),
        );
        let _ = drain(&mut v);
        v.handle_message(t(0.4), 1, &sys);
        let (_, inputs) = drain(&mut v);
        assert!(
            !inputs.iter().any(|i| matches!(i, Input::Battery(_))),
            "{inputs:?}"
        );
    }

    fn heartbeat_in(custom_mode: u32, status: MavState) -> MavMessage {
        let MavMessage::HEARTBEAT(mut h) = heartbeat(custom_mode, true) else {
            unreachable!()
        };
        h.system_status = status;
        MavMessage::HEARTBEAT(h)
    }

    /// New mode-switch requests (a retransmission counts its confirmation up).
    fn set_mode_requests(m: &[MavMessage]) -> usize {
        m.iter()
            .filter(|x| matches!(x, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_DO_SET_MODE && c.confirmation == 0))
            .count()
    }

    fn statustext(text: &str) -> MavMessage {
        let mut t = STATUSTEXT_DATA::default();
        for (k, b) in text.bytes().take(50).enumerate() {
            t.text[k] = b;
        }
        t.severity = MavSeverity::MAV_SEVERITY_CRITICAL;
        MavMessage::STATUSTEXT(t)
    }

    /// A vehicle in OFFBOARD at 15 m, PX4 local north `n`, east `e`.
    fn flying(c: VehicleConfig, n: f32, e: f32) -> Px4Vehicle {
        let offboard = u32::from(px4_mode::OFFBOARD) << 16;
        let mut v = Px4Vehicle::new(c, t(0.0));
        v.handle_message(
            t(0.0),
            1,
            &heartbeat_in(offboard, MavState::MAV_STATE_ACTIVE),
        );
        v.handle_message(
            t(0.0),
            1,
            &MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
                vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                landed_state: MavLandedState::MAV_LANDED_STATE_IN_AIR,
            }),
        );
        at_15m(&mut v, n, e);
        drain(&mut v);
        v
    }

    fn event(name: &str, args: &[u8]) -> MavMessage {
        let mut e = EVENT_DATA {
            id: super::events::event_id(name),
            ..EVENT_DATA::default()
        };
        e.arguments[..args.len()].copy_from_slice(args);
        MavMessage::EVENT(e)
    }

    fn autopilot_inputs(v: &mut Px4Vehicle) -> Vec<AutopilotStatus> {
        drain(v)
            .1
            .into_iter()
            .filter_map(|i| match i {
                Input::Autopilot(a) => Some(a),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn px4s_events_name_the_cause_even_after_the_mode_change() {
        let hold = (4 << 16) | (3 << 24);
        let rtl = (4 << 16) | (5 << 24);
        let mut v = flying(cfg(), 20.0, 10.0);
        // A geofence breach: a generic failsafe into Hold, and the health
        // report naming the fence only after the heartbeat shows Hold.
        v.handle_message(
            t(1.0),
            1,
            &event("commander_failsafe_enter_generic", &[0, 0, 4, 3, 5]),
        );
        v.handle_message(t(1.1), 1, &heartbeat_in(hold, MavState::MAV_STATE_CRITICAL));
        let a = autopilot_inputs(&mut v);
        assert!(
            matches!(&a[..], [s] if s.mode == AutopilotMode::Hold && s.cause.is_none()
                && s.detail.contains("Failsafe activated: switching to Hold")),
            "{a:?}"
        );
        v.handle_message(
            t(1.3),
            1,
            &event("check_gf_violation_max_hor_dist", &[1, 0, 0, 0, 7]),
        );
        let a = autopilot_inputs(&mut v);
        assert!(
            matches!(&a[..], [s] if s.mode == AutopilotMode::Hold && s.cause == Some(TakeoverCause::Geofence)),
            "{a:?}"
        );
        // Said once: the same cause again reports nothing new.
        v.handle_message(
            t(1.5),
            1,
            &event("check_gf_violation_max_hor_dist", &[1, 0, 0, 0, 7]),
        );
        v.handle_message(t(1.6), 1, &heartbeat_in(hold, MavState::MAV_STATE_CRITICAL));
        assert!(autopilot_inputs(&mut v).is_empty());
        // A failsafe that names its cause outweighs a check: low battery
        // (reported at once, in Hold), then RTL.
        v.handle_message(
            t(2.0),
            1,
            &event("commander_failsafe_enter", &[0, 0, 4, 3, 6, 3]),
        );
        v.handle_message(t(2.1), 1, &heartbeat_in(rtl, MavState::MAV_STATE_CRITICAL));
        let a = autopilot_inputs(&mut v);
        assert!(
            matches!(&a[..], [h, s] if h.mode == AutopilotMode::Hold
                && h.cause == Some(TakeoverCause::LowBattery)
                && s.mode == AutopilotMode::Return
                && s.cause == Some(TakeoverCause::LowBattery)
                && s.detail.contains("Low battery level: switching to RTL")),
            "{a:?}"
        );
        // Events PX4 sends that name nothing change nothing.
        v.handle_message(t(2.5), 1, &event("commander_arming_check_summary", &[0; 8]));
        assert!(autopilot_inputs(&mut v).is_empty());
    }

    /// How a simulated precision landing ended.
    struct Landed {
        /// NAV_LANDs sent.
        lands: usize,
        /// Where the vehicle came down (or was when NAV_LAND went).
        at: DVec3,
        /// The core was told the landing is done.
        reached: bool,
        log: Vec<String>,
        /// The horizontal velocity commanded while the vehicle sat on the
        /// pad, before PX4 disarmed.
        on_pad: Vec<DVec2>,
    }

    /// A vehicle landed on a tag 0.3 m east of where its GPS puts the pad:
    /// it follows position setpoints at up to 1 m/s, and velocity setpoints
    /// in an estimate whose velocity is biased against the truth by a slow
    /// swing of `bias_mps` (as PX4 SITL's is), its position estimate the
    /// truth; on the ground, told to go down, it disarms a second later
    /// (PX4's land detector). `see(height)` says whether the camera finds
    /// the tag.
    fn precision_landing(see: impl Fn(f64) -> bool, bias_mps: f64) -> Landed {
        let mut c = cfg();
        c.precision = Some(Precision {
            landing: LandingConfig::default(),
            divert_offset_m: DVec2::new(3.0, 0.0),
            trace: false,
        });
        let tag = c.station_m + DVec2::new(0.3, 0.0);
        // Over the pad at 15 m (PX4 local: north 0, east 0).
        let mut v = flying(c, 0.0, 0.0);
        v.handle_command(t(0.0), &Command::Land { seq: 9 });
        let mut p = DVec3::new(100.0, 50.0, 15.0);
        let mut out = Landed {
            lands: 0,
            at: p,
            reached: false,
            log: Vec::new(),
            on_pad: Vec::new(),
        };
        let mut est_v = DVec3::ZERO;
        let mut pushing_since = None;
        for k in 1..4000 {
            let secs = f64::from(k) * 0.05;
            let now = t(secs);
            let bias = DVec3::new((secs / 1.3).sin(), (secs / 1.7).cos(), 0.0) * bias_mps;
            match (v.velocity, v.setpoint) {
                (Some(cmd), _) => {
                    est_v += (cmd - est_v) * 0.2;
                    let step = (est_v - bias) * 0.05;
                    // On the pad, it does not slide (SIH's ground holds it).
                    p += if p.z <= 0.0 {
                        DVec3::new(0.0, 0.0, step.z)
                    } else {
                        step
                    };
                }
                (None, Some(sp)) => {
                    let step = (sp - p).clamp_length_max(0.05);
                    p += step;
                    est_v = step / 0.05 + bias;
                }
                _ => est_v = bias,
            }
            p.z = p.z.max(0.0);
            let [n, e, dn] = farm_to_ned(DVec2::new(100.0, 50.0), p);
            let [vn, ve, vd] = farm_velocity_to_ned(est_v);
            v.handle_message(
                now,
                1,
                &MavMessage::LOCAL_POSITION_NED(LOCAL_POSITION_NED_DATA {
                    x: n,
                    y: e,
                    z: dn,
                    vx: vn,
                    vy: ve,
                    vz: vd,
                    ..Default::default()
                }),
            );
            // 0.1 s late, as a rendered frame's fix is.
            if v.wants_tag() && see(p.z) && k % 2 == 0 {
                let o = tag - p.truncate();
                v.tag_fix(
                    t(secs - 0.1),
                    TagFix {
                        offset_m: [o.x, o.y],
                        height_m: p.z,
                        age_s: 0.0,
                    },
                );
            }
            v.handle_timeout(now);
            if p.z <= 0.0
                && let Some(c) = v.velocity
            {
                out.on_pad.push(c.truncate());
            }
            let (msgs, inputs) = drain(&mut v);
            for m in msgs {
                if matches!(&m, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_NAV_LAND && c.confirmation == 0)
                {
                    out.lands += 1;
                    out.at = p;
                }
            }
            out.log.extend(std::iter::from_fn(|| v.poll_log()));
            if out.lands > 0 {
                break;
            }
            if inputs
                .iter()
                .any(|i| matches!(i, Input::Reached { seq: 9 }))
            {
                out.reached = true;
                break;
            }
            let pushing = p.z <= 0.0 && v.velocity.is_some_and(|c| c.z < -0.5);
            pushing_since = if pushing {
                pushing_since.or(Some(secs))
            } else {
                None
            };
            if pushing_since.is_some_and(|s0| secs - s0 >= 1.0) {
                out.at = p;
                v.handle_message(
                    now,
                    1,
                    &heartbeat(u32::from(px4_mode::OFFBOARD) << 16, false),
                );
                v.handle_message(
                    now,
                    1,
                    &MavMessage::EXTENDED_SYS_STATE(EXTENDED_SYS_STATE_DATA {
                        vtol_state: MavVtolState::MAV_VTOL_STATE_UNDEFINED,
                        landed_state: MavLandedState::MAV_LANDED_STATE_ON_GROUND,
                    }),
                );
            }
        }
        out
    }

    #[test]
    fn a_precision_landing_steers_onto_the_tag_and_touches_down_under_offboard() {
        for bias in [0.0, 0.4] {
            let l = precision_landing(|h| h < 4.0, bias);
            assert!(l.reached, "bias {bias}: {:?}", l.log);
            assert_eq!(l.lands, 0, "no NAV_LAND: {:?}", l.log);
            let tag = DVec2::new(100.3, 50.0);
            let off = l.at.truncate().distance(tag);
            assert!(
                off < 0.05,
                "bias {bias}: down {off:.3} m from the tag; {:?}",
                l.log
            );
            assert!(
                l.log.iter().any(|x| x.contains("touching down 0.0")),
                "{:?}",
                l.log
            );
        }
    }

    /// PX4's local position every 20 ms where GUARD lands on the tag (the
    /// servo's fits need the estimates), every 100 ms otherwise.
    #[test]
    fn the_local_position_comes_faster_for_a_precision_landing() {
        let interval = |precision: bool| {
            let mut c = cfg();
            if precision {
                c.precision = Some(Precision {
                    landing: LandingConfig::default(),
                    divert_offset_m: DVec2::new(3.0, 0.0),
                    trace: false,
                });
            }
            let mut v = Px4Vehicle::new(c, t(0.0));
            let offboard = u32::from(px4_mode::OFFBOARD) << 16;
            v.handle_message(
                t(0.0),
                1,
                &heartbeat_in(offboard, MavState::MAV_STATE_ACTIVE),
            );
            let asked: Vec<f32> = drain(&mut v)
                .0
                .iter()
                .filter_map(|m| match m {
                    MavMessage::COMMAND_LONG(c)
                        if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL
                            && c.param1 == 32.0 =>
                    {
                        Some(c.param2)
                    }
                    _ => None,
                })
                .collect();
            asked
        };
        assert_eq!(interval(true), vec![20_000.0]);
        assert_eq!(interval(false), vec![100_000.0]);
    }

    /// On the pad the servo no longer steers: the touchdown holds the
    /// correction it began with (the camera, too close to the tag, and
    /// PX4's estimate meeting the ground would make any command of it).
    #[test]
    fn on_the_pad_the_touchdown_holds_what_it_began_with() {
        let l = precision_landing(|h| h < 4.0, 0.4);
        assert!(l.reached, "{:?}", l.log);
        assert!(
            l.on_pad.len() >= 5,
            "{} commands on the pad",
            l.on_pad.len()
        );
        // The first may still be the servo's, from just above the pad.
        let held = l.on_pad[l.on_pad.len() - 1];
        for c in &l.on_pad[2..] {
            assert!((*c - held).length() < 1e-9, "{:?}", l.on_pad);
        }
    }

    #[test]
    fn a_tag_never_seen_ends_on_the_safe_spot_beside_the_dock() {
        let l = precision_landing(|_| false, 0.0);
        assert_eq!(l.lands, 1, "{:?}", l.log);
        assert!(
            l.at.truncate().distance(DVec2::new(103.0, 50.0)) < 0.31,
            "{:?}",
            l.at
        );
        assert!(
            l.log
                .iter()
                .any(|x| x.contains("safe spot beside the dock")),
            "{:?}",
            l.log
        );
        assert!(
            l.log.iter().filter(|x| x.contains("aborted")).count() >= 2,
            "{:?}",
            l.log
        );
    }

    #[test]
    fn long_statustexts_are_put_together_from_their_chunks() {
        let chunk = |id: u16, seq: u8, text: &str| {
            let MavMessage::STATUSTEXT(mut t) = statustext(text) else {
                unreachable!()
            };
            t.id = id;
            t.chunk_seq = seq;
            MavMessage::STATUSTEXT(t)
        };
        let mut v = Px4Vehicle::new(cfg(), t(0.0));
        drain(&mut v);
        let first = "Arming denied: Resolve system health failures firs";
        assert_eq!(first.len(), 50);
        v.handle_message(t(0.1), 1, &chunk(7, 0, first));
        v.handle_message(t(0.2), 1, &chunk(7, 1, "t"));
        let logs: Vec<String> = std::iter::from_fn(|| v.poll_log()).collect();
        assert!(
            logs.iter()
                .any(|l| l.contains("Arming denied: Resolve system health failures first")),
            "{logs:?}"
        );
        assert!(!logs.iter().any(|l| l.ends_with("firs")), "{logs:?}");
    }

    #[test]
    fn after_px4_takes_over_no_command_switches_it_back_until_the_core_engages() {
        let offboard = u32::from(px4_mode::OFFBOARD) << 16;
        let land = (4 << 16) | (6 << 24);
        let hold = (4 << 16) | (3 << 24);
        let mut v = flying(cfg(), 20.0, 10.0);
        // PX4's failsafe: "Failsafe activated", then AUTO.LAND, CRITICAL.
        v.handle_message(t(1.0), 1, &statustext("Failsafe activated"));
        v.handle_message(t(1.1), 1, &heartbeat_in(land, MavState::MAV_STATE_CRITICAL));
        let (_, i) = drain(&mut v);
        assert!(
            matches!(&i[..], [Input::Autopilot(a)] if a.mode == AutopilotMode::Land && a.failsafe && a.detail.contains("Failsafe activated")),
            "{i:?}"
        );
        assert!(v.failsafe());
        // A late GoTo of the core's (sent before it heard) is refused at
        // once, and nothing asks PX4 for OFFBOARD, however long it runs.
        v.handle_command(
            t(1.2),
            &Command::GoTo {
                seq: 5,
                target_m: [50.0, 50.0, 15.0],
                speed_mps: 5.0,
            },
        );
        let (_, i) = drain(&mut v);
        assert!(
            matches!(&i[..], [Input::Rejected { seq: 5, reason }] if reason.contains("AUTO.LAND")),
            "{i:?}"
        );
        v.handle_command(t(1.3), &Command::Release);
        let mut sent = Vec::new();
        for k in 0..100 {
            v.handle_timeout(t(1.3 + 0.05 * f64::from(k)));
            sent.extend(drain(&mut v).0);
        }
        assert_eq!(set_mode_requests(&sent), 0);
        assert!(
            !sent
                .iter()
                .any(|x| matches!(x, MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)))
        );
        // PX4 holds instead (say after a link loss): the core engages once.
        v.handle_message(t(7.0), 1, &heartbeat_in(hold, MavState::MAV_STATE_ACTIVE));
        let (_, i) = drain(&mut v);
        // (The link timed out meanwhile: PX4's mode comes before its return.)
        assert!(
            matches!(&i[..], [Input::Autopilot(a), Input::LinkRestored] if a.mode == AutopilotMode::Hold && !a.failsafe),
            "{i:?}"
        );
        v.handle_command(t(7.1), &Command::Engage { seq: 6 });
        let mut sent = Vec::new();
        for k in 0..40 {
            v.handle_timeout(t(7.1 + 0.05 * f64::from(k)));
            sent.extend(drain(&mut v).0);
        }
        assert_eq!(
            set_mode_requests(&sent),
            1,
            "one switch, after the setpoints"
        );
        let first_sp = sent
            .iter()
            .position(|x| matches!(x, MavMessage::SET_POSITION_TARGET_LOCAL_NED(_)));
        let switch = sent.iter().position(|x| matches!(x, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_DO_SET_MODE));
        assert!(first_sp < switch);
        // The hold point is where PX4 is (NED 20 N, 10 E, 15 up).
        if let Some(MavMessage::SET_POSITION_TARGET_LOCAL_NED(sp)) = sent.get(first_sp.unwrap_or(0))
        {
            assert_eq!((sp.x, sp.y, sp.z), (20.0, 10.0, -15.0));
        }
        v.handle_message(
            t(9.2),
            1,
            &MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                command: MavCmd::MAV_CMD_DO_SET_MODE,
                result: MavResult::MAV_RESULT_ACCEPTED,
                progress: 0,
                result_param2: 0,
                target_system: 255,
                target_component: 190,
            }),
        );
        v.handle_message(
            t(9.5),
            1,
            &heartbeat_in(offboard, MavState::MAV_STATE_ACTIVE),
        );
        let (_, i) = drain(&mut v);
        assert!(i.contains(&Input::Reached { seq: 6 }), "{i:?}");
        // PX4 leaves OFFBOARD again: the grant was used up.
        v.handle_message(
            t(10.0),
            1,
            &heartbeat_in(hold, MavState::MAV_STATE_CRITICAL),
        );
        v.handle_command(
            t(10.1),
            &Command::GoTo {
                seq: 7,
                target_m: [50.0, 50.0, 15.0],
                speed_mps: 5.0,
            },
        );
        let mut sent = Vec::new();
        for k in 0..60 {
            v.handle_timeout(t(10.1 + 0.05 * f64::from(k)));
            sent.extend(drain(&mut v).0);
        }
        assert_eq!(set_mode_requests(&sent), 0);
        // The core asks PX4 to return by itself: NAV_RETURN_TO_LAUNCH.
        v.handle_command(t(14.0), &Command::ReturnHome { seq: 8 });
        let (m, _) = drain(&mut v);
        assert!(m.iter().any(|x| matches!(x, MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH)));
        v.handle_message(
            t(14.2),
            1,
            &MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                command: MavCmd::MAV_CMD_NAV_RETURN_TO_LAUNCH,
                result: MavResult::MAV_RESULT_ACCEPTED,
                progress: 0,
                result_param2: 0,
                target_system: 255,
                target_component: 190,
            }),
        );
        let (_, i) = drain(&mut v);
        assert!(i.contains(&Input::Reached { seq: 8 }), "{i:?}");
    }

    #[test]
    fn px4_modes_and_texts_map_onto_the_cores_terms() {
        assert_eq!(autopilot_mode(6 << 16), AutopilotMode::Guided);
        assert_eq!(autopilot_mode((4 << 16) | (3 << 24)), AutopilotMode::Hold);
        assert_eq!(autopilot_mode((4 << 16) | (5 << 24)), AutopilotMode::Return);
        assert_eq!(autopilot_mode((4 << 16) | (6 << 24)), AutopilotMode::Land);
        assert_eq!(autopilot_mode(2 << 16), AutopilotMode::Manual);
        assert_eq!(autopilot_mode(3 << 16), AutopilotMode::Manual);
        assert_eq!(autopilot_mode(9 << 16), AutopilotMode::Other);
        assert_eq!(
            cause_in_text("Geofence violated"),
            Some(TakeoverCause::Geofence)
        );
        assert_eq!(
            cause_in_text("Low battery level! Return advised"),
            Some(TakeoverCause::LowBattery)
        );
        assert_eq!(
            cause_in_text("Pilot took over using sticks"),
            Some(TakeoverCause::Pilot)
        );
        assert_eq!(
            cause_in_text("No connection to the offboard"),
            Some(TakeoverCause::LinkLoss)
        );
        assert_eq!(
            cause_in_text("GPS signal lost"),
            Some(TakeoverCause::PositionLoss)
        );
        assert_eq!(cause_in_text("Failsafe activated"), None);
    }
}
