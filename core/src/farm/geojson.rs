//! Reading and writing farm maps as GeoJSON (RFC 7946, WGS84).
//!
//! A map is a `FeatureCollection`. Each feature carries `properties.role`:
//! `boundary` (Polygon, holes allowed), `obstacle` (Polygon, or Point with
//! `radius_m`; `kind` tree|building|other; `height_m`), `no_fly` and
//! `non_observable` (Polygon, or Point with `radius_m`), `station` (Point with
//! `id`). Optional `name` on any feature. The collection may carry
//! `"name"` and `"guard:origin": [lon, lat]`, the local frame's origin; without
//! it the origin is the south-west corner of the boundary's bounding box.
//!
//! Parsing works on text, never on files, and reports the feature (index,
//! role and name) of every problem.

use super::{
    Boundary, Farm, FarmError, Footprint, Obstacle, ObstacleKind, Station, StationId, Zone,
};
use crate::geo::{LatLon, LocalFrame};
use glam::DVec2;
use serde_json::{Value, json};

/// Name of the collection member that fixes the local frame's origin.
pub const ORIGIN_MEMBER: &str = "guard:origin";

fn fmt_err(feature: &str, problem: impl Into<String>) -> FarmError {
    FarmError::Format {
        feature: feature.to_string(),
        problem: problem.into(),
    }
}

fn position(feature: &str, v: &Value) -> Result<LatLon, FarmError> {
    let arr = v
        .as_array()
        .ok_or_else(|| fmt_err(feature, format!("a position must be [lon, lat], got {v}")))?;
    if arr.len() < 2 || arr.len() > 3 {
        return Err(fmt_err(
            feature,
            format!("a position must be [lon, lat] (or [lon, lat, alt]), got {v}"),
        ));
    }
    let num = |x: &Value| -> Result<f64, FarmError> {
        let f = x.as_f64().ok_or_else(|| FarmError::BadCoordinate {
            feature: feature.to_string(),
            value: x.to_string(),
            problem: "not a number".into(),
        })?;
        if !f.is_finite() {
            return Err(FarmError::BadCoordinate {
                feature: feature.to_string(),
                value: x.to_string(),
                problem: "not finite".into(),
            });
        }
        Ok(f)
    };
    let lon = num(&arr[0])?;
    let lat = num(&arr[1])?;
    if !(-180.0..=180.0).contains(&lon) {
        return Err(FarmError::BadCoordinate {
            feature: feature.to_string(),
            value: arr[0].to_string(),
            problem: "out of range for a longitude (-180..180); positions are [lon, lat]".into(),
        });
    }
    if !(-90.0..=90.0).contains(&lat) {
        return Err(FarmError::BadCoordinate {
            feature: feature.to_string(),
            value: arr[1].to_string(),
            problem: "out of range for a latitude (-90..90); positions are [lon, lat]".into(),
        });
    }
    Ok(LatLon {
        lat_deg: lat,
        lon_deg: lon,
    })
}

/// Reads a ring: checks closure and drops the repeated last position.
fn ring(feature: &str, k: usize, v: &Value) -> Result<Vec<LatLon>, FarmError> {
    let arr = v
        .as_array()
        .ok_or_else(|| fmt_err(feature, format!("ring {k} is not an array of positions")))?;
    let mut pts = arr
        .iter()
        .map(|p| position(feature, p))
        .collect::<Result<Vec<_>, _>>()?;
    if pts.len() < 4 {
        return Err(fmt_err(
            feature,
            format!(
                "ring {k} has {} positions; a closed ring needs at least 4 (the last repeats the first)",
                pts.len()
            ),
        ));
    }
    let (first, last) = (pts[0], pts[pts.len() - 1]);
    if first != last {
        return Err(FarmError::UnclosedRing {
            feature: feature.to_string(),
            ring: k,
        });
    }
    pts.pop();
    Ok(pts)
}

enum Geom {
    Point(LatLon),
    Polygon(Vec<Vec<LatLon>>),
}

fn geometry(feature: &str, f: &Value) -> Result<Geom, FarmError> {
    let g = f
        .get("geometry")
        .filter(|g| !g.is_null())
        .ok_or_else(|| fmt_err(feature, "has no geometry"))?;
    let ty = g.get("type").and_then(Value::as_str).unwrap_or("");
    let coords = g
        .get("coordinates")
        .ok_or_else(|| fmt_err(feature, "geometry has no coordinates"))?;
    match ty {
        "Point" => Ok(Geom::Point(position(feature, coords)?)),
        "Polygon" => {
            let rings = coords
                .as_array()
                .ok_or_else(|| fmt_err(feature, "Polygon coordinates must be an array of rings"))?;
            if rings.is_empty() {
                return Err(fmt_err(feature, "Polygon has no rings"));
            }
            Ok(Geom::Polygon(
                rings
                    .iter()
                    .enumerate()
                    .map(|(k, r)| ring(feature, k, r))
                    .collect::<Result<_, _>>()?,
            ))
        }
        other => Err(fmt_err(
            feature,
            format!("geometry type \"{other}\" is not supported here (Point or Polygon)"),
        )),
    }
}

