//! The only types that cross the mission core's boundary: `Input` (what
//! happened, pushed in with its time), `Command` (what a vehicle, dock or
//! sensor should do) and `Event` (what an operator or a log wants to know).
//! Plain serde data; no behaviour lives here.

use crate::camera::CameraPose;
use crate::time::Timestamp;
pub use crate::vision::Detection;
use crate::vision::TrackId;
use serde::{Deserialize, Serialize};

/// Whether the vehicle is on the ground or flying.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LandedState {
    /// On the ground.
    OnGround,
    /// Flying.
    InAir,
}

/// Vehicle state from the flight controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Telemetry {
    /// Estimated position, local ENU metres (z above ground).
    pub position_m: [f64; 3],
    /// Whether the motors are armed.
    pub armed: bool,
    /// On the ground or in the air.
    pub landed: LandedState,
}

/// The flight pack as the flight controller reports it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BatteryStatus {
    /// State of charge of the weakest cell, 0..1.
    pub soc: f64,
    /// Pack voltage, volts.
    pub voltage_v: f64,
    /// Current drawn, amperes (negative while charging).
    pub current_a: f64,
    /// Pack temperature, degrees Celsius.
    pub temperature_c: f64,
}

/// What the GPS says of its own quality.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GpsStatus {
    /// A 3D fix (RTK or not).
    pub fix: bool,
    /// Horizontal position uncertainty, metres.
    pub eph_m: f64,
}

/// The detector's output for one camera frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frame {
    /// When the frame was exposed.
    pub taken_at: Timestamp,
    /// The camera's pose at that moment.
    pub camera: CameraPose,
    /// What was found (may be empty).
    pub detections: Vec<Detection>,
}

/// The charger's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChargerState {
    /// Not charging.
    Idle,
    /// Constant-current phase.
    ConstantCurrent,
    /// Constant-voltage phase (balancing).
    ConstantVoltage,
    /// Stopped by itself: the pack is too warm; it resumes when cool.
    PausedOverTemperature,
    /// The charge finished normally.
    Complete,
    /// The charger stopped with a fault.
    Fault,
}

/// What the dock controller reports.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DockStatus {
    /// The charging contacts touch the drone's pads.
    pub contacts_ok: bool,
    /// Measured contact resistance, milliohms (`None` without contact).
    pub contact_resistance_mohm: Option<f64>,
    /// Charger state.
    pub charger: ChargerState,
    /// Pack temperature at the dock's sensor, degrees Celsius.
    pub pack_temperature_c: f64,
    /// The pack's thermal fuse has opened: the pack must not be used.
    pub thermal_fuse_open: bool,
    /// Charge delivered in this session, ampere-hours.
    pub session_ah: f64,
}

/// The weather now.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Weather {
    /// Mean wind speed, metres per second.
    pub wind_mps: f64,
    /// Rain rate, millimetres per hour.
    pub rain_mm_h: f64,
}

/// The flight controller's mode, in GUARD's terms (the adapter maps its
/// autopilot's modes onto these).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AutopilotMode {
    /// Following GUARD's setpoints (PX4: OFFBOARD).
    Guided,
    /// Its own take-off (PX4: AUTO.TAKEOFF).
    TakeOff,
    /// Holding position on its own (PX4: AUTO.LOITER).
    Hold,
    /// Flying home on its own (PX4: AUTO.RTL).
    Return,
    /// Landing on its own (PX4: AUTO.LAND, AUTO.PRECLAND, descend).
    Land,
    /// Flying its uploaded mission (PX4: AUTO.MISSION).
    Mission,
    /// Flown by a pilot's sticks (PX4: MANUAL, ALTCTL, POSCTL, STABILIZED, ACRO).
    Manual,
    /// Anything else (PX4: AUTO.READY, termination, an unknown mode).
    Other,
}

/// Why the flight controller took the vehicle from GUARD, as far as what
/// it sends tells.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TakeoverCause {
    /// Position lost or too poor to fly on (GPS).
    PositionLoss,
    /// The battery failsafe.
    LowBattery,
    /// The geofence was breached or about to be.
    Geofence,
    /// GUARD's setpoints stopped reaching it (the companion link).
    LinkLoss,
    /// A pilot took over on the sticks.
    Pilot,
    /// Someone changed the mode from a ground station.
    Operator,
    /// It refused GUARD's control (the mode switch or every command).
    Refused,
    /// A failsafe whose cause it did not say.
    Failsafe,
}

