//! The mission protocol: the geofence (and mission) items built from the
//! farm, and their upload with counts, requests and retries. It never arms
//! the vehicle.

use super::*;

impl Px4Vehicle {
    #[allow(clippy::too_many_arguments)]
    pub(super) fn item(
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
    pub(super) fn items(&self, kind: MavMissionType) -> Vec<MISSION_ITEM_INT_DATA> {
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

    pub(super) fn upload_mut(&mut self, kind: MavMissionType) -> &mut Upload {
        if kind == MavMissionType::MAV_MISSION_TYPE_FENCE {
            &mut self.fence
        } else {
            &mut self.mission
        }
    }

    pub(super) fn upload_name(kind: MavMissionType) -> &'static str {
        if kind == MavMissionType::MAV_MISSION_TYPE_FENCE {
            "geofence"
        } else {
            "tour mission"
        }
    }

    pub(super) fn send_count(&mut self, kind: MavMissionType, now: Timestamp, tries: u32) {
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

    /// An upload's answer is overdue: its count is sent again, or the
    /// upload is refused after `retries`.
    pub(super) fn upload_overdue(&mut self, kind: MavMissionType, now: Timestamp) {
        let Upload::Sending { tries, .. } = *self.upload_mut(kind) else {
            return;
        };
        if tries < self.cfg.retries {
            self.send_count(kind, now, tries + 1);
        } else {
            *self.upload_mut(kind) = Upload::Refused;
            self.say(format!("{} upload: no answer", Self::upload_name(kind)));
        }
    }
}
