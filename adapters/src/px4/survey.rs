//! A look at PX4 before a night (`guard doctor`): our heartbeat, a read of
//! each parameter GUARD's rules rely on ([`super::params`]), and what PX4
//! says of itself: its heartbeat (mode, armed), its home (its position
//! while disarmed on the ground), its clock (SYSTEM_TIME), its landed
//! state. Sans-IO like the vehicle: messages in, messages out, a report.
//! It never commands the vehicle and never sets a parameter.

use super::vehicle::{companion_heartbeat, mode_name};
use guard_core::geo::LatLon;
use guard_core::time::{Duration, Timestamp};
use mavlink::dialects::common::*;
use std::collections::{BTreeMap, BTreeSet};

/// What PX4 said.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// Its heartbeat: mode's name, armed.
    pub heartbeat: Option<(String, bool)>,
    /// The parameters read, by name.
    pub params: BTreeMap<String, f64>,
    /// Its position while disarmed on the ground (its home).
    pub home: Option<LatLon>,
    /// On the ground (EXTENDED_SYS_STATE), when said.
    pub on_ground: Option<bool>,
    /// Its Unix time, microseconds, and ours when it came.
    pub clock_us: Option<(u64, Timestamp)>,
}

/// The survey under way.
pub struct Survey {
    target: (u8, u8),
    wanted: Vec<&'static str>,
    asked: BTreeMap<&'static str, Timestamp>,
    next_heartbeat: Timestamp,
    report: Report,
    got: BTreeSet<String>,
}

/// How often a parameter is asked for again.
const ASK_EVERY: Duration = Duration(1_000_000);

impl Survey {
    /// A survey of PX4 as `system_id` that reads `params`.
    pub fn new(system_id: u8, params: &[&'static str]) -> Survey {
        Survey {
            target: (system_id, 1),
            wanted: params.to_vec(),
            asked: BTreeMap::new(),
            next_heartbeat: Timestamp(i64::MIN),
            report: Report::default(),
            got: BTreeSet::new(),
        }
    }

    /// What to send now.
    pub fn poll_transmit(&mut self, now: Timestamp) -> Vec<MavMessage> {
        let mut out = Vec::new();
        if now >= self.next_heartbeat {
            self.next_heartbeat = now + Duration::from_secs(1);
            out.push(companion_heartbeat());
        }
        if self.report.heartbeat.is_none() {
            return out;
        }
        for name in &self.wanted {
            if self.got.contains(*name) {
                continue;
            }
            if self
                .asked
                .get(name)
                .is_some_and(|t| now.since(*t) < ASK_EVERY)
            {
                continue;
            }
            self.asked.insert(name, now);
            out.push(MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
                param_index: -1,
                target_system: self.target.0,
                target_component: self.target.1,
                param_id: (*name).into(),
            }));
        }
        out
    }

    /// A message from PX4.
    pub fn handle_message(&mut self, now: Timestamp, system_id: u32, msg: &MavMessage) {
        if system_id != u32::from(self.target.0) {
            return;
        }
        match msg {
            MavMessage::HEARTBEAT(h) if h.autopilot == MavAutopilot::MAV_AUTOPILOT_PX4 => {
                let armed = h
                    .base_mode
                    .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
                self.report.heartbeat = Some((mode_name(h.custom_mode), armed));
            }
            MavMessage::PARAM_VALUE(p) => {
                let name = p
                    .param_id
                    .to_str()
                    .unwrap_or("")
                    .trim_end_matches('\0')
                    .to_string();
                // PX4 sends integers byte-wise in the float's bits.
                let v = match p.param_type {
                    MavParamType::MAV_PARAM_TYPE_INT32
                    | MavParamType::MAV_PARAM_TYPE_UINT32
                    | MavParamType::MAV_PARAM_TYPE_INT16
                    | MavParamType::MAV_PARAM_TYPE_INT8
                    | MavParamType::MAV_PARAM_TYPE_UINT8
                    | MavParamType::MAV_PARAM_TYPE_UINT16 => {
                        f64::from(i32::from_le_bytes(p.param_value.to_le_bytes()))
                    }
                    _ => f64::from(p.param_value),
                };
                self.got.insert(name.clone());
                self.report.params.insert(name, v);
            }
            MavMessage::EXTENDED_SYS_STATE(s) => {
                self.report.on_ground =
                    Some(s.landed_state == MavLandedState::MAV_LANDED_STATE_ON_GROUND);
            }
            MavMessage::GLOBAL_POSITION_INT(g)
                if self.report.on_ground == Some(true)
                    && self.report.heartbeat.as_ref().is_some_and(|h| !h.1) =>
            {
                self.report.home = Some(LatLon {
                    lat_deg: f64::from(g.lat) / 1e7,
                    lon_deg: f64::from(g.lon) / 1e7,
                });
            }
            MavMessage::SYSTEM_TIME(t) if t.time_unix_usec > 0 => {
                self.report.clock_us = Some((t.time_unix_usec, now));
            }
            _ => {}
        }
    }

    /// Whether everything asked for has come (heartbeat, every parameter,
    /// home or a word that it is not on the ground, the clock).
    pub fn complete(&self) -> bool {
        self.report.heartbeat.is_some()
            && self.got.len() >= self.wanted.len()
            && (self.report.home.is_some() || self.report.on_ground == Some(false))
            && self.report.clock_us.is_some()
    }

    /// What PX4 said so far.
    pub fn report(&self) -> &Report {
        &self.report
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_asks_once_heard_and_decodes_px4s_bytewise_integers() {
        let mut s = Survey::new(1, &["COM_OBL_RC_ACT", "COM_OF_LOSS_T"]);
        let t = Timestamp(0);
        // Only our heartbeat before PX4 is heard.
        assert_eq!(s.poll_transmit(t).len(), 1);
        s.handle_message(
            t,
            1,
            &MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                custom_mode: 3 << 16,
                mavtype: MavType::MAV_TYPE_QUADROTOR,
                autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
                base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                system_status: MavState::MAV_STATE_STANDBY,
                mavlink_version: 3,
            }),
        );
        let asks = s.poll_transmit(t);
        assert_eq!(asks.len(), 2, "{asks:?}");
        // Not again within a second.
        assert!(s.poll_transmit(t + Duration(500_000)).is_empty());
        s.handle_message(
            t,
            1,
            &MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
                param_value: f32::from_le_bytes(3i32.to_le_bytes()),
                param_count: 1000,
                param_index: 7,
                param_id: "COM_OBL_RC_ACT".into(),
                param_type: MavParamType::MAV_PARAM_TYPE_INT32,
            }),
        );
        s.handle_message(
            t,
            1,
            &MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
                param_value: 1.0,
                param_count: 1000,
                param_index: 8,
                param_id: "COM_OF_LOSS_T".into(),
                param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
            }),
        );
        assert_eq!(s.report().params["COM_OBL_RC_ACT"], 3.0);
        assert_eq!(s.report().params["COM_OF_LOSS_T"], 1.0);
        // Another system's words are not PX4's.
        s.handle_message(
            t,
            7,
            &MavMessage::SYSTEM_TIME(SYSTEM_TIME_DATA {
                time_unix_usec: 5,
                time_boot_ms: 0,
            }),
        );
        assert!(s.report().clock_us.is_none());
        assert!(!s.complete());
    }
}
