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
use timers::Timer;

mod autopilot;
mod commands;
mod link;
pub use link::companion_heartbeat;
mod offboard;
mod precision;
mod telemetry;
#[cfg(test)]
mod tests;
mod timers;
mod upload;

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

    /// When [`Px4Vehicle::handle_timeout`] is next due: the earliest
    /// [`Timer`] set (our heartbeat always is).
    pub fn poll_timeout(&self) -> Timestamp {
        Timer::ALL
            .into_iter()
            .filter_map(|timer| self.deadline(timer))
            .min()
            .unwrap_or(self.next_heartbeat)
    }

    /// Time passed: the timers due fire, in [`Timer::ALL`]'s order.
    pub fn handle_timeout(&mut self, now: Timestamp) {
        for timer in Timer::ALL {
            if self.expired(timer, now) {
                self.on_timer(timer, now);
            }
        }
    }
}