/// What the flight controller is doing, sent whenever its mode or its
/// failsafe flag changes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AutopilotStatus {
    /// Its mode.
    pub mode: AutopilotMode,
    /// Its failsafe is active (PX4: HEARTBEAT system_status CRITICAL).
    pub failsafe: bool,
    /// The motors are armed (a disarmed vehicle's mode changes are no
    /// takeover).
    pub armed: bool,
    /// The cause its messages name (PX4: STATUSTEXT), if any.
    pub cause: Option<TakeoverCause>,
    /// Its own words: the mode's name and any recent text.
    pub detail: String,
}

/// Something that happened, pushed into the mission with its time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "input", rename_all = "snake_case")]
pub enum Input {
    /// The patrol window: from dusk to dawn.
    PatrolWindow {
        /// Start of patrol.
        dusk: Timestamp,
        /// Must be docked by then.
        dawn: Timestamp,
    },
    /// The places learned as clutter on earlier nights (a service keeps
    /// them from night to night), in place of the mission's own.
    KnownClutter {
        /// Every place, with its strikes.
        places: Vec<crate::vision::clutter_map::Place>,
    },
    /// Vehicle state.
    Telemetry(Telemetry),
    /// Pack state.
    Battery(BatteryStatus),
    /// GPS quality.
    Gps(GpsStatus),
    /// The detector's output for a frame.
    Frame(Frame),
    /// The detector is running (sent every few seconds with its frame count).
    DetectorAlive {
        /// Frames processed since start.
        frames: u64,
    },
    /// Dock and charger state.
    Dock(DockStatus),
    /// A vehicle command with this sequence number has been done (reached
    /// the point, reached take-off altitude, touched down).
    Reached {
        /// The command's sequence number.
        seq: u32,
    },
    /// A vehicle command was refused.
    Rejected {
        /// The command's sequence number.
        seq: u32,
        /// Why, in the vehicle's words.
        reason: String,
    },
    /// The link to the flight controller is down.
    LinkLost,
    /// The link is back.
    LinkRestored,
    /// Weather.
    Weather(Weather),
    /// The operator asks to stop flying (land at the dock and stay).
    OperatorStop,
    /// The operator allows flying again (and, for a drone that was put
    /// down away from the dock, says it is back on the pad); a paused
    /// patrol goes on.
    OperatorResume,
    /// The operator asks the drone to stop where it is and hover (it
    /// finishes the segment it is on). The safety rules still send it
    /// home (battery, weather, dawn, faults); deer are not chased until
    /// `OperatorResume`.
    OperatorPause,
    /// The flight controller's mode or failsafe changed.
    Autopilot(AutopilotStatus),
}

/// What the core wants done.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "command", rename_all = "snake_case")]
pub enum Command {
    /// Arm and climb vertically to `altitude_m` above the dock.
    TakeOff {
        /// Sequence number, answered by `Reached` or `Rejected`.
        seq: u32,
        /// Altitude above ground, metres.
        altitude_m: f64,
    },
    /// Fly straight to a point at a speed.
    GoTo {
        /// Sequence number.
        seq: u32,
        /// Target, local ENU metres.
        target_m: [f64; 3],
        /// Ground speed, metres per second.
        speed_mps: f64,
    },
    /// Stop and hover where you are.
    Hold {
        /// Sequence number.
        seq: u32,
    },
    /// Descend vertically and land on the pad below, then disarm.
    Land {
        /// Sequence number.
        seq: u32,
    },
    /// Switch the deterrent (lights and sound) on or off.
    Deterrent {
        /// On or off.
        on: bool,
    },
    /// Start charging.
    StartCharge,
    /// Stop charging.
    StopCharge,
    /// Switch the detector on or off.
    Detector {
        /// On or off.
        on: bool,
    },
    /// The flight controller has the vehicle: stop streaming setpoints,
    /// drop whatever vehicle command is under way, and never change its
    /// mode until `Engage` or `TakeOff`.
    Release,
    /// Take control back, holding where the vehicle is (PX4: setpoints at
    /// its position, then OFFBOARD once). Answered by `Reached` or
    /// `Rejected`.
    Engage {
        /// Sequence number.
        seq: u32,
    },
    /// Ask the flight controller to fly home and land by itself (PX4:
    /// NAV_RETURN_TO_LAUNCH). Answered by `Reached` once accepted.
    ReturnHome {
        /// Sequence number.
        seq: u32,
    },
}