fn number_prop(feature: &str, props: &Value, key: &str) -> Result<Option<f64>, FarmError> {
    match props.get(key) {
        None | Some(Value::Null) => Ok(None),
        Some(v) => v
            .as_f64()
            .filter(|f| f.is_finite())
            .map(Some)
            .ok_or_else(|| fmt_err(feature, format!("property {key} must be a number, got {v}"))),
    }
}

/// Parses a GeoJSON farm map.
pub fn parse_farm(text: &str) -> Result<Farm, FarmError> {
    let doc: Value = serde_json::from_str(text).map_err(|e| FarmError::Json(e.to_string()))?;
    if doc.get("type").and_then(Value::as_str) != Some("FeatureCollection") {
        return Err(fmt_err("the map", "must be a GeoJSON FeatureCollection"));
    }
    let features = doc
        .get("features")
        .and_then(Value::as_array)
        .ok_or_else(|| fmt_err("the map", "has no \"features\" array"))?;
    let name = doc
        .get("name")
        .and_then(Value::as_str)
        .unwrap_or("farm")
        .to_string();

    struct Raw {
        feature: String,
        role: String,
        name: Option<String>,
        props: Value,
        geom: Geom,
    }
    let mut raws = Vec::with_capacity(features.len());
    for (i, f) in features.iter().enumerate() {
        let props = f.get("properties").cloned().unwrap_or(Value::Null);
        let role = props
            .get("role")
            .and_then(Value::as_str)
            .map(str::to_string);
        let fname = props
            .get("name")
            .and_then(Value::as_str)
            .map(str::to_string);
        let feature = match (&role, &fname) {
            (Some(r), Some(n)) => format!("feature #{i} ({r} '{n}')"),
            (Some(r), None) => format!("feature #{i} ({r})"),
            _ => format!("feature #{i}"),
        };
        let role = role.ok_or_else(|| {
            fmt_err(
                &feature,
                "has no properties.role (boundary, obstacle, no_fly, non_observable, station)",
            )
        })?;
        if !matches!(
            role.as_str(),
            "boundary" | "obstacle" | "no_fly" | "non_observable" | "station"
        ) {
            return Err(fmt_err(
                &feature,
                format!(
                    "unknown role \"{role}\" (expected boundary, obstacle, no_fly, non_observable or station)"
                ),
            ));
        }
        let geom = geometry(&feature, f)?;
        raws.push(Raw {
            feature,
            role,
            name: fname,
            props,
            geom,
        });
    }

    let boundaries: Vec<&Raw> = raws.iter().filter(|r| r.role == "boundary").collect();
    if boundaries.len() != 1 {
        return Err(FarmError::BoundaryCount(boundaries.len()));
    }
    let b = boundaries[0];
    let Geom::Polygon(b_rings) = &b.geom else {
        return Err(fmt_err(&b.feature, "a boundary must be a Polygon"));
    };
    let origin = match doc.get(ORIGIN_MEMBER) {
        Some(v) => position(ORIGIN_MEMBER, v)?,
        None => LatLon {
            lat_deg: b_rings[0]
                .iter()
                .map(|p| p.lat_deg)
                .fold(f64::INFINITY, f64::min),
            lon_deg: b_rings[0]
                .iter()
                .map(|p| p.lon_deg)
                .fold(f64::INFINITY, f64::min),
        },
    };
    let frame = LocalFrame::new(origin);
    let local = |r: &[LatLon]| -> Vec<DVec2> { r.iter().map(|p| frame.to_local(*p)).collect() };
    // A farm spans kilometres, not degrees: catch swapped or stray positions.
    for r in &raws {
        let pts: Vec<LatLon> = match &r.geom {
            Geom::Point(p) => vec![*p],
            Geom::Polygon(rs) => rs.iter().flatten().copied().collect(),
        };
        for p in pts {
            let d = frame.to_local(p).length();
            if d > 50_000.0 {
                return Err(FarmError::BadCoordinate {
                    feature: r.feature.clone(),
                    value: format!("[{}, {}]", p.lon_deg, p.lat_deg),
                    problem: format!(
                        "{:.0} km from the farm's origin; a farm map spans at most 50 km",
                        d / 1000.0
                    ),
                });
            }
        }
    }
    let boundary = Boundary {
        outer: local(&b_rings[0]),
        holes: b_rings[1..].iter().map(|r| local(r)).collect(),
    };

    let footprint = |r: &Raw| -> Result<Footprint, FarmError> {
        match &r.geom {
            Geom::Polygon(rs) => {
                if rs.len() > 1 {
                    return Err(fmt_err(
                        &r.feature,
                        "holes are only allowed in the boundary; split this feature instead",
                    ));
                }
                Ok(Footprint::Polygon(local(&rs[0])))
            }
            Geom::Point(p) => {
                let radius = number_prop(&r.feature, &r.props, "radius_m")?.ok_or_else(|| {
                    fmt_err(&r.feature, "a Point needs properties.radius_m (metres)")
                })?;
                Ok(Footprint::Circle {
                    center: frame.to_local(*p),
                    radius_m: radius,
                })
            }
        }
    };

    let mut obstacles = Vec::new();
    let mut no_fly = Vec::new();
    let mut non_observable = Vec::new();
    let mut stations = Vec::new();
    for r in &raws {
        match r.role.as_str() {
            "obstacle" => {
                let kind = match r.props.get("kind").and_then(Value::as_str) {
                    Some("tree") => ObstacleKind::Tree,
                    Some("building") => ObstacleKind::Building,
                    Some("other") | None => ObstacleKind::Other,
                    Some(k) => {
                        return Err(fmt_err(
                            &r.feature,
                            format!("unknown obstacle kind \"{k}\" (tree, building or other)"),
                        ));
                    }
                };
                let height_m = number_prop(&r.feature, &r.props, "height_m")?.ok_or_else(|| {
                    fmt_err(&r.feature, "an obstacle needs properties.height_m (metres)")
                })?;
                obstacles.push(Obstacle {
                    name: r
                        .name
                        .clone()
                        .unwrap_or_else(|| format!("obstacle #{}", obstacles.len())),
                    kind,
                    height_m,
                    footprint: footprint(r)?,
                });
            }
            "no_fly" => no_fly.push(Zone {
                name: r
                    .name
                    .clone()
                    .unwrap_or_else(|| format!("no_fly #{}", no_fly.len())),
                footprint: footprint(r)?,
            }),
            "non_observable" => non_observable.push(Zone {
                name: r
                    .name
                    .clone()
                    .unwrap_or_else(|| format!("non_observable #{}", non_observable.len())),
                footprint: footprint(r)?,
            }),
            "station" => {
                let Geom::Point(p) = &r.geom else {
                    return Err(fmt_err(&r.feature, "a station must be a Point"));
                };
                let id = match r.props.get("id") {
                    Some(Value::String(s)) if !s.is_empty() => s.clone(),
                    Some(Value::Number(n)) => n.to_string(),
                    _ => return Err(fmt_err(&r.feature, "a station needs properties.id")),
                };
                stations.push(Station {
                    id: StationId(id),
                    position: frame.to_local(*p),
                });
            }
            _ => {}
        }
    }
    Farm::new(
        name,
        frame,
        boundary,
        obstacles,
        no_fly,
        non_observable,
        stations,
    )
}

