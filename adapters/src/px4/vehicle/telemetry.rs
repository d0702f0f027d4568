//! What PX4 says of the vehicle: getters for the driver (link, arming,
//! mode, position, home, yaw, the fence and mission accepted), and what a
//! heartbeat, a STATUSTEXT or a note to the log does to them. It never
//! sends a command.

use super::*;

impl Px4Vehicle {
    /// Whether PX4's failsafe is active.
    pub fn failsafe(&self) -> bool {
        self.failsafe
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

    /// The vehicle's heading from ATTITUDE, radians counter-clockwise from
    /// east (the farm's frame), once PX4 has sent one.
    pub fn yaw_rad(&self) -> Option<f64> {
        self.yaw_rad
    }

    /// Keeps what PX4 said for naming a takeover's cause.
    pub(super) fn heard(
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
    pub(super) fn statustext(&mut self, t: &STATUSTEXT_DATA) -> Option<String> {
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

    pub(super) fn say(&mut self, s: String) {
        self.log.push_back(s);
    }
}