impl Command {
    /// The sequence number of a vehicle command (one answered by `Reached`
    /// or `Rejected`); `None` for the others.
    pub fn vehicle_seq(&self) -> Option<u32> {
        match self {
            Command::TakeOff { seq, .. }
            | Command::GoTo { seq, .. }
            | Command::Hold { seq }
            | Command::Land { seq }
            | Command::Engage { seq }
            | Command::ReturnHome { seq } => Some(*seq),
            _ => None,
        }
    }
}

/// Why the drone is going home.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReturnReason {
    /// The energy left is what the way home needs plus the reserve.
    Battery,
    /// Wind or rain beyond the limits.
    Weather,
    /// Dawn is near.
    Dawn,
    /// GPS degraded for too long.
    Gps,
    /// The detector is silent: patrolling blind is pointless.
    Detector,
    /// The operator asked.
    Operator,
    /// The supervisor policy chose to (the rules allowed staying out).
    Policy,
    /// The vehicle refused commands.
    VehicleRefused,
    /// The flight controller took over, and gave the vehicle back.
    Takeover,
}

/// Why a confirmed deer is not answered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Declined {
    /// Already deterring another herd.
    Busy,
    /// Going home for this reason.
    Returning(ReturnReason),
    /// Not enough energy to fly there and back with the reserve.
    Energy,
    /// The herd is in another drone's sub-area.
    OtherDrone,
    /// The operator paused the patrol.
    Paused,
    /// The policy chose not to.
    Policy,
    /// Confirmed at a place learned as clutter: deterrence flights have
    /// found nothing there before.
    KnownClutter,
}

/// A fault the core noticed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fault {
    /// The flight controller link is down.
    LinkLost,
    /// GPS fix lost or too uncertain.
    GpsDegraded,
    /// No word from the detector.
    DetectorSilent,
    /// The dock's contacts did not make after landing.
    DockContact,
    /// The charger reported a fault.
    Charger,
    /// The pack got too warm while charging.
    OverTemperature,
    /// The pack's thermal fuse is open.
    ThermalFuse,
    /// The vehicle refused a command.
    CommandRejected,
    /// The flight controller took the vehicle from GUARD.
    Takeover,
}

/// GUARD's answer when the flight controller takes the vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TakeoverAnswer {
    /// Hands off: GUARD sends nothing and lets it finish.
    Yield,
    /// Hands off for now; GUARD takes control back once when the cause has
    /// cleared and the vehicle is only holding.
    ReengageOnce,
    /// Hands off; GUARD asks it to fly home by itself if it keeps holding.
    AskReturn,
}

/// How a deterrence flight ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DeterOutcome {
    /// The herd left the field (or the drone's sub-area).
    DeerLeft,
    /// The herd was lost from view.
    Lost,
    /// The time limit was reached.
    TimeLimit,
    /// Interrupted to go home.
    Aborted,
}

