//! The adapter's deadlines, in one place (after quinn-proto's `Timer`).
//!
//! Each [`Timer`] names one deadline and [`Px4Vehicle::deadline`] derives
//! it from the state: `poll_timeout` is their minimum and `handle_timeout`
//! fires the due ones in [`Timer::ALL`]'s order, each through the `impl`
//! block of its concern. Nothing here sends a message or decides.

use super::*;

/// One of the adapter's deadlines.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Timer {
    /// Our own heartbeat to PX4, once a second.
    Heartbeat,
    /// PX4's heartbeat has been silent for longer than
    /// `heartbeat_timeout_s`: the link is lost.
    LinkSilence,
    /// The precision landing's next step (10 a second), or the end of the
    /// offboard touchdown's time.
    Landing,
    /// The next offboard setpoint (`setpoint_hz`); arming and the switch
    /// to OFFBOARD go out after it.
    Setpoint,
    /// The COMMAND_ACK of the command in flight is overdue.
    CommandAck,
    /// The geofence upload's answer is overdue.
    FenceUpload,
    /// The mission upload's answer is overdue.
    MissionUpload,
}

impl Timer {
    /// Every timer, in the order `handle_timeout` fires them.
    pub(super) const ALL: [Timer; 7] = [
        Timer::Heartbeat,
        Timer::LinkSilence,
        Timer::Landing,
        Timer::Setpoint,
        Timer::CommandAck,
        Timer::FenceUpload,
        Timer::MissionUpload,
    ];
}

impl Px4Vehicle {
    /// When `timer` is due, if it is set in this state.
    pub(super) fn deadline(&self, timer: Timer) -> Option<Timestamp> {
        let secs = Duration::from_secs_f64;
        let upload = |u: Upload| match u {
            Upload::Sending { sent_at, .. } => Some(sent_at + secs(self.cfg.ack_timeout_s * 2.0)),
            _ => None,
        };
        match timer {
            Timer::Heartbeat => Some(self.next_heartbeat),
            // Lost once the silence is longer than the timeout: a
            // microsecond after it.
            Timer::LinkSilence => self
                .last_heartbeat
                .filter(|_| self.link_up)
                .map(|h| h + secs(self.cfg.heartbeat_timeout_s) + Duration(1)),
            Timer::Landing => {
                let step = self.landing.as_ref().map(|l| l.next);
                let until = match self.task {
                    Task::Touchdown { until, .. } => Some(until),
                    _ => None,
                };
                step.into_iter().chain(until).min()
            }
            Timer::Setpoint => self.setpoint.map(|_| self.next_setpoint),
            Timer::CommandAck => self
                .pending
                .as_ref()
                .map(|p| p.sent_at + secs(self.cfg.ack_timeout_s)),
            Timer::FenceUpload => upload(self.fence),
            Timer::MissionUpload => upload(self.mission),
        }
    }

    /// Whether `timer` is set and due at `now`.
    pub(super) fn expired(&self, timer: Timer, now: Timestamp) -> bool {
        self.deadline(timer).is_some_and(|d| now >= d)
    }

    /// A due timer.
    pub(super) fn on_timer(&mut self, timer: Timer, now: Timestamp) {
        match timer {
            Timer::Heartbeat => self.send_heartbeat(now),
            Timer::LinkSilence => self.heartbeat_lost(),
            Timer::Landing => self.landing_step(now),
            Timer::Setpoint => self.setpoint_due(now),
            Timer::CommandAck => self.ack_overdue(now),
            Timer::FenceUpload => self.upload_overdue(MavMissionType::MAV_MISSION_TYPE_FENCE, now),
            Timer::MissionUpload => {
                self.upload_overdue(MavMissionType::MAV_MISSION_TYPE_MISSION, now)
            }
        }
    }
}