fn pos(frame: &LocalFrame, p: DVec2) -> Value {
    let g = frame.to_wgs84(p);
    json!([g.lon_deg, g.lat_deg])
}

fn closed_ring(frame: &LocalFrame, ring: &[DVec2]) -> Value {
    let mut v: Vec<Value> = ring.iter().map(|p| pos(frame, *p)).collect();
    if let Some(first) = v.first().cloned() {
        v.push(first);
    }
    Value::Array(v)
}

fn footprint_geometry(frame: &LocalFrame, fp: &Footprint, props: &mut Value) -> Value {
    match fp {
        Footprint::Polygon(r) => json!({"type": "Polygon", "coordinates": [closed_ring(frame, r)]}),
        Footprint::Circle { center, radius_m } => {
            props["radius_m"] = json!(radius_m);
            json!({"type": "Point", "coordinates": pos(frame, *center)})
        }
    }
}

/// Writes a farm as a GeoJSON FeatureCollection that [`parse_farm`] reads
/// back to the same farm (to within floating-point rounding).
pub fn farm_to_geojson(farm: &Farm) -> Value {
    let f = &farm.frame;
    let mut features = Vec::new();
    let mut rings = vec![closed_ring(f, &farm.boundary.outer)];
    rings.extend(farm.boundary.holes.iter().map(|h| closed_ring(f, h)));
    features.push(json!({
        "type": "Feature",
        "properties": {"role": "boundary", "name": farm.name},
        "geometry": {"type": "Polygon", "coordinates": rings},
    }));
    for o in &farm.obstacles {
        let mut props =
            json!({"role": "obstacle", "name": o.name, "kind": o.kind, "height_m": o.height_m});
        let geometry = footprint_geometry(f, &o.footprint, &mut props);
        features.push(json!({"type": "Feature", "properties": props, "geometry": geometry}));
    }
    for (role, zones) in [
        ("no_fly", &farm.no_fly),
        ("non_observable", &farm.non_observable),
    ] {
        for z in zones {
            let mut props = json!({"role": role, "name": z.name});
            let geometry = footprint_geometry(f, &z.footprint, &mut props);
            features.push(json!({"type": "Feature", "properties": props, "geometry": geometry}));
        }
    }
    for s in &farm.stations {
        features.push(json!({
            "type": "Feature",
            "properties": {"role": "station", "id": s.id.0},
            "geometry": {"type": "Point", "coordinates": pos(f, s.position)},
        }));
    }
    json!({
        "type": "FeatureCollection",
        "name": farm.name,
        ORIGIN_MEMBER: [f.origin.lon_deg, f.origin.lat_deg],
        "features": features,
    })
}