/// What an operator or a log wants to know.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "snake_case")]
pub enum Event {
    /// Took off.
    TookOff {
        /// State of charge at take-off.
        soc: f64,
    },
    /// Not taking off.
    NoGo {
        /// Why.
        reason: String,
    },
    /// Free to take off, the policy chose to stay on the pad for now.
    PolicyWaits {
        /// Until it asks again, seconds.
        wait_s: f64,
    },
    /// A tour waypoint was reached.
    Waypoint {
        /// Index in the tour.
        index: usize,
    },
    /// A whole lap of the tour was flown.
    LapComplete {
        /// Laps so far.
        laps: u64,
    },
    /// A deer track was confirmed.
    DeerConfirmed {
        /// Track.
        track: TrackId,
        /// Ground position, local metres.
        position_m: [f64; 2],
        /// Mean confidence of its detections.
        confidence: f64,
    },
    /// A confirmed deer is not answered.
    DeterrenceDeclined {
        /// Track.
        track: TrackId,
        /// Why.
        reason: Declined,
    },
    /// A deterrence flight began.
    DeterrenceStarted {
        /// Track.
        track: TrackId,
    },
    /// A deterrence flight ended.
    DeterrenceEnded {
        /// Track.
        track: TrackId,
        /// How.
        outcome: DeterOutcome,
        /// How long it lasted, seconds.
        duration_s: f64,
    },
    /// A deterrence flight found nothing at the place its track was
    /// confirmed at (the track never left it, and was lost once the drone
    /// came): a strike against the place.
    NothingThere {
        /// The place, local metres.
        position_m: [f64; 2],
        /// Its strikes so far.
        strikes: u32,
        /// Whether it is now known clutter, no longer chased.
        known: bool,
    },
    /// Going home.
    Returning {
        /// Why.
        reason: ReturnReason,
        /// Estimated energy of the way home, kJ.
        home_kj: f64,
        /// Energy left, kJ.
        energy_left_kj: f64,
    },
    /// Touched down on the pad.
    Landed {
        /// Attempt number, from 1.
        attempt: u32,
    },
    /// On the pad with the contacts made.
    Docked,
    /// Landing again after the contacts failed.
    LandingRetry {
        /// The next attempt's number.
        attempt: u32,
    },
    /// Gave up docking: on or beside the pad, disarmed, not charging (bad
    /// contacts after the last landing, or the hop back onto the pad refused).
    DockingAbandoned {
        /// Attempts made.
        attempts: u32,
    },
    /// Charging started.
    ChargeStarted {
        /// State of charge at the start.
        soc: f64,
    },
    /// The dock was asked to charge and is still idle on good contacts:
    /// it is asked again.
    ChargeNotStarted {
        /// Seconds since it was asked.
        waited_s: f64,
    },
    /// Charging finished normally.
    ChargeComplete {
        /// Charge put in, ampere-hours.
        ah: f64,
        /// Equivalent full cycles so far.
        cycles: f64,
    },
    /// A fault was noticed.
    Fault {
        /// Which.
        fault: Fault,
        /// Details.
        detail: String,
    },
    /// A fault cleared.
    Cleared {
        /// Which.
        fault: Fault,
    },
    /// Hovering in place until a fault clears.
    Holding {
        /// Why.
        fault: Fault,
    },
    /// The operator paused the patrol: the drone hovers where its segment
    /// ends.
    Paused,
    /// The operator resumed a paused patrol.
    Resumed,
    /// The flight controller took the vehicle from GUARD.
    Takeover {
        /// Why, as far as GUARD can tell.
        cause: TakeoverCause,
        /// The mode it went to.
        mode: AutopilotMode,
        /// What GUARD does about it.
        answer: TakeoverAnswer,
        /// The flight controller's own words.
        detail: String,
    },
    /// The flight controller named the cause of a takeover after GUARD had
    /// recorded it (PX4 sends its health report after the mode change).
    TakeoverNamed {
        /// The cause it named.
        cause: TakeoverCause,
        /// GUARD's answer now.
        answer: TakeoverAnswer,
        /// The flight controller's own words.
        detail: String,
    },
    /// The flight controller changed mode again while it had the vehicle.
    AutopilotMode {
        /// The new mode.
        mode: AutopilotMode,
        /// Its own words.
        detail: String,
    },
    /// GUARD has control again after a takeover (at most once a takeover).
    Reengaged {
        /// The takeover's cause.
        cause: TakeoverCause,
    },
    /// GUARD asked the flight controller to fly home by itself.
    AskedReturn {
        /// The takeover's cause.
        cause: TakeoverCause,
    },
    /// GUARD started and found the vehicle so (the start-up rules,
    /// [`super::startup`]); said again when a wait ends in another answer.
    Started {
        /// The state found.
        found: super::startup::Found,
        /// What GUARD does about it.
        answer: super::startup::StartAnswer,
        /// In words, with the flight controller's.
        detail: String,
    },
    /// The flight controller put the drone down away from the dock: it
    /// stays there, disarmed, until an operator brings it back.
    LandedAway {
        /// Where, local metres.
        position_m: [f64; 2],
        /// How far from the pad, metres.
        distance_m: f64,
    },
}
