//! Plans in other formats: QGroundControl `.plan` files and GeoJSON.
//!
//! The `.plan` follows QGroundControl's file format (version 1, mission
//! version 2, PX4 firmware, multirotor): take off at the station, a
//! waypoint for every point of the flown path (detour points included), and
//! land back at the station; the geofence has the boundary as an inclusion
//! polygon and every no-fly zone and every obstacle that blocks at the
//! flight altitude as exclusions; the stations are rally points. Pure text
//! out; writing files is the caller's job.

use super::airspace::Clearance;
use super::{DronePlan, Plan};
use crate::farm::{Farm, Footprint};
use serde_json::{Value, json};

/// MAV_CMD_NAV_WAYPOINT.
const CMD_WAYPOINT: u32 = 16;
/// MAV_CMD_NAV_LAND.
const CMD_LAND: u32 = 21;
/// MAV_CMD_NAV_TAKEOFF.
const CMD_TAKEOFF: u32 = 22;
/// MAV_FRAME_GLOBAL_RELATIVE_ALT.
const FRAME_RELATIVE_ALT: u32 = 3;
/// MAV_AUTOPILOT_PX4.
const FIRMWARE_PX4: u32 = 12;
/// MAV_TYPE_QUADROTOR.
const VEHICLE_QUADROTOR: u32 = 2;

fn item(id: usize, command: u32, lat: f64, lon: f64, alt: f64) -> Value {
    json!({
        "AMSLAltAboveTerrain": null,
        "Altitude": alt,
        "AltitudeMode": 1,
        "autoContinue": true,
        "command": command,
        "doJumpId": id,
        "frame": FRAME_RELATIVE_ALT,
        "params": [0, 0, 0, null, lat, lon, alt],
        "type": "SimpleItem"
    })
}

fn ring_latlon(farm: &Farm, ring: &[glam::DVec2]) -> Value {
    Value::Array(
        ring.iter()
            .map(|p| {
                let g = farm.frame.to_wgs84(*p);
                json!([g.lat_deg, g.lon_deg])
            })
            .collect(),
    )
}

fn fence_item(farm: &Farm, fp: &Footprint, inclusion: bool) -> (Option<Value>, Option<Value>) {
    match fp {
        Footprint::Polygon(r) => (
            Some(json!({"inclusion": inclusion, "polygon": ring_latlon(farm, r), "version": 1})),
            None,
        ),
        Footprint::Circle { center, radius_m } => {
            let g = farm.frame.to_wgs84(*center);
            (
                None,
                Some(
                    json!({"circle": {"center": [g.lat_deg, g.lon_deg], "radius": radius_m}, "inclusion": inclusion, "version": 1}),
                ),
            )
        }
    }
}

/// A QGroundControl `.plan` document for one drone of a plan.
pub fn qgc_plan(farm: &Farm, plan: &Plan, drone: &DronePlan, cruise_speed_mps: f64) -> Value {
    let alt = drone.altitude_m;
    let home = drone.path_wgs84.first().copied().unwrap_or([0.0, 0.0]);
    let mut items = vec![item(1, CMD_TAKEOFF, home[0], home[1], alt)];
    let n = drone.path_wgs84.len();
    for p in drone.path_wgs84.iter().take(n.saturating_sub(1)).skip(1) {
        items.push(item(items.len() + 1, CMD_WAYPOINT, p[0], p[1], alt));
    }
    let last = drone.path_wgs84.last().copied().unwrap_or(home);
    items.push(item(items.len() + 1, CMD_WAYPOINT, last[0], last[1], alt));
    items.push(item(items.len() + 1, CMD_LAND, last[0], last[1], 0.0));

    let mut polygons = Vec::new();
    let mut circles = Vec::new();
    let mut add = |fp: &Footprint, inclusion: bool| {
        let (p, c) = fence_item(farm, fp, inclusion);
        polygons.extend(p);
        circles.extend(c);
    };
    add(&Footprint::Polygon(farm.boundary.outer.clone()), true);
    for h in &farm.boundary.holes {
        add(&Footprint::Polygon(h.clone()), false);
    }
    for z in &farm.no_fly {
        add(&z.footprint, false);
    }
    for o in &farm.obstacles {
        let clearance = Clearance {
            horizontal_m: plan.clearance_m,
            vertical_m: plan.vertical_clearance_m,
        };
        if clearance.blocks(alt, o.height_m) {
            add(&o.footprint, false);
        }
    }
    let rally: Vec<Value> = farm
        .stations
        .iter()
        .map(|s| {
            let g = farm.frame.to_wgs84(s.position);
            json!([g.lat_deg, g.lon_deg, alt])
        })
        .collect();
    json!({
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "mission": {
            "version": 2,
            "firmwareType": FIRMWARE_PX4,
            "vehicleType": VEHICLE_QUADROTOR,
            "cruiseSpeed": cruise_speed_mps,
            "hoverSpeed": cruise_speed_mps,
            "globalPlanAltitudeMode": 1,
            "plannedHomePosition": [home[0], home[1], 0],
            "items": items,
        },
        "geoFence": {"version": 2, "circles": circles, "polygons": polygons},
        "rallyPoints": {"version": 2, "points": rally},
    })
}

/// The plan's tours, waypoints and dropped points as a GeoJSON
/// FeatureCollection ([lon, lat] positions).
pub fn plan_geojson(farm: &Farm, plan: &Plan) -> Value {
    let mut features = Vec::new();
    for d in &plan.drones {
        features.push(json!({
            "type": "Feature",
            "properties": {
                "role": "tour", "drone": d.drone, "station": d.station.0,
                "altitude_m": d.altitude_m, "distance_m": d.distance_m,
                "turn_deg": d.turn_deg, "energy_kj": d.energy_kj, "valid": d.valid,
            },
            "geometry": {
                "type": "LineString",
                "coordinates": d.path_wgs84.iter().map(|p| json!([p[1], p[0]])).collect::<Vec<_>>(),
            },
        }));
    }
    let point = |x: f64, y: f64| {
        let g = farm.frame.to_wgs84(glam::DVec2::new(x, y));
        json!({"type": "Point", "coordinates": [g.lon_deg, g.lat_deg]})
    };
    for (k, w) in plan.coverage_waypoints_local_m.iter().enumerate() {
        features.push(json!({
            "type": "Feature",
            "properties": {"role": "waypoint", "index": k},
            "geometry": point(w[0], w[1]),
        }));
    }
    for d in &plan.dropped_waypoints {
        features.push(json!({
            "type": "Feature",
            "properties": {"role": "dropped_waypoint", "reason": d.reason.to_string()},
            "geometry": point(d.local_m[0], d.local_m[1]),
        }));
    }
    json!({"type": "FeatureCollection", "name": format!("{} coverage plan", plan.farm), "features": features})
}
